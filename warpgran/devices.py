"""Sharing one host's GPUs among the jobs of a multirun.

``run.device=cuda:auto`` makes a job take the first free GPU of the host for its whole
lifetime: each GPU is a slot guarded by an exclusive, non-blocking ``flock`` on a lock file
(``$WARPGRAN_LOCK_DIR`` or ``/tmp/warpgran-gpu-locks``). A job that finds every GPU busy waits
and retries. Locks die with their process, so a killed job never leaves a GPU marked busy.
With the joblib launcher's ``n_jobs`` equal to the number of GPUs
(``hydra.launcher.n_jobs='${warpgran_gpus:}'``), no two jobs share a GPU and no GPU idles while
jobs wait. The GPU count comes from Warp, or from ``$WARPGRAN_FAKE_GPUS`` (tests on a CPU
machine: the slots are then handed out as "cuda:N" names without touching CUDA).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import time

from .material import ParameterError


def gpu_count() -> int:
    fake = os.environ.get("WARPGRAN_FAKE_GPUS")
    if fake is not None:
        return int(fake)
    import warp as wp

    return wp.get_cuda_device_count()


def lock_dir() -> str:
    d = os.environ.get("WARPGRAN_LOCK_DIR", "/tmp/warpgran-gpu-locks")
    os.makedirs(d, exist_ok=True)
    return d


@contextlib.contextmanager
def gpu_slot(poll_s: float = 0.5, timeout_s: float | None = None):
    """Hold the first free GPU of this host; yields its device name ("cuda:N")."""
    n = gpu_count()
    if n < 1:
        raise ParameterError("run.device = 'cuda:auto' is invalid here: this machine has no CUDA device")
    d = lock_dir()
    t0 = time.monotonic()
    while True:
        for k in range(n):
            fh = open(os.path.join(d, f"gpu{k}.lock"), "a+")
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                fh.close()
                continue
            fh.seek(0)
            fh.truncate()
            fh.write(f"{os.getpid()}\n")
            fh.flush()
            try:
                yield f"cuda:{k}"
            finally:
                fcntl.flock(fh, fcntl.LOCK_UN)
                fh.close()
            return
        if timeout_s is not None and time.monotonic() - t0 > timeout_s:
            raise TimeoutError(f"no free GPU among {n} after {timeout_s} s")
        time.sleep(poll_s)


@contextlib.contextmanager
def resolve_device(spec: str):
    """"cuda:auto" -> a held GPU slot; anything else is passed through unchanged."""
    if spec == "cuda:auto":
        with gpu_slot() as dev:
            yield dev
    else:
        yield spec


def describe(device) -> str:
    """The card or processor behind a device, for the record beside every number: a CUDA
    device's name ("NVIDIA H100 80GB HBM3"), the CPU's model name from /proc/cpuinfo (else the
    machine type); a device that is not Warp's (the event-driven engine's) as it names itself."""
    import platform

    if getattr(device, "is_cuda", False):
        return device.name
    if getattr(device, "is_cpu", False):
        try:
            with open("/proc/cpuinfo") as fh:
                for line in fh:
                    if line.startswith("model name"):
                        return line.split(":", 1)[1].strip()
        except OSError:
            pass
        return platform.processor() or platform.machine()
    return str(device)
