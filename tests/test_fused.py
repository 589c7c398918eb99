"""The fused per-system path (one kernel per block of steps, one thread block per replica) against
the per-disk graph path, and its own mechanics: in-kernel list rebuilds, rebuild requests that
cross launches, frozen replicas, checkpoints, and the automatic choice (issue 4)."""

import numpy as np
import pytest

from warpgran import material as M
from warpgran import scene as S
from warpgran.engine import Simulation, SimulationError
from warpgran.material import ParameterError

INTEGRATORS = ("ab2", "gear3", "verlet")


def _run(sc, mat, steps, **kw):
    sim = Simulation(sc, mat, dt=1e-4, **kw)
    sim.run(steps)
    return sim


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_fused_equals_graph_bit_for_bit_with_the_same_list(table61, integrator):
    """With a skin so wide that the list built at the start is never rebuilt, both paths sum the
    same neighbours in the same order through the same wp.funcs: equal to the last bit."""
    sc = S.slope(50, 0.45, floor="bumpy", n_s=50, seed=3)
    runs = [_run(sc, table61, 1500, integrator=integrator, path=p, skin=4.0) for p in ("graph", "fused")]
    assert runs[0].n_builds == runs[1].n_builds == 1
    for key in ("x", "v", "omega"):
        assert np.array_equal(runs[0].state()[key], runs[1].state()[key]), key
    o0, o1 = runs[0].observables(), runs[1].observables()
    for f in ("steps_pp", "steps_floor", "steps_multi", "begun_pp", "begun_floor", "energy_sum"):
        assert np.array_equal(getattr(o0, f), getattr(o1, f)), f


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_fused_rebuilds_keep_the_trajectory(table61, integrator):
    """A thin skin (0.05) forces many in-kernel rebuilds (all-pairs search) while the disks land
    and collide; the trajectory stays that of the graph path (cell list): measured identical to
    the last bit on the CPU for this scene (the all-pairs order happens to match), asserted to 1e-9."""
    sc = S.slope(50, 0.45, floor="bumpy", n_s=50, seed=3)
    runs = [_run(sc, table61, 20000, integrator=integrator, path=p, skin=0.05) for p in ("graph", "fused")]
    assert runs[1].n_builds > 20
    for key in ("x", "v", "omega"):
        np.testing.assert_allclose(runs[1].state()[key], runs[0].state()[key], rtol=0, atol=1e-9)
    assert runs[0].observables().begun_pp.sum() == runs[1].observables().begun_pp.sum() > 0


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_rebuild_requests_cross_launch_boundaries(table61, integrator):
    """One step per launch (block = 1) must give the blocks-of-100 trajectory: a rebuild asked for
    by the last update of a launch is honoured by the next launch."""
    sc = S.slope(20, 0.45, floor="bumpy", n_s=20, seed=1)
    a = _run(sc, table61, 10000, integrator=integrator, path="fused", skin=0.05, block=1)
    b = _run(sc, table61, 10000, integrator=integrator, path="fused", skin=0.05, block=100)
    assert a.n_builds == b.n_builds > 5
    for key in ("x", "v", "omega"):
        assert np.array_equal(a.state()[key], b.state()[key]), key


NATIVE_CASES = {
    # name: (scene, material, integrator, precision, skin)
    "gear3 bumpy, rebuilds": (lambda: S.slope(50, 0.45, floor="bumpy", n_s=50, seed=3), None, "gear3", "float64", 0.05),
    "ab2 bumpy, rebuilds": (lambda: S.slope(50, 0.45, floor="bumpy", n_s=50, seed=3), None, "ab2", "float64", 0.05),
    "verlet bumpy, rebuilds": (lambda: S.slope(50, 0.45, floor="bumpy", n_s=50, seed=3), None, "verlet", "float64", 0.05),
    "gear3 flat, mu = 0 (no spin)": (lambda: S.slope(50, 0.3, floor="flat", L=50.1, seed=2), "mu0", "gear3", "float64", 0.05),
    "verlet float32": (lambda: S.slope(40, 0.45, floor="bumpy", n_s=40, seed=1), None, "verlet", "float32", 0.05),
    "gear3 float32": (lambda: S.slope(40, 0.45, floor="bumpy", n_s=40, seed=1), None, "gear3", "float32", 0.05),
    "ab2 periodic box (y folded)": (lambda: S.gas(60, 12.0, 10.0, speed=2.0, seed=4, diameters=(0.8, 1.0)), None, "ab2", "float64", 0.05),
    "gear3 periodic box": (lambda: S.gas(60, 12.0, 10.0, speed=2.0, seed=4, diameters=(0.8, 1.0)), None, "gear3", "float64", 0.05),
    "verlet flat, mu = 0 (no spin)": (lambda: S.slope(50, 0.3, floor="flat", L=50.1, seed=5), "mu0", "verlet", "float64", 0.05),
    "gear3 flat, spin": (lambda: S.slope(50, 0.3, floor="flat", L=50.1, seed=6), None, "gear3", "float64", 0.05),
    "ab2 float32": (lambda: S.slope(40, 0.45, floor="bumpy", n_s=40, seed=2), None, "ab2", "float32", 0.05),
    "verlet float32 periodic box": (lambda: S.gas(60, 12.0, 10.0, speed=2.0, seed=5, diameters=(0.8, 1.0)), None, "verlet", "float32", 0.05),
    "gear3 batch of 3": (lambda: S.Scene.stack([S.slope(20, st, floor="bumpy", n_s=20, seed=sd) for st, sd in ((0.45, 0), (0.3, 1), (0.2, 2))]),
                         None, "gear3", "float64", 0.05),
}


@pytest.mark.parametrize("case", list(NATIVE_CASES))
def test_native_cpu_loops_equal_the_kernel_language_loops(table61, monkeypatch, case):
    """On the CPU the fused kernel's integrator pass and list search are C++ loops (warpgran.native)
    that repeat the wp.funcs' arithmetic for clang to vectorise. They must give the kernel-language
    loops' trajectory to the last bit: every integrator, both precisions, no spin, y folded, a batch,
    thin skins (hundreds of in-kernel rebuilds), the observers too."""
    make, mat, integrator, precision, skin = NATIVE_CASES[case]
    mat = M.from_restitution(0.7, 0.7, 5e4, 0.0) if mat == "mu0" else table61
    runs = []
    for native in (True, False):
        monkeypatch.setattr(Simulation, "FUSED_NATIVE", native)
        runs.append(_run(make(), mat, 12000, integrator=integrator, path="fused", precision=precision, skin=skin))
    assert runs[0].n_builds == runs[1].n_builds > 5
    for key in ("x", "v", "omega"):
        assert np.array_equal(runs[0].state()[key], runs[1].state()[key]), key
    o0, o1 = runs[0].observables(), runs[1].observables()
    for f in ("steps_pp", "steps_floor", "steps_multi", "begun_pp", "begun_floor", "energy_sum"):
        assert np.array_equal(getattr(o0, f), getattr(o1, f)), f
    assert o0.begun_pp.sum() + o0.begun_floor.sum() > 0  # contacts happened


def _high_flyer():
    """A 600-disk slope with one disk 400 above the rest: the open-y cell grid is capped at 2 n
    cells, so its rows must stretch (native.rebuild_block)."""
    sc = S.slope(600, 0.45, floor="bumpy", n_s=600, seed=7)
    sc.x[5, 1] += 400.0
    return sc


def _float32_rows():
    """The review's float32 case: open y, two disks 1.2999992 apart in y against a reach of 1.3,
    at heights where (y - y_min) / cell rounds twice in float32 (the cell geometry is in double)."""
    y0, y1, y2 = 0.5474185943603516, 35.6474494934082, 36.94744873046875
    pts = [(25.0, y0), (25.0, 40.0), (25.0, y1), (25.0, y2)]
    pts += [(xx, yy) for yy in np.arange(2.0, 34.0, 1.8) for xx in np.arange(0.75, 49.5, 1.5)]
    x = np.array(pts[:598])
    return S.Scene(L=50.0, x=x, v=np.zeros((len(x), 2)), omega=np.zeros(len(x)), diameter=np.ones(len(x)),
                   gravity=np.zeros((1, 2)))


CELL_CASES = {
    # name: (scene, integrator, precision, skin, steps); every replica above native.CELL_MIN disks
    "slope 600, gear3": (lambda: S.slope(600, 0.45, floor="bumpy", n_s=600, seed=3), "gear3", "float64", 0.02, 3000),
    "periodic gas 700 (y folded), verlet": (lambda: S.gas(700, 40.0, 30.0, speed=3.0, seed=4, diameters=(0.8, 1.0)),
                                             "verlet", "float64", 0.05, 2000),
    "slope with a disk 400 up, ab2": (_high_flyer, "ab2", "float64", 0.02, 3000),
    "batch of 2 x 600, gear3": (lambda: S.Scene.stack([S.slope(600, 0.45, floor="bumpy", n_s=600, seed=s)
                                                       for s in (1, 2)]), "gear3", "float64", 0.01, 4000),
    "periodic gas 700, float32": (lambda: S.gas(700, 40.0, 30.0, speed=3.0, seed=5, diameters=(0.8, 1.0)),
                                  "gear3", "float32", 0.05, 2000),
    "open y at a float32 rounding edge": (_float32_rows, "gear3", "float32", 0.3, 1),
}


@pytest.mark.parametrize("case", list(CELL_CASES))
def test_native_cell_list_rebuild_equals_the_all_pairs_search(table61, monkeypatch, case):
    """Replicas of more than native.CELL_MIN disks rebuild their list on the CPU through a cell
    list (O(N)) and sort each list ascending: the all-pairs search's lists, so the trajectory of
    the kernel-language loops to the last bit (open and folded y, a capped y grid, a batch)."""
    from warpgran import native

    make, integrator, precision, skin, steps = CELL_CASES[case]
    assert min(make().counts()) > native.CELL_MIN
    runs = []
    for nat_ in (True, False):
        monkeypatch.setattr(Simulation, "FUSED_NATIVE", nat_)
        sim = Simulation(make(), table61, dt=1e-4, integrator=integrator, path="fused", precision=precision, skin=skin,
                         block=500, allow_coarse_float32=True)
        sim.rebuild_flag.fill_(1)  # the first launch rebuilds in the kernel, whatever the steps
        sim.run(steps)
        runs.append(sim)
    assert runs[0].n_builds == runs[1].n_builds > (3 if steps > 1 else 0)
    _assert_same(*runs)
    # the lists themselves (the last build's), not only what they gave
    counts = [r.nbr_count.numpy() for r in runs]
    assert np.array_equal(*counts)
    rows = [r.nbr.numpy().reshape(r.n, -1) for r in runs]
    for i in np.flatnonzero(counts[0]):
        assert np.array_equal(rows[0][i, :counts[0][i]], rows[1][i, :counts[0][i]]), i


def test_fused_batch_replica_equals_the_system_alone(table61):
    """Issue 4's batched-equals-single check on the fused path: each replica of a batch (own
    angle, material, seed) follows the trajectory of the same system run alone, bit for bit."""
    scenes = [S.slope(20, st, floor="bumpy", n_s=20, seed=sd) for st, sd in ((0.45, 0), (0.3, 1), (0.45, 2))]
    mats = [table61, M.from_restitution(0.5, 0.9, 5e4, 0.3), table61]
    batch = Simulation(S.Scene.stack(scenes), mats, integrator="gear3", dt=1e-4, path="fused", skin=0.1)
    batch.run(3000)
    sb = batch.state()
    for r, (sc, mat) in enumerate(zip(scenes, mats)):
        single = Simulation(sc, mat, integrator="gear3", dt=1e-4, path="fused", skin=0.1)
        single.run(3000)
        sel = batch.scene.replica == r
        for key in ("x", "v", "omega"):
            assert np.array_equal(sb[key][sel], single.state()[key]), f"replica {r} {key}"


def test_frozen_replica_stays_put_while_the_others_run(table61):
    scenes = [S.slope(20, 0.45, floor="bumpy", n_s=20, seed=sd) for sd in (0, 1)]
    batch = Simulation(S.Scene.stack(scenes), table61, integrator="gear3", dt=1e-4, path="fused")
    batch.run(500)
    before = batch.state()
    batch.set_active([True, False])
    batch.run(1000)
    after = batch.state()
    frozen = batch.scene.replica == 1
    for key in ("x", "v", "omega"):
        assert np.array_equal(after[key][frozen], before[key][frozen])
    single = Simulation(scenes[0], table61, integrator="gear3", dt=1e-4, path="fused")
    single.run(1500)
    assert np.array_equal(after["x"][~frozen], single.state()["x"])
    batch.set_active([True, True])
    batch.run(100)
    assert not np.array_equal(batch.state()["x"][frozen], after["x"][frozen])


def test_freezing_needs_the_fused_path(table61):
    sc = S.Scene.stack([S.slope(20, 0.45, floor="bumpy", n_s=20, seed=sd) for sd in (0, 1)])
    sim = Simulation(sc, table61, integrator="gear3", dt=1e-4, path="graph")
    sim.set_active([True, True])  # nothing frozen: fine on any path
    with pytest.raises(ParameterError, match="fused"):
        sim.set_active([True, False])
    with pytest.raises(ParameterError, match="2 replicas"):
        sim.set_active([True])


def test_fused_checkpoint_resume_is_bit_exact(table61):
    sc = S.slope(50, 0.45, floor="bumpy", n_s=50, seed=2)
    ref = _run(sc, table61, 3000, integrator="ab2", path="fused", skin=0.05)
    first = _run(sc, table61, 1550, integrator="ab2", path="fused", skin=0.05)
    cp = first.checkpoint()
    second = Simulation(sc, table61, dt=1e-4, integrator="ab2", path="fused", skin=0.05)
    second.restore(cp)
    second.run(1450)
    for key in ("x", "v", "omega"):
        assert np.array_equal(second.state()[key], ref.state()[key]), key


@pytest.mark.parametrize("src,dst", [("fused", "graph"), ("graph", "fused")])
def test_checkpoint_moves_between_paths(table61, src, dst):
    """A checkpoint of one path resumes on the other (with a forced rebuild: equal to round-off
    over a short window rather than bit for bit)."""
    sc = S.slope(50, 0.45, floor="bumpy", n_s=50, seed=2)
    ref = _run(sc, table61, 3000, integrator="ab2", path=src, skin=0.05)
    first = _run(sc, table61, 1500, integrator="ab2", path=src, skin=0.05)
    second = Simulation(sc, table61, dt=1e-4, integrator="ab2", path=dst, skin=0.05)
    second.restore(first.checkpoint())
    second.run(1500)
    np.testing.assert_allclose(second.state()["x"], ref.state()["x"], rtol=0, atol=1e-9)


def test_fused_forces_readout_after_fused_steps(table61):
    """evaluate_forces (per-disk kernels) after fused blocks sees a valid list (forced rebuild)."""
    sc = S.slope(50, 0.45, floor="bumpy", n_s=50, seed=2)
    sims = [_run(sc, table61, 4000, integrator="gear3", path=p, skin=0.05) for p in ("graph", "fused")]
    f0, t0 = sims[0].evaluate_forces()
    f1, t1 = sims[1].evaluate_forces()
    np.testing.assert_allclose(f1, f0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(t1, t0, rtol=0, atol=1e-9)


def test_fused_detects_overflow_and_divergence(table61):
    sc = S.Scene(L=20.0, x=[[9.0, 5.0], [9.999, 5.0], [10.998, 5.0]], v=np.zeros((3, 2)), omega=np.zeros(3),
                 diameter=np.ones(3), gravity=[[0.0, 0.0]])
    with pytest.raises(SimulationError, match="contact-slot overflow: disk 1"):
        Simulation(sc, table61, contact_capacity=1, path="fused").run(10)
    mat = M.from_restitution(0.7, 0.7, 5e4, 0.5)
    with pytest.raises(SimulationError, match="dt"):
        Simulation(S.binary_collision(v_rel=1.0), mat, dt=2.0 * mat.tau_c, force_dt=True, path="fused").run(100)


def test_automatic_path_choice(table61):
    small = Simulation(S.slope(20, 0.45, floor="bumpy", n_s=20, seed=0), table61, dt=1e-4)
    assert small.path == "fused"
    thesis = Simulation(S.slope(1000, 0.45, floor="bumpy", n_s=1000, seed=0), table61, dt=1e-4)
    assert thesis.path == "fused"  # the thesis' long slope runs fused
    big = Simulation(S.slope(5000, 0.45, floor="bumpy", n_s=5000, seed=0), table61, dt=1e-4)
    assert big.path == "fused"  # no CPU limit: the native rebuild is a cell list above native.CELL_MIN
    assert Simulation(S.slope(5000, 0.45, floor="bumpy", n_s=5000, seed=0), table61, dt=1e-4,
                      path="graph").path == "graph"
    unsorted = S.Scene.stack([S.slope(20, 0.45, floor="bumpy", n_s=20, seed=s) for s in (0, 1)])
    unsorted.replica[:] = np.arange(unsorted.n) % 2  # replicas interleaved: only the graph path takes them
    assert Simulation(unsorted, table61, dt=1e-4).path == "graph"
    with pytest.raises(ParameterError, match="path = 'warp' is invalid"):
        Simulation(S.binary_collision(v_rel=1.0), table61, path="warp")


# ------------------------------------------------------------------ the lane-per-disk kernel
def _lane_pair(sc, mat, steps, **kw):
    """The same run on the loop kernel and on the lane kernel (on the CPU: one step per launch)."""
    return [_run(sc, mat, steps, path="fused", fused=fz, **kw) for fz in ("loop", "lane")]


def _assert_same(a, b):
    for key in ("x", "v", "omega"):
        assert np.array_equal(a.state()[key], b.state()[key]), key
    oa, ob = a.observables(), b.observables()
    for f in ("steps_pp", "steps_floor", "steps_multi", "begun_pp", "begun_floor", "energy_sum"):
        assert np.array_equal(getattr(oa, f), getattr(ob, f)), f
    assert a.n_builds == b.n_builds


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_lane_kernel_equals_loop_kernel(table61, integrator):
    """The lane kernel (registers, double-buffered published state, one barrier per step) does the
    loop kernel's arithmetic in the same order: with replicas of unequal size packed into blocks
    and a thin skin (many in-kernel rebuilds), equal to the last bit. On the CPU it runs one step
    per launch; the barrier logic itself is checked on CUDA by tests/test_cuda.py (pytest -m cuda)."""
    sc = S.Scene.stack([S.slope(nn, 0.45, floor="bumpy", n_s=20, seed=s) for s, nn in enumerate((20, 12, 25, 20))])
    loop, lane = _lane_pair(sc, table61, 6000, integrator=integrator, skin=0.05)
    assert lane.fused_kernel == "lane" and lane.n_blocks == 3  # 20 + 12 | 25 | 20 in blocks of 32
    assert loop.n_builds > 20
    _assert_same(loop, lane)


@pytest.mark.parametrize("floor", ["flat", "none"])
def test_lane_kernel_without_friction_or_bumps(floor):
    """Frictionless disks (no tangential history, no spin) on a flat floor or in a periodic box."""
    mat = M.from_restitution(0.7, -1.0, 5e4, 0.0)
    if floor == "flat":
        sc = S.slope(30, 0.3, floor="flat", L=30.06, seed=4)
    else:
        sc = S.Scene(L=10.0, Ly=10.0, x=np.random.default_rng(1).uniform(0.5, 9.5, (30, 2)), v=np.zeros((30, 2)),
                     omega=np.zeros(30), diameter=np.full(30, 0.5), gravity=[[0.0, -1.0]])
    loop, lane = _lane_pair(sc, mat, 4000, integrator="gear3", skin=0.1)
    assert lane.physics["spin"] is False
    _assert_same(loop, lane)


def test_lane_kernel_freezes_and_resumes_across_kernels(table61):
    """Frozen replicas keep the barriers but do no work; a loop-kernel checkpoint resumes on the
    lane kernel bit for bit (they share the rebuild requests)."""
    scenes = [S.slope(20, 0.45, floor="bumpy", n_s=20, seed=sd) for sd in (0, 1, 2)]
    sc = S.Scene.stack(scenes)
    kw = dict(integrator="gear3", dt=1e-4, path="fused", skin=0.05)
    ref = Simulation(sc, table61, fused="loop", **kw)
    ref.run(1000)
    ref.set_active([True, False, True])
    ref.run(2000)
    first = Simulation(sc, table61, fused="loop", **kw)
    first.run(1000)
    second = Simulation(sc, table61, fused="lane", fused_block=64, **kw)
    second.restore(first.checkpoint())
    second.set_active([True, False, True])
    second.run(2000)
    assert second.n_blocks == 1  # three replicas of 20 in one block of 64
    _assert_same(ref, second)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_grid_kernel_equals_loop_kernel_with_replicas_across_blocks(table61, integrator):
    """The grid kernel (the lane kernel with one barrier over all thread blocks per step) cuts
    the disks into blocks of 32 whatever their replica: 20 + 12 | 25 + 7 | 13 ..., so replicas
    straddle blocks. Same arithmetic, same order: equal to the last bit (on the CPU one step per
    launch; the barrier itself is checked on CUDA by tests/test_cuda.py, pytest -m cuda)."""
    sc = S.Scene.stack([S.slope(nn, 0.45, floor="bumpy", n_s=20, seed=s) for s, nn in enumerate((20, 12, 25, 20))])
    loop = _run(sc, table61, 4000, path="fused", fused="loop", integrator=integrator, skin=0.05)
    grid = _run(sc, table61, 4000, path="fused", fused="grid", fused_block=32, integrator=integrator, skin=0.05)
    assert grid.fused_kernel == "grid" and grid.n_blocks == 3  # 77 disks in blocks of 32
    assert loop.n_builds > 10
    _assert_same(loop, grid)


@pytest.mark.parametrize("barrier", ["acqrel", "hint"])
def test_grid_kernel_one_long_system(table61, barrier, monkeypatch):
    """One 200-disk slope on seven blocks (the shape of the long slope on a GPU), through a
    checkpoint (Simulation.checkpoint / restore): a grid run continued on the loop kernel
    equals the loop kernel's run bit for bit. With the "hint" barrier too (on the CPU its hint
    is always 1: this runs its kernel's request plumbing and nested flag test)."""
    monkeypatch.setattr(Simulation, "GRID_BARRIER", barrier)
    sc = S.slope(200, 0.45, floor="bumpy", n_s=200, seed=2)
    kw = dict(integrator="gear3", dt=1e-4, path="fused", skin=0.1)
    ref = Simulation(sc, table61, fused="loop", **kw)
    ref.run(3000)
    grid = Simulation(sc, table61, fused="grid", fused_block=32, **kw)
    assert grid.grid_barrier == barrier
    grid.run(1500)
    assert grid.n_blocks == 7
    rest = Simulation(sc, table61, fused="loop", **kw)
    rest.restore(grid.checkpoint())
    rest.run(1500)
    _assert_same(ref, rest)


def test_grid_block_starts_give_each_replica_its_own_cluster():
    """One cluster of c blocks per replica: every block lies inside one replica, a replica's c
    blocks cover it in order, the blocks past a small replica's end are empty (and the last
    replica's empty blocks start at n, which the kernel clamps to a valid index)."""
    from warpgran.engine.paths import grid_block_starts

    rep_start = np.array([0, 100, 161, 261, 291])
    st = grid_block_starts(rep_start, 32, 4)
    assert len(st) == 4 * 4 + 1 and st[-1] == 291
    assert np.all(np.diff(st) >= 0) and np.all(np.diff(st) <= 32)
    for r in range(4):
        own = st[4 * r: 4 * r + 5]
        assert own[0] == rep_start[r] and own[-1] == rep_start[r + 1]
    assert list(st[12:]) == [261, 291, 291, 291, 291]  # 30 disks: one block, three empty
    flat = grid_block_starts(rep_start, 32)
    assert list(flat) == list(range(0, 291, 32)) + [291]
    with pytest.raises(ValueError, match="100 disks does not fit 3 blocks of 32"):
        grid_block_starts(rep_start, 32, 3)


@pytest.mark.parametrize("integrator", ["gear3", "verlet"])
def test_grid_kernel_with_a_cluster_per_replica_equals_loop_kernel(table61, integrator, monkeypatch):
    """A batch too large for one cluster of blocks of 32 (291 disks: 10 blocks) whose replicas
    each fit 4: the grid kernel gives every replica 4 blocks of its own (16 in all, five of them
    empty) and equals the loop kernel bit for bit. On the CPU the cluster barrier is a no-op and
    the layout is exercised by pretending sm_90 (the barrier itself: tests/test_cuda.py)."""
    from warpgran.engine.paths import GridPath

    monkeypatch.setattr(GridPath, "_cluster_capable", lambda self: True)
    sc = S.Scene.stack([S.slope(nn, 0.45, floor="bumpy", n_s=100, seed=s) for s, nn in enumerate((100, 61, 100, 30))])
    loop = _run(sc, table61, 4000, path="fused", fused="loop", integrator=integrator, skin=0.05)
    grid = _run(sc, table61, 4000, path="fused", fused="grid", fused_block=32, integrator=integrator, skin=0.05)
    assert grid.grid_barrier == "cluster" and grid.launcher.cluster == 4 and grid.n_blocks == 16
    assert loop.n_builds > 1  # (rebuilds within the run, not only the first)
    _assert_same(loop, grid)


def test_restoring_a_graph_checkpoint_clears_pending_rebuild_requests(table61):
    """A graph-path checkpoint carries no per-replica rebuild requests: restoring it into a
    fused simulation that ran ahead must leave none pending (a stale step number would come due
    later, and under the grid kernel's "hint" barrier only some blocks would act on it)."""
    sc = S.slope(200, 0.45, floor="bumpy", n_s=200, seed=2)
    kw = dict(integrator="gear3", dt=1e-4, skin=0.05)
    graph = Simulation(sc, table61, path="graph", **kw)
    graph.run(300)
    ck = graph.checkpoint()
    assert "rep_flag" not in ck
    fused = Simulation(sc, table61, path="fused", fused="grid", fused_block=32, **kw)
    fused.run(3000)
    assert (fused.rep_flag.numpy() >= 0).any()  # requests were made (a thin skin)
    fused.restore(ck)
    assert (fused.rep_flag.numpy() == -1).all()


def test_grid_barrier_choice_is_checked(table61, monkeypatch):
    """The cluster barrier is asked for through GRID_CLUSTER (it needs the launch to be one
    cluster), never as GRID_BARRIER; get_fused_lanes refuses a cluster CUDA cannot launch."""
    from warpgran import kernels as K

    sc = S.slope(20, 0.45, floor="bumpy", n_s=20, seed=0)
    monkeypatch.setattr(Simulation, "GRID_BARRIER", "cluster")
    with pytest.raises(ParameterError, match="GRID_BARRIER = 'cluster' is invalid"):
        Simulation(sc, table61, path="fused", fused="grid")
    with pytest.raises(ValueError, match="cluster = 9"):
        K.get_fused_lanes("float64", True, "bumpy", "literal", "gear3", 128, grid=True, barrier="cluster", cluster=9)


def test_lane_kernel_parameters(table61):
    sc = S.slope(20, 0.45, floor="bumpy", n_s=20, seed=0)
    with pytest.raises(ParameterError, match="fused = 'tile' is invalid"):
        Simulation(sc, table61, path="fused", fused="tile")
    with pytest.raises(ParameterError, match="fused_block = 16 is invalid"):
        Simulation(sc, table61, path="fused", fused="lane", fused_block=16)
    with pytest.raises(ParameterError, match="fused_block = 48 is invalid: allowed a multiple of 32"):
        Simulation(sc, table61, path="fused", fused="grid", fused_block=48)
    assert Simulation(sc, table61, path="fused").fused_kernel == "loop"  # the CPU's choice


@pytest.mark.parametrize("tangential", [True, False])
def test_grouped_neighbour_loop_equals_the_plain_one(table61, tangential):
    """CUDA walks a disk's neighbour list in groups of four (indices, then positions, loaded
    before use); the CPU walks it one at a time with the pair term written out. Forcing the
    grouped loop on the CPU must give the same trajectory to the last bit: a dense polydisperse
    gas (lists of up to 8, so they span groups and end mid-group), frictional and frictionless."""
    from warpgran import kernels as K

    mat = table61 if tangential else M.from_restitution(0.7, -1.0, 5e4, 0.0)
    sc = S.gas(256, 17.0, 17.0, speed=5.0, diameters=(0.8, 1.0), seed=5)
    runs = []
    for grouped in (False, True):
        sim = Simulation(sc, mat, integrator="gear3", dt=1e-4, path="graph", skin=0.8)
        sim.k = K.get_kernels(sim.precision, sim.tangential, sc.floor.kind, sim.sliding, nbr_groups=grouped)
        sim.run(3000)
        runs.append(sim)
    counts = runs[0].nbr_count.numpy()
    assert runs[0].n_builds > 3  # the lattice start has melted
    assert counts.max() >= 6 and (counts % 4 != 0).any()  # lists end mid-group and span groups
    assert runs[0].observables().begun_pp.sum() > 100
    _assert_same(*runs)
