"""Cohesion parts ``sjkr`` and ``sjkr2`` and their ``_reduce_off`` variants (issue 11, item 1; acceptance 1 and the SJKR part of 4).

Independent reference: the float64 formulas of LIGGGHTS' src/cohesion_model_sjkr.h and
cohesion_model_sjkr2.h (docs/effects/sjkr.md), with the Hertz spring and dashpot of the EDEM form,
written out here in numpy, and a LIGGGHTS run recorded by tools/run_sjkr_pulloff.py.

* Quasi-static pull-off under prescribed motion (a fixed sphere moving away at 0.01 m/s, so the
  dashpot is 1 % of the pull-off force and is in the reference): against a wall, against a
  triangle-mesh tool of another material (soil-tool adhesion: the same part on the soil-steel pair,
  with its own k), and two unlike spheres (r = 5 and 4 mm). The pull-off force (the largest
  attraction) equals max over delta of (k A(delta) - F_Hertz(delta) - gamma v) at the analytic
  separation overlap within 2 % (the acceptance), and the whole force history matches the reference
  within 0.1 % of the pull-off force (float32 round-off of the overlap, ~1e-9 m on 1e-4 m, is
  below 1e-4 of it).
* Two spheres side by side with LIGGGHTS: tests/data/sjkr_pulloff_liggghts.csv is the output of
  ``python tools/run_sjkr_pulloff.py --write-csv`` (LIGGGHTS 3.8.0 on the same start state,
  tools/peers/sjkr_pulloff/in.pulloff); the histories agree within 0.1 % of the pull-off force.
* A cohesive column of three spheres hangs from a plate (a wall facing down) when k is 1.2 times the
  weight-based bound (the k at which the weakest contact's analytic pull-off force equals the weight
  below it) and falls at 0.8 times that bound.
* The pair property round-trips through a USD scene (material and pair attributes).
* The friction cap of each variant (LIGGGHTS' tangential_reduce): a cohesive sphere sliding on a plane is
  held back by mu |F_Hertz - k A| (sjkr, sjkr2) or mu F_Hertz (sjkr_reduce_off, sjkr2_reduce_off).
"""

import dataclasses
import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from warpdem import ContactLaw, Material, ModelBuilder, Simulation
from warpdem.contact import registry
from warpdem.contact.materials import damping_ratio_from_restitution, effective_youngs_modulus
from warpdem.interactions.tool import Tool
from warpdem.interactions.tool_shapes import box
from warpdem.scene import set_parameter, PairSpec, Scene, parameters
from warpdem.scene import schema
from warpdem.scene.usd import load_scene, save_scene, scene_text

from helpers import DEVICE

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
import run_sjkr_pulloff  # noqa: E402

RHO, E, NU = 2600.0, 5e7, 0.3
STEEL = Material("steel", density=7850.0, youngs_modulus=2e11, poisson_ratio=0.3, friction=0.3, restitution=0.6)


def soil(k: float, restitution: float = 0.5) -> Material:
    return Material("soil", density=RHO, youngs_modulus=E, poisson_ratio=NU, friction=0.5, restitution=restitution,
                    properties={"cohesion_energy_density": k})


# ---------------------------------------------------------------------------------------------
# float64 reference


def area(model: str, delta, r1: float, r2: float | None):
    """Contact area [m^2] of LIGGGHTS' sjkr / sjkr2 at overlap delta; r2 None: a wall or a triangle."""
    delta = np.asarray(delta, dtype=np.float64)
    if r2 is None:
        r = r1
        # sjkr: pi (r^2 - (r - delta)^2); sjkr2: 2 pi r delta
        return math.pi * (r * r - (r - delta) ** 2) if model == "sjkr" else 2.0 * math.pi * r * delta
    d = r1 + r2 - delta
    if model == "sjkr":
        return -math.pi / 4.0 * (d - r1 - r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2) / d ** 2
    return 2.0 * math.pi * (2.0 * r1 * r2 / (r1 + r2)) * delta


def hertz(delta, e_eff, r_eff, m_eff=None, restitution=None, v_open=0.0):
    """Hertz spring [N] minus the dashpot at an opening speed v_open [m/s] (EDEM form)."""
    delta = np.asarray(delta, dtype=np.float64)
    force = 4.0 / 3.0 * e_eff * math.sqrt(r_eff) * delta ** 1.5
    if v_open:
        beta = damping_ratio_from_restitution(restitution)
        gamma = -2.0 * math.sqrt(5.0 / 6.0) * beta * np.sqrt(2.0 * e_eff * np.sqrt(r_eff * delta) * m_eff)
        force = force - gamma * v_open
    return force


def pull_off(force_of_delta, delta_max: float):
    """(largest attraction [N], the overlap where it is [m]) of a force law F(delta) (> 0 repulsive)."""
    delta = np.linspace(delta_max * 1e-6, delta_max, 400_001)
    f = force_of_delta(delta)
    j = int(np.argmin(f))
    return -float(f[j]), float(delta[j])


def sphere_mass(r: float) -> float:
    return RHO * 4.0 / 3.0 * math.pi * r ** 3


# ---------------------------------------------------------------------------------------------
# registration, messages, scenes


def test_the_parts_are_registered_with_their_pair_property_in_the_schema_and_describe():
    assert set(registry.parts_of("cohesion")) >= {"sjkr", "sjkr2"}
    assert ContactLaw(cohesion="sjkr").describe().split()[1] == "cohesion=sjkr"
    assert "cohesion_energy_density [J/m^3]" in ContactLaw(cohesion="sjkr2").part_set.describe()["pair_columns"]
    assert schema.material_attributes()["cohesion_energy_density"].name == "warpdem:cohesionEnergyDensity"
    assert schema.pair_attributes()["cohesion_energy_density"].name == "warpdem:pair:cohesionEnergyDensity"
    with pytest.raises(ValueError, match=r"cohesion_energy_density = -1.0 J/m\^3 must lie in \[0, inf\]"):
        soil(-1.0)
    with pytest.raises(ValueError, match="did you mean 'sjkr'"):
        ContactLaw(cohesion="sjkrr")


def test_two_materials_that_differ_in_k_without_a_pair_entry_are_refused_naming_the_pair():
    b = ModelBuilder()
    b.add_material(soil(7e5))
    b.add_material(Material("steel", density=7850.0, youngs_modulus=2e11, poisson_ratio=0.3, friction=0.5,
                            restitution=0.5))
    b.add_particles(np.array([[0.0, 0.0, 0.01]]), np.array([0.005]), "soil")
    b.add_wall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), "steel")
    model = b.finalize(DEVICE)
    with pytest.raises(ValueError, match=r"'soil' and 'steel' differ in cohesion_energy_density 700000 vs 0 .*"
                                         r"set_pair\('soil', 'steel'"):
        Simulation(model, dt=1e-6, contact=ContactLaw(cohesion="sjkr"))


def test_the_pair_property_round_trips_through_a_usd_scene(tmp_path):
    scene = Scene(name="cohesive")
    scene.soil = soil(7e5, restitution=0.3)
    scene.wall = STEEL
    scene.pairs.append(PairSpec("soil", "steel", friction=0.4, restitution=0.5,
                                properties={"cohesion_energy_density": 1.5e5}))
    scene.contact = ContactLaw(cohesion="sjkr")
    text = scene_text(scene)
    assert "warpdem:cohesionEnergyDensity = 700000" in text
    assert "warpdem:pair:cohesionEnergyDensity = 150000" in text
    assert 'warpdem:contact:cohesion = "sjkr"' in text
    loaded = load_scene(save_scene(scene, tmp_path / "cohesive.usda"))  # the strict reader accepts them
    assert loaded == scene
    assert parameters(loaded)["pairs.soil_steel.cohesion_energy_density"] == 1.5e5
    assert parameters(loaded)["soil.cohesion_energy_density"] == 7e5
    changed = load_scene(tmp_path / "cohesive.usda")
    set_parameter(changed, "soil.cohesion_energy_density", 8e5)  # (the path a sweep or a calibration sets)
    assert dict(changed.soil.properties)["cohesion_energy_density"] == 8e5
    assert loaded.soil.value("cohesion_energy_density") == 7e5 and loaded.contact.cohesion == "sjkr"


# ---------------------------------------------------------------------------------------------
# quasi-static pull-off: wall, triangle mesh, two spheres

R, DELTA0, V, DT, STEPS, EVERY = 0.005, 1.0e-4, 0.01, 2.0e-6, 6000, 10


def fixed_sphere_pulled_off(builder, *, law, interactions=()):
    """A fixed sphere of radius R, overlapping the plane z = 0 (normal +z) by DELTA0 and moving away
    along +z at V: (overlap at step n [m], force on the sphere along z at step n [N]), every EVERY steps."""
    builder.add_particles(np.array([[0.01, -0.007, R - DELTA0]]), np.array([R]), "soil",
                          velocities=np.array([[0.0, 0.0, V]]), fixed=[True])
    sim = Simulation(builder.finalize(DEVICE), dt=DT, contact=law, check_interval=1000, interactions=list(interactions))
    sim.step(1)
    overlap, force = [], []
    for n in range(EVERY, STEPS + 1, EVERY):
        sim.step(EVERY)  # the force array holds the force at the positions of step n
        overlap.append(DELTA0 - n * V * DT)
        force.append(float(sim.state.particle_force.numpy()[0, 2]))
    return np.array(overlap), np.array(force), sim


def check_pull_off(overlap, force, reference):
    """The measured pull-off force within 2 % of the analytic one (acceptance 1), the history within
    0.1 % of it; returns (measured, analytic) [N]."""
    expected, at = pull_off(reference, DELTA0)
    measured = -force.min()
    assert 0.0 < at < DELTA0 and measured == pytest.approx(expected, rel=0.02)
    touching = overlap > 0.0
    assert np.abs(force[touching] - reference(overlap[touching])).max() <= 1e-3 * expected
    assert np.all(force[~touching] == 0.0)  # no attraction once apart
    return measured, expected


@pytest.mark.parametrize("model", ["sjkr", "sjkr2"])
def test_a_sphere_pulled_off_a_plane_detaches_at_k_a_of_the_separation_overlap(model):
    k = 1.0e6
    b = ModelBuilder(gravity=(0.0, 0.0, 0.0))
    b.add_material(soil(k))
    b.add_wall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), "soil")
    overlap, force, _ = fixed_sphere_pulled_off(b, law=ContactLaw(cohesion=model))
    e_eff = effective_youngs_modulus(E, NU, E, NU)

    def reference(delta):
        return hertz(delta, e_eff, R, sphere_mass(R), 0.5, V) - k * area(model, delta, R, None)

    check_pull_off(overlap, force, reference)


def test_a_sphere_pulled_off_a_triangle_mesh_tool_feels_the_soil_tool_adhesion_of_its_pair():
    """The tool (steel) has its own k on the soil-steel pair (2e6 J/m^3, soil-soil 1e5): the
    attraction is k_soil-steel A with A = pi delta (2 r - delta), and the tool feels the opposite force."""
    k_tool = 2.0e6
    b = ModelBuilder(gravity=(0.0, 0.0, 0.0))
    b.add_material(soil(1.0e5))
    b.add_material(STEEL)
    b.set_pair("soil", "steel", friction=0.4, restitution=0.5, cohesion_energy_density=k_tool)
    tool = Tool("plate", *box((-0.03, -0.03, -0.01), (0.03, 0.03, 0.0)), "steel", record_every=1)
    overlap, force, sim = fixed_sphere_pulled_off(b, law=ContactLaw(cohesion="sjkr"), interactions=[tool])
    e_eff = effective_youngs_modulus(E, NU, STEEL.youngs_modulus, STEEL.poisson_ratio)

    def reference(delta):
        return hertz(delta, e_eff, R, sphere_mass(R), 0.5, V) - k_tool * area("sjkr", delta, R, None)

    check_pull_off(overlap, force, reference)
    on_tool = tool.force_history()["force"][:, 2]  # row j: the step of the positions j (record_every = 1)
    assert np.allclose(on_tool[EVERY:STEPS + 1:EVERY], -force, rtol=0.0, atol=1e-6 * -force.min())


@pytest.mark.parametrize("model", ["sjkr", "sjkr2"])
def test_two_spheres_pulled_apart_match_the_formula_and_liggghts_side_by_side(model):
    case = run_sjkr_pulloff.CASE
    wd = run_sjkr_pulloff.run_warpdem(model, DEVICE)
    step, d, fz = wd.T
    r1, r2, k = case["r1"], case["r2"], case["kcoh"]
    e_eff = effective_youngs_modulus(E, NU, E, NU)
    m_eff = sphere_mass(r1) * sphere_mass(r2) / (sphere_mass(r1) + sphere_mass(r2))

    def reference(delta):
        return hertz(delta, e_eff, r1 * r2 / (r1 + r2), m_eff, 0.5, case["v"]) - k * area(model, delta, r1, r2)

    expected, at = pull_off(reference, case["delta0"])
    assert -fz.min() == pytest.approx(expected, rel=0.02)
    overlap = r1 + r2 - d
    touching = overlap > 1e-8  # (d from float32 positions: the sample at the nominal separation is left out)
    assert np.abs(fz[touching] - reference(overlap[touching])).max() <= 1e-3 * expected
    # LIGGGHTS 3.8.0 on the same start state (recorded by tools/run_sjkr_pulloff.py --write-csv)
    lig_step, lig_d, lig_fz = run_sjkr_pulloff.read_csv()[model].T
    assert np.array_equal(lig_step, step)
    assert np.abs(lig_d - d).max() < 1e-8  # the same positions (float32 round-off)
    assert np.abs(lig_fz - fz).max() <= 1e-3 * expected
    assert -lig_fz.min() == pytest.approx(expected, rel=1e-3)  # LIGGGHTS against the formula


# ---------------------------------------------------------------------------------------------
# at rest: where the attraction balances the Hertz spring, and the warning of a deep one


def k_for_resting_overlap(x: float, e_eff: float) -> float:
    """The k [J/m^3] at which two equal spheres (R* = r/2) under sjkr rest at delta = x r, in closed form: the
    exact area (pi/4) delta (4r - delta) against (4/3) E* sqrt(r/2) delta^1.5 gives k = 16 sqrt(x) E* /
    (3 sqrt(2) pi (4 - x)), for any r (derived by hand; the engine and resting_overlap are checked against it)."""
    return 16.0 * math.sqrt(x) * e_eff / (3.0 * math.sqrt(2.0) * math.pi * (4.0 - x))


def test_two_cohesive_spheres_with_no_load_come_to_rest_at_the_balance_of_attraction_and_hertz():
    """Two equal free spheres (r 5 mm, no gravity), started 0.5 x r into each other, pull in under sjkr and settle
    (restitution 0.3) at delta = x r, x = 0.05: the engine's overlap within 0.5 % of the closed form above, and
    resting_overlap (the guard's bisection) within 1e-9. At x = 0.15 (above a fifth of the overlap bound 0.5) the
    run warns, naming the pair and the overlap; at x = 0.05 it does not."""
    from warpdem.contact.parts.cohesion_sjkr import resting_overlap

    e_eff = effective_youngs_modulus(E, NU, E, NU)
    x = 0.05
    k = k_for_resting_overlap(x, e_eff)
    assert resting_overlap("sjkr", k, e_eff, R, R) == pytest.approx(x * R, rel=1e-9)
    b = ModelBuilder(gravity=(0.0, 0.0, 0.0))
    b.add_material(soil(k, restitution=0.3))
    b.add_particles(np.array([[0.0, 0.0, 0.0], [2.0 * R - 0.5 * x * R, 0.0, 0.0]]), np.array([R, R]), "soil")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no warning at x = 0.05
        sim = Simulation(b.finalize(DEVICE), dt=DT, contact=ContactLaw(normal="hertz", cohesion="sjkr"))
    sim.step(20_000)  # 0.04 s: about 80 periods of the contact's oscillation
    gap = float(np.linalg.norm(np.diff(sim.positions(), axis=0)))
    assert 2.0 * R - gap == pytest.approx(x * R, rel=5e-3)
    assert np.abs(sim.velocities()).max() < 1e-6  # at rest

    deep = k_for_resting_overlap(0.15, e_eff)
    b = ModelBuilder(gravity=(0.0, 0.0, 0.0))
    b.add_material(soil(deep, restitution=0.3))
    b.add_particles(np.array([[0.0, 0.0, 0.0], [2.0 * R, 0.0, 0.0]]), np.array([R, R]), "soil")
    with pytest.warns(RuntimeWarning, match=r"'soil'-'soil' \(two spheres\).*overlap of 0\.15 radii \(30% of the "
                                            r"overlap bound 0\.5"):
        Simulation(b.finalize(DEVICE), dt=DT, contact=ContactLaw(normal="hertz", cohesion="sjkr"))


def test_the_resting_overlap_on_a_surface_is_warned_of_for_walls_and_tools_not_for_a_material_without_spheres():
    """Sphere on a surface (R* = r, the pair's E*): warned where the material is a wall's or a tool's; a second
    soil material with no spheres (a soil layer above the bed) is neither, and is not taken for one."""
    import dataclasses

    from warpdem.engine.guards import check_cohesion_overlap

    e_eff = effective_youngs_modulus(E, NU, E, NU)
    # two spheres rest at 0.08 r; a sphere on the near-rigid "layer" (E* about twice the soil's) at about 0.04 r
    k = k_for_resting_overlap(0.08, e_eff)
    b = ModelBuilder(gravity=(0.0, 0.0, 0.0))
    b.add_material(soil(k))
    b.add_material(dataclasses.replace(soil(k), name="layer", youngs_modulus=1e3 * E))
    b.add_particles(np.array([[0.0, 0.0, 0.0]]), np.array([R]), "soil")
    model = b.finalize(DEVICE)
    law = ContactLaw(normal="hertz", cohesion="sjkr")
    assert check_cohesion_overlap(model, law, 0.5) == []  # a fifth of 0.5: 0.1 r, above both
    # a fifth of 0.15: 0.03 r, below both; "layer" has no spheres: a surface only where named one (a tool's)
    alone = check_cohesion_overlap(model, law, 0.15)
    assert len(alone) == 1 and "'soil'-'soil' (two spheres)" in alone[0]
    named = check_cohesion_overlap(model, law, 0.15, surfaces={1})
    assert len(named) == 2 and "'soil'-'layer' (a sphere on a wall or tool)" in named[1]


# ---------------------------------------------------------------------------------------------
# a cohesive column hanging from a plate

COLUMN = 3  # spheres


def column_loads(mass: float):
    """Load on each contact, top down [N]: the plate carries the whole column, each sphere-sphere contact
    the spheres below it."""
    return [(COLUMN - j) * mass * 9.81 for j in range(COLUMN)]


def column_laws(k: float):
    """Static force laws F(delta) [N] of the contacts, top down: plate-sphere, then sphere-sphere."""
    e_eff = effective_youngs_modulus(E, NU, E, NU)
    wall = lambda delta: hertz(delta, e_eff, R) - k * area("sjkr", delta, R, None)  # noqa: E731
    pair = lambda delta: hertz(delta, e_eff, R / 2.0) - k * area("sjkr", delta, R, R)  # noqa: E731
    return [wall] + [pair] * (COLUMN - 1)


def weight_bound(mass: float) -> float:
    """The smallest k [J/m^3] at which every contact's analytic pull-off force carries its load."""
    def short(k):  # > 0: some contact cannot carry its load
        return max(load - pull_off(law, 2e-3)[0] for law, load in zip(column_laws(k), column_loads(mass)))
    low, high = 1e3, 1e8
    for _ in range(60):
        mid = math.sqrt(low * high)
        low, high = (mid, high) if short(mid) > 0 else (low, mid)
    return high


def equilibrium_overlap(law, load: float) -> float:
    """The overlap [m] on the stable branch where the attraction equals the load (law(delta) = -load)."""
    _, low = pull_off(law, 2e-3)
    high = 2e-3
    for _ in range(100):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if law(mid) < -load else (low, mid)
    return 0.5 * (low + high)


def hang(k: float, overlaps, steps: int):
    top = 0.1  # the plate: z = 0.1, facing down
    z = [top - R + overlaps[0]]
    for delta in overlaps[1:]:
        z.append(z[-1] - 2.0 * R + delta)
    b = ModelBuilder(gravity=(0.0, 0.0, -9.81))
    b.add_material(soil(k, restitution=0.3))
    b.add_wall((0.0, 0.0, top), (0.0, 0.0, -1.0), "soil")
    b.add_particles(np.array([[0.0, 0.0, zi] for zi in z]), np.full(COLUMN, R), "soil")
    sim = Simulation(b.finalize(DEVICE), dt=1e-5, contact=ContactLaw(cohesion="sjkr"), check_interval=1000)
    sim.step(steps)
    return np.array(z), sim.positions()[:, 2]


def test_a_cohesive_column_hangs_from_a_plate_above_the_weight_bound_and_falls_below_it():
    """k_min from the analytic pull-off forces (the weakest link is the top sphere-sphere contact: its
    pull-off force is a quarter of the plate's for the same k, and it carries 2/3 of the weight). Above
    (1.2 k_min), started at the static overlaps, the column hangs for 0.05 s (every sphere within 1 % of R
    of its start); below (0.8 k_min) it falls (the lowest sphere drops by more than R in 0.05 s)."""
    mass = sphere_mass(R)
    k_min = weight_bound(mass)
    assert 3e5 < k_min < 1e6  # (about 5.5e5 J/m^3 for these spheres; the exact value is the bisection's)
    laws = column_laws(k_min)
    capacities = [pull_off(law, 2e-3)[0] for law in laws]
    assert capacities[1] == pytest.approx(column_loads(mass)[1], rel=1e-6)  # the weakest link
    strong = 1.2 * k_min
    overlaps = [equilibrium_overlap(law, load) for law, load in zip(column_laws(strong), column_loads(mass))]
    z0, z = hang(strong, overlaps, 5000)
    assert np.abs(z - z0).max() < 0.01 * R
    z0, z = hang(0.8 * k_min, overlaps, 5000)
    assert z0[-1] - z[-1] > R


# ---------------------------------------------------------------------------------------------
# beside a linear spring SJKR holds no tension (engine/guards.py: check_cohesion_spring)


def linear_soil(k: float, k_n: float) -> Material:
    return Material("soil", density=RHO, youngs_modulus=E, poisson_ratio=NU, friction=0.5, restitution=1.0,
                    normal_stiffness=k_n, shear_stiffness=k_n, properties={"cohesion_energy_density": k})


def test_beside_a_linear_spring_sjkr_only_softens_the_contact_and_is_said_to():
    """Analytic: with the linear spring K_n and no dashpot (restitution 1) the force on a sphere pulled off a
    plane is K_n delta - k pi delta (2 R - delta), repulsive for every delta > 0 while k 2 pi R < K_n: no
    pull-off force, whatever k. The run says so (a RuntimeWarning naming the pair), and refuses a k whose
    attraction k 2 pi R reaches K_n (the sphere would sink into the plane)."""
    k_n, k = 2.0e5, 1.0e6  # k 2 pi R = 3.1e4 N/m: 16 % of K_n
    b = ModelBuilder(gravity=(0.0, 0.0, 0.0))
    b.add_material(linear_soil(k, k_n))
    b.add_wall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), "soil")
    with pytest.warns(RuntimeWarning, match="'soil'-'soil'.*hold no tension"):
        overlap, force, sim = fixed_sphere_pulled_off(b, law=ContactLaw(normal="linear", cohesion="sjkr"))
    spring = float(sim.model.pair_table.arrays()["normal_stiffness"][0])
    touching = overlap > 0.0
    reference = spring * overlap[touching] - k * area("sjkr", overlap[touching], R, None)
    assert np.all(reference > 0.0)
    assert np.abs(force[touching] - reference).max() <= 1e-3 * reference.max()
    assert force.min() >= 0.0  # never an attraction: no pull-off force

    b = ModelBuilder(gravity=(0.0, 0.0, 0.0))
    b.add_material(linear_soil(8.0e6, k_n))  # k 2 pi R = 2.5e5 N/m > K_n
    b.add_wall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), "soil")
    b.add_particles(np.array([[0.01, -0.007, R - DELTA0]]), np.array([R]), "soil")
    with pytest.raises(ValueError, match=r"'soil'-'soil'.*sink into each other.*contact.normal = hertz"):
        Simulation(b.finalize(DEVICE), dt=DT, contact=ContactLaw(normal="linear", cohesion="sjkr"))


def test_a_material_nothing_is_made_of_is_no_surface_the_spring_check_refuses():
    """The spring check's refusal of a sphere on a surface (k 2 pi R >= K_n: 4e6 J/m^3 x 2 pi x R = 1.26e5 N/m
    against the pair's 1e5, two springs of 2e5 in series) applies to the materials of walls and tools only. A second
    material declared with the same k and made nothing of (no sphere, wall or tool) does not refuse the run (it did:
    every material of no sphere counted as a tool's); the spheres' own pair (k pi R = 6.3e4 N/m, under K_n) is
    warned of as before. A wall of it is refused, naming the pair."""
    law = ContactLaw(normal="linear", cohesion="sjkr")

    def model(wall: bool):
        b = ModelBuilder(gravity=(0.0, 0.0, 0.0))
        b.add_material(linear_soil(4.0e6, 2.0e5))
        b.add_material(dataclasses.replace(linear_soil(4.0e6, 2.0e5), name="steel"))
        if wall:
            b.add_wall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), "steel")
        b.add_particles(np.array([[0.0, 0.0, 0.02], [0.0, 0.0, 0.02 + 2.5 * R]]), np.array([R, R]), "soil")
        return b.finalize(DEVICE)

    with pytest.warns(RuntimeWarning, match="'soil'-'soil'.*hold no tension"):
        Simulation(model(wall=False), dt=DT, contact=law)
    with pytest.raises(ValueError, match=r"'soil'-'steel'.*a sphere on a wall or tool.*sink into each other"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            Simulation(model(wall=True), dt=DT, contact=law)


# ---------------------------------------------------------------------------------------------
# which normal force caps friction: LIGGGHTS' tangential_reduce on (sjkr) and off (sjkr_reduce_off)


@pytest.mark.parametrize("model", ["sjkr", "sjkr_reduce_off", "sjkr2", "sjkr2_reduce_off"])
def test_a_cohesive_sphere_sliding_on_a_plane_is_held_back_by_the_cap_its_variant_names(model):
    """A fixed sphere pressed 1e-4 m into a plane (no normal motion: the normal force is the Hertz spring
    F_H = 4/3 E* sqrt(R) delta^1.5 less k A exactly) slides along +x at 0.05 m/s. Once it slides (after
    at most 4e-5 m of stick) the friction force is mu times the cap: |F_H - k A| for sjkr and sjkr2 (LIGGGHTS'
    tangential_reduce on), F_H for the _reduce_off parts (its default, off). k A is half of F_H here, so the
    two differ by a factor of two; asserted within 1e-4 of the analytic value (float32 round-off)."""
    delta0, v, steps = 1.0e-4, 0.05, 2000  # 2e-4 m of travel: five times the stick displacement mu F / S_t
    e_eff = effective_youngs_modulus(E, NU, E, NU)
    f_hertz = float(hertz(delta0, e_eff, R))
    area_model = model.replace("_reduce_off", "")
    k = 0.5 * f_hertz / float(area(area_model, delta0, R, None))
    b = ModelBuilder(gravity=(0.0, 0.0, 0.0))
    b.add_material(soil(k))
    b.add_wall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), "soil")
    b.add_particles(np.array([[0.01, -0.007, R - delta0]]), np.array([R]), "soil",
                    velocities=np.array([[v, 0.0, 0.0]]), fixed=[True])
    sim = Simulation(b.finalize(DEVICE), dt=DT, contact=ContactLaw(cohesion=model), check_interval=1000)
    sim.step(steps)
    force = sim.state.particle_force.numpy()[0]
    assert force[2] == pytest.approx(0.5 * f_hertz, rel=1e-4)  # the normal force: F_H - k A either way
    cap = 0.5 * f_hertz if model in ("sjkr", "sjkr2") else f_hertz
    assert -force[0] == pytest.approx(0.5 * cap, rel=1e-4)  # mu = 0.5, against the motion
    assert registry.part("cohesion", model).pair_properties[0].name == "cohesion_energy_density"
