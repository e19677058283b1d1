"""The soil profile (warpdem.scene.profile, scene path ``profile.*``): cohesion rising with depth below the settled
surface, the soil in layers (issue 15's "strength rising with depth" candidate).

Independent reference: the Hertz spring and LIGGGHTS' sjkr area (src/cohesion_model_sjkr.h) written out here in
float64, with k the profile's value at the contact's two particles' layer mid-depths computed by hand from the
definition k(z) = k_soil + g z (not by the module's own functions), at the overlap of the centres as the model holds
them (float32). Tolerance: 1e-4 of the force (float32 arithmetic).
"""

import json
import math

import numpy as np
import pytest

from warpdem import Simulation
from warpdem.bench.blade_ci import blade_scene
from warpdem.calibration.effects import library
from warpdem.scene import set_parameter
from warpdem.scene.build import model_builder
from warpdem.scene.profile import particle_layers
from warpdem.scene.tree import SceneError
from warpdem.scene.usd import load_scene, save_scene
from warpdem.scene.validate import problems, validate

from helpers import DEVICE

G = 4.0e7  # cohesion gradient [J/m^3 per m]
K_SOIL = 2.0e5  # the soil's own k [J/m^3]


def profiled_scene(gradient=G, thickness=0.01):
    scene = blade_scene()
    set_parameter(scene, "contact.cohesion", "sjkr_reduce_off")
    set_parameter(scene, "soil.cohesion_energy_density", K_SOIL)
    set_parameter(scene, "pairs.soil_steel.cohesion_energy_density", 0.0)  # no soil-tool adhesion
    set_parameter(scene, "profile.cohesion_gradient", gradient)
    set_parameter(scene, "profile.layer_thickness", thickness)
    scene.run.gravity = (0.0, 0.0, 0.0)
    return scene


def sjkr_area(delta, r1, r2):
    d = r1 + r2 - delta
    return -math.pi / 4.0 * (d - r1 - r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2) / d ** 2


@pytest.mark.parametrize("depth_max", [None, 0.05])
def test_two_spheres_feel_the_cohesion_of_their_layers_mean_depth(depth_max):
    """Pairs of touching spheres at several depths below a surface at z = 0.09 m (layers of 10 mm): each pair's
    normal force is Hertz - k A with k = k_soil + g (mean of the two layers' mid-depths, each capped at depth_max)."""
    scene = profiled_scene()
    scene.profile.depth_max = depth_max
    cap = math.inf if depth_max is None else depth_max
    surface, r, delta = 0.09, 0.004, 2.0e-5
    # (depth of sphere 1's centre, depth of sphere 2's centre) [m]: same layer, neighbouring layers, a pair above
    # the surface (the top layer), a deep pair
    depths = [(0.013, 0.017), (0.018, 0.0225), (-0.002, 0.004), (0.068, 0.0745)]
    layer_mid = lambda z: min((min(max(math.floor(z / 0.01), 0), 9) + 0.5) * 0.01, cap)  # noqa: E731  (10 layers)
    positions, expected = [], []
    e_star = 5e7 / (2.0 * (1.0 - 0.3 ** 2))
    hertz = 4.0 / 3.0 * e_star * math.sqrt(r / 2.0) * delta ** 1.5  # R* = r / 2
    for n, (z1, z2) in enumerate(depths):
        c1 = np.array([0.03 + 0.05 * n, 0.04, surface - z1])
        dz = z2 - z1  # sphere 2 at the centre distance 2 r - delta, its centre at depth z2
        c2 = c1 + np.array([math.sqrt((2 * r - delta) ** 2 - dz ** 2), 0.0, -dz])
        positions += [c1, c2]
        k = K_SOIL + G * 0.5 * (layer_mid(z1) + layer_mid(z2))
        # the overlap of the centres as the model holds them (float32: ~1e-8 m of 2e-5 m)
        held = np.linalg.norm(c1.astype(np.float32).astype(np.float64) - c2.astype(np.float32).astype(np.float64))
        d = 2 * r - held
        expected.append(4.0 / 3.0 * e_star * math.sqrt(r / 2.0) * d ** 1.5 - k * sjkr_area(d, r, r))
    positions = np.array(positions)
    layers = particle_layers(scene, positions, surface)
    model = model_builder(scene, positions, np.full(len(positions), r), layers=layers).finalize(DEVICE)
    sim = Simulation(model, dt=1e-9, contact=scene.contact, skin=0.001)
    sim.step(1)
    force = sim.to_original(sim.state.particle_force.numpy())
    for n, f in enumerate(expected):
        c1, c2 = positions[2 * n], positions[2 * n + 1]
        normal = (c1 - c2) / np.linalg.norm(c1 - c2)  # from 2 to 1: the force on 1 along it (> 0 repulsive)
        assert float(force[2 * n] @ normal) == pytest.approx(f, rel=1e-4, abs=1e-4 * abs(f)), (n, depths[n])
        assert float(force[2 * n + 1] @ normal) == pytest.approx(-f, rel=1e-4, abs=1e-4 * abs(f))
    # the deep pair attracts (k ~ 3e6 J/m^3 there), the shallow ones are pushed apart less than Hertz alone
    assert expected[3] < expected[0] < hertz


def test_the_layers_copy_the_soil_against_walls_and_tools():
    scene = profiled_scene()
    positions = np.array([[0.05, 0.04, 0.085], [0.05, 0.04, 0.02]])
    builder = model_builder(scene, positions, np.full(2, 0.004), layers=particle_layers(scene, positions, 0.09))
    table = builder.pair_table
    soil, steel = table.index("soil"), table.index("steel")
    names = ("friction", "restitution", "rolling_friction", "cohesion_energy_density")
    for name in ("soil@0", "soil@6"):
        assert table.pair_values(table.index(name), steel, names) == table.pair_values(soil, steel, names)
    # layers 0 and 6 (mid-depths 5, 65 mm) in contact: k at their mean depth 35 mm
    assert table.pair_values(table.index("soil@0"), table.index("soil@6"), names)["cohesion_energy_density"] == \
        pytest.approx(K_SOIL + G * 0.035)
    assert [table.materials[i].name for i in builder._materials[0]] == ["soil@0", "soil@6"]  # depths 5, 70 mm
    # no layers (a bed settling as one soil): the uniform soil
    plain = model_builder(scene, positions, np.full(2, 0.004))
    assert [plain.pair_table.materials[i].name for i in plain._materials[0]] == ["soil", "soil"]


def test_a_profile_without_sjkr_or_with_bonds_is_refused_naming_the_path():
    scene = profiled_scene()
    set_parameter(scene, "contact.cohesion", "none")
    [p] = [p for p in problems(scene) if p.path == "profile.cohesion_gradient"]
    assert "needs an SJKR cohesion part" in p.message
    scene = profiled_scene(gradient=-1.0)
    assert any(p.path == "profile.cohesion_gradient" and ">= 0" in p.message for p in problems(scene))
    scene = profiled_scene(thickness=1e-4)
    with pytest.raises(SceneError, match="profile.layer_thickness.*1000 layers"):
        validate(scene)


def test_the_profile_round_trips_through_usd(tmp_path):
    scene = profiled_scene()
    scene.run.gravity = (0.0, 0.0, -9.81)
    path = save_scene(scene, tmp_path / "profiled.usda")
    assert "warpdem:profile:cohesionGradient = 40000000" in path.read_text()
    assert load_scene(path) == scene
    assert "Profile" not in save_scene(blade_scene(), tmp_path / "plain.usda").read_text()  # only where it is set


def test_the_library_offers_cohesion_rising_with_depth_to_the_upper_cohesion_levels_at_twice_the_tool_depth():
    scene = blade_scene()
    [effect] = [e for e in library(scene) if e.name == "cohesion_gradient"]
    cohesion = next(e for e in library(scene) if e.name == "cohesion")
    depth_max = 2.0 * scene.tools[0].depth
    assert effect.parameter == "profile.cohesion_gradient" and effect.off == 0.0
    assert [g * depth_max for g in effect.levels] == pytest.approx(list(cohesion.levels[1:]), rel=0.03)
    settings = effect.settings(effect.levels[0])
    assert settings["contact.cohesion"] == "sjkr_reduce_off" and settings["profile.depth_max"] == depth_max


def test_profiled_worlds_are_their_runs_made_one_by_one(tmp_path):
    """Batched worlds with beds of their own take their layers from their own surfaces: the sweep's table and
    force histories are those of the runs made one by one, every byte (the profile changes the batch key, so the
    two gradients run as two simulations); the profiled runs' draught is the larger over the two beds (cohesion
    rising with depth, 1e6 J/m^3 at the blade's 25 mm, 2.8e6 at the floor). Over both beds, not each: one run of this
    700-sphere bin scatters by about 30 % (six beds, 2026-12-24: uniform 6.88 N sd 2.0, profiled 10.08 N sd 3.2, and
    bed 2 ran 7.39 N profiled against 9.20 N uniform once the layers counted from the tool's surface; 9.43 N before,
    when they counted from the 99th percentile of the tops; tools/BENCHMARKS.md)."""
    from sweep_helpers import tiny_scene

    from warpdem.sweep import grid_plan, read_table, run_sweep

    scene = tiny_scene()
    set_parameter(scene, "contact.cohesion", "sjkr_reduce_off")
    plan = grid_plan(scene, ["bed.seed=1,2", "profile.cohesion_gradient=0,4e7"])
    alone = run_sweep(scene, plan, tmp_path / "alone", workers=0, device=DEVICE, previews=False, plots=False,
                      batch=1)
    batched = run_sweep(scene, plan, tmp_path / "batched", workers=0, device=DEVICE, previews=False, plots=False,
                        batch=4)
    assert [r["status"] for r in batched.rows] == ["done"] * 4, [r["error"] for r in batched.rows]
    assert [r["batch"] for r in batched.rows] == [2] * 4

    def cells(rows):
        return [{k: v for k, v in row.items() if not k.startswith(("wall_time", "batch"))} for row in rows]

    assert cells(read_table(batched.csv)[1]) == cells(read_table(alone.csv)[1])
    for a, b in zip(alone.rows, batched.rows):
        assert (tmp_path / "alone" / a["folder"] / "forces.csv").read_bytes() == \
            (tmp_path / "batched" / b["folder"] / "forces.csv").read_bytes()
    by = {(r["bed.seed"], r["profile.cohesion_gradient"]): r["draught_mean"] for r in batched.rows}
    assert by[(1, 4e7)] + by[(2, 4e7)] > by[(1, 0.0)] + by[(2, 0.0)], by


def test_runs_sharing_the_uniform_bed_take_their_layers_as_the_tools_start(tmp_path):
    """The calibration loop's candidates start from the scene's own bed (share_bed): the profile then acts from the
    tool run's start, each particle in its depth's layer (before 2026-12-24 such runs silently ran the uniform soil:
    the draught of every level was the baseline's to the last digit)."""
    from sweep_helpers import tiny_scene

    from warpdem.sweep import grid_plan, run_sweep

    scene = tiny_scene()
    set_parameter(scene, "contact.cohesion", "sjkr_reduce_off")
    plan = grid_plan(scene, ["profile.cohesion_gradient=0,4e7"])
    result = run_sweep(scene, plan, tmp_path / "shared", workers=0, device=DEVICE, previews=False, plots=False, batch=1,
                       share_bed=("profile.cohesion_gradient",))
    assert [r["status"] for r in result.rows] == ["done"] * 2, [r["error"] for r in result.rows]
    assert result.rows[0]["bed"] == result.rows[1]["bed"]  # one bed, settled as the uniform soil
    uniform, profiled = (r["draught_mean"] for r in result.rows)
    assert profiled > uniform, (uniform, profiled)
    report = json.loads((tmp_path / "shared" / result.rows[1]["folder"] / "report.json").read_text())
    layers = report["profile"]["layers"]  # the run's report says what it ran: every particle in a layer
    assert sum(layer["particles"] for layer in layers) == report["particle_count"]
    assert layers[2]["depth_m"] == [0.02, 0.03] and layers[2]["cohesion_energy_density_J_m3"] == pytest.approx(1e6)
    assert "profile" not in json.loads((tmp_path / "shared" / result.rows[0]["folder"] / "report.json").read_text())


def test_the_layers_count_their_depth_from_the_surface_the_first_tool_counts_its_own_from():
    """A tool at depth d cuts the layer at depth d: the layers' depths count from the surface the scene's first tool is
    placed on, by its ``depth_from`` (before 2026-12-24 evening from the 99th percentile of the tops whatever the
    tool's rule: on the CI bed 0.6 radius above the column tops the default rule uses). The reference: each rule's
    surface as warpdem.scene.placement.tool_surfaces gives it (tested in tests/test_measures.py and
    tests/test_bed_file.py) and each particle's layer by hand from the definition, floor((surface - z) / h) clipped.
    The bed: a cubic lattice of 9 mm spheres five high, a sixth sphere on one site in eight, so that the rules'
    surfaces part (the 99th percentile on the extra spheres, the column tops between)."""
    from warpdem.scene.build import Bed
    from warpdem.scene.placement import tool_surfaces
    from warpdem.scene.profile import layer_count, layer_surface, run_layers
    from warpdem.measure.soil import bed_surface, soil_surface

    r = 0.0045
    sites = [(0.03 + 2 * r * ix, r + 2 * r * iy) for ix in range(20) for iy in range(8)]
    centres = [(x, y, r + 2 * r * iz) for x, y in sites for iz in range(5)]
    centres += [(x, y, r + 2 * r * 5) for k, (x, y) in enumerate(sites) if k % 8 == 3]
    p = np.array(centres)
    radii = np.full(len(p), r)
    top = bed_surface(p, radii)
    bed = Bed(p, radii, np.zeros_like(p), np.zeros_like(p), surface=top)
    surfaces = {}
    for rule in ("bed_top", "bed", "path"):
        scene = profiled_scene()
        scene.tools[0].depth_from = rule
        surface = tool_surfaces(scene, p, radii, top)[0]
        surfaces[rule] = surface
        assert layer_surface(scene, p, radii, top) == surface
        h = scene.profile.layer_thickness
        expected = np.clip(np.floor((surface - p[:, 2]) / h), 0, layer_count(scene) - 1).astype(np.int32)
        assert np.array_equal(run_layers(scene, bed), expected), rule
        assert np.array_equal(run_layers(scene, bed, surface), expected), rule
    assert surfaces["bed_top"] == pytest.approx(6 * 2 * r) and surfaces["bed_top"] - surfaces["bed"] > 0.5 * r, surfaces
    tool_less = profiled_scene()
    tool_less.tools = []
    assert layer_surface(tool_less, p, radii, top) == pytest.approx(soil_surface(p, radii))
