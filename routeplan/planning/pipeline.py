"""The ``refined`` and ``roadmap`` methods as a sequence of stage functions.

``refined`` (seed Chapters V-VI)::

    build_roadmap ─▶ candidates ─▶ screen ─▶ refine_coarse ─▶ race_finalists ─▶ PlanResult
      Roadmap       [Candidate]  [CandidateRecord] (each stage returns new records)

1. :func:`~routeplan.planning.roadmap.build_roadmap`: the Voronoi roadmap, exact edge costs;
2. :func:`candidates`: the k best distinct topologies (and tighter seeds of far detours);
3. :func:`screen`: the go-around / go-between criterion on each passage (Sec. 6.3);
4. :func:`refine_coarse`: every kept candidate refined at one coarse resolution (Sec. 5.2);
5. :func:`race_finalists`: the best few race by successive halving, the winner goes to
   full resolution.

Every number of the returned :class:`~routeplan.planning.results.PlanResult` is
recomputed exactly from its waypoints.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import replace

import numpy as np

from ..core.geometry import inside_bounds, into_bounds
from ..core.polyline import polyline_length
from ..errors import NoRouteError
from .options import RefinedOptions, RoadmapOptions
from .newton import NEWTON_LIMIT
from .refine import refine_route, refiner_splits, resolution_error
from .results import CandidateRecord, PlanDetails, PlanResult, RefinedInfo, Status
from .roadmap import build_roadmap, field_spacing
from .search import Candidate, distinct_routes, shortest_route
from .topology import evaluate_passages, passages, topology_signature

SEED_STAGE_ITERATIONS = 3
"""Newton steps a one-stage run (the coarse stage, a round of the race) takes at least
before it may stop softly (``refine_route``'s ``stage_iterations``; a full run's stages
take 6): its route only seeds the next round, which starts at twice the resolution.
Measured (paired, 24-48 random replans and fresh plans each at 20 and 100 threats):
pop-up replans 4-9 % faster at 100 threats, the objectives within 1.3e-13 (relative)
of those with 6 (``benchmarks/RESULTS.md``)."""

SEED_STAGE_FTOL = 1e-4
"""A one-stage run may stop softly once its Newton steps gain less than this (relative)
and its Newton model predicts less than this left (``refine_route``'s ``stage_ftol``;
``tol`` when that is larger; a full run's stages take ``tol``). Such a run's objective
only ranks its candidate against the race's bar (``finalist_margin``, 3 %), and its
route seeds a run at twice the resolution, whose stages converge to ``tol``. Measured
(96 random replans and their fresh plans at 20 and 100 threats, against stopping at
``tol``): coarse Newton steps 12-33 % fewer, fresh plans' steps 11-29 % fewer, every
objective within 7.4e-12 (relative) of the plans before. 1e-3 saved more (27-43 %) but
is too rough a seed where the landscape is flat: in the single-radar sweep
(tests/test_robustness.py) one plan's finals then crawled to the iteration limit at 129
points and ended with its length 5e-3 off (``benchmarks/RESULTS.md``)."""

SEED_STEP_LIMIT = 100
"""Newton steps a coarse stage takes at most (``refine_route``'s ``maxiter``)."""

SEED_STEP_CHECK = 30
"""Newton steps after which the coarse stages are checked (:data:`SEED_STEP_SLACK`)."""

SEED_STEP_SLACK = 0.03
"""The coarse stages stop at ``SEED_STEP_CHECK`` Newton steps first; a stage stopped there
goes on only while its objective is within the race's margin plus ``SEED_STEP_SLACK`` of
the best reached (:func:`refine_coarse`). Measured over 128 random replans at 20 and 100
threats, a stage stopped at 30 steps gained at most 1.1e-2 (relative) in the 70 steps after
(median 2e-4): the slack is three times that. The stages that crawl to the limit are
routes past a new threat near others, whose Hessian is indefinite and whose damped steps
gain 2e-5 each; four in five of them end 7-14 % above the best (``benchmarks/RESULTS.md``)."""

__all__ = ["plan_refined", "plan_roadmap", "candidates", "screen", "refine_coarse", "race_finalists", "seed_candidate",
           "map_candidates", "refines_side_by_side", "newton_counts"]


def _one_stage(tol):
    """``refine_route``'s options of a one-stage run, whose route only seeds another
    (:data:`SEED_STAGE_ITERATIONS`, :data:`SEED_STAGE_FTOL`)."""
    return dict(stage_iterations=SEED_STAGE_ITERATIONS, stage_ftol=max(tol, SEED_STAGE_FTOL))


def newton_counts(records):
    """``(nit, nfev)``: the Newton iterations and objective evaluations of every refiner
    run of ``records`` (:class:`CandidateRecord`)."""
    runs = [run for r in records for run in r.runs()]
    return sum(run.nit for run in runs), sum(run.nfev for run in runs)


def _timings(marks):
    """Seconds per stage from ``perf_counter`` marks (roadmap, search, topology, refine)."""
    names = ("roadmap_s", "search_s", "topology_s", "refine_s")
    out = {n: 0.0 for n in names}
    for n, a, b in zip(names, marks, marks[1:]):
        out[n] = b - a
    out["total_s"] = time.perf_counter() - marks[0]
    return out


def plan_roadmap(scenario, options=RoadmapOptions()):
    """The least-weight roadmap route (method ``roadmap``)."""
    marks = [time.perf_counter()]
    rm = build_roadmap(scenario, far_field_tol=options.far_field_tol)
    marks.append(time.perf_counter())
    nodes = shortest_route(rm, options.algorithm)
    marks.append(time.perf_counter())
    return PlanResult.from_waypoints(scenario, "roadmap", rm.path_points(nodes), Status.CONVERGED,
                                     "least-weight roadmap route", info=rm.info, timings=_timings(marks),
                                     ).with_details(PlanDetails(rm, ()))


def candidates(rm, scenario, k, algorithm, tighter=0.75):
    """The k best distinct topologies of the roadmap, and tighter seeds of them.

    The least-weight roadmap route of a topology can be a far detour that the roadmap
    prices cheaply (with λ = 0 a detour to the edge of a large operating area costs
    about the go-around exposure) but from which no local refinement comes back. So
    when some candidate leaves the field's box by more than a quarter of the field's
    extent, the roadmap is searched a second time with every edge's length priced higher, by
    κ = (best roadmap objective) / |goal − start|, the objective per unit of straight
    distance; a route found that way joins the candidates when its topology is new,
    or when it is shorter than ``tighter`` times every candidate of its topology.

    Returns
    -------
    list of Candidate
        Sorted by roadmap objective.
    """
    sites = scenario.threat_arrays()[0]
    cands = distinct_routes(rm, sites, k=k, algorithm=algorithm)
    kappa = cands[0].objective / max(float(np.hypot(*(scenario.goal - scenario.start))), 1e-300)
    if not (kappa > 0 and math.isfinite(kappa)) or not _any_far(cands, scenario):
        return cands
    by_sig = {}
    for c in cands:
        by_sig.setdefault(c.signature, []).append(c)
    for t in distinct_routes(rm, sites, k=k, algorithm=algorithm, extra_price=kappa, max_searches=2 * k):
        same = by_sig.setdefault(t.signature, [])
        if all(t.length < tighter * c.length for c in same):
            same.append(t)
            cands.append(t)
    return sorted(cands, key=lambda c: c.objective)


def _any_far(cands, scenario, share=0.25):
    """Does some candidate leave the field's box by more than ``share`` of its extent?"""
    centre, extent = scenario.field_frame
    lo, hi = scenario.field_box
    half = 0.5 * (hi - lo)
    out = max(float(np.max(np.abs(c.waypoints - centre) - half)) for c in cands)
    return out > share * extent


def screen(rm, scenario, cands, prune=True, prune_margin=0.2, every_criterion=True):
    """One :class:`CandidateRecord` per candidate, with its passages and pruning decision.

    A candidate is pruned when some go-between passage's criterion says going around
    is cheaper (ratio > 1, Sec. 6.3). The criterion weighs one pair of threats alone;
    the roadmap has already priced the ways around that pair among all the threats.
    So the roadmap's best candidate is never pruned (on random_field_20 it is the
    optimum, with D = 1.69 and 1.97). A Monte Carlo study
    (scenarios/studies/pruning.yaml) found the optimum pruned on 3 of 100 20-radar
    fields; each time its roadmap route was within 17 % of the best roadmap route.
    Candidates within ``prune_margin`` of the best are kept whatever the criterion says.

    ``every_criterion`` False: the pruning decisions alone (a replan, whose result does
    not report the criterion), each candidate's passages evaluated only where the
    criterion could prune it and only up to its first dominated one.
    """
    best = min((c.objective for c in cands), default=math.inf)
    records = []
    for c in cands:
        protected = c.objective <= (1.0 + prune_margin) * best
        if not every_criterion:
            found = [] if protected or not prune else passages(rm, c.nodes, c.rows)
            dominated = bool(found) and any(p.ratio is not None and p.ratio > 1.0
                                            for p in evaluate_passages(found, scenario, lazy=True))
            records.append(CandidateRecord(c, (), pruned=dominated))
            continue
        ps = tuple(evaluate_passages(passages(rm, c.nodes, c.rows), scenario))
        dominated = any(p.ratio is not None and p.ratio > 1.0 for p in ps)
        records.append(CandidateRecord(c, ps, pruned=prune and dominated and not protected))
    return records


def refines_side_by_side(scenario, n, far_field_tol=0.0):
    """Do ``n`` refinements on ``scenario`` run on parallel Python threads
    (:func:`map_candidates`)? With at least two threads (``n``, and
    :func:`~routeplan.core.exposure.get_num_threads`), where the compiled Newton stage
    takes every stage: the ``[fast]`` extra, a plain field the refiner costs without the
    near/far split (:func:`~routeplan.planning.refine.refiner_splits`; with it the stages
    run the Python loop, whose threaded kernel calls use the cores already: measured at
    10⁵ threats, side by side made the refiner 25 % slower), no obstacles."""
    from ..core.exposure import compiled_kernel_available, get_num_threads
    from . import newton

    return bool(n > 1 and get_num_threads() > 1 and newton.COMPILED_STAGE and scenario.field.plain
                and not scenario.obstacles and not refiner_splits(scenario.field, far_field_tol)
                and compiled_kernel_available())


def map_candidates(fn, items, scenario, far_field_tol=0.0):
    """``[fn(item) for item in items]``, the items side by side on the cores.

    The candidates' refinements are independent, and their Newton stages run compiled
    without the GIL (:mod:`~routeplan.planning.newton_compiled`), so on a plain field
    without obstacles (where the compiled stage takes every stage, :func:`refines_side_by_side`) up to
    :func:`~routeplan.core.exposure.get_num_threads` Python threads refine one
    candidate each, every kernel call inside on one thread
    (:func:`~routeplan.core.exposure.one_thread`): the calling thread and
    ``get_num_threads() - 1`` workers (:func:`workers`), each taking the next item
    until none is left. The caller starts at once, on a core that is running, while a
    worker wakes: measured on the 2-core VM, two 1 ms compiled calls after 5 ms of
    serial work took 2.3-2.7 ms handed both to a pool and 1.4-1.8 ms with the caller
    taking one (a core idle for milliseconds is slow to take work up there), and
    100-threat fresh plans took 0.92-0.95 × the time (``benchmarks/RESULTS.md``). Each
    refinement does what it does alone, so the results are those of the loop, bit for
    bit; with one thread (a study's workers), or elsewhere, it is the loop. An error
    goes on once every thread's item has ended.
    """
    from concurrent.futures import wait

    from ..core.exposure import get_num_threads, one_thread

    items = list(items)
    n = min(get_num_threads(), len(items))
    if not refines_side_by_side(scenario, n, far_field_tol):
        return [fn(item) for item in items]
    out = [None] * len(items)
    order = iter(range(len(items)))  # shared: each ``next`` hands one index to one thread (under the GIL)

    def drain():
        with one_thread():
            for i in order:
                out[i] = fn(items[i])

    jobs = [workers(n - 1, "map").submit(drain) for _ in range(n - 1)]
    try:
        drain()
    finally:
        wait(jobs)
    for job in jobs:
        job.result()
    return out


_workers = {}
_workers_lock = threading.Lock()


def workers(n, name="side"):
    """A pool of ``n`` Python threads for refinements side by side, kept for the process
    (starting threads cost about as much as a small coarse stage), one per ``name``:
    :func:`map_candidates` takes its own, so that a refinement run beside other work
    (``routeplan.replan``) never waits for it. Its tasks never submit to a pool
    themselves (inside one, every call runs on one thread,
    :func:`~routeplan.core.exposure.one_thread`), so callers may share it."""
    from concurrent.futures import ThreadPoolExecutor

    with _workers_lock:
        pool = _workers.get((n, name))
        if pool is None:
            pool = _workers[n, name] = ThreadPoolExecutor(max_workers=n, thread_name_prefix=f"routeplan-{name}-{n}")
        return pool


def coarse_resolution(w, scenario, coarse_points, max_points, far_field_tol, spacing):
    """Waypoints of a candidate's coarse stage.

    ``coarse_points``; on a field the refiner takes with the near/far split
    (:func:`~routeplan.planning.refine.refiner_splits`), doubled (2n − 1) until the segments
    are at most about two site spacings long, up to a quarter of ``max_points``. There
    every segment is costed exactly against the sites within a few of its lengths, so
    long segments are dear, and 33 points on a route across 10⁴ threats cut through
    them: the stage started thousands of times above its optimum and took up to 68
    Newton steps (measured: 129 points cut the refiner's time at 10⁴ threats by a
    quarter to a third).
    """
    n = coarse_points
    if not (spacing > 0 and refiner_splits(scenario.field, far_field_tol)):
        return n
    need = polyline_length(w) / (2.0 * spacing)
    cap = max(coarse_points, (max_points - 1) // 4 + 1)
    while n < need and 2 * n - 1 <= cap:
        n = 2 * n - 1
    return n


def refine_coarse(records, scenario, tol, coarse_points, far_field_tol=0.0, step_far_field_tol=0.0, max_points=513,
                  margin=None):
    """Every kept candidate refined by one stage, so that they compare alike.

    The stage has ``coarse_points`` waypoints, more on fields of thousands of threats
    (:func:`coarse_resolution`). Its Newton steps may take a looser far-field bound,
    ``step_far_field_tol``: its route only seeds the race, and its objective, which
    ranks it, keeps ``far_field_tol``.

    With the race's ``margin``, the stages stop at :data:`SEED_STEP_CHECK` Newton steps
    first, and only the runs stopped there that are still within ``margin`` +
    :data:`SEED_STEP_SLACK` of the best objective reached go on (from where they
    stopped, up to the usual 100 steps): the others cannot come within the race's bar.
    """
    obs = scenario.obstacles
    spacing = 0.0
    if refiner_splits(scenario.field, far_field_tol) and len(scenario.field) > 1:
        spacing = field_spacing(scenario.threat_arrays()[0])

    exact = not refiner_splits(scenario.field, far_field_tol)  # the refiner's own costs of a route
    check = SEED_STEP_CHECK if margin is not None else SEED_STEP_LIMIT

    def coarse(r):
        c = r.candidate
        n = coarse_resolution(c.waypoints, scenario, coarse_points, max_points, far_field_tol, spacing)
        return refine_route(c.waypoints, scenario, obs, tol=tol, max_points=n, start_points=n, **_one_stage(tol),
                            maxiter=check, far_field_tol=far_field_tol, step_far_field_tol=step_far_field_tol,
                            seed_costs=_seed_costs(c, scenario, exact))

    def going_on(run):  # the stage where it stopped at the check, to the usual limit
        more = refine_route(run.waypoints, scenario, obs, tol=tol, max_points=len(run.waypoints),
                            start_points=len(run.waypoints), resample_seed=False, **_one_stage(tol),
                            maxiter=SEED_STEP_LIMIT - check, far_field_tol=far_field_tol,
                            step_far_field_tol=step_far_field_tol, seed_costs=_costs(run) if exact else None)
        if more.status == Status.UNREFINED:  # no better: the run as it stopped
            return replace(run, nit=run.nit + more.nit, nfev=run.nfev + more.nfev)
        return replace(more, nit=run.nit + more.nit, nfev=run.nfev + more.nfev)

    kept = [r for r in records if not r.pruned]
    runs = map_candidates(coarse, kept, scenario, far_field_tol)
    if check < SEED_STEP_LIMIT and runs:
        best = min(run.objective for run in runs)
        again = [i for i, run in enumerate(runs) if run.stages and run.stages[-1].optimizer == NEWTON_LIMIT
                 and run.objective <= best * (1.0 + margin + SEED_STEP_SLACK)]
        for i, run in zip(again, map_candidates(lambda i: going_on(runs[i]), again, scenario, far_field_tol)):
            runs[i] = run
    runs = iter(runs)
    return [r if r.pruned else replace(r, coarse=next(runs)) for r in records]


def _seed_costs(c, scenario, exact):
    """``refine_route``'s ``seed_costs`` for candidate ``c``'s coarse stage, or None (the
    run costs its seed itself).

    Where the refiner costs every threat exactly (``exact``): the candidate's costs when
    they are the refiner's own (:attr:`Candidate.exact`). Where it takes the near/far
    split: the candidate's costs as they are, whether exact (a seed from outside the
    roadmap) or the roadmap's sums of its edges' weights, which carry the certified bound
    the refiner's own costs carry (the same ``far_field_tol``), provided the route lies
    in the bounds (the run would otherwise start from its projection). The roadmap's
    route has a thousand and more segments at 10⁵ threats, and costing it again built
    its source lists for that one call: 0.3-0.8 s a candidate, a third of the refiner's
    time at 6·10⁴ threats (``benchmarks/RESULTS.md``). The seed's cost only scales the
    obstacle penalty and is what the run falls back to when no stage improves on it.
    """
    if exact:
        return (c.objective, c.exposure, c.length) if c.exact else None
    if not (math.isfinite(c.objective) and inside_bounds(c.waypoints, scenario.bounds)):
        return None
    return c.objective, c.exposure, c.length


def _rivals(records, finalists, margin):
    """Indices of the coarse candidates that race: the best, and those within ``margin`` (at most ``finalists``)."""
    ranked = sorted((i for i, r in enumerate(records) if r.coarse is not None), key=lambda i: records[i].coarse.objective)
    if not ranked:
        return []
    bar = records[ranked[0]].coarse.objective * (1.0 + margin)
    return [i for n, i in enumerate(ranked[:finalists]) if n == 0 or records[i].coarse.objective <= bar]


def _costs(run):
    """``(objective, exposure, length)`` of a refiner result's route, as the next run
    from it would compute them (:func:`~routeplan.planning.refine.refine_route`'s ``seed_costs``)."""
    return run.objective, run.exposure, run.length


def _race(records, alive, scenario, tol, max_points, far_field_tol=0.0):
    """Successive halving among the rivals ``alive``; returns (records, survivors, histories).

    Each round doubles every rival's waypoints by one refiner stage, and a rival stays
    only while its estimated limit (its objective less twice its estimated resolution
    error, :func:`~routeplan.planning.refine.resolution_error`) could still beat the
    best objective reached, which refinement never raises. The schedule is fixed, so
    the race ends whatever the stages return, below the full resolution (that is for
    the survivors only).
    """
    obs = scenario.obstacles
    current = {i: records[i].coarse for i in alive}
    history = {i: list(records[i].coarse.valid_objectives) for i in alive}
    n_next = max(len(current[i].waypoints) for i in alive)
    while len(alive) > 1:
        n_next = 2 * n_next - 1
        if n_next > max(max_points // 4, 65):
            break
        steps = map_candidates(lambda i: refine_route(current[i].waypoints, scenario, obs, tol=tol,
                                                      start_points=n_next, max_points=n_next, **_one_stage(tol),
                                                      far_field_tol=far_field_tol, seed_costs=_costs(current[i])),
                               alive, scenario, far_field_tol)
        for i, step in zip(alive, steps):
            if step.objective <= current[i].objective:
                current[i] = step
                history[i] += step.valid_objectives
            records[i] = replace(records[i], raced=current[i])
        best_f = min(current[i].objective for i in alive)

        def limit(i):
            return current[i].objective * (1.0 - 2.0 * min(resolution_error(history[i]), 0.5))

        alive = [i for i in alive if current[i].objective == best_f or limit(i) < best_f]
    return current, alive, history


def race_finalists(records, scenario, tol, max_points, finalists=3, margin=0.03, far_field_tol=0.0):
    """Refine the best coarse candidates to full resolution; the records, with the winner chosen.

    A coarse route's objective can be a few per cent above its topology's optimum, more
    for routes that turn around many threats (a 20-radar field had its optimum 0.06 %
    behind at 17 points and 1.3 % ahead at full resolution). So the coarse candidates
    within ``margin`` of the best (at most ``finalists``) race by successive halving
    (:func:`_race`); the last rival standing goes on to full resolution, a lone coarse
    winner at once.

    Returns
    -------
    records : list of CandidateRecord
    best : int or None
        Index of the chosen record; None when no candidate was refined.
    """
    records = list(records)
    alive = _rivals(records, finalists, margin)
    if not alive:
        return records, None
    current, alive, history = _race(records, alive, scenario, tol, max_points, far_field_tol)
    best = None
    finals = map_candidates(lambda i: refine_route(current[i].waypoints, scenario, scenario.obstacles, tol=tol,
                                                   max_points=max_points, prior=history[i],
                                                   far_field_tol=far_field_tol, seed_costs=_costs(current[i])),
                            alive, scenario, far_field_tol)
    for i, res in zip(alive, finals):
        warm = current[i]
        records[i] = replace(records[i], refined=res if res.objective <= warm.objective else warm)
        if best is None or records[i].refined.objective < records[best].refined.objective:
            best = i
    records[best] = replace(records[best], chosen=True)
    return records, best


def seed_candidate(w, scenario):
    """A route from outside the roadmap as a :class:`Candidate` (no roadmap nodes),
    its waypoints moved into the bounds (a way past a threat can leave them)."""
    w = into_bounds(w, scenario.bounds)
    e = scenario.field.route_exposure(w)
    ln = polyline_length(w)
    sig = tuple(tuple(s) for s in topology_signature(w, scenario.threat_arrays()[0]))
    return Candidate([], w, sig, e + scenario.length_price * ln, e, ln, exact=True)


def plan_refined(scenario, options=RefinedOptions(), seeds=()):
    """The whole pipeline (method ``refined``): the stages above, in order.

    ``seeds``: extra routes (polylines from start to goal, e.g. a baseline's) that join
    the roadmap's candidates, costed exactly.

    Raises
    ------
    NoRouteError
        When every candidate violates the length limit or the no-fly zones.
    """
    o = options
    marks = [time.perf_counter()]
    rm = build_roadmap(scenario, far_field_tol=o.far_field_tol)
    marks.append(time.perf_counter())
    cands = candidates(rm, scenario, o.k, o.algorithm)
    cands = sorted(cands + [seed_candidate(w, scenario) for w in seeds], key=lambda c: c.objective)
    marks.append(time.perf_counter())
    records = screen(rm, scenario, cands, o.prune, o.prune_margin)
    marks.append(time.perf_counter())
    records = refine_coarse(records, scenario, o.tol, o.coarse_points, o.far_field_tol, o.coarse_far_field_tol,
                            o.max_points, o.finalist_margin)
    records, best = race_finalists(records, scenario, o.tol, o.max_points, o.finalists, o.finalist_margin,
                                   o.far_field_tol)
    marks.append(time.perf_counter())
    if best is None or not math.isfinite(records[best].refined.objective):
        raise NoRouteError("no feasible route: every candidate violates the length limit or the no-fly zones")
    won = records[best].refined
    info = RefinedInfo(roadmap=rm.info, candidates=tuple(r.summary() for r in records),
                       pruned=sum(r.pruned for r in records), kept=sum(not r.pruned for r in records))
    nit, nfev = newton_counts(records)
    res = PlanResult.from_waypoints(scenario, "refined", won.waypoints, won.status, won.message, info=info,
                                    timings=_timings(marks), nit=nit, nfev=nfev)
    return res.with_details(PlanDetails(rm, tuple(records)))
