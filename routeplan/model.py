"""The scenario model: threats, no-fly zones, constraints, routes.

Everything here is an immutable value: frozen dataclasses whose numpy arrays are
read-only. A :class:`Scenario` validates its geometry when it is built and raises
:class:`~routeplan.errors.ScenarioError` listing *every* problem at once. The YAML
loader (:mod:`routeplan.scenario_io`) builds the same objects and adds file positions.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .core.field import ThreatField
from .core.geo import LocalFrame, unit_metres
from .core.geometry import keep_out_polygon, obstacle_union
from .core.terrain import Terrain
from .core.polyline import polyline_length
from .errors import InputError, ScenarioError, ScenarioIssue

__all__ = [
    "Threat",
    "Detection",
    "OBJECTIVES",
    "range_problem",
    "threat_part",
    "NoFlyZone",
    "Constraints",
    "Kinematics",
    "Scenario",
    "Vehicle",
    "Rendezvous",
    "Route",
    "RouteplanWarning",
    "THREAT_KINDS",
    "default_bounds",
]

THREAT_KINDS = ("radar", "passive")
_LAW = {"radar": 4, "passive": 2}


class RouteplanWarning(UserWarning):
    """A scenario was accepted after an automatic repair (e.g. merged coincident sites)."""


def _is_number(v):
    """A real number, not a bool (True is no power)."""
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _frozen_array(x, name, shape_tail=(2,)):
    """``x`` as a read-only float array whose last axis is (x, y); InputError naming ``name``."""
    try:
        arr = np.array(x, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be numbers ([x, y] points), got {x!r}") from None
    if arr.ndim == 0 or arr.shape[-len(shape_tail):] != shape_tail:
        raise InputError(f"{name} must be [x, y] points (trailing shape {shape_tail}), got shape {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Threat:
    """A point threat.

    Parameters
    ----------
    id : str
        Unique name within the scenario.
    position : array_like, shape (2,)
        Site position (scenario length units).
    power : float
        Relative power α > 0; exposure is α ∫ ds / r⁴ (radar) or α ∫ ds / r² (passive).
    kind : {"radar", "passive"}
        Radar (1/r⁴, Eq. 3.1) or passive sensor (1/r², Eq. 4.1).
    keep_out : float or None
        Optional radius the route must stay outside of.
    elevation : float
        Height of the site (scenario length units, the reference of the scenario's
        ``altitude``); ranges are 3-D, so a route above the site is finite over it.
    max_range, min_range : float or None
        The threat counts only where its 3-D range is within ``[min_range, max_range]``.
    detection : Detection or None
        Its detection model (cumulative hazard): what makes its exposure a probability.
    """

    id: str
    position: np.ndarray
    power: float = 1.0
    kind: str = "radar"
    keep_out: float | None = None
    elevation: float = 0.0
    max_range: float | None = None
    min_range: float | None = None
    detection: "Detection | None" = None

    def __post_init__(self):
        object.__setattr__(self, "position", _frozen_array(self.position, "position"))
        if self.position.shape != (2,) or not np.all(np.isfinite(self.position)):
            raise InputError(f"threat {self.id!r}: position must be [x, y] of finite numbers, got {self.position}")
        if not (_is_number(self.power) and math.isfinite(self.power) and self.power > 0):
            raise InputError(f"threat {self.id!r}: power must be a finite number > 0, got {self.power!r}")
        object.__setattr__(self, "power", float(self.power))
        if self.kind not in THREAT_KINDS:
            raise InputError(f"threat {self.id!r}: kind must be one of {THREAT_KINDS}, got {self.kind!r}")
        if self.keep_out is not None and not (_is_number(self.keep_out) and math.isfinite(self.keep_out)
                                              and self.keep_out > 0):
            raise InputError(f"threat {self.id!r}: keep_out must be None or a finite number > 0, "
                             f"got {self.keep_out!r}")
        if not (_is_number(self.elevation) and math.isfinite(self.elevation)):
            raise InputError(f"threat {self.id!r}: elevation must be a finite number, got {self.elevation!r}")
        object.__setattr__(self, "elevation", float(self.elevation))
        problem = range_problem(self.min_range, self.max_range)
        if problem:
            raise InputError(f"threat {self.id!r}: {problem}")
        if self.detection is not None and not isinstance(self.detection, Detection):
            raise InputError(f"threat {self.id!r}: detection must be a Detection or None, got {self.detection!r}")

    @property
    def range_limited(self) -> bool:
        """True when the threat counts only within a range interval."""
        return self.max_range is not None or bool(self.min_range)

    def signature(self):
        """Everything but the id, the power and the keep-out: threats equal in it may merge."""
        return (self.kind, self.elevation, self.min_range or 0.0, self.max_range, self.detection)

    @property
    def law(self) -> int:
        """Range exponent of the exposure integrand (4 radar, 2 passive)."""
        return _LAW[self.kind]

    def __repr__(self):
        x, y = self.position
        extra = "".join(f", {n}={getattr(self, n):g}" for n in ("elevation", "min_range", "max_range")
                        if getattr(self, n))
        return f"Threat({self.id!r}, ({x:g}, {y:g}), power={self.power:g}, kind={self.kind!r}{extra})"


@dataclass(frozen=True)
class Detection:
    """A threat's detection model: the cumulative hazard (glimpse) model of
    :mod:`routeplan.detection`, ``P_d = 1 - exp(-rate_scale · J)`` for its exposure J.

    Parameters
    ----------
    rate_scale : float
        k > 0: detections per unit of exposure (1 when the power was calibrated with
        :func:`routeplan.detection.calibrated_power`).
    """

    rate_scale: float = 1.0

    def __post_init__(self):
        if not (_is_number(self.rate_scale) and math.isfinite(self.rate_scale) and self.rate_scale > 0):
            raise InputError(f"detection rate_scale must be a finite number > 0, got {self.rate_scale!r}")
        object.__setattr__(self, "rate_scale", float(self.rate_scale))


def range_problem(min_range, max_range):
    """Why ``(min_range, max_range)`` is not a range interval, or None."""
    for name, v, low in (("max_range", max_range, "> 0"), ("min_range", min_range, ">= 0")):
        if v is not None and not (_is_number(v) and math.isfinite(v) and (v > 0 if name == "max_range" else v >= 0)):
            return f"{name} must be None or a finite number {low}, got {v!r}"
    if min_range is not None and max_range is not None and not min_range < max_range:
        return f"min_range {min_range:g} must be below max_range {max_range:g}"
    return None


@dataclass(frozen=True, eq=False)
class NoFlyZone:
    """A polygon the route must not enter.

    Parameters
    ----------
    id : str
    polygon : array_like, shape (K, 2)
        Vertices in order (open or closed ring), K >= 3.
    """

    id: str
    polygon: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "polygon", _frozen_array(self.polygon, "polygon"))
        if not np.all(np.isfinite(self.polygon)):
            raise InputError(f"no-fly zone {self.id!r}: polygon vertices must be finite numbers")
        problem = polygon_problem(self.polygon)
        if problem:
            raise InputError(f"no-fly zone {self.id!r}: the polygon {problem}")

    @cached_property
    def shape(self):
        """The polygon as a :class:`shapely.Polygon`."""
        from shapely.geometry import Polygon

        return Polygon(self.polygon)


@dataclass(frozen=True)
class Constraints:
    """Route constraints.

    Parameters
    ----------
    max_length : float or None
        Hard upper bound on the route length.
    length_price : float
        λ >= 0: the plan objective is ``exposure + λ · length`` (Lagrangian form of a
        length constraint, Eqs. 5.11 / 6.21).
    max_detection_probability : float or None
        Upper bound on the route's probability of detection (every threat needs a
        detection model): the plan is the shortest route of the exposure-length front
        that meets it (the length price found by bisection, Sec. 5.3.2).
    """

    max_length: float | None = None
    length_price: float = 0.0
    max_detection_probability: float | None = None

    def __post_init__(self):
        p = self.max_detection_probability
        if p is not None and not (_is_number(p) and 0 < p < 1):
            raise InputError(f"max_detection_probability must be None or a number in (0, 1), got {p!r}")
        if self.max_length is not None and not (_is_number(self.max_length) and math.isfinite(self.max_length)
                                                and self.max_length > 0):
            raise InputError(f"max_length must be None or a finite number > 0, got {self.max_length!r}")
        if not (_is_number(self.length_price) and math.isfinite(self.length_price) and self.length_price >= 0):
            raise InputError(f"length_price must be a finite number >= 0, got {self.length_price!r}")


@dataclass(frozen=True)
class Kinematics:
    """What the vehicle can fly: its turn radius and, optionally, the headings it must
    start and end with (a flyable plan, ``routeplan.planning.flyable``).

    Parameters
    ----------
    turn_radius : float
        Minimum turn radius (> 0, scenario length units).
    start_heading, goal_heading : float or None
        Headings at the start and at the goal, in **radians** counter-clockwise from +x
        (the YAML schema takes degrees); None leaves them free.
    """

    turn_radius: float
    start_heading: float | None = None
    goal_heading: float | None = None

    def __post_init__(self):
        if not (_is_number(self.turn_radius) and math.isfinite(self.turn_radius) and self.turn_radius > 0):
            raise InputError(f"vehicle turn_radius must be a finite number > 0, got {self.turn_radius!r}")
        object.__setattr__(self, "turn_radius", float(self.turn_radius))
        for name in ("start_heading", "goal_heading"):
            v = getattr(self, name)
            if v is not None and not (_is_number(v) and math.isfinite(v)):
                raise InputError(f"vehicle {name} must be None or a finite angle (radians), got {v!r}")
            if v is not None:
                object.__setattr__(self, name, float(v))


def default_bounds(points, margin_fraction=0.5):
    """Bounding box of ``points`` grown by ``margin_fraction`` of its larger side.

    Parameters
    ----------
    points : array_like, shape (K, 2)
    margin_fraction : float

    Returns
    -------
    tuple of float
        ``(xmin, ymin, xmax, ymax)``; the margin is at least 1 unit when all points
        coincide.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    extent = float(max(hi - lo))
    margin = margin_fraction * extent if extent > 0 else 1.0
    return (float(lo[0] - margin), float(lo[1] - margin), float(hi[0] + margin), float(hi[1] + margin))


@dataclass(frozen=True, eq=False)
class Scenario:
    """A planning problem.

    Parameters
    ----------
    threats : sequence of Threat
    start, goal : array_like, shape (2,)
    bounds : tuple (xmin, ymin, xmax, ymax) or None
        Operating area; ``None`` uses :func:`default_bounds` of every point given.
    no_fly : sequence of NoFlyZone
    constraints : Constraints
    name : str
    source : str or None
        File the scenario was read from, if any.
    vehicle : Kinematics or None
        Turn radius and headings: when given, plans are flyable (arcs and segments).
    altitude : float
        Height of the route above the reference of the sites' ``elevation`` (scenario
        length units): every range is 3-D.
    units : {"m", "km", "nmi"} or None
        Length unit of every coordinate, altitude and range; None: unitless.
    frame : LocalFrame or None
        The local plane of a geographic scenario (positions were given as lat/lon).
    objective : {"exposure", "detection"}
        What the planner minimises: the exposure (powers as given) or the cumulative
        detection hazard, -log(1 - P_d) (each power times its threat's rate scale; every
        threat needs a detection model).
    terrain : Terrain or None
        The ground (:mod:`routeplan.core.terrain`): each threat counts only where its
        line of sight to the route clears it. The route's altitude must clear the
        highest ground (terrain-following altitudes are not modelled).

    Raises
    ------
    ScenarioError
        Listing every geometric problem (start on a site, outside bounds, ...).

    Notes
    -----
    Coincident sites of the same kind are merged (powers summed, the larger keep-out
    kept) with a :class:`RouteplanWarning`; the merged threat's id joins both ids with
    ``+``.
    """

    threats: tuple
    start: np.ndarray
    goal: np.ndarray
    bounds: tuple | None = None
    no_fly: tuple = ()
    constraints: Constraints = field(default_factory=Constraints)
    name: str = "scenario"
    source: str | None = None
    vehicle: Kinematics | None = None
    altitude: float = 0.0
    units: str | None = None
    frame: LocalFrame | None = None
    objective: str = "exposure"
    terrain: Terrain | None = None

    def __post_init__(self):
        if self.vehicle is not None and not isinstance(self.vehicle, Kinematics):
            raise InputError(f"vehicle must be a Kinematics or None, got {self.vehicle!r}")
        _check_world(self)
        object.__setattr__(self, "threats", tuple(self.threats))
        object.__setattr__(self, "no_fly", tuple(self.no_fly))
        object.__setattr__(self, "start", _frozen_array(self.start, "start"))
        object.__setattr__(self, "goal", _frozen_array(self.goal, "goal"))
        issues = [ScenarioIssue(path, msg) for path, msg in geometry_issues(self)]
        if issues:
            raise ScenarioError(issues)
        merged, notes = _merge_coincident(self.threats)
        for note in notes:
            warnings.warn(note, RouteplanWarning, stacklevel=3)
        object.__setattr__(self, "threats", merged)
        if self.bounds is None:
            object.__setattr__(self, "bounds", default_bounds(self._all_points()))
        else:
            object.__setattr__(self, "bounds", tuple(float(v) for v in self.bounds))

    def _all_points(self):
        pts = [self.start, self.goal] + [t.position for t in self.threats]
        pts += [p for z in self.no_fly for p in z.polygon]
        return np.array(pts, dtype=float)

    def threat_arrays(self):
        """Sites (N, 2), powers (N,), laws (N,) of the threats, cached, read-only.

        The plane's view only: exposures are computed on :attr:`field`, which adds the
        route's height above each site and the range limits."""
        return self._arrays

    @cached_property
    def exposure_field(self):
        """The threats as a :class:`~routeplan.core.field.ThreatField`, powers as given."""
        sites, powers, laws = self._arrays
        lo = [t.min_range or 0.0 for t in self.threats]
        hi = [np.inf if t.max_range is None else t.max_range for t in self.threats]
        offsets = [self.altitude - t.elevation for t in self.threats]
        return ThreatField(sites, powers, laws, offsets, lo, hi, self.terrain, self.altitude, self.bounds)

    @cached_property
    def hazard_scales(self):
        """Each threat's detection rate scale (N,), NaN where it has no detection model."""
        return np.array([np.nan if t.detection is None else t.detection.rate_scale for t in self.threats])

    @cached_property
    def field(self):
        """What the planner minimises: :attr:`exposure_field`, its powers times the rate
        scales when ``objective`` is ``"detection"``."""
        if self.objective == "detection":
            return self.exposure_field.scaled(self.hazard_scales)
        return self.exposure_field

    @property
    def has_detection(self):
        """True when every threat has a detection model (and there is one)."""
        return bool(self.threats) and not np.any(np.isnan(self.hazard_scales))

    @cached_property
    def _arrays(self):
        sites = np.array([t.position for t in self.threats], dtype=float).reshape(-1, 2)
        powers = np.array([t.power for t in self.threats], dtype=float)
        laws = np.array([t.law for t in self.threats], dtype=int)
        for a in (sites, powers, laws):
            a.setflags(write=False)
        return sites, powers, laws

    @cached_property
    def field_points(self):
        """Every site, the start, the goal and the no-fly vertices, (K, 2), read-only."""
        pts = self._all_points()
        pts.setflags(write=False)
        return pts

    @cached_property
    def field_box(self):
        """Corners ``(lo, hi)`` of the box around :attr:`field_points`."""
        pts = self.field_points
        return pts.min(axis=0), pts.max(axis=0)

    @cached_property
    def field_frame(self):
        """Centre (2,) and extent (float) of the threat field, the start and the goal.

        The centre and the larger side of :attr:`field_box`. Planners take their length
        scales (node merging, margins, finite-difference steps) from it, never from the
        bounds, so that a larger operating area cannot change the answer where it does
        not matter.
        """
        lo, hi = self.field_box
        centre = 0.5 * (lo + hi)
        centre.setflags(write=False)
        return centre, float(max(hi - lo))

    @cached_property
    def obstacles(self):
        """No-fly polygons and keep-out discs as disjoint shapely polygons (a tuple).

        Their union (:func:`routeplan.core.geometry.obstacle_union`), with each keep-out
        disc as its circumscribed polygon: every feasibility test and every planner
        works on it.
        """
        polys = [z.shape for z in self.no_fly]
        polys += [keep_out_polygon(t.position, t.keep_out) for t in self.threats if t.keep_out]
        return tuple(obstacle_union(polys, self.bounds, self.field_frame[1]))

    @property
    def length_price(self) -> float:
        """λ of the objective ``exposure + λ · length``."""
        return self.constraints.length_price

    def replace(self, **changes):
        """A copy with some fields changed (validated again)."""
        fields = dict(
            threats=self.threats, start=self.start, goal=self.goal, bounds=self.bounds,
            no_fly=self.no_fly, constraints=self.constraints, name=self.name, source=self.source,
            vehicle=self.vehicle, altitude=self.altitude, units=self.units, frame=self.frame,
            objective=self.objective, terrain=self.terrain,
        )
        fields.update(changes)
        return Scenario(**fields)

    def __repr__(self):
        return (
            f"Scenario({self.name!r}, {len(self.threats)} threats, start={tuple(map(float, self.start))}, "
            f"goal={tuple(map(float, self.goal))}, bounds={self.bounds})"
        )


@dataclass(frozen=True, eq=False)
class Route:
    """A polyline route.

    Parameters
    ----------
    waypoints : array_like, shape (M, 2)
        Vertices, start first, M >= 2 (read-only copy).
    """

    waypoints: np.ndarray

    def __post_init__(self):
        wp = _frozen_array(self.waypoints, "waypoints")
        if wp.ndim != 2 or wp.shape[0] < 2:
            raise ValueError("a route needs at least 2 waypoints of shape (M, 2)")
        object.__setattr__(self, "waypoints", wp)

    @property
    def length(self) -> float:
        """Euclidean length."""
        return polyline_length(self.waypoints)

    def exposure(self, threats) -> float:
        """Exact exposure to ``threats`` (see :func:`routeplan.exposure.route_exposure`)."""
        from .core.exposure import route_exposure

        return route_exposure(self.waypoints, threats)


# --------------------------------------------------------------------------- checks


def _finite_point(p):
    if type(p) is np.ndarray and p.shape == (2,) and p.dtype == np.float64:  # the common case, fast
        return p if math.isfinite(p[0]) and math.isfinite(p[1]) else None
    try:
        arr = np.asarray(p, dtype=float)
    except (TypeError, ValueError):
        return None
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        return None
    return arr


def polygon_problem(vertices):
    """Why ``vertices`` is not a valid simple polygon, or None if it is.

    Parameters
    ----------
    vertices : array_like, shape (K, 2)

    Returns
    -------
    str or None
    """
    from shapely.geometry import Polygon
    from shapely.validation import explain_validity

    pts = np.asarray(vertices, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        return "must be a list of [x, y] vertices"
    if len(pts) >= 2 and np.array_equal(pts[0], pts[-1]):
        pts = pts[:-1]
    if len(np.unique(pts, axis=0)) < 3:
        return f"needs at least 3 distinct vertices, got {len(np.unique(pts, axis=0))}"
    poly = Polygon(pts)
    if not poly.is_valid:
        return f"is not a simple polygon ({explain_validity(poly)})"
    if poly.area <= 0.0:
        return "has zero area"
    return None


OBJECTIVES = ("exposure", "detection")


def _check_world(scn):
    """Altitude, units, frame and objective of a scenario (InputError naming the field)."""
    if not (_is_number(scn.altitude) and math.isfinite(scn.altitude)):
        raise InputError(f"altitude must be a finite number, got {scn.altitude!r}")
    object.__setattr__(scn, "altitude", float(scn.altitude))
    if scn.units is not None:
        unit_metres(scn.units)
    if scn.frame is not None and not isinstance(scn.frame, LocalFrame):
        raise InputError(f"frame must be a LocalFrame or None, got {scn.frame!r}")
    if scn.frame is not None and scn.units != scn.frame.units:
        raise InputError(f"units {scn.units!r} differ from the frame's units {scn.frame.units!r}")
    terrain = getattr(scn, "terrain", None)
    if terrain is not None:
        if not isinstance(terrain, Terrain):
            raise InputError(f"terrain must be a Terrain or None, got {terrain!r}")
        if scn.altitude <= terrain.highest:
            raise InputError(f"altitude {scn.altitude:g} does not clear the highest ground {terrain.highest:g} of "
                             "the terrain: the route could fly into it (terrain-following altitudes are not "
                             "modelled)")
    if scn.objective not in OBJECTIVES:
        raise InputError(f"objective must be one of {OBJECTIVES}, got {scn.objective!r}")
    missing = [t.id for t in scn.threats if t.detection is None]
    needs = scn.objective == "detection" or scn.constraints.max_detection_probability is not None
    if needs and missing:
        what = "objective 'detection'" if scn.objective == "detection" else "max_detection_probability"
        raise InputError(f"{what} needs a detection model on every threat; none on {', '.join(map(repr, missing))}")
    if scn.constraints.max_detection_probability is not None and (
            scn.constraints.max_length is not None or scn.constraints.length_price):
        raise InputError("max_detection_probability finds its own length price: give it without max_length "
                         "and length_price")


def _merge_coincident(threats):
    """Merge threats at identical positions that differ only in power (and keep-out);
    returns (threats, notes)."""
    out, notes = [], []
    index = {}
    for t in threats:
        key = (float(t.position[0]), float(t.position[1])) + t.signature()
        if key in index:
            i = index[key]
            prev = out[i]
            keep = [k for k in (prev.keep_out, t.keep_out) if k is not None]
            out[i] = Threat(
                f"{prev.id}+{t.id}", prev.position, prev.power + t.power, t.kind,
                max(keep) if keep else None, t.elevation, t.max_range, t.min_range, t.detection,
            )
            notes.append(
                f"threats {prev.id!r} and {t.id!r} are at the same position: merged into one "
                f"{t.kind} of power {prev.power + t.power:g}"
            )
        else:
            index[key] = len(out)
            out.append(t)
    return tuple(out), notes


def geometry_issues(scn):
    """Every geometric problem of a scenario, as ``(field_path, message)`` pairs.

    Works on a :class:`Scenario` (its fields already typed); the YAML loader calls
    :func:`geometry_issues_from_parts` with whatever parts passed the schema.
    """
    return geometry_issues_from_parts(
        threats=[threat_part(t, scn.altitude) for t in scn.threats],
        start=scn.start,
        goal=scn.goal,
        bounds=scn.bounds,
        no_fly=[(z.id, z.polygon) for z in scn.no_fly],
        constraints=scn.constraints,
        check_ids=True,
    )


def threat_part(t, altitude=0.0):
    """A threat as the checks' tuple ``(id, position, power, kind, keep_out, extra)``."""
    return (t.id, t.position, t.power, t.kind, t.keep_out,
            {"signature": t.signature(), "planar": altitude == t.elevation and not t.min_range})


def duplicate_id_issues(ids, key):
    """``(field_path, message)`` for every repeated id in ``ids`` (None entries skipped)."""
    what = {"threats": "threat", "no_fly": "no-fly zone"}.get(key, key)
    seen, out = {}, []
    for i, ident in enumerate(ids):
        if ident is None:
            continue
        if ident in seen:
            out.append((f"{key}[{i}].id", f"duplicate {what} id {ident!r} (also {key}[{seen[ident]}])"))
        else:
            seen[ident] = i
    return out


def geometry_issues_from_parts(threats, start, goal, bounds=None, no_fly=(), constraints=None,
                               check_ids=False):
    """Geometric checks on scenario parts; any part may be None (skipped).

    Parameters
    ----------
    threats : list of (id, position, power, kind, keep_out) or None entries
    start, goal : array_like (2,) or None
    bounds : (xmin, ymin, xmax, ymax) or None
    no_fly : list of (id, polygon) or None entries
    constraints : Constraints or None
    check_ids : bool
        Also report duplicate ids (the YAML loader checks them on the raw document).

    Returns
    -------
    list of (str, str)
        ``(field_path, message)`` for every problem found.
    """
    issues = []
    for name, p in (("start", start), ("goal", goal)):
        if p is not None and _finite_point(p) is None:
            issues.append((name, f"{name} must be [x, y] of finite numbers"))
    start = None if start is None else _finite_point(start)
    goal = None if goal is None else _finite_point(goal)
    if check_ids:
        issues += duplicate_id_issues([None if t is None else t[0] for t in threats], "threats")
        issues += duplicate_id_issues([None if z is None else z[0] for z in no_fly], "no_fly")
    if start is not None and goal is not None and np.array_equal(start, goal):
        issues.append(("goal", "goal is the same point as start"))
    endpoints = [(name, p) for name, p in (("start", start), ("goal", goal)) if p is not None]
    issues += _threat_issues(threats, start, goal, endpoints)
    issues += _bounds_issues(bounds, endpoints)
    issues += _no_fly_issues(no_fly, endpoints)
    issues += _constraint_issues(constraints, start, goal)
    issues += _scale_issues(endpoints, threats, no_fly, bounds)
    return issues


def _threat_issues(threats, start, goal, endpoints):
    """Kinds, powers, keep-out radii and positions of the threats, and the endpoints near them."""
    if _threats_clearly_fine(threats, start, goal, endpoints):
        return []
    issues, by_pos = [], {}
    for i, item in enumerate(threats):
        if item is None:
            continue
        tid, pos, power, kind, keep = item[:5]
        extra = item[5] if len(item) > 5 else {"signature": (kind,), "planar": True}
        if kind not in THREAT_KINDS:
            issues.append((f"threats[{i}].kind", f"kind must be one of {THREAT_KINDS}, got {kind!r}"))
        if not (isinstance(power, (int, float)) and math.isfinite(power) and power > 0):
            issues.append((f"threats[{i}].power", f"power must be a finite number > 0, got {power!r}"))
        if keep is not None and not (math.isfinite(keep) and keep > 0):
            issues.append((f"threats[{i}].keep_out", f"keep_out must be a finite number > 0, got {keep!r}"))
            keep = None
        pos = _finite_point(pos)
        if pos is None:
            issues.append((f"threats[{i}].position", "position must be [x, y] of finite numbers"))
            continue
        key = (float(pos[0]), float(pos[1]))
        if key in by_pos and by_pos[key][1] != extra["signature"]:
            j = by_pos[key][0]
            other = threats[j][3]
            why = ("sites of different kinds cannot share a position" if other != kind else
                   "threats at one position must agree in elevation, ranges and detection (they merge)")
            issues.append((f"threats[{i}].position",
                           f"{kind} {tid!r} is at the same position as {other} {threats[j][0]!r} "
                           f"(threats[{j}]); {why}"))
        by_pos.setdefault(key, (i, extra["signature"]))
        if extra["planar"]:
            issues += _near_site_issues(endpoints, start, goal, i, tid, pos, keep)
        else:
            issues += _near_site_issues(endpoints, None, None, i, tid, pos, keep, on_site=False)
    return issues


def _threats_clearly_fine(threats, start, goal, endpoints):
    """Would :func:`_threat_issues` find nothing? Decided on arrays, conservatively.

    True only when every threat has a known kind, a finite power > 0, a finite keep-out
    > 0 or none, a finite position of its own, and every endpoint is farther from it than
    the limits by a relative margin of 1e-9 (far beyond the last bit in which ``np.hypot``
    and ``math.hypot`` may differ); anything else, or any doubt, is left to the loop,
    which names it (with the scale check on arrays too, a scenario of a thousand threats
    is built in 2.9 ms instead of 5.5: ``benchmarks/RESULTS.md``).
    """
    n = len(threats)
    if n == 0 or any(t is None or len(t) < 6 for t in threats):
        return n == 0
    kinds = {t[3] for t in threats}
    powers = [t[2] for t in threats]
    keeps = [t[4] for t in threats]
    if not (kinds <= set(THREAT_KINDS) and all(type(v) in (int, float) for v in powers)
            and all(k is None or type(k) in (int, float) for k in keeps)):
        return False
    try:
        pos = np.array([t[1] for t in threats], dtype=float)
    except (TypeError, ValueError):
        return False
    power = np.array(powers, float)
    given = np.array([k is not None for k in keeps])
    keep = np.array([0.0 if k is None else k for k in keeps], float)  # 0: none
    if pos.shape != (n, 2) or not (np.all(np.isfinite(pos)) and np.all(np.isfinite(power) & (power > 0))
                                   and np.all(np.isfinite(keep)) and np.all(keep[given] > 0)):
        return False
    order = np.lexsort((pos[:, 1], pos[:, 0]))
    if n > 1 and np.any(np.all(np.diff(pos[order], axis=0) == 0.0, axis=1)):
        return False  # threats sharing a position: the loop decides
    planar = np.array([bool(t[5]["planar"]) for t in threats])
    span = math.hypot(goal[0] - start[0], goal[1] - start[1]) if start is not None and goal is not None else None
    margin = 1.0 + 1e-9
    for _, p in endpoints:
        dist = np.hypot(pos[:, 0] - p[0], pos[:, 1] - p[1])
        if np.any(dist <= keep * margin):  # a keep-out reached, or (keep 0) an endpoint on a site
            return False
        if span is not None and np.any(planar & (dist < NEAR_SITE_LIMIT * span * margin)):
            return False
    return True


def _near_site_issues(endpoints, start, goal, i, tid, pos, keep, on_site=True):
    """Endpoints on threat ``i``, too near it to plan, or inside its keep-out radius
    (``on_site=False``: the route passes above the site, so only the keep-out counts)."""
    issues = []
    span = math.hypot(goal[0] - start[0], goal[1] - start[1]) if start is not None and goal is not None else None
    for name, p in endpoints:
        dist = math.hypot(p[0] - pos[0], p[1] - pos[1])
        if dist == 0.0 and on_site:
            issues.append((name, f"{name} is on threat {tid!r} (threats[{i}]): its exposure would be infinite"))
        elif span is not None and dist < NEAR_SITE_LIMIT * span:
            issues.append((name, f"{name} is {dist:.3g} from threat {tid!r} (threats[{i}]), less than "
                                 f"{NEAR_SITE_LIMIT:g} of the start-goal distance: its exposure (about "
                                 "1/distance^3) is beyond what can be planned; move it or give the threat a "
                                 "keep_out"))
        elif keep is not None and dist <= keep:
            issues.append((name, f"{name} is inside the keep-out radius {keep:g} of threat {tid!r} "
                                 f"(threats[{i}], distance {dist:.6g})"))
    return issues


def _bounds_issues(bounds, endpoints):
    """The bounds' shape and order, and endpoints outside them."""
    if bounds is None:
        return []
    b = np.asarray(bounds, dtype=float)
    if b.shape != (4,) or not np.all(np.isfinite(b)):
        return [("bounds", "bounds must be [xmin, ymin, xmax, ymax] of finite numbers")]
    if not (b[0] < b[2] and b[1] < b[3]):
        return [("bounds", f"bounds need xmin < xmax and ymin < ymax, got {list(map(float, b))}")]
    return [(name, f"{name} ({p[0]:g}, {p[1]:g}) is outside bounds {list(map(float, b))}")
            for name, p in endpoints if not (b[0] <= p[0] <= b[2] and b[1] <= p[1] <= b[3])]


def _no_fly_issues(no_fly, endpoints):
    """Invalid no-fly polygons, and endpoints inside one."""
    from shapely.geometry import Point, Polygon

    issues = []
    for i, item in enumerate(no_fly):
        if item is None:
            continue
        zid, poly = item
        problem = polygon_problem(poly)
        if problem:
            issues.append((f"no_fly[{i}].polygon", f"no-fly zone {zid!r} {problem}"))
            continue
        shape = Polygon(np.asarray(poly, float))
        issues += [(name, f"{name} ({p[0]:g}, {p[1]:g}) is inside no-fly zone {zid!r} (no_fly[{i}])")
                   for name, p in endpoints if shape.covers(Point(p))]
    return issues


def _constraint_issues(constraints, start, goal):
    """A max_length shorter than the straight line (a :class:`Constraints` checks its own numbers)."""
    if constraints is None:
        return []
    issues = []
    if constraints.max_length is not None and start is not None and goal is not None:
        direct = float(np.hypot(*(goal - start)))
        if constraints.max_length < direct:
            issues.append(("constraints.max_length",
                           f"max_length {constraints.max_length:g} is shorter than the straight line "
                           f"from start to goal ({direct:.6g}): no route can meet it"))
    return issues


NEAR_SITE_LIMIT = 1e-9
"""Closest an endpoint may be to a threat, relative to the start-goal distance."""
COORDINATE_LIMIT = 1e50
"""Largest coordinate magnitude accepted: the exposure kernel is exact to rounding for
fields from 1e-60 to 1e76 in size; beyond 1e77 its fourth powers overflow."""
RELATIVE_EXTENT_LIMIT = 1e-8
"""Smallest field extent accepted, relative to the largest coordinate: positions carry
rounding of 1e-16 of their magnitude, which must stay far below the field's size."""


def _threat_positions(threats):
    """``(indices, positions (K, 2))`` of the threat parts whose position is a finite
    point: in one array conversion when every position converts (the usual case), else
    point by point."""
    items = [(i, t[1]) for i, t in enumerate(threats) if t is not None]
    try:
        pos = np.array([p for _, p in items], dtype=float)
        if pos.shape != (len(items), 2):
            raise ValueError
    except (TypeError, ValueError):
        kept = [(i, _finite_point(p)) for i, p in items]
        kept = [(i, p) for i, p in kept if p is not None]
        return np.array([i for i, _ in kept], int), np.array([p for _, p in kept], float).reshape(-1, 2)
    ok = np.isfinite(pos).all(axis=1)
    return np.array([i for i, _ in items], int)[ok], pos[ok]


def _scale_issues(endpoints, threats, no_fly, bounds):
    """Coordinates outside the range the planner computes exactly, with the field to fix."""
    labels = [name for name, _ in endpoints]  # a field path per point, or its threat's index
    blocks = [np.array([p for _, p in endpoints], float).reshape(-1, 2)]
    index, pos = _threat_positions(threats)
    labels += list(index)
    blocks.append(pos)
    for i, z in enumerate(no_fly):
        if z is not None and polygon_problem(z[1]) is None:
            vertices = np.asarray(z[1], float)
            labels += [f"no_fly[{i}].polygon"] * len(vertices)
            blocks.append(vertices)
    pts = np.vstack(blocks)

    def name(k):
        label = labels[k]
        return label if isinstance(label, str) else f"threats[{label}].position"

    issues = []
    size = np.abs(pts).max(axis=1, initial=0.0)
    over = np.flatnonzero(size > COORDINATE_LIMIT)
    if over.size:  # the first one, named
        k = over[0]
        return [(name(k), f"coordinate {float(size[k]):g} is beyond +-{COORDINATE_LIMIT:g}, the range "
                          "routeplan computes exactly: express the scenario in larger units")]
    if bounds is not None:
        b = np.asarray(bounds, dtype=float)
        if b.shape == (4,) and np.all(np.isfinite(b)) and float(np.abs(b).max()) > COORDINATE_LIMIT:
            issues.append(("bounds", f"bounds reach {float(np.abs(b).max()):g}, beyond +-{COORDINATE_LIMIT:g}, the "
                                     "range routeplan computes exactly"))
    if len(pts) >= 2:
        extent = float((pts.max(axis=0) - pts.min(axis=0)).max())
        far = float(np.abs(pts).max())
        if extent < 1.0 / COORDINATE_LIMIT:
            issues.append((name(0), f"the scenario spans only {extent:g}, below {1 / COORDINATE_LIMIT:g}, "
                                    "the range routeplan computes exactly: express it in smaller units"))
        elif extent < RELATIVE_EXTENT_LIMIT * far:
            issues.append((name(0), f"the scenario spans {extent:g} at {far:g} from the origin: its "
                                    f"coordinates' rounding exceeds {RELATIVE_EXTENT_LIMIT:g} of its "
                                    "size; move the origin near the field"))
    return issues


@dataclass(frozen=True, eq=False)
class Vehicle:
    """One air vehicle of a rendezvous (Sec. 6.2).

    Parameters
    ----------
    id : str
    start : array_like, shape (2,)
    max_length : float or None
        Its own length limit (fuel); ``None``: the scenario's ``max_length``, if any.
    """

    id: str
    start: np.ndarray
    max_length: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "start", _frozen_array(self.start, "start"))


@dataclass(frozen=True, eq=False)
class Rendezvous:
    """Several vehicles that must reach one goal at the same time (Sec. 6.2).

    All fly at the same constant speed, so a common arrival time is a common path
    length. Everything but the starts is shared: threats, goal, bounds, no-fly zones,
    constraints.

    Parameters
    ----------
    vehicles : sequence of Vehicle
    threats, goal, bounds, no_fly, constraints, name, source
        As for :class:`Scenario`; ``bounds=None`` covers every start.

    Raises
    ------
    ScenarioError
        Every geometric problem, the vehicles' as ``vehicles[i].start``.
    """

    vehicles: tuple
    threats: tuple
    goal: np.ndarray
    bounds: tuple | None = None
    no_fly: tuple = ()
    constraints: Constraints = field(default_factory=Constraints)
    name: str = "rendezvous"
    source: str | None = None
    altitude: float = 0.0
    units: str | None = None
    frame: LocalFrame | None = None
    objective: str = "exposure"

    def __post_init__(self):
        _check_world(self)
        object.__setattr__(self, "vehicles", tuple(self.vehicles))
        object.__setattr__(self, "threats", tuple(self.threats))
        object.__setattr__(self, "no_fly", tuple(self.no_fly))
        object.__setattr__(self, "goal", _frozen_array(self.goal, "goal"))
        if not self.vehicles:
            raise ScenarioError([ScenarioIssue("vehicles", "a rendezvous needs at least one vehicle")])
        issues = [ScenarioIssue(path, msg) for path, msg in rendezvous_issues_from_parts(
            [(v.id, v.start, v.max_length) for v in self.vehicles],
            [threat_part(t, self.altitude) for t in self.threats], self.goal, self.bounds,
            [(z.id, z.polygon) for z in self.no_fly], self.constraints)]
        if issues:
            raise ScenarioError(issues)
        if self.bounds is None:
            pts = [v.start for v in self.vehicles] + [self.goal] + [t.position for t in self.threats]
            pts += [p for z in self.no_fly for p in z.polygon]
            object.__setattr__(self, "bounds", default_bounds(np.array(pts, float)))
        else:
            object.__setattr__(self, "bounds", tuple(float(v) for v in self.bounds))

    def scenario(self, vehicle):
        """The single-vehicle :class:`Scenario` of ``vehicle`` (a Vehicle, id or index)."""
        if isinstance(vehicle, int):
            vehicle = self.vehicles[vehicle]
        elif isinstance(vehicle, str):
            vehicle = next(v for v in self.vehicles if v.id == vehicle)
        limit = vehicle.max_length if vehicle.max_length is not None else self.constraints.max_length
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RouteplanWarning)  # merges were reported for the rendezvous
            return Scenario(self.threats, vehicle.start, self.goal, self.bounds, self.no_fly,
                            Constraints(limit, self.constraints.length_price), f"{self.name}:{vehicle.id}",
                            self.source, altitude=self.altitude, units=self.units, frame=self.frame,
                            objective=self.objective)

    def __repr__(self):
        return f"Rendezvous({self.name!r}, {len(self.vehicles)} vehicles, {len(self.threats)} threats)"


def rendezvous_issues_from_parts(vehicles, threats, goal, bounds=None, no_fly=(), constraints=None):
    """Geometric checks of a rendezvous: each vehicle's start as a scenario's start.

    Parameters
    ----------
    vehicles : list of (id, start, max_length) or None entries
    threats, goal, bounds, no_fly, constraints
        As for :func:`geometry_issues_from_parts`.

    Returns
    -------
    list of (str, str)
        ``(field_path, message)``; a start's problems are reported at ``vehicles[i].start``,
        a vehicle's length limit at ``vehicles[i].max_length``.
    """
    shared = geometry_issues_from_parts(threats, None, goal, bounds, no_fly, None)
    issues = list(shared)
    ids = duplicate_id_issues([None if v is None else v[0] for v in vehicles], "vehicles")
    issues += ids
    for i, item in enumerate(vehicles):
        if item is None:
            continue
        vid, start, max_length = item
        own = Constraints(max_length if max_length is not None else
                          (constraints.max_length if constraints is not None else None), 0.0)
        for path, msg in geometry_issues_from_parts(threats, start, goal, bounds, no_fly, own):
            if (path, msg) in shared or path.startswith(("threats", "no_fly", "bounds")):
                continue
            if path == "goal":
                path, msg = f"vehicles[{i}].start", f"vehicle {vid!r} starts at the goal"
            elif path == "start":
                path, msg = f"vehicles[{i}].start", f"vehicle {vid!r}: " + msg.replace("start", "its start", 1)
            elif path == "constraints.max_length":
                path = f"vehicles[{i}].max_length" if max_length is not None else "constraints.max_length"
                msg = f"vehicle {vid!r}: {msg}"
            issues.append((path, msg))
    return issues
