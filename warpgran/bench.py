"""Benchmarks: particle-steps per second of the thesis' scenes, side by side with LAMMPS.

    python -m warpgran.bench [--scene NAME ...] [--device cpu|cuda] [--steps K]
                             [--precision float64|float32] [--integrator gear3] [--json FILE]
                             [--path auto|graph|fused ...] [--block B]
                             [--fused auto|lane|loop|grid ...] [--fused-block 32 64 ...]
                             [--settle T] [--skin 0.3 0.6 ...] [--workers 1 2 ...]
                             [--lammps] [--lammps-np 1 2] [--cold]
                             [--event-driven [--ed-kn 1.6e6 1e8]]

Scenes:
  long_slope   chapter 6: bumpy floor, L = 1002, N = 1000, sin theta = 0.45 (Table 6.1, dt = 1e-4)
  collisional  chapter 4: bumpy floor, L = 50.1, N = 50, sin theta = 0.45
  phase_batch  1000 replicas of the phase-diagram system (L = 20.04, rho = 1.0) in one batch
  dense_pack   a polydisperse dense gas of 1e6 disks (GPU scale; --n to shrink it)

Every scene starts from its initial condition (or, with ``--settle T``, from the state its own
run reaches at t = T: a developed flow, which rebuilds its lists several times more often than
the first time units from rest; each configuration settles anew), runs ``--warmup`` steps untimed (compile, graph
capture, the first rebuilds; rounded up to whole ``--block``s plus the timed run's remainder,
so that the timed steps only replay captured graphs) and then ``--steps`` timed steps. ``particle_steps_per_s`` counts
flowing disks only (floor disks are not particles here; LAMMPS' floor atoms are not counted
either). With ``--lammps`` the same scene, from the same arrays, runs in LAMMPS
(``apt-get install -y lammps``) in the same process and the ratio is printed.
With ``--event-driven`` the inelastic hard-disk model (``warpgran.event_driven``) runs
the collisional scene and its events per second are printed beside the DEM's wall time for the
same simulated time at each ``--ed-kn`` (CPU).
Numbers are noisy on shared machines: compare ratios from one run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import sys
import tempfile
import time

import numpy as np
import warp as wp

from .devices import describe

SCENES = ("long_slope", "collisional", "phase_batch", "dense_pack")


def build_scene(name: str, seed: int = 0, n: int | None = None, replicas: int = 1):
    """The bench's scene ``name``; ``replicas`` > 1: that many copies (seeds seed, seed + 1, ...)
    in one batch (phase_batch is a batch already: its ``n`` counts replicas)."""
    from . import scene as S

    if replicas > 1 and name != "phase_batch":
        return S.Scene.stack([build_scene(name, seed=seed + r, n=n) for r in range(replicas)])

    if name == "long_slope":  # (n: the same slope with n disks on L = 1.002 n, for scaling)
        n_disks = n or 1000
        return S.slope(n_disks, 0.45, floor="bumpy", n_s=n_disks, seed=seed, name=name)
    if name == "collisional":
        return S.slope(50, 0.45, floor="bumpy", n_s=50, seed=seed, name=name)
    if name == "phase_batch":
        reps = n or 1000
        return S.Scene.stack([S.slope(20, 0.45, floor="bumpy", n_s=20, seed=seed + r) for r in range(reps)])
    if name == "dense_pack":
        n_disks = n or 1_000_000
        side = math.sqrt(n_disks / 0.75)  # ~0.6 packing fraction for diameters in [0.8, 1]
        return S.gas(n_disks, side, side, speed=0.5, diameters=(0.8, 1.0), seed=seed)
    raise SystemExit(f"unknown scene {name!r}: choose from {', '.join(SCENES)}")


def peak_memory_mb(device) -> float:
    if getattr(device, "is_cuda", False):
        import warp as wp

        try:
            return wp.get_mempool_used_mem_high(device) / 2**20
        except Exception:  # noqa: BLE001 - older Warp
            return float("nan")
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run_warpgran(name, device, precision, integrator, steps, warmup, n=None, seed=0, path="auto",
                 block=100, mu=None, tangential=None, fused="auto", fused_block=None, settle=0.0, skin=0.3,
                 workers=1, replicas=1) -> dict:
    import warp as wp

    from .engine import Simulation
    from .material import TABLE_6_1, from_springs

    mat = TABLE_6_1
    if mu is not None:  # the same springs with another friction coefficient (mu = 0: frictionless)
        mat = from_springs(TABLE_6_1.k_n, TABLE_6_1.eta_n, TABLE_6_1.k_t, TABLE_6_1.eta_t, mu)
    sc = build_scene(name, seed=seed, n=n, replicas=replicas)
    t0 = time.perf_counter()
    # speed only: float32 on long boxes is allowed here although its positions cannot resolve a
    # step there (the engine refuses it for real runs, see docs/performance.md)
    from .workers import ReplicaPool

    make = Simulation if workers == 1 else lambda *a, **k: ReplicaPool(*a, workers=workers, **k)
    sim = make(sc, mat, integrator=integrator, dt=1e-4, device=device, precision=precision,
               allow_coarse_float32=True, path=path, block=block, tangential=tangential, fused=fused,
               fused_block=fused_block, skin=skin)
    setup_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    settled = None
    if settle > 0:  # a developed flow: the first time units from rest are colder (fewer rebuilds)
        sim.run(-(-int(round(settle / sim.dt)) // sim.block) * sim.block)
        st = sim.state()
        settled = {k: np.asarray(st[k], float) for k in ("x", "v", "omega")}
        wp.synchronize_device(sim.device)
    settle_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    if warmup > 0:
        # whole blocks and the timed run's remainder: every graph the timed run replays was
        # captured here (a 1000-step graph of the dense pack took as long to capture as its
        # 2000 steps to run: docs/performance.md#host-overheads)
        warmup = -(-warmup // sim.block) * sim.block + steps % sim.block
    sim.run(warmup)
    wp.synchronize_device(sim.device)
    warm_s = time.perf_counter() - t0
    builds0 = sim.n_builds
    cpu0, own0 = sim.cpu_times() if workers > 1 else [time.process_time()], time.process_time()
    t0 = time.perf_counter()
    sim.run(steps, check_every=max(1, steps // sim.block // 10))
    wp.synchronize_device(sim.device)
    wall = time.perf_counter() - t0
    cpu = [b - a for a, b in zip(cpu0, sim.cpu_times() if workers > 1 else [time.process_time()])]
    own = time.process_time() - own0
    n_flow = sc.n
    return {
        "engine": "warpgran",
        "scene": name,
        "device": f"{sim.device} ({describe(sim.device)})",
        "precision": precision,
        "integrator": integrator,
        "path": sim.path + (f":{sim.fused_kernel}" if sim.fused_kernel else ""),
        "fused_block": getattr(sim, "fused_block", None) if sim.fused_kernel in ("lane", "grid") else None,
        "grid_barrier": sim.grid_barrier,
        # blocks of each replica's own thread-block cluster (0: one layout over the launch)
        "grid_cluster": int(getattr(getattr(sim, "launcher", None), "cluster", 0) or 0),
        "tangential": sim.tangential,
        "mu": float(mat.mu),
        "block": sim.block,
        "n_flowing": int(n_flow),
        "n_replicas": int(sc.n_replicas),
        "workers": int(workers),
        # each process's CPU seconds over the timed steps (their sum / wall: the cores kept busy)
        "cpu_s": cpu,
        "parent_cpu_s": own,
        "steps": int(steps),
        "wall_s": wall,
        "steps_per_s": steps / wall,
        "particle_steps_per_s": steps * n_flow / wall,
        "setup_s": setup_s,
        "settle_t": float(settle),
        "skin": float(skin),
        "warmup_steps": int(warmup),
        "warmup_s": warm_s,
        "rebuilds_per_1000_steps": 1000.0 * (sim.n_builds - builds0) / steps,
        "mean_energy": float(np.mean(sim.mean_energy())),
        "peak_mem_mb": peak_memory_mb(sim.device),
        "settle_s": settle_s,
        # the state at the end of the settle (before the warm-up), for LAMMPS to start from too
        # (not in --json)
        "_settled": settled,
    }


def run_lammps_scene(name, steps, warmup, nprocs, seed=0, n=None, settled=None) -> dict:
    """The scene in LAMMPS, from its initial condition or, with ``settled`` (positions,
    velocities and spins of warpgran's run at the end of its ``--settle``), from that developed
    state (LAMMPS' contact history then starts empty)."""
    from . import lammps_ref
    from .material import TABLE_6_1 as m

    sc = build_scene(name, seed=seed, n=n)
    fl = sc.floor.disk_positions()
    pos = sc.x if settled is None else settled["x"]
    x = np.concatenate([pos[:, 0], fl[:, 0]])
    y = np.concatenate([pos[:, 1], fl[:, 1]])
    vel = {}
    if settled is not None:
        zero = np.zeros(len(fl))
        vel = dict(vx=np.concatenate([settled["v"][:, 0], zero]), vy=np.concatenate([settled["v"][:, 1], zero]),
                   omega=np.concatenate([settled["omega"], zero]))
    d = np.concatenate([sc.diameter, np.full(len(fl), sc.floor.diameter)])
    is_floor = np.concatenate([np.zeros(sc.n, bool), np.ones(len(fl), bool)])
    res = lammps_ref.run_lammps(
        x, y, d, is_floor, sc.L, sin_theta=float(sc.gravity[0, 0]), k_n=m.k_n, eta_n=m.eta_n, k_t=m.k_t,
        eta_t=m.eta_t, mu=m.mu, dt=1e-4, steps=steps, nprocs=nprocs, warmup_steps=warmup, **vel,
    )
    return {
        "engine": f"lammps ({nprocs} rank{'s' if nprocs > 1 else ''})",
        "scene": name,
        "device": f"cpu ({describe(wp.get_device('cpu'))})",
        "precision": "float64",
        "integrator": "velocity verlet (nve/sphere)",
        "n_flowing": int(sc.n),
        "steps": int(steps),
        "wall_s": res["wall_s"],
        "steps_per_s": res["steps_per_s"],
        "particle_steps_per_s": res["flowing_disk_steps_per_s"],
        "peak_mem_mb": float("nan"),
    }


def cold_compile_seconds(device: str, precision: str, integrator: str) -> float:
    """Seconds to build the long-slope kernels from an empty kernel cache, in a fresh process."""
    import subprocess

    with tempfile.TemporaryDirectory() as cache:
        code = (
            "import time, warp as wp; wp.config.kernel_cache_dir = %r; wp.config.quiet = True; "
            "from warpgran.bench import build_scene; from warpgran.engine import Simulation; "
            "from warpgran.material import TABLE_6_1; sc = build_scene('long_slope'); t = time.perf_counter(); "
            "Simulation(sc, TABLE_6_1, integrator=%r, device=%r, precision=%r).run(200); "
            "print(time.perf_counter() - t)" % (cache, integrator, device, precision)
        )
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        return float(out.stdout.strip().splitlines()[-1])


def print_table(rows: list[dict]) -> None:
    cols = [("engine", 18), ("scene", 12), ("device", 26), ("precision", 9), ("path", 10), ("tangential", 10),
            ("workers", 7), ("n_flowing", 9),
            ("steps_per_s", 12), ("particle_steps_per_s", 20), ("peak_mem_mb", 11)]
    print("  ".join(f"{c:>{w}}" for c, w in cols))
    for r in rows:
        cells = []
        for c, w in cols:
            v = r.get(c, "")
            if isinstance(v, float):
                v = f"{v:.4g}"
            cells.append(f"{str(v)[:w]:>{w}}")
        print("  ".join(cells))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m warpgran.bench", description=__doc__.split("\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--scene", nargs="+", default=["long_slope", "collisional"], choices=SCENES)
    p.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N")
    p.add_argument("--steps", type=int, default=20000, help="timed steps")
    p.add_argument("--warmup", type=int, default=2000,
                   help="untimed steps first (compile, graph capture; rounded up to whole --block)")
    p.add_argument("--settle", type=float, default=0.0,
                   help="simulated time run before the warm-up, so that a developed flow is timed (the first "
                        "time units from rest rebuild lists less often)")
    p.add_argument("--skin", type=float, nargs="+", default=[0.3],
                   help="Verlet-list skin in diameters (several: side by side; thicker = fewer rebuilds, longer lists)")
    p.add_argument("--precision", default="float64", choices=("float64", "float32"), help="arithmetic")
    p.add_argument("--integrator", default="gear3", choices=("ab2", "gear3", "verlet"), help="time integrator")
    p.add_argument("--path", nargs="+", default=["auto"], choices=("auto", "graph", "fused"),
                   help="engine path(s): several give a side-by-side comparison in one run")
    p.add_argument("--block", type=int, default=100, help="steps per graph replay / fused launch")
    p.add_argument("--fused", nargs="+", default=["auto"], choices=("auto", "lane", "loop", "grid"),
                   help="fused kernel(s) for path fused: lane (one thread per disk, CUDA), grid (lane with a "
                        "barrier over thread blocks: one large system on several SMs, CUDA) or loop")
    p.add_argument("--fused-block", type=int, nargs="+", default=[None],
                   help="threads per block of the lane or grid kernel (several: side by side)")
    p.add_argument("--workers", type=int, nargs="+", default=[1],
                   help="worker processes sharing a batch's replicas (warpgran.workers; several: side by side)")
    p.add_argument("--mu", type=float, default=None, help="friction coefficient (default Table 6.1's 0.5)")
    p.add_argument("--tangential", nargs="+", default=["auto"], choices=("auto", "on"),
                   help="auto: as the material decides (off for mu = 0); on: force the general build. "
                        "Both: what the no-tangential/no-spin specialisation saves, side by side")
    p.add_argument("--n", type=int, default=None,
                   help="disks (dense_pack, long_slope: the same slope on L = 1.002 n) or replicas (phase_batch)")
    p.add_argument("--replicas", type=int, default=1,
                   help="copies of the scene in one batch (long_slope, collisional, dense_pack; seeds 0, 1, ...): "
                        "steps/s is then each replica's rate")
    p.add_argument("--json", default=None, help="write the records to this file")
    p.add_argument("--lammps", action="store_true", help="also run long_slope/collisional in LAMMPS")
    p.add_argument("--lammps-np", type=int, nargs="+", default=[1, 2])
    p.add_argument("--cold", action="store_true", help="also time a cold kernel compile (fresh cache)")
    p.add_argument("--event-driven", action="store_true",
                   help="also benchmark the event-driven hard-disk engine against the DEM (collisional scene, CPU)")
    p.add_argument("--ed-kn", type=float, nargs="+", default=[1.6e6, 1e8], help="DEM stiffnesses to compare with")
    p.add_argument("--ed-t", type=float, default=200.0, help="simulated time of the event-driven run")
    a = p.parse_args(argv)
    if a.n is not None and a.n < 1:
        p.error(f"--n = {a.n} is invalid: allowed range is --n >= 1")
    if min(a.skin) <= 0:
        p.error(f"--skin = {min(a.skin)} is invalid: allowed range is --skin > 0")
    if min(a.workers) < 1:
        p.error(f"--workers = {min(a.workers)} is invalid: allowed range is --workers >= 1")
    if a.replicas < 1:
        p.error(f"--replicas = {a.replicas} is invalid: allowed range is --replicas >= 1")
    if a.settle < 0:
        p.error(f"--settle = {a.settle} is invalid: allowed range is --settle >= 0")
    if a.steps < 1 or a.warmup < 0:
        p.error(f"--steps = {a.steps}, --warmup = {a.warmup} are invalid: allowed --steps >= 1, --warmup >= 0")

    rows = []
    for name in a.scene:
        combos = [(p_, t_, f_, b_, s_, w_) for p_ in a.path for t_ in a.tangential
                  for f_ in (a.fused if p_ != "graph" else ["auto"])
                  for b_ in (a.fused_block if p_ != "graph" and f_ != "loop" else [None]) for s_ in a.skin
                  for w_ in a.workers]
        for path, tang, fz, fb, skin, nw in combos:
            r = run_warpgran(name, a.device, a.precision, a.integrator, a.steps, a.warmup, n=a.n, path=path,
                             block=a.block, mu=a.mu, tangential=None if tang == "auto" else True, fused=fz,
                             fused_block=fb, settle=a.settle, skin=skin, workers=nw, replicas=a.replicas)
            if nw > 1 or len(a.workers) > 1:
                one = next((q for q in rows if q["scene"] == name and q.get("workers") == 1), None)
                # by CPU time: the speed-up were every process on a core of its own (load-independent)
                ratio = (f", x{r['steps_per_s'] / one['steps_per_s']:.2f} of 1 worker (x{one['cpu_s'][0] / max(r['cpu_s']):.2f}"
                         " by CPU time)" if one and nw > 1 else "")
                print(f"# {name}: {nw} worker(s): {r['steps_per_s']:.3g} steps/s, {r['particle_steps_per_s']:.3g} "
                      f"particle-steps/s{ratio}; CPU s per process {', '.join(f'{c:.2f}' for c in r['cpu_s'])} "
                      f"(parent {r['parent_cpu_s']:.2f}) in {r['wall_s']:.2f} s wall, set-up {r['setup_s']:.1f} s; load average {os.getloadavg()[0]:.1f}", flush=True)
            rows.append(r)
            blk = f", block {r['fused_block']}" if r.get("fused_block") else ""
            blk += f", {r['grid_barrier']} barrier" if r.get("grid_barrier") else ""
            blk += f" per replica ({r['grid_cluster']} blocks each)" if r.get("grid_cluster") else ""
            blk += f", {r['n_replicas']} replicas" if a.replicas > 1 else ""
            blk += f", skin {skin:g}" if len(a.skin) > 1 else ""
            print(f"# {name}{f' (from t = {a.settle:g})' if a.settle else ''}: {r['particle_steps_per_s']:.3g} particle-steps/s, {r['steps_per_s']:.3g} steps/s on "
                  f"{r['device']} ({r['path']} path{blk}, {r['rebuilds_per_1000_steps']:.3g} rebuilds per 1000 steps)",
                  flush=True)
        if a.lammps and name in ("long_slope", "collisional"):
            for nproc in a.lammps_np:
                lr = run_lammps_scene(name, a.steps, a.warmup, nproc, n=a.n if name == "long_slope" else None,
                                      settled=r["_settled"])
                lr["settle_t"] = float(a.settle)
                lr["ratio_warpgran_over_this"] = r["particle_steps_per_s"] / lr["particle_steps_per_s"]
                rows.append(lr)
                print(f"# {name}: LAMMPS {nproc} rank(s) {lr['particle_steps_per_s']:.3g}; "
                      f"warpgran / LAMMPS = {lr['ratio_warpgran_over_this']:.2f}", flush=True)
    if a.event_driven:
        from .event_driven import benchmark

        for k_n in a.ed_kn:
            r = benchmark(t_sim=a.ed_t, k_n=k_n)
            r["engine"] = "event_driven"
            r["steps_per_s"] = float("nan")
            r["particle_steps_per_s"] = float("nan")
            rows.append(r)
            dem_s = r.get("dem_wall_s_for_t_sim", float("nan"))
            print(f"# event-driven: {r['ed_events_per_s']:.3g} events/s, {a.ed_t:g} time units in "
                  f"{r['ed_wall_s']:.3g} s; DEM at k_n = {k_n:.3g}: {dem_s:.3g} s "
                  f"(x{dem_s / r['ed_wall_s']:.3g})", flush=True)
    if a.cold:
        c = cold_compile_seconds(a.device, a.precision, a.integrator)
        print(f"# cold kernel compile + first 200 steps (long_slope, {a.device}, {a.precision}): {c:.1f} s")
        for r in rows:
            r["cold_compile_s"] = c
    for r in rows:
        r.pop("_settled", None)
    print_table(rows)
    if a.json:
        os.makedirs(os.path.dirname(os.path.abspath(a.json)), exist_ok=True)
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
