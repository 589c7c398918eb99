# @package _global_
# Section 6.3, figure 6.6 (a)-(e): shorter slopes and higher densities are more stable.
# One run per variant (variant=a..e, and d075: (d) at its caption's rho = 0.75, N = 376); the five as a sweep:
#   python -m warpgran --multirun +experiment=clustering_variants sweep=clustering_variants
defaults:
  - /variant: a
  - override /scenario: long_slope
  - override /material: table_6_1
  - override /integrator: gear3

experiment:
  name: clustering_variants
  description: "the clustering diagram for (N, L) = (500, 501), (250, 250.5), (1000, 501), (501, 501) (or d075: (376, 501)), and (501, 501) from an inhomogeneous start"
  thesis: section 6.3, figure 6.6
  analysis: clustering

run:
  dt: 1.0e-4

output:
  every: 1.0
  snapshot_every: 100.0
  bin_width: 5.01

scales:
  ci:
    run: {t_end: 3.0}
    output: {every: 0.25, snapshot_every: 1.0}
  quick:
    run: {t_end: 50.0}
  thesis:
    run: {t_end: 5000.0, device: cuda}
