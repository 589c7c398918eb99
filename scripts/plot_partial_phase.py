"""Figure 6.3 from an interrupted thesis-scale phase_diagram run (energies only): trials that
already accelerated (E > 500) or stopped (E < 1e-6), and the undecided ones (uniform candidates,
decided only at t = 20000). Usage: python scripts/plot_partial_phase.py energy.npz attrs.json out.png DEVICE SECONDS"""

import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

npz, attrs, out, device, secs = sys.argv[1:6]
d = np.load(npz)
t, e = d["time"], d["energy"]
reps = json.load(open(attrs))["replicas"]
acc = (e > 500).any(axis=0)
stop = e[-1] < 1e-6
pts = {}
for r, row in enumerate(reps):
    pts.setdefault((row["sin_theta"], row["rho"]), []).append("a" if acc[r] else ("s" if stop[r] else "u"))
style = {"a": dict(marker="s", mfc="none", mec="k", label="accelerated (E > 500)"),
         "s": dict(marker="+", color="k", label="stopped (E < 1e-6)"),
         "u": dict(marker="s", mfc="0.6", mec="0.6", label=f"undecided at t = {t[-1]:.0f} (uniform candidates)")}
fig, ax = plt.subplots(figsize=(5.8, 5.0))
done = set()
for (st, rho), lab in sorted(pts.items()):
    maj = max(set(lab), key=lab.count)
    kw = dict(style[maj])
    if maj in done:
        kw.pop("label")
    done.add(maj)
    ax.plot(st, rho, ls="none", ms=9, **kw)
ax.set_xlabel(r"$\sin\theta$")
ax.set_ylabel(r"$\bar\rho = N/L$")
ax.set_title(f"figure 6.3 at thesis scale, L = 20.04, {len(reps) // len(pts)} trials per point\n"
             f"{device}, first {t[-1]:.0f} of 20000 time units ({secs} s)", fontsize=9)
ax.legend(frameon=False, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
fig.tight_layout()
fig.savefig(out, dpi=110)
