#!/usr/bin/env bash
# One GPU session's work, in one call (see docs/performance.md). Needs Warp unpacked by
# ../shared/offline-gpu (.devwarp/b carried, part a staged in /tmp/stage by a previous call).
set -uo pipefail
source .devwarp/b/warp-env.sh || exit 1
export PYTHONPATH=$PWD:${PYTHONPATH:-} PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
python -m warpgran.bench --device cuda --cold --scene collisional --steps 1000 --warmup 100 --json $OUT/cold.json
python scripts/gpu_check.py
python -m warpgran.bench --device cuda --scene long_slope collisional phase_batch --steps 20000 --warmup 2000 --json $OUT/gpu_f64.json
python -m warpgran.bench --device cuda --scene long_slope collisional phase_batch --steps 20000 --warmup 2000 --precision float32 --json $OUT/gpu_f32.json
python -m warpgran.bench --device cuda --scene dense_pack --steps 2000 --warmup 200 --json $OUT/gpu_dense_f64.json
python -m warpgran.bench --device cuda --scene dense_pack --steps 2000 --warmup 200 --precision float32 --json $OUT/gpu_dense_f32.json
