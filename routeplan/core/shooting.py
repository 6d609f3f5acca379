r"""The shooting method of seed Sec. 5.3: Euler equations as two-point boundary value problems.

Single radar at the origin, start at polar :math:`(R_o, 0)`, goal at
:math:`(R_f, \theta_f)`. The augmented functional (5.11),
:math:`J_A = \int (R^{-4} + \lambda)\sqrt{\dot R^2 + R^2}\, d\theta`, has the Euler equation
(5.12)–(5.13)

.. math::

    \ddot R = -\frac{3R^2 - \lambda R^6 + 2\dot R^2 - 2\lambda R^4 \dot R^2}{R + \lambda R^5},

which is :math:`\ddot R = -3R - 2\dot R^2/R` for :math:`\lambda = 0` (the first integral
:math:`(\dot R^2 + R^2)^{-1/2} R^{-2} = C` of Eq. 5.4, differentiated). The seed prints
(5.5) without the square on :math:`\dot R` and (5.7), (5.13) without the minus sign;
its unnumbered equation before (5.12) is right (``docs/errata.md``). For a given λ the missing initial slope
:math:`\dot R(0)` is found by shooting: ``scipy.integrate.solve_ivp`` (DOP853, exposure
and length integrated alongside as extra states) inside a bracketing root finder
(``scipy.optimize.brentq``) on :math:`R(\theta_f) - R_f`. :class:`PolarFrame` and
:func:`shoot_polar` do the same for any threat field, in polar form about an origin.
The multiplier for a prescribed length is found in :mod:`routeplan.analysis.shooting`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from ..errors import InputError, NoOptimumError
from .analytic.checks import check_angle, check_positive
from .analytic.single_radar import single_radar

__all__ = ["ShootingSolution", "shoot_single_radar", "integrate_single_radar", "shoot_polar", "PolarFrame",
           "polar_field", "polar_rhs", "newton_slope_price"]


@dataclass(frozen=True)
class ShootingSolution:
    """An extremal R(θ) of Eq. (5.11) for one multiplier λ.

    Attributes
    ----------
    theta, radius, slope : ndarray
        Samples of θ, R(θ) and dR/dθ along the path.
    cost : float
        Exposure ∫ sqrt(Ṙ² + R²) / R⁴ dθ (Eq. 5.10a), integrated with the ODE.
    length : float
        Path length (Eq. 5.10b).
    price : float
        The Lagrange multiplier λ, the price of length.
    r0, rf, theta_f : float
        The problem.
    """

    theta: np.ndarray
    radius: np.ndarray
    slope: np.ndarray
    cost: float
    length: float
    price: float
    r0: float
    rf: float
    theta_f: float

    @property
    def lam(self) -> float:
        """Alias of :attr:`price` (the name of releases before 0.2)."""
        return self.price

    def points(self):
        """Cartesian points (radar at the origin, start on +x), shape (n, 2)."""
        return np.column_stack([self.radius * np.cos(self.theta), self.radius * np.sin(self.theta)])


def _rhs(price):
    def f(theta, y):
        r, rd = y[0], y[1]
        ds = np.sqrt(rd * rd + r * r)
        r4 = r ** 4
        # Eq. (5.13) with the sign of the seed's unnumbered equation before it (the printed
        # (5.7) and (5.13) drop the minus; docs/errata.md)
        rdd = -(3 * r * r - price * r ** 6 + 2 * rd * rd - 2 * price * r4 * rd * rd) / (r + price * r ** 5)
        return np.array([rd, rdd, ds / r4, ds])

    return f


def integrate_single_radar(r0, slope, theta_f, price, dense=False):
    def small(theta, y):
        return y[0] - 1e-3 * r0

    def large(theta, y):
        return y[0] - 1e6 * r0

    def legendre(theta, y):  # 1 + price R^4 -> 0: the ODE is singular there (Prop. 5.3.1)
        return 1.0 + price * y[0] ** 4 - 1e-9 if price < 0 else 1.0

    small.terminal = large.terminal = legendre.terminal = True
    return solve_ivp(_rhs(price), (0.0, theta_f), [r0, slope, 0.0, 0.0], method="DOP853", rtol=1e-12,
                     atol=1e-14 * r0, events=(small, large, legendre), dense_output=dense)


def _miss(r0, rf, theta_f, price):
    def miss(slope):
        sol = integrate_single_radar(r0, slope, theta_f, price)
        if sol.status == -1:  # the integrator gave up (a singular extremal)
            return -rf
        if sol.status == 1:  # ran into the radar, off to infinity or into 1 + price R^4 = 0
            return -rf if sol.t_events[0].size else 1e6 * r0
        return sol.y[0, -1] - rf

    return miss


def shoot_single_radar(r0, rf, theta_f, price=0.0, slope_guess=None):
    """Extremal of Eq. (5.11) through the shooting method, for a given multiplier λ.

    Parameters
    ----------
    r0, rf : float
        Start and goal ranges from the radar.
    theta_f : float
        Angle between them (radians), 0 < θ_f < π.
    price : float
        Lagrange multiplier λ of the length (0: the unconstrained problem, Eq. 5.5).
    slope_guess : float or None
        Starting guess of Ṙ(0) (default: the closed form's R_o cot φ when it exists,
        else 0).

    Returns
    -------
    ShootingSolution

    Raises
    ------
    NoOptimumError
        When no extremal is found, or when λ < 0 violates Legendre's condition
        1 + λ R⁴ >= 0 at the end points (Proposition 5.3.1).

    Notes
    -----
    For λ < 0 (loitering) give ``slope_guess``: the integration is singular where
    1 + λR⁴ = 0, and the bracket search starts from the guess
    (:func:`single_radar_with_length` takes it from the direct method).

    Examples
    --------
    >>> import math
    >>> from routeplan.shooting import shoot_single_radar
    >>> round(shoot_single_radar(1.0, 10.0, math.radians(10)).cost, 10)  # closed form 0.3330446999
    0.3330446999
    """
    r0 = check_positive(r0, "r0")
    rf = check_positive(rf, "rf")
    theta_f = check_angle(theta_f, "theta_f", 0.0, math.pi)
    if theta_f == 0.0 or theta_f == math.pi:
        raise InputError("theta_f must be strictly between 0 and pi for the polar form R(theta)")
    price = float(price)
    if price < 0 and 1.0 + price * max(r0, rf) ** 4 < 0:
        raise NoOptimumError(f"lambda = {price:g} violates Legendre's condition 1 + lambda R^4 >= 0 at the end "
                             "points already (Proposition 5.3.1): no extremal is a minimum")
    if slope_guess is None:
        try:
            sol = single_radar(r0, rf, theta_f)
            slope_guess = r0 / math.tan(sol.phi)
        except NoOptimumError:
            slope_guess = 0.0
    miss = _miss(r0, rf, theta_f, price)
    lo = hi = float(slope_guess)
    f_lo = f_hi = miss(lo)
    step = 0.05 * r0 + 0.05 * abs(lo)
    for _ in range(60):  # expand a bracket around the guess
        if f_lo * f_hi <= 0:
            break
        lo, hi = lo - step, hi + step
        f_lo, f_hi = miss(lo), miss(hi)
        step *= 1.5
    else:
        raise NoOptimumError(f"no extremal from R_o = {r0:g} to R_f = {rf:g} over {math.degrees(theta_f):g} deg "
                             f"for lambda = {price:g} (the shooting found no sign change)")
    slope = brentq(miss, lo, hi, xtol=1e-15 * max(1.0, abs(lo), abs(hi)), rtol=1e-15, maxiter=200)
    out = integrate_single_radar(r0, slope, theta_f, price, dense=True)
    th = np.linspace(0.0, theta_f, 401)
    y = out.sol(th)
    if price < 0 and np.any(1.0 + price * y[0] ** 4 < 0):
        raise NoOptimumError(f"the extremal for lambda = {price:g} violates Legendre's condition 1 + lambda R^4 >= 0 "
                             "(Proposition 5.3.1): it is not a minimum", bound=None)
    return ShootingSolution(th, y[0], y[1], float(out.y[2, -1]), float(out.y[3, -1]), price, r0, rf, theta_f)


def polar_field(sites, powers, laws, price):
    """G(x) = Σ α / r^k + λ and its gradient, for points x of shape (2,)."""

    def g(x):
        d = x[None, :] - sites
        r2 = (d * d).sum(axis=1)
        val = powers / r2 ** (laws / 2.0)
        grad = (-(laws * val / r2)[:, None] * d).sum(axis=0)
        return float(val.sum()) + price, grad

    return g


def polar_rhs(field, origin):
    r"""Euler equation of ∫ G(θ, R) sqrt(Ṙ² + R²) dθ in polar form about ``origin``.

    :math:`\ddot R = \frac{\dot R^2 + R^2}{R^2}\Big(\frac{G_R}{G}R^2 + R - \frac{G_\theta}{G}\dot R\Big)
    + \frac{\dot R^2}{R}`, which is :math:`\ddot R = -3R - 2\dot R^2/R` for one radar at the
    origin (G = R⁻⁴), Eq. (5.5) corrected.
    """

    def f(theta, y):
        r, rd = y[0], y[1]
        c, s = math.cos(theta), math.sin(theta)
        x = origin + r * np.array([c, s])
        g, grad = field(x)
        g_r = grad[0] * c + grad[1] * s
        g_t = r * (grad[1] * c - grad[0] * s)
        ds2 = rd * rd + r * r
        rdd = ds2 / (r * r) * (g_r / g * r * r + r - g_t / g * rd) + rd * rd / r
        return np.array([rd, rdd, math.sqrt(ds2), math.sqrt(ds2)])

    return f


class PolarFrame:
    """A two-point problem in polar form about ``origin``: start on +x, goal at +θ_f."""

    def __init__(self, sites, powers, start, goal, origin, laws):
        sites = np.asarray(sites, float).reshape(-1, 2)
        self.powers = np.asarray(powers, float).reshape(-1)
        self.laws = np.full(len(sites), 4.0) if laws is None else np.asarray(laws, float).reshape(-1)
        self.origin = sites[0] if origin is None else np.asarray(origin, float)
        a, b = np.asarray(start, float) - self.origin, np.asarray(goal, float) - self.origin
        self.r0, self.rf = math.hypot(*a), math.hypot(*b)
        self.a0 = math.atan2(a[1], a[0])
        dth = math.remainder(math.atan2(b[1], b[0]) - self.a0, 2.0 * math.pi)
        if not (self.r0 > 0 and self.rf > 0) or not 1e-12 < abs(dth) < math.pi - 1e-12:
            raise InputError("start and goal must be seen from the origin at an angle strictly between 0 and pi")
        self.sgn = 1.0 if dth > 0 else -1.0
        rot = np.array([[math.cos(self.a0), math.sin(self.a0)], [-math.sin(self.a0), math.cos(self.a0)]])
        self.local = (sites - self.origin) @ rot.T
        self.local[:, 1] *= self.sgn
        self.theta_f = abs(dth)

    def straight_slope(self):
        """dR/dθ at the start of the straight segment."""
        bx, by = self.rf * math.cos(self.theta_f), self.rf * math.sin(self.theta_f)
        return self.r0 * (bx - self.r0) / by

    def slope_of(self, points):
        """dR/dθ at the start of a route given in the original coordinates (a cubic fit
        of R(θ) through its first waypoints)."""
        p = np.asarray(points, float)[:6] - self.origin
        ang = np.unwrap(np.arctan2(p[:, 1], p[:, 0]) - self.a0) * self.sgn
        ang -= ang[0]
        coef = np.polyfit(ang, np.hypot(p[:, 0], p[:, 1]), min(3, len(p) - 2))
        return float(np.polyval(np.polyder(coef), 0.0))

    def to_points(self, theta, radius):
        """Polar samples (θ from the start's direction, R) → points in the original frame."""
        x, y = radius * np.cos(theta), self.sgn * radius * np.sin(theta)
        c, s = math.cos(self.a0), math.sin(self.a0)
        return np.column_stack([c * x - s * y, s * x + c * y]) + self.origin

    def integrate(self, slope, price, dense=False):
        r0, local = self.r0, self.local
        field = polar_field(local, self.powers, self.laws, float(price))

        def small(theta, y):
            return y[0] - 1e-3 * r0

        def large(theta, y):
            return y[0] - 1e6 * r0

        def steep(theta, y):  # dR/dtheta blowing up
            return abs(y[1]) - 1e4 * max(r0, y[0])

        def near(theta, y):  # the extremal dives into a threat
            x = y[0] * np.array([math.cos(theta), math.sin(theta)])
            return float(np.min(np.hypot(*(local - x).T))) - 1e-3 * r0

        small.terminal = large.terminal = steep.terminal = near.terminal = True
        return solve_ivp(polar_rhs(field, np.zeros(2)), (0.0, self.theta_f), [r0, slope, 0.0, 0.0],
                         method="DOP853", rtol=1e-12, atol=1e-14 * r0, events=(small, large, steep, near),
                         dense_output=dense)

    def solution(self, slope, price):
        """The ShootingSolution of one shot (exposure integrated without the λ term)."""
        out = self.integrate(slope, price, dense=True)
        th = np.linspace(0.0, self.theta_f, 401)
        y = out.sol(th)
        field = polar_field(self.local, self.powers, self.laws, 0.0)

        def exposure_rate(theta, _y):
            yy = out.sol(theta)
            x = yy[0] * np.array([math.cos(theta), math.sin(theta)])
            return [field(x)[0] * math.sqrt(yy[0] ** 2 + yy[1] ** 2)]

        cost = float(solve_ivp(exposure_rate, (0.0, self.theta_f), [0.0], method="DOP853", rtol=1e-12,
                               atol=1e-16).y[0, -1])
        return ShootingSolution(th, y[0], y[1], cost, float(out.y[3, -1]), float(price), self.r0, self.rf,
                                self.theta_f)


def shoot_polar(sites, powers, start, goal, origin=None, laws=None, price=0.0, slope_guess=None):
    """Extremal of ∫ (Σ α_i / r_i^k + λ) ds between two points, by shooting in polar form.

    The n-threat generalisation of Eqs. (5.12)–(5.13) and of the two-radar equations
    (6.20), (6.25): the path is R(θ) about ``origin``, and its Euler equation is derived
    for any threat field G (see :func:`polar_rhs`).

    Parameters
    ----------
    sites : array_like, shape (N, 2)
    powers : array_like, shape (N,)
    start, goal : array_like, shape (2,)
        Seen from ``origin`` at an angle strictly between 0 and π.
    origin : array_like or None
        Pole of the polar coordinates (default: the first site).
    laws : array_like or None
        Range exponents (default 4: radars).
    price : float
        Length price λ (Lagrange multiplier of a length constraint).
    slope_guess : float or None
        Guess of dR/dθ at the start (default: that of the straight segment).

    Returns
    -------
    ShootingSolution
        ``theta`` is measured from the start's direction about ``origin``; ``cost`` is
        the exposure ∫ Σ α_i / r_i^k ds (without the λ term), ``length`` the length.

    Examples
    --------
    >>> import math
    >>> from routeplan.shooting import shoot_polar
    >>> th = math.radians(45)
    >>> twin = shoot_polar([[0, 0], [0, 0]], [1, 1], (1, 0), (math.cos(th), math.sin(th)))
    >>> round(twin.cost, 6)  # two radars at the origin: twice the single-radar 0.615920
    1.231839
    """
    frame = PolarFrame(sites, powers, start, goal, origin, laws)
    r0, rf = frame.r0, frame.rf
    if slope_guess is None:
        slope_guess = frame.straight_slope()

    def miss(slope):
        sol = frame.integrate(slope, price)
        if sol.status != 0:
            return 1e6 * r0 if sol.status == 1 and sol.t_events[1].size else -rf
        return sol.y[0, -1] - rf

    lo = hi = float(slope_guess)
    f_lo = f_hi = miss(lo)
    step = 0.05 * r0 + 0.05 * abs(lo)
    for _ in range(60):
        if f_lo * f_hi <= 0 or abs(f_lo) <= 1e-10 * rf:
            break
        lo, hi = lo - step, hi + step
        f_lo, f_hi = miss(lo), miss(hi)
        step *= 1.5
    else:
        raise NoOptimumError("the polar shooting found no extremal (no sign change of the end-point miss)")
    if abs(f_lo) <= 1e-10 * rf:
        slope = lo
    elif f_hi == 0:
        slope = hi
    else:
        slope = brentq(miss, lo, hi, xtol=1e-15 * max(1.0, abs(lo), abs(hi)), rtol=1e-15, maxiter=200)
    return frame.solution(slope, price)


def newton_slope_price(frame, slope, price, length, max_iter=30):
    """Solve R(θ_f) = R_f and length = ``length`` for (Ṙ(0), λ) by Newton's method."""
    x = np.array([slope, price], float)
    scale = np.array([frame.rf, length])

    def residual(v):
        sol = frame.integrate(v[0], v[1])
        if sol.status != 0:
            return None
        return np.array([sol.y[0, -1] - frame.rf, sol.y[3, -1] - length])

    f = residual(x)
    for _ in range(max_iter):
        if f is None:
            return None
        if np.abs(f / scale).max() <= 1e-13:
            return x
        jac = np.empty((2, 2))
        for k, h in enumerate((1e-7 * (1.0 + abs(x[0])), 1e-7 * (abs(x[1]) + 1e-6))):
            e = np.zeros(2)
            e[k] = h
            fp, fm = residual(x + e), residual(x - e)
            if fp is None or fm is None:
                return None
            jac[:, k] = (fp - fm) / (2 * h)
        try:
            step = np.linalg.solve(jac, -f)
        except np.linalg.LinAlgError:
            return None
        t = 1.0
        while True:
            f_new = residual(x + t * step)
            if f_new is not None and np.abs(f_new / scale).max() < np.abs(f / scale).max():
                break
            t *= 0.5
            if t < 1e-3:
                return None
        x, f = x + t * step, f_new
    return None


