#!/usr/bin/env bash
# GPU sessions 3-7 (issue 4's lane and grid kernels, issue 6's thesis runs). Carries .devwarp/b and
# .whl (part a staged into /tmp/stage by the previous call); optionally outputs/gpu/phase.tgz
# (a run to resume when the machine is fresh).
#   MODE=full    lane-kernel checks, the benchmark (loop vs lane, block sizes; graph vs lane on the
#                long slope), then the phase diagram with the fastest fused kernel, cut at PD_S s
#   MODE=phase   resume the phase diagram (from /tmp/phase if this machine still has it, else
#                from the carried phase.tgz), cut at PD_S s
#   MODE=cluster the long slope, 8 seeds as replicas (graph path; CLPATH="run.path=fused run.fused=lane" to try the lane kernel), CL_S s
#   MODE=cluster1 issue 6's figures 6.4-6.5 on the GPU: one thesis-scale long slope to t = 5000 with
#                snapshots every 500 (0, 1500, 5000 among them), graph path, CL_S s; resumes from
#                /tmp/cluster1 on a warm machine (or a carried outputs/gpu/cluster1.tgz)
#   MODE=grid    session 6: the grid kernel's checks (grid = loop bit for bit), the long slope on the
#                graph path against the grid kernel at 4 block sizes, phase_batch loop vs grid, the
#                other GPU checks; then, with MODE2=cluster1, the clustering run on the fastest
#                grid block (CLPATH is set from the benchmark)
#   MODE=settle  session 8: the long slope from a developed flow (bench --settle), the skin's
#                trade on the grid kernel, the graph path beside it
#   MODE=floor   session 9: scripts/step_floor.py (then MODE2)
#   MODE=ab      this tree's kernels against older copies' (AB_TREES="ab_old .": untracked
#                directories, each with its warpgran/), the small scenes and dense_pack, twice,
#                the GPU checks between
#   MODE=bench   the GPU checks (all PASS or it stops), the three small scenes on the automatic
#                paths and beside the graph path; MODE2=onset then runs eight more long-slope
#                seeds (20-27) to t = 3000 on the grid kernel for the rest of the call (or
#                MODE2=cluster1, phase, cluster: that mode)
# EXTRA="..." adds overrides to the runs (a CPU dry run of the logic: EXTRA="run.device=cpu run.t_end=1").
# Brings back $OUT/s6/* (logs, JSON) and $OUT/phase.tgz / $OUT/cluster.tgz (run dirs).
set -uo pipefail
SECONDS=0
source .devwarp/b/warp-env.sh || exit 1
# the wheels and a run to resume come carried (.whl, outputs/gpu/*.tgz) or staged by the first call
# into /tmp/stage (mkdir -p /tmp/stage/whl; cp -r .whl/* /tmp/stage/whl; cp outputs/gpu/*.tgz /tmp/stage)
WHL=.whl; [ -d $WHL ] || WHL=/tmp/stage/whl
for f in phase cluster cluster1; do [ -f outputs/gpu/$f.tgz ] || [ ! -f /tmp/stage/$f.tgz ] || { mkdir -p outputs/gpu; cp /tmp/stage/$f.tgz outputs/gpu/; }; done
python3 -c "import zarr, hydra, numcodecs" 2>/dev/null || [ -d /tmp/site2/zarr ] || python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
    --target /tmp/site2 $WHL/*.whl || exit 1
WHL=$(cd $WHL && pwd)
export PYTHONPATH=$PWD:/tmp/site2:$WHL/pure:${PYTHONPATH:-} PYTHONUNBUFFERED=1
S=$OUT/s6; mkdir -p $S
MODE=${MODE:-full}
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee -a $S/gpu.txt
echo "setup: $SECONDS s"
FZ="run.fused=auto"
if [ "$MODE" = grid ]; then
  python scripts/gpu_check.py --lane-only 2>&1 | tee $S/grid_check.txt
  echo "grid checks: $SECONDS s"
  B="python -m warpgran.bench --device cuda --steps 20000 --warmup 2000 --block 1000"
  if grep -q FAIL $S/grid_check.txt; then
    echo "grid checks failed: benchmark of the old paths only"
    $B --scene long_slope --path graph --json $S/bench_long.json 2>&1 | grep "^#"
  else
    $B --scene long_slope --path graph fused --fused grid --fused-block 32 64 128 256 --json $S/bench_long.json 2>&1 | grep "^#"
    GB=$(python - <<'PY'
import json, os
rows = [r for r in json.load(open(os.environ["OUT"] + "/s6/bench_long.json")) if "grid" in r["path"]]
print(max(rows, key=lambda r: r["steps_per_s"])["fused_block"] if rows else "")
PY
)
    echo "fastest grid block: $GB"
    [ -n "$GB" ] && CLPATH="run.path=fused run.fused=grid run.fused_block=$GB"
    $B --scene long_slope --integrator verlet --path graph fused --fused grid --fused-block ${GB:-64} --json $S/bench_long_verlet.json 2>&1 | grep "^#"
    $B --scene phase_batch --path fused --fused loop grid --fused-block 192 256 --json $S/bench_phase.json 2>&1 | grep "^#"
  fi
  $B --scene collisional --path graph fused --json $S/bench_coll.json 2>&1 | grep "^#"
  echo "bench: $SECONDS s"
  python scripts/gpu_check.py 2>&1 | tee $S/check.txt | grep -c PASS
  grep FAIL $S/check.txt
  echo "checks: $SECONDS s"
  MODE=${MODE2:-none}
fi
if [ "$MODE" = bench ]; then
  python scripts/gpu_check.py 2>&1 | tee $S/check.txt | grep -c PASS
  if grep -q FAIL $S/check.txt; then grep FAIL $S/check.txt; echo "GPU checks failed: stopping before any long run"; exit 1; fi
  echo "checks: $SECONDS s"
  B="python -m warpgran.bench --device cuda --steps 20000 --warmup 2000 --block 1000"
  $B --scene long_slope collisional phase_batch --json $S/bench_auto.json 2>&1 | grep "^#"  # grid / loop / loop
  $B --scene long_slope collisional --path graph --json $S/bench_graph.json 2>&1 | grep "^#"
  echo "bench: $SECONDS s"
  MODE=${MODE2:-none}
fi
if [ "$MODE" = ab ]; then
  # session 7: the kernels of older copies (AB_TREES: untracked directories, each holding its
  # warpgran/) against this tree's (.), side by side in one call, twice; the GPU checks of
  # this tree between
  AB_TREES=${AB_TREES:-ab_old .}
  B="python -m warpgran.bench --device cuda --block 1000"
  ab_bench() {  # ab_bench TREE TAG
    ( cd $1 && export PYTHONPATH=$PWD:$PYTHONPATH && \
      $B --steps 20000 --warmup 2000 --scene long_slope collisional phase_batch --json $S/ab_$2.json 2>&1 | grep "^#" && \
      python -m warpgran.bench --device cuda --steps 2000 --warmup 200 --scene dense_pack --json $S/ab_dense_$2.json 2>&1 | grep "^#" )
  }
  for t in $AB_TREES; do echo "== $t"; ab_bench $t $(basename $(cd $t && pwd))_1; echo "$t: $SECONDS s"; done
  if [ "${AB_CHECK:-1}" = 1 ]; then
    python scripts/gpu_check.py ${AB_CHECK_ARGS:-} 2>&1 | tee $S/check.txt | grep -c PASS
    grep FAIL $S/check.txt
    echo "checks: $SECONDS s"
  fi
  if [ "${AB_ROUNDS:-2}" -ge 2 ] && [ $SECONDS -lt 380 ]; then
    for t in $AB_TREES; do echo "== $t"; ab_bench $t $(basename $(cd $t && pwd))_2; echo "$t: $SECONDS s"; done
  fi
  echo "ab: $SECONDS s"
  MODE=${MODE2:-none}
fi
if [ "$MODE" = floor ]; then
  # session 9: the least a grid-kernel step can cost (barrier, publish, partners' reads, math)
  python scripts/step_floor.py 2>&1 | tee $S/step_floor.txt
  echo "floor: $SECONDS s"
  MODE=${MODE2:-none}
fi
if [ "$MODE" = settle ]; then
  # session 8: the long slope in a developed flow (from t = 300; the bench's default times the
  # first time units from rest, with ~8x fewer list rebuilds), the skin's trade on the grid
  # kernel, the graph path beside it, and the clustered state's speed (8 replicas, t = 3000 run)
  B="python -m warpgran.bench --device cuda --block 1000 --steps 50000 --warmup 2000 --scene long_slope"
  $B --json $S/settle0.json 2>&1 | grep "^#"
  $B --settle ${SETTLE_T:-300} --skin ${SKINS:-0.3 0.45 0.6 0.2} --json $S/settle_skin.json 2>&1 | grep "^#"
  if [ -z "${SETTLE_LITE:-}" ]; then  # (SETTLE_LITE=1: the grid kernel's skins only, for a short call)
    $B --settle ${SETTLE_T:-300} --path graph --json $S/settle_graph.json 2>&1 | grep "^#"
    $B --settle ${SETTLE_T:-300} --n 2000 --json $S/settle_2000.json 2>&1 | grep "^#"
  fi
  echo "settle: $SECONDS s"
  MODE=${MODE2:-none}
fi
if [ "$MODE" = full ]; then
  python scripts/gpu_check.py --lane-only 2>&1 | tee $S/lane_check.txt
  if grep -q FAIL $S/lane_check.txt; then echo "lane checks failed: the phase diagram runs on the loop kernel"; FZ="run.fused=loop"; CLPATH="run.path=graph"; fi
  echo "checks: $SECONDS s"
  B="python -m warpgran.bench --device cuda --steps 20000 --warmup 2000 --block 1000"
  $B --scene phase_batch --path fused --fused loop lane --fused-block 32 64 --json $S/bench_phase.json 2>&1 | grep "^#"
  $B --scene collisional --path graph fused --fused loop lane --json $S/bench_coll.json 2>&1 | grep "^#"
  $B --scene long_slope --path graph fused --fused lane --json $S/bench_long.json 2>&1 | grep "^#"
  echo "bench: $SECONDS s"
  if [ "$FZ" = "run.fused=auto" ]; then
    FZ=$(python - <<'PY'
import json, os
rows = json.load(open(os.environ["OUT"] + "/s6/bench_phase.json"))
best = max(rows, key=lambda r: r["particle_steps_per_s"])
k = best["path"].split(":")[-1]
print(f"run.fused={k}" + (f" run.fused_block={best['fused_block']}" if k == "lane" else ""))
PY
)
  fi
  echo "phase diagram with: $FZ" | tee -a $S/phase.log
  # the phase diagram needs 2e8 steps: if this call and one more cannot finish it, run the
  # clustering batch instead (8 seeds, to the t_end the lane kernel's long-slope speed allows)
  CHOICE=$(python - <<'PY'
import json, os, time
d = os.environ["OUT"] + "/s6/"
ph = max(r["steps_per_s"] for r in json.load(open(d + "bench_phase.json")))
lo = [r["steps_per_s"] for r in json.load(open(d + "bench_long.json")) if "lane" in r["path"]]
need = 2e8 / ph
print("phase" if need < 850 else "cluster", int(need), int(lo[0]) if lo else 0)
PY
)
  echo "choice (mode, phase diagram s, long-slope lane steps/s): $CHOICE" | tee -a $S/phase.log
  set -- ${CHOICE:-phase 0 0}
  if [ "$1" = cluster ]; then MODE=cluster; LSPS=$3; fi
fi
# run_resumable NAME LIMIT_S FRESH_ARGS [TAR_OPTS]: run /tmp/NAME for at most LIMIT_S seconds,
# resuming it from /tmp/NAME (this warm machine) or a carried outputs/gpu/NAME.tgz, else starting
# FRESH_ARGS; packs /tmp/NAME into $OUT/NAME.tgz on exit (also when cut by the time limit)
run_resumable() {
  local name=$1 limit=$2 fresh=$3 taropts=${4:-} args
  trap "[ -d /tmp/$name ] && tar -C /tmp -czf $OUT/$name.tgz $taropts $name; ls -la $OUT" EXIT
  if [ -f /tmp/$name/checkpoint.npz ]; then args="resume=/tmp/$name"
  elif [ -f outputs/gpu/$name.tgz ]; then tar -C /tmp -xzf outputs/gpu/$name.tgz; args="resume=/tmp/$name"
  else args=$fresh
  fi
  [ "$limit" -ge 30 ] || { echo "no time left for $name ($limit s)"; exit 0; }
  local t0=$SECONDS
  echo "$name for $limit s: $args" | tee -a $S/$name.log
  timeout -k 20 -s INT $limit python -m warpgran $args ${EXTRA:-} output.progress=log output.log_every_s=30 \
      hydra.run.dir=/tmp/$name 2>&1 | tail -30 | tee -a $S/$name.log
  echo "$name ($args): $((SECONDS - t0)) s" | tee -a $S/$name.log
}
if [ "$MODE" = full ] || [ "$MODE" = phase ]; then
  run_resumable phase "${PD_S:-$((560 - SECONDS))}" "+experiment=phase_diagram scale=thesis run.block=1000 $FZ"
fi
if [ "$MODE" = cluster ]; then
  TE=5000
  if [ -n "${LSPS:-}" ] && [ "$LSPS" -gt 0 ]; then TE=$(( (560 - SECONDS) * LSPS / 10000 * 85 / 100 )); [ $TE -gt 5000 ] && TE=5000; fi
  run_resumable cluster "${CL_S:-$((560 - SECONDS))}" \
    "+experiment=clustering scale=thesis run.t_end=$TE run.replicas=8 ${CLPATH:-run.path=graph} run.block=1000 output.snapshot_every=0 experiment.analysis=none" \
    "--exclude=*.zarr/snapshots*"
fi
if [ "$MODE" = onset ]; then
  # eight more long-slope seeds (20-27) as one batch on the grid kernel, to t = 3000 or the
  # call's end (docs/results.md, the onset statistics; resumable)
  run_resumable onset "${CL_S:-$((560 - SECONDS))}" \
    "+experiment=clustering scale=thesis run.seed=20 run.replicas=8 run.t_end=3000 run.block=1000 output.snapshot_every=0 experiment.analysis=none" \
    "--exclude=*.zarr/snapshots*"
fi
if [ "$MODE" = cluster1 ]; then
  run_resumable cluster1 "${CL_S:-$((560 - SECONDS))}" \
    "+experiment=clustering scale=thesis ${CLPATH:-run.path=graph} run.block=1000 output.snapshot_every=500"
fi
