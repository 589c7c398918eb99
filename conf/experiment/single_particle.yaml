# @package _global_
# Section 4.3.1, figures 4.1-4.3: one disk rolling down the bumpy slope at sin theta = 0.13.
# Released at rest at a random height (alpha = 0.5); seed 2 is steady (regime B) from the start
# at k_n = 5e4, while seeds 0, 1, 4 stop (a disk with too little energy stops in regime B,
# thesis line 813). Regimes: sin theta <~ 0.11 stops (A), >~ 0.16 accelerates (C).
# Angles: sweep=single_particle_angles; stiffness: sweep=hard_sphere (material.k_n).
# engine=event_driven: the hard disk; it collapses on every bump (TC contacts, t_w finite,
# N_w ~ 1/t_c: section 4.3.1's limit), docs/event_driven.md.
defaults:
  - override /scenario: single_particle
  - override /material: table_6_1
  - override /integrator: ab2

experiment:
  name: single_particle
  description: one disk on the bumpy slope (sin theta = 0.13); E, N_w, t_w, the regime (A/B/C) and the period of v_y
  thesis: section 4.3.1, figures 4.2-4.3
  analysis: single_particle
  # regime thresholds (warpgran.analysis.chapter4.classify_single_particle) and the period method
  params: {transient: 0.25, e_stop: 1.0e-6, tail: 0.1, growth: 1.5, e_blowup: 500.0, period_method: acf,
           vy_window: 20.0}

run:
  seed: 2

output:
  every: 0.02
  snapshot_every: 10.0
  bin_width: 1.002

scales:
  ci:
    run: {t_end: 40.0, t_avg_start: 10.0}
  quick:
    run: {t_end: 500.0, t_avg_start: 100.0}
    output: {every: 0.05}
  thesis:
    run: {t_end: 5000.0, t_avg_start: 500.0}
    output: {every: 0.05, snapshot_every: 100.0}
