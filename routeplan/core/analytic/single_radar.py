r"""Minimum-exposure path past a single radar (seed Chapter III).

The radar is at the origin, the start at polar :math:`(R_o, 0)` and the goal at
:math:`(R_f, \theta_f)`. The exposure functional is Eq. (3.1),
:math:`J = \int \sqrt{\dot R^2 + R^2}\,/R^4\, d\theta`. Theorem 3.3.1 gives the optimum

.. math::

    R^*(\theta) = R_o \sqrt[3]{\sin(3\theta+\phi)/\sin\phi},\qquad
    \tan\phi = \frac{\sin 3\theta_f}{(R_f/R_o)^3 - \cos 3\theta_f}

for :math:`0 < \theta_f < \pi/3`; beyond, no minimiser exists (the infimum is the
go-around cost, Eq. 3.45). We take :math:`\phi` with ``atan2`` in :math:`(0, \pi)`
(the angle of the solution triangle, Fig. 3.9), so one formula covers
:math:`R_f < R_o` as well; the result is the mirror image of the swapped problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ellipkinc

from ...errors import InputError, NoOptimumError
from .checks import check_angle, check_positive

__all__ = ["SingleRadarSolution", "single_radar", "go_around_cost", "straight_radial_cost"]

_K2 = (2.0 - math.sqrt(3.0)) / 4.0  # elliptic parameter m = k^2 of Sec. 3.8 (Eq. 3.61)
_C = 1.0 / (2.0 * 3.0**0.25)


def _sin_integral(x):
    r""":math:`\Phi(x) = \int_0^x \sin^{-2/3} s\, ds` for :math:`0 \le x \le \pi`.

    Through :math:`u^3 = \sin s` (Eqs. 3.53-3.58) and the tabulated
    :math:`\int_0^Y d\tau/\sqrt{1-\tau^6} = F(\psi, k)/(2\sqrt[4]{3})`,
    :math:`\psi = \arccos\frac{1-(1+\sqrt3)Y^2}{1+(\sqrt3-1)Y^2}`; for
    :math:`x > \pi/2`, :math:`\Phi(x) = 2\Phi(\pi/2) - \Phi(\pi - x)`.
    """
    x = np.asarray(x, dtype=float)
    folded = np.where(x > np.pi / 2, np.pi - x, x)
    y2 = np.sin(folded) ** (2.0 / 3.0)
    s3 = math.sqrt(3.0)
    cos_psi = np.clip((1.0 - (1.0 + s3) * y2) / (1.0 + (s3 - 1.0) * y2), -1.0, 1.0)
    val = 3.0 * _C * ellipkinc(np.arccos(cos_psi), _K2)
    half = 3.0 * _C * ellipkinc(np.pi, _K2)  # Phi(pi/2) = 3 * 2K(k) / (2 * 3^(1/4))
    return np.where(x > np.pi / 2, 2.0 * half - val, val)


def go_around_cost(r0, rf):
    """Cost of the "go-around" path: straight out to infinity and back (Eq. 3.45).

    It is the infimum of the exposure for θ_f >= 60° (Remark 3.6.1) and an upper bound
    for every optimal path below 60° (Remark 3.6.2).
    """
    return (1.0 / r0**3 + 1.0 / rf**3) / 3.0


def straight_radial_cost(r0, rf):
    """Exposure of the radial segment from range r0 to rf (θ_f = 0, Eq. 3.44)."""
    return abs(1.0 / r0**3 - 1.0 / rf**3) / 3.0


@dataclass(frozen=True)
class SingleRadarSolution:
    """The optimal path of Theorem 3.3.1.

    Attributes
    ----------
    r0, rf : float
        Start and goal ranges from the radar.
    theta_f : float
        Angle between the start and goal radials (radians).
    phi : float
        Integration constant and departure heading (Eqs. 3.5, 3.29), in (0, π).
    cost : float
        Optimal exposure J* (Eqs. 3.7 = 3.42).
    length : float
        Optimal path length l* (Eq. 3.6 through elliptic integrals, Remark 3.8.2).
    r_max : float
        Largest range reached (Eq. 3.46).
    go_around_cost : float
        Eq. (3.45), an upper bound of ``cost``.
    arrival_angle : float
        Heading relative to the radial at the goal, 3θ_f + φ (Eq. 3.30).
    """

    r0: float
    rf: float
    theta_f: float
    phi: float
    cost: float
    length: float
    r_max: float
    go_around_cost: float
    arrival_angle: float

    def radius(self, theta):
        """R*(θ) (Eq. 3.4); valid for 0 <= θ <= θ_f."""
        theta = np.asarray(theta, dtype=float)
        if self.theta_f == 0.0:
            raise InputError("theta_f = 0: the optimal path is the radial segment, R is not a function of theta")
        return self.r0 * np.cbrt(np.sin(3.0 * theta + self.phi) / math.sin(self.phi))

    def heading(self, theta):
        """Optimal heading relative to the radial direction, 3θ + φ (Eq. 3.28)."""
        return 3.0 * np.asarray(theta, dtype=float) + self.phi

    def points(self, n=201):
        """Cartesian points along the optimal path, shape (n, 2).

        The radar is at the origin and the start on the +x axis.
        """
        if n < 2:
            raise InputError("n must be >= 2")
        if self.theta_f == 0.0:
            r = np.linspace(self.r0, self.rf, n)
            return np.column_stack([r, np.zeros(n)])
        theta = np.linspace(0.0, self.theta_f, n)
        r = self.radius(theta)
        pts = np.column_stack([r * np.cos(theta), r * np.sin(theta)])
        pts[0] = (self.r0, 0.0)
        pts[-1] = (self.rf * math.cos(self.theta_f), self.rf * math.sin(self.theta_f))
        return pts


def single_radar(r0, rf, theta_f):
    r"""Closed-form minimum-exposure path past one radar (Theorem 3.3.1).

    Parameters
    ----------
    r0, rf : float
        Ranges of the start and goal from the radar, > 0.
    theta_f : float
        Angle ∠AOB in radians, 0 <= θ_f <= π (θ_f = 0 needs r0 != rf: the radial segment).

    Returns
    -------
    SingleRadarSolution

    Raises
    ------
    NoOptimumError
        For θ_f >= π/3: no minimiser exists without a length constraint; the
        exception's ``bound`` is the go-around cost (3.45) that is approached.
    ValueError
        For invalid input.

    References
    ----------
    Hebert (2001), Eqs. (3.4)-(3.7), (3.28)-(3.30), (3.42), (3.45), (3.46),
    Remark 3.8.2.

    Examples
    --------
    >>> import math
    >>> from routeplan.analytic import single_radar
    >>> s = single_radar(1.0, 1.0, math.radians(45))
    >>> round(s.cost, 6), round(s.length, 6)
    (0.61592, 1.322899)
    """
    r0 = check_positive(r0, "r0")
    rf = check_positive(rf, "rf")
    theta_f = check_angle(theta_f, "theta_f", 0.0, math.pi)
    around = go_around_cost(r0, rf)
    if theta_f >= math.pi / 3:
        raise NoOptimumError(
            f"no minimum-exposure path exists for theta_f = {math.degrees(theta_f):.6g} deg >= 60 deg "
            "without a length constraint (Theorem 3.3.1): the exposure decreases towards the go-around "
            f"cost {around:.10g} (Eq. 3.45) as the path grows without bound; add a length limit "
            "or a length price",
            bound=around,
        )
    if theta_f == 0.0:
        if r0 == rf:
            raise InputError("start and goal coincide (r0 == rf and theta_f == 0)")
        heading = 0.0 if rf > r0 else math.pi  # along the radial, outwards or inwards
        return SingleRadarSolution(r0, rf, 0.0, heading, straight_radial_cost(r0, rf), abs(rf - r0),
                                   max(r0, rf), around, heading)
    s3, c3 = math.sin(3 * theta_f), math.cos(3 * theta_f)
    phi = math.atan2(s3, (rf / r0) ** 3 - c3)
    # Eq. (3.42): the side of the solution triangle; no cancellation for theta_f > 0.
    chord = math.sqrt(r0**6 + rf**6 - 2.0 * r0**3 * rf**3 * c3)
    cost = chord / (3.0 * r0**3 * rf**3)
    end = 3 * theta_f + phi
    # Eq. (3.53): l* = R_o / (3 sin^(1/3) phi) * [Phi(3 theta_f + phi) - Phi(phi)]
    length = r0 / (3.0 * math.sin(phi) ** (1.0 / 3.0)) * float(_sin_integral(end) - _sin_integral(phi))
    if phi < math.pi / 2 < end:
        r_max = (chord / s3) ** (1.0 / 3.0)  # Eq. (3.46)
    else:
        r_max = max(r0, rf)
    return SingleRadarSolution(r0, rf, theta_f, phi, cost, length, r_max, around, end)
