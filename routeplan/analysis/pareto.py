"""Exposure against path length: the trade-off front of a scenario (Sec. 5.3.2, Fig. 5.10).

Two views. :func:`exposure_vs_length`: the least exposure of a route *no longer* than
each limit (flat past the optimal length l*). :func:`exposure_at_length`: the least
exposure of a route of *exactly* each length, both sides of l* (the seed's Figs.
5.10-5.11; past l* the route loiters), with the multiplier dJ/dL = −μ.

For each length limit the least-exposed route no longer than it is planned with a hard
``max_length`` (the refiner meets it through the length price, Sec. 5.3.2). The sweep
runs from the longest limit down, each route warm-started from the previous one, so the
front follows one topology as it tightens; the first limit is planned by the full
pipeline (roadmap, topologies, refinement).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..core.exposure import route_exposure
from ..core.polyline import polyline_length
from ..errors import InputError, NoRouteError
from ..model import Constraints
from ..planning.refine import refine_route
from ..planning.results import Status

__all__ = ["ParetoPoint", "exposure_vs_length", "exposure_at_length"]


@dataclass(frozen=True)
class ParetoPoint:
    """One point of the front.

    Attributes
    ----------
    max_length : float
        The length limit.
    exposure, length : float
        Exact exposure and length of the route found (length <= max_length).
    waypoints : ndarray, shape (M, 2)
    status : Status
        The refiner's status.
    message : str
    """

    max_length: float
    exposure: float
    length: float
    waypoints: np.ndarray
    status: Status
    message: str

    @property
    def success(self) -> bool:
        """True when the refiner met its tolerance."""
        return self.status == Status.CONVERGED


def _checked_lengths(scenario, lengths):
    """Lengths as floats, each longer than |start − goal| (Remark 5.3.1)."""
    lengths = [float(v) for v in lengths]
    if not lengths:
        raise InputError("give at least one length")
    chord = math.hypot(*np.subtract(scenario.goal, scenario.start))
    bad = [v for v in lengths if not (math.isfinite(v) and v > chord)]
    if bad:
        raise InputError(f"lengths must exceed the straight distance {chord:.10g} (Remark 5.3.1); "
                         f"got {', '.join(f'{v:g}' for v in bad)}")
    return lengths


def exposure_vs_length(scenario, lengths, tol=1e-5):
    """Least exposure for each length limit: the exposure-length front.

    Parameters
    ----------
    scenario : Scenario
        Its own ``max_length`` is ignored; its ``length_price`` still prices length.
    lengths : sequence of float
        Length limits, each longer than the straight distance from start to goal.
    tol : float
        Refiner tolerance (Eq. 5.2).

    Returns
    -------
    list of ParetoPoint
        In the order of ``lengths``.

    Raises
    ------
    ValueError
        For a limit not longer than |start − goal| (Remark 5.3.1), or none given.

    Examples
    --------
    >>> from routeplan import load_scenario
    >>> from routeplan.pareto import exposure_vs_length
    >>> front = exposure_vs_length(load_scenario("scenarios/single_radar_45.yaml"), [1.0, 1.4])
    >>> [round(p.exposure, 4) for p in front]  # 1.4 exceeds the optimal length 1.3229
    [0.6339, 0.6159]
    """
    from ..planner import plan

    lengths = _checked_lengths(scenario, lengths)
    obs = scenario.obstacles
    order = sorted(range(len(lengths)), key=lambda i: -lengths[i])
    out = [None] * len(lengths)
    warm = None
    for i in order:
        limited = dataclasses.replace(scenario, constraints=Constraints(
            max_length=lengths[i], length_price=scenario.length_price))
        if warm is None:
            res = plan(limited)
            wp, status, message = res.waypoints, res.status, res.message
        else:
            r = refine_route(warm, limited, obs, tol=tol)
            if not math.isfinite(r.objective) or r.length > lengths[i] * (1 + 1e-9):
                raise NoRouteError(f"no route within length {lengths[i]:g} found from the previous one")
            wp, status, message = r.waypoints, r.status, r.message
        out[i] = ParetoPoint(lengths[i], route_exposure(wp, scenario) if scenario.threats else 0.0,
                             polyline_length(wp), np.asarray(wp), status, message)
        warm = wp
    return out


def exposure_at_length(scenario, lengths, points=257):
    """Least exposure of a route of exactly each length (Figs. 5.10-5.11).

    The planner gives the route at the shortest length (a hard ``max_length``, or its
    own optimum when that is shorter), then every longer length is solved from the
    previous one by the direct method with an equality constraint
    (:class:`routeplan.fixed_length.LengthCurve`).

    Parameters
    ----------
    scenario : Scenario
        Its ``max_length`` is ignored; obstacles are kept clear of, not followed.
    lengths : sequence of float
        Each longer than |start − goal| (Remark 5.3.1).
    points : int
        Waypoints of every route.

    Returns
    -------
    list of FixedLengthResult or None
        In the order of ``lengths``; ``None`` from the first length (going up) where no
        minimum exists any more (Prop. 5.3.1) or the route would leave the bounds.

    Examples
    --------
    >>> from routeplan import load_scenario
    >>> from routeplan.pareto import exposure_at_length
    >>> pts = exposure_at_length(load_scenario("scenarios/single_radar_45.yaml"), [1.2, 1.3229, 1.5], points=129)
    >>> [round(p.exposure, 4) for p in pts]      # the minimum sits at l* = 1.3229
    [0.6174, 0.6159, 0.6177]
    """
    from ..planner import plan
    from ..planning.fixed_length import LengthCurve

    lengths = _checked_lengths(scenario, lengths)
    shortest = min(lengths)
    seed = plan(dataclasses.replace(scenario, constraints=Constraints(
        max_length=shortest, length_price=scenario.length_price)))
    curve = LengthCurve(scenario, seed.waypoints, points)
    found = {}
    for v in sorted(lengths):
        r = curve.solve(v)
        if r is None:
            break
        found[v] = r
    return [found.get(v) for v in lengths]
