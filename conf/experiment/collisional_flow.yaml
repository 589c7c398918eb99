# @package _global_
# Section 4.3.2, figures 4.4-4.6: dilute collisional flow on a bumpy slope (AB2, chapter 4).
# Stiffness: sweep=hard_sphere (material.k_n, e_n = beta = 0.7 held). Metrics over
# t >= run.t_avg_start; profiles.png (fig. 4.6) from the snapshots of the same window.
# The inelastic hard-disk model itself (k_n -> inf): engine=event_driven (or material.k_n=inf);
# with sweep=hard_sphere_limit_quick the summary draws it as the 1/k_n -> 0 point (docs/event_driven.md).
defaults:
  - override /scenario: collisional_flow
  - override /material: table_6_1
  - override /integrator: ab2

experiment:
  name: collisional_flow
  description: 50 disks on a bumpy slope of length 50.1 at sin theta = 0.45; E, N_c, N_w, t_c, t_w and the n(y), u(y) profiles
  thesis: section 4.3.2, figures 4.4-4.6
  analysis: collisional_flow
  params: {layer_width: 1.0, n_blocks: 5}

output:
  every: 1.0
  snapshot_every: 5.0
  bin_width: 5.01

scales:
  ci:
    run: {t_end: 30.0, t_avg_start: 15.0}
    output: {every: 0.5, snapshot_every: 0.5}
  quick:
    run: {t_end: 600.0, t_avg_start: 100.0}
  thesis:
    run: {t_end: 1700.0, t_avg_start: 200.0}
