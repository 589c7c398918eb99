"""The uniform flow's growth rate and wave speed against wavelength, and a Payne-Whitham fit
(warpgran.analysis.dispersion; docs/results.md, sessions 9 and 10).

    python scripts/dispersion.py STORE [STORE ...] [--t0 300] [--p-max 0.04] [--min-wavelength 450]
                                 [--noise-n 0] [--fit-m 1] [--u0 3.21] [--dqdrho 2.15] [--out FIG]
                                 [--stable STORE ...] [--stable-t0 500] [--stable-min-wavelength 200]
                                 [--fit-stable]

Stores (clustering runs' ``run.zarr``, one scene at several lengths L) are grouped by L. For
each L and each mode m whose wavelength L / m is at least ``--min-wavelength``: the growth rate
sigma of the replicas' mean power of mode m from ``--t0`` until that mean passes ``--p-max``
(ensemble_growth_rate, bootstrap error over replicas; ``--noise-n`` subtracts a stationary noise
power, as measured in a stable box, scaled by 1 / N), and the mode's phase speed over the same
window (chapter6.phase_speed per replica: median, and the standard error of the mean; where the
mode is still near the noise, that noise travels at about the flow's speed and pulls the
median up). Then the Payne-Whitham model's tau, c0 and nu fitted to the modes ``--fit-m``
(default: each box's fundamental) with u0 and dq/drho fixed (the fundamental diagram's at
rho = 1 and sin theta = 0.45 on L = 150.3 by default: docs/results.md).

The stable side (session 10): ``--stable`` stores are boxes whose modes do not grow (their
mean power is stationary: a flat power says sigma <= 0, not its value). For each of their
modes of wavelength >= ``--stable-min-wavelength``, the damping rate gamma and phase speed from
the replicas' autocorrelation of the mode from ``--stable-t0`` on (mode_relaxation: a
noise-driven linear mode's autocorrelation decays at the mode's rate), entered as sigma = -gamma; rows whose power is
not stationary (second half of the window over the first > 1.5) are marked and left out of
the figure and fit. Also each such box's relaxation time of the replicas' mean velocity
u-bar(t): the k = 0 relaxation, which the Payne-Whitham model sets to its tau. ``--fit-stable``
fits the model to both sides.
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))  # run from a checkout

import numpy as np
import zarr

from warpgran.analysis import dispersion as D


def open_store(store):
    """A run's zarr group, or a stop naming the path when it is not a run store."""
    try:
        g = zarr.open_group(store, mode="r")
    except (FileNotFoundError, ValueError, KeyError) as e:
        raise SystemExit(f"{store}: not a run store ({e}); give the run.zarr of a clustering run")
    missing = [k for k in ("time", "density", "xbin") if k not in g] + ([] if "L" in g.attrs else ["attribute L"])
    if missing:
        raise SystemExit(f"{store}: a run store needs {', '.join(missing)}, which it does not hold")
    return g


def pool(L, runs):
    """(time, density (rows, replicas, bins), xbin) of one length's stores pooled as one ensemble,
    cut to the rows all of them hold; they must share their output times and bins."""
    n = min(r[0].size for r in runs)
    t, xbin = runs[0][0][:n], runs[0][2]
    for r in runs[1:]:
        if not (np.allclose(r[0][:n], t) and r[2].shape == xbin.shape and np.allclose(r[2], xbin)):
            raise SystemExit(f"L = {L:g}: stores with different output times or bins cannot be pooled")
    return t, np.concatenate([r[1][:n] for r in runs], axis=1), xbin


def load(store):
    """(L, time, density (rows, replicas, bins), xbin, flowing disks per replica) of a store,
    cut to the rows every series holds (a killed run's last rows may be partial)."""
    g = open_store(store)
    t, rho = np.asarray(g["time"], float), np.asarray(g["density"], float)
    n = min(t.size, rho.shape[0])
    per = int(g.attrs.get("n_disks", 0)) // max(1, rho.shape[1])
    return float(g.attrs["L"]), t[:n], rho[:n], np.asarray(g["xbin"], float), per


def measure(groups, t0, p_max, min_wavelength, t1_max=None, noise_n=0.0):
    """Rows of (L, m, sigma, speed, ...) for each length's stores pooled as one ensemble.
    ``noise_n``: the stationary noise power of a mode times the disks per replica (the noise
    power falls as 1 / N), subtracted from each length's mean power (0: none)."""
    rows = []
    for L in sorted(groups):
        runs = groups[L]
        t, dens, xbin = pool(L, runs)  # dens: (rows, replicas, bins)
        noise = noise_n / runs[0][3] if noise_n > 0 and runs[0][3] > 0 else 0.0
        modes = range(1, int(L // min_wavelength) + 1)
        got = D.linear_stage(t, dens, xbin, L, modes=modes, t0=t0, p_max=p_max, t1_max=t1_max, noise=noise)
        for m in sorted(set(modes) - {r["m"] for r in got}):
            print(f"# L = {L:g}, m = {m}: window too short")
        rows += [{"L": L, **r} for r in got]
    return rows


def load_velocity(store):
    """(time, u-bar (rows, replicas)) of a store, or None for a store written before the
    ``velocity`` series (session 8)."""
    g = open_store(store)
    if "velocity" not in g:
        return None
    t, u = np.asarray(g["time"], float), np.asarray(g["velocity"], float)
    n = min(t.size, u.shape[0])
    return t[:n], u[:n]


def measure_stable(groups, vel, t0, min_wavelength, nonstationary=1.5):
    """Rows of (L, m, sigma = -gamma, speed, ...) from the autocorrelation of each mode of each
    stable length's pooled stores, and {L: u-bar relaxation} from those of its stores that have
    u-bar (stores older than session 8 have none)."""
    rows, ubar = [], {}
    for L in sorted(groups):
        t, dens, _ = pool(L, groups[L])
        for m in range(1, dens.shape[2] // 2 + 1):
            if L / m < min_wavelength:
                break
            try:
                r = D.mode_relaxation(t, dens, L, m, t0=t0)
            except ValueError as e:
                print(f"# stable L = {L:g}, m = {m}: {e}")
                continue
            sys_g = r["gamma_sys"] if np.isfinite(r["gamma_sys"]) else 0.0
            rows.append({"L": L, **r, "sigma": -r["gamma"], "sigma_err": float(np.hypot(r["gamma_err"], sys_g)),
                         "stationary": bool(r["stationarity"] <= nonstationary)})
        have = [v for v in vel.get(L, []) if v is not None]  # stores older than session 8 have no u-bar
        if have:
            nv = min(v[0].size for v in have)
            u = np.concatenate([v[1][:nv] for v in have], axis=1)
            try:
                ubar[L] = D.ensemble_relaxation(have[0][0][:nv], u, t0, lag_min=5.0)
            except ValueError as e:
                print(f"# stable L = {L:g}, u-bar: {e}")
    return rows, ubar


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("stores", nargs="+")
    ap.add_argument("--t0", type=float, default=300.0, help="the window's start (after the start-up transient)")
    ap.add_argument("--t1-max", type=float, default=None, help="the window's latest end")
    ap.add_argument("--p-max", type=float, default=0.04, help="the window ends where the mean power passes this")
    ap.add_argument("--min-wavelength", type=float, default=450.0)
    ap.add_argument("--noise-n", type=float, default=0.0,
                    help="stationary noise power of a mode x disks per replica, subtracted (a stable box's: ~2.1)")
    ap.add_argument("--fit-m", type=int, nargs="+", default=[1],
                    help="the modes the fit takes (default: each box's fundamental only; higher modes of a box "
                         "may be driven by its growing fundamental)")
    ap.add_argument("--u0", type=float, default=3.21, help="the uniform flow's mean velocity (fundamental diagram, L = 150.3)")
    ap.add_argument("--dqdrho", type=float, default=2.15, help="the kinematic wave speed dq/drho (same)")
    ap.add_argument("--min-replicas", type=int, default=4, help="fit only the lengths with this many replicas")
    ap.add_argument("--out", default=None, help="write the figure here")
    ap.add_argument("--stable", nargs="+", default=[], help="stores of stable boxes (stationary modes): their "
                    "modes' damping from the autocorrelation")
    ap.add_argument("--stable-t0", type=float, default=500.0, help="the stable boxes' window start")
    ap.add_argument("--stable-min-wavelength", type=float, default=200.0,
                    help="shorter stable modes relax within a few tens of time units, where a second branch and "
                         "free streaming still overlap them")
    ap.add_argument("--fit-stable", action="store_true", help="fit the model to the stable side too")
    a = ap.parse_args(argv)
    for name, v, ok, rng in (("--p-max", a.p_max, a.p_max > 0, "> 0"), ("--min-wavelength", a.min_wavelength,
                             a.min_wavelength > 0, "> 0"), ("--noise-n", a.noise_n, a.noise_n >= 0, ">= 0"),
                             ("--min-replicas", a.min_replicas, a.min_replicas >= 1, ">= 1"),
                             ("--u0", a.u0, a.u0 > 0, "> 0"),
                             ("--stable-min-wavelength", a.stable_min_wavelength, a.stable_min_wavelength > 0, "> 0")):
        if not ok:
            ap.error(f"{name} = {v}: allowed {rng}")
    if a.t1_max is not None and a.t1_max <= a.t0:
        ap.error(f"--t1-max = {a.t1_max}: allowed > --t0 ({a.t0})")
    if any(m < 1 for m in a.fit_m):
        ap.error(f"--fit-m = {a.fit_m}: allowed modes >= 1")
    groups = {}
    for s in a.stores:
        L, t, rho, xb, per = load(s)
        groups.setdefault(round(L, 2), []).append((t, rho, xb, per))
    rows = measure(groups, a.t0, a.p_max, a.min_wavelength, a.t1_max, a.noise_n)
    print("| L | m | wavelength | replicas | window | sigma (ensemble power) | phase speed |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['L']:g} | {r['m']} | {r['wavelength']:.0f} | {r['replicas']} | {r['t0']:.0f}-{r['t1']:.0f} | "
              f"{r['sigma']:.2e} +- {r['sigma_err']:.1e} | {r['speed']:.2f} +- {r['speed_err']:.2f} |")
    print(f"# the fit takes the rows of >= {a.min_replicas} replicas and modes m = {a.fit_m}")
    rows = [r for r in rows if r["replicas"] >= a.min_replicas and r["m"] in a.fit_m]
    stable, ubar = [], {}
    if a.stable:
        sg, vel = {}, {}
        for s in a.stable:
            L, t, rho, xb, per = load(s)
            sg.setdefault(round(L, 2), []).append((t, rho, xb, per))
            vel.setdefault(round(L, 2), []).append(load_velocity(s))
        stable, ubar = measure_stable(sg, vel, a.stable_t0, a.stable_min_wavelength)
        print("| L | m | wavelength | replicas | window | lags fitted | sigma = -gamma (autocorrelation) | phase speed | "
              "power 2nd / 1st half |")
        print("|---|---|---|---|---|---|---|---|---|")
        for r in stable:
            print(f"| {r['L']:g} | {r['m']} | {r['wavelength']:.0f} | {r['replicas']} | {r['t0']:.0f}-{r['t1']:.0f} | "
                  f"{r['lag_lo']:.0f}-{r['lag_hi']:.0f} | {r['sigma']:.2e} +- {r['sigma_err']:.1e} (sys {r['gamma_sys']:.1e}) | "
                  f"{r['speed']:.2f} +- {r['speed_err']:.2f} (sys {r['speed_sys']:.2f}) | {r['stationarity']:.2f} +- "
                  f"{r['stationarity_err']:.2f}{'' if r['stationary'] else ' (not stationary: left out)'} |")
        for L, r in ubar.items():
            print(f"# L = {L:g}: the mean velocity u-bar relaxes in {r['relaxation_time']:.0f} (gamma = {r['gamma']:.2e} "
                  f"+- {r['gamma_err']:.1e}, lags {r['lag_lo']:.0f}-{r['lag_hi']:.0f}, {r['replicas']} replicas)")
        stable = [r for r in stable if r["stationary"] and r["replicas"] >= a.min_replicas]
        both = sorted({r["L"] for r in rows} & {r["L"] for r in stable}) if a.fit_stable else []
        if both:  # a stable box's flat power says sigma <= 0, not its value: its damping stands instead
            print(f"# L = {', '.join(f'{L:g}' for L in both)}: stable boxes; their growth rows are left out of the fit and figure")
            rows = [r for r in rows if r["L"] not in both]
    fitrows = rows + (stable if a.fit_stable else [])
    if a.fit_stable:
        print(f"# the fit also takes the {len(stable)} stationary stable-side rows")
    k = np.array([r["k"] for r in fitrows])
    se = np.array([max(r["sigma_err"], 1e-4) for r in fitrows])
    ce = np.array([max(r["speed_err"], 0.02) for r in fitrows])
    fit = D.fit_payne_whitham(k, [r["sigma"] for r in fitrows], se, [r["speed"] for r in fitrows], ce, a.u0,
                              a.dqdrho - a.u0)
    print(f"# Payne-Whitham, u0 = {a.u0}, dq/drho = {a.dqdrho} (c_K = {a.dqdrho - a.u0:.2f}): tau = {fit['tau']:.3g}, "
          f"c0 = {fit['c0']:.3g}, nu = {fit['nu']:.3g}, chi2/dof = {fit['chi2_per_dof']:.2f} ({fit['dof']} dof)")
    for r, g, c in zip(fitrows, fit["sigma_model"], fit["speed_model"]):
        print(f"#   wavelength {r['wavelength']:6.0f}: sigma {r['sigma']:.2e} (model {g:.2e}), speed {r['speed']:.2f} (model {c:.2f})")
    both_sides = rows + stable
    diff = None
    if stable and len(both_sides) >= 3:
        # a description, not a model: sigma = sigma0 - D k^2 (a k-independent source less diffusion), against
        # a k^2 - b k^4, the form a local continuum for a conserved density gives near its onset
        kk = np.array([r["k"] for r in both_sides])
        sg = np.array([r["sigma"] for r in both_sides])
        er = np.array([max(r["sigma_err"], 1e-4) for r in both_sides])
        (mD, s0), cov = np.polyfit(kk ** 2, sg, 1, w=1 / er, cov="unscaled")
        chi = float(np.sum(((s0 + mD * kk ** 2 - sg) / er) ** 2) / (kk.size - 2))
        A = np.stack([kk ** 2, -kk ** 4], axis=1) / er[:, None]
        ab = np.linalg.lstsq(A, sg / er, rcond=None)[0]
        chi4 = float(np.sum((A @ ab - sg / er) ** 2) / (kk.size - 2))
        diff = {"sigma0": float(s0), "D": float(-mD), "sigma0_err": float(np.sqrt(cov[1, 1])),
                "D_err": float(np.sqrt(cov[0, 0])), "chi2_per_dof": chi, "chi2_per_dof_k2k4": chi4,
                "wavelength_c": float(2 * np.pi * np.sqrt(-mD / s0)) if s0 > 0 and mD < 0 else float("nan")}
        print(f"# both sides ({kk.size} rows): sigma = sigma0 - D k^2 with sigma0 = {s0:.2e} +- {diff['sigma0_err']:.1e}, "
              f"D = {-mD:.3g} +- {diff['D_err']:.2g}, chi2/dof = {chi:.2f}, zero at wavelength {diff['wavelength_c']:.0f}; "
              f"a k^2 - b k^4: chi2/dof = {chi4:.2f}")
    if a.out:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1, 3 if diff else 2, figsize=(13.5 if diff else 9, 3.6))
        ax1, ax2 = axes[0], axes[1]
        lam = np.array([r["wavelength"] for r in rows])
        ax1.errorbar(lam, [r["sigma"] for r in rows], yerr=[max(r["sigma_err"], 1e-4) for r in rows], fmt="o",
                     label="growth (ensemble power)")
        ax2.errorbar(lam, [r["speed"] for r in rows], yerr=[max(r["speed_err"], 0.02) for r in rows], fmt="o",
                     label="growing modes")
        if stable:
            ls = np.array([r["wavelength"] for r in stable])
            ax1.errorbar(ls, [r["sigma"] for r in stable], yerr=[r["sigma_err"] for r in stable], fmt="s",
                         label="damping (autocorrelation)")
            ax2.errorbar(ls, [r["speed"] for r in stable], yerr=[r["speed_err"] for r in stable], fmt="s",
                         label="stable modes")
            ax1.set_yscale("symlog", linthresh=1e-3)
        lam_all = np.concatenate([lam, [r["wavelength"] for r in stable]])
        lk = np.geomspace(max(100.0, lam_all.min() * 0.7), lam_all.max() * 3, 200)
        g, c = D.payne_whitham_mode(2 * np.pi / lk, a.u0, a.dqdrho - a.u0, fit["tau"], fit["c0"], fit["nu"])
        ax1.plot(lk, g, "-", label=f"Payne-Whitham fit (chi2/dof {fit['chi2_per_dof']:.1f})")
        ax2.plot(lk, c, "-", label="Payne-Whitham fit")
        ax2.axhline(a.dqdrho, ls=":", c="k", label="dq/drho (uniform flows)")
        ax2.axhline(a.u0, ls="--", c="gray", label="u0")
        ax1.axhline(0, c="k", lw=0.5)
        from matplotlib.ticker import NullFormatter, ScalarFormatter
        for ax in (ax1, ax2):
            ax.set_xscale("log")
            ax.set_xticks([200, 500, 1000, 2000, 4000])
            ax.xaxis.set_major_formatter(ScalarFormatter())
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_xlabel("wavelength L / m")
            ax.legend(fontsize=7)
        ax1.set_ylabel("growth rate sigma")
        ax2.set_ylabel("phase speed")
        if diff:
            ax3 = axes[2]
            ax3.errorbar([r["k"] ** 2 for r in rows], [r["sigma"] for r in rows],
                         yerr=[max(r["sigma_err"], 1e-4) for r in rows], fmt="o", label="growth")
            ax3.errorbar([r["k"] ** 2 for r in stable], [r["sigma"] for r in stable],
                         yerr=[r["sigma_err"] for r in stable], fmt="s", label="damping")
            kq = np.linspace(0, max(r["k"] for r in both_sides) ** 2 * 1.05, 50)
            ax3.plot(kq, diff["sigma0"] - diff["D"] * kq, "k--", lw=1,
                     label=f"sigma0 - D k^2 (D = {diff['D']:.3g}, chi2/dof {diff['chi2_per_dof']:.1f})")
            ax3.axhline(0, c="k", lw=0.5)
            ax3.set_xlabel("k^2")
            ax3.set_ylabel("sigma")
            ax3.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(a.out, dpi=120)
        print(f"# figure: {a.out}")
    return rows, fit, stable, ubar


if __name__ == "__main__":
    main()
