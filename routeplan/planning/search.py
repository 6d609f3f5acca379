"""Graph search on the roadmap: Dijkstra / A*, and the k best distinct topologies.

Searches run Dijkstra on CSR arrays of the roadmap (built once per roadmap): exact
least-weight routes, as A* with the admissible heuristic λ·|x − goal| found them before.
With the ``[fast]`` extra one compiled loop searches and returns the route's nodes and
edge rows (:mod:`~routeplan.planning.search_compiled`: a roadmap's dozen-odd searches
for the candidates 4.3-4.6 → 2.3-3.1 ms at 20 threats, 7.4 → 4.7 ms at 100, 27 → 18 ms
at 1000, the same routes); without it scipy's compiled Dijkstra.

A list of k shortest simple paths mostly repeats one topology (small detours around the
same threats). Distinct topologies are found instead by repeated searches in which the
edges of every route found so far are made more expensive; each new route is kept only
if its topology signature (:func:`routeplan.topology.topology_signature`) is new, and its
objective is always the true (unpenalised) one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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
    rows: list | None = None
    """The rows of its edges in ``roadmap.edges``, in path order (None: not known)."""
    exact: bool = False
    """Are ``objective``, ``exposure`` and ``length`` those the refiner computes for
    ``waypoints`` on a field it costs exactly (a seed from outside the roadmap), not sums
    of the roadmap's edges?"""


class _Arrays:
    """The roadmap as CSR arrays for the searches (built once per roadmap)."""

    def __init__(self, roadmap):
        e = roadmap.edges
        uv, self.weight, self.length, self.exposure = e.uv, e.weight, e.length, e.exposure
        self.edges = e
        n = max(len(roadmap.positions), int(uv.max(initial=-1)) + 1)
        rows = np.concatenate([uv[:, 0], uv[:, 1]])
        cols = np.concatenate([uv[:, 1], uv[:, 0]])
        eid = np.concatenate([np.arange(len(uv)), np.arange(len(uv))])
        order = np.lexsort((cols, rows))
        self.cols, self.eid = cols[order], eid[order]
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n))])
        self.n = n
        self._matrix = None  # the CSR matrix, built once; each search sets its weights

    def edge_ids(self, nodes):
        """The ids of the edges along a node path (:meth:`RoadmapEdges.ids`)."""
        return self.edges.ids(nodes)

    def path(self, weights, start, goal):
        """Least-weight node path under per-edge ``weights`` (E,)."""
        return self.route(weights, start, goal)[0]

    def route(self, weights, start, goal):
        """``(nodes, rows)``: the least-weight node path under per-edge ``weights`` (E,) and
        its edges' rows (None when not known without a lookup).

        With the ``[fast]`` extra one compiled search
        (:func:`~routeplan.planning.search_compiled.least_weight_route`), else scipy's.
        """
        compiled = _compiled_route()
        if compiled is not None:
            nodes, rows = compiled(self.indptr, self.cols, self.eid, np.ascontiguousarray(weights, dtype=np.float64),
                                   int(start), int(goal))
            if len(nodes) == 0:
                raise NoRouteError("no roadmap route from start to goal")
            return nodes.tolist(), rows.tolist()
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import dijkstra

        if self._matrix is None:
            self._matrix = csr_matrix((weights[self.eid], self.cols, self.indptr), shape=(self.n, self.n))
        else:
            self._matrix.data[:] = weights[self.eid]
        dist, pred = dijkstra(self._matrix, directed=True, indices=start, return_predecessors=True)
        if not math.isfinite(dist[goal]):
            raise NoRouteError("no roadmap route from start to goal")
        out = [int(goal)]
        while out[-1] != start:
            out.append(int(pred[out[-1]]))
        return out[::-1], None


_route_fn = None

COMPILED_SEARCHES = True
"""Run all of :func:`distinct_routes`' searches in one compiled call when the compiled
search is in use (:func:`~routeplan.planning.search_compiled.penalised_routes`): the
same candidates as its Python loop of single searches, which False runs."""


def _compiled_route():
    """:func:`routeplan.planning.search_compiled.least_weight_route` when the compiled
    kernels are in use (:func:`~routeplan.core.exposure.compiled_kernel_available`), else None."""
    global _route_fn
    from ..core.exposure import compiled_kernel_available

    if not compiled_kernel_available():
        return None
    if _route_fn is None:
        try:
            from .search_compiled import least_weight_route
        except ImportError:  # numba without the pieces it needs: scipy's
            least_weight_route = False
        _route_fn = least_weight_route
    return _route_fn or None


def _arrays(roadmap):
    arr = getattr(roadmap, "_search_arrays", None)
    if arr is None:
        arr = _Arrays(roadmap)
        roadmap._search_arrays = arr
    return arr


def shortest_route(roadmap, algorithm="astar", weight="weight", extra_price=0.0):
    """Node path of least weight from start to goal.

    Parameters
    ----------
    roadmap : Roadmap
    algorithm : {"astar", "dijkstra"}
        Both give the least-weight route; both run a compiled Dijkstra on the
        roadmap's CSR arrays (on a roadmap of 10⁴ threats, 20 networkx A* searches took
        3.3 s). The name is kept for the option's users.
    weight : str or ndarray
        Edge attribute to minimise (``"weight"`` or ``"length"``), or one weight per edge
        in the order of ``roadmap.edges`` (:class:`~routeplan.planning.roadmap.RoadmapEdges`).
    extra_price : float
        Raise every edge's weight by ``extra_price`` · its length.

    Returns
    -------
    list of int
    """
    return _route(roadmap, algorithm, weight, extra_price)[0]


def _route(roadmap, algorithm="astar", weight="weight", extra_price=0.0):
    """:func:`shortest_route`'s node path and its edge rows (:meth:`_Arrays.route`)."""
    if algorithm not in ("astar", "dijkstra"):
        raise InputError(f"algorithm must be 'astar' or 'dijkstra', got {algorithm!r}")
    arr = _arrays(roadmap)
    if isinstance(weight, str):
        if weight not in ("weight", "length"):
            raise InputError(f"weight must be 'weight' or 'length', got {weight!r}")
        weight = arr.weight if weight == "weight" else arr.length
    w = np.asarray(weight, float) + extra_price * arr.length
    nodes, rows = arr.route(w, roadmap.start, roadmap.goal)
    return nodes, (rows if rows is not None else arr.edge_ids(nodes))


def _candidate(roadmap, nodes, sites, ids=None, signature=None):
    """The :class:`Candidate` of a node path: its edges' exposures and lengths summed in
    the path's order, its waypoints and their topology signature (``ids``: the path's
    edge rows, ``signature`` its signature, when known)."""
    arr = _arrays(roadmap)
    if ids is None:
        ids = arr.edge_ids(nodes)
    exposure = sum(arr.exposure[ids].tolist())
    length = sum(arr.length[ids].tolist())
    wp = roadmap.path_points(nodes)
    if signature is None:
        signature = topology_signature(wp, sites)
    return Candidate(list(nodes), wp, signature, exposure + roadmap.length_price * length, exposure, length,
                     list(ids))


def _keep(found, cand, extra_price):
    """Keep ``cand`` in ``found`` (signature -> Candidate) unless a route of its topology
    at least as cheap (with ``extra_price`` · length) is there."""
    old = found.get(cand.signature)
    if old is None or (cand.objective + extra_price * cand.length < old.objective + extra_price * old.length):
        found[cand.signature] = cand


def _penalised_compiled(roadmap, arr, search, sites, k, max_searches, penalty, extra_price):
    """:func:`distinct_routes`' searches in one compiled call
    (:func:`~routeplan.planning.search_compiled.penalised_routes`: the same searches,
    penalties and signatures), then its candidates: ``{signature: Candidate}``."""
    from .search_compiled import penalised_routes

    sites = np.asarray(sites, float).reshape(-1, 2)
    nodes, node_at, rows, sig_site, sig_wind, sig_at = penalised_routes(
        arr.indptr, arr.cols, arr.eid, np.ascontiguousarray(search, dtype=np.float64), int(roadmap.start),
        int(roadmap.goal), np.ascontiguousarray(roadmap.positions, dtype=np.float64),
        np.ascontiguousarray(sites[:, 0]), np.ascontiguousarray(sites[:, 1]), int(k), int(max_searches),
        float(penalty))
    if len(node_at) < 2:
        raise NoRouteError("no roadmap route from start to goal")
    found = {}
    nodes, rows, sig_site, sig_wind = nodes.tolist(), rows.tolist(), sig_site.tolist(), sig_wind.tolist()
    node_at, sig_at = node_at.tolist(), sig_at.tolist()
    for s in range(len(node_at) - 1):
        a, b = node_at[s], node_at[s + 1]
        sig = tuple(zip(sig_site[sig_at[s]:sig_at[s + 1]], sig_wind[sig_at[s]:sig_at[s + 1]]))
        _keep(found, _candidate(roadmap, nodes[a:b], sites, rows[a - s:b - s - 1], sig), extra_price)
    return found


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
    if algorithm not in ("astar", "dijkstra"):
        raise InputError(f"algorithm must be 'astar' or 'dijkstra', got {algorithm!r}")
    # the search's own weights, raised along every route found; the roadmap is not touched
    arr = _arrays(roadmap)
    search = arr.weight + extra_price * arr.length
    if COMPILED_SEARCHES and _compiled_route() is not None:
        found = _penalised_compiled(roadmap, arr, search, sites, k, max_searches or 6 * k, penalty, extra_price)
        return sorted(found.values(), key=lambda c: c.objective)

    found = {}
    nodes, ids = _route(roadmap, algorithm, weight=search)
    best = _candidate(roadmap, nodes, sites, ids)
    found[best.signature] = best
    for _ in range((max_searches or 6 * k) - 1):
        if len(found) >= k:
            break
        search[ids] *= penalty
        nodes, ids = _route(roadmap, algorithm, weight=search)
        _keep(found, _candidate(roadmap, nodes, sites, ids), extra_price)
    return sorted(found.values(), key=lambda c: c.objective)
