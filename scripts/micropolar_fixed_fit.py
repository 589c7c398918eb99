"""The micropolar fit with the thesis' alpha_0 = 0.10, beta_0 = 0.12 held fixed (docs/results.md,
chapter 5): only mu_s/rho_0 and omega'(0) are fitted, to profiles.nc and micropolar_fit.json written by
`python -m warpgran.analysis RUN --analysis micropolar_profile` into outputs/cpu_thesis/mp_*.
Run from the repository root: python scripts/micropolar_fixed_fit.py"""
import sys, json, warnings, numpy as np, xarray as xr
sys.path.insert(0, ".")
from scipy.optimize import least_squares
from warpgran.analysis import micropolar as MP
for run in ("mp_300_600", "mp_seed1_400_750"):
    d = f"outputs/cpu_thesis/{run}"
    fit = json.load(open(f"{d}/micropolar_fit.json"))
    pr = xr.open_dataset(f"{d}/profiles.nc")
    prof = {k: pr[k].values for k in pr.data_vars}; prof["y"] = pr["y"].values if "y" in pr else pr.coords[list(pr.coords)[0]].values
    y = prof["y"]; ymax = fit["y_max"]
    sel = (y >= fit["y_min"]) & (y <= (ymax if ymax is not None else 1e9))
    om, u, eo, eu = prof["omega"], prof["u"], prof.get("omega_err"), prof.get("u_err")
    mo = sel & np.isfinite(om) & np.isfinite(eo) & (eo > 0); mu = sel & np.isfinite(u) & np.isfinite(eu) & (eu > 0)
    yall = np.concatenate([y[mo], y[mu]])
    def res(p, a0, b0, h):
        m = MP.MicropolarModel(h=h, sin_theta=0.45, alpha0=a0, beta0=b0, mu_s_over_rho0=p[0], u0=fit["u0"], omega0=fit["omega0"], domega0=p[1], n0=fit["n0"])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ev = m.evaluate(yall)
        r = np.concatenate([(ev["omega"][:mo.sum()] - om[mo]) / eo[mo], (ev["u"][mo.sum():] - u[mu]) / eu[mu]])
        return np.where(np.isfinite(r), r, 1e6)
    print(run, "free fit: chi2", round(fit["chi2"], 1), "dof", fit["dof"], "omega'(0)", round(fit["domega0"], 2), "mu_s/rho0", round(fit["mu_s_over_rho0"], 3), "h", round(fit["h"], 3))
    for a0, b0, h in ((0.10, 0.12, fit["h"]), (0.10, 0.12, 2.24)):
        r = least_squares(res, [1.0, fit["domega0"]], args=(a0, b0, h), bounds=([1e-6, -np.inf], [np.inf, np.inf]), x_scale="jac")
        print(f"   alpha0={a0} beta0={b0} h={h:.3g}: chi2 {r.fun @ r.fun:.1f}, mu_s/rho0 {r.x[0]:.3f}, omega'(0) {r.x[1]:.2f}")
