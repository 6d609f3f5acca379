"""Figures of a study report (matplotlib, imported inside the functions).

Each function returns a :class:`matplotlib.figure.Figure`; :func:`close` frees it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ratio_distribution", "ratio_vs_threats", "runtime_vs_threats", "pruning_tradeoff", "close"]


def _figure(**kw):
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    return Figure(**kw)


def close(fig):
    """Release a figure."""
    fig.clear()


def _empty(ax):
    ax.text(0.5, 0.5, "no successful runs to show", ha="center", va="center", transform=ax.transAxes)
    ax.set_axis_off()


def _colors(methods):
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return {m: cmap(i % 10) for i, m in enumerate(methods)}


def ratio_distribution(df, methods):
    """Empirical CDF of each method's objective ratio to the per-trial best (log x)."""
    fig = _figure(figsize=(7.0, 4.2))
    ax = fig.add_subplot()
    colors = _colors(methods)
    for m in methods:
        r = np.sort(df.loc[(df["method"] == m) & (df["status"] == "ok"), "ratio"].to_numpy(float))
        n = int((df["method"] == m).sum())
        if len(r) == 0:
            continue
        y = np.arange(1, len(r) + 1) / n  # failed runs keep the curve below 1
        ax.step(np.maximum(r - 1.0, 1e-9), y, where="post", color=colors[m], label=f"{m} ({len(r)}/{n} ok)")
    if not ax.lines:
        _empty(ax)
        return fig
    ax.set_xscale("log")
    ax.set_xlabel("objective ÷ best of the trial − 1  (1e-9 = the best)")
    ax.set_ylabel("share of trials")
    ax.set_ylim(0, 1.02)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("How far from the best route each method lands")
    return fig


def ratio_vs_threats(df, methods):
    """Objective ratio against threat count, with each method's median per count bin."""
    fig = _figure(figsize=(7.0, 4.2))
    ax = fig.add_subplot()
    colors = _colors(methods)
    ok = df[df["status"] == "ok"]
    n_all = ok["n_threats"].to_numpy(float)
    edges = np.unique(np.quantile(n_all, np.linspace(0, 1, 7))) if len(n_all) else np.array([])
    for m in methods:
        d = ok[ok["method"] == m]
        x, y = d["n_threats"].to_numpy(float), np.maximum(d["ratio"].to_numpy(float) - 1.0, 1e-9)
        ax.scatter(x, y, s=8, alpha=0.4, color=colors[m])
        if len(edges) > 1:
            idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
            mids = [np.median(x[idx == k]) for k in range(len(edges) - 1) if (idx == k).any()]
            meds = [np.median(y[idx == k]) for k in range(len(edges) - 1) if (idx == k).any()]
            ax.plot(mids, meds, "-o", ms=3, color=colors[m], label=f"{m} (median)")
    ax.set_yscale("log")
    ax.set_xlabel("threats")
    ax.set_ylabel("objective ÷ best − 1  (1e-9 = the best)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Objective ratio against threat count")
    return fig


def runtime_vs_threats(df, methods, slopes):
    """Run time against threat count, log-log, with the fitted power law per method; a
    box plot per method when every trial has the same count."""
    fig = _figure(figsize=(7.0, 4.2))
    ax = fig.add_subplot()
    colors = _colors(methods)
    ok = df[df["status"] == "ok"]
    if ok.empty:
        _empty(ax)
        return fig
    if ok["n_threats"].nunique() <= 1:
        data = [ok.loc[ok["method"] == m, "time_s"].to_numpy(float) for m in methods]
        keep = [i for i, d in enumerate(data) if len(d)]
        box = ax.boxplot([data[i] for i in keep], tick_labels=[methods[i] for i in keep], patch_artist=True)
        for patch, i in zip(box["boxes"], keep):
            patch.set_facecolor(colors[methods[i]])
            patch.set_alpha(0.6)
        ax.set_yscale("log")
        ax.set_ylabel("time per trial (s)")
        n = int(ok["n_threats"].iloc[0]) if len(ok) else 0
        ax.set_title(f"Run time per method ({n} threats per trial)")
        ax.grid(True, which="both", axis="y", alpha=0.3)
        return fig
    for m in methods:
        d = ok[ok["method"] == m]
        x, t = d["n_threats"].to_numpy(float), d["time_s"].to_numpy(float)
        keep = (x > 0) & (t > 0)
        if not keep.any():
            continue
        slope = slopes.get(m, float("nan"))
        label = f"{m}" + (f" (slope {slope:.2f})" if np.isfinite(slope) else "")
        ax.scatter(x[keep], t[keep], s=8, alpha=0.5, color=colors[m], label=label)
        if np.isfinite(slope):
            c = np.polyfit(np.log(x[keep]), np.log(t[keep]), 1)
            xs = np.geomspace(x[keep].min(), x[keep].max(), 20)
            ax.plot(xs, np.exp(np.polyval(c, np.log(xs))), color=colors[m], lw=1)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("threats")
    ax.set_ylabel("time per trial (s)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Run time against threat count")
    return fig


def pruning_tradeoff(table, pruned, unpruned):
    """Per trial: time pruning saves against the objective it loses (symlog y)."""
    fig = _figure(figsize=(7.0, 4.2))
    ax = fig.add_subplot()
    lost = table["optimum_lost"].to_numpy(float)
    counts = table["n_threats"].to_numpy(float)
    if np.unique(counts).size > 1:
        sc = ax.scatter(table["time_saved_s"], lost, c=counts, s=12, cmap="viridis")
        fig.colorbar(sc, ax=ax, label="threats")
    else:
        ax.scatter(table["time_saved_s"], lost, s=12, color="tab:blue")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.axvline(0.0, color="k", lw=0.6)
    ax.set_yscale("symlog", linthresh=1e-6)
    low = float(lost.min()) if len(lost) else 0.0
    ax.set_ylim(bottom=min(low * 2, -1e-7), top=max(float(lost.max()) * 2 if len(lost) else 0.0, 1e-3))
    ax.set_xlabel(f"time saved (s): t({unpruned}) − t({pruned})")
    ax.set_ylabel(f"objective lost\nobj({pruned}) ÷ obj({unpruned}) − 1")
    ax.grid(True, alpha=0.3)
    share = float((lost > 1e-6).mean()) if len(lost) else float("nan")
    ax.set_title(f"{pruned}: time saved against optimum lost ({share:.0%} of {len(lost)} trials lose > 1e-6)",
                 fontsize=10)
    return fig
