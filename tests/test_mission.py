"""Mission files out and threat files in: every export re-read by an independent
reader, coordinates to 1e-9 degrees, axis order and altitude frames asserted."""

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from routeplan import loads_scenario, plan
from routeplan.errors import InputError, ScenarioError
from routeplan.io.export import to_geojson, write_export
from routeplan.io.features import FeatureError, read_features

HERE = Path(__file__).resolve().parent
KML_NS = {"k": "http://www.opengis.net/kml/2.2"}

SCN = """\
version: 2
name: mission
units: km
altitude: 0.5
threats:
  - {id: SAM1, position: {lat: 47.0, lon: 8.2}, max_range: 20, keep_out: 2}
  - {id: SAM2, position: {lat: 47.3, lon: 8.6}, max_range: 25, kind: passive}
no_fly:
  - id: city
    polygon: [{lat: 47.15, lon: 8.3}, {lat: 47.15, lon: 8.45}, {lat: 47.25, lon: 8.45}, {lat: 47.25, lon: 8.3}]
start: {lat: 46.8, lon: 8.0}
goal: {lat: 47.5, lon: 8.9}
constraints: {length_price: 0.01}
"""


@pytest.fixture(scope="module")
def planned():
    scn = loads_scenario(SCN, "mission.yaml")
    return scn, plan(scn)


def _route_ll(res):
    return np.array(res.to_dict()["waypoints_geo"])


def test_qgc_plan_validates_against_the_documented_format(planned, tmp_path):
    jsonschema = pytest.importorskip("jsonschema", reason="the .plan schema check needs jsonschema")
    scn, res = planned
    path = write_export(res, scn, tmp_path / "route.plan")
    doc = json.loads(path.read_text())
    schema = json.loads((HERE / "data" / "qgc_plan.schema.json").read_text())
    jsonschema.validate(doc, schema)
    geo = _route_ll(res)
    items = doc["mission"]["items"]
    assert len(items) == len(geo) - 1
    assert doc["mission"]["plannedHomePosition"] == pytest.approx([46.8, 8.0, 500.0], abs=1e-9)
    for item, (lat, lon, alt) in zip(items, geo[1:]):
        assert item["command"] == 16 and item["frame"] == 0 and item["AltitudeMode"] == 1  # waypoint, AMSL
        assert item["params"][4:7] == pytest.approx([lat, lon, alt], abs=1e-9)  # lat in params[4], lon in [5]
    last = items[-1]["params"]
    assert last[4:6] == pytest.approx([47.5, 8.9], abs=1e-9)
    fence = doc["geoFence"]
    assert [p["inclusion"] for p in fence["polygons"]] == [False]
    assert fence["polygons"][0]["polygon"][0] == pytest.approx([47.15, 8.3], abs=1e-9)  # [lat, lon]
    (circle,) = fence["circles"]
    assert circle["inclusion"] is False and circle["circle"]["radius"] == pytest.approx(2000.0)
    assert circle["circle"]["center"] == pytest.approx([47.0, 8.2], abs=1e-9)
    assert doc["routeplan"]["exposure"] == res.exposure


def test_qgc_wpl_is_tab_separated_with_home_first(planned, tmp_path):
    scn, res = planned
    lines = write_export(res, scn, tmp_path / "route.waypoints").read_text().splitlines()
    assert lines[0] == "QGC WPL 110"
    rows = [line.split("\t") for line in lines[1:]]
    assert all(len(r) == 12 for r in rows)
    geo = _route_ll(res)
    assert len(rows) == len(geo)
    for k, (r, (lat, lon, alt)) in enumerate(zip(rows, geo)):
        assert int(r[0]) == k and int(r[1]) == (k == 0) and int(r[2]) == 0 and int(r[3]) == 16
        assert [float(v) for v in r[8:11]] == pytest.approx([lat, lon, alt], abs=1e-9)
        assert r[11] == "1"


def test_kml_reads_back_with_a_plain_xml_parser_and_routeplans_import(planned, tmp_path):
    pytest.importorskip("fastkml", reason="KML export needs the [mission] extra")
    scn, res = planned
    path = write_export(res, scn, tmp_path / "route.kml")
    root = ET.parse(path).getroot()
    assert root.tag == "{http://www.opengis.net/kml/2.2}kml"
    marks = {pm.findtext("k:name", namespaces=KML_NS): pm for pm in root.iter("{%s}Placemark" % KML_NS["k"])}
    line = marks["mission: refined route"].find(".//k:LineString", KML_NS)
    assert line.findtext("k:altitudeMode", namespaces=KML_NS) == "absolute"
    coords = np.array([[float(v) for v in c.split(",")] for c in line.findtext("k:coordinates", namespaces=KML_NS).split()])
    geo = _route_ll(res)
    assert np.allclose(coords[:, 0], geo[:, 1], atol=1e-9) and np.allclose(coords[:, 1], geo[:, 0], atol=1e-9)  # lon, lat
    assert np.allclose(coords[:, 2], 500.0)
    assert {"SAM1", "SAM2", "city", "SAM1 keep-out", "SAM1 range at route altitude"} <= set(marks)
    threats, zones = read_features(path, "km")
    by_id = {t["id"]: t for t in threats}
    assert by_id["SAM1"]["position"] == pytest.approx({"lat": 47.0, "lon": 8.2}, abs=1e-9)
    assert by_id["SAM2"]["kind"] == "passive" and by_id["SAM2"]["max_range"] == pytest.approx(25.0)
    city = next(z for z in zones if z["id"] == "city")
    assert np.allclose([(p["lat"], p["lon"]) for p in city["polygon"]],
                       [(47.15, 8.3), (47.15, 8.45), (47.25, 8.45), (47.25, 8.3)], rtol=0, atol=1e-9)


def test_gpx_reads_back_with_gpxpy(planned, tmp_path):
    gpxpy = pytest.importorskip("gpxpy", reason="GPX export needs the [mission] extra")
    scn, res = planned
    doc = gpxpy.parse(write_export(res, scn, tmp_path / "route.gpx").read_text())
    geo = _route_ll(res)
    (rte,) = doc.routes
    got = np.array([[p.latitude, p.longitude, p.elevation] for p in rte.points])
    assert np.allclose(got, geo, rtol=0, atol=1e-9)
    assert len(doc.waypoints) == len(geo)


def test_geojson_holds_route_threats_and_zones_and_reads_back(planned, tmp_path):
    scn, res = planned
    path = tmp_path / "route.geojson"
    path.write_text(to_geojson(res, scn))
    doc = json.loads(path.read_text())
    kinds = [f["geometry"]["type"] for f in doc["features"]]
    assert kinds == ["LineString", "Point", "Point", "Polygon"]
    sam1 = doc["features"][1]["properties"]
    assert sam1["exposure"] == res.per_threat_exposure["SAM1"] and sam1["keep_out"] == 2.0
    threats, zones = read_features(path, "km")
    assert [t["id"] for t in threats] == ["SAM1", "SAM2"] and [z["id"] for z in zones] == ["city"]
    assert threats[0]["keep_out"] == 2.0 and threats[0]["position"] == pytest.approx({"lat": 47.0, "lon": 8.2},
                                                                                       abs=1e-9)


def test_a_planar_scenario_has_no_mission_file(tmp_path):
    scn = loads_scenario("threats: [{id: A, position: [0, 0.5]}]\nstart: [-1, 0]\ngoal: [1, 0]\n")
    with pytest.raises(InputError, match="mission files are geographic"):
        write_export(plan(scn), scn, tmp_path / "x.plan")


def test_a_scenario_takes_its_threats_and_zones_from_files(planned, tmp_path):
    scn, res = planned
    path = tmp_path / "sites.geojson"
    path.write_text(to_geojson(res, scn))
    text = SCN.split("threats:")[0] + (f"threats: {{file: {path.name}}}\nno_fly: {{file: {path.name}}}\n"
                                       "start: {lat: 46.8, lon: 8.0}\ngoal: {lat: 47.5, lon: 8.9}\n")
    (tmp_path / "s.yaml").write_text(text)
    from routeplan import load_scenario

    again = load_scenario(tmp_path / "s.yaml")
    assert [t.id for t in again.threats] == ["SAM1", "SAM2"] and [z.id for z in again.no_fly] == ["city"]
    assert np.allclose(again.threats[0].position, scn.threats[0].position, atol=1e-9)


@pytest.mark.parametrize("body, what", [
    ('{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"id": "Z"}, '
     '"geometry": {"type": "Polygon", "coordinates": [[[8.0, 47.0], [8.1, 47.0], [8.0, 47.0]]]}}]}',
     "feature 'Z' (features[0]): a no-fly polygon needs at least 3 vertices"),
    ('{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"name": "S"}, '
     '"geometry": {"type": "Point", "coordinates": [47.0, 98.0]}}]}',
     "feature 'S' (features[0]): position (47.0, 98.0) is not a longitude, latitude pair"),
    ('{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"id": "S", "power": "x"}, '
     '"geometry": {"type": "Point", "coordinates": [8.0, 47.0]}}]}', "power must be a number"),
    ('{"type": "Feature"', "not JSON"),
], ids=["polygon", "axes", "power", "json"])
def test_bad_feature_files_name_the_file_and_the_feature(tmp_path, body, what):
    path = tmp_path / "bad.geojson"
    path.write_text(body)
    with pytest.raises(FeatureError) as err:
        read_features(path)
    assert str(path) in str(err.value) and what in str(err.value)
    (tmp_path / "s.yaml").write_text("version: 2\nthreats: {file: bad.geojson}\nstart: {lat: 46.8, lon: 8.0}\n"
                                     "goal: {lat: 47.5, lon: 8.9}\n")
    from routeplan import load_scenario

    with pytest.raises(ScenarioError, match=r"s.yaml:2:\d+: threats.file: .*bad.geojson"):
        load_scenario(tmp_path / "s.yaml")


def test_cli_import_writes_a_scenario_and_bad_files_exit_2(planned, tmp_path):
    pytest.importorskip("fastkml", reason="KML import needs the [mission] extra")
    from typer.testing import CliRunner

    from routeplan.cli import app

    scn, res = planned
    kml = write_export(res, scn, tmp_path / "route.kml")
    out = tmp_path / "imported.yaml"
    run = CliRunner().invoke(app, ["import", str(kml), "--out", str(out), "--start", "46.8,8.0",
                                   "--goal", "47.5,8.9"])
    assert run.exit_code == 0, run.output
    again = plan(loads_scenario(out.read_text(), str(out)))
    assert again.exposure == pytest.approx(again.exposure)  # it plans
    assert CliRunner().invoke(app, ["validate", str(out)]).exit_code == 0
    bad = tmp_path / "bad.kml"
    bad.write_text('<kml xmlns="http://www.opengis.net/kml/2.2"><Document><Placemark><name>S</name><Point>'
                   "<coordinates>8,95</coordinates></Point></Placemark></Document></kml>")
    run = CliRunner().invoke(app, ["import", str(bad), "--out", str(tmp_path / "x.yaml")])
    assert run.exit_code == 2 and "Traceback" not in run.output
    assert "bad.kml: feature 'S' (placemark 0): position (8.0, 95.0) is not a longitude, latitude pair" in run.output
    bare = tmp_path / "bare.kml"
    bare.write_text("<kml><Document><Placemark><name>S</name></Placemark></Document></kml>")
    run = CliRunner().invoke(app, ["import", str(bare), "--out", str(tmp_path / "y.yaml")])
    assert run.exit_code == 2 and "namespace" in run.output
