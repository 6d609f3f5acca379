"""Flyable routes: arc-exposure accuracy, the objective against the turn radius, speed.

Prints three tables (recorded in benchmarks/RESULTS.md):

1. the closed-form arc exposure against 40-digit mpmath quadrature, generic arcs and
   sites at (1 ± 1e-6) of the arc's radius;
2. the flyable objective against R on bundled scenarios, beside the unconstrained plan
   (and the exact optimum of Theorem 3.3.1 for one radar), with the sampled curvature
   and the gap to an independent quadrature of the sampled path;
3. the time of flyable planning on random fields of 20 and 100 radars.

Run: ``python benchmarks/flyable.py [--quick]``.
"""

from __future__ import annotations

import argparse
import math
import platform
import statistics
import time
import warnings

import mpmath as mp
import numpy as np

import routeplan
from routeplan.core.analytic.single_radar import single_radar
from routeplan.core.arc_exposure import arc_exposure
from routeplan.model import Kinematics


def _quad(center, rho, start, sweep, site, law):
    with mp.workdps(40):
        cx, cy = (mp.mpf(float(v)) for v in center)
        sx, sy = (mp.mpf(float(v)) for v in site)
        rho = mp.mpf(float(rho))
        dist, phase = mp.sqrt((sx - cx) ** 2 + (sy - cy) ** 2), mp.atan2(sy - cy, sx - cx)
        lo, hi = sorted([mp.mpf(float(start)), mp.mpf(float(start)) + mp.mpf(float(sweep))])
        cuts, k = [lo], mp.ceil((lo - phase) / (mp.pi / 8))
        while phase + k * mp.pi / 8 < hi:
            cuts.append(phase + k * mp.pi / 8)
            k += 1
        cuts.append(hi)
        return float(mp.quad(lambda t: rho / (dist**2 + rho**2 - 2 * dist * rho * mp.cos(t - phase))
                             ** (mp.mpf(law) / 2), cuts))


def arc_accuracy(n):
    rng = np.random.default_rng(2026)
    rows = []
    for label, near in (("generic", False), ("site at (1 ± 1e-6) ρ", True)):
        for law in (4, 2):
            worst = 0.0
            for _ in range(n):
                c, rho, a0, sw = rng.normal(size=2), rng.uniform(0.2, 3), rng.uniform(-4, 4), rng.uniform(-7, 7)
                if near:
                    ang = rng.uniform(-4, 4)
                    site = c + rho * (1 + rng.choice([-1, 1]) * 1e-6) * np.array([math.cos(ang), math.sin(ang)])
                else:
                    site = rng.normal(size=2) * 3
                got = arc_exposure(c, rho, a0, sw, [site], 1.0, law)
                want = _quad(c, rho, a0, sw, site, law)
                worst = max(worst, abs(got - want) / want)
            rows.append((label, "radar 1/r⁴" if law == 4 else "passive 1/r²", n, worst))
    print("| arcs | law | cases | worst relative error |\n|---|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]:.2e} |")


def _menger_max(pts):
    gap = np.hypot(*np.diff(pts, axis=0).T)
    pts = pts[np.concatenate([[True], gap > 1e-6 * np.ptp(pts, axis=0).max()])]
    a, b, c = pts[:-2], pts[1:-1], pts[2:]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    la, lb, lc = (np.hypot(*(q - p).T) for p, q in ((a, b), (b, c), (a, c)))
    return float((2 * np.abs(cross) / (la * lb * lc)).max())


def _midpoint(path, scn):
    sites, powers, laws = scn.threat_arrays()

    def rule(step):
        pts = path.sample(step)
        mid, ds = 0.5 * (pts[1:] + pts[:-1]), np.hypot(*np.diff(pts, axis=0).T)
        r = np.hypot(mid[:, None, 0] - sites[None, :, 0], mid[:, None, 1] - sites[None, :, 1])
        return float((ds[:, None] * powers / r**laws).sum())
    h = path.length / 4000
    return (4 * rule(h) - rule(2 * h)) / 3


def radius_table(fractions):
    print("| scenario | R / L | status | flyable objective | unconstrained | flyable / unconstrained − 1 "
          "| exact optimum | max curvature × R | exposure vs quadrature | corners | time (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name in ("single_radar_45", "two_radars_offset", "random_field_20"):
        scn = routeplan.load_scenario(f"scenarios/{name}.yaml")
        base = routeplan.plan(scn)
        exact = single_radar(1.0, 1.0, math.pi / 4).cost if name == "single_radar_45" else None
        for f in fractions:
            radius = f * base.length
            t0 = time.perf_counter()
            res = routeplan.plan(scn.replace(vehicle=Kinematics(radius)))
            spent = time.perf_counter() - t0
            kappa = _menger_max(res.flight.sample(radius / 20)) * radius
            quad = abs(res.exposure / _midpoint(res.flight, scn) - 1)
            print(f"| {name} | {f:g} | {res.status.name.lower()} | {res.objective:.10g} | {base.objective:.10g} "
                  f"| {res.objective / base.objective - 1:+.2e} | {'' if exact is None else f'{exact:.10g}'} "
                  f"| {kappa:.12f} | {quad:.1e} | {res.flyable.corners} | {spent:.2f} |")


def _field(n, rng):
    threats = [routeplan.Threat(f"R{i}", rng.uniform(-9, 9, 2), rng.uniform(0.5, 1.5)) for i in range(n)]
    return routeplan.Scenario(threats, (-10.0, -10.0), (10.0, 10.0), bounds=(-12, -12, 12, 12))


def speed(sizes, fields):
    print("| radars | fields | R | plan (s), median | flyable stage (s), median | flyable / free objective − 1, "
          "median | flyable stage converged | free plan converged |")
    print("|---|---|---|---|---|---|---|---|")
    rng = np.random.default_rng(7)
    for n in sizes:
        totals, stages, gaps, ok, free_ok = [], [], [], 0, 0
        for _ in range(fields):
            scn = _field(n, rng)
            try:
                free = routeplan.plan(scn)
                res = routeplan.plan(scn.replace(vehicle=Kinematics(1.0)))
            except routeplan.errors.RouteplanError:
                continue
            totals.append(res.timings["total_s"])
            stages.append(res.timings["flyable_s"])
            gaps.append(res.objective / free.objective - 1)
            ok += "not converged" not in res.message.rsplit("flyable", 1)[-1]
            free_ok += free.success
        print(f"| {n} | {len(totals)} | 1.0 | {statistics.median(totals):.2f} | {statistics.median(stages):.2f} "
              f"| {statistics.median(gaps):+.2e} | {ok}/{len(totals)} | {free_ok}/{len(totals)} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer cases")
    ap.add_argument("--part", choices=("all", "arcs", "radius", "speed"), default="all")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    print(f"machine: {platform.machine()}, Python {platform.python_version()}, numpy {np.__version__}\n")
    if args.part in ("all", "arcs"):
        arc_accuracy(20 if args.quick else 100)
        print()
    if args.part in ("all", "radius"):
        radius_table((0.2, 0.05) if args.quick else (0.5, 0.2, 0.1, 0.05, 0.02, 0.005))
        print()
    if args.part in ("all", "speed"):
        speed((20, 100), 2 if args.quick else 5)


if __name__ == "__main__":
    main()
