"""The uniform flow's linear-instability analysis (warpgran.analysis.dispersion): the model's
dispersion relation against its closed-form limits, and the estimators on synthetic data with
known answers."""

import numpy as np
import pytest

from warpgran.analysis import dispersion as D


def test_mode_power_of_a_cosine_is_a_quarter_of_its_squared_amplitude():
    x = (np.arange(200) + 0.5) / 200
    for m, eps in ((1, 0.3), (3, 0.05)):
        rho = 1.0 + eps * np.cos(2 * np.pi * m * x + 0.7)
        assert D.mode_power(rho, m) == pytest.approx(eps * eps / 4, rel=1e-12)
        assert D.mode_power(rho, m + 1) < 1e-25
    with pytest.raises(ValueError, match="m = 0"):
        D.mode_power(rho, 0)


def test_roots_solve_the_dispersion_relation():
    k = np.geomspace(1e-4, 0.1, 9)
    u0, ck, tau, c0, nu = 3.36, -1.21, 185.0, 0.47, 44.0
    s = D.payne_whitham_roots(k, u0, ck, tau, c0, nu)
    poly = s * s + s * (1 / tau + nu * k * k) + 1j * k * ck / tau + (k * c0) ** 2
    assert np.abs(poly).max() < 1e-14
    assert np.all(s[0].real >= s[1].real)


def test_long_waves_are_the_kinematic_wave_with_whithams_growth():
    """k -> 0: s = -i k c_K + tau k^2 (c_K^2 - c0^2) + O(k^3): the wave travels at dq/drho =
    u0 + c_K and grows if |c_K| > c0 (Whitham's criterion)."""
    u0, ck, tau, c0 = 3.36, -1.21, 50.0, 0.5
    k = np.array([1e-5, 3e-5])
    g, c = D.payne_whitham_mode(k, u0, ck, tau, c0, nu=0.0)
    assert c == pytest.approx(u0 + ck, abs=1e-3)
    assert g == pytest.approx(tau * k * k * (ck * ck - c0 * c0), rel=2e-3)
    g_stable, _ = D.payne_whitham_mode(k, u0, -0.3, tau, c0, nu=0.0)  # |c_K| < c0: stable
    assert np.all(g_stable < 0)


def test_without_relaxation_the_modes_are_neutral_sound_waves():
    """tau -> inf, nu = 0: s = +- i k c0, phase speeds u0 -+ c0."""
    u0, c0 = 3.36, 0.47
    k = np.array([0.002, 0.01, 0.05])
    s = D.payne_whitham_roots(k, u0, -1.2, 1e14, c0, 0.0)
    assert np.abs(s.real).max() < 1e-10
    speeds = np.sort(u0 - s.imag / k, axis=0)
    assert speeds[0] == pytest.approx(u0 - c0, rel=1e-8)
    assert speeds[1] == pytest.approx(u0 + c0, rel=1e-8)


def test_ensemble_growth_rate_recovers_a_known_rate_from_noisy_replicas():
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 3000.0, 1.0)
    sigma = 2.5e-3
    n = 24
    # each replica: a complex amplitude whose modulus starts random (Rayleigh) and grows at sigma,
    # times multiplicative noise; the ensemble mean of |a|^2 grows as exp(2 sigma t)
    a0 = 1e-2 * np.abs(rng.normal(size=n) + 1j * rng.normal(size=n))
    p = (a0[:, None] ** 2) * np.exp(2 * sigma * t)[None, :] * np.exp(0.3 * rng.normal(size=(n, t.size)))
    out = D.ensemble_growth_rate(t, p, t0=300.0, p_max=0.04)
    assert out["sigma"] == pytest.approx(sigma, rel=0.05)
    assert 0 < out["sigma_err"] < 0.2 * sigma
    assert out["t0"] == 300.0 and out["t1"] < 3000.0  # stopped before the mean passed 0.04
    i1 = int(out["t1"])
    assert p.mean(axis=0)[i1] <= 0.04 < p.mean(axis=0)[i1 + 1]
    with pytest.raises(ValueError, match="at least 5"):
        D.ensemble_growth_rate(t, p, t0=2998.0)


def test_a_noise_floor_biases_the_rate_low_unless_it_is_subtracted():
    """A stationary noise power under the growing one flattens ln <P> at the start: the rate
    comes out low; subtracting the noise (as measured in a stable box) recovers it."""
    rng = np.random.default_rng(5)
    t = np.arange(0.0, 2000.0, 1.0)
    sigma, noise, n = 2.6e-3, 2e-3, 16
    grow = (1e-3 * np.exp(2 * sigma * t))[None, :] * rng.exponential(size=(n, 1))
    p = grow + noise * rng.exponential(size=(n, t.size))  # Rayleigh amplitudes: exponential powers
    plain = D.ensemble_growth_rate(t, p, t0=100.0)
    sub = D.ensemble_growth_rate(t, p, t0=100.0, noise=noise)
    assert plain["sigma"] < 0.85 * sigma
    assert sub["sigma"] == pytest.approx(sigma, rel=0.06)
    assert sub["noise"] == noise
    with pytest.raises(ValueError, match="noise = -1"):
        D.ensemble_growth_rate(t, p, t0=100.0, noise=-1.0)


def test_fit_recovers_the_model_parameters_from_its_own_modes():
    u0, ck = 3.36, -1.21
    true = dict(tau=150.0, c0=0.5, nu=30.0)
    k = 2 * np.pi / np.array([500.0, 560, 600, 750, 1000, 1500, 2000])
    g, c = D.payne_whitham_mode(k, u0, ck, **true)
    fit = D.fit_payne_whitham(k, g, np.full(k.size, 1e-5), c, np.full(k.size, 1e-3), u0, ck)
    assert fit["chi2_per_dof"] < 1e-6
    for key, v in true.items():
        assert fit[key] == pytest.approx(v, rel=1e-3)
    assert fit["whitham_unstable"]


def test_bad_model_parameters_are_named():
    with pytest.raises(ValueError, match="tau = -1"):
        D.payne_whitham_roots([0.01], 3.0, -1.0, -1.0, 0.5)


def test_the_analysis_measures_rates_and_speeds_of_synthetic_stores(tmp_path, capsys):
    """``python -m warpgran.analysis ... --analysis dispersion`` on two synthetic stores (L = 600
    and 1200, 6 replicas each, random phases): the k = 1 waves grow at the model's rates and
    travel at its speeds, and the analysis measures both."""
    import json

    import zarr

    from warpgran.analysis.__main__ import main

    u0, ck, true = 3.36, -1.21, dict(tau=150.0, c0=0.5, nu=30.0)
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 1500.0, 1.0)
    stores = []
    for L in (600.0, 1200.0):
        (g_true,), (c_true,) = D.payne_whitham_mode([2 * np.pi / L], u0, ck, **true)
        x = (np.arange(60) + 0.5) * L / 60
        reps = []
        for r in range(6):
            a0, ph = 0.01 * (1 + 0.2 * rng.random()), 2 * np.pi * rng.random()
            amp = a0 * np.exp(g_true * t)
            reps.append(1.0 + 2 * amp[:, None] * np.cos(2 * np.pi * (x[None, :] - c_true * t[:, None]) / L + ph))
        path = tmp_path / f"L{L:g}" / "run.zarr"
        grp = zarr.open_group(str(path), mode="w")
        grp.create_array("density", data=np.stack(reps, axis=1))
        grp.create_array("time", data=t)
        grp.create_array("xbin", data=x)
        grp.attrs["L"] = L
        stores.append(str(path.parent))
    # a stable box (L = 300, 12 replicas): its k = 1 mode an OU process damped at 0.007, moving at
    # 2.7, its mean velocity one relaxing in 60
    Ls, gs, cs = 300.0, 0.007, 2.7
    ks = 2 * np.pi / Ls
    ts = np.arange(0.0, 2500.0, 1.0)
    a = 0.05 * _ou(ts.size, 12, gs, ks * cs, seed=21)
    xs = (np.arange(30) + 0.5) * Ls / 30
    path = tmp_path / "stable" / "run.zarr"
    grp = zarr.open_group(str(path), mode="w")
    grp.create_array("density", data=1.0 + (a[:, :, None] * np.exp(1j * ks * xs)[None, None, :]).real)
    grp.create_array("velocity", data=3.2 + 0.1 * _ou(ts.size, 12, 1 / 60.0, 0.0, seed=12, complex_=False))
    grp.create_array("time", data=ts)
    grp.create_array("xbin", data=xs)
    grp.attrs["L"] = Ls
    out = tmp_path / "d"
    assert main(stores + ["--analysis", "dispersion", "--param", "t0=100", "--param", "min_wavelength=500",
                          "--param", f"u0={u0}", "--param", f"dqdrho={u0 + ck}", "--out", str(out),
                          "--param", f"stable={json.dumps([str(path.parent)])}", "--param", "stable_t0=0",
                          "--param", "stable_min_wavelength=250"]) == 0
    m = json.load(open(out / "metrics.json"))
    rows, stable, ubar = m["rows"], m["stable"], m["ubar"]
    assert [(r["L"], r["m"]) for r in stable] == [(300.0, 1)]
    assert stable[0]["sigma"] == pytest.approx(-gs, abs=3 * stable[0]["sigma_err"])
    assert stable[0]["speed"] == pytest.approx(cs, abs=max(3 * stable[0]["speed_err"], 0.1))
    assert ubar["300"]["relaxation_time"] == pytest.approx(60.0, rel=0.25)
    assert [r["m"] for r in rows] == [1, 1]  # the fit's rows: each box's fundamental (L = 1200's m = 2 is printed only)
    for r in rows[:2]:
        (g_true,), (c_true,) = D.payne_whitham_mode([r["k"]], u0, ck, **true)
        assert r["sigma"] == pytest.approx(g_true, rel=1e-6)
        assert r["speed"] == pytest.approx(c_true, rel=1e-6)
    assert (out / "dispersion.png").stat().st_size > 1000
    assert "Payne-Whitham" in capsys.readouterr().out


def test_the_clustering_analysis_reports_the_linear_stage_of_a_batch():
    """chapter6's clustering analysis adds the k = 1 mode's linear growth rate and wave speed
    for a batch of >= 4 seeds (none for fewer)."""
    from warpgran.analysis.chapter6 import _linear_stage

    rng = np.random.default_rng(2)
    t = np.arange(0.0, 2000.0, 1.0)
    L, sigma, c = 1002.0, 2.5e-3, 2.7
    x = (np.arange(100) + 0.5) * L / 100
    amp = 0.005 * np.exp(sigma * t)
    reps = [1.0 + 2 * amp[:, None] * np.cos(2 * np.pi * (x[None, :] - c * t[:, None]) / L + 2 * np.pi * rng.random())
            for _ in range(5)]
    dens = np.stack(reps, axis=1)  # (time, replica, xbin)
    out = _linear_stage(t, dens, x, L)
    assert out["linear_growth_rate"] == pytest.approx(sigma, rel=1e-6)
    assert out["linear_wave_speed"] == pytest.approx(c, rel=1e-6)
    assert out["linear_window"][0] == pytest.approx(300.0, abs=0.2)  # this run (t = 0 ... 1999) is longer than 600
    # the window ends where the mean power passes 0.04 (rms A = 0.2): A = 0.005 e^{sigma t}
    assert out["linear_window"][1] == pytest.approx(np.log(0.2 / 0.005) / sigma, abs=1.5)
    assert out["linear_replicas"] == 5
    assert _linear_stage(t, dens[:, :3], x, L) == {}


def test_the_linear_stage_of_a_short_batch_starts_after_the_start_up_transient():
    """A batch to t = 800 whose k = 1 mode first decays from the start-up state (A = 0.08
    e^{-t/50}, gone by t = 300) and then grows as A = 0.01 e^{sigma t}: the clustering analysis'
    window starts at t = 300 (dispersion.linear_window_start, as growth_comparison's does) and
    recovers sigma within 2%. A window from a tenth of the run (t = 80) would take in the decay
    and read sigma ~11% low."""
    from warpgran.analysis.chapter6 import _linear_stage
    from warpgran.analysis.dispersion import linear_window_start

    rng = np.random.default_rng(3)
    t = np.arange(0.0, 801.0)
    L, sigma, c = 1002.0, 4e-3, 2.7
    x = (np.arange(100) + 0.5) * L / 100
    amp = 0.01 * np.exp(sigma * t) + 0.08 * np.exp(-t / 50.0)
    dens = np.stack([1.0 + 2 * amp[:, None] * np.cos(2 * np.pi * (x[None, :] - c * t[:, None]) / L
                                                       + 2 * np.pi * rng.random()) for _ in range(8)], axis=1)
    out = _linear_stage(t, dens, x, L)
    assert out["linear_window"][0] == 300.0
    assert out["linear_growth_rate"] == pytest.approx(sigma, rel=0.02)
    # the window ends where the mean power passes 0.04: 0.01 e^{sigma t} = 0.2 at t = 749
    assert out["linear_window"][1] == pytest.approx(np.log(20.0) / sigma, abs=1.5)
    # the rule itself: t0 unless the run is no longer than 2 t0, then a tenth of the run
    assert [linear_window_start(e, 300.0) for e in (800.0, 601.0, 600.0, 400.0)] == [300.0, 300.0, 60.0, 40.0]


def test_the_analysis_names_a_bad_argument_and_its_range(capsys, tmp_path):
    from warpgran.analysis.__main__ import main

    nowhere = str(tmp_path / "nowhere")
    for args, msg in ((["p_max=0"], "--param p_max = 0 is invalid: allowed > 0"),
                      (["min_wavelength=-5"], "--param min_wavelength = -5 is invalid: allowed > 0"),
                      (["t0=300", "t1_max=200"], "--param t1_max = 200 is invalid: allowed > t0"),
                      (["p_mux=1"], "--param p_mux is invalid for --analysis dispersion: allowed keys")):
        with pytest.raises(SystemExit) as exc:
            main([nowhere, "--analysis", "dispersion"] + [w for a in args for w in ("--param", a)])
        assert exc.value.code == 2 and msg in capsys.readouterr().err
    with pytest.raises(SystemExit):  # a path that is no store stops by name
        main([nowhere, "--analysis", "dispersion"])
    assert "nowhere: not a run store" in capsys.readouterr().err
    assert not (tmp_path / "nowhere").exists()  # and creates nothing


# -- the stable side: relaxation of stationary fluctuations -----------------------------------------

def _ou(rows, replicas, gamma, omega, seed, complex_=True):
    """A stationary Ornstein-Uhlenbeck process z(t + 1) = z(t) exp(-(gamma + i omega)) + noise
    at unit row interval, started in its stationary distribution (unit variance)."""
    rng = np.random.default_rng(seed)
    decay = np.exp(-(gamma + 1j * omega)) if complex_ else np.exp(-gamma)
    amp = np.sqrt(1.0 - np.exp(-2.0 * gamma))
    draw = (lambda: (rng.normal(size=replicas) + 1j * rng.normal(size=replicas)) / np.sqrt(2)) if complex_ else \
        (lambda: rng.normal(size=replicas))
    z = np.empty((rows, replicas), complex if complex_ else float)
    z[0] = draw()
    for i in range(1, rows):
        z[i] = z[i - 1] * decay + amp * draw()
    return z


def test_ensemble_autocorrelation_is_the_direct_sum():
    rng = np.random.default_rng(3)
    z = rng.normal(size=(80, 3)) + 1j * rng.normal(size=(80, 3))
    c = D.ensemble_autocorrelation(z, 9)
    d = z - z.mean(axis=0)
    for lag in (0, 4, 9):
        assert c[:, lag] == pytest.approx((d[lag:] * np.conj(d[: 80 - lag])).mean(axis=0), rel=1e-12, abs=1e-14)
    cr = D.ensemble_autocorrelation(z.real, 5)
    assert not np.iscomplexobj(cr)
    assert cr[:, 5] == pytest.approx((d.real[5:] * d.real[:75]).mean(axis=0), rel=1e-12, abs=1e-14)
    with pytest.raises(ValueError, match="max_lag = 80"):
        D.ensemble_autocorrelation(z, 80)


def test_relaxation_recovers_damping_and_speed_under_a_fast_free_streaming_part():
    """A slow mode (damping 0.01, speed 2.7 at k = 0.02) under a fast part twice its variance
    (damping 0.3, as the disks' free streaming): the fit from lag 50 sees the slow mode only.
    12 replicas x 2500 rows, the size of the L = 300.6 batch."""
    k, gamma, c = 0.02, 0.01, 2.7
    slow = _ou(2500, 12, gamma, k * c, seed=1)
    fast = np.sqrt(2.0) * _ou(2500, 12, 0.3, k * 4.0, seed=2)
    t = np.arange(2500, dtype=float)
    r = D.ensemble_relaxation(t, slow + fast, 0.0, k=k)
    assert abs(r["gamma"] - gamma) < 3 * r["gamma_err"] and r["gamma_err"] < 0.35 * gamma
    assert r["speed"] == pytest.approx(c, abs=max(3 * r["speed_err"], 0.05))
    assert r["lag_lo"] == 50 and r["lag_hi"] == pytest.approx(50 + 2 / gamma, rel=0.4)  # two relaxation times
    assert 0.7 < r["stationarity"] < 1.4
    assert r["relaxation_time"] == pytest.approx(1 / r["gamma"])


def test_relaxation_time_of_a_real_series():
    t = np.arange(3000, dtype=float)
    u = 3.2 + 0.1 * _ou(3000, 12, 1 / 60.0, 0.0, seed=4, complex_=False)
    r = D.ensemble_relaxation(t, u, 0.0, lag_min=5, lag_max=300)
    assert r["relaxation_time"] == pytest.approx(60.0, rel=0.25)
    assert "speed" not in r
    assert r["rms"] == pytest.approx(0.1, rel=0.2)


def test_a_growing_fluctuation_is_flagged_as_not_stationary():
    t = np.arange(2000, dtype=float)
    z = _ou(2000, 8, 0.01, 0.05, seed=5) * np.exp(1.5e-3 * t)[:, None]
    assert D.ensemble_relaxation(t, z, 0.0, k=0.02)["stationarity"] > 3


def test_mode_relaxation_reads_a_travelling_damped_wave_with_the_right_sign():
    """Density rho(x, t) = 1 + Re(a(t) exp(i k x)) in 30 bins with a(t) an OU process turning
    as exp(-i k c t): the mode's speed comes out +c (down the slope) and its damping gamma.
    (The calibration on many such ensembles is in ensemble_relaxation's docstring.)"""
    L, m, c, gamma = 300.6, 1, 2.7, 0.008
    k = 2 * np.pi * m / L
    a = 0.05 * _ou(2500, 12, gamma, k * c, seed=6)
    x = (np.arange(30) + 0.5) * L / 30
    dens = 1.0 + (a[:, :, None] * np.exp(1j * k * x)[None, None, :]).real
    t = np.arange(2500, dtype=float)
    r = D.mode_relaxation(t, dens, L, m, t0=0.0)
    assert r["wavelength"] == pytest.approx(L)
    assert r["speed"] == pytest.approx(c, abs=max(3 * r["speed_err"], 0.1))
    assert abs(r["gamma"] - gamma) < 3 * r["gamma_err"]
    assert np.abs(D.mode_amplitude(dens, m)) ** 2 == pytest.approx(D.mode_power(dens, m), rel=1e-10)


def test_relaxation_names_bad_input():
    t = np.arange(200, dtype=float)
    z = _ou(200, 4, 0.05, 0.0, seed=7)
    with pytest.raises(ValueError, match="lag_min = 60"):
        D.ensemble_relaxation(t, z, 0.0, lag_min=60, lag_max=50)
    with pytest.raises(ValueError, match="c_min = 1.5"):
        D.ensemble_relaxation(t, z, 0.0, c_min=1.5)
    uneven = t.copy()
    uneven[100:] += 0.5
    with pytest.raises(ValueError, match="evenly spaced"):
        D.ensemble_relaxation(uneven, z, 0.0)
    with pytest.raises(ValueError, match="faster than lag_min"):
        D.ensemble_relaxation(t, _ou(200, 4, 0.5, 0.0, seed=8), 0.0, lag_min=20, lag_max=100)
    with pytest.raises(ValueError, match="rows, replicas"):
        D.ensemble_relaxation(t, z[:, 0], 0.0)
    holed = z.copy()
    holed[50, 2] = np.nan
    with pytest.raises(ValueError, match=r"replicas \[2\] hold NaN"):
        D.ensemble_relaxation(t, holed, 0.0, lag_min=5)
    with pytest.raises(ValueError, match="n_boot = 1"):
        D.ensemble_relaxation(t, z, 0.0, lag_min=5, n_boot=1)
    with pytest.raises(ValueError, match="k = 0"):
        D.ensemble_relaxation(t, z, 0.0, lag_min=5, k=0.0)
    with pytest.raises(ValueError, match="half the window"):
        D.ensemble_relaxation(t[:40], z[:40], 0.0, lag_min=25)
    dens = 1.0 + 0.01 * np.random.default_rng(9).normal(size=(200, 4, 10))
    with pytest.raises(ValueError, match="m = 1.5"):
        D.mode_relaxation(t, dens, 100.0, 1.5)
    with pytest.raises(ValueError, match="L = -1"):
        D.mode_relaxation(t, dens, -1.0, 1)


def test_the_clustering_analysis_reports_a_stable_batchs_damping():
    """A batch whose k = 1 mode is a stationary damped wave (damping 0.007, speed 2.7) reports
    stable_damping_rate and stable_wave_speed; a growing batch reports none."""
    from warpgran.analysis.chapter6 import _stable_stage

    L, gamma, c = 300.6, 0.007, 2.7
    k = 2 * np.pi / L
    t = np.arange(0.0, 3000.0, 1.0)
    x = (np.arange(30) + 0.5) * L / 30
    a = 0.05 * _ou(t.size, 12, gamma, k * c, seed=31)
    dens = 1.0 + (a[:, :, None] * np.exp(1j * k * x)[None, None, :]).real
    out = _stable_stage(t, dens, L)
    assert out["stable_damping_rate"] == pytest.approx(gamma, abs=3 * out["stable_damping_rate_err"])
    assert out["stable_wave_speed"] == pytest.approx(c, abs=max(3 * out["stable_wave_speed_err"], 0.1))
    assert out["stable_window"] == [500.0, 2999.0] and out["stable_replicas"] == 12
    grow = 1.0 + (a[:, :, None] * np.exp(1.5e-3 * t)[:, None, None] * np.exp(1j * k * x)[None, None, :]).real
    assert _stable_stage(t, grow, L) == {}
    assert _stable_stage(t, dens[:, :3], L) == {}
