"""``--analysis onset_statistics`` (warpgran.analysis.onset; docs/results.md, the onset's wait and
growth) on a synthetic store: a k = 1 density wave that stays at A = 0.1 until t = 800, then grows
to A = 0.6 by t = 1100."""

import numpy as np
import zarr

from warpgran.analysis import onset as mod
from warpgran.analysis.__main__ import main


def test_wait_and_onset_of_a_synthetic_wave(tmp_path, capsys):
    t = np.arange(0.0, 2001.0)
    amp = np.where(t < 800, 0.1, np.minimum(0.6, 0.1 + (t - 800) * 0.5 / 300))
    L, c = 100.0, 0.13  # the wave travels at c: 2.6 laps of the box
    x = np.arange(100) + 0.5
    rho = 10.0 * (1.0 + 2.0 * amp[:, None] * np.cos(2 * np.pi * (x[None, :] - c * t[:, None]) / L))  # A = amp
    g = zarr.open_group(str(tmp_path / "run.zarr"), mode="w")
    g.create_array("density", data=rho[:, None, :])
    g.create_array("time", data=t)
    g.create_array("xbin", data=x)
    g.attrs["seed"] = 7
    g.attrs["L"] = L
    (row,) = list(mod.rows_of(str(tmp_path / "run.zarr")))
    assert row["run"].endswith("seed 7") and row["k"] == 1
    assert abs(row["early"] - 0.1) < 1e-9
    # A crosses 0.15 at t = 830 and 0.3 at t = 920 (the 25-row running mean lags by < 1 row)
    assert abs(row["wait"] - 830) <= 2 and abs(row["onset"] - 920) <= 2
    assert abs(row["c_grow"] - c) < 1e-6 and abs(row["c_late"] - c) < 1e-6  # the k = 1 mode's speed
    assert row["late"] > 0.5  # a lasting cluster
    assert main([str(tmp_path), "--analysis", "onset_statistics", "--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "seed 7" in out and (tmp_path / "a" / "onset.png").stat().st_size > 1000


def _growing_batch(path, sigma, sliding, reps=8, seed=0):
    """A batch of ``reps`` replicas whose k = 1 density wave grows as A = 0.01 exp(sigma t) (capped
    at 0.45) with a random phase each, travelling at 2.7; the config names the sliding rule."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 801.0)
    L = 100.2
    x = (np.arange(10) + 0.5) * L / 10
    amp = np.minimum(0.45, 0.01 * np.exp(sigma * t))
    phase = rng.uniform(0, 2 * np.pi, reps)
    rho = 10.0 * (1.0 + 2.0 * amp[:, None, None]
                  * np.cos(2 * np.pi * (x[None, None, :] - 2.7 * t[:, None, None]) / L + phase[None, :, None]))
    g = zarr.open_group(str(path / "run.zarr"), mode="w")
    g.create_array("density", data=rho)
    g.create_array("time", data=t)
    g.create_array("xbin", data=x)
    g.create_array("energy", data=np.full((t.size, reps), 9.0))
    g.attrs.update(L=L, dt=1e-4, config={"integrator": {"sliding": sliding}, "run": {"device": "cpu", "seed": 0},
                                          "scenario": {"alpha": 3.5}})
    return str(path)


def test_growth_comparison_recovers_each_runs_growth_rate(tmp_path, capsys):
    """Two synthetic batches growing at sigma = 0.004 and 0.006: the study recovers both rates
    (within 2%), their ratio 1.5, labels the second run by the key it differs in, and counts
    the replicas past A = 0.15 and 0.3."""
    ref = _growing_batch(tmp_path / "ref", 0.004, "literal")
    alt = _growing_batch(tmp_path / "alt", 0.006, "cundall", seed=1)
    assert mod.choice_labels([{"integrator": {"sliding": "literal"}, "run": {"device": "cpu"}},
                              {"integrator": {"sliding": "cundall"}, "run": {"device": "cuda"}}]) == [
        "reference", "integrator.sliding=cundall"]
    # a key the reference's (older) config lacks is no difference; its values are compared
    # between the runs that have it
    assert mod.choice_labels([{"scenario": {"alpha": 3.5}},
                              {"scenario": {"alpha": 3.0, "omega0": 0.0}},
                              {"scenario": {"alpha": 3.5, "omega0": 0.5}}]) == [
        "reference", "scenario.alpha=3.0", "scenario.omega0=0.5"]
    out_dir = tmp_path / "cmp"
    assert main([ref, alt, "--analysis", "growth_comparison", "--out", str(out_dir)]) == 0
    text = capsys.readouterr().out
    assert "integrator.sliding=cundall" in text
    import json

    rows = json.load(open(out_dir / "metrics.json"))["runs"]
    assert [r["choice"] for r in rows] == ["reference", "integrator.sliding=cundall"]
    assert abs(rows[0]["sigma"] - 0.004) < 0.02 * 0.004 and abs(rows[1]["sigma"] - 0.006) < 0.02 * 0.006
    assert abs(rows[1]["sigma_ratio"] - 1.5) < 0.05
    # A = 0.01 exp(0.004 t) passes 0.15 at t = 677 and 0.3 at 850 (after the end); the faster
    # batch passes both (t = 451, 567)
    assert rows[0]["waited"] == 8 and rows[0]["clustered"] == 0 and abs(rows[0]["wait_median"] - 677) < 15
    assert rows[1]["waited"] == 8 and rows[1]["clustered"] == 8 and abs(rows[1]["wait_median"] - 451) < 15
    assert (out_dir / "growth.png").stat().st_size > 1000
