"""A density mode's response to a finite velocity kick, by amplitude: linear damping or a
finite-amplitude (subcritical) instability? (warpgran.analysis.dispersion.kick_response;
docs/results.md, "Finite-amplitude response", session 11.)

    python scripts/kick_response.py STORE [STORE ...] [--fit-window 300] [--noise-window 200]
                                    [--end-window 100] [--out FIG]

Stores: clustering runs' ``run.zarr`` given a ``perturb`` kick (``perturb.t=T
'perturb.amplitude=[...]'``, ``perturb.kind=velocity|density``: each replica's amplitude is in
the store's ``perturbed`` attribute; ``+experiment=kick_response`` is such a run). Stores of one
box length, kick kind, time and mode are pooled (their replicas keep their own amplitude A).
A paired batch (``perturb.paired=true``) has each kicked replica's unkicked twin subtracted.
For each A: the coherent response |<a_m>| (the replicas' mean complex mode amplitude: the
noise's random phases average out), its rate sigma and phase speed after the peak with
bootstrap errors, and how many replicas end as clusters (|a_m| > 0.3). A figure shows |<a_m>|(t)
by A (log axis) and each replica's |a_m|(t).
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))  # run from a checkout

import numpy as np
import zarr

from warpgran.analysis import dispersion as D
from warpgran.analysis.chapter6 import kick_amplitudes


def load(store):
    """(key (L, kind, t_kick, mode), time, density (rows, replicas, bins), amplitude per replica) of a kicked
    run's store, cut to the rows every series holds."""
    try:
        g = zarr.open_group(store, mode="r")
    except (FileNotFoundError, ValueError, KeyError) as e:
        raise SystemExit(f"{store}: not a run store ({e}); give the run.zarr of a kicked clustering run")
    kick = g.attrs.get("perturbed")
    if not kick:
        given = (g.attrs.get("config") or {}).get("perturb", {}).get("t")
        why = "its run has not reached the kick yet" if given is not None else "it was run without perturb.t"
        raise SystemExit(f"{store}: no perturbed attribute ({why}); run with perturb.t=T 'perturb.amplitude=[...]'")
    t, rho = np.asarray(g["time"], float), np.asarray(g["density"], float)
    n = min(t.size, rho.shape[0])
    # (stores of different phases would cancel: each is its own group)
    key = (float(g.attrs["L"]), str(kick.get("kind", "velocity")), float(kick["t"]), int(kick["mode"]),
           float(kick.get("phase", 0.0)))
    amp = np.asarray(kick_amplitudes(kick), float)
    twin = np.asarray(kick.get("twin_replica") or [-1] * amp.size, int)  # a paired batch's unkicked twins
    seeds = {int(r["seed"]) for r in (g.attrs.get("replicas") or [])}
    return key, t[:n], rho[:n], amp, twin, seeds


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("stores", nargs="+")
    ap.add_argument("--fit-window", type=float, default=300.0)
    ap.add_argument("--noise-window", type=float, default=200.0)
    ap.add_argument("--end-window", type=float, default=100.0)
    ap.add_argument("--out", default=None, help="figure path (png)")
    args = ap.parse_args(argv)
    groups, seen = {}, {}
    for s in args.stores:
        key, t, rho, amp, twin, seeds = load(s)
        for other, (k2, seeds2) in seen.items():
            if k2[0] == key[0] and seeds & seeds2:
                raise SystemExit(f"{s} and {other} share seeds {sorted(seeds & seeds2)} at L = {key[0]:g}: their "
                                 "replicas start alike and are not independent; pool stores of distinct seeds")
        seen[s] = (key, seeds)
        groups.setdefault(key, []).append((t, rho, amp, twin))
    results = {}
    for key, runs in sorted(groups.items()):
        n = min(r[0].size for r in runs)
        t = runs[0][0][:n]
        if any(not np.allclose(r[0][:n], t) or r[1].shape[2] != runs[0][1].shape[2] for r in runs):
            raise SystemExit(f"L = {key[0]:g}: stores with different output times or bins cannot be pooled")
        dens = np.concatenate([r[1][:n] for r in runs], axis=1)
        amp = np.concatenate([r[2] for r in runs])
        offsets = np.cumsum([0] + [r[2].size for r in runs[:-1]])
        twin = np.concatenate([np.where(r[3] >= 0, r[3] + o, -1) for r, o in zip(runs, offsets)])
        L, kind, t_kick, m, _ = key
        try:
            rows = D.kick_response(t, dens, L, m, t_kick, amp, twin_replica=twin if np.any(twin >= 0) else None,
                                   noise_window=args.noise_window,
                                   fit_window=args.fit_window, end_window=args.end_window)
        except ValueError as e:
            raise SystemExit(f"L = {L:g}: {e}")
        results[key] = (t, dens, amp, rows)
        print(f"# L = {L:g}, mode {m} (wavelength {L / m:.4g}), {kind} kick at t = {t_kick:g}, data to t = {t[-1]:g}; "
              f"noise |a| = {rows[0]['noise_amplitude']:.3g}")
        print(f"{'A':>6} {'n':>3} {'peak|<a>|':>10} {'t_peak':>7} {'stage':>6} {'sigma':>10} {'+-':>8} "
              f"{'power rate':>10} {'+-':>8} {'speed':>6} {'+-':>5} {'span':>5} {'final|a|':>8} {'clustered':>9}")
        for r in rows:
            lab = r["amplitude"] if isinstance(r["amplitude"], str) else f"{r['amplitude']:g}"
            print(f"{lab:>6} {r['replicas']:3d} {r['peak']:10.4f} {r['t_peak']:7.0f} {r['stage']:>6} {r['rate']:10.3e} "
                  f"{r['rate_err']:8.1e} {r['power_rate']:10.3e} {r['power_rate_err']:8.1e} {r['speed']:6.3f} "
                  f"{r['speed_err']:5.2f} {r['fit_span']:5.0f} {r['final_amplitude']:8.3f} "
                  f"{r['clustered']:4d}/{r['replicas']}")
    if args.out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(len(results), 2, figsize=(11, 3.8 * len(results)), squeeze=False)
        for (key, (t, dens, amp, rows)), (a0, a1) in zip(results.items(), axes):
            L, kind, t_kick, m, _ = key
            amps = np.abs(D.mode_amplitude(dens, m))
            colors = plt.cm.viridis(np.linspace(0, 0.9, len(rows)))
            for r, c in zip(rows, colors):
                if isinstance(r["amplitude"], str):
                    continue  # the pooled row is per unit amplitude: not on this axis
                a0.semilogy(t - t_kick, np.maximum(r["coherent"], 1e-4), color=c,
                            label=f"A = {r['amplitude']:g} ({r['clustered']}/{r['replicas']} clustered)")
                for j in np.flatnonzero(amp == r["amplitude"]):
                    a1.plot(t - t_kick, amps[:, j], color=c, lw=0.7)
            a0.axhline(rows[0]["noise_amplitude"], color="0.5", ls=":", label="noise |a| (before the kick)")
            a0.set(xlabel="t - t_kick", ylabel=f"|<a_{m}>| over the replicas",
                   title=f"L = {L:g}: coherent response of mode {m} to a {kind} kick")
            a0.legend(fontsize=7)
            a1.axhline(D.KICK_CLUSTER_A, color="0.5", ls="--")
            a1.set(xlabel="t - t_kick", ylabel=f"|a_{m}| of each replica", title="each replica")
        fig.tight_layout()
        fig.savefig(args.out, dpi=70)
        print(f"figure: {args.out}")
    return results


if __name__ == "__main__":
    main()
