"""Benchmark ``routeplan.plan`` on random radar fields: total time and its split.

Fields keep the density of ``scenarios/random_field_20.yaml`` (about 0.31 radars per
unit area): N radars uniform in a square of side sqrt(N / 0.3125), powers uniform in
[0.5, 2], start and goal at opposite corners, length price lambda = 1.

Usage: python benchmarks/plan_scaling.py [--sizes 10 100 1000] [--seeds 3] [--exact-below 20000]
                                         [--far-field-tol 1e-6] [--max-points 513] [--no-roadmap-run]

Per size: total time and its split, the roadmap's certified far-field bound (largest
error of an edge weight relative to the weight) and its closed forms evaluated (exact
site pairs, far monopoles), the peak resident memory of the process, how many of the
plans converged (``success``: the refiner's estimated resolution error within its
tolerance at ``--max-points`` waypoints at most), and, for fields
below ``--exact-below`` threats with the near/far split in use, the objective of a run
with the bound switched off (``far_field_tol=0``: exact everywhere) and its time.

One untimed warm-up plan runs first (module imports, first-call caches, compilation).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import resource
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


def peak_gib():
    """Peak resident memory of this process so far (GiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--exact-below", type=int, default=20000,
                    help="also plan with far_field_tol=0 (exact everywhere) below this many threats")
    ap.add_argument("--far-field-tol", type=float, default=1e-6)
    ap.add_argument("--max-points", type=int, default=513, help="the refiner's largest resolution (its default 513)")
    ap.add_argument("--no-roadmap-run", action="store_true", help="skip the separate method='roadmap' plan")
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores; median over {args.seeds} seeded fields; "
          f"far_field_tol={args.far_field_tol:g}")
    plan(random_field(10, 99))  # warm-up: first-call imports and caches are not the planner's time
    plan(random_field(2500, 99), far_field_tol=args.far_field_tol, k=1, max_points=33)  # compiles the split's kernels
    print(f"{'radars':>7} {'total s':>8} {'roadmap':>8} {'search':>8} {'topology':>9} {'refine':>8} "
          f"{'points':>7} {'roadmap obj':>12} {'refined obj':>16} {'edge bound':>10} {'pairs/edge':>10} "
          f"{'peak GiB':>8} {'converged':>9}")
    for n in args.sizes:
        rows, exact_rows = [], []
        for seed in range(args.seeds):
            scn = random_field(n, seed)
            t = time.perf_counter()
            res = plan(scn, far_field_tol=args.far_field_tol, max_points=args.max_points)
            total = time.perf_counter() - t
            rm_obj = math.nan if args.no_roadmap_run else plan(scn, method="roadmap",
                                                               far_field_tol=args.far_field_tol).objective
            tm = res.timings
            info = res.info.roadmap
            bound = info.far_field_bound if info.far_field_bound is not None else 0.0
            pairs = ((info.closed_pairs or 0) + (info.quadrature_pairs or 0)) / info.edges if info.closed_pairs else n
            rows.append([total, tm["roadmap_s"], tm["search_s"], tm["topology_s"], tm["refine_s"],
                         len(res.waypoints), rm_obj, res.objective, bound, pairs, peak_gib(), res.success])
            if info.far_field_tol is not None and n < args.exact_below:
                t = time.perf_counter()
                ex = plan(scn, far_field_tol=0.0, max_points=args.max_points)
                exact_rows.append((res.objective, ex.objective, time.perf_counter() - t))
        med = np.median(np.array([r[:-1] for r in rows], dtype=float), axis=0)
        done = f"{sum(r[-1] for r in rows)}/{len(rows)}"
        print(f"{n:>7} {med[0]:>8.3f} {med[1]:>8.3f} {med[2]:>8.3f} {med[3]:>9.3f} {med[4]:>8.3f} "
              f"{int(med[5]):>7} {med[6]:>12.6g} {med[7]:>16.10g} {med[8]:>10.2e} {med[9]:>10.0f} {med[10]:>8.2f} "
              f"{done:>9}")
        for split, exact, secs in exact_rows:
            print(f"        exact everywhere: objective {exact:.12g} ({secs:.1f} s); with the split {split:.12g}, "
                  f"relative difference {(split - exact) / exact:+.2e}")


if __name__ == "__main__":
    main()
