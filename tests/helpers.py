"""Small scenes shared by the physics tests (CPU)."""

import os

import numpy as np

from warpdem import ContactLaw, Material, ModelBuilder, Simulation

# the device the physics tests run on: CPU in CI; set WARPDEM_TEST_DEVICE=cuda:0 on a GPU machine
DEVICE = os.environ.get("WARPDEM_TEST_DEVICE", "cpu")

SOIL = dict(density=2600.0, youngs_modulus=5e7, poisson_ratio=0.3)


def material(name="m", **kw) -> Material:
    args = dict(SOIL, friction=0.5, restitution=0.3)
    args.update(kw)
    return Material(name, **args)


def record(sim: Simulation, steps: int, every: int = 1, what=("position", "velocity", "angular_velocity")):
    """Run ``steps`` steps and return {name: (samples, N, 3)} and the sample times [s]."""
    out = {k: [] for k in what}
    times = []
    t0 = sim.time
    for k in range(0, steps, every):
        sim.step(every)
        times.append(t0 + (k + every) * sim.dt)
        if "position" in what:
            out["position"].append(sim.positions())
        if "velocity" in what:
            out["velocity"].append(sim.velocities())
        if "angular_velocity" in what:
            out["angular_velocity"].append(sim.angular_velocities())
    return {k: np.array(v) for k, v in out.items()}, np.array(times)


def crossing_times(t, signal):
    """Times where ``signal`` changes sign, linearly interpolated."""
    s = np.asarray(signal)
    above = s > 0  # a sample exactly at zero counts as below, so it gives one crossing, not two
    idx = np.flatnonzero(above[:-1] != above[1:])
    return [t[i] - s[i] * (t[i + 1] - t[i]) / (s[i + 1] - s[i]) for i in idx]
