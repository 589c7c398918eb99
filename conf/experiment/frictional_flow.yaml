# @package _global_
# Section 4.3.3, figures 4.7-4.10: dense frictional flow of 100 polydisperse disks on a flat
# floor (L = 10.02, sin theta = 0.20).
defaults:
  - override /scenario: frictional_flow
  - override /material: table_6_1
  - override /integrator: ab2

experiment:
  name: frictional_flow
  description: 100 polydisperse disks in ten layers on a flat slope (sin theta = 0.2)
  thesis: section 4.3.3, figures 4.7-4.10
  analysis: stiffness_metrics

output:
  every: 1.0
  snapshot_every: 50.0
  bin_width: 2.004

scales:
  ci:
    run: {t_end: 10.0, t_avg_start: 5.0}
    output: {every: 0.5, snapshot_every: 5.0}
  quick:
    run: {t_end: 300.0, t_avg_start: 100.0}
  thesis:
    run: {t_end: 2000.0, t_avg_start: 500.0}
