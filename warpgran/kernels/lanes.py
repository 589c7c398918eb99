"""The lane-per-disk fused kernels (CUDA): one thread per disk, its state in registers.

One thread per disk, its state in registers for a whole block of steps. A thread block holds
whole replicas (several small ones, packed by the host: ``blk_start`` lists each block's first
disk); lane l of block b owns disk blk_start[b] + l. What a partner needs (x, v, omega at the
force evaluation) is published to a double buffer ``pub_*`` indexed by the step's parity: step s
reads buffer s % 2 and writes s + 1's into the other, so one barrier per step suffices (the
loop-fused kernel, :mod:`.fused_loop`, needs two). The step's force sum, the integrator and the
rebuild test all run on registers; per step a lane touches global memory only for its partners'
published state and its own list and contact slots. A prologue kernel (one thread per disk)
does the first predictor / half kick of a launch and publishes it, so the steps kernel starts
from a complete buffer.

The grid kernel is the same kernel with its barrier over every block of the launch
(:mod:`.barriers`), so that one large system spans several SMs. Launched as thread-block
clusters (sm_90+), its barrier is the cluster's: one cluster for a launch of at most 8 blocks,
or one cluster per replica for a batch of large replicas (``engine.paths.grid_block_starts``),
each replica then behind a barrier of its own.

On the CPU (serial launch) the steps kernel is exact only one step per launch: the engine
uses it there for tests only (``Simulation(fused="lane")`` launches it step by step).
"""

import dataclasses
import functools
import types

import warp as wp

from .barriers import (GRID_BARRIER_KINDS, GRID_BARRIER_POLLS, GRID_BARRIERS, GRID_CLUSTER_MAX, block_sync,
                       cluster_sync, grid_sync_acqrel, grid_sync_hint)
from .neighbours import lane_search_funcs
from .per_disk import get_kernels
from .spec import Spec, physics_tag


@dataclasses.dataclass(frozen=True)
class LaneSet:
    prologue: object  # dim = n disks: first predictor / half kick, publish, rebuild request
    steps: object  # dim = n_blocks * block, block_dim = block
    finish: object
    block: int
    module: str  # every launch of it uses block_dim = block: one compiled variant


@functools.cache
def get_fused_lanes(precision: str, tangential: bool, floor: str, sliding: str, integrator: str,
                    block: int, grid: bool = False, barrier: str = "acqrel", cluster: int = 1) -> LaneSet:
    """The lane-per-disk fused kernels of one physics configuration, integrator and thread-block
    size (``launch_bounds`` = block, so the compiler keeps each lane's registers within it).

    Same wp.funcs, same order of operations and the same all-pairs list rebuild as
    :func:`get_fused`: the two fused kernels give the same trajectory to the last bit.

    ``grid``: the step's barrier spans every thread block of the launch (:func:`grid_sync`), so
    a replica may span many blocks: one large system (the long slope's 1000 disks) runs on
    several SMs in one launch per block of steps, instead of the graph path's ~8 kernels per
    step. Blocks then hold consecutive disks, whatever their replicas. ``barrier`` names its
    implementation (:data:`GRID_BARRIER_KINDS`); ``barrier="cluster"`` makes the launch one
    thread-block cluster of ``cluster`` blocks (its block count) synchronised by the cluster's
    hardware barrier, :func:`cluster_sync`."""
    if block < 1 or block > 1024:
        raise ValueError(f"block = {block}: allowed 1 ... 1024")
    ks = get_kernels(precision, tangential, floor, sliding)
    BLOCK = int(block)
    GRID = bool(grid)
    if barrier not in GRID_BARRIER_KINDS:
        raise ValueError(f"barrier = {barrier!r}: allowed {list(GRID_BARRIER_KINDS)}")
    CLUSTER = barrier == "cluster"
    CL = int(cluster)
    if CLUSTER and not (GRID and 1 <= CL <= GRID_CLUSTER_MAX):
        raise ValueError(
            f"cluster = {cluster}: the cluster barrier needs grid = True and 1 ... {GRID_CLUSTER_MAX} blocks")
    gtag = (f"_grid_{barrier}" + (f"{CL}" if CLUSTER else "")) if GRID else ""
    tag = physics_tag(precision, tangential, floor, sliding) + f"_{integrator}_b{BLOCK}{gtag}"
    # every kernel of the module is launched with block_dim = BLOCK: each needs the bound (a
    # prologue compiled without it took more than 64 registers and a 1024-thread launch failed)
    s = dataclasses.replace(ks.spec, module=f"warpgran_lanes_{tag}", launch_bounds=BLOCK)
    F = ks.funcs
    ls = lane_search_funcs(s, F)
    return LaneSet(prologue=lane_prologue_kernel(s, F, ls, integrator),
                   steps=lane_steps_kernel(s, F, ls, integrator, GRID, barrier, CL),
                   finish=lane_finish_kernel(s), block=BLOCK, module=s.module)


def lane_prologue_kernel(s: Spec, F: types.SimpleNamespace, ls: types.SimpleNamespace, integrator: str):
    """lane_prologue: the first predictor (Gear) or half kick and drift (Verlet) of a launch."""
    real, vec2 = s.t.real, s.t.vec2
    kernel = s.kernel
    GEAR = integrator == "gear3"
    VERLET = integrator == "verlet"
    SPIN = s.spin
    wrap_position, gear_coefs, gear_predicted = F.wrap_position, F.gear_coefs, F.gear_predicted
    verlet_half_kick = F.verlet_half_kick
    lane_request = ls.lane_request

    @kernel
    def lane_prologue(
        active: wp.array(dtype=wp.int32),
        replica: wp.array(dtype=wp.int32),
        rep_flag: wp.array(dtype=wp.int64),
        half_skin: real,
        L: real,
        Ly: real,
        dt: real,
        x: wp.array(dtype=vec2),
        v: wp.array(dtype=vec2),
        w: wp.array(dtype=real),
        a: wp.array(dtype=vec2),
        alpha: wp.array(dtype=real),
        b: wp.array(dtype=vec2),
        beta3: wp.array(dtype=real),
        step: wp.array(dtype=wp.int64),
        x_ref: wp.array(dtype=vec2),
        pub_x: wp.array(dtype=vec2),
        pub_v: wp.array(dtype=vec2),
        pub_w: wp.array(dtype=real),
    ):
        """First predictor (Gear) or half kick and drift (Verlet) of a launch, as the loop-fused
        kernel's s == 0 branch; publishes the result for the first force evaluation."""
        i = wp.tid()
        rep = replica[i]
        if active[rep] == 0:
            return
        n = x.shape[0]
        gstep = step[0]
        base = int(gstep % wp.int64(2)) * n
        half = half_skin
        if wp.static(GEAR):
            xp, vp, ap, wpr, alp = gear_predicted(x[i], v[i], a[i], b[i], w[i], alpha[i], beta3[i], gear_coefs(dt),
                                                  L, Ly)
            x[i] = xp
            lane_request(xp, x_ref[i], L, Ly, half, rep_flag, rep, gstep)
            v[i] = vp
            a[i] = ap
            if wp.static(SPIN):
                w[i] = wpr
            if wp.static(SPIN):
                alpha[i] = alp
        if wp.static(VERLET):
            vh, wh = verlet_half_kick(v[i], w[i], a[i], alpha[i], dt)
            v[i] = vh
            if wp.static(SPIN):
                w[i] = wh
            xn = wrap_position(x[i] + dt * vh, L, Ly)
            x[i] = xn
            lane_request(xn, x_ref[i], L, Ly, half, rep_flag, rep, gstep)
        pub_x[base + i] = x[i]
        pub_v[base + i] = v[i]
        pub_w[base + i] = w[i]

    return lane_prologue


def lane_steps_kernel(s: Spec, F: types.SimpleNamespace, ls: types.SimpleNamespace, integrator: str, grid: bool,
                      barrier: str, cluster: int):
    """lane_steps: ``nsteps`` steps of every lane; ``grid``: the barrier spans the launch
    (``barrier``: its kind, :data:`.barriers.GRID_BARRIER_KINDS`; ``cluster``: blocks of a
    one-cluster launch)."""
    real, vec2 = s.t.real, s.t.vec2
    prefetch_i, prefetch_r = s.t.prefetch_i, s.t.prefetch_r
    kernel = s.kernel
    GEAR = integrator == "gear3"
    AB2 = integrator == "ab2"
    VERLET = integrator == "verlet"
    SPIN = s.spin
    BLOCK = s.launch_bounds
    GRID = grid
    HINT = barrier == "hint"
    CLUSTER = barrier == "cluster"
    CL = cluster
    gsync = GRID_BARRIERS.get(barrier, grid_sync_acqrel)
    max_polls = GRID_BARRIER_POLLS
    wrap_position, contact_sum, accel, energy = F.wrap_position, F.contact_sum, F.accel, F.energy
    gear_coefs, gear_predicted, gear_corrected = F.gear_coefs, F.gear_predicted, F.gear_corrected
    verlet_half_kick, ab2_updated, tally_contacts = F.verlet_half_kick, F.ab2_updated, F.tally_contacts
    lane_request, rebuild_lane = ls.lane_request, ls.rebuild_lane

    @(kernel(cluster_dim=CL) if CLUSTER else kernel)
    def lane_steps(
        nsteps: int,
        blk_start: wp.array(dtype=wp.int32),
        rep_start: wp.array(dtype=wp.int32),
        active: wp.array(dtype=wp.int32),
        rep_flag: wp.array(dtype=wp.int64),
        global_flag: wp.array(dtype=wp.int32),
        n_builds: wp.array(dtype=wp.int64),
        skin: real,
        # Model:
        radius: wp.array(dtype=real),
        mass: wp.array(dtype=real),
        inertia: wp.array(dtype=real),
        inv_mass: wp.array(dtype=real),
        inv_inertia: wp.array(dtype=real),
        replica: wp.array(dtype=wp.int32),
        rep_g: wp.array(dtype=vec2),
        rep_kn: wp.array(dtype=real),
        rep_etan: wp.array(dtype=real),
        rep_kt: wp.array(dtype=real),
        rep_etat: wp.array(dtype=real),
        rep_mu: wp.array(dtype=real),
        L: real,
        Ly: real,
        floor_n: int,
        floor_spacing: real,
        floor_radius: real,
        floor_mass: real,
        dt: real,
        lead: real,
        K: int,
        # State:
        x: wp.array(dtype=vec2),
        v: wp.array(dtype=vec2),
        w: wp.array(dtype=real),
        a: wp.array(dtype=vec2),
        alpha: wp.array(dtype=real),
        b: wp.array(dtype=vec2),
        beta3: wp.array(dtype=real),
        step: wp.array(dtype=wp.int64),
        nbr: wp.array(dtype=wp.int32),
        nbr_count: wp.array(dtype=wp.int32),
        max_nbr: int,
        x_ref: wp.array(dtype=vec2),
        c_partner: wp.array(dtype=wp.int32),
        c_ut: wp.array(dtype=real),
        c_count: wp.array(dtype=wp.int32),
        pub_x: wp.array(dtype=vec2),
        pub_v: wp.array(dtype=vec2),
        pub_w: wp.array(dtype=real),
        # outputs:
        f: wp.array(dtype=vec2),
        tau: wp.array(dtype=real),
        obs_pp_steps: wp.array(dtype=wp.int64),
        obs_fl_steps: wp.array(dtype=wp.int64),
        obs_multi_steps: wp.array(dtype=wp.int64),
        obs_pp_begun: wp.array(dtype=wp.int64),
        obs_fl_begun: wp.array(dtype=wp.int64),
        obs_energy: wp.array(dtype=wp.float64),
        errors: wp.array(dtype=wp.int32),
        bar: wp.array(dtype=wp.int64),
        n_blk: int,
    ):
        """``nsteps`` steps of every disk of the block (after lane_prologue): per step
        [rebuild?] forces, integrator update, publish, one barrier (the block's, or with ``grid``
        the launch's: ``bar`` is its counter, ``n_blk`` the launch's blocks). Idle lanes (past
        the block's last disk) and the lanes of frozen replicas only keep the barriers."""
        t = wp.tid()
        blk = t // BLOCK
        i = blk_start[blk] + (t - blk * BLOCK)
        n = x.shape[0]
        run = int(0)
        rep = int(0)
        if i < blk_start[blk + 1]:
            rep = replica[i]
            run = active[rep]
        else:
            i = wp.min(blk_start[blk], n - 1)  # an idle lane: valid index, never used for work
        lo = rep_start[rep]
        hi = rep_start[rep + 1]
        step0 = step[0]
        pending = global_flag[0]
        half_skin = real(0.5) * skin
        g = rep_g[rep]
        # the lane's disk in registers
        xi = x[i]
        vi = v[i]
        wi = w[i]
        ai = a[i]
        ali = alpha[i]
        bi = b[i]
        bti = beta3[i]
        xref = x_ref[i]
        ri = radius[i]
        mi = mass[i]
        ii = inertia[i]
        inv_m = inv_mass[i]
        inv_i = inv_inertia[i]
        k_n = rep_kn[rep]
        eta_n = rep_etan[rep]
        k_t = rep_kt[rep]
        eta_t = rep_etat[rep]
        mu = rep_mu[rep]
        acc_e = obs_energy[i]
        acc_pp = obs_pp_steps[i]
        acc_fl = obs_fl_steps[i]
        acc_multi = obs_multi_steps[i]
        acc_bpp = obs_pp_begun[i]
        acc_bfl = obs_fl_begun[i]
        fi = f[i]
        ti = tau[i]
        builds = wp.int64(0)
        gcoef = gear_coefs(dt)
        # the lane's own list length and slot count, in registers across steps (only this lane
        # writes them: the rebuild and the slot store below); the arrays are kept current too
        cnt = nbr_count[i]
        n_old = c_count[int(step0 % wp.int64(2)) * n + i]
        row = i * max_nbr
        hint = int(1)  # (grid_sync_hint: 0 = no rebuild request anywhere in the last step)
        for s in range(nsteps):
            gstep = step0 + wp.int64(s)
            par = int(gstep % wp.int64(2))
            base = par * n
            nxt = (1 - par) * n
            last = s == nsteps - 1
            due = gstep + wp.int64(1)
            req = int(0)
            if run != 0:
                if wp.static(GRID):
                    # the grid barrier's acquire emptied the SM's L1: start the lane's own list and
                    # slots on their way back from L2 while the rebuild flag is read (a hint only)
                    old = (par * n + i) * K
                    prefetch_i(nbr, row)
                    prefetch_i(nbr, row + max_nbr - 1)
                    prefetch_i(c_partner, old)
                    prefetch_i(c_partner, old + K - 1)
                    if wp.static(SPIN):  # (without friction c_ut is a one-element placeholder)
                        prefetch_r(c_ut, old)
                        prefetch_r(c_ut, old + K - 1)
                rebuild = int(0)
                if s == 0 and pending != 0:
                    rebuild = 1
                if hint != 0:  # (nested: with hint = 0 the flag is not read at all)
                    if rep_flag[2 * rep + par] == gstep:
                        rebuild = 1
                if rebuild != 0:
                    cnt = rebuild_lane(i, xi, ri, lo, hi, pub_x, base, radius, L, Ly, skin, max_nbr, nbr, nbr_count,
                                       errors)
                    xref = xi
                    if i == lo:
                        builds = builds + wp.int64(1)
                fi, ti, n_new, n_pp, n_fl, b_pp, b_fl = contact_sum(
                    i, par, xi, vi, wi, ri, mi, k_n, eta_n, k_t, eta_t, mu, radius, mass, L, Ly, floor_n,
                    floor_spacing, floor_radius, floor_mass, dt, lead, K, pub_x, pub_v, pub_w, base, nbr, cnt,
                    max_nbr, c_partner, c_ut, n_old, errors,
                )
                c_count[nxt + i] = n_new
                n_old = n_new
                acc_pp, acc_fl, acc_multi, acc_bpp, acc_bfl = tally_contacts(
                    acc_pp, acc_fl, acc_multi, acc_bpp, acc_bfl, n_pp, n_fl, b_pp, b_fl)
                if wp.static(GEAR):
                    xc, vc, ac, bc, wc, alc, btc = gear_corrected(fi, ti, inv_m, inv_i, g, xi, vi, ai, bi, wi, ali,
                                                                  bti, gcoef, L, Ly)
                    acc_e = acc_e + wp.float64(energy(mi, ii, vc, wc))
                    if last:
                        xi = xc
                        vi = vc
                        ai = ac
                        if wp.static(SPIN):
                            wi = wc
                        if wp.static(SPIN):
                            ali = alc
                    else:
                        xp, vp, ap, wpr, alp = gear_predicted(xc, vc, ac, bc, wc, alc, btc, gcoef, L, Ly)
                        xi = xp
                        req = lane_request(xp, xref, L, Ly, half_skin, rep_flag, rep, due)
                        vi = vp
                        ai = ap
                        if wp.static(SPIN):
                            wi = wpr
                        if wp.static(SPIN):
                            ali = alp
                        pub_x[nxt + i] = xi
                        pub_v[nxt + i] = vi
                        pub_w[nxt + i] = wi
                    bi = bc
                    if wp.static(SPIN):
                        bti = btc
                if wp.static(AB2):
                    xn, vn, wn, an, al = ab2_updated(fi, ti, inv_m, inv_i, g, xi, vi, wi, ai, ali, dt, L, Ly)
                    xi = xn
                    req = lane_request(xn, xref, L, Ly, half_skin, rep_flag, rep, due)
                    vi = vn
                    if wp.static(SPIN):
                        wi = wn
                    ai = an
                    if wp.static(SPIN):
                        ali = al
                    acc_e = acc_e + wp.float64(energy(mi, ii, vn, wn))
                    pub_x[nxt + i] = xi
                    pub_v[nxt + i] = vi
                    pub_w[nxt + i] = wi
                if wp.static(VERLET):
                    an = accel(fi, inv_m, g)
                    aln = ti * inv_i
                    vn, wn = verlet_half_kick(vi, wi, an, aln, dt)
                    ai = an
                    if wp.static(SPIN):
                        ali = aln
                    acc_e = acc_e + wp.float64(energy(mi, ii, vn, wn))
                    if last:
                        vi = vn
                        if wp.static(SPIN):
                            wi = wn
                    else:
                        vh, wh = verlet_half_kick(vn, wn, an, aln, dt)
                        vi = vh
                        if wp.static(SPIN):
                            wi = wh
                        xi = wrap_position(xi + dt * vh, L, Ly)
                        req = lane_request(xi, xref, L, Ly, half_skin, rep_flag, rep, due)
                        pub_x[nxt + i] = xi
                        pub_v[nxt + i] = vi
                        pub_w[nxt + i] = wi
            if wp.static(GRID):
                if wp.static(HINT):
                    first = int(0)
                    if s == 0:
                        first = 1
                    hint = grid_sync_hint(bar, n_blk, max_polls, errors, req, first)
                elif wp.static(CLUSTER):
                    cluster_sync()
                else:
                    gsync(bar, n_blk, max_polls, errors)
            else:
                block_sync()
        if run != 0:
            x[i] = xi
            v[i] = vi
            a[i] = ai
            if wp.static(SPIN):
                w[i] = wi
                alpha[i] = ali
            if wp.static(GEAR):
                b[i] = bi
                if wp.static(SPIN):
                    beta3[i] = bti
            x_ref[i] = xref
            f[i] = fi
            tau[i] = ti
            obs_energy[i] = acc_e
            obs_pp_steps[i] = acc_pp
            obs_fl_steps[i] = acc_fl
            obs_multi_steps[i] = acc_multi
            obs_pp_begun[i] = acc_bpp
            obs_fl_begun[i] = acc_bfl
            if builds > wp.int64(0):
                wp.atomic_add(n_builds, 0, builds)

    return lane_steps


def lane_finish_kernel(s: Spec):
    """lane_finish: advances the step counter, clears the global rebuild flag and resets the
    grid barrier's counter."""
    kernel = s.kernel

    @kernel
    def lane_finish(nsteps: int, step: wp.array(dtype=wp.int64), global_flag: wp.array(dtype=wp.int32),
                    bar: wp.array(dtype=wp.int64)):
        step[0] = step[0] + wp.int64(nsteps)
        global_flag[0] = 0
        bar[0] = wp.int64(0)  # the grid barrier's counter starts every launch at 0

    return lane_finish
