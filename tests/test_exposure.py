"""Exact segment exposure: accuracy against 40-digit quadrature, edge cases, gradients."""

import math

import numpy as np
import pytest

from routeplan.core import exposure as ex
from routeplan.core.exposure import (
    route_exposure,
    route_exposure_and_grad,
    route_exposure_grad,
    segment_exposure,
)

from .conftest import reference_segment_exposure, rng_for


def _frame(rng):
    ang = rng.uniform(0, 2 * np.pi)
    u = np.array([np.cos(ang), np.sin(ang)])
    return u, np.array([-u[1], u[0]]), rng.uniform(-1, 1, 2)


def _cases(kind, rng, n):
    """Segments (a, b) and sites p of one accuracy class (see segment_exposure Notes)."""
    for _ in range(n):
        u, nrm, p = _frame(rng)
        if kind == "generic":
            a, b, p = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2)
            yield a, b, p
            continue
        if kind == "collinear":  # foot of the perpendicular outside, d down to 1e-12 L
            L = rng.uniform(0.1, 2)
            d = 10 ** rng.uniform(-12, -1) * L
            t1 = rng.uniform(0.01, 2) * L
            t1 = t1 if rng.random() < 0.5 else -t1 - L
        elif kind == "near_hit":  # foot inside, d >= 1e-6 L
            L = rng.uniform(0.1, 2)
            d = 10 ** rng.uniform(-6, -1) * L
            t1 = -rng.uniform(0.02, 0.98) * L
        elif kind == "long":  # L/d up to 1e6
            d = rng.uniform(0.1, 1)
            L = d * 10 ** rng.uniform(0, 6)
            t1 = -rng.uniform(0, 1) * L if rng.random() < 0.5 else rng.uniform(0, 3) * d
        else:  # short: L/d down to 1e-6
            d = rng.uniform(0.1, 1)
            L = d * 10 ** rng.uniform(-6, 0)
            t1 = rng.uniform(-3, 3) * d
        a = p + t1 * u + d * nrm
        yield a, a + L * u, p


TOLERANCE = {"generic": 1e-12, "collinear": 1e-12, "near_hit": 1e-9, "long": 1e-9, "short": 1e-9}


@pytest.mark.parametrize("law", [4, 2])
@pytest.mark.parametrize("kind", list(TOLERANCE))
def test_accuracy_against_quadrature(kind, law):
    rng = rng_for(f"{kind}-{law}")
    cases = list(_cases(kind, rng, 40))
    a = np.array([c[0] for c in cases])
    b = np.array([c[1] for c in cases])
    worst = 0.0
    for i, (_, _, p) in enumerate(cases):
        got = segment_exposure(a[i : i + 1], b[i : i + 1], p[None, :], 1.0, law)[0]
        ref = float(reference_segment_exposure(a[i], b[i], p, law))
        worst = max(worst, abs(got - ref) / ref)
    assert worst <= TOLERANCE[kind], f"{kind}, law {law}: worst relative error {worst:.3g}"


def test_closed_form_examples():
    # radial segment from r=1 to r=2: (1/3)(1 - 1/8); passive: 1 - 1/2
    assert segment_exposure([[1, 0]], [[2, 0]], [[0, 0]], 1.0, 4)[0] == pytest.approx(7 / 24, rel=1e-15)
    assert segment_exposure([[1, 0]], [[2, 0]], [[0, 0]], 1.0, 2)[0] == pytest.approx(0.5, rel=1e-15)
    # infinite line at distance d: pi / (2 d^3) (radar), pi / d (passive)
    big = 1e9
    assert segment_exposure([[-big, 2]], [[big, 2]], [[0, 0]], 1.0, 4)[0] == pytest.approx(np.pi / 16, rel=1e-12)
    assert segment_exposure([[-big, 2]], [[big, 2]], [[0, 0]], 1.0, 2)[0] == pytest.approx(np.pi / 2, rel=1e-8)


def test_hits_are_inf_never_nan():
    sites = np.array([[0.0, 0.0], [5.0, 5.0]])
    a = np.array([[-1.0, 0.0], [0.0, 0.0], [1.0, 1.0], [3.0, 0.0]])
    b = np.array([[1.0, 0.0], [1.0, 1.0], [0.0, 0.0], [3.0, 0.0]])  # through, from, to, zero-length
    for law in (4, 2):
        mat = segment_exposure(a, b, sites, [1.0, 1.0], law, per_site=True)
        assert not np.isnan(mat).any()
        assert np.isinf(mat[:3, 0]).all() and np.isfinite(mat[:3, 1]).all()
        assert mat[3, 0] == 0.0 and mat[3, 1] == 0.0
        tot = segment_exposure(a, b, sites, [1.0, 1.0], law)
        assert np.isinf(tot[:3]).all() and tot[3] == 0.0
    # a zero-power site that is hit contributes nothing (not 0 * inf = NaN)
    assert segment_exposure([[-1, 0]], [[1, 0]], [[0, 0]], [0.0], 4)[0] == 0.0
    # zero-length segment sitting on a site touches it
    assert np.isinf(segment_exposure([[0, 0]], [[0, 0]], [[0, 0]], 1.0, 4)[0])


def test_per_site_mixed_laws_and_powers():
    rng = rng_for("mixed")
    sites = rng.uniform(-5, 5, (7, 2))
    powers = rng.uniform(0.1, 3, 7)
    laws = np.array([4, 2, 4, 4, 2, 2, 4])
    a, b = rng.uniform(-6, 6, (11, 2)), rng.uniform(-6, 6, (11, 2))
    mat = segment_exposure(a, b, sites, powers, laws, per_site=True)
    for j in range(7):
        one = segment_exposure(a, b, sites[j : j + 1], 1.0, laws[j])
        np.testing.assert_allclose(mat[:, j], powers[j] * one, rtol=1e-14)
    np.testing.assert_allclose(segment_exposure(a, b, sites, powers, laws), mat.sum(axis=1), rtol=1e-13)


def test_blocking_and_threads_do_not_change_results(monkeypatch):
    rng = rng_for("blocks")
    sites = rng.uniform(0, 10, (301, 2))
    a = rng.uniform(0, 10, (257, 2))
    b = a + rng.normal(0, 0.5, (257, 2))
    laws = rng.choice([2, 4], 301)
    ref = segment_exposure(a, b, sites, 1.0, laws, per_site=True)
    monkeypatch.setattr(ex, "_BLOCK_PAIRS", 997)
    for threads in (1, 2):
        ex.set_num_threads(threads)
        try:
            np.testing.assert_array_equal(segment_exposure(a, b, sites, 1.0, laws, per_site=True), ref)
            np.testing.assert_allclose(segment_exposure(a, b, sites, 1.0, laws), ref.sum(1), rtol=1e-13)
        finally:
            ex.set_num_threads(None)


def test_num_threads_validation():
    with pytest.raises(ValueError):
        ex.set_num_threads(0)
    ex.set_num_threads(3)
    assert ex.get_num_threads() == 3
    ex.set_num_threads(None)
    assert ex.get_num_threads() >= 1


def test_one_thread_holds_for_its_own_thread_and_is_restored():
    import threading

    ex.set_num_threads(3)
    seen = {}
    try:
        with ex.one_thread():
            assert ex.get_num_threads() == 1
            other = threading.Thread(target=lambda: seen.setdefault("other", ex.get_num_threads()))
            other.start()
            other.join()
            with ex.one_thread():  # nested: still one, and the outer block's count comes back
                assert ex.get_num_threads() == 1
            assert ex.get_num_threads() == 1
        assert ex.get_num_threads() == 3
        with pytest.raises(RuntimeError):
            with ex.one_thread():
                raise RuntimeError("inside")
        assert ex.get_num_threads() == 3  # restored after an exception too
    finally:
        ex.set_num_threads(None)
    assert seen["other"] == 3  # another Python thread keeps the process's count


@pytest.mark.parametrize("law", [4, 2])
def test_gradient_matches_finite_differences(law):
    rng = rng_for(f"grad{law}")
    for _ in range(20):
        sites = rng.uniform(-2, 2, (4, 2))
        threats = (sites, rng.uniform(0.5, 2, 4), np.full(4, law))
        w = rng.uniform(-3, 3, (6, 2))
        value, grad = route_exposure_and_grad(w, threats)
        assert value == pytest.approx(route_exposure(w, threats), rel=1e-14)
        fd = np.zeros_like(w)
        for i in range(w.shape[0]):
            for j in range(2):
                step = 1e-6 * max(1.0, abs(w[i, j]))
                wp, wm = w.copy(), w.copy()
                wp[i, j] += step
                wm[i, j] -= step
                fd[i, j] = (route_exposure(wp, threats) - route_exposure(wm, threats)) / (2 * step)
        np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
        np.testing.assert_array_equal(route_exposure_grad(w, threats), grad)


def test_gradient_collinear_and_zero_length_are_finite():
    threats = ([[0.0, 0.0]], [1.0], [4])
    w = np.array([[1.0, 0.0], [2.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    value, grad = route_exposure_and_grad(w, threats)
    assert np.isfinite(grad).all()
    assert value == pytest.approx((1 - 1 / 27) / 3, rel=1e-14)
    # d/dx of (1/3)(1/x0^3 - 1/x1^3) at the ends
    assert grad[0, 0] == pytest.approx(-1.0, rel=1e-12)
    assert grad[-1, 0] == pytest.approx(1 / 81, rel=1e-12)


def test_input_validation():
    with pytest.raises(ValueError, match="shape"):
        segment_exposure([[0, 0, 0]], [[1, 1, 1]], [[0, 0]])
    with pytest.raises(ValueError, match="finite"):
        segment_exposure([[np.nan, 0]], [[1, 1]], [[0, 0]])
    with pytest.raises(ValueError, match="law"):
        segment_exposure([[0, 1]], [[1, 1]], [[0, 0]], 1.0, 3)
    with pytest.raises(ValueError, match="at least 2"):
        route_exposure([[0, 0]], ([[1, 1]], [1.0], [4]))


def test_exposure_density():
    g = ex.exposure_density([[2.0, 0.0], [0.0, 1.0]], ([[0, 0], [0, 0.5]], [1.0, 2.0], [4, 2]))
    assert g[0] == pytest.approx(1 / 16 + 2 / 4.25)
    assert g[1] == pytest.approx(1 + 2 / 0.25)
    assert math.isinf(ex.exposure_density([0.0, 0.0], ([[0, 0]], [1.0], [4])))


# --- passive sensors inside scenarios: the law must reach the numbers -------------------

def _polyline_reference(waypoints, threat):
    """Exposure of a polyline to one threat by 40-digit quadrature, segment by segment."""
    law = {"radar": 4, "passive": 2}[threat.kind]
    return threat.power * sum(float(reference_segment_exposure(a, b, threat.position, law))
                              for a, b in zip(waypoints[:-1], waypoints[1:]))


def test_a_passive_threat_in_a_scenario_uses_the_inverse_square_law():
    from routeplan import Scenario, Threat, route_exposure

    scn = Scenario([Threat("P", (0.5, 1.0), 2.0, "passive"), Threat("R", (2.0, -1.0), 0.5, "radar")],
                   start=(0, 0), goal=(3, 0))
    assert scn.threat_arrays()[2].tolist() == [2, 4]
    w = np.array([[0.0, 0.0], [1.0, 0.4], [2.2, 0.1], [3.0, 0.0]])
    per = route_exposure(w, scn, per_threat=True)
    for t, value in zip(scn.threats, per):
        assert value == pytest.approx(_polyline_reference(w, t), rel=1e-13), t.kind
    # one segment at distance 1 from the sensor: arctan form, 2 * (pi/4 + pi/4) / 1 for power 2
    one = Scenario([Threat("P", (0, 1), 2.0, "passive")], start=(-1, 0), goal=(1, 0))
    assert route_exposure([[-1, 0], [1, 0]], one) == pytest.approx(math.pi, rel=1e-15)


@pytest.mark.parametrize("theta_deg", [60, 100, 150])
def test_planning_past_one_passive_sensor_reaches_theorem_4_2_1(theta_deg):
    from routeplan import Scenario, Threat, plan
    from routeplan.core.analytic import passive_sensor

    th = math.radians(theta_deg)
    exact = passive_sensor(1.0, 1.5, th)
    scn = Scenario([Threat("P", (0, 0), kind="passive")], (1.0, 0.0), (1.5 * math.cos(th), 1.5 * math.sin(th)),
                   bounds=(-10, -10, 10, 10))  # the 150° path reaches r = 4.84
    res = plan(scn)
    assert res.success
    # observed 2e-6 .. 4.4e-6 above the closed form (the polyline's resolution error)
    assert exact.cost * (1 - 1e-9) <= res.exposure <= exact.cost * (1 + 3e-5)


def test_mixed_radar_passive_plan_reports_each_law_exactly():
    from routeplan import load_scenario, plan

    scn = load_scenario("scenarios/mixed_radar_passive.yaml")
    res = plan(scn, max_points=65)
    for t in scn.threats:
        assert res.per_threat_exposure[t.id] == pytest.approx(_polyline_reference(res.waypoints, t), rel=1e-12)
    assert res.exposure == pytest.approx(sum(res.per_threat_exposure.values()), rel=1e-14)


def test_threats_given_as_a_list_or_as_arrays_and_the_default_power():
    from routeplan import Threat, route_exposure
    from routeplan.core.exposure import segment_exposure, threat_arrays

    ts = [Threat("P", (0.5, 1.0), 2.0, "passive"), Threat("R", (2.0, -1.0), 0.5)]
    sites, powers, laws = threat_arrays(ts)
    assert laws.tolist() == [2, 4] and powers.tolist() == [2.0, 0.5] and sites.tolist() == [[0.5, 1.0], [2.0, -1.0]]
    w = np.array([[0.0, 0.0], [1.0, 0.4], [3.0, 0.0]])
    want = sum(_polyline_reference(w, t) for t in ts)
    assert route_exposure(w, ts) == pytest.approx(want, rel=1e-13)
    assert route_exposure(w, (sites, powers, laws)) == pytest.approx(want, rel=1e-13)
    assert route_exposure(w, ([[0.5, 1.0], [2.0, -1.0]], [2.0, 0.5], [2, 4])) == pytest.approx(want, rel=1e-13)
    a, b = np.array([[0.0, 0.0]]), np.array([[2.0, 0.0]])
    one = segment_exposure(a, b, [[1.0, 1.0]])  # default power 1, radar law
    assert one[0] == pytest.approx(float(reference_segment_exposure(a[0], b[0], np.array([1.0, 1.0]), 4)), rel=1e-13)
    assert segment_exposure(a, b, np.empty((0, 2))).tolist() == [0.0]
    assert segment_exposure(a, b, np.empty((0, 2)), per_site=True).shape == (1, 0)
    assert segment_exposure(np.empty((0, 2)), np.empty((0, 2)), [[1.0, 1.0]]).shape == (0,)


def test_a_single_segment_may_be_given_as_two_points():
    from routeplan.core.exposure import exposure_density, segment_exposure

    one = segment_exposure([0.0, 0.0], [2.0, 0.0], [[1.0, 1.0]])
    assert one.shape == (1,) and one[0] == segment_exposure([[0.0, 0.0]], [[2.0, 0.0]], [[1.0, 1.0]])[0]
    assert float(exposure_density([1.0, 0.0], ([[1.0, 1.0]], [2.0], [4]))) == pytest.approx(2.0, rel=1e-15)


def test_heights_above_the_sites_against_quadrature():
    """``offsets``: the route at height h above each site, every range 3-D (the
    integrand p / (d² + h²)^(k/2)); all-zero offsets are the plane's own values."""
    from scipy.integrate import quad

    rng = np.random.default_rng(12)
    a = rng.uniform(-1, 1, (4, 2))
    b = a + rng.uniform(-1, 1, (4, 2))
    sites = rng.uniform(-2, 2, (5, 2))
    powers = rng.uniform(0.5, 2.0, 5)
    laws = np.array([4, 2, 4, 2, 4])
    offsets = np.array([0.3, 0.0, 1.2, 0.05, 0.7])
    got = ex.segment_exposure(a, b, sites, powers, laws, offsets=offsets)
    per = ex.segment_exposure(a, b, sites, powers, laws, per_site=True, offsets=offsets)
    for i in range(4):
        length = float(np.hypot(*(b[i] - a[i])))
        want = 0.0
        for j in range(5):
            def f(t, i=i, j=j):
                x = a[i] + t * (b[i] - a[i]) - sites[j]
                return powers[j] * length / (x @ x + offsets[j] ** 2) ** (laws[j] / 2)

            val = quad(f, 0.0, 1.0, epsabs=0, epsrel=1e-13, limit=200)[0]
            assert per[i, j] == pytest.approx(val, rel=1e-10)
            want += val
        assert got[i] == pytest.approx(want, rel=1e-10)
    flat = ex.segment_exposure(a, b, sites, powers, laws)
    np.testing.assert_array_equal(ex.segment_exposure(a, b, sites, powers, laws, offsets=np.zeros(5)), flat)
    assert np.all(per <= ex.segment_exposure(a, b, sites, powers, laws, per_site=True) * (1 + 1e-12))  # lower


def test_pair_kernels_are_the_diagonal_of_the_full_ones():
    """``pair_exposure`` / ``pair_exposure_grad`` (segment i against site i only, as the
    masked and range-limited fields use them) equal the per-pair values and gradients
    of the full kernel, in the plane and at heights; ``route_exposure_and_grad_arrays``
    sums the segments' end gradients onto the waypoints."""
    rng = np.random.default_rng(21)
    m = 9
    a = rng.uniform(-1, 1, (m, 2))
    b = a + rng.uniform(-1, 1, (m, 2))
    sites = rng.uniform(-2, 2, (m, 2))
    powers = rng.uniform(0.5, 2.0, m)
    powers[3] = 0.0
    laws = np.where(np.arange(m) % 3 == 0, 2, 4)
    for offsets in (None, rng.uniform(0.0, 0.8, m)):
        v, ga, gb = ex.pair_exposure_grad(a, b, sites, powers, laws, offsets)
        np.testing.assert_array_equal(ex.pair_exposure(a, b, sites, powers, laws, offsets), v)
        for i in range(m):
            off = None if offsets is None else offsets[i:i + 1]
            vi, gai, gbi = ex.segment_exposure_grad_arrays(a[i:i + 1], b[i:i + 1], sites[i:i + 1], powers[i:i + 1],
                                                           laws[i:i + 1], off)
            assert v[i] == pytest.approx(vi[0], rel=1e-13, abs=0)
            np.testing.assert_allclose(ga[i], gai[0], rtol=1e-12, atol=1e-14 * abs(vi[0]))
            np.testing.assert_allclose(gb[i], gbi[0], rtol=1e-12, atol=1e-14 * abs(vi[0]))
        assert v[3] == 0.0 and not ga[3].any()
    pts = np.vstack([a[0], b[0], b[1], b[2]])
    val, grad = ex.route_exposure_and_grad_arrays(pts, sites, powers, laws)
    sv, sga, sgb = ex.segment_exposure_grad_arrays(pts[:-1], pts[1:], sites, powers, laws)
    assert val == pytest.approx(sv.sum(), rel=1e-15)
    np.testing.assert_allclose(grad, np.vstack([sga, [0, 0]]) + np.vstack([[0, 0], sgb]), rtol=1e-15, atol=0)
