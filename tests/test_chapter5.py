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
