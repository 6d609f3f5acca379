"""Cost of one refiner Newton iteration on small routes, and where it goes.

For each size, ``--fields`` random fields (as ``plan_scaling.py``) are planned once; the
plan's route, resampled to ``--points`` and shaken (normal, σ = 0.3), seeds one refiner
stage at that resolution (``refine_route`` with ``start_points = max_points``), run
``--repeats`` times. Printed per size: the iterations, the time per iteration (best of
the repeats), and its parts timed one by one: objective calls (in the line search),
Hessians (``banded_hessian``), the damped banded solve, the bound bookkeeping and the
route stiffening. ``--numpy-assembly`` turns off the one-call compiled objective and
Hessians (the same steps, assembled in numpy), for comparison.

Usage: python benchmarks/newton_iteration.py [--sizes 20 100] [--points 33] [--fields 4]
       [--repeats 3] [--numpy-assembly]
"""

from __future__ import annotations

import argparse
import collections
import os
import platform
import time

import numpy as np

from plan_scaling import random_field
from routeplan import plan
from routeplan.core import exposure
from routeplan.core.polyline import resample
from routeplan.planning import newton
from routeplan.planning.refine import refine_route

PARTS = ("banded_hessian", "_damped_step", "_free_system", "tangent_shift")


def _timed(acc, name, fn):
    def wrapper(*args, **kwargs):
        t = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            acc[name] += time.perf_counter() - t
    return wrapper


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 100])
    ap.add_argument("--points", type=int, default=33)
    ap.add_argument("--fields", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--numpy-assembly", action="store_true")
    args = ap.parse_args()
    plan(random_field(10, 99))  # warm-up (compiles the kernels)
    if args.numpy_assembly:
        exposure._route_objective = exposure._hessians = None
    acc = collections.defaultdict(float)
    for name in PARTS:
        setattr(newton, name, _timed(acc, name, getattr(newton, name)))
    newton.Objective.__call__ = _timed(acc, "objective", newton.Objective.__call__)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores; {args.points} points, {args.fields} fields; "
          f"{'numpy assembly' if args.numpy_assembly else 'one-call compiled objective and Hessians'}")
    print(f"{'threats':>7} {'iterations':>10} {'us/iteration':>12} " + " ".join(f"{p:>14}" for p in
                                                                             ("objective",) + PARTS))
    rng = np.random.default_rng(0)
    for n in args.sizes:
        jobs = []
        for f in range(args.fields):
            scn = random_field(n, f)
            w = resample(plan(scn).waypoints, args.points)
            w[1:-1] += rng.normal(0.0, 0.3, w[1:-1].shape)
            jobs.append((scn, w))
        best, parts, its = np.inf, None, 0
        for _ in range(args.repeats):
            acc.clear()
            t = time.perf_counter()
            its = sum(refine_route(w, scn, scn.obstacles, start_points=args.points, max_points=args.points).nit
                      for scn, w in jobs)
            dt = time.perf_counter() - t
            if dt < best:
                best, parts = dt, dict(acc)
        print(f"{n:>7} {its:>10} {1e6 * best / its:>12.0f} " + " ".join(
            f"{1e6 * parts.get(p, 0.0) / its:>14.0f}" for p in ("objective",) + PARTS))


if __name__ == "__main__":
    main()
