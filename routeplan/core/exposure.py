r"""Exact exposure of straight segments and polylines to radars and passive sensors.

The exposure of a path to a threat of power :math:`\alpha` at :math:`p` is
:math:`\alpha\int ds/|x(s)-p|^k` with :math:`k = 4` for a monostatic radar
(seed Eq. 2.1 → 3.1) and :math:`k = 2` for a passive sensor (Eq. 4.1). For a straight
segment the integral has a closed form; this module evaluates it without sampling,
vectorised over E segments × N sites and in blocks so memory stays bounded.

Derivation (distance-to-line form)
----------------------------------
Put the segment :math:`a \to b` (length :math:`L`, unit direction :math:`\hat u`) on
the line :math:`x = p + t\hat u + h\hat n`, where :math:`h` is the signed distance of
the site from the line and :math:`d = |h|`. The endpoints sit at
:math:`t_1 = (a-p)\cdot\hat u` and :math:`t_2 = t_1 + L`, at ranges
:math:`\rho_i = \sqrt{t_i^2 + d^2}`. With :math:`t = d\tan\varphi`,

.. math::

    I_k = \int_{t_1}^{t_2} \frac{dt}{(t^2+d^2)^{k/2}}
        = \frac{1}{d^{k-1}} \int_{\varphi_1}^{\varphi_2} \cos^{k-2}\varphi\, d\varphi .

The seed's printed Eq. (5.1) does not match this integral (see ``docs/errata.md``);
we do not use it. Written naively, :math:`I_4 = [t/(2d^2q) + \arctan(t/d)/(2d^3)]`
cancels catastrophically when the segment is nearly collinear with the site. We
instead use quantities that are each computed without cancellation:

* :math:`\theta = \varphi_2 - \varphi_1`, the angle the segment subtends at the site,
  through :math:`z = \tan(\theta/2) = dL/D` with
  :math:`D = \rho_1\rho_2 + t_1 t_2 + d^2` (:math:`= \rho_1\rho_2(1+\cos\theta)`).
  When the foot of the perpendicular lies inside the segment (:math:`t_1t_2 \le 0`)
  :math:`D` is evaluated as
  :math:`d^2(t_1^2+t_2^2+d^2+\rho_1\rho_2-t_1t_2)/(\rho_1\rho_2-t_1t_2)`, a sum of
  positive terms.
* :math:`g = \theta/d = (2L/D)\,\arctan(z)/z`, finite as :math:`d \to 0`.
* :math:`\kappa = \cos^2\sigma/d^2 = (1/\rho_1+1/\rho_2)^2(1+z^2)/4`, where
  :math:`\sigma = (\varphi_1+\varphi_2)/2`.

Expanding the :math:`\cos^{k-2}` integrals about :math:`\sigma` gives sums of
non-negative terms (except a bounded one in :math:`I_6` for :math:`\theta > \pi/2`):

.. math::

    I_2 &= g, \\
    I_4 &= \tfrac12 g^3 c_3(\theta) + \frac{L}{2D}\Big(\frac1{\rho_1}+\frac1{\rho_2}\Big)^2,
    \qquad c_3(\theta) = \frac{\theta-\sin\theta}{\theta^3}, \\
    I_6 &= g^5 c_5(\theta) + \kappa g^3 \frac{\sin\theta(1-\cos\theta)}{\theta^3}
           + \kappa^2 g \frac{\sin\theta\cos\theta}{\theta},
    \qquad c_5(\theta) = \frac{3\theta/8 - \sin\theta/2 + \sin 2\theta/16}{\theta^5},

with :math:`c_3, c_5` from their Taylor series for small :math:`\theta`. A segment
that passes through a site has infinite exposure; it is reported as ``+inf``, never NaN.

Gradients follow from :math:`\partial I_k/\partial t_2 = \rho_2^{-k}`,
:math:`\partial I_k/\partial t_1 = -\rho_1^{-k}`,
:math:`\partial I_k/\partial h = -k\,h\,I_{k+2}` and the derivatives of
:math:`t_1, t_2, h` with respect to the endpoints.

References
----------
Hebert, *Air Vehicle Path Planning*, AFIT 2001: Eqs. (2.1), (3.1), (4.1), (5.1).
"""

from __future__ import annotations

import contextlib
import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..errors import InputError
from .polyline import polyline_length
from .series import C3_TERM, C5_TERM, PASSIVE, RADAR, SERIES_THETA, horner

__all__ = [
    "RADAR",
    "PASSIVE",
    "segment_exposure",
    "segment_exposure_grad",
    "route_exposure",
    "route_exposure_grad",
    "route_exposure_and_grad",
    "route_length",
    "threat_arrays",
    "exposure_density",
    "set_num_threads",
    "get_num_threads",
    "one_thread",
    "segment_exposure_grad_arrays",
    "route_exposure_and_grad_arrays",
    "assemble_route_grad",
]

# Number of segment-site pairs evaluated at once: keeps temporaries in cache-sized
# blocks and bounds memory for any E x N.
_BLOCK_PAIRS = 1 << 15
# Below this many sites a block is laid out (sites, segments) instead of (segments, sites).
_TRANSPOSE_BELOW = 512


class _Workspace:
    """Scratch arrays of one block shape for the block kernels.

    The memory is kept per thread and reused by every later block and call (fresh
    pages would cost more than the arithmetic for small problems), so at most one
    workspace per thread may be in use at a time.
    """

    _local = threading.local()

    def __init__(self, shape):
        self.shape = tuple(shape)
        self._size = int(np.prod(self.shape))
        pool = getattr(self._local, "pool", None)
        if pool is None:
            pool = self._local.pool = {}
        self._pool = pool

    def buf(self, name, dtype=float):
        key = (name, np.dtype(dtype).char)
        flat = self._pool.get(key)
        if flat is None or flat.size < self._size:
            flat = self._pool[key] = np.empty(max(self._size, _BLOCK_PAIRS), dtype=dtype)
        return flat[: self._size].reshape(self.shape)


class _Pairs:
    """Geometry of every (segment, site) pair of one block, in the stable variables.

    Shapes are (e, n) for e segments and n sites. ``hit`` (None when there is none)
    marks pairs whose segment touches the site (infinite exposure); their other fields
    are finite placeholders. This is the hot loop of every planner: operations are
    ordered so that most run in place on reused buffers.

    Fields: ``rho1``, ``rho2`` (ranges of the endpoints; only with ``keep=True``),
    ``rsum`` (rho1 + rho2), ``r12`` (rho1 rho2), ``t1``, ``hl`` (signed h L),
    ``z`` = tan(theta/2), ``atanz`` = theta/2, ``ld`` = L / D.
    """

    def __init__(self, a, b, sites, work=None, keep=False, transposed=False, dz2=None, pairwise=False):
        # Layout: (segments, sites), or (sites, segments) when there are few sites, so
        # the inner (contiguous) dimension is long and the ufunc loops stay efficient.
        # ``pairwise``: segment i against site i only, shape (m, 1). ``dz2``: squared
        # height of the segments above each site (3-D ranges; None in the plane).
        e, n = a.shape[0], sites.shape[0]
        shape = (e, 1) if pairwise else (n, e) if transposed else (e, n)
        work = _Workspace(shape) if work is None or work.shape != shape else work
        buf = work.buf
        seg = (lambda col: col[None, :]) if transposed and not pairwise else (lambda col: col[:, None])
        site = (lambda col: col[:, None]) if transposed or pairwise else (lambda col: col[None, :])
        ax, ay, bx, by = seg(a[:, 0]), seg(a[:, 1]), seg(b[:, 0]), seg(b[:, 1])
        vx, vy = bx - ax, by - ay
        seg_len = np.sqrt(vx * vx + vy * vy)
        zero = seg_len.ravel() == 0.0
        safe_len = np.where(seg_len == 0.0, 1.0, seg_len)
        ux, uy = vx / safe_len, vy / safe_len
        px, py = site(sites[:, 0]), site(sites[:, 1])
        w1x = np.subtract(ax, px, out=buf("w1x"))
        w1y = np.subtract(ay, py, out=buf("w1y"))
        w2x = np.subtract(bx, px, out=buf("w2x"))
        w2y = np.subtract(by, py, out=buf("w2y"))
        tmp = buf("tmp")
        # hl = h L with h = (a - p).n, n = (-uy, ux), from the cross product of the
        # site-relative endpoints (less rounding than (a - p) x u when the foot is inside).
        hl = np.multiply(w2x, w1y, out=buf("hl"))
        hl -= np.multiply(w2y, w1x, out=tmp)
        # dot = (a - p).(b - p) = t1 t2 + d^2
        dot = np.multiply(w1x, w2x, out=buf("dot"))
        dot += np.multiply(w1y, w2y, out=tmp)
        if keep:
            self.t1 = w1x * ux + w1y * uy
        w1x *= w1x
        w1y *= w1y
        w1x += w1y
        w2x *= w2x
        w2y *= w2y
        w2x += w2y
        dl2 = None
        if dz2 is not None:
            # At height dz above the site: rho^2 and (a - p).(b - p) gain dz^2, and the
            # squared distance to the line times L^2, (h L)^2, gains dz^2 L^2.
            h2 = site(dz2)
            w1x += h2
            w2x += h2
            dot += h2
            dl2 = h2 * (seg_len * seg_len)
        rho1 = np.sqrt(w1x, out=w1x)
        rho2 = np.sqrt(w2x, out=w2x)
        r12 = np.multiply(rho1, rho2, out=buf("r12"))
        # D = rho1 rho2 + dot = (d L)^2 / (rho1 rho2 + |dot|) + 2 max(dot, 0): a sum of
        # non-negative terms on either side (rho1 rho2 + dot cancels as theta -> pi).
        D = np.abs(dot, out=buf("D"))
        D += r12
        with np.errstate(invalid="ignore", divide="ignore"):  # 0/0 only at a hit, fixed below
            dl = np.multiply(hl, hl, out=w2y)  # (d L)^2
            if dl2 is not None:
                dl += dl2
            np.divide(dl, D, out=D)
        np.maximum(dot, 0.0, out=dot)
        dot *= 2.0
        D += dot
        hit = None
        if not np.greater(D, 0.0, out=buf("mask", bool)).all():
            # D == 0 (or 0/0 with an endpoint on the site): the segment touches the site.
            # (A zero-length segment is flagged only when it sits on the site.)
            hit = ~work.buf("mask", bool)
            D[hit] = 1.0
            if hit.any():
                r12[hit] = 1.0
            else:
                hit = None
        if keep:
            self.rho1, self.rho2 = rho1.copy(), rho2.copy()
        rsum = np.add(rho1, rho2, out=rho1)
        z = np.abs(hl, out=w2y) if dl2 is None else np.sqrt(np.multiply(hl, hl, out=w2y) + dl2, out=w2y)  # d L
        z /= D
        np.maximum(z, 1e-300, out=z)  # atan(z)/z -> 1 as z -> 0 without a 0/0
        atanz = np.arctan(z, out=rho2)
        ld = np.divide(seg_len, D, out=D)  # L / D
        self.work = work
        self.transposed = transposed
        self.site_axis = 0 if transposed else 1
        self.seg_len, self.zero, self.hit = seg_len, zero, hit
        self.ux, self.uy = ux, uy
        self.hl = hl
        self.rsum, self.r12 = rsum, r12
        self.z, self.atanz, self.ld = z, atanz, ld

    @property
    def g(self):
        """theta / d = 2 (L/D) atan(z)/z."""
        g = self.atanz / self.z
        g *= self.ld
        g *= 2.0
        return g

    def _finish(self, out):
        if self.zero.any():
            if self.transposed:
                out[:, self.zero] = 0.0
            else:
                out[self.zero, :] = 0.0
        if self.hit is not None:
            out[self.hit] = np.inf
        return out

    def _inv_sum_sq(self):
        """(1/rho1 + 1/rho2)**2 = ((rho1 + rho2) / (rho1 rho2))**2."""
        s = self.rsum / self.r12
        s *= s
        return s

    def radar2(self, out=None, consume=False):
        """2 I_4 = g^3 c3(theta) + (L/D) (1/rho1 + 1/rho2)^2, *before* zero/hit fixes.

        With ``consume=True`` it overwrites ``z`` and ``atanz`` (the exposure-only hot
        path calls it once, last). See the module docstring.
        """
        buf = self.work.buf
        out = np.divide(self.rsum, self.r12, out=out)
        out *= out
        out *= self.ld
        atanz, z, ld = self.atanz, self.z, self.ld
        far = np.flatnonzero(np.greater_equal(atanz, 0.5 * SERIES_THETA, out=buf("mask", bool)))
        if far.size:
            # Direct form where theta >= SERIES_THETA (the series below needs small theta):
            # (theta - sin theta) / d^3 with sin(theta) = 2 z / (1 + z^2), 1/d = ld / z.
            zf = np.take(z, far)
            th = 2.0 * np.take(atanz, far)
            inv_d = np.take(ld, far) / zf
            far_vals = (th - 2.0 * zf / (1.0 + zf * zf)) * inv_d**3
            far_vals += np.take(out, far)
        # g^3 c3 = 8 (ld atanz / z)^3 c3(2 atanz), series in atanz**2 below the cut.
        ul = np.divide(atanz, z, out=z if consume else None)
        ul *= ld
        cube = np.multiply(ul, ul, out=buf("tmp"))
        cube *= ul
        x = np.multiply(atanz, atanz, out=atanz if consume else None)
        cube *= horner(C3_TERM, x, out=ul)
        out += cube
        if far.size:
            np.put(out, far, far_vals)
        return out

    def radar(self, out=None, consume=False):
        """I_4 (zero-length segments give 0, hits give inf)."""
        out = self.radar2(out, consume)
        out *= 0.5
        return self._finish(out)

    def i6(self):
        """I_6 before zero/hit fixes, trig-free (sin and cos of theta from z = tan(theta/2)).

        I_6 = g^5 c5(theta) + inv^2 ld^3 / (1 + z^2) + inv^4 ld (1 - z^2) / 8, with
        inv = 1/rho1 + 1/rho2 and ld = L/D (module docstring, kappa eliminated).
        """
        z, ld, atanz = self.z, self.ld, self.atanz
        inv2 = self._inv_sum_sq()
        zz1 = z * z
        zz1 += 1.0
        out = ld * ld
        out *= ld
        out *= inv2
        out /= zz1
        last = inv2 * inv2
        last *= ld
        np.subtract(2.0, zz1, out=zz1)  # 1 - z^2
        last *= zz1
        last *= 0.125
        out += last
        g5 = self.g
        g2 = g5 * g5
        g5 *= g2
        g5 *= g2
        x = atanz * atanz
        c5 = horner(C5_TERM, x)
        far = np.flatnonzero(atanz >= 0.5 * SERIES_THETA)
        if far.size:
            th = 2.0 * np.take(atanz, far)
            zf = np.take(z, far)
            sn = 2.0 * zf / (1.0 + zf * zf)
            cs = (1.0 - zf * zf) / (1.0 + zf * zf)
            np.put(c5, far, (0.375 * th - 0.5 * sn + 0.125 * sn * cs) / th**5)
        g5 *= c5
        out += g5
        return out

    def passive(self):
        """I_2 = g = theta / d (zero-length segments give 0, hits give inf)."""
        return self._finish(self.g)


def _as_points(x, name):
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 1 and arr.shape[0] == 2:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"{name} must have shape (n, 2), got {np.shape(x)}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite")
    return arr


def _as_site_params(sites, powers, law):
    sites = _as_points(sites, "sites")
    n = sites.shape[0]
    powers = np.broadcast_to(np.asarray(powers, dtype=float), (n,))
    laws = np.broadcast_to(np.asarray(law), (n,))
    if not ((laws == RADAR) | (laws == PASSIVE)).all():
        raise InputError("law must be 4 (radar) or 2 (passive) for every site")
    if not np.all(np.isfinite(powers)) or np.any(powers < 0):
        raise InputError("powers must be finite and non-negative")
    return sites, powers, laws.astype(int)


def _blocks(n_seg, n_sites):
    step = max(1, _BLOCK_PAIRS // max(n_sites, 1))
    return [slice(start, min(n_seg, start + step)) for start in range(0, n_seg, step)]


_num_threads = None
_thread_count = threading.local()  # a Python thread's own count (:func:`one_thread`)


def set_num_threads(n=None):
    """Set how many threads evaluate blocks of a large kernel call.

    Parameters
    ----------
    n : int or None
        Number of threads; ``None`` restores the default (environment variable
        ``ROUTEPLAN_NUM_THREADS``, else the number of usable cores). Use 1 inside
        process pools so workers do not oversubscribe the cores.
    """
    global _num_threads
    if n is not None and (int(n) != n or n < 1):
        raise InputError(f"number of threads must be a positive integer, got {n!r}")
    _num_threads = None if n is None else int(n)


@contextlib.contextmanager
def one_thread():
    """Kernel calls made by this Python thread inside the block run on one thread.

    For work that is itself spread over Python threads (each thread one core, as
    :func:`routeplan.planning.pipeline.map_candidates` does), so that no call inside
    it takes the other cores too. Other threads keep their own count.
    """
    before = getattr(_thread_count, "n", None)
    _thread_count.n = 1
    try:
        yield
    finally:
        _thread_count.n = before


def get_num_threads():
    """Number of threads a large kernel call uses (see :func:`set_num_threads`, :func:`one_thread`)."""
    own = getattr(_thread_count, "n", None)
    if own is not None:
        return own
    if _num_threads is not None:
        return _num_threads
    env = os.environ.get("ROUTEPLAN_NUM_THREADS")
    if env and env.strip().isdigit() and int(env) > 0:
        return int(env)
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def _run_blocks(task, slices):
    """Run ``task(slice, workspace_holder)`` over blocks, threaded when it pays.

    numpy releases the GIL inside its ufunc loops, so blocks evaluate in parallel.
    Each thread keeps one workspace; results go to disjoint slices of the output.
    A segment that passes within about 1e-100 of a site has an exposure beyond double
    precision: it overflows to inf, its true value's only representation, silently
    (numpy's error state is per thread, so each block sets it).
    """

    def run(chunk):
        holder = [None]
        with np.errstate(over="ignore", invalid="ignore"):  # inf - inf beside such a pass: masked
            for sl in chunk:
                task(sl, holder)

    n_threads = min(get_num_threads(), len(slices))
    if n_threads <= 1 or len(slices) < 4:
        run(slices)
        return
    chunks = [slices[i::n_threads] for i in range(n_threads)]

    with ThreadPoolExecutor(max_workers=n_threads) as pool:
        for fut in [pool.submit(run, c) for c in chunks]:
            fut.result()


def segment_exposure(a, b, sites, powers=1.0, law=RADAR, per_site=False, offsets=None):
    r"""Exact exposure of straight segments to point threats.

    Parameters
    ----------
    a, b : array_like, shape (E, 2) or (2,)
        Segment start and end points.
    sites : array_like, shape (N, 2)
        Threat positions.
    powers : float or array_like, shape (N,)
        Threat powers :math:`\alpha_j \ge 0` (same units convention as the scenario).
    law : {4, 2} or array_like of those, shape (N,)
        Range exponent per site: 4 for a radar (Eq. 3.1), 2 for a passive sensor
        (Eq. 4.1). Mixed threat sets pass an array.
    per_site : bool
        If True return the (E, N) matrix of per-site exposures (powers applied).
    offsets : array_like, shape (N,), or None
        Height of the segments above each site: ranges are then 3-D,
        :math:`\sqrt{|x-p_j|^2 + \Delta_j^2}` (the distance to the line becomes
        :math:`\sqrt{d^2+\Delta^2}`; the closed forms are unchanged). None: in the plane.

    Returns
    -------
    ndarray, shape (E,) or (E, N)
        :math:`\sum_j \alpha_j \int_a^b ds/|x-p_j|^{k_j}`; ``inf`` where a segment
        touches a site; 0 for zero-length segments that do not sit on a site.

    Notes
    -----
    Accuracy (relative, against 50-digit quadrature; see ``tests/test_exposure.py``):
    about 1e-15 on generic segments, <= 1e-12 on nearly collinear segments whose foot
    of perpendicular is outside the segment, <= 1e-9 for near hits (foot inside,
    :math:`d \ge 10^{-6}L`) and for :math:`L/d` from 1e-6 to 1e6. Evaluation is blocked
    over segments, so memory stays bounded for large E × N. Planar totals
    (``per_site=False``, no ``offsets``) take the compiled kernel when numba is installed
    (extra ``[fast]``; the same formulas, to rounding); it also keeps segments shorter
    than 1e-154 exact, where the squared length this path forms underflows.

    References
    ----------
    Hebert (2001), Eqs. (3.1), (4.1); the closed form is derived in the module
    docstring because the printed Eq. (5.1) is wrong.

    Examples
    --------
    A unit segment passing at distance 1 from a unit radar, symmetric about the foot:

    >>> import numpy as np
    >>> from routeplan.exposure import segment_exposure
    >>> e = segment_exposure([[-0.5, 1.0]], [[0.5, 1.0]], [[0.0, 0.0]])
    >>> exact = 0.5 * (0.5 / 1.25 + np.arctan(0.5)) * 2
    >>> bool(np.isclose(e[0], exact, rtol=1e-14))
    True
    """
    a = _as_points(a, "a")
    b = _as_points(b, "b")
    if a.shape != b.shape:
        raise InputError(f"a and b must have the same shape, got {a.shape} and {b.shape}")
    sites, powers, laws = _as_site_params(sites, powers, law)
    n_seg, n_sites = a.shape[0], sites.shape[0]
    out = np.zeros((n_seg, n_sites)) if per_site else np.zeros(n_seg)
    if n_sites == 0 or n_seg == 0:
        return out
    if offsets is not None:
        offsets = np.broadcast_to(np.asarray(offsets, float), (n_sites,))
        if not np.all(np.isfinite(offsets)):
            raise InputError("offsets must be finite")
        if not np.any(offsets):
            offsets = None
    # planar totals take the compiled kernel when installed, small calls too (4-25x faster
    # than the value-only numpy path below, measured at 32 x 20 and 512 x 20 pairs)
    if offsets is None and not per_site and _compiled_kernel():
        return segment_exposure_arrays(a, b, sites, powers, laws)
    for k in (RADAR, PASSIVE):
        idx = np.flatnonzero(laws == k)
        if idx.size == 0:
            continue
        sub, pw = sites[idx], powers[idx]
        zero_power = pw == 0.0
        dz2 = None if offsets is None else offsets[idx] ** 2

        transposed = idx.size < _TRANSPOSE_BELOW

        def task(sl, holder, k=k, idx=idx, sub=sub, pw=pw, zero_power=zero_power, transposed=transposed,
                 dz2=dz2):
            pairs = _Pairs(a[sl], b[sl], sub, holder[0], transposed=transposed, dz2=dz2)
            holder[0] = work = pairs.work
            if k == RADAR and not per_site and pairs.hit is None and not pairs.zero.any():
                vals = pairs.radar2(out=work.buf("out"), consume=True)
                out[sl] += (0.5 * pw) @ vals if transposed else vals @ (0.5 * pw)
                return
            if k == RADAR:
                vals = pairs.radar(out=work.buf("out"), consume=True)
            else:
                vals = pairs.passive()
            if transposed:
                vals = vals.T
            if per_site or pairs.hit is not None:
                with np.errstate(invalid="ignore"):  # 0 * inf at a hit zero-power site
                    vals = vals * pw
                # 0 * inf would be NaN for a zero-power site: such a site contributes 0.
                vals[:, zero_power] = 0.0
                if per_site:
                    out[sl, idx] = vals
                else:
                    out[sl] += vals.sum(axis=1)
            else:
                out[sl] += vals @ pw

        _run_blocks(task, _blocks(n_seg, idx.size))
    return out


def segment_exposure_grad(a, b, sites, powers=1.0, law=RADAR):
    r"""Exposure of each segment and its gradient with respect to both endpoints.

    Parameters
    ----------
    a, b, sites, powers, law
        As in :func:`segment_exposure`.

    Returns
    -------
    value : ndarray, shape (E,)
        Exposure of each segment (all sites summed).
    grad_a, grad_b : ndarray, shape (E, 2)
        :math:`\partial J/\partial a` and :math:`\partial J/\partial b`. Zero for
        zero-length segments (the exposure is not differentiable there) and for
        segments that touch a site (whose value is ``inf``).

    Notes
    -----
    With :math:`f_i = \rho_i^{-k}` and :math:`I_{k+2}` the next-order integral,

    .. math::

        \partial_a J &= -f_1\hat u + \frac{h}{L}(f_1-f_2)\hat n - \frac{k h t_2}{L} I_{k+2}\hat n,\\
        \partial_b J &= f_2\hat u + \frac{h}{L}(f_2-f_1)\hat n + \frac{k h t_1}{L} I_{k+2}\hat n .
    """
    a = _as_points(a, "a")
    b = _as_points(b, "b")
    sites, powers, laws = _as_site_params(sites, powers, law)
    return segment_exposure_grad_arrays(a, b, sites, powers, laws)


_compiled = None  # the numba kernel (extra [fast]), loaded on first use
_per_site = None  # its per-site sums over a route, loaded with it
_hessians = None  # its exact segment Hessians, loaded with it
_route_objective = None  # its whole-route objective and gradient, loaded with it
_parallel_pairs = 0  # calls with at least this many pairs run threaded (the kernel's PARALLEL_PAIRS)


def _compiled_kernel():
    """The compiled gradient kernel, or False without numba or with
    ``ROUTEPLAN_KERNEL=numpy``."""
    global _compiled, _per_site, _hessians, _route_objective, _parallel_pairs
    if _compiled is None:
        _compiled = False
        if os.environ.get("ROUTEPLAN_KERNEL", "").strip().lower() != "numpy":
            try:
                from . import kernel_numba as kn
            except ImportError:
                pass
            else:
                _compiled, _per_site = kn.segment_exposure_grad_compiled, kn.route_exposure_per_site_compiled
                _hessians, _parallel_pairs = kn.segment_hessians_compiled, kn.PARALLEL_PAIRS
                _route_objective = kn.route_objective_compiled
    return _compiled


def compiled_kernel_available():
    """Is the compiled kernel in use (numba installed, and not ``ROUTEPLAN_KERNEL=numpy``)?"""
    return bool(_compiled_kernel())


def _threads(pairs):
    """Threads for a compiled call of ``pairs`` segment-site pairs: one below the
    threaded size (no need to ask the system), else :func:`get_num_threads`."""
    return get_num_threads() if pairs >= _parallel_pairs else 1


def segment_exposure_arrays(a, b, sites, powers, laws):
    """:func:`segment_exposure` (the totals, (E,)) on already validated planar arrays:
    the compiled kernel without the checks when it is installed, else the numpy path."""
    if a.shape[0] and sites.shape[0] and (fast := _compiled_kernel()):
        return fast(a, b, sites, powers, laws, want_grad=False, threads=_threads(a.shape[0] * sites.shape[0]))[0]
    return segment_exposure(a, b, sites, powers, laws)


def route_objective_arrays(w, sites, powers, laws, price):
    """``(value, grad_a, grad_b, grad, seg_len)`` of polyline ``w`` (M, 2) in one compiled
    call: per-segment exposures and end gradients (as :func:`segment_exposure_grad_arrays`
    returns them), segment lengths, and the gradient (M, 2) of exposure + ``price`` ·
    length, with :func:`assemble_route_grad`'s and ``length_and_grad``'s operations. None
    without the compiled kernel (the caller then assembles them itself, with the same
    result)."""
    if not (len(w) > 1 and sites.shape[0] and _compiled_kernel() and _route_objective is not None):
        return None
    return _route_objective(w, sites, powers, laws, price, threads=_threads((len(w) - 1) * sites.shape[0]))


def segment_hessians_arrays(a, b, sites, powers, laws, price):
    """Every segment's exact Hessian (E, 4, 4) of exposure + ``price`` · length over its
    ends (validated planar arrays): one compiled call with the ``[fast]`` extra
    (:func:`routeplan.core.kernel_numba._pair_hessian`), else the same formulas in numpy
    (:func:`_segment_hessians_numpy`; the same numbers to rounding)."""
    if a.shape[0] and sites.shape[0] and _compiled_kernel() and _hessians is not None:
        return _hessians(a, b, sites, powers, laws, price, threads=_threads(2 * a.shape[0] * sites.shape[0]))
    return _segment_hessians_numpy(a, b, sites, powers, laws, price)


def _segment_hessians_numpy(a, b, sites, powers, laws, price):
    """:func:`segment_hessians_arrays` in numpy: per law, every pair's coefficients of the
    (u, n) frame (kernel_numba's ``_pair_hessian``: the exposure's first and second
    derivatives in t1, t2, h through the chain rule; E_hh from the reduction formula of
    I_{k+4}, so only I_{k+2} is needed), summed over the sites, then each segment's
    blocks. A pair with no gradient (a hit, a zero-length segment) or a term beyond
    double precision adds nothing."""
    n_seg = a.shape[0]
    coef = np.zeros((9, n_seg))
    for k in (RADAR, PASSIVE):
        idx = np.flatnonzero(laws == k)
        if idx.size == 0 or n_seg == 0:
            continue
        pr = _Pairs(a, b, sites[idx], keep=True)
        ik2 = pr.i6() if k == RADAR else pr.radar2() * 0.5
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            inv1, inv2 = 1.0 / (pr.rho1 * pr.rho1), 1.0 / (pr.rho2 * pr.rho2)
            f1, f2 = (inv1 * inv1, inv2 * inv2) if k == RADAR else (inv1, inv2)
            seg_len = np.where(pr.seg_len == 0.0, 1.0, pr.seg_len)
            lam = 1.0 / seg_len
            lam2 = lam * lam
            q = pr.hl / (seg_len * seg_len)
            h = q * seg_len
            t1 = pr.t1
            t2 = t1 + seg_len
            g1, g2 = f1 * inv1, f2 * inv2
            kk = float(k)
            a1, a2, ah = -f1, f2, -kk * h * ik2
            b11, b22 = kk * t1 * g1, -kk * t2 * g2
            b1h, b2h = kk * h * g1, -kk * h * g2
            bhh = kk * (kk * ik2 + t2 * g2 - t1 * g1)
            a12, b12, bh, qq = a1 + a2, b11 + b22, b1h + b2h, q * q
            terms = (
                b11,
                (ah * t2 - a12 * h) * lam2 - b11 * q + b1h * t2 * lam,
                ((-a1 * (seg_len + t2) - a2 * t2 - ah * h) * lam2 + b12 * qq + bhh * t2 * t2 * lam2
                 - 2.0 * bh * q * t2 * lam),
                b22,
                (ah * t1 - a12 * h) * lam2 + b22 * q - b2h * t1 * lam,
                ((-a1 * t1 + a2 * (seg_len - t1) - ah * h) * lam2 + b12 * qq + bhh * t1 * t1 * lam2
                 - 2.0 * bh * q * t1 * lam),
                (a12 * h - ah * t2) * lam2 + b11 * q - b1h * t1 * lam,
                (a12 * h - ah * t1) * lam2 - b22 * q + b2h * t2 * lam,
                ((a1 * t2 + a2 * t1 + ah * h) * lam2 - b12 * qq - bhh * t1 * t2 * lam2
                 + bh * q * lam * (t1 + t2)),
            )
            bad = ~np.isfinite(sum(terms))
        if pr.hit is not None:
            bad |= pr.hit
        bad[pr.zero, :] = True
        pw = powers[idx][None, :]
        with np.errstate(invalid="ignore", over="ignore"):  # the bad pairs' products, dropped
            for r, t in enumerate(terms):
                coef[r] += np.where(bad, 0.0, t * pw).sum(axis=1)
    return _frame_blocks(a, b, coef, price)


def _frame_blocks(a, b, coef, price):
    """Segments' 4 × 4 Hessians from their summed (u, n)-frame coefficients ``coef``
    (9, E) (:func:`_segment_hessians_numpy`), with λ · length's exact (I − u uᵀ) / L blocks."""
    n_seg = a.shape[0]
    d = b - a
    ln = np.hypot(d[:, 0], d[:, 1])
    ok = ln > 0
    u = np.divide(d, ln[:, None], out=np.zeros_like(d), where=ok[:, None])
    nv = np.column_stack([-u[:, 1], u[:, 0]])
    uu, un = u[:, :, None] * u[:, None, :], u[:, :, None] * nv[:, None, :]
    nu, nn = nv[:, :, None] * u[:, None, :], nv[:, :, None] * nv[:, None, :]
    c = coef[:, :, None, None]
    hs = np.empty((n_seg, 4, 4))
    hs[:, :2, :2] = c[0] * uu + c[1] * (un + nu) + c[2] * nn
    hs[:, 2:, 2:] = c[3] * uu + c[4] * (un + nu) + c[5] * nn
    hs[:, :2, 2:] = c[6] * un + c[7] * nu + c[8] * nn
    hs[:, 2:, :2] = hs[:, :2, 2:].transpose(0, 2, 1)
    if price:
        proj = np.eye(2)[None] - uu
        proj *= np.divide(price, ln, out=np.zeros_like(ln), where=ok)[:, None, None]
        hs[:, :2, :2] += proj
        hs[:, 2:, 2:] += proj
        hs[:, :2, 2:] -= proj
        hs[:, 2:, :2] -= proj
    return hs


def route_exposure_per_site_arrays(a, b, sites, powers, laws):
    """Each site's exposure summed over the segments ``a → b`` (validated planar arrays), (N,).

    The compiled kernel when numba is installed (no (E, N) matrix is formed), else the
    column sums of :func:`segment_exposure` with ``per_site=True``.
    """
    if a.shape[0] and sites.shape[0] and _compiled_kernel() and _per_site is not None:
        return _per_site(a, b, sites, powers, laws, threads=get_num_threads())
    return segment_exposure(a, b, sites, powers, laws, per_site=True).sum(axis=0)


def segment_exposure_grad_arrays(a, b, sites, powers, laws, offsets=None):
    """:func:`segment_exposure_grad` on already validated arrays (the refiner's hot path).

    Planar calls go to the compiled kernel when numba is installed (extra ``[fast]``):
    small ones on one thread (there the numpy kernel's time is the fixed cost of its
    array operations), large ones on every thread
    (:data:`routeplan.core.kernel_numba.PARALLEL_PAIRS`). Without numba (or with
    ``ROUTEPLAN_KERNEL=numpy``) calls are blocked and threaded in numpy. ``offsets``
    (N,), the height of the segments above each site, always takes the numpy kernel.
    """
    n_seg, n_sites = a.shape[0], sites.shape[0]
    if offsets is not None and not np.any(offsets):
        offsets = None
    if offsets is None and 0 < n_seg * n_sites and (fast := _compiled_kernel()):
        return _hits_have_no_gradient(*fast(a, b, sites, powers, laws, threads=_threads(n_seg * n_sites)))
    return _hits_have_no_gradient(*_segment_exposure_grad_numpy(a, b, sites, powers, laws, offsets))


def _hits_have_no_gradient(value, grad_a, grad_b):
    """Gradient components beyond double precision (a pass within about 1e-60 of a radar)
    are zero, as an exact hit's pair is: never NaN. The value stays what it is (finite
    and huge, or inf), so no descent method steps towards it."""
    if math.isfinite(float(grad_a.sum()) + float(grad_b.sum())):  # the usual case, one pass each
        return value, grad_a, grad_b
    for g in (grad_a, grad_b):
        g[~np.isfinite(g)] = 0.0
    return value, grad_a, grad_b


def _grad_terms(pr, k):
    """Per-pair terms of the exposure gradient (module docstring): ``I_k``, ``f1``, ``f2``,
    ``(f1 - f2) h / L``, ``k h t1 I_{k+2} / L``, ``k h t2 I_{k+2} / L``, and the pairs
    with no gradient (a hit, a zero-length segment) or None."""
    ik = pr.radar() if k == RADAR else pr.passive()
    nxt = pr.i6() if k == RADAR else pr.radar2() * 0.5
    f1 = pr.rho1 * pr.rho1
    f2 = pr.rho2 * pr.rho2
    if k == RADAR:
        f1 *= f1
        f2 *= f2
    with np.errstate(divide="ignore"):
        np.divide(1.0, f1, out=f1)
        np.divide(1.0, f2, out=f2)
    safe_len = np.where(pr.seg_len == 0.0, 1.0, pr.seg_len)
    h_over_l = pr.hl / (safe_len * safe_len)
    with np.errstate(invalid="ignore"):  # inf - inf at a hit: masked below
        diff = f1 - f2
        diff *= h_over_l
        nxt *= h_over_l
        nxt *= k
        r1 = nxt * pr.t1
        r2 = pr.t1 + pr.seg_len
        r2 *= nxt
    bad = pr.hit
    if pr.zero.any():
        bad = np.zeros(ik.shape, dtype=bool) if bad is None else bad.copy()
        bad[pr.zero, :] = True
    if bad is not None:
        for arr in (f1, f2, diff, r1, r2):
            arr[bad] = 0.0
    return ik, f1, f2, diff, r1, r2, bad


def _add_endpoint_grads(pr, sums, grad_a, grad_b, sl):
    """Endpoint gradients from the site-summed terms ``(f1, f2, diff, r1, r2)``."""
    s1, s2, sd, sr1, sr2 = sums
    ux, uy = pr.ux[:, 0], pr.uy[:, 0]
    ga_u, ga_n = -s1, sd - sr2
    gb_u, gb_n = s2, -sd + sr1
    # n = (-uy, ux)
    grad_a[sl, 0] += ga_u * ux - ga_n * uy
    grad_a[sl, 1] += ga_u * uy + ga_n * ux
    grad_b[sl, 0] += gb_u * ux - gb_n * uy
    grad_b[sl, 1] += gb_u * uy + gb_n * ux


def _segment_exposure_grad_numpy(a, b, sites, powers, laws, offsets=None):
    """The numpy kernel of :func:`segment_exposure_grad_arrays`, blocked and threaded."""
    n_seg, n_sites = a.shape[0], sites.shape[0]
    value = np.zeros(n_seg)
    grad_a = np.zeros((n_seg, 2))
    grad_b = np.zeros((n_seg, 2))
    if n_sites == 0 or n_seg == 0:
        return value, grad_a, grad_b
    for k in (RADAR, PASSIVE):
        idx = np.flatnonzero(laws == k)
        if idx.size == 0:
            continue
        sub, pw = sites[idx], powers[idx]
        dz2 = None if offsets is None else offsets[idx] ** 2

        def task(sl, holder, k=k, sub=sub, pw=pw, dz2=dz2):
            pr = _Pairs(a[sl], b[sl], sub, holder[0], keep=True, dz2=dz2)
            holder[0] = pr.work
            ik, f1, f2, diff, r1, r2, bad = _grad_terms(pr, k)
            if bad is not None:
                with np.errstate(invalid="ignore"):
                    vals = ik * pw
                vals[:, pw == 0.0] = 0.0
                value[sl] += vals.sum(axis=1)
            else:
                value[sl] += ik @ pw
            _add_endpoint_grads(pr, [arr @ pw for arr in (f1, f2, diff, r1, r2)], grad_a, grad_b, sl)

        _run_blocks(task, _blocks(n_seg, idx.size))
    return value, grad_a, grad_b


def pair_exposure_grad(a, b, sites, powers, laws, offsets=None):
    """Exposure of segment i to site i alone, and its endpoint gradients (validated arrays).

    Parameters
    ----------
    a, b, sites : ndarray, shape (m, 2)
    powers, laws : ndarray, shape (m,)
    offsets : ndarray, shape (m,) or None
        Height of segment i above site i (3-D ranges); None in the plane.

    Returns
    -------
    value : ndarray, shape (m,)
    grad_a, grad_b : ndarray, shape (m, 2)
        As :func:`segment_exposure_grad` for each pair (zero at a hit, value inf).
    """
    m = a.shape[0]
    value, grad_a, grad_b = np.zeros(m), np.zeros((m, 2)), np.zeros((m, 2))
    for k in (RADAR, PASSIVE):
        idx = np.flatnonzero(laws == k)
        if idx.size == 0:
            continue
        pr = _Pairs(a[idx], b[idx], sites[idx], keep=True, pairwise=True,
                    dz2=None if offsets is None else offsets[idx] ** 2)
        ik, *terms, bad = _grad_terms(pr, k)
        pw = powers[idx][:, None]
        with np.errstate(invalid="ignore"):
            vals = (ik * pw)[:, 0]
        vals[powers[idx] == 0.0] = 0.0
        value[idx] = vals
        ga, gb = np.zeros((idx.size, 2)), np.zeros((idx.size, 2))
        _add_endpoint_grads(pr, [(t * pw)[:, 0] for t in terms], ga, gb, slice(None))
        grad_a[idx], grad_b[idx] = ga, gb
    return _hits_have_no_gradient(value, grad_a, grad_b)


def pair_exposure(a, b, sites, powers, laws, offsets=None):
    """Exposure of segment i to site i alone (validated arrays, as :func:`pair_exposure_grad`)."""
    m = a.shape[0]
    value = np.zeros(m)
    for k in (RADAR, PASSIVE):
        idx = np.flatnonzero(laws == k)
        if idx.size == 0:
            continue
        pr = _Pairs(a[idx], b[idx], sites[idx], pairwise=True,
                    dz2=None if offsets is None else offsets[idx] ** 2)
        vals = (pr.radar() if k == RADAR else pr.passive())[:, 0]
        with np.errstate(invalid="ignore"):
            vals = vals * powers[idx]
        vals[powers[idx] == 0.0] = 0.0
        value[idx] = vals
    return value


def threat_arrays(threats):
    """Sites, powers and laws of a threat set.

    Parameters
    ----------
    threats : Scenario, ThreatField, sequence of Threat, or tuple (sites, powers, laws)
        Anything with ``threats``; a sequence of objects with ``position``, ``power``
        and ``kind`` (``"radar"`` or ``"passive"``); or the three arrays themselves.
        A scenario or field with heights or range limits is refused (InputError): the
        three arrays cannot carry them.

    Returns
    -------
    sites : ndarray, shape (N, 2)
    powers : ndarray, shape (N,)
    laws : ndarray of int, shape (N,)
    """
    fld = _field_of(threats)
    if fld is not None:
        if not fld.plain:
            raise InputError("these threats have heights or range limits, which (sites, powers, laws) cannot "
                             "carry: use their ThreatField (Scenario.field)")
        return fld.triple
    if hasattr(threats, "threat_arrays"):
        return threats.threat_arrays()
    if hasattr(threats, "threats"):
        threats = threats.threats
    if isinstance(threats, tuple) and len(threats) == 3 and not hasattr(threats[0], "position"):
        sites, powers, laws = threats
        return _as_site_params(np.reshape(np.asarray(sites, float), (-1, 2)), powers, laws)
    threats = list(threats)
    if any(getattr(t, "elevation", 0.0) or getattr(t, "range_limited", False) for t in threats):
        raise InputError("threats with an elevation or range limits need their Scenario (its altitude) or a "
                         "ThreatField, not a bare list")
    sites = np.array([t.position for t in threats], dtype=float).reshape(-1, 2)
    powers = np.array([t.power for t in threats], dtype=float)
    laws = np.array([RADAR if t.kind == "radar" else PASSIVE for t in threats], dtype=int)
    return sites, powers, laws


def _field_of(threats):
    """The :class:`~routeplan.core.field.ThreatField` of ``threats``: a Scenario's
    ``exposure_field``, a field itself, or None for other threat sets."""
    fld = getattr(threats, "exposure_field", None)
    if fld is None and hasattr(threats, "triple") and hasattr(threats, "plain"):
        fld = threats
    return fld


def _non_plain(threats):
    fld = _field_of(threats)
    return fld if fld is not None and not fld.plain else None


def _route_points(waypoints):
    pts = _as_points(waypoints, "waypoints")
    if pts.shape[0] < 2:
        raise InputError("a route needs at least 2 waypoints")
    return pts


def route_exposure(waypoints, threats, per_threat=False):
    """Total exact exposure of a polyline.

    Parameters
    ----------
    waypoints : array_like, shape (M, 2)
        Route vertices, start first, M >= 2.
    threats : Scenario, sequence of Threat, or (sites, powers, laws)
        See :func:`threat_arrays`.
    per_threat : bool
        If True return the (N,) exposure to each threat instead of the total.

    Returns
    -------
    float or ndarray, shape (N,)

    Examples
    --------
    >>> from routeplan.exposure import route_exposure
    >>> sites, powers, laws = [[0.0, 0.0]], [1.0], [4]
    >>> round(route_exposure([[1.0, 0.0], [2.0, 0.0]], (sites, powers, laws)), 12)
    0.291666666667
    """
    if (fld := _non_plain(threats)) is not None:
        return fld.route_exposure(waypoints, per_threat)
    pts = _route_points(waypoints)
    sites, powers, laws = threat_arrays(threats)
    if per_threat:
        return route_exposure_per_site_arrays(pts[:-1], pts[1:], sites, powers, laws)
    return float(segment_exposure(pts[:-1], pts[1:], sites, powers, laws).sum())


def route_exposure_and_grad(waypoints, threats):
    """Total exposure of a polyline and its gradient with respect to every waypoint.

    Parameters
    ----------
    waypoints : array_like, shape (M, 2)
    threats : Scenario, sequence of Threat, or (sites, powers, laws)

    Returns
    -------
    value : float
    grad : ndarray, shape (M, 2)
    """
    if (fld := _non_plain(threats)) is not None:
        return fld.route_exposure_and_grad(waypoints)
    pts = _route_points(waypoints)
    sites, powers, laws = threat_arrays(threats)
    val, ga, gb = segment_exposure_grad(pts[:-1], pts[1:], sites, powers, laws)
    return assemble_route_grad(pts, val, ga, gb)


def assemble_route_grad(pts, val, ga, gb):
    """Route exposure and its gradient per waypoint (M, 2) from the per-segment values
    and end gradients of :func:`segment_exposure_grad_arrays`."""
    grad = np.zeros_like(pts)
    grad[:-1] += ga
    grad[1:] += gb
    return float(val.sum()), grad


def route_exposure_and_grad_arrays(pts, sites, powers, laws):
    """route_exposure_and_grad for a finite (M, 2) float array and validated threats."""
    return assemble_route_grad(pts, *segment_exposure_grad_arrays(pts[:-1], pts[1:], sites, powers, laws))


def route_exposure_grad(waypoints, threats):
    """Analytic gradient of :func:`route_exposure` with respect to every waypoint.

    Returns
    -------
    ndarray, shape (M, 2)
    """
    return route_exposure_and_grad(waypoints, threats)[1]


def route_length(waypoints):
    """Euclidean length of a polyline, shape (M, 2) → float."""
    return polyline_length(_route_points(waypoints))


def exposure_density(points, threats):
    r"""Pointwise exposure rate :math:`G(x) = \sum_j \alpha_j/|x-p_j|^{k_j}`.

    Parameters
    ----------
    points : array_like, shape (..., 2)
    threats : Scenario, sequence of Threat, or (sites, powers, laws)

    Returns
    -------
    ndarray, shape (...)
        ``inf`` at a site.
    """
    if (fld := _non_plain(threats)) is not None:
        return fld.density(points)
    pts = np.asarray(points, dtype=float)
    sites, powers, laws = threat_arrays(threats)
    out = np.zeros(pts.shape[:-1])
    for p, w, k in zip(sites, powers, laws):
        r2 = ((pts - p) ** 2).sum(axis=-1)
        with np.errstate(divide="ignore"):
            out += w / r2 ** (k // 2)
    return out
