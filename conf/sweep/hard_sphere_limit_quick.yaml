# @package _global_
# Section 4.1 with both models: the DEM at k_n = 5e4 ... 1.6e6 (e_n = beta = 0.7, mu = 0.5 held)
# and the inelastic hard-disk model itself (material.k_n=inf runs engine=event_driven), which the
# summary's hard_sphere_limit.png draws as the 1/k_n -> 0 point (docs/event_driven.md):
#   python -m warpgran --multirun +experiment=collisional_flow scale=quick sweep=hard_sphere_limit_quick
# Also for the bouncing ball (bouncing_ball_limit.png: eqs. 4.3, 4.5).
sweep:
  name: hard_sphere_limit_quick
  description: k_n = 5e4 .. 1.6e6 (x2 steps) and inf (the event-driven hard-disk model)
hydra:
  sweeper:
    params:
      material.k_n: 5e4,1e5,2e5,4e5,8e5,1.6e6,inf
