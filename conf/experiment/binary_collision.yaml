# @package _global_
# Section 3.3: a head-on binary collision; e_n and the contact duration against eqs. 3.18-3.19.
defaults:
  - override /scenario: binary_collision
  - override /material: table_6_1
  - override /integrator: gear3

experiment:
  name: binary_collision
  description: two disks colliding head-on without gravity; e_n and tau_c
  thesis: section 3.3, eqs. 3.16-3.23
  analysis: binary_collision

output:
  every: 0.001
  snapshot_every: 0.01
  bin_width: 20.0

scales:
  ci:
    run: {t_end: 0.05}
  quick:
    run: {t_end: 0.05}
  thesis:
    run: {t_end: 0.05}
