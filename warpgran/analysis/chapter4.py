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
"""

from __future__ import annotations

import collections
import dataclasses
import math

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
