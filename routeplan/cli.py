"""The ``routeplan`` command line: a thin layer over the public API.

Exit codes: 0 ok, 1 internal error, 2 invalid input (file, schema, geometry),
3 no feasible route / no optimum. Results go to stdout, diagnostics to stderr.
"""

from __future__ import annotations

import functools
import json
import math
import os
import sys
import traceback
import warnings
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from .errors import (
    InputError,
    NoOptimumError,
    NoRouteError,
    RouteplanError,
    ScenarioError,
)
from .model import RouteplanWarning
from .planning.options import OPTIONS, RefinedOptions, option_table
from .version import __version__

__all__ = ["app", "main", "EXIT_OK", "EXIT_INTERNAL", "EXIT_INVALID", "EXIT_NO_ROUTE"]

EXIT_OK, EXIT_INTERNAL, EXIT_INVALID, EXIT_NO_ROUTE = 0, 1, 2, 3

app = typer.Typer(
    help="Plan air-vehicle routes that minimise exposure to radars and passive sensors.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help text is plain: "[fmm]" is an extra's name, not markup
)
analytic_app = typer.Typer(help="Closed-form solutions of the seed (Hebert 2001).", no_args_is_help=True)
app.add_typer(analytic_app, name="analytic")
study_app = typer.Typer(help="Monte Carlo studies: seeded random threat fields x methods.", no_args_is_help=True)
app.add_typer(study_app, name="study")
flight_app = typer.Typer(help="Flyable paths with a turn radius (Chapter VII, Secs. 7.4-7.6).", no_args_is_help=True)
app.add_typer(flight_app, name="flight")
atr_app = typer.Typer(help="Look angles for target recognition (Chapter VII, Secs. 7.2-7.3).", no_args_is_help=True)
app.add_typer(atr_app, name="atr")


def _dumps(obj, **kwargs):
    """Strict JSON: numpy values as Python numbers, non-finite numbers as null."""
    from .io.export import jsonable

    return json.dumps(jsonable(obj), allow_nan=False, **kwargs)


def _check_file_output(path, option):
    """Refuse, before any work, an output file that cannot be written (InputError)."""
    if path is None:
        return None
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{option} {path}: is a directory; give a file name")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{option} {path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise InputError(f"{option} {path}: not writable")
    return path


def _check_dir_output(path, option):
    """Refuse an output directory that is a file or cannot be created (InputError)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{option} {path}: is a file, not a directory")
    parent = path
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise InputError(f"{option} {path}: cannot create it under {parent} (not a writable directory)")
    return path


def _figure_path(path):
    """The file a figure is written to: a name without extension gets .png."""
    path = Path(path)
    return path if path.suffix else path.with_suffix(".png")


def _err(msg):
    typer.echo(msg, err=True)


def _guard(func):
    """Map errors to exit codes: never a traceback for bad input."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except typer.Exit:
            raise
        except ScenarioError as exc:
            for issue in exc.issues:
                _err(f"error: {issue}" if not issue.file else str(issue))
            raise typer.Exit(EXIT_INVALID) from None
        except (NoRouteError, NoOptimumError) as exc:
            _err(f"no route: {exc}")
            raise typer.Exit(EXIT_NO_ROUTE) from None
        except (RouteplanError, ValueError) as exc:
            _err(f"error: {exc}")
            raise typer.Exit(EXIT_INVALID) from None
        except Exception as exc:  # pragma: no cover - exercised through a test hook
            _err(f"internal error: {type(exc).__name__}: {exc}")
            if os.environ.get("ROUTEPLAN_DEBUG"):
                traceback.print_exc()
            else:
                _err("(set ROUTEPLAN_DEBUG=1 for the traceback; please report it)")
            raise typer.Exit(EXIT_INTERNAL) from None

    return wrapper


def _version(value: bool):
    if value:
        typer.echo(f"routeplan {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True, help="Show the version.")] = False,
):
    """routeplan command line."""


@app.command()
@_guard
def validate(
    files: Annotated[list[Path], typer.Argument(help="Scenario YAML files.", show_default=False)],
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print errors only.")] = False,
):
    """Check scenario files; print every error as FILE:LINE:COL: field: message (exit 2)."""
    from .io.scenario import capture_warnings, load_any
    from .model import Rendezvous

    failed = False
    for path in files:
        try:
            scn, notes = capture_warnings(load_any, path)
        except ScenarioError as exc:
            failed = True
            for issue in exc.issues:
                _err(str(issue))
            continue
        except (RouteplanError, ValueError) as exc:  # every file is checked, whatever the last one did
            failed = True
            _err(f"{path}: error: {exc}")
            continue
        for note in notes:
            _err(f"{path}: warning: {note}")
        if not quiet:
            kinds = [t.kind for t in scn.threats]
            vehicles = f"{len(scn.vehicles)} vehicle(s), " if isinstance(scn, Rendezvous) else ""
            typer.echo(
                f"{path}: ok — {scn.name!r}: {vehicles}{kinds.count('radar')} radar(s), {kinds.count('passive')} "
                f"passive sensor(s), {len(scn.no_fly)} no-fly zone(s), bounds {list(scn.bounds)}"
            )
    if failed:
        raise typer.Exit(EXIT_INVALID)


def _option_help(cls, name):
    """Help of a method option, with its default, from its options dataclass."""
    for n, default, domain, text in cls.describe():
        if n == name:
            return f"{text[0].upper()}{text[1:]} ({domain}; default {default!r})."
    raise KeyError(name)


def _parse_options(pairs, method):
    """``NAME=VALUE`` strings → a dict of the method's options (values read as YAML scalars)."""
    from ruamel.yaml import YAML

    known = {n for n, *_ in OPTIONS[method].describe()}
    out = {}
    for pair in pairs or ():
        name, sep, text = pair.partition("=")
        name = name.strip()
        if not sep or not name:
            raise InputError(f"--option {pair!r}: write NAME=VALUE, e.g. --option tol=1e-6")
        if name not in known:
            raise InputError(f"--option {name}: unknown option for method {method!r}; it takes "
                             f"{', '.join(sorted(known)) or 'no options'}")
        try:
            value = YAML(typ="safe").load(text) if text.strip() else None
        except Exception:  # noqa: BLE001 - any YAML error: the value is not a scalar
            raise InputError(f"--option {pair!r}: the value is not a number, a boolean or a word") from None
        if isinstance(value, (dict, list)):
            raise InputError(f"--option {pair!r}: the value must be a single number, boolean or word")
        out[name] = value
    return out


_PLAN_EPILOG = "Method options (--option NAME=VALUE; --k and --prune are refined's):\n\n" + option_table()


def _print_plan(scn, res):
    """The plan in words: status, numbers, detection, geography, flight, verification."""
    typer.echo(f"{scn.name}: {res.method} route, {res.status.name.lower()} ({res.message})")
    typer.echo(f"  exposure  {res.exposure:.10g}")
    unit = f" {scn.units}" if scn.units else ""
    typer.echo(f"  length    {res.length:.10g}{unit}")
    if scn.length_price or scn.objective != "exposure":
        goal = "exposure" if scn.objective == "exposure" else "hazard"
        typer.echo(f"  objective {res.objective:.10g}  ({goal} + {scn.length_price:g} x length)")
    if res.detection_probability is not None:
        per = ", ".join(f"{k} {v:.4g}" for k, v in res.per_threat_detection_probability.items())
        typer.echo(f"  P(detect) {res.detection_probability:.6g}  ({per})")
    if res.geo is not None:
        (lat0, lon0, alt), (lat1, lon1, _) = res.geo["waypoints_geo"][0], res.geo["waypoints_geo"][-1]
        typer.echo(f"  geo       ({lat0:.6f}, {lon0:.6f}) -> ({lat1:.6f}, {lon1:.6f}) at {alt:g} m")
    typer.echo(f"  waypoints {len(res.waypoints)}, time {res.timings.get('total_s', 0.0):.3f} s")
    if res.flight is not None:
        typer.echo(f"  flight    turn radius {res.flight.radius:g}: {len(res.flight.legs)} legs "
                   f"({sum(leg.kind != 'S' for leg in res.flight.legs)} arcs), headings "
                   f"{math.degrees(res.flight.start.heading):.6g} deg -> "
                   f"{math.degrees(res.flight.end_pose().heading):.6g} deg")
    if res.verification is not None:
        v = res.verification
        if v.message:
            typer.echo(f"  not verified: {v.message}")
        else:
            typer.echo(f"  verified  by {v.method} on a {v.grid[0]} x {v.grid[1]} grid: objective "
                       f"{v.objective:.10g}, plan / check {v.ratio:.8f}{' (replaced)' if v.replaced else ''}")


@app.command(epilog=_PLAN_EPILOG)
@_guard
def plan(
    file: Annotated[Path, typer.Argument(help="Scenario YAML file.", show_default=False)],
    method: Annotated[str, typer.Option(
        help="Planner: refined (default), roadmap, or a baseline: straight, minimax, grid, fmm.")] = "refined",
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as one JSON object.")] = False,
    plot: Annotated[Path | None, typer.Option(help="Write a PNG of the plan.")] = None,
    export: Annotated[Path | None, typer.Option(
        help="Write the route by suffix: .geojson, .csv; for a geographic scenario also .plan "
             "(QGroundControl), .waypoints (QGC WPL 110), .kml, .gpx.")] = None,
    html_map: Annotated[Path | None, typer.Option("--html", help="Write an interactive map of the plan: one "
                                                                  "self-contained HTML file that works offline.")] = None,
    k: Annotated[int | None, typer.Option(help=_option_help(RefinedOptions, "k"), show_default=False)] = None,
    prune: Annotated[bool | None, typer.Option("--prune/--no-prune", help=_option_help(RefinedOptions, "prune"),
                                               show_default=False)] = None,
    option: Annotated[list[str] | None, typer.Option(
        "--option", "-o", help="A method option NAME=VALUE (repeatable); the list is below.",
        show_default=False)] = None,
    verify: Annotated[bool, typer.Option(
        "--verify", help="Check the plan globally with fast marching (extra [fmm]); a better route found replaces "
                         "it, with a warning.")] = False,
):
    """Plan the least-exposure route of a scenario."""
    from .io.export import EXPORT_SUFFIXES, to_json, write_export
    from .io.scenario import load_scenario
    from .planner import METHODS
    from .planner import plan as plan_route

    if method not in METHODS:
        raise ValueError(f"--method must be one of {sorted(METHODS)}, got {method!r}")
    if export is not None and export.suffix.lower() not in EXPORT_SUFFIXES:
        raise ValueError(f"--export {export}: use a {', '.join(EXPORT_SUFFIXES)} file name")
    _check_file_output(export, "--export")
    _check_file_output(html_map, "--html")
    plot = _check_file_output(None if plot is None else _figure_path(plot), "--plot")
    scn = load_scenario(file)
    options = _parse_options(option, method)
    options.update({name: v for name, v in (("k", k), ("prune", prune)) if v is not None})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RouteplanWarning)
        res = plan_route(scn, method=method, keep_details=plot is not None or html_map is not None, verify=verify,
                         **options)
    for w in caught:
        _err(f"warning: {w.message}")
    if as_json:
        typer.echo(to_json(res))
    else:
        _print_plan(scn, res)
    if export is not None:
        write_export(res, scn, export)
        _err(f"wrote {export}")
    if html_map is not None:
        from .htmlmap import write_html

        write_html(scn, res, html_map)
        _err(f"wrote {html_map}")
    if plot is not None:
        from .plotting import plot_plan

        _write_figure(plot, lambda ax: plot_plan(res, scn, ax=ax))


@app.command("import")
@_guard
def import_features(
    file: Annotated[Path, typer.Argument(help="A KML or GeoJSON file of threats (points) and no-fly zones "
                                              "(polygons).", show_default=False)],
    out: Annotated[Path, typer.Option(help="The scenario YAML to write.")] = Path("scenario.yaml"),
    start: Annotated[str | None, typer.Option(help="LAT,LON of the start (degrees).")] = None,
    goal: Annotated[str | None, typer.Option(help="LAT,LON of the goal (degrees).")] = None,
    units: Annotated[str, typer.Option(help="Length unit of the scenario: m, km or nmi.")] = "km",
):
    """Write a scenario (schema version 2) from the threats and zones of a KML or GeoJSON file."""
    from ruamel.yaml import YAML

    from .core.geo import unit_metres
    from .io.features import read_features

    unit_metres(units)
    _check_file_output(out, "--out")
    threats, zones = read_features(file, units)
    doc = {"version": 2, "name": file.stem, "units": units, "threats": threats, "no_fly": zones}
    for key, text in (("start", start), ("goal", goal)):
        if text is not None:
            lat, lon = _numbers(text, f"--{key}", 2)
            doc[key] = {"lat": lat, "lon": lon}
    yaml = YAML()
    yaml.default_flow_style = None
    with out.open("w", encoding="utf-8") as fh:
        yaml.dump(doc, fh)
    missing = [k for k in ("start", "goal") if k not in doc]
    _err(f"wrote {out}: {len(threats)} threat(s), {len(zones)} no-fly zone(s)"
         + (f"; add {' and '.join(missing)} before planning" if missing else ""))


def compare_rows(scenario, entries):
    """Table rows (dicts) of :func:`routeplan.compare` entries: one per method."""
    ok = [c.result for c in entries if c.ok]
    max_length = scenario.constraints.max_length

    def feasible(r):
        return max_length is None or r.length <= max_length * (1 + 1e-9)

    best = min((r.objective for r in ok if feasible(r)), default=math.nan)
    rows = []
    for c in entries:
        r = c.result
        if not c.ok:
            rows.append({"method": c.method, "status": "no_route", "message": str(c.error),
                         "exposure": None, "length": None, "objective": None, "time_s": None, "ratio": None})
            continue
        rows.append({"method": r.method, "status": r.status.name.lower() if feasible(r) else "too_long",
                     "message": r.message, "exposure": r.exposure, "length": r.length, "objective": r.objective,
                     "time_s": r.timings.get("total_s"), "ratio": r.objective / best if best > 0 else None})
    return rows


@app.command()
@_guard
def compare(
    file: Annotated[Path, typer.Argument(help="Scenario YAML file.", show_default=False)],
    methods: Annotated[str | None, typer.Option(
        help="Comma-separated methods (default: all; fmm when scikit-fmm is installed).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the table as JSON.")] = False,
    plot: Annotated[Path | None, typer.Option(help="Write a PNG with every method's route.")] = None,
    html_map: Annotated[Path | None, typer.Option("--html", help="Write an interactive map of every method's route "
                                                                  "(one self-contained HTML file).")] = None,
):
    """Plan a scenario with several methods and compare them side by side."""
    from .io.scenario import load_scenario
    from .planner import METHODS
    from .planner import compare as compare_methods

    chosen = None if methods is None else [m.strip() for m in methods.split(",") if m.strip()]
    if chosen is not None:
        bad = [m for m in chosen if m not in METHODS]
        if bad or not chosen:
            raise ValueError(f"--methods: unknown {', '.join(bad) or '(empty)'}; choose from {sorted(METHODS)}")
    _check_file_output(None if plot is None else _figure_path(plot), "--plot")
    _check_file_output(html_map, "--html")
    scn = load_scenario(file)
    entries = compare_methods(scn, chosen)
    rows = compare_rows(scn, entries)
    if as_json:
        typer.echo(_dumps({"scenario": scn.name, "methods": rows}, indent=1))
    else:
        typer.echo(f"{scn.name}" + (f" (objective = exposure + {scn.length_price:g} x length)"
                                    if scn.length_price else ""))
        typer.echo(f"{'method':<9} {'status':<16} {'exposure':>12} {'length':>10} {'objective':>12} "
                   f"{'time s':>8} {'obj/best':>9}")
        for row in rows:
            if row["objective"] is None:
                typer.echo(f"{row['method']:<9} {row['status']:<16} {row['message']}")
                continue
            typer.echo(f"{row['method']:<9} {row['status']:<16} {row['exposure']:>12.6g} {row['length']:>10.5g} "
                       f"{row['objective']:>12.6g} {row['time_s']:>8.3f} {row['ratio']:>9.5f}")
    if plot is not None:
        from .plotting import plot_compare

        found = [c.result for c in entries if c.ok]
        _write_figure(plot, lambda ax: plot_compare(found, scn, ax=ax))
    if html_map is not None and any(c.ok for c in entries):
        from .htmlmap import write_html

        write_html(scn, [(c.method, c.result) for c in entries if c.ok], html_map)
        _err(f"wrote {html_map}")
    if entries and not any(c.ok for c in entries):
        _err("no route: no method found one")
        raise typer.Exit(EXIT_NO_ROUTE)


@app.command()
@_guard
def pareto(
    file: Annotated[Path, typer.Argument(help="Scenario YAML file.", show_default=False)],
    lengths: Annotated[str, typer.Option(help="Comma-separated length limits, e.g. 1.0,1.1,1.2.")],
    exact: Annotated[bool, typer.Option(
        "--exact", help="Routes of exactly each length (past the optimum they loiter; Figs. 5.10-5.11).")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the front as JSON.")] = False,
    plot: Annotated[Path | None, typer.Option(help="Write a PNG of exposure against length.")] = None,
):
    """Least exposure for each length limit: the exposure-length trade-off (Sec. 5.3.2)."""
    from .io.scenario import load_scenario

    try:
        values = [float(v) for v in lengths.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"--lengths: expected comma-separated numbers, got {lengths!r}") from None
    _check_file_output(None if plot is None else _figure_path(plot), "--plot")
    scn = load_scenario(file)
    if exact:
        _pareto_exact(scn, values, as_json, plot)
        return
    from .analysis.pareto import exposure_vs_length

    front = exposure_vs_length(scn, values)
    if as_json:
        typer.echo(_dumps({"scenario": scn.name, "front": [
            {"max_length": p.max_length, "exposure": p.exposure, "length": p.length, "status": p.status.name.lower(),
             "waypoints": p.waypoints.tolist()} for p in front]}))
    else:
        typer.echo(f"{scn.name}: least exposure by length limit")
        typer.echo(f"{'max_length':>12} {'length':>12} {'exposure':>14}  status")
        for p in front:
            typer.echo(f"{p.max_length:>12.6g} {p.length:>12.8g} {p.exposure:>14.10g}  {p.status.name.lower()}")
    if plot is not None:
        from .plotting import plot_front

        _write_figure(plot, lambda ax: plot_front(front, scn, ax=ax), figsize=(6, 4))


def _pareto_exact(scn, values, as_json, plot):
    """``routeplan pareto --exact``: least exposure of routes of exactly each length."""
    from .analysis.pareto import exposure_at_length

    pts = exposure_at_length(scn, values)
    rows = [{"length": v, "status": "no_minimum"} if p is None else
            {"length": p.length, "exposure": p.exposure, "price": p.price, "status": "ok",
             "waypoints": p.waypoints.tolist()} for v, p in zip(values, pts)]
    if as_json:
        typer.echo(_dumps({"scenario": scn.name, "exact": True, "points": rows}))
    else:
        typer.echo(f"{scn.name}: least exposure of a route of exactly each length (price = -dJ/dL)")
        typer.echo(f"{'length':>12} {'exposure':>14} {'price':>12}")
        for r in rows:
            if r["status"] == "ok":
                typer.echo(f"{r['length']:>12.8g} {r['exposure']:>14.10g} {r['price']:>12.4g}")
            else:
                typer.echo(f"{r['length']:>12.8g}  no minimum of this length (Prop. 5.3.1, or it would leave "
                           "the bounds)")
    if plot is not None:
        from .plotting import plot_length_curve

        _write_figure(plot, lambda ax: plot_length_curve(pts, scn, ax=ax), figsize=(6, 4))


@app.command()
@_guard
def rendezvous(
    file: Annotated[Path, typer.Argument(help="Scenario YAML file with vehicles.", show_default=False)],
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as one JSON object.")] = False,
    plot: Annotated[Path | None, typer.Option(
        help="Write a PNG: exposure against common length (Fig. 6.3) and the routes (Fig. 6.4).")] = None,
    points: Annotated[int, typer.Option(help="Waypoints of each route.")] = 257,
):
    """Isochronous rendezvous (Sec. 6.2): one common length, least total exposure."""
    from .analysis.rendezvous import rendezvous as plan_rendezvous
    from .io.scenario import load_rendezvous

    if not 9 <= points <= 4097:
        raise ValueError(f"--points must be from 9 to 4097, got {points}")
    _check_file_output(None if plot is None else _figure_path(plot), "--plot")
    problem = load_rendezvous(file)
    res = plan_rendezvous(problem, points=points)
    if as_json:
        typer.echo(_dumps(res.to_dict()))
    else:
        typer.echo(f"{problem.name}: common length {res.common_length:.10g}, total exposure "
                   f"{res.total_exposure:.10g}" + (f", objective {res.total_objective:.10g}"
                                                 if problem.constraints.length_price else ""))
        typer.echo(f"{'vehicle':<10} {'alone: length':>14} {'exposure':>12} {'length range':>22} "
                   f"{'exposure':>12} {'price':>11}")
        for v in res.vehicles:
            hi = f"{v.length_range[1]:.6g}" if math.isfinite(v.length_range[1]) else "open"
            typer.echo(f"{v.id:<10} {v.optimal_length:>14.8g} {v.optimal_exposure:>12.8g} "
                       f"{'[' + f'{v.length_range[0]:.6g}, ' + hi + ']':>22} {v.exposure:>12.8g} {v.price:>11.4g}")
    if plot is not None:
        from .plotting import plot_rendezvous_costs, plot_rendezvous_routes

        _write_figures(plot, [lambda ax: plot_rendezvous_costs(res, ax=ax),
                              lambda ax: plot_rendezvous_routes(res, problem, ax=ax)])


def _write_figures(path, draws, size=(6.0, 5.0)):
    """Panels side by side, one per ``draw(ax)``, saved as a PNG (headless backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(draws), figsize=(size[0] * len(draws), size[1]))
    for ax, draw in zip(np.atleast_1d(axes), draws):
        draw(ax)
    fig.tight_layout()
    path = _figure_path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    _err(f"wrote {path}")


def _study_modules():
    try:
        import pandas  # noqa: F401
        import pyarrow  # noqa: F401
        import tqdm  # noqa: F401
    except ImportError as exc:
        raise RouteplanError(f"studies need the extra [study] ({exc.name} is missing): "
                             "pip install 'routeplan[study]'") from None
    from .analysis import study

    return study


@study_app.command("run")
@_guard
def study_run(
    file: Annotated[Path, typer.Argument(help="Study YAML file.", show_default=False)],
    out: Annotated[Path, typer.Option(help="Results directory (_manifest.json and results/*.parquet).")],
    workers: Annotated[int | None, typer.Option(help="Worker processes (default: every core).")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue DIR: skip finished trials.")] = False,
    scheduler: Annotated[str | None, typer.Option(
        help="Run on an existing Dask cluster, tcp://HOST:PORT (extra [dask]).")] = None,
    dask_local: Annotated[bool, typer.Option("--dask-local", help="Run on a local Dask cluster.")] = False,
    trials: Annotated[int | None, typer.Option(help="Run this many trials instead of the file's.")] = None,
):
    """Run a study; one Parquet part per finished batch, resumable."""
    study = _study_modules()
    if scheduler is not None and dask_local:
        raise ValueError("give --scheduler or --dask-local, not both")
    if workers is not None and workers < 1:
        raise ValueError(f"--workers must be at least 1, got {workers}")
    if trials is not None and trials < 1:
        raise ValueError(f"--trials must be at least 1, got {trials}")
    _check_dir_output(out, "--out")
    spec = study.load_study(file)
    backend = "dask" if (scheduler or dask_local) else "processes"
    info = study.run_study(spec, out, workers=workers, resume=resume, backend=backend, scheduler=scheduler,
                           trials=trials)
    df = study.read_results(out)
    counts = df["status"].value_counts().to_dict() if len(df) else {}
    rate = info["ran"] / info["elapsed_s"] if info["elapsed_s"] > 0 else float("nan")
    typer.echo(f"{spec.name}: ran {info['ran']} trial(s), skipped {info['skipped']} finished, "
               f"in {info['elapsed_s']:.1f} s ({rate:.2f} trials/s)")
    typer.echo(f"  {len(df)} rows in {Path(out) / 'results'}: "
               + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))


@study_app.command("report")
@_guard
def study_report(
    results: Annotated[Path, typer.Argument(help="Results directory of `routeplan study run`.",
                                            show_default=False)],
    out: Annotated[Path | None, typer.Option(help="Report directory (default: RESULTS/_report).")] = None,
):
    """Summaries and figures of a study: report.md, summary.csv/json, PNGs."""
    _study_modules()
    from .analysis.study.report import write_report

    if out is not None:
        _check_dir_output(out, "--out")
    rep = write_report(results, out)
    typer.echo(Path(rep["report"]).read_text())
    _err(f"wrote {rep['report']} and {len(rep['figures'])} figure(s)")


def _write_figure(path, draw, figsize=(8, 6.5)):
    """Draw with ``draw(ax)`` on a fresh figure and save it as a PNG (headless backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=figsize)
    draw(ax)
    fig.tight_layout()
    path = _figure_path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    _err(f"wrote {path}")


def has_fmm():
    from .planner import has_fmm as has

    return has()


def _solution_dict(sol, fields):
    out = {}
    for f in fields:
        v = getattr(sol, f)
        out[f] = v.tolist() if hasattr(v, "tolist") else v
    return out


@analytic_app.command("single-radar")
@_guard
def analytic_single_radar(
    r0: Annotated[float, typer.Option(help="Start range from the radar.")],
    rf: Annotated[float, typer.Option(help="Goal range from the radar.")],
    theta_f: Annotated[float, typer.Option(help="Angle between start and goal radials, degrees.")],
    points: Annotated[int, typer.Option(help="Also print this many path points (x, y).")] = 0,
):
    """Theorem 3.3.1: optimal cost, length, φ, maximum range (JSON on stdout)."""
    from .core.analytic import single_radar

    if not 0 <= points <= 1_000_000:
        raise ValueError(f"--points must be from 0 to 1000000, got {points}")
    sol = single_radar(r0, rf, math.radians(theta_f))
    out = _solution_dict(sol, ["r0", "rf", "theta_f", "phi", "cost", "length", "r_max", "go_around_cost",
                               "arrival_angle"])
    if points:
        out["points"] = sol.points(points).tolist()
    typer.echo(_dumps(out, indent=2))


@analytic_app.command("passive")
@_guard
def analytic_passive(
    r0: Annotated[float, typer.Option(help="Start range from the sensor.")],
    rf: Annotated[float, typer.Option(help="Goal range from the sensor.")],
    theta_f: Annotated[float, typer.Option(help="Angle between start and goal radials, degrees.")],
):
    """Theorem 4.2.1: the optimal circular arc past a passive sensor (JSON on stdout)."""
    from .core.analytic import passive_sensor

    sol = passive_sensor(r0, rf, math.radians(theta_f))
    typer.echo(_dumps(_solution_dict(sol, ["r0", "rf", "theta_f", "phi", "cost", "length", "r_max",
                                               "center", "circle_radius", "go_around_cost"]), indent=2))


def _numbers(text, option, count):
    """``count`` comma-separated finite numbers, or a ValueError naming ``option``."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != count or not all(math.isfinite(v) for v in values):
        names = "X,Y,HEADING_DEG" if count == 3 else "X,Y"
        raise ValueError(f"{option} must be {names} ({count} finite numbers), got {text!r}")
    return values


def _pose(text, option):
    from .flight import Pose

    x, y, heading = _numbers(text, option, 3)
    return Pose(x, y, math.radians(heading))


def _print_path(path, as_json, extra=None):
    out = {**(extra or {}), **path.to_dict()}
    if as_json:
        typer.echo(_dumps(out, indent=2))
        return
    typer.echo(f"{path.case or path.word}: length {path.length:.12g}, word {path.word}")
    for seg in out["segments"]:
        turn = f", turn {math.degrees(seg['sweep']):+.6g} deg" if "sweep" in seg else ""
        typer.echo(f"  {seg['kind']}  length {seg['length']:.10g}{turn}  -> ({seg['end'][0]:.6g}, {seg['end'][1]:.6g})")
    end = path.end_pose()
    typer.echo(f"  end ({end.x:.10g}, {end.y:.10g}), heading {math.degrees(end.heading) % 360:.8g} deg")


@flight_app.command("min-time")
@_guard
def flight_min_time(
    start: Annotated[str, typer.Option(help="Start pose X,Y,HEADING_DEG (heading counter-clockwise from +x).")],
    target: Annotated[str, typer.Option(help="Target X,Y.")],
    radius: Annotated[float, typer.Option(help="Minimum turn radius R (> 0).")],
    nu: Annotated[float | None, typer.Option(
        help="Target circle radius (sensor offset + footprint): enter it orthogonally (Sec. 7.5). "
             "Without it: reach the point, final heading free (Sec. 7.4).", show_default=False)] = None,
    method: Annotated[str, typer.Option(help="With --nu: auto, chapter (Thm 7.5.1) or exact.")] = "auto",
    as_json: Annotated[bool, typer.Option("--json", help="Print the path as JSON.")] = False,
    plot: Annotated[Path | None, typer.Option(help="Write a PNG of the path.")] = None,
):
    """Minimum-time path with a turn radius to a point or a target circle."""
    from .flight.min_time import min_time_to_point, min_time_to_target_circle

    pose, point = _pose(start, "--start"), _numbers(target, "--target", 2)
    plot = _check_file_output(None if plot is None else _figure_path(plot), "--plot")
    path = (min_time_to_point(pose, point, radius) if nu is None
            else min_time_to_target_circle(pose, point, radius, nu, method=method))
    _print_path(path, as_json, {"target": point, **({"nu": nu} if nu is not None else {})})
    if plot is not None:
        from .plotting import plot_flight

        _write_figure(plot, lambda ax: plot_flight(path, ax=ax, target=point, nu=nu))


@flight_app.command("dubins")
@_guard
def flight_dubins(
    start: Annotated[str, typer.Option(help="Start pose X,Y,HEADING_DEG.")],
    goal: Annotated[str, typer.Option(help="Goal pose X,Y,HEADING_DEG.")],
    radius: Annotated[float, typer.Option(help="Minimum turn radius R (> 0).")],
    show_all: Annotated[bool, typer.Option("--all", help="Print every word that connects the poses.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the path(s) as JSON.")] = False,
    plot: Annotated[Path | None, typer.Option(help="Write a PNG of the path(s).")] = None,
):
    """Shortest path between two poses with a turn radius (Dubins)."""
    from .flight import dubins_all, dubins_shortest

    a, b = _pose(start, "--start"), _pose(goal, "--goal")
    plot = _check_file_output(None if plot is None else _figure_path(plot), "--plot")
    paths = sorted(dubins_all(a, b, radius).values(), key=lambda p: p.length) if show_all \
        else [dubins_shortest(a, b, radius)]
    if as_json and show_all:
        typer.echo(_dumps([p.to_dict() for p in paths], indent=2))
    else:
        for p in paths:
            _print_path(p, as_json)
    if plot is not None:
        from .plotting import plot_flight

        _write_figure(plot, lambda ax: plot_flight(paths, ax=ax))


@atr_app.command("best-look")
@_guard
def atr_best_look(
    a: Annotated[float, typer.Option("--a", help="Side a of the rectangular target (along its axis).")],
    b: Annotated[float, typer.Option("--b", help="Side b of the target.")],
    model: Annotated[str, typer.Option(
        help="Second look: uniform (true ρ, orientation uniform) or printed (the seed's Eq. 7.8).")] = "uniform",
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
):
    """Best aspect angle for one look, best change of aspect for a second (Secs. 7.2-7.3)."""
    from .atr import best_aspect, best_second_look, feedback_two_look_average

    one, two = best_aspect(a, b), best_second_look(a, b, model=model)
    out = {"a": a, "b": b, "best_aspect_deg": math.degrees(one.theta), "best_probability": one.probability,
           "maximisers_deg": [math.degrees(t) for t in one.maximisers], "model": model,
           "second_look_delta_deg": math.degrees(two.delta), "two_look_average": two.probability,
           "feedback_two_look_average": feedback_two_look_average(b / a)}
    if as_json:
        typer.echo(_dumps(out, indent=2))
        return
    typer.echo(f"one look:  best aspect {out['best_aspect_deg']:.8g} deg, probability {one.probability:.10g} "
               f"(maximisers {', '.join(f'{t:.6g}' for t in out['maximisers_deg'])} deg)")
    typer.echo(f"two looks ({model}): change the aspect by {out['second_look_delta_deg']:.8g} deg, "
               f"average probability {two.probability:.10g}")
    typer.echo(f"two looks, first aspect known (Sec. 7.3.1): average {out['feedback_two_look_average']:.10g}")


def _one_line_warning(message, category, filename, lineno, line=None):
    """Warnings on the command line: one line, no source code."""
    return f"warning: {message}\n"


def main(argv=None):
    """Console-script entry point; returns the exit code."""
    warnings.formatwarning = _one_line_warning
    try:
        app(args=argv, prog_name="routeplan", standalone_mode=True)
    except SystemExit as exc:
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
