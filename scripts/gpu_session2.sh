#!/usr/bin/env bash
# GPU session 2: checks, benchmark, and the thesis-scale uniform stage of the long slope
# (L = 1002, N = 1000, to t = 1500, snapshots every 10) for the chapter 5 profiles.
# Carries .devwarp/b (Warp) and .whl (zarr, hydra, omegaconf, ... wheels + antlr4 sources).
set -uo pipefail
source .devwarp/b/warp-env.sh || exit 1
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site2 .whl/*.whl || exit 1
export PYTHONPATH=$PWD:/tmp/site2:$PWD/.whl/pure:${PYTHONPATH:-} PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
python -m warpgran.bench --device cuda --scene long_slope collisional phase_batch --steps 20000 --warmup 2000 --json $OUT/gpu2_f64.json
python -m warpgran +experiment=clustering scale=thesis run.t_end=${T_END:-1500} output.snapshot_every=10 \
    experiment.analysis=none output.progress=log output.log_every_s=30 hydra.run.dir=/tmp/clustering
tar -C /tmp -czf $OUT/clustering.tar.gz clustering
ls -la $OUT
