"""The Voronoi roadmap's structure, one piece at a time: Voronoi ridges with their site
pairs, exact weights, obstacle rings and visibility links, start and goal links, the
sentinel rings and spacing, and the walled-off case."""

import math

import numpy as np
import pytest
import shapely
from scipy.spatial import Voronoi

import routeplan
from routeplan.core.exposure import segment_exposure
from routeplan.core.geometry import segments_clear
from routeplan.errors import NoRouteError
from routeplan.model import Constraints, NoFlyZone
from routeplan.planning.roadmap import build_roadmap, field_spacing, sentinel_rings

SQUARE = [[0.4, -0.4], [1.2, -0.4], [1.2, 0.4], [0.4, 0.4]]


def _scenario(no_fly=(), price=0.0, threats=None):
    threats = threats or [routeplan.Threat("A", (0.8, 1.2)), routeplan.Threat("B", (0.9, -1.3), 2.0),
                          routeplan.Threat("C", (2.4, 0.3), 0.5, "passive")]
    return routeplan.Scenario(threats, (-1.0, 0.0), (3.0, 0.2), bounds=(-2.0, -3.0, 4.0, 3.0),
                              no_fly=[NoFlyZone(f"Z{i}", p) for i, p in enumerate(no_fly)],
                              constraints=Constraints(length_price=price))


def test_weights_are_the_exact_exposure_plus_price_times_length():
    scn = _scenario(price=0.3)
    rm = build_roadmap(scn)
    sites, powers, laws = scn.threat_arrays()
    uv = np.array(list(rm.graph.edges()))
    a, b = rm.positions[uv[:, 0]], rm.positions[uv[:, 1]]
    exact = segment_exposure(a, b, sites, powers, laws)
    weights = np.array([rm.graph.edges[u, v]["weight"] for u, v in uv])
    assert np.allclose(weights, exact + 0.3 * np.hypot(*(b - a).T), rtol=1e-12, atol=0)
    assert rm.length_price == 0.3
    assert rm.info.nodes == rm.graph.number_of_nodes() and rm.info.edges == rm.graph.number_of_edges()


def test_ridges_carry_the_pair_of_sites_they_separate():
    scn = _scenario()
    rm = build_roadmap(scn)
    sites = scn.threat_arrays()[0]
    pairs = 0
    for u, v, d in rm.graph.edges(data=True):
        pr = d["sites"]
        if pr is None or pr[1] < 0:
            continue
        pairs += 1
        i, j = pr
        mid = 0.5 * (rm.positions[u] + rm.positions[v])
        # the midpoint of a ridge is equidistant from its two sites, and no site is nearer
        di, dj = np.hypot(*(mid - sites[i])), np.hypot(*(mid - sites[j]))
        assert di == pytest.approx(dj, rel=1e-9)
        assert np.hypot(*(sites - mid).T).min() >= di * (1 - 1e-9)
    assert pairs == 3  # three sites: three ridges between real sites (all inside the bounds)
    n_sentinel = sum(1 for *_, d in rm.graph.edges(data=True) if d["sites"] is not None and d["sites"][1] == -1)
    assert n_sentinel >= 3


def test_start_and_goal_are_exact_nodes_linked_to_their_cells():
    scn = _scenario()
    rm = build_roadmap(scn)
    assert np.array_equal(rm.positions[rm.start], scn.start) and np.array_equal(rm.positions[rm.goal], scn.goal)
    assert rm.graph.has_edge(rm.start, rm.goal)  # the straight segment is always a candidate
    assert rm.graph.degree(rm.start) >= 4 and rm.graph.degree(rm.goal) >= 4
    xmin, ymin, xmax, ymax = scn.bounds
    assert np.all((rm.positions >= [xmin, ymin]) & (rm.positions <= [xmax, ymax]))


def test_obstacle_rings_and_visibility_links():
    scn = _scenario(no_fly=[SQUARE])
    rm = build_roadmap(scn)
    zone = shapely.Polygon(SQUARE)
    margin = 1e-3 * scn.field_frame[1]
    # each corner of the zone, pushed out by the margin along its diagonal, is a node
    corners = [np.array(c) + margin * np.sign(np.array(c) - [0.8, 0.0]) for c in SQUARE]
    ids = [int(np.argmin(np.hypot(*(rm.positions - c).T))) for c in corners]
    for i, c in zip(ids, corners):
        assert np.hypot(*(rm.positions[i] - c)) < 1e-9
    for u, v in zip(ids, ids[1:] + ids[:1]):  # linked around the zone
        assert rm.graph.has_edge(u, v)
    for i in ids:  # and to the start and the goal where they see them
        for end in (rm.start, rm.goal):
            seg_clear = segments_clear(rm.positions[[i]], rm.positions[[end]], [zone])[0]
            assert rm.graph.has_edge(i, end) == bool(seg_clear)
    # no edge enters the zone
    uv = np.array(list(rm.graph.edges()))
    assert segments_clear(rm.positions[uv[:, 0]], rm.positions[uv[:, 1]], scn.obstacles).all()
    assert not rm.graph.has_edge(rm.start, rm.goal)  # the straight line crosses the zone
    # the least-weight path goes around, through the ring
    path = routeplan.plan(scn, method="roadmap")
    assert shapely.LineString(path.waypoints).intersection(zone).length == 0


def test_more_visibility_neighbours_never_remove_links():
    scn = _scenario(no_fly=[SQUARE])
    few, many = build_roadmap(scn, visibility_neighbours=2), build_roadmap(scn, visibility_neighbours=12)
    assert many.graph.number_of_edges() > few.graph.number_of_edges()
    assert many.graph.number_of_nodes() == few.graph.number_of_nodes()


def test_a_goal_walled_off_is_no_route():
    wall = [[1.5, -3.0], [1.8, -3.0], [1.8, 3.0], [1.5, 3.0]]  # from one edge of the bounds to the other
    with pytest.raises(NoRouteError, match="not connected"):
        build_roadmap(_scenario(no_fly=[wall]))


def test_field_spacing_and_sentinel_rings():
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0], [3.0, 4.0]])
    assert field_spacing(pts) == pytest.approx(1.5)  # nearest distances 1, 1, 2, 4: the median
    assert field_spacing(np.array([[0.0, 0.0], [0.0, 0.0], [2.0, 0.0]])) == pytest.approx(2.0)
    rings = sentinel_rings(pts, 1.0, 20.0, 200)
    hull = shapely.MultiPoint(pts).convex_hull
    d = np.array([hull.distance(shapely.Point(p)) for p in rings])
    # rings at spacing × 3^k (polygonal buffers: their points lie within 2 % inside), until
    # one lies beyond the reach (20): 1, 3, 9, 27 and no more
    level = np.array([next((k for k in range(6) if 0.98 * 3**k <= x <= 3**k * (1 + 1e-9)), -1) for x in d])
    assert set(level) == {0, 1, 2, 3}
    far = sentinel_rings(pts, 1.0, 1e9, 30)  # at most ten rings, 12 to 30 sentinels each
    dist = np.array([hull.distance(shapely.Point(p)) for p in far])
    per = [int(np.sum((dist >= 0.98 * 3**k) & (dist <= 3**k * (1 + 1e-9)))) for k in range(11)]
    assert all(12 <= c <= 30 for c in per[:10]) and per[10] == 0 and sum(per) == len(far)
    assert max(per) == 30  # the cap binds on the first rings, a third of their growth apart
    first = rings[np.abs(d - 1.0) < 1e-6]
    assert len(first) >= 12


def test_the_roadmap_contains_the_voronoi_diagram_of_the_sites():
    scn = _scenario()
    rm = build_roadmap(scn)
    sites = scn.threat_arrays()[0]
    vor = Voronoi(np.vstack([sites, [[-50, -50], [50, -50], [50, 50], [-50, 50]]]))
    centre = vor.vertices[np.argmin(np.hypot(*(vor.vertices - sites.mean(axis=0)).T))]
    # the point equidistant from the three sites is a node
    assert np.hypot(*(rm.positions - centre).T).min() < 1e-9 * scn.field_frame[1] + 1e-12
    assert math.isfinite(rm.info.spacing) and rm.info.spacing > 0


# --- the roadmap's parts, each against an independent construction ---------------------

from routeplan.planning import roadmap as rmod  # noqa: E402


def _recorder():
    """An ``add_edge`` that records (p, q, pair) triples."""
    got = []
    return got, lambda p, q, pair: got.append((tuple(map(float, p)), tuple(map(float, q)), pair))


@pytest.mark.parametrize("angle", np.arange(8) * np.pi / 4)
def test_node_index_merges_within_its_tolerance_in_every_direction(angle):
    u = np.array([math.cos(angle), math.sin(angle)])
    for base in ([0.0, 0.0], [0.04, -0.03], [3.05, 7.0]):  # on and off the hashing grid's cell centres
        idx = rmod._NodeIndex(0.1)
        b = np.array(base)
        assert idx.add(b) == 0
        assert idx.add(b + 0.099 * u) == 0  # within tol: the same node, whichever grid cell it hashes to
        assert idx.points == [tuple(b)]
        assert idx.add(b + 0.101 * u) == 1  # beyond: a new node, stored as given
        assert idx.points[1] == pytest.approx(tuple(b + 0.101 * u), abs=0)
        assert idx.add(b + 0.101 * u) == 1 and len(idx.points) == 2
    exact = rmod._NodeIndex(0.125)
    assert exact.add((0.0, 0.0)) == 0 and exact.add((0.125, 0.0)) == 0  # at the tolerance exactly: merged


def _clip_one(p, q, box):
    """One segment through the vectorised clip: its clipped ends, or None."""
    inside, a, b = rmod._clip_segments(p, q, box)
    return (tuple(map(float, a[0])), tuple(map(float, b[0]))) if inside[0] else None


def test_clip_segment_agrees_with_shapely_on_random_segments():
    rng = np.random.default_rng(7)
    box = (-1.0, -0.5, 2.0, 1.5)
    poly = shapely.box(*box)
    n_in = n_out = 0
    for _ in range(400):
        p, q = rng.uniform(-3, 4, 2), rng.uniform(-3, 4, 2)
        if rng.random() < 0.15:  # axis-parallel ones too (a zero direction component)
            k = rng.integers(2)
            q[k] = p[k]
        got = _clip_one(p, q, box)
        ref = shapely.LineString([p, q]).intersection(poly)
        if ref.is_empty or ref.length == 0:
            assert got is None or math.dist(*got) < 1e-12
            n_out += 1
            continue
        n_in += 1
        assert got is not None
        c = np.asarray(ref.coords)
        # the same piece, in the direction p -> q
        if np.dot(c[-1] - c[0], q - p) < 0:
            c = c[::-1]
        np.testing.assert_allclose(np.array(got), c, atol=1e-12)
    assert n_in > 100 and n_out > 50
    # parallel to a side and outside it: nothing; inside: unchanged
    assert _clip_one((-2.0, 0.0), (-2.0, 1.0), box) is None
    assert _clip_one((0.0, 2.0), (1.0, 2.0), box) is None
    assert _clip_one((0.0, 0.0), (0.0, 1.0), box) == ((0.0, 0.0), (0.0, 1.0))


@pytest.mark.parametrize("shift, lift", [(0.0, 0.0), (3.0, 0.0), (30.0, 0.0), (-4.0, 5.5)])  # about the origin, and off it
def test_boundary_edges_run_around_the_box_through_every_clipped_end(shift, lift):
    box = (-1.0 + shift, -0.5 + lift, 2.0 + shift, 1.5 + lift)
    ends = [(0.3 + shift, -0.5 + lift), (2.0 + shift, 0.2 + lift), (2.0 + shift, 1.0 + lift),
            (-0.2 + shift, 1.5 + lift), (-1.0 + shift, 0.9 + lift), (1.7 + shift, -0.5 + lift)]
    nodes = rmod._NodeIndex(1e-9)
    got, add = _recorder()
    rmod._add_boundary(box, ends, 1e-9, nodes, lambda u, v, pair: add(nodes.points[u], nodes.points[v], pair))
    # ten points (six ends, four corners) make ten edges, each along one side
    assert len(got) == 10
    total = 0.0
    for p, q, pair in got:
        assert pair is None
        assert (p[0] == q[0] and p[0] in (box[0], box[2])) or (p[1] == q[1] and p[1] in (box[1], box[3]))
        total += math.dist(p, q)
    assert total == pytest.approx(2 * (3.0 + 2.0), rel=1e-15)
    # every end and corner is an endpoint of exactly two boundary edges
    ends_seen = [e for p, q, _ in got for e in (p, q)]
    for pt in ends + [(box[0], box[1]), (box[2], box[1]), (box[2], box[3]), (box[0], box[3])]:
        assert ends_seen.count(tuple(map(float, pt))) == 2
    pts = np.array([(0.3 + shift, box[1]), (box[2] - 5e-10, 0.7 + lift), (0.3 + shift, box[1] + 2e-9),
                    (0.5 + shift, 0.5 + lift)])
    assert rmod._on_box_mask(pts, box, 1e-9).tolist() == [True, True, False, False]


def test_one_ring_of_sentinels_when_the_bounds_are_near():
    pts = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 3.0]])
    hull = shapely.MultiPoint(pts).convex_hull
    length = hull.buffer(0.5, quad_segs=8).exterior.length
    ring = sentinel_rings(pts, 0.5, 0.4, 1000)  # the first ring already lies beyond the reach
    assert len(ring) == math.ceil(length / 0.5)  # sentinels a spacing apart
    d = np.array([hull.distance(shapely.Point(p)) for p in ring])
    assert np.all((d > 0.49) & (d <= 0.5 + 1e-12))
    assert len(sentinel_rings(pts, 0.5, 0.4, 20)) == 20  # the cap
    assert len(sentinel_rings(np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.1]]), 5.0, 1.0, 100)) == 12  # the floor
    two = sentinel_rings(pts, 0.5, 1.2, 1000)  # 0.5 < 1.2 <= 1.5: a second ring, a third of its growth apart
    outer = two[len(ring):]
    assert len(outer) == math.ceil(hull.buffer(1.5, quad_segs=8).exterior.length / 0.5)


def test_voronoi_sites_are_recentred_with_a_far_ring_and_no_duplicates():
    scn = _scenario()
    centre, extent = scn.field_frame
    sites, sentinels, spacing = rmod._voronoi_sites(scn, centre, extent)
    np.testing.assert_array_equal(sites, scn.threat_arrays()[0] - centre)
    base = np.vstack([sites, scn.start - centre, scn.goal - centre])
    assert spacing == field_spacing(base)
    assert rmod._RING_SITES == 24
    far = sentinels[-rmod._RING_SITES:]
    r = np.hypot(*far.T)
    assert np.ptp(r) < 1e-9 * r[0]
    inner = sentinels[:-rmod._RING_SITES]
    assert r[0] == pytest.approx(2 * np.hypot(*inner.T).max() + extent, rel=1e-12)
    # a sentinel that would fall on a site is dropped
    on_site = routeplan.Scenario([routeplan.Threat("A", (0.0, 0.0)), routeplan.Threat("B", (1.0, 0.0))],
                                 (-1.0, 0.0), (2.0, 0.0), bounds=(-2, -2, 3, 2))
    c, e = on_site.field_frame
    s, sent, sp = rmod._voronoi_sites(on_site, c, e)
    assert _nearest_distance(sent, s) > 1e-6 * sp


def _nearest_distance(a, b):
    from scipy.spatial import cKDTree

    return float(cKDTree(b).query(a)[0].min())


def test_a_site_below_the_route_gets_overflight_edges_to_its_cell():
    threats = [routeplan.Threat("A", (0.0, 0.0)), routeplan.Threat("B", (3.0, 0.5)), routeplan.Threat("C", (1.0, 3.0))]
    flat = routeplan.Scenario(threats, (-2.0, 0.0), (5.0, 1.0), bounds=(-4, -4, 7, 6))
    high = routeplan.Scenario(threats, (-2.0, 0.0), (5.0, 1.0), bounds=(-4, -4, 7, 6), altitude=0.3)
    for scn, over in ((flat, False), (high, True)):
        rm = build_roadmap(scn)
        for site in scn.threat_arrays()[0]:
            i = int(np.argmin(np.hypot(*(rm.positions - site).T)))
            at = np.hypot(*(rm.positions[i] - site)) < 1e-9
            assert at == over  # a site is a node only where the route may fly over it
            if over:
                # linked to every vertex of its Voronoi cell, each equidistant from it and a neighbour
                nbrs = [rm.positions[j] for j in rm.graph.neighbors(i)]
                assert len(nbrs) >= 3
                centre, extent = scn.field_frame
                s_rel, sentinels, _ = rmod._voronoi_sites(scn, centre, extent)
                vor = Voronoi(np.vstack([s_rel, sentinels]))
                k = int(np.argmin(np.hypot(*(s_rel - (site - centre)).T)))
                cell = vor.vertices[[v for v in vor.regions[vor.point_region[k]] if v >= 0]] + centre
                for q in cell:
                    assert np.hypot(*(np.array(nbrs) - q).T).min() < 1e-9
                sites = scn.threat_arrays()[0]
                for q in nbrs:
                    d = np.sort(np.hypot(*(sites - q).T))
                    assert d[0] == pytest.approx(np.hypot(*(q - site)), rel=1e-9)


@pytest.mark.parametrize("crowd", [False, True])  # spacing 3 (16-gons), and 0.3 (more sides)
def test_range_rings_circumscribe_the_maximum_and_inscribe_the_minimum_range(crowd):
    threats = [routeplan.Threat("A", (0.0, 0.0), max_range=1.5, min_range=0.4), routeplan.Threat("B", (3.0, 0.5))]
    if crowd:
        threats += [routeplan.Threat(f"C{i}", (3.0 + 0.3 * (i % 4), 1.5 + 0.3 * (i // 4))) for i in range(12)]
    scn = routeplan.Scenario(threats, (-3.0, 0.0), (5.0, 1.0), bounds=(-4, -4, 7, 4))
    rm = build_roadmap(scn)
    spacing, margin = rm.info.spacing, 1e-3 * scn.field_frame[1]
    assert (16 < 2 * math.pi * 1.5 / spacing < 64) == crowd
    n_out = int(min(64, max(16, math.ceil(2 * math.pi * 1.5 / spacing))))
    n_in = int(min(64, max(16, math.ceil(2 * math.pi * 0.4 / spacing))))
    r = np.hypot(*rm.positions.T)
    outer = np.flatnonzero(np.abs(r - (1.5 / math.cos(math.pi / n_out) + margin)) < 1e-9)
    inner = np.flatnonzero(np.abs(r - (0.4 - margin)) < 1e-9)
    assert len(outer) == n_out and len(inner) == n_in
    assert np.min(r) == 0.0  # blind within 0.4: the site itself is a node (flown over)
    for ring, radius, outside in ((outer, 1.5, True), (inner, 0.4, False)):
        ring_set = set(ring.tolist())
        ring_edges = [(u, v) for u in ring for v in rm.graph.neighbors(u) if v in ring_set and u < v]
        assert len(ring_edges) == len(ring)  # a closed polygon
        for u, v in ring_edges:
            seg = shapely.LineString(rm.positions[[u, v]])
            if outside:  # circumscribed: the whole edge clear of the range disc
                assert seg.distance(shapely.Point(0, 0)) >= radius
            else:  # inscribed: within the blind disc
                assert max(np.hypot(*rm.positions[u]), np.hypot(*rm.positions[v])) <= radius
        for u in ring:  # linked off the ring to its nearest nodes
            off = [v for v in rm.graph.neighbors(u) if v not in ring_set]
            assert len(off) >= 1
    assert rmod.RING_LINKS == 6


def test_cells_of_returns_the_cell_of_the_point_and_of_its_nearest_threat():
    from shapely.geometry import Polygon

    gx, gy = np.meshgrid([0.0, 1.0, 2.0], [0.0, 1.0, 2.0])
    sites = np.column_stack([gx.ravel(), gy.ravel()])
    unit = np.column_stack([np.cos(np.arange(8) * np.pi / 4), np.sin(np.arange(8) * np.pi / 4)])
    allp = np.vstack([sites, 10.0 * unit + 1.0, 40.0 * unit + 1.0])  # the inner ring's cells are bounded
    vor = Voronoi(allp)
    from scipy.spatial import cKDTree

    box = Polygon([(-20, -20), (20, -20), (20, 20), (-20, 20)])
    cells = rmod._cells_of(vor, cKDTree(allp), np.array([1.1, 0.95]), 9, box)
    assert len(cells) == 1  # inside the centre site's cell: one cell, the unit square around (1, 1)
    np.testing.assert_allclose(np.sort(cells[0], axis=0), np.sort([[0.5, 0.5], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5]],
                                                                   axis=0), atol=1e-12)
    # a point in a sentinel's cell: that cell and the nearest threat's (corner) cell
    cells = rmod._cells_of(vor, cKDTree(allp), np.array([7.0, 1.2]), 9, box)
    assert len(cells) == 2
    own = [c for c in cells if shapely.Polygon(c).contains(shapely.Point(11.0, 1.0))]
    corner = [c for c in cells if shapely.Polygon(c).contains(shapely.Point(2.0, 1.0))]
    assert len(own) == 1 and len(corner) == 1  # the sentinel's cell, and the nearest threat's at (2, 1)
    # an unbounded cell (the outer ring's) is skipped: then the bounds themselves
    far = rmod._cells_of(Voronoi(allp[9:17]), cKDTree(allp[9:17]), np.array([50.0, 1.0]), 0, box)
    np.testing.assert_allclose(np.sort(far[0], axis=0), np.sort(np.asarray(box.exterior.coords)[:-1], axis=0))
    # clipped to the bounds
    small = Polygon([(0.8, 0.8), (1.2, 0.8), (1.2, 1.2), (0.8, 1.2)])
    cells = rmod._cells_of(vor, cKDTree(allp), np.array([1.0, 1.0]), 9, small)
    np.testing.assert_allclose(np.sort(cells[0], axis=0), np.sort(np.asarray(small.exterior.coords)[:-1], axis=0))


def test_visibility_links_each_obstacle_node_to_its_nearest_and_to_each_other():
    rng = np.random.default_rng(3)
    pos = rng.uniform(0, 10, (30, 2))
    obstacle, s_id, g_id = [3, 7, 11], 0, 1
    got, add = _recorder()
    rmod._add_visibility(pos, obstacle, s_id, g_id, pos[s_id], pos[g_id], 4, add)
    links = {frozenset((p, q)) for p, q, _ in got}
    key = [tuple(map(float, p)) for p in pos]
    for u in obstacle + [s_id, g_id]:
        d = np.hypot(*(pos - pos[u]).T)
        nearest = np.argsort(d)[1:5]
        for v in nearest:
            assert frozenset((key[u], key[v])) in links
    for i, u in enumerate(obstacle):
        for v in obstacle[i + 1:] + [s_id, g_id]:
            assert frozenset((key[u], key[v])) in links
    assert all(p != q for p, q, _ in got)


def test_the_rings_reach_the_farthest_corner_of_the_bounds_wherever_the_field_is():
    """The number of rings depends on the bounds' farthest corner from the field's
    centre, so a field far from the origin gets the rings a field at the origin gets."""
    counts = []
    for shift in (0.0, 500.0):
        threats = [routeplan.Threat("A", (shift + 0.8, shift + 1.2)), routeplan.Threat("B", (shift + 0.9, shift - 1.3))]
        scn = routeplan.Scenario(threats, (shift - 1.0, shift), (shift + 3.0, shift + 0.2),
                                 bounds=(shift - 20.0, shift - 3.0, shift + 4.0, shift + 3.0))
        centre, extent = scn.field_frame
        sites, sentinels, spacing = rmod._voronoi_sites(scn, centre, extent)
        corners = np.array([[-20.0, -3.0], [4.0, -3.0], [4.0, 3.0], [-20.0, 3.0]]) + shift - centre
        reach = np.hypot(*corners.T).max()
        cap = 64 + 8 * math.ceil(math.sqrt(len(sites)))
        rings = sentinel_rings(scn.field_points - centre, spacing, reach, cap)
        assert len(sentinels) == len(rings) + rmod._RING_SITES
        counts.append(len(sentinels))
    assert counts[0] == counts[1]


def test_every_finite_ridge_that_meets_the_box_is_an_edge():
    rng = np.random.default_rng(11)
    pts = np.vstack([rng.uniform(-1, 1, (25, 2)), 6.0 * np.column_stack([np.cos(np.arange(12) * np.pi / 6),
                                                                          np.sin(np.arange(12) * np.pi / 6)])])
    vor = Voronoi(pts)
    box = (-4.0, -3.5, 4.5, 4.0)  # holds vertex 0 (on the outer ring), and cuts the ring's ridges
    nodes, edges = rmod._NodeIndex(1e-12), {}
    on_box = rmod._add_ridges(vor, 25, box, 1e-12, nodes, edges)
    poly = shapely.box(*box)
    expect = 0
    for (i, j), (va, vb) in zip(vor.ridge_points, vor.ridge_vertices):
        if va < 0 or vb < 0:
            continue
        piece = shapely.LineString(vor.vertices[[va, vb]]).intersection(poly)
        if piece.length > 0:
            expect += 1
            c = np.asarray(piece.coords)
            u = int(np.argmin(np.hypot(*(np.array(nodes.points) - c[0]).T)))
            v = int(np.argmin(np.hypot(*(np.array(nodes.points) - c[-1]).T)))
            pair = edges[(min(u, v), max(u, v))]
            want = (int(i), int(j)) if i < 25 and j < 25 else ((int(min(i, j)), -1) if min(i, j) < 25 else None)
            assert pair == want
    assert len(edges) == expect and expect > 40
    assert rmod._on_box_mask(np.array(on_box), box, 1e-12).all() and len(on_box) >= 4
    v0 = vor.vertices[0]
    assert box[0] < v0[0] < box[2] and box[1] < v0[1] < box[3]  # a ridge from vertex 0 must be kept too
    assert np.hypot(*(np.array(nodes.points) - v0).T).min() == 0.0


def test_the_first_ring_is_capped_on_a_long_thin_field():
    sites = [routeplan.Threat(f"T{i}", (0.1 * i, 0.0)) for i in range(100)]
    scn = routeplan.Scenario(sites, (-1.0, 0.5), (11.0, 0.5), bounds=(-2, -3, 12, 3))
    centre, extent = scn.field_frame
    _, sentinels, spacing = rmod._voronoi_sites(scn, centre, extent)
    cap = 64 + 8 * math.ceil(math.sqrt(100))
    hull = shapely.MultiPoint(scn.field_points - centre).convex_hull
    d = np.array([hull.distance(shapely.Point(p)) for p in sentinels])
    first = int(np.sum(np.abs(d - spacing) < 0.03 * spacing))
    assert first == cap  # the ring's perimeter over the spacing is well above the cap


def test_overflight_edges_reach_every_vertex_of_the_cell_in_the_box():
    from types import SimpleNamespace

    rng = np.random.default_rng(5)
    pts = np.vstack([rng.uniform(-1, 1, (12, 2)), 5.0 * np.column_stack([np.cos(np.arange(8) * np.pi / 4),
                                                                         np.sin(np.arange(8) * np.pi / 4)])])
    vor = Voronoi(pts)
    owner = next(i for i in range(len(pts)) if 0 in vor.regions[vor.point_region[i]])  # vertex 0's cells
    offsets, blind = np.zeros(len(pts)), np.zeros(len(pts))
    offsets[owner] = 0.2
    other = (owner + 1) % 12
    blind[other] = 0.5  # blind at short range: flown over too
    field = SimpleNamespace(offsets=offsets, min_range=blind)
    for box in ((-10.0, -10.0, 10.0, 10.0), (-2.5, -2.5, 0.0, 3.0)):  # all of it, and an uneven cut
        got, add = _recorder()
        rmod._add_overflights(vor, field, box, add)
        cut = 0
        for i in (owner, other):
            region = [v for v in vor.regions[vor.point_region[i]] if v >= 0]
            ends = {q for p, q, _ in got if p == tuple(pts[i])}
            keep = {tuple(map(float, vor.vertices[v])) for v in region
                    if box[0] <= vor.vertices[v][0] <= box[2] and box[1] <= vor.vertices[v][1] <= box[3]}
            assert ends == keep
            cut += len(region) - len(keep)
        assert {p for p, _, _ in got} <= {tuple(pts[owner]), tuple(pts[other])}
        if box[2] == 10.0:
            assert tuple(map(float, vor.vertices[0])) in {q for _, q, _ in got} and cut == 0
        else:
            assert cut > 0  # some vertices outside the uneven box, dropped


def test_edges_inside_a_ring_of_zones_are_kept():
    """Four zones framing a square make one obstacle with a hole; the roadmap's edges in
    the hole are clear of it and stay (the field well off the origin)."""
    o = 50.0
    frame = [[[0, 0], [6, 0], [6, 1], [0, 1]], [[0, 5], [6, 5], [6, 6], [0, 6]],
             [[0, 1], [1, 1], [1, 5], [0, 5]], [[5, 1], [6, 1], [6, 5], [5, 5]]]
    threats = [routeplan.Threat("A", (o + 2.5, o + 3.0)), routeplan.Threat("B", (o + 3.5, o + 3.2)),
               routeplan.Threat("C", (o + 3.0, o + 2.2)), routeplan.Threat("D", (o + 8.0, o + 3.0))]
    scn = routeplan.Scenario(threats, (o - 2.0, o + 3.0), (o + 9.0, o + 7.5), bounds=(o - 3, o - 2, o + 10, o + 8),
                             no_fly=[NoFlyZone(f"F{i}", np.array(z, float) + o) for i, z in enumerate(frame)])
    assert len(scn.obstacles) == 1 and len(scn.obstacles[0].interiors) == 1
    rm = build_roadmap(scn)
    hole = shapely.Polygon(scn.obstacles[0].interiors[0])
    inside = [(u, v) for u, v in rm.graph.edges()
              if hole.contains(shapely.LineString(rm.positions[[u, v]]))]
    assert len(inside) >= 3  # the Voronoi ridges between A, B and C


def test_start_and_goal_link_to_every_vertex_of_their_clipped_cells():
    """The start's cell (a sentinel's here, cut by the bounds) and its nearest threat's
    cell, both clipped to the bounds: every vertex is linked to the start."""
    threats = [routeplan.Threat("A", (0.8, 1.2)), routeplan.Threat("B", (0.9, -1.3), 2.0),
               routeplan.Threat("C", (2.4, 0.3))]
    scn = routeplan.Scenario(threats, (-1.9, 2.6), (3.0, 0.2), bounds=(-2.0, -3.0, 4.0, 2.7))
    rm = build_roadmap(scn)
    centre, extent = scn.field_frame
    sites, sentinels, _ = rmod._voronoi_sites(scn, centre, extent)
    allp = np.vstack([sites, sentinels])
    vor = Voronoi(allp)
    box = shapely.box(*(np.array(scn.bounds) - np.tile(centre, 2)))
    for end, node in ((scn.start, rm.start), (scn.goal, rm.goal)):
        p = end - centre
        gens = {int(np.argmin(np.hypot(*(allp - p).T))), int(np.argmin(np.hypot(*(sites - p).T)))}
        nbrs = np.array([rm.positions[j] for j in rm.graph.neighbors(node)]) - centre
        for g in gens:
            region = vor.regions[vor.point_region[g]]
            assert -1 not in region
            cell = shapely.Polygon(vor.vertices[region]).intersection(box)
            for q in np.asarray(cell.exterior.coords)[:-1]:
                assert np.hypot(*(nbrs - q).T).min() < 1e-9 * extent


def test_rings_and_zones_across_the_bounds_keep_only_what_is_inside():
    threats = [routeplan.Threat("A", (0.0, 3.0), max_range=1.5), routeplan.Threat("B", (3.0, 0.5))]
    zone = [[5.5, -4.6], [6.5, -4.6], [6.5, -3.0], [5.5, -3.0]]  # crosses the bottom of the bounds
    scn = routeplan.Scenario(threats, (-3.0, 0.0), (5.0, 1.0), bounds=(-4, -4, 7, 3.5), no_fly=[NoFlyZone("Z", zone)])
    rm = build_roadmap(scn)
    xmin, ymin, xmax, ymax = scn.bounds
    pos = rm.positions
    # the ring about A (radius ~1.5) crosses the top of the bounds: its nodes above are gone, none clipped onto it
    margin = 1e-3 * scn.field_frame[1]
    n = int(min(64, max(16, math.ceil(2 * math.pi * 1.5 / rm.info.spacing))))
    r = np.hypot(*(pos - [0.0, 3.0]).T)
    ring = np.flatnonzero(np.abs(r - (1.5 / math.cos(math.pi / n) + margin)) < 1e-9)
    assert n // 2 <= len(ring) < n and np.all(pos[ring, 1] < ymax)
    ring_set = set(ring.tolist())
    arc = [(u, v) for u in ring for v in rm.graph.neighbors(u) if v in ring_set and u < v]
    assert len(arc) == len(ring) - 1  # one arc inside the bounds: every consecutive pair of its nodes linked
    for u in ring:
        for v in rm.graph.neighbors(u):
            assert pos[v, 1] <= ymax
    # the zone's pushed-out corners: the two inside the bounds are nodes, the two below are not
    for corner in ((5.5 - margin, -3.0 + margin), (6.5 + margin, -3.0 + margin)):
        assert np.hypot(*(pos - corner).T).min() < 1e-9
    rm = build_roadmap(scn.replace(no_fly=()))  # without the zone (and the frame beyond the bounds it brings)
    pos = rm.positions
    # no edge between nodes outside the bounds (clipped onto the edge, they would not be costed as drawn)
    for u, v, d in rm.graph.edges(data=True):
        assert d["length"] == pytest.approx(float(np.hypot(*(pos[u] - pos[v]))), rel=1e-12, abs=1e-15)


def test_the_far_field_bound_is_reported_with_the_split(monkeypatch):
    from routeplan.core import farfield

    rng = np.random.default_rng(2)
    threats = [routeplan.Threat(f"T{i}", p, w) for i, (p, w) in enumerate(zip(rng.uniform(0, 12, (300, 2)),
                                                                              rng.uniform(0.5, 2.0, 300)))]
    scn = routeplan.Scenario(threats, (-1.0, -1.0), (13.0, 13.0), bounds=(-2, -2, 14, 14),
                             constraints=Constraints(length_price=1.0))
    exact = build_roadmap(scn)
    assert exact.info.far_field_tol is None and exact.info.closed_pairs is None
    monkeypatch.setattr(farfield, "FAR_FIELD_SITES", 100)  # the split on a small field
    rm = build_roadmap(scn, far_field_tol=1e-6)
    info = rm.info
    assert info.far_field_tol == 1e-6 and 0 < info.far_field_bound <= 1e-6
    assert info.closed_pairs > 0 and info.quadrature_pairs > 0
    w_exact = {(min(u, v), max(u, v)): d["weight"] for u, v, d in exact.graph.edges(data=True)}
    rel = [abs(d["weight"] / w_exact[(min(u, v), max(u, v))] - 1) for u, v, d in rm.graph.edges(data=True)]
    assert max(rel) <= info.far_field_bound * (1 + 1e-9) + 1e-15 and max(rel) > 0
    # the reported bound is the largest of bound / weight over the edges, as computed
    centre = scn.field_frame[0]
    uv = np.array(list(rm.graph.edges()))
    a, b = rm.positions[uv[:, 0]] - centre, rm.positions[uv[:, 1]] - centre
    field = scn.field.shifted(centre)
    value, bound, _ = farfield.bounded_segment_exposure(a, b, field.source_tree, 1.0, 1e-6)
    assert info.far_field_bound == pytest.approx(float(np.max(bound / (value + np.hypot(*(b - a).T)))), rel=1e-6)


def test_in_box_is_closed_on_each_side():
    box = (-1.0, 2.0, 3.0, 5.0)
    pts = np.array([[-1.0, 2.0], [3.0, 5.0], [0.0, 3.0], [-1.0 - 1e-12, 3.0], [3.0 + 1e-12, 3.0], [0.0, 2.0 - 1e-12],
                    [0.0, 5.0 + 1e-12], [4.0, 3.0], [0.0, 1.0], [2.5, 4.9]])
    assert rmod._in_box(pts, box).tolist() == [True, True, True, False, False, False, False, False, False, True]


def test_spacing_floor_and_range_rings_at_altitude():
    # pairs of sites 1e-6 apart: the median nearest distance is tiny, the spacing floors at 1e-3 of the extent
    pts = [(0.0, 0.0), (1e-6, 0.0), (5.0, 1.0), (5.0, 1.0 + 1e-6), (2.0, 4.0), (2.0 + 1e-6, 4.0)]
    scn = routeplan.Scenario([routeplan.Threat(f"T{i}", p) for i, p in enumerate(pts)], (-1.0, -1.0), (6.0, 5.0),
                             bounds=(-2, -2, 7, 6))
    centre, extent = scn.field_frame
    assert rmod._voronoi_sites(scn, centre, extent)[2] == pytest.approx(1e-3 * extent, rel=1e-15)
    # at altitude h the maximum-range circle in the route's plane has radius sqrt(R^2 - h^2)
    threats = [routeplan.Threat("A", (0.0, 0.0), max_range=1.5), routeplan.Threat("B", (3.0, 0.5))]
    high = routeplan.Scenario(threats, (-3.0, 0.0), (5.0, 1.0), bounds=(-4, -4, 7, 4), altitude=0.9)
    rm = build_roadmap(high)
    r = math.sqrt(1.5**2 - 0.9**2)
    n = int(min(64, max(16, math.ceil(2 * math.pi * r / rm.info.spacing))))
    ring = np.abs(np.hypot(*rm.positions.T) - (r / math.cos(math.pi / n) + 1e-3 * high.field_frame[1])) < 1e-9
    assert ring.sum() == n


def test_a_sharp_zone_corner_is_bevelled_and_a_blind_only_threat_has_one_ring():
    # a zone with an 8-degree apex: its mitre (14 margins out) passes the limit of 10, so it is bevelled
    apex, half = np.array([2.0, 0.0]), math.radians(4.0)
    zone = [apex.tolist(), (apex + 3 * np.array([-math.cos(half), math.sin(half)])).tolist(),
            (apex + 3 * np.array([-math.cos(half), -math.sin(half)])).tolist()]
    threats = [routeplan.Threat("A", (0.0, 2.0)), routeplan.Threat("B", (1.0, -2.0), min_range=0.4)]
    scn = routeplan.Scenario(threats, (-3.0, 0.5), (4.0, 0.5), bounds=(-4, -4, 5, 4), no_fly=[NoFlyZone("Z", zone)])
    rm = build_roadmap(scn)
    margin = 1e-3 * scn.field_frame[1]
    shape = shapely.Polygon(zone)
    d = np.array([shape.distance(shapely.Point(p)) for p in rm.positions])
    ring = (d > 0.5 * margin) & (d < 20 * margin)
    assert ring.sum() >= 4 and d[ring].max() <= 10.5 * margin  # no spike beyond the mitre limit (14 margins)
    # B is blind within 0.4 and unlimited beyond: an inscribed ring inside 0.4, nothing outside
    r = np.hypot(*(rm.positions - [1.0, -2.0]).T)
    assert np.sum(np.abs(r - (0.4 - margin)) < 1e-9) >= 16


def test_a_range_ring_starts_at_angle_zero_about_its_site():
    """The ring's nodes are at angles 2πk/n about the site (n odd here, so a ring turned
    by half a turn would show)."""
    from types import SimpleNamespace

    site = np.array([[0.7, -0.4]])
    field = SimpleNamespace(limited=[0], offsets=np.zeros(1), max_range=np.array([1.0]), min_range=np.zeros(1),
                            sites=site)
    nodes, edges = rmod._NodeIndex(1e-12), {}
    spacing = 2 * math.pi / 16.5  # 2πr / spacing = 16.5: n = 17

    def add(p, q, pair):
        rmod._put_edge(edges, nodes.add(p), nodes.add(q), pair)

    rmod._add_range_rings(field, (-5.0, -5.0, 5.0, 5.0), spacing, 0.0, nodes, add)
    pts = np.array(nodes.points) - site
    assert len(pts) == 17 and len(edges) == 17
    k = np.arctan2(pts[:, 1], pts[:, 0]) * 17 / (2 * math.pi)
    np.testing.assert_allclose(k, np.round(k), atol=1e-9)
    np.testing.assert_allclose(np.hypot(*pts.T), 1.0 / math.cos(math.pi / 17), rtol=1e-14)


def _one_by_one(tol, held, pts):
    idx = rmod._NodeIndex(tol)
    for q in held:
        idx.add(q)
    return idx, np.array([idx.add(q) for q in pts], dtype=int)


@pytest.mark.parametrize("case", ["apart", "neighbours", "duplicates", "near_held", "empty", "mixed"])
def test_adding_many_nodes_is_adding_them_one_by_one(case):
    """add_many gives the ids, points and grid that one add per point gives, whether its
    fast path (no two points within a cell of each other) applies or not."""
    rng = np.random.default_rng(7)
    tol = 1e-3
    held = rng.uniform(-1, 1, (20, 2))
    lattice = np.stack(np.meshgrid(np.arange(25), np.arange(20)), -1).reshape(-1, 2) * 0.0137 + 0.0051
    pts = {"apart": lattice + rng.uniform(-2 * tol, 2 * tol, lattice.shape),  # cells apart, and from held
           "neighbours": np.vstack([rng.uniform(-1, 1, (50, 2)), [[0.5, 0.5], [0.5 + 1.2 * tol, 0.5]]]),
           "duplicates": np.vstack([rng.uniform(-1, 1, (50, 2)), [[0.25, 0.25], [0.25 + 0.3 * tol, 0.25]]]),
           "near_held": np.vstack([rng.uniform(-1, 1, (50, 2)), held[3] + 0.6 * tol]),
           "empty": np.zeros((0, 2)),
           "mixed": np.vstack([rng.uniform(-1, 1, (300, 2)), rng.uniform(-1, 1, (3, 2)).repeat(2, axis=0)
                               + rng.uniform(-0.7 * tol, 0.7 * tol, (6, 2)), held[:4] + 0.4 * tol])[
               rng.permutation(310)]}[case]
    want_idx, want = _one_by_one(tol, held, pts)
    got_idx = rmod._NodeIndex(tol)
    for q in held:
        got_idx.add(q)
    got = got_idx.add_many(pts)
    np.testing.assert_array_equal(got, want)
    assert got_idx.points == want_idx.points and got_idx._grid == want_idx._grid
    if case == "apart":  # the fast path: every point a new node, in order
        keys = np.rint(pts / tol).astype(np.int64)
        assert not rmod._NodeIndex._crowded(keys, np.array(list(want_idx._grid)[:20], dtype=np.int64)).any()
        np.testing.assert_array_equal(got, np.arange(20, 520))


def test_the_roadmap_is_the_same_with_nodes_added_one_by_one(monkeypatch):
    scn = routeplan.load_scenario("scenarios/random_field_20.yaml")
    fast = build_roadmap(scn)
    monkeypatch.setattr(rmod._NodeIndex, "add_many", lambda self, pts: np.array([self.add(q) for q in pts], int))
    slow = build_roadmap(scn)
    np.testing.assert_array_equal(fast.positions, slow.positions)
    assert sorted(fast.graph.edges(data="weight")) == sorted(slow.graph.edges(data="weight"))


def test_the_search_reads_the_edge_arrays_and_they_are_the_graph_s():
    """planning.search and the screen read the roadmap's edge arrays; the networkx graph,
    built only when asked for, has the same edges, weights, lengths, exposures and site
    pairs, and edge ids along a path name those edges."""
    from routeplan.planning import search as smod

    rm = build_roadmap(routeplan.load_scenario("scenarios/random_field_20.yaml"))
    assert rm._graph is None  # building the roadmap does not build the networkx graph
    e = rm.edges
    assert e.uv.dtype == np.int64 and e.uv.shape == (rm.info.edges, 2) and np.all(e.uv[:, 0] < e.uv[:, 1])
    kept = {(u, v): [w, ln, ex, rm.edges.pair(k)]
            for k, ((u, v), w, ln, ex) in enumerate(zip(e.uv.tolist(), e.weight.tolist(), e.length.tolist(),
                                                        e.exposure.tolist()))}
    read = {(min(u, v), max(u, v)): [d["weight"], d["length"], d["exposure"], d["sites"]]
            for u, v, d in rm.graph.edges(data=True)}
    assert kept == read
    assert rm.graph.number_of_nodes() == len(rm.positions) == rm.info.nodes
    assert any(p is not None and p[1] == -1 for *_, p in kept.values())  # threat-sentinel pairs
    assert any(p is not None and p[1] >= 0 for *_, p in kept.values())  # threat pairs
    arr = smod._Arrays(rm)
    nodes = arr.path(arr.weight, rm.start, rm.goal)
    ids = rm.edges.ids(nodes)
    assert ids == arr.edge_ids(nodes)
    assert [tuple(map(int, e.uv[i])) for i in ids] == [tuple(sorted(p)) for p in zip(nodes, nodes[1:])]
    with pytest.raises(KeyError):
        rm.edges.ids([rm.start, rm.start])


@pytest.mark.parametrize("seed,tol", [(0, 1e-12), (1, 0.05), (2, 0.2)])
def test_the_ridges_go_in_as_one_put_edge_per_ridge_would_put_them(seed, tol):
    """``_put_edges`` against ``_put_edge`` ridge by ridge: the same edges, in the same
    order, with the same site pairs (real pairs, a real site and a sentinel, two
    sentinels), also when coarse merging folds ridges onto one edge or one node, and
    into a table that already holds some of them."""
    rng = np.random.default_rng(seed)
    n_real = 40
    ring = np.column_stack([np.cos(np.arange(10) * np.pi / 5), np.sin(np.arange(10) * np.pi / 5)])
    pts = np.vstack([rng.uniform(-1, 1, (n_real, 2)), 3.0 * ring, 6.0 * ring[:, ::-1]])  # two rings of sentinels
    vor = Voronoi(pts)
    rv = np.asarray(vor.ridge_vertices)
    fin = np.all(rv >= 0, axis=1)
    rp = np.asarray(vor.ridge_points)[fin]
    idx = rmod._NodeIndex(tol)
    uv = np.array([[idx.add(vor.vertices[a]), idx.add(vor.vertices[b])] for a, b in rv[fin]])
    assert not np.all(uv[:, 0] != uv[:, 1]) or tol == 1e-12  # coarse merging folds some ridges
    for held in ({}, {(int(min(uv[3])), int(max(uv[3]))): None, (10**6, 10**6 + 1): (0, 1)}):
        want, got = dict(held), dict(held)
        for (i, j), (u, v) in zip(rp.tolist(), uv.tolist()):
            ri, rj = i < n_real, j < n_real
            rmod._put_edge(want, u, v, (i, j) if ri and rj else ((min(i, j), -1) if ri or rj else None))
        rmod._put_edges(got, uv, rp, n_real)
        assert list(got.items()) == list(want.items())
    assert any(v is None for v in want.values()) and any(v is not None and v[1] == -1 for v in want.values())


def test_path_rows_from_the_dict_and_from_the_sorted_keys_agree(monkeypatch):
    """RoadmapEdges.ids looks a path's edges up in a dict on small roadmaps and by binary
    search in sorted keys on large ones: the same rows, the same KeyError."""
    from routeplan.planning import search as smod

    rm = build_roadmap(routeplan.load_scenario("scenarios/random_field_20.yaml"))
    arr = smod._Arrays(rm)
    paths = [arr.path(arr.weight, rm.start, rm.goal), arr.path(arr.length, rm.start, rm.goal)]
    e = rm.edges
    assert e._rows is not None  # 20 threats: the dict (built now, before the limit drops)
    monkeypatch.setattr(rmod, "_DICT_EDGES", -1)
    big = rmod.RoadmapEdges(e.uv, e.weight, e.length, e.exposure, e.sites)
    assert big._rows is None
    for nodes in paths + [paths[0][::-1]]:
        assert e.ids(nodes) == big.ids(nodes)
        assert [tuple(e.uv[k]) for k in e.ids(nodes)] == [tuple(sorted(s)) for s in zip(nodes, nodes[1:])]
    for bad in ([rm.start, rm.start], [rm.start, 10**6]):
        with pytest.raises(KeyError):
            e.ids(bad)
        with pytest.raises(KeyError):
            big.ids(bad)
    assert e.ids([rm.start]) == big.ids([rm.start]) == []
