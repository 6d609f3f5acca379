"""Per-call time of the gradient kernel at the refiner's sizes: numpy against the
compiled kernel (extra ``[fast]``, numba).

Segments are a random polyline's (lengths ~0.1), sites uniform in a 10 × 10 box,
radars of unit power. Best of 5 repeats of 200 calls.

Usage: python benchmarks/kernel_small_calls.py
"""

from __future__ import annotations

import os
import platform
import timeit

import numpy as np

from routeplan.core import exposure
from routeplan.core.kernel_numba import segment_exposure_grad_compiled


def main():
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores")
    print(f"{'segments':>9} {'sites':>6} {'pairs':>7} {'numpy us':>9} {'compiled us':>12} {'speed-up':>9}")
    rng = np.random.default_rng(0)
    exposure._compiled = False  # the numpy path of segment_exposure_grad_arrays
    segment_exposure_grad_compiled(np.zeros((1, 2)), np.ones((1, 2)), np.full((1, 2), 3.0), np.ones(1),
                                   np.full(1, 4))  # compile (or load the cache) first
    for e, n in ((64, 1), (512, 1), (40, 20), (480, 20), (256, 100), (65, 500)):
        a = np.cumsum(rng.normal(0, 0.1, (e + 1, 2)), axis=0) + 5.0
        s = rng.uniform(0, 10, (n, 2))
        p, law = np.ones(n), np.full(n, 4)
        args = (a[:-1], a[1:], s, p, law)
        t_np = min(timeit.repeat(lambda: exposure.segment_exposure_grad_arrays(*args), number=200, repeat=5)) / 200
        t_nb = min(timeit.repeat(lambda: segment_exposure_grad_compiled(*args), number=200, repeat=5)) / 200
        print(f"{e:>9} {n:>6} {e * n:>7} {t_np * 1e6:>9.0f} {t_nb * 1e6:>12.1f} {t_np / t_nb:>9.1f}")


if __name__ == "__main__":
    main()
