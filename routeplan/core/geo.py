"""Geographic positions ↔ the planner's local plane, and length units.

A geographic scenario is planned in a local azimuthal-equidistant plane (PROJ ``aeqd``
on the WGS 84 ellipsoid) centred on an origin: distances and bearings from the origin
are exact, and over a theatre of 1000 km other distances are within a fraction of a per
cent. Every transformation goes through pyproj with ``always_xy=True``, so a position
is always handed over as (longitude, latitude) and never swapped; the public functions
here take and return latitude first, as people write it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import InputError

__all__ = ["UNITS", "unit_metres", "LocalFrame", "centroid"]

UNITS = {"m": 1.0, "km": 1000.0, "nmi": 1852.0}
"""Length units of a scenario, in metres (the international nautical mile is 1852 m)."""


def unit_metres(units):
    """Metres per scenario length unit; ``None`` (unitless) counts as metres."""
    if units is None:
        return 1.0
    try:
        return UNITS[units]
    except KeyError:
        raise InputError(f"units must be one of {sorted(UNITS)}, got {units!r}") from None


def centroid(latlon):
    """Mean position of (K, 2) latitudes/longitudes in degrees, through unit vectors
    (right across the antimeridian)."""
    ll = np.radians(np.asarray(latlon, float).reshape(-1, 2))
    xyz = np.column_stack([np.cos(ll[:, 0]) * np.cos(ll[:, 1]), np.cos(ll[:, 0]) * np.sin(ll[:, 1]),
                           np.sin(ll[:, 0])]).mean(axis=0)
    return float(np.degrees(math.atan2(xyz[2], math.hypot(xyz[0], xyz[1])))), float(
        np.degrees(math.atan2(xyz[1], xyz[0])))


@dataclass(frozen=True)
class LocalFrame:
    """The local plane of a geographic scenario.

    Parameters
    ----------
    origin : (float, float)
        Latitude and longitude (degrees) of the plane's origin.
    units : {"m", "km", "nmi"}
        Length unit of the plane's coordinates.
    """

    origin: tuple
    units: str = "m"

    def __post_init__(self):
        lat, lon = (float(v) for v in self.origin)
        if not (math.isfinite(lat) and -90 <= lat <= 90 and math.isfinite(lon) and -180 <= lon <= 180):
            raise InputError(f"crs origin must be [lat, lon] with |lat| <= 90 and |lon| <= 180, got {self.origin!r}")
        object.__setattr__(self, "origin", (lat, lon))
        unit_metres(self.units)

    @property
    def scale(self):
        """Metres per plane unit."""
        return UNITS[self.units]

    @property
    def proj4(self):
        """The PROJ string of the plane (metres)."""
        lat, lon = self.origin
        return f"+proj=aeqd +lat_0={lat!r} +lon_0={lon!r} +datum=WGS84 +units=m +no_defs"

    @cached_property
    def _transformers(self):
        from pyproj import CRS, Transformer

        local = CRS.from_proj4(self.proj4)
        return (Transformer.from_crs("EPSG:4326", local, always_xy=True),
                Transformer.from_crs(local, "EPSG:4326", always_xy=True))

    def to_local(self, lat, lon):
        """Plane coordinates (x east, y north, in ``units``) of latitudes/longitudes (degrees)."""
        x, y = self._transformers[0].transform(np.asarray(lon, float), np.asarray(lat, float))
        return np.asarray(x) / self.scale, np.asarray(y) / self.scale

    def to_geo(self, x, y):
        """Latitudes and longitudes (degrees) of plane coordinates in ``units``."""
        lon, lat = self._transformers[1].transform(np.asarray(x, float) * self.scale,
                                                   np.asarray(y, float) * self.scale)
        return np.asarray(lat), np.asarray(lon)

    def points_to_geo(self, points):
        """(K, 2) plane points → (K, 2) ``[lat, lon]`` in degrees."""
        pts = np.asarray(points, float).reshape(-1, 2)
        lat, lon = self.to_geo(pts[:, 0], pts[:, 1])
        return np.column_stack([lat, lon])

    def to_dict(self):
        """JSON form: origin, units, projection."""
        return {"origin": list(self.origin), "units": self.units, "projection": "aeqd", "proj": self.proj4}
