"""Chains of in-flight edits: every ``Planner.replan`` against a fresh plan of its scenario.

For each size, ``--fields`` random fields (density 0.3125, start and goal outside two
opposite corners, λ = 1; a third of the threats passive) are planned once, then edited
``--steps`` times in a row, each replan warm from the last: a pop-up near the route
(30-70 % along it) with the vehicle moved 5 % on, the threat nearest the route gone, a
random threat moved, the vehicle moved 2 % on. The threat-edit replans run on roadmaps
derived from the last one (``planning/roadmap_edit``) until it is rebuilt.

Prints per size: replans, how many ended above the fresh plan by more than 1e-5
(relative) and how many below it, the largest relative excess, how many did not
converge where the fresh plan did (and of those, how many found the better route), and
how many ran on a derived roadmap.

Usage: python benchmarks/replan_chains.py [--sizes 20 100 300] [--fields 10] [--steps 12]
"""

from __future__ import annotations

import argparse
import os
import platform

import numpy as np

from routeplan import Constraints, Planner, Scenario, Threat, plan

KINDS = ("popup", "remove", "move", "advance")


def field(n, seed):
    rng = np.random.default_rng(seed)
    side = np.sqrt(n / 0.3125)
    threats = [Threat(f"R{i}", rng.uniform(0, side, 2), float(rng.uniform(0.5, 2)),
                      "radar" if i % 3 else "passive") for i in range(n)]
    m = 0.1 * side
    return Scenario(threats, start=(-m, -m), goal=(side + m, side + m),
                    bounds=(-2 * m, -2 * m, side + 2 * m, side + 2 * m), constraints=Constraints(length_price=1.0))


def along(w, share):
    seg = np.hypot(*np.diff(w, axis=0).T)
    cum = np.concatenate([[0], np.cumsum(seg)])
    j = int(np.clip(np.searchsorted(cum, share * cum[-1]) - 1, 0, len(seg) - 1))
    return w[j] + (share * cum[-1] - cum[j]) / seg[j] * (w[j + 1] - w[j])


def edit(rng, planner, kind, step):
    w = planner.result.waypoints
    threats = planner.scenario.threats
    if kind == "advance":
        return dict(position=along(w, 0.02))
    if kind == "popup":
        q = along(w, rng.uniform(0.3, 0.7)) + rng.normal(0, 0.3, 2)
        return dict(position=along(w, 0.05), add_threats=[Threat(f"POP{step}", q, float(rng.uniform(0.5, 2)))])
    if kind == "remove":
        d = [np.min(np.hypot(*(w - t.position).T)) for t in threats]
        return dict(remove_threats=[threats[int(np.argmin(d))].id])
    t = threats[int(rng.integers(len(threats)))]
    return dict(move_threats={t.id: t.position + rng.normal(0, 0.5, 2)})


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 100, 300])
    ap.add_argument("--fields", type=int, default=10)
    ap.add_argument("--steps", type=int, default=12)
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores; {args.fields} fields x {args.steps} edits in a row")
    print(f"{'threats':>7} {'replans':>7} {'above':>5} {'below':>5} {'worst excess':>12} {'not conv.':>9} "
          f"{'of them better':>14} {'derived':>7}")
    for n in args.sizes:
        total = above = below = lost = lost_better = derived = 0
        worst = -np.inf
        for f in range(args.fields):
            rng = np.random.default_rng(500 + f)
            planner = Planner(field(n, 300 + f))
            planner.plan()
            for step in range(args.steps):
                kind = "popup" if step % 3 == 0 else KINDS[step % 4]
                warm = planner.replan(**edit(rng, planner, kind, step))
                ref = plan(planner.scenario)
                d = (warm.objective - ref.objective) / ref.objective
                total += 1
                worst = max(worst, d)
                above += d > 1e-5
                below += d < -1e-5
                if ref.success and not warm.success:
                    lost += 1
                    lost_better += d < -1e-5
                frame = getattr(getattr(planner, "_roadmap", None), "frame", None)
                derived += kind != "advance" and frame is not None and frame.edits > 0
        print(f"{n:>7} {total:>7} {above:>5} {below:>5} {worst:>+12.1e} {lost:>9} {lost_better:>14} {derived:>7}")


if __name__ == "__main__":
    main()
