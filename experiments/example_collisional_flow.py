"""A small real run: the chapter 4 collisional flow (section 4.3.2) on the CPU.

L = 50.1 (50 floor disks), 50 flowing disks, sin theta = 0.45, e_n = beta = 0.7, mu = 0.5,
k_n = 5e4 (Table 6.1), AB2 + trapezoid at dt = min(tau_c/100, 1e-4) as in chapter 4.
Runs to t = 200 and averages over 100 <= t < 200: the per-particle energy E, collision rates
N_c, N_w and contact-time fractions t_c, t_w of figure 4.5, and the multiple-contact fractions.

    python experiments/example_collisional_flow.py [t_end]
"""

import sys
import time

import numpy as np

from warpgran import material as M
from warpgran import scene as S
from warpgran.engine import Simulation


def main(t_end: float = 200.0) -> None:
    mat = M.TABLE_6_1
    sc = S.slope(50, 0.45, floor="bumpy", n_s=50, alpha=3.5, seed=1, name="collisional_flow")
    sim = Simulation(sc, mat, integrator="ab2")
    print(f"collisional flow: {sc.n} disks, L = {sc.L:.4g}, dt = {sim.dt:.3g}, {mat.describe()}")
    t0 = time.perf_counter()
    steps_half = int(round(0.5 * t_end / sim.dt))
    sim.run(steps_half)  # transient
    sim.observables(reset=True)
    energies = []
    chunk = steps_half // 20
    for _ in range(20):
        sim.run(chunk)
        energies.append(sim.mean_energy()[0])
    obs = sim.observables()
    T = obs.steps * obs.dt
    wall = time.perf_counter() - t0
    E = obs.energy_sum.mean() / obs.steps
    N_c = obs.begun_pp.mean() / T
    N_w = obs.begun_floor.mean() / T
    t_c = obs.steps_pp.mean() / obs.steps
    t_w = obs.steps_floor.mean() / obs.steps
    tau_w = mat.tau_w
    print(f"t = {sim.time:.1f} in {wall:.1f} s ({sim.step / wall:.3g} steps/s)")
    print(f"E   = {E:.3f}  (instantaneous mean over the window: {np.mean(energies):.3f} +- {np.std(energies):.3f})")
    print(f"N_c = {N_c:.3f}  N_w = {N_w:.3f}  per particle per unit time")
    print(f"t_c = {t_c:.4f}  t_w = {t_w:.4f}")
    print(f"t_c - N_c tau_c = {t_c - N_c * mat.tau_c:.2e}   t_w - N_w tau_w = {t_w - N_w * tau_w:.2e}")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 200.0)
