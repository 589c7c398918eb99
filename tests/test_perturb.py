"""The finite-amplitude kick (config ``perturb``; run._kick, Simulation.kick) and its analysis
(dispersion.kick_response): the kick's closed form, a du = 0 replica untouched bit for bit,
resume across the kick, bad input, and the response estimator on synthetic modes."""

import numpy as np
import pytest
import xarray as xr

from warpgran import registry
from warpgran.analysis import dispersion as D
from warpgran.material import ParameterError
from warpgran.run import simulate

# the clustering scene at ci scale (L = 100.2, 100 disks), a snapshot every row
BASE = ["scale=ci", "output.progress=none", "run.t_end=3", "output.every=0.25", "output.snapshot_every=0.25",
        "output.bin_width=10.02"]


def _open(d):
    return xr.open_zarr(d / "run.zarr", consolidated=False)


def test_kick_is_the_velocity_wave_less_its_mean_and_leaves_du0_untouched(tmp_path):
    """The kick row's v_x minus the unkicked run's is du (cos(2 pi m x / L + phase) - mean) per
    replica, exactly (positions agree up to the kick); a du = 0 replica stays bit for bit the
    unkicked run, before and after; u-bar is unchanged by the kick."""
    ref, kicked = tmp_path / "ref", tmp_path / "kick"
    simulate(registry.compose("clustering", BASE + ["run.replicas=2"]), str(ref))
    m = simulate(registry.compose("clustering", BASE + ["run.replicas=2", "perturb.t=1.5", "perturb.du=[0,0.8]",
                                                        "perturb.mode=2", "perturb.phase=0.3"]), str(kicked))
    # the analysis reads the batch by amplitude, not as one ensemble
    assert m["kick_du"] == [0.0, 0.8] and m["kick_replicas"] == [1, 1] and m["kick_mode"] == 2
    assert "linear_growth_rate" not in m and "stable_damping_rate" not in m
    a, b = _open(ref), _open(kicked)
    assert b.attrs["perturbed"]["du_replica"] == [0.0, 0.8] and b.attrs["perturbed"]["t"] == pytest.approx(1.5)
    assert [r["perturb_du"] for r in b.attrs["replicas"]] == [0.0, 0.8]
    rep = np.asarray(b["replica_of"].values)
    L = float(b.attrs["L"])
    i = int(np.flatnonzero(np.isclose(b["snap_time"].values, 1.5))[0])
    x = b["x"].values[i]
    assert np.array_equal(x, a["x"].values[i])  # the kick acts after the step: same positions
    dvx = b["vx"].values[i] - a["vx"].values[i]
    wave = np.cos(2 * np.pi * 2 * x / L + 0.3)
    for r, du in ((0, 0.0), (1, 0.8)):
        sel = rep == r
        assert np.allclose(dvx[sel], du * (wave[sel] - wave[sel].mean()), atol=1e-12)
        assert abs(dvx[sel].mean()) < 1e-12
    for v in ("x", "vx", "vy", "omega"):
        assert np.array_equal(a[v].values[:, rep == 0], b[v].values[:, rep == 0]), v
        assert not np.array_equal(a[v].values[-1, rep == 1], b[v].values[-1, rep == 1]), v


def test_kick_between_rows_and_resume_across_it(tmp_path):
    """A kick off the row cadence is given once; a run interrupted before it, or after it,
    resumes to the uninterrupted kicked run bit for bit."""
    over = BASE + ["perturb.t=1.3", "perturb.du=[0.6]"]
    ref = tmp_path / "ref"
    simulate(registry.compose("clustering", over), str(ref))
    a = _open(ref)
    assert a.attrs["perturbed"]["t"] == pytest.approx(1.3)
    assert not np.any(np.isclose(a["time"].values, 1.3))  # no row at the kick
    for cut_rows in (3, 7):  # before (t = 1.0 < 1.3) and after (t = 2.0) the kick
        cut = tmp_path / f"cut{cut_rows}"
        with pytest.raises(KeyboardInterrupt):
            simulate(registry.compose("clustering", over), str(cut), stop_after_rows=cut_rows)
        assert ("perturbed" in _open(cut).attrs) == (cut_rows == 7)
        simulate(registry.compose(None, [f"resume={cut}", "output.progress=none"]), "unused")
        b = _open(cut)
        for v in ("time", "energy", "x", "vx", "omega"):
            assert np.array_equal(a[v].values, b[v].values), (cut_rows, v)


@pytest.mark.parametrize(
    "override,match",
    [
        ("perturb.t=5", r"perturb.t = 5.0 is invalid: allowed range is 0 <= t < run.t_end = 3.0"),
        ("perturb.t=-1", r"perturb.t = -1.0 is invalid"),
        ("perturb.mode=0", r"perturb.mode = 0 is invalid: allowed integers 1 \.\.\. 5"),
        ("perturb.mode=9", r"perturb.mode = 9 is invalid"),
        ("perturb.du=[]", r"perturb.du = \[\] is invalid: allowed a non-empty list"),
        ("perturb.du=[0,fast]", r"perturb.du = \[0, 'fast'\] is invalid: allowed a number or a list of numbers"),
    ],
)
def test_bad_perturb_stops_naming_it(tmp_path, override, match):
    cfg = registry.compose("clustering", BASE + ["perturb.t=1"] + [override])
    with pytest.raises(ParameterError, match=match):
        simulate(cfg, str(tmp_path / "x"))
    assert not (tmp_path / "x" / "run.zarr").exists()


def test_perturb_is_refused_on_the_event_driven_engine(tmp_path):
    cfg = registry.compose("collisional_flow", ["scale=ci", "engine=event_driven", "perturb.t=1"])
    with pytest.raises(ParameterError, match="perturb.t is invalid with engine=event_driven"):
        simulate(cfg, str(tmp_path / "x"))


def _synthetic(gamma=3e-3, c=2.7, L=100.0, q=0.02, du=(0, 0.5, 1, 2), per=16, grow_above=None, seed=1):
    """Ornstein-Uhlenbeck noise of mode 1 (damping gamma, speed c, stationary |a| ~ q) plus a
    kicked response 0.1 du exp((s - i omega) t) after t = 500, s = -gamma, or +2e-3 for
    du >= grow_above; density in 20 bins, rows every 1."""
    rng = np.random.default_rng(seed)
    nb = 20
    x = (np.arange(nb) + 0.5) * L / nb
    t = np.arange(0, 1500.0)
    du_rep = np.repeat(np.asarray(du, float), per)
    R = du_rep.size
    w = 2 * np.pi * c / L
    z = np.zeros((t.size, R), complex)
    for i in range(1, t.size):
        z[i] = z[i - 1] * np.exp(-gamma - 1j * w) + q * np.sqrt(gamma) * (rng.normal(size=R) + 1j * rng.normal(size=R))
    s = np.where(du_rep >= (grow_above or np.inf), 2e-3, -gamma)
    kick = np.where(t[:, None] >= 500, 0.1 * du_rep * np.exp((s - 1j * w) * (t[:, None] - 500)), 0)
    dens = 1 + 2 * np.real((z + kick)[:, :, None] * np.exp(2j * np.pi * x / L))
    return t, dens, du_rep, L


def test_kick_response_recovers_the_linear_rate_and_speed():
    """Every kicked group relaxes at the mode's rate (-3e-3) and speed (2.7), within the stated
    tolerance: 15% (3 bootstrap errors) on the rate of the larger kicks, 1% on the speed."""
    t, dens, du, L = _synthetic()
    rows = D.kick_response(t, dens, L, 1, 500.0, du)
    assert [r["du"] for r in rows] == [0.0, 0.5, 1.0, 2.0]
    assert rows[0]["clustered"] == 0 and rows[0]["noise_amplitude"] == pytest.approx(0.02, rel=0.3)
    for r in rows[2:]:
        assert r["rate"] == pytest.approx(-3e-3, rel=0.15)
        assert abs(r["rate"] + 3e-3) < 3 * r["rate_err"] + 1e-4
        assert r["speed"] == pytest.approx(2.7, rel=0.01)
        assert r["peak_amplitude"] == pytest.approx(0.1 * r["du"], rel=0.2) and r["fit_span"] > 200
        assert r["clustered"] == 0


def test_kick_response_separates_growth_above_a_threshold():
    """A subcritical response (decay below du = 2, growth above) reads as rates of opposite sign,
    and the grown replicas count as clusters."""
    t, dens, du, L = _synthetic(grow_above=2.0)
    rows = {r["du"]: r for r in D.kick_response(t, dens, L, 1, 500.0, du)}
    assert rows[1.0]["rate"] == pytest.approx(-3e-3, rel=0.15)
    assert rows[2.0]["rate"] == pytest.approx(2e-3, rel=0.1) and rows[2.0]["clustered"] == 16
    assert rows[1.0]["clustered"] == 0


def test_kick_response_bad_input():
    t, dens, du, L = _synthetic(per=2)
    with pytest.raises(ValueError, match="t_kick = 100.0: allowed 200 <= t_kick"):
        D.kick_response(t, dens, L, 1, 100.0, du)
    with pytest.raises(ValueError, match=r"\(rows, replicas, bins\)"):
        D.kick_response(t, dens, L, 1, 500.0, du[:-1])
