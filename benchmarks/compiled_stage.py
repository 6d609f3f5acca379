"""Plain plans with the compiled Newton stage against the Python stage loop (A/B, interleaved).

For each size, ``--fields`` random fields (as ``plan_scaling.py``) are planned ``--repeats``
times each way, alternating: ``routeplan.planning.newton.COMPILED_STAGE`` on (the stages
whose kernel calls run on one thread take :mod:`routeplan.planning.newton_compiled`) and
off (every stage in Python). Printed per size: the median plan time each way, their
ratio, the share of Newton stages the compiled loop took, and whether every plan's
waypoints, objective, iterations and evaluations were the same both ways (they must be:
the compiled loop is the Python loop, bit for bit).

Usage: python benchmarks/compiled_stage.py [--sizes 20 100 1000] [--fields 5] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from plan_scaling import random_field
from routeplan import plan
from routeplan.planning import newton


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 100, 1000])
    ap.add_argument("--fields", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores; {args.fields} fields x {args.repeats} repeats")
    plan(random_field(10, 99))  # warm-up (compiles, or loads the compiled cache)
    real = newton._compiled_stage
    taken = {"compiled": 0, "all": 0}

    def probe(obj, x):
        mod = real(obj, x)
        if newton.COMPILED_STAGE:  # the stages of the compiled runs only
            taken["all"] += 1
            taken["compiled"] += mod is not None
        return mod

    newton._compiled_stage = probe
    print(f"{'threats':>7} {'compiled ms':>12} {'python ms':>10} {'ratio':>6} {'stages compiled':>16} {'identical':>10}")
    for n in args.sizes:
        times = {True: [], False: []}
        same = True
        taken.update(compiled=0, all=0)
        for f in range(args.fields):
            scn = random_field(n, f)
            for _ in range(args.repeats):
                got = {}
                for on in (True, False):
                    newton.COMPILED_STAGE = on
                    t = time.perf_counter()
                    got[on] = plan(scn)
                    times[on].append(time.perf_counter() - t)
                a, b = got[True], got[False]
                same &= (np.array_equal(a.waypoints, b.waypoints) and a.objective == b.objective
                         and (a.nit, a.nfev) == (b.nit, b.nfev))
        newton.COMPILED_STAGE = True
        fast, slow = 1000 * np.median(times[True]), 1000 * np.median(times[False])
        share = taken["compiled"] / max(taken["all"], 1)
        print(f"{n:>7} {fast:>12.1f} {slow:>10.1f} {fast / slow:>6.2f} {share:>15.0%} {str(same):>10}")


if __name__ == "__main__":
    main()
