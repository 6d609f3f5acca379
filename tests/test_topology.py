"""Topology signatures, passages and the Sec. 6.3 criterion against independent references.

Winding numbers are checked against the summed turning angle (atan2), crossings against
shapely, passages against the roadmap's edges, and the criterion on each passage against
the two-radar closed forms called directly.
"""

import math

import numpy as np
import pytest
from shapely.geometry import LineString

from routeplan import Scenario, Threat, load_scenario
from routeplan.core.analytic import two_radar
from routeplan.planning.pipeline import candidates
from routeplan.planning.roadmap import build_roadmap
from routeplan.planning.topology import (
    Passage,
    crosses_segment,
    evaluate_passages,
    passages,
    topology_signature,
    winding_numbers,
)


def _winding_by_angles(loop, p):
    """Σ of the signed angles subtended by the loop's edges at ``p``, over 2π."""
    v = np.asarray(loop, float) - p
    ang = np.arctan2(v[:, 1], v[:, 0])
    d = np.diff(ang)
    d = (d + np.pi) % (2 * np.pi) - np.pi
    return int(round(d.sum() / (2 * np.pi)))


def _random_loop(rng, n):
    pts = rng.normal(size=(n, 2)) * rng.uniform(0.3, 3.0)
    return np.vstack([pts, pts[:1]])


@pytest.fixture(params=["dense", "sorted"])
def winding_path(request, monkeypatch):
    """Both ways ``winding_numbers`` counts crossings: every edge against every point
    (few pairs), and each edge against the points in its height span (many)."""
    from routeplan.planning import topology

    monkeypatch.setattr(topology, "_DENSE_PAIRS", 1 << 30 if request.param == "dense" else -1)
    return request.param


@pytest.mark.parametrize("seed", range(6))
def test_winding_numbers_agree_with_the_turning_angle(seed, winding_path):
    rng = np.random.default_rng(seed)
    loop = _random_loop(rng, int(rng.integers(3, 12)))
    loop = np.vstack([loop, loop[1:]])  # go round twice: windings of 2 and -2 appear
    pts = rng.uniform(-4, 4, size=(400, 2))
    got = winding_numbers(loop, pts)
    want = np.array([_winding_by_angles(loop, p) for p in pts])
    assert np.array_equal(got, want)
    assert np.abs(want).max() >= 2 or not want.any()


def test_winding_of_squares_in_both_directions_and_degenerate_loops(winding_path):
    ccw = np.array([[0, 0], [2, 0], [2, 2], [0, 2], [0, 0]], float)
    pts = np.array([[1, 1], [3, 1], [1, 3], [-1, -1], [1.0, 0.5]])
    assert winding_numbers(ccw, pts).tolist() == [1, 0, 0, 0, 1]
    assert winding_numbers(ccw[::-1], pts).tolist() == [-1, 0, 0, 0, -1]
    assert winding_numbers(np.array([[0, 0], [1, 1]], float), pts).tolist() == [0] * 5  # no area
    assert winding_numbers(ccw, np.empty((0, 2))).shape == (0,)


def test_winding_counts_a_vertex_at_the_points_height_once(winding_path):
    diamond = np.array([[0, 0], [2, 1], [0, 2], [-2, 1], [0, 0]], float)  # vertices at y = 1 beside the point
    pts = np.array([[0.0, 1.0], [-1.0, 1.0], [1.9, 1.0], [3.0, 1.0], [-3.0, 1.0], [0.0, 0.0], [0.0, 2.0]])
    want = [_winding_by_angles(diamond, p) for p in pts[:5]]
    assert winding_numbers(diamond, pts[:5]).tolist() == want == [1, 1, 1, 0, 0]
    assert winding_numbers(diamond[::-1], pts[:5]).tolist() == [-1, -1, -1, 0, 0]
    flat = np.array([[0, 0], [2, 0], [2, 2], [0, 2], [0, 0]], float)  # horizontal edges at the point's height
    assert winding_numbers(flat, np.array([[1.0, 1.0], [3.0, 0.0], [-1.0, 2.0]])).tolist() == [1, 0, 0]


def test_a_polyline_along_the_segment_does_not_cross_it():
    p, q = np.array([0.0, -0.5]), np.array([0.0, 0.5])
    assert not crosses_segment(np.array([[0.0, -0.2], [0.0, 0.3]]), p, q)  # collinear, inside
    assert not crosses_segment(np.array([[0.0, -0.2], [0.0, 0.3], [0.0, 0.9]]), p, q)
    assert crosses_segment(np.array([[-1.0, 0.0], [0.0, 0.0], [1.0, 0.1]]), p, q)  # through a vertex on it


def test_signature_sign_and_order():
    sites = np.array([[0.5, 0.2], [2.5, -0.2], [9.0, 9.0]])
    above = [[0, 0], [0.5, 1], [1.5, 0], [2.5, -1], [3, 0]]  # over site 0, under site 1
    assert topology_signature(above, sites) == ((0, -1), (1, 1))
    reverse = topology_signature(above[::-1], sites)
    assert reverse == ((0, 1), (1, -1))  # reversed route: every winding changes sign
    assert topology_signature(above, np.empty((0, 2))) == ()


@pytest.mark.parametrize("seed", range(4))
def test_crossing_of_the_segment_between_two_sites_agrees_with_shapely(seed):
    rng = np.random.default_rng(100 + seed)
    p, q = np.array([0.0, -0.5]), np.array([0.0, 0.5])
    hits = 0
    for _ in range(300):  # random polylines: touching cases have probability zero
        poly = rng.uniform(-1.5, 1.5, size=(int(rng.integers(2, 6)), 2))
        want = LineString(poly).intersects(LineString([p, q]))
        assert crosses_segment(poly, p, q) == want, poly
        hits += want
    assert 30 < hits < 270
    # touching the segment's ends is no crossing of the open segment
    assert not crosses_segment(np.array([[-1.0, 0.5], [0.0, 0.5], [1.0, 0.9]]), p, q)


def test_passages_follow_the_roadmap_edges_between_one_pair():
    scn = load_scenario("scenarios/random_field_20.yaml")
    rm = build_roadmap(scn)
    for c in candidates(rm, scn, 8, "astar"):
        found = passages(rm, c.nodes)
        pairs = [rm.graph.edges[u, v].get("sites") for u, v in zip(c.nodes, c.nodes[1:])]
        pairs = [p if p is not None and p[1] >= 0 else None for p in pairs]
        runs = [p for k, p in enumerate(pairs) if p is not None and (k == 0 or pairs[k - 1] != p)]
        assert [(ps.i, ps.j) for ps in found] == [tuple(p) for p in runs]
        for ps in found:
            assert np.array_equal(ps.entry, ps.points[0]) and np.array_equal(ps.exit, ps.points[-1])
            assert ps.ratio is None and ps.decision is None and not ps.between


def _pair_scenario(powers):
    return Scenario([Threat("N", (0.0, 0.5), powers[0]), Threat("S", (0.0, -0.5), powers[1])],
                    start=(-2.0, 0.0), goal=(2.0, 0.0))


@pytest.mark.parametrize("xa,xb", [(-0.2, 0.3), (-0.6, 0.6), (-1.2, 0.2)])
def test_criterion_of_an_equal_pair_is_lemma_6_3_1(xa, xb):
    # a pair in general position (half-distance a = 0.7, midpoint off the origin, tilted)
    p, q = np.array([0.3, 0.9]), np.array([0.9, -0.3])
    a = 0.5 * float(np.hypot(*(q - p)))
    mid = 0.5 * (p + q)
    along = np.array([(q - p)[1], -(q - p)[0]]) / (2 * a)  # the unit bisector direction
    scn = Scenario([Threat("N", p), Threat("S", q)], start=mid - 3 * along, goal=mid + 3 * along)
    pts = mid + np.outer([xa, 0.5 * (xa + xb), xb], along)
    ps = Passage(0, 1, pts[0], pts[-1], False, points=pts)
    (out,) = evaluate_passages([ps], scn)
    want = two_radar.decision_ratio(math.atan(abs(xa) / a), math.atan(abs(xb) / a))
    assert out.between and out.ratio == pytest.approx(float(want), rel=1e-13)
    assert out.decision == ("between" if want < 1 else "around")
    assert ps.ratio is None and not ps.between  # the input is not changed


@pytest.mark.parametrize("half", [0.5, 0.15])
def test_criterion_of_an_unequal_pair_uses_the_apollonius_circle(half):
    scn = Scenario([Threat("N", (0.0, half), 4.0), Threat("S", (0.0, -half), 1.0)], (-2.0, 0.0), (2.0, 0.0))
    circ = two_radar.apollonius_circle(np.array([0.0, half]), np.array([0.0, -half]), 4.0, 1.0)
    a, b = circ.point(circ.between_angle - 0.3), circ.point(circ.between_angle + 0.2)
    pts = np.array([a * 1.02 + 0.0, 0.5 * (a + b), b * 0.98])  # near, not on, the circle
    ps = Passage(0, 1, pts[0], pts[-1], False, points=pts)
    (out,) = evaluate_passages([ps], scn)

    def onto(x):
        v = x - circ.center
        return circ.center + circ.radius * v / np.hypot(*v)

    want = two_radar.apollonius_decision(np.array([0.0, half]), np.array([0.0, -half]), 4.0, onto(pts[0]),
                                         onto(pts[-1]), 1.0, tol=1e-9).ratio
    assert out.between and out.ratio == pytest.approx(float(want), rel=1e-12)


def test_no_criterion_off_the_segment_or_for_mixed_kinds():
    scn = _pair_scenario((1.0, 1.0))
    off = np.array([[1.0, 0.1], [1.5, 0.0], [2.0, -0.1]])  # beside the pair, not between
    (out,) = evaluate_passages([Passage(0, 1, off[0], off[-1], False, points=off)], scn)
    assert not out.between and out.ratio is None and out.decision is None
    mixed = Scenario([Threat("N", (0.0, 0.5)), Threat("S", (0.0, -0.5), kind="passive")], (-2.0, 0.0), (2.0, 0.0))
    on = np.array([[-0.2, 0.0], [0.3, 0.0]])
    (out,) = evaluate_passages([Passage(0, 1, on[0], on[-1], False, points=on)], mixed)
    assert out.between and out.ratio is None  # the criterion is for two radars


def test_passages_are_frozen():
    import dataclasses

    ps = Passage(0, 1, np.zeros(2), np.ones(2), False, points=np.array([[0.0, 0.0], [1.0, 1.0]]))
    with pytest.raises(dataclasses.FrozenInstanceError):
        ps.ratio = 2.0


@pytest.mark.parametrize("which", [0, 1])
def test_no_criterion_when_one_site_is_off_the_plane_or_range_limited(which):
    """The criterion is the seed's for two radars in the route's plane at unlimited
    range: a pair where either one is raised, blind at short range or range-limited is
    never pruned (ratio None), though its crossing is still reported."""
    on = np.array([[-0.2, 0.0], [0.3, 0.0]])
    for extra in ({"elevation": 0.3}, {"min_range": 0.1}, {"max_range": 5.0}):
        threats = [Threat("N", (0.0, 0.5)), Threat("S", (0.0, -0.5))]
        threats[which] = Threat(threats[which].id, threats[which].position, **extra)
        scn = Scenario(threats, (-2.0, 0.0), (2.0, 0.0))
        (out,) = evaluate_passages([Passage(0, 1, on[0], on[-1], False, points=on)], scn)
        assert out.between and out.ratio is None and out.decision is None
    plain = Scenario([Threat("N", (0.0, 0.5)), Threat("S", (0.0, -0.5))], (-2.0, 0.0), (2.0, 0.0))
    (out,) = evaluate_passages([Passage(0, 1, on[0], on[-1], False, points=on)], plain)
    assert out.ratio is not None


def test_short_polylines_cross_as_the_array_test_says(monkeypatch):
    """crosses_segment tests short polylines edge by edge in plain floats: the same answer
    as the array form on random and degenerate (lattice: collinear, through vertices) cases."""
    from routeplan.planning import topology as tmod

    rng = np.random.default_rng(11)
    cases = []
    for trial in range(3000):
        k = int(rng.integers(2, tmod._SHORT + 1))
        poly = rng.normal(0, 1, (k, 2)) if trial % 3 == 0 else rng.integers(-3, 4, (k, 2)) * 0.5
        cases.append((np.asarray(poly, float), rng.integers(-3, 4, 2) * 0.5, rng.integers(-3, 4, 2) * 0.5))
    short = [crosses_segment(poly, p, q) for poly, p, q in cases]
    monkeypatch.setattr(tmod, "_SHORT", 0)  # every polyline through the arrays
    assert short == [crosses_segment(poly, p, q) for poly, p, q in cases]
    assert 0.1 < np.mean(short) < 0.9  # both answers well represented


@pytest.mark.parametrize("seed", range(4))
def test_compiled_winding_numbers_are_the_arrays_counts(monkeypatch, seed):
    """With the [fast] extra winding_numbers runs compiled; the counts are those of the
    dense and the height-sorted array forms, on random loops and on lattice ones (edges
    through points, horizontal edges, points on vertices)."""
    from routeplan.core.exposure import compiled_kernel_available
    from routeplan.planning import topology as tmod

    if not compiled_kernel_available():
        pytest.skip("the compiled winding numbers need the [fast] extra (numba)")
    rng = np.random.default_rng(seed)
    for trial in range(60):
        k = int(rng.integers(3, 200))
        loop = rng.normal(0, 3, (k, 2)) if trial % 2 else rng.integers(-5, 6, (k, 2)).astype(float)
        loop = np.vstack([loop, loop[:1]])
        pts = rng.normal(0, 3, (300, 2)) if trial % 3 else rng.integers(-5, 6, (300, 2)).astype(float)
        got = tmod.winding_numbers(loop, pts)
        monkeypatch.setattr(tmod, "_COMPILED_PAIRS", -1)
        dense = tmod.winding_numbers(loop, pts)
        monkeypatch.setattr(tmod, "_DENSE_PAIRS", -1)
        sparse = tmod.winding_numbers(loop, pts)
        monkeypatch.undo()
        np.testing.assert_array_equal(got, dense)
        np.testing.assert_array_equal(got, sparse)
