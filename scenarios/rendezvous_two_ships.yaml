# Seed Sec. 6.2 (Fig. 6.1): two ships meet at one point at the same time past a radar
# at the origin. Ship 1 starts at polar (1, 0°), ship 2 at (1.5, 10°); the rendezvous
# point is (1, 45°). Same constant speed: a common arrival time is a common length.
version: 1
name: rendezvous_two_ships
threats:
  - {id: radar, position: [0.0, 0.0]}
vehicles:
  - {id: ship1, start: [1.0, 0.0]}
  - {id: ship2, start: [1.4772116295183121, 0.2604722665003956]}   # 1.5 (cos 10°, sin 10°)
goal: [0.7071067811865476, 0.7071067811865476]                      # (cos 45°, sin 45°)
bounds: [-2.0, -2.0, 3.0, 3.0]
