# Seed Fig. 6.9: two equal radars at (0, +-1/2); start and goal on the perpendicular
# bisector, each seen at 20 deg from the radars' axis normal (theta_o = theta_f = 20 deg,
# separation 40 deg < 47.6535 deg of Lemma 6.3.1), so going between is optimal.
version: 1
name: two_radars_bisector
threats:
  - {id: N, position: [0.0, 0.5]}
  - {id: S, position: [0.0, -0.5]}
start: [-0.18198511713310364, 0.0]
goal: [0.18198511713310364, 0.0]
bounds: [-6.0, -6.0, 6.0, 6.0]
