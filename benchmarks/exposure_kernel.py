"""Benchmark the exact segment-exposure kernel: ns per segment-site pair.

Segments are the finite Voronoi edges of N random radar sites (E ≈ 3N), i.e. what the
roadmap planner evaluates. Compared in the same run with a straightforward unblocked
numpy evaluation of the textbook antiderivative t/(2d²q) + atan(t/d)/(2d³) over the whole
E × N array (which is also inaccurate for nearly collinear pairs).

Usage: python benchmarks/exposure_kernel.py [--sizes 100 1000 5000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from scipy.spatial import Voronoi

from routeplan.core import exposure as ex


def voronoi_edges(sites):
    vor = Voronoi(sites)
    ridges = np.array([r for r in vor.ridge_vertices if -1 not in r])
    return vor.vertices[ridges[:, 0]], vor.vertices[ridges[:, 1]]


def naive(a, b, sites):
    """Unblocked textbook closed form over the full (E, N) arrays (law 4)."""
    v = b - a
    L = np.hypot(v[:, 0], v[:, 1])[:, None]
    u = v / L[:, :1]
    w = a[:, None, :] - sites[None, :, :]
    t1 = (w * u[:, None, :]).sum(-1)
    d = np.abs(w[..., 0] * u[:, None, 1] - w[..., 1] * u[:, None, 0])
    t2 = t1 + L
    prim = lambda t: t / (2 * d**2 * (t * t + d * d)) + np.arctan(t / d) / (2 * d**3)  # noqa: E731
    return (prim(t2) - prim(t1)).sum(axis=1)


def best_time(fn, repeat):
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 1000, 5000])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.processor() or platform.platform()}")
    print(f"numpy {np.__version__}, routeplan threads: {ex.get_num_threads()}")
    print(f"{'N':>6} {'E':>6} {'pairs':>10} {'routeplan ns/pair':>18} {'1 thread':>9} {'naive ns/pair':>14} {'max rel diff':>13}")
    rng = np.random.default_rng(0)
    for n in args.sizes:
        sites = rng.uniform(0, 100, (n, 2))
        a, b = voronoi_edges(sites)
        pairs = a.shape[0] * n
        ours = best_time(lambda: ex.segment_exposure(a, b, sites), args.repeat)
        ex.set_num_threads(1)
        single = best_time(lambda: ex.segment_exposure(a, b, sites), args.repeat)
        ex.set_num_threads(None)
        with np.errstate(all="ignore"):
            t_naive = best_time(lambda: naive(a, b, sites), args.repeat)
            diff = np.max(np.abs(naive(a, b, sites) / ex.segment_exposure(a, b, sites) - 1))
        print(f"{n:>6} {a.shape[0]:>6} {pairs:>10} {ours / pairs * 1e9:>18.1f} {single / pairs * 1e9:>9.1f} "
              f"{t_naive / pairs * 1e9:>14.1f} {diff:>13.1e}")


if __name__ == "__main__":
    main()
