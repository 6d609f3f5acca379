"""A study's results directory.

::

    DIR/_manifest.json           the study (config and its hash), root seed, routeplan
                                 version, start time, resumptions
    DIR/results/part-*.parquet   one file per finished batch of trials
    DIR/_report/                 ``routeplan study report DIR`` (Markdown, CSV, JSON, PNG)
    DIR/.lock                    held (flock) by the run writing the directory

``pandas.read_parquet("DIR")`` reads every part as one tidy table, one row per
(trial, method): pyarrow skips the names that start with ``_`` or ``.``.
:func:`read_results` does the same and sorts the rows. A directory written before
the manifest was renamed (``DIR/manifest.json``) is read as it is, and renamed on
``--resume``. A part is
written under a hidden temporary name and renamed, so a killed run leaves only whole
parts (pyarrow skips names that start with a dot).
"""

from __future__ import annotations

import json
import os
import platform
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path

from ...errors import ScenarioError, ScenarioIssue
from ...version import __version__

__all__ = ["COLUMNS", "STATUSES", "MANIFEST", "REPORT", "ResultsDir", "read_results"]

MANIFEST = "_manifest.json"
"""The manifest's name in a results directory (pyarrow skips it)."""
REPORT = "_report"
"""The default report directory in a results directory (pyarrow skips it)."""

STATUSES = ("ok", "no_route", "invalid", "timeout", "crashed")

#: column -> pyarrow type name; every part has exactly this schema
COLUMNS = {
    "trial": "int64", "method": "string", "planner": "string", "status": "string", "message": "string",
    "converged": "bool", "exposure": "float64", "length": "float64", "objective": "float64", "time_s": "float64",
    "n_threats": "int64", "n_radars": "int64", "n_passive": "int64", "n_no_fly": "int64", "side": "float64",
    "length_price": "float64", "start_goal_distance": "float64", "scenario_digest": "string",
    "candidates": "int64", "kept": "int64", "pruned": "int64", "n_waypoints": "int64", "nit": "int64",
    "nfev": "int64",
}


def _schema():
    import pyarrow as pa

    types = {"int64": pa.int64(), "string": pa.string(), "float64": pa.float64(), "bool": pa.bool_()}
    return pa.schema([(name, types[t]) for name, t in COLUMNS.items()])


def _now():
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class ResultsDir:
    """Manifest and part files of one study run.

    Parameters
    ----------
    path : str or os.PathLike
    """

    def __init__(self, path):
        self.path = Path(path)
        self.parts = self.path / "results"
        self.manifest_path = self.path / MANIFEST
        self.legacy_manifest_path = self.path / "manifest.json"

    @contextmanager
    def locked(self):
        """Hold the directory's lock (``DIR/.lock``) while a study run writes it.

        The lock is an exclusive ``flock`` on the lock file, which the kernel releases
        when its holder dies however it dies, so a lock left by a killed run is never
        stale; the file names the holder's pid and host for the message.

        Raises
        ------
        ScenarioError
            When another run holds it (exit 2 on the command line).
        """
        import fcntl

        self.path.mkdir(parents=True, exist_ok=True)
        lock_path = self.path / ".lock"
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.read(fd, 200).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise ScenarioError([ScenarioIssue("out", f"another study run ({holder}) is writing this directory; "
                                               "wait for it to finish or stop it", str(self.path))]) from None
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"pid {os.getpid()} on {platform.node()}, since {_now()}\n".encode())
            yield self
        finally:
            os.close(fd)  # releases the flock

    def manifest(self):
        """The manifest as a dict (``None`` when there is none)."""
        for path in (self.manifest_path, self.legacy_manifest_path):
            if path.exists():
                return json.loads(path.read_text())
        return None

    def open(self, spec, resume):
        """Create the directory, or check that a resumed one holds the same study.

        Raises
        ------
        ScenarioError
            When the directory holds other results (exit 2 on the command line).
        """
        old = self.manifest()
        where = str(self.path)
        if old is not None and not resume:
            raise ScenarioError([ScenarioIssue("out", "the directory already holds study results; "
                                               "pass --resume to continue them or choose another --out", where)])
        if old is None and self.path.exists() and any(p.name != ".lock" for p in self.path.iterdir()):
            raise ScenarioError([ScenarioIssue("out", "the directory is not empty and holds no study manifest",
                                               where)])
        if old is not None and old["config_hash"] != spec.config_hash():
            raise ScenarioError([ScenarioIssue(
                "out", f"the directory holds another study ({old['study']!r}, config hash "
                f"{old['config_hash'][:12]}…, this one {spec.config_hash()[:12]}…); only trials, batch_size "
                "and name may change on --resume", where)])
        if old is not None:
            self.part_files()  # a damaged part is reported before anything is written
        self.parts.mkdir(parents=True, exist_ok=True)
        for tmp in self.parts.glob(".*.tmp"):
            tmp.unlink()  # a part being written when the last run was killed
        if old is None:
            manifest = {
                "study": spec.name, "config": spec.config(), "config_hash": spec.config_hash(),
                "seed": spec.seed, "trials": spec.trials, "methods": spec.labels,
                "routeplan_version": __version__, "python": platform.python_version(),
                "started": _now(), "resumed": [],
            }
        else:
            manifest = dict(old, trials=max(old["trials"], spec.trials), config=spec.config(),
                            resumed=old.get("resumed", []) + [_now()])
        self._write_json(manifest)
        return manifest

    def _write_json(self, data):
        tmp = self.path / ".manifest.json.tmp"
        tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
        os.replace(tmp, self.manifest_path)
        self.legacy_manifest_path.unlink(missing_ok=True)

    def finished_trials(self):
        """Trials that have rows in a part file."""
        import pyarrow.parquet as pq

        done = set()
        for part in self.part_files():
            done.update(pq.read_table(part, columns=["trial"]).column("trial").to_pylist())
        return done

    def part_files(self):
        """The part files, each checked to be a readable Parquet file.

        Raises
        ------
        ScenarioError
            Naming a damaged part (truncated by a full disk, say), with the command that
            moves it aside so that ``--resume`` runs its trials again.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        parts = sorted(self.parts.glob("part-*.parquet"))
        for part in parts:
            try:
                pq.read_metadata(part)
            except (OSError, pa.ArrowException) as exc:
                raise ScenarioError([ScenarioIssue(
                    "results", f"{part.name} is damaged ({exc}); move it aside (mv '{part}' '{part}.damaged') "
                    "and --resume runs its trials again", str(self.path))]) from None
        return parts

    def write_part(self, rows):
        """Write one batch's rows atomically; returns the part's path."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        trials = sorted({r["trial"] for r in rows})
        name = f"part-{trials[0]:07d}-{trials[-1]:07d}.parquet"
        table = pa.Table.from_pylist([{c: r.get(c) for c in COLUMNS} for r in rows], schema=_schema())
        tmp = self.parts / f".{name}.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, self.parts / name)
        return self.parts / name


def read_results(path):
    """Every row of a study, sorted by trial and by the study's method order.

    Parameters
    ----------
    path : str or os.PathLike
        The results directory (``--out`` of ``routeplan study run``).

    Returns
    -------
    pandas.DataFrame
        One row per (trial, method) with the columns of :data:`COLUMNS`.
    """
    import pandas as pd

    rd = ResultsDir(path)
    manifest = rd.manifest()
    if manifest is None:
        raise ScenarioError([ScenarioIssue("", f"no study results here ({MANIFEST} is missing)", str(path))])
    parts = rd.part_files()
    if not parts:
        return pd.DataFrame({c: pd.Series(dtype="object") for c in COLUMNS})
    df = pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)
    dup = df.duplicated(["trial", "method"], keep=False)
    if dup.any():
        first = df[dup].iloc[0]
        raise ScenarioError([ScenarioIssue(
            "results", f"{int(dup.sum())} rows repeat a (trial, method) pair, e.g. trial {int(first['trial'])} of "
            f"{first['method']!r}: two runs wrote this directory at once; keep one part per trial",
            str(rd.path))])
    order = {m: i for i, m in enumerate(manifest["methods"])}
    df = df.assign(_o=df["method"].map(order)).sort_values(["trial", "_o"], kind="stable")
    return df.drop(columns="_o").reset_index(drop=True)
