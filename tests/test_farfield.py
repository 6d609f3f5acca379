"""The near/far split (routeplan/core/farfield.py): certified bounds, kernels, planning."""

from __future__ import annotations

import numpy as np
import pytest

from routeplan import Constraints, Scenario, Threat, plan
from routeplan.core import exposure as ex
from routeplan.core import farfield
from routeplan.core.farfield import NearFarField, SourceTree, bounded_segment_exposure
from routeplan.core.field import ThreatField


def _field(n, seed, passive_share=0.25, side=None):
    rng = np.random.default_rng(seed)
    side = side or np.sqrt(n / 0.3125)
    sites = rng.uniform(0, side, (n, 2))
    powers = rng.uniform(0.5, 2.0, n)
    laws = np.where(rng.random(n) < passive_share, 2, 4)
    return sites, powers, laws, side


def _segments(rng, side, m, scale=1.0):
    a = rng.uniform(0, side, (m, 2))
    b = a + rng.normal(0, scale, (m, 2))
    return a, b


@pytest.mark.parametrize("pieces", [1, 8])
@pytest.mark.parametrize("tol", [1e-2, 1e-4, 1e-6])
@pytest.mark.parametrize("price", [0.0, 1.0])
def test_far_part_is_within_its_certified_bound(monkeypatch, tol, price, pieces):
    monkeypatch.setattr(farfield, "MAX_PIECES", pieces)  # quadrature on pieces of long segments too
    sites, powers, laws, side = _field(1500, 3)
    tree = SourceTree(sites, powers, laws, leaf_sites=4)
    rng = np.random.default_rng(11)
    a, b = _segments(rng, side, 400, scale=2.0)
    a[:50], b[:50] = _segments(rng, side, 50, scale=30.0)  # long ones
    value, bound, stats = bounded_segment_exposure(a, b, tree, price, tol)
    exact = ex.segment_exposure(a, b, sites, powers, laws)
    weight = exact + price * np.hypot(*(b - a).T)
    assert np.all(np.abs(value - exact) <= bound + 1e-13 * weight)
    assert np.all(bound <= tol * weight * (1 + 1e-12))
    assert stats["quadrature_pairs"] > 0  # the monopoles are used
    assert stats["closed_pairs"] < 0.4 * len(a) * len(sites)  # most sources by quadrature or monopole
    # the bound is not vacuous: the error it certifies is of its order somewhere
    assert np.max(np.abs(value - exact) / weight) > 1e-3 * tol


def test_bound_tightens_with_the_tolerance_and_zero_is_exact():
    sites, powers, laws, side = _field(1200, 5)
    tree = SourceTree(sites, powers, laws)
    a, b = _segments(np.random.default_rng(2), side, 200)
    exact = ex.segment_exposure(a, b, sites, powers, laws)
    errs = []
    for tol in (1e-3, 1e-5, 1e-7):
        v, bd, _ = bounded_segment_exposure(a, b, tree, 1.0, tol)
        errs.append(np.max(np.abs(v - exact) / (exact + np.hypot(*(b - a).T))))
    assert errs[0] > errs[1] > errs[2]
    v, bd, st = bounded_segment_exposure(a, b, tree, 1.0, 0.0)
    assert np.all(bd == 0)  # only exact monopoles (cells of one site) are taken far
    np.testing.assert_allclose(v, exact, rtol=1e-13)


def test_monopole_error_bound_on_one_cell():
    """The Taylor bound of one cell's monopole against quadrature-free exact sums."""
    rng = np.random.default_rng(7)
    for _ in range(50):
        cell = rng.uniform(0, 1, (12, 2))
        p = rng.uniform(0.5, 2, 12)
        law = int(rng.choice([2, 4]))
        c = (p[:, None] * cell).sum(0) / p.sum()
        m2 = float((p * ((cell - c) ** 2).sum(1)).sum())
        a = rng.uniform(3, 6, 2) * rng.choice([-1, 1], 2)
        b = a + rng.normal(0, 1, 2)
        exact = ex.segment_exposure([a], [b], cell, p, law)[0]
        mono = ex.segment_exposure([a], [b], [c], [p.sum()], law)[0]
        # distance from the segment to the cell's box
        from shapely.geometry import LineString, box

        d = LineString([a, b]).distance(box(*cell.min(0), *cell.max(0)))
        bound = 0.5 * law * (law + 1) * m2 * np.hypot(*(b - a)) / d ** (law + 2)
        assert abs(exact - mono) <= bound


@pytest.mark.parametrize("scale", [1.0, 25.0])  # long segments: quadrature on up to 8 pieces
def test_compiled_source_lists_match_the_numpy_loop(monkeypatch, scale):
    pytest.importorskip("numba")
    monkeypatch.setattr(farfield, "MAX_PIECES", 8)
    sites, powers, laws, side = _field(1500, 9)
    tree = SourceTree(sites, powers, laws)
    a, b = _segments(np.random.default_rng(4), side, 300, scale=scale)
    fld = ThreatField(sites, powers, laws)
    nf = NearFarField(fld, 1.0, 1e-5, tree=tree)
    v1, ga1, gb1 = nf.segment_exposure_grad(a, b)
    monkeypatch.setattr(ex, "_compiled", False)
    nf2 = NearFarField(fld, 1.0, 1e-5, tree=tree)
    v2, ga2, gb2 = nf2.segment_exposure_grad(a, b)
    np.testing.assert_allclose(v1, v2, rtol=1e-12)
    big = np.abs(ga2).max()
    assert np.abs(ga1 - ga2).max() <= 1e-12 * big and np.abs(gb1 - gb2).max() <= 1e-12 * big
    if scale > 1:
        assert nf._cache["inter"].splits.max() > 1


def test_parallel_dense_kernel_equals_the_single_thread_one():
    pytest.importorskip("numba")
    from routeplan.core import kernel_numba as kn

    sites, powers, laws, side = _field(800, 1)
    a, b = _segments(np.random.default_rng(5), side, 400)
    assert len(a) * len(sites) >= kn.PARALLEL_PAIRS
    many = kn.segment_exposure_grad_compiled(a, b, sites, powers, laws, threads=2)
    one = kn.segment_exposure_grad_compiled(a, b, sites, powers, laws, threads=1)
    for x, y in zip(many, one):
        np.testing.assert_array_equal(x, y)


def test_near_far_field_reuses_its_lists_and_follows_the_route():
    sites, powers, laws, side = _field(1500, 2)
    fld = ThreatField(sites, powers, laws)
    nf = NearFarField(fld, 1.0, 1e-6)
    w = np.linspace([1.0, 1.0], [side - 1, side - 2], 65)
    e0, g0 = nf.route_exposure_and_grad(w)
    e_exact, g_exact = fld.route_exposure_and_grad(w)
    assert abs(e0 - e_exact) <= nf.last_bound.sum() + 1e-13 * e_exact
    # the far part is within 1.4e-11 of the value here; its gradient is as close (observed 1e-15)
    np.testing.assert_allclose(g0, g_exact, rtol=0, atol=1e-9 * np.abs(g_exact).max())
    assert abs(nf.route_exposure(w) - e_exact) <= nf.last_bound.sum() + 1e-13 * e_exact
    seg = nf.segment_exposure(w[:-1], w[1:])
    assert np.all(np.abs(seg - fld.segment_exposure(w[:-1], w[1:])) <= nf.last_bound + 1e-13 * seg)
    nudged = w + 1e-3 * np.random.default_rng(0).normal(size=w.shape)
    nf.route_exposure_and_grad(nudged)
    assert nf.rebuilds == 1  # a small step keeps the lists
    moved = w + np.array([0.0, 3.0])
    e1, _ = nf.route_exposure_and_grad(moved)
    assert nf.rebuilds == 2  # a large one chooses them again
    assert abs(e1 - fld.route_exposure(moved)) <= nf.last_bound.sum() + 1e-13 * e1
    assert nf.max_relative_bound <= 1e-6


def _big_scenario(n=2500, seed=0):
    sites, powers, laws, side = _field(n, seed, passive_share=0.0)
    threats = [Threat(f"R{i}", s, p) for i, (s, p) in enumerate(zip(sites, powers))]
    m = 0.1 * side
    return Scenario(threats, start=(-m, -m), goal=(side + m, side + m),
                    bounds=(-2 * m, -2 * m, side + 2 * m, side + 2 * m), constraints=Constraints(length_price=1.0))


def test_plan_with_the_split_matches_the_exact_plan():
    scn = _big_scenario()
    assert farfield.applies(scn.field, 1e-6)
    split = plan(scn, k=2, max_points=129)
    exact = plan(scn, k=2, max_points=129, far_field_tol=0.0)
    info = split.info.roadmap
    assert info.far_field_tol == 1e-6 and 0 < info.far_field_bound <= 1e-6
    assert info.quadrature_pairs > 0 and info.closed_pairs < info.edges * len(scn.threats)
    assert exact.info.roadmap.far_field_tol is None
    assert split.objective == pytest.approx(exact.objective, rel=1e-6)
    # the reported numbers are exact for the returned route
    assert split.exposure == pytest.approx(scn.field.route_exposure(split.waypoints), rel=1e-14)


def test_small_fields_and_non_plain_fields_stay_exact():
    sites, powers, laws, _ = _field(300, 0)
    assert not farfield.applies(ThreatField(sites, powers, laws), 1e-6)
    sites, powers, laws, _ = _field(2500, 0)
    assert farfield.applies(ThreatField(sites, powers, laws), 1e-6)
    assert not farfield.applies(ThreatField(sites, powers, laws), 0.0)
    assert not farfield.applies(ThreatField(sites, powers, laws, offsets=np.full(2500, 0.5)), 1e-6)
    assert not farfield.applies(ThreatField(sites, powers, laws, max_range=np.full(2500, 5.0)), 1e-6)


def test_source_tree_levels_nest_and_hold_every_site_once():
    sites, powers, laws, _ = _field(3000, 8)
    tree = SourceTree(sites, powers, laws)
    assert tree.levels[0].total.size == 1
    assert tree.levels[0].total[0] == pytest.approx(powers.sum(), rel=1e-12)
    for parent, child in zip(tree.levels[:-1], tree.levels[1:]):
        np.testing.assert_allclose(np.add.reduceat(child.total[parent.idx], parent.ptr[:-1]), parent.total, rtol=1e-12)
        assert np.all(child.lo[parent.idx] >= np.repeat(parent.lo, np.diff(parent.ptr), axis=0))
    leaves = tree.levels[-1]
    assert sorted(leaves.idx) == list(range(len(sites)))
    for c in range(leaves.total.size):  # each leaf's box holds its sites; its centre of power is theirs
        own = leaves.idx[leaves.ptr[c]:leaves.ptr[c + 1]]
        assert np.all(sites[own] >= leaves.lo[c]) and np.all(sites[own] <= leaves.hi[c])
        for li, law in enumerate((4, 2)):  # centre of power and ½ k (k + 1) M2, per law
            mine = own[laws[own] == law]
            if mine.size:
                c_ref = (powers[mine, None] * sites[mine]).sum(0) / powers[mine].sum()
                np.testing.assert_allclose(leaves.centre[c, li], c_ref, rtol=1e-12)
                m2 = (powers[mine] * ((sites[mine] - c_ref) ** 2).sum(1)).sum()
                assert leaves.coef[c, li] == pytest.approx(0.5 * law * (law + 1) * m2, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("n", [6, 4, 3, 2])  # every tier of the quadrature, and one more
def test_quadrature_bound_holds_against_the_closed_form(n):
    """The Bernstein-ellipse bound of n-node Gauss-Legendre against the exact integral."""
    from routeplan.core.farfield import _quadrature_numpy, quadrature_bound

    rng = np.random.default_rng(12 + n)
    checked = 0
    for _ in range(400):
        a = rng.uniform(-1, 1, (1, 2))
        b = a + rng.normal(0, 1, (1, 2))
        law = int(rng.choice([2, 4]))
        site = rng.uniform(-6, 6, (1, 2))
        exact = ex.segment_exposure(a, b, site, [1.0], law)[0]
        quad = _quadrature_numpy(a, b, site, np.array([1.0]), np.array([law]), 1, n)[0][0]
        from shapely.geometry import LineString, Point

        d = LineString([a[0], b[0]]).distance(Point(site[0]))
        far = max(np.hypot(*(a[0] - site[0])), np.hypot(*(b[0] - site[0])))
        rel = quadrature_bound(np.array([d]), np.array([far]), np.array([np.hypot(*(b - a)[0])]), law, n)[0]
        if np.isfinite(rel):
            assert abs(quad - exact) <= rel * exact + 1e-15 * exact
            checked += rel < 1e-3
    assert checked > 50  # many cases where the bound is tight enough to be used


def test_quadrature_bound_is_the_theorem_s_formula():
    """(64/15) M rho^(-2(n-1)) / (rho^2 - 1) for n nodes (Thm 19.3's I_m has m + 1 nodes)
    with M = p (2/d)^k on the ellipse of semi-minor axis d/L, over the least contribution
    p L / far^k: pinned for both laws and every node count of the tiers."""
    from routeplan.core.farfield import quadrature_bound

    rng = np.random.default_rng(3)
    d = rng.uniform(0.1, 20, 200)
    far = d + rng.uniform(0, 10, 200)
    length = rng.uniform(0.1, 5, 200)
    for law in (2, 4):
        b = d / length
        rho = b + np.sqrt(b * b + 1)
        for n in (6, 4, 3, 2):
            want = 0.5 * (64 / 15) * (2 / d) ** law * rho ** (-2.0 * (n - 1)) / (rho**2 - 1) * far**law
            np.testing.assert_allclose(quadrature_bound(d, far, length, np.full(200, law), n), want, rtol=1e-12)
    assert quadrature_bound(np.array([0.0]), np.array([1.0]), np.array([1.0]), 4)[0] == np.inf  # on the segment
    assert quadrature_bound(np.array([1.0]), np.array([2.0]), np.array([0.0]), 4)[0] == 0.0  # no length


def test_groups_over_their_budget_retry_with_smaller_shares(monkeypatch):
    """With one share per group every group overflows: the retries (4, 16 shares, then by
    power) must still keep every value within its bound and the bound within tol."""
    monkeypatch.setattr(farfield, "SHARES", 1)
    sites, powers, laws, side = _field(1500, 6)
    tree = SourceTree(sites, powers, laws)
    a, b = _segments(np.random.default_rng(8), side, 300)
    exact = ex.segment_exposure(a, b, sites, powers, laws)
    weight = exact + np.hypot(*(b - a).T)
    value, bound, _ = bounded_segment_exposure(a, b, tree, 1.0, 1e-4)
    assert np.all(np.abs(value - exact) <= bound + 1e-13 * weight)
    assert np.all(bound <= 1e-4 * weight * (1 + 1e-12))


def test_no_segments_no_work():
    sites, powers, laws, _ = _field(500, 1)
    value, bound, stats = bounded_segment_exposure(np.zeros((0, 2)), np.zeros((0, 2)), SourceTree(sites, powers, laws),
                                                   1.0)
    assert value.shape == bound.shape == (0,) and stats == {"closed_pairs": 0, "quadrature_pairs": 0}


@pytest.mark.parametrize("pieces", [1, 3])
def test_numpy_quadrature_gradients_match_the_closed_form_for_distant_sources(pieces):
    from routeplan.core.exposure import segment_exposure_grad_arrays
    from routeplan.core.farfield import _quadrature_numpy

    rng = np.random.default_rng(8)
    a = rng.uniform(-1, 1, (20, 2))
    b = a + rng.uniform(-0.5, 0.5, (20, 2))
    sources = rng.uniform(-1, 1, (30, 2)) * 3 + np.array([[9.0, 7.0]])  # 6-15 segment lengths away
    powers = rng.uniform(0.5, 2.0, 30)
    laws = np.where(np.arange(30) % 2 == 0, 4, 2)
    qv, qa, qb = _quadrature_numpy(a, b, sources, powers, laws, pieces)
    v, ga, gb = segment_exposure_grad_arrays(a, b, sources, powers, laws)
    np.testing.assert_allclose(qv, v, rtol=1e-14)  # measured 7e-16
    scale = np.abs(ga).max()
    np.testing.assert_allclose(qa, ga, rtol=0, atol=1e-13 * scale)  # measured 6.6e-15
    np.testing.assert_allclose(qb, gb, rtol=0, atol=1e-13 * scale)


def test_lists_are_chosen_again_when_a_weight_falls_below_their_floor():
    """A segment that moves away from a site, inside its box and no longer, loses most of
    its weight: the lists were certified only above half the weight they were chosen
    for, so they are chosen again (and the bound holds throughout)."""
    rng = np.random.default_rng(3)
    sites, powers = rng.uniform(0, 60.0, (1500, 2)), rng.uniform(0.5, 2.0, 1500)
    fld = ThreatField(sites, powers, np.full(1500, 4))
    nf = NearFarField(fld, 0.0, 1e-6)
    s0 = sites[0]
    values = []
    for dy in (0.01, 0.02, 0.03):
        a, b = np.array([s0 + [-0.05, dy]]), np.array([s0 + [0.05, dy]])
        values.append(nf.segment_exposure(a, b)[0])
        lo, hi = nf._cache["lo"][0], nf._cache["hi"][0]
        assert np.all((a >= lo) & (b <= hi))  # still inside the box the lists were chosen for
        assert abs(values[-1] - fld.segment_exposure(a, b)[0]) <= nf.last_bound[0] + 1e-13 * values[-1]
    assert values[1] < 0.5 * values[0] and values[2] < 0.5 * values[1]
    assert nf.rebuilds == 3  # each fall below half the weight: chosen again
    a, b = np.array([s0 + [-0.05, 0.0305]]), np.array([s0 + [0.05, 0.0305]])
    nf.segment_exposure(a, b)
    assert nf.rebuilds == 3  # a small fall keeps them


def test_each_source_takes_the_fewest_nodes_its_bound_allows():
    """The tiers of the table: every quadrature source's bound at its own rule is within
    the quadrature's half of the tolerance, and one node count fewer would not be."""
    from routeplan.core.farfield import TIERS, quadrature_bound

    rng = np.random.default_rng(21)
    tree = farfield.SourceTree(rng.uniform(0, 60, (3000, 2)), rng.uniform(0.5, 2, 3000), rng.choice([2, 4], 3000))
    a = rng.uniform(0, 60, (300, 2))
    b = a + rng.normal(0, 1.0, (300, 2))
    lo, hi = np.minimum(a, b), np.maximum(a, b)  # one segment per group
    lmax = np.hypot(*(b - a).T)
    tol = 1e-6
    inter = tree.interactions(lo, hi, np.ones(len(a)), tol, lmax)
    seen = {n: 0 for n in TIERS}
    for n, start, end in inter.tier_ranges():
        i = TIERS.index(n)
        for g in range(len(a)):
            xy, k = inter.sources[start[g]:end[g]], inter.laws[start[g]:end[g]]
            if len(xy) == 0:
                continue
            gap = np.maximum(0.0, np.maximum(lo[g] - xy, xy - hi[g]))
            reach = np.maximum(np.abs(xy - lo[g]), np.abs(xy - hi[g]))
            args = (np.hypot(*gap.T), np.hypot(*reach.T), np.full(len(xy), lmax[g]), k)
            assert np.all(quadrature_bound(*args, n) <= 0.5 * tol)
            if i + 1 < len(TIERS):
                assert np.all(quadrature_bound(*args, TIERS[i + 1]) > 0.5 * tol)
            seen[n] += len(xy)
    assert all(seen.values()), seen  # every tier in use on this field


def test_the_numpy_loop_matches_the_compiled_lists_along_a_route(monkeypatch):
    """Along a route the groups of consecutive segments have lists of their own (random
    segments all over the field share nearly one list): the numpy loop must give each
    segment its own group's lists, as the compiled kernels do."""
    pytest.importorskip("numba")
    sites, powers, laws, side = _field(3000, 21)
    rng = np.random.default_rng(8)
    route = np.cumsum(np.vstack([[0.05 * side, 0.05 * side], rng.uniform(0.0, 0.3, (400, 2))]), axis=0)
    a, b = route[:-1], route[1:]
    fld = ThreatField(sites, powers, laws)
    nf = NearFarField(fld, 1.0, 1e-6, tree=SourceTree(sites, powers, laws))
    v1, ga1, gb1 = nf.segment_exposure_grad(a, b)
    inter = nf._cache["inter"]
    assert len(set(np.diff(inter.ptr).tolist())) > 1  # the groups' lists differ
    monkeypatch.setattr(ex, "_compiled", False)
    nf2 = NearFarField(fld, 1.0, 1e-6, tree=SourceTree(sites, powers, laws))
    v2, ga2, gb2 = nf2.segment_exposure_grad(a, b)
    np.testing.assert_allclose(v1, v2, rtol=1e-12)
    big = np.abs(ga2).max()
    assert np.abs(ga1 - ga2).max() <= 1e-12 * big and np.abs(gb1 - gb2).max() <= 1e-12 * big


def test_the_reported_pairs_are_the_pairs_the_kernels_evaluated(monkeypatch):
    """``closed_pairs`` and ``quadrature_pairs`` (a plan's far-field info) count what the
    compiled kernels were given: list lengths per segment, quadrature times its pieces."""
    pytest.importorskip("numba")
    from routeplan.core import kernel_numba as kn

    monkeypatch.setattr(farfield, "MAX_PIECES", 8)
    sites, powers, laws, side = _field(1500, 4)
    a, b = _segments(np.random.default_rng(6), side, 300, scale=20.0)
    seen = {"closed": 0, "quad": 0}
    lists, quad = kn.segment_exposure_lists_compiled, kn.segment_quadrature_lists_compiled

    def count_lists(a, b, group, starts, ends, *args, **kw):
        seen["closed"] += int((ends[group] - starts[group]).sum())
        return lists(a, b, group, starts, ends, *args, **kw)

    def count_quad(a, b, group, starts, ends, splits, *args, **kw):
        seen["quad"] += int(((ends[group] - starts[group]) * splits[group]).sum())
        return quad(a, b, group, starts, ends, splits, *args, **kw)

    monkeypatch.setattr(kn, "segment_exposure_lists_compiled", count_lists)
    monkeypatch.setattr(kn, "segment_quadrature_lists_compiled", count_quad)
    _, _, stats = bounded_segment_exposure(a, b, SourceTree(sites, powers, laws), 1.0, 1e-5)
    assert seen["quad"] > seen["closed"] > 0
    assert stats == {"closed_pairs": seen["closed"], "quadrature_pairs": seen["quad"]}


def test_the_coarse_resolution_resolves_the_spacing_where_the_split_applies(monkeypatch):
    """Doubled (2n − 1) until the segments are at most two site spacings long, up to a
    quarter of max_points, where the refiner takes the split; coarse_points elsewhere."""
    from routeplan.planning import refine
    from routeplan.planning.pipeline import coarse_resolution

    scn = _big_scenario()
    line = lambda length: np.array([[0.0, 0.0], [length, 0.0]])  # noqa: E731
    assert coarse_resolution(line(2 * 100.0), scn, 33, 513, 1e-6, 1.0) == 33  # 2500 sites: linearised
    monkeypatch.setattr(refine, "REFINER_SPLIT_SITES", 2000)
    line = lambda length: np.array([[0.0, 0.0], [length, 0.0]])  # noqa: E731
    assert coarse_resolution(line(2 * 20.0), scn, 33, 513, 1e-6, 1.0) == 33  # needs 20 segments
    assert coarse_resolution(line(2 * 40.0), scn, 33, 513, 1e-6, 1.0) == 65
    assert coarse_resolution(line(2 * 64.0), scn, 33, 513, 1e-6, 1.0) == 65  # 64 segments: enough
    assert coarse_resolution(line(2 * 100.0), scn, 33, 513, 1e-6, 1.0) == 129
    assert coarse_resolution(line(2 * 1e4), scn, 33, 513, 1e-6, 1.0) == 129  # a quarter of 513
    assert coarse_resolution(line(2 * 1e4), scn, 33, 257, 1e-6, 1.0) == 65
    assert coarse_resolution(line(2 * 1e4), scn, 129, 257, 1e-6, 1.0) == 129  # never below coarse_points
    assert coarse_resolution(line(2 * 1e4), scn, 33, 513, 0.0, 1.0) == 33  # exact everywhere
    small = Scenario([Threat("R", (0.0, 1.0))], start=(0, 0), goal=(1e4, 0))
    assert coarse_resolution(line(2 * 1e4), small, 33, 513, 1e-6, 1.0) == 33


def test_the_coarse_stage_steps_with_its_own_bound_and_ranks_with_far_field_tol(monkeypatch):
    """The coarse stage's Newton steps take coarse_far_field_tol and its objective keeps
    far_field_tol (each coarse record's objective is its route's exact one within it);
    the planned objective does not depend on the coarse bound."""
    from routeplan.core.polyline import polyline_length
    from routeplan.planning import refine

    monkeypatch.setattr(refine, "REFINER_SPLIT_SITES", 2000)
    scn = _big_scenario()
    made = []
    real = farfield.NearFarField

    def spy(field, price, tol, **kw):
        made.append(tol)
        return real(field, price, tol, **kw)

    monkeypatch.setattr(farfield, "NearFarField", spy)
    res = plan(scn, k=3, max_points=129, coarse_far_field_tol=1e-3, keep_details=True)
    assert 1e-3 in made and 1e-6 in made
    kept = [r for r in res.details.candidates if r.coarse is not None and r.coarse.stages]
    assert kept
    for r in kept:
        w = r.coarse.waypoints
        exact = scn.field.route_exposure(w) + scn.length_price * polyline_length(w)
        assert r.coarse.objective == pytest.approx(exact, rel=1e-6)
    made.clear()
    same = plan(scn, k=3, max_points=129, coarse_far_field_tol=0.0)
    assert 1e-3 not in made
    assert res.objective == pytest.approx(same.objective, rel=1e-6)


def test_below_its_threshold_the_refiner_linearises_instead_of_splitting(monkeypatch):
    """On 2500 threats the roadmap takes the split and the refiner does not: no
    NearFarField is built after the roadmap, every coarse record's objective is its
    route's exact one, and the plan equals the one refined with the split (2500 sites
    let through by the threshold) within the bound."""
    from routeplan.core.polyline import polyline_length
    from routeplan.planning import refine

    scn = _big_scenario()
    assert farfield.applies(scn.field, 1e-6) and not refine.refiner_splits(scn.field, 1e-6)
    made = []
    real = farfield.NearFarField

    def spy(*args, **kw):
        made.append(1)
        return real(*args, **kw)

    monkeypatch.setattr(farfield, "NearFarField", spy)
    res = plan(scn, k=2, max_points=129, keep_details=True)
    assert not made and res.info.roadmap.far_field_tol == 1e-6
    for r in res.details.candidates:
        if r.coarse is not None and r.coarse.stages:
            w = r.coarse.waypoints
            exact = scn.field.route_exposure(w) + scn.length_price * polyline_length(w)
            assert r.coarse.objective == pytest.approx(exact, rel=1e-13)
    monkeypatch.setattr(refine, "REFINER_SPLIT_SITES", 2000)
    split = plan(scn, k=2, max_points=129)
    assert made
    assert split.objective == pytest.approx(res.objective, rel=1e-6)


def test_with_the_split_the_coarse_stage_takes_the_roadmap_s_costs_of_its_seed(monkeypatch):
    """Where the refiner takes the split, a roadmap candidate's coarse stage starts from
    the roadmap's certified costs of its route (its edges' bounded weights summed) instead
    of costing the route again (at 10⁵ threats that built source lists for a route of a
    thousand segments, once per candidate). Those costs are within the bound of the
    route's exact ones; the plan is the same, bit for bit, as when each run costs its
    seed itself."""
    from routeplan.core.polyline import polyline_length
    from routeplan.planning import pipeline, refine

    monkeypatch.setattr(refine, "REFINER_SPLIT_SITES", 2000)
    scn = _big_scenario()
    costed = []
    real = refine._exact

    def spy(w, threats, price):
        costed.append(np.array(w, float))
        return real(w, threats, price)

    monkeypatch.setattr(refine, "_exact", spy)
    res = plan(scn, k=3, max_points=129, keep_details=True)
    seeds = [r.candidate for r in res.details.candidates if r.coarse is not None and r.candidate.nodes]
    assert seeds
    for c in seeds:
        assert not any(len(w) == len(c.waypoints) and np.array_equal(w, c.waypoints) for w in costed)
        exact = scn.field.route_exposure(c.waypoints) + scn.length_price * polyline_length(c.waypoints)
        assert c.objective == pytest.approx(exact, rel=1e-6)  # the certified bound
    monkeypatch.setattr(pipeline, "_seed_costs", lambda c, scenario, exact: None)
    again = plan(scn, k=3, max_points=129)
    assert again.objective == res.objective and np.array_equal(again.waypoints, res.waypoints)
