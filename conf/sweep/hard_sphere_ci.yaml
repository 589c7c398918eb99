# @package _global_
# Two points of the hard-sphere sweep, for tests and a quick look.
sweep:
  name: hard_sphere_ci
  description: k_n = 4e5 and 1.6e6 (t_c should halve while N_c stays)
hydra:
  sweeper:
    params:
      material.k_n: 4e5,1.6e6
