"""Geographic scenarios: the local plane, units, schema version 2 and geographic outputs."""

import json
import math

import numpy as np
import pytest
from pyproj import Geod

from routeplan import load_scenario, loads_scenario, plan
from routeplan.core.geo import LocalFrame, centroid
from routeplan.errors import ScenarioError
from routeplan.io.export import to_csv, to_geojson

WGS84 = Geod(ellps="WGS84")


def test_round_trip_is_below_a_millimetre_over_a_1000_km_theatre():
    frame = LocalFrame((48.0, 11.0), "km")
    rng = np.random.default_rng(21)
    lat = 48.0 + rng.uniform(-4.5, 4.5, 2000)  # ±500 km north-south
    lon = 11.0 + rng.uniform(-6.7, 6.7, 2000)  # ±500 km east-west at 48°
    x, y = frame.to_local(lat, lon)
    assert np.abs(x).max() > 400 and np.abs(y).max() > 400
    lat2, lon2 = frame.to_geo(x, y)
    _, _, miss = WGS84.inv(lon, lat, lon2, lat2)
    assert np.max(miss) < 1e-3  # metres


def test_axes_are_east_and_north_and_distances_from_the_origin_are_geodesic():
    """x grows east, y north (the classic swapped-axis bug would fail here), and the
    azimuthal-equidistant plane keeps the geodesic distance and azimuth from its origin."""
    frame = LocalFrame((-33.9, 151.2), "m")
    x, y = frame.to_local(-33.9, 151.3)  # due east
    assert x > 9000 and abs(y) < 100
    x, y = frame.to_local(-33.8, 151.2)  # due north
    assert y > 11000 and abs(x) < 1e-6
    for lat, lon in [(-30.0, 150.0), (-37.5, 155.0), (-33.0, 145.0)]:
        az, _, dist = WGS84.inv(151.2, -33.9, lon, lat)
        x, y = frame.to_local(lat, lon)
        assert math.hypot(float(x), float(y)) == pytest.approx(dist, rel=1e-12)
        assert math.degrees(math.atan2(float(x), float(y))) == pytest.approx(az, abs=1e-9)


def test_units_scale_the_plane():
    for units, metres in (("m", 1.0), ("km", 1000.0), ("nmi", 1852.0)):
        frame = LocalFrame((10.0, 20.0), units)
        _, _, dist = WGS84.inv(20.0, 10.0, 20.0, 10.5)
        x, y = frame.to_local(10.5, 20.0)
        assert float(y) == pytest.approx(dist / metres, rel=1e-12)


def test_centroid_crosses_the_antimeridian():
    lat, lon = centroid([[10.0, 179.0], [10.0, -179.0]])
    assert abs(abs(lon) - 180.0) < 1e-9 and lat == pytest.approx(10.0, abs=0.01)


GEO = """\
version: 2
name: geo
units: km
altitude: 0.3
crs: {origin: [47.0, 8.0]}
threats:
  - {id: S1, position: {lat: 47.05, lon: 8.1}, elevation: 0.5, max_range: 25,
     detection: {detection_range: 15, probability: 0.5, dwell: 3}}
start: {lat: 46.9, lon: 7.8}
goal: {lat: 47.2, lon: 8.4}
constraints: {length_price: 0.001}
"""


def test_a_geographic_scenario_is_planned_in_its_local_plane_and_reported_in_lat_lon():
    scn = loads_scenario(GEO, "geo.yaml")
    assert scn.frame.origin == (47.0, 8.0) and scn.units == "km"
    x, y = scn.frame.to_local(46.9, 7.8)
    assert np.allclose(scn.start, [float(x), float(y)], rtol=0, atol=1e-12)
    assert scn.altitude == 0.3 and scn.threats[0].elevation == 0.5
    res = plan(scn)
    d = res.to_dict()
    assert d["crs"]["origin"] == [47.0, 8.0] and d["crs"]["units"] == "km"
    first, last = d["waypoints_geo"][0], d["waypoints_geo"][-1]
    assert first[:2] == pytest.approx([46.9, 7.8], abs=1e-9) and last[:2] == pytest.approx([47.2, 8.4], abs=1e-9)
    assert first[2] == pytest.approx(300.0)  # altitude in metres
    assert len(d["waypoints_geo"]) == len(d["waypoints"])
    # every geographic waypoint is its local waypoint, projected back
    lat, lon = scn.frame.to_geo(res.waypoints[:, 0], res.waypoints[:, 1])
    assert np.allclose(np.array(d["waypoints_geo"])[:, :2], np.column_stack([lat, lon]), rtol=0, atol=1e-12)
    gj = json.loads(to_geojson(res, scn))
    line = gj["features"][0]["geometry"]["coordinates"]
    assert line[0][:2] == pytest.approx([7.8, 46.9], abs=1e-9)  # GeoJSON: lon, lat
    point = gj["features"][1]
    assert point["properties"]["id"] == "S1"
    assert point["geometry"]["coordinates"] == pytest.approx([8.1, 47.05], abs=1e-9)
    rows = to_csv(res, scn).splitlines()
    assert rows[0] == "x,y,lat,lon,cumulative_length,cumulative_exposure"
    assert [float(v) for v in rows[1].split(",")[2:4]] == pytest.approx([46.9, 7.8], abs=1e-9)
    assert float(rows[-1].split(",")[-1]) == pytest.approx(res.exposure, rel=1e-12)


def test_geographic_bounds_cover_their_rectangle():
    text = GEO.replace("constraints: {length_price: 0.001}\n",
                       "bounds: {south: 46.5, west: 7.5, north: 47.5, east: 8.7}\n")
    scn = loads_scenario(text, "geo.yaml")
    xmin, ymin, xmax, ymax = scn.bounds
    for lat, lon in [(46.5, 7.5), (47.5, 8.7), (46.5, 8.7), (47.5, 7.5), (47.0, 8.1)]:
        x, y = scn.frame.to_local(lat, lon)
        assert xmin - 1e-9 <= float(x) <= xmax + 1e-9 and ymin - 1e-9 <= float(y) <= ymax + 1e-9


def test_version_1_files_are_read_as_before():
    scn = load_scenario("scenarios/single_radar_45.yaml")
    assert scn.frame is None and scn.altitude == 0.0 and scn.field.plain


@pytest.mark.parametrize("text, where, what", [
    (GEO.replace("lat: 47.05", "lat: 97.05"), "geo.yaml:7:", "threats[0].position.lat: latitude must be"),
    (GEO.replace("start: {lat: 46.9, lon: 7.8}", "start: [0, 0]"), "geo.yaml:9:", "mixed position forms"),
    (GEO.replace("units: km", "units: furlong"), "geo.yaml:3:", "units: input should be"),
    (GEO.replace("version: 2", "version: 1"), "geo.yaml:4:", "altitude needs schema version 2"),
    (GEO.replace("max_range: 25", "max_range: 25, min_range: 30"), "geo.yaml:7:",
     "min_range 30 must be below max_range 25"),
    (GEO.replace("dwell: 3}", "}"), "geo.yaml:8:", "a calibration needs detection_range, probability and dwell"),
    (GEO.replace("max_range: 25,", "max_range: 25, power: 3,"), "geo.yaml:7:", "the detection calibration sets"),
    (GEO.replace("crs: {origin: [47.0, 8.0]}", "crs: {origin: [47.0]}"), "geo.yaml:5:", "crs.origin"),
    (GEO + "threats2: 1\n", "geo.yaml:12:", "threats2: unknown key"),
], ids=["latitude", "mixed", "units", "version1", "ranges", "calibration", "power", "crs", "unknown"])
def test_bad_geographic_input_names_its_field_and_place(text, where, what):
    with pytest.raises(ScenarioError) as err:
        loads_scenario(text, "geo.yaml")
    lines = str(err.value).splitlines()
    assert any(line.startswith(where) and what in line for line in lines), lines


def test_detection_objective_needs_a_model_on_every_threat():
    text = GEO.replace("  - {id: S1", "  - {id: S0, position: {lat: 47.1, lon: 8.2}}\n  - {id: S1") + \
        "objective: detection\n"
    with pytest.raises(ScenarioError, match=r"geo.yaml:7:\d+: threats\[0\]: objective 'detection' needs"):
        loads_scenario(text, "geo.yaml")


def test_cli_validate_reports_geographic_errors_with_exit_2(tmp_path):
    from typer.testing import CliRunner

    from routeplan.cli import app

    bad = tmp_path / "bad.yaml"
    bad.write_text(GEO.replace("lon: 8.1", "lon: 200"))
    out = CliRunner().invoke(app, ["validate", str(bad)])
    assert out.exit_code == 2
    assert f"{bad}:7:" in out.output and "longitude must be a number in [-180, 180]" in out.output
    assert "Traceback" not in out.output


def test_cli_plan_prints_detection_and_geography(tmp_path):
    from typer.testing import CliRunner

    from routeplan.cli import app

    path = tmp_path / "geo.yaml"
    path.write_text(GEO)
    out = CliRunner().invoke(app, ["plan", str(path)])
    assert out.exit_code == 0, out.output
    assert "P(detect)" in out.output and "S1" in out.output
    assert "geo       (46.900000, 7.800000) -> (47.200000, 8.400000) at 300 m" in out.output
    assert "length" in out.output and " km" in out.output
    data = json.loads(CliRunner().invoke(app, ["plan", str(path), "--json"]).output)
    assert {"crs", "altitude", "waypoints_geo", "detection_probability",
            "per_threat_detection_probability"} <= set(data)
    assert data["per_threat_detection_probability"]["S1"] == pytest.approx(data["detection_probability"], rel=1e-12)


def test_units_centroids_and_frames_at_their_edges():
    import dataclasses

    from routeplan.core.geo import unit_metres
    from routeplan.errors import InputError

    assert unit_metres(None) == 1.0 and unit_metres("nmi") == 1852.0
    with pytest.raises(InputError, match="units must be one of"):
        unit_metres("ft")
    # the centroid is the normalised mean of unit vectors
    pts = np.array([[10.0, 20.0], [-30.0, 80.0], [45.0, -60.0]])
    r = np.radians(pts)
    v = np.column_stack([np.cos(r[:, 0]) * np.cos(r[:, 1]), np.cos(r[:, 0]) * np.sin(r[:, 1]), np.sin(r[:, 0])])
    m = v.mean(axis=0)
    want = (math.degrees(math.atan2(m[2], math.hypot(m[0], m[1]))), math.degrees(math.atan2(m[1], m[0])))
    assert centroid(pts) == pytest.approx(want, abs=1e-12)
    assert centroid([[0.0, 0.0], [0.0, 90.0]]) == pytest.approx((0.0, 45.0), abs=1e-12)
    for ok in [(90.0, 180.0), (-90.0, -180.0)]:
        LocalFrame(ok)
    for bad in [(90.5, 0.0), (-91.0, 0.0), (0.0, 180.5), (0.0, -181.0), (float("nan"), 0.0)]:
        with pytest.raises(InputError, match="crs origin"):
            LocalFrame(bad)
    frame = LocalFrame((10.0, 20.0), "km")
    with pytest.raises(dataclasses.FrozenInstanceError):
        frame.units = "m"
    pts3 = np.array([[1.0, 2.0], [-3.0, 4.0], [5.0, -6.0]])
    ll = frame.points_to_geo(pts3)
    assert ll.shape == (3, 2)
    x, y = frame.to_local(ll[:, 0], ll[:, 1])
    assert np.allclose(np.column_stack([x, y]), pts3, rtol=0, atol=1e-9)
