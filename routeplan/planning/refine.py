"""Variational refiner: the direct method of seed Sec. 5.2 on exact segment costs.

The route is a polyline with free interior waypoints (x, y). Its objective
``exposure + λ · length`` is exact for the polyline (closed-form segment exposure,
:func:`routeplan.exposure.route_exposure_and_grad`) and so is its gradient. Each
resolution stage is solved by damped Newton steps on the block-tridiagonal Hessian
(finite differences of the exact per-segment gradients, 4 evaluations), projected onto
the bounds, with the model stiffened along the route and Levenberg-Marquardt damping
when a step has to be shortened (no quasi-Newton start: its first steps can throw a
route that passes close to a radar far beyond the optimum, onto the go-around plateau
from which no local method returns).
The resolution is adaptive (Eq. 5.2): the polyline is resampled evenly by arc length
with twice the segments and re-optimised until the objective changes by less than a
tolerance. A hard
``max_length`` is met through the Lagrange multiplier (Sec. 5.3.2). No-fly
polygons and keep-out discs enter as a penalty on waypoints inside them, stiffened by
continuation when a stage's optimum still dips into one; the final route is checked
against them exactly (shapely), what is left of corner cuts is repaired, and a stage
that violates them is discarded. The refiner never returns a route whose objective is
worse than its seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..core.exposure import (
    assemble_route_grad,
    segment_exposure_grad_arrays,
    route_exposure,
    route_exposure_and_grad,
    threat_arrays,
)
from ..core.geometry import (
    nearest_on_boundary,
    route_is_clear,
    segments_clear,
    shortest_clear_path,
)
from ..core.polyline import length_and_grad, polyline_length, resample
from .results import Status

__all__ = ["RefineResult", "refine_route", "resolution_error"]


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
    error_estimate: float = math.nan
    """Estimated relative distance of ``objective`` from the limit of ever finer
    polylines in this topology (:func:`resolution_error`); NaN when unknown."""


def resolution_error(objectives):
    """Estimated error of the last of a sequence of doubling-resolution objectives.

    The optimal polyline's objective converges to the smooth optimum as the square of
    the segment length (Eq. 5.2 doubles the segments at each stage): successive
    differences shrink by a factor of about 4. With differences ``d_prev`` and ``d``,
    the rest of the geometric tail is ``d · r / (1 − r)`` with ``r = d / d_prev``, taken
    no smaller than 1/4 (no faster than second order is trusted); with only two stages
    the tail is bounded by ``d`` itself (first order, r = 1/2), and when the
    differences do not shrink (r >= 0.9) it is unknown.

    Parameters
    ----------
    objectives : sequence of float
        Exact objectives of successive stages, each with twice the segments of the last.

    Returns
    -------
    float
        Estimated relative error of the last objective; ``inf`` when unknown.

    Examples
    --------
    >>> round(resolution_error([1.0048, 1.0012, 1.0003]), 6)   # second order: d / 3
    0.0003
    """
    f = [float(v) for v in objectives]
    if len(f) < 2:
        return math.inf
    d = abs(f[-2] - f[-1])
    r = 0.5 if len(f) == 2 else (d / abs(f[-3] - f[-2]) if f[-3] != f[-2] else (0.25 if d == 0 else 1.0))
    if r >= 0.9:
        return math.inf
    r = max(r, 0.25)
    return d * r / (1.0 - r) / max(abs(f[-1]), 1e-300)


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

        The threats of least exposure along ``w`` that together contribute at most
        ``share`` of the total enter the stage's objective through their exact value
        and gradient at ``w`` only; the others are evaluated exactly at every step. Each stage re-linearises, and every
        reported number is recomputed with all threats.
        """
        sites, powers, laws = self.all_threats
        self.threats, self.far = self.all_threats, None
        if share <= 0 or len(sites) < 50:
            return
        per = route_exposure(w, self.all_threats, per_threat=True)
        order = np.argsort(per)
        far = np.zeros(len(per), bool)
        far[order[np.cumsum(per[order]) <= share * per.sum()]] = True
        if far.sum() < 0.1 * len(sites):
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
        val, ga, gb = segment_exposure_grad_arrays(w[:-1], w[1:], *self.threats)
        self._last = (w, ga, gb)
        e, g = assemble_route_grad(w, val, ga, gb)
        if not math.isfinite(e):
            return 1e300, np.zeros_like(x)
        if self.far is not None:
            w0, e0, g0 = self.far
            e += e0 + float(((w - w0) * g0).sum())
            g = g + g0
        ln, gl = length_and_grad(w)
        f = e + self.lam * ln
        g = g + self.lam * gl
        if self.obstacles and self.mu > 0:
            pen, gp = self._penalty(w)
            f += pen
            g += gp
        return f, g[1:-1].ravel()

    def segment_hessians(self, w, step):
        """Hessian of every segment's exposure + λ · length, shape (E, 4, 4) over (a, b).

        Exposure part by forward differences of the exact per-segment gradients: moving
        every other waypoint at once moves exactly one end of each segment, so the
        4 columns of all segments come from 4 gradient evaluations (plus the one at
        ``w``, usually cached from the last objective call). Length part exact:
        ∂²L/∂a² = ∂²L/∂b² = −∂²L/∂a∂b = (I − u uᵀ) / L.
        """
        sites, powers, laws = self.threats
        last = getattr(self, "_last", None)
        if last is not None and last[0].shape == w.shape and np.array_equal(last[0], w):
            ga0, gb0 = last[1], last[2]
        else:
            _, ga0, gb0 = segment_exposure_grad_arrays(w[:-1], w[1:], sites, powers, laws)
            self.nfev += 1
        n_seg = len(w) - 1
        rows = np.arange(n_seg)
        hs = np.empty((n_seg, 4, 4))
        with np.errstate(invalid="ignore", over="ignore"):  # a non-finite Hessian stops the stage (Newton)
            for parity in (0, 1):
                moved_a = rows % 2 == parity  # segment j starts at waypoint j
                for c in (0, 1):
                    wp = w.copy()
                    wp[parity::2, c] += step
                    _, ga, gb = segment_exposure_grad_arrays(wp[:-1], wp[1:], sites, powers, laws)
                    self.nfev += 1
                    col = np.where(moved_a, c, 2 + c)
                    hs[rows, :2, col] = (ga - ga0) / step
                    hs[rows, 2:, col] = (gb - gb0) / step
            hs = 0.5 * (hs + hs.transpose(0, 2, 1))
        if self.lam:
            d = np.diff(w, axis=0)
            ln = np.hypot(d[:, 0], d[:, 1])
            ok = ln > 0
            u = np.divide(d, ln[:, None], out=np.zeros_like(d), where=ok[:, None])
            proj = np.eye(2)[None] - u[:, :, None] * u[:, None, :]
            proj *= np.divide(self.lam, ln, out=np.zeros_like(ln), where=ok)[:, None, None]
            hs[:, :2, :2] += proj
            hs[:, 2:, 2:] += proj
            hs[:, :2, 2:] -= proj
            hs[:, 2:, :2] -= proj
        return hs

    def penalty_curvature(self, w):
        """2 μ on waypoints inside an obstacle (the penalty's curvature), else None."""
        if not self.obstacles or self.mu <= 0:
            return None
        import shapely

        inside = np.zeros(len(w), bool)
        for poly in self.obstacles:
            inside |= shapely.contains_xy(poly, w[:, 0], w[:, 1])
        return 2.0 * self.mu * inside if inside.any() else None

    def _penalty(self, w):
        """μ · squared distance to the boundary of every vertex and segment sample inside an obstacle.

        Samples at 1/4, 1/2 and 3/4 of each segment keep segments, not only waypoints,
        out of the obstacles; their gradient goes to the segment's ends by the
        interpolation weights.
        """
        import shapely

        pen, grad = 0.0, np.zeros_like(w)
        a, b = w[:-1], w[1:]
        for t in (0.0, 0.25, 0.5, 0.75):
            pts = (1.0 - t) * a + t * b
            for poly in self.obstacles:
                inside = shapely.contains_xy(poly, pts[:, 0], pts[:, 1])
                if t == 0.0:
                    inside[0] = False  # the start is fixed
                if not inside.any():
                    continue
                q = pts[inside]
                v = q - nearest_on_boundary(q, poly)
                pen += self.mu * float((v * v).sum())
                idx = np.flatnonzero(inside)
                np.add.at(grad, idx, 2.0 * self.mu * (1.0 - t) * v)
                np.add.at(grad, idx + 1, 2.0 * self.mu * t * v)
        return pen, grad


def _banded_hessian(obj, x, step):
    """Finite-difference Hessian of the objective in symmetric banded (upper) form.

    The objective is a sum over segments, so waypoint i couples only with i - 1 and
    i + 1: the Hessian is block-tridiagonal with half-bandwidth 3 in the variables
    (x0, y0, x1, y1, ...). It is assembled from the 4 × 4 Hessian of every segment
    (:meth:`_Objective.segment_hessians`), the obstacle penalty adding its curvature
    2 μ on the waypoints inside an obstacle.
    """
    w = obj.full(x)
    hs = obj.segment_hessians(w, step)  # (E, 4, 4) over (ax, ay, bx, by)
    m = x.shape[0]
    # waypoint i (variable block q = i - 1) is the end b of segment i - 1 and the start a of segment i
    diag = hs[:-1, 2:, 2:] + hs[1:, :2, :2]  # (m, 2, 2)
    off = hs[1:-1, :2, 2:]  # (m - 1, 2, 2): rows of waypoint i, columns of waypoint i + 1
    pen = obj.penalty_curvature(w)
    if pen is not None:
        diag[:, 0, 0] += pen[1:-1]
        diag[:, 1, 1] += pen[1:-1]
    ab = np.zeros((4, 2 * m))
    ab[3, 0::2] = diag[:, 0, 0]
    ab[3, 1::2] = diag[:, 1, 1]
    ab[2, 1::2] = 0.5 * (diag[:, 0, 1] + diag[:, 1, 0])
    ab[2, 2::2] = off[:, 1, 0]
    ab[1, 2::2] = off[:, 0, 0]
    ab[1, 3::2] = off[:, 1, 1]
    ab[0, 3::2] = off[:, 0, 1]
    return ab


def _tangent_shift(ab, w, gamma):
    """Stiffen the Newton model along the route: add ``gamma`` · c_i · t_i t_iᵀ per waypoint.

    Sliding a waypoint along the route (tangent t_i) barely changes the objective, so
    the Hessian is nearly singular there and plain Newton steps slide waypoints far
    along the route, through threats, and back. Each waypoint's 2 × 2 diagonal block
    gets ``gamma`` times its own curvature across the route, c_i = n_iᵀ H_ii n_i, along
    t_i. The objective is unchanged; only the step is. ``ab`` is the upper banded
    Hessian of :func:`_banded_hessian` (modified in place), ``w`` the full polyline.
    """
    t = w[2:] - w[:-2]
    t /= np.maximum(np.hypot(t[:, 0], t[:, 1]), 1e-300)[:, None]
    nx, ny = -t[:, 1], t[:, 0]
    hxx, hyy, hxy = ab[-1, 0::2], ab[-1, 1::2], ab[-2, 1::2]
    c = gamma * np.maximum(nx * nx * hxx + ny * ny * hyy + 2.0 * nx * ny * hxy, 0.0)
    ab[-1, 0::2] += c * t[:, 0] ** 2
    ab[-1, 1::2] += c * t[:, 1] ** 2
    ab[-2, 1::2] += c * t[:, 0] * t[:, 1]


_NEWTON_LIMIT = "Newton: iteration limit"
_NEWTON_SOFT = "Newton: stage gain below the stage tolerance"
_NEWTON_STUCK = "Newton: no descent step"


def _newton_stage(obj, w0, scenario, maxiter, ftol, soft_iters=None, soft_ftol=0.0, hessian_reuse=3, gamma=0.1):
    """Damped Newton on the banded Hessian, projected onto the bounds.

    A handful of iterations reach the tolerance where L-BFGS needs thousands. The
    model is stiffened along the route (:func:`_tangent_shift`) by ``gamma``, which
    shrinks after every full step and grows after a step had to be shortened, so
    steps move waypoints across the route (where the objective is decided) at Newton
    speed and along it only as far as the model can be trusted.

    Converged when a full, undamped step gains less than ``ftol`` (relative). After
    ``soft_iters`` steps it also stops once a step gains less than ``soft_ftol``: an
    intermediate resolution stage only has to warm-start the next one.
    """
    from scipy.linalg import LinAlgError, solveh_banded

    xmin, ymin, xmax, ymax = scenario.bounds
    lo = np.array([xmin, ymin])
    hi = np.array([xmax, ymax])
    x = w0[1:-1].copy()
    f, g = obj(x.ravel())
    step = 1e-7 * scenario.field_frame[1]
    mu, nit, message = 0.0, 0, _NEWTON_LIMIT
    ab0, age, small = None, 0, 0
    for nit in range(1, maxiter + 1):
        # the Hessian changes slowly near the optimum: reuse it for a few full steps
        if ab0 is None or age >= hessian_reuse:
            ab0, age = _banded_hessian(obj, x, step), 0
        age += 1
        ab = ab0.copy()
        _tangent_shift(ab, obj.full(x.ravel()), gamma)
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
        p = None
        if np.all(np.isfinite(ab)) and np.isfinite(diag_scale):
            for _ in range(80):  # each failure damps 4x harder: 80 tries span 48 decades
                try:
                    damped = ab.copy()
                    damped[-1] += mu
                    p = solveh_banded(damped, -gv, lower=False, check_finite=False)
                    break
                except (LinAlgError, ValueError):
                    mu = max(4.0 * mu, 1e-10 * diag_scale)
        if p is None or not np.all(np.isfinite(p)):
            message = _NEWTON_STUCK  # the Hessian overflowed or cannot be damped into shape
            break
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
                message = _NEWTON_STUCK
                break
            continue
        if t == 1.0:
            mu *= 0.3
        else:  # the model was far off: damp harder (Levenberg-Marquardt)
            mu = max(10.0 * mu, 1e-2 * diag_scale)
        gamma = max(0.3 * gamma, 1e-4) if t == 1.0 else min(10.0 * gamma, 10.0)
        if t < 1.0:
            ab0 = None
        gain = abs(f - fn) / max(abs(fn), 1e-300)
        x, f, g = xn, fn, gn
        if gain <= ftol and t == 1.0 and mu <= 1e-6 * diag_scale:
            message = "Newton: relative reduction below tolerance"
            break
        small = small + 1 if gain <= soft_ftol else 0
        if soft_iters is not None and nit >= soft_iters and small and (t == 1.0 or small >= 3):
            message = _NEWTON_SOFT
            break

    class _Res:
        pass

    res = _Res()
    res.x, res.fun, res.nit, res.message, res.success = x.ravel(), f, nit, message, True
    return obj.full(res.x), res


def _repair(w, obstacles, scenario):
    """Replace every segment that enters an obstacle by the shortest detour around it.

    Waypoints inside an obstacle are first moved to the nearest point just outside it.
    Returns None when some segment cannot be detoured.
    """
    import shapely



    margin = 1e-4 * scenario.field_frame[1]
    w = np.array(w, float)
    for poly in obstacles:
        inside = shapely.contains_xy(poly, w[1:-1, 0], w[1:-1, 1])
        if inside.any():
            grown = poly.buffer(2.0 * margin, join_style="mitre", mitre_limit=10.0)
            idx = np.flatnonzero(inside) + 1
            w[idx] = nearest_on_boundary(w[idx], grown)
    clear = segments_clear(w[:-1], w[1:], obstacles)
    out = [w[0]]
    for k in range(len(w) - 1):
        if clear[k]:
            out.append(w[k + 1])
            continue
        path = shortest_clear_path(w[k], w[k + 1], obstacles, margin, scenario.bounds)
        if path is None:
            return None
        out.extend(path[1:])
    out = np.array(out)
    return out if route_is_clear(out, obstacles) else None


def _refine(seed, scenario, price, obstacles=(), tol=1e-5, start_points=None, max_points=513,
            maxiter=100, stage_iterations=6, penalty_weight=None, far_field_share=1e-3, prior=()):
    """refine_route for objective exposure + ``price`` · length, without a hard limit."""
    seed = np.asarray(seed, float)
    lam = price
    threats = scenario.threat_arrays()
    newton_ftol = 1e-3 * tol

    def exact(w):
        e = route_exposure(w, threats)
        ln = polyline_length(w)
        return e + lam * ln, e, ln

    seed_obj, seed_e, seed_len = exact(seed)
    best = (seed_obj, seed, seed_e, seed_len)
    if penalty_weight is None:
        penalty_weight = 100.0 * max(seed_obj, 1e-12) / scenario.field_frame[1] ** 2
    obj = _Objective(scenario, seed[0], seed[-1], list(obstacles), penalty_weight, price)
    n = max(9, start_points or 2 * len(seed) - 1)
    w = resample(seed, n)
    stages, nit, status, message = [], 0, Status.ITERATION_LIMIT, ""
    prev = None  # stages are compared within this run only, never with the seed
    # objectives of the valid stages (after those of the warm start's own run, which
    # continue the same doubling), for the estimated error of the last
    history, err = [float(v) for v in prior], math.inf
    while True:
        obj.split_far_field(w, far_field_share)
        # intermediate stages only warm-start the next one: a few Newton steps each
        w_opt, res = _newton_stage(obj, w, scenario, maxiter=maxiter, ftol=newton_ftol,
                                   soft_iters=stage_iterations, soft_ftol=tol)
        nit += int(res.nit)
        f, e, ln = exact(w_opt)
        converged = prev is not None and abs(prev - f) <= tol * max(abs(f), 1e-300)
        ok = route_is_clear(w_opt, obstacles)
        for _ in range(3 if not ok else 0):
            # the penalty lets the optimum dip into an obstacle it hugs: stiffen it and
            # solve again from there (continuation) before repairing what is left
            obj.mu *= 10.0
            w_try, res_try = _newton_stage(obj, w_opt, scenario, maxiter=maxiter, ftol=newton_ftol,
                                           soft_iters=stage_iterations, soft_ftol=tol)
            nit += int(res_try.nit)
            w_opt, res = w_try, res_try
            f, e, ln = exact(w_opt)
            ok = route_is_clear(w_opt, obstacles)
            if ok:
                converged = prev is not None and abs(prev - f) <= tol * max(abs(f), 1e-300)
                break
        if not ok:
            # the optimum hugs an obstacle and a segment cuts its corner: detour that
            # segment around the obstacle (shortest way, exact objective recomputed)
            fixed = _repair(w_opt, obstacles, scenario)
            if fixed is not None:
                w_opt = fixed
                f, e, ln = exact(w_opt)
                converged = prev is not None and abs(prev - f) <= tol * max(abs(f), 1e-300)
                ok = True
        stages.append({"points": len(w_opt), "objective": f, "valid": bool(ok), "optimizer": str(res.message)})
        if not ok:
            message = f"stage with {len(w_opt)} points left the feasible region; kept the previous stage"
            break
        if f < best[0]:
            best = (f, w_opt, e, ln)
        history.append(f)
        err = resolution_error(history)
        stage_ok = res.message not in (_NEWTON_LIMIT, _NEWTON_STUCK)
        if converged:
            status, message = Status.CONVERGED, f"objective changed by < {tol:g} (relative) at {len(w_opt)} points"
            break
        prev = f
        n = 2 * len(w_opt) - 1
        if n > max_points:
            if err <= tol and stage_ok:
                status = Status.CONVERGED
                message = (f"estimated resolution error {err:.1e} <= {tol:g} (relative) at {len(w_opt)} points, "
                           f"the largest resolution allowed")
            else:
                message = (f"reached {len(w_opt)} points without meeting tolerance {tol:g} "
                           f"(estimated resolution error {err:.1e})")
            break
        w = resample(w_opt, n)
    f, wb, e, ln = best
    if wb is seed:
        if status == Status.CONVERGED and stages and stages[-1]["objective"] <= f * (1 + 10 * tol):
            message = "the seed route is optimal to the tolerance: refinement converged back to it"
        else:
            status = Status.UNREFINED
            message = message or "refinement did not improve the seed route"
    return RefineResult(wb, f, e, ln, status, message, nit, obj.nfev, stages,
                        error_estimate=err if wb is not seed and history else math.nan)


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
    **options
        ``stage_iterations`` (6) and ``maxiter`` (100): each resolution stage takes at
        least ``stage_iterations`` and at most ``maxiter`` Newton steps; it ends when a
        full step gains less than ``1e-3 · tol`` (relative), or, after
        ``stage_iterations``, when steps gain less than ``tol``: a stage only has to be
        accurate to the tolerance that compares it with the next.
        ``prior`` (()): objectives of the stages that produced ``seed`` (its
        ``stages``), when this run continues their doubling; they enter only the
        estimate of the resolution error (:func:`resolution_error`).
        ``penalty_weight`` (None): weight of the obstacle penalty (default: 100 × the
        seed's objective per unit area). ``far_field_share`` (1e-3): the threats of
        least exposure that together contribute at most this share at the start of a
        stage are linearised during that stage (0 disables; needs >= 50 threats).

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
    prior = options.pop("prior", ())
    kw = dict(obstacles=obstacles, tol=tol, **options)
    res = _refine(seed, scenario, scenario_lam, start_points=start_points, max_points=max_points, prior=prior,
                  **kw)
    if max_length is None:
        return res
    # below, every refinement prices length differently from its warm start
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
    # the coarse bisection prices length for coarse routes: finish it at full resolution,
    # each price a single warm-started stage at the final route's resolution
    if final is not r_hi:
        m = len(final.waypoints)
        for _ in range(30):
            if mu_hi <= mu_lo * (1 + 1e-5) or final.length >= max_length * (1 - 1e-6):
                break
            mid = math.sqrt(mu_lo * mu_hi) if mu_lo > 0 else 0.25 * mu_hi
            r = _refine(final.waypoints, scenario, mid, start_points=m, max_points=m, **kw)
            if r.length <= max_length:
                if r.exposure < final.exposure:
                    final = replace(r, status=final.status, message=final.message, stages=final.stages + r.stages)
                mu_hi = mid
            else:
                mu_lo = mid
    out = _as_result(final.waypoints, scenario, final.status, final.message + f" (length price {mu_hi:.6g} "
                     f"meets max_length {max_length:g})", final.nit, final.nfev, final.stages)
    out = _polish_at_limit(out, scenario, obstacles, max_length)
    if seed_ok and _true_objective(seed, scenario) < out.objective:
        return _as_result(seed, scenario)
    return out


def _polish_at_limit(res, scenario, obstacles, max_length):
    """The route of exactly ``max_length`` near ``res``, when it is better (Eq. 5.10).

    The price bisection meets the limit through the Lagrangian, which for a non-convex
    J(ℓ) can leave part of the length unused: two routes of different lengths can be
    optimal for one price, and lengths between them are optimal for none. When the
    limit is active, the direct method with the length as an equality constraint
    (:func:`routeplan.fixed_length.fixed_length_route`) polishes the route to the
    limit; its result is kept only if it converged to a local minimum (Prop. 5.3.1)
    inside the bounds and clear of the obstacles, with a lower exact objective.
    """
    from ..errors import NoRouteError
    from .fixed_length import fixed_length_route

    if res.length >= max_length * (1 - 1e-9) or len(res.waypoints) < 3:
        return res
    try:
        fl = fixed_length_route(scenario, res.waypoints, max_length)
    except (NoRouteError, ValueError, np.linalg.LinAlgError):
        return res
    w = fl.waypoints
    xmin, ymin, xmax, ymax = scenario.bounds
    inside = np.all((w[:, 0] >= xmin) & (w[:, 0] <= xmax) & (w[:, 1] >= ymin) & (w[:, 1] <= ymax))
    if not (fl.converged and fl.minimum and inside and route_is_clear(w, obstacles)
            and polyline_length(w) <= max_length):
        return res
    polished = _as_result(w, scenario, res.status, res.message + "; polished to the limit by the "
                          f"fixed-length direct method (price {fl.price:.6g})", res.nit + fl.nit, res.nfev,
                          res.stages)
    return polished if polished.objective < res.objective else res


def _true_objective(w, scenario):
    return route_exposure(w, scenario.threat_arrays()) + scenario.length_price * polyline_length(w)


def _as_result(w, scenario, status=Status.UNREFINED, message="refinement did not improve the seed route",
               nit=0, nfev=0, stages=None):
    e = route_exposure(w, scenario.threat_arrays())
    ln = polyline_length(w)
    return RefineResult(np.asarray(w, float), e + scenario.length_price * ln, e, ln, status, message, nit, nfev,
                        stages or [])
