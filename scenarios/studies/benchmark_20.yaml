# The benchmark study of benchmarks/RESULTS.md: 200 fields of 20 radars, five methods.
version: 1
name: benchmark_20
trials: 200
seed: 20
timeout: 120
methods:
  - {name: refined}
  - {name: roadmap}
  - {name: straight}
  - {name: minimax}
  - {name: grid}
generator:
  threats: 20
  density: 0.3125
  power: {distribution: uniform, low: 0.5, high: 2.0}
  endpoints: {placement: corners, margin: 0.1}
  length_price: 1.0
