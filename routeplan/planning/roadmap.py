"""Voronoi roadmap of the threat sites with exact edge costs (seed Sec. 6.3, Fig. 6.5).

Each Voronoi edge is the locus of points equally far from two sites (for equal powers,
the equal-exposure locus of the pair); routes along it keep as far from both as any
route between them can. The roadmap is built as follows, every length scale taken from
the threat field (its spacing and extent), never from the size of the operating area:

1. Coordinates are re-centred on the field before calling Qhull (it loses vertices for
   points far from the origin).
2. Sentinel sites on the field's convex hull (threats, start, goal, no-fly vertices)
   grown by its spacing times 1, 3, 9, … (:func:`sentinel_rings`) give the corridors
   that go around the field, half a spacing beyond the outer threats and farther out;
   a last ring well beyond makes every cell bounded. The bounds decide only how many
   rings there are.
3. Voronoi edges are clipped to the bounds, and the bounds' boundary is added as edges
   so a route can run along it where the bounds cut the corridors.
4. Edges that enter a no-fly polygon (or a threat's keep-out disc) are dropped; the
   polygons' vertices, pushed out by a small margin, are added with straight visibility
   links.
5. Start and goal are linked to every vertex of the Voronoi cell that contains them and
   of their nearest threat's cell (both convex, so those links cross no other cell's
   generator) and to each other, and to further visible nodes when no-fly zones
   intervene.

Every edge weight is the exact exposure of the edge from all threats
(:func:`routeplan.exposure.segment_exposure`) plus λ·length: never sampled. On fields
of thousands of threats the far threats' part is bounded instead
(:mod:`routeplan.core.farfield`): off by at most ``far_field_tol`` of the edge's weight,
certified, and reported in :class:`RoadmapInfo`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from dataclasses import field as _field

import networkx as nx
import numpy as np
from scipy.spatial import QhullError, Voronoi, cKDTree

from ..core import farfield
from ..core.geometry import buffered, polygons_of, rings, segments_clear
from ..errors import NoRouteError
from .results import MethodInfo

__all__ = ["Roadmap", "RoadmapEdges", "VoronoiFrame", "build_roadmap", "field_spacing", "sentinel_rings", "NODE_TOLERANCE"]

NODE_TOLERANCE = 1e-9
"""Roadmap nodes closer than this share of the field's extent are one node."""
_RING_SITES = 24
@dataclass(frozen=True)
class RoadmapInfo(MethodInfo):
    """Size of a roadmap (``PlanResult.info`` of method ``roadmap``)."""

    voronoi_vertices: int
    sentinels: int
    """Sentinel sites on the rings around the field (:func:`sentinel_rings`)."""
    spacing: float
    """The field's spacing (:func:`field_spacing`)."""
    nodes: int
    edges: int
    far_field_tol: float | None = None
    """The near/far split's tolerance, when the edge weights used it (else None)."""
    far_field_bound: float | None = None
    """Largest certified error of an edge weight, relative to the weight."""
    closed_pairs: int | None = None
    """Edge-source pairs (sites and far monopoles) costed in closed form (with the split)."""
    quadrature_pairs: int | None = None
    """Edge-source pairs costed by Gauss-Legendre quadrature (with the split)."""

    def topology_entries(self, method: str) -> dict:
        return {"roadmap": self.to_dict()}


_DICT_EDGES = 1 << 17
"""Roadmaps of at most this many edges look a path's edges up in a dict."""


@dataclass(frozen=True, eq=False)
class RoadmapEdges:
    """The roadmap's edges as arrays (one row per edge, in the builder's order).

    Attributes
    ----------
    uv : ndarray of int64, shape (E, 2)
        End nodes (smaller id first).
    weight, length, exposure : ndarray, shape (E,)
        Exposure + λ·length, length and exposure of each edge.
    sites : ndarray of int64, shape (E, 2)
        The pair of threat indices whose equidistant locus the edge lies on:
        ``(i, j)`` for two threats, ``(i, -1)`` for a threat and a sentinel,
        ``(-1, -1)`` for none (boundary, links, sentinel pairs).
    """

    uv: np.ndarray
    weight: np.ndarray
    length: np.ndarray
    exposure: np.ndarray
    sites: np.ndarray

    @functools.cached_property
    def _lookup(self):
        keys = (self.uv[:, 0] << 32) | self.uv[:, 1]  # node ids are far below 2³¹
        order = np.argsort(keys, kind="stable")
        return keys[order], order

    @functools.cached_property
    def _rows(self):
        """{(u, v): row} of a roadmap small enough for a dict (a path's rows then cost a
        few dict lookups instead of a dozen array calls), else None."""
        if len(self.uv) > _DICT_EDGES:
            return None
        return dict(zip(map(tuple, self.uv.tolist()), range(len(self.uv))))

    def ids(self, nodes):
        """The rows of the edges along node path ``nodes``.

        Raises
        ------
        KeyError
            If a step of the path is not an edge.
        """
        rows = self._rows
        if rows is not None:
            steps = np.asarray(nodes, dtype=np.int64).tolist()
            try:
                return [rows[(u, v) if u < v else (v, u)] for u, v in zip(steps, steps[1:])]
            except KeyError:
                raise KeyError("a step of the path is not an edge of the roadmap") from None
        nodes = np.asarray(nodes, dtype=np.int64)
        keys = (np.minimum(nodes[:-1], nodes[1:]) << 32) | np.maximum(nodes[:-1], nodes[1:])
        sorted_keys, order = self._lookup
        at = np.minimum(np.searchsorted(sorted_keys, keys), max(len(sorted_keys) - 1, 0))
        if len(keys) and not (len(sorted_keys) and np.array_equal(sorted_keys[at], keys)):
            raise KeyError("a step of the path is not an edge of the roadmap")
        return order[at].tolist()

    def pair(self, k):
        """The ``sites`` of edge ``k`` as the graph's edge attribute has it: a tuple, or None."""
        i, j = self.sites[k].tolist()
        return None if i < 0 else (i, j)


@dataclass(frozen=True, eq=False)
class VoronoiFrame:
    """The Voronoi diagram a roadmap was built on, in its re-centred frame."""

    vor: Voronoi
    owners: cKDTree
    """Of the Voronoi generators (threats, then sentinels)."""
    n_real: int
    """The generators that are threats."""
    centre: np.ndarray
    box_poly: object
    """The bounds, re-centred (shapely Polygon)."""
    tol: float
    """Node tolerance (absolute)."""
    edits: int = 0
    """Threats added, removed or moved since the diagram was built."""

    def cells_about(self, pt, nearest=1):
        """Vertices (re-centred, clipped to the bounds) of the cells about re-centred point
        ``pt``: the cell that holds it and its nearest threat's (as the start is joined),
        or those of its ``nearest`` nearest generators and threats."""
        return _cells_of(self.vor, self.owners, pt, self.n_real, self.box_poly, nearest)


@dataclass(eq=False)
class Roadmap:
    """The roadmap graph.

    Attributes
    ----------
    positions : ndarray, shape (V, 2)
        Node positions (absolute coordinates).
    start, goal : int
        Node ids of the start and the goal.
    length_price : float
        λ used in the weights.
    edges : RoadmapEdges
        The edges as arrays (what the search and the screen read).
    graph : networkx.Graph
        The same roadmap as a networkx graph, built on first use: nodes are integers
        with attribute ``pos`` (ndarray (2,)); edges carry ``weight`` (exposure +
        λ·length), ``exposure``, ``length`` and ``sites`` (the pair of threat indices
        whose equidistant locus the edge lies on, or None). The planner itself never
        builds it (at 10⁵ threats that took seconds).
    """

    positions: np.ndarray
    start: int
    goal: int
    length_price: float
    edges: RoadmapEdges
    info: RoadmapInfo | None = None
    frame: VoronoiFrame | None = _field(default=None, repr=False)
    """What an edit of the threats needs (:mod:`~routeplan.planning.roadmap_edit`), on a
    plain field without obstacles costed exactly; else None."""
    _graph: nx.Graph | None = _field(default=None, init=False, repr=False)

    @property
    def graph(self):
        if self._graph is None:
            self._graph = _networkx_graph(self.positions, self.edges)
        return self._graph

    def path_points(self, nodes):
        """Waypoints (K, 2) of a node path."""
        return self.positions[np.asarray(nodes, dtype=int)]

    def edge_array(self):
        """Edges as an (E, 2, 2) array of endpoint coordinates (for plotting)."""
        return self.positions[self.edges.uv.reshape(-1, 2)]


def _networkx_graph(positions, edges):
    """The roadmap as a :class:`networkx.Graph` (see :class:`Roadmap`)."""
    graph = nx.Graph()
    graph.add_nodes_from((idx, {"pos": pt}) for idx, pt in enumerate(positions))
    graph.add_edges_from(
        (u, v, {"weight": w, "exposure": e, "length": ln, "sites": None if i < 0 else (i, j)})
        for u, v, w, e, ln, i, j in zip(*edges.uv.T.tolist(), edges.weight.tolist(), edges.exposure.tolist(),
                                        edges.length.tolist(), *edges.sites.T.tolist()))
    return graph


class _NodeIndex:
    """Deduplicates node positions (merges points closer than ``tol``)."""

    def __init__(self, tol):
        self.tol = tol
        self.points = []
        self._grid = {}

    def add(self, p):
        key = (round(p[0] / self.tol), round(p[1] / self.tol))
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                hit = self._grid.get((key[0] + dx, key[1] + dy))
                if hit is not None and math.dist(self.points[hit], p) <= self.tol:
                    return hit
        self._grid[key] = len(self.points)
        self.points.append((float(p[0]), float(p[1])))
        return len(self.points) - 1

    def add_many(self, pts):
        """The ids of points ``pts`` (K, 2) added in order, as :meth:`add` gives them.

        A point with no other point (nor a point already held) in its own or a
        neighbouring cell of the grid cannot merge, nor be merged into: it is a new
        node, and runs of such points are added at once. The others are added one by
        one, in their turn (at 10⁵ threats, 2.4 s of Python was the one-by-one merge).
        """
        pts = np.asarray(pts, float).reshape(-1, 2)
        keys = np.rint(pts / self.tol) if len(pts) else np.zeros((0, 2))
        if not np.all(np.abs(keys) < 2.0 ** 52):
            return np.array([self.add(q) for q in pts], dtype=int)
        keys = keys.astype(np.int64)
        crowded = self._crowded(keys, np.array(list(self._grid), dtype=np.int64).reshape(-1, 2))
        ids = np.empty(len(pts), dtype=int)
        stops = np.concatenate([np.flatnonzero(crowded), [len(pts)]])
        start = 0
        for stop in stops.tolist():
            if stop > start:  # a run of points that cannot merge: new nodes, in order
                run = slice(start, stop)
                ids[run] = np.arange(len(self.points), len(self.points) + stop - start)
                self._grid.update(zip(map(tuple, keys[run].tolist()), ids[run].tolist()))
                self.points.extend(map(tuple, pts[run].tolist()))
            if stop < len(pts):
                ids[stop] = self.add(pts[stop])
            start = stop + 1
        return ids

    @staticmethod
    def _crowded(keys, held):
        """Per key: is another key, or a held one, in its cell or a neighbouring one?"""
        if len(keys) == 0:
            return np.zeros(0, bool)
        both = np.vstack([keys, held]) if len(held) else keys
        lo, hi = both.min(axis=0), both.max(axis=0)
        width = int(hi[1] - lo[1]) + 3
        if (int(hi[0] - lo[0]) + 3) * width >= 2 ** 62:
            return np.ones(len(keys), bool)  # too wide a grid to number: one by one
        mine = (keys[:, 0] - lo[0] + 1) * width + (keys[:, 1] - lo[1] + 1)
        theirs = (held[:, 0] - lo[0] + 1) * width + (held[:, 1] - lo[1] + 1) if len(held) else mine[:0]
        _, inverse, counts = np.unique(mine, return_inverse=True, return_counts=True)
        out = counts[inverse] > 1  # another point in the same cell
        out |= _member(mine, np.sort(theirs))
        taken = np.sort(np.concatenate([mine, theirs]))  # sorted once for the eight neighbours
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                if dx or dy:
                    out |= _member(mine + dx * width + dy, taken)
        return out


def _member(values, ordered):
    """``np.isin(values, ordered)`` for a sorted ``ordered`` (one binary search per value)."""
    if len(ordered) == 0:
        return np.zeros(len(values), bool)
    at = np.minimum(np.searchsorted(ordered, values), len(ordered) - 1)
    return ordered[at] == values


def _clip_segments(p, q, box):
    """Liang-Barsky clip of segments ``p[i] -> q[i]`` (E, 2) to ``box`` (xmin, ymin, xmax, ymax).

    Returns ``(inside, p_clipped, q_clipped)``: a mask of the segments that meet the box
    and, for those, their clipped ends (rows of the other segments are unspecified).
    """
    p, q = np.asarray(p, float).reshape(-1, 2), np.asarray(q, float).reshape(-1, 2)
    x0, y0 = p[:, 0], p[:, 1]
    dx, dy = q[:, 0] - x0, q[:, 1] - y0
    t0, t1 = np.zeros(len(p)), np.ones(len(p))
    inside = np.ones(len(p), bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for pk, qk in ((-dx, x0 - box[0]), (dx, box[2] - x0), (-dy, y0 - box[1]), (dy, box[3] - y0)):
            parallel = pk == 0.0
            inside &= ~(parallel & (qk < 0.0))
            t = qk / pk
            t0 = np.where(~parallel & (pk < 0.0), np.maximum(t0, t), t0)
            t1 = np.where(~parallel & (pk > 0.0), np.minimum(t1, t), t1)
    inside &= t0 <= t1
    a = np.column_stack([x0 + t0 * dx, y0 + t0 * dy])
    b = np.column_stack([x0 + t1 * dx, y0 + t1 * dy])
    return inside, a, b


def field_spacing(points):
    """Median nearest-neighbour distance among ``points`` (K, 2), K >= 2.

    The length scale of a threat field: the corridors around it are laid out in
    multiples of it (:func:`sentinel_rings`).
    """
    pts = np.asarray(points, float)
    d = cKDTree(pts).query(pts, k=2)[0][:, 1]
    d = d[d > 0]
    return float(np.median(d)) if len(d) else 0.0


def sentinel_rings(points, spacing, reach, max_per_ring):
    """Sentinel sites on the convex hull of ``points`` grown by spacing · 3^k, k = 0, 1, …

    Their Voronoi ridges with the outer threats (and with each other) are the corridors
    that go around the field at every scale: half a spacing beyond the outermost
    threats, then 3, 9, … times farther. Rings are added until one lies beyond
    ``reach`` (the farthest corner of the operating area), at most ten of them, so the
    corridors follow the threats and only their number depends on the bounds.

    Parameters
    ----------
    points : ndarray, shape (K, 2)
        Sites, start, goal and obstacle vertices (re-centred coordinates).
    spacing : float
        Field spacing (:func:`field_spacing`), > 0.
    reach : float
        Distance from the origin to the farthest corner of the bounds.
    max_per_ring : int
        Upper bound on the sentinels of one ring.

    Returns
    -------
    ndarray, shape (S, 2)
    """
    import shapely

    hull = shapely.MultiPoint(points).convex_hull
    out = []
    for k in range(10):
        grow = spacing * 3.0**k
        ring = hull.buffer(grow, quad_segs=8).exterior
        # sentinels a third of the ring's growth apart (at least the field spacing): the
        # corridor between two rings then runs nearly straight, not in zigzags
        n = int(np.clip(math.ceil(ring.length / max(spacing, grow / 3.0)), 12, max_per_ring))
        pts = shapely.get_coordinates(ring.interpolate(np.linspace(0.0, ring.length, n, endpoint=False)))
        out.append(pts)
        if grow >= reach:
            break
    return np.vstack(out)


def _voronoi_sites(scenario, centre, extent):
    """Real sites and sentinels (re-centred), the number of real sites, the node tolerance."""
    sites = scenario.threat_arrays()[0] - centre
    pts = scenario.field_points - centre
    xmin, ymin, xmax, ymax = scenario.bounds
    corners = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]]) - centre
    reach = float(np.hypot(*corners.T).max())
    base = np.vstack([sites, scenario.start - centre, scenario.goal - centre])
    spacing = max(field_spacing(base), 1e-3 * extent)
    cap = 64 + 8 * math.ceil(math.sqrt(max(len(sites), 1)))
    rings = sentinel_rings(pts, spacing, reach, cap)
    far_r = 2.0 * float(np.hypot(*rings.T).max()) + extent
    ang = np.linspace(0, 2 * np.pi, _RING_SITES, endpoint=False)
    sentinels = np.vstack([rings, far_r * np.column_stack([np.cos(ang), np.sin(ang)])])
    if len(sites):  # a sentinel on a site would be a duplicate generator
        sentinels = sentinels[cKDTree(sites).query(sentinels)[0] > 1e-6 * spacing]
    return sites, sentinels, spacing


def build_roadmap(scenario, visibility_neighbours=8, far_field_tol=farfield.DEFAULT_TOLERANCE):
    """Build the Voronoi roadmap of a scenario with exact edge weights.

    Parameters
    ----------
    scenario : Scenario
    visibility_neighbours : int
        How many nearest visible roadmap nodes each obstacle vertex (and the start and
        goal, when obstacles are present) is linked to.
    far_field_tol : float
        Bound on the far threats' part of each edge weight, relative to the weight,
        on fields where the near/far split applies (:func:`routeplan.core.farfield.applies`);
        0 costs every edge exactly against every threat.

    Returns
    -------
    Roadmap

    Raises
    ------
    NoRouteError
        If start and goal are not connected (e.g. walled off by no-fly zones).
    """
    from shapely.geometry import Polygon

    centre, extent = scenario.field_frame
    xmin, ymin, xmax, ymax = scenario.bounds
    box = (xmin - centre[0], ymin - centre[1], xmax - centre[0], ymax - centre[1])  # re-centred bounds
    tol = NODE_TOLERANCE * extent
    sites, sentinels, spacing = _voronoi_sites(scenario, centre, extent)
    # exact weights in the re-centred frame (the kernel is translation invariant); a
    # terrain-masked field is costed where its viewsheds are, in the scenario's frame
    masked = scenario.field.masked
    field = scenario.field if masked else scenario.field.shifted(centre)
    shape = scenario.field.without_terrain().shifted(centre)  # sites, heights and ranges, re-centred
    start, goal = scenario.start - centre, scenario.goal - centre
    obs = [Polygon(np.asarray(o.exterior.coords) - centre, [np.asarray(h.coords) - centre for h in o.interiors])
           for o in scenario.obstacles]
    box_poly = Polygon([(box[0], box[1]), (box[2], box[1]), (box[2], box[3]), (box[0], box[3])])

    nodes = _NodeIndex(tol)
    edges = {}  # (u, v) -> site pair or None

    def add_edge(p, q, pair):
        _put_edge(edges, nodes.add(p), nodes.add(q), pair)

    n_real = len(sites)
    all_sites = np.vstack([sites, sentinels])
    try:
        vor = Voronoi(all_sites)
    except QhullError as exc:  # pragma: no cover - the sentinels make the input full-dimensional
        raise NoRouteError(f"cannot build the Voronoi roadmap: {exc}") from None
    on_boundary = _add_ridges(vor, n_real, box, tol, nodes, edges)
    _add_overflights(vor, shape, box, add_edge)
    _add_boundary(box, on_boundary, tol, nodes, lambda u, v, pair: _put_edge(edges, u, v, pair))
    obstacle_nodes = _add_obstacles(obs, box, 1e-3 * extent, nodes, add_edge)
    _add_range_rings(shape, box, spacing, 1e-3 * extent, nodes, add_edge)
    s_id, g_id = nodes.add(start), nodes.add(goal)
    owners = cKDTree(all_sites)
    for pt in (start, goal):
        for cell in _cells_of(vor, owners, pt, n_real, box_poly):
            for q in cell:
                add_edge(pt, q, None)
    add_edge(start, goal, None)
    pos = np.array(nodes.points)
    if obs:
        _add_visibility(pos, obstacle_nodes, s_id, g_id, start, goal, visibility_neighbours, add_edge)
    # back to absolute coordinates, inside the bounds to the last bit (the re-centring rounds)
    absolute = np.clip(pos + centre, [xmin, ymin], [xmax, ymax])
    absolute[s_id], absolute[g_id] = scenario.start, scenario.goal  # exactly, not through the re-centring
    arrays, far = _weighted_edges(edges, pos, obs, field, scenario.length_price, absolute if masked else pos,
                                  far_field_tol)
    if not _connected(len(absolute), arrays.uv, s_id, g_id):
        raise NoRouteError("start and goal are not connected: no-fly zones or keep-out discs wall one off")
    frame = None
    if scenario.field.plain and not masked and not obs and not far:  # what a replan can edit
        frame = VoronoiFrame(vor, owners, n_real, centre, box_poly, tol)
    return Roadmap(absolute, s_id, g_id, scenario.length_price, arrays,
                   info=RoadmapInfo(len(vor.vertices), len(sentinels), spacing, len(absolute), len(arrays.uv), **far),
                   frame=frame)


def _connected(n, uv, a, b):
    """Is node ``b`` reachable from node ``a`` along the edges ``uv`` (E, 2) of ``n`` nodes?"""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order

    adj = coo_matrix((np.ones(len(uv)), (uv[:, 0], uv[:, 1])), shape=(n, n)).tocsr()
    return bool(np.isin(b, breadth_first_order(adj, a, directed=False, return_predecessors=False)))


def _add_ridges(vor, n_real, box, tol, nodes, edges):
    """Finite Voronoi ridges clipped to ``box`` as edges; returns their ends on the box.

    Vectorised: the ridges are clipped at once, and each distinct end point is merged
    into ``nodes`` once, in the order the ridges list them."""
    rv = np.asarray(vor.ridge_vertices, dtype=int).reshape(-1, 2)
    finite = np.all(rv >= 0, axis=1)
    rp = np.asarray(vor.ridge_points, dtype=int)[finite]
    inside, p, q = _clip_segments(vor.vertices[rv[finite, 0]], vor.vertices[rv[finite, 1]], box)
    rp, p, q = rp[inside], p[inside], q[inside]
    ends = np.empty((2 * len(p), 2))
    ends[0::2], ends[1::2] = p, q  # p0, q0, p1, q1, ...: the order of the ridge-by-ridge merge
    uniq, first, inv = np.unique(ends, axis=0, return_index=True, return_inverse=True)
    ids = np.empty(len(uniq), dtype=int)
    order = np.argsort(first, kind="stable")
    ids[order] = nodes.add_many(uniq[order])
    _put_edges(edges, ids[inv.reshape(-1)].reshape(-1, 2), rp, n_real)
    on = _on_box_mask(ends, box, tol)
    return [tuple(pt) for pt in ends[on].tolist()]


def _put_edges(edges, uv, rp, n_real):
    """:func:`_put_edge` for each ridge in turn, at once: ridge ``r`` joins nodes
    ``uv[r]`` and separates sites ``rp[r]`` (a pair of real sites, a real site and a
    sentinel: ``(site, -1)``, or two sentinels: None).

    Each edge goes in where its first ridge would put it, with the site pair of its
    first ridge that has one (a site pair wins over None).
    """
    real = rp < n_real
    both = real[:, 0] & real[:, 1]
    has = both | real[:, 0] | real[:, 1]
    lo, hi = uv.min(axis=1), uv.max(axis=1)
    keep = np.flatnonzero(lo != hi)
    if keep.size == 0:
        return
    code = lo[keep].astype(np.int64) * (int(hi.max()) + 1) + hi[keep]
    uniq, first, inv = np.unique(code, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    none = keep.size
    pick = np.full(uniq.size, none)  # each edge's first ridge with a site pair
    paired = has[keep]
    np.minimum.at(pick, inv[paired], np.flatnonzero(paired))
    order = np.argsort(first, kind="stable")  # the edges in the order of their first ridge
    ridge = keep[np.minimum(pick[order], none - 1)]
    pi = np.where(both[ridge], rp[ridge, 0], rp[ridge].min(axis=1))
    pj = np.where(both[ridge], rp[ridge, 1], -1)
    keys = zip(lo[keep[first[order]]].tolist(), hi[keep[first[order]]].tolist())
    vals = [(i, j) if ok else None for i, j, ok in zip(pi.tolist(), pj.tolist(), (pick[order] < none).tolist())]
    for key, val in zip(keys, vals):
        if edges.get(key) is None:
            edges[key] = val


def _put_edge(edges, u, v, pair):
    """Record edge u-v (a site pair wins over None)."""
    if u != v:
        key = (u, v) if u < v else (v, u)
        if edges.get(key) is None:
            edges[key] = pair


def _add_overflights(vor, field, box, add_edge):
    """Edges over each site the route can fly over (it is above the site, or the site is
    blind at short range): from the site to every vertex of its Voronoi cell in ``box``."""
    over = np.flatnonzero((field.offsets != 0) | (field.min_range > 0))
    for i in over:
        region = [v for v in vor.regions[vor.point_region[i]] if v >= 0]
        corners = vor.vertices[region].reshape(-1, 2)
        for q in corners[_in_box(corners, box)]:
            add_edge(vor.points[i], q, None)


def _in_box(pts, box):
    """Which points of ``pts`` (K, 2) lie in the closed ``box`` (xmin, ymin, xmax, ymax)."""
    x, y = pts[:, 0], pts[:, 1]
    return (x >= box[0]) & (x <= box[2]) & (y >= box[1]) & (y <= box[3])


def _on_box_mask(pts, box, tol):
    """Which points of ``pts`` (K, 2) lie within ``tol`` of the box's boundary."""
    x, y = pts[:, 0], pts[:, 1]
    d = np.minimum(np.minimum(np.abs(x - box[0]), np.abs(x - box[2])), np.minimum(np.abs(y - box[1]),
                                                                                   np.abs(y - box[3])))
    return d <= tol


def _add_boundary(box, on_boundary, tol, nodes, put):
    """The boundary of the bounds as edges, split at every clipped ridge end and corner
    (``put(u, v, pair)`` records an edge between node ids)."""
    corners = [(box[0], box[1]), (box[2], box[1]), (box[2], box[3]), (box[0], box[3])]
    w, h = box[2] - box[0], box[3] - box[1]

    def along(pt):
        x, y = pt
        if abs(y - box[1]) <= tol:
            return x - box[0]
        if abs(x - box[2]) <= tol:
            return w + (y - box[1])
        if abs(y - box[3]) <= tol:
            return w + h + (box[2] - x)
        return 2 * (w + h) - (y - box[1])

    bpts = sorted({nodes.add(p) for p in on_boundary + corners}, key=lambda k: along(nodes.points[k]))
    for u, v in zip(bpts, bpts[1:] + bpts[:1]):
        put(u, v, None)


def _add_obstacles(obs, box, margin, nodes, add_edge):
    """Obstacle vertices pushed out by ``margin``, linked around each obstacle; their node ids."""
    obstacle_nodes = []
    for poly in obs:
        grown = buffered(poly, margin, join_style="mitre", mitre_limit=10.0)
        for ring in (r for g in polygons_of(grown) for r in rings(g)):
            pts = np.asarray(ring, float).reshape(-1, 2)
            ids = [nodes.add(p) for p in pts[_in_box(pts, box)]]
            for u, v in zip(ids, ids[1:] + ids[:1]):
                add_edge(nodes.points[u], nodes.points[v], None)
            obstacle_nodes += ids
    return obstacle_nodes


RING_LINKS = 6
"""Nearest other roadmap nodes each range-ring node is linked to."""


def _add_range_rings(field, box, spacing, margin, nodes, add_edge):
    """Each range-limited threat's range circles as rings of edges, linked to the roadmap.

    Outside its maximum range (and inside its minimum range) a threat costs nothing, so
    the least-exposed routes skirt those circles, which the Voronoi edges do not follow.
    The maximum-range circle (in the route's plane: √(R² − Δ²)) becomes a circumscribed
    polygon (every edge just outside the disc), the minimum-range circle an inscribed
    one; each ring node is linked to its :data:`RING_LINKS` nearest nodes off its ring.
    """
    rings = []
    for j in field.limited:
        dz2 = field.offsets[j] ** 2
        for radius2, outside in ((field.max_range[j] ** 2 - dz2, True), (field.min_range[j] ** 2 - dz2, False)):
            if not (0 < radius2 < math.inf):
                continue
            r = math.sqrt(radius2)
            n = int(min(64, max(16, math.ceil(2 * math.pi * r / max(spacing, 1e-300)))))
            rr = r / math.cos(math.pi / n) + margin if outside else max(r - margin, 0.5 * r)
            ang = 2 * math.pi * np.arange(n) / n
            pts = field.sites[j] + rr * np.column_stack([np.cos(ang), np.sin(ang)])
            inside = _in_box(pts, box)
            ids = [nodes.add(p) if ok else None for p, ok in zip(pts, inside)]  # no nodes outside the bounds
            for k in range(n):
                if inside[k] and inside[(k + 1) % n]:
                    add_edge(nodes.points[ids[k]], nodes.points[ids[(k + 1) % n]], None)
            rings.append([i for i in ids if i is not None])
    if not rings:
        return
    pos = np.array(nodes.points)
    tree = cKDTree(pos)
    for ids in rings:
        own = set(ids)
        k = min(len(pos), RING_LINKS + len(ids))
        _, near = tree.query(pos[ids], k=k)
        for u, row in zip(ids, np.atleast_2d(near)):
            for v in [int(v) for v in row if int(v) not in own][:RING_LINKS]:
                add_edge(nodes.points[u], nodes.points[v], None)


def _cells_of(vor, owners, pt, n_real, box_poly, nearest=1):
    """Vertices (clipped to the bounds) of the Voronoi cells around ``pt``.

    The cell that contains it (of a threat or a sentinel) and the cell of the nearest
    threat: both are convex, so links to their vertices cross no other generator.
    ``nearest`` > 1: the cells of that many nearest generators and of that many nearest
    threats.
    """
    from shapely.geometry import Polygon

    if nearest == 1:
        gens = {int(owners.query(pt)[1])}
    else:
        gens = set(np.atleast_1d(owners.query(pt, k=min(nearest, len(vor.points)))[1]).tolist())
    if n_real:
        d = np.hypot(*(vor.points[:n_real] - pt).T)
        gens.update([int(np.argmin(d))] if nearest == 1 else np.argsort(d)[:nearest].tolist())
    out = []
    xmin, ymin, xmax, ymax = box_poly.bounds
    for g in gens:
        region = vor.regions[vor.point_region[g]]
        if not region or -1 in region:
            continue
        corners = vor.vertices[region]
        if nearest > 1 and _in_box(corners, (xmin, ymin, xmax, ymax)).all():  # inside the bounds: the cell itself
            out.append(corners)
            continue
        cell = Polygon(corners).intersection(box_poly)
        if not cell.is_empty and cell.geom_type == "Polygon":
            out.append(np.asarray(cell.exterior.coords)[:-1])
    if not out:
        out.append(np.asarray(box_poly.exterior.coords)[:-1])
    return out


def _add_visibility(pos, obstacle_nodes, s_id, g_id, start, goal, k_near, add_edge):
    """Straight links from obstacle vertices, start and goal to nearby nodes and to each other."""
    tree = cKDTree(pos)
    k = min(len(pos), k_near + 1)
    for u in obstacle_nodes + [s_id, g_id]:
        _, near = tree.query(pos[u], k=k)
        for v in np.atleast_1d(near):
            if v != u:
                add_edge(pos[u], pos[v], None)
    for i, u in enumerate(obstacle_nodes):
        for v in obstacle_nodes[i + 1:]:
            add_edge(pos[u], pos[v], None)
        add_edge(pos[u], start, None)
        add_edge(pos[u], goal, None)


def _weighted_edges(edges, pos, obs, field, lam, costed, far_field_tol):
    """The edges clear of obstacles as :class:`RoadmapEdges`, weighted by exposure +
    λ·length (the exposure computed on the node positions ``costed``: exact, or with the
    far part bounded; edges of non-finite exposure are left out), and the far-field
    entries of :class:`RoadmapInfo`."""
    keys = np.array(list(edges.keys()), dtype=np.int64).reshape(-1, 2)
    pairs = np.array([(-1, -1) if p is None else p for p in edges.values()], dtype=np.int64).reshape(-1, 2)
    a, b = pos[keys[:, 0]], pos[keys[:, 1]]
    keep = segments_clear(a, b, obs)
    keys, pairs, a, b = keys[keep], pairs[keep], a[keep], b[keep]
    length = np.hypot(*(b - a).T)
    far = {}
    if len(field) and farfield.applies(field, far_field_tol):
        exposure, bound, stats = farfield.bounded_segment_exposure(costed[keys[:, 0]], costed[keys[:, 1]],
                                                                   field.source_tree, lam, far_field_tol)
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = bound / (exposure + lam * length)
        rel = rel[np.isfinite(rel)]
        far = dict(far_field_tol=far_field_tol, far_field_bound=float(rel.max(initial=0.0)), **stats)
    elif len(field):
        exposure = field.segment_exposure(costed[keys[:, 0]], costed[keys[:, 1]])
    else:
        exposure = np.zeros(len(a))
    ok = np.isfinite(exposure)
    return RoadmapEdges(keys[ok], (exposure + lam * length)[ok], length[ok], exposure[ok], pairs[ok]), far
