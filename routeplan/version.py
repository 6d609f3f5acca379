"""The version of routeplan (read by the build backend and ``routeplan --version``)."""

__version__ = "0.1.0"
