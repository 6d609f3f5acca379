"""Flyable paths (Chapter VII, Secs. 7.4–7.6): exact arc exposure against 40-digit
quadrature, Dubins words against a brute-force solver, minimum-time paths against brute
force over the free final heading or entry point, fillets against their definition."""

import math

import mpmath as mp
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares, minimize_scalar

from routeplan.core.arc_exposure import arc_exposure, arcs_exposure
from routeplan.core.exposure import segment_exposure
from routeplan.errors import InputError
from routeplan.flight import WORDS, FlightPath, Pose, dubins_all, dubins_shortest
from routeplan.flight.dubins import dubins_length
from routeplan.flight.fillet import fillet_margins, fillet_route, path_corners
from routeplan.flight.min_time import (
    _chapter_target_circle,
    approach_candidates,
    min_time_to_approach,
    min_time_to_point,
    min_time_to_target_circle,
)

from .conftest import menger_curvature, path_quadrature


def _arc_quadrature(center, rho, start, sweep, site, law, dps=40):
    """∫ ρ dφ / r^k along the arc, in ``dps`` digits, split at every π/8 from the site."""
    with mp.workdps(dps):
        cx, cy = (mp.mpf(float(v)) for v in center)
        sx, sy = (mp.mpf(float(v)) for v in site)
        rho = mp.mpf(float(rho))
        dist = mp.sqrt((sx - cx) ** 2 + (sy - cy) ** 2)
        phase = mp.atan2(sy - cy, sx - cx)
        lo, hi = sorted([mp.mpf(float(start)), mp.mpf(float(start)) + mp.mpf(float(sweep))])
        cuts = [lo]
        k = mp.ceil((lo - phase) / (mp.pi / 8))
        while phase + k * mp.pi / 8 < hi:
            cuts.append(phase + k * mp.pi / 8)
            k += 1
        cuts.append(hi)
        f = lambda t: rho / (dist**2 + rho**2 - 2 * dist * rho * mp.cos(t - phase)) ** (mp.mpf(law) / 2)  # noqa: E731
        return float(mp.quad(f, cuts))


def _random_arc(rng):
    return rng.normal(size=2), rng.uniform(0.2, 3.0), rng.uniform(-4, 4), rng.uniform(-7, 7)


@pytest.mark.parametrize("law", [4, 2])
def test_arc_exposure_matches_40_digit_quadrature_on_generic_arcs(law):
    rng = np.random.default_rng(11 + law)
    worst = 0.0
    for _ in range(20):  # benchmarks/flyable.py runs 100 per law
        c, rho, a0, sw = _random_arc(rng)
        site = rng.normal(size=2) * 3
        got = arc_exposure(c, rho, a0, sw, [site], 1.0, law)
        want = _arc_quadrature(c, rho, a0, sw, site, law)
        worst = max(worst, abs(got - want) / want)
    assert worst < 1e-11


@pytest.mark.parametrize("law", [4, 2])
@pytest.mark.parametrize("side", [1.0, -1.0])
def test_arc_exposure_with_the_site_almost_on_the_circle(law, side):
    """Site at (1 ± 1e-6) of the radius, on and off the arc's angular span."""
    rng = np.random.default_rng(3 if side > 0 else 4)
    worst = 0.0
    for _ in range(12):
        c, rho, a0, sw = _random_arc(rng)
        ang = rng.uniform(-4, 4)
        site = c + rho * (1 + side * 1e-6) * np.array([math.cos(ang), math.sin(ang)])
        got = arc_exposure(c, rho, a0, sw, [site], 1.0, law)
        want = _arc_quadrature(c, rho, a0, sw, site, law)
        worst = max(worst, abs(got - want) / want)
    assert worst < 1e-8


def test_arc_exposure_special_cases():
    # centre: constant range; full turns count; direction does not matter; on the arc: inf
    assert arc_exposure([0, 0], 2.0, 0.3, 1.5, [[0, 0]]) == pytest.approx(2.0 * 1.5 / 2.0**4, rel=1e-15)
    full = arc_exposure([0, 0], 1.0, 0.0, 2 * math.pi, [[3.0, 0.0]])
    assert full == pytest.approx(2 * math.pi * 10 / 8**3, rel=1e-14)  # 2πρ(D²+ρ²)/(D²−ρ²)³
    assert arc_exposure([0, 0], 1.0, 0.0, 6 * math.pi, [[3.0, 0.0]]) == pytest.approx(3 * full, rel=1e-14)
    assert arc_exposure([1, 2], 1.5, 0.4, -2.0, [[0.3, 0.1]]) == pytest.approx(
        arc_exposure([1, 2], 1.5, -1.6, 2.0, [[0.3, 0.1]]), rel=1e-14)
    assert arc_exposure([0, 0], 1.0, -0.5, 1.0, [[1.0, 0.0]]) == math.inf
    assert arc_exposure([0, 0], 1.0, 0.5, 1.0, [[1.0, 0.0]]) < math.inf


def test_arcs_exposure_vectorises_and_applies_powers_and_laws():
    rng = np.random.default_rng(5)
    centers = rng.normal(size=(4, 2))
    starts, sweeps = rng.uniform(-3, 3, 4), rng.uniform(-3, 3, 4)
    sites = rng.normal(size=(3, 2)) * 4
    powers, laws = np.array([1.0, 2.5, 0.3]), np.array([4, 2, 4])
    mat = arcs_exposure(centers, 0.7, starts, sweeps, sites, powers, laws, per_site=True)
    for i in range(4):
        for j in range(3):
            one = arc_exposure(centers[i], 0.7, starts[i], sweeps[i], [sites[j]], 1.0, laws[j])
            assert mat[i, j] == pytest.approx(powers[j] * one, rel=1e-14)


def test_a_tiny_arc_tends_to_its_chord():
    site = [[0.3, 2.0]]
    rho, sweep = 1000.0, 1e-4  # a chord of length 0.1 on a big circle
    c = np.array([0.0, -rho])
    arc = arc_exposure(c, rho, math.pi / 2, sweep, site)
    a = c + rho * np.array([0.0, 1.0])
    b = c + rho * np.array([math.cos(math.pi / 2 + sweep), math.sin(math.pi / 2 + sweep)])
    chord = segment_exposure(a, b, site)[0]
    assert arc == pytest.approx(chord, rel=1e-5)


# ------------------------------------------------------------------ paths

def _simulate(path, step=1e-3):
    """Integrate x' = cos h, y' = sin h, h' = ±1/ρ leg by leg (an ODE, not the geometry)."""
    state = np.array([path.start.x, path.start.y, path.start.heading])
    for leg in path.legs:
        if leg.length == 0:
            continue
        turn = 0.0 if leg.kind == "S" else (1.0 if leg.kind == "L" else -1.0) / leg.radius
        sol = solve_ivp(lambda s, z: [math.cos(z[2]), math.sin(z[2]), turn], (0, leg.length), state,
                        rtol=1e-12, atol=1e-12, max_step=max(step, leg.length / 50))
        state = sol.y[:, -1]
    return state


def test_flight_path_geometry_matches_an_ode_simulation():
    path = FlightPath(Pose(0.3, -0.2, 0.7), 0.8, [("L", 1.1), ("S", 2.0), ("R", 3.0), ("L", 0.5, 2.0)])
    end = path.end_pose()
    sim = _simulate(path)
    assert np.allclose(sim[:2], [end.x, end.y], atol=1e-9)
    assert math.remainder(sim[2] - end.heading, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    assert path.word == "LSRL" and path.length == pytest.approx(6.6, abs=1e-15)
    pts, heads = path.sample(0.05, headings=True)
    assert np.max(np.hypot(*np.diff(pts, axis=0).T)) <= 0.05 + 1e-12
    assert np.allclose(pts[-1], [end.x, end.y], atol=1e-12)


def test_flight_path_exposure_is_a_quadrature_of_the_sampled_path():
    path = FlightPath(Pose(-2.0, 0.5, 0.2), 0.6, [("R", 0.9), ("S", 1.5), ("L", 2.2)])
    sites, powers, laws = np.array([[0.0, 0.0], [1.0, 1.5]]), np.array([1.0, 0.5]), np.array([4, 2])
    total = path.exposure((sites, powers, laws))
    assert total == pytest.approx(path_quadrature(path, sites, powers, laws, 1e-3), rel=1e-8)
    assert path.exposure((sites, powers, laws), per_leg=True).sum() == pytest.approx(total, rel=1e-15)


def _brute_dubins(start, goal, radius, rng, tries=10):
    """Least length over every word, each solved by least squares from random lengths."""
    def end_of(word, lengths):
        x, y, h = start.x, start.y, start.heading
        for kind, ln in zip(word, lengths):
            if kind == "S":
                x, y = x + ln * math.cos(h), y + ln * math.sin(h)
            else:
                k = 1.0 if kind == "L" else -1.0
                dh = k * ln / radius
                x += k * radius * (math.sin(h + dh) - math.sin(h))
                y -= k * radius * (math.cos(h + dh) - math.cos(h))
                h += dh
        return x, y, h

    best = math.inf
    for word in WORDS:
        def residual(x):
            ex, ey, eh = end_of(word, np.abs(x))
            return [ex - goal.x, ey - goal.y, radius * math.sin(eh - goal.heading),
                    radius * (math.cos(eh - goal.heading) - 1)]
        for _ in range(tries):
            r = least_squares(residual, rng.uniform(0, 2 * math.pi * radius, 3), xtol=1e-15, ftol=1e-15, gtol=1e-15)
            if np.max(np.abs(r.fun)) < 1e-10:
                best = min(best, float(np.abs(r.x).sum()))
    return best


def test_dubins_shortest_matches_a_brute_force_solver():
    rng = np.random.default_rng(8)
    for _ in range(10):
        start = Pose(*rng.normal(size=2) * 3, rng.uniform(-4, 4))
        goal = Pose(*rng.normal(size=2) * 3, rng.uniform(-4, 4))
        radius = rng.uniform(0.3, 2.0)
        best = dubins_shortest(start, goal, radius)
        brute = _brute_dubins(start, goal, radius, rng, tries=14)
        assert best.length <= brute + 1e-9
        assert best.length == pytest.approx(brute, abs=1e-9)
        sim = _simulate(best)
        assert np.allclose(sim[:2], [goal.x, goal.y], atol=1e-8)


def test_every_dubins_word_ends_at_the_goal_pose():
    rng = np.random.default_rng(9)
    for _ in range(30):
        start, goal = Pose(0, 0, rng.uniform(-4, 4)), Pose(*rng.normal(size=2), rng.uniform(-4, 4))
        paths = dubins_all(start, goal, 0.5)
        assert {"LSL", "RSR"} <= set(paths)
        for word, p in paths.items():
            e = p.end_pose()
            assert p.word == word
            assert math.hypot(e.x - goal.x, e.y - goal.y) < 1e-9
            assert abs(math.remainder(e.heading - goal.heading, 2 * math.pi)) < 1e-9


def _brute_to_point(start, target, radius):
    heads = np.linspace(-math.pi, math.pi, 721)
    f = [dubins_length(start, Pose(*target, h), radius) for h in heads]
    i = int(np.argmin(f))
    step = heads[1] - heads[0]
    r = minimize_scalar(lambda h: dubins_length(start, Pose(*target, h), radius),
                        bounds=(heads[i] - step, heads[i] + step), method="bounded", options={"xatol": 1e-13})
    return min(float(r.fun), min(f))


def test_min_time_to_point_agrees_with_brute_force_over_the_final_heading():
    rng = np.random.default_rng(10)
    cases = set()
    for _ in range(20):
        start = Pose(0.0, 0.0, rng.uniform(-3, 3))
        target = rng.normal(size=2) * rng.choice([0.7, 3.0])
        radius = rng.uniform(0.5, 2.0)
        path = min_time_to_point(start, target, radius)
        end = path.end_pose()
        assert math.hypot(end.x - target[0], end.y - target[1]) < 1e-12
        brute = _brute_to_point(start, target, radius)
        assert path.length <= brute + 1e-12
        assert path.length == pytest.approx(brute, abs=1e-9)
        cases.add(path.case)
    assert cases == {"turn-and-dash", "swerve"}


def test_swerve_reproduces_eq_7_11_and_corrects_the_right_turn_of_thm_7_4_1():
    """Seed frame: left circle centred at the origin, vehicle at (R, 0) heading +y."""
    radius = 1.0
    for d, phi in [(2.2, 0.2), (1.6, 0.45), (2.8, 0.05)]:
        target = d * np.array([math.cos(phi), math.sin(phi)])
        path = min_time_to_point(Pose(radius, 0.0, math.pi / 2), target, radius)
        assert path.case == "swerve" and path.word == "LR"
        alpha = math.acos((5 - d * d) / 4)
        beta = math.acos((3 / d + d) / 4)
        assert path.length == pytest.approx(radius * (2 * math.pi + phi + beta - alpha), abs=1e-12)  # (7.11)
        left, right = path.segments[0][1], path.segments[1][1]
        assert left == pytest.approx(phi + beta, abs=1e-12)
        assert right == pytest.approx(2 * math.pi - alpha, abs=1e-12)  # not 2π − β as printed
        assert abs(right - (2 * math.pi - beta)) > 1e-3


def test_turn_and_dash_length_is_eq_7_12_with_its_sign_corrected():
    d, phi = 2.2, 0.2  # inside the right circle: the hard left turn and dash, Eq. (7.12)
    target = d * np.array([math.cos(phi), math.sin(phi)])
    start = Pose(1.0, 0.0, math.pi / 2)
    from routeplan.flight.min_time import _turn_and_dash
    segs = _turn_and_dash(start, 1.0, 1.0, target)
    length = sum(x for _, x in segs)
    assert length == pytest.approx(2 * math.pi + phi - math.acos(1 / d) + math.sqrt(d * d - 1), abs=1e-12)
    # Prop. 7.4.3: the swerve is shorter there
    assert min_time_to_point(start, target, 1.0).length < length


def _brute_target_circle(start, target, radius, nu, n=2880):
    omegas = np.linspace(-math.pi, math.pi, n, endpoint=False)

    def f(w):
        goal = Pose(target[0] + nu * math.cos(w), target[1] + nu * math.sin(w), w + math.pi)
        return dubins_length(start, goal, radius)
    vals = [f(w) for w in omegas]
    i = int(np.argmin(vals))
    r = minimize_scalar(f, bounds=(omegas[i] - 0.01, omegas[i] + 0.01), method="bounded", options={"xatol": 1e-14})
    return min(float(r.fun), min(vals))


def _enters_orthogonally(path, target, nu):
    e = path.end_pose()
    assert math.hypot(e.x - target[0], e.y - target[1]) == pytest.approx(nu, abs=1e-12)
    bearing = math.atan2(target[1] - e.y, target[0] - e.x)
    assert abs(math.remainder(bearing - e.heading, 2 * math.pi)) < 1e-12


def test_chapter_target_circle_construction_is_optimal_outside_the_target_circle():
    """Prop. 7.5.1 and Thm 7.5.1 against brute force over the entry point: nothing
    shorter exists (one-sided to 1e-12), and the value agrees to the search's resolution
    (where a word stops existing the Dubins length grows like a square root, so an
    angle search only approaches such a minimum to ~1e-7); the path's own end pose
    re-solved by Dubins gives the same length to 1e-12."""
    rng = np.random.default_rng(12)
    seen = set()
    for _ in range(16):
        start = Pose(0.0, 0.0, rng.uniform(-3, 3))
        nu = rng.uniform(0.3, 2.5)
        target = rng.normal(size=2) * rng.choice([1.0, 3.0])
        if math.hypot(*target) < nu * 1.01:
            continue
        path = min_time_to_target_circle(start, target, 1.0, nu, method="chapter")
        _enters_orthogonally(path, target, nu)
        brute = _brute_target_circle(start, target, 1.0, nu)
        assert path.length <= brute + 1e-12
        assert path.length == pytest.approx(brute, abs=1e-6)
        assert dubins_shortest(start, path.end_pose(), 1.0).length == pytest.approx(path.length, abs=1e-12)
        assert min_time_to_target_circle(start, target, 1.0, nu, method="exact").length == pytest.approx(
            path.length, abs=1e-9)
        seen.add(path.case.split(" ")[0])
    assert seen == {"turn-and-dash", "swerve"}


def test_thm_7_5_1_fails_when_the_vehicle_starts_inside_the_target_circle():
    rng = np.random.default_rng(13)
    longer = 0
    for _ in range(12):
        start = Pose(0.0, 0.0, rng.uniform(-3, 3))
        nu = rng.uniform(1.0, 3.0)
        target = rng.normal(size=2) * 0.5
        if math.hypot(*target) >= nu:
            continue
        exact = min_time_to_target_circle(start, target, 1.0, nu)  # auto → exact
        _enters_orthogonally(exact, target, nu)
        brute = _brute_target_circle(start, target, 1.0, nu)
        assert exact.length <= brute + 1e-12 and exact.length == pytest.approx(brute, abs=1e-6)
        try:
            chapter = _chapter_target_circle(start, np.asarray(target), 1.0, nu)
            end = chapter.end_pose()
            valid = abs(math.hypot(end.x - target[0], end.y - target[1]) - nu) < 1e-9
            longer += (not valid) or chapter.length > exact.length + 1e-6
        except InputError:
            longer += 1
        with pytest.raises(InputError, match="inside the target circle"):
            min_time_to_target_circle(start, target, 1.0, nu, method="chapter")
    assert longer >= 3


def test_approach_candidates_rank_every_word_and_heading():
    start, target = Pose(0.0, 0.0, 0.0), np.array([5.0, 2.0])
    heads = [0.3, 0.3 + math.pi / 2, 0.3 + math.pi, 0.3 - math.pi / 2]
    cands = approach_candidates(start, target, 1.0, 0.8, heads)
    assert [c.cost for c in cands] == sorted(c.cost for c in cands)
    best = min_time_to_approach(start, target, 1.0, 0.8, heads)
    assert best.length == pytest.approx(cands[0].cost, abs=1e-15)
    for c in cands:
        e = c.path.end_pose()
        assert e.heading == pytest.approx(c.heading, abs=1e-9) or \
            abs(math.remainder(e.heading - c.heading, 2 * math.pi)) < 1e-9
        assert math.hypot(e.x - target[0], e.y - target[1]) == pytest.approx(0.8, abs=1e-9)
    brute = min(dubins_shortest(start, Pose(*(target - 0.8 * np.array([math.cos(h), math.sin(h)])), h), 1.0).length
                for h in heads)
    assert best.length == pytest.approx(brute, abs=1e-12)
    # exposure-aware arrival: a radar beside the shortest arrival changes the ranking
    threats = (np.array([[3.5, 0.2]]), np.array([1.0]), np.array([4]))
    aware = approach_candidates(start, target, 1.0, 0.8, heads, threats=threats, price=0.01)
    assert aware[0].cost == pytest.approx(aware[0].exposure + 0.01 * aware[0].path.length, rel=1e-15)
    assert aware[0].cost <= min(c.path.exposure(threats) + 0.01 * c.path.length for c in cands) + 1e-15


def test_fillet_route_cuts_each_corner_with_a_tangent_arc():
    w = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [8.0, 5.0]])
    path = fillet_route(w, 0.8)
    assert path.word == "SLSRS"
    e = path.end_pose()
    assert np.allclose([e.x, e.y], w[-1], atol=1e-12)
    assert e.heading == pytest.approx(math.atan2(2.0, 4.0), abs=1e-12)
    t1 = 0.8 * math.tan(math.pi / 4)
    assert path.segments[0][1] == pytest.approx(4.0 - t1, abs=1e-12)
    curvature = menger_curvature(path.sample(0.01))
    assert curvature.max() <= 1 / 0.8 + 1e-9
    assert curvature.max() == pytest.approx(1 / 0.8, rel=1e-9)
    assert fillet_margins(w, 0.8).min() > 0


def test_fillet_route_names_the_segment_that_does_not_fit():
    with pytest.raises(InputError, match=r"segment 1 \(waypoint 1 → 2\)"):
        fillet_route([[0, 0], [1, 0], [1, 0.5], [0, 0.5]], 1.0)
    with pytest.raises(InputError, match="reverses"):
        fillet_route([[0, 0], [1, 0], [0, 0]], 0.1)
    with pytest.raises(InputError, match="zero length"):
        fillet_route([[0, 0], [1, 0], [1, 0], [2, 1]], 0.1)
    with pytest.raises(InputError, match="below the turn radius"):
        fillet_route([[0, 0], [1, 0], [2, 1]], 0.1, radii=[0.05])


def test_path_corners_round_trip_through_the_fillet():
    rng = np.random.default_rng(14)
    for _ in range(20):
        p = dubins_shortest(Pose(*rng.normal(size=2) * 3, rng.uniform(-4, 4)),
                            Pose(*rng.normal(size=2) * 3, rng.uniform(-4, 4)), 1.0)
        back = fillet_route(path_corners(p), 1.0)
        assert back.length == pytest.approx(p.length, abs=1e-12)
        e1, e2 = back.end_pose(), p.end_pose()
        assert math.hypot(e1.x - e2.x, e1.y - e2.y) < 1e-12


@pytest.mark.parametrize("bad", [
    lambda: Pose(0, float("nan"), 0),
    lambda: FlightPath(Pose(0, 0, 0), 0.0, [("S", 1.0)]),
    lambda: FlightPath(Pose(0, 0, 0), 1.0, [("X", 1.0)]),
    lambda: FlightPath(Pose(0, 0, 0), 1.0, [("L", -1.0)]),
    lambda: FlightPath(Pose(0, 0, 0), 1.0, [("L", 1.0, 0.5)]),
    lambda: dubins_shortest((0, 0, 0), (1, 1, 0), -1.0),
    lambda: min_time_to_target_circle((0, 0, 0), (3, 0), 1.0, 0.5, method="fastest"),
    lambda: min_time_to_point((0, 0, 0), (1, 2, 3), 1.0),
    lambda: arc_exposure([0, 0], 0.0, 0, 1, [[1, 1]]),
])
def test_bad_flight_arguments_are_input_errors(bad):
    with pytest.raises(InputError):
        bad()
