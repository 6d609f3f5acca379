"""Isochronous rendezvous of several vehicles (Sec. 6.2): the hierarchical algorithm.

All vehicles fly at one constant speed, so arriving together means flying one common
path length L. **Lower level**: each vehicle's least exposure J_i(L) for a route of
length exactly L: shorter than its own optimum l*_i at a positive length price, longer
(loitering) at a negative one, Eq. (5.11). The curve is traced by continuation in the
price μ, and dJ_i/dL = −μ on it (the multiplier is the price of length). **Upper
level**: the common length that minimises Σ_i (J_i(L) + λ L), where
Σ_i (λ − μ_i(L)) = 0, inside the lengths every vehicle can fly; then each vehicle's
route at exactly that length.

A loitering route is a minimum only while the price keeps the integrand positive along
it, G(x) + μ > 0 (Legendre's condition, Prop. 5.3.1: 1 + λR⁴ > 0 for one radar): the
sweep stops there, which bounds the vehicle's longest length. If the vehicles' length
ranges do not overlap there is no rendezvous (Prop. 6.2.1), reported with the ranges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import brentq

from ..baselines import straight_route
from ..core.polyline import polyline_length
from ..errors import NoRouteError
from ..model import Constraints
from ..planner import plan
from ..planning.fixed_length import LengthCurve

__all__ = ["rendezvous", "RendezvousResult", "VehicleRoute"]


@dataclass(frozen=True)
class VehicleRoute:
    """One vehicle's part of a rendezvous.

    Attributes
    ----------
    id : str
    optimal_length : float
        Length of its own least-objective route (alone, no common length).
    optimal_exposure : float
    length_range : (float, float)
        Shortest and longest route it can fly: the shortest clear path, and its length
        limit (``max_length``), the loitering limit (Prop. 5.3.1) or where its route
        would leave the bounds, whichever comes first within the traced lengths;
        ``inf`` (``null`` in JSON) when none was met.
    length, exposure : float
        Its route at the common length (exact, recomputed from the waypoints).
    price : float
        The length price μ of that route (negative: loitering).
    waypoints : ndarray, shape (M, 2)
    curve_length, curve_exposure, curve_price : ndarray
        The traced curve J_i(L) with its multipliers (sorted by length).
    """

    id: str
    optimal_length: float
    optimal_exposure: float
    length_range: tuple
    length: float
    exposure: float
    price: float
    waypoints: np.ndarray
    curve_length: np.ndarray = field(repr=False)
    curve_exposure: np.ndarray = field(repr=False)
    curve_price: np.ndarray = field(repr=False)

    def to_dict(self, curve=True):
        """The JSON contract of ``routeplan rendezvous --json`` for one vehicle."""
        out = {"id": self.id, "optimal_length": self.optimal_length, "optimal_exposure": self.optimal_exposure,
               "length_range": _range(self.length_range), "length": self.length, "exposure": self.exposure,
               "price": self.price, "waypoints": self.waypoints.tolist()}
        if curve:
            out["curve"] = {"length": self.curve_length.tolist(), "exposure": self.curve_exposure.tolist(),
                            "price": self.curve_price.tolist()}
        return out


@dataclass(frozen=True)
class RendezvousResult:
    """The common length and every vehicle's route at it.

    Attributes
    ----------
    name : str
    common_length : float
    total_exposure : float
        Σ of the vehicles' exact exposures.
    total_objective : float
        Σ (exposure + λ · length).
    common_range : (float, float)
        Lengths every vehicle can fly.
    vehicles : tuple of VehicleRoute
    """

    name: str
    common_length: float
    total_exposure: float
    total_objective: float
    common_range: tuple
    vehicles: tuple

    def composite(self, lengths):
        """Σ_i J_i(L) on ``lengths`` (interpolated along the traced curves: cubic
        Hermite with the exact slopes −μ), for Fig. 6.3."""
        lengths = np.asarray(lengths, float)
        return sum(_curve_spline(v)(lengths) for v in self.vehicles)

    def to_dict(self, curve=True):
        """``{"common_length", "total_exposure", "vehicles": [...]}`` and a few more fields."""
        return {"scenario": self.name, "common_length": self.common_length, "total_exposure": self.total_exposure,
                "total_objective": self.total_objective, "common_range": _range(self.common_range),
                "vehicles": [v.to_dict(curve) for v in self.vehicles]}


def _range(r):
    """JSON form of a length range: an unbounded end is ``None``."""
    return [float(v) if math.isfinite(v) else None for v in r]


def _curve_spline(v):
    return CubicHermiteSpline(v.curve_length, v.curve_exposure, -v.curve_price, extrapolate=False)


def rendezvous(problem, points=257, samples=15, tol=1e-6):
    """Plan an isochronous rendezvous: one common length, least total exposure.

    Parameters
    ----------
    problem : Rendezvous
    points : int
        Waypoints of every vehicle's routes.
    samples : int
        Lengths at which each vehicle's curve J_i(L) is traced (besides the common
        length and l*_i), spread over the lengths between the vehicles' optima and
        40 % beyond.
    tol : float
        Tolerance of the planner that finds each vehicle's own optimum (Eq. 5.2).

    Returns
    -------
    RendezvousResult

    Raises
    ------
    NoRouteError
        When the vehicles' length ranges share no length (Prop. 6.2.1): the message
        lists every range.

    References
    ----------
    Hebert (2001), Sec. 6.2 (hierarchical algorithm, Prop. 6.2.1), Eqs. (5.11)-(5.15).

    Examples
    --------
    >>> from routeplan.scenario_io import load_rendezvous
    >>> res = rendezvous(load_rendezvous("scenarios/rendezvous_two_ships.yaml"), points=65, samples=5)
    >>> [round(v.optimal_length, 3) for v in res.vehicles]
    [1.323, 1.188]
    """
    lam = problem.constraints.length_price
    curves, ranges, alone = _length_curves(problem, points, tol)
    common = _common_range(problem.vehicles, curves, ranges, samples)
    L = _common_length(curves, common, lam)
    out = [_vehicle_route(v, c, r, a, L) for v, c, r, a in zip(problem.vehicles, curves, ranges, alone)]
    total = sum(o.exposure for o in out)
    return RendezvousResult(problem.name, float(L), float(total), float(total + lam * sum(o.length for o in out)),
                            (float(common[0]), float(common[1])), tuple(out))


def _length_curves(problem, points, tol):
    """Each vehicle's exposure-against-length curve J_i(L), its feasible length range
    (from the straight line to its fuel limit) and its unconstrained optimum (l*, J*)."""
    lam = problem.constraints.length_price
    curves, ranges, alone = [], [], []
    for v in problem.vehicles:
        scn = problem.scenario(v).replace(constraints=Constraints(None, lam))
        limit = problem.scenario(v).constraints.max_length
        res = plan(scn, tol=min(tol, 1e-6))
        shortest = polyline_length(straight_route(scn)[0])
        curves.append(LengthCurve(scn, res.waypoints, points))
        alone.append((curves[-1].l_star, curves[-1].optimum.exposure))
        ranges.append([shortest, limit if limit is not None else math.inf])
    return curves, ranges, alone


def _common_range(vehicles, curves, ranges, samples):
    """The lengths every vehicle can fly with a minimum (Prop. 6.2.1); ``ranges`` narrowed in place
    to where each curve's minima exist. NoRouteError when they do not overlap."""
    opt = [c.l_star for c in curves]
    lo_all, hi_all = min(opt), max(opt)
    span = max(hi_all - lo_all, 0.02 * hi_all)
    for c, r in zip(curves, ranges):
        grid = np.linspace(max(lo_all - 0.4 * span, r[0] + 0.02 * (c.l_star - r[0])),
                           min(hi_all + 0.4 * span, r[1]), samples)
        reach = c.trace(list(grid))
        if reach[1] < grid[-1]:  # a minimum stopped existing, or the route left the bounds
            r[1] = _limit(c, reach[1], grid[-1])
        if reach[0] > grid[0]:
            r[0] = _limit(c, reach[0], grid[0])
    common = (max(r[0] for r in ranges), min(r[1] for r in ranges))
    if common[0] > common[1]:
        detail = "; ".join(f"{v.id}: [{r[0]:.6g}, {r[1]:.6g}]" for v, r in zip(vehicles, ranges))
        raise NoRouteError(f"no common length (Prop. 6.2.1): the vehicles' length ranges do not overlap: {detail}")
    return common


def _common_length(curves, common, lam):
    """The common length L minimising Σ (J_i(L) + λ L): where Σ (λ − μ_i(L)) = 0 (Eq. 6.5)."""
    lo = max(common[0], max(min(c.samples) for c in curves))
    hi = min(common[1], min(max(c.samples) for c in curves))

    def slope(length):  # d/dL of Σ (J_i + λ L) = Σ (λ − μ_i)
        return sum(lam - c.price_at(length) for c in curves)

    if slope(lo) >= 0:
        return lo
    if slope(hi) <= 0:
        return hi
    L = brentq(slope, lo, hi, xtol=1e-14)
    for _ in range(3):  # exact routes near L make the interpolated slope exact there
        for c in curves:
            c.solve(L)
        L_new = brentq(slope, lo, hi, xtol=1e-14)
        if abs(L_new - L) <= 1e-12 * L:
            break
        L = L_new
    return L


def _vehicle_route(v, c, r, alone, L):
    """Vehicle ``v``'s route of length L and its curve's samples."""
    l_star, j_star = alone
    route = c.solve(L)
    if route is None:  # pragma: no cover - L lies inside every traced range
        raise NoRouteError(f"vehicle {v.id!r}: no minimum of length {L:.10g}")
    pts = sorted(c.samples.values(), key=lambda s: s.length)
    return VehicleRoute(v.id, l_star, j_star, (float(r[0]), float(r[1])), route.length, route.exposure, route.price,
                        np.asarray(route.waypoints), np.array([s.length for s in pts]),
                        np.array([s.exposure for s in pts]), np.array([s.price for s in pts]))


def _limit(curve, reached, failed):
    """Bisect between a length solved as a minimum and one that failed: the end of the
    range reachable from ``reached`` (Prop. 5.3.1, or where the route leaves the bounds)."""
    good, bad = reached, failed
    for _ in range(12):
        mid = 0.5 * (good + bad)
        if curve.solve(mid) is None:
            bad = mid
        else:
            good = mid
    return good
