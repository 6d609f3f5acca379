"""Mutation testing: plant one small bug at a time and count how many the tests catch.

Each mutant changes one operator or constant of one module (``+`` ↔ ``-``, ``*`` ↔ ``/``,
``**`` → ``*``, ``<`` ↔ ``<=``, ``>`` ↔ ``>=``, ``==`` ↔ ``!=``, ``and`` ↔ ``or``,
``in`` ↔ ``not in``, ``-x`` → ``x``, ``not x`` → ``x``, ``True`` ↔ ``False``, an integer
``n`` → ``n + 1``, a float ``f`` → ``2 f`` (``0.0`` → ``1.0``), ``+=`` ↔ ``-=``); docstrings,
messages and ``__all__`` are left alone. The mutated module is written into a private
copy of the project, and the module's tests run there (``pytest -x``, a timeout of a
few times their clean run); a mutant is *killed* when they fail or time out. The score
is killed / mutants, per module; the survivors are listed (file:line, what changed) to
be read: a survivor is a missing test, or an equivalent mutant (a change that cannot
alter any result).

Usage::

    python benchmarks/mutation.py routeplan/core/exposure.py [more modules] [--sample 200]
        [--jobs 2] [--tests tests/test_x.py ...] [--out benchmarks/mutation_survivors.txt]

Without ``--tests`` each module runs the tests named for it in ``TESTS`` below. The
survivors judged equivalent (no input can tell them from the original) are listed in
``benchmarks/mutation_equivalent.txt`` with the reason; ``score*`` is killed over the
mutants run less those. mutmut
3.3.1 was tried first: it runs the tests in its own copy of the sources but cannot see
them through this project's editable install and package-style tests directory; this
driver is the same idea with the copy and the test selection explicit.
"""

from __future__ import annotations

import argparse
import ast
import concurrent.futures as cf
import copy
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

_FAST_PLANNER = ["tests/test_planner_pipeline.py", "tests/test_planner_acceptance.py"]
# the study tests without the multi-process and cluster runs (those exercise the runner)
_FAST_STUDY = ["tests/test_study_generate.py", "tests/test_study_report.py", "tests/test_study_storage.py",
               "tests/test_study_spec.py",
               "tests/test_study.py", "-k", "not dask and not pool_one and not sigkill and not process_pool"]
TESTS = {
    "routeplan/core/exposure.py": ["tests/test_exposure.py", "tests/test_exposure_properties.py",
                                   "tests/test_seed_table_5_1.py"],
    "routeplan/core/series.py": ["tests/test_exposure.py", "tests/test_kernel_compiled.py"],
    "routeplan/core/kernel_numba.py": ["tests/test_kernel_compiled.py"],
    "routeplan/core/farfield.py": ["tests/test_farfield.py"],
    "routeplan/replan.py": ["tests/test_replan.py"],
    "routeplan/core/analytic/single_radar.py": ["tests/test_analytic_single_radar.py", "tests/test_seed_table_5_1.py"],
    "routeplan/core/analytic/passive.py": ["tests/test_analytic_passive.py"],
    "routeplan/core/analytic/two_radar.py": ["tests/test_two_radar.py"],
    "routeplan/core/geometry.py": ["tests/test_baselines.py", *_FAST_PLANNER],
    "routeplan/core/polyline.py": ["tests/test_exposure.py", *_FAST_PLANNER],
    "routeplan/model.py": ["tests/test_model_boundaries.py", "tests/test_scenarios.py", "tests/test_exposure.py",
                           "tests/test_rendezvous.py"],
    "routeplan/planning/topology.py": ["tests/test_topology.py", *_FAST_PLANNER],
    "routeplan/planning/roadmap.py": ["tests/test_roadmap.py", *_FAST_PLANNER],
    "routeplan/planning/search.py": _FAST_PLANNER,
    "routeplan/planning/refine.py": ["tests/test_refine.py", *_FAST_PLANNER, "tests/test_baselines.py"],
    "routeplan/planning/newton.py": [*_FAST_PLANNER, "tests/test_baselines.py"],
    "routeplan/planning/length_limit.py": [*_FAST_PLANNER, "tests/test_pareto.py"],
    "routeplan/analysis/study/storage.py": _FAST_STUDY,
    "routeplan/analysis/study/report.py": _FAST_STUDY,
    "routeplan/analysis/study/generate.py": _FAST_STUDY,
    "routeplan/analysis/study/spec.py": _FAST_STUDY,
    "routeplan/analysis/study/runner.py": ["tests/test_study.py"],
    "routeplan/core/field.py": ["tests/test_field.py", "tests/test_world_planning.py",
                                "tests/test_terrain.py::test_masked_segments_match_quadrature_over_their_visible_pieces",
                                "tests/test_terrain.py::test_masked_gradients_follow_the_shadow_edge",
                                "tests/test_terrain.py::test_a_masked_threat_of_unlimited_range_counts_wherever_it_sees"],
    "routeplan/core/arc_exposure.py": ["tests/test_field.py", "tests/test_flight.py"],
    "routeplan/core/geo.py": ["tests/test_geo.py"],
    "routeplan/detection.py": ["tests/test_detection.py"],
    "routeplan/core/terrain.py": ["tests/test_terrain.py"],
    "routeplan/io/geodoc.py": ["tests/test_geo.py"],
    "routeplan/io/worldcheck.py": ["tests/test_geo.py", "tests/test_terrain.py"],
    "routeplan/io/mission.py": ["tests/test_mission.py"],
    "routeplan/io/features.py": ["tests/test_mission.py"],
}
# the numpy kernel is what mutants of exposure.py change: keep numba out of its way
ENV = {"routeplan/core/exposure.py": {"ROUTEPLAN_KERNEL": "numpy"}}

_SWAP = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult, ast.Pow: ast.Mult,
         ast.FloorDiv: ast.Div, ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt,
         ast.Eq: ast.NotEq, ast.NotEq: ast.Eq, ast.Is: ast.IsNot, ast.IsNot: ast.Is, ast.In: ast.NotIn,
         ast.NotIn: ast.In, ast.And: ast.Or, ast.Or: ast.And}


def _docstring_nodes(tree):
    """Constant nodes that are docstrings, and everything inside ``__all__`` and f-strings."""
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                skip.add(id(body[0].value))
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            skip.update(id(n) for n in ast.walk(node.value))
        if isinstance(node, (ast.JoinedStr, ast.Raise)):  # messages: text, not behaviour
            skip.update(id(n) for n in ast.walk(node) if isinstance(n, ast.Constant))
    return skip


def mutation_sites(tree):
    """(path in the tree, description) of every mutation of ``tree``, in source order."""
    skip = _docstring_nodes(tree)
    sites = []
    for node in ast.walk(tree):
        line = getattr(node, "lineno", None)
        if isinstance(node, (ast.BinOp, ast.AugAssign)) and type(node.op) in _SWAP:
            sites.append((node, "op", f"{type(node.op).__name__} -> {_SWAP[type(node.op)].__name__}", line))
        elif isinstance(node, ast.BoolOp):
            sites.append((node, "op", f"{type(node.op).__name__} -> {_SWAP[type(node.op)].__name__}", line))
        elif isinstance(node, ast.Compare):
            for k, op in enumerate(node.ops):
                if type(op) in _SWAP:
                    sites.append((node, ("cmp", k), f"{type(op).__name__} -> {_SWAP[type(op)].__name__}", line))
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.Not)):
            sites.append((node, "drop", f"drop {type(node.op).__name__}", line))
        elif isinstance(node, ast.Constant) and id(node) not in skip:
            v = node.value
            if isinstance(v, bool):
                sites.append((node, "const", f"{v} -> {not v}", line))
            elif isinstance(v, int):
                sites.append((node, "const", f"{v} -> {v + 1}", line))
            elif isinstance(v, float):
                sites.append((node, "const", f"{v!r} -> {2 * v if v else 1.0!r}", line))
    return sites


def mutate(tree, site_number):
    """A copy of ``tree`` with mutation number ``site_number`` applied."""
    new = copy.deepcopy(tree)
    node, kind, _, _ = mutation_sites(new)[site_number]
    if kind == "op":
        node.op = _SWAP[type(node.op)]()
    elif isinstance(kind, tuple):
        node.ops[kind[1]] = _SWAP[type(node.ops[kind[1]])]()
    elif kind == "drop":
        return _replace(new, node, node.operand)
    elif kind == "const":
        v = node.value
        node.value = (not v) if isinstance(v, bool) else (v + 1 if isinstance(v, int) else (2 * v if v else 1.0))
    return new


def _replace(tree, old, new_node):
    for parent in ast.walk(tree):
        for field, value in ast.iter_fields(parent):
            if value is old:
                setattr(parent, field, new_node)
                return tree
            if isinstance(value, list) and any(v is old for v in value):
                setattr(parent, field, [new_node if v is old else v for v in value])
                return tree
    raise RuntimeError("node not found")


def _workspace():
    """A private copy of the project (sources, tests, scenarios, docs) to mutate in."""
    work = Path(tempfile.mkdtemp(prefix="routeplan-mutants-"))
    for name in ("routeplan", "tests", "scenarios", "docs", "README.md", "pyproject.toml"):
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, work / name, ignore=shutil.ignore_patterns("__pycache__", "*.png"))
        else:
            shutil.copy2(src, work / name)
    return work


def _run_tests(work, tests, timeout, env_extra):
    env = dict(os.environ, PYTHONPATH=str(work), PYTHONDONTWRITEBYTECODE="1", **env_extra)
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "--no-header",
           "-o", "addopts=", "-W", "error::RuntimeWarning", *tests]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - t0
    return ("survived" if proc.returncode == 0 else "killed"), time.perf_counter() - t0


_WORK = None


def _init_worker():
    global _WORK
    _WORK = _workspace()


def _job(module, source, number, tests, timeout, env_extra):
    target = _WORK / module
    tree = ast.parse(source)
    try:
        mutated = ast.unparse(mutate(tree, number))
    except Exception as exc:  # noqa: BLE001 - a mutation that cannot be written is skipped
        return number, "invalid", 0.0, str(exc)
    try:
        compile(mutated, module, "exec")
    except SyntaxError:
        return number, "invalid", 0.0, "syntax"
    target.write_text(mutated)
    try:
        status, elapsed = _run_tests(_WORK, tests, timeout, env_extra)
    finally:
        target.write_text(source)
    return number, status, elapsed, ""


def run_module(module, tests, sample, jobs, seed):
    source = (ROOT / module).read_text()
    tree = ast.parse(source)
    sites = mutation_sites(tree)
    env_extra = ENV.get(module, {})
    work = _workspace()
    (work / module).write_text(ast.unparse(tree))  # the unparsed module must pass as it is
    clean, clean_s = _run_tests(work, tests, 900, env_extra)
    shutil.rmtree(work, ignore_errors=True)
    if clean != "survived":
        raise SystemExit(f"{module}: the tests fail on the unmutated module ({clean}); fix that first")
    numbers = list(range(len(sites)))
    if sample and sample < len(numbers):
        numbers = sorted(random.Random(seed).sample(numbers, sample))
    timeout = max(20.0, 4.0 * clean_s)
    results = []
    with cf.ProcessPoolExecutor(jobs, initializer=_init_worker) as pool:
        futs = [pool.submit(_job, module, source, n, tests, timeout, env_extra) for n in numbers]
        for done, f in enumerate(cf.as_completed(futs), 1):
            results.append(f.result())
            n, status, elapsed, _ = results[-1]
            print(f"  [{done}/{len(futs)}] {module}:{sites[n][3]}: {sites[n][2]}: {status} ({elapsed:.0f} s)",
                  file=sys.stderr, flush=True)
    results.sort()
    counted = [r for r in results if r[1] != "invalid"]
    killed = sum(r[1] in ("killed", "timeout") for r in counted)
    survivors = [(sites[n][3], sites[n][2]) for n, status, _, _ in counted if status == "survived"]
    return {"module": module, "sites": len(sites), "run": len(counted), "killed": killed,
            "score": killed / len(counted) if counted else float("nan"), "clean_s": clean_s,
            "survivors": survivors}


def read_equivalent(path):
    """Survivors judged equivalent: ``{(module, stripped source line, mutation): why}``.

    One per line, ``module :: source line :: mutation :: why`` (``#`` starts a comment):
    keyed by the line's text, not its number, so the list survives edits elsewhere."""
    out = {}
    p = Path(path)
    if not p.exists():
        return out
    for raw in p.read_text().splitlines():
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        module, code, what, why = (part.strip() for part in raw.split(" :: ", 3))
        out[module, code, what] = why
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("modules", nargs="+")
    ap.add_argument("--tests", nargs="*", default=None)
    ap.add_argument("--sample", type=int, default=0, help="run this many mutants per module (0: all)")
    ap.add_argument("--jobs", type=int, default=max(1, len(os.sched_getaffinity(0))))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="write the survivors here")
    ap.add_argument("--equivalent", default=str(ROOT / "benchmarks" / "mutation_equivalent.txt"),
                    help="survivors judged equivalent (module :: source line :: mutation :: why)")
    args = ap.parse_args()
    equivalent = read_equivalent(args.equivalent)
    print(f"{'module':<42} {'mutants':>8} {'run':>5} {'killed':>7} {'score':>7} {'equiv.':>6} {'score*':>7} "
          f"{'tests s':>8}")
    lines = []
    for module in args.modules:
        tests = args.tests or TESTS.get(module)
        if not tests:
            raise SystemExit(f"{module}: name its tests with --tests")
        r = run_module(module, tests, args.sample, args.jobs, args.seed)
        source = (ROOT / module).read_text().splitlines()
        why = {(line, what): equivalent.get((module, source[line - 1].strip(), what)) for line, what in r["survivors"]}
        n_eq = sum(v is not None for v in why.values())
        rest = r["run"] - n_eq
        adjusted = r["killed"] / rest if rest else float("nan")
        print(f"{module:<42} {r['sites']:>8} {r['run']:>5} {r['killed']:>7} {r['score']:>7.1%} {n_eq:>6} "
              f"{adjusted:>7.1%} {r['clean_s']:>8.1f}", flush=True)
        found = []
        for line, what in sorted(r["survivors"]):
            note = f"   (equivalent: {why[line, what]})" if why[line, what] else ""
            found.append(f"{module}:{line}: {what}{note}")
        for line in found:
            print("    survived:", line, flush=True)
        lines += found
        if args.out:
            Path(args.out).write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
