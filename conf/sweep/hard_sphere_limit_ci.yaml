# @package _global_
# Two DEM points and the event-driven hard-disk model (k_n = inf), for tests and a quick look.
sweep:
  name: hard_sphere_limit_ci
  description: k_n = 4e5, 1.6e6 and inf (event-driven)
hydra:
  sweeper:
    params:
      material.k_n: 4e5,1.6e6,inf
