# 20 radars placed uniformly at random in [1, 9]^2 (numpy default_rng(20)), powers
# uniform in [0.5, 2]; the scenario of the planner benchmarks, length price lambda = 1.
version: 1
name: random_field_20
threats:
  - {id: R01, position: [3.2406, 4.6892], power: 1.304}
  - {id: R02, position: [1.9738, 5.1809], power: 0.832}
  - {id: R03, position: [4.2733, 1.5731], power: 1.718}
  - {id: R04, position: [1.7917, 8.8903], power: 0.662}
  - {id: R05, position: [6.5525, 4.5895], power: 1.146}
  - {id: R06, position: [6.1214, 3.1639], power: 1.451}
  - {id: R07, position: [3.4150, 1.5867], power: 1.546}
  - {id: R08, position: [1.4207, 7.4598], power: 0.643}
  - {id: R09, position: [7.5064, 1.0398], power: 1.976}
  - {id: R10, position: [3.6404, 1.7127], power: 0.935}
  - {id: R11, position: [4.7436, 5.9415], power: 1.170}
  - {id: R12, position: [5.4084, 2.0725], power: 0.956}
  - {id: R13, position: [6.6195, 5.9038], power: 0.560}
  - {id: R14, position: [4.7394, 3.3770], power: 0.867}
  - {id: R15, position: [8.3472, 1.6675], power: 0.991}
  - {id: R16, position: [2.1581, 4.0286], power: 1.363}
  - {id: R17, position: [3.0738, 5.9297], power: 0.604}
  - {id: R18, position: [6.5564, 6.6312], power: 1.896}
  - {id: R19, position: [7.1911, 2.4019], power: 0.798}
  - {id: R20, position: [6.9705, 2.9684], power: 1.294}
start: [0.0, 0.0]
goal: [10.0, 10.0]
bounds: [-1.0, -1.0, 11.0, 11.0]
constraints:
  length_price: 1.0
