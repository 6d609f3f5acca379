"""Lattice baseline: Dijkstra over a regular grid with exact segment costs.

This is what most users would reach for instead of a roadmap: a lattice over the
bounds, 8-connected (axis and diagonal moves) or 16-connected (plus knight moves), each
edge weighted by the exact exposure of its straight segment plus λ · length, searched
with :func:`scipy.sparse.csgraph.dijkstra`. Lattice nodes inside no-fly polygons or
keep-out discs are removed, and so are edges that cross them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from ..core.geometry import segments_clear
from ..errors import InputError, NoRouteError
from ..planning.results import MethodInfo

__all__ = ["grid_route", "lattice", "GridInfo"]


@dataclass(frozen=True)
class GridInfo(MethodInfo):
    """Extras of ``grid``."""

    resolution: int
    connectivity: int
    spacing: float
    """Lattice spacing h."""
    nodes: int
    edges: int

_MOVES = {8: [(1, 0), (0, 1), (1, 1), (1, -1)],
          16: [(1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)]}


def lattice(bounds, resolution):
    """Regular lattice over ``bounds`` with ``resolution`` nodes along the longer side.

    Returns
    -------
    xs, ys : ndarray
        Node coordinates along x and y (equal spacing ``h`` in both).
    h : float
    """
    xmin, ymin, xmax, ymax = bounds
    h = max(xmax - xmin, ymax - ymin) / (resolution - 1)
    nx_ = int(math.floor((xmax - xmin) / h + 1e-9)) + 1
    ny_ = int(math.floor((ymax - ymin) / h + 1e-9)) + 1
    return xmin + h * np.arange(nx_), ymin + h * np.arange(ny_), h


def _check(resolution, connectivity):
    if int(resolution) != resolution or resolution < 3:
        raise InputError(f"resolution must be an integer >= 3, got {resolution!r}")
    if connectivity not in _MOVES:
        raise InputError(f"connectivity must be 8 or 16, got {connectivity!r}")


def grid_route(scenario, resolution=151, connectivity=16):
    """Least-cost lattice path from start to goal.

    Parameters
    ----------
    scenario : Scenario
    resolution : int
        Lattice nodes along the longer side of the bounds (spacing h = extent / (resolution - 1)).
    connectivity : {8, 16}
        Moves per node: axis + diagonal (8) or also knight moves (16).

    Returns
    -------
    waypoints : ndarray, shape (M, 2)
        Start, the lattice nodes of the path, goal.
    info : GridInfo

    Notes
    -----
    Start and goal join the lattice through straight links to the lattice nodes within
    2 h of them (and to each other), weighted exactly like every other edge. With
    ``connectivity = 8`` a straight line at an angle other than a multiple of 45° costs
    up to 8 % more length than it should; 16 moves bring that under 3 %.

    Examples
    --------
    >>> from routeplan import load_scenario
    >>> from routeplan.baselines import grid_route
    >>> wp, info = grid_route(load_scenario("scenarios/single_radar_45.yaml"), resolution=41)
    >>> info.connectivity, len(wp) > 2
    (16, True)
    """
    _check(resolution, connectivity)
    xs, ys, h = lattice(scenario.bounds, int(resolution))
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    shape = gx.shape
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    polys = scenario.obstacles
    alive = np.ones(len(pts), bool)
    if polys:
        import shapely

        for poly in polys:
            alive &= ~shapely.contains_xy(poly, pts[:, 0], pts[:, 1])
    idx = np.arange(len(pts)).reshape(shape)
    us, vs = [], []
    for di, dj in _MOVES[connectivity]:
        i0, i1 = max(0, -di), shape[0] - max(0, di)
        j0, j1 = max(0, -dj), shape[1] - max(0, dj)
        us.append(idx[i0:i1, j0:j1].ravel())
        vs.append(idx[i0 + di:i1 + di, j0 + dj:j1 + dj].ravel())
    u, v = np.concatenate(us), np.concatenate(vs)
    start, goal = np.asarray(scenario.start, float), np.asarray(scenario.goal, float)
    s_id, g_id = len(pts), len(pts) + 1
    allpts = np.vstack([pts, start, goal])
    # start / goal links to the lattice nodes within 2 h, and to each other
    for k, p in ((s_id, start), (g_id, goal)):
        near = np.flatnonzero(np.hypot(*(pts - p).T) <= 2.0 * h + 1e-12)
        u = np.concatenate([u, np.full(len(near), k)])
        v = np.concatenate([v, near])
    u, v = np.append(u, s_id), np.append(v, g_id)
    alive_all = np.concatenate([alive, [True, True]])
    ok = alive_all[u] & alive_all[v]
    u, v = u[ok], v[ok]
    if polys:
        clear = segments_clear(allpts[u], allpts[v], polys)
        u, v = u[clear], v[clear]
    a, b = allpts[u], allpts[v]
    cost = scenario.length_price * np.hypot(*(b - a).T)
    if scenario.threats:
        cost = cost + scenario.field.segment_exposure(a, b)
    finite = np.isfinite(cost)
    u, v, cost = u[finite], v[finite], cost[finite]
    # sparse graphs drop explicit zeros: keep zero-cost edges with the smallest positive weight
    cost = np.maximum(cost, np.finfo(float).tiny)
    n = len(allpts)
    graph = coo_matrix((cost, (u, v)), shape=(n, n)).tocsr()
    dist, pred = dijkstra(graph, directed=False, indices=s_id, return_predecessors=True)
    if not np.isfinite(dist[g_id]):
        raise NoRouteError("no lattice path from start to goal: obstacles wall one off at this resolution")
    path = [g_id]
    while path[-1] != s_id:
        path.append(int(pred[path[-1]]))
    wp = allpts[path[::-1]]
    wp[0], wp[-1] = start, goal
    info = GridInfo(int(resolution), int(connectivity), float(h), int(alive.sum()) + 2, int(len(u)))
    return wp, info
