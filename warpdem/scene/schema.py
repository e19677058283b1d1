"""Every USD name warpdem reads or writes: prim paths, attribute names, types and units.

This is the one module that spells them; :mod:`warpdem.scene.usd` (scenes) and
:mod:`warpdem.scene.results` (results stages) use these tables and nothing else.
UsdPhysics names are used where UsdPhysics has the quantity (gravity, density,
friction, restitution, physics material bindings); the rest are namespaced
``warpdem:`` attributes. docs/scene-format.md is the user's description of the same.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from pxr import Sdf

__all__ = ["Attr", "SCENE_PRIM", "PRIMS", "MATERIAL", "PAIR", "PAIR_MATERIALS", "BIN", "BED", "bed_attributes", "TOOL",
           "TOOL_GEOMETRY_PREFIX", "contact_attributes", "material_attributes", "pair_attributes", "BONDS", "RUN", "SCENE_NAME", "BINDING_PURPOSE", "UNIT_KINDS",
           "RESULTS", "geometry_unit", "PROFILE"]


@dataclass(frozen=True)
class Attr:
    """One attribute: its USD name, its value type and what unit kind converts it to SI.

    ``unit`` is a key of UNIT_KINDS; vector kinds are also rotated into the z-up frame.
    """

    name: str
    type: Sdf.ValueTypeName
    unit: str = "-"
    required: bool = True


# unit kind -> (exponent of metersPerUnit, exponent of kilogramsPerUnit, rotates with the up axis)
UNIT_KINDS = {
    "-": (0, 0, False),
    "time": (0, 0, False),
    "angle": (0, 0, False),
    "length": (1, 0, False),
    "speed": (1, 0, False),
    "density": (-3, 1, False),  # kg/m^3
    "pressure": (-1, 1, False),  # Pa = kg / (m s^2)
    "stiffness": (0, 1, False),  # N/m = kg / s^2
    "stiffness_per_area": (-2, 1, False),  # Pa/m = kg / (m^2 s^2)
    "direction": (0, 0, True),
    "point": (1, 0, True),
    "angular_velocity": (0, 0, True),
    "acceleration": (1, 0, False),
}

SCENE_PRIM = "/Scene"  # the default prim of a scene stage written by warpdem
# parts of the scene, as children of the default prim
PRIMS = {
    "physics_scene": "PhysicsScene",
    "materials": "Materials",
    "pairs": "Materials/Pairs",
    "bin": "Bin",
    "bed": "Bed",
    "tools": "Tools",
    "contact": "Contact",
    "bonds": "Bonds",
    "profile": "Profile",
    "run": "Run",
}
BINDING_PURPOSE = "physics"  # material:binding:physics names a prim's material (UsdShade)
SCENE_NAME = Attr("warpdem:sceneName", Sdf.ValueTypeNames.String, required=False)

F, D, I, T = Sdf.ValueTypeNames.Float, Sdf.ValueTypeNames.Double, Sdf.ValueTypeNames.Int, Sdf.ValueTypeNames.Token

# Material fields -> attributes (on a UsdShade.Material prim with PhysicsMaterialAPI applied)
MATERIAL = {
    "density": Attr("physics:density", F, "density"),
    "friction": Attr("physics:staticFriction", F),  # also written as physics:dynamicFriction
    "restitution": Attr("physics:restitution", F),
    "youngs_modulus": Attr("warpdem:youngsModulus", D, "pressure"),
    "poisson_ratio": Attr("warpdem:poissonRatio", D),
    "rolling_friction": Attr("warpdem:rollingFriction", D, required=False),
    "normal_stiffness": Attr("warpdem:normalStiffness", D, "stiffness", required=False),
    "shear_stiffness": Attr("warpdem:shearStiffness", D, "stiffness", required=False),
}
MATERIAL_DYNAMIC_FRICTION = "physics:dynamicFriction"
# The contact-law parts a material's values were calibrated with ("cohesion=sjkr;rolling=epsd2"): a
# scene using the material must choose them too (written by warpdem calibrate into calibrated_soil.usda)
MATERIAL_CALIBRATED_WITH = Attr("warpdem:material:calibratedWith", Sdf.ValueTypeNames.String, required=False)
CALIBRATED_PART_KINDS = ("normal", "tangential", "rolling", "cohesion")  # contact.<kind> recorded there

PAIR_MATERIALS = "warpdem:pair:materials"  # relationship to the two material prims
PAIR = {
    "friction": Attr("warpdem:pair:friction", D),
    "restitution": Attr("warpdem:pair:restitution", D),
    "rolling_friction": Attr("warpdem:pair:rollingFriction", D, required=False),
}

BIN = {
    "length": Attr("warpdem:bin:length", D, "length"),
    "width": Attr("warpdem:bin:width", D, "length"),
    "height": Attr("warpdem:bin:height", D, "length"),
    "open_start": Attr("warpdem:bin:openStart", Sdf.ValueTypeNames.Bool, required=False),
}

# BedSpec fields -> attributes; ``required`` holds where the bed's kind reads the field (BedSpec.fields_used)
BED = {
    "kind": Attr("warpdem:bed:kind", T),
    "fill_height": Attr("warpdem:bed:fillHeight", D, "length"),
    "radius_min": Attr("warpdem:bed:radiusMin", D, "length"),
    "radius_max": Attr("warpdem:bed:radiusMax", D, "length"),
    "size_distribution": Attr("warpdem:bed:sizeDistribution", T, required=False),
    "target_porosity": Attr("warpdem:bed:targetPorosity", D),
    "seed": Attr("warpdem:bed:seed", I),
    "settle_time": Attr("warpdem:bed:settleTime", D, "time"),
    "settle_friction": Attr("warpdem:bed:settleFriction", D, required=False),
    "porosity_tolerance": Attr("warpdem:bed:porosityTolerance", D, required=False),
    "file": Attr("warpdem:bed:file", Sdf.ValueTypeNames.Asset),  # relative: to the folder of the layer that says it
    "file_format": Attr("warpdem:bed:fileFormat", T, required=False),
    "file_length_unit": Attr("warpdem:bed:fileLengthUnit", T, required=False),
}


def bed_attributes(fields_used) -> dict:
    """:data:`BED` with only the fields a kind of bed reads (``fields_used``) required."""
    return {name: dataclasses.replace(attr, required=attr.required and name in fields_used)
            for name, attr in BED.items()}

# ToolSpec fields -> attributes (on a UsdGeom.Mesh prim under Tools)
TOOL = {
    "shape": Attr("warpdem:tool:shape", T),
    "depth": Attr("warpdem:tool:depth", D, "length"),
    "depth_from": Attr("warpdem:tool:depthFrom", T, required=False),
    "start_x": Attr("warpdem:tool:startX", D, "length"),
    "lateral_offset": Attr("warpdem:tool:lateralOffset", D, "length", required=False),
    "record_every": Attr("warpdem:tool:recordEvery", I, required=False),
    "speed": Attr("warpdem:motion:speed", D, "speed"),
    "direction": Attr("warpdem:motion:direction", Sdf.ValueTypeNames.Vector3d, "direction", required=False),
    "angular_velocity": Attr("warpdem:motion:angularVelocity", Sdf.ValueTypeNames.Vector3d, "angular_velocity",
                             required=False),
    "pivot": Attr("warpdem:motion:pivot", Sdf.ValueTypeNames.Point3d, "point", required=False),
}
TOOL_GEOMETRY_PREFIX = "warpdem:tool:geometry:"  # + the shape parameter's name, e.g. ...:rake_deg


def geometry_unit(key: str) -> str:
    """The unit kind of a tool shape parameter: degrees for names ending in _deg, counts for n_*, else length."""
    if key.endswith("_deg"):
        return "angle"
    if key.startswith("n_") or key.endswith("_count"):
        return "-"
    return "length"


def camel(name: str) -> str:
    """A Python name as a USD attribute name part: ``rolling_damping_ratio`` -> ``rollingDampingRatio``."""
    head, *rest = name.split("_")
    return head + "".join(w[:1].upper() + w[1:] for w in rest)


def contact_attributes() -> dict:
    """ContactLaw fields -> attributes (on the Contact prim), from the part registry: a token per kind
    (``warpdem:contact:normal`` ...), local damping, and every registered part setting
    (``warpdem:contact:<camelCase name>``)."""
    from ..contact.law import ContactLaw  # noqa: F401  (registers the parts)
    from ..contact import registry

    out = {k.name: Attr(f"warpdem:contact:{k.name}", T, required=k.name != "cohesion") for k in registry.KINDS}
    out["local_damping"] = Attr("warpdem:contact:localDamping", D, required=False)
    for p in registry.all_parts():
        for setting in p.settings:
            out[setting.name] = Attr(f"warpdem:contact:{camel(setting.name)}", D, required=False)
    return out


def extra_pair_properties() -> list:
    """The pair properties that contact parts declare beyond a material's own fields (friction, rolling
    friction, restitution): on a material ``warpdem:<camelCase>``, on a pair ``warpdem:pair:<camelCase>``."""
    from ..contact.law import ContactLaw  # noqa: F401  (registers the parts)
    from ..contact import registry

    seen = {}
    for p in registry.all_parts():
        for prop in p.pair_properties:
            if prop.name not in MATERIAL and prop.name not in seen:
                seen[prop.name] = prop
    return list(seen.values())


def material_attributes() -> dict:
    """Material fields -> attributes: :data:`MATERIAL` and the parts' extra pair properties."""
    return {**MATERIAL, **{p.name: Attr(f"warpdem:{camel(p.name)}", D, required=False)
                           for p in extra_pair_properties()}}


def pair_attributes() -> dict:
    """PairSpec fields -> attributes: :data:`PAIR` and the parts' extra pair properties."""
    return {**PAIR, **{p.name: Attr(f"warpdem:pair:{camel(p.name)}", D, required=False)
                       for p in extra_pair_properties()}}

BONDS = {
    "normal_stiffness": Attr("warpdem:bond:normalStiffness", D, "stiffness_per_area"),
    "shear_stiffness": Attr("warpdem:bond:shearStiffness", D, "stiffness_per_area"),
    "normal_strength": Attr("warpdem:bond:normalStrength", D, "pressure"),
    "shear_strength": Attr("warpdem:bond:shearStrength", D, "pressure"),
    "radius_multiplier": Attr("warpdem:bond:radiusMultiplier", D, required=False),
    "bonding_gap": Attr("warpdem:bond:bondingGap", D, "length", required=False),
    "normal_strength_spread": Attr("warpdem:bond:normalStrengthSpread", D, "pressure", required=False),
    "shear_strength_spread": Attr("warpdem:bond:shearStrengthSpread", D, "pressure", required=False),
    "seed": Attr("warpdem:bond:seed", I, required=False),
    "create_time": Attr("warpdem:bond:createTime", D, "time", required=False),
}

# ProfileSpec fields -> attributes (a Profile prim, written only where the soil changes with depth)
PROFILE = {
    "cohesion_gradient": Attr("warpdem:profile:cohesionGradient", D, "stiffness_per_area"),  # J/m^3 per m = Pa/m
    "depth_max": Attr("warpdem:profile:depthMax", D, "length", required=False),
    "layer_thickness": Attr("warpdem:profile:layerThickness", D, "length", required=False),
    "settle_time": Attr("warpdem:profile:settleTime", D, "time", required=False),
}

RUN = {
    "dt": Attr("warpdem:run:dt", D, "time"),
    "duration": Attr("warpdem:run:duration", D, "time"),
    "output_interval": Attr("warpdem:run:outputInterval", D, "time"),
    "frames_per_chunk": Attr("warpdem:run:framesPerChunk", I, required=False),
    "measurements": Attr("warpdem:run:measurements", Sdf.ValueTypeNames.TokenArray, required=False),
    "allow_large_dt": Attr("warpdem:run:allowLargeDt", Sdf.ValueTypeNames.Bool, required=False),
    "skin": Attr("warpdem:run:skin", D, "length", required=False),
}

# the results stage (always metres, kilograms, z up)
RESULTS = {
    "root": "/Results",
    "input": "/Results/Input",  # references the scene that ran
    "particles": "/Results/Particles",  # UsdGeom.Points
    "tools": "/Results/Tools",  # one UsdGeom.Mesh per tool, transform animated
    "displacement": "primvars:displacement",  # vector3f per point [m], from the frame-0 positions
    "speed": "primvars:speed",  # float per point [m/s]
    "force": "warpdem:force",  # vector3d [N] of the particles on the tool, mean over the frame interval
    "torque": "warpdem:torque",  # vector3d [N m] about the tool's reference point, mean over the frame interval
    "draught": "warpdem:draught",  # double [N], force component against the direction of travel
    "pose": "xformOp:transform",
    "steps_per_frame": "warpdem:stepsPerFrame",
    "dt": "warpdem:dt",
    "report": "warpdem:report",  # JSON of the run report
    # bonds (scenes with a Bonds prim)
    "intact_bonds": "primvars:intactBonds",  # int per particle: its bonds still intact
    "broken_bonds": "/Results/BrokenBonds",  # UsdGeom.Points: one point per broken bond, where it broke [m]
    "failure_time": "primvars:failureTime",  # float per broken bond [s] (time of the tool run)
    "failure_mode": "primvars:failureMode",  # int per broken bond: 1 tension, 2 shear
}
