# @package _global_
# Sections 3.2-3.3, 4.1: the DEM binary collision converges to the inelastic-hard-sphere rule
# (eqs. 3.9-3.15) as k_n grows with e_n = beta = 0.7, mu = 0.5 held. The analysis scans impact
# angles at each k_n of experiment.params.k_n_list (one short batch per k_n) against the IHS rule
# (the oracle); in the sliding regime the DEM's limit is the rule with mu_eff = 1.0214 mu.
# The run itself is one head-on binary collision (its e_n and tau_c are reported too).
defaults:
  - override /scenario: binary_collision
  - override /material: table_6_1
  - override /integrator: gear3

experiment:
  name: hard_sphere_limit_collision
  description: DEM binary collisions over impact angles and k_n against the inelastic hard-sphere rule
  thesis: sections 3.2-3.3 (eqs. 3.9-3.23), 4.1
  analysis: hard_sphere_limit_collision
  params: {k_n_list: [5.0e4, 5.0e5, 5.0e6], n_angles: 35, angle_max_deg: 85.0, angles_deg: null,
           spin: [0.0, 0.0], v_rel: 1.0, dt_fraction: 100.0, margin_stick_deg: 1.0, margin_slide_deg: 3.0}

output:
  every: 0.001
  snapshot_every: 0.01
  bin_width: 20.0

scales:
  ci:
    run: {t_end: 0.05}
    experiment: {params: {k_n_list: [5.0e4, 5.0e5, 5.0e6], n_angles: 18}}
  quick:
    run: {t_end: 0.05}
    experiment: {params: {k_n_list: [5.0e4, 2.0e5, 8.0e5, 3.2e6, 1.28e7], n_angles: 35}}
  thesis:
    run: {t_end: 0.05}
    experiment: {params: {k_n_list: [5.0e4, 2.0e5, 8.0e5, 3.2e6, 1.28e7, 5.12e7, 2.048e8], n_angles: 69}}
