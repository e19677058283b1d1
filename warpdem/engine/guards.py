"""Checks that stop a run with a message: time step against the Rayleigh time, blow-ups, overflows.

The kernels only raise flags in ``State.status``; this module turns them into
exceptions that name the step, the particle and the likely cause.
"""

from __future__ import annotations

import math

import numpy as np

from ..contact.materials import linear_critical_time, rayleigh_time
from ..kernels.status import (INT_MAX, OVERLAP_KINDS, STATUS_BUCKET_OVERFLOW, STATUS_NAN_PARTICLE, STATUS_NAN_STEP,
                              STATUS_OVERFLOW_COUNT, STATUS_OVERFLOW_PARTICLE, STATUS_OVERLAP_BY,
                              STATUS_OVERLAP_PARTICLE, STATUS_OVERLAP_PERMILLE, STATUS_OVERLAP_STEP)
from .model import Model

__all__ = ["SimulationError", "TimeStepError", "ContactOverflow", "critical_time_step", "check_time_step",
           "check_cohesion_spring", "check_cohesion_overlap", "read_status",
           "world_of_particle", "world_to_rerun_without", "runs_on_gpu", "RESTING_OVERLAP_SHARE"]



class SimulationError(RuntimeError):
    """A run that cannot go on (NaN, overlap past its bound, ...); the message says where and why.
    ``particle``: the index of the particle it happened to, where one is known (else None; the simulation's own
    numbering, which a spatial reorder changes: ``Simulation.particle_order`` maps it back); ``world``: in a
    simulation of batched worlds, the index of the world that holds it (else None; set by
    ``Simulation.step``), so that a caller can run the other worlds again without it."""

    def __init__(self, message: str, particle: int | None = None):
        super().__init__(message)
        self.particle = particle
        self.world: int | None = None


def runs_on_gpu(device) -> bool:
    """Whether the Warp ``device`` (a name or a device) is a GPU (False where it cannot be resolved)."""
    import warp as wp

    try:
        return not wp.get_device(device).is_cpu
    except (ValueError, RuntimeError, TypeError):
        return False


def world_to_rerun_without(failure: BaseException, worlds: int, device, isolations_left: int) -> int | None:
    """The world of a failed batch of ``worlds`` worlds to run alone while the others run again as one batch, or
    None: then each runs alone. Only where ``failure`` names its world (``SimulationError.world``) and only on a
    GPU, where a batch costs about what one run does: f failing worlds then cost 2 f + 1 runs against 1 + n run by
    run, so at most (n - 1) // 2 isolations pay (the caller counts them down in ``isolations_left``); on the CPU a
    batch costs in proportion to its worlds, and run by run is never dearer."""
    world = getattr(failure, "world", None)
    if worlds < 2 or isolations_left < 1 or world is None or not 0 <= world < worlds or not runs_on_gpu(device):
        return None
    return int(world)


def world_of_particle(world_ranges, particle: int) -> int | None:
    """The index of the batched world (``Model.world_ranges``: (first particle, count) each) that holds
    ``particle``, or None if no world does."""
    for k, (first, count) in enumerate(world_ranges):
        if first <= particle < first + count:
            return k
    return None


class TimeStepError(ValueError):
    """The time step is above the stated fraction of the critical time step."""


class ContactOverflow(Exception):
    """A neighbour list needed more slots than allocated (handled by growing the capacity)."""

    def __init__(self, needed: int, particle: int, kind: str = "neighbors"):
        self.needed = needed
        self.particle = particle
        self.kind = kind
        super().__init__(f"{kind}: {needed} entries needed (particle {particle})")


def critical_time_step(model: Model, normal: str, contact=None) -> tuple[float, str]:
    """The critical time [s] of the smallest particle, and how it was computed.

    Hertz: the Rayleigh time t_R = pi R sqrt(rho/G) / (0.1631 nu + 0.8766) of each
    particle material at its smallest radius. Linear: 2 sqrt(m / K_n) with the lightest
    particle of a material and the stiffest series spring it can meet. With ``contact``
    (warpdem.contact.law.ContactLaw), also the bounds of its parts that declare one
    (``ContactPart.critical_time``, e.g. the liquid bridge's viscous term); the smallest wins.
    Hysteretic: the smaller of 2 sqrt(m / k2) (k2 = k1 / e^2, the unloading stiffness, its stiffest
    branch) and the Rayleigh time (its tangential spring is Mindlin's).
    """
    host = model.host
    best = (math.inf, "")
    if contact is not None:
        settings = contact.settings_values()
        for part in contact.part_set.parts:
            if part.critical_time is not None:
                best = min(best, part.critical_time(model, settings))
    tables = model.pair_table.arrays()
    count = len(model.materials)
    for index, material in enumerate(model.materials):
        mask = host["material"] == index
        if not mask.any():
            continue
        r_min = float(host["radius"][mask].min())
        if normal == "hysteretic":
            t, how = _hysteretic_critical_time(model, index, mask)
        elif normal == "hertz":
            t = rayleigh_time(r_min, material.density, material.youngs_modulus, material.poisson_ratio)
            how = f"Rayleigh time of '{material.name}' at r = {r_min:g} m"
        else:
            k = tables["normal_stiffness"][index * count:(index + 1) * count].max()
            if k <= 0:
                raise ValueError(f"material '{material.name}' has no normal_stiffness: the linear contact law needs "
                                 "normal_stiffness and shear_stiffness [N/m] on every material")
            m_min = float(host["mass"][mask].min())
            t = linear_critical_time(m_min, float(k))
            how = f"2 sqrt(m/K_n) of '{material.name}' (m = {m_min:g} kg, K_n = {k:g} N/m)"
        best = min(best, (t, how))
    return best


def _hysteretic_critical_time(model: Model, index: int, mask) -> tuple[float, str]:
    """2 sqrt(m / k2) of the lightest particle of material ``index`` against the stiffest unloading spring it
    can meet, or its Rayleigh time where that is shorter (warpdem.contact.parts.normal_hysteretic)."""
    from ..contact.parts import normal_hysteretic as hysteretic

    material, count = model.materials[index], len(model.materials)
    table = model.pair_table.columns([hysteretic.UNLOADING_COLUMN],
                                     [hysteretic.LOADING_STIFFNESS, hysteretic.RESTITUTION])
    k2 = float(table[index * count:(index + 1) * count, 0].max())
    m_min = float(model.host["mass"][mask].min())
    r_min = float(model.host["radius"][mask].min())
    t_spring = linear_critical_time(m_min, k2)
    t_rayleigh = rayleigh_time(r_min, material.density, material.youngs_modulus, material.poisson_ratio)
    if t_spring <= t_rayleigh:
        return t_spring, (f"2 sqrt(m/k2) of '{material.name}' (m = {m_min:g} kg, unloading stiffness "
                          f"k2 = k1/e^2 = {k2:g} N/m)")
    return t_rayleigh, f"Rayleigh time of '{material.name}' at r = {r_min:g} m (Mindlin tangential spring)"


def check_time_step(model: Model, dt: float, normal: str, fraction: float, allow: bool,
                    contact=None) -> tuple[float, str]:
    """Refuse ``dt`` [s] above ``fraction`` of the critical time unless ``allow`` is set (``contact``: see
    :func:`critical_time_step`)."""
    if not (dt > 0 and math.isfinite(dt)):
        raise TimeStepError(f"time step dt = {dt} s must be a positive finite number")
    t_crit, how = critical_time_step(model, normal, contact)
    if dt > fraction * t_crit and not allow:
        raise TimeStepError(
            f"time step dt = {dt:g} s is {dt / t_crit:.1%} of the critical time {t_crit:g} s ({how}); "
            f"the limit is {fraction:.0%}. Use dt <= {fraction * t_crit:.3g} s, or pass allow_large_dt=True "
            "to run anyway")
    return t_crit, how


def _cohesion_pairs(model: Model):
    """(material count, each pair's k [J/m^3] (row a * M + b), each material's largest and smallest sphere radius
    [m] (0: none), the materials of the walls): what the cohesion checks read."""
    from ..contact.parts.cohesion_sjkr import COHESION_COLUMN, COHESION_ENERGY_DENSITY

    count = len(model.materials)
    k_coh = model.pair_table.columns([COHESION_COLUMN], [COHESION_ENERGY_DENSITY])[:, 0]
    host = model.host
    radii = [host["radius"][host["material"] == i] for i in range(count)]
    r_max = [float(r.max()) if len(r) else 0.0 for r in radii]
    r_min = [float(r.min()) if len(r) else 0.0 for r in radii]
    return count, k_coh, r_max, r_min, set(int(w.material) for w in model.walls)


def check_cohesion_spring(model: Model, contact, surfaces=None) -> list[str]:
    """What an SJKR cohesion does beside a *linear* normal spring, where it cannot do what it is for.

    With the linear spring K_n [N/m] and the attraction k A(delta), A ~ s delta (s = 2 pi R* for sjkr
    between spheres, 4 pi R* for sjkr2, 2 pi r against a wall or a triangle; docs/effects/sjkr.md), the
    net normal force is (K_n - k s) delta: below k s = K_n it is a softer spring that never holds a
    tension (no pull-off force, no cohesion of a bulk), above it there is no equilibrium overlap and
    the spheres sink into each other. Hertz (or the hysteretic spring, whose force is zero at its
    plastic overlap) is what SJKR is meant to sit beside (LIGGGHTS, EDEM).

    ``surfaces``: the materials of the simulation's tools (indices); a material of no sphere counts as a surface
    only if a wall or one of them is of it (a material declared and not used meets nothing). None: not known,
    every material of no sphere counts as a surface.

    Returns:
        A warning for each material pair where the cohesion only softens the spring (empty when the
        law is not linear + sjkr/sjkr2 or no pair has k > 0).

    Raises:
        ValueError: a pair whose k s reaches K_n (the spheres would sink into each other).
    """
    from ..contact.parts.cohesion_sjkr import SJKR_AREA_OF

    cohesion = [SJKR_AREA_OF[n] for n in contact.names("cohesion") if n in SJKR_AREA_OF]
    if contact.normal != "linear" or not cohesion:
        return []
    count, k_coh, r_max, _, walls = _cohesion_pairs(model)
    met = None if surfaces is None else walls | {int(m) for m in surfaces}  # the materials a sphere can touch
    k_n = model.pair_table.arrays()["normal_stiffness"]
    sphere_factor, surface_factor = (2.0, 2.0) if cohesion == ["sjkr"] else (4.0, 2.0)
    warnings_out = []
    for a in range(count):
        for b in range(a, count):
            k = float(k_coh[a * count + b])
            if k <= 0.0 or (r_max[a] == 0.0 and r_max[b] == 0.0):
                continue
            slopes = []  # (k s [N/m], what meets what)
            if r_max[a] > 0.0 and r_max[b] > 0.0:
                r_star = r_max[a] * r_max[b] / (r_max[a] + r_max[b])
                slopes.append((k * sphere_factor * math.pi * r_star, "two spheres"))
            for sphere, surface in ((a, b), (b, a)):
                if r_max[sphere] > 0.0 and ((r_max[surface] == 0.0 and (met is None or surface in met))
                                            or surface in walls):
                    slopes.append((k * surface_factor * math.pi * r_max[sphere], "a sphere on a wall or tool"))
            if not slopes:
                continue
            slope, what = max(slopes)
            spring = float(k_n[a * count + b])
            names = f"'{model.materials[a].name}'-'{model.materials[b].name}'"
            if slope >= spring:
                raise ValueError(
                    f"cohesion {'+'.join(cohesion)} with the linear normal spring: for {names} ({what}) the attraction "
                    f"k dA/d(delta) = {slope:.4g} N/m (k = {k:g} J/m^3) reaches the spring K_n = {spring:.4g} N/m, so the "
                    "spheres would sink into each other. SJKR holds a tension only beside a spring that is softer than "
                    "it at small overlap: set contact.normal = hertz (or hysteretic), or lower k below "
                    f"{k * spring / slope:.3g} J/m^3")
            warnings_out.append(
                f"cohesion {'+'.join(cohesion)} with the linear normal spring: for {names} the net force "
                f"(K_n - k dA/d(delta)) delta stays repulsive (K_n {spring:.4g} N/m, attraction {slope:.4g} N/m, "
                f"{slope / spring:.0%} of it): the contacts are softer but hold no tension and the bulk gains no "
                "cohesion; use contact.normal = hertz or hysteretic for a pull-off force (docs/effects/sjkr.md)")
    return warnings_out


RESTING_OVERLAP_SHARE = 0.2
"""The share of the overlap bound (``Simulation(overlap_limit=...)``) above which SJKR's overlap at rest beside
Hertz is warned of: in the 80 mm shear box at 20-80 kPa (docs/lab.md, "2026-12-25") a resting overlap of 13 % of
the radius (0.27 of the bound 0.5) let half the tests pass the bound, 3.5 % (0.07 of it) none."""


def check_cohesion_overlap(model: Model, contact, overlap_limit: float, surfaces=()) -> list[str]:
    """Where SJKR beside the Hertz spring holds touching bodies deep in each other with no load at all.

    The overlap at rest is where k A(delta) balances (4/3) E* sqrt(R*) delta^(3/2)
    (warpdem.contact.parts.cohesion_sjkr.resting_overlap): for equal spheres under ``sjkr`` delta / r = 2 (3 pi
    k / (4 E*))^2, set by k / E* alone. Hertz is a small-strain contact (delta << R); a bulk whose contacts rest
    at a large share of the overlap bound passes it under load (a shear band, a tool), and the run stops there.

    ``surfaces``: the materials of the tools (indices into ``model.materials``); the walls' are the model's.

    Returns:
        A warning for each material pair (two spheres, the smallest against the largest too, or a sphere on a wall
        or tool) whose overlap at rest exceeds :data:`RESTING_OVERLAP_SHARE` of ``overlap_limit`` (a fraction of
        the smaller radius, as the guard counts it; the first SJKR part of the law), naming
        the pair, the overlap and the k / E* that sets it; empty when the law is not Hertz with an SJKR part.
    """
    from ..contact.parts.cohesion_sjkr import SJKR_AREA_OF, resting_overlap

    variants = [n for n in contact.names("cohesion") if n in SJKR_AREA_OF]
    if contact.normal != "hertz" or not variants:
        return []
    count, k_coh, r_max, r_min, walls = _cohesion_pairs(model)
    e_eff = model.pair_table.arrays()["youngs_eff"]
    warnings_out = []
    for a in range(count):
        for b in range(a, count):
            k = float(k_coh[a * count + b])
            if k <= 0.0:
                continue
            cases = []  # (overlap / smaller radius, what meets what)
            if r_max[a] > 0.0 and r_max[b] > 0.0:  # the guard divides by the smaller radius: small against large
                for r1, r2 in {(r_max[a], r_max[b]), (r_min[a], r_max[b]), (r_max[a], r_min[b])}:
                    delta = resting_overlap(variants[0], k, float(e_eff[a * count + b]), r1, r2)
                    cases.append((delta / min(r1, r2), "two spheres"))
            for sphere, surface in ((a, b), (b, a)):  # (a material without spheres need not be a surface: a layer)
                if r_max[sphere] > 0.0 and (surface in walls or surface in surfaces):
                    delta = resting_overlap(variants[0], k, float(e_eff[a * count + b]), r_max[sphere])
                    cases.append((delta / r_max[sphere], "a sphere on a wall or tool"))
            if not cases:
                continue
            ratio, what = max(cases)
            if ratio > RESTING_OVERLAP_SHARE * overlap_limit:
                e_star = float(e_eff[a * count + b])
                warnings_out.append(
                    f"cohesion {variants[0]} beside Hertz: for '{model.materials[a].name}'-"
                    f"'{model.materials[b].name}' ({what}) the attraction holds a contact with no load at an overlap "
                    f"of {ratio:.3g} radii ({ratio / overlap_limit:.0%} of the overlap bound {overlap_limit:g}; k = "
                    f"{k:.4g} J/m^3, E* = {e_star:.4g} Pa): under load the bound may stop the run. "
                    "The overlap at rest grows as (k / E*)^2: lower k or stiffen the soil (docs/effects/sjkr.md, "
                    "\"At rest\")")
    return warnings_out


def read_status(status: np.ndarray, dt: float, overlap_limit: float) -> None:
    """Raise the error that the status flags describe (the overflows first, since they are recoverable)."""
    if status[STATUS_BUCKET_OVERFLOW] > 0:
        raise ContactOverflow(int(status[STATUS_BUCKET_OVERFLOW]), -1, kind="bucket")
    if status[STATUS_OVERFLOW_COUNT] > 0:
        raise ContactOverflow(int(status[STATUS_OVERFLOW_COUNT]), int(status[STATUS_OVERFLOW_PARTICLE]))
    if status[STATUS_NAN_STEP] != INT_MAX:
        step = int(status[STATUS_NAN_STEP])
        raise SimulationError(
            f"non-finite position or velocity at step {step} (t = {step * dt:g} s), particle "
            f"{int(status[STATUS_NAN_PARTICLE])}: the time step is likely too large for the stiffness, or "
            "particles were created overlapping", particle=int(status[STATUS_NAN_PARTICLE]))
    if status[STATUS_OVERLAP_STEP] != INT_MAX:
        step = int(status[STATUS_OVERLAP_STEP])
        by = STATUS_OVERLAP_BY
        kinds = [f"{name} {status[by + k] / 1000.0:.3g}" for k, name in enumerate(OVERLAP_KINDS)
                 if len(status) > by + k and status[by + k] > 0]
        raise SimulationError(
            f"overlap of {status[STATUS_OVERLAP_PERMILLE] / 1000.0:.3g} radii (limit {overlap_limit:g}) at step "
            f"{step} (t = {step * dt:g} s), particle {int(status[STATUS_OVERLAP_PARTICLE])}; largest overlap with "
            f"each kind of body: {', '.join(kinds)}: likely causes are a time step too large for the impact speed, "
            "a stiffness too low for the load, or particles created overlapping",
            particle=int(status[STATUS_OVERLAP_PARTICLE]))
