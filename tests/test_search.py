"""Roadmap searches (planning/search.py): the compiled least-weight route against scipy's Dijkstra."""

from __future__ import annotations

import numpy as np
import pytest

from routeplan import Constraints, NoRouteError, Scenario, Threat
from routeplan.planning import search
from routeplan.planning.roadmap import Roadmap, RoadmapEdges, build_roadmap
from routeplan.planning.topology import topology_signature


def _compiled():
    from routeplan.core.exposure import compiled_kernel_available

    if not compiled_kernel_available():
        pytest.skip("the compiled search needs the [fast] extra (numba)")
    return search._compiled_route()


def _scipy_route(rm, weights):
    """scipy's least-weight route and its edge rows, as the search took them before."""
    saved = search._route_fn
    search._route_fn = False
    try:
        nodes, _ = search._arrays(rm).route(weights, rm.start, rm.goal)
    finally:
        search._route_fn = saved
    return nodes, rm.edges.ids(nodes)


def _field(n, seed):
    rng = np.random.default_rng(seed)
    side = np.sqrt(n / 0.3125)
    threats = [Threat(f"R{i}", rng.uniform(0, side, 2), float(rng.uniform(0.5, 2))) for i in range(n)]
    return Scenario(threats, start=(-1, -1), goal=(side + 1, side + 1), bounds=(-2, -2, side + 2, side + 2),
                    constraints=Constraints(length_price=float(rng.choice([0.0, 0.3, 1.0]))))


@pytest.mark.parametrize("n, seed", [(10, 0), (30, 1), (100, 2), (300, 3)])
def test_the_compiled_route_is_scipys_on_random_weights(n, seed):
    """The same nodes and edge rows as scipy's Dijkstra, and the least weight: on a
    roadmap's own weights and on 30 random re-weightings (the penalised searches of
    distinct_routes), where the least-weight route is unique."""
    fn = _compiled()
    rm = build_roadmap(_field(n, seed))
    arr = search._arrays(rm)
    rng = np.random.default_rng(seed)
    for k in range(31):
        w = arr.weight * (rng.uniform(1.0, 3.0, len(arr.weight)) if k else 1.0)
        nodes, rows = fn(arr.indptr, arr.cols, arr.eid, np.ascontiguousarray(w), rm.start, rm.goal)
        want_nodes, want_rows = _scipy_route(rm, w)
        assert nodes.tolist() == want_nodes and rows.tolist() == want_rows
        assert rm.edges.ids(nodes.tolist()) == rows.tolist()


def test_an_unreachable_goal_is_no_route_either_way():
    """Two components: the compiled search returns nothing, and the route raises
    NoRouteError, with or without it."""
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 0.0], [6.0, 0.0]])
    uv = np.array([[0, 1], [2, 3]], dtype=np.int64)
    ones = np.ones(2)
    rm = Roadmap(pos, 0, 3, 1.0, RoadmapEdges(uv, ones, ones, np.zeros(2), np.full((2, 2), -1, np.int64)))
    fn = _compiled()
    arr = search._arrays(rm)
    nodes, rows = fn(arr.indptr, arr.cols, arr.eid, np.ascontiguousarray(arr.weight), 0, 3)
    assert len(nodes) == 0 and len(rows) == 0
    with pytest.raises(NoRouteError):
        search.shortest_route(rm)
    saved = search._route_fn
    search._route_fn = False
    try:
        with pytest.raises(NoRouteError):
            search.shortest_route(rm)
    finally:
        search._route_fn = saved


def test_start_at_the_goal_is_a_route_of_one_node():
    pos = np.array([[0.0, 0.0], [1.0, 0.0]])
    rm = Roadmap(pos, 0, 0, 1.0, RoadmapEdges(np.array([[0, 1]], dtype=np.int64), np.ones(1), np.ones(1),
                                               np.zeros(1), np.full((1, 2), -1, np.int64)))
    assert search.shortest_route(rm) == [0]


@pytest.mark.parametrize("n, seed", [(3, 4), (10, 0), (30, 1), (100, 2), (300, 3)])
def test_the_compiled_searches_give_the_loops_candidates(n, seed, monkeypatch):
    """distinct_routes in one compiled call (penalised_routes) returns the candidates of
    its Python loop of single searches: the same routes, edge rows, signatures (and
    each the topology_signature of its waypoints) and objectives, for several k, a
    search cap, and tighter searches (extra_price)."""
    _compiled()
    scn = _field(n, seed)
    rm = build_roadmap(scn)
    sites = scn.threat_arrays()[0]
    for kw in (dict(k=8), dict(k=1), dict(k=3, max_searches=4), dict(k=8, extra_price=0.7, max_searches=16),
               dict(k=20, penalty=1.3)):
        monkeypatch.setattr(search, "COMPILED_SEARCHES", True)
        got = search.distinct_routes(rm, sites, **kw)
        monkeypatch.setattr(search, "COMPILED_SEARCHES", False)
        want = search.distinct_routes(rm, sites, **kw)
        assert [c.nodes for c in got] == [c.nodes for c in want]
        assert [c.rows for c in got] == [c.rows for c in want]
        assert [c.signature for c in got] == [c.signature for c in want]
        assert [c.objective for c in got] == [c.objective for c in want]
        assert all(c.signature == topology_signature(c.waypoints, sites) for c in got)
        assert all(rm.edges.ids(c.nodes) == c.rows for c in got)
        assert len({c.signature for c in got}) == len(got) <= kw["k"]


def test_the_compiled_searches_report_no_route():
    """A roadmap whose goal cannot be reached: NoRouteError from the compiled searches."""
    _compiled()
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 0.0], [6.0, 0.0]])
    uv = np.array([[0, 1], [2, 3]], dtype=np.int64)
    ones = np.ones(2)
    rm = Roadmap(pos, 0, 3, 1.0, RoadmapEdges(uv, ones, ones, np.zeros(2), np.full((2, 2), -1, np.int64)))
    with pytest.raises(NoRouteError):
        search.distinct_routes(rm, np.zeros((0, 2)), k=3)
    start_at_goal = Roadmap(pos, 0, 0, 1.0, rm.edges)
    (only,) = search.distinct_routes(start_at_goal, np.array([[0.5, 0.5]]), k=3)
    assert only.nodes == [0] and only.signature == () and only.objective == 0.0
