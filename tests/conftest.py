"""Shared test helpers: an independent high-precision reference for segment exposure."""

import math
from pathlib import Path

import mpmath as mp
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
ALL_SCENARIOS = sorted((ROOT / "scenarios").glob("*.yaml"))
# single-vehicle scenarios; a rendezvous (Sec. 6.2) gives vehicles instead of a start
RENDEZVOUS = [p for p in ALL_SCENARIOS if "\nvehicles:" in p.read_text()]
# the terrain-masked example costs 15-35 s per plan: it has its own tests (test_terrain.py)
# instead of joining every parametrisation over the bundled scenarios
HEAVY = [p for p in ALL_SCENARIOS if p.name == "sam_sites_terrain.yaml"]
SCENARIOS = [p for p in ALL_SCENARIOS if p not in RENDEZVOUS and p not in HEAVY]


def reference_segment_exposure(a, b, p, law, dps=40):
    """∫_a^b ds / |x - p|^law by mpmath quadrature at ``dps`` digits, from the exact doubles
    (:func:`reference_field_exposure` with no height and no range limit).

    Independent of the library: it parametrises the segment by arc length and splits the
    interval at the foot of the perpendicular and at ±|h| around it, where the integrand
    has its peak.
    """
    return reference_field_exposure(a, b, p, law, dps=dps)


def reference_field_exposure(a, b, p, law, dz=0.0, lo=0.0, hi=math.inf, dps=40):
    """∫ ds / r^law over the part of segment a → b where the 3-D range r = √(|x−p|² + dz²)
    lies in [lo, hi], by mpmath quadrature at ``dps`` digits from the exact doubles.

    Independent of the library: the range circles' crossings are the roots of the
    quadratic t² + h² + dz² = R² in the line parameter t, solved in mpmath; the interval
    is split there, at the foot of the perpendicular and at ±√(h² + dz²).
    """
    with mp.workdps(dps):
        ax, ay, bx, by, px, py = (mp.mpf(float(v)) for v in (*a, *b, *p))
        dz = mp.mpf(float(dz))
        vx, vy = bx - ax, by - ay
        length = mp.sqrt(vx * vx + vy * vy)
        ux, uy = vx / length, vy / length
        t1 = (ax - px) * ux + (ay - py) * uy
        h = (ax - px) * (-uy) + (ay - py) * ux
        t2 = t1 + length
        d2 = h * h + dz * dz
        k = mp.mpf(int(law)) / 2
        cuts = {t1, t2} | {c for c in (-mp.sqrt(d2), mp.mpf(0), mp.sqrt(d2)) if t1 < c < t2}
        for bound in (lo, hi):
            if 0 < bound < math.inf and mp.mpf(float(bound)) ** 2 > d2:
                w = mp.sqrt(mp.mpf(float(bound)) ** 2 - d2)
                cuts |= {c for c in (-w, w) if t1 < c < t2}
        cuts = sorted(cuts)
        lo2 = mp.mpf(float(lo)) ** 2
        hi2 = mp.inf if hi == math.inf else mp.mpf(float(hi)) ** 2
        total = mp.mpf(0)
        for c0, c1 in zip(cuts[:-1], cuts[1:]):
            mid = (c0 + c1) / 2
            if lo2 <= mid * mid + d2 <= hi2:  # each piece is wholly inside or outside
                total += mp.quad(lambda t: 1 / (t * t + d2) ** k, [c0, c1])
        return total


@pytest.fixture(scope="session")
def scenario_paths():
    return SCENARIOS


def rng_for(name):
    """A reproducible generator per test (seeded by name)."""
    return np.random.default_rng(sum(map(ord, name)))


def pixels_of(png, colour, tol=0.06):
    """How many pixels of a PNG are within ``tol`` (per RGB channel, 0..1) of ``colour``.

    Figure tests check what is drawn (a route's colour on the image), not the file size:
    an empty plot is a valid PNG of 9 kB.
    """
    import matplotlib.colors as mcolors
    import matplotlib.image as mimage
    import numpy as np

    img = mimage.imread(str(png))[..., :3]
    rgb = np.array(mcolors.to_rgb(colour))
    return int(np.all(np.abs(img - rgb) <= tol, axis=-1).sum())


def coloured_pixels(png, spread=0.2):
    """Pixels of a PNG that are neither white, grey nor black (RGB channels differ by > ``spread``):
    data drawn in colour. Axes, ticks and text alone give 0."""
    import matplotlib.image as mimage

    img = mimage.imread(str(png))[..., :3]
    return int(((img.max(axis=-1) - img.min(axis=-1)) > spread).sum())


def menger_curvature(pts):
    """Curvature of the circle through each three consecutive points (exact on a circle).
    Points closer than 1e-6 of the extent to the previous one are merged: the curvature of
    three points 1e-10 apart is rounding noise."""
    import numpy as np

    gap = np.hypot(*np.diff(pts, axis=0).T)
    pts = pts[np.concatenate([[True], gap > 1e-6 * np.ptp(pts, axis=0).max()])]
    a, b, c = pts[:-2], pts[1:-1], pts[2:]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    la, lb, lc = (np.hypot(*(q - p).T) for p, q in ((a, b), (b, c), (a, c)))
    return 2 * np.abs(cross) / (la * lb * lc)


def path_quadrature(path, sites, powers, laws, step):
    """Exposure of a flight path by the midpoint rule on its samples at ``step`` and
    ``2 step``, Richardson-extrapolated: independent of the closed forms."""
    import numpy as np

    def midpoint(h):
        pts = path.sample(h)
        mid = 0.5 * (pts[1:] + pts[:-1])
        ds = np.hypot(*np.diff(pts, axis=0).T)
        r = np.hypot(mid[:, None, 0] - sites[None, :, 0], mid[:, None, 1] - sites[None, :, 1])
        return float((ds[:, None] * powers / r**laws).sum())
    return (4 * midpoint(step) - midpoint(2 * step)) / 3
