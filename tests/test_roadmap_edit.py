"""The roadmap of an edited threat field, derived from the last roadmap (planning/roadmap_edit.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from routeplan import Constraints, NoFlyZone, Planner, Scenario, Threat
from routeplan.planning.roadmap import build_roadmap
from routeplan.planning.roadmap_edit import REUSE_EDITS, edited_roadmap, threat_index


def _field(n, seed):
    rng = np.random.default_rng(seed)
    side = np.sqrt(n / 0.3125)
    threats = [Threat(f"R{i}", rng.uniform(0, side, 2), float(rng.uniform(0.5, 2)),
                      "radar" if i % 3 else "passive") for i in range(n)]
    m = 0.1 * side
    return Scenario(threats, start=(-m, -m), goal=(side + m, side + m),
                    bounds=(-2 * m, -2 * m, side + 2 * m, side + 2 * m), constraints=Constraints(length_price=1.0))


def _edit(scn, gone=(), moved=None, added=(), start=None):
    """(new scenario, index, moved old indices) as Planner.edited orders the threats."""
    moved = moved or {}
    threats = [dataclasses.replace(t, position=np.asarray(moved[t.id], float)) if t.id in moved else t
               for t in scn.threats]
    index, k = [], 0
    for t in scn.threats:
        index.append(-1 if t.id in gone else k)
        k += t.id not in gone
    threats = [t for t in threats if t.id not in gone] + list(added)
    changes = {"threats": threats}
    if start is not None:
        changes["start"] = np.asarray(start, float)
    ids = [t.id for t in scn.threats]
    return dataclasses.replace(scn, **changes), index, [ids.index(n) for n in moved]


def _check_exact(rm, scn):
    """Every weight of ``rm`` is the exact cost of its edge in ``scn``, every edge finite."""
    a, b = rm.positions[rm.edges.uv[:, 0]], rm.positions[rm.edges.uv[:, 1]]
    exact = scn.field.segment_exposure(a, b)
    np.testing.assert_allclose(rm.edges.exposure, exact, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(rm.edges.length, np.hypot(*(b - a).T), rtol=1e-12, atol=1e-12)  # the builder's frame
    np.testing.assert_allclose(rm.edges.weight, exact + scn.length_price * rm.edges.length, rtol=1e-11, atol=1e-13)
    assert np.all(np.isfinite(rm.edges.weight))


def _near(scn, k):
    """The threat nearest the middle of the straight start-goal line, and a point beside it."""
    sites = scn.threat_arrays()[0]
    mid = 0.5 * (scn.start + scn.goal)
    order = np.argsort(np.hypot(*(sites - mid).T))
    return scn.threats[int(order[k])]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_edited_weight_is_the_exact_cost_in_the_changed_field(seed):
    old = _field(30, seed)
    rm = build_roadmap(old)
    t = _near(old, 0)
    pop = Threat("POP", t.position + [0.4, -0.3], 1.5)
    cases = [
        _edit(old, added=[pop]),
        _edit(old, gone={t.id}),
        _edit(old, moved={t.id: t.position + [0.5, 0.2]}),
        _edit(old, gone={_near(old, 1).id}, added=[pop], start=old.start + [0.3, 0.2]),
    ]
    for new, index, moved in cases:
        out = edited_roadmap(rm, old, new, index, moved)
        assert out is not None
        _check_exact(out, new)
        assert out.frame.edits == len([i for i in index if i < 0]) + len(moved) + (len(new.threats) - (
            len(index) - sum(i < 0 for i in index)))


def test_an_edge_that_a_removed_threat_dominated_is_costed_again():
    """A removed radar beside an edge held nearly all of its exposure: the edited weight
    is still exact to rounding (the subtraction would cancel the digits)."""
    old = _field(30, 4)
    rm = build_roadmap(old)
    a, b = rm.positions[rm.edges.uv[:, 0]], rm.positions[rm.edges.uv[:, 1]]
    k = int(np.argmax(rm.edges.length * (rm.edges.sites[:, 1] >= 0)))  # a long ridge between two threats
    p = 0.5 * (a[k] + b[k])
    d = b[k] - a[k]
    close = Threat("CLOSE", p + 1e-4 * np.array([-d[1], d[0]]) / np.hypot(*d), 2.0)
    mid, index, moved = _edit(old, added=[close])
    rm2 = edited_roadmap(rm, old, mid, index, moved)
    assert rm2.edges.exposure.max() > 1e6  # the edge beside it costs a lot
    new, index, moved = _edit(mid, gone={"CLOSE"})
    out = edited_roadmap(rm2, mid, new, index, moved)
    _check_exact(out, new)


def test_site_pairs_follow_the_threats_new_indices():
    old = _field(30, 5)
    rm = build_roadmap(old)
    gone = _near(old, 0)
    new, index, moved = _edit(old, gone={gone.id}, added=[Threat("POP", (1.0, 1.0), 1.0)])
    out = edited_roadmap(rm, old, new, index, moved)
    old_ids = [t.id for t in old.threats]
    new_ids = [t.id for t in new.threats]
    r = old_ids.index(gone.id)
    before = {tuple(sorted(map(tuple, rm.positions[uv].tolist()))): tuple(s) for uv, s in
              zip(rm.edges.uv, rm.edges.sites.tolist())}
    seen = 0
    for uv, s in zip(out.edges.uv, out.edges.sites.tolist()):
        key = tuple(sorted(map(tuple, out.positions[uv].tolist())))
        if key not in before:  # a link, or a side of the new threat's cell
            assert s == [-1, -1] or new_ids[s[0]] == "POP"
            continue
        i, j = before[key]
        want = [old_ids[x] for x in (i, j) if x >= 0 and x != r]
        got = [new_ids[x] for x in s if x >= 0]
        assert got == want and (s[1] < 0 or s[0] >= 0)
        seen += 1
    assert seen > 100


def test_a_removed_threat_leaves_corridors_through_its_cell_and_a_moved_start_is_joined():
    old = _field(30, 6)
    rm = build_roadmap(old)
    gone = _near(old, 0)
    start = old.start + [0.4, 0.1]
    new, index, moved = _edit(old, gone={gone.id}, start=start)
    out = edited_roadmap(rm, old, new, index, moved)
    node = int(np.flatnonzero(np.all(out.positions == gone.position, axis=1))[0])
    r = [t.id for t in old.threats].index(gone.id)
    cell = np.unique(rm.edges.uv[(rm.edges.sites == r).any(axis=1)])
    linked = set(out.edges.uv[(out.edges.uv == node).any(axis=1)].ravel().tolist()) - {node}
    assert linked == set(cell.tolist())
    np.testing.assert_array_equal(out.positions[out.start], start)
    assert not (out.edges.uv == rm.start).any()  # the old start is no longer joined
    at_start = out.edges.uv[(out.edges.uv == out.start).any(axis=1)]
    assert len(at_start) >= 4 and ((at_start == out.goal).any(axis=1)).sum() == 1
    _check_exact(out, new)


def test_the_diagram_is_rebuilt_after_enough_edits_and_off_plain_fields():
    old = _field(30, 7)
    rm = build_roadmap(old)
    scn = old
    for k in range(REUSE_EDITS):
        new, index, moved = _edit(scn, added=[Threat(f"P{k}", (1.0 + 0.3 * k, 2.0), 1.0)])
        rm = edited_roadmap(rm, scn, new, index, moved)
        assert rm is not None and rm.frame.edits == k + 1
        scn = new
    new, index, moved = _edit(scn, added=[Threat("LAST", (5.0, 2.0), 1.0)])
    assert edited_roadmap(rm, scn, new, index, moved) is None
    walled = dataclasses.replace(old, no_fly=[NoFlyZone("BOX", [(2, 2), (3, 2), (3, 3), (2, 3)])])
    assert build_roadmap(walled).frame is None
    new, index, moved = _edit(old, added=[Threat("POP", (1.0, 1.0), 1.0)])
    assert edited_roadmap(build_roadmap(old), old, dataclasses.replace(new, goal=new.goal + 0.1), index, moved) is None


def test_replans_edit_the_roadmap_and_agree_with_fresh_plans():
    """Successive pop-ups and removals: each replan derives its roadmap from the last,
    and its objective is the fresh plan's to the tolerance (or better)."""
    from routeplan import plan

    planner = Planner(_field(40, 8))
    first = planner.plan()
    w = first.waypoints
    rng = np.random.default_rng(8)
    for k in range(4):
        q = w[len(w) // 2 + 20 * k - 30] + rng.normal(0, 0.3, 2)
        res = planner.replan(add_threats=[Threat(f"POP{k}", q, 1.0)]) if k % 2 == 0 else planner.replan(
            remove_threats=[planner.scenario.threats[int(rng.integers(40))].id])
        assert planner._roadmap.frame.edits == k + 1
        ref = plan(planner.scenario)
        assert res.objective <= ref.objective * (1 + 2e-5)
        w = res.waypoints


@pytest.mark.parametrize("seed", [10, 11, 12])
def test_a_new_threat_gets_its_voronoi_cell_joined_to_the_ridges_it_cuts(seed):
    """Each side of the new threat's cell lies on the bisector of the new threat and the
    threat its pair names, nearer those two than any other threat; each corner is joined
    to both ends of a roadmap edge that passes through it."""
    old = _field(30, seed)
    rm = build_roadmap(old)
    rng = np.random.default_rng(seed)
    side = np.sqrt(30 / 0.3125)
    q = rng.uniform(0.2 * side, 0.8 * side, 2)
    new, index, moved = _edit(old, added=[Threat("POP", q, 1.0)])
    out = edited_roadmap(rm, old, new, index, moved)
    k = len(new.threats) - 1
    sites = new.threat_arrays()[0]
    ring = np.flatnonzero(out.edges.sites[:, 0] == k)
    assert len(ring) >= 3
    corners = set()
    for r in ring.tolist():
        a, b = out.positions[out.edges.uv[r]]
        j = int(out.edges.sites[r, 1])
        corners.update(out.edges.uv[r].tolist())
        if j < 0:  # a side across a sentinel
            continue
        for p in (a, 0.5 * (a + b), b):
            d = np.hypot(*(sites - p).T)
            assert d[k] == pytest.approx(d[j], rel=1e-9, abs=1e-9)
            assert d[k] <= d.min() * (1 + 1e-9)
    old_edges = {tuple(sorted(map(tuple, rm.positions[uv].tolist()))) for uv in rm.edges.uv}
    for c in corners:
        nbrs = out.edges.uv[(out.edges.uv == c).any(axis=1)]
        others = [int(v) for v in nbrs.ravel() if v != c and v not in corners]
        pairs = [(u, v) for i, u in enumerate(others) for v in others[i + 1:]]
        on = [tuple(sorted(map(tuple, out.positions[[u, v]].tolist()))) in old_edges for u, v in pairs]
        assert any(on), "a corner of the cell is joined to both ends of the ridge it lies on"


def _along(w, share):
    seg = np.hypot(*np.diff(w, axis=0).T)
    cum = np.concatenate([[0], np.cumsum(seg)])
    j = int(np.clip(np.searchsorted(cum, share * cum[-1]) - 1, 0, len(seg) - 1))
    return w[j] + (share * cum[-1] - cum[j]) / seg[j] * (w[j + 1] - w[j])


def _chained_edit(rng, planner, kind, step):
    """One edit of a flight: a pop-up near the route 30-70 % along with the vehicle moved
    5 % on, the threat nearest the route gone, a threat moved, or the vehicle moved 2 % on."""
    w = planner.result.waypoints
    threats = planner.scenario.threats
    if kind == "advance":
        return dict(position=_along(w, 0.02))
    if kind == "popup":
        q = _along(w, rng.uniform(0.3, 0.7)) + rng.normal(0, 0.3, 2)
        return dict(position=_along(w, 0.05), add_threats=[Threat(f"POP{step}", q, float(rng.uniform(0.5, 2)))])
    if kind == "remove":
        d = [np.min(np.hypot(*(w - t.position).T)) for t in threats]
        return dict(remove_threats=[threats[int(np.argmin(d))].id])
    t = threats[int(rng.integers(len(threats)))]
    return dict(move_threats={t.id: t.position + rng.normal(0, 0.5, 2)})


@pytest.mark.parametrize("seed", [0, 2, 9])  # 2 and 9 failed with the start joined as built, no new cells
def test_chained_edits_with_the_vehicle_moving_agree_with_fresh_plans(seed):
    """Twelve edits in a row (pop-ups with the vehicle moved on, removals, moves,
    advances), every threat-edit replan on a roadmap derived from the last: none ends
    above the fresh plan of its scenario by more than the tolerance, and none reports
    failure where the fresh plan succeeds with as good a route."""
    from routeplan import plan

    rng = np.random.default_rng(500 + seed)
    planner = Planner(_field(20, 300 + seed))
    planner.plan()
    derived = 0
    for step in range(12):
        kind = "popup" if step % 3 == 0 else ["popup", "remove", "move", "advance"][step % 4]
        edit = _chained_edit(rng, planner, kind, step)
        warm = planner.replan(**edit)
        ref = plan(planner.scenario)
        assert warm.objective <= ref.objective * (1 + 1e-5)
        if ref.success and not warm.success:
            assert warm.objective < ref.objective * (1 - 1e-5)  # a better route, not yet resolved
        derived += kind != "advance" and planner._roadmap.frame.edits > 0
    assert derived >= 6


def test_a_derived_roadmap_that_falls_apart_is_built_again(monkeypatch):
    """Should an edit cut every way from start to goal on the derived roadmap (an edge
    through a new threat is dropped), the replan builds the changed field's roadmap
    and plans on it: the same answer as a fresh plan, no NoRouteError."""
    import routeplan.replan as replan_mod
    from routeplan import plan

    def cut(rm, old, new, index, moved=(), far_field_tol=None):
        out = edited_roadmap(rm, old, new, index, moved)
        e = out.edges
        keep = (e.uv != out.start).all(axis=1)  # nothing leaves the start
        return dataclasses.replace(out, edges=type(e)(e.uv[keep], e.weight[keep], e.length[keep], e.exposure[keep],
                                                      e.sites[keep]))

    monkeypatch.setattr(replan_mod, "edited_roadmap", cut)
    planner = Planner(_field(20, 13))
    first = planner.plan()
    q = first.waypoints[len(first.waypoints) // 2] + [0.3, -0.2]
    res = planner.replan(add_threats=[Threat("POP", q, 1.0)])
    assert planner._roadmap.frame.edits == 0  # built, not derived
    assert res.objective <= plan(planner.scenario).objective * (1 + 1e-5)


def test_a_pop_up_on_a_threat_is_merged_and_the_weights_follow():
    """A pop-up on an existing threat's position is merged into it (a new id, the powers
    summed): by ids that threat went and the merged one came, so every derived weight
    is still exact; two pop-ups on one point come as one."""
    old = _field(30, 14)
    rm = build_roadmap(old)
    t = old.threats[4]  # a radar (a pop-up radar cannot share a passive sensor's position)
    for added in ([Threat("POP", t.position, 1.0)], [Threat("P", (2.0, 2.0), 1.0), Threat("Q", (2.0, 2.0), 0.5)]):
        with pytest.warns(Warning, match="merged"):
            new = dataclasses.replace(old, threats=list(old.threats) + added)
        index, changed = threat_index(old, new)
        out = edited_roadmap(rm, old, new, index, changed)
        assert out is not None
        _check_exact(out, new)


def test_threat_index_follows_ids_and_flags_changed_threats():
    old = _field(10, 15)
    t = old.threats
    new = dataclasses.replace(old, threats=[t[2], dataclasses.replace(t[0], power=t[0].power * 2), t[1],
                                            dataclasses.replace(t[5], position=t[5].position + 0.1), t[3], t[4],
                                            t[6], t[7], Threat("NEW", (1.0, 1.0), 1.0)])
    index, changed = threat_index(old, new)
    assert index.tolist() == [1, 2, 0, 4, 5, 3, 6, 7, -1, -1]
    assert changed == [0, 5]
    out = edited_roadmap(build_roadmap(old), old, new, index, changed)
    assert out is not None and out.frame.edits == 2 + 2 + 1  # 2 went, 2 changed, 1 came
    _check_exact(out, new)
