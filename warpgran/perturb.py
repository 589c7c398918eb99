"""Finite perturbations of a running flow (config ``perturb``; run.py gives them between two
steps at ``perturb.t``). Beyond the thesis: they probe how the uniform flow of section 6.3
answers a finite disturbance of its density mode m (docs/results.md, "Finite-amplitude
response"; scripts/kick_response.py).

Replica r gets amplitude A_r = amplitude[r % len(amplitude)], with k = 2 pi m / L:

- ``velocity``: v_x += A_r (cos(k x + phase) - <cos>), with <.> the replica's mass-weighted
  mean, so its momentum and mean velocity u-bar are unchanged. By continuity (eq. 5.1,
  D_t n = -n div v) the density mode starts to grow as -i (k A_r / 2) e^(i phase) t.
- ``density``: each disk moves along the slope by xi(x) = -(A_r / k) sin(k x + phase), so the
  density becomes n (1 + A_r cos(k x + phase)) to first order (n' = -n dxi/dx, eq. 5.1
  integrated over the displacement): the mode's amplitude a_m = (A_r / 2) e^(i phase) at once
  (dispersion.mode_amplitude). |A_r| < 1 keeps the map one to one. Pairs the move pushed
  deeper into each other (or into the floor) than the deepest overlap before it are pushed
  apart along their normal, a few sweeps, so that no spring energy is injected beyond the
  flow's own.
"""

from __future__ import annotations

import numpy as np

KINDS = ("velocity", "density")
#: sweeps of the density kick's overlap pushes (a run's kick uses this; the L = 561 flow at A = 0.9
#: still held overlaps of 0.06 after 200, session 11)
DENSITY_SWEEPS = 200


def amplitudes(perturb: dict, n_replicas: int) -> np.ndarray:
    """Each replica's amplitude A_r = amplitude[r % len(amplitude)]."""
    amp = perturb["amplitude"]
    return np.array([amp[r % len(amp)] for r in range(n_replicas)], dtype=np.float64)


def velocity_kick(x, mass, replica, n_replicas: int, L: float, mode: int, phase: float, amp) -> np.ndarray:
    """dv, shape (n, 2): the velocity wave less each replica's mass-weighted mean (module doc)."""
    x = np.asarray(x, float)
    wave = np.cos(2.0 * np.pi * mode * x[:, 0] / L + phase)
    m = np.asarray(mass, float)
    mean = np.bincount(replica, weights=m * wave, minlength=n_replicas) / np.maximum(
        np.bincount(replica, weights=m, minlength=n_replicas), 1e-300)
    dv = np.zeros_like(x)
    dv[:, 0] = np.asarray(amp)[replica] * (wave - mean[replica])
    return dv


def _pairs(x, radius, replica, L):
    """(i, j, overlap, normal i->j) of every pair of disks of one replica that overlap, with the
    minimum image along the periodic x (scipy's KD tree, periodic in x)."""
    from scipy.spatial import cKDTree

    out_i, out_j = [], []
    d_max = 2.0 * float(np.max(radius))
    for r in np.unique(replica):
        idx = np.flatnonzero(replica == r)
        p = x[idx].copy()
        p[:, 0] %= L
        y0 = p[:, 1].min()
        p[:, 1] -= y0
        box = [L, 2.0 * p[:, 1].max() + 4.0 * d_max]  # y is open: a box too tall to wrap
        pr = cKDTree(p, boxsize=box).query_pairs(d_max, output_type="ndarray")
        if pr.size:
            out_i.append(idx[pr[:, 0]])
            out_j.append(idx[pr[:, 1]])
    if not out_i:
        return (np.zeros(0, int),) * 2 + (np.zeros(0), np.zeros((0, 2)))
    i, j = np.concatenate(out_i), np.concatenate(out_j)
    d = x[j] - x[i]
    d[:, 0] -= L * np.round(d[:, 0] / L)
    dist = np.hypot(d[:, 0], d[:, 1])
    ov = radius[i] + radius[j] - dist
    keep = ov > 0
    return i[keep], j[keep], ov[keep], d[keep] / np.maximum(dist[keep], 1e-300)[:, None]


def _floor_overlaps(x, radius, floor, L):
    """(disk, overlap, normal floor->disk) of disks overlapping the floor (flat: y = 0; bumpy:
    its fixed disks); empty without a floor."""
    if floor.kind == "flat":  # (a disk pushed below y = 0 overlaps by more than r: pushed back up)
        ov = radius - x[:, 1]
        keep = ov > 0
        nrm = np.tile([0.0, 1.0], (int(keep.sum()), 1))
        return np.flatnonzero(keep), ov[keep], nrm
    if floor.kind != "bumpy":
        return np.zeros(0, int), np.zeros(0), np.zeros((0, 2))
    rf = 0.5 * floor.diameter
    near = np.flatnonzero(x[:, 1] < rf + radius)
    fx = floor.disk_positions()[:, 0]
    k = np.rint((x[near, 0] % L) / floor.spacing).astype(int)
    ii, oo, nn = [], [], []
    for dk in (-1, 0, 1):
        f = fx[(k + dk) % floor.n_s]
        # (|y|: a disk pushed below a floor disk's centre is pushed back up, never on through)
        d = np.stack([x[near, 0] - f, np.abs(x[near, 1])], axis=1)
        d[:, 0] -= L * np.round(d[:, 0] / L)
        dist = np.hypot(d[:, 0], d[:, 1])
        ov = radius[near] + rf - dist
        keep = ov > 0
        ii.append(near[keep])
        oo.append(ov[keep])
        nn.append(d[keep] / np.maximum(dist[keep], 1e-300)[:, None])
    return np.concatenate(ii), np.concatenate(oo), np.concatenate(nn)


def density_kick(x, radius, replica, L: float, floor, mode: int, phase: float, amp,
                 sweeps: int | None = None) -> tuple[np.ndarray, dict]:
    """(new positions (n, 2), report) of the density perturbation (module doc). The report:
    the deepest overlap before (``overlap_before``) and after (``overlap_after``), how many
    pushes the sweeps made (``pushes``) and how many disks they moved (``pushed_disks``).
    Raises ParameterError naming perturb.amplitude when the sweeps cannot bring every overlap
    back to the deepest one before the kick (plus 1e-3 of a diameter): the flow is too dense
    to be compressed that much."""
    from .material import ParameterError

    sweeps = DENSITY_SWEEPS if sweeps is None else int(sweeps)

    x = np.asarray(x, float).copy()
    radius = np.asarray(radius, float)
    amp = np.asarray(amp, float)
    k = 2.0 * np.pi * mode / L

    def deepest(p):
        _, _, ov, _ = _pairs(p, radius, replica, L)
        _, ovf, _ = _floor_overlaps(p, radius, floor, L)
        return max(float(ov.max()) if ov.size else 0.0, float(ovf.max()) if ovf.size else 0.0)

    allowed = deepest(x)
    x[:, 0] += -(amp[replica] / k) * np.sin(k * x[:, 0] + phase)
    x[:, 0] %= L
    pushes = 0
    moved = np.zeros(x.shape[0], bool)
    for _ in range(sweeps):
        i, j, ov, nrm = _pairs(x, radius, replica, L)
        bad = ov > allowed
        fi, fov, fn = _floor_overlaps(x, radius, floor, L)
        fbad = fov > allowed
        if not bad.any() and not fbad.any():
            break
        shift = np.zeros_like(x)
        # each disk of a pair moves half the excess apart (a touch more, so the sweeps converge)
        s = 0.5 * (ov[bad] - allowed)[:, None] * 1.01 * nrm[bad]
        np.add.at(shift, i[bad], -s)
        np.add.at(shift, j[bad], s)
        np.add.at(shift, fi[fbad], (fov[fbad] - allowed)[:, None] * 1.01 * fn[fbad])
        x += shift
        x[:, 0] %= L
        pushes += int(bad.sum() + fbad.sum())
        moved |= np.any(shift != 0, axis=1)
    after = deepest(x)
    tol = allowed + 1e-3 * 2.0 * float(np.max(radius))
    if after > tol:
        raise ParameterError(
            f"perturb.amplitude = {sorted(set(np.asarray(amp).tolist()))} is invalid for this flow: the density kick "
            f"leaves overlaps of {after:.3g} after {sweeps} sweeps (allowed: up to {tol:.3g}, the deepest before the "
            "kick); allowed: smaller |A| for kind=density, or kind=velocity")
    return x, {"overlap_before": allowed, "overlap_after": after, "pushes": pushes,
               "pushed_disks": int(moved.sum())}
