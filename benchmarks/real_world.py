"""Benchmark the real-world threat models: kernel accuracy, projection, planning time.

Parts (``--part``, default all):

* ``kernels``: the field's segment kernel at a height above the sites, clipped to range
  intervals, and masked by terrain, against 40-digit mpmath quadrature (generic and
  near-degenerate cases), and its gradients against central differences;
* ``projection``: the lat/lon ↔ local-plane round trip over a 1000 km theatre, and the
  plane's distances from its origin against WGS 84 geodesics;
* ``timing``: plain 2-D planning (``benchmarks/plan_scaling.py``'s fields) with this
  code, and with ``--baseline REV`` the same fields with the code of git revision REV,
  interleaved, median of ``--repeats`` runs each (the 10 % slowdown budget).

Usage: python benchmarks/real_world.py [--part kernels|projection|timing]
       [--baseline REV] [--sizes 20 100 1000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def _quad(a, b, p, law, dz=0.0, lo=0.0, hi=math.inf):
    sys.path.insert(0, str(ROOT))
    from tests.conftest import reference_field_exposure

    return float(reference_field_exposure(a, b, p, law, dz, lo, hi))


def kernels():
    from routeplan.core.field import ThreatField

    rng = np.random.default_rng(2026)
    rows = []

    def worst(field, a, b):
        got = field.segment_exposure(a, b, per_site=True)
        err = 0.0
        for i in range(len(a)):
            for j in range(len(field)):
                ref = field.powers[j] * _quad(a[i], b[i], field.sites[j], field.laws[j], field.offsets[j],
                                              field.min_range[j], field.max_range[j])
                err = max(err, abs(got[i, j] - ref) / ref if ref > 0 else abs(got[i, j]))
        return err

    n = 8
    sites = rng.normal(size=(n, 2))
    laws = rng.choice([4, 2], n)
    a, b = 1.3 * rng.normal(size=(40, 2)), 1.3 * rng.normal(size=(40, 2))
    rows.append(("height only (8 sites x 40 segments)",
                 worst(ThreatField(sites, np.ones(n), laws, rng.uniform(0.05, 0.6, n)), a, b), 1e-12))
    lo = np.where(rng.random(n) < 0.5, rng.uniform(0, 0.7, n), 0.0)
    rows.append(("height + min/max range",
                 worst(ThreatField(sites, np.ones(n), laws, rng.uniform(0, 0.6, n), lo, lo + rng.uniform(0.3, 2, n)),
                       a, b), 1e-12))
    p = np.array([[0.3, -0.2]])
    cases = {
        "pass at (1 - 1e-6) of the ring": (p + [[-3.0, 1.5 * (1 - 1e-6)]], p + [[3.0, 1.5 * (1 - 1e-6)]], 0.0, 0.0, 1.5),
        "end on the ring": (p + [[1.5, 0.0]], p + [[-0.5, 0.4]], 0.0, 0.0, 1.5),
        "height 1e-6 over the site": (p + [[-1.0, 1e-5]], p + [[1.0, 1e-5]], 1e-6, 0.0, math.inf),
        "straight over the site": (p + [[-1.0, 0.0]], p + [[1.2, 0.0]], 0.2, 0.0, 1.5),
        "2e4-long segment, range 2": (p + [[-1e4, 0.7]], p + [[1e4, 0.7]], 0.2, 0.0, 2.0),
    }
    for name, (aa, bb, dz, lo_r, hi_r) in cases.items():
        err = max(worst(ThreatField(p, [1.0], [law], [dz], [lo_r], [hi_r]), aa, bb) for law in (4, 2))
        rows.append((f"near-degenerate: {name}", err, 1e-9))
    # gradients against central differences
    fld = ThreatField(sites, np.ones(n), laws, rng.uniform(0, 0.6, n), lo, lo + rng.uniform(0.3, 2, n))
    _, ga, _ = fld.segment_exposure_grad(a, b)
    h, gerr = 1e-6, 0.0
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        num = (fld.segment_exposure(a + e, b) - fld.segment_exposure(a - e, b)) / (2 * h)
        gerr = max(gerr, float((np.abs(num - ga[:, k]) / (np.abs(ga).max(axis=1) + 1e-300)).max()))
    rows.append(("gradient vs central differences (ranges)", gerr, 1e-6))
    sys.path.insert(0, str(ROOT))
    from tests.test_terrain import _brute_visible, _masked_field

    mf = _masked_field()
    a2 = np.column_stack([rng.uniform(-0.5, 5.5, 30), rng.uniform(-2.5, 2.5, 30)])
    b2 = np.column_stack([rng.uniform(-0.5, 5.5, 30), rng.uniform(-2.5, 2.5, 30)])
    got = mf.segment_exposure(a2, b2)
    merr = 0.0
    for pa, pb, g in zip(a2, b2, got):
        want = sum(_quad(pa + s0 * (pb - pa), pa + s1 * (pb - pa), (0.0, 0.0), 4, 1.3, 0.0, 4.0)
                   for s0, s1 in _brute_visible(mf.terrain, (0.0, 0.0, 0.2), 1.5, pa, pb))
        merr = max(merr, abs(g - want) / max(want, 1e-300))
    rows.append(("terrain-masked segments (boundaries to 1e-7 DEM steps)", merr, 1e-6))
    mf = _masked_field(resolution=1e-11)
    a3 = np.column_stack([rng.uniform(0.3, 2.5, 12), rng.uniform(-2, 2, 12)])
    b3 = np.column_stack([rng.uniform(3.5, 5.5, 12), rng.uniform(-2, 2, 12)])
    _, ga, gb = mf.segment_exposure_grad(a3, b3)
    terr = 0.0
    for k in range(2):
        e = np.zeros(2)
        e[k] = 1e-5
        num = (mf.segment_exposure(a3 + e, b3) - mf.segment_exposure(a3 - e, b3)) / 2e-5
        terr = max(terr, float((np.abs(num - ga[:, k]) / np.maximum(np.abs(ga).max(1), np.abs(gb).max(1))).max()))
    rows.append(("masked gradient vs central differences (boundaries to 1e-11)", terr, 3e-5))
    print(f"{'case':<62} {'worst rel. error':>16} {'target':>8}")
    for name, err, target in rows:
        print(f"{name:<62} {err:16.2e} {target:8.0e}")


def projection():
    from pyproj import Geod

    from routeplan.core.geo import LocalFrame

    geod = Geod(ellps="WGS84")
    frame = LocalFrame((48.0, 11.0), "km")
    rng = np.random.default_rng(7)
    lat = 48.0 + rng.uniform(-4.5, 4.5, 100000)
    lon = 11.0 + rng.uniform(-6.7, 6.7, 100000)
    t = time.perf_counter()
    x, y = frame.to_local(lat, lon)
    lat2, lon2 = frame.to_geo(x, y)
    spent = time.perf_counter() - t
    _, _, miss = geod.inv(lon, lat, lon2, lat2)
    _, _, dist = geod.inv(np.full(lat.size, 11.0), np.full(lat.size, 48.0), lon, lat)
    derr = np.abs(np.hypot(x, y) * 1000 - dist)
    print(f"round trip over ±500 km (100 000 points): max miss {np.max(miss) * 1000:.3g} mm, "
          f"{spent * 1e6 / lat.size:.2f} µs per point both ways")
    print(f"distance from the origin vs WGS 84 geodesic: max error {derr.max() * 1000:.3g} mm "
          f"(over distances up to {dist.max() / 1000:.0f} km)")


_TIMER = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
sys.path.insert(0, sys.argv[2])
from plan_scaling import random_field
from routeplan import plan
plan(random_field(10, 99))
out = {}
for n in map(int, sys.argv[3].split(",")):
    times = []
    for seed in range(3):
        scn = random_field(n, seed)
        t = time.perf_counter(); plan(scn); times.append(time.perf_counter() - t)
    out[n] = sum(times)
print(json.dumps(out))
"""


def timing(baseline, sizes, repeats):
    bench = str(ROOT / "benchmarks")
    trees = {"this": str(ROOT)}
    tmp = None
    if baseline:
        tmp = tempfile.mkdtemp(prefix="routeplan-baseline-")
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", tmp, baseline], check=True,
                       capture_output=True)
        trees[baseline] = tmp
    runs = {name: [] for name in trees}
    try:
        for _ in range(repeats):
            for name, tree in trees.items():  # interleaved: the machine's drift hits both alike
                out = subprocess.run([sys.executable, "-c", _TIMER, tree, bench, ",".join(map(str, sizes))],
                                     check=True, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": tree})
                runs[name].append(json.loads(out.stdout.strip().splitlines()[-1]))
    finally:
        if tmp:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", tmp], capture_output=True)
    print(f"plain 2-D planning, 3 seeded fields per size, median of {repeats} runs (s for the 3 plans):")
    print(f"{'radars':>7} " + " ".join(f"{name:>12}" for name in trees) + ("  ratio" if baseline else ""))
    for n in sizes:
        med = {name: float(np.median([r[str(n)] for r in runs[name]])) for name in trees}
        ratio = f"  {med['this'] / med[baseline]:.3f}" if baseline else ""
        print(f"{n:>7} " + " ".join(f"{med[name]:12.3f}" for name in trees) + ratio)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=["kernels", "projection", "timing"], action="append")
    ap.add_argument("--baseline", default=None, help="git revision to time plain planning against")
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 100, 1000])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    parts = args.part or ["kernels", "projection", "timing"]
    if "kernels" in parts:
        kernels()
    if "projection" in parts:
        projection()
    if "timing" in parts:
        timing(args.baseline, args.sizes, args.repeats)


if __name__ == "__main__":
    main()
