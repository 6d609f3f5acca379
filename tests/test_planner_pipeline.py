"""Roadmap, search and refiner building blocks."""

import math

import networkx as nx
import numpy as np
import pytest

from routeplan import Scenario, Threat, load_scenario, plan
from routeplan.core.analytic import single_radar
from routeplan.core.exposure import route_exposure
from routeplan.core.polyline import resample
from routeplan.planning.refine import refine_route
from routeplan.planning.roadmap import build_roadmap
from routeplan.planning.search import distinct_routes, shortest_route
from routeplan.planning.topology import topology_signature

from .conftest import SCENARIOS


def _check_roadmap(scn, rtol=1e-9):
    rm = build_roadmap(scn)
    g = rm.graph
    assert nx.has_path(g, rm.start, rm.goal)
    xmin, ymin, xmax, ymax = scn.bounds
    pos = rm.positions
    span = max(xmax - xmin, ymax - ymin)
    assert np.all(pos[:, 0] >= xmin - 1e-6 * span) and np.all(pos[:, 0] <= xmax + 1e-6 * span)
    # edge weights are the exact exposure of the edge plus the length price
    uv = np.array(list(g.edges()))
    if len(scn.threats):
        exact = scn.field.segment_exposure(pos[uv[:, 0]], pos[uv[:, 1]])
        got = np.array([g.edges[u, v]["exposure"] for u, v in uv])
        # the roadmap prices each edge in re-centred coordinates: an edge differs from
        # its stored absolute ends by their rounding, which matters for short edges
        ulp = 4e-16 * float(np.abs(pos).max())
        length = np.hypot(*(pos[uv[:, 1]] - pos[uv[:, 0]]).T)
        assert np.all(np.abs(got - exact) <= (rtol + 10 * ulp / length) * exact)
    return rm


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_roadmap_of_bundled_scenarios_and_astar_equals_dijkstra(path):
    scn = load_scenario(path)
    rm = _check_roadmap(scn)
    w = lambda nodes: nx.path_weight(rm.graph, nodes, "weight")  # noqa: E731
    assert w(shortest_route(rm, "astar")) == pytest.approx(w(shortest_route(rm, "dijkstra")), rel=1e-12)


@pytest.mark.parametrize(
    "sites",
    [[], [(0.3, 0.2)], [(0.2, 0.5), (0.7, 0.4)], [(0.1, 0.5), (0.4, 0.5), (0.7, 0.5), (0.9, 0.5)]],
    ids=["0 threats", "1 threat", "2 threats", "collinear"],
)
@pytest.mark.parametrize("offset", [0.0, 1e7])
def test_degenerate_roadmaps(sites, offset):
    o = np.array([offset, -offset])
    scn = Scenario([Threat(f"T{i}", np.array(p) + o) for i, p in enumerate(sites)],
                   start=np.array([0.0, 0.0]) + o, goal=np.array([1.0, 1.0]) + o,
                   bounds=(offset - 1, -offset - 1, offset + 2, -offset + 2))
    # at 1e7 offsets the check itself, in absolute coordinates, loses ~1e-8 (the roadmap
    # computes in re-centred coordinates)
    rm = _check_roadmap(scn, rtol=1e-9 if offset == 0 else 1e-6)
    assert rm.graph.number_of_edges() >= 1


def test_distinct_routes_have_distinct_signatures():
    scn = load_scenario("scenarios/random_field_20.yaml")
    rm = build_roadmap(scn)
    sites = scn.threat_arrays()[0]
    cands = distinct_routes(rm, sites, k=5)
    sigs = [c.signature for c in cands]
    assert len(set(sigs)) == len(sigs) >= 3
    for c in cands:
        assert topology_signature(c.waypoints, sites) == c.signature
        assert c.exposure == pytest.approx(route_exposure(c.waypoints, scn), rel=1e-9)
    assert cands[0].objective == min(c.objective for c in cands)


def test_signature_of_straight_line_and_of_a_detour():
    sites = np.array([[0.5, 0.1]])
    assert topology_signature([[0, 0], [1, 0]], sites) == ()
    assert topology_signature([[0, 0], [0.5, 1.0], [1, 0]], sites) == ((0, -1),)
    assert topology_signature([[0, 0], [0.5, -1.0], [1, 0]], sites) == ()


@pytest.mark.parametrize("ratio,theta_deg", [(1.0, 45.0), (2.0, 20.0)])
def test_refiner_recovers_the_single_radar_optimum(ratio, theta_deg):
    th = math.radians(theta_deg)
    goal = ratio * np.array([math.cos(th), math.sin(th)])
    scn = Scenario([Threat("R", (0.0, 0.0))], start=(1.0, 0.0), goal=goal, bounds=(-4, -4, 4, 4))
    rm = build_roadmap(scn)
    seed = rm.path_points(shortest_route(rm))
    res = refine_route(seed, scn, tol=1e-6)
    exact = single_radar(1.0, ratio, th)
    assert res.exposure == pytest.approx(exact.cost, rel=1e-5)
    assert res.objective <= route_exposure(seed, scn)
    # the route follows R*(theta)
    ang = np.arctan2(res.waypoints[:, 1], res.waypoints[:, 0])
    r = np.hypot(*res.waypoints.T)
    assert np.max(np.abs(r - exact.radius(np.clip(ang, 0, th)))) < 1e-3


def test_resample_keeps_ends_and_spreads_evenly():
    w = np.array([[0, 0], [1, 0], [1, 3]], float)
    r = resample(w, 9)
    np.testing.assert_array_equal(r[[0, -1]], w[[0, -1]])
    np.testing.assert_allclose(np.hypot(*np.diff(r, axis=0).T), 0.5, rtol=1e-12)


# --- pruning (Sec. 6.3) pinned where it must and must not drop a candidate ---------------

def _screened(name, **kw):
    from routeplan.planning.pipeline import candidates, screen
    from routeplan.planning.roadmap import build_roadmap

    scn = load_scenario(f"scenarios/{name}.yaml")
    rm = build_roadmap(scn)
    cands = candidates(rm, scn, 8, "astar")
    return cands, screen(rm, scn, cands, **kw)


def _dominated(rec):
    return any(p.ratio is not None and p.ratio > 1.0 for p in rec.passages)


def test_pruning_drops_exactly_the_dominated_candidates_beyond_the_margin():
    cands, recs = _screened("random_field_20", prune=True, prune_margin=0.0)
    best = min(c.objective for c in cands)
    assert [r.pruned for r in recs] == [_dominated(r) and r.candidate.objective > best for r in recs]
    assert sum(r.pruned for r in recs) == 5
    top = min(recs, key=lambda r: r.candidate.objective)
    assert _dominated(top) and not top.pruned  # the roadmap's best is never pruned, even when dominated
    kept_ratios = [p.ratio for r in recs if not r.pruned for p in r.passages if p.ratio is not None]
    assert any(0.6 < v < 1.0 for v in kept_ratios)  # go-between passages (ratio < 1) do not prune


def test_prune_margin_protects_candidates_close_to_the_best():
    cands, tight = _screened("random_field_20", prune=True, prune_margin=0.0)
    _, wide = _screened("random_field_20", prune=True, prune_margin=0.35)
    best = min(c.objective for c in cands)
    protected = [t.pruned and not w.pruned for t, w in zip(tight, wide)]
    assert sum(protected) == 1  # the dominated candidate at 1.331 x best
    assert all(w.candidate.objective <= 1.35 * best for w, p in zip(wide, protected) if p)
    _, off = _screened("random_field_20", prune=False, prune_margin=0.0)
    assert not any(r.pruned for r in off)


@pytest.mark.parametrize("name, pruned", [("random_field_20", 5), ("two_radars_offset", 1), ("unequal_pair", 1),
                                          ("single_radar_45", 0), ("no_fly_corridor", 0)])
def test_the_plan_reports_what_pruning_did(name, pruned):
    res = plan(load_scenario(f"scenarios/{name}.yaml"), max_points=65)
    assert res.info.pruned == pruned and res.info.kept == len(res.info.candidates) - pruned
    assert sum(c.pruned for c in res.info.candidates) == pruned
    assert sum(c.chosen for c in res.info.candidates) == 1


# --- roadmap structure ------------------------------------------------------------------

BUNDLED = ["minimax_trap", "mixed_radar_passive", "no_fly_corridor", "random_field_20", "single_radar_130",
           "single_radar_45", "two_radars_bisector", "two_radars_offset", "unequal_pair"]


@pytest.mark.parametrize("name", BUNDLED)
def test_roadmap_has_the_bounds_boundary_and_the_sentinel_corridors(name):
    from routeplan.planning.roadmap import build_roadmap

    scn = load_scenario(f"scenarios/{name}.yaml")
    rm = build_roadmap(scn)
    xmin, ymin, xmax, ymax = scn.bounds
    tol = 1e-9 * max(xmax - xmin, ymax - ymin)
    pos = rm.positions
    along = sum(d["length"] for u, v, d in rm.graph.edges(data=True)
                if any(abs(pos[u][k] - c) <= tol and abs(pos[v][k] - c) <= tol
                       for k, c in ((0, xmin), (0, xmax), (1, ymin), (1, ymax))))
    assert along == pytest.approx(2 * (xmax - xmin + ymax - ymin), rel=1e-12)  # the whole perimeter
    lo, hi = scn.field_box
    outside = np.any((pos < lo - tol) | (pos > hi + tol), axis=1)
    assert rm.info.sentinels >= 24 and outside.sum() >= 24  # corridors around the field
    for u, v, d in rm.graph.edges(data=True):  # every weight is its exact exposure + λ length
        assert d["weight"] == pytest.approx(d["exposure"] + scn.length_price * d["length"], rel=1e-15)
        assert d["length"] == pytest.approx(float(np.hypot(*(pos[u] - pos[v]))), rel=1e-15)


# Roadmap optima of the bundled scenarios (least-weight roadmap route, exact edge costs).
# Pinned: a change of the roadmap's geometry (lost boundary edges, sentinels, links) moves
# them, by 13 % for the mutants that dropped the sentinel ring.
ROADMAP_OPTIMA = {
    "minimax_trap": 2.3795167567410416, "mixed_radar_passive": 2.0891046312191857,
    "no_fly_corridor": 3.0021707304426504, "random_field_20": 22.256953490629975,
    "single_radar_130": 0.703973931107614, "single_radar_45": 0.6715004850008939,
    "two_radars_bisector": 10.727354483874294, "two_radars_offset": 10.360702774749804,
    "unequal_pair": 5.466404594382076,
}


@pytest.mark.parametrize("name", BUNDLED)
def test_roadmap_optimum_of_each_bundled_scenario_is_pinned(name):
    res = plan(load_scenario(f"scenarios/{name}.yaml"), method="roadmap")
    assert res.objective == pytest.approx(ROADMAP_OPTIMA[name], rel=1e-9)


def test_candidates_refined_side_by_side_give_the_loop_s_plan_bit_for_bit(monkeypatch):
    """pipeline.map_candidates refines the candidates on parallel Python threads (each
    kernel call inside on one thread); the plan is the sequential loop's to the last bit,
    and inside a worker every kernel call is single-threaded."""
    import routeplan.planning.pipeline as pmod
    from routeplan.core import exposure as ex

    rng = np.random.default_rng(5)
    threats = [Threat(f"R{i}", rng.uniform(0, 8, 2), float(rng.uniform(0.5, 2))) for i in range(40)]
    from routeplan import Constraints
    scn = Scenario(threats, start=(-1, -1), goal=(9, 9), bounds=(-2, -2, 10, 10),
                   constraints=Constraints(length_price=1.0))
    workers = []
    real = pmod.map_candidates

    def spy(fn, items, scenario, far_field_tol=0.0):
        items, outer = list(items), ex.get_num_threads()

        def inside(item):
            if len(items) > 1 and outer > 1:  # side by side
                workers.append(ex.get_num_threads())
            return fn(item)
        return real(inside, items, scenario, far_field_tol)

    monkeypatch.setattr(pmod, "map_candidates", spy)
    try:
        ex.set_num_threads(2)
        side = plan(scn, keep_details=True)
        ex.set_num_threads(1)
        loop = plan(scn, keep_details=True)
    finally:
        ex.set_num_threads(None)
    np.testing.assert_array_equal(side.waypoints, loop.waypoints)
    assert side.objective == loop.objective and side.nit == loop.nit and side.nfev == loop.nfev
    for a, b in zip(side.details.candidates, loop.details.candidates):
        for ra, rb in zip(a.runs(), b.runs()):
            np.testing.assert_array_equal(ra.waypoints, rb.waypoints)
    assert workers and set(workers) == {1}  # side by side, every kernel call on one thread
    assert sum(not r.pruned for r in side.details.candidates) >= 2  # so there was something to run side by side


def test_map_candidates_keeps_the_order_and_passes_errors_on():
    import routeplan.planning.pipeline as pmod

    scn = load_scenario("scenarios/random_field_20.yaml")
    assert pmod.map_candidates(lambda x: x * x, range(7), scn) == [x * x for x in range(7)]

    def boom(x):
        if x == 3:
            raise ValueError("three")
        return x

    with pytest.raises(ValueError, match="three"):
        pmod.map_candidates(boom, range(5), scn)


def test_map_candidates_shares_the_items_between_the_caller_and_a_worker():
    """Side by side, the calling thread takes items too (it is running while a worker
    wakes), and a worker takes the others: every item once, in its place."""
    import threading
    import time

    import routeplan.planning.pipeline as pmod
    from routeplan.core import exposure as ex

    scn = load_scenario("scenarios/random_field_20.yaml")
    if not pmod.refines_side_by_side(scn, 2):
        pytest.skip("no side-by-side refinement here (needs the [fast] extra and two threads)")
    seen = []

    def work(x):
        seen.append((x, threading.get_ident()))
        time.sleep(0.01)  # lets the other thread take the next item
        return -x

    try:
        ex.set_num_threads(2)
        out = pmod.map_candidates(work, range(6), scn)
    finally:
        ex.set_num_threads(None)
    assert out == [-x for x in range(6)]
    assert sorted(x for x, _ in seen) == list(range(6))
    threads = {t for _, t in seen}
    assert threading.get_ident() in threads and len(threads) == 2


def test_no_side_by_side_where_the_compiled_stage_does_not_take_the_stages(monkeypatch):
    """The refiner's near/far split (10⁵ threats), obstacles, one thread, or the Python
    stage loop: the candidates are refined in turn."""
    import routeplan.planning.pipeline as pmod
    import routeplan.planning.refine as rmod
    from routeplan.core import exposure as ex
    from routeplan.planning import newton

    scn = load_scenario("scenarios/random_field_20.yaml")
    if not ex.compiled_kernel_available() or ex.get_num_threads() < 2:
        pytest.skip("side by side needs the [fast] extra and two cores")
    assert pmod.refines_side_by_side(scn, 2)
    assert not pmod.refines_side_by_side(scn, 1)
    from routeplan.core import farfield

    monkeypatch.setattr(farfield, "FAR_FIELD_SITES", 10)
    monkeypatch.setattr(rmod, "REFINER_SPLIT_SITES", 10)  # the refiner would split this field
    assert pmod.refines_side_by_side(scn, 2, 0.0)  # exact everywhere: it does not
    assert not pmod.refines_side_by_side(scn, 2, 1e-6)
    monkeypatch.setattr(rmod, "REFINER_SPLIT_SITES", 50_000)
    monkeypatch.setattr(newton, "COMPILED_STAGE", False)
    assert not pmod.refines_side_by_side(scn, 2)


@pytest.mark.parametrize("name", ["random_field_20", "two_radars_offset", "unequal_pair", "mixed_radar_passive",
                                  "minimax_trap"])
@pytest.mark.parametrize("margin", [0.0, 0.2, 1.0])
def test_the_screen_without_the_reported_criterion_prunes_the_same_candidates(name, margin):
    # a replan's screen (every_criterion=False) evaluates passages only where they can
    # prune, and only up to the first dominated one: the same decisions, no passages kept
    from routeplan.planning.pipeline import screen

    cands, full = _screened(name, prune=True, prune_margin=margin)
    scn = load_scenario(f"scenarios/{name}.yaml")
    short = screen(build_roadmap(scn), scn, cands, prune=True, prune_margin=margin, every_criterion=False)
    assert [r.pruned for r in short] == [r.pruned for r in full]
    assert all(r.passages == () for r in short)
    off = screen(build_roadmap(scn), scn, cands, prune=False, prune_margin=margin, every_criterion=False)
    assert not any(r.pruned for r in off)
