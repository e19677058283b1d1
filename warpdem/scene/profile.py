"""The soil profile of a scene (:class:`warpdem.scene.tree.ProfileSpec`): the soil's properties changing with
depth below the settled bed's surface, as layers of the soil that differ in their values.

The bed settles as one uniform soil (that bed is shared with the scene without a profile); then particle i, whose
centre lies at depth z_i = surface - z_centre [m] below the surface the scene's first tool counts its depth from (its
``depth_from``, :func:`layer_surface`: a tool at depth d cuts the layer at depth d), joins layer

    l_i = clip(floor(z_i / h), 0, L - 1),   L = ceil(bin.height / h)

(h the layer thickness [m]; particles above the surface join the top layer), and the bed settles again in its
layers for ``profile.settle_time`` (switched on at rest, the attraction pulls the contacts to their new equilibrium
and past it: the tool run starts from a bed at rest in its profile). The layers are kept with the bed
(``Bed.layers``) and travel with their particles: soil a tool lifts keeps its strength. Runs that share the
uniform soil's bed (a sweep's ``share_bed``, the calibration loop's candidates) take their layers from its depths as
the tools start (:func:`run_layers`). Layer l is a copy of the
soil named ``<soil>@<l>`` whose soil-soil cohesion energy density is the profile's value at its mid-depth,

    k_l = k_soil + g min((l + 1/2) h, z_max)        [J/m^3]

(g = ``profile.cohesion_gradient`` [J/m^3 per m], z_max = ``profile.depth_max``, the bin's height where None), and
a contact between layers l and m takes (k_l + k_m) / 2, the linear profile's value at their mean depth; so a
contact's k follows the depth of its two particles to within g h / 2. Against walls and tools every layer is the
soil (their pairs' values, soil-tool adhesion among them, are unchanged). The layers' materials depend on the scene
alone (not on the bed), so batched worlds with other beds share them.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..contact.parts.cohesion_sjkr import COHESION_ENERGY_DENSITY
from .file_bed import bed_radius_range
from .tree import Scene

__all__ = ["layer_thickness", "layer_count", "layer_names", "layer_energy_density", "particle_layers", "run_layers",
           "layer_surface", "profile_settle_time", "add_profile_materials", "particle_materials", "describe"]

COHESION = COHESION_ENERGY_DENSITY.name  # the pair property the profile changes (SJKR's k)


def layer_thickness(scene: Scene) -> float:
    """The thickness h of one layer [m]: ``profile.layer_thickness``, else the bed's largest sphere diameter."""
    if scene.profile.layer_thickness is not None:
        return float(scene.profile.layer_thickness)
    return 2.0 * float(bed_radius_range(scene.bed)[1])


def layer_count(scene: Scene) -> int:
    """The number of layers L = ceil(bin.height / h) [-] (1 without a profile)."""
    if not scene.profile.active:
        return 1
    return max(1, math.ceil(round(scene.bin.height / layer_thickness(scene), 9)))


def layer_names(scene: Scene) -> list[str]:
    """The layers' material names, top first (``<soil>@0``, ``<soil>@1``, ...)."""
    return [f"{scene.soil.name}@{i}" for i in range(layer_count(scene))]


def profile_settle_time(scene: Scene) -> float:
    """How long the bed settles in its layers [s]: ``profile.settle_time``, else half the bed's settle time."""
    t = scene.profile.settle_time
    return float(t) if t is not None else 0.5 * float(scene.bed.settle_time)


def soil_energy_density(scene: Scene) -> float:
    """The soil's own soil-soil cohesion energy density k_soil [J/m^3] (0 where it sets none)."""
    return float(dict(scene.soil.properties).get(COHESION, 0.0))


def layer_energy_density(scene: Scene, layer: int) -> float:
    """k_l = k_soil + g min((l + 1/2) h, z_max) of layer ``layer`` [J/m^3] (the module docstring)."""
    p = scene.profile
    depth = (layer + 0.5) * layer_thickness(scene)
    if p.depth_max is not None:
        depth = min(depth, float(p.depth_max))
    return soil_energy_density(scene) + float(p.cohesion_gradient) * depth


def particle_layers(scene: Scene, positions, surface: float) -> np.ndarray:
    """The layer of each particle (N,) int32: clip(floor((surface - z) / h), 0, L - 1) for centres ``positions``
    (N, 3) [m] and the settled bed's ``surface`` height [m]."""
    depth = float(surface) - np.asarray(positions, dtype=np.float64).reshape(-1, 3)[:, 2]
    return np.clip(np.floor(depth / layer_thickness(scene)), 0, layer_count(scene) - 1).astype(np.int32)


def layer_surface(scene: Scene, positions, radii, top: float) -> float:
    """The surface [m] the profile's depths count from: the one the scene's first tool counts its depth from (its
    ``depth_from``, :func:`warpdem.scene.placement.tool_surfaces` of the bed of ``positions`` (N, 3) [m] and ``radii``
    (N,) [m], ``top`` the bed's 99th percentile of the tops [m]), so that a tool at depth d cuts the layer at depth d;
    without tools the column tops over the whole bed (the default rule, :func:`warpdem.measure.soil.soil_surface`).
    On the CI blade (``bed_top``) that is ``top`` itself; with the default ``bed`` the column tops lie about 0.6 of a
    radius below it there (tools/BENCHMARKS.md 2026-12-24)."""
    from .placement import tool_surfaces

    if scene.tools:
        return float(tool_surfaces(scene, positions, radii, top)[0])
    from ..measure.soil import soil_surface

    return float(soil_surface(positions, radii))


def run_layers(scene: Scene, bed, surface: float | None = None) -> np.ndarray | None:
    """The layer of each particle of ``bed`` (a :class:`warpdem.scene.build.Bed`) for the tool run: None for a
    uniform soil; the bed's own where it settled in this scene's layers; else each centre's depth's layer below
    ``surface`` [m] (default :func:`layer_surface` of ``bed``; the run passes the surface its first tool was placed on,
    found before the tools carved the bed) (:func:`particle_layers`): a bed that settled as the uniform soil, as a
    sweep's or the calibration loop's runs share the scene's own bed (``share_bed``), the profile then switched on as
    the tools start, as every other contact-law value of theirs is."""
    if not scene.profile.active:
        return None
    layers = getattr(bed, "layers", None)
    if layers is not None and len(layers) == len(bed.positions) and (len(layers) == 0 or
                                                                     int(layers.max()) < layer_count(scene)):
        return np.asarray(layers, dtype=np.int32)
    if surface is None:
        surface = layer_surface(scene, bed.positions, bed.radii, bed.surface)
    return particle_layers(scene, bed.positions, surface)


def describe(scene: Scene, layers) -> dict:
    """The profile for a run's report: its settings and, per layer, its depth range below the surface [m], its
    soil-soil cohesion energy density [J/m^3] and how many of the run's particles (``layers``, (N,)) it holds."""
    h = layer_thickness(scene)
    counts = np.bincount(np.asarray(layers, dtype=np.int64), minlength=layer_count(scene)) if layers is not None else None
    p = scene.profile
    return {"cohesion_gradient_J_m3_per_m": float(p.cohesion_gradient), "depth_max_m": p.depth_max,
            "layer_thickness_m": h, "settle_time_s": profile_settle_time(scene),
            "layers": [{"layer": k, "depth_m": [round(k * h, 9), round((k + 1) * h, 9)],
                        "cohesion_energy_density_J_m3": layer_energy_density(scene, k),
                        "particles": None if counts is None else int(counts[k])} for k in range(layer_count(scene))]}


def add_profile_materials(builder, scene: Scene) -> None:
    """Add the layers' materials to ``builder`` (a ModelBuilder holding the scene's materials and pairs): each a
    copy of the soil, every pair of two layers with their mean k, a layer and the soil itself (walls of the soil's
    material: no particle is of it once the layers hold them) with the soil's own k, and each of the soil's pairs
    with another material copied for every layer."""
    soil = scene.soil
    names = layer_names(scene)
    k = [layer_energy_density(scene, i) for i in range(len(names))]
    for name in names:
        builder.add_material(dataclasses.replace(soil, name=name))
    base = dict(friction=soil.friction, restitution=soil.restitution, rolling_friction=soil.rolling_friction)
    for i, a in enumerate(names):
        builder.set_pair(a, soil.name, **base, **{COHESION: soil_energy_density(scene)})  # walls of the soil
        for j in range(i, len(names)):
            builder.set_pair(a, names[j], **base, **{COHESION: 0.5 * (k[i] + k[j])})
    for pair in scene.pairs:
        if soil.name in (pair.a, pair.b) and pair.a != pair.b:
            other = pair.b if pair.a == soil.name else pair.a
            for name in names:
                builder.set_pair(name, other, friction=pair.friction, restitution=pair.restitution,
                                 rolling_friction=pair.rolling_friction, **pair.properties)


def particle_materials(scene: Scene, layers):
    """The material of each particle for ``ModelBuilder.add_particles``: the soil's name where ``layers`` is None
    (a uniform soil, or a bed still settling as one), else each particle's layer's name (N,)."""
    if layers is None:
        return scene.soil.name
    if not scene.profile.active:
        raise ValueError(f"scene '{scene.name}': the bed has profile layers but the scene has no profile "
                         "(profile.cohesion_gradient is 0): settle the bed for this scene")
    return np.array(layer_names(scene), dtype=object)[np.asarray(layers)]
