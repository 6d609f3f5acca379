"""Geographic positions in a scenario document → the local plane (schema version 2).

Any position of a scenario (a threat's ``position``, ``start``, ``goal``, a vehicle's
``start``, a no-fly vertex) may be written ``{lat: …, lon: …}`` in degrees instead of
``[x, y]``; ``bounds`` may be ``{south, west, north, east}``. All positions of one file
use one form. The document is projected once onto the local azimuthal-equidistant
plane of :class:`~routeplan.core.geo.LocalFrame` (origin ``crs.origin``, default the
centroid of the positions, in the file's ``units``, default metres), and every later
check and stage sees ``[x, y]``. Problems are ``(path, message)`` pairs for the loader
to place at their ``FILE:LINE:COL``.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from ..core.geo import UNITS, LocalFrame, centroid
from ..errors import InputError

__all__ = ["project_document", "position_paths"]

_LAT_LON = ("lat", "lon")
_BOX = ("south", "west", "north", "east")


def position_paths(doc):
    """Every position field of the document: ``(path tuple, value)`` pairs."""
    out = []
    for key in ("start", "goal"):
        if key in doc:
            out.append(((key,), doc[key]))
    for key, field in (("threats", "position"), ("vehicles", "start")):
        items = doc.get(key)
        if isinstance(items, list):
            out += [((key, i, field), it[field]) for i, it in enumerate(items)
                    if isinstance(it, dict) and field in it]
    zones = doc.get("no_fly")
    if isinstance(zones, list):
        for i, z in enumerate(zones):
            poly = z.get("polygon") if isinstance(z, dict) else None
            if isinstance(poly, list):
                out += [(("no_fly", i, "polygon", j), v) for j, v in enumerate(poly)]
    return out


def _number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _geo_point(path, value, issues):
    """(lat, lon) of a ``{lat, lon}`` mapping, or None with its problems recorded."""
    extra = [k for k in value if k not in _LAT_LON]
    for k in extra:
        issues.append((path + (k,), "unknown key (a geographic position is {lat: ..., lon: ...})"))
    missing = [k for k in _LAT_LON if k not in value]
    for k in missing:
        issues.append((path, f"a geographic position needs {k}"))
    if extra or missing:
        return None
    lat, lon = value["lat"], value["lon"]
    ok = True
    if not (_number(lat) and -90 <= lat <= 90):
        issues.append((path + ("lat",), f"latitude must be a number in [-90, 90], got {lat!r}"))
        ok = False
    if not (_number(lon) and -180 <= lon <= 180):
        issues.append((path + ("lon",), f"longitude must be a number in [-180, 180], got {lon!r}"))
        ok = False
    return (float(lat), float(lon)) if ok else None


def _box(value, issues):
    """(south, west, north, east) of a geographic ``bounds`` mapping, or None."""
    extra = [k for k in value if k not in _BOX]
    for k in extra:
        issues.append((("bounds", k), "unknown key (geographic bounds are {south, west, north, east})"))
    missing = [k for k in _BOX if k not in value]
    if missing:
        issues.append((("bounds",), f"geographic bounds need {', '.join(missing)}"))
    if extra or missing:
        return None
    box = [value[k] for k in _BOX]
    for k, v, lim in zip(_BOX, box, (90, 180, 90, 180)):
        if not (_number(v) and -lim <= v <= lim):
            issues.append((("bounds", k), f"{k} must be a number in [-{lim}, {lim}], got {v!r}"))
            return None
    if not (box[0] < box[2] and box[1] < box[3]):
        issues.append((("bounds",), f"geographic bounds need south < north and west < east, got {box}"))
        return None
    return tuple(float(v) for v in box)


def _origin(doc, points, issues):
    crs = doc.get("crs")
    if crs is None:
        return centroid(points) if points else None
    if not isinstance(crs, dict) or set(crs) - {"origin"}:
        bad = [k for k in crs if k != "origin"] if isinstance(crs, dict) else []
        for k in bad:
            issues.append((("crs", k), "unknown key (crs is {origin: [lat, lon]})"))
        if not bad:
            issues.append((("crs",), "crs must be {origin: [lat, lon]}"))
        return None
    o = crs.get("origin")
    if not (isinstance(o, list) and len(o) == 2 and all(_number(v) for v in o)):
        issues.append((("crs", "origin"), f"origin must be [lat, lon] in degrees, got {o!r}"))
        return None
    if not (-90 <= o[0] <= 90 and -180 <= o[1] <= 180):
        issues.append((("crs", "origin"), f"origin must be [lat, lon] with |lat| <= 90 and |lon| <= 180, got {o!r}"))
        return None
    return float(o[0]), float(o[1])


def _set(doc, path, value):
    node = doc
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value


def project_document(doc):
    """The document with every geographic position projected to ``[x, y]``.

    Returns
    -------
    doc : dict
        A plain copy (or ``doc`` itself when nothing is geographic and no ``crs``).
    frame : LocalFrame or None
    issues : list of (tuple, str)
        Mixed forms, latitudes out of range, malformed ``crs``.
    """
    issues = []
    found = position_paths(doc)
    geo = [(p, v) for p, v in found if isinstance(v, dict)]
    flat = [(p, v) for p, v in found if not isinstance(v, dict)]
    box = doc.get("bounds")
    geo_box = isinstance(box, dict)
    if geo and flat:
        minority = flat if len(flat) <= len(geo) else geo
        for p, _ in minority:
            issues.append((p, "mixed position forms: write every position as [x, y] or every one as {lat, lon}"))
        return doc, None, issues
    if geo_box and flat:
        issues.append((("bounds",), "geographic bounds {south, west, north, east} need geographic positions"))
        return doc, None, issues
    if isinstance(box, list) and geo:
        issues.append((("bounds",), "bounds of a geographic scenario are {south, west, north, east}"))
        return doc, None, issues
    if not geo and doc.get("crs") is None:
        return doc, None, issues
    units = doc.get("units") or "m"
    if units not in UNITS:
        return doc, None, issues  # the schema reports it
    points = {p: q for p, v in geo if (q := _geo_point(p, v, issues)) is not None}
    lat_lon = _box(box, issues) if geo_box else None
    origin = _origin(doc, list(points.values()), issues)
    if issues or origin is None:
        return doc, None, issues
    try:
        frame = LocalFrame(origin, units)
    except InputError as exc:
        return doc, None, [(("crs",), str(exc))]
    out = copy.deepcopy(_plain(doc))
    if points:
        ll = np.array(list(points.values()))
        x, y = frame.to_local(ll[:, 0], ll[:, 1])
        for path, xi, yi in zip(points, np.atleast_1d(x), np.atleast_1d(y)):
            _set(out, path, [float(xi), float(yi)])
    if lat_lon is not None:
        out["bounds"] = _projected_box(frame, lat_lon)
    return out, frame, issues


def _projected_box(frame, box, n=65):
    """The local box around a projected lat/lon rectangle (its edges sampled)."""
    s, w, nn, e = box
    t = np.linspace(0.0, 1.0, n)
    lat = np.concatenate([np.full(n, s), np.full(n, nn), s + (nn - s) * t, s + (nn - s) * t])
    lon = np.concatenate([w + (e - w) * t, w + (e - w) * t, np.full(n, w), np.full(n, e)])
    x, y = frame.to_local(lat, lon)
    return [float(x.min()), float(y.min()), float(x.max()), float(y.max())]


def _plain(node):
    """ruamel containers as plain dicts and lists (positions are read from the original)."""
    if isinstance(node, dict):
        return {k: _plain(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_plain(v) for v in node]
    return node
