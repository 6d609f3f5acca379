"""Baseline planners that ``routeplan.plan`` is compared against.

Each module holds one approach and a ``<approach>_route(scenario, ...)`` function that
returns waypoints (start first, goal last) and a dict of method details; the planner
wraps them into a :class:`routeplan.PlanResult` whose exposure is recomputed exactly.

* :mod:`.straight` — the segment from start to goal, or the shortest visibility path
  around no-fly zones and keep-out discs.
* :mod:`.minimax` — the suboptimal technique of seed Sec. 6.4.
* :mod:`.grid` — a lattice planner (8- or 16-connected) with exact edge costs.
* :mod:`.fmm` — fast marching on the exposure density (extra ``[fmm]``), polished by
  the refiner: the reference for the global optimum.
"""

from .fmm import fmm_route
from .grid import grid_route
from .minimax import minimax_route
from .straight import straight_route

__all__ = ["straight_route", "minimax_route", "grid_route", "fmm_route"]
