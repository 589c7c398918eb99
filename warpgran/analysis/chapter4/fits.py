"""Straight-line fits with standard errors: eq. 4.5's log law and power laws (Figs. 4.5 c, 4.10 b;
the power law is :func:`warpgran.analysis.powerlaw.power_law_fit`'s, a sweep's summary's)."""

from __future__ import annotations

import collections
import math

import numpy as np


LogFit = collections.namedtuple("LogFit", "slope slope_err intercept intercept_err")
LogFit.__doc__ = """A straight-line fit y = slope * X + intercept with standard errors (nan with 2 points)."""


def _linfit(X, y) -> LogFit:
    X, y = np.asarray(X, float), np.asarray(y, float)
    if X.size != y.size or X.size < 2:
        raise ValueError("need >= 2 points of equal length")
    A = np.stack([X, np.ones_like(X)], 1)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    dof = X.size - 2
    if dof > 0:
        s2 = float(np.sum((y - A @ coef) ** 2) / dof)
        cov = s2 * np.linalg.inv(A.T @ A)
        err = np.sqrt(np.diag(cov))
    else:
        err = np.array([math.nan, math.nan])
    return LogFit(float(coef[0]), float(err[0]), float(coef[1]), float(err[1]))


def fit_log_law(k_n, n_c) -> LogFit:
    """Eq. 4.5: n_c = slope ln k_n + intercept (natural log), least squares with standard errors.
    Compare the slope with :func:`log_law_slope_hard_sphere`."""
    return _linfit(np.log(np.asarray(k_n, float)), n_c)


def loglog_slope(x, y) -> LogFit:
    """Fit y = C x^p: ln y = p ln x + ln C, unweighted least squares. Returns LogFit(p, p_err,
    ln C, ln C err) (errors nan with 2 points). Positive data only; a single value of x or of
    y, or fewer than 2 points, raise ValueError too. E.g. N_c ~ k_n^0.4 (Fig. 4.10 b),
    t_c ~ k_n^(-1/2) (Fig. 4.5 c, eq. 4.2). The fit is
    :func:`warpgran.analysis.powerlaw.power_law_fit` without errors (that of a sweep's summary)."""
    from ..powerlaw import power_law_fit

    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.size != y.size or x.size < 2:
        raise ValueError("need >= 2 points of equal length")
    if np.any(x <= 0) or np.any(y <= 0):
        raise ValueError("loglog_slope needs x > 0 and y > 0")
    f = power_law_fit(x, y, min_points=2)
    if not f.ok:
        raise ValueError(f"loglog_slope: {f.skipped}")
    return LogFit(f.b, f.b_err, math.log(f.a), f.a_err / f.a)
