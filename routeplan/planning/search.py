"""Graph search on the roadmap: Dijkstra / A*, and the k best distinct topologies.

A*'s heuristic is λ·|x − goal|: exposure is never negative, so the remaining objective
is at least λ times the straight-line distance, and the heuristic is admissible (zero
when λ = 0, where A* is Dijkstra).

A list of k shortest simple paths mostly repeats one topology (small detours around the
same threats). Distinct topologies are found instead by repeated searches in which the
edges of every route found so far are made more expensive; each new route is kept only
if its topology signature (:func:`routeplan.topology.topology_signature`) is new, and its
objective is always the true (unpenalised) one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import networkx as nx
import numpy as np

from ..errors import InputError, NoRouteError
from .topology import topology_signature

__all__ = ["Candidate", "shortest_route", "distinct_routes"]


@dataclass(frozen=True, eq=False)
class Candidate:
    """A roadmap route and its bookkeeping."""

    nodes: list
    waypoints: np.ndarray
    signature: tuple
    objective: float
    exposure: float
    length: float


def _heuristic(roadmap, extra_price=0.0):
    lam = roadmap.length_price + extra_price
    goal = roadmap.positions[roadmap.goal]
    pos = roadmap.positions
    if lam == 0:
        return None
    return lambda u, _v: lam * math.hypot(pos[u][0] - goal[0], pos[u][1] - goal[1])


def shortest_route(roadmap, algorithm="astar", weight="weight", extra_price=0.0):
    """Node path of least weight from start to goal.

    Parameters
    ----------
    roadmap : Roadmap
    algorithm : {"astar", "dijkstra"}
    weight : str or callable
        Edge attribute to minimise, or ``weight(u, v, data)`` (as networkx takes it).
    extra_price : float
        Length price already in ``weight`` beyond the roadmap's λ (keeps A*'s
        heuristic as tight as it is admissible).

    Returns
    -------
    list of int
    """
    g, s, t = roadmap.graph, roadmap.start, roadmap.goal
    try:
        if algorithm == "dijkstra":
            return nx.dijkstra_path(g, s, t, weight=weight)
        if algorithm == "astar":
            return nx.astar_path(g, s, t, heuristic=_heuristic(roadmap, extra_price), weight=weight)
    except nx.NetworkXNoPath:
        raise NoRouteError("no roadmap route from start to goal") from None
    raise InputError(f"algorithm must be 'astar' or 'dijkstra', got {algorithm!r}")


def _candidate(roadmap, nodes, sites):
    g = roadmap.graph
    exposure = sum(g.edges[u, v]["exposure"] for u, v in zip(nodes, nodes[1:]))
    length = sum(g.edges[u, v]["length"] for u, v in zip(nodes, nodes[1:]))
    wp = roadmap.path_points(nodes)
    return Candidate(list(nodes), wp, topology_signature(wp, sites), exposure + roadmap.length_price * length,
                     exposure, length)


def distinct_routes(roadmap, sites, k=8, penalty=1.6, max_searches=None, algorithm="astar", extra_price=0.0):
    """Up to ``k`` roadmap routes with pairwise distinct topology signatures.

    Parameters
    ----------
    roadmap : Roadmap
    sites : ndarray, shape (N, 2)
        Threat positions (for the signatures).
    k : int
        Number of distinct topologies wanted (>= 1).
    penalty : float
        Factor applied to the weight of every edge of each route found.
    max_searches : int or None
        Limit on graph searches (default ``6 k``).
    algorithm : {"astar", "dijkstra"}
    extra_price : float
        Searched with every edge's weight raised by ``extra_price`` · its length: routes
        tighter than the least-weight ones (a far detour that the roadmap prices
        cheaply is often a poor seed for the refiner). The candidates' objectives stay
        the true ones.

    Returns
    -------
    list of Candidate
        Sorted by true objective; without ``extra_price`` the first is the
        least-weight roadmap route.
    """
    if k < 1:
        raise InputError("k must be >= 1")
    # the search's own weights, raised along every route found; the roadmap is not touched
    search = {(min(u, v), max(u, v)): d["weight"] + extra_price * d["length"] for u, v, d in roadmap.graph.edges(data=True)}

    def weight(u, v, _data):
        return search[(u, v) if u < v else (v, u)]

    found = {}
    first = shortest_route(roadmap, algorithm, weight=weight, extra_price=extra_price)
    best = _candidate(roadmap, first, sites)
    found[best.signature] = best
    nodes = first
    for _ in range((max_searches or 6 * k) - 1):
        if len(found) >= k:
            break
        for u, v in zip(nodes, nodes[1:]):
            search[(u, v) if u < v else (v, u)] *= penalty
        nodes = shortest_route(roadmap, algorithm, weight=weight, extra_price=extra_price)
        cand = _candidate(roadmap, nodes, sites)
        old = found.get(cand.signature)
        if old is None or (cand.objective + extra_price * cand.length < old.objective + extra_price * old.length):
            found[cand.signature] = cand
    return sorted(found.values(), key=lambda c: c.objective)
