"""Latency of ``Planner.replan`` against a fresh plan: pop-up threat, threat removed, vehicle advanced.

For each size, ``--fields`` random fields (as ``plan_scaling.py``: density 0.3125, start
and goal at opposite corners, λ = 1) are planned once with :class:`routeplan.Planner`;
then, per field, ``--edits`` replans of each kind from that plan:

* ``advance``: the vehicle moved 2 % of the route's length along it (column ``window``:
  the replans that re-optimised only the route's first waypoints, ``Planner._advance``);
* ``popup``: a threat (power 0.5–2) appears within 0.5 of the route, 30–70 % along it;
* ``remove``: the threat closest to the route is gone.

Each replan is timed, and the changed scenario is planned afresh (``plan``) for its
time and objective: the table gives median and 95th percentile of the replan time, the
fresh plan's median, and the largest relative difference of the objectives
(replan − fresh, negative when the warm start found the better route), and how many
replans and how many of their fresh plans did not converge (``success`` False: both
report it, e.g. on a pop-up so close to the route that 513 points do not resolve it),
and how many threat-edit replans ran on a roadmap derived from the last one
(``planning/roadmap_edit``; the others built it).

``--split`` adds, per size and edit, the median of each phase the replans report in
their ``timings`` (the edited scenario, the roadmap derived or built, the candidates and
seeds, the screen, the refinements; the rest of the call is the result's exact costs).

``--freeze-gc`` calls ``gc.freeze()`` after the warm-up plan, as an in-flight process
would: the objects alive then (numba's, scipy's: about 190 000) leave the garbage
collector's oldest generation, whose full collections otherwise cost about 0.1 s each
and land in whichever replan crosses the threshold (once in about 20 at 100 threats).

Usage: python benchmarks/replan_latency.py [--sizes 20 100 1000] [--fields 5] [--edits 4] [--freeze-gc] [--split]
"""

from __future__ import annotations

import argparse
import copy
import gc
import os
import platform
import time

import numpy as np

from plan_scaling import random_field
from routeplan import Planner, Threat, plan


def along(w, share):
    seg = np.hypot(*np.diff(w, axis=0).T)
    cum = np.concatenate([[0], np.cumsum(seg)])
    s = share * cum[-1]
    j = int(np.clip(np.searchsorted(cum, s) - 1, 0, len(seg) - 1))
    return w[j] + (s - cum[j]) / seg[j] * (w[j + 1] - w[j])


def edit(kind, planner, rng):
    w = planner.result.waypoints
    if kind == "advance":
        return dict(position=along(w, 0.02))
    if kind == "popup":
        q = along(w, rng.uniform(0.3, 0.7)) + rng.uniform(-0.5, 0.5, 2)
        return dict(add_threats=[Threat(f"POP{rng.integers(1 << 30)}", q, float(rng.uniform(0.5, 2.0)))])
    d = [float(np.min(np.hypot(*(w - t.position).T))) for t in planner.scenario.threats]
    return dict(remove_threats=[planner.scenario.threats[int(np.argmin(d))].id])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 100, 1000])
    ap.add_argument("--fields", type=int, default=5)
    ap.add_argument("--edits", type=int, default=4)
    ap.add_argument("--freeze-gc", action="store_true", help="gc.freeze() after the warm-up plan")
    ap.add_argument("--split", action="store_true", help="the median of each phase of the replans' timings")
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores; {args.fields} fields x {args.edits} edits per kind")
    Planner(random_field(10, 99)).plan()  # warm-up
    if args.freeze_gc:
        gc.freeze()
    print(f"garbage collector: {'frozen after the warm-up' if args.freeze_gc else 'as Python sets it'}")
    print(f"{'threats':>7} {'edit':>8} {'replan median ms':>16} {'p95 ms':>8} {'fresh median ms':>15} "
          f"{'max rel diff':>12} {'not converged':>13} {'fresh not conv.':>15} {'window':>6} {'derived':>7}")
    for n in args.sizes:
        for kind in ("advance", "popup", "remove"):
            times, fresh_t, diffs, bad, fresh_bad, window, derived, phases = [], [], [], 0, 0, 0, 0, []
            for f in range(args.fields):
                rng = np.random.default_rng(1000 * n + f)
                base = Planner(random_field(n, f))
                base.plan()
                for _ in range(args.edits):
                    p = copy.copy(base)  # the planned state, replanned once per edit
                    e = edit(kind, p, rng)
                    t = time.perf_counter()
                    res = p.replan(**e)
                    times.append(time.perf_counter() - t)
                    phases.append(res.timings)
                    t = time.perf_counter()
                    ref = plan(p.scenario)
                    fresh_t.append(time.perf_counter() - t)
                    diffs.append((res.objective - ref.objective) / ref.objective)
                    bad += not res.success
                    fresh_bad += not ref.success
                    window += "re-optimised" in res.message
                    frame = getattr(getattr(p, "_roadmap", None), "frame", None)
                    derived += kind != "advance" and frame is not None and frame.edits > 0
            worst = max(diffs, key=abs)
            print(f"{n:>7} {kind:>8} {1e3 * np.median(times):>16.1f} {1e3 * np.percentile(times, 95):>8.1f} "
                  f"{1e3 * np.median(fresh_t):>15.1f} {worst:>+12.1e} {bad:>13} {fresh_bad:>15} {window:>6} {derived:>7}")
            if args.split:
                print(" " * 17 + "phases, median ms: " + ", ".join(
                    f"{k[:-2]} {1e3 * np.median([t.get(k, 0.0) for t in phases]):.1f}"
                    for k in ("edit_s", "roadmap_s", "search_s", "topology_s", "refine_s", "total_s")))


if __name__ == "__main__":
    main()
