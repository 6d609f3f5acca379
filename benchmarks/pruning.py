"""Effect of the go-around / go-between pruning: time and objective, prune on vs off.

Usage: python benchmarks/pruning.py [--radars 20] [--seeds 6]
"""

from __future__ import annotations

import argparse
import time

from plan_scaling import random_field

from routeplan import plan


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--radars", type=int, default=20)
    ap.add_argument("--seeds", type=int, default=6)
    args = ap.parse_args()
    total = {True: 0.0, False: 0.0}
    print(f"{'seed':>4} {'t prune':>8} {'t no-prune':>10} {'obj prune':>12} {'obj no-prune':>12} {'ratio':>10} {'pruned':>6}")
    for seed in range(args.seeds):
        scn = random_field(args.radars, seed)
        out = {}
        for prune in (True, False):
            t = time.perf_counter()
            res = plan(scn, prune=prune)
            out[prune] = (time.perf_counter() - t, res.objective, res.info.pruned)
            total[prune] += out[prune][0]
        print(f"{seed:>4} {out[True][0]:>8.3f} {out[False][0]:>10.3f} {out[True][1]:>12.6f} {out[False][1]:>12.6f} "
              f"{out[True][1] / out[False][1]:>10.7f} {out[True][2]:>6}")
    print(f"total: prune {total[True]:.2f} s, no prune {total[False]:.2f} s")


if __name__ == "__main__":
    main()
