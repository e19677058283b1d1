"""Scenes as parameter trees and as USD stages: paths, round trip, units, validation messages.

Issue 5, acceptance 1 (a scene saved and loaded gives an identical model, parameter by
parameter) and 2 (every validation path names the prim and the attribute).
"""

import dataclasses

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdPhysics

from warpdem import Material
from warpdem.scene.build import bed_placement, model_builder
from warpdem.scene import (PairSpec, Scene, SceneError, ToolSpec, get_parameter, parameters, set_parameter,
                           validate)
from warpdem.scene.usd import load_scene, save_scene, scene_text, stage_to_scene

STEEL = Material("steel", density=7850.0, youngs_modulus=2e11, poisson_ratio=0.3, friction=0.2, restitution=0.7,
                 rolling_friction=0.01)


def full_scene() -> Scene:
    """A scene with every part set away from its default."""
    scene = Scene(name="roundtrip", description="all parts set")
    scene.wall = STEEL
    scene.pairs.append(PairSpec("soil", "steel", friction=0.3, restitution=0.4, rolling_friction=0.02))
    scene.bed = dataclasses.replace(scene.bed, kind="lattice", radius_min=0.0041, radius_max=0.0049, seed=7,
                                    target_porosity=0.62, settle_time=0.0)
    scene.tools.append(ToolSpec("blade", shape="flat_blade", material=STEEL, depth=0.04, speed=1.5,
                                geometry={"width": 0.05, "height": 0.2, "thickness": 0.01, "rake_deg": 45.0}))
    vertices = np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.02, 0.03]], dtype=np.float32)
    scene.tools.append(ToolSpec("plate", shape="mesh", material=STEEL, mesh_vertices=vertices,
                                mesh_triangles=[[0, 1, 2]], angular_velocity=(0.0, 0.5, 0.0), pivot=(0.0, 0.0, 0.1)))
    set_parameter(scene, "contact.rolling", "epsd")
    set_parameter(scene, "run.dt", 2.5e-5)  # 400 steps an output interval
    set_parameter(scene, "run.duration", 0.1)  # the tools stay clear of the end wall
    set_parameter(scene, "run.skin", 0.0015)
    return scene


def test_parameters_are_addressable_by_dotted_path():
    scene = full_scene()
    set_parameter(scene, "tool.speed", 2.0)  # "tool" is the first tool
    set_parameter(scene, "tools.plate.depth", 0.07)
    set_parameter(scene, "soil.rolling_friction", 0.08)  # a frozen Material: replaced, not mutated
    set_parameter(scene, "tool.geometry.rake_deg", 30.0)
    set_parameter(scene, "pairs.soil_steel.friction", 0.35)
    assert get_parameter(scene, "tools[0].speed") == 2.0
    assert scene.tools[1].depth == 0.07
    assert scene.soil.rolling_friction == 0.08 and get_parameter(scene, "soil.rolling_friction") == 0.08
    assert scene.tools[0].geometry["rake_deg"] == 30.0
    assert scene.pairs[0].friction == 0.35
    assert parameters(scene)["tools.blade.speed"] == 2.0
    with pytest.raises(KeyError, match="no parameter 'speeed'"):
        get_parameter(scene, "tool.speeed")


def test_round_trip_gives_the_same_scene_and_model(tmp_path):
    scene = full_scene()
    path = save_scene(scene, tmp_path / "scene.usda")
    loaded = load_scene(path)
    before, after = parameters(scene), parameters(loaded)
    assert before.keys() == after.keys()
    for key, value in before.items():
        assert np.array_equal(value, after[key]) if isinstance(value, np.ndarray) else value == after[key], key
    assert loaded == scene
    # the models built from both, parameter by parameter
    models = []
    for s in (scene, loaded):
        positions, radii = bed_placement(s)
        models.append(model_builder(s, positions, radii).finalize("cpu"))
    a, b = models
    for key in a.host:
        assert np.array_equal(a.host[key], b.host[key]), key
    for key, table in a.pair_table.arrays().items():
        assert np.array_equal(table, b.pair_table.arrays()[key]), key
    assert a.walls == b.walls and a.gravity == b.gravity


def test_stage_units_and_up_axis_are_honoured(tmp_path):
    """The same scene written in millimetres, grams and y up loads to the same SI, z-up values."""
    from warpdem.scene import schema

    scene = full_scene()
    stage = Usd.Stage.Open(str(save_scene(scene, tmp_path / "si.usda")))
    UsdGeom.SetStageMetersPerUnit(stage, 0.001)
    UsdPhysics.SetStageKilogramsPerUnit(stage, 0.001)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    # SI value of one stage unit: 1 mm, 1 mm/s, 1 g/mm^3 = 1e6 kg/m^3, 1 g/(mm s^2) = 1 Pa, 1 g/s^2 = 1e-3 N/m
    si_per_unit = {"length": 1e-3, "speed": 1e-3, "point": 1e-3, "density": 1e6, "pressure": 1.0,
                   "stiffness": 1e-3, "direction": 1.0, "angular_velocity": 1.0}
    to_y_up = lambda v: (v[0], v[2], -v[1])  # noqa: E731 - z-up (x, y, z) is y-up (x, z, -y)
    for prim in stage.Traverse():
        for table in (schema.MATERIAL, schema.BIN, schema.BED, schema.TOOL, schema.PAIR):
            for spec in table.values():
                a = prim.GetAttribute(spec.name)
                if not a or not a.HasAuthoredValue() or spec.unit not in si_per_unit:
                    continue
                value, k = a.Get(), si_per_unit[spec.unit]
                a.Set(type(value)(*(c / k for c in to_y_up(value))) if spec.unit in ("point", "direction",
                      "angular_velocity") else value / k)
        if prim.IsA(UsdGeom.Mesh) and prim.GetName() == "plate":
            points = UsdGeom.Mesh(prim).GetPointsAttr()
            points.Set([tuple(c / 1e-3 for c in to_y_up(p)) for p in np.array(points.Get(), dtype=np.float64)])
        if prim.IsA(UsdPhysics.Scene):
            UsdPhysics.Scene(prim).GetGravityDirectionAttr().Set((0, -1, 0))
            UsdPhysics.Scene(prim).GetGravityMagnitudeAttr().Set(9810.0)
    loaded = stage_to_scene(stage)
    assert loaded.bin.length == pytest.approx(scene.bin.length, rel=1e-12)
    assert loaded.bed.radius_min == pytest.approx(scene.bed.radius_min, rel=1e-12)
    assert loaded.soil.density == pytest.approx(scene.soil.density, rel=1e-6)  # physics:density is a float
    assert loaded.soil.youngs_modulus == pytest.approx(scene.soil.youngs_modulus, rel=1e-12)
    assert loaded.tools[0].speed == pytest.approx(1.5, rel=1e-12)
    assert loaded.tools[0].direction == pytest.approx((1.0, 0.0, 0.0), abs=1e-12)
    assert loaded.tools[1].angular_velocity == pytest.approx((0.0, 0.5, 0.0), abs=1e-12)
    assert loaded.tools[1].pivot == pytest.approx((0.0, 0.0, 0.1), abs=1e-12)
    assert loaded.run.gravity == pytest.approx((0.0, 0.0, -9.81), rel=1e-6)
    assert np.allclose(loaded.tools[1].mesh_vertices, scene.tools[1].mesh_vertices, atol=1e-7)


def problems_of(edit) -> list[str]:
    """Load the full scene after ``edit(stage)`` and return the loader's problem messages."""
    stage = Usd.Stage.CreateInMemory()
    stage.GetRootLayer().ImportFromString(scene_text(full_scene()))
    edit(stage)
    with pytest.raises(SceneError) as info:
        stage_to_scene(stage)
    return info.value.problems


def attr(stage, prim, name):
    return stage.GetPrimAtPath(prim).GetAttribute(name)


@pytest.mark.parametrize("prim, attribute, edit, expected", [
    # missing
    ("/Scene/Bed", "warpdem:bed:radiusMin", lambda a: a.Clear(), "missing"),
    ("/Scene/Materials/soil", "warpdem:youngsModulus", lambda a: a.Clear(), "missing"),
    ("/Scene/Run", "warpdem:run:dt", lambda a: a.Clear(), "missing"),
    ("/Scene/Tools/blade", "warpdem:motion:speed", lambda a: a.Clear(), "missing"),
    # out of range
    ("/Scene/Bin", "warpdem:bin:width", lambda a: a.Set(-0.1), "must be > 0"),
    ("/Scene/Bed", "warpdem:bed:targetPorosity", lambda a: a.Set(1.5), "must lie in (0, 1)"),
    ("/Scene/Materials/soil", "physics:density", lambda a: a.Set(-1.0), "must be > 0"),
    ("/Scene/Materials/steel", "warpdem:poissonRatio", lambda a: a.Set(0.7), "must lie in (-1, 0.5)"),
    ("/Scene/Materials/Pairs/soil_steel", "warpdem:pair:restitution", lambda a: a.Set(0.0), "must lie in (0, 1]"),
    ("/Scene/Contact", "warpdem:contact:localDamping", lambda a: a.Set(1.0), "must lie in [0, 1)"),
    ("/Scene/Run", "warpdem:run:outputInterval", lambda a: a.Set(1e-6), "shorter than the time step"),
    ("/Scene/Tools/blade", "warpdem:tool:depth", lambda a: a.Set(-0.01), "must be >= 0"),
    ("/Scene/Tools/blade", "warpdem:motion:direction", lambda a: a.Set((2.0, 0.0, 0.0)), "unit 3-vector"),
    # unknown model names
    ("/Scene/Contact", "warpdem:contact:normal", lambda a: a.Set("hooke"), "unknown normal contact part 'hooke'"),
    ("/Scene/Contact", "warpdem:contact:rolling", lambda a: a.Set("typeB"), "unknown rolling contact part"),
    ("/Scene/Bed", "warpdem:bed:kind", lambda a: a.Set("sintered"), "unknown bed kind 'sintered'"),
    ("/Scene/Tools/blade", "warpdem:tool:shape", lambda a: a.Set("spade"), "unknown tool shape 'spade'"),
    ("/Scene/Run", "warpdem:run:measurements", lambda a: a.Set(["forces", "colour"]), "unknown measurement 'colour'"),
])
def test_each_problem_names_the_prim_and_the_attribute(prim, attribute, edit, expected):
    messages = problems_of(lambda stage: edit(attr(stage, prim, attribute)))
    assert any(m.startswith(f"{prim}: {attribute}:") and expected in m for m in messages), messages


@pytest.mark.parametrize("prim, attribute, type_name", [
    ("/Scene/Bed", "warpdem:bed:seed", Sdf.ValueTypeNames.String),
    ("/Scene/Bin", "warpdem:bin:length", Sdf.ValueTypeNames.String),
    ("/Scene/Contact", "warpdem:contact:normal", Sdf.ValueTypeNames.Double),
])
def test_a_wrong_type_names_the_prim_attribute_and_types(prim, attribute, type_name):
    def edit(stage):
        p = stage.GetPrimAtPath(prim)
        p.RemoveProperty(attribute)
        p.CreateAttribute(attribute, type_name).Set("x" if type_name == Sdf.ValueTypeNames.String else 1.0)

    messages = problems_of(edit)
    assert any(m.startswith(f"{prim}: {attribute}: has type {type_name}") for m in messages), messages


def test_a_missing_binding_and_a_missing_prim_are_named():
    def edit(stage):
        stage.GetPrimAtPath("/Scene/Bed").RemoveProperty("material:binding:physics")
        stage.RemovePrim("/Scene/Run")

    messages = problems_of(edit)
    assert any(m.startswith("/Scene/Bed: material:binding:physics: missing") for m in messages), messages
    assert any(m.startswith("/Scene/Run: missing prim") for m in messages), messages


def test_all_problems_are_listed_at_once():
    def edit(stage):
        attr(stage, "/Scene/Bin", "warpdem:bin:width").Set(-1.0)
        attr(stage, "/Scene/Materials/soil", "warpdem:poissonRatio").Set(0.9)
        attr(stage, "/Scene/Contact", "warpdem:contact:normal").Set("hooke")

    assert len(problems_of(edit)) == 3


def test_a_python_scene_is_validated_with_paths():
    scene = full_scene()
    scene.bed.radius_max = 0.001  # below radius_min
    scene.tools[0].speed = float("nan")
    scene.run.skin = -0.001
    with pytest.raises(SceneError) as info:
        validate(scene)
    text = str(info.value)
    assert "bed.radius_max: 0.001 must be >= radius_min" in text
    assert "tools.blade.speed: nan is not a finite number" in text
    assert "run.skin: -0.001 must be > 0" in text


def test_an_unreadable_file_is_a_scene_error(tmp_path):
    bad = tmp_path / "bad.usda"
    bad.write_text("#usda 1.0\n def Xform \"x\" {{{")
    with pytest.raises(SceneError, match="not a readable USD stage"):
        load_scene(bad)
    with pytest.raises(SceneError, match="no such file"):
        load_scene(tmp_path / "missing.usda")


def test_a_missing_pair_names_the_pair_prim_to_add():
    messages = problems_of(lambda stage: stage.RemovePrim("/Scene/Materials/Pairs/soil_steel"))
    assert any(m.startswith("/Scene/Materials/Pairs/soil_steel: missing prim: materials 'soil' and 'steel' differ")
               for m in messages), messages


def test_a_bin_open_at_its_start_has_no_wall_at_x0_in_the_tool_run():
    """bin.open_start: the tool run's walls are x = length, y = 0, y = width and the floor (no x = 0 wall,
    so a tool may start outside the bin); the bed still settles in the closed box. It round-trips."""
    scene = full_scene()
    set_parameter(scene, "bin.open_start", True)
    positions, radii = bed_placement(scene)
    closed = model_builder(scene, positions, radii)
    opened = model_builder(scene, positions, radii, open_start=True)
    assert [w.name for w in closed.walls] == ["x_min", "x_max", "y_min", "y_max", "z_min"]
    assert [w.name for w in opened.walls] == ["x_max", "y_min", "y_max", "z_min"]
    stage = Usd.Stage.CreateInMemory()
    stage.GetRootLayer().ImportFromString(scene_text(scene))
    assert stage.GetPrimAtPath("/Scene/Bin").GetAttribute("warpdem:bin:openStart").Get() is True
    assert stage_to_scene(stage).bin.open_start is True


def test_the_neighbour_skin_changes_the_rebuilds_not_the_results():
    """run.skin [m]: a listed pair apart adds exactly zero and the lists keep a fixed order, so a run is bit for
    bit the same at any skin (the reference: the run at the default skin); only the number of list rebuilds
    changes (the CI blade at 1-2 m/s: every 10 steps at the default 1 mm)."""
    from warpdem.bench.blade_ci import blade_scene
    from warpdem.scene.build import build_simulation, make_bed

    scene = blade_scene()
    assert get_parameter(scene, "run.skin") == 0.003
    bed = make_bed(dataclasses.replace(scene, bed=dataclasses.replace(scene.bed, settle_time=0.02)), device="cpu")
    runs = {}
    for skin in (None, 0.003):
        sim, tools, _ = build_simulation(dataclasses.replace(scene, run=dataclasses.replace(scene.run, skin=skin)), bed,
                                         device="cpu")
        sim.step(600)
        runs[skin] = (sim.positions(), sim.angular_velocities(), tools[0].force_history()["force"],
                      sim.state.rebuild_count, sim.skin)
    (x0, w0, f0, n0, s0), (x1, w1, f1, n1, s1) = runs[None], runs[0.003]
    assert s0 < 0.2 * scene.bed.radius_max * (1 + 1e-9) and s1 == 0.003  # the default: 0.2 x the largest radius
    assert np.array_equal(x0, x1) and np.array_equal(w0, w1) and np.array_equal(f0, f1)
    assert n1 < 0.6 * n0, (n0, n1)
