# @package _global_
# Beyond the thesis (its section 6.4 asks whether the clustering shares a structure with traffic
# flow): the mean velocity of the uniform flow against density at sin theta = 0.45 on a slope
# too short to cluster (L = 50.1, against the unstable range's edge near L ~ 560-600), its flux
# q = rho u and the kinematic wave speed dq/drho at rho = 1, to set beside the cluster's speed
# (clustering analysis: cluster_speed). All densities and trials in one batch of replicas.
defaults:
  - override /scenario: long_slope
  - override /material: table_6_1
  - override /integrator: gear3

experiment:
  name: fundamental_diagram
  description: mean velocity and flux of the uniform flow against density (L = 50.1, sin theta = 0.45), one batch
  thesis: beyond section 6.3 (the cluster's speed) and 6.4 (traffic flow)
  analysis: fundamental_diagram
  params: {e_accelerated: 500.0, e_stopped: 1.0e-6, t_decide: 20000.0}

scenario:
  n_s: 50
  sin_theta: 0.45
  alpha: 3.5
  rho_values: [0.7, 0.8, 0.9, 1.0, 1.1, 1.25, 1.5]

run:
  dt: 1.0e-4
  replicas: 4
  t_end: 1500.0
  t_avg_start: 500.0

output:
  every: 5.0
  snapshot_every: 0.0
  bin_width: 50.1

scales:
  ci:
    scenario: {rho_values: [0.8, 1.0, 1.25, 1.5]}
    run: {t_end: 20.0, t_avg_start: 10.0, replicas: 2}
    output: {every: 1.0}
  quick:
    run: {t_end: 600.0, t_avg_start: 200.0, replicas: 3}
  thesis:
    run: {t_end: 1500.0, t_avg_start: 500.0, replicas: 4}
