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

__all__ = ["winding_counts"]


@njit(cache=True, error_model="numpy", nogil=True)
def winding_counts(loop, px, py):
    """Winding number of the closed polyline ``loop`` (K, 2; last = first) about each
    point ``(px[j], py[j])``: +1 for an edge going up across the point's rightward ray
    with the point on its left, −1 for one going down with the point on its right."""
    wind = np.zeros(px.shape[0], np.int64)
    for e in range(loop.shape[0] - 1):
        ax, ay, bx, by = loop[e, 0], loop[e, 1], loop[e + 1, 0], loop[e + 1, 1]
        lo, hi = min(ay, by), max(ay, by)
        for j in range(px.shape[0]):
            y = py[j]
            if y < lo or y >= hi:  # outside the edge's half-open height span: no crossing
                continue
            cross = (bx - ax) * (y - ay) - (by - ay) * (px[j] - ax)
            if ay <= y and by > y and cross > 0:
                wind[j] += 1
            elif by <= y and ay > y and cross < 0:
                wind[j] -= 1
    return wind
