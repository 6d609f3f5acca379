"""Winding numbers compiled with numba (extra ``[fast]``), for :mod:`routeplan.planning.topology`.

:func:`~routeplan.planning.topology.winding_numbers` counts, per point, the signed
crossings of the horizontal ray to its right by the edges of a closed polyline. Its
array form builds a dozen (edges × points) arrays for every route signed; here the same
comparisons run edge by edge in one compiled loop, each point tested only by the edges
whose half-open height span holds it (the only ones that can cross its ray). The cross
product is the same expression in the same order, so the counts are the array form's,
exactly (``tests/test_topology.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["crossing", "winding_counts"]


@njit(cache=True, inline="always", error_model="numpy")
def crossing(ax, ay, bx, by, px, py):
    """+1 if edge a → b goes up across the rightward ray of point p with p on its left,
    −1 if it goes down across it with p on its right, else 0."""
    cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
    if ay <= py and by > py and cross > 0:
        return 1
    if by <= py and ay > py and cross < 0:
        return -1
    return 0


@njit(cache=True, error_model="numpy", nogil=True)
def winding_counts(loop, px, py):
    """Winding number of the closed polyline ``loop`` (K, 2; last = first) about each
    point ``(px[j], py[j])``: the sum of its edges' :func:`crossing` steps."""
    wind = np.zeros(px.shape[0], np.int64)
    for e in range(loop.shape[0] - 1):
        ax, ay, bx, by = loop[e, 0], loop[e, 1], loop[e + 1, 0], loop[e + 1, 1]
        lo, hi = min(ay, by), max(ay, by)
        for j in range(px.shape[0]):
            y = py[j]
            if y < lo or y >= hi:  # outside the edge's half-open height span: no crossing
                continue
            wind[j] += crossing(ax, ay, bx, by, px[j], y)
    return wind
