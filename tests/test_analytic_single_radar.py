"""Theorem 3.3.1 against the seed's tables and against independent computation."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from routeplan.core.analytic import go_around_cost, single_radar
from routeplan.errors import NoOptimumError, RouteplanError
from routeplan.core.exposure import route_exposure

RADAR = ([[0.0, 0.0]], [1.0], [4])
deg = math.radians


# Table 3.1: phi for R_f = R_o = 1
TABLE_3_1 = {
    10: math.atan(1 / (2 - math.sqrt(3))),
    15: math.atan(1 / (math.sqrt(2) - 1)),
    20: deg(60),
    30: deg(45),
    45: math.atan(1 / (math.sqrt(2) + 1)),
}
# Table 3.2: R_max / R_o for R_f = R_o = 1
TABLE_3_2 = {
    10: 2 ** (1 / 3) * (2 - math.sqrt(3)) ** (1 / 6),
    15: (4 - 2 * math.sqrt(2)) ** (1 / 6),
    20: (2 / math.sqrt(3)) ** (1 / 3),
    30: 2 ** (1 / 6),
    45: (2 * (2 + math.sqrt(2))) ** (1 / 6),
}


@pytest.mark.parametrize("theta_deg", sorted(TABLE_3_1))
def test_table_3_1_phi(theta_deg):
    assert single_radar(1, 1, deg(theta_deg)).phi == pytest.approx(TABLE_3_1[theta_deg], rel=1e-14)


@pytest.mark.parametrize("theta_deg", sorted(TABLE_3_2))
def test_table_3_2_max_range(theta_deg):
    assert single_radar(1, 1, deg(theta_deg)).r_max == pytest.approx(TABLE_3_2[theta_deg], rel=1e-13)


def test_table_5_1_optimum_and_section_3_8_examples():
    s = single_radar(1, 1, deg(45))
    assert s.cost == pytest.approx(0.615920, abs=5e-7)  # Table 5.1, "Optimal"
    assert s.cost == pytest.approx(2 / 3 * math.sin(1.5 * deg(45)), rel=1e-14)  # Eq. (3.23)
    assert s.length == pytest.approx(1.322899, abs=5e-7)  # Table 5.1 and l*/R_o = 1.3229 of Sec. 3.8.2
    assert single_radar(1, 10, deg(20)).length == pytest.approx(9.85108, abs=5e-6)  # Sec. 3.8.1
    # Sec. 5.3.1 prints 0.33304469 (truncated; the exact value is 0.3330446999...)
    assert single_radar(1, 10, deg(10)).cost == pytest.approx(0.33304469, abs=1e-8)


@pytest.mark.parametrize("ratio", [1.0, 1.5, 2.0, 4.0, 10.0, 0.5, 0.25])
@pytest.mark.parametrize("theta_deg", [1, 10, 20, 35, 50, 59])
def test_length_elliptic_matches_quadrature_of_3_6(ratio, theta_deg):
    s = single_radar(1.0, ratio, deg(theta_deg))
    direct, _ = quad(
        lambda t: math.sin(3 * t + s.phi) ** (-2 / 3), 0, s.theta_f, epsabs=0, epsrel=1e-13, limit=200
    )
    assert s.length == pytest.approx(direct / math.sin(s.phi) ** (1 / 3), rel=1e-10)


@pytest.mark.parametrize("r0,rf,theta_deg", [(1, 1, 45), (1, 10, 20), (1, 2, 30), (2, 1, 30), (1, 4, 55), (3, 1, 12)])
def test_cost_matches_fine_polyline_of_the_curve(r0, rf, theta_deg):
    s = single_radar(r0, rf, deg(theta_deg))
    pts = s.points(10_001)
    assert route_exposure(pts, RADAR) == pytest.approx(s.cost, rel=1e-8)
    assert np.hypot(*np.diff(pts, axis=0).T).sum() == pytest.approx(s.length, rel=1e-8)
    # the curve stays within r_max and ends where it should
    r = np.hypot(*pts.T)
    assert r.max() <= s.r_max * (1 + 1e-12) and r.max() == pytest.approx(s.r_max, rel=1e-6)
    np.testing.assert_allclose(pts[-1], [rf * math.cos(s.theta_f), rf * math.sin(s.theta_f)], atol=1e-15)


def test_cost_forms_agree_and_bounds():
    for ratio in (1, 2, 5):
        for t in (5, 25, 45, 58):
            s = single_radar(1, ratio, deg(t))
            eq_3_7 = math.sin(3 * s.theta_f) / (3 * math.sin(3 * s.theta_f + s.phi))
            assert s.cost == pytest.approx(eq_3_7, rel=1e-12)
            assert s.cost < s.go_around_cost  # Remark 3.6.2
            assert s.arrival_angle == pytest.approx(3 * s.theta_f + s.phi)
            assert float(s.heading(0.0)) == s.phi


def test_symmetry_rf_below_r0_mirrors_the_swapped_problem():
    a = single_radar(1.0, 2.5, deg(40))
    b = single_radar(2.5, 1.0, deg(40))
    assert b.cost == pytest.approx(a.cost, rel=1e-14)
    assert b.length == pytest.approx(a.length, rel=1e-12)
    assert b.r_max == pytest.approx(a.r_max, rel=1e-12)
    th = np.linspace(0, deg(40), 7)
    np.testing.assert_allclose(b.radius(th), a.radius(deg(40) - th), rtol=1e-12)
    assert b.phi == pytest.approx(math.pi - a.arrival_angle, rel=1e-12)  # Remark 3.5.1


def test_heading_is_the_tangent_direction():
    s = single_radar(1.0, 1.7, deg(35))
    th = 0.3
    eps = 1e-6
    p0 = s.radius(th - eps) * np.array([math.cos(th - eps), math.sin(th - eps)])
    p1 = s.radius(th + eps) * np.array([math.cos(th + eps), math.sin(th + eps)])
    tangent = (p1 - p0) / np.linalg.norm(p1 - p0)
    radial = np.array([math.cos(th), math.sin(th)])
    assert math.acos(np.clip(tangent @ radial, -1, 1)) == pytest.approx(float(s.heading(th)) % math.pi, abs=1e-7)


@pytest.mark.parametrize("theta_deg", [60, 90, 130, 180])
def test_no_optimum_beyond_60_degrees(theta_deg):
    with pytest.raises(NoOptimumError, match="no minimum-exposure path") as info:
        single_radar(1, 1.5, deg(theta_deg))
    assert info.value.bound == pytest.approx(go_around_cost(1, 1.5))
    assert isinstance(info.value, RouteplanError)


def test_theta_zero_is_the_radial_segment():
    s = single_radar(1.0, 3.0, 0.0)
    assert s.cost == pytest.approx((1 - 1 / 27) / 3)
    assert s.length == 2.0
    assert route_exposure(s.points(3), RADAR) == pytest.approx(s.cost, rel=1e-14)


@pytest.mark.parametrize("args", [(0, 1, 0.5), (1, -1, 0.5), (1, 1, -0.1), (1, 1, 4.0), (math.nan, 1, 0.3), ("x", 1, 0.2), (1, 1, 0.0)])
def test_invalid_input(args):
    with pytest.raises(ValueError):
        single_radar(*args)


def test_go_around_and_radial_costs_by_the_exact_kernel():
    from routeplan.core.analytic.single_radar import go_around_cost, straight_radial_cost
    from routeplan.core.exposure import route_exposure

    radar = ([[0.0, 0.0]], [1.0], [4])
    th, far = deg(70), 1e6  # out to infinity, round, and in: the far arc costs ~ theta / far^3
    legs = route_exposure([[1.0, 0.0], [far, 0.0], [far * math.cos(th), far * math.sin(th)],
                           [1.5 * math.cos(th), 1.5 * math.sin(th)]], radar)
    assert go_around_cost(1.0, 1.5) == pytest.approx(legs, rel=1e-12)
    legs = route_exposure([[0.8, 0.0], [far, 0.0], [far * math.cos(th), far * math.sin(th)],
                           [1.5 * math.cos(th), 1.5 * math.sin(th)]], radar)
    assert go_around_cost(0.8, 1.5) == pytest.approx(legs, rel=1e-12)  # (r0 = 1 hides a wrong power of r0)
    assert straight_radial_cost(0.7, 2.0) == pytest.approx(route_exposure([[0.7, 0.0], [2.0, 0.0]], radar), rel=1e-14)
    for r0, rf in ((0.7, 2.0), (2.0, 0.7)):  # theta_f = 0: the radial segment, outwards or inwards
        s = single_radar(r0, rf, 0.0)
        assert s.cost == pytest.approx(straight_radial_cost(r0, rf), rel=1e-15) and s.length == abs(rf - r0)
        assert s.phi == (0.0 if rf > r0 else math.pi) and s.r_max == max(r0, rf)
        assert s.points(5)[:, 1].tolist() == [0.0] * 5 and s.points(5)[-1, 0] == rf
        with pytest.raises(ValueError, match="radial segment"):
            s.radius(0.1)


def test_points_shape_exact_ends_and_immutability():
    import dataclasses

    s = single_radar(1.0, 1.5, deg(40))
    pts = s.points()
    assert pts.shape == (201, 2) and s.points(2).shape == (2, 2)
    assert tuple(pts[0]) == (1.0, 0.0) and tuple(pts[-1]) == (1.5 * math.cos(deg(40)), 1.5 * math.sin(deg(40)))
    assert not np.array_equal(pts[1], pts[0]) and not np.array_equal(pts[-2], pts[-1])
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.cost = 0.0
    with pytest.raises(ValueError, match="n must be"):
        s.points(1)
