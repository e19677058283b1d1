"""Coarse graining (issue 14: the rules that keep the bulk response when particles are enlarged;
warpdem/scene/coarse.py).

* The rules on a scene: radii, linear and hysteretic stiffnesses, liquid-bridge surface tension and
  viscosity and the time step scale with the factor f; bond stiffness per area with 1/f and the bonding
  gap with f; Young's modulus, density, friction, rolling friction, SJKR energy density and strengths are
  unchanged. A file bed and a bad factor are refused.
* The rules keep a contact's response (the analytic scaling law they rest on: with forces ∝ R², the overlap
  ratio δ/R of a contact is unchanged): a sphere pulled off a plane in the original scene and in the scene
  coarse grained by 1.5 (its radius, overlap and time step × 1.5, the same speed) feels, step for step, forces in
  the ratio f² = 2.25 within 1e-3 of the largest (float32 round-off of the overlap), for Hertz with SJKR cohesion (a
  pull-off) and for the linear spring.
* The bulk (c and φ of the shear box at two sphere sizes) needs boxes tens of diameters wide: a GPU
  measurement, not a test (docs/lab.md, "In the bulk": the same box in diameters keeps c within 7 % and φ within
  2.5° for spheres 1.5 × larger, 4 seeds; the same box in millimetres loses 3.8° of φ).
"""

import math

import numpy as np
import pytest

from warpdem import ModelBuilder, Simulation
from warpdem.scene.coarse import coarse_grained
from warpdem.scene.tree import SceneError
from warpdem.scene.usd import load_scene
from warpdem.sweep.plan import scene_for

from helpers import DEVICE

F = 1.5


def _lab(**changes):
    return scene_for(load_scene("scenes/lab_shear_ci.usda"), changes)


def test_the_rules_scale_what_carries_a_length_and_keep_the_rest():
    scene = _lab(**{"contact.cohesion": "sjkr,liquid_bridge", "soil.cohesion_energy_density": 2e6,
                    "contact.surface_tension": 0.05, "contact.fluid_viscosity": 0.2})
    coarse = coarse_grained(scene, F)
    assert coarse.bed.radius_min == pytest.approx(F * scene.bed.radius_min)
    assert coarse.bed.radius_max == pytest.approx(F * scene.bed.radius_max)
    assert coarse.soil.normal_stiffness == pytest.approx(F * scene.soil.normal_stiffness)
    assert coarse.soil.shear_stiffness == pytest.approx(F * scene.soil.shear_stiffness)
    assert coarse.tools[0].material.normal_stiffness == pytest.approx(F * scene.tools[0].material.normal_stiffness)
    assert coarse.run.dt == pytest.approx(F * scene.run.dt)
    assert coarse.contact.surface_tension == pytest.approx(F * 0.05)
    assert coarse.contact.fluid_viscosity == pytest.approx(F * 0.2)
    for name in ("youngs_modulus", "poisson_ratio", "density", "friction", "rolling_friction"):
        assert getattr(coarse.soil, name) == getattr(scene.soil, name), name
    assert dict(coarse.soil.properties)["cohesion_energy_density"] == 2e6
    assert scene.bed.radius_min == 0.0025  # the scene itself is not changed
    hysteretic = coarse_grained(_lab(**{"contact.normal": "hysteretic", "soil.loading_stiffness": 3e5}), F)
    assert dict(hysteretic.soil.properties)["loading_stiffness"] == pytest.approx(F * 3e5)
    with pytest.raises(SceneError, match="positive"):
        coarse_grained(scene, 0.0)


def test_bonds_scale_their_stiffness_per_area_inversely():
    from warpdem.scene.tree import BondSpec

    scene = _lab()
    scene.bonds = BondSpec(normal_stiffness=3e8, shear_stiffness=1e8, normal_strength=5e3, shear_strength=1e3,
                           bonding_gap=1e-4)
    coarse = coarse_grained(scene, F)
    assert coarse.bonds.normal_stiffness == pytest.approx(3e8 / F)
    assert coarse.bonds.shear_stiffness == pytest.approx(1e8 / F)
    assert coarse.bonds.bonding_gap == pytest.approx(1e-4 * F)
    assert (coarse.bonds.normal_strength, coarse.bonds.shear_strength) == (5e3, 1e3)


def _pulled_off(scene, radius: float, overlap: float, speed: float, steps: int, every: int):
    """Force [N] along z on a fixed sphere of ``radius`` [m] moving off the plane z = 0 at ``speed`` [m/s] from
    ``overlap`` [m], every ``every`` steps of the scene's dt (no gravity, no dashpot: restitution 1)."""
    b = ModelBuilder(gravity=(0.0, 0.0, 0.0))
    import dataclasses

    soil = dataclasses.replace(scene.soil, restitution=1.0)
    b.add_material(soil)
    b.add_wall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), soil.name)
    b.add_particles(np.array([[0.0, 0.0, radius - overlap]]), np.array([radius]), soil.name,
                    velocities=np.array([[0.0, 0.0, speed]]), fixed=[True])
    sim = Simulation(b.finalize(DEVICE), dt=scene.run.dt, contact=scene.contact, check_interval=1000)
    sim.step(1)
    out = []
    for _ in range(steps // every):
        sim.step(every)
        out.append(float(sim.state.particle_force.numpy()[0, 2]))
    return np.array(out)


@pytest.mark.parametrize("law", ["hertz_sjkr", "linear"])
def test_a_coarse_grained_contact_feels_the_forces_of_the_same_stress(law):
    changes = {"contact.normal": "hertz", "contact.cohesion": "sjkr", "soil.cohesion_energy_density": 3e6} \
        if law == "hertz_sjkr" else {}
    scene = _lab(**changes)
    coarse = coarse_grained(scene, F)
    r = 0.0025
    steps, every = 4000, 20
    speed = 2.0e-4 * r / (steps * scene.run.dt) * 1.5  # passes 3e-4 r of overlap in the run: through the pull-off
    fine = _pulled_off(scene, r, 2.0e-4 * r, speed, steps, every)
    big = _pulled_off(coarse, F * r, F * 2.0e-4 * r, speed, steps, every)  # speeds unchanged: v dt ∝ f
    assert np.abs(fine).max() > 0.0
    if law == "hertz_sjkr":
        assert fine.min() < 0.0  # the sphere is held: a pull-off force
    # float32: the sphere's height z ~ r is held to one ulp (2.3e-10 m at 2.5 mm) in each run, so the overlap
    # of a step is known to ~2 ulp; times the steepest contact stiffness of the run (the cohesion slope
    # 2 pi r k = 4.7e4 N/m beside Hertz, k_n = 2e5 N/m for the linear law) that is 1e-5 to 5e-5 N against
    # the largest forces 0.022 / 0.1 N: within 1e-3 of the largest force
    assert np.abs(big / F ** 2 - fine).max() <= 1e-3 * np.abs(fine).max()
    assert math.isclose(coarse.run.dt, F * scene.run.dt)
