"""Every method against the fast-marching reference: objective ratio and time.

Fields: ``--fields`` seeded random fields of 20 radars (``random_field(20, seed)`` of
``plan_scaling.py``, λ = 1) and the bundled scenarios. For each method: the median and
worst objective ratio to ``fmm`` (grid 401, polished by the refiner), and the median
time. A ratio below 1 means the method beat the reference. Routes that break the
scenario's ``max_length`` are counted apart (grid and minimax ignore it).

Then fast marching's own estimate of the optimum (the travel time at the start) and the
polished objective against the grid size, with times (eikonal solve: best of 3;
``refined``: best of 5; the whole fmm method: one run), on ``single_radar_45`` and
``random_field_20`` (``--convergence-only`` runs just this part).

Usage: python benchmarks/compare_methods.py [--fields 50] [--skip-convergence | --convergence-only]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import warnings
from pathlib import Path

import numpy as np
from exposure_kernel import best_time
from plan_scaling import random_field

from routeplan import Scenario, load_scenario, plan
from routeplan.io.scenario import load_any
from routeplan.errors import RouteplanError

METHODS = ["refined", "roadmap", "straight", "minimax", "grid", "fmm"]
ROOT = Path(__file__).resolve().parent.parent


def run(scn):
    """method -> (objective, seconds, feasible, failed)."""
    out = {}
    for m in METHODS:
        t = time.perf_counter()
        try:
            res = plan(scn, method=m)
        except RouteplanError:
            out[m] = (float("nan"), time.perf_counter() - t, False, True)
            continue
        ok = scn.constraints.max_length is None or res.length <= scn.constraints.max_length * (1 + 1e-9)
        out[m] = (res.objective, time.perf_counter() - t, ok, False)
    return out


def table(rows, title):
    print(title)
    print(f"{'method':<9} {'median ratio':>13} {'worst ratio':>12} {'best ratio':>11} {'median time s':>14}"
          f" {'too long':>8} {'no route':>8}")
    for m in METHODS:
        ratio = np.array([r[m][0] / r["fmm"][0] for r in rows if r[m][2]])
        t = np.array([r[m][1] for r in rows])
        long_ = sum(not r[m][2] and not r[m][3] for r in rows)
        failed = sum(r[m][3] for r in rows)
        print(f"{m:<9} {np.median(ratio):>13.6f} {ratio.max():>12.6f} {ratio.min():>11.6f} {np.median(t):>14.3f}"
              f" {long_:>8} {failed:>8}")
    flown = [r for r in rows if r["minimax"][2]]
    better = sum(r["refined"][0] <= r["minimax"][0] * (1 + 1e-12) for r in flown)
    print(f"refined <= minimax on {better} of the {len(flown)} cases where minimax reached the goal "
          f"(it cycled on {sum(r['minimax'][3] for r in rows)})")


def convergence():
    print("fast-marching grid convergence (T = travel time at the start, fmm's own estimate)")
    print(f"{'scenario':<18} {'grid':>5} {'T':>12} {'polished':>12} {'fmm s':>8} {'total s':>8} {'refined':>12}"
          f" {'refined s':>9}")
    from routeplan.baselines.fmm import travel_time_field

    for name in ("single_radar_45", "random_field_20"):
        scn = load_scenario(ROOT / "scenarios" / f"{name}.yaml")
        ref = plan(scn)
        t_ref = best_time(lambda: plan(scn), 5)
        for grid in (101, 201, 401, 801, 1601):
            t_fmm = best_time(lambda: travel_time_field(scn, grid), 3)
            t = time.perf_counter()
            res = plan(scn, method="fmm", grid=grid)
            t_all = time.perf_counter() - t
            print(f"{name:<18} {grid:>5} {res.info.travel_time:>12.7f} {res.objective:>12.7f} "
                  f"{t_fmm:>8.2f} {t_all:>8.2f} {ref.objective:>12.7f} {t_ref:>9.3f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fields", type=int, default=50)
    ap.add_argument("--skip-convergence", action="store_true")
    ap.add_argument("--convergence-only", action="store_true")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores")
    plan(random_field(10, 99))  # warm-up
    if args.convergence_only:
        convergence()
        return
    fields = [run(random_field(20, seed)) for seed in range(args.fields)]
    table(fields, f"{args.fields} random fields of 20 radars (lambda = 1): objective / fmm objective")
    scenarios = [load_any(p) for p in sorted((ROOT / "scenarios").glob("*.yaml"))]
    bundled = [run(s) for s in scenarios if isinstance(s, Scenario)]  # not the rendezvous
    table(bundled, f"{len(bundled)} bundled scenarios")
    if not args.skip_convergence:
        convergence()


if __name__ == "__main__":
    main()
