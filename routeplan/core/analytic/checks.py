"""Input validation shared by the closed-form solutions (validate once, name the field)."""

from __future__ import annotations

import math

from ...errors import InputError

__all__ = ["check_positive", "check_angle", "check_real"]


def check_real(value, name):
    """``value`` as a finite float, else InputError naming ``name``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(x):
        raise InputError(f"{name} must be finite, got {value!r}")
    return x


POSITIVE_RANGE = (1e-100, 1e100)
"""Ranges (and other positive lengths) accepted by the closed forms: their costs go as
the inverse cube of a range, which stays within double precision here."""


def check_positive(value, name, lo=POSITIVE_RANGE[0], hi=POSITIVE_RANGE[1]):
    """``value`` as a finite float in [lo, hi] (> 0), else InputError naming ``name``."""
    x = check_real(value, name)
    if x <= 0.0:
        raise InputError(f"{name} must be > 0, got {value!r}")
    if not lo <= x <= hi:
        raise InputError(f"{name} must be within [{lo:g}, {hi:g}], where the closed forms stay within double "
                         f"precision, got {value!r}")
    return x


def check_angle(value, name, lo, hi, lo_open=False, hi_open=False):
    """``value`` (radians) within [lo, hi] (open ends on request), else InputError."""
    x = check_real(value, name)
    if x < lo or x > hi or (lo_open and x == lo) or (hi_open and x == hi):
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        raise InputError(f"{name} must be in {lb}{lo:.6g}, {hi:.6g}{rb} radians, got {value!r}")
    return x
