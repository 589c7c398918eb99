"""Power-law fits y = a x^b, the exponent b with its standard error: a straight line through
(ln x, ln y) by weighted least squares (scipy.optimize.curve_fit).

Used by a sweep's summary (:mod:`warpgran.sweep`: fits.csv, the dashed lines of summary.png)
for every metric against the swept parameter, e.g. the frictional flow's N_c ~ k_n^0.4
(thesis figure 4.10 b) or the collisional flow's t_c ~ k_n^-1/2 (figure 4.5 c, eq. 4.2), and
unweighted by chapter 4's ``loglog_slope``.

Weights: a point with error s_y has the error s_y / y on ln y. Where every point has a finite
positive error the fit is weighted by them and the exponent's error is the one those errors
give (``absolute_sigma=True``), scaled up by sqrt(chi2_red) where the points scatter about the
line more than their errors say (the Particle Data Group's scale factor, never scaled down):
block errors within one run understate the scatter between runs (docs/tradeoff.md), and the
scatter then sets the error. Otherwise all points weigh the same and the scatter about the
line alone sets the error. ``chi2_red`` (the reduced chi-square with the given errors, nan
unweighted) says how far the errors and the scatter disagree.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

#: the fewest points a fit uses: a line through two points has no error
MIN_POINTS = 3


@dataclasses.dataclass(frozen=True)
class PowerFit:
    """y = a x^b. ``skipped`` is "" for a fit, else why there is none (the numbers are then nan)."""

    b: float = math.nan
    """the exponent"""
    b_err: float = math.nan
    """its standard error"""
    a: float = math.nan
    """the prefactor, exp of the intercept of ln y against ln x"""
    a_err: float = math.nan
    """its standard error (a times that of the intercept)"""
    n: int = 0
    """the number of points used"""
    weighted: bool = False
    """True where every point had a finite positive error"""
    chi2_red: float = math.nan
    """sum of ((ln y - line) / (s_y / y))^2 / (n - 2), nan unweighted"""
    skipped: str = ""
    """why no fit was made ("" if it was)"""

    @property
    def ok(self) -> bool:
        return not self.skipped

    def __call__(self, x):
        """The fitted line a x^b at x."""
        return self.a * np.asarray(x, float) ** self.b


def _line(lnx, lna, b):
    return lna + b * lnx


def _line_jac(lnx, lna, b):
    """d _line / d (lna, b), exact: a finite-difference Jacobian (curve_fit's default) leaves
    the fitted line and its errors ~1e-8 (relative) off the least-squares solution."""
    return np.stack([np.ones_like(lnx), lnx], axis=1)


def power_law_fit(x, y, yerr=None, min_points: int = MIN_POINTS) -> PowerFit:
    """Fit y = a x^b to the points (x, y) (errors ``yerr`` on y, optional: None or non-finite
    entries mean unknown). Returns a :class:`PowerFit`; no fit (``skipped`` says why) for fewer
    than ``min_points`` points (default :data:`MIN_POINTS`), a value of x or y that is not a
    finite positive number, or a single value of x or of y. ``min_points=2`` admits the line
    through two points, whose errors (and chi2_red) are nan."""
    from scipy.optimize import OptimizeWarning, curve_fit

    x = np.asarray(x, float).ravel()
    y = np.asarray(y, float).ravel()
    if x.size != y.size:
        raise ValueError(f"x and y differ in length ({x.size} and {y.size})")
    if min_points < 2:
        raise ValueError(f"min_points = {min_points}: allowed >= 2 (a line needs two points)")
    if x.size < min_points:
        return PowerFit(n=int(x.size), skipped=f"{x.size} points (a fit needs >= {min_points})")
    for name, v in (("the parameter", x), ("the metric", y)):
        if not np.all(np.isfinite(v)):
            return PowerFit(n=int(x.size), skipped=f"{name} has values that are not finite numbers")
        bad = int(np.sum(v <= 0))
        if bad:
            return PowerFit(n=int(x.size), skipped=f"{name} has {bad} non-positive value(s) of {v.size}: "
                                                   f"no power law through them")
    if np.unique(x).size < 2:
        return PowerFit(n=int(x.size), skipped="the parameter takes a single value")
    if np.unique(y).size < 2:  # b = 0 exactly, and no scatter to give it an error
        return PowerFit(n=int(x.size), skipped="the metric takes a single value")
    lnx, lny = np.log(x), np.log(y)
    sigma = None
    if yerr is not None:
        e = np.array([math.nan if v is None else v for v in np.asarray(yerr, object).ravel()], float)
        if e.size == x.size and np.all(np.isfinite(e)) and np.all(e > 0):
            sigma = e / y
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OptimizeWarning)  # a singular covariance is said below
        # the errors as given (unit errors unweighted); the residuals scale the covariance below
        popt, pcov = curve_fit(_line, lnx, lny, sigma=sigma, absolute_sigma=True, method="trf", jac=_line_jac,
                               xtol=1e-15, ftol=1e-15, gtol=1e-15)
    if not np.all(np.isfinite(pcov)):
        return PowerFit(n=int(x.size), skipped="no error for the exponent (the covariance is singular)")
    resid = (lny - _line(lnx, *popt)) / (1.0 if sigma is None else sigma)
    # (two points: the line through them, no degree of freedom left for an error)
    s2 = float(np.sum(resid ** 2) / (x.size - 2)) if x.size > 2 else math.nan
    chi2 = math.nan if sigma is None else s2
    # unweighted: the scatter about the line; weighted: the scale factor, never below 1
    pcov = pcov * (s2 if sigma is None else max(1.0, s2))
    lna, b = (float(v) for v in popt)
    lna_err, b_err = (float(math.sqrt(max(v, 0.0))) for v in np.diag(pcov))
    a = math.exp(lna)
    return PowerFit(b=b, b_err=b_err, a=a, a_err=a * lna_err, n=int(x.size), weighted=sigma is not None,
                    chi2_red=chi2)
