# @package _global_
# Section 4.2, eq. 4.5 and Appendix B: a disk dropped on the flat floor; collisions before it
# stays in contact.
defaults:
  - override /scenario: ball_on_floor
  - override /material: table_6_1
  - override /integrator: gear3

experiment:
  name: bouncing_ball
  description: one disk dropped on the flat floor at v0 = 1; number of bounces before it rests
  thesis: section 4.2 (eqs. 4.3-4.5), Appendix B
  analysis: stiffness_metrics

output:
  every: 0.01
  snapshot_every: 1.0
  bin_width: 20.0

scales:
  ci:
    run: {t_end: 12.0}
  quick:
    run: {t_end: 12.0}
  thesis:
    run: {t_end: 12.0}
