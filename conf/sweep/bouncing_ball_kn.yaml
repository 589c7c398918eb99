# @package _global_
# Section 4.2, eq. 4.5: collisions before a ball rests, n_c ~ ln k_n, over k_n = 2^j x 1e5
# (j = -1, 1, ..., 9; e_n = beta = 0.7 held). The summary plots n_c against 1/k_n:
#   python -m warpgran --multirun +experiment=bouncing_ball sweep=bouncing_ball_kn
sweep:
  name: bouncing_ball_kn
  description: k_n = 5e4 .. 5.12e7 (x4 steps) for the bouncing ball (n_c, v_c, t_settle)
hydra:
  sweeper:
    params:
      material.k_n: 5e4,2e5,8e5,3.2e6,1.28e7,5.12e7
