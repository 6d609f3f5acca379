"""Routes of a prescribed length: the direct method with an equality constraint (Eq. 5.10).

Minimise the exact exposure J(w) of a polyline subject to L(w) = ℓ. Each interior
waypoint moves only along a fixed normal of a reference route (one unknown per
waypoint: sliding along the route changes nothing and would make the problem
singular). Newton's method on the optimality system

    ∇J + μ ∇L = 0,    L − ℓ = 0,

with the tridiagonal Hessian of J + μL from central differences of the exact gradient
(3 colours), converges in a few steps from a nearby route. The multiplier μ is the
length price of Eq. (5.11): dJ*/dℓ = −μ. μ < 0 means loitering, and the route is a
minimum only while G(x) + μ > 0 along it (Legendre's condition, Prop. 5.3.1), which is
checked. Obstacles are not handled here (the callers check the route).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_banded

from ..core.exposure import (
    route_exposure,
)
from ..core.geometry import inside_bounds, route_is_clear
from ..core.polyline import length_and_grad, polyline_length, resample
from ..errors import InputError, NoRouteError
from .results import Status

__all__ = ["FixedLengthResult", "fixed_length_route", "LengthCurve"]


@dataclass(frozen=True)
class FixedLengthResult:
    """A route of prescribed length.

    Attributes
    ----------
    waypoints : ndarray, shape (M, 2)
    exposure, length : float
        Exact, from the waypoints.
    price : float
        The multiplier μ (dJ/dℓ = −μ; negative when the route loiters).
    status : Status
        ``CONVERGED`` when Newton's method met its tolerance, else ``ITERATION_LIMIT``.
    minimum : bool
        Legendre's condition G + μ > 0 holds along the route (Prop. 5.3.1) and the
        reduced Hessian is positive definite: a local minimum.
    nit : int
    """

    waypoints: np.ndarray
    exposure: float
    length: float
    price: float
    status: Status
    minimum: bool
    nit: int

    @property
    def success(self) -> bool:
        """True when Newton's method met its tolerance."""
        return self.status == Status.CONVERGED

    @property
    def converged(self) -> bool:
        """Alias of :attr:`success`."""
        return self.success


def _normals(w):
    t = np.zeros_like(w)
    t[1:-1] = w[2:] - w[:-2]
    t /= np.maximum(np.hypot(t[:, 0], t[:, 1]), 1e-300)[:, None]
    return np.column_stack([-t[:, 1], t[:, 0]])


class _Offsets:
    """Exposure and length of ``ref + s · normals`` as functions of the offsets s."""

    def __init__(self, ref, threats):
        self.ref, self.nv = ref, _normals(ref)
        self.threats = threats

    def points(self, s):
        w = self.ref.copy()
        w[1:-1] += s[:, None] * self.nv[1:-1]
        return w

    def grads(self, s):
        w = self.points(s)
        e, g = self.threats.route_exposure_and_grad(w)
        ln, gl = length_and_grad(w)
        return e, ln, (g * self.nv).sum(1)[1:-1], (gl * self.nv).sum(1)[1:-1]

    def hessian(self, s, price, h):
        """Tridiagonal Hessian of J + μL in s (banded storage, 3 × n)."""
        n = len(s)
        ab = np.zeros((3, n))
        for c in range(3):
            e = np.zeros(n)
            e[c::3] = h
            gp = self.grads(s + e)
            gm = self.grads(s - e)
            d = ((gp[2] + price * gp[3]) - (gm[2] + price * gm[3])) / (2 * h)
            idx = np.arange(c, n, 3)
            ab[1, idx] = d[idx]
            up = idx[idx >= 1]
            ab[0, up] = d[up - 1]          # H[k-1, k]
            low = idx[idx + 1 < n]
            ab[2, low] = d[low + 1]        # H[k+1, k]
        sym = 0.5 * (ab[0, 1:] + ab[2, :-1])
        ab[0, 1:], ab[2, :-1] = sym, sym
        return ab


def fixed_length_route(scenario, seed, length, points=None, price=None, tol=1e-12, maxiter=40):
    """Least-exposure route of exactly ``length`` near ``seed``.

    Parameters
    ----------
    scenario : Scenario
        Threats and endpoints (``seed`` must run from start to goal).
    seed : array_like, shape (K, 2)
        A nearby route, e.g. the optimum at a neighbouring length. A straight one (no
        length gradient across it, :data:`STRAIGHT`) is first bent to ``length``, as
        ``A sin(π τ)`` on the side of the lower exposure.
    length : float
        Prescribed length ℓ, longer than |start − goal| (Remark 5.3.1).
    points : int or None
        Waypoints (default: as many as ``seed``); the seed is respaced evenly.
    price : float or None
        Starting multiplier (default: the least-squares one at the seed).
    tol : float
        Newton stops when the offsets move less than ``tol`` × the route length and the
        length is met to ``tol`` (relative).
    maxiter : int

    Returns
    -------
    FixedLengthResult

    Raises
    ------
    ValueError
        For a length not longer than the straight line.

    References
    ----------
    Hebert (2001), Eqs. (5.10)-(5.11) (length-constrained problem and its multiplier),
    Prop. 5.3.1 (Legendre's condition, critical multiplier).

    Examples
    --------
    >>> import numpy as np
    >>> from routeplan import load_scenario
    >>> from routeplan.analytic import single_radar
    >>> scn = load_scenario("scenarios/single_radar_45.yaml")
    >>> seed = single_radar(1.0, 1.0, np.radians(45)).points(65)
    >>> r = fixed_length_route(scn, seed, 1.4)        # longer than l* = 1.3229: loitering
    >>> round(r.length, 12), r.price < 0, r.minimum
    (1.4, True, True)
    """
    seed = np.asarray(seed, float)
    chord = math.hypot(*(seed[-1] - seed[0]))
    if not (math.isfinite(length) and length > chord):
        raise InputError(f"length must exceed the straight distance {chord:.10g} (Remark 5.3.1), got {length!r}")
    n = points or len(seed)
    ref = resample(seed, n)
    threats = scenario.field
    off = _Offsets(ref, threats)
    s = np.zeros(n - 2)
    e, ln, gj, gl = off.grads(s)
    if not np.linalg.norm(gl) > STRAIGHT:  # no length gradient to follow: bend the seed first
        s = _bent(off, length)
        e, ln, gj, gl = off.grads(s)
    glgl = float(gl @ gl)
    if price is not None:
        price = float(price)
    else:  # least squares; a straight seed has no length gradient across it
        price = -float(gj @ gl) / glgl if glgl > 0 else 0.0
    h = 1e-6 * ln / n
    converged, nit = False, 0

    def residual(e_, ln_, gj_, gl_, mu_):
        return float(np.linalg.norm(gj_ + mu_ * gl_) / max(abs(e_), 1e-300) * ln_ + abs(ln_ - length) / length)

    res = residual(e, ln, gj, gl, price)
    for nit in range(1, maxiter + 1):
        ab = off.hessian(s, price, h)
        r = gj + price * gl
        c = ln - length
        try:
            u = solve_banded((1, 1), ab, r)
            v = solve_banded((1, 1), ab, gl)
        except (np.linalg.LinAlgError, ValueError):
            break
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            denom = gl @ v
            dprice = (c - gl @ u) / denom
        if not (np.isfinite(denom) and denom != 0 and np.isfinite(dprice)):
            break
        ds = -u - dprice * v
        t = 1.0
        for _ in range(30):  # shorten the step until the optimality residual drops
            s_new, price_new = s + t * ds, price + t * dprice
            e_n, ln_n, gj_n, gl_n = off.grads(s_new)
            res_n = residual(e_n, ln_n, gj_n, gl_n, price_new)
            if np.isfinite(res_n) and (res_n < res or res_n < 1e-13):
                break
            t *= 0.5
        else:
            break
        step = float(np.abs(t * ds).max())
        s, price, e, ln, gj, gl, res = s_new, price_new, e_n, ln_n, gj_n, gl_n, res_n
        if step <= tol * ln and abs(ln - length) <= tol * length:
            converged = True
            break
    w = off.points(s)
    minimum = converged and _is_minimum(off, s, price, h, w, threats)
    return FixedLengthResult(w, float(route_exposure(w, threats)), polyline_length(w), float(price),
                             Status.CONVERGED if converged else Status.ITERATION_LIMIT, bool(minimum), nit)


STRAIGHT = 1e-6
"""A seed whose length gradient across it is below this (a straight line, or within
about this angle of one) is bent before Newton's method starts: at a straight route
the length constraint has no gradient, so the multiplier cannot be found (a kink of
1e-100 made it 1e100 and the step overflow)."""


def _bent(off, length):
    """Offsets ``A sin(π τ)`` (τ the arc-length fraction along the seed) of the length
    ``length``, on the side of the lower exposure."""
    from scipy.optimize import brentq

    w = off.ref
    tau = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(w, axis=0).T))])
    bump = np.sin(np.pi * tau / tau[-1])[1:-1]

    def excess(a):
        return polyline_length(off.points(a * bump)) - length

    hi = tau[-1]
    while excess(hi) < 0:  # the bump's length grows without bound with its height
        hi *= 2.0
    a = brentq(excess, 0.0, hi, xtol=1e-15 * tau[-1], rtol=1e-15)
    sides = [side * a * bump for side in (1.0, -1.0)]
    return min(sides, key=lambda s: route_exposure(off.points(s), off.threats))


def _is_minimum(off, s, price, h, w, threats):
    """Legendre's condition along the route and a positive-definite reduced Hessian."""
    mid = 0.5 * (w[1:] + w[:-1])
    if (threats.density(mid) + price).min() <= 0:
        return False
    ab = off.hessian(s, price, h)
    n = ab.shape[1]
    dense = np.diag(ab[1]) + np.diag(ab[0, 1:], 1) + np.diag(ab[2, :-1], -1)
    gl = off.grads(s)[3]
    q, _ = np.linalg.qr(np.column_stack([gl, np.eye(n)[:, : n - 1]]))
    z = q[:, 1:]  # basis of the constraint's tangent space
    return bool(np.linalg.eigvalsh(z.T @ dense @ z).min() > 0)


class LengthCurve:
    """Least exposure against prescribed length near one route, by continuation.

    Parameters
    ----------
    scenario : Scenario
    route : array_like, shape (K, 2)
        A route of the scenario (e.g. the planner's); its length is the curve's first
        point.
    points : int
        Waypoints of every route on the curve.

    Raises
    ------
    NoRouteError
        When the route cannot be re-solved clear of the bounds and no-fly zones (this
        solver does not follow obstacles).
    """

    def __init__(self, scenario, route, points):
        self.scn, self.points = scenario, points
        self.obs = scenario.obstacles
        self.samples = {}  # length -> FixedLengthResult
        first = fixed_length_route(scenario, route, polyline_length(route), points=points)
        if not (first.converged and self.admissible(first.waypoints)):
            raise NoRouteError(f"{scenario.name}: the route touches the bounds or a no-fly zone; routes of "
                               "prescribed length keep clear of them but do not yet follow them")
        self.optimum, self.l_star = first, first.length
        self.samples[first.length] = first

    def nearest(self, length):
        """The solved route whose length is nearest ``length``."""
        return self.samples[min(self.samples, key=lambda v: abs(v - length))]

    def solve(self, length):
        """The route of exactly ``length`` (None when it is no minimum: Prop. 5.3.1)."""
        if length in self.samples:
            return self.samples[length]
        base = self.nearest(length)
        r = fixed_length_route(self.scn, base.waypoints, length, price=base.price)
        if not (r.converged and r.minimum):
            # a long step from the nearest route: approach in smaller steps
            for frac in (0.5, 0.25):
                mid = base.length + frac * (length - base.length)
                m = fixed_length_route(self.scn, base.waypoints, mid, price=base.price)
                if m.converged and m.minimum:
                    self.samples[m.length] = m
                    r = fixed_length_route(self.scn, m.waypoints, length, price=m.price)
                    break
        if not (r.converged and r.minimum) or not self.admissible(r.waypoints):
            return None
        self.samples[length] = r
        return r

    def admissible(self, w):
        """Inside the bounds and out of every no-fly zone."""
        return inside_bounds(w, self.scn.bounds) and route_is_clear(w, self.obs)

    def trace(self, lengths):
        """Solve outward from l* through ``lengths``; returns the longest and shortest
        length reached as a minimum (a sweep stops at the first failure)."""
        reach = [self.l_star, self.l_star]
        for side, seq in ((1, sorted(v for v in lengths if v > self.l_star)),
                          (0, sorted((v for v in lengths if v < self.l_star), reverse=True))):
            for v in seq:
                if self.solve(v) is None:
                    break
                reach[side] = v
        return reach

    def price_at(self, length):
        """The multiplier μ at ``length``, interpolated between solved routes."""
        pts = sorted(self.samples.values(), key=lambda r: r.length)
        return float(np.interp(length, [r.length for r in pts], [r.price for r in pts]))
