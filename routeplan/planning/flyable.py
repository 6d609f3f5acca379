r"""Flyable routes: the least-exposure path that respects a turn radius and headings.

The unconstrained plan seeds a polyline of *corners*; the flown path is its fillet
(:func:`routeplan.flight.fillet.fillet_route`): each corner cut by a tangent arc of the
turn radius R. The corners are optimised (SLSQP) on the **exact** cost of that path,
arcs and segments (:mod:`routeplan.core.arc_exposure`), under the fillet's feasibility
constraints :math:`t_j + t_{j+1} \le L_j` (:func:`~routeplan.flight.fillet.fillet_margins`),
the operating area, the obstacles and the length limit. A required start (goal) heading
puts the first (last) corner on the ray along that heading, so the path leaves (arrives)
exactly so; the seed near each such end is a Dubins path
(:func:`~routeplan.flight.dubins.dubins_shortest`) turned into corners
(:func:`~routeplan.flight.fillet.path_corners`).

The objective's gradient is a central difference, coloured: a corner moves only the two
arcs beside it, its own arc and four segments, so corners four apart are perturbed
together and sixteen evaluations give the whole gradient, whatever the number of corners.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import shapely
from scipy.optimize import minimize

from ..core.geometry import route_is_clear
from ..core.polyline import polyline_length, resample
from ..errors import NoRouteError
from ..flight.dubins import dubins_shortest
from ..flight.fillet import corner_turns, fillet_margins, fillet_route, path_corners
from ..flight.path import Pose
from .refine import refine_at_price

__all__ = ["FlyableInfo", "FlyableOutcome", "fly", "seed_corners", "fillet_costs", "path_is_clear"]

MAX_CORNERS = 65
"""Largest number of corners (ends included) the optimiser moves."""
MAX_ITER = 300
_COLOURS = 4  # a segment depends on four consecutive corners
_MAX_RADIUS = 100.0  # largest arc radius, in units of the route's length


@dataclass(frozen=True)
class FlyableInfo:
    """How the flyable stage went (``PlanResult.flyable``).

    Attributes
    ----------
    turn_radius : float
    corners : int
        Corners of the optimised polyline, ends included.
    seed_objective : float
        The unconstrained plan's objective (a lower bound of the flyable one).
    min_margin : float
        Smallest fillet margin of the result (≥ 0: every tangent arc fits).
    nit, nfev : int
        SLSQP iterations and objective evaluations.
    optimiser_message : str
    """

    turn_radius: float
    corners: int
    seed_objective: float
    min_margin: float
    nit: int
    nfev: int
    optimiser_message: str

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class FlyableOutcome:
    """The optimised corners, their flight path and how the optimiser ended."""

    corners: np.ndarray
    radii: np.ndarray
    path: object
    converged: bool
    info: FlyableInfo


def _fillet_geometry(w, radii):
    """Segment ends (tangent points), arc centres, start angles and sweeps of the fillet
    of ``w``: segment j runs from ``a[j]`` to ``b[j]``, the arc at corner i+1 from
    ``b[i]`` to ``a[i+1]``."""
    legs, lengths, turns = corner_turns(w)
    # total for any trial point of the optimiser: zero legs and reversals give finite
    # (useless) geometry, which the margins constraints then reject
    u = np.where(lengths[:, None] > 0, legs / np.maximum(lengths, 1e-300)[:, None], [1.0, 0.0])
    half = np.minimum(np.abs(turns) / 2, math.pi / 2 - 1e-9)
    t = radii * np.tan(half)
    t_in = w[1:-1] - t[:, None] * u[:-1]
    t_out = w[1:-1] + t[:, None] * u[1:]
    mean = u[:-1] + u[1:]
    norm = np.hypot(mean[:, 0], mean[:, 1])
    mean = np.where(norm[:, None] > 1e-12, mean / np.maximum(norm, 1e-300)[:, None], u[:-1])
    normal = np.sign(turns)[:, None] * np.column_stack([-mean[:, 1], mean[:, 0]])
    centers = w[1:-1] + (radii / np.cos(half))[:, None] * normal
    rel = t_in - centers
    starts = np.arctan2(rel[:, 1], rel[:, 0])
    return np.vstack([w[:1], t_out]), np.vstack([t_in, w[-1:]]), centers, starts, turns


def fillet_costs(w, radii, field, price=0.0):
    """Cost (exact exposure + ``price`` · length) of each segment (M−1) and each arc
    (M−2) of the fillet of ``w`` with arc radii ``radii`` (M−2,).

    Returns
    -------
    seg, arc : ndarray
    """
    return batch_fillet_costs([(w, radii)], field, price)[0]


def batch_fillet_costs(batch, field, price=0.0):
    """:func:`fillet_costs` of several (corners, radii) pairs of equal size, in one
    call of each kernel. Returns a list of (seg, arc) pairs."""
    geo = [_fillet_geometry(w, r) + (r,) for w, r in batch]
    a = np.concatenate([g[0] for g in geo])
    b = np.concatenate([g[1] for g in geo])
    seg = field.segment_exposure(a, b) if len(field) else np.zeros(len(a))
    seg = seg + price * np.hypot(*(b - a).T)
    turns = np.concatenate([g[4] for g in geo])
    radii = np.concatenate([g[5] for g in geo])
    arc = price * radii * np.abs(turns)
    bent = turns != 0
    if len(field) and np.any(bent):
        centers, starts = np.concatenate([g[2] for g in geo]), np.concatenate([g[3] for g in geo])
        arc[bent] += field.arcs_exposure(centers[bent], radii[bent], starts[bent], turns[bent])
    n_seg, n_arc = len(geo[0][0]), len(geo[0][4])
    return [(seg[k * n_seg:(k + 1) * n_seg], arc[k * n_arc:(k + 1) * n_arc]) for k in range(len(geo))]


def _arc_samples(centers, starts, turns, radii, per_arc=8):
    """Points along each arc of a fillet, shape (M−2, per_arc, 2)."""
    ang = starts[:, None] + turns[:, None] * np.linspace(0.0, 1.0, per_arc)[None, :]
    return centers[:, None, :] + radii[:, None, None] * np.stack([np.cos(ang), np.sin(ang)], axis=-1)


class _Problem:
    """Corners as a function of the optimiser's variables, cost, gradient, constraints."""

    def __init__(self, corners, scenario, rays):
        self.w0 = np.array(corners, float)
        self.m = len(self.w0)
        self.radius = scenario.vehicle.turn_radius
        self.scenario = scenario
        self.threats = scenario.field
        self.rays = rays  # {corner index: (origin, unit direction)}: heading-constrained corners
        self.scale = max(polyline_length(self.w0), self.radius)
        # variables: each corner's position (one distance along the ray for a heading
        # corner) and its arc radius (≥ R: a turn may be gentler than the tightest)
        self.slots = [(i, c) for i in range(1, self.m - 1) for c in ((0, 2) if i in rays else (0, 1, 2))]
        free = [(k, i, c) for k, (i, c) in enumerate(self.slots) if i not in rays and c < 2]
        self.rad_k = np.array([k for k, (_, c) in enumerate(self.slots) if c == 2], int)
        self.free_k, self.free_i, self.free_c = (np.array([f[n] for f in free], int) for n in range(3))
        self.ray_k = {i: k for k, (i, c) in enumerate(self.slots) if i in rays and c == 0}
        self.groups = self._groups()
        obstacles = scenario.obstacles
        self.obstacles = shapely.union_all(obstacles) if obstacles else None
        if self.obstacles is not None:  # prepared: distances and containment indexed (the same values)
            shapely.prepare(self.obstacles)

    def _groups(self):
        """For each colour and coordinate: the variables moved together, and for every
        segment and arc the one moved variable it depends on (−1: none)."""
        out = []
        for colour in range(_COLOURS):
            for c in (0, 1, 2):
                mine = {i: k for k, (i, cc) in enumerate(self.slots) if cc == c and i % _COLOURS == colour}
                if not mine:
                    continue
                seg = [next((mine[i] for i in range(j - 1, j + 3) if i in mine), -1) for j in range(self.m - 1)]
                arc = [next((mine[i] for i in range(j, j + 3) if i in mine), -1) for j in range(self.m - 2)]
                out.append((np.array(list(mine.values())), np.array(seg), np.array(arc)))
        return out

    def x0(self):
        r0 = _initial_radii(self.w0, self.radius, self.scale)
        x = [r0[i - 1] if c == 2 else float(np.dot(self.w0[i] - self.rays[i][0], self.rays[i][1]))
             if i in self.rays else self.w0[i, c] for i, c in self.slots]
        return np.array(x) / self.scale

    def corners(self, x):
        """Corners (M, 2) and arc radii (M−2,) of the variables ``x``."""
        w = self.w0.copy()
        w[self.free_i, self.free_c] = x[self.free_k] * self.scale
        for i, k in self.ray_k.items():
            w[i] = self.rays[i][0] + x[k] * self.scale * self.rays[i][1]
        return w, np.maximum(x[self.rad_k] * self.scale, self.radius)

    def pieces(self, x):
        return fillet_costs(*self.corners(x), self.threats, price=self.scenario.length_price)

    def objective(self, x):
        seg, arc = self.pieces(x)
        return float(seg.sum() + arc.sum())

    def _coloured(self, x, local, h=1e-7, batch=None):
        """Central differences of the local terms ``local(x) → (seg, arc)`` by colour:
        yields (owner variable per term, derivative per term) for segments and arcs.
        ``batch(list of x) → list of (seg, arc)`` evaluates all perturbations at once."""
        steps = []
        for ks, _, _ in self.groups:
            step = np.zeros_like(x)
            step[ks] = h
            steps += [x + step, x - step]
        values = batch(steps) if batch is not None else [local(y) for y in steps]
        for n, (_, seg_owner, arc_owner) in enumerate(self.groups):
            up, down = values[2 * n], values[2 * n + 1]
            yield seg_owner, (up[0] - down[0]) / (2 * h), arc_owner, (up[1] - down[1]) / (2 * h)

    def _batch(self, xs):
        return batch_fillet_costs([self.corners(y) for y in xs], self.threats, price=self.scenario.length_price)

    def gradient(self, x):
        """Coloured central differences: corners ``_COLOURS`` apart move together, and
        each piece's change goes to the one moved corner it depends on."""
        g = np.zeros_like(x)
        for seg_owner, d_seg, arc_owner, d_arc in self._coloured(x, self.pieces, batch=self._batch):
            for owner, d in ((seg_owner, d_seg), (arc_owner, d_arc)):
                ok = owner >= 0
                g += np.bincount(owner[ok], weights=d[ok], minlength=x.size)
        return g

    def margins_jac(self, x):
        jac = np.zeros((self.m - 1, x.size))
        rows = np.arange(self.m - 1)
        for seg_owner, d_seg, _, _ in self._coloured(x, lambda y: (self.margins(y), np.zeros(0))):
            ok = seg_owner >= 0
            jac[rows[ok], seg_owner[ok]] = d_seg[ok]
        return jac

    def margins(self, x):
        w, radii = self.corners(x)
        return fillet_margins(w, self.radius, radii) / self.scale

    def _signed_distances(self, x):
        """Clearance from the obstacles (< 0 inside), scaled: each segment's exact
        distance (minus its length inside, when it crosses one), and each arc sample's
        signed distance less the sagitta of the chords between samples:
        (segments (M−1, 1), arcs (M−2, S))."""
        w, radii = self.corners(x)
        a, b, centers, starts, turns = _fillet_geometry(w, radii)
        lines = shapely.linestrings(np.stack([a, b], axis=1))
        seg = shapely.distance(self.obstacles, lines)
        touch = np.flatnonzero(seg == 0)  # only a segment that meets an obstacle can be inside one
        if touch.size:
            inside = shapely.length(shapely.intersection(lines[touch], self.obstacles))
            seg[touch] = np.where(inside > 0, -inside, 0.0)
        seg = seg[:, None]
        pts = _arc_samples(centers, starts, turns, radii)
        flat = shapely.points(pts.reshape(-1, 2))
        d = shapely.distance(self.obstacles, flat)
        on = np.flatnonzero(d == 0)  # only a point at distance 0 can be inside
        if on.size:
            d[on] = np.where(shapely.contains(self.obstacles, flat[on]),
                             -shapely.distance(self.obstacles.boundary, flat[on]), 0.0)
        sagitta = radii * (1 - np.cos(np.abs(turns) / (2 * (pts.shape[1] - 1))))
        arc = d.reshape(pts.shape[:2]) - sagitta[:, None]
        return seg / self.scale, arc / self.scale

    def clearance(self, x):
        """Signed distance of every sample of the fillet to the obstacles (≥ 0: clear)."""
        seg, arc = self._signed_distances(x)
        return np.concatenate([seg.ravel(), arc.ravel()])

    def clearance_jac(self, x):
        seg0, arc0 = self._signed_distances(x)
        n_seg = seg0.size
        jac = np.zeros((seg0.size + arc0.size, x.size))
        for seg_owner, d_seg, arc_owner, d_arc in self._coloured(x, self._signed_distances):
            for owner, d, base in ((seg_owner, d_seg, 0), (arc_owner, d_arc, n_seg)):
                per = d.shape[1]
                rows = base + np.arange(d.size)
                cols = np.repeat(owner, per)
                ok = cols >= 0
                jac[rows[ok], cols[ok]] = d.ravel()[ok]
        return jac

    def _lengths(self, x):
        """Length of each segment and each arc (geometry only)."""
        w, radii = self.corners(x)
        a, b, _, _, turns = _fillet_geometry(w, radii)
        return np.hypot(*(b - a).T), radii * np.abs(turns)

    def length_slack(self, x):
        seg, arc = self._lengths(x)
        return (self.scenario.constraints.max_length - seg.sum() - arc.sum()) / self.scale

    def length_slack_jac(self, x):
        g = np.zeros_like(x)
        for seg_owner, d_seg, arc_owner, d_arc in self._coloured(x, self._lengths):
            for owner, d in ((seg_owner, d_seg), (arc_owner, d_arc)):
                ok = owner >= 0
                g -= np.bincount(owner[ok], weights=d[ok], minlength=x.size)
        return g / self.scale

    def constraints(self):
        out = [{"type": "ineq", "fun": self.margins, "jac": self.margins_jac}]
        if self.obstacles is not None:
            out.append({"type": "ineq", "fun": self.clearance, "jac": self.clearance_jac})
        if self.scenario.constraints.max_length is not None:
            out.append({"type": "ineq", "fun": self.length_slack, "jac": self.length_slack_jac})
        return out

    def bounds(self):
        xmin, ymin, xmax, ymax = self.scenario.bounds
        box = {0: (xmin, xmax), 1: (ymin, ymax)}
        return [(self.radius / self.scale, _MAX_RADIUS) if c == 2 else (0.0, None) if i in self.rays
                else (box[c][0] / self.scale, box[c][1] / self.scale) for i, c in self.slots]


def _initial_radii(w, radius, scale):
    """Arc radii as large as keeps every fillet margin ≥ 0 when the corners share the
    slack of each leg: each takes half the slack of its tighter leg. The fillet then
    follows a smooth curve through the corners, not the corners."""
    _, lengths, turns = corner_turns(w)
    tan = np.tan(np.minimum(np.abs(turns) / 2, math.pi / 2 - 1e-9))
    t_min = np.concatenate([[0.0], radius * tan, [0.0]])
    slack = np.maximum(lengths - t_min[:-1] - t_min[1:], 0.0)
    t = t_min[1:-1] + 0.5 * np.minimum(slack[:-1], slack[1:])
    fit = t / np.maximum(tan, 1e-300)
    return np.clip(fit, radius, _MAX_RADIUS * scale)


_JOINS = (1.0, 2.0, 3.0, 5.0)  # distances (× R) along the seed where a Dubins path may join it


def _join_start(w, cum, pose, radius):
    """The seed with its start replaced by the Dubins path from ``pose`` that joins it,
    along its leg, at the point (1, 2, 3 or 5 R along it) of least total length."""
    best = None
    for reach in sorted({min(f * radius, cum[-1] / 3) for f in _JOINS}):
        a = min(max(int(np.searchsorted(cum, reach)), 1), len(w) - 2)
        d = w[a + 1] - w[a]  # join the seed at w[a] along its outgoing leg: no turn there
        head = dubins_shortest(pose, Pose(*w[a], math.atan2(d[1], d[0])), radius)
        total = head.length + cum[-1] - cum[a]
        if best is None or total < best[0]:
            best = (total, np.vstack([path_corners(head)[:-1], w[a:]]))
    return best[1]


def _join_goal(w, cum, pose, radius):
    """The seed with its end replaced by the Dubins path to ``pose`` that leaves it, along
    its leg, at the point (1, 2, 3 or 5 R before the end) of least total length."""
    best = None
    for reach in sorted({min(f * radius, cum[-1] / 3) for f in _JOINS}):
        b = min(max(int(np.searchsorted(cum, cum[-1] - reach, side="right")) - 1, 1), len(w) - 2)
        d = w[b] - w[b - 1]
        tail = dubins_shortest(Pose(*w[b], math.atan2(d[1], d[0])), pose, radius)
        total = cum[b] + tail.length
        if best is None or total < best[0]:
            best = (total, np.vstack([w[:b], path_corners(tail)]))
    return best[1]


def seed_corners(scenario, waypoints, max_corners=MAX_CORNERS):
    """Corners to start from: the seed route resampled, with Dubins paths to and from
    poses on it where a start or goal heading is required.

    Returns
    -------
    corners : ndarray, shape (M, 2)
    rays : dict of int to (origin, direction)
        The corners that must stay on the start (goal) heading's ray.
    """
    veh, radius = scenario.vehicle, scenario.vehicle.turn_radius
    seed = np.asarray(waypoints, float)
    # legs of about R·π/8 (a corner turning π/8 at most where the path is all arc), 9 … max
    n = int(np.clip(math.ceil(polyline_length(seed) / (radius * math.pi / 8)) + 1, 9, max_corners))
    w = resample(seed, min(n, max(len(seed), 9)))
    if scenario.constraints.max_length is None and not scenario.obstacles:
        # the best polyline of these many corners (with obstacles it would hug them again)
        w = refine_at_price(w, scenario, scenario.length_price, start_points=len(w), max_points=len(w)).waypoints
    start, goal = np.asarray(scenario.start, float), np.asarray(scenario.goal, float)
    if veh.start_heading is not None and veh.goal_heading is not None and polyline_length(w) < 6 * radius:
        w = path_corners(dubins_shortest(Pose(*start, veh.start_heading), Pose(*goal, veh.goal_heading), radius))
    else:
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(w, axis=0).T))])
        if veh.goal_heading is not None:
            w = _join_goal(w, cum, Pose(*goal, veh.goal_heading), radius)
        if veh.start_heading is not None:
            w = _join_start(w, cum, Pose(*start, veh.start_heading), radius)
    keep = np.concatenate([[True], np.hypot(*np.diff(w, axis=0).T) > 1e-12 * max(polyline_length(w), 1.0)])
    keep[-1] = True
    w = w[keep]
    rays = {}
    if veh.start_heading is not None and len(w) > 2:
        rays[1] = (start, np.array([math.cos(veh.start_heading), math.sin(veh.start_heading)]))
    if veh.goal_heading is not None and len(w) > 2 and len(w) - 2 not in rays:
        rays[len(w) - 2] = (goal, -np.array([math.cos(veh.goal_heading), math.sin(veh.goal_heading)]))
    return _feasible(w, rays, radius), rays


def _feasible(w, rays, radius, sweeps=200):
    """``w`` smoothed until every fillet margin is ≥ 0: repeated (1, 2, 1)/4 averaging
    of the corners that are not too sharp already, ray corners kept on their rays.
    Smoothing lowers every turn, so it ends (a straight line has no turn)."""
    w = np.array(w, float)
    slack = 1e-12 * polyline_length(w)  # the corners of a Dubins path have margins of exactly 0
    for _ in range(sweeps):
        margins = fillet_margins(w, radius)
        if margins.min() >= -slack or len(w) < 3:
            break
        bad = np.zeros(len(w), bool)
        tight = np.nonzero(margins < -slack)[0]
        bad[np.clip(np.concatenate([tight - 1, tight, tight + 1, tight + 2]), 1, len(w) - 2)] = True
        smooth = w.copy()
        smooth[1:-1] = 0.25 * w[:-2] + 0.5 * w[1:-1] + 0.25 * w[2:]
        w[bad] = smooth[bad]
        for i, (origin, d) in rays.items():
            w[i] = origin + max(float(np.dot(w[i] - origin, d)), 0.0) * d
    return w


class _Best:
    """The feasible point of least objective seen by the optimiser (SLSQP may end a
    hair outside its constraints, or stop early).

    Feasible as :func:`fly` accepts a route: besides the constraints the optimiser sees
    (every arc fitting, the sampled clearance, the length), with obstacles the fillet
    itself is built and checked clear of them exactly (:func:`path_is_clear`). The
    sampled clearance can pass a fillet whose arc grazes a corner of an obstacle; such
    a best point was then refused at the end, and the whole seed with it (measured on
    ``no_fly_corridor`` with turn radius 0.1: both seeds around the grown obstacles were
    refused so, and the only route left went straight past a radar, 15 × the plan's
    cost)."""

    def __init__(self, prob):
        self.prob, self.x, self.f = prob, None, math.inf

    def objective(self, x):
        f = self.prob.objective(x)
        if f < self.f and self.feasible(x):
            self.x, self.f = np.array(x), f
        return f

    def feasible(self, x):
        p = self.prob
        w, radii = p.corners(x)
        if fillet_margins(w, p.radius, radii).min() < -1e-12 * p.scale:  # fillet_route allows 1e-8
            return False
        if p.obstacles is not None and p.clearance(x).min() < 0:
            return False
        if p.scenario.constraints.max_length is not None and p.length_slack(x) < 0:
            return False
        if p.obstacles is None:
            return True
        try:
            path = fillet_route(w, p.radius, radii, tol=1e-8)
        except ValueError:
            return False
        return path_is_clear(path, p.scenario.obstacles)


def optimise_corners(scenario, corners, rays, max_iter=MAX_ITER, restarts=3):
    """SLSQP on the corners and arc radii: least exact cost of their fillet, every arc
    fitting, restarted (fresh quasi-Newton model) while a restart still gains 1e-9.

    Returns
    -------
    FlyableOutcome
        The best feasible point seen; ``converged`` when SLSQP's last run succeeded, or
        when a restart from the best point gained less than 1e-9 (relative).
    """
    prob = _Problem(corners, scenario, rays)
    best = _Best(prob)
    x = prob.x0()
    f0 = max(best.objective(x), 1e-300)
    nit = nfev = 0
    success, message, restarted = True, "nothing to move", False
    for _ in range(restarts if prob.slots else 0):
        before = best.f
        res = minimize(lambda y: best.objective(y) / f0, x, jac=lambda y: prob.gradient(y) / f0,
                       method="SLSQP", bounds=prob.bounds(), constraints=prob.constraints(),
                       options={"maxiter": max_iter, "ftol": 1e-10})
        nit, nfev = nit + int(res.nit), nfev + int(res.nfev)
        success, message = bool(res.success), str(res.message)
        best.objective(res.x)
        x = best.x if best.x is not None else res.x
        if not before - best.f > 1e-9 * abs(best.f):
            # a fresh run from the best point gains nothing: stationary to 1e-9, even
            # when SLSQP's line search stopped on the noise of the differences
            success = success or (restarted and best.x is not None)
            break
        restarted = True
    if best.x is None:
        raise NoRouteError(f"{scenario.name}: no flyable route with turn radius {prob.radius:g} was found "
                           "near the plan (no arrangement of corners tried fits the tangent arcs)")
    w, radii = prob.corners(best.x)
    margins = fillet_margins(w, prob.radius, radii)
    info = FlyableInfo(turn_radius=prob.radius, corners=len(w), seed_objective=float("nan"),
                       min_margin=float(margins.min()) if len(margins) else 0.0, nit=nit, nfev=nfev,
                       optimiser_message=message)
    return FlyableOutcome(corners=w, radii=radii, path=None, converged=success, info=info)


def path_is_clear(path, obstacles):
    """True when a flight path stays out of every obstacle: its segments exactly, its
    arcs through chords no more than 1e-6 of their radius inside them."""
    if not obstacles:
        return True
    pieces = []
    for leg in path.legs:
        if leg.kind == "S" or leg.length == 0:
            pieces.append(np.array([leg.start.position, leg.end.position]))
        else:
            n = int(math.ceil(abs(leg.sweep) / math.acos(1 - 1e-6))) + 1  # sagitta ≤ 1e-6 r
            t = leg.start_angle + leg.sweep * np.linspace(0.0, 1.0, n)
            pieces.append(leg.center + leg.radius * np.column_stack([np.cos(t), np.sin(t)]))
    return route_is_clear(np.concatenate(pieces), obstacles)


def fly(scenario, waypoints, seed_objective, max_corners=MAX_CORNERS, max_iter=MAX_ITER):
    """The flyable route seeded by ``waypoints`` (an unconstrained plan's route).

    Parameters
    ----------
    scenario : Scenario
        With ``vehicle`` set.
    waypoints : ndarray, shape (M, 2)
    seed_objective : float
        The seed plan's objective, kept in :class:`FlyableInfo`.

    Returns
    -------
    FlyableOutcome
        ``path`` is the :class:`~routeplan.flight.path.FlightPath` flown.

    Raises
    ------
    NoRouteError
        When no corners were found whose fillet fits and stays clear.
    """
    corners, rays = seed_corners(scenario, waypoints, max_corners)
    out = optimise_corners(scenario, corners, rays, max_iter)
    try:
        path = fillet_route(out.corners, scenario.vehicle.turn_radius, out.radii, tol=1e-8)
    except ValueError as exc:
        raise NoRouteError(f"{scenario.name}: no flyable route with turn radius "
                           f"{scenario.vehicle.turn_radius:g} was found near the plan: {exc}") from None
    if not path_is_clear(path, scenario.obstacles):
        raise NoRouteError(f"{scenario.name}: no flyable route with turn radius {scenario.vehicle.turn_radius:g} "
                           "that stays clear of the obstacles was found near the plan")
    info = dataclasses.replace(out.info, seed_objective=float(seed_objective))
    return FlyableOutcome(corners=out.corners, radii=out.radii, path=path, converged=out.converged, info=info)
