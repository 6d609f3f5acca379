# How much does the full planner gain over the minimax technique of Sec. 6.4 (and the
# straight line) as the threat field fills up? Uniform radar fields of 10 to 60 radars.
version: 1
name: minimax
trials: 100
seed: 2026
timeout: 60
methods:
  - {name: refined}
  - {name: minimax}
  - {name: straight}
generator:
  threats: {min: 10, max: 60}
  density: 0.3125
  placement: {kind: uniform}
  power: {distribution: uniform, low: 0.5, high: 2.0}
  endpoints: {placement: corners, margin: 0.1}
  length_price: 1.0
