"""A global check of a plan: an independent solve that searches every topology at once.

The planner searches the topologies its roadmap offers and refines each locally; a
topology it never offered cannot be found by refinement. The check solves the same
problem another way: fast marching (:mod:`routeplan.baselines.fmm`) on a lattice sized
to the scenario, whose geodesic has no topology chosen in advance, polished by the
refiner on exact segment costs. When the check's route is better than the plan's by
more than the tolerance, the plan is replaced by it and a warning says so.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace

import numpy as np

from .baselines.fmm import fmm_route
from .errors import NoRouteError
from .model import RouteplanWarning
from .planning.results import PlanResult, Status

__all__ = ["Verification", "verification_bounds", "verify_plan"]


@dataclass(frozen=True)
class Verification:
    """Outcome of :func:`verify_plan` (``PlanResult.verification``).

    Attributes
    ----------
    method : str
        ``"fmm"``.
    objective : float
        Exact objective of the check's polished route.
    ratio : float
        The plan's objective over the check's (≤ 1 + tol when the plan stands).
    grid : list of int
        Lattice nodes along x and y.
    replaced : bool
        True when the check's route replaced the plan's.
    message : str
        Why the check could not be made, if it could not ("" otherwise; then
        ``objective`` and ``ratio`` are NaN).
    """

    method: str
    objective: float
    ratio: float
    grid: list
    replaced: bool
    message: str = ""

    def to_dict(self):
        return {"method": self.method, "objective": self.objective, "ratio": self.ratio, "grid": list(self.grid),
                "replaced": self.replaced, "message": self.message}


def verification_bounds(scenario, waypoints, margin=0.5):
    """The lattice's box: the field grown by ``margin`` of its extent, and the route.

    The box around the sites, start, goal and no-fly vertices grown by ``margin`` times
    its larger side, extended to hold the planned route (plus 10 % of the extent),
    and clipped to the scenario's bounds. Its size follows the threats, not the
    operating area, so the check's resolution does not fall as the bounds grow.
    """
    lo, hi = scenario.field_box
    extent = scenario.field_frame[1]
    wp = np.asarray(waypoints, float)
    lo = np.minimum(lo - margin * extent, wp.min(axis=0) - 0.1 * extent)
    hi = np.maximum(hi + margin * extent, wp.max(axis=0) + 0.1 * extent)
    xmin, ymin, xmax, ymax = scenario.bounds
    return (max(lo[0], xmin), max(lo[1], ymin), min(hi[0], xmax), min(hi[1], ymax))


def verify_plan(scenario, result, grid=401, tol=1e-5):
    """Check a plan against fast marching; the plan, or a better route, with the check.

    Parameters
    ----------
    scenario : Scenario
    result : PlanResult
        The plan to check.
    grid : int
        Lattice nodes along the longer side of :func:`verification_bounds`.
    tol : float
        Relative margin by which the check's route must beat the plan to replace it.

    Returns
    -------
    PlanResult
        ``result`` with ``verification`` set, or the check's route (its numbers
        recomputed exactly, ``verification.replaced`` true) when it is better; a
        :class:`~routeplan.model.RouteplanWarning` says so.

    Raises
    ------
    RouteplanError
        Without scikit-fmm (extra ``[fmm]``). A check that cannot be made (the
        geodesic does not reach the goal on its lattice) is not an error: the plan is
        returned with ``verification.message`` saying why, and a warning.
    """
    box = scenario.replace(bounds=verification_bounds(scenario, result.waypoints), name=scenario.name)
    try:
        wp, info = fmm_route(box, grid=grid, polish=True, tol=tol)
    except NoRouteError as exc:  # the check failed, not the plan: say so and keep the plan
        warnings.warn(f"{scenario.name}: the global check could not be made: {exc}", RouteplanWarning, stacklevel=3)
        return replace(result, verification=Verification("fmm", math.nan, math.nan, [grid, grid], False, str(exc)))
    check = PlanResult.from_waypoints(scenario, result.method, wp, result.status, result.message)
    limit = scenario.constraints.max_length
    feasible = limit is None or check.length <= limit * (1 + 1e-9)
    ratio = result.objective / check.objective if check.objective > 0 else 1.0
    better = feasible and check.objective < result.objective * (1.0 - tol)
    ver = Verification("fmm", float(check.objective), float(ratio), list(info.grid), bool(better))
    if not better:
        return replace(result, verification=ver)
    warnings.warn(f"{scenario.name}: the global check (fast marching, grid {info.grid[0]} x {info.grid[1]}) "
                  f"found a route {100 * (ratio - 1):.3g} % better than the plan's; returning it",
                  RouteplanWarning, stacklevel=3)
    status = result.status if info.refine_status is None else Status(info.refine_status)
    return replace(check, status=status, verification=ver, info=result.info, timings=result.timings,
                   details=result.details, message=f"replaced by the global check's route (fast marching, polished): "
                                                   f"{info.refine_message or ''}")
