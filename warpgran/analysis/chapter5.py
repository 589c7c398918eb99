"""Chapter 5: the micropolar-fluid fit of the uniform collisional flow (experiment
``micropolar_profile``, figure 5.2): layer profiles from the run's snapshots over the
experiment's window (:func:`warpgran.analysis.profiles.layer_profiles`, thesis window
1000 <= t < 1500), the fit of eqs. 5.17-5.26 (:func:`warpgran.analysis.micropolar.fit_micropolar`)
and the five panels."""

from __future__ import annotations

import json
import os


def micropolar_profile(run_dir, store_path, cfg, mat) -> dict:
    import xarray as xr

    from .micropolar import fit_micropolar, plot_figure_5_2
    from .profiles import layer_profiles

    ds = xr.open_zarr(store_path, consolidated=False)
    p = dict(cfg.experiment.get("params") or {})
    t_end = float(ds["snap_time"].values[-1])
    t_min = float(p.get("t_min", 2.0 / 3.0 * t_end))
    t_max = float(p.get("t_max", t_end + 1e-9))
    prof = layer_profiles(ds, t_min, t_max, layer_width=float(p.get("layer_width", 1.0)),
                          n_blocks=int(p.get("n_blocks", 5)))
    prof.to_netcdf(os.path.join(run_dir, "profiles.nc")) if _has_netcdf() else None
    fit = fit_micropolar(prof, y_max=p.get("y_max"))
    plot_figure_5_2(prof, fit, path=os.path.join(run_dir, "figure_5_2.png"))
    keys = ("h", "T_bar", "alpha_0", "beta_0", "mu_s_over_rho0", "domega0")
    out = {k: float(fit[k]) for k in keys}
    out.update({k + "_err": float(fit[k + "_err"]) for k in keys})
    out.update({"profile_window": [t_min, t_max], "corr_alpha0_beta0": float(fit.get("corr_alpha0_beta0", float("nan"))),
                "chi2_per_dof": float(fit["chi2"] / max(fit["dof"], 1)) if "chi2" in fit else float("nan")})
    with open(os.path.join(run_dir, "micropolar_fit.json"), "w") as fh:
        json.dump({k: v for k, v in fit.items() if k != "cov"}, fh, indent=1, default=lambda o: getattr(o, "tolist", lambda: str(o))())
    return out


def _has_netcdf() -> bool:
    try:
        import scipy.io  # noqa: F401  (xarray's netCDF3 writer)

        return True
    except ImportError:
        return False


ANALYSES = {"micropolar_profile": micropolar_profile}
