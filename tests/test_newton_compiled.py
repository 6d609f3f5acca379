"""The compiled Newton stage (extra ``[fast]``) against the Python loop: the same result, bit for bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba", reason="the compiled Newton stage needs numba (extra [fast])")

from routeplan import Constraints, Scenario, Threat, plan  # noqa: E402
from routeplan.core.polyline import polyline_length, resample  # noqa: E402
from routeplan.planning import newton  # noqa: E402
from routeplan.planning.newton import NEWTON_LIMIT, NEWTON_SOFT, Objective, newton_stage  # noqa: E402
from routeplan.planning.newton_compiled import _pairwise  # noqa: E402


def _field(n, seed, law_mix=False, price=1.0):
    """A random field as ``benchmarks/plan_scaling.py`` draws them (density 0.3125)."""
    rng = np.random.default_rng(seed)
    side = np.sqrt(n / 0.3125)
    sites = rng.uniform(0.0, side, (n, 2))
    powers = rng.uniform(0.5, 2.0, n)
    kinds = rng.choice(["radar", "passive"], n) if law_mix else ["radar"] * n
    threats = [Threat(f"T{i}", p, w, kind=k) for i, (p, w, k) in enumerate(zip(sites, powers, kinds))]
    m = 0.1 * side
    return Scenario(threats, start=(-m, -m), goal=(side + m, side + m),
                    bounds=(-2 * m, -2 * m, side + 2 * m, side + 2 * m), constraints=Constraints(length_price=price))


def _both(monkeypatch, run):
    """``run()`` with the compiled stage, then with the Python loop."""
    monkeypatch.setattr(newton, "COMPILED_STAGE", True)
    fast = run()
    monkeypatch.setattr(newton, "COMPILED_STAGE", False)
    slow = run()
    return fast, slow


def _taken(monkeypatch):
    """Count the stages the compiled loop takes."""
    seen = {"compiled": 0}
    real = newton._compiled_stage

    def probe(obj, x):
        mod = real(obj, x)
        seen["compiled"] += mod is not None
        return mod

    monkeypatch.setattr(newton, "_compiled_stage", probe)
    return seen


@pytest.mark.parametrize("n,seed,law_mix", [(6, 0, False), (20, 1, True), (60, 2, False), (120, 3, True)])
def test_whole_plans_are_bit_for_bit_the_python_loops(monkeypatch, n, seed, law_mix):
    scn = _field(n, seed, law_mix)
    seen = _taken(monkeypatch)
    fast, slow = _both(monkeypatch, lambda: plan(scn))
    assert seen["compiled"] > 0  # the compiled loop ran some stages
    assert np.array_equal(fast.waypoints, slow.waypoints)
    assert fast.objective == slow.objective
    assert (fast.nit, fast.nfev, fast.message) == (slow.nit, slow.nfev, slow.message)


def _stage_case(scn, points, shake, seed):
    rng = np.random.default_rng(seed)
    line = np.linspace(scn.start, scn.goal, points)
    w = line + rng.normal(0.0, shake, line.shape)
    w[0], w[-1] = scn.start, scn.goal
    return w


@pytest.mark.parametrize("case", ["plain", "on_bounds", "linearised", "curvature", "no_soft_stop",
                                  "iteration_limit", "fresh_hessians", "no_price", "loose_soft_stop"])
def test_one_stage_is_bit_for_bit_the_python_loops(monkeypatch, case):
    """Stages that exercise each branch: waypoints held on the bounds, the faint threats
    linearised, the Hessians on the near threats only, the soft stop off, the iteration limit, a Hessian every step, λ = 0,
    a loose soft stop after 3 steps (the coarse stage's: the model's predicted gain decides)."""
    n = {"linearised": 80, "curvature": 200}.get(case, 15)
    scn = _field(n, 7, law_mix=True, price=0.0 if case == "no_price" else 1.0)
    w = _stage_case(scn, 25, 0.8, 11)
    if case == "on_bounds":  # a radar just above the bottom bound: the route is held on it
        scn = Scenario([Threat("R", (5.0, 0.4), 2.0), Threat("S", (2.0, 2.5), 1.0, kind="passive")],
                       start=(0.0, 0.0), goal=(10.0, 0.0), bounds=(-1.0, -0.5, 11.0, 3.0),
                       constraints=Constraints(length_price=0.2))
        w = _stage_case(scn, 25, 0.3, 11)
    kwargs = dict(maxiter=100, ftol=1e-8, soft_iters=6, soft_ftol=1e-5)
    if case == "no_soft_stop":
        kwargs.update(soft_iters=None)
    if case == "iteration_limit":
        kwargs.update(maxiter=3)
    if case == "fresh_hessians":
        kwargs.update(hessian_reuse=1)
    if case == "loose_soft_stop":
        kwargs.update(soft_iters=3, soft_ftol=1e-3)

    def run():
        obj = Objective(scn, w[0], w[-1], [], 0.0)
        if case == "linearised":
            obj.split_far_field(w, 0.05)
            assert obj.far is not None and obj.curvature is None
        if case == "curvature":  # the Hessians take fewer threats than the steps
            obj.split_far_field(w, 1e-3)
            assert obj.curvature is not None and len(obj.curvature) < len(obj.threats)
        res = newton_stage(obj, w, scn, **kwargs)
        return res, obj.nfev

    seen = _taken(monkeypatch)
    (fast, nf_fast), (slow, nf_slow) = _both(monkeypatch, run)
    assert seen["compiled"] == 1
    assert np.array_equal(fast.waypoints, slow.waypoints)
    assert (fast.objective, fast.nit, fast.message, nf_fast) == (slow.objective, slow.nit, slow.message, nf_slow)
    if case == "iteration_limit":
        assert fast.message == NEWTON_LIMIT and fast.nit == 3
    if case in ("plain", "loose_soft_stop"):
        assert fast.message == NEWTON_SOFT
    if case == "on_bounds":
        assert np.sum(fast.waypoints[1:-1, 1] == scn.bounds[1]) >= 3


def test_stages_it_does_not_take_run_in_python(monkeypatch):
    """An obstacle penalty keeps the Python loop; a stage whose kernel calls are threaded
    is taken, and threaded alike (the same numbers as the Python loop's threaded calls)."""
    from shapely.geometry import Point

    scn = _field(15, 3)
    seen = _taken(monkeypatch)
    w = _stage_case(scn, 25, 0.3, 1)
    blocked = Objective(scn, w[0], w[-1], [Point(scn.goal * 0.5).buffer(0.5)], 10.0)
    newton_stage(blocked, w, scn, maxiter=5, ftol=1e-8)
    assert seen["compiled"] == 0
    big = _field(300, 3)
    wb = resample(_stage_case(big, 9, 0.0, 1), 129)  # 128 segments x 300 threats: threaded calls

    def run():
        obj = Objective(big, wb[0], wb[-1], [], 0.0)
        return newton_stage(obj, wb, big, maxiter=4, ftol=1e-8), obj.nfev

    (fast, nf_fast), (slow, nf_slow) = _both(monkeypatch, run)
    assert seen["compiled"] == 1
    assert np.array_equal(fast.waypoints, slow.waypoints)
    assert (fast.objective, fast.nit, nf_fast) == (slow.objective, slow.nit, nf_slow)


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 127, 128, 129, 130, 255, 256, 1000, 1031, 5000])
def test_pairwise_sum_is_numpys(n):
    rng = np.random.default_rng(n)
    a = rng.normal(size=n) * 10.0 ** rng.uniform(-8, 8, n)
    assert _pairwise(a, 0, n) == a.sum()
    if n > 3:
        assert _pairwise(a, 3, n - 3) == a[3:].sum()


def test_cached_builds_are_dropped_when_a_file_they_depend_on_changes(tmp_path, monkeypatch):
    """numba keys a cache by the function's own file; ``refresh_stale_cache`` also by the
    files whose code or constants the builds hold (here a stand-in dependency)."""
    import importlib
    import sys

    from routeplan.core.kernel_numba import refresh_stale_cache

    (tmp_path / "stale_probe.py").write_text(
        "from numba import njit\n\n@njit(cache=True)\ndef twice(x):\n    return 2.0 * x\n")
    dep = tmp_path / "dep.py"
    dep.write_text("A = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = importlib.import_module("stale_probe")
    try:
        assert mod.twice(2.0) == 4.0  # compiled, and cached on disk
        index = mod.twice._cache._cache_file
        assert index._load_index()
        refresh_stale_cache(vars(mod), [str(dep)])  # no stamp yet: flushed, stamp written
        stamp = Path(mod.twice._cache.cache_path) / "stale_probe.depends"  # beside the cache (NUMBA_CACHE_DIR)
        assert stamp.exists() and not index._load_index()
        mod.twice.recompile()
        mod.twice(1.0)
        assert index._load_index()
        refresh_stale_cache(vars(mod), [str(dep)])  # unchanged: kept
        assert index._load_index()
        dep.write_text("A = 2\n")
        refresh_stale_cache(vars(mod), [str(dep)])  # changed: flushed
        assert not index._load_index()
    finally:
        sys.modules.pop("stale_probe", None)


@pytest.mark.parametrize("n, points, split, law_mix", [(6, 9, 0.0, False), (20, 33, 1e-3, True), (100, 129, 1e-3, False),
                                                      (100, 513, 0.0, True), (300, 257, 0.0, False),
                                                      (80, 25, 0.05, True)])
def test_the_stage_s_exposure_is_route_exposure_bit_for_bit(n, points, split, law_mix):
    """The exposure the compiled stage returns is what ``ThreatField.route_exposure``
    gives for its route, to the bit (threaded calls included: 512 × 100 pairs), so the
    refiner takes it instead of costing the route again; NaN where the stage linearised
    threats (its sum is not the route's exposure then)."""
    scn = _field(n, 11 + n, law_mix)
    w = resample(_stage_case(scn, 9, 0.5, n), points)
    obj = Objective(scn, w[0], w[-1], [], 0.0, scn.length_price)
    obj.split_far_field(w, split)
    res = newton_stage(obj, w, scn, maxiter=100, ftol=1e-8, soft_iters=6, soft_ftol=1e-5)
    assert (obj.far is not None) == (split == 0.05 or (n, points) == (100, 129))  # the cases' premises
    if obj.far is not None:
        assert np.isnan(res.exposure)
    else:
        assert res.exposure == scn.field.route_exposure(res.waypoints)
        assert res.objective == res.exposure + scn.length_price * polyline_length(res.waypoints)


def test_the_refiner_s_stage_costs_are_the_exact_costs(monkeypatch):
    """Every stage's (objective, exposure, length), taken from the compiled stage where it
    has them, equals what costing the route again gives, to the bit."""
    from routeplan.planning import refine

    checked = []
    real = refine._stage_costs

    def both(res, w, threats, price):
        out = real(res, w, threats, price)
        assert out == refine._exact(w, threats, price)
        checked.append(np.isfinite(res.exposure))
        return out

    monkeypatch.setattr(refine, "_stage_costs", both)
    plan(_field(100, 5))
    assert sum(checked) >= 5
