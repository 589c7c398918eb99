"""Physics and equality checks on a CUDA device: the GPU check.

    python -m pytest -m cuda            # on a machine with a CUDA GPU

Deselected by default (``addopts`` in pyproject.toml: ``-m "not cuda"``), so a CPU-only run
neither runs nor skips them. The same checks run on the CPU in the other test files; these
guard the CUDA code paths that only a GPU executes: the lane-per-disk and grid kernels running
a block of steps in lock-step behind their barriers, the captured graph, float32 on the device.
Selected on a machine without CUDA they fail, saying so.
"""

import numpy as np
import pytest

from warpgran import material as M
from warpgran import scene as S
from warpgran.engine import Simulation

pytestmark = pytest.mark.cuda

MAT = M.TABLE_6_1
INTEGRATORS = ("ab2", "gear3", "verlet")
#: E-bar(t = 2) of the 1000-disk long slope, seed 0, gear3, on the CPU (graph path)
E_LONG_SLOPE_CPU = 1.1642


@pytest.fixture(scope="module")
def dev():
    import warp as wp

    wp.init()
    if wp.get_cuda_device_count() == 0:
        pytest.fail("the cuda tests (pytest -m cuda) need a CUDA device; this machine has none")
    return "cuda"


def _same(a, b):
    """(largest state difference, whether every counter and the list builds agree)."""
    worst = 0.0
    for key in ("x", "v", "omega"):
        worst = max(worst, float(np.abs(a.state()[key] - b.state()[key]).max()))
    oa, ob = a.observables(), b.observables()
    counts = all(np.array_equal(getattr(oa, f), getattr(ob, f))
                 for f in ("steps_pp", "steps_floor", "steps_multi", "begun_pp", "begun_floor"))
    return worst, counts and a.n_builds == b.n_builds


def _four_replicas():
    return S.Scene.stack([S.slope(nn, 0.45, floor="bumpy", n_s=20, seed=s) for s, nn in enumerate((20, 12, 25, 20))])


def _long_slope():
    return S.slope(1000, 0.45, floor="bumpy", n_s=1000, seed=0)


# ----------------------------------------------------------------------------- grid kernel
@pytest.mark.parametrize("integ", INTEGRATORS)
def test_grid_equals_loop_with_replicas_across_blocks(dev, integ):
    """Replicas straddling three blocks of 32, a thin skin (many rebuilds): bit for bit, or the
    barrier lets a block read a half-written step."""
    runs = []
    for fz in ("loop", "grid"):
        s_ = Simulation(_four_replicas(), MAT, integrator=integ, dt=1e-4, device=dev, path="fused", fused=fz,
                        skin=0.05, fused_block=32 if fz == "grid" else None, block=1000)
        s_.run(20000)
        runs.append(s_)
    worst, counts = _same(*runs)
    assert worst == 0.0 and counts, (worst, counts, runs[1].grid_barrier)


@pytest.mark.parametrize("blk", (32, 128))
def test_grid_equals_loop_on_the_long_slope(dev, blk):
    ref = Simulation(_long_slope(), MAT, integrator="gear3", dt=1e-4, device=dev, path="fused", fused="loop", block=1000)
    ref.run(20000)
    s_ = Simulation(_long_slope(), MAT, integrator="gear3", dt=1e-4, device=dev, path="fused", fused="grid",
                    fused_block=blk, block=1000)
    s_.run(20000)
    worst, counts = _same(ref, s_)
    assert worst == 0.0 and counts, (worst, counts, s_.n_blocks, s_.grid_barrier)


def test_grid_cluster_per_replica_equals_loop(dev):
    """Four long replicas (1050 disks: 9 blocks of 128, too many for one cluster) each get a
    cluster of 3 blocks of their own, the 200-disk ones an empty third block (the last one's
    starts at n): bit for bit the loop kernel, and the clusters' barriers keep each replica's
    lanes in step."""
    sc = S.Scene.stack([S.slope(nn, 0.45, floor="bumpy", n_s=300, seed=s) for s, nn in enumerate((300, 250, 300, 200))])
    runs = []
    for fz in ("loop", "grid"):
        s_ = Simulation(sc, MAT, integrator="gear3", dt=1e-4, device=dev, path="fused", fused=fz, skin=0.05, block=1000)
        s_.run(20000)
        runs.append(s_)
    grid = runs[1]
    assert grid.grid_barrier == "cluster" and grid.launcher.cluster == 3 and grid.n_blocks == 12
    worst, counts = _same(*runs)
    assert worst == 0.0 and counts, (worst, counts)


# ----------------------------------------------------------------------------- lane kernel
@pytest.mark.parametrize("blk", (None, 64))
@pytest.mark.parametrize("integ", INTEGRATORS)
def test_lane_equals_loop_with_replicas(dev, integ, blk):
    """The CPU tests run the lane kernel one step per launch; only a GPU runs a block of steps."""
    runs = []
    for fz in ("loop", "lane"):
        s_ = Simulation(_four_replicas(), MAT, integrator=integ, dt=1e-4, device=dev, path="fused", fused=fz, skin=0.05,
                        fused_block=blk if fz == "lane" else None, block=1000)
        s_.run(20000)
        runs.append(s_)
    worst, counts = _same(*runs)
    assert worst == 0.0 and counts, (worst, counts, runs[1].fused_block, runs[1].n_blocks)


def test_lane_equals_loop_on_the_long_slope(dev):
    runs = []
    for fz in ("loop", "lane"):
        s_ = Simulation(_long_slope(), MAT, integrator="gear3", dt=1e-4, device=dev, path="fused", fused=fz, block=1000)
        s_.run(20000)
        runs.append(s_)
    worst, counts = _same(*runs)
    assert worst == 0.0 and counts, worst
    assert abs(runs[1].mean_energy()[0] - E_LONG_SLOPE_CPU) < 0.05


# ----------------------------------------------------------------------------- frozen replicas
@pytest.mark.parametrize("fused,block,n_rep", [("lane", 64, 3), ("grid", 32, 3), (None, None, 2)])
def test_a_frozen_replica_stays_put(dev, fused, block, n_rep):
    """Replica 1 frozen after 500 steps (run.stop_when) must not move while the others do."""
    scenes = [S.slope(20, 0.45, floor="bumpy", n_s=20, seed=sd) for sd in range(n_rep)]
    kw = {} if fused is None else {"fused": fused, "fused_block": block}
    b = Simulation(S.Scene.stack(scenes), MAT, integrator="gear3", device=dev, path="fused", **kw)
    b.run(500)
    x0 = b.state()["x"]
    b.set_active([r != 1 for r in range(n_rep)])
    b.run(1000)
    x1 = b.state()["x"]
    sel = b.scene.replica == 1
    assert np.array_equal(x0[sel], x1[sel]) and not np.array_equal(x0[~sel], x1[~sel])


# ----------------------------------------------------------------------------- physics on the device
@pytest.mark.parametrize("prec", ("float64", "float32"))
@pytest.mark.parametrize("integ", INTEGRATORS)
def test_head_on_restitution(dev, integ, prec):
    """A head-on collision restitutes e_n of eq. 3.19."""
    sim = Simulation(S.binary_collision(v_rel=1.0, gap=0.0123), MAT, integrator=integ, dt=MAT.tau_c / 100, device=dev,
                     precision=prec)
    sim.run(300)
    v = sim.state()["v"]
    e = v[1, 0] - v[0, 0]
    assert abs(e / MAT.e_n - 1) < (7e-3 if prec == "float64" else 1e-2), e


def test_floor_disk_restitution(dev):
    """A disk hitting a floor disk restitutes e_w (Appendix B)."""
    sim = Simulation(S.ball_on_floor(v0=1.0, floor="bumpy", g=0.0), MAT, integrator="gear3", device=dev)
    sim.run(400)
    vy = sim.state()["v"][0, 1]
    assert abs(vy / MAT.wall().e - 1) < 5e-3, (vy, MAT.wall().e)


def test_batched_replicas_equal_single_runs(dev):
    """GPU neighbour order comes from atomics, so sums may differ in the last bits only."""
    scenes = [S.slope(20, st, floor="bumpy", n_s=20, seed=sd) for st, sd in ((0.45, 0), (0.3, 1), (0.45, 2))]
    batch = Simulation(S.Scene.stack(scenes), MAT, integrator="gear3", device=dev)
    batch.run(2000)
    worst = 0.0
    for r, sc in enumerate(scenes):
        single = Simulation(sc, MAT, integrator="gear3", device=dev)
        single.run(2000)
        sel = batch.scene.replica == r
        worst = max(worst, np.abs(batch.state()["x"][sel] - single.state()["x"]).max())
    assert worst < 1e-9


def test_elastic_gas_keeps_its_energy(dev):
    mat1 = M.from_restitution(1.0, 1.0, 5e4, 0.0)
    sim = Simulation(S.gas(400, 28.0, 28.0, speed=1.0, seed=1), mat1, integrator="verlet", device=dev)
    e0 = sim.kinetic_energy().sum() + sim.elastic_energy()
    sim.run(20000)
    e1 = sim.kinetic_energy().sum() + sim.elastic_energy()
    assert abs(e1 / e0 - 1) < 1e-4


def test_long_slope_energy_matches_the_cpu(dev):
    """Chaotic, so only roughly equal to the CPU's E-bar(t = 2)."""
    sim = Simulation(_long_slope(), MAT, integrator="gear3", device=dev)
    sim.run(20000)
    assert abs(sim.mean_energy()[0] - E_LONG_SLOPE_CPU) < 0.05


# ----------------------------------------------------------------------------- fused = graph
@pytest.mark.parametrize("integ", INTEGRATORS)
def test_fused_equals_graph(dev, integ):
    """The per-system kernel (one thread block per replica) against the per-disk graph path, on
    one neighbour list (skin 4) and with rebuilds (skin 0.05)."""
    sc = S.slope(50, 0.45, floor="bumpy", n_s=50, seed=3)
    for skin, steps, tol in ((4.0, 1500, 1e-10), (0.05, 20000, 1e-8)):
        res = {}
        for path in ("graph", "fused"):
            s = Simulation(sc, MAT, integrator=integ, device=dev, path=path, skin=skin)
            s.run(steps)
            res[path] = (s.state()["x"], s.n_builds)
        d = np.abs(res["graph"][0] - res["fused"][0]).max()
        assert d < tol, (skin, d, res["graph"][1], res["fused"][1])


def test_long_slope_fused_and_graph_agree(dev):
    es = {}
    for path in ("graph", "fused"):
        s = Simulation(_long_slope(), MAT, integrator="gear3", device=dev, path=path)
        s.run(20000)
        es[path] = s.mean_energy()[0]
    assert abs(es["fused"] / es["graph"] - 1) < 0.02, es
