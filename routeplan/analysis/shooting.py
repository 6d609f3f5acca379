"""Extremals of prescribed length by shooting (seed Secs. 5.3.2, 6.2): the multiplier λ found.

The shooting solvers themselves (:mod:`routeplan.core.shooting`) take λ as given; here
λ is found for a prescribed length l, for one radar (:func:`single_radar_with_length`)
and for any threat field (:func:`polar_with_length`), started from the direct method
of :mod:`routeplan.planning.fixed_length` (and, for a field, from the planner's route).
This module also re-exports the solvers, so that ``routeplan.shooting`` is the one
place to import shooting from.

For a prescribed length the multiplier is found by an outer root search on the
extremal's length (monotone in λ, Fig. 5.8), in log λ for λ > 0, every shot
warm-started from the previous one (continuation in λ). ``scipy.integrate.solve_bvp``
with λ as a free parameter was tried first: from a short starting path it exceeded its
mesh on long loops (θ_f = 130°, l = 12.67), where the continuation in λ converges.

Existence (Sec. 5.3.2.1): lengths below |AB| are impossible (Remark 5.3.1); for
θ_f < 60° lengths beyond the unconstrained optimum l* need λ < 0 (the path loiters),
bounded by Legendre's condition 1 + λ R⁴ ≥ 0 (Proposition 5.3.1). There the direct
method gives λ and the initial slope, and Newton's method on (Ṙ(0), λ) polishes both;
an extremal that violates Legendre's condition raises :class:`NoOptimumError`.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.optimize import brentq

from ..core.analytic.checks import check_angle, check_positive
from ..core.analytic.single_radar import single_radar
from ..core.polyline import polyline_length
from ..core.shooting import (
    PolarFrame,
    ShootingSolution,
    integrate_single_radar,
    newton_slope_price,
    shoot_polar,
    shoot_single_radar,
)
from ..errors import InputError, NoOptimumError
from ..model import Constraints, RouteplanWarning, Scenario, Threat
from ..planner import plan
from ..planning.fixed_length import fixed_length_route

__all__ = ["ShootingSolution", "shoot_single_radar", "single_radar_with_length", "shoot_polar", "polar_with_length"]


def single_radar_with_length(r0, rf, theta_f, length, price_guess=None):
    """Minimum-exposure path of prescribed length past one radar (Sec. 5.3.2).

    Parameters
    ----------
    r0, rf, theta_f : float
        The problem (θ_f in radians, 0 < θ_f < π).
    length : float
        Required path length l (Eq. 5.10b).
    price_guess : float or None
        Unused; kept for symmetry with :func:`shoot_single_radar`.

    Returns
    -------
    ShootingSolution
        With ``price`` the multiplier that meets the length.

    Raises
    ------
    ValueError
        For ``length`` below the straight distance |AB| (Remark 5.3.1).
    NoOptimumError
        When no extremal is found.

    Notes
    -----
    Above the optimal length l* (θ_f < 60°) the multiplier is negative: the path
    loiters. There the direct method with the length as an equality constraint
    (:func:`routeplan.fixed_length.fixed_length_route`) gives the multiplier and the
    initial heading, and the shooting polishes both; a length whose route violates
    Legendre's condition (Prop. 5.3.1) raises :class:`NoOptimumError`.

    Examples
    --------
    >>> import math
    >>> from routeplan.shooting import single_radar_with_length
    >>> s = single_radar_with_length(1.0, 1.0, math.radians(45), 1.0)  # l* = 1.3229
    >>> round(s.length, 9), round(s.cost, 6), round(s.price, 4)
    (1.0, 0.633895, 0.1722)
    """
    r0 = check_positive(r0, "r0")
    rf = check_positive(rf, "rf")
    theta_f = check_angle(theta_f, "theta_f", 0.0, math.pi)
    length = check_positive(length, "length")
    chord = math.sqrt(r0 * r0 + rf * rf - 2 * r0 * rf * math.cos(theta_f))
    if length <= chord * (1 + 1e-12):
        raise InputError(f"length {length:g} is not longer than the straight distance |AB| = {chord:.10g}: "
                         "no path of that length exists (Remark 5.3.1)")
    warm = {"slope": None}

    def length_at(price):
        sol = shoot_single_radar(r0, rf, theta_f, price, slope_guess=warm["slope"])
        warm["slope"] = float(sol.slope[0])
        return sol

    # the optimal length decreases as the price of length grows (Fig. 5.8)
    unconstrained = theta_f < math.pi / 3
    l_star = length_at(0.0).length if unconstrained else math.inf
    if abs(length - l_star) <= 1e-12 * length:
        return length_at(0.0)
    if length < l_star:  # lambda > 0: bracket in log(lambda)
        lo, hi = -12.0, 2.0
        while length_at(math.exp(hi)).length > length:
            hi += 2.0
            if hi > 60:
                raise NoOptimumError(f"no extremal as short as {length:g} found")
        warm["slope"] = None
        while length_at(math.exp(lo)).length < length:
            lo -= 4.0
            if lo < -80:
                raise NoOptimumError(f"no extremal as long as {length:g} found")
        u = brentq(lambda v: length_at(math.exp(v)).length - length, lo, hi, xtol=1e-13, rtol=1e-14)
        price = math.exp(u)
    else:  # loitering, lambda < 0, bounded by Legendre's condition (Proposition 5.3.1)
        price = _loitering_multiplier(r0, rf, theta_f, length, warm)
        # near lambda_c two extremals merge (the end-point miss has a double root in the
        # slope), so the solution is the one Newton's method found, not a new bracket
        out = integrate_single_radar(r0, warm["slope"], theta_f, price, dense=True)
        th = np.linspace(0.0, theta_f, 401)
        y = out.sol(th)
        if np.any(1.0 + price * y[0] ** 4 <= 0):
            raise NoOptimumError(f"the extremal of length {length:g} violates Legendre's condition "
                                 "(Proposition 5.3.1)")
        return ShootingSolution(th, y[0], y[1], float(out.y[2, -1]), float(out.y[3, -1]), price, r0, rf, theta_f)
    sol = length_at(price)
    if abs(sol.length - length) > 1e-8 * length:
        raise NoOptimumError(f"the extremal for lambda = {price:g} has length {sol.length:.10g}, not {length:g}")
    return sol



def _loitering_multiplier(r0, rf, theta_f, length, warm):
    """λ < 0 of the extremal of prescribed ``length`` > l*: guess from the direct method,
    then Newton on (Ṙ(0), λ) for the shooting's end point and length."""
    seed = single_radar(r0, rf, theta_f).points(257)
    scn = Scenario([Threat("radar", (0.0, 0.0))], seed[0], seed[-1], bounds=(-1e9, -1e9, 1e9, 1e9))
    l_star = single_radar(r0, rf, theta_f).length
    direct = _direct_guess(scn, seed, l_star, length)
    frame = PolarFrame([[0.0, 0.0]], [1.0], (r0, 0.0), (rf * math.cos(theta_f), rf * math.sin(theta_f)),
                        None, None)
    warm["slope"] = frame.slope_of(direct.waypoints)
    # Newton on (Ṙ(0), λ) for R(θ_f) = R_f and the length: λ(l) turns at λ_c, so no
    # bracket in λ alone is safe near it, while this 2 x 2 system stays regular
    x = newton_slope_price(frame, warm["slope"], direct.price, length)
    if x is None:
        raise NoOptimumError(f"the shooting found no loitering extremal of length {length:g} near the direct "
                             f"method's (lambda {direct.price:.6g})")
    warm["slope"] = float(x[0])
    return float(x[1])



def _direct_guess(scn, route, l0, length, points=None):
    """The direct method's route of ``length``, continued from ``route`` (length ``l0``)
    in steps of at most 15 % (:func:`routeplan.fixed_length.fixed_length_route`)."""
    steps = max(1, math.ceil(abs(length - l0) / (0.15 * l0)))
    direct = None
    for v in np.linspace(l0, length, steps + 1)[1:]:
        direct = fixed_length_route(scn, route if direct is None else direct.waypoints, float(v), points=points,
                                    price=None if direct is None else direct.price)
        if not (direct.converged and direct.minimum):
            raise NoOptimumError(f"the direct method found no minimum of length {v:g} (on the way to {length:g}): "
                                 "Legendre's or the second-order condition fails (Proposition 5.3.1)")
    return direct



def polar_with_length(sites, powers, start, goal, length, origin=None, laws=None, points=257):
    """Least-exposure extremal of prescribed length for any threat field (Eqs. 5.12-5.13,
    6.25): shooting in polar form on (Ṙ(0), λ), started from the direct method.

    The direct method (:func:`routeplan.fixed_length.fixed_length_route`, continued
    from the planner's unconstrained route) gives the multiplier and the initial
    heading; Newton's method on the two end conditions R(θ_f) = R_f and L = ``length``
    then polishes them. This covers shorter (λ > 0) and longer (loitering, λ < 0)
    routes alike, and the two-radar problem with any power ratio α.

    Parameters
    ----------
    sites, powers, start, goal, origin, laws
        As for :func:`shoot_polar`.
    length : float
        Prescribed length, longer than |start − goal|.
    points : int
        Waypoints of the direct-method guess.

    Returns
    -------
    ShootingSolution
        With ``price`` the multiplier that meets the length.

    Raises
    ------
    ValueError
        For a length not longer than the straight line (Remark 5.3.1).
    NoOptimumError
        When the direct method finds no minimum of that length (Prop. 5.3.1) or the
        shooting does not converge from it.

    References
    ----------
    Hebert (2001), Eqs. (5.10)-(5.13), (6.20), (6.25).

    Examples
    --------
    >>> import math
    >>> from routeplan.shooting import polar_with_length
    >>> th = math.radians(45)
    >>> s = polar_with_length([[0, 0]], [1], (1, 0), (math.cos(th), math.sin(th)), 1.0)
    >>> round(s.cost, 6), round(s.price, 4)   # as single_radar_with_length
    (0.633895, 0.1722)
    """
    frame = PolarFrame(sites, powers, start, goal, origin, laws)
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    chord = math.hypot(*(goal - start))
    length = float(length)
    if not (math.isfinite(length) and length > chord * (1 + 1e-12)):
        raise InputError(f"length {length:g} is not longer than the straight distance {chord:.10g} (Remark 5.3.1)")
    kinds = ["radar" if k == 4 else "passive" for k in frame.laws]
    threats = [Threat(f"T{i}", p, float(w), kind)
               for i, (p, w, kind) in enumerate(zip(np.asarray(sites, float).reshape(-1, 2), frame.powers, kinds))]
    span = max(frame.r0, frame.rf, length)
    lo, hi = np.minimum(start, goal) - 4 * span, np.maximum(start, goal) + 4 * span
    with warnings.catch_warnings():  # coincident sites merge, as intended
        warnings.simplefilter("ignore", RouteplanWarning)
        scn = Scenario(threats, start, goal, bounds=(lo[0], lo[1], hi[0], hi[1]))
    # the planner's route within the length (the direct method with the length price):
    # at the length when the limit binds, else the unconstrained optimum, continued from there
    route = plan(scn.replace(constraints=Constraints(max_length=length)), tol=1e-7).waypoints
    l0 = polyline_length(route)
    direct = _direct_guess(scn, route, l0, length, points)
    x = newton_slope_price(frame, frame.slope_of(direct.waypoints), direct.price, length)
    if x is None:
        raise NoOptimumError(f"the shooting did not converge to the extremal of length {length:g} "
                             f"(direct method: lambda {direct.price:.6g})")
    return frame.solution(x[0], x[1])
