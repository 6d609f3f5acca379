"""A flight that replans at each pop-up threat (run from the repository root): writes
docs/replanning/replan_flight.png.

The vehicle flies the plan of scenarios/random_field_20.yaml; three times, after a
quarter of what is left of its route, a radar pops up near the route ahead and the
vehicle replans from where it is with ``Planner.replan`` (warm-started); each replan is
checked against a fresh plan of the same scenario. The figure shows the flown path,
each abandoned remainder and the pop-up threats.
"""

import dataclasses
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from routeplan import Planner, Threat, load_scenario, plan  # noqa: E402
from routeplan.plotting import plot_scenario  # noqa: E402

OUT = Path("docs/replanning")


def along(w, share):
    seg = np.hypot(*np.diff(w, axis=0).T)
    cum = np.concatenate([[0], np.cumsum(seg)])
    s = share * cum[-1]
    j = int(np.clip(np.searchsorted(cum, s) - 1, 0, len(seg) - 1))
    return w[j] + (s - cum[j]) / seg[j] * (w[j + 1] - w[j]), j


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    scn = load_scenario("scenarios/random_field_20.yaml")
    planner = Planner(scn)
    first = planner.plan()
    flown = [first.waypoints[0]]
    remainders, pops, lines, turns = [first.waypoints], [], [], []
    route = first.waypoints
    offsets = [(0.6, -0.4), (-0.5, 0.5), (0.4, 0.6)]
    for k, off in enumerate(offsets):
        # fly a quarter of what is left; a radar pops up a little further along
        here, j = along(route, 0.25)
        flown.extend(route[1:j + 1])
        flown.append(here)
        turns.append(here)
        ahead, _ = along(route, 0.55)
        threat = Threat(f"POP{k + 1}", ahead + np.array(off), 1.5)
        res = planner.replan(position=here, add_threats=[threat])
        fresh = plan(planner.scenario)
        lines.append(f"pop-up {k + 1}: replan {1e3 * res.timings['total_s']:.0f} ms, objective {res.objective:.6f}"
                     f" (fresh plan {fresh.objective:.6f}, {1e3 * fresh.timings['total_s']:.0f} ms)")
        pops.append(threat.position)
        remainders.append(res.waypoints)
        route = res.waypoints
    flown.extend(route[1:])
    flown = np.array(flown)
    fig, ax = plt.subplots(figsize=(8, 7))
    plot_scenario(dataclasses.replace(planner.scenario, start=scn.start), ax=ax)  # every threat, the first start
    for i, r in enumerate(remainders[:-1]):
        ax.plot(r[:, 0], r[:, 1], "--", color="#bbbbbb", lw=1.0, zorder=5,
                label="plan before the next pop-up" if i == 0 else None)
    ax.plot(flown[:, 0], flown[:, 1], "-", color="#00a0ff", lw=2.2, zorder=6, label="flown, replanning at each pop-up")
    ax.plot(*np.array(turns).T, "o", ms=5, color="white", mec="#00a0ff", zorder=7, label="replanned here")
    for k, p in enumerate(pops):
        ax.annotate(f"pop-up {k + 1}", p, xytext=(6, -12), textcoords="offset points", color="white", fontsize=9,
                    zorder=8, annotation_clip=False)
    ax.set_title("In-flight replanning: Planner.replan at three pop-up radars")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "replan_flight.png", dpi=110)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
