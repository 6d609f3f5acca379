"""What the planning stages hand each other and return, in ``scipy.optimize``'s vocabulary.

Every result has ``success``, ``status``, ``message``, ``nit`` and ``nfev``; a
Lagrange multiplier is always called ``price``. A planner never returns ``None`` or a
tuple: :func:`routeplan.plan` returns a :class:`PlanResult` whose
``success``/``status``/``message`` say how it went, and raises only for bad input
(:class:`~routeplan.errors.InputError`, :class:`~routeplan.errors.ScenarioError`) or
when no route exists (:class:`~routeplan.errors.NoRouteError`).

The stages of ``method="refined"`` (``docs/architecture.md``)::

    Roadmap --search--> Candidate --topology--> Passage --refine--> RefineResult
         \\________________ CandidateRecord (one per candidate) ________________/
                                       |
                 PlanResult(info=RefinedInfo, details=PlanDetails)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from enum import IntEnum

import numpy as np

from ..core.polyline import polyline_length
from .topology import topology_signature

__all__ = ["Status", "StageRecord", "RefineResult", "CandidateRecord", "CandidateSummary", "RefinedInfo",
           "PlanDetails", "PlanResult", "MethodInfo"]


class Status(IntEnum):
    """How a plan ended (``PlanResult.status``)."""

    CONVERGED = 0
    """The method met its convergence tolerance."""
    ITERATION_LIMIT = 1
    """A valid route, but the method stopped at its iteration or time limit."""
    UNREFINED = 2
    """Refinement could not improve or validate the route; the seed route is returned."""
    INFEASIBLE = 3
    """No route meets a constraint (``max_detection_probability``): the route closest to
    meeting it is returned."""


def _plain(value):
    """JSON-ready copy of an info field: arrays and tuples become lists."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, MethodInfo):
        return value.to_dict()
    if isinstance(value, Status):
        return value.name
    return value


@dataclass(frozen=True)
class MethodInfo:
    """Base of a method's typed extras (``PlanResult.info``).

    ``to_dict`` gives the fields as plain data, leaving out those that are None;
    ``topology_entries`` what the method adds to the JSON contract's ``topology``
    object (under the method's name, unless a subclass says otherwise).
    """

    def to_dict(self) -> dict:
        """The fields as JSON-ready data (None fields left out)."""
        return {f.name: _plain(getattr(self, f.name)) for f in fields(self) if getattr(self, f.name) is not None}

    def topology_entries(self, method: str) -> dict:
        """Entries of ``PlanResult.to_dict()["topology"]`` besides the signature."""
        return {method: self.to_dict()}


@dataclass(frozen=True)
class StageRecord:
    """One resolution stage of the refiner (Eq. 5.2)."""

    points: int
    """Waypoints of the stage."""
    objective: float
    """Exact objective of the stage's route."""
    valid: bool
    """Inside the bounds and clear of every obstacle."""
    optimizer: str
    """How the stage's Newton iteration ended."""


@dataclass(frozen=True, eq=False)
class RefineResult:
    """Outcome of :func:`routeplan.planning.refine.refine_route`."""

    waypoints: np.ndarray
    objective: float
    exposure: float
    length: float
    status: Status
    message: str
    nit: int = 0
    nfev: int = 0
    stages: tuple = ()
    """The :class:`StageRecord` of every stage, in order."""
    error_estimate: float = math.nan
    """Estimated relative distance of ``objective`` from the limit of ever finer
    polylines in this topology (:func:`~routeplan.planning.refine.resolution_error`);
    NaN when unknown."""

    def __post_init__(self):
        object.__setattr__(self, "stages", tuple(self.stages))

    @classmethod
    def for_route(cls, w, scenario, status=Status.UNREFINED, message="refinement did not improve the seed route",
                  nit=0, nfev=0, stages=()):
        """A result for route ``w`` with its exact numbers on ``scenario``."""
        e = scenario.exposure_field.route_exposure(w) if scenario.threats else 0.0
        ln = polyline_length(w)
        goal = e if scenario.field is scenario.exposure_field else scenario.field.route_exposure(w)
        return cls(np.asarray(w, float), goal + scenario.length_price * ln, e, ln, status, message, nit, nfev,
                   stages)

    @property
    def success(self) -> bool:
        """True when the refiner met its tolerance."""
        return self.status == Status.CONVERGED

    @property
    def valid_objectives(self) -> list:
        """Objectives of the valid stages, in order (for the resolution error)."""
        return [st.objective for st in self.stages if st.valid]


@dataclass(frozen=True)
class CandidateSummary(MethodInfo):
    """One candidate topology in ``RefinedInfo.candidates`` (and in the JSON contract)."""

    signature: tuple
    roadmap_objective: float
    criterion: tuple
    """The Sec. 6.3 criterion of each go-between passage (dicts)."""
    pruned: bool
    refined_objective: float | None
    """Objective after the last refinement it received; None when pruned."""
    chosen: bool

    def to_dict(self) -> dict:
        out = super().to_dict()
        out["refined_objective"] = self.refined_objective  # null for pruned candidates
        return out


@dataclass(frozen=True, eq=False)
class CandidateRecord:
    """Everything the ``refined`` pipeline learnt about one candidate topology."""

    candidate: object
    """The roadmap route (:class:`~routeplan.planning.search.Candidate`)."""
    passages: tuple = ()
    """Its :class:`~routeplan.planning.topology.Passage` list, with the criterion."""
    pruned: bool = False
    coarse: RefineResult | None = None
    """Refined once at the coarse resolution (every kept candidate)."""
    raced: RefineResult | None = None
    """Its last stage in the finalists' race, if it ran."""
    refined: RefineResult | None = None
    """Refined to full resolution (the finalists)."""
    chosen: bool = False

    @property
    def best(self) -> RefineResult | None:
        """The most refined result it has."""
        return self.refined or self.raced or self.coarse

    @property
    def waypoints(self) -> np.ndarray:
        """Its most refined route (the roadmap route when pruned)."""
        return self.best.waypoints if self.best is not None else self.candidate.waypoints

    def runs(self):
        """Its refiner results, coarse to full."""
        return [r for r in (self.coarse, self.raced, self.refined) if r is not None]

    def summary(self) -> CandidateSummary:
        """The record as it enters :class:`RefinedInfo`."""
        best = self.best
        return CandidateSummary(
            signature=tuple(self.candidate.signature), roadmap_objective=self.candidate.objective,
            criterion=tuple(p.to_dict() for p in self.passages if p.ratio is not None), pruned=self.pruned,
            refined_objective=None if best is None else best.objective, chosen=self.chosen,
        )


@dataclass(frozen=True)
class RefinedInfo(MethodInfo):
    """Extras of ``method="refined"``: the roadmap and every candidate topology."""

    roadmap: MethodInfo
    """The roadmap's size (:class:`~routeplan.planning.roadmap.RoadmapInfo`)."""
    candidates: tuple
    """A :class:`CandidateSummary` per candidate, best roadmap objective first."""
    pruned: int
    kept: int

    def topology_entries(self, method: str) -> dict:
        return self.to_dict()


def _objective(scenario, exposure, per, length):
    """``exposure + λ · length``, or the detection hazard + λ · length (objective 'detection')."""
    goal = exposure if scenario.objective == "exposure" else float(np.dot(per, scenario.hazard_scales))
    return goal + scenario.length_price * length


def _world(scenario, per, wp):
    """Detection probabilities and geographic waypoints of a route (PlanResult fields)."""
    out = {}
    scales = scenario.hazard_scales
    has = ~np.isnan(scales)
    if np.any(has):
        hazard = np.where(has, scales * np.asarray(per, float), 0.0)
        out["detection_probability"] = float(-np.expm1(-hazard.sum()))
        out["per_threat_detection_probability"] = {t.id: float(-np.expm1(-h))
                                                   for t, h, ok in zip(scenario.threats, hazard, has) if ok}
    if getattr(scenario, "terrain", None) is not None:
        out["terrain"] = scenario.terrain.to_dict()
    if scenario.frame is not None:
        ll = scenario.frame.points_to_geo(wp)
        alt_m = scenario.altitude * scenario.frame.scale
        out["geo"] = {"crs": scenario.frame.to_dict(), "altitude": scenario.altitude,
                      "waypoints_geo": [[float(a), float(b), alt_m] for a, b in ll]}
    return out


@dataclass(frozen=True, eq=False)
class PlanDetails:
    """What ``plan(..., keep_details=True)`` keeps for plots and studies (not in JSON)."""

    roadmap: object = None
    """The :class:`~routeplan.planning.roadmap.Roadmap`, or None for a baseline."""
    candidates: tuple = ()
    """A :class:`CandidateRecord` per candidate topology (``refined`` only)."""


@dataclass(frozen=True, eq=False)
class PlanResult:
    r"""A planned route and how it was obtained.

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
    signature : tuple
        The route's topology signature (:func:`~routeplan.planning.topology.topology_signature`).
    info : MethodInfo or None
        The method's typed extras (:class:`RefinedInfo`, the roadmap's or a baseline's).
    timings : dict of str to float
        Seconds per stage (``roadmap_s``, ``search_s``, ``topology_s``, ``refine_s``,
        ``total_s``; a replan adds ``edit_s``, :meth:`routeplan.replan.Planner.replan`).
    nit, nfev : int
        Iterations and objective evaluations of the refiner (0 if none).
    verification : Verification or None
        The global check of ``plan(..., verify=True)`` (:mod:`routeplan.verify`).
    details : PlanDetails or None
        Filled by ``plan(..., keep_details=True)``; not part of :meth:`to_dict`.
    flight : FlightPath or None
        For a scenario with a ``vehicle``: the path flown, arcs of the turn radius and
        segments (:mod:`routeplan.flight`). ``waypoints`` are then the ends of its legs,
        and ``exposure``, ``length`` and ``per_threat_exposure`` are those of the path
        flown (arc by arc, exact), not of the polyline through the waypoints.
    flight_exposure : tuple of float
        Exposure of each leg of ``flight``.
    flyable : FlyableInfo or None
        How the flyable stage went (:mod:`routeplan.planning.flyable`).
    detection_probability : float or None
        :math:`1 - e^{-\sum_j k_j J_j}` over the threats with a detection model
        (:mod:`routeplan.detection`); None when no threat has one.
    per_threat_detection_probability : dict of str to float
        :math:`1 - e^{-k_j J_j}` of each threat with a detection model.
    terrain : dict or None
        The DEM that masked the threats: source, extent, spacing, and the resolution to
        which visibility boundaries were located.
    geo : dict or None
        For a geographic scenario: ``crs`` (the local plane) and ``waypoints_geo``,
        ``[[lat, lon, alt_m], ...]`` (altitude in metres).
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
    signature: tuple = ()
    info: MethodInfo | None = None
    timings: dict = field(default_factory=dict)
    nit: int = 0
    nfev: int = 0
    verification: object = None
    details: PlanDetails | None = field(default=None, repr=False)
    flight: object = None
    flight_exposure: tuple = ()
    flyable: object = None
    terrain: dict | None = None
    detection_probability: float | None = None
    per_threat_detection_probability: dict = field(default_factory=dict)
    geo: dict | None = None

    def __post_init__(self):
        wp = np.array(self.waypoints, dtype=float)
        wp.setflags(write=False)
        object.__setattr__(self, "waypoints", wp)

    @classmethod
    def from_waypoints(cls, scenario, method, waypoints, status, message, *, info=None, timings=None, nit=0,
                       nfev=0):
        """A result whose numbers (exposure, length, objective, signature) are recomputed
        exactly from ``waypoints`` on ``scenario``."""
        wp = np.asarray(waypoints, float)
        fld = scenario.exposure_field
        per = fld.route_exposure(wp, per_threat=True) if scenario.threats else np.zeros(0)
        exposure = fld.route_exposure(wp) if scenario.threats else 0.0
        length = polyline_length(wp)
        sig = tuple(tuple(s) for s in topology_signature(wp, scenario.threat_arrays()[0]))
        return cls(
            scenario=scenario.name, method=method, status=status, message=message, waypoints=wp,
            exposure=exposure, length=length, objective=_objective(scenario, exposure, per, length),
            per_threat_exposure={t.id: float(v) for t, v in zip(scenario.threats, per)}, signature=sig,
            info=info, timings=dict(timings or {}), nit=nit, nfev=nfev, **_world(scenario, per, wp),
        )

    @classmethod
    def from_flight(cls, scenario, method, flight, status, message, *, flyable=None, info=None, timings=None,
                    nit=0, nfev=0):
        """A result for the flight path ``flight``: every number recomputed exactly from
        the arcs and segments flown (:meth:`FlightPath.exposure_matrix`)."""
        mat = flight.exposure_matrix(scenario.exposure_field)
        per_leg = mat.sum(axis=1)
        per = mat.sum(axis=0)
        exposure = float(per_leg.sum())
        length = flight.length
        sig = tuple(tuple(s) for s in topology_signature(flight.sample(flight.radius / 8),
                                                         scenario.threat_arrays()[0]))
        wp = flight.waypoints()
        return cls(
            scenario=scenario.name, method=method, status=status, message=message, waypoints=wp,
            exposure=exposure, length=length, objective=_objective(scenario, exposure, per, length),
            per_threat_exposure={t.id: float(v) for t, v in zip(scenario.threats, per)},
            signature=sig, info=info, timings=dict(timings or {}), nit=nit, nfev=nfev, flight=flight,
            flight_exposure=tuple(float(v) for v in per_leg), flyable=flyable, **_world(scenario, per, wp),
        )

    @property
    def success(self) -> bool:
        """True when the route is valid and the method met its tolerance.

        For ``refined``: the estimated distance of the objective from the limit of
        ever finer routes in its topology is within ``tol`` (relative).
        """
        return self.status == Status.CONVERGED

    def with_details(self, details):
        """The same result with :attr:`details` set."""
        return replace(self, details=details)

    @property
    def topology(self) -> dict:
        """The JSON contract's ``topology`` object: the signature and the method's extras."""
        out = {"signature": [list(s) for s in self.signature]}
        if self.info is not None:
            out.update(self.info.topology_entries(self.method))
        return out

    def to_dict(self) -> dict:
        """The JSON contract of ``routeplan plan --json`` (``docs/architecture.md``)."""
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
            **({"detection_probability": self.detection_probability,
                "per_threat_detection_probability": dict(self.per_threat_detection_probability)}
               if self.detection_probability is not None else {}),
            **(dict(self.geo) if self.geo is not None else {}),
            **({"terrain": dict(self.terrain)} if self.terrain is not None else {}),
            **({"verification": self.verification.to_dict()} if self.verification is not None else {}),
            **({"flight": {**self.flight.to_dict(leg_exposure=self.flight_exposure),
                           **({"stage": self.flyable.to_dict()} if self.flyable is not None else {})}}
               if self.flight is not None else {}),
        }
