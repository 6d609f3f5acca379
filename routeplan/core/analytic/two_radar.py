r"""Go between or go around two radars (seed Sec. 6.3).

Equal powers (Sec. 6.3.1.1): radars at :math:`(0, \pm a)`, endpoints on the
perpendicular bisector (the x-axis) at :math:`x_A = -a\tan\theta_o` and
:math:`x_B = a\tan\theta_f`. Travelling the bisector costs (Eq. 6.27)
:math:`J_A^B = a^{-3}(\theta_f+\theta_o+\tfrac12\sin2\theta_f+\tfrac12\sin2\theta_o)`;
going around (to :math:`-\infty`, back from :math:`+\infty`) costs
:math:`\pi/a^3 - J_A^B` (Eq. 6.28). :math:`\mathcal D = J_A^B/(J_A^{-\infty}+J_\infty^B)`
(Eq. 6.30) decides: between if :math:`\mathcal D < 1`, around if :math:`\mathcal D > 1`.

Unequal powers (Sec. 6.3.1.2): the equal-power locus :math:`\alpha/R_1^4 = 1/R_2^4` is an
Apollonius circle (Eqs. 6.31-6.33, :math:`c = 1/\sqrt\alpha`) around the weaker radar.
On it both radars contribute equally, so an arc costs :math:`2\int ds/R_2^4`. The seed
integrates with the polar arc-length element about the radar while measuring the angle
at the circle's centre, so its Table 6.1 does not follow from the correct integral. We
integrate with the true arc length :math:`ds = r\,d\vartheta` and
:math:`R_2^2 = A - B\cos(\vartheta-\beta)` (:math:`A = r^2+d'^2`, :math:`B = 2rd'`), in
closed form:

.. math::

    \int\frac{dx}{(A-B\cos x)^2} = \frac{B\sin x}{(A^2-B^2)(A-B\cos x)}
        + \frac{A}{A^2-B^2}\int\frac{dx}{A-B\cos x},\qquad
    \int\frac{dx}{A-B\cos x} = \frac{2}{\sqrt{A^2-B^2}}\Big[\frac x2 +
        \arctan\frac{(k-1)\sin\frac x2\cos\frac x2}{\cos^2\frac x2+k\sin^2\frac x2}\Big],

:math:`k = \sqrt{(A+B)/(A-B)}`, a form continuous in :math:`x` (no branch jumps).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ...errors import InputError
from .checks import check_positive, check_real

__all__ = [
    "bisector_cost",
    "around_cost",
    "decision_ratio",
    "critical_separation",
    "ApolloniusCircle",
    "ApolloniusDecision",
    "apollonius_circle",
    "apollonius_arc_cost",
    "apollonius_decision",
    "apollonius_critical_angle",
]


def _bisector_primitive(theta):
    return theta + 0.5 * np.sin(2.0 * theta)


def _scalar(x):
    x = np.asarray(x, dtype=float)
    return float(x) if x.ndim == 0 else x


def bisector_cost(theta_o, theta_f, a=0.5):
    r"""Exposure of the bisector segment between two unit radars at (0, ±a) (Eq. 6.27).

    Parameters
    ----------
    theta_o, theta_f : float or ndarray
        Angles (radians, in [-π/2, π/2]) at which a radar sees the start
        (:math:`x_A = -a\tan\theta_o`) and the goal (:math:`x_B = a\tan\theta_f`);
        both positive when the segment crosses between the radars.
    a : float
        Half the radar separation.

    Returns
    -------
    float or ndarray

    Examples
    --------
    >>> from routeplan.analytic.two_radar import bisector_cost
    >>> import math
    >>> round(bisector_cost(math.pi / 2, math.pi / 2, 0.5), 9)  # the whole line: pi / a^3
    25.132741229
    """
    a = check_positive(a, "a")
    return _scalar((_bisector_primitive(np.asarray(theta_o, float))
                    + _bisector_primitive(np.asarray(theta_f, float))) / a**3)


def around_cost(theta_o, theta_f, a=0.5):
    r"""Exposure of going around both radars: A → -∞, +∞ → B (Eq. 6.28), π/a³ - J_A^B."""
    return math.pi / check_positive(a, "a") ** 3 - bisector_cost(theta_o, theta_f, a)


def decision_ratio(theta_o, theta_f):
    r""":math:`\mathcal D = J_A^B / (J_A^{-\infty} + J_\infty^B)` (Eq. 6.30), independent of a.

    < 1: going between the radars is globally optimal; > 1: going around is
    (Theorem 6.3.1).
    """
    between = _bisector_primitive(np.asarray(theta_o, float)) + _bisector_primitive(np.asarray(theta_f, float))
    return _scalar(between / (math.pi - between))


def critical_separation():
    r"""Critical separation :math:`\theta_c = 2\theta` of Lemma 6.3.1, in radians.

    Root of :math:`2\theta + \sin 2\theta = \pi/2` (Eq. 6.29); ≈ 47.6535°.

    Examples
    --------
    >>> import math
    >>> from routeplan.analytic.two_radar import critical_separation
    >>> round(math.degrees(critical_separation()), 4)
    47.6535
    """
    half = brentq(lambda t: 2.0 * t + math.sin(2.0 * t) - math.pi / 2, 0.0, math.pi / 4, xtol=1e-15, rtol=1e-15)
    return 2.0 * half


@dataclass(frozen=True)
class ApolloniusCircle:
    """Equal-exposure locus of two radars of power ratio α = P1/P2 ≠ 1 (Eqs. 6.31-6.33).

    Attributes
    ----------
    center : ndarray, shape (2,)
    radius : float
    c : float
        1/√α (< 1 when radar 1 is the stronger); the circle surrounds the weaker radar.
    weak : ndarray, shape (2,)
        Position of the radar inside the circle.
    weak_power : float
        Its power (both radars contribute equally on the circle).
    """

    center: np.ndarray
    radius: float
    c: float
    weak: np.ndarray
    weak_power: float

    def angle_of(self, point):
        """Polar angle of ``point`` about the centre (radians, in (-π, π])."""
        v = np.asarray(point, float) - self.center
        return math.atan2(v[1], v[0])

    def point(self, angle):
        """Point of the circle at polar angle ``angle`` about the centre."""
        return self.center + self.radius * np.array([math.cos(angle), math.sin(angle)])

    @property
    def between_angle(self):
        """Angle (about the centre) of the circle's point between the two radars."""
        v = self.weak - self.center
        return math.atan2(v[1], v[0])


def apollonius_circle(p1, p2, alpha, p2_power=1.0):
    r"""Apollonius circle on which radar 1 (power α·P2) and radar 2 (power P2) expose equally.

    Parameters
    ----------
    p1, p2 : array_like, shape (2,)
        Radar positions.
    alpha : float
        Power ratio P1/P2 > 0, ≠ 1 (equal powers give the perpendicular bisector).
    p2_power : float
        Power of radar 2 (scales the arc costs).

    Returns
    -------
    ApolloniusCircle

    References
    ----------
    Hebert (2001), Eqs. (6.31)-(6.33).
    """
    p1 = np.asarray(p1, float)
    p2 = np.asarray(p2, float)
    alpha = check_positive(alpha, "alpha")
    if alpha == 1.0:
        raise InputError("equal powers: the equal-exposure locus is the perpendicular bisector, not a circle")
    d = float(np.hypot(*(p2 - p1)))
    if d == 0.0:
        raise InputError("the two radars coincide")
    if alpha < 1.0:  # put the stronger radar first
        circ = apollonius_circle(p2, p1, 1.0 / alpha, alpha * p2_power)
        return circ
    c = 1.0 / math.sqrt(alpha)
    center = (p2 - c * p1) / (1.0 - c)
    radius = math.sqrt(c) / (1.0 - c) * d
    return ApolloniusCircle(center, radius, c, p2.copy(), float(p2_power))


def _primitive(x, A, B):
    """Continuous antiderivative of 1/(A - B cos x)^2 (A > B >= 0)."""
    s2 = A * A - B * B
    s = math.sqrt(s2)
    k = math.sqrt((A + B) / (A - B))
    u = 0.5 * x
    su, cu = np.sin(u), np.cos(u)
    i1 = (2.0 / s) * (u + np.arctan((k - 1.0) * su * cu / (cu * cu + k * su * su)))
    return B * np.sin(x) / (s2 * (A - B * np.cos(x))) + A / s2 * i1


def apollonius_arc_cost(circle, angle_from, angle_to):
    r"""Exact exposure of the counter-clockwise arc from ``angle_from`` to ``angle_to``.

    Parameters
    ----------
    circle : ApolloniusCircle
    angle_from, angle_to : float
        Polar angles about the centre (radians); the arc runs counter-clockwise, so
        ``angle_to`` is taken modulo 2π above ``angle_from``.

    Returns
    -------
    float
        :math:`2 P_2 \int r\,d\vartheta / R_2^4` with the true arc length.
    """
    a0 = check_real(angle_from, "angle_from")
    a1 = check_real(angle_to, "angle_to")
    span = (a1 - a0) % (2.0 * math.pi)
    r = circle.radius
    v = circle.weak - circle.center
    dprime = float(np.hypot(*v))
    beta = math.atan2(v[1], v[0])
    A, B = r * r + dprime * dprime, 2.0 * r * dprime
    x0 = a0 - beta
    return 2.0 * circle.weak_power * r * float(_primitive(x0 + span, A, B) - _primitive(x0, A, B))


@dataclass(frozen=True)
class ApolloniusDecision:
    """Go between or around two unequal radars, for endpoints on their Apollonius circle.

    Attributes
    ----------
    between_cost, around_cost : float
        Exposure of the arc through the point between the radars, and of the other arc.
    ratio : float
        D = between_cost / around_cost.
    decision : {"between", "around"}
    """

    between_cost: float
    around_cost: float
    ratio: float
    decision: str


def apollonius_decision(p1, p2, alpha, a, b, p2_power=1.0, tol=1e-6):
    """Compare the two arcs of the Apollonius circle joining ``a`` and ``b``.

    Parameters
    ----------
    p1, p2 : array_like, shape (2,)
        Radar positions; radar 1 has power ``alpha * p2_power``.
    alpha : float
        Power ratio ≠ 1.
    a, b : array_like, shape (2,)
        Endpoints, on the circle within relative tolerance ``tol``.

    Returns
    -------
    ApolloniusDecision
    """
    circ = apollonius_circle(p1, p2, alpha, p2_power)
    angles = []
    for name, p in (("a", a), ("b", b)):
        p = np.asarray(p, float)
        dist = float(np.hypot(*(p - circ.center)))
        if abs(dist - circ.radius) > tol * circ.radius:
            raise InputError(f"{name} is not on the Apollonius circle (distance {dist:.6g} from its centre, "
                             f"radius {circ.radius:.6g})")
        angles.append(circ.angle_of(p))
    ccw = apollonius_arc_cost(circ, angles[0], angles[1])
    cw = apollonius_arc_cost(circ, angles[1], angles[0])
    span_ccw = (angles[1] - angles[0]) % (2 * math.pi)
    mid = (circ.between_angle - angles[0]) % (2 * math.pi)
    between, around = (ccw, cw) if mid < span_ccw else (cw, ccw)
    ratio = between / around
    return ApolloniusDecision(between, around, ratio, "between" if ratio < 1.0 else "around")


def apollonius_critical_angle(alpha):
    r"""Half-angle δ_c of the fully symmetric break-even arc for power ratio α.

    The endpoints sit at angles ``between_angle ± δ`` about the circle's centre; for
    δ < δ_c going between the radars is cheaper, for δ > δ_c going around is. Unlike
    the seed's Table 6.1 this uses the true arc length (see module docstring).

    Parameters
    ----------
    alpha : float
        Power ratio > 0, ≠ 1 (α and 1/α give the same angle).

    Returns
    -------
    float
        δ_c in radians.
    """
    circ = apollonius_circle((0.0, 0.0), (1.0, 0.0), alpha)
    mid = circ.between_angle

    def gap(delta):
        between = apollonius_arc_cost(circ, mid - delta, mid + delta)
        around = apollonius_arc_cost(circ, mid + delta, mid - delta + 2 * math.pi)
        return between - around

    return brentq(gap, 1e-9, math.pi - 1e-9, xtol=1e-14, rtol=1e-14)

