"""routeplan: air-vehicle routes that minimise exact exposure to radars and passive sensors.

The package is a pipeline in layers (``docs/architecture.md``): :mod:`routeplan.core`
(numerics on arrays) → :mod:`routeplan.model` → :mod:`routeplan.io` →
:mod:`routeplan.planning` (stages and their types) → :mod:`routeplan.baselines` →
:mod:`routeplan.planner` → :mod:`routeplan.analysis` → plotting and the CLI.

Public API
----------
load_scenario, loads_scenario, scenario_from_dict
    Read and validate scenarios (YAML schema versions 1 and 2: units, lat/lon positions,
    altitude, range-limited threats, detection models; :mod:`routeplan.io.scenario`).
Scenario, Threat, NoFlyZone, Constraints, Kinematics, Detection, Route
    The immutable model (``Kinematics``: a turn radius and headings, for flyable plans;
    ``Detection``: a threat's hazard model).
ThreatField, LocalFrame
    Threats as arrays with heights and range limits, and their exact exposure
    (:mod:`routeplan.core.field`); the local plane of a geographic scenario
    (:mod:`routeplan.core.geo`).
detection
    Probability of detection: the hazard model and single-look curves (Swerling I,
    steady target, North, Albersheim).
route_exposure, route_exposure_grad, segment_exposure
    Exact closed-form exposure kernels (:mod:`routeplan.core.exposure`).
analytic
    The seed's closed-form solutions (:mod:`routeplan.core.analytic`).
plan, compare, PlanResult, PlanDetails, Comparison, Status
    Voronoi roadmap → topologies → direct-method refinement (:mod:`routeplan.planner`,
    :mod:`routeplan.planning.pipeline`), and the baselines side by side.
Planner
    Keeps a plan and replans in flight (the vehicle moved on, threats appeared, moved or
    went), warm-started from it (:mod:`routeplan.replan`).
load_rendezvous, Rendezvous, Vehicle
    Isochronous rendezvous problems (Sec. 6.2; solved by :mod:`routeplan.analysis.rendezvous`).
atr, flight
    Chapter VII: look angles for target recognition (:mod:`routeplan.atr`); flyable paths,
    Dubins and minimum-time paths with a turn radius, exact arc exposure
    (:mod:`routeplan.flight`).

Also: :mod:`routeplan.analysis.shooting` (Sec. 5.3), :mod:`routeplan.planning.fixed_length`
(routes of prescribed length), :mod:`routeplan.analysis.pareto` (exposure against length)
and :mod:`routeplan.analysis.study` (Monte Carlo studies; extra ``[study]``). The module
paths of earlier releases (:data:`MOVED_MODULES`) still import.
"""

import importlib
import importlib.abc
import importlib.util
import sys

from .version import __version__

# Module paths of releases before the layered layout (docs/architecture.md), kept as
# aliases for one release: ``import routeplan.exposure`` gives routeplan.core.exposure.
MOVED_MODULES = {
    "routeplan.exposure": "routeplan.core.exposure",
    "routeplan.analytic": "routeplan.core.analytic",
    "routeplan.scenario_io": "routeplan.io.scenario",
    "routeplan.export": "routeplan.io.export",
    "routeplan.result": "routeplan.planning.results",
    "routeplan.roadmap": "routeplan.planning.roadmap",
    "routeplan.search": "routeplan.planning.search",
    "routeplan.topology": "routeplan.planning.topology",
    "routeplan.refine": "routeplan.planning.refine",
    "routeplan.fixed_length": "routeplan.planning.fixed_length",
    "routeplan.shooting": "routeplan.analysis.shooting",
    "routeplan.pareto": "routeplan.analysis.pareto",
    "routeplan.rendezvous": "routeplan.analysis.rendezvous",
    "routeplan.study": "routeplan.analysis.study",
}


class _MovedModuleFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Import an old module path (and its submodules) as the module it moved to."""

    def find_spec(self, fullname, path=None, target=None):
        if self._target(fullname) is None:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    @staticmethod
    def _target(fullname):
        for old, new in MOVED_MODULES.items():
            if fullname == old or fullname.startswith(old + "."):
                return new + fullname[len(old):]
        return None

    def create_module(self, spec):
        module = importlib.import_module(self._target(spec.name))
        self._own = getattr(self, "_own", {})
        self._own[spec.name] = module.__spec__  # the import machinery sets the old path's next
        return module

    def exec_module(self, module):
        # the module keeps its own spec: with the old path's, its ``__spec__.parent`` and
        # ``__package__`` disagree, and every relative import made inside it later warns
        # (an error under ``-W error``)
        own = self._own.pop(module.__spec__.name, None)
        if own is not None:
            module.__spec__ = own


if not any(isinstance(f, _MovedModuleFinder) for f in sys.meta_path):
    sys.meta_path.insert(0, _MovedModuleFinder())

from . import atr, detection, flight
from .core import analytic, exposure
from .core.field import ThreatField
from .core.geo import LocalFrame
from .core.exposure import (
    route_exposure,
    route_exposure_grad,
    route_length,
    segment_exposure,
)
from .errors import (
    InputError,
    NoOptimumError,
    NoRouteError,
    RouteplanError,
    ScenarioError,
    ScenarioIssue,
)
from .io.scenario import (
    load_rendezvous,
    load_scenario,
    loads_scenario,
    scenario_from_dict,
)
from .model import (
    Constraints,
    Detection,
    Kinematics,
    NoFlyZone,
    Rendezvous,
    Route,
    RouteplanWarning,
    Scenario,
    Threat,
    Vehicle,
)
from .planner import Comparison, compare, plan
from .replan import Planner
from .planning.results import PlanDetails, PlanResult, Status

__all__ = [
    "__version__",
    "analytic",
    "exposure",
    "atr",
    "flight",
    "detection",
    "Kinematics",
    "Detection",
    "ThreatField",
    "LocalFrame",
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
    "Planner",
    "compare",
    "PlanResult",
    "PlanDetails",
    "Comparison",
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
