"""In-flight replanning: :class:`Planner` keeps what it planned and warm-starts from it.

A vehicle flying a planned route replans when it has moved on, when a pop-up threat
appears, when a threat is gone or has moved. Planning from scratch rebuilds the
roadmap and refines every topology again; most of that is already known:

* **the vehicle moved on** (``position``): the rest of an optimal route is optimal from
  any of its points (Bellman), so only the first waypoints of the route from the
  nearest point on it are re-optimised, in a window that grows until its held end no
  longer pulls (:meth:`Planner._advance`); the rest, and the resolution error the last
  plan's stages estimated, are kept. When that error is unknown or too large for the
  shorter route, or the move is too large for one resolution, the route is refined warm
  at a quarter of its resolution, half, then its own (three stages, so that convergence
  is checked as in a fresh plan);
* **a threat appeared, moved or went** (``add_threats``, ``move_threats``,
  ``remove_threats``): the warm route, the other topologies of the last plan that were
  within ``prune_margin`` of its best (each cut at the vehicle) and, around each new or
  moved threat near the route, the two ways past it (one each side) join the changed
  field's own roadmap topologies (an edit can open a corridor no route of the last plan
  is near); of two seeds of one topology the cheaper is kept, and they are refined at
  the coarse resolution and race to full resolution as the candidates of a fresh plan
  do (:func:`routeplan.planning.pipeline.race_finalists`). The changed field's roadmap
  is derived from the last one (:func:`routeplan.planning.roadmap_edit.edited_roadmap`:
  exact weights, a cell for each new threat, about 2 ms) rather than built again, on
  plain fields without obstacles and for up to
  :data:`~routeplan.planning.roadmap_edit.REUSE_EDITS` edited threats in a row.

The result is a :class:`~routeplan.planning.results.PlanResult` of the changed scenario
with every number recomputed exactly, as a fresh :func:`routeplan.plan` reports it;
``replan(full=True)`` runs that fresh plan instead (the check the test-suite and
``benchmarks/replan_latency.py`` run against random edits).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import NamedTuple

import numpy as np

from .core import farfield
from .core.geometry import route_is_clear
from .core.polyline import length_and_grad, polyline_length, resample
from .errors import InputError, NoRouteError
from .model import Threat
from .planner import plan
from .planning.options import RefinedOptions
from .planning.pipeline import candidates, newton_counts, race_finalists, refine_coarse, screen, seed_candidate
from .planning.newton import NEWTON_LIMIT, NEWTON_STUCK, Objective, newton_stage
from .planning.refine import refine_route, refiner_splits, resolution_error
from .planning.results import CandidateRecord, PlanResult, Status
from .planning.roadmap import build_roadmap, field_spacing
from .planning.roadmap_edit import edited_roadmap, threat_index

__all__ = ["Planner", "cut_route"]

WINDOW = 16
"""Waypoints re-optimised first when the vehicle has moved on (the window grows ×4)."""


class _Outcome(NamedTuple):
    """A replan's route before its result is made, and the Newton work that found it."""

    objective: float
    waypoints: np.ndarray
    status: Status
    message: str
    nit: int = 0
    nfev: int = 0


def _absolute_error(run):
    """The estimated resolution error of a refiner run, absolute (``inf`` when unknown)."""
    err = run.error_estimate
    if not math.isfinite(err):
        err = resolution_error([s.objective for s in run.stages if s.valid])
    return err * abs(run.objective) if math.isfinite(err) else math.inf


def _freeing_gain(field, price, w3, obj, scale):
    """What freeing the middle of three waypoints ``w3`` would gain: ``½ gᵀ H⁻¹ g`` over
    its two segments (exact gradient and segment Hessians); ``inf`` when the
    block is not positive definite."""
    _, ga, gb = field.segment_exposure_grad(w3[:-1], w3[1:])
    g = gb[0] + ga[1] + price * length_and_grad(w3)[1][1]
    hs = obj.segment_hessians(w3, 1e-7 * scale)
    h = hs[0, 2:, 2:] + hs[1, :2, :2]
    h = 0.5 * (h + h.T)
    det = h[0, 0] * h[1, 1] - h[0, 1] * h[1, 0]
    if not (h[0, 0] > 0 and det > 0 and np.all(np.isfinite(g))):
        return math.inf
    step = np.linalg.solve(h, g)
    return 0.5 * float(g @ step)


def _timed(spent, key, fn, *args):
    """``fn(*args)``, its wall time added to ``spent[key]`` (seconds)."""
    t = time.perf_counter()
    try:
        return fn(*args)
    finally:
        spent[key] = spent.get(key, 0.0) + time.perf_counter() - t


def _beside(first, second, scenario, far_field_tol):
    """``(first(), second())``, ``first`` on another Python thread (its kernel calls on one
    thread, :func:`~routeplan.core.exposure.one_thread`) where the candidates' refinements
    run side by side (:func:`~routeplan.planning.pipeline.map_candidates`), else in turn."""
    from concurrent.futures import wait

    from .core.exposure import one_thread
    from .planning.pipeline import refines_side_by_side, workers

    if not refines_side_by_side(scenario, 2, far_field_tol):
        return first(), second()

    def alone():
        with one_thread():
            return first()

    job = workers(1).submit(alone)
    try:
        other = second()
    except BaseException:
        wait([job])  # the worker's run ends before the error goes on
        raise
    return job.result(), other


def cut_route(route, position):
    """The part of polyline ``route`` after its point nearest ``position``, from ``position``.

    Parameters
    ----------
    route : ndarray, shape (K, 2)
    position : array_like, shape (2,)

    Returns
    -------
    ndarray, shape (M, 2)
        ``position``, then the waypoints after the nearest point (the goal last).
    """
    w = np.asarray(route, float)
    p = np.asarray(position, float)
    a, b = w[:-1], w[1:]
    v = b - a
    vv = np.einsum("ij,ij->i", v, v)
    t = np.clip(np.divide(np.einsum("ij,ij->i", p - a, v), vv, out=np.zeros(len(v)), where=vv > 0), 0.0, 1.0)
    d = np.hypot(*(a + t[:, None] * v - p).T)
    j = int(np.argmin(d))
    rest = w[j + 1:]
    if len(rest) and np.array_equal(rest[0], p):
        rest = rest[1:]
    out = np.vstack([p, rest]) if len(rest) else np.vstack([p, w[-1]])
    return out


def _passing(route, site, radius, side):
    """``route`` pushed out of the disc of ``radius`` about ``site``, on one side of it.

    ``side`` +1 keeps each point on its own side of the site (radially out), −1 moves it
    to the other side (reflected across the line through the site along the route).
    """
    w = np.array(route, float)
    d = w[1:-1] - site
    r = np.hypot(*d.T)
    near = np.flatnonzero(r < radius) + 1
    if near.size == 0:
        return w
    u = w[-1] - w[0]
    u = u / max(float(np.hypot(*u)), 1e-300)
    di = w[near] - site
    if side < 0:  # the dot products as float(di[k] @ u) gives them, to the bit
        di = (2.0 * (di[:, 0] * u[0] + di[:, 1] * u[1]))[:, None] * u - di
    n = np.hypot(di[:, 0], di[:, 1])
    on = n == 0.0
    di[on], n[on] = (-u[1], u[0]), 1.0
    w[near] = site + radius * di / n[:, None]
    return w


class Planner:
    """Plans a scenario, keeps the plan, and replans after changes.

    Parameters
    ----------
    scenario : Scenario
    **options
        Options of method ``refined`` (:class:`~routeplan.planning.options.RefinedOptions`).

    Examples
    --------
    >>> from routeplan import Planner, Threat, load_scenario
    >>> p = Planner(load_scenario("scenarios/two_radars_offset.yaml"))
    >>> first = p.plan()
    >>> moved = p.replan(position=first.waypoints[20])
    >>> bool(moved.objective < first.objective)
    True
    """

    def __init__(self, scenario, **options):
        self.options = RefinedOptions.from_mapping("refined", options)
        self.scenario = scenario
        self.result = None
        self._routes = []  # (objective, waypoints): the last plan's route, then its other topologies
        self._roadmap = None  # the roadmap of the current threats (built, or edited from the last one)
        self._resolution = math.inf  # the last route's estimated resolution error (absolute)

    def plan(self):
        """A fresh plan of the current scenario (:func:`routeplan.plan`, method ``refined``)."""
        res = plan(self.scenario, keep_details=True, **dataclasses.asdict(self.options))
        self._keep(res)
        return res

    def _keep(self, res):
        self.result = res
        self._roadmap = getattr(res.details, "roadmap", None)
        records = getattr(res.details, "candidates", ()) or ()
        self._routes = [(res.objective, np.asarray(res.waypoints, float))] + self._others(records)
        chosen = [rec.best for rec in records if rec.chosen and rec.best is not None]
        self._resolution = _absolute_error(chosen[0]) if chosen and res.success else math.inf

    def _others(self, records):
        """(objective, waypoints) of each refined topology of ``records``, best first."""
        seen, out = set(), []
        for rec in records:
            best = rec.best
            if best is None or rec.chosen or not math.isfinite(best.objective):
                continue
            if rec.candidate.signature not in seen:
                seen.add(rec.candidate.signature)
                out.append((best.objective, np.asarray(best.waypoints, float)))
        return sorted(out, key=lambda t: t[0])[: self.options.k]

    def edited(self, position=None, heading=None, add_threats=(), remove_threats=(), move_threats=None):
        """The current scenario with the changes of :meth:`replan` applied (validated)."""
        scn = self.scenario
        threats = list(scn.threats)
        names = {t.id: i for i, t in enumerate(threats)}
        gone = set()
        for name in remove_threats or ():
            name = getattr(name, "id", name)
            if name not in names:
                raise InputError(f"remove_threats: no threat named {name!r}")
            gone.add(name)
        for name, pos in (move_threats or {}).items():
            if name not in names or name in gone:
                raise InputError(f"move_threats: no threat named {name!r}")
            p = np.asarray(pos, float)
            if p.shape != (2,) or not np.all(np.isfinite(p)):
                raise InputError(f"move_threats[{name!r}] must be a finite (x, y), got {pos!r}")
            threats[names[name]] = dataclasses.replace(threats[names[name]], position=p)
        threats = [t for t in threats if t.id not in gone]
        for t in add_threats or ():
            if not isinstance(t, Threat):
                raise InputError(f"add_threats takes Threat objects, got {type(t).__name__}")
            threats.append(t)
        changes = {"threats": threats}
        if position is not None:
            p = np.asarray(position, float)
            if p.shape != (2,) or not np.all(np.isfinite(p)):
                raise InputError(f"position must be a finite (x, y), got {position!r}")
            changes["start"] = p
        if heading is not None:
            if not (isinstance(heading, (int, float)) and math.isfinite(heading)):
                raise InputError(f"heading must be a finite angle in radians, got {heading!r}")
            if scn.vehicle is not None:
                changes["vehicle"] = dataclasses.replace(scn.vehicle, start_heading=float(heading))
        return dataclasses.replace(scn, **changes)

    def replan(self, position=None, heading=None, add_threats=(), remove_threats=(), move_threats=None,
               full=False):
        """Replan after the vehicle moved or the threats changed; warm-started from the last plan.

        Parameters
        ----------
        position : array_like, shape (2,), optional
            The vehicle's position: the new start.
        heading : float, optional
            Its heading (radians), the start heading of a scenario with a vehicle
            (flyable routes); a route without a vehicle has no heading.
        add_threats : sequence of Threat
        remove_threats : sequence of str (threat ids)
        move_threats : dict {id: (x, y)}
        full : bool
            Plan the changed scenario from scratch instead.

        Returns
        -------
        PlanResult
            Of the changed scenario, which becomes the planner's scenario. Its
            ``timings``: ``edit_s`` (the edited scenario, checked), ``roadmap_s`` (the
            roadmap derived from the last one, or built), ``search_s`` (its candidates
            and the warm seeds), ``topology_s`` (their screen), ``refine_s`` (every
            refinement: the window, or the seeds' coarse stages, the race and the
            finals) and ``total_s``; where the roadmap is built while the warm seeds are
            refined on another core, those phases overlap and their sum exceeds
            ``total_s``. Its ``nit`` and ``nfev``: the Newton iterations and objective
            evaluations of every refinement it ran (the window's, every seed's).
        """
        t_start = time.perf_counter()
        new = self.edited(position, heading, add_threats, remove_threats, move_threats)
        if self.result is None or full or new.vehicle is not None or not new.field.plain:
            self.scenario = new
            return self.plan()
        spent = {"edit_s": time.perf_counter() - t_start, "roadmap_s": 0.0, "search_s": 0.0, "topology_s": 0.0,
                 "refine_s": 0.0}
        start = new.start
        warm_seed = cut_route(self.result.waypoints, start)
        edits = bool(add_threats or remove_threats or move_threats)
        if not edits:  # the vehicle moved on: the rest of the route is optimal (Bellman)
            best, resolution, records = _timed(spent, "refine_s", self._moved_on, new, warm_seed)
        else:  # the field changed: the warm route races the other topologies
            best, resolution, records = self._field_changed(new, warm_seed, add_threats, move_threats, spent)
        if best is None:  # no warm candidate is feasible: plan afresh
            self.scenario = new
            return self.plan()
        spent["total_s"] = time.perf_counter() - t_start
        res = PlanResult.from_waypoints(new, "refined", best.waypoints, Status(best.status),
                                        f"replanned (warm): {best.message}", timings=spent, nit=best.nit,
                                        nfev=best.nfev)
        self.scenario = new
        self.result = res
        self._resolution = resolution if res.success else math.inf
        others = self._others(records) if records else [(f, cut_route(w, start)) for f, w in self._routes[1:]]
        self._routes = [(res.objective, res.waypoints)] + others
        return res

    def _moved_on(self, new, warm_seed):
        """``(best, absolute resolution error, ())`` after the vehicle moved on: the window
        of :meth:`_advance`, or the rest of the route refined in three stages (a quarter,
        half, then full resolution) so that convergence is checked, not assumed. ``best``
        (:class:`_Outcome`) counts the Newton iterations and evaluations taken, the
        window's included."""
        spent = [0, 0]
        best = self._advance(new, warm_seed, spent)
        if best is not None:
            return best._replace(nit=spent[0], nfev=spent[1]), self._resolution, ()
        o = self.options
        n = max(len(warm_seed), 33)
        warm = refine_route(warm_seed, new, new.obstacles, tol=o.tol, start_points=(n + 3) // 4,
                            max_points=max(n, o.max_points), far_field_tol=o.far_field_tol)
        best = _Outcome(warm.objective, warm.waypoints, warm.status, warm.message, spent[0] + warm.nit,
                        spent[1] + warm.nfev)
        return best, _absolute_error(warm), ()

    def _edited_roadmap(self, new):
        """The roadmap of ``new`` derived from the current one
        (:func:`~routeplan.planning.roadmap_edit.edited_roadmap`), or None (build it)."""
        index, changed = threat_index(self.scenario, new)
        return edited_roadmap(self._roadmap, self.scenario, new, index, changed, self.options.far_field_tol)

    def _field_changed(self, new, warm_seed, add_threats, move_threats, spent=None):
        """``(best or None, absolute resolution error, records)`` after a threat edit (``best``
        an :class:`_Outcome`, counting the Newton work of every record's runs): the
        warm route, the other topologies and the ways past each new threat race the changed
        field's own roadmap topologies from the coarse resolution, as in a fresh plan.

        The roadmap is derived from the last one where it can be (:meth:`_edited_roadmap`:
        2-3 ms at 20-100 threats); its candidates are then found first, and every seed's coarse
        stage runs after (side by side, :func:`~routeplan.planning.pipeline.refine_coarse`).
        Where it must be built, the warm seeds, which do not need it, have their coarse
        stages run on another core while it is built, searched and screened
        (:func:`_beside`; measured with the derived roadmap, that order was slower: 22
        against 17 ms at 20 threats, 42-48 against 33-41 ms at 100). Either way a roadmap
        candidate cheaper than the warm seed of its topology takes that seed's place, as
        if it had been offered first. Each phase's wall time is added to ``spent``
        (:meth:`replan`'s ``timings``).
        """
        o = self.options
        spent = {} if spent is None else spent
        edited = _timed(spent, "roadmap_s", self._edited_roadmap, new)
        best = {}  # signature -> the seed of least objective of that topology

        def offer(c):
            if c.signature not in best or c.objective < best[c.signature].objective:
                best[c.signature] = c

        def seeds():  # at the coarse resolution: a seed that refinement cannot improve comes back as it is
            old, passing = self._alternatives(new, warm_seed, add_threats, move_threats)
            for w in [warm_seed] + old + passing:
                offer(seed_candidate(resample(w, o.coarse_points), new))

        _timed(spent, "search_s", seeds)
        warm = list(best.values())

        def coarse(cands):
            return _timed(spent, "refine_s", refine_coarse, [CandidateRecord(c, ()) for c in cands], new, o.tol,
                          o.coarse_points, o.far_field_tol, o.coarse_far_field_tol, o.max_points, o.finalist_margin)

        # and the changed field's own roadmap topologies: an edit can open a corridor that
        # no route of the last plan is near (measured: a pop-up on 100-radar fields, 1.1 %
        # missed without them). Of two seeds of one topology the cheaper starts: the warm
        # route resampled beside a pop-up starts far above the roadmap's route round it
        # (15-36 coarse Newton steps against 6-16, measured at 20 threats)
        def roadmap_candidates(rm=None):
            if rm is None:
                rm = _timed(spent, "roadmap_s", lambda: build_roadmap(new, far_field_tol=o.far_field_tol))
            self._roadmap = rm
            found = _timed(spent, "search_s", candidates, rm, new, o.k, o.algorithm)
            screened = _timed(spent, "topology_s", screen, rm, new, found, o.prune, o.prune_margin, False)
            return [rec.candidate for rec in screened if not rec.pruned]

        def edited_candidates():
            try:
                return roadmap_candidates(edited)
            except NoRouteError:  # an edge the edit closed cut the derived roadmap: build it
                return roadmap_candidates()

        if edited is not None:  # cheap: the candidates first, so no warm seed is refined in vain
            warm_records, found = [], edited_candidates()
        else:
            warm_records, found = _beside(lambda: coarse(warm), roadmap_candidates, new, o.far_field_tol)
        for c in found:
            offer(c)
        done = {id(r.candidate): r for r in warm_records}
        cands = list(best.values())
        fresh = iter(coarse([c for c in cands if id(c) not in done]))
        records = [done[id(c)] if id(c) in done else next(fresh) for c in cands]
        records, i = _timed(spent, "refine_s", race_finalists, records, new, o.tol, o.max_points, o.finalists,
                            o.finalist_margin, o.far_field_tol)
        if i is None or not math.isfinite(records[i].refined.objective):
            return None, math.inf, records
        r = records[i].refined
        best = _Outcome(r.objective, r.waypoints, r.status, r.message, *newton_counts(records))
        return best, _absolute_error(r), records

    def _advance(self, new, seed, spent=None):
        """The rest of the route re-optimised where the vehicle's move changed it, or None.

        The route after the vehicle is the last plan's: optimal, at the resolution the
        last plan's stages checked (Bellman: the rest of an optimal route is optimal
        from any of its points). Only its first waypoints are re-optimised, ``WINDOW``
        of them, the rest held (damped Newton at full precision on that part,
        :func:`~routeplan.planning.newton.newton_stage`). The window grows (×4) while
        freeing the first held waypoint would still gain more than ``1e-4 · tol`` of
        the objective (its Newton gain on its own 2 × 2 block: the held waypoints
        further on have the last plan's gradient, unchanged). Returns
        an :class:`_Outcome`, or None when the last plan's
        resolution error is unknown or exceeds ``tol`` on the shorter route, when
        Newton does not converge in a window (a move too large for the route's
        resolution: measured on drifts of many waypoint spacings), or when the
        window's route is not clear of the obstacles: the caller then refines in stages.
        The Newton iterations and evaluations its windows took are added to ``spent``
        (a list ``[nit, nfev]``) whatever it returns.
        """
        spent = [0, 0] if spent is None else spent
        o = self.options
        if not math.isfinite(self._resolution):
            return None  # the last plan's resolution error is unknown: nothing to carry
        w = np.array(seed, float)
        price = new.length_price
        field = new.field
        if refiner_splits(field, o.far_field_tol):
            field = farfield.NearFarField(field, price, o.far_field_tol, tree=field.source_tree)
        f_old = self.result.objective
        penalty = 100.0 * max(f_old, 1e-12) / new.field_frame[1] ** 2
        ftol = 1e-3 * o.tol
        size = WINDOW
        while True:
            k = min(size, len(w) - 2)  # free waypoints 1..k, held k+1..
            if k < 1:  # the position and the goal: nothing to move
                break
            obj = Objective(new, w[0], w[k + 1], list(new.obstacles), penalty, price, field=field)
            res = newton_stage(obj, w[:k + 2], new, maxiter=100, ftol=ftol)
            spent[0] += res.nit
            spent[1] += obj.nfev
            if res.message in (NEWTON_LIMIT, NEWTON_STUCK):
                return None  # a move too large for one resolution: the stages take it
            w[1:k + 1] = res.waypoints[1:-1]
            # the window is long enough when its held end no longer pulls
            if k + 2 >= len(w) or _freeing_gain(field, price, w[k:k + 3], obj,
                                                new.field_frame[1]) <= 0.1 * ftol * f_old:
                break
            size *= 4
        if not route_is_clear(w, new.obstacles):
            return None
        e = field.route_exposure(w)
        f = e + price * polyline_length(w)
        err = self._resolution / max(abs(f), 1e-300)
        if not (math.isfinite(f) and err <= o.tol):
            return None
        msg = (f"the first {min(k, len(w) - 2)} waypoints re-optimised, the rest is the last plan's route; "
               f"estimated resolution error {err:.1e} <= {o.tol:g} (relative), from the last plan's stages")
        return _Outcome(f, w, Status.CONVERGED, msg)

    def _alternatives(self, new, warm, add_threats, move_threats):
        """Seeds besides the warm route ``warm`` (the last plan's route cut at the vehicle,
        :func:`cut_route`): the last plan's other topologies, cut there too, and both ways
        past each new or moved threat near it."""
        # the other topologies that were within the pruning margin of the best
        best, start = self._routes[0][0], warm[0]
        old = [cut_route(w, start) for f, w in self._routes[1:] if f <= (1.0 + self.options.prune_margin) * best]
        passing = []

        sites = new.threat_arrays()[0] if new.field.plain else new.field.sites
        spacing = field_spacing(np.vstack([sites, [new.start], [new.goal]])) if len(sites) > 1 else 1.0
        changed = [np.asarray(t.position, float) for t in add_threats or ()]
        changed += [np.asarray(p, float) for p in (move_threats or {}).values()]
        for site in changed:
            gap = float(np.min(np.hypot(*(warm - site).T)))
            if gap > 2.0 * spacing:
                continue
            radius = gap + 0.5 * spacing
            passing += [_passing(warm, site, radius, +1), _passing(warm, site, radius, -1)]
        return old, passing
