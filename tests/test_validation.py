"""Acceptance 8 of the core engine and the run guards: bad input and blow-ups stop with a message."""

import numpy as np
import pytest

from warpdem import ContactLaw, Material, ModelBuilder, ModelError, Simulation, SimulationError, TimeStepError
from warpdem.engine.packing import lattice_bed

from helpers import DEVICE, material


def one_sphere(radius=0.005, **mat):
    b = ModelBuilder()
    m = b.add_material(material(**mat))
    b.add_particle((0.05, 0.05, 0.05), radius, m)
    b.add_box_walls((0, 0, 0), (0.1, 0.1, 0.1), m)
    return b


def test_negative_radius_is_named():
    with pytest.raises(ModelError, match=r"particle 0 has radius -0.005 m"):
        one_sphere(radius=-0.005).finalize(DEVICE)


def test_zero_density_is_named():
    with pytest.raises(ValueError, match=r"material 'm': density = 0.0 kg/m\^3 must be > 0"):
        material(density=0.0)


@pytest.mark.parametrize("nu", [-1.0, 0.5, 0.7])
def test_poisson_ratio_outside_range_is_named(nu):
    with pytest.raises(ValueError, match=rf"poisson_ratio = {nu} must lie in \(-1, 0.5\)"):
        Material("m", density=2600.0, youngs_modulus=5e7, poisson_ratio=nu)


def test_time_step_above_rayleigh_fraction_is_refused_with_the_bound():
    model = one_sphere().finalize(DEVICE)
    with pytest.raises(TimeStepError, match=r"dt = 0.0001 s is 50.7% of the critical time 0.000197.* s "
                                            r"\(Rayleigh time of 'm' at r = 0.005 m\); the limit is 40%"):
        Simulation(model, dt=1e-4)
    Simulation(model, dt=1e-4, allow_large_dt=True)  # the explicit override


def test_particle_outside_the_box_is_named():
    b = ModelBuilder()
    m = b.add_material(material())
    b.add_particle((0.05, 0.05, 0.05), 0.005, m)
    b.add_particle((0.05, 0.15, 0.05), 0.005, m)
    b.add_box_walls((0, 0, 0), (0.1, 0.1, 0.1), m)
    with pytest.raises(ModelError, match=r"particle 1 at \(0.05, 0.15, 0.05\) m lies outside the box"):
        b.finalize(DEVICE)


def test_all_problems_are_listed_at_once():
    b = ModelBuilder()
    m = b.add_material(material())
    b.add_particles([(0.05, 0.05, 0.05), (np.nan, 0, 0)], [-1.0, 0.005], m)
    with pytest.raises(ModelError) as info:
        b.finalize(DEVICE)
    assert len(info.value.problems) == 2
    assert "non-finite position" in str(info.value) and "radius -1.0 m" in str(info.value)


def test_unlike_materials_need_a_pair_entry():
    b = ModelBuilder()
    soil = b.add_material(material("soil", friction=0.5))
    steel = b.add_material(material("steel", friction=0.3))
    b.add_particle((0.05, 0.05, 0.05), 0.005, soil)
    b.add_wall((0, 0, 0), (0, 0, 1), steel)
    with pytest.raises(ModelError, match=r"set it with set_pair\('soil', 'steel', ...\)"):
        b.finalize(DEVICE)
    b.set_pair("soil", "steel", friction=0.4, restitution=0.5)
    b.finalize(DEVICE)


def test_unknown_contact_part_is_named():
    with pytest.raises(ValueError, match=r"unknown rolling contact part 'viscous' \(choose one of: none, "
                                         r"constant_torque, constant_torque_liggghts, epsd, epsd2\)"):
        ContactLaw(rolling="viscous")


def test_overlap_past_its_bound_stops_the_run_naming_step_and_particle():
    """Two spheres created 60 % overlapped: the first step names them and the likely cause."""
    b = ModelBuilder(gravity=(0, 0, 0))
    m = b.add_material(material())
    b.add_particle((0.0, 0, 0), 0.005, m)
    b.add_particle((0.004, 0, 0), 0.005, m)
    sim = Simulation(b.finalize(DEVICE), dt=1e-5)
    with pytest.raises(SimulationError, match=r"overlap of 1.2 radii \(limit 0.5\) at step 0 .*particle 0; largest overlap with each kind of body: particle 1.2: .*created overlapping"):
        sim.step(10)


@pytest.mark.parametrize("field,component,value", [("particle_velocity", 0, np.nan),
                                                   ("particle_angular_velocity", 2, np.inf),
                                                   ("particle_velocity", 1, -np.inf)])
def test_non_finite_state_stops_the_run_naming_step_and_particle(field, component, value):
    """A NaN or infinite velocity or spin (what a diverging run produces) stops the run at that step, naming
    the particle."""
    b = ModelBuilder(gravity=(0, 0, -9.81))
    m = b.add_material(material())
    b.add_particles([(0.0, 0, 0), (0.1, 0, 0), (0.2, 0, 0)], 0.005, m)
    sim = Simulation(b.finalize(DEVICE), dt=1e-5)
    sim.step(7)
    v = getattr(sim.state, field).numpy()
    v[2, component] = value
    getattr(sim.state, field).assign(v)
    with pytest.raises(SimulationError, match=r"non-finite position or velocity at step 7 .*particle 2: "
                                              r"the time step is likely too large"):
        sim.step(10)


def test_neighbour_slots_grow_instead_of_dropping_contacts():
    """Starting with 2 slots per particle, a compacting bed overflows them; the run rolls back,
    grows the slots and ends bitwise equal to a run that had enough slots from the start."""
    positions, radii = lattice_bed((6, 6, 6), 0.0102, 0.005, 0.005, seed=2)

    def run(capacity):
        b = ModelBuilder()
        m = b.add_material(material())
        b.add_particles(positions, radii, m)
        b.add_box_walls((0, 0, 0), (0.0612, 0.0612, 0.08), m)
        sim = Simulation(b.finalize(DEVICE), dt=2e-5, neighbor_capacity=capacity, check_interval=200)
        sim.step(3000)
        return sim

    small, large = run(2), run(32)
    assert small.capacity_growths >= 1 and small.state.neighbor_capacity > 2
    assert np.array_equal(small.positions(), large.positions())
