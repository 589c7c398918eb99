# @package _global_
# Section 6.2, figure 6.2: E-bar(t) at L = 20.04, sin theta = 0.45 for rho = 0.50, 0.60, 0.65,
# 1.00 (one batch of four systems): it keeps growing for rho <= 0.60, stays bounded for >= 0.65.
defaults:
  - override /scenario: long_slope
  - override /material: table_6_1
  - override /integrator: gear3

experiment:
  name: uniform_flow_onset
  description: four densities on a short bumpy slope (L = 20.04, sin theta = 0.45); E-bar(t) on a log axis
  thesis: section 6.2, figure 6.2
  analysis: uniform_flow_onset

scenario:
  n_s: 20
  sin_theta: 0.45
  rho_values: [0.5, 0.6, 0.65, 1.0]
  alpha: 3.5

run:
  dt: 1.0e-4

output:
  every: 1.0
  snapshot_every: 500.0
  bin_width: 2.004

scales:
  ci:
    run: {t_end: 150.0}
    output: {snapshot_every: 50.0}
  quick:
    run: {t_end: 2000.0}
  thesis:
    run: {t_end: 20000.0, device: cuda}
    output: {every: 5.0}
