"""Dijkstra's least-weight route compiled with numba (extra ``[fast]``), for :mod:`routeplan.planning.search`.

:func:`~routeplan.planning.search.distinct_routes` searches the roadmap a dozen times or
more per plan, each time with new weights. scipy's compiled Dijkstra spends most of
such a call outside the search (validating and converting the graph: 60-90 µs on
roadmaps of 20-100 threats), builds the whole tree of least-weight routes, and leaves
the path to be walked back, and its edges looked up, in Python (a quarter of the
candidates' time at 10³ threats). Here one compiled loop searches the same CSR arrays
with a binary heap in arrays, stops when the goal is settled, and returns the path's nodes and
edge rows.

The distances are the same sums in the same order (each node's distance is its
predecessor's plus the edge's weight), so the route is scipy's whenever the least
weight is reached by one route only; of two routes of exactly equal weight either may
be returned (``tests/test_search.py`` compares both on random roadmaps).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["least_weight_route"]


@njit(cache=True, inline="always")
def _push(hd, hv, size, d, v):
    """Put ``(d, v)`` on the binary min-heap ``hd``, ``hv`` of ``size`` entries; the new size."""
    i = size
    while i > 0:
        parent = (i - 1) >> 1
        if hd[parent] <= d:
            break
        hd[i], hv[i] = hd[parent], hv[parent]
        i = parent
    hd[i], hv[i] = d, v
    return size + 1


@njit(cache=True, inline="always")
def _pop(hd, hv, size):
    """Take the least entry off the heap: ``(d, v, new size)``."""
    d, v = hd[0], hv[0]
    size -= 1
    last_d, last_v = hd[size], hv[size]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size and hd[c + 1] < hd[c]:
            c += 1
        if hd[c] >= last_d:
            break
        hd[i], hv[i] = hd[c], hv[c]
        i = c
    if size > 0:
        hd[i], hv[i] = last_d, last_v
    return d, v, size


@njit(cache=True, error_model="numpy", nogil=True)
def least_weight_route(indptr, cols, eid, weights, start, goal):
    """Nodes and edge rows of a least-weight route from ``start`` to ``goal``.

    Parameters
    ----------
    indptr, cols, eid : ndarray of int64
        The roadmap as CSR arrays, both directions of every edge: node ``u``'s
        neighbours are ``cols[indptr[u]:indptr[u + 1]]``, through edge rows ``eid``.
    weights : ndarray of float64, shape (E,)
        Non-negative weight of each edge row.
    start, goal : int

    Returns
    -------
    nodes : ndarray of int64
        From ``start`` to ``goal``; empty when the goal cannot be reached.
    edges : ndarray of int64
        The edge row of each step (one fewer).
    """
    n = indptr.shape[0] - 1
    dist = np.full(n, np.inf)
    prev = np.full(n, -1, np.int64)  # the node each node was reached from
    row = np.full(n, -1, np.int64)  # and the edge row it was reached by
    done = np.zeros(n, np.bool_)
    cap = cols.shape[0] + 1  # each entry of the CSR pushes at most once
    hd = np.empty(cap)
    hv = np.empty(cap, np.int64)
    dist[start] = 0.0
    size = _push(hd, hv, 0, 0.0, start)
    while size > 0:
        d, u, size = _pop(hd, hv, size)
        if done[u]:
            continue
        done[u] = True
        if u == goal:
            break
        for k in range(indptr[u], indptr[u + 1]):
            v = cols[k]
            if done[v]:
                continue
            nd = d + weights[eid[k]]
            if nd < dist[v]:
                dist[v] = nd
                prev[v] = u
                row[v] = eid[k]
                size = _push(hd, hv, size, nd, v)
    if not done[goal]:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    steps = 0
    v = goal
    while v != start:
        v = prev[v]
        steps += 1
    nodes = np.empty(steps + 1, np.int64)
    edges = np.empty(steps, np.int64)
    v = goal
    for s in range(steps, 0, -1):
        nodes[s] = v
        edges[s - 1] = row[v]
        v = prev[v]
    nodes[0] = start
    return nodes, edges
