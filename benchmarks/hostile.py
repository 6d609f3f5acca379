"""A hostile pass, as a new user would make it: bad files, bad options, API misuse.

Every input is run through the command line in-process (``routeplan.cli.main``) or the
Python API. Handled cleanly means: exit 0, 2 or 3 with no "internal error" and no
traceback on stderr (and strict JSON on stdout where JSON was asked for); from the API,
a result with finite numbers, a ``RouteplanError`` or a ``TypeError`` naming the
argument. Prints the counts per family and lists whatever was not handled.

Usage: python benchmarks/hostile.py [--mutations 150] [--list]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import tempfile
import warnings
from pathlib import Path

import numpy as np

import routeplan
from routeplan.cli import main
from routeplan.errors import RouteplanError

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = sorted((ROOT / "scenarios").glob("*.yaml"))
RADAR = str(ROOT / "scenarios" / "single_radar_45.yaml")


def run_cli(argv):
    """(exit code, stdout, stderr) of one command line, in-process."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def clean_cli(argv):
    code, out, err = run_cli(argv)
    ok = code in (0, 2, 3) and "internal error" not in err and "Traceback" not in err
    if ok and code == 0 and "--json" in argv:
        try:
            json.loads(out, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
        except ValueError:
            ok = False
    return ok, f"exit {code}: {err.strip().splitlines()[-1] if err.strip() else ''}"


def mutate(text, rng, n):
    chars = list(text)
    for _ in range(n):
        i = int(rng.integers(len(chars) + 1))
        op = rng.integers(4)
        if op == 0 and chars:
            del chars[min(i, len(chars) - 1)]
        elif op == 1:
            chars.insert(i, str(rng.choice(list("[]{}:,-#&*!|>'\"\t\n 0123456789e.x"))))
        elif op == 2:
            chars.insert(i, str(rng.choice(["!!int ", "!!float ", "null", ".nan", "1e400", "-1", "1e80 ", "~"])))
        else:
            lines = "".join(chars).split("\n")
            j = int(rng.integers(len(lines)))
            lines.insert(j, lines[j])
            chars = list("\n".join(lines))
    return "".join(chars)


def file_cases(tmp, n_mutations):
    rng = np.random.default_rng(2026)
    cases = []
    for k in range(n_mutations):
        src = SCENARIOS[k % len(SCENARIOS)]
        p = tmp / f"mut{k}.yaml"
        p.write_text(mutate(src.read_text(), rng, 1 + k % 5))
        cases.append(("mutated scenario", ["validate", str(p)]))
        if k % 3 == 0:
            cases.append(("mutated scenario, planned", ["plan", str(p), "--method", "straight", "--json"]))
    special = {
        "empty": "", "spaces": "   \n\n", "a list": "- 1\n- 2\n", "a scalar": "42\n",
        "deep": "threats: " + "[" * 500 + "]" * 500 + "\n",
        "huge coords": "threats: [{id: R, position: [1e300, 0]}]\nstart: [1e300, 1]\ngoal: [-1e300, 0]\n",
        "tiny": "threats: [{id: R, position: [1e-200, 0]}]\nstart: [0, 1e-200]\ngoal: [2e-200, 0]\n",
        "nan": "threats: [{id: R, position: [.nan, 0]}]\nstart: [0, 1]\ngoal: [2, 0]\n",
        "power inf": "threats: [{id: R, position: [0, 0], power: .inf}]\nstart: [0, 1]\ngoal: [2, 0]\n",
        "power huge": "threats: [{id: R, position: [0, 0], power: 1e307}]\nstart: [1, 0]\ngoal: [0, 1]\n",
        "null start": "threats: []\nstart: null\ngoal: [1, 1]\n",
        "tagged int": "threats: [{id: R, position: [0, 0], power: !!int 2.5}]\nstart: [1, 0]\ngoal: [0, 1]\n",
        "binary": "threats: []\nstart: !!binary aGVsbG8=\ngoal: [0, 1]\n",
        "anchor loop": "a: &a [*a]\n",
        "python tag": "threats: !!python/object:os.system [ls]\n",
        "duplicate keys": "threats: []\nstart: [0, 0]\nstart: [1, 1]\ngoal: [2, 2]\n",
        "self-intersecting": "threats: []\nstart: [-1, 0]\ngoal: [3, 0]\n"
                             "no_fly: [{id: Z, polygon: [[0, 0], [1, 1], [1, 0], [0, 1]]}]\n",
        "walled goal": "threats: [{id: R, position: [0, 3]}]\nstart: [0, -2]\ngoal: [0, 2]\nbounds: [-1, -3, 1, 3]\n"
                       "no_fly: [{id: A, polygon: [[-1, -1], [0, -1], [0, 1], [-1, 1]]}, "
                       "{id: B, polygon: [[0, -1], [1, -1], [1, 1], [0, 1]]}]\n",
        "through a site": "threats: [{id: R, position: [0, 0.5]}]\nstart: [0, 0]\ngoal: [0, 1]\n",
        "start = goal": "threats: []\nstart: [1, 1]\ngoal: [1, 1]\n",
        "no threats": "threats: []\nstart: [0, 0]\ngoal: [1, 1]\n",
    }
    for name, text in special.items():
        p = tmp / f"{name.replace(' ', '_')}.yaml"
        p.write_text(text)
        cases.append((f"special file: {name}", ["validate", str(p)]))
        cases.append((f"special file: {name}, planned", ["plan", str(p), "--json"]))
    garbage = tmp / "garbage.yaml"
    garbage.write_bytes(bytes(range(256)) * 4)
    cases += [("special file: binary garbage", ["validate", str(garbage)]),
              ("special file: a directory", ["validate", str(tmp)]),
              ("special file: missing", ["validate", str(tmp / "nope.yaml")])]
    return cases


def option_cases(tmp):
    p = RADAR
    bad = [
        ["plan", p, "--method", "teleport"], ["plan", p, "--k", "0"], ["plan", p, "--k", "-3"], ["plan", p, "--k", "x"],
        ["plan", p, "--export", str(tmp / "r.kml")], ["plan", p, "--export", "/no/such/dir/r.geojson"],
        ["plan", p, "--plot", "/no/such/dir/r.png"], ["plan", p, "--plot", str(tmp)], ["plan", p, "--plot", str(tmp / "x")],
        ["plan", p, "--plot", str(tmp / "x.txt")], ["plan", p, "--export", str(tmp)],
        ["compare", p, "--methods", "refined,teleport"], ["compare", p, "--methods", ""],
        ["compare", p, "--methods", "straight", "--plot", "/no/such/c.png"],
        ["pareto", p, "--lengths", "abc"], ["pareto", p, "--lengths", "0.1"], ["pareto", p, "--lengths", "1.4,nan"],
        ["pareto", p, "--lengths", "1.4", "--exact", "--plot", "/no/such/p.png"],
        ["rendezvous", p], ["rendezvous", str(ROOT / "scenarios" / "rendezvous_two_ships.yaml"), "--points", "3"],
        ["rendezvous", str(ROOT / "scenarios" / "rendezvous_two_ships.yaml"), "--points", "100000000"],
        ["analytic", "single-radar", "--r0", "1e-300", "--rf", "1", "--theta-f", "30"],
        ["analytic", "single-radar", "--r0", "1e300", "--rf", "1", "--theta-f", "30"],
        ["analytic", "single-radar", "--r0", "nan", "--rf", "1", "--theta-f", "30"],
        ["analytic", "single-radar", "--r0", "1", "--rf", "1", "--theta-f", "-30"],
        ["analytic", "single-radar", "--r0", "1", "--rf", "1", "--theta-f", "30", "--points", "-5"],
        ["analytic", "passive", "--r0", "1", "--rf", "inf", "--theta-f", "30"],
        ["analytic", "passive", "--r0", "1", "--rf", "1", "--theta-f", "400"],
        ["study", "run", p, "--out", str(tmp / "s1")], ["study", "run", str(tmp / "nope.yaml"), "--out", str(tmp / "s2")],
        ["study", "run", str(ROOT / "scenarios" / "studies" / "minimax.yaml"), "--out", RADAR],
        ["study", "run", str(ROOT / "scenarios" / "studies" / "minimax.yaml"), "--out", str(tmp / "s3"),
         "--workers", "0"],
        ["study", "run", str(ROOT / "scenarios" / "studies" / "minimax.yaml"), "--out", str(tmp / "s4"),
         "--scheduler", "tcp://127.0.0.1:9"],
        ["study", "report", str(tmp)], ["study", "report", str(tmp / "nope")], ["validate"], ["nonsense"],
        ["plan"], ["plan", p, "--verify", "--method", "straight"],
    ]
    return [("command-line option", argv) for argv in bad]


def api_cases():
    scn = routeplan.load_scenario(RADAR)
    s, pw, lw = scn.threat_arrays()
    calls = {
        "plan(dict)": lambda: routeplan.plan({"a": 1}), "plan(None)": lambda: routeplan.plan(None),
        "plan(missing path)": lambda: routeplan.plan("nope.yaml"),
        "plan(method=1)": lambda: routeplan.plan(scn, method=1),
        "Threat power 0": lambda: routeplan.Scenario([routeplan.Threat("R", (0, 0), 0.0)], (1, 0), (0, 1)),
        "Threat power -1": lambda: routeplan.Scenario([routeplan.Threat("R", (0, 0), -1.0)], (1, 0), (0, 1)),
        "Threat power nan": lambda: routeplan.Scenario([routeplan.Threat("R", (0, 0), math.nan)], (1, 0), (0, 1)),
        "Threat position 3-d": lambda: routeplan.Scenario([routeplan.Threat("R", (0, 0, 0))], (1, 0), (0, 1)),
        "Threat kind": lambda: routeplan.Scenario([routeplan.Threat("R", (0, 0), kind="laser")], (1, 0), (0, 1)),
        "start = goal": lambda: routeplan.Scenario([], (1, 0), (1, 0)),
        "start nan": lambda: routeplan.Scenario([], (math.nan, 0), (1, 0)),
        "bounds reversed": lambda: routeplan.Scenario([], (0, 0), (1, 0), bounds=(2, 2, -2, -2)),
        "segment law 3": lambda: routeplan.segment_exposure([[0, 0]], [[1, 1]], s, pw, [3]),
        "segment shapes": lambda: routeplan.segment_exposure([[0, 0, 0]], [[1, 1]], s, pw, lw),
        "segment nan": lambda: routeplan.segment_exposure([[math.nan, 0]], [[1, 1]], s, pw, lw),
        "segment negative power": lambda: routeplan.segment_exposure([[0, 0]], [[1, 1]], s, [-1.0], lw),
        "route one point": lambda: routeplan.route_exposure([[0, 0]], scn),
        "route nan": lambda: routeplan.route_exposure([[0, 0], [math.nan, 1]], scn),
        "route through site": lambda: routeplan.route_exposure([[-1, 0], [1, 0]], scn),
        "single_radar r0=0": lambda: routeplan.core.analytic.single_radar(0, 1, 0.5),
        "single_radar theta str": lambda: routeplan.core.analytic.single_radar(1, 1, "x"),
        "single_radar 70 deg": lambda: routeplan.core.analytic.single_radar(1, 1, math.radians(70)),
        "passive theta 4 rad": lambda: routeplan.core.analytic.passive_sensor(1, 1, 4.0),
        "two_radar a=0": lambda: routeplan.core.analytic.two_radar.decision_ratio(0.0, 0.4),
    }
    for name, opts in {"finalists 0": {"finalists": 0}, "tol nan": {"tol": math.nan}, "tol 2": {"tol": 2.0},
                       "max_points 1": {"max_points": 1}, "prune 'no'": {"prune": "no"}, "k 2.5": {"k": 2.5},
                       "k True": {"k": True}, "algorithm": {"algorithm": "bfs"}, "coarse 0": {"coarse_points": 0},
                       "unknown": {"tolerance": 1e-3}}.items():
        calls[f"plan option {name}"] = lambda o=opts: routeplan.plan(scn, **o)
    for name, (m, opts) in {"grid res 1": ("grid", {"resolution": 1}), "grid conn 5": ("grid", {"connectivity": 5}),
                            "fmm grid 3": ("fmm", {"grid": 3}), "minimax step -1": ("minimax", {"step": -1.0}),
                            "minimax budget 0": ("minimax", {"length_budget": 0.0}),
                            "roadmap k": ("roadmap", {"k": 3})}.items():
        calls[f"plan {name}"] = lambda m=m, o=opts: routeplan.plan(scn, method=m, **o)
    return calls


def clean_api(call):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out = call()
    except (RouteplanError, TypeError) as exc:
        return True, f"{type(exc).__name__}: {exc}"
    except Exception as exc:  # noqa: BLE001 - anything else is a finding
        return False, f"{type(exc).__name__}: {exc}"
    vals = np.atleast_1d(np.asarray(getattr(out, "objective", out), dtype=object)).ravel()
    finite = all(isinstance(v, (int, float, np.floating)) and (math.isfinite(v) or v == math.inf) for v in vals
                 if isinstance(v, (int, float, np.floating)))
    return finite, "returned"


def main_():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mutations", type=int, default=150)
    ap.add_argument("--list", action="store_true", help="print every input's outcome")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        results = {}
        for family, argv in file_cases(tmp, args.mutations) + option_cases(tmp):
            key = family.split(":")[0]
            ok, why = clean_cli(argv)
            results.setdefault(key, []).append((ok, " ".join(argv[:3]), why))
        for name, call in api_cases().items():
            ok, why = clean_api(call)
            results.setdefault("Python API misuse", []).append((ok, name, why))
    total = sum(len(v) for v in results.values())
    clean = sum(ok for v in results.values() for ok, *_ in v)
    print(f"{'family':<34} {'tried':>6} {'clean':>6}")
    for key, rows in results.items():
        print(f"{key:<34} {len(rows):>6} {sum(r[0] for r in rows):>6}")
    print(f"{'total':<34} {total:>6} {clean:>6}")
    for key, rows in results.items():
        for ok, what, why in rows:
            if not ok or args.list:
                print(f"{'ok ' if ok else 'BAD'} {key}: {what}: {why[:160]}")


if __name__ == "__main__":
    main_()
