"""Flyable planning: a scenario with a turn radius gets a route whose curvature never
exceeds 1/R, whose headings are those asked, and whose every reported number is the
exact cost of the arcs and segments flown (checked against an independent quadrature)."""

import json
import math
from functools import lru_cache

import numpy as np
import pytest

import routeplan
from routeplan.core.analytic.single_radar import single_radar
from routeplan.errors import InputError, ScenarioError
from routeplan.model import Kinematics, NoFlyZone
from routeplan.planning.flyable import path_is_clear

from .conftest import menger_curvature, path_quadrature

SCENARIOS = "scenarios/"


@lru_cache(maxsize=None)
def _scenario(name):
    return routeplan.load_scenario(SCENARIOS + name)


@lru_cache(maxsize=None)
def _base(name):
    return routeplan.plan(_scenario(name))


@lru_cache(maxsize=None)
def _flown(name, fraction, start_heading=None, goal_heading=None):
    base = _base(name)
    vehicle = Kinematics(fraction * base.length, start_heading, goal_heading)
    return routeplan.plan(_scenario(name).replace(vehicle=vehicle))


def _quadrature(path, scenario):
    """An independent quadrature of the sampled path (h = length / 4000)."""
    return path_quadrature(path, *scenario.threat_arrays(), path.length / 4000)


CASES = [("single_radar_45.yaml", 0.2), ("single_radar_45.yaml", 0.05), ("two_radars_offset.yaml", 0.05),
         ("unequal_pair.yaml", 0.2), ("random_field_20.yaml", 0.05), ("mixed_radar_passive.yaml", 0.05)]


@pytest.mark.parametrize("name,fraction", CASES)
def test_flyable_route_respects_the_turn_radius_and_reports_its_exact_cost(name, fraction):
    res = _flown(name, fraction)
    scn = _scenario(name)
    radius = fraction * _base(name).length
    path = res.flight
    assert path is not None and path.radius == radius
    assert menger_curvature(path.sample(radius / 20)).max() <= 1 / radius + 1e-9
    assert res.flyable.min_margin >= -1e-8 * radius
    # every number is that of the path flown
    assert res.exposure == pytest.approx(path.exposure(scn), rel=1e-14)
    assert res.exposure == pytest.approx(_quadrature(path, scn), rel=1e-7)
    assert res.length == pytest.approx(path.length, rel=1e-15)
    assert sum(res.per_threat_exposure.values()) == pytest.approx(res.exposure, rel=1e-12)
    assert sum(res.flight_exposure) == pytest.approx(res.exposure, rel=1e-12)
    assert res.objective == pytest.approx(res.exposure + scn.length_price * res.length, rel=1e-15)
    assert np.allclose(res.waypoints[0], scn.start) and np.allclose(res.waypoints[-1], scn.goal, atol=1e-9)
    # no better than the unconstrained optimum, up to that plan's own resolution error
    base = _base(name)
    assert res.objective >= base.objective * (1 - 1e-5)  # the refined plan is within tol = 1e-5


def test_flyable_objective_is_above_the_exact_optimum_and_tends_to_it():
    exact = single_radar(1.0, 1.0, math.pi / 4).cost
    values = [_flown("single_radar_45.yaml", f).objective for f in (0.5, 0.2, 0.05)]
    assert all(v >= exact for v in values)
    assert values[0] > values[-1]
    assert values[-1] == pytest.approx(exact, rel=1e-5)


def test_json_carries_the_flight_legs():
    res = _flown("single_radar_45.yaml", 0.2)
    out = json.loads(json.dumps(res.to_dict()))
    flight = out["flight"]
    assert flight["turn_radius"] == res.flight.radius
    assert len(flight["segments"]) == len(res.flight.legs)
    assert sum(s["exposure"] for s in flight["segments"]) == pytest.approx(out["exposure"], rel=1e-12)
    assert sum(s["length"] for s in flight["segments"]) == pytest.approx(out["length"], rel=1e-12)
    for seg in flight["segments"]:
        if seg["kind"] != "S":
            assert seg["radius"] >= flight["turn_radius"]
            assert set(seg) >= {"center", "sweep"}
    assert flight["stage"]["corners"] == res.flyable.corners
    assert "flyable_s" in out["timings"]


def test_start_and_goal_headings_are_met():
    res = _flown("single_radar_45.yaml", 0.1, -math.pi / 2, math.pi)
    path = res.flight
    assert path.start.heading == pytest.approx(-math.pi / 2, abs=1e-9)
    end = path.end_pose()
    assert abs(math.remainder(end.heading - math.pi, 2 * math.pi)) < 1e-9
    goal = _scenario("single_radar_45.yaml").goal
    assert math.hypot(end.x - goal[0], end.y - goal[1]) < 1e-9
    assert menger_curvature(path.sample(path.radius / 20)).max() <= 1 / path.radius + 1e-9
    # a heading costs: never below the free-heading flyable route
    assert res.objective >= _flown("single_radar_45.yaml", 0.1).objective * (1 - 1e-7)


def test_flyable_route_stays_clear_of_obstacles():
    scn = routeplan.Scenario(
        [routeplan.Threat("R1", (0.0, 1.5)), routeplan.Threat("R2", (0.5, -1.6))], (-3.0, 0.0), (3.0, 0.2),
        no_fly=[NoFlyZone("block", [[-0.6, -0.5], [0.6, -0.5], [0.6, 0.5], [-0.6, 0.5]])],
        bounds=(-4, -4, 4, 4), vehicle=Kinematics(0.4))
    res = routeplan.plan(scn)
    assert path_is_clear(res.flight, scn.obstacles)
    assert menger_curvature(res.flight.sample(0.02)).max() <= 1 / 0.4 + 1e-9
    assert res.exposure == pytest.approx(_quadrature(res.flight, scn), rel=1e-7)


def test_flyable_planning_is_translation_invariant():
    scn = _scenario("unequal_pair.yaml")
    radius = 0.2 * _base("unequal_pair.yaml").length
    shift = np.array([100.0, -40.0])
    moved = scn.replace(threats=[routeplan.Threat(t.id, t.position + shift, t.power, t.kind) for t in scn.threats],
                        start=scn.start + shift, goal=scn.goal + shift,
                        bounds=tuple(np.array(scn.bounds) + np.tile(shift, 2)), vehicle=Kinematics(radius))
    a = _flown("unequal_pair.yaml", 0.2).objective
    b = routeplan.plan(moved).objective
    assert b == pytest.approx(a, rel=1e-5)  # the flyable stage (SLSQP) converges to ~1e-6


def test_vehicle_in_yaml_is_read_in_degrees_and_validated():
    scn = routeplan.loads_scenario("threats: [{id: a, position: [0, 0]}]\nstart: [-2, 0.5]\ngoal: [2, 0.5]\n"
                                   "vehicle: {turn_radius: 0.3, start_heading: 90}\n")
    assert scn.vehicle == Kinematics(0.3, math.pi / 2, None)
    with pytest.raises(ScenarioError) as err:
        routeplan.loads_scenario("start: [0, 0]\ngoal: [1, 0]\nvehicle: {turn_radius: -1, goal_heading: .inf}\n")
    text = str(err.value)
    assert "<string>:3:24: vehicle.turn_radius" in text and "vehicle.goal_heading" in text
    with pytest.raises(InputError):
        Kinematics(0.0)
    with pytest.raises(InputError):
        Kinematics(1.0, start_heading=float("nan"))
    with pytest.raises(InputError):
        routeplan.Scenario([], (0, 0), (1, 0), vehicle={"turn_radius": 1})


def test_exports_sample_the_arcs_with_the_exact_cumulative_exposure(tmp_path):
    from routeplan.io.export import cumulative_profile, route_points, write_export

    res = _flown("single_radar_45.yaml", 0.2)
    scn = _scenario("single_radar_45.yaml")
    length, exposure = cumulative_profile(res, scn)
    pts = route_points(res)
    assert len(pts) == len(length) > len(res.waypoints)
    assert exposure[-1] == pytest.approx(res.exposure, rel=1e-13) and length[-1] == pytest.approx(res.length, rel=1e-13)
    assert np.all(np.diff(exposure) > 0)
    # every sampled point lies on the path: on its leg's circle or segment
    assert np.max(np.abs(np.hypot(*np.diff(pts, axis=0).T) - np.diff(length))) < res.flight.radius / 8 * 0.01
    write_export(res, scn, tmp_path / "r.geojson")
    feature = json.loads((tmp_path / "r.geojson").read_text())["features"][0]
    assert len(feature["geometry"]["coordinates"]) == len(pts)
    assert feature["properties"]["turn_radius"] == res.flight.radius
    write_export(res, scn, tmp_path / "r.csv")
    rows = (tmp_path / "r.csv").read_text().splitlines()
    assert len(rows) == len(pts) + 1 and float(rows[-1].split(",")[3]) == pytest.approx(res.exposure, rel=1e-13)


def test_plot_draws_the_flown_arcs(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from routeplan.plotting import plot_plan

    res = _flown("single_radar_45.yaml", 0.2)
    fig, ax = plt.subplots()
    plot_plan(res, _scenario("single_radar_45.yaml"), ax=ax)
    line = [ln for ln in ax.lines if "flyable" in (ln.get_label() or "")]
    assert len(line) == 1
    xy = np.asarray(line[0].get_xydata())
    assert len(xy) > 3 * len(res.waypoints) / 2
    assert np.allclose(xy[0], res.waypoints[0]) and np.allclose(xy[-1], res.waypoints[-1])
    plt.close(fig)


def test_verify_checks_the_seed_and_is_kept_on_the_flown_result():
    pytest.importorskip("skfmm", reason="verify needs the [fmm] extra (scikit-fmm)")
    scn = _scenario("single_radar_45.yaml").replace(vehicle=Kinematics(0.2))
    res = routeplan.plan(scn, verify=True)
    assert res.flight is not None and res.verification is not None
    assert res.verification.ratio == pytest.approx(1.0, abs=1e-4)
    assert "verification" in res.to_dict() and "flight" in res.to_dict()


def test_clearance_is_the_signed_distance_of_every_piece():
    """The obstacles' clearance of each fillet segment (its distance, or minus its length
    inside) and arc sample (its distance, or minus its depth), computed only where a
    piece meets an obstacle, equals the formula computed for every piece, at corners
    that cross the obstacle and corners that clear it."""
    import shapely

    from routeplan.planning import flyable

    scn = routeplan.Scenario(
        [routeplan.Threat("R1", (0.0, 1.5))], (-3.0, 0.0), (3.0, 0.2),
        no_fly=[NoFlyZone("block", [[-0.6, -0.5], [0.6, -0.5], [0.6, 0.5], [-0.6, 0.5]]),
                NoFlyZone("tri", [[1.2, -0.4], [1.8, -0.4], [1.5, 0.3]])],
        bounds=(-4, -4, 4, 4), vehicle=Kinematics(0.3))
    corners = np.column_stack([np.linspace(-3.0, 3.0, 17), 0.3 * np.sin(np.linspace(0, 6, 17))])
    prob = flyable._Problem(corners, scn, {})
    rng = np.random.default_rng(4)
    obstacles = prob.obstacles
    crossing = 0
    for k in range(8):
        x = prob.x0() + rng.normal(0.0, 0.02 * k, prob.x0().size)
        seg, arc = prob._signed_distances(x)
        w, radii = prob.corners(x)
        a, b, centers, starts, turns = flyable._fillet_geometry(w, radii)
        lines = shapely.linestrings(np.stack([a, b], axis=1))
        inside = shapely.length(shapely.intersection(lines, obstacles))
        want_seg = np.where(inside > 0, -inside, shapely.distance(obstacles, lines))
        pts = shapely.points(flyable._arc_samples(centers, starts, turns, radii).reshape(-1, 2))
        d = np.where(shapely.contains(obstacles, pts), -shapely.distance(obstacles.boundary, pts),
                     shapely.distance(obstacles, pts))
        sagitta = radii * (1 - np.cos(np.abs(turns) / (2 * 8 - 2)))
        want_arc = d.reshape(len(radii), 8) - sagitta[:, None]
        np.testing.assert_array_equal(seg[:, 0], want_seg / prob.scale)
        np.testing.assert_array_equal(arc, want_arc / prob.scale)
        crossing += int((want_seg < 0).any() and (d < 0).any())
    assert crossing >= 4  # pieces inside the obstacles were compared, not only clear ones


def test_a_small_turn_radius_flies_the_corridor_at_the_plans_cost():
    """no_fly_corridor with turn radius 0.1: the route around the grown blocks, filleted,
    costs what the plan does (as the radius shrinks the flyable optimum tends to the
    polyline's), and its fillet is clear of the blocks. The sampled clearance once
    passed a fillet that grazed a corner, the exact check then refused the seed, and the
    route flown went straight past a radar at 15 × the plan's cost."""
    from routeplan.planner import _flyable_seeds
    from routeplan.planning.flyable import fly

    base = _scenario("no_fly_corridor.yaml")
    res = routeplan.plan(base)
    scn = base.replace(vehicle=Kinematics(0.1))
    seed = next(iter(_flyable_seeds(scn, res)))  # the plan around the blocks grown by half the radius
    out = fly(scn, seed, res.objective)
    assert path_is_clear(out.path, scn.obstacles)
    cost = out.path.exposure(scn) + scn.length_price * out.path.length
    assert cost <= res.objective * 1.002
