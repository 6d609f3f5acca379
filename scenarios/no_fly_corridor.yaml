# Two no-fly blocks leave a corridor; radars watch both the corridor and the way around.
version: 1
name: no_fly_corridor
threats:
  - {id: R1, position: [3.0, 2.2]}
  - {id: R2, position: [5.0, -2.4], power: 1.5}
  - {id: R3, position: [4.0, 0.0], power: 0.3}
start: [0.0, 0.0]
goal: [9.0, 0.5]
bounds: [-1.0, -5.0, 10.0, 5.0]
no_fly:
  - id: north_block
    polygon: [[3.0, 0.8], [6.0, 0.8], [6.0, 3.5], [3.0, 3.5]]
  - id: south_block
    polygon: [[3.5, -0.8], [6.5, -0.8], [6.5, -3.0], [3.5, -3.0]]
constraints:
  length_price: 0.2
