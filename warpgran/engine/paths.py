"""How a Simulation launches its steps: one class per launch path, chosen by :func:`choose_path`.

Every path advances the same state by the same arithmetic (the same ``wp.func``s of
:mod:`warpgran.kernels`) and gives the same trajectory to the last bit, given the same Verlet
list; they differ in how many steps one launch covers and how the work maps onto threads:

============  ==================================================================================
GraphPath     per-disk kernels, one thread per disk, ~4-8 launches per step
              (:mod:`warpgran.kernels.per_disk`), captured as a graph per block of steps: any size
FusedLoopPath one launch per block of steps, one thread block per replica whose lanes loop over
              its disks, two block barriers per step (:mod:`warpgran.kernels.fused_loop`); on
              the CPU one lane runs a whole replica with native loops (:mod:`warpgran.native`)
LanePath      one thread per disk, its state in registers for the whole block of steps, one
              barrier per step; whole replicas packed into thread blocks
              (:mod:`warpgran.kernels.lanes`); CUDA (on the CPU one step per launch, for tests)
GridPath      the lane kernel with one barrier over every thread block of the launch, so one
              large system spans several SMs; CUDA, at most one block per SM; on sm_90+ one
              thread-block cluster per replica for a batch of large replicas
============  ==================================================================================

The Simulation owns the model, state, contact and list arrays; a path owns only what it needs
on top (per-replica rebuild requests, the thread-block layout, the publish buffers) and its
kernels, and implements :meth:`LaunchPath.launch_steps`. The choice is recorded in the store's
``physics`` record as ``path`` ("graph" or "fused") and, for the fused paths, ``fused_kernel``
("loop", "lane" or "grid"). Measured speeds behind the policy: ``docs/performance.md``.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .. import kernels as K
from ..material import ParameterError
from . import launch as L


class PathPolicy:
    """The constants :func:`choose_path` decides with, as class attributes of the Simulation
    (which inherits them), so that tests and benchmarks can override them on the class."""

    #: largest replica (disks) the automatic choice runs on the fused per-system kernel. On the
    #: CPU: no limit, since replicas above native.CELL_MIN disks rebuild their list through a
    #: cell list (O(N)): fused/graph = 2.0x at 1000 ... 16000 disks and 1.7x at 64000 on the
    #: long slope, 1.9-2.0x and 1.5x in a hot gas rebuilding every ~150 steps, 1.6x for a
    #: 250000-disk dense pack (Gear3, one core; with the all-pairs rebuild it was 1.09x and 0.41x
    #: at 16000: docs/performance.md#path-crossover). On a GPU one thread block of up
    #: to FUSED_MAX_B lanes runs a replica: fused/graph = 3.7x at 128 disks, 3.3x at 256, 1.7x at
    #: 512, 0.69x at 1000 on an NVIDIA H100 (one block per system; the all-pairs rebuild and a
    #: single block per GPU leave it latency-bound: docs/performance.md#path-crossover).
    FUSED_MAX_N = {"cpu": 2**62, "cuda": 512}
    #: On the CPU the fused kernel's integrator pass and list search run as native loops clang
    #: vectorises (warpgran.native; 1.1-1.3x on the long slope, the same bits:
    #: docs/performance.md#cpu-native-loops); False: the kernel-language loops (the reference
    #: the tests compare with).
    FUSED_NATIVE = True
    FUSED_MAX_B = 256

    PATHS = ("auto", "graph", "fused")

    FUSED_KERNELS = ("auto", "lane", "loop", "grid")
    #: the lane kernel's largest thread block (CUDA's limit)
    LANE_MAX_BLOCK = 1024
    #: the grid kernel's default threads per block (NVIDIA H100, long slope N = 1000, Gear3:
    #: 1.36 / 1.38 / 1.40 / 1.34e5 steps/s at 32 / 64 / 128 / 256:
    #: docs/performance.md#grid-barrier); larger where the system needs more than
    #: one block of it per SM
    GRID_BLOCK = 128
    #: on CUDA, the automatic choice runs a system too large for the loop kernel (FUSED_MAX_N)
    #: on the grid kernel up to this many disks in all, else on the graph path
    GRID_MAX_N = 16384
    #: the grid barrier's implementation: "acqrel" (PTX release/acquire operations: 1.02 us a
    #: barrier on an H100, long slope 1.70e5 steps/s), "fence" (__threadfence, the
    #: cooperative-groups pattern: 1.34 us, 1.60e5) or "hint" ("acqrel" whose counter also
    #: carries the lanes' rebuild requests, so that a step without one skips reading the rebuild
    #: flag: no faster than acqrel, 1.86e5 both on the probe's long slope); each equals the loop
    #: kernel bit for bit on the H100 (docs/performance.md#grid-barrier)
    GRID_BARRIER = "acqrel"
    #: True: a grid launch of at most kernels.GRID_CLUSTER_MAX blocks on sm_90+ runs as one
    #: thread-block cluster synchronised by the cluster's hardware barrier (kernels.cluster_sync)
    #: instead of GRID_BARRIER. On an H100 80GB HBM3: the barrier alone 0.41 us against acqrel's
    #: 0.90 us; long slope 1.74e5 steps/s against 1.63e5 (alternated A/B); bit for bit = loop
    #: (docs/performance.md#grid-barrier). Launches of more blocks (N > 1024 at
    #: GRID_BLOCK) keep GRID_BARRIER
    GRID_CLUSTER = True
    #: True (with GRID_CLUSTER, sm_90+): a batch too large for one cluster whose replicas each
    #: fit GRID_CLUSTER_MAX blocks runs one thread-block cluster per replica (GridPath), each
    #: replica behind its own hardware barrier; False: one barrier over the whole launch
    GRID_CLUSTER_PER_REPLICA = True


def _sm_count(device) -> int:
    """Streaming multiprocessors of a CUDA device (0 on the CPU)."""
    return int(getattr(device, "sm_count", 0) or 0) if device.is_cuda else 0


def _cluster_capable(sim) -> bool:
    """The grid kernel may use the hardware cluster barrier: sm_90+ (the arch Warp compiles for
    too: a PTX target below sm_90 has no clusters) and GRID_CLUSTER on."""
    dev = sim.device
    return bool(sim.GRID_CLUSTER and dev.is_cuda and min(dev.arch, dev.get_cuda_compile_arch() or 0) >= 90)


def choose_path(sim, path: str = "auto", fused: str = "auto", fused_block: int | None = None) -> LaunchPath:
    """The launch path of ``sim`` (``run.path``, ``run.fused``, ``run.fused_block``), built.

    ``path="auto"``: the fused path if every replica has at most ``FUSED_MAX_N`` disks on this
    device (any on the CPU, 512 on CUDA) and the replicas' disks are contiguous; else, on CUDA,
    the grid kernel if the whole system has at most ``GRID_MAX_N`` disks and every block of it
    an SM of its own, or if each replica fits a thread-block cluster of its own (sm_90+); else
    the graph path. ``path="fused"`` with ``fused="auto"``: the loop
    kernel, or on CUDA the grid kernel for a replica above ``FUSED_MAX_N`` (e.g. a resumed run).
    ``fused`` names the fused kernel ("loop", "lane", "grid"); ``fused_block`` its threads per
    block (lane and grid kernels). Bad values stop with a :class:`ParameterError` naming them.
    """
    if path not in sim.PATHS:
        raise ParameterError(f"path = {path!r} is invalid: allowed values are {sim.PATHS}")
    if fused not in sim.FUSED_KERNELS:
        raise ParameterError(f"fused = {fused!r} is invalid: allowed values are {sim.FUSED_KERNELS}")
    contiguous = bool(np.all(np.diff(sim.scene.replica) >= 0))
    n_max = int(sim.scene.counts().max())
    kind = "cuda" if sim.device.is_cuda else "cpu"
    # the grid kernel fits when every block (at most LANE_MAX_BLOCK lanes) has an SM of its own,
    # or when each replica fits a thread-block cluster of its own (GridPath)
    per_replica = (sim.scene.n_replicas > 1 and sim.GRID_CLUSTER_PER_REPLICA and _cluster_capable(sim)
                   and n_max <= K.GRID_CLUSTER_MAX * sim.LANE_MAX_BLOCK)
    grid_fits = (kind == "cuda" and contiguous
                 and (per_replica or sim.n <= min(sim.GRID_MAX_N, sim.LANE_MAX_BLOCK * _sm_count(sim.device))))
    if path == "auto":
        path = "fused" if contiguous and n_max <= sim.FUSED_MAX_N[kind] else "graph"
        if path == "graph" and fused == "auto" and grid_fits:
            path, fused = "fused", "grid"
    if path == "fused" and fused == "auto" and n_max > sim.FUSED_MAX_N[kind] and grid_fits:
        # (run.path=fused with a large system on CUDA, e.g. a resumed run: the grid kernel,
        # not one thread block looping over a thousand disks)
        fused = "grid"
    if path == "graph":
        return GraphPath(sim)
    if not contiguous:
        raise ParameterError("path = 'fused' is invalid for this scene: its replicas' disks are not contiguous")
    if fused == "auto":
        # on an H100, lane = loop within 1-7% (the loop kernel ahead) for replicas of 20 and 50
        # disks (docs/performance.md#path-crossover), so the simpler one runs
        fused = "loop"
    return {"loop": FusedLoopPath, "lane": LanePath, "grid": GridPath}[fused](sim, fused_block)


class LaunchPath:
    """One way of launching blocks of steps; the Simulation calls only what is defined here."""

    path = "graph"  #: the ``physics`` record's ``path``
    fused_kernel: str | None = None  #: its ``fused_kernel`` (fused paths only)
    grid_barrier: str | None = None  #: the grid kernel's barrier ("acqrel", "fence", "hint", "cluster")
    #: the path keeps its own rebuild requests, so the per-disk flag may be stale between blocks
    own_rebuild_requests = False

    def __init__(self, sim):
        self.sim = sim

    def launch_steps(self, count: int) -> None:
        """Enqueue ``count`` steps (the Simulation captures whole blocks of them as a graph)."""
        raise NotImplementedError

    def record(self) -> dict:
        """The ``physics`` record's entries for this path."""
        out = {"path": self.path}
        if self.fused_kernel is not None:
            out["fused_kernel"] = self.fused_kernel
        return out

    def arrays(self) -> dict[str, wp.array]:
        """The path's own device arrays that a checkpoint keeps."""
        return {}

    def set_active(self, active: np.ndarray) -> None:
        """Freeze (False) or run (True) each replica from the next block on."""
        if active.all():
            return
        raise ParameterError("set_active: freezing replicas needs path = 'fused' (small systems)")

    def after_restore(self, data: dict) -> None:
        """Called by Simulation.restore once the checkpoint's arrays are loaded."""


class GraphPath(LaunchPath):
    """Per-disk kernels, one thread per disk: each step is a recipe of launches (AB2: forces,
    update; Gear3 and Verlet: the corrector of one step and the predictor of the next, or the
    two half kicks, in one kernel), with the list rebuild a conditional node on the device-side
    flag. Any system size; on a GPU it needs ~4-8 launches a step, replayed from a graph."""

    def launch_steps(self, count: int) -> None:
        """The state after the last step is fully corrected."""
        sim = self.sim
        for s in range(count):
            first, last = s == 0, s == count - 1
            if sim.integrator == "ab2":
                L.update_lists(sim)
                L.forces(sim, 1)
                L.ab2_update(sim)
            elif sim.integrator == "gear3":
                if first:
                    L.gear_predict(sim)
                L.update_lists(sim)
                L.forces(sim, 1)
                if last:
                    L.gear_correct(sim)
                else:
                    L.gear_correct_predict(sim)
            else:
                if first:
                    L.verlet_kick_drift(sim)
                L.update_lists(sim)
                L.forces(sim, 1)
                if last:
                    L.verlet_kick(sim)
                else:
                    L.verlet_kick_kick_drift(sim)


class FusedPath(LaunchPath):
    """What every fused path shares: one launch covers a block of steps of whole replicas, each
    of which keeps its own list-rebuild requests (two slots by the parity of the step they are
    due at) and can be frozen while the others run."""

    path = "fused"
    own_rebuild_requests = True

    def __init__(self, sim):
        super().__init__(sim)
        counts = sim.scene.counts()
        self.n_max = int(counts.max())
        starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        self.rep_start = sim._arr(starts, wp.int32)
        self.rep_active = wp.ones(sim.scene.n_replicas, dtype=wp.int32, device=sim.device)
        # a rebuild request per replica, in two slots by the parity of the step it is due at
        self.rep_flag = wp.full(2 * sim.scene.n_replicas, -1, dtype=wp.int64, device=sim.device)

    def arrays(self) -> dict[str, wp.array]:
        return {"rep_flag": self.rep_flag, "rep_active": self.rep_active}

    def set_active(self, active: np.ndarray) -> None:
        self.rep_active.assign(wp.array(active.astype(np.int32), dtype=wp.int32, device="cpu"))

    def after_restore(self, data: dict) -> None:
        if "rep_flag" not in data:
            # a graph-path checkpoint has no per-replica rebuild requests: none is pending (a
            # stale step number left here from this simulation's own run could come due later,
            # and with the grid kernel's "hint" barrier only some blocks would act on it)
            self.rep_flag.fill_(-1)

    def _fused_inputs(self) -> tuple:
        """(lead, b, beta3): the u_t time-centring of the integrator and Gear's extra arrays
        (the a and alpha arrays in their place for the other integrators: never read)."""
        sim = self.sim
        R = sim.k.real
        lead = R(1.0 if sim.integrator == "verlet" else 0.5)
        b = sim.b if sim.integrator == "gear3" else sim.a
        b3 = sim.beta3 if sim.integrator == "gear3" else sim.alpha
        return lead, b, b3


class FusedLoopPath(FusedPath):
    """The loop-fused kernel: one thread block of ``fused_lanes`` lanes per replica."""

    fused_kernel = "loop"

    def __init__(self, sim, fused_block: int | None = None):
        super().__init__(sim)
        self.fused_lanes = int(min(sim.FUSED_MAX_B, 32 * math.ceil(self.n_max / 32))) if sim.device.is_cuda else 1
        # native loops on the CPU (vectorised; the same bits: tests/test_fused.py)
        self.kf = K.get_fused(sim.precision, sim.tangential, sim.scene.floor.kind, sim.sliding, sim.integrator,
                              native=sim.device.is_cpu and sim.FUSED_NATIVE)
        # the native rebuild's cell list (CPU; replicas run one after another, so one replica's
        # worth: native.rebuild_block)
        n_scr = 5 * self.n_max + 8 if sim.device.is_cpu else 1
        self.fused_scratch = wp.zeros(n_scr, dtype=wp.int32, device=sim.device)

    def launch_steps(self, count: int) -> None:
        """``count`` steps as one launch of the fused kernel (+ the step counter)."""
        sim = self.sim
        R, B = sim.k.real, self.fused_lanes
        lead, b, b3 = self._fused_inputs()
        wp.launch(
            self.kf.steps, dim=(sim.scene.n_replicas, B), block_dim=B, device=sim.device,
            inputs=[
                count, B, self.rep_start, self.rep_active, self.rep_flag, sim.rebuild_flag, sim._n_builds,
                R(sim.skin), sim.radius, sim.mass, sim.inertia, sim.inv_mass, sim.inv_inertia, sim.replica,
                sim.rep_g, sim.rep_kn, sim.rep_etan, sim.rep_kt, sim.rep_etat, sim.rep_mu, R(sim.L),
                R(sim.Ly), sim.floor_n, R(sim.floor_spacing), R(sim.floor_radius), R(sim.floor_mass),
                R(sim.dt), lead, sim.K, sim.x, sim.v, sim.w, sim.a, sim.alpha, b, b3, sim.step_counter,
                sim.nbr, sim.nbr_count, sim.max_nbr, sim.x_ref, sim.c_partner, sim.c_ut, sim.c_count,
                sim.f, sim.tau, sim.obs_pp_steps, sim.obs_fl_steps, sim.obs_multi_steps, sim.obs_pp_begun,
                sim.obs_fl_begun, sim.obs_energy, sim.errors, self.fused_scratch,
            ],
        )
        # the same block_dim as the steps kernel: one compiled variant of the module
        wp.launch(self.kf.finish, 1, inputs=[count, sim.step_counter, sim.rebuild_flag], block_dim=B,
                  device=sim.device)


class LanePath(FusedPath):
    """The lane kernel: one thread per disk, whole replicas packed into blocks of
    ``fused_block`` threads (a multiple of 32, at least the largest replica)."""

    fused_kernel = "lane"

    def __init__(self, sim, fused_block: int | None = None):
        super().__init__(sim)
        self._layout(fused_block)
        # the grid barrier's arrival counter (0 between launches: lane_finish resets it)
        self.grid_bar = wp.zeros(1, dtype=wp.int64, device=sim.device)
        n = sim.n
        self.pub_x = wp.zeros(2 * n, dtype=sim.k.vec2, device=sim.device)
        self.pub_v = wp.zeros(2 * n, dtype=sim.k.vec2, device=sim.device)
        self.pub_w = wp.zeros(2 * n, dtype=sim.k.real, device=sim.device)
        barrier, cluster = self._barrier()
        self.kl = K.get_fused_lanes(sim.precision, sim.tangential, sim.scene.floor.kind, sim.sliding, sim.integrator,
                                    self.fused_block, grid=self.fused_kernel == "grid", barrier=barrier,
                                    cluster=cluster)

    def _layout(self, fused_block: int | None) -> None:
        """Pack whole consecutive replicas into thread blocks of at most ``fused_block`` disks
        (greedy): ``blk_start`` lists each block's first disk."""
        sim = self.sim
        if fused_block is None:
            fused_block = 32 * math.ceil(self.n_max / 32)
        if not (fused_block % 32 == 0 and self.n_max <= fused_block <= sim.LANE_MAX_BLOCK):
            raise ParameterError(
                f"fused_block = {fused_block} is invalid: allowed a multiple of 32 from the largest "
                f"replica ({self.n_max} disks) to {sim.LANE_MAX_BLOCK}"
            )
        block = int(fused_block)
        starts = [0]
        filled = 0
        for c in sim.scene.counts().tolist():
            if filled + c > block:
                starts.append(starts[-1] + filled)
                filled = 0
            filled += c
        starts.append(starts[-1] + filled)
        self.blk_start = sim._arr(np.asarray(starts, dtype=np.int32), wp.int32)
        self.n_blocks = len(starts) - 1
        self.fused_block = block

    def _barrier(self) -> tuple[str, int]:
        """(the grid barrier's kind, the blocks of a one-cluster launch) the kernel is built with."""
        barrier = self.sim.GRID_BARRIER
        if barrier not in ("fence", "acqrel", "hint"):
            raise ParameterError(f"GRID_BARRIER = {barrier!r} is invalid: allowed 'acqrel', 'fence', 'hint' "
                                 "(the cluster barrier is GRID_CLUSTER = True)")
        return barrier, 1

    def launch_steps(self, count: int) -> None:
        if self.sim.device.is_cuda:
            self._launch(count)
        else:
            for _ in range(count):  # a serial launch is exact one step at a time
                self._launch(1)

    def _launch(self, count: int) -> None:
        """``count`` steps of the lane kernel: its prologue, the steps, the step counter."""
        sim = self.sim
        R = sim.k.real
        lead, b, b3 = self._fused_inputs()
        wp.launch(
            self.kl.prologue, sim.n, block_dim=self.fused_block, device=sim.device,
            inputs=[self.rep_active, sim.replica, self.rep_flag, R(0.5 * sim.skin), R(sim.L), R(sim.Ly),
                    R(sim.dt),
                    sim.x, sim.v, sim.w, sim.a, sim.alpha, b, b3, sim.step_counter, sim.x_ref,
                    self.pub_x, self.pub_v, self.pub_w],
        )
        wp.launch(
            self.kl.steps, dim=self.n_blocks * self.fused_block, block_dim=self.fused_block, device=sim.device,
            inputs=[
                count, self.blk_start, self.rep_start, self.rep_active, self.rep_flag, sim.rebuild_flag,
                sim._n_builds, R(sim.skin), sim.radius, sim.mass, sim.inertia, sim.inv_mass, sim.inv_inertia,
                sim.replica, sim.rep_g, sim.rep_kn, sim.rep_etan, sim.rep_kt, sim.rep_etat, sim.rep_mu,
                R(sim.L), R(sim.Ly), sim.floor_n, R(sim.floor_spacing), R(sim.floor_radius), R(sim.floor_mass),
                R(sim.dt), lead, sim.K, sim.x, sim.v, sim.w, sim.a, sim.alpha, b, b3, sim.step_counter,
                sim.nbr, sim.nbr_count, sim.max_nbr, sim.x_ref, sim.c_partner, sim.c_ut, sim.c_count,
                self.pub_x, self.pub_v, self.pub_w,
                sim.f, sim.tau, sim.obs_pp_steps, sim.obs_fl_steps, sim.obs_multi_steps, sim.obs_pp_begun,
                sim.obs_fl_begun, sim.obs_energy, sim.errors, self.grid_bar, self.n_blocks,
            ],
        )
        wp.launch(self.kl.finish, 1, inputs=[count, sim.step_counter, sim.rebuild_flag, self.grid_bar],
                  block_dim=self.fused_block, device=sim.device)


def grid_block_starts(rep_start: np.ndarray, block: int, cluster: int = 0) -> np.ndarray:
    """The grid kernel's thread-block layout: each block's first disk, then the end (block b runs
    disks ``starts[b] ... starts[b + 1] - 1``, one per lane; lanes past the end idle).

    ``cluster = 0``: consecutive disks, whatever their replica (one barrier over the launch).
    ``cluster = c``: every replica gets ``c`` blocks of its own (the last of them partly or
    wholly idle), so that a thread-block cluster of ``c`` blocks holds exactly one replica and
    its hardware barrier waits for that replica alone. Needs every replica to fit ``c * block``.
    """
    rep_start = np.asarray(rep_start, dtype=np.int64)
    n = int(rep_start[-1])
    if cluster == 0:
        starts = np.minimum(np.arange(-(-n // block) + 1) * block, n)
    else:
        counts = np.diff(rep_start)
        if counts.max() > cluster * block:
            raise ValueError(f"a replica of {counts.max()} disks does not fit {cluster} blocks of {block}")
        own = rep_start[:-1, None] + block * np.arange(cluster)[None, :]
        starts = np.append(np.minimum(own, rep_start[1:, None]).ravel(), n)
    return starts.astype(np.int32)


class GridPath(LanePath):
    """The grid kernel: the lane kernel over blocks of ``fused_block`` consecutive disks,
    whatever their replica, with one barrier over all blocks per step (at most one block per SM,
    so that all are resident at once).

    On sm_90+ a launch of at most ``kernels.GRID_CLUSTER_MAX`` blocks is one thread-block
    cluster and its barrier the cluster's hardware barrier. A batch too large for one cluster
    whose replicas each fit one (at most GRID_CLUSTER_MAX blocks) gets one cluster per replica
    (:func:`grid_block_starts`): each replica then waits at its own barrier only, the clusters
    run independently and need not all be resident at once."""

    fused_kernel = "grid"
    #: blocks of each replica's own cluster (0: one layout of consecutive disks)
    cluster = 0

    def _cluster_capable(self) -> bool:
        return _cluster_capable(self.sim)

    def _layout(self, fused_block: int | None) -> None:
        sim = self.sim
        sms = _sm_count(sim.device)
        n_rep = sim.scene.n_replicas
        CMAX = K.GRID_CLUSTER_MAX
        per_replica = (n_rep > 1 and sim.GRID_CLUSTER_PER_REPLICA and self._cluster_capable()
                       and self.n_max <= CMAX * sim.LANE_MAX_BLOCK)
        if fused_block is None:  # GRID_BLOCK, or the smallest that needs at most one block per SM
            fused_block = max(sim.GRID_BLOCK, 32 * math.ceil(sim.n / (32 * max(sms, 1)))) if sms else sim.GRID_BLOCK
            if per_replica and -(-sim.n // fused_block) > CMAX:
                # (one cluster per replica: the smallest block that fits a replica into one)
                fused_block = max(sim.GRID_BLOCK, 32 * math.ceil(self.n_max / (32 * CMAX)))
        if not (fused_block % 32 == 0 and 32 <= fused_block <= sim.LANE_MAX_BLOCK):
            raise ParameterError(
                f"fused_block = {fused_block} is invalid: allowed a multiple of 32 from 32 to {sim.LANE_MAX_BLOCK}"
            )
        block = int(fused_block)
        n_blk = -(-sim.n // block)
        cl = -(-self.n_max // block)
        rep_start = np.concatenate([[0], np.cumsum(sim.scene.counts())])
        if per_replica and n_blk > CMAX and cl <= CMAX:
            # a batch too large for one cluster, each replica within one: a cluster per replica
            self.cluster = cl
            starts = grid_block_starts(rep_start, block, cl)
        else:
            # the barrier waits for every block: all must be resident at once (one per SM)
            sms = sms or n_blk  # (on the CPU a launch is serial: one step per launch, no barrier)
            if n_blk > sms:
                raise ParameterError(
                    f"fused_block = {fused_block} is invalid for {sim.n} disks: the grid kernel needs "
                    f"{n_blk} blocks, allowed at most one per SM ({sms} on {sim.device}); allowed "
                    f"fused_block >= {32 * math.ceil(sim.n / (32 * max(sms, 1)))}"
                )
            starts = grid_block_starts(rep_start, block)
        self.blk_start = sim._arr(starts, wp.int32)
        self.n_blocks, self.fused_block = len(starts) - 1, block

    def _barrier(self) -> tuple[str, int]:
        barrier, cluster = super()._barrier()
        if self.cluster:
            barrier, cluster = "cluster", self.cluster
        elif self._cluster_capable() and self.n_blocks <= K.GRID_CLUSTER_MAX:
            # the launch fits one thread-block cluster: its hardware barrier is the grid's
            barrier, cluster = "cluster", self.n_blocks
        self.grid_barrier = barrier
        return barrier, cluster


__all__ = ["PathPolicy", "choose_path", "grid_block_starts", "LaunchPath", "GraphPath", "FusedPath", "FusedLoopPath", "LanePath",
           "GridPath"]
