"""Obstacle geometry on plain arrays and shapely polygons.

No-fly polygons and keep-out discs become one list of disjoint polygons
(:func:`obstacle_union`); every feasibility test of the planners works on it:
:func:`segments_clear`, :func:`route_is_clear`, :func:`shortest_clear_path`.
"""

from __future__ import annotations

import itertools
import math

import networkx as nx
import numpy as np
import shapely
from shapely.geometry import Polygon

from ..errors import InputError

__all__ = ["KEEP_OUT_SIDES", "obstacle_union", "polygons_of", "rings", "segments_clear", "route_is_clear",
           "grown_vertices", "shortest_clear_path", "nearest_on_boundary", "inside_bounds", "into_bounds", "buffered"]

KEEP_OUT_SIDES = 24
"""Sides of the polygon circumscribed about a keep-out disc."""


def route_is_clear(w, obstacles):
    """True if the polyline stays out of every obstacle's interior."""
    if not obstacles:
        return True

    line = shapely.linestrings(np.asarray(w, float))
    return not any(shapely.relate_pattern(p, line, "T********") for p in obstacles)



def nearest_on_boundary(q, poly):
    """Nearest points of ``poly``'s boundary to the points ``q`` (K, 2).

    GEOS divides by zero for edges shorter than its precision (a vertex 1e-246 from
    another): such a point counts as on the boundary already.
    """

    with np.errstate(divide="ignore", invalid="ignore"):
        near = shapely.get_coordinates(shapely.shortest_line(shapely.points(q), poly.boundary))[1::2]
    bad = ~np.isfinite(near).all(axis=1)
    near[bad] = q[bad]
    return near


def polygons_of(geom):
    """The polygons of a (multi)polygon or collection."""
    if geom.is_empty:
        return []
    if geom.geom_type == "Polygon":
        return [geom]
    return [g for g in getattr(geom, "geoms", []) if g.geom_type == "Polygon" and not g.is_empty]



def rings(poly):
    """Vertices of every ring of a polygon (exterior and holes), each (K, 2) without the repeat."""
    return [np.asarray(r.coords)[:-1] for r in [poly.exterior, *poly.interiors]]



def segments_clear(a, b, polygons):
    """Bool per segment: does a->b stay out of every polygon's interior?"""

    if not polygons or len(a) == 0:
        return np.ones(len(a), dtype=bool)
    lines = shapely.linestrings(np.stack([a, b], axis=1))
    hits = np.zeros(len(a), dtype=bool)
    for poly in polygons:
        hits |= shapely.relate_pattern(poly, lines, "T********")
    return ~hits



def buffered(geometry, distance, **kwargs):
    """``geometry.buffer(distance, **kwargs)`` (shapely), checked.

    GEOS may raise a floating-point flag inside a buffer of a polygon with coordinates
    far below its size (a vertex at 1e-133 beside one at 1: found by the fuzz tests)
    while its result is right. The flag is not passed on; the result is kept when it is
    valid with finite coordinates, else the buffer is made again with round joins, and
    a result that is still not valid is an error (never a silently wrong obstacle).
    """
    with np.errstate(all="ignore"):
        out = shapely.buffer(geometry, distance, **kwargs)
        if not _sound(out):
            out = shapely.buffer(geometry, distance)
    if not _sound(out):
        raise InputError(f"an obstacle ({geometry.geom_type}) cannot be grown by {distance:g}: GEOS returns an "
                         "invalid shape; check the no-fly zones' and keep-out discs' coordinates")
    return out


def _sound(geom):
    return bool(shapely.is_valid(geom)) and bool(np.all(np.isfinite(shapely.get_coordinates(geom))))


def grown_vertices(polys, margin, bounds=None):
    """Vertices of every polygon pushed out by ``margin`` (mitred joins), shape (K, 2).

    With ``bounds`` (xmin, ymin, xmax, ymax) only the vertices inside them are kept.
    """
    pts = []
    for poly in polys:
        grown = buffered(poly, margin, join_style="mitre", mitre_limit=10.0)
        ring = np.vstack([r for g in polygons_of(grown) for r in rings(g)])
        if bounds is not None:
            ring = ring[(ring[:, 0] >= bounds[0]) & (ring[:, 0] <= bounds[2])
                        & (ring[:, 1] >= bounds[1]) & (ring[:, 1] <= bounds[3])]
        pts.append(ring)
    return np.vstack(pts) if pts else np.empty((0, 2))



def shortest_clear_path(a, b, polys, margin, bounds=None):
    """Shortest path from ``a`` to ``b`` that stays out of every polygon, or None.

    The path runs through the visibility graph of ``a``, ``b`` and the polygons'
    vertices pushed out by ``margin``: the shortest obstacle-avoiding path up to that
    margin.

    Returns
    -------
    ndarray, shape (M, 2) or None
        ``a`` first and ``b`` last; None when the polygons separate them.
    """

    a, b = np.asarray(a, float), np.asarray(b, float)
    if segments_clear(a[None], b[None], polys)[0]:
        return np.array([a, b])
    pts = np.vstack([a, b, grown_vertices(polys, margin, bounds)])
    pairs = np.array(list(itertools.combinations(range(len(pts)), 2)))
    clear = segments_clear(pts[pairs[:, 0]], pts[pairs[:, 1]], polys)
    graph = nx.Graph()
    graph.add_nodes_from([0, 1])
    for u, v in pairs[clear]:
        graph.add_edge(int(u), int(v), weight=float(np.hypot(*(pts[u] - pts[v]))))
    try:
        return pts[nx.dijkstra_path(graph, 0, 1)]
    except nx.NetworkXNoPath:
        return None


def inside_bounds(w, bounds):
    """True when every point of ``w`` (M, 2) lies in ``bounds`` = (xmin, ymin, xmax, ymax)."""
    w = np.asarray(w, float)
    return bool(np.all((w[:, 0] >= bounds[0]) & (w[:, 0] <= bounds[2])
                       & (w[:, 1] >= bounds[1]) & (w[:, 1] <= bounds[3])))


def into_bounds(w, bounds):
    """Route ``w`` (M, 2) with its waypoints moved into ``bounds`` (nearest points; the
    ends, validated inside, stay); ``w`` itself when it is inside already."""
    w = np.asarray(w, float)
    if inside_bounds(w, bounds):
        return w
    out = w.copy()
    out[1:-1] = np.clip(w[1:-1], [bounds[0], bounds[1]], [bounds[2], bounds[3]])
    return out


def keep_out_polygon(centre, radius, sides=KEEP_OUT_SIDES):
    """The regular polygon circumscribed about a keep-out disc (it contains the disc)."""
    ang = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    grow = 1.0 / math.cos(math.pi / sides)
    return Polygon(np.asarray(centre, float) + radius * grow * np.column_stack([np.cos(ang), np.sin(ang)]))


def obstacle_union(polygons, bounds, extent):
    """Obstacle polygons as disjoint shapely polygons: their union.

    Zones that share an edge form one solid wall: a route along the shared edge stays
    out of each zone's interior but not out of the union's, so every feasibility test
    and every planner works on the union. Zones that touch only at points are joined
    there too (a gap of zero width is no passage), and so is a frame outside the bounds
    when a zone reaches their edge (no passage between a zone and the edge either).

    Parameters
    ----------
    polygons : sequence of shapely.Polygon
        No-fly zones and keep-out polygons (:func:`keep_out_polygon`).
    bounds : tuple of float
        The operating area (xmin, ymin, xmax, ymax).
    extent : float
        The field's extent: the width of the frame, and the scale of the specks
        (1e-9 of it) that fill point contacts.

    Returns
    -------
    list of shapely.Polygon
        Possibly with holes (a ring of zones around a free area).
    """
    polys = list(polygons)
    if not polys:
        return polys
    box = shapely.box(*bounds)
    if any(shapely.intersects(p, box.exterior) for p in polys):
        # a zone that reaches the edge of the operating area leaves no passage along
        # that edge: the outside of the bounds joins the obstacles there
        polys.append(shapely.difference(buffered(box, extent + 1.0, join_style="mitre"), box))
    if len(polys) < 2:
        return polys
    parts = polygons_of(shapely.unary_union(polys))
    touching = [shapely.intersection(a, b) for i, a in enumerate(parts) for b in parts[i + 1:]
                if shapely.intersects(a, b)]
    if touching:  # fill each point contact with a speck the size of rounding
        specks = [shapely.buffer(t, 1e-9 * extent, quad_segs=1) for t in touching]
        parts = polygons_of(shapely.unary_union(parts + specks))
    return parts
