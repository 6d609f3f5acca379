"""The straight-line baseline: start to goal, around obstacles by the shortest way."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.geometry import grown_vertices, segments_clear, shortest_clear_path
from ..errors import NoRouteError
from ..planning.results import MethodInfo

__all__ = ["straight_route", "StraightInfo"]


@dataclass(frozen=True)
class StraightInfo(MethodInfo):
    """Extras of ``straight``."""

    visibility_nodes: int
    """Nodes of the visibility graph searched (0 when the segment is clear)."""


def straight_route(scenario):
    """The straight segment from start to goal, or the shortest path around obstacles.

    When no-fly polygons or keep-out discs block the segment, the route is the
    shortest path in the visibility graph of start, goal and the obstacles' vertices
    (pushed out by 1e-3 of the bounds' size): the shortest obstacle-avoiding path,
    up to that margin.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    waypoints : ndarray, shape (M, 2)
    info : StraightInfo

    Raises
    ------
    NoRouteError
        When obstacles separate start from goal.

    Examples
    --------
    >>> from routeplan import load_scenario
    >>> from routeplan.baselines import straight_route
    >>> wp, info = straight_route(load_scenario("scenarios/single_radar_45.yaml"))
    >>> wp.shape, info
    ((2, 2), StraightInfo(visibility_nodes=0))
    """
    start, goal = np.asarray(scenario.start, float), np.asarray(scenario.goal, float)
    polys = scenario.obstacles
    if segments_clear(start[None], goal[None], polys)[0]:
        return np.array([start, goal]), StraightInfo(0)
    xmin, ymin, xmax, ymax = scenario.bounds
    margin = 1e-3 * max(xmax - xmin, ymax - ymin)
    path = shortest_clear_path(start, goal, polys, margin, scenario.bounds)
    if path is None:
        raise NoRouteError("obstacles separate start from goal: no straight-line route around them")
    return path, StraightInfo(2 + len(grown_vertices(polys, margin, scenario.bounds)))
