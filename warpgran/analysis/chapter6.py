"""Chapter 6 analyses: the phase diagram's classification (section 6.2), the uniform-flow
onset (figure 6.2), the clustering order parameter and its onset time (section 6.3).

Classification rule (section 6.2): a system is *accelerated* if E-bar(t) exceeds 500 by
t = 20000, *stopped* if E-bar reaches zero, *uniform* flow otherwise. "Reaches zero" is
E-bar < ``e_stopped`` = 1e-6 here (resting disks on the bumpy floor lose their energy
exponentially; 1e-6 is far below any flowing state, E = O(1) to O(10)). A point of the diagram
takes the behaviour of more than half of its trials, else "mixed".

Order parameter: A(t) = max_{k >= 1} |rho_k| / rho_0, the amplitude of the largest Fourier
mode of the density binned along the slope relative to the mean. It is ~ 1/sqrt(N) for
disks placed uniformly at random and 1 for all disks in one bin (a single packed cluster).
The onset time is the first time A(t) stays above ``threshold`` (default: 3 times its median
over the first ``baseline`` fraction of the run, at least 0.3) for ``hold`` consecutive rows.
"""

from __future__ import annotations

import numpy as np

from .common import T_LABEL, UNITS, add_units, figure_title, label, scale_note
from .modes import mode_amplitudes, mode_position, order_parameter, phase_speed, running_mean  # noqa: F401 (chapter6.* names)

PHASE_DEFAULTS = {"e_accelerated": 500.0, "e_stopped": 1e-6, "t_decide": 20000.0}
BEHAVIOURS = ("accelerated", "uniform", "stopped")


def classify_phase(time, energy, e_accelerated=500.0, e_stopped=1e-6, t_decide=20000.0, t_planned=None):
    """(behaviour, decision time) of one E-bar(t) series by the section 6.2 rule.

    The decision time is when E first exceeded ``e_accelerated`` or fell below ``e_stopped``;
    for uniform flow it is the last time looked at (min(t_end, t_decide)). ``t_planned``: the
    run's configured end; a series that stops before min(t_planned, t_decide) without a decision
    (an interrupted run) is "undecided", not "uniform"."""
    time = np.asarray(time, float)
    energy = np.asarray(energy, float)
    sel = time <= t_decide + 1e-9
    t, e = time[sel], energy[sel]
    acc = np.flatnonzero(e > e_accelerated)
    stop = np.flatnonzero((e < e_stopped) & (t > 0))
    first_acc = acc[0] if acc.size else None
    first_stop = stop[0] if stop.size else None
    if first_acc is not None and (first_stop is None or first_acc <= first_stop):
        return "accelerated", float(t[first_acc])
    if first_stop is not None:
        return "stopped", float(t[first_stop])
    if t_planned is not None and t[-1] < min(float(t_planned), t_decide) * (1 - 1e-9) - 1e-9:
        return "undecided", float(t[-1])
    return "uniform", float(t[-1])


def majority(labels) -> str:
    """The behaviour of more than half of the trials, else "mixed" (figure 6.3's rule)."""
    labels = list(labels)
    for b in BEHAVIOURS + ("undecided",):
        if sum(1 for x in labels if x == b) > 0.5 * len(labels):
            return b
    return "mixed"


def onset_time(time, a, threshold=None, baseline=0.05, late=0.25, hold=5):
    """(onset time, threshold): the first time the order parameter A(t) stays above the
    threshold for ``hold`` rows (None if never).

    Default threshold: half-way between the early level (median of A over the first
    ``baseline`` fraction of the rows, the uniform stage) and the late plateau (median over the
    last ``late`` fraction), when the plateau is a cluster (> 0.3 and > 3x the early level);
    otherwise 0.3 or 3x the early level, whichever is larger (then a run that never clusters
    gives None)."""
    time, a = np.asarray(time, float), np.asarray(a, float)
    if threshold is None:
        n0 = max(3, int(baseline * a.size))
        a0 = float(np.median(a[1:n0])) if a.size > 3 else 0.0
        a1 = float(np.median(a[-max(3, int(late * a.size)):]))
        if a1 > 0.3 and a1 > 3.0 * a0:
            threshold = 0.5 * (a0 + a1)
        else:
            threshold = max(0.3, 3.0 * a0)
    above = a > threshold
    run = 0
    for i, flag in enumerate(above):
        run = run + 1 if flag else 0
        if run >= hold:
            return float(time[i - hold + 1]), float(threshold)
    return None, float(threshold)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def uniform_flow_onset(run_dir, store_path, cfg, mat) -> dict:
    """Figure 6.2: E-bar(t) on a log axis, one colour per density (several trials of a density
    share it); metrics per replica (``rho``, ``E_final``, ``growth_last_half``) and per density
    (``by_density``): the trials, how many the section 6.2 rule calls accelerated (E-bar > 500,
    :func:`classify_phase`) and when, and for the others the median over trials of E-bar's mean
    over the run's second half. A trial of a phase-diagram batch is frozen once decided, so its
    curve ends flat at its decision."""
    import os

    import xarray as xr

    plt = _plt()
    ds = xr.open_zarr(store_path, consolidated=False)
    reps = ds.attrs["replicas"]
    t = ds["time"].values
    e = ds["energy"].values
    fig, ax = plt.subplots(figsize=(6.4, 4))
    out = {"rho": [], "E_final": [], "growth_last_half": []}
    half = np.searchsorted(t, 0.5 * t[-1])
    late = t > 0.02 * t[-1]  # skip the fall from rest, which would dominate the log axis
    rhos = sorted({round(float(row["rho"]), 6) for row in reps})
    params = (cfg.experiment.get("params") or {}) if cfg is not None else {}
    e_acc = float(params.get("e_accelerated", PHASE_DEFAULTS["e_accelerated"]))
    by = {r: {"rho": r, "trials": 0, "accelerated": 0, "accelerated_at": [], "bounded_E_bar": []} for r in rhos}
    labelled = set()
    for r, row in enumerate(reps):
        rho = round(float(row["rho"]), 6)
        k = rhos.index(rho)
        kw = {"label": f"rho = {rho:.2f}"} if rho not in labelled else {}
        labelled.add(rho)
        ax.plot(t[late], e[late, r], lw=0.6 if len(reps) > len(rhos) else 1.0, color=f"C{k % 10}",
                alpha=0.7 if len(reps) > len(rhos) else 1.0, **kw)
        out["rho"].append(row["rho"])
        out["E_final"].append(float(e[-1, r]))
        out["growth_last_half"].append(float(np.mean(e[-5:, r]) / max(np.mean(e[half:half + 5, r]), 1e-300)))
        beh, t_dec = classify_phase(t, e[:, r], e_accelerated=e_acc, e_stopped=-1.0, t_decide=float("inf"))
        d = by[rho]
        d["trials"] += 1
        if beh == "accelerated":
            d["accelerated"] += 1
            d["accelerated_at"].append(t_dec)
        else:
            d["bounded_E_bar"].append(float(e[half:, r].mean()))
    ax.axhline(e_acc, color="k", lw=0.5, ls=":")
    ax.set_yscale("log")
    ax.set_xlabel(T_LABEL)
    ax.set_ylabel(label(r"kinetic energy per disk $\bar E(t)$", "energy"))
    ax.legend(frameon=False, fontsize=8)
    ax.set_title(figure_title(ds.attrs, "Fig. 6.2", "L = %.4g, sin theta = %.2f" % (ds.attrs["L"], reps[0]["sin_theta"])))
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "energy_vs_density.png"), dpi=120)
    plt.close(fig)
    print(f"{'rho':>6} {'trials':>6} {'accelerated (E-bar > %g)' % e_acc:>26} {'at t (median)':>14} "
          f"{'bounded: E-bar over the 2nd half, median (range)':>50}")
    for d in by.values():
        b = d["bounded_E_bar"]
        d["accelerated_at_median"] = float(np.median(d["accelerated_at"])) if d["accelerated_at"] else None
        d["bounded_E_bar_median"] = float(np.median(b)) if b else None
        at = "-" if not d["accelerated_at"] else f"{d['accelerated_at_median']:.0f}"
        bnd = "-" if not b else f"{np.median(b):.3g} ({min(b):.3g}-{max(b):.3g})"
        print(f"{d['rho']:>6.2f} {d['trials']:>6} {d['accelerated']:>26} {at:>14} {bnd:>50}")
    out["by_density"] = list(by.values())
    return out


def fundamental_diagram_fit(rho, u, u_err=None, rho_at=1.0) -> dict:
    """The flux q(rho) = rho u(rho) of uniform flows, and the kinematic wave speed
    c(rho) = dq/drho: a density perturbation of a flow whose local flux follows q(rho) travels
    at c (mass conservation, d rho / dt + d q(rho) / dx = 0; Lighthill-Whitham). u(rho) is fitted
    by a quadratic in rho (weighted by 1 / u_err^2 if given), so c = u + rho du/drho. Returns the
    fit's coefficients, u, q and c at ``rho_at``, and c's standard error from the fit's
    covariance."""
    rho = np.asarray(rho, float)
    u = np.asarray(u, float)
    if rho.size < 4 or np.unique(rho).size < 3:
        raise ValueError(f"{rho.size} points at {np.unique(rho).size} densities: the quadratic fit needs >= 4 points "
                         "at >= 3 densities")
    w = None if u_err is None else 1.0 / np.maximum(np.asarray(u_err, float), 1e-12)
    coef, cov = np.polyfit(rho, u, 2, w=w, cov="unscaled")
    if w is None:  # no errors given: scale by the residuals' variance (n - 3 degrees of freedom)
        cov = cov * float(np.sum((np.polyval(coef, rho) - u) ** 2)) / (rho.size - 3)
    a2, a1, a0 = coef
    r = float(rho_at)
    u_at = a2 * r * r + a1 * r + a0
    # c = d(rho u)/drho = 3 a2 r^2 + 2 a1 r + a0: linear in the coefficients
    grad = np.array([3 * r * r, 2 * r, 1.0])
    c_at = float(grad @ coef)
    return {"coefficients": [float(a2), float(a1), float(a0)], "rho_at": r, "u_at": float(u_at), "q_at": float(r * u_at),
            "c_at": c_at, "c_at_err": float(np.sqrt(grad @ cov @ grad)), "c_over_u_at": c_at / float(u_at)}


def fundamental_diagram(run_dir, store_path, cfg, mat) -> dict:
    """The uniform flows' mean velocity u-bar against density at one angle (a batch of
    replicas over scenario.rho_values, short slopes below the clustering instability's reach),
    their flux q = rho u-bar and the kinematic wave speed dq/drho (fundamental_diagram_fit),
    which the clustering analysis' cluster speed can be set beside (docs/results.md). Replicas
    classified accelerated or stopped (section 6.2's rule) are left out."""
    import os

    import xarray as xr

    plt = _plt()
    ds = xr.open_zarr(store_path, consolidated=False)
    reps, res = _classify_all(ds, dict(cfg.experiment.get("params") or {}))
    if "velocity" not in ds:
        raise ValueError(f"{store_path} has no velocity series (a store written by an earlier version of warpgran): rerun it")
    t = ds["time"].values
    win = t >= float(cfg.run.t_avg_start)
    vel = ds["velocity"].values[win]  # (rows, replica)
    per = {}
    for r, (row, (b, _)) in enumerate(zip(reps, res)):
        v = vel[:, r][np.isfinite(vel[:, r])]  # (NaN: rows written before the series existed)
        if b in ("accelerated", "stopped") or v.size == 0:
            continue
        per.setdefault(float(row["rho"]), []).append(float(np.mean(v)))
    table = [{"rho": rho, "u": float(np.mean(us)), "u_err": float(np.std(us, ddof=1) / np.sqrt(len(us)))
              if len(us) > 1 else float("nan"), "trials": len(us)} for rho, us in sorted(per.items())]
    out = {"table": table, "sin_theta": reps[0]["sin_theta"], "t_avg_start": float(cfg.run.t_avg_start)}
    rho = np.array([p["rho"] for p in table])
    u = np.array([p["u"] for p in table])
    err = np.array([p["u_err"] for p in table])
    fit = None
    try:
        fit = fundamental_diagram_fit(rho, u, err if np.isfinite(err).all() and (err > 0).all() else None)
        out.update({"fit": fit, "u_at_1": fit["u_at"], "kinematic_wave_speed_at_1": fit["c_at"],
                    "kinematic_wave_speed_at_1_err": fit["c_at_err"]})
    except ValueError as exc:
        out["fit_skipped"] = str(exc)
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
    ax[0].errorbar(rho, u, yerr=err, fmt="ko", ms=4)
    ax[1].errorbar(rho, rho * u, yerr=rho * err, fmt="ko", ms=4)
    if fit is not None:
        rr = np.linspace(rho.min(), rho.max(), 50)
        uu = np.polyval(fit["coefficients"], rr)
        ax[0].plot(rr, uu, "r-", lw=1)
        ax[1].plot(rr, rr * uu, "r-", lw=1)
        ax[1].plot(rr, fit["q_at"] + fit["c_at"] * (rr - 1.0), "b--", lw=1,
                   label=f"dq/drho at 1 = {fit['c_at']:.3g} +- {fit['c_at_err']:.2g}")
        ax[1].legend(frameon=False, fontsize=8)
    ax[0].set_xlabel(label(r"density $\bar\rho = N/L$", "density_1d"))
    ax[0].set_ylabel(label(r"mean velocity $\bar u$", "velocity"))
    ax[1].set_xlabel(label(r"density $\bar\rho = N/L$", "density_1d"))
    ax[1].set_ylabel(rf"flux $q = \bar\rho \bar u$ [{UNITS['rate']}]")
    ax[0].set_title("mean velocity", fontsize=9)
    ax[1].set_title("flux (fundamental diagram)", fontsize=9)
    fig.suptitle(f"uniform flows, sin theta = {reps[0]['sin_theta']:.2f}, L = {ds.attrs['L']:.4g}"
                 f"{scale_note(ds.attrs)}", fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "fundamental_diagram.png"), dpi=120)
    plt.close(fig)
    return out


def _classify_all(ds, params):
    reps = ds.attrs["replicas"]
    t = ds["time"].values
    e = ds["energy"].values
    p = {**PHASE_DEFAULTS, **params}
    t_planned = None if ds.attrs.get("stopped_early_at") is not None else ds.attrs.get("t_end")
    res = [classify_phase(t, e[:, r], p["e_accelerated"], p["e_stopped"], p["t_decide"], t_planned)
           for r in range(len(reps))]
    return reps, res


def phase_point(run_dir, store_path, cfg, mat) -> dict:
    import xarray as xr

    ds = xr.open_zarr(store_path, consolidated=False)
    reps, res = _classify_all(ds, dict(cfg.experiment.get("params") or {}))
    labels = [b for b, _ in res]
    return {"behaviour": majority(labels), "t_decision": float(np.mean([t for _, t in res])),
            "behaviours": labels, "sin_theta": reps[0]["sin_theta"], "rho": reps[0]["rho"],
            "stopped_early_at": ds.attrs.get("stopped_early_at")}


def phase_diagram(run_dir, store_path, cfg, mat) -> dict:
    """Figure 6.3: each trial classified; a point labelled by the majority of its trials."""
    import os

    import xarray as xr

    plt = _plt()
    ds = xr.open_zarr(store_path, consolidated=False)
    reps, res = _classify_all(ds, dict(cfg.experiment.get("params") or {}))
    points = {}
    for row, (b, _) in zip(reps, res):
        points.setdefault((row["sin_theta"], row["rho"]), []).append(b)
    table = []
    for (st, rho), labels in sorted(points.items()):
        frac = {b: labels.count(b) / len(labels) for b in BEHAVIOURS + ("undecided",)}
        table.append({"sin_theta": st, "rho": rho, "behaviour": majority(labels), "trials": len(labels), **frac})
    style = {"accelerated": dict(marker="s", mfc="none", mec="k"), "uniform": dict(marker="s", mfc="k", mec="k"),
             "stopped": dict(marker="+", color="k"), "mixed": dict(marker="x", color="0.5"),
             "undecided": dict(marker="s", mfc="0.7", mec="0.7")}
    fig, ax = plt.subplots(figsize=(6.8, 4.5))
    for b, st in style.items():
        pts = [(p["sin_theta"], p["rho"]) for p in table if p["behaviour"] == b]
        if pts:
            xs, ys = zip(*pts)
            ax.plot(xs, ys, ls="none", ms=8, label=b, **st)
    ax.set_xlabel(r"slope $\sin\theta$")
    ax.set_ylabel(label(r"density $\bar\rho = N/L$", "density_1d"))
    ax.legend(frameon=False, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    t_last = float(ds["time"].values[-1])
    t_plan = float(ds.attrs.get("t_end", t_last))
    reached = "" if t_last >= t_plan - 1e-9 or ds.attrs.get("stopped_early_at") else f", run to t = {t_last:.0f} of {t_plan:.0f}"
    ax.set_title(figure_title(ds.attrs, "Fig. 6.3", "L = %.4g%s" % (ds.attrs["L"], reached)))
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "phase_diagram.png"), dpi=120)
    plt.close(fig)
    with open(os.path.join(run_dir, "phase_diagram.csv"), "w") as fh:
        fh.write("sin_theta,rho,behaviour,trials,accelerated,uniform,stopped,undecided\n")
        for p in table:
            fh.write(f"{p['sin_theta']},{p['rho']},{p['behaviour']},{p['trials']},{p['accelerated']:.3f},"
                     f"{p['uniform']:.3f},{p['stopped']:.3f},{p['undecided']:.3f}\n")
    return {"points": table, "stopped_early_at": ds.attrs.get("stopped_early_at")}


def clustering(run_dir, store_path, cfg, mat) -> dict:
    """Figures 6.4-6.5: the generic figures, snapshots with the local density below, and the
    order parameter A(t) with the onset time it implies."""
    import os

    import xarray as xr

    from .basic import generic
    from ..render import draw_snapshot

    plt = _plt()
    out = generic(run_dir, store_path, cfg, mat)
    ds = xr.open_zarr(store_path, consolidated=False)
    t = ds["time"].values
    dens = ds["density"].values  # (time, replica, xbin)
    a_all = order_parameter(dens)  # (time, replica)
    kick = ds.attrs.get("perturbed")
    a_on = a_all
    if kick:  # a kick's own spike of A is no onset: count only clusters standing KICK_ONSET_DELAY after it
        a_on = a_all.copy()
        delay = min(KICK_ONSET_DELAY, 0.5 * (float(t[-1]) - float(kick["t"])))  # (a short run: half its rest)
        a_on[t < float(kick["t"]) + delay] = 0.0
    onsets = [onset_time(t, a_on[:, r]) for r in range(a_all.shape[1])]
    a = a_all[:, 0]
    t_on, thr = onsets[0]
    fig, ax = plt.subplots(figsize=(6, 3))
    if a_all.shape[1] > 1:  # a batch of seeds: every replica's A(t), replica 0 on top
        for r in range(1, a_all.shape[1]):
            ax.plot(t, a_all[:, r], lw=0.6, color="0.6")
    ax.plot(t, a, lw=1)
    ax.axhline(thr, color="0.5", ls=":", lw=1)
    if t_on is not None:
        ax.axvline(t_on, color="r", lw=1, label=f"onset t = {t_on:.4g}")
        ax.legend(frameon=False)
    ax.set_xlabel(T_LABEL)
    ax.set_ylabel(r"order parameter $A(t) = \max_k |\rho_k| / \rho_0$")
    ax.set_title("the clustering order parameter" + scale_note(ds.attrs), fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "order_parameter.png"), dpi=120)
    plt.close(fig)
    out.update({"order_parameter_final": float(a[-1]), "order_parameter_max": float(a.max()),
                "onset_time": t_on, "onset_threshold": thr})
    out = _batch_onsets(out, onsets, t, a_on)
    if kick:
        out["onset_from"] = float(kick["t"]) + delay
    out.update(_kinematics(ds, t, a_all, onsets, run_dir, plt))
    if ds.attrs.get("perturbed"):
        # a kicked batch mixes amplitudes: its replicas are no one ensemble for the linear or the
        # stable stage; each amplitude's response instead
        out.update(_kick_stage(t, dens, float(ds.attrs["L"]), ds.attrs["perturbed"]))
    else:
        out.update(_linear_stage(t, dens, ds["xbin"].values, float(ds.attrs["L"])))
        if not out.get("replicas_clustered"):
            out.update(_stable_stage(t, dens, float(ds.attrs["L"])))
    # snapshots at the thesis' times (t = 0, 1500, 5000), scaled to this run's length
    snap_t = ds["snap_time"].values if "snap_time" in ds else np.zeros(0)
    if snap_t.size == 0:
        return out
    wanted = [0.0, 0.3 * t[-1], t[-1]]
    idx = [int(np.argmin(np.abs(snap_t - w))) for w in wanted]
    fig, axes = plt.subplots(2 * len(idx), 1, figsize=(10, 2.2 * len(idx)),
                             gridspec_kw={"height_ratios": [1.4, 0.6] * len(idx)})
    xb = ds["xbin"].values
    for k, s in enumerate(idx):
        enlarge = 10.0 if ds.attrs["L"] > 200 else 1.0
        draw_snapshot(ds, snap=s, ax=axes[2 * k], enlarge=enlarge, colorbar=False)
        add_units(axes[2 * k])
        if k == 0:
            axes[0].set_title(figure_title(ds.attrs, "Fig. 6.5", axes[0].get_title()), fontsize=9)
        row = int(np.argmin(np.abs(t - snap_t[s])))
        axes[2 * k + 1].plot(xb, ds["density"].values[row, 0], lw=1, color="k")
        axes[2 * k + 1].set_xlim(0, ds.attrs["L"])
        axes[2 * k + 1].set_ylabel(label("density", "density_1d"))
        axes[2 * k + 1].set_xlabel(label("position along the slope x", "length"))
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "snapshots.png"), dpi=110)
    plt.close(fig)
    return out


#: the cluster's kinematics are measured from this long after the onset (the cluster formed)
#: to the run's end, if that leaves at least KINEMATICS_MIN_ROWS rows
KINEMATICS_AFTER_ONSET = 200.0
KINEMATICS_MIN_ROWS = 50


def _kinematics(ds, t, a_all, onsets, run_dir, plt) -> dict:
    """cluster_kinematics for every replica with a cluster, where the store has the flux (a
    store written before it has NaN there); replica 0's values, the batch's medians and a
    figure (flux against density, with the travelling wave's line)."""
    import os

    if "flux" not in ds:
        return {}
    flux = ds["flux"].values  # (time, replica, xbin)
    dens = ds["density"].values
    res = []
    for r, (t_on, _) in enumerate(onsets):
        ok = np.isfinite(flux[:, r]).all(axis=1)
        if t_on is None or not ok.any():
            res.append(None)
            continue
        t_from = max(t_on + KINEMATICS_AFTER_ONSET, float(t[ok][0]))
        rows = ok & (t >= t_from)
        if rows.sum() < KINEMATICS_MIN_ROWS:
            res.append(None)
            continue
        res.append(cluster_kinematics(t[rows], dens[rows, r], flux[rows, r], ds["xbin"].values, ds.attrs["L"],
                                      t_from))
    got = [m for m in res if m is not None]
    if not got:
        return {}
    out = {"cluster_kinematics": res}
    for key in ("speed", "wave_speed", "through_flux", "mean_velocity", "speed_over_mean_velocity"):
        out[f"cluster_{key}"] = float(np.median([m[key] for m in got]))
    m0 = next(m for m in res if m is not None)
    r0 = res.index(m0)
    rows = (t >= m0["t_from"]) & np.isfinite(flux[:, r0]).all(axis=1)
    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    dr, fr = dens[rows, r0].ravel(), flux[rows, r0].ravel()
    ax.plot(dr, fr, ",", color="0.7", alpha=0.4)
    ax.plot(m0["profile_density"], m0["profile_flux"], "k.", ms=4, label="profile in the cluster's frame (bins)")
    rr = np.linspace(0, dens[rows, r0].max(), 10)
    ax.plot(rr, m0["wave_speed"] * rr + m0["through_flux"], "r-", lw=1,
            label=f"flux = {m0['wave_speed']:.3g} rho + {m0['through_flux']:.3g}\ncluster speed {m0['speed']:.3g}, "
                  f"mean velocity {m0['mean_velocity']:.3g}")
    ax.set_xlabel(label("density (disks per unit length)", "density_1d"))
    ax.set_ylabel(f"flux along the slope [{UNITS['rate']}]")
    ax.set_title(f"replica {r0}, t >= {m0['t_from']:.0f}{scale_note(ds.attrs)}", fontsize=9)
    ax.legend(frameon=False, fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "cluster_flux.png"), dpi=120)
    plt.close(fig)
    return out


#: the linear stage's growth rate needs a batch of at least this many replicas; its window
#: starts at LINEAR_T0, after the start-up transient (or at a tenth of a run no longer than
#: 2 LINEAR_T0: dispersion.linear_window_start, the rule growth_comparison uses too) and ends
#: where the replicas' mean power of the strongest mode passes LINEAR_P_MAX (rms A = 0.2)
LINEAR_MIN_REPLICAS = 4
LINEAR_T0 = 300.0
LINEAR_P_MAX = 0.04


def _linear_stage(t, dens, xbin, L) -> dict:
    """The uniform flow's linear instability from a batch of seeds
    (warpgran.analysis.dispersion, docs/results.md): the growth rate of the k = 1 mode's
    ensemble-mean power and its phase speed (median over replicas) while the modulation is
    small. Empty for fewer than LINEAR_MIN_REPLICAS replicas or a window of fewer than 5 rows."""
    from .dispersion import linear_stage, linear_window_start

    if dens.shape[1] < LINEAR_MIN_REPLICAS or dens.shape[-1] < 3:
        return {}
    try:
        rows = linear_stage(t, dens, xbin, L, modes=(1,), t0=linear_window_start(t[-1], LINEAR_T0),
                            p_max=LINEAR_P_MAX)
    except ValueError:
        return {}
    if not rows:
        return {}
    g = rows[0]
    return {"linear_growth_rate": g["sigma"], "linear_growth_rate_err": g["sigma_err"],
            "linear_window": [g["t0"], g["t1"]], "linear_wave_speed": g["speed"],
            "linear_replicas": g["replicas"]}


#: a stable batch's k = 1 damping: from STABLE_T0 (or a fifth of a shorter run) to the end; reported
#: only where the mode's power is stationary (second half over first half <= STABLE_MAX_RATIO)
STABLE_T0 = 500.0
STABLE_MAX_RATIO = 1.5


def _stable_stage(t, dens, L) -> dict:
    """The k = 1 mode's damping rate and phase speed in a batch whose uniform flow is stable
    (dispersion.mode_relaxation: the replicas' autocorrelation of the mode, Onsager's
    regression; docs/results.md, "The stable side"). There the growth rate of the mean power says
    only sigma <= 0 (``linear_growth_rate`` ~ 0). Called for batches in which no replica
    clustered; empty for fewer than LINEAR_MIN_REPLICAS replicas, a mode relaxing too fast to
    fit, or a power that is not stationary (a growing batch)."""
    from .dispersion import mode_relaxation

    if dens.shape[1] < LINEAR_MIN_REPLICAS or dens.shape[-1] < 3:
        return {}
    try:
        r = mode_relaxation(t, dens, L, 1, t0=min(STABLE_T0, 0.2 * float(t[-1])))
    except ValueError:
        return {}
    if not r["stationarity"] <= STABLE_MAX_RATIO:
        return {}
    return {"stable_damping_rate": r["gamma"], "stable_damping_rate_err": r["gamma_err"],
            "stable_damping_rate_sys": r["gamma_sys"],
            "stable_wave_speed": r["speed"], "stable_wave_speed_err": r["speed_err"],
            "stable_window": [r["t0"], r["t1"]], "stable_lags": [r["lag_lo"], r["lag_hi"]],
            "stable_stationarity": r["stationarity"], "stable_stationarity_err": r["stationarity_err"],
            "stable_replicas": r["replicas"]}


#: in a kicked batch, onsets count from this long after the kick (a density kick of A = 0.8 puts
#: |a_1| at ~0.4, and a damped mode takes ~150 to fall below 0.3 at L = 501)
KICK_ONSET_DELAY = 300.0


def kick_amplitudes(kick) -> list[float]:
    """Each replica's amplitude from a store's ``perturbed`` attribute (``du_replica`` in stores
    written before the density kick was added)."""
    return list(kick.get("amplitude_replica", kick.get("du_replica")))


def _kick_stage(t, dens, L, kick) -> dict:
    """A kicked batch's response by amplitude (config ``perturb``; dispersion.kick_response):
    lists over the sorted amplitudes ``kick_amplitude`` of the coherent response's rate, speed
    and power rate (with bootstrap errors), its peak, and the replicas that end clustered; the
    ``kick_linear_*`` keys: the response per unit amplitude pooled over the kicked groups in
    which none clustered. The windows shrink
    to what the run holds (noise: up to 200 before the kick; fit: up to 300; end: the last
    100, at most a tenth of the time after the kick)."""
    from .dispersion import kick_response

    t_kick = float(kick["t"])
    after = float(t[-1]) - t_kick
    noise = min(200.0, t_kick - float(t[0]))
    if noise <= 0 or after <= 0:
        return {}
    try:
        rows = kick_response(t, dens, L, int(kick["mode"]), t_kick, kick_amplitudes(kick), noise_window=noise,
                             twin_replica=kick.get("twin_replica"),
                             fit_window=min(300.0, 0.5 * after), end_window=min(100.0, 0.1 * after))
    except ValueError:
        return {}

    def clean(v):
        return None if not np.isfinite(v) else float(v)

    out = {"kick_t": t_kick, "kick_mode": int(kick["mode"]), "kick_noise_amplitude": rows[0]["noise_amplitude"],
           "kick_kind": str(kick.get("kind", "velocity")), "kick_paired": bool(kick.get("paired", False))}
    lin = [r for r in rows if r["amplitude"] == "linear"]
    rows = [r for r in rows if r["amplitude"] != "linear"]
    keys = ("rate", "rate_err", "speed", "speed_err", "power_rate", "power_rate_err", "peak", "t_peak")
    out["kick_amplitude"] = [float(r["amplitude"]) for r in rows]
    out["kick_replicas"] = [int(r["replicas"]) for r in rows]
    out["kick_clustered"] = [int(r["clustered"]) for r in rows]
    for key in keys:
        out[f"kick_{key}"] = [clean(r[key]) for r in rows]
    if lin:
        out["kick_linear_replicas"] = int(lin[0]["replicas"])
        for key in keys[:6]:
            out[f"kick_linear_{key}"] = clean(lin[0][key])
    return out


#: fixed threshold of A(t) for comparing the onsets of a batch (uniform flow: A ~ 0.06 at
#: L = 1002; one cluster: A ~ 0.55): unlike the half-way rule it does not depend on how far
#: each run got
BATCH_ONSET_A = 0.3


def cluster_kinematics(time, density, flux, xbin, L, t_from, k=1) -> dict:
    """How a travelling cluster moves (beyond the thesis, which notes that "this cluster travels
    the system with almost constant velocity"), from one replica's rows at t >= ``t_from``:

    - ``speed`` c: the drift of the cluster's centre, x_c(t) = -arg(rho_k(t)) L / (2 pi k) with
      rho_k = sum_x rho(x, t) exp(-2 pi i k x / L) (unwrapped; a least-squares line through
      x_c(t));
    - ``wave_speed`` and ``through_flux`` j: the line flux = c' rho + j through the profiles
      of density and flux averaged in the cluster's frame (each row's bins shifted by x_c(t),
      to the nearest bin). Mass conservation, d rho / dt + d flux / dx = 0, makes a profile that
      travels unchanged at speed c obey flux - c rho = const across x, so c' should equal c (a
      check of the measurement). j is the disks per unit time that cross the cluster in its own
      frame: j > 0, the disks overtake it, entering at its back and leaving at its front;
      ``profile_density`` and ``profile_flux`` are those averaged profiles (the cluster's
      centre in the middle bin);
    - ``mean_velocity`` u-bar: the mean flux over the mean density (the disks' mean speed), and
      ``speed_over_mean_velocity`` = c / u-bar.
    """
    t = np.asarray(time, float)
    sel = t >= t_from
    if sel.sum() < 3:
        raise ValueError(f"t_from = {t_from}: fewer than 3 rows after it (the run ends at t = {t[-1]:g})")
    rho = np.asarray(density, float)[sel]
    q = np.asarray(flux, float)[sel]
    x = np.asarray(xbin, float)
    xc = mode_position(rho, x, L, k)
    c = float(np.polyfit(t[sel], xc, 1)[0])
    nb = x.size
    shift = nb // 2 - np.rint(np.mod(xc, L) / (L / nb) - 0.5).astype(int)  # the centre's bin -> the middle
    idx = (np.arange(nb)[None, :] - shift[:, None]) % nb
    rho_m = np.take_along_axis(rho, idx, axis=1).mean(axis=0)
    q_m = np.take_along_axis(q, idx, axis=1).mean(axis=0)
    slope, j = np.polyfit(rho_m, q_m, 1)
    u = float(q.mean() / rho.mean())
    return {"speed": c, "wave_speed": float(slope), "through_flux": float(j), "mean_velocity": u,
            "speed_over_mean_velocity": c / u if u != 0 else float("nan"), "t_from": float(t_from),
            "rows": int(sel.sum()), "profile_density": rho_m.tolist(), "profile_flux": q_m.tolist()}


def _batch_onsets(out: dict, onsets, t, a_all) -> dict:
    """For a batch of seeds: every replica's onset time (half-way rule, and A > BATCH_ONSET_A),
    their median and range."""
    if len(onsets) > 1:
        fixed = [onset_time(t, a_all[:, r], threshold=BATCH_ONSET_A)[0] for r in range(a_all.shape[1])]
        out["onset_times_at_fixed_A"] = fixed
        out["onset_fixed_A"] = BATCH_ONSET_A
        times = [o[0] for o in onsets]
        got = np.array([x for x in times if x is not None], float)
        out.update({
            "onset_times": times,  # per replica (seed run.seed + r); None: no cluster by t_end
            "onset_time_median": float(np.median(got)) if got.size else None,
            "onset_time_range": [float(got.min()), float(got.max())] if got.size else None,
            "replicas_clustered": int(got.size),
        })
    return out


ANALYSES = {
    "uniform_flow_onset": uniform_flow_onset,
    "phase_point": phase_point,
    "phase_diagram": phase_diagram,
    "clustering": clustering,
    "fundamental_diagram": fundamental_diagram,
}
