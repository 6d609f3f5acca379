"""Does the planner's answer depend on inputs that cannot matter?

Random radar fields (``--sizes``, default 12 to 100 radars at the density of
``random_field_20``, powers uniform in [0.5, 2], λ = 1, start and goal at random
points of the field's grown boundary) are planned with bounds of ``--scales`` times
twice the field's half-width (1 = bounds twice the field's half-width about its
centre), start → goal and goal → start. Each plan is compared with a reference: fast
marching on a converged grid over the scale-1 bounds, polished by the refiner (the
optimum of a larger area can only be lower, so a ratio below 1 is allowed).

Printed per bounds scale: the median and worst ratio refined / reference, the share
of plans reporting ``CONVERGED``, the median planning time, and how many plans were
not offered the reference's topology among their candidates (the reference may still
be matched by a neighbouring topology of equal cost, e.g. one that winds around a
threat the route passes far from).

Usage: python benchmarks/robustness.py [--fields 30] [--sizes 12 20 30 50 100]
       [--scales 1 3 10] [--grid 801] [--workers 2]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from routeplan import Constraints, Scenario, Threat, plan

DENSITY = 0.3125


def field(n, seed):
    """Sites, powers, start, goal, centre and half-width of one random field."""
    rng = np.random.default_rng([n, seed])
    side = math.sqrt(n / DENSITY)
    sites = rng.uniform(0.0, side, (n, 2))
    powers = rng.uniform(0.5, 2.0, n)
    centre = np.full(2, side / 2)

    def edge_point(angle):
        # a point of the square of half-width 0.6 side about the centre, in direction angle
        d = np.array([math.cos(angle), math.sin(angle)])
        return centre + 0.6 * side * d / np.abs(d).max()

    a = rng.uniform(0, 2 * math.pi)
    b = a + math.pi + rng.uniform(-0.6, 0.6)
    return sites, powers, edge_point(a), edge_point(b), centre, 0.6 * side


def scenario(n, seed, scale, reverse=False):
    sites, powers, start, goal, centre, half = field(n, seed)
    if reverse:
        start, goal = goal, start
    h = 2.0 * half * scale
    threats = [Threat(f"R{i}", p, w) for i, (p, w) in enumerate(zip(sites, powers))]
    return Scenario(threats, start=start, goal=goal,
                    bounds=(centre[0] - h, centre[1] - h, centre[0] + h, centre[1] + h),
                    constraints=Constraints(length_price=1.0), name=f"field_{n}_{seed}_x{scale}")


def one(job):
    n, seed, scales, grid = job
    ref_res = plan(scenario(n, seed, 1), method="fmm", grid=grid)
    ref, ref_sig = ref_res.objective, ref_res.signature
    rows = []
    for scale in scales:
        for rev in (False, True):
            t = time.perf_counter()
            res = plan(scenario(n, seed, scale, rev))
            elapsed = time.perf_counter() - t
            # is the reference's topology among the candidates? (reversed routes wind the other way)
            want = tuple((i, -w) for i, w in ref_sig) if rev else ref_sig
            offered = any(c.signature == want for c in res.info.candidates)
            rows.append((n, seed, scale, rev, res.objective / ref, res.status.name, elapsed, offered))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fields", type=int, default=30)
    ap.add_argument("--sizes", type=int, nargs="+", default=[12, 20, 30, 50, 100])
    ap.add_argument("--scales", type=float, nargs="+", default=[1, 3, 10])
    ap.add_argument("--grid", type=int, default=801)
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--worst", type=int, default=5, help="list this many worst plans")
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores; {args.fields} fields, "
          f"sizes {args.sizes}, reference fmm grid {args.grid}")
    jobs = [(args.sizes[i % len(args.sizes)], i, args.scales, args.grid) for i in range(args.fields)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        rows = [r for rs in pool.map(one, jobs) for r in rs]
    print(f"{len(rows)} plans in {time.perf_counter() - t0:.1f} s")
    print(f"{'scale':>6} {'plans':>6} {'median ratio':>13} {'worst ratio':>12} {'converged':>10} {'median s':>9}"
          f" {'ref class absent':>17}")
    for scale in args.scales:
        sel = [r for r in rows if r[2] == scale]
        ratio = np.array([r[4] for r in sel])
        conv = np.mean([r[5] == "CONVERGED" for r in sel])
        absent = sum(not r[7] for r in sel)
        print(f"{scale:>6g} {len(sel):>6} {np.median(ratio):>13.7f} {ratio.max():>12.7f} {conv:>10.1%} "
              f"{np.median([r[6] for r in sel]):>9.3f} {absent:>17}")
    rev = {}
    for r in rows:
        rev.setdefault((r[0], r[1], r[2]), []).append(r[4])
    asym = max(abs(a / b - 1) for a, b in rev.values())
    print(f"largest start/goal reversal difference: {asym:.2e}")
    print("worst plans (radars, field, scale, reversed, ratio, status):")
    for r in sorted(rows, key=lambda r: -r[4])[:args.worst]:
        print(f"  {r[0]:>4} {r[1]:>4} {r[2]:>5g} {str(r[3]):>6} {r[4]:.7f} {r[5]}")


if __name__ == "__main__":
    main()
