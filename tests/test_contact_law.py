"""The pure force law (eqs. 3.3-3.7) through a one-thread kernel, against NumPy."""

import numpy as np
import pytest
import warp as wp

from warpgran.kernels import get_kernels


def law_numpy(n, delta, dv, spin_sum, m2, k_n, eta_n, k_t, eta_t, mu, ut, dt, lead, cundall=False):
    n = np.asarray(n, float)
    t = np.array([-n[1], n[0]])
    v_n = n @ dv
    f_n = m2 * (k_n * delta - eta_n * v_n)
    v_t = t @ dv - spin_sum
    ut_new = ut + v_t * dt
    h = -m2 * (k_t * (ut + lead * dt * v_t) + eta_t * v_t)
    f_t = h
    if abs(h) > mu * abs(f_n):
        f_t = np.sign(h) * mu * abs(f_n)
        if cundall:
            ut_new = -(f_t / m2 + eta_t * v_t) / k_t + (1 - lead) * dt * v_t
    return f_n * n + f_t * t, f_t, ut_new


def probe(sliding, tangential, args):
    k = get_kernels("float64", tangential, "none", sliding)
    out_f = wp.zeros(1, dtype=wp.vec2d, device="cpu")
    out_s = wp.zeros(2, dtype=wp.float64, device="cpu")
    n, delta, dv, spin, m2, kn, en, kt, et, mu, ut, dt, lead = args
    wp.launch(
        k.contact_probe, 1,
        inputs=[wp.vec2d(*n), delta, wp.vec2d(*dv), spin, m2, kn, en, kt, et, mu, ut, dt, lead, out_f, out_s],
        device="cpu",
    )
    return out_f.numpy()[0], out_s.numpy()


@pytest.mark.parametrize("sliding", ["literal", "cundall"])
def test_law_matches_numpy(sliding):
    rng = np.random.default_rng(1)
    for _ in range(50):
        ang = rng.uniform(0, 2 * np.pi)
        n = (np.cos(ang), np.sin(ang))
        args = (n, rng.uniform(0, 1e-2), rng.normal(size=2), rng.normal(), rng.uniform(0.2, 2.0),
                5e4, 35.68, 5e4 / 3, 35.68 / 3, rng.uniform(0.0, 1.0), rng.normal() * 1e-3, 1e-4, rng.choice([0.5, 1.0]))
        f, s = probe(sliding, True, args)
        f_ref, ft_ref, ut_ref = law_numpy(*args, cundall=sliding == "cundall")
        np.testing.assert_allclose(f, f_ref, rtol=1e-12, atol=1e-9)
        assert s[0] == pytest.approx(ft_ref, rel=1e-12, abs=1e-9)
        assert s[1] == pytest.approx(ut_ref, rel=1e-12, abs=1e-15)


def test_coulomb_cap_and_truncation():
    # a large tangential displacement: |h| >> mu |F_n|
    args = ((1.0, 0.0), 1e-3, np.array([0.0, 0.0]), 0.0, 1.0, 5e4, 0.0, 5e4 / 3, 0.0, 0.5, 0.1, 1e-4, 1.0)
    f, s = probe("literal", True, args)
    assert s[0] == pytest.approx(-0.5 * 5e4 * 1e-3)  # F_t = -mu |F_n| (eq. 3.6)
    assert s[1] == pytest.approx(0.1)  # literal: u_t kept as integrated
    f, s = probe("cundall", True, args)
    assert s[0] == pytest.approx(-0.5 * 5e4 * 1e-3)
    assert -5e4 / 3 * s[1] == pytest.approx(s[0])  # truncated: k_t u_t = F_t exactly


def test_no_tangential_build_has_no_tangential_force():
    args = ((0.0, 1.0), 1e-3, np.array([1.0, -0.5]), 0.3, 1.0, 5e4, 35.68, 5e4 / 3, 35.68 / 3, 0.5, 0.0, 1e-4, 0.5)
    f, s = probe("literal", False, args)
    assert s[0] == 0.0
    np.testing.assert_allclose(f, [0.0, 5e4 * 1e-3 + 35.68 * 0.5], rtol=1e-12)
