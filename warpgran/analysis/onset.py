"""The clustering onset of long-slope runs, replica by replica, and the coarsening of their modes
(docs/results.md, the onset's wait and growth; L = 4008).

``onset_statistics``: what sets a long-slope run's clustering onset? Waiting time against growth.

    python -m warpgran.analysis RUN_DIR [RUN_DIR ...] --analysis onset_statistics

For every replica of every run: the order parameter A(t) (modes.order_parameter: the largest
Fourier mode of the density along x over the mean), smoothed over 25 time units; the first time
it exceeds 0.15 (the "wait": the uniform stage's A is 0.06-0.18) and 0.3 (the onset, as the
clustering analysis defines it); the growth time between the two; the uniform stage's level (mean
A over t = 300-500) and the wave number that carries A at the onset. Prints a row per replica
and, over the replicas that clustered: the share of the onset's variance that the wait carries,
the rank correlation of the early level with the onset, and the quartiles of wait and growth,
for each system size (N, L) apart; and how many replicas keep a cluster to the end (A(end): the
smoothed A averaged over the last 300 time units, above 0.3); and the k = 1 mode's speed
(modes.phase_speed) while it grows (from A = 0.15 to 0.3) and once the cluster stands (from 200
after the onset). Figure onset.png: every A(t), and the same curves shifted so that they cross
0.15 at t = 0 (if the growth is one process, they collapse). Metrics: ``replicas`` (a row each).

``mode_coarsening``: which wavelength carries a long slope's density modulation, over time.

    python -m warpgran.analysis RUN_DIR --analysis mode_coarsening [--param replica=0] [--param k_max=8]
        [--param every=200] [--param smooth=25]

The mode amplitudes A_k(t) = |rho_k| / rho_0 (modes.mode_amplitudes) of one replica, smoothed
over ``smooth`` rows, and the dominant k every ``every`` time units. On a slope many unstable
wavelengths long, short waves grow first and merge into longer ones. Figure modes.png; metrics
``dominant`` (rows of t, k, wavelength).
"""

from __future__ import annotations

import numpy as np

from .common import UNITS, scale_note
from .common import plt as _plt
from .modes import mode_amplitudes, order_parameter, phase_speed, running_mean
from .studies import StudyInputError, check_params, open_group, require, run_label, save_figure

WAIT, ONSET, SMOOTH = 0.15, 0.3, 25
LATE = 300.0  # a cluster "lasts" if the smoothed A averages above ONSET over the run's last LATE time units


def smooth(a, w=SMOOTH):
    """Running mean over w rows (over the rows there are, at the ends)."""
    return running_mean(a, w)


def first_time(t, a, level, t_min=100.0):
    i = np.flatnonzero((a > level) & (t > t_min))
    return (float(t[i[0]]), int(i[0])) if i.size else (None, None)


def rows_of(run_dir):
    """A row per replica of a run (see the module docstring)."""
    g = open_group(run_dir)
    rho, t = np.asarray(g["density"], float), np.asarray(g["time"], float)
    reps = g.attrs.get("replicas") or []
    seeds = [d.get("seed") for d in reps] if len(reps) == rho.shape[1] else None
    if seeds is None and rho.shape[1] == 1:
        seeds = [g.attrs.get("seed")]
    for r in range(rho.shape[1]):
        a = smooth(order_parameter(rho[:, r, :]))
        f = np.abs(np.fft.rfft(rho[:, r, :], axis=-1))
        t_wait, _ = first_time(t, a, WAIT)
        t_on, i_on = first_time(t, a, ONSET)
        yield {
            "N": int(g.attrs.get("n_disks", 0)) // max(1, rho.shape[1]), "L": float(g.attrs.get("L", 0.0)),
            "run": f"{run_label(run_dir)}: " + (f"replica {r}" if seeds is None else f"seed {seeds[r]}"),
            "t": t, "a": a, "t_end": float(t[-1]),
            "early": float(order_parameter(rho[(t > 300) & (t < 500), r, :]).mean()),
            "wait": t_wait, "onset": t_on,
            "late": float(a[t >= t[-1] - LATE].mean()),
            # the k = 1 mode's speed while it grows (A from 0.15 to 0.3) and once the cluster stands
            "c_grow": None if t_on is None or t_wait is None else phase_speed(
                t, rho[:, r, :], np.asarray(g["xbin"]), float(g.attrs["L"]), t_wait, t_on),
            "c_late": None if t_on is None else phase_speed(
                t, rho[:, r, :], np.asarray(g["xbin"]), float(g.attrs["L"]), t_on + 200.0, t[-1]),
            "k": None if i_on is None else int(f[i_on, 1:].argmax() + 1),
        }


def _f(v):
    return "-" if v is None or not np.isfinite(v) else f"{v:.3g}"


def summarize(rows, label):
    """Print the statistics over the replicas of one size that clustered."""
    from scipy import stats

    done = [r for r in rows if r["onset"] is not None and r["wait"] is not None]
    lasting = sum(r["late"] > ONSET for r in rows)
    print(f"\n{label}: {len(done)} of {len(rows)} replicas clustered, {lasting} with a lasting cluster "
          f"(A > {ONSET} over the last {LATE:g})", end="")
    if len(done) < 3:
        print(" (too few for statistics)")
        return
    w = np.array([r["wait"] for r in done])
    o = np.array([r["onset"] for r in done])
    g = o - w
    e = np.array([r["early"] for r in done])
    rho_s, p_s = stats.spearmanr(e, o)
    print(f"; onset {o.min():.0f}-{o.max():.0f} (median {np.median(o):.0f})")
    print(f"early level A(300-500): median {np.median([r['early'] for r in rows]):.3f}")
    print(f"wait to A > {WAIT}: median {np.median(w):.0f}, quartiles {np.percentile(w, 25):.0f}-{np.percentile(w, 75):.0f}")
    print(f"growth {WAIT} -> {ONSET}: median {np.median(g):.0f}, quartiles {np.percentile(g, 25):.0f}-{np.percentile(g, 75):.0f}")
    print(f"variance of the onset: wait {np.var(w) / np.var(o):.0%}, growth {np.var(g) / np.var(o):.0%}, "
          f"covariance {2 * np.cov(w, g, bias=True)[0, 1] / np.var(o):.0%}")
    print(f"early level A(300-500) against onset: Spearman {rho_s:.2f} (p = {p_s:.3f})")
    print(f"wave number at the onset: {sorted(set(r['k'] for r in done))}")
    cg = [r["c_grow"] for r in done if r["c_grow"] is not None and np.isfinite(r["c_grow"])]
    cl = [r["c_late"] for r in done if r["c_late"] is not None and np.isfinite(r["c_late"])]
    if cg:
        print(f"k = 1 mode speed while it grows: median {np.median(cg):.3g} (quartiles {np.percentile(cg, 25):.3g}-"
              f"{np.percentile(cg, 75):.3g}); once the cluster stands: "
              + (f"median {np.median(cl):.3g} (quartiles {np.percentile(cl, 25):.3g}-{np.percentile(cl, 75):.3g})"
                 if cl else "no rows"))


def _onset_figure(rows, note, out_dir):
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    all_sizes = sorted({(r["N"], r["L"]) for r in rows})
    labelled = set()
    for r in rows:
        kw = {}
        if len(all_sizes) > 1:  # one colour per system size, else one per run
            size = (r["N"], r["L"])
            kw["color"] = f"C{all_sizes.index(size) % 10}"
            if size not in labelled:
                kw["label"] = f"N = {size[0]}, L = {size[1]:g}"
                labelled.add(size)
        ax[0].plot(r["t"], r["a"], lw=0.8, **kw)
        if r["wait"] is not None:
            ax[1].plot(r["t"] - r["wait"], r["a"], lw=0.8, color=kw.get("color"))
    if len(all_sizes) > 1:
        ax[0].legend(fontsize=8, loc="upper left")
    for x_ in ax:
        x_.axhline(WAIT, color="k", lw=0.5, ls=":")
        x_.axhline(ONSET, color="k", lw=0.5, ls="--")
        x_.set_ylim(0, 0.8)
        x_.set_ylabel(f"order parameter A(t), smoothed over {SMOOTH} rows")
    ax[0].set_xlabel(f"time t [{UNITS['time']}]")
    if len(all_sizes) > 1:
        ax[0].set_title(f"{len(rows)} long-slope runs{note}", fontsize=9)
    else:
        ax[0].set_title(f"{len(rows)} long-slope runs (N = {all_sizes[0][0]}, L = {all_sizes[0][1]:g}){note}",
                        fontsize=9)
    ax[1].set_xlabel(f"time since A first > {WAIT}, t - t_wait [{UNITS['time']}]")
    ax[1].set_xlim(-800, 1200)
    ax[1].set_title("shifted to the end of the wait", fontsize=9)
    save_figure(fig, out_dir, "onset.png", dpi=110)


def onset_statistics(run_dirs, params, out_dir) -> dict:
    """The analysis ``onset_statistics`` (see the module docstring)."""
    check_params("onset_statistics", params, {})
    rows = [r for s in run_dirs for r in rows_of(s)]
    print(f"{'run':<34} {'t_end':>6} {'A(300-500)':>10} {'wait (A>0.15)':>13} {'onset (A>0.3)':>13} {'growth':>7} {'k':>3} "
          f"{'A(end)':>6} {'c_grow':>6} {'c_late':>6}")
    for r in rows:
        grow = None if r["onset"] is None or r["wait"] is None else r["onset"] - r["wait"]
        print(f"{r['run']:<34} {r['t_end']:6.0f} {r['early']:10.3f} {str(r['wait']):>13} {str(r['onset']):>13} "
              f"{str(grow):>7} {str(r['k']):>3} {r['late']:6.2f} {_f(r['c_grow']):>6} {_f(r['c_late']):>6}")
    for size in sorted({(r["N"], r["L"]) for r in rows}):
        group = [r for r in rows if (r["N"], r["L"]) == size]
        summarize(group, f"N = {size[0]}, L = {size[1]:g}")
    _onset_figure(rows, scale_note(dict(open_group(run_dirs[0]).attrs)), out_dir)
    return {"replicas": [{k: v for k, v in r.items() if k not in ("t", "a")} for r in rows]}


MODE_DEFAULTS = {"replica": 0, "k_max": 8, "every": 200.0, "smooth": 25}


def mode_coarsening(run_dirs, params, out_dir) -> dict:
    """The analysis ``mode_coarsening`` (see the module docstring)."""
    a = check_params("mode_coarsening", params, MODE_DEFAULTS)
    if len(run_dirs) != 1:
        raise StudyInputError(f"--analysis mode_coarsening takes one run directory, not {len(run_dirs)}")
    require(a["every"] > 0, "every", a["every"], "> 0")
    require(int(a["k_max"]) >= 1, "k_max", a["k_max"], ">= 1")
    g = open_group(run_dirs[0])
    t = np.asarray(g["time"], float)
    dens = np.asarray(g["density"], float)
    require(0 <= int(a["replica"]) < dens.shape[1], "replica", a["replica"], f"0 ... {dens.shape[1] - 1}")
    rho = dens[:, int(a["replica"]), :]
    n = min(t.size, rho.shape[0])
    t, rho = t[:n], rho[:n]
    amp = mode_amplitudes(rho, int(a["k_max"]))
    w = max(1, int(a["smooth"]))
    sm = np.stack([running_mean(amp[:, k], w) for k in range(amp.shape[1])], axis=1)
    L = float(g.attrs["L"])
    print(f"{'t':>7}  " + " ".join(f"k={k + 1:<3}" for k in range(amp.shape[1])) + "  dominant k (wavelength)")
    dominant = []
    for tt in np.arange(0.0, t[-1] + 1e-9, float(a["every"])):
        i = int(np.argmin(np.abs(t - tt)))
        k = int(sm[i].argmax()) + 1
        dominant.append({"t": float(t[i]), "k": k, "wavelength": L / k})
        print(f"{t[i]:7.0f}  " + " ".join(f"{v:5.2f}" for v in sm[i]) + f"  {k} ({L / k:.0f})")
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for k in range(amp.shape[1]):
        ax.plot(t, sm[:, k], lw=1, label=f"k = {k + 1} (L/k = {L / (k + 1):.0f})")
    ax.set_xlabel(f"time t [{UNITS['time']}]")
    ax.set_ylabel(f"mode amplitude A_k(t), smoothed over {w} rows")
    ax.set_title(f"{run_label(run_dirs[0])}: L = {L:g}{scale_note(dict(g.attrs))}", fontsize=9)
    ax.legend(fontsize=7, ncol=2, frameon=False)
    save_figure(fig, out_dir, "modes.png")
    return {"dominant": dominant}


# -- growth_comparison: which of a model's choices moves the clustering onset ---------------------

def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in (d or {}).items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


#: config keys that never change a trajectory's physics (left out of the runs' labels)
_LABEL_IGNORED = ("run.device", "run.path", "run.fused", "run.fused_block", "run.block", "run.workers",
                  "run.t_end", "output.", "hydra", "resume", "extend", "overrides", "experiment.", "scale")


def choice_labels(configs: list[dict]) -> list[str]:
    """For runs of one experiment that differ in a few settings: each run's label, the keys whose
    values differ between the runs (``key=value``, comma-separated), ``reference`` for a run with
    none of them away from the first run's value. A key that some configs lack (a store written
    before the key existed) is compared only between the runs that have it, against the first of
    them: its absence is not a difference."""
    flats = [_flat(c) for c in configs]
    keys = sorted({k for f in flats for k in f})
    differing = [k for k in keys if not k.startswith(_LABEL_IGNORED)
                 and len({repr(f[k]) for f in flats if k in f}) > 1]
    base = {k: next(f[k] for f in flats if k in f) for k in differing}
    labels = []
    for f in flats:
        parts = [f"{k}={'null' if f.get(k) is None else f.get(k)}" for k in differing
                 if k in f and repr(f[k]) != repr(base[k])]
        labels.append(", ".join(parts) if parts else "reference")
    return labels


def growth_comparison(run_dirs, params, out_dir) -> dict:
    """The analysis ``growth_comparison``: long-slope batches that differ in one choice each
    (the sliding rule, alpha of eq. 6.1, the floor disks' mass, dt, ...), side by side.

        python -m warpgran.analysis REF_DIR RUN_DIR [RUN_DIR ...] --analysis growth_comparison [--param t0=300]

    Per run (a batch of replicas, seeds seed ... seed + n - 1): the linear growth rate sigma of the
    k = 1 mode's ensemble-mean power (``dispersion.linear_stage``, the clustering analysis'
    estimator: ln <P_1> = 2 sigma t + c from ``t0`` until the replicas' mean power of the
    strongest mode passes A_rms = 0.2; a run shorter than 2 t0 starts at a tenth of its length)
    with its bootstrap error; sigma over the first run's
    with the propagated error; how many replicas passed the wait (smoothed A > 0.15) and the
    onset (A > 0.3) by the run's end, and the median time of the first; the mean E-bar over
    ``t0`` <= t < the end. Labels name the config keys in which a run differs from the first.
    Figure growth.png: <P_1>(t) of every run on a log axis with its fitted exponential, and the
    replicas' mean A(t). Metrics: ``runs`` (a row each)."""
    from .dispersion import linear_stage, linear_window_start, mode_power

    p = check_params("growth_comparison", params, {"t0": 300.0, "p_max": 0.04})
    require(isinstance(p["t0"], (int, float)) and p["t0"] >= 0, "t0", p["t0"], "a number >= 0")
    require(isinstance(p["p_max"], (int, float)) and 0 < p["p_max"] < 1, "p_max", p["p_max"], "0 < p_max < 1")
    groups = [open_group(d, needs=("time", "density", "xbin", "energy")) for d in run_dirs]
    labels = choice_labels([dict(g.attrs.get("config") or {}) for g in groups])
    rows, curves = [], []
    for d, g, label in zip(run_dirs, groups, labels):
        t = np.asarray(g["time"], float)
        dens = np.asarray(g["density"], float)
        require(dens.ndim == 3 and dens.shape[1] >= 4, "run_dir", d, "batches of at least 4 replicas")
        L = float(g.attrs["L"])
        # (t0 as given: the start-up transient lasts to t ~ 100-300 at L = 1002; only a run too
        # short to reach it starts its window at a tenth of its length)
        t0 = linear_window_start(t[-1], p["t0"])
        try:
            lin = linear_stage(t, dens, np.asarray(g["xbin"], float), L, modes=(1,), t0=t0, p_max=float(p["p_max"]))
        except ValueError:
            lin = []
        a = np.stack([smooth(order_parameter(dens[:, r, :])) for r in range(dens.shape[1])], axis=1)
        waits = [first_time(t, a[:, r], WAIT)[0] for r in range(a.shape[1])]
        onsets = [first_time(t, a[:, r], ONSET)[0] for r in range(a.shape[1])]
        e = np.asarray(g["energy"], float)
        win = t >= t0
        row = {"run": run_label(d), "choice": label, "replicas": int(dens.shape[1]), "t_end": float(t[-1]),
               "dt": g.attrs.get("dt"),
               "sigma": lin[0]["sigma"] if lin else None, "sigma_err": lin[0]["sigma_err"] if lin else None,
               "window": [lin[0]["t0"], lin[0]["t1"]] if lin else None,
               "waited": int(sum(w is not None for w in waits)), "clustered": int(sum(o is not None for o in onsets)),
               "wait_median": float(np.median([w for w in waits if w is not None])) if any(w is not None for w in waits)
               else None,
               "E_bar": float(e[win].mean()) if e.size and win.any() else None}
        rows.append(row)
        curves.append((t, mode_power(dens, 1).mean(axis=1), a.mean(axis=1), lin[0] if lin else None, label))
    ref = rows[0]
    print(f"{'choice':<40} {'reps':>4} {'t_end':>6} {'sigma (k=1)':>20} {'/ reference':>14} {'A>0.15':>6} "
          f"{'A>0.3':>5} {'median wait':>11} {'E-bar':>6}")
    for r in rows:
        ratio = ratio_err = None
        if r["sigma"] is not None and ref["sigma"] not in (None, 0):
            ratio = r["sigma"] / ref["sigma"]
            ratio_err = abs(ratio) * float(np.hypot(r["sigma_err"] / r["sigma"] if r["sigma"] else 0.0,
                                                    ref["sigma_err"] / ref["sigma"]))
        r["sigma_ratio"], r["sigma_ratio_err"] = ratio, ratio_err
        sig = "-" if r["sigma"] is None else f"{r['sigma']:.3g} +- {r['sigma_err']:.2g}"
        rat = "-" if ratio is None else f"{ratio:.2f} +- {ratio_err:.2f}"
        print(f"{r['choice'][:40]:<40} {r['replicas']:>4} {r['t_end']:>6.0f} {sig:>20} {rat:>14} {r['waited']:>6} "
              f"{r['clustered']:>5} {_f(r['wait_median']):>11} {_f(r['E_bar']):>6}")
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    for i, (t, pw, am, lin, label) in enumerate(curves):
        c = f"C{i % 10}"
        ax[0].semilogy(t, pw, color=c, lw=0.9, label=label)
        if lin:
            s = (t >= lin["t0"]) & (t < lin["t1"])
            if s.any():
                ts = t[s]
                ax[0].semilogy(ts, pw[s][0] * np.exp(2 * lin["sigma"] * (ts - ts[0])), color=c, ls="--", lw=0.8)
        ax[1].plot(t, am, color=c, lw=0.9)
    ax[0].set_xlabel(f"time t [{UNITS['time']}]")
    ax[0].set_ylabel("k = 1 mode power, mean over replicas")
    ax[0].legend(fontsize=7, frameon=False)
    ax[0].set_title("dashed: the fitted linear growth", fontsize=9)
    ax[1].axhline(WAIT, color="k", lw=0.5, ls=":")
    ax[1].axhline(ONSET, color="k", lw=0.5, ls="--")
    ax[1].set_xlabel(f"time t [{UNITS['time']}]")
    ax[1].set_ylabel("order parameter A(t), smoothed, mean over replicas")
    save_figure(fig, out_dir, "growth.png", dpi=110)
    return {"runs": rows}
