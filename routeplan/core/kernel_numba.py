"""The segment-exposure kernels compiled with numba (extra ``[fast]``).

The same stable formulas as :mod:`routeplan.core.exposure` (distance-to-line form,
z = tan(θ/2) = dL/D, series for small θ), evaluated pair by pair in compiled loops
instead of ~60 array operations:

* :func:`segment_exposure_grad_compiled`: every segment against every site, one
  thread (the refiner's small calls, where the numpy kernel's time is the fixed cost of
  its array operations) or all threads (large calls, ``parallel=True``: one segment per
  iteration, so no two threads write the same output);
* :func:`segment_exposure_lists_compiled`: segment ``i`` against its own list of
  sources (CSR arrays): the near/far split of :mod:`routeplan.core.farfield`.

Results agree with the numpy kernel to rounding (tests/test_kernel_compiled.py).
"""

from __future__ import annotations

import math
import threading
import types

import numba
import numpy as np
from numba import njit, prange

from .series import C3_TERM, C5_TERM, PASSIVE, RADAR, SERIES_THETA

__all__ = ["segment_exposure_grad_compiled", "segment_exposure_lists_compiled"]

_C3 = np.array(C3_TERM)
_C5 = np.array(C5_TERM)
_CUT = 0.5 * SERIES_THETA


@njit(cache=True, inline="always")
def _horner(c, x):
    out = x * c[-1]
    for i in range(c.shape[0] - 2, 0, -1):
        out += c[i]
        out *= x
    return out + c[0]


@njit(cache=True, inline="always")
def _pair(ax, ay, bx, by, ux, uy, seg_len, sx, sy, pw, k, want_grad, c3, c5, cut):
    """One segment (a → b, unit direction u, length L > 0) against one site.

    Returns ``(kind, I_k p, f1 p, f2 p, (f1 - f2) h/L p, k h t1 I_{k+2}/L p,
    k h t2 I_{k+2}/L p)`` with kind 0 (a pair), 1 (the segment touches the site).
    """
    w1x, w1y = ax - sx, ay - sy
    w2x, w2y = bx - sx, by - sy
    hl = w2x * w1y - w2y * w1x
    dot = w1x * w2x + w1y * w2y
    rho1 = math.sqrt(w1x * w1x + w1y * w1y)
    rho2 = math.sqrt(w2x * w2x + w2y * w2y)
    r12 = rho1 * rho2
    den = abs(dot) + r12
    d_big = (hl * hl) / den if den > 0.0 else math.nan
    d_big += 2.0 * max(dot, 0.0)
    if not d_big > 0.0:
        return 1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    rsum = rho1 + rho2
    z = max(abs(hl) / d_big, 1e-300)
    atanz = math.atan(z)
    ld = seg_len / d_big
    inv2 = (rsum / r12) * (rsum / r12)
    # 2 I_4 = g^3 c3(theta) + ld inv^2
    if atanz >= cut:
        radar2 = (2.0 * atanz - 2.0 * z / (1.0 + z * z)) * (ld / z) ** 3 + inv2 * ld
    else:
        ul = atanz / z * ld
        radar2 = inv2 * ld + ul * ul * ul * _horner(c3, atanz * atanz)
    g = 2.0 * ld * (atanz / z)
    ik = 0.5 * radar2 if k == 4 else g
    if not want_grad:
        return 0, ik * pw, 0.0, 0.0, 0.0, 0.0, 0.0
    t1 = w1x * ux + w1y * uy
    f1 = 1.0 / (rho1 * rho1)
    f2 = 1.0 / (rho2 * rho2)
    if k == 4:
        f1 *= f1
        f2 *= f2
        zz1 = z * z + 1.0
        nxt = ld * ld * ld * inv2 / zz1 + inv2 * inv2 * ld * (2.0 - zz1) * 0.125
        if atanz >= cut:
            th = 2.0 * atanz
            sn = 2.0 * z / zz1
            cs = (1.0 - z * z) / zz1
            c5v = (0.375 * th - 0.5 * sn + 0.125 * sn * cs) / th ** 5
        else:
            c5v = _horner(c5, atanz * atanz)
        g2 = g * g
        nxt += g * g2 * g2 * c5v
    else:
        nxt = radar2 * 0.5
    h_over_l = hl / (seg_len * seg_len)
    nxt *= h_over_l * k
    return 0, ik * pw, f1 * pw, f2 * pw, (f1 - f2) * h_over_l * pw, nxt * t1 * pw, nxt * (t1 + seg_len) * pw


@njit(cache=True, inline="always")
def _segment(i, a, b, xs, ys, powers, laws, lo, hi, want_grad, c3, c5, cut, value, grad_a, grad_b):
    """Segment ``i`` against the sources ``lo:hi``; writes row ``i`` of the outputs."""
    ax, ay, bx, by = a[i, 0], a[i, 1], b[i, 0], b[i, 1]
    vx, vy = bx - ax, by - ay
    seg_len = math.sqrt(vx * vx + vy * vy)
    val = s1 = s2 = sd = sr1 = sr2 = 0.0
    if seg_len == 0.0:  # no length, no exposure; a hit still counts
        for j in range(lo, hi):
            if ax == xs[j] and ay == ys[j] and powers[j] != 0.0:
                val = math.inf
        value[i] += val
        return
    ux, uy = vx / seg_len, vy / seg_len
    for j in range(lo, hi):
        pw = powers[j]
        kind, v, f1, f2, d, r1, r2 = _pair(ax, ay, bx, by, ux, uy, seg_len, xs[j], ys[j], pw, laws[j], want_grad,
                                          c3, c5, cut)
        if kind == 1:
            if pw != 0.0:
                val = math.inf
            continue
        val += v
        s1 += f1
        s2 += f2
        sd += d
        sr1 += r1
        sr2 += r2
    value[i] += val
    if want_grad:
        ga_u, ga_n = -s1, sd - sr2
        gb_u, gb_n = s2, -sd + sr1
        grad_a[i, 0] += ga_u * ux - ga_n * uy
        grad_a[i, 1] += ga_u * uy + ga_n * ux
        grad_b[i, 0] += gb_u * ux - gb_n * uy
        grad_b[i, 1] += gb_u * uy + gb_n * ux


def _dense_py(a, b, xs, ys, powers, laws, want_grad, c3, c5, cut, value, grad_a, grad_b):
    n = xs.shape[0]
    for i in prange(a.shape[0]):
        _segment(i, a, b, xs, ys, powers, laws, 0, n, want_grad, c3, c5, cut, value, grad_a, grad_b)


def _lists_py(a, b, group, ptr, xs, ys, powers, laws, want_grad, c3, c5, cut, value, grad_a, grad_b):
    for i in prange(a.shape[0]):
        g = group[i]
        _segment(i, a, b, xs, ys, powers, laws, ptr[g], ptr[g + 1], want_grad, c3, c5, cut, value, grad_a, grad_b)


def _compiled(py_func, parallel):
    """``py_func`` compiled (threaded with ``parallel``). numba's cache is keyed by the
    function's qualified name, so the threaded build compiles a renamed copy."""
    if parallel:
        py_func = types.FunctionType(py_func.__code__, py_func.__globals__, py_func.__name__ + "_parallel")
        py_func.__qualname__ = py_func.__name__
    return njit(cache=True, parallel=parallel)(py_func)


_dense_serial = _compiled(_dense_py, False)
_dense_parallel = _compiled(_dense_py, True)
_lists_serial = _compiled(_lists_py, False)
_lists_parallel = _compiled(_lists_py, True)

PARALLEL_PAIRS = 1 << 17
"""Calls with at least this many segment-site pairs run on all threads."""

_pool = threading.Lock()  # numba's default thread pool takes one parallel call at a time


def _run(serial, parallel, pairs, n_seg, args, want_grad, threads):
    value = np.zeros(n_seg)
    grad_a = np.zeros((n_seg, 2))
    grad_b = np.zeros((n_seg, 2))
    tail = (want_grad, _C3, _C5, _CUT, value, grad_a, grad_b)
    threads = min(threads or numba.config.NUMBA_NUM_THREADS, numba.config.NUMBA_NUM_THREADS)
    if pairs >= PARALLEL_PAIRS and threads > 1 and _pool.acquire(blocking=False):
        try:
            numba.set_num_threads(threads)
            parallel(*args, *tail)
        finally:
            _pool.release()
    else:  # small, single-threaded by request, or another thread holds the pool
        serial(*args, *tail)
    return value, grad_a, grad_b


def _f64(x):
    return np.ascontiguousarray(x, dtype=np.float64)


def segment_exposure_grad_compiled(a, b, sites, powers, laws, want_grad=True, threads=None):
    """Exposure and endpoint gradients of each segment against every site (validated arrays).

    Returns ``(value, grad_a, grad_b)``, as the numpy kernel (gradients zero with
    ``want_grad=False``). ``threads``: at most this many threads for a large call
    (default: numba's).
    """
    sites = _f64(sites).reshape(-1, 2)
    args = (_f64(a), _f64(b), _f64(sites[:, 0]), _f64(sites[:, 1]), _f64(powers),
            np.ascontiguousarray(laws, dtype=np.int64))
    return _run(_dense_serial, _dense_parallel, a.shape[0] * sites.shape[0], a.shape[0], args, want_grad,
                threads)


def segment_exposure_lists_compiled(a, b, group, ptr, sources, powers, laws, want_grad=True, threads=None):
    """Exposure and endpoint gradients of segment ``i`` against the sources
    ``ptr[group[i]]:ptr[group[i] + 1]`` (``sources`` (S, 2), ``powers``, ``laws`` (S,))."""
    sources = _f64(sources).reshape(-1, 2)
    group = np.ascontiguousarray(group, dtype=np.int64)
    ptr = np.ascontiguousarray(ptr, dtype=np.int64)
    pairs = int((ptr[group + 1] - ptr[group]).sum()) if group.size else 0
    args = (_f64(a), _f64(b), group, ptr, _f64(sources[:, 0]), _f64(sources[:, 1]), _f64(powers),
            np.ascontiguousarray(laws, dtype=np.int64))
    return _run(_lists_serial, _lists_parallel, pairs, a.shape[0], args, want_grad, threads)


assert RADAR == 4 and PASSIVE == 2  # the compiled loop spells the laws out
