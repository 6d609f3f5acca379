r"""Probability of detection: the cumulative-hazard (glimpse) model of a route, and the
single-look detection curves of radar theory.

**Hazard model.** A threat that detects at rate :math:`k\,\alpha/r^n` per unit length
flown (rate scale :math:`k`, power :math:`\alpha`, law :math:`n`) leaves a route
undetected with probability :math:`\exp(-k J)`, where :math:`J = \alpha\int ds/r^n`
is the threat's exposure: so :math:`P_d = 1 - \exp(-\sum_j k_j J_j)` for independent
threats, and minimising :math:`-\log(1-P_d)` is minimising the exposure with powers
:math:`k_j\alpha_j`. A threat is calibrated by stating that a dwell of length
:math:`\ell` at range :math:`R_0` gives :math:`P_0`:
:math:`k\alpha = -\log(1-P_0)\,R_0^n/\ell` (:func:`calibrated_power`).

**Single looks** (SNR per look, in dB): :func:`swerling1_pd` (exact, one pulse),
:func:`nonfluctuating_pd` (exact, one pulse, envelope detector: Marcum's Q),
:func:`north_pd` (North's approximation), :func:`albersheim_snr` and its exact inverse
:func:`albersheim_pd` (Albersheim's equation, N noncoherent pulses).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import special, stats
from scipy.optimize import brentq

from .errors import InputError

__all__ = [
    "hazard_probability",
    "calibrated_power",
    "swerling1_pd",
    "nonfluctuating_pd",
    "north_pd",
    "albersheim_snr",
    "albersheim_pd",
    "required_snr",
]


def _probability(p, name):
    p = np.asarray(p, float)
    ok = (p > 0) & (p < 1)
    if not np.all(ok):
        raise InputError(f"{name} must be in (0, 1), got {p.tolist()!r}")
    return p


def _out(x):
    """A float for a scalar result, the array otherwise."""
    x = np.asarray(x, float)
    return float(x) if x.ndim == 0 else x


def _snr(snr_db):
    snr_db = np.asarray(snr_db, float)
    if not np.all(np.isfinite(snr_db)):
        raise InputError("snr_db must be finite")
    return 10.0 ** (snr_db / 10.0)


def hazard_probability(cumulative):
    r"""Detection probability :math:`1 - e^{-H}` of a cumulative hazard :math:`H \ge 0`
    (computed as ``-expm1(-H)``, exact for small :math:`H`)."""
    h = np.asarray(cumulative, float)
    if np.any(h < 0) or np.any(np.isnan(h)):
        raise InputError("a cumulative hazard must be >= 0")
    return _out(-np.expm1(-h))


def calibrated_power(detection_range, probability, dwell, law=4):
    r"""Hazard weight :math:`k\alpha` of a threat from a stated detection.

    Parameters
    ----------
    detection_range : float
        :math:`R_0` > 0, the (3-D) range of the stated detection.
    probability : float
        :math:`P_0 \in (0, 1)`, the probability of detection there...
    dwell : float
        ...after flying a length :math:`\ell` > 0 at that range (a dwell of time
        :math:`T` at speed :math:`v` is :math:`\ell = vT`).
    law : {4, 2}
        Range exponent (radar, passive).

    Returns
    -------
    float
        :math:`-\log(1-P_0)\,R_0^{n}/\ell`.
    """
    for name, v in (("detection_range", detection_range), ("dwell", dwell)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a finite number > 0, got {v!r}")
    _probability(probability, "probability")
    if law not in (2, 4):
        raise InputError(f"law must be 4 (radar) or 2 (passive), got {law!r}")
    return float(-math.log1p(-probability) * detection_range**law / dwell)


def swerling1_pd(snr_db, pfa):
    r"""Single-pulse detection probability of a Swerling I target, exact:
    :math:`P_d = P_{fa}^{1/(1+S)}` (square-law detector, Rayleigh-fluctuating target)."""
    pfa = _probability(pfa, "pfa")
    return _out(np.exp(np.log(pfa) / (1.0 + _snr(snr_db))))


def nonfluctuating_pd(snr_db, pfa):
    r"""Single-pulse detection probability of a steady target, exact:
    :math:`P_d = Q_1(\sqrt{2S}, \sqrt{-2\ln P_{fa}})`, Marcum's Q function as the survival
    function of a noncentral :math:`\chi^2` with 2 degrees of freedom."""
    pfa = _probability(pfa, "pfa")
    return _out(stats.ncx2.sf(-2.0 * np.log(pfa), 2, 2.0 * _snr(snr_db)))


def north_pd(snr_db, pfa):
    r"""North's approximation of the steady-target single-pulse curve:
    :math:`P_d \approx \tfrac12\,\mathrm{erfc}(\sqrt{-\ln P_{fa}} - \sqrt{S + 1/2})`."""
    pfa = _probability(pfa, "pfa")
    return _out(0.5 * special.erfc(np.sqrt(-np.log(pfa)) - np.sqrt(_snr(snr_db) + 0.5)))


def _albersheim_terms(pfa, n):
    n = np.asarray(n, float)
    if np.any(n < 1):
        raise InputError("the number of pulses n must be >= 1")
    return np.log(0.62 / pfa), 6.2 + 4.54 / np.sqrt(n + 0.44), n


def albersheim_snr(pd, pfa, n=1):
    r"""Albersheim's equation: SNR per pulse (dB) for :math:`P_d`, :math:`P_{fa}` with
    :math:`N` noncoherently integrated pulses of a steady target,

    .. math::

        \mathrm{SNR} = -5\log_{10}N + \Big(6.2 + \frac{4.54}{\sqrt{N+0.44}}\Big)
        \log_{10}(A + 0.12AB + 1.7B),\quad A = \ln\frac{0.62}{P_{fa}},\ B = \ln\frac{P_d}{1-P_d}

    (usually quoted within 0.2 dB of the exact curve for :math:`0.1 \le P_d \le 0.9`,
    :math:`10^{-7} \le P_{fa} \le 10^{-3}`; against :func:`nonfluctuating_pd` we measure
    at most 0.08 dB for :math:`P_d \ge 0.5`, but 4.1 dB low at :math:`P_d = 0.1`,
    :math:`P_{fa} = 10^{-3}`, and 1.2 dB low at :math:`P_{fa} = 10^{-5}`)."""
    pd, pfa = _probability(pd, "pd"), _probability(pfa, "pfa")
    a, c, n = _albersheim_terms(pfa, n)
    b = np.log(pd / (1.0 - pd))
    z = a + 0.12 * a * b + 1.7 * b
    if np.any(z <= 0):
        raise InputError("Albersheim's equation has no value there (A + 0.12AB + 1.7B <= 0)")
    return _out(-5.0 * np.log10(n) + c * np.log10(z))


def albersheim_pd(snr_db, pfa, n=1):
    """The exact inverse of :func:`albersheim_snr`: the :math:`P_d` at which Albersheim's
    equation gives ``snr_db`` (B solved in closed form, :math:`P_d = 1/(1+e^{-B})`)."""
    pfa = _probability(pfa, "pfa")
    snr_db = np.asarray(snr_db, float)
    a, c, n = _albersheim_terms(pfa, n)
    z = 10.0 ** ((snr_db + 5.0 * np.log10(n)) / c)
    return _out(special.expit((z - a) / (0.12 * a + 1.7)))


_PD = {"swerling1": swerling1_pd, "nonfluctuating": nonfluctuating_pd, "north": north_pd,
       "albersheim": albersheim_pd}


def required_snr(pd, pfa, model="nonfluctuating"):
    """SNR (dB) at which a single-look model reaches ``pd`` (a root of its curve)."""
    if model not in _PD:
        raise InputError(f"model must be one of {sorted(_PD)}, got {model!r}")
    if model == "albersheim":
        return float(albersheim_snr(pd, pfa))
    if model == "swerling1":  # closed form: S = ln Pfa / ln Pd - 1
        return float(10 * np.log10(np.log(_probability(pfa, "pfa")) / np.log(_probability(pd, "pd")) - 1))
    _probability(pd, "pd")
    return float(brentq(lambda s: float(_PD[model](s, pfa)) - pd, -30.0, 60.0, xtol=1e-13, rtol=1e-15))
