"""Variational refiner: the direct method of seed Sec. 5.2 on exact segment costs.

The route is a polyline with free interior waypoints (x, y). Its objective
``exposure + λ · length`` is exact for the polyline (closed-form segment exposure,
:func:`routeplan.exposure.route_exposure_and_grad`) and so is its gradient. Each
resolution stage is solved by damped Newton steps on the block-tridiagonal Hessian
(finite differences of the exact gradient, 6 evaluations thanks to the band), projected
onto the bounds; the first stage starts with L-BFGS-B. The resolution is adaptive
(Eq. 5.2): the polyline is resampled evenly by arc length with twice the segments and
re-optimised until the objective changes by less than a tolerance. A hard
``max_length`` is met through the Lagrange multiplier (Sec. 5.3.2). No-fly
polygons and keep-out discs enter as a penalty on waypoints inside them; the final
route is checked against them exactly (shapely) and a stage that violates them is
discarded. The refiner never returns a route whose objective is worse than its seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from .exposure import (
    _route_exposure_and_grad_unchecked,
    route_exposure,
    route_exposure_and_grad,
    threat_arrays,
)
from .result import Status

__all__ = ["RefineResult", "refine_route", "resample", "route_is_clear", "polyline_length"]


@dataclass
class RefineResult:
    """Outcome of :func:`refine_route`."""

    waypoints: np.ndarray
    objective: float
    exposure: float
    length: float
    status: Status
    message: str
    nit: int = 0
    nfev: int = 0
    stages: list = field(default_factory=list)


def polyline_length(w):
    """Length of a polyline (M, 2)."""
    return float(np.hypot(*np.diff(w, axis=0).T).sum())


def _length_grad(w):
    d = np.diff(w, axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    unit = np.divide(d, seg[:, None], out=np.zeros_like(d), where=seg[:, None] > 0)
    g = np.zeros_like(w)
    g[:-1] -= unit
    g[1:] += unit
    return float(seg.sum()), g


def resample(w, n):
    """``n`` points evenly spread by arc length along polyline ``w`` (ends kept)."""
    w = np.asarray(w, float)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(w, axis=0).T))])
    if s[-1] == 0:
        return np.repeat(w[:1], n, axis=0)
    t = np.linspace(0.0, s[-1], n)
    out = np.column_stack([np.interp(t, s, w[:, 0]), np.interp(t, s, w[:, 1])])
    out[0], out[-1] = w[0], w[-1]
    return out


def route_is_clear(w, obstacles):
    """True if the polyline stays out of every obstacle's interior."""
    if not obstacles:
        return True
    import shapely

    line = shapely.linestrings(np.asarray(w, float))
    return not any(shapely.relate_pattern(p, line, "T********") for p in obstacles)


class _Objective:
    """exposure + λ·length (+ obstacle penalty) over the interior waypoints, with gradient."""

    def __init__(self, scenario, start, goal, obstacles, penalty_weight, price=None):
        self.all_threats = self.threats = threat_arrays(scenario)
        self.lam = scenario.length_price if price is None else price
        self.start, self.goal = start, goal
        self.obstacles = obstacles
        self.mu = penalty_weight
        self.nfev = 0
        self.far = None

    def full(self, x):
        return np.vstack([self.start, x.reshape(-1, 2), self.goal])

    def split_far_field(self, w, share):
        """Linearise the threats that contribute little on route ``w`` (one stage).

        Threats whose exposure along ``w`` is below ``share`` of the total enter the
        stage's objective through their exact value and gradient at ``w`` only; the
        others are evaluated exactly at every step. Each stage re-linearises, and every
        reported number is recomputed with all threats.
        """
        sites, powers, laws = self.all_threats
        self.threats, self.far = self.all_threats, None
        if share <= 0 or len(sites) < 50:
            return
        per = route_exposure(w, self.all_threats, per_threat=True)
        far = per < share * per.sum()
        if far.sum() < 0.25 * len(sites):
            return
        far_th = (sites[far], powers[far], laws[far])
        e0, g0 = route_exposure_and_grad(w, far_th)
        self.far = (w.copy(), e0, g0)
        near = ~far
        self.threats = (sites[near], powers[near], laws[near])

    def __call__(self, x):
        self.nfev += 1
        w = self.full(x)
        if not np.all(np.isfinite(w)):
            return 1e300, np.zeros_like(x)
        e, g = _route_exposure_and_grad_unchecked(w, *self.threats)
        if not math.isfinite(e):
            return 1e300, np.zeros_like(x)
        if self.far is not None:
            w0, e0, g0 = self.far
            e += e0 + float(((w - w0) * g0).sum())
            g = g + g0
        ln, gl = _length_grad(w)
        f = e + self.lam * ln
        g = g + self.lam * gl
        if self.obstacles and self.mu > 0:
            pen, gp = self._penalty(w)
            f += pen
            g += gp
        return f, g[1:-1].ravel()

    def _penalty(self, w):
        import shapely

        pen, grad = 0.0, np.zeros_like(w)
        for poly in self.obstacles:
            inside = shapely.contains_xy(poly, w[:, 0], w[:, 1])
            inside[0] = inside[-1] = False
            if not inside.any():
                continue
            pts = shapely.points(w[inside])
            near = shapely.get_coordinates(shapely.shortest_line(pts, poly.exterior))[1::2]
            v = w[inside] - near
            pen += self.mu * float((v * v).sum())
            grad[inside] += 2.0 * self.mu * v
        return pen, grad


def _banded_hessian(obj, x, g, step):
    """Finite-difference Hessian of the objective in symmetric banded (upper) form.

    The objective is a sum over segments, so waypoint i couples only with i - 1 and
    i + 1: the Hessian is block-tridiagonal with half-bandwidth 3 in the variables
    (x0, y0, x1, y1, ...). Perturbing every third waypoint at once in one coordinate
    recovers all of it from 6 gradient evaluations.
    """
    m = x.shape[0]
    n = 2 * m
    H = np.zeros((n, n))
    for r in range(3):
        pts = np.arange(r, m, 3)
        nb = (pts[:, None] + np.array([-1, 0, 1])[None, :]).ravel()  # neighbours of each point
        owner = np.repeat(pts, 3)
        ok = (nb >= 0) & (nb < m)
        nb, owner = nb[ok], owner[ok]
        for c in range(2):
            xp = x.copy()
            xp[pts, c] += step
            _, gp = obj(xp.ravel())
            dg = ((gp - g) / step).reshape(m, 2)
            cols = 2 * owner + c
            H[2 * nb, cols] = dg[nb, 0]
            H[2 * nb + 1, cols] = dg[nb, 1]
    H = 0.5 * (H + H.T)
    u = 3
    ab = np.zeros((u + 1, n))
    for k in range(u + 1):
        ab[u - k, k:] = np.diagonal(H, k)
    return ab


def _newton_stage(obj, w0, scenario, maxiter, ftol, hessian_reuse=3):
    """Damped Newton on the banded Hessian, projected onto the bounds.

    A handful of iterations reach the tolerance where L-BFGS needs thousands: the
    tangential directions along the route are nearly flat, which Newton's model sees.
    """
    from scipy.linalg import LinAlgError, solveh_banded

    xmin, ymin, xmax, ymax = scenario.bounds
    lo = np.array([xmin, ymin])
    hi = np.array([xmax, ymax])
    x = w0[1:-1].copy()
    f, g = obj(x.ravel())
    step = 1e-7 * max(xmax - xmin, ymax - ymin)
    mu, nit, message = 0.0, 0, "Newton: iteration limit"
    ab0, age = None, 0
    for nit in range(1, maxiter + 1):
        # the Hessian changes slowly near the optimum: reuse it for a few full steps
        if ab0 is None or age >= hessian_reuse:
            ab0, age = _banded_hessian(obj, x, g, step), 0
        age += 1
        ab = ab0.copy()
        diag_scale = float(np.max(np.abs(ab[-1]))) or 1.0
        # variables held at a bound by the gradient are removed from the Newton system
        xv, gv = x.ravel(), g.copy()
        lov, hiv = np.tile(lo, len(x)), np.tile(hi, len(x))
        active = np.flatnonzero(((xv <= lov) & (gv > 0)) | ((xv >= hiv) & (gv < 0)))
        for v in active:
            for k in range(ab.shape[0]):
                ab[-1 - k, v] = 0.0
                if v + k < ab.shape[1]:
                    ab[-1 - k, v + k] = 0.0
            ab[-1, v] = diag_scale
        gv[active] = 0.0
        while True:
            try:
                damped = ab.copy()
                damped[-1] += mu
                p = solveh_banded(damped, -gv, lower=False, check_finite=False)
                break
            except (LinAlgError, ValueError):
                mu = max(4.0 * mu, 1e-10 * diag_scale)
        p = p.reshape(-1, 2)
        t, accepted = 1.0, False
        slope = float(gv @ p.ravel())
        for _ in range(30):
            xn = np.clip(x + t * p, lo, hi)
            fn, gn = obj(xn.ravel())
            if fn <= f + 1e-4 * t * min(slope, 0.0):
                accepted = True
                break
            t *= 0.5
        if not accepted:
            if age > 1:  # a stale Hessian: refresh before damping harder
                ab0 = None
                continue
            mu = max(10.0 * mu, 1e-6 * diag_scale)
            if mu > 1e12 * diag_scale:
                message = "Newton: no descent step"
                break
            continue
        mu = mu * 0.3 if t == 1.0 else mu
        if t < 1.0:
            ab0 = None
        done = abs(f - fn) <= ftol * max(abs(fn), 1e-300)
        x, f, g = xn, fn, gn
        if done:
            message = "Newton: relative reduction below tolerance"
            break

    class _Res:
        pass

    res = _Res()
    res.x, res.fun, res.nit, res.message, res.success = x.ravel(), f, nit, message, True
    return obj.full(res.x), res


def _stage(obj, w0, scenario, maxiter, gtol, ftol, newton_ftol, first):
    """One resolution stage: every interior waypoint moves freely in (x, y) within bounds.

    Damped Newton on the banded Hessian; the first stage starts with a short L-BFGS-B
    run, which is robust far from the optimum (e.g. from a roadmap route that detours to
    a corner of the bounds), where Newton's local model is poor.
    """
    w = w0
    lbfgs_it = 0
    if first:
        xmin, ymin, xmax, ymax = scenario.bounds
        res = minimize(obj, w0[1:-1].ravel(), jac=True, method="L-BFGS-B",
                       bounds=[(xmin, xmax), (ymin, ymax)] * (len(w0) - 2),
                       options={"maxiter": min(maxiter, 150), "ftol": max(ftol, 1e-10), "gtol": gtol,
                                "maxcor": 10})
        w, lbfgs_it = obj.full(res.x), int(res.nit)
    w, res = _newton_stage(obj, w, scenario, maxiter=100, ftol=max(ftol, newton_ftol))
    res.nit += lbfgs_it
    return w, res


def _refine(seed, scenario, price, obstacles=(), tol=1e-5, start_points=None, max_points=513,
            maxiter=2000, gtol=1e-8, ftol=1e-12, penalty_weight=None, far_field_share=1e-4):
    """refine_route for objective exposure + ``price`` · length, without a hard limit."""
    seed = np.asarray(seed, float)
    lam = price
    threats = scenario.threat_arrays()

    def exact(w):
        e = route_exposure(w, threats)
        ln = polyline_length(w)
        return e + lam * ln, e, ln

    seed_obj, seed_e, seed_len = exact(seed)
    best = (seed_obj, seed, seed_e, seed_len)
    if penalty_weight is None:
        xmin, ymin, xmax, ymax = scenario.bounds
        scale = max(xmax - xmin, ymax - ymin)
        penalty_weight = 100.0 * max(seed_obj, 1e-12) / scale**2
    obj = _Objective(scenario, seed[0], seed[-1], list(obstacles), penalty_weight, price)
    n = max(9, start_points or 2 * len(seed) - 1)
    w = resample(seed, n)
    stages, nit, prev, status, message = [], 0, None, Status.ITERATION_LIMIT, ""
    while True:
        obj.split_far_field(w, far_field_share)
        w_opt, res = _stage(obj, w, scenario, maxiter, gtol, ftol, 1e-3 * tol, first=not stages)
        nit += int(getattr(res, "nit", 0))
        f, e, ln = exact(w_opt)
        ok = route_is_clear(w_opt, obstacles)
        stages.append({"points": len(w_opt), "objective": f, "valid": bool(ok), "optimizer": res.message
                       if isinstance(res.message, str) else str(res.message)})
        if not ok:
            message = f"stage with {len(w_opt)} points left the feasible region; kept the previous stage"
            break
        if f < best[0]:
            best = (f, w_opt, e, ln)
        if prev is not None and abs(prev - f) <= tol * max(abs(f), 1e-300):
            status, message = Status.CONVERGED, f"objective changed by < {tol:g} (relative) at {len(w_opt)} points"
            break
        prev = f
        n = 2 * len(w_opt) - 1
        if n > max_points:
            message = f"reached {len(w_opt)} points without meeting tolerance {tol:g}"
            break
        w = resample(w_opt, n)
    f, wb, e, ln = best
    if wb is seed:
        if status == Status.CONVERGED and stages and stages[-1]["objective"] <= f * (1 + 10 * tol):
            message = "the seed route is optimal to the tolerance: refinement converged back to it"
        else:
            status = Status.UNREFINED
            message = message or "refinement did not improve the seed route"
    return RefineResult(wb, f, e, ln, status, message, nit, obj.nfev, stages)


def refine_route(seed, scenario, obstacles=(), tol=1e-5, start_points=None, max_points=513, **options):
    """Refine a route with the direct method at increasing resolution.

    Parameters
    ----------
    seed : array_like, shape (K, 2)
        Initial route (e.g. a roadmap path), start and goal first and last.
    scenario : Scenario
    obstacles : sequence of shapely.Polygon
        No-fly polygons and keep-out discs (see :func:`routeplan.roadmap.obstacles`).
    tol : float
        Relative change of the objective between stages that stops the doubling (Eq. 5.2).
    start_points : int or None
        Waypoints of the first stage (default ``max(9, 2 K - 1)``).
    max_points : int
        Largest resolution tried.
    maxiter : int
        Iteration limit of each optimisation stage.
    gtol, ftol : float
        Projected-gradient and relative-reduction tolerances of L-BFGS-B per stage.
    penalty_weight : float or None
        Weight of the obstacle penalty (default: 100 × the seed's objective per unit area).
    far_field_share : float
        Threats contributing less than this share of the exposure at the start of a
        stage are linearised during that stage (0 disables; needs >= 50 threats).

    **options
        ``maxiter``, ``gtol``, ``ftol``, ``penalty_weight``, ``far_field_share`` (see
        the optimiser stages).

    Returns
    -------
    RefineResult
        Never worse than ``seed`` (exact objectives compared).

    Notes
    -----
    A hard ``constraints.max_length`` is met the way Sec. 5.3.2 meets a length: through
    the Lagrange multiplier. When the route optimal for ``exposure + λ·length`` is too
    long, the price μ > λ whose optimum has length ``max_length`` is found by bisection
    in log μ at a coarse resolution (warm-started), then the route is refined at full
    resolution with the smallest μ found that keeps it within the limit.

    References
    ----------
    Hebert (2001), Sec. 5.2, Eqs. (5.1)-(5.2); Lagrangian length price, Eq. (5.11).
    """
    scenario_lam = scenario.length_price
    max_length = scenario.constraints.max_length
    kw = dict(obstacles=obstacles, tol=tol, **options)
    res = _refine(seed, scenario, scenario_lam, start_points=start_points, max_points=max_points, **kw)
    if max_length is None:
        return res
    seed = np.asarray(seed, float)
    seed_len = polyline_length(seed)
    seed_ok = seed_len <= max_length
    if res.length <= max_length:
        return res if res.objective <= _true_objective(seed, scenario) or not seed_ok else _as_result(seed, scenario)
    coarse = dict(max_points=min(max_points, 65), **kw)
    mu_lo, mu = scenario_lam, max(2.0 * scenario_lam, 1e-3 * res.exposure / max(res.length, 1e-300))
    hi = None
    warm = res.waypoints
    for _ in range(60):  # bracket: the optimal length decreases as the price grows
        r = _refine(warm, scenario, mu, start_points=min(len(warm), 65), **coarse)
        if r.length <= max_length:
            hi = (mu, r)
            break
        mu_lo, warm, mu = mu, r.waypoints, 4.0 * mu
    if hi is None:
        message = f"could not meet max_length {max_length:g}: routes stay longer"
        return RefineResult(seed, _true_objective(seed, scenario) if seed_ok else math.inf,
                            route_exposure(seed, scenario.threat_arrays()), seed_len, Status.UNREFINED, message)
    for _ in range(40):
        mu_hi, r_hi = hi
        if mu_hi <= mu_lo * (1 + 1e-4):
            break
        mid = math.sqrt(mu_lo * mu_hi) if mu_lo > 0 else 0.25 * mu_hi
        r = _refine(r_hi.waypoints, scenario, mid, start_points=len(r_hi.waypoints), **coarse)
        if r.length <= max_length:
            hi = (mid, r)
        else:
            mu_lo = mid
    mu_hi, r_hi = hi
    final = None
    for _ in range(12):
        r = _refine(r_hi.waypoints, scenario, mu_hi, start_points=len(r_hi.waypoints), max_points=max_points, **kw)
        if r.length <= max_length:
            final = r
            break
        mu_lo, mu_hi = mu_hi, mu_hi * 1.05
    final = final or r_hi
    out = _as_result(final.waypoints, scenario, final.status, final.message + f" (length price {mu_hi:.6g} "
                     f"meets max_length {max_length:g})", final.nit, final.nfev, final.stages)
    if seed_ok and _true_objective(seed, scenario) < out.objective:
        return _as_result(seed, scenario)
    return out


def _true_objective(w, scenario):
    return route_exposure(w, scenario.threat_arrays()) + scenario.length_price * polyline_length(w)


def _as_result(w, scenario, status=Status.UNREFINED, message="refinement did not improve the seed route",
               nit=0, nfev=0, stages=None):
    e = route_exposure(w, scenario.threat_arrays())
    ln = polyline_length(w)
    return RefineResult(np.asarray(w, float), e + scenario.length_price * ln, e, ln, status, message, nit, nfev,
                        stages or [])
