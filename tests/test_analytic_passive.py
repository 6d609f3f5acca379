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
