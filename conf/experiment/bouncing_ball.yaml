# @package _global_
# Section 4.2, eqs. 4.3-4.5 and Appendix B: a disk hitting the flat floor at v0 = 1 under
# gravity; the number of collisions n_c before it stays in contact grows as ln k_n (eq. 4.5,
# slope 1 / (2 ln(1/e_w)) per ln k_n); v_c ~ 1/sqrt(k_n). Over k_n: sweep=bouncing_ball_kn.
# engine=event_driven: the hard ball; it bounces at the geometric series of eq. 4.3 and rests
# (sustained contact) once its take-off speed is below event_driven.v_rest, at t = 7.0.
defaults:
  - override /scenario: ball_on_floor
  - override /material: table_6_1
  - override /integrator: gear3

experiment:
  name: bouncing_ball
  description: one disk hitting the flat floor at v0 = 1; number of bounces before it rests, v_c, collapse time
  thesis: section 4.2 (eqs. 4.3-4.5), Appendix B
  analysis: bouncing_ball

output:
  every: 0.01
  snapshot_every: 1.0
  bin_width: 20.0

# the hard ball (e_w = 0.778 on the flat floor) collapses at t = 2 e_w v0 / (g (1 - e_w)) = 7.0;
# a soft one settles about then (7.06 at k_n = 5e4: the contacts add n_c tau_w)
scales:
  ci:
    run: {t_end: 10.0}
  quick:
    run: {t_end: 12.0}
  thesis:
    run: {t_end: 12.0}
    output: {every: 0.001}
