"""Chapter 5 at ci scale: the micropolar_profile experiment runs end to end (profiles from
snapshots, the fit, figure 5.2). The physics checks of the model and the fit are in
tests/test_micropolar.py and tests/test_profiles.py; the thesis-scale comparison needs the GPU."""

import json

import numpy as np

from warpgran import registry
from warpgran.run import simulate


def test_micropolar_profile_ci(tmp_path):
    d = tmp_path / "mp"
    m = simulate(registry.compose("micropolar_profile", ["scale=ci", "output.progress=none"]), str(d))
    for k in ("h", "T_bar", "alpha_0", "beta_0", "mu_s_over_rho0", "domega0"):
        assert k in m and k + "_err" in m
    # a dilute flow of 50 disks at t = 30..60 already has an exponential-looking density tail
    assert 0.5 < m["h"] < 10 and np.isfinite(m["h_err"])
    assert m["T_bar"] > 0
    assert (d / "figure_5_2.png").stat().st_size > 5000
    fit = json.load(open(d / "micropolar_fit.json"))
    assert "degeneracy" in fit


def test_an_existing_run_is_reanalysed_without_rerunning(tmp_path):
    """Issue 7's "runs or reuses": ``python -m warpgran.analysis RUN_DIR --analysis
    micropolar_profile`` fits the profiles of a run made by another experiment (here the ci
    long slope of micropolar_profile itself, re-analysed over a shorter window)."""
    import subprocess
    import sys

    d = tmp_path / "mp"
    m = simulate(registry.compose("micropolar_profile", ["scale=ci", "output.progress=none"]), str(d))
    same = subprocess.run([sys.executable, "-m", "warpgran.analysis", str(d)], capture_output=True, text=True)
    assert same.returncode == 0, same.stderr[-2000:]
    again = json.load(open(d / "analysis_micropolar_profile" / "metrics.json"))
    assert again["h"] == m["h"] and again["domega0"] == m["domega0"]  # the same store, the same fit
    out = tmp_path / "window"
    r = subprocess.run([sys.executable, "-m", "warpgran.analysis", str(d), "--analysis", "micropolar_profile",
                        "--param", "t_min=45", "--param", "t_max=60.1", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    w = json.load(open(out / "metrics.json"))
    assert w["profile_window"] == [45.0, 60.1] and (out / "figure_5_2.png").stat().st_size > 5000
    bad = subprocess.run([sys.executable, "-m", "warpgran.analysis", str(d), "--analysis", "nope"],
                         capture_output=True, text=True)
    assert bad.returncode != 0 and "--analysis = 'nope' is invalid" in bad.stderr
