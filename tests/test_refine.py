"""The direct-method refiner on its own (Sec. 5.2): stage doubling, the resolution-error
estimate, statuses and messages, never worse than the seed, obstacle repair, the length
price and the hard length limit. Small, fast cases, pinned to the closed form."""

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

import routeplan
from routeplan.core.analytic.single_radar import single_radar
from routeplan.core.exposure import route_exposure
from routeplan.core.geometry import route_is_clear
from routeplan.core.polyline import polyline_length, resample
from routeplan.model import Constraints, NoFlyZone
from routeplan.planning import refine as refine_module
from routeplan.planning.refine import _repair, refine_at_price, refine_route, resolution_error
from routeplan.planning.results import Status

EXACT = single_radar(1.0, 1.0, math.pi / 4)


@pytest.fixture(scope="module")
def radar():
    return routeplan.load_scenario("scenarios/single_radar_45.yaml")


def _arc_seed(n=3):
    t = np.linspace(0.0, math.pi / 4, n)
    return 1.3 * np.column_stack([np.cos(t), np.sin(t)]) * np.where(np.arange(n)[:, None] % (n - 1) == 0, 1 / 1.3, 1)


def test_resolution_error_cases():
    assert resolution_error([]) == math.inf and resolution_error([2.0]) == math.inf
    assert resolution_error([1.2, 1.0]) == pytest.approx(0.2, rel=1e-15)  # two stages: bounded by d
    # second order: r = 1/4, tail d/3
    assert resolution_error([1.16, 1.04, 1.01]) == pytest.approx(0.03 / 3 / 1.01, rel=1e-12)
    # faster than second order is not trusted: r is raised to 1/4
    assert resolution_error([2.0, 1.0, 0.99]) == pytest.approx(0.01 / 3 / 0.99, rel=1e-12)
    # a slower geometric tail, r = 1/2
    assert resolution_error([1.4, 1.2, 1.1]) == pytest.approx(0.1 / 1.1, rel=1e-12)
    assert 1.0 - 0.1 == 0.9
    assert resolution_error([0.0, 1.0, 0.1]) == math.inf          # r = 0.9: not converging
    assert resolution_error([0.0, 1.0, 0.11]) == pytest.approx(0.89 * 0.89 / 0.11 / 0.11, rel=1e-12)
    assert resolution_error([1.0, 1.0, 1.0]) == 0.0               # no change at all
    assert resolution_error([1.0, 1.0, 1.1]) == math.inf          # a change after none
    assert resolution_error([-1.16, -1.04, -1.01]) == pytest.approx(0.03 / 3 / 1.01, rel=1e-12)
    assert resolution_error([5.0, 1.0, 0.0]) > 1e250              # relative to |f| floored at 1e-300


def test_refine_doubles_to_the_closed_form(radar):
    seed = _arc_seed()
    res = refine_route(seed, radar)
    assert res.status == Status.CONVERGED and res.success
    assert res.message == "objective changed by < 1e-05 (relative) at 513 points"
    points = [s.points for s in res.stages]
    assert points[0] == 9 and all(b == 2 * a - 1 for a, b in zip(points, points[1:]))
    assert all(s.valid for s in res.stages)
    assert res.objective == pytest.approx(EXACT.cost, rel=2e-5)
    assert res.objective >= EXACT.cost  # a polyline never beats the smooth optimum
    assert res.objective == pytest.approx(route_exposure(res.waypoints, radar), rel=1e-15)
    assert res.length == pytest.approx(polyline_length(res.waypoints), rel=1e-15)
    assert res.error_estimate == pytest.approx(resolution_error(res.valid_objectives), rel=1e-12)
    assert res.nit > 0 and res.nfev > 0
    assert np.allclose(res.waypoints[[0, -1]], seed[[0, -1]], atol=0)


def test_start_points_and_the_resolution_limit(radar):
    assert [s.points for s in refine_route(_arc_seed(), radar, start_points=5, max_points=9).stages] == [9]
    res = refine_route(_arc_seed(), radar, tol=1e-12, start_points=17, max_points=65)
    assert [s.points for s in res.stages] == [17, 33, 65]
    assert res.status == Status.ITERATION_LIMIT and not res.success
    assert res.message.startswith("reached 65 points without meeting tolerance 1e-12")
    assert res.message.endswith("; max_points=129 would allow another stage")  # what the caller can do
    assert math.isfinite(res.error_estimate) and res.error_estimate > 1e-12
    # the objectives of successive stages fall, and the estimate is of the last one
    objs = [s.objective for s in res.stages]
    assert all(b <= a for a, b in zip(objs, objs[1:]))
    assert res.objective == pytest.approx(objs[-1], rel=1e-15)


def test_tolerance_met_at_the_largest_resolution_is_converged(radar):
    res = refine_route(_arc_seed(), radar, tol=2e-2, max_points=17)
    assert res.status == Status.CONVERGED
    assert "at 17 points" in res.message
    assert res.objective == pytest.approx(EXACT.cost, rel=2e-2)


def test_an_estimated_error_within_tolerance_at_the_limit_is_converged(radar):
    """At the largest resolution the last change d exceeds tol but the estimated tail
    (d/3 for a second-order run) does not: converged, and the message says why."""
    probe = refine_route(_arc_seed(), radar, tol=1e-12, max_points=33)
    objs = [s.objective for s in probe.stages]
    change = abs(objs[-2] - objs[-1]) / objs[-1]
    assert probe.error_estimate < change  # second order: the tail is below the last step
    tol = math.sqrt(change * probe.error_estimate)
    res = refine_route(_arc_seed(), radar, tol=tol, max_points=33)
    assert res.status == Status.CONVERGED
    assert res.message.startswith("estimated resolution error ")
    assert f"<= {tol:g} (relative) at 33 points, the largest resolution allowed" in res.message
    assert res.error_estimate <= tol
    assert res.error_estimate == pytest.approx(probe.error_estimate, rel=1e-2)  # stage tolerances follow tol


def test_never_worse_than_a_seed_that_is_already_optimal(radar):
    seed = EXACT.points(1025)
    seed_cost = route_exposure(seed, radar)
    res = refine_route(seed, radar, max_points=513, start_points=513)
    # the 513-point stage is worse than the 1025-point seed: the seed comes back, unrefined
    assert res.objective == seed_cost and np.array_equal(res.waypoints, seed)
    assert res.status == Status.UNREFINED and not res.success
    assert res.message == ("refinement did not improve the seed route (last stage: reached 513 points without "
                           f"meeting tolerance 1e-05 (estimated resolution error {math.inf:.1e}))")
    assert math.isnan(res.error_estimate)
    assert res.stages[0].objective > seed_cost


def test_length_price_shortens_the_route(radar):
    free = refine_at_price(_arc_seed(), radar, 0.0, max_points=65)
    priced = refine_at_price(_arc_seed(), radar, 0.5, max_points=65)
    assert priced.length < free.length
    assert priced.objective == pytest.approx(priced.exposure + 0.5 * priced.length, rel=1e-14)
    assert priced.exposure > free.exposure


def test_hard_length_limit_is_met(radar):
    limit = 0.97 * EXACT.length
    scn = radar.replace(constraints=Constraints(max_length=limit))
    res = refine_route(_arc_seed(), scn, max_points=129)
    assert res.length <= limit * (1 + 1e-9)
    assert res.length == pytest.approx(limit, rel=1e-6)  # the limit is active
    assert res.exposure > EXACT.cost


def _blocked():
    zone = NoFlyZone("block", [[0.3, -0.3], [0.7, -0.3], [0.7, 0.3], [0.3, 0.3]])
    return routeplan.Scenario([routeplan.Threat("R", (0.5, 1.5))], (-1.0, 0.0), (2.0, 0.0), no_fly=[zone],
                              bounds=(-2, -2, 3, 3))


def test_refined_route_goes_around_an_obstacle():
    scn = _blocked()
    straight = np.array([scn.start, scn.goal])
    res = refine_route(straight, scn, scn.obstacles, max_points=65)
    assert route_is_clear(res.waypoints, scn.obstacles)
    assert all(s.valid for s in res.stages)
    assert res.objective == pytest.approx(route_exposure(res.waypoints, scn), rel=1e-15)


def test_repair_detours_each_cutting_segment_and_moves_points_out():
    scn = _blocked()
    w = np.array([[-1.0, 0.0], [0.5, 0.1], [2.0, 0.0]])  # a waypoint inside the block
    fixed = _repair(w, scn.obstacles, scn)
    assert fixed is not None and route_is_clear(fixed, scn.obstacles)
    assert np.allclose(fixed[[0, -1]], w[[0, -1]])
    assert len(fixed) > len(w)
    # the waypoint inside moved out to twice the margin (1e-4 of the field's extent), the
    # detours' corners pushed out by the margin (√2 of it at a mitred corner)
    block, margin = scn.obstacles[0], 1e-4 * scn.field_frame[1]
    d = np.array([block.exterior.distance(shapely.Point(p)) for p in fixed[1:-1]])
    moved = np.abs(d - 2 * margin) < 1e-12
    assert moved.sum() == 1 and np.all((d[~moved] >= margin * (1 - 1e-9)) & (d[~moved] <= margin * math.sqrt(2) * 1.0001))
    # nothing to repair: the same points back
    clear = np.array([[-1.0, 0.0], [0.5, -1.0], [2.0, 0.0]])
    assert np.array_equal(_repair(clear, scn.obstacles, scn), clear)


def test_repair_gives_up_when_no_detour_exists():
    wall = Polygon([(0.3, -2.5), (0.7, -2.5), (0.7, 2.5), (0.3, 2.5)])  # bounds to bounds
    scn = routeplan.Scenario([routeplan.Threat("R", (0.5, 1.5))], (-1.0, 0.0), (2.0, 0.0), bounds=(-2, -2, 3, 2))
    assert _repair(np.array([[-1.0, 0.0], [2.0, 0.0]]), [wall], scn) is None


def test_a_seed_that_is_the_optimum_by_symmetry_converges_back_to_itself():
    """Two equal radars mirrored across the straight route: the straight route is the
    optimum, every stage returns it, and the result says so (converged, the seed's own
    numbers, no resolution estimate since nothing was refined)."""
    pair = [routeplan.Threat("A", (0.0, 5.0), power=1e-9), routeplan.Threat("B", (0.0, -5.0), power=1e-9)]
    scn = routeplan.Scenario(pair, (-1.0, 0.0), (1.0, 0.0), bounds=(-2, -6, 2, 6),
                             constraints=Constraints(length_price=1.0))
    seed = np.array([[-1.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    res = refine_route(seed, scn)
    assert res.status == Status.CONVERGED and res.success
    assert res.message == "the seed route is optimal to the tolerance: refinement converged back to it"
    assert np.array_equal(res.waypoints, seed)
    assert res.objective == route_exposure(seed, scn) + 2.0 and math.isnan(res.error_estimate)
    assert [s.objective for s in res.stages] == [res.objective] * len(res.stages)  # no stage does better
    bent = refine_route(np.array([[-1.0, 0.0], [0.0, 0.3], [1.0, 0.0]]), scn)  # a seed that is not optimal
    assert bent.status == Status.CONVERGED and bent.message.startswith("objective changed by <")
    assert bent.objective == pytest.approx(res.objective, rel=1e-12) and bent.objective < 2 * math.hypot(1, 0.3)


def test_the_documented_defaults_are_the_defaults(radar):
    """refine_route / refine_at_price without options are the same run as with the
    values their docstrings state (stage_iterations 6, maxiter 100, max_points 513,
    penalty weight 100 × the seed's objective per unit area)."""
    seed = _arc_seed()
    plain = refine_route(seed, radar)
    stated = refine_route(seed, radar, tol=1e-5, max_points=513, stage_iterations=6, maxiter=100)
    assert np.array_equal(plain.waypoints, stated.waypoints) and plain.nit == stated.nit
    other = refine_route(seed, radar, stage_iterations=7)
    assert other.nit != plain.nit  # the option matters: the comparison above can fail
    at_price = refine_at_price(seed, radar, 0.0)
    assert np.array_equal(at_price.waypoints, plain.waypoints) and at_price.nit == plain.nit
    zone = [[0.95, 0.35], [1.15, 0.35], [1.15, 0.5], [0.95, 0.5]]  # on the optimal arc: the penalty acts
    scn = routeplan.Scenario(radar.threats, radar.start, radar.goal, bounds=radar.bounds,
                             no_fly=[NoFlyZone("Z", zone)])
    w0 = refine_route(seed, scn, obstacles=scn.obstacles, max_points=65)
    weight = 100.0 * route_exposure(seed, scn) / scn.field_frame[1] ** 2
    w1 = refine_route(seed, scn, obstacles=scn.obstacles, penalty_weight=weight, max_points=65)
    assert np.array_equal(w0.waypoints, w1.waypoints) and route_is_clear(w0.waypoints, scn.obstacles)
    w2 = refine_route(seed, scn, obstacles=scn.obstacles, penalty_weight=2 * weight, max_points=65)
    assert not np.array_equal(w0.waypoints, w2.waypoints)  # the weight matters here
    # the first stage has 2 K - 1 points for a seed of K (at least 9)
    long_seed = resample(_arc_seed(9), 10)
    assert [s.points for s in refine_route(long_seed, radar, max_points=19).stages] == [19]


def test_the_penalty_is_stiffened_three_times_before_the_repair(monkeypatch, radar):
    """A stage whose optimum stays inside an obstacle is solved again with the penalty
    ×10, up to three times; what is still inside is then repaired."""
    from routeplan.planning import refine as refine_mod

    calls = []
    real = refine_mod.newton_stage

    def stuck(obj, w, scenario, **kw):
        calls.append(obj.penalty_weight)
        res = real(obj, w, scenario, **kw)
        inside = res.waypoints.copy()
        inside[len(inside) // 2] = [0.65, 0.35]  # keep one waypoint in the zone
        return type(res)(**{**res.__dict__, "waypoints": inside})

    monkeypatch.setattr(refine_mod, "newton_stage", stuck)
    zone = [[0.55, 0.25], [0.75, 0.25], [0.75, 0.45], [0.55, 0.45]]
    scn = routeplan.Scenario(radar.threats, radar.start, radar.goal, bounds=radar.bounds,
                             no_fly=[NoFlyZone("Z", zone)])
    res = refine_route(_arc_seed(), scn, obstacles=scn.obstacles, max_points=9)
    assert len(calls) == 4
    assert res.stages[0].valid  # the repaired stage is a valid stage
    assert calls[1:] == pytest.approx([10 * calls[0], 100 * calls[0], 1000 * calls[0]], rel=1e-15)
    assert route_is_clear(res.waypoints, scn.obstacles)  # repaired


def _field_of(n, seed=4, side=10.0):
    rng = np.random.default_rng(seed)
    threats = [routeplan.Threat(f"T{i}", p, w) for i, (p, w) in enumerate(zip(rng.uniform(0, side, (n, 2)),
                                                                              rng.uniform(0.5, 2.0, n)))]
    return routeplan.Scenario(threats, (-1.0, -1.0), (side + 1, side + 1), bounds=(-2, -2, side + 2, side + 2),
                              constraints=Constraints(length_price=1.0))


def test_the_far_threats_linearised_by_default_on_a_larger_field():
    """``far_field_share`` (1e-3 by default, >= 50 threats): the same run as the stated
    default, and a different one with another share."""
    scn = _field_of(200, side=25.0)
    seed = routeplan.plan(scn, method="roadmap").waypoints
    plain = refine_route(seed, scn, max_points=65, start_points=17)
    stated = refine_route(seed, scn, max_points=65, start_points=17, far_field_share=1e-3)
    assert np.array_equal(plain.waypoints, stated.waypoints) and plain.nfev == stated.nfev
    other = refine_route(seed, scn, max_points=65, start_points=17, far_field_share=2e-3)
    assert not np.array_equal(other.waypoints, plain.waypoints)
    assert other.objective == pytest.approx(plain.objective, rel=1e-7)  # the same optimum (1.2e-8 apart)


def test_with_the_near_far_split_the_steps_linearise_nothing_more(monkeypatch):
    from routeplan.core import farfield
    from routeplan.planning import newton

    shares = []
    real = newton.Objective.split_far_field

    def spy(self, w, share, **kw):
        shares.append(share)
        return real(self, w, share, **kw)

    monkeypatch.setattr(newton.Objective, "split_far_field", spy)
    monkeypatch.setattr(farfield, "FAR_FIELD_SITES", 100)
    monkeypatch.setattr(refine_module, "REFINER_SPLIT_SITES", 100)
    scn = _field_of(300, side=30.0)
    seed = routeplan.plan(scn, method="roadmap").waypoints
    res = refine_route(seed, scn, max_points=65, start_points=17, far_field_tol=1e-6)
    assert shares and set(shares) == {0.0}  # the split bounds the far part; nothing linearised on top
    # the split's near part takes the differenced Hessians (only a plain field has the
    # closed-form ones): compared on the same Newton model, only the bound differs
    monkeypatch.setattr(newton, "EXACT_HESSIANS", False)
    exact = refine_route(seed, scn, max_points=65, start_points=17, far_field_share=0.0)
    assert res.objective == pytest.approx(exact.objective, rel=1e-12)  # 3e-15 apart (the bound: 1e-6)


@pytest.mark.parametrize("excess, status", [(0.0, Status.CONVERGED), (9.5, Status.CONVERGED),
                                            (10.5, Status.UNREFINED), (30.0, Status.UNREFINED)])
def test_a_converged_run_that_keeps_its_seed(excess, status):
    """When no stage beats the seed, a converged run whose last stage is within 10 tol of
    the seed's objective says the seed is optimal; one further off is unrefined."""
    from types import SimpleNamespace

    from routeplan.planning.refine import _result, _Run
    from routeplan.planning.results import StageRecord

    seed, tol, f = _arc_seed(), 1e-5, 2.0
    run = _Run(best=(f, seed, 1.5, 0.5), seed=seed, stages=[StageRecord(17, f * (1 + excess * tol), True, "")],
               history=[f * (1 + excess * tol)])
    res = _result(run, SimpleNamespace(nfev=3), Status.CONVERGED, "objective changed by < 1e-05", tol)
    assert res.status == status and res.waypoints is seed and res.objective == f
    if status == Status.CONVERGED:
        assert res.message == "the seed route is optimal to the tolerance: refinement converged back to it"
    else:
        assert res.message == "refinement did not improve the seed route (last stage: objective changed by < 1e-05)"
    assert math.isnan(res.error_estimate) and res.nfev == 3


def test_a_seed_outside_the_bounds_starts_from_its_projection():
    """Newton's steps are projected onto the operating area, so a seed with waypoints
    outside it starts from its projection. From outside, every projected step would jump
    the whole way back (here onto the radar's doorstep) and no line search could pass:
    the stage gave up after 1270 evaluations with the seed outside the bounds (found on
    a pop-up replan's way past a threat near the area's edge)."""
    from routeplan.planning.newton import NEWTON_STUCK, Objective, newton_stage

    scn = routeplan.Scenario([routeplan.Threat("R", (1.8, 0.0))], (1.9, -1.5), (1.9, 1.5), bounds=(-2, -2, 2, 2))
    seed = np.array([[1.9, -1.5], [2.6, -0.8], [3.2, 0.0], [2.6, 0.8], [1.9, 1.5]])
    projected = seed.copy()
    projected[1:-1] = np.clip(seed[1:-1], -2.0, 2.0)

    def stage(w):
        obj = Objective(scn, w[0], w[-1], [], 100.0, scn.length_price)
        return newton_stage(obj, w, scn, maxiter=100, ftol=1e-8), obj

    res, obj = stage(seed)
    ref, _ = stage(projected)
    assert res.message == ref.message == "Newton: relative reduction below tolerance" != NEWTON_STUCK
    assert np.array_equal(res.waypoints, ref.waypoints) and res.nit == ref.nit
    assert np.all(np.abs(res.waypoints) <= 2.0) and obj.nfev < 100
    assert res.objective == pytest.approx(route_exposure(res.waypoints, scn), rel=1e-12)


def test_a_seed_outside_the_bounds_is_never_the_result():
    """Far outside the bounds a route is cheap (λ = 0), so the unprojected seed beat
    every stage, and "never worse than the seed" returned the seed itself: a route
    outside the operating area (found on a pop-up replan whose way past the new threat
    left the bounds). The seed's projection is what the result is compared with."""
    scn = routeplan.Scenario([routeplan.Threat("R", (0.0, 0.0))], (-1.0, 0.0), (1.0, 0.0),
                             bounds=(-1.5, -1.5, 1.5, 1.5))
    seed = np.array([[-1.0, 0.0], [-10.0, 10.0], [10.0, 10.0], [1.0, 0.0]])
    res = refine_route(seed, scn)
    assert route_exposure(seed, scn) < 0.75 * res.objective  # far cheaper than the best route inside
    lo, hi = np.array(scn.bounds[:2]), np.array(scn.bounds[2:])
    assert np.all((res.waypoints >= lo) & (res.waypoints <= hi))
    assert res.objective == pytest.approx(route_exposure(res.waypoints, scn), rel=1e-14)
    assert res.status == Status.CONVERGED
    from routeplan.planning.pipeline import seed_candidate

    c = seed_candidate(seed, scn)
    assert np.all(np.abs(c.waypoints) <= 1.5)
    assert c.objective == pytest.approx(route_exposure(c.waypoints, scn), rel=1e-14)


def test_a_seed_through_a_no_fly_zone_is_never_the_result():
    """With a length price, the straight seed through a wide no-fly zone is cheaper than
    every clear stage; "never worse than the seed" returned that seed, through the zone.
    A clear stage now beats a seed that is not clear, whatever its objective."""
    zone = NoFlyZone("Z", [[-0.5, -2.0], [0.5, -2.0], [0.5, 2.0], [-0.5, 2.0]])
    scn = routeplan.Scenario([routeplan.Threat("R", (0.0, 3.5))], (-2.0, 0.0), (2.0, 0.0), bounds=(-4, -4, 4, 4),
                             no_fly=[zone], constraints=Constraints(length_price=1.0))
    seed = np.array([[-2.0, 0.0], [0.0, 0.0], [2.0, 0.0]])
    assert not route_is_clear(seed, scn.obstacles)
    res = refine_route(seed, scn, scn.obstacles)
    assert route_is_clear(res.waypoints, scn.obstacles)
    assert res.status != Status.UNREFINED and res.objective > route_exposure(seed, scn) + 4.0  # dearer than the seed
    assert res.objective == pytest.approx(route_exposure(res.waypoints, scn) + polyline_length(res.waypoints),
                                          rel=1e-14)


def test_a_stage_stops_softly_only_where_its_newton_model_is_positive_definite():
    """A single radar, start at range 0.4 and goal at range 1, 55° apart (Thm 3.3.1):
    the roadmap's least-weight route refined in stages from 33 points. Its stages used to
    stop softly after damped steps that gained little each, in a region where the
    stiffened Newton model is indefinite: 5.5394, 5.5386, 5.5376, 5.5364 at 65-513
    points, ``iteration_limit`` 0.1 % above the optimum 5.53098. Now it converges to it
    (a stage stops softly only where its model is positive definite and predicts little
    left, ``newton._model_gain``)."""
    from routeplan.planning.pipeline import candidates
    from routeplan.planning.roadmap import build_roadmap

    theta = math.radians(55.0)
    sol = single_radar(0.4, 1.0, theta)
    scn = routeplan.Scenario([routeplan.Threat("R", (0.0, 0.0))], (0.4, 0.0), (math.cos(theta), math.sin(theta)),
                             bounds=(-3.0, -3.0, 3.0, 3.0))
    seed = candidates(build_roadmap(scn), scn, 6, "dijkstra")[0].waypoints
    res = refine_route(seed, scn, tol=1e-5, max_points=513, start_points=33)
    assert res.status == Status.CONVERGED
    assert res.exposure == pytest.approx(sol.cost, rel=1e-5)
    assert res.exposure >= sol.cost * (1 - 1e-12)  # no polyline beats the optimum


def test_a_loose_stage_stops_only_where_its_model_predicts_little_left():
    """The same single radar: each roadmap topology's one-stage run at 33 points (as the
    coarse stage runs it, ``stage_ftol=1e-4``) ends within 1e-3 of the same run taken
    to 400 steps. Stopping on small gains alone (where the stiffened model was positive
    definite), the third topology's run stopped at 5.854 after 13 damped steps, 5.8 %
    above its 5.5318: the model predicted far more left than each step gained."""
    from routeplan.planning.pipeline import SEED_STAGE_FTOL, candidates
    from routeplan.planning.roadmap import build_roadmap

    theta = math.radians(55.0)
    scn = routeplan.Scenario([routeplan.Threat("R", (0.0, 0.0))], (0.4, 0.0), (math.cos(theta), math.sin(theta)),
                             bounds=(-3.0, -3.0, 3.0, 3.0))
    cands = candidates(build_roadmap(scn), scn, 6, "dijkstra")
    assert len(cands) >= 3
    for c in cands:
        loose = refine_route(c.waypoints, scn, tol=1e-5, max_points=33, start_points=33, stage_iterations=3,
                             stage_ftol=SEED_STAGE_FTOL)
        long = refine_route(c.waypoints, scn, tol=1e-5, max_points=33, start_points=33, stage_iterations=3,
                            maxiter=400)
        assert loose.objective >= long.objective * (1 - 1e-9)
        assert loose.objective <= long.objective * (1 + 1e-3)


def test_length_gradient_is_the_difference_of_unit_vectors_and_skips_empty_segments():
    """``length_and_grad``: the length, and per waypoint the unit vector of the segment
    before less that of the segment after (a segment of no length adds nothing; a
    lone point has length 0 and no gradient), checked against central differences."""
    from routeplan.core.polyline import length_and_grad

    rng = np.random.default_rng(3)
    w = rng.normal(size=(9, 2))
    w[5] = w[4]  # a segment of no length
    ln, g = length_and_grad(w)
    assert ln == pytest.approx(float(np.hypot(*np.diff(w, axis=0).T).sum()), rel=1e-15)
    for i in (0, 2, 8):
        for c in (0, 1):
            e = np.zeros_like(w)
            e[i, c] = 1e-6
            fd = (length_and_grad(w + e)[0] - length_and_grad(w - e)[0]) / 2e-6
            assert g[i, c] == pytest.approx(fd, abs=1e-8)
    unit = lambda v: v / np.hypot(*v)  # noqa: E731
    assert np.array_equal(g[4], unit(w[4] - w[3]))  # the empty segment 4-5 adds nothing
    assert np.array_equal(g[5], -unit(w[6] - w[5]))
    assert length_and_grad(w[:1]) == (0.0, pytest.approx(np.zeros((1, 2))))


def test_known_seed_costs_change_no_bit_of_a_run():
    """``seed_costs``, the seed's exact costs from an earlier run (as the race and the
    finals pass them), give the run it would have been without them, bit for bit, from
    a refined seed and from a seed outside the roadmap (``seed_candidate``)."""
    from routeplan.planning.pipeline import seed_candidate

    scn = routeplan.load_scenario("scenarios/random_field_20.yaml")
    first = refine_route(np.array([scn.start, scn.goal]), scn, start_points=33, max_points=33)
    seed = seed_candidate(resample(np.array([scn.start, [scn.goal[0], scn.start[1]], scn.goal]), 33), scn)
    assert seed.exact and (seed.objective, seed.exposure, seed.length) == refine_module._exact(
        seed.waypoints, scn.field, scn.length_price)  # the refiner's own costs, to the bit
    for w, costs in ((first.waypoints, (first.objective, first.exposure, first.length)),
                     (seed.waypoints, (seed.objective, seed.exposure, seed.length))):
        plain = refine_route(w, scn, start_points=65, max_points=129)
        known = refine_route(w, scn, start_points=65, max_points=129, seed_costs=costs)
        assert np.array_equal(plain.waypoints, known.waypoints) and plain.objective == known.objective
        assert [s.objective for s in plain.stages] == [s.objective for s in known.stages]


def test_a_run_can_go_on_from_its_seed_s_waypoints_as_they_are(monkeypatch):
    """``resample_seed=False`` at the seed's own resolution: the first stage starts from the
    seed's waypoints (a coarse stage continued where it stopped); by default they are
    spread evenly along it first. Either way the result is never worse than the seed."""
    scn = routeplan.Scenario([routeplan.Threat("A", (0.0, 0.6)), routeplan.Threat("B", (1.5, -0.5), 2.0)],
                             (-3.0, 0.0), (3.0, 0.0), bounds=(-5, -5, 5, 5))
    seed = refine_route(np.array([[-3.0, 0.0], [0.0, -1.5], [3.0, 0.0]]), scn, max_points=33, start_points=33,
                        maxiter=4).waypoints
    starts = []
    real = refine_module.newton_stage

    def stage(obj, w, scenario, **kw):
        starts.append(np.array(w))
        return real(obj, w, scenario, **kw)

    monkeypatch.setattr(refine_module, "newton_stage", stage)
    kept = refine_route(seed, scn, max_points=33, start_points=33, resample_seed=False)
    spread = refine_route(seed, scn, max_points=33, start_points=33)
    assert np.array_equal(starts[0], seed)
    assert not np.allclose(starts[1], seed) and np.allclose(starts[1], resample(seed, 33))
    seed_obj = route_exposure(seed, scn) + polyline_length(seed)
    assert kept.objective <= seed_obj and spread.objective <= seed_obj


def _per_threat_passes(monkeypatch):
    """The routes whose every threat's exposure the refiner's split computed."""
    from routeplan.core.field import ThreatField

    seen = []
    real = ThreatField.route_exposure

    def spy(self, w, per_threat=False):
        if per_threat:
            seen.append(np.array(w, float))
        return real(self, w, per_threat=per_threat)

    monkeypatch.setattr(ThreatField, "route_exposure", spy)
    return seen


def test_a_run_keeps_the_faint_threats_chosen_on_a_converged_route(monkeypatch):
    """A run's stages after the first keep the threats chosen on a converged route (the
    second stage's start, the first stage's result at twice the resolution; or the first
    stage's when it continues an earlier run, ``prior``) instead of ranking every threat
    again: the same optimum as choosing them at every stage, with fewer passes over the
    threats' exposures."""
    from routeplan.planning import newton

    scn = _field_of(200, side=25.0)
    seed = routeplan.plan(scn, method="roadmap").waypoints
    seen = _per_threat_passes(monkeypatch)
    res = refine_route(seed, scn, max_points=129, start_points=17)
    assert len(res.stages) >= 4 and [len(w) for w in seen] == [17, 33]  # the seed's, then a converged one's
    real = newton.Objective.split_far_field
    monkeypatch.setattr(newton.Objective, "split_far_field",
                        lambda self, w, share, carry=None: real(self, w, share))
    seen.clear()
    every = refine_route(seed, scn, max_points=129, start_points=17)
    assert len(seen) == len(every.stages)
    # the kept choice differs from a fresh one only at its margin: 2.4e-8 apart here (tol 1e-5)
    assert res.objective == pytest.approx(every.objective, rel=1e-7)
    monkeypatch.setattr(newton.Objective, "split_far_field", real)
    half = resample(res.waypoints, 33)
    seen.clear()
    more = refine_route(half, scn, max_points=129, prior=res.valid_objectives[:2])
    assert len(more.stages) >= 2 and [len(w) for w in seen] == [65]  # continuing: chosen once


def test_threats_no_longer_faint_on_the_next_stage_s_route_are_chosen_again(monkeypatch):
    """The kept choice holds only while the linearised threats contribute at most twice
    their share along the new route: a route that now passes beside one of them ranks
    every threat again, and that threat is costed exactly."""
    rng = np.random.default_rng(3)
    threats = [routeplan.Threat(f"T{i}", p, 1.0) for i, p in enumerate(rng.uniform(2, 8, (80, 2)))]
    threats.append(routeplan.Threat("LONE", (5.0, -20.0), 1.0))
    scn = routeplan.Scenario(threats, (0.0, 0.0), (10.0, 10.0), bounds=(-2, -25, 12, 12))
    from routeplan.planning.newton import Objective

    seen = _per_threat_passes(monkeypatch)
    far_away = np.linspace((0.0, 0.0), (10.0, 10.0), 17)
    obj = Objective(scn, far_away[0], far_away[-1], [], 0.0)
    obj.split_far_field(far_away, 1e-2)
    assert obj.far is not None and len(seen) == 1
    lone = tuple(obj.all_threats.sites[len(threats) - 1])
    assert lone not in set(map(tuple, obj.threats.sites))  # linearised
    again = resample(far_away, 33)  # the same route, twice the resolution: the choice kept
    obj.split_far_field(again, 1e-2, carry=scn.field.route_exposure(far_away))
    assert len(seen) == 1 and obj.far is not None
    # a stage that ended on a route passing 0.3 from it
    beside = resample(np.array([(0.0, 0.0), (0.0, -19.7), (10.0, -19.7), (10.0, 10.0)]), 17)
    obj.split_far_field(resample(beside, 33), 1e-2, carry=scn.field.route_exposure(beside))
    assert len(seen) == 2
    assert lone in set(map(tuple, obj.threats.sites))  # costed exactly
