"""YAML scenarios (schema version 1) → :class:`~routeplan.model.Scenario`.

The file is read with ruamel.yaml (YAML 1.2, keeps line/column marks), checked against
a pydantic schema, then checked geometrically. Every problem is collected and raised
together as one :class:`~routeplan.errors.ScenarioError` whose issues read
``FILE:LINE:COL: field.path: message``.

Schema (see README for a full example)::

    version: 1                    # optional
    name: str                     # optional, default: file stem
    threats:                      # optional list
      - {id: str, position: [x, y], power: 1.0, kind: radar|passive, keep_out: r}
    start: [x, y]
    goal: [x, y]
    bounds: [xmin, ymin, xmax, ymax]      # optional
    no_fly:                               # optional list
      - {id: str, polygon: [[x, y], ...]}
    constraints: {max_length: L, length_price: lambda}   # optional
    vehicle: {turn_radius: R, start_heading: deg, goal_heading: deg}   # optional: flyable plans

Headings are in degrees, counter-clockwise from +x; either may be left out (free).

A rendezvous (Sec. 6.2) gives ``vehicles`` instead of ``start``::

    vehicles:
      - {id: V1, start: [x, y], max_length: L}   # max_length optional (fuel)
    goal: [x, y]                                  # shared
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..errors import ScenarioError, ScenarioIssue
from ..core.terrain import Terrain
from ..detection import calibrated_power
from ..errors import InputError
from ..model import (
    Constraints,
    Detection,
    Kinematics,
    NoFlyZone,
    Rendezvous,
    Scenario,
    Threat,
    Vehicle,
    duplicate_id_issues,
    geometry_issues_from_parts,
    rendezvous_issues_from_parts,
)
from .geodoc import project_document, position_paths
from .worldcheck import version_issues, world_issues
from .yaml import key_position, parse_path, parse_yaml, path_str, position, read_text

__all__ = ["load_scenario", "loads_scenario", "scenario_from_dict", "load_rendezvous", "loads_rendezvous",
           "load_any", "capture_warnings", "SCHEMA_VERSION", "StrictModel", "pydantic_message"]

SCHEMA_VERSION = 2
"""The newest schema version read (version 1 files are read as they always were)."""

Real = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Point = tuple[Real, Real]


class StrictModel(BaseModel):
    model_config = ConfigDict(extra="forbid", coerce_numbers_to_str=True, frozen=True)


class DetectionSpec(StrictModel):
    model: Literal["hazard"] = "hazard"
    rate_scale: Real | None = Field(default=None, gt=0)
    detection_range: Real | None = Field(default=None, gt=0)
    probability: Real | None = Field(default=None, gt=0, lt=1)
    dwell: Real | None = Field(default=None, gt=0)


class ThreatSpec(StrictModel):
    id: str = Field(min_length=1)
    position: Point
    power: Real = Field(default=1.0, gt=0)
    kind: Literal["radar", "passive"] = "radar"
    keep_out: Real | None = Field(default=None, gt=0)
    elevation: Real = 0.0
    max_range: Real | None = Field(default=None, gt=0)
    min_range: Real | None = Field(default=None, ge=0)
    detection: DetectionSpec | None = None


class NoFlySpec(StrictModel):
    id: str = Field(min_length=1)
    polygon: list[Point] = Field(min_length=3)


class ConstraintsSpec(StrictModel):
    max_length: Real | None = Field(default=None, gt=0)
    length_price: Real = Field(default=0.0, ge=0)
    max_detection_probability: Real | None = Field(default=None, gt=0, lt=1)


class VehicleSpec(StrictModel):
    id: str = Field(min_length=1)
    start: Point
    max_length: Real | None = Field(default=None, gt=0)


class KinematicsSpec(StrictModel):
    turn_radius: Real = Field(gt=0)
    start_heading: Real | None = None
    goal_heading: Real | None = None


class CrsSpec(StrictModel):
    origin: tuple[Real, Real]


class TerrainSpec(StrictModel):
    file: str = Field(min_length=1)
    mast: Real = Field(default=0.0, ge=0)
    resolution: Real | None = Field(default=None, gt=0)


class ScenarioSpec(StrictModel):
    version: Literal[1, 2] = 2
    name: str | None = None
    units: Literal["m", "km", "nmi"] | None = None
    crs: CrsSpec | None = None
    altitude: Real = 0.0
    objective: Literal["exposure", "detection"] = "exposure"
    terrain: TerrainSpec | None = None
    threats: list[ThreatSpec] = Field(default_factory=list)
    start: Point | None = None
    vehicles: list[VehicleSpec] | None = Field(default=None, min_length=1)
    goal: Point
    bounds: tuple[Real, Real, Real, Real] | None = None
    no_fly: list[NoFlySpec] = Field(default_factory=list)
    constraints: ConstraintsSpec = Field(default_factory=ConstraintsSpec)
    vehicle: KinematicsSpec | None = None


def pydantic_message(err):
    kind = err["type"]
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "missing":
        return "required field is missing"
    msg = err["msg"]
    if kind in ("finite_number",):
        return "must be a finite number (NaN and infinity are not allowed)"
    if kind == "literal_error" and "version" in map(str, err["loc"]):
        return f"unsupported schema version (this routeplan reads versions 1 and {SCHEMA_VERSION})"
    return msg[0].lower() + msg[1:] if msg else kind


def _schema_issues(doc, source, data=None):
    """Schema problems of ``data`` (the projected document), placed in ``doc``."""
    data = doc if data is None else data
    issues = []
    if "vehicles" in doc and doc.get("vehicle") is not None:
        line, col = key_position(doc, ("vehicle",))
        issues.append(ScenarioIssue("vehicle", "a turn radius is not supported for a rendezvous (yet)",
                                    source, line, col))
    if "start" in doc and "vehicles" in doc:
        line, col = key_position(doc, ("vehicles",))
        issues.append(ScenarioIssue("vehicles", "give start (one vehicle) or vehicles (a rendezvous), not both",
                                    source, line, col))
    elif "start" not in doc and "vehicles" not in doc:
        issues.append(ScenarioIssue("start", "required field is missing (or give vehicles for a rendezvous)",
                                    source, 1, 1))
    elif "start" in doc and doc["start"] is None:
        line, col = position(doc, ("start",))
        issues.append(ScenarioIssue("start", "start must be [x, y] of finite numbers, got null", source, line, col))
    try:
        ScenarioSpec.model_validate(data)
    except ValidationError as exc:
        for err in exc.errors():
            loc = tuple(err["loc"])
            line, col = key_position(doc, loc) if err["type"] == "extra_forbidden" else position(doc, loc)
            issues.append(ScenarioIssue(path_str(loc), pydantic_message(err), source, line, col))
    return issues


def _try(model, value):
    try:
        return model.model_validate(value)
    except ValidationError:
        return None


class _PointModel(StrictModel):
    p: Point


class _BoundsModel(StrictModel):
    b: tuple[Real, Real, Real, Real]


def _parts(doc):
    """Each part of the document that passes the schema on its own (None otherwise)."""
    def items(key, model):
        raw = doc.get(key) or []
        return [(_try(model, it)) for it in raw] if isinstance(raw, list) else []

    altitude = doc.get("altitude", 0.0)
    altitude = float(altitude) if isinstance(altitude, (int, float)) and not isinstance(altitude, bool) else 0.0
    raw_threats = doc.get("threats") if isinstance(doc.get("threats"), list) else []
    threats = [None if t is None else _threat_part(_threat_kwargs(t), altitude)
               for t in (_try(ThreatSpec, it) for it in raw_threats)]
    zones = [None if z is None else (z.id, z.polygon) for z in items("no_fly", NoFlySpec)]
    ids = {key: [str(it["id"]) if isinstance(it, dict) and it.get("id") is not None else None
                 for it in (doc.get(key) if isinstance(doc.get(key), list) else [])]
           for key in ("threats", "no_fly")}
    start, goal = (
        (ok.p if (ok := _try(_PointModel, {"p": doc[key]})) else None) if key in doc else None
        for key in ("start", "goal")
    )
    bounds = None
    if doc.get("bounds") is not None:
        ok = _try(_BoundsModel, {"b": doc["bounds"]})
        bounds = ok.b if ok else None
    raw = doc.get("constraints") if isinstance(doc.get("constraints"), dict) else {}
    max_len = _try(ConstraintsSpec, {"max_length": raw.get("max_length")})
    constraints = Constraints(max_len.max_length if max_len else None, 0.0)
    raw_vehicles = doc.get("vehicles") if isinstance(doc.get("vehicles"), list) else []
    vehicles = [None if v is None else (v.id, v.start, v.max_length)
                for v in (_try(VehicleSpec, it) for it in raw_vehicles)]
    ids["vehicles"] = [str(it["id"]) if isinstance(it, dict) and it.get("id") is not None else None
                       for it in raw_vehicles]
    return threats, start, goal, bounds, zones, constraints, ids, vehicles


def _threat_kwargs(t):
    """Threat keyword arguments of a ThreatSpec (a calibrated detection sets the power)."""
    det = t.detection
    power, detection = t.power, None
    if det is not None:
        if det.detection_range is not None and det.probability is not None and det.dwell is not None:
            power = calibrated_power(det.detection_range, det.probability, det.dwell, 4 if t.kind == "radar" else 2)
            detection = Detection(1.0)
        else:
            detection = Detection(det.rate_scale if det.rate_scale is not None else 1.0)
    return dict(id=t.id, position=t.position, power=power, kind=t.kind, keep_out=t.keep_out,
                elevation=t.elevation, max_range=t.max_range, min_range=t.min_range, detection=detection)


def _threat_part(kw, altitude):
    """The geometry checks' tuple of a threat (see :func:`routeplan.model.threat_part`)."""
    signature = (kw["kind"], kw["elevation"], kw["min_range"] or 0.0, kw["max_range"], kw["detection"])
    planar = altitude == kw["elevation"] and not kw["min_range"]
    return (kw["id"], kw["position"], kw["power"], kw["kind"], kw["keep_out"],
            {"signature": signature, "planar": planar})


def _build(spec, source, default_name, frame=None, raw=None, doc=None):
    kwargs = [_threat_kwargs(t) for t in spec.threats]
    terrain = _terrain(spec, source, frame, doc, kwargs, raw or {})
    threats = [Threat(**kw) for kw in kwargs]
    zones = [NoFlyZone(z.id, z.polygon) for z in spec.no_fly]
    c = spec.constraints
    constraints = Constraints(c.max_length, c.length_price, c.max_detection_probability)
    units = spec.units if spec.units is not None else (frame.units if frame is not None else None)
    world = dict(altitude=spec.altitude, units=units, frame=frame, objective=spec.objective)
    if terrain is not None:
        world["terrain"] = terrain
    if spec.vehicles is not None:
        return Rendezvous(
            vehicles=[Vehicle(v.id, v.start, v.max_length) for v in spec.vehicles], threats=threats,
            goal=spec.goal, bounds=spec.bounds, no_fly=zones, constraints=constraints,
            name=spec.name or default_name, source=source, **world,
        )
    return Scenario(
        threats=threats, start=spec.start, goal=spec.goal, bounds=spec.bounds, no_fly=zones,
        constraints=constraints, name=spec.name or default_name, source=source, vehicle=_kinematics(spec.vehicle),
        **world,
    )


def _terrain(spec, source, frame, doc, kwargs, raw):
    """The scenario's DEM as a :class:`Terrain`; threats without an ``elevation`` stand on
    the ground (plus ``terrain.mast``). Problems raise ScenarioError at their field."""
    t = spec.terrain
    if t is None:
        return None

    def fail(path, msg):
        loc = parse_path(path)
        line, col = position(doc, loc) if doc is not None else (None, None)
        raise ScenarioError([ScenarioIssue(path, msg, source, line, col)])

    if frame is None:
        fail("terrain", "a DEM is geographic: give the positions as {lat, lon} or a crs origin")
    base = Path(source).parent if source and not source.startswith("<") else Path(".")
    if t.file.startswith("matplotlib:"):  # a DEM of matplotlib's sample data (no download)
        from matplotlib import cbook

        try:
            path = Path(cbook.get_sample_data(t.file.split(":", 1)[1], asfileobj=False))
        except (OSError, ValueError) as exc:
            fail("terrain.file", f"no such matplotlib sample file: {exc}")
    else:
        path = Path(t.file) if Path(t.file).is_absolute() else base / t.file
    if not path.is_file():
        fail("terrain.file", f"no such DEM file: {path}")
    suffix = path.suffix.lower()
    try:
        if suffix == ".npz":
            dem = Terrain.from_npz(path, frame, t.resolution)
        elif suffix in (".tif", ".tiff"):
            dem = Terrain.from_geotiff(path, frame, t.resolution)
        else:
            fail("terrain.file", f"a DEM must be a GeoTIFF (.tif) or a .npz grid, got {path.name!r}")
    except (InputError, KeyError, ValueError, OSError) as exc:
        fail("terrain.file", f"cannot read the DEM {path.name}: {exc}")
    raw_threats = raw.get("threats") if isinstance(raw.get("threats"), list) else []
    for i, (kw, item) in enumerate(zip(kwargs, raw_threats)):
        if isinstance(item, dict) and "elevation" not in item:
            ground = float(dem.height(np.asarray(kw["position"], float)))
            if not math.isfinite(ground):
                fail(f"threats[{i}].position", f"threat {kw['id']!r} is outside the DEM: give its elevation")
            kw["elevation"] = ground + t.mast
    if spec.altitude <= dem.highest:
        fail("altitude", f"altitude {spec.altitude:g} does not clear the highest ground {dem.highest:.6g} of the "
                         "DEM: the route could fly into it (terrain-following altitudes are not modelled)")
    return dem


def _kinematics(spec):
    """The YAML ``vehicle`` (headings in degrees) as a :class:`Kinematics` (radians)."""
    if spec is None:
        return None
    rad = [None if h is None else math.radians(h) for h in (spec.start_heading, spec.goal_heading)]
    return Kinematics(spec.turn_radius, *rad)


def _expand_files(doc, source):
    """``threats: {file: F}`` and ``no_fly: {file: F}`` replaced by the entries of the
    KML or GeoJSON file F (:mod:`routeplan.io.features`), relative to the scenario."""
    refs = [key for key in ("threats", "no_fly") if isinstance(doc.get(key), dict)]
    if not refs:
        return doc, []
    from .features import FeatureError, read_features

    out, issues = dict(doc), []
    base = Path(source).parent if source and not source.startswith("<") else Path(".")
    for key in refs:
        ref = doc[key]
        line, col = position(doc, (key,))
        if set(ref) != {"file"} or not isinstance(ref.get("file"), str):
            issues.append(ScenarioIssue(key, f"{key} is a list, or {{file: PATH}} of a KML or GeoJSON file",
                                        source, line, col))
            continue
        path = Path(ref["file"]) if Path(ref["file"]).is_absolute() else base / ref["file"]
        try:
            threats, zones = read_features(path, doc.get("units") or "m")
        except FeatureError as exc:
            issues.append(ScenarioIssue(f"{key}.file", str(exc), source, *position(doc, (key, "file"))))
            continue
        out[key] = threats if key == "threats" else zones
        other = zones if key == "threats" else threats
        other_key = "no_fly" if key == "threats" else "threats"
        same = isinstance(doc.get(other_key), dict) and doc[other_key].get("file") == ref["file"]
        if other and not same:
            what = "polygons" if key == "threats" else "points"
            issues.append(ScenarioIssue(f"{key}.file", f"{path}: has {len(other)} {what} too; give it as "
                                                       f"{'no_fly' if key == 'threats' else 'threats'} as well, "
                                                       "or split the file", source, *position(doc, (key, "file"))))
    return out, issues


def _placed(doc, source, found):
    """ScenarioIssues of ``(path, message)`` pairs (tuple or str paths), placed in ``doc``."""
    out = []
    for path, msg in found:
        loc = parse_path(path) if isinstance(path, str) else tuple(path)
        line, col = position(doc, loc)
        out.append(ScenarioIssue(path_str(loc), msg, source, line, col))
    return out


def _validate_document(doc, source, default_name):
    if not isinstance(doc, dict):
        raise ScenarioError([ScenarioIssue("", "a scenario must be a YAML mapping (key: value pairs)", source, 1, 1)])
    doc, file_issues = _expand_files(doc, source)
    if file_issues:
        raise ScenarioError(file_issues)
    data, frame, geo_found = project_document(doc)
    issues = _placed(doc, source, geo_found)
    geo_paths = tuple(path_str(p) for p, v in position_paths(doc) if isinstance(v, dict))
    geo_paths += ("bounds",) if isinstance(doc.get("bounds"), dict) and frame is None else ()
    issues += [i for i in _schema_issues(doc, source, data)
               if not (geo_found and any(i.field == g or i.field.startswith((g + ".", g + "[")) for g in geo_paths))]
    issues += _placed(doc, source, version_issues(doc) + world_issues(data))
    failed = {i.field for i in issues}
    threats, start, goal, bounds, zones, constraints, ids, vehicles = _parts(data)
    if "vehicles" in doc:
        found = rendezvous_issues_from_parts(vehicles, threats, goal, bounds, zones, constraints)
        found = [f for f in found if not f[0].startswith("vehicles") or not f[0].endswith(".id")]
    else:
        found = geometry_issues_from_parts(threats, start, goal, bounds, zones, constraints)
    found += [d for key in ("threats", "no_fly", "vehicles") for d in duplicate_id_issues(ids[key], key)]
    for path, msg in found:
        if path in failed:
            continue
        line, col = position(doc, parse_path(path))
        issues.append(ScenarioIssue(path, msg, source, line, col))
    if issues:
        issues.sort(key=lambda i: (i.line or 0, i.column or 0))
        raise ScenarioError(issues)
    return _build(ScenarioSpec.model_validate(data), source, default_name, frame, data, doc)


"""Deepest nesting of mappings and lists accepted in a YAML document (a scenario needs 4)."""


def _load_text(text, source):
    """YAML text → validated Scenario or Rendezvous."""
    doc = parse_yaml(text, source)
    name = Path(source).stem if source and not source.startswith("<") else "scenario"
    return _validate_document(doc, source, name)


def _expect(obj, kind, source):
    if kind is Scenario and isinstance(obj, Rendezvous):
        raise ScenarioError([ScenarioIssue("vehicles", "this is a rendezvous (it has vehicles): use "
                                           "load_rendezvous / `routeplan rendezvous`", source)])
    if kind is Rendezvous and isinstance(obj, Scenario):
        raise ScenarioError([ScenarioIssue("vehicles", "a rendezvous needs vehicles: [{id, start}, ...] "
                                           "(this scenario has one start)", source)])
    return obj


def load_any(path):
    """Load a scenario file: a :class:`Scenario`, or a :class:`Rendezvous` when it has vehicles."""
    return _load_text(*read_text(path))


def loads_rendezvous(text, source="<string>"):
    """Parse a rendezvous (a scenario with ``vehicles``) from YAML text."""
    return _expect(_load_text(text, source), Rendezvous, source)


def load_rendezvous(path):
    """Load and validate a rendezvous file (``vehicles`` and a shared ``goal``).

    Returns
    -------
    Rendezvous

    Raises
    ------
    ScenarioError
        Every problem, each as ``FILE:LINE:COL: field.path: message``.

    Examples
    --------
    >>> from routeplan.scenario_io import load_rendezvous
    >>> r = load_rendezvous("scenarios/rendezvous_two_ships.yaml")
    >>> [v.id for v in r.vehicles]
    ['ship1', 'ship2']
    """
    text, source = read_text(path)
    return _expect(_load_text(text, source), Rendezvous, source)


def loads_scenario(text, source="<string>"):
    """Parse a scenario from YAML text.

    Parameters
    ----------
    text : str
    source : str
        Name used in error messages.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Every problem found, each with ``source:line:column``.
    """
    return _expect(_load_text(text, source), Scenario, source)


def load_scenario(path):
    """Load and validate a scenario file.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        If the file cannot be read or has any problem; *all* problems are listed,
        each as ``FILE:LINE:COL: field.path: message``.

    Examples
    --------
    >>> from routeplan import load_scenario
    >>> s = load_scenario("scenarios/single_radar_45.yaml")
    >>> len(s.threats), s.start.tolist()
    (1, [1.0, 0.0])
    """
    text, source = read_text(path)
    return _expect(_load_text(text, source), Scenario, source)


def scenario_from_dict(data, source=None):
    """Validate a plain mapping with the scenario schema (no file positions).

    Returns
    -------
    Scenario
    """
    name = data.get("name") if isinstance(data, dict) else None
    return _validate_document(data, source, name or "scenario")


def capture_warnings(func, *args, **kwargs):
    """Call ``func`` and return ``(result, [warning messages])``."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = func(*args, **kwargs)
    return result, [str(w.message) for w in caught]
