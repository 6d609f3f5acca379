"""Route exports: JSON (the CLI contract), GeoJSON and CSV.

Coordinates are written in scenario units as they are; GeoJSON readers that assume
longitude/latitude will place a planar scenario somewhere off Africa, which is harmless
for viewing in planar tools.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np


__all__ = ["to_json", "to_geojson", "to_csv", "write_export", "cumulative_profile", "jsonable"]


def jsonable(obj):
    """JSON-safe copy: numpy scalars to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def to_json(result, indent=2):
    """The ``routeplan plan --json`` object (the contract of docs/architecture.md) as a string.

    Indented, with one ``[x, y]`` waypoint per line.
    """
    data = jsonable(result.to_dict())
    points = data["waypoints"]
    marker = "__WAYPOINTS__"
    data["waypoints"] = marker
    text = json.dumps(data, indent=indent, allow_nan=False)
    pad = " " * (2 * indent)
    rows = (",\n" + pad).join(json.dumps(p) for p in points)
    return text.replace(json.dumps(marker), "[\n" + pad + rows + "\n" + " " * indent + "]", 1)


def cumulative_profile(result, scenario):
    """Cumulative length and exact cumulative exposure at every waypoint.

    Returns
    -------
    length, exposure : ndarray, shape (M,)
    """
    return _profile(result, scenario)[1:]


def _profile(result, scenario):
    """Points, cumulative length and exact cumulative exposure of the route: its
    waypoints, or a flyable route's arcs sampled every R/8 (exact exposure per piece)."""
    if result.flight is not None:
        return result.flight.profile(scenario, result.flight.radius / 8)
    wp = result.waypoints
    seg_len = np.hypot(*np.diff(wp, axis=0).T)
    if scenario.threats:
        seg_exp = scenario.exposure_field.segment_exposure(wp[:-1], wp[1:])
    else:
        seg_exp = np.zeros(len(seg_len))
    return wp, np.concatenate([[0.0], np.cumsum(seg_len)]), np.concatenate([[0.0], np.cumsum(seg_exp)])


def route_points(result):
    """The route's points: its waypoints, or a flyable route's arcs sampled every R/8
    (the points of :func:`cumulative_profile`)."""
    if result.flight is None:
        return result.waypoints
    return result.flight.profile(([], [], []), result.flight.radius / 8)[0]


def to_geojson(result, scenario=None):
    """A GeoJSON FeatureCollection with the route as a LineString.

    Properties: scenario, method, status, exposure, length, objective.
    """
    props = {"scenario": result.scenario, "method": result.method, "status": result.status.name.lower(),
             "exposure": result.exposure, "length": result.length, "objective": result.objective}
    if result.flight is not None:
        props["turn_radius"] = result.flight.radius
    feature = {"type": "Feature", "geometry": {"type": "LineString", "coordinates": route_points(result).tolist()},
               "properties": props}
    return json.dumps(jsonable({"type": "FeatureCollection", "features": [feature]}), indent=2)


def to_csv(result, scenario):
    """CSV with columns x, y, cumulative_length, cumulative_exposure (one row per waypoint)."""
    points, length, exposure = _profile(result, scenario)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["x", "y", "cumulative_length", "cumulative_exposure"])
    for (x, y), ln, ex in zip(points, length, exposure):
        w.writerow([repr(float(x)), repr(float(y)), repr(float(ln)), repr(float(ex))])
    return buf.getvalue()


def write_export(result, scenario, path):
    """Write ``path`` as GeoJSON (``.geojson``/``.json``) or CSV (``.csv``), by suffix."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in (".geojson", ".json"):
        text = to_geojson(result, scenario)
    elif suffix == ".csv":
        text = to_csv(result, scenario)
    else:
        raise ValueError(f"cannot export to {path.name!r}: use a .geojson or .csv file name")
    path.write_text(text, encoding="utf-8")
    return path
