"""What every route export needs: JSON-safe values, the route's points, its local plane."""

from __future__ import annotations

import math

import numpy as np

from ..core.geo import LocalFrame

__all__ = ["jsonable", "route_points", "frame_of"]


def jsonable(obj):
    """JSON-safe copy: numpy scalars to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def route_points(result):
    """The route's points: its waypoints, or a flyable route's arcs sampled every R/8
    (the points of :func:`cumulative_profile`)."""
    if result.flight is None:
        return result.waypoints
    return result.flight.profile(([], [], []), result.flight.radius / 8)[0]


def frame_of(result, scenario):
    """The local plane of a geographic result (from its scenario, else its ``geo``)."""
    if scenario is not None and getattr(scenario, "frame", None) is not None:
        return scenario.frame
    if result.geo is not None:
        crs = result.geo["crs"]
        return LocalFrame(tuple(crs["origin"]), crs["units"])
    return None
