"""Prescribed lengths (Eq. 5.10), loitering, the exposure-length curve and the
isochronous rendezvous of Sec. 6.2."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from routeplan import Constraints, Scenario, Threat, load_scenario, plan, route_exposure
from routeplan.core.analytic import single_radar
from routeplan.cli import main
from routeplan.errors import NoRouteError, ScenarioError
from routeplan.planning.fixed_length import fixed_length_route
from routeplan.analysis.pareto import exposure_at_length
from routeplan.analysis.rendezvous import rendezvous
from routeplan.io.scenario import load_rendezvous, loads_rendezvous, loads_scenario
from routeplan.analysis.shooting import polar_with_length, single_radar_with_length

from .conftest import RENDEZVOUS, ROOT, pixels_of

TH45 = math.radians(45.0)
SHIPS = ROOT / "scenarios" / "rendezvous_two_ships.yaml"


@pytest.fixture(scope="module")
def radar45():
    return load_scenario(ROOT / "scenarios" / "single_radar_45.yaml")


@pytest.fixture(scope="module")
def ships():
    return rendezvous(load_rendezvous(SHIPS), points=129, samples=9)


# --- routes of prescribed length --------------------------------------------------------

@pytest.mark.parametrize("length", [1.0, 1.2])
def test_fixed_length_agrees_with_shooting_when_shortened(radar45, length):
    seed = single_radar(1.0, 1.0, TH45).points(257)
    direct = fixed_length_route(radar45, seed, length)
    shot = single_radar_with_length(1.0, 1.0, TH45, length)
    assert direct.converged and direct.minimum
    assert direct.length == pytest.approx(length, rel=1e-12)
    assert direct.exposure == pytest.approx(shot.cost, rel=2e-5)  # measured 6.2e-6, 5.6e-6 (257 points)
    assert direct.exposure >= shot.cost * (1 - 1e-12)  # a polyline cannot beat the extremal
    assert direct.price == pytest.approx(shot.price, rel=1e-4)  # measured 3.3e-5, 2.3e-5
    assert direct.exposure == pytest.approx(route_exposure(direct.waypoints, radar45), rel=1e-15)


@pytest.mark.parametrize("length", [1.4, 2.0])
def test_loitering_extremals_by_shooting_and_direct_method(radar45, length):
    shot = single_radar_with_length(1.0, 1.0, TH45, length)
    assert shot.length == pytest.approx(length, rel=1e-9)
    assert shot.price < 0  # longer than l* = 1.3229: the path loiters
    assert np.all(1 + shot.price * shot.radius**4 > 0)  # Legendre's condition (Prop. 5.3.1)
    direct = fixed_length_route(radar45, single_radar(1.0, 1.0, TH45).points(257), length)
    assert direct.converged and direct.minimum
    assert direct.exposure == pytest.approx(shot.cost, rel=1e-4)
    assert direct.price == pytest.approx(shot.price, rel=2e-3)
    assert shot.cost > single_radar(1.0, 1.0, TH45).cost  # dearer than the optimum


def test_multiplier_turns_at_the_critical_value():
    # lambda(l) falls below 0 past l*, reaches lambda_c near l = 1.8 and rises back
    lam = {v: single_radar_with_length(1.0, 1.0, TH45, v).price for v in (1.4, 1.8, 2.5)}
    assert lam[1.8] < lam[1.4] < 0 and lam[1.8] < lam[2.5] < 0
    assert lam[1.8] == pytest.approx(-0.02257, abs=2e-4)


def test_polar_shooting_with_length_two_unequal_radars():
    # radar of power 3 at the origin, unit radar at (1, 0), Eq. (6.25) with alpha = 3
    a, b, length = (0.5, -0.5), (0.5, 0.5), 1.02
    shot = polar_with_length([[0.0, 0.0], [1.0, 0.0]], [3.0, 1.0], a, b, length)
    assert shot.length == pytest.approx(length, rel=1e-10) and shot.price > 0
    scn = Scenario([Threat("A", (0, 0), 3.0), Threat("B", (1, 0), 1.0)], a, b, bounds=(-3, -4, 4, 4),
                   constraints=Constraints(max_length=length))
    res = plan(scn)
    assert res.exposure == pytest.approx(shot.cost, rel=1e-5)  # direct method vs shooting


def test_polar_shooting_with_length_matches_single_radar_shooting():
    one = single_radar_with_length(1.0, 1.0, TH45, 1.4)
    twin = polar_with_length([[0.0, 0.0], [0.0, 0.0]], [1.0, 1.0], (1.0, 0.0), (math.cos(TH45), math.sin(TH45)), 1.4)
    assert twin.cost == pytest.approx(2 * one.cost, rel=1e-9)
    assert twin.price == pytest.approx(2 * one.price, rel=1e-7)


@pytest.mark.parametrize("kink", [0.0, 1e-300, 1e-150, 1e-100, 1e-12])
def test_fixed_length_from_a_straight_seed(kink):
    """A straight seed (or one bent by a tiny kink) has no length gradient across it, so
    the multiplier could not be found: the kink of 1e-100 overflowed (a RuntimeWarning)
    and every one returned the chord's length, not the one asked for. The seed is now
    bent first, on the side of the lower exposure: the route of the prescribed length,
    converged, a minimum, on the side and at the exposure (to the discretisation: the
    offsets move along the seed's normals) of the better of two seeds bent by hand."""
    import warnings

    scn = Scenario([Threat("R", (0.5, 0.3))], start=(0, 0), goal=(1, 0))
    seed = np.array([[0.0, 0.0], [0.5, kink], [1.0, 0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = fixed_length_route(scn, seed, 1.2, points=33)
    assert r.converged and r.minimum
    assert r.length == pytest.approx(1.2, rel=1e-12)
    assert r.exposure == pytest.approx(route_exposure(r.waypoints, scn.threats), rel=1e-14)
    by_hand = [fixed_length_route(scn, np.array([[0.0, 0.0], [0.5, side * 0.3], [1.0, 0.0]]), 1.2, points=33)
               for side in (1.0, -1.0)]
    best = min((b for b in by_hand if b.converged), key=lambda b: b.exposure)
    assert np.sign(r.waypoints[16, 1]) == np.sign(best.waypoints[16, 1]) == -1.0  # away from the radar
    assert r.exposure == pytest.approx(best.exposure, rel=1e-3)


def test_fixed_length_rejects_impossible_lengths(radar45):
    seed = single_radar(1.0, 1.0, TH45).points(33)
    with pytest.raises(ValueError, match="straight distance"):
        fixed_length_route(radar45, seed, 0.999 * 2 * math.sin(TH45 / 2))


def test_exposure_at_length_curve_has_its_minimum_at_l_star(radar45):
    sol = single_radar(1.0, 1.0, TH45)
    lengths = [1.0, 1.15, sol.length, 1.5, 1.8]
    pts = exposure_at_length(radar45, lengths, points=129)
    cost = [p.exposure for p in pts]
    assert min(cost) == pytest.approx(sol.cost, rel=1e-4) and np.argmin(cost) == 2
    assert np.all(np.diff(cost[:3]) < 0) and np.all(np.diff(cost[2:]) > 0)
    assert pts[0].price > pts[1].price > 0 > pts[3].price > pts[4].price  # dJ/dL = -price
    assert abs(pts[2].price) < 1e-4  # at l* the length is free
    for p, v in zip(pts, lengths):
        assert p.length == pytest.approx(v, rel=1e-12)
    shot = single_radar_with_length(1.0, 1.0, TH45, 1.8)
    assert pts[-1].exposure == pytest.approx(shot.cost, rel=1e-4)


def test_exposure_at_length_beyond_60_degrees_keeps_falling():
    # Fig. 5.10, theta_f = 65 deg: no unconstrained optimum (Thm 3.3.1); every longer
    # route of prescribed length is cheaper, always at a positive price of length
    th = math.radians(65.0)
    scn = Scenario([Threat("R", (0.0, 0.0))], (1.0, 0.0), (math.cos(th), math.sin(th)), bounds=(-4, -4, 4, 4))
    pts = exposure_at_length(scn, [1.2, 1.6, 2.2], points=97)
    cost = [p.exposure for p in pts]
    assert np.all(np.diff(cost) < 0) and all(p.price > 0 for p in pts)
    shot = single_radar_with_length(1.0, 1.0, th, 1.6)
    assert pts[1].exposure == pytest.approx(shot.cost, rel=2e-4)


def test_cli_pareto_exact(tmp_path, capsys):
    png = tmp_path / "exact.png"
    path = ROOT / "scenarios" / "single_radar_45.yaml"
    assert main(["pareto", str(path), "--lengths", "1.2,1.5", "--exact", "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["exact"] and [p["status"] for p in out["points"]] == ["ok", "ok"]
    assert out["points"][0]["price"] > 0 > out["points"][1]["price"]  # 1.5 > l*: loitering
    assert out["points"][1]["length"] == pytest.approx(1.5, rel=1e-12)
    assert pixels_of(png, "tab:blue") > 100 and pixels_of(png, "tab:orange") > 20  # the curve and the loitering point
    assert main(["pareto", str(path), "--lengths", "0.5", "--exact"]) == 2


# --- the two-ship rendezvous of Sec. 6.2 ------------------------------------------------

def test_two_ship_rendezvous_reproduces_sec_6_2(ships):
    s1, s2 = ships.vehicles
    # individual optima: closed forms with the true geometry (erratum, docs/errata.md: ship 2 is
    # R_o = 1, R_f = 1.5, theta_f = 35 deg, not R_f = 1.5 cos 10 deg)
    assert s1.optimal_length == pytest.approx(single_radar(1.0, 1.0, TH45).length, rel=1e-5)
    assert s2.optimal_length == pytest.approx(single_radar(1.0, 1.5, math.radians(35)).length, rel=1e-5)
    assert s1.optimal_length == pytest.approx(1.322899, abs=2e-5)
    assert s2.optimal_length == pytest.approx(1.187636, abs=2e-5)
    assert s2.optimal_length < ships.common_length < s1.optimal_length
    assert ships.common_length == pytest.approx(1.25437, abs=1e-4)
    # isochronous: both fly the common length; ship 1 shortens, ship 2 loiters
    for v in ships.vehicles:
        assert v.length == pytest.approx(ships.common_length, rel=1e-10)
        assert v.exposure == pytest.approx(route_exposure(v.waypoints, load_scenario_from(v)), rel=1e-14)
    assert s1.price > 0 > s2.price
    # the upper level: the composite slope vanishes, sum of multipliers = 0
    assert abs(s1.price + s2.price) <= 1e-3 * abs(s1.price)
    assert ships.total_exposure == pytest.approx(s1.exposure + s2.exposure, rel=1e-15)
    around = ships.composite([ships.common_length - 0.03, ships.common_length + 0.03])
    assert np.all(around > ships.total_exposure)


def load_scenario_from(vehicle):
    problem = load_rendezvous(SHIPS)
    return problem.scenario(vehicle.id)


def test_rendezvous_json_contract(tmp_path, capsys):
    png = tmp_path / "rv.png"
    assert main(["rendezvous", str(SHIPS), "--json", "--points", "65", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"common_length", "total_exposure", "vehicles"} <= set(out)
    for v in out["vehicles"]:
        assert {"id", "optimal_length", "length_range", "length", "exposure", "waypoints"} <= set(v)
        assert v["length"] == pytest.approx(out["common_length"], rel=1e-10)
        assert v["length_range"][0] < v["optimal_length"]
    assert [v["id"] for v in out["vehicles"]] == ["ship1", "ship2"]
    assert pixels_of(png, "C0") > 200 and pixels_of(png, "C1") > 200  # both ships' routes and curves


def test_disjoint_length_ranges_are_reported_prop_6_2_1(tmp_path, capsys):
    text = SHIPS.read_text().replace("- {id: ship1, start: [1.0, 0.0]}",
                                     "- {id: ship1, start: [1.0, 0.0], max_length: 0.8}")
    problem = loads_rendezvous(text, "short.yaml")
    with pytest.raises(NoRouteError, match=r"ship1: \[0\.765.*, 0\.8\]; ship2: \[0\.89"):
        rendezvous(problem, points=33, samples=3)
    path = tmp_path / "short.yaml"
    path.write_text(text)
    assert main(["rendezvous", str(path), "--points", "33"]) == 3
    assert "Prop. 6.2.1" in capsys.readouterr().err


def test_rendezvous_yaml_errors_name_each_vehicle():
    text = """\
threats:
  - {id: R, position: [0.0, 0.0]}
vehicles:
  - {id: V1, start: [0.0, 0.0]}
  - {id: V1, start: [9.0, 9.0]}
  - {id: V3, start: [1.0, 1.0], max_length: 0.1}
goal: [1.0, 0.5]
bounds: [-2, -2, 2, 2]
"""
    with pytest.raises(ScenarioError) as info:
        loads_rendezvous(text, "v.yaml")
    got = {(i.field, i.line) for i in info.value.issues}
    assert ("vehicles[0].start", 4) in got  # on the radar
    assert ("vehicles[1].id", 5) in got  # duplicate id
    assert ("vehicles[1].start", 5) in got  # outside the bounds
    assert ("vehicles[2].max_length", 6) in got  # shorter than its straight line
    with pytest.raises(ScenarioError, match="not both"):
        loads_rendezvous("start: [1, 1]\nvehicles: [{id: A, start: [2, 2]}]\ngoal: [3, 3]\n", "b.yaml")
    with pytest.raises(ScenarioError, match="rendezvous"):
        loads_scenario(SHIPS.read_text(), "s.yaml")
    assert main(["plan", str(SHIPS)]) == 2


def test_bundled_rendezvous_scenarios_validate():
    assert RENDEZVOUS, "a rendezvous scenario is bundled"
    assert main(["validate", *map(str, RENDEZVOUS)]) == 0
