"""Baselines: every method returns a valid, exactly scored route; the seed's minimax figures."""

import json
import math

import numpy as np
import pytest

from routeplan import Scenario, Threat, compare, load_scenario, plan, route_exposure
from routeplan.core.analytic import single_radar
from routeplan.baselines import grid_route, minimax_route, straight_route
from routeplan.cli import main
from routeplan.core.geometry import route_is_clear

from .conftest import SCENARIOS, pixels_of

BASELINES = ["straight", "minimax", "grid", "fmm"]


def _check_valid(res, scn):
    wp = res.waypoints
    np.testing.assert_array_equal(wp[0], scn.start)
    np.testing.assert_array_equal(wp[-1], scn.goal)
    xmin, ymin, xmax, ymax = scn.bounds
    assert np.all((wp[:, 0] >= xmin) & (wp[:, 0] <= xmax) & (wp[:, 1] >= ymin) & (wp[:, 1] <= ymax))
    assert route_is_clear(wp, scn.obstacles)
    assert res.exposure == route_exposure(wp, scn)
    assert res.objective == pytest.approx(res.exposure + scn.length_price * res.length, rel=1e-15)
    assert math.isfinite(res.objective)


@pytest.mark.parametrize("method", BASELINES)
@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_every_baseline_plans_every_bundled_scenario(method, path):
    if method == "fmm":
        pytest.importorskip("skfmm")
    scn = load_scenario(path)
    opts = {"grid": {"resolution": 81}, "fmm": {"grid": 201}}.get(method, {})
    res = plan(scn, method=method, **opts)
    assert res.method == method
    _check_valid(res, scn)


def test_straight_goes_around_no_fly_zones_by_the_shortest_way():
    scn = load_scenario("scenarios/no_fly_corridor.yaml")
    wp, info = straight_route(scn)
    assert route_is_clear(wp, scn.obstacles)
    direct = math.hypot(*(np.subtract(scn.goal, scn.start)))
    length = float(np.hypot(*np.diff(wp, axis=0).T).sum())
    assert direct <= length < 1.05 * direct  # the corridor leaves a nearly straight way
    free = Scenario([Threat("R", (0.0, 3.0))], start=(0.0, 0.0), goal=(4.0, 0.0))
    np.testing.assert_array_equal(straight_route(free)[0], [[0.0, 0.0], [4.0, 0.0]])


def test_minimax_converges_to_the_bisector_fig_6_19():
    # Sec. 6.4, Fig. 6.19: radars (0,0) and (1,0), start (1/2, -1/2), goal (1/2, 1/2), dl = 0.01
    scn = Scenario([Threat("A", (0.0, 0.0)), Threat("B", (1.0, 0.0))], start=(0.5, -0.5), goal=(0.5, 0.5),
                   bounds=(-2.0, -2.0, 3.0, 2.0))
    wp, info = minimax_route(scn, step=0.01)
    assert info.step == 0.01 and info.steps > 90
    assert set(info.dominant) == {"A", "B"}  # it alternates between the two radars
    off = np.abs(wp[:, 0] - 0.5)
    assert off.max() < 0.01
    assert off[len(off) // 2:].max() < 5e-3  # and closes in on the bisector x = 1/2
    np.testing.assert_array_equal(wp[-1], scn.goal)


def test_minimax_falls_into_the_trap_fig_6_20():
    scn = load_scenario("scenarios/minimax_trap.yaml")
    mm = plan(scn, method="minimax")
    ref = plan(scn)
    # minimax follows the Voronoi edge between the converging rows ...
    assert np.abs(mm.waypoints[:, 1]).max() < 1.5
    assert mm.signature == () and mm.topology["signature"] == []
    # ... which the planner goes around, at a fraction of the cost
    assert np.abs(ref.waypoints[:, 1]).max() > 1.5
    assert mm.objective > 20 * ref.objective


def test_nothing_beats_the_closed_form_and_fmm_finds_it():
    pytest.importorskip("skfmm")
    scn = load_scenario("scenarios/single_radar_45.yaml")
    exact = single_radar(1.0, 1.0, math.radians(45)).cost
    entries = compare(scn, ["refined", "roadmap", "straight", "minimax", "grid", "fmm"])
    assert all(c.ok and c.error is None for c in entries)
    results = [c.result for c in entries]
    for res in results:
        assert res.objective >= exact * (1 - 1e-9), res.method
    fmm = results[-1]
    assert fmm.objective == pytest.approx(exact, rel=1e-4)
    assert fmm.info.travel_time == pytest.approx(exact, rel=0.05)
    assert fmm.to_dict()["topology"]["fmm"]["travel_time"] == fmm.info.travel_time  # the JSON contract


def test_grid_connectivity_and_resolution():
    scn = load_scenario("scenarios/single_radar_45.yaml")
    coarse8 = plan(scn, method="grid", resolution=41, connectivity=8)
    fine16 = plan(scn, method="grid", resolution=161, connectivity=16)
    exact = single_radar(1.0, 1.0, math.radians(45)).cost
    assert exact < fine16.objective < coarse8.objective
    assert fine16.objective == pytest.approx(exact, rel=0.02)
    with pytest.raises(ValueError, match="connectivity"):
        grid_route(scn, connectivity=4)
    with pytest.raises(ValueError, match="resolution"):
        grid_route(scn, resolution=2)


def test_compare_cli_table_json_and_plot(tmp_path, capsys):
    png = tmp_path / "compare.png"
    assert main(["compare", "scenarios/two_radars_offset.yaml", "--methods", "refined,straight,grid",
                 "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "refined" in out and "straight" in out and "obj/best" in out
    # the three routes are on the picture, in their methods' colours
    # (refined alone draws 0 green pixels of route, 200 of markers; with grid's route 650)
    assert pixels_of(png, "tab:blue") > 300 and pixels_of(png, "tab:green") > 400
    assert main(["compare", "scenarios/two_radars_offset.yaml", "--methods", "refined,straight", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    rows = {r["method"]: r for r in data["methods"]}
    assert rows["refined"]["ratio"] == 1.0 and rows["straight"]["ratio"] > 10
    assert main(["compare", "scenarios/two_radars_offset.yaml", "--methods", "refined,bogus"]) == 2
    assert "bogus" in capsys.readouterr().err


def test_fmm_reaches_the_goal_where_the_continuous_descent_stalls():
    """A passive sensor 0.01 from the goal stalls the descent of −∇T; the lattice descent
    (steepest neighbour) finishes the path, and the polished route costs what it reports."""
    pytest.importorskip("skfmm", reason="the fmm baseline needs scikit-fmm (extra [fmm])")
    from routeplan import Constraints, Scenario, Threat, plan

    scn = Scenario([Threat("P", (3.0, 1.01), kind="passive")], (0, 0), (3, 1), constraints=Constraints(length_price=0.2))
    res = plan(scn, "fmm")
    assert res.waypoints[-1].tolist() == [3.0, 1.0]
    assert res.objective <= plan(scn).objective * 1.01
