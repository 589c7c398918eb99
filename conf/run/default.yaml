t_end: 100.0
dt: null          # null: dt = min(tau_c/100, 1e-4) (section 4.3)
force_dt: false
t_avg_start: 0.0
seed: 0
device: cpu
precision: float64
allow_coarse_float32: false
replicas: 1
block: 100
