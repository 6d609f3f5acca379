"""The segment-exposure kernels compiled with numba (extra ``[fast]``).

The same stable formulas as :mod:`routeplan.core.exposure` (distance-to-line form,
z = tan(θ/2) = dL/D, series for small θ), evaluated pair by pair in compiled loops
instead of ~60 array operations. Each pair's terms are branch-free (both laws and both
sides of the series cut computed and one selected; :func:`atan_nonneg` instead of
libm's ``atan``), so the loop over a segment's sites vectorises; its terms are then
summed in the sites' order:

* :func:`segment_exposure_grad_compiled`: every segment against every site, one
  thread (the refiner's small calls, where the numpy kernel's time is the fixed cost of
  its array operations) or all threads (large calls, ``parallel=True``: one segment per
  iteration, so no two threads write the same output);
* :func:`segment_exposure_lists_compiled`: segment ``i`` against its own list of
  sources (CSR arrays): the near/far split of :mod:`routeplan.core.farfield`;
* :func:`segment_quadrature_lists_compiled`: the same lists' distant sources by
  Gauss-Legendre quadrature (their certified error bound is the split's).

Results agree with the numpy kernel to rounding (tests/test_kernel_compiled.py).
"""

from __future__ import annotations

import contextlib
import math
import os
import threading
import types

import numba
import numpy as np
from numba import njit, prange

from .series import C3_TERM, C5_TERM, PASSIVE, RADAR, SERIES_THETA

# numba gives LLVM the symbols of its parallel runtime (``allocate_sched``, …) only when it
# launches its threads. The compiled Newton stage calls the threaded kernels; compiled in a
# process whose kernels were loaded from the cache and had not run threaded yet, it
# aborted the process ("LLVM ERROR: Symbol not found: allocate_sched", seen once with
# an old cache that also made a one-radar plan segfault: benchmarks/RESULTS.md). So the
# threads are launched before any build is compiled or loaded.
numba.get_num_threads()

__all__ = ["segment_exposure_grad_compiled", "route_exposure_per_site_compiled", "segment_exposure_lists_compiled", "segment_quadrature_lists_compiled",
           "segment_hessians_compiled", "route_objective_compiled", "route_objective_serial", "segment_hessians_serial",
           "route_objective_parallel", "segment_hessians_parallel", "runs_on_one_thread", "thread_pool", "refresh_stale_cache"]

_C3 = tuple(C3_TERM)
_C5 = tuple(C5_TERM)
_CUT = 0.5 * SERIES_THETA
assert len(_C3) == 7 and len(_C5) == 5  # the compiled Horner rules spell them out

# atan on [0, tan(π/8)]: x + x t P(t), t = x², P of degree 10 fitted to (atan(x)/x - 1)/t by
# least squares at Chebyshev nodes in 40-digit arithmetic (max relative error 7e-18
# before rounding); larger arguments are reduced by π/4 + atan((z-1)/(z+1)) and
# π/2 - atan(1/z). Branch-free, so that the loops over sites vectorise (libm's atan
# does not), and within 2 ulp of the exact value (tests/test_kernel_compiled.py).
_ATAN_P = (-0.3333333333333333, 0.19999999999995652, -0.1428571428469138, 0.11111111017100327,
           -0.0909090464769568, 0.07692184699371778, -0.06664531369805009, 0.05858311810501153,
           -0.05086254885823143, 0.039253696320618564, -0.01920252926841228)
_TAN_PI8 = math.tan(math.pi / 8)
_TAN_3PI8 = math.tan(3 * math.pi / 8)
_PI2_LO = 6.123233995736766e-17
"""π/2 − fl(π/2)."""


@njit(cache=True, inline="always", error_model="numpy")
def atan_nonneg(z):
    """atan(z) for z >= 0 (NaN for NaN), without a branch or a libm call."""
    p = _ATAN_P
    small = z <= _TAN_PI8
    big = z > _TAN_3PI8
    num = z if small else (-1.0 if big else z - 1.0)
    den = 1.0 if small else (z if big else z + 1.0)
    base = 0.0 if small else (0.5 * math.pi if big else 0.25 * math.pi)
    base_lo = 0.0 if small else (_PI2_LO if big else 0.5 * _PI2_LO)  # π/2, π/4 beyond double
    x = num / den
    t = x * x
    s = ((((((((((p[10] * t + p[9]) * t + p[8]) * t + p[7]) * t + p[6]) * t + p[5]) * t + p[4]) * t + p[3])
            * t + p[2]) * t + p[1]) * t + p[0])
    return base + (x + (x * t * s + base_lo))


@njit(cache=True, inline="always", error_model="numpy")
def _length(vx, vy):
    """|(vx, vy)|: the square root of the sum of squares, as the numpy kernel, unless that
    underflows (a segment 1e-200 long that ends on a site is a hit, not a point beside it)."""
    n = math.sqrt(vx * vx + vy * vy)
    if n == 0.0 and (vx != 0.0 or vy != 0.0):
        n = math.hypot(vx, vy)
    return n


@njit(cache=True, inline="always", error_model="numpy")
def _c3_series(x):
    c = _C3
    return ((((((c[6] * x + c[5]) * x + c[4]) * x + c[3]) * x + c[2]) * x + c[1]) * x + c[0])


@njit(cache=True, inline="always", error_model="numpy")
def _c5_series(x):
    c = _C5
    return (((c[4] * x + c[3]) * x + c[2]) * x + c[1]) * x + c[0]


GEOMETRY_ROWS = 7
"""The terms :func:`_pair_geometry` gives per pair (rows of the kernels' scratch)."""


@njit(cache=True, inline="always", error_model="numpy")
def _pair_geometry(ax, ay, bx, by, ux, uy, sx, sy):
    """The geometry of one segment (a → b, unit direction u) against one site:
    ``(hl, ρ1, ρ2, D, z, atan z, t1)``, the signed doubled area, the distances of the
    ends, the denominator D, z = |hl| / D and the along-track coordinate of ``a`` from
    the site's foot. :func:`_pair_rest` takes it from there.

    The kernels compute these for all of a segment's sites in one loop and the rest in
    another (:func:`_pair_rest`): one loop with both is too long a chain of dependent
    operations (``atan_nonneg``'s and the series' polynomials) for the processor to
    overlap two of its iterations, and split it is a third faster with the same numbers
    (``benchmarks/RESULTS.md``)."""
    w1x, w1y = ax - sx, ay - sy
    w2x, w2y = bx - sx, by - sy
    hl = w2x * w1y - w2y * w1x
    dot = w1x * w2x + w1y * w2y
    rho1 = math.sqrt(w1x * w1x + w1y * w1y)
    rho2 = math.sqrt(w2x * w2x + w2y * w2y)
    den = abs(dot) + rho1 * rho2
    d_big = (hl * hl) / den + 2.0 * max(dot, 0.0)  # NaN when the site is an endpoint
    z = max(abs(hl) / d_big, 1e-300)
    return hl, rho1, rho2, d_big, z, atan_nonneg(z), w1x * ux + w1y * uy


@njit(cache=True, inline="always", error_model="numpy")
def _pair_rest(hl, rho1, rho2, d_big, z, atanz, t1, seg_len, pw, k, want_grad):
    """The terms of one segment (length L > 0) against one site, from its geometry
    (:func:`_pair_geometry`).

    Returns ``(value, ok, t1, f1, f2, i_next, h/L, 1/ρ1², 1/ρ2²)``: the exposure ``I_k p``
    (``inf`` for a segment that touches the site, 0 for a site of zero power), whether
    the pair has a gradient, the along-track coordinate of ``a`` from the foot of the
    site, ``ρ1^-k``, ``ρ2^-k``, ``I_{k+2}`` and the signed distance over L (zeros but the
    value without ``want_grad``). Both laws, both sides of the series cut and the
    touching case are computed and one is selected, with no branch, so that loops over
    sites vectorise.
    """
    r12 = rho1 * rho2
    ok = d_big > 0.0
    rsum = rho1 + rho2
    ld = seg_len / d_big
    q = rsum / r12
    inv2 = q * q
    # 2 I_4 = g^3 c3(theta) + ld inv^2
    lz = ld / z
    closed = (2.0 * atanz - 2.0 * z / (1.0 + z * z)) * (lz * lz * lz) + inv2 * ld
    ul = atanz / z * ld
    series = inv2 * ld + ul * ul * ul * _c3_series(atanz * atanz)
    small = atanz < _CUT
    radar2 = series if small else closed
    g = 2.0 * ld * (atanz / z)
    radar = k == 4
    ik = 0.5 * radar2 if radar else g
    miss = 0.0 if pw == 0.0 else math.inf
    value = ik * pw if ok else miss
    if not want_grad:
        return value, ok, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    f1 = 1.0 / (rho1 * rho1)
    f2 = 1.0 / (rho2 * rho2)
    inv_sq1, inv_sq2 = f1, f2
    zz1 = z * z + 1.0
    nxt4 = ld * ld * ld * inv2 / zz1 + inv2 * inv2 * ld * (2.0 - zz1) * 0.125
    th = 2.0 * atanz
    sn = 2.0 * z / zz1
    cs = (1.0 - z * z) / zz1
    th2 = th * th
    c5v = _c5_series(atanz * atanz) if small else (0.375 * th - 0.5 * sn + 0.125 * sn * cs) / (th2 * th2 * th)
    g2 = g * g
    nxt4 += g * g2 * g2 * c5v
    if radar:
        f1 *= f1
        f2 *= f2
    nxt = nxt4 if radar else radar2 * 0.5
    h_over_l = hl / (seg_len * seg_len)
    return value, ok, t1, f1, f2, nxt, h_over_l, inv_sq1, inv_sq2


@njit(cache=True, inline="always", error_model="numpy")
def _pair(hl, rho1, rho2, d_big, z, atanz, t1, seg_len, pw, k, want_grad):
    """One segment (length L > 0) against one site, from its geometry (:func:`_pair_geometry`).

    Returns ``(I_k p, f1 p, f2 p, (f1 - f2) h/L p, k h t1 I_{k+2}/L p, k h t2 I_{k+2}/L p)``;
    a segment that touches the site has value ``inf`` (0 for a site of zero power) and
    no gradient (:func:`_pair_rest`).
    """
    value, ok, t1, f1, f2, nxt, h_over_l, _, _ = _pair_rest(hl, rho1, rho2, d_big, z, atanz, t1, seg_len, pw, k,
                                                            want_grad)
    if not want_grad:
        return value, 0.0, 0.0, 0.0, 0.0, 0.0
    nxt *= h_over_l * (4.0 if k == 4 else 2.0)
    if not ok:  # selected, not branched: the terms are inf or NaN there
        return value, 0.0, 0.0, 0.0, 0.0, 0.0
    return value, f1 * pw, f2 * pw, (f1 - f2) * h_over_l * pw, nxt * t1 * pw, nxt * (t1 + seg_len) * pw


@njit(cache=True, inline="always", error_model="numpy")
def _pair_hessian(hl, rho1, rho2, d_big, z, atanz, t1, seg_len, pw, k):
    """The exact Hessian of one segment's exposure to one site over its ends (a, b), from
    the pair's geometry (:func:`_pair_geometry`), as the coefficients of the (u, n) frame (n = u turned by +90°): ``(aa_uu, aa_un, aa_nn,
    bb_uu, bb_un, bb_nn, ab_un, ab_nu, ab_nn)``, block ``aa`` = ∂²/∂a², ``ab`` = ∂²/∂a∂b
    (its ``uu`` coefficient is 0), ``bb`` = ∂²/∂b²; all zero for a pair without a
    gradient or with a term beyond double precision (as a gradient beyond it counts as zero).

    The exposure is p (F(t2, h) − F(t1, h)), F the antiderivative of (t² + h²)^(−k/2)
    in t (t1, t2 = t1 + L the ends' coordinates along the line from the site's foot, h
    the site's signed distance from the line). Its derivatives in (t1, t2, h):
    E_t1 = −p ρ1^−k, E_t2 = p ρ2^−k, E_h = −k h p I_{k+2}; E_t1t1 = k p t1 ρ1^(−k−2),
    E_t2t2 = −k p t2 ρ2^(−k−2), E_t1t2 = 0, E_t1h = k p h ρ1^(−k−2),
    E_t2h = −k p h ρ2^(−k−2), and by the reduction formula of I_{k+4},
    E_hh = k p (k I_{k+2} + t2 ρ2^(−k−2) − t1 ρ1^(−k−2)) (no new integral). The chain
    rule through t1, t2, h as functions of (a, b), whose first and second derivatives
    are combinations of u uᵀ, u nᵀ, n uᵀ and n nᵀ over powers of L, gives the blocks.
    """
    value, ok, t1, f1, f2, ik2, h_over_l, inv1, inv2 = _pair_rest(hl, rho1, rho2, d_big, z, atanz, t1, seg_len, pw,
                                                                  k, True)
    kk = 4.0 if k == 4 else 2.0
    lam = 1.0 / seg_len
    lam2 = lam * lam
    h = h_over_l * seg_len
    q = h_over_l
    t2 = t1 + seg_len
    g1 = f1 * inv1  # ρ1^(−k−2)
    g2 = f2 * inv2
    a1, a2, ah = -f1, f2, -kk * h * ik2
    b11, b22 = kk * t1 * g1, -kk * t2 * g2
    b1h, b2h = kk * h * g1, -kk * h * g2
    bhh = kk * (kk * ik2 + t2 * g2 - t1 * g1)
    a12 = a1 + a2
    b12 = b11 + b22
    bh = b1h + b2h
    qq = q * q
    aa_uu = b11
    aa_un = (ah * t2 - a12 * h) * lam2 - b11 * q + b1h * t2 * lam
    aa_nn = ((-a1 * (seg_len + t2) - a2 * t2 - ah * h) * lam2 + b12 * qq + bhh * t2 * t2 * lam2
             - 2.0 * bh * q * t2 * lam)
    bb_uu = b22
    bb_un = (ah * t1 - a12 * h) * lam2 + b22 * q - b2h * t1 * lam
    bb_nn = ((-a1 * t1 + a2 * (seg_len - t1) - ah * h) * lam2 + b12 * qq + bhh * t1 * t1 * lam2
             - 2.0 * bh * q * t1 * lam)
    ab_un = (a12 * h - ah * t2) * lam2 + b11 * q - b1h * t1 * lam
    ab_nu = (a12 * h - ah * t1) * lam2 - b22 * q + b2h * t2 * lam
    ab_nn = ((a1 * t2 + a2 * t1 + ah * h) * lam2 - b12 * qq - bhh * t1 * t2 * lam2
             + bh * q * lam * (t1 + t2))
    total = aa_uu + aa_un + aa_nn + bb_uu + bb_un + bb_nn + ab_un + ab_nu + ab_nn
    keep = ok and math.isfinite(total)  # selected, not branched (inf · 0 would be NaN)
    return (aa_uu * pw if keep else 0.0, aa_un * pw if keep else 0.0, aa_nn * pw if keep else 0.0,
            bb_uu * pw if keep else 0.0, bb_un * pw if keep else 0.0, bb_nn * pw if keep else 0.0,
            ab_un * pw if keep else 0.0, ab_nu * pw if keep else 0.0, ab_nn * pw if keep else 0.0)


@njit(cache=True, inline="always", error_model="numpy")
def _put_geometry(buf, row, col, hl, rho1, rho2, d_big, z, atanz, t1):
    """One pair's :func:`_pair_geometry` into column ``col`` of rows ``row …`` of ``buf``."""
    buf[row, col] = hl
    buf[row + 1, col] = rho1
    buf[row + 2, col] = rho2
    buf[row + 3, col] = d_big
    buf[row + 4, col] = z
    buf[row + 5, col] = atanz
    buf[row + 6, col] = t1


@njit(cache=True, inline="always", error_model="numpy")
def _geometry_rows(ax, ay, bx, by, ux, uy, xs, ys, lo, n, buf, row):
    """:func:`_pair_geometry` of segment (a → b) against the sites ``lo:lo + n``, into rows
    ``row … row + GEOMETRY_ROWS − 1`` of ``buf`` (one loop that vectorises)."""
    for j in range(n):
        hl, rho1, rho2, d_big, z, atanz, t1 = _pair_geometry(ax, ay, bx, by, ux, uy, xs[lo + j], ys[lo + j])
        _put_geometry(buf, row, j, hl, rho1, rho2, d_big, z, atanz, t1)


SCRATCH_ROWS = 6 + GEOMETRY_ROWS
"""Rows of :func:`_segment`'s scratch: the six terms summed, then the geometry."""


@njit(cache=True, inline="always", error_model="numpy")
def _segment(i, a, b, xs, ys, powers, laws, lo, hi, want_grad, value, grad_a, grad_b, buf):
    """Segment ``i`` against the sources ``lo:hi``; writes row ``i`` of the outputs.

    ``buf`` (:data:`SCRATCH_ROWS`, ≥ hi − lo) is scratch: the pairs' geometry is computed
    in one loop and their terms in another (:func:`_pair_geometry`), each vectorising,
    then the terms are summed in the sources' order.
    """
    ax, ay, bx, by = a[i, 0], a[i, 1], b[i, 0], b[i, 1]
    vx, vy = bx - ax, by - ay
    seg_len = _length(vx, vy)
    if seg_len == 0.0:  # no length, no exposure; a hit still counts
        val = 0.0
        for j in range(lo, hi):
            if ax == xs[j] and ay == ys[j] and powers[j] != 0.0:
                val = math.inf
        value[i] += val
        return
    ux, uy = vx / seg_len, vy / seg_len
    n = hi - lo
    _geometry_rows(ax, ay, bx, by, ux, uy, xs, ys, lo, n, buf, 6)
    g = buf[6:]
    if not want_grad:
        for j in range(n):
            buf[0, j] = _pair(g[0, j], g[1, j], g[2, j], g[3, j], g[4, j], g[5, j], g[6, j], seg_len,
                                   powers[lo + j], laws[lo + j], False)[0]
        val = 0.0
        for j in range(n):
            val += buf[0, j]
        value[i] += val
        return
    for j in range(n):
        v, f1, f2, d, r1, r2 = _pair(g[0, j], g[1, j], g[2, j], g[3, j], g[4, j], g[5, j], g[6, j], seg_len,
                                          powers[lo + j], laws[lo + j], True)
        buf[0, j] = v
        buf[1, j] = f1
        buf[2, j] = f2
        buf[3, j] = d
        buf[4, j] = r1
        buf[5, j] = r2
    val = s1 = s2 = sd = sr1 = sr2 = 0.0
    for j in range(n):
        val += buf[0, j]
        s1 += buf[1, j]
        s2 += buf[2, j]
        sd += buf[3, j]
        sr1 += buf[4, j]
        sr2 += buf[5, j]
    value[i] += val
    ga_u, ga_n = -s1, sd - sr2
    gb_u, gb_n = s2, -sd + sr1
    grad_a[i, 0] += ga_u * ux - ga_n * uy
    grad_a[i, 1] += ga_u * uy + ga_n * ux
    grad_b[i, 0] += gb_u * ux - gb_n * uy
    grad_b[i, 1] += gb_u * uy + gb_n * ux


_CHUNK = 32
"""Segments per parallel iteration (each iteration allocates its scratch once)."""


def _dense_py(a, b, xs, ys, powers, laws, want_grad, value, grad_a, grad_b):
    n = xs.shape[0]
    m = a.shape[0]
    for c in prange((m + _CHUNK - 1) // _CHUNK):
        buf = np.empty((SCRATCH_ROWS, n))
        for i in range(c * _CHUNK, min(m, (c + 1) * _CHUNK)):
            _segment(i, a, b, xs, ys, powers, laws, 0, n, want_grad, value, grad_a, grad_b, buf)


def _lists_py(a, b, group, starts, ends, width, xs, ys, powers, laws, want_grad, value, grad_a, grad_b):
    m = a.shape[0]
    for c in prange((m + _CHUNK - 1) // _CHUNK):
        buf = np.empty((SCRATCH_ROWS, width))
        for i in range(c * _CHUNK, min(m, (c + 1) * _CHUNK)):
            g = group[i]
            _segment(i, a, b, xs, ys, powers, laws, starts[g], ends[g], want_grad, value, grad_a, grad_b, buf)


def _per_site_py(a, b, xs, ys, powers, laws, out):
    """Site ``j``'s exposure summed over every segment, into ``out[j]`` (one site per
    iteration; the loop over the segments vectorises, then sums in their order)."""
    n_seg = a.shape[0]
    ax, ay = a[:, 0].copy(), a[:, 1].copy()
    bx, by = b[:, 0].copy(), b[:, 1].copy()
    seg_len = np.empty(n_seg)
    for i in range(n_seg):
        seg_len[i] = _length(bx[i] - ax[i], by[i] - ay[i])
    ux, uy = (bx - ax) / seg_len, (by - ay) / seg_len
    for c in prange((xs.shape[0] + _CHUNK - 1) // _CHUNK):
        buf = np.empty(n_seg)
        geo = np.empty((GEOMETRY_ROWS, n_seg))
        for j in range(c * _CHUNK, min(xs.shape[0], (c + 1) * _CHUNK)):
            sx, sy, pw, k = xs[j], ys[j], powers[j], laws[j]
            hit = math.inf if pw != 0.0 else 0.0
            for i in range(n_seg):  # the pairs' geometry first, in a loop of its own (_segment)
                hl, rho1, rho2, d_big, z, atanz, t1 = _pair_geometry(ax[i], ay[i], bx[i], by[i], ux[i], uy[i], sx, sy)
                _put_geometry(geo, 0, i, hl, rho1, rho2, d_big, z, atanz, t1)
            for i in range(n_seg):
                v = _pair(geo[0, i], geo[1, i], geo[2, i], geo[3, i], geo[4, i], geo[5, i], geo[6, i], seg_len[i], pw,
                          k, False)[0]
                # no length, no exposure; a hit still counts
                stay = hit if (ax[i] == sx) & (ay[i] == sy) else 0.0
                buf[i] = v if seg_len[i] != 0.0 else stay
            acc = 0.0
            for i in range(n_seg):
                acc += buf[i]
            out[j] = acc


def _compiled(py_func, parallel):
    """``py_func`` compiled (threaded with ``parallel``), releasing the GIL (Python threads
    may run compiled calls side by side). numba's cache is keyed by the function's
    qualified name, so the threaded build compiles a renamed copy."""
    if parallel:
        py_func = types.FunctionType(py_func.__code__, py_func.__globals__, py_func.__name__ + "_parallel")
        py_func.__qualname__ = py_func.__name__
    return njit(cache=True, parallel=parallel, error_model="numpy", nogil=True)(py_func)


def refresh_stale_cache(namespace, depends):
    """Drop numba's cached builds of the compiled functions in ``namespace`` (a module's
    globals) when a file in ``depends`` changed since they were cached.

    numba keys a function's cache by its own source file only, but a cached build holds
    the code of the functions it calls and the values of the globals it reads, which
    may live in other files (this module's kernels, ``core/series.py``'s constants): a
    change there would leave a stale build in use. The files' digest is kept beside the
    cache; when it differs the builds are flushed (and compiled again on first call).
    Anything unexpected (no cache, a read-only directory) leaves numba's own behaviour.
    """
    import hashlib

    digest = hashlib.sha256()
    for path in depends:
        with open(path, "rb") as fh:
            digest.update(fh.read())
    dispatchers = [v for v in namespace.values() if isinstance(v, numba.core.dispatcher.Dispatcher)
                   and getattr(v.py_func, "__module__", None) == namespace["__name__"]
                   and getattr(v, "_cache", None) is not None and hasattr(v._cache, "flush")]
    if not dispatchers:
        return
    try:
        folder = dispatchers[0]._cache.cache_path
        stamp = os.path.join(folder, f"{namespace['__name__']}.depends")
        old = None
        if os.path.exists(stamp):
            with open(stamp) as fh:
                old = fh.read()
        if old != digest.hexdigest():
            for d in dispatchers:
                d._cache.flush()
            os.makedirs(folder, exist_ok=True)
            with open(stamp, "w") as fh:
                fh.write(digest.hexdigest())
    except (OSError, AttributeError):  # pragma: no cover - numba's own cache behaviour then
        pass


_dense_serial = _compiled(_dense_py, False)
_dense_parallel = _compiled(_dense_py, True)
_lists_serial = _compiled(_lists_py, False)
_lists_parallel = _compiled(_lists_py, True)
_per_site_serial = _compiled(_per_site_py, False)
_per_site_parallel = _compiled(_per_site_py, True)

PARALLEL_PAIRS = 1 << 11
"""Calls with at least this many segment-site pairs run on all threads (their chunks of
:data:`_CHUNK` segments: one chunk is one thread's). Measured on 2 cores (OpenMP): 64 × 21
pairs 29 against 56 µs on one thread, 512 × 21 216 against 443 µs."""

_pool = threading.Lock()  # numba's default thread pool takes one parallel call at a time
_set_threads = threading.local()  # the count this thread last gave numba (numba keeps it per thread)


def _take_pool(threads):
    """Take numba's thread pool for threaded calls on ``threads`` threads (its count set):
    False when ``threads`` is 1 or another Python thread holds it."""
    if threads <= 1 or not _pool.acquire(blocking=False):
        return False
    try:
        if getattr(_set_threads, "n", None) != threads:  # setting it again costs a call
            numba.set_num_threads(threads)
            _set_threads.n = threads
    except BaseException:
        _pool.release()
        raise
    return True


@contextlib.contextmanager
def thread_pool(threads):
    """Hold numba's thread pool for threaded calls on ``threads`` threads: yields True
    when it is held (numba's thread count set), False when ``threads`` is 1 or another
    Python thread holds it (the caller then runs single-threaded builds)."""
    held = _take_pool(min(threads or numba.config.NUMBA_NUM_THREADS, numba.config.NUMBA_NUM_THREADS))
    try:
        yield held
    finally:
        if held:
            _pool.release()


def _launch(serial, parallel, pairs, threads, args, segments=None):
    """Run the threaded build on at most ``threads`` threads for a large call, else the
    serial one (also for a call of one chunk of ``segments``, which one thread runs)."""
    threads = min(threads or numba.config.NUMBA_NUM_THREADS, numba.config.NUMBA_NUM_THREADS)
    if segments is not None and segments <= _CHUNK:
        pairs = 0
    if pairs >= PARALLEL_PAIRS and _take_pool(threads):
        try:
            parallel(*args)
        finally:
            _pool.release()
    else:  # small, single-threaded by request, or another thread holds the pool
        serial(*args)


def _outputs(n_seg):
    return np.zeros(n_seg), np.zeros((n_seg, 2)), np.zeros((n_seg, 2))


def _run(serial, parallel, pairs, n_seg, args, want_grad, threads):
    value, grad_a, grad_b = _outputs(n_seg)
    _launch(serial, parallel, pairs, threads, (*args, want_grad, value, grad_a, grad_b), segments=n_seg)
    return value, grad_a, grad_b


def _f64(x):
    """A float64 input that a compiled kernel only reads (the threats' coordinates and
    powers, a quadrature rule): C-contiguous, read-only (:func:`frozen`)."""
    return frozen(x, np.float64)


def _pts(x):
    """Points of a compiled kernel's call (segment ends, waypoints, gradients): float64,
    C-contiguous and writable (a read-only one copied), as the compiled Newton stage
    passes its own, so that its calls and these share one build."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    return x if x.flags.writeable else x.copy()


def _i64(x):
    """An int64 input of a compiled kernel (:func:`frozen`)."""
    return frozen(x, np.int64)


_columns = {}  # id(sites) -> (sites, powers, laws, their columns): the fields' arrays, frozen once
_COLUMNS_KEPT = 64
_COLUMNS_SITES = 10_000  # larger calls do not feel the conversions; at most 20 MB kept


def _unchangeable(x):
    """Can nothing write into ``x``: read-only, owning its data (not a view of a writable array)?"""
    return isinstance(x, np.ndarray) and not x.flags.writeable and x.base is None


def site_columns(sites, powers, laws):
    """``(xs, ys, powers, laws)`` as the kernels take them (:func:`_f64`, :func:`_i64`).

    A field's arrays are read-only and its own (``ThreatField``), and every kernel call
    on it took its columns again (four copies or views, 10 µs a call, tens of calls a
    replan): for such arrays of at most ``_COLUMNS_SITES`` sites they are made once and
    kept (up to ``_COLUMNS_KEPT`` fields), by identity; any other array is converted at
    every call."""
    key = id(sites)
    hit = _columns.get(key)
    if hit is not None and hit[0] is sites and hit[1] is powers and hit[2] is laws:
        return hit[3]
    pts = np.asarray(sites, dtype=np.float64).reshape(-1, 2)
    cols = (_f64(pts[:, 0]), _f64(pts[:, 1]), _f64(powers), _i64(laws))
    if len(cols[0]) <= _COLUMNS_SITES and _unchangeable(sites) and _unchangeable(powers) and _unchangeable(laws):
        if len(_columns) >= _COLUMNS_KEPT:
            _columns.clear()
        _columns[key] = (sites, powers, laws, cols)
    return cols


def frozen(x, dtype):
    """``x`` as a C-contiguous array of ``dtype`` that the callee may not write: a
    read-only view when it is writable.

    numba compiles one build per signature, and an array's read-only flag is part of
    it: the same call with the field's (read-only) arrays and with fresh ones compiled
    twice (the compiled Newton stage, whose build is the costliest, five times over a
    run of the test suite). Every input made read-only, each kernel has one build.
    """
    x = np.ascontiguousarray(x, dtype=dtype)
    if x.flags.writeable:
        x = x.view()
        x.flags.writeable = False
    return x


def segment_exposure_grad_compiled(a, b, sites, powers, laws, want_grad=True, threads=None):
    """Exposure and endpoint gradients of each segment against every site (validated arrays).

    Returns ``(value, grad_a, grad_b)``, as the numpy kernel (gradients zero with
    ``want_grad=False``). ``threads``: at most this many threads for a large call
    (default: numba's).
    """
    cols = site_columns(sites, powers, laws)
    args = (_pts(a), _pts(b), *cols)
    return _run(_dense_serial, _dense_parallel, a.shape[0] * cols[0].shape[0], a.shape[0], args, want_grad,
                threads)


def route_exposure_per_site_compiled(a, b, sites, powers, laws, threads=None):
    """Each site's exposure summed over the segments ``a → b`` (validated arrays): (N,),
    ``inf`` for a site a segment touches (zero for a site of zero power)."""
    cols = site_columns(sites, powers, laws)
    out = np.zeros(cols[0].shape[0])
    args = (_pts(a), _pts(b), *cols, out)
    _launch(_per_site_serial, _per_site_parallel, a.shape[0] * cols[0].shape[0], threads, args)
    return out


def segment_exposure_lists_compiled(a, b, group, starts, ends, sources, powers, laws, want_grad=True, threads=None):
    """Exposure and endpoint gradients of segment ``i`` against the sources
    ``starts[group[i]]:ends[group[i]]`` (``sources`` (S, 2), ``powers``, ``laws`` (S,))."""
    sources = np.asarray(sources, dtype=np.float64).reshape(-1, 2)
    group = _i64(group)
    starts = _i64(starts)
    ends = _i64(ends)
    pairs = int((ends[group] - starts[group]).sum()) if group.size else 0
    width = int(np.max(ends - starts, initial=0))
    args = (_pts(a), _pts(b), group, starts, ends, width, _f64(sources[:, 0]), _f64(sources[:, 1]), _f64(powers),
            _i64(laws))
    return _run(_lists_serial, _lists_parallel, pairs, a.shape[0], args, want_grad, threads)


def _quad_py(a, b, group, starts, ends, splits, xs, ys, powers, laws, nodes01, weights01, want_grad, value, grad_a,
             grad_b):
    r"""Composite Gauss-Legendre quadrature (``n`` nodes on each of ``splits[g]`` equal
    pieces) of segment ``i`` against the sources ``starts[g]:ends[g]``.

    Value: :math:`L \sum_m w_m f(x_m)`; gradients: ∂/∂a = −u f + L (1 − τ) ∇f and
    ∂/∂b = u f + L τ ∇f at each node :math:`x_m = a + τ_m (b - a)`, with
    :math:`∇(p r^{-k}) = -k p r^{-k-2} (x - s)`.
    """
    n = nodes01.shape[0]
    for i in prange(a.shape[0]):
        g = group[i]
        if ends[g] <= starts[g]:
            continue
        ax, ay = a[i, 0], a[i, 1]
        vx, vy = b[i, 0] - ax, b[i, 1] - ay
        seg_len = _length(vx, vy)
        if seg_len == 0.0:
            continue
        ux, uy = vx / seg_len, vy / seg_len
        n_sub = splits[g]
        t = np.empty(n)
        px, py = np.empty(n), np.empty(n)
        f, gx, gy = np.empty(n), np.empty(n), np.empty(n)
        for piece in range(n_sub):
            for m in range(n):
                t[m] = (piece + nodes01[m]) / n_sub
                px[m], py[m] = ax + t[m] * vx, ay + t[m] * vy
                f[m] = gx[m] = gy[m] = 0.0
            for j in range(starts[g], ends[g]):
                sx, sy, pw = xs[j], ys[j], powers[j]
                radar = laws[j] == 4
                k = -4.0 if radar else -2.0
                for m in range(n):
                    dx, dy = px[m] - sx, py[m] - sy
                    inv = 1.0 / (dx * dx + dy * dy)
                    e = pw * inv * inv if radar else pw * inv
                    f[m] += e
                    if want_grad:
                        c = k * e * inv
                        gx[m] += c * dx
                        gy[m] += c * dy
            wf = gx_b = gy_b = gx_all = gy_all = 0.0
            for m in range(n):
                w = weights01[m] / n_sub
                wf += w * f[m]
                gx_b += w * t[m] * gx[m]
                gy_b += w * t[m] * gy[m]
                gx_all += w * gx[m]
                gy_all += w * gy[m]
            value[i] += seg_len * wf
            if want_grad:
                grad_a[i, 0] += -wf * ux + seg_len * (gx_all - gx_b)
                grad_a[i, 1] += -wf * uy + seg_len * (gy_all - gy_b)
                grad_b[i, 0] += wf * ux + seg_len * gx_b
                grad_b[i, 1] += wf * uy + seg_len * gy_b


@njit(cache=True, inline="always", error_model="numpy")
def _summed_rows(buf, n):
    """The first nine rows of ``buf`` each summed over its first ``n`` columns, in their order."""
    aa_uu = aa_un = aa_nn = bb_uu = bb_un = bb_nn = ab_un = ab_nu = ab_nn = 0.0
    for j in range(n):  # summed in the sites' order
        aa_uu += buf[0, j]
        aa_un += buf[1, j]
        aa_nn += buf[2, j]
        bb_uu += buf[3, j]
        bb_un += buf[4, j]
        bb_nn += buf[5, j]
        ab_un += buf[6, j]
        ab_nu += buf[7, j]
        ab_nn += buf[8, j]
    return aa_uu, aa_un, aa_nn, bb_uu, bb_un, bb_nn, ab_un, ab_nu, ab_nn


def _hessians_py(a, b, xs, ys, powers, laws, price, hs):
    """Segment ``i``'s exact 4 × 4 Hessian over (a, b) of its exposure (:func:`_pair_hessian`,
    its pairs' coefficients summed in the sites' order) plus λ · length's exact
    (I − u uᵀ) / L blocks, into ``hs[i]``. A segment of no length has none."""
    n = xs.shape[0]
    m = a.shape[0]
    for c in prange((m + _CHUNK - 1) // _CHUNK):
        buf = np.empty((9 + GEOMETRY_ROWS, n))
        g = buf[9:]
        for i in range(c * _CHUNK, min(m, (c + 1) * _CHUNK)):
            ax, ay, bx, by = a[i, 0], a[i, 1], b[i, 0], b[i, 1]
            vx, vy = bx - ax, by - ay
            seg_len = _length(vx, vy)
            hs[i, :, :] = 0.0
            if seg_len == 0.0:
                continue
            ux, uy = vx / seg_len, vy / seg_len
            _geometry_rows(ax, ay, bx, by, ux, uy, xs, ys, 0, n, buf, 9)  # the pairs' geometry first (_segment)
            for j in range(n):
                c0, c1, c2, c3, c4, c5, c6, c7, c8 = _pair_hessian(g[0, j], g[1, j], g[2, j], g[3, j], g[4, j],
                                                                        g[5, j], g[6, j], seg_len, powers[j], laws[j])
                buf[0, j] = c0
                buf[1, j] = c1
                buf[2, j] = c2
                buf[3, j] = c3
                buf[4, j] = c4
                buf[5, j] = c5
                buf[6, j] = c6
                buf[7, j] = c7
                buf[8, j] = c8
            aa_uu, aa_un, aa_nn, bb_uu, bb_un, bb_nn, ab_un, ab_nu, ab_nn = _summed_rows(buf, n)
            nx, ny = -uy, ux
            u = (ux, uy)
            nv = (nx, ny)
            for r in range(2):
                for col in range(2):
                    uu = u[r] * u[col]
                    un = u[r] * nv[col]
                    nu = nv[r] * u[col]
                    nn = nv[r] * nv[col]
                    hs[i, r, col] = aa_uu * uu + aa_un * (un + nu) + aa_nn * nn
                    hs[i, 2 + r, 2 + col] = bb_uu * uu + bb_un * (un + nu) + bb_nn * nn
                    hs[i, r, 2 + col] = ab_un * un + ab_nu * nu + ab_nn * nn
                    hs[i, 2 + col, r] = hs[i, r, 2 + col]
            if price != 0.0:
                scale = price / seg_len
                p00 = (1.0 - ux * ux) * scale
                p01 = (0.0 - ux * uy) * scale
                p11 = (1.0 - uy * uy) * scale
                for r in range(2):
                    for q in range(2):
                        p = p00 if r + q == 0 else (p11 if r + q == 2 else p01)
                        hs[i, r, q] += p
                        hs[i, 2 + r, 2 + q] += p
                        hs[i, r, 2 + q] -= p
                        hs[i, 2 + r, q] -= p


def _route_py(w, xs, ys, powers, laws, price, value, grad_a, grad_b, grad, seg_len):
    """A polyline's per-segment exposures and end gradients (a gradient beyond double
    precision counting as zero), its segment lengths, and the gradient of exposure +
    ``price`` · length per waypoint into ``grad``: the numpy assembly's operations
    (``assemble_route_grad``, then ``length_and_grad``) in its order."""
    n = xs.shape[0]
    m = w.shape[0] - 1
    a, b = w[:-1], w[1:]
    for c in prange((m + _CHUNK - 1) // _CHUNK):
        buf = np.empty((SCRATCH_ROWS, n))
        for i in range(c * _CHUNK, min(m, (c + 1) * _CHUNK)):
            _segment(i, a, b, xs, ys, powers, laws, 0, n, True, value, grad_a, grad_b, buf)
    for i in range(m):
        for c in range(2):
            if not math.isfinite(grad_a[i, c]):
                grad_a[i, c] = 0.0
            if not math.isfinite(grad_b[i, c]):
                grad_b[i, c] = 0.0
    ux, uy = np.empty(m), np.empty(m)
    for i in range(m):
        dx, dy = b[i, 0] - a[i, 0], b[i, 1] - a[i, 1]
        ln = math.hypot(dx, dy)
        seg_len[i] = ln
        ux[i] = dx / ln if ln > 0.0 else 0.0
        uy[i] = dy / ln if ln > 0.0 else 0.0
    for c in range(2):
        u = ux if c == 0 else uy
        for i in range(m + 1):
            g = 0.0
            if i < m:
                g = g + grad_a[i, c]
            if i > 0:
                g = g + grad_b[i - 1, c]
            if i == 0:
                gl = -u[0]
            elif i == m:
                gl = u[m - 1]
            else:
                gl = u[i - 1] - u[i]
            grad[i, c] = g + price * gl


_route_serial = _compiled(_route_py, False)
_route_parallel = _compiled(_route_py, True)


route_objective_serial = _route_serial
"""The whole-route objective kernel's single-thread build, for compiled callers
(:mod:`routeplan.planning.newton_compiled`): ``(w, xs, ys, powers, laws, price, value,
grad_a, grad_b, grad, seg_len)``, outputs zeroed where they accumulate."""
route_objective_parallel = _route_parallel
"""Its threaded build (the same numbers), inside :func:`thread_pool`."""


def route_objective_compiled(w, sites, powers, laws, price, threads=None):
    """A polyline's (M, 2) segment exposures (M − 1,), end gradients (M − 1, 2) each,
    segment lengths (M − 1,) and the gradient (M, 2) of exposure + ``price`` · length,
    in one call (validated arrays, M >= 2)."""
    cols = site_columns(sites, powers, laws)
    m = w.shape[0] - 1
    value, grad_a, grad_b = _outputs(m)
    grad, seg_len = np.empty((m + 1, 2)), np.empty(m)
    args = (_pts(w), *cols, float(price), value, grad_a, grad_b, grad, seg_len)
    _launch(_route_serial, _route_parallel, m * cols[0].shape[0], threads, args, segments=m)
    return value, grad_a, grad_b, grad, seg_len


_hessians_serial = _compiled(_hessians_py, False)
_hessians_parallel = _compiled(_hessians_py, True)


segment_hessians_serial = _hessians_serial
"""The exact segment Hessians' single-thread build, for compiled callers: ``(a, b, xs,
ys, powers, laws, price, hs)``."""
segment_hessians_parallel = _hessians_parallel
"""Its threaded build (the same numbers), inside :func:`thread_pool`."""


def runs_on_one_thread(segments, pairs):
    """Does :func:`_launch` run a call of ``segments`` segments and ``pairs`` segment-site
    pairs on one thread (one chunk of segments, or below :data:`PARALLEL_PAIRS`)?"""
    return segments <= _CHUNK or pairs < PARALLEL_PAIRS


def segment_hessians_compiled(a, b, sites, powers, laws, price, threads=None):
    """Every segment's exact Hessian (E, 4, 4) over (a, b) of its exposure + ``price`` ·
    length (validated arrays; :func:`_pair_hessian`)."""
    cols = site_columns(sites, powers, laws)
    hs = np.empty((a.shape[0], 4, 4))
    args = (_pts(a), _pts(b), *cols, float(price), hs)
    _launch(_hessians_serial, _hessians_parallel, 2 * a.shape[0] * cols[0].shape[0], threads, args,
            segments=a.shape[0])
    return hs


_quad_serial = _compiled(_quad_py, False)
_quad_parallel = _compiled(_quad_py, True)


def segment_quadrature_lists_compiled(a, b, group, starts, ends, splits, sources, powers, laws, nodes, weights,
                                      want_grad=True, threads=None):
    """Composite Gauss-Legendre quadrature (``nodes`` in [0, 1], ``weights`` summing to 1,
    on ``splits[g]`` equal pieces) of segment ``i`` against the sources
    ``starts[group[i]]:ends[group[i]]``: value and endpoint gradients."""
    sources = np.asarray(sources, dtype=np.float64).reshape(-1, 2)
    group = _i64(group)
    starts = _i64(starts)
    ends = _i64(ends)
    splits = _i64(splits)
    pairs = int(((ends[group] - starts[group]) * splits[group]).sum()) * len(nodes) // 8 if group.size else 0
    value, grad_a, grad_b = _outputs(a.shape[0])
    args = (_pts(a), _pts(b), group, starts, ends, splits, _f64(sources[:, 0]), _f64(sources[:, 1]), _f64(powers),
            _i64(laws), _f64(nodes), _f64(weights), want_grad, value, grad_a, grad_b)
    _launch(_quad_serial, _quad_parallel, pairs, threads, args)
    return value, grad_a, grad_b


assert RADAR == 4 and PASSIVE == 2  # the compiled loops spell the laws out

refresh_stale_cache(globals(), [os.path.join(os.path.dirname(__file__), "series.py")])


def warm_up():
    """Compile, or load from numba's cache, every kernel's single-thread build now, on
    tiny inputs (well under a second from the cache; tens of seconds the first time on
    a machine).

    A process that times its calls (a study's trials) runs this first, so that no
    trial's clock or timeout takes the builds.
    """
    a, b = np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[1.0, 0.0], [1.0, 1.0]])
    sites, powers, laws = np.array([[0.5, 2.0], [2.0, 0.5]]), np.ones(2), np.array([4, 2])
    one = np.zeros(2, np.int64)
    segment_exposure_grad_compiled(a, b, sites, powers, laws, threads=1)
    route_exposure_per_site_compiled(a, b, sites, powers, laws, threads=1)
    route_objective_compiled(np.vstack([a[:1], b]), sites, powers, laws, 0.1, threads=1)
    segment_hessians_compiled(a, b, sites, powers, laws, 0.1, threads=1)
    starts, ends = np.zeros(1, np.int64), np.full(1, 2, np.int64)
    segment_exposure_lists_compiled(a, b, one, starts, ends, sites, powers, laws, threads=1)
    segment_quadrature_lists_compiled(a, b, one, starts, ends, np.ones(1, np.int64), sites, powers, laws,
                                      np.array([0.5]), np.array([1.0]), threads=1)
