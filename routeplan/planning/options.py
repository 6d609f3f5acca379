"""The options of every planning method: one frozen dataclass each, validated once.

``plan(scenario, method, **options)`` builds the method's options with
:meth:`MethodOptions.from_mapping` (unknown names and values outside their domain are
an :class:`~routeplan.errors.InputError` naming the option); the CLI's flags, the
study spec's ``methods[i].options`` and the option tables of ``routeplan plan --help``
and ``docs/architecture.md`` all read these fields.

Examples
--------
>>> RefinedOptions(k=4).k
4
>>> RefinedOptions(k=0)
Traceback (most recent call last):
...
routeplan.errors.InputError: option k must be a positive integer, got 0
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields

import numpy as np

from ..errors import InputError

__all__ = ["MethodOptions", "RefinedOptions", "RoadmapOptions", "StraightOptions", "MinimaxOptions", "GridOptions",
           "FmmOptions", "OPTIONS", "option_table", "option_markdown"]


def _is_int(v):
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def _is_real(v):
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and math.isfinite(v)


def _is_bool(v):
    return isinstance(v, (bool, np.bool_))


def _int_range(lo, hi=None):
    if hi is None:
        return (lambda v: _is_int(v) and v >= lo), ("a positive integer" if lo == 1 else f"an integer >= {lo}")
    return (lambda v: _is_int(v) and lo <= v <= hi), f"an integer from {lo} to {hi}"


BOOL = (_is_bool, "True or False")
TOL = ((lambda v: _is_real(v) and 0 < v < 1), "a number in (0, 1)")
MARGIN = ((lambda v: _is_real(v) and v >= 0), "a finite number >= 0")
FAR_TOL = ((lambda v: _is_real(v) and 0 <= v < 1), "a number in [0, 1)")
FAR_HELP = ("certified bound on the far threats' part of every roadmap edge and refiner segment, relative to its "
            "weight (fields of >= 2000 threats; 0: exact everywhere)")
COARSE_FAR_HELP = ("the same bound for the Newton steps of the coarse stage only, whose routes seed the race (its "
                   "objectives, and every later stage, keep far_field_tol; a value below far_field_tol takes "
                   "far_field_tol, and far_field_tol = 0 is exact everywhere)")


def option(default, help, rule):
    """A field of a :class:`MethodOptions`: its default, one line of help, and its domain.

    ``rule`` is ``(check, description)``: ``check(value)`` is true inside the domain,
    which ``description`` names ("a positive integer").
    """
    return field(default=default, metadata={"help": help, "check": rule[0], "domain": rule[1]})


@dataclass(frozen=True)
class MethodOptions:
    """Base of the options of one method; the fields are checked when it is built."""

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not f.metadata["check"](value):
                raise InputError(f"option {f.name} must be {f.metadata['domain']}, got {value!r}")

    @classmethod
    def from_mapping(cls, method, mapping):
        """Options from a mapping of names to values; unknown names are an InputError."""
        known = [f.name for f in fields(cls)]
        unknown = sorted(set(mapping) - set(known))
        if unknown:
            raise InputError(f"unknown option(s) {', '.join(unknown)} for method {method!r}; "
                             f"it takes {', '.join(known) or 'no options'}")
        return cls(**mapping)

    @classmethod
    def check(cls, name, value):
        """InputError unless ``value`` is in the domain of option ``name``."""
        f = {f.name: f for f in fields(cls)}[name]
        if not f.metadata["check"](value):
            raise InputError(f"option {name} must be {f.metadata['domain']}, got {value!r}")

    @classmethod
    def describe(cls):
        """``(name, default, domain, help)`` of every option, in order."""
        return [(f.name, f.default if f.default is not MISSING else None, f.metadata["domain"], f.metadata["help"])
                for f in fields(cls)]

    def as_kwargs(self):
        """The options as keyword arguments."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class RefinedOptions(MethodOptions):
    """``refined``: roadmap → k topologies → pruning (Sec. 6.3) → direct method (Sec. 5.2)."""

    k: int = option(8, "distinct topologies taken from the roadmap", _int_range(1))
    prune: bool = option(True, "go-around / go-between pruning of topologies (Sec. 6.3)", BOOL)
    algorithm: str = option("astar", "roadmap search: 'astar' or 'dijkstra'",
                            ((lambda v: v in ("astar", "dijkstra")), "'astar' or 'dijkstra'"))
    tol: float = option(1e-5, "refiner tolerance (relative, Eq. 5.2)", TOL)
    max_points: int = option(513, "largest refiner resolution (waypoints)", _int_range(9, 65537))
    coarse_points: int = option(33, "resolution at which every kept candidate is first refined",
                                _int_range(5, 65537))
    finalists: int = option(3, "most candidates refined beyond the coarse resolution", _int_range(1))
    prune_margin: float = option(0.2, "candidates within this share of the best roadmap objective are never pruned",
                                 MARGIN)
    finalist_margin: float = option(0.03, "coarse candidates within this share of the best race to full resolution",
                                    MARGIN)
    far_field_tol: float = option(1e-6, FAR_HELP, FAR_TOL)
    coarse_far_field_tol: float = option(1e-4, COARSE_FAR_HELP, FAR_TOL)


@dataclass(frozen=True)
class RoadmapOptions(MethodOptions):
    """``roadmap``: the least-weight route of the Voronoi roadmap (exact edge costs)."""

    algorithm: str = option("astar", "roadmap search: 'astar' or 'dijkstra'",
                            ((lambda v: v in ("astar", "dijkstra")), "'astar' or 'dijkstra'"))
    far_field_tol: float = option(1e-6, FAR_HELP, FAR_TOL)


@dataclass(frozen=True)
class StraightOptions(MethodOptions):
    """``straight``: the segment, or the shortest path around the obstacles."""


@dataclass(frozen=True)
class MinimaxOptions(MethodOptions):
    """``minimax``: fly against the dominant threat, Δl at a time (Sec. 6.4)."""

    step: float | None = option(None, "Δl, the distance flown between decisions (default 1 % of |start − goal|)",
                                ((lambda v: v is None or (_is_real(v) and v > 0)), "None or a number > 0"))
    length_budget: float = option(1.1, "length limit of each single-threat plan, times the distance left",
                                  ((lambda v: _is_real(v) and v >= 1), "a finite number >= 1"))


@dataclass(frozen=True)
class GridOptions(MethodOptions):
    """``grid``: Dijkstra on a lattice with exact segment costs."""

    resolution: int = option(151, "lattice nodes along the longer side", _int_range(3, 4001))
    connectivity: int = option(16, "lattice moves per node: 8 or 16", ((lambda v: v in (8, 16)), "8 or 16"))


@dataclass(frozen=True)
class FmmOptions(MethodOptions):
    """``fmm``: fast marching on the exposure density, polished by the refiner (extra ``[fmm]``)."""

    grid: int = option(401, "fast-marching grid nodes along the longer side", _int_range(11, 4001))
    polish: bool = option(True, "polish the geodesic with the refiner", BOOL)
    tol: float = option(1e-5, "refiner tolerance of the polish", TOL)


OPTIONS = {"refined": RefinedOptions, "roadmap": RoadmapOptions, "straight": StraightOptions,
           "minimax": MinimaxOptions, "grid": GridOptions, "fmm": FmmOptions}
"""Each method's options class."""


def _domain_note(help_text, domain):
    """The domain, unless the help already names it."""
    return "" if domain.strip("'") in help_text or domain in help_text else f" [{domain}]"


def option_table(methods=None):
    """Plain text, one paragraph per method, of every option with its default and domain
    (the epilog of ``routeplan plan --help``)."""
    out = []
    for name, cls in OPTIONS.items():
        if methods is not None and name not in methods:
            continue
        rows = cls.describe()
        items = "; ".join(f"{n}={d!r} - {h}{_domain_note(h, dom)}" for n, d, dom, h in rows)
        out.append(f"{name}: {items or 'no options'}.")
    return "\n\n".join(out)


def option_markdown():
    """A Markdown table of every method's options (``docs/architecture.md`` holds it verbatim)."""
    lines = ["| method | option | default | domain | meaning |", "|---|---|---|---|---|"]
    for name, cls in OPTIONS.items():
        rows = cls.describe() or [("–", "–", "–", "no options")]
        for n, d, dom, h in rows:
            default = f"`{d!r}`" if n != "–" else "–"
            lines.append(f"| `{name}` | {'`' + n + '`' if n != '–' else '–'} | {default} | {dom} | {h} |")
    return "\n".join(lines)
