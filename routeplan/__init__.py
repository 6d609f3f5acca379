"""routeplan: air-vehicle routes that minimise exact exposure to radars and passive sensors.

Public API
----------
load_scenario, loads_scenario, scenario_from_dict
    Read and validate scenarios (YAML schema version 1).
Scenario, Threat, NoFlyZone, Constraints, Route
    The immutable model.
route_exposure, route_exposure_grad, segment_exposure
    Exact closed-form exposure kernels (:mod:`routeplan.exposure`).
analytic
    The seed's closed-form solutions (:mod:`routeplan.analytic`).
plan, compare
    Voronoi roadmap → topologies → direct-method refinement (:mod:`routeplan.planner`),
    and the baselines side by side.
load_rendezvous, Rendezvous, Vehicle
    Isochronous rendezvous problems (Sec. 6.2; solved by :mod:`routeplan.rendezvous`).

Also: :mod:`routeplan.shooting` (Sec. 5.3), :mod:`routeplan.fixed_length` (routes of
prescribed length), :mod:`routeplan.pareto` (exposure against length) and
:mod:`routeplan.study` (Monte Carlo studies; extra ``[study]``).
"""

__version__ = "0.1.0"

from . import analytic, exposure
from .errors import (
    InputError,
    NoOptimumError,
    NoRouteError,
    RouteplanError,
    ScenarioError,
    ScenarioIssue,
)
from .exposure import (
    route_exposure,
    route_exposure_grad,
    route_length,
    segment_exposure,
)
from .model import Constraints, NoFlyZone, Rendezvous, Route, RouteplanWarning, Scenario, Threat, Vehicle
from .planner import compare, plan
from .result import PlanResult, Status
from .scenario_io import load_rendezvous, load_scenario, loads_scenario, scenario_from_dict

__all__ = [
    "__version__",
    "analytic",
    "exposure",
    "load_scenario",
    "loads_scenario",
    "scenario_from_dict",
    "load_rendezvous",
    "Scenario",
    "Rendezvous",
    "Vehicle",
    "Threat",
    "NoFlyZone",
    "Constraints",
    "Route",
    "plan",
    "compare",
    "PlanResult",
    "Status",
    "route_exposure",
    "route_exposure_grad",
    "route_length",
    "segment_exposure",
    "RouteplanError",
    "ScenarioError",
    "ScenarioIssue",
    "NoRouteError",
    "NoOptimumError",
    "InputError",
    "RouteplanWarning",
]
