"""The candidate effects the calibration loop can add: each one physical effect of the contact-law
parts (a real term in the kernels), one parameter, its plausible range and the levels its
sensitivity is simulated at.

An :class:`Effect` turns a parameter value into scene settings (dotted paths of
:func:`warpdem.scene.set_parameter`): switching a part on where the scene lacks it (``contact.cohesion``
gains ``sjkr``, ``contact.rolling`` becomes ``epsd2``) and setting the pair value. ``off`` is the
value at which the scene is unchanged (0 for an added effect; the scene's own value for a parameter
the scene has, such as a friction coefficient, whose levels then lie on both sides of it).

The library (:func:`library`), with the scene's material names filled in:

=====================  ==========================================  ===============  ==========================
name                   parameter (path)                            unit             part it adds / changes
=====================  ==========================================  ===============  ==========================
cohesion               soil.cohesion_energy_density                J/m^3            cohesion ``sjkr_reduce_off``
                                                                                    (soil–soil)
adhesion               pairs.<soil>_<tool>.cohesion_energy_density J/m^3            cohesion ``sjkr_reduce_off``
                                                                                    (soil–tool)
cohesion_gradient      profile.cohesion_gradient                   J/m^3 per m      cohesion ``sjkr_reduce_off``,
                                                                                    the soil in depth layers to
                                                                                    twice the tool's depth
rolling_resistance     soil.rolling_friction                       -                rolling ``epsd2`` if none
rate                   contact.fluid_viscosity                     Pa s             cohesion ``liquid_bridge``, no
                                                                                    capillary term (viscous only)
capillary              contact.liquid_content                      -                cohesion ``liquid_bridge``
soil_friction          soil.friction                               -                (the scene's tangential part)
tool_friction          pairs.<soil>_<tool>.friction                -                (the scene's tangential part)
wall_friction          pairs.<soil>_<wall>.friction                -                where the walls' material is
                                                                                    not the tool's
bond_strength          bonds.normal_strength (and shear_strength)  Pa               where the scene has bonds
=====================  ==========================================  ===============  ==========================

Cohesion and adhesion are candidates only beside a spring that lets SJKR hold a tension (Hertz, hysteretic):
beside the linear spring k A only softens the contact (docs/effects/sjkr.md), so a linear-law scene's library
lacks them. Beside Hertz the cohesion levels follow the scene's soil (:func:`cohesion_levels`). Their SJKR part is
the scene's own where it has one (its friction cap kept), else ``sjkr_reduce_off``: friction capped by the spring's
force alone, LIGGGHTS' default (``cohesion sjkr``, ``tangential_reduce off``) and EDEM's linear cohesion, so that
data made by those codes' SJKR are met in their own formulation. Measured (tools/BENCHMARKS.md, 2026-12-23): the CI
blade design run by LIGGGHTS with cohesionEnergyDensity 1.2e6 J/m³ is met by warpdem's ``sjkr_reduce_off`` at the
same k (draught 1.00 of LIGGGHTS', χ² 28.9 for 16 points, the plain data's own 25.8) and not by ``sjkr`` (draught
1.11, vertical force 1.87 of LIGGGHTS', χ² 185): with ``sjkr`` as the candidate the loop found no effect that
explains those data (rate added, unexplained).

Plausible ranges are those of the calibrated tillage DEM literature (../shared/CASES.md and the
seed papers: SJKR energy densities up to ~1e7 J/m³ for moist soil (more on steel), rolling friction ≤ 0.5,
friction coefficients 0.1–1.2); a fit that runs to a bound is not accepted.
"""

from __future__ import annotations

import dataclasses
import math

from ..scene.paths import get_parameter
from ..scene.tree import Scene

__all__ = ["Effect", "library", "select", "settings_of", "EffectError"]


class EffectError(ValueError):
    """An effect name that is not in the library, or one this scene cannot take."""


@dataclasses.dataclass(frozen=True)
class Effect:
    """One candidate effect.

    Attributes:
        name: Name in reports and ``--effects``.
        doc: What it is, in one line.
        parameter: Dotted scene path of its parameter.
        unit: SI unit of the parameter.
        off: Parameter value at which the scene is unchanged.
        levels: Parameter values its sensitivity is simulated at (beside ``off``).
        bounds: Plausible range (low, high) [unit]; the fit searches inside it.
        switch: Settings that switch the effect's part on (path -> value; ``contact.cohesion`` values
            are added to the scene's cohesion parts, not replacing them).
        tied: Other paths that take the parameter's value too (e.g. a bond's shear strength).
        separates_by: The measurement that tells it apart from the effects it is often confused with.
        in_lab: The effect acts between soil particles, so a lab test of the soil alone (the direct shear
            box, :mod:`warpdem.lab`) sees it; tool, wall and bond effects do not act there.
        separates_in_lab: Where the data are lab tests already, the test that would tell it apart (empty:
            ``separates_by``).
        assumes: What its switch settings fix that the data did not (said in the report where it is added).
    """

    name: str
    doc: str
    parameter: str
    unit: str
    off: float
    levels: tuple
    bounds: tuple
    switch: tuple = ()
    tied: tuple = ()
    separates_by: str = ""
    in_lab: bool = False
    separates_in_lab: str = ""
    assumes: str = ""

    def settings(self, value: float) -> dict:
        """The scene settings (path -> value) of this effect at ``value`` (none at ``off``)."""
        if value == self.off:
            return {}
        out = dict(self.switch)
        out[self.parameter] = float(value)
        for path in self.tied:
            out[path] = float(value)
        return out

    def grid(self) -> list:
        """``off`` and the levels, sorted."""
        return sorted({float(self.off), *map(float, self.levels)})


def settings_of(scene: Scene, effects: list) -> dict:
    """The merged settings of several (effect, value) pairs: cohesion parts are united (in the
    scene's order, then the effects'), everything else is set as each effect says."""
    out: dict = {}
    cohesion = [n for n in str(get_parameter(scene, "contact.cohesion")).split(",") if n and n != "none"]
    for effect, value in effects:
        for path, v in effect.settings(value).items():
            if path == "contact.cohesion":
                for name in str(v).split(","):
                    if name not in cohesion:
                        cohesion.append(name)
            else:
                out[path] = v
    if cohesion != [n for n in str(get_parameter(scene, "contact.cohesion")).split(",") if n and n != "none"]:
        out["contact.cohesion"] = ",".join(cohesion)
    return out


def _has(scene: Scene, path: str) -> bool:
    try:
        get_parameter(scene, path)
        return True
    except KeyError:
        return False


def _shift_levels(value: float, low: float, high: float, step_down: float, step_up: float) -> tuple:
    """Levels on both sides of ``value``, inside [low, high]: two below (a step and 40 % of it), one above."""
    levels = (max(low, value - step_down), max(low, value - 0.4 * step_down), min(high, value + step_up))
    return tuple(sorted({round(v, 9) for v in levels if v != value}))


# tensile strengths [Pa] (Rumpf's estimate) at which the cohesion effect's sensitivity is simulated beside Hertz
COHESION_LEVEL_STRENGTHS = (250.0, 2.0e3, 16.0e3)
COHESION_LEVELS = (5.0e5, 1.0e6, 2.0e6)  # [J/m^3], beside the hysteretic spring


def cohesion_levels(scene: Scene) -> tuple:
    """The cohesion effect's levels [J/m^3]. Beside Hertz: the energy densities that give the bed's spheres the
    tensile strengths :data:`COHESION_LEVEL_STRENGTHS` (warpdem.contact.parts.cohesion_sjkr.
    energy_density_for_tensile_strength; the pull-off force grows as k^3 / E*^2, so a stiffer or finer soil
    needs a larger k for the same strength), two significant digits: 5.0e5, 1.0e6, 2.0e6 J/m^3 for the CI
    blade's soil (E 5e7 Pa, r 4.5 mm), 8.0e5, 1.6e6, 3.2e6 for the lab CI soil (E 1e8 Pa, r 2.75 mm).
    Beside the hysteretic spring: :data:`COHESION_LEVELS`."""
    from ..contact.parts.cohesion_sjkr import energy_density_for_tensile_strength
    from ..scene.file_bed import bed_radius_range

    if scene.contact.normal != "hertz":
        return COHESION_LEVELS
    soil = scene.soil
    r0, r1 = bed_radius_range(scene.bed)
    e_star = soil.youngs_modulus / (2.0 * (1.0 - soil.poisson_ratio ** 2))
    return tuple(float(f"{energy_density_for_tensile_strength(s, e_star, 0.5 * (r0 + r1)):.2g}")
                 for s in COHESION_LEVEL_STRENGTHS)


def library(scene: Scene) -> list[Effect]:
    """Every candidate effect this scene can take (see the module docstring), in a fixed order."""
    soil = scene.soil.name
    tool = scene.tools[0].material.name if scene.tools else None
    wall = scene.wall_material.name
    cohesion_parts = str(scene.contact.cohesion).split(",")
    out = []
    # the soil's pairs with other materials keep their own energy density (0 unless set) when the soil's changes
    keep_pairs = tuple((f"pairs.{soil}_{m}.cohesion_energy_density",
                        float(get_parameter(scene, f"pairs.{soil}_{m}.cohesion_energy_density")))
                       for m in dict.fromkeys([tool, wall]) if m and m != soil and
                       _has(scene, f"pairs.{soil}_{m}.cohesion_energy_density"))
    tension = scene.contact.normal != "linear"  # SJKR beside the linear spring holds no tension (no cohesion)
    from ..contact.parts.cohesion_sjkr import SJKR_AREA_OF

    # the scene's SJKR part where it has one (its friction-cap variant kept), else LIGGGHTS' default (module docstring)
    sjkr = next((p for p in cohesion_parts if p in SJKR_AREA_OF), "sjkr_reduce_off")
    if tension:
        out.append(Effect(
            "cohesion", "soil–soil cohesion: SJKR attraction k A between soil particles", "soil.cohesion_energy_density",
            "J/m^3", float(get_parameter(scene, "soil.cohesion_energy_density")) if sjkr in cohesion_parts else 0.0,
            cohesion_levels(scene), (0.0, 1.0e7), switch=(("contact.cohesion", sjkr),) + keep_pairs,
            separates_by="a direct shear box test (warpdem lab shear): soil cohesion is a shear-strength intercept",
            in_lab=True, separates_in_lab="shear tests at low normal stress (about 5-20 kPa): a true cohesion keeps "
            "its intercept there, the curved envelope of a dense cohesionless soil falls toward zero"))
    pair = f"pairs.{soil}_{tool}" if tool else None
    if tension and pair and _has(scene, pair + ".friction"):
        # the cohesion levels: against a rigid wall R* = r and E* doubles, so the same k gives the same pull-off
        # force a contact (docs/calibration.md; fixed levels up to 1.2e7 could not run on a soft soil)
        out.append(Effect(
            "adhesion", "soil–tool adhesion: SJKR attraction between soil and the tool's surface",
            pair + ".cohesion_energy_density", "J/m^3",
            float(get_parameter(scene, pair + ".cohesion_energy_density")) if sjkr in cohesion_parts else 0.0,
            cohesion_levels(scene), (0.0, 3.0e7), switch=(("contact.cohesion", sjkr),),
            separates_by="a direct shear box test, or soil left on the tool: adhesion acts only on the tool"))
    if tension and scene.bonds is None:
        # k rising from the surface to twice the scene's tool depth (the soil the tool's failure zone reaches), constant
        # below; levels: the upper two cohesion levels reached there (the largest k anywhere: as safe as the cohesion's
        # own; the lowest adds about 1 N to the CI blade's draught, within its noise); a scene with a profile keeps its
        # own depth
        depth = float(scene.tools[0].depth) if scene.tools else 0.25 * float(scene.bin.height)
        profile = scene.profile
        depth_max = float(profile.depth_max) if profile.active and profile.depth_max is not None else \
            (float(scene.bin.height) if profile.active else 2.0 * depth)
        g0 = float(profile.cohesion_gradient)
        out.append(Effect(
            "cohesion_gradient", "soil–soil cohesion rising with depth below the surface (a stronger, denser "
            "subsoil): SJKR k(z) = k + g min(z, z_max), the soil in layers (warpdem.scene.profile)",
            "profile.cohesion_gradient", "J/m^3 per m", g0,
            tuple(float(f"{g0 + k / depth_max:.2g}") for k in cohesion_levels(scene)[1:]), (0.0, 1.0e7 / depth_max),
            switch=(("contact.cohesion", sjkr),) + (() if profile.active else (("profile.depth_max", depth_max),)),
            separates_by="tests at more depths (a uniform cohesion adds to the draught about in proportion to the "
            "depth, one rising with depth about as its square), or shear-box tests of soil sampled at two depths",
            assumes="" if profile.active else f"k rises to profile.depth_max = {depth_max:g} m (twice the scene's tool "
            "depth) and stays constant below: an assumption, not fitted (the forces of these tools hardly see deeper "
            "soil); declare the soil's profile in the scene where it is known"))
    rolling = str(scene.contact.rolling)
    mu_r = float(scene.soil.rolling_friction)
    out.append(Effect(
        "rolling_resistance", "rolling resistance of the soil particles (their angularity)", "soil.rolling_friction",
        "-", mu_r, tuple(round(mu_r + d, 6) for d in (0.1, 0.25) if mu_r + d <= 0.6), (0.0, 0.6),
        switch=(() if rolling != "none" else (("contact.rolling", "epsd2"),)),
        separates_by="the vertical force, or the angle of repose", in_lab=True,
        separates_in_lab="the angle of repose, or the dilation (the shear box's lid, the triaxial dilatancy angle)"))
    if "liquid_bridge" not in cohesion_parts:
        out.append(Effect(
            "rate", "rate dependence: the viscous (lubrication) force of pore-liquid bridges, ∝ viscosity × "
            "approach speed (liquid_bridge, no capillary term)", "contact.fluid_viscosity", "Pa s", 0.0,
            (0.3, 1.0), (0.0, 10.0),
            switch=(("contact.cohesion", "liquid_bridge"), ("contact.surface_tension", 0.0)),
            separates_by="tests at other tool speeds (or shear speeds): only the rate effect grows with speed",
            in_lab=True))
        out.append(Effect(
            "capillary", "capillary cohesion of moist soil: liquid bridges of surface tension 0.072 N/m, "
            "parameter the liquid content", "contact.liquid_content", "-", 0.0, (0.01, 0.05, 0.15), (0.0, 0.25),
            switch=(("contact.cohesion", "liquid_bridge"), ("contact.fluid_viscosity", 0.0)),
            separates_by="a direct shear box test at low normal stress", in_lab=True))
    mu = float(scene.soil.friction)
    out.append(Effect("soil_friction", "sliding friction between soil particles", "soil.friction", "-", mu,
                      _shift_levels(mu, 0.05, 1.5, 0.25, 0.3), (0.05, 1.5),
                      separates_by="a direct shear box test (the friction angle)", in_lab=True,
                      separates_in_lab="lab tests over a wider range of stress (normal stress or confining pressure)"))
    if pair and _has(scene, pair + ".friction"):
        mu_t = float(get_parameter(scene, pair + ".friction"))
        out.append(Effect("tool_friction", "sliding friction between soil and the tool", pair + ".friction", "-", mu_t,
                          _shift_levels(mu_t, 0.0, 1.2, 0.25, 0.3), (0.0, 1.2),
                          separates_by="a sliding (interface shear) test of soil on the tool's steel"))
    wall_pair = f"pairs.{soil}_{wall}"
    if wall != tool and _has(scene, wall_pair + ".friction"):
        mu_w = float(get_parameter(scene, wall_pair + ".friction"))
        out.append(Effect("wall_friction", "sliding friction between soil and the bin's side walls",
                          wall_pair + ".friction", "-", mu_w, _shift_levels(mu_w, 0.0, 1.2, 0.25, 0.3), (0.0, 1.2),
                          separates_by="runs in a wider bin"))
    if scene.bonds is not None:
        s = float(scene.bonds.normal_strength)
        out.append(Effect("bond_strength", "strength of the parallel bonds between soil particles",
                          "bonds.normal_strength", "Pa", s, (0.5 * s, 2.0 * s), (0.05 * s, 20.0 * s),
                          tied=("bonds.shear_strength",) if _has(scene, "bonds.shear_strength") else (),
                          separates_by="an unconfined compression or direct shear test"))
    return [e for e in out if e.levels]


def select(scene: Scene, names="all", *, free: tuple = (), lab: bool = False) -> list[Effect]:
    """The library's effects named in ``names`` ("all", or a list / comma-separated text), less any
    whose parameter is a free base parameter (it is fitted anyway); with ``lab``, only those a lab
    test of the soil sees (:attr:`Effect.in_lab`).

    Raises:
        EffectError: a name the library does not have for this scene (with the names it has), or, with
            ``lab``, one that does not act in a lab test.
    """
    available = library(scene)
    if lab:
        if names not in (None, "all"):
            wanted = [n.strip() for n in (names.split(",") if isinstance(names, str) else names) if n.strip()]
            outside = [e.name for e in available if e.name in wanted and not e.in_lab]
            if outside:
                raise EffectError(f"--effects: {', '.join(outside)} do not act in a lab test of the soil alone "
                                  f"(the lab sees: {', '.join(e.name for e in available if e.in_lab)})")
        available = [dataclasses.replace(e, separates_by=e.separates_in_lab or e.separates_by)
                     for e in available if e.in_lab]
    by_name = {e.name: e for e in available}
    if names in (None, "all"):
        chosen = available
    else:
        wanted = [n.strip() for n in (names.split(",") if isinstance(names, str) else names) if n.strip()]
        unknown = [n for n in wanted if n not in by_name]
        if unknown:
            why = ""
            if scene.contact.normal == "linear" and {"cohesion", "adhesion"} & set(unknown):
                why = ("; cohesion and adhesion (SJKR) hold no tension beside the linear spring and are no candidates "
                       "there: set contact.normal = hertz (docs/effects/sjkr.md)")
            raise EffectError(f"--effects: {', '.join(unknown)} not in the library for scene '{scene.name}' "
                              f"(it has: {', '.join(by_name)}){why}")
        chosen = [by_name[n] for n in wanted]
    return [e for e in chosen if e.parameter not in free and not any(math.isnan(v) for v in e.levels)]
