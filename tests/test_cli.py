"""The command line: exit codes, messages on stderr, JSON on stdout."""

import json
import math
import subprocess
import sys

import pytest

from routeplan.cli import main

from .conftest import SCENARIOS, pixels_of
from .test_scenarios import BROKEN


def test_validate_bundled(capsys):
    assert main(["validate", *map(str, SCENARIOS)]) == 0
    out = capsys.readouterr().out
    assert out.count(": ok") == len(SCENARIOS)


def test_validate_broken_exit_2_with_every_error(tmp_path, capsys):
    bad = tmp_path / "broken.yaml"
    bad.write_text(BROKEN)
    assert main(["validate", str(bad), str(SCENARIOS[0])]) == 2
    captured = capsys.readouterr()
    lines = [ln for ln in captured.err.splitlines() if ln.startswith(str(bad))]
    assert len(lines) == 12
    assert all(ln.split(":")[1].isdigit() and ln.split(":")[2].isdigit() for ln in lines)
    assert "Traceback" not in captured.err
    assert ": ok" in captured.out


def test_analytic_commands(capsys):
    assert main(["analytic", "single-radar", "--r0", "1", "--rf", "1", "--theta-f", "45"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["cost"] == pytest.approx(0.615920, abs=5e-7)
    assert main(["analytic", "single-radar", "--r0", "1", "--rf", "1", "--theta-f", "70"]) == 3
    assert "no route" in capsys.readouterr().err
    assert main(["analytic", "single-radar", "--r0", "-1", "--rf", "1", "--theta-f", "30"]) == 2
    assert main(["analytic", "passive", "--r0", "1", "--rf", "1", "--theta-f", "60"]) == 0
    assert json.loads(capsys.readouterr().out)["cost"] == pytest.approx(2 * math.sin(math.radians(30)))


def test_console_script_and_version():
    out = subprocess.run([sys.executable, "-m", "routeplan.cli", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.startswith("routeplan ")
    out = subprocess.run([sys.executable, "-m", "routeplan.cli", "validate", "does-not-exist.yaml"],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "no such file" in out.stderr and "Traceback" not in out.stderr


def test_plan_json_contract_exports_and_plot(tmp_path, capsys):
    from routeplan import load_scenario
    from routeplan.core.exposure import route_exposure

    geo, csv_path, png = tmp_path / "r.geojson", tmp_path / "r.csv", tmp_path / "r.png"
    args = ["plan", "scenarios/single_radar_45.yaml", "--json", "--k", "2", "--export", str(geo), "--plot", str(png)]
    assert main(args) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("scenario", "method", "status", "success", "exposure", "length", "objective", "waypoints",
                "per_threat_exposure", "topology", "timings"):
        assert key in data
    assert set(data["timings"]) >= {"roadmap_s", "search_s", "refine_s", "total_s"}
    scn = load_scenario("scenarios/single_radar_45.yaml")
    assert data["exposure"] == pytest.approx(route_exposure(data["waypoints"], scn), rel=1e-12)
    assert data["exposure"] == pytest.approx(0.615920, rel=2e-5)
    feat = json.loads(geo.read_text())["features"][0]
    assert feat["geometry"]["type"] == "LineString" and feat["properties"]["exposure"] == data["exposure"]
    assert pixels_of(png, "#00c0ff") > 300  # the route is drawn (its colour), not just axes
    assert main(["plan", "scenarios/single_radar_45.yaml", "--method", "roadmap", "--export", str(csv_path)]) == 0
    rows = csv_path.read_text().splitlines()
    assert rows[0] == "x,y,cumulative_length,cumulative_exposure" and len(rows) >= 3


def test_plan_bad_options_exit_2(capsys):
    assert main(["plan", "scenarios/single_radar_45.yaml", "--method", "nope"]) == 2
    assert main(["plan", "scenarios/single_radar_45.yaml", "--export", "route.kml"]) == 2
    assert main(["plan", "missing.yaml"]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_method_options_from_the_command_line(capsys):
    radar = "scenarios/single_radar_45.yaml"
    assert main(["plan", radar, "--method", "grid", "--option", "resolution=41", "-o", "connectivity=8", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["topology"]["grid"]["resolution"] == 41
    assert main(["plan", radar, "-o", "tol=1e-6", "-o", "algorithm=dijkstra", "--k", "3", "--no-prune"]) == 0
    capsys.readouterr()
    for args, says in [(["-o", "bogus=1"], "unknown option for method 'refined'"),
                       (["-o", "tol=2"], "option tol must be a number in (0, 1), got 2"),
                       (["-o", "tol"], "write NAME=VALUE"), (["--k", "0"], "option k must be a positive integer"),
                       (["--method", "grid", "--k", "3"], "unknown option(s) k for method 'grid'"),
                       (["-o", "resolution=[1, 2]", "--method", "grid"], "a single number")]:
        assert main(["plan", radar, *args]) == 2, args
        err = capsys.readouterr().err
        assert says in err and "Traceback" not in err, (args, err)


def test_plan_help_lists_every_option_of_every_method(capsys):
    from routeplan.planning.options import OPTIONS

    assert main(["plan", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    for method, cls in OPTIONS.items():
        assert f"{method}:" in text
        for name, default, _, _ in cls.describe():
            assert f"{name}={default!r}" in text, (method, name)


def test_plan_walled_off_goal_exits_3(tmp_path, capsys):
    path = tmp_path / "walled.yaml"
    path.write_text(
        "threats: [{id: R, position: [2, 2]}]\nstart: [0, 0]\ngoal: [5, 5]\nbounds: [-1, -1, 8, 8]\n"
        "no_fly:\n"
        "  - {id: W, polygon: [[4, 4], [6, 4], [6, 4.5], [4, 4.5]]}\n"
        "  - {id: E, polygon: [[5.5, 4.4], [6, 4.4], [6, 6], [5.5, 6]]}\n"
        "  - {id: N, polygon: [[4, 5.6], [6.1, 5.6], [6.1, 6.1], [4, 6.1]]}\n"
        "  - {id: S, polygon: [[3.9, 4], [4.5, 4], [4.5, 6.1], [3.9, 6.1]]}\n"
    )
    assert main(["plan", str(path)]) == 3
    err = capsys.readouterr().err
    assert "no route" in err and "Traceback" not in err


def test_flight_and_atr_commands(tmp_path, capsys):
    assert main(["flight", "min-time", "--start", "1,0,90", "--target", "2.0,0.4", "--radius", "1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["case"] == "swerve" and data["segments"][-1]["end"] == pytest.approx([2.0, 0.4], abs=1e-12)
    assert main(["flight", "min-time", "--start", "0,0,90", "--target", "4,1", "--radius", "1", "--nu", "1.2",
                 "--plot", str(tmp_path / "mt")]) == 0
    captured = capsys.readouterr()
    assert "turn-and-dash (Prop. 7.5.1)" in captured.out and pixels_of(tmp_path / "mt.png", "tab:blue") > 500
    assert main(["flight", "dubins", "--start", "0,0,0", "--goal", "2,1,180", "--radius", "1", "--all",
                 "--json"]) == 0
    paths = json.loads(capsys.readouterr().out)
    assert [p["length"] for p in paths] == sorted(p["length"] for p in paths) and paths[0]["word"] == "RSL"
    assert main(["atr", "best-look", "--a", "1", "--b", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["second_look_delta_deg"] == pytest.approx(45.0, abs=1e-9)
    assert main(["atr", "best-look", "--a", "1", "--b", "2", "--model", "printed"]) == 0
    assert "26.01797" in capsys.readouterr().out


@pytest.mark.parametrize("argv,needle", [
    (["flight", "min-time", "--start", "0,0", "--target", "1,1", "--radius", "1"], "--start must be X,Y,HEADING_DEG"),
    (["flight", "min-time", "--start", "0,0,0", "--target", "1,nan", "--radius", "1"], "--target must be X,Y"),
    (["flight", "min-time", "--start", "0,0,0", "--target", "1,1", "--radius", "-1"], "turn radius"),
    (["flight", "min-time", "--start", "0,0,0", "--target", "0.1,0", "--radius", "1", "--nu", "1",
      "--method", "chapter"], "inside the target circle"),
    (["flight", "dubins", "--start", "0,0,0", "--goal", "1,1,0", "--radius", "0"], "turn radius"),
    (["atr", "best-look", "--a", "0", "--b", "1"], "side a"),
    (["atr", "best-look", "--a", "1", "--b", "1", "--model", "gauss"], "model must be"),
])
def test_flight_and_atr_bad_input_exit_2(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
