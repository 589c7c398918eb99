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
    m = simulate(registry.compose("clustering", BASE + ["run.replicas=2", "perturb.t=1.5", "perturb.amplitude=[0,0.8]",
                                                        "perturb.mode=2", "perturb.phase=0.3"]), str(kicked))
    # the analysis reads the batch by amplitude, not as one ensemble
    assert m["kick_amplitude"] == [0.0, 0.8] and m["kick_replicas"] == [1, 1] and m["kick_mode"] == 2
    assert "linear_growth_rate" not in m and "stable_damping_rate" not in m
    assert m["onset_from"] == pytest.approx(2.25) and m["replicas_clustered"] == 0  # the kick is no onset (a short run: half its rest)
    a, b = _open(ref), _open(kicked)
    assert b.attrs["perturbed"]["amplitude_replica"] == [0.0, 0.8] and b.attrs["perturbed"]["t"] == pytest.approx(1.5)
    assert [r["perturb_amplitude"] for r in b.attrs["replicas"]] == [0.0, 0.8]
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
    over = BASE + ["perturb.t=1.3", "perturb.amplitude=[0.6]"]
    ref = tmp_path / "ref"
    simulate(registry.compose("clustering", over), str(ref))
    a = _open(ref)
    assert a.attrs["perturbed"]["t"] == pytest.approx(1.3)
    assert not np.any(np.isclose(a["time"].values, 1.3))  # no row at the kick
    for cut_rows in (3, 7):  # cut at t = 0.75, before the kick, and at t = 1.75, after it
        cut = tmp_path / f"cut{cut_rows}"
        with pytest.raises(KeyboardInterrupt):
            simulate(registry.compose("clustering", over), str(cut), stop_after_rows=cut_rows)
        assert ("perturbed" in _open(cut).attrs) == (cut_rows == 7)
        simulate(registry.compose(None, [f"resume={cut}", "output.progress=none"]), "unused")
        b = _open(cut)
        for v in ("time", "energy", "x", "vx", "omega"):
            assert np.array_equal(a[v].values, b[v].values), (cut_rows, v)


def test_a_kill_after_the_kick_before_a_checkpoint_gives_the_kick_again(tmp_path):
    """The checkpoint, not the store's attribute, says whether the kick was given: a run killed
    after writing ``perturbed`` but before its next checkpoint resumes from before the kick
    and gives it (ends equal to the uninterrupted kicked run)."""
    from warpgran.store import RunStore

    over = BASE + ["perturb.t=1.3", "perturb.amplitude=[0.6]"]
    simulate(registry.compose("clustering", over), str(tmp_path / "ref"))
    cut = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        simulate(registry.compose("clustering", over), str(cut), stop_after_rows=3)  # checkpoint at t = 0.75
    st = RunStore.open(str(cut / "run.zarr"))
    st.set_attrs(perturbed={"kind": "velocity", "t": 1.3, "step": 13000, "mode": 1, "phase": 0.0,
                            "amplitude_replica": [0.6]})  # as a kill right after the kick would leave it
    simulate(registry.compose(None, [f"resume={cut}", "output.progress=none"]), "unused")
    a, b = _open(tmp_path / "ref"), _open(cut)
    assert b.attrs["perturbed"]["t"] == pytest.approx(1.3)
    for v in ("time", "energy", "x", "vx"):
        assert np.array_equal(a[v].values, b[v].values), v


def test_a_kick_at_t0_shows_in_the_first_row(tmp_path):
    simulate(registry.compose("clustering", BASE + ["perturb.t=0", "perturb.amplitude=[0.5]"]), str(tmp_path / "k"))
    simulate(registry.compose("clustering", BASE), str(tmp_path / "r"))
    k, r = _open(tmp_path / "k"), _open(tmp_path / "r")
    L = float(k.attrs["L"])
    x = r["x"].values[0]
    assert np.array_equal(k["x"].values[0], x)
    assert np.allclose(k["vx"].values[0] - r["vx"].values[0], 0.5 * (np.cos(2 * np.pi * x / L) - np.cos(2 * np.pi * x / L).mean()))


def test_kick_response_starts_as_continuity_says(tmp_path):
    """Eq. 5.1: a velocity wave A cos(k x + phase) starts the density mode as
    delta a_m = -i e^(i phase) (k A / 2) s, s the time since the kick (from the disks' own
    positions, the kicked run less the unkicked one of the same seed). The ratio to that,
    extrapolated from the first four rows (s = 0.05 ... 0.2) to s = 0, is 1 within 3%, its phase
    within 0.05 rad. (Collisions then damp the velocity wave: the ratio falls by ~0.5 per unit
    time, 0.85 by s = 0.35 on this flow.)"""
    base = ["scale=ci", "output.progress=none", "run.replicas=1", "output.every=0.05", "output.snapshot_every=0.05",
            "run.t_end=3.25", "experiment.analysis=none"]
    simulate(registry.compose("kick_response", base + ["perturb.t=null"]), str(tmp_path / "ref"))
    simulate(registry.compose("kick_response", base + ["perturb.kind=velocity", "perturb.amplitude=[1.5]",
                                                       "perturb.phase=0.7"]),
             str(tmp_path / "k"))
    a, b = _open(tmp_path / "ref"), _open(tmp_path / "k")
    L = float(a.attrs["L"])
    k = 2 * np.pi / L
    s = a["snap_time"].values - 3.0
    da = (np.exp(-1j * k * b["x"].values).mean(axis=1) - np.exp(-1j * k * a["x"].values).mean(axis=1))
    sel = np.flatnonzero(s > 1e-9)[:4]
    ratio = np.abs(da[sel]) / (k * 1.5 * s[sel] / 2)
    assert np.polyval(np.polyfit(s[sel], ratio, 1), 0.0) == pytest.approx(1.0, abs=0.03), ratio
    assert np.all(np.abs(np.angle(da[sel] * np.exp(-1j * (0.7 - np.pi / 2)))) < 0.05)


def test_kick_response_of_grown_clusters_counts_them_and_stops_the_fit_where_they_dephase():
    """Kicks of A >= 2 grow (+1e-2) and saturate at |a| = 0.4, each replica's cluster drifting at
    its own speed (5% spread): the group counts every replica clustered, its rate is the growth
    before the dephasing (not a spurious decay), and the pooled linear row leaves it out."""
    rng = np.random.default_rng(3)
    L, nb = 500.0, 50
    x = (np.arange(nb) + 0.5) * L / nb
    t = np.arange(0, 1600.0)
    amp = np.repeat([0.0, 0.5, 1.0, 2.0], 8)
    R = amp.size
    c = 2.7 * (1 + 0.05 * rng.normal(size=R))
    s = t[:, None] - 500
    grow = 0.04 * amp * np.exp(1e-2 * s) / np.sqrt(1 + (0.04 * amp * np.exp(1e-2 * s) / 0.4) ** 2)
    decay = 0.04 * amp * np.exp(-3e-3 * s)
    resp = np.where(amp >= 2, grow, decay) * np.exp(-2j * np.pi * c * s / L)
    noise = 0.01 * (rng.normal(size=(t.size, R)) + 1j * rng.normal(size=(t.size, R)))
    aa = np.where(s >= 0, resp, 0) + noise
    dens = 1 + 2 * np.real(aa[:, :, None] * np.exp(2j * np.pi * x / L))
    rows = {r["amplitude"]: r for r in D.kick_response(t, dens, L, 1, 500.0, amp)}
    assert rows[2.0]["clustered"] == 8 and rows[1.0]["clustered"] == 0
    assert rows[2.0]["rate"] > 0 and rows[2.0]["power_rate"] > 0
    assert rows["linear"]["replicas"] == 16  # A = 0.5 and 1
    assert rows["linear"]["rate"] == pytest.approx(-3e-3, rel=0.15)
    few = D.kick_response(t, dens[:, :2], L, 1, 500.0, amp[:2] * 0 + 1.0)
    assert np.isnan(few[0]["rate"]) and few[0]["replicas"] == 2  # below KICK_MIN_REPLICAS


@pytest.mark.parametrize(
    "override,match",
    [
        ("perturb.t=5", r"perturb.t = 5.0 is invalid: allowed range is 0 <= t < run.t_end = 3.0"),
        ("perturb.t=-1", r"perturb.t = -1.0 is invalid"),
        ("perturb.mode=0", r"perturb.mode = 0 is invalid: allowed range is an integer >= 1"),
        ("perturb.mode=5", r"perturb.mode = 5 is invalid"),
        ("run.stop_when=phase_decided", r"perturb.t is invalid with run.stop_when = phase_decided"),
        ("scenario.rho_values=[0.8,1.0]", r"perturb.t is invalid with scenario.sin_theta_values or rho_values"),
        ("perturb.amplitude=[]", r"perturb.amplitude = \[\] is invalid: allowed a non-empty list"),
        ("perturb.amplitude=[0,fast]", r"perturb.amplitude = \[0, 'fast'\] is invalid: allowed a non-empty list of finite numbers"),
        ("perturb.kind=pressure", r"perturb.kind = 'pressure' is invalid: allowed velocity, density"),
        ("perturb.amplitude=[0,1e6]", r"invalid for kind=velocity: allowed \|A\| <= 50"),
        ("+perturb.amp=1", r"perturb.amp is not a setting: allowed keys of perturb are amplitude, kind"),
        ("+run.speed=2", r"run.speed is not a setting: allowed keys of run are"),
        ("perturb.kind=density perturb.amplitude=[0.5,1.2]", r"allowed \|A\| < 1"),
    ],
)
def test_bad_perturb_stops_naming_it(tmp_path, override, match):
    cfg = registry.compose("clustering", BASE + ["perturb.t=1"] + override.split())
    with pytest.raises(ParameterError, match=match):
        simulate(cfg, str(tmp_path / "x"))
    assert not (tmp_path / "x" / "run.zarr").exists()


def _lattice(L, cols, rows, seed=0):
    """Unit disks on a jittered square lattice of spacing L / cols (>= 1.5) in x and 1.5 in y,
    from y = 1: none overlap (jitter +-0.2)."""
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid((np.arange(cols) + 0.5) * L / cols, 1.0 + 1.5 * np.arange(rows))
    return np.stack([gx.ravel(), gy.ravel()], axis=1) + rng.uniform(-0.2, 0.2, (cols * rows, 2))


def test_density_kick_makes_the_density_wave_and_keeps_overlaps_at_the_flows_own():
    """The displacement xi = -(A / k) sin(k x + phase) makes a_m = e^(i phase) J_1(A) in
    expectation for uniform disks (A / 2 to first order, eq. 5.1): within 3 standard errors over
    1600 disks at A = 0.5 (J_1 = 0.2423). The disks it pushes into each other are pushed apart:
    no overlap after the kick exceeds the deepest before it (none here)."""
    from scipy.special import j1

    from warpgran import perturb as P
    from warpgran.scene import Floor

    L = 300.0
    x = _lattice(L, 200, 8)
    n = x.shape[0]
    rep = np.zeros(n, np.int32)
    r = np.full(n, 0.5)
    k = 2 * np.pi / L
    new, rep_out = P.density_kick(x, r, rep, L, Floor("flat"), 1, 0.4, np.array([0.5]))
    assert rep_out["overlap_before"] == 0.0 and rep_out["overlap_after"] <= 1e-3
    assert 0 < rep_out["pushed_disks"] < n  # the crest is compressed to spacing 0.75: pushed apart
    a0 = np.exp(-1j * k * x[:, 0]).mean()
    a1 = np.exp(-1j * k * new[:, 0]).mean()
    want = np.exp(0.4j) * j1(0.5)
    assert abs((a1 - a0) - want) < 3 * 0.5 / np.sqrt(2 * n), (a1 - a0, want)
    moved = np.abs(((new[:, 0] - x[:, 0]) + L / 2) % L - L / 2 + (0.5 / k) * np.sin(k * x[:, 0] + 0.4)) > 1e-9
    assert moved.sum() == rep_out["pushed_disks"]  # every other disk moved by xi exactly
    assert np.all(new[:, 1] >= 0.5 - 1e-3)  # none pushed into the flat floor


def test_density_kick_too_strong_for_a_packed_row_stops_naming_the_amplitude():
    from warpgran import perturb as P
    from warpgran.scene import Floor

    n, L = 60, 61.0  # a touching row: compressing it by 90% cannot be undone locally
    x = np.stack([np.arange(n) * L / n, np.full(n, 0.5)], axis=1)
    with pytest.raises(ParameterError, match=r"perturb.amplitude = \[0.9\] is invalid for this flow"):
        P.density_kick(x, np.full(n, 0.5), np.zeros(n, np.int32), L, Floor("flat"), 1, 0.0, np.array([0.9]), sweeps=20)


def test_density_kick_in_a_run_resumes_and_records_its_report(tmp_path):
    over = BASE + ["perturb.t=1.5", "perturb.kind=density", "perturb.amplitude=[0,0.4]", "run.replicas=2"]
    m = simulate(registry.compose("clustering", over), str(tmp_path / "a"))
    b = _open(tmp_path / "a")
    kick = b.attrs["perturbed"]
    assert kick["kind"] == "density" and kick["overlap_after"] <= kick["overlap_before"] + 1e-3
    assert m["kick_kind"] == "density" and m["kick_amplitude"] == [0.0, 0.4]
    rep = np.asarray(b["replica_of"].values)
    i = int(np.flatnonzero(np.isclose(b["snap_time"].values, 1.5))[0])
    L = float(b.attrs["L"])
    a = [np.exp(-2j * np.pi * b["x"].values[j][rep == 1] / L).mean() for j in (i - 1, i)]
    assert abs(a[1] - a[0]) == pytest.approx(0.2, rel=0.5)  # J_1(0.4) = 0.196 (100 disks: +-0.04, one row apart)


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
    assert [r["amplitude"] for r in rows] == [0.0, 0.5, 1.0, 2.0, "linear"]
    assert rows[0]["clustered"] == 0 and rows[0]["noise_amplitude"] == pytest.approx(0.02, rel=0.3)
    for r in rows[2:]:  # A = 1, 2 and the pooled linear response
        assert r["rate"] == pytest.approx(-3e-3, rel=0.15)
        assert r["power_rate"] == pytest.approx(-3e-3, rel=0.2)
        assert abs(r["rate"] + 3e-3) < 3 * r["rate_err"] + 1e-4
        assert r["speed"] == pytest.approx(2.7, rel=0.01)
        assert r["peak"] == pytest.approx(0.1 * (1.0 if r["amplitude"] == "linear" else r["amplitude"]), rel=0.2)
        assert r["fit_span"] > 200
        assert r["clustered"] == 0


def test_kick_response_separates_growth_above_a_threshold():
    """A subcritical response (decay below du = 2, growth above) reads as rates of opposite sign,
    and the grown replicas count as clusters."""
    t, dens, du, L = _synthetic(grow_above=2.0)
    rows = {r["amplitude"]: r for r in D.kick_response(t, dens, L, 1, 500.0, du)}
    assert rows[1.0]["rate"] == pytest.approx(-3e-3, rel=0.15)
    assert rows[2.0]["rate"] == pytest.approx(2e-3, rel=0.1) and rows[2.0]["clustered"] == 16
    assert rows[1.0]["clustered"] == 0


def test_kick_response_bad_input():
    t, dens, du, L = _synthetic(per=2)
    with pytest.raises(ValueError, match="t_kick = 100.0: allowed 200 <= t_kick"):
        D.kick_response(t, dens, L, 1, 100.0, du)
    with pytest.raises(ValueError, match=r"\(rows, replicas, bins\)"):
        D.kick_response(t, dens, L, 1, 500.0, du[:-1])


def test_paired_batch_gives_every_kicked_replica_an_identical_unkicked_twin(tmp_path):
    over = BASE + ["run.replicas=4", "perturb.t=1.5", "perturb.amplitude=[0,0.5]", "perturb.paired=true"]
    simulate(registry.compose("clustering", over), str(tmp_path / "p"))
    b = _open(tmp_path / "p")
    assert [r["seed"] for r in b.attrs["replicas"]] == [0, 0, 1, 1]
    assert b.attrs["perturbed"]["twin_replica"] == [0, 0, 2, 2]
    rep = np.asarray(b["replica_of"].values)
    before = b["snap_time"].values < 1.5 - 1e-9
    y = b["y"].values
    assert np.array_equal(y[before][:, rep == 0], y[before][:, rep == 1])  # twins up to the kick
    assert not np.array_equal(y[-1, rep == 0], y[-1, rep == 1])
    assert not np.array_equal(y[0, rep == 0], y[0, rep == 2])  # another seed: other random heights
    with pytest.raises(ParameterError, match="perturb.paired = true is invalid"):
        simulate(registry.compose("clustering", BASE + ["run.replicas=3", "perturb.t=1", "perturb.amplitude=[0,0.5]",
                                                        "perturb.paired=true"]), str(tmp_path / "x"))
    with pytest.raises(ParameterError, match="amplitudes include 0"):
        simulate(registry.compose("clustering", BASE + ["run.replicas=2", "perturb.t=1", "perturb.amplitude=[0.2,0.5]",
                                                        "perturb.paired=true"]), str(tmp_path / "y"))


def test_paired_twins_cut_the_noise_early_on():
    """Twins share the mode's value at the kick, which then relaxes at the mode's own rate, so
    the difference's noise grows as (2 P (1 - exp(-2 gamma s)))^(1/2): 20 after a small kick
    (0.03 against noise |a| ~ 0.028) the paired replicas' rms is the response itself, the
    unpaired one's is mostly noise; the paired rate is -3e-3 within 35% and 3 bootstrap errors
    (8 seeds). (Over a 300-long fit
    the gain in the rate's error is modest, 1-1.5x on such data: the twins' shared part fades
    at the rate being measured.)"""
    rng = np.random.default_rng(5)
    L, nb, gamma = 100.0, 20, 3e-3
    x = (np.arange(nb) + 0.5) * L / nb
    t = np.arange(0, 1300.0)
    n_seed = 8

    def ou(n):
        z = np.zeros((t.size, n), complex)
        for i in range(1, t.size):
            z[i] = z[i - 1] * np.exp(-gamma) + 0.02 * np.sqrt(gamma) * (rng.normal(size=n) + 1j * rng.normal(size=n))
        return z

    base, own = ou(n_seed), ou(n_seed)
    s = np.maximum(t - 500, 0)[:, None]
    keep = np.where(t[:, None] < 500, 1.0, np.exp(-gamma * s))  # the shared part relaxes at gamma
    response = 0.03 * np.exp(-gamma * s)
    kicked = base * keep + own * np.sqrt(1 - keep**2) + np.where(t[:, None] >= 500, response, 0)
    a = np.empty((t.size, 2 * n_seed), complex)
    a[:, 0::2], a[:, 1::2] = base, kicked
    amp = np.tile([0.0, 1.0], n_seed)
    twin = np.repeat(np.arange(0, 2 * n_seed, 2), 2)
    dens = 1 + 2 * np.real(a[:, :, None] * np.exp(2j * np.pi * x / L))
    paired = {r["amplitude"]: r for r in D.kick_response(t, dens, L, 1, 500.0, amp, twin_replica=twin)}[1.0]
    plain = {r["amplitude"]: r for r in D.kick_response(t, dens, L, 1, 500.0, amp)}[1.0]
    i = int(np.flatnonzero(t == 520)[0])
    want = 0.03 * np.exp(-20 * gamma)
    assert paired["rms_response"][i] < 1.15 * want and plain["rms_response"][i] > 1.3 * want
    assert paired["rms"][i] == pytest.approx(plain["rms"][i])  # each replica's own |a|, twins or not
    assert paired["rate"] == pytest.approx(-gamma, rel=0.35) and abs(paired["rate"] + gamma) < 3 * paired["rate_err"]
    with pytest.raises(ValueError, match="twin_replica"):
        D.kick_response(t, dens, L, 1, 500.0, amp, twin_replica=np.arange(2 * n_seed))


def test_a_density_kick_the_flow_cannot_take_fails_the_run_and_keeps_its_store(tmp_path, monkeypatch):
    from warpgran import perturb as P
    from warpgran.engine import SimulationError

    monkeypatch.setattr(P, "DENSITY_SWEEPS", 1)  # (the real flows that failed took 200 sweeps: L = 561, A = 0.9)
    # the frictional flow: rows of ten disks ~1 apart compressed by 90% along the slope, one sweep of pushes
    over = ["scale=ci", "output.progress=none", "run.t_end=2", "run.t_avg_start=0", "perturb.t=1", "perturb.kind=density",
            "perturb.amplitude=[0.9]", "experiment.analysis=none"]
    with pytest.raises(SimulationError, match=r"at t = 1[.0-9]*: perturb.amplitude = \[0.9\] is invalid for this flow"):
        simulate(registry.compose("frictional_flow", over), str(tmp_path / "f"))
    b = _open(tmp_path / "f")
    assert b.attrs["status"] == "failed" and "perturb.amplitude" in b.attrs["message"]
    assert b["time"].size >= 2 and not b.attrs.get("perturbed")  # the rows up to the kick are kept


def test_a_strong_density_kick_leaves_no_disk_below_the_bumpy_floor(tmp_path):
    """A = 0.99 on the dilute ci flow: the pushes resolve the overlaps and no disk is pushed
    through the bumpy floor (the run goes on without a below-floor error)."""
    simulate(registry.compose("clustering", BASE + ["perturb.t=1.5", "perturb.kind=density",
                                                    "perturb.amplitude=[0.99]"]), str(tmp_path / "k"))
    b = _open(tmp_path / "k")
    assert b.attrs["status"] == "complete" and b.attrs["perturbed"]["overlap_after"] <= (
        b.attrs["perturbed"]["overlap_before"] + 1e-3)
    assert np.all(b["y"].values > 0)


@pytest.mark.parametrize("t_kick", [0.0, 1.5])
def test_a_ctrl_c_held_off_until_the_kick_is_done_loses_no_row(tmp_path, monkeypatch, t_kick):
    """A Ctrl-C during the kick is raised when the kick is done, before the kick's row is
    written: the resumed run writes it, and ends equal to the uninterrupted run."""
    import warpgran.run as R

    over = BASE + [f"perturb.t={t_kick}", "perturb.amplitude=[0.6]"]
    simulate(registry.compose("clustering", over), str(tmp_path / "ref"))
    real = R._kick

    def kick_then_ctrl_c(*args):
        real(*args)
        raise KeyboardInterrupt("held off until the kick was done")

    monkeypatch.setattr(R, "_kick", kick_then_ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        simulate(registry.compose("clustering", over), str(tmp_path / "cut"))
    monkeypatch.setattr(R, "_kick", real)
    simulate(registry.compose(None, [f"resume={tmp_path / 'cut'}", "output.progress=none"]), "unused")
    a, b = _open(tmp_path / "ref"), _open(tmp_path / "cut")
    for v in ("time", "energy", "x", "vx", "snap_time"):
        assert np.array_equal(a[v].values, b[v].values), v
