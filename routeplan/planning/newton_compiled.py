"""One resolution stage of the direct method in one compiled call (numba, extra ``[fast]``).

:func:`routeplan.planning.newton.newton_stage` spends most of a small stage's time
around the kernel, not in it: at 33 waypoints and 20 threats an iteration took about
0.56 ms on the 2-core VM, of which the segment arithmetic was under a tenth (Newton
bookkeeping, array allocation and dispatch between numpy calls). :func:`stage` runs the
same iteration, step for step and operation for operation, in one compiled loop: the
objective and Hessian kernels of :mod:`routeplan.core.kernel_numba` (their single-thread
builds), the same banded assembly, route stiffening and bound bookkeeping, numpy's
pairwise summation for the sums numpy takes, and the LAPACK and BLAS routines the
Python loop calls (``dpbsv``, ``dpbtrf``, ``ddot``, from scipy's own library, called
through their addresses). Its result is the Python loop's, bit for bit
(tests/test_newton_compiled.py).

It takes the stages that the Python loop would run on one thread: a plain threat field
(possibly a stage's near threats with the faint ones linearised,
:meth:`~routeplan.planning.newton.Objective.split_far_field`), no obstacle penalty, and
calls below the kernel's threaded size (:func:`applies`).
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from ..core import kernel_numba, series
from ..core.kernel_numba import (
    refresh_stale_cache,
    route_objective_parallel,
    route_objective_serial,
    segment_hessians_parallel,
    segment_hessians_serial,
)

__all__ = ["stage", "ROUTINES", "LIMIT", "STUCK", "CONVERGED", "SOFT"]

LIMIT, STUCK, CONVERGED, SOFT = 0, 1, 2, 3
"""The stage's end, as :func:`stage` returns it (the messages of ``newton``)."""


def _address(module, name):
    """The address of a routine that scipy exports to Cython (``__pyx_capi__`` capsules)."""
    capsule = module.__pyx_capi__[name]
    api = ctypes.pythonapi
    api.PyCapsule_GetName.restype = ctypes.c_char_p
    api.PyCapsule_GetName.argtypes = [ctypes.py_object]
    api.PyCapsule_GetPointer.restype = ctypes.c_void_p
    api.PyCapsule_GetPointer.argtypes = [ctypes.py_object, ctypes.c_char_p]
    return api.PyCapsule_GetPointer(capsule, api.PyCapsule_GetName(capsule))


def _routines():
    """Addresses of LAPACK's ``dpbsv`` and ``dpbtrf`` and BLAS's ``ddot`` (scipy's build)."""
    import scipy.linalg.cython_blas as blas
    import scipy.linalg.cython_lapack as lapack

    return np.array([_address(lapack, "dpbsv"), _address(lapack, "dpbtrf"), _address(blas, "ddot")], np.intp)


ROUTINES = _routines()


def _pointer_call(n_args, returns_double):
    """An intrinsic calling the C routine at an address with ``n_args`` pointer arguments
    (the address is an argument, so the compiled code can be cached)."""

    def call(typingctx, fn, *args):
        ret = types.float64 if returns_double else types.void
        sig = ret(types.intp, *([types.intp] * n_args))

        def codegen(context, builder, signature, values):
            ptr = ir.IntType(8).as_pointer()
            fnty = ir.FunctionType(ir.DoubleType() if returns_double else ir.VoidType(), [ptr] * n_args)
            f = builder.inttoptr(values[0], fnty.as_pointer())
            out = builder.call(f, [builder.inttoptr(v, ptr) for v in values[1:]])
            return out if returns_double else context.get_dummy_value()

        return sig, codegen

    # numba reads the intrinsic's arity from its signature: spell it out
    names = ", ".join(f"a{i}" for i in range(n_args))
    scope = {"call": call}
    exec(f"def _call(typingctx, fn, {names}):\n    return call(typingctx, fn, {names})", scope)  # noqa: S102
    return intrinsic(scope["_call"])


_call9 = _pointer_call(9, False)  # dpbsv(uplo, n, kd, nrhs, ab, ldab, b, ldb, info)
_call6 = _pointer_call(6, False)  # dpbtrf(uplo, n, kd, ab, ldab, info)
_call5 = _pointer_call(5, True)  # ddot(n, x, incx, y, incy)


@njit(cache=True, error_model="numpy")
def _block(a, lo, n):
    """numpy's pairwise sum of ``a[lo:lo + n]`` for ``n <= 128``: 8 accumulators."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - n % 8:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True, error_model="numpy")
def _pairwise(a, lo, n):
    """``a[lo:lo + n].sum()`` as numpy sums a contiguous float64 array: blocks of at most
    128 (:func:`_block`), halves (a multiple of 8 first) added up the tree. numba's cache
    cannot reload a recursive function, so the tree is walked with a stack."""
    if n <= 128:
        return _block(a, lo, n)
    task_lo, task_n = np.empty(128, np.int64), np.empty(128, np.int64)
    task_open = np.empty(128, np.bool_)
    vals = np.empty(128)
    top, nv = 1, 0
    task_lo[0], task_n[0], task_open[0] = lo, n, False
    while top:
        top -= 1
        tl, tn, opened = task_lo[top], task_n[top], task_open[top]
        if tn <= 128:
            vals[nv] = _block(a, tl, tn)
            nv += 1
        elif opened:  # both halves done: add them, the left first
            vals[nv - 2] = vals[nv - 2] + vals[nv - 1]
            nv -= 1
        else:
            n2 = tn // 2
            n2 -= n2 % 8
            task_lo[top], task_n[top], task_open[top] = tl, tn, True
            task_lo[top + 1], task_n[top + 1], task_open[top + 1] = tl + n2, tn - n2, False
            task_lo[top + 2], task_n[top + 2], task_open[top + 2] = tl, n2, False
            top += 3
    return vals[0]


@njit(cache=True, error_model="numpy")
def _max(a, b):
    """Python's ``max(a, b)``."""
    return b if b > a else a


@njit(cache=True, error_model="numpy")
def _min(a, b):
    """Python's ``min(a, b)``."""
    return b if b < a else a


@njit(cache=True, error_model="numpy")
def _np_maximum(a, b):
    """``np.maximum(a, b)`` (a NaN propagates)."""
    return a if (a >= b or a != a) else b


@njit(cache=True, error_model="numpy")
def _clip(v, lo, hi):
    """``np.clip(v, lo, hi)`` (numpy's ``min(max(v, lo), hi)``, a NaN propagating)."""
    v = v if (v != v or v > lo) else lo
    return v if (v != v or v < hi) else hi


@njit(cache=True, error_model="numpy")
def _full(x, start, goal, w):
    """The polyline: ``start``, the interior waypoints ``x`` (m, 2), ``goal``, into ``w``."""
    m = x.shape[0]
    w[0, 0], w[0, 1] = start[0], start[1]
    for i in range(m):
        w[i + 1, 0], w[i + 1, 1] = x[i, 0], x[i, 1]
    w[m + 1, 0], w[m + 1, 1] = goal[0], goal[1]


@njit(cache=True, error_model="numpy")
def _objective(x, start, goal, xs, ys, powers, laws, price, far, w0, e0, g0, w, g, ga, gb, value, seg_len, grad,
               lin, threaded):
    """``Objective.__call__`` (its compiled path): the objective at ``x``, its gradient of
    the interior waypoints into ``g`` (m, 2), the end gradients into ``ga``, ``gb``.
    Returns ``(f, evaluated)``: ``evaluated`` False when the route is not finite (then
    the end gradients are not the route's)."""
    _full(x, start, goal, w)
    m1 = w.shape[0]
    finite = True
    for i in range(m1):
        if not (math.isfinite(w[i, 0]) and math.isfinite(w[i, 1])):
            finite = False
    if not finite:
        g[:] = 0.0
        return 1e300, False
    n_seg = m1 - 1
    value[:] = 0.0
    ga[:] = 0.0
    gb[:] = 0.0
    if threaded:
        route_objective_parallel(w, xs, ys, powers, laws, price, value, ga, gb, grad, seg_len)
    else:
        route_objective_serial(w, xs, ys, powers, laws, price, value, ga, gb, grad, seg_len)
    e = _pairwise(value, 0, n_seg)
    if not math.isfinite(e):
        g[:] = 0.0
        return 1e300, True
    if far:
        for i in range(m1):
            for c in range(2):
                lin[2 * i + c] = (w[i, c] - w0[i, c]) * g0[i, c]
        e += e0 + _pairwise(lin, 0, 2 * m1)
        for i in range(m1):
            for c in range(2):
                grad[i, c] = grad[i, c] + g0[i, c]
    f = e + price * _pairwise(seg_len, 0, n_seg)
    for i in range(m1 - 2):
        g[i, 0], g[i, 1] = grad[i + 1, 0], grad[i + 1, 1]
    return f, True


@njit(cache=True, error_model="numpy")
def _banded(w, xs, ys, powers, laws, price, hs, ab, threaded):
    """:func:`~routeplan.planning.newton.banded_hessian` (no penalty) into ``ab`` (4, 2m)."""
    if threaded:
        segment_hessians_parallel(w[:-1], w[1:], xs, ys, powers, laws, price, hs)
    else:
        segment_hessians_serial(w[:-1], w[1:], xs, ys, powers, laws, price, hs)
    m = w.shape[0] - 2
    ab[:] = 0.0
    for q in range(m):
        d00 = hs[q, 2, 2] + hs[q + 1, 0, 0]
        d01 = hs[q, 2, 3] + hs[q + 1, 0, 1]
        d10 = hs[q, 3, 2] + hs[q + 1, 1, 0]
        d11 = hs[q, 3, 3] + hs[q + 1, 1, 1]
        ab[3, 2 * q] = d00
        ab[3, 2 * q + 1] = d11
        ab[2, 2 * q + 1] = 0.5 * (d01 + d10)
        if q < m - 1:  # rows of waypoint q + 1, columns of waypoint q + 2
            o = q + 1
            ab[2, 2 * q + 2] = hs[o, 1, 2]
            ab[1, 2 * q + 2] = hs[o, 0, 2]
            ab[1, 2 * q + 3] = hs[o, 1, 3]
            ab[0, 2 * q + 3] = hs[o, 0, 3]


@njit(cache=True, error_model="numpy")
def _tangent_shift(ab, w, gamma):
    """:func:`~routeplan.planning.newton.tangent_shift`, in place."""
    m = w.shape[0] - 2
    for i in range(m):
        tx = w[i + 2, 0] - w[i, 0]
        ty = w[i + 2, 1] - w[i, 1]
        norm = _np_maximum(math.hypot(tx, ty), 1e-300)
        tx /= norm
        ty /= norm
        nx, ny = -ty, tx
        hxx, hyy, hxy = ab[3, 2 * i], ab[3, 2 * i + 1], ab[2, 2 * i + 1]
        c = gamma * _np_maximum(nx * nx * hxx + ny * ny * hyy + 2.0 * nx * ny * hxy, 0.0)
        ab[3, 2 * i] += c * (tx * tx)
        ab[3, 2 * i + 1] += c * (ty * ty)
        ab[2, 2 * i + 1] += c * tx * ty


@njit(cache=True, error_model="numpy")
def _free_system(ab, x, g, lo, hi, gv):
    """``newton._free_system``: the held variables' rows and columns cleared (in place),
    the free gradient into ``gv``; returns the diagonal scale."""
    n = ab.shape[1]
    diag_scale = 0.0
    nan = False
    for j in range(n):
        v = abs(ab[3, j])
        if v != v:
            nan = True
        elif v > diag_scale:
            diag_scale = v
    diag_scale = math.nan if nan else (diag_scale if diag_scale != 0.0 else 1.0)
    m = x.shape[0]
    inside = True
    for i in range(m):
        for c in range(2):
            gv[2 * i + c] = g[i, c]
            if not (x[i, c] > lo[c] and x[i, c] < hi[c]):
                inside = False
    if inside:
        return diag_scale
    for i in range(m):
        for c in range(2):
            j = 2 * i + c
            if (x[i, c] <= lo[c] and g[i, c] > 0) or (x[i, c] >= hi[c] and g[i, c] < 0):
                for k in range(4):
                    ab[3 - k, j] = 0.0
                    if j + k < n:
                        ab[3 - k, j + k] = 0.0
                gv[j] = 0.0
    for i in range(m):
        for c in range(2):
            j = 2 * i + c
            if (x[i, c] <= lo[c] and g[i, c] > 0) or (x[i, c] >= hi[c] and g[i, c] < 0):
                ab[3, j] = diag_scale
    return diag_scale


@njit(cache=True, error_model="numpy")
def _factor_solve(fns, ab, damping, rhs, band, p, iw):
    """``dpbsv`` on ``ab`` with ``damping`` added to its diagonal and right-hand side
    ``rhs``: the solution into ``p``; returns LAPACK's ``info``."""
    n = ab.shape[1]
    for j in range(n):
        for k in range(4):
            band[j, k] = ab[k, j]  # Fortran (4, n) is C (n, 4)
        band[j, 3] += damping
        p[j] = rhs[j]
    iw[0], iw[1], iw[2], iw[3], iw[4], iw[5], iw[6] = 85, n, 3, 1, 4, n, 0  # 'U', n, kd, nrhs, ldab, ldb, info
    base = iw.ctypes.data
    _call9(fns[0], base, base + 4, base + 8, base + 12, band.ctypes.data, base + 16, p.ctypes.data, base + 20,
           base + 24)
    return iw[6]


@njit(cache=True, error_model="numpy")
def _dot(fns, x, y, iw):
    """BLAS ``ddot`` (numpy's ``x @ y`` calls it too)."""
    iw[0], iw[1] = x.shape[0], 1
    base = iw.ctypes.data
    return _call5(fns[2], base, x.ctypes.data, base + 4, y.ctypes.data, base + 4)


@njit(cache=True, error_model="numpy")
def _model_gain(fns, ab, x, g, lo, hi, gv, band, p, iw):
    """``newton._model_gain``: ``½ gᵀ H⁻¹ g`` of the undamped model ``ab`` over the free
    variables at ``x`` (``dpbsv``, ``ddot``; ``gv``, ``band``, ``p`` scratch), ``inf``
    where it is not positive definite."""
    m = x.shape[0]
    for i in range(m):
        for c in range(2):
            held = (x[i, c] <= lo[c] and g[i, c] > 0) or (x[i, c] >= hi[c] and g[i, c] < 0)
            gv[2 * i + c] = 0.0 if held else g[i, c]
    if _factor_solve(fns, ab, 0.0, gv, band, p, iw) != 0:
        return math.inf
    return 0.5 * _dot(fns, gv, p, iw)


@njit(cache=True, error_model="numpy")
def _all_finite(a):
    for v in a.ravel():
        if not math.isfinite(v):
            return False
    return True


@njit(cache=True, error_model="numpy")
def _damped_step(fns, ab, gv, damping, diag_scale, rhs, band, p, iw):
    """``newton._damped_step``: (H + damping I) p = −g into ``p``; returns ``(found, damping)``."""
    if not (_all_finite(ab) and math.isfinite(diag_scale)):
        return False, damping
    for j in range(gv.shape[0]):
        rhs[j] = -gv[j]
    for _ in range(80):
        if _factor_solve(fns, ab, damping, rhs, band, p, iw) != 0:
            damping = _max(4.0 * damping, 1e-10 * diag_scale)
            continue
        return _all_finite(p), damping
    return False, damping


@njit(cache=True, error_model="numpy")
def _evaluate(x, prob, g, grads):
    """The objective at ``x`` (``prob`` the field and route ends, ``grads`` the buffers)."""
    start, goal, xs, ys, powers, laws, price, far, w0, e0, g0, par_obj, par_hess, sub, curv = prob
    w, ga, gb, value, seg_len, grad, lin = grads
    return _objective(x, start, goal, xs, ys, powers, laws, price, far, w0, e0, g0, w, g, ga, gb, value, seg_len,
                      grad, lin, par_obj)


@njit(cache=True, error_model="numpy")
def _exposure_at(f, ok, far, grads):
    """The exposure of the route just evaluated, summed as :func:`_objective` summed it
    (its segments' values, pairwise: the numbers and the order of
    ``ThreatField.route_exposure``, so the refiner need not cost the stage's route
    again), or NaN where it is not that: linearised threats, or a route that is not
    finite."""
    if far or not ok or not f < 1e300:
        return math.nan
    return _pairwise(grads[3], 0, grads[3].shape[0])


@njit(cache=True, error_model="numpy")
def _line_search(x, p, f, slope, lo, hi, prob, xn, gn, grads):
    """``newton._line_search``: backtracking (Armijo) from ``x`` along ``p``, projected
    onto the bounds, into ``xn``, ``gn``. Returns ``(accepted, t, fn, calls, last_ok)``:
    ``last_ok`` whether the last call evaluated (its end gradients are in ``grads``)."""
    m = x.shape[0]
    t = 1.0
    ok = False
    for k in range(30):
        for i in range(m):
            for c in range(2):
                xn[i, c] = _clip(x[i, c] + t * p[2 * i + c], lo[c], hi[c])
        fn, ok = _evaluate(xn, prob, gn, grads)
        if fn <= f + 1e-4 * t * _min(slope, 0.0):
            return True, t, fn, k + 1, ok
        t *= 0.5
    return False, t, 0.0, 30, ok


@njit(cache=True, error_model="numpy")
def _hessian(x, prob, hs, ab0, w):
    """``banded_hessian`` at ``x`` into ``ab0``: the exact segment Hessians of the Hessians'
    own threats when they are fewer (``prob``'s curvature arrays), else of all. Returns
    the evaluations (1)."""
    start, goal, xs, ys, powers, laws, price, far, w0, e0, g0, par_obj, par_hess, sub, curv = prob
    _full(x, start, goal, w)
    if sub:
        hxs, hys, hpowers, hlaws = curv
        _banded(w, hxs, hys, hpowers, hlaws, price, hs, ab0, par_hess)
    else:
        _banded(w, xs, ys, powers, laws, price, hs, ab0, par_hess)
    return 1


@njit(cache=True, error_model="numpy", nogil=True)
def stage(x, start, goal, xs, ys, powers, laws, price, far, w0, e0, g0, lo, hi, maxiter, ftol, soft_iters,
          soft_ftol, hessian_reuse, gamma, fns, sub, hxs, hys, hpowers, hlaws, par_obj, par_hess):
    """:func:`~routeplan.planning.newton.newton_stage`'s loop, compiled (see the module).

    ``x`` (m, 2) the interior waypoints, already in the bounds ``lo``, ``hi``; ``far``
    with ``w0``, ``e0``, ``g0`` the linearised threats (``Objective.far``); ``soft_iters``
    negative for None; ``fns`` :data:`ROUTINES`; ``sub`` with ``hxs`` … ``hlaws`` the
    threats the Hessians take when they are fewer (``Objective.curvature``); ``par_obj``, ``par_hess`` whether the
    objective and the Hessians take the kernels' threaded builds (:func:`~routeplan.core.kernel_numba.thread_pool`).
    Returns ``(x, f, nit, end, nfev, e)``, ``end`` one of :data:`LIMIT`, :data:`STUCK`,
    :data:`CONVERGED`, :data:`SOFT`, ``e`` the exposure at ``x`` (:func:`_exposure_at`).
    """
    m, n = x.shape[0], 2 * x.shape[0]
    prob = (start, goal, xs, ys, powers, laws, price, far, w0, e0, g0, par_obj, par_hess, sub, (hxs, hys, hpowers, hlaws))
    grads = (np.empty((m + 2, 2)), np.zeros((m + 1, 2)), np.zeros((m + 1, 2)), np.zeros(m + 1), np.empty(m + 1),
             np.empty((m + 2, 2)), np.empty(2 * m + 4))  # w, ga, gb, value, seg_len, grad, lin
    g, gn, xn, hs = np.empty((m, 2)), np.empty((m, 2)), np.empty((m, 2)), np.empty((m + 1, 4, 4))
    ab0, ab, band = np.zeros((4, n)), np.zeros((4, n)), np.empty((n, 4))
    gv, rhs, p, iw = np.empty(n), np.empty(n), np.empty(n), np.zeros(8, np.int32)
    x = x.copy()
    f, ok = _evaluate(x, prob, g, grads)
    e = _exposure_at(f, ok, far, grads)
    nfev, damping, nit, end = 1, 0.0, 0, LIMIT
    have_ab0, age, small = False, 0, 0
    for it in range(1, maxiter + 1):
        nit = it
        if not have_ab0 or age >= hessian_reuse:
            nfev += _hessian(x, prob, hs, ab0, grads[0])
            have_ab0, age = True, 0
        age += 1
        ab[:] = ab0
        _full(x, start, goal, grads[0])
        _tangent_shift(ab, grads[0], gamma)
        diag_scale = _free_system(ab, x, g, lo, hi, gv)
        found, damping = _damped_step(fns, ab, gv, damping, diag_scale, rhs, band, p, iw)
        if not found:
            end = STUCK  # the Hessian overflowed or cannot be damped into shape
            break
        accepted, t, fn, calls, ok = _line_search(x, p, f, _dot(fns, gv, p, iw), lo, hi, prob, xn, gn, grads)
        nfev += calls
        if not accepted:
            if age > 1:  # a stale Hessian: refresh before damping harder
                have_ab0 = False
                continue
            damping = _max(10.0 * damping, 1e-6 * diag_scale)
            if damping > 1e12 * diag_scale:
                end = STUCK
                break
            continue
        if t == 1.0:
            damping, gamma = damping * 0.3, _max(0.3 * gamma, 1e-4)
        else:  # the model was far off: damp harder (Levenberg-Marquardt), stiffen, refresh
            damping, gamma = _max(10.0 * damping, 1e-2 * diag_scale), _min(10.0 * gamma, 10.0)
            have_ab0 = False
        gain = abs(f - fn) / _max(abs(fn), 1e-300)
        x[:] = xn
        g[:] = gn
        f, e = fn, _exposure_at(fn, ok, far, grads)  # the line search evaluated xn last
        if gain <= ftol and t == 1.0 and damping <= 1e-6 * diag_scale:
            end = CONVERGED
            break
        small = small + 1 if gain <= soft_ftol else 0
        if (soft_iters >= 0 and it >= soft_iters and small > 0 and (t == 1.0 or small >= 3)
                and _model_gain(fns, ab, x, g, lo, hi, gv, band, p, iw) <= soft_ftol * abs(f)):
            end = SOFT
            break
    return x, f, nit, end, nfev, e

refresh_stale_cache(globals(), [kernel_numba.__file__, series.__file__])  # the kernels' code is in the builds
