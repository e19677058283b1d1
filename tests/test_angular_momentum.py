"""Issue 10: a collision of two unequal spheres conserves total angular momentum, for every part set.

Contact forces on the two spheres are equal and opposite and act at one contact point, and the
rolling torques must be equal and opposite too (PHYSICS.md, rolling resistance, erratum: type A
with one common arm R*). Then, with the engine's symplectic Euler step (v += F/m dt, w += T/I dt,
x += v dt), L = sum m x x v + I w about a fixed point changes by dt sum (x x F + T) = 0 each step:
it is conserved exactly up to float32 rounding.

Measured here: the largest |L(t) - L(0)| / |L(0)| over a collision of 4 mm and 7 mm spheres
(oblique, out of plane, both spinning), float64 on the host from the float32 state. On the CPU:
at most 6.5e-7 for every part set (hertz/history/none the largest; it does not grow with the
number of steps: 3.1e-7, 6.5e-7, 5.2e-7, 5.2e-7 at dt = 10, 5, 2.5, 1.25 us); with the type A
torque on each sphere through its own arm r - delta/2 (before the fix) 3.5e-2 for the four
constant_torque sets, and the test failed for exactly those.
"""

import math

import numpy as np
import pytest

from warpdem import ContactLaw, Material, ModelBuilder, Simulation

from helpers import DEVICE

RA, RB, DENSITY = 0.004, 0.007, 2600.0


def masses(radius):
    """Mass [kg] and moment of inertia [kg m^2] as the engine holds them (float32)."""
    m = 4.0 / 3.0 * math.pi * radius**3 * DENSITY
    return float(np.float32(m)), float(np.float32(0.4 * m * radius**2))


def collision(normal, tangential, rolling):
    extra = dict(normal_stiffness=1e5, shear_stiffness=8e4) if normal == "linear" else {}
    mat = Material("m", density=DENSITY, youngs_modulus=5e7, poisson_ratio=0.3, friction=0.5,
                   rolling_friction=0.3, restitution=0.5, **extra)
    b = ModelBuilder(gravity=(0.0, 0.0, 0.0))
    m = b.add_material(mat)
    ma, _ = masses(RA)
    mb, _ = masses(RB)
    offset = np.array([0.0, 0.003, 0.005])  # impact parameter 5.8 mm of R_a + R_b = 11 mm
    along = math.sqrt((RA + RB + 1e-4) ** 2 - offset @ offset)
    d = np.array([-along, 0.0, 0.0]) + offset  # x_a - x_b
    va = np.array([1.0, 0.0, 0.0])
    # centre of mass at rest at the origin: L is then the same about every fixed point
    b.add_particle(mb / (ma + mb) * d, RA, m, velocity=va, angular_velocity=(100.0, -300.0, 200.0))
    b.add_particle(-ma / (ma + mb) * d, RB, m, velocity=-ma / mb * va, angular_velocity=(-150.0, 250.0, 80.0))
    return Simulation(b.finalize(DEVICE), dt=5e-6,
                      contact=ContactLaw(normal=normal, tangential=tangential, rolling=rolling))


def angular_momentum(sim):
    x = sim.positions().astype(np.float64)
    v = sim.velocities().astype(np.float64)
    w = sim.angular_velocities().astype(np.float64)
    (ma, ia), (mb, ib) = masses(RA), masses(RB)
    mass = np.array([ma, mb])[:, None]
    inertia = np.array([ia, ib])[:, None]
    return (mass * np.cross(x, v) + inertia * w).sum(axis=0)


@pytest.mark.parametrize("rolling", ["none", "constant_torque", "constant_torque_liggghts", "epsd"])
@pytest.mark.parametrize("tangential", ["history", "none"])
@pytest.mark.parametrize("normal", ["hertz", "linear"])
def test_collision_of_unequal_spheres_conserves_angular_momentum(normal, tangential, rolling):
    """|L(t) - L(0)| <= 1e-6 |L(0)| through the whole collision.

    Float32 rounding leaves at most 6.5e-7 (module docstring); a net couple mu_r |F_n| (R_b - R_a),
    the per-sphere arms of type A before the fix, left 3.5e-2.
    """
    sim = collision(normal, tangential, rolling)
    start = angular_momentum(sim)
    drift = []
    touched = False
    for _ in range(60):
        sim.step(5)
        drift.append(np.linalg.norm(angular_momentum(sim) - start) / np.linalg.norm(start))
        x = sim.positions()
        touched |= np.linalg.norm(x[0] - x[1]) < RA + RB
    assert touched
    x, v = sim.positions(), sim.velocities()
    assert np.linalg.norm(x[0] - x[1]) > RA + RB and (x[0] - x[1]) @ (v[0] - v[1]) > 0  # apart again
    assert max(drift) <= 1e-6, f"largest relative change of L {max(drift):.3g}"
