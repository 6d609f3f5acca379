"""One resolution stage of the direct method: damped Newton on the exact objective.

The objective ``exposure + price · length`` (+ an obstacle penalty) of a polyline's
interior waypoints is exact (closed-form segment exposure, Eq. 5.1) and so is its
gradient; its Hessian is block-tridiagonal, assembled from every segment's exact
closed-form Hessian on a plain field (finite differences of the exact per-segment
gradients elsewhere: heights, range limits, terrain, the near/far split;
:func:`banded_hessian`). :func:`newton_stage` takes damped,
bound-projected Newton steps on it (seed Sec. 5.2; :mod:`routeplan.planning.refine`
runs the stages).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg.blas import ddot as _ddot
from scipy.linalg.lapack import dpbsv as _pbsv

from ..core.exposure import (
    assemble_route_grad,
    compiled_kernel_available,
    get_num_threads,
    route_objective_arrays,
    segment_hessians_arrays,
)
from ..core.field import ThreatField
from ..core.geometry import into_bounds, nearest_on_boundary
from ..core.polyline import length_and_grad

__all__ = ["Objective", "NewtonResult", "newton_stage", "banded_hessian", "tangent_shift",
           "NEWTON_LIMIT", "NEWTON_SOFT", "NEWTON_STUCK"]


CURVATURE_SHARE = 0.1
"""The threats of least exposure on a stage's route that together contribute at most this
share are left out of its Hessians (:meth:`Objective.split_far_field`). Measured on the
2-core AMD EPYC VM, random fields of ``benchmarks/plan_scaling.py`` (refiner seconds, no
subset against 0.1): 300 threats 0.11-0.20 against 0.07-0.09, 1000 threats 0.41-0.46
against 0.21-0.31, 10⁴ threats 4.0 against 2.6; the objectives within 1.2e-11 (relative)
of each other, mostly lower with the subset. 0.3 took 153 Newton steps instead of 72 on
one 100-threat field, and ended 2e-9 higher at 10⁴."""


EXACT_HESSIANS = True
"""Take each segment's exact Hessian on a plain field (:meth:`Objective.segment_hessians`);
False differences the exact gradients there too (the model before 2026-12-24)."""


class Objective:
    """exposure + λ·length (+ obstacle penalty) over the interior waypoints, with gradient."""

    def __init__(self, scenario, start, goal, obstacles, penalty_weight, price=None, field=None):
        # a ThreatField, or a NearFarField of it
        self.all_threats = self.threats = scenario.field if field is None else field
        self.price = scenario.length_price if price is None else price
        self.start, self.goal = start, goal
        self.obstacles = obstacles
        self.penalty_weight = penalty_weight
        self.nfev = 0
        self.far = None
        self.curvature = None  # the threats the Hessians take, when not all of self.threats

    def full(self, x):
        return np.vstack([self.start, x.reshape(-1, 2), self.goal])

    def split_far_field(self, w, share, curvature_share=CURVATURE_SHARE, carry=None):
        """Linearise the threats that contribute little on route ``w`` (one stage).

        The threats of least exposure along ``w`` that together contribute at most
        ``share`` of the total enter the stage's objective through their exact value
        and gradient at ``w`` only; the others are evaluated exactly at every step. Each
        stage re-linearises at its own route, and every reported number is recomputed
        with all threats.

        The stage's Hessians (only the model of its Newton steps: the objective, the
        gradient and the line search keep the threats above) leave out, in the same
        way, the threats that together contribute at most ``curvature_share``: their
        curvature across the route is a smaller share still (it falls off two powers of
        the range faster than the exposure). Needs 50 threats or more for either.

        ``carry``: the exposure of the route the last stage of this run ended on (``w``
        is that route at twice the resolution). The threats chosen then are kept, which
        saves the pass over every threat's exposure (0.55 ms at 513 points and 100
        threats), as long as the linearised ones still contribute at most twice
        ``share`` of that exposure along ``w``; otherwise they are chosen again.
        """
        field = self.all_threats
        self.threats, self.far, self.curvature = field, None, None
        if share <= 0 or len(field) < 50:
            return
        kept = getattr(self, "_split", None) if carry is not None else None
        if kept is not None and kept[0] != share:
            kept = None
        linear = None
        if kept is not None and kept[1] is not None:
            linear = kept[1].route_exposure_and_grad(w)
            if not linear[0] <= 2.0 * share * carry:  # the faint threats are faint no more
                kept, linear = None, None
        if kept is None:
            kept = self._split = (share, *self._faint_threats(w, share, curvature_share))
        _, far_field, near, curvature = kept
        if far_field is not None:
            e0, g0 = linear if linear is not None else far_field.route_exposure_and_grad(w)
            self.far = (w.copy(), e0, g0)
            self.threats = near
        self.curvature = curvature

    def _faint_threats(self, w, share, curvature_share):
        """``(far, near, curvature)`` of :meth:`split_far_field` on route ``w``: the fields of
        the threats to linearise and of the others (None, None when too few are faint),
        and of the threats the Hessians take (None: all of the objective's)."""
        field = self.all_threats
        per = field.route_exposure(w, per_threat=True)
        order = np.argsort(per)
        tail = np.cumsum(per[order])
        total = per.sum()
        far = np.zeros(len(per), bool)
        far[order[tail <= share * total]] = True
        faint = np.zeros(len(per), bool)
        faint[order[tail <= max(curvature_share, share) * total]] = True
        far_field = near = curvature = None
        if share > 0 and far.sum() >= 0.1 * len(field):
            far_field, near = field.take(np.flatnonzero(far)), field.take(np.flatnonzero(~far))
        if curvature_share > 0 and 0 < (~faint).sum() <= 0.5 * len(near if near is not None else field):
            curvature = field.take(np.flatnonzero(~faint))
        return far_field, near, curvature

    def __call__(self, x):
        self.nfev += 1
        w = self.full(x)
        if not np.all(np.isfinite(w)):
            return 1e300, np.zeros_like(x)
        fused = self._fused(w)
        if fused is not None:
            return fused
        val, ga, gb = self.threats.segment_exposure_grad(w[:-1], w[1:])
        self._last = (w, ga, gb)
        e, g = assemble_route_grad(w, val, ga, gb)
        if not math.isfinite(e):
            return 1e300, np.zeros_like(x)
        if self.far is not None:
            w0, e0, g0 = self.far
            e += e0 + float(((w - w0) * g0).sum())
            g = g + g0
        ln, gl = length_and_grad(w)
        return self._penalised(w, e + self.price * ln, g + self.price * gl)

    def _penalised(self, w, f, g):
        """``(f, g)`` of the interior waypoints with the obstacle penalty added (if any)."""
        if self.obstacles and self.penalty_weight > 0:
            pen, gp = self._penalty(w)
            f += pen
            g += gp
        return f, g[1:-1].ravel()

    def _fused(self, w):
        """``(f, g)`` from one compiled call on a plain field (:func:`~routeplan.core.exposure.route_objective_arrays`;
        the same operations as the general path below), the linearised faint threats
        added after it, or None."""
        field = self.threats
        if not (isinstance(field, ThreatField) and field.plain):
            return None
        out = route_objective_arrays(w, *field.triple, float(self.price or 0.0))
        if out is None:
            return None
        val, ga, gb, g, seg_len = out
        self._last = (w, ga, gb)
        e = float(val.sum())
        if not math.isfinite(e):
            return 1e300, np.zeros(2 * (len(w) - 2))
        if self.far is not None:
            w0, e0, g0 = self.far
            e += e0 + float(((w - w0) * g0).sum())
            g = g + g0
        return self._penalised(w, e + self.price * float(seg_len.sum()), g)

    def segment_hessians(self, w, step):
        """Hessian of every segment's exposure + λ · length, shape (E, 4, 4) over (a, b).

        A plain field takes the exact Hessian
        (:func:`~routeplan.core.exposure.segment_hessians_arrays`, closed forms of the
        second derivatives: one pass over the segment-site pairs, compiled with the
        ``[fast]`` extra). Otherwise the exposure part is by forward differences of the exact per-segment
        gradients: moving every other waypoint at once moves exactly one end of each
        segment, so the 4 columns of all segments come from 4 gradient evaluations (plus
        the one at ``w``, usually cached from the last objective call). Length part
        exact: ∂²L/∂a² = ∂²L/∂b² = −∂²L/∂a∂b = (I − u uᵀ) / L. ``step`` is the
        differences' step.
        """
        field = self.threats if self.curvature is None else self.curvature
        if EXACT_HESSIANS and isinstance(field, ThreatField) and field.plain and len(field):  # one pass over the pairs
            self.nfev += 1
            return segment_hessians_arrays(w[:-1], w[1:], *field.triple, float(self.price or 0.0))
        last = getattr(self, "_last", None)
        if self.curvature is not None:  # the end gradients of the threats the Hessians take
            out = route_objective_arrays(w, *field.triple, float(self.price or 0.0))
            _, ga0, gb0 = field.segment_exposure_grad(w[:-1], w[1:]) if out is None else out[:3]
            self.nfev += 1
        elif last is not None and last[0].shape == w.shape and np.array_equal(last[0], w):
            ga0, gb0 = last[1], last[2]
        else:
            _, ga0, gb0 = field.segment_exposure_grad(w[:-1], w[1:])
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
                    _, ga, gb = field.segment_exposure_grad(wp[:-1], wp[1:])
                    self.nfev += 1
                    col = np.where(moved_a, c, 2 + c)
                    hs[rows, :2, col] = (ga - ga0) / step
                    hs[rows, 2:, col] = (gb - gb0) / step
            hs = 0.5 * (hs + hs.transpose(0, 2, 1))
        if self.price:
            d = np.diff(w, axis=0)
            ln = np.hypot(d[:, 0], d[:, 1])
            ok = ln > 0
            u = np.divide(d, ln[:, None], out=np.zeros_like(d), where=ok[:, None])
            proj = np.eye(2)[None] - u[:, :, None] * u[:, None, :]
            proj *= np.divide(self.price, ln, out=np.zeros_like(ln), where=ok)[:, None, None]
            hs[:, :2, :2] += proj
            hs[:, 2:, 2:] += proj
            hs[:, :2, 2:] -= proj
            hs[:, 2:, :2] -= proj
        return hs

    def penalty_curvature(self, w):
        """2 μ on waypoints inside an obstacle (the penalty's curvature), else None."""
        if not self.obstacles or self.penalty_weight <= 0:
            return None
        import shapely

        inside = np.zeros(len(w), bool)
        for poly in self.obstacles:
            inside |= shapely.contains_xy(poly, w[:, 0], w[:, 1])
        return 2.0 * self.penalty_weight * inside if inside.any() else None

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
                pen += self.penalty_weight * float((v * v).sum())
                idx = np.flatnonzero(inside)
                np.add.at(grad, idx, 2.0 * self.penalty_weight * (1.0 - t) * v)
                np.add.at(grad, idx + 1, 2.0 * self.penalty_weight * t * v)
        return pen, grad



def banded_hessian(obj, x, step):
    """Hessian of the objective in symmetric banded (upper) form.

    The objective is a sum over segments, so waypoint i couples only with i - 1 and
    i + 1: the Hessian is block-tridiagonal with half-bandwidth 3 in the variables
    (x0, y0, x1, y1, ...). It is assembled from the 4 × 4 Hessian of every segment
    (:meth:`Objective.segment_hessians`), the obstacle penalty adding its curvature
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



def tangent_shift(ab, w, gamma):
    """Stiffen the Newton model along the route: add ``gamma`` · c_i · t_i t_iᵀ per waypoint.

    Sliding a waypoint along the route (tangent t_i) barely changes the objective, so
    the Hessian is nearly singular there and plain Newton steps slide waypoints far
    along the route, through threats, and back. Each waypoint's 2 × 2 diagonal block
    gets ``gamma`` times its own curvature across the route, c_i = n_iᵀ H_ii n_i, along
    t_i. The objective is unchanged; only the step is. ``ab`` is the upper banded
    Hessian of :func:`banded_hessian` (modified in place), ``w`` the full polyline.
    """
    t = w[2:] - w[:-2]
    t /= np.maximum(np.hypot(t[:, 0], t[:, 1]), 1e-300)[:, None]
    nx, ny = -t[:, 1], t[:, 0]
    hxx, hyy, hxy = ab[-1, 0::2], ab[-1, 1::2], ab[-2, 1::2]
    c = gamma * np.maximum(nx * nx * hxx + ny * ny * hyy + 2.0 * nx * ny * hxy, 0.0)
    ab[-1, 0::2] += c * t[:, 0] ** 2
    ab[-1, 1::2] += c * t[:, 1] ** 2
    ab[-2, 1::2] += c * t[:, 0] * t[:, 1]
NEWTON_LIMIT = "Newton: iteration limit"
NEWTON_SOFT = "Newton: stage gain below the stage tolerance"
NEWTON_STUCK = "Newton: no descent step"



COMPILED_STAGE = True
"""Run the stages that qualify in one compiled call (:mod:`routeplan.planning.newton_compiled`,
with numba): the same loop, the same result bit for bit. False runs every stage in Python."""

_ENDS = (NEWTON_LIMIT, NEWTON_STUCK, "Newton: relative reduction below tolerance", NEWTON_SOFT)
_compiled_module = None


def _compiled_stage(obj, x):
    """:mod:`~routeplan.planning.newton_compiled` when it takes this stage, else None: numba
    installed (and not ``ROUTEPLAN_KERNEL=numpy``), a plain threat field, no obstacle
    penalty, the exact Hessians (:data:`EXACT_HESSIANS`)."""
    global _compiled_module
    field = obj.threats
    if not (COMPILED_STAGE and EXACT_HESSIANS and len(x) and isinstance(field, ThreatField) and field.plain and len(field)
            and not (obj.obstacles and obj.penalty_weight > 0) and compiled_kernel_available()):
        return None
    if _compiled_module is None:
        try:
            from . import newton_compiled
        except ImportError:  # numba without the pieces it needs: the Python loop
            newton_compiled = False
        _compiled_module = newton_compiled
    return _compiled_module or None


@dataclass(frozen=True, eq=False)
class NewtonResult:
    """Outcome of :func:`newton_stage`."""

    waypoints: np.ndarray
    """The full polyline, start and goal included."""
    objective: float
    """The stage's objective (with the penalty and the linearised far field)."""
    nit: int
    message: str
    exposure: float = math.nan
    """The exposure of ``waypoints`` to all threats, bit for bit what
    ``ThreatField.route_exposure`` gives, when the compiled stage summed it so (no
    linearised threats, no penalty); else NaN (cost the route again)."""


def _free_system(ab, x, g, lo, hi):
    """Remove the variables held at a bound by the gradient from the Newton system (in place).

    Returns the gradient with those components zeroed, and the diagonal scale used for
    their rows.
    """
    diag_scale = float(np.max(np.abs(ab[-1]))) or 1.0
    gv = g.copy()
    if (x > lo).all() and (x < hi).all():  # the usual case: no waypoint on the bounds
        return gv, diag_scale
    g2 = gv.reshape(x.shape)
    active = np.flatnonzero((((x <= lo) & (g2 > 0)) | ((x >= hi) & (g2 < 0))).ravel())
    if active.size:  # rows and columns of the held variables cleared, their diagonal diag_scale
        for k in range(ab.shape[0]):  # band row -1 - k holds H[j - k, j] at column j
            ab[-1 - k, active] = 0.0
            ab[-1 - k, active[active + k < ab.shape[1]] + k] = 0.0
        ab[-1, active] = diag_scale
    gv[active] = 0.0
    return gv, diag_scale


def _all_finite(a):
    """``np.all(np.isfinite(a))``, from one sum when it is finite (a NaN or inf entry
    makes it NaN or inf)."""
    return math.isfinite(float(a.sum())) or bool(np.all(np.isfinite(a)))


def _damped_step(ab, gv, damping, diag_scale):
    """Solve (H + damping I) p = −g, damping 4x harder after each failed factorisation.

    Returns ``(p, damping)``; ``p`` is None when the Hessian is not finite or cannot be
    damped into a positive definite matrix (80 tries span 48 decades).
    """
    if not (_all_finite(ab) and np.isfinite(diag_scale)):
        return None, damping
    rhs = -gv
    for _ in range(80):
        damped = ab.copy()
        damped[-1] += damping
        # LAPACK's banded Cholesky solve, as scipy.linalg.solveh_banded calls it
        _, p, info = _pbsv(damped, rhs, lower=0)
        if info != 0:  # not positive definite (> 0), or an illegal value (< 0)
            damping = max(4.0 * damping, 1e-10 * diag_scale)
            continue
        return (p if _all_finite(p) else None), damping
    return None, damping


def _line_search(obj, x, p, f, slope, lo, hi, tries=30):
    """Backtracking (Armijo) along ``p``, projected onto the bounds: (t, x, f, g) or None."""
    t = 1.0
    for _ in range(tries):
        xn = np.clip(x + t * p, lo, hi)
        fn, gn = obj(xn.ravel())
        if fn <= f + 1e-4 * t * min(slope, 0.0):
            return t, xn, fn, gn
        t *= 0.5
    return None


def _model_gain(ab, x, g, lo, hi):
    """What the undamped Newton model ``ab`` (stiffened along the route) predicts is left
    to gain from ``x`` with gradient ``g``: ``½ gᵀ H⁻¹ g`` over the free variables (those
    the bounds do not hold, as :func:`_free_system` frees them), by LAPACK's banded
    Cholesky solve; ``inf`` where the model is not positive definite.

    A stage stops softly only where this is small, not only where its last step gained
    little: steps damped (Levenberg-Marquardt) far below Newton's each gain little while
    the route is still far from the stage's optimum. Measured: a single radar (start at
    range 0.4, goal at range 1, 55°) whose stages stopped on small gains at 65-513 points
    ended 0.1 % above the optimum, ``iteration_limit``, and a looser gain ended its plan
    0.15 % above it, ``converged``; a model that is not positive definite (across the
    route, a region of negative curvature) never lets a stage stop softly.
    """
    gv = g.copy()
    g2 = gv.reshape(x.shape)
    g2[((x <= lo) & (g2 > 0)) | ((x >= hi) & (g2 < 0))] = 0.0
    _, p, info = _pbsv(ab.copy(), gv, lower=0)  # LAPACK factors its copy in place
    if info != 0:
        return math.inf
    return 0.5 * float(_ddot(gv, p))


def _run_compiled(compiled, obj, x, lo, hi, step, maxiter, ftol, soft_iters, soft_ftol, hessian_reuse, gamma):
    """:func:`newton_stage` by :func:`routeplan.planning.newton_compiled.stage` (its arguments laid out)."""
    from ..core.kernel_numba import frozen, site_columns, runs_on_one_thread, thread_pool

    field = obj.threats
    sites, powers, laws = field.triple
    h_sites, h_powers, h_laws = (field if obj.curvature is None else obj.curvature).triple
    m1 = len(x) + 2
    w_far, e_far, g_far = obj.far if obj.far is not None else (np.zeros((m1, 2)), 0.0, np.zeros((m1, 2)))

    def f64(a):  # every array read-only: one build of the stage (kernel_numba.frozen)
        return frozen(a, np.float64)

    args = (f64(x), f64(obj.start), f64(obj.goal), *site_columns(sites, powers, laws), float(obj.price or 0.0),
            obj.far is not None, f64(w_far), float(e_far), f64(g_far), f64(lo), f64(hi), int(maxiter), float(ftol),
            -1 if soft_iters is None else int(soft_iters), float(soft_ftol), int(hessian_reuse), float(gamma),
            compiled.ROUTINES, obj.curvature is not None, *site_columns(h_sites, h_powers, h_laws))
    # the kernel calls the Python loop would thread, threaded too (the same numbers either way)
    segs = len(x) + 1
    par_obj = not runs_on_one_thread(segs, segs * len(sites))
    par_hess = not runs_on_one_thread(segs, 2 * segs * len(h_sites))  # as segment_hessians_arrays
    if par_obj or par_hess:
        with thread_pool(get_num_threads()) as held:
            xo, f, nit, end, nfev, e = compiled.stage(*args, held and par_obj, held and par_hess)
    else:
        xo, f, nit, end, nfev, e = compiled.stage(*args, False, False)
    obj.nfev += nfev
    obj._last = None  # the Python loop's gradient cache is not the compiled loop's
    return NewtonResult(obj.full(xo.ravel()), f, nit, _ENDS[end], e)


def newton_stage(obj, w0, scenario, maxiter, ftol, soft_iters=None, soft_ftol=0.0, hessian_reuse=3, gamma=0.1):
    """Damped Newton on the banded Hessian, projected onto the bounds.

    A handful of iterations reach the tolerance where L-BFGS needs thousands. The
    model is stiffened along the route (:func:`tangent_shift`) by ``gamma``, which
    shrinks after every full step and grows after a step had to be shortened, so
    steps move waypoints across the route (where the objective is decided) at Newton
    speed and along it only as far as the model can be trusted.

    Converged when a full, undamped step gains less than ``ftol`` (relative). After
    ``soft_iters`` steps it also stops once a step gains less than ``soft_ftol`` where
    the stiffened model predicts less than that left (:func:`_model_gain`): an
    intermediate resolution stage only has to warm-start the next one.

    Returns
    -------
    NewtonResult
    """
    xmin, ymin, xmax, ymax = scenario.bounds
    lo, hi = np.array([xmin, ymin]), np.array([xmax, ymax])
    # a seed outside the bounds starts from its projection: every step is projected, so
    # from outside the first would jump by the whole distance and no line search could pass
    x = into_bounds(w0, scenario.bounds)[1:-1].copy()
    step = 1e-7 * scenario.field_frame[1]
    compiled = _compiled_stage(obj, x)
    if compiled is not None:  # the same loop in one compiled call (planning/newton_compiled.py)
        return _run_compiled(compiled, obj, x, lo, hi, step, maxiter, ftol, soft_iters, soft_ftol, hessian_reuse,
                             gamma)
    f, g = obj(x.ravel())
    damping, nit, message = 0.0, 0, NEWTON_LIMIT
    ab0, age, small = None, 0, 0
    for nit in range(1, maxiter + 1):
        # the Hessian changes slowly near the optimum: reuse it for a few full steps
        if ab0 is None or age >= hessian_reuse:
            ab0, age = banded_hessian(obj, x, step), 0
        age += 1
        ab = ab0.copy()
        tangent_shift(ab, obj.full(x.ravel()), gamma)
        gv, diag_scale = _free_system(ab, x, g, lo, hi)
        p, damping = _damped_step(ab, gv, damping, diag_scale)
        if p is None:
            message = NEWTON_STUCK  # the Hessian overflowed or cannot be damped into shape
            break
        p = p.reshape(-1, 2)
        found = _line_search(obj, x, p, f, float(_ddot(gv, p.ravel())), lo, hi)  # BLAS, as the compiled loop
        if found is None:
            if age > 1:  # a stale Hessian: refresh before damping harder
                ab0 = None
                continue
            damping = max(10.0 * damping, 1e-6 * diag_scale)
            if damping > 1e12 * diag_scale:
                message = NEWTON_STUCK
                break
            continue
        t, xn, fn, gn = found
        if t == 1.0:
            damping *= 0.3
            gamma = max(0.3 * gamma, 1e-4)
        else:  # the model was far off: damp harder (Levenberg-Marquardt), stiffen, refresh
            damping = max(10.0 * damping, 1e-2 * diag_scale)
            gamma = min(10.0 * gamma, 10.0)
            ab0 = None
        gain = abs(f - fn) / max(abs(fn), 1e-300)
        x, f, g = xn, fn, gn
        if gain <= ftol and t == 1.0 and damping <= 1e-6 * diag_scale:
            message = "Newton: relative reduction below tolerance"
            break
        small = small + 1 if gain <= soft_ftol else 0
        if (soft_iters is not None and nit >= soft_iters and small and (t == 1.0 or small >= 3)
                and _model_gain(ab, x, g, lo, hi) <= soft_ftol * abs(f)):
            message = NEWTON_SOFT
            break
    return NewtonResult(obj.full(x.ravel()), f, nit, message)
