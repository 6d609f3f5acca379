r"""Exact exposure of circular arcs to radars (1/r⁴) and passive sensors (1/r²).

A flyable route is made of straight segments (:mod:`routeplan.core.exposure`) and arcs
of the turn radius. The exposure of an arc also has a closed form.

Derivation
----------
Put the arc on the circle of centre :math:`c` and radius :math:`\rho`, the site at
distance :math:`D` from :math:`c`, and measure the arc's angle :math:`\psi` from the
point of the circle nearest the site. With :math:`\sigma = \psi/2`,

.. math::

    r^2 = D^2 + \rho^2 - 2D\rho\cos\psi = \delta^2\cos^2\sigma + \Sigma^2\sin^2\sigma,
    \qquad \delta = |D-\rho|,\ \Sigma = D + \rho,

and :math:`ds = 2\rho\,d\sigma`. The integrand is even about :math:`\sigma = 0` (the
nearest point) and about :math:`\sigma = \pi/2` (the farthest point), so the arc is cut
at every multiple of π/4 in σ and each piece folded onto :math:`[0, \pi/2]`:

* **near pieces** (:math:`\sigma \le \pi/4`), :math:`v = \tan\sigma \in [0, 1]`:

  .. math::

      \int \frac{d\sigma}{r^2} = \frac{\arctan(\Sigma v/\delta)}{\delta\Sigma},\qquad
      \int \frac{d\sigma}{r^4} = \frac{(\Sigma^2-\delta^2)\,v}{2\delta^2\Sigma^2(\delta^2+\Sigma^2v^2)}
        + \frac{(\Sigma^2+\delta^2)\arctan(\Sigma v/\delta)}{2\delta^3\Sigma^3};

  from :math:`v = 0` every term is positive. This form is used on a piece that starts
  at the nearest point, or that starts within :math:`\delta/\Sigma` of it;
* **far pieces** and near pieces away from the nearest point,
  :math:`u = \cot\sigma`, :math:`x = \delta u/\Sigma`:

  .. math::

      \int \frac{d\sigma}{r^2} = \frac{u}{\Sigma^2}\,\mathrm{atanc}(x),\qquad
      \int \frac{d\sigma}{r^4} = \frac{u}{2\Sigma^4}\Big[u^2 h(x) + \frac{1}{1+x^2}
        + \mathrm{atanc}(x)\Big],

  with :math:`\mathrm{atanc}(x) = \arctan(x)/x` and
  :math:`h(x) = (\mathrm{atanc}(x) - 1/(1+x^2))/x^2` (both by their series for small
  :math:`x`); every term is positive and increasing in :math:`u`, and nothing divides
  by :math:`\delta`, so a site almost on the arc's circle does not cancel.

A site on the arc gives ``+inf``; a site at the centre gives :math:`\rho|\text{sweep}|/\rho^k`.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from .series import PASSIVE, RADAR

__all__ = ["arc_exposure", "arcs_exposure", "arc_points"]

_QUARTER = math.pi / 4


def _atanc(x):
    """atan(x)/x for x ≥ 0, by its series below 1e-3."""
    x = np.asarray(x, float)
    small = x < 1e-3
    xs = np.where(small, 1.0, x)
    x2 = x * x
    return np.where(small, 1 - x2 / 3 + x2 * x2 / 5 - x2**3 / 7, np.arctan(xs) / xs)


def _h(x):
    """(atanc(x) − 1/(1+x²))/x², by its series 2/3 − 4x²/5 + 6x⁴/7 − … below 0.35."""
    x = np.asarray(x, float)
    out = np.empty_like(x)
    small = x < 0.35
    xs = x[~small]
    out[~small] = (np.arctan(xs) / xs - 1 / (1 + xs * xs)) / (xs * xs)
    x2 = x[small] ** 2
    series = np.zeros_like(x2)
    for k in range(20, 0, -1):  # Horner on c_k = (−1)^(k+1) 2k/(2k+1); 0.35^40 < 1e-18
        series = (-1) ** (k + 1) * (2 * k / (2 * k + 1)) + x2 * series
    out[small] = series
    return out


def _near(v, delta, big, law):
    """∫₀^{atan v} dσ / r^k for the near form (k = law); every term positive."""
    with np.errstate(divide="ignore", invalid="ignore"):
        at = np.arctan2(big * v, delta)
        if law == PASSIVE:
            return at / (delta * big)
        q = delta * delta + big * big * v * v
        return ((big * big - delta * delta) * v / (2 * delta**2 * big**2 * q)
                + (big * big + delta * delta) * at / (2 * delta**3 * big**3))


def _far(u, delta, big, law):
    """∫ over σ from π/2 down to acot(u) of dσ / r^k, u ∈ [0, ∞); positive, increasing."""
    x = delta * u / big
    if law == PASSIVE:
        return u / big**2 * _atanc(x)
    return u / (2 * big**4) * (u * u * _h(x) + 1 / (1 + x * x) + _atanc(x))


def _pieces(s1, s2):
    """Cut [s1, s2] (σ, folded so s1 ∈ [−π/2, π/2)) at every multiple of π/4.

    Returns (lo, hi, near) arrays of shape (N, P ≤ 7): each piece folded onto [0, π/2] as
    [lo, hi], and whether it lies in the near zone (σ mod π within π/4 of 0).
    """
    k0 = np.floor(s1 / _QUARTER) + 1
    # a span of σ-length ≤ π holds at most 5 multiples of π/4; turns short of 2π need fewer
    count = int(min(6, np.ceil(np.max(s2 - s1, initial=0.0) / _QUARTER) + 1))
    marks = (k0[:, None] + np.arange(count)[None, :]) * _QUARTER
    marks = np.minimum(marks, s2[:, None])
    edges = np.concatenate([s1[:, None], marks, s2[:, None]], axis=1)
    a, b = edges[:, :-1], edges[:, 1:]
    mid = 0.5 * (a + b)
    shift = np.round(mid / math.pi) * math.pi
    fa, fb = np.abs(a - shift), np.abs(b - shift)
    lo, hi = np.minimum(fa, fb), np.minimum(np.maximum(fa, fb), math.pi / 2)
    lo = np.minimum(lo, hi)
    near = np.abs(mid - shift) <= _QUARTER
    return lo, hi, near


def _piece_integrals(lo, hi, near, delta, big, law, window=None):
    """Σ over each row's folded pieces of ∫_lo^hi dσ / r^k (pieces of shape (N, P)),
    each piece first cut to the row's visible window ``(wlo, whi)`` of folded σ."""
    if window is not None:
        lo = np.maximum(lo, window[0][:, None])
        hi = np.minimum(hi, window[1][:, None])
    rows, cols = np.nonzero(hi > lo)
    lo, hi, near = lo[rows, cols], hi[rows, cols], near[rows, cols]
    d, s = delta[rows], big[rows]
    tan_lo = np.tan(lo)
    use_near = near & ((lo == 0) | (s * tan_lo <= d))
    vals = np.empty(lo.size)
    i = np.nonzero(use_near)[0]
    start = np.zeros(i.size)
    inner = lo[i] > 0
    start[inner] = _near(tan_lo[i][inner], d[i][inner], s[i][inner], law)
    vals[i] = _near(np.tan(hi[i]), d[i], s[i], law) - start
    j = np.nonzero(~use_near)[0]
    cot_hi = np.cos(hi[j]) / np.sin(hi[j])
    vals[j] = _far(1 / tan_lo[j], d[j], s[j], law) - _far(cot_hi, d[j], s[j], law)
    return np.bincount(rows, weights=vals, minlength=delta.size)


def _window(dist, radius, dz, delta, big, min_range, max_range):
    """Folded σ ∈ [wlo, whi] where a site's 3-D range lies in [min_range, max_range].

    r² = δ² + (Σ² − δ²) sin²σ grows with the folded σ ∈ [0, π/2], so the visible set is
    one interval: sin²σ = (R² − δ²) / (4 D ρ) at a range bound R (empty: wlo > whi).
    """
    four = 4 * dist * radius

    def bound(r, inside_all):
        with np.errstate(divide="ignore", invalid="ignore"):
            x = (r - delta) * (r + delta) / four
        x = np.where(four > 0, x, np.where(inside_all, 2.0, -1.0))
        return np.where(x >= 1, math.pi / 2, np.where(x <= 0, -1.0, np.arcsin(np.sqrt(np.clip(x, 0, 1)))))

    r_mid = np.hypot(radius, dz)  # the range of every point when the site is at the centre
    whi = bound(max_range, r_mid <= max_range)
    wlo = np.maximum(bound(min_range, r_mid < min_range), 0.0)
    return wlo, whi


def _one_law(dist, sigma0, radius, sweep, law, dz=None, min_range=None, max_range=None):
    """∫ ds / r^k over arcs, one entry per (arc, site) pair (all arrays of one shape):
    sites at ``dist`` from the centre, each arc starting at σ = ``sigma0`` (half its angle
    from the point of its circle nearest the site) and sweeping ``sweep`` ≥ 0.

    ``dz``: height of the arc above the site (r² gains dz², so δ and Σ become
    √(δ² + dz²) and √(Σ² + dz²)); ``min_range``/``max_range``: the site counts only
    where its 3-D range lies between them (the folded pieces are cut to that window).
    """
    delta = np.abs(dist - radius)
    big = dist + radius
    if dz is not None:
        delta, big = np.hypot(delta, dz), np.hypot(big, dz)
    window = None
    if max_range is not None:
        window = _window(dist, radius, 0.0 if dz is None else dz, delta, big, min_range, max_range)
    full, rest = np.divmod(sweep / 2, math.pi)
    s1 = np.remainder(sigma0 + math.pi / 2, math.pi) - math.pi / 2
    lo, hi, near = _pieces(s1, s1 + rest)
    part = _piece_integrals(lo, hi, near, delta, big, law, window)
    if np.any(full > 0):
        n = dist.size
        lo_f = np.tile([0.0, _QUARTER], (n, 1))
        hi_f = np.tile([_QUARTER, math.pi / 2], (n, 1))
        near_f = np.tile([True, False], (n, 1))
        part = part + full * 2 * _piece_integrals(lo_f, hi_f, near_f, delta, big, law, window)
    value = 2 * radius * part
    centre = radius * sweep / np.hypot(radius, 0.0 if dz is None else dz) ** law
    if window is not None:
        centre = np.where(window[1] > window[0], centre, 0.0)
    return np.where(dist == 0, centre, value)


def arcs_exposure(centers, radii, start_angles, sweeps, sites, powers=1.0, laws=RADAR, per_site=False,
                  offsets=None, min_range=None, max_range=None):
    r"""Exact exposure of A circular arcs to N sites, vectorised over arcs × sites.

    Parameters
    ----------
    centers : array_like, shape (A, 2)
    radii, start_angles, sweeps : float or array_like, shape (A,)
        Radius (> 0), polar angle of each arc's first point about its centre, and the
        signed angle swept (> 0 counter-clockwise, a left turn; whole turns count).
    sites : array_like, shape (N, 2)
    powers : float or array_like, shape (N,)
    laws : int or array_like, shape (N,)
        4 (radar) or 2 (passive) per site.
    per_site : bool
        Return the (A, N) matrix instead of the per-arc totals (A,).

    Returns
    -------
    ndarray, shape (A,) or (A, N)
        :math:`\alpha_i \int_{arc} ds / |x - p_i|^{k_i}`; ``+inf`` for a site on an arc.
    """
    c = np.asarray(centers, float).reshape(-1, 2)
    n_arc = c.shape[0]
    radii, start, sweep = (np.broadcast_to(np.asarray(v, float), (n_arc,)) for v in (radii, start_angles, sweeps))
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(radii)) and np.all(radii > 0)
            and np.all(np.isfinite(start)) and np.all(np.isfinite(sweep))):
        raise InputError("arc: centers, start angles and sweeps must be finite and radii > 0")
    pts = np.asarray(sites, float).reshape(-1, 2)
    n = pts.shape[0]
    powers = np.broadcast_to(np.asarray(powers, float), (n,))
    laws = np.broadcast_to(np.asarray(laws, int), (n,))
    extra = {}
    for name, v in (("dz", offsets), ("min_range", min_range), ("max_range", max_range)):
        if v is not None:
            extra[name] = np.broadcast_to(np.asarray(v, float)[None, :], (n_arc, n))
    if "max_range" in extra and "min_range" not in extra:
        extra["min_range"] = np.zeros((n_arc, n))
    if "min_range" in extra and "max_range" not in extra:
        extra["max_range"] = np.full((n_arc, n), np.inf)
    rel = pts[None, :, :] - c[:, None, :]
    dist = np.hypot(rel[..., 0], rel[..., 1])
    # the integral does not depend on the direction of flight: start clockwise arcs at their end
    first = np.where(sweep < 0, start + sweep, start)[:, None]
    phase = (first - np.arctan2(rel[..., 1], rel[..., 0])) / 2
    rad = np.broadcast_to(radii[:, None], dist.shape)
    swp = np.broadcast_to(np.abs(sweep)[:, None], dist.shape)
    out = np.zeros(dist.shape)
    for law in (RADAR, PASSIVE):
        sel = np.broadcast_to(laws[None, :] == law, dist.shape)
        if np.any(sel):
            out[sel] = _one_law(dist[sel], phase[sel], rad[sel], swp[sel], law,
                                **{name: v[sel] for name, v in extra.items()})
    out *= powers[None, :]
    return out if per_site else out.sum(axis=1)


def arc_exposure(center, radius, start_angle, sweep, sites, powers=1.0, laws=RADAR, per_site=False):
    r"""Exact exposure of one circular arc (see :func:`arcs_exposure` and the module notes).

    Parameters
    ----------
    center : array_like, shape (2,)
    radius : float
        Arc radius (> 0).
    start_angle : float
        Polar angle of the arc's first point about ``center`` (radians).
    sweep : float
        Signed angle swept (radians; > 0 counter-clockwise, a left turn).
    sites, powers, laws, per_site
        As in :func:`arcs_exposure`.

    Returns
    -------
    float or ndarray, shape (N,)
    """
    out = arcs_exposure(np.reshape(np.asarray(center, float), (1, 2)), radius, start_angle, sweep,
                        sites, powers, laws, per_site=per_site)
    return out[0] if per_site else float(out[0])


def arc_points(center, radius, start_angle, sweep, n):
    """``n`` points evenly spaced along an arc, ends included, shape (n, 2)."""
    t = start_angle + sweep * np.linspace(0.0, 1.0, n)
    return np.asarray(center, float) + radius * np.column_stack([np.cos(t), np.sin(t)])
