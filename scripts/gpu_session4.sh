#!/usr/bin/env bash
# GPU session (issue 4's fused path): CUDA checks, the benchmark table with both engine paths
# side by side, then the thesis-scale clustering run (L = 1002, N = 1000, to t = 5000, snapshots
# every 10) cut at CL_S seconds (SIGINT: the store and checkpoint stay consistent, resumable with
# RESUME=1). Brings back small.tgz (logs, JSON) and clustering.tgz.part_* (the run directory).
# Carries .devwarp/b and .whl; part a was staged into /tmp/stage by the previous call.
set -uo pipefail
source .devwarp/b/warp-env.sh || exit 1
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site2 .whl/*.whl || exit 1
export PYTHONPATH=$PWD:/tmp/site2:$PWD/.whl/pure:${PYTHONPATH:-} PYTHONUNBUFFERED=1
S=/tmp/small; mkdir -p $S
pack() { tar -C /tmp -czf $OUT/small.tgz small; if [ -d /tmp/clustering ]; then tar -C /tmp -czf - clustering | split -b 15M - $OUT/clustering.tgz.part_; fi; ls -la $OUT; }
trap pack EXIT
if [ -z "${RESUME:-}" ]; then
  nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv | tee $S/gpu.txt
  python scripts/gpu_check.py 2>&1 | tee $S/gpu_check.txt
  if grep -q FAIL $S/gpu_check.txt; then echo "checks failed: no long runs"; exit 1; fi
  python -m warpgran.bench --device cuda --scene collisional phase_batch long_slope --path graph fused --steps 20000 --warmup 2000 --block 1000 --json $S/bench_f64.json
  python -m warpgran.bench --device cuda --scene collisional phase_batch --path fused --steps 20000 --warmup 2000 --block 1000 --precision float32 --json $S/bench_f32.json
  python -m warpgran.bench --device cuda --scene dense_pack --steps 2000 --warmup 200 --json $S/bench_dense_f64.json
  python -m warpgran.bench --device cuda --scene dense_pack --steps 2000 --warmup 200 --precision float32 --json $S/bench_dense_f32.json
  ARGS="+experiment=clustering scale=thesis run.t_end=5000 output.snapshot_every=10 hydra.run.dir=/tmp/clustering"
else
  ARGS="resume=/tmp/clustering hydra.run.dir=/tmp/clustering"
fi
SECONDS=0
timeout -s INT ${CL_S:-250} python -m warpgran $ARGS run.block=1000 experiment.analysis=none output.progress=log output.log_every_s=30 2>&1 | tail -40 | tee $S/clustering.log
echo "clustering: $SECONDS s" | tee -a $S/clustering.log
