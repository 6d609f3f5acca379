"""Route exports: JSON (the CLI contract), GeoJSON and CSV.

A geographic scenario (positions given as lat/lon, :mod:`routeplan.io.geodoc`) is
exported in longitude/latitude (GeoJSON's axis order, RFC 7946 §3.1.1) with the
altitude in metres as the third coordinate; CSV gains ``lat`` and ``lon`` columns. A
planar scenario is written in its own units as it is (GeoJSON readers that assume
longitude/latitude will place it somewhere off Africa, harmless in planar tools).
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from .common import frame_of, jsonable, route_points


__all__ = ["to_json", "to_geojson", "to_csv", "write_export", "cumulative_profile", "jsonable", "frame_of",
           "route_points", "EXPORT_SUFFIXES"]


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


def _lon_lat(frame, points, alt_m):
    """[lon, lat, alt] rows (GeoJSON order) of plane points."""
    ll = frame.points_to_geo(points)
    return [[float(lon), float(lat), alt_m] for lat, lon in ll]


def to_geojson(result, scenario=None):
    """A GeoJSON FeatureCollection with the route as a LineString.

    Properties: scenario, method, status, exposure, length, objective (and the detection
    probability when the threats have detection models). A geographic route is written
    as [lon, lat, altitude in metres], with each threat as a Point feature (its id,
    kind, power, ranges, keep-out, exposure and detection probability) and each no-fly
    zone as a Polygon.
    """
    props = {"scenario": result.scenario, "method": result.method, "status": result.status.name.lower(),
             "exposure": result.exposure, "length": result.length, "objective": result.objective}
    if result.detection_probability is not None:
        props["detection_probability"] = result.detection_probability
    if result.flight is not None:
        props["turn_radius"] = result.flight.radius
    frame = frame_of(result, scenario)
    pts = route_points(result)
    features = []
    if frame is None:
        coords = pts.tolist()
    else:
        alt_m = float(result.geo["altitude"]) * frame.scale if result.geo else 0.0
        coords = _lon_lat(frame, pts, alt_m)
        props.update(units=frame.units, altitude_m=alt_m, crs=frame.to_dict())
        for t in (scenario.threats if scenario is not None else ()):
            (lon, lat, _), = _lon_lat(frame, [t.position], 0.0)
            tp = {"id": t.id, "kind": t.kind, "power": t.power, "elevation_m": t.elevation * frame.scale,
                  "max_range": t.max_range, "min_range": t.min_range, "keep_out": t.keep_out,
                  "exposure": result.per_threat_exposure.get(t.id)}
            if t.id in result.per_threat_detection_probability:
                tp["detection_probability"] = result.per_threat_detection_probability[t.id]
            features.append({"type": "Feature", "geometry": {"type": "Point", "coordinates": [lon, lat]},
                             "properties": tp})
        for z in (scenario.no_fly if scenario is not None else ()):
            ring = _lon_lat(frame, z.polygon, 0.0)
            ring = [p[:2] for p in ring] + ([ring[0][:2]] if ring[0] != ring[-1] else [])
            features.append({"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [ring]},
                             "properties": {"id": z.id, "role": "no-fly zone"}})
    route = {"type": "Feature", "geometry": {"type": "LineString", "coordinates": coords}, "properties": props}
    return json.dumps(jsonable({"type": "FeatureCollection", "features": [route] + features}), indent=2)


def to_csv(result, scenario):
    """CSV with columns x, y, cumulative_length, cumulative_exposure (one row per waypoint);
    a geographic scenario adds lat, lon (degrees)."""
    points, length, exposure = _profile(result, scenario)
    frame = frame_of(result, scenario)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["x", "y"] + (["lat", "lon"] if frame is not None else []) + ["cumulative_length",
                                                                             "cumulative_exposure"])
    geo = frame.points_to_geo(points) if frame is not None else [()] * len(points)
    for (x, y), ll, ln, ex in zip(points, geo, length, exposure):
        w.writerow([repr(float(v)) for v in (x, y, *ll, ln, ex)])
    return buf.getvalue()


EXPORT_SUFFIXES = (".geojson", ".json", ".csv", ".plan", ".waypoints", ".kml", ".gpx")
"""File name suffixes :func:`write_export` writes."""


def write_export(result, scenario, path):
    """Write ``path`` by its suffix: GeoJSON (``.geojson``/``.json``), CSV (``.csv``), or a
    mission file of :mod:`routeplan.io.mission` (``.plan``, ``.waypoints``, ``.kml``,
    ``.gpx``; geographic scenarios)."""
    from . import mission

    path = Path(path)
    suffix = path.suffix.lower()
    writers = {".geojson": to_geojson, ".json": to_geojson, ".csv": to_csv, ".plan": mission.to_qgc_plan,
               ".waypoints": mission.to_qgc_waypoints, ".kml": mission.to_kml, ".gpx": mission.to_gpx}
    if suffix not in writers:
        raise ValueError(f"cannot export to {path.name!r}: use one of {', '.join(EXPORT_SUFFIXES)}")
    path.write_text(writers[suffix](result, scenario), encoding="utf-8")
    return path
