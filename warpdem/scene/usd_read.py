"""Reading scenes from OpenUSD stages: :func:`load_scene` (stage -> validated :class:`~warpdem.scene.Scene`);
writing them is :mod:`.usd` (:func:`~warpdem.scene.usd.save_scene`). The format is described in docs/scene-format.md; every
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
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade

from . import schema
from ..contact.law import ContactLaw
from ..contact.materials import Material
from .tree import (BED_KINDS, TOOL_SHAPES, BedSpec, BinSpec, BondSpec, PairSpec, ProfileSpec, RunSpec, Scene,
                   SceneError, ToolSpec)
from .validate import problems, unvalidated, unvalidated_contact_law

__all__ = ["load_scene", "stage_to_scene", "mesh_from_prim"]


def _float32_value(v: float) -> float:
    """The shortest decimal that reads back as the same float32 (so 0.6f reads as 0.6, not 0.6000000238)."""
    return float(np.format_float_positional(np.float32(v), unique=True, trim="-"))


_NUMBER_TYPES = {Sdf.ValueTypeNames.Float, Sdf.ValueTypeNames.Double, Sdf.ValueTypeNames.Half, Sdf.ValueTypeNames.Int}
_NAME_TYPES = {Sdf.ValueTypeNames.Token, Sdf.ValueTypeNames.String}
_VECTOR_TYPES = {getattr(Sdf.ValueTypeNames, n) for n in ("Vector3d", "Vector3f", "Point3d", "Point3f", "Float3",
                                                         "Double3", "Normal3f", "Normal3d")}


_REAL_TYPES = {Sdf.ValueTypeNames.Float, Sdf.ValueTypeNames.Double, Sdf.ValueTypeNames.Half}


def _type_family(t: Sdf.ValueTypeName):
    if t in (Sdf.ValueTypeNames.Float, Sdf.ValueTypeNames.Double):
        return _REAL_TYPES  # an int is refused: `int warpdem:tool:depth = 1` is rarely meant as 1 m
    if t == Sdf.ValueTypeNames.Int:
        return {Sdf.ValueTypeNames.Int, Sdf.ValueTypeNames.Int64, Sdf.ValueTypeNames.UInt}
    if t in _NAME_TYPES:
        return _NAME_TYPES
    if t in _VECTOR_TYPES:
        return _VECTOR_TYPES
    if t == Sdf.ValueTypeNames.TokenArray:
        return {Sdf.ValueTypeNames.TokenArray, Sdf.ValueTypeNames.StringArray}
    return {t}


class _Units:
    """Conversion of stage values to SI in the z-up frame."""

    def __init__(self, stage: Usd.Stage):
        self.meters = UsdGeom.GetStageMetersPerUnit(stage)
        self.kilograms = UsdPhysics.GetStageKilogramsPerUnit(stage)
        self.y_up = UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y

    def factor(self, kind: str) -> float:
        m, kg, _ = schema.UNIT_KINDS[kind]
        return self.meters**m * self.kilograms**kg

    def axes(self, v: np.ndarray) -> np.ndarray:
        """Stage axes -> z-up axes (y-up: (x, y, z) -> (x, -z, y), a rotation of +90 deg about x)."""
        v = np.asarray(v, dtype=np.float64)
        if self.y_up:
            v = np.stack([v[..., 0], -v[..., 2], v[..., 1]], axis=-1)
        return v

    def to_si(self, value, kind: str):
        if schema.UNIT_KINDS[kind][2]:
            return tuple(float(c) for c in self.axes(value) * self.factor(kind))
        return value * self.factor(kind)


def _asset_file(attribute, value: Sdf.AssetPath) -> str | None:
    """The file an asset path names: a relative path is resolved against the folder of the layer that says it."""
    path = value.path
    if not path:
        return None
    layer = attribute.GetPropertyStack(Usd.TimeCode.Default())[0].layer
    if os.path.isabs(path) or layer.anonymous or not layer.realPath:
        return path
    return os.path.normpath(os.path.join(os.path.dirname(layer.realPath), path))


def _read_bed(reader: "_Reader", prim) -> BedSpec:
    """The Bed prim: the attributes its kind reads (BedSpec.fields_used) required, the others refused where authored
    (a file bed takes no radii, a poured one no file)."""
    a = prim.GetAttribute(schema.BED["kind"].name)
    kind = str(a.Get()) if a and a.HasAuthoredValue() else None
    used = BedSpec(kind=kind).fields_used()
    bed = BedSpec(**reader.fields(prim, schema.bed_attributes(used), "bed", BedSpec))
    for name, attr in schema.BED.items():
        other = prim.GetAttribute(attr.name)
        if kind in BED_KINDS and name not in used and other and other.HasAuthoredValue():
            reader.problem(prim, attr.name, f"is not read by a bed of kind '{kind}' (remove it, or choose the kind "
                                            f"that reads it)")
    return bed


class _Reader:
    """Reads typed values from prims, collecting every problem with its prim path and attribute."""

    def __init__(self, stage: Usd.Stage):
        self.stage = stage
        self.units = _Units(stage)
        self.messages: list[str] = []
        self.where: dict[str, tuple[str, str]] = {}  # scene path -> (prim path, attribute)
        self.calibrated_with: dict[str, tuple] = {}  # material name -> (prim, warpdem:material:calibratedWith)

    def problem(self, prim, attribute: str | None, message: str) -> None:
        where = str(prim.GetPath() if hasattr(prim, "GetPath") else prim)
        self.messages.append(f"{where}: {attribute}: {message}" if attribute else f"{where}: {message}")

    def prim(self, path: str, what: str, required: bool = True):
        prim = self.stage.GetPrimAtPath(path)
        if not prim or not prim.IsActive():
            if required:
                self.problem(path, None, f"missing prim ({what})")
            return None
        return prim

    def value(self, prim, attr: schema.Attr, scene_path: str, default=None):
        self.where[scene_path] = (str(prim.GetPath()), attr.name)
        a = prim.GetAttribute(attr.name)
        if not a or not a.HasAuthoredValue():
            if attr.required:
                self.problem(prim, attr.name, f"missing (expected {attr.type} [{attr.unit}])")
            return default
        if a.GetTypeName() not in _type_family(attr.type):
            hint = ""
            if a.GetTypeName() in _NUMBER_TYPES and attr.type in _REAL_TYPES:
                hint = f": declare it `{attr.type} {attr.name} = {a.Get()}` (in [{attr.unit}])"
            elif attr.type == Sdf.ValueTypeNames.Asset:
                hint = f": declare it `asset {attr.name} = @{a.Get()}@`"
            self.problem(prim, attr.name, f"has type {a.GetTypeName()}, expected {attr.type}{hint}")
            return default
        v = a.Get()
        if a.GetTypeName() in _NUMBER_TYPES and attr.type != Sdf.ValueTypeNames.Int:
            v = _float32_value(v) if a.GetTypeName() in (Sdf.ValueTypeNames.Float, Sdf.ValueTypeNames.Half) else float(v)
            return self.units.to_si(v, attr.unit)
        if a.GetTypeName() in _VECTOR_TYPES:
            return self.units.to_si(np.array([float(c) for c in v]), attr.unit)
        if attr.type == Sdf.ValueTypeNames.Asset:
            return _asset_file(a, v)
        if attr.type == Sdf.ValueTypeNames.TokenArray:
            return tuple(str(t) for t in v)
        if attr.type in _NAME_TYPES:
            return str(v)
        return v

    def unknown_attributes(self, prim, known, prefixes=()) -> None:
        """Report authored attributes of ``prim`` that warpdem does not read: every ``warpdem:`` name not in
        ``known`` (nor under one of ``prefixes``), and custom names close to a known one (misspelt)."""
        import difflib

        known = set(known)
        for a in prim.GetAttributes():
            name = a.GetName()
            if name in known or any(name.startswith(p) for p in prefixes) or not a.HasAuthoredValue():
                continue
            near = difflib.get_close_matches(name, sorted(known), n=1, cutoff=0.8)
            if name.startswith("warpdem:") or (near and a.IsCustom()):
                hint = f"did you mean {near[0]}? " if near else ""
                self.problem(prim, name, f"unknown attribute, not read by warpdem ({hint}"
                                         f"{prim.GetName()} takes: {', '.join(sorted(known))})")

    def unknown_children(self, prim, known) -> None:
        """Report child prims whose names are close to, but not, one warpdem reads (e.g. 'Bond' for 'Bonds')."""
        import difflib

        for child in prim.GetChildren():
            name = child.GetName()
            near = difflib.get_close_matches(name, list(known), n=1, cutoff=0.7)
            if name not in known and near:
                self.problem(child, None, f"unknown prim, not read by warpdem (did you mean {near[0]}?)")

    def fields(self, prim, table: dict, scene_path: str, defaults) -> dict:
        out = {}
        for name, attr in table.items():
            out[name] = self.value(prim, attr, f"{scene_path}.{name}", getattr(defaults, name, None))
        return out

    def bound_material(self, prim, scene_path: str, materials: dict):
        rel = UsdShade.MaterialBindingAPI(prim).GetDirectBindingRel(schema.BINDING_PURPOSE)
        targets = rel.GetTargets() if rel else []
        attribute = f"material:binding:{schema.BINDING_PURPOSE}"
        self.where[scene_path] = (str(prim.GetPath()), attribute)
        if not targets:
            self.problem(prim, attribute, "missing: bind a physics material (UsdShade.MaterialBindingAPI, purpose "
                                          "'physics')")
            return None
        target = str(targets[0])
        if target not in materials:
            self.problem(prim, attribute, f"targets {target}, which is not a material under "
                                          f"{self.root}/{schema.PRIMS['materials']}")
            return None
        material, material_prim = materials[target]
        for name, attr in schema.material_attributes().items():
            self.where[f"{scene_path}.{name}"] = (material_prim, attr.name)
        return material


def _check_calibrated_parts(reader: _Reader, scene: Scene, contact_prim) -> None:
    """A material calibrated with contact-law parts (``warpdem:material:calibratedWith``) that this scene
    uses (soil, walls or a tool) needs the same parts here: without them its calibrated values (a cohesion
    energy density, a rolling friction) would not act, and the run would look plausible and be wrong."""
    used = {m.name for m in (scene.soil, scene.wall, *(t.material for t in scene.tools)) if m is not None}
    where = str(contact_prim.GetPath() if hasattr(contact_prim, "GetPath") else contact_prim)
    for name, (prim, text) in reader.calibrated_with.items():
        if name not in used:
            continue
        for item in filter(None, (t.strip() for t in text.split(";"))):
            kind, _, wanted = item.partition("=")
            if kind not in schema.CALIBRATED_PART_KINDS or not wanted:
                reader.problem(prim, schema.MATERIAL_CALIBRATED_WITH.name,
                               f"{item!r} is not KIND=PART with KIND one of {', '.join(schema.CALIBRATED_PART_KINDS)}")
                continue
            have = str(getattr(scene.contact, kind, "") or "none")
            need = [n for n in wanted.split(",") if n and n != "none"]
            ok = all(n in have.split(",") for n in need) if kind == "cohesion" else have == wanted
            if not ok:
                attr = schema.contact_attributes()[kind].name
                reader.problem(prim, schema.MATERIAL_CALIBRATED_WITH.name,
                               f"this material was calibrated with contact.{kind} = {wanted!r}, but the scene's is "
                               f"{have!r}: its values assume that part and would not mean the same here; set {attr} "
                               f"on {where} to {wanted!r}" + (" (or add it to the list)" if kind == "cohesion" else ""))


def _read_materials(reader: _Reader, root: str) -> dict:
    materials = {}
    scope = reader.prim(f"{root}/{schema.PRIMS['materials']}", "the physics materials")
    if scope is None:
        return materials
    defaults = {f.name: f.default for f in dataclasses.fields(Material)}
    for prim in scope.GetChildren():
        if not prim.HasAPI(UsdPhysics.MaterialAPI):
            continue
        values = {name: reader.value(prim, attr, f"materials.{prim.GetName()}.{name}", defaults.get(name))
                  for name, attr in schema.MATERIAL.items()}
        extra = {p.name: reader.value(prim, schema.material_attributes()[p.name],
                                      f"materials.{prim.GetName()}.{p.name}", None)
                 for p in schema.extra_pair_properties()}
        values["properties"] = tuple(sorted((k, v) for k, v in extra.items() if v is not None))
        reader.unknown_attributes(prim, [a.name for a in schema.material_attributes().values()]
                                  + [schema.MATERIAL_DYNAMIC_FRICTION, schema.MATERIAL_CALIBRATED_WITH.name])
        calibrated = reader.value(prim, schema.MATERIAL_CALIBRATED_WITH, f"materials.{prim.GetName()}.calibrated_with")
        if calibrated:
            reader.calibrated_with[prim.GetName()] = (prim, str(calibrated))
        materials[str(prim.GetPath())] = (unvalidated(Material, name=prim.GetName(), **values), str(prim.GetPath()))
    if not materials:
        reader.problem(scope, None, "has no material (a UsdShade.Material with PhysicsMaterialAPI applied)")
    return materials


def mesh_from_prim(prim, units: "_Units") -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) [m, z up, world frame] and triangles (T, 3) int32 of a UsdGeom.Mesh (polygons fanned)."""
    mesh = UsdGeom.Mesh(prim)
    points = np.array(mesh.GetPointsAttr().Get() or [], dtype=np.float64).reshape(-1, 3)
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get() or [], dtype=np.int64)
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int64)
    world = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default()), dtype=np.float64)
    points = points @ world[:3, :3] + world[3, :3]  # USD row vectors
    triangles = []
    start = 0
    for c in counts:
        face = indices[start:start + c]
        triangles += [(face[0], face[k], face[k + 1]) for k in range(1, c - 1)]
        start += c
    vertices = units.axes(points) * units.meters
    return vertices, np.array(triangles, dtype=np.int32).reshape(-1, 3)


def _read_tool(reader: _Reader, prim, materials: dict) -> ToolSpec:
    path = f"tools.{prim.GetName()}"
    values = reader.fields(prim, schema.TOOL, path, ToolSpec)
    reader.unknown_attributes(prim, [a.name for a in schema.TOOL.values()], prefixes=(schema.TOOL_GEOMETRY_PREFIX,))
    geometry = {}
    for attr in prim.GetAttributes():
        name = attr.GetName()
        if name.startswith(schema.TOOL_GEOMETRY_PREFIX):
            key = name[len(schema.TOOL_GEOMETRY_PREFIX):]
            unit = schema.geometry_unit(key)
            spec = schema.Attr(name, Sdf.ValueTypeNames.Int if unit == "-" and attr.GetTypeName() in (
                Sdf.ValueTypeNames.Int, Sdf.ValueTypeNames.Int64) else Sdf.ValueTypeNames.Double, unit)  # counts: int too
            value = reader.value(prim, spec, f"{path}.geometry.{key}")
            geometry[key] = float(value) if value is not None else None
    reader.where[f"{path}.geometry"] = (str(prim.GetPath()), schema.TOOL_GEOMETRY_PREFIX + "*")
    shape = values.get("shape")
    if shape in TOOL_SHAPES and shape != "mesh":  # where a missing shape parameter would be written
        import inspect

        from ..interactions import tool_shapes

        for key in inspect.signature(getattr(tool_shapes, shape)).parameters:
            reader.where.setdefault(f"{path}.geometry.{key}", (str(prim.GetPath()), schema.TOOL_GEOMETRY_PREFIX + key))
    tool = ToolSpec(name=prim.GetName(), geometry=geometry, **values)
    tool.material = reader.bound_material(prim, f"{path}.material", materials)
    if tool.shape == "mesh":
        if not prim.IsA(UsdGeom.Mesh):
            reader.problem(prim, schema.TOOL["shape"].name, "is 'mesh' but the prim is not a UsdGeom.Mesh")
        else:
            vertices, triangles = mesh_from_prim(prim, reader.units)
            tool = dataclasses.replace(tool, mesh_vertices=vertices, mesh_triangles=triangles)
            reader.where[f"{path}.mesh_triangles"] = (str(prim.GetPath()), "faceVertexIndices")
            reader.where[f"{path}.mesh_vertices"] = (str(prim.GetPath()), "points")
    return tool


def stage_to_scene(stage: Usd.Stage, source: str = "stage") -> Scene:
    """The validated Scene of a stage; raises SceneError listing every problem (prim path and attribute)."""
    reader = _Reader(stage)
    root_prim = stage.GetDefaultPrim()
    if not root_prim:
        raise SceneError([f"{source}: the stage has no defaultPrim (warpdem scenes put everything under "
                          f"{schema.SCENE_PRIM} and name it the defaultPrim)"], source)
    root = str(root_prim.GetPath())
    reader.root = root
    scene = Scene()
    scene.name = reader.value(root_prim, schema.SCENE_NAME, "name", root_prim.GetName())
    scene.description = stage.GetRootLayer().documentation
    materials = _read_materials(reader, root)

    part = {key: reader.prim(f"{root}/{rel}", key, required=key in ("bin", "bed", "contact", "run"))
            for key, rel in schema.PRIMS.items() if key not in ("materials", "pairs")}
    reader.unknown_children(root_prim, {rel.split("/")[0] for rel in schema.PRIMS.values()})
    reader.unknown_attributes(root_prim, [schema.SCENE_NAME.name])
    for key, table in (("bin", schema.BIN), ("bed", schema.BED), ("run", schema.RUN), ("contact", schema.contact_attributes()),
                       ("bonds", schema.BONDS), ("profile", schema.PROFILE)):
        if part[key] is not None:
            reader.unknown_attributes(part[key], [a.name for a in table.values()])
    for key, table, cls in (("bin", schema.BIN, BinSpec), ("run", schema.RUN, RunSpec)):
        if part[key] is not None:
            setattr(scene, key, cls(**reader.fields(part[key], table, key, cls)))
    if part["bed"] is not None:
        scene.bed = _read_bed(reader, part["bed"])
    if part["contact"] is not None:
        scene.contact = unvalidated_contact_law(
            reader.fields(part["contact"], schema.contact_attributes(), "contact", ContactLaw()))
    if part["bonds"] is not None:
        scene.bonds = BondSpec(**reader.fields(part["bonds"], schema.BONDS, "bonds", BondSpec(0, 0, 0, 0)))
    if part["profile"] is not None:
        scene.profile = ProfileSpec(**reader.fields(part["profile"], schema.PROFILE, "profile", ProfileSpec()))
    if part["bed"] is not None:
        scene.soil = reader.bound_material(part["bed"], "soil", materials)
    if part["bin"] is not None:
        scene.wall = reader.bound_material(part["bin"], "wall", materials)
        if scene.wall is scene.soil:  # walls of the soil's own material: Scene.wall None
            scene.wall = None
    if part["tools"] is not None:
        scene.tools = [_read_tool(reader, prim, materials) for prim in part["tools"].GetChildren()]
    _check_calibrated_parts(reader, scene, part["contact"] or f"{root}/{schema.PRIMS['contact']}")
    pairs = stage.GetPrimAtPath(f"{root}/{schema.PRIMS['pairs']}")
    for prim in (pairs.GetChildren() if pairs else []):
        targets = prim.GetRelationship(schema.PAIR_MATERIALS).GetTargets() if prim.GetRelationship(
            schema.PAIR_MATERIALS) else []
        if len(targets) != 2 or any(str(t) not in materials for t in targets):
            reader.problem(prim, schema.PAIR_MATERIALS, f"must target two material prims (has {[str(t) for t in targets]})")
            continue
        a, b = (materials[str(t)][0].name for t in targets)
        values = reader.fields(prim, schema.PAIR, f"pairs.{a}_{b}", PairSpec("", "", 0, 0))
        extra = {p.name: reader.value(prim, schema.pair_attributes()[p.name], f"pairs.{a}_{b}.{p.name}", None)
                 for p in schema.extra_pair_properties()}
        reader.unknown_attributes(prim, [a.name for a in schema.pair_attributes().values()])
        scene.pairs.append(PairSpec(a, b, **values, properties={k: v for k, v in extra.items() if v is not None}))
    scene.run.gravity = _gravity(stage, reader)
    if not reader.messages:
        for p in problems(scene):
            prim_path, attribute = _where(reader.where, p.path)
            if p.path.startswith("pairs.") and prim_path == "(scene)":  # a pair prim that is not there
                prim_path, attribute = f"{root}/{schema.PRIMS['pairs']}/{p.path.split('.')[1]}", "missing prim"
            reader.messages.append(f"{prim_path}: {attribute}: {p.message}")
    if reader.messages:
        raise SceneError(reader.messages, source)
    return _validated(scene)


def _where(where: dict, path: str) -> tuple[str, str]:
    """The prim and attribute a scene path was read from (the nearest recorded parent path)."""
    while path not in where and "." in path:
        path = path.rsplit(".", 1)[0]
    return where.get(path, ("(scene)", path))


def _validated(scene: Scene) -> Scene:
    """Rebuild the parts made without checks (so that aliases are normalised, as in Python-built scenes)."""
    rebuild = {}
    for m in scene.materials():
        rebuild[m.name] = Material(**{f.name: getattr(m, f.name) for f in dataclasses.fields(Material)})
    scene.soil = rebuild[scene.soil.name]
    scene.wall = rebuild[scene.wall.name] if scene.wall is not None else None
    for tool in scene.tools:
        tool.material = rebuild[tool.material.name]
    scene.contact = ContactLaw(**{f.name: getattr(scene.contact, f.name) for f in dataclasses.fields(ContactLaw)})
    return scene


def _gravity(stage: Usd.Stage, reader: _Reader) -> tuple:
    """Gravity [m/s^2] from the first UsdPhysics.Scene (9.81 m/s^2 down the up axis where it says 'default')."""
    physics = next((p for p in stage.Traverse() if p.IsA(UsdPhysics.Scene)), None)
    magnitude, direction = float("-inf"), Gf.Vec3f(0, 0, 0)
    if physics is not None:
        s = UsdPhysics.Scene(physics)
        magnitude = s.GetGravityMagnitudeAttr().Get()
        direction = s.GetGravityDirectionAttr().Get()
    d = np.array([float(c) for c in direction])
    if not np.isfinite(magnitude):
        g = 9.81
    else:
        g = _float32_value(magnitude) * reader.units.meters
    if np.linalg.norm(d) == 0:
        return (0.0, 0.0, -g)
    d = reader.units.axes(d / np.linalg.norm(d))
    return tuple(float(g * _float32_value(c)) + 0.0 for c in d)


def load_scene(path) -> Scene:
    """Load and validate a scene file (.usda, .usdc, .usd); raises SceneError listing every problem."""
    path = Path(path)
    if not path.exists():
        raise SceneError([f"{path}: no such file"], str(path))
    try:
        stage = Usd.Stage.Open(str(path))
    except Exception as exc:  # pxr raises Tf.ErrorException with the parser's message
        raise SceneError([f"{path}: not a readable USD stage: {str(exc).strip()}"], str(path)) from None
    return stage_to_scene(stage, str(path))


# ---------------------------------------------------------------------------------------------
# writing
