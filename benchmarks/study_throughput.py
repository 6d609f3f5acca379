"""Wall time and throughput of a Monte Carlo study on this machine.

Runs ``scenarios/studies/benchmark_20.yaml`` (200 fields of 20 radars, five methods:
refined, roadmap, straight, minimax, grid) on a process pool with every core, then
writes its report. With ``--figures DIR`` the report (markdown and PNGs) goes to DIR
(the README shows ``docs/study``).

Usage: python benchmarks/study_throughput.py [--trials 200] [--workers N] [--figures docs/study]
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

from routeplan.analysis.study import load_study, read_results, run_study
from routeplan.analysis.study.report import write_report
from routeplan.analysis.study.runner import default_workers

ROOT = Path(__file__).resolve().parent.parent


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default=str(ROOT / "scenarios" / "studies" / "benchmark_20.yaml"))
    ap.add_argument("--trials", type=int, default=None)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--figures", default=None, help="write the report here (markdown + PNGs)")
    args = ap.parse_args()
    spec = load_study(args.study)
    workers = args.workers or default_workers()
    out = Path(tempfile.mkdtemp(prefix="study-"))
    try:
        t0 = time.perf_counter()
        info = run_study(spec, out / "run", workers=workers, trials=args.trials)
        wall = time.perf_counter() - t0
        df = read_results(out / "run")
        print(f"machine: {platform.machine()}, {os.cpu_count()} cores; study {spec.name}: "
              f"{info['trials']} trials x {len(spec.methods)} methods on {workers} worker processes")
        print(f"wall time {wall:.1f} s, {info['trials'] / wall:.3f} trials/s, "
              f"{len(df) / wall:.2f} rows/s")
        print(f"summed method time {df['time_s'].sum():.1f} s (parallel efficiency "
              f"{df['time_s'].sum() / (wall * workers):.0%})")
        print("status counts:", df.groupby(["method", "status"]).size().to_dict())
        rep = write_report(out / "run", args.figures or out / "report")
        print()
        print(Path(rep["report"]).read_text())
    finally:
        shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    main()
