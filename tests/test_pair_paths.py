"""The two ways to the sphere-sphere forces (kernels/forces.py) give the same physics.

``pairs_once=True`` (each pair evaluated once by its lower-index owner, then a gather) and
``pairs_once=False`` (each pair evaluated by both owners) differ only in the order of the
float32 sums, and each is reproducible bit for bit.
"""

import numpy as np

from warpdem import ContactLaw, ModelBuilder, Simulation
from warpdem.packing import lattice_bed

from helpers import DEVICE, material


def dense_block(pairs_once: bool, rolling: str = "epsd") -> Simulation:
    """6 x 6 x 6 spheres (r 4-5 mm) on an 8.5 mm lattice: most neighbours overlap at the start."""
    counts, spacing = (6, 6, 6), 0.0085
    positions, radii = lattice_bed(counts, 0.0105, 0.004, 0.005, seed=7)
    positions = positions * (spacing / 0.0105)
    b = ModelBuilder(gravity=(0.0, 0.0, -9.81))
    m = b.add_material(material(rolling_friction=0.1))
    b.add_particles(positions, radii, m)
    b.add_box_walls((0.0, 0.0, 0.0), np.array(counts) * spacing + 0.001, m)
    return Simulation(b.finalize(DEVICE), dt=2e-6, contact=ContactLaw(rolling=rolling),
                      pairs_once=pairs_once, check_interval=50)


def test_pairs_once_matches_both_owners():
    once, twice = dense_block(True), dense_block(False)
    once.step(1)
    twice.step(1)
    f1, f2 = once.state.particle_force.numpy(), twice.state.particle_force.numpy()
    t1, t2 = once.state.particle_torque.numpy(), twice.state.particle_torque.numpy()
    assert once.contact_count() > 300
    scale_f, scale_t = np.abs(f2).max(), max(np.abs(t2).max(), 1e-30)
    assert np.abs(f1 - f2).max() <= 1e-5 * scale_f
    assert np.abs(t1 - t2).max() <= 1e-5 * scale_t
    once.step(199)
    twice.step(199)
    assert once.state.rebuild_count == twice.state.rebuild_count
    assert np.abs(once.positions() - twice.positions()).max() < 1e-8  # [m]
    v1, v2 = once.velocities(), twice.velocities()
    assert np.abs(v1 - v2).max() <= 1e-4 * np.abs(v2).max()


def test_pairs_once_is_reproducible():
    runs = []
    for _ in range(2):
        sim = dense_block(True)
        sim.step(150)
        runs.append((sim.positions(), sim.velocities(), sim.angular_velocities()))
    for a, b in zip(*runs):
        assert np.array_equal(a, b)
