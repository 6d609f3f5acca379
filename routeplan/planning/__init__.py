"""The planning stages: roadmap, search, topology, refinement, and the types they hand on.

Each module is one stage of ``plan(..., method="refined")`` (see ``docs/architecture.md``);
:mod:`routeplan.planning.pipeline` strings them together.
"""
