# Runtime against threat count, 10 to 1000 radars at constant density (log-uniform
# counts), for the planner and the lattice baseline.
version: 1
name: scaling
trials: 40
seed: 7
timeout: 120
methods:
  - {name: refined}
  - {name: roadmap}
  - {name: grid}
generator:
  threats: {min: 10, max: 1000, scale: log}
  density: 0.3125
  power: {distribution: uniform, low: 0.5, high: 2.0}
  endpoints: {placement: corners, margin: 0.1}
  length_price: 1.0
