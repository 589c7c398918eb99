"""The registry of experiments: ``python -m warpgran.registry`` lists them with their scales and
estimated cost.

An experiment is a file ``conf/experiment/NAME.yaml`` (``# @package _global_``) that selects
and overrides the config groups and declares ``experiment.name``, ``.description``, ``.thesis``
(the section or figure it reproduces), ``.analysis`` (what it writes, see
:mod:`warpgran.analysis`) and ``scales`` (ci: seconds on a CPU; quick: minutes on a CPU;
thesis: the thesis' own sizes and times, for a GPU), chosen with ``scale=ci|quick|thesis``.
"""

from __future__ import annotations

import dataclasses
import os
import sys

CONF_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "conf")
SCALES = ("ci", "quick", "thesis")

# rough rates for the estimate (docs/performance.md): steps/s are launch-bound for small systems.
# CPU, one core, session 5 (native loops, fused path up to 4096 disks): 0.9-1.2e6 steps/s for 50
# disks, 6.5-6.9e7 particle-steps/s for the 1000-disk slope on an idle core (Gear3); taken lower
# for a busy machine
CPU_STEPS_PER_S, CPU_PARTICLE_STEPS_PER_S = 6e5, 4e7
GPU_STEPS_PER_S, GPU_PARTICLE_STEPS_PER_S = 6e4, 4e9  # the graph path (NVIDIA H100)
# the fused path (replicas of <= Simulation.FUSED_MAX_N["cuda"] disks): 2.6e5 steps/s for one
# 50-disk system, 1.2e5 for the 630-replica phase diagram (H100)
GPU_FUSED_STEPS_PER_S, GPU_FUSED_PARTICLE_STEPS_PER_S = 1.2e5, 4.4e9
# the grid kernel (larger systems of <= Simulation.GRID_MAX_N disks, session 6): 1.6-1.7e5 steps/s
# for the 1000-disk slope early, 7.5-8e4 once it clusters (the thesis run: 5e7 steps in 623 s),
# 1.1e5 at 16000 disks (H100)
GPU_GRID_STEPS_PER_S, GPU_GRID_PARTICLE_STEPS_PER_S = 8e4, 1.8e9


@dataclasses.dataclass
class Entry:
    name: str
    description: str
    thesis: str
    analysis: str
    scales: dict  # scale -> {"disks", "steps", "t_end", "dt", "cpu_s", "gpu_s"}


def names() -> list[str]:
    d = os.path.join(CONF_DIR, "experiment")
    return sorted(f[:-5] for f in os.listdir(d) if f.endswith(".yaml"))


def compose(name: str | None, overrides: list[str] = ()):
    """Compose conf/ for an experiment (as the command line would), without running it."""
    from hydra import compose as hcompose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from .config import register_configs

    register_configs()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
        ov = ([f"+experiment={name}"] if name else []) + list(overrides)
        cfg = hcompose(config_name="config", overrides=ov)
        cfg.overrides = ([f"+experiment={name}"] if name else []) + list(overrides)  # as the CLI records them
        return cfg


def estimate(cfg) -> dict:
    from . import config as C
    from .engine import thesis_dt

    cfg = C.apply_scale(cfg)
    scene, mat, kw = C.build(cfg)
    if C.engine_of(cfg) == "event_driven":  # docs/event_driven.md: 5 - 130 events per disk and time unit, 5e4 events/s
        cpu = float(cfg.run.t_end) * scene.n * 1e2 / 5e4
        return {"disks": scene.n, "steps": 0, "t_end": float(cfg.run.t_end), "dt": None, "cpu_s": cpu, "gpu_s": cpu,
                "device": "cpu", "engine": "event_driven"}
    dt = kw["dt"] if kw["dt"] is not None else thesis_dt(mat)
    steps = int(round(cfg.run.t_end / dt))
    n = scene.n
    cpu = steps / min(CPU_STEPS_PER_S, CPU_PARTICLE_STEPS_PER_S / n)
    from .engine import Simulation

    if int(scene.counts().max()) <= Simulation.FUSED_MAX_N["cuda"]:
        gpu = steps / min(GPU_FUSED_STEPS_PER_S, GPU_FUSED_PARTICLE_STEPS_PER_S / n)
    elif n <= Simulation.GRID_MAX_N:
        gpu = steps / min(GPU_GRID_STEPS_PER_S, GPU_GRID_PARTICLE_STEPS_PER_S / n)
    else:
        gpu = steps / min(GPU_STEPS_PER_S, GPU_PARTICLE_STEPS_PER_S / n)
    hint = (cfg.experiment.get("params") or {}).get("cpu_s_estimate")
    if hint is not None:  # an analysis that does its own runs (accuracy_vs_cost) states its cost
        cpu = gpu = float(hint)
    return {"disks": n, "steps": steps, "t_end": float(cfg.run.t_end), "dt": dt, "cpu_s": cpu, "gpu_s": gpu,
            "device": cfg.run.device, "own_runs": hint is not None}


def entries() -> list[Entry]:
    out = []
    for name in names():
        scales = {}
        for s in SCALES:
            cfg = compose(name, [f"scale={s}"])
            scales[s] = estimate(cfg)
        e = cfg.experiment
        out.append(Entry(name=name, description=e.description, thesis=e.thesis, analysis=e.analysis, scales=scales))
    return out


def _fmt_s(s: float) -> str:
    if s < 120:
        return f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.0f} min"
    return f"{s / 3600:.1f} h"


def main() -> int:
    for e in entries():
        print(f"{e.name}: {e.description}")
        print(f"    reproduces: {e.thesis}; analysis: {e.analysis}")
        for s, d in e.scales.items():
            if d.get("own_runs"):  # the configured system is a placeholder: the analysis runs its own
                print(f"    scale={s:<6} the analysis runs its own systems: ~{_fmt_s(d['cpu_s'])} on a CPU core")
                continue
            what = f"{d['disks']:>6} disk{'s' if d['disks'] != 1 else ' '}"
            print(f"    scale={s:<6} {what}, t_end = {d['t_end']:<7g} {d['steps']:>11,} steps"
                  f"  ~{_fmt_s(d['cpu_s'])} on a CPU core, ~{_fmt_s(d['gpu_s'])} on an H100/H200")
    return 0


if __name__ == "__main__":
    sys.exit(main())
