"""Numerics on plain arrays: exposure kernels, polyline and obstacle geometry, shooting, closed forms.

Nothing here knows a :class:`~routeplan.model.Scenario`; every layer above builds on it
(see ``docs/architecture.md``).
"""
