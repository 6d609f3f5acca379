"""Threats, no-fly zones and keep-out discs read from KML and GeoJSON files.

A scenario may give ``threats: {file: sites.kml}`` or ``no_fly: {file: zones.geojson}``
instead of a list (paths relative to the scenario file), and ``routeplan import FILE
--out scenario.yaml`` writes the entries as YAML. The features become schema-version-2
entries with geographic positions:

* a **Point** is a threat, its id the feature's name (KML) or ``id``/``name`` property
  (GeoJSON); ``kind``, ``power``, ``elevation``, ``max_range``, ``min_range``,
  ``keep_out`` (scenario units) or ``elevation_m``, ``max_range_m``, ``keep_out_m``
  (metres) come from its ExtendedData / properties;
* a **Polygon** (outer ring; holes are refused) is a no-fly zone;
* a **LineString** (a route, a range ring: what routeplan's own exports hold besides) is
  skipped; any other geometry is refused.

GeoJSON is read with the standard library (RFC 7946: positions are [lon, lat]); KML with
fastkml (extra ``[mission]``). A feature that cannot be read is reported by file and
feature (its name and index): :class:`FeatureError`.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

from ..errors import InputError

__all__ = ["read_features", "FeatureError", "THREAT_PROPERTIES"]

THREAT_PROPERTIES = ("kind", "power", "elevation", "max_range", "min_range", "keep_out")
_METRES = {"elevation_m": "elevation", "max_range_m": "max_range", "min_range_m": "min_range",
           "keep_out_m": "keep_out"}


class FeatureError(InputError):
    """A feature of an imported file could not be read (the message names both)."""


def _number(value, what):
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{what} must be finite, got {value!r}")
    return x


def _lat_lon(lon, lat, what="position"):
    lon, lat = _number(lon, f"{what} longitude"), _number(lat, f"{what} latitude")
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise ValueError(f"{what} ({lon}, {lat}) is not a longitude, latitude pair (axis order is lon, lat)")
    return {"lat": lat, "lon": lon}


def _threat(name, props, lon, lat, units_m):
    entry = {"id": str(name), "position": _lat_lon(lon, lat)}
    for key in THREAT_PROPERTIES:
        if props.get(key) not in (None, ""):
            entry[key] = props[key] if key == "kind" else _number(props[key], key)
    for key, target in _METRES.items():
        if props.get(key) not in (None, ""):
            entry[target] = _number(props[key], key) / units_m
    if entry.get("kind", "radar") not in ("radar", "passive"):
        raise ValueError(f"kind must be radar or passive, got {entry['kind']!r}")
    return entry


def _zone(name, ring):
    pts = [_lat_lon(x, y, "vertex") for x, y, *_ in ring]
    if len(pts) > 1 and pts[0] == pts[-1]:
        pts = pts[:-1]
    if len(pts) < 3:
        raise ValueError(f"a no-fly polygon needs at least 3 vertices, got {len(pts)}")
    return {"id": str(name), "polygon": pts}


def _geojson(path, units_m):
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise FeatureError(f"{path}: cannot read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise FeatureError(f"{path}:{exc.lineno}:{exc.colno}: not JSON: {exc.msg}") from None
    feats = doc.get("features") if isinstance(doc, dict) and doc.get("type") == "FeatureCollection" else None
    if feats is None:
        feats = [doc] if isinstance(doc, dict) and doc.get("type") == "Feature" else None
    if feats is None:
        raise FeatureError(f"{path}: a GeoJSON FeatureCollection or Feature is needed")
    threats, zones = [], []
    for i, f in enumerate(feats):
        props = (f.get("properties") or {}) if isinstance(f, dict) else {}
        name = props.get("id", props.get("name", f"feature-{i}"))
        try:
            geom = f.get("geometry") or {}
            kind, coords = geom.get("type"), geom.get("coordinates")
            if kind == "Point":
                threats.append(_threat(name, props, *coords[:2], units_m))
            elif kind == "Polygon":
                if len(coords) > 1:
                    raise ValueError("polygons with holes are not supported as no-fly zones")
                zones.append(_zone(name, coords[0]))
            elif kind in ("LineString", "MultiLineString"):
                continue
            else:
                raise ValueError(f"geometry {kind!r} is neither a Point (threat) nor a Polygon (no-fly zone)")
        except (ValueError, TypeError, AttributeError, IndexError) as exc:
            raise FeatureError(f"{path}: feature {name!r} (features[{i}]): {exc}") from None
    return threats, zones


def _kml(path, units_m):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            from fastkml import KML, Placemark
            from fastkml.utils import find_all
    except ImportError:  # pragma: no cover - the extra is absent
        raise FeatureError(f"{path}: reading KML needs fastkml: pip install 'routeplan[mission]'") from None
    try:
        doc = KML.parse(str(path), strict=False)
    except Exception as exc:  # fastkml and lxml raise many kinds of parse errors
        raise FeatureError(f"{path}: not a readable KML file: {exc}") from None
    threats, zones = [], []
    for i, pm in enumerate(find_all(doc, of_type=Placemark)):
        name = pm.name or f"placemark-{i}"
        try:
            props = {}
            if pm.extended_data is not None:
                props = {d.name: d.value for d in pm.extended_data.elements if getattr(d, "name", None)}
            geom = pm.geometry
            kind = getattr(geom, "geom_type", None)
            if kind == "Point":
                threats.append(_threat(name, props, geom.x, geom.y, units_m))
            elif kind == "Polygon":
                if list(geom.interiors):
                    raise ValueError("polygons with holes are not supported as no-fly zones")
                zones.append(_zone(name, list(geom.exterior.coords)))
            elif kind in ("LineString", "LinearRing"):
                continue
            else:
                raise ValueError(f"geometry {kind!r} is neither a Point (threat) nor a Polygon (no-fly zone)")
        except (ValueError, TypeError, AttributeError) as exc:
            raise FeatureError(f"{path}: feature {name!r} (placemark {i}): {exc}") from None
    return threats, zones


def read_features(path, units="m"):
    """Threat and no-fly entries (schema version 2, lat/lon) of a KML or GeoJSON file.

    Parameters
    ----------
    path : str or Path
    units : {"m", "km", "nmi"} or None
        The scenario's length unit, for properties given in metres (``*_m``).

    Returns
    -------
    threats, no_fly : list of dict
    """
    from ..core.geo import unit_metres

    path = Path(path)
    if not path.is_file():
        raise FeatureError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix in (".geojson", ".json"):
        threats, zones = _geojson(path, unit_metres(units))
    elif suffix == ".kml":
        threats, zones = _kml(path, unit_metres(units))
    else:
        raise FeatureError(f"{path}: import reads .kml, .geojson or .json files")
    if not threats and not zones:
        hint = " (is the KML namespace http://www.opengis.net/kml/2.2 declared?)" if suffix == ".kml" else ""
        raise FeatureError(f"{path}: no point (threat) or polygon (no-fly zone) found{hint}")
    return threats, zones
