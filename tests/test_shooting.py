"""Shooting method (Sec. 5.3) against the closed form and the direct method."""

import math

import numpy as np
import pytest

from routeplan import Constraints, Scenario, Threat, plan, route_exposure
from routeplan.core.analytic import single_radar
from routeplan.errors import NoOptimumError
from routeplan.analysis.shooting import shoot_polar, shoot_single_radar, single_radar_with_length


@pytest.mark.parametrize("ratio,deg", [(10.0, 10.0), (1.0, 45.0), (2.5, 30.0), (0.5, 20.0)])
def test_unconstrained_shooting_reproduces_theorem_3_3_1(ratio, deg):
    th = math.radians(deg)
    exact = single_radar(1.0, ratio, th)
    sol = shoot_single_radar(1.0, ratio, th)
    assert sol.cost == pytest.approx(exact.cost, rel=1e-7)  # Sec. 5.3.1 asks for <= 1e-7
    assert sol.length == pytest.approx(exact.length, rel=1e-7)
    np.testing.assert_allclose(sol.radius, exact.radius(sol.theta), rtol=1e-7)


def test_sec_5_3_1_table_value():
    # the seed's shooting result 0.33304497 (error 2.8e-7); the closed form is 0.33304469990
    sol = shoot_single_radar(1.0, 10.0, math.radians(10.0))
    assert abs(sol.cost - 0.3330446999015) < 1e-12


def test_length_constrained_below_the_optimal_length():
    th = math.radians(45.0)
    sol = single_radar_with_length(1.0, 1.0, th, 1.0)  # l* = 1.3229, |AB| = 0.7654
    assert sol.length == pytest.approx(1.0, rel=1e-9)
    assert sol.price > 0
    assert sol.cost > single_radar(1.0, 1.0, th).cost
    # the direct method on the same problem agrees to 1e-4
    goal = (math.cos(th), math.sin(th))
    scn = Scenario([Threat("R", (0.0, 0.0))], start=(1.0, 0.0), goal=goal, bounds=(-3, -3, 3, 3),
                   constraints=Constraints(max_length=1.0))
    res = plan(scn)
    assert res.length <= 1.0
    assert res.exposure == pytest.approx(sol.cost, rel=1e-4)
    # and the shooting path, as a polyline, costs what the shooting says
    pts = sol.points()
    assert route_exposure(pts, scn) == pytest.approx(sol.cost, rel=1e-4)


def test_existence_limits():
    th = math.radians(45.0)
    with pytest.raises(ValueError, match="straight distance"):
        single_radar_with_length(1.0, 1.0, th, 0.7)  # |AB| = 0.765
    # Proposition 5.3.1: with 1 + lambda R^4 < 0 on the path no extremal is a minimum
    with pytest.raises(NoOptimumError):
        shoot_single_radar(1.0, 1.0, th, price=-2.0)


def test_polar_shooting_two_radars_at_one_site_is_twice_one_radar():
    th = math.radians(45.0)
    twin = shoot_polar([[0.0, 0.0], [0.0, 0.0]], [1.0, 1.0], (1.0, 0.0), (math.cos(th), math.sin(th)))
    assert twin.cost == pytest.approx(2.0 * single_radar(1.0, 1.0, th).cost, rel=1e-9)


def test_polar_shooting_endpoints_on_the_bisector_give_the_bisector():
    # Sec. 6.3, Fig. 6.8: radars (0,0), (1,0); A, B on the Voronoi edge x = 1/2
    sol = shoot_polar([[0.0, 0.0], [1.0, 0.0]], [1.0, 1.0], (0.5, -0.5), (0.5, 0.5))
    x = sol.radius * np.cos(sol.theta - math.pi / 4)  # back to the radars' frame
    assert np.abs(x - 0.5).max() < 1e-9
    assert sol.length == pytest.approx(1.0, rel=1e-9)
    seg = route_exposure([[0.5, -0.5], [0.5, 0.5]], ([[0.0, 0.0], [1.0, 0.0]], [1.0, 1.0], [4, 4]))
    assert sol.cost == pytest.approx(seg, rel=1e-9)


@pytest.mark.parametrize("alpha", [1.0, 3.0])
def test_general_euler_equation_agrees_with_eq_6_20(alpha):
    # radar of power alpha at the origin, unit radar at (1, 0): the seed's Eq. (6.20)
    from routeplan.core.shooting import polar_field, polar_rhs

    rhs = polar_rhs(polar_field(np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([alpha, 1.0]), np.array([4.0, 4.0]), 0.0),
                     np.zeros(2))
    rng = np.random.default_rng(1)
    for _ in range(20):
        r, rd, th = rng.uniform(0.3, 2.0), rng.uniform(-1.0, 1.0), rng.uniform(0.2, 2.5)
        q = r * r - 2 * r * math.cos(th) + 1
        seed = -r + 2 * (rd * rd + r * r) / r * (r**4 * (1 - r * r + 2 * rd * math.sin(th)) - alpha * q**3) / (
            r**4 * q + alpha * q**3)
        assert rhs(th, np.array([r, rd, 0.0, 0.0]))[1] == pytest.approx(seed, rel=1e-12)
