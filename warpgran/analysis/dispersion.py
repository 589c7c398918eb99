"""The uniform flow's linear instability, measured and set beside a continuum model (beyond the
thesis: section 6.3 shows that the uniform flow at rho = 1, sin theta = 0.45 clusters, and
that "the instability becomes weaker for smaller system sizes"; chapter 5's continuum
description is of steady profiles, not of this instability).

Measured: the growth rate sigma and the phase speed of the m-th density mode while it is still
small. For each replica the m-th Fourier mode of the density along the slope,
rho_m(t) = sum_x rho(x, t) exp(-2 pi i m x / L), gives the power P_m = |rho_m|^2 / |rho_0|^2.
A linear instability makes the ensemble mean <P_m>(t) grow as exp(2 sigma t) once it stands
above the noise, whatever each seed's phase and start; averaging the power over replicas
(not the amplitude A_m = sqrt(P_m) over seeds, nor a threshold's crossing time) is what makes
the rate a linear-theory quantity.

Model: a Payne-Whitham-type (relaxation) continuum for the depth-averaged density rho and
velocity u along the slope,

    rho_t + (rho u)_x = 0
    u_t + u u_x = (U(rho) - u) / tau - (c0^2 / rho) rho_x + nu u_xx,

with U(rho) the uniform flows' velocity (the fundamental diagram), tau a relaxation time, c0 a
"sound" speed and nu a viscosity. Perturbations exp(i k x + lambda t) about (rho0, U(rho0)) give,
with s = lambda + i k u0 (the rate seen moving with the flow) and c_K = rho0 U'(rho0) (the
kinematic speed relative to the flow, so dq/drho = u0 + c_K),

    s^2 + s (1 / tau + nu k^2) + i k c_K / tau + k^2 c0^2 = 0.

For k -> 0: s = -i k c_K + tau k^2 (c_K^2 - c0^2) + O(k^3), the kinematic wave of Lighthill and
Whitham at dq/drho, unstable if |c_K| > c0 (Whitham's criterion). Without relaxation
(tau -> inf, nu = 0): s = +- i k c0, neutral sound waves at u0 -+ c0. The phase speed of a mode
is u0 - Im(s) / k, its growth rate Re(s).
"""

from __future__ import annotations

import numpy as np

from .modes import order_parameter, phase_speed


def mode_power(density, m: int = 1) -> np.ndarray:
    """P_m = |rho_m|^2 / |rho_0|^2 of the m-th Fourier mode over the last axis (bins along x):
    |:func:`mode_amplitude`|^2."""
    return np.abs(mode_amplitude(density, m)) ** 2


def ensemble_growth_rate(time, power, t0: float, p_max: float = 0.04, t1_max: float | None = None,
                         noise: float = 0.0, n_boot: int = 200, seed: int = 0) -> dict:
    """The linear growth rate sigma of a mode from its power in many replicas.

    ``power``: (replicas, rows) of P_m(t) (:func:`mode_power`), rows at ``time``. The ensemble
    mean <P>(t), less a stationary noise power ``noise`` (0: none subtracted), is fitted by
    ln(<P> - noise) = 2 sigma t + const over t0 <= t < t1, where t1 is the first time after t0
    that <P> exceeds ``p_max`` (default 0.04: an rms amplitude of 0.2, below the clustered
    state's A ~ 0.5) or ``t1_max``, whichever comes first; rows where <P> is below twice the
    noise are left out. Both ends bias sigma low: noise that is not subtracted flattens the
    start, the first seeds' saturation the end (by ~10% at p_max = 0.04 for a rate of 2.6e-3
    that saturates at A = 0.5). The standard error is the spread of sigma over ``n_boot``
    resamplings of the replicas (with replacement; each keeps the full ensemble's window),
    times sqrt(n / (n - 1)) (the plain bootstrap is ~20-40% low for 4-8 replicas). Returns
    sigma, its error, the window and the number of replicas."""
    t = np.asarray(time, float)
    p = np.atleast_2d(np.asarray(power, float))
    if p.shape[-1] != t.size:
        raise ValueError(f"power has {p.shape[-1]} rows, time {t.size}")
    if p_max <= 0:
        raise ValueError(f"p_max = {p_max}: allowed > 0")
    if noise < 0:
        raise ValueError(f"noise = {noise}: allowed >= 0")
    mean = p.mean(axis=0)
    end = t[-1] if t1_max is None else min(float(t1_max), t[-1])
    above = np.flatnonzero((t > t0) & (mean > p_max))
    t1 = min(end, float(t[above[0] - 1])) if above.size else end
    sel = (t >= t0) & (t <= t1) & (mean > 2.0 * noise)
    if sel.sum() < 5:
        raise ValueError(f"window t = {t0:g} ... {t1:g} holds {int(sel.sum())} rows above twice the noise: at least 5 "
                         "are needed")

    def rate(pm):  # (a resampled mean keeps the window; its rows below twice the noise drop out)
        use = sel & (pm > 2.0 * noise)
        if use.sum() < 3:
            return float("nan")
        return 0.5 * float(np.polyfit(t[use], np.log(pm[use] - noise), 1)[0])

    sigma = rate(mean)
    rng = np.random.default_rng(seed)
    n = p.shape[0]
    boot = [rate(p[rng.integers(0, n, n)].mean(axis=0)) for _ in range(int(n_boot))] if n > 1 else []
    boot = [b for b in boot if np.isfinite(b)]
    err = float(np.std(boot, ddof=1) * np.sqrt(n / (n - 1))) if len(boot) > 1 else float("nan")
    return {"sigma": sigma, "sigma_err": err, "t0": float(t0), "t1": float(t1), "replicas": int(n),
            "noise": float(noise)}


def payne_whitham_roots(k, u0: float, c_kin: float, tau: float, c0: float, nu: float = 0.0):
    """Both roots s of the dispersion relation above (module docstring) at wave numbers k > 0:
    an array (2, len(k)) of complex s, the least stable first. ``c_kin`` = c_K = rho0 U'(rho0),
    the kinematic speed relative to the flow (dq/drho - u0; negative where u falls with rho)."""
    k = np.atleast_1d(np.asarray(k, float))
    if tau <= 0 or c0 < 0 or nu < 0:
        raise ValueError(f"tau = {tau}, c0 = {c0}, nu = {nu}: allowed tau > 0, c0 >= 0, nu >= 0")
    b = 1.0 / tau + nu * k * k
    c = 1j * k * c_kin / tau + (k * c0) ** 2
    d = np.sqrt(b * b - 4.0 * c + 0j)
    s = np.stack([0.5 * (-b + d), 0.5 * (-b - d)])
    order = np.argsort(-s.real, axis=0)
    return np.take_along_axis(s, order, axis=0)


def payne_whitham_mode(k, u0: float, c_kin: float, tau: float, c0: float, nu: float = 0.0):
    """(growth rate Re s, phase speed u0 - Im s / k) of the least stable root at each k."""
    k = np.atleast_1d(np.asarray(k, float))
    s = payne_whitham_roots(k, u0, c_kin, tau, c0, nu)[0]
    return s.real, u0 - s.imag / k


def fit_payne_whitham(k, sigma, sigma_err, speed, speed_err, u0: float, c_kin: float,
                      starts=None) -> dict:
    """Least-squares tau, c0, nu of :func:`payne_whitham_mode` to measured growth rates and
    phase speeds at wave numbers k (errors weight the residuals), with u0 and c_K fixed (the
    fundamental diagram's). Several starts (log-spaced); returns the best, its chi^2 per degree
    of freedom and the model at the data's k."""
    from scipy.optimize import least_squares

    k = np.asarray(k, float)
    sigma, speed = np.asarray(sigma, float), np.asarray(speed, float)
    se, ce = np.asarray(sigma_err, float), np.asarray(speed_err, float)

    def res(p):
        g, c = payne_whitham_mode(k, u0, c_kin, *np.exp(p))
        return np.concatenate([(g - sigma) / se, (c - speed) / ce])

    starts = starts or [(t, c, n) for t in (10.0, 100.0, 1000.0, 1e4) for c in (0.2, 0.5, 1.0) for n in (1.0, 10.0, 100.0)]
    best = min((least_squares(res, np.log(s0)) for s0 in starts), key=lambda r: r.cost)
    tau, c0, nu = (float(v) for v in np.exp(best.x))
    dof = max(1, 2 * k.size - 3)
    g, c = payne_whitham_mode(k, u0, c_kin, tau, c0, nu)
    return {"tau": tau, "c0": c0, "nu": nu, "chi2_per_dof": float(2.0 * best.cost / dof), "dof": dof,
            "sigma_model": g.tolist(), "speed_model": c.tolist(),
            "whitham_unstable": bool(abs(c_kin) > c0)}


def linear_window_start(t_end: float, t0: float = 300.0) -> float:
    """Where the linear stage's window starts in a run that ends at ``t_end``: at ``t0``, after
    the start-up transient (the flow settling from its initial state lasts to t ~ 100-300 at
    L = 1002), unless the run is no longer than 2 t0 and so too short to leave a window after
    it: then at a tenth of its length. The one rule of the clustering analysis
    (``linear_growth_rate``) and of ``growth_comparison``."""
    t_end, t0 = float(t_end), float(t0)
    return t0 if t_end > 2.0 * t0 else 0.1 * t_end


def linear_stage(time, density, xbin, L: float, modes=(1,), t0: float = 300.0, p_max: float = 0.04,
                 t1_max: float | None = None, noise: float = 0.0) -> list[dict]:
    """Growth rate and phase speed of each mode m in ``modes`` over a batch's linear stage.

    ``density``: (rows, replicas, bins) of one scene's seeds. The window runs from t0 until the
    replicas' mean power of the strongest mode (the order parameter squared) passes ``p_max``
    (or ``t1_max``): after that the first clustered seeds drive every mode. Per mode:
    :func:`ensemble_growth_rate` in that window, and the mode's phase speed
    (``modes.phase_speed``) per replica: median, and 1.2533 x the standard error of the
    mean (the median's). A mode whose window is too short is left out."""
    t = np.asarray(time, float)
    dens = np.asarray(density, float)
    end = ensemble_growth_rate(t, (order_parameter(dens) ** 2).T, t0, p_max=p_max, t1_max=t1_max)["t1"]
    out = []
    for m in modes:
        try:
            g = ensemble_growth_rate(t, mode_power(dens, m).T, t0, p_max=p_max, t1_max=end, noise=noise)
        except ValueError:
            continue
        c = np.array([phase_speed(t, dens[:, r], xbin, L, g["t0"], g["t1"], k=m) for r in range(dens.shape[1])])
        c = c[np.isfinite(c)]
        err = float(1.2533 * np.std(c, ddof=1) / np.sqrt(c.size)) if c.size > 1 else float("nan")
        out.append({"m": int(m), "wavelength": L / m, "k": 2 * np.pi * m / L, **g,
                    "speed": float(np.median(c)) if c.size else float("nan"), "speed_err": err})
    return out


# -- the stable side: how fast a mode's fluctuations relax ------------------------------------------
#
# Below the unstable range a mode does not grow: noise (the disks' finite number) drives it and
# its damping holds it at a stationary level, so the mean power is flat whatever the damping
# (a flat <P_m>(t) says sigma <= 0 within its noise, not sigma = 0). The damping shows in time
# instead: by Onsager's regression hypothesis a small stationary fluctuation relaxes as the
# linear mode does, so the ensemble autocorrelation C_m(l) = <a_m(t + l) a_m*(t)> of the mode's
# amplitude a_m = rho_m / rho_0 decays as exp(-(gamma + i omega) l) with gamma = -sigma of the
# mode and omega = k c its frequency (c its phase speed: a_m(t) of a profile moving at c turns
# as exp(-i k c t)). At short lags C_m also holds the disks' free streaming, which decorrelates
# within ~1 / (k v_spread) (the spread of the disks' v_x is ~1.5), and a second, faster-damped
# branch (a review found one at c ~ 5.5 at wavelengths 167-250, damped 2-3.5x faster than the
# slow mode); the fit therefore starts at ``lag_min`` ~ 0.3 wavelength, where both have died
# out, and the spread of gamma as lag_min moves by x2/3 and x3/2 is reported as a systematic
# error.


def ensemble_autocorrelation(z, max_lag: int, pooled_mean: bool = False) -> np.ndarray:
    """Each replica's autocorrelation C_r(l) = mean_t (z(t + l) - z-bar) conj(z(t) - z-bar) for
    l = 0 ... ``max_lag`` rows: ``z`` (rows, replicas), real or complex; returns (replicas,
    max_lag + 1) (complex if z is). z-bar is each replica's time mean, or with ``pooled_mean``
    the mean over all rows and replicas (for an ensemble of identical systems: a replica's own
    mean biases the autocorrelation of a slowly relaxing series low by ~2 tau / T). Computed by
    FFT with zero padding, divided by the n - l pairs at each lag (unbiased)."""
    z = np.asarray(z)
    if z.ndim != 2:
        raise ValueError(f"z has shape {z.shape}: (rows, replicas) needed")
    n = z.shape[0]
    max_lag = int(max_lag)
    if not 1 <= max_lag < n:
        raise ValueError(f"max_lag = {max_lag}: allowed 1 ... {n - 1} for {n} rows")
    d = z - (z.mean() if pooled_mean else z.mean(axis=0))
    size = 1 << int(np.ceil(np.log2(2 * n)))
    f = np.fft.fft(d, size, axis=0)
    c = np.fft.ifft(np.abs(f) ** 2, axis=0)[: max_lag + 1]  # sum_t d(t + l) conj(d(t))
    c = (c if np.iscomplexobj(d) else c.real) / (n - np.arange(max_lag + 1))[:, None]
    return c.T


def relaxation_fit(lags, c, lag_min: float, lag_max: float, c_min: float = 0.0, min_points: int = 3):
    """Damping rate gamma and frequency omega of a normalised autocorrelation c(l) (c(0) = 1):
    c itself fitted by A exp(-(gamma + i omega) l) (least squares on its real and imaginary
    parts, started from straight lines through ln |c| and its unwrapped phase) over
    lag_min <= l <= lag_max, cut before |c| first falls below ``c_min`` (0: no cut); fewer than
    ``min_points`` lags give NaN. Fitting c rather than ln |c| weighs the lags as their noise
    does (about the same at every lag); on synthetic ensembles the log fit scattered 1.5x more
    than its bootstrap error said. Real c: omega = 0. Returns (gamma, omega, lag_lo, lag_hi,
    points)."""
    from scipy.optimize import least_squares

    lags = np.asarray(lags, float)
    c = np.asarray(c)
    use = (lags >= lag_min) & (lags <= lag_max)
    if c_min > 0:
        low = np.flatnonzero(use & (np.abs(c) < c_min))
        if low.size:
            use &= lags < lags[low[0]]
    hi = float(lags[use][-1]) if use.any() else float(lag_min)
    if use.sum() < max(3, int(min_points)):
        return float("nan"), float("nan"), float(lag_min), hi, int(use.sum())
    x, y = lags[use], c[use]
    w = np.maximum(np.abs(y), 1e-12)
    gamma = -float(np.polyfit(x, np.log(w), 1, w=w)[0])
    omega = -float(np.polyfit(x, np.unwrap(np.angle(c))[use], 1, w=w)[0]) if np.iscomplexobj(c) else 0.0
    x0 = x[0]
    if np.iscomplexobj(c):
        def res(p):
            m = (p[2] + 1j * p[3]) * np.exp(-(p[0] + 1j * p[1]) * (x - x0))
            return np.concatenate([(m - y).real, (m - y).imag])
        p = least_squares(res, [gamma, omega, y[0].real, y[0].imag],
                          x_scale=[abs(gamma) + 1e-6, abs(omega) + 1e-6, 1, 1]).x
        gamma, omega = float(p[0]), float(p[1])
    else:
        p = least_squares(lambda p: p[1] * np.exp(-p[0] * (x - x0)) - y, [gamma, y[0]],
                          x_scale=[abs(gamma) + 1e-6, 1]).x
        gamma = float(p[0])
    return gamma, omega, float(x[0]), float(x[-1]), int(use.sum())


def ensemble_relaxation(time, z, t0: float, t1: float | None = None, k: float | None = None,
                        lag_min: float = 50.0, lag_max: float | None = None, span: float = 2.0,
                        c_min: float = 0.1, min_points: int = 20, n_boot: int = 200,
                        seed: int = 0) -> dict:
    """How fast the stationary fluctuations of z relax, over t0 <= t <= t1.

    ``z``: (rows, replicas) at evenly spaced ``time``, real (the mean velocity u-bar(t): k =
    None) or complex (a density mode's amplitude: k its wave number, for the phase speed). The
    replicas' mean autocorrelation (pooled mean removed), normalised to 1 at lag 0, is fitted
    by :func:`relaxation_fit` in two passes: the first from ``lag_min`` to where |C| falls below
    ``c_min`` gives gamma_0; the second, whose value is returned, over lag_min ... lag_min +
    ``span`` / gamma_0 (capped at ``lag_max``, default and at most half the window), without a cut: a cut at
    |C| = c_min keeps only tail lags that fluctuated high and biased gamma ~10% low. The fit
    must hold ``min_points`` lags and span at least half a relaxation time, else ValueError.
    The lag range is then fixed and the errors are the spread over ``n_boot`` resamplings of
    the replicas, times sqrt(n / (n - 1)) (as in :func:`ensemble_growth_rate`; 0: no errors).
    On synthetic Ornstein-Uhlenbeck ensembles of 12-20 replicas x 2500 rows (damping 0.0017-
    0.01, lag_min 0.3 wavelength, with or without a free-streaming part) the damping's bias was
    within ~8% (+-5%), its scatter ~30% and the pulls' spread 1.1-1.4: the errors are 10-40%
    low. With 6 replicas the error is ~1.5x low.
    ``stationarity``: the mean power of z's second half of the window over its first half
    (with its bootstrap error: ~0.15-0.2 for 12-20 replicas at these relaxation times); well
    above 1 (a growing mode) means the fluctuation is not stationary and gamma is not its
    damping. Returns gamma (the damping rate: a mode's sigma is -gamma), its error, 1 / gamma
    as ``relaxation_time``, the phase ``speed`` omega / k and its error (complex z with k),
    the lag range, the number of replicas, the rms of z and the ratio above."""
    t = np.asarray(time, float)
    z = np.asarray(z)
    if z.ndim != 2 or z.shape[0] != t.size:
        raise ValueError(f"z has shape {z.shape}: (rows, replicas) with {t.size} rows needed")
    if not (lag_min > 0 and (lag_max is None or lag_max > lag_min)):
        raise ValueError(f"lag_min = {lag_min}, lag_max = {lag_max}: allowed 0 < lag_min < lag_max")
    if not 0 <= c_min < 1:
        raise ValueError(f"c_min = {c_min}: allowed 0 <= c_min < 1")
    if not span > 0:
        raise ValueError(f"span = {span}: allowed > 0")
    if int(n_boot) < 0 or int(n_boot) == 1:
        raise ValueError(f"n_boot = {n_boot}: allowed 0 (no errors) or >= 2")
    if k is not None and not (np.isfinite(k) and k > 0):
        raise ValueError(f"k = {k}: allowed > 0")
    sel = (t >= t0) & (t <= (t[-1] if t1 is None else float(t1)))
    ts, zs = t[sel], z[sel]
    if ts.size < 10:
        raise ValueError(f"window t = {t0:g} ... {t[-1] if t1 is None else t1:g} holds {ts.size} rows of the data's "
                         f"t = {t[0]:g} ... {t[-1]:g}: at least 10 are needed")
    bad = ~np.all(np.isfinite(zs), axis=0)
    if bad.any():
        raise ValueError(f"replicas {np.flatnonzero(bad).tolist()} hold NaN or inf in t = {ts[0]:g} ... {ts[-1]:g}: "
                         "leave them out or shorten the window")
    dt = np.diff(ts)
    if not np.allclose(dt, dt[0], rtol=0.0, atol=1e-4 * abs(dt[0])) or dt[0] <= 0:
        raise ValueError("rows are not evenly spaced in time: the autocorrelation needs a constant row interval")
    dt = float(dt[0])
    lag_max = float(lag_max) if lag_max is not None else 0.5 * (ts[-1] - ts[0])
    max_lag = min(ts.size // 2, int(np.ceil(lag_max / dt)))
    if max_lag * dt < lag_min:
        raise ValueError(f"half the window ({0.5 * (ts[-1] - ts[0]):g}) is shorter than lag_min = {lag_min:g}")
    lags = np.arange(max_lag + 1) * dt
    cr = ensemble_autocorrelation(zs, max_lag, pooled_mean=True)  # (replicas, lags)
    c_mean = cr.mean(axis=0)
    g0 = relaxation_fit(lags, c_mean / c_mean[0].real, lag_min, lag_max, c_min, min_points)[0]
    if not np.isfinite(g0) or g0 <= 0:
        raise ValueError(f"the autocorrelation falls below c_min = {c_min} within fewer than min_points = {min_points} "
                         f"lags after lag_min = {lag_min:g}, or does not decay: nothing to fit (the fluctuation relaxes "
                         "faster than lag_min, or the window is too short)")
    hi_lag = min(float(lag_max), lags[-1], lag_min + span / g0)
    gamma, omega, lo, hi, pts = relaxation_fit(lags, c_mean / c_mean[0].real, lag_min, hi_lag, 0.0, min_points)
    if not np.isfinite(gamma) or gamma * (hi - lo) < 0.5:
        raise ValueError(f"the fit over lags {lo:g} ... {hi:g} spans less than half a relaxation time (gamma = {gamma:.3g}): "
                         "the window is too short for this mode (or lag_max too small)")
    n = cr.shape[0]
    half = zs.shape[0] // 2
    dev = np.abs(zs - zs.mean()) ** 2
    p1r, p2r = dev[:half].mean(axis=0), dev[half:].mean(axis=0)  # per replica
    rng = np.random.default_rng(seed)
    boot = []
    for _ in range(int(n_boot)):
        i = rng.integers(0, n, n)
        cb = cr[i].mean(axis=0)
        g, w = relaxation_fit(lags, cb / cb[0].real, lo, hi + 0.5 * dt, 0.0)[:2]
        boot.append((g, w, p2r[i].mean() / p1r[i].mean()))
    boot = np.array(boot).reshape(-1, 3)
    boot = boot[np.all(np.isfinite(boot), axis=1)]
    scale = np.sqrt(n / (n - 1)) if n > 1 else float("nan")
    err = (lambda j: float(np.std(boot[:, j], ddof=1) * scale)) if len(boot) > 1 else (lambda j: float("nan"))
    p1, p2 = float(p1r.mean()), float(p2r.mean())
    out = {"gamma": gamma, "gamma_err": err(0), "relaxation_time": 1.0 / gamma,
           "lag_lo": lo, "lag_hi": hi, "lag_points": pts, "t0": float(ts[0]), "t1": float(ts[-1]),
           "replicas": int(n), "rms": float(np.sqrt(0.5 * (p1 + p2))),
           "stationarity": p2 / p1 if p1 > 0 else float("nan"), "stationarity_err": err(2)}
    if k is not None:
        out["speed"] = omega / float(k)
        out["speed_err"] = err(1) / float(k)
    return out


def mode_amplitude(density, m: int) -> np.ndarray:
    """a_m = rho_m / rho_0, the m-th Fourier mode of the density along x (last axis) relative to
    the mean, complex; |a_m|^2 is :func:`mode_power`. A profile moving at speed c turns as
    exp(-2 pi i m c t / L)."""
    f = np.fft.rfft(np.asarray(density, float), axis=-1)
    if int(m) != m or not 1 <= int(m) < f.shape[-1]:
        raise ValueError(f"m = {m}: allowed integers 1 ... {f.shape[-1] - 1} for {np.shape(density)[-1]} bins")
    return f[..., int(m)] / np.where(np.abs(f[..., 0]) > 0, f[..., 0], 1.0)


#: a stable mode's fit starts this many wavelengths into the lags (free streaming at v_spread ~
#: 1.5 and the faster branch have died out by ~3 / (k v_spread) = 0.32 wavelength)
RELAX_LAG_PER_WAVELENGTH = 0.3


def mode_relaxation(time, density, L: float, m: int, t0: float = 500.0, t1: float | None = None,
                    lag_min: float | None = None, systematic: bool = True, **kw) -> dict:
    """The damping rate gamma (= -sigma) and phase speed of density mode m of a batch in a
    stationary (stable) stage: :func:`ensemble_relaxation` of :func:`mode_amplitude` over
    t0 <= t <= t1. ``density``: (rows, replicas, bins) along a box of length ``L``. The fit
    starts at ``lag_min`` (default RELAX_LAG_PER_WAVELENGTH x the wavelength, at least 10
    rows); with ``systematic``, ``gamma_sys`` and ``speed_sys`` are the largest changes of
    gamma and the speed when lag_min is x2/3 or x3/2 (a fit that fails there is skipped)."""
    dens = np.asarray(density, float)
    if dens.ndim != 3:
        raise ValueError(f"density has shape {dens.shape}: (rows, replicas, bins) needed")
    if not (np.isfinite(L) and L > 0):
        raise ValueError(f"L = {L}: allowed > 0")
    a = mode_amplitude(dens, m)
    k = 2.0 * np.pi * int(m) / float(L)
    lam = float(L) / int(m)
    dt = float(np.diff(np.asarray(time, float)[:2])[0]) if np.size(time) > 1 else 1.0
    lm = max(10.0 * dt, RELAX_LAG_PER_WAVELENGTH * lam) if lag_min is None else float(lag_min)
    r = ensemble_relaxation(time, a, t0, t1, k=k, lag_min=lm, **kw)
    out = {"m": int(m), "wavelength": lam, "k": k, **r}
    if systematic:
        dg, dc = [], []
        for f in (2.0 / 3.0, 1.5):
            try:
                s = ensemble_relaxation(time, a, t0, t1, k=k, lag_min=f * lm, **{**kw, "n_boot": 0})
            except ValueError:
                continue
            dg.append(abs(s["gamma"] - r["gamma"]))
            dc.append(abs(s["speed"] - r["speed"]))
        out["gamma_sys"] = max(dg) if dg else float("nan")
        out["speed_sys"] = max(dc) if dc else float("nan")
    return out


#: a kicked mode counts as a cluster when its amplitude |a_m| ends above this (chapter6.BATCH_ONSET_A)
KICK_CLUSTER_A = 0.3


#: a group's rate needs this many replicas (fewer: the bootstrap has too few distinct resamples)
KICK_MIN_REPLICAS = 3
#: and this many rows in its fit, over at least this fraction of fit_window
KICK_MIN_POINTS = 10
KICK_MIN_SPAN = 0.2


def kick_response(time, density, L: float, m: int, t_kick: float, amplitude_replica, noise_window: float = 200.0,
                  fit_window: float = 300.0, end_window: float = 100.0, n_boot: int = 200,
                  seed: int = 0, twin_replica=None) -> list[dict]:
    """The density mode m's response to a kick given at ``t_kick`` (warpgran.perturb: a velocity
    wave v_x += A cos(2 pi m x / L + phase), or a density wave n (1 + A cos(...))), one row per
    amplitude A (sorted), then one row ``amplitude = "linear"`` pooling every kicked replica.

    The kick (for a velocity wave, through continuity, eq. 5.1) drives the density mode with one
    phase in every replica, while the noise's phases are random. So a group's mean complex
    amplitude z(t) = <a_m>(t) (:func:`mode_amplitude`, averaged over its replicas) is the
    deterministic response, with the noise cut by 1/sqrt(replicas): a linear mode relaxes as
    exp((sigma - i omega) t) whatever the amplitude. ``rate`` is sigma, the least-squares slope
    of ln|z| over ``fit_window`` from its peak within the first ``fit_window`` after the kick
    (``stage`` "decay"); a peak later than half that window is growth (``stage`` "growth"),
    fitted from a tenth of the window after the kick up to the peak. The fit is cut where |z|
    falls below three times its standard error (from the replicas' scatter about z, averaged
    over the window), or where the response stops being coherent: |z| below half the
    excess power's root (<|a_m|^2> - P_noise)^(1/2), as when grown clusters drift apart at
    their own speeds. ``speed`` = omega L / (2 pi m) from the phase over the same span;
    ``power_rate`` the slope of ln(<|a_m|^2> - P_noise) / 2 there (it needs no common phase).
    Errors: a bootstrap over the group's replicas (it runs ~30% low, like that of
    :func:`ensemble_relaxation`). The unkicked group (A = 0), groups of fewer than
    KICK_MIN_REPLICAS replicas, and fits of fewer than KICK_MIN_POINTS rows or spanning less
    than KICK_MIN_SPAN x ``fit_window`` (a response already at the noise) get NaN.

    The "linear" row is the response per unit amplitude g(t) = sum_r A_r a_r / sum_r A_r^2 over
    the kicked replicas of the groups in which none ended clustered (the least-squares fit of
    a_r = A_r g(t), the optimal estimate if the response is linear), fitted the same way. A rate
    that depends on A (decay for small kicks, growth for large ones, or clusters only above
    some A) marks a finite-amplitude, subcritical instability; one rate for every A, the linear
    regime, where it is the damping of :func:`mode_relaxation` if the mode is a single linear
    mode (Onsager's regression).

    ``density``: (rows, replicas, bins) along a box of length ``L``; ``amplitude_replica``:
    each replica's A. Each row: amplitude (A), replicas, peak (|z| at its peak), t_peak (time
    after the kick), stage, rate, rate_err, speed, speed_err, power_rate, power_rate_err, fit_span,
    final_amplitude (mean |a_m| over the last ``end_window``), clustered (replicas whose mean
    |a_m| there exceeds KICK_CLUSTER_A, each replica's own a_m), noise_amplitude
    (P_noise^(1/2)), and for plots ``coherent`` (|z| at every row), ``rms`` (<|a_m|^2>^(1/2),
    each replica's own) and ``rms_response`` (the same after the twins' subtraction).

    ``twin_replica`` (a paired batch, ``perturb.paired``; -1: none): each replica's unkicked twin, which
    shares its seed and so its trajectory up to the kick. Each kicked replica's a_m less its
    twin's is its response with the noise subtracted until the two trajectories decorrelate;
    its excess power is then <|a_m - a_twin|^2> (nothing subtracted). P_noise is the mean
    power over ``noise_window`` before the kick, every group pooled.
    """
    t = np.asarray(time, float)
    dens = np.asarray(density, float)
    amp_rep = np.asarray(amplitude_replica, float)
    if dens.ndim != 3 or dens.shape[0] != t.size or dens.shape[1] != amp_rep.size:
        raise ValueError(f"density {dens.shape}, time {t.shape}, amplitude_replica {amp_rep.shape}: "
                         "(rows, replicas, bins), (rows,) and (replicas,) needed")
    if not (t[0] + noise_window <= t_kick < t[-1] - end_window):
        raise ValueError(f"t_kick = {t_kick}: allowed {t[0] + noise_window:g} <= t_kick < {t[-1] - end_window:g} "
                         f"(noise_window = {noise_window:g} before it, end_window = {end_window:g} after, within the "
                         f"data's t = {t[0]:g} ... {t[-1]:g})")
    a = mode_amplitude(dens, m)  # (rows, replicas), complex
    raw = np.abs(a)  # each replica's own |a_m| (clusters are counted on it, twins or not)
    p = raw ** 2
    before = (t >= t_kick - noise_window) & (t < t_kick)
    p_noise = float(np.mean(p[before]))
    p_sub = np.full(amp_rep.size, p_noise)  # power subtracted from each replica's
    if twin_replica is not None:
        twin = np.asarray(twin_replica, int)
        if twin.shape != amp_rep.shape or np.any(twin >= amp_rep.size) or np.any(amp_rep[twin[twin >= 0]] != 0.0):
            raise ValueError(f"twin_replica {twin.tolist()}: one index per replica, each naming a replica of "
                             "amplitude 0 (or -1: none)")
        kicked = (amp_rep != 0.0) & (twin >= 0)
        a = a.copy()
        a[:, kicked] -= a[:, twin[kicked]]
        p = np.abs(a) ** 2
        p_sub[kicked] = 0.0
    ia = np.flatnonzero(t >= t_kick)
    first = ia[t[ia] <= t_kick + fit_window]
    end = t >= t[-1] - end_window
    rng = np.random.default_rng(seed)
    nan4 = (np.nan, np.nan, np.nan, 0.0)

    def combine(idx, w):
        """(z, excess power, noise floor of z) of replicas idx with weights w (z = sum w a / sum w A
        for the linear row, the plain mean for a group)."""
        gain = amp_rep[idx] if linear else np.ones(idx.size)  # a_r = gain_r z + noise
        norm = np.sum(w * gain)
        z = (a[:, idx] * w).sum(axis=1) / norm
        # |z|^2 from the powers: sum w^2 (|a|^2 - P_noise) / sum w^2 gain^2, which needs no common phase
        pe = ((p[:, idx] - p_sub[idx]) * w**2).sum(axis=1) / np.sum(w**2 * gain**2)
        # the standard error of z at every row, from the replicas' scatter about gain z
        dev = (np.abs(a[:, idx] - gain * z[:, None]) ** 2 * w**2).sum(axis=1)
        return z, pe, np.sqrt(dev * idx.size / max(idx.size - 1, 1)) / abs(norm)

    def fit(idx, w):
        """(sigma, speed, power rate, span), peak index and z of replicas idx."""
        z, pe, floor_z = combine(idx, w)
        az = np.abs(z)
        i0 = first[int(np.argmax(az[first]))]
        if t[i0] - t_kick >= 0.5 * fit_window:  # still rising half a window on: fit the growth up to the peak
            sel = (t >= t_kick + 0.1 * fit_window) & (t <= t[i0])
        else:
            sel = (t >= t[i0]) & (t <= t[i0] + fit_window)
        floor = 3.0 * float(np.mean(floor_z[sel]))  # (one level per window: a row's own error is too noisy)
        bad = sel & ((az <= floor) | (az < 0.5 * np.sqrt(np.maximum(pe, 0.0))))
        bad[np.flatnonzero(sel)[:KICK_MIN_POINTS]] = False  # judged after the first points
        if bad.any():
            sel &= t < t[np.flatnonzero(bad)[0]]
        if sel.sum() < KICK_MIN_POINTS or t[sel][-1] - t[sel][0] < KICK_MIN_SPAN * fit_window:
            return nan4, i0, z
        tt = t[sel]
        sigma = float(np.polyfit(tt, np.log(az[sel]), 1)[0])
        turn = float(np.polyfit(tt, np.unwrap(np.angle(z[sel])), 1)[0])
        ok = pe[sel] > 0
        prate = float(0.5 * np.polyfit(tt[ok], np.log(pe[sel][ok]), 1)[0]) if ok.sum() >= KICK_MIN_POINTS else np.nan
        return (sigma, -turn * float(L) / (2.0 * np.pi * int(m)), prate, float(tt[-1] - tt[0])), i0, z

    def row(label, idx, w):
        n = idx.size
        (sigma, speed, prate, span), i0, z = fit(idx, w)
        if n < KICK_MIN_REPLICAS or label == 0.0:
            sigma, speed, prate, span = nan4
        boots = []
        if n >= KICK_MIN_REPLICAS and np.isfinite(sigma):
            for _ in range(n_boot):
                pick = rng.integers(0, n, n)
                if np.unique(pick).size < 2:
                    continue
                b = fit(idx[pick], w[pick])[0]
                if np.isfinite(b[0]):
                    boots.append(b[:3])
        boots = np.array(boots).reshape(-1, 3)
        fin = [boots[np.isfinite(boots[:, c]), c] for c in range(3)]
        # (an error from fewer than half the resamples would be too low: those that fail are the wide ones)
        err = [float(np.std(f)) if f.size >= max(3, n_boot // 2) else np.nan for f in fin]
        final = raw[end][:, idx].mean(axis=0)
        return {
            "amplitude": label, "replicas": int(n), "peak": float(np.abs(z[i0])), "t_peak": float(t[i0] - t_kick),
            "stage": "growth" if t[i0] - t_kick >= 0.5 * fit_window else "decay",
            "rate": sigma, "rate_err": err[0], "speed": speed, "speed_err": err[1],
            "power_rate": prate, "power_rate_err": err[2], "fit_span": span,
            "final_amplitude": float(final.mean()), "clustered": int(np.sum(final > KICK_CLUSTER_A)),
            "noise_amplitude": float(np.sqrt(p_noise)), "coherent": np.abs(z),
            "rms": np.sqrt((raw[:, idx] ** 2).mean(axis=1)), "rms_response": np.sqrt(p[:, idx].mean(axis=1)),
        }

    rows = []
    linear = False
    for amp in np.unique(amp_rep):
        idx = np.flatnonzero(amp_rep == amp)
        rows.append(row(float(amp), idx, np.ones(idx.size)))
    linear = True
    calm = [r["amplitude"] for r in rows
            if r["amplitude"] != 0 and r["clustered"] == 0 and np.isfinite(r["final_amplitude"])]
    idx = np.flatnonzero(np.isin(amp_rep, calm))
    if idx.size:
        rows.append(row("linear", idx, amp_rep[idx]))
    return rows
