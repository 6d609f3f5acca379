"""Benchmark ``routeplan.plan`` on random radar fields: total time and its split.

Fields keep the density of ``scenarios/random_field_20.yaml`` (about 0.31 radars per
unit area): N radars uniform in a square of side sqrt(N / 0.3125), powers uniform in
[0.5, 2], start and goal at opposite corners, length price lambda = 1.

Usage: python benchmarks/plan_scaling.py [--sizes 10 100 1000] [--seeds 3]

One untimed warm-up plan runs first (module imports and first-call caches).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time

import numpy as np

from routeplan import Constraints, Scenario, Threat, plan


def random_field(n, seed):
    rng = np.random.default_rng(seed)
    side = math.sqrt(n / 0.3125)
    sites = rng.uniform(0.0, side, (n, 2))
    powers = rng.uniform(0.5, 2.0, n)
    threats = [Threat(f"R{i}", p, w) for i, (p, w) in enumerate(zip(sites, powers))]
    m = 0.1 * side
    return Scenario(threats, start=(-m, -m), goal=(side + m, side + m), bounds=(-2 * m, -2 * m, side + 2 * m, side + 2 * m),
                    constraints=Constraints(length_price=1.0), name=f"random_{n}_{seed}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000])
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores; median over {args.seeds} seeded fields")
    plan(random_field(10, 99))  # warm-up: first-call imports and caches are not the planner's time
    print(f"{'radars':>7} {'total s':>8} {'roadmap':>8} {'search':>8} {'topology':>9} {'refine':>8} "
          f"{'points':>7} {'roadmap obj':>12} {'refined obj':>12}")
    for n in args.sizes:
        rows = []
        for seed in range(args.seeds):
            scn = random_field(n, seed)
            t = time.perf_counter()
            res = plan(scn)
            total = time.perf_counter() - t
            rm = plan(scn, method="roadmap")
            tm = res.timings
            rows.append([total, tm["roadmap_s"], tm["search_s"], tm["topology_s"], tm["refine_s"],
                         len(res.waypoints), rm.objective, res.objective])
        med = np.median(np.array(rows, dtype=float), axis=0)
        print(f"{n:>7} {med[0]:>8.3f} {med[1]:>8.3f} {med[2]:>8.3f} {med[3]:>9.3f} {med[4]:>8.3f} "
              f"{int(med[5]):>7} {med[6]:>12.6g} {med[7]:>12.6g}")


if __name__ == "__main__":
    main()
