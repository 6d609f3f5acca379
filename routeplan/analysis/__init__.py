"""Studies built on the planner: exposure against length, rendezvous, prescribed-length
extremals and Monte Carlo studies (see ``docs/architecture.md``)."""
