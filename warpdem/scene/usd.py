"""Scenes as OpenUSD stages: :func:`load_scene` (stage -> validated :class:`~warpdem.scene.Scene`, in
:mod:`.usd_read`) and :func:`save_scene` (Scene -> .usda, here). The format is described in docs/scene-format.md; every
name comes from :mod:`warpdem.scene.schema`.

Stage units are honoured: lengths scale by ``metersPerUnit``, masses by ``kilogramsPerUnit``
(UsdPhysics), and a y-up stage is rotated into warpdem's z-up frame. Scenes are written in
metres, kilograms and z up. The loader lists every problem at once, each naming the prim
path and the attribute (missing, wrong type, out of range, unknown name).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt

from . import schema
from ..contact import registry
from .files import atomic_write_text
from .tree import BinSpec, ProfileSpec, Scene, ToolSpec
from .usd_read import load_scene, mesh_from_prim, stage_to_scene  # noqa: F401  (re-exported)

__all__ = ["load_scene", "save_scene", "scene_to_stage", "stage_to_scene", "mesh_from_prim", "write_tool_mesh", "write_material",
           "calibrated_with",
           "scene_text"]


def _set(prim, attr: schema.Attr, value) -> None:
    if value is None:
        return
    if attr.type in (Sdf.ValueTypeNames.Vector3d, Sdf.ValueTypeNames.Point3d, Sdf.ValueTypeNames.Vector3f):
        value = Gf.Vec3d(*[float(c) for c in value])
    elif attr.type == Sdf.ValueTypeNames.TokenArray:
        value = Vt.TokenArray(list(value))
    elif attr.type == Sdf.ValueTypeNames.Asset:  # absolute: the written scene finds the file wherever it is saved
        value = Sdf.AssetPath(os.path.abspath(os.fspath(value)))
    prim.CreateAttribute(attr.name, attr.type, custom=not attr.name.startswith("physics:")).Set(value)


def _set_fields(prim, table: dict, obj) -> None:
    for name, attr in table.items():
        _set(prim, attr, getattr(obj, name))


def _set_extra(prim, table: dict, values: dict) -> None:
    """The parts' extra pair properties that are set (the others keep their part's default)."""
    for name, value in values.items():
        _set(prim, table[name], value)


def _bind(prim, material_prim) -> None:
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(UsdShade.Material(material_prim),
                                                 UsdShade.Tokens.weakerThanDescendants, schema.BINDING_PURPOSE)


def _display_mesh(tool: ToolSpec):
    """The mesh a viewer shows for a tool prim: its own for shape 'mesh', else the parametric shape at
    its coarsest resolution (the loader reads the parameters, never these points)."""
    if tool.shape == "mesh":
        return tool.mesh_vertices, tool.mesh_triangles
    from .build import tool_mesh

    try:
        return tool_mesh(dataclasses.replace(tool, geometry={**tool.geometry, "resolution": None}))
    except (TypeError, ValueError):  # parameters that the shape does not take: nothing to show
        return None


def _bin_display(stage, path: str, b: BinSpec) -> None:
    """An open-topped box mesh of the bin walls, for viewers (the loader reads the warpdem:bin attributes)."""
    L, W, H = b.length, b.width, b.height
    points = [(0, 0, 0), (L, 0, 0), (L, W, 0), (0, W, 0), (0, 0, H), (L, 0, H), (L, W, H), (0, W, H)]
    faces = [(0, 3, 2, 1), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([Gf.Vec3f(*p) for p in points])
    mesh.CreateFaceVertexCountsAttr([4] * len(faces))
    mesh.CreateFaceVertexIndicesAttr([i for f in faces for i in f])
    mesh.CreateDoubleSidedAttr(True)
    mesh.CreateDisplayOpacityAttr([0.25])


def _material_prim(stage, path: str, m) -> Usd.Prim:
    """A UsdShade.Material with PhysicsMaterialAPI holding every field of ``m`` (a Material)."""
    prim = UsdShade.Material.Define(stage, path).GetPrim()
    UsdPhysics.MaterialAPI.Apply(prim)
    _set_fields(prim, schema.MATERIAL, m)
    _set_extra(prim, schema.material_attributes(), dict(m.properties))
    prim.CreateAttribute(schema.MATERIAL_DYNAMIC_FRICTION, Sdf.ValueTypeNames.Float).Set(m.friction)
    return prim


def calibrated_with(contact) -> str:
    """The ``warpdem:material:calibratedWith`` text of a contact law: ``normal=hertz;...;cohesion=sjkr``."""
    return ";".join(f"{kind}={getattr(contact, kind)}" for kind in schema.CALIBRATED_PART_KINDS)


def write_material(path, material, contact, *, source: str = "") -> Path:
    """A .usda holding one physics material (the defaultPrim, named as ``material``) and the contact-law
    parts its values assume (``warpdem:material:calibratedWith``), written atomically.

    A tillage scene uses it by referencing it from its own material prim, with no opinions of its own::

        def Material "Soil" (prepend references = @calibrated_soil.usda@) {}

    and the scene loader refuses a scene whose contact law lacks one of the recorded parts.

    Args:
        path: The file to write (.usda).
        material: The :class:`~warpdem.contact.materials.Material` (SI values).
        contact: The :class:`~warpdem.contact.law.ContactLaw` the values were calibrated with.
        source: What the values come from (the layer's documentation).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdPhysics.SetStageKilogramsPerUnit(stage, 1.0)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    prim = _material_prim(stage, f"/{material.name}", material)
    _set(prim, schema.MATERIAL_CALIBRATED_WITH, calibrated_with(contact))
    stage.SetDefaultPrim(prim)
    stage.GetRootLayer().documentation = f"physics material written by warpdem: {source}" if source else "physics material"
    atomic_write_text(path, stage.GetRootLayer().ExportToString())
    return path


def scene_to_stage(scene: Scene, stage: Usd.Stage | None = None) -> Usd.Stage:
    """Write a Scene into a stage (in memory unless given), in metres, kilograms, z up."""
    stage = stage or Usd.Stage.CreateInMemory()
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdPhysics.SetStageKilogramsPerUnit(stage, 1.0)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    stage.GetRootLayer().documentation = scene.description
    root = UsdGeom.Xform.Define(stage, schema.SCENE_PRIM).GetPrim()
    stage.SetDefaultPrim(root)
    _set(root, schema.SCENE_NAME, scene.name)
    at = lambda key: f"{schema.SCENE_PRIM}/{schema.PRIMS[key]}"  # noqa: E731

    physics = UsdPhysics.Scene.Define(stage, at("physics_scene"))
    g = np.asarray(scene.run.gravity, dtype=np.float64)
    magnitude = float(np.linalg.norm(g))
    physics.CreateGravityMagnitudeAttr(magnitude)
    physics.CreateGravityDirectionAttr(Gf.Vec3f(*(g / magnitude if magnitude > 0 else (0.0, 0.0, -1.0))))

    UsdGeom.Scope.Define(stage, at("materials"))
    material_prims = {}
    for m in scene.materials():
        material_prims[m.name] = _material_prim(stage, f"{at('materials')}/{m.name}", m)
    if scene.pairs:
        UsdGeom.Scope.Define(stage, at("pairs"))
    for pair in scene.pairs:
        prim = UsdGeom.Scope.Define(stage, f"{at('pairs')}/{pair.name}").GetPrim()
        prim.CreateRelationship(schema.PAIR_MATERIALS, custom=True).SetTargets(
            [material_prims[pair.a].GetPath(), material_prims[pair.b].GetPath()])
        _set_fields(prim, schema.PAIR, pair)
        _set_extra(prim, schema.pair_attributes(), pair.properties)

    bin_prim = UsdGeom.Xform.Define(stage, at("bin")).GetPrim()
    _set_fields(bin_prim, schema.BIN, scene.bin)
    _bind(bin_prim, material_prims[scene.wall_material.name])
    _bin_display(stage, f"{at('bin')}/Walls", scene.bin)
    bed = UsdGeom.Xform.Define(stage, at("bed")).GetPrim()
    _set_fields(bed, {k: a for k, a in schema.BED.items() if k in scene.bed.fields_used()}, scene.bed)
    _bind(bed, material_prims[scene.soil.name])

    UsdGeom.Scope.Define(stage, at("tools"))
    for tool in scene.tools:
        mesh = UsdGeom.Mesh.Define(stage, f"{at('tools')}/{tool.name}")
        prim = mesh.GetPrim()
        _set_fields(prim, schema.TOOL, tool)
        for key, value in tool.geometry.items():
            _set(prim, schema.Attr(schema.TOOL_GEOMETRY_PREFIX + key, Sdf.ValueTypeNames.Double), float(value))
        _bind(prim, material_prims[tool.material.name])
        shown = _display_mesh(tool)
        if shown is not None:
            _mesh_attributes(mesh, *shown)

    contact = UsdGeom.Scope.Define(stage, at("contact")).GetPrim()
    chosen = {s.name for s in scene.contact.part_set.settings} | {name for name, _ in scene.contact.settings}
    _set_fields(contact, {k: a for k, a in schema.contact_attributes().items()
                          if registry.setting_owner(k) is None or k in chosen}, scene.contact)
    if scene.bonds is not None:
        _set_fields(UsdGeom.Scope.Define(stage, at("bonds")).GetPrim(), schema.BONDS, scene.bonds)
    if scene.profile != ProfileSpec():  # only where the soil changes with depth: other scenes' text unchanged
        _set_fields(UsdGeom.Scope.Define(stage, at("profile")).GetPrim(), schema.PROFILE, scene.profile)
    run = UsdGeom.Scope.Define(stage, at("run")).GetPrim()
    _set_fields(run, schema.RUN, scene.run)
    return stage


def save_scene(scene: Scene, path) -> Path:
    """Write a scene file (.usda) atomically; returns its path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, scene_text(scene))
    return path


def scene_text(scene: Scene) -> str:
    """The .usda text of a scene."""
    stage = scene_to_stage(scene)  # held: the layer lives only as long as its stage
    return stage.GetRootLayer().ExportToString()


def _mesh_attributes(mesh: UsdGeom.Mesh, vertices, triangles) -> None:
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(vertices, dtype=np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(triangles)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.asarray(triangles, dtype=np.int32).ravel()))


def write_tool_mesh(path, vertices, triangles, *, name: str, source: str = "") -> Path:
    """A .usda holding one UsdGeom.Mesh (the defaultPrim) of a tool, in metres, z up.

    A scene uses it by referencing it from a tool prim whose ``warpdem:tool:shape`` is ``"mesh"``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    safe = "".join(c if c.isalnum() or c == "_" else "_" for c in name) or "tool"
    mesh = UsdGeom.Mesh.Define(stage, f"/{safe if not safe[0].isdigit() else '_' + safe}")
    _mesh_attributes(mesh, vertices, triangles)
    stage.SetDefaultPrim(mesh.GetPrim())
    stage.GetRootLayer().documentation = f"tool mesh imported by warpdem from {source}" if source else "tool mesh"
    atomic_write_text(path, stage.GetRootLayer().ExportToString())
    return path
