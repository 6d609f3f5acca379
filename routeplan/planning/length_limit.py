"""A hard length limit met through the Lagrange multiplier (seed Sec. 5.3.2).

When the route optimal for ``exposure + λ · length`` is longer than
``constraints.max_length``, the price p > λ whose optimum has the limit's length is
found by bisection in log p, first at a coarse resolution (warm-started), then at the
final route's resolution; the route is refined at full resolution with the smallest
price found that keeps it within the limit, and finally polished to the limit by the
fixed-length direct method (Eq. 5.10) when that is better.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..core.geometry import inside_bounds, route_is_clear
from ..core.polyline import polyline_length
from ..errors import NoRouteError
from .fixed_length import fixed_length_route
from .results import RefineResult, Status

__all__ = ["meet_length_limit"]

COARSE_POINTS = 65
"""Resolution of the coarse price bisection."""


def _objective(w, scenario):
    """exposure + λ · length of route ``w`` on ``scenario``."""
    return scenario.field.route_exposure(w) + scenario.length_price * polyline_length(w)


def _midpoint(lo, hi):
    """The bisection's next price: the geometric mean (a quarter of ``hi`` from 0)."""
    return math.sqrt(lo * hi) if lo > 0 else 0.25 * hi


def _bisect(lo, hi, rtol, iterations, fits, stop=lambda: False):
    """Bisect the price in log scale between ``lo`` (too long) and ``hi`` (fits).

    ``fits(price)`` refines at that price and says whether the route meets the limit;
    returns the final ``(lo, hi)``.
    """
    for _ in range(iterations):
        if hi <= lo * (1 + rtol) or stop():
            break
        mid = _midpoint(lo, hi)
        if fits(mid):
            hi = mid
        else:
            lo = mid
    return lo, hi


def _bracket(refine, res, scenario, max_length, coarse):
    """(price too low, (price, route) that fits) for the coarse bisection, or None.

    The optimal length decreases as the price grows: the price is raised 4x at a time
    from the unconstrained optimum ``res``.
    """
    lam = scenario.length_price
    lo, price = lam, max(2.0 * lam, 1e-3 * res.exposure / max(res.length, 1e-300))
    warm = res.waypoints
    for _ in range(60):
        r = refine(warm, scenario, price, start_points=min(len(warm), COARSE_POINTS), **coarse)
        if r.length <= max_length:
            return lo, (price, r)
        lo, warm, price = price, r.waypoints, 4.0 * price
    return None


def meet_length_limit(refine, res, seed, scenario, obstacles, tol=1e-5, max_points=513, **options):
    """The refined route within ``constraints.max_length``, from the unconstrained one.

    Parameters
    ----------
    refine : callable
        ``refine(seed, scenario, price, **options) -> RefineResult``, the refiner at a
        given length price (:func:`routeplan.planning.refine.refine_at_price`).
    res : RefineResult
        The refiner's result at the scenario's own length price.
    seed : array_like, shape (K, 2)
        The route it was refined from (returned when nothing found is better).
    scenario : Scenario
        With ``constraints.max_length`` set.
    obstacles, tol, max_points, **options
        As for :func:`routeplan.planning.refine.refine_route`.

    Returns
    -------
    RefineResult
        Its message names the price that meets the limit.
    """
    max_length = scenario.constraints.max_length
    seed = np.asarray(seed, float)
    seed_ok = polyline_length(seed) <= max_length
    if res.length <= max_length:
        return res if res.objective <= _objective(seed, scenario) or not seed_ok else RefineResult.for_route(seed, scenario)
    kw = dict(obstacles=obstacles, tol=tol, **options)
    coarse = dict(max_points=min(max_points, COARSE_POINTS), **kw)
    bracket = _bracket(refine, res, scenario, max_length, coarse)
    if bracket is None:
        message = f"could not meet max_length {max_length:g}: routes stay longer"
        return RefineResult(seed, _objective(seed, scenario) if seed_ok else math.inf,
                            scenario.exposure_field.route_exposure(seed), polyline_length(seed), Status.UNREFINED,
                            message)
    lo, (hi, fit) = bracket
    current = {"route": fit}  # the route at the bisection's hi: every new fit lowers hi

    def fits_coarse(price):
        warm = current["route"].waypoints
        r = refine(warm, scenario, price, start_points=len(warm), **coarse)
        if r.length <= max_length:
            current["route"] = r
            return True
        return False

    lo, hi = _bisect(lo, hi, 1e-4, 40, fits_coarse)
    final, lo, hi = _full_resolution(refine, current["route"], scenario, lo, hi, max_length, max_points, kw)
    out = RefineResult.for_route(final.waypoints, scenario, final.status, final.message + f" (length price {hi:.6g} "
                       f"meets max_length {max_length:g})", final.nit, final.nfev, final.stages)
    out = _polish_at_limit(out, scenario, obstacles, max_length)
    if seed_ok and _objective(seed, scenario) < out.objective:
        return RefineResult.for_route(seed, scenario)
    return out


def _full_resolution(refine, r_hi, scenario, lo, hi, max_length, max_points, kw):
    """Refine the coarse bisection's route at full resolution, then finish the bisection there.

    The coarse bisection prices length for coarse routes: at full resolution the price
    is raised 5 % at a time until the route fits, then bisected again, each price a
    single warm-started stage at the final route's resolution. Returns
    ``(route, lo, hi)``.
    """
    final = None
    for _ in range(12):
        r = refine(r_hi.waypoints, scenario, hi, start_points=len(r_hi.waypoints), max_points=max_points,
                            **kw)
        if r.length <= max_length:
            final = r
            break
        lo, hi = hi, hi * 1.05
    if final is None:
        return r_hi, lo, hi
    m = len(final.waypoints)
    best = {"route": final}

    def fits_full(price):
        r = refine(best["route"].waypoints, scenario, price, start_points=m, max_points=m, **kw)
        if r.length > max_length:
            return False
        if r.exposure < best["route"].exposure:
            cur = best["route"]
            best["route"] = replace(r, status=cur.status, message=cur.message, stages=cur.stages + r.stages)
        return True

    lo, hi = _bisect(lo, hi, 1e-5, 30, fits_full, stop=lambda: best["route"].length >= max_length * (1 - 1e-6))
    return best["route"], lo, hi
def _polish_at_limit(res, scenario, obstacles, max_length):
    """The route of exactly ``max_length`` near ``res``, when it is better (Eq. 5.10).

    The price bisection meets the limit through the Lagrangian, which for a non-convex
    J(ℓ) can leave part of the length unused: two routes of different lengths can be
    optimal for one price, and lengths between them are optimal for none. When the
    limit is active, the direct method with the length as an equality constraint
    (:func:`routeplan.planning.fixed_length.fixed_length_route`) polishes the route to the
    limit; its result is kept only if it converged to a local minimum (Prop. 5.3.1)
    inside the bounds and clear of the obstacles, with a lower exact objective.
    """
    if res.length >= max_length * (1 - 1e-9) or len(res.waypoints) < 3:
        return res
    try:
        fl = fixed_length_route(scenario, res.waypoints, max_length)
    except (NoRouteError, ValueError, np.linalg.LinAlgError):
        return res
    w = fl.waypoints
    inside = inside_bounds(w, scenario.bounds)
    if not (fl.converged and fl.minimum and inside and route_is_clear(w, obstacles)
            and polyline_length(w) <= max_length):
        return res
    polished = RefineResult.for_route(w, scenario, res.status, res.message + "; polished to the limit by the "
                                      f"fixed-length direct method (price {fl.price:.6g})", res.nit + fl.nit,
                                      res.nfev, res.stages)
    return polished if polished.objective < res.objective else res
