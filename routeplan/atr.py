r"""Look angles for automatic target recognition (seed Secs. 7.2, 7.3 and 7.6).

A rectangular target with sides :math:`a` (along its axis) and :math:`b` is seen from
the aspect angle :math:`\theta` (measured from the target's axis). The probability of
classifying it from one look is proportional to the projection of its visible sides on
the line perpendicular to the line of sight (Eq. 7.1):

.. math::

    \rho(\theta) = \frac{a\,|\cos\theta| + b\,|\sin\theta|}{a + b},

which is the seed's four-branch Eq. (7.1) written for every angle. Independent looks
combine as :math:`1 - \prod_i (1-\rho(\theta_i))` (Eq. 7.5).

The seed's Sec. 7.3 has errors (``docs/errata.md``, Chapter VII): its set of maximising
angles, its first "integration yields" form of :math:`J`, and its use of the
first-quadrant branch of Eq. (7.1) past :math:`\pi/2`, where it goes negative, which
makes "Δ* = 0 for a ≥ b" an artefact. :func:`best_second_look` offers both the seed's
computation (``model="printed"``) and the true one (``model="uniform"``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .errors import InputError

__all__ = [
    "AspectOptimum",
    "SecondLook",
    "classification_probability",
    "best_aspect",
    "multi_look_probability",
    "second_look_average",
    "best_second_look",
    "feedback_two_look_average",
    "approach_headings",
]

SECOND_LOOK_MODELS = ("uniform", "printed")


def _sides(a, b):
    for name, v in (("a", a), ("b", b)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not math.isfinite(v) or v <= 0:
            raise InputError(f"side {name} must be a finite number > 0, got {v!r}")
    return float(a), float(b)


def _model(model):
    if model not in SECOND_LOOK_MODELS:
        raise InputError(f"model must be one of {SECOND_LOOK_MODELS}, got {model!r}")
    return model


def _wrap(theta):
    """Angles wrapped to (−π, π]."""
    out = np.remainder(np.asarray(theta, float) + math.pi, 2 * math.pi) - math.pi
    return np.where(out == -math.pi, math.pi, out)


def classification_probability(theta, a, b):
    r"""Probability of classification from one look at aspect angle ``theta`` (Eq. 7.1).

    Parameters
    ----------
    theta : float or array_like
        Aspect angle(s) in radians, any value (the function has period π).
    a, b : float
        Sides of the rectangle (> 0); ``a`` lies along the axis θ = 0.

    Returns
    -------
    float or ndarray
        :math:`(a|\cos\theta| + b|\sin\theta|)/(a+b)`, in :math:`[\min(a,b)/(a+b), 1)`.
    """
    a, b = _sides(a, b)
    th = np.asarray(theta, dtype=float)
    if not np.all(np.isfinite(th)):
        raise InputError("theta must be finite")
    out = (a * np.abs(np.cos(th)) + b * np.abs(np.sin(th))) / (a + b)
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class AspectOptimum:
    """The best single look (Sec. 7.2).

    Attributes
    ----------
    theta : float
        :math:`\\arctan(b/a)` (Eq. 7.4), in (0, π/2).
    probability : float
        :math:`\\sqrt{a^2+b^2}/(a+b)`.
    maximisers : tuple of float
        Every maximising angle in (−π, π]: ±θ* and ±(π − θ*) (the seed's printed set
        is wrong; ``docs/errata.md``).
    """

    theta: float
    probability: float
    maximisers: tuple


def best_aspect(a, b):
    """The aspect angle of largest classification probability (Eqs. 7.2–7.4).

    Parameters
    ----------
    a, b : float
        Sides of the rectangle (> 0).

    Returns
    -------
    AspectOptimum
    """
    a, b = _sides(a, b)
    theta = math.atan2(b, a)
    maxima = sorted({float(_wrap(t)) for t in (theta, -theta, math.pi - theta, theta - math.pi)})
    return AspectOptimum(theta=theta, probability=math.hypot(a, b) / (a + b), maximisers=tuple(maxima))


def multi_look_probability(thetas, a, b):
    """Probability of classification after independent looks (Eq. 7.5).

    Parameters
    ----------
    thetas : array_like, shape (n,) or (..., n)
        Aspect angles of the looks (last axis).
    a, b : float

    Returns
    -------
    float or ndarray
        :math:`1 - \\prod_i (1 - \\rho(\\theta_i))`; with two looks Eq. (7.6).
    """
    rho = np.asarray(classification_probability(np.asarray(thetas, float), a, b))
    if rho.ndim == 0:
        return float(rho)
    out = 1.0 - np.prod(1.0 - rho, axis=-1)
    return float(out) if np.ndim(out) == 0 else out


@dataclass(frozen=True)
class SecondLook:
    """The best change of aspect angle for a second look (Sec. 7.3).

    Attributes
    ----------
    delta : float
        Δ* in [0, π/2] (radians).
    probability : float
        The average two-look classification probability at Δ*.
    model : str
        ``"uniform"`` or ``"printed"``.
    """

    delta: float
    probability: float
    model: str


def _autocorrelation(delta, a, b):
    r"""(1/π) ∫₀^π ρ(θ) ρ(θ+Δ) dθ for 0 ≤ Δ ≤ π/2, in closed form.

    With :math:`C(\Delta) = \int_0^\pi |\cos u\,\cos(u+\Delta)|\,du
    = \tfrac12(\pi-2\Delta)\cos\Delta + \sin\Delta`, the products of the branches give
    :math:`(a^2+b^2)\,C(\Delta) + 2ab\,C(\pi/2-\Delta)`.
    """
    c = 0.5 * (math.pi - 2 * delta) * math.cos(delta) + math.sin(delta)
    c_quarter = delta * math.sin(delta) + math.cos(delta)
    return ((a * a + b * b) * c + 2 * a * b * c_quarter) / (math.pi * (a + b) ** 2)


def _fold(delta):
    """Δ reduced to [0, π/2] using J(Δ) = J(−Δ) = J(π − Δ) (ρ has period π and is even)."""
    d = abs(math.remainder(float(delta), math.pi))
    return d


def second_look_average(delta, a, b, model="uniform"):
    r"""Average probability of classification after two looks Δ apart (Eq. 7.7).

    Parameters
    ----------
    delta : float
        Change of aspect angle between the looks (radians).
    a, b : float
    model : {"uniform", "printed"}
        ``"uniform"``: the first aspect angle is uniform over the circle and ρ is the
        true Eq. (7.1). ``"printed"``: the seed's computation, the first-quadrant branch
        :math:`(a\cos\theta + b\sin\theta)/(a+b)` integrated over θ ∈ [0, π/2] for both
        looks (its "Equivalently" form of J divided by π/2), valid only for
        0 ≤ Δ ≤ π/2.

    Returns
    -------
    float
    """
    a, b = _sides(a, b)
    _model(model)
    if not math.isfinite(delta):
        raise InputError("delta must be finite")
    if model == "printed":
        num = (4 * a * b - (a * a + b * b) * (math.pi - 4)) * math.cos(delta) \
            + 4 * (a + b) * ((a + b) - 0.5 * (a - b) * math.sin(delta))
        return num / (4 * (a + b) ** 2) / (math.pi / 2)
    return 4.0 / math.pi - _autocorrelation(_fold(delta), a, b)


def best_second_look(a, b, model="uniform"):
    r"""The change of aspect angle Δ* that maximises the two-look average (Sec. 7.3).

    Parameters
    ----------
    a, b : float
    model : {"uniform", "printed"}
        ``"printed"`` reproduces Eq. (7.8) and Table 7.1 as the seed computes them:
        :math:`\Delta^* = \arctan\big(2(a^2-b^2)/((a^2+b^2)(\pi-4)-4ab)\big)`, set to 0
        when that is negative (the seed's "Δ* = 0 for a ≥ b").
        ``"uniform"`` maximises the true average: the stationarity condition
        :math:`(\pi/2-\Delta)\tan\Delta/\Delta = 2ab/(a^2+b^2)` has a root in
        (0, π/2) when :math:`2ab/(a^2+b^2) > 2/\pi`; otherwise Δ* = π/2. A square
        gives 45°, never 0.

    Returns
    -------
    SecondLook
    """
    a, b = _sides(a, b)
    _model(model)
    if model == "printed":
        delta = max(0.0, math.atan(2 * (a * a - b * b) / ((a * a + b * b) * (math.pi - 4) - 4 * a * b)))
    else:
        k = 2 * a * b / (a * a + b * b)
        if k <= 2 / math.pi:
            delta = math.pi / 2
        else:
            def stationary(d):
                # 2ab Δ cos Δ − (a²+b²)(π/2 − Δ) sin Δ, scaled by 1/(a²+b²)
                return k * d * math.cos(d) - (math.pi / 2 - d) * math.sin(d)
            delta = brentq(stationary, 1e-12, math.pi / 2 - 1e-12, xtol=1e-15, rtol=1e-15)
    return SecondLook(delta=delta, probability=second_look_average(delta, a, b, model), model=model)


def feedback_two_look_average(r):
    r"""Average two-look probability when the first look's aspect is known (Sec. 7.3.1).

    The second look is flown at the best aspect, so
    :math:`\bar P(r) = 2/\pi + (1 - 2/\pi)\sqrt{r^2+1}/(r+1)` with :math:`r = b/a`.

    Parameters
    ----------
    r : float or array_like
        Aspect ratio b/a (> 0).

    Returns
    -------
    float or ndarray
    """
    r = np.asarray(r, dtype=float)
    if not np.all(np.isfinite(r)) or np.any(r <= 0):
        raise InputError("aspect ratio r must be finite and > 0")
    out = 2 / math.pi + (1 - 2 / math.pi) * np.sqrt(r * r + 1) / (r + 1)
    return float(out) if out.ndim == 0 else out


def approach_headings(target_axis, xi):
    r"""The four headings that view a rectangular target at aspect angle ξ (Sec. 7.6).

    By the symmetry of the rectangle the aspects ξ, −ξ, π − ξ and π + ξ look the same;
    a vehicle flying at the target along heading h sees it at aspect h − axis (mod π),
    so the headings are ``target_axis`` plus those four angles.

    Parameters
    ----------
    target_axis : float
        Direction of the target's side ``a`` (radians, counter-clockwise from +x).
    xi : float
        Commanded aspect angle (radians), e.g. ``best_aspect(a, b).theta``.

    Returns
    -------
    tuple of float
        Distinct headings in (−π, π], ascending (two when ξ is a multiple of π/2).
    """
    for name, v in (("target_axis", target_axis), ("xi", xi)):
        if not math.isfinite(v):
            raise InputError(f"{name} must be finite, got {v!r}")
    raw = [target_axis + s for s in (xi, -xi, math.pi - xi, math.pi + xi)]
    out = []
    for h in sorted(float(_wrap(v)) for v in raw):
        if not any(abs(math.remainder(h - o, 2 * math.pi)) < 1e-12 for o in out):
            out.append(h)
    return tuple(out)
