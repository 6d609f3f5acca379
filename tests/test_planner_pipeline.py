"""Roadmap, search and refiner building blocks."""

import math

import networkx as nx
import numpy as np
import pytest

from routeplan import Scenario, Threat, load_scenario
from routeplan.core.analytic import single_radar
from routeplan.core.exposure import route_exposure, segment_exposure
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
        exact = segment_exposure(pos[uv[:, 0]], pos[uv[:, 1]], *scn.threat_arrays())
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
