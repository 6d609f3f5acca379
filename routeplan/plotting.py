"""Matplotlib figures. Algorithms never plot; every function takes ``ax=None`` and
returns the artists it drew. matplotlib is imported inside the functions."""

from __future__ import annotations

import numpy as np

from .core.exposure import exposure_density
from .core.field import as_field

__all__ = ["plot_exposure", "plot_threats", "plot_route", "plot_scenario", "plot_plan", "plot_compare", "plot_front",
           "plot_length_curve", "plot_rendezvous_costs", "plot_rendezvous_routes"]


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(7, 6))
    return ax


def plot_exposure(threats, bounds, ax=None, resolution=300, cmap="magma_r", floor_decades=6):
    """Log-scaled exposure-rate heatmap :math:`\\log_{10} G(x)` over ``bounds``.

    Parameters
    ----------
    threats : Scenario, sequence of Threat or (sites, powers, laws)
    bounds : (xmin, ymin, xmax, ymax)
    ax : matplotlib Axes, optional
    resolution : int
        Pixels along the longer side.
    floor_decades : float
        Dynamic range shown below the maximum.

    Returns
    -------
    matplotlib.image.AxesImage
    """
    ax = _axes(ax)
    xmin, ymin, xmax, ymax = bounds
    aspect = (ymax - ymin) / (xmax - xmin)
    nx = resolution if aspect <= 1 else max(2, int(resolution / aspect))
    ny = max(2, int(nx * aspect))
    xs, ys = np.linspace(xmin, xmax, nx), np.linspace(ymin, ymax, ny)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1)
    with np.errstate(divide="ignore"):
        logg = np.log10(exposure_density(grid, threats))
    finite = logg[np.isfinite(logg)]
    top = np.percentile(finite, 99.5) if finite.size else 0.0
    img = ax.imshow(np.clip(logg, top - floor_decades, top), origin="lower", extent=(xmin, xmax, ymin, ymax),
                    cmap=cmap, aspect="equal", interpolation="bilinear")
    return img


def plot_threats(threats, ax=None, ids=None):
    """Radars as red triangles and passive sensors as blue circles, sized by power.

    Returns
    -------
    list of matplotlib artists
    """
    ax = _axes(ax)
    sites, powers, laws = as_field(threats).triple
    size = 40 + 60 * np.sqrt(powers / max(powers.max(), 1e-300)) if len(powers) else powers
    artists = []
    for law, marker, color, label in ((4, "^", "#d62728", "radar"), (2, "o", "#1f77b4", "passive sensor")):
        m = laws == law
        if m.any():
            artists.append(ax.scatter(sites[m, 0], sites[m, 1], s=size[m], marker=marker, c=color,
                                      edgecolors="white", linewidths=0.8, zorder=5, label=label))
    if ids is not None:
        for (x, y), name in zip(sites, ids):
            artists.append(ax.annotate(name, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7))
    return artists


def plot_route(waypoints, ax=None, label=None, **style):
    """A route as a polyline; ``style`` goes to ``ax.plot``.

    Returns
    -------
    list of matplotlib.lines.Line2D
    """
    ax = _axes(ax)
    wp = np.asarray(waypoints, float)
    kw = {"color": "#00c0ff", "lw": 2.2, "zorder": 6}
    kw.update(style)
    return ax.plot(wp[:, 0], wp[:, 1], label=label, **kw)


def plot_scenario(scenario, ax=None, heatmap=True):
    """Heatmap, threats, no-fly zones, bounds, start and goal of a scenario.

    Returns
    -------
    list of matplotlib artists
    """
    ax = _axes(ax)
    artists = []
    if heatmap and scenario.threats:
        artists.append(plot_exposure(scenario, scenario.bounds, ax=ax))
    for zone in scenario.no_fly:
        poly = np.vstack([zone.polygon, zone.polygon[:1]])
        artists += ax.fill(poly[:, 0], poly[:, 1], facecolor="#7f7f7f", alpha=0.6, edgecolor="black",
                           hatch="//", label="no-fly zone" if zone is scenario.no_fly[0] else None, zorder=4)
    from matplotlib.patches import Circle

    first = True
    for t in scenario.threats:
        if t.keep_out:
            circle = Circle(t.position, t.keep_out, fill=False, ls="--", lw=1.2, ec="white", zorder=4,
                            label="keep-out" if first else None)
            ax.add_patch(circle)
            artists.append(circle)
            first = False
    first = True
    for t in scenario.threats:  # the range at the route's altitude (in its horizontal plane)
        if t.max_range is not None:
            dz = getattr(scenario, "altitude", 0.0) - t.elevation
            radius = float(np.sqrt(max(t.max_range**2 - dz * dz, 0.0)))
            if radius > 0:
                ring = Circle(t.position, radius, fill=False, ls=":", lw=1.0, ec="#d62728", zorder=4,
                              label="range at route altitude" if first else None)
                ax.add_patch(ring)
                artists.append(ring)
                first = False
    artists += plot_threats(scenario, ax=ax)
    artists.append(ax.scatter(*scenario.start, marker="o", s=70, c="#2ca02c", edgecolors="black", zorder=7,
                              label="start"))
    artists.append(ax.scatter(*scenario.goal, marker="*", s=140, c="#ffd700", edgecolors="black", zorder=7,
                              label="goal"))
    xmin, ymin, xmax, ymax = scenario.bounds
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    return artists


def plot_plan(result, scenario, ax=None):
    """The planner's picture: heatmap, threats, roadmap, candidate topologies, the route.

    Parameters
    ----------
    result : PlanResult
        With ``result.details`` (``plan(..., keep_details=True)``) the roadmap is drawn
        in thin lines, kept candidates faintly solid and pruned ones dashed.
    scenario : Scenario
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib Axes
    """
    from matplotlib.collections import LineCollection

    details = result.details
    roadmap = details.roadmap if details is not None else None
    records = details.candidates if details is not None else ()
    ax = _axes(ax)
    plot_scenario(scenario, ax=ax)
    if roadmap is not None and len(roadmap.edges.uv):
        ax.add_collection(LineCollection(roadmap.edge_array(), colors="white", linewidths=0.5, alpha=0.45,
                                         zorder=3, label="Voronoi roadmap"))
    shown = {"kept": False, "pruned": False}
    for rec in records:
        kind = "pruned" if rec.pruned else "kept"
        wp = rec.waypoints
        ax.plot(wp[:, 0], wp[:, 1], ls="--" if kind == "pruned" else "-", lw=1.0, color="#cccccc",
                alpha=0.8, zorder=4, label=None if shown[kind] else f"{kind} candidate topology")
        shown[kind] = True
    if result.flight is not None:
        plot_route(result.flight.sample(result.flight.radius / 16), ax=ax,
                   label=f"{result.method} flyable route (turn radius {result.flight.radius:g})")
    else:
        plot_route(result.waypoints, ax=ax, label=f"{result.method} route")
    xmin, ymin, xmax, ymax = scenario.bounds
    ax.plot([xmin, xmax, xmax, xmin, xmin], [ymin, ymin, ymax, ymax, ymin], color="black", lw=1.0, zorder=2)
    ax.set_title(f"{scenario.name}: exposure {result.exposure:.6g}, length {result.length:.4g}"
                 + (f", objective {result.objective:.6g}" if scenario.length_price else ""), fontsize=10)
    ax.legend(loc="upper left", fontsize=7, framealpha=0.85)
    return ax


def plot_compare(results, scenario, ax=None):
    """Every method's route over the exposure heatmap, labelled with its objective.

    Parameters
    ----------
    results : sequence of PlanResult
    scenario : Scenario
    ax : matplotlib Axes or None

    Returns
    -------
    list of matplotlib artists (the routes' lines)
    """
    ax = _axes(ax)
    plot_scenario(scenario, ax=ax)
    styles = {"refined": dict(color="tab:blue", lw=2.4), "roadmap": dict(color="tab:cyan", lw=1.2, ls="--"),
              "straight": dict(color="0.4", lw=1.0, ls=":"), "minimax": dict(color="tab:red", lw=1.4),
              "grid": dict(color="tab:green", lw=1.2), "fmm": dict(color="gold", lw=1.4, ls="-.")}
    lines = []
    for r in results:
        style = styles.get(r.method, {})
        pts = r.waypoints if r.flight is None else r.flight.sample(r.flight.radius / 16)
        lines += plot_route(pts, ax=ax, label=f"{r.method}: {r.objective:.5g}", **style)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"{scenario.name}: objective by method")
    return lines


def plot_flight(paths, ax=None, target=None, nu=None, circles=True):
    """Flight paths (arcs and segments) with their start pose, turn circles and target.

    Parameters
    ----------
    paths : FlightPath or sequence of FlightPath
        The first is drawn boldly, the others thinner (e.g. other Dubins words).
    target : array_like, shape (2,), optional
    nu : float, optional
        Radius of the target circle around ``target`` (Sec. 7.5).
    circles : bool
        Draw the turn circles of the first path's arcs.

    Returns
    -------
    list of matplotlib.lines.Line2D
        One per path.
    """
    from matplotlib.patches import Circle

    ax = _axes(ax)
    paths = [paths] if hasattr(paths, "legs") else list(paths)
    lines = []
    for n, path in enumerate(paths):
        pts = path.sample(path.radius / 32)
        kw = dict(lw=2.4, color="tab:blue", zorder=5) if n == 0 else dict(lw=1.0, alpha=0.7, zorder=4)
        lines += ax.plot(pts[:, 0], pts[:, 1], label=f"{path.case or path.word}: {path.length:.5g}", **kw)
    first = paths[0]
    if circles:
        for leg in first.legs:
            if leg.kind != "S" and leg.length > 0:
                ax.add_patch(Circle(leg.center, leg.radius, fill=False, ls=":", lw=0.7, color="0.5"))
    s = first.start
    ax.annotate("", xy=(s.x + first.radius * np.cos(s.heading), s.y + first.radius * np.sin(s.heading)),
                xytext=(s.x, s.y), arrowprops=dict(arrowstyle="->", lw=1.5, color="black"))
    ax.plot([s.x], [s.y], "ko", ms=5, label="start pose")
    if target is not None:
        ax.plot([target[0]], [target[1]], "r*", ms=11, label="target")
        if nu is not None:
            ax.add_patch(Circle(target, nu, fill=False, color="tab:red", lw=1.2, label=f"target circle ν = {nu:g}"))
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.legend(loc="best", fontsize=7)
    ax.set_title(f"turn radius {first.radius:g}", fontsize=10)
    return lines


def plot_front(front, scenario, ax=None):
    """Exposure against route length of :func:`routeplan.pareto.exposure_vs_length` points.

    Returns
    -------
    list of matplotlib.lines.Line2D
    """
    ax = _axes(ax)
    pts = sorted(front, key=lambda p: p.max_length)
    lines = ax.plot([p.length for p in pts], [p.exposure for p in pts], "o-")
    ax.set_xlabel("route length")
    ax.set_ylabel("exposure")
    ax.set_title(f"{scenario.name}: exposure against length")
    ax.grid(alpha=0.3)
    return lines


def plot_length_curve(points, scenario, ax=None):
    """Exposure of routes of exactly each length (:func:`routeplan.pareto.exposure_at_length`).

    Returns
    -------
    list of matplotlib.lines.Line2D
    """
    ax = _axes(ax)
    pts = sorted((p for p in points if p is not None), key=lambda p: p.length)
    lines = ax.plot([p.length for p in pts], [p.exposure for p in pts], "o-")
    loiter = [p for p in pts if p.price < 0]
    if loiter:
        lines += ax.plot([p.length for p in loiter], [p.exposure for p in loiter], "o", color="tab:orange",
                         label="loitering (price < 0)")
        ax.legend(fontsize=8)
    ax.set_xlabel("route length (prescribed)")
    ax.set_ylabel("exposure")
    ax.set_title(f"{scenario.name}: exposure of a route of exactly length L")
    ax.grid(alpha=0.3)
    return lines


def plot_rendezvous_costs(result, ax=None):
    """Exposure above each vehicle's own optimum against the common length, and the
    composite (their sum) with its minimum (the seed's Figs. 6.2 and 6.3).

    Parameters
    ----------
    result : RendezvousResult
    ax : matplotlib Axes or None

    Returns
    -------
    list of matplotlib artists
    """
    ax = _axes(ax)
    out = []
    lo = max(v.curve_length.min() for v in result.vehicles)
    hi = min(v.curve_length.max() for v in result.vehicles)
    for i, v in enumerate(result.vehicles):
        color = f"C{i}"
        out += ax.plot(v.curve_length, v.curve_exposure - v.optimal_exposure, "o-", ms=3, color=color,
                       label=f"{v.id}: J − {v.optimal_exposure:.5g} (own optimum at L = {v.optimal_length:.5g})")
        out.append(ax.axvline(v.optimal_length, color=color, lw=0.8, ls=":"))
    base = sum(v.optimal_exposure for v in result.vehicles)
    grid = np.linspace(lo, hi, 200)
    out += ax.plot(grid, result.composite(grid) - base, color="black", lw=2, label=f"sum − {base:.6g}")
    out += ax.plot([result.common_length], [result.total_exposure - base], "*", color="gold", ms=14, mec="black",
                   label=f"common length {result.common_length:.6g}, total {result.total_exposure:.6g}")
    ax.set_xlabel("path length L (common arrival time)")
    ax.set_ylabel("exposure above the vehicle's own optimum")
    ax.set_title(f"{result.name}: cost of a common length")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return out


def plot_rendezvous_routes(result, problem, ax=None):
    """Every vehicle's route at the common length over the exposure heatmap (Fig. 6.4).

    Returns
    -------
    list of matplotlib artists
    """
    ax = _axes(ax)
    plot_exposure(problem.threats, problem.bounds, ax=ax)
    out = plot_threats(problem.threats, ax=ax)
    for i, v in enumerate(result.vehicles):
        out += plot_route(v.waypoints, ax=ax, color=f"C{i}", lw=2,
                          label=f"{v.id}: exposure {v.exposure:.5g}, length {v.length:.5g}")
        out += ax.plot(*v.waypoints[0], "o", color=f"C{i}", mec="black")
    out += ax.plot(*problem.goal, "*", color="white", mec="black", ms=14, label="rendezvous point")
    ax.set_title(f"{result.name}: routes at the common length (total exposure {result.total_exposure:.6g})",
                 fontsize=9)
    ax.legend(fontsize=7, loc="best")
    return out
