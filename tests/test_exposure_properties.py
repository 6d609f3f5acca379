"""Invariances of the exact exposure (hypothesis): rigid motions, scaling, power, reversal."""

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from routeplan.core.exposure import route_exposure

coord = st.floats(-10, 10, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord)


def _threats(sites, powers, laws):
    return np.array(sites, float), np.array(powers, float), np.array(laws)


def _clear(route, sites, margin=0.2):
    """Every site at least ``margin`` from the route (rounding of moved inputs stays tame)."""
    from shapely.geometry import LineString, Point

    line = LineString(route)
    return all(line.distance(Point(s)) > margin for s in sites)


def _no_tiny_segments(route, shortest=1e-6):
    """Every segment longer than ``shortest``: a rigid motion rounds each moved point by
    ~1e-15 of its coordinates, which rewrites a segment of 1e-17 completely."""
    r = np.asarray(route, float)
    return bool(np.all(np.hypot(*np.diff(r, axis=0).T) > shortest))


routes = st.lists(point, min_size=2, max_size=6)
site_sets = st.lists(st.tuples(point, st.floats(0.1, 5), st.sampled_from([2, 4])), min_size=1, max_size=5)
settings.register_profile("routeplan", max_examples=60, deadline=None)
settings.load_profile("routeplan")


@given(routes, site_sets, st.floats(0, 2 * np.pi), point)
def test_rigid_motion_invariance(route, sites, angle, shift):
    pts = [s[0] for s in sites]
    assume(_clear(route, pts) and len(set(route)) == len(route) and _no_tiny_segments(route))
    th = _threats(pts, [s[1] for s in sites], [s[2] for s in sites])
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    moved = lambda x: np.asarray(x, float) @ rot.T + np.asarray(shift)  # noqa: E731
    base = route_exposure(route, th)
    got = route_exposure(moved(route), (moved(th[0]), th[1], th[2]))
    assert np.isclose(got, base, rtol=1e-9, atol=0)


@given(routes, site_sets, st.floats(0.1, 10))
def test_scaling_law(route, sites, scale):
    pts = [s[0] for s in sites]
    assume(_clear(route, pts) and len(set(route)) == len(route))
    for law, power in ((4, -3), (2, -1)):
        th = _threats(pts, [1.0] * len(pts), [law] * len(pts))
        base = route_exposure(route, th)
        got = route_exposure(np.asarray(route) * scale, (th[0] * scale, th[1], th[2]))
        assert np.isclose(got, base * scale**power, rtol=1e-10, atol=0)


@given(routes, site_sets, st.floats(0.01, 100))
def test_linear_in_power_and_reversal_symmetric(route, sites, factor):
    pts = [s[0] for s in sites]
    assume(_clear(route, pts, 1e-3) and len(set(route)) == len(route))
    th = _threats(pts, [s[1] for s in sites], [s[2] for s in sites])
    base = route_exposure(route, th)
    assert np.isclose(route_exposure(route, (th[0], th[1] * factor, th[2])), base * factor, rtol=1e-12, atol=0)
    assert np.isclose(route_exposure(route[::-1], th), base, rtol=1e-12, atol=0)
    per = route_exposure(route, th, per_threat=True)
    assert np.isclose(per.sum(), base, rtol=1e-12, atol=0)
