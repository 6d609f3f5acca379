# Three SAM sites in and above the valley of the Jacksboro fault (Tennessee), on the
# 3-arc-second DEM that matplotlib ships as sample data. Positions are lat/lon, lengths
# in km; each site stands on the ground plus a 20 m mast and sees the route only where
# the terrain lets it. The route flies at 1.15 km, 75 m above the highest ground, to a
# goal in the valley that SAM-B sees: some exposure cannot be avoided.
version: 2
name: sam_sites_terrain
units: km
altitude: 1.15
terrain: {file: "matplotlib:jacksboro_fault_dem.npz", mast: 0.02}
threats:
  - id: SAM-A
    position: {lat: 36.53, lon: -84.14}
    max_range: 14
    detection: {detection_range: 10, probability: 0.5, dwell: 2}
  - id: SAM-B
    position: {lat: 36.64, lon: -84.17}
    max_range: 14
    detection: {detection_range: 10, probability: 0.5, dwell: 2}
  - id: SAM-C
    position: {lat: 36.70, lon: -84.33}
    max_range: 9
    detection: {detection_range: 6, probability: 0.5, dwell: 2}
start: {lat: 36.455, lon: -84.40}
goal: {lat: 36.715, lon: -84.10}
objective: detection
constraints: {length_price: 0.002}
