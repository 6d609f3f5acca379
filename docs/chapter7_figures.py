"""Recompute the seed's Chapter VII figures (Figs. 7.3, 7.5, 7.9, 7.17–7.21) and the
flyable-plan picture under docs/chapter7/ (run from the repository root)."""

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from routeplan import atr  # noqa: E402
from routeplan.flight import Pose  # noqa: E402
from routeplan.flight.min_time import min_time_to_point, min_time_to_target_circle  # noqa: E402
from routeplan.plotting import plot_flight  # noqa: E402

OUT = Path("docs/chapter7")


def _save(fig, name):
    OUT.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(OUT / name, dpi=110)
    plt.close(fig)


def fig_7_3():
    """Average two-look probability against the change of aspect Δ, a/b = 1/2."""
    a, b = 1.0, 2.0
    d = np.linspace(0, math.pi / 2, 400)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for model, style in (("printed", "--"), ("uniform", "-")):
        ax.plot(np.degrees(d), [atr.second_look_average(x, a, b, model) for x in d], style,
                label=f"{model}: Δ* = {math.degrees(atr.best_second_look(a, b, model).delta):.4f}°")
        best = atr.best_second_look(a, b, model)
        ax.plot([math.degrees(best.delta)], [best.probability], "o")
    ax.set_xlabel("change of aspect angle Δ (deg)")
    ax.set_ylabel("average probability after two looks")
    ax.set_title("Fig. 7.3 recomputed, a/b = 1/2: the seed's first-quadrant form (printed)\n"
                 "against the true ρ averaged over a uniform orientation", fontsize=9)
    ax.legend(fontsize=8)
    _save(fig, "fig_7_3_second_look.png")


def fig_7_5():
    """Average two-look probability when the first aspect is known (Sec. 7.3.1)."""
    r = np.linspace(0.01, 10, 400)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    ax.plot(r, atr.feedback_two_look_average(r), label="P̄(r) = 2/π + (1 − 2/π)·√(r²+1)/(r+1)")
    ax.plot(r, [atr.best_second_look(1.0, x).probability for x in r], "--", label="no feedback (uniform, best Δ)")
    ax.set_xlabel("aspect ratio r = b/a")
    ax.set_ylabel("average classification probability")
    ax.set_title("Fig. 7.5 recomputed: two looks, first aspect known", fontsize=9)
    ax.legend(fontsize=8)
    _save(fig, "fig_7_5_feedback.png")


def fig_7_9():
    """Swerve to a point inside the right turn circle (seed frame: left circle at the origin)."""
    fig, ax = plt.subplots(figsize=(6, 5))
    d, phi = 2.2, 0.2
    target = d * np.array([math.cos(phi), math.sin(phi)])
    path = min_time_to_point(Pose(1.0, 0.0, math.pi / 2), target, 1.0)
    plot_flight(path, ax=ax, target=target)
    ax.set_title(f"Fig. 7.9 recomputed: {path.case} {path.word}, d/R = {d}, φ = {math.degrees(phi):.1f}°\n"
                 f"left turn {math.degrees(path.segments[0][1]):.2f}°, right turn "
                 f"{math.degrees(path.segments[1][1]):.2f}° (2π − α, not 2π − β)", fontsize=9)
    _save(fig, "fig_7_9_swerve.png")


def fig_7_17_to_7_21():
    """Target-circle entries: turn and dash (7.17), the region of Eq. (7.14) (7.19),
    the swerve (7.20, 7.21) and a start inside the target circle (Thm 7.5.1 fails)."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 9))
    cases = [((0.0, 0.0, math.pi / 2), (4.0, 1.0), 1.2, "Fig. 7.17: outside the critical circle"),
             ((0.0, 0.0, math.pi / 2), (1.6, 0.3), 0.5, "Figs. 7.20/7.21: inside the critical circle"),
             ((0.0, 0.0, 0.3), (0.4, 0.3), 1.5, "start inside the target circle (exact)")]
    for ax, (start, target, nu, title) in zip(axes.flat, cases):
        path = min_time_to_target_circle(start, target, 1.0, nu)
        plot_flight(path, ax=ax, target=target, nu=nu)
        ax.set_title(f"{title}\n{path.case}, length {path.length:.5g}", fontsize=9)
    ax = axes.flat[3]
    phi = np.linspace(-math.pi / 2, math.pi / 2, 500)
    for nu in (0.5, 1.0, 1.5, 2.0):
        disc = 4 * np.cos(phi) ** 2 + nu**2 - 3
        ok = disc >= 0
        hi = 2 * np.cos(phi) + np.sqrt(np.where(ok, disc, np.nan))
        lo = np.maximum(0, 2 * np.cos(phi) - np.sqrt(np.where(ok, disc, np.nan)))
        line, = ax.plot(np.degrees(phi), hi, label=f"ν/R = {nu}")
        ax.plot(np.degrees(phi), lo, color=line.get_color(), ls="--")
    ax.set_xlabel("φ (deg)")
    ax.set_ylabel("d/R")
    ax.set_title("Fig. 7.19: Eq. (7.14), P_f inside the critical circle\n(solid upper, dashed lower bound)",
                 fontsize=9)
    ax.legend(fontsize=8)
    _save(fig, "fig_7_17_to_7_21_target_circle.png")


def flyable_plan():
    """A bundled scenario planned with a turn radius and headings, over the free plan."""
    from routeplan import load_scenario, plan
    from routeplan.model import Kinematics
    from routeplan.plotting import plot_plan, plot_route

    scn = load_scenario("scenarios/two_radars_offset.yaml")
    free = plan(scn)
    flown = plan(scn.replace(vehicle=Kinematics(0.12 * free.length, math.radians(120.0), math.radians(-45.0))))
    fig, ax = plt.subplots(figsize=(8, 6.5))
    plot_plan(flown, scn, ax=ax)
    plot_route(free.waypoints, ax=ax, color="white", lw=1.0, ls="--", label=f"unconstrained: {free.objective:.6g}")
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title(f"{scn.name}: flyable (R = {flown.flight.radius:.3g}, start 120°, goal −45°) "
                 f"{flown.objective:.6g}", fontsize=10)
    _save(fig, "plan_flyable_two_radars_offset.png")


if __name__ == "__main__":
    fig_7_3()
    fig_7_5()
    fig_7_9()
    fig_7_17_to_7_21()
    flyable_plan()
