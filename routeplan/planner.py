"""``plan(scenario, method=...)``: the pipeline of DESIGN.md behind one dispatcher.

``roadmap``: Voronoi roadmap (exact edge costs) → A* → the least-weight roadmap route.
``refined`` (default): roadmap → k best distinct topologies → go-around / go-between
pruning (Sec. 6.3) → each kept candidate refined by the direct method (Sec. 5.2) at a
coarse resolution → the best continued to full resolution.

Every result's exposure is recomputed exactly from its waypoints.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import os
import time

import numpy as np

from .baselines import fmm_route, grid_route, minimax_route, straight_route
from .core.exposure import route_exposure
from .core.geometry import route_is_clear
from .core.polyline import polyline_length
from .errors import InputError, NoRouteError, RouteplanError
from .planning.refine import refine_route, resolution_error
from .planning.results import PlanResult, Status
from .planning.roadmap import NODE_TOLERANCE, build_roadmap
from .planning.search import distinct_routes, shortest_route
from .planning.topology import evaluate_passages, passages, topology_signature

__all__ = ["plan", "compare", "METHODS", "result_from_waypoints", "check_option"]


def result_from_waypoints(scenario, method, waypoints, status, message, topology=None, timings=None,
                          nit=0, nfev=0):
    """A :class:`PlanResult` whose numbers are recomputed exactly from ``waypoints``."""
    wp = np.asarray(waypoints, float)
    per = route_exposure(wp, scenario, per_threat=True) if scenario.threats else np.zeros(0)
    exposure = route_exposure(wp, scenario) if scenario.threats else 0.0
    length = polyline_length(wp)
    return PlanResult(
        scenario=scenario.name, method=method, status=status, message=message, waypoints=wp,
        exposure=exposure, length=length, objective=exposure + scenario.length_price * length,
        per_threat_exposure={t.id: float(v) for t, v in zip(scenario.threats, per)},
        topology=topology or {}, timings=timings or {}, nit=nit, nfev=nfev,
    )


def _plan_roadmap(scenario, algorithm="astar"):
    t0 = time.perf_counter()
    rm = build_roadmap(scenario)
    t1 = time.perf_counter()
    nodes = shortest_route(rm, algorithm)
    t2 = time.perf_counter()
    wp = rm.path_points(nodes)
    sites = scenario.threat_arrays()[0]
    topo = {"signature": [list(s) for s in topology_signature(wp, sites)], "roadmap": rm.info}
    timings = {"roadmap_s": t1 - t0, "search_s": t2 - t1, "topology_s": 0.0, "refine_s": 0.0,
               "total_s": time.perf_counter() - t0}
    res = result_from_waypoints(scenario, "roadmap", wp, Status.CONVERGED, "least-weight roadmap route",
                                topo, timings)
    return res, rm, []


def _candidates(rm, scenario, sites, k, algorithm, tighter=0.75):
    """The k best distinct topologies of the roadmap, and tighter seeds of them.

    The least-weight roadmap route of a topology can be a far detour that the roadmap
    prices cheaply (with λ = 0 a detour to the edge of a large operating area costs
    about the go-around exposure) but from which no local refinement comes back. So
    when some candidate leaves the field's box by more than a quarter of the field's
    extent, the roadmap is searched a second time with every edge's length priced higher, by
    κ = (best roadmap objective) / |goal − start|, the objective per unit of straight
    distance; a route found that way joins the candidates when its topology is new,
    or when it is shorter than ``tighter`` times every candidate of its topology.
    """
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


def _finals(coarse, scenario, obs, tol, max_points, finalists, margin):
    """Refine the best coarse candidates to full resolution; the best result and its record.

    A coarse route's objective can be a few per cent above its topology's optimum, more
    for routes that turn around many threats (a 20-radar field had its optimum 0.06 %
    behind at 17 points and 1.3 % ahead at full resolution). So the coarse candidates
    within ``margin`` of the best (at most ``finalists``) race by successive halving:
    each round doubles every rival's waypoints by one refiner stage, and a rival stays
    only while its estimated limit (its objective less twice its estimated resolution
    error, :func:`routeplan.refine.resolution_error`) could still beat the best
    objective reached, which refinement never raises. The last rival standing goes on
    to full resolution; a lone coarse winner goes there at once.
    """
    coarse = sorted(coarse, key=lambda t: t[0])
    if not coarse:
        return None, None
    bar = coarse[0][0] * (1.0 + margin)
    alive = [r for i, (f, r) in enumerate(coarse[:finalists]) if i == 0 or f <= bar]
    current = {id(r): r["coarse"] for r in alive}
    history = {id(r): [st["objective"] for st in r["coarse"].stages if st["valid"]] for r in alive}
    n_next = max(len(current[id(r)].waypoints) for r in alive)
    while len(alive) > 1:
        n_next = 2 * n_next - 1  # a fixed schedule: the race ends whatever the stages return
        if n_next > max(max_points // 4, 65):  # the full resolution is for the survivors only
            break
        for r in alive:
            step = refine_route(current[id(r)].waypoints, scenario, obs, tol=tol, start_points=n_next,
                                max_points=n_next)
            if step.objective <= current[id(r)].objective:
                current[id(r)] = step
                history[id(r)] += [st["objective"] for st in step.stages if st["valid"]]
            r["mid"] = current[id(r)]
        best_f = min(current[id(r)].objective for r in alive)

        def limit(r):
            err = resolution_error(history[id(r)])
            return current[id(r)].objective * (1.0 - 2.0 * min(err, 0.5))

        alive = [r for r in alive if current[id(r)].objective == best_f or limit(r) < best_f]
    best, best_rec = None, None
    for r in alive:
        warm = current[id(r)]
        res = refine_route(warm.waypoints, scenario, obs, tol=tol, max_points=max_points, prior=history[id(r)])
        if res.objective > warm.objective:
            res = warm
        r["refined"] = res
        if best is None or res.objective < best.objective:
            best, best_rec = res, r
    return best, best_rec


def _plan_refined(scenario, k=8, prune=True, algorithm="astar", tol=1e-5, max_points=513,
                  coarse_points=33, finalists=3, prune_margin=0.2, finalist_margin=0.03):
    t0 = time.perf_counter()
    rm = build_roadmap(scenario)
    t1 = time.perf_counter()
    sites = scenario.threat_arrays()[0]
    cands = _candidates(rm, scenario, sites, k, algorithm)
    t2 = time.perf_counter()
    records = []
    for c in cands:
        ps = evaluate_passages(passages(rm, c.nodes), scenario)
        dominated = [p for p in ps if p.ratio is not None and p.ratio > 1.0]
        records.append({"candidate": c, "passages": ps, "pruned": bool(dominated) and prune})
    # The criterion weighs one pair of threats alone; the roadmap has already priced the
    # ways around that pair among all the threats. So the roadmap's best candidate is
    # never pruned (on random_field_20 it is the optimum, with D = 1.69 and 1.97).
    # A monte-carlo study (scenarios/studies/pruning.yaml) found the optimum pruned on 3
    # of 100 20-radar fields; each time its roadmap route was within 17 % of the best
    # roadmap route. Candidates that close are kept whatever the criterion says.
    if records:
        best_roadmap = min(r["candidate"].objective for r in records)
        for r in records:
            if r["candidate"].objective <= (1.0 + prune_margin) * best_roadmap:
                r["pruned"] = False
    t3 = time.perf_counter()
    obs = scenario.obstacles
    # coarse refinement of every kept candidate, then full resolution for the best few
    coarse = []
    for r in records:
        if r["pruned"]:
            continue
        wp = r["candidate"].waypoints
        # one stage, at one resolution for every candidate, so that they compare alike
        res = refine_route(wp, scenario, obs, tol=tol, max_points=coarse_points, start_points=coarse_points)
        r["coarse"] = res
        coarse.append((res.objective, r))
    best, best_rec = _finals(coarse, scenario, obs, tol, max_points, finalists, finalist_margin)
    t4 = time.perf_counter()
    if best is None or not math.isfinite(best.objective):
        raise NoRouteError("no feasible route: every candidate violates the length limit or the no-fly zones")
    topo = {
        "signature": [list(s) for s in topology_signature(best.waypoints, sites)],
        "roadmap": rm.info,
        "candidates": [
            {
                "signature": [list(s) for s in r["candidate"].signature],
                "roadmap_objective": r["candidate"].objective,
                "criterion": [p.to_dict() for p in r["passages"] if p.ratio is not None],
                "pruned": r["pruned"],
                "refined_objective": (r.get("refined") or r.get("mid") or r.get("coarse")).objective
                if (r.get("refined") or r.get("coarse")) else None,
                "chosen": r is best_rec,
            }
            for r in records
        ],
        "pruned": sum(r["pruned"] for r in records),
        "kept": sum(not r["pruned"] for r in records),
    }
    timings = {"roadmap_s": t1 - t0, "search_s": t2 - t1, "topology_s": t3 - t2, "refine_s": t4 - t3,
               "total_s": time.perf_counter() - t0}
    nit = sum(r[key].nit for r in records for key in ("coarse", "mid", "refined") if key in r)
    nfev = sum(r[key].nfev for r in records for key in ("coarse", "mid", "refined") if key in r)
    res = result_from_waypoints(scenario, "refined", best.waypoints, best.status, best.message, topo, timings,
                                nit, nfev)
    return res, rm, records


def _baseline(name, route_fn, scenario, **options):
    t0 = time.perf_counter()
    wp, info = route_fn(scenario, **options)
    elapsed = time.perf_counter() - t0
    sites = scenario.threat_arrays()[0]
    topo = {"signature": [list(s) for s in topology_signature(wp, sites)], name: info}
    timings = {"roadmap_s": 0.0, "search_s": 0.0, "topology_s": 0.0, "refine_s": 0.0, "total_s": elapsed}
    status, message = Status.CONVERGED, f"{name} baseline"
    if name == "fmm" and info.get("refine_status") not in (None, "CONVERGED"):
        status = Status[info["refine_status"]]
        message = f"fmm baseline; polish: {info.get('refine_message', '')}"
    res = result_from_waypoints(scenario, name, wp, status, message, topo, timings)
    return res, None, []


def _plan_straight(scenario):
    return _baseline("straight", straight_route, scenario)


def _plan_minimax(scenario, step=None, length_budget=1.1):
    return _baseline("minimax", minimax_route, scenario, step=step, length_budget=length_budget)


def _plan_grid(scenario, resolution=151, connectivity=16):
    return _baseline("grid", grid_route, scenario, resolution=resolution, connectivity=connectivity)


def _plan_fmm(scenario, grid=401, polish=True, tol=1e-5):
    return _baseline("fmm", fmm_route, scenario, grid=grid, polish=polish, tol=tol)


METHODS = {"refined": _plan_refined, "roadmap": _plan_roadmap, "straight": _plan_straight,
           "minimax": _plan_minimax, "grid": _plan_grid, "fmm": _plan_fmm}


def plan(scenario, method="refined", return_details=False, verify=False, **options):
    """Plan a least-exposure route.

    Parameters
    ----------
    scenario : Scenario
    method : {"refined", "roadmap", "straight", "minimax", "grid", "fmm"}
        ``refined`` (default) runs the whole pipeline; ``roadmap`` stops at the best
        roadmap route. The baselines (:mod:`routeplan.baselines`): ``straight`` (the
        segment, or the shortest path around obstacles), ``minimax`` (Sec. 6.4),
        ``grid`` (lattice Dijkstra on exact edge costs), ``fmm`` (fast marching,
        polished by the refiner; extra ``[fmm]``).
    return_details : bool
        Also return ``(roadmap, candidate records)`` for plotting and studies.
    verify : bool
        Check the plan globally (:func:`routeplan.verify.verify_plan`): fast
        marching on a lattice sized to the scenario, polished by the refiner. The
        result's ``verification`` holds the check; when the check's route is better,
        it is returned instead, with a :class:`RouteplanWarning`. Needs ``[fmm]``.
    **options
        ``k`` (distinct topologies, default 8), ``prune`` (default True), ``algorithm``
        (``"astar"`` or ``"dijkstra"``), ``tol`` (refiner tolerance, Eq. 5.2),
        ``max_points`` (largest refiner resolution), ``coarse_points`` (33: resolution
        at which every kept candidate is first refined), ``finalists`` (3) and
        ``finalist_margin`` (0.03: the best coarse candidate and, up to ``finalists``
        in all, those within this share of it are refined to full resolution),
        ``prune_margin`` (0.2: candidates whose roadmap objective is within this share
        of the best are never pruned). ``minimax``: ``step`` (Δl,
        default 1 % of |start − goal|), ``length_budget`` (1.1). ``grid``:
        ``resolution`` (151 nodes along the longer side), ``connectivity`` (8 or 16).
        ``fmm``: ``grid`` (401), ``polish`` (True), ``tol``.

    Returns
    -------
    PlanResult
        Or ``(PlanResult, Roadmap, list)`` with ``return_details``.

    Raises
    ------
    NoRouteError
        When no feasible route exists.
    ValueError
        For an unknown method.

    Examples
    --------
    >>> import routeplan
    >>> scn = routeplan.load_scenario("scenarios/single_radar_45.yaml")
    >>> res = routeplan.plan(scn)
    >>> round(res.exposure, 4), res.success
    (0.6159, True)
    """
    try:
        fn = METHODS[method]
    except KeyError:
        raise InputError(f"unknown method {method!r}; choose from {sorted(METHODS)}") from None
    allowed = [p for p in inspect.signature(fn).parameters if p != "scenario"]
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise InputError(f"unknown option(s) {', '.join(unknown)} for method {method!r}; "
                         f"it takes {', '.join(allowed) or 'no options'}")
    for name, value in options.items():
        check_option(name, value)
    scenario = _as_scenario(scenario)
    if _too_close(scenario):
        res, rm, records = _adjacent_endpoints(scenario, method), None, []
    else:
        res, rm, records = _run_normalised(fn, scenario, options)
    if not math.isfinite(res.objective):
        hit = [t.id for t, v in zip(scenario.threats, res.per_threat_exposure.values()) if not math.isfinite(v)]
        raise NoRouteError(f"{scenario.name}: the {method} route passes through threat(s) {', '.join(hit) or '?'}: "
                           "its exposure is infinite")
    if verify:
        from .verify import verify_plan

        t0 = time.perf_counter()
        res = verify_plan(scenario, res, tol=options.get("tol", 1e-5))
        spent = time.perf_counter() - t0
        timings = dict(res.timings, verify_s=spent, total_s=res.timings.get("total_s", 0.0) + spent)
        res = dataclasses.replace(res, timings=timings)
    if not route_is_clear(res.waypoints, scenario.obstacles):  # pragma: no cover - defensive
        raise NoRouteError("internal check failed: the route enters a no-fly zone")
    return (res, rm, records) if return_details else res


def _is_int(v):
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def _is_real(v):
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and math.isfinite(v)


# option -> (check, what it must be); one table for every method's options
_OPTION_RULES = {
    "k": (lambda v: _is_int(v) and v >= 1, "a positive integer"),
    "prune": (lambda v: isinstance(v, (bool, np.bool_)), "True or False"),
    "polish": (lambda v: isinstance(v, (bool, np.bool_)), "True or False"),
    "verify": (lambda v: isinstance(v, (bool, np.bool_)), "True or False"),
    "algorithm": (lambda v: v in ("astar", "dijkstra"), "'astar' or 'dijkstra'"),
    "tol": (lambda v: _is_real(v) and 0 < v < 1, "a number in (0, 1)"),
    "max_points": (lambda v: _is_int(v) and 9 <= v <= 65537, "an integer from 9 to 65537"),
    "coarse_points": (lambda v: _is_int(v) and 5 <= v <= 65537, "an integer from 5 to 65537"),
    "finalists": (lambda v: _is_int(v) and v >= 1, "a positive integer"),
    "prune_margin": (lambda v: _is_real(v) and v >= 0, "a finite number >= 0"),
    "finalist_margin": (lambda v: _is_real(v) and v >= 0, "a finite number >= 0"),
    "step": (lambda v: v is None or (_is_real(v) and v > 0), "None or a number > 0"),
    "length_budget": (lambda v: _is_real(v) and v >= 1, "a finite number >= 1"),
    "resolution": (lambda v: _is_int(v) and 3 <= v <= 4001, "an integer from 3 to 4001"),
    "connectivity": (lambda v: v in (8, 16), "8 or 16"),
    "grid": (lambda v: _is_int(v) and 11 <= v <= 4001, "an integer from 11 to 4001"),
}


def check_option(name, value):
    """InputError unless ``value`` is in the domain of option ``name``."""
    rule = _OPTION_RULES.get(name)
    if rule is not None and not rule[0](value):
        raise InputError(f"option {name} must be {rule[1]}, got {value!r}")


def _as_scenario(obj):
    """A Scenario, or a scenario file's path loaded; TypeError for anything else."""
    from .model import Scenario

    if isinstance(obj, Scenario):
        return obj
    if isinstance(obj, (str, os.PathLike)):
        from .io.scenario import load_scenario

        return load_scenario(obj)
    raise TypeError(f"plan() takes a Scenario or the path of a scenario file, got {type(obj).__name__}; "
                    "build one with routeplan.Scenario(...) or routeplan.scenario_io.scenario_from_dict(...)")


_POWER_RANGE = (1e-50, 1e50)


def _run_normalised(fn, scenario, options):
    """Run a method, on powers rescaled to at most 1 when they are extreme.

    Dividing every power and the length price by the largest power P leaves the
    optimal route unchanged (the objective is divided by P) and keeps the refiner's
    Hessians, which grow like the powers, far from overflow. The result's numbers are
    recomputed exactly on the original scenario; a route whose exposure overflows
    double precision is refused.
    """
    powers = scenario.threat_arrays()[1]
    top = float(powers.max()) if len(powers) else 1.0
    if _POWER_RANGE[0] <= top <= _POWER_RANGE[1]:
        res, rm, records = fn(scenario, **options)
    else:
        cons = dataclasses.replace(scenario.constraints, length_price=scenario.length_price / top)
        threats = [dataclasses.replace(t, power=t.power / top) for t in scenario.threats]
        scaled = scenario.replace(threats=threats, constraints=cons)
        res, rm, records = fn(scaled, **options)
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused just below
            res = result_from_waypoints(scenario, res.method, res.waypoints, res.status, res.message, res.topology,
                                        res.timings, res.nit, res.nfev)
    if not math.isfinite(res.objective) and math.isfinite(top) and top > _POWER_RANGE[1]:
        raise RouteplanError(f"{scenario.name}: the route's exposure overflows double precision (largest power "
                             f"{top:g}); rescale the powers")
    return res, rm, records


def _too_close(scenario):
    """Are start and goal closer than the roadmap resolves (1e-9 of the field's extent)?"""
    return float(np.hypot(*(scenario.goal - scenario.start))) <= NODE_TOLERANCE * scenario.field_frame[1]


def _adjacent_endpoints(scenario, method):
    """The straight segment, for start and goal closer than any planner resolves.

    Over a distance below 1e-9 of the field's extent the exposure density is constant
    to that precision, and the straight segment is the least-exposed route.
    """
    return result_from_waypoints(scenario, method, np.array([scenario.start, scenario.goal]), Status.CONVERGED,
                                 "start and goal closer than 1e-9 of the field's extent: the straight segment")


def compare(scenario, methods=None, options=None):
    """Plan one scenario with several methods and score them alike.

    Parameters
    ----------
    scenario : Scenario
    methods : sequence of str or None
        Default: every method of :data:`METHODS` (``fmm`` only when scikit-fmm is
        installed).
    options : dict or None
        Per-method options, e.g. ``{"grid": {"resolution": 201}}``.

    Returns
    -------
    list of PlanResult or RouteplanError
        One entry per method, in order; a method that finds no route (or lacks its
        extra) contributes the exception instead of a result.

    Examples
    --------
    >>> import routeplan
    >>> scn = routeplan.load_scenario("scenarios/single_radar_45.yaml")
    >>> [r.method for r in routeplan.compare(scn, ["refined", "straight"])]
    ['refined', 'straight']
    """
    if methods is None:
        methods = [m for m in METHODS if m != "fmm" or has_fmm()]
    options = options or {}
    unknown = sorted(set(methods) - set(METHODS)) + sorted(set(options) - set(methods))
    if unknown:
        raise InputError(f"unknown or unused method(s) {', '.join(unknown)}; choose from {sorted(METHODS)}")
    out = []
    for m in methods:
        try:
            out.append(plan(scenario, method=m, **options.get(m, {})))
        except RouteplanError as exc:
            out.append(exc)
    return out


def has_fmm():
    try:
        import skfmm  # noqa: F401
    except ImportError:
        return False
    return True
