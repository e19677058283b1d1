"""Validation of a scene: every invalid value listed at once, each with its dotted path, before any
expensive work starts (the placement and travel of the tools against the bin in :mod:`.placement`)."""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np

from ..contact import registry
from ..contact.law import ContactLaw
from .placement import placement_problems, shape_parameter_problems
from .tree import (BED_FILE_FORMATS, BED_KINDS, DEPTH_REFERENCES, MEASUREMENTS, SIZE_DISTRIBUTIONS, TOOL_SHAPES,
                   Problem, Scene, SceneError)

__all__ = ["problems", "unvalidated", "unvalidated_contact_law", "validate"]

_POSITIVE = (lambda v: v > 0, "must be > 0")
_NON_NEGATIVE = (lambda v: v >= 0, "must be >= 0")




def unvalidated(cls, **values):
    """An instance of the frozen dataclass ``cls`` that skips its own checks, so that :func:`problems`
    can list every problem of it at once (rebuild it with ``cls(**fields)`` once it is valid)."""
    instance = object.__new__(cls)
    defaults = {f.name: f.default for f in dataclasses.fields(cls) if f.default is not dataclasses.MISSING}
    for name in (f.name for f in dataclasses.fields(cls)):
        object.__setattr__(instance, name, values.get(name, defaults.get(name)))
    return instance


def _number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and math.isfinite(v)


def _integer(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def _check(out, path, value, rule, text):
    if not _number(value):
        out.append(Problem(path, f"{value!r} is not a finite number"))
    elif not rule(value):
        out.append(Problem(path, f"{value!r} {text}"))


def _one_of(out, path, value, choices, what) -> None:
    """A problem at ``path`` unless ``value`` is one of ``choices`` (``what``: e.g. "bed kind")."""
    if value not in choices:
        out.append(Problem(path, f"unknown {what} '{value}' (choose one of: {', '.join(choices)})"))


def _material_problems(material, path) -> list[Problem]:
    if material is None:
        return [Problem(path, "no material is given")]
    return [Problem(f"{path}.{msg.split(' = ')[0]}", msg) for msg in material.problems()]


def problems(scene: Scene) -> list[Problem]:
    """Every invalid value of the scene, each with its dotted path (empty when the scene is valid)."""
    out: list[Problem] = []
    for section in (_material_bin_problems, _bed_problems, _tool_problems, _pair_problems, _law_problems, _bond_problems,
                    _profile_problems, _run_problems, _implausible):
        out += section(scene)
    if not out:  # placement and travel need every value above to be valid
        out += placement_problems(scene)
    return out


def _material_bin_problems(scene: Scene) -> list[Problem]:
    """The soil and wall materials and the bin."""
    out: list[Problem] = []
    out += _material_problems(scene.soil, "soil")
    if scene.wall is not None:
        out += _material_problems(scene.wall, "wall")
    b = scene.bin
    for name in ("length", "width", "height"):
        _check(out, f"bin.{name}", getattr(b, name), *_POSITIVE)
    if not isinstance(b.open_start, (bool, np.bool_)):
        out.append(Problem("bin.open_start", f"{b.open_start!r} must be true or false"))
    return out


def _bed_problems(scene: Scene) -> list[Problem]:
    """The bed: its kind, settling, and the values of its kind (generated: radii, fill, porosity; file: the
    file and its spheres against the bin, :func:`warpdem.scene.file_bed.file_bed_problems`)."""
    out: list[Problem] = []
    bed = scene.bed
    _one_of(out, "bed.kind", bed.kind, BED_KINDS, "bed kind")
    out += _file_bed_problems(scene) if bed.kind == "file" else _generated_bed_problems(scene)
    _check(out, "bed.settle_time", bed.settle_time, *_NON_NEGATIVE)
    if bed.settle_friction is not None:
        _check(out, "bed.settle_friction", bed.settle_friction, *_NON_NEGATIVE)
    if bed.porosity_tolerance is not None:
        _check(out, "bed.porosity_tolerance", bed.porosity_tolerance, lambda v: 0 < v < 0.1, "must lie in (0, 0.1)")
        if bed.kind != "poured":
            has = "the porosity of its file" if bed.kind == "file" else "its target porosity by construction"
            out.append(Problem("bed.porosity_tolerance", f"a porosity control needs kind 'poured' (a '{bed.kind}' "
                                                         f"bed has {has})"))
    return out


def _file_bed_problems(scene: Scene) -> list[Problem]:
    """A bed of kind 'file': the file, its format and length unit, and (the bin being valid) its spheres."""
    from ..interactions.mesh_io import UNITS
    from .file_bed import SphereFileError, bed_spheres, file_bed_problems

    out: list[Problem] = []
    bed, b = scene.bed, scene.bin
    _one_of(out, "bed.file_format", bed.file_format, BED_FILE_FORMATS, "bed file format")
    _one_of(out, "bed.file_length_unit", bed.file_length_unit, tuple(UNITS), "length unit")
    if not isinstance(bed.file, (str, os.PathLike)) or not os.fspath(bed.file):
        out.append(Problem("bed.file", "a bed of kind 'file' needs the file of its spheres (x y z r text, or a "
                                       "LIGGGHTS data or dump file)"))
    if out:
        return out
    if not all(_number(v) and v > 0 for v in (b.length, b.width, b.height)):
        try:  # the bin is reported already: only whether the file can be read
            bed_spheres(bed)
        except SphereFileError as exc:
            out.append(Problem("bed.file", str(exc)))
        return out
    return [Problem("bed.file", message) for message in file_bed_problems(scene)]


def _generated_bed_problems(scene: Scene) -> list[Problem]:
    """A bed of kind 'poured' or 'lattice': size distribution, fill height, radii, target porosity, seed."""
    out: list[Problem] = []
    bed, b = scene.bed, scene.bin
    _one_of(out, "bed.size_distribution", bed.size_distribution, SIZE_DISTRIBUTIONS, "size distribution")
    _check(out, "bed.fill_height", bed.fill_height, *_POSITIVE)
    _check(out, "bed.radius_min", bed.radius_min, *_POSITIVE)
    _check(out, "bed.radius_max", bed.radius_max, lambda v: v >= bed.radius_min if _number(bed.radius_min) else True,
           f"must be >= radius_min ({bed.radius_min})")
    _check(out, "bed.target_porosity", bed.target_porosity, lambda v: 0 < v < 1, "must lie in (0, 1)")
    if not _integer(bed.seed):
        out.append(Problem("bed.seed", f"{bed.seed!r} is not an integer"))
    if (bed.kind == "lattice" and not any(p.path.startswith("bed.") for p in out)
            and bed.lattice_spacing() <= 2.0 * bed.radius_max):
        densest = 1.0 - bed.mean_sphere_volume() / (2.0 * bed.radius_max) ** 3
        out.append(Problem("bed.target_porosity", f"{bed.target_porosity} is below what a simple-cubic lattice of "
                                                  f"these radii reaches ({densest:.3f}): use kind 'poured'"))
    if _number(bed.fill_height) and _number(b.height) and bed.fill_height > b.height:
        out.append(Problem("bed.fill_height", f"{bed.fill_height} m is above the bin's walls ({b.height} m)"))
    return out


def _tool_problems(scene: Scene) -> list[Problem]:
    """Every tool: name, shape, mesh or shape parameters, material, placement values, motion."""
    out: list[Problem] = []
    names = [t.name for t in scene.tools]
    for i, tool in enumerate(scene.tools):
        p = f"tools.{tool.name}"
        if names.count(tool.name) > 1 and names.index(tool.name) != i:
            out.append(Problem(f"{p}.name", f"two tools are named '{tool.name}'"))
        if tool.shape not in TOOL_SHAPES:
            out.append(Problem(f"{p}.shape", f"unknown tool shape '{tool.shape}' (choose one of: {', '.join(TOOL_SHAPES)})"))
        elif tool.shape == "mesh":
            v, t = tool.mesh_vertices, tool.mesh_triangles
            if v is None or t is None or len(t) == 0:
                out.append(Problem(f"{p}.mesh_triangles", "a tool of shape 'mesh' needs vertices and triangles"))
            elif t.min() < 0 or t.max() >= len(v):
                out.append(Problem(f"{p}.mesh_triangles", f"vertex index {int(t.max())} is out of range ({len(v)} vertices)"))
        else:
            out += shape_parameter_problems(tool, p)
        for key, value in tool.geometry.items():
            _check(out, f"{p}.geometry.{key}", value, lambda v: True, "")
        out += _material_problems(tool.material, f"{p}.material")
        _check(out, f"{p}.depth", tool.depth, *_NON_NEGATIVE)
        _one_of(out, f"{p}.depth_from", tool.depth_from, DEPTH_REFERENCES, "depth reference")
        _check(out, f"{p}.start_x", tool.start_x, lambda v: True, "")
        _check(out, f"{p}.lateral_offset", tool.lateral_offset, lambda v: True, "")
        _check(out, f"{p}.speed", tool.speed, *_NON_NEGATIVE)
        _check(out, f"{p}.record_every", tool.record_every, lambda v: v >= 1 and int(v) == v, "must be an integer >= 1")
        d = np.asarray(tool.direction, dtype=float)
        if d.shape != (3,) or not np.isfinite(d).all() or abs(np.linalg.norm(d) - 1.0) > 1e-6:
            out.append(Problem(f"{p}.direction", f"{tuple(tool.direction)} must be a unit 3-vector"))
        for name in ("angular_velocity", "pivot"):
            v = np.asarray(getattr(tool, name), dtype=float)
            if v.shape != (3,) or not np.isfinite(v).all():
                out.append(Problem(f"{p}.{name}", f"{tuple(getattr(tool, name))} must be a finite 3-vector"))
    return out


def _pair_problems(scene: Scene) -> list[Problem]:
    """The material pairs, and unlike materials that touch with no pair entry (never averaged)."""
    out: list[Problem] = []
    known = {m.name for m in scene.materials()}
    for pair in scene.pairs:
        p = f"pairs.{pair.name}"
        for side in ("a", "b"):
            if getattr(pair, side) not in known:
                out.append(Problem(f"{p}.{side}", f"unknown material '{getattr(pair, side)}' "
                                                  f"(known: {', '.join(sorted(known))})"))
        _check(out, f"{p}.friction", pair.friction, *_NON_NEGATIVE)
        _check(out, f"{p}.rolling_friction", pair.rolling_friction, *_NON_NEGATIVE)
        _check(out, f"{p}.restitution", pair.restitution, lambda v: 0 < v <= 1, "must lie in (0, 1]")
    named = {frozenset((pair.a, pair.b)) for pair in scene.pairs}
    touching = [(scene.soil, scene.wall_material)] + [(scene.soil, t.material) for t in scene.tools if t.material]
    for a, b in touching:
        own = lambda m: (m.friction, m.rolling_friction, m.restitution)  # noqa: E731
        if a.name != b.name and own(a) != own(b) and frozenset((a.name, b.name)) not in named:
            out.append(Problem(f"pairs.{a.name}_{b.name}", f"materials '{a.name}' and '{b.name}' differ in friction, "
                                                          "rolling friction or restitution and have no pair entry "
                                                          "(they are never averaged): add one"))
    return out


def _law_problems(scene: Scene) -> list[Problem]:
    """The contact law's parts and settings, and the material values the chosen parts need."""
    out: list[Problem] = []
    c = scene.contact
    out += _contact_problems(c)
    if c.normal == "linear":
        for m in scene.materials():
            if m.normal_stiffness is None or m.shear_stiffness is None:
                where = "soil" if m is scene.soil else ("wall" if m is scene.wall else f"material '{m.name}'")
                out.append(Problem(f"{where}.normal_stiffness",
                                   f"the linear contact law needs normal_stiffness and shear_stiffness [N/m] on '{m.name}'"))
    return out


def _bond_problems(scene: Scene) -> list[Problem]:
    """The bonds, where the scene has them."""
    out: list[Problem] = []
    if scene.bonds is None:
        return out
    if True:
        bonds = scene.bonds
        for name in ("normal_stiffness", "shear_stiffness", "normal_strength", "shear_strength", "radius_multiplier"):
            _check(out, f"bonds.{name}", getattr(bonds, name), *_POSITIVE)
        for name in ("bonding_gap", "normal_strength_spread", "shear_strength_spread", "create_time"):
            _check(out, f"bonds.{name}", getattr(bonds, name), *_NON_NEGATIVE)
        if not _integer(bonds.seed):
            out.append(Problem("bonds.seed", f"{bonds.seed!r} is not an integer"))
        if _number(bonds.create_time) and _number(scene.run.duration) and bonds.create_time >= scene.run.duration:
            out.append(Problem("bonds.create_time", f"{bonds.create_time} s is not before the end of the tool run "
                                                    f"(run.duration = {scene.run.duration} s): no bond would be made"))
    return out


MAX_PROFILE_LAYERS = 256  # layers of a soil profile (materials of the pair table: it grows as their square)


def _profile_problems(scene: Scene) -> list[Problem]:
    """The soil profile (warpdem.scene.profile): its values, and that the contact law has the part it changes."""
    from ..contact.parts.cohesion_sjkr import SJKR_AREA_OF

    out: list[Problem] = []
    p = scene.profile
    _check(out, "profile.cohesion_gradient", p.cohesion_gradient, *_NON_NEGATIVE)
    for name in ("depth_max", "layer_thickness"):
        if getattr(p, name) is not None:
            _check(out, f"profile.{name}", getattr(p, name), *_POSITIVE)
    if p.settle_time is not None:
        _check(out, "profile.settle_time", p.settle_time, *_NON_NEGATIVE)
    if out or not p.active:
        return out
    if not any(n in SJKR_AREA_OF for n in str(scene.contact.cohesion).split(",")):
        out.append(Problem("profile.cohesion_gradient", f"{p.cohesion_gradient:g} J/m^3 per m needs an SJKR cohesion "
                           f"part (contact.cohesion is '{scene.contact.cohesion}'): without one the gradient would "
                           "change nothing; add contact.cohesion = sjkr_reduce_off (or sjkr) or set the gradient to 0"))
    if scene.bonds is not None:
        out.append(Problem("profile.cohesion_gradient", "a soil profile and bonds cannot be combined yet (the bonds "
                           "join the soil's own material, the profile's layers are others): remove one of them"))
    if _number(scene.bin.height) and scene.bin.height > 0:
        from .profile import layer_count

        if layer_count(scene) > MAX_PROFILE_LAYERS:
            out.append(Problem("profile.layer_thickness", f"{layer_count(scene)} layers over the bin's height "
                               f"{scene.bin.height} m (at most {MAX_PROFILE_LAYERS}): use thicker layers"))
    return out


def _run_problems(scene: Scene) -> list[Problem]:
    """Time step, duration, output interval (a whole number of steps, not past the duration), gravity, measurements."""
    out: list[Problem] = []
    r = scene.run
    for name in ("dt", "duration", "output_interval"):
        _check(out, f"run.{name}", getattr(r, name), *_POSITIVE)
    if _number(r.dt) and _number(r.output_interval) and r.dt > 0 and r.output_interval > 0:
        steps = r.output_interval / r.dt
        if r.output_interval < r.dt:
            out.append(Problem("run.output_interval", f"{r.output_interval} s is shorter than the time step {r.dt} s"))
        elif abs(steps - round(steps)) > 1e-6 * steps:
            k = math.floor(steps)
            out.append(Problem("run.output_interval", f"{r.output_interval} s is not a whole number of time steps "
                                                      f"(dt = {r.dt} s: {steps:.4g} steps), so every frame would "
                                                      f"be {round(steps) * r.dt:.6g} s: use {k * r.dt:.6g} s ({k} "
                                                      f"steps) or {(k + 1) * r.dt:.6g} s ({k + 1} steps), or a dt "
                                                      "that divides it"))
        elif _number(r.duration) and r.duration > 0 and r.output_interval > r.duration * (1 + 1e-9):
            out.append(Problem("run.output_interval", f"{r.output_interval} s is longer than the tool run "
                                                      f"(run.duration = {r.duration} s), which would be stretched "
                                                      "to one whole interval: use at most the duration"))
    _check(out, "run.frames_per_chunk", r.frames_per_chunk, lambda v: v >= 1 and int(v) == v, "must be an integer >= 1")
    if r.skin is not None:
        _check(out, "run.skin", r.skin, lambda v: v > 0, "must be > 0 [m] (or left out: the default)")
    g = np.asarray(r.gravity, dtype=float)
    if g.shape != (3,) or not np.isfinite(g).all():
        out.append(Problem("run.gravity", f"{tuple(r.gravity)} must be a finite 3-vector [m/s^2]"))
    for m in r.measurements:
        if m not in MEASUREMENTS:
            out.append(Problem("run.measurements", f"unknown measurement '{m}' (choose from: {', '.join(MEASUREMENTS)})"))
    return out


# plausible ranges of SI values for a soil bin: values outside them are almost always a unit mistake
PLAUSIBLE = {
    "density": (100.0, 25000.0, "kg/m^3"),  # of soil grains and tool materials
    "bin": (0.01, 100.0, "m"),
    "radius": (1e-5, 0.5, "m"),
}
_UNITS_HINT = "check the units (a stage's metersPerUnit and kilogramsPerUnit scale every length and mass)"


def _implausible(scene: Scene) -> list[Problem]:
    """Values that are valid numbers but implausible for soil in a bin (a wrong unit, most often)."""
    out = []

    def check(path, value, kind, what):
        low, high, unit = PLAUSIBLE[kind]
        if _number(value) and value > 0 and not low <= value <= high:
            out.append(Problem(path, f"{value:.4g} {unit} is not a plausible {what} ({low:g} .. {high:g} {unit}): "
                                     f"{_UNITS_HINT}"))

    for material, path in [(scene.soil, "soil"), (scene.wall, "wall")] + [
            (t.material, f"tools.{t.name}.material") for t in scene.tools]:
        if material is not None:
            check(f"{path}.density", material.density, "density", f"density of '{material.name}'")
    for name in ("length", "width", "height"):
        check(f"bin.{name}", getattr(scene.bin, name), "bin", f"bin {name}")
    for name in ("radius_min", "radius_max") if scene.bed.kind != "file" else ():  # a file's: file_bed_problems
        check(f"bed.{name}", getattr(scene.bed, name), "radius", "particle radius")
    return out


def _contact_problems(c) -> list[Problem]:
    """Every invalid part name, damping or setting of a contact law (made with :func:`unvalidated_contact_law`)."""
    out = []
    for k in registry.KINDS:
        value = getattr(c, k.name, None)
        try:
            ContactLaw(**{k.name: value}) if k.name != "normal" else ContactLaw(normal=value)
        except ValueError as exc:
            out.append(Problem(f"contact.{k.name}", str(exc)))
    _check(out, "contact.local_damping", c.local_damping, lambda v: 0 <= v < 1, "must lie in [0, 1)")
    for name, value in c.settings:
        owner = registry.setting_owner(name)
        problem = next(s.problem(value) for s in owner.settings if s.name == name) if owner else "unknown setting"
        if problem:
            out.append(Problem(f"contact.{name}", problem))
    return out


def unvalidated_contact_law(values: dict) -> ContactLaw:
    """A ContactLaw of these field and setting values that skips its checks (see :func:`unvalidated`)."""
    law = object.__new__(ContactLaw)
    for k in registry.KINDS:
        value = values.get(k.name)
        object.__setattr__(law, k.name, registry.NONE if value is None and k.name == "cohesion" else value)
    object.__setattr__(law, "local_damping", values.get("local_damping", 0.0))
    given = {n: v for n, v in values.items() if registry.setting_owner(n) is not None and v is not None}
    object.__setattr__(law, "settings", tuple(sorted(given.items())))
    return law


def validate(scene: Scene) -> None:
    """Raise :class:`SceneError` listing every problem of a scene built in Python (paths named)."""
    found = problems(scene)
    if found:
        raise SceneError([f"{p.path}: {p.message}" for p in found])
