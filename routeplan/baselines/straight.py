"""The straight-line baseline: start to goal, around obstacles by the shortest way."""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np

from ..errors import NoRouteError
from ..roadmap import _segments_clear, obstacles

__all__ = ["straight_route"]


def _grown_vertices(polys, margin, bounds):
    """Vertices of every obstacle pushed out by ``margin`` (mitred), inside ``bounds``."""
    pts = []
    for poly in polys:
        grown = poly.buffer(margin, join_style="mitre", mitre_limit=10.0)
        ring = np.asarray(grown.exterior.coords)[:-1]
        inside = ((ring[:, 0] >= bounds[0]) & (ring[:, 0] <= bounds[2])
                  & (ring[:, 1] >= bounds[1]) & (ring[:, 1] <= bounds[3]))
        pts.append(ring[inside])
    return np.vstack(pts) if pts else np.empty((0, 2))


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
    info : dict
        ``{"visibility_nodes": int}`` (0 when the segment is clear).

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
    ((2, 2), {'visibility_nodes': 0})
    """
    start, goal = np.asarray(scenario.start, float), np.asarray(scenario.goal, float)
    polys = obstacles(scenario)
    if _segments_clear(start[None], goal[None], polys)[0]:
        return np.array([start, goal]), {"visibility_nodes": 0}
    xmin, ymin, xmax, ymax = scenario.bounds
    margin = 1e-3 * max(xmax - xmin, ymax - ymin)
    pts = np.vstack([start, goal, _grown_vertices(polys, margin, scenario.bounds)])
    pairs = np.array(list(itertools.combinations(range(len(pts)), 2)))
    clear = _segments_clear(pts[pairs[:, 0]], pts[pairs[:, 1]], polys)
    graph = nx.Graph()
    for (u, v) in pairs[clear]:
        graph.add_edge(int(u), int(v), weight=float(np.hypot(*(pts[u] - pts[v]))))
    try:
        nodes = nx.dijkstra_path(graph, 0, 1)
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        raise NoRouteError("obstacles separate start from goal: no straight-line route around them") from None
    return pts[nodes], {"visibility_nodes": len(pts)}
