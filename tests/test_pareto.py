"""Exposure against length (Sec. 5.3.2): the planner's front against the shooting method."""

import json
import math

import pytest

from routeplan import load_scenario
from routeplan.cli import main
from routeplan.analysis.pareto import exposure_vs_length
from routeplan.analysis.shooting import single_radar_with_length


def test_front_matches_the_shooting_method_and_is_monotone():
    scn = load_scenario("scenarios/single_radar_45.yaml")  # R_o = R_f = 1, 45 deg, l* = 1.3229
    lengths = [0.9, 1.1, 1.4]
    front = exposure_vs_length(scn, lengths)
    for p, limit in zip(front, lengths):
        assert p.length <= limit
    assert front[0].exposure > front[1].exposure > front[2].exposure
    for p in front[:2]:  # constraint active: the shooting method's constrained optimum
        exact = single_radar_with_length(1.0, 1.0, math.radians(45), p.max_length)
        assert p.exposure == pytest.approx(exact.cost, rel=1e-4)
    assert front[2].exposure == pytest.approx(0.6159196883, rel=1e-5)  # beyond l*: unconstrained


def test_front_rejects_impossible_lengths_and_cli(capsys):
    scn = load_scenario("scenarios/single_radar_45.yaml")
    with pytest.raises(ValueError, match="straight distance"):
        exposure_vs_length(scn, [0.5])
    assert main(["pareto", "scenarios/single_radar_45.yaml", "--lengths", "0.5"]) == 2
    assert "straight distance" in capsys.readouterr().err
    assert main(["pareto", "scenarios/single_radar_45.yaml", "--lengths", "1.0", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["front"][0]["length"] <= 1.0
