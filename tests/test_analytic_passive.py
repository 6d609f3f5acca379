"""Theorem 4.2.1 (passive sensor) against quadrature, plus the Remark 4.2.5 erratum."""

import math

import numpy as np
import pytest

from routeplan.core.analytic import passive_sensor
from routeplan.core.exposure import route_exposure

PASSIVE = ([[0.0, 0.0]], [1.0], [2])


@pytest.mark.parametrize("r0,rf,theta_deg", [(1, 1, 60), (1, 1.5, 100), (2, 1, 30), (1, 3, 120), (1, 1, 5)])
def test_cost_length_against_polyline(r0, rf, theta_deg):
    s = passive_sensor(r0, rf, math.radians(theta_deg))
    pts = s.points(10_001)
    assert route_exposure(pts, PASSIVE) == pytest.approx(s.cost, rel=1e-8)
    assert np.hypot(*np.diff(pts, axis=0).T).sum() == pytest.approx(s.length, rel=1e-8)
    # the arc lies on the circle through the sensor, the start and the goal
    np.testing.assert_allclose(np.hypot(*(pts - s.center).T), s.circle_radius, rtol=1e-12)
    assert np.hypot(*s.center) == pytest.approx(s.circle_radius, rel=1e-12)
    assert np.hypot(*pts.T).max() == pytest.approx(s.r_max, rel=1e-6)


def test_symmetric_cost_erratum_of_remark_4_2_5():
    # printed: 2 tan(theta_f / 2) / R_o; Eq. (4.18) and quadrature give 2 sin(theta_f / 2) / R_o
    theta = math.radians(80)
    s = passive_sensor(1.0, 1.0, theta)
    assert s.cost == pytest.approx(2 * math.sin(theta / 2), rel=1e-14)
    assert abs(s.cost - 2 * math.tan(theta / 2)) > 0.1
    assert s.length == pytest.approx(2 * theta * math.sin(theta / 2) / math.sin(theta), rel=1e-14)  # Remark 4.2.3


def test_cost_below_go_around_and_heading():
    for t in (10, 90, 175):
        s = passive_sensor(1.0, 2.0, math.radians(t))
        assert s.cost < s.go_around_cost
        assert float(s.heading(0.0)) == pytest.approx(s.phi)


@pytest.mark.parametrize("theta", [0.0, math.pi, -1.0, 4.0])
def test_invalid_angle(theta):
    with pytest.raises(ValueError, match="theta_f"):
        passive_sensor(1, 1, theta)


def test_solution_details_against_the_geometry():
    import dataclasses

    s = passive_sensor(1.0, 1.5, math.radians(100))
    pts = s.points()
    assert pts.shape == (201, 2) and s.points(2).shape == (2, 2)
    th = math.radians(100)
    assert tuple(pts[0]) == (1.0, 0.0) and tuple(pts[-1]) == (1.5 * math.cos(th), 1.5 * math.sin(th))  # exact ends
    # φ is the angle between the path and the radial direction at the start (Eq. 4.31)
    fine = s.points(200_001)
    d = fine[1] - fine[0]
    assert math.atan2(d[1], d[0]) == pytest.approx(s.phi, abs=1e-4)
    # going around: radial legs to infinity cost 1/R_o + 1/R_f (the far arc costs nothing)
    far = 1e9
    legs = route_exposure([[1.0, 0.0], [far, 0.0], [far * math.cos(th), far * math.sin(th)], list(pts[-1])], PASSIVE)
    assert s.go_around_cost == pytest.approx(legs, rel=1e-8)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.cost = 0.0
    with pytest.raises(ValueError, match="n must be"):
        s.points(1)
