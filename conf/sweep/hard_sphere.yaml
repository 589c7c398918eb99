# @package _global_
# Section 4.1: the inelastic hard-sphere limit at fixed restitution, k_n = 2^j x 1e5 with
# e_n = beta = 0.7 held (eta_n, k_t, eta_t derived), dt = min(tau_c/100, 1e-4).
# This preset spans j = -1 ... 7; extend with material.k_n=... on the command line.
sweep:
  name: hard_sphere
  description: k_n = 2^j x 1e5, j = -1..7, e_n = beta = 0.7, mu = 0.5
hydra:
  sweeper:
    params:
      material.k_n: 5e4,1e5,2e5,4e5,8e5,1.6e6,3.2e6,6.4e6,1.28e7
