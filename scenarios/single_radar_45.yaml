# Seed Fig. 3.7 / Table 5.1: one radar, R_o = R_f = 1, theta_f = 45 deg.
# The optimum is Theorem 3.3.1's rose-like curve: cost 0.615920, length 1.322899.
version: 1
name: single_radar_45
threats:
  - {id: R1, position: [0.0, 0.0], power: 1.0, kind: radar}
start: [1.0, 0.0]
goal: [0.7071067811865476, 0.7071067811865476]
bounds: [-3.0, -3.0, 3.0, 3.0]
