# Seed Sec. 5.2.2: R_o = R_f = 1, theta_f = 130 deg. No optimum exists without a
# length constraint (theta_f >= 60 deg, Theorem 3.3.1); the seed bounds the range by 4,
# which gives length 12.667841, and then uses that length as the constraint.
version: 1
name: single_radar_130
threats:
  - {id: R1, position: [0.0, 0.0]}
start: [1.0, 0.0]
goal: [-0.6427876096865393, 0.766044443118978]
bounds: [-6.0, -6.0, 6.0, 6.0]  # the optimum at this length reaches range 4.56
constraints:
  max_length: 12.667841
