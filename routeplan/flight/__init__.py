"""Flyable paths (Chapter VII, Secs. 7.4–7.6): poses, paths of arcs and segments with
their exact exposure, Dubins paths, the minimum-time paths of the chapter, corner fillets.

Public API
----------
Pose, Leg, FlightPath
    A pose (radians, counter-clockwise from +x); a path of L / R / S legs
    (:mod:`routeplan.flight.path`).
dubins_shortest, dubins_all, dubins_path, WORDS
    Shortest paths between poses (:mod:`routeplan.flight.dubins`).
min_time_to_point, min_time_to_target_circle, min_time_to_approach, approach_candidates
    Secs. 7.4–7.6 (:mod:`routeplan.flight.min_time`).
arc_exposure, arcs_exposure
    Exact exposure of circular arcs (:mod:`routeplan.core.arc_exposure`).
fillet_route, fillet_margins, path_corners
    Corners cut by tangent arcs, and back (:mod:`routeplan.flight.fillet`).
"""

from ..core.arc_exposure import arc_exposure, arcs_exposure
from .dubins import WORDS, dubins_all, dubins_path, dubins_shortest
from .fillet import fillet_margins, fillet_route, path_corners
from .min_time import (
    ApproachCandidate,
    approach_candidates,
    min_time_to_approach,
    min_time_to_point,
    min_time_to_target_circle,
)
from .path import FlightPath, Leg, Pose

__all__ = [
    "Pose", "Leg", "FlightPath", "WORDS", "dubins_all", "dubins_path", "dubins_shortest",
    "min_time_to_point", "min_time_to_target_circle", "min_time_to_approach", "approach_candidates",
    "ApproachCandidate", "arc_exposure", "arcs_exposure", "fillet_route", "fillet_margins", "path_corners",
]
