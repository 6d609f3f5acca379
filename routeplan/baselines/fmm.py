"""Fast-marching reference: the exposure-weighted geodesic, polished on exact costs.

The minimum of ``∫ (G + λ) ds`` over all paths, with G the exposure density
(:func:`routeplan.exposure.exposure_density`), is a travel time with speed
``1 / (G + λ)``: the eikonal equation ``|∇T| = G + λ``, solved by second-order fast
marching (scikit-fmm, extra ``[fmm]``) from the goal. The geodesic is traced back
from the start along ``−∇T`` and handed to the refiner (exact segment costs), which
polishes it inside its topology. Fast marching searches every topology at once, so
this is our stand-in for the global optimum; its grid convergence is recorded in
``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..core.geometry import route_is_clear
from ..core.polyline import polyline_length, resample
from ..errors import InputError, NoRouteError, RouteplanError
from ..planning.refine import refine_route
from ..planning.results import MethodInfo, Status
from .grid import lattice

__all__ = ["fmm_route", "travel_time_field", "FmmInfo"]


@dataclass(frozen=True)
class FmmInfo(MethodInfo):
    """Extras of ``fmm``."""

    grid: tuple
    """Nodes along x and y."""
    spacing: float
    travel_time: float
    """T at the start, plus the last 1.5 h to the goal at the goal's rate: fast
    marching's own estimate of the optimal objective."""
    geodesic_objective: float
    """The exact objective of the traced geodesic, before polishing."""
    polished: bool
    refine_status: Status | None = None
    """The polishing refiner's status (None without polishing)."""
    refine_message: str | None = None


def _skfmm():
    try:
        import skfmm
    except ImportError:  # pragma: no cover - depends on the environment
        raise RouteplanError("method 'fmm' needs scikit-fmm: pip install 'routeplan[fmm]'") from None
    return skfmm


def travel_time_field(scenario, grid=401):
    """Travel time T to the goal on a lattice: ``|∇T| = G + λ`` (second-order FMM).

    Parameters
    ----------
    scenario : Scenario
    grid : int
        Lattice nodes along the longer side of the bounds.

    Returns
    -------
    xs, ys : ndarray
        Lattice coordinates.
    T : numpy.ma.MaskedArray, shape (len(xs), len(ys))
        Travel time; masked inside no-fly polygons and keep-out discs.
    h : float
        Lattice spacing.
    """
    skfmm = _skfmm()
    if int(grid) != grid or grid < 11:
        raise InputError(f"grid must be an integer >= 11, got {grid!r}")
    xs, ys, h = lattice(scenario.bounds, int(grid))
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    pts = np.stack([gx, gy], axis=-1)
    cost = scenario.length_price + (scenario.field.density(pts) if scenario.threats else 0.0)
    if not np.any(cost > 0):
        cost = np.ones_like(gx)  # no threats and no length price: every path is free; take the shortest
    finite = np.isfinite(cost)
    cap = np.max(cost[finite]) * 1e6 if finite.any() else 1.0
    speed = 1.0 / np.minimum(np.where(finite, cost, cap), cap)
    goal = np.asarray(scenario.goal, float)
    phi = np.hypot(gx - goal[0], gy - goal[1]) - 1.5 * h
    mask = np.zeros(gx.shape, bool)
    for poly in scenario.obstacles:
        import shapely

        mask |= shapely.contains_xy(poly, gx, gy)
    phi = np.ma.MaskedArray(phi, mask)
    T = skfmm.travel_time(phi, speed, dx=h, order=2)
    return xs, ys, T, h


def _trace(xs, ys, T, h, start, goal, radius):
    """Follow −∇T from ``start`` until within ``radius`` of the goal (steps of h / 2)."""
    from scipy.interpolate import RegularGridInterpolator

    filled = np.ma.filled(T.astype(float), np.nan)
    bad = ~np.isfinite(filled)
    if bad.all():
        raise NoRouteError("fast marching reached no lattice node: the goal is walled off")
    top = np.nanmax(filled) * 2.0 + 1.0
    filled[bad] = top  # obstacles act as high ground
    gxv, gyv = np.gradient(filled, h, h)
    ix = RegularGridInterpolator((xs, ys), gxv, bounds_error=False, fill_value=None)
    iy = RegularGridInterpolator((xs, ys), gyv, bounds_error=False, fill_value=None)
    lo = np.array([xs[0], ys[0]])
    hi = np.array([xs[-1], ys[-1]])
    p = np.array(start, float)
    path = [p.copy()]
    for _ in range(40 * (len(xs) + len(ys))):
        if np.hypot(*(p - goal)) <= radius:
            path.append(np.array(goal, float))
            return np.array(path)
        g = np.array([ix(p)[0], iy(p)[0]])
        norm = math.hypot(*g)
        if not np.isfinite(norm) or norm == 0.0:
            break
        p = np.clip(p - 0.5 * h * g / norm, lo, hi)
        path.append(p.copy())
    # a travel time with jumps (a terrain mask's shadow edges) can stall the continuous
    # descent: descend the lattice itself, node to lowest neighbour, to the goal's node
    return _descend_lattice(xs, ys, filled, start, goal, radius)


def _descend_lattice(xs, ys, t_field, start, goal, radius):
    """Steepest descent on the lattice (8 neighbours) from the node nearest ``start``."""
    i = int(np.argmin(np.abs(xs - start[0])))
    j = int(np.argmin(np.abs(ys - start[1])))
    path = [np.array(start, float)]
    for _ in range(len(xs) * len(ys)):
        p = np.array([xs[i], ys[j]])
        if np.hypot(*(p - goal)) <= radius + math.hypot(xs[1] - xs[0], ys[1] - ys[0]):
            path.append(np.array(goal, float))
            return np.array(path)
        best = (t_field[i, j], i, j)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                a, b = i + di, j + dj
                if 0 <= a < len(xs) and 0 <= b < len(ys) and t_field[a, b] < best[0]:
                    best = (t_field[a, b], a, b)
        if best[1:] == (i, j):
            break
        i, j = best[1], best[2]
        path.append(np.array([xs[i], ys[j]]))
    raise NoRouteError("the fast-marching geodesic did not reach the goal (travel-time field too coarse?)")


def fmm_route(scenario, grid=401, polish=True, tol=1e-5):
    """Fast-marching geodesic from start to goal, polished by the refiner.

    Parameters
    ----------
    scenario : Scenario
    grid : int
        Lattice nodes along the longer side of the bounds.
    polish : bool
        Refine the geodesic on exact segment costs (:func:`routeplan.refine.refine_route`).
    tol : float
        Refiner tolerance (Eq. 5.2).

    Returns
    -------
    waypoints : ndarray, shape (M, 2)
    info : FmmInfo

    Examples
    --------
    >>> from routeplan import load_scenario, route_exposure
    >>> from routeplan.baselines import fmm_route
    >>> scn = load_scenario("scenarios/single_radar_45.yaml")
    >>> wp, info = fmm_route(scn, grid=101)
    >>> round(info.travel_time, 2), round(route_exposure(wp, scn), 5)  # closed form: 0.61592
    (0.63, 0.61592)
    """
    xs, ys, T, h = travel_time_field(scenario, grid)
    from scipy.interpolate import RegularGridInterpolator

    start, goal = np.asarray(scenario.start, float), np.asarray(scenario.goal, float)
    t_interp = RegularGridInterpolator((xs, ys), np.ma.filled(T.astype(float), np.nan))
    geo = _trace(xs, ys, T, h, start, goal, radius=1.5 * h)
    geo_len = polyline_length(geo)
    seed = resample(geo, int(np.clip(geo_len / (4.0 * h), 17, 257)))
    obs = scenario.obstacles
    if not route_is_clear(seed, obs):
        seed = geo
    from ..core.exposure import route_exposure

    def objective(w):
        e = route_exposure(w, scenario) if scenario.threats else 0.0
        return e + scenario.length_price * polyline_length(w)

    # T is measured from the circle of radius 1.5 h about the goal: add that last stretch
    rate_goal = scenario.length_price + (float(scenario.field.density(goal)) if scenario.threats else 0.0)
    t_start = float(t_interp(start)[0]) + 1.5 * h * rate_goal
    info = FmmInfo((len(xs), len(ys)), float(h), t_start, float(objective(geo)), False)
    wp = geo
    if polish:
        res = refine_route(seed, scenario, obs, tol=tol, start_points=len(seed))
        limit = scenario.constraints.max_length
        too_long = limit is not None and polyline_length(geo) > limit
        if res.objective <= info.geodesic_objective or (too_long and res.length <= limit):
            wp = res.waypoints
        info = replace(info, polished=True, refine_status=res.status, refine_message=res.message)
    return wp, info
