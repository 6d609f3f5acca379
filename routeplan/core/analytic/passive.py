r"""Minimum-exposure path past a single passive sensor (seed Chapter IV).

Exposure :math:`J = \int \sqrt{\dot R^2+R^2}/R^2\, d\theta` (Eq. 4.1). Theorem 4.2.1:
the optimum is the arc AB of the circle through the sensor O, the start A and the goal
B, :math:`R(\theta) = R_o\cos\theta + \frac{R_f - R_o\cos\theta_f}{\sin\theta_f}\sin\theta`
(Eq. 4.4), for every :math:`0 < \theta_f < \pi`.

Erratum: Remark 4.2.5 prints :math:`J = 2\tan(\theta_f/2)/R_o` for :math:`R_o = R_f`;
Eq. (4.18) actually gives :math:`2\sin(\theta_f/2)/R_o` (the chord over
:math:`R_o^2`), which is what quadrature confirms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import InputError
from .checks import check_angle, check_positive

__all__ = ["PassiveSolution", "passive_sensor"]


@dataclass(frozen=True)
class PassiveSolution:
    """The optimal path of Theorem 4.2.1.

    Attributes
    ----------
    r0, rf, theta_f : float
        Start range, goal range, angle ∠AOB (radians).
    phi : float
        Departure heading relative to the radial (Eq. 4.32), in (0, π).
    cost : float
        |AB| / (R_o R_f) (Eq. 4.18).
    length : float
        θ_f |AB| / sin θ_f (Eq. 4.14).
    r_max : float
        Largest range reached (Eq. 4.21 when the path is unimodal).
    center : ndarray, shape (2,)
        Centre of the circle through O, A, B (Remark 4.2.1).
    circle_radius : float
        Its radius, |AB| / (2 sin θ_f).
    go_around_cost : float
        1/R_o + 1/R_f: out to infinity and back, the θ_f → π limit of ``cost``.
    """

    r0: float
    rf: float
    theta_f: float
    phi: float
    cost: float
    length: float
    r_max: float
    center: np.ndarray
    circle_radius: float
    go_around_cost: float

    @property
    def _c2(self):
        return (self.rf - self.r0 * math.cos(self.theta_f)) / math.sin(self.theta_f)

    def radius(self, theta):
        """R*(θ) (Eq. 4.4), 0 <= θ <= θ_f."""
        theta = np.asarray(theta, dtype=float)
        return self.r0 * np.cos(theta) + self._c2 * np.sin(theta)

    def heading(self, theta):
        """Heading relative to the radial direction, θ + φ (from Eq. 4.31)."""
        return np.asarray(theta, dtype=float) + self.phi

    def points(self, n=201):
        """Cartesian points along the arc, shape (n, 2); sensor at the origin, start on +x."""
        if n < 2:
            raise InputError("n must be >= 2")
        theta = np.linspace(0.0, self.theta_f, n)
        r = self.radius(theta)
        pts = np.column_stack([r * np.cos(theta), r * np.sin(theta)])
        pts[0] = (self.r0, 0.0)
        pts[-1] = (self.rf * math.cos(self.theta_f), self.rf * math.sin(self.theta_f))
        return pts


def passive_sensor(r0, rf, theta_f):
    r"""Closed-form minimum-exposure path past one passive sensor (Theorem 4.2.1).

    Parameters
    ----------
    r0, rf : float
        Ranges of the start and goal from the sensor, > 0.
    theta_f : float
        Angle ∠AOB in radians, 0 < θ_f < π.

    Returns
    -------
    PassiveSolution

    References
    ----------
    Hebert (2001), Eqs. (4.4), (4.14), (4.18), (4.21), (4.32), Remark 4.2.1.

    Examples
    --------
    >>> import math
    >>> from routeplan.analytic import passive_sensor
    >>> s = passive_sensor(1.0, 1.0, math.radians(60))
    >>> round(s.cost, 12), round(s.length, 12)  # 2 sin 30°, 60° of a unit-chord circle
    (1.0, 1.209199576156)
    """
    r0 = check_positive(r0, "r0")
    rf = check_positive(rf, "rf")
    theta_f = check_angle(theta_f, "theta_f", 0.0, math.pi, lo_open=True, hi_open=True)
    s, c = math.sin(theta_f), math.cos(theta_f)
    chord = math.sqrt(max(r0 * r0 + rf * rf - 2.0 * r0 * rf * c, 0.0))
    c2 = (rf - r0 * c) / s
    phi = math.atan2(r0 * s, rf - r0 * c)
    theta_bar = math.atan2(c2, r0)  # where dR/dθ = 0 (Remark 4.3.1)
    r_max = chord / s if 0.0 < theta_bar < theta_f else max(r0, rf)
    return PassiveSolution(
        r0=r0, rf=rf, theta_f=theta_f, phi=phi, cost=chord / (r0 * rf), length=theta_f * chord / s,
        r_max=r_max, center=np.array([r0 / 2.0, c2 / 2.0]), circle_radius=chord / (2.0 * s),
        go_around_cost=1.0 / r0 + 1.0 / rf,
    )
