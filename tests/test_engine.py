"""Engine mechanics: periodic seam, neighbour lists, replicas, precision, capacity, bad input."""

import numpy as np
import pytest

from warpgran import material as M
from warpgran import scene as S
from warpgran.engine import Simulation, SimulationError


def brute_force_contacts(sim):
    """Overlapping pairs (i < j) by brute force with the minimum image."""
    x = sim.state()["x"]
    r = 0.5 * sim.scene.diameter
    rep = sim.scene.replica
    d = x[:, None, :] - x[None, :, :]
    d[..., 0] -= sim.L * np.round(d[..., 0] / sim.L)
    if sim.Ly:
        d[..., 1] -= sim.Ly * np.round(d[..., 1] / sim.Ly)
    dist = np.sqrt((d**2).sum(-1))
    touch = (dist < r[:, None] + r[None, :]) & (rep[:, None] == rep[None, :])
    np.fill_diagonal(touch, False)
    return {(int(i), int(j)) for i, j in zip(*np.nonzero(touch)) if i < j}


def test_collision_across_the_seam_equals_one_in_the_middle(table61):
    ref = S.binary_collision(v_rel=1.0, b=0.3, spin=(1.0, -2.0), gap=0.01, L=20.0)
    out = []
    for shift in (0.0, 10.0 - 0.3, 10.0 + 0.2):  # centre of the pair at x = 10, 0.3 and 19.8 (seam)
        sc = S.Scene(L=20.0, x=ref.x - [shift, 0.0], v=ref.v, omega=ref.omega, diameter=ref.diameter,
                     gravity=ref.gravity)
        sim = Simulation(sc, table61, integrator="gear3")
        sim.run(400)
        assert sim.observables().begun_pp.tolist() == [1, 1]
        s = sim.state()
        out.append(np.concatenate([s["v"].ravel(), s["omega"]]))
    np.testing.assert_allclose(out[1], out[0], rtol=0, atol=1e-11)
    np.testing.assert_allclose(out[2], out[0], rtol=0, atol=1e-11)


def test_bumpy_floor_seam(table61):
    """A disk rolling over the floor disk at the seam sees the same floor as anywhere else."""
    res = []
    for k0 in (3, 0):  # start above the gap after floor disk k0; k0 = 0 sits at the seam
        x0 = k0 * 1.002 + 0.501
        sc = S.Scene(L=10 * 1.002, x=[[x0 - 0.2, 0.95]], v=[[1.0, 0.0]], omega=[0.0], diameter=[1.0],
                     gravity=[[0.2, -0.98]], floor=S.Floor("bumpy", n_s=10))
        sim = Simulation(sc, table61, integrator="gear3")
        sim.run(5000)
        s = sim.state()
        res.append((np.mod(s["x"][0, 0] - x0, sc.L), s["x"][0, 1], *s["v"][0], s["omega"][0]))
        assert sim.observables().begun_floor[0] >= 1
    np.testing.assert_allclose(res[1], res[0], atol=1e-9)


@pytest.mark.parametrize("periodic_y", [True, False])
def test_verlet_list_finds_every_contact(table61, periodic_y):
    sc = S.gas(150, 15.0, 15.0, speed=2.0, diameters=(0.8, 1.0), seed=2, spin=1.0)
    if not periodic_y:  # the same gas in an open y direction (hashed rows)
        sc = S.Scene(L=sc.L, x=sc.x, v=sc.v, omega=sc.omega, diameter=sc.diameter, gravity=sc.gravity)
    sim = Simulation(sc, table61, integrator="gear3")
    seen = 0
    for _ in range(50):
        sim.run(100)
        engine = {(i, j) for i, j, _ in sim.contacts() if 0 <= j and i < j}
        assert engine == brute_force_contacts(sim)
        seen += len(engine)
    assert sim.n_builds > 10
    assert seen > 20


def test_skin_does_not_change_the_trajectory(table61):
    sc = S.gas(150, 15.0, 15.0, speed=2.0, diameters=(0.8, 1.0), seed=2, spin=1.0)
    runs = []
    for skin in (0.3, 0.01):
        sim = Simulation(sc, table61, integrator="ab2", skin=skin)
        sim.run(1000)
        runs.append(sim.state())
        builds = sim.n_builds
    assert builds > 50  # the thin skin rebuilt often
    for key in ("x", "v", "omega"):
        np.testing.assert_allclose(runs[1][key], runs[0][key], rtol=0, atol=1e-9)


def test_replicas_in_a_batch_equal_single_runs(table61):
    scenes = [S.slope(20, st, floor="bumpy", n_s=20, seed=sd) for st, sd in ((0.45, 0), (0.3, 1), (0.45, 2))]
    mats = [table61, M.from_restitution(0.5, 0.9, 5e4, 0.3), table61]
    batch = Simulation(S.Scene.stack(scenes), mats, integrator="gear3", dt=1e-4)
    batch.run(3000)
    sb = batch.state()
    for r, (sc, mat) in enumerate(zip(scenes, mats)):
        single = Simulation(sc, mat, integrator="gear3", dt=1e-4)
        single.run(3000)
        ss = single.state()
        sel = batch.scene.replica == r
        for key in ("x", "v", "omega"):
            assert np.array_equal(sb[key][sel], ss[key]), f"replica {r} {key} differs"
    assert batch.mean_energy().shape == (3,)


def test_float32_agrees_with_float64(table61):
    """The collisional slope (50 disks, bumpy floor) from rest for 4000 steps (t = 0.4, the disks
    land and bounce). Measured: |dx| 1.4e-4 (float32 spacing at x ~ 50 is 3.8e-6: rounding of
    x + v dt accumulates), |dv| 2.2e-4 of 0.36, mean energy 9e-5 relative. Collisions amplify
    round-off, so the bound is loose on purpose; the accuracy cost is measured in docs/."""
    sc = S.slope(50, 0.45, floor="bumpy", n_s=50, seed=0)
    res = {}
    for prec in ("float64", "float32"):
        sim = Simulation(sc, table61, integrator="gear3", precision=prec, dt=1e-4)
        sim.run(4000)
        res[prec] = (sim.state(), sim.mean_energy()[0])
    (s64, e64), (s32, e32) = res["float64"], res["float32"]
    assert abs(e32 / e64 - 1) < 1e-3
    assert np.abs(s32["x"] - s64["x"]).max() < 1e-3
    assert np.abs(s32["v"] - s64["v"]).max() < 5e-3 * np.abs(s64["v"]).max()
    assert s32["x"].dtype == np.float64  # read-out is always float64


def test_contact_overflow_raises(table61):
    # three disks in a row: the middle one touches two, capacity 1 must raise, never drop
    sc = S.Scene(L=20.0, x=[[9.0, 5.0], [9.999, 5.0], [10.998, 5.0]], v=np.zeros((3, 2)), omega=np.zeros(3),
                 diameter=np.ones(3), gravity=[[0.0, 0.0]])
    with pytest.raises(SimulationError, match="contact-slot overflow: disk 1"):
        sim = Simulation(sc, table61, contact_capacity=1)
        sim.run(10)


def test_divergence_is_detected():
    mat = M.from_restitution(0.7, 0.7, 5e4, 0.5)
    sc = S.binary_collision(v_rel=1.0)
    with pytest.raises(SimulationError, match="dt"):
        sim = Simulation(sc, mat, dt=2.0 * mat.tau_c, force_dt=True)  # far too coarse: unstable
        sim.run(100)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(integrator="rk4"), "integrator = 'rk4' is invalid"),
        (dict(precision="float16"), "precision = 'float16' is invalid"),
        (dict(dt=1e-2), r"dt = 0.01 is invalid: allowed range is dt <= 0.1"),
        (dict(dt=-1.0), "dt = -1.0 is invalid"),
        (dict(skin=0.0), "skin = 0.0 is invalid"),
        (dict(device="cuda"), "device = 'cuda' is invalid"),
        (dict(device="tpu"), "device = 'tpu' is invalid: .*allowed: cpu, cuda, cuda:N"),
        (dict(sliding="sticky"), "sliding = 'sticky' is invalid"),
    ],
)
def test_bad_engine_arguments(kwargs, match, table61):
    sc = S.binary_collision()
    with pytest.raises(M.ParameterError, match=match):
        Simulation(sc, table61, **kwargs)


def test_bad_scenes():
    with pytest.raises(M.ParameterError, match="initial positions overlap"):
        S.Scene(L=20.0, x=[[1.0, 1.0], [1.5, 1.0]], v=np.zeros((2, 2)), omega=[0, 0], diameter=[1, 1],
                gravity=[[0, 0]]).check_no_overlap()
    with pytest.raises(M.ParameterError, match="cannot place disk"):
        S.slope(2000, 0.45, floor="bumpy", n_s=100, alpha=0.5)
    with pytest.raises(M.ParameterError, match="sin_theta"):
        S.slope(10, 1.5, floor="bumpy", n_s=10)
    with pytest.raises(M.ParameterError, match="L = 3.0 is invalid for the cell list"):
        Simulation(S.binary_collision(L=3.0), M.TABLE_6_1)
    with pytest.raises(M.ParameterError, match="n_s"):
        S.Floor("bumpy", n_s=2)


def test_overlap_check_scales_to_large_scenes():
    """The set-up checks (eq. 6.1's placement, the overlap test) grow as N: a 200000-disk gas
    with one planted overlap (an N x N distance matrix would need 640 GB) and its periodic
    images across both edges; a 20000-disk slope (the placement compares each disk with the
    few placed within reach, the same draws as comparing with all)."""
    gas = S.gas(200000, 600.0, 500.0, seed=2, diameters=(0.8, 1.0))
    assert gas.overlaps() == []
    gas.x[7] = gas.x[123456] + [0.3, 0.0]
    gas.x[99, :] = [0.05, 250.0]
    gas.x[100, :] = [599.9, 250.0]  # 0.15 apart through the x period
    gas.x[5, :] = [300.0, 0.02]
    gas.x[6, :] = [300.0, 499.95]  # through the y period
    found = {(i, j) for i, j, _ in gas.overlaps()}
    assert {(7, 123456), (99, 100), (5, 6)} <= found
    slope = S.slope(20000, 0.45, floor="bumpy", n_s=10000, seed=3)  # 2 disks per unit length
    assert slope.overlaps() == []
    # a negative tol also reports gaps narrower than |tol| (the candidates reach that far)
    assert (7, 123456) in {(i, j) for i, j, _ in gas.overlaps(-0.2)}
    two = S.Scene(L=20.0, x=[[1.0, 1.0], [2.1, 1.0]], v=np.zeros((2, 2)), omega=[0, 0], diameter=[1, 1], gravity=[[0, 0]])
    assert two.overlaps() == [] and [(i, j) for i, j, _ in two.overlaps(-0.2)] == [(0, 1)]
    two.x[1] = [np.nan, 1.0]
    with pytest.raises(M.ParameterError, match=r"position of disk 1 .* allowed finite values"):
        two.overlaps()


def test_thesis_initial_condition():
    sc = S.slope(1000, 0.45, floor="bumpy", n_s=1000, alpha=3.5, seed=4)
    assert sc.L == pytest.approx(1002.0)
    np.testing.assert_allclose(sc.x[:, 0], 1.002 * np.arange(1000))  # eq. 6.1, L/N = 1.002
    y = sc.x[:, 1]
    assert y.min() >= 1.002 and y.max() < 1.002 + 3.5  # (1 + 2 eps) + alpha xi
    assert np.all(sc.v == 0) and np.all(sc.omega == 0)  # eq. 6.2
    lat = S.slope(100, 0.2, floor="flat", L=10.02, diameters=(0.8, 1.0), init="lattice", seed=1)
    assert 0.8 <= lat.diameter.min() and lat.diameter.max() <= 1.0
    assert not lat.overlaps()


@pytest.mark.parametrize("integrator", ["ab2", "gear3", "verlet"])
def test_specialised_build_equals_the_general_one(integrator):
    """mu = 0 compiles no tangential force and stores no u_t; forcing the general build on the
    same scene must give the same trajectory bit for bit (its tangential force is +-0 there)."""
    mat = M.from_restitution(0.7, 0.7, 5e4, 0.0)
    sc = S.slope(50, 0.45, floor="bumpy", n_s=50, seed=3)
    runs = []
    for tangential in (None, True):
        sim = Simulation(sc, mat, integrator=integrator, tangential=tangential)
        sim.run(3000)
        runs.append((sim.physics["tangential"], sim.state(), sim.observables()))
    assert runs[0][0] is False and runs[1][0] is True
    for key in ("x", "v", "omega"):
        assert np.array_equal(runs[0][1][key], runs[1][1][key])
    assert np.array_equal(runs[0][2].begun_floor, runs[1][2].begun_floor)
    assert runs[0][2].begun_floor.sum() > 0
