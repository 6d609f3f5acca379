"""Study files (YAML, schema version 1) → :class:`StudySpec`.

A study runs ``trials`` seeded random scenarios through several methods. Errors are
reported like scenario errors: every problem at once, each as
``FILE:LINE:COL: field.path: message``.

Schema::

    version: 1
    name: pruning                 # optional, default: file stem
    trials: 200
    seed: 2026                    # root seed; trial i uses SeedSequence(seed, spawn_key=(i,))
    timeout: 60                   # seconds allowed to each method on each trial
    batch_size: 10                # optional: trials per task (default: about 4 tasks per worker)
    methods:                      # methods of routeplan.plan, each with options and a label
      - {name: refined}
      - {name: refined, label: refined_no_prune, options: {prune: false}}
    generator:
      threats: 20                 # or {min: 10, max: 1000, scale: log} or {choices: [10, 100]}
      density: 0.3125             # threats per unit area (the field is a square) ...
      side: null                  # ... or the field's side length
      placement: {kind: uniform}  # uniform | clustered (clusters, spread) | corridor (gap_start, gap_end, jitter)
      power: 1.0                  # or {distribution: uniform, low: 0.5, high: 2} or {distribution: lognormal, mean: 0, sigma: 0.5}
      passive_fraction: 0.0       # share of the threats that are passive sensors
      endpoints: {placement: corners, margin: 0.1, clearance: 0.02, min_separation: 0.5}
      length_price: 1.0           # or [low, high]
      bounds_margin: 0.1          # operating area beyond the endpoints, in field sides
      no_fly: {count: 0, radius: 0.08, vertices: 6}
      altitude: 0.02              # optional: the route's height above the sites, in field sides (or [low, high])
      max_range: [0.1, 0.3]       # optional: each threat's range, in field sides, drawn per threat
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError, model_validator

from ...errors import ScenarioError, ScenarioIssue
from ...io.scenario import StrictModel, pydantic_message
from ...io.yaml import key_position, parse_yaml, path_str, position, read_text

__all__ = ["StudySpec", "MethodSpec", "GeneratorSpec", "load_study", "loads_study", "study_from_dict"]

Real = Annotated[float, Field(strict=False, allow_inf_nan=False)]
Fraction = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
MAX_GENERATED = 100_000
"""Most threats (or no-fly zones) one generated trial may have."""
Count = Annotated[int, Field(ge=0, le=MAX_GENERATED, strict=True)]


class CountSpec(StrictModel):
    """An integer drawn per trial: fixed (a plain number), from ``choices``, or in ``[min, max]``."""

    choices: list[Count] | None = Field(default=None, min_length=1)
    min: Count | None = None
    max: Count | None = None
    scale: Literal["linear", "log"] = "linear"

    @model_validator(mode="before")
    @classmethod
    def _plain_number(cls, value):
        if isinstance(value, int) and not isinstance(value, bool):
            return {"choices": [value]}
        return value

    @model_validator(mode="after")
    def _one_form(self):
        ranged = self.min is not None or self.max is not None
        if self.choices is not None and ranged:
            raise ValueError("give either choices or min/max, not both")
        if self.choices is None:
            if self.min is None or self.max is None:
                raise ValueError("give a number, choices, or both min and max")
            if self.min > self.max:
                raise ValueError(f"min ({self.min}) is larger than max ({self.max})")
            if self.scale == "log" and self.min < 1:
                raise ValueError("a log scale needs min >= 1")
        return self


class RealRangeSpec(StrictModel):
    """A real number drawn uniformly per trial in ``[low, high]`` (a plain number: fixed)."""

    low: Annotated[float, Field(ge=0, allow_inf_nan=False)]
    high: Annotated[float, Field(ge=0, allow_inf_nan=False)]

    @model_validator(mode="before")
    @classmethod
    def _plain(cls, value):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return {"low": value, "high": value}
        if isinstance(value, list) and len(value) == 2:
            return {"low": value[0], "high": value[1]}
        return value

    @model_validator(mode="after")
    def _ordered(self):
        if self.low > self.high:
            raise ValueError(f"low ({self.low}) is larger than high ({self.high})")
        return self


class PowerSpec(StrictModel):
    """Threat powers: ``constant`` (``value``), ``uniform`` in [low, high] or ``lognormal``."""

    distribution: Literal["constant", "uniform", "lognormal"] = "constant"
    value: Positive = 1.0
    low: Positive = 0.5
    high: Positive = 2.0
    mean: Real = 0.0
    sigma: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.5

    @model_validator(mode="before")
    @classmethod
    def _plain(cls, value):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return {"distribution": "constant", "value": value}
        return value

    @model_validator(mode="after")
    def _ordered(self):
        if self.distribution == "uniform" and self.low > self.high:
            raise ValueError(f"low ({self.low}) is larger than high ({self.high})")
        return self


class PlacementSpec(StrictModel):
    """Where the threats go in the square field ``[0, side]²``.

    ``uniform``; ``clustered``: ``clusters`` centres, sites normal about them with
    standard deviation ``spread`` (in field sides); ``corridor``: two rows along the
    field's horizontal mid-line whose gap narrows from ``gap_start`` to ``gap_end``
    (in field sides), each site jittered by ``jitter`` (the trap of the seed's Fig. 6.20).
    """

    kind: Literal["uniform", "clustered", "corridor"] = "uniform"
    clusters: Annotated[int, Field(ge=1, strict=True)] = 3
    spread: Positive = 0.1
    gap_start: Positive = 0.6
    gap_end: Positive = 0.1
    jitter: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.02


class EndpointsSpec(StrictModel):
    """Start and goal: ``corners`` (south-west → north-east, outside the field by
    ``margin`` sides), ``edges`` (west → east at mid-height, outside by ``margin``) or
    ``random`` (inside the field, at least ``min_separation`` sides apart). Threats
    closer than ``clearance`` sides to either endpoint are drawn again.
    """

    placement: Literal["corners", "edges", "random"] = "corners"
    margin: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.1
    clearance: Annotated[float, Field(ge=0, lt=0.5, allow_inf_nan=False)] = 0.02
    min_separation: Annotated[float, Field(gt=0, le=1.2, allow_inf_nan=False)] = 0.5


class NoFlyGenSpec(StrictModel):
    """Random star-shaped no-fly polygons of ``vertices`` corners and radius ``radius``
    (in field sides), clear of every threat and of the endpoints."""

    count: CountSpec = Field(default_factory=lambda: CountSpec(choices=[0]))
    radius: Annotated[float, Field(gt=0, le=0.3, allow_inf_nan=False)] = 0.08
    vertices: Annotated[int, Field(ge=3, le=32, strict=True)] = 6


class GeneratorSpec(StrictModel):
    """How trial scenarios are drawn (see :func:`routeplan.study.generate_scenario`)."""

    threats: CountSpec = Field(default_factory=lambda: CountSpec(choices=[20]))
    density: Positive | None = None
    side: Positive | None = None
    placement: PlacementSpec = Field(default_factory=PlacementSpec)
    power: PowerSpec = Field(default_factory=PowerSpec)
    passive_fraction: Fraction = 0.0
    endpoints: EndpointsSpec = Field(default_factory=EndpointsSpec)
    length_price: RealRangeSpec = Field(default_factory=lambda: RealRangeSpec(low=1.0, high=1.0))
    bounds_margin: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.1
    no_fly: NoFlyGenSpec = Field(default_factory=NoFlyGenSpec)
    altitude: RealRangeSpec | None = None
    """The route's height above the sites, in field sides, drawn per trial (none: 0)."""
    max_range: RealRangeSpec | None = None
    """Each threat's maximum range, in field sides, drawn per threat (none: unlimited)."""

    @model_validator(mode="after")
    def _size(self):
        if self.density is not None and self.side is not None:
            raise ValueError("give density or side, not both")
        return self

    def field_side(self, n):
        """Side of the square field for ``n`` threats."""
        if self.side is not None:
            return float(self.side)
        density = 0.3125 if self.density is None else self.density
        return max(n, 1) ** 0.5 / density ** 0.5


class MethodSpec(StrictModel):
    """One column of the study: a method of :func:`routeplan.plan` with options."""

    name: str
    label: str | None = None
    options: dict[str, Any] = Field(default_factory=dict)

    @property
    def key(self) -> str:
        """The label in the results table (default: the method's name)."""
        return self.label or self.name


class StudySpec(StrictModel):
    """A validated study file."""

    version: Literal[1] = 1
    name: str | None = None
    trials: Annotated[int, Field(ge=1, strict=True)]
    seed: Annotated[int, Field(ge=0, strict=True)]
    timeout: Positive = 60.0
    batch_size: Annotated[int, Field(ge=1, strict=True)] | None = None
    methods: list[MethodSpec] = Field(min_length=1)
    generator: GeneratorSpec = Field(default_factory=GeneratorSpec)

    @property
    def labels(self) -> list[str]:
        """Method labels in the study's order."""
        return [m.key for m in self.methods]

    def config(self) -> dict:
        """The study as plain JSON data."""
        return self.model_dump(mode="json")

    def config_hash(self) -> str:
        """SHA-256 of everything that decides a trial's rows (all but ``trials``,
        ``batch_size`` and ``name``), so a study can be extended or resumed."""
        cfg = self.config()
        for key in ("trials", "batch_size", "name"):
            cfg.pop(key, None)
        return hashlib.sha256(json.dumps(cfg, sort_keys=True).encode()).hexdigest()


def _method_issues(doc, spec_methods, source):
    from ...errors import InputError
    from ...planner import METHODS, check_option

    issues, seen = [], {}
    for i, m in enumerate(spec_methods):
        if m.name not in METHODS:
            issues.append((f"methods[{i}].name", f"unknown method {m.name!r}; choose from {', '.join(sorted(METHODS))}"))
            continue
        allowed = [name for name, *_ in METHODS[m.name].options.describe()] + ["verify"]
        for opt, value in m.options.items():
            if opt not in allowed:
                issues.append((f"methods[{i}].options.{opt}",
                               f"unknown option for {m.name}; it takes {', '.join(allowed) or 'no options'}"))
                continue
            try:
                check_option(opt, value, m.name if opt != "verify" else None)
            except InputError as exc:
                issues.append((f"methods[{i}].options.{opt}", str(exc)))
        if m.key in seen:
            issues.append((f"methods[{i}].label" if m.label else f"methods[{i}].name",
                           f"duplicate method label {m.key!r} (also methods[{seen[m.key]}]); give each a label"))
        seen.setdefault(m.key, i)
    out = []
    for path, msg in issues:
        loc = tuple(int(p) if p.isdigit() else p for p in path.replace("[", ".").replace("]", "").split("."))
        line, col = key_position(doc, loc) if ".options." in path else position(doc, loc)
        out.append(ScenarioIssue(path, msg, source, line, col))
    return out


def _validate(doc, source, default_name):
    if not isinstance(doc, dict):
        raise ScenarioError([ScenarioIssue("", "a study must be a YAML mapping (key: value pairs)", source, 1, 1)])
    try:
        spec = StudySpec.model_validate(doc)
    except ValidationError as exc:
        issues = []
        for err in exc.errors():
            loc = tuple(err["loc"])
            line, col = key_position(doc, loc) if err["type"] == "extra_forbidden" else position(doc, loc)
            issues.append(ScenarioIssue(path_str(loc), pydantic_message(err), source, line, col))
        methods = doc.get("methods")
        if isinstance(methods, list):  # method names and options are checked even when other parts fail
            ok = []
            for m in methods:
                try:
                    ok.append(MethodSpec.model_validate(m))
                except ValidationError:
                    ok.append(MethodSpec(name="refined", label=f"\0{len(ok)}"))
            failed = {i.field for i in issues}
            issues += [i for i in _method_issues(doc, ok, source) if i.field not in failed]
        issues.sort(key=lambda i: (i.line or 0, i.column or 0))
        raise ScenarioError(issues) from None
    issues = _method_issues(doc, spec.methods, source)
    if issues:
        raise ScenarioError(issues)
    if spec.name is None:
        spec = spec.model_copy(update={"name": default_name})
    return spec


def loads_study(text, source="<string>"):
    """Parse a study from YAML text.

    Returns
    -------
    StudySpec

    Raises
    ------
    ScenarioError
        Every problem, each with ``source:line:column``.
    """
    doc = parse_yaml(text, source)
    name = Path(source).stem if source and not source.startswith("<") else "study"
    return _validate(doc, source, name)


def load_study(path):
    """Load and validate a study file.

    Examples
    --------
    >>> from routeplan.study import load_study
    >>> spec = load_study("scenarios/studies/minimax.yaml")
    >>> spec.labels
    ['refined', 'minimax', 'straight']
    """
    text, source = read_text(path)
    return loads_study(text, source)


def study_from_dict(data, name="study"):
    """Validate a plain mapping with the study schema (no file positions)."""
    return _validate(data, None, (data.get("name") if isinstance(data, dict) else None) or name)
