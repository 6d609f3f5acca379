# Seed Fig. 6.20: two rows of radars that converge along the way. A planner that
# decides greedily (the minimax technique of Sec. 6.4) follows the Voronoi edge
# between the rows into the narrowing gap; going around the rows is far cheaper.
version: 1
name: minimax_trap
threats:
  - {id: T1, position: [1.0, 1.50]}
  - {id: T2, position: [2.0, 1.30]}
  - {id: T3, position: [3.0, 1.10]}
  - {id: T4, position: [4.0, 0.90]}
  - {id: T5, position: [5.0, 0.70]}
  - {id: T6, position: [6.0, 0.50]}
  - {id: T7, position: [7.0, 0.30]}
  - {id: B1, position: [1.0, -1.50]}
  - {id: B2, position: [2.0, -1.30]}
  - {id: B3, position: [3.0, -1.10]}
  - {id: B4, position: [4.0, -0.90]}
  - {id: B5, position: [5.0, -0.70]}
  - {id: B6, position: [6.0, -0.50]}
  - {id: B7, position: [7.0, -0.30]}
start: [-1.0, 0.0]
goal: [8.0, 0.0]
bounds: [-3.0, -6.0, 10.0, 6.0]
constraints:
  length_price: 0.05
