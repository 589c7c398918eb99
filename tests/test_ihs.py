"""The inelastic hard-sphere rule (eqs. 3.9-3.15) and the hard-sphere limit of the DEM (section 4.1).

Pure-rule tests run on random, vectorised collisions with unequal masses and sizes. The DEM
tests run binary collisions through the engine (gear3, dt = tau_c/100) at k_n = 5e4, 5e5, 5e6
with e_n = beta = 0.7, mu = 0.5 (section 4.3) and compare with the rule.

What the DEM converges to (measured, see the report in warpgran/analysis/ihs.py):
* no sliding (impact angle psi below pi - gamma_0 = 56.3 deg) and the normal part at every
  angle: the IHS rule itself, error ~ k_n^(-1/2) (rotation of n and the lever arm during the
  contact), <= 1.6e-4 v at 5e6;
* sliding: the IHS rule with mu_eff = mu int|F_n| / int F_n = 1.0214 mu (the DEM normal force is
  attractive at the end of a contact and the Coulomb cap is mu |F_n|, eq. 3.6); against the
  bare-mu rule the error stays ~0.3-0.9% of v at any k_n;
* within ~2 deg of gamma_0 the DEM slips part of the contact: a smooth crossover the two-branch
  rule idealises (error <= 5e-3 v at any k_n);
* at fixed dt = tau_c/100 the integration error does not shrink with k_n: where the contact
  slides throughout, the error against the mu_eff rule levels off at ~1e-4 - 5e-4 v.
"""

import math

import numpy as np
import pytest

from warpgran.analysis import ihs

RNG = np.random.default_rng(1234)
K_N = (5e4, 5e5, 5e6)
E_N, BETA, MU = 0.7, 0.7, 0.5


def random_collisions(n=2000, seed=0, unequal=True):
    rng = np.random.default_rng(seed)
    phi = rng.uniform(0, 2 * np.pi, n)
    nvec = np.stack([np.cos(phi), np.sin(phi)], 1)
    c_i, c_j = rng.normal(size=(n, 2)), rng.normal(size=(n, 2))
    # make every pair approach: flip the normal component of the relative velocity if needed
    vn = np.sum(nvec * (c_i - c_j), 1)
    c_i -= np.where(vn > 0, 2 * vn, 0)[:, None] * nvec / 2
    c_j += np.where(vn > 0, 2 * vn, 0)[:, None] * nvec / 2
    w_i, w_j = rng.normal(scale=3, size=n), rng.normal(scale=3, size=n)
    if unequal:
        s_i, s_j = rng.uniform(0.5, 1.5, n), rng.uniform(0.5, 1.5, n)
        m_i, m_j = s_i**2 * rng.uniform(0.5, 2, n), s_j**2 * rng.uniform(0.5, 2, n)
    else:
        s_i = s_j = m_i = m_j = np.ones(n)
    return dict(c_i=c_i, c_j=c_j, w_i=w_i, w_j=w_j, n=nvec, m_i=m_i, m_j=m_j, sigma_i=s_i, sigma_j=s_j)


COEFFS = [(0.7, 0.7, 0.5), (1.0, 1.0, 10.0), (0.3, -0.4, 0.2), (0.9, 0.2, 0.05), (0.7, -1.0, 0.0), (0.0, 0.0, 1.0)]


def _apply(c, e_n, beta, mu):
    return ihs.ihs_collision(c["c_i"], c["c_j"], c["w_i"], c["w_j"], c["n"], e_n, beta, mu,
                             c["m_i"], c["m_j"], c["sigma_i"], c["sigma_j"])


def _inertia(c):
    return c["m_i"] * c["sigma_i"] ** 2 / 8, c["m_j"] * c["sigma_j"] ** 2 / 8


@pytest.mark.parametrize("e_n,beta,mu", COEFFS)
def test_momentum_conserved(e_n, beta, mu):
    c = random_collisions()
    ci, cj, _, _ = _apply(c, e_n, beta, mu)
    p0 = c["m_i"][:, None] * c["c_i"] + c["m_j"][:, None] * c["c_j"]
    p1 = c["m_i"][:, None] * ci + c["m_j"][:, None] * cj
    np.testing.assert_allclose(p1, p0, atol=1e-12)


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


@pytest.mark.parametrize("e_n,beta,mu", COEFFS)
def test_angular_momentum_about_contact_point_conserved(e_n, beta, mu):
    c = random_collisions(seed=1)
    ci, cj, wi, wj = _apply(c, e_n, beta, mu)
    I_i, I_j = _inertia(c)
    # centres relative to the contact point: r_i - r_c = sigma_i/2 n, r_j - r_c = -sigma_j/2 n
    ri = 0.5 * c["sigma_i"][:, None] * c["n"]
    rj = -0.5 * c["sigma_j"][:, None] * c["n"]

    def L(vi, vj, oi, oj):
        return c["m_i"] * _cross(ri, vi) + c["m_j"] * _cross(rj, vj) + I_i * oi + I_j * oj

    np.testing.assert_allclose(L(ci, cj, wi, wj), L(c["c_i"], c["c_j"], c["w_i"], c["w_j"]), atol=1e-12)
    # and about an arbitrary origin too (momentum is conserved, so the two agree)
    o = np.array([3.0, -7.0])
    ri2, rj2 = ri - o, rj - o

    def L2(vi, vj, oi, oj):
        return c["m_i"] * _cross(ri2, vi) + c["m_j"] * _cross(rj2, vj) + I_i * oi + I_j * oj

    np.testing.assert_allclose(L2(ci, cj, wi, wj), L2(c["c_i"], c["c_j"], c["w_i"], c["w_j"]), atol=1e-11)


@pytest.mark.parametrize("e_n,beta,mu", COEFFS)
def test_normal_restitution_exact(e_n, beta, mu):
    c = random_collisions(seed=2)
    ci, cj, wi, wj = _apply(c, e_n, beta, mu)
    vn0, _ = ihs.contact_velocity(c["c_i"], c["c_j"], c["w_i"], c["w_j"], c["n"], c["sigma_i"], c["sigma_j"])
    vn1, _ = ihs.contact_velocity(ci, cj, wi, wj, c["n"], c["sigma_i"], c["sigma_j"])
    assert np.all(vn0 < 0)
    np.testing.assert_allclose(vn1, -e_n * vn0, atol=1e-12)  # eq. 3.9


def _energy(c, ci, cj, wi, wj):
    I_i, I_j = _inertia(c)
    return 0.5 * (c["m_i"] * (ci**2).sum(1) + c["m_j"] * (cj**2).sum(1) + I_i * wi**2 + I_j * wj**2)


@pytest.mark.parametrize("e_n,beta,mu", COEFFS)
def test_energy_loss_non_negative(e_n, beta, mu):
    c = random_collisions(seed=3)
    e0 = _energy(c, c["c_i"], c["c_j"], c["w_i"], c["w_j"])
    e1 = _energy(c, *_apply(c, e_n, beta, mu))
    assert np.all(e1 <= e0 * (1 + 1e-12))
    if e_n == 1.0 and beta == 1.0 and mu > 5:
        # perfectly elastic and rough, never sliding for these velocities: energy conserved
        _, _, _, sl = ihs.ihs_impulse(c["c_i"], c["c_j"], c["w_i"], c["w_j"], c["n"], e_n, beta, mu,
                                      c["m_i"], c["m_j"], c["sigma_i"], c["sigma_j"])
        np.testing.assert_allclose(e1[~sl], e0[~sl], rtol=1e-12)


def test_sliding_branch_is_eq_3_11_and_sticking_branch_is_eq_3_13():
    c = random_collisions(seed=4)
    J, jn, jt, sl = ihs.ihs_impulse(c["c_i"], c["c_j"], c["w_i"], c["w_j"], c["n"], E_N, BETA, MU,
                                    c["m_i"], c["m_j"], c["sigma_i"], c["sigma_j"])
    assert 0.1 < sl.mean() < 0.9  # both branches are exercised
    M, Mp = ihs.reduced_masses(c["m_i"], c["m_j"], c["sigma_i"], c["sigma_j"])
    vn, vt = ihs.contact_velocity(c["c_i"], c["c_j"], c["w_i"], c["w_j"], c["n"], c["sigma_i"], c["sigma_j"])
    nv = c["n"]
    tv = np.stack([-nv[:, 1], nv[:, 0]], 1)
    v_n_vec, v_t_vec = vn[:, None] * nv, vt[:, None] * tv
    gamma = ihs.collision_gamma(vn, vt)
    # eq. 3.11 literally: J = M (1 + e_n) [mu v^t cot(gamma) - v^n], cot(gamma) = v_n/|v_t| < 0
    J311 = (M * (1 + E_N))[:, None] * (MU * v_t_vec / np.tan(gamma)[:, None] - v_n_vec)
    J313 = -(M * (1 + E_N))[:, None] * v_n_vec - (Mp * (1 + BETA))[:, None] * v_t_vec
    np.testing.assert_allclose(J[sl], J311[sl], atol=1e-12)
    np.testing.assert_allclose(J[~sl], J313[~sl], atol=1e-12)
    # the switch is gamma < gamma_0 (eq. 3.15)
    g0 = ihs.gamma_0(E_N, BETA, MU, M, Mp)
    np.testing.assert_array_equal(sl, gamma < g0)
    # Coulomb: |n x J| = mu (n . J) on the sliding branch (eq. 3.10)
    np.testing.assert_allclose(np.abs(jt[sl]), MU * jn[sl], rtol=1e-12)


def test_equal_disks_have_M_prime_M_over_3():
    M, Mp = ihs.reduced_masses(1.0, 1.0, 1.0, 1.0)
    assert M == 0.5 and Mp == pytest.approx(0.5 / 3)
    assert math.tan(ihs.gamma_0(0.7, 0.7, 0.5)) == pytest.approx(-1.5)  # eq. 3.15


def test_rule_is_continuous_at_gamma_0():
    # J (3.11) = J' (3.13) at gamma_0 (eq. 3.15), and the rule is continuous across it
    M, Mp = 0.5, 0.5 / 3
    tg0 = float(ihs.tan_gamma_0(E_N, BETA, MU, M, Mp))
    g0 = math.pi + math.atan(tg0)
    n = np.array([1.0, 0.0])
    out = []
    for g in (g0 - 1e-9, g0, g0 + 1e-9):
        vij = np.array([math.cos(g), math.sin(g)])  # |v| = 1, angle gamma with n, v_t > 0
        out.append(ihs.ihs_impulse(vij, np.zeros(2), 0.0, 0.0, n, E_N, BETA, MU)[0])
    np.testing.assert_allclose(out[0], out[2], atol=1e-8)
    # the two formulas at gamma_0 exactly
    vn, vt = math.cos(g0), math.sin(g0)
    J311 = np.array([-M * (1 + E_N) * vn, M * (1 + E_N) * MU * vt * (vn / vt)])
    J313 = np.array([-M * (1 + E_N) * vn, -Mp * (1 + BETA) * vt])
    np.testing.assert_allclose(J311, J313, rtol=1e-12)
    np.testing.assert_allclose(out[1], J313, rtol=1e-12)


@pytest.mark.parametrize("mu", [0.0, 0.5])
def test_smooth_disks_keep_tangential_velocity_and_spins(mu):
    c = random_collisions(seed=5)
    ci, cj, wi, wj = _apply(c, 0.8, -1.0, mu)
    _, vt0 = ihs.contact_velocity(c["c_i"], c["c_j"], c["w_i"], c["w_j"], c["n"], c["sigma_i"], c["sigma_j"])
    _, vt1 = ihs.contact_velocity(ci, cj, wi, wj, c["n"], c["sigma_i"], c["sigma_j"])
    np.testing.assert_allclose(vt1, vt0, atol=1e-12)
    np.testing.assert_array_equal(wi, c["w_i"])
    np.testing.assert_array_equal(wj, c["w_j"])
    # beta = 1, mu = 0 is also smooth (no friction to act)
    ci, cj, wi, wj = _apply(c, 0.8, 1.0, 0.0)
    np.testing.assert_array_equal(wi, c["w_i"])


def test_receding_pairs_are_unchanged():
    ci, cj, wi, wj = ihs.ihs_collision([1.0, 0.0], [0.0, 0.0], 1.0, 2.0, [1.0, 0.0], 0.7, 0.7, 0.5)
    np.testing.assert_array_equal(ci, [1.0, 0.0])
    assert (wi, wj) == (1.0, 2.0)


def test_bad_coefficients_raise():
    with pytest.raises(ValueError, match="e_n"):
        ihs.ihs_collision([1.0, 0], [0, 0], 0, 0, [-1.0, 0], 1.2, 0.7, 0.5)
    with pytest.raises(ValueError, match="beta"):
        ihs.ihs_collision([1.0, 0], [0, 0], 0, 0, [-1.0, 0], 0.7, -1.5, 0.5)


def test_impact_angle_helper_matches_the_full_rule():
    psi = np.radians(np.linspace(0, 89, 60))
    vn1, vt1 = ihs.post_collision_relative_velocity(psi, E_N, BETA, MU)
    # disk i moving +x towards j, n = (-cos psi, -sin psi) as in scene.binary_collision
    n = np.stack([-np.cos(psi), -np.sin(psi)], 1)
    c_i = np.tile([0.5, 0.0], (psi.size, 1))
    ci, cj, wi, wj = ihs.ihs_collision(c_i, -c_i, 0.0, 0.0, n, E_N, BETA, MU)
    vn, vt = ihs.contact_velocity(ci, cj, wi, wj, n)
    np.testing.assert_allclose(vn1, vn, atol=1e-12)
    np.testing.assert_allclose(vt1, vt, atol=1e-12)
    np.testing.assert_allclose(vn1, E_N * np.cos(psi), atol=1e-12)
    stick = np.tan(psi) < 1.5
    np.testing.assert_allclose(vt1[stick], -BETA * np.sin(psi[stick]), atol=1e-12)


def test_dem_sliding_friction_factor():
    # 1 without damping (the force never turns attractive), and ~2% for e_n = 0.7
    assert ihs.dem_sliding_friction_factor(1.0) == pytest.approx(1.0, abs=1e-9)
    assert ihs.dem_sliding_friction_factor(0.7) == pytest.approx(1.0214, abs=1e-4)


# ------------------------------------------------------------------------- DEM -> IHS
ANGLES = np.radians(np.concatenate([np.arange(0, 56, 5.0), [57.5], np.arange(60, 86, 5.0)]))


@pytest.fixture(scope="module")
def scan():
    return ihs.collision_angle_scan(K_N, ANGLES, E_N, BETA, MU)


@pytest.fixture(scope="module")
def scan_spin():
    # topspin that keeps the contact stuck at every angle, and backspin that makes it slide head-on
    return (ihs.collision_angle_scan(K_N, ANGLES, E_N, BETA, MU, spin=(3.0, -1.0)),
            ihs.collision_angle_scan(K_N, ANGLES, E_N, BETA, MU, spin=(-4.0, -4.0)))


def _slope(k, e):
    return np.polyfit(np.log(k), np.log(e), 1)[0]


def test_dem_converges_to_ihs_without_sliding(scan):
    psi0 = math.pi - scan["gamma_0"]
    sel = (scan["angles"] > 0) & (scan["angles"] < psi0 - math.radians(1.0))
    err = scan["err"][:, sel]
    assert np.all(err[1] < err[0]) and np.all(err[2] < err[1]), err
    assert err[2].max() < 3e-4, err[2]
    p = _slope(scan["k_n"], err.max(axis=1))
    assert -0.6 < p < -0.4, p  # ~ k_n^(-1/2): tau_c (eq. 4.2)


def test_dem_normal_restitution_converges_at_all_angles(scan):
    d = np.abs(scan["vn_dem"] - scan["vn_ihs"])
    assert np.all(d[2] <= d[1] + 1e-7) and np.all(d[1] <= d[0] + 1e-7)
    assert d[2].max() < 1.5e-3, d[2]  # measured 9e-4 (at 85 deg)


def test_dem_converges_to_ihs_with_mu_eff_when_sliding(scan):
    psi0 = math.atan(1.5 * ihs.dem_sliding_friction_factor(E_N))  # eq. 3.15 with mu_eff
    sel = scan["angles"] > psi0 + math.radians(3.0)
    e_eff, e_bare = scan["err_eff"][:, sel], scan["err"][:, sel]
    assert np.all(e_eff[2] < e_eff[1]) and np.all(e_eff[1] < e_eff[0]), e_eff
    assert e_eff[2].max() < 6e-4, e_eff[2]
    # against the bare-mu rule the DEM limit keeps a k_n-independent offset (J_t 2% larger)
    assert 1e-3 < e_bare[2].max() < 1.2e-2, e_bare[2]
    # the transition window around gamma_0 (partial slip in the DEM): bounded, documented
    assert scan["err"][2].max() < 1.2e-2


@pytest.mark.parametrize("which", [0, 1])
def test_dem_converges_with_spin(scan_spin, which):
    s = scan_spin[which]
    assert (not s["sliding_ihs"].any()) if which == 0 else s["sliding_ihs"].all()
    e = s["err_eff"].max(axis=1)
    # largest error over the angles decreases; with sliding throughout it levels off at ~5e-4
    # (the integration error at dt = tau_c/100, the same at every k_n: the cap mu|F_n| has a
    # kink where F_n changes sign)
    assert e[2] < e[1] < e[0], e
    assert e[2] < 1e-3, e


def test_collision_angle_figure(scan, tmp_path):
    path = tmp_path / "ihs_angle_scan.png"
    ihs.plot_collision_angle_scan(scan, str(path))
    assert path.stat().st_size > 10_000
