"""Exception hierarchy of routeplan.

Every error the library raises on purpose derives from :class:`RouteplanError`, so a
caller can catch the whole family at once. Errors about bad input are also
:class:`ValueError` and "no route" errors are also :class:`LookupError`, so generic
code that only knows the standard library still does the right thing.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "InputError",
    "RouteplanError",
    "ScenarioError",
    "ScenarioIssue",
    "NoRouteError",
    "NoOptimumError",
]


class RouteplanError(Exception):
    """Base class of every error raised on purpose by routeplan."""


class InputError(RouteplanError, ValueError):
    """An argument of the Python API or the command line is out of its domain.

    A ``ValueError`` too, so ``except ValueError`` keeps working.
    """


@dataclass(frozen=True)
class ScenarioIssue:
    """One problem found in a scenario.

    Attributes
    ----------
    field : str
        Dotted path of the offending field, e.g. ``threats[2].power``.
    message : str
        What is wrong, in plain words.
    file : str or None
        Source file, when the scenario came from a file.
    line, column : int or None
        1-based position of the offending node in the file.
    """

    field: str
    message: str
    file: str | None = None
    line: int | None = None
    column: int | None = None

    def __str__(self) -> str:
        where = ""
        if self.file is not None:
            where = f"{self.file}:"
            if self.line is not None:
                where += f"{self.line}:{self.column or 1}:"
            where += " "
        field = f"{self.field}: " if self.field else ""
        return f"{where}{field}{self.message}"


class ScenarioError(RouteplanError, ValueError):
    """A scenario (file, schema or geometry) is invalid.

    Parameters
    ----------
    issues : list of ScenarioIssue or str
        Every problem found; the scenario loader reports all of them at once.
    """

    def __init__(self, issues):
        if isinstance(issues, (str, ScenarioIssue)):
            issues = [issues]
        self.issues = [i if isinstance(i, ScenarioIssue) else ScenarioIssue("", str(i)) for i in issues]
        super().__init__("\n".join(str(i) for i in self.issues))


class NoRouteError(RouteplanError, LookupError):
    """No feasible route exists for the scenario and options given."""


class NoOptimumError(RouteplanError, ValueError):
    """The variational problem has no minimiser (e.g. a single radar with θ_f ≥ 60°).

    Attributes
    ----------
    bound : float or None
        The infimum of the cost that is approached but not attained, when known.
    """

    def __init__(self, message: str, bound: float | None = None):
        self.bound = bound
        super().__init__(message)
