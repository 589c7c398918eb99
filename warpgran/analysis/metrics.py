"""Stiffness-limit metrics (chapter 4) from a run's time series, with block-average errors.

Over the averaging window [t_avg_start, t_end] (rows of the store), per disk:

    E        time-averaged kinetic energy per disk (translational + rotational, eq. 6.4)
    N_c      collisions with other disks per disk per unit time
    N_w      collisions with the floor per disk per unit time
    t_c      fraction of time a disk touches >= 1 other disk
    t_w      fraction of time a disk touches the floor
    multi_c  t_c - N_c tau_c   (fig. 4.5d: the multiple-contact time fraction between disks)
    multi_w  t_w - N_w tau_w   (tau_w = pi / sqrt(k_n - eta_n^2/4), sec. 4.3.2 fn. 2)
    t_multi  fraction of time a disk touches >= 2 bodies at once (measured directly)

Each has an ``_err`` companion: the standard error of the mean over ``n_blocks`` equal blocks
of the window (so a reader can tell a trend from noise). All replicas of a batch are pooled.
"""

from __future__ import annotations

import math

import numpy as np

NAMES = ("E", "N_c", "N_w", "t_c", "t_w", "multi_c", "multi_w", "t_multi")


def _window(time: np.ndarray, t_start: float) -> np.ndarray:
    idx = np.flatnonzero(time >= t_start - 1e-12)
    return idx


def block_metrics(series: dict, n_disks: int, tau_c: float, tau_w: float, t_start: float,
                  n_blocks: int = 10) -> dict:
    """Metrics from cumulative counters. ``series`` maps store names to arrays (time first;
    replica columns are summed). Returns {name: value, name_err: error, ...}."""
    time = np.asarray(series["time"], float)
    step = np.asarray(series["step"], np.int64)
    idx = _window(time, t_start)
    if idx.size < 2:
        raise ValueError(f"the averaging window t >= {t_start} holds {idx.size} rows; need at least 2")
    tot = {k: np.asarray(series[k], float).reshape(time.size, -1).sum(axis=1)
           for k in ("collisions_pp", "collisions_floor", "contact_steps_pp", "contact_steps_floor",
                     "contact_steps_multi", "energy_steps")}
    nb = int(min(n_blocks, idx.size - 1))
    edges = np.linspace(idx[0], idx[-1], nb + 1).round().astype(int)
    edges = np.unique(edges)

    def metrics(a: int, b: int) -> dict:
        dT = time[b] - time[a]
        ds = float(step[b] - step[a])
        d = {k: tot[k][b] - tot[k][a] for k in tot}
        m = {
            "E": d["energy_steps"] / (n_disks * ds),
            "N_c": d["collisions_pp"] / (n_disks * dT),
            "N_w": d["collisions_floor"] / (n_disks * dT),
            "t_c": d["contact_steps_pp"] / (n_disks * ds),
            "t_w": d["contact_steps_floor"] / (n_disks * ds),
            "t_multi": d["contact_steps_multi"] / (n_disks * ds),
        }
        m["multi_c"] = m["t_c"] - m["N_c"] * tau_c
        m["multi_w"] = m["t_w"] - m["N_w"] * tau_w
        return m

    whole = metrics(idx[0], idx[-1])
    blocks = [metrics(a, b) for a, b in zip(edges[:-1], edges[1:]) if b > a]
    out = {}
    for k in NAMES:
        out[k] = float(whole[k])
        vals = np.array([bl[k] for bl in blocks])
        out[k + "_err"] = float(vals.std(ddof=1) / math.sqrt(len(vals))) if len(vals) > 1 else float("nan")
    out["window"] = [float(time[idx[0]]), float(time[idx[-1]])]
    out["n_blocks"] = len(blocks)
    return out


def metrics_from_store(ds, tau_c: float, tau_w: float, t_start: float, n_blocks: int = 10) -> dict:
    """:func:`block_metrics` for an xarray Dataset opened from a run store."""
    series = {k: ds[k].values for k in ("time", "step", "collisions_pp", "collisions_floor", "contact_steps_pp",
                                         "contact_steps_floor", "contact_steps_multi", "energy_steps")}
    return block_metrics(series, int(ds.attrs["n_disks"]), tau_c, tau_w, t_start, n_blocks)
