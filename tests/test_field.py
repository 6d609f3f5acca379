"""The threat field's kernels: the route at a height above each site, and range-limited
threats, against 40-digit quadrature (values) and central differences (gradients)."""

import math

import numpy as np
import pytest

from routeplan.core.arc_exposure import arcs_exposure
from routeplan.core.exposure import segment_exposure
from routeplan.core.field import ThreatField
from routeplan.errors import InputError

from .conftest import reference_field_exposure


def _random_field(rng, n, ranges=True):
    sites = rng.normal(size=(n, 2))
    powers = rng.uniform(0.5, 2.0, n)
    laws = rng.choice([4, 2], n)
    dz = rng.uniform(0.0, 0.6, n) * (rng.random(n) < 0.8)
    lo = np.where(ranges & (rng.random(n) < 0.4), rng.uniform(0.0, 0.7, n), 0.0)
    hi = np.where(ranges & (rng.random(n) < 0.7), lo + rng.uniform(0.3, 2.0, n), np.inf)
    return ThreatField(sites, powers, laws, dz, lo, hi)


def _worst_relative(field, a, b):
    got = field.segment_exposure(a, b, per_site=True)
    worst = 0.0
    for i in range(len(a)):
        for j in range(len(field)):
            ref = float(field.powers[j] * reference_field_exposure(
                a[i], b[i], field.sites[j], field.laws[j], field.offsets[j], field.min_range[j],
                field.max_range[j]))
            err = abs(got[i, j] - ref) / ref if ref > 0 else abs(got[i, j])
            worst = max(worst, err)
    return worst


def test_generic_segments_match_quadrature_with_heights_and_ranges():
    rng = np.random.default_rng(11)
    field = _random_field(rng, 8)
    a, b = 1.3 * rng.normal(size=(25, 2)), 1.3 * rng.normal(size=(25, 2))
    assert _worst_relative(field, a, b) < 1e-12


@pytest.mark.parametrize("case", ["tangent_ring", "end_on_ring", "tiny_height", "over_site", "collinear",
                                  "inner_ring_tangent", "long_segment"])
def test_near_degenerate_segments_match_quadrature(case):
    p, r = np.array([[0.3, -0.2]]), 1.5
    a, b, dz, lo, hi = None, None, 0.2, 0.0, r
    planar_r = math.sqrt(r * r - dz * dz)
    if case == "tangent_ring":
        # passes (1 - 1e-6) of the ring's planar radius from the site: a chord of 1e-3 of
        # the radius. The value's condition number is about r / (2 (r - d)), so the
        # rounding of d (1e-16 r) alone costs 5e-11 here; at a gap of 1e-9 it would be 5e-8
        # for any method working from the doubles.
        gap = 1 - 1e-6
        a, b = np.array([[-3.0, planar_r * gap - 0.2]]), np.array([[3.0, planar_r * gap - 0.2]])
        a[0, 0] += 0.3
        b[0, 0] += 0.3
    elif case == "end_on_ring":
        a = p + [[planar_r, 0.0]]
        b = p + [[-0.5, 0.4]]
    elif case == "tiny_height":
        dz, a, b = 1e-6, p + [[-1.0, 1e-5]], p + [[1.0, 1e-5]]
    elif case == "over_site":  # straight over the site at height dz
        a, b = p + [[-1.0, 0.0]], p + [[1.2, 0.0]]
    elif case == "collinear":  # pointing at the site, stopping short of it
        a, b = p + [[-1.4, 0.0]], p + [[-1e-3, 0.0]]
        dz = 0.0
        lo = 1e-4
    elif case == "inner_ring_tangent":
        lo = 0.5
        inner = math.sqrt(lo * lo - dz * dz)
        a, b = p + [[-1.0, inner * (1 - 1e-9)]], p + [[1.0, inner * (1 - 1e-9)]]
    elif case == "long_segment":
        a, b = p + [[-1e4, 0.7]], p + [[1e4, 0.7]]
        hi = 2.0
    for law in (4, 2):
        field = ThreatField(p, [1.0], [law], [dz], [lo], [hi])
        assert _worst_relative(field, a, b) < 1e-9, (case, law)


def test_gradients_match_central_differences():
    rng = np.random.default_rng(12)
    field = _random_field(rng, 7)
    a, b = 1.2 * rng.normal(size=(40, 2)), 1.2 * rng.normal(size=(40, 2))
    val, ga, gb = field.segment_exposure_grad(a, b)
    assert np.allclose(val, field.segment_exposure(a, b), rtol=1e-14, atol=0)
    h = 1e-6
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        for end, g in ((0, ga), (1, gb)):
            plus = field.segment_exposure(a + (e if end == 0 else 0), b + (e if end == 1 else 0))
            minus = field.segment_exposure(a - (e if end == 0 else 0), b - (e if end == 1 else 0))
            num = (plus - minus) / (2 * h)
            scale = np.abs(g).max(axis=1) + 1e-300
            rel = np.abs(num - g[:, k]) / scale
            assert rel.max() < 1e-6, (k, end, rel.max())


def test_plain_limits_are_the_seed_kernel():
    """Height 0, max_range inf and min_range 0 are exactly the planar kernel; a huge range
    and a vanishing height converge to it."""
    rng = np.random.default_rng(13)
    sites, powers, laws = rng.normal(size=(6, 2)), rng.uniform(0.5, 2, 6), rng.choice([4, 2], 6)
    a, b = rng.normal(size=(20, 2)), rng.normal(size=(20, 2))
    plain = segment_exposure(a, b, sites, powers, laws, per_site=True)
    same = ThreatField(sites, powers, laws, np.zeros(6), np.zeros(6), np.full(6, np.inf))
    assert same.plain
    assert np.array_equal(same.segment_exposure(a, b, per_site=True), plain)
    far = ThreatField(sites, powers, laws, None, None, np.full(6, 1e6))
    assert np.allclose(far.segment_exposure(a, b, per_site=True), plain, rtol=1e-13, atol=0)
    low = ThreatField(sites, powers, laws, np.full(6, 1e-9))
    assert np.allclose(low.segment_exposure(a, b, per_site=True), plain, rtol=1e-8, atol=0)


def test_splitting_a_segment_anywhere_keeps_its_exposure():
    """Additivity across the range circles: the pieces' sum is the whole."""
    rng = np.random.default_rng(14)
    field = _random_field(rng, 6)
    a, b = 1.2 * rng.normal(size=(30, 2)), 1.2 * rng.normal(size=(30, 2))
    s = rng.uniform(0.05, 0.95, 30)[:, None]
    m = a + s * (b - a)
    whole = field.segment_exposure(a, b)
    parts = field.segment_exposure(a, m) + field.segment_exposure(m, b)
    assert np.allclose(parts, whole, rtol=1e-12, atol=1e-300)


def test_height_makes_a_pass_over_a_site_finite_and_the_closed_form_of_one_radar():
    """Straight over a radar at height h from -∞ to ∞: ∫ dt/(t²+h²)² = π/(2h³)."""
    h = 0.25
    field = ThreatField([[0.0, 0.0]], [1.0], [4], [h])
    got = field.segment_exposure([[-1e5, 0.0]], [[1e5, 0.0]])[0]
    assert got == pytest.approx(math.pi / (2 * h**3), rel=1e-14)
    passive = ThreatField([[0.0, 0.0]], [1.0], [2], [h]).segment_exposure([[-1e8, 0.0]], [[1e8, 0.0]])[0]
    assert passive == pytest.approx(math.pi / h, rel=1e-7)  # the tails beyond 1e8 miss 2/(1e8 h) ≈ 2e-8 of it


def test_a_radar_with_a_range_sees_only_its_chord():
    """A segment through the range disc of radius R at planar distance d, height 0:
    exposure = ∫_{-w}^{w} dt/(t²+d²)², w = √(R²−d²)."""
    d, R = 0.3, 1.0
    field = ThreatField([[0.0, 0.0]], [1.0], [4], None, None, [R])
    w = math.sqrt(R * R - d * d)
    exact = (w / (d * d * (w * w + d * d)) + math.atan(w / d) / d**3)  # 2 × ∫_0^w
    got = field.segment_exposure([[-5.0, d]], [[7.0, d]])[0]
    assert got == pytest.approx(exact, rel=1e-14)
    assert field.segment_exposure([[-5.0, 1.01]], [[7.0, 1.01]])[0] == 0.0


def test_arcs_at_a_height_and_cut_to_a_range_match_quadrature():
    import mpmath as mp

    rng = np.random.default_rng(15)
    worst = 0.0
    for _ in range(25):
        c, radius = rng.normal(size=2), rng.uniform(0.3, 2.0)
        start, sweep = rng.uniform(-3, 3), rng.uniform(-7, 7)
        p, dz, law = 1.5 * rng.normal(size=2), rng.uniform(0, 1), int(rng.choice([4, 2]))
        lo = rng.uniform(0, 1.0)
        hi = lo + rng.uniform(0.2, 3.0)
        got = arcs_exposure([c], radius, start, sweep, [p], 1.0, [law], per_site=True, offsets=[dz],
                            min_range=[lo], max_range=[hi])[0, 0]
        with mp.workdps(40):
            def rng3(t):
                return mp.sqrt((c[0] + radius * mp.cos(t) - p[0]) ** 2 + (c[1] + radius * mp.sin(t) - p[1]) ** 2
                               + mp.mpf(dz) ** 2)
            a0, a1 = sorted((mp.mpf(start), mp.mpf(start) + sweep))
            grid = np.linspace(float(a0), float(a1), 801)
            vals = np.array([float(rng3(t)) for t in grid])
            cuts = [a0, a1]
            for bound in (lo, hi):
                for i in np.nonzero(np.diff(np.sign(vals - bound)))[0]:
                    cuts.append(mp.findroot(lambda t, bd=bound: rng3(t) - bd, (grid[i], grid[i + 1]),
                                            solver="anderson"))
            cuts = sorted(cuts)
            ref = mp.mpf(0)
            for t0, t1 in zip(cuts[:-1], cuts[1:]):
                if lo <= rng3((t0 + t1) / 2) <= hi:
                    ref += radius * mp.quad(lambda t: 1 / rng3(t) ** law, [t0, t1])
        ref = float(ref)
        worst = max(worst, abs(got - ref) / ref if ref > 0 else abs(got))
    assert worst < 1e-12


def test_density_counts_only_inside_the_range_interval():
    field = ThreatField([[0.0, 0.0]], [2.0], [4], [0.5], [0.8], [2.0])
    pts = np.array([[0.0, 0.0], [0.7, 0.0], [1.0, 0.0], [3.0, 0.0]])
    r2 = (pts**2).sum(axis=1) + 0.25
    want = np.where((r2 >= 0.64) & (r2 <= 4.0), 2.0 / r2**2, 0.0)
    assert np.array_equal(field.density(pts), want)
    assert field.density(pts)[0] == 0.0 and field.density(pts)[2] > 0


def test_bad_fields_are_refused():
    with pytest.raises(InputError, match="min_range < max_range"):
        ThreatField([[0.0, 0.0]], [1.0], [4], None, [2.0], [1.0])
    with pytest.raises(InputError, match="offsets must be finite"):
        ThreatField([[0.0, 0.0]], [1.0], [4], [np.inf])
    with pytest.raises(InputError, match="law must be"):
        ThreatField([[0.0, 0.0]], [1.0], [3])


def test_bare_threat_lists_with_heights_or_ranges_are_refused():
    """(sites, powers, laws) cannot carry heights or ranges: never silently dropped."""
    from routeplan import Threat, route_exposure

    with pytest.raises(InputError, match="need their Scenario"):
        route_exposure([[0.0, 1.0], [1.0, 1.0]], [Threat("A", (0.0, 0.0), max_range=2.0)])


def test_field_arrays_are_read_only_and_single_segments_are_clipped():
    fld = ThreatField([[0.0, 0.0], [3.0, 0.0]], [1.0, 2.0], [4, 2], [0.2, 0.0], None, [1.0, np.inf])
    with pytest.raises(ValueError):
        fld.sites[0, 0] = 1.0
    with pytest.raises(ValueError):
        fld.max_range[0] = 5.0
    # one segment alone: the range-limited site's chord, the unlimited site's whole segment
    a, b = np.array([[-2.0, 0.5]]), np.array([[2.0, 0.5]])
    got = fld.segment_exposure(a, b, per_site=True)[0]
    want = [float(reference_field_exposure(a[0], b[0], (0.0, 0.0), 4, 0.2, 0.0, 1.0)),
            2.0 * float(reference_field_exposure(a[0], b[0], (3.0, 0.0), 2))]
    assert got == pytest.approx(want, rel=1e-13)
    val, ga, gb = fld.segment_exposure_grad(a, b)
    assert val[0] == pytest.approx(sum(want), rel=1e-13) and np.all(np.isfinite(ga)) and np.any(ga != 0)


def test_route_exposure_and_grad_of_a_field_is_its_segments_summed():
    rng = np.random.default_rng(16)
    fld = _random_field(rng, 5)
    w = np.cumsum(rng.normal(size=(9, 2)) * 0.4, axis=0)
    e, g = fld.route_exposure_and_grad(w)
    val, ga, gb = fld.segment_exposure_grad(w[:-1], w[1:])
    assert e == pytest.approx(val.sum(), rel=1e-14)
    want = np.zeros_like(w)
    want[:-1] += ga
    want[1:] += gb
    assert np.allclose(g, want, rtol=1e-14, atol=0)
    assert fld.route_exposure(w) == pytest.approx(e, rel=1e-14)
    assert fld.route_exposure(w, per_threat=True).sum() == pytest.approx(e, rel=1e-13)


def test_a_taken_subset_is_the_field_built_from_its_arrays():
    """``take`` skips the checks its (already validated) arrays passed, and gives the
    field the constructor would: the same arrays, dtypes and read-only flags, the same
    heights, ranges, terrain and altitude, and the same exposures."""
    rng = np.random.default_rng(4)
    n = 12
    full = ThreatField(rng.uniform(-3, 3, (n, 2)), rng.uniform(0.5, 2, n), rng.choice([2, 4], n),
                       offsets=rng.uniform(0, 0.5, n), min_range=np.zeros(n),
                       max_range=np.where(rng.random(n) < 0.5, np.inf, 4.0), altitude=1.5)
    idx = np.array([7, 0, 3, 11])
    got = full.take(idx)
    want = ThreatField(full.sites[idx], full.powers[idx], full.laws[idx], full.offsets[idx], full.min_range[idx],
                       full.max_range[idx], full.terrain, full.altitude, full.domain)
    for name in ("sites", "powers", "laws", "offsets", "min_range", "max_range"):
        a, b = getattr(got, name), getattr(want, name)
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b), name
        assert not a.flags.writeable, name
    assert (got.terrain, got.altitude, got.domain, got.plain) == (want.terrain, want.altitude, want.domain, want.plain)
    a, b = rng.uniform(-3, 3, (5, 2)), rng.uniform(-3, 3, (5, 2))
    assert np.array_equal(got.segment_exposure(a, b), want.segment_exposure(a, b))
    assert len(full.take([])) == 0 and full.take([]).plain == ThreatField(np.zeros((0, 2)), [], []).plain
