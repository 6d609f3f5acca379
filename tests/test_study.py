"""Monte Carlo studies: study files, generators, runner backends, resume, report."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pd = pytest.importorskip("pandas")
pytest.importorskip("pyarrow")
pytest.importorskip("tqdm")

from routeplan import planner
from routeplan.cli import main
from routeplan.errors import ScenarioError
from routeplan.analysis.study import (
    COLUMNS,
    generate_scenario,
    load_study,
    loads_study,
    read_results,
    run_study,
    scenario_digest,
)
from routeplan.analysis.study.report import method_summary, pruning_pairs, write_report
from routeplan.analysis.study.spec import GeneratorSpec
from routeplan.analysis.study.storage import ResultsDir

from .conftest import coloured_pixels

ROOT = Path(__file__).resolve().parent.parent

SMALL = """\
version: 1
name: small
trials: 20
seed: 11
timeout: 60
batch_size: 2
methods:
  - {name: refined, label: prune, options: {k: 3}}
  - {name: refined, label: no_prune, options: {k: 3, prune: false}}
  - {name: straight}
generator:
  threats: {min: 3, max: 6}
  power: {distribution: uniform, low: 0.5, high: 2.0}
  passive_fraction: 0.2
"""


def _table(path):
    return read_results(path).drop(columns="time_s")


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    path = tmp_path_factory.mktemp("study") / "small.yaml"
    path.write_text(SMALL)
    return path


@pytest.fixture(scope="module")
def reference(small_study, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "run"
    run_study(load_study(small_study), out, backend="serial", progress=False)
    return out


# --- study files --------------------------------------------------------------------

def test_bundled_studies_validate():
    names = sorted(p.stem for p in (ROOT / "scenarios" / "studies").glob("*.yaml"))
    assert {"pruning", "minimax", "scaling"} <= set(names)
    for name in names:
        spec = load_study(ROOT / "scenarios" / "studies" / f"{name}.yaml")
        assert spec.trials >= 1 and spec.methods


def test_invalid_study_lists_every_error_with_positions(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("""\
version: 1
trials: 0
seed: 3
timeout: -1
methods:
  - {name: refined, options: {bogus: 1}}
  - {name: teleport}
  - {name: refined}
generator:
  threats: {min: 9, max: 2}
  passive_fraction: 1.5
  placement: {kind: spiral}
  colour: red
""")
    with pytest.raises(ScenarioError) as info:
        load_study(bad)
    text = [str(i) for i in info.value.issues]
    expect = {
        "trials": ":2:", "timeout": ":4:", "methods[0].options.bogus": ":6:", "methods[1].name": ":7:",
        "methods[2].name": ":8:", "generator.threats": ":10:", "generator.passive_fraction": ":11:",
        "generator.placement.kind": ":12:", "generator.colour": ":13:",
    }
    for field, line in expect.items():
        assert any(f"{line}" in t and f" {field}:" in t for t in text), (field, text)
    assert all(t.startswith(str(bad)) for t in text)


def test_cli_invalid_study_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("trials: 3\nseed: -1\nmethods: []\n")
    assert main(["study", "run", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "seed" in err and "methods" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_yaml_syntax_error_has_position():
    with pytest.raises(ScenarioError) as info:
        loads_study("trials: [1, 2\nseed: 3\n", "s.yaml")
    issue = info.value.issues[0]
    assert (issue.line, issue.column) == (2, 5)  # where the flow sequence is found unclosed
    assert str(info.value).startswith("s.yaml:2:5: invalid YAML: expected ',' or ']'")


# --- generators ---------------------------------------------------------------------

@pytest.mark.parametrize("gen", [
    {"threats": 15},
    {"threats": {"min": 5, "max": 30, "scale": "log"}, "placement": {"kind": "clustered", "clusters": 2}},
    {"threats": 14, "placement": {"kind": "corridor"}, "endpoints": {"placement": "edges"}},
    {"threats": 10, "endpoints": {"placement": "random"}, "no_fly": {"count": 2}, "passive_fraction": 0.5,
     "power": {"distribution": "lognormal"}, "length_price": [0.5, 2.0]},
])
def test_generator_is_seeded_and_keeps_its_rules(gen):
    g = GeneratorSpec.model_validate(gen)
    for trial in range(6):
        a, b = generate_scenario(g, 5, trial), generate_scenario(g, 5, trial)
        assert scenario_digest(a) == scenario_digest(b)
        sites = a.threat_arrays()[0]
        side = g.field_side(len(a.threats))
        assert np.all((sites >= 0) & (sites <= side))
        clear = g.endpoints.clearance * side
        for p in (a.start, a.goal):
            assert np.hypot(*(sites - p).T).min() >= clear
        kinds = [t.kind for t in a.threats]
        assert kinds.count("passive") == round(g.passive_fraction * len(kinds))
        assert g.length_price.low <= a.length_price <= g.length_price.high
        if g.threats.choices is None:
            assert g.threats.min <= len(kinds) <= g.threats.max
    digests = {scenario_digest(generate_scenario(g, 5, t)) for t in range(6)}
    assert len(digests) == 6
    assert scenario_digest(generate_scenario(g, 6, 0)) != scenario_digest(generate_scenario(g, 5, 0))


def test_corridor_rows_converge():
    g = GeneratorSpec.model_validate({"threats": 20, "placement": {"kind": "corridor", "jitter": 0.0},
                                      "endpoints": {"placement": "edges"}})
    s = generate_scenario(g, 1, 0)
    sites, side = s.threat_arrays()[0], g.field_side(20)
    top = sites[sites[:, 1] > side / 2]
    gap = 2 * (top[:, 1] - side / 2) / side
    x = np.linspace(0.05, 0.95, 10)  # ten sites per row; the gap narrows from 0.6 to 0.1 sides
    np.testing.assert_allclose(gap, 0.6 + (0.1 - 0.6) * x, atol=1e-12)
    assert np.all(np.diff(gap) < 0)


# --- runner ---------------------------------------------------------------------------

def test_reference_table_is_tidy(reference):
    df = read_results(reference)
    assert list(df.columns) == list(COLUMNS)
    assert len(df) == 60 and df["trial"].nunique() == 20
    assert (df["status"] == "ok").all()
    assert list(df["method"][:3]) == ["prune", "no_prune", "straight"]
    raw = pd.read_parquet(Path(reference) / "results")  # what a user reads, in part order
    assert len(raw) == 60 and sorted(raw.columns) == sorted(COLUMNS)


def test_the_results_directory_reads_as_one_table_with_its_report(reference, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(reference, run)
    write_report(run)  # into run/_report, which pyarrow skips like _manifest.json and .lock
    assert (run / "_manifest.json").exists() and (run / "_report" / "report.md").exists()
    whole = pd.read_parquet(run)  # the directory itself, as a user reads it
    assert len(whole) == len(read_results(run)) == 60 and sorted(whole.columns) == sorted(COLUMNS)


def test_a_directory_with_the_old_manifest_name_still_reads(reference, tmp_path):
    import shutil

    run = tmp_path / "old"
    shutil.copytree(reference, run)
    (run / "_manifest.json").rename(run / "manifest.json")
    pd.testing.assert_frame_equal(read_results(run), read_results(reference))


def test_rows_reprice_exactly(reference, small_study):
    from routeplan import plan

    spec = load_study(small_study)
    df = read_results(reference)
    for trial in (0, 7):
        scn = generate_scenario(spec.generator, spec.seed, trial)
        row = df[(df["trial"] == trial) & (df["method"] == "straight")].iloc[0]
        res = plan(scn, method="straight")
        assert row["objective"] == res.objective and row["scenario_digest"] == scenario_digest(scn)


def test_pool_one_and_two_workers_give_the_same_table(reference, small_study, tmp_path):
    spec = load_study(small_study)
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        run_study(spec, out, workers=workers, progress=False)
        pd.testing.assert_frame_equal(_table(out), _table(reference))


def test_dask_local_cluster_gives_the_same_table(reference, small_study, tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "dask"
    run_study(load_study(small_study), out, workers=2, backend="dask", trials=8, progress=False)
    pd.testing.assert_frame_equal(_table(out), _table(reference)[lambda d: d["trial"] < 8])


def test_existing_dask_scheduler_gives_the_same_table(reference, small_study, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None,
                                  silence_logs=40) as cluster:
        out = tmp_path / "sched"
        run_study(load_study(small_study), out, scheduler=cluster.scheduler_address, trials=4, progress=False)
    pd.testing.assert_frame_equal(_table(out), _table(reference)[lambda d: d["trial"] < 4])


def test_sigkill_midway_then_resume_gives_the_same_table(reference, small_study, tmp_path):
    out = tmp_path / "killed"
    parts = out / "results"
    cmd = [sys.executable, "-m", "routeplan.cli", "study", "run", str(small_study), "--out", str(out),
           "--workers", "1"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(list(parts.glob("part-*.parquet"))) < 2:
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    written = sorted(parts.glob("part-*.parquet"))
    assert 2 <= len(written) < 10, "the run must be killed midway"
    finished = ResultsDir(out).finished_trials()
    before = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in written}
    info = run_study(load_study(small_study), out, resume=True, workers=1, progress=False)
    # only the unfinished trials ran again; the finished parts were not rewritten
    assert info["skipped"] == len(finished) and info["ran"] == 20 - len(finished)
    assert {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in written} == before
    pd.testing.assert_frame_equal(_table(out), _table(reference))


def test_failures_are_rows(monkeypatch, tmp_path):
    def boom(scenario, options):
        raise RuntimeError("deliberate failure")

    def sleepy(scenario, options):
        time.sleep(5)

    monkeypatch.setitem(planner.METHODS, "boom", planner.Method("boom", boom))
    monkeypatch.setitem(planner.METHODS, "sleepy", planner.Method("sleepy", sleepy))
    spec = loads_study("trials: 3\nseed: 1\ntimeout: 0.2\nmethods: [{name: straight}, {name: boom}, "
                       "{name: sleepy}]\ngenerator: {threats: 4}\n")
    run_study(spec, tmp_path / "f", backend="serial", progress=False)
    df = read_results(tmp_path / "f")
    assert len(df) == 9
    st = df.groupby("method")["status"].unique().to_dict()
    assert list(st["straight"]) == ["ok"] and list(st["boom"]) == ["crashed"] and list(st["sleepy"]) == ["timeout"]
    assert df[df["method"] == "boom"]["message"].str.contains("deliberate failure").all()
    # the alarm cannot fire before the timeout, and it cut each 5 s sleep short (no wall-clock bound)
    assert (df[df["method"] == "sleepy"]["time_s"] >= 0.2).all() and (df[df["method"] == "sleepy"]["time_s"] < 5).all()
    assert df[df["method"] == "boom"]["objective"].isna().all()


def test_timeout_in_the_process_pool(tmp_path):
    spec = loads_study("trials: 2\nseed: 1\ntimeout: 0.001\nmethods: [{name: refined}, {name: straight}]\n"
                       "generator: {threats: 30}\n")
    run_study(spec, tmp_path / "t", workers=2, progress=False)
    df = read_results(tmp_path / "t")
    assert list(df[df["method"] == "refined"]["status"]) == ["timeout", "timeout"]


def test_generator_failure_is_an_invalid_row(tmp_path):
    spec = loads_study("trials: 2\nseed: 1\nmethods: [{name: straight}]\n"
                       "generator: {threats: 40, no_fly: {count: 60, radius: 0.3}}\n")
    run_study(spec, tmp_path / "g", backend="serial", progress=False)
    df = read_results(tmp_path / "g")
    assert list(df["status"]) == ["invalid", "invalid"]
    assert df["message"].str.contains("no-fly").all()
    rep = write_report(tmp_path / "g")  # a report of nothing but failures still reads
    assert "| straight | 0.0000 |" in Path(rep["report"]).read_text()


def test_resume_refuses_another_study(small_study, reference, tmp_path, capsys):
    other = tmp_path / "other.yaml"
    other.write_text(SMALL.replace("seed: 11", "seed: 12"))
    assert main(["study", "run", str(other), "--out", str(reference), "--resume"]) == 2
    assert "another study" in capsys.readouterr().err
    assert main(["study", "run", str(small_study), "--out", str(reference)]) == 2
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "x.txt").write_text("x")
    assert main(["study", "run", str(small_study), "--out", str(junk)]) == 2


def test_resume_extends_a_finished_study(small_study, tmp_path):
    out = tmp_path / "ext"
    spec = load_study(small_study)
    run_study(spec, out, backend="serial", trials=4, progress=False)
    info = run_study(spec, out, backend="serial", trials=6, resume=True, progress=False)
    assert info["ran"] == 2 and info["skipped"] == 4
    assert read_results(out)["trial"].nunique() == 6


# --- report ---------------------------------------------------------------------------

def test_method_summary_statistics():
    rows = []
    objective = {"a": [1.0, 2.0, 3.0, 1.0], "minimax": [2.0, 1.0, np.nan, 1.5], "c": [1.5, 4.0, 3.0, np.nan]}
    status = {"a": ["ok"] * 4, "minimax": ["ok", "ok", "no_route", "ok"], "c": ["ok", "ok", "ok", "timeout"]}
    for m in objective:
        for t in range(4):
            rows.append({"trial": t, "method": m, "status": status[m][t], "objective": objective[m][t],
                         "time_s": 0.1 * (t + 1), "n_threats": 10})
    s = method_summary(pd.DataFrame(rows), ["a", "minimax", "c"])
    # per-trial bests: 1, 1, 3, 1
    assert s.loc["a", "ratio_worst"] == 2.0 and s.loc["a", "ratio_median"] == 1.0
    assert s.loc["c", "ratio_worst"] == 4.0 and s.loc["c", "success_rate"] == 0.75
    assert s.loc["c", "timeout"] == 1 and s.loc["minimax", "no_route"] == 1
    assert s.loc["a", "wins_vs_minimax"] == 0.75 and s.loc["a", "losses_vs_minimax"] == 0.25
    assert s.loc["c", "wins_vs_minimax"] == 0.5 and s.loc["c", "losses_vs_minimax"] == 0.5
    assert s.loc["a", "best_rate"] == 0.75
    assert s.loc["a", "time_median_s"] == pytest.approx(0.25)


def test_report_writes_markdown_tables_and_figures(reference, tmp_path, capsys):
    rd = tmp_path / "rep"
    assert main(["study", "report", str(reference), "--out", str(rd)]) == 0
    md = (rd / "report.md").read_text()
    for fig in ("ratio_distribution.png", "ratio_vs_threats.png", "runtime_vs_threats.png",
                "pruning_prune_vs_no_prune.png"):
        assert coloured_pixels(rd / fig) > 300, fig  # data drawn in the methods' colours, not empty axes
        assert f"]({fig})" in md
    summary = pd.read_csv(rd / "summary.csv", index_col="method")
    df = read_results(reference)
    best = df.groupby("trial")["objective"].min()
    straight = df[df["method"] == "straight"].set_index("trial")["objective"] / best
    assert summary.loc["straight", "ratio_worst"] == pytest.approx(straight.max(), rel=1e-12)
    assert summary.loc["straight", "ratio_median"] == pytest.approx(straight.median(), rel=1e-12)
    assert "## Pruning: prune vs no_prune" in md


def test_pruning_pairs_from_manifest():
    manifest = {"config": {"methods": [
        {"name": "refined", "label": None, "options": {}},
        {"name": "refined", "label": "np", "options": {"prune": False}},
        {"name": "refined", "label": "np_k3", "options": {"prune": False, "k": 3}},
    ]}}
    assert pruning_pairs(manifest) == [("refined", "np")]
    manifest["config"]["methods"].append({"name": "refined", "label": "strict", "options": {"prune_margin": 0.0}})
    assert pruning_pairs(manifest) == [("refined", "np"), ("strict", "np")]


def test_methods_can_turn_the_global_check_on(tmp_path):
    pytest.importorskip("skfmm", reason="the global check needs scikit-fmm (extra [fmm])")
    spec = loads_study("trials: 2\nseed: 3\nmethods: [{name: refined, label: checked, options: {verify: true}}, "
                       "{name: straight, options: {verify: true}}]\ngenerator: {threats: 5}\n")
    run_study(spec, tmp_path / "v", backend="serial", progress=False)
    df = read_results(tmp_path / "v")
    assert list(df["status"]) == ["ok"] * 4
    checked = df[df["method"] == "checked"]["objective"].to_numpy()
    # the check replaces the straight line by the (polished) fast-marching route
    straight = df[df["method"] == "straight"]["objective"].to_numpy()
    np.testing.assert_allclose(straight, checked, rtol=1e-4)
    assert df[df["method"] == "straight"]["message"].str.contains("global check").all()
    with pytest.raises(ScenarioError, match="verfy"):
        loads_study("trials: 1\nmethods: [{name: refined, options: {verfy: true}}]\ngenerator: {threats: 3}\n")


def test_trials_start_with_the_compiled_builds_loaded(monkeypatch):
    """Each process loads (or compiles) the kernels and the compiled stage before its
    first trial's clock and timeout start, once (a cold cache had run trials past the
    timeout)."""
    pytest.importorskip("numba")
    from routeplan.analysis.study import runner
    from routeplan.core import kernel_numba
    from routeplan.planning import newton_compiled

    calls = []
    warm, row = kernel_numba.warm_up, runner._method_row
    monkeypatch.setattr(runner, "_warmed", False)
    monkeypatch.setattr(kernel_numba, "warm_up", lambda: calls.append("warm") or warm())
    monkeypatch.setattr(runner, "_method_row", lambda *a: calls.append("method") or row(*a))
    spec = loads_study("trials: 2\nseed: 1\nmethods: [{name: straight}, {name: refined}]\n"
                       "generator: {threats: {min: 3, max: 5}}\n")
    rows = runner.run_trial(spec, 0) + runner.run_trial(spec, 1)
    assert calls == ["warm"] + ["method"] * 4  # once, before the first method's clock
    assert {r["status"] for r in rows} == {"ok"}
    assert kernel_numba._dense_serial.signatures and newton_compiled.stage.signatures
