"""Shared test helpers: an independent high-precision reference for segment exposure."""

from pathlib import Path

import mpmath as mp
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
ALL_SCENARIOS = sorted((ROOT / "scenarios").glob("*.yaml"))
# single-vehicle scenarios; a rendezvous (Sec. 6.2) gives vehicles instead of a start
RENDEZVOUS = [p for p in ALL_SCENARIOS if "\nvehicles:" in p.read_text()]
SCENARIOS = [p for p in ALL_SCENARIOS if p not in RENDEZVOUS]


def reference_segment_exposure(a, b, p, law, dps=40):
    """∫_a^b ds / |x - p|^law by mpmath quadrature at ``dps`` digits, from the exact doubles.

    Independent of the library: it parametrises the segment by arc length and splits the
    interval at the foot of the perpendicular and at ±|h| around it, where the integrand
    has its peak.
    """
    with mp.workdps(dps):
        ax, ay, bx, by, px, py = (mp.mpf(float(v)) for v in (*a, *b, *p))
        vx, vy = bx - ax, by - ay
        length = mp.sqrt(vx * vx + vy * vy)
        ux, uy = vx / length, vy / length
        t1 = (ax - px) * ux + (ay - py) * uy
        h = (ax - px) * (-uy) + (ay - py) * ux
        t2 = t1 + length
        k = mp.mpf(law) / 2

        def f(t):
            return 1 / (t * t + h * h) ** k

        cuts = sorted({t1, t2} | {c for c in (-abs(h), mp.mpf(0), abs(h)) if t1 < c < t2})
        return mp.quad(f, cuts)


@pytest.fixture(scope="session")
def scenario_paths():
    return SCENARIOS


def rng_for(name):
    """A reproducible generator per test (seeded by name)."""
    return np.random.default_rng(sum(map(ord, name)))
