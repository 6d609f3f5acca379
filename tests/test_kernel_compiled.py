"""The compiled gradient kernel (extra ``[fast]``) against the numpy kernel."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")

from routeplan import exposure  # noqa: E402
from routeplan.core.kernel_numba import segment_exposure_grad_compiled  # noqa: E402


def _numpy_kernel(monkeypatch, *args):
    monkeypatch.setattr(exposure, "_compiled", False)
    return exposure.segment_exposure_grad_arrays(*args)


def _compare(monkeypatch, a, b, sites, powers, laws):
    want = _numpy_kernel(monkeypatch, a, b, sites, powers, laws)
    got = segment_exposure_grad_compiled(a, b, sites, powers, laws)
    for w, g in zip(want, got):
        fin = np.isfinite(w)
        assert np.array_equal(np.isfinite(g), fin)
        assert np.array_equal(w[~fin], g[~fin])
        scale = np.maximum(np.abs(w[fin]), 1e-300)
        assert np.all(np.abs(g[fin] - w[fin]) <= 1e-13 * scale + 1e-13 * np.abs(w[fin]).max(initial=0.0))


@pytest.mark.parametrize("n_seg,n_sites", [(300, 1), (40, 20), (64, 120)])
def test_compiled_kernel_matches_numpy(monkeypatch, n_seg, n_sites):
    rng = np.random.default_rng(n_seg * 1000 + n_sites)
    a = rng.uniform(-5, 5, (n_seg, 2))
    b = a + rng.normal(0, 1.0, (n_seg, 2)) * rng.choice([1e-6, 1e-2, 1.0, 30.0], (n_seg, 1))
    sites = rng.uniform(-5, 5, (n_sites, 2))
    powers = rng.uniform(0.1, 3.0, n_sites)
    laws = rng.choice([2, 4], n_sites)
    _compare(monkeypatch, a, b, sites, powers, laws)


def test_compiled_kernel_edge_cases(monkeypatch):
    sites = np.array([[0.0, 0.0], [1.0, 1.0], [3.0, 0.0]])
    a = np.array([[-1.0, 0.0], [0.0, 0.0], [2.0, 2.0], [5.0, 5.0], [1.0, 1.0], [-1.0, 1e-12], [2.0, -1.0]])
    b = np.array([[1.0, 0.0], [2.0, 0.0], [2.0, 2.0], [5.0, 5.0], [1.0, 1.0], [1.0, 1e-12], [4.0, 1.0]])
    # through a site, from a site, zero length, zero length on a site, grazing, past one
    for powers in (np.array([1.0, 2.0, 0.5]), np.array([0.0, 2.0, 0.5])):
        for laws in (np.array([4, 4, 4]), np.array([2, 4, 2])):
            _compare(monkeypatch, a, b, sites, powers, laws)


def test_refiner_uses_the_compiled_kernel_for_small_calls(monkeypatch):
    calls = []
    real = exposure._compiled_kernel()
    assert real is segment_exposure_grad_compiled

    def spy(*args, **kw):
        calls.append(args[0].shape[0])
        return real(*args, **kw)

    monkeypatch.setattr(exposure, "_compiled", spy)
    from routeplan import load_scenario, plan

    res = plan(load_scenario("scenarios/single_radar_45.yaml"))
    assert calls and res.exposure == pytest.approx(0.6159197, rel=1e-5)


@pytest.mark.parametrize("n_seg,n_sites", [(1, 1), (300, 7), (64, 300)])
def test_per_site_kernel_is_the_column_sum_of_the_numpy_matrix(monkeypatch, n_seg, n_sites):
    from routeplan.core.kernel_numba import PARALLEL_PAIRS, route_exposure_per_site_compiled

    rng = np.random.default_rng(7 * n_seg + n_sites)
    a = rng.uniform(-5, 5, (n_seg, 2))
    b = a + rng.normal(0, 1.0, (n_seg, 2)) * rng.choice([1e-6, 1e-2, 1.0, 30.0], (n_seg, 1))
    sites = rng.uniform(-5, 5, (n_sites, 2))
    powers = rng.uniform(0.1, 3.0, n_sites)
    laws = rng.choice([2, 4], n_sites)
    want = exposure.segment_exposure(a, b, sites, powers, laws, per_site=True).sum(axis=0)
    for threads in (1, 2):  # serial, and the threaded build forced on for a small call
        monkeypatch.setattr("routeplan.core.kernel_numba.PARALLEL_PAIRS", 1 if threads == 2 else PARALLEL_PAIRS)
        got = route_exposure_per_site_compiled(a, b, sites, powers, laws, threads=threads)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=0)


def test_per_site_kernel_edge_cases():
    from routeplan.core.kernel_numba import route_exposure_per_site_compiled

    sites = np.array([[0.0, 0.0], [1.0, 1.0], [3.0, 0.0]])
    a = np.array([[-1.0, 0.0], [0.0, 0.0], [2.0, 2.0], [1.0, 1.0], [2.0, -1.0]])
    b = np.array([[1.0, 0.0], [2.0, 0.0], [2.0, 2.0], [1.0, 1.0], [4.0, 1.0]])
    for powers in (np.array([1.0, 2.0, 0.5]), np.array([0.0, 0.0, 0.5])):  # hits of zero power count 0
        for laws in (np.array([4, 4, 4]), np.array([2, 4, 2])):
            want = exposure.segment_exposure(a, b, sites, powers, laws, per_site=True).sum(axis=0)
            got = route_exposure_per_site_compiled(a, b, sites, powers, laws)
            assert np.array_equal(np.isinf(got), np.isinf(want))
            fin = np.isfinite(want)
            np.testing.assert_allclose(got[fin], want[fin], rtol=1e-13)


def test_route_exposure_per_threat_takes_the_compiled_kernel_and_sums_to_the_total():
    from routeplan.core.field import ThreatField

    rng = np.random.default_rng(3)
    fld = ThreatField(rng.uniform(0, 10, (50, 2)), rng.uniform(0.5, 2, 50), rng.choice([2, 4], 50))
    w = np.cumsum(rng.uniform(0, 0.3, (200, 2)), axis=0) - [1.0, 1.0]
    per = fld.route_exposure(w, per_threat=True)
    np.testing.assert_allclose(per, fld.segment_exposure(w[:-1], w[1:], per_site=True).sum(axis=0), rtol=1e-13)
    assert per.sum() == pytest.approx(fld.route_exposure(w), rel=1e-13)


@pytest.mark.parametrize("law", [2, 4])
def test_both_sides_of_the_series_cut_match_the_closed_form(law):
    """Segments whose angle at the site sweeps across SERIES_THETA, where the kernels
    switch from the closed form to its series: the value agrees with the textbook
    antiderivative (a site at distance 1 from the segment's middle) to 1e-14."""
    from routeplan.core.series import SERIES_THETA

    theta = SERIES_THETA * np.linspace(0.3, 1.5, 241)
    half = np.tan(theta / 2)
    a = np.column_stack([-half, np.ones_like(half)])
    b = np.column_stack([half, np.ones_like(half)])
    v, ga, gb = segment_exposure_grad_compiled(a, b, np.zeros((1, 2)), np.array([1.3]), np.array([law]))
    if law == 2:  # ∫ dx / (x² + 1)
        want = 2.0 * np.arctan(half)
    else:  # ∫ dx / (x² + 1)²
        want = half / (half ** 2 + 1) + np.arctan(half)
    np.testing.assert_allclose(v, 1.3 * want, rtol=1e-14)
    # symmetric segment: the ends' gradients mirror each other, and d/d(half-length) of the value
    np.testing.assert_allclose(ga[:, 0], -gb[:, 0], rtol=1e-13)
    np.testing.assert_allclose(gb[:, 0], 1.3 * (half ** 2 + 1.0) ** (-law / 2), rtol=1e-13)


@pytest.mark.parametrize("nodes", [2, 3, 4, 6])
@pytest.mark.parametrize("splits", [1, 3])
def test_quadrature_lists_kernel_matches_the_numpy_quadrature(nodes, splits):
    """The compiled n-node quadrature of each segment against its group's list equals
    the numpy composite rule (``farfield._quadrature_numpy``) on the same list."""
    from routeplan.core import farfield
    from routeplan.core.kernel_numba import segment_quadrature_lists_compiled

    rng = np.random.default_rng(10 * nodes + splits)
    sources = rng.uniform(20, 40, (60, 2))
    powers = rng.uniform(0.5, 2.0, 60)
    laws = rng.choice([2, 4], 60)
    a = rng.uniform(0, 5, (30, 2))
    b = a + rng.normal(0, 1.5, (30, 2))
    a[0], b[0] = (1.0, 2.0), (2.0, 2.0)  # length exactly 1
    b[1] = a[1]  # no length: no value, no gradient
    group = rng.integers(0, 3, 30)
    group[:2] = 0
    starts, ends = np.array([0, 25, 25]), np.array([25, 25, 60])  # the middle group's list is empty
    split = np.full(3, splits)
    rule = farfield.gauss_rule(nodes)
    v, ga, gb = segment_quadrature_lists_compiled(a, b, group, starts, ends, split, sources, powers, laws, *rule)
    assert v[1] == 0.0 and np.all(ga[1] == 0.0) and np.all(gb[1] == 0.0)
    group[1] = 1  # compared as a segment of an empty list below
    for g in range(3):
        rows = group == g
        sl = slice(starts[g], ends[g])
        want = farfield._quadrature_numpy(a[rows], b[rows], sources[sl], powers[sl], laws[sl], splits, nodes)
        for w, got in zip(want, (v[rows], ga[rows], gb[rows])):
            np.testing.assert_allclose(got, w, rtol=1e-12, atol=1e-14 * np.abs(v).max())
    assert np.all(v[group == 1] == 0.0) and np.all(v[group != 1] > 0.0)


def test_the_compiled_atan_is_within_two_ulp_of_the_exact_value():
    """``atan_nonneg`` (branch-free, so that the loops over sites vectorise) against
    40-digit arithmetic: random arguments over 18 decades, each side of its range
    reductions' cuts (tan π/8, 1, tan 3π/8) to the ulp, and the ends."""
    import math

    import mpmath
    from numba import njit

    from routeplan.core.kernel_numba import _TAN_3PI8, _TAN_PI8, atan_nonneg

    @njit
    def many(z):
        out = np.empty_like(z)
        for i in range(z.size):
            out[i] = atan_nonneg(z[i])
        return out

    rng = np.random.default_rng(7)
    cuts = []
    for c in (_TAN_PI8, 1.0, _TAN_3PI8):
        x = c
        for _ in range(4):
            x = np.nextafter(x, 0.0)
        for _ in range(9):
            cuts.append(x)
            x = np.nextafter(x, math.inf)
    z = np.concatenate([10.0 ** rng.uniform(-6, 12, 3000), rng.uniform(0, 3, 2000), cuts,
                        [5e-324, 1e-300, 1e-12, 1e300]])
    got = many(z)
    with mpmath.workdps(40):
        exact = np.array([float(mpmath.atan(mpmath.mpf(float(x)))) for x in z])
        err = np.array([float(abs(mpmath.mpf(float(g)) - mpmath.atan(mpmath.mpf(float(x))))) for g, x in zip(got, z)])
    assert np.max(err / np.spacing(exact)) <= 2.0
    ends = many(np.array([0.0, math.inf, math.nan]))
    assert ends[0] == 0.0 and ends[1] == 0.5 * math.pi and math.isnan(ends[2])


def test_a_segment_too_short_to_square_still_hits_the_site_it_ends_on(monkeypatch):
    """A segment 1e-200 long has a length whose square underflows; it ends on a site, so
    it is a hit (inf) in both kernels, and a segment as short at a distance of 1 is worth
    its length (found by the scaling property test once small calls took the compiled kernel)."""
    from routeplan.core.kernel_numba import route_exposure_per_site_compiled

    sites = np.array([[0.0, 0.0]])
    a = np.array([[0.0, 1e-200], [1.0, 0.0], [5e-324, 0.0]])
    b = np.array([[0.0, 0.0], [1.0, 1e-200], [0.0, 0.0]])
    for law in (2, 4):
        laws, powers = np.array([law]), np.array([1.0])
        got = segment_exposure_grad_compiled(a, b, sites, powers, laws, want_grad=False)[0]
        want = _numpy_kernel(monkeypatch, a, b, sites, powers, laws)[0]
        assert np.isinf(got[0]) and np.isinf(got[2]) and got[1] == pytest.approx(1e-200, rel=1e-12)
        assert np.array_equal(np.isinf(got), np.isinf(want))
        assert np.isinf(route_exposure_per_site_compiled(a[:1], b[:1], sites, powers, laws)[0])


def _central_hessian(a, b, sites, powers, laws, price, step):
    """The 4 × 4 Hessian over (a, b) of one segment by central differences of its exact
    gradient (the numpy kernel), with λ · length's exact part."""
    z0 = np.concatenate([a, b])
    out = np.zeros((4, 4))
    for c in range(4):
        zp, zm = z0.copy(), z0.copy()
        zp[c] += step
        zm[c] -= step
        gp = np.concatenate([g[0] for g in exposure.segment_exposure_grad(zp[None, :2], zp[None, 2:], sites, powers,
                                                                          laws)[1:]])
        gm = np.concatenate([g[0] for g in exposure.segment_exposure_grad(zm[None, :2], zm[None, 2:], sites, powers,
                                                                          laws)[1:]])
        out[:, c] = (gp - gm) / (2.0 * step)
    d = z0[2:] - z0[:2]
    ln = float(np.hypot(*d))
    proj = (np.eye(2) - np.outer(d, d) / ln ** 2) * price / ln
    out[:2, :2] += proj
    out[2:, 2:] += proj
    out[:2, 2:] -= proj
    out[2:, :2] -= proj
    return out


@pytest.mark.parametrize("law", [4, 2])
def test_the_exact_segment_hessian_is_the_differenced_gradient(law):
    """The closed-form segment Hessian (kernel_numba._pair_hessian) against central
    differences of the exact gradient, on 600 random configurations per law: a site
    anywhere, close beside the segment (1 % of its length, where the curvature is
    largest), nearly on its line ahead of it (the closed forms' small-angle side), and
    far away; segments 100 × shorter to 5 × longer than the spacing; with and without a
    length price. Agreement to the differences' own accuracy, and symmetric."""
    from routeplan.core import kernel_numba as kn

    rng = np.random.default_rng(law)
    worst = 0.0
    for trial in range(600):
        a = rng.normal(size=2)
        b = a + rng.normal(size=2) * rng.choice([0.01, 0.3, 1.0, 5.0])
        ln = float(np.hypot(*(b - a)))
        kind = trial % 4
        if kind == 0:
            site = rng.normal(size=2) * 3.0
        elif kind == 1:
            site = a + rng.uniform(-0.2, 1.2) * (b - a) + rng.normal(size=2) * 1e-2 * ln
        elif kind == 2:
            site = a + rng.uniform(1.5, 5.0) * (b - a) + rng.normal(size=2) * 1e-4 * ln
        else:
            site = a + rng.normal(size=2) * 50.0
        sites, powers, laws = site[None], np.array([rng.uniform(0.5, 2.0)]), np.array([law])
        price = float(rng.choice([0.0, 1.0]))
        got = kn.segment_hessians_compiled(a[None], b[None], sites, powers, laws, price, threads=1)[0]
        near = float(min(np.hypot(*(site - a)), np.hypot(*(site - b)), ln))
        want = _central_hessian(a, b, sites, powers, laws, price, 1e-6 * near)
        scale = np.abs(want).max()
        worst = max(worst, float(np.abs(got - want).max() / scale))
        assert np.array_equal(got, got.T)
    assert worst < 1e-4


@pytest.mark.parametrize("n_seg,n_sites", [(1, 1), (32, 20), (80, 7), (300, 120)])  # the last is threaded
def test_compiled_segment_hessians_are_the_differenced_gradients(monkeypatch, n_seg, n_sites):
    """``Objective.segment_hessians`` from one compiled call (exact) against its own
    forward differences of the compiled gradient kernel (the path without the compiled
    Hessian): the same to the differences' accuracy, on hits (no curvature, as they have
    no gradient), zero-length segments, sites of no power, both laws, with and without a
    length price; finite and symmetric; threaded and not, the same bits."""
    from routeplan.core import kernel_numba as kn
    from routeplan.core.field import ThreatField
    from routeplan.planning.newton import Objective

    rng = np.random.default_rng(7 * n_seg + n_sites)
    sites = rng.uniform(-5, 5, (n_sites, 2))
    powers = rng.uniform(0.1, 3.0, n_sites)
    powers[rng.random(n_sites) < 0.2] = 0.0
    field = ThreatField(sites, powers, rng.choice([2, 4], n_sites))
    w = np.cumsum(rng.normal(0, 1.0, (n_seg + 1, 2)) * rng.choice([0.1, 1.0, 20.0], (n_seg + 1, 1)), axis=0)
    if n_seg > 3:
        w[2] = sites[0]  # a waypoint on a site: two segments hit it
        w[4] = w[3]  # a segment of no length
    for price in (0.0, 0.37):
        obj = Objective(None, w[0], w[-1], [], 0.0, price, field=field)
        got = obj.segment_hessians(w, 1e-7)
        monkeypatch.setattr(exposure, "_hessians", None)
        want = obj.segment_hessians(w, 1e-7)
        monkeypatch.undo()
        assert got.shape == want.shape == (n_seg, 4, 4)
        assert np.all(np.isfinite(got)) and np.array_equal(got, got.transpose(0, 2, 1))
        scale = np.abs(want).max(axis=(1, 2))
        hit = np.zeros(n_seg, bool)
        if n_seg > 3:
            hit[[1, 2, 3]] = True  # the hit segments, and the one of no length
        err = np.abs(got - want).max(axis=(1, 2))[~hit] / np.maximum(scale[~hit], 1e-300)
        assert np.all(err < 1e-3), err.max()
        args = (w[:-1].copy(), w[1:].copy(), sites, powers, field.laws, price)
        assert np.array_equal(kn.segment_hessians_compiled(*args, threads=1),
                              kn.segment_hessians_compiled(*args, threads=2))


@pytest.mark.parametrize("seed", range(4))
def test_the_numpy_exact_hessians_are_the_compiled_ones(seed):
    """Without the compiled kernel the exact segment Hessians come from the same
    formulas in numpy (exposure._segment_hessians_numpy): the same numbers to rounding,
    on hits, zero-length segments, sites of no power, both laws, with a length price."""
    from routeplan.core import kernel_numba as kn

    rng = np.random.default_rng(seed)
    n_seg, n_sites = int(rng.integers(5, 60)), int(rng.integers(1, 40))
    sites = rng.uniform(-5, 5, (n_sites, 2))
    powers = rng.uniform(0.0, 2.0, n_sites)
    powers[0] = 0.0
    laws = rng.choice([2, 4], n_sites)
    w = np.cumsum(rng.normal(size=(n_seg + 1, 2)) * rng.choice([0.1, 1.0, 5.0]), axis=0)
    w[2] = sites[-1]
    w[4] = w[3]
    a, b = w[:-1].copy(), w[1:].copy()
    for price in (0.0, 0.5):
        got = exposure._segment_hessians_numpy(a, b, sites, powers, laws, price)
        want = kn.segment_hessians_compiled(a, b, sites, powers, laws, price, threads=1)
        assert np.all(np.isfinite(got))
        scale = np.maximum(np.abs(want).max(axis=(1, 2)), 1e-300)
        assert np.all(np.abs(got - want).max(axis=(1, 2)) <= 1e-12 * scale)


def test_value_only_calls_of_any_size_take_the_compiled_kernel():
    """A route's total and its per-threat sums come from the compiled kernels, which keep a
    segment too short to square (5e-203) exact: it costs its length at distance 1, and
    a site it ends on is hit (the numpy kernel's squared length underflows there)."""
    route = [(0.0, 0.0), (5e-203, 0.0)]
    far = (np.array([[0.0, 1.0]]), np.array([1.0]), np.array([2]))
    on = (np.array([[5e-203, 0.0]]), np.array([1.0]), np.array([4]))
    assert exposure.route_exposure(route, far) == pytest.approx(5e-203, rel=1e-12)
    assert exposure.route_exposure(route, far, per_threat=True)[0] == exposure.route_exposure(route, far)
    assert exposure.route_exposure(route, on) == np.inf
    assert exposure.route_exposure(route, on, per_threat=True)[0] == np.inf


@pytest.mark.parametrize("n_seg,n_sites", [(1, 1), (32, 20), (79, 59)])
def test_the_compiled_route_objective_is_the_assembled_one_bit_for_bit(monkeypatch, n_seg, n_sites):
    """The refiner's objective from one compiled call (exposure and its end gradients,
    lengths, the waypoint gradient of exposure + λ · length) equals, bit for bit, the
    numpy assembly of the compiled segment kernel's output, and so does what it keeps
    for the Hessian: on hits, zero-length segments, sites of no power, both laws."""
    from routeplan.core.field import ThreatField
    from routeplan.planning.newton import Objective

    rng = np.random.default_rng(11 * n_seg + n_sites)
    sites = rng.uniform(-5, 5, (n_sites, 2))
    powers = rng.uniform(0.1, 3.0, n_sites)
    powers[rng.random(n_sites) < 0.2] = 0.0
    field = ThreatField(sites, powers, rng.choice([2, 4], n_sites))
    routes = []
    for scale in (1e-6, 0.1, 1.0, 20.0):
        w = np.cumsum(rng.normal(0, scale, (n_seg + 1, 2)), axis=0)
        if n_seg > 4:
            w[3] = w[2]  # a segment of no length
        routes.append(w)
    if n_seg > 4:
        hit = routes[2].copy()
        hit[2] = sites[0]  # a waypoint on a site: the objective is inf there
        routes.append(hit)
    for w in routes:
        for price in (0.0, 0.37):
            obj = Objective(None, w[0], w[-1], [], 0.0, price, field=field)
            x = w[1:-1].ravel().copy()
            got = obj(x), obj._last
            monkeypatch.setattr(exposure, "_route_objective", None)
            want = obj(x), obj._last
            monkeypatch.undo()
            (fg, gg), (_, ga, gb) = got
            (fw, gw), (_, wa, wb) = want
            assert fg == fw
            assert np.array_equal(gg, gw) and np.array_equal(ga, wa) and np.array_equal(gb, wb)


def test_validated_value_calls_are_the_checked_ones():
    """``segment_exposure_arrays`` (the field's path, no checks) gives exactly what the
    checked ``segment_exposure`` gives on the same arrays."""
    rng = np.random.default_rng(5)
    a = rng.uniform(-5, 5, (50, 2))
    b = a + rng.normal(0, 1, (50, 2))
    sites = rng.uniform(-5, 5, (9, 2))
    powers, laws = rng.uniform(0.1, 2, 9), rng.choice([2, 4], 9)
    assert np.array_equal(exposure.segment_exposure_arrays(a, b, sites, powers, laws),
                          exposure.segment_exposure(a, b, sites, powers, laws))


def test_a_plan_is_the_same_with_the_one_call_objective_and_hessians(monkeypatch):
    """End to end: the refiner's one-call objective changes no bit of a plan (the same
    Newton steps), against the same plan with it assembled in numpy; its exact Hessians,
    against the differenced ones (only the Newton steps' model), the same route to the
    refiner's tolerance."""
    from routeplan import load_scenario, plan

    scn = load_scenario("scenarios/random_field_20.yaml")
    fast = plan(scn)
    monkeypatch.setattr(exposure, "_route_objective", None)
    slow = plan(scn)
    assert fast.objective == slow.objective and fast.nit == slow.nit
    assert np.array_equal(fast.waypoints, slow.waypoints)
    monkeypatch.setattr(exposure, "_hessians", None)
    differenced = plan(scn)
    assert fast.success and differenced.success
    assert abs(fast.objective - differenced.objective) <= 1e-5 * differenced.objective


def test_each_kernel_has_one_build_whatever_its_inputs_flags():
    """Read-only and writable inputs (the field's frozen arrays, fresh ones, read-only
    points) share one build of each kernel and of the compiled Newton stage: numba
    compiles one per signature, and the read-only flag is part of it (five builds of the
    stage, nine of the dense kernel, over a run of the test-suite before)."""
    from routeplan import Scenario, Threat, plan
    from routeplan.core import kernel_numba as kn
    from routeplan.planning import newton_compiled

    rng = np.random.default_rng(5)
    a, b = rng.uniform(-1, 1, (6, 2)), rng.uniform(-1, 1, (6, 2))
    sites, powers, laws = rng.uniform(2, 3, (3, 2)), np.ones(3), np.array([4, 2, 4])

    def frozen(x):
        x = x.copy()
        x.flags.writeable = False
        return x

    for args in [(a, b, sites, powers, laws), tuple(frozen(x) for x in (a, b, sites, powers, laws)),
                 (a, frozen(b), frozen(sites), powers, frozen(laws))]:
        kn.segment_exposure_grad_compiled(*args, threads=1)
        kn.route_exposure_per_site_compiled(*args, threads=1)
        kn.segment_hessians_compiled(*args, 0.1, threads=1)
    kn.warm_up()
    for dispatcher in (kn._dense_serial, kn._per_site_serial, kn._hessians_serial, kn._route_serial,
                       kn._lists_serial, kn._quad_serial):
        assert len(dispatcher.signatures) == 1, dispatcher
    for threats in ([Threat("R", (1.0, 1.2))], [Threat("R", (1.0, 1.2)), Threat("P", (2.5, 0.5), kind="passive")]):
        plan(Scenario(threats, start=(0, 0), goal=(3, 3)))
    assert len(newton_compiled.stage.signatures) == 1
    assert len(kn._route_serial.signatures) == 1 and len(kn._hessians_serial.signatures) == 1


def test_a_field_s_columns_are_made_once_and_other_arrays_at_every_call():
    from routeplan.core import kernel_numba as kn
    from routeplan.core.field import ThreatField

    rng = np.random.default_rng(7)
    fld = ThreatField(rng.uniform(-3, 3, (12, 2)), rng.uniform(0.5, 2.0, 12), rng.choice([2, 4], 12))
    first = kn.site_columns(*fld.triple)
    assert all(a is b for a, b in zip(first, kn.site_columns(*fld.triple)))  # kept, by identity
    # a writable array is converted at every call, so a change to it counts
    sites, powers, laws = (np.array(x) for x in fld.triple)
    a, b = rng.uniform(-3, 3, (40, 2)), rng.uniform(-3, 3, (40, 2))
    before = segment_exposure_grad_compiled(a, b, sites, powers, laws)[0]
    sites[:, 0] += 0.5
    after = segment_exposure_grad_compiled(a, b, sites, powers, laws)[0]
    moved = ThreatField(sites, powers, laws)
    assert not np.array_equal(before, after)
    assert np.array_equal(after, segment_exposure_grad_compiled(a, b, *moved.triple)[0])
    # so is a read-only view of a writable array
    view = sites.view()
    view.flags.writeable = False
    kn.site_columns(view, powers, laws)
    assert id(view) not in kn._columns
