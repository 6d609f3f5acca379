"""Regenerate the figures under docs/ (run from the repository root)."""

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from routeplan import Scenario, Threat  # noqa: E402
from routeplan.core.analytic import single_radar  # noqa: E402
from routeplan.core.exposure import route_exposure  # noqa: E402
from routeplan.plotting import plot_exposure, plot_route, plot_threats  # noqa: E402


def single_radar_family(path="docs/single_radar_family.png"):
    """Theorem 3.3.1's optimal paths, R_o = R_f = 1, theta_f = 10..55 deg, on the exposure field."""
    fig, ax = plt.subplots(figsize=(7, 6))
    radar = [Threat("R", (0.0, 0.0))]
    bounds = (-0.6, -0.4, 2.2, 2.2)
    img = plot_exposure(radar, bounds, ax=ax)
    plot_threats(radar, ax=ax)
    cmap = plt.get_cmap("viridis")
    for i, deg in enumerate(range(10, 60, 5)):
        sol = single_radar(1.0, 1.0, math.radians(deg))
        pts = sol.points(400)
        check = route_exposure(pts, Scenario(radar, pts[0], pts[-1]))
        plot_route(pts, ax=ax, color=cmap(i / 9), lw=1.8,
                   label=f"θf = {deg}°: J* = {sol.cost:.4f}, l* = {sol.length:.3f}" if deg % 15 == 10 or deg == 55 else None)
        assert abs(check - sol.cost) < 1e-5 * sol.cost
    ax.set_xlim(bounds[0], bounds[2])
    ax.set_ylim(bounds[1], bounds[3])
    ax.set_title("Minimum-exposure paths past one radar (Theorem 3.3.1)\nR_o = R_f = 1, θf = 10° … 55°")
    fig.colorbar(img, ax=ax, label="log10 exposure rate  Σ α / r⁴")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plan_figure(scenario_path, path):
    """The ``routeplan plan --plot`` picture of one scenario."""
    from routeplan import load_scenario, plan
    from routeplan.plotting import plot_plan

    scn = load_scenario(scenario_path)
    res = plan(scn, keep_details=True)
    fig, ax = plt.subplots(figsize=(8, 6.5))
    plot_plan(res, scn, ax=ax)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def compare_figure(scenario_path, path):
    """The ``routeplan compare --plot`` picture of one scenario (every method)."""
    from routeplan import compare, load_scenario
    from routeplan.plotting import plot_compare

    scn = load_scenario(scenario_path)
    results = [c.result for c in compare(scn) if c.ok]
    fig, ax = plt.subplots(figsize=(8, 6.5))
    plot_compare(results, scn, ax=ax)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def pareto_figure(path="docs/pareto_single_radar_45.png"):
    """Exposure against length past one radar: planner (direct method) and shooting method."""
    import math

    import numpy as np

    from routeplan import load_scenario
    from routeplan.core.analytic import single_radar
    from routeplan.analysis.pareto import exposure_vs_length
    from routeplan.analysis.shooting import single_radar_with_length

    scn = load_scenario("scenarios/single_radar_45.yaml")
    th = math.radians(45)
    opt = single_radar(1.0, 1.0, th)
    lengths = np.linspace(0.80, 1.40, 9)
    front = exposure_vs_length(scn, lengths)
    shoot = [single_radar_with_length(1.0, 1.0, th, float(v)) for v in np.linspace(0.80, opt.length - 1e-3, 8)]
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    ax.plot([s.length for s in shoot] + [opt.length], [s.cost for s in shoot] + [opt.cost], "-", color="0.3",
            label="shooting method (Sec. 5.3.2), exact length")
    ax.plot([p.length for p in front], [p.exposure for p in front], "o", color="tab:blue",
            label="routeplan pareto (planner, length <= limit)")
    ax.axvline(opt.length, color="tab:red", lw=0.8, ls="--", label=f"unconstrained optimum l* = {opt.length:.4f}")
    ax.set_xlabel("route length")
    ax.set_ylabel("exposure")
    ax.set_title("One radar, R_o = R_f = 1, θ_f = 45°: exposure against length")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_5_10(path="docs/fig_5_10_exposure_at_length.png"):
    """The seed's Figs. 5.10-5.11: least exposure of a route of exactly length L past one
    radar, R_o = R_f = 1, theta_f = 45..70 deg, with the straight line and the optima."""
    import numpy as np

    from routeplan.analysis.pareto import exposure_at_length

    radar = [Threat("R", (0.0, 0.0))]
    fig, ax = plt.subplots(figsize=(7, 5))
    cmap = plt.get_cmap("viridis")
    straight, optima = [], []
    for i, deg in enumerate(range(45, 75, 5)):
        th = math.radians(deg)
        a, b = (1.0, 0.0), (math.cos(th), math.sin(th))
        scn = Scenario(radar, a, b, bounds=(-4.0, -4.0, 4.0, 4.0))
        chord = 2 * math.sin(th / 2)
        lengths = np.linspace(chord * 1.005, 3.5, 36)
        pts = exposure_at_length(scn, lengths, points=257)
        ok = [(p.length, p.exposure) for p in pts if p is not None]
        ax.plot(*zip(*ok), color=cmap(i / 5), label=f"θf = {deg}°")
        straight.append((chord, route_exposure([a, b], scn)))
        if deg < 60:
            sol = single_radar(1.0, 1.0, th)
            optima.append((sol.length, sol.cost))
    ax.plot(*zip(*straight), "k--", lw=1, label="straight line")
    ax.plot(*zip(*optima), "r*", ms=10, label="unconstrained optimum (Thm 3.3.1)")
    ax.set_xlabel("path length L")
    ax.set_ylabel("least exposure of a route of length L")
    ax.set_ylim(0.6, 1.0)
    ax.set_title("Exposure of a route of prescribed length past one radar, R_o = R_f\n(the seed's Figs. 5.10-5.11)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def rendezvous_figure(path="docs/rendezvous_two_ships.png"):
    """``routeplan rendezvous --plot`` on the seed's two-ship example (Figs. 6.3, 6.4)."""
    from routeplan.plotting import plot_rendezvous_costs, plot_rendezvous_routes
    from routeplan.analysis.rendezvous import rendezvous
    from routeplan.io.scenario import load_rendezvous

    problem = load_rendezvous("scenarios/rendezvous_two_ships.yaml")
    res = rendezvous(problem)
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    plot_rendezvous_costs(res, ax=axes[0])
    plot_rendezvous_routes(res, problem, ax=axes[1])
    axes[1].set_xlim(-0.5, 2.0)
    axes[1].set_ylim(-0.5, 1.5)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    single_radar_family()
    plan_figure("scenarios/random_field_20.yaml", "docs/plan_random_field_20.png")
    compare_figure("scenarios/no_fly_corridor.yaml", "docs/compare_no_fly_corridor.png")
    pareto_figure()
    fig_5_10()
    rendezvous_figure()
