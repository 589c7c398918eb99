#!/usr/bin/env bash
# The GPU performance checks that benchmarks/ncu_profile.sh does not take (docs/performance.md):
# a long run's rate against a short one's, 16 long slopes in one batch (one barrier over the
# launch against a thread-block cluster per replica), the kicked batch (30 x 500 disks) on each
# fused kernel, the dense pack's DRAM bytes per particle-step (ncu over whole step graphs).
#   OUT=outputs/targets bash benchmarks/gpu_targets.sh
set -uo pipefail
OUT=${OUT:-outputs/targets}; mkdir -p "$OUT"; S=$OUT/targets.txt
python3 -c "import warp" 2>/dev/null || { echo "gpu_targets: needs warp-lang (pip install -e .)"; exit 1; }
export PYTHONPATH=$PWD:${PYTHONPATH:-} PYTHONUNBUFFERED=1 WARP_CACHE_PATH=${WARP_CACHE_PATH:-/tmp/wpcache}
B="python -m warpgran.bench --device cuda --block 1000"
echo "== long run against short (long slope from rest)" | tee -a $S
$B --scene long_slope --steps 20000 --warmup 2000 | grep '^#\|steps/s' | tee -a $S
$B --scene long_slope --steps 400000 --warmup 2000 | grep '^#\|steps/s' | tee -a $S
echo "== 16 long slopes in one batch: one barrier over the launch, then a cluster per replica" | tee -a $S
python3 - <<'PY' 2>&1 | grep -v "^Warp\|^   \|^     " | tee -a $S
from warpgran import bench
from warpgran.engine import Simulation
for per, settle in ((False, 0.0), (True, 0.0), (True, 300.0)):
    Simulation.GRID_CLUSTER_PER_REPLICA = per
    r = bench.run_warpgran("long_slope", "cuda", "float64", "gear3", 20000, 2000, path="fused", fused="grid",
                           block=1000, settle=settle, replicas=16)
    print(f"# 16 x long_slope, cluster per replica {per}, from t = {settle:g}: {r['steps_per_s']:.3g} steps/s "
          f"each, {r['particle_steps_per_s']:.3g} particle-steps/s, {r['grid_barrier']} barrier, "
          f"cluster {r['grid_cluster']}, {r['rebuilds_per_1000_steps']:.3g} rebuilds per 1000 steps, {r['device']}")
PY
echo "== kicked batch 30 x 500 (t = 0..100 of the thesis-scale kick_response, kicked at 50), loop / lane / grid" | tee -a $S
for f in loop lane grid; do
  timeout 200 python -m warpgran +experiment=kick_response scale=thesis run.t_end=100 perturb.t=50 run.path=fused \
    run.fused=$f run.block=1000 hydra.run.dir=$OUT/kick_$f 2>&1 | grep "physics:\|run: t_end\|rror\|bad input" | cut -c 40- | tee -a $S
done
echo "== dense pack: bytes per particle-step (ncu, the kernels of one step)" | tee -a $S
NCU=$(command -v ncu || ls -d /usr/local/cuda*/bin/ncu /opt/nvidia/nsight-compute/*/ncu 2>/dev/null | head -1)
$B --scene dense_pack --steps 2000 --warmup 200 | grep '^#\|steps/s' | tee -a $S
if [ -n "$NCU" ]; then
  # (a step's graph has a conditional node, the list rebuild: ncu profiles such graphs whole)
  timeout 200 $NCU --clock-control none --graph-profiling graph --metrics gpu__time_duration.sum,dram__bytes_read.sum,dram__bytes_write.sum,dram__throughput.avg.pct_of_peak_sustained_elapsed \
    --launch-skip 20 --launch-count 10 --csv python -m warpgran.bench --device cuda --scene dense_pack --steps 30 --warmup 10 --path graph --block 1 \
    > $OUT/dense_ncu.csv 2> $OUT/dense_ncu.err
  tail -3 $OUT/dense_ncu.err | tee -a $S
  python3 - $OUT/dense_ncu.csv <<'PY' 2>&1 | tee -a $S
import csv, sys, collections
rows = [r for r in csv.reader(open(sys.argv[1])) if len(r) > 10]
if not rows:
    sys.exit("dense: ncu wrote no metrics (see dense_ncu.err)")
h = rows[0]; rows = rows[1:]
ki = h.index("Kernel Name") if "Kernel Name" in h else next(i for i, c in enumerate(h) if c.endswith("Name"))
mi, vi = h.index("Metric Name"), h.index("Metric Value")
cnt = collections.Counter(); tot = collections.defaultdict(float); per = collections.defaultdict(lambda: collections.defaultdict(float))
for r in rows:
    v = float(r[vi].replace(",", "")); tot[r[mi]] += v; per[r[ki][:40]][r[mi]] += v; cnt[r[ki][:40]] += r[mi] == "gpu__time_duration.sum"
for k, d in per.items():
    print("dense kernel", k, "launches", cnt[k], {m: round(x, 1) for m, x in d.items()})
print("dense", sum(cnt.values()), "graph launches (one step each) total", dict(tot))
PY
fi
