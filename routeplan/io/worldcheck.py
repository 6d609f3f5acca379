"""Cross-field checks of schema version 2: what one field says about another.

Version 2 adds units, geographic positions (:mod:`routeplan.io.geodoc`), the route's
``altitude``, per-threat ``elevation``, ``min_range``/``max_range`` and ``detection``,
the ``objective`` and ``constraints.max_detection_probability``. A file that says
``version: 1`` may not use them; a file without ``version`` may. Each problem is a
``(path, message)`` pair for the loader to place at its ``FILE:LINE:COL``.
"""

from __future__ import annotations

__all__ = ["version_issues", "world_issues", "V2_KEYS", "V2_THREAT_KEYS"]

V2_KEYS = ("units", "crs", "altitude", "objective", "terrain")
V2_THREAT_KEYS = ("elevation", "max_range", "min_range", "detection")
_CALIBRATION = ("detection_range", "probability", "dwell")


def _items(doc, key):
    items = doc.get(key)
    return [(i, it) for i, it in enumerate(items) if isinstance(it, dict)] if isinstance(items, list) else []


def version_issues(doc):
    """Version-2 fields in a file that declares ``version: 1``."""
    if doc.get("version") != 1:
        return []
    need = "needs schema version 2 (write version: 2)"
    out = [((key,), f"{key} {need}") for key in V2_KEYS if key in doc]
    for i, t in _items(doc, "threats"):
        out += [(("threats", i, key), f"{key} {need}") for key in V2_THREAT_KEYS if key in t]
        if isinstance(t.get("position"), dict):
            out.append((("threats", i, "position"), f"a geographic position {need}"))
    for key in ("start", "goal"):
        if isinstance(doc.get(key), dict):
            out.append(((key,), f"a geographic position {need}"))
    if isinstance(doc.get("bounds"), dict):
        out.append((("bounds",), f"geographic bounds {need}"))
    cons = doc.get("constraints")
    if isinstance(cons, dict) and "max_detection_probability" in cons:
        out.append((("constraints", "max_detection_probability"), f"max_detection_probability {need}"))
    return out


def _number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _threat_issues(i, t):
    out = []
    lo, hi = t.get("min_range"), t.get("max_range")
    if _number(lo) and _number(hi) and not lo < hi:
        out.append((("threats", i, "min_range"), f"min_range {lo:g} must be below max_range {hi:g}"))
    det = t.get("detection")
    if isinstance(det, dict):
        given = [k for k in _CALIBRATION if det.get(k) is not None]
        if given and len(given) < len(_CALIBRATION):
            missing = [k for k in _CALIBRATION if k not in given]
            out.append((("threats", i, "detection"), "a calibration needs detection_range, probability and dwell "
                                                     f"(missing {', '.join(missing)})"))
        if given and det.get("rate_scale") is not None:
            out.append((("threats", i, "detection", "rate_scale"), "give rate_scale or a calibration "
                                                                   "(detection_range, probability, dwell), not both"))
        if len(given) == len(_CALIBRATION) and "power" in t:
            out.append((("threats", i, "power"), "the detection calibration sets the power: give one or the other"))
    return out


def world_issues(doc):
    """Range intervals, detection calibrations, and what the objective and the detection
    constraint need."""
    out = []
    threats = _items(doc, "threats")
    for i, t in threats:
        out += _threat_issues(i, t)
    cons = doc.get("constraints") if isinstance(doc.get("constraints"), dict) else {}
    wants = []
    if doc.get("objective") == "detection":
        wants.append("objective 'detection'")
    if cons.get("max_detection_probability") is not None:
        wants.append("max_detection_probability")
        for key in ("max_length", "length_price"):
            if cons.get(key) is not None:
                out.append((("constraints", key), f"max_detection_probability finds its own length price: "
                                                  f"give it without {key}"))
    if wants:
        for i, t in threats:
            if t.get("detection") is None:
                out.append((("threats", i), f"{' and '.join(wants)} needs a detection model on every threat "
                                            f"(threat {t.get('id')!r} has none)"))
    return out
