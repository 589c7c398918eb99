"""LAMMPS reference runs of warpgran's 2D scenes (speed baseline + physics cross-check).

Runs the *same* 2D soft-disk scene in LAMMPS (GRANULAR package,
``pair_style gran/hooke/history``) so that the warpgran benchmark can print
warpgran / LAMMPS speed ratios in a single run.  Only numpy and the standard
library are used; the module imports fine without LAMMPS installed, and the
functions that need the binary raise ``RuntimeError`` naming the missing
binary and the install command (``apt-get install -y lammps``).

Conventions (thesis units: largest diameter = its mass = g = 1)
---------------------------------------------------------------
Thesis contact law between disks i, j with reduced mass M = m_i m_j/(m_i+m_j)::

    F_n = 2M k_n Delta - 2M eta_n v_n
    h   = -2M k_t u_t - 2M eta_t v_t ,   F_t = min(|h|, mu |F_n|) sign(h)

LAMMPS ``gran/hooke/history`` (src/GRANULAR/pair_gran_hooke_history.cpp) uses::

    F_n = kn Delta - meff gamma_n v_n ,   F_t = -(kt xi + meff gamma_t v_t), capped at xmu |F_n|

with meff = m_i m_j/(m_i+m_j) (= M).  Hence ``gamma_n = 2 eta_n``,
``gamma_t = 2 eta_t`` exactly for every pair, while the LAMMPS stiffnesses are
*not* mass scaled, so ``kn = 2 M_ref k_n`` and ``kt = 2 M_ref k_t`` with
M_ref = 1/2 the reduced mass of two unit-mass disks, i.e. ``kn = k_n`` and
``kt = k_t``.  This is exact whenever all contacting disks (floor included)
have unit mass, as in both scenes here.  See docs/lammps_notes.md.

Masses are m = (d / d_max)^2, rotational inertia I = m r^2 / 2
(``fix nve/sphere disc``).  The bumpy floor consists of ordinary atoms
(type 2) that are in no integrating fix and feel no gravity, so they never
move and keep their real mass in meff (``fix freeze`` would set meff = m_other).

Public API
----------
``ensure_lammps(install=False) -> str``
``find_mpirun() -> list[str] | None``
``lammps_version(lmp=None) -> str``
``scene_arrays(scene_name, seed=0) -> dict``
``eta_from_restitution(e, k)``
``run_lammps(x, y, diameter, is_floor, L, sin_theta, k_n, eta_n, k_t, eta_t, mu,
             dt, steps, nprocs=1, warmup_steps=1000, workdir=None, lmp=None, ...) -> dict``

CLI: ``python -m warpgran.lammps_ref --scene long_slope --steps 20000 --np 1``
"""

from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile

import numpy as np

__all__ = [
    "LAMMPS_CANDIDATES",
    "INSTALL_HINT",
    "ensure_lammps",
    "find_mpirun",
    "lammps_version",
    "eta_from_restitution",
    "scene_arrays",
    "SCENES",
    "write_data_file",
    "make_input_script",
    "run_lammps",
    "energy_summary",
    "main",
]

LAMMPS_CANDIDATES = ("lmp", "lmp_serial", "lmp_stable", "lmp_mpi", "lmp_openmpi",
                     "lmp_mpich", "lammps")
INSTALL_HINT = "apt-get update && apt-get install -y lammps"


# ----------------------------------------------------------------------------
# locating / installing binaries
# ----------------------------------------------------------------------------

def _which_lammps() -> str | None:
    env = os.environ.get("WARPGRAN_LMP") or os.environ.get("LAMMPS_BIN")
    if env and shutil.which(env):
        return shutil.which(env)
    for name in LAMMPS_CANDIDATES:
        p = shutil.which(name)
        if p:
            return p
    return None


def ensure_lammps(install: bool = False) -> str:
    """Return the path of a LAMMPS executable.

    Tries ``$WARPGRAN_LMP``/``$LAMMPS_BIN`` then ``lmp``, ``lmp_serial``,
    ``lmp_stable``, ``lmp_mpi``, ... on PATH.  If none is found and
    ``install`` is True, runs ``apt-get update && apt-get install -y lammps``
    (Debian/Ubuntu, needs root) and looks again.  Raises RuntimeError otherwise.
    """
    p = _which_lammps()
    if p:
        return p
    if install:
        if shutil.which("apt-get") is None:
            raise RuntimeError("LAMMPS binary not found (tried %s) and apt-get is not "
                               "available; install LAMMPS manually" % ", ".join(LAMMPS_CANDIDATES))
        env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
        cmd = ["apt-get", "update"]
        if os.geteuid() != 0 and shutil.which("sudo"):
            cmd = ["sudo"] + cmd
        subprocess.run(cmd, check=True, env=env)
        cmd2 = cmd[:-1] + ["install", "-y", "lammps"]
        subprocess.run(cmd2, check=True, env=env)
        p = _which_lammps()
        if p:
            return p
    raise RuntimeError(
        "LAMMPS binary not found on PATH (tried %s). Install it with: %s "
        "(Debian package 'lammps', includes the GRANULAR package), or call "
        "ensure_lammps(install=True)." % (", ".join(LAMMPS_CANDIDATES), INSTALL_HINT))


def find_mpirun() -> list[str] | None:
    """Return the mpirun command prefix (without ``-np N``) or None.

    For Open MPI adds ``--oversubscribe`` and, when running as root,
    ``--allow-run-as-root``.  MPICH/Hydra needs no extra flags.
    """
    for name in ("mpirun", "mpiexec", "mpirun.openmpi", "mpiexec.openmpi",
                 "mpirun.mpich", "mpiexec.mpich", "mpiexec.hydra"):
        p = shutil.which(name)
        if not p:
            continue
        try:
            out = subprocess.run([p, "--version"], capture_output=True, text=True,
                                 timeout=30)
            txt = out.stdout + out.stderr
        except (OSError, subprocess.SubprocessError):
            txt = ""
        cmd = [p]
        if "Open MPI" in txt or "OpenRTE" in txt or "openmpi" in os.path.realpath(p):
            cmd.append("--oversubscribe")
            if hasattr(os, "geteuid") and os.geteuid() == 0:
                cmd.append("--allow-run-as-root")
        return cmd
    return None


def lammps_version(lmp: str | None = None) -> str:
    """Version string as printed by ``lmp -h`` (e.g. '29 Sep 2021 - Update 2')."""
    lmp = lmp or ensure_lammps()
    out = subprocess.run([lmp, "-h"], capture_output=True, text=True, timeout=60)
    m = re.search(r"Large-scale Atomic/Molecular Massively Parallel Simulator - (.+)",
                  out.stdout)
    return m.group(1).strip() if m else "unknown"


# ----------------------------------------------------------------------------
# scenes
# ----------------------------------------------------------------------------

def eta_from_restitution(e: float, k: float) -> float:
    """Thesis damping eta for restitution e given stiffness k (per 2M).

    Relative motion obeys Delta'' + 2 eta Delta' + 2 k Delta = 0, so
    e = exp(-eta pi / sqrt(2k - eta^2))  =>  eta = -ln(e) sqrt(2k) / sqrt(pi^2 + ln(e)^2).
    (k_n = 5e4, e = 0.7 gives 35.673; the project uses the rounded 35.68.)
    """
    le = math.log(e)
    return -le * math.sqrt(2.0 * k) / math.sqrt(math.pi ** 2 + le ** 2)


_MATERIAL = dict(sin_theta=0.45, k_n=5.0e4, eta_n=35.68, k_t=5.0e4 / 3.0,
                 eta_t=35.68 / 3.0, mu=0.5, dt=1.0e-4)

SCENES = {
    # thesis chapter 6: long slope
    "long_slope": dict(n_floor=1000, n_flow=1000, **_MATERIAL),
    # thesis chapter 4: collisional regime
    "collisional": dict(n_floor=50, n_flow=50, **_MATERIAL),
}


def scene_arrays(scene_name: str, seed: int = 0, *, alpha: float = 3.5,
                 floor_gap: float = 0.002) -> dict:
    """Build a thesis scene as numpy arrays (flowing disks first, then floor).

    Floor: n_s disks of diameter 1 at y = 0, x_k = (1 + floor_gap) k, L = 1.002 n_s.
    Flowing disks (eqs. 6.1-6.2): x_i = (L/N) i (i = 0..N-1),
    y_i = (1 + 2 eps) + alpha xi_i with eps = floor_gap/2 and
    xi = np.random.default_rng(seed).random(N); velocities/spins zero.

    Returns dict(x, y, diameter, is_floor, L, n_flow, n_floor, scene, seed,
    sin_theta, k_n, eta_n, k_t, eta_t, mu, dt).  The physical-parameter keys
    match run_lammps's keyword arguments.
    """
    if scene_name not in SCENES:
        raise ValueError("unknown scene %r (known: %s)" % (scene_name, ", ".join(SCENES)))
    sc = SCENES[scene_name]
    ns, n = sc["n_floor"], sc["n_flow"]
    pitch = 1.0 + floor_gap
    L = pitch * ns
    eps = 0.5 * floor_gap
    rng = np.random.default_rng(seed)
    xi = rng.random(n)
    xf = (L / n) * np.arange(n, dtype=np.float64)
    yf = (1.0 + 2.0 * eps) + alpha * xi
    xs = pitch * np.arange(ns, dtype=np.float64)
    ys = np.zeros(ns)
    out = dict(
        x=np.concatenate([xf, xs]),
        y=np.concatenate([yf, ys]),
        diameter=np.ones(n + ns),
        is_floor=np.concatenate([np.zeros(n, bool), np.ones(ns, bool)]),
        L=L, n_flow=n, n_floor=ns, scene=scene_name, seed=seed,
    )
    out.update({k: sc[k] for k in ("sin_theta", "k_n", "eta_n", "k_t", "eta_t", "mu", "dt")})
    return out


# ----------------------------------------------------------------------------
# LAMMPS input generation
# ----------------------------------------------------------------------------

def write_data_file(path, x, y, diameter, is_floor, L, ylo, yhi, vx=None, vy=None,
                    omega=None):
    """Write a LAMMPS data file (atom_style sphere: id type diameter density x y z).

    Type 1 = flowing disk, type 2 = floor disk.  Density is chosen so that
    LAMMPS's read_data (which in this version always uses the 3D volume
    4/3 pi r^3, even with dimension 2) yields m = (d/d_max)^2; the input
    script re-sets the mass with ``set group all density/disc`` anyway, so the
    result does not depend on how a LAMMPS version converts density.
    """
    n = len(x)
    dmax = float(np.max(diameter))
    r = 0.5 * np.asarray(diameter, float)
    mass = (np.asarray(diameter, float) / dmax) ** 2
    dens = mass / (4.0 / 3.0 * math.pi * r ** 3)
    typ = np.where(is_floor, 2, 1)
    lines = ["LAMMPS data file written by warpgran.lammps_ref", "",
             "%d atoms" % n, "2 atom types", "",
             "%.17g %.17g xlo xhi" % (0.0, L),
             "%.17g %.17g ylo yhi" % (ylo, yhi),
             "-0.5 0.5 zlo zhi", "", "Atoms # sphere", ""]
    xw = np.mod(np.asarray(x, float), L)
    for i in range(n):
        lines.append("%d %d %.17g %.17g %.17g %.17g 0.0" %
                     (i + 1, typ[i], diameter[i], dens[i], xw[i], y[i]))
    if vx is not None or vy is not None or omega is not None:
        vx = np.zeros(n) if vx is None else np.asarray(vx, float)
        vy = np.zeros(n) if vy is None else np.asarray(vy, float)
        om = np.zeros(n) if omega is None else np.asarray(omega, float)
        vx = np.where(is_floor, 0.0, vx)
        vy = np.where(is_floor, 0.0, vy)
        om = np.where(is_floor, 0.0, om)
        lines += ["", "Velocities", ""]
        for i in range(n):
            lines.append("%d %.17g %.17g 0.0 0.0 0.0 %.17g" % (i + 1, vx[i], vy[i], om[i]))
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


INPUT_TEMPLATE = """\
# warpgran.lammps_ref: 2D soft disks on a bumpy floor, thesis units
units           lj
dimension       2
atom_style      sphere
# x periodic; y: fixed lower wall below the floor, shrink-wrapped top that
# never shrinks below the initial box ('m'), so disks can jump arbitrarily high
boundary        p fm p
processors      {processors}
comm_modify     vel yes
newton          on
read_data       {data_file}

group           flow  type 1
group           floor type 2

# per-atom mass m = (d/d_max)^2 = pi r^2 * rho2d with areal density
# rho2d = 1/(pi r_max^2); 'density/disc' uses the disc area, independent of
# read_data's (3D-volume) density convention
set             group all density/disc {rho2d:.17g}
compute         prop all property/atom radius omegaz

# LAMMPS kn = 2 M_ref k_n, kt = 2 M_ref k_t (M_ref = 1/2), gamma = 2 eta
pair_style      gran/hooke/history {kn:.17g} {kt:.17g} {gamman:.17g} {gammat:.17g} {xmu:.17g} 1
pair_coeff      * *

neighbor        {skin} bin
neigh_modify    delay 0 every 1 check yes
# floor disks never move and are never integrated: skip floor-floor pairs
neigh_modify    exclude type 2 2

timestep        {dt:.17g}

# only flowing disks are integrated (I = m r^2/2) and feel gravity
fix             integ flow nve/sphere disc
fix             grav  flow gravity 1.0 vector {gx:.17g} {gy:.17g} 0.0
fix             twod  all enforce2d

# diagnostics (flowing disks): translational KE, rotational KE (disc), potential
variable        erot atom 0.25*mass*c_prop[1]*c_prop[1]*c_prop[2]*c_prop[2]
variable        epot atom mass*{cos_theta:.17g}*y
compute         ketr flow ke
compute         kerot flow reduce sum v_erot
compute         pe flow reduce sum v_epot
compute         ymax flow reduce max y
compute         ymin flow reduce min y
thermo_style    custom step atoms c_ketr c_kerot c_pe c_ymin c_ymax
thermo_modify   norm no lost {lost} flush yes
thermo          {thermo_warm}

# ---- warm-up (not timed) ----
run             {warmup_steps}

# ---- timed run ----
thermo          {thermo_every}
run             {steps}

write_dump      all custom {dump_file} id type x y vx vy omegaz mass radius ix iy modify sort id format float %.17g
"""


def make_input_script(*, data_file, dump_file, L, sin_theta, k_n, eta_n, k_t, eta_t,
                      mu, dt, steps, warmup_steps, rmax, thermo_every=None,
                      skin=0.2, processors="* * 1", lost="warn") -> str:
    """Return the LAMMPS input script text (see INPUT_TEMPLATE)."""
    m_ref = 1.0  # mass of the largest disk; M_ref = m_ref/2, so 2*M_ref = 1
    cos_theta = math.sqrt(max(0.0, 1.0 - sin_theta ** 2))
    if thermo_every is None:
        thermo_every = max(1, steps // 10)
    return INPUT_TEMPLATE.format(
        processors=processors, data_file=data_file, dump_file=dump_file,
        rho2d=1.0 / (math.pi * rmax * rmax), kn=m_ref * k_n, kt=m_ref * k_t, gamman=2.0 * eta_n,
        gammat=2.0 * eta_t, xmu=mu, skin=skin, dt=dt, gx=sin_theta, gy=-cos_theta,
        cos_theta=cos_theta, lost=lost, warmup_steps=int(warmup_steps),
        thermo_warm=max(1, int(warmup_steps) if warmup_steps > 0 else 1),
        thermo_every=int(thermo_every), steps=int(steps))


# ----------------------------------------------------------------------------
# log parsing
# ----------------------------------------------------------------------------

_LOOP_RE = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
_PERF_RE = re.compile(r"Performance:.*?([0-9.eE+-]+) timesteps/s")
_SECT_RE = re.compile(r"^(Pair|Neigh|Comm|Output|Modify|Other)\s*\|\s*([0-9.eE+-]+)"
                      r"(?:\s*\|\s*([0-9.eE+-]+)\s*\|\s*([0-9.eE+-]+)\s*\|\s*([0-9.eE+-]+)"
                      r"\s*\|\s*([0-9.eE+-]+))?", re.M)


def _parse_thermo_blocks(log: str):
    """Return list of numpy structured-ish dicts, one per run."""
    blocks = []
    lines = log.splitlines()
    i = 0
    while i < len(lines):
        ln = lines[i].split()
        if ln and ln[0] == "Step":
            cols = ln
            rows = []
            i += 1
            while i < len(lines) and not lines[i].startswith("Loop time"):
                parts = lines[i].split()
                if len(parts) == len(cols):
                    try:
                        rows.append([float(p) for p in parts])
                    except ValueError:
                        pass
                i += 1
            arr = np.array(rows, float).reshape(-1, len(cols))
            blocks.append({c: arr[:, k] for k, c in enumerate(cols)})
        i += 1
    return blocks


def _parse_dump(path):
    with open(path) as f:
        lines = f.read().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS"))
    cols = lines[k].split()[2:]
    data = np.loadtxt(lines[k + 1:], ndmin=2) if len(lines) > k + 1 else np.zeros((0, len(cols)))
    return {c: data[:, j] for j, c in enumerate(cols)}


# ----------------------------------------------------------------------------
# running
# ----------------------------------------------------------------------------

def run_lammps(x, y, diameter, is_floor, L, sin_theta, k_n, eta_n, k_t, eta_t, mu, dt,
               steps, nprocs=1, warmup_steps=1000, workdir=None, lmp=None, *,
               vx=None, vy=None, omega=None, thermo_every=None, skin=0.2,
               timeout=None, install=False, verbose=False) -> dict:
    """Run the scene in LAMMPS and return timing + final state.

    Parameters
    ----------
    x, y, diameter, is_floor : 1D arrays (floor disks included, is_floor=True).
    L : periodic length in x (box is [0, L)).
    sin_theta, k_n, eta_n, k_t, eta_t, mu, dt : thesis parameters (see module doc).
    steps : timed steps (after ``warmup_steps`` untimed steps from the given state).
    nprocs : MPI ranks (>1 uses mpirun, see find_mpirun()).
    workdir : if given, the data file, input script, log and dump are kept there;
        otherwise a temporary directory is used and removed.
    lmp : LAMMPS executable (default: ensure_lammps(install)).
    vx, vy, omega : optional initial velocities / spins (default zero).

    Returns dict with keys
        wall_s (LAMMPS "Loop time" of the timed run), steps, steps_per_s,
        flowing_disk_steps_per_s (= n_flow * steps_per_s), atom_steps_per_s,
        nprocs, n_flow, n_floor, n_atoms_end, lammps_version, lammps, command,
        timing_breakdown (Pair/Neigh/Comm/... avg seconds of the timed run),
        warmup (dict of the warm-up run's wall_s, steps), thermo (dict of arrays
        of the timed run: Step, atoms, c_ketr, c_kerot, c_pe, c_ymin, c_ymax;
        energies are totals over flowing disks), final_id, final_x, final_y,
        final_x_unwrapped, final_vx, final_vy, final_omega, final_mass,
        final_radius (flowing disks, sorted by id = input index + 1), mass_ok,
        floor_max_displacement,
        workdir (or None), log_tail.
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    diameter = np.asarray(diameter, float)
    is_floor = np.asarray(is_floor, bool)
    if not (x.shape == y.shape == diameter.shape == is_floor.shape) or x.ndim != 1:
        raise ValueError("x, y, diameter, is_floor must be 1D arrays of equal length")
    if not is_floor.any() or is_floor.all():
        raise ValueError("need at least one floor disk and one flowing disk")
    lmp = lmp or ensure_lammps(install=install)
    nprocs = int(nprocs)
    mpi = None
    if nprocs > 1:
        mpi = find_mpirun()
        if mpi is None:
            raise RuntimeError("nprocs=%d needs mpirun/mpiexec (Debian: apt-get install -y "
                               "openmpi-bin, pulled in by the lammps package)" % nprocs)

    keep = workdir is not None
    if keep:
        os.makedirs(workdir, exist_ok=True)
        wd = os.path.abspath(workdir)
    else:
        wd = tempfile.mkdtemp(prefix="warpgran_lammps_")
    try:
        rmax = 0.5 * float(diameter.max())
        # lower wall: one max diameter below the lowest disk bottom
        ylo = float(np.min(y - 0.5 * diameter)) - 2.0 * rmax
        yhi = float(np.max(y + 0.5 * diameter)) + 2.0 * rmax
        data_file = os.path.join(wd, "data.warpgran")
        dump_file = os.path.join(wd, "final.dump")
        in_file = os.path.join(wd, "in.warpgran")
        log_file = os.path.join(wd, "log.lammps")
        if os.path.exists(dump_file):
            os.remove(dump_file)
        write_data_file(data_file, x, y, diameter, is_floor, L, ylo, yhi, vx, vy, omega)
        script = make_input_script(
            data_file="data.warpgran", dump_file="final.dump", L=L, sin_theta=sin_theta,
            k_n=k_n, eta_n=eta_n, k_t=k_t, eta_t=eta_t, mu=mu, dt=dt, steps=steps,
            warmup_steps=warmup_steps, rmax=rmax, thermo_every=thermo_every, skin=skin)
        with open(in_file, "w") as f:
            f.write(script)
        cmd = [lmp, "-nocite", "-in", "in.warpgran", "-log", "log.lammps"]
        if mpi:
            cmd = mpi + ["-np", str(nprocs)] + cmd
        env = dict(os.environ, OMP_NUM_THREADS="1")
        env.setdefault("OMPI_MCA_btl_vader_single_copy_mechanism", "none")
        if verbose:
            print("[lammps_ref] running:", " ".join(cmd), "in", wd, file=sys.stderr)
        proc = subprocess.run(cmd, cwd=wd, capture_output=True, text=True, env=env,
                              timeout=timeout)
        log = ""
        if os.path.exists(log_file):
            with open(log_file) as f:
                log = f.read()
        if proc.returncode != 0 or "ERROR" in log:
            tail = "\n".join((proc.stdout + "\n" + proc.stderr).splitlines()[-40:])
            raise RuntimeError("LAMMPS failed (rc=%d) in %s; command: %s\n%s"
                               % (proc.returncode, wd, " ".join(cmd), tail))
        loops = _LOOP_RE.findall(log)
        if not loops:
            raise RuntimeError("could not find 'Loop time' line in %s" % log_file)
        wall, P, S, natoms_end = loops[-1]
        wall, P, S, natoms_end = float(wall), int(P), int(S), int(natoms_end)
        n_flow = int((~is_floor).sum())
        sps = S / wall if wall > 0 else float("inf")
        # timing breakdown of the timed (last) run
        last = log.rfind("Loop time of")
        sect = {m.group(1): float(m.group(2)) for m in _SECT_RE.finditer(log[last:])}
        ver = re.search(r"LAMMPS \((.+?)\)", log)
        thermo_blocks = _parse_thermo_blocks(log)
        res = dict(
            wall_s=wall, steps=S, steps_per_s=sps,
            flowing_disk_steps_per_s=n_flow * sps,
            atom_steps_per_s=natoms_end * sps,
            nprocs=P, n_flow=n_flow, n_floor=int(is_floor.sum()),
            n_atoms_end=natoms_end,
            lammps_version=ver.group(1) if ver else "unknown",
            lammps=lmp, command=" ".join(cmd),
            timing_breakdown=sect,
            warmup=(dict(wall_s=float(loops[0][0]), steps=int(loops[0][2]))
                    if len(loops) > 1 else None),
            thermo=thermo_blocks[-1] if thermo_blocks else {},
            thermo_warmup=thermo_blocks[0] if len(thermo_blocks) > 1 else {},
            workdir=wd if keep else None,
            log_tail="\n".join(log.splitlines()[-30:]),
        )
        if os.path.exists(dump_file):
            d = _parse_dump(dump_file)
            ids = d["id"].astype(np.int64)
            fl = d["type"] == 1
            res.update(
                final_id=ids[fl], final_x=d["x"][fl], final_y=d["y"][fl],
                final_x_unwrapped=(d["x"] + d["ix"] * L)[fl], final_vx=d["vx"][fl],
                final_vy=d["vy"][fl], final_omega=d["omegaz"][fl],
                final_mass=d["mass"][fl], final_radius=d["radius"][fl])
            # floor disks must not have moved (they are never integrated)
            fi = ids[~fl] - 1
            dxf = np.mod(d["x"][~fl] - np.mod(x[fi], L) + 0.5 * L, L) - 0.5 * L
            res["floor_max_displacement"] = float(np.max(np.hypot(dxf, d["y"][~fl] - y[fi]))) \
                if fi.size else 0.0
            idx = ids - 1
            want = (diameter[idx] / diameter.max()) ** 2
            res["mass_ok"] = bool(np.allclose(d["mass"], want, rtol=1e-12, atol=0))
            if not res["mass_ok"]:
                raise RuntimeError("LAMMPS per-atom masses differ from (d/d_max)^2 "
                                   "(max rel err %.3g)" % np.max(np.abs(d["mass"] / want - 1)))
        return res
    finally:
        if not keep:
            shutil.rmtree(wd, ignore_errors=True)


def energy_summary(res: dict, sin_theta: float = 0.45) -> dict:
    """Per-flowing-disk mean energies from a run_lammps result's final state."""
    cos_t = math.sqrt(1.0 - sin_theta ** 2)
    m, r = res["final_mass"], res["final_radius"]
    ke_t = 0.5 * m * (res["final_vx"] ** 2 + res["final_vy"] ** 2)
    ke_r = 0.25 * m * r * r * res["final_omega"] ** 2
    pe = m * cos_t * res["final_y"]
    n = max(1, res["n_flow"])
    return dict(ke_trans=float(ke_t.sum() / n), ke_rot=float(ke_r.sum() / n),
                pe=float(pe.sum() / n), e_total=float((ke_t + ke_r + pe).sum() / n),
                mean_vx=float(res["final_vx"].mean()),
                y_min=float(res["final_y"].min()), y_max=float(res["final_y"].max()),
                n_lost=int(res["n_flow"] + res["n_floor"] - res["n_atoms_end"]),
                n_below_floor=int(np.sum(res["final_y"] < 0.5)),
                floor_max_displacement=res.get("floor_max_displacement", float("nan")))


# ----------------------------------------------------------------------------
# CLI
# ----------------------------------------------------------------------------

def main(argv=None):
    ap = argparse.ArgumentParser(description="Run a warpgran scene in LAMMPS and print steps/s")
    ap.add_argument("--scene", default="long_slope", choices=sorted(SCENES))
    ap.add_argument("--steps", type=int, default=20000, help="timed steps")
    ap.add_argument("--warmup", type=int, default=1000, help="untimed warm-up steps")
    ap.add_argument("--np", type=int, default=1, dest="nprocs", help="MPI ranks")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workdir", default=None, help="keep input/log/dump here")
    ap.add_argument("--install", action="store_true", help="apt-get install lammps if missing")
    ap.add_argument("--print-thermo", action="store_true", help="print the thermo table")
    args = ap.parse_args(argv)
    sc = scene_arrays(args.scene, seed=args.seed)
    lmp = ensure_lammps(install=args.install)
    res = run_lammps(sc["x"], sc["y"], sc["diameter"], sc["is_floor"], sc["L"],
                     sc["sin_theta"], sc["k_n"], sc["eta_n"], sc["k_t"], sc["eta_t"],
                     sc["mu"], sc["dt"], args.steps, nprocs=args.nprocs,
                     warmup_steps=args.warmup, workdir=args.workdir, lmp=lmp)
    es = energy_summary(res, sc["sin_theta"])
    t_end = (args.warmup + args.steps) * sc["dt"]
    print("LAMMPS %s  (%s)" % (res["lammps_version"], res["command"]))
    print("scene=%s N_flow=%d N_floor=%d nprocs=%d warmup=%d steps=%d (timed t=%.4g..%.4g)"
          % (args.scene, res["n_flow"], res["n_floor"], res["nprocs"], args.warmup,
             res["steps"], args.warmup * sc["dt"], t_end))
    print("wall_s=%.3f steps_per_s=%.1f flowing_disk_steps_per_s=%.4g"
          % (res["wall_s"], res["steps_per_s"], res["flowing_disk_steps_per_s"]))
    print("breakdown: " + ", ".join("%s=%.2fs" % kv for kv in res["timing_breakdown"].items()))
    print("final (per flowing disk): KE_trans=%.4g KE_rot=%.4g PE=%.4g E=%.4g <vx>=%.4g "
          "y in [%.3f, %.3f] lost=%d below_floor=%d floor_moved=%.3g"
          % (es["ke_trans"], es["ke_rot"], es["pe"], es["e_total"], es["mean_vx"],
             es["y_min"], es["y_max"], es["n_lost"], es["n_below_floor"],
             es["floor_max_displacement"]))
    th = res.get("thermo") or {}
    if th and args.print_thermo:
        n = max(1, res["n_flow"])
        print("thermo of the timed run (per flowing disk):")
        print("  %10s %8s %6s %12s %12s %12s %9s %9s" %
              ("step", "t", "atoms", "KE_trans", "KE_rot", "PE", "y_min", "y_max"))
        for k in range(len(th["Step"])):
            print("  %10d %8.3f %6d %12.5g %12.5g %12.5g %9.4g %9.4g" %
                  (th["Step"][k], th["Step"][k] * sc["dt"], th["Atoms"][k],
                   th["c_ketr"][k] / n, th["c_kerot"][k] / n, th["c_pe"][k] / n,
                   th["c_ymin"][k], th["c_ymax"][k]))
    return res


if __name__ == "__main__":
    main()
