"""In-flight replanning (routeplan/replan.py): warm replans agree with fresh plans."""

from __future__ import annotations

import numpy as np
import pytest

from routeplan import Constraints, InputError, Planner, Scenario, Threat, plan
from routeplan.replan import cut_route


def _field(n, seed):
    rng = np.random.default_rng(seed)
    side = np.sqrt(n / 0.3125)
    threats = [Threat(f"R{i}", rng.uniform(0, side, 2), float(rng.uniform(0.5, 2))) for i in range(n)]
    m = 0.1 * side
    return Scenario(threats, start=(-m, -m), goal=(side + m, side + m),
                    bounds=(-2 * m, -2 * m, side + 2 * m, side + 2 * m), constraints=Constraints(length_price=1.0))


def _along(w, share):
    seg = np.hypot(*np.diff(w, axis=0).T)
    cum = np.concatenate([[0], np.cumsum(seg)])
    s = share * cum[-1]
    j = min(int(np.searchsorted(cum, s)) - 1, len(seg) - 1)
    j = max(j, 0)
    return w[j] + (s - cum[j]) / seg[j] * (w[j + 1] - w[j])


def test_cut_route_starts_at_the_position_and_keeps_the_rest():
    w = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 1.0]])
    out = cut_route(w, [1.4, 0.1])
    np.testing.assert_array_equal(out, [[1.4, 0.1], [2.0, 0.0], [3.0, 1.0]])
    np.testing.assert_array_equal(cut_route(w, [2.0, 0.0]), [[2.0, 0.0], [3.0, 1.0]])
    np.testing.assert_array_equal(cut_route(w, [9.0, 9.0]), [[9.0, 9.0], [3.0, 1.0]])


def _edits(rng, planner, kind):
    w = planner.result.waypoints
    names = [t.id for t in planner.scenario.threats]
    if kind == "advance":
        return dict(position=_along(w, 0.02))
    if kind == "popup":
        q = _along(w, rng.uniform(0.3, 0.7)) + rng.normal(0, 0.3, 2)
        return dict(position=_along(w, 0.05), add_threats=[Threat("POP", q, float(rng.uniform(0.5, 2)))])
    if kind == "remove":
        d = [np.min(np.hypot(*(w - t.position).T)) for t in planner.scenario.threats]
        return dict(remove_threats=[names[int(np.argmin(d))]])  # the threat closest to the route
    t = planner.scenario.threats[int(rng.integers(len(names)))]
    return dict(move_threats={t.id: t.position + rng.normal(0, 0.5, 2)})


@pytest.mark.parametrize("n, seed", [(20, 0), (20, 1), (20, 2), (100, 3), (100, 4)])
def test_replans_agree_with_fresh_plans_of_the_changed_scenario(n, seed):
    rng = np.random.default_rng(100 + seed)
    planner = Planner(_field(n, seed))
    planner.plan()
    for kind in ("advance", "popup", "remove", "move"):
        edit = _edits(rng, planner, kind)
        warm = planner.replan(**edit)
        fresh = plan(planner.scenario)
        assert warm.objective <= fresh.objective * (1 + 2e-5), kind
        assert warm.objective >= fresh.objective * (1 - 2e-5), kind  # a different optimum would show
        np.testing.assert_array_equal(warm.waypoints[0], planner.scenario.start)
        assert warm.exposure == pytest.approx(planner.scenario.field.route_exposure(warm.waypoints), rel=1e-14)
        assert warm.success


def test_replan_full_is_a_fresh_plan_and_the_planner_follows_the_edits():
    planner = Planner(_field(20, 4))
    first = planner.plan()
    pos = _along(first.waypoints, 0.1)
    res = planner.replan(position=pos, add_threats=[Threat("NEW", pos + [3.0, 3.0], 1.0)], full=True)
    assert [t.id for t in planner.scenario.threats][-1] == "NEW"
    assert res.objective == pytest.approx(plan(planner.scenario).objective, rel=1e-12)
    planner.replan(remove_threats=["NEW"])
    assert "NEW" not in [t.id for t in planner.scenario.threats]


@pytest.mark.parametrize("edit, message", [
    (dict(remove_threats=["nope"]), "remove_threats: no threat named 'nope'"),
    (dict(move_threats={"nope": (0, 0)}), "move_threats: no threat named 'nope'"),
    (dict(move_threats={"R1": (0, np.nan)}), "move_threats['R1'] must be a finite"),
    (dict(position=(1.0, np.inf)), "position must be a finite"),
    (dict(position=(1.0, 2.0, 3.0)), "position must be a finite"),
    (dict(add_threats=[(1.0, 2.0)]), "add_threats takes Threat objects"),
    (dict(heading=float("nan")), "heading must be a finite angle"),
])
def test_bad_edits_are_refused_by_name(edit, message):
    planner = Planner(_field(20, 0))
    planner.plan()
    before = planner.scenario
    with pytest.raises(InputError, match=message.replace("[", r"\[").replace("(", r"\(")):
        planner.replan(**edit)
    assert planner.scenario is before  # nothing changed


def test_replan_before_plan_plans():
    planner = Planner(_field(20, 3))
    res = planner.replan(position=(-1.0, -1.0))
    assert res.success and planner.result is res


def test_cut_route_keeps_the_suffix_after_the_nearest_point():
    """Property, on random polylines: the cut route is the position, then exactly the
    waypoints from the point of the route nearest to it on (by arc length, via shapely)."""
    from shapely.geometry import LineString, Point

    rng = np.random.default_rng(5)
    for _ in range(200):
        w = np.cumsum(rng.normal(0, 1, (int(rng.integers(2, 12)), 2)), axis=0)
        if np.any(np.hypot(*np.diff(w, axis=0).T) < 1e-9):
            continue
        p = w[int(rng.integers(len(w)))] if rng.random() < 0.2 else rng.normal(0, 3, 2)
        line = LineString(w)
        s = line.project(Point(p))
        arc = np.concatenate([[0], np.cumsum(np.hypot(*np.diff(w, axis=0).T))])
        out = cut_route(w, p)
        np.testing.assert_array_equal(out[0], p)
        # the waypoints from the nearest point on (a vertex that is the nearest point
        # itself included, unless it is the position), never the old start
        beyond = w[1:][arc[1:] >= s - 1e-9]
        if len(beyond) and np.array_equal(beyond[0], p):
            beyond = beyond[1:]
        if len(beyond) == 0:
            beyond = w[-1:]
        np.testing.assert_allclose(out[1:], beyond, atol=0)


def test_ways_past_a_threat_clear_its_disc_on_each_side():
    from routeplan.replan import _passing

    w = np.linspace([0.0, 0.0], [10.0, 0.0], 41)
    site = np.array([5.0, 0.3])
    own, other = _passing(w, site, 1.0, +1), _passing(w, site, 1.0, -1)
    for out in (own, other):
        np.testing.assert_array_equal(out[[0, -1]], w[[0, -1]])
        assert np.all(np.hypot(*(out[1:-1] - site).T) >= 1.0 - 1e-12)
        moved = np.any(out != w, axis=1)
        assert moved.sum() == np.sum(np.hypot(*(w[1:-1] - site).T) < 1.0)
    # the route passes below the site: +1 stays below, -1 goes above
    assert np.all(own[np.any(own != w, axis=1), 1] < site[1])
    assert np.all(other[np.any(other != w, axis=1), 1] > site[1])
    np.testing.assert_array_equal(_passing(w, np.array([5.0, 30.0]), 1.0, +1), w)  # far: unchanged


@pytest.mark.parametrize("n, seed", [(20, 5), (100, 6)])
def test_advances_reoptimise_a_window_and_agree_with_fresh_plans(n, seed):
    """The vehicle moves on (on the route, then drifting off it by a few waypoint
    spacings), five times: each replan re-optimises only the route's first waypoints,
    keeps the rest of the last route bit for bit, and costs what a fresh plan of the
    new start costs."""
    rng = np.random.default_rng(seed)
    planner = Planner(_field(n, seed))
    planner.plan()
    spacing = np.sqrt(1 / 0.3125)
    windows = []
    for step in range(5):
        w = planner.result.waypoints
        drift = 0.0 if step < 2 else 0.05 * spacing
        xmin, ymin, xmax, ymax = planner.scenario.bounds
        pos = np.clip(_along(w, 0.03) + rng.normal(0, 1, 2) * drift, [xmin + 0.1, ymin + 0.1], [xmax - 0.1, ymax - 0.1])
        warm = planner.replan(position=pos)
        fresh = plan(planner.scenario)
        assert warm.success and "re-optimised" in warm.message, warm.message
        assert abs(warm.objective - fresh.objective) <= 2e-5 * fresh.objective
        np.testing.assert_array_equal(warm.waypoints[0], pos)
        k = int(warm.message.split("first ")[1].split()[0])
        windows.append(k)
        # the rest of the route is the last one's, untouched
        tail = cut_route(w, pos)[k + 1:]
        np.testing.assert_array_equal(warm.waypoints[k + 1:], tail)
        assert warm.exposure == pytest.approx(planner.scenario.field.route_exposure(warm.waypoints), rel=1e-13)
    assert min(windows) >= 16


def test_a_large_drift_is_refined_in_stages_and_agrees_with_a_fresh_plan():
    planner = Planner(_field(20, 5))
    first = planner.plan()
    res = planner.replan(position=_along(first.waypoints, 0.05) + [0.4, -0.4])
    assert res.success
    assert res.objective == pytest.approx(plan(planner.scenario).objective, rel=2e-5)


def test_an_advance_without_a_known_resolution_error_refines_in_stages():
    planner = Planner(_field(20, 7))
    first = planner.plan()
    planner._resolution = float("inf")  # as after a plan whose error could not be estimated
    res = planner.replan(position=_along(first.waypoints, 0.05))
    assert res.success and "re-optimised" not in res.message
    assert res.objective == pytest.approx(plan(planner.scenario).objective, rel=2e-5)


def test_the_freeing_gain_is_the_newton_gain_of_one_waypoint():
    """½ gᵀH⁻¹g on a waypoint's 2 × 2 block: zero at the optimum of one radar's
    symmetric two-segment route, and, a small move away, the gain of moving that
    waypoint back to its optimum (found by Nelder-Mead)."""
    from routeplan.planning.newton import Objective
    from routeplan.replan import _freeing_gain

    scn = Scenario([Threat("R", (0.0, 0.0), 1.0)], start=(-2.0, 1.0), goal=(2.0, 1.0),
                   constraints=Constraints(length_price=1.0))
    obj = Objective(scn, scn.start, scn.goal, [], 0.0)
    f = scn.field

    def cost(m):
        w = np.array([scn.start, m, scn.goal])
        return f.route_exposure(w) + float(np.hypot(*np.diff(w, axis=0).T).sum())

    from scipy.optimize import minimize

    best = minimize(cost, [0.1, 1.5], method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-14})
    assert best.x[0] == pytest.approx(0.0, abs=1e-6)  # symmetric
    m0 = np.array([0.0, best.x[1]])
    assert _freeing_gain(f, 1.0, np.array([scn.start, m0, scn.goal]), obj, 4.0) < 1e-12 * best.fun
    far = m0 + [0.05, 0.03]
    gain = _freeing_gain(f, 1.0, np.array([scn.start, far, scn.goal]), obj, 4.0)
    assert gain == pytest.approx(cost(far) - best.fun, rel=0.05)


def test_an_advance_whose_window_leaves_the_clear_region_refines_in_stages(monkeypatch):
    """With a no-fly zone on the field: the window's route is checked clear; when the
    check fails the replan refines in stages, and either way the route is clear."""
    from routeplan import NoFlyZone
    from routeplan.core.geometry import route_is_clear

    base = _field(20, 8)
    scn = base.replace(no_fly=[NoFlyZone("Z", [[3.0, 3.0], [4.0, 3.0], [4.0, 4.0], [3.0, 4.0]])])
    planner = Planner(scn)
    first = planner.plan()
    res = planner.replan(position=_along(first.waypoints, 0.05))
    assert res.success and "re-optimised" in res.message and route_is_clear(res.waypoints, scn.obstacles)
    monkeypatch.setattr("routeplan.replan.route_is_clear", lambda w, obstacles: False)
    res = planner.replan(position=_along(res.waypoints, 0.05))
    assert res.success and "re-optimised" not in res.message
    assert route_is_clear(res.waypoints, scn.obstacles)
    assert res.objective == pytest.approx(plan(planner.scenario).objective, rel=2e-5)


def test_the_other_way_past_reflects_across_the_route_s_chord():
    """−1 mirrors each point inside the disc across the line through the site along the
    route's chord (start → goal), then pushes it out to the radius; a point on the site
    goes out at right angles to the chord."""
    from routeplan.replan import _passing

    w = np.array([[0.0, 0.0], [2.0, 1.0], [4.0, 2.05], [4.0, 2.0], [6.0, 3.6], [8.0, 4.0]])
    site = np.array([4.0, 2.0])
    chord = (w[-1] - w[0]) / np.hypot(*(w[-1] - w[0]))
    normal = np.array([-chord[1], chord[0]])
    out = _passing(w, site, 0.5, -1)
    # the point off the chord's line moved to the other side of it, at the radius
    side_before = float((w[2] - site) @ normal)
    side_after = float((out[2] - site) @ normal)
    assert side_before * side_after < 0
    assert np.hypot(*(out[2] - site)) == pytest.approx(0.5, rel=1e-12)
    # the point on the site: out along the normal of the chord
    np.testing.assert_allclose(out[3] - site, 0.5 * normal, atol=1e-12)
    np.testing.assert_array_equal(out[[0, 1, 4, 5]], w[[0, 1, 4, 5]])


def test_near_the_goal_the_carried_error_is_too_large_and_the_rest_is_refined_in_stages():
    """Three waypoints left (the vehicle, one corner, the goal): the last plan's absolute
    resolution error is too large a share of so short a route's objective, so the window
    is not trusted; the stages refine it, and the replan equals a fresh plan."""
    planner = Planner(_field(20, 9))
    first = planner.plan()
    w = first.waypoints
    pos = w[-3] + 0.4 * (w[-2] - w[-3])  # between the last corners: the cut route has 3 points
    left = planner.scenario.field.route_exposure(np.array([pos, w[-2], w[-1]])) + planner.scenario.length_price * (
        np.hypot(*(w[-2] - pos)) + np.hypot(*(w[-1] - w[-2])))
    assert planner._resolution / left > planner.options.tol  # the premise
    res = planner.replan(position=pos)
    assert res.success and "re-optimised" not in res.message
    assert res.objective == pytest.approx(plan(planner.scenario).objective, rel=2e-5)


def test_a_threat_edit_races_the_warm_route_the_old_topologies_and_both_ways_past():
    """The candidates of a pop-up replan include, besides the changed field's roadmap
    topologies, the warm route, every old topology within the pruning margin, and the
    two ways past the new threat (by their topology signatures)."""
    from routeplan.planning.pipeline import seed_candidate
    from routeplan.core.polyline import resample

    planner = Planner(_field(20, 8))  # other topologies 13 %, 20 % and 22 % above the best
    first = planner.plan()
    q = _along(first.waypoints, 0.5) + [0.1, -0.1]
    pop = Threat("POP", q, 1.0)
    new = planner.edited(add_threats=[pop])
    warm = cut_route(first.waypoints, new.start)
    old, passing = planner._alternatives(new, warm, [pop], None)
    best = planner._routes[0][0]
    assert len(old) == sum(f <= (1 + planner.options.prune_margin) * best for f, _ in planner._routes[1:]) == 2
    assert len(passing) == 2
    _, _, records = planner._field_changed(new, warm, [pop], None)
    raced = {rec.candidate.signature for rec in records}
    n = planner.options.coarse_points
    for w in [warm] + old + passing:
        assert seed_candidate(resample(w, n), new).signature in raced


def test_a_window_of_one_waypoint_is_re_optimised():
    """With three waypoints left and the resolution error taken as known and small, the
    window is the one corner between the vehicle and the goal: it moves, and the route
    costs less than with the corner where it was."""
    planner = Planner(_field(20, 9))
    first = planner.plan()
    w = first.waypoints
    pos = w[-3] + 0.4 * (w[-2] - w[-3]) + [0.0, 0.01]  # off the route a little, 3 points left
    planner._resolution = 0.0  # as if the last plan's error were known to be nil
    res = planner.replan(position=pos)
    assert "first 1 waypoints re-optimised" in res.message and len(res.waypoints) == 3
    kept = np.array([pos, w[-2], w[-1]])
    fld, price = planner.scenario.field, planner.scenario.length_price
    before = fld.route_exposure(kept) + price * float(np.hypot(*np.diff(kept, axis=0).T).sum())
    assert not np.array_equal(res.waypoints[1], w[-2]) and res.objective < before


def test_beside_runs_both_and_lets_an_error_through_after_the_other_ends():
    """replan._beside runs its first job on a worker while the second runs here; an error
    of the second goes on only once the first has ended (nothing left running)."""
    import time

    from routeplan.replan import _beside

    scn = _field(20, 0)
    done = []

    def first():
        time.sleep(0.05)
        done.append("first")
        return 1

    assert _beside(first, lambda: 2, scn, 0.0) == (1, 2)

    def second():
        raise RuntimeError("second")

    done.clear()
    with pytest.raises(RuntimeError, match="second"):
        _beside(first, second, scn, 0.0)
    assert done == ["first"]


def test_the_other_way_past_finds_what_the_derived_roadmap_misses():
    """A chain of edits (as ``benchmarks/replan_chains.py``: field 1 of its 20-threat
    fields) whose fourth replan, a pop-up on a roadmap derived three times over, has
    its best topology, the new threat passed on the other side, among the candidates of
    a roadmap built afresh but not among the derived one's: the way past the threat
    reflected across the route finds it (without it the replan ended 1.1 % above the
    fresh plan)."""
    rng = np.random.default_rng(301)
    side = np.sqrt(20 / 0.3125)
    threats = [Threat(f"R{i}", rng.uniform(0, side, 2), float(rng.uniform(0.5, 2)), "radar" if i % 3 else "passive")
               for i in range(20)]
    m = 0.1 * side
    planner = Planner(Scenario(threats, start=(-m, -m), goal=(side + m, side + m),
                               bounds=(-2 * m, -2 * m, side + 2 * m, side + 2 * m),
                               constraints=Constraints(length_price=1.0)))
    planner.plan()
    rng = np.random.default_rng(501)
    for step, kind in enumerate(["popup", "remove", "move", "popup"]):
        w, current = planner.result.waypoints, planner.scenario.threats
        if kind == "popup":
            q = _along(w, rng.uniform(0.3, 0.7)) + rng.normal(0, 0.3, 2)
            edit = dict(position=_along(w, 0.05), add_threats=[Threat(f"POP{step}", q, float(rng.uniform(0.5, 2)))])
        elif kind == "remove":
            d = [np.min(np.hypot(*(w - t.position).T)) for t in current]
            edit = dict(remove_threats=[current[int(np.argmin(d))].id])
        else:
            t = current[int(rng.integers(len(current)))]
            edit = dict(move_threats={t.id: t.position + rng.normal(0, 0.5, 2)})
        warm = planner.replan(**edit)
    assert planner._roadmap.frame.edits > 0  # the premise: the last replan ran on a derived roadmap
    fresh = plan(planner.scenario)
    assert warm.signature == fresh.signature
    assert warm.objective == pytest.approx(fresh.objective, rel=2e-5)


def test_a_replan_s_timings_are_its_phases():
    """A replan reports the wall time of each phase it ran: the edit, the derived roadmap,
    its candidates and the seeds, their screen and every refinement; on the derived
    roadmap they run one after the other, so they add up to no more than the total."""
    planner = Planner(_field(20, 2))
    first = planner.plan()
    pop = Threat("POP", _along(first.waypoints, 0.5) + [0.2, 0.1], 1.0)
    t = planner.replan(add_threats=[pop]).timings
    assert planner._roadmap.frame.edits > 0  # the premise: derived, not built
    phases = ("edit_s", "roadmap_s", "search_s", "topology_s", "refine_s")
    assert set(t) == set(phases) | {"total_s"}
    assert all(t[k] > 0 for k in phases)
    assert sum(t[k] for k in phases) <= t["total_s"]
    moved = planner.replan(position=_along(planner.result.waypoints, 0.02)).timings
    assert moved["roadmap_s"] == moved["search_s"] == moved["topology_s"] == 0.0
    assert 0 < moved["refine_s"] <= moved["total_s"]


def _square_field(n, seed):
    """``n`` radars as ``benchmarks/plan_scaling.py`` draws them (all sites, then all powers)."""
    rng = np.random.default_rng(seed)
    side = np.sqrt(n / 0.3125)
    sites, powers = rng.uniform(0.0, side, (n, 2)), rng.uniform(0.5, 2.0, n)
    m = 0.1 * side
    return Scenario([Threat(f"R{i}", p, w) for i, (p, w) in enumerate(zip(sites, powers))], start=(-m, -m),
                    goal=(side + m, side + m), bounds=(-2 * m, -2 * m, side + 2 * m, side + 2 * m),
                    constraints=Constraints(length_price=1.0))


def test_a_coarse_stage_stopped_at_the_check_could_not_have_raced(monkeypatch):
    """A pop-up beside a 40-radar route: one way past it crawls (damped steps on an
    indefinite Hessian). Stopped at the check (30 Newton steps) 11.6 % above the best, it
    does not go on; taken to the limit it ends at 34 steps 11.1 % above, still beyond the
    race's 3 % bar. The replan is the same either way, and every run that stopped
    elsewhere is the same run."""
    import copy

    import routeplan.planning.pipeline as pipeline
    import routeplan.replan as replan_module

    first = Planner(_square_field(40, 1))
    first.plan()
    pop = Threat("POP", (12.73250291348761, 4.91172174106832), 1.5261101397414525)
    out, at, limit = {}, pipeline.SEED_STEP_CHECK, pipeline.SEED_STEP_LIMIT
    for check in (at, limit):
        monkeypatch.setattr(pipeline, "SEED_STEP_CHECK", check)
        seen = []

        def kept(*args, **kwargs):
            records = pipeline.refine_coarse(*args, **kwargs)
            seen.extend(r.coarse for r in records if r.coarse is not None)
            return records

        monkeypatch.setattr(replan_module, "refine_coarse", kept)
        out[check] = (copy.deepcopy(first).replan(add_threats=[pop]), seen)
    (checked, runs), (full, full_runs) = out[at], out[limit]
    margin = first.options.finalist_margin
    best = min(r.objective for r in runs)
    stopped = [i for i, r in enumerate(runs) if r.nit == at and r.stages[-1].optimizer.endswith("limit")]
    assert len(stopped) == 1
    i = stopped[0]
    assert runs[i].objective > best * (1 + margin + pipeline.SEED_STEP_SLACK)
    assert full_runs[i].nit > at
    assert full_runs[i].objective > min(r.objective for r in full_runs) * (1 + margin)  # it would not have raced
    for j, (a, b) in enumerate(zip(runs, full_runs)):
        if j != i:
            assert (a.objective, a.nit) == (b.objective, b.nit)
    assert checked.objective == full.objective and checked.success
    assert np.array_equal(checked.waypoints, full.waypoints)


def test_a_replan_reports_the_newton_iterations_it_took(monkeypatch):
    """``nit`` and ``nfev`` of a replan are those of every refinement it ran, as a fresh
    plan's are: the window of an advance, or every seed's coarse stage, race and finals
    after a threat edit (they were 0)."""
    import routeplan.planning.refine as refine_module
    import routeplan.replan as replan_module

    taken = {"window": 0, "stages": 0}

    def counting(module, key):
        real = module.newton_stage

        def stage(*args, **kwargs):
            res = real(*args, **kwargs)
            taken[key] += res.nit
            return res

        monkeypatch.setattr(module, "newton_stage", stage)

    counting(replan_module, "window")
    counting(refine_module, "stages")
    p = Planner(_field(20, 2))
    first = p.plan()
    assert first.nit == taken["stages"] > 0
    moved = p.replan(position=_along(first.waypoints, 0.02))
    assert "re-optimised" in moved.message
    assert moved.nit == taken["window"] > 0 and moved.nfev >= moved.nit
    before = taken["stages"]
    popup = p.replan(add_threats=[Threat("POP", _along(moved.waypoints, 0.5) + 0.2, 1.0)])
    assert popup.nit == taken["stages"] - before > 0 and popup.nfev > popup.nit
