# @package _global_
# Section 2.1 / 4.3.1 / 6.2: the regime of one disk on the bumpy slope against sin theta
# (A stops for sin theta <~ 0.11, B steady, C accelerates for >~ 0.16 at k_n = 5e4):
#   python -m warpgran --multirun +experiment=single_particle sweep=single_particle_angles
sweep:
  name: single_particle_angles
  description: sin theta = 0.05 .. 0.30 for the single particle (regime, E, N_w, period of v_y)
hydra:
  sweeper:
    params:
      scenario.sin_theta: 0.05,0.08,0.10,0.11,0.12,0.13,0.14,0.15,0.16,0.18,0.20,0.25,0.30
