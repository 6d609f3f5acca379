"""Route topologies and the go-around / go-between criterion (seed Sec. 6.3).

The topology (homotopy class) of a route from start to goal in the plane punctured at
the threat sites is described here by which side of each threat it passes: the winding
number about each site of the closed loop "route, then the straight line back from the
goal to the start". Routes with different signatures can never be deformed into each
other without crossing a threat, so the refiner, which only deforms, explores one
topology per candidate.

A candidate that runs along the equidistant locus of two threats *between* them is
checked with the two-radar criterion: for equal powers the bisector ratio
:math:`\\mathcal D` of Theorem 6.3.1 (Eq. 6.30), for unequal powers the Apollonius-arc
decision (Sec. 6.3.1.2, with the true arc length; the entry and exit points are
projected radially onto the Apollonius circle, because the roadmap's edges are the
straight bisectors of the ordinary Voronoi diagram). :math:`\\mathcal D > 1` says that
going around the pair beats going between them, for that pair alone.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..core.analytic import two_radar
from ..core.exposure import compiled_kernel_available

__all__ = ["topology_signature", "winding_numbers", "crosses_segment", "Passage", "passages", "evaluate_passages"]


def topology_signature(waypoints, sites):
    """Winding numbers about each site of the route closed by the straight line back.

    Parameters
    ----------
    waypoints : array_like, shape (M, 2)
    sites : array_like, shape (N, 2)

    Returns
    -------
    tuple of (int, int)
        ``(site_index, winding)`` for every site with non-zero winding, sorted; the
        straight line has signature ``()``.
    """
    pts = np.asarray(waypoints, float)
    sites = np.asarray(sites, float).reshape(-1, 2)
    if len(sites) == 0:
        return ()
    loop = np.vstack([pts, pts[:1]])
    wind = winding_numbers(loop, sites)
    idx = np.flatnonzero(wind)
    return tuple(zip(idx.tolist(), wind[idx].tolist()))


_DENSE_PAIRS = 1 << 14
"""Below this many edge-point pairs :func:`winding_numbers` compares them all at once
(fewer array operations); above it, each edge only against the points in its height span."""


_COMPILED_PAIRS = 1 << 22
"""Up to this many edge-point pairs the compiled loop (every pair's height test) beats
the arrays; beyond, the height-sorted form below tests only the pairs that can cross."""
_counts = None


def _compiled_counts():
    """:func:`routeplan.planning.topology_compiled.winding_counts` when the compiled
    kernels are in use (:func:`~routeplan.core.exposure.compiled_kernel_available`), else None."""
    global _counts
    if not compiled_kernel_available():
        return None
    if _counts is None:
        try:
            from .topology_compiled import winding_counts
        except ImportError:  # numba without the pieces it needs: the arrays
            winding_counts = False
        _counts = winding_counts
    return _counts or None


def winding_numbers(loop, points):
    """Winding number of the closed polyline ``loop`` (K, 2; last = first) about each point.

    Signed crossings of the horizontal ray to the right of each point: an edge going up
    across the ray with the point on its left counts +1, one going down with the point
    on its right −1 (the crossing-number form of the winding number; a few comparisons
    per edge and point, no trigonometry). Only points inside the loop's bounding box
    can have a non-zero winding. With the ``[fast]`` extra the comparisons run compiled
    (:mod:`~routeplan.planning.topology_compiled`), with the same counts.

    Returns
    -------
    ndarray of int, shape (N,)
    """
    loop = np.asarray(loop, float)
    points = np.asarray(points, float).reshape(-1, 2)
    wind = np.zeros(len(points), dtype=int)
    lo, hi = loop.min(axis=0), loop.max(axis=0)
    inside = np.flatnonzero(np.all((points >= lo) & (points <= hi), axis=1))
    if len(inside) == 0 or len(loop) < 3:
        return wind
    p = points[inside]
    compiled = _compiled_counts() if (len(loop) - 1) * len(p) <= _COMPILED_PAIRS else None
    if compiled is not None:  # the same comparisons in one compiled loop (planning/topology_compiled.py)
        wind[inside] = compiled(np.ascontiguousarray(loop), np.ascontiguousarray(p[:, 0]),
                                np.ascontiguousarray(p[:, 1]))
        return wind
    a, b = loop[:-1], loop[1:]
    if len(a) * len(p) <= _DENSE_PAIRS:  # few pairs: every edge against every point at once
        ax, ay, bx, by = (c[:, None] for c in (a[:, 0], a[:, 1], b[:, 0], b[:, 1]))
        px, py = p[None, :, 0], p[None, :, 1]
        cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
        up = (ay <= py) & (by > py) & (cross > 0)
        down = (by <= py) & (ay > py) & (cross < 0)
        wind[inside] = up.sum(axis=0) - down.sum(axis=0)
        return wind
    # each edge meets only the points whose height is in its half-open span [min y, max y):
    # with the points sorted by height that is one contiguous run per edge
    order = np.argsort(p[:, 1], kind="stable")
    ys = p[order, 1]
    lo_y, hi_y = np.minimum(a[:, 1], b[:, 1]), np.maximum(a[:, 1], b[:, 1])
    first = np.searchsorted(ys, lo_y, side="left")
    counts = np.searchsorted(ys, hi_y, side="left") - first
    edge = np.repeat(np.arange(len(a)), counts)
    pt = order[np.repeat(first - np.cumsum(counts) + counts, counts) + np.arange(counts.sum())]
    ax, ay, bx, by = a[edge, 0], a[edge, 1], b[edge, 0], b[edge, 1]
    px, py = p[pt, 0], p[pt, 1]
    cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)  # > 0: point left of edge a -> b
    up = (ay <= py) & (by > py) & (cross > 0)
    down = (by <= py) & (ay > py) & (cross < 0)
    wind[inside] = np.bincount(pt, weights=up.astype(float) - down, minlength=len(p)).astype(int)
    return wind


@dataclass(frozen=True, eq=False)
class Passage:
    """A run of a route along the equidistant locus of threats ``i`` and ``j``."""

    i: int
    j: int
    entry: np.ndarray
    exit: np.ndarray
    between: bool
    ratio: float | None = None
    decision: str | None = None
    points: np.ndarray = field(default=None, repr=False)

    def to_dict(self):
        return {"threats": [self.i, self.j], "entry": self.entry.tolist(), "exit": self.exit.tolist(),
                "between": self.between, "ratio": self.ratio, "decision": self.decision}


_SHORT = 16
"""Polylines of at most this many points are tested edge by edge in plain floats (the
same operations, in the same order, as the arrays: a passage has a handful of points,
and numpy's call overhead was most of the screen)."""


def crosses_segment(poly, p, q):
    """Does polyline ``poly`` cross the open segment p-q?

    An edge a-b crosses it when p and q lie strictly on opposite sides of a-b, and a and
    b on opposite sides of p-q or one of them on it (not both: collinear is not a crossing).
    """
    if len(poly) <= _SHORT:
        (px, py), (qx, qy) = (float(p[0]), float(p[1])), (float(q[0]), float(q[1]))
        pts = np.asarray(poly, float).tolist()
        for (ax, ay), (bx, by) in zip(pts, pts[1:]):
            o1 = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
            o2 = (bx - ax) * (qy - ay) - (by - ay) * (qx - ax)
            o3 = (qx - px) * (ay - py) - (qy - py) * (ax - px)
            o4 = (qx - px) * (by - py) - (qy - py) * (bx - px)
            if o1 * o2 < 0 and o3 * o4 <= 0 and (o3 != 0 or o4 != 0):
                return True
        return False
    a, b = poly[:-1], poly[1:]

    def orient(u, v, w):
        return (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0])

    o1 = orient(a, b, p[None, :])
    o2 = orient(a, b, q[None, :])
    o3 = orient(p[None, :], q[None, :], a)
    o4 = orient(p[None, :], q[None, :], b)
    return bool(np.any((o1 * o2 < 0) & (o3 * o4 <= 0) & ((o3 != 0) | (o4 != 0))))


def passages(roadmap, node_path, rows=None):
    """Maximal runs of a roadmap path along one pair's Voronoi edge(s).

    ``rows``: the path's edge rows in ``roadmap.edges`` when known (the search returns
    them), else they are looked up. The path's waypoints are taken once, each passage's
    points a slice of them (read-only use: a roadmap path has a dozen and more passages).

    Returns
    -------
    list of Passage (criterion not yet evaluated)
    """
    out = []
    if len(node_path) < 2:
        sites = []
    else:
        sites = roadmap.edges.sites[roadmap.edges.ids(node_path) if rows is None else rows].tolist()
        sites = sites[:len(node_path) - 1]
    run_pair, first = None, 0  # the run of edges first.. along one pair
    for k, (i, j) in enumerate(sites):
        pair = (i, j) if i >= 0 and j >= 0 else None
        if pair == run_pair and pair is not None:
            continue
        if run_pair is not None:
            out.append((run_pair, first, k))
        run_pair, first = pair, k
    if run_pair is not None:
        out.append((run_pair, first, len(sites)))
    if not out:
        return []
    path = roadmap.path_points(node_path)  # each run's waypoints: nodes first .. last, one slice of these
    result = []
    for (i, j), a, b in out:
        pts = path[a:b + 1]
        result.append(Passage(i, j, pts[0].copy(), pts[-1].copy(), False, points=pts))
    return result


def evaluate_passages(found, scenario, lazy=False):
    """The Sec. 6.3 criterion on each passage: new passages with ``between``, ``ratio``
    and ``decision`` set (the inputs are not changed).

    Passages that do not cross the segment between the two sites, whose threats are
    of different kinds, or not both in the route's plane at unlimited range, get
    ``ratio = None`` (never pruned). ``lazy``: an iterator, each passage evaluated
    when it is reached (a caller that stops at the first dominated one).
    """
    sites, powers, laws = scenario.threat_arrays()
    fld = scenario.field
    planar = (fld.offsets == 0) & (fld.min_range == 0) & ~np.isfinite(fld.max_range)
    # the criterion is the seed's, for two radars in the route's plane at any range
    out = (_evaluated(ps, sites, powers, laws) if planar[ps.i] and planar[ps.j]
           else replace(ps, between=crosses_segment(ps.points, sites[ps.i], sites[ps.j])) for ps in found)
    return out if lazy else list(out)


def _evaluated(ps, sites, powers, laws):
    """One passage with its criterion (Lemma 6.3.1; Apollonius circles for unequal powers).

    The criterion is a function of the two sites, their powers and laws, and the
    passage's points only, and the candidates of one plan share many passages (a third
    of them on 20-radar fields), as do the plans of one replanning :class:`~routeplan.Planner`:
    its values are kept (:func:`_criterion`, keyed by those numbers exactly).
    """
    i, j = ps.i, ps.j
    pts = np.ascontiguousarray(ps.points, dtype=float)
    between, ratio, decision = _criterion(float(sites[i, 0]), float(sites[i, 1]), float(sites[j, 0]),
                                          float(sites[j, 1]), float(powers[i]), float(powers[j]), int(laws[i]),
                                          int(laws[j]), pts.tobytes())
    # a new Passage with every field, not dataclasses.replace: the screen makes one per
    # passage of every candidate, and replace's generic copy was a quarter of its time
    if ratio is None:
        ratio, decision = ps.ratio, ps.decision
    return Passage(ps.i, ps.j, ps.entry, ps.exit, between, ratio, decision, ps.points)


@functools.lru_cache(maxsize=1 << 14)
def _criterion(px, py, qx, qy, wi, wj, law_i, law_j, points):
    """``(between, ratio, decision)`` of a passage along ``points`` (the bytes of its
    (K, 2) float array: entry first, exit last) between sites p and q."""
    pts = np.frombuffer(points, dtype=float).reshape(-1, 2)
    p, q = np.array([px, py]), np.array([qx, qy])
    entry, exit_ = pts[0], pts[-1]
    between = crosses_segment(pts, p, q)
    if not between or law_i != law_j or law_i != 4:
        return between, None, None
    if math.isclose(wi, wj, rel_tol=1e-9):
        a = 0.5 * math.dist(p, q)
        mid = 0.5 * (p + q)
        e = np.array([-(q - p)[1], (q - p)[0]]) / (2 * a)
        xa, xb = float((entry - mid) @ e), float((exit_ - mid) @ e)
        ratio = float(two_radar.decision_ratio(math.atan(abs(xa) / a), math.atan(abs(xb) / a)))
    else:
        circ = two_radar.apollonius_circle(p, q, wi / wj, wj)

        def onto(x):
            v = x - circ.center
            n = math.hypot(*v)
            return circ.center + circ.radius * v / n if n > 0 else circ.point(circ.between_angle)

        ratio = float(two_radar.apollonius_decision(p, q, wi / wj, onto(entry), onto(exit_), wj, tol=1e-9).ratio)
    return between, ratio, "between" if ratio < 1.0 else "around"
