"""Conservation laws without gravity or floor (issue: momentum to round-off, elastic energy)."""

import numpy as np
import pytest

from warpgran import material as M
from warpgran import scene as S
from warpgran.engine import Simulation


def cluster(n=81, seed=3, spin=1.0):
    """A dense frictional gas cluster in the middle of a long open box (no seam is reached)."""
    g = S.gas(n, 12.0, 12.0, speed=1.0, seed=seed, spin=spin)
    return S.Scene(L=200.0, x=g.x + 94.0, v=g.v, omega=g.omega, diameter=g.diameter,
                   gravity=np.zeros((1, 2)), name="cluster")


def momenta(sim):
    s = sim.state()
    m = sim.scene.mass[:, None]
    p = (m * s["v"]).sum(0)
    x, v = s["x"], s["v"]
    l_orb = (sim.scene.mass * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])).sum()
    l_spin = (sim.scene.inertia * s["omega"]).sum()
    return p, l_orb + l_spin


@pytest.mark.parametrize("integrator", ["ab2", "gear3", "verlet"])
def test_momentum_and_torque_balance(integrator):
    mat = M.from_restitution(0.7, 0.7, 5e4, 0.5)
    sc = cluster()
    sim = Simulation(sc, mat, integrator=integrator)
    p0, l0 = momenta(sim)
    contacts = 0
    for _ in range(20):
        sim.run(500)
        # forces of the last evaluation: sum of forces and of torques about the origin vanish
        f, tau = sim.evaluate_forces()
        x = sim.state()["x"]
        fscale = np.abs(f).sum() + 1e-300
        assert np.abs(f.sum(0)).max() < 1e-13 * fscale * 10
        torque = (x[:, 0] * f[:, 1] - x[:, 1] * f[:, 0]).sum() + tau.sum()
        assert abs(torque) < 1e-12 * (np.abs(x).max() * fscale)
        contacts += len(sim.contacts())
    assert contacts > 10  # the checks saw contacts
    assert sim.observables().begun_pp.sum() > 100
    p1, l1 = momenta(sim)
    assert np.abs(p1 - p0).max() < 1e-12  # round-off
    # the integrators conserve L only up to their truncation error (measured: < 1e-8 here)
    assert abs(l1 - l0) < 1e-7 * (np.abs(sim.state()["x"]).max() * np.abs(sim.state()["v"]).sum())


@pytest.mark.parametrize("integrator,bound", [("verlet", 5e-5), ("gear3", 5e-5), ("ab2", 1e-3)])
def test_elastic_gas_energy(integrator, bound):
    """e_n = 1, mu = 0 (no tangential force): kinetic + spring energy over 1e5 steps of a dense
    gas (packing fraction 0.4, ~1400 collisions). Measured worst deviations: Verlet 1.7e-5,
    Gear3 1.5e-5, AB2 4.0e-4 (a slow drift: AB2 is not symplectic)."""
    mat = M.from_restitution(1.0, 1.0, 5e4, 0.0)
    sc = S.gas(100, 14.0, 14.0, speed=1.0, seed=1)
    sim = Simulation(sc, mat, integrator=integrator, dt=mat.tau_c / 100)
    assert not sim.physics["tangential"]
    e0 = sim.kinetic_energy().sum() + sim.elastic_energy()
    worst = 0.0
    for _ in range(100):
        sim.run(1000)
        e = sim.kinetic_energy().sum() + sim.elastic_energy()
        worst = max(worst, abs(e / e0 - 1))
    assert sim.step == 100_000
    assert sim.observables().begun_pp.sum() / 2 > 1000
    assert worst < bound
