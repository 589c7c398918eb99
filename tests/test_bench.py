"""The benchmark command runs and writes issue 4's records (a smoke test at tiny sizes: its
numbers are meaningless here; the measured ones are in docs/performance.md)."""

import json

from warpgran import bench

KEYS = {"scene", "device", "precision", "n_flowing", "steps_per_s", "particle_steps_per_s", "peak_mem_mb"}


def test_bench_writes_records_for_each_scene_and_path(tmp_path, capsys):
    out = tmp_path / "b.json"
    assert bench.main(["--scene", "long_slope", "collisional", "--n", "60", "--steps", "60", "--warmup", "20",
                       "--path", "graph", "fused", "--block", "20", "--json", str(out)]) in (0, None)
    rows = json.loads(out.read_text())
    assert [(r["scene"], r["path"]) for r in rows] == [
        ("long_slope", "graph"), ("long_slope", "fused:loop"), ("collisional", "graph"), ("collisional", "fused:loop")]
    for r in rows:
        assert KEYS <= set(r) and r["steps_per_s"] > 0 and r["device"].startswith("cpu")
    assert rows[0]["n_flowing"] == 60 and rows[2]["n_flowing"] == 50  # --n sizes the long slope only
    assert abs(rows[0]["particle_steps_per_s"] / rows[0]["steps_per_s"] - 60) < 1e-9
    assert capsys.readouterr().out.count("particle-steps/s") == 4


def test_bench_batch_scene(tmp_path):
    out = tmp_path / "p.json"
    bench.main(["--scene", "phase_batch", "--n", "3", "--steps", "40", "--warmup", "10", "--json", str(out)])
    (r,) = json.loads(out.read_text())
    assert r["n_replicas"] == 3 and r["n_flowing"] == 60 and r["path"] == "fused:loop"


def test_bench_replicas_of_a_scene(tmp_path):
    """--replicas R: R copies of the scene (seeds 0 ... R - 1) in one batch; steps/s is each
    replica's rate, particle-steps/s counts all of them."""
    out = tmp_path / "r.json"
    bench.main(["--scene", "long_slope", "--n", "40", "--replicas", "3", "--steps", "40", "--warmup", "10",
                "--json", str(out)])
    (r,) = json.loads(out.read_text())
    assert r["n_replicas"] == 3 and r["n_flowing"] == 120 and r["grid_cluster"] == 0
    assert abs(r["particle_steps_per_s"] - 120 * r["steps_per_s"]) < 1e-6 * r["particle_steps_per_s"]


def test_bench_settles_and_compares_skins(tmp_path):
    """--settle runs simulated time before the warm-up; several --skin values run side by side."""
    out = tmp_path / "s.json"
    bench.main(["--scene", "collisional", "--steps", "40", "--warmup", "10", "--block", "10", "--settle", "0.01",
                "--skin", "0.3", "0.6", "--json", str(out)])
    rows = json.loads(out.read_text())
    assert [r["skin"] for r in rows] == [0.3, 0.6] and all(r["settle_t"] == 0.01 for r in rows)


def test_bench_refuses_bad_sizes(capsys):
    import pytest

    for args, msg in ((["--n", "-5"], "--n = -5 is invalid: allowed range is --n >= 1"),
                      (["--steps", "0"], "allowed --steps >= 1"),
                      (["--skin", "0"], "--skin = 0.0 is invalid: allowed range is --skin > 0"),
                      (["--settle", "-1"], "--settle = -1.0 is invalid: allowed range is --settle >= 0"),
                      (["--replicas", "0"], "--replicas = 0 is invalid: allowed range is --replicas >= 1")):
        with pytest.raises(SystemExit) as exc:
            bench.main(["--scene", "long_slope", *args])
        assert exc.value.code == 2 and msg in capsys.readouterr().err
