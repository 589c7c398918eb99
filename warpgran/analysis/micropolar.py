"""The micropolar fluid model of a uniform steady flow on a slope (thesis chapter 5, section 5.3;
issue 7 items 2 and 3): its series solution, a numerical check, the fit to measured profiles,
and figure 5.2.

Model (units m = sigma = g = 1 of the thesis unless given). In the uniform steady flow
rho = m n(y), v = (u(y), 0), omega = (0, 0, omega(y)), eqs. (5.1)-(5.3) with the constitutive
laws (5.5)-(5.6) reduce to

    rho g sin(theta) + d/dy [ mu_s u' + mu_r (u' + 2 omega) ] = 0               (5.14)
    -rho g cos(theta) - dp/dy = 0                                                (5.15)
    -2 mu_r (u' + 2 omega) + d/dy [ mu_B omega' ] = 0                            (5.16)

With p = rho T / m and T = T-bar constant, (5.15) gives the density profile

    rho = rho_0 exp(-y / h),   h = T-bar / (m g cos(theta))                      (5.17)

and with the viscosity ratios mu_r / mu_s = alpha_0 exp(-2 y / h), mu_B / mu_s = beta_0 sigma^2
(5.18), mu_s constant, integrating (5.14) once with S_yx -> 0 as y -> infinity:

    u~(Y) = -exp(-Y) - (beta_0 eps^2 / 2) d omega~/dY + A_0                      (5.19)
    u~ = u / (rho_0 g h^2 sin(theta) / mu_s),  omega~ = omega / (rho_0 g h sin(theta) / mu_s)  (5.20)
    d^2 omega~/dY^2 - 2 alpha_0 exp(-2Y) / (beta_0 eps^2)
                       * [exp(-Y) + 2 omega~] / [1 + alpha_0 exp(-2Y)] = 0       (5.21)

with Y = y / h, eps = sigma / h. With nu = exp(-Y) and K = 1 / (beta_0 eps^2) the solution is
omega~ = A omega~_1 + B omega~_2 + omega~_p (5.22) with

    omega~_p = sum_{k>=1} a_{2k+1} nu^{2k+1},  a_3 = 2 alpha_0 K / 9,  a_{2k+1} = f_{2k+1} a_{2k-1}   (5.23)
    omega~_1 = sum_{k>=0} b_{2k} nu^{2k},      b_0 = 1,              b_{2k} = f_{2k} b_{2k-2}        (5.24)
    omega~_2 = omega~_1 log(nu) + sum_{k>=1} c_{2k} nu^{2k},
               c_0 = 0,  c_{2k} = f_{2k} c_{2k-2} - (alpha_0 / k^3) [K + k - 1] b_{2k-2}             (5.25)
    f_k = (alpha_0 / k^2) [4 K - (k - 2)^2]                                                         (5.26)

These recursions were re-derived here from (5.21) (write (1 + alpha_0 nu^2) theta^2 w
= 2 alpha_0 K nu^2 (nu + 2 w), theta = nu d/dnu, and match powers of nu; for omega~_2 use
theta^2 (w_1 log nu) = log nu theta^2 w_1 + 2 theta w_1) and agree with the OCR'd text.
Since f_k -> -alpha_0, every series is a power series in alpha_0 nu^2 with radius of
convergence alpha_0 nu^2 < 1 (the poles of 1 / (1 + alpha_0 nu^2) at nu = +-i / sqrt(alpha_0)),
i.e. Y > log(alpha_0) / 2: for Y >= 0 it needs alpha_0 < 1, and it converges slowly as
alpha_0 exp(-2Y) -> 1. Outside (or where the sum cannot reach ``tol``) the value is NaN with a
:class:`SeriesConvergenceWarning` (or :class:`SeriesConvergenceError` with ``strict=True``).

Tolerance: a sum S is accepted at term k when the bound on the remaining tail,
|t_k| r / (1 - r) with r the largest ratio |t_{j+1} / t_j| still possible (the suffix maximum of
|f| nu^2, the observed ratio, and alpha_0 nu^2), is <= tol * max(1, |S|), and the rounding
estimate 2.2e-16 * sum |t_j| is also <= tol * max(1, |S|) (catastrophic cancellation is
reported, not returned). Default tol = 1e-12; :func:`omega_tilde_ode` (scipy DOP853, rtol
1e-12) agrees with the series to ~1e-9 relative (tests/test_micropolar.py asserts 1e-8).

Boundary conditions as in the thesis' fit (section 5.3): omega(0) and u(0) are taken from the
data, omega'(0) is a parameter; A and B of (5.22) follow from omega~(0), omega~'(0), and A_0 of
(5.19) from u(0). The Navier-Stokes solution "u~(Y) = -exp(-Y) + A_0" (fig. 5.2 d, dotted) is
drawn with its own A_0 matched to the same u(0).

Interpretations of the (OCR'd) text:
- omega'(0) ~ 2.9 is read as the dimensional d omega / dy at y = 0 (the prime "denotes a
  derivative with respect to its argument", and u(0), omega(0) are dimensional); the fit also
  reports omega~'(0) = omega'(0) h / W.
- mu_s / rho_0 only enters through the scales W = g h sin(theta) / (mu_s / rho_0) of omega and
  U = W h of u (5.20); mu_s is constant (5.9 at constant T).
- T-bar = m g cos(theta) h with m the disk mass (1 in thesis units); h = 2.24, sin(theta) = 0.45
  gives T-bar = 2.00, as the thesis says.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

__all__ = [
    "SeriesConvergenceError", "SeriesConvergenceWarning", "DEFAULT_TOL",
    "f_coefficient", "series_coefficients", "omega_basis", "omega_tilde_series", "solve_AB",
    "omega_tilde_ode", "series_vs_ode", "MicropolarModel", "fit_density", "fit_micropolar",
    "model_profiles", "model_from_fit", "plot_figure_5_2", "PARAM_NAMES",
]

DEFAULT_TOL = 1e-12
MAX_TERMS = 20000
_EPS_MACH = np.finfo(float).eps


class SeriesConvergenceError(ArithmeticError):
    """The series (5.23)-(5.25) do not converge (or not to the tolerance) at some Y."""


class SeriesConvergenceWarning(RuntimeWarning):
    """Values set to NaN where the series (5.23)-(5.25) did not converge."""


# ----------------------------------------------------------------------------- series
def f_coefficient(k, alpha0: float, K: float):
    """f_k = (alpha_0 / k^2) [4 K - (k - 2)^2], eq. (5.26), K = 1 / (beta_0 eps^2)."""
    k = np.asarray(k, float)
    return alpha0 / k**2 * (4.0 * K - (k - 2.0) ** 2)


def series_coefficients(alpha0: float, beta0: float, eps: float, n_terms: int) -> dict:
    """Coefficients of (5.23)-(5.25) for k = 0 .. n_terms - 1.

    Returns {"a": a_{2k+1}, "b": b_{2k}, "c": c_{2k}, "K": K} (a[0] = a_1 = 0, c[0] = c_0 = 0).
    """
    K = 1.0 / (beta0 * eps**2)
    a = np.zeros(n_terms)
    b = np.zeros(n_terms)
    c = np.zeros(n_terms)
    b[0] = 1.0
    with np.errstate(over="ignore", invalid="ignore"):
        if n_terms > 1:
            a[1] = 2.0 * alpha0 * K / 9.0
        for k in range(2, n_terms):
            a[k] = (alpha0 / (2 * k + 1) ** 2 * (4 * K - (2 * k - 1) ** 2)) * a[k - 1]
        for k in range(1, n_terms):
            fk = alpha0 / (2 * k) ** 2 * (4 * K - (2 * k - 2) ** 2)
            b[k] = fk * b[k - 1]
            c[k] = fk * c[k - 1] - alpha0 / k**3 * (K + k - 1) * b[k - 1]
    return {"a": a, "b": b, "c": c, "K": K}


def _sum_power_series(coef, ratio_bound, x, tol):
    """sum_k coef[k] x^k for x (m,) >= 0 with the module's acceptance test.

    ``ratio_bound`` (n,) bounds |coef[j+1] / coef[j]| for j >= k (suffix maximum). Returns
    (value, n_used, status) with status 0 ok, 1 not converged within the terms, 2 rounding.
    """
    n = coef.size
    k = np.arange(n)
    with np.errstate(over="ignore", invalid="ignore", under="ignore", divide="ignore"):
        terms = coef[None, :] * x[:, None] ** k[None, :]
        absT = np.abs(terms)
        S = np.cumsum(terms, axis=1)
        absS = np.cumsum(absT, axis=1)
        prev = np.concatenate([np.zeros((x.size, 1)), absT[:, :-1]], axis=1)
        obs = np.where(prev > 0, absT / np.where(prev > 0, prev, 1.0), 0.0)
        obs = np.maximum(obs, np.concatenate([np.zeros((x.size, 1)), obs[:, :-1]], axis=1))
        r = np.maximum(ratio_bound[None, :] * x[:, None], obs)
        scale = np.maximum(1.0, np.abs(S))
        tail = np.where(r < 1, absT * r / (1.0 - r), np.inf)
        ok = np.isfinite(S) & (tail <= tol * scale) & (k[None, :] >= 1)
    has = ok.any(axis=1)
    idx = np.where(has, np.argmax(ok, axis=1), n - 1)
    rows = np.arange(x.size)
    val = S[rows, idx]
    status = np.where(has, 0, 1)
    rounding = _EPS_MACH * absS[rows, idx] > tol * np.maximum(1.0, np.abs(val))
    status = np.where(has & rounding, 2, status)
    return val, idx + 1, status


def omega_basis(Y, alpha0: float, beta0: float, eps: float, *, tol: float = DEFAULT_TOL,
                max_terms: int = MAX_TERMS, strict: bool = False) -> dict:
    """omega~_p, omega~_1, omega~_2 of (5.23)-(5.25) and their Y-derivatives at Y (array).

    d/dY = -nu d/dnu; d omega~_2 / dY = -(theta omega~_1 log nu + omega~_1 + sum 2k c_{2k} nu^{2k}).
    Returns {"p", "dp", "1", "d1", "2", "d2", "n_terms", "ok"}; values NaN where not converged
    (warning, or SeriesConvergenceError when strict).
    """
    if not (alpha0 > 0 and beta0 > 0 and eps > 0):
        raise ValueError(f"alpha0 = {alpha0}, beta0 = {beta0}, eps = {eps} are invalid: allowed range is > 0")
    Y = np.asarray(Y, float)
    shape = Y.shape
    Yf = Y.ravel()
    nu = np.exp(-Yf)
    x = nu**2
    rho = alpha0 * x
    inside = rho < 1.0
    out = {key: np.full(Yf.size, np.nan) for key in ("p", "dp", "1", "d1", "2", "d2")}
    nterms = np.zeros(Yf.size, int)
    status = np.where(inside, 1, 3)
    todo = np.flatnonzero(inside & np.isfinite(Yf))
    n = 32
    while todo.size:
        n = min(n, max_terms)
        co = series_coefficients(alpha0, beta0, eps, n)
        K = co["K"]
        kk = np.arange(n, dtype=float)
        # ratio bounds |f| of the recursions (suffix maxima, and the limit alpha_0)
        f_even = np.abs(f_coefficient(2 * kk[1:] + 2, alpha0, K))  # ratio b_{k+1} / b_k
        f_odd = np.abs(f_coefficient(2 * kk[1:] + 3, alpha0, K))   # ratio a_{k+1} / a_k

        def suffix(f):
            s = np.maximum.accumulate(f[::-1])[::-1]
            return np.maximum(np.append(s, 0.0), alpha0)

        be, bo = suffix(f_even), suffix(f_odd)
        fac = np.ones(n)
        fac[1:] = (kk[1:] + 1) / kk[1:]  # extra growth of the k-weighted series
        xs = x[todo]
        res = {}
        st = np.zeros(todo.size, int)
        nt = np.zeros(todo.size, int)
        for key, coef, bound in (("a", co["a"], bo), ("ka", (2 * kk + 1) * co["a"], bo * fac),
                                 ("b", co["b"], be), ("kb", 2 * kk * co["b"], be * fac),
                                 ("c", co["c"], be * fac), ("kc", 2 * kk * co["c"], be * fac * fac)):
            v, used, s = _sum_power_series(coef, bound, xs, tol)
            res[key] = v
            st = np.maximum(st, s)
            nt = np.maximum(nt, used)
        done = (st == 0) | (st == 2) | (n >= max_terms)
        sel = todo[done]
        nus = nu[sel]
        logn = -Yf[sel]
        r = {key: v[done] for key, v in res.items()}
        w1 = r["b"]
        th1 = r["kb"]
        out["p"][sel] = nus * r["a"]
        out["dp"][sel] = -nus * r["ka"]
        out["1"][sel] = w1
        out["d1"][sel] = -th1
        out["2"][sel] = w1 * logn + r["c"]
        out["d2"][sel] = -(th1 * logn + w1 + r["kc"])
        status[sel] = st[done]
        nterms[sel] = nt[done]
        todo = todo[~done]
        if n >= max_terms:
            break
        n *= 4
    bad = status != 0
    for key in out:
        out[key][bad] = np.nan
    if bad.any():
        msgs = []
        if (status == 3).any():
            msgs.append(f"outside the radius of convergence alpha_0 exp(-2Y) < 1 (alpha_0 = {alpha0}: "
                        f"needs Y > {0.5 * math.log(alpha0):.4g}) at {int((status == 3).sum())} points")
        if (status == 1).any():
            msgs.append(f"not converged to tol = {tol:g} within {max_terms} terms at {int((status == 1).sum())} points "
                        f"(alpha_0 exp(-2Y) up to {float(rho[status == 1].max()):.6g})")
        if (status == 2).any():
            msgs.append(f"rounding (cancellation) error above tol = {tol:g} at {int((status == 2).sum())} points")
        msg = "micropolar series (5.23)-(5.25): " + "; ".join(msgs) + "; values set to NaN"
        if strict:
            raise SeriesConvergenceError(msg)
        warnings.warn(msg, SeriesConvergenceWarning, stacklevel=2)
    out = {key: v.reshape(shape) for key, v in out.items()}
    out["n_terms"] = nterms.reshape(shape)
    out["ok"] = (~bad).reshape(shape)
    return out


def _basis_rel_err(tol: float) -> float:
    """Relative error assumed for each basis value (the series' acceptance level)."""
    return max(tol, 8 * _EPS_MACH)


def _solve_AB_full(alpha0, beta0, eps, w0, dw0, tol, max_terms):
    """A, B and their error bounds (dA, dB) from first-order perturbation of the 2x2 system
    with basis values of relative error ``_basis_rel_err(tol)``."""
    b = omega_basis(np.zeros(1), alpha0, beta0, eps, tol=tol, max_terms=max_terms, strict=False)
    M = np.array([[b["1"][0], b["2"][0]], [b["d1"][0], b["d2"][0]]])
    rhs = np.array([w0 - b["p"][0], dw0 - b["dp"][0]])
    if not np.all(np.isfinite(M)) or not np.all(np.isfinite(rhs)):
        return (float("nan"),) * 4
    x = np.linalg.solve(M, rhs)
    d = _basis_rel_err(tol)
    e = d * (np.abs(M) @ np.abs(x) + np.abs(np.array([b["p"][0], b["dp"][0]]))) + _EPS_MACH * np.abs(rhs)
    dx = np.abs(np.linalg.inv(M)) @ e
    return float(x[0]), float(x[1]), float(dx[0]), float(dx[1])


def solve_AB(alpha0: float, beta0: float, eps: float, w0: float, dw0: float, *, tol: float = DEFAULT_TOL,
             max_terms: int = MAX_TERMS) -> tuple:
    """A, B of (5.22) such that omega~(0) = w0 and d omega~/dY (0) = dw0.

    (The Wronskian omega~_1 omega~_2' - omega~_2 omega~_1' is exactly -1, its Y -> infinity limit,
    so when omega~_1(0), omega~_2(0) are large the system is ill-conditioned: see
    :func:`omega_tilde_series` for how that is detected.)"""
    A, B, _, _ = _solve_AB_full(alpha0, beta0, eps, w0, dw0, tol, max_terms)
    return A, B


def omega_tilde_series(Y, alpha0: float, beta0: float, eps: float, w0: float, dw0: float, *,
                       tol: float = DEFAULT_TOL, solution_tol: float = 1e-8, max_terms: int = MAX_TERMS,
                       strict: bool = False, return_error: bool = False) -> tuple:
    """(omega~(Y), d omega~/dY) from the series (5.22)-(5.26) with omega~(0) = w0, omega~'(0) = dw0.

    Each basis sum is accurate to ``tol`` (relative to max(1, |value|)); the combination
    A omega~_1 + B omega~_2 + omega~_p can lose digits by cancellation (large homogeneous
    solutions at Y = 0: large alpha_0 / (beta_0 eps^2)). A first-order error bound is propagated
    through the 2x2 solve for A, B and the sum; where it exceeds ``solution_tol`` * max(1, |value|)
    the value is NaN with a SeriesConvergenceWarning (SeriesConvergenceError if strict).
    With ``return_error`` the bounds (err_w, err_dw) are returned as well.
    """
    A, B, dA, dB = _solve_AB_full(alpha0, beta0, eps, w0, dw0, tol, max_terms)
    b = omega_basis(Y, alpha0, beta0, eps, tol=tol, max_terms=max_terms, strict=strict)
    w = A * b["1"] + B * b["2"] + b["p"]
    dw = A * b["d1"] + B * b["d2"] + b["dp"]
    d = _basis_rel_err(tol)
    with np.errstate(invalid="ignore", over="ignore"):
        ew = dA * np.abs(b["1"]) + dB * np.abs(b["2"]) + d * (np.abs(A * b["1"]) + np.abs(B * b["2"]) + np.abs(b["p"]))
        ed = dA * np.abs(b["d1"]) + dB * np.abs(b["d2"]) + d * (np.abs(A * b["d1"]) + np.abs(B * b["d2"])
                                                                + np.abs(b["dp"]))
        bad = b["ok"] & ~((ew <= solution_tol * np.maximum(1.0, np.abs(w)))
                          & (ed <= solution_tol * np.maximum(1.0, np.abs(dw))))
    if np.any(bad):
        msg = (f"micropolar series (5.22): the combination A w1 + B w2 + w_p is ill-conditioned (error bound "
               f"above solution_tol = {solution_tol:g} at {int(np.sum(bad))} points; A = {A:.3g}, B = {B:.3g}, "
               f"alpha_0 = {alpha0}, beta_0 eps^2 = {beta0 * eps**2:.3g}); values set to NaN")
        if strict:
            raise SeriesConvergenceError(msg)
        warnings.warn(msg, SeriesConvergenceWarning, stacklevel=2)
        w = np.where(bad, np.nan, w)
        dw = np.where(bad, np.nan, dw)
    if return_error:
        return w, dw, ew, ed
    return w, dw


def _rhs_5_21(Y, w, alpha0, K):
    """d^2 omega~ / dY^2 from (5.21)."""
    e2 = np.exp(-2.0 * Y)
    return 2.0 * alpha0 * K * e2 * (np.exp(-Y) + 2.0 * w) / (1.0 + alpha0 * e2)


def omega_tilde_ode(Y, alpha0: float, beta0: float, eps: float, w0: float, dw0: float, *,
                    rtol: float = 1e-12, atol: float = 1e-14, method: str = "DOP853") -> tuple:
    """Independent numerical solution of (5.21) as an initial value problem from Y = 0
    (scipy.integrate.solve_ivp, integrated up to max(Y) and down to min(Y)); no series involved.
    Returns (omega~(Y), d omega~/dY)."""
    from scipy.integrate import solve_ivp

    K = 1.0 / (beta0 * eps**2)
    Y = np.asarray(Y, float)
    flat = Y.ravel()
    w = np.full(flat.size, np.nan)
    dw = np.full(flat.size, np.nan)

    def f(t, s):
        return [s[1], _rhs_5_21(t, s[0], alpha0, K)]

    for side in (flat >= 0, flat < 0):
        idx = np.flatnonzero(side)
        if idx.size == 0:
            continue
        order = idx[np.argsort(np.abs(flat[idx]))]
        tgt = flat[order]
        end = tgt[-1]
        if end == 0.0:
            w[order], dw[order] = w0, dw0
            continue
        sol = solve_ivp(f, (0.0, end), [w0, dw0], method=method, rtol=rtol, atol=atol, t_eval=tgt)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed for (5.21): {sol.message}")
        w[order], dw[order] = sol.y[0], sol.y[1]
    return w.reshape(Y.shape), dw.reshape(Y.shape)


def series_vs_ode(Y, alpha0: float, beta0: float, eps: float, w0: float, dw0: float, tol: float = DEFAULT_TOL) -> dict:
    """Compare the series with the ODE solution; returns the max absolute and relative (to
    max(1, max |omega~|)) differences of omega~ and d omega~/dY, and the terms used."""
    ws, dws = omega_tilde_series(Y, alpha0, beta0, eps, w0, dw0, tol=tol)
    wo, dwo = omega_tilde_ode(Y, alpha0, beta0, eps, w0, dw0)
    b = omega_basis(Y, alpha0, beta0, eps, tol=tol)
    scale_w = max(1.0, float(np.max(np.abs(wo))))
    scale_d = max(1.0, float(np.max(np.abs(dwo))))
    return {"max_abs_w": float(np.max(np.abs(ws - wo))), "max_abs_dw": float(np.max(np.abs(dws - dwo))),
            "max_rel_w": float(np.max(np.abs(ws - wo))) / scale_w,
            "max_rel_dw": float(np.max(np.abs(dws - dwo))) / scale_d,
            "max_terms": int(np.max(b["n_terms"]))}


# ----------------------------------------------------------------------------- dimensional model
@dataclass
class MicropolarModel:
    """The uniform steady solution in dimensional form (thesis units by default).

    Parameters are those of the thesis' fit: h (5.17), alpha_0, beta_0 (5.18), mu_s / rho_0
    (5.20), and the boundary values u(0), omega(0), omega'(0) = d omega/dy at y = 0.
    """

    h: float
    sin_theta: float
    alpha0: float
    beta0: float
    mu_s_over_rho0: float
    u0: float
    omega0: float
    domega0: float
    sigma: float = 1.0
    g: float = 1.0
    mass: float = 1.0
    n0: float | None = None
    tol: float = DEFAULT_TOL
    solution_tol: float = 1e-8

    @property
    def eps(self) -> float:
        return self.sigma / self.h

    @property
    def K(self) -> float:
        return 1.0 / (self.beta0 * self.eps**2)

    @property
    def W(self) -> float:
        """Scale of omega, rho_0 g h sin(theta) / mu_s (5.20)."""
        return self.g * self.h * self.sin_theta / self.mu_s_over_rho0

    @property
    def U(self) -> float:
        """Scale of u, rho_0 g h^2 sin(theta) / mu_s (5.20)."""
        return self.W * self.h

    @property
    def cos_theta(self) -> float:
        return math.sqrt(1.0 - self.sin_theta**2)

    @property
    def T_bar(self) -> float:
        """T-bar = m g cos(theta) h (5.17)."""
        return self.mass * self.g * self.cos_theta * self.h

    @property
    def bc_tilde(self) -> tuple:
        """(omega~(0), d omega~/dY (0))."""
        return self.omega0 / self.W, self.domega0 * self.h / self.W

    def omega_tilde(self, y) -> tuple:
        """(omega~, d omega~/dY, d^2 omega~/dY^2) at y (5.22; the second derivative from 5.21)."""
        w0, dw0 = self.bc_tilde
        Y = np.asarray(y, float) / self.h
        w, dw = omega_tilde_series(Y, self.alpha0, self.beta0, self.eps, w0, dw0, tol=self.tol,
                                   solution_tol=self.solution_tol)
        return w, dw, _rhs_5_21(Y, w, self.alpha0, self.K)

    def omega(self, y):
        return self.W * self.omega_tilde(y)[0]

    def A0(self) -> float:
        """A_0 of (5.19) from u(0)."""
        return self.u0 / self.U + 1.0 + 0.5 * self.beta0 * self.eps**2 * self.bc_tilde[1]

    def u(self, y):
        """u(y) from (5.19)."""
        Y = np.asarray(y, float) / self.h
        _, dw, _ = self.omega_tilde(y)
        return self.U * (-np.exp(-Y) - 0.5 * self.beta0 * self.eps**2 * dw + self.A0())

    def du(self, y):
        """du/dy = W (exp(-Y) - (beta_0 eps^2 / 2) d^2 omega~/dY^2), from (5.19)."""
        Y = np.asarray(y, float) / self.h
        _, _, d2w = self.omega_tilde(y)
        return self.W * (np.exp(-Y) - 0.5 * self.beta0 * self.eps**2 * d2w)

    def u_navier_stokes(self, y):
        """u~ = -exp(-Y) + A_0 (fig. 5.2 d, dotted), A_0 matched to the same u(0)."""
        Y = np.asarray(y, float) / self.h
        return self.u0 + self.U * (1.0 - np.exp(-Y))

    def deviation(self, y):
        """(1/2 curl v - omega)_z = -u'/2 - omega (fig. 5.2 e)."""
        return -0.5 * self.du(y) - self.omega(y)

    def density(self, y):
        """n = n_0 exp(-y / h) (5.17)."""
        if self.n0 is None:
            raise ValueError("n0 is not set")
        return self.n0 * np.exp(-np.asarray(y, float) / self.h)


# ----------------------------------------------------------------------------- fit
def _get(profiles, name):
    try:
        return np.asarray(profiles[name], float)
    except KeyError:
        return None


def _clean_err(err, n):
    """Errors usable as weights: NaN/<=0 replaced by the median of the valid ones; None if none."""
    if err is None:
        return None
    err = np.asarray(err, float).copy()
    good = np.isfinite(err) & (err > 0)
    if not good.any():
        return None
    err[~good] = np.median(err[good])
    return err


def fit_density(y, n, n_err=None, *, y_min: float = 0.0, y_max: float | None = None) -> dict:
    """Fit n = n_0 exp(-y / h) (5.17) to layers with y_min <= y <= y_max and n > 0
    (scipy.optimize.curve_fit, weighted by n_err when usable, absolute sigma).
    Returns {h, h_err, n0, n0_err, chi2, dof, n_points}."""
    from scipy.optimize import curve_fit

    y = np.asarray(y, float)
    n = np.asarray(n, float)
    m = np.isfinite(y) & np.isfinite(n) & (n > 0) & (y >= y_min)
    if y_max is not None:
        m &= y <= y_max
    if m.sum() < 3:
        raise ValueError(f"the density fit needs >= 3 layers with n > 0 in [{y_min}, {y_max}]; got {int(m.sum())}")
    err = _clean_err(None if n_err is None else np.asarray(n_err, float)[m], m.sum())
    ym, nm = y[m], n[m]
    slope, icpt = np.polyfit(ym, np.log(nm), 1)
    h_guess = -1.0 / slope if slope < 0 else 1.0
    n0_guess = math.exp(icpt)

    def model(yy, n0, h):
        return n0 * np.exp(-yy / h)

    p, cov = curve_fit(model, ym, nm, p0=[n0_guess, h_guess], sigma=err, absolute_sigma=err is not None,
                       maxfev=20000)
    resid = (nm - model(ym, *p)) / (err if err is not None else 1.0)
    return {"h": float(p[1]), "h_err": float(math.sqrt(cov[1, 1])), "n0": float(p[0]),
            "n0_err": float(math.sqrt(cov[0, 0])), "chi2": float(resid @ resid), "dof": int(m.sum() - 2),
            "n_points": int(m.sum())}


PARAM_NAMES = ("alpha_0", "beta_0", "mu_s_over_rho0", "domega0")


def fit_micropolar(profiles, sin_theta: float | None = None, *, y_min: float = 0.0, y_max: float | None = None,
                   u0: float | None = None, omega0: float | None = None, p0=None, sigma: float | None = None,
                   mass: float | None = None, g: float = 1.0, h: float | None = None,
                   scale_errors: bool = False, alpha0_max: float = 0.999, profile_factors=None,
                   tol: float = 1e-11) -> dict:
    """Fit the micropolar solution to measured profiles (section 5.3, fig. 5.2).

    1. h (hence T-bar = m g cos(theta) h) from n(y) by :func:`fit_density` (unless ``h`` given).
    2. u(0), omega(0) from the data: linear interpolation of the layer means at y = 0 (the value
       of the layer centred on 0 if there is one; linear extrapolation from the two nearest
       layers otherwise), unless given.
    3. alpha_0, beta_0, mu_s / rho_0, omega'(0) by weighted least squares
       (scipy.optimize.least_squares, 'trf', bounds 0 < alpha_0 < ``alpha0_max`` (the series'
       radius at Y = 0), beta_0, mu_s/rho_0 > 0) on omega(y) and u(y) of the layers with
       y_min <= y <= y_max, residuals (model - data) / err. Covariance = (J^T J)^-1 at the
       optimum (errors as absolute; times chi2/dof if ``scale_errors``).

    The degeneracy noted in section 5.3 ("the data can be reasonably fit with any small value of
    alpha_0, as long as alpha_0/beta_0 is chosen appropriately") is reported in
    ``result["degeneracy"]``: the correlation coefficient of alpha_0 and beta_0, the ratio
    alpha_0/beta_0 with its error (much better determined than either), and a profile of the
    cost: chi2 minimised over mu_s/rho_0 and omega'(0) at alpha_0 = factor * alpha_0-hat with
    alpha_0/beta_0 fixed at its best value.

    Args:
        profiles: Dataset (or dict) with y, n, u, omega and optionally their ``_err``.
        sin_theta: slope; default ``profiles.attrs["sin_theta"]``.
        p0: start (alpha_0, beta_0, mu_s/rho_0, omega'(0)); default (0.1, 0.1, 1, slope of the data).

    Returns a dict with h, T_bar, alpha_0, beta_0, mu_s_over_rho0, domega0 each with ``_err``,
    and n0(_err), u0, omega0, domega0_tilde, sin_theta, sigma, mass, g, chi2, dof, chi2_density,
    cov (4x4 list, order PARAM_NAMES), corr_alpha0_beta0, degeneracy, success, message,
    y_min, y_max.
    """
    from scipy.optimize import least_squares

    attrs = dict(getattr(profiles, "attrs", {}) or {})
    if sin_theta is None:
        sin_theta = attrs.get("sin_theta")
        if sin_theta is None:
            raise ValueError("sin_theta is needed (not in profiles.attrs)")
    sin_theta = float(sin_theta)
    sigma = float(attrs.get("sigma", 1.0) if sigma is None else sigma)
    mass = float(attrs.get("mass", sigma**2) if mass is None else mass)
    y = _get(profiles, "y")
    cos_theta = math.sqrt(1.0 - sin_theta**2)

    dens = fit_density(y, _get(profiles, "n"), _get(profiles, "n_err"), y_min=y_min, y_max=y_max)
    if h is not None:
        dens["h"], dens["h_err"] = float(h), 0.0
    hh = dens["h"]

    def at_zero(name):
        v = _get(profiles, name)
        m = np.isfinite(v) & np.isfinite(y)
        yy, vv = y[m], v[m]
        if yy.size < 2:
            raise ValueError(f"{name}: fewer than 2 layers with data")
        if yy.min() <= 0.0 <= yy.max():
            return float(np.interp(0.0, yy, vv))
        j = np.argsort(np.abs(yy))[:2]
        (ya, yb), (va, vb) = yy[j], vv[j]
        return float(va + (vb - va) * (0.0 - ya) / (yb - ya))

    u0 = at_zero("u") if u0 is None else float(u0)
    omega0 = at_zero("omega") if omega0 is None else float(omega0)

    sel = np.isfinite(y) & (y >= y_min)
    if y_max is not None:
        sel &= y <= y_max
    om, u = _get(profiles, "omega"), _get(profiles, "u")
    om_err = _get(profiles, "omega_err")
    u_err = _get(profiles, "u_err")
    mo = sel & np.isfinite(om)
    mu = sel & np.isfinite(u)
    yo, yu = y[mo], y[mu]
    do, du = om[mo], u[mu]
    eo = _clean_err(None if om_err is None else om_err[mo], mo.sum())
    eu = _clean_err(None if u_err is None else u_err[mu], mu.sum())
    absolute = eo is not None and eu is not None
    eo = np.ones(yo.size) if eo is None else eo
    eu = np.ones(yu.size) if eu is None else eu
    if yo.size + yu.size < 5:
        raise ValueError("the micropolar fit needs at least 5 data points of omega and u")

    def make(p):
        return MicropolarModel(h=hh, sin_theta=sin_theta, alpha0=p[0], beta0=p[1], mu_s_over_rho0=p[2],
                               u0=u0, omega0=omega0, domega0=p[3], sigma=sigma, g=g, mass=mass,
                               n0=dens["n0"], tol=tol)

    def residuals(p):
        mdl = make(p)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SeriesConvergenceWarning)
            r = np.concatenate([(mdl.omega(yo) - do) / eo, (mdl.u(yu) - du) / eu])
        return np.where(np.isfinite(r), r, 1e6)

    if p0 is None:
        j = np.argsort(yo)[:3]
        slope = np.polyfit(yo[j], do[j], 1)[0] if j.size >= 2 else 1.0
        p0 = (0.1, 0.1, 1.0, float(slope))
    p0 = np.array(p0, float)
    lo = np.array([1e-8, 1e-8, 1e-8, -np.inf])
    hi = np.array([alpha0_max, np.inf, np.inf, np.inf])
    p0 = np.clip(p0, lo + 1e-12, np.where(np.isfinite(hi), hi - 1e-9, np.inf))
    res = least_squares(residuals, p0, bounds=(lo, hi), method="trf", jac="3-point", x_scale="jac",
                        xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=2000)
    p = res.x
    J = res.jac
    chi2 = float(res.fun @ res.fun)
    dof = int(res.fun.size - p.size)
    cov = np.linalg.pinv(J.T @ J)
    if scale_errors or not absolute:
        cov = cov * (chi2 / max(dof, 1))
    err = np.sqrt(np.clip(np.diag(cov), 0, None))
    corr = float(cov[0, 1] / math.sqrt(cov[0, 0] * cov[1, 1])) if cov[0, 0] > 0 and cov[1, 1] > 0 else float("nan")

    # ---- degeneracy: alpha_0 / beta_0
    ratio = p[0] / p[1]
    var_ratio = ratio**2 * (cov[0, 0] / p[0] ** 2 + cov[1, 1] / p[1] ** 2 - 2 * cov[0, 1] / (p[0] * p[1]))
    factors = np.array([0.1, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0] if profile_factors is None else profile_factors, float)
    prof_a, prof_chi2 = [], []
    for fct in factors:
        a = p[0] * fct
        if not 0 < a < alpha0_max:
            continue

        def r2(q, a=a):
            return residuals(np.array([a, a / ratio, q[0], q[1]]))

        rr = least_squares(r2, p[2:], bounds=([1e-8, -np.inf], [np.inf, np.inf]), method="trf",
                           x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=500)
        prof_a.append(float(a))
        prof_chi2.append(float(rr.fun @ rr.fun))
    prof_chi2 = np.array(prof_chi2)
    degeneracy = {
        "corr_alpha0_beta0": corr,
        "ratio_alpha0_beta0": float(ratio),
        "ratio_alpha0_beta0_err": float(math.sqrt(max(var_ratio, 0.0))),
        "rel_err_alpha0": float(err[0] / p[0]),
        "rel_err_ratio": float(math.sqrt(max(var_ratio, 0.0)) / ratio),
        "profile_alpha0": prof_a,
        "profile_chi2": prof_chi2.tolist(),
        "profile_delta_chi2": (prof_chi2 - chi2).tolist(),
        "note": "chi2 minimised over mu_s/rho0 and omega'(0) at fixed alpha_0 with alpha_0/beta_0 fixed; "
                "a flat profile towards small alpha_0 is the degeneracy of section 5.3",
    }
    mdl = make(p)
    out = {
        "h": dens["h"], "h_err": dens["h_err"],
        "T_bar": mass * g * cos_theta * dens["h"], "T_bar_err": mass * g * cos_theta * dens["h_err"],
        "n0": dens["n0"], "n0_err": dens["n0_err"], "chi2_density": dens["chi2"], "dof_density": dens["dof"],
        "u0": u0, "omega0": omega0,
        "sin_theta": sin_theta, "sigma": sigma, "mass": mass, "g": g,
        "chi2": chi2, "dof": dof, "cov": cov.tolist(), "param_names": list(PARAM_NAMES),
        "corr_alpha0_beta0": corr, "degeneracy": degeneracy,
        "domega0_tilde": float(mdl.bc_tilde[1]),
        "success": bool(res.success), "message": str(res.message),
        "y_min": float(y_min), "y_max": None if y_max is None else float(y_max),
        "errors_absolute": bool(absolute and not scale_errors),
    }
    for name, v, e in zip(PARAM_NAMES, p, err):
        out[name] = float(v)
        out[name + "_err"] = float(e)
    return out


def model_from_fit(fit: dict) -> MicropolarModel:
    """The :class:`MicropolarModel` of a :func:`fit_micropolar` result."""
    return MicropolarModel(h=fit["h"], sin_theta=fit["sin_theta"], alpha0=fit["alpha_0"], beta0=fit["beta_0"],
                           mu_s_over_rho0=fit["mu_s_over_rho0"], u0=fit["u0"], omega0=fit["omega0"],
                           domega0=fit["domega0"], sigma=fit.get("sigma", 1.0), g=fit.get("g", 1.0),
                           mass=fit.get("mass", 1.0), n0=fit.get("n0"))


def model_profiles(fit: dict, y) -> dict:
    """Model curves at y: n (5.17), T (= T-bar), omega (5.22), u (5.19), u_ns (Navier-Stokes),
    deviation (-u'/2 - omega)."""
    m = model_from_fit(fit)
    y = np.asarray(y, float)
    return {"y": y, "n": m.density(y), "T": np.full(y.shape, m.T_bar), "omega": m.omega(y), "u": m.u(y),
            "u_ns": m.u_navier_stokes(y), "deviation": m.deviation(y)}


def plot_figure_5_2(profiles, fit: dict, path: str | None = None, *, y_max: float | None = None, n_model: int = 300,
                    axes=None):
    """Figure 5.2 (a-e): n, T, omega, u, -u'/2 - omega against y; data as points with error bars,
    the micropolar solution as a line, Navier-Stokes dotted in (d). Model drawn for
    y >= min(0, fit y_min) up to the data's top (or ``y_max``). Returns the figure (saved to
    ``path`` if given)."""
    if axes is None:
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 5, figsize=(16, 3.6))
    else:
        fig = np.ravel(axes)[0].figure
    axes = np.ravel(axes)
    y = np.asarray(profiles["y"], float)
    top = float(np.nanmax(y)) if y_max is None else float(y_max)
    y0 = min(0.0, float(fit.get("y_min", 0.0)))
    ym = np.linspace(y0, top, n_model)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SeriesConvergenceWarning)
        mp = model_profiles(fit, ym)
    show = y <= top
    panels = [("n", "(a) $n(y)$"), ("T", "(b) $T(y)$"), ("omega", r"(c) $\omega(y)$"), ("u", "(d) $u(y)$"),
              ("deviation", r"(e) $(\frac{1}{2}\nabla\times v-\omega)_z$")]
    for ax, (name, title) in zip(axes, panels):
        d = np.asarray(profiles[name], float)
        try:
            e = np.asarray(profiles[name + "_err"], float)
        except KeyError:
            e = None
        ax.errorbar(y[show], d[show], yerr=None if e is None else e[show], fmt="o", ms=3.5, color="k",
                    capsize=2, lw=0.8, label="simulation")
        ax.plot(ym, mp[name], "-", color="C0", lw=1.4, label="micropolar")
        if name == "u":
            ax.plot(ym, mp["u_ns"], ":", color="C3", lw=1.4, label="Navier-Stokes")
        if name == "n":
            ax.set_yscale("log")
        ax.set_xlabel("y")
        ax.set_title(title, fontsize=10)
    axes[3].legend(frameon=False, fontsize=8)
    axes[0].text(0.95, 0.95, f"h = {fit['h']:.3g}\n" + r"$\bar T$" + f" = {fit['T_bar']:.3g}",
                 transform=axes[0].transAxes, ha="right", va="top", fontsize=8)
    axes[2].text(0.95, 0.05, "\n".join([rf"$\alpha_0$ = {fit['alpha_0']:.3g}", rf"$\beta_0$ = {fit['beta_0']:.3g}",
                                        rf"$\mu_s/\rho_0$ = {fit['mu_s_over_rho0']:.3g}",
                                        rf"$\omega'(0)$ = {fit['domega0']:.3g}"]),
                 transform=axes[2].transAxes, ha="right", va="bottom", fontsize=8)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig
