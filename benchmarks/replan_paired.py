"""Replans and fresh plans of this tree against another commit's, paired in one process.

On a VM whose speed drifts by 1.5 × within minutes, two runs of ``replan_latency.py``
an hour apart do not compare. Here the other commit's package is unpacked (``git
archive``) as ``routeplan_old`` beside this tree's, both plan the same fields
(``plan_scaling.random_field``), and every job, a replan after one edit of
``replan_latency.edit`` or a fresh plan, is timed with each package in turn, best of
``--reps``. The table gives both medians, the median of the per-job ratios (new / old),
how many jobs ended with a different objective (0 when the change keeps every plan's
numbers), and the largest relative difference of the objectives (new − old, over old;
negative when the new tree found the cheaper route).

Usage: python benchmarks/replan_paired.py --old <commit> [--sizes 20 100] [--fields 5] [--reps 3]
"""

from __future__ import annotations

import argparse
import copy
import io
import os
import platform
import subprocess
import sys
import tarfile
import tempfile
import time

import numpy as np

from plan_scaling import random_field
from replan_latency import edit
import routeplan as new_pkg

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def old_package(commit, folder):
    """The package at ``commit`` importable as ``routeplan_old`` (unpacked into ``folder``)."""
    tar = subprocess.run(["git", "-C", ROOT, "archive", commit, "routeplan"], check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(tar)) as t:
        t.extractall(folder, filter="data")
    os.rename(os.path.join(folder, "routeplan"), os.path.join(folder, "routeplan_old"))
    init = os.path.join(folder, "routeplan_old", "__init__.py")
    with open(init) as fh:  # its aliases of old module names point into itself
        text = fh.read().replace('"routeplan.', '"routeplan_old.')
    with open(init, "w") as fh:
        fh.write(text)
    sys.path.insert(0, folder)
    import routeplan_old

    return routeplan_old


def converted(scn, pkg):
    """Scenario ``scn`` (this tree's) built with package ``pkg``."""
    threats = [pkg.Threat(t.id, t.position, t.power) for t in scn.threats]
    return pkg.Scenario(threats, start=scn.start, goal=scn.goal, bounds=scn.bounds,
                        constraints=pkg.Constraints(length_price=scn.length_price), name=scn.name)


def converted_edit(e, pkg):
    """Edit ``e`` (``replan``'s keyword arguments) with its new threats built with ``pkg``."""
    out = dict(e)
    if "add_threats" in e:
        out["add_threats"] = [pkg.Threat(t.id, t.position, t.power) for t in e["add_threats"]]
    return out


def best_of(reps, fn):
    """``(least time of reps calls, the last call's result)``."""
    times, out = [], None
    for _ in range(reps):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def row(label, pairs, objectives):
    a, b = np.array(pairs).T
    old, new = np.array(objectives).T
    rel = (new - old) / np.abs(old)
    worst = rel[np.argmax(np.abs(rel))]
    print(f"{label:>16} {1e3 * np.median(a):>9.1f} {1e3 * np.median(b):>9.1f} {np.median(b / a):>9.3f} "
          f"{int(np.sum(new != old)):>9} {worst:>+12.1e}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", required=True, help="the commit to compare against")
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 100])
    ap.add_argument("--fields", type=int, default=5)
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        old_pkg = old_package(args.old, folder)
        print(f"machine: {platform.machine()}, {os.cpu_count()} cores; old = {args.old}; "
              f"{args.fields} fields x 4 edits per kind, best of {args.reps}")
        for pkg in (old_pkg, new_pkg):
            pkg.Planner(converted(random_field(10, 99), pkg)).plan()  # warm-up
        print(f"{'threats / job':>16} {'old ms':>9} {'new ms':>9} {'new/old':>9} {'differing':>9} {'max rel diff':>12}")
        for n in args.sizes:
            fresh, fresh_obj = [], []
            pairs = {"popup": [], "remove": []}
            objs = {kind: [] for kind in pairs}
            for f in range(args.fields):
                scn = random_field(n, f)
                bases = [pkg.Planner(converted(scn, pkg)) for pkg in (old_pkg, new_pkg)]
                runs = [best_of(args.reps, base.plan) for base in bases]
                fresh.append((runs[0][0], runs[1][0]))
                fresh_obj.append((runs[0][1].objective, runs[1][1].objective))
                for kind in pairs:
                    rng = np.random.default_rng(1000 * n + f)
                    for _ in range(4):
                        e = edit(kind, bases[1], rng)
                        edits = (converted_edit(e, old_pkg), e)
                        timed = [best_of(args.reps, lambda b=b, x=x: copy.copy(b).replan(**x))
                                 for b, x in zip(bases, edits)]
                        pairs[kind].append((timed[0][0], timed[1][0]))
                        objs[kind].append((timed[0][1].objective, timed[1][1].objective))
            row(f"{n} fresh", fresh, fresh_obj)
            for kind in pairs:
                row(f"{n} {kind}", pairs[kind], objs[kind])


if __name__ == "__main__":
    main()
