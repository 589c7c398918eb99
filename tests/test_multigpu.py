"""Issue 10's device assignment, on the CPU with a fake GPU count: jobs of a multirun get
distinct GPUs, at most one job per GPU at a time, and no GPU idles while jobs wait."""

import multiprocessing as mp
import os
import time

import pytest


def _job(args):
    lock_dir, n_gpus, hold = args
    os.environ["WARPGRAN_FAKE_GPUS"] = str(n_gpus)
    os.environ["WARPGRAN_LOCK_DIR"] = lock_dir
    from warpgran.devices import gpu_slot

    with gpu_slot(poll_s=0.01) as dev:
        t0 = time.monotonic()
        time.sleep(hold)
        t1 = time.monotonic()
    return dev, t0, t1


def _ready(barrier):
    """Pool initializer: import what a job needs, then wait for every worker, so that the
    workers' staggered start-up (spawn + imports, seconds on a loaded 2-core machine) is not
    counted as a GPU idling while a job waits."""
    import warpgran.devices  # noqa: F401

    barrier.wait()


@pytest.mark.parametrize("n_gpus,n_jobs,workers", [(3, 9, 3), (2, 6, 4)])
def test_multigpu_device_assignment(tmp_path, n_gpus, n_jobs, workers):
    hold = 0.4
    ctx = mp.get_context("spawn")
    t_start = time.monotonic()
    with ctx.Pool(workers, initializer=_ready, initargs=(ctx.Barrier(workers),)) as pool:
        res = pool.map(_job, [(str(tmp_path), n_gpus, hold)] * n_jobs, chunksize=1)
    wall = time.monotonic() - t_start
    assert {d for d, _, _ in res} == {f"cuda:{k}" for k in range(n_gpus)}  # every GPU used
    for k in range(n_gpus):  # never two jobs on one GPU at once
        spans = sorted((t0, t1) for d, t0, t1 in res if d == f"cuda:{k}")
        assert all(b0 >= a1 - 1e-3 for (_, a1), (b0, _) in zip(spans, spans[1:]))
    # with more workers than GPUs, jobs wait; with n_gpus busy all the time the sweep takes
    # about ceil(n_jobs / n_gpus) job lengths: no GPU idles while a job waits
    busy = sum(t1 - t0 for _, t0, t1 in res)
    first = min(t0 for _, t0, _ in res)
    last = max(t1 for _, _, t1 in res)
    assert busy / (n_gpus * (last - first)) > 0.8
    assert wall < (n_jobs / n_gpus) * hold + 10.0


def test_multigpu_slot_released_when_a_job_dies(tmp_path, monkeypatch):
    """A killed job's lock goes with its process: the GPU is free again at once."""
    ctx = mp.get_context("spawn")
    p = ctx.Process(target=_job, args=((str(tmp_path), 1, 30.0),))
    p.start()
    lock = tmp_path / "gpu0.lock"
    for _ in range(200):
        if lock.exists() and lock.read_text().strip():
            break
        time.sleep(0.05)
    p.kill()
    p.join()
    monkeypatch.setenv("WARPGRAN_FAKE_GPUS", "1")
    monkeypatch.setenv("WARPGRAN_LOCK_DIR", str(tmp_path))
    from warpgran.devices import gpu_slot

    with gpu_slot(timeout_s=5.0) as dev:
        assert dev == "cuda:0"


def test_multigpu_no_gpu_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("WARPGRAN_FAKE_GPUS", "0")
    from warpgran.devices import gpu_slot
    from warpgran.material import ParameterError

    with pytest.raises(ParameterError, match="no CUDA device"):
        with gpu_slot():
            pass
