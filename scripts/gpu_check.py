"""Physics checks on a CUDA device (the GPU machine has no CPU compiler for Warp).

Run: python scripts/gpu_check.py [--device cuda:0]. Prints one line per check and exits 1 on failure.
The same checks run on the CPU in tests/; here they guard the CUDA code path.
"""

import argparse
import sys

import numpy as np

from warpgran import material as M
from warpgran import scene as S
from warpgran.engine import Simulation


def _same(a, b):
    worst = 0.0
    for key in ("x", "v", "omega"):
        worst = max(worst, float(np.abs(a.state()[key] - b.state()[key]).max()))
    oa, ob = a.observables(), b.observables()
    counts = all(np.array_equal(getattr(oa, f), getattr(ob, f))
                 for f in ("steps_pp", "steps_floor", "steps_multi", "begun_pp", "begun_floor"))
    return worst, counts and a.n_builds == b.n_builds


def _frozen_check(dev, report, fused, block, layout) -> bool:
    """Three 20-disk replicas; replica 1 frozen after 500 steps must not move while the others do."""
    scenes = [S.slope(20, 0.45, floor="bumpy", n_s=20, seed=sd) for sd in (0, 1, 2)]
    b = Simulation(S.Scene.stack(scenes), M.TABLE_6_1, integrator="gear3", device=dev, path="fused", fused=fused,
                   fused_block=block)
    b.run(500)
    x0 = b.state()["x"]
    b.set_active([True, False, True])
    b.run(1000)
    x1 = b.state()["x"]
    sel = b.scene.replica == 1
    ok = np.array_equal(x0[sel], x1[sel]) and not np.array_equal(x0[~sel], x1[~sel])
    report(f"frozen replica stays put ({fused}, {layout})", ok, "replica 1 frozen")
    return ok


def lane_checks(dev, report) -> bool:
    """The lane-per-disk kernel (barriers, double buffer, packing) against the loop kernel on CUDA:
    the CPU tests run it one step per launch, only a GPU runs a block of steps in lock-step."""
    mat = M.TABLE_6_1
    good = True
    sc = S.Scene.stack([S.slope(nn, 0.45, floor="bumpy", n_s=20, seed=s) for s, nn in enumerate((20, 12, 25, 20))])
    for integ in ("ab2", "gear3", "verlet"):
        for blk in (None, 64):
            runs = []
            for fz in ("loop", "lane"):
                s_ = Simulation(sc, mat, integrator=integ, dt=1e-4, device=dev, path="fused", fused=fz, skin=0.05,
                                fused_block=blk if fz == "lane" else None, block=1000)
                s_.run(20000)
                runs.append(s_)
            worst, counts = _same(*runs)
            ok = worst == 0.0 and counts
            good &= ok
            report(f"lane = loop, 4 replicas, thin skin ({integ}, block {runs[1].fused_block}, {runs[1].n_blocks} blocks)",
                   ok, f"max diff {worst:.2e}, counters equal {counts}, builds {runs[0].n_builds}")
    sc = S.slope(1000, 0.45, floor="bumpy", n_s=1000, seed=0)
    runs = []
    for fz in ("loop", "lane"):
        s_ = Simulation(sc, mat, integrator="gear3", dt=1e-4, device=dev, path="fused", fused=fz, block=1000)
        s_.run(20000)
        runs.append(s_)
    worst, counts = _same(*runs)
    ok = worst == 0.0 and counts
    good &= ok
    report("lane = loop, long slope N = 1000 (block 1024, gear3)", ok,
           f"max diff {worst:.2e}, E(t=2) = {runs[1].mean_energy()[0]:.4f} (CPU graph: 1.1642)")
    good &= _frozen_check(dev, report, "lane", 64, "3 replicas in one block")
    return good


def grid_checks(dev, report) -> bool:
    """The grid kernel (the lane kernel with a barrier over all thread blocks) against the loop
    kernel on CUDA: replicas straddling blocks, one 1000-disk system on 8-32 blocks, frozen
    replicas. Bit for bit, or the barrier lets a block read a half-written step."""
    mat = M.TABLE_6_1
    good = True
    sc = S.Scene.stack([S.slope(nn, 0.45, floor="bumpy", n_s=20, seed=s) for s, nn in enumerate((20, 12, 25, 20))])
    for integ in ("ab2", "gear3", "verlet"):
        runs = []
        for fz in ("loop", "grid"):
            s_ = Simulation(sc, mat, integrator=integ, dt=1e-4, device=dev, path="fused", fused=fz, skin=0.05,
                            fused_block=32 if fz == "grid" else None, block=1000)
            s_.run(20000)
            runs.append(s_)
        worst, counts = _same(*runs)
        ok = worst == 0.0 and counts
        good &= ok
        report(f"grid = loop, 4 replicas across 3 blocks of 32, thin skin ({integ}, {runs[1].grid_barrier} barrier)", ok,
               f"max diff {worst:.2e}, counters equal {counts}, builds {runs[0].n_builds}")
    sc = S.slope(1000, 0.45, floor="bumpy", n_s=1000, seed=0)
    ref = Simulation(sc, mat, integrator="gear3", dt=1e-4, device=dev, path="fused", fused="loop", block=1000)
    ref.run(20000)
    for blk in (32, 128):
        s_ = Simulation(sc, mat, integrator="gear3", dt=1e-4, device=dev, path="fused", fused="grid",
                        fused_block=blk, block=1000)
        s_.run(20000)
        worst, counts = _same(ref, s_)
        ok = worst == 0.0 and counts
        good &= ok
        report(f"grid = loop, long slope N = 1000 (gear3, block {blk}, {s_.n_blocks} blocks, {s_.grid_barrier} barrier)", ok,
               f"max diff {worst:.2e}, counters equal {counts}, E(t=2) = {s_.mean_energy()[0]:.4f} (CPU graph: 1.1642)")
    good &= _frozen_check(dev, report, "grid", 32, "3 replicas across 2 blocks")
    return good


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--device", default="cuda")
    p.add_argument("--lane-only", action="store_true", help="only the lane- and grid-kernel checks")
    dev = p.parse_args().device
    ok = True

    def report(name, good, detail):
        nonlocal ok
        ok &= bool(good)
        print(f"{'PASS' if good else 'FAIL'}  {name}: {detail}", flush=True)

    mat = M.TABLE_6_1
    if not grid_checks(dev, report):
        return 1
    if not lane_checks(dev, report):
        return 1
    if "--lane-only" in sys.argv:
        return 0
    for integ in ("ab2", "gear3", "verlet"):
        for prec in ("float64", "float32"):
            sc = S.binary_collision(v_rel=1.0, gap=0.0123)
            sim = Simulation(sc, mat, integrator=integ, dt=mat.tau_c / 100, device=dev, precision=prec)
            sim.run(300)
            v = sim.state()["v"]
            e = v[1, 0] - v[0, 0]
            tol = 7e-3 if prec == "float64" else 1e-2
            report(f"head-on e_n {integ} {prec}", abs(e / mat.e_n - 1) < tol, f"e_n = {e:.6f} (eq. 3.19: {mat.e_n:.6f})")

    sc = S.ball_on_floor(v0=1.0, floor="bumpy", g=0.0)
    sim = Simulation(sc, mat, integrator="gear3", device=dev)
    sim.run(400)
    vy = sim.state()["v"][0, 1]
    report("floor disk e_w gear3", abs(vy / mat.wall().e - 1) < 5e-3, f"{vy:.6f} vs {mat.wall().e:.6f}")

    scenes = [S.slope(20, st, floor="bumpy", n_s=20, seed=sd) for st, sd in ((0.45, 0), (0.3, 1), (0.45, 2))]
    batch = Simulation(S.Scene.stack(scenes), mat, integrator="gear3", device=dev)
    batch.run(2000)
    worst = 0.0
    for r, sc in enumerate(scenes):
        single = Simulation(sc, mat, integrator="gear3", device=dev)
        single.run(2000)
        sel = batch.scene.replica == r
        worst = max(worst, np.abs(batch.state()["x"][sel] - single.state()["x"]).max())
    # GPU: neighbour order comes from atomics, so sums may differ in the last bits
    report("batched replica = single run (2000 steps)", worst < 1e-9, f"max |dx| = {worst:.2e}")

    mat1 = M.from_restitution(1.0, 1.0, 5e4, 0.0)
    sc = S.gas(400, 28.0, 28.0, speed=1.0, seed=1)
    sim = Simulation(sc, mat1, integrator="verlet", device=dev)
    e0 = sim.kinetic_energy().sum() + sim.elastic_energy()
    sim.run(20000)
    e1 = sim.kinetic_energy().sum() + sim.elastic_energy()
    report("elastic gas energy (verlet, 2e4 steps)", abs(e1 / e0 - 1) < 1e-4, f"rel. change {e1 / e0 - 1:.2e}")

    sc = S.slope(1000, 0.45, floor="bumpy", n_s=1000, seed=0)
    sim = Simulation(sc, mat, integrator="gear3", device=dev)
    sim.run(20000)
    E = sim.mean_energy()[0]
    # CPU reference, same seed: E(t=2) = 1.1642 (chaotic, so only roughly equal)
    report("long slope E(t=2)", abs(E - 1.1642) < 0.05, f"E = {E:.4f} (CPU: 1.1642)")
    # the fused per-system kernel (one thread block per replica) against the per-disk graph path
    for integ in ("ab2", "gear3", "verlet"):
        sc = S.slope(50, 0.45, floor="bumpy", n_s=50, seed=3)
        res = {}
        for path in ("graph", "fused"):
            s = Simulation(sc, mat, integrator=integ, device=dev, path=path, skin=4.0)
            s.run(1500)
            res[path] = s.state()["x"]
        d = np.abs(res["graph"] - res["fused"]).max()
        report(f"fused = graph, same list ({integ})", d < 1e-10, f"max |dx| = {d:.2e}")
        res = {}
        for path in ("graph", "fused"):
            s = Simulation(sc, mat, integrator=integ, device=dev, path=path, skin=0.05)
            s.run(20000)
            res[path] = (s.state()["x"], s.n_builds)
        d = np.abs(res["graph"][0] - res["fused"][0]).max()
        report(f"fused = graph with rebuilds ({integ})", d < 1e-8,
               f"max |dx| = {d:.2e}, builds {res['graph'][1]} / {res['fused'][1]}")
    sc = S.slope(1000, 0.45, floor="bumpy", n_s=1000, seed=0)
    es = {}
    for path in ("graph", "fused"):
        s = Simulation(sc, mat, integrator="gear3", device=dev, path=path)
        s.run(20000)
        es[path] = s.mean_energy()[0]
    report("long slope fused vs graph E(t=2)", abs(es["fused"] / es["graph"] - 1) < 0.02,
           f"E fused {es['fused']:.5f}, graph {es['graph']:.5f}")
    scenes = [S.slope(20, 0.45, floor="bumpy", n_s=20, seed=sd) for sd in (0, 1)]
    b = Simulation(S.Scene.stack(scenes), mat, integrator="gear3", device=dev, path="fused")
    b.run(500)
    x0 = b.state()["x"]
    b.set_active([True, False])
    b.run(1000)
    x1 = b.state()["x"]
    sel = b.scene.replica == 1
    report("frozen replica stays put (fused)", np.array_equal(x0[sel], x1[sel]) and not np.array_equal(x0[~sel], x1[~sel]),
           "replica 1 frozen, replica 0 ran")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
