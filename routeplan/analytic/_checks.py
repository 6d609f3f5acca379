"""Input validation shared by the closed-form solutions (validate once, name the field)."""

from __future__ import annotations

import math

__all__ = ["check_positive", "check_angle", "check_real"]


def check_real(value, name):
    """``value`` as a finite float, else ValueError naming ``name``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x


def check_positive(value, name):
    """``value`` as a finite float > 0, else ValueError naming ``name``."""
    x = check_real(value, name)
    if x <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return x


def check_angle(value, name, lo, hi, lo_open=False, hi_open=False):
    """``value`` (radians) within [lo, hi] (open ends on request), else ValueError."""
    x = check_real(value, name)
    if x < lo or x > hi or (lo_open and x == lo) or (hi_open and x == hi):
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        raise ValueError(f"{name} must be in {lb}{lo:.6g}, {hi:.6g}{rb} radians, got {value!r}")
    return x
