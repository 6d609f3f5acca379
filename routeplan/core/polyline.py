"""Polylines (M, 2): length, its gradient, and resampling by arc length."""

from __future__ import annotations

import numpy as np

__all__ = ["polyline_length", "length_and_grad", "resample"]


def polyline_length(w):
    """Length of a polyline (M, 2)."""
    return float(np.hypot(*np.diff(w, axis=0).T).sum())



def length_and_grad(w):
    """Length of a polyline (M, 2) and its gradient (M, 2): the unit vector of the segment
    before each waypoint less that of the segment after it (zero for a segment of no length)."""
    if len(w) < 2:
        return 0.0, np.zeros_like(w)
    d = w[1:] - w[:-1]
    seg = np.hypot(d[:, 0], d[:, 1])
    if (seg > 0).all():
        unit = d / seg[:, None]
    else:
        unit = np.divide(d, seg[:, None], out=np.zeros_like(d), where=seg[:, None] > 0)
    g = np.empty_like(w)
    g[0] = -unit[0]
    g[1:-1] = unit[:-1] - unit[1:]
    g[-1] = unit[-1]
    return float(seg.sum()), g



def resample(w, n):
    """``n`` points evenly spread by arc length along polyline ``w`` (ends kept)."""
    w = np.asarray(w, float)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(w, axis=0).T))])
    if s[-1] == 0:
        return np.repeat(w[:1], n, axis=0)
    t = np.linspace(0.0, s[-1], n)
    out = np.column_stack([np.interp(t, s, w[:, 0]), np.interp(t, s, w[:, 1])])
    out[0], out[-1] = w[0], w[-1]
    return out
