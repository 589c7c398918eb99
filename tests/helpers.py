"""Measuring helpers shared by the tests."""

import numpy as np

from warpgran.engine import Simulation


def zero_crossings(t, s):
    """Times where the series s changes sign, by linear interpolation."""
    t, s = np.asarray(t), np.asarray(s)
    idx = np.flatnonzero(np.sign(s[:-1]) != np.sign(s[1:]))
    return t[idx] - s[idx] * (t[idx + 1] - t[idx]) / (s[idx + 1] - s[idx])


def trace(sim: Simulation, steps: int, fn):
    """Run one step at a time, recording (time, fn(state)) after each step."""
    ts, vals = [sim.time], [fn(sim.state())]
    for _ in range(steps):
        sim.run(1)
        ts.append(sim.time)
        vals.append(fn(sim.state()))
    return np.array(ts), np.array(vals)
