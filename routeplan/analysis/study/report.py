"""Study statistics and the report of ``routeplan study report``.

Per method: success rate, objective ratio to the best method of each trial (median,
mean, p95, worst), win rate against ``minimax``, time (median, p95). Figures: ratio
distributions, ratio and runtime against threat count (log-log, with fitted slopes)
and, for a pruning study, the time pruning saves against the optimum it loses.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .storage import REPORT, ResultsDir, read_results

__all__ = ["method_summary", "with_ratios", "pruning_pairs", "pruning_table", "pruning_summary", "runtime_slopes", "write_report"]

_TIE = 1e-9


def with_ratios(df):
    """The table with ``best_objective`` (per trial, over ok rows) and ``ratio`` columns."""
    ok = df[df["status"] == "ok"]
    best = ok.groupby("trial")["objective"].min()
    out = df.assign(best_objective=df["trial"].map(best))
    return out.assign(ratio=np.where(out["status"] == "ok", out["objective"] / out["best_objective"], np.nan))


def _q(values, q):
    return float(np.quantile(values, q)) if len(values) else float("nan")


def method_summary(df, methods=None):
    """One row per method (pandas.DataFrame).

    Columns: ``trials``, ``ok``, ``success_rate``, one count per failure status,
    ``ratio_median``, ``ratio_mean``, ``ratio_p95``, ``ratio_worst``, ``best_rate``
    (trials where the method is within 1e-9 of the best), ``wins_vs_minimax``,
    ``losses_vs_minimax`` (shares of trials; a method that fails loses, NaN without
    minimax), ``time_median_s``, ``time_p95_s`` (rows that ran).
    """
    import pandas as pd

    df = with_ratios(df)
    methods = list(methods) if methods is not None else list(dict.fromkeys(df["method"]))
    mm = df[df["method"] == "minimax"].set_index("trial")
    rows = []
    for m in methods:
        d = df[df["method"] == m]
        ok = d[d["status"] == "ok"]
        r = ok["ratio"].to_numpy(float)
        ran = d[d["status"] != "invalid"]["time_s"].to_numpy(float)
        row = {"method": m, "trials": len(d), "ok": len(ok),
               "success_rate": len(ok) / len(d) if len(d) else float("nan")}
        for s in ("no_route", "timeout", "crashed", "invalid"):
            row[s] = int((d["status"] == s).sum())
        row.update(ratio_median=_q(r, 0.5), ratio_mean=float(r.mean()) if len(r) else float("nan"),
                   ratio_p95=_q(r, 0.95), ratio_worst=float(r.max()) if len(r) else float("nan"),
                   best_rate=float((r <= 1 + _TIE).sum() / len(d)) if len(d) else float("nan"))
        if len(mm) and m != "minimax":
            mine = d.set_index("trial")
            both = mine.index.intersection(mm.index)
            a_ok = mine.loc[both, "status"] == "ok"
            b_ok = mm.loc[both, "status"] == "ok"
            a, b = mine.loc[both, "objective"], mm.loc[both, "objective"]
            win = a_ok & (~b_ok | (a < b * (1 - _TIE)))
            loss = b_ok & (~a_ok | (b < a * (1 - _TIE)))
            row.update(wins_vs_minimax=float(win.mean()), losses_vs_minimax=float(loss.mean()))
        else:
            row.update(wins_vs_minimax=float("nan"), losses_vs_minimax=float("nan"))
        row.update(time_median_s=_q(ran, 0.5), time_p95_s=_q(ran, 0.95))
        rows.append(row)
    return pd.DataFrame(rows).set_index("method")


def pruning_pairs(manifest):
    """``(pruned, unpruned)`` label pairs: ``refined`` methods that differ only by ``prune``."""
    methods = manifest["config"]["methods"]
    label = [m.get("label") or m["name"] for m in methods]
    pairs = []
    for i, a in enumerate(methods):
        for j, b in enumerate(methods):
            if a["name"] == b["name"] == "refined" and a["options"].get("prune", True) \
                    and b["options"].get("prune", True) is False:
                # the margin only matters when pruning: ignore it when pairing
                rest_a = {k: v for k, v in a["options"].items() if k not in ("prune", "prune_margin")}
                rest_b = {k: v for k, v in b["options"].items() if k not in ("prune", "prune_margin")}
                if rest_a == rest_b:
                    pairs.append((label[i], label[j]))
    return pairs


def pruning_table(df, pruned, unpruned):
    """Per trial: time saved by pruning (s) and optimum lost (relative objective excess)."""
    a = df[(df["method"] == pruned) & (df["status"] == "ok")].set_index("trial")
    b = df[(df["method"] == unpruned) & (df["status"] == "ok")].set_index("trial")
    both = a.index.intersection(b.index)
    import pandas as pd

    return pd.DataFrame({
        "n_threats": a.loc[both, "n_threats"],
        "time_saved_s": b.loc[both, "time_s"] - a.loc[both, "time_s"],
        "time_ratio": a.loc[both, "time_s"] / b.loc[both, "time_s"],
        "optimum_lost": a.loc[both, "objective"] / b.loc[both, "objective"] - 1.0,
        "pruned": a.loc[both, "pruned"],
    })


def pruning_summary(table):
    """Shares of trials where pruning lost more than 1e-6 / 1e-3, and the time it saved."""
    lost = table["optimum_lost"].to_numpy(float)
    return {
        "trials": len(table),
        "lost_gt_1e-6": float((lost > 1e-6).mean()) if len(lost) else float("nan"),
        "lost_gt_1e-3": float((lost > 1e-3).mean()) if len(lost) else float("nan"),
        "worst_lost": float(lost.max()) if len(lost) else float("nan"),
        "gained_gt_1e-6": float((lost < -1e-6).mean()) if len(lost) else float("nan"),
        "median_time_saved_s": _q(table["time_saved_s"].to_numpy(float), 0.5),
        "median_time_ratio": _q(table["time_ratio"].to_numpy(float), 0.5),
    }


def runtime_slopes(df):
    """Least-squares slope of log(time) against log(threat count), per method (ok rows;
    NaN when the count does not vary)."""
    out = {}
    for m, d in df[df["status"] == "ok"].groupby("method", sort=False):
        n, t = d["n_threats"].to_numpy(float), d["time_s"].to_numpy(float)
        keep = (n > 0) & (t > 0)
        if keep.sum() < 3 or np.ptp(np.log(n[keep])) < 1e-9:
            out[m] = float("nan")
            continue
        out[m] = float(np.polyfit(np.log(n[keep]), np.log(t[keep]), 1)[0])
    return out


def _fmt(v, digits=4):
    if isinstance(v, str):
        return v
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "–"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if abs(v) >= 1e5 or (v != 0 and abs(v) < 1e-3):
        return f"{v:.3g}"
    return f"{v:.{digits}f}"


def _markdown_table(frame, columns, names):
    head = "| method | " + " | ".join(names) + " |"
    sep = "|---|" + "---:|" * len(names)
    lines = [head, sep]
    for m in frame.index:
        lines.append(f"| {m} | " + " | ".join(_fmt(frame.at[m, c]) for c in columns) + " |")
    return "\n".join(lines)


def write_report(results_dir, out=None):
    """Write the report of a study: ``report.md``, ``summary.csv``, ``summary.json`` and
    the figures (PNG).

    Parameters
    ----------
    results_dir : str or os.PathLike
    out : str or os.PathLike or None
        Default: ``results_dir/_report`` (pyarrow skips it).

    Returns
    -------
    dict
        ``{"report", "figures", "summary"}`` (paths and the per-method summary as a dict).
    """
    rd = ResultsDir(results_dir)
    df = read_results(results_dir)
    manifest = rd.manifest()
    out = Path(out) if out is not None else rd.path / REPORT
    out.mkdir(parents=True, exist_ok=True)
    methods = [m for m in manifest["methods"] if m in set(df["method"])]
    summary = method_summary(df, methods)
    summary.to_csv(out / "summary.csv")
    slopes = runtime_slopes(df)
    prune = {f"{a} vs {b}": pruning_summary(pruning_table(df, a, b)) for a, b in pruning_pairs(manifest)}
    figs = _write_figures(df, manifest, methods, slopes, out)
    (out / "report.md").write_text(_report_text(df, manifest, methods, summary, slopes, prune, figs))
    data = {"summary": json.loads(summary.to_json(orient="index")), "runtime_slopes": slopes, "pruning": prune}
    (out / "summary.json").write_text(json.dumps(data, indent=2) + "\n")
    return {"report": str(out / "report.md"), "figures": [str(out / n) for n in figs], "summary": data}


def _write_figures(df, manifest, methods, slopes, out):
    """The report's figures written to ``out``; their file names."""
    from . import figures

    figs = {}
    ratios = with_ratios(df)
    figs["ratio_distribution.png"] = figures.ratio_distribution(ratios, methods)
    if df["n_threats"].nunique() > 1:
        figs["ratio_vs_threats.png"] = figures.ratio_vs_threats(ratios, methods)
    figs["runtime_vs_threats.png"] = figures.runtime_vs_threats(df, methods, slopes)
    for a, b in pruning_pairs(manifest):
        figs[f"pruning_{a}_vs_{b}.png"] = figures.pruning_tradeoff(pruning_table(df, a, b), a, b)
    for name, fig in figs.items():
        fig.savefig(out / name, dpi=120, bbox_inches="tight")
        figures.close(fig)
    return list(figs)


def _report_text(df, manifest, methods, summary, slopes, prune, figs):
    """The Markdown of ``report.md``."""
    n_trials = df["trial"].nunique() if len(df) else 0
    lines = [
        f"# Study `{manifest['study']}`",
        "",
        f"{n_trials} trials (of {manifest['trials']}), root seed {manifest['seed']}, methods "
        f"{', '.join(f'`{m}`' for m in methods)}; routeplan {manifest['routeplan_version']}, started "
        f"{manifest['started']}. Config hash `{manifest['config_hash'][:16]}`.",
        "",
        f"Threats per trial: {int(df['n_threats'].min()) if df['n_threats'].notna().any() else '–'} – "
        f"{int(df['n_threats'].max()) if df['n_threats'].notna().any() else '–'}. The ratio is a method's "
        "objective (exposure + λ·length) over the best objective any method reached on the same trial.",
        "",
        "## Success and objective ratio",
        "",
        _markdown_table(summary, ["success_rate", "no_route", "timeout", "crashed", "invalid", "ratio_median",
                                  "ratio_mean", "ratio_p95", "ratio_worst", "best_rate"],
                        ["success", "no route", "timeout", "crashed", "invalid", "ratio median", "ratio mean",
                         "ratio p95", "ratio worst", "best"]),
        "",
    ]
    if "minimax" in methods:
        lines += ["## Against minimax", "",
                  "Share of trials where the method's objective is lower than minimax's (a failed run loses).", "",
                  _markdown_table(summary.drop(index="minimax"), ["wins_vs_minimax", "losses_vs_minimax"],
                                  ["wins", "losses"]), ""]
    lines += ["## Time", "",
              _markdown_table(summary.assign(slope=[slopes.get(m, float("nan")) for m in summary.index]),
                              ["time_median_s", "time_p95_s", "slope"],
                              ["median s", "p95 s", "log-log slope vs threats"]), ""]
    for key, s in prune.items():
        lines += [f"## Pruning: {key}", "",
                  f"Trials with both: {s['trials']}. Pruning lost more than 1e-6 of the objective on "
                  f"{s['lost_gt_1e-6']:.1%} of them, more than 1e-3 on {s['lost_gt_1e-3']:.1%} (worst "
                  f"{_fmt(s['worst_lost'])}); it found a better route on {s['gained_gt_1e-6']:.1%}. Median time "
                  f"saved {_fmt(s['median_time_saved_s'])} s (time ratio {_fmt(s['median_time_ratio'])}).", ""]
    lines += ["## Figures", ""] + [f"![{name[:-4]}]({name})" for name in figs] + [""]
    return "\n".join(lines)
