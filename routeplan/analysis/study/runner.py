"""Running a study: trials × methods on local processes or a Dask cluster.

Every (trial, method) becomes one row; a method that finds no route, runs out of time
or raises is a row with that status, never dropped. Trial ``i`` depends only on
``(seed, i)``, and the kernel runs on one thread inside trials, so a table is the same
whatever the backend, the worker count or the order (only ``time_s`` differs).

Timeouts interrupt a method with ``SIGALRM`` in the main thread of the process that runs
the trial. Dask runs tasks on worker threads, so there each batch runs in a child
Python process (``python -m routeplan.analysis.study.worker``) whose main thread does the same.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
import warnings
from contextlib import contextmanager

import numpy as np

from ...errors import (
    InputError,
    NoOptimumError,
    NoRouteError,
    RouteplanError,
    ScenarioError,
)
from ...model import RouteplanWarning
from ...planning.results import RefinedInfo
from .generate import GenerationError, generate_scenario, scenario_digest
from .spec import StudySpec
from .storage import ResultsDir

__all__ = ["run_study", "run_trial", "run_batch", "default_workers"]


class TrialTimeout(BaseException):
    """Raised inside a method that runs past the study's timeout (a BaseException, so
    library code that catches ``Exception`` cannot swallow it)."""


@contextmanager
def _alarm(seconds):
    def _ring(signum, frame):
        raise TrialTimeout

    old = signal.signal(signal.SIGALRM, _ring)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def default_workers():
    """Usable cores of this machine."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def _summary(scn):
    kinds = [t.kind for t in scn.threats]
    return {
        "n_threats": len(kinds), "n_radars": kinds.count("radar"), "n_passive": kinds.count("passive"),
        "n_no_fly": len(scn.no_fly), "length_price": float(scn.length_price),
        "start_goal_distance": float(np.hypot(*(scn.goal - scn.start))), "scenario_digest": scenario_digest(scn),
    }


def _method_row(scn, method, timeout):
    from ...planner import plan

    t0 = time.perf_counter()
    row = {"status": "ok", "message": ""}
    try:
        with _alarm(timeout), warnings.catch_warnings():
            # a replaced route says so in its row's message; no warning per trial
            warnings.simplefilter("ignore", RouteplanWarning)
            res = plan(scn, method=method.name, **method.options)
    except TrialTimeout:
        row.update(status="timeout", message=f"ran past the study's timeout of {timeout:g} s")
    except (NoRouteError, NoOptimumError) as exc:
        row.update(status="no_route", message=str(exc))
    except ScenarioError as exc:
        row.update(status="invalid", message=str(exc))
    except RouteplanError as exc:
        row.update(status="no_route", message=f"{type(exc).__name__}: {exc}")
    except Exception as exc:  # a bug or a bad option value: recorded, the study goes on
        row.update(status="crashed", message=f"{type(exc).__name__}: {exc}")
    else:
        refined = res.info if isinstance(res.info, RefinedInfo) else None
        row.update(
            converged=bool(res.success), message=res.message, exposure=float(res.exposure),
            length=float(res.length), objective=float(res.objective), n_waypoints=len(res.waypoints),
            nit=int(res.nit), nfev=int(res.nfev),
            candidates=len(refined.candidates) if refined else None,
            kept=refined.kept if refined else None, pruned=refined.pruned if refined else None,
        )
    row["time_s"] = time.perf_counter() - t0
    return row


_warmed = False


def warm_up():
    """Compile, or load from numba's cache, what trials run, before any trial's clock starts
    (once per process; nothing without the compiled kernels).

    Without it the first trial of each process took the builds: about a second from the
    cache, tens of seconds the first time on a machine, which ran trials past a 60 s
    timeout (measured: two of 60 trials of a two-worker study with a cold cache) and
    put the builds into the first trials' ``time_s``. The kernels' single-thread builds
    and a tiny refined plan (the compiled Newton stage, the topology's loop) are what
    every method uses; a study's own methods are not run here (they may be anything).
    """
    global _warmed
    if _warmed:
        return
    _warmed = True
    from ...core.exposure import compiled_kernel_available, one_thread

    if not compiled_kernel_available():
        return
    from ...core import kernel_numba
    from ...model import Scenario, Threat
    from ...planner import plan

    with warnings.catch_warnings(), one_thread():
        warnings.simplefilter("ignore")
        try:
            kernel_numba.warm_up()
            plan(Scenario([Threat("R", (1.0, 1.2))], start=(0.0, 0.0), goal=(3.0, 3.0)))
        except Exception:  # pragma: no cover - a build that fails fails in the trials too, as their rows
            pass


def run_trial(spec, trial):
    """The rows of one trial: one per method, in the study's order.

    Parameters
    ----------
    spec : StudySpec
    trial : int

    Returns
    -------
    list of dict
        Rows with the columns of :data:`routeplan.study.storage.COLUMNS`.
    """
    from ...core.exposure import set_num_threads

    set_num_threads(1)
    warm_up()
    base = {"trial": int(trial)}
    try:
        scn = generate_scenario(spec.generator, spec.seed, trial)
    except (GenerationError, ScenarioError) as exc:
        return [dict(base, method=m.key, planner=m.name, status="invalid", message=str(exc), time_s=0.0)
                for m in spec.methods]
    base.update(_summary(scn), side=float(spec.generator.field_side(len(scn.threats))))
    return [dict(base, method=m.key, planner=m.name, **_method_row(scn, m, spec.timeout)) for m in spec.methods]


def _run_inline(spec, trials, emit):
    for t in trials:
        for row in run_trial(spec, t):
            emit(row)


def run_batch(config, trials):
    """Rows of several trials; the task that every backend runs.

    Parameters
    ----------
    config : dict
        ``StudySpec.config()`` (plain data, cheap to send to workers).
    trials : sequence of int

    Returns
    -------
    list of dict
    """
    spec = StudySpec.model_validate(config)
    rows = []
    if threading.current_thread() is threading.main_thread():
        _run_inline(spec, trials, rows.append)
        return rows
    # A worker thread (Dask) cannot take SIGALRM: run the batch in a child process.
    budget = 60.0 + spec.timeout * len(spec.methods) * len(trials) * 1.5
    payload = json.dumps({"config": config, "trials": [int(t) for t in trials]})
    try:
        proc = subprocess.run([sys.executable, "-m", "routeplan.analysis.study.worker"], input=payload, text=True,
                              capture_output=True, timeout=budget, check=False)
        out, err, code = proc.stdout, proc.stderr, proc.returncode
    except subprocess.TimeoutExpired as exc:
        out, err, code = exc.stdout or "", "the batch ran past its time budget", -1
        out = out.decode() if isinstance(out, bytes) else out
    rows = [json.loads(line) for line in out.splitlines() if line.strip()]
    done = {(r["trial"], r["method"]) for r in rows}
    message = f"worker process exited with code {code}: {err.strip().splitlines()[-1] if err.strip() else ''}"
    for t in trials:
        for m in spec.methods:
            if (t, m.key) not in done:
                rows.append({"trial": int(t), "method": m.key, "planner": m.name, "status": "crashed",
                             "message": message, "time_s": 0.0})
    return rows


def _crashed_rows(spec, trials, exc):
    return [{"trial": int(t), "method": m.key, "planner": m.name, "status": "crashed",
             "message": f"batch failed: {type(exc).__name__}: {exc}", "time_s": 0.0}
            for t in trials for m in spec.methods]


def _init_worker(parent):
    os.environ["ROUTEPLAN_NUM_THREADS"] = "1"
    _exit_with_parent(parent)


def _exit_with_parent(parent, period=1.0):
    """Make this worker process end when the process that started it dies.

    A pool worker otherwise lives on when the study's main process is killed outright
    (SIGKILL, the OOM killer), waiting forever on its task queue. On Linux the kernel
    is asked to send SIGKILL at the parent's death (``prctl(PR_SET_PDEATHSIG)``); on
    every system a daemon thread also checks every ``period`` seconds whether the
    worker has been re-parented, and exits if so. ``parent`` is the pid of the process
    that started the pool, passed in: a worker whose parent died while it was still
    starting up sees another parent already.
    """
    if os.getppid() != parent:
        os._exit(1)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the thread below still watches
            pass
        if os.getppid() != parent:  # pragma: no cover - the parent died before prctl took effect
            os._exit(1)

    def watch():
        while True:
            time.sleep(period)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="routeplan-parent-watch", daemon=True).start()


SCHEDULER_TIMEOUT = 20.0
"""Seconds allowed to reach a Dask scheduler given by address (``--scheduler``)."""


@contextmanager
def _executor(backend, workers, scheduler):
    if backend == "processes":
        import multiprocessing as mp

        with cf.ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_init_worker,
                                    initargs=(os.getpid(),)) as ex:
            yield ex
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise RouteplanError("Dask backends need the extra: pip install 'routeplan[dask]'") from None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT:g}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"--scheduler {scheduler}: cannot reach the Dask scheduler ({type(exc).__name__}: "
                             f"{exc})") from None
        with client:
            yield client.get_executor(pure=False)
        return
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=40) as cluster, Client(cluster) as client:
        yield client.get_executor(pure=False)


def _batches(trials, size):
    return [trials[i:i + size] for i in range(0, len(trials), size)]


def run_study(spec, out, workers=None, resume=False, backend="processes", scheduler=None, trials=None,
              progress=None):
    """Run a study and store its rows under ``out``.

    Parameters
    ----------
    spec : StudySpec
    out : str or os.PathLike
        Results directory (see :mod:`routeplan.study.storage`).
    workers : int or None
        Processes (default: every usable core).
    resume : bool
        Continue a directory: finished trials are skipped.
    backend : {"processes", "serial", "dask"}
        ``serial`` runs in this process (debugging); ``dask`` runs on a local Dask
        cluster, or on ``scheduler`` (``tcp://HOST:PORT``) when given.
    scheduler : str or None
    trials : int or None
        Run this many trials instead of the file's ``trials``.
    progress : bool or None
        Progress bar on stderr; ``None``: only when stderr is a terminal.

    Returns
    -------
    dict
        ``{"trials", "ran", "skipped", "rows", "elapsed_s", "out"}``.
    """
    if trials is not None:
        if int(trials) != trials or trials < 1:
            raise ValueError(f"trials must be a positive integer, got {trials!r}")
        spec = spec.model_copy(update={"trials": int(trials)})
    if backend not in ("processes", "serial", "dask"):
        raise ValueError(f"unknown backend {backend!r}; choose processes, serial or dask")
    if scheduler is not None:
        backend = "dask"
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    rd = ResultsDir(out)
    with rd.locked():
        return _run_locked(spec, rd, workers, resume, backend, scheduler, progress)


def _run_locked(spec, rd, workers, resume, backend, scheduler, progress):
    """The body of :func:`run_study`, with the results directory locked."""
    rd.open(spec, resume)
    done = rd.finished_trials() if resume else set()
    pending = [t for t in range(spec.trials) if t not in done]
    size = spec.batch_size or max(1, min(20, math.ceil(len(pending) / (4 * workers)) if pending else 1))
    batches = _batches(pending, size)
    config = spec.config()
    from tqdm import tqdm

    t0 = time.perf_counter()
    n_rows = 0
    bar = tqdm(total=len(pending), unit="trial", file=sys.stderr, disable=None if progress is None else not progress,
               desc=spec.name)
    try:
        if backend == "serial":
            for b in batches:
                rows = run_batch(config, b)
                rd.write_part(rows)
                n_rows += len(rows)
                bar.update(len(b))
        else:
            if scheduler is None:  # workers on this machine: the builds cached once, before they load them
                warm_up()
            with _executor(backend, workers, scheduler) as ex:
                futures = {ex.submit(run_batch, config, b): b for b in batches}
                try:
                    for fut in cf.as_completed(futures):
                        b = futures[fut]
                        try:
                            rows = fut.result()
                        except Exception as exc:  # a worker died: its trials become rows, not gaps
                            rows = _crashed_rows(spec, b, exc)
                        rd.write_part(rows)
                        n_rows += len(rows)
                        bar.update(len(b))
                except BaseException:
                    for f in futures:
                        f.cancel()
                    raise
    finally:
        bar.close()
    return {"trials": spec.trials, "ran": len(pending), "skipped": len(done & set(range(spec.trials))),
            "rows": n_rows, "elapsed_s": time.perf_counter() - t0, "out": str(rd.path)}
