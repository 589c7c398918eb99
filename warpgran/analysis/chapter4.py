"""Analyses of the chapter 4 experiments (thesis sections 2.1, 4.2, 4.3, 6.2), as pure functions.

Inputs are NumPy arrays (or xarray DataArrays: anything ``np.asarray`` takes) from a run store
(``docs/store.md``: ``time``, ``energy``, ``energy_tagged``, snapshots ``vx``, ``vy`` ...) or from
an engine trace. Units are the thesis' (sigma = m = g = 1).

* :func:`classify_single_particle`: regimes A (stops), B (steady), C (accelerates) of a disk on a
  bumpy slope (sections 2.1, 6.2); :func:`period_of_vy`: the period of v_y (Fig. 4.2, Delta t ~ 4).
* :func:`steady_parts`: the frictional-flow selection of section 4.3.3.
* :func:`bouncing_ball_collisions`, :func:`bouncing_ball_from_counters`,
  :func:`collapse_time_hard_sphere`, :func:`log_law_slope_hard_sphere`, :func:`fit_log_law`:
  the inelastic collapse under gravity (section 4.2, eqs. 4.3-4.5).
* :func:`loglog_slope`: y ~ x^p with the standard error of p (N_c ~ k_n^0.4, Fig. 4.10 b;
  t_c ~ 1/sqrt(k_n), Fig. 4.5 c).
* :func:`frictional_metrics`: section 4.3.3's averages over the selected steady parts of each
  sample, N_w and t_w per particle of the bottom layer.

The experiments' analyses (``ANALYSES``, run by :func:`warpgran.analysis.run_analysis` after a
run; each ``fn(run_dir, store_path, cfg, mat) -> metrics``): :func:`single_particle`,
:func:`collisional_flow`, :func:`frictional_flow`, :func:`bouncing_ball`,
:func:`hard_sphere_limit_collision`.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import os

import numpy as np

__all__ = [
    "RegimeDetails",
    "classify_single_particle",
    "period_of_vy",
    "steady_parts",
    "SOFTEST_K_N",
    "BouncingBall",
    "bouncing_ball_collisions",
    "bouncing_ball_from_counters",
    "collapse_time_hard_sphere",
    "log_law_slope_hard_sphere",
    "LogFit",
    "fit_log_law",
    "loglog_slope",
    "frictional_metrics",
    "single_particle",
    "collisional_flow",
    "frictional_flow",
    "bouncing_ball",
    "hard_sphere_limit_collision",
    "hard_sphere_limit_figure",
    "bouncing_ball_limit_figure",
]


def _xy(time, values):
    t = np.asarray(time, dtype=np.float64).ravel()
    y = np.asarray(values, dtype=np.float64).ravel()
    if t.shape != y.shape:
        raise ValueError(f"time and values differ in length: {t.size} vs {y.size}")
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise ValueError("time must hold >= 2 strictly increasing values")
    return t, y


def _tmean(t, y):
    """Time average of y over t (trapezoid)."""
    if t.size == 1 or t[-1] == t[0]:
        return float(y.mean())
    return float(np.trapezoid(y, t) / (t[-1] - t[0]))


# ------------------------------------------------------------------ single particle (A/B/C)
@dataclasses.dataclass
class RegimeDetails:
    """What :func:`classify_single_particle` measured (energies are per disk, m g sigma units).

    e_tail_max: largest energy over the final ``tail`` fraction of the trace (A test);
    e_early, e_late: time-averaged energy of the first and last third of the post-transient
    part; growth: e_late / e_early (C test); e_max: largest energy of the whole trace.
    """

    regime: str
    e_tail_max: float
    e_early: float
    e_late: float
    growth: float
    e_max: float


def classify_single_particle(time, energy_or_vx, kind: str = "energy", transient: float = 0.25,
                             e_stop: float = 1e-6, tail: float = 0.1, growth: float = 1.5,
                             e_blowup: float = 500.0, return_details: bool = False):
    """Regime of one disk on a bumpy slope: "A" (stops), "B" (steady) or "C" (accelerates).

    Section 2.1 (thesis lines 145): (i) A, the particle stops after a few collisions; (ii) B, it
    quickly reaches a constant averaged velocity and moves almost steadily; (iii) C, it jumps and
    accelerates down the slope. Section 6.2 (line 847) decides the many-particle analogue by
    E-bar > 500 (accelerated) or E-bar = 0 (static) by t = 20000; a short run needs a trend test
    instead, so the thresholds here are:

    * A if the kinetic energy stays below ``e_stop`` (default 1e-6, i.e. |v| < 1.4e-3) over the
      last ``tail`` fraction (10%) of the trace ("goes to ~0": a disk at rest in a pocket of the
      floor keeps only a decaying spring oscillation);
    * else C if the energy ever exceeds ``e_blowup`` (500, section 6.2), or if, after dropping the
      first ``transient`` fraction (25%) of the trace, the time-averaged energy of the last third
      exceeds ``growth`` (1.5) times that of the first third (the mean keeps growing);
    * else B (bounded, fluctuating about a constant mean: growth ratio near 1).

    ``kind="velocity"`` takes v_x (or any velocity) instead and uses 0.5 v^2 in its place (the
    same thresholds then apply to the translational energy along that direction).
    A trace that reaches regime B only after a transient longer than ``transient`` of the run, or
    a B/C case near the boundary (0.14 < sin theta < 0.16, which the thesis calls not sharp,
    line 813), needs a longer run. Note also (line 813) that in regime B a disk starting with too
    little energy may stop: the regime of a given run depends on the initial condition.
    Returns the label, or (label, :class:`RegimeDetails`) with ``return_details``.
    """
    t, y = _xy(time, energy_or_vx)
    if kind == "velocity":
        y = 0.5 * y * y
    elif kind != "energy":
        raise ValueError(f"kind = {kind!r} is invalid: allowed 'energy', 'velocity'")
    if not (0 <= transient < 1 and 0 < tail <= 1):
        raise ValueError("transient must lie in [0, 1) and tail in (0, 1]")
    T0, T1 = t[0], t[-1]
    e_tail = float(y[t >= T1 - tail * (T1 - T0)].max())
    post = t >= T0 + transient * (T1 - T0)
    tp, yp = t[post], y[post]
    third = (tp[-1] - tp[0]) / 3.0
    early, late = tp <= tp[0] + third, tp >= tp[-1] - third
    e_early, e_late = _tmean(tp[early], yp[early]), _tmean(tp[late], yp[late])
    ratio = e_late / e_early if e_early > 0 else (math.inf if e_late > 0 else 1.0)
    e_max = float(y.max())
    if e_tail < e_stop:
        reg = "A"
    elif e_max > e_blowup or ratio > growth:
        reg = "C"
    else:
        reg = "B"
    if return_details:
        return reg, RegimeDetails(reg, e_tail, e_early, e_late, float(ratio), e_max)
    return reg


def _uniform(t, y):
    dt = np.diff(t)
    if np.allclose(dt, dt[0], rtol=1e-6, atol=0):
        return t, y, float(dt[0])
    h = float(np.median(dt))
    tu = np.arange(t[0], t[-1] + 0.5 * h, h)
    return tu, np.interp(tu, t, y), h


def _parabolic(y, k):
    """Sub-sample position of a peak at index k (parabola through k-1, k, k+1)."""
    if 0 < k < y.size - 1:
        a, b, c = y[k - 1], y[k], y[k + 1]
        den = a - 2 * b + c
        if den != 0:
            return k + 0.5 * (a - c) / den
    return float(k)


def period_of_vy(time, vy, t_min: float | None = None, method: str = "acf", min_period: float | None = None,
                 max_period: float | None = None, peak_fraction: float = 0.8) -> float:
    """Dominant period of v_y(t) (Fig. 4.2: Delta t ~ 4 at sin theta = 0.13, one floor disk
    passed per period, so about 1.002 / <v_x>).

    ``t_min`` drops the transient. The series is resampled on a uniform grid if needed and its mean
    removed. method="acf" (default): the biased autocorrelation; among its local maxima with lag
    in [min_period, max_period] (default 5 samples .. a third of the span), the first whose
    height is >= ``peak_fraction`` of the highest one, refined by a parabola. This is the
    fundamental even when harmonics carry more power: v_y of a disk bouncing many times on each
    floor disk is a sharp-edged signal whose strongest Fourier peak is a harmonic (measured: the
    5th at sin theta = 0.13). method="fft": the strongest peak of the Hann-windowed power
    spectrum in the same range (for smooth signals).
    """
    t, y = _xy(time, vy)
    if t_min is not None:
        keep = t >= t_min
        t, y = t[keep], y[keep]
    t, y, h = _uniform(t, y)
    y = y - y.mean()
    span = t[-1] - t[0]
    lo = 5 * h if min_period is None else float(min_period)
    hi = span / 3.0 if max_period is None else float(max_period)
    if not lo < hi:
        raise ValueError(f"no period range: min_period {lo:.4g} >= max_period {hi:.4g} (a longer trace is needed)")
    n = y.size
    if method == "acf":
        m = 1 << int(math.ceil(math.log2(2 * n)))
        f = np.fft.rfft(y, m)
        acf = np.fft.irfft(f * np.conj(f), m)[:n]
        if acf[0] <= 0:
            raise ValueError("v_y is constant: no period")
        acf /= acf[0]
        k_lo, k_hi = max(1, int(math.ceil(lo / h))), min(n - 2, int(hi / h))
        ks = np.arange(k_lo, k_hi + 1)
        peaks = ks[(acf[ks] > acf[ks - 1]) & (acf[ks] >= acf[ks + 1])]
        if peaks.size == 0:
            raise ValueError("no autocorrelation peak in the period range")
        best = acf[peaks].max()
        k = int(peaks[np.flatnonzero(acf[peaks] >= peak_fraction * best)[0]])
        return _parabolic(acf, k) * h
    if method == "fft":
        p = np.abs(np.fft.rfft(y * np.hanning(n))) ** 2
        fr = np.fft.rfftfreq(n, h)
        ok = np.flatnonzero((fr >= 1.0 / hi) & (fr <= 1.0 / lo))
        if ok.size == 0:
            raise ValueError("no frequency in the period range")
        k = int(ok[np.argmax(p[ok])])
        kf = _parabolic(np.log(p + 1e-300), k)
        return 1.0 / (kf * (fr[1] - fr[0]))
    raise ValueError(f"method = {method!r} is invalid: allowed 'acf', 'fft'")


# ------------------------------------------------------------------ frictional flow selection
#: k_n of the softest frictional-flow case, 1/k_n = 2^7 x 1e-5 (section 4.3.3, footnote 3).
SOFTEST_K_N = 1e5 / 2**7


def _longest_from_each_start(y, width):
    """j[i]: the largest index with max(y[i..j]) - min(y[i..j]) < width (two pointers, O(n))."""
    n = y.size
    j_of = np.empty(n, dtype=np.int64)
    qmax, qmin = collections.deque(), collections.deque()
    j = -1
    for i in range(n):
        while qmax and qmax[0] < i:
            qmax.popleft()
        while qmin and qmin[0] < i:
            qmin.popleft()
        if j < i:
            j = i
            qmax.clear(), qmin.clear()
            qmax.append(i), qmin.append(i)
        while j + 1 < n:
            v = y[j + 1]
            hi = max(y[qmax[0]], v)
            lo = min(y[qmin[0]], v)
            if hi - lo >= width:
                break
            j += 1
            while qmax and y[qmax[-1]] <= v:
                qmax.pop()
            qmax.append(j)
            while qmin and y[qmin[-1]] >= v:
                qmin.pop()
            qmin.append(j)
        j_of[i] = j
    return j_of


def steady_parts(time, energy, width: float = 0.45, min_duration: float = 500.0,
                 e_range: tuple[float, float] | None = (0.4, 0.8), soft_exception: bool = False,
                 method: str = "strict"):
    """Steady parts of E(t) by the frictional-flow selection of section 4.3.3 (lines 567-569).

    The thesis: "the steady part of the time sequence ... [is] the part where the width of the
    energy fluctuations is smaller than 0.45 over the time period longer than 500. Second, we
    exclude the data whose averaged energy is out of the range [0.4, 0.8]."

    Interpretation of "width of the energy fluctuations" (max - min of E over the part):

    * method="strict" (default): a part is a maximal interval [t_a, t_b] over which
      max E - min E < ``width`` as a whole, with t_b - t_a > ``min_duration``. Parts are found left
      to right: from the first sample, the interval is extended as far as the width allows; if it
      lasts long enough it is a part and the search resumes after it, otherwise the start moves
      one sample on. Parts do not overlap; a slow drift of more than ``width`` splits a part.
    * method="window": a running window of length ``min_duration``; every sample covered by some
      window whose width is < ``width`` belongs to a steady part (the union of such windows that
      overlap, sharing at least one sample), so a slow drift is allowed as long as the
      fluctuations within any ``min_duration`` stay narrow.

    Then parts whose time-averaged energy lies outside ``e_range`` are dropped (None: keep all).
    ``soft_exception=True`` is footnote 3: for the softest case (k_n = :data:`SOFTEST_K_N`) the
    thesis kept parts below the lower limit, so only the upper limit is applied.

    Returns (parts, mask): a list of (t_start, t_end, mean energy) of the kept parts, and a
    boolean array over ``time``, True on the samples of kept parts.
    """
    t, e = _xy(time, energy)
    n = t.size
    cands = []
    if method == "strict":
        j_of = _longest_from_each_start(e, width)
        i = 0
        while i < n:
            j = int(j_of[i])
            if t[j] - t[i] > min_duration:
                cands.append((i, j))
                i = j + 1
            else:
                i += 1
    elif method == "window":
        j_of = _longest_from_each_start(e, width)
        # window [t_i, t_i + min_duration] is narrow iff its last sample index <= j_of[i]
        end_idx = np.searchsorted(t, t + min_duration, side="right") - 1
        good = np.flatnonzero((t + min_duration <= t[-1] + 1e-12) & (end_idx <= j_of))
        for i in good:  # merge narrow windows that share at least one sample
            if cands and i <= cands[-1][1]:
                cands[-1] = (cands[-1][0], max(cands[-1][1], int(end_idx[i])))
            else:
                cands.append((int(i), int(end_idx[i])))
    else:
        raise ValueError(f"method = {method!r} is invalid: allowed 'strict', 'window'")
    parts = []
    mask = np.zeros(n, dtype=bool)
    for a, b in cands:
        mean = _tmean(t[a:b + 1], e[a:b + 1])
        if e_range is not None:
            lo, hi = e_range
            if mean > hi or (mean < lo and not soft_exception):
                continue
        parts.append((float(t[a]), float(t[b]), mean))
        mask[a:b + 1] = True
    return parts, mask


# ------------------------------------------------------------------ inelastic collapse (4.2)
@dataclasses.dataclass
class BouncingBall:
    """n_collisions: contacts with the floor that began (the first counts if the trace starts in
    contact); t_last_takeoff: time of the last contact -> flight transition (nan if none);
    settled: True if the disk is in contact at the end of the trace; flight_time: total time
    out of contact."""

    n_collisions: int
    t_last_takeoff: float
    settled: bool
    flight_time: float


def bouncing_ball_collisions(time, y, radius: float = 0.5, floor_y: float = 0.0) -> BouncingBall:
    """Collisions of a disk with the flat floor from its height y(t) (contact while y < floor_y +
    radius, the overlap r - y of the flat floor being > 0).

    The trace must resolve every flight: near the collapse the flights last ~ v_c / g with
    v_c = O(1/sqrt(k_n)) (Appendix B), a few tau_c, so sample every step or a few steps (or use
    the engine's counters, :func:`bouncing_ball_from_counters`). Take-off times are interpolated
    linearly between samples.
    """
    t, yy = _xy(time, y)
    contact = yy < floor_y + radius
    starts = np.flatnonzero(~contact[:-1] & contact[1:]) + 1
    ends = np.flatnonzero(contact[:-1] & ~contact[1:])  # last contact sample before a flight
    n_c = int(starts.size + (1 if contact[0] else 0))
    if ends.size:
        k = int(ends[-1])
        z0, z1 = yy[k] - floor_y - radius, yy[k + 1] - floor_y - radius
        t_off = float(t[k] + (t[k + 1] - t[k]) * (-z0) / (z1 - z0)) if z1 != z0 else float(t[k])
    else:
        t_off = math.nan
    dt = np.diff(t)
    flight = float(np.sum(dt[~contact[:-1] & ~contact[1:]]) + 0.5 * np.sum(dt[contact[:-1] != contact[1:]]))
    return BouncingBall(n_c, t_off, bool(contact[-1]), flight)


def bouncing_ball_from_counters(begun_floor, steps_floor, dt: float, t_end: float, in_contact: bool = True
                                ) -> BouncingBall:
    """The same from the engine's floor counters (``Simulation.observables().begun_floor`` and
    ``steps_floor``, or the store's ``collisions_floor`` / ``contact_steps_floor`` at the end).

    flight_time = t_end - steps_floor dt. If the disk is in contact at the end (``in_contact``)
    and has been since its last landing, the last take-off is not known from the counters alone:
    t_last_takeoff is nan. A run starting at contact (``scene.ball_on_floor``) counts its first
    impact as a collision."""
    n = int(np.asarray(begun_floor).sum())
    contact_time = float(np.asarray(steps_floor).sum()) * dt
    return BouncingBall(n, math.nan, bool(in_contact), float(t_end - contact_time))


def collapse_time_hard_sphere(v0, e_w, g: float = 1.0):
    """Eq. 4.3: the time 2 v0 / (g (1 - e_w)) in which a hard ball bouncing with restitution e_w
    makes infinitely many collisions: the sum of its flights 2 v_n / g with v_n = e_w^n v0, v0
    being its first take-off speed (a ball that hits the floor at v0 first takes off at e_w v0,
    so its flights after that impact sum to 2 e_w v0 / (g (1 - e_w)))."""
    e_w = np.asarray(e_w, float)
    if np.any((e_w < 0) | (e_w >= 1)):
        raise ValueError(f"e_w = {e_w} is invalid: allowed range is 0 <= e_w < 1 (eq. 4.3)")
    return 2.0 * np.asarray(v0, float) / (g * (1.0 - e_w))


def log_law_slope_hard_sphere(e_w: float) -> float:
    """d n_c / d ln k_n = 1 / (2 ln(1/e_w)): eq. 4.5 from n_c ~ ln(v_c/v0) / ln e_w with
    v_c ~ k_n^(-1/2) (section 4.2, Appendix B), per natural-log unit of k_n."""
    if not 0 < e_w < 1:
        raise ValueError(f"e_w = {e_w} is invalid: allowed range is 0 < e_w < 1")
    return 1.0 / (2.0 * math.log(1.0 / e_w))


LogFit = collections.namedtuple("LogFit", "slope slope_err intercept intercept_err")
LogFit.__doc__ = """A straight-line fit y = slope * X + intercept with standard errors (nan with 2 points)."""


def _linfit(X, y) -> LogFit:
    X, y = np.asarray(X, float), np.asarray(y, float)
    if X.size != y.size or X.size < 2:
        raise ValueError("need >= 2 points of equal length")
    A = np.stack([X, np.ones_like(X)], 1)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    dof = X.size - 2
    if dof > 0:
        s2 = float(np.sum((y - A @ coef) ** 2) / dof)
        cov = s2 * np.linalg.inv(A.T @ A)
        err = np.sqrt(np.diag(cov))
    else:
        err = np.array([math.nan, math.nan])
    return LogFit(float(coef[0]), float(err[0]), float(coef[1]), float(err[1]))


def fit_log_law(k_n, n_c) -> LogFit:
    """Eq. 4.5: n_c = slope ln k_n + intercept (natural log), least squares with standard errors.
    Compare the slope with :func:`log_law_slope_hard_sphere`."""
    return _linfit(np.log(np.asarray(k_n, float)), n_c)


def loglog_slope(x, y) -> LogFit:
    """Fit y = C x^p: ln y = p ln x + ln C. Returns LogFit(p, p_err, ln C, ln C err). Positive
    data only. E.g. N_c ~ k_n^0.4 (Fig. 4.10 b), t_c ~ k_n^(-1/2) (Fig. 4.5 c, eq. 4.2)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if np.any(x <= 0) or np.any(y <= 0):
        raise ValueError("loglog_slope needs x > 0 and y > 0")
    return _linfit(np.log(x), np.log(y))


# ================================================================== experiment analyses
# Registered as ANALYSES (warpgran.analysis.run_analysis): fn(run_dir, store_path, cfg, mat) ->
# metrics. Each reads only the store (and the composed config for its parameters) and writes its
# figures into run_dir.

def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _open(store_path):
    import xarray as xr

    return xr.open_zarr(store_path, consolidated=False)


def _params(cfg, defaults: dict) -> dict:
    """experiment.params over ``defaults`` (plain Python values)."""
    from omegaconf import OmegaConf

    p = cfg.experiment.get("params") or {}
    p = OmegaConf.to_container(p, resolve=True) if OmegaConf.is_config(p) else dict(p)
    return {**defaults, **p}


def _finite_or_none(x):
    x = float(x)
    return x if math.isfinite(x) else None


# ------------------------------------------------------------------ single particle (4.3.1)
SINGLE_PARTICLE_DEFAULTS = {"transient": 0.25, "e_stop": 1e-6, "tail": 0.1, "growth": 1.5, "e_blowup": 500.0,
                            "period_method": "acf", "vy_window": 20.0}


def single_particle(run_dir, store_path, cfg, mat) -> dict:
    """Section 4.3.1 (figures 4.2-4.3): the chapter 4 metrics of the single disk (E, N_w, t_w,
    multi_w ... over t >= run.t_avg_start, :func:`warpgran.analysis.metrics.metrics_from_store`),
    plus

    * ``regime``: "A" (stops), "B" (steady), "C" (accelerates) from the disk's E(t) over the whole
      run by :func:`classify_single_particle` (thresholds from experiment.params: transient,
      e_stop, tail, growth, e_blowup), with ``regime_growth`` and ``regime_e_late`` (its details);
    * ``period_vy``: :func:`period_of_vy` of v_y(t) (``vy_tagged``) over t >= t_avg_start (Fig. 4.2:
      Delta t ~ 4 at sin theta = 0.13); None when the disk stopped (regime A) or no period is found;
      ``vx_mean`` over the window and ``period_floor_disk`` = floor spacing / <v_x> (one floor disk
      passed per period);
    * figures: energy.png, spacetime.png, snapshot.png (generic) and vy.png (Fig. 4.2: v_y(t) over
      the first ``vy_window`` time units of the averaging window, and the whole run).
    """
    from . import stiffness_metrics

    p = _params(cfg, SINGLE_PARTICLE_DEFAULTS)
    out = stiffness_metrics(run_dir, store_path, cfg, mat)
    ds = _open(store_path)
    t = ds["time"].values
    e = ds["energy_tagged"].values
    vy = ds["vy_tagged"].values
    vx = ds["vx_tagged"].values
    reg, d = classify_single_particle(t, e, transient=p["transient"], e_stop=p["e_stop"], tail=p["tail"],
                                      growth=p["growth"], e_blowup=p["e_blowup"], return_details=True)
    t0 = float(cfg.run.t_avg_start)
    win = t >= t0 - 1e-12
    period = math.nan
    if reg != "A":
        try:
            period = period_of_vy(t, vy, t_min=t0, method=p["period_method"])
        except ValueError:
            period = math.nan
    vx_mean = _tmean(t[win], vx[win]) if win.sum() > 1 else math.nan
    spacing = None
    if "floor_x" in ds:
        fx = np.sort(ds["floor_x"].values)
        if fx.size > 1:
            spacing = float(np.median(np.diff(fx)))
    out.update({
        "regime": reg, "regime_growth": _finite_or_none(d.growth), "regime_e_late": d.e_late,
        "regime_e_tail_max": d.e_tail_max, "period_vy": _finite_or_none(period), "vx_mean": vx_mean,
        "period_floor_disk": _finite_or_none(spacing / vx_mean) if spacing and vx_mean > 0 else None,
    })
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(7, 5.5))
    zoom = win & (t <= t0 + float(p["vy_window"]))
    axes[0].plot(t[zoom], vy[zoom], lw=0.9, color="C3",
                 label=f"$k_n$ = {mat.k_n:.3g}, sin theta = {float(cfg.scenario.sin_theta):.3g}")
    if math.isfinite(period) and zoom.any():
        for k in range(int(float(p["vy_window"]) / period) + 1):
            axes[0].axvline(t[zoom][0] + k * period, color="0.8", lw=0.6, zorder=0)
    axes[0].set_xlabel("t")
    axes[0].set_ylabel("$v_y$")
    per = f"{period:.3g}" if math.isfinite(period) else "none"
    axes[0].set_title(f"Fig. 4.2: regime {reg}, period of $v_y$ = {per} (grey lines)", fontsize=9)
    axes[0].legend(frameon=False, fontsize=8)
    axes[1].plot(t, vy, lw=0.5, color="C3", label="$v_y$")
    axes[1].plot(t, vx, lw=0.8, color="C0", label="$v_x$")
    axes[1].axvline(t0, color="k", lw=0.6, ls=":")
    axes[1].set_xlabel("t")
    axes[1].set_ylabel("velocity")
    axes[1].legend(frameon=False, fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "vy.png"), dpi=120)
    plt.close(fig)
    return out


# ------------------------------------------------------------------ profiles (figs 4.6, 4.9)
def _profiles_figure(prof, path: str, title: str) -> None:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(7, 4), sharey=True)
    y = prof["y"].values
    for ax, name, lab in ((axes[0], "n", "number density n(y)"), (axes[1], "u", "flow velocity u(y)")):
        val, err = prof[name].values, prof[name + "_err"].values
        ax.errorbar(val, y, xerr=np.nan_to_num(err), marker="o", ms=3, lw=1, capsize=2)
        ax.set_xlabel(lab)
    axes[0].set_ylabel("y (from the floor's centre line)")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _profile_metrics(prof, prefix="profile_") -> dict:
    keep = np.isfinite(prof["n"].values) & (prof["count"].values > 0)
    return {prefix + "y": prof["y"].values[keep].tolist(), prefix + "n": prof["n"].values[keep].tolist(),
            prefix + "u": prof["u"].values[keep].tolist(),
            prefix + "n_snapshots": int(prof.attrs["n_snapshots"])}


def collisional_flow(run_dir, store_path, cfg, mat) -> dict:
    """Section 4.3.2 (figures 4.5-4.6): the stiffness metrics (E, N_c, N_w, t_c, t_w, multi_c,
    multi_w with _err, over t >= run.t_avg_start) and the layer profiles n(y), u(y) of figure 4.6
    from the snapshots in the same window (:func:`warpgran.analysis.profiles.layer_profiles`,
    layers one diameter wide, y from the floor disks' centre line, errors from blocks of
    snapshots), drawn in profiles.png and listed as ``profile_y``, ``profile_n``, ``profile_u``.
    Also ``tau_c`` and ``tau_w`` (eq. 4.2; sec. 4.3.2 fn. 2) for comparing t_c with N_c tau_c."""
    from . import stiffness_metrics
    from .profiles import layer_profiles

    p = _params(cfg, {"layer_width": 1.0, "n_blocks": 5})
    out = stiffness_metrics(run_dir, store_path, cfg, mat)
    out.update({"tau_c": mat.tau_c, "tau_w": mat.tau_w})
    ds = _open(store_path)
    t0 = float(cfg.run.t_avg_start)
    try:
        prof = layer_profiles(ds, t0, math.inf, origin="floor", layer_width=float(p["layer_width"]),
                              n_blocks=int(p["n_blocks"]))
    except ValueError as exc:  # no snapshot in the window
        out["profiles_error"] = str(exc)
        return out
    _profiles_figure(prof, os.path.join(run_dir, "profiles.png"),
                     f"Fig. 4.6: collisional flow, $k_n$ = {mat.k_n:.3g}, {prof.attrs['n_snapshots']} snapshots, "
                     f"t in [{prof.attrs['t_first']:.4g}, {prof.attrs['t_last']:.4g}]")
    out.update(_profile_metrics(prof))
    return out


# ------------------------------------------------------------------ frictional flow (4.3.3)
FRICTIONAL_DEFAULTS = {"width": 0.45, "min_duration": 500.0, "e_range": [0.4, 0.8], "method": "strict",
                       "soft_exception": None, "n_blocks": 10}
_SERIES = ("time", "step", "collisions_pp", "collisions_floor", "contact_steps_pp", "contact_steps_floor",
           "contact_steps_multi", "energy_steps")


def _bottom_layer(ds, disks, t_a, t_b):
    """Disks (indices into ``disks``) that touched the floor between the snapshots bracketing
    [t_a, t_b] as closely as possible from inside (outside where the part holds < 2 snapshots),
    from the per-disk cumulative counter ``disk_contact_steps_floor``; and the snapshot times used."""
    st = ds["snap_time"].values
    inner = np.flatnonzero((st >= t_a - 1e-9) & (st <= t_b + 1e-9))
    if inner.size >= 2:
        a, b = int(inner[0]), int(inner[-1])
    else:
        a = int(max(np.searchsorted(st, t_a + 1e-9, side="right") - 1, 0))
        b = int(min(np.searchsorted(st, t_b - 1e-9, side="left"), st.size - 1))
    c = ds["disk_contact_steps_floor"].isel(snap=[a, b], disk=disks).values
    touched = np.flatnonzero(c[1] - c[0] > 0)
    return touched, (float(st[a]), float(st[b]))


def _combine(parts_metrics, weights, names) -> dict:
    """Duration-weighted mean of per-part metrics; errors combined as independent."""
    w = np.asarray(weights, float)
    w = w / w.sum()
    out = {}
    for k in names:
        v = np.array([m[k] for m in parts_metrics], float)
        e = np.array([m[k + "_err"] for m in parts_metrics], float)
        out[k] = float(np.sum(w * v))
        out[k + "_err"] = float(np.sqrt(np.nansum((w * e) ** 2))) if np.isfinite(e).any() else math.nan
    return out


def frictional_metrics(ds, tau_c: float, tau_w: float, t_start: float, width=0.45, min_duration=500.0,
                       e_range=(0.4, 0.8), method="strict", soft_exception=False, n_blocks=10) -> dict:
    """Section 4.3.3's averages over the steady parts of every sample (replica) of a store.

    Each replica's E-bar(t) over t >= t_start goes through :func:`steady_parts` (width,
    min_duration, e_range, method, soft_exception: footnote 3). Per selected part [t_a, t_b]
    (rows of the store), :func:`warpgran.analysis.metrics.block_metrics` over that replica's
    counters gives E, N_c, t_c, multi_c, t_multi per particle in the system and N_w, t_w, multi_w
    per particle *of the bottom layer* (thesis: "the collision rate ... between the particles and
    the slope per particle in the bottom layer"): the disks whose ``disk_contact_steps_floor``
    grew over the part (snapshot resolution, :func:`_bottom_layer`). Parts are combined weighted
    by their duration (errors: the block errors of each part, combined as independent).

    If no part qualifies in any sample (e.g. a run shorter than ``min_duration``), the metrics are
    taken over the whole window t >= t_start of all samples (pooled, the bottom layer being the
    disks that touched the floor in the window) and ``steady_selected`` is False
    (``fallback_whole_window`` True).

    Returns the metrics plus ``parts`` (a list of {sample, seed, t_start, t_end, E_mean,
    n_bottom}), ``n_parts``, ``samples_selected`` (indices of samples with a part),
    ``selected_time``, ``sample_E_mean`` (each sample's E over the window) and ``n_bottom``.
    """
    from .metrics import NAMES, block_metrics

    reps = ds.attrs.get("replicas") or [{"seed": None}] * ds.sizes["replica"]
    R = int(ds.sizes["replica"])
    raw = {k: ds[k].values for k in _SERIES}
    t = raw["time"]
    rep_of = ds["replica_of"].values
    win = t >= t_start - 1e-12
    per_part, weights, parts, sample_e = [], [], [], []
    sys_names = ("E", "N_c", "t_c", "multi_c", "t_multi")
    wall_names = ("N_w", "t_w", "multi_w")

    def part_metrics(r_list, ia, ib):
        """Metrics over rows ia..ib of the replicas r_list (pooled), and the bottom-layer size."""
        disks = np.flatnonzero(np.isin(rep_of, r_list))
        n_sys = disks.size
        ser = {"time": t[ia:ib + 1], "step": raw["step"][ia:ib + 1]}
        for k in _SERIES[2:]:
            ser[k] = raw[k][ia:ib + 1][:, r_list].sum(axis=1)
        bottom, _ = _bottom_layer(ds, disks, float(t[ia]), float(t[ib]))
        n_bot = int(bottom.size)
        m_sys = block_metrics(ser, n_sys, tau_c, tau_w, float(t[ia]), n_blocks)
        m_bot = block_metrics(ser, max(n_bot, 1), tau_c, tau_w, float(t[ia]), n_blocks)
        m = {k: m_sys[k] for k in sys_names}
        m.update({k + "_err": m_sys[k + "_err"] for k in sys_names})
        m.update({k: m_bot[k] for k in wall_names})
        m.update({k + "_err": m_bot[k + "_err"] for k in wall_names})
        return m, n_bot

    for r in range(R):
        e_r = ds["energy"].values[:, r]
        tw, ew = t[win], e_r[win]
        sample_e.append(_tmean(tw, ew) if tw.size > 1 else math.nan)
        if tw.size < 2:
            continue
        found, _ = steady_parts(tw, ew, width=width, min_duration=min_duration,
                                e_range=None if e_range is None else tuple(e_range),
                                soft_exception=soft_exception, method=method)
        for ta, tb, emean in found:
            ia, ib = int(np.searchsorted(t, ta - 1e-12)), int(np.searchsorted(t, tb + 1e-12) - 1)
            if ib - ia < 2:
                continue
            m, n_bot = part_metrics([r], ia, ib)
            per_part.append(m)
            weights.append(tb - ta)
            parts.append({"sample": r, "seed": reps[r].get("seed"), "t_start": ta, "t_end": tb,
                          "E_mean": emean, "n_bottom": n_bot})
    out = {"steady_selected": bool(parts), "fallback_whole_window": not parts, "parts": parts,
           "n_parts": len(parts), "samples_selected": sorted({p["sample"] for p in parts}),
           "n_samples": R, "selected_time": float(sum(weights)), "sample_E_mean": sample_e,
           "selection": {"width": width, "min_duration": min_duration,
                         "e_range": None if e_range is None else list(e_range), "method": method,
                         "soft_exception": bool(soft_exception)}}
    if parts:
        out.update(_combine(per_part, weights, NAMES))
        out["n_bottom"] = float(np.average([p["n_bottom"] for p in parts], weights=weights))
    else:
        idx = np.flatnonzero(win)
        m, n_bot = part_metrics(list(range(R)), int(idx[0]), int(idx[-1]))
        out.update({k: m[k] for k in NAMES})
        out.update({k + "_err": m[k + "_err"] for k in NAMES})
        out["n_bottom"] = n_bot / R
        out["window"] = [float(t[idx[0]]), float(t[idx[-1]])]
    return out


def frictional_flow(run_dir, store_path, cfg, mat) -> dict:
    """Section 4.3.3 (figures 4.8-4.10): run.replicas samples (seeds seed, seed+1, ...), each
    sample's E-bar(t) over t >= run.t_avg_start cut into steady parts by the thesis' selection
    (experiment.params: width 0.45, min_duration 500, e_range [0.4, 0.8], method; soft_exception
    null = automatic, footnote 3, for k_n <= :data:`SOFTEST_K_N`) and the metrics averaged over the
    selected parts only, with N_w, t_w, multi_w per particle of the bottom layer
    (:func:`frictional_metrics`). When no part qualifies, ``steady_selected`` is False and the
    metrics are over the whole window (the ci scale, t_end = 10, is far shorter than one
    500-time-unit part: it always falls back). Figures: energy.png (Fig. 4.8: E(t) of each
    sample, the selected parts shaded), profiles.png (Fig. 4.9: n(y), u(y) of sample 0 over the
    window), snapshot.png."""
    from ..render import draw_snapshot
    from .profiles import layer_profiles

    p = _params(cfg, FRICTIONAL_DEFAULTS)
    soft = p["soft_exception"]
    if soft is None:
        soft = mat.k_n <= SOFTEST_K_N * (1 + 1e-9)
    ds = _open(store_path)
    t0 = float(cfg.run.t_avg_start)
    out = frictional_metrics(ds, mat.tau_c, mat.tau_w, t0, width=float(p["width"]),
                             min_duration=float(p["min_duration"]), e_range=p["e_range"], method=p["method"],
                             soft_exception=bool(soft), n_blocks=int(p["n_blocks"]))
    t = ds["time"].values
    e = ds["energy"].values
    out["E_final"] = float(e[-1].mean())
    out["t_end"] = float(t[-1])
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    reps = ds.attrs.get("replicas") or []
    for r in range(e.shape[1]):
        seed = reps[r].get("seed") if r < len(reps) else None
        line, = ax.plot(t, e[:, r], lw=0.9, label=f"sample {r + 1} (seed {seed})")
        for part in out["parts"]:
            if part["sample"] == r:
                ax.axvspan(part["t_start"], part["t_end"], color=line.get_color(), alpha=0.15)
    if p["e_range"] is not None:
        for v in p["e_range"]:
            ax.axhline(v, color="0.6", lw=0.6, ls="--")
    ax.axvline(t0, color="k", lw=0.6, ls=":")
    ax.set_xlabel("t")
    ax.set_ylabel("kinetic energy per particle E(t)")
    sel = ("steady parts shaded" if out["steady_selected"]
           else "no steady part (width < %g over > %g): metrics over the whole window" % (p["width"], p["min_duration"]))
    ax.set_title(f"Fig. 4.8: frictional flow, $k_n$ = {mat.k_n:.3g}; {sel}", fontsize=9)
    ax.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "energy.png"), dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5, 5))
    draw_snapshot(ds, snap=-1, ax=ax)
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "snapshot.png"), dpi=120)
    plt.close(fig)
    try:
        prof = layer_profiles(ds, t0, math.inf, origin="floor", replica=0, n_blocks=5)
        _profiles_figure(prof, os.path.join(run_dir, "profiles.png"),
                         f"Fig. 4.9: frictional flow, sample 1, $k_n$ = {mat.k_n:.3g}, "
                         f"{prof.attrs['n_snapshots']} snapshots from t = {prof.attrs['t_first']:.4g}")
        out.update(_profile_metrics(prof))
    except ValueError as exc:
        out["profiles_error"] = str(exc)
    return out


# ------------------------------------------------------------------ bouncing ball (4.2)
def bouncing_ball(run_dir, store_path, cfg, mat) -> dict:
    """Section 4.2 (eqs. 4.3-4.5, Appendix B): a disk hitting the flat floor at v0
    (scenario.v0) under gravity g (scenario.g).

    * ``n_c``: the number of collisions with the floor before it stays in contact (the store's
      cumulative ``collisions_floor`` at the end; the impact at t = 0 counts), ``settled``: in
      contact at the end (y < radius), ``t_settle``: the first output row at which the count
      reached its final value (an upper bound, to output.every);
    * ``e_w`` = ``mat.wall().e`` (Appendix B), ``v_c`` = :func:`warpgran.material.critical_impact_velocity`,
      ``n_c_estimate`` = 1 + ceil(ln(v_c / v0) / ln e_w) (impacts at v0, e_w v0, ... until one
      below v_c), ``log_law_slope`` = 1 / (2 ln(1/e_w)) = d n_c / d ln k_n (eq. 4.5);
    * ``t_collapse_eq_4_3`` = 2 v0 / (g (1 - e_w)) as printed (v0 the first take-off speed), and
      ``t_collapse_hard_sphere`` = 2 e_w v0 / (g (1 - e_w)), the hard ball's collapse time for
      this start (first impact at t = 0 at speed v0, take-off at e_w v0);
    * figure bounce.png: the height of the lowest point y - r (from y_tagged, resolved to
      output.every) with the rows where a contact began marked, and the collision count against
      the hard-sphere impact times (eq. 4.3).
    """
    ds = _open(store_path)
    t = ds["time"].values
    y = ds["y_tagged"].values
    n_cum = ds["collisions_floor"].values.reshape(t.size, -1).sum(axis=1)
    r = 0.5 * float(np.asarray(ds["diameter"].values)[0])
    g = float(cfg.scenario.g)
    v0 = abs(float(cfg.scenario.v0))
    wall = mat.wall()
    e_w = wall.e
    n_c = int(round(n_cum[-1]))
    hard = math.isinf(mat.k_n)  # engine=event_driven: v_c is the model's rest threshold v_rest
    settled = bool(y[-1] < r or (hard and abs(y[-1] - r) <= 1e-12))  # a hard disk at rest has y = r
    t_settle = float(t[int(np.flatnonzero(n_cum >= n_cum[-1])[0])])
    v_c = float(mat.v_c) if hard else _critical_impact_velocity(mat, g)
    est = 1 + math.ceil(math.log(v_c / v0) / math.log(e_w)) if 0 < v_c < v0 else 1
    out = {
        "n_c": n_c, "settled": settled, "t_settle": t_settle, "e_w": e_w, "tau_w": wall.tau,
        "v_c": v_c, "v0": v0, "n_c_estimate": int(est), "log_law_slope": log_law_slope_hard_sphere(e_w),
        "t_collapse_eq_4_3": float(collapse_time_hard_sphere(v0, e_w, g)),
        "t_collapse_hard_sphere": float(collapse_time_hard_sphere(e_w * v0, e_w, g)),
        "t_end": float(t[-1]),
    }
    # the hard sphere's impact times: 0, then flights 2 e^k v0 / g
    k = np.arange(0, max(n_c, est) + 5)
    t_imp = np.concatenate([[0.0], np.cumsum(2.0 * e_w ** (k + 1) * v0 / g)])
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    axes[0].plot(t, y - r, lw=0.8, color="C0", label="y - r (lowest point)")
    began = np.flatnonzero(np.diff(n_cum) > 0) + 1
    axes[0].plot(t[began], (y - r)[began], "v", ms=3, color="C3", label="contact began (row)")
    axes[0].axhline(0.0, color="k", lw=0.5)
    axes[0].set_ylabel("height")
    axes[0].legend(frameon=False, fontsize=8)
    axes[0].set_title(f"bouncing ball, $k_n$ = {mat.k_n:.3g}: {n_c} collisions, $v_c$ = {v_c:.3g}, "
                      f"$e_w$ = {e_w:.4f}", fontsize=9)
    axes[1].step(t, n_cum, where="post", color="C0",
                 label="event-driven (collisions_floor)" if hard else "DEM (collisions_floor)")
    axes[1].step(t_imp, np.arange(1, t_imp.size + 1), where="post", color="k", lw=0.7, ls="--",
                 label="hard sphere (eq. 4.3)")
    axes[1].axvline(out["t_collapse_hard_sphere"], color="0.6", lw=0.7, ls=":")
    axes[1].set_ylim(0, max(n_c, est) * 1.3 + 1)
    axes[1].set_xlabel("t")
    axes[1].set_ylabel("collisions")
    axes[1].legend(frameon=False, fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "bounce.png"), dpi=120)
    plt.close(fig)
    return out


def _critical_impact_velocity(mat, g):
    from ..material import critical_impact_velocity

    return float(critical_impact_velocity(mat.k_n, mat.eta_n, g=g))


# ------------------------------------------------------------------ IHS limit of a collision
HS_COLLISION_DEFAULTS = {"k_n_list": [5e4, 5e5, 5e6], "n_angles": 35, "angle_max_deg": 85.0, "angles_deg": None,
                         "spin": [0.0, 0.0], "v_rel": 1.0, "dt_fraction": 100.0, "margin_stick_deg": 1.0,
                         "margin_slide_deg": 3.0}


def hard_sphere_limit_collision(run_dir, store_path, cfg, mat) -> dict:
    """Sections 3.2-3.3 and 4.1: the DEM binary collision against the inelastic-hard-sphere rule
    (eqs. 3.9-3.15) as k_n grows with e_n, beta, mu held (the material's).

    Runs :func:`warpgran.analysis.ihs.collision_angle_scan` at experiment.params.k_n_list and the
    impact angles (``angles_deg``, or ``n_angles`` from 0 to ``angle_max_deg``), with the run's
    integrator and dt = tau_c / dt_fraction, and writes ihs_angle_scan.png (post-collision
    velocities vs angle) and ihs_convergence.png (the largest error vs k_n). Metrics, lists over
    k_n_list: ``err_no_sliding`` (max over 0 < psi < pi - gamma_0 - margin of |DEM - IHS| / v,
    centre and rim velocities), ``err_sliding_eff`` (psi > pi - gamma_0(mu_eff) + margin, against
    the rule with mu_eff) and ``err_sliding`` (the same angles against the bare mu: a
    k_n-independent offset), ``err_all_eff`` (all angles, mu_eff); ``mu_eff`` and
    ``mu_eff_factor`` (:func:`warpgran.analysis.ihs.dem_sliding_friction_factor`); the slopes
    d ln err / d ln k_n (``slope_no_sliding``: ~ -1/2, tau_c); and the stiffest k_n's errors as
    scalars. The run itself (a head-on binary collision) adds the ``binary_collision`` metrics."""
    from . import binary_collision
    from . import ihs

    p = _params(cfg, HS_COLLISION_DEFAULTS)
    out = binary_collision(run_dir, store_path, cfg, mat)
    if p["angles_deg"] is not None:
        angles = np.radians(np.asarray(p["angles_deg"], float))
    else:
        angles = np.radians(np.linspace(0.0, float(p["angle_max_deg"]), int(p["n_angles"])))
    k_list = [float(k) for k in p["k_n_list"]]
    e_n, beta, mu = mat.e_n, mat.beta, mat.mu
    scan = ihs.collision_angle_scan(k_list, angles, e_n, beta, mu, spin=tuple(p["spin"]), v_rel=float(p["v_rel"]),
                                    integrator=str(cfg.integrator.name), dt_fraction=float(p["dt_fraction"]))
    ihs.plot_collision_angle_scan(scan, os.path.join(run_dir, "ihs_angle_scan.png"))
    factor = ihs.dem_sliding_friction_factor(e_n)
    psi_stick = math.pi - float(scan["gamma_0"])
    psi_slide = math.pi - float(ihs.gamma_0(e_n, beta, scan["mu_eff"]))
    stick = (angles > 0) & (angles < psi_stick - math.radians(float(p["margin_stick_deg"])))
    slide = angles > psi_slide + math.radians(float(p["margin_slide_deg"]))

    def mx(a, sel):
        return [float(v) for v in a[:, sel].max(axis=1)] if sel.any() else [math.nan] * len(k_list)

    out.update({
        "k_n_list": k_list, "angles_deg": np.degrees(angles).tolist(), "mu_eff": float(scan["mu_eff"]),
        "mu_eff_factor": factor, "gamma_0": float(scan["gamma_0"]), "psi_stick_deg": math.degrees(psi_stick),
        "n_angles_no_sliding": int(stick.sum()), "n_angles_sliding": int(slide.sum()),
        "err_no_sliding": mx(scan["err"], stick), "err_sliding_eff": mx(scan["err_eff"], slide),
        "err_sliding": mx(scan["err"], slide), "err_all_eff": mx(scan["err_eff"], np.ones_like(stick)),
    })
    for name in ("err_no_sliding", "err_sliding_eff", "err_sliding"):
        vals = np.asarray(out[name], float)
        out[name + "_stiffest"] = _finite_or_none(vals[-1])
        ok = np.isfinite(vals) & (vals > 0)
        out["slope_" + name[4:]] = (loglog_slope(np.asarray(k_list)[ok], vals[ok]).slope
                                     if ok.sum() >= 2 else None)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    kk = np.asarray(k_list)
    for name, lab in (("err_no_sliding", "no sliding, vs IHS mu"), ("err_sliding_eff", "sliding, vs IHS mu_eff"),
                      ("err_sliding", "sliding, vs IHS mu"), ("err_all_eff", "all angles, vs IHS mu_eff")):
        ax.loglog(kk, np.asarray(out[name], float), "o-", ms=4, label=lab)
    if np.isfinite(out["err_no_sliding"][0]):
        ax.loglog(kk, out["err_no_sliding"][0] * np.sqrt(kk[0] / kk), "k:", lw=0.8, label=r"$\propto k_n^{-1/2}$")
    ax.set_xlabel("$k_n$")
    ax.set_ylabel("max |DEM - IHS| / v")
    ax.set_title(f"e_n = {e_n:.3g}, beta = {beta:.3g}, mu = {mu:.3g} (mu_eff = {scan['mu_eff']:.4g})", fontsize=9)
    ax.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "ihs_convergence.png"), dpi=120)
    plt.close(fig)
    return out


# ------------------------------------------------------------------ the hard-sphere limit, both models
def _ed_split(rows, key="material.k_n"):
    """(DEM rows with finite k_n, event-driven rows) of a sweep's completed jobs (sweep.collect)."""
    dem, ed = [], []
    for r in rows:
        if r.get("status") != "complete" or "metrics" not in r:
            continue
        m = r["metrics"]
        k = r["overrides"].get(key)
        try:
            k = float(k) if k is not None else None
        except ValueError:
            k = None
        if m.get("engine") == "event_driven" or (k is not None and math.isinf(k)):
            ed.append(r)
        elif k is not None and k > 0:
            dem.append((k, r))
    return sorted(dem, key=lambda kr: kr[0]), ed


def hard_sphere_limit_figure(rows, path: str, names=("E", "N_c", "N_w")) -> dict | None:
    """Figure 4.5 (a, b) with the hard-disk model: E, N_c, N_w of the DEM jobs of a sweep against
    1/k_n, and the event-driven job(s) (material.k_n = inf or engine=event_driven) as the
    1/k_n -> 0 point at the left edge (drawn at a quarter of the smallest 1/k_n, the axis being
    logarithmic), all with their block errors; the event-driven value is also drawn as a band
    across the axis. Returns the numbers plotted, or None without both kinds of job."""
    dem, ed = _ed_split(rows)
    if not dem or not ed:
        return None
    plt = _plt()
    inv = np.array([1.0 / k for k, _ in dem])
    x0 = inv.min() / 4.0
    fig, axes = plt.subplots(1, len(names), figsize=(3.4 * len(names), 3.2), squeeze=False)
    out = {"inv_k_n": inv.tolist(), "event_driven_x": x0}
    for ax, name in zip(axes[0], names):
        y = np.array([r["metrics"].get(name, np.nan) for _, r in dem], float)
        e = np.nan_to_num(np.array([r["metrics"].get(name + "_err", 0.0) or 0.0 for _, r in dem], float))
        ax.errorbar(inv, y, yerr=e, marker="o", ms=4, lw=1, capsize=2, color="C0", label="DEM")
        ye = np.array([r["metrics"].get(name, np.nan) for r in ed], float)
        ee = np.nan_to_num(np.array([r["metrics"].get(name + "_err", 0.0) or 0.0 for r in ed], float))
        ym, em = float(np.nanmean(ye)), float(np.sqrt(np.sum(ee**2)) / len(ee))
        ax.errorbar([x0] * len(ye), ye, yerr=ee, marker="s", ms=5, lw=0, elinewidth=1, capsize=3, color="C3",
                    label="event-driven (1/$k_n$ = 0)")
        ax.axhspan(ym - em, ym + em, color="C3", alpha=0.12, lw=0)
        ax.set_xscale("log")
        ax.set_xlabel("$1/k_n$")
        ax.set_title(name, fontsize=10)
        out[name] = {"dem": y.tolist(), "dem_err": e.tolist(), "event_driven": ye.tolist(), "event_driven_err": ee.tolist()}
    axes[0][0].legend(frameon=False, fontsize=7)
    fig.suptitle("hard-sphere limit: DEM against the inelastic hard-disk model (left edge: 1/$k_n$ = 0)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return out


def bouncing_ball_limit_figure(rows, path: str) -> dict | None:
    """Section 4.2 with both models: the DEM's collision count n_c against ln k_n (eq. 4.5, its
    fit and the predicted slope 1 / (2 ln(1/e_w))), and the time at which the ball comes to rest
    against 1/k_n with the event-driven collapse time (1/k_n = 0) and eq. 4.3's hard-sphere value
    2 e_w v0 / (g (1 - e_w)) for this start. Returns the numbers, or None without DEM jobs."""
    dem, ed = _ed_split(rows)
    dem = [(k, r) for k, r in dem if "n_c" in r["metrics"]]
    if len(dem) < 2:
        return None
    plt = _plt()
    k = np.array([kk for kk, _ in dem])
    n_c = np.array([r["metrics"]["n_c"] for _, r in dem], float)
    t_s = np.array([r["metrics"]["t_settle"] for _, r in dem], float)
    fit = fit_log_law(k, n_c)
    m0 = dem[0][1]["metrics"]
    out = {"k_n": k.tolist(), "n_c": n_c.tolist(), "t_settle": t_s.tolist(), "fit_slope": fit.slope,
           "fit_slope_err": fit.slope_err, "log_law_slope": m0["log_law_slope"],
           "t_collapse_hard_sphere": m0["t_collapse_hard_sphere"]}
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.4))
    axes[0].plot(np.log(k), n_c, "o", color="C0", label="DEM")
    xx = np.linspace(np.log(k).min(), np.log(k).max(), 50)
    axes[0].plot(xx, fit.slope * xx + fit.intercept, "-", color="C0", lw=0.8,
                 label=f"fit: slope {fit.slope:.2f} $\\pm$ {fit.slope_err:.2f}")
    axes[0].plot(xx, m0["log_law_slope"] * (xx - xx[0]) + fit.slope * xx[0] + fit.intercept, "k--", lw=0.8,
                 label=f"eq. 4.5: 1/(2 ln(1/$e_w$)) = {m0['log_law_slope']:.2f}")
    axes[0].set_xlabel("ln $k_n$")
    axes[0].set_ylabel("collisions before rest $n_c$")
    inv = 1.0 / k
    x0 = inv.min() / 4.0
    axes[1].plot(inv, t_s, "o", color="C0", label="DEM: time of rest")
    axes[1].axhline(m0["t_collapse_hard_sphere"], color="k", ls="--", lw=0.8,
                    label="eq. 4.3: $2 e_w v_0 / (g (1 - e_w))$")
    if ed:
        te = [r["metrics"].get("t_first_rest") or r["metrics"]["t_settle"] for r in ed]  # exact, else the row
        axes[1].plot([x0] * len(te), te, "s", color="C3", label="event-driven (1/$k_n$ = 0)")
        out["event_driven_t_settle"] = te
        out["event_driven_n_c"] = [r["metrics"]["n_c"] for r in ed]
        axes[0].set_title(f"event-driven: {out['event_driven_n_c'][0]} bounces to v < v_rest", fontsize=8)
    axes[1].set_xscale("log")
    axes[1].set_xlabel("$1/k_n$")
    axes[1].set_ylabel("t at rest")
    for ax in axes:
        ax.legend(frameon=False, fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return out


ANALYSES = {
    "single_particle": single_particle,
    "collisional_flow": collisional_flow,
    "frictional_flow": frictional_flow,
    "bouncing_ball": bouncing_ball,
    "hard_sphere_limit_collision": hard_sphere_limit_collision,
}
