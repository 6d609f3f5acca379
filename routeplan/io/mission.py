"""Mission files: the planned route for ground-control software and GIS.

Every format here is geographic, so the scenario must be too (positions as lat/lon, or
``[x, y]`` with a ``crs`` origin, :mod:`routeplan.io.geodoc`). Altitudes are the
route's altitude in metres above the reference of the sites' elevations (mean sea level
for a DEM), declared as such in each format:

* ``.plan`` — QGroundControl's plan file (JSON, file version 1, mission version 2):
  one ``SimpleItem`` MAV_CMD_NAV_WAYPOINT (16) per route point in MAV_FRAME_GLOBAL (0,
  altitude AMSL; ``AltitudeMode`` 1, ``globalPlanAltitudeMode`` 2), latitude and
  longitude in ``params[4]`` and ``params[5]``, the altitude in ``params[6]``; the start
  as the planned home position; no-fly polygons and keep-out discs as *exclusion*
  geofences (``inclusion: false``; circle radii in metres). The format has no comment
  field: the route's exposure, length and detection probability travel in the
  scenario-level ``routeplan`` object, which QGroundControl ignores.
* ``.waypoints`` — the MAVLink plain-text mission, ``QGC WPL 110``: tab-separated, item 0
  the home position, each item ``index, current, frame, command, p1..p4, lat, lon, alt,
  autocontinue``.
* ``.kml`` — through fastkml: the route as a LineString at ``absolute`` altitude, no-fly
  zones and keep-out discs as polygons, threats as placemarks with their range rings;
  styled; per-threat exposure in each placemark's ExtendedData.
* ``.gpx`` — through gpxpy: the route as a GPX route (``rte``) and as waypoints, each
  with its elevation in metres.

fastkml and gpxpy come with the ``[mission]`` extra.
"""

from __future__ import annotations

import json
import math

import numpy as np

from ..errors import InputError
from .common import frame_of, jsonable, route_points

__all__ = ["to_qgc_plan", "to_qgc_waypoints", "to_kml", "to_gpx", "MISSION_SUFFIXES", "MAV_CMD_NAV_WAYPOINT",
           "MAV_FRAME_GLOBAL", "MAV_CMD_NAV_LAND"]

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LAND = 21
MAV_FRAME_GLOBAL = 0
"""MAVLink's frame of latitude, longitude and altitude above mean sea level."""
MISSION_SUFFIXES = (".plan", ".waypoints", ".kml", ".gpx")


def _geo(result, scenario):
    frame = frame_of(result, scenario)
    if frame is None:
        raise InputError("mission files are geographic: give the scenario's positions as {lat, lon} or a "
                         "crs origin (docs/real_world.md)")
    return frame


def _route_ll(result, scenario):
    """(K, 2) lat/lon of the route's points and its altitude in metres."""
    frame = _geo(result, scenario)
    return frame.points_to_geo(route_points(result)), float(scenario.altitude) * frame.scale, frame


def _zones_ll(scenario, frame):
    """No-fly polygons as lat/lon rings (closed rings without the repeated vertex)."""
    out = []
    for z in scenario.no_fly:
        ring = np.asarray(z.polygon, float)
        if len(ring) > 1 and np.array_equal(ring[0], ring[-1]):
            ring = ring[:-1]
        out.append((z.id, frame.points_to_geo(ring)))
    return out


def _circles_ll(scenario, frame):
    """Keep-out discs: (id, [lat, lon] of the centre, radius in metres)."""
    return [(t.id, frame.points_to_geo([t.position])[0], float(t.keep_out) * frame.scale)
            for t in scenario.threats if t.keep_out]


def _summary(result):
    out = {"scenario": result.scenario, "method": result.method, "status": result.status.name.lower(),
           "exposure": result.exposure, "length": result.length, "objective": result.objective}
    if result.detection_probability is not None:
        out["detection_probability"] = result.detection_probability
    return out


def to_qgc_plan(result, scenario, cruise_speed=15.0):
    """The route as a QGroundControl ``.plan`` file (a JSON string); see the module notes."""
    ll, alt_m, frame = _route_ll(result, scenario)
    items = []
    for i, (lat, lon) in enumerate(ll[1:], start=1):
        items.append({"AMSLAltAboveTerrain": None, "Altitude": alt_m, "AltitudeMode": 1, "autoContinue": True,
                      "command": MAV_CMD_NAV_WAYPOINT, "doJumpId": i, "frame": MAV_FRAME_GLOBAL,
                      "params": [0, 0, 0, None, float(lat), float(lon), alt_m], "type": "SimpleItem"})
    fence = {
        "circles": [{"circle": {"center": [float(c[0]), float(c[1])], "radius": r}, "inclusion": False,
                     "version": 1} for _, c, r in _circles_ll(scenario, frame)],
        "polygons": [{"inclusion": False, "polygon": [[float(a), float(b)] for a, b in ring], "version": 1}
                     for _, ring in _zones_ll(scenario, frame)],
        "version": 2,
    }
    plan = {
        "fileType": "Plan",
        "geoFence": fence,
        "groundStation": "routeplan",
        "mission": {"cruiseSpeed": float(cruise_speed), "firmwareType": 12, "globalPlanAltitudeMode": 2,
                    "hoverSpeed": 5, "items": items,
                    "plannedHomePosition": [float(ll[0][0]), float(ll[0][1]), alt_m], "vehicleType": 1,
                    "version": 2},
        "rallyPoints": {"points": [], "version": 2},
        "routeplan": _summary(result),
        "version": 1,
    }
    return json.dumps(jsonable(plan), indent=2)


def to_qgc_waypoints(result, scenario):
    """The route as a MAVLink plain-text mission, ``QGC WPL 110`` (item 0: home)."""
    ll, alt_m, _ = _route_ll(result, scenario)
    rows = ["QGC WPL 110"]
    for i, (lat, lon) in enumerate(ll):
        current = 1 if i == 0 else 0
        rows.append("\t".join([str(i), str(current), str(MAV_FRAME_GLOBAL), str(MAV_CMD_NAV_WAYPOINT), "0", "0", "0",
                               "0", repr(float(lat)), repr(float(lon)), repr(alt_m), "1"]))
    return "\n".join(rows) + "\n"


def _need(module, extra="mission"):
    try:
        return __import__(module)
    except ImportError:  # pragma: no cover - the extra is absent
        raise InputError(f"this export needs {module}: pip install 'routeplan[{extra}]'") from None


def _ring(center_ll, radius_m, n=72):
    """A circle of ``radius_m`` metres about (lat, lon) as geodesic points [lon, lat]."""
    from pyproj import Geod

    az = np.linspace(0.0, 360.0, n, endpoint=False)
    lon, lat, _ = Geod(ellps="WGS84").fwd(np.full(n, center_ll[1]), np.full(n, center_ll[0]), az,
                                          np.full(n, radius_m))
    return [(float(a), float(b)) for a, b in zip(lon, lat)]


def to_kml(result, scenario):
    """The route, zones, keep-out discs and threats (with range rings) as KML (a string)."""
    _need("fastkml")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # fastkml: no lxml, no pretty printing
        from fastkml import KML, Data, Document, ExtendedData, Folder, LineStyle, Placemark, PolyStyle, Style
        from fastkml.enums import AltitudeMode
        from fastkml.geometry import LineString, Point, Polygon
        from fastkml.styles import IconStyle, StyleUrl
        from pygeoif import geometry as geo
    ll, alt_m, frame = _route_ll(result, scenario)
    styles = [Style(id="route", styles=[LineStyle(color="ff00aa00", width=3)]),
              Style(id="zone", styles=[LineStyle(color="ff0000ff", width=2), PolyStyle(color="400000ff")]),
              Style(id="ring", styles=[LineStyle(color="ff2727d6", width=1), PolyStyle(fill=False)]),
              Style(id="threat", styles=[IconStyle(color="ff2727d6", scale=1.1)])]
    summary = _summary(result)
    route = Placemark(
        name=f"{result.scenario}: {result.method} route", style_url=StyleUrl(url="#route"),
        description=f"exposure {result.exposure:.10g}, length {result.length:.10g} {scenario.units or ''}",
        extended_data=ExtendedData(elements=[Data(name=k, value=str(v)) for k, v in summary.items()]),
        kml_geometry=LineString(altitude_mode=AltitudeMode.absolute,
                                geometry=geo.LineString([(float(b), float(a), alt_m) for a, b in ll])))
    zones = [Placemark(name=zid, style_url=StyleUrl(url="#zone"), description="no-fly zone",
                       kml_geometry=Polygon(altitude_mode=AltitudeMode.clamp_to_ground, geometry=geo.Polygon(
                           [(float(b), float(a)) for a, b in ring])))
             for zid, ring in _zones_ll(scenario, frame)]
    zones += [Placemark(name=f"{tid} keep-out", style_url=StyleUrl(url="#zone"), description=f"keep-out {r:.6g} m",
                        kml_geometry=Polygon(altitude_mode=AltitudeMode.clamp_to_ground,
                                             geometry=geo.Polygon(_ring(c, r))))
              for tid, c, r in _circles_ll(scenario, frame)]
    threats, rings = [], []
    for t in scenario.threats:
        (lat, lon), = frame.points_to_geo([t.position])
        data = [Data(name="kind", value=t.kind), Data(name="power", value=repr(t.power)),
                Data(name="elevation_m", value=repr(t.elevation * frame.scale)),
                Data(name="exposure", value=repr(result.per_threat_exposure.get(t.id)))]
        if t.max_range is not None:
            data.append(Data(name="max_range_m", value=repr(t.max_range * frame.scale)))
        if t.id in result.per_threat_detection_probability:
            data.append(Data(name="detection_probability", value=repr(result.per_threat_detection_probability[t.id])))
        threats.append(Placemark(name=t.id, style_url=StyleUrl(url="#threat"), extended_data=ExtendedData(elements=data),
                                 kml_geometry=Point(altitude_mode=AltitudeMode.absolute,
                                                    geometry=geo.Point(float(lon), float(lat),
                                                                       t.elevation * frame.scale))))
        if t.max_range is not None:
            dz = scenario.altitude - t.elevation
            planar = math.sqrt(max(t.max_range**2 - dz**2, 0.0))
            if planar > 0:
                rings.append(Placemark(name=f"{t.id} range at route altitude", style_url=StyleUrl(url="#ring"),
                                       kml_geometry=LineString(altitude_mode=AltitudeMode.absolute,
                                                               geometry=geo.LineString(
                                                                   [(a, b, alt_m) for a, b in
                                                                    _ring((lat, lon), planar * frame.scale)]
                                                                   + [_ring((lat, lon), planar * frame.scale)[0]
                                                                      + (alt_m,)]))))
    doc = Document(name=result.scenario, styles=styles, features=[
        route, Folder(name="no-fly zones", features=zones), Folder(name="threats", features=threats),
        Folder(name="range rings", features=rings)])
    return KML(features=[doc]).to_string()


def to_gpx(result, scenario):
    """The route as GPX 1.1 (a route and its waypoints, elevations in metres)."""
    gpxpy = _need("gpxpy")
    import gpxpy.gpx as g

    ll, alt_m, _ = _route_ll(result, scenario)
    doc = g.GPX()
    doc.creator = "routeplan"
    doc.name = result.scenario
    doc.description = (f"{result.method} route: exposure {result.exposure:.10g}, length {result.length:.10g} "
                       f"{scenario.units or ''}".strip())
    rte = g.GPXRoute(name=f"{result.scenario} {result.method}")
    for i, (lat, lon) in enumerate(ll):
        rte.points.append(g.GPXRoutePoint(float(lat), float(lon), elevation=alt_m, name=f"WP{i}"))
        doc.waypoints.append(g.GPXWaypoint(float(lat), float(lon), elevation=alt_m, name=f"WP{i}"))
    doc.routes.append(rte)
    del gpxpy
    return doc.to_xml(version="1.1")
