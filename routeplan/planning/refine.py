"""Variational refiner: the direct method of seed Sec. 5.2 on exact segment costs.

The route is a polyline with free interior waypoints (x, y). Its objective
``exposure + price · length`` is exact for the polyline (closed-form segment exposure,
:func:`routeplan.core.exposure.route_exposure_and_grad`) and so is its gradient. Each
resolution stage is solved by damped Newton steps on the block-tridiagonal Hessian
(:mod:`routeplan.planning.newton`; no quasi-Newton start: its first steps can throw a
route that passes close to a radar far beyond the optimum, onto the go-around plateau
from which no local method returns).
The resolution is adaptive (Eq. 5.2): the polyline is resampled evenly by arc length
with twice the segments and re-optimised until the objective changes by less than a
tolerance. A hard ``max_length`` is met through the Lagrange multiplier (Sec. 5.3.2,
:mod:`routeplan.planning.length_limit`). No-fly polygons and keep-out discs enter as a
penalty on waypoints inside them, stiffened by continuation when a stage's optimum
still dips into one; the final route is checked against them exactly (shapely), what
is left of corner cuts is repaired, and a stage that violates them is discarded. The
refiner never returns a route whose objective is worse than its seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core import farfield
from ..core.geometry import (
    buffered,
    into_bounds,
    nearest_on_boundary,
    route_is_clear,
    segments_clear,
    shortest_clear_path,
)
from ..core.field import ThreatField
from ..core.polyline import polyline_length, resample
from .length_limit import meet_length_limit
from .newton import NEWTON_LIMIT, NEWTON_STUCK, Objective, newton_stage
from .results import RefineResult, StageRecord, Status

__all__ = ["RefineResult", "refine_route", "refine_at_price", "resolution_error", "refiner_splits",
           "REFINER_SPLIT_SITES"]

REFINER_SPLIT_SITES = 50_000
"""Fields of at least this many sites are refined with the near/far split.

Below it the refiner's own linearisation (``far_field_share``, each stage's faint
threats linearised, every stage's objective exact) is cheaper. Measured on the 2-core VM,
one field each (``benchmarks/plan_scaling.py``'s), refiner seconds split against
linearised: 3.9 / 2.5 at 10⁴ threats, 10.2 / 7.9 at 3·10⁴, 12.9 / 13.7 at 5·10⁴,
18.1 / 27.1 at 10⁵. The roadmap takes the split from
:data:`routeplan.core.farfield.FAR_FIELD_SITES`.
"""


def refiner_splits(field, far_field_tol):
    """Does the refiner bound the far threats (:class:`~routeplan.core.farfield.NearFarField`)?"""
    return farfield.applies(field, far_field_tol) and len(field) >= REFINER_SPLIT_SITES



def resolution_error(objectives):
    """Estimated error of the last of a sequence of doubling-resolution objectives.

    The optimal polyline's objective converges to the smooth optimum as the square of
    the segment length (Eq. 5.2 doubles the segments at each stage): successive
    differences shrink by a factor of about 4. With differences ``d_prev`` and ``d``,
    the rest of the geometric tail is ``d · r / (1 − r)`` with ``r = d / d_prev``, taken
    no smaller than 1/4 (no faster than second order is trusted); with only two stages
    the tail is bounded by ``d`` itself (first order, r = 1/2), and when the
    differences do not shrink (r >= 0.9) it is unknown.

    Parameters
    ----------
    objectives : sequence of float
        Exact objectives of successive stages, each with twice the segments of the last.

    Returns
    -------
    float
        Estimated relative error of the last objective; ``inf`` when unknown.

    Examples
    --------
    >>> round(resolution_error([1.0048, 1.0012, 1.0003]), 6)   # second order: d / 3
    0.0003
    """
    f = [float(v) for v in objectives]
    if len(f) < 2:
        return math.inf
    d = abs(f[-2] - f[-1])
    r = 0.5 if len(f) == 2 else (d / abs(f[-3] - f[-2]) if f[-3] != f[-2] else (0.25 if d == 0 else 1.0))
    if r >= 0.9:
        return math.inf
    r = max(r, 0.25)
    return d * r / (1.0 - r) / max(abs(f[-1]), 1e-300)


@dataclass
class _Run:
    """The state of one refinement run across its stages."""

    best: tuple
    """(objective, waypoints, exposure, length) of the best valid route so far."""
    seed: np.ndarray
    stages: list
    history: list
    """Objectives of the valid stages (after those of the warm start's own run, which
    continue the same doubling), for the estimated error of the last."""
    nit: int = 0
    err: float = math.inf
    prev: float | None = None
    """The last stage's objective: stages are compared within this run, never with the seed."""
    seed_clear: bool = True
    """Whether the seed is clear of the obstacles: only then may it be the result."""


def _exact(w, threats, price):
    """(objective, exposure, length) of polyline ``w``: exact, or within the certified
    far-field bound of a :class:`~routeplan.core.farfield.NearFarField`."""
    e = threats.route_exposure(w)  # a ThreatField, or its NearFarField
    ln = polyline_length(w)
    return e + price * ln, e, ln


def _stage_costs(res, w, threats, price):
    """(objective, exposure, length) of a stage's route ``w``, exactly as :func:`_exact`
    gives them: the exposure the compiled stage summed at ``w`` when it has it (the same
    segment values in the same order as ``route_exposure``: tests/test_newton_compiled.py
    checks them bit for bit), else costed again (about 0.5 ms at 513 points and 100
    threats)."""
    if w is res.waypoints and math.isfinite(res.exposure) and isinstance(threats, ThreatField):
        ln = polyline_length(w)
        return res.exposure + price * ln, res.exposure, ln
    return _exact(w, threats, price)


def _feasible_stage(obj, w, scenario, obstacles, newton):
    """Solve one stage; stiffen the penalty or repair corner cuts until the route is clear.

    Returns ``(waypoints, NewtonResult, clear, Newton iterations)``. The penalty lets
    the optimum dip into an obstacle it hugs: the penalty is stiffened and the stage
    solved again from there (continuation, up to 3 times) before what is left is
    repaired (the shortest detour of each segment that still cuts a corner).
    """
    res = newton_stage(obj, w, scenario, **newton)
    nit, w_opt = res.nit, res.waypoints
    ok = route_is_clear(w_opt, obstacles)
    for _ in range(3 if not ok else 0):
        obj.penalty_weight *= 10.0
        res = newton_stage(obj, w_opt, scenario, **newton)
        nit, w_opt = nit + res.nit, res.waypoints
        ok = route_is_clear(w_opt, obstacles)
        if ok:
            break
    if not ok:
        fixed = _repair(w_opt, obstacles, scenario)
        if fixed is not None:
            w_opt, ok = fixed, True
    return w_opt, res, ok, nit


def _end_message(run, w_opt, stage_ok, tol):
    """(status, message) of a run that reached its largest resolution."""
    if run.err <= tol and stage_ok:
        return Status.CONVERGED, (f"estimated resolution error {run.err:.1e} <= {tol:g} (relative) at {len(w_opt)} "
                                  "points, the largest resolution allowed")
    more = (f"; max_points={2 * len(w_opt) - 1} would allow another stage" if stage_ok and math.isfinite(run.err)
            else "")
    return Status.ITERATION_LIMIT, (f"reached {len(w_opt)} points without meeting tolerance {tol:g} "
                                    f"(estimated resolution error {run.err:.1e}){more}")


def _result(run, obj, status, message, tol):
    """The run's RefineResult: its best route, never worse than the seed when the seed is clear."""
    f, wb, e, ln = run.best
    if wb is run.seed:
        if status == Status.CONVERGED and run.stages and run.stages[-1].objective <= f * (1 + 10 * tol):
            message = "the seed route is optimal to the tolerance: refinement converged back to it"
        elif not run.seed_clear:
            status = Status.UNREFINED
            message = ("no stage was clear of the obstacles, and the seed route is not either"
                       + (f" (last stage: {message})" if message else ""))
        else:
            status = Status.UNREFINED
            message = "refinement did not improve the seed route" + (f" (last stage: {message})" if message else "")
    return RefineResult(wb, f, e, ln, status, message, run.nit, obj.nfev, run.stages,
                        error_estimate=run.err if wb is not run.seed and run.history else math.nan)


def refine_at_price(seed, scenario, price, obstacles=(), tol=1e-5, start_points=None, max_points=513,
                    maxiter=100, stage_iterations=6, penalty_weight=None, far_field_share=1e-3, prior=(),
                    far_field_tol=0.0, step_far_field_tol=0.0, seed_costs=None, stage_ftol=None,
                    resample_seed=True):
    """:func:`refine_route` for the objective exposure + ``price`` · length, without a hard limit.

    The stages double the segments (Eq. 5.2) from ``start_points`` until two successive
    objectives agree to ``tol`` (relative), or the resolution would pass
    ``max_points``; a stage that leaves the feasible region ends the run.
    """
    # a seed outside the bounds is not a route the result may fall back to: its projection is
    seed = into_bounds(np.asarray(seed, float), scenario.bounds)
    threats = steps = scenario.field
    if refiner_splits(threats, far_field_tol):  # tens of thousands of threats: the far ones bounded
        tree = threats.source_tree
        steps = farfield.NearFarField(threats, price, max(far_field_tol, step_far_field_tol), tree=tree)
        threats = (steps if step_far_field_tol <= far_field_tol else
                   farfield.NearFarField(threats, price, far_field_tol, tree=tree))
        far_field_share = 0.0
    seed_obj, seed_e, seed_len = _exact(seed, threats, price) if seed_costs is None else seed_costs
    if penalty_weight is None:
        penalty_weight = 100.0 * max(seed_obj, 1e-12) / scenario.field_frame[1] ** 2
    obj = Objective(scenario, seed[0], seed[-1], list(obstacles), penalty_weight, price, field=steps)
    newton = dict(maxiter=maxiter, ftol=1e-3 * tol, soft_iters=stage_iterations,
                  soft_ftol=tol if stage_ftol is None else stage_ftol)
    run = _Run(best=(seed_obj, seed, seed_e, seed_len), seed=seed, stages=[], history=[float(v) for v in prior],
               seed_clear=route_is_clear(seed, obstacles))
    n0 = max(9, start_points or 2 * len(seed) - 1)
    w = seed.copy() if not resample_seed and n0 == len(seed) else resample(seed, n0)
    status, message = Status.ITERATION_LIMIT, ""
    # the last stage's exposure, where its faint threats were chosen on a converged route (a
    # stage of this run, or of the run that ``prior`` continues): the next stage keeps them
    # while they stay faint (Objective.split_far_field)
    carry = None
    while True:
        obj.split_far_field(w, far_field_share, carry=carry)
        # intermediate stages only warm-start the next one: a few Newton steps each
        w_opt, res, ok, nit = _feasible_stage(obj, w, scenario, obstacles, newton)
        run.nit += nit
        f, e, ln = _stage_costs(res, w_opt, threats, price)
        run.stages.append(StageRecord(len(w_opt), f, bool(ok), str(res.message)))
        carry = e if len(run.stages) > 1 or prior else None
        if not ok:
            message = f"stage with {len(w_opt)} points left the feasible region; kept the previous stage"
            break
        if f < run.best[0] or (run.best[1] is run.seed and not run.seed_clear):  # a clear stage beats a seed that is not
            run.best = (f, w_opt, e, ln)
        run.history.append(f)
        run.err = resolution_error(run.history)
        if run.prev is not None and abs(run.prev - f) <= tol * max(abs(f), 1e-300):
            status, message = Status.CONVERGED, f"objective changed by < {tol:g} (relative) at {len(w_opt)} points"
            break
        run.prev = f
        n = 2 * len(w_opt) - 1
        if n > max_points:
            status, message = _end_message(run, w_opt, res.message not in (NEWTON_LIMIT, NEWTON_STUCK), tol)
            break
        w = resample(w_opt, n)
    return _result(run, obj, status, message, tol)


def refine_route(seed, scenario, obstacles=(), tol=1e-5, start_points=None, max_points=513, **options):
    """Refine a route with the direct method at increasing resolution.

    Parameters
    ----------
    seed : array_like, shape (K, 2)
        Initial route (e.g. a roadmap path), start and goal first and last.
    scenario : Scenario
    obstacles : sequence of shapely.Polygon
        No-fly polygons and keep-out discs (:attr:`routeplan.model.Scenario.obstacles`).
    tol : float
        Relative change of the objective between stages that stops the doubling (Eq. 5.2).
    start_points : int or None
        Waypoints of the first stage (default ``max(9, 2 K - 1)``).
    max_points : int
        Largest resolution tried.
    **options
        ``stage_iterations`` (6) and ``maxiter`` (100): each resolution stage takes at
        least ``stage_iterations`` and at most ``maxiter`` Newton steps; it ends when a
        full step gains less than ``1e-3 · tol`` (relative), or, after
        ``stage_iterations``, when steps gain less than ``stage_ftol`` (default ``tol``):
        a stage only has to be accurate to the tolerance that compares it with the next.
        A one-stage run whose route only seeds another run may take a looser
        ``stage_ftol`` (:data:`routeplan.planning.pipeline.SEED_STAGE_FTOL`).
        ``resample_seed`` (True): False starts a run at the seed's own resolution from
        the seed's waypoints as they are (a stage continued where it stopped), not
        resampled evenly along it.
        ``prior`` (()): objectives of the stages that produced ``seed`` (its
        ``valid_objectives``), when this run continues their doubling; they enter only
        the estimate of the resolution error (:func:`resolution_error`).
        ``penalty_weight`` (None): weight of the obstacle penalty (default: 100 × the
        seed's objective per unit area). ``far_field_share`` (1e-3): the threats of
        least exposure that together contribute at most this share at the start of a
        stage are linearised during that stage (0 disables; needs >= 50 threats).
        ``seed_costs`` (None): the seed's ``(objective, exposure, length)`` when the
        caller has them, exactly as this run would compute them (the result of an
        earlier run with the same ``far_field_tol``: the race's stages), or, on a field
        this run takes with the near/far split, within the same certified bound (a
        roadmap route's sums of its edges' bounded weights: the coarse stage,
        :func:`routeplan.planning.pipeline.refine_coarse`); not used with a length
        limit, whose runs price the length differently.
        ``far_field_tol`` (0): on fields of :data:`REFINER_SPLIT_SITES` threats or
        more, the far threats' part of every segment is bounded to this share of its
        weight (:class:`routeplan.core.farfield.NearFarField`), in the steps and in the
        stages' objectives, instead of the linearisation; 0 costs every threat exactly.
        ``step_far_field_tol`` (0): a looser
        bound for the Newton steps only (the coarse stage, whose route is a seed and
        whose objective ranks it: measured at 10⁴ threats, a third of the refiner's
        time); the stages' objectives keep ``far_field_tol``.

    Returns
    -------
    RefineResult
        Never worse than ``seed`` (exact objectives compared) when the seed is a route
        the result may be: inside the bounds (a seed that is not is projected into them)
        and clear of the obstacles (otherwise any clear stage beats it).

    Notes
    -----
    A hard ``constraints.max_length`` is met the way Sec. 5.3.2 meets a length: through
    the Lagrange multiplier (:func:`routeplan.planning.length_limit.meet_length_limit`).

    References
    ----------
    Hebert (2001), Sec. 5.2, Eqs. (5.1)-(5.2); Lagrangian length price, Eq. (5.11).
    """
    if scenario.constraints.max_length is not None:
        options.pop("seed_costs", None)
    res = refine_at_price(seed, scenario, scenario.length_price, obstacles=obstacles, tol=tol,
                          start_points=start_points, max_points=max_points, **options)
    if scenario.constraints.max_length is None:
        return res
    options.pop("prior", None)
    return meet_length_limit(refine_at_price, res, seed, scenario, obstacles, tol=tol, max_points=max_points, **options)


def _repair(w, obstacles, scenario):
    """Replace every segment that enters an obstacle by the shortest detour around it.

    Waypoints inside an obstacle are first moved to the nearest point just outside it.
    Returns None when some segment cannot be detoured.
    """
    import shapely



    margin = 1e-4 * scenario.field_frame[1]
    w = np.array(w, float)
    for poly in obstacles:
        inside = shapely.contains_xy(poly, w[1:-1, 0], w[1:-1, 1])
        if inside.any():
            grown = buffered(poly, 2.0 * margin, join_style="mitre", mitre_limit=10.0)
            idx = np.flatnonzero(inside) + 1
            w[idx] = nearest_on_boundary(w[idx], grown)
    clear = segments_clear(w[:-1], w[1:], obstacles)
    out = [w[0]]
    for k in range(len(w) - 1):
        if clear[k]:
            out.append(w[k + 1])
            continue
        path = shortest_clear_path(w[k], w[k + 1], obstacles, margin, scenario.bounds)
        if path is None:
            return None
        out.extend(path[1:])
    out = np.array(out)
    return out if route_is_clear(out, obstacles) else None
