# Does the go-around / go-between criterion (Sec. 6.3) ever prune the optimum, and what
# time does it save? The same planner with pruning on (default margin: candidates within
# 20 % of the best roadmap route are kept), pruning on with no margin, and pruning off,
# on 20-radar fields.
version: 1
name: pruning
trials: 100
seed: 61
timeout: 60
methods:
  - {name: refined, label: prune}
  - {name: refined, label: prune_no_margin, options: {prune_margin: 0.0}}
  - {name: refined, label: no_prune, options: {prune: false}}
generator:
  threats: 20
  density: 0.3125
  placement: {kind: uniform}
  power: {distribution: uniform, low: 0.5, high: 2.0}
  endpoints: {placement: corners, margin: 0.1}
  length_price: 1.0
