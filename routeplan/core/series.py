"""Threat laws and the series constants shared by the numpy and compiled exposure kernels.

Below :data:`SERIES_THETA` the closed forms of Eqs. (3.2) and (4.2) cancel, so the
kernels use Taylor series of the same functions there.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["RADAR", "PASSIVE", "SERIES_THETA", "C3_TERM", "C5_TERM", "horner"]

RADAR = 4
"""Exponent of the range in the radar exposure integrand (Eq. 3.1)."""
PASSIVE = 2
"""Exponent of the range in the passive-sensor exposure integrand (Eq. 4.1)."""

# Taylor coefficients (in theta**2) of c3 = (θ - sin θ)/θ³ and
# c5 = (3θ/8 - sin θ/2 + sin 2θ/16)/θ⁵, used below SERIES_THETA.
SERIES_THETA = 0.6
_C3 = tuple((-1) ** n / math.factorial(2 * n + 3) for n in range(9))
C3_TERM = tuple(8.0 * c * 4.0**n for n, c in enumerate(_C3[:7]))
"""8 c3(θ) as a series in atan(z)² = (θ/2)², for the radar kernel:
g³ c3 = 8 (ld atanz / z)³ c3 with g = 2 ld atanz / z."""
_C5 = tuple((-1) ** n * (2.0 ** (2 * n - 3) - 0.5) / math.factorial(2 * n + 1) for n in range(2, 14))
C5_TERM = tuple(c * 4.0**m for m, c in enumerate(_C5[:5]))  # next term < 1e-9 relative
"""c5 as a series in atan(z)² = (θ/2)² (used by gradients, where 1e-12 suffices)."""


def horner(coeffs, x, out=None):
    """sum(c_i x**i) by Horner's rule; ``out`` may not alias ``x``."""
    out = np.multiply(x, coeffs[-1], out=out)
    for c in coeffs[-2:0:-1]:
        out += c
        out *= x
    out += coeffs[0]
    return out
