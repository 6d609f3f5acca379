r"""A threat field: sites, powers and laws, with the route's height above each site and
the range interval in which each site counts.

The plain field (every site in the route's plane, unlimited range) is the seed's model
and goes straight to the kernels of :mod:`routeplan.core.exposure` and
:mod:`routeplan.core.arc_exposure`. The rest stays exact:

* **altitude** — a route at height :math:`\Delta_j` above site :math:`j` sees the 3-D
  range :math:`\sqrt{|x-p_j|^2+\Delta_j^2}`; in the distance-to-line form of the kernel
  only :math:`d \to \sqrt{d^2+\Delta_j^2}` changes, so the closed forms hold as they are
  (and the gradient's :math:`\partial I_k/\partial h = -k h I_{k+2}` too, with
  :math:`I_{k+2}` at the 3-D distance);
* **range limits** — a site counts only where its 3-D range lies in
  :math:`[r_{min}, r_{max}]`. On a segment that is at most two intervals of the line
  parameter, :math:`w_i \le |t| \le w_o` with :math:`w = \sqrt{r^2-\Delta^2-h^2}`; each
  clipped piece is costed by the closed form. The gradient is exact too: a piece's end
  on a range circle moves with the segment as the line's intersection with that circle,
  :math:`\partial x'/\partial a = (1-s)P`, :math:`\partial x'/\partial b = sP`,
  :math:`P = I - v q^T/(q\cdot v)` (:math:`q = x'-p`, :math:`v = b-a`, :math:`s` the
  fraction of the segment at :math:`x'`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import InputError
from . import exposure as _exp
from .arc_exposure import arcs_exposure
from .series import PASSIVE, RADAR

__all__ = ["ThreatField", "as_field"]

_BLOCK = 1 << 15  # segment-site pairs clipped at once


def _vector(v, n, name, default):
    arr = np.full(n, default, float) if v is None else np.array(np.broadcast_to(np.asarray(v, float), (n,)))
    if np.any(np.isnan(arr)):
        raise InputError(f"{name} must be numbers")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class ThreatField:
    """Point threats as arrays, with heights and range limits.

    Parameters
    ----------
    sites : array_like, shape (N, 2)
        Site positions in the route's horizontal plane.
    powers : array_like, shape (N,)
        Weights :math:`\\alpha_j \\ge 0` of the exposure integrals.
    laws : array_like, shape (N,)
        Range exponent per site: 4 (radar) or 2 (passive).
    offsets : array_like, shape (N,), optional
        Height of the route above each site (route altitude less site elevation); 0.
    min_range, max_range : array_like, shape (N,), optional
        3-D ranges between which each site counts (0 and ``inf``).
    """

    sites: np.ndarray
    powers: np.ndarray
    laws: np.ndarray
    offsets: np.ndarray | None = None
    min_range: np.ndarray | None = None
    max_range: np.ndarray | None = None

    def __post_init__(self):
        sites = np.array(self.sites, dtype=float).reshape(-1, 2)
        n = sites.shape[0]
        sites, powers, laws = _exp._as_site_params(sites, self.powers, self.laws) if n else (
            sites, np.zeros(0), np.zeros(0, int))
        sites, powers, laws = np.array(sites), np.array(powers), np.array(laws)
        offsets = _vector(self.offsets, n, "offsets", 0.0)
        lo = _vector(self.min_range, n, "min_range", 0.0)
        hi = _vector(self.max_range, n, "max_range", np.inf)
        if not np.all(np.isfinite(offsets)):
            raise InputError("offsets must be finite")
        if np.any(lo < 0) or not np.all(np.isfinite(lo)) or np.any(hi <= lo):
            raise InputError("range limits need 0 <= min_range < max_range (min_range finite)")
        for name, arr in (("sites", sites), ("powers", powers), ("laws", laws)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "offsets", offsets)
        object.__setattr__(self, "min_range", lo)
        object.__setattr__(self, "max_range", hi)

    # ------------------------------------------------------------------ structure
    def __len__(self):
        return self.sites.shape[0]

    @cached_property
    def limited(self):
        """Indices of the sites with a range limit."""
        return np.flatnonzero((self.min_range > 0) | np.isfinite(self.max_range))

    @cached_property
    def unlimited(self):
        """Indices of the sites that count at any range."""
        return np.flatnonzero(~((self.min_range > 0) | np.isfinite(self.max_range)))

    @property
    def plain(self):
        """True when every site is in the route's plane and counts at any range (the seed's model)."""
        return not np.any(self.offsets) and self.limited.size == 0

    @property
    def triple(self):
        """``(sites, powers, laws)``: the plain kernels' arguments (heights and ranges dropped)."""
        return self.sites, self.powers, self.laws

    def take(self, idx):
        """The field of the sites ``idx`` only."""
        idx = np.asarray(idx, dtype=int)
        return ThreatField(self.sites[idx], self.powers[idx], self.laws[idx], self.offsets[idx],
                           self.min_range[idx], self.max_range[idx])

    def shifted(self, origin):
        """The same field with the sites moved by ``-origin`` (a re-centred frame)."""
        return ThreatField(self.sites - np.asarray(origin, float), self.powers, self.laws, self.offsets,
                           self.min_range, self.max_range)

    def scaled(self, weights):
        """The same field with powers multiplied by ``weights`` (N,)."""
        return ThreatField(self.sites, self.powers * np.asarray(weights, float), self.laws, self.offsets,
                           self.min_range, self.max_range)

    # ------------------------------------------------------------------ segments
    def segment_exposure(self, a, b, per_site=False):
        """Exact exposure of segments ``a → b`` (E, 2): (E,) or, with ``per_site``, (E, N)."""
        a = _exp._as_points(a, "a")
        b = _exp._as_points(b, "b")
        if self.plain:
            return _exp.segment_exposure(a, b, *self.triple, per_site=per_site)
        out = np.zeros((a.shape[0], len(self))) if per_site else np.zeros(a.shape[0])
        free = self.unlimited
        if free.size:
            vals = _exp.segment_exposure(a, b, self.sites[free], self.powers[free], self.laws[free],
                                         per_site=per_site, offsets=self.offsets[free])
            if per_site:
                out[:, free] = vals
            else:
                out += vals
        for e, j, pa, pb, _ in self._pieces(a, b):
            vals = _exp.pair_exposure(pa, pb, self.sites[j], self.powers[j], self.laws[j], self.offsets[j])
            if per_site:
                np.add.at(out, (e, j), vals)
            else:
                np.add.at(out, e, vals)
        return out

    def segment_exposure_grad(self, a, b):
        """Exposure (E,) of each segment and its gradients (E, 2) at ``a`` and ``b`` (finite
        float arrays, as :func:`routeplan.core.exposure.segment_exposure_grad_arrays`)."""
        free = self.unlimited
        if self.plain:
            return _exp.segment_exposure_grad_arrays(a, b, *self.triple)
        if free.size == len(self):
            return _exp.segment_exposure_grad_arrays(a, b, *self.triple, self.offsets)
        value, grad_a, grad_b = np.zeros(a.shape[0]), np.zeros(a.shape), np.zeros(a.shape)
        if free.size:
            value, grad_a, grad_b = _exp.segment_exposure_grad_arrays(
                a, b, self.sites[free], self.powers[free], self.laws[free], self.offsets[free])
        for e, j, pa, pb, (s, clipped) in self._pieces(a, b):
            val, g_lo, g_hi = _exp.pair_exposure_grad(pa, pb, self.sites[j], self.powers[j], self.laws[j],
                                                       self.offsets[j])
            np.add.at(value, e, val)
            v = b[e] - a[e]
            for end, g, x in ((0, g_lo, pa), (1, g_hi, pb)):
                g = g.copy()
                cut = clipped[:, end]
                if cut.any():
                    q = x[cut] - self.sites[j[cut]]
                    g[cut] -= q * (np.einsum("ij,ij->i", v[cut], g[cut]) / np.einsum("ij,ij->i", q, v[cut]))[:, None]
                frac = s[:, end][:, None]
                np.add.at(grad_a, e, (1.0 - frac) * g)
                np.add.at(grad_b, e, frac * g)
        return _exp._hits_have_no_gradient(value, grad_a, grad_b)

    def _pieces(self, a, b):
        """Blocks of the clipped pieces of every (segment, range-limited site) pair.

        Yields ``(e, j, pa, pb, (s, clipped))``: segment and site indices of each piece,
        its ends (m, 2), their fractions along the segment (m, 2) and whether each end
        lies on a range circle (m, 2) rather than at the segment's end.
        """
        lim = self.limited
        if lim.size == 0 or a.shape[0] == 0:
            return
        step = max(1, _BLOCK // lim.size)
        for start in range(0, a.shape[0], step):
            piece = _clip(a[start:start + step], b[start:start + step], self.sites[lim], self.offsets[lim],
                          self.min_range[lim], self.max_range[lim])
            if piece is None:
                continue
            e, jl, s, clipped = piece
            e = e + start
            v = b[e] - a[e]
            pa = np.where(clipped[:, :1], a[e] + s[:, :1] * v, a[e])
            pb = np.where(clipped[:, 1:], a[e] + s[:, 1:] * v, b[e])
            yield e, lim[jl], pa, pb, (s, clipped)

    # ------------------------------------------------------------------ arcs, points
    def arcs_exposure(self, centers, radii, start_angles, sweeps, per_site=False):
        """Exact exposure of circular arcs (see :func:`routeplan.core.arc_exposure.arcs_exposure`)."""
        if self.plain:
            return arcs_exposure(centers, radii, start_angles, sweeps, *self.triple, per_site=per_site)
        return arcs_exposure(centers, radii, start_angles, sweeps, *self.triple, per_site=per_site,
                             offsets=self.offsets, min_range=self.min_range, max_range=self.max_range)

    def density(self, points):
        r"""Exposure rate :math:`\sum_j \alpha_j r_j^{-k_j}` at points (..., 2), 3-D ranges,
        zero outside each site's range interval; ``inf`` on a site in the route's plane."""
        pts = np.asarray(points, dtype=float)
        out = np.zeros(pts.shape[:-1])
        for p, w, k, dz, lo, hi in zip(self.sites, self.powers, self.laws, self.offsets, self.min_range,
                                       self.max_range):
            r2 = ((pts - p) ** 2).sum(axis=-1) + dz * dz
            with np.errstate(divide="ignore", invalid="ignore"):
                g = w / r2 ** (k // 2)
            if lo > 0 or np.isfinite(hi):
                g = np.where((r2 >= lo * lo) & (r2 <= hi * hi), g, 0.0)
            out += g
        return out

    def route_exposure(self, waypoints, per_threat=False):
        """Exposure of a polyline (M, 2): the total, or (N,) per threat."""
        pts = _exp._route_points(waypoints)
        mat = self.segment_exposure(pts[:-1], pts[1:], per_site=per_threat)
        return mat.sum(axis=0) if per_threat else float(mat.sum())

    def route_exposure_and_grad(self, waypoints):
        """Exposure of a polyline (M, 2) and its gradient (M, 2)."""
        pts = _exp._route_points(waypoints)
        return _exp.assemble_route_grad(pts, *self.segment_exposure_grad(pts[:-1], pts[1:]))

    def __repr__(self):
        extra = []
        if np.any(self.offsets):
            extra.append("heights")
        if self.limited.size:
            extra.append(f"{self.limited.size} range-limited")
        return f"ThreatField({len(self)} sites{', ' + ', '.join(extra) if extra else ''})"


def _clip(a, b, sites, offsets, min_range, max_range):
    """The pieces of segments ``a → b`` (E, 2) inside each site's range annulus (3-D).

    Returns ``(e, j, s, clipped)`` (None when no piece): for each piece its segment and
    site indices, the fractions (m, 2) of the segment at its ends, and whether each end
    is on a range circle. Planar: :math:`t` along the line from the foot of the
    perpendicular, :math:`h` the distance to it; the annulus meets the line where
    :math:`r_{in}^2 \\le t^2 + h^2 \\le r_{out}^2` with :math:`r^2 = R^2 - \\Delta^2`.
    """
    v = b - a
    seg_len = np.hypot(v[:, 0], v[:, 1])
    ok = seg_len > 0
    safe = np.where(ok, seg_len, 1.0)
    ux, uy = (v[:, 0] / safe)[:, None], (v[:, 1] / safe)[:, None]
    wx = a[:, 0][:, None] - sites[None, :, 0]
    wy = a[:, 1][:, None] - sites[None, :, 1]
    t1 = wx * ux + wy * uy
    h = np.abs(wx * uy - wy * ux)
    t2 = t1 + seg_len[:, None]
    dz2 = offsets * offsets
    out2 = (max_range * max_range - dz2)[None, :]
    in2 = (min_range * min_range - dz2)[None, :]

    def half_chord(r2):
        with np.errstate(invalid="ignore"):
            r = np.sqrt(np.maximum(r2, 0.0))
            return np.sqrt(np.maximum((r - h) * (r + h), 0.0))

    seen = (h * h < out2) & ok[:, None]
    wo = np.where(np.isfinite(out2), half_chord(out2), np.inf)
    hole = seen & (h * h < in2)
    wi = np.where(hole, half_chord(in2), 0.0)
    pieces = []
    for lo_edge, hi_edge, sel in ((-wo, np.where(hole, -wi, wo), seen), (wi, wo, hole)):
        lo = np.maximum(t1, lo_edge)
        hi = np.minimum(t2, hi_edge)
        e, j = np.nonzero(sel & (hi > lo))
        if e.size:
            L = seg_len[e]
            clipped = np.column_stack([lo_edge[e, j] > t1[e, j], hi_edge[e, j] < t2[e, j]])
            s = np.column_stack([(lo[e, j] - t1[e, j]) / L, (hi[e, j] - t1[e, j]) / L])
            s[~clipped[:, 0], 0] = 0.0
            s[~clipped[:, 1], 1] = 1.0
            pieces.append((e, j, s, clipped))
    if not pieces:
        return None
    return tuple(np.concatenate(parts) for parts in zip(*pieces))


def as_field(threats):
    """A :class:`ThreatField` from a Scenario (its ``field``), a field, a sequence of
    threats or ``(sites, powers, laws)``."""
    if isinstance(threats, ThreatField):
        return threats
    fld = getattr(threats, "field", None)
    if isinstance(fld, ThreatField):
        return fld
    return ThreatField(*_exp.threat_arrays(threats))


assert RADAR == 4 and PASSIVE == 2
