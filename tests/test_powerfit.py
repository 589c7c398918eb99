"""Power-law fits metric ~ a * param^b (warpgran.analysis.powerlaw) and their place in a
sweep's summary (fits.csv, the dashed lines of summary.png, the printed lines)."""

import csv
import json
import math

import numpy as np
import pytest

from helpers import fake_sweep_job
from warpgran import sweep as W
from warpgran.analysis.powerlaw import power_law_fit

K_N = np.array([781.25, 3125.0, 12500.0, 5e4, 2e5, 8e5])


def test_exact_power_law_gives_the_exact_exponent():
    f = power_law_fit(K_N, 2.5 * K_N ** 0.4)
    assert f.ok and f.n == 6 and not f.weighted
    assert f.b == pytest.approx(0.4, abs=1e-12) and f.a == pytest.approx(2.5, rel=1e-10)
    assert f.b_err < 1e-12  # no scatter about the line
    assert f(1e4) == pytest.approx(2.5 * 1e4 ** 0.4)
    g = power_law_fit(K_N, 0.3 * K_N ** -0.5)  # t_c ~ k_n^-1/2 (eq. 4.2)
    assert g.b == pytest.approx(-0.5, abs=1e-12)


def test_noisy_exponent_is_recovered_within_its_error():
    """y = 2 k_n^0.4 with 5% log-normal noise and its errors: b within 2.5 standard errors of
    0.4 in each of 20 data sets, the errors themselves the scatter of b over the data sets
    (within a factor 2), and the reduced chi-square near 1; with errors 5x too small, the
    scatter sets the exponent's error (the scale factor) and b is mostly still within it."""
    rng = np.random.default_rng(7)
    bs, errs, chi2, smalls = [], [], [], []
    for _ in range(20):
        y = 2.0 * K_N ** 0.4 * np.exp(0.05 * rng.standard_normal(K_N.size))
        f = power_law_fit(K_N, y, 0.05 * y)
        assert f.ok and f.weighted and f.n == K_N.size
        assert abs(f.b - 0.4) < 2.5 * f.b_err
        bs.append(f.b)
        errs.append(f.b_err)
        chi2.append(f.chi2_red)
        small = power_law_fit(K_N, y, 0.01 * y)
        c = f.chi2_red
        assert small.chi2_red == pytest.approx(25.0 * c) and small.b == pytest.approx(f.b, abs=1e-8)
        # the errors' own exponent error (1/5 of f's) times the scale factor sqrt(max(1, chi2_red))
        assert small.b_err == pytest.approx(f.b_err / math.sqrt(max(1.0, c)) / 5.0 * math.sqrt(max(1.0, 25.0 * c)))
        smalls.append(abs(small.b - 0.4) < 3.0 * small.b_err)
    spread = float(np.std(bs, ddof=1))
    assert 0.5 < float(np.mean(errs)) / spread < 2.0
    assert 0.5 < float(np.mean(chi2)) < 1.6
    assert sum(smalls) >= 17  # the scale factor keeps most within 3 of their (too small) errors


def test_weights_follow_the_errors():
    """One point far off the line with a large error hardly moves a weighted fit; unweighted
    (an error missing) it pulls the exponent away."""
    y = 2.0 * K_N ** 0.4
    y[-1] *= 3.0
    err = 0.01 * y
    err[-1] = 100.0 * y[-1]
    w = power_law_fit(K_N, y, err)
    assert w.weighted and w.b == pytest.approx(0.4, abs=1e-3)
    u = power_law_fit(K_N, y, [*err[:-1], None])
    assert not u.weighted and u.b > 0.45


@pytest.mark.parametrize("y, reason", [
    ([1.0, 2.0, -0.5, 3.0, 4.0, 5.0], "1 non-positive value(s) of 6"),
    ([1.0, 2.0, 0.0, 3.0, 4.0, 5.0], "1 non-positive value(s) of 6"),
    ([1.0, 2.0, math.nan, 3.0, 4.0, 5.0], "not finite"),
])
def test_values_without_a_power_law_are_skipped_with_the_reason(y, reason):
    f = power_law_fit(K_N, y)
    assert not f.ok and reason in f.skipped and math.isnan(f.b)


def test_fewer_than_three_points_or_one_parameter_value_are_skipped():
    assert "2 points" in power_law_fit([1.0, 2.0], [1.0, 2.0]).skipped
    assert "parameter takes a single value" in power_law_fit([5.0, 5.0, 5.0], [1.0, 2.0, 3.0]).skipped
    assert "metric takes a single value" in power_law_fit([1.0, 2.0, 3.0], [4.0, 4.0, 4.0]).skipped
    nearly = power_law_fit([1.0, 2.0, 3.0], [700.0, 700.0, 700.0 + 1e-9])  # t_end of runs that stop a step apart
    assert nearly.ok and abs(nearly.b) < 1e-9 and nearly.b_err < 1e-9
    assert "non-positive" in power_law_fit([0.0, 1.0, 2.0], [1.0, 2.0, 3.0]).skipped
    with pytest.raises(ValueError, match="differ in length"):
        power_law_fit([1.0, 2.0, 3.0], [1.0, 2.0])


def test_two_points_give_the_line_through_them_where_admitted():
    """``min_points=2`` (chapter 4's loglog_slope): the exponent and prefactor of the line
    through both points, with nan errors (no degree of freedom); fewer than 2 is no line."""
    f = power_law_fit([2.0, 8.0], [3.0, 12.0], min_points=2)
    assert f.ok and f.n == 2 and f.b == pytest.approx(1.0, abs=1e-14) and f.a == pytest.approx(1.5, rel=1e-14)
    assert math.isnan(f.b_err) and math.isnan(f.a_err) and math.isnan(f.chi2_red)
    assert "1 points (a fit needs >= 2)" in power_law_fit([2.0], [3.0], min_points=2).skipped
    with pytest.raises(ValueError, match="min_points = 1"):
        power_law_fit([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], min_points=1)


def test_the_unweighted_fit_is_ordinary_least_squares_on_log_log():
    """Without errors the exponent, ln a and their standard errors are the ordinary least-squares
    line of ln y against ln x (scipy.stats.linregress) to round-off."""
    from scipy.stats import linregress

    rng = np.random.default_rng(11)
    y = 2.0 * K_N ** 0.4 * np.exp(0.1 * rng.standard_normal(K_N.size))
    f = power_law_fit(K_N, y)
    r = linregress(np.log(K_N), np.log(y))
    assert f.b == pytest.approx(r.slope, rel=1e-12) and f.b_err == pytest.approx(r.stderr, rel=1e-12)
    assert math.log(f.a) == pytest.approx(r.intercept, rel=1e-12)
    assert f.a_err / f.a == pytest.approx(r.intercept_stderr, rel=1e-12)


def _kn_sweep(d):
    """A fake frictional-flow k_n sweep: N_c = 3 k_n^0.4 exactly (with errors), t_c = 50 k_n^-0.3
    with noise, multi_c negative at one point, a regime label, a failed job, the event-driven
    k_n = inf row and a metric present in two jobs only."""
    rng = np.random.default_rng(3)
    for j, k in enumerate(K_N):
        t_c = 50.0 * k ** -0.3 * math.exp(0.03 * rng.standard_normal())
        m = {"E": 0.5 + 0.01 * j, "N_c": 3.0 * k ** 0.4, "N_c_err": 0.02 * 3.0 * k ** 0.4, "t_c": t_c,
             "t_c_err": 0.03 * t_c, "multi_c": 0.1 if j else -0.01, "regime": "flowing", "status": "complete"}
        if j < 2:
            m["rare"] = 1.0 + j
        fake_sweep_job(d, j, ["+experiment=frictional_flow", f"material.k_n={k:g}"], m)
    fake_sweep_job(d, 6, ["+experiment=frictional_flow", "material.k_n=3.2e6"], None, status="failed",
                   message="blew up")
    fake_sweep_job(d, 7, ["+experiment=frictional_flow", "material.k_n=inf"],
                   {"E": 0.4, "N_c": 1e6, "t_c": 0.0, "status": "complete"})


def test_a_sweeps_summary_writes_fits_and_draws_them(tmp_path, capsys):
    d = tmp_path / "kn"
    _kn_sweep(d)
    assert W.main([str(d)]) == 0
    rows = list(csv.DictReader(open(d / "fits.csv")))
    by = {r["metric"]: r for r in rows}
    assert all(r["parameter"] == "material.k_n" for r in rows)
    # the exact law, through the six finite k_n (the failed job and k_n = inf left out)
    assert float(by["N_c"]["exponent"]) == pytest.approx(0.4, abs=1e-9) and by["N_c"]["n"] == "6"
    assert float(by["N_c"]["prefactor"]) == pytest.approx(3.0, rel=1e-8)
    assert by["N_c"]["weighted"] == "True" and by["N_c"]["skipped"] == ""
    assert float(by["t_c"]["exponent"]) == pytest.approx(-0.3, abs=3 * float(by["t_c"]["exponent_err"]))
    assert 0 < float(by["t_c"]["exponent_err"]) < 0.05
    assert "non-positive" in by["multi_c"]["skipped"] and by["multi_c"]["exponent"] == ""
    assert by["regime"]["skipped"] == "not a number"
    assert "2 points" in by["rare"]["skipped"]
    summary = json.load(open(d / "summary.json"))
    assert "k_n = inf (job 7)" in summary["fits"]["left_out"]
    info = W.plot_info(str(d))
    assert info["x"] == "1 / material.k_n" and info["log_x"] is True
    assert any(p.startswith("N_c") for p in info["log_y"]) and not any(p.startswith("multi_c") for p in info["log_y"])
    out = capsys.readouterr().out
    assert "N_c ~ k_n^(0.4 +- " in out and "multi_c: skipped (the metric has 1 non-positive" in out


def test_fits_with_a_second_swept_parameter_and_a_categorical_one(tmp_path):
    d = tmp_path / "two"
    for j, k in enumerate(K_N[:4]):
        for i, integ in enumerate(("ab2", "gear3")):
            fake_sweep_job(d, 2 * j + i, [f"integrator={integ}", f"material.k_n={k:g}"],
                           {"N_c": (1.0 + i) * k ** (0.4 + 0.1 * i)})
    fits = W.power_law_fits(W.collect(str(d)), ["material.k_n", "integrator"])
    got = {f["series"]: f["exponent"] for f in fits["fits"] if f["metric"] == "N_c"}
    assert got == {"integrator=ab2": pytest.approx(0.4), "integrator=gear3": pytest.approx(0.5)}
    c = tmp_path / "cat"
    for j, name in enumerate(["ab2", "gear3", "verlet"]):
        fake_sweep_job(c, j, [f"integrator={name}"], {"E": 7.0 + j})
    W.write_summary(str(c))
    rows = list(csv.DictReader(open(c / "fits.csv")))
    assert [r["skipped"] for r in rows] == ["integrator is not a number"]
    assert "none (integrator is not a number)" in W.fits_text(json.load(open(c / "summary.json"))["fits"])
