# @package _global_
# Section 4.3.1, figures 4.1-4.3: one disk rolling down the bumpy slope at sin theta = 0.13.
defaults:
  - override /scenario: single_particle
  - override /material: table_6_1
  - override /integrator: ab2

experiment:
  name: single_particle
  description: one disk on the bumpy slope (sin theta = 0.13); E, N_w, t_w and v_y(t)
  thesis: section 4.3.1, figures 4.2-4.3
  analysis: stiffness_metrics

output:
  every: 0.1
  snapshot_every: 10.0
  bin_width: 1.002

scales:
  ci:
    run: {t_end: 40.0, t_avg_start: 20.0}
  quick:
    run: {t_end: 500.0, t_avg_start: 100.0}
  thesis:
    run: {t_end: 5000.0, t_avg_start: 500.0}
