"""Dijkstra's least-weight route compiled with numba (extra ``[fast]``), for :mod:`routeplan.planning.search`.

:func:`~routeplan.planning.search.distinct_routes` searches the roadmap a dozen times or
more per plan, each time with new weights. scipy's compiled Dijkstra spends most of
such a call outside the search (validating and converting the graph: 60-90 µs on
roadmaps of 20-100 threats), builds the whole tree of least-weight routes, and leaves
the path to be walked back, and its edges looked up, in Python (a quarter of the
candidates' time at 10³ threats). Here one compiled loop searches the same CSR arrays
with a binary heap in arrays, stops when the goal is settled, and returns the path's nodes and
edge rows.

:func:`penalised_routes` runs all of ``distinct_routes``' searches in one call: the
route, the winding numbers of its loop about the sites (its topology signature, as
:func:`~routeplan.planning.topology.winding_numbers` counts them), the penalty on its
edges, until ``k`` signatures are found; only the candidates are then built in Python
(at 100 threats 2.2 against 3.7 ms for the loop of single compiled searches).

The distances are the same sums in the same order (each node's distance is its
predecessor's plus the edge's weight), so the route is scipy's whenever the least
weight is reached by one route only; of two routes of exactly equal weight either may
be returned (``tests/test_search.py`` compares both on random roadmaps).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .topology_compiled import crossing

__all__ = ["least_weight_route", "penalised_routes"]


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


@njit(cache=True, error_model="numpy", nogil=True)
def _winding(nodes, positions, order, ys, sx, sy, wind, seen, touched):
    """Winding numbers about the sites of the loop "path ``nodes``, then back to its
    first node" into ``wind`` (zero on entry); returns how many sites it touched, their
    indices in ``touched[:count]`` (``seen`` marks them; False on entry).

    The comparisons of :func:`~routeplan.planning.topology.winding_numbers` (its compiled
    form): only the sites inside the loop's bounding box count, and an edge tests only
    the sites of its half-open height span ``[min y, max y)`` (``order``: the sites by
    height, ``ys`` their heights), each step its :func:`~routeplan.planning.topology_compiled.crossing`.
    """
    m = nodes.shape[0]
    xlo, xhi = np.inf, -np.inf
    ylo, yhi = np.inf, -np.inf
    for s in range(m):
        x, y = positions[nodes[s], 0], positions[nodes[s], 1]
        xlo, xhi = min(xlo, x), max(xhi, x)
        ylo, yhi = min(ylo, y), max(yhi, y)
    count = 0
    if m < 2:  # the loop of one node has fewer than 3 points: no winding
        return count
    for e in range(m):
        ax, ay = positions[nodes[e], 0], positions[nodes[e], 1]
        nb = nodes[e + 1] if e + 1 < m else nodes[0]
        bx, by = positions[nb, 0], positions[nb, 1]
        lo, hi = min(ay, by), max(ay, by)
        first = np.searchsorted(ys, lo, side="left")
        last = np.searchsorted(ys, hi, side="left")
        for q in range(first, last):
            j = order[q]
            px, py = sx[j], sy[j]
            if not (px >= xlo and px <= xhi and py >= ylo and py <= yhi):
                continue  # outside the loop's bounding box: winding 0
            step = crossing(ax, ay, bx, by, px, py)
            if step != 0:
                if not seen[j]:
                    seen[j] = True
                    touched[count] = j
                    count += 1
                wind[j] += step
    return count


@njit(cache=True, error_model="numpy", nogil=True)
def penalised_routes(indptr, cols, eid, search, start, goal, positions, sx, sy, k, max_searches, penalty):
    """The searches of :func:`~routeplan.planning.search.distinct_routes` in one call.

    Searches the least-weight route under ``search`` (E,), which is then raised by the
    factor ``penalty`` along that route, again and again: at most ``max_searches``
    times, and no more once ``k`` distinct topology signatures were found (the winding
    numbers about the sites ``sx``, ``sy`` of each route closed back to its start,
    :func:`_winding`). ``search`` is modified.

    Returns
    -------
    nodes, node_at : ndarray of int64
        Route ``s``'s nodes are ``nodes[node_at[s]:node_at[s + 1]]`` (no route: none).
    rows : ndarray of int64
        Its edge rows, ``rows[node_at[s] - s:node_at[s + 1] - s - 1]``.
    sig_site, sig_wind, sig_at : ndarray of int64
        Its signature: the sites of non-zero winding ``sig_site[sig_at[s]:sig_at[s + 1]]``
        (ascending), and their windings.
    """
    n_sites = sx.shape[0]
    order = np.argsort(sy, kind="mergesort")
    ys = sy[order]
    wind = np.zeros(n_sites, np.int64)
    seen = np.zeros(n_sites, np.bool_)
    touched = np.empty(n_sites, np.int64)
    out_nodes, out_rows = [], []
    sig_sites, sig_winds = [], []
    distinct = 0
    for s in range(max_searches):
        if s > 0:
            if distinct >= k:
                break
            last = out_rows[-1]
            for r in range(last.shape[0]):
                search[last[r]] *= penalty
        nodes, rows = least_weight_route(indptr, cols, eid, search, start, goal)
        if nodes.shape[0] == 0:
            break
        count = _winding(nodes, positions, order, ys, sx, sy, wind, seen, touched)
        site, wnd = _signature(wind, seen, touched, count)
        new = True
        for t in range(len(sig_sites)):
            if sig_sites[t].shape[0] == site.shape[0] and np.all(sig_sites[t] == site) and np.all(sig_winds[t] == wnd):
                new = False
                break
        if new:
            distinct += 1
        out_nodes.append(nodes)
        out_rows.append(rows)
        sig_sites.append(site)
        sig_winds.append(wnd)
    return _packed(out_nodes, out_rows, sig_sites, sig_winds)


@njit(cache=True, error_model="numpy", nogil=True)
def _signature(wind, seen, touched, count):
    """The sites of non-zero winding among the ``count`` touched ones (ascending) and
    their windings; ``wind`` and ``seen`` reset for the next route."""
    idx = np.sort(touched[:count])
    keep = 0
    for q in range(count):
        if wind[idx[q]] != 0:
            keep += 1
    site = np.empty(keep, np.int64)
    wnd = np.empty(keep, np.int64)
    keep = 0
    for q in range(count):
        j = idx[q]
        if wind[j] != 0:
            site[keep], wnd[keep] = j, wind[j]
            keep += 1
        wind[j] = 0
        seen[j] = False
    return site, wnd


@njit(cache=True, error_model="numpy", nogil=True)
def _packed(out_nodes, out_rows, sig_sites, sig_winds):
    """The routes' lists packed into :func:`penalised_routes`' flat arrays."""
    total = 0
    n_sig = 0
    for s in range(len(out_nodes)):
        total += out_nodes[s].shape[0]
        n_sig += sig_sites[s].shape[0]
    nodes_all = np.empty(total, np.int64)
    rows_all = np.empty(max(total - len(out_nodes), 0), np.int64)
    node_at = np.zeros(len(out_nodes) + 1, np.int64)
    sig_site = np.empty(n_sig, np.int64)
    sig_wind = np.empty(n_sig, np.int64)
    sig_at = np.zeros(len(out_nodes) + 1, np.int64)
    for s in range(len(out_nodes)):
        a, b = node_at[s], node_at[s] + out_nodes[s].shape[0]
        nodes_all[a:b] = out_nodes[s]
        rows_all[a - s:b - s - 1] = out_rows[s]
        node_at[s + 1] = b
        c = sig_at[s]
        sig_site[c:c + sig_sites[s].shape[0]] = sig_sites[s]
        sig_wind[c:c + sig_sites[s].shape[0]] = sig_winds[s]
        sig_at[s + 1] = c + sig_sites[s].shape[0]
    return nodes_all, node_at, rows_all, sig_site, sig_wind, sig_at
