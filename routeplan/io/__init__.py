"""Reading and writing: the YAML scenario schema, and the route exports (JSON, GeoJSON, CSV)."""
