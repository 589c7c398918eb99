"""Which wavelength carries a long slope's density modulation, over time: the mode amplitudes
A_k(t) = |rho_k| / rho_0 (chapter6.mode_amplitudes), smoothed, and the dominant k per window.
On a slope many unstable wavelengths long, short waves grow first and merge into longer ones
(docs/results.md: L = 4008).

    python scripts/mode_coarsening.py RUN_DIR/run.zarr [--replica 0] [--k-max 8] [--every 200] [--out modes.png]
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))  # run from a checkout

import numpy as np
import zarr

from warpgran.analysis.chapter6 import mode_amplitudes, running_mean


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("store")
    ap.add_argument("--replica", type=int, default=0)
    ap.add_argument("--k-max", type=int, default=8)
    ap.add_argument("--every", type=float, default=200.0, help="print the dominant k every this many time units")
    ap.add_argument("--smooth", type=int, default=25, help="running mean over this many rows")
    ap.add_argument("--out", default=None, help="write the figure here")
    a = ap.parse_args(argv)
    g = zarr.open_group(a.store, mode="r")
    t = np.asarray(g["time"], float)
    rho = np.asarray(g["density"], float)[:, a.replica, :]
    n = min(t.size, rho.shape[0])
    t, rho = t[:n], rho[:n]
    amp = mode_amplitudes(rho, a.k_max)
    w = max(1, a.smooth)
    sm = np.stack([running_mean(amp[:, k], w) for k in range(amp.shape[1])], axis=1)
    L = float(g.attrs["L"])
    print(f"{'t':>7}  " + " ".join(f"k={k + 1:<3}" for k in range(amp.shape[1])) + "  dominant k (wavelength)")
    for tt in np.arange(0.0, t[-1] + 1e-9, a.every):
        i = int(np.argmin(np.abs(t - tt)))
        k = int(sm[i].argmax()) + 1
        print(f"{t[i]:7.0f}  " + " ".join(f"{v:5.2f}" for v in sm[i]) + f"  {k} ({L / k:.0f})")
    if a.out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 3.6))
        for k in range(amp.shape[1]):
            ax.plot(t, sm[:, k], lw=1, label=f"k = {k + 1} (L/k = {L / (k + 1):.0f})")
        ax.set_xlabel("t")
        ax.set_ylabel(f"A_k(t), smoothed over {w} rows")
        ax.set_title(f"{os.path.basename(os.path.dirname(os.path.abspath(a.store)))}: L = {L:g}", fontsize=9)
        ax.legend(fontsize=7, ncol=2, frameon=False)
        fig.tight_layout()
        fig.savefig(a.out, dpi=120)
        print(f"figure: {a.out}")


if __name__ == "__main__":
    main()
