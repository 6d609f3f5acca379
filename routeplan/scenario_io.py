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

A rendezvous (Sec. 6.2) gives ``vehicles`` instead of ``start``::

    vehicles:
      - {id: V1, start: [x, y], max_length: L}   # max_length optional (fuel)
    goal: [x, y]                                  # shared
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError
from ruamel.yaml import YAML
from ruamel.yaml.error import MarkedYAMLError, YAMLError

from .errors import ScenarioError, ScenarioIssue
from .model import (
    Constraints,
    NoFlyZone,
    Rendezvous,
    Scenario,
    Threat,
    Vehicle,
    duplicate_id_issues,
    geometry_issues_from_parts,
    rendezvous_issues_from_parts,
)

__all__ = ["load_scenario", "loads_scenario", "scenario_from_dict", "load_rendezvous", "loads_rendezvous",
           "load_any", "capture_warnings", "SCHEMA_VERSION"]

SCHEMA_VERSION = 1

Real = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Point = tuple[Real, Real]


class _Base(BaseModel):
    model_config = ConfigDict(extra="forbid", coerce_numbers_to_str=True, frozen=True)


class ThreatSpec(_Base):
    id: str = Field(min_length=1)
    position: Point
    power: Real = Field(default=1.0, gt=0)
    kind: Literal["radar", "passive"] = "radar"
    keep_out: Real | None = Field(default=None, gt=0)


class NoFlySpec(_Base):
    id: str = Field(min_length=1)
    polygon: list[Point] = Field(min_length=3)


class ConstraintsSpec(_Base):
    max_length: Real | None = Field(default=None, gt=0)
    length_price: Real = Field(default=0.0, ge=0)


class VehicleSpec(_Base):
    id: str = Field(min_length=1)
    start: Point
    max_length: Real | None = Field(default=None, gt=0)


class ScenarioSpec(_Base):
    version: Literal[1] = 1
    name: str | None = None
    threats: list[ThreatSpec] = Field(default_factory=list)
    start: Point | None = None
    vehicles: list[VehicleSpec] | None = Field(default=None, min_length=1)
    goal: Point
    bounds: tuple[Real, Real, Real, Real] | None = None
    no_fly: list[NoFlySpec] = Field(default_factory=list)
    constraints: ConstraintsSpec = Field(default_factory=ConstraintsSpec)


def _path_str(loc):
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _parse_path(path):
    loc = []
    for name, index in re.findall(r"([^.\[\]]+)|\[(\d+)\]", path):
        loc.append(int(index) if index else name)
    return tuple(loc)


def _position(doc, loc):
    """1-based (line, column) of the YAML node at ``loc`` (deepest existing node)."""
    node, pos = doc, (0, 0)
    for part in loc:
        lc = getattr(node, "lc", None)
        try:
            if isinstance(part, int):
                if not isinstance(node, list) or part >= len(node):
                    break
                pos = (lc.item(part) if lc is not None else None) or pos
            else:
                if not isinstance(node, dict) or part not in node:
                    break
                pos = (lc.value(part) if lc is not None else None) or pos
            node = node[part]
        except (KeyError, IndexError, TypeError, AttributeError):
            break
    return pos[0] + 1, pos[1] + 1


def _key_position(doc, loc):
    """Position of the *key* ``loc[-1]`` (for unknown keys), else of the node."""
    if loc and not isinstance(loc[-1], int):
        parent = doc
        for part in loc[:-1]:
            try:
                parent = parent[part]
            except (KeyError, IndexError, TypeError):
                return _position(doc, loc)
        lc = getattr(parent, "lc", None)
        if lc is not None and isinstance(parent, dict) and loc[-1] in parent:
            line, col = lc.key(loc[-1])
            return line + 1, col + 1
    return _position(doc, loc)


def _pydantic_message(err):
    kind = err["type"]
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "missing":
        return "required field is missing"
    msg = err["msg"]
    if kind in ("finite_number",):
        return "must be a finite number (NaN and infinity are not allowed)"
    if kind == "literal_error" and "version" in map(str, err["loc"]):
        return f"unsupported schema version (this routeplan reads version {SCHEMA_VERSION})"
    return msg[0].lower() + msg[1:] if msg else kind


def _schema_issues(doc, source):
    issues = []
    if "start" in doc and "vehicles" in doc:
        line, col = _key_position(doc, ("vehicles",))
        issues.append(ScenarioIssue("vehicles", "give start (one vehicle) or vehicles (a rendezvous), not both",
                                    source, line, col))
    elif "start" not in doc and "vehicles" not in doc:
        issues.append(ScenarioIssue("start", "required field is missing (or give vehicles for a rendezvous)",
                                    source, 1, 1))
    elif "start" in doc and doc["start"] is None:
        line, col = _position(doc, ("start",))
        issues.append(ScenarioIssue("start", "start must be [x, y] of finite numbers, got null", source, line, col))
    try:
        ScenarioSpec.model_validate(doc)
    except ValidationError as exc:
        for err in exc.errors():
            loc = tuple(err["loc"])
            line, col = _key_position(doc, loc) if err["type"] == "extra_forbidden" else _position(doc, loc)
            issues.append(ScenarioIssue(_path_str(loc), _pydantic_message(err), source, line, col))
    return issues


def _try(model, value):
    try:
        return model.model_validate(value)
    except ValidationError:
        return None


class _PointModel(_Base):
    p: Point


class _BoundsModel(_Base):
    b: tuple[Real, Real, Real, Real]


def _parts(doc):
    """Each part of the document that passes the schema on its own (None otherwise)."""
    def items(key, model):
        raw = doc.get(key) or []
        return [(_try(model, it)) for it in raw] if isinstance(raw, list) else []

    threats = [None if t is None else (t.id, t.position, t.power, t.kind, t.keep_out)
               for t in items("threats", ThreatSpec)]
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


def _build(spec, source, default_name):
    threats = [Threat(t.id, t.position, t.power, t.kind, t.keep_out) for t in spec.threats]
    zones = [NoFlyZone(z.id, z.polygon) for z in spec.no_fly]
    constraints = Constraints(spec.constraints.max_length, spec.constraints.length_price)
    if spec.vehicles is not None:
        return Rendezvous(
            vehicles=[Vehicle(v.id, v.start, v.max_length) for v in spec.vehicles], threats=threats,
            goal=spec.goal, bounds=spec.bounds, no_fly=zones, constraints=constraints,
            name=spec.name or default_name, source=source,
        )
    return Scenario(
        threats=threats, start=spec.start, goal=spec.goal, bounds=spec.bounds, no_fly=zones,
        constraints=constraints, name=spec.name or default_name, source=source,
    )


def _validate_document(doc, source, default_name):
    if not isinstance(doc, dict):
        raise ScenarioError([ScenarioIssue("", "a scenario must be a YAML mapping (key: value pairs)", source, 1, 1)])
    issues = _schema_issues(doc, source)
    failed = {i.field for i in issues}
    threats, start, goal, bounds, zones, constraints, ids, vehicles = _parts(doc)
    if "vehicles" in doc:
        found = rendezvous_issues_from_parts(vehicles, threats, goal, bounds, zones, constraints)
        found = [f for f in found if not f[0].startswith("vehicles") or not f[0].endswith(".id")]
    else:
        found = geometry_issues_from_parts(threats, start, goal, bounds, zones, constraints)
    found += [d for key in ("threats", "no_fly", "vehicles") for d in duplicate_id_issues(ids[key], key)]
    for path, msg in found:
        if path in failed:
            continue
        line, col = _position(doc, _parse_path(path))
        issues.append(ScenarioIssue(path, msg, source, line, col))
    if issues:
        issues.sort(key=lambda i: (i.line or 0, i.column or 0))
        raise ScenarioError(issues)
    return _build(ScenarioSpec.model_validate(doc), source, default_name)


def _yaml():
    yaml = YAML(typ="rt")
    yaml.allow_duplicate_keys = False
    return yaml


def parse_yaml(text, source):
    """YAML text → a ruamel round-trip document (keeps positions).

    Raises
    ------
    ScenarioError
        For invalid YAML (with its line and column) or an empty document.
    """
    try:
        doc = _yaml().load(text)
    except RecursionError:
        raise ScenarioError([ScenarioIssue("", f"invalid YAML: nested deeper than the parser can follow "
                                               f"(at most {MAX_DEPTH} levels are meaningful)", source, 1, 1)]) from None
    except MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line, col = (mark.line + 1, mark.column + 1) if mark is not None else (None, None)
        problem = exc.problem or str(exc).splitlines()[0]
        if exc.context and "duplicate" in str(exc.problem or ""):
            problem = f"{problem} ({exc.context})"
        raise ScenarioError([ScenarioIssue("", f"invalid YAML: {problem}", source, line, col)]) from None
    except YAMLError as exc:
        raise ScenarioError([ScenarioIssue("", f"invalid YAML: {exc}", source)]) from None
    except (ValueError, TypeError, ArithmeticError) as exc:  # a tagged value its constructor refuses
        line, col, what = _bad_tagged_value(text)
        raise ScenarioError([ScenarioIssue("", f"invalid YAML value{what}: {exc}", source, line, col)]) from None
    if doc is None:
        raise ScenarioError([ScenarioIssue("", "the file is empty", source, 1, 1)])
    deep = _too_deep(doc)
    if deep is not None:
        line, col = deep
        raise ScenarioError([ScenarioIssue("", f"nested deeper than {MAX_DEPTH} levels: no scenario or study field "
                                               "is", source, line, col)])
    return doc


def _bad_tagged_value(text):
    """(line, column, description) of the first explicitly tagged scalar that fails to load.

    The document is composed (nodes with positions, nothing constructed) and each
    scalar whose explicit tag differs from what its text resolves to on its own (say
    ``!!int 2.5``) is constructed alone; the first that fails is the culprit.
    """
    yaml = _yaml()
    try:
        root = yaml.compose(text)
    except (YAMLError, RecursionError):
        return None, None, ""
    stack = [root] if root is not None else []
    while stack:
        node = stack.pop(0)
        value = node.value
        if isinstance(value, list):
            stack[:0] = [c for item in value for c in (item if isinstance(item, tuple) else (item,))]
            continue
        implicit = yaml.resolver.resolve(type(node), value, (True, False))
        if node.tag == implicit:
            continue
        try:
            yaml.constructor.construct_object(node, deep=True)
        except Exception:  # noqa: BLE001 - any failure of this node's constructor locates the error
            mark = node.start_mark
            return mark.line + 1, mark.column + 1, f" {value!r} tagged {node.tag.split(':')[-1]}"
    return None, None, ""


MAX_DEPTH = 32
"""Deepest nesting of mappings and lists accepted in a YAML document (a scenario needs 4)."""


def _too_deep(doc):
    """(line, column) of a node nested deeper than MAX_DEPTH, else None (iterative walk)."""
    stack = [(doc, 1)]
    while stack:
        node, depth = stack.pop()
        if not isinstance(node, (dict, list)):
            continue
        if depth > MAX_DEPTH:
            lc = getattr(node, "lc", None)
            return (lc.line + 1, lc.col + 1) if lc is not None else (None, None)
        children = node.values() if isinstance(node, dict) else node
        stack.extend((c, depth + 1) for c in children)
    return None


def _load_text(text, source):
    """YAML text → validated Scenario or Rendezvous."""
    doc = parse_yaml(text, source)
    name = Path(source).stem if source and not source.startswith("<") else "scenario"
    return _validate_document(doc, source, name)


def read_text(path):
    """``(text, source)`` of a file; a missing or unreadable file is a ScenarioError."""
    source = str(path)
    try:
        return Path(path).read_text(encoding="utf-8"), source
    except FileNotFoundError:
        raise ScenarioError([ScenarioIssue("", "no such file", source)]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError([ScenarioIssue("", f"cannot read the file: {exc}", source)]) from None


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
