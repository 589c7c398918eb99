# @package _global_
# Section 4.3.3, figures 4.7-4.10: dense frictional flow of 100 polydisperse disks on a flat
# floor (L = 10.02, sin theta = 0.20). Several samples (run.replicas, seeds seed, seed+1, ...);
# each sample's E(t) is cut into steady parts (width of the fluctuations < 0.45 over > 500 time
# units, mean E in [0.4, 0.8]; footnote 3's exception for the softest k_n is automatic; no part
# holds a sample at rest, E < e_floor) and the metrics are averaged over the selected parts only;
# N_w, t_w per particle of the bottom layer. experiment.params.selection=flowing is the relaxed
# selection of figure 4.10's exponents (each flowing sample's whole window, mean E in [0.3, 1.2]);
# a key given besides it (e_range=[0.2,1.5]) wins. The same keys re-analyse a run:
#   python -m warpgran.analysis RUN_DIR --param selection=flowing
# The start (scenario.row_spacing: 4.0, conf/scenario/frictional_flow.yaml) drops the rows onto the
# floor by t ~ 10; the ci scale (t_end = 40, averages from t = 20) sees the flow that follows but
# is far shorter than one 500-time-unit part: its metrics fall back to the whole window (metrics
# steady_selected = false, fallback_whole_window = true).
# Stiffness: sweep=hard_sphere.
defaults:
  - override /scenario: frictional_flow
  - override /material: table_6_1
  - override /integrator: ab2

experiment:
  name: frictional_flow
  description: 100 polydisperse disks in ten layers on a flat slope (sin theta = 0.2), several samples, steady parts only
  thesis: section 4.3.3, figures 4.7-4.10
  analysis: frictional_flow
  params: {selection: thesis, width: 0.45, min_duration: 500.0, e_range: [0.4, 0.8], method: strict, e_floor: 0.04,
           soft_exception: null, n_blocks: 10}

run:
  replicas: 3

output:
  every: 1.0
  snapshot_every: 10.0
  bin_width: 2.004

scales:
  ci:
    run: {t_end: 40.0, t_avg_start: 20.0, replicas: 2}
    output: {every: 0.5, snapshot_every: 1.0}
  quick:
    run: {t_end: 1500.0, t_avg_start: 200.0, replicas: 3}
  thesis:
    run: {t_end: 2000.0, t_avg_start: 200.0, replicas: 10}
