"""Coarse graining: the scene of the same soil made of spheres ``factor`` times larger (docs/lab.md, "Coarse
graining").

The rule: a bulk keeps its stress–strain response when every contact, under the forces of the same stress
(forces ∝ R²), takes the same overlap *ratio* δ/R and the same force ratios. For each model term:

=========================================  ==================  ==============================================
term                                       rule                why (forces ∝ R², δ ∝ R)
=========================================  ==================  ==============================================
radii (bed.radius_min, radius_max)         × f
Hertz spring (E, ν), density               unchanged           F = (4/3) E* √R* δ^{3/2}: F/R² = (4/3) E* (δ/R)^{3/2}
linear springs k_n, k_s [N/m]              × f                 F/R² = (k_n / R) (δ/R)
hysteretic loading_stiffness k₁ [N/m]      × f                 as the linear spring
friction μ, rolling friction μ_r [-]       unchanged           ratios of forces (μ_r R F: a torque ∝ R³)
SJKR energy density k [J/m³]               unchanged           k A with A ∝ R δ: k A / R² = k (A/R²); the
                                                               pull-off beside Hertz (2π³/3) R*² k³/E*² ∝ R²
liquid bridge surface tension γ [N/m]      × f                 capillary force ∝ γ R
liquid bridge viscosity η [Pa s]           × f                 lubrication 6π η R*² v / h with h ∝ R
contact angle, liquid content [-]          unchanged
bonds: stiffness per area [Pa/m]           ÷ f                 K = S A_b, A_b ∝ R²: K / R ∝ S R
bonds: strengths [Pa], radius multiplier   unchanged           stresses
bonds: bonding gap [m]                     × f
time step dt                               × f                 the contact's period √(m/K) ∝ R
=========================================  ==================  ==============================================

Geometry (bin, tools) is not scaled: the coarse soil fills the same bin; what changes is how many spheres
span a tool or a shear band (the cost of coarse graining, measured in docs/lab.md). Speeds are unchanged:
the inertial number I = γ̇ d √(ρ/p) of a shear band ~10 d thick is then unchanged too. Gravity is unchanged
(the stress ρ g z of the bulk is the same). A bed read from a file is refused (scale the file's spheres).
"""

from __future__ import annotations

import copy
import dataclasses
import math

from .tree import Scene, SceneError

__all__ = ["coarse_grained", "STIFFNESS_UNITS"]

STIFFNESS_UNITS = ("N/m",)  # pair properties and settings in these units scale with the radius


def _scaled_material(material, f: float):
    changes = {}
    for name in ("normal_stiffness", "shear_stiffness"):
        value = getattr(material, name, None)
        if value is not None:
            changes[name] = float(value) * f
    props = dict(material.properties)
    props.update({k: v * f for k, v in props.items() if _unit(k) in STIFFNESS_UNITS})
    return dataclasses.replace(material, **changes, properties=props)


def _unit(property_name: str) -> str | None:
    from ..contact import registry

    prop = registry.pair_property(property_name)
    return None if prop is None else prop.unit


def coarse_grained(scene: Scene, factor: float) -> Scene:
    """A copy of ``scene`` whose soil is made of spheres ``factor`` [-] times larger, by the rules of the
    module docstring (the scene itself is not changed).

    Raises:
        SceneError: a factor that is not a positive finite number, or a bed read from a file.
    """
    f = float(factor)
    if not (math.isfinite(f) and f > 0):
        raise SceneError([f"coarse graining factor {factor!r}: must be a positive number"], source=scene.name)
    if scene.bed.kind == "file":
        raise SceneError(["bed.kind: a bed read from a file is not coarse grained here: scale the radii and "
                          "positions in the file"], source=scene.name)
    out = copy.deepcopy(scene)
    out.bed = dataclasses.replace(out.bed, radius_min=out.bed.radius_min * f, radius_max=out.bed.radius_max * f)
    out.soil = _scaled_material(out.soil, f)
    if out.wall is not None:
        out.wall = _scaled_material(out.wall, f)
    out.tools = [dataclasses.replace(t, material=_scaled_material(t.material, f)) if t.material is not None else t
                 for t in out.tools]
    for pair in out.pairs:
        for k, v in list(pair.properties.items()):
            if _unit(k) in STIFFNESS_UNITS:
                pair.properties[k] = v * f
    settings = {}
    for name, value in out.contact.settings:
        if name in ("surface_tension", "fluid_viscosity"):
            settings[name] = value * f
    if settings:
        c = out.contact
        out.contact = type(c)(normal=c.normal, tangential=c.tangential, rolling=c.rolling, cohesion=c.cohesion,
                              local_damping=c.local_damping, settings={**dict(c.settings), **settings})
    if out.bonds is not None:
        out.bonds = dataclasses.replace(out.bonds, normal_stiffness=out.bonds.normal_stiffness / f,
                                        shear_stiffness=out.bonds.shear_stiffness / f,
                                        bonding_gap=out.bonds.bonding_gap * f)
    out.run = dataclasses.replace(out.run, dt=out.run.dt * f)
    return out
