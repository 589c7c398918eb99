"""Binary collisions through the kernels against the closed forms of section 3.3.

Measured e_n and contact duration vs eqs. 3.18-3.19; tangential restitution vs eq. 3.23
(no sliding); the sliding impulse vs the Coulomb rule (eq. 3.11).

The error of e_n depends on where the contact starts within a step (the damping force jumps
at the start and the end of a contact). Over random phases at dt = tau_c/100, e_n = 0.7
(measured, see docs/performance.md): Gear3 -0.0005%; AB2 -0.03% except in a narrow window of
phases where the contact spans one step less (+0.68%); velocity Verlet from -0.20% to +0.53%.
"""

import math

import numpy as np
import pytest

from warpgran import material as M
from warpgran import scene as S
from warpgran.engine import Simulation

from helpers import trace, zero_crossings

# (integrator: largest |error| of e_n over random phases at tau_c/100, largest |median|)
E_BAND = {"gear3": (1e-4, 1e-4), "ab2": (7e-3, 1e-3), "verlet": (6e-3, 2.5e-3)}


def head_on(integrator, frac, mat, gap=0.0123):
    sc = S.binary_collision(v_rel=1.0, gap=gap)
    sim = Simulation(sc, mat, integrator=integrator, dt=mat.tau_c / frac, use_graph=False)
    steps = int((gap + 2.5 * mat.tau_c) / sim.dt)
    t, d = trace(sim, steps, lambda s: 1.0 - (s["x"][1, 0] - s["x"][0, 0]))
    v = sim.state()["v"]
    return sim, t, d, (v[1, 0] - v[0, 0]) / 1.0


@pytest.mark.parametrize("integrator", ["ab2", "gear3", "verlet"])
def test_head_on_restitution_and_duration(integrator, table61):
    mat = table61
    dt = mat.tau_c / 100
    errs = []
    for phase in np.random.default_rng(7).random(10):
        sim, t, d, e = head_on(integrator, 100, mat, gap=0.01 + phase * dt)
        errs.append(e / mat.e_n - 1)
        t0, t1 = zero_crossings(t, d)[:2]
        assert (t1 - t0) == pytest.approx(mat.tau_c, rel=5e-3), f"{integrator}: contact {t1 - t0} vs {mat.tau_c}"
        # the pair force conserves the pair's momentum
        v = sim.state()["v"]
        assert abs(v[0, 0] + v[1, 0]) < 1e-13
        obs = sim.observables()
        assert list(obs.begun_pp) == [1, 1]
        assert obs.steps_pp[0] * sim.dt == pytest.approx(mat.tau_c, abs=1.5 * sim.dt)
    worst, median = E_BAND[integrator]
    assert np.max(np.abs(errs)) < worst, f"{integrator}: e_n errors {np.round(np.array(errs) * 100, 4)}%"
    assert abs(np.median(errs)) < median


def test_ab2_is_second_order_away_from_the_step_grid(table61):
    # dt = tau_c/137: the contact does not span a whole number of steps
    errs = [abs(head_on("ab2", f, table61)[3] / table61.e_n - 1) for f in (137, 274)]
    assert errs[0] < 5e-4
    assert errs[0] / errs[1] > 3.0


def _vt(s, a=(0.5, 0.5), idx=-1):
    x, v, w = s["x"], s["v"], s["omega"]
    d = x[0] - x[1]
    n = d / np.linalg.norm(d)
    t = np.array([-n[1], n[0]])
    return t @ (v[0] - v[1]) - (a[0] * w[0] + a[1] * w[1]), n @ (v[0] - v[1])


@pytest.mark.parametrize("integrator", ["ab2", "gear3", "verlet"])
def test_tangential_restitution_without_sliding(integrator):
    # stiff disks (small rotation of n during contact), mu large enough never to slide
    mat = M.from_restitution(0.7, 0.7, 5e6, mu=100.0)
    sc = S.binary_collision(v_rel=1.0, spin=(2.0, 0.0), gap=1e-3)
    sim = Simulation(sc, mat, integrator=integrator, dt=mat.tau_c / 100, use_graph=False)
    before = _vt(sim.state())
    steps = int((1e-3 + 1.5 * mat.tau_c) / sim.dt)
    t, vals = trace(sim, steps, lambda s: (1.0 - np.linalg.norm(s["x"][0] - s["x"][1]), *_vt(s)))
    end = np.flatnonzero((vals[:-1, 0] > 0) & (vals[1:, 0] <= 0))[0] + 1
    vt_after = vals[end, 1]
    beta = -vt_after / before[0]
    assert beta == pytest.approx(mat.beta, rel=1e-2), f"{integrator}: beta={beta:.5f}, eq. 3.23 gives {mat.beta}"


def dem_abs_over_net_normal_impulse(mat):
    """int |F_n| dt / int F_n dt over a head-on contact, from the closed form 3.17."""
    w = math.sqrt(2 * mat.k_n - mat.eta_n**2)
    t = np.linspace(0, math.pi / w, 200001)
    delta = np.exp(-mat.eta_n * t) * np.sin(w * t) / w
    ddelta = np.exp(-mat.eta_n * t) * (np.cos(w * t) - mat.eta_n / w * np.sin(w * t))
    f = mat.k_n * delta + mat.eta_n * ddelta
    return np.trapezoid(np.abs(f), t) / np.trapezoid(f, t)


@pytest.mark.parametrize("sliding", ["literal", "cundall"])
def test_sliding_collision_coulomb_impulse(sliding):
    mu = 0.1
    mat = M.from_restitution(0.7, 0.7, 5e6, mu=mu)
    # head-on with a large tangential velocity of the contact point: slides all through
    sc = S.binary_collision(v_rel=1.0, spin=(10.0, 10.0), gap=1e-3)
    sim = Simulation(sc, mat, integrator="gear3", dt=mat.tau_c / 100, sliding=sliding, use_graph=False)
    v0 = sim.state()["v"][0].copy()
    sim.run(int((1e-3 + 2 * mat.tau_c) / sim.dt))
    s = sim.state()
    dv = s["v"][0] - v0  # disk 0 has mass 1: its impulse
    j_n, j_t = -dv[0], abs(dv[1])  # n = -x for disk 0 at contact
    # eq. 3.11: |n x J| = mu (n . J) in the hard-sphere rule; the DEM's |F_n| includes the short
    # attractive tail of the damped spring, a fixed fraction of the impulse at any k_n.
    ratio_dem = dem_abs_over_net_normal_impulse(mat)
    assert j_t / j_n == pytest.approx(mu * ratio_dem, rel=1e-2)
    assert j_t / j_n == pytest.approx(mu, rel=0.1)
    # normal impulse as for a frictionless collision: (1 + e_n) M v, M = 1/2
    assert j_n == pytest.approx(0.5 * (1 + mat.e_n), rel=1e-3)
    # spins changed by the torque of F_t, equally for both disks
    assert s["omega"][0] == pytest.approx(s["omega"][1], rel=1e-12)
