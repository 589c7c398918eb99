# @package _global_
# Beyond the thesis: section 6.3's clustering instability near its edge. A batch of uniform
# flows on the long slope's bumpy floor (sin theta = 0.45, rho = 1, Table 6.1, Gear3 at
# dt = 1e-4) is given, at t = 500, a density wave n (1 + A cos(2 pi x / L)) of several amplitudes
# (replica r: amplitude[r % 5]; perturb.kind=velocity with amplitudes du gives the velocity wave
# v_x += du cos(2 pi x / L) instead); the density mode's coherent response by amplitude says whether the
# flow is linearly stable, unstable, or unstable only to finite kicks (subcritical).
# docs/results.md "Finite-amplitude response"; `python -m warpgran.analysis RUN_DIR ... --analysis kick_response` reads several batches.
defaults:
  - override /scenario: long_slope
  - override /material: table_6_1
  - override /integrator: gear3

experiment:
  name: kick_response
  description: a batch of uniform flows (L = 501, rho = 1, sin theta = 0.45) kicked at t = 500 by density waves of 5 amplitudes
  thesis: beyond section 6.3 (the clustering instability's edge; continuity eq. 5.1 for the start of the response)
  analysis: clustering

scenario:
  n_s: 500
  n_flowing: 500

run:
  dt: 1.0e-4
  replicas: 10
  t_end: 2000.0

perturb:
  t: 500.0
  mode: 1
  kind: density
  amplitude: [0.0, 0.2, 0.4, 0.6, 0.8]

output:
  every: 1.0
  snapshot_every: 0.0
  bin_width: 10.02

scales:
  ci:
    scenario: {n_s: 100, n_flowing: 100}
    run: {t_end: 6.0, replicas: 2}
    perturb: {t: 3.0, amplitude: [0.0, 0.5]}
    output: {every: 0.25}
  quick:
    scenario: {n_s: 250, n_flowing: 250}
    run: {t_end: 600.0, replicas: 9}
    perturb: {t: 300.0, amplitude: [0.0, 0.4, 0.8]}
  thesis:
    # 30 x 500 disks on an H200: the loop kernel (the automatic choice for replicas of <= 512
    # disks) 9.05e4 steps/s, run.path=fused run.fused=grid (a cluster per replica) 9.94e4
    # (docs/performance.md#h200-whole-runs)
    run: {device: cuda, replicas: 30}
