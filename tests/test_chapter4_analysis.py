"""Chapter 4 analyses (warpgran.analysis.chapter4) on synthetic traces and short engine runs (CPU).

Single disk on the bumpy slope (sections 2.1, 4.3.1, 6.2): n_s = 20, Table 6.1 material
(e_n = beta = 0.7, k_n = 5e4, mu = 0.5), AB2, dt = 1e-4, released at rest at a random height
(alpha = 0.5). Measured (CPU, float64, deterministic):
* sin theta = 0.05, seed 0: stops by t ~ 12 (A); 40 time units are run.
* sin theta = 0.13, seed 2: steady from the start, <E> = 0.065, <v_x> = 0.240, v_y period 4.19
  (B, Fig. 4.2: ~4); 100 time units. Seeds 0, 1 and 4 stop instead (E -> 0 by t ~ 30): a disk
  released with too little energy stops in regime B (thesis line 813), so the seed matters.
* sin theta = 0.30, seed 0: E grows from ~9 to ~58 between the first and last thirds (C); 100.
Ball dropped on the flat floor at v0 = 1 (gear3, dt = tau_c/100): n_c = 19, 24, 30 collisions
at k_n = 5e4, 8e5, 1.28e7: slope 1.95 +- 0.07 per ln k_n against 1/(2 ln(1/e_w)) = 1.99 (eq. 4.5).
"""

import math

import numpy as np
import pytest

from warpgran import material as M
from warpgran import scene as S
from warpgran.analysis import chapter4 as C
from warpgran.engine import Simulation


# ------------------------------------------------------------------------- helpers
def single_particle_run(sin_theta, T, seed, every=0.01):
    sc = S.slope(1, sin_theta, floor="bumpy", n_s=20, alpha=0.5, seed=seed)
    sim = Simulation(sc, M.from_restitution(0.7, 0.7, 5e4, 0.5), integrator="ab2")
    n = int(round(every / sim.dt))
    rows = int(round(T / every))
    t, E, v = np.zeros(rows), np.zeros(rows), np.zeros((rows, 2))
    for k in range(rows):
        sim.run(n)
        t[k] = sim.time
        v[k] = sim.state()["v"][0]
        E[k] = sim.kinetic_energy()[0]
    return t, E, v


@pytest.fixture(scope="module")
def runs():
    return {0.05: single_particle_run(0.05, 40.0, 0), 0.13: single_particle_run(0.13, 100.0, 2),
            0.30: single_particle_run(0.30, 100.0, 0)}


# ------------------------------------------------------------------------- classifier
def test_classifier_on_synthetic_traces():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 200, 4001)
    decaying = 0.3 * np.exp(-t / 5) * (1 + 0.5 * np.sin(7 * t) ** 2)
    steady = 0.07 + 0.05 * rng.random(t.size) + 0.03 * np.sin(2 * np.pi * t / 4)
    steady[:200] = np.linspace(0, 0.1, 200)  # start-up transient within the first 25%
    growing = (0.3 * t / 10) ** 2 * (1 + 0.3 * rng.random(t.size))
    assert C.classify_single_particle(t, decaying) == "A"
    assert C.classify_single_particle(t, steady) == "B"
    assert C.classify_single_particle(t, growing) == "C"
    # a sudden blow-up (E > 500, section 6.2) is C whatever the trend
    burst = steady.copy()
    burst[2000] = 600.0
    assert C.classify_single_particle(t, burst) == "C"
    # velocities instead of energies
    assert C.classify_single_particle(t, 0.3 * t, kind="velocity") == "C"
    assert C.classify_single_particle(t, 0.25 + 0.05 * np.sin(t), kind="velocity") == "B"
    assert C.classify_single_particle(t, np.exp(-t), kind="velocity") == "A"
    reg, d = C.classify_single_particle(t, steady, return_details=True)
    assert reg == "B" and 0.8 < d.growth < 1.2


@pytest.mark.parametrize("sin_theta,expected", [(0.05, "A"), (0.13, "B"), (0.30, "C")])
def test_classifier_on_engine_runs(runs, sin_theta, expected):
    t, E, v = runs[sin_theta]
    reg, d = C.classify_single_particle(t, E, return_details=True)
    assert reg == expected, d
    assert C.classify_single_particle(t, v[:, 0], kind="velocity") == expected
    if expected == "B":
        assert 0.03 < d.e_late < 0.15 and abs(d.growth - 1) < 0.1, d


# ------------------------------------------------------------------------- period of v_y
def test_period_on_synthetic_signals():
    t = np.linspace(0, 200, 20001)
    assert C.period_of_vy(t, np.sin(2 * np.pi * t / 3.7)) == pytest.approx(3.7, rel=2e-3)
    assert C.period_of_vy(t, np.sin(2 * np.pi * t / 3.7), method="fft") == pytest.approx(3.7, rel=5e-3)
    # a sawtooth with strong harmonics and noise: the autocorrelation finds the fundamental
    rng = np.random.default_rng(1)
    saw = ((t / 4.2) % 1.0) ** 3 + 0.3 * np.sin(2 * np.pi * 5 * t / 4.2) + 0.05 * rng.normal(size=t.size)
    assert C.period_of_vy(t, saw) == pytest.approx(4.2, rel=1e-2)
    # non-uniform sampling is resampled
    tn = np.sort(rng.uniform(0, 200, 8000))
    assert C.period_of_vy(tn, np.sin(2 * np.pi * tn / 3.7)) == pytest.approx(3.7, rel=1e-2)


def test_period_of_vy_on_the_steady_run(runs):
    t, E, v = runs[0.13]
    p = C.period_of_vy(t, v[:, 1], t_min=10.0)
    assert p == pytest.approx(4.0, rel=0.25)  # Fig. 4.2: Delta t ~ 4
    # one floor disk (spacing 1.002) per period
    assert p == pytest.approx(1.002 / v[t >= 10.0, 0].mean(), rel=0.03)


# ------------------------------------------------------------------------- steady parts
def synthetic_frictional_trace(dt=0.5, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(0, 6000, dt)
    e = np.empty_like(t)
    segs = [  # (t0, t1, base, noise width): steady iff width < 0.45 and t1 - t0 > 500
        (0, 1000, 0.20, 0.05),    # steady, mean 0.225 < 0.4: excluded (kept by the soft exception)
        (1000, 2000, 0.60, 0.30),  # steady, mean 0.75: kept
        (2000, 2600, 1.00, 0.60),  # too wide
        (2600, 3000, 0.50, 0.10),  # too short (400)
        (3000, 3800, 1.20, 0.20),  # steady, mean 1.3 > 0.8: excluded
        (3800, 6000, 0.45, 0.20),  # steady, mean 0.55: kept
    ]
    for a, b, base, w in segs:
        sel = (t >= a) & (t < b)
        e[sel] = base + w * rng.random(sel.sum())
    return t, e


@pytest.mark.parametrize("method", ["strict", "window"])
def test_steady_parts_selection(method):
    t, e = synthetic_frictional_trace()
    parts, mask = C.steady_parts(t, e, method=method)
    assert [(round(a), round(b, -1)) for a, b, _ in parts] == [(1000, 2000), (3800, 6000)]
    assert parts[0][2] == pytest.approx(0.75, abs=0.01) and parts[1][2] == pytest.approx(0.55, abs=0.01)
    assert mask.sum() == pytest.approx((1000 + 2200) / 0.5, abs=4)
    assert not mask[(t > 2000) & (t < 3800)].any()
    # without the energy range: also the low (0.225) and high (1.3) steady parts
    parts_all, _ = C.steady_parts(t, e, e_range=None, method=method)
    means = sorted(m for _, _, m in parts_all)
    assert means == pytest.approx([0.225, 0.55, 0.75, 1.3], abs=0.01)
    # footnote 3 (softest case): parts below 0.4 kept, above 0.8 still excluded
    parts_soft, _ = C.steady_parts(t, e, soft_exception=True, method=method)
    assert sorted(m for _, _, m in parts_soft) == pytest.approx([0.225, 0.55, 0.75], abs=0.01)


def test_steady_parts_strict_splits_a_slow_drift_and_window_does_not():
    t = np.arange(0, 3000, 1.0)
    e = 0.3 + 0.3 * t / 3000 + 0.1 * np.sin(t)  # drifts by 0.3; +-0.1 fluctuations
    strict, _ = C.steady_parts(t, e, width=0.45, e_range=None)
    window, _ = C.steady_parts(t, e, width=0.45, e_range=None, method="window")
    assert len(window) == 1 and window[0][:2] == (0.0, 2999.0)
    assert len(strict) == 1  # total width 0.5 > 0.45: the strict part stops before the end
    assert strict[0][1] < 2999.0 and strict[0][1] - strict[0][0] > 500


def flow_then_rest_trace(dt=0.5, seed=1):
    """E(t) of a sample that flows at E = 0.25-0.35 for t < 800, then stops (E falls by e every
    10 time units) and rests (creep at E ~ 1e-5, as a pile at rest measures, E < 2e-4)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, 3000, dt)
    e = np.where(t < 800, 0.25 + 0.1 * rng.random(t.size), 0.3 * np.exp(-(t - 800) / 10.0))
    return t, e + 1e-5 * rng.random(t.size)


@pytest.mark.parametrize("method", ["strict", "window"])
def test_steady_parts_refuse_a_pile_at_rest(method):
    """Footnote 3's exception (no lower energy limit) and a selection without e_range keep only
    the flowing part, not the pile at rest: a sample below the floor E_AT_REST is in no part."""
    from warpgran.analysis.chapter4.flow import E_AT_REST

    assert 1e-3 < E_AT_REST < 0.25  # between a pile at rest and the slowest flows
    t, e = flow_then_rest_trace()
    rest = t > 900
    # without the floor, both selections take the resting pile for a steady flow (the hole)
    for kw in ({"soft_exception": True}, {"e_range": None}):
        parts, mask = C.steady_parts(t, e, method=method, e_floor=None, **kw)
        assert mask[rest].any(), kw
        assert min(m for _, _, m in parts) < E_AT_REST or parts[0][1] > 2000, (kw, parts)
    # with it: one part, the flow before the stop, mean 0.30
    for kw in ({"soft_exception": True}, {"e_range": None}):
        parts, mask = C.steady_parts(t, e, method=method, **kw)
        assert len(parts) == 1, (kw, parts)
        a, b, mean = parts[0]
        assert a == 0.0 and 790 <= b < 900 and mean == pytest.approx(0.30, abs=0.01), (kw, parts)
        assert not mask[rest].any() and mask[t < 700].all()
    # the thesis' range [0.4, 0.8] without the exception: nothing (0.30 < 0.4)
    assert C.steady_parts(t, e, method=method)[0] == []
    # a pile at rest throughout: no part at all, whatever the range
    still = 1e-5 * np.random.default_rng(2).random(t.size)
    assert C.steady_parts(t, still, method=method, soft_exception=True)[0] == []
    assert C.steady_parts(t, still, method=method, e_range=None)[0] == []
    assert len(C.steady_parts(t, still, method=method, e_range=None, e_floor=None)[0]) == 1
    # a flow that dips below the floor once (a jam and restart) is cut there into two parts
    jam = np.where((t > 1400) & (t < 1420), 0.01, 0.5 + 0.1 * np.sin(t))
    parts, mask = C.steady_parts(t, jam, method=method)
    assert len(parts) == 2 and parts[0][1] <= 1400 < 1420 <= parts[1][0] and not mask[(t > 1400) & (t < 1420)].any()


def test_frictional_selection_from_experiment_params():
    """experiment.params -> frictional_metrics' arguments: the thesis' rule by default, the
    "flowing" preset, a key given besides a preset, and bad values named by their config key."""
    from warpgran.analysis.chapter4.flow import E_AT_REST, SOFTEST_K_N, frictional_selection
    from warpgran.material import ParameterError

    d = frictional_selection({}, 5e4)
    assert d == {"width": 0.45, "min_duration": 500.0, "e_range": (0.4, 0.8), "method": "strict",
                 "soft_exception": False, "e_floor": E_AT_REST, "n_blocks": 10, "selection": "thesis"}
    assert frictional_selection({}, SOFTEST_K_N)["soft_exception"] is True  # footnote 3, automatic
    f = frictional_selection({"selection": "flowing"}, SOFTEST_K_N)
    assert f["width"] == math.inf and f["e_range"] == (0.3, 1.2) and f["soft_exception"] is False
    assert f["min_duration"] == 500.0 and f["e_floor"] == E_AT_REST
    # an experiment's own listing of the thesis values does not block the preset
    listed = {"selection": "flowing", "width": 0.45, "e_range": [0.4, 0.8], "min_duration": 500.0, "method": "strict"}
    assert frictional_selection(listed, 5e4) == f
    # a key given another value wins over the preset
    g = frictional_selection({"selection": "flowing", "e_range": [0.2, 1.5]}, 5e4)
    assert g["e_range"] == (0.2, 1.5) and g["width"] == math.inf
    # the literal values, from the analysis command line (JSON) or Hydra
    h = frictional_selection({"width": 1e9, "e_range": [0.3, 1.2], "e_floor": None, "soft_exception": True}, 5e4)
    assert h["width"] == 1e9 and h["e_range"] == (0.3, 1.2) and h["e_floor"] is None and h["soft_exception"]
    assert frictional_selection({"width": "inf"}, 5e4)["width"] == math.inf
    assert frictional_selection({"e_range": None}, 5e4)["e_range"] is None
    for bad, key in (({"selection": "relaxed"}, "selection"), ({"width": 0}, "width"), ({"width": "wide"}, "width"),
                     ({"e_range": [0.8, 0.4]}, "e_range"), ({"e_range": 0.4}, "e_range"), ({"method": "loose"}, "method"),
                     ({"min_duration": -1}, "min_duration"), ({"e_floor": -0.1}, "e_floor"),
                     ({"soft_exception": "yes"}, "soft_exception"), ({"n_blocks": 0}, "n_blocks")):
        with pytest.raises(ParameterError, match=rf"experiment\.params\.{key} = .* is invalid: allowed"):
            frictional_selection(bad, 5e4)


# ------------------------------------------------------------------------- inelastic collapse
def test_collapse_time_and_log_law_formulas():
    assert C.collapse_time_hard_sphere(1.0, 0.7) == pytest.approx(2 / 0.3)  # eq. 4.3
    assert C.collapse_time_hard_sphere(np.array([1.0, 2.0]), 0.5, g=2.0) == pytest.approx([2.0, 4.0])
    with pytest.raises(ValueError):
        C.collapse_time_hard_sphere(1.0, 1.0)
    assert C.log_law_slope_hard_sphere(math.exp(-0.5)) == pytest.approx(1.0)
    f = C.fit_log_law([1e4, 1e5, 1e6, 1e7], 2.0 * np.log([1e4, 1e5, 1e6, 1e7]) + 3.0)
    assert f.slope == pytest.approx(2.0) and f.intercept == pytest.approx(3.0) and f.slope_err < 1e-9


def hard_sphere_trajectory(v0=1.0, e=0.7, g=1.0, r=0.5, n_bounces=8, dt=1e-3, rest=1.0):
    """y(t) of a hard ball starting at the floor moving down at v0, resting after n_bounces."""
    ts, ys = [], []
    t0, v = 0.0, e * v0
    for _ in range(n_bounces - 1):
        T = 2 * v / g
        tt = np.arange(0, T, dt)
        ts.append(t0 + tt)
        y = r + v * tt - 0.5 * g * tt**2 + 1e-12
        y[0] = r - 1e-6  # the impact instant, sampled in contact
        ys.append(y)
        t0, v = t0 + T, e * v
    tt = np.arange(0, rest, dt)
    ts.append(t0 + tt)
    ys.append(np.full(tt.size, r - 1e-6))  # resting with a small overlap
    return np.concatenate(ts), np.concatenate(ys), t0


def test_bouncing_ball_on_a_synthetic_trajectory():
    t, y, t_rest = hard_sphere_trajectory()
    bb = C.bouncing_ball_collisions(t, y, radius=0.5)
    assert bb.n_collisions == 8  # the first impact at t = 0 and the landings after 7 flights
    assert bb.settled
    assert bb.t_last_takeoff == pytest.approx(t_rest - 2 * 0.7**7, abs=2e-3)
    assert bb.flight_time == pytest.approx(t_rest, abs=1e-2)


K_N_DROP = (5e4, 8e5, 1.28e7)


@pytest.fixture(scope="module")
def drops():
    out = {}
    for kn in K_N_DROP:
        mat = M.from_restitution(0.7, 0.7, kn, 0.5)
        sim = Simulation(S.ball_on_floor(v0=1.0, floor="flat", g=1.0), mat, integrator="gear3", dt=mat.tau_c / 100)
        T = 10.0  # the hard-sphere collapse takes 2 e_w v0 / (g (1 - e_w)) = 7.0
        sim.run(int(T / sim.dt))
        o = sim.observables()
        bb = C.bouncing_ball_from_counters(o.begun_floor, o.steps_floor, sim.dt, sim.time,
                                           in_contact=bool(sim.contacts()))
        sim.run(int(1.0 / sim.dt))  # settled: no new collision in one more time unit
        out[kn] = (bb, int(sim.observables().begun_floor[0]), mat)
    return out


def test_bouncing_ball_count_grows_linearly_in_log_k_n(drops):
    counts = np.array([drops[k][0].n_collisions for k in K_N_DROP])
    for k in K_N_DROP:
        bb, later, mat = drops[k]
        assert bb.settled and later == bb.n_collisions
        e_w = mat.wall().e
        # n_c ~ ln(v_c / v0) / ln e_w (section 4.2), v_c from Appendix B
        est = math.log(M.critical_impact_velocity(mat.k_n, mat.eta_n)) / math.log(e_w)
        assert abs(bb.n_collisions - est) < 3, (k, bb.n_collisions, est)
    assert np.all(np.diff(counts) > 0)
    fit = C.fit_log_law(K_N_DROP, counts)
    pred = C.log_law_slope_hard_sphere(drops[K_N_DROP[0]][2].wall().e)
    assert fit.slope > 0
    assert fit.slope == pytest.approx(pred, rel=0.15), (fit, pred)
    # the flights add up to the hard-sphere collapse time (eq. 4.3), from the first take-off e_w v0
    e_w = drops[K_N_DROP[0]][2].wall().e
    t_hs = C.collapse_time_hard_sphere(e_w * 1.0, e_w)
    flights = [drops[k][0].flight_time for k in K_N_DROP]
    assert abs(flights[-1] / t_hs - 1) < 0.01
    assert abs(flights[-1] - t_hs) < abs(flights[0] - t_hs)


def test_trajectory_and_counter_agree_on_an_engine_drop():
    mat = M.from_restitution(0.7, 0.7, 5e4, 0.5)
    sim = Simulation(S.ball_on_floor(v0=1.0), mat, integrator="gear3", dt=mat.tau_c / 100, block=20)
    ts, ys = [0.0], [sim.state()["x"][0, 1]]
    for _ in range(int(8.0 / sim.dt) // 20):
        sim.run(20)
        ts.append(sim.time)
        ys.append(sim.state()["x"][0, 1])
    bb = C.bouncing_ball_collisions(ts, ys, radius=0.5)
    o = sim.observables()
    assert bb.settled and bb.n_collisions == int(o.begun_floor[0])
    assert bb.flight_time == pytest.approx(sim.time - o.steps_floor[0] * sim.dt, abs=0.01)
    assert 6.0 < bb.t_last_takeoff < 7.5


# ------------------------------------------------------------------------- power laws
def test_loglog_slope():
    k = np.array([1e4, 1e5, 1e6, 1e7])
    rng = np.random.default_rng(2)
    f = C.loglog_slope(k, 3.0 * k**0.4 * np.exp(0.02 * rng.normal(size=4)))  # N_c ~ k_n^0.4
    assert f.slope == pytest.approx(0.4, abs=3 * f.slope_err + 1e-3) and 0 < f.slope_err < 0.05
    mat_tau = [M.from_restitution(0.7, 0.7, kk, 0.5).tau_c for kk in k]  # tau_c ~ k_n^(-1/2), eq. 4.2
    f = C.loglog_slope(k, mat_tau)
    assert f.slope == pytest.approx(-0.5, abs=1e-12)
    assert math.isnan(C.loglog_slope([1, 2], [1, 2]).slope_err)
    two = C.loglog_slope([2.0, 8.0], [3.0, 12.0])  # the line through two points: y = 1.5 x
    assert two.slope == pytest.approx(1.0, abs=1e-14) and two.intercept == pytest.approx(math.log(1.5), abs=1e-14)
    assert math.isnan(two.intercept_err)
    with pytest.raises(ValueError):
        C.loglog_slope([1, -2], [1, 2])
    with pytest.raises(ValueError, match="single value"):
        C.loglog_slope([1.0, 2.0, 3.0], [4.0, 4.0, 4.0])
    with pytest.raises(ValueError, match=">= 2 points"):
        C.loglog_slope([1.0], [2.0])


def test_loglog_slope_is_the_sweeps_power_law_fit():
    """One implementation: loglog_slope is powerlaw.power_law_fit without errors (ln C its
    prefactor's log), and both are the ordinary least-squares line on log-log to round-off."""
    from scipy.stats import linregress

    from warpgran.analysis.powerlaw import power_law_fit

    rng = np.random.default_rng(5)
    k = np.geomspace(1e3, 1e8, 9)
    y = 0.7 * k ** 0.4 * np.exp(0.1 * rng.normal(size=k.size))
    f, p = C.loglog_slope(k, y), power_law_fit(k, y)
    assert (f.slope, f.slope_err) == (p.b, p.b_err)
    assert f.intercept == pytest.approx(math.log(p.a), rel=1e-15)
    r = linregress(np.log(k), np.log(y))
    assert f.slope == pytest.approx(r.slope, rel=1e-12) and f.slope_err == pytest.approx(r.stderr, rel=1e-12)
    assert f.intercept == pytest.approx(r.intercept, rel=1e-12)
    assert f.intercept_err == pytest.approx(r.intercept_stderr, rel=1e-12)
