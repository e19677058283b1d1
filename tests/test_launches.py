"""Kernels whose threads take a run of particles each (warpdem.engine.launches: 256 a thread on the CPU, one on a
GPU) miss no particle and take none twice, across the runs' boundaries.

A row of identical, independent head-on pairs, a run boundary inside one of them, and spheres dropped onto a
plane (a wall, or a tool mesh) in a count that is not a multiple of the run: every pair and every sphere must
rebound with the rebound/impact speed ratio e of the contact law (../shared/PHYSICS.md: exactly e for the
LIGGGHTS/EDEM damping of Hertz contacts; within 3 % at this time step, as tests/test_collisions.py), and a free
sphere must fly at its initial speed. A particle skipped by a launch would feel no contact (ratio -1 for a pair,
no rebound off the plane); one taken twice would integrate twice (twice the flight).
"""

import math

import numpy as np
import pytest

from warpdem import ContactLaw, ModelBuilder, Simulation
from warpdem.contact.materials import effective_youngs_modulus
from warpdem.engine.launches import CPU_PARTICLES_PER_THREAD
from warpdem.interactions.tool import Tool
from warpdem.interactions.tool_shapes import rectangle

from helpers import DEVICE, SOIL, material

RADIUS = 0.005
E = 0.5  # restitution
SPEED = 1.0  # closing speed [m/s]
RUN = CPU_PARTICLES_PER_THREAD


def hertz_contact_time(m_eff: float, r_eff: float) -> float:
    e_star = effective_youngs_modulus(SOIL["youngs_modulus"], SOIL["poisson_ratio"],
                                      SOIL["youngs_modulus"], SOIL["poisson_ratio"])
    return 2.87 * (m_eff**2 / (r_eff * e_star**2 * SPEED)) ** 0.2


@pytest.mark.parametrize("path", ["particle", "once"])
def test_pairs_across_run_boundaries_all_rebound(path):
    """2 RUN + 4 spheres along x: sphere 0 and the last fly free, the others form head-on pairs (1, 2), (3, 4), ...,
    two of them, (RUN - 1, RUN) and (2 RUN - 1, 2 RUN), split by a run boundary."""
    n = 2 * RUN + 4
    gap = 1e-5
    b = ModelBuilder(gravity=(0.0, 0.0, 0.0))
    m = b.add_material(material(friction=0.0, restitution=E))
    positions, velocities = [], []
    for i in range(n):
        pair, side = divmod(i - 1, 2)
        if i == 0 or i == n - 1:  # free, far from the others
            positions.append((0.1 * pair, 0.5, 0.0))
            velocities.append((0.0, 0.0, 0.3))
        else:
            positions.append((0.1 * pair + (RADIUS + gap / 2) * (2 * side - 1), 0.0, 0.0))
            velocities.append((SPEED / 2 * (1 - 2 * side), 0.0, 0.0))
    b.add_particles(positions, RADIUS, m, velocities=velocities)
    mass = 4 / 3 * math.pi * RADIUS**3 * SOIL["density"]
    t_c = hertz_contact_time(mass / 2, RADIUS / 2)
    dt = t_c / 1000
    sim = Simulation(b.finalize(DEVICE), dt=dt, contact=ContactLaw(normal="hertz", tangential="history"),
                     contact_path=path)
    steps = int((gap / SPEED + 2.5 * t_c) / dt)
    sim.step(steps)
    v = sim.velocities()
    ratio = (v[2:n - 1:2, 0] - v[1:n - 1:2, 0]) / SPEED  # each pair's separation / closing speed
    assert len(ratio) == RUN + 1  # (n - 2) / 2 pairs
    np.testing.assert_allclose(ratio, E, rtol=0.03)
    x = sim.positions()
    for i in (0, n - 1):  # free flight: x = x0 + v t, taken once a step
        assert x[i, 2] == pytest.approx(0.3 * steps * dt, rel=1e-4)


@pytest.mark.parametrize("target", ["wall", "tool"])
def test_spheres_dropped_on_a_plane_all_rebound(target):
    """17 x 17 = RUN + 33 spheres on a 0.02 m grid fall onto a plane z = 0 (a wall, or a two-triangle tool mesh)
    at SPEED: every one rebounds at e SPEED."""
    side = 17
    b = ModelBuilder(gravity=(0.0, 0.0, 0.0))
    m = b.add_material(material("soil", friction=0.0, restitution=E))
    gap = 1e-5
    xy = (np.stack(np.meshgrid(np.arange(side), np.arange(side)), axis=-1).reshape(-1, 2) - side / 2) * 0.02
    positions = np.column_stack([xy, np.full(len(xy), RADIUS + gap)])
    b.add_particles(positions, RADIUS, m, velocities=np.tile((0.0, 0.0, -SPEED), (len(xy), 1)))
    interactions = []
    if target == "wall":
        b.add_wall((0, 0, 0), (0, 0, 1), m)
    else:
        interactions = [Tool("plane", *rectangle(0.5, 0.5), "soil")]
    mass = 4 / 3 * math.pi * RADIUS**3 * SOIL["density"]
    t_c = hertz_contact_time(mass, RADIUS)
    dt = t_c / 1000
    sim = Simulation(b.finalize(DEVICE), dt=dt, interactions=interactions)
    sim.step(int((gap / SPEED + 2.5 * t_c) / dt))
    v = sim.velocities()
    assert len(v) > RUN
    np.testing.assert_allclose(v[:, 2] / SPEED, E, rtol=0.03)
