"""Cohesion parts ``sjkr`` and ``sjkr2`` (and their ``_reduce_off`` variants): the simplified JKR cohesion of LIGGGHTS (``cohesion sjkr``,
``cohesion sjkr2``; EDEM's "linear cohesion"), an attraction F = k A along the normal while the
bodies overlap (docs/effects/sjkr.md, docs/effects/sjkr2.md).

    F_n <- F_n - k A        [N]

k is the cohesion energy density [J/m^3] of the material pair (pair property
``cohesion_energy_density``: soil-soil, soil-wall and soil-tool set independently, so soil-tool
adhesion is this part on the soil-tool pair), A [m^2] a contact area:

* ``sjkr`` (LIGGGHTS src/cohesion_model_sjkr.h): the area of the circle in which the two spheres
  intersect, A = pi a^2 = -(pi/4)(d - r1 - r2)(d + r1 - r2)(d - r1 + r2)(d + r1 + r2)/d^2, d the
  centre distance; evaluated here in the factored form A = (pi/4) delta (2(r1 + r2) - delta)
  (2 r1 - delta)(2 r2 - delta) / d^2 (d = r1 + r2 - delta), which has no cancellation in float32.
  Sphere-wall and sphere-triangle (the limit r2 -> infinity): A = pi (r^2 - (r - delta)^2) =
  pi delta (2 r - delta).
* ``sjkr2`` (LIGGGHTS src/cohesion_model_sjkr2.h): A = 2 pi (2 r1 r2/(r1 + r2)) delta = 4 pi R* delta
  for two spheres, A = 2 pi r delta against a wall or a triangle (as LIGGGHTS: this wall value is
  half the r2 -> infinity limit of its sphere-sphere value).

The part runs after the normal part and before the tangential one. Which normal force caps friction
(and rolling resistance), LIGGGHTS' ``tangential_reduce`` keyword of its cohesion models:

* ``sjkr``, ``sjkr2``: the normal force after cohesion, |F_n - k A| (LIGGGHTS ``tangential_reduce on``):
  a cohesive contact pressed by its attraction alone has no friction;
* ``sjkr_reduce_off``, ``sjkr2_reduce_off``: the normal part's force alone, |F_n| before cohesion
  (LIGGGHTS' default, ``tangential_reduce off``, src/cohesion_model_sjkr.h: the cohesive force is added to
  the total only). With it cohesion leaves a bulk's friction as it was (docs/effects/sjkr.md). Chained
  with another cohesion part after it that reduces (liquid_bridge), the cap is set there, sjkr's term in. It adds no stiffness: dF/d delta = -k dA/d delta
< 0 softens the contact, so the time-step guard is unchanged. It keeps no history.

The sphere radii come from ContactGeometry (radius_a, radius_b); a wall or a tool contact has
radius_b = 0 and R* = r.
"""

import math

import warp as wp

from ...kernels.contact_laws import ContactAccum, ContactGeometry, PairTable
from ..part import ContactPart, PairColumn, PairProperty
from ..registry import register

COHESION_ENERGY_DENSITY = PairProperty(
    "cohesion_energy_density", "J/m^3", "SJKR cohesion energy density k (attraction k A while overlapping)",
    default=0.0, minimum=0.0)
COHESION_COLUMN = PairColumn("cohesion_energy_density", "J/m^3", lambda a, b, p: p["cohesion_energy_density"])


def define_sjkr(layout, reduce: bool = True):
    column = layout.columns[COHESION_COLUMN.name]

    @wp.func(module=layout.module)
    def cohesion_sjkr(settings: layout.settings_type, table: PairTable, pair: int, g: ContactGeometry,
                      acc: ContactAccum, history: layout.history_type):
        a = acc
        delta = g.overlap
        area = float(0.0)
        if g.radius_b > 0.0:
            # two spheres at centre distance d = r1 + r2 - delta
            r1 = g.radius_a
            r2 = g.radius_b
            d = r1 + r2 - delta
            area = 0.25 * wp.pi * delta * (2.0 * (r1 + r2) - delta) * (2.0 * r1 - delta) * (2.0 * r2 - delta) / (d * d)
        else:
            # wall or triangle: R* = r
            area = wp.pi * delta * (2.0 * g.radius_eff - delta)
        a.normal_force = a.normal_force - table.values[pair, column] * wp.max(area, 0.0)
        if wp.static(reduce):
            a.friction_normal = wp.abs(a.normal_force)
        return a, history

    return cohesion_sjkr


def define_sjkr2(layout, reduce: bool = True):
    column = layout.columns[COHESION_COLUMN.name]

    @wp.func(module=layout.module)
    def cohesion_sjkr2(settings: layout.settings_type, table: PairTable, pair: int, g: ContactGeometry,
                       acc: ContactAccum, history: layout.history_type):
        a = acc
        area = float(0.0)
        if g.radius_b > 0.0:
            area = 4.0 * wp.pi * g.radius_eff * g.overlap  # 2 pi (2 r1 r2 / (r1 + r2)) delta
        else:
            area = 2.0 * wp.pi * g.radius_eff * g.overlap  # 2 pi r delta
        a.normal_force = a.normal_force - table.values[pair, column] * area
        if wp.static(reduce):
            a.friction_normal = wp.abs(a.normal_force)
        return a, history

    return cohesion_sjkr2


# part name -> its contact-area model ("sjkr" or "sjkr2"): the variants differ only in the friction cap
SJKR_AREA_OF = {"sjkr": "sjkr", "sjkr_reduce_off": "sjkr", "sjkr2": "sjkr2", "sjkr2_reduce_off": "sjkr2"}

SJKR = register(ContactPart(
    kind="cohesion", name="sjkr",
    doc="SJKR cohesion k A, A the area of the spheres' intersection circle (LIGGGHTS cohesion sjkr)",
    define=define_sjkr, pair_properties=(COHESION_ENERGY_DENSITY,), pair_columns=(COHESION_COLUMN,)))

SJKR2 = register(ContactPart(
    kind="cohesion", name="sjkr2",
    doc="SJKR cohesion k A with A = 4 pi R* delta (sphere-sphere), 2 pi r delta (wall) (LIGGGHTS cohesion sjkr2)",
    define=define_sjkr2, pair_properties=(COHESION_ENERGY_DENSITY,), pair_columns=(COHESION_COLUMN,)))

SJKR_REDUCE_OFF = register(ContactPart(
    kind="cohesion", name="sjkr_reduce_off",
    doc="SJKR cohesion k A as sjkr, friction capped by the normal part's force alone (LIGGGHTS tangential_reduce off)",
    define=lambda layout: define_sjkr(layout, reduce=False), pair_properties=(COHESION_ENERGY_DENSITY,),
    pair_columns=(COHESION_COLUMN,)))

SJKR2_REDUCE_OFF = register(ContactPart(
    kind="cohesion", name="sjkr2_reduce_off",
    doc="SJKR cohesion k A as sjkr2, friction capped by the normal part's force alone (LIGGGHTS tangential_reduce off)",
    define=lambda layout: define_sjkr2(layout, reduce=False), pair_properties=(COHESION_ENERGY_DENSITY,),
    pair_columns=(COHESION_COLUMN,)))


# Rumpf's estimate of the tensile strength of a random packing of spheres of diameter d whose contacts each
# hold a pull-off force F: sigma_t = phi_s Z F / (pi d^2), with these solid fraction and coordination number
RUMPF_SOLID_FRACTION = 0.6
RUMPF_COORDINATION = 6.0


def hertz_pull_off_force(k: float, e_star: float, r_star: float) -> float:
    """The pull-off force [N] of SJKR (k [J/m^3]) beside the Hertz spring, small-overlap form (docs/effects/sjkr.md):
    F = (2 pi / 3) R* k delta*, delta* = (pi k sqrt(R*) / E*)^2, i.e. (2 pi^3 / 3) R*^2 k^3 / E*^2
    (E* [Pa] the effective modulus, R* [m] the effective radius)."""
    return 2.0 * math.pi ** 3 / 3.0 * r_star ** 2 * k ** 3 / e_star ** 2


def sjkr_area(variant: str, delta: float, r1: float, r2: float | None) -> float:
    """The contact area A [m^2] of ``variant`` ("sjkr" or "sjkr2", their ``_reduce_off`` forms alike) at overlap
    ``delta`` [m] of spheres r1, r2 [m] (r2 None: a sphere on a wall or a triangle): the module docstring's
    formulas, in float64 on the host."""
    if SJKR_AREA_OF[variant] == "sjkr":
        if r2 is None:
            return math.pi * delta * (2.0 * r1 - delta)
        d = r1 + r2 - delta
        return math.pi / 4.0 * delta * (2.0 * (r1 + r2) - delta) * (2.0 * r1 - delta) * (2.0 * r2 - delta) / d ** 2
    if r2 is None:
        return 2.0 * math.pi * r1 * delta
    return 4.0 * math.pi * (r1 * r2 / (r1 + r2)) * delta


def resting_overlap(variant: str, k: float, e_star: float, r1: float, r2: float | None = None) -> float:
    """The overlap [m] at which SJKR's attraction k A(delta) (:func:`sjkr_area`; k [J/m^3]) balances the Hertz
    spring (4/3) E* sqrt(R*) delta^(3/2) (E* [Pa]; R* = r1 r2 / (r1 + r2), r1 against a wall): where two bodies
    touching with no load come to rest. For small overlaps of equal spheres under ``sjkr``, delta / r =
    2 (3 pi k / (4 E*))^2, independent of r (docs/effects/sjkr.md, "At rest"). Bisection in float64 on (0, the
    smaller radius]; the smaller radius itself if the attraction is larger all the way there."""
    r_star = r1 if r2 is None else r1 * r2 / (r1 + r2)
    if k <= 0.0:
        return 0.0
    top = r1 if r2 is None else min(r1, r2)

    def net(delta):  # > 0: Hertz wins (repulsive)
        return 4.0 / 3.0 * e_star * math.sqrt(r_star) * delta ** 1.5 - k * sjkr_area(variant, delta, r1, r2)

    if net(top) <= 0.0:
        return top
    low, high = 0.0, top
    for _ in range(200):
        mid = 0.5 * (low + high)
        if net(mid) > 0.0:
            high = mid
        else:
            low = mid
        if high - low <= 1e-15 * top:
            break
    return 0.5 * (low + high)


def energy_density_for_tensile_strength(sigma_t: float, e_star: float, radius: float) -> float:
    """The SJKR energy density k [J/m^3] that gives a packing of equal spheres of ``radius`` [m] (R* = r/2)
    beside the Hertz spring (E* [Pa]) the tensile strength ``sigma_t`` [Pa] by Rumpf's estimate
    (:data:`RUMPF_SOLID_FRACTION`, :data:`RUMPF_COORDINATION`): the inverse of :func:`hertz_pull_off_force`
    at F = sigma_t pi d^2 / (phi_s Z). An order-of-magnitude rule (the search or the fit corrects it)."""
    force = sigma_t * math.pi * (2.0 * radius) ** 2 / (RUMPF_SOLID_FRACTION * RUMPF_COORDINATION)
    r_star = 0.5 * radius
    return (3.0 * force * e_star ** 2 / (2.0 * math.pi ** 3 * r_star ** 2)) ** (1.0 / 3.0)
