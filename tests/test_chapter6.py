"""Chapter 6: the classification rule, the order parameter, and ci-scale experiment runs."""

import json

import numpy as np
import pytest
import xarray as xr

from warpgran import registry
from warpgran.analysis.chapter6 import classify_phase, majority, onset_time, order_parameter
from warpgran.run import simulate


def test_classifier_on_synthetic_traces():
    t = np.linspace(0, 20000, 2001)
    rng = np.random.default_rng(0)
    grow = 0.05 * t + rng.normal(0, 1, t.size) ** 2  # passes 500 at t = 10000
    b, td = classify_phase(t, grow)
    assert b == "accelerated" and 9000 < td < 11000
    decay = 5.0 * np.exp(-t / 50.0)  # below 1e-6 at t = 50 ln(5e6) = 771
    b, td = classify_phase(t, decay)
    assert b == "stopped" and td == pytest.approx(780, abs=20)
    steady = 5.0 + rng.normal(0, 1, t.size)
    assert classify_phase(t, steady) == ("uniform", 20000.0)
    # the decision uses only t <= 20000, and the earlier of the two events
    assert classify_phase(np.r_[t, 25000.0], np.r_[steady, 1e4])[0] == "uniform"
    assert majority(["uniform"] * 6 + ["stopped"] * 4) == "uniform"
    assert majority(["uniform"] * 5 + ["stopped"] * 5) == "mixed"
    # an interrupted run (planned to t = 20000, cut at 2000) leaves the undecided undecided
    cut = t <= 2000
    assert classify_phase(t[cut], steady[cut], t_planned=20000.0) == ("undecided", 2000.0)
    assert classify_phase(t[cut], steady[cut], t_planned=2000.0)[0] == "uniform"  # a short run by design
    assert classify_phase(t[cut], grow[cut], t_planned=20000.0)[0] == "undecided"  # passes 500 only at t ~ 1e4
    assert majority(["undecided"] * 6 + ["stopped"] * 4) == "undecided"


def test_order_parameter_limits():
    rng = np.random.default_rng(1)
    L, n, bins = 1002.0, 1000, 100
    uniform = np.histogram(rng.uniform(0, L, n), bins=bins, range=(0, L))[0]
    assert order_parameter(uniform) < 0.15  # ~ 1/sqrt(N) fluctuations only
    cluster = np.histogram(rng.uniform(500, 505, n), bins=bins, range=(0, L))[0]  # one packed cluster
    assert order_parameter(cluster) > 0.95
    lattice = np.full(bins, 10.0)
    assert order_parameter(lattice) < 1e-12
    t = np.arange(100.0)
    a = np.where(t < 60, 0.03, 0.8)
    assert onset_time(t, a)[0] == 60.0
    # a cluster that grows over a while and then saturates (as on the L = 1002 slope): the onset
    # is the half-way crossing, not hidden by a baseline taken over the growth itself
    t = np.arange(0.0, 5000.0, 1.0)
    a = 0.07 + 0.48 / (1 + np.exp(-(t - 600.0) / 80.0))
    t_on, thr = onset_time(t, a)
    assert thr == pytest.approx(0.07 + 0.24, abs=0.01) and t_on == pytest.approx(600.0, abs=10)
    assert onset_time(t, np.full(t.size, 0.07))[0] is None  # no cluster, no onset


@pytest.fixture(scope="module")
def onset_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("c6") / "onset"
    simulate(registry.compose("uniform_flow_onset", ["scale=ci", "output.progress=none"]), str(d))
    return d


def test_low_density_grows_faster(onset_run):
    """Figure 6.2 at ci scale (t = 150): rho = 0.5 gains energy faster than rho = 1.0."""
    ds = xr.open_zarr(onset_run / "run.zarr", consolidated=False)
    rho = [r["rho"] for r in ds.attrs["replicas"]]
    assert rho == [0.5, 0.6, 0.65, 1.0]
    e = ds["energy"].values
    n = e.shape[0]
    late = e[2 * n // 3:].mean(axis=0)
    early = e[n // 6:n // 3].mean(axis=0)
    assert late[0] > 2.0 * late[3]
    assert late[0] - early[0] > late[3] - early[3]
    m = json.load(open(onset_run / "metrics.json"))
    assert m["rho"] == rho and (onset_run / "energy_vs_density.png").stat().st_size > 1000


def test_phase_point_stops_early_when_decided(tmp_path):
    cfg = registry.compose("phase_point", ["scale=ci", "scenario.sin_theta=0.05", "run.stop_when=phase_decided",
                                           "run.t_end=300", "output.progress=none"])
    m = simulate(cfg, str(tmp_path / "stop"))
    assert m["behaviour"] == "stopped" and m["stopped_early_at"] < 100
    cfg = registry.compose("phase_point", ["scale=ci", "scenario.sin_theta=0.45", "scenario.rho=0.1",
                                           "run.stop_when=phase_decided", "run.t_end=400",
                                           "experiment.params.e_accelerated=20", "output.progress=none"])
    m = simulate(cfg, str(tmp_path / "acc"))
    assert m["behaviour"] == "accelerated"  # two disks on L = 20: regime C, nothing to stop them


def test_phase_diagram_batch(tmp_path):
    d = tmp_path / "pd"
    m = simulate(registry.compose("phase_diagram", ["scale=ci", "output.progress=none"]), str(d))
    pts = m["points"]
    assert len(pts) == 4 and all(p["trials"] == 2 for p in pts)
    for p in pts:
        assert p["accelerated"] + p["uniform"] + p["stopped"] == pytest.approx(1.0)
    ds = xr.open_zarr(d / "run.zarr", consolidated=False)
    assert ds.sizes["replica"] == 8 and len(ds.attrs["replicas"]) == 8
    assert (d / "phase_diagram.png").exists() and (d / "phase_diagram.csv").read_text().count("\n") == 5


def test_clustering_ci_writes_its_figures(tmp_path):
    d = tmp_path / "cl"
    m = simulate(registry.compose("clustering", ["scale=ci", "output.progress=none"]), str(d))
    assert 0 <= m["order_parameter_final"] < 0.3  # uniform at t = 5
    for fig in ("energy.png", "spacetime.png", "snapshot.png", "order_parameter.png", "snapshots.png"):
        assert (d / fig).stat().st_size > 1000


def test_batch_onsets_on_synthetic_traces():
    """Per-replica onsets of a batch: a cluster growing from t = 400, one from t = 700, one that
    never forms; the fixed-A onset is where A first stays above 0.3."""
    from warpgran.analysis.chapter6 import BATCH_ONSET_A, _batch_onsets

    t = np.arange(0.0, 1000.0, 1.0)
    ramp = lambda t0: np.clip(0.06 + (t - t0) / 300.0, 0.06, 0.6)  # noqa: E731
    a_all = np.stack([ramp(400.0), ramp(700.0), np.full(t.size, 0.06)], axis=1)
    onsets = [onset_time(t, a_all[:, r]) for r in range(3)]
    out = _batch_onsets({}, onsets, t, a_all)
    assert BATCH_ONSET_A == 0.3
    assert out["onset_times_at_fixed_A"] == [473.0, 773.0, None]  # 0.06 + (t - t0)/300 > 0.3
    assert out["replicas_clustered"] == 2 and out["onset_times"][2] is None
    assert out["onset_time_range"][0] < out["onset_time_range"][1]


def test_clustering_batch_of_seeds_reports_every_onset(tmp_path):
    """A batch of seeds (run.replicas) on the lane kernel (one step per launch on the CPU) without
    snapshots: the analysis reports one onset per replica and their spread."""
    d = tmp_path / "clb"
    m = simulate(registry.compose("clustering", ["scale=ci", "output.progress=none", "run.replicas=2",
                                                 "run.path=fused", "run.fused=lane", "output.snapshot_every=0"]),
                 str(d))
    assert m["onset_times"] == [None, None] and m["replicas_clustered"] == 0  # uniform at t = 5
    assert (d / "order_parameter.png").stat().st_size > 1000


@pytest.mark.parametrize("variant,n,L", [("c", 1000, 501.0), ("e", 501, 501.0), ("d075", 376, 501.0)])
def test_clustering_variants_compose(variant, n, L):
    from warpgran.config import apply_scale, build

    sc, _, _ = build(apply_scale(registry.compose("clustering_variants", [f"variant={variant}", "scale=ci"])))
    assert sc.n == n and sc.L == pytest.approx(L)
    if variant == "e":
        assert sc.x[:, 0].max() < 0.5 * L  # the inhomogeneous start


def test_cluster_kinematics_of_a_travelling_wave():
    """A density wave that travels at c with flux = c rho + j (mass conservation's travelling
    wave), noisy: its speed from the k = 1 phase (through several laps of the box), the line's
    slope and intercept, and u-bar = mean flux / mean density."""
    from warpgran.analysis.chapter6 import cluster_kinematics

    L, nb, c, j = 100.0, 50, 3.7, 0.8
    xb = (np.arange(nb) + 0.5) * L / nb
    t = np.arange(0.0, 200.0, 1.0)  # 7 laps of the box
    rng = np.random.default_rng(0)
    rho = 1.0 + 0.6 * np.cos(2 * np.pi * (xb[None, :] - 20.0 - c * t[:, None]) / L) + 0.02 * rng.standard_normal((t.size, nb))
    q = c * rho + j + 0.02 * rng.standard_normal((t.size, nb))
    m = cluster_kinematics(t, rho, q, xb, L, t_from=10.0)
    assert m["rows"] == 190
    assert m["speed"] == pytest.approx(c, rel=1e-3) and m["wave_speed"] == pytest.approx(c, rel=1e-2)
    assert m["through_flux"] == pytest.approx(j, abs=0.02)
    assert m["mean_velocity"] == pytest.approx(q[10:].mean() / rho[10:].mean())
    assert m["speed_over_mean_velocity"] == pytest.approx(c / (c + j / rho[10:].mean()), rel=1e-2)
    with pytest.raises(ValueError, match="fewer than 3 rows"):
        cluster_kinematics(t, rho, q, xb, L, t_from=199.5)


def test_fundamental_diagram_fit_gives_the_kinematic_wave_speed():
    """u(rho) = 6 - 2 rho + 0.3 rho^2: q = rho u, dq/drho at 1 = 6 - 4 + 0.9 = 2.9."""
    from warpgran.analysis.chapter6 import fundamental_diagram_fit

    rho = np.array([0.7, 0.8, 0.9, 1.0, 1.1, 1.25, 1.5])
    u = 6 - 2 * rho + 0.3 * rho**2
    f = fundamental_diagram_fit(rho, u, np.full(rho.size, 0.01))
    assert f["c_at"] == pytest.approx(2.9, abs=1e-9) and f["u_at"] == pytest.approx(4.3)
    assert f["c_over_u_at"] == pytest.approx(2.9 / 4.3)
    noisy = u + 0.02 * np.random.default_rng(1).standard_normal(rho.size)
    g = fundamental_diagram_fit(rho, noisy)  # unweighted: errors from the residuals
    assert abs(g["c_at"] - 2.9) < 3 * g["c_at_err"] and 0 < g["c_at_err"] < 0.2
    with pytest.raises(ValueError, match="needs >= 4 points"):
        fundamental_diagram_fit(rho[:3], u[:3])


def test_fundamental_diagram_experiment_ci(tmp_path):
    """The experiment runs its batch over densities and reports u-bar per density and the
    kinematic wave speed at rho = 1 (ci scale: a few time units, so only its plumbing)."""
    d = tmp_path / "fd"
    m = simulate(registry.compose("fundamental_diagram", ["scale=ci", "output.progress=none"]), str(d))
    assert [p["rho"] for p in m["table"]] == [0.8, 1.0, 1.25, 1.5] and all(p["trials"] == 2 for p in m["table"])
    assert np.isfinite(m["kinematic_wave_speed_at_1"]) and m["u_at_1"] > 0
    assert (d / "fundamental_diagram.png").stat().st_size > 1000


def test_mode_amplitudes_pick_the_wave_and_the_order_parameter_is_their_maximum():
    from warpgran.analysis.chapter6 import mode_amplitudes

    x = (np.arange(100) + 0.5) / 100
    rho = 5.0 * (1 + 0.4 * np.cos(2 * np.pi * 3 * x) + 0.1 * np.cos(2 * np.pi * x))  # A_3 = 0.2, A_1 = 0.05
    a = mode_amplitudes(rho[None, :], k_max=6)
    assert a.shape == (1, 6)
    np.testing.assert_allclose(a[0, [0, 2]], [0.05, 0.2], atol=1e-12)
    assert a[0].argmax() == 2 and order_parameter(rho) == pytest.approx(a.max())
