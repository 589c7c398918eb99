"""warpgran.render on a small synthetic store (no Warp): PNG, GIF, XYZ, LAMMPS dump, errors."""

import os

import numpy as np
import pytest
from PIL import Image

from warpgran import render as R
from warpgran.store import SERIES, RunStore

L = 20.04
N_REP, N_PER = 2, 15  # 30 disks
N_SNAP, N_TIME = 5, 10
DT = 1e-3


def _snap_fields(k, rng):
    n = N_REP * N_PER
    x = np.mod(np.linspace(0.3, L - 0.3, n) + 0.7 * k, L)
    x[0] = L - 0.1  # disk 0 (replica 0) crosses x = L: drawn also near x = 0
    y = 1.0 + (np.arange(n) % 3) * 1.1 + 0.01 * k
    return {"x": x, "y": y, "vx": 1.0 + 0.1 * rng.standard_normal(n), "vy": 0.1 * rng.standard_normal(n),
            "omega": rng.standard_normal(n)}


def _make(run_dir, n_snap=N_SNAP, floor="bumpy"):
    os.makedirs(run_dir, exist_ok=True)
    rng = np.random.default_rng(1)
    n = N_REP * N_PER
    diam = np.where(np.arange(n) % 2 == 0, 1.0, 0.8)
    floor_x = 1.002 * np.arange(20) if floor == "bumpy" else None
    st = RunStore.create(os.path.join(run_dir, "run.zarr"), n_replicas=N_REP, diameter=diam,
                         replica=np.repeat(np.arange(N_REP), N_PER), L=L, bin_width=1.002, floor_x=floor_x,
                         attrs={"experiment": {"name": "synthetic"}, "dt": DT,
                                "floor": {"kind": floor, "diameter": 1.0}})
    nb = st.group["xbin"].shape[0]
    for i in range(N_TIME):
        row = {"time": 0.5 * i}
        for name, (dims, dtype) in SERIES.items():
            shape = tuple({"replica": N_REP, "xbin": nb}[d] for d in dims)
            row[name] = np.full(shape, i, dtype)
        row["density"] = (N_PER / L) * (1.0 + 0.5 * np.sin(np.linspace(0, 2 * np.pi, nb) + i))[None, :].repeat(N_REP, 0)
        st.append_row(row)
    snaps = []
    for k in range(n_snap):
        f = _snap_fields(k, rng)
        snaps.append(f)
        st.append_snapshot(k * 1.0, k * 1000, f)
    st.flush(steps_done=N_TIME)
    st.set_status("complete")
    return snaps


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = str(tmp_path_factory.mktemp("run"))
    snaps = _make(d)
    return d, snaps


def test_snapshot_png(run_dir):
    d, _ = run_dir
    assert R.main([d]) == 0
    png = os.path.join(d, f"snapshot_{N_SNAP - 1}.png")
    with Image.open(png) as im:
        im.verify()
    with Image.open(png) as im:
        assert im.size[0] > 100 and im.size[1] > 50
    # the store path itself, an explicit snapshot, --out, enlarge and spin colours
    out = os.path.join(d, "s0.png")
    assert R.main([os.path.join(d, "run.zarr"), "--snapshot", "0", "--color", "spin", "--enlarge", "3",
                   "--out", out]) == 0
    assert os.path.getsize(out) > 1000


def test_draw_snapshot_api(run_dir):
    d, snaps = run_dir
    ax = R.draw_snapshot(d, snap=2, color="none", enlarge=2.0, replica=1)
    # replica 1's disks only, plus periodic images; x axis compressed by 2
    assert ax.get_xlim() == pytest.approx((0.0, L / 2))
    disk_coll = ax.collections[-1]
    offs = disk_coll.get_offsets()
    assert len(offs) >= N_PER
    np.testing.assert_allclose(np.sort(offs[:N_PER, 1]), np.sort(snaps[2]["y"][N_PER:]))
    assert "t = 2" in ax.get_title()
    R.plt.close(ax.figure)


def test_periodic_images():
    xs, idx = R.periodic_images(np.array([L - 0.1, 5.0, 0.2]), np.array([0.5, 0.5, 0.4]), L)
    # originals first, then images of disks reaching below x = 0 (+L), then beyond x = L (-L)
    assert list(idx) == [0, 1, 2, 2, 0]
    np.testing.assert_allclose(xs, [L - 0.1, 5.0, 0.2, L + 0.2, -0.1])
    # the disk at L - 0.1 (radius 0.5) is drawn also centred at -0.1, i.e. it shows on [0, 0.4]
    assert xs[idx == 0].min() == pytest.approx(-0.1)
    # x is wrapped into [0, L) first; a disk far from the ends has no image ...
    xs, idx = R.periodic_images(np.array([5.0, L + 1.0]), 0.5, L)
    assert list(idx) == [0, 1] and xs == pytest.approx([5.0, 1.0])
    # ... unless its drawn half-width (radius x enlarge) reaches an end
    xs, idx = R.periodic_images(np.array([5.0]), 6.0, L)
    assert list(idx) == [0, 0] and xs == pytest.approx([5.0, 5.0 + L])


def test_periodic_image_drawn(run_dir):
    d, _ = run_dir
    ax = R.draw_snapshot(d, snap=0, color="speed")
    offs = ax.collections[-1].get_offsets()
    near0 = offs[(np.abs(offs[:, 0] + 0.1) < 1e-9)]
    assert len(near0) == 1  # disk 0 at x = L - 0.1 also drawn at x = -0.1
    R.plt.close(ax.figure)


def test_animation_gif(run_dir):
    d, _ = run_dir
    assert R.main([d, "--animate", "--fps", "5"]) == 0
    with Image.open(os.path.join(d, "animation.gif")) as im:
        assert im.n_frames == N_SNAP
    out = os.path.join(d, "every2.gif")
    assert R.main([d, "--animate", "--every", "2", "--out", out]) == 0
    with Image.open(out) as im:
        assert im.n_frames == 3  # snapshots 0, 2, 4


def _parse_xyz(path):
    frames = []
    with open(path) as f:
        lines = f.read().splitlines()
    i = 0
    while i < len(lines):
        n = int(lines[i])
        comment = lines[i + 1]
        rows = [ln.split() for ln in lines[i + 2:i + 2 + n]]
        frames.append((comment, rows))
        i += 2 + n
    return frames


def test_xyz(run_dir):
    d, snaps = run_dir
    assert R.main([d, "--xyz"]) == 0
    frames = _parse_xyz(os.path.join(d, "trajectory.xyz"))
    assert len(frames) == N_SNAP
    for k, (comment, rows) in enumerate(frames):
        assert len(rows) == N_PER + 20
        assert f'Lattice="{L:.10g} 0 0 0 ' in comment
        assert "Properties=species:S:1:pos:R:3:velo:R:3:radius:R:1:omega:R:1" in comment
        assert f"Time={float(k):.10g}" in comment
        disks = [r for r in rows if r[0] == "D"]
        floor = [r for r in rows if r[0] == "F"]
        assert len(disks) == N_PER and len(floor) == 20
        a = np.array([[float(v) for v in r[1:]] for r in disks])
        s = snaps[k]
        np.testing.assert_allclose(a[:, 0], s["x"][:N_PER], rtol=1e-9)
        np.testing.assert_allclose(a[:, 1], s["y"][:N_PER], rtol=1e-9)
        np.testing.assert_allclose(a[:, 2], 0.0)
        np.testing.assert_allclose(a[:, 3], s["vx"][:N_PER], rtol=1e-9)
        np.testing.assert_allclose(a[:, 4], s["vy"][:N_PER], rtol=1e-9)
        np.testing.assert_allclose(a[:, 6], np.where(np.arange(N_PER) % 2 == 0, 0.5, 0.4))
        np.testing.assert_allclose(a[:, 7], s["omega"][:N_PER], rtol=1e-9)
        f = np.array([[float(v) for v in r[1:]] for r in floor])
        np.testing.assert_allclose(f[:, 0], 1.002 * np.arange(20))
        np.testing.assert_allclose(f[:, 6], 0.5)
        # the cell holds every disk: H above the highest disk top
        H = float(comment.split('Lattice="')[1].split()[4])
        y0 = float(comment.split('Origin="')[1].split()[1])
        assert y0 == pytest.approx(-0.5)
        assert np.all(a[:, 1] + a[:, 6] <= y0 + H)


def test_lammps_dump(run_dir):
    d, snaps = run_dir
    assert R.main([d, "--lammps-dump", "--replica", "1"]) == 0
    lines = open(os.path.join(d, "trajectory.dump")).read().splitlines()
    n_atoms = N_PER + 20
    per = 9 + n_atoms
    assert len(lines) == N_SNAP * per
    for k in range(N_SNAP):
        b = lines[k * per:(k + 1) * per]
        assert b[0] == "ITEM: TIMESTEP" and int(b[1]) == round(k / DT)
        assert b[2] == "ITEM: NUMBER OF ATOMS" and int(b[3]) == n_atoms
        assert b[4] == "ITEM: BOX BOUNDS pp ff pp"
        assert [float(v) for v in b[5].split()] == pytest.approx([0.0, L])
        assert b[8] == "ITEM: ATOMS id type x y z vx vy vz radius omegaz"
        a = np.array([[float(v) for v in r.split()] for r in b[9:]])
        np.testing.assert_array_equal(a[:, 0], np.arange(1, n_atoms + 1))
        np.testing.assert_array_equal(a[:, 1], [1] * N_PER + [2] * 20)
        s = snaps[k]
        np.testing.assert_allclose(a[:N_PER, 2], s["x"][N_PER:], rtol=1e-9)
        np.testing.assert_allclose(a[:N_PER, 3], s["y"][N_PER:], rtol=1e-9)
        np.testing.assert_allclose(a[:N_PER, 5], s["vx"][N_PER:], rtol=1e-9)
        np.testing.assert_allclose(a[:N_PER, 9], s["omega"][N_PER:], rtol=1e-9)
        np.testing.assert_allclose(a[N_PER:, 2], 1.002 * np.arange(20))


def test_spacetime(run_dir):
    d, _ = run_dir
    ax = R.spacetime_density(d, replica=0)
    img = ax.images[0]
    assert img.get_cmap().name == "Greys"
    assert img.norm.vmin == 0.0 and img.norm.vmax == 2.0
    arr = np.asarray(img.get_array())
    assert arr.shape == (N_TIME, 20)
    assert arr.mean() == pytest.approx(1.0, rel=1e-5)  # normalised by the mean density
    R.plt.close(ax.figure)
    assert R.main([d, "--spacetime"]) == 0
    assert os.path.getsize(os.path.join(d, "spacetime.png")) > 1000


def test_flat_floor_inferred(tmp_path):
    d = str(tmp_path / "flat")
    _make(d, n_snap=1, floor="flat")
    assert R.main([d]) == 0
    assert os.path.exists(os.path.join(d, "snapshot_0.png"))


def _err(capsys, argv):
    with pytest.raises(SystemExit) as e:
        R.main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


def test_errors(tmp_path, capsys, run_dir):
    d, _ = run_dir
    empty = str(tmp_path / "nostore")
    os.makedirs(empty)
    assert "no run store" in _err(capsys, [empty])
    assert "does not exist" in _err(capsys, [str(tmp_path / "missing")])
    assert "snapshot 7 is out of range" in _err(capsys, [d, "--snapshot", "7"])
    assert "snapshot -6 is out of range" in _err(capsys, [d, "--snapshot", "-6"])
    assert "replica 2 is out of range" in _err(capsys, [d, "--replica", "2"])
    nosnap = str(tmp_path / "nosnap")
    _make(nosnap, n_snap=0)
    assert "has no snapshots" in _err(capsys, [nosnap])
    assert "has no snapshots" in _err(capsys, [nosnap, "--xyz"])
    assert "has no snapshots" in _err(capsys, [nosnap, "--animate"])
