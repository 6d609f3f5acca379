"""Shortest paths between poses with a minimum turn radius (Dubins' six words).

Constructed geometrically from the turn circles at both poses: for CSC words the
straight is the outer (same sides) or inner (opposite sides) tangent of the two
circles; for CCC words the middle circle touches both. Every candidate's end pose is
checked before it is returned.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from .path import FlightPath, Pose

__all__ = ["WORDS", "dubins_all", "dubins_shortest", "dubins_path", "dubins_length", "turn_center", "turn_angle"]

WORDS = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")
_SIDE = {"L": 1.0, "R": -1.0}
_TWO_PI = 2 * math.pi


def turn_center(pose, side, radius):
    """Centre of the turn circle on ``side`` (+1 left, −1 right) of ``pose``."""
    return pose.position + side * radius * np.array([-math.sin(pose.heading), math.cos(pose.heading)])


def turn_angle(h_from, h_to, side):
    """Angle in [0, 2π) turned on ``side`` to go from heading ``h_from`` to ``h_to``."""
    a = math.fmod(side * (h_to - h_from), _TWO_PI)
    if a < 0:
        a += _TWO_PI
    return 0.0 if a > _TWO_PI - 1e-12 else a


def _heading_on_circle(point, center, side, radius):
    """Heading of a vehicle at ``point`` turning on ``side`` around ``center``."""
    n = (center - point) / (side * radius)  # (−sin h, cos h)
    return math.atan2(-n[0], n[1])


def _csc(start, goal, radius, word):
    s1, s2 = _SIDE[word[0]], _SIDE[word[2]]
    c1, c2 = turn_center(start, s1, radius), turn_center(goal, s2, radius)
    v = c2 - c1
    d = math.hypot(*v)
    if s1 == s2:
        theta, straight = math.atan2(v[1], v[0]), d
    else:
        if d < 2 * radius:
            return None
        straight = math.sqrt(max(d * d - 4 * radius * radius, 0.0))
        theta = math.atan2(v[1], v[0]) + s1 * math.atan2(2 * radius, straight)
    return [(word[0], radius * turn_angle(start.heading, theta, s1)), ("S", straight),
            (word[2], radius * turn_angle(theta, goal.heading, s2))]


def _ccc(start, goal, radius, word):
    s = _SIDE[word[0]]
    c1, c2 = turn_center(start, s, radius), turn_center(goal, s, radius)
    v = c2 - c1
    d = math.hypot(*v)
    if d > 4 * radius:
        return None
    half = 0.5 * v
    normal = np.array([-v[1], v[0]]) / d if d > 0 else np.array([0.0, 1.0])
    offset = math.sqrt(max(4 * radius * radius - 0.25 * d * d, 0.0))
    best = None
    for sign in (1.0, -1.0):
        c3 = c1 + half + sign * offset * normal
        t1, t2 = 0.5 * (c1 + c3), 0.5 * (c3 + c2)
        h1, h2 = _heading_on_circle(t1, c1, s, radius), _heading_on_circle(t2, c2, s, radius)
        segs = [(word[0], radius * turn_angle(start.heading, h1, s)),
                (word[1], radius * turn_angle(h1, h2, -s)),
                (word[2], radius * turn_angle(h2, goal.heading, s))]
        if best is None or sum(x for _, x in segs) < sum(x for _, x in best):
            best = segs
    return best


def _pose_error(path, goal):
    end = path.end_pose()
    return max(abs(end.x - goal.x), abs(end.y - goal.y)), abs(math.remainder(end.heading - goal.heading, _TWO_PI))


def dubins_path(start, goal, radius, word):
    """The shortest path of one word from ``start`` to ``goal``, or None if it has none.

    Parameters
    ----------
    start, goal : Pose or (x, y, heading)
    radius : float
        Minimum turn radius (> 0).
    word : str
        One of :data:`WORDS`.

    Returns
    -------
    FlightPath or None
    """
    start, goal = Pose.of(start), Pose.of(goal)
    if word not in WORDS:
        raise InputError(f"word must be one of {WORDS}, got {word!r}")
    if not (isinstance(radius, (int, float)) and math.isfinite(radius) and radius > 0):
        raise InputError(f"turn radius must be a finite number > 0, got {radius!r}")
    segs = _csc(start, goal, radius, word) if word[1] == "S" else _ccc(start, goal, radius, word)
    if segs is None:
        return None
    path = FlightPath(start, radius, segs, case=word)
    scale = max(radius, math.hypot(goal.x - start.x, goal.y - start.y), 1.0)
    pos_err, head_err = _pose_error(path, goal)
    if pos_err > 1e-9 * scale or head_err > 1e-9:
        return None
    return path


def dubins_length(start, goal, radius):
    """Length of the shortest path between two poses (no path built, no check: for
    searches over many goals; :func:`dubins_shortest` gives the path)."""
    best = math.inf
    for word in WORDS:
        segs = _csc(start, goal, radius, word) if word[1] == "S" else _ccc(start, goal, radius, word)
        if segs is not None:
            best = min(best, sum(x for _, x in segs))
    return best


def dubins_all(start, goal, radius):
    """The shortest path of each of the six words that connects the poses.

    Returns
    -------
    dict of str to FlightPath
        Words without a solution are absent.
    """
    out = {}
    for word in WORDS:
        path = dubins_path(start, goal, radius, word)
        if path is not None:
            out[word] = path
    return out


def dubins_shortest(start, goal, radius):
    """The shortest path from ``start`` to ``goal`` with turn radius ``radius``.

    Parameters
    ----------
    start, goal : Pose or (x, y, heading)
    radius : float

    Returns
    -------
    FlightPath
        ``case`` is its word.
    """
    paths = dubins_all(start, goal, radius)
    if not paths:  # cannot happen for radius > 0 (LSL and RSR always exist)
        raise InputError("no Dubins path found")
    return min(paths.values(), key=lambda p: p.length)
