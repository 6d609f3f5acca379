"""Does ``success`` mean what it says? Degenerate but valid scenarios against a reference.

Each scenario (no threats, one threat near or far, collinear rows, coincident-looking
pairs, passive sensors only, tiny and large length prices, no-fly zones, start or goal
close to a site, …) is planned, and checked against the plan's own global check
(``verify=True``: fast marching polished by the refiner, an independent route). Counts:
plans reporting success and within the tolerance of the check (true), reporting
success but more than the tolerance worse than the check (a lie), not reporting
success yet within it (conservative), and neither.

Usage: python benchmarks/status_honesty.py [--tol 1e-5]
"""

from __future__ import annotations

import argparse
import math
import warnings

import numpy as np

from routeplan import Constraints, NoFlyZone, Scenario, Threat, load_scenario, plan
from routeplan.errors import RouteplanError


def cases():
    out = {}
    out["no threats"] = Scenario([], (0, 0), (3, 1), bounds=(-2, -2, 5, 3))
    out["no threats, lambda 0"] = Scenario([], (0, 0), (3, 1), bounds=(-2, -2, 5, 3),
                                           constraints=Constraints(length_price=0.0))
    for d in (0.05, 0.3, 3.0, 30.0):
        out[f"one radar at {d} off the line"] = Scenario([Threat("R", (1.5, d))], (0, 0), (3, 0),
                                                         constraints=Constraints(length_price=1.0))
    for n in (2, 3, 6):
        xs = np.linspace(0.5, 2.5, n)
        out[f"{n} radars on the line"] = Scenario([Threat(f"R{i}", (x, 0.0)) for i, x in enumerate(xs)],
                                                  (0, 0), (3, 0), constraints=Constraints(length_price=1.0))
        out[f"{n} radars across the line"] = Scenario(
            [Threat(f"R{i}", (1.5, y)) for i, y in enumerate(np.linspace(-1, 1, n))], (0, 0), (3, 0.1),
            constraints=Constraints(length_price=1.0))
    out["twin radars 1e-6 apart"] = Scenario([Threat("A", (1.5, 0.5)), Threat("B", (1.5, 0.5 + 1e-6))], (0, 0),
                                             (3, 0), constraints=Constraints(length_price=0.5))
    out["start 1e-3 from a radar"] = Scenario([Threat("R", (0.001, 0.0))], (0, 0), (3, 1),
                                              constraints=Constraints(length_price=1.0))
    out["goal 1e-2 from a passive"] = Scenario([Threat("P", (3.0, 1.01), kind="passive")], (0, 0), (3, 1),
                                               constraints=Constraints(length_price=0.2))
    out["passive only"] = Scenario([Threat(f"P{i}", p, kind="passive") for i, p in
                                    enumerate([(1, 1), (2, -1), (1.5, 0.2)])], (0, 0), (3, 0),
                                   constraints=Constraints(length_price=0.3))
    for lam in (1e-6, 1e-2, 1e2, 1e6):
        out[f"lambda {lam:g}"] = Scenario([Threat("R", (1.5, 0.4)), Threat("S", (2.2, -0.5), 2.0)], (0, 0), (3, 0),
                                          constraints=Constraints(length_price=lam))
    out["power 1e-9 and 1e9"] = Scenario([Threat("W", (1.5, 0.2), 1e-9), Threat("S", (1.5, -1.5), 1e9)], (0, 0),
                                         (3, 0), constraints=Constraints(length_price=1.0))
    out["keep-out discs"] = Scenario([Threat("R", (1.5, 0.0), keep_out=0.4), Threat("S", (1.0, 1.0), keep_out=0.2)],
                                     (0, 0), (3, 0), constraints=Constraints(length_price=1.0))
    out["zone across the line"] = Scenario([Threat("R", (1.5, 1.5))], (0, 0), (3, 0), bounds=(-1, -3, 4, 3),
                                           no_fly=[NoFlyZone("Z", [(1, -1), (2, -1), (2, 1), (1, 1)])],
                                           constraints=Constraints(length_price=1.0))
    out["touching zones"] = Scenario([Threat("R", (1.5, 2.0))], (0, 0), (3, 0), bounds=(-1, -3, 4, 3),
                                     no_fly=[NoFlyZone("A", [(1, -1), (1.5, -1), (1.5, 1), (1, 1)]),
                                             NoFlyZone("B", [(1.5, -1), (2, -1), (2, 1), (1.5, 1)])],
                                     constraints=Constraints(length_price=1.0))
    out["far bounds"] = Scenario([Threat("R", (1.5, 0.3))], (0, 0), (3, 0), bounds=(-300, -300, 300, 300),
                                 constraints=Constraints(length_price=0.1))
    out["offset 1e6"] = Scenario([Threat("R", (1e6 + 1.5, 1e6 + 0.3))], (1e6, 1e6), (1e6 + 3, 1e6),
                                 constraints=Constraints(length_price=1.0))
    for r0, rf, th in ((1, 1, 5), (1, 1, 59), (0.2, 5, 30), (5, 0.2, 30)):
        t = math.radians(th)
        out[f"single radar {r0}, {rf}, {th} deg"] = Scenario([Threat("R", (0, 0))], (r0, 0),
                                                             (rf * math.cos(t), rf * math.sin(t)))
    for name in ("single_radar_45", "two_radars_bisector", "two_radars_offset", "minimax_trap", "unequal_pair",
                 "mixed_radar_passive", "no_fly_corridor", "random_field_20"):
        out[f"bundled {name}"] = load_scenario(f"scenarios/{name}.yaml")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tol", type=float, default=1e-5)
    args = ap.parse_args()
    counts = {"true": 0, "lie": 0, "conservative": 0, "neither": 0, "no route": 0}
    rows = []
    for name, scn in cases().items():
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                plain = plan(scn)
                checked = plan(scn, verify=True)
        except RouteplanError as exc:
            counts["no route"] += 1
            rows.append((name, "no route", str(exc)[:60]))
            continue
        if checked.verification.message:
            counts["no check"] = counts.get("no check", 0) + 1
            rows.append((name, "no check", checked.verification.message[:60]))
            continue
        ratio = checked.verification.ratio  # the plan (deterministic: the same as plain) over the check
        within = ratio <= 1 + args.tol
        key = ("true" if within else "lie") if plain.success else ("conservative" if within else "neither")
        counts[key] += 1
        rows.append((name, key, f"{plain.status.name.lower():<15} plan / check {ratio:.8f}"))
    for name, key, what in rows:
        print(f"{name:<38} {key:<13} {what}")
    print(", ".join(f"{k} {v}" for k, v in counts.items()), f"(of {len(rows)})")


if __name__ == "__main__":
    main()
