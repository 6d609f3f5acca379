"""The planner's answer must not depend on inputs that cannot matter.

Metamorphic tests: a larger operating area never raises the optimum; reversing start
and goal, translating, rotating by 90 degrees and scaling (with the length price
scaled to match) leave it unchanged; a negligible far threat changes nothing; the
single-radar optimum is found whatever the bounds; ``success`` means the tolerance was
met; the global check (``verify=True``) agrees or replaces the plan with a better route.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

from routeplan import Constraints, RouteplanWarning, Scenario, Threat, load_scenario, plan
from routeplan.core.analytic import single_radar
from routeplan.analysis.rendezvous import rendezvous
from routeplan.planning.refine import resolution_error
from routeplan.io.scenario import load_rendezvous
from routeplan.verify import verification_bounds, verify_plan

from .conftest import ROOT

TOL = 1e-5  # the planner's default tolerance (relative)


def random_field(n, seed, scale=1.0, lam=1.0):
    """n radars uniform in a square at the density of random_field_20, bounds ``scale``
    times twice the field's half-width, start and goal on the grown field's boundary."""
    rng = np.random.default_rng([n, seed, 7])
    side = math.sqrt(n / 0.3125)
    sites = rng.uniform(0.0, side, (n, 2))
    powers = rng.uniform(0.5, 2.0, n)
    centre = np.full(2, side / 2)
    a = rng.uniform(0, 2 * math.pi)
    ends = []
    for ang in (a, a + math.pi + rng.uniform(-0.6, 0.6)):
        d = np.array([math.cos(ang), math.sin(ang)])
        ends.append(centre + 0.6 * side * d / np.abs(d).max())
    h = 1.2 * side * scale
    threats = [Threat(f"R{i}", p, w) for i, (p, w) in enumerate(zip(sites, powers))]
    return Scenario(threats, ends[0], ends[1], bounds=(centre[0] - h, centre[1] - h, centre[0] + h, centre[1] + h),
                    constraints=Constraints(length_price=lam), name=f"field_{n}_{seed}")


def transformed(scn, f, lam=None):
    """The scenario with every point mapped by ``f`` (and the bounds by its corners)."""
    corners = f(np.array([[scn.bounds[0], scn.bounds[1]], [scn.bounds[2], scn.bounds[3]]]))
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    threats = [dataclasses.replace(t, position=f(np.asarray(t.position)[None])[0]) for t in scn.threats]
    cons = scn.constraints if lam is None else Constraints(length_price=lam)
    return Scenario(threats, f(scn.start[None])[0], f(scn.goal[None])[0], bounds=(*lo, *hi), constraints=cons,
                    name=scn.name)


FIELDS = [(12, 0), (20, 1), (30, 2)]


@pytest.fixture(scope="module")
def base_plans():
    return {(n, s): plan(random_field(n, s)) for n, s in FIELDS}


@pytest.mark.parametrize("n,seed", FIELDS)
@pytest.mark.parametrize("scale", [3.0, 10.0])
def test_larger_operating_area_never_raises_the_optimum(base_plans, n, seed, scale):
    base = base_plans[(n, seed)]
    wide = plan(random_field(n, seed, scale))
    assert wide.objective <= base.objective * (1 + TOL)
    # and here the optimum does not leave the field: the same route, to the tolerance
    assert wide.objective == pytest.approx(base.objective, rel=TOL)
    assert wide.success == base.success  # and so does its status


@pytest.mark.parametrize("n,seed", FIELDS)
def test_start_goal_reversal_gives_the_same_objective(base_plans, n, seed):
    scn = random_field(n, seed)
    back = plan(scn.replace(start=scn.goal, goal=scn.start))
    assert back.objective == pytest.approx(base_plans[(n, seed)].objective, rel=TOL)


@pytest.mark.parametrize("n,seed", FIELDS[:2])
def test_translation_rotation_and_scaling_leave_the_optimum_unchanged(base_plans, n, seed):
    scn, base = random_field(n, seed), base_plans[(n, seed)].objective
    shift = plan(transformed(scn, lambda p: p + np.array([1.0e3, -2.0e3])))
    assert shift.objective == pytest.approx(base, rel=TOL)
    rot = plan(transformed(scn, lambda p: np.column_stack([-p[:, 1], p[:, 0]])))
    assert rot.objective == pytest.approx(base, rel=TOL)
    # x -> c x: radar exposure scales as c^-3 and length as c, so lambda -> lambda c^-4
    c = 7.0
    big = plan(transformed(scn, lambda p: c * p, lam=scn.length_price / c**4))
    assert big.objective * c**3 == pytest.approx(base, rel=TOL)


def test_a_negligible_far_threat_changes_nothing(base_plans):
    scn = random_field(20, 1)
    far = Threat("far", scn.start + np.array([300.0, 0.0]), 1e-9)
    wider = (min(scn.bounds[0], far.position[0] - 1), scn.bounds[1], max(scn.bounds[2], far.position[0] + 1),
             scn.bounds[3])
    res = plan(scn.replace(threats=list(scn.threats) + [far], bounds=wider))
    assert res.objective == pytest.approx(base_plans[(20, 1)].objective, rel=TOL)


SWEEP = [(r0, rf, th, h) for r0 in (0.4, 1.0, 2.5) for rf in (1.0, 1.5) for th in (15, 35, 55)
         for h in (3, 10, 100)]


@pytest.mark.parametrize("r0,rf,theta,half", SWEEP, ids=lambda v: str(v))
def test_single_radar_optimum_whatever_the_bounds(r0, rf, theta, half):
    sol = single_radar(r0, rf, math.radians(theta))
    if np.abs(sol.points(400)).max() >= 0.98 * half:
        pytest.skip("the analytic path leaves these bounds")
    t = math.radians(theta)
    scn = Scenario([Threat("R", (0.0, 0.0))], (r0, 0.0), (rf * math.cos(t), rf * math.sin(t)),
                   bounds=(-half, -half, half, half))
    res = plan(scn)
    assert res.exposure == pytest.approx(sol.cost, rel=TOL)  # Thm 3.3.1
    assert res.exposure >= sol.cost * (1 - 1e-12)  # no polyline beats the optimum
    assert res.length == pytest.approx(sol.length, rel=1.5e-3)  # worst observed 1.6e-4
    assert res.success


def test_single_radar_130_reaches_the_shooting_optimum():
    # the optimum of this length reaches range 4.56 (docs/errata.md): bounds of +-4 cut it
    scn = load_scenario(ROOT / "scenarios" / "single_radar_130.yaml")
    res = plan(scn)
    assert res.length <= scn.constraints.max_length
    assert res.exposure == pytest.approx(0.682781, abs=1e-4)  # single_radar_with_length
    assert res.exposure > 0.682780  # the shooting optimum is a lower bound for polylines
    boxed = plan(scn.replace(bounds=(-4.0, -4.0, 4.0, 4.0)))
    assert boxed.exposure > res.exposure + 5e-4  # the box binds
    assert np.abs(boxed.waypoints).max() <= 4.0


def test_rendezvous_does_not_depend_on_the_operating_area():
    prob = load_rendezvous(ROOT / "scenarios" / "rendezvous_two_ships.yaml")
    wide = dataclasses.replace(prob, bounds=(-10.0, -10.0, 10.0, 10.0))
    res = rendezvous(wide, points=129, samples=9)
    assert res.common_length == pytest.approx(1.25437, abs=3e-3)
    assert res.vehicles[1].optimal_length == pytest.approx(single_radar(1.0, 1.5, math.radians(35)).length,
                                                           rel=1e-4)


def test_resolution_error_estimates_a_second_order_tail():
    fs = [1.0 + 0.064 * 4.0**-k for k in range(5)]  # exact second order, limit 1
    assert resolution_error(fs) == pytest.approx((fs[-1] - 1.0) / fs[-1], rel=1e-12)
    assert resolution_error(fs[-2:]) == pytest.approx((fs[-2] - fs[-1]) / fs[-1])  # two stages: bounded by d
    assert resolution_error([1.0]) == math.inf
    assert resolution_error([1.0, 1.1, 1.2]) == math.inf  # not converging


@pytest.mark.parametrize("n,seed", FIELDS)
def test_success_means_the_tolerance_was_met(base_plans, n, seed):
    res = base_plans[(n, seed)]
    ref = plan(random_field(n, seed), method="fmm", grid=401)
    if res.success:
        assert res.objective <= ref.objective * (1 + TOL)


def test_verify_confirms_a_good_plan():
    pytest.importorskip("skfmm", reason="the global check needs scikit-fmm (extra [fmm])")
    scn = load_scenario(ROOT / "scenarios" / "random_field_20.yaml")
    res = plan(scn, verify=True)
    v = res.verification
    assert v.method == "fmm" and not v.replaced
    assert v.ratio <= 1 + TOL
    assert res.to_dict()["verification"]["objective"] == v.objective
    assert res.timings["verify_s"] > 0
    box = verification_bounds(scn, res.waypoints)
    assert box[0] >= scn.bounds[0] and box[2] <= scn.bounds[2]


def test_verify_replaces_a_worse_route_with_a_warning():
    pytest.importorskip("skfmm", reason="the global check needs scikit-fmm (extra [fmm])")
    scn = load_scenario(ROOT / "scenarios" / "single_radar_45.yaml")
    straight = plan(scn, method="straight")
    with pytest.warns(RouteplanWarning, match="better than the plan"):
        res = verify_plan(scn, straight)
    assert res.verification.replaced and res.verification.ratio > 1.1
    assert res.exposure == pytest.approx(single_radar(1.0, 1.0, math.radians(45)).cost, rel=TOL)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert not plan(scn, verify=True).verification.replaced


def test_a_check_that_cannot_be_made_keeps_the_plan_and_says_why(monkeypatch):
    pytest.importorskip("skfmm", reason="the global check needs scikit-fmm (extra [fmm])")
    from routeplan.baselines import fmm
    from routeplan.errors import NoRouteError

    # a passive sensor 0.01 from the goal: the continuous descent of the travel time does
    # not reach the goal; with the lattice descent (its fallback) disabled the check fails
    def stuck(*args, **kwargs):
        raise NoRouteError("the fast-marching geodesic did not reach the goal")

    monkeypatch.setattr(fmm, "_descend_lattice", stuck)
    scn = Scenario([Threat("P", (3.0, 1.01), kind="passive")], (0, 0), (3, 1), constraints=Constraints(length_price=0.2))
    plain = plan(scn)
    with pytest.warns(RouteplanWarning, match="could not be made"):
        res = plan(scn, verify=True)
    assert res.verification.message and math.isnan(res.verification.objective)
    assert res.objective == plain.objective and res.success == plain.success
    assert res.to_dict()["verification"]["message"]
