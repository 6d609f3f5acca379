"""Seeded random scenarios for studies.

Trial ``i`` of a study with root seed ``s`` draws its scenario from
``numpy.random.default_rng(SeedSequence(s, spawn_key=(i,)))`` and nothing else, so a
trial's scenario is the same whatever the order, the worker or the backend that runs it.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np

from ...errors import RouteplanError
from ...model import Constraints, NoFlyZone, Scenario, Threat

__all__ = ["trial_rng", "generate_scenario", "scenario_digest", "GenerationError"]

_ATTEMPTS = 200


class GenerationError(RouteplanError):
    """The generator could not place what the study asks for (a trial row ``invalid``)."""


def trial_rng(seed, trial):
    """The random generator of trial ``trial`` under root seed ``seed``.

    Examples
    --------
    >>> a = trial_rng(7, 3).random(); b = trial_rng(7, 3).random()
    >>> a == b, a == trial_rng(7, 4).random()
    (True, False)
    """
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(trial),)))


def _draw_count(spec, rng):
    if spec.choices is not None:
        return int(spec.choices[rng.integers(len(spec.choices))])
    if spec.scale == "log":
        return int(round(math.exp(rng.uniform(math.log(spec.min), math.log(spec.max)))))
    return int(rng.integers(spec.min, spec.max + 1))


def _draw_powers(spec, n, rng):
    if spec.distribution == "constant":
        return np.full(n, spec.value)
    if spec.distribution == "uniform":
        return rng.uniform(spec.low, spec.high, n)
    return rng.lognormal(spec.mean, spec.sigma, n)


def _endpoints(spec, side, rng):
    m = spec.margin * side
    if spec.placement == "corners":
        return np.array([-m, -m]), np.array([side + m, side + m])
    if spec.placement == "edges":
        return np.array([-m, side / 2]), np.array([side + m, side / 2])
    for _ in range(_ATTEMPTS):
        a, b = rng.uniform(0.0, side, (2, 2))
        if np.hypot(*(a - b)) >= spec.min_separation * side:
            return a, b
    raise GenerationError(f"no start/goal pair {spec.min_separation} field sides apart fits in the field")


def _sites(spec, n, side, rng):
    if spec.kind == "uniform":
        return rng.uniform(0.0, side, (n, 2))
    if spec.kind == "clustered":
        centres = rng.uniform(0.1 * side, 0.9 * side, (spec.clusters, 2))
        which = rng.integers(spec.clusters, size=n)
        pts = centres[which] + rng.normal(0.0, spec.spread * side, (n, 2))
        return np.clip(pts, 0.0, side)
    top = (n + 1) // 2
    rows = []
    for count, sign in ((top, 1.0), (n - top, -1.0)):
        x = np.linspace(0.05, 0.95, count) if count > 1 else np.array([0.5])
        half_gap = 0.5 * (spec.gap_start + (spec.gap_end - spec.gap_start) * x)
        rows.append(np.column_stack([x * side, side / 2 + sign * half_gap * side]))
    pts = np.vstack(rows) + rng.normal(0.0, spec.jitter * side, (n, 2))
    return np.clip(pts, 0.0, side)


def _clear_of_endpoints(pts, start, goal, clearance, side, rng, spec):
    """Redraw the sites within ``clearance`` of an endpoint (uniform in the field)."""
    for _ in range(_ATTEMPTS):
        near = (np.hypot(*(pts - start).T) < clearance) | (np.hypot(*(pts - goal).T) < clearance)
        if not near.any():
            return pts
        pts[near] = _sites(spec, int(near.sum()), side, rng) if spec.kind != "corridor" else \
            rng.uniform(0.0, side, (int(near.sum()), 2))
    raise GenerationError("could not keep the threats clear of the start and goal; lower endpoints.clearance")


def _no_fly(spec, side, sites, start, goal, clearance, rng):
    from shapely.geometry import Point, Polygon

    count = _draw_count(spec.count, rng)
    zones, shapes = [], []
    keep_clear = [Point(*p) for p in np.vstack([sites, [start], [goal]])]
    r = spec.radius * side
    for z in range(count):
        for _ in range(_ATTEMPTS):
            centre = rng.uniform(r, side - r, 2)
            angles = np.sort(rng.uniform(0.0, 2 * np.pi, spec.vertices))
            radii = r * rng.uniform(0.6, 1.0, spec.vertices)
            poly = np.column_stack([centre[0] + radii * np.cos(angles), centre[1] + radii * np.sin(angles)])
            shape = Polygon(poly)
            if not shape.is_valid or shape.area < 0.05 * r * r:
                continue
            grown = shape.buffer(max(clearance, 1e-9 * side))
            if any(grown.contains(p) for p in keep_clear) or any(grown.intersects(s) for s in shapes):
                continue
            zones.append(NoFlyZone(f"Z{z}", poly))
            shapes.append(shape)
            break
        else:
            raise GenerationError(f"could not place no-fly zone {z} clear of the threats and endpoints; "
                                  "lower generator.no_fly.count or radius")
    return zones


def generate_scenario(generator, seed, trial, name=None):
    """Draw trial ``trial``'s scenario.

    Parameters
    ----------
    generator : GeneratorSpec
    seed : int
        The study's root seed.
    trial : int
    name : str or None
        Scenario name (default ``trial-<trial>``).

    Returns
    -------
    Scenario

    Raises
    ------
    GenerationError
        When the generator cannot satisfy its own rules (the trial is recorded as
        ``invalid``).

    Examples
    --------
    >>> from routeplan.study.spec import GeneratorSpec
    >>> g = GeneratorSpec.model_validate({"threats": 12, "power": {"distribution": "uniform"}})
    >>> s = generate_scenario(g, seed=1, trial=0)
    >>> len(s.threats), s.length_price
    (12, 1.0)
    >>> scenario_digest(s) == scenario_digest(generate_scenario(g, seed=1, trial=0))
    True
    """
    rng = trial_rng(seed, trial)
    n = _draw_count(generator.threats, rng)
    side = generator.field_side(n)
    start, goal = _endpoints(generator.endpoints, side, rng)
    clearance = generator.endpoints.clearance * side
    sites = _clear_of_endpoints(_sites(generator.placement, n, side, rng), start, goal, clearance, side, rng,
                                generator.placement)
    powers = _draw_powers(generator.power, n, rng)
    n_passive = int(round(generator.passive_fraction * n))
    passive = np.zeros(n, bool)
    passive[rng.choice(n, size=n_passive, replace=False)] = True
    lam = float(rng.uniform(generator.length_price.low, generator.length_price.high)) \
        if generator.length_price.high > generator.length_price.low else float(generator.length_price.low)
    zones = _no_fly(generator.no_fly, side, sites, start, goal, clearance, rng)
    # drawn last, and only when asked for, so earlier studies keep their scenarios
    altitude = _draw_real(generator.altitude, rng) * side if generator.altitude is not None else 0.0
    ranges = (rng.uniform(generator.max_range.low, generator.max_range.high, n) * side
              if generator.max_range is not None else [None] * n)
    threats = [Threat(f"{'P' if passive[i] else 'R'}{i}", sites[i], float(powers[i]),
                      "passive" if passive[i] else "radar",
                      max_range=None if ranges[i] is None else float(ranges[i])) for i in range(n)]
    pad = generator.bounds_margin * side  # around the field and the endpoints
    pts = np.vstack([[start, goal], [[0.0, 0.0], [side, side]]])
    bounds = (float(pts[:, 0].min() - pad), float(pts[:, 1].min() - pad),
              float(pts[:, 0].max() + pad), float(pts[:, 1].max() + pad))
    return Scenario(threats, start=start, goal=goal, bounds=bounds, no_fly=zones,
                    constraints=Constraints(length_price=lam), name=name or f"trial-{trial}", altitude=altitude)


def _draw_real(spec, rng):
    return float(rng.uniform(spec.low, spec.high)) if spec.high > spec.low else float(spec.low)


def scenario_digest(scenario):
    """A short hash of a scenario's numbers (threats, endpoints, bounds, zones, λ)."""
    h = hashlib.sha256()
    sites, powers, laws = scenario.threat_arrays()
    for arr in (sites, powers, laws, scenario.start, scenario.goal, np.asarray(scenario.bounds)):
        h.update(np.ascontiguousarray(arr, dtype=float).tobytes())
    for z in scenario.no_fly:
        h.update(np.ascontiguousarray(z.polygon, dtype=float).tobytes())
    h.update(repr(float(scenario.length_price)).encode())
    fld = scenario.exposure_field
    if not fld.plain:  # heights and ranges (planar, unlimited fields hash as they always did)
        for arr in (fld.offsets, fld.min_range, fld.max_range):
            h.update(np.ascontiguousarray(arr, dtype=float).tobytes())
    return h.hexdigest()[:16]
