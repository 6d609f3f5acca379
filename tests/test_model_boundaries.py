"""The model's checks at their boundaries: each limit accepted where it holds with
equality (or just inside) and refused just beyond, naming the field; the repairs a
scenario makes (merging, bounds) and the rendezvous' per-vehicle checks."""

import math
import warnings

import numpy as np
import pytest

from routeplan import Constraints, InputError, NoFlyZone, Scenario, ScenarioError, Threat
from routeplan.core.geo import LocalFrame
from routeplan.model import (
    COORDINATE_LIMIT,
    NEAR_SITE_LIMIT,
    RELATIVE_EXTENT_LIMIT,
    Detection,
    Kinematics,
    Rendezvous,
    RouteplanWarning,
    Vehicle,
    range_problem,
)


def _fields(build):
    """The field paths of the ScenarioError ``build`` raises ([] when it builds)."""
    try:
        build()
    except ScenarioError as err:
        return sorted(i.field for i in err.issues)
    return []


def _scn(threats=(("R", (0.0, 1.0)),), start=(0.0, 0.0), goal=(4.0, 0.0), **kw):
    return Scenario([t if isinstance(t, Threat) else Threat(*t) for t in threats], start, goal, **kw)


def test_endpoints_on_the_bounds_are_inside_and_a_hair_beyond_is_outside():
    assert _fields(lambda: _scn(bounds=(0.0, -1.0, 4.0, 2.0))) == []  # start and goal on the edges
    beyond = math.nextafter(4.0, 5.0)
    assert _fields(lambda: _scn(goal=(beyond, 0.0), bounds=(0.0, -1.0, 4.0, 2.0))) == ["goal"]
    assert _fields(lambda: _scn(start=(0.0, math.nextafter(-1.0, -2.0)), bounds=(0.0, -1.0, 4.0, 2.0))) == ["start"]
    assert _fields(lambda: _scn(bounds=(0.0, -1.0, 0.0, 2.0))) == ["bounds"]  # xmin = xmax
    assert _fields(lambda: _scn(bounds=(0.0, 2.0, 4.0, 2.0))) == ["bounds"]  # ymin = ymax
    assert _fields(lambda: _scn(bounds=(0.0, -1.0, 4.0))) == ["bounds"]
    assert _fields(lambda: _scn(bounds=(0.0, -1.0, 4.0, float("inf")))) == ["bounds"]
    assert _scn(bounds=(0, -1, 4, 2)).bounds == (0.0, -1.0, 4.0, 2.0)
    assert all(type(v) is float for v in _scn(bounds=(0, -1, 4, 2)).bounds)


def test_an_endpoint_on_a_zone_boundary_is_inside_it():
    zone = NoFlyZone("Z", [[3.0, -1.0], [4.0, -1.0], [4.0, 1.0], [3.0, 1.0]])  # the goal on its edge
    err = pytest.raises(ScenarioError, _scn, no_fly=[zone]).value
    assert [i.field for i in err.issues] == ["goal"] and "inside no-fly zone 'Z' (no_fly[0])" in str(err)
    clear = NoFlyZone("Z", [[3.0, 0.1], [4.0, 0.1], [4.0, 1.0], [3.0, 1.0]])
    assert _fields(lambda: _scn(no_fly=[clear])) == []


def test_keep_out_distance_counts_as_inside():
    assert _fields(lambda: _scn(threats=[Threat("R", (0.0, 1.0), keep_out=1.0)])) == ["start"]  # at exactly 1
    assert _fields(lambda: _scn(threats=[Threat("R", (0.0, 1.0), keep_out=math.nextafter(1.0, 0.0))])) == []


def test_near_site_limit_of_the_endpoints():
    d = 4.0 * 1e-9  # NEAR_SITE_LIMIT of the start-goal distance (4)
    assert _fields(lambda: _scn(threats=[("R", (0.0, 1.01 * d))])) == []
    assert _fields(lambda: _scn(threats=[("R", (0.0, 0.99 * d))])) == ["start"]
    assert _fields(lambda: _scn(threats=[("R", (0.0, d))])) == []  # at the limit exactly: allowed
    err = pytest.raises(ScenarioError, _scn, threats=[("R", (0.0, 0.0))]).value
    assert "start is on threat 'R' (threats[0])" in str(err)


def test_a_site_below_the_route_may_be_flown_over_but_not_its_keep_out():
    assert _fields(lambda: _scn(threats=[("R", (0.0, 0.0))], altitude=0.5)) == []  # the start above the site
    assert _fields(lambda: _scn(threats=[Threat("R", (0.0, 0.0), elevation=0.5)], altitude=0.5)) == ["start"]
    assert _fields(lambda: _scn(threats=[Threat("R", (0.0, 0.0), keep_out=0.1)], altitude=0.5)) == ["start"]
    # a minimum range makes the site non-planar too (blind right above it)
    assert _fields(lambda: _scn(threats=[Threat("R", (0.0, 0.0), min_range=0.1)], altitude=0.5)) == []


def test_max_length_equal_to_the_straight_line_is_feasible():
    assert _fields(lambda: _scn(constraints=Constraints(max_length=4.0))) == []
    assert _fields(lambda: _scn(constraints=Constraints(max_length=math.nextafter(4.0, 0.0)))) == \
        ["constraints.max_length"]


def test_coordinate_and_extent_limits():
    big = 1e50  # COORDINATE_LIMIT
    ok = _scn(threats=[("R", (0.0, 0.5 * big))], start=(0.0, 0.0), goal=(big, 0.0), bounds=(-big, -big, big, big))
    assert ok.bounds[2] == big
    assert _fields(lambda: _scn(threats=[("R", (0.0, 0.5 * big))], goal=(1.01 * big, 0.0))) == ["goal"]
    assert _fields(lambda: _scn(bounds=(-2 * big, -1, 5, 5))) == ["bounds"]
    tiny = 1e-50
    assert _fields(lambda: _scn(threats=[("R", (0.0, 0.5 * tiny))], goal=(0.9 * tiny, 0.0))) == ["start"]
    assert _fields(lambda: _scn(threats=[("R", (0.0, 0.5 * tiny))], goal=(1.1 * tiny, 0.0), bounds=(-1, -1, 1, 1))) \
        == []
    assert (COORDINATE_LIMIT, RELATIVE_EXTENT_LIMIT, NEAR_SITE_LIMIT) == (1e50, 1e-8, 1e-9)  # as documented
    far = 1e6
    span = 1.5e-8 * far
    assert _fields(lambda: _scn(threats=[("R", (far, 0.5 * span))], start=(far, 0.0), goal=(far + span, 0.0))) == []
    span = 0.5e-8 * far
    assert _fields(lambda: _scn(threats=[("R", (far, 0.5 * span))], start=(far, 0.0), goal=(far + span, 0.0))) == \
        ["start"]
    # start and goal alone are checked too
    assert _fields(lambda: Scenario([], (far, 0.0), (far + span, 0.0))) == ["start"]
    assert _fields(lambda: Scenario([], (0.0, 0.0), (1e-51, 0.0))) == ["start"]
    assert _fields(lambda: Scenario([], (0.0, 0.0), (1.0, 0.0))) == []


def test_threats_sharing_a_position():
    mixed = [Threat("A", (1.0, 1.0)), Threat("B", (1.0, 1.0), kind="passive")]
    err = pytest.raises(ScenarioError, _scn, threats=mixed).value
    assert [i.field for i in err.issues] == ["threats[1].position"]
    assert "passive 'B' is at the same position as radar 'A' (threats[0]); sites of different kinds" in str(err)
    heights = [Threat("A", (1.0, 1.0)), Threat("B", (1.0, 1.0), elevation=0.2)]
    err = pytest.raises(ScenarioError, _scn, threats=heights).value
    assert "must agree in elevation, ranges and detection" in str(err)
    with pytest.warns(RouteplanWarning) as record:
        scn = _scn(threats=[Threat("A", (1.0, 1.0), keep_out=0.2), Threat("B", (1.0, 1.0), 2.0, keep_out=0.3),
                            Threat("C", (2.0, 1.0), max_range=3.0), Threat("D", (2.0, 1.0), max_range=3.0)])
    assert [(t.id, t.power, t.keep_out, t.max_range) for t in scn.threats] == \
        [("A+B", 3.0, 0.3, None), ("C+D", 2.0, None, 3.0)]
    assert [str(w.message) for w in record] == [
        "threats 'A' and 'B' are at the same position: merged into one radar of power 3",
        "threats 'C' and 'D' are at the same position: merged into one radar of power 2"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(_scn(threats=[Threat("A", (1.0, 1.0)), Threat("B", (1.0, 1.000001))]).threats) == 2


@pytest.mark.parametrize("lo, hi, ok", [(None, None, True), (0.0, None, True), (None, 1e-300, True), (0.5, 0.6, True),
                                        (0.5, 0.5, False), (-1e-300, None, False), (None, 0.0, False),
                                        (float("nan"), None, False), (None, float("inf"), False), (True, None, False),
                                        (None, "3", False)])
def test_range_intervals(lo, hi, ok):
    assert (range_problem(lo, hi) is None) == ok
    if ok:
        t = Threat("R", (0, 0), min_range=lo, max_range=hi)
        assert t.range_limited == (hi is not None or bool(lo))
    else:
        with pytest.raises(InputError, match="range"):
            Threat("R", (0, 0), min_range=lo, max_range=hi)


@pytest.mark.parametrize("build, ok", [
    (lambda: Threat("R", (0, 0), power=5e-324), True),
    (lambda: Threat("R", (0, 0), power=float("inf")), False),
    (lambda: Threat("R", (0, 0), power=np.float32(2.0)), True),
    (lambda: Threat("R", (0, 0), keep_out=5e-324), True),
    (lambda: Threat("R", (0, 0), keep_out=True), False),
    (lambda: Threat("R", (0, 0), elevation=float("nan")), False),
    (lambda: Threat("R", (0, 0), elevation=-3), True),
    (lambda: Threat("R", (0, 0), detection=1.0), False),
    (lambda: Detection(0.0), False), (lambda: Detection(float("inf")), False), (lambda: Detection(1e-300), True),
    (lambda: Constraints(max_detection_probability=0.0), False),
    (lambda: Constraints(max_detection_probability=1.0), False),
    (lambda: Constraints(max_detection_probability=0.999), True),
    (lambda: Constraints(length_price=0), True), (lambda: Constraints(max_length=5e-324), True),
    (lambda: Kinematics(0.0), False), (lambda: Kinematics(1e-300), True), (lambda: Kinematics(float("inf")), False),
    (lambda: Kinematics(1.0, start_heading=float("nan")), False), (lambda: Kinematics(1.0, goal_heading="1"), False),
    (lambda: Kinematics(1.0, start_heading=-7.0, goal_heading=0), True),
])
def test_every_number_is_checked_at_its_boundary(build, ok):
    if ok:
        obj = build()
        for name in ("power", "elevation", "rate_scale", "turn_radius", "start_heading", "goal_heading"):
            v = getattr(obj, name, None)
            assert v is None or type(v) is float  # stored as Python floats
    else:
        with pytest.raises(InputError):
            build()


def test_world_fields_of_a_scenario():
    with pytest.raises(InputError, match="altitude must be a finite number"):
        _scn(altitude=float("nan"))
    with pytest.raises(InputError, match="altitude must be a finite number"):
        _scn(altitude=True)
    assert type(_scn(altitude=2).altitude) is float
    with pytest.raises(InputError, match="units"):
        _scn(units="furlong")
    with pytest.raises(InputError, match="frame must be a LocalFrame"):
        _scn(units="m", frame=(0.0, 0.0))
    with pytest.raises(InputError, match="differ from the frame's units"):
        _scn(units="km", frame=LocalFrame((10.0, 20.0), "m"))
    assert _scn(units="km", frame=LocalFrame((10.0, 20.0), "km")).frame.units == "km"
    with pytest.raises(InputError, match="objective must be one of"):
        _scn(objective="fuel")
    with pytest.raises(InputError, match="needs a detection model on every threat; none on 'R'"):
        _scn(objective="detection")
    with pytest.raises(InputError, match="max_detection_probability needs a detection model"):
        _scn(constraints=Constraints(max_detection_probability=0.5))
    det = [Threat("R", (0.0, 1.0), detection=Detection(2.0))]
    assert _scn(threats=det, objective="detection").has_detection
    with pytest.raises(InputError, match="finds its own length price"):
        _scn(threats=det, constraints=Constraints(length_price=0.1, max_detection_probability=0.5))
    with pytest.raises(InputError, match="finds its own length price"):
        _scn(threats=det, constraints=Constraints(max_length=9.0, max_detection_probability=0.5))
    with pytest.raises(InputError, match="vehicle must be a Kinematics"):
        _scn(vehicle=1.0)


def test_a_detection_objective_scales_each_threat_by_its_rate():
    det = [Threat("R", (0.0, 1.0), 2.0, detection=Detection(3.0)), Threat("S", (2.0, 1.0), detection=Detection(0.5))]
    scn = _scn(threats=det, objective="detection")
    np.testing.assert_array_equal(scn.hazard_scales, [3.0, 0.5])
    np.testing.assert_array_equal(scn.field.powers, [6.0, 0.5])
    np.testing.assert_array_equal(scn.exposure_field.powers, [2.0, 1.0])
    assert not _scn().has_detection and np.isnan(_scn().hazard_scales).all()
    plain = _scn(threats=det)
    assert plain.field is plain.exposure_field


def test_exposure_field_carries_heights_and_ranges():
    t = [Threat("A", (0.0, 1.0), elevation=0.25, max_range=3.0), Threat("B", (2.0, 1.0), min_range=0.5)]
    f = _scn(threats=t, altitude=1.0).exposure_field
    np.testing.assert_array_equal(f.offsets, [0.75, 1.0])
    np.testing.assert_array_equal(f.max_range, [3.0, np.inf])
    np.testing.assert_array_equal(f.min_range, [0.0, 0.5])


def test_rendezvous_checks_each_vehicle_where_it_is():
    threats = [Threat("R", (0.0, 1.0))]
    ok = Rendezvous([Vehicle("a", (-2.0, 0.0)), Vehicle("b", (0.0, -2.0), max_length=3.0)], threats, (2.0, 0.0))
    assert ok.scenario(0).start.tolist() == [-2.0, 0.0] and ok.scenario("b").constraints.max_length == 3.0
    assert ok.scenario(ok.vehicles[1]).name == "rendezvous:b" and ok.scenario("a").constraints.max_length is None
    shared = Rendezvous([Vehicle("a", (-2.0, 0.0)), Vehicle("b", (0.0, -2.0), max_length=4.0)], threats, (2.0, 0.0),
                        constraints=Constraints(max_length=5.0))
    assert shared.scenario("a").constraints.max_length == 5.0 and shared.scenario("b").constraints.max_length == 4.0

    def issues(vehicles, **kw):
        try:
            Rendezvous(vehicles, threats, (2.0, 0.0), **kw)
        except ScenarioError as err:
            return [(i.field, i.message) for i in err.issues]
        return []

    assert issues([]) == [("vehicles", "a rendezvous needs at least one vehicle")]
    got = issues([Vehicle("a", (2.0, 0.0)), Vehicle("b", (0.0, 1.0)), Vehicle("b", (-9.0, 0.0), max_length=1.0)],
                 bounds=(-5, -5, 5, 5))
    fields = [f for f, _ in got]
    assert "vehicles[2].id" in fields
    assert ("vehicles[0].start", "vehicle 'a' starts at the goal") in got
    assert any(f == "vehicles[1].start" and m.startswith("vehicle 'b': its start is on threat 'R'") for f, m in got)
    assert any(f == "vehicles[2].start" and "outside bounds" in m for f, m in got)
    assert any(f == "vehicles[2].max_length" and m.startswith("vehicle 'b': max_length 1") for f, m in got)
    got = issues([Vehicle("a", (-2.0, 0.0))], constraints=Constraints(max_length=1.0))
    assert [f for f, _ in got] == ["constraints.max_length"]
    r = Rendezvous([Vehicle("a", (-2.0, 0.0))], threats, (2.0, 0.0))
    assert r.bounds == pytest.approx((-4.0, -2.0, 4.0, 3.0))  # every start, the goal and the threats, grown


def test_threats_without_and_with_a_zero_minimum_range_merge():
    with pytest.warns(RouteplanWarning, match="merged"):
        scn = _scn(threats=[Threat("A", (1.0, 1.0)), Threat("B", (1.0, 1.0), min_range=0.0)])
    assert [t.id for t in scn.threats] == ["A+B"]


def test_a_threat_blind_at_short_range_may_sit_under_the_start():
    # at the route's height (planar) but blind within 0.1: the start on its site is fine
    assert _fields(lambda: _scn(threats=[Threat("R", (0.0, 0.0), min_range=0.1)])) == []


def test_model_values_compare_and_hash_by_identity():
    zone = NoFlyZone("Z", [[0, 0], [1, 0], [1, 1]])
    same = NoFlyZone("Z", [[0, 0], [1, 0], [1, 1]])
    from routeplan import Route

    route, vehicle = Route([[0, 0], [1, 1]]), Vehicle("v", (0.0, 0.0))
    for a, b in ((zone, same), (route, Route([[0, 0], [1, 1]])), (vehicle, Vehicle("v", (0.0, 0.0)))):
        assert a == a and a != b and len({a, b}) == 2  # arrays inside: identity, never elementwise


def test_field_points_are_read_only():
    scn = _scn()
    with pytest.raises(ValueError):
        scn.field_points[0, 0] = 9.0
    for arr in scn.threat_arrays():
        assert not arr.flags.writeable
    assert not scn.field_frame[0].flags.writeable


@pytest.mark.parametrize("vertices, says", [
    ([[0, 0], [1, 0], [0, 1], [1, 0]], "is not a simple polygon"),  # last equals the second: not a closing point
    ([[0, 0], [1, 0], [1, 0], [0, 0]], "needs at least 3 distinct vertices, got 2"),
    ([[0, 0], [1, 0], [0, 1], [0, 0]], None),  # closed
])
def test_polygon_rings_closed_or_not(vertices, says):
    from routeplan.model import polygon_problem

    got = polygon_problem(vertices)
    assert (got is None) if says is None else got.startswith(says)


def test_the_altitude_must_clear_the_highest_ground():
    from routeplan.core.terrain import Terrain

    ground = Terrain([-1.0, 2.0, 5.0], [-1.0, 2.0], [[0.0, 0.3, 0.1], [0.2, 0.5, 0.0]])
    assert ground.highest == 0.5
    with pytest.raises(InputError, match="does not clear the highest ground 0.5"):
        _scn(terrain=ground, altitude=0.5)
    assert _scn(terrain=ground, altitude=math.nextafter(0.5, 1.0)).terrain is ground
    with pytest.raises(InputError, match="terrain must be a Terrain"):
        _scn(terrain="dem.tif", altitude=1.0)


def test_default_bounds_of_a_small_field():
    from routeplan.model import default_bounds

    assert default_bounds([[0.0, 0.0], [0.5, 0.2]]) == (-0.25, -0.25, 0.75, 0.45)  # half the larger side, 0.5
    assert default_bounds([[0.0, 0.0], [2.0, 1.0]], margin_fraction=0.25) == (-0.5, -0.5, 2.5, 1.5)


def test_merge_warnings_point_at_the_caller():
    def build():
        return Scenario([Threat("A", (1.0, 1.0)), Threat("B", (1.0, 1.0))], (0.0, 0.0), (4.0, 0.0))  # this line

    with pytest.warns(RouteplanWarning) as record:
        build()
    import inspect

    line = inspect.getsourcelines(build)[1] + 1
    assert (record[0].filename, record[0].lineno) == (__file__, line)  # the caller's line, not routeplan's


def test_the_parts_checks_refuse_what_the_yaml_schema_lets_through():
    from routeplan.model import geometry_issues_from_parts

    part = ("R", (0.0, 1.0), 1.0, "radar", 0.0)
    assert geometry_issues_from_parts([part], (0.0, 0.0), (4.0, 0.0)) == [
        ("threats[0].keep_out", "keep_out must be a finite number > 0, got 0.0")]
    assert geometry_issues_from_parts([("R", (0.0, 1.0), 0, "radar", None)], (0.0, 0.0), (4.0, 0.0)) == [
        ("threats[0].power", "power must be a finite number > 0, got 0")]
    assert geometry_issues_from_parts([("R", (0.0, 1.0), 1.0, "sonar", None)], (0.0, 0.0), (4.0, 0.0))[0][0] == \
        "threats[0].kind"
    assert geometry_issues_from_parts([("R", (0.0, 1.0), 1.0, "radar", 5e-324)], (0.0, 0.0), (4.0, 0.0)) == []


def test_the_scale_messages_name_the_limits():
    err = pytest.raises(ScenarioError, Scenario, [], (0.0, 0.0), (1e-51, 0.0)).value
    assert "the scenario spans only 1e-51, below 1e-50, the range routeplan computes exactly" in str(err)
    err = pytest.raises(ScenarioError, Scenario, [], (1e6, 0.0), (1e6 + 1e-3, 0.0)).value
    assert "rounding exceeds 1e-08 of its size" in str(err)


_EDGE_POSITIONS = [(0.0, 0.0), (4.0, 0.0), (1.0, 0.0), (0.0, 1.0), (2.0, 1.5), (4e-9, 0.0), (3e-9, 0.0),
                   (math.inf, 0.0), (math.nan, 1.0)]


def _edge_parts(draw):
    """Threat parts near every limit of the threat checks: on an endpoint, at the
    near-site limit (4e-9 of a start-goal span of 4), a keep-out reaching an endpoint
    exactly (distance 1, keep-out 1), shared positions, bad kinds, powers, keep-outs."""
    from hypothesis import strategies as st

    n = draw(st.integers(0, 5))
    parts = []
    for i in range(n):
        pos = draw(st.sampled_from(_EDGE_POSITIONS))
        power = draw(st.sampled_from([1.0, 2, 0, -1.0, math.nan, math.inf, np.float64(1.5)]))
        kind = draw(st.sampled_from(["radar", "radar", "passive", "sonar"]))
        keep = draw(st.sampled_from([None, None, 1.0, 0.5, 0.0, 5e-324, math.nan, -1.0, 1]))
        extra = {"signature": (kind, draw(st.sampled_from([0.0, 1.0]))), "planar": draw(st.booleans())}
        parts.append((f"T{i}", pos, power, kind, keep, extra))
    return parts


def test_the_threat_checks_on_arrays_find_what_the_loop_finds():
    """The array check (``_threats_clearly_fine``) lets a scenario's threats through only
    where the per-threat loop finds nothing; so ``_threat_issues`` reports, on every
    input, exactly what the loop alone reports (inputs at each limit, and beyond)."""
    from unittest import mock

    from hypothesis import given, settings
    from hypothesis import strategies as st

    import routeplan.model as model

    @settings(max_examples=400, deadline=None, derandomize=True)
    @given(st.data(), st.sampled_from([((0.0, 0.0), (4.0, 0.0)), ((0.0, 0.0), None), ((1.0, 1e-9), (4.0, 0.0))]))
    def check(data, ends):
        parts = _edge_parts(data.draw)
        start, goal = (None if p is None else np.array(p) for p in ends)
        endpoints = [(name, p) for name, p in (("start", start), ("goal", goal)) if p is not None]
        with mock.patch.object(model, "_threats_clearly_fine", return_value=False):
            loop = model._threat_issues(parts, start, goal, endpoints)
        if model._threats_clearly_fine(parts, start, goal, endpoints):
            assert loop == []
        assert model._threat_issues(parts, start, goal, endpoints) == loop

    check()


def test_a_large_clean_field_is_checked_on_arrays():
    from routeplan.model import _threats_clearly_fine, threat_part

    rng = np.random.default_rng(0)
    threats = [Threat(f"R{i}", rng.uniform(0, 50, 2), 1.0, keep_out=0.1 if i % 3 else None) for i in range(1000)]
    start, goal = np.array([-1.0, -1.0]), np.array([51.0, 51.0])
    parts = [threat_part(t) for t in threats]
    assert _threats_clearly_fine(parts, start, goal, [("start", start), ("goal", goal)])
    assert Scenario(threats, start, goal).threats == tuple(threats)


def test_the_scale_check_names_the_first_point_beyond_the_limit():
    """The coordinate check names the first point beyond ±1e50, in the order endpoints,
    threats, no-fly vertices; threats without a finite position are not counted."""
    from routeplan.model import _scale_issues

    ends = [("start", np.array([0.0, 0.0])), ("goal", np.array([4.0, 0.0]))]
    threats = [("A", (1.0, 1.0)), None, ("B", (math.nan, 0.0)), ("C", (2e50, 0.0)), ("D", (0.0, 3e50))]
    assert _scale_issues(ends, threats, [], None)[0][0] == "threats[3].position"
    zone = ("Z", [(0.0, 0.0), (1.0, 0.0), (0.0, -2e50)])
    assert _scale_issues(ends, threats[:3], [None, zone], None)[0][0] == "no_fly[1].polygon"
    odd = [("A", "not a point"), ("B", (1.0, 2.0, 3.0)), ("C", (5e50, 1.0))]  # point by point, as the loop did
    assert _scale_issues(ends, odd, [], None)[0][0] == "threats[2].position"
    assert _scale_issues([("start", np.array([1e6, 0.0]))], [("A", (1e6 + 1e-3, 0.0))], [], None)[0][0] == "start"
