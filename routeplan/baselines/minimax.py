"""The minimax technique of seed Sec. 6.4: greedy single-threat avoidance.

Repeat until the goal is reached: (1) find the threat with the highest individual
exposure along the remaining plan, (2) plan the single-threat optimum that avoids it
from the current position to the goal — the closed form of Theorem 3.3.1 (radar,
θ_f < 60°) or 4.2.1 (passive sensor) when its length is within the budget, otherwise
the length-constrained single-threat optimum (Sec. 5.3.2; solved in polar form about
the threat, or by the refiner on that threat alone where obstacles or the bounds
intervene) — and (3) fly Δl along it. The plan is
only redrawn when the dominant threat changes: the tail of a single-threat optimum is
optimal for the same threat from any of its points (the principle of optimality).

Its decisions are minimax; its result is scored like every other method's, by the
exact total exposure (+ λ · length) of the flown path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.analytic import passive_sensor, single_radar
from ..core.exposure import RADAR
from ..core.geometry import inside_bounds, route_is_clear
from ..errors import InputError, NoRouteError
from ..model import Constraints
from ..planning.refine import refine_route
from ..planning.results import MethodInfo
from .straight import straight_route

__all__ = ["minimax_route", "single_threat_plan", "MinimaxInfo"]


@dataclass(frozen=True)
class MinimaxInfo(MethodInfo):
    """Extras of ``minimax``."""

    step: float
    """Δl, the distance flown between decisions."""
    steps: int
    replans: int
    dominant: tuple
    """Threat ids in the order they dominated."""


def _polar(p, site):
    d = np.asarray(p, float) - site
    return math.hypot(*d), math.atan2(d[1], d[0])


def _closed_form(pos, goal, site, law, n=65):
    """Points of the single-threat closed-form optimum, or None where none exists."""
    r0, a0 = _polar(pos, site)
    rf, af = _polar(goal, site)
    cross = (pos[0] - site[0]) * (goal[1] - site[1]) - (pos[1] - site[1]) * (goal[0] - site[0])
    theta = abs(math.remainder(af - a0, 2.0 * math.pi))
    if law == RADAR:
        if theta >= math.pi / 3 - 1e-9 or (theta == 0.0 and r0 == rf):
            return None
        sol = single_radar(r0, rf, theta)
    else:
        if not 0.0 < theta < math.pi - 1e-9:
            return None
        sol = passive_sensor(r0, rf, theta)
    pts = sol.points(n)
    if cross < 0:
        pts[:, 1] = -pts[:, 1]
    c, s = math.cos(a0), math.sin(a0)
    out = pts @ np.array([[c, s], [-s, c]]) + site
    out[0], out[-1] = pos, goal
    return out, sol.length


def _polar_plan(pos, goal, site, law, budget, n=16):
    """Length-limited single-threat optimum in polar form about the threat, or None.

    The path is R(θ) at n + 1 equally spaced angles from the start's radial to the
    goal's; the exposure ∫ R^-k ds is taken by the midpoint rule on each chord and
    minimised subject to length <= ``budget`` by SLSQP with analytic gradients (the
    discrete form of Sec. 5.3.2's constrained problem). Used only for the plan's shape:
    the flown path is scored exactly.
    """
    from scipy.optimize import minimize

    r0, a0 = _polar(pos, site)
    rf, af = _polar(goal, site)
    dtheta_signed = math.remainder(af - a0, 2.0 * math.pi)
    theta_f = abs(dtheta_signed)
    if theta_f < 1e-9:
        return None
    sgn = 1.0 if dtheta_signed >= 0 else -1.0
    th = np.linspace(0.0, theta_f, n + 1)
    if theta_f < math.pi - 1e-6:  # the straight segment, in polar form
        init = r0 * rf * math.sin(theta_f) / (r0 * np.sin(th) + rf * np.sin(theta_f - th))
    else:
        init = r0 + (rf - r0) * th / theta_f
    dth = theta_f / n
    k = law

    def parts(x):
        r = np.concatenate([[r0], x, [rf]])
        q = np.diff(r)
        m = 0.5 * (r[:-1] + r[1:])
        ds = np.sqrt(q * q + (m * dth) ** 2)
        da = (-q + 0.5 * m * dth * dth) / ds
        db = (q + 0.5 * m * dth * dth) / ds
        return m, ds, da, db

    def fun(x):
        m, ds, da, db = parts(x)
        mk = m ** -k
        f = float((ds * mk).sum())
        ta = da * mk - 0.5 * k * ds * mk / m
        tb = db * mk - 0.5 * k * ds * mk / m
        return f, ta[1:] + tb[:-1]

    def length(x):
        return budget - float(parts(x)[1].sum())

    def length_grad(x):
        _, _, da, db = parts(x)
        return -(da[1:] + db[:-1])

    scale = max(r0, rf)
    res = minimize(fun, init[1:-1], jac=True, method="SLSQP",
                   bounds=[(1e-3 * min(r0, rf), 1e3 * scale)] * (n - 1),
                   constraints=[{"type": "ineq", "fun": length, "jac": length_grad}],
                   options={"maxiter": 200, "ftol": 1e-10})
    if not np.all(np.isfinite(res.x)):
        return None
    r = np.concatenate([[r0], res.x, [rf]])
    ang = a0 + sgn * th
    out = site + np.column_stack([r * np.cos(ang), r * np.sin(ang)])
    out[0], out[-1] = pos, goal
    return out


def single_threat_plan(scenario, threat_index, pos, goal, budget, warm=None):
    """Least-exposure path from ``pos`` to ``goal`` past one threat, length <= ``budget``.

    Parameters
    ----------
    scenario : Scenario
        Supplies the threat, bounds and obstacles.
    threat_index : int
    pos, goal : array_like, shape (2,)
    budget : float
        Length limit of the plan.
    warm : ndarray or None
        A route from ``pos`` to ``goal`` to start the numerical solution from.

    Returns
    -------
    ndarray, shape (M, 2)
    """
    threat = scenario.threats[threat_index]
    site = np.asarray(threat.position, float)
    law = RADAR if threat.kind == "radar" else 2
    obs = scenario.obstacles
    # the closed forms are the seed's planar, unlimited threat; others are refined
    planar = threat.elevation == scenario.altitude and not threat.range_limited
    cf = _closed_form(pos, goal, site, law) if planar else None
    if cf is not None and cf[1] <= budget and route_is_clear(cf[0], obs) and inside_bounds(cf[0], scenario.bounds):
        return cf[0]
    pp = _polar_plan(pos, goal, site, law, budget) if planar else None
    if pp is not None and route_is_clear(pp, obs) and inside_bounds(pp, scenario.bounds):
        return pp
    sub = scenario.replace(threats=[threat], start=tuple(pos), goal=tuple(goal),
                           constraints=Constraints(max_length=budget), name="minimax-step")
    seed = warm if warm is not None else np.array([pos, goal])
    res = refine_route(seed, sub, obs, tol=1e-4, max_points=65)
    return res.waypoints


def _advance(path, dist):
    """Fly ``dist`` along polyline ``path``.

    Returns the plan's vertices passed on the way, the point reached, and the rest of
    the plan from that point (so the flown path is exactly a prefix of the plan).
    """
    seg = np.hypot(*np.diff(path, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if dist >= cum[-1]:
        return path[1:-1].copy(), path[-1].copy(), path[-1:].copy()
    k = int(np.searchsorted(cum, dist, side="right")) - 1
    t = (dist - cum[k]) / seg[k] if seg[k] > 0 else 0.0
    p = path[k] + t * (path[k + 1] - path[k])
    return path[1:k + 1].copy(), p, np.vstack([p, path[k + 1:]])


def minimax_route(scenario, step=None, length_budget=1.1, max_steps=100000):
    """Fly the minimax technique of Sec. 6.4 from start to goal.

    Parameters
    ----------
    scenario : Scenario
    step : float or None
        Δl, the distance flown between decisions (default 1 % of |start − goal|).
    length_budget : float
        Length limit of each single-threat plan as a multiple of the remaining
        straight distance; with ``constraints.max_length`` the limit is what is left of
        it (at least the straight distance).
    max_steps : int
        Safety limit on the number of steps.

    Raises
    ------
    NoRouteError
        When the flown path grows to 3 times the length budget (``max_length``, or
        ``length_budget`` × |start − goal|) without reaching the goal: greedy
        single-threat decisions can cycle.

    Returns
    -------
    waypoints : ndarray, shape (M, 2)
        The flown path: one waypoint per step (plus the plan's vertices passed).
    info : MinimaxInfo

    References
    ----------
    Hebert (2001), Sec. 6.4, Figs. 6.18–6.20; Theorems 3.3.1, 4.2.1.
    """
    start, goal = np.asarray(scenario.start, float), np.asarray(scenario.goal, float)
    dist = math.hypot(*(goal - start))
    dl = 0.01 * dist if step is None else float(step)
    if not dl > 0 or not math.isfinite(dl):
        raise InputError(f"step must be a positive length, got {step!r}")
    if not length_budget >= 1.0:
        raise InputError(f"length_budget must be >= 1, got {length_budget!r}")
    if not scenario.threats:
        wp, _ = straight_route(scenario)
        return wp, MinimaxInfo(dl, 0, 0, ())
    max_length = scenario.constraints.max_length
    plan, _ = straight_route(scenario)
    pos, flown, flown_len = start.copy(), [start.copy()], 0.0
    current, replans, dominant, steps = None, 0, [], 0
    give_up = 3.0 * (max_length if max_length is not None else length_budget * dist)
    while math.hypot(*(goal - pos)) > dl:
        steps += 1
        if steps > max_steps:
            raise NoRouteError(f"minimax did not reach the goal in {max_steps} steps of {dl:g}")
        if flown_len > give_up:
            raise NoRouteError(f"minimax is caught in a cycle near ({pos[0]:.6g}, {pos[1]:.6g}): it has flown "
                               f"{flown_len:.6g}, 3 times its length budget, without reaching the goal")
        per = scenario.field.route_exposure(plan, per_threat=True)
        i = int(np.argmax(per))
        if i != current:
            left = math.hypot(*(goal - pos))
            budget = length_budget * left if max_length is None else max(max_length - flown_len, left * (1 + 1e-9))
            plan = single_threat_plan(scenario, i, pos, goal, budget, warm=plan)
            current, replans = i, replans + 1
            dominant.append(scenario.threats[i].id)
        passed, new, plan = _advance(plan, dl)
        for q in (*passed, new):
            flown_len += math.hypot(*(q - pos))
            pos = q
            flown.append(pos.copy())
    flown.append(goal.copy())
    return np.array(flown), MinimaxInfo(dl, steps, replans, tuple(dominant))
