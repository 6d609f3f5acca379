"""Planning at an altitude and against range-limited threats: properties of the optimum,
checked against the converged direct method and against each other."""

import math

import numpy as np
import pytest

from routeplan import Constraints, Scenario, Threat, plan
from routeplan.core.polyline import resample
from routeplan.planning.refine import refine_route


def _min_distance(route, p):
    pts = resample(np.asarray(route, float), 2001)
    return float(np.hypot(*(pts - p).T).min())


def _over_weak(altitude):
    threats = [Threat("N", (0.0, 1.0), 1.0), Threat("S", (0.0, -1.0), 1.0), Threat("weak", (0.0, 0.0), 1e-3)]
    return Scenario(threats, (-2.0, 0.0), (2.0, 0.0), constraints=Constraints(length_price=1.0), altitude=altitude)


def test_a_route_at_altitude_flies_over_a_weak_threat_when_that_is_cheaper():
    high = plan(_over_weak(0.3))
    assert high.success and math.isfinite(high.exposure)
    assert _min_distance(high.waypoints, np.array([0.0, 0.0])) < 1e-9  # straight over the site
    # in the plane the same route would be infinite: it must go round, at a higher cost
    flat = plan(_over_weak(0.0))
    assert _min_distance(flat.waypoints, np.array([0.0, 0.0])) > 0.05
    over = _over_weak(0.3).field.route_exposure(flat.waypoints) + flat.length
    assert high.objective < over  # at altitude, the planar detour is worse than flying over
    assert high.objective < flat.objective


@pytest.mark.parametrize("altitude", [0.1, 0.4, 1.0])
def test_one_radar_at_altitude_matches_the_converged_direct_method(altitude):
    """A single radar between start and goal at height h: the optimum depends on h. The
    planner's objective is the best of the direct method run from seeds on both sides and
    straight over the site, to the refiner's tolerance."""
    scn = Scenario([Threat("R", (0.0, 0.0), 1.0)], (-1.0, 0.0), (1.0, 0.0),
                   constraints=Constraints(length_price=0.5), altitude=altitude)
    res = plan(scn)
    assert res.success
    seeds = [np.array([[-1.0, 0.0], [0.0, s], [1.0, 0.0]]) for s in (0.8, -0.8, 0.0)]
    best = min(refine_route(seed, scn, tol=1e-8, max_points=1025).objective for seed in seeds)
    assert res.objective == pytest.approx(best, rel=2e-5)
    assert res.objective <= best * (1 + 2e-5)


def test_a_range_limited_threat_is_avoided_at_no_cost_when_a_way_round_exists():
    scn = Scenario([Threat("R", (0.0, 0.0), 1.0, max_range=0.6), Threat("Q", (0.0, 2.0), 1.0, max_range=0.6)],
                   (-2.0, 0.0), (2.0, 0.0))
    res = plan(scn)
    assert res.exposure == 0.0
    assert _min_distance(res.waypoints, np.array([0.0, 0.0])) >= 0.6 - 1e-9


def test_leaving_a_range_ring_radially_is_the_optimum_when_the_start_is_inside():
    """From inside the ring of a lone radar, the least exposure is the radial exit:
    ∫_{r0}^{R} dr / r⁴ = (r0⁻³ − R⁻³) / 3 (any route must cross every range in between)."""
    r0, big = 0.4, 1.0
    scn = Scenario([Threat("R", (0.0, 0.0), 1.0, max_range=big)], (r0, 0.0), (3.0, 0.5))
    res = plan(scn)
    assert res.exposure == pytest.approx((r0**-3 - big**-3) / 3, rel=1e-4)
    assert res.exposure >= (r0**-3 - big**-3) / 3 * (1 - 1e-12)


def _world(altitude=0.35, angle=0.0, shift=(0.0, 0.0), reverse=False, ranges=True):
    c, s = math.cos(angle), math.sin(angle)

    def move(p):
        return (c * p[0] - s * p[1] + shift[0], s * p[0] + c * p[1] + shift[1])

    threats = [Threat("A", move((0.0, 0.4)), 1.0, elevation=0.1, max_range=1.5 if ranges else None),
               Threat("B", move((1.2, -0.3)), 0.7, max_range=1.2 if ranges else None,
                      min_range=0.2 if ranges else None),
               Threat("C", move((2.0, 0.6)), 0.5, "passive", elevation=0.2)]
    start, goal = move((-1.0, 0.0)), move((3.0, 0.2))
    if reverse:
        start, goal = goal, start
    return Scenario(threats, start, goal, constraints=Constraints(length_price=0.2), altitude=altitude)


def test_rigid_motions_and_reversal_leave_the_optimum_unchanged_at_altitude():
    base = plan(_world(ranges=False))
    assert base.success
    for other in (_world(angle=1.1, shift=(5.0, -3.0), ranges=False), _world(reverse=True, ranges=False)):
        res = plan(other)
        assert res.objective == pytest.approx(base.objective, rel=1e-5)


def test_rigid_motions_and_reversal_with_range_limits_agree_to_the_kinked_optimum():
    """With range limits the objective has a kink wherever the route crosses a range
    circle, and the refiner is a local method on it: the answers of moved copies differ
    by 0.4 % here (measured; a known limit, docs/real_world.md), never by more than 1 %."""
    base = plan(_world())
    for other in (_world(angle=1.1, shift=(5.0, -3.0)), _world(reverse=True)):
        res = plan(other)
        assert res.objective == pytest.approx(base.objective, rel=1e-2)


def test_every_method_reports_the_exact_cost_of_its_route():
    scn = _world()
    for method in ("refined", "roadmap", "straight", "minimax", "grid"):
        res = plan(scn, method)
        assert res.exposure == pytest.approx(scn.field.route_exposure(res.waypoints), rel=1e-12, abs=1e-300)
        assert res.objective >= plan(scn).objective * (1 - 1e-5)


def test_a_flyable_route_at_altitude_costs_what_its_samples_integrate_to():
    from routeplan import Kinematics

    scn = _world().replace(vehicle=Kinematics(0.3))
    res = plan(scn)
    pts = res.flight.sample(1e-4)
    mid = 0.5 * (pts[1:] + pts[:-1])
    ds = np.hypot(*np.diff(pts, axis=0).T)
    quad = float((scn.field.density(mid) * ds).sum())
    assert res.exposure == pytest.approx(quad, rel=1e-5)


def test_the_plan_figure_draws_each_range_ring_at_the_route_altitude(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    from routeplan.plotting import plot_scenario

    scn = _world()
    fig, ax = plt.subplots()
    plot_scenario(scn, ax=ax)
    rings = sorted(round(p.radius, 12) for p in ax.patches if isinstance(p, Circle) and p.get_linestyle() == ":")
    want = sorted(round(math.sqrt(t.max_range**2 - (scn.altitude - t.elevation) ** 2), 12)
                  for t in scn.threats if t.max_range)
    plt.close(fig)
    assert rings == want and len(rings) == 2
