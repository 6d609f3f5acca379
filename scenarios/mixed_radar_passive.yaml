# Radars (1/r^4) and passive sensors (1/r^2, e.g. IR or jammer-location receivers)
# together; the passive sensors' exposure decays slowly, so they shape the route far away.
version: 1
name: mixed_radar_passive
threats:
  - {id: SAM1, position: [2.0, 0.5], power: 2.0, kind: radar}
  - {id: SAM2, position: [5.0, -0.5], power: 1.0, kind: radar, keep_out: 0.3}
  - {id: IR1, position: [3.5, 2.0], power: 0.05, kind: passive}
  - {id: ESM1, position: [6.5, 1.5], power: 0.03, kind: passive}
start: [0.0, 0.0]
goal: [8.0, 0.0]
bounds: [-2.0, -4.0, 10.0, 4.0]
constraints:
  length_price: 0.1
