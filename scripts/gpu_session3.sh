#!/usr/bin/env bash
# GPU session 3 (H100 asked for): the CUDA checks, the issue-4 benchmark table (float64 and
# float32), then the thesis-scale uniform stage of the long slope (L = 1002, N = 1000, to
# t = T_END, snapshots every 10) for chapter 5's figure 5.2, brought back as clustering.tar.gz.
# Carries .devwarp/b (Warp) and .whl (zarr, hydra, ... wheels); part a staged by a previous call.
set -uo pipefail
source .devwarp/b/warp-env.sh || exit 1
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site2 .whl/*.whl || exit 1
export PYTHONPATH=$PWD:/tmp/site2:$PWD/.whl/pure:${PYTHONPATH:-} PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
python scripts/gpu_check.py 2>&1 | tee $OUT/gpu_check.txt
python -m warpgran.bench --device cuda --scene long_slope collisional phase_batch --steps 20000 --warmup 2000 --json $OUT/h100_f64.json
python -m warpgran.bench --device cuda --scene phase_batch --steps 20000 --warmup 2000 --precision float32 --json $OUT/h100_f32.json
python -m warpgran.bench --device cuda --scene dense_pack --steps 2000 --warmup 200 --json $OUT/h100_dense_f64.json
python -m warpgran.bench --device cuda --scene dense_pack --steps 2000 --warmup 200 --precision float32 --json $OUT/h100_dense_f32.json
python -m warpgran +experiment=clustering scale=thesis run.t_end=${T_END:-1500} output.snapshot_every=10 \
    experiment.analysis=none output.progress=log output.log_every_s=30 hydra.run.dir=/tmp/clustering
tar -C /tmp -czf $OUT/clustering.tar.gz clustering
ls -la $OUT
