#!/usr/bin/env bash
# GPU session: the thesis-scale phase diagram (figure 6.3: 9 x 7 points x 10 trials, L = 20.04,
# t <= 20000, one batch of 630 replicas on the fused path; decided trials frozen), cut at PD_S
# seconds. Brings back phase.tgz (figure, table, metrics, energies, log).
set -uo pipefail
source .devwarp/b/warp-env.sh || exit 1
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site2 .whl/*.whl || exit 1
export PYTHONPATH=$PWD:/tmp/site2:$PWD/.whl/pure:${PYTHONPATH:-} PYTHONUNBUFFERED=1
mkdir -p /tmp/phase_out
pack() {
  python - <<'PY'
import json, os, numpy as np, zarr
d = "/tmp/phase"
try:
    g = zarr.open_group(os.path.join(d, "run.zarr"), mode="r")
    np.savez_compressed("/tmp/phase_out/energy.npz", time=g["time"][:], energy=g["energy"][:], step=g["step"][:])
    json.dump(dict(g.attrs), open("/tmp/phase_out/attrs.json", "w"), default=str)
except Exception as exc:
    print("no store:", exc)
PY
  cp /tmp/phase/*.png /tmp/phase/*.csv /tmp/phase/metrics.json /tmp/phase_out/ 2>/dev/null
  tar -C /tmp -czf $OUT/phase.tgz phase_out; ls -la $OUT
}
trap pack EXIT
SECONDS=0
timeout -s INT ${PD_S:-540} python -m warpgran +experiment=phase_diagram scale=thesis run.block=1000 output.progress=log \
    output.log_every_s=30 hydra.run.dir=/tmp/phase 2>&1 | tail -40 | tee /tmp/phase_out/phase.log
echo "phase diagram: $SECONDS s" | tee -a /tmp/phase_out/phase.log
