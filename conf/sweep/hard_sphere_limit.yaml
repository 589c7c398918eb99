# @package _global_
# The hard_sphere preset's k_n = 2^j x 1e5 (j = -1 ... 7) plus k_n = inf, the inelastic hard-disk
# model on the event-driven engine: the summary's hard_sphere_limit.png shows E, N_c, N_w against
# 1/k_n with the event-driven value as the 1/k_n -> 0 point (docs/event_driven.md).
sweep:
  name: hard_sphere_limit
  description: k_n = 5e4 .. 1.28e7 and inf (event-driven), e_n = beta = 0.7, mu = 0.5
hydra:
  sweeper:
    params:
      material.k_n: 5e4,1e5,2e5,4e5,8e5,1.6e6,3.2e6,6.4e6,1.28e7,inf
