"""Poses and flyable paths: straight segments and arcs of one turn radius.

A :class:`FlightPath` is a start :class:`Pose`, a turn radius and a sequence of legs of
kind ``L`` (left turn, counter-clockwise), ``R`` (right turn) or ``S`` (straight), each
with its length. Its exposure is exact: arcs by :mod:`routeplan.core.arc_exposure`,
segments by :mod:`routeplan.core.exposure`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core.arc_exposure import arc_points
from ..core.field import as_field
from ..errors import InputError

__all__ = ["Pose", "Leg", "FlightPath", "KINDS"]

KINDS = ("L", "R", "S")


def _finite(name, v):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
        raise InputError(f"{name} must be a finite number, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class Pose:
    """Position and heading (radians, counter-clockwise from +x)."""

    x: float
    y: float
    heading: float

    def __post_init__(self):
        for name in ("x", "y", "heading"):
            object.__setattr__(self, name, _finite(f"pose {name}", getattr(self, name)))

    @classmethod
    def of(cls, value):
        """A Pose from a Pose or an ``(x, y, heading)`` triple."""
        if isinstance(value, Pose):
            return value
        try:
            x, y, h = value
        except (TypeError, ValueError):
            raise InputError(f"a pose is (x, y, heading), got {value!r}") from None
        return cls(x, y, h)

    @property
    def position(self) -> np.ndarray:
        return np.array([self.x, self.y])

    @property
    def direction(self) -> np.ndarray:
        return np.array([math.cos(self.heading), math.sin(self.heading)])


@dataclass(frozen=True)
class Leg:
    """One piece of a flight path, with its geometry resolved.

    Attributes
    ----------
    kind : {"L", "R", "S"}
    length : float
    start, end : Pose
    center : ndarray or None
        Centre of the turn circle (arcs only).
    start_angle, sweep : float
        Polar angle of the arc's first point about ``center`` and the signed angle
        swept (> 0 left); 0 for a straight.
    radius : float
        The arc's radius (≥ the path's turn radius); 0 for a straight.
    """

    kind: str
    length: float
    start: Pose
    end: Pose
    center: np.ndarray | None = None
    start_angle: float = 0.0
    sweep: float = 0.0
    radius: float = 0.0


def _advance(pose, kind, length, radius):
    """The leg flown from ``pose`` (Leg with its end pose)."""
    h = pose.heading
    if kind == "S":
        end = Pose(pose.x + length * math.cos(h), pose.y + length * math.sin(h), h)
        return Leg(kind, length, pose, end)
    side = 1.0 if kind == "L" else -1.0
    center = pose.position + side * radius * np.array([-math.sin(h), math.cos(h)])
    start_angle = h - side * math.pi / 2
    sweep = side * length / radius
    a = start_angle + sweep
    end = Pose(center[0] + radius * math.cos(a), center[1] + radius * math.sin(a), h + sweep)
    return Leg(kind, length, pose, end, center, start_angle, sweep, radius)


def _segment(i, seg, radius):
    """A validated (kind, length) or (kind, length, arc radius) segment."""
    if not isinstance(seg, (tuple, list)) or len(seg) not in (2, 3):
        raise InputError(f"segment {i}: expected (kind, length) or (kind, length, radius), got {seg!r}")
    kind, length = seg[0], _finite(f"segment {i} length", seg[1])
    if kind not in KINDS:
        raise InputError(f"segment {i}: kind must be one of {KINDS}, got {kind!r}")
    if length < 0:
        raise InputError(f"segment {i}: length must be >= 0, got {length!r}")
    if len(seg) == 2 or kind == "S":
        return (kind, length)
    rho = _finite(f"segment {i} radius", seg[2])
    if rho < radius * (1 - 1e-12):
        raise InputError(f"segment {i}: arc radius {rho:g} is below the turn radius {radius:g}")
    return (kind, length, max(rho, radius))


@dataclass(frozen=True, eq=False)
class FlightPath:
    """A path of arcs of radius ``radius`` and straight segments.

    Parameters
    ----------
    start : Pose or (x, y, heading)
    radius : float
        Turn radius (> 0).
    segments : sequence of (kind, length) or (kind, length, arc radius)
        ``kind`` in ``"L"``, ``"R"``, ``"S"``; lengths ≥ 0 (path length, so an arc of
        length ℓ and radius ρ turns by ℓ/ρ). An arc's radius defaults to ``radius`` and
        may be larger (a gentler turn), never smaller.
    case : str
        What construction produced the path (e.g. ``"LSL"``, ``"turn-and-dash"``).
    """

    start: Pose
    radius: float
    segments: tuple
    case: str = ""
    legs: tuple = field(init=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "start", Pose.of(self.start))
        r = _finite("turn radius", self.radius)
        if r <= 0:
            raise InputError(f"turn radius must be > 0, got {self.radius!r}")
        object.__setattr__(self, "radius", r)
        segs = [_segment(i, seg, r) for i, seg in enumerate(self.segments)]
        object.__setattr__(self, "segments", tuple(segs))
        legs, pose = [], self.start
        for kind, length, *rho in segs:
            leg = _advance(pose, kind, length, rho[0] if rho else r)
            legs.append(leg)
            pose = leg.end
        object.__setattr__(self, "legs", tuple(legs))

    @property
    def word(self) -> str:
        """The kinds of the legs, e.g. ``"LSR"``."""
        return "".join(seg[0] for seg in self.segments)

    @property
    def length(self) -> float:
        return float(sum(seg[1] for seg in self.segments))

    def end_pose(self) -> Pose:
        """The pose at the end of the path."""
        return self.legs[-1].end if self.legs else self.start

    def sample(self, step, headings=False):
        """Points along the path at most ``step`` apart, every leg's ends included (and
        at least one interior point on every arc).

        Parameters
        ----------
        step : float
            Largest spacing (> 0).
        headings : bool
            Also return the heading at each point.

        Returns
        -------
        ndarray, shape (M, 2), or (points, headings)
        """
        step = _finite("step", step)
        if step <= 0:
            raise InputError(f"step must be > 0, got {step!r}")
        pts, hdg = [self.start.position[None, :]], [np.array([self.start.heading])]
        for leg in self.legs:
            if leg.length == 0:
                continue
            n = max(2 if leg.kind == "S" else 3, int(math.ceil(leg.length / step)) + 1)  # arcs: a midpoint too
            t = np.linspace(0.0, 1.0, n)[1:]
            if leg.kind == "S":
                p = leg.start.position + np.outer(t * leg.length, leg.start.direction)
                h = np.full(t.size, leg.start.heading)
            else:
                p = arc_points(leg.center, leg.radius, leg.start_angle, leg.sweep, n)[1:]
                h = leg.start.heading + leg.sweep * t
            pts.append(p)
            hdg.append(h)
        points = np.concatenate(pts)
        return (points, np.concatenate(hdg)) if headings else points

    def exposure_matrix(self, threats):
        """Exact exposure of each leg to each threat, arc by arc and segment by segment.

        Parameters
        ----------
        threats : Scenario, ThreatField, sequence of Threat, or (sites, powers, laws)
            (a Scenario's ``exposure_field``: heights and range limits included)

        Returns
        -------
        ndarray, shape (len(segments), N)
        """
        field = as_field(threats)
        out = np.zeros((len(self.legs), len(field)))
        if len(field) == 0:
            return out
        arcs = [i for i, leg in enumerate(self.legs) if leg.kind != "S" and leg.length > 0]
        lines = [i for i, leg in enumerate(self.legs) if leg.kind == "S" and leg.length > 0]
        if arcs:
            legs = [self.legs[i] for i in arcs]
            out[arcs] = field.arcs_exposure(np.array([leg.center for leg in legs]), [leg.radius for leg in legs],
                                            [leg.start_angle for leg in legs], [leg.sweep for leg in legs],
                                            per_site=True)
        if lines:
            a = np.array([self.legs[i].start.position for i in lines])
            b = np.array([self.legs[i].end.position for i in lines])
            out[lines] = field.segment_exposure(a, b, per_site=True)
        return out

    def exposure(self, threats, per_leg=False):
        """Exact exposure of the path (see :meth:`exposure_matrix`).

        Returns
        -------
        float, or ndarray of shape (len(segments),) when ``per_leg``
        """
        per = self.exposure_matrix(threats).sum(axis=1)
        return per if per_leg else float(per.sum())

    def profile(self, threats, step):
        """Points at most ``step`` apart with the exact cumulative length and exposure.

        Each leg is cut into equal pieces (sub-arcs and sub-segments) whose exposures are
        computed exactly, so the last cumulative exposure is :meth:`exposure`.

        Returns
        -------
        points : ndarray, shape (K, 2)
        length, exposure : ndarray, shape (K,)
        """
        field = as_field(threats)
        pts, lengths, costs = [self.start.position[None, :]], [], []
        for leg in self.legs:
            if leg.length == 0:
                continue
            n = max(1, int(math.ceil(leg.length / step)))
            t = np.linspace(0.0, 1.0, n + 1)
            if leg.kind == "S":
                p = leg.start.position + np.outer(t * leg.length, leg.start.direction)
                e = field.segment_exposure(p[:-1], p[1:]) if len(field) else np.zeros(n)
            else:
                p = arc_points(leg.center, leg.radius, leg.start_angle, leg.sweep, n + 1)
                starts = leg.start_angle + leg.sweep * t[:-1]
                e = field.arcs_exposure(np.tile(leg.center, (n, 1)), leg.radius, starts,
                                        np.full(n, leg.sweep / n)) if len(field) else np.zeros(n)
            pts.append(p[1:])
            lengths.append(np.full(n, leg.length / n))
            costs.append(e)
        zero = [np.zeros(1)]
        return (np.concatenate(pts), np.cumsum(np.concatenate(zero + lengths)),
                np.cumsum(np.concatenate(zero + costs)))

    def waypoints(self):
        """The ends of the legs, start first, shape (len(segments) + 1, 2)."""
        return np.array([self.start.position] + [leg.end.position for leg in self.legs])

    def to_dict(self, threats=None, leg_exposure=None) -> dict:
        """The JSON form: ``{turn_radius, word, case, length, segments: [{kind, start, end,
        center?, sweep?, length, exposure?}]}`` (exposure per leg when ``threats`` or
        ``leg_exposure`` is given)."""
        per = self.exposure(threats, per_leg=True) if threats is not None else leg_exposure
        segs = []
        for i, leg in enumerate(self.legs):
            d = {"kind": leg.kind, "start": [leg.start.x, leg.start.y], "end": [leg.end.x, leg.end.y]}
            if leg.kind != "S":
                d["center"] = [float(leg.center[0]), float(leg.center[1])]
                d["radius"] = leg.radius
                d["sweep"] = float(leg.sweep)
            d["length"] = leg.length
            if per is not None:
                d["exposure"] = float(per[i])
            segs.append(d)
        return {"turn_radius": self.radius, "word": self.word, "case": self.case, "length": self.length,
                "start_heading": self.start.heading, "end_heading": self.end_pose().heading, "segments": segs}
