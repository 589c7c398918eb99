"""The chapter 4 experiments run end to end at the ci scale (issue 5): single_particle,
collisional_flow, frictional_flow, bouncing_ball, hard_sphere_limit_collision.

CPU, float64 (deterministic). Measured when these tolerances were fixed:

* single_particle (t_end = 40, metrics over t >= 10): regimes at sin theta = 0.05 / 0.13 / 0.30
  with the experiment's seed 2: A / B / C. Seeds 0-3 at 0.05 all give A; at 0.30 all C (growth
  of the mean E between the first and last thirds 2.9 .. 7.2, threshold 1.5); at 0.13 seeds 2
  and 3 give B (growth 1.03, 1.08; period of v_y 4.18, 4.21; thesis Delta t ~ 4), seeds 0 and 1
  stop (A: a disk released with too little energy stops in regime B, thesis line 813).
  Seed 2 at 0.13: E = 0.067, N_w = 4.1, t_w = 0.128, <v_x> = 0.242.
* collisional_flow (t_end = 30, metrics over t >= 15), k_n = 4e5 and 1.6e6, seed 0:
  N_c = 1.570 and 1.504 (ratio 0.958), t_c ratio 2.13 (tau_c ratio 2), t_c / (N_c tau_c) =
  1.02 and 1.00. Across seeds this is NOT robust at the ci length: at t <= 30 the flow is still
  spinning up from rest (E grows from ~0.5 to ~1.4) and episodes of lasting contact come and go,
  so seeds 1, 2, 3 gave N_c ratios 0.64, 0.94, 1.34 and t_c ratios 2.9, 2.3, 0.9 (even over
  20 <= t <= 60: N_c ratio 0.73 and 1.20). The test therefore runs seeds 0, 1 and 2 and checks
  the means over the seeds, within three standard errors of their own scatter; the stiffness
  independence of single runs needs the quick or thesis scale (averages over 500-1500).
* bouncing_ball (gear3, dt = tau_c/100, t_end = 10), k_n = 5e4, 4e5, 3.2e6: n_c = 19, 23, 27,
  slope d n_c / d ln k_n = 1.92 against 1 / (2 ln(1/e_w)) = 1.99 (e_w = 0.778 on the flat floor).
  Not chaotic: no seed.
* frictional_flow (2 samples, t_end = 40, metrics over t >= 20, rows 4 apart): both samples flow
  after landing (E over the window 0.30 and 0.83, E >= 0.18 throughout; bottom layer 11 disks,
  t_w = 0.49). Far too short for a 500-time-unit steady part, so the analysis falls back to the
  whole window (flag checked); the selection's parameters are checked to reach it from both
  command lines with parts of > 10.
"""

import json
import math

import numpy as np
import pytest
import xarray as xr

from warpgran import registry
from warpgran.analysis import chapter4 as C4
from warpgran.run import simulate


def run(tmp_path, name, *over):
    cfg = registry.compose(name, ["scale=ci", "output.progress=none", *over])
    d = tmp_path / (name + "_" + "_".join(o.replace("=", "-").replace("/", "") for o in over))
    m = simulate(cfg, str(d))
    with open(d / "metrics.json") as fh:
        assert json.load(fh)["status"] == "complete"
    return m, d


def figures(d, *names):
    for n in names:
        p = d / n
        assert p.exists() and p.stat().st_size > 5_000, n


# --------------------------------------------------------------------- single particle
@pytest.mark.parametrize("sin_theta,expected", [(0.05, "A"), (0.13, "B"), (0.30, "C")])
def test_single_particle_regimes(tmp_path, sin_theta, expected):
    m, d = run(tmp_path, "single_particle", f"scenario.sin_theta={sin_theta}")
    assert m["regime"] == expected, m
    for k in ("E", "N_c", "N_w", "t_c", "t_w", "multi_c", "multi_w"):
        assert k in m and k + "_err" in m
    figures(d, "vy.png", "energy.png")
    if expected == "A":
        assert m["period_vy"] is None
    if expected == "B":
        # Fig. 4.2: Delta t ~ 4, one floor disk passed per period
        assert 3.7 < m["period_vy"] < 4.7, m["period_vy"]
        assert m["period_vy"] == pytest.approx(m["period_floor_disk"], rel=0.05)
        assert 0.03 < m["E"] < 0.15 and m["N_c"] == 0.0 and m["N_w"] > 1.0
        assert abs(m["regime_growth"] - 1.0) < 0.2
        # Thesis 4.3.1: the disk bounces many times on each bump, then rolls on it
        assert m["multi_w"] > 0 and m["t_w"] > 0.05
    if expected == "C":
        assert m["regime_growth"] > 1.5


# --------------------------------------------------------------------- collisional flow
SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def collisional(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cf")
    return {(k, s): run(tmp, "collisional_flow", f"material.k_n={k}", f"run.seed={s}")
            for k in (4e5, 1.6e6) for s in SEEDS}


def test_collisional_flow_writes_metrics_and_profiles(collisional):
    m, d = collisional[(4e5, 0)]
    figures(d, "profiles.png", "energy.png", "snapshot.png")
    assert m["profile_n_snapshots"] >= 10
    y, n, u = (np.asarray(m[k]) for k in ("profile_y", "profile_n", "profile_u"))
    assert y.size >= 3 and np.all(n >= 0) and np.all(np.isfinite(u))
    # the disks per unit length: sum of n over the layers (width 1) times L is N = 50
    assert np.sum(n) * 50.1 == pytest.approx(50.0, rel=0.02)
    # the flow is faster away from the floor (fig. 4.6 b)
    assert u[-1] > u[0]


def test_collisional_flow_hard_sphere_limit(collisional):
    """Quadrupling k_n halves tau_c: N_c stays, t_c halves (hard-sphere limit). At the ci length
    single seeds scatter widely (N_c ratios 0.64-1.34, see the module docstring), so the claim is
    about the mean over seeds, within three standard errors of their own scatter."""
    nc_ratio, tc_ratio, binary, multi = [], [], [], []
    for s in SEEDS:
        a, b = collisional[(4e5, s)][0], collisional[(1.6e6, s)][0]
        assert b["tau_c"] == pytest.approx(a["tau_c"] / 2, rel=1e-9)
        nc_ratio.append(b["N_c"] / a["N_c"])
        tc_ratio.append(a["t_c"] / b["t_c"])
        # binary collisions: t_c ~ N_c tau_c (seed 0: 1.02 and 1.00; seed 1 at 4e5: 1.24, an
        # episode of lasting contact); multi_c -> 0
        binary += [m["t_c"] / (m["N_c"] * m["tau_c"]) for m in (a, b)]
        multi.append(abs(b["multi_c"]) / b["t_c"])
    # multi_c -> 0: at the stiffer k_n, multi-contacts hold a small share of the contact time
    # (seed 0: < 0.1; seed 1: 0.19, an episode of lasting contact), on average over the seeds
    assert np.mean(multi) < 0.2, multi
    for name, r, want in (("N_c ratio", nc_ratio, 1.0), ("t_c ratio", tc_ratio, 2.0),
                          ("t_c / (N_c tau_c)", binary, 1.0)):
        r = np.asarray(r)
        se = r.std(ddof=1) / math.sqrt(len(r))
        assert abs(r.mean() - want) < 3 * se + 0.05 * want, (name, r, want)
        assert se < 0.25 * want, (name, r)  # the scatter itself stays that of the measured seeds


# --------------------------------------------------------------------- frictional flow
@pytest.fixture(scope="module")
def frictional(tmp_path_factory):
    return run(tmp_path_factory.mktemp("ff"), "frictional_flow")


def test_frictional_flow_falls_back_and_selects_parts(frictional):
    m, d = frictional
    figures(d, "energy.png", "profiles.png", "snapshot.png")
    # ci (t_end = 40) is far shorter than one 500-time-unit steady part
    assert m["steady_selected"] is False and m["fallback_whole_window"] is True and m["n_parts"] == 0
    assert m["n_samples"] == 2 and len(m["sample_E_mean"]) == 2
    assert 7 <= m["n_bottom"] <= 13, m["n_bottom"]  # one layer of disks 0.8-1.0 wide on L = 10.02
    for k in ("E", "N_c", "N_w", "t_c", "t_w", "multi_c", "multi_w"):
        assert math.isfinite(m[k]) and k + "_err" in m
    # the default start (rows 4 apart) lands moving: both samples flow after landing (t ~ 10),
    # none is a pile at rest (E < 1e-3 from t ~ 6 with rows 1.1 apart, docs/thesis.md)
    ds = xr.open_zarr(str(d / "run.zarr"), consolidated=False)
    e = ds["energy"].values[ds["time"].values >= 20.0]
    assert e.min() > 0.1 and min(m["sample_E_mean"]) > 0.2, m["sample_E_mean"]
    # the selection path on the same store, with a part length the short run can hold
    s = C4.frictional_metrics(ds, m_tau(ds, "tau_c"), m_tau(ds, "tau_w"), 20.0, width=1.0, min_duration=2.0,
                              e_range=None)
    assert s["steady_selected"] and s["n_parts"] >= 1
    for p in s["parts"]:
        assert p["t_end"] - p["t_start"] > 2.0 and p["sample"] in (0, 1) and p["n_bottom"] >= 1
    # the bottom layer of a dense flow is in lasting contact with the floor (t_w per bottom-layer disk)
    assert s["N_w"] > 0 and s["t_w"] > 0.3
    none = C4.frictional_metrics(ds, m_tau(ds, "tau_c"), m_tau(ds, "tau_w"), 20.0, e_range=(100.0, 200.0),
                                 min_duration=2.0, width=10.0)
    assert none["fallback_whole_window"] and none["N_w"] == pytest.approx(m["N_w"])


def _whole_window_parts(metrics, t_first, t_last):
    return sorted((p["sample"], p["t_start"], p["t_end"]) for p in metrics["parts"]), [
        (r, t_first, t_last) for r in range(2)]


def test_frictional_selection_from_the_command_lines(frictional, tmp_path):
    """The steady-part selection reaches frictional_metrics from both command lines: at
    re-analysis (python -m warpgran.analysis RUN_DIR --param KEY=VALUE) and at run time
    (experiment.params.KEY=VALUE, as a sweep's jobs get them), the relaxed selection of
    figure 4.10 by its values and by its name. The ci samples: E over the window 0.30 and 0.83."""
    from warpgran.analysis.__main__ import main as reanalyse
    from warpgran.config import apply_scale, make_material

    m, d = frictional
    ds = xr.open_zarr(str(d / "run.zarr"), consolidated=False)
    t = ds["time"].values
    t_first, t_last = float(t[t >= 20.0 - 1e-12][0]), float(t[-1])
    assert m["sample_E_mean"][0] < 0.5 < m["sample_E_mean"][1] < 1.2

    def cli(name, *params):
        out = tmp_path / name
        argv = [str(d), "--out", str(out)]
        for kv in params:
            argv += ["--param", kv]
        assert reanalyse(argv) == 0
        with open(out / "metrics.json") as fh:
            return json.load(fh)

    # the thesis' rule (the run's own params): no part of > 500 in a 20-long window
    thesis = cli("thesis")
    assert thesis["n_parts"] == 0 and thesis["selection"]["name"] == "thesis"
    # the relaxed selection by its values (figure 4.10's call), parts shorter than 500 allowed:
    # each sample's whole window is one part
    lit = cli("literal", "width=1e9", "e_range=[0.2,1.2]", "min_duration=10")
    got, want = _whole_window_parts(lit, t_first, t_last)
    assert got == want and lit["selection"]["width"] == 1e9 and lit["selection"]["e_range"] == [0.2, 1.2]
    assert lit["N_c"] == pytest.approx(m["N_c"], rel=1e-6)  # the same rows, pooled or part by part
    # by its name, with a narrower range given besides it: only the faster sample
    named = cli("named", "selection=flowing", "min_duration=10", "e_range=[0.5,1.2]")
    assert named["selection"]["width"] == math.inf and named["selection"]["name"] == "flowing"
    assert [(p["sample"], p["t_start"], p["t_end"]) for p in named["parts"]] == [(1, t_first, t_last)]
    # (the metrics' E averages every step, the sample's mean the output rows)
    assert named["E"] == pytest.approx(m["sample_E_mean"][1], rel=2e-3)
    # the name selects as figure 4.10's values do (width=1e9, e_range=[0.3,1.2])
    assert cli("flowing", "selection=flowing", "min_duration=10")["parts"] == cli(
        "values", "width=1e9", "e_range=[0.3,1.2]", "min_duration=10")["parts"]
    # a bad selection at re-analysis stops with exit status 2 and the key, not a traceback
    assert reanalyse([str(d), "--out", str(tmp_path / "bad"), "--param", "selection=loose"]) == 2
    assert not (tmp_path / "bad").exists()  # and leaves no output folder behind
    # a range no sample meets: back to the whole window
    assert cli("empty", "selection=flowing", "min_duration=10", "e_range=[5,6]")["fallback_whole_window"]
    # run time: experiment.params on the experiment's command line reach the analysis
    cfg = apply_scale(registry.compose("frictional_flow", [
        "scale=ci", "experiment.params.selection=flowing", "experiment.params.min_duration=10",
        "experiment.params.e_range=[0.5,1.2]"]))
    (tmp_path / "runtime").mkdir()
    rt = C4.frictional_flow(str(tmp_path / "runtime"), str(d / "run.zarr"), cfg, make_material(cfg.material))
    assert rt["parts"] == named["parts"] and rt["E"] == named["E"] and rt["selection"] == named["selection"]
    with pytest.raises(ValueError, match=r"experiment\.params\.width = -1 is invalid"):
        C4.frictional_flow(str(tmp_path / "runtime"), str(d / "run.zarr"),
                           apply_scale(registry.compose("frictional_flow", ["scale=ci", "experiment.params.width=-1"])),
                           make_material(cfg.material))


def m_tau(ds, name):
    return float(ds.attrs["material"][name])


# --------------------------------------------------------------------- bouncing ball
def test_bouncing_ball_log_law(tmp_path):
    ks = (5e4, 4e5, 3.2e6)
    ms = []
    for k in ks:
        m, d = run(tmp_path, "bouncing_ball", f"material.k_n={k}")
        assert m["settled"], m
        ms.append(m)
    figures(d, "bounce.png")
    n = [m["n_c"] for m in ms]
    assert n[0] < n[1] < n[2], n
    fit = C4.fit_log_law(ks, n)
    pred = ms[0]["log_law_slope"]
    assert pred == pytest.approx(1.0 / (2 * math.log(1 / ms[0]["e_w"])))
    assert fit.slope == pytest.approx(pred, rel=0.2), (n, fit, pred)  # measured 1.92 vs 1.99
    # v_c ~ 1/sqrt(k_n) (Appendix B); the soft ball settles near the hard ball's collapse time
    assert ms[2]["v_c"] / ms[0]["v_c"] == pytest.approx(math.sqrt(ks[0] / ks[2]), rel=0.1)
    for m in ms:
        assert m["t_collapse_eq_4_3"] == pytest.approx(2 * m["v0"] / (1 - m["e_w"]))
        assert abs(m["t_settle"] - m["t_collapse_hard_sphere"]) < 0.5, m
        assert abs(m["n_c"] - m["n_c_estimate"]) <= 5


# --------------------------------------------------------------------- IHS oracle
def test_hard_sphere_limit_collision(tmp_path):
    m, d = run(tmp_path, "hard_sphere_limit_collision")
    figures(d, "ihs_angle_scan.png", "ihs_convergence.png")
    assert m["k_n_list"] == [5e4, 5e5, 5e6]
    e_stick, e_slide, e_bare = (np.asarray(m[k]) for k in ("err_no_sliding", "err_sliding_eff", "err_sliding"))
    assert np.all(np.diff(e_stick) < 0) and np.all(np.diff(e_slide) < 0)
    assert -0.6 < m["slope_no_sliding"] < -0.4  # ~ tau_c ~ k_n^(-1/2)
    assert e_stick[-1] < 3e-4 and e_slide[-1] < 6e-4
    assert 1e-3 < e_bare[-1] < 1.2e-2  # against the bare mu the limit keeps an offset
    assert m["mu_eff_factor"] == pytest.approx(1.0214, abs=1e-4)
    assert m["e_n_rel_error"] == pytest.approx(0.0, abs=1e-3)
