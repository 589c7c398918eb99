"""Collisional and frictional flow (thesis sections 4.3.2-4.3.3; figures 4.5-4.10).

:func:`steady_parts`: the frictional-flow selection of section 4.3.3 (named presets
:data:`SELECTIONS`, parameters from ``experiment.params`` by :func:`frictional_selection`);
:func:`frictional_metrics`: its averages over the selected steady parts of each sample, N_w and
t_w per particle of the bottom layer; the analyses :func:`collisional_flow` (the stiffness
metrics and the layer profiles of Fig. 4.6) and :func:`frictional_flow` (Figs. 4.8-4.9).
"""

from __future__ import annotations

import collections
import math
import os

import numpy as np

from ..common import open_store as _open
from ..common import params as _params
from ..common import T_LABEL, add_units, figure_title, label
from ..common import plt as _plt
from .single_particle import _tmean, _xy


# ------------------------------------------------------------------ frictional flow selection
#: k_n of the softest frictional-flow case, 1/k_n = 2^7 x 1e-5 (section 4.3.3, footnote 3).
SOFTEST_K_N = 1e5 / 2**7


def _longest_from_each_start(y, width):
    """j[i]: the largest index with max(y[i..j]) - min(y[i..j]) < width (two pointers, O(n))."""
    n = y.size
    j_of = np.empty(n, dtype=np.int64)
    qmax, qmin = collections.deque(), collections.deque()
    j = -1
    for i in range(n):
        while qmax and qmax[0] < i:
            qmax.popleft()
        while qmin and qmin[0] < i:
            qmin.popleft()
        if j < i:
            j = i
            qmax.clear(), qmin.clear()
            qmax.append(i), qmin.append(i)
        while j + 1 < n:
            v = y[j + 1]
            hi = max(y[qmax[0]], v)
            lo = min(y[qmin[0]], v)
            if hi - lo >= width:
                break
            j += 1
            while qmax and y[qmax[-1]] <= v:
                qmax.pop()
            qmax.append(j)
            while qmin and y[qmin[-1]] >= v:
                qmin.pop()
            qmin.append(j)
        j_of[i] = j
    return j_of


#: Mean kinetic energy per disk below which a frictional sample is at rest, not flowing. The energy
#: scale of a flowing sample is E ~ m u^2 / 2 with u ~ sqrt(g d), the thesis' unit speed: 0.4 for
#: the disks of mean mass 0.81 (diameters 0.8-1.0, m = d^2), which is the lower limit of the thesis'
#: range [0.4, 0.8] (section 4.3.3). The floor is a tenth of it (a mean speed ~ 0.3 sqrt(g d)): piles
#: at rest measured E < 2e-4 and the slowest flows ~ 0.38 (docs/thesis.md#figure-48-et-of-three-frictional-samples),
#: so it sits two decades above rest and a decade below the slowest flow.
E_AT_REST = 0.04


def _moving_runs(e, e_floor):
    """(first, last) index of each maximal run of samples with E >= e_floor (all of them if None)."""
    if e_floor is None:
        return [(0, e.size - 1)] if e.size else []
    moving = np.concatenate(([False], e >= e_floor, [False]))
    edges = np.flatnonzero(np.diff(moving.astype(np.int8)))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2])]


def steady_parts(time, energy, width: float = 0.45, min_duration: float = 500.0,
                 e_range: tuple[float, float] | None = (0.4, 0.8), soft_exception: bool = False,
                 method: str = "strict", e_floor: float | None = E_AT_REST):
    """Steady parts of E(t) by the frictional-flow selection of section 4.3.3 (lines 567-569).

    The thesis: "the steady part of the time sequence ... [is] the part where the width of the
    energy fluctuations is smaller than 0.45 over the time period longer than 500. Second, we
    exclude the data whose averaged energy is out of the range [0.4, 0.8]."

    A steady part is a steady *flow*: samples with E < ``e_floor`` (default :data:`E_AT_REST`) are
    a pile at rest and belong to no part; they cut E(t) into runs of motion, and the parts are
    sought inside each run. So every kept part's mean E is above ``e_floor``: a stopped sample
    passes the width test trivially (E ~ 0 fluctuates by ~0), and without the floor footnote 3's
    exception, or ``e_range=None``, would take it for a steady flow; a sample that flows and then
    stops (figure 4.8's sample 2) keeps only its flowing part. With the thesis' range [0.4, 0.8]
    the floor only matters for a part that dips below it (a flow that jams and restarts).
    ``e_floor=None`` (or 0) turns it off.

    Interpretation of "width of the energy fluctuations" (max - min of E over the part):

    * method="strict" (default): a part is a maximal interval [t_a, t_b] over which
      max E - min E < ``width`` as a whole, with t_b - t_a > ``min_duration``. Parts are found left
      to right: from the first sample, the interval is extended as far as the width allows; if it
      lasts long enough it is a part and the search resumes after it, otherwise the start moves
      one sample on. Parts do not overlap; a slow drift of more than ``width`` splits a part.
    * method="window": a running window of length ``min_duration``; every sample covered by some
      window whose width is < ``width`` belongs to a steady part (the union of such windows that
      overlap, sharing at least one sample), so a slow drift is allowed as long as the
      fluctuations within any ``min_duration`` stay narrow.

    Then parts whose time-averaged energy lies outside ``e_range`` are dropped (None: keep all).
    ``soft_exception=True`` is footnote 3: for the softest case (k_n = :data:`SOFTEST_K_N`) the
    thesis kept parts below the lower limit, so only the upper limit is applied (and the floor).

    Returns (parts, mask): a list of (t_start, t_end, mean energy) of the kept parts, and a
    boolean array over ``time``, True on the samples of kept parts.
    """
    t, e = _xy(time, energy)
    n = t.size
    if method not in ("strict", "window"):
        raise ValueError(f"method = {method!r} is invalid: allowed 'strict', 'window'")
    cands = []
    for s, f in _moving_runs(e, e_floor if e_floor else None):
        cands += [(a + s, b + s) for a, b in _candidates(t[s:f + 1], e[s:f + 1], width, min_duration, method)]
    parts = []
    mask = np.zeros(n, dtype=bool)
    for a, b in cands:
        mean = _tmean(t[a:b + 1], e[a:b + 1])
        if e_range is not None:
            lo, hi = e_range
            if mean > hi or (mean < lo and not soft_exception):
                continue
        parts.append((float(t[a]), float(t[b]), mean))
        mask[a:b + 1] = True
    return parts, mask


def _candidates(t, e, width, min_duration, method):
    """(first, last) index of each part of (t, e) narrower than ``width`` over > ``min_duration``."""
    n = t.size
    cands = []
    if method == "strict":
        j_of = _longest_from_each_start(e, width)
        i = 0
        while i < n:
            j = int(j_of[i])
            if t[j] - t[i] > min_duration:
                cands.append((i, j))
                i = j + 1
            else:
                i += 1
    else:
        j_of = _longest_from_each_start(e, width)
        # window [t_i, t_i + min_duration] is narrow iff its last sample index <= j_of[i]
        end_idx = np.searchsorted(t, t + min_duration, side="right") - 1
        good = np.flatnonzero((t + min_duration <= t[-1] + 1e-12) & (end_idx <= j_of))
        for i in good:  # merge narrow windows that share at least one sample
            if cands and i <= cands[-1][1]:
                cands[-1] = (cands[-1][0], max(cands[-1][1], int(end_idx[i])))
            else:
                cands.append((int(i), int(end_idx[i])))
    return cands


# ------------------------------------------------------------------ profiles (figs 4.6, 4.9)
def _profiles_figure(prof, path: str, title: str) -> None:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(7, 4), sharey=True)
    y = prof["y"].values
    for ax, name, lab in ((axes[0], "n", label("number density n(y)", "density_2d")),
                          (axes[1], "u", label("flow velocity u(y)", "velocity"))):
        val, err = prof[name].values, prof[name + "_err"].values
        ax.errorbar(val, y, xerr=np.nan_to_num(err), marker="o", ms=3, lw=1, capsize=2)
        ax.set_xlabel(lab)
        ax.set_ylabel(label("height y above the floor's centre line", "length"))
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _profile_metrics(prof, prefix="profile_") -> dict:
    keep = np.isfinite(prof["n"].values) & (prof["count"].values > 0)
    return {prefix + "y": prof["y"].values[keep].tolist(), prefix + "n": prof["n"].values[keep].tolist(),
            prefix + "u": prof["u"].values[keep].tolist(),
            prefix + "n_snapshots": int(prof.attrs["n_snapshots"])}


def collisional_flow(run_dir, store_path, cfg, mat) -> dict:
    """Section 4.3.2 (figures 4.5-4.6): the stiffness metrics (E, N_c, N_w, t_c, t_w, multi_c,
    multi_w with _err, over t >= run.t_avg_start) and the layer profiles n(y), u(y) of figure 4.6
    from the snapshots in the same window (:func:`warpgran.analysis.profiles.layer_profiles`,
    layers one diameter wide, y from the floor disks' centre line, errors from blocks of
    snapshots), drawn in profiles.png and listed as ``profile_y``, ``profile_n``, ``profile_u``.
    Also ``tau_c`` and ``tau_w`` (eq. 4.2; sec. 4.3.2 fn. 2) for comparing t_c with N_c tau_c."""
    from ..basic import stiffness_metrics
    from ..profiles import layer_profiles

    p = _params(cfg, {"layer_width": 1.0, "n_blocks": 5})
    out = stiffness_metrics(run_dir, store_path, cfg, mat)
    out.update({"tau_c": mat.tau_c, "tau_w": mat.tau_w})
    ds = _open(store_path)
    t0 = float(cfg.run.t_avg_start)
    try:
        prof = layer_profiles(ds, t0, math.inf, origin="floor", layer_width=float(p["layer_width"]),
                              n_blocks=int(p["n_blocks"]))
    except ValueError as exc:  # no snapshot in the window
        out["profiles_error"] = str(exc)
        return out
    _profiles_figure(prof, os.path.join(run_dir, "profiles.png"),
                     figure_title(ds.attrs, "Fig. 4.6", f"collisional flow, $k_n$ = {mat.k_n:.3g}, "
                                  f"{prof.attrs['n_snapshots']} snapshots, "
                                  f"t in [{prof.attrs['t_first']:.4g}, {prof.attrs['t_last']:.4g}]"))
    out.update(_profile_metrics(prof))
    return out


# ------------------------------------------------------------------ frictional flow (4.3.3)
#: Named steady-part selections (``experiment.params.selection``), each the values it gives
#: width, min_duration, e_range and method. "thesis": section 4.3.3's rule (fluctuations
#: narrower than 0.45 over more than 500, mean E in [0.4, 0.8]), footnote 3's exception automatic
#: at the softest k_n. "flowing": each sample's flowing stretch over the whole window as one part
#: (no width test; still longer than 500 and above :data:`E_AT_REST`) with a mean E in [0.3, 1.2],
#: no exception: the selection of figure 4.10's exponents in docs/thesis.md, which keeps every
#: sample that flows at the thesis' energy scale, stopped and run-away samples left out.
SELECTIONS = {
    "thesis": {"width": 0.45, "min_duration": 500.0, "e_range": [0.4, 0.8], "method": "strict"},
    "flowing": {"width": math.inf, "min_duration": 500.0, "e_range": [0.3, 1.2], "method": "strict"},
}
FRICTIONAL_DEFAULTS = {"selection": "thesis", **SELECTIONS["thesis"], "e_floor": E_AT_REST, "soft_exception": None,
                       "n_blocks": 10}


def _param_error(key, value, allowed):
    from ...material import ParameterError

    return ParameterError(f"experiment.params.{key} = {value!r} is invalid: allowed {allowed}")


def _number(p, key):
    v = p[key]
    if isinstance(v, str):
        try:
            v = float(v)  # "inf" from the analysis command line
        except ValueError:
            pass
    if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v):
        raise _param_error(key, p[key], "a number")
    return float(v)


def frictional_selection(params: dict, k_n: float) -> dict:
    """The keyword arguments of :func:`frictional_metrics` from ``experiment.params`` (over
    :data:`FRICTIONAL_DEFAULTS`). ``selection`` names a preset of :data:`SELECTIONS`; a key of
    the preset given a value other than the thesis' wins over the preset (``selection=flowing
    e_range=[0.2,1.5]``). ``soft_exception`` null is automatic: footnote 3's exception for the
    thesis' selection at k_n <= :data:`SOFTEST_K_N`, none for the others. Raises ParameterError
    naming the key (``experiment.params.width`` ...) and its allowed values."""
    p = {**FRICTIONAL_DEFAULTS, **params}
    sel = p["selection"]
    if sel not in SELECTIONS:
        raise _param_error("selection", sel, " or ".join(map(repr, SELECTIONS)))
    thesis = SELECTIONS["thesis"]
    for k, v in SELECTIONS[sel].items():
        given = list(p[k]) if k == "e_range" and isinstance(p[k], (list, tuple)) else p[k]
        if given == thesis[k]:
            p[k] = v
    width, min_duration = _number(p, "width"), _number(p, "min_duration")
    if not width > 0:
        raise _param_error("width", p["width"], "width > 0 (inf: no width test)")
    if not (min_duration >= 0 and math.isfinite(min_duration)):
        raise _param_error("min_duration", p["min_duration"], "a finite min_duration >= 0")
    e_range = p["e_range"]
    if e_range is not None:
        try:
            lo, hi = (float(v) for v in e_range)
        except (TypeError, ValueError):
            raise _param_error("e_range", e_range, "[lo, hi] with 0 <= lo <= hi, or null (no range)") from None
        if not 0 <= lo <= hi:
            raise _param_error("e_range", e_range, "[lo, hi] with 0 <= lo <= hi, or null (no range)")
        e_range = (lo, hi)
    if p["method"] not in ("strict", "window"):
        raise _param_error("method", p["method"], "'strict' or 'window'")
    e_floor = None if p["e_floor"] is None else _number(p, "e_floor")
    if e_floor is not None and not (0 <= e_floor < math.inf):
        raise _param_error("e_floor", p["e_floor"], "a finite e_floor >= 0, or null (no floor)")
    soft = p["soft_exception"]
    if soft is None:
        soft = sel == "thesis" and k_n <= SOFTEST_K_N * (1 + 1e-9)
    elif not isinstance(soft, bool):
        raise _param_error("soft_exception", soft, "true, false or null (automatic)")
    nb = p["n_blocks"]
    if isinstance(nb, bool) or not isinstance(nb, int) or nb < 1:
        raise _param_error("n_blocks", nb, "an integer >= 1")
    return {"width": width, "min_duration": min_duration, "e_range": e_range, "method": p["method"],
            "soft_exception": soft, "e_floor": e_floor, "n_blocks": nb, "selection": sel}


_SERIES = ("time", "step", "collisions_pp", "collisions_floor", "contact_steps_pp", "contact_steps_floor",
           "contact_steps_multi", "energy_steps")


def _bottom_layer(ds, disks, t_a, t_b):
    """Disks (indices into ``disks``) that touched the floor between the snapshots bracketing
    [t_a, t_b] as closely as possible from inside (outside where the part holds < 2 snapshots),
    from the per-disk cumulative counter ``disk_contact_steps_floor``; and the snapshot times used."""
    st = ds["snap_time"].values
    inner = np.flatnonzero((st >= t_a - 1e-9) & (st <= t_b + 1e-9))
    if inner.size >= 2:
        a, b = int(inner[0]), int(inner[-1])
    else:
        a = int(max(np.searchsorted(st, t_a + 1e-9, side="right") - 1, 0))
        b = int(min(np.searchsorted(st, t_b - 1e-9, side="left"), st.size - 1))
    c = ds["disk_contact_steps_floor"].isel(snap=[a, b], disk=disks).values
    touched = np.flatnonzero(c[1] - c[0] > 0)
    return touched, (float(st[a]), float(st[b]))


def _combine(parts_metrics, weights, names) -> dict:
    """Duration-weighted mean of per-part metrics; errors combined as independent."""
    w = np.asarray(weights, float)
    w = w / w.sum()
    out = {}
    for k in names:
        v = np.array([m[k] for m in parts_metrics], float)
        e = np.array([m[k + "_err"] for m in parts_metrics], float)
        out[k] = float(np.sum(w * v))
        out[k + "_err"] = float(np.sqrt(np.nansum((w * e) ** 2))) if np.isfinite(e).any() else math.nan
    return out


def frictional_metrics(ds, tau_c: float, tau_w: float, t_start: float, width=0.45, min_duration=500.0,
                       e_range=(0.4, 0.8), method="strict", soft_exception=False, n_blocks=10,
                       e_floor=E_AT_REST, selection=None) -> dict:
    """Section 4.3.3's averages over the steady parts of every sample (replica) of a store.

    Each replica's E-bar(t) over t >= t_start goes through :func:`steady_parts` (width,
    min_duration, e_range, method, soft_exception: footnote 3; e_floor: no part holds a sample
    at rest). ``selection`` (a name of :data:`SELECTIONS`, or None) is only recorded. Per selected part [t_a, t_b]
    (rows of the store), :func:`warpgran.analysis.metrics.block_metrics` over that replica's
    counters gives E, N_c, t_c, multi_c, t_multi per particle in the system and N_w, t_w, multi_w
    per particle *of the bottom layer* (thesis: "the collision rate ... between the particles and
    the slope per particle in the bottom layer"): the disks whose ``disk_contact_steps_floor``
    grew over the part (snapshot resolution, :func:`_bottom_layer`). Parts are combined weighted
    by their duration (errors: the block errors of each part, combined as independent).

    If no part qualifies in any sample (e.g. a run shorter than ``min_duration``), the metrics are
    taken over the whole window t >= t_start of all samples (pooled, the bottom layer being the
    disks that touched the floor in the window) and ``steady_selected`` is False
    (``fallback_whole_window`` True).

    Returns the metrics plus ``parts`` (a list of {sample, seed, t_start, t_end, E_mean,
    n_bottom}), ``n_parts``, ``samples_selected`` (indices of samples with a part),
    ``selected_time``, ``sample_E_mean`` (each sample's E over the window) and ``n_bottom``.
    """
    from ..metrics import NAMES, block_metrics

    reps = ds.attrs.get("replicas") or [{"seed": None}] * ds.sizes["replica"]
    R = int(ds.sizes["replica"])
    raw = {k: ds[k].values for k in _SERIES}
    t = raw["time"]
    rep_of = ds["replica_of"].values
    win = t >= t_start - 1e-12
    per_part, weights, parts, sample_e = [], [], [], []
    sys_names = ("E", "N_c", "t_c", "multi_c", "t_multi")
    wall_names = ("N_w", "t_w", "multi_w")

    def part_metrics(r_list, ia, ib):
        """Metrics over rows ia..ib of the replicas r_list (pooled), and the bottom-layer size."""
        disks = np.flatnonzero(np.isin(rep_of, r_list))
        n_sys = disks.size
        ser = {"time": t[ia:ib + 1], "step": raw["step"][ia:ib + 1]}
        for k in _SERIES[2:]:
            ser[k] = raw[k][ia:ib + 1][:, r_list].sum(axis=1)
        bottom, _ = _bottom_layer(ds, disks, float(t[ia]), float(t[ib]))
        n_bot = int(bottom.size)
        m_sys = block_metrics(ser, n_sys, tau_c, tau_w, float(t[ia]), n_blocks)
        m_bot = block_metrics(ser, max(n_bot, 1), tau_c, tau_w, float(t[ia]), n_blocks)
        m = {k: m_sys[k] for k in sys_names}
        m.update({k + "_err": m_sys[k + "_err"] for k in sys_names})
        m.update({k: m_bot[k] for k in wall_names})
        m.update({k + "_err": m_bot[k + "_err"] for k in wall_names})
        return m, n_bot

    for r in range(R):
        e_r = ds["energy"].values[:, r]
        tw, ew = t[win], e_r[win]
        sample_e.append(_tmean(tw, ew) if tw.size > 1 else math.nan)
        if tw.size < 2:
            continue
        found, _ = steady_parts(tw, ew, width=width, min_duration=min_duration,
                                e_range=None if e_range is None else tuple(e_range),
                                soft_exception=soft_exception, method=method, e_floor=e_floor)
        for ta, tb, emean in found:
            ia, ib = int(np.searchsorted(t, ta - 1e-12)), int(np.searchsorted(t, tb + 1e-12) - 1)
            if ib - ia < 2:
                continue
            m, n_bot = part_metrics([r], ia, ib)
            per_part.append(m)
            weights.append(tb - ta)
            parts.append({"sample": r, "seed": reps[r].get("seed"), "t_start": ta, "t_end": tb,
                          "E_mean": emean, "n_bottom": n_bot})
    out = {"steady_selected": bool(parts), "fallback_whole_window": not parts, "parts": parts,
           "n_parts": len(parts), "samples_selected": sorted({p["sample"] for p in parts}),
           "n_samples": R, "selected_time": float(sum(weights)), "sample_E_mean": sample_e,
           "selection": {"name": selection, "width": width, "min_duration": min_duration,
                         "e_range": None if e_range is None else list(e_range), "method": method,
                         "soft_exception": bool(soft_exception), "e_floor": e_floor}}
    if parts:
        out.update(_combine(per_part, weights, NAMES))
        out["n_bottom"] = float(np.average([p["n_bottom"] for p in parts], weights=weights))
    else:
        idx = np.flatnonzero(win)
        m, n_bot = part_metrics(list(range(R)), int(idx[0]), int(idx[-1]))
        out.update({k: m[k] for k in NAMES})
        out.update({k + "_err": m[k + "_err"] for k in NAMES})
        out["n_bottom"] = n_bot / R
        out["window"] = [float(t[idx[0]]), float(t[idx[-1]])]
    return out


def frictional_flow(run_dir, store_path, cfg, mat) -> dict:
    """Section 4.3.3 (figures 4.8-4.10): run.replicas samples (seeds seed, seed+1, ...), each
    sample's E-bar(t) over t >= run.t_avg_start cut into steady parts by the selection of
    experiment.params (:func:`frictional_selection`: ``selection`` thesis by default, width 0.45,
    min_duration 500, e_range [0.4, 0.8], method strict, e_floor :data:`E_AT_REST`;
    soft_exception null = automatic, footnote 3, for k_n <= :data:`SOFTEST_K_N`; ``selection``
    flowing: the relaxed selection of figure 4.10's exponents) and the metrics averaged over the
    selected parts only, with N_w, t_w, multi_w per particle of the bottom layer
    (:func:`frictional_metrics`). When no part qualifies, ``steady_selected`` is False and the
    metrics are over the whole window (a ci-scale run, far shorter than one 500-time-unit part,
    always falls back). Figures: energy.png (Fig. 4.8: E(t) of each sample, the selected parts
    shaded), profiles.png (Fig. 4.9: n(y), u(y) of sample 0 over the window), snapshot.png."""
    from ...render import draw_snapshot
    from ..profiles import layer_profiles

    sel = frictional_selection(_params(cfg, {}), mat.k_n)
    ds = _open(store_path)
    t0 = float(cfg.run.t_avg_start)
    out = frictional_metrics(ds, mat.tau_c, mat.tau_w, t0, **sel)
    t = ds["time"].values
    e = ds["energy"].values
    out["E_final"] = float(e[-1].mean())
    out["t_end"] = float(t[-1])
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    reps = ds.attrs.get("replicas") or []
    for r in range(e.shape[1]):
        seed = reps[r].get("seed") if r < len(reps) else None
        line, = ax.plot(t, e[:, r], lw=0.9, label=f"sample {r + 1} (seed {seed})")
        for part in out["parts"]:
            if part["sample"] == r:
                ax.axvspan(part["t_start"], part["t_end"], color=line.get_color(), alpha=0.15)
    if sel["e_range"] is not None:
        for v in sel["e_range"]:
            ax.axhline(v, color="0.6", lw=0.6, ls="--")
    ax.axvline(t0, color="k", lw=0.6, ls=":")
    ax.set_xlabel(T_LABEL)
    ax.set_ylabel(label("kinetic energy per particle E(t)", "energy"))
    how = ("%s selection, steady parts shaded" % sel["selection"] if out["steady_selected"]
           else "no steady part (width < %g over > %g): metrics over the whole window"
           % (sel["width"], sel["min_duration"]))
    ax.set_title(figure_title(ds.attrs, "Fig. 4.8", f"frictional flow, $k_n$ = {mat.k_n:.3g}; {how}"), fontsize=9)
    ax.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "energy.png"), dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5, 5))
    draw_snapshot(ds, snap=-1, ax=ax)
    add_units(ax)
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "snapshot.png"), dpi=120)
    plt.close(fig)
    try:
        prof = layer_profiles(ds, t0, math.inf, origin="floor", replica=0, n_blocks=5)
        _profiles_figure(prof, os.path.join(run_dir, "profiles.png"),
                         figure_title(ds.attrs, "Fig. 4.9", f"frictional flow, sample 1, $k_n$ = {mat.k_n:.3g}, "
                                      f"{prof.attrs['n_snapshots']} snapshots from t = {prof.attrs['t_first']:.4g}"))
        out.update(_profile_metrics(prof))
    except ValueError as exc:
        out["profiles_error"] = str(exc)
    return out
