"""Result objects of planners, in the vocabulary of ``scipy.optimize.OptimizeResult``.

A planner never returns ``None`` or a sentinel tuple: it returns a :class:`PlanResult`
whose ``success``/``status``/``message`` say how it went, and raises only for bad
input (:class:`~routeplan.errors.ScenarioError`) or when no route exists
(:class:`~routeplan.errors.NoRouteError`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

__all__ = ["Status", "PlanResult"]


class Status(IntEnum):
    """How a plan ended (``PlanResult.status``)."""

    CONVERGED = 0
    """The method met its convergence tolerance."""
    ITERATION_LIMIT = 1
    """A valid route, but the method stopped at its iteration or time limit."""
    UNREFINED = 2
    """Refinement could not improve or validate the route; the seed route is returned."""


@dataclass(frozen=True, eq=False)
class PlanResult:
    """A planned route and how it was obtained.

    Attributes
    ----------
    scenario : str
        Scenario name.
    method : str
        Planner that produced the route.
    status : Status
    message : str
    waypoints : ndarray, shape (M, 2)
        The route, start first (read-only).
    exposure : float
        Exact exposure of ``waypoints`` (recomputed with the closed-form kernel).
    length : float
    objective : float
        ``exposure + λ · length``.
    per_threat_exposure : dict of str to float
    topology : dict
        Topology signature and candidate bookkeeping (planner specific).
    timings : dict of str to float
        Seconds per stage (``roadmap_s``, ``search_s``, ``refine_s``, ``total_s``).
    nit, nfev : int
        Iterations and objective evaluations of the refiner (0 if none).
    verification : Verification or None
        The global check of ``plan(..., verify=True)`` (:mod:`routeplan.verify`).
    """

    scenario: str
    method: str
    status: Status
    message: str
    waypoints: np.ndarray
    exposure: float
    length: float
    objective: float
    per_threat_exposure: dict = field(default_factory=dict)
    topology: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    nit: int = 0
    nfev: int = 0
    verification: object = None

    def __post_init__(self):
        wp = np.array(self.waypoints, dtype=float)
        wp.setflags(write=False)
        object.__setattr__(self, "waypoints", wp)

    @property
    def success(self) -> bool:
        """True when the route is valid and the method met its tolerance.

        For ``refined``: the estimated distance of the objective from the limit of
        ever finer routes in its topology is within ``tol`` (relative).
        """
        return self.status == Status.CONVERGED

    def to_dict(self) -> dict:
        """The JSON contract of ``routeplan plan --json`` (see DESIGN.md)."""
        return {
            "scenario": self.scenario,
            "method": self.method,
            "status": self.status.name.lower(),
            "success": self.success,
            "message": self.message,
            "exposure": self.exposure,
            "length": self.length,
            "objective": self.objective,
            "waypoints": self.waypoints.tolist(),
            "per_threat_exposure": dict(self.per_threat_exposure),
            "topology": self.topology,
            "timings": dict(self.timings),
            **({"verification": self.verification.to_dict()} if self.verification is not None else {}),
        }
