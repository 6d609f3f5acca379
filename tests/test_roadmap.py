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
