r"""Corner fillets: a polyline made flyable by replacing each corner with a tangent arc.

At a corner turning by :math:`\theta` the arc of radius :math:`R` touches both legs at
the tangent length :math:`t = R\tan(|\theta|/2)` from the corner. The fillet exists when
every leg is long enough for the tangents at both its ends,
:math:`t_j + t_{j+1} \le L_j` (:func:`fillet_margins` are those slacks), and no corner
reverses the direction (|θ| < π).

:func:`path_corners` is the inverse: the corners whose fillet is a given flight path
(each arc split into pieces turning at most ``max_turn``; the corners of an arc lie on
its circumscribed polygon, so each margin is exactly zero there).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from .path import FlightPath, Pose

__all__ = ["fillet_route", "fillet_margins", "corner_turns", "path_corners"]


def _polyline(waypoints):
    w = np.asarray(waypoints, dtype=float)
    if w.ndim != 2 or w.shape[1] != 2 or w.shape[0] < 2 or not np.all(np.isfinite(w)):
        raise InputError(f"waypoints must be (M >= 2, 2) finite points, got shape {w.shape}")
    return w


def corner_turns(waypoints):
    """Leg vectors, leg lengths and the signed turn angle at each interior corner.

    Returns
    -------
    legs : ndarray, shape (M-1, 2)
    lengths : ndarray, shape (M-1,)
    turns : ndarray, shape (M-2,)
        In (−π, π]; > 0 for a left turn.
    """
    w = _polyline(waypoints)
    legs = np.diff(w, axis=0)
    lengths = np.hypot(legs[:, 0], legs[:, 1])
    a, b = legs[:-1], legs[1:]
    turns = np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])
    return legs, lengths, turns


def _tangents(turns, radius):
    half = np.minimum(np.abs(turns) / 2, math.pi / 2 - 1e-9)
    return radius * np.tan(half)


def _radii(radius, radii, n):
    if radii is None:
        return np.full(n, float(radius))
    r = np.asarray(radii, float).reshape(-1)
    if r.shape != (n,) or not np.all(np.isfinite(r)):
        raise InputError(f"radii must be {n} finite numbers (one per interior corner), got shape {r.shape}")
    if np.any(r < radius * (1 - 1e-12)):
        i = int(np.argmin(r))
        raise InputError(f"waypoint {i + 1}: arc radius {r[i]:g} is below the turn radius {radius:g}")
    return np.maximum(r, radius)


def fillet_margins(waypoints, radius, radii=None):
    """Slack of each leg: its length minus the tangent lengths of the turns at its ends.

    The fillet exists when every margin is ≥ 0 (and no corner reverses).

    Parameters
    ----------
    waypoints : array_like, shape (M, 2)
    radius : float
        Arc radius at every corner, or the smallest one when ``radii`` is given.
    radii : array_like, shape (M-2,) or None
        Arc radius of each interior corner (each ≥ ``radius``).

    Returns
    -------
    ndarray, shape (M-1,)
    """
    _, lengths, turns = corner_turns(waypoints)
    t = np.concatenate([[0.0], _tangents(turns, _radii(radius, radii, len(turns))), [0.0]])
    return lengths - t[:-1] - t[1:]


def fillet_route(waypoints, radius, radii=None, tol=1e-9):
    """The flyable path that follows ``waypoints`` with every corner cut by an arc.

    Parameters
    ----------
    waypoints : array_like, shape (M, 2)
        Start first; consecutive points distinct.
    radius : float
        Turn radius (> 0): the arc radius at every corner, or the smallest one.
    radii : array_like, shape (M-2,) or None
        Arc radius of each interior corner (each ≥ ``radius``; gentler turns).
    tol : float
        Relative slack allowed on a leg's margin (rounding), as a fraction of its length.

    Returns
    -------
    FlightPath
        Starts at ``waypoints[0]`` heading along the first leg, ends at ``waypoints[-1]``
        heading along the last; ``case`` is ``"fillet"``.

    Raises
    ------
    InputError
        Naming the first segment whose tangents do not fit (or the corner that reverses
        the direction, or a zero-length segment).
    """
    w = _polyline(waypoints)
    if not (math.isfinite(radius) and radius > 0):
        raise InputError(f"turn radius must be a finite number > 0, got {radius!r}")
    legs, lengths, turns = corner_turns(w)
    for j in np.nonzero(lengths == 0)[0]:
        raise InputError(f"segment {j} (waypoint {j} → {j + 1}) has zero length")
    for i in np.nonzero(np.abs(turns) >= math.pi - 1e-12)[0]:
        raise InputError(f"waypoint {i + 1} reverses the direction: no arc of any radius fits")
    rho = _radii(radius, radii, len(turns))
    t = np.concatenate([[0.0], rho * np.tan(np.abs(turns) / 2), [0.0]])
    margins = lengths - t[:-1] - t[1:]
    for j in np.nonzero(margins < -tol * lengths)[0]:
        raise InputError(f"segment {j} (waypoint {j} → {j + 1}) is {lengths[j]:.6g} long but the turns at "
                         f"its ends need {t[j] + t[j + 1]:.6g} for tangent arcs of radius {radius:g}")
    segs = []
    for j in range(len(lengths)):
        straight = margins[j] if margins[j] > 1e-12 * lengths[j] else 0.0  # rounding remnants dropped
        if straight > 0 or not segs:
            segs.append(("S", straight))
        if j < len(turns) and turns[j] != 0:
            segs.append(("L" if turns[j] > 0 else "R", rho[j] * abs(turns[j]), rho[j]))
    start = Pose(w[0, 0], w[0, 1], math.atan2(legs[0, 1], legs[0, 0]))
    return FlightPath(start, radius, segs, case="fillet")


def path_corners(path, max_turn=math.pi / 8):
    """Corners whose fillet with ``path.radius`` is ``path`` itself.

    Parameters
    ----------
    path : FlightPath
    max_turn : float
        Largest turn at one corner (radians, < π/2): each arc is split into equal pieces
        no larger, whose corners sit on the arc's circumscribed polygon.

    Returns
    -------
    ndarray, shape (M, 2)
        The start, the corners, and the end.
    """
    if not (0 < max_turn < math.pi / 2):
        raise InputError(f"max_turn must be in (0, π/2), got {max_turn!r}")
    pts = [path.start.position]
    for leg in path.legs:
        if leg.kind == "S" or leg.length == 0:
            continue
        n = max(1, int(math.ceil(abs(leg.sweep) / max_turn)))
        phi = leg.sweep / n
        reach = leg.radius / math.cos(phi / 2)  # distance of a corner from the centre
        for k in range(n):
            a = leg.start_angle + (k + 0.5) * phi
            pts.append(leg.center + reach * np.array([math.cos(a), math.sin(a)]))
    end = path.end_pose()
    pts.append(end.position)
    return np.array(pts)
