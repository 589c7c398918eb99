# @package _global_
# Section 6.2: one system at a given scenario.sin_theta and scenario.rho (N = round(rho L)) on
# L = 20.04, classified by the thesis' rule (accelerated if E-bar > 500 by t = 20000, stopped if
# E-bar reaches zero, uniform flow otherwise). quick and thesis stop as soon as the outcome is
# decided (run.stop_when=phase_decided).
defaults:
  - override /scenario: long_slope
  - override /material: table_6_1
  - override /integrator: gear3

experiment:
  name: phase_point
  description: one short-slope system (L = 20.04) classified as accelerated, uniform or stopped
  thesis: section 6.2, figure 6.3 (one point)
  analysis: phase_point
  params: {e_accelerated: 500.0, e_stopped: 1.0e-6, t_decide: 20000.0}

scenario:
  n_s: 20
  sin_theta: 0.45
  rho: 1.0
  alpha: 3.5

run:
  dt: 1.0e-4

output:
  every: 1.0
  snapshot_every: 1000.0
  bin_width: 2.004

scales:
  ci:
    run: {t_end: 100.0}
    output: {snapshot_every: 50.0}
  quick:
    run: {t_end: 5000.0, stop_when: phase_decided}
  thesis:
    run: {t_end: 20000.0, stop_when: phase_decided}
