"""Scenario loading: bundled files, every error at once with file:line:column, the model."""

import textwrap
import warnings

import numpy as np
import pytest

from routeplan import Constraints, InputError, NoFlyZone, Scenario, ScenarioError, Threat, load_scenario, loads_scenario
from routeplan.model import RouteplanWarning, default_bounds
from routeplan.io.scenario import scenario_from_dict

from .conftest import SCENARIOS

REQUIRED = {
    "single_radar_45", "single_radar_130", "two_radars_bisector", "two_radars_offset", "minimax_trap",
    "unequal_pair", "mixed_radar_passive", "no_fly_corridor", "random_field_20",
}


def test_bundled_scenarios_exist_and_load():
    assert REQUIRED <= {p.stem for p in SCENARIOS}
    for path in SCENARIOS:
        scn = load_scenario(path)
        assert scn.name == path.stem
        assert scn.source == str(path)
        lo, hi = np.array(scn.bounds[:2]), np.array(scn.bounds[2:])
        assert np.all(lo <= scn.start) and np.all(scn.start <= hi)


def test_seed_geometry_of_bundled_cases():
    s = load_scenario("scenarios/single_radar_45.yaml")
    assert np.hypot(*s.goal) == pytest.approx(1.0) and np.degrees(np.arctan2(*s.goal[::-1])) == pytest.approx(45)
    s = load_scenario("scenarios/two_radars_offset.yaml")
    np.testing.assert_array_equal(s.start, [-0.5, 0.01])
    np.testing.assert_array_equal(s.goal, [0.5, 0.5])
    s = load_scenario("scenarios/random_field_20.yaml")
    assert len(s.threats) == 20 and s.length_price == 1.0
    s = load_scenario("scenarios/mixed_radar_passive.yaml")
    assert {t.kind for t in s.threats} == {"radar", "passive"}


BROKEN = textwrap.dedent(
    """\
    version: 1
    threats:
      - {id: R1, position: [0.0, 0.0], power: -1}
      - {id: R1, position: [1.0, .nan]}
      - {id: R3, position: [2.0, 2.0], kind: laser}
      - {id: P1, position: [3.0, 3.0], kind: passive}
      - {id: R4, position: [3.0, 3.0]}
      - {id: R5, position: [5.0, 5.0], keep_out: 1.0}
    start: [5.5, 5.5]
    goal: [20.0, 1.0]
    bounds: [0, 0, 10, 10]
    colour: red
    no_fly:
      - {id: Z1, polygon: [[0, 0], [2, 2], [2, 0], [0, 2]]}
      - {id: Z2, polygon: [[6, 0], [9, 0]]}
    constraints: {max_length: 1.0, length_price: -2}
    """
)


def test_every_error_is_reported_with_position():
    with pytest.raises(ScenarioError) as info:
        loads_scenario(BROKEN, "broken.yaml")
    got = {(i.field, i.line, i.column) for i in info.value.issues}
    expected = {
        ("threats[0].power", 3, 43),
        ("threats[1].id", 4, 10),
        ("threats[1].position[1]", 4, 30),
        ("threats[2].kind", 5, 42),
        ("threats[4].position", 7, 24),
        ("start", 9, 8),
        ("goal", 10, 7),
        ("colour", 12, 1),
        ("no_fly[0].polygon", 14, 23),
        ("no_fly[1].polygon", 15, 23),
        ("constraints.max_length", 16, 27),
        ("constraints.length_price", 16, 46),
    }
    assert got == expected
    text = str(info.value)
    assert "broken.yaml:3:43: threats[0].power:" in text
    assert "inside the keep-out radius" in text and "outside bounds" in text
    assert "not a simple polygon" in text and "unknown key" in text
    assert "same position" in text and "duplicate threat id 'R1'" in text


@pytest.mark.parametrize(
    "text,field,needle",
    [
        ("start: [0, 0]\ngoal: [0, 0]\n", "goal", "same point"),
        ("threats: [{id: A, position: [1, 1]}]\nstart: [1, 1]\ngoal: [3, 3]\n", "start", "infinite"),
        ("start: [0, 0]\n", "goal", "missing"),
        ("start: [0, 0, 1]\ngoal: [1, 1]\n", "start", "at most 2"),
        ("start: [0, 0]\ngoal: [1, 1]\nversion: 3\n", "version", "version"),
        ("start: [0, 0]\ngoal: [1, 1]\nbounds: [2, 0, 1, 5]\n", "bounds", "xmin < xmax"),
        ("start: [0, 0]\ngoal: [3, 3]\nno_fly: [{id: Z, polygon: [[2, 2], [4, 2], [4, 4], [2, 4]]}]\n", "goal", "no-fly"),
        ("start: [0, 0]\ngoal: [1, 1]\nthreats: [{id: A, position: [5, 5], power: .inf}]\n", "threats[0].power", "finite"),
        ("start: ['a', 0]\ngoal: [1, 1]\n", "start[0]", "number"),
    ],
)
def test_single_errors(text, field, needle):
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text, "x.yaml")
    fields = [i.field for i in info.value.issues]
    assert field in fields, fields
    assert needle in str(info.value)
    assert all(i.line is not None for i in info.value.issues)


def test_yaml_syntax_and_duplicate_keys_and_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match=r"x.yaml:3:1: invalid YAML"):
        loads_scenario("start: [0, 0]\ngoal: [1, 1\n", "x.yaml")
    with pytest.raises(ScenarioError, match=r"x.yaml:2:1: .*duplicate key"):
        loads_scenario("start: [0, 0]\nstart: [1, 1]\ngoal: [2, 2]\n", "x.yaml")
    with pytest.raises(ScenarioError, match="no such file"):
        load_scenario(tmp_path / "nope.yaml")
    with pytest.raises(ScenarioError, match="empty"):
        loads_scenario("", "x.yaml")
    with pytest.raises(ScenarioError, match="mapping"):
        loads_scenario("- 1\n- 2\n", "x.yaml")


def test_coincident_same_kind_sites_merge_with_warning():
    text = "threats:\n  - {id: A, position: [1, 1], power: 2}\n  - {id: B, position: [1, 1], power: 0.5}\nstart: [0, 0]\ngoal: [3, 3]\n"
    with pytest.warns(RouteplanWarning, match="merged"):
        scn = loads_scenario(text, "x.yaml")
    assert len(scn.threats) == 1
    assert scn.threats[0].power == 2.5 and scn.threats[0].id == "A+B"


def test_python_api_validation_and_immutability():
    t = Threat("R", (0.0, 0.0))
    with pytest.raises(ScenarioError) as info:
        Scenario([t, Threat("R", (1, 1))], start=(0, 0), goal=(0, 0))
    fields = {i.field for i in info.value.issues}
    assert {"threats[1].id", "goal", "start"} <= fields
    scn = Scenario([Threat("R", (1.0, 1.0))], start=(0, 0), goal=(3, 2),
                   no_fly=[NoFlyZone("Z", [[2, -1], [2.5, -1], [2.5, 0.5]])], constraints=Constraints(length_price=0.5))
    with pytest.raises(ValueError):
        scn.start[0] = 1.0
    with pytest.raises(AttributeError):
        scn.name = "other"
    sites, powers, laws = scn.threat_arrays()
    assert sites.shape == (1, 2) and laws.tolist() == [4]
    assert scn.bounds == default_bounds([[0, 0], [3, 2], [1, 1], [2, -1], [2.5, -1], [2.5, 0.5]])
    assert scn.replace(name="b").name == "b"


@pytest.mark.parametrize("build, says", [
    (lambda: Threat("R", (0, 0), power=0.0), "power must be a finite number > 0, got 0.0"),
    (lambda: Threat("R", (0, 0), power=-1), "power must be a finite number > 0"),
    (lambda: Threat("R", (0, 0), power=float("nan")), "power must be a finite number > 0"),
    (lambda: Threat("R", (0, 0), power=True), "power must be a finite number > 0"),
    (lambda: Threat("R", (0, 0), kind="sonar"), "kind must be one of ('radar', 'passive'), got 'sonar'"),
    (lambda: Threat("R", (0, 0), keep_out=0.0), "keep_out must be None or a finite number > 0"),
    (lambda: Threat("R", (0, 0), keep_out=float("inf")), "keep_out must be None or a finite number > 0"),
    (lambda: Threat("R", (float("nan"), 0)), "position must be [x, y] of finite numbers"),
    (lambda: Threat("R", (0, 0, 0)), "position must be [x, y]"),
    (lambda: NoFlyZone("Z", [[0, 0], [1, 1], [1, 0], [0, 1]]), "is not a simple polygon"),
    (lambda: NoFlyZone("Z", [[0, 0], [1, 1], [2, 2]]), "is not a simple polygon"),  # collinear: no area
    (lambda: NoFlyZone("Z", [[0, 0], [1, 0]]), "at least 3 distinct vertices"),
    (lambda: NoFlyZone("Z", [[0, 0], [1, float("nan")], [1, 1]]), "vertices must be finite"),
    (lambda: Constraints(max_length=float("nan")), "max_length must be None or a finite number > 0"),
    (lambda: Constraints(max_length=0.0), "max_length must be None or a finite number > 0"),
    (lambda: Constraints(length_price=-0.1), "length_price must be a finite number >= 0"),
    (lambda: Constraints(length_price=float("inf")), "length_price must be a finite number >= 0"),
])
def test_every_model_field_is_checked_where_it_is_built(build, says):
    with pytest.raises(InputError) as info:
        build()
    assert says in str(info.value)


def test_scenario_from_dict_and_defaults():
    scn = scenario_from_dict({"start": [0, 0], "goal": [1, 0], "threats": [{"id": 1, "position": [0.5, 1]}]})
    assert scn.threats[0].id == "1" and scn.threats[0].kind == "radar" and scn.threats[0].power == 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lo = np.array(scn.bounds)
    assert lo[0] < 0 and lo[2] > 1


def test_default_bounds_field_frame_and_box_are_exact():
    pts = [[1.0, -2.0], [4.0, 3.0], [2.0, 0.5]]
    assert default_bounds(pts) == (1.0 - 2.5, -2.0 - 2.5, 4.0 + 2.5, 3.0 + 2.5)  # half the larger side (5)
    assert default_bounds([[2.0, 3.0]]) == (1.0, 2.0, 3.0, 4.0)  # one point: a margin of 1
    assert default_bounds(pts, margin_fraction=0.1) == pytest.approx((0.5, -2.5, 4.5, 3.5), abs=1e-15)
    scn = Scenario([Threat("R", (4.0, 3.0))], start=(1.0, -2.0), goal=(2.0, 0.5), bounds=(-10, -10, 10, 10))
    lo, hi = scn.field_box
    assert lo.tolist() == [1.0, -2.0] and hi.tolist() == [4.0, 3.0]
    centre, extent = scn.field_frame
    assert centre.tolist() == [2.5, 0.5] and extent == 5.0


def test_routes_need_two_waypoints_and_polygons_may_be_closed_or_open():
    from routeplan import Route
    from routeplan.model import polygon_problem

    with pytest.raises(ValueError, match="at least 2 waypoints"):
        Route([[0.0, 0.0]])
    assert Route([[0, 0], [3, 4]]).length == 5.0
    square = [[0, 0], [1, 0], [1, 1], [0, 1]]
    assert polygon_problem(square) is None and polygon_problem(square + [[0, 0]]) is None
    assert "at least 3 distinct" in polygon_problem([[0, 0], [1, 0], [0, 0]])
    assert "list of [x, y]" in polygon_problem([0, 1, 2])


def test_only_same_kind_threats_at_the_same_position_merge():
    with pytest.warns(RouteplanWarning, match="merged"):
        scn = Scenario([Threat("A", (1.0, 2.0), 1.0), Threat("B", (1.0, 2.0), 2.5, keep_out=0.1),
                        Threat("C", (2.0, 1.0))], start=(0, 0), goal=(3, 3))
    assert [(t.id, t.power, t.keep_out) for t in scn.threats] == [("A+B", 3.5, 0.1), ("C", 1.0, None)]


def test_model_objects_are_immutable():
    import dataclasses

    zone = NoFlyZone("Z", [[0, 0], [1, 0], [1, 1]])
    for obj, field in ((Threat("R", (0, 0)), "power"), (zone, "id"), (Constraints(), "length_price")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, field, 2.0)
    with pytest.raises(ValueError):
        zone.polygon[0, 0] = 5.0  # read-only vertices
