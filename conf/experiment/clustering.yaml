# @package _global_
# Section 6.3, figures 6.4-6.5: the clustering instability of the uniform flow on a long slope:
# L = 1002, N = 1000 (rho = 1), sin theta = 0.45, Table 6.1, Gear3 at dt = 1e-4.
defaults:
  - override /scenario: long_slope
  - override /material: table_6_1
  - override /integrator: gear3

experiment:
  name: clustering
  description: 1000 disks on a bumpy slope of length 1002 (rho = 1) at sin theta = 0.45, to t = 5000
  thesis: section 6.3, figures 6.4-6.5
  analysis: clustering

run:
  dt: 1.0e-4

output:
  every: 1.0
  snapshot_every: 100.0
  bin_width: 10.02

scales:
  ci:
    scenario: {n_s: 100, n_flowing: 100}
    run: {t_end: 5.0}
    output: {every: 0.25, snapshot_every: 1.0}
  quick:
    scenario: {n_s: 250, n_flowing: 250}
    run: {t_end: 100.0}
  thesis:
    run: {t_end: 5000.0, device: cuda}
