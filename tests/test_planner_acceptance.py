"""Planner acceptance: the optimum must come out of the planner, not the closed form."""

import math

import numpy as np
import pytest
from shapely.geometry import LineString, Point

from routeplan import Scenario, Threat, load_scenario, plan, route_exposure
from routeplan.core.analytic import single_radar, two_radar

from .conftest import SCENARIOS


@pytest.mark.parametrize("ratio", [1.0, 2.5, 4.0])
@pytest.mark.parametrize("theta_deg", [10, 30, 55])
def test_single_radar_optimum_from_the_planner(ratio, theta_deg):
    th = math.radians(theta_deg)
    goal = ratio * np.array([math.cos(th), math.sin(th)])
    size = 4 * max(ratio, 1.0)
    scn = Scenario([Threat("R", (0.0, 0.0))], start=(1.0, 0.0), goal=goal, bounds=(-size, -size, size, size))
    res = plan(scn, k=2, tol=1e-6)
    exact = single_radar(1.0, ratio, th)
    assert res.exposure == pytest.approx(exact.cost, rel=1e-5)
    ang = np.arctan2(res.waypoints[:, 1], res.waypoints[:, 0])
    star = exact.radius(np.clip(ang, 0.0, th))
    assert np.max(np.abs(np.hypot(*res.waypoints.T) - star) / star) < 1e-3


@pytest.mark.parametrize("theta_deg", [15, 20, 30, 40])
def test_two_equal_radars_between_or_around(theta_deg):
    th = math.radians(theta_deg)
    x = 0.5 * math.tan(th)
    scn = Scenario([Threat("N", (0.0, 0.5)), Threat("S", (0.0, -0.5))], start=(-x, 0.0), goal=(x, 0.0),
                   bounds=(-60.0, -60.0, 60.0, 60.0))
    res = plan(scn)
    d = two_radar.decision_ratio(th, th)
    crosses = LineString(res.waypoints).intersects(LineString([(0, 0.5), (0, -0.5)]))
    if d < 1:
        assert crosses  # the straight segment along the bisector: exact
        assert res.exposure == pytest.approx(two_radar.bisector_cost(th, th), rel=1e-13)
    else:
        assert not crosses  # around: observed 1.6e-6 and 5.3e-6 above the closed form (polyline resolution)
        exact = two_radar.around_cost(th, th)
        assert exact * (1 - 1e-12) <= res.exposure <= exact * (1 + 5e-5)


def test_two_radars_offset_goes_around():
    scn = load_scenario("scenarios/two_radars_offset.yaml")
    res = plan(scn)
    between = LineString(res.waypoints).intersects(LineString([(0, 0), (1, 0)]))
    assert not between  # Sec. 6.3.1.1: going around is cheaper for this geometry


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_every_bundled_scenario_plans_with_exact_reported_exposure(path):
    scn = load_scenario(path)
    res = plan(scn, max_points=65)
    wp = res.waypoints
    np.testing.assert_array_equal(wp[0], scn.start)
    np.testing.assert_array_equal(wp[-1], scn.goal)
    assert res.exposure == route_exposure(wp, scn)
    assert res.objective == pytest.approx(res.exposure + scn.length_price * res.length, rel=1e-14)
    assert sum(res.per_threat_exposure.values()) == pytest.approx(res.exposure, rel=1e-12)
    xmin, ymin, xmax, ymax = scn.bounds
    assert np.all((wp[:, 0] >= xmin) & (wp[:, 0] <= xmax) & (wp[:, 1] >= ymin) & (wp[:, 1] <= ymax))
    line = LineString(wp)
    for poly in scn.obstacles:
        assert not line.relate_pattern(poly, "T********")
    for t in scn.threats:
        if t.keep_out:
            assert line.distance(Point(t.position)) >= t.keep_out
    if scn.constraints.max_length:
        assert res.length <= scn.constraints.max_length * (1 + 1e-9)
    roadmap_only = plan(scn, method="roadmap")
    assert res.objective <= roadmap_only.objective * (1 + 1e-12)


def test_unknown_method():
    with pytest.raises(ValueError, match="unknown method"):
        plan(load_scenario("scenarios/single_radar_45.yaml"), method="teleport")


def test_length_limited_plan_beyond_60_degrees():
    # Sec. 5.2.2: R_o = R_f = 1, theta_f = 130 deg, l <= 12.667841; the seed reports 0.684614
    scn = load_scenario("scenarios/single_radar_130.yaml")
    res = plan(scn)
    assert res.length <= scn.constraints.max_length
    go_around = 2.0 / 3.0  # the infimum without a length limit (Eq. 3.45)
    assert go_around < res.exposure < 0.684614
    # the limit is active at the optimum: the route uses (nearly) all of it
    assert res.length >= scn.constraints.max_length * (1 - 1e-4)
    # the shooting optimum at this exact length is 0.682781 (docs/errata.md)
    assert res.exposure == pytest.approx(0.682781, abs=1e-4)


def test_unknown_options_are_rejected():
    scn = load_scenario("scenarios/single_radar_45.yaml")
    with pytest.raises(ValueError, match="unknown option"):
        plan(scn, method="roadmap", k=3)
    with pytest.raises(ValueError, match="unknown option.*tolerance"):
        plan(scn, tolerance=1e-3)
    with pytest.raises(ValueError, match="k must be"):
        plan(scn, k=0)
