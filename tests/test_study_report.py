"""The study report's statistics on small hand-made tables: ratios to each trial's
best, ties, failures against minimax, quantiles, what counts as time, the pruning
table and summary, log-log runtime slopes, and the number formats of report.md."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from routeplan.analysis.study.report import (
    _fmt,
    method_summary,
    pruning_summary,
    pruning_table,
    runtime_slopes,
    with_ratios,
)


def _rows(table, n_threats=10, times=None):
    rows = []
    for m, entries in table.items():
        for t, (status, obj) in enumerate(entries):
            rows.append({"trial": t, "method": m, "status": status, "objective": obj,
                         "time_s": (times or {}).get(m, [0.1 * (t + 1)] * len(entries))[t],
                         "n_threats": n_threats, "pruned": 0})
    return pd.DataFrame(rows)


def test_ratios_are_to_the_best_ok_row_of_each_trial():
    df = _rows({"a": [("ok", 2.0), ("ok", 3.0)], "b": [("ok", 4.0), ("crashed", 1.0)]})
    r = with_ratios(df)
    assert r["best_objective"].tolist() == [2.0, 3.0, 2.0, 3.0]  # the crashed 1.0 is not a best
    assert r["ratio"].tolist()[:3] == [1.0, 1.0, 2.0] and math.isnan(r["ratio"].iloc[3])


def test_summary_quantiles_ties_and_times():
    df = _rows({"a": [("ok", 1.0), ("ok", 2.0 * (1 + 5e-10)), ("ok", 3.0), ("invalid", np.nan), ("ok", 5.0)],
                "b": [("ok", 1.5), ("ok", 2.0), ("ok", 1.5), ("invalid", np.nan), ("no_route", np.nan)]},
               times={"a": [1.0, 2.0, 3.0, 99.0, 4.0], "b": [1.0] * 5})
    s = method_summary(df)
    assert list(s.index) == ["a", "b"]  # in the table's order
    r = np.array([1.0, 1 + 5e-10, 2.0, 1.0])  # a's ratios (trial 4: b failed, a is the best)
    assert s.loc["a", "ratio_mean"] == pytest.approx(r.mean(), rel=1e-15)
    assert s.loc["a", "ratio_p95"] == pytest.approx(np.quantile(r, 0.95), rel=1e-15)
    assert s.loc["a", "ratio_median"] == pytest.approx(np.median(r), rel=1e-15)
    assert s.loc["a", "best_rate"] == pytest.approx(3 / 5)  # within 1e-9 of the best counts as best
    assert s.loc["a", "ok"] == 4 and s.loc["a", "invalid"] == 1 and s.loc["a", "success_rate"] == 0.8
    assert s.loc["a", "time_median_s"] == 2.5 and s.loc["a", "time_p95_s"] == pytest.approx(3.85)  # invalid excluded
    assert s.loc["b", "no_route"] == 1 and s.loc["b", "crashed"] == 0 and s.loc["b", "timeout"] == 0
    assert math.isnan(s.loc["a", "wins_vs_minimax"])  # no minimax in the study
    one = method_summary(df, ["b"])
    assert list(one.index) == ["b"]


def test_wins_and_losses_against_minimax_count_failures_and_ties():
    df = _rows({"minimax": [("ok", 2.0), ("ok", 2.0), ("timeout", np.nan), ("ok", 2.0)],
                "a": [("ok", 1.0), ("ok", 2.0 * (1 - 1e-12)), ("ok", 9.0), ("crashed", np.nan)]})
    s = method_summary(df)
    # trial 0 a wins; 1 a tie (within 1e-9): neither; 2 minimax failed: a wins; 3 a failed: a loses
    assert s.loc["a", "wins_vs_minimax"] == 0.5 and s.loc["a", "losses_vs_minimax"] == 0.25
    assert math.isnan(s.loc["minimax", "wins_vs_minimax"])


def test_pruning_table_and_summary():
    df = _rows({"p": [("ok", 1.0), ("ok", 2.003), ("ok", 3.0), ("crashed", np.nan)],
                "np": [("ok", 1.0), ("ok", 2.0), ("ok", 3.0 * (1 + 1e-5)), ("ok", 4.0)]},
               times={"p": [1.0, 1.0, 2.0, 1.0], "np": [3.0, 2.0, 2.0, 1.0]})
    t = pruning_table(df, "p", "np")
    assert t.index.tolist() == [0, 1, 2]  # trials where both ran
    assert t["time_saved_s"].tolist() == [2.0, 1.0, 0.0]
    assert t["time_ratio"].tolist() == pytest.approx([1 / 3, 0.5, 1.0])
    assert t["optimum_lost"].tolist() == pytest.approx([0.0, 0.0015, 1 / (1 + 1e-5) - 1], abs=1e-15)
    s = pruning_summary(t)
    assert s["trials"] == 3
    assert s["lost_gt_1e-6"] == pytest.approx(1 / 3) and s["lost_gt_1e-3"] == pytest.approx(1 / 3)
    assert s["worst_lost"] == pytest.approx(0.0015, rel=1e-12) and s["gained_gt_1e-6"] == pytest.approx(1 / 3)
    assert s["median_time_saved_s"] == 1.0 and s["median_time_ratio"] == 0.5
    empty = pruning_summary(pruning_table(df[df["trial"] > 5], "p", "np"))
    assert empty["trials"] == 0 and all(math.isnan(v) for k, v in empty.items() if k != "trials")


def test_runtime_slopes_fit_log_time_against_log_threats():
    n = np.array([10, 30, 100, 300, 1000])
    rows = [{"trial": i, "method": "sq", "status": "ok", "objective": 1.0, "time_s": 1e-3 * k**2, "n_threats": k}
            for i, k in enumerate(n)]
    rows += [{"trial": i, "method": "lin", "status": "ok", "objective": 1.0, "time_s": 0.5 * k, "n_threats": k}
             for i, k in enumerate(n)]
    rows += [{"trial": i, "method": "flat", "status": "ok", "objective": 1.0, "time_s": 1.0, "n_threats": 20}
             for i in range(5)]
    rows += [{"trial": i, "method": "few", "status": "ok" if i < 2 else "timeout", "objective": 1.0,
              "time_s": 1.0 + i, "n_threats": int(k)} for i, k in enumerate(n)]
    slopes = runtime_slopes(pd.DataFrame(rows))
    assert slopes["sq"] == pytest.approx(2.0, rel=1e-12) and slopes["lin"] == pytest.approx(1.0, rel=1e-12)
    assert math.isnan(slopes["flat"]) and math.isnan(slopes["few"])  # no spread; fewer than three ok rows
    assert list(slopes) == ["sq", "lin", "flat", "few"]


@pytest.mark.parametrize("value, text", [(1.23456, "1.2346"), (0.0, "0.0000"), (12345.0, "12345.0000"),
                                         (123456.0, "1.23e+05"), (0.00123, "0.0012"), (0.000999, "0.000999"),
                                         (-2e-4, "-0.0002"), (7, "7"), (np.int64(3), "3"), ("x", "x"),
                                         (None, "–"), (float("nan"), "–"), (float("inf"), "–")])
def test_report_number_format(value, text):
    assert _fmt(value) == text


def test_three_ok_rows_are_enough_for_a_slope():
    rows = [{"trial": i, "method": "m", "status": "ok", "objective": 1.0, "time_s": 0.01 * k, "n_threats": k}
            for i, k in enumerate((10, 100, 1000))]
    assert runtime_slopes(pd.DataFrame(rows))["m"] == pytest.approx(1.0, rel=1e-12)


def test_write_report_into_a_new_directory(tmp_path):
    pytest.importorskip("pyarrow", reason="studies need the extra [study]")
    from PIL import Image

    from routeplan.analysis.study.report import write_report
    from routeplan.analysis.study.spec import loads_study
    from routeplan.analysis.study.storage import ResultsDir

    spec = loads_study("name: mini\ntrials: 4\nseed: 3\nmethods: [{name: refined}, {name: refined, label: np, "
                       "options: {prune: false}}, {name: minimax}]\n", "mini.yaml")
    rd = ResultsDir(tmp_path / "res")
    rd.open(spec, resume=False)
    rows = []
    for t, n in enumerate((10, 20, 40, 80)):
        for m, obj, time_s in (("refined", 1.0, 0.1 * n), ("np", 1.0 + 1e-3 * t, 0.2 * n), ("minimax", 1.5, 0.05 * n)):
            rows.append({"trial": t, "method": m, "status": "ok", "objective": obj, "time_s": time_s, "n_threats": n,
                         "pruned": 1})
    rd.write_part(rows)
    out = tmp_path / "deep" / "report"  # its parent does not exist yet
    got = write_report(tmp_path / "res", out)
    md = (out / "report.md").read_text()
    for name in ("ratio_distribution", "ratio_vs_threats", "runtime_vs_threats", "pruning_refined_vs_np"):
        assert f"![{name}]({name}.png)" in md
        assert round(Image.open(out / f"{name}.png").info["dpi"][0]) == 120
    assert "## Against minimax" in md and "## Pruning: refined vs np" in md
    assert md.startswith("# Study `mini`\n\n4 trials (of 4), root seed 3, methods `refined`, `np`, `minimax`")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["summary"]["refined"]["wins_vs_minimax"] == 1.0
    assert summary["runtime_slopes"]["refined"] == pytest.approx(1.0, rel=1e-12)
    assert summary["pruning"]["refined vs np"]["median_time_ratio"] == pytest.approx(0.5)
    assert got["report"] == str(out / "report.md") and len(got["figures"]) == 4
    again = write_report(tmp_path / "res", out)  # a report is written again over the last one
    assert (out / "report.md").read_text() == md and again["summary"] == got["summary"]
    default = write_report(tmp_path / "res")
    assert default["report"] == str(tmp_path / "res" / "_report" / "report.md")
