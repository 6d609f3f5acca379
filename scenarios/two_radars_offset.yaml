# Seed Sec. 6.3.1.1, "endpoints off the Voronoi edge": radars (0,0) and (1,0),
# A = (-0.5, 0.01), B = (0.5, 0.5). The seed concludes that going around is cheaper.
# A length price keeps the problem well posed (lambda > 0 in Eq. 6.25).
version: 1
name: two_radars_offset
threats:
  - {id: W, position: [0.0, 0.0]}
  - {id: E, position: [1.0, 0.0]}
start: [-0.5, 0.01]
goal: [0.5, 0.5]
bounds: [-3.0, -3.0, 4.0, 3.0]
constraints:
  length_price: 1.0
