# Seed Sec. 6.3.1.2: two radars of power ratio 4:1. Their equal-exposure locus is an
# Apollonius circle around the weaker radar (Eqs. 6.31-6.33).
version: 1
name: unequal_pair
threats:
  - {id: strong, position: [0.0, 0.0], power: 4.0}
  - {id: weak, position: [1.0, 0.0], power: 1.0}
start: [1.2, -1.5]
goal: [1.2, 1.5]
bounds: [-3.0, -4.0, 5.0, 4.0]
constraints:
  length_price: 0.5
