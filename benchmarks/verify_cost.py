"""What the global check (``plan(..., verify=True)``) costs, and what it finds.

Random fields of ``plan_scaling.py`` (density of ``random_field_20``, λ = 1): each is
planned without and with the check; printed per size: the median plan time, the
median extra time of the check, the worst plan / check objective ratio and how many
plans the check replaced.

Usage: python benchmarks/verify_cost.py [--sizes 20 100] [--seeds 10]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from plan_scaling import random_field

from routeplan import plan


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 100])
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores; medians over {args.seeds} seeded fields")
    plan(random_field(10, 99), verify=True)  # warm-up
    print(f"{'radars':>7} {'plan s':>8} {'check s':>8} {'worst plan/check':>17} {'replaced':>9}")
    for n in args.sizes:
        rows = []
        for seed in range(args.seeds):
            scn = random_field(n, seed)
            t = time.perf_counter()
            plan(scn)
            t_plan = time.perf_counter() - t
            res = plan(scn, verify=True)
            rows.append((t_plan, res.timings["verify_s"], res.verification.ratio, res.verification.replaced))
        a = np.array(rows, dtype=float)
        print(f"{n:>7} {np.median(a[:, 0]):>8.3f} {np.median(a[:, 1]):>8.3f} {a[:, 2].max():>17.7f} "
              f"{int(a[:, 3].sum()):>9}")


if __name__ == "__main__":
    main()
