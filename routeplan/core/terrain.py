"""Terrain masking: where a threat's line of sight to the route clears the ground.

The ground is the bilinear interpolant of a digital elevation model (DEM) on a regular
grid of the planner's plane (a geographic DEM is resampled onto it once, through the
scenario's :class:`~routeplan.core.geo.LocalFrame`). A site at height :math:`z_s` sees a
route point at altitude :math:`H` when the straight line between them stays above the
ground, checked every half grid step along it (the Earth's curvature is neglected:
about 8 m at 10 km). Outside the DEM the ground never blocks.

For the exposure kernels each site gets a **viewshed**, its visibility raster at the
route's altitude; a segment is sampled on it, and every change of visibility found is
then located on the exact line-of-sight test by bisection, to :attr:`Terrain.resolution`.
The segment's visible pieces are costed by the closed form (:mod:`routeplan.core.field`).
A shadow narrower than the viewshed step can be missed; the step is recorded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..errors import InputError

__all__ = ["Terrain", "Viewshed"]


def _bilinear(xs, ys, z, px, py):
    """Bilinear interpolation of ``z`` (ny, nx) on the grid ``xs`` × ``ys`` at points; NaN outside."""
    fx = (px - xs[0]) / (xs[1] - xs[0])
    fy = (py - ys[0]) / (ys[1] - ys[0])
    inside = (fx >= 0) & (fx <= len(xs) - 1) & (fy >= 0) & (fy <= len(ys) - 1)
    ix = np.clip(np.floor(fx).astype(int), 0, len(xs) - 2)
    iy = np.clip(np.floor(fy).astype(int), 0, len(ys) - 2)
    tx, ty = np.clip(fx - ix, 0.0, 1.0), np.clip(fy - iy, 0.0, 1.0)
    z00, z10 = z[iy, ix], z[iy, ix + 1]
    z01, z11 = z[iy + 1, ix], z[iy + 1, ix + 1]
    out = (z00 * (1 - tx) + z10 * tx) * (1 - ty) + (z01 * (1 - tx) + z11 * tx) * ty
    return np.where(inside, out, np.nan)


@dataclass(frozen=True, eq=False)
class Terrain:
    """Ground heights on a regular grid of the plane (scenario length units).

    Parameters
    ----------
    x, y : array_like, shape (nx,), (ny,)
        Increasing, evenly spaced grid coordinates.
    z : array_like, shape (ny, nx)
        Ground height at each node (NaN: no data, never blocks).
    source : str or None
        Where it was read from.
    resolution : float or None
        Accuracy to which visibility boundaries are located (default: 1e-7 grid steps).
    """

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    source: str | None = None
    resolution: float | None = None
    _viewsheds: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        x, y, z = (np.array(v, dtype=float) for v in (self.x, self.y, self.z))
        if x.ndim != 1 or y.ndim != 1 or len(x) < 2 or len(y) < 2 or z.shape != (len(y), len(x)):
            raise InputError(f"terrain needs x (nx,), y (ny,) and z (ny, nx), got {x.shape}, {y.shape}, {z.shape}")
        for name, v in (("x", x), ("y", y)):
            d = np.diff(v)
            if not (np.all(np.isfinite(v)) and np.all(d > 0) and np.allclose(d, d[0], rtol=1e-6)):
                raise InputError(f"terrain {name} must be increasing and evenly spaced")
        for name, v in (("x", x), ("y", y), ("z", z)):
            v.setflags(write=False)
            object.__setattr__(self, name, v)
        if self.resolution is None:
            object.__setattr__(self, "resolution", 1e-7 * self.spacing)

    @property
    def spacing(self):
        """The finer grid step."""
        return float(min(self.x[1] - self.x[0], self.y[1] - self.y[0]))

    @property
    def extent(self):
        """``(xmin, ymin, xmax, ymax)``."""
        return float(self.x[0]), float(self.y[0]), float(self.x[-1]), float(self.y[-1])

    def height(self, points):
        """Ground height at points (..., 2); NaN outside the grid or where there is no data."""
        pts = np.asarray(points, float)
        return _bilinear(self.x, self.y, self.z, pts[..., 0], pts[..., 1])

    @cached_property
    def highest(self):
        """The highest ground."""
        return float(np.nanmax(self.z))

    def sees(self, site, points, altitude, chunk=2048):
        """Does ``site`` (x, y, z) see each point (M, 2) at ``altitude``? bool (M,).

        Exact for the bilinear ground: along the line of sight the ground is linear on
        every cell edge and quadratic inside a cell, so the line is cut at every grid line
        it crosses and, in each cell, the largest height of the ground above the line is
        that of the quadratic through the cell's two crossings and its midpoint (at its
        vertex if that falls inside). The line must pass strictly above the ground; cells
        with no data never block.
        """
        return self.clearance(site, points, altitude, chunk) > 0

    def clearance(self, site, points, altitude, chunk=2048):
        """How far the line of sight from ``site`` to each point (M, 2) passes above the
        ground: the least height of the line above the bilinear ground (negative where the
        ground blocks), capped at ``altitude`` minus the lowest ground. Continuous in the
        point, so shadow edges are its zeros (:meth:`sees` is ``clearance > 0``)."""
        pts = np.asarray(points, float).reshape(-1, 2)
        sx, sy, sz = (float(v) for v in site)
        cap = float(altitude) - float(np.nanmin(self.z)) + 1.0
        out = np.full(len(pts), cap)
        if sz >= self.highest and altitude >= self.highest:
            return out
        for lo in range(0, len(pts), chunk):
            out[lo:lo + chunk] = np.minimum(-self._top_block(sx, sy, sz, pts[lo:lo + chunk], float(altitude)), cap)
        return out

    def _top_block(self, sx, sy, sz, p, altitude):
        dx, dy = p[:, 0] - sx, p[:, 1] - sy
        xs, ys = self.x, self.y
        cuts = [np.zeros((len(p), 1)), np.ones((len(p), 1))]
        for d, grid, s0 in ((dx, xs, sx), (dy, ys, sy)):
            # parameters t in (0, 1) where the ray crosses the grid lines of this axis
            step = grid[1] - grid[0]
            a, b = np.full(len(p), (s0 - grid[0]) / step), (s0 + d - grid[0]) / step
            lo_i = np.clip(np.ceil(np.minimum(a, b)), 0, len(grid) - 1)
            hi_i = np.clip(np.floor(np.maximum(a, b)), 0, len(grid) - 1)
            count = np.maximum(hi_i - lo_i + 1, 0).astype(int)
            width = int(count.max(initial=0))
            if width == 0:
                continue
            idx = lo_i[:, None] + np.arange(width)[None, :]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (idx - a[:, None]) / (b - a)[:, None]
            t = np.where((np.arange(width)[None, :] < count[:, None]) & np.isfinite(t), t, 1.0)
            cuts.append(np.clip(t, 0.0, 1.0))
        t = np.sort(np.concatenate(cuts, axis=1), axis=1)
        mid = 0.5 * (t[:, 1:] + t[:, :-1])

        def above(tt):  # ground height above the line of sight at parameters tt
            g = _bilinear(xs, ys, self.z, sx + tt * dx[:, None], sy + tt * dy[:, None])
            return g - (sz + tt * (altitude - sz))

        f0, f1, fm = above(t[:, :-1]), above(t[:, 1:]), above(mid)
        c = 2.0 * (f0 + f1 - 2.0 * fm)  # the quadratic f0 + b τ + c τ² on each cell piece
        bq = f1 - f0 - c
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = -bq / (2.0 * c)
            vertex = np.where((c < 0) & (tau > 0) & (tau < 1), f0 - bq * bq / (4.0 * c), -np.inf)
        # an end on the ground (a site with no mast) does not block; an end below it does
        f0 = np.where((t[:, :-1] <= 0) & (f0 <= 0), -np.inf, f0)
        f1 = np.where((t[:, 1:] >= 1) & (f1 <= 0), -np.inf, f1)
        top = np.fmax(np.fmax(f0, f1), np.fmax(fm, vertex))
        top = np.where((t[:, 1:] > t[:, :-1]) & ~np.isnan(top), top, -np.inf)
        return top.max(axis=1)

    def viewshed(self, site, altitude, domain=None, step=None):
        """The :class:`Viewshed` of ``site`` at ``altitude`` over ``domain`` (xmin, ymin,
        xmax, ymax; default the DEM's extent), cached. Its step is twice the DEM's, or
        1/400 of the domain's larger side if that is coarser."""
        domain = self.extent if domain is None else tuple(float(v) for v in domain)
        if step is None:
            step = max(2.0 * self.spacing, max(domain[2] - domain[0], domain[3] - domain[1]) / 400.0)
        key = (tuple(float(v) for v in site), float(altitude), domain, float(step))
        if key not in self._viewsheds:
            xmin, ymin, xmax, ymax = domain
            xs = np.arange(xmin, xmax + 0.5 * step, step)
            ys = np.arange(ymin, ymax + 0.5 * step, step)
            gx, gy = np.meshgrid(xs, ys)
            seen = self._horizon_view(site, altitude, gx, gy, step)
            self._viewsheds[key] = Viewshed(xs, ys, seen, site, float(altitude), self)
        return self._viewsheds[key]

    def _horizon_view(self, site, altitude, gx, gy, step):
        """Visibility of the raster nodes by radial horizons (the raster only guides the
        exact test). Along a ray from the site the ground's elevation angle seen from the
        site, max over d' < d of (z(d') − z_s) / d', is a running maximum; a node at
        distance D is visible when (H − z_s) / D exceeds it. Rays are 1/4 raster step
        apart at the far edge, samples half a DEM step apart."""
        sx, sy, sz = (float(v) for v in site)
        dist = np.hypot(gx - sx, gy - sy)
        far = float(dist.max())
        delta = 0.5 * self.spacing
        n_ray = int(min(20000, max(64, np.ceil(2 * np.pi * far / (0.25 * step)))))
        n_k = int(np.ceil(far / delta)) + 2
        theta = 2 * np.pi * np.arange(n_ray) / n_ray
        d = delta * np.arange(1, n_k)
        horizon = np.empty((n_ray, n_k))
        horizon[:, 0] = -np.inf
        for lo in range(0, n_ray, 256):  # blocks of rays bound the memory
            th = theta[lo:lo + 256, None]
            z = _bilinear(self.x, self.y, self.z, sx + d[None, :] * np.cos(th), sy + d[None, :] * np.sin(th))
            slope = np.where(np.isnan(z), -np.inf, (z - sz) / d[None, :])
            horizon[lo:lo + 256, 1:] = np.maximum.accumulate(slope, axis=1)
        ray = np.rint(np.arctan2(gy - sy, gx - sx) % (2 * np.pi) / (2 * np.pi) * n_ray).astype(int) % n_ray
        k = np.clip(np.ceil(dist / delta).astype(int) - 1, 0, n_k - 1)  # samples strictly nearer than D
        with np.errstate(divide="ignore"):
            need = np.where(dist > 0, (altitude - sz) / dist, np.inf)
        return need > horizon[ray, k]

    def to_dict(self):
        """JSON form: source, grid, spacing and boundary resolution."""
        return {"source": self.source, "extent": list(self.extent), "shape": list(self.z.shape),
                "spacing": self.spacing, "resolution": self.resolution}

    # ------------------------------------------------------------------ readers
    @classmethod
    def from_geographic(cls, lon, lat, heights_m, frame, source=None, resolution=None):
        """A DEM on a longitude/latitude grid (degrees; heights in metres), resampled onto
        the local plane of ``frame`` at its finer step."""
        lon, lat = np.asarray(lon, float), np.asarray(lat, float)
        z = np.asarray(heights_m, float)
        if lat[0] > lat[-1]:  # north-up rasters: make latitude increase
            lat, z = lat[::-1], z[::-1]
        corners_lat = np.array([lat[0], lat[0], lat[-1], lat[-1], lat[len(lat) // 2]])
        corners_lon = np.array([lon[0], lon[-1], lon[0], lon[-1], lon[len(lon) // 2]])
        cx, cy = frame.to_local(corners_lat, corners_lon)
        # the plane step of one DEM cell (the finer of its two sides)
        x0, y0 = frame.to_local(lat[len(lat) // 2], lon[len(lon) // 2])
        x1, _ = frame.to_local(lat[len(lat) // 2], lon[len(lon) // 2] + (lon[1] - lon[0]))
        _, y1 = frame.to_local(lat[len(lat) // 2] + (lat[1] - lat[0]), lon[len(lon) // 2])
        step = float(min(abs(x1 - x0), abs(y1 - y0)))
        xs = np.arange(float(np.min(cx)), float(np.max(cx)) + 0.5 * step, step)
        ys = np.arange(float(np.min(cy)), float(np.max(cy)) + 0.5 * step, step)
        gx, gy = np.meshgrid(xs, ys)
        glat, glon = frame.to_geo(gx, gy)
        zz = _bilinear(lon, lat, z, glon, glat) / frame.scale
        return cls(xs, ys, zz, source, resolution)

    @classmethod
    def from_npz(cls, path, frame, resolution=None):
        """matplotlib's sample-DEM format: ``elevation`` (rows north to south), ``xmin``,
        ``xmax`` (longitudes), ``ymin``, ``ymax`` (latitudes of the first and last rows),
        heights in metres."""
        with np.load(path) as d:
            z = d["elevation"].astype(float)
            lon = np.linspace(float(d["xmin"]), float(d["xmax"]), z.shape[1])
            lat = np.linspace(float(d["ymin"]), float(d["ymax"]), z.shape[0])
        return cls.from_geographic(lon, lat, z, frame, str(path), resolution)

    @classmethod
    def from_geotiff(cls, path, frame, resolution=None):
        """A GeoTIFF DEM in geographic coordinates (EPSG:4326, heights in metres); needs the
        ``[terrain]`` extra (rasterio)."""
        try:
            import rasterio
        except ImportError:  # pragma: no cover - the extra is absent
            raise InputError("reading a GeoTIFF DEM needs the [terrain] extra: pip install 'routeplan[terrain]'") \
                from None
        with rasterio.open(path) as ds:
            if ds.crs is not None and not ds.crs.is_geographic:
                raise InputError(f"{path}: the DEM must be in geographic coordinates (got {ds.crs})")
            z = ds.read(1).astype(float)
            if ds.nodata is not None:
                z[z == ds.nodata] = np.nan
            t = ds.transform
            lon = t.c + t.a * (np.arange(ds.width) + 0.5)
            lat = t.f + t.e * (np.arange(ds.height) + 0.5)
        return cls.from_geographic(lon, lat, z, frame, str(path), resolution)


@dataclass(frozen=True, eq=False)
class Viewshed:
    """Visibility of one site at one altitude on a raster, and the exact boundaries."""

    xs: np.ndarray
    ys: np.ndarray
    seen: np.ndarray
    site: tuple
    altitude: float
    terrain: Terrain

    @property
    def step(self):
        return float(self.xs[1] - self.xs[0])

    def lookup(self, points):
        """Raster visibility at points (..., 2) (nearest cell; outside: visible)."""
        pts = np.asarray(points, float)
        ix = np.rint((pts[..., 0] - self.xs[0]) / self.step).astype(int)
        iy = np.rint((pts[..., 1] - self.ys[0]) / self.step).astype(int)
        inside = (ix >= 0) & (ix < len(self.xs)) & (iy >= 0) & (iy < len(self.ys))
        out = np.ones(pts.shape[:-1], bool)
        out[inside] = self.seen[iy[inside], ix[inside]]
        return out

    @cached_property
    def _mixed(self):
        """Raster cells (ny-1, nx-1) whose four corners disagree: a shadow edge may cross them."""
        s = self.seen
        c = s[:-1, :-1]
        return (c != s[1:, :-1]) | (c != s[:-1, 1:]) | (c != s[1:, 1:])

    def uncertain(self, points):
        """Points (M, 2) the raster cannot decide: in or beside a cell a shadow edge crosses."""
        pts = np.asarray(points, float).reshape(-1, 2)
        fx = (pts[:, 0] - self.xs[0]) / self.step
        fy = (pts[:, 1] - self.ys[0]) / self.step
        ix, iy = np.floor(fx).astype(int), np.floor(fy).astype(int)
        mixed = self._mixed
        ny, nx = mixed.shape
        out = ~((ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny))  # off the raster: in doubt
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                jx, jy = ix + dx, iy + dy
                ok = (jx >= 0) & (jx < nx) & (jy >= 0) & (jy < ny)
                out[ok] |= mixed[jy[ok], jx[ok]]
        return out

    @cached_property
    def _normal_field(self):
        smooth = self.seen.astype(float)
        for _ in range(2):  # a light blur so the gradient points across shadow edges
            smooth = 0.25 * (np.roll(smooth, 1, 0) + np.roll(smooth, -1, 0) + np.roll(smooth, 1, 1)
                             + np.roll(smooth, -1, 1))
        gy, gx = np.gradient(smooth, self.step)
        return gx, gy

    def edge_normal(self, points, along=None):
        """Normal (M, 2) of the shadow edge at points on it (zero where unknown).

        With ``along`` (M, 2), the directions of the segments the points were found on,
        the edge is located again by the exact test on two parallel lines 1/100 of a DEM
        step to either side, to 1e-6 of a step: the normal of the chord between the two
        is the edge's normal to about 1e-4. Where either line finds no change within four
        viewshed steps, the blurred raster's gradient is used.
        """
        if along is not None:
            return self._cached_normal(np.asarray(points, float).reshape(-1, 2), np.asarray(along, float))
        return self._raster_normal(points)

    @cached_property
    def _normals(self):
        return {}

    def _cached_normal(self, pts, along):
        """:meth:`_exact_normal`, reused for a point within 1e-3 DEM steps of one already
        done on a line within 1e-4 rad of its direction (the refiner's finite-difference
        Hessians move boundaries by far less; the normal of a smooth edge does not change)."""
        q = 1e-3 * self.terrain.spacing
        keys = [(int(round(x / q)), int(round(y / q)), int(round(math.atan2(v, u) * 1e4)))
                for (x, y), (u, v) in zip(pts, along)]
        cache = self._normals
        todo = [i for i, k in enumerate(keys) if k not in cache]
        if todo:
            if len(cache) > 200000:
                cache.clear()
            found = self._exact_normal(pts[todo], along[todo])
            for i, n in zip(todo, found):
                cache[keys[i]] = n
        return np.array([cache[k] for k in keys]).reshape(-1, 2)

    def _exact_normal(self, pts, along):
        u = along / np.maximum(np.hypot(along[:, 0], along[:, 1]), 1e-300)[:, None]
        perp = np.column_stack([-u[:, 1], u[:, 0]])
        eps, reach = 1e-2 * self.terrain.spacing, 4.0 * self.step
        found, ok = [], np.ones(len(pts), bool)
        for side in (-1.0, 1.0):
            base = pts + side * eps * perp
            v_lo = self.terrain.sees(self.site, base - reach * u, self.altitude)
            v_hi = self.terrain.sees(self.site, base + reach * u, self.altitude)
            ok &= v_lo != v_hi
            tau = self._edge_root(base, u, np.full(len(pts), -reach), np.full(len(pts), reach),
                                  1e-6 * self.terrain.spacing)
            found.append(base + tau[:, None] * u)
        tangent = found[1] - found[0]
        normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
        normal /= np.maximum(np.hypot(normal[:, 0], normal[:, 1]), 1e-300)[:, None]
        if not ok.all():
            normal[~ok] = self._raster_normal(pts[~ok])
        return normal

    def _raster_normal(self, points):
        """Estimated normal (M, 2) of the shadow edge from the blurred raster."""
        gx, gy = self._normal_field
        pts = np.asarray(points, float).reshape(-1, 2)
        n = np.column_stack([_bilinear(self.xs, self.ys, gx, pts[:, 0], pts[:, 1]),
                             _bilinear(self.xs, self.ys, gy, pts[:, 0], pts[:, 1])])
        return np.nan_to_num(n)

    def pieces(self, a, b):
        """Visible pieces of segments ``a → b`` (E, 2).

        Each segment is sampled every half raster step on the viewshed; its ends, and
        both samples around every change the raster shows, are decided by the exact test
        where the raster is in doubt (within a cell of a shadow edge) and by the raster
        elsewhere; between consecutive decided points that differ, the boundary is found
        by bisection on the exact test (all at once) to :attr:`Terrain.resolution`.

        Returns
        -------
        e, s0, s1 : ndarray
            Segment index and fractions of each visible piece.
        """
        a, b = np.asarray(a, float).reshape(-1, 2), np.asarray(b, float).reshape(-1, 2)
        v = b - a
        length = np.hypot(v[:, 0], v[:, 1])
        n = np.where(length > 0, np.maximum(2, np.ceil(2.0 * length / self.step).astype(int) + 1), 0)
        if n.sum() == 0:
            return np.zeros(0, int), np.zeros(0), np.zeros(0)
        seg = np.repeat(np.arange(len(a)), n)
        first = np.concatenate([[0], np.cumsum(n)[:-1]])[n > 0]
        last = first + n[n > 0] - 1
        local = np.arange(len(seg)) - np.repeat(np.concatenate([[0], np.cumsum(n)[:-1]]), n)
        s = local / np.maximum(np.repeat(n, n) - 1, 1)
        pts = a[seg] + s[:, None] * v[seg]
        vis = self.lookup(pts)
        change = np.flatnonzero((seg[1:] == seg[:-1]) & (vis[1:] != vis[:-1]))
        known = np.unique(np.concatenate([first, last, change, change + 1]))
        # the exact test where the raster is in doubt (beside a shadow edge); elsewhere the raster
        exact = vis[known].copy()
        doubt = self.uncertain(pts[known])
        if doubt.any():
            exact[doubt] = self.terrain.sees(self.site, pts[known][doubt], self.altitude)
        pair = np.flatnonzero((seg[known[1:]] == seg[known[:-1]]) & (exact[1:] != exact[:-1]))
        lo, hi = s[known[pair]], s[known[pair + 1]]
        bseg = seg[known[pair]]
        bound = self._bisect(a[bseg], v[bseg], lo, hi, exact[pair], length[bseg])
        # states: each segment starts with its exact start, toggles at each boundary
        start_vis = dict(zip(seg[known][np.isin(known, first)].tolist(), exact[np.isin(known, first)].tolist()))
        by_seg = {}
        for k, sb in zip(bseg.tolist(), bound.tolist()):
            by_seg.setdefault(k, []).append(sb)
        out_e, out_0, out_1 = [], [], []
        for k, vis0 in start_vis.items():
            marks = [0.0] + sorted(by_seg.get(k, [])) + [1.0]
            state = vis0
            for m0, m1 in zip(marks[:-1], marks[1:]):
                if state and m1 > m0:
                    out_e.append(k)
                    out_0.append(m0)
                    out_1.append(m1)
                state = not state
        return np.array(out_e, int), np.array(out_0, float), np.array(out_1, float)

    def _bisect(self, a, v, lo, hi, v0, length):
        """Fractions where visibility changes between ``lo`` (visibility ``v0``) and ``hi``."""
        tol = self.terrain.resolution / np.maximum(length, 1e-300)
        return self._edge_root(a, v, lo, hi, tol)

    def _edge_root(self, origin, direction, lo, hi, tol):
        """Zeros of the clearance on ``origin + τ direction`` between ``lo`` and ``hi``
        (where it changes sign), to ``tol`` in τ: Illinois regula falsi on the
        continuous clearance, every third step a bisection (so the bracket always halves
        at least every three steps), all at once."""
        lo, hi = np.array(lo, float), np.array(hi, float)
        if lo.size == 0:
            return lo
        clear = self.terrain.clearance
        f_lo = clear(self.site, origin + lo[:, None] * direction, self.altitude)
        f_hi = clear(self.site, origin + hi[:, None] * direction, self.altitude)
        tol = np.broadcast_to(np.asarray(tol, float), lo.shape)
        side = np.zeros(lo.size, int)  # which end was kept last (Illinois)
        for it in range(200):
            active = np.flatnonzero((hi - lo > tol) & (np.sign(f_lo) != np.sign(f_hi)))
            if active.size == 0:
                break
            a_, b_, fa, fb = lo[active], hi[active], f_lo[active], f_hi[active]
            with np.errstate(divide="ignore", invalid="ignore"):
                x = b_ - fb * (b_ - a_) / (fb - fa)
            bad = ~np.isfinite(x) | (x <= a_) | (x >= b_) | (it % 3 == 2)
            x = np.where(bad, 0.5 * (a_ + b_), x)
            fx = clear(self.site, origin[active] + x[:, None] * direction[active], self.altitude)
            # the secant's distance to the root from x: far below tol ends the search there
            with np.errstate(divide="ignore", invalid="ignore"):
                near = np.abs(fx) * (b_ - a_) / np.abs(fb - fa) < 0.25 * tol[active]
            left = np.sign(fx) == np.sign(fa)  # the root is in [x, b]
            lo[active] = np.where(left, x, a_)
            f_lo[active] = np.where(left, fx, fa)
            hi[active] = np.where(left, b_, x)
            f_hi[active] = np.where(left, fb, fx)
            # Illinois: halve the stale end's value when the same end survives twice
            kept = np.where(left, 1, -1)
            stale = side[active] == kept
            f_hi[active] = np.where(stale & left, 0.5 * f_hi[active], f_hi[active])
            f_lo[active] = np.where(stale & ~left, 0.5 * f_lo[active], f_lo[active])
            side[active] = kept
            done = active[near]
            lo[done] = hi[done] = x[near]
        return 0.5 * (lo + hi)
