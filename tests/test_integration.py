"""Time integration: free flight under gravity, and slow motion far from the origin (float32)."""

import numpy as np
import pytest

from warpdem import ModelBuilder, Simulation

from helpers import DEVICE, material


def test_free_fall_matches_the_leapfrog_solution():
    """x_n = x_0 + v_0 t - g dt^2 n (n + 1) / 2 for symplectic Euler (to float32 round-off)."""
    b = ModelBuilder(gravity=(0.0, 0.0, -9.81))
    b.add_particle((0.0, 0.0, 1.0), 0.005, b.add_material(material()), velocity=(0.5, 0.0, 0.0))
    sim = Simulation(b.finalize(DEVICE), dt=5e-5)
    n = 2000
    sim.step(n)
    t = n * sim.dt
    expected = np.array([0.5 * t, 0.0, 1.0 - 9.81 * sim.dt**2 * n * (n + 1) / 2])
    assert np.allclose(sim.positions()[0], expected, rtol=0, atol=2e-6)
    # velocity is a plain float32 sum of n increments: round-off at most n ulp(|v|) / 2
    assert sim.velocities()[0, 2] == pytest.approx(-9.81 * t, abs=float(n * np.spacing(np.float32(9.81 * t)) / 2))


def test_slow_motion_far_from_the_origin_is_not_lost_to_rounding():
    """At x = 0.3 m a float32 step is 3e-8 m; a sphere at 0.1 mm/s moves 2e-9 m per step
    (dt = 2e-5 s), which a plain float32 update would round away. Over 10^4 steps it must
    travel v t = 20 um (+-1 %)."""
    b = ModelBuilder(gravity=(0.0, 0.0, 0.0))
    b.add_particle((0.3, 0.3, 0.3), 0.005, b.add_material(material()), velocity=(1e-4, 0.0, 0.0))
    sim = Simulation(b.finalize(DEVICE), dt=2e-5)
    start = sim.positions()[0].astype(np.float64)
    sim.step(10_000)
    travelled = sim.positions()[0].astype(np.float64) - start
    assert travelled[0] == pytest.approx(1e-4 * 10_000 * 2e-5, rel=0.01)
