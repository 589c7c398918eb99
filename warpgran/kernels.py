"""Warp kernels of the DEM step, generated per *physics configuration*.

:func:`get_kernels` returns a :class:`KernelSet` for one combination of

- precision (float32 or float64 state),
- tangential force on/off (off for mu = 0 or smooth disks: no u_t history is stored),
- floor kind (none, flat, bumpy: no floor pass is compiled without a floor),
- sliding rule ("literal": eq. 3.6 with u_t integrating on while capped; "cundall": Cundall-Strack
  truncation of the stored u_t so that |F_t| = mu |F_n|, as LAMMPS' gran/hooke/history does).

Each combination lives in its own Warp module, so only what a scene needs is compiled
(``wp.static`` prunes the unused branches at code generation).

Data layout (designed for batches of replicas): every per-disk array has one entry per disk of
all replicas together; ``particle_replica[i]`` selects the replica's gravity and material.
The cell list gives every replica its own block of cells, so replicas never see each other.

Contact storage: each disk keeps up to K contacts as (partner, u_t) slots, double-buffered
(``[2, n, K]`` flattened); the buffer read at a step is chosen on the device from the step
counter's parity, so a captured graph can replay any number of steps. Partner codes: j >= 0 a
disk, -2 the flat floor, -3 - k floor disk k. Overflow sets an error flag checked by the host;
a contact is never dropped silently.
"""



import dataclasses
import functools

import warp as wp

wp.config.quiet = True
wp.config.log_level = wp.LOG_WARNING  # no per-module load lines; warnings and errors still show

# error flag slots (``errors`` array, int32[2 * N_ERRORS]: counts, then one offending disk id each)
ERR_CONTACT_OVERFLOW = 0
ERR_NEIGHBOR_OVERFLOW = 1
ERR_CELL_OVERFLOW = 2
ERR_COINCIDENT = 3
ERR_NONFINITE = 4
ERR_TOO_FAST = 5
ERR_BELOW_FLOOR = 6
ERR_BARRIER = 7  # the grid kernel's barrier timed out (not every thread block was resident)
N_ERRORS = 8

FLOOR_NONE = 0
FLOOR_FLAT = 1
FLOOR_BUMPY = 2
FLOOR_KINDS = {"none": FLOOR_NONE, "flat": FLOOR_FLAT, "bumpy": FLOOR_BUMPY}

PARTNER_FLAT = -2


def floor_partner(k):
    """Partner code of floor disk k."""
    return -3 - k


# ------------------------------------------------------------ raw array access
# ``arr[i]`` in a Warp kernel wraps negative indices (i < 0: i += shape) and multiplies by the
# array's runtime stride: three or four integer instructions and a stride load per access, which
# the compiler cannot hoist out of the step loops (measured on the CPU: the collisional scene's
# fused loop kernel 13% faster with these in the contact loop alone). Every array the kernels
# index this way is contiguous and allocated by warpgran.engine (Simulation asserts it), and
# no index is negative, so a plain ``data[i]`` reads and writes the same element: the same bits.
# (the return types must be spelt out: Warp reads them from the stub's source)
@wp.func_native("return arr.data[i];")
def ld_vec2d(arr: wp.array(dtype=wp.vec2d), i: int) -> wp.vec2d: ...


@wp.func_native("arr.data[i] = value;")
def st_vec2d(arr: wp.array(dtype=wp.vec2d), i: int, value: wp.vec2d): ...


@wp.func_native("return arr.data[i];")
def ld_vec2f(arr: wp.array(dtype=wp.vec2f), i: int) -> wp.vec2f: ...


@wp.func_native("arr.data[i] = value;")
def st_vec2f(arr: wp.array(dtype=wp.vec2f), i: int, value: wp.vec2f): ...


@wp.func_native("return arr.data[i];")
def ld_f64(arr: wp.array(dtype=wp.float64), i: int) -> wp.float64: ...


@wp.func_native("arr.data[i] = value;")
def st_f64(arr: wp.array(dtype=wp.float64), i: int, value: wp.float64): ...


@wp.func_native("return arr.data[i];")
def ld_f32(arr: wp.array(dtype=wp.float32), i: int) -> wp.float32: ...


@wp.func_native("arr.data[i] = value;")
def st_f32(arr: wp.array(dtype=wp.float32), i: int, value: wp.float32): ...


@wp.func_native("return arr.data[i];")
def ld_i32(arr: wp.array(dtype=wp.int32), i: int) -> wp.int32: ...


@wp.func_native("arr.data[i] = value;")
def st_i32(arr: wp.array(dtype=wp.int32), i: int, value: wp.int32): ...


@wp.func_native("return arr.data[i];")
def ld_i64(arr: wp.array(dtype=wp.int64), i: int) -> wp.int64: ...


@wp.func_native("arr.data[i] = value;")
def st_i64(arr: wp.array(dtype=wp.int64), i: int, value: wp.int64): ...


# prefetch.global.L1: start a line on its way into the SM's L1 without waiting for it (the
# grid kernel, whose barrier's acquire empties L1, asks for the lane's own list and contact slots
# this way at the top of each step); nothing on the CPU. A hint: no value, no ordering.
_PREFETCH = """
#if defined(__CUDA_ARCH__)
asm volatile("prefetch.global.L1 [%0];" :: "l"(arr.data + i));
#endif
"""


@wp.func_native(_PREFETCH)
def prefetch_i32(arr: wp.array(dtype=wp.int32), i: int): ...


@wp.func_native(_PREFETCH)
def prefetch_f64(arr: wp.array(dtype=wp.float64), i: int): ...


@wp.func_native(_PREFETCH)
def prefetch_f32(arr: wp.array(dtype=wp.float32), i: int): ...


_ACCESS = {name: (globals()["ld_" + name], globals()["st_" + name]) for name in ("vec2d", "vec2f", "f64", "f32", "i32", "i64")}


def accessors(precision: str) -> dict:
    """ld_X(arr, i) / st_X(arr, i, value) for X = v (vec2 of the precision), r (its real),
    i (int32), l (int64), d (float64)."""
    f64 = precision == "float64"
    out = {}
    for key, name in (("v", "vec2d" if f64 else "vec2f"), ("r", "f64" if f64 else "f32"), ("i", "i32"),
                      ("l", "i64"), ("d", "f64")):
        out["ld_" + key], out["st_" + key] = _ACCESS[name]
    return out


@wp.func_native(
    """
#if defined(__CUDA_ARCH__)
return 0;
#else
return 1;
#endif
"""
)
def on_cpu() -> int:
    """1 in the CPU build of a kernel, 0 in its CUDA build (a constant the compiler folds)."""
    ...


@dataclasses.dataclass(frozen=True)
class KernelSet:
    real: type
    vec2: type
    check_displacement: object
    clear_cells: object
    bin_particles: object
    build_neighbors: object
    finish_rebuild: object
    eval_forces: object
    store_acceleration: object
    ab2_update: object
    gear_predict: object
    gear_correct: object
    gear_correct_predict: object
    verlet_kick_kick_drift: object
    verlet_kick_drift: object
    verlet_kick: object
    health_check: object
    kinetic_energy: object
    contact_probe: object
    funcs: dict  # the wp.func building blocks, for the fused per-system kernels (get_fused)


@functools.cache
def get_kernels(precision: str, tangential: bool, floor: str, sliding: str, nbr_groups: bool = False) -> KernelSet:
    """Kernels for one physics configuration (cached; compiled on first launch).

    ``nbr_groups``: the force sum walks the neighbour list in groups of four on the CPU too
    (CUDA always does: see contact_sum); for the test that holds the two loops equal."""
    if precision == "float64":
        real, vec2 = wp.float64, wp.vec2d
    elif precision == "float32":
        real, vec2 = wp.float32, wp.vec2f
    else:
        raise ValueError(f"precision = {precision!r}: allowed 'float64', 'float32'")
    if sliding not in ("literal", "cundall"):
        raise ValueError(f"sliding = {sliding!r}: allowed 'literal', 'cundall'")
    FLOOR = FLOOR_KINDS[floor]
    TANG = bool(tangential)
    CUNDALL = sliding == "cundall"
    # spin: only the tangential force exerts torque (eq. 3.7 via the lever arm), so without it
    # omega is constant and its integration (and the stores of omega, alpha, alpha') is skipped
    SPIN = TANG
    GROUPED = bool(nbr_groups)
    tag = f"{precision}_{'t' if TANG else 'n'}_{floor}_{sliding}{'_grouped' if GROUPED else ''}"
    mod = f"warpgran_kernels_{tag}"
    kernel = functools.partial(wp.kernel, module=mod, enable_backward=False)
    func = functools.partial(wp.func, module=mod)
    ZERO = real(0.0)
    acc = accessors(precision)
    ld_v, ld_r, ld_i, ld_l, ld_d = acc["ld_v"], acc["ld_r"], acc["ld_i"], acc["ld_l"], acc["ld_d"]
    st_v, st_r, st_i, st_l, st_d = acc["st_v"], acc["st_r"], acc["st_i"], acc["st_l"], acc["st_d"]

    # ------------------------------------------------------------------ geometry
    @func
    def fold(d: real, L: real):
        """Minimum image of a difference of two coordinates in [0, L): |d| < L on entry.
        Exactly antisymmetric, fold(-d) = -fold(d), so pair forces cancel to the last bit."""
        h = real(0.5) * L
        if d > h:
            return d - L
        if d < -h:
            return d + L
        return d

    @func
    def min_image(d: vec2, L: real, Ly: real):
        """Minimum-image separation in a box periodic in x (period L) and, if Ly > 0, in y."""
        dy = d[1]
        if Ly > real(0.0):
            dy = fold(dy, Ly)
        return vec2(fold(d[0], L), dy)

    @func
    def wrap1(x: real, L: real):
        if x >= L:
            x = x - L
            if x >= L:  # only after a jump of more than L in one step (a diverged run)
                x = x - L * wp.floor(x / L)
        elif x < real(0.0):
            x = x + L
            if x < real(0.0):
                x = x - L * wp.floor(x / L)
            if x >= L:  # -tiny + L rounds to L
                x = real(0.0)
        return x

    @func
    def wrap_position(p: vec2, L: real, Ly: real):
        """Fold a position back into [0, L) (and [0, Ly) when y is periodic)."""
        y = p[1]
        if Ly > real(0.0):
            y = wrap1(y, Ly)
        return vec2(wrap1(p[0], L), y)

    @func
    def cell_coord(v: real, w: real, n: int):
        c = int(wp.floor(v / w))
        return ((c % n) + n) % n

    # --------------------------------------------------------------- force law
    @func
    def contact_law(
        n: vec2,
        delta: real,
        dv: vec2,
        spin_sum: real,
        m2: real,
        k_n: real,
        eta_n: real,
        k_t: real,
        eta_t: real,
        mu: real,
        ut: real,
        dt: real,
        lead: real,
    ):
        """Force on disk i from a contact, eqs. 3.2-3.7.

        n: unit normal from the partner to i; delta: overlap (3.1); dv = c_i - c_j;
        spin_sum = a_i omega_i + a_j omega_j with the lever arms a = sigma/2 - delta/2 (see
        below), so that the contact point's relative velocity (3.2) has v_t = t.dv - spin_sum
        with t = (-n_y, n_x) (3.3); m2 = 2M (or m for the flat floor).

        u_t (3.4) is integrated with the time-centring of the integrator's velocities: ``ut``
        is the stored U and the spring sees u_t = U + lead dt v_t, then U advances by dt v_t.
        lead = 1/2 (AB2, Gear: v at t_n) is the trapezoidal rule, lead = 1 (Verlet: v at
        t_n - dt/2) the midpoint rule; both second order. (A plain u_t += v_t dt with
        synchronous velocities lags by dt/2 and adds k_t dt/2 of tangential damping: beta is
        then 2.5% low at dt = tau_c/100.) Returns (force on i, F_t, new U); the torque on i
        is -a_i F_t.

        Lever arms: eq. 3.2 writes sigma_i/2; we measure them to the middle of the overlap,
        a_i = sigma_i/2 - delta/2, so that a_i + a_j = |r_ij| and the contact torques conserve
        total angular momentum (orbital + spin) exactly. The two differ by delta/2 = O(1/k_n^(1/2))
        and coincide in the hard-sphere limit.
        """
        t = vec2(-n[1], n[0])
        v_n = wp.dot(n, dv)
        f_n = m2 * (k_n * delta - eta_n * v_n)  # eq. 3.5
        f_t = real(0.0)
        ut_new = ut
        if wp.static(TANG):
            v_t = wp.dot(t, dv) - spin_sum
            ut_new = ut + v_t * dt  # eq. 3.4
            h = -m2 * (k_t * (ut + lead * dt * v_t) + eta_t * v_t)  # eq. 3.7
            cap = mu * wp.abs(f_n)
            f_t = h
            if wp.abs(h) > cap:  # eq. 3.6: Coulomb slider
                f_t = wp.sign(h) * cap
                if wp.static(CUNDALL):
                    if k_t > real(0.0):
                        ut_new = -(f_t / m2 + eta_t * v_t) / k_t + (real(1.0) - lead) * dt * v_t
        return f_n * n + f_t * t, f_t, ut_new

    # ------------------------------------------------------- neighbour search
    @func
    def moved(p: vec2, p_ref: vec2, L: real, Ly: real, half_skin: real, flag: wp.array(dtype=wp.int32)):
        """Request a Verlet-list rebuild when a disk moved more than skin/2 since the last build."""
        d = min_image(p - p_ref, L, Ly)
        if wp.dot(d, d) > half_skin * half_skin:
            flag[0] = 1

    @kernel
    def check_displacement(
        x: wp.array(dtype=vec2),
        x_ref: wp.array(dtype=vec2),
        L: real,
        Ly: real,
        half_skin: real,
        # outputs
        flag: wp.array(dtype=wp.int32),
    ):
        i = wp.tid()
        moved(ld_v(x, i), ld_v(x_ref, i), L, Ly, half_skin, flag)

    @kernel
    def clear_cells(cell_count: wp.array(dtype=wp.int32)):
        cell_count[wp.tid()] = 0

    @kernel
    def bin_particles(
        x: wp.array(dtype=vec2),
        replica: wp.array(dtype=wp.int32),
        wx: real,
        wy: real,
        nx: int,
        ny: int,
        cap: int,
        # outputs
        cell_count: wp.array(dtype=wp.int32),
        cell_items: wp.array(dtype=wp.int32),
        errors: wp.array(dtype=wp.int32),
    ):
        i = wp.tid()
        p = x[i]
        c = replica[i] * nx * ny + cell_coord(p[1], wy, ny) * nx + cell_coord(p[0], wx, nx)
        s = wp.atomic_add(cell_count, c, 1)
        if s < cap:
            cell_items[c * cap + s] = i
        else:
            wp.atomic_add(errors, ERR_CELL_OVERFLOW, 1)
            errors[N_ERRORS + ERR_CELL_OVERFLOW] = i

    @kernel
    def build_neighbors(
        x: wp.array(dtype=vec2),
        radius: wp.array(dtype=real),
        replica: wp.array(dtype=wp.int32),
        cell_count: wp.array(dtype=wp.int32),
        cell_items: wp.array(dtype=wp.int32),
        L: real,
        Ly: real,
        wx: real,
        wy: real,
        nx: int,
        ny: int,
        cap: int,
        skin: real,
        max_nbr: int,
        # outputs
        nbr: wp.array(dtype=wp.int32),
        nbr_count: wp.array(dtype=wp.int32),
        x_ref: wp.array(dtype=vec2),
        errors: wp.array(dtype=wp.int32),
    ):
        """Verlet list: every disk j with |r_ij| < r_i + r_j + skin, from the 3x3 cells around i."""
        i = wp.tid()
        p = x[i]
        ri = radius[i]
        base = replica[i] * nx * ny
        cx = cell_coord(p[0], wx, nx)
        cy = cell_coord(p[1], wy, ny)
        count = int(0)
        for oy in range(-1, 2):
            yy = ((cy + oy) % ny + ny) % ny
            for ox in range(-1, 2):
                xx = ((cx + ox) % nx + nx) % nx
                c = base + yy * nx + xx
                m = wp.min(cell_count[c], cap)
                for s in range(m):
                    j = cell_items[c * cap + s]
                    if j != i:
                        d = min_image(p - x[j], L, Ly)
                        rl = ri + radius[j] + skin
                        if wp.dot(d, d) < rl * rl:
                            if count < max_nbr:
                                nbr[i * max_nbr + count] = j
                            count += 1
        if count > max_nbr:
            wp.atomic_add(errors, ERR_NEIGHBOR_OVERFLOW, 1)
            errors[N_ERRORS + ERR_NEIGHBOR_OVERFLOW] = i
            count = max_nbr
        nbr_count[i] = count
        x_ref[i] = p

    @kernel
    def finish_rebuild(flag: wp.array(dtype=wp.int32), n_builds: wp.array(dtype=wp.int64)):
        flag[0] = 0
        n_builds[0] = n_builds[0] + wp.int64(1)

    # --------------------------------------------------------------- contacts
    @func
    def slot_lookup(c_partner: wp.array(dtype=wp.int32), c_ut: wp.array(dtype=real), old: int, n_old: int, code: int):
        """(found, U) of the contact with partner ``code`` in a disk's old slots."""
        found = int(0)
        ut = real(0.0)
        for s in range(n_old):
            if ld_i(c_partner, old + s) == code:
                found = 1
                if wp.static(TANG):
                    ut = ld_r(c_ut, old + s)
                break
        return found, ut

    @func
    def slot_store(
        c_partner: wp.array(dtype=wp.int32),
        c_ut: wp.array(dtype=real),
        new: int,
        n_new: int,
        K: int,
        code: int,
        ut: real,
        errors: wp.array(dtype=wp.int32),
        i: int,
    ):
        """Write a contact into the new slots; flag an overflow (never drop silently). Returns
        the new slot count."""
        if n_new < K:
            st_i(c_partner, new + n_new, code)
            if wp.static(TANG):
                st_r(c_ut, new + n_new, ut)
            return n_new + 1
        wp.atomic_add(errors, ERR_CONTACT_OVERFLOW, 1)
        errors[N_ERRORS + ERR_CONTACT_OVERFLOW] = i
        return n_new

    @func
    def pair_term(
        i: int,
        j: int,
        pj: vec2,
        rj: real,
        xi: vec2,
        vi: vec2,
        wi: real,
        ri: real,
        mi: real,
        k_n: real,
        eta_n: real,
        k_t: real,
        eta_t: real,
        mu: real,
        mass: wp.array(dtype=real),
        L: real,
        Ly: real,
        dt: real,
        lead: real,
        K: int,
        v: wp.array(dtype=vec2),
        w: wp.array(dtype=real),
        base: int,
        c_partner: wp.array(dtype=wp.int32),
        c_ut: wp.array(dtype=real),
        old: int,
        n_old: int,
        new: int,
        errors: wp.array(dtype=wp.int32),
        fi: vec2,
        ti: real,
        n_new: int,
        n_pp: int,
        began_pp: int,
    ):
        """One neighbour j (at pj, radius rj) of disk i in :func:`contact_sum`: adds its force and
        torque if the two overlap (eqs. 3.1-3.7), carries its u_t, counts it; returns the sums."""
        d = min_image(xi - pj, L, Ly)
        rs = ri + rj
        d2 = wp.dot(d, d)
        if d2 < rs * rs:
            if d2 == real(0.0):
                wp.atomic_add(errors, ERR_COINCIDENT, 1)
                errors[N_ERRORS + ERR_COINCIDENT] = i
                return fi, ti, n_new, n_pp, began_pp
            dist = wp.sqrt(d2)
            nrm = d / dist
            mj = ld_r(mass, j)
            m2 = real(2.0) * (mi * mj) / (mi + mj)
            found, ut = slot_lookup(c_partner, c_ut, old, n_old, j)
            delta = rs - dist
            ai = ri - real(0.5) * delta
            aj = rj - real(0.5) * delta
            fc, ft, ut_new = contact_law(
                nrm, delta, vi - ld_v(v, base + j), ai * wi + aj * ld_r(w, base + j), m2,
                k_n, eta_n, k_t, eta_t, mu, ut, dt, lead,
            )
            fi = fi + fc
            ti = ti - ai * ft
            n_new = slot_store(c_partner, c_ut, new, n_new, K, j, ut_new, errors, i)
            n_pp += 1
            if found == 0:
                began_pp += 1
        return fi, ti, n_new, n_pp, began_pp

    @func
    def contact_sum(
        i: int,
        par: int,
        xi: vec2,
        vi: vec2,
        wi: real,
        ri: real,
        mi: real,
        k_n: real,
        eta_n: real,
        k_t: real,
        eta_t: real,
        mu: real,
        radius: wp.array(dtype=real),
        mass: wp.array(dtype=real),
        L: real,
        Ly: real,
        floor_n: int,
        floor_spacing: real,
        floor_radius: real,
        floor_mass: real,
        dt: real,
        lead: real,
        K: int,
        # the partners' (x, v, omega), at x[base + j]:
        x: wp.array(dtype=vec2),
        v: wp.array(dtype=vec2),
        w: wp.array(dtype=real),
        base: int,
        nbr: wp.array(dtype=wp.int32),
        cnt: int,
        max_nbr: int,
        c_partner: wp.array(dtype=wp.int32),
        c_ut: wp.array(dtype=real),
        n_old: int,
        errors: wp.array(dtype=wp.int32),
    ):
        """Sum the contact forces and torques on disk i (eqs. 3.1-3.7), given its own state
        (xi, vi, wi) and reading the partners' at ``base + j``, and carry u_t from the slots of
        buffer ``par`` (the step's parity) into the other. ``cnt`` is the length of i's Verlet
        list (nbr_count[i]) and ``n_old`` its slot count in buffer ``par`` (c_count): the caller
        passes them, so that the lane kernels keep both in registers across steps (each is the
        lane's own, known at the end of the step before). Returns (F_i, tau_i, new slot count,
        disk contacts, floor contacts, disk contacts begun, floor contacts begun). The one body
        of every force evaluation (per-disk kernel, both fused kernels): they do the same
        arithmetic in the same order."""
        n_all = radius.shape[0]
        old = (par * n_all + i) * K
        new = ((1 - par) * n_all + i) * K
        fi = vec2(ZERO, ZERO)
        ti = real(0.0)
        n_new = int(0)
        n_pp = int(0)
        n_fl = int(0)
        began_pp = int(0)
        began_fl = int(0)
        row = i * max_nbr
        row_last = row + max_nbr - 1
        plain = on_cpu()  # (a compile-time constant: the other branch is dropped)
        if wp.static(GROUPED):
            plain = 0
        if plain != 0:
            # the CPU: one neighbour at a time, the pair term written out (through pair_term the
            # CPU step was 8% slower); tests/test_fused.py holds it to the grouped loop bit for bit
            for q in range(cnt):
                j = ld_i(nbr, row + q)
                d = min_image(xi - ld_v(x, base + j), L, Ly)
                rj = ld_r(radius, j)
                rs = ri + rj
                d2 = wp.dot(d, d)
                if d2 < rs * rs:
                    if d2 == real(0.0):
                        wp.atomic_add(errors, ERR_COINCIDENT, 1)
                        errors[N_ERRORS + ERR_COINCIDENT] = i
                        continue
                    dist = wp.sqrt(d2)
                    nrm = d / dist
                    mj = ld_r(mass, j)
                    m2 = real(2.0) * (mi * mj) / (mi + mj)
                    found, ut = slot_lookup(c_partner, c_ut, old, n_old, j)
                    delta = rs - dist
                    ai = ri - real(0.5) * delta
                    aj = rj - real(0.5) * delta
                    fc, ft, ut_new = contact_law(
                        nrm, delta, vi - ld_v(v, base + j), ai * wi + aj * ld_r(w, base + j), m2,
                        k_n, eta_n, k_t, eta_t, mu, ut, dt, lead,
                    )
                    fi = fi + fc
                    ti = ti - ai * ft
                    n_new = slot_store(c_partner, c_ut, new, n_new, K, j, ut_new, errors, i)
                    n_pp += 1
                    if found == 0:
                        began_pp += 1
        else:
            # CUDA: the list in groups of four: the four indices, then the four partners' positions
            # and radii, are loaded before any is used, so a lane waits for two memory round trips
            # per group instead of two per neighbour (entries past the count are earlier builds' or
            # zeros, always valid disk indices; their terms are skipped). Same terms, same order.
            for q in range(0, cnt, 4):
                j0 = ld_i(nbr, row + q)
                j1 = ld_i(nbr, wp.min(row + q + 1, row_last))
                j2 = ld_i(nbr, wp.min(row + q + 2, row_last))
                j3 = ld_i(nbr, wp.min(row + q + 3, row_last))
                p0 = ld_v(x, base + j0)
                p1 = ld_v(x, base + j1)
                p2 = ld_v(x, base + j2)
                p3 = ld_v(x, base + j3)
                r0 = ld_r(radius, j0)
                r1 = ld_r(radius, j1)
                r2 = ld_r(radius, j2)
                r3 = ld_r(radius, j3)
                fi, ti, n_new, n_pp, began_pp = pair_term(
                    i, j0, p0, r0, xi, vi, wi, ri, mi, k_n, eta_n, k_t, eta_t, mu, mass, L, Ly, dt, lead, K, v, w,
                    base, c_partner, c_ut, old, n_old, new, errors, fi, ti, n_new, n_pp, began_pp)
                if q + 1 < cnt:
                    fi, ti, n_new, n_pp, began_pp = pair_term(
                        i, j1, p1, r1, xi, vi, wi, ri, mi, k_n, eta_n, k_t, eta_t, mu, mass, L, Ly, dt, lead, K, v, w,
                        base, c_partner, c_ut, old, n_old, new, errors, fi, ti, n_new, n_pp, began_pp)
                if q + 2 < cnt:
                    fi, ti, n_new, n_pp, began_pp = pair_term(
                        i, j2, p2, r2, xi, vi, wi, ri, mi, k_n, eta_n, k_t, eta_t, mu, mass, L, Ly, dt, lead, K, v, w,
                        base, c_partner, c_ut, old, n_old, new, errors, fi, ti, n_new, n_pp, began_pp)
                if q + 3 < cnt:
                    fi, ti, n_new, n_pp, began_pp = pair_term(
                        i, j3, p3, r3, xi, vi, wi, ri, mi, k_n, eta_n, k_t, eta_t, mu, mass, L, Ly, dt, lead, K, v, w,
                        base, c_partner, c_ut, old, n_old, new, errors, fi, ti, n_new, n_pp, began_pp)

        if wp.static(FLOOR == FLOOR_FLAT):
            if xi[1] < ri:
                found, ut = slot_lookup(c_partner, c_ut, old, n_old, PARTNER_FLAT)
                # flat floor: 2M replaced by m (section 4.3.2, footnote 2)
                ai = real(0.5) * (ri + xi[1])  # r_i - delta/2
                fc, ft, ut_new = contact_law(
                    vec2(ZERO, real(1.0)), ri - xi[1], vi, ai * wi, mi,
                    k_n, eta_n, k_t, eta_t, mu, ut, dt, lead,
                )
                fi = fi + fc
                ti = ti - ai * ft
                n_new = slot_store(c_partner, c_ut, new, n_new, K, PARTNER_FLAT, ut_new, errors, i)
                n_fl += 1
                if found == 0:
                    began_fl += 1

        if wp.static(FLOOR == FLOOR_BUMPY):
            reach = ri + floor_radius
            if xi[1] < reach:
                k_lo = int(wp.floor((xi[0] - reach) / floor_spacing))
                k_hi = int(wp.floor((xi[0] + reach) / floor_spacing))
                m2 = real(2.0) * (mi * floor_mass) / (mi + floor_mass)
                for kk in range(k_lo, k_hi + 1):
                    k = kk
                    if k < 0:
                        k = k + floor_n
                    elif k >= floor_n:
                        k = k - floor_n
                    d = vec2(fold(xi[0] - real(k) * floor_spacing, L), xi[1])
                    d2 = wp.dot(d, d)
                    if d2 < reach * reach and d2 > real(0.0):
                        dist = wp.sqrt(d2)
                        code = -3 - k
                        found, ut = slot_lookup(c_partner, c_ut, old, n_old, code)
                        ai = ri - real(0.5) * (reach - dist)
                        fc, ft, ut_new = contact_law(
                            d / dist, reach - dist, vi, ai * wi, m2,
                            k_n, eta_n, k_t, eta_t, mu, ut, dt, lead,
                        )
                        fi = fi + fc
                        ti = ti - ai * ft
                        n_new = slot_store(c_partner, c_ut, new, n_new, K, code, ut_new, errors, i)
                        n_fl += 1
                        if found == 0:
                            began_fl += 1

        return fi, ti, n_new, n_pp, n_fl, began_pp, began_fl

    @func
    def disk_forces(
        i: int,
        par: int,
        # Model:
        radius: wp.array(dtype=real),
        mass: wp.array(dtype=real),
        replica: wp.array(dtype=wp.int32),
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
        commit: int,
        K: int,
        # State in:
        x: wp.array(dtype=vec2),
        v: wp.array(dtype=vec2),
        w: wp.array(dtype=real),
        nbr: wp.array(dtype=wp.int32),
        nbr_count: wp.array(dtype=wp.int32),
        max_nbr: int,
        # contacts (both buffers), in and out:
        c_partner: wp.array(dtype=wp.int32),
        c_ut: wp.array(dtype=real),
        c_count: wp.array(dtype=wp.int32),
        # outputs:
        f: wp.array(dtype=vec2),
        tau: wp.array(dtype=real),
        obs_pp_steps: wp.array(dtype=wp.int64),
        obs_fl_steps: wp.array(dtype=wp.int64),
        obs_multi_steps: wp.array(dtype=wp.int64),
        obs_pp_begun: wp.array(dtype=wp.int64),
        obs_fl_begun: wp.array(dtype=wp.int64),
        errors: wp.array(dtype=wp.int32),
    ):
        """Forces and torques on disk i into f, tau; on ``commit`` the new slot count and the
        stiffness-limit counters too (the per-disk kernel and the loop-fused kernel)."""
        rep = ld_i(replica, i)
        fi, ti, n_new, n_pp, n_fl, began_pp, began_fl = contact_sum(
            i, par, ld_v(x, i), ld_v(v, i), ld_r(w, i), ld_r(radius, i), ld_r(mass, i), ld_r(rep_kn, rep), ld_r(rep_etan, rep), ld_r(rep_kt, rep), ld_r(rep_etat, rep),
            ld_r(rep_mu, rep), radius, mass, L, Ly, floor_n, floor_spacing, floor_radius, floor_mass, dt, lead, K,
            x, v, w, 0, nbr, ld_i(nbr_count, i), max_nbr, c_partner, c_ut, ld_i(c_count, par * x.shape[0] + i),
            errors,
        )
        n_all = x.shape[0]
        st_v(f, i, fi)
        st_r(tau, i, ti)
        if commit != 0:
            st_i(c_count, (1 - par) * n_all + i, n_new)
            if n_pp > 0:
                st_l(obs_pp_steps, i, ld_l(obs_pp_steps, i) + wp.int64(1))
            if n_fl > 0:
                st_l(obs_fl_steps, i, ld_l(obs_fl_steps, i) + wp.int64(1))
            if n_pp + n_fl >= 2:
                st_l(obs_multi_steps, i, ld_l(obs_multi_steps, i) + wp.int64(1))
            if began_pp > 0:
                st_l(obs_pp_begun, i, ld_l(obs_pp_begun, i) + wp.int64(began_pp))
            if began_fl > 0:
                st_l(obs_fl_begun, i, ld_l(obs_fl_begun, i) + wp.int64(began_fl))

    @kernel
    def eval_forces(
        # Model:
        radius: wp.array(dtype=real),
        mass: wp.array(dtype=real),
        replica: wp.array(dtype=wp.int32),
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
        commit: int,
        K: int,
        # State in:
        x: wp.array(dtype=vec2),
        v: wp.array(dtype=vec2),
        w: wp.array(dtype=real),
        step: wp.array(dtype=wp.int64),
        nbr: wp.array(dtype=wp.int32),
        nbr_count: wp.array(dtype=wp.int32),
        max_nbr: int,
        # contacts (both buffers), in and out:
        c_partner: wp.array(dtype=wp.int32),
        c_ut: wp.array(dtype=real),
        c_count: wp.array(dtype=wp.int32),
        # outputs:
        f: wp.array(dtype=vec2),
        tau: wp.array(dtype=real),
        obs_pp_steps: wp.array(dtype=wp.int64),
        obs_fl_steps: wp.array(dtype=wp.int64),
        obs_multi_steps: wp.array(dtype=wp.int64),
        obs_pp_begun: wp.array(dtype=wp.int64),
        obs_fl_begun: wp.array(dtype=wp.int64),
        errors: wp.array(dtype=wp.int32),
    ):
        """Gather the contact forces and torques on disk i (eqs. 3.1-3.7) and carry u_t."""
        i = wp.tid()
        disk_forces(
            i, int(ld_l(step, 0) % wp.int64(2)),
            radius,
            mass,
            replica,
            rep_kn,
            rep_etan,
            rep_kt,
            rep_etat,
            rep_mu,
            L,
            Ly,
            floor_n,
            floor_spacing,
            floor_radius,
            floor_mass,
            dt,
            lead,
            commit,
            K,
            x,
            v,
            w,
            nbr,
            nbr_count,
            max_nbr,
            c_partner,
            c_ut,
            c_count,
            f,
            tau,
            obs_pp_steps,
            obs_fl_steps,
            obs_multi_steps,
            obs_pp_begun,
            obs_fl_begun,
            errors,
        )

    @kernel
    def contact_probe(
        n: vec2, delta: real, dv: vec2, spin_sum: real, m2: real,
        k_n: real, eta_n: real, k_t: real, eta_t: real, mu: real, ut: real, dt: real, lead: real,
        out_f: wp.array(dtype=vec2), out_s: wp.array(dtype=real),
    ):
        """One-thread wrapper around contact_law, for unit tests of the law itself."""
        fc, ft, ut_new = contact_law(n, delta, dv, spin_sum, m2, k_n, eta_n, k_t, eta_t, mu, ut, dt, lead)
        out_f[0] = fc
        out_s[0] = ft
        out_s[1] = ut_new

    # ------------------------------------------------------------ integration
    @func
    def accel(fi: vec2, inv_m: real, g: vec2):
        return fi * inv_m + g

    @func
    def energy(m: real, inertia: real, v: vec2, w: real):
        """Kinetic energy of one disk, eq. 6.4: m|v|^2/2 + I omega^2/2."""
        return real(0.5) * m * wp.dot(v, v) + real(0.5) * inertia * w * w

    @kernel
    def store_acceleration(
        f: wp.array(dtype=vec2),
        tau: wp.array(dtype=real),
        inv_mass: wp.array(dtype=real),
        inv_inertia: wp.array(dtype=real),
        replica: wp.array(dtype=wp.int32),
        rep_g: wp.array(dtype=vec2),
        # outputs
        a: wp.array(dtype=vec2),
        alpha: wp.array(dtype=real),
    ):
        i = wp.tid()
        st_v(a, i, accel(ld_v(f, i), ld_r(inv_mass, i), ld_v(rep_g, ld_i(replica, i))))
        if wp.static(SPIN):
            st_r(alpha, i, ld_r(tau, i) * ld_r(inv_inertia, i))

    @func
    def ab2_updated(fi: vec2, taui: real, inv_m: real, inv_i: real, g: vec2, xi: vec2, vi: vec2, wi: real,
                    ap: vec2, alp: real, dt: real, L: real, Ly: real):
        """One AB2 + trapezoid step of one disk: returns (x', v', omega', a_n, alpha_n)."""
        a = accel(fi, inv_m, g)
        al = taui * inv_i
        vn = vi + dt * (real(1.5) * a - real(0.5) * ap)
        wn = wi + dt * (real(1.5) * al - real(0.5) * alp)
        xn = wrap_position(xi + real(0.5) * dt * (vi + vn), L, Ly)
        return xn, vn, wn, a, al

    @kernel
    def ab2_update(
        f: wp.array(dtype=vec2),
        tau: wp.array(dtype=real),
        mass: wp.array(dtype=real),
        inertia: wp.array(dtype=real),
        inv_mass: wp.array(dtype=real),
        inv_inertia: wp.array(dtype=real),
        replica: wp.array(dtype=wp.int32),
        rep_g: wp.array(dtype=vec2),
        dt: real,
        L: real,
        Ly: real,
        half_skin: real,
        x_ref: wp.array(dtype=vec2),
        # State in/out:
        x: wp.array(dtype=vec2),
        v: wp.array(dtype=vec2),
        w: wp.array(dtype=real),
        a_prev: wp.array(dtype=vec2),
        alpha_prev: wp.array(dtype=real),
        obs_energy: wp.array(dtype=wp.float64),
        flag: wp.array(dtype=wp.int32),
        step: wp.array(dtype=wp.int64),
    ):
        """Second-order Adams-Bashforth for velocities, trapezoidal rule for positions (sec. 4.3):
        v' = v + dt (3 a_n - a_{n-1}) / 2,  x' = x + dt (v + v') / 2; the same for omega.
        The first step uses a_{-1} = a_0. Across the jump of the damping force at the start and
        end of a contact the two-step formula is first order: e_n is off by about dt eta_n per
        contact (0.7% at dt = tau_c/100, e_n = 0.7; see docs/design.md)."""
        i = wp.tid()
        xn, vn, wn, a, al = ab2_updated(ld_v(f, i), ld_r(tau, i), ld_r(inv_mass, i), ld_r(inv_inertia, i), ld_v(rep_g, ld_i(replica, i)), ld_v(x, i), ld_v(v, i),
                                        ld_r(w, i), a_prev[i], alpha_prev[i], dt, L, Ly)
        st_v(x, i, xn)
        moved(xn, ld_v(x_ref, i), L, Ly, half_skin, flag)
        st_v(v, i, vn)
        if wp.static(SPIN):
            st_r(w, i, wn)
        a_prev[i] = a
        if wp.static(SPIN):
            alpha_prev[i] = al
        st_d(obs_energy, i, ld_d(obs_energy, i) + wp.float64(energy(ld_r(mass, i), ld_r(inertia, i), vn, wn)))
        if i == 0:  # the step counter advances with the last kernel of the step
            st_l(step, 0, ld_l(step, 0) + wp.int64(1))

    # Gear and Verlet are written once as functions of one disk's values; the plain and the
    # fused kernels call the same functions, so fused and unfused steps are bit-identical.
    vec6 = wp.types.vector(length=6, dtype=real)

    @func
    def gear_coefs(dt: real):
        """The Gear step's constants (dt, dt^2/2, dt^3/6, dt^2/12, 5 dt/12, 1/dt), computed once
        per launch by the fused kernels instead of once per disk and step (the same expressions:
        the same bits)."""
        return vec6(dt, real(0.5) * dt * dt, dt * dt * dt / real(6.0), dt * dt / real(12.0),
                    real(5.0) * dt / real(12.0), real(1.0) / dt)

    @func
    def gear_predicted(xi: vec2, vi: vec2, ai: vec2, bi: vec2, wi: real, ali: real, bti: real, gc: vec6,
                       L: real, Ly: real):
        """Gear predictor (Taylor/Pascal triangle) for (x, v, a, b = da/dt) and (omega, alpha, alpha');
        gc = gear_coefs(dt)."""
        dt = gc[0]
        h2 = gc[1]
        h3 = gc[2]
        xp = wrap_position(xi + dt * vi + h2 * ai + h3 * bi, L, Ly)
        return xp, vi + dt * ai + h2 * bi, ai + dt * bi, wi + dt * ali + h2 * bti, ali + dt * bti

    @func
    def gear_corrected(fi: vec2, taui: real, inv_m: real, inv_i: real, g: vec2, xi: vec2, vi: vec2, ai: vec2,
                       bi: vec2, wi: real, ali: real, bti: real, gc: vec6, L: real, Ly: real):
        """Gear corrector, 4 values for a second-order equation (third order, section 6.1): with
        D = (a_c - a_p) dt^2/2 in scaled variables, r_k += c_k D, c = (1/6, 5/6, 1, 1/3);
        gc = gear_coefs(dt)."""
        ac = accel(fi, inv_m, g)
        da = ac - ai
        c1 = gc[4]
        inv_dt = gc[5]
        xc = wrap_position(xi + gc[3] * da, L, Ly)
        alc = taui * inv_i
        dal = alc - ali
        return xc, vi + c1 * da, ac, bi + da * inv_dt, wi + c1 * dal, alc, bti + dal * inv_dt

    @kernel
    def gear_predict(
        dt: real,
        L: real,
        Ly: real,
        half_skin: real,
        x_ref: wp.array(dtype=vec2),
        flag: wp.array(dtype=wp.int32),
        x: wp.array(dtype=vec2),
        v: wp.array(dtype=vec2),
        a: wp.array(dtype=vec2),
        b: wp.array(dtype=vec2),
        w: wp.array(dtype=real),
        alpha: wp.array(dtype=real),
        beta3: wp.array(dtype=real),
    ):
        i = wp.tid()
        xp, vp, ap, wpr, alp = gear_predicted(ld_v(x, i), ld_v(v, i), ld_v(a, i), ld_v(b, i), ld_r(w, i), ld_r(alpha, i), ld_r(beta3, i), gear_coefs(dt), L, Ly)
        st_v(x, i, xp)
        moved(xp, ld_v(x_ref, i), L, Ly, half_skin, flag)
        st_v(v, i, vp)
        st_v(a, i, ap)
        if wp.static(SPIN):
            st_r(w, i, wpr)
        if wp.static(SPIN):
            st_r(alpha, i, alp)

    @kernel
    def gear_correct(
        f: wp.array(dtype=vec2),
        tau: wp.array(dtype=real),
        mass: wp.array(dtype=real),
        inertia: wp.array(dtype=real),
        inv_mass: wp.array(dtype=real),
        inv_inertia: wp.array(dtype=real),
        replica: wp.array(dtype=wp.int32),
        rep_g: wp.array(dtype=vec2),
        dt: real,
        L: real,
        Ly: real,
        x: wp.array(dtype=vec2),
        v: wp.array(dtype=vec2),
        a: wp.array(dtype=vec2),
        b: wp.array(dtype=vec2),
        w: wp.array(dtype=real),
        alpha: wp.array(dtype=real),
        beta3: wp.array(dtype=real),
        obs_energy: wp.array(dtype=wp.float64),
        step: wp.array(dtype=wp.int64),
    ):
        i = wp.tid()
        gcoef = gear_coefs(dt)
        xc, vc, ac, bc, wc, alc, btc = gear_corrected(
            ld_v(f, i), ld_r(tau, i), ld_r(inv_mass, i), ld_r(inv_inertia, i), ld_v(rep_g, ld_i(replica, i)), ld_v(x, i), ld_v(v, i), ld_v(a, i), ld_v(b, i), ld_r(w, i), ld_r(alpha, i),
            ld_r(beta3, i), gcoef, L, Ly,
        )
        st_v(x, i, xc)
        st_v(v, i, vc)
        st_v(a, i, ac)
        st_v(b, i, bc)
        if wp.static(SPIN):
            st_r(w, i, wc)
        if wp.static(SPIN):
            st_r(alpha, i, alc)
        if wp.static(SPIN):
            st_r(beta3, i, btc)
        st_d(obs_energy, i, ld_d(obs_energy, i) + wp.float64(energy(ld_r(mass, i), ld_r(inertia, i), vc, wc)))
        if i == 0:  # the step counter advances with the last kernel of the step
            st_l(step, 0, ld_l(step, 0) + wp.int64(1))

    @kernel
    def gear_correct_predict(
        f: wp.array(dtype=vec2),
        tau: wp.array(dtype=real),
        mass: wp.array(dtype=real),
        inertia: wp.array(dtype=real),
        inv_mass: wp.array(dtype=real),
        inv_inertia: wp.array(dtype=real),
        replica: wp.array(dtype=wp.int32),
        rep_g: wp.array(dtype=vec2),
        dt: real,
        L: real,
        Ly: real,
        half_skin: real,
        x_ref: wp.array(dtype=vec2),
        flag: wp.array(dtype=wp.int32),
        x: wp.array(dtype=vec2),
        v: wp.array(dtype=vec2),
        a: wp.array(dtype=vec2),
        b: wp.array(dtype=vec2),
        w: wp.array(dtype=real),
        alpha: wp.array(dtype=real),
        beta3: wp.array(dtype=real),
        obs_energy: wp.array(dtype=wp.float64),
        step: wp.array(dtype=wp.int64),
    ):
        """gear_correct of this step followed by gear_predict of the next, in one pass."""
        i = wp.tid()
        gcoef = gear_coefs(dt)
        xc, vc, ac, bc, wc, alc, btc = gear_corrected(
            ld_v(f, i), ld_r(tau, i), ld_r(inv_mass, i), ld_r(inv_inertia, i), ld_v(rep_g, ld_i(replica, i)), ld_v(x, i), ld_v(v, i), ld_v(a, i), ld_v(b, i), ld_r(w, i), ld_r(alpha, i),
            ld_r(beta3, i), gcoef, L, Ly,
        )
        st_d(obs_energy, i, ld_d(obs_energy, i) + wp.float64(energy(ld_r(mass, i), ld_r(inertia, i), vc, wc)))
        xp, vp, ap, wpr, alp = gear_predicted(xc, vc, ac, bc, wc, alc, btc, gcoef, L, Ly)
        st_v(x, i, xp)
        moved(xp, ld_v(x_ref, i), L, Ly, half_skin, flag)
        st_v(v, i, vp)
        st_v(a, i, ap)
        st_v(b, i, bc)
        if wp.static(SPIN):
            st_r(w, i, wpr)
        if wp.static(SPIN):
            st_r(alpha, i, alp)
        if wp.static(SPIN):
            st_r(beta3, i, btc)
        if i == 0:  # the step counter advances with the last kernel of the step
            st_l(step, 0, ld_l(step, 0) + wp.int64(1))

    @func
    def verlet_half_kick(vi: vec2, wi: real, ai: vec2, ali: real, dt: real):
        return vi + real(0.5) * dt * ai, wi + real(0.5) * dt * ali

    @kernel
    def verlet_kick_drift(
        dt: real,
        L: real,
        Ly: real,
        half_skin: real,
        x_ref: wp.array(dtype=vec2),
        flag: wp.array(dtype=wp.int32),
        x: wp.array(dtype=vec2),
        v: wp.array(dtype=vec2),
        w: wp.array(dtype=real),
        a: wp.array(dtype=vec2),
        alpha: wp.array(dtype=real),
    ):
        """Velocity Verlet, first half: v += a dt/2, omega += alpha dt/2, x += v dt."""
        i = wp.tid()
        vh, wh = verlet_half_kick(ld_v(v, i), ld_r(w, i), ld_v(a, i), ld_r(alpha, i), dt)
        st_v(v, i, vh)
        if wp.static(SPIN):
            st_r(w, i, wh)
        xn = wrap_position(ld_v(x, i) + dt * vh, L, Ly)
        st_v(x, i, xn)
        moved(xn, ld_v(x_ref, i), L, Ly, half_skin, flag)

    @kernel
    def verlet_kick(
        f: wp.array(dtype=vec2),
        tau: wp.array(dtype=real),
        mass: wp.array(dtype=real),
        inertia: wp.array(dtype=real),
        inv_mass: wp.array(dtype=real),
        inv_inertia: wp.array(dtype=real),
        replica: wp.array(dtype=wp.int32),
        rep_g: wp.array(dtype=vec2),
        dt: real,
        v: wp.array(dtype=vec2),
        w: wp.array(dtype=real),
        a: wp.array(dtype=vec2),
        alpha: wp.array(dtype=real),
        obs_energy: wp.array(dtype=wp.float64),
        step: wp.array(dtype=wp.int64),
    ):
        """Velocity Verlet, second half with the forces at the new positions (and half-step
        velocities, as usual in DEM): v += a' dt/2, omega += alpha' dt/2."""
        i = wp.tid()
        an = accel(ld_v(f, i), ld_r(inv_mass, i), ld_v(rep_g, ld_i(replica, i)))
        aln = ld_r(tau, i) * ld_r(inv_inertia, i)
        vn, wn = verlet_half_kick(ld_v(v, i), ld_r(w, i), an, aln, dt)
        st_v(v, i, vn)
        if wp.static(SPIN):
            st_r(w, i, wn)
        st_v(a, i, an)
        if wp.static(SPIN):
            st_r(alpha, i, aln)
        st_d(obs_energy, i, ld_d(obs_energy, i) + wp.float64(energy(ld_r(mass, i), ld_r(inertia, i), vn, wn)))
        if i == 0:  # the step counter advances with the last kernel of the step
            st_l(step, 0, ld_l(step, 0) + wp.int64(1))

    @kernel
    def verlet_kick_kick_drift(
        f: wp.array(dtype=vec2),
        tau: wp.array(dtype=real),
        mass: wp.array(dtype=real),
        inertia: wp.array(dtype=real),
        inv_mass: wp.array(dtype=real),
        inv_inertia: wp.array(dtype=real),
        replica: wp.array(dtype=wp.int32),
        rep_g: wp.array(dtype=vec2),
        dt: real,
        L: real,
        Ly: real,
        half_skin: real,
        x_ref: wp.array(dtype=vec2),
        flag: wp.array(dtype=wp.int32),
        x: wp.array(dtype=vec2),
        v: wp.array(dtype=vec2),
        w: wp.array(dtype=real),
        a: wp.array(dtype=vec2),
        alpha: wp.array(dtype=real),
        obs_energy: wp.array(dtype=wp.float64),
        step: wp.array(dtype=wp.int64),
    ):
        """verlet_kick of this step followed by verlet_kick_drift of the next, in one pass."""
        i = wp.tid()
        an = accel(ld_v(f, i), ld_r(inv_mass, i), ld_v(rep_g, ld_i(replica, i)))
        aln = ld_r(tau, i) * ld_r(inv_inertia, i)
        vn, wn = verlet_half_kick(ld_v(v, i), ld_r(w, i), an, aln, dt)
        st_v(a, i, an)
        if wp.static(SPIN):
            st_r(alpha, i, aln)
        st_d(obs_energy, i, ld_d(obs_energy, i) + wp.float64(energy(ld_r(mass, i), ld_r(inertia, i), vn, wn)))
        vh, wh = verlet_half_kick(vn, wn, an, aln, dt)
        st_v(v, i, vh)
        if wp.static(SPIN):
            st_r(w, i, wh)
        xn = wrap_position(ld_v(x, i) + dt * vh, L, Ly)
        st_v(x, i, xn)
        moved(xn, ld_v(x_ref, i), L, Ly, half_skin, flag)
        if i == 0:  # the step counter advances with the last kernel of the step
            st_l(step, 0, ld_l(step, 0) + wp.int64(1))

    @kernel
    def health_check(
        x: wp.array(dtype=vec2),
        v: wp.array(dtype=vec2),
        w: wp.array(dtype=real),
        radius: wp.array(dtype=real),
        max_step: real,
        dt: real,
        check_floor: int,
        errors: wp.array(dtype=wp.int32),
    ):
        """Per-block checks: non-finite state, a disk moving more than max_step per step, a disk
        whose centre went below the floor."""
        i = wp.tid()
        p = x[i]
        u = v[i]
        s = p[0] + p[1] + u[0] + u[1] + w[i]
        if not wp.isfinite(s):
            wp.atomic_add(errors, ERR_NONFINITE, 1)
            errors[N_ERRORS + ERR_NONFINITE] = i
            return
        if wp.length(u) * dt > max_step:
            wp.atomic_add(errors, ERR_TOO_FAST, 1)
            errors[N_ERRORS + ERR_TOO_FAST] = i
        if check_floor != 0:
            if p[1] < real(0.0):
                wp.atomic_add(errors, ERR_BELOW_FLOOR, 1)
                errors[N_ERRORS + ERR_BELOW_FLOOR] = i

    @kernel
    def kinetic_energy(
        mass: wp.array(dtype=real),
        inertia: wp.array(dtype=real),
        v: wp.array(dtype=vec2),
        w: wp.array(dtype=real),
        out: wp.array(dtype=wp.float64),
    ):
        i = wp.tid()
        out[i] = wp.float64(energy(mass[i], inertia[i], v[i], w[i]))

    return KernelSet(
        real=real,
        vec2=vec2,
        check_displacement=check_displacement,
        clear_cells=clear_cells,
        bin_particles=bin_particles,
        build_neighbors=build_neighbors,
        finish_rebuild=finish_rebuild,
        eval_forces=eval_forces,
        store_acceleration=store_acceleration,
        ab2_update=ab2_update,
        gear_predict=gear_predict,
        gear_correct=gear_correct,
        gear_correct_predict=gear_correct_predict,
        verlet_kick_kick_drift=verlet_kick_kick_drift,
        verlet_kick_drift=verlet_kick_drift,
        verlet_kick=verlet_kick,
        health_check=health_check,
        kinetic_energy=kinetic_energy,
        contact_probe=contact_probe,
        funcs=dict(
            min_image=min_image, wrap_position=wrap_position, disk_forces=disk_forces, contact_sum=contact_sum,
            accel=accel, energy=energy,
            gear_predicted=gear_predicted, gear_corrected=gear_corrected, gear_coefs=gear_coefs,
            verlet_half_kick=verlet_half_kick,
            ab2_updated=ab2_updated,
        ),
    )


# ---------------------------------------------------------------------------------------------
# Fused per-system kernels: many steps in one launch (issue 4).
#
# One thread block per replica (system), B lanes; lane l owns disks start + l, start + l + B, ...
# Each step is two phases separated by block barriers:
#     forces of my disks (reads every disk's predicted x, v, w of the replica; writes my f,
#     tau, contact slots and counters)                                          | barrier
#     integrator update of my disks (writes my x, v, w, ...; flags a rebuild)  | barrier
# so no lane reads a position while another writes it. The Verlet list of a replica is rebuilt
# inside the kernel, by all-pairs search within the replica (O(N^2 / B) per rebuild: meant for
# systems of up to a few hundred disks per block, rebuilt every ~1e2 steps), when one of its
# disks moved more than skin/2. The request is the step number at which the rebuild is due,
# stored per replica in one of two slots by the due step's parity (int64, monotonic), so it
# needs no reset and no extra barrier; a value left from an earlier launch can only ask for a
# step that has passed. (Two slots let the lane kernel below, with one barrier per step, write
# the next step's request while slower lanes still read this step's.)
# On the CPU a launch is serial, so B = 1 (one lane does a whole replica, no barriers needed).
# The replica's disks must be contiguous (Scene.stack lays them out so).
# ---------------------------------------------------------------------------------------------


@wp.func_native(
    """
#if defined(__CUDA_ARCH__)
__syncthreads();
#endif
"""
)
def block_sync():
    """__syncthreads() on CUDA (global-memory writes before it are visible to the block after
    it); nothing on the CPU, where one lane runs a whole replica."""
    ...


#: polls of the grid barrier's counter before it gives up (~0.3-1 us a poll: minutes); a barrier
#: that times out flags ERR_BARRIER and lets its block go on, and every later barrier of the
#: launch stops waiting once it sees the flag, so such a launch ends in seconds, not hours
GRID_BARRIER_POLLS = 1 << 28


@wp.func_native(
    """
#if defined(__CUDA_ARCH__)
__syncthreads();
if (threadIdx.x == 0) {
    // arrive: one atomic per block on a 64-bit counter. Every launch of the grid kernel runs
    // whole barriers of nblocks arrivals from 0 (lane_finish resets it), so this barrier
    // completes when the counter reaches the next multiple of nblocks above old.
    unsigned long long* c = (unsigned long long*)bar.data;
    __threadfence();  // release: this block's writes (ordered before by __syncthreads) first
    unsigned long long nb = (unsigned long long)nblocks;
    unsigned long long old = atomicAdd(c, 1ull);
    unsigned long long target = (old / nb + 1ull) * nb;
    long long polls = 0;
    while (*((volatile unsigned long long*)c) < target) {
        ++polls;
        // a barrier that timed out in this launch (any block): stop waiting at every later one,
        // so the launch ends in seconds (the counter still gets every block's arrivals)
        if ((polls & 1023) == 0 && *((volatile int*)(errors.data + @ERR@)) != 0) break;
        if (polls > (long long)max_polls) {
            atomicAdd(errors.data + @ERR@, 1);
            errors.data[@NERR@ + @ERR@] = (int)blockIdx.x;
            break;
        }
    }
    __threadfence();  // acquire: the other blocks' writes are seen after this (the CG pattern)
}
__syncthreads();
#endif
""".replace("@ERR@", str(ERR_BARRIER)).replace("@NERR@", str(N_ERRORS))
)
def grid_sync(bar: wp.array(dtype=wp.int64), nblocks: int, max_polls: int, errors: wp.array(dtype=wp.int32)):
    """A barrier over all thread blocks of a launch (CUDA; nothing on the CPU, where the engine
    launches the grid kernel one step at a time). Needs every block resident at once: the engine
    launches at most one block per SM. A timeout flags ERR_BARRIER with the block's index."""
    ...


# grid_sync's counter protocol with release/acquire operations instead of the two full fences
# (the arrival an acq_rel atomic, the polls acquire loads), as thread 0 of a block runs it; the
# two barriers below fill in what a block adds (@ADD@), which bits count arrivals (@LOW@) and
# what it does once every block has arrived (@DONE@)
_ACQREL_ARRIVE_AND_WAIT = """
    unsigned long long* c = (unsigned long long*)bar.data;
    unsigned long long nb = (unsigned long long)nblocks;
    unsigned long long add = @ADD@, old, now;
#if __CUDA_ARCH__ >= 700
    asm volatile("atom.acq_rel.gpu.global.add.u64 %0, [%1], %2;" : "=l"(old) : "l"(c), "l"(add) : "memory");
#else
    __threadfence();  // (before sm_70: no acquire/release operations, grid_sync's fences)
    old = atomicAdd(c, add);
#endif
    unsigned long long target = ((old & (@LOW@)) / nb + 1ull) * nb;
    long long polls = 0;
    do {
#if __CUDA_ARCH__ >= 700
        asm volatile("ld.acquire.gpu.global.u64 %0, [%1];" : "=l"(now) : "l"(c) : "memory");
#else
        now = *((volatile unsigned long long*)c);
#endif
        if ((now & (@LOW@)) >= target) {
            @DONE@
            break;
        }
        ++polls;
        if ((polls & 1023) == 0 && *((volatile int*)(errors.data + @ERR@)) != 0) break;  // (see grid_sync)
        if (polls > (long long)max_polls) {
            atomicAdd(errors.data + @ERR@, 1);
            errors.data[@NERR@ + @ERR@] = (int)blockIdx.x;
            break;
        }
    } while (true);
#if __CUDA_ARCH__ < 700
    __threadfence();
#endif
""".replace("@ERR@", str(ERR_BARRIER)).replace("@NERR@", str(N_ERRORS))


@wp.func_native(
    """
#if defined(__CUDA_ARCH__)
__syncthreads();
if (threadIdx.x == 0) {
"""
    + _ACQREL_ARRIVE_AND_WAIT.replace("@ADD@", "1ull").replace("@LOW@", "~0ull").replace("@DONE@", "")
    + """
}
__syncthreads();
#endif
"""
)
def grid_sync_acqrel(bar: wp.array(dtype=wp.int64), nblocks: int, max_polls: int,
                     errors: wp.array(dtype=wp.int32)):
    """:func:`grid_sync` with release/acquire PTX operations in place of ``__threadfence()``."""
    ...


@wp.func_native(
    """
#if defined(__CUDA_ARCH__)
// grid_sync_acqrel's protocol on a counter whose low 40 bits count arrivals and whose high 24
// bits count arrivals of blocks with a rebuild request (any lane's req != 0) this step
__shared__ int s_hint;
__shared__ unsigned long long s_prev;
int any = __syncthreads_or(req);
if (threadIdx.x == 0) {
    int hint = 1;
"""
    + _ACQREL_ARRIVE_AND_WAIT.replace("@ADD@", "any ? 1ull + (1ull << 40) : 1ull").replace(
        "@LOW@", "(1ull << 40) - 1ull").replace(
        "@DONE@",
        # every arrival of this step lies after this block's previous arrival (s_prev, the
        # counter just after it) and is counted in now: no new request bits between the two, no
        # request this step (bits of the neighbouring steps can only make the hint a false alarm)
        "if (first == 0) hint = (((now >> 40) - (s_prev >> 40)) & 0xffffffull) != 0ull;")
    + """
    s_prev = old + add;  // (this block's own arrival is inside the window it closes: not in the next)
    s_hint = hint;
}
__syncthreads();
return s_hint;
#else
return 1;
#endif
"""
)
def grid_sync_hint(bar: wp.array(dtype=wp.int64), nblocks: int, max_polls: int, errors: wp.array(dtype=wp.int32),
                   req: int, first: int) -> int:
    """:func:`grid_sync_acqrel` that also tells whether any lane of the launch passed
    ``req != 0`` to this barrier: 0 only if none did (1 may be a false alarm; always 1 at the
    ``first`` barrier of a launch, after a timeout, and on the CPU). The grid kernel passes its
    lanes' rebuild requests, so that a step without one starts on its forces without first
    reading the replica's rebuild flag (a load from L2 that the rest of the step waited for).
    The counter's low 40 bits count arrivals, its high 24 bits the arrivals of blocks with a
    request; the engine resets it after every launch (lane_finish)."""
    ...


@wp.func_native(
    """
#if defined(__CUDA_ARCH__) && (__CUDA_ARCH__ >= 900)
asm volatile("barrier.cluster.arrive.release.aligned;" ::: "memory");
asm volatile("barrier.cluster.wait.acquire.aligned;" ::: "memory");
#elif defined(__CUDA_ARCH__)
__trap();  // no clusters before sm_90 (the engine never picks this barrier there): stop loudly
#endif
"""
)
def cluster_sync():
    """The hardware barrier of a thread-block cluster (sm_90+, PTX ``barrier.cluster`` with
    release/acquire semantics): every thread of every block of the cluster. A grid kernel whose
    launch is one cluster (``cluster_dim`` = its block count, at most
    :data:`GRID_CLUSTER_MAX`) uses it as its grid barrier, in place of the counter in global
    memory. Nothing on the CPU."""
    ...


#: the most blocks of a one-cluster grid launch (8: CUDA's portable cluster size)
GRID_CLUSTER_MAX = 8

#: the grid kernel's barrier implementations (Simulation.GRID_BARRIER picks one); "hint" is
#: grid_sync_hint, the acquire/release barrier that also carries the rebuild requests;
#: "cluster" is cluster_sync, for launches of one thread-block cluster
GRID_BARRIERS = {"fence": grid_sync, "acqrel": grid_sync_acqrel}
GRID_BARRIER_KINDS = ("fence", "acqrel", "hint", "cluster")


@dataclasses.dataclass(frozen=True)
class FusedSet:
    steps: object  # the fused kernel: launched dim = (n_replicas, B), block_dim = B
    finish: object  # advances the step counter and clears the global rebuild flag


def get_fused(precision: str, tangential: bool, floor: str, sliding: str, integrator: str,
              native: bool = False) -> FusedSet:
    """See :func:`_get_fused` (one cache entry per configuration however the call spells it)."""
    return _get_fused(precision, bool(tangential), floor, sliding, integrator, bool(native))


@functools.cache
def _get_fused(precision: str, tangential: bool, floor: str, sliding: str, integrator: str,
               native: bool) -> FusedSet:
    """The fused multi-step kernel of one physics configuration and integrator (cached).

    Bit-for-bit the arithmetic of the per-disk kernels (the same wp.funcs), so with the same
    Verlet list a fused block gives the same trajectory as the graph of per-disk kernels; the
    list itself is rebuilt here by an all-pairs search, which orders neighbours differently than
    the cell list (sums then differ in the last bits).
    """
    if integrator not in ("ab2", "gear3", "verlet"):
        raise ValueError(f"integrator = {integrator!r}: allowed 'ab2', 'gear3', 'verlet'")
    ks = get_kernels(precision, tangential, floor, sliding)
    real, vec2 = ks.real, ks.vec2
    F = ks.funcs
    min_image, wrap_position, disk_forces = F["min_image"], F["wrap_position"], F["disk_forces"]
    accel, energy = F["accel"], F["energy"]
    gear_predicted, gear_corrected, verlet_half_kick = F["gear_predicted"], F["gear_corrected"], F["verlet_half_kick"]
    gear_coefs = F["gear_coefs"]
    acc = accessors(precision)
    ld_v, ld_r, ld_i, ld_l, ld_d = acc["ld_v"], acc["ld_r"], acc["ld_i"], acc["ld_l"], acc["ld_d"]
    st_v, st_r, st_i, st_l, st_d = acc["st_v"], acc["st_r"], acc["st_i"], acc["st_l"], acc["st_d"]
    ab2_updated = F["ab2_updated"]
    NATIVE = bool(native)
    GEAR = integrator == "gear3"
    SPIN = bool(tangential)  # as in get_kernels: no torque without the tangential force
    AB2 = integrator == "ab2"
    if NATIVE:
        from . import native as nat  # (imports this module's constants)

        integrate_native = nat.integrator_block(precision, integrator, SPIN)
        rebuild_native = nat.rebuild_block(precision)
        touches = nat.contact_candidate(precision, floor)
    else:
        integrate_native = rebuild_native = touches = None  # (in wp.static(NATIVE) branches only)
    VERLET = integrator == "verlet"
    tag = f"{precision}_{'t' if tangential else 'n'}_{floor}_{sliding}_{integrator}{'_native' if NATIVE else ''}"
    mod = f"warpgran_fused_{tag}"
    kernel = functools.partial(wp.kernel, module=mod, enable_backward=False)
    func = functools.partial(wp.func, module=mod)

    @func
    def request_rebuild(p: vec2, p_ref: vec2, L: real, Ly: real, half_skin: real,
                        rep_flag: wp.array(dtype=wp.int64), rep: int, due: wp.int64):
        d = min_image(p - p_ref, L, Ly)
        if wp.dot(d, d) > half_skin * half_skin:
            st_l(rep_flag, 2 * rep + int(due % wp.int64(2)), due)

    @func
    def rebuild_disk(i: int, lo: int, hi: int, x: wp.array(dtype=vec2), radius: wp.array(dtype=real),
                     L: real, Ly: real, skin: real, max_nbr: int, nbr: wp.array(dtype=wp.int32),
                     nbr_count: wp.array(dtype=wp.int32), x_ref: wp.array(dtype=vec2),
                     errors: wp.array(dtype=wp.int32)):
        """Verlet list of disk i: every disk j of its replica with |r_ij| < r_i + r_j + skin."""
        p = ld_v(x, i)
        ri = ld_r(radius, i)
        count = int(0)
        for j in range(lo, hi):
            if j != i:
                d = min_image(p - ld_v(x, j), L, Ly)
                rl = ri + ld_r(radius, j) + skin
                if wp.dot(d, d) < rl * rl:
                    if count < max_nbr:
                        st_i(nbr, i * max_nbr + count, j)
                    count += 1
        if count > max_nbr:
            wp.atomic_add(errors, ERR_NEIGHBOR_OVERFLOW, 1)
            errors[N_ERRORS + ERR_NEIGHBOR_OVERFLOW] = i
            count = max_nbr
        st_i(nbr_count, i, count)
        st_v(x_ref, i, p)

    @kernel
    def fused_steps(
        nsteps: int,
        B: int,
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
        scratch: wp.array(dtype=wp.int32),
    ):
        """``nsteps`` steps of replica ``rep`` (the same sequence as Simulation._launch_steps):
        Gear: predict (first step), then per step [rebuild?] forces, correct (+ predict of the
        next step unless last); AB2: [rebuild?] forces, update; Verlet: kick-drift (first),
        then [rebuild?] forces, kick (+ kick-drift unless last)."""
        rep, lane = wp.tid()
        if ld_i(active, rep) == 0:
            return
        lo = ld_i(rep_start, rep)
        hi = ld_i(rep_start, rep + 1)
        step0 = ld_l(step, 0)
        pending = global_flag[0]  # a rebuild asked for by the per-disk kernels (or the host)
        half_skin = real(0.5) * skin
        g = ld_v(rep_g, rep)
        gcoef = gear_coefs(dt)  # once per launch, not per disk and step
        n_all = x.shape[0]
        for s in range(nsteps):
            gstep = step0 + wp.int64(s)
            par = int(gstep % wp.int64(2))
            if s == 0:
                if wp.static(GEAR):
                    for i in range(lo + lane, hi, B):
                        xp, vp, ap, wpr, alp = gear_predicted(ld_v(x, i), ld_v(v, i), ld_v(a, i), ld_v(b, i), ld_r(w, i), ld_r(alpha, i), ld_r(beta3, i), gcoef,
                                                              L, Ly)
                        st_v(x, i, xp)
                        request_rebuild(xp, ld_v(x_ref, i), L, Ly, half_skin, rep_flag, rep, gstep)
                        st_v(v, i, vp)
                        st_v(a, i, ap)
                        if wp.static(SPIN):
                            st_r(w, i, wpr)
                        if wp.static(SPIN):
                            st_r(alpha, i, alp)
                    block_sync()
                if wp.static(VERLET):
                    for i in range(lo + lane, hi, B):
                        vh, wh = verlet_half_kick(ld_v(v, i), ld_r(w, i), ld_v(a, i), ld_r(alpha, i), dt)
                        st_v(v, i, vh)
                        if wp.static(SPIN):
                            st_r(w, i, wh)
                        xn = wrap_position(ld_v(x, i) + dt * vh, L, Ly)
                        st_v(x, i, xn)
                        request_rebuild(xn, ld_v(x_ref, i), L, Ly, half_skin, rep_flag, rep, gstep)
                    block_sync()
            # every lane reads the request after the barrier that ended the last position writes,
            # and the next write comes after the force barrier below: all lanes agree
            if ld_l(rep_flag, 2 * rep + par) == gstep or (s == 0 and pending != 0):
                if wp.static(NATIVE):
                    rebuild_native(lo, hi, x, radius, L, Ly, skin, max_nbr, nbr, nbr_count, x_ref, errors, scratch)
                else:
                    for i in range(lo + lane, hi, B):
                        rebuild_disk(i, lo, hi, x, radius, L, Ly, skin, max_nbr, nbr, nbr_count, x_ref, errors)
                if lane == 0:
                    wp.atomic_add(n_builds, 0, wp.int64(1))
                # no barrier: a lane's forces read only its own disks' lists
            for i in range(lo + lane, hi, B):
                if wp.static(NATIVE):
                    # a disk that touches nothing: contact_sum's result for it, without its set-up
                    if touches(i, x, radius, nbr, nbr_count, max_nbr, L, Ly, floor_radius) == 0:
                        st_v(f, i, vec2(real(0.0), real(0.0)))
                        st_r(tau, i, real(0.0))
                        st_i(c_count, (1 - par) * n_all + i, 0)
                        continue
                disk_forces(
                    i, par, radius, mass, replica, rep_kn, rep_etan, rep_kt, rep_etat, rep_mu, L, Ly,
                    floor_n, floor_spacing, floor_radius, floor_mass, dt, lead, 1, K, x, v, w, nbr, nbr_count,
                    max_nbr, c_partner, c_ut, c_count, f, tau, obs_pp_steps, obs_fl_steps, obs_multi_steps,
                    obs_pp_begun, obs_fl_begun, errors,
                )
            block_sync()
            last = s == nsteps - 1
            due = gstep + wp.int64(1)
            if wp.static(NATIVE):
                # the integrator pass as one native loop over the replica's disks (vectorised on the CPU)
                lastflag = 0
                if last:
                    lastflag = 1
                far = int(0)
                if wp.static(GEAR):
                    far = integrate_native(lo, hi, lastflag, f, tau, inv_mass, inv_inertia, mass, inertia, g,
                                           gcoef, L, Ly, half_skin, x, v, a, b, w, alpha, beta3, x_ref, obs_energy)
                else:
                    far = integrate_native(lo, hi, lastflag, f, tau, inv_mass, inv_inertia, mass, inertia, g,
                                           dt, L, Ly, half_skin, x, v, a, w, alpha, x_ref, obs_energy)
                if far != 0:  # (the value each disk's request_rebuild would store)
                    st_l(rep_flag, 2 * rep + int(due % wp.int64(2)), due)
            else:
                for i in range(lo + lane, hi, B):
                    if wp.static(GEAR):
                        xc, vc, ac, bc, wc, alc, btc = gear_corrected(
                            ld_v(f, i), ld_r(tau, i), ld_r(inv_mass, i), ld_r(inv_inertia, i), g, ld_v(x, i), ld_v(v, i), ld_v(a, i), ld_v(b, i), ld_r(w, i), ld_r(alpha, i),
                            ld_r(beta3, i), gcoef, L, Ly,
                        )
                        st_d(obs_energy, i, ld_d(obs_energy, i) + wp.float64(energy(ld_r(mass, i), ld_r(inertia, i), vc, wc)))
                        if last:
                            st_v(x, i, xc)
                            st_v(v, i, vc)
                            st_v(a, i, ac)
                            if wp.static(SPIN):
                                st_r(w, i, wc)
                            if wp.static(SPIN):
                                st_r(alpha, i, alc)
                        else:
                            xp, vp, ap, wpr, alp = gear_predicted(xc, vc, ac, bc, wc, alc, btc, gcoef, L, Ly)
                            st_v(x, i, xp)
                            request_rebuild(xp, ld_v(x_ref, i), L, Ly, half_skin, rep_flag, rep, due)
                            st_v(v, i, vp)
                            st_v(a, i, ap)
                            if wp.static(SPIN):
                                st_r(w, i, wpr)
                            if wp.static(SPIN):
                                st_r(alpha, i, alp)
                        st_v(b, i, bc)
                        if wp.static(SPIN):
                            st_r(beta3, i, btc)
                    if wp.static(AB2):
                        xn, vn, wn, an, al = ab2_updated(ld_v(f, i), ld_r(tau, i), ld_r(inv_mass, i), ld_r(inv_inertia, i), g, ld_v(x, i), ld_v(v, i), ld_r(w, i),
                                                         ld_v(a, i), ld_r(alpha, i), dt, L, Ly)
                        st_v(x, i, xn)
                        request_rebuild(xn, ld_v(x_ref, i), L, Ly, half_skin, rep_flag, rep, due)
                        st_v(v, i, vn)
                        if wp.static(SPIN):
                            st_r(w, i, wn)
                        st_v(a, i, an)
                        if wp.static(SPIN):
                            st_r(alpha, i, al)
                        st_d(obs_energy, i, ld_d(obs_energy, i) + wp.float64(energy(ld_r(mass, i), ld_r(inertia, i), vn, wn)))
                    if wp.static(VERLET):
                        an = accel(ld_v(f, i), ld_r(inv_mass, i), g)
                        aln = ld_r(tau, i) * ld_r(inv_inertia, i)
                        vn, wn = verlet_half_kick(ld_v(v, i), ld_r(w, i), an, aln, dt)
                        st_v(a, i, an)
                        if wp.static(SPIN):
                            st_r(alpha, i, aln)
                        st_d(obs_energy, i, ld_d(obs_energy, i) + wp.float64(energy(ld_r(mass, i), ld_r(inertia, i), vn, wn)))
                        if last:
                            st_v(v, i, vn)
                            if wp.static(SPIN):
                                st_r(w, i, wn)
                        else:
                            vh, wh = verlet_half_kick(vn, wn, an, aln, dt)
                            st_v(v, i, vh)
                            if wp.static(SPIN):
                                st_r(w, i, wh)
                            xn = wrap_position(ld_v(x, i) + dt * vh, L, Ly)
                            st_v(x, i, xn)
                            request_rebuild(xn, ld_v(x_ref, i), L, Ly, half_skin, rep_flag, rep, due)
            block_sync()

    @kernel
    def fused_finish(nsteps: int, step: wp.array(dtype=wp.int64), global_flag: wp.array(dtype=wp.int32)):
        step[0] = step[0] + wp.int64(nsteps)
        global_flag[0] = 0

    return FusedSet(steps=fused_steps, finish=fused_finish)


# ---------------------------------------------------------------------------------------------
# Lane-per-disk fused kernels (CUDA): one thread per disk, its state in registers for a whole
# block of steps. A thread block holds whole replicas (several small ones, packed by the host:
# ``blk_start`` lists each block's first disk); lane l of block b owns disk blk_start[b] + l.
# What a partner needs (x, v, omega at the force evaluation) is published to a double buffer
# ``pub_*`` indexed by the step's parity: step s reads buffer s % 2 and writes s + 1's into the
# other, so one barrier per step suffices (the loop-fused kernel above needs two). The step's
# force sum, the integrator and the rebuild test all run on registers; per step a lane touches
# global memory only for its partners' published state and its own list and contact slots.
# A prologue kernel (one thread per disk) does the first predictor / half kick of a launch and
# publishes it, so the steps kernel starts from a complete buffer.
# On the CPU (serial launch) the steps kernel is exact only one step per launch: the engine
# uses it there for tests only (``Simulation(fused="lane")`` launches it step by step).
# ---------------------------------------------------------------------------------------------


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
    real, vec2 = ks.real, ks.vec2
    F = ks.funcs
    min_image, wrap_position, contact_sum = F["min_image"], F["wrap_position"], F["contact_sum"]
    accel, energy = F["accel"], F["energy"]
    gear_predicted, gear_corrected, verlet_half_kick = F["gear_predicted"], F["gear_corrected"], F["verlet_half_kick"]
    gear_coefs = F["gear_coefs"]
    ab2_updated = F["ab2_updated"]
    prefetch_i = prefetch_i32
    prefetch_r = prefetch_f64 if precision == "float64" else prefetch_f32
    GEAR = integrator == "gear3"
    SPIN = bool(tangential)
    AB2 = integrator == "ab2"
    VERLET = integrator == "verlet"
    BLOCK = int(block)
    ERR_NBR = ERR_NEIGHBOR_OVERFLOW
    GRID = bool(grid)
    if barrier not in GRID_BARRIER_KINDS:
        raise ValueError(f"barrier = {barrier!r}: allowed {list(GRID_BARRIER_KINDS)}")
    HINT = barrier == "hint"
    CLUSTER = barrier == "cluster"
    CL = int(cluster)
    if CLUSTER and not (GRID and 1 <= CL <= GRID_CLUSTER_MAX):
        raise ValueError(f"cluster = {cluster}: the cluster barrier needs grid = True and 1 ... {GRID_CLUSTER_MAX} blocks")
    gsync = GRID_BARRIERS.get(barrier, grid_sync_acqrel)
    gtag = (f"_grid_{barrier}" + (f"{CL}" if CLUSTER else "")) if GRID else ""
    tag = f"{precision}_{'t' if tangential else 'n'}_{floor}_{sliding}_{integrator}_b{BLOCK}{gtag}"
    mod = f"warpgran_lanes_{tag}"
    max_polls = GRID_BARRIER_POLLS
    # every kernel of the module is launched with block_dim = BLOCK: each needs the bound (a
    # prologue compiled without it took more than 64 registers and a 1024-thread launch failed)
    kernel = functools.partial(wp.kernel, module=mod, enable_backward=False, launch_bounds=BLOCK)
    func = functools.partial(wp.func, module=mod)

    @func
    def request(p: vec2, p_ref: vec2, L: real, Ly: real, half_skin: real,
                rep_flag: wp.array(dtype=wp.int64), rep: int, due: wp.int64):
        """Ask for a list rebuild of the replica at step ``due`` if the disk moved more than
        skin/2 since its list was built; returns 1 if it asked."""
        d = min_image(p - p_ref, L, Ly)
        if wp.dot(d, d) > half_skin * half_skin:
            rep_flag[2 * rep + int(due % wp.int64(2))] = due
            return 1
        return 0

    @func
    def rebuild_lane(i: int, p: vec2, ri: real, lo: int, hi: int, pub_x: wp.array(dtype=vec2), base: int,
                     radius: wp.array(dtype=real), L: real, Ly: real, skin: real, max_nbr: int,
                     nbr: wp.array(dtype=wp.int32), nbr_count: wp.array(dtype=wp.int32),
                     errors: wp.array(dtype=wp.int32)):
        """Verlet list of disk i (at p) from its replica's published positions (all pairs, in
        the order of the loop-fused kernel's native rebuild, native.rebuild_block); returns its
        length."""
        count = int(0)
        for j in range(lo, hi):
            if j != i:
                d = min_image(p - pub_x[base + j], L, Ly)
                rl = ri + radius[j] + skin
                if wp.dot(d, d) < rl * rl:
                    if count < max_nbr:
                        nbr[i * max_nbr + count] = j
                    count += 1
        if count > max_nbr:
            wp.atomic_add(errors, ERR_NBR, 1)
            errors[N_ERRORS + ERR_NBR] = i
            count = max_nbr
        nbr_count[i] = count
        return count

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
            request(xp, x_ref[i], L, Ly, half, rep_flag, rep, gstep)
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
            request(xn, x_ref[i], L, Ly, half, rep_flag, rep, gstep)
        pub_x[base + i] = x[i]
        pub_v[base + i] = v[i]
        pub_w[base + i] = w[i]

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
            i = blk_start[blk]  # an idle lane: valid index, never used for work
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
                if n_pp > 0:
                    acc_pp = acc_pp + wp.int64(1)
                if n_fl > 0:
                    acc_fl = acc_fl + wp.int64(1)
                if n_pp + n_fl >= 2:
                    acc_multi = acc_multi + wp.int64(1)
                if b_pp > 0:
                    acc_bpp = acc_bpp + wp.int64(b_pp)
                if b_fl > 0:
                    acc_bfl = acc_bfl + wp.int64(b_fl)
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
                        req = request(xp, xref, L, Ly, half_skin, rep_flag, rep, due)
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
                    req = request(xn, xref, L, Ly, half_skin, rep_flag, rep, due)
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
                        req = request(xi, xref, L, Ly, half_skin, rep_flag, rep, due)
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

    @kernel
    def lane_finish(nsteps: int, step: wp.array(dtype=wp.int64), global_flag: wp.array(dtype=wp.int32),
                    bar: wp.array(dtype=wp.int64)):
        step[0] = step[0] + wp.int64(nsteps)
        global_flag[0] = 0
        bar[0] = wp.int64(0)  # the grid barrier's counter starts every launch at 0

    return LaneSet(prologue=lane_prologue, steps=lane_steps, finish=lane_finish, block=BLOCK, module=mod)
