r"""Minimum-time paths with a turn radius (seed Secs. 7.4–7.6).

At constant speed minimum time is minimum length. Three problems:

* to a point, free final heading (Prop. 7.4.1, Thm 7.4.1): a turn and a dash (CS) when
  the point is outside the turn circle on its side, a swerve (CC) when inside;
* to a *target circle* of radius ν about the target, entered orthogonally (heading at
  the target) from outside (Sec. 7.5): the chapter's construction (turn and dash outside
  the critical circle of radius :math:`\nu' = \sqrt{\nu^2 + R^2}`, a swerve inside it),
  or the exact minimum over the entry point of the Dubins distance to the entry pose.
  Thm 7.5.1 does not hold when the vehicle starts inside the target circle; ``auto``
  then uses the exact method;
* to the target circle along one of given approach headings (Sec. 7.6): every Dubins
  word to every entry pose, ranked by length (or by exposure + λ·length).

The seed's formulas for these cases contain errors (``docs/errata.md``); the
constructions here are geometric and checked against brute force in the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from ..errors import InputError
from .dubins import dubins_all, dubins_length, dubins_shortest, turn_angle, turn_center
from .path import FlightPath, Pose

__all__ = [
    "min_time_to_point",
    "min_time_to_target_circle",
    "min_time_to_approach",
    "approach_candidates",
    "ApproachCandidate",
    "TARGET_CIRCLE_METHODS",
]

TARGET_CIRCLE_METHODS = ("auto", "chapter", "exact")


def _positive(name, v):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
            or not math.isfinite(v) or v <= 0:
        raise InputError(f"{name} must be a finite number > 0, got {v!r}")
    return float(v)


def _point(name, p):
    arr = np.asarray(p, dtype=float).reshape(-1)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be [x, y] of finite numbers, got {p!r}")
    return arr


def _tangent_heading(center, side, radius, point):
    """Heading of the line from the turn circle (``side``) to an outside ``point``, and its
    length: the vehicle leaves the circle along that heading and flies straight."""
    v = point - center
    q = math.hypot(*v)
    straight = math.sqrt(max(q * q - radius * radius, 0.0))
    return math.atan2(v[1], v[0]) + side * math.atan2(radius, straight), straight


def _side_of(start, point):
    """+1 when ``point`` is on the left of the heading (or straight ahead), −1 on the right."""
    u = start.direction
    v = point - start.position
    return 1.0 if u[0] * v[1] - u[1] * v[0] >= 0 else -1.0


def _circle_intersections(c1, r1, c2, r2):
    v = c2 - c1
    d = math.hypot(*v)
    if d == 0 or d > r1 + r2 or d < abs(r1 - r2):
        return []
    a = (r1 * r1 - r2 * r2 + d * d) / (2 * d)
    h = math.sqrt(max(r1 * r1 - a * a, 0.0))
    base = c1 + a * v / d
    n = np.array([-v[1], v[0]]) / d
    return [base + h * n, base - h * n]


def _swerve(start, radius, first_side, point, reach):
    """Swerves: a turn on ``first_side`` then a turn the other way, on a circle whose
    tangent reaches ``point`` after a straight of ``reach`` (0: the circle passes through
    ``point``). Returns the segment lists of the candidates."""
    s = first_side
    c1 = turn_center(start, s, radius)
    out = []
    for c2 in _circle_intersections(c1, 2 * radius, point, math.hypot(radius, reach)):
        t = 0.5 * (c1 + c2)
        n = (c1 - t) / (s * radius)
        h1 = math.atan2(-n[0], n[1])
        if reach == 0:  # the point is on the second circle: its heading there, not a tangent
            m = (c2 - point) / (-s * radius)
            h2 = math.atan2(-m[0], m[1])
        else:
            h2, _ = _tangent_heading(c2, -s, radius, point)
        out.append([("L" if s > 0 else "R", radius * turn_angle(start.heading, h1, s)),
                    ("R" if s > 0 else "L", radius * turn_angle(h1, h2, -s))])
    return out


def _turn_and_dash(start, radius, side, point, stop_short=0.0):
    c = turn_center(start, side, radius)
    if math.hypot(*(point - c)) < radius:
        return None
    h, straight = _tangent_heading(c, side, radius, point)
    return [("L" if side > 0 else "R", radius * turn_angle(start.heading, h, side)),
            ("S", max(straight - stop_short, 0.0))]


def min_time_to_point(start, target, radius):
    """The shortest path from a pose to a point, final heading free (Sec. 7.4.1).

    Parameters
    ----------
    start : Pose or (x, y, heading)
    target : array_like, shape (2,)
    radius : float
        Minimum turn radius (> 0).

    Returns
    -------
    FlightPath
        ``case`` is ``"turn-and-dash"`` (CS, Prop. 7.4.1) or ``"swerve"`` (CC,
        Thm 7.4.1: the target inside the turn circle on its side).
    """
    start, p, radius = Pose.of(start), _point("target", target), _positive("turn radius", radius)
    cands = []
    for side in (1.0, -1.0):
        segs = _turn_and_dash(start, radius, side, p)
        if segs is not None:
            cands.append(("turn-and-dash", segs))
        cands += [("swerve", segs) for segs in _swerve(start, radius, side, p, 0.0)]
    case, segs = min(cands, key=lambda c: sum(x for _, x in c[1]))
    return FlightPath(start, radius, segs, case=case)


def _entry_pose(target, nu, omega):
    """Pose on the target circle at polar angle ``omega``, heading at the target."""
    return Pose(target[0] + nu * math.cos(omega), target[1] + nu * math.sin(omega), omega + math.pi)


def _enters_orthogonally(path, target, nu, tol=1e-9):
    end = path.end_pose()
    to_target = math.atan2(target[1] - end.y, target[0] - end.x)
    return (abs(math.hypot(end.x - target[0], end.y - target[1]) - nu) <= tol * max(nu, 1.0)
            and abs(math.remainder(to_target - end.heading, 2 * math.pi)) <= tol)


def _closed_form_entries(start, target, radius, nu):
    """The turn-and-dash and swerve paths that end on the target circle heading at the
    target, for both turn directions: (case, FlightPath) pairs, each checked."""
    out = []
    for side in (1.0, -1.0):
        segs = _turn_and_dash(start, radius, side, target)
        if segs is not None and segs[1][1] >= nu:
            out.append(("turn-and-dash", [segs[0], ("S", segs[1][1] - nu)]))
        out += [("swerve", segs) for segs in _swerve(start, radius, side, target, nu)]
    paths = [(case, FlightPath(start, radius, segs, case=case)) for case, segs in out]
    return [(case, path) for case, path in paths if _enters_orthogonally(path, target, nu)]


def _exact_target_circle(start, target, radius, nu, grid):
    """Minimum over the entry angle of the Dubins length to the entry pose: a grid of
    ``grid`` angles refined by a bounded Brent search around the best local minima, and
    the closed-form turn-and-dash and swerve entries. Those are the minima where a word
    stops existing (the inner tangent's length grows like a square root there), which a
    search over the angle can only approach to ~1e-8."""
    omegas = np.linspace(-math.pi, math.pi, grid, endpoint=False)
    f = np.array([dubins_length(start, _entry_pose(target, nu, w), radius) for w in omegas])
    step = omegas[1] - omegas[0]
    local = [i for i in range(grid) if f[i] <= f[i - 1] and f[i] <= f[(i + 1) % grid]]
    best_w, best_f = omegas[int(np.argmin(f))], float(f.min())
    for i in sorted(local, key=lambda i: f[i])[:6]:
        res = minimize_scalar(lambda w: dubins_length(start, _entry_pose(target, nu, w), radius),
                              bounds=(omegas[i] - step, omegas[i] + step), method="bounded",
                              options={"xatol": 1e-13})
        if res.fun < best_f:
            best_w, best_f = float(res.x), float(res.fun)
    path = dubins_shortest(start, _entry_pose(target, nu, best_w), radius)
    best = FlightPath(start, radius, path.segments, case=f"exact ({path.word})")
    for case, cand in _closed_form_entries(start, target, radius, nu):
        if cand.length < best.length:
            best = FlightPath(start, radius, cand.segments, case=f"exact ({case})")
    return best


def _chapter_target_circle(start, target, radius, nu):
    """Prop. 7.5.1 (turn and dash outside the critical circle) and Thm 7.5.1 (swerve)."""
    side = _side_of(start, target)
    c = turn_center(start, side, radius)
    critical = math.hypot(nu, radius)
    if math.hypot(*(target - c)) >= critical:
        segs = _turn_and_dash(start, radius, side, target, stop_short=nu)
        return FlightPath(start, radius, segs, case="turn-and-dash (Prop. 7.5.1)")
    cands = _swerve(start, radius, -side, target, nu)
    if not cands:
        raise InputError("the chapter's swerve construction has no solution here; use method='exact'")
    segs = min(cands, key=lambda s: sum(x for _, x in s))
    return FlightPath(start, radius, segs, case="swerve (Thm 7.5.1)")


def min_time_to_target_circle(start, target, radius, nu, method="auto", grid=2048):
    """The shortest path that enters the target circle orthogonally (Sec. 7.5).

    Parameters
    ----------
    start : Pose or (x, y, heading)
    target : array_like, shape (2,)
        Target position :math:`P_f`.
    radius : float
        Minimum turn radius R (> 0).
    nu : float
        Target circle radius ν = d + r (sensor offset plus footprint radius, > 0).
    method : {"auto", "chapter", "exact"}
        ``chapter``: Prop. 7.5.1 / Thm 7.5.1 (refused when the vehicle starts inside
        the target circle, where the theorem does not hold). ``exact``: minimum over the
        entry point of the Dubins distance to the entry pose (a grid of ``grid`` entry
        angles refined by Brent's method). ``auto``: ``chapter`` when its hypotheses
        hold, else ``exact``.
    grid : int
        Entry angles of the exact method's first pass.

    Returns
    -------
    FlightPath
        Ends on the target circle, heading at the target.
    """
    start, p = Pose.of(start), _point("target", target)
    radius, nu = _positive("turn radius", radius), _positive("nu", nu)
    if method not in TARGET_CIRCLE_METHODS:
        raise InputError(f"method must be one of {TARGET_CIRCLE_METHODS}, got {method!r}")
    inside = math.hypot(*(start.position - p)) < nu
    if method == "chapter" and inside:
        raise InputError("Thm 7.5.1 does not hold when the vehicle starts inside the target circle; "
                         "use method='exact'")
    if method == "exact" or inside:
        return _exact_target_circle(start, p, radius, nu, int(grid))
    return _chapter_target_circle(start, p, radius, nu)


@dataclass(frozen=True)
class ApproachCandidate:
    """One candidate of Sec. 7.6: a Dubins word to the entry pose of one heading."""

    heading: float
    path: FlightPath
    exposure: float
    cost: float


def approach_candidates(start, target, radius, nu, headings, threats=None, price=0.0):
    """Every CSC / CCC path that enters the target circle along one of ``headings``.

    Parameters
    ----------
    start : Pose or (x, y, heading)
    target : array_like, shape (2,)
    radius, nu : float
    headings : sequence of float
        Approach headings (e.g. :func:`routeplan.atr.approach_headings`).
    threats : Scenario, sequence of Threat, (sites, powers, laws) or None
        When given, candidates are ranked by exact exposure + ``price`` · length (an
        exposure-aware arrival); otherwise by length (minimum time).
    price : float
        λ ≥ 0, the price of length (time at unit speed).

    Returns
    -------
    list of ApproachCandidate
        Sorted by ``cost``, best first.
    """
    start, p = Pose.of(start), _point("target", target)
    radius, nu = _positive("turn radius", radius), _positive("nu", nu)
    if not (math.isfinite(price) and price >= 0):
        raise InputError(f"price must be a finite number >= 0, got {price!r}")
    headings = [float(h) for h in np.atleast_1d(np.asarray(headings, float))]
    if not headings or not all(math.isfinite(h) for h in headings):
        raise InputError("headings must be one or more finite angles")
    out = []
    for h in headings:
        goal = Pose(p[0] - nu * math.cos(h), p[1] - nu * math.sin(h), h)
        for word, path in dubins_all(start, goal, radius).items():
            path = FlightPath(start, radius, path.segments, case=f"{word} @ {math.degrees(h):.6g}°")
            exposure = path.exposure(threats) if threats is not None else 0.0
            cost = exposure + price * path.length if threats is not None else path.length
            out.append(ApproachCandidate(h, path, exposure, cost))
    return sorted(out, key=lambda c: c.cost)


def min_time_to_approach(start, target, radius, nu, headings):
    """The shortest path entering the target circle along one of ``headings`` (Sec. 7.6).

    Returns
    -------
    FlightPath
        ``case`` names the word and the heading, e.g. ``"LSR @ 30°"``.
    """
    return approach_candidates(start, target, radius, nu, headings)[0].path
