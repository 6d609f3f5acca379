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
    terrain : Terrain or None
        The ground (:mod:`routeplan.core.terrain`): a site then counts only where its
        line of sight to the route clears it.
    altitude : float
        The route's altitude (with ``terrain``: site heights are ``altitude - offsets``).
    domain : (xmin, ymin, xmax, ymax) or None
        Where the route may fly (with ``terrain``: the viewsheds' extent; default the DEM's).
    """

    sites: np.ndarray
    powers: np.ndarray
    laws: np.ndarray
    offsets: np.ndarray | None = None
    min_range: np.ndarray | None = None
    max_range: np.ndarray | None = None
    terrain: object = None
    altitude: float = 0.0
    domain: tuple | None = None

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
    def _piecewise(self):
        """Sites costed piece by piece: a range limit, or the terrain's mask."""
        if self.terrain is not None:
            return np.ones(len(self), bool)
        return (self.min_range > 0) | np.isfinite(self.max_range)

    @cached_property
    def limited(self):
        """Indices of the sites costed piece by piece (a range limit or terrain masking)."""
        return np.flatnonzero(self._piecewise)

    @cached_property
    def unlimited(self):
        """Indices of the sites that count everywhere (closed form over whole segments)."""
        return np.flatnonzero(~self._piecewise)

    @property
    def masked(self):
        """True when the terrain masks the sites."""
        return self.terrain is not None

    def viewshed(self, j):
        """The :class:`~routeplan.core.terrain.Viewshed` of site ``j`` at the route's altitude."""
        x, y = self.sites[j]
        return self.terrain.viewshed((float(x), float(y), self.altitude - float(self.offsets[j])), self.altitude,
                                     self.domain)

    @cached_property
    def source_tree(self):
        """The :class:`~routeplan.core.farfield.SourceTree` of a plain field (built once)."""
        from .farfield import SourceTree

        return SourceTree(*self.triple)

    @cached_property
    def plain(self):
        """True when every site is in the route's plane and counts at any range (the seed's model)."""
        return not np.any(self.offsets) and self.limited.size == 0

    @property
    def triple(self):
        """``(sites, powers, laws)``: the plain kernels' arguments (heights and ranges dropped)."""
        return self.sites, self.powers, self.laws

    def take(self, idx):
        """The field of the sites ``idx`` only.

        Its arrays are subsets of this field's, which were validated when it was made,
        so they are not checked again (the refiner takes subsets at every stage: the
        checks were 0.2 ms a call at 100 threats)."""
        idx = np.asarray(idx, dtype=int)
        out = object.__new__(ThreatField)
        for name in ("sites", "powers", "laws", "offsets", "min_range", "max_range"):
            arr = getattr(self, name)[idx]
            arr.setflags(write=False)
            object.__setattr__(out, name, arr)
        for name in ("terrain", "altitude", "domain"):
            object.__setattr__(out, name, getattr(self, name))
        return out

    def shifted(self, origin):
        """The same field with the sites moved by ``-origin`` (a re-centred frame)."""
        if self.terrain is not None:
            raise InputError("a terrain-masked field cannot be moved: its viewsheds are in the scenario's frame")
        return ThreatField(self.sites - np.asarray(origin, float), self.powers, self.laws, self.offsets,
                           self.min_range, self.max_range)

    def without_terrain(self):
        """The same field with no terrain masking (its geometry: sites, heights, ranges)."""
        return ThreatField(self.sites, self.powers, self.laws, self.offsets, self.min_range, self.max_range)

    def scaled(self, weights):
        """The same field with powers multiplied by ``weights`` (N,)."""
        return ThreatField(self.sites, self.powers * np.asarray(weights, float), self.laws, self.offsets,
                           self.min_range, self.max_range, self.terrain, self.altitude, self.domain)

    # ------------------------------------------------------------------ segments
    def segment_exposure(self, a, b, per_site=False):
        """Exact exposure of segments ``a → b`` (E, 2): (E,) or, with ``per_site``, (E, N)."""
        a = _exp._as_points(a, "a")
        b = _exp._as_points(b, "b")
        if self.plain and not per_site and a.shape == b.shape:
            return _exp.segment_exposure_arrays(a, b, *self.triple)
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
        for e, j, pa, pb, _ in self._pieces(a, b, want_normals=False):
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
        for e, j, pa, pb, (s, normals) in self._pieces(a, b):
            val, g_lo, g_hi = _exp.pair_exposure_grad(pa, pb, self.sites[j], self.powers[j], self.laws[j],
                                                       self.offsets[j])
            np.add.at(value, e, val)
            v = b[e] - a[e]
            for end, g in ((0, g_lo), (1, g_hi)):
                g = g.copy()
                n = normals[:, end]
                nv = np.einsum("ij,ij->i", n, v)
                cut = nv != 0  # an end on a boundary curve of normal n moves along it
                if cut.any():
                    g[cut] -= n[cut] * (np.einsum("ij,ij->i", v[cut], g[cut]) / nv[cut])[:, None]
                frac = s[:, end][:, None]
                np.add.at(grad_a, e, (1.0 - frac) * g)
                np.add.at(grad_b, e, frac * g)
        return _exp._hits_have_no_gradient(value, grad_a, grad_b)

    def _pieces(self, a, b, want_normals=True):
        """Blocks of the pieces of every (segment, piecewise site) pair that count.

        Yields ``(e, j, pa, pb, (s, normals))``: segment and site indices of each piece,
        its ends (m, 2), their fractions along the segment (m, 2), and the normal (m, 2, 2)
        of the boundary curve each end lies on (a range circle: ``x' - p``; a shadow edge:
        estimated from the viewshed), zero at the segment's own ends.
        """
        lim = self.limited
        if lim.size == 0 or a.shape[0] == 0:
            return
        step = max(1, _BLOCK // lim.size)
        for start in range(0, a.shape[0], step):
            sl = slice(start, start + step)
            piece = _clip(a[sl], b[sl], self.sites[lim], self.offsets[lim], self.min_range[lim],
                          self.max_range[lim])
            if piece is None:
                continue
            e, jl, s, clipped = piece
            e = e + start
            j = lim[jl]
            v = b[e] - a[e]
            ends = [np.where(clipped[:, k:k + 1], a[e] + s[:, k:k + 1] * v, a[e] if k == 0 else b[e]) for k in (0, 1)]
            normals = np.stack([np.where(clipped[:, k:k + 1], ends[k] - self.sites[j], 0.0) for k in (0, 1)], axis=1)
            if self.terrain is not None:
                e, j, s, normals = self._masked(a, b, e, j, s, normals, want_normals)
                if e.size == 0:
                    continue
                v = b[e] - a[e]
                ends = [a[e] + s[:, k:k + 1] * v for k in (0, 1)]
                for k, exact in ((0, a), (1, b)):  # the segment's own ends exactly
                    own = s[:, k] == float(k)
                    ends[k][own] = exact[e[own]]
            yield e, j, ends[0], ends[1], (s, normals)

    def _masked(self, a, b, e, j, s, normals, with_normals=True):
        """The range pieces ``(e, j, s, normals)`` cut to where each site sees the route."""
        out = []
        for site in np.unique(j):
            sel = np.flatnonzero(j == site)
            view = self.viewshed(site)
            segs = np.unique(e[sel])
            ve, v0, v1 = view.pieces(a[segs], b[segs])
            if ve.size == 0:
                continue
            ve = segs[ve]
            # intersect each visible piece with the range pieces of its segment
            order = sel[np.argsort(e[sel], kind="stable")]
            first = np.searchsorted(e[order], ve, side="left")
            last = np.searchsorted(e[order], ve, side="right")
            for k in range(int((last - first).max(initial=0))):
                has = first + k < last
                r = order[np.minimum(first + k, len(order) - 1)][has]
                lo = np.maximum(v0[has], s[r, 0])
                hi = np.minimum(v1[has], s[r, 1])
                ok = hi > lo
                if not ok.any():
                    continue
                r, lo, hi = r[ok], lo[ok], hi[ok]
                vv = (b - a)[e[r]]
                pts = [a[e[r]] + lo[:, None] * vv, a[e[r]] + hi[:, None] * vv]
                nrm = normals[r].copy()
                for end, frac, src in ((0, lo, s[r, 0]), (1, hi, s[r, 1])):
                    mask_end = frac != src  # this end is a shadow edge, not the range piece's end
                    if mask_end.any() and with_normals:
                        nrm[mask_end, end] = view.edge_normal(pts[end][mask_end], vv[mask_end])
                out.append((e[r], np.full(r.size, site), np.column_stack([lo, hi]), nrm))
        if not out:
            return np.zeros(0, int), np.zeros(0, int), np.zeros((0, 2)), np.zeros((0, 2, 2))
        return tuple(np.concatenate(parts) for parts in zip(*out))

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
        flat = pts.reshape(-1, 2)
        for j in range(len(self)):
            g = self._site_density(j, pts)
            if self.terrain is not None:  # the site's term only where it sees the point
                view = self.viewshed(j)
                seen = view.lookup(flat)
                doubt = view.uncertain(flat)  # beside a shadow edge: the exact test
                if doubt.any():
                    seen[doubt] = self.terrain.sees(view.site, flat[doubt], self.altitude)
                g = np.where(seen.reshape(out.shape), g, 0.0)
            out += g
        return out

    def _site_density(self, j, pts):
        """Site ``j``'s exposure rate at points (..., 2), 3-D range, its range interval."""
        r2 = ((pts - self.sites[j]) ** 2).sum(axis=-1) + self.offsets[j] ** 2
        with np.errstate(divide="ignore", invalid="ignore"):
            g = self.powers[j] / r2 ** (int(self.laws[j]) // 2)
        lo, hi = self.min_range[j], self.max_range[j]
        if lo > 0 or np.isfinite(hi):
            g = np.where((r2 >= lo * lo) & (r2 <= hi * hi), g, 0.0)
        return g

    def route_exposure(self, waypoints, per_threat=False):
        """Exposure of a polyline (M, 2): the total, or (N,) per threat."""
        pts = _exp._route_points(waypoints)
        if self.plain:  # the points checked once: the kernels' own path, as segment_exposure takes it
            if per_threat:
                return _exp.route_exposure_per_site_arrays(pts[:-1], pts[1:], *self.triple)
            return float(_exp.segment_exposure_arrays(pts[:-1], pts[1:], *self.triple).sum())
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
        if self.terrain is not None:
            extra.append("terrain-masked")
        elif self.limited.size:
            extra.append(f"{self.limited.size} range-limited")
        return f"ThreatField({len(self)} sites{', ' + ', '.join(extra) if extra else ''})"


def _clip(a, b, sites, offsets, min_range, max_range):
    """The pieces of segments ``a → b`` (E, 2) inside each site's range annulus (3-D).

    Returns ``(e, j, s, clipped)`` (None when no piece): for each piece its segment and
    site indices, the fractions (m, 2) of the segment at its ends, and whether each end
    is on a range circle; a site of unlimited range gives the whole segment. Planar: :math:`t` along the line from the foot of the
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

    seen = (h * h < out2) & ok[:, None]  # an unlimited range (out2 = inf) keeps the whole segment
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
