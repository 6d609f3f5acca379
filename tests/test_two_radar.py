"""Sec. 6.3: bisector and go-around costs, Lemma 6.3.1, Apollonius circles (true arc length)."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from routeplan.core.analytic import two_radar as tr
from routeplan.core.exposure import route_exposure


def _pair(a=0.5, powers=(1.0, 1.0)):
    return ([[0.0, a], [0.0, -a]], list(powers), [4, 4])


@pytest.mark.parametrize("a", [0.5, 1.3])
@pytest.mark.parametrize("to,tf", [(0.2, 0.3), (0.41, 0.41), (1.2, 0.1), (-0.2, 0.5)])
def test_bisector_cost_is_the_exposure_of_the_segment(a, to, tf):
    xa, xb = -a * math.tan(to), a * math.tan(tf)
    exact = route_exposure([[xa, 0.0], [xb, 0.0]], _pair(a))
    assert tr.bisector_cost(to, tf, a) == pytest.approx(exact, rel=1e-13)


def test_around_cost_is_the_rest_of_the_line():
    a, to, tf = 0.5, 0.3, 0.5
    far = 1e7
    left = route_exposure([[-a * math.tan(to), 0.0], [-far, 0.0]], _pair(a))
    right = route_exposure([[far, 0.0], [a * math.tan(tf), 0.0]], _pair(a))
    assert tr.around_cost(to, tf, a) == pytest.approx(left + right, rel=1e-9)
    # and by quadrature of the two rays to infinity (around_cost is defined as pi / a^3 less
    # the bisector cost, so that identity alone would restate it)
    def rate(x):
        return 2.0 / (x * x + a * a) ** 2

    rays = quad(rate, -np.inf, -a * math.tan(to), epsabs=0, epsrel=1e-13)[0] + \
        quad(rate, a * math.tan(tf), np.inf, epsabs=0, epsrel=1e-13)[0]
    assert tr.around_cost(to, tf, a) == pytest.approx(rays, rel=1e-11)


def test_lemma_6_3_1_and_decision_ratio():
    tc = tr.critical_separation()
    assert math.degrees(tc) == pytest.approx(47.6535, abs=5e-5)
    assert tr.decision_ratio(tc / 2, tc / 2) == pytest.approx(1.0, abs=1e-13)
    assert tr.decision_ratio(0.3, 0.3) < 1 < tr.decision_ratio(0.5, 0.5)
    # Corollary 6.3.1: D < 1 <=> J_A^B < 4 pi (a = 1/2)
    for to, tf in [(0.1, 0.2), (0.4, 0.45), (0.7, 0.1), (1.0, 1.0)]:
        assert (tr.decision_ratio(to, tf) < 1) == (tr.bisector_cost(to, tf) < 4 * math.pi)


@pytest.mark.parametrize("alpha", [2.0, 3.0, 4.0, 10.0, 0.25])
def test_apollonius_circle_is_the_equal_exposure_locus(alpha):
    p1, p2 = np.array([0.3, -0.2]), np.array([1.4, 0.5])
    circ = tr.apollonius_circle(p1, p2, alpha)
    ang = np.linspace(0, 2 * np.pi, 50)
    pts = circ.center + circ.radius * np.column_stack([np.cos(ang), np.sin(ang)])
    g1 = alpha / np.hypot(*(pts - p1).T) ** 4
    g2 = 1.0 / np.hypot(*(pts - p2).T) ** 4
    np.testing.assert_allclose(g1, g2, rtol=1e-11)
    weak = p2 if alpha > 1 else p1
    assert np.hypot(*(circ.weak - weak)) == 0.0
    assert np.hypot(*(weak - circ.center)) < circ.radius


@pytest.mark.parametrize("alpha", [2.0, 10.0])
def test_arc_cost_against_quadrature_with_true_arc_length(alpha):
    p1, p2 = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    circ = tr.apollonius_circle(p1, p2, alpha)

    def density(t):
        x = circ.center + circ.radius * np.array([math.cos(t), math.sin(t)])
        return (alpha / np.hypot(*(x - p1)) ** 4 + 1 / np.hypot(*(x - p2)) ** 4) * circ.radius

    for a0, a1 in [(0.1, 2.0), (2.5, 4.0), (3.0, 3.3), (-1.0, 5.0)]:
        ref, _ = quad(density, a0, a1, epsabs=0, epsrel=1e-13, limit=400)
        assert tr.apollonius_arc_cost(circ, a0, a1) == pytest.approx(ref, rel=1e-11)
    full, _ = quad(density, 0, 2 * math.pi, epsabs=0, epsrel=1e-13, limit=400)
    half = tr.apollonius_arc_cost(circ, 0.0, math.pi) + tr.apollonius_arc_cost(circ, math.pi, 2 * math.pi)
    assert half == pytest.approx(full, rel=1e-11)


@pytest.mark.parametrize("alpha", [2.0, 3.0, 4.0, 10.0])
def test_symmetric_critical_angle_breaks_even(alpha):
    delta = tr.apollonius_critical_angle(alpha)
    assert tr.apollonius_critical_angle(1 / alpha) == pytest.approx(delta, rel=1e-10)
    circ = tr.apollonius_circle((0, 0), (1, 0), alpha)
    mid = circ.between_angle
    for d, want in ((0.9 * delta, "between"), (1.1 * delta, "around")):
        a, b = circ.point(mid - d), circ.point(mid + d)
        dec = tr.apollonius_decision((0, 0), (1, 0), alpha, a, b)
        assert dec.decision == want
    a, b = circ.point(mid - delta), circ.point(mid + delta)
    assert tr.apollonius_decision((0, 0), (1, 0), alpha, a, b).ratio == pytest.approx(1.0, abs=1e-9)


def test_critical_angles_differ_from_table_6_1():
    # Table 6.1 prints 14.37, 21.91, 27.05, 43.40 deg for alpha = 2, 3, 4, 10; with the
    # true arc length the break-even half-angles are about three times smaller (docs/errata.md).
    ours = [math.degrees(tr.apollonius_critical_angle(a)) for a in (2, 3, 4, 10)]
    np.testing.assert_allclose(ours, [4.4106, 7.0514, 8.9712, 15.4313], atol=1e-4)


def test_invalid_inputs():
    with pytest.raises(ValueError, match="bisector"):
        tr.apollonius_circle((0, 0), (1, 0), 1.0)
    with pytest.raises(ValueError, match="coincide"):
        tr.apollonius_circle((0, 0), (0, 0), 2.0)
    with pytest.raises(ValueError, match="not on the Apollonius circle"):
        tr.apollonius_decision((0, 0), (1, 0), 2.0, (5, 5), (1, 1))
    with pytest.raises(ValueError):
        tr.bisector_cost(0.1, 0.2, a=0)


@pytest.mark.parametrize("alpha, p2_power", [(1.5, 2.5), (0.4, 3.0), (6.0, 0.5)])
def test_arc_cost_of_any_pair_and_powers_against_quadrature(alpha, p2_power):
    # radars off the axes (the circle's frame is rotated), powers other than 1, alpha on both sides of 1
    p1, p2 = np.array([0.4, -0.3]), np.array([-0.5, 0.9])
    circ = tr.apollonius_circle(p1, p2, alpha, p2_power)
    w1, w2 = alpha * p2_power, p2_power

    def density(t):
        x = circ.center + circ.radius * np.array([math.cos(t), math.sin(t)])
        return (w1 / np.hypot(*(x - p1)) ** 4 + w2 / np.hypot(*(x - p2)) ** 4) * circ.radius

    for a0, a1 in [(0.2, 1.7), (2.9, 6.0), (5.5, 7.0)]:
        ref, _ = quad(density, a0, a1, epsabs=0, epsrel=1e-13, limit=400)
        assert tr.apollonius_arc_cost(circ, a0, a1) == pytest.approx(ref, rel=1e-10)
    # the weak radar's power is the one that scales the arc costs
    assert circ.weak_power == pytest.approx(min(w1, w2), rel=1e-15)


def test_decision_with_arcs_across_angle_zero_and_points_off_the_circle():
    alpha = 3.0
    for phi in np.linspace(0.0, 2 * math.pi, 9)[:-1]:  # the pair turned: between_angle sweeps past 0
        p2 = (math.cos(phi), math.sin(phi))
        circ = tr.apollonius_circle((0, 0), p2, alpha)
        mid = circ.between_angle
        a, b = circ.point(mid - 0.05), circ.point(mid + 0.05)
        dec = tr.apollonius_decision((0, 0), p2, alpha, a, b)
        ccw = tr.apollonius_arc_cost(circ, mid - 0.05, mid + 0.05)
        cw = tr.apollonius_arc_cost(circ, mid + 0.05, mid - 0.05)
        assert dec.between_cost == pytest.approx(ccw, rel=1e-12)  # the short arc passes between
        assert dec.around_cost == pytest.approx(cw, rel=1e-12) and dec.decision == "between"
        # a counter-clockwise arc of almost the whole circle through between_angle
        long_way = tr.apollonius_decision((0, 0), p2, alpha, circ.point(mid + 0.05), circ.point(mid + 0.04))
        assert long_way.between_cost == pytest.approx(tr.apollonius_arc_cost(circ, mid + 0.05, mid + 0.04), rel=1e-12)
        # given the other way round, the same arcs
        back = tr.apollonius_decision((0, 0), p2, alpha, b, a)
        assert back.between_cost == pytest.approx(ccw, rel=1e-12) and back.around_cost == pytest.approx(cw, rel=1e-12)
    # the arc between the radars is the one through between_angle, even when it is the longer one
    circ = tr.apollonius_circle((0, 0), (1, 0), alpha)
    mid = circ.between_angle
    dec = tr.apollonius_decision((0, 0), (1, 0), alpha, circ.point(mid + 2.5), circ.point(mid - 2.5))
    assert dec.between_cost == pytest.approx(tr.apollonius_arc_cost(circ, mid - 2.5, mid + 2.5), rel=1e-12)
    assert dec.decision == "around" and dec.ratio > 1
    off = circ.center + 1.001 * circ.radius * np.array([math.cos(mid), math.sin(mid)])
    with pytest.raises(ValueError, match="not on the Apollonius circle"):
        tr.apollonius_decision((0, 0), (1, 0), alpha, off, circ.point(mid + 0.1))
    near = circ.center + (1 + 5e-7) * circ.radius * np.array([math.cos(mid), math.sin(mid)])
    tr.apollonius_decision((0, 0), (1, 0), alpha, near, circ.point(mid + 0.1))  # within the default 1e-6
    beyond = circ.center + (1 + 1.5e-6) * circ.radius * np.array([math.cos(mid), math.sin(mid)])
    with pytest.raises(ValueError, match="not on the Apollonius circle"):
        tr.apollonius_decision((0, 0), (1, 0), alpha, beyond, circ.point(mid + 0.1))
    # a counter-clockwise arc of almost the whole circle that passes between the radars
    a, b = circ.point(mid + 0.05), circ.point(mid + 0.04)
    long_way = tr.apollonius_decision((0, 0), (1, 0), alpha, a, b)
    assert long_way.between_cost == pytest.approx(tr.apollonius_arc_cost(circ, mid + 0.05, mid + 0.04), rel=1e-12)
    assert long_way.around_cost == pytest.approx(tr.apollonius_arc_cost(circ, mid + 0.04, mid + 0.05), rel=1e-12)


def test_results_are_floats_for_scalars_arrays_for_arrays_and_frozen():
    import dataclasses

    assert type(tr.decision_ratio(0.3, 0.3)) is float and type(tr.bisector_cost(0.3, 0.3)) is float
    arr = tr.decision_ratio(np.array([0.3, 0.5]), np.array([0.3, 0.5]))
    assert isinstance(arr, np.ndarray) and arr.shape == (2,) and arr[0] < 1 < arr[1]
    pair = ([[0.0, 0.5], [0.0, -0.5]], [1.0, 1.0], [4, 4])  # the default a = 1/2
    far = 1e7
    rays = route_exposure([[-0.5 * math.tan(0.3), 0.0], [-far, 0.0]], pair) + \
        route_exposure([[far, 0.0], [0.5 * math.tan(0.4), 0.0]], pair)
    assert tr.around_cost(0.3, 0.4) == pytest.approx(rays, rel=1e-9)
    circ = tr.apollonius_circle((0, 0), (1, 0), 2.0)
    dec = tr.apollonius_decision((0, 0), (1, 0), 2.0, circ.point(circ.between_angle - 0.1),
                                 circ.point(circ.between_angle + 0.1))
    for obj in (circ, dec):
        with pytest.raises(dataclasses.FrozenInstanceError):
            obj.radius = 0.0 if obj is circ else None
