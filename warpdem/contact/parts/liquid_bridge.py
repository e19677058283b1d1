"""Cohesion part ``liquid_bridge``: a pendular liquid bridge between two spheres, capillary plus
viscous, as LIGGGHTS 3.8 ``cohesion easo/capillary/viscous`` (docs/effects/liquid_bridge.md).

The bridge forms when the spheres touch and acts, also once they are apart, until the gap s
passes the rupture distance (Lian et al. 1993)

    s_rup = (1 + theta/2) V^(1/3)   [m],

when it breaks for good (until the spheres touch again). Its state, present (1) or broken (0),
is the history lane ``liquid_bridge``, kept while the pair is apart (``HistoryField.kept_apart``).

Bridge volume [m^3] from the liquid content c (a fraction of each particle's volume, LIGGGHTS'
``surfaceLiquidContentInitial`` as its code uses it), each sphere giving the share of its film
that the other one's cap covers:

    V = 1/2 V_a (1 - sqrt(1 - r_b^2/(r_a + r_b)^2)) + 1/2 V_b (1 - sqrt(1 - r_a^2/(r_a + r_b)^2)),
    V_i = 4/3 pi r_i^3 c.

Capillary attraction [N] (Soulie et al. 2006, eqs. 13-14, the formula LIGGGHTS' code uses), with
R_2 = max(r_a, r_b), V* = V / R_2^3 and the gap s = max(0, -overlap):

    F_cap = pi gamma sqrt(r_a r_b) (exp(A s/R_2 + B) + C),
    A = -1.1 V*^-0.53,  B = (-0.148 ln V* - 0.96) theta^2 - 0.0082 ln V* + 0.48,
    C = 0.0018 ln V* + 0.078.

Viscous (lubrication) normal force [N] on body a along n (Pitois et al. 2000; Nase et al. in
Shi & McCarthy 2008, eq. 40), v_n = v_rel . n (< 0 approaching, the force then repulsive):

    F_visc = -6 pi mu_f R*^2 v_n / max(s, s_min),  s_min = min_gap_ratio R*   (s = 0 in contact).

Sphere-sphere pairs only: a wall or a tool (``ContactGeometry.radius_b == 0``) gets no bridge, as
LIGGGHTS refuses this model on walls. Not modelled: the liquid transfer when a bridge breaks
(LIGGGHTS moves liquid between the particles; here every bridge has the volume of the initial
content) and LIGGGHTS' viscous tangential force.
"""

import math

import warp as wp

from ...kernels.contact_laws import ContactAccum, ContactGeometry, PairTable
from ..part import ContactPart, HistoryField, PairColumn, PairProperty, Setting
from ..registry import register

CONTACT_ANGLE = PairProperty("contact_angle", "rad", "liquid-solid contact angle theta of the liquid bridge",
                             default=0.0, minimum=0.0, maximum=math.pi)
CONTACT_ANGLE_COLUMN = PairColumn("contact_angle", "rad", lambda a, b, p: p["contact_angle"])
SURFACE_TENSION = Setting("surface_tension", 0.072, "N/m", "surface tension gamma of the bridge liquid",
                          symbol="gamma")
FLUID_VISCOSITY = Setting("fluid_viscosity", 1.0e-3, "Pa s", "dynamic viscosity mu_f of the bridge liquid",
                          symbol="mu_f")
LIQUID_CONTENT = Setting("liquid_content", 0.01, "-",
                         "liquid volume on a particle over its volume (LIGGGHTS surfaceLiquidContentInitial)",
                         maximum=1.0, symbol="c")
MIN_GAP_RATIO = Setting("min_gap_ratio", 0.01, "-",
                        "smallest gap of the viscous force over R* (LIGGGHTS minSeparationDistanceRatio)",
                        minimum=1.0e-6, symbol="s_min/R*")
BRIDGE = HistoryField("liquid_bridge", 1, "-", odd=False, kept_apart=True)

SMALLEST_VOLUME = 1.0e-17
"""Bridges of less liquid [m^3] exert no force (LIGGGHTS' threshold, 1e-14 in its units of 1e-3 m^3)."""


def bridge_volume(ra: float, rb: float, content: float) -> float:
    """Bridge volume V [m^3] of spheres of radii ra, rb [m] with the liquid content ``content`` [-] (host)."""
    s = ra + rb
    va = 4.0 / 3.0 * math.pi * ra ** 3 * content
    vb = 4.0 / 3.0 * math.pi * rb ** 3 * content
    return 0.5 * va * (1.0 - math.sqrt(1.0 - rb * rb / (s * s))) + 0.5 * vb * (1.0 - math.sqrt(1.0 - ra * ra / (s * s)))


def rupture_distance(volume: float, theta: float) -> float:
    """s_rup = (1 + theta/2) V^(1/3) [m] (Lian et al. 1993)."""
    return (1.0 + 0.5 * theta) * volume ** (1.0 / 3.0)


def reach(pair_values: dict, settings: dict, radius_max: float) -> float:
    """The largest rupture distance [m] of a material pair: V grows with each radius, so both at radius_max."""
    volume = bridge_volume(radius_max, radius_max, settings[LIQUID_CONTENT.name])
    return rupture_distance(volume, pair_values[CONTACT_ANGLE.name])


def critical_time(model, settings: dict) -> tuple[float, str]:
    """The viscous force is a dashpot c = 6 pi mu_f R*^2 / s_min = 6 pi mu_f R* / min_gap_ratio on the relative
    motion of mass m*; explicit integration needs dt < 2 m*/c = (m*/R*) min_gap_ratio / (3 pi mu_f). The least
    m*/R* of any pair is the least m/r of a particle (a mediant: m*/R* = (1/r_a + 1/r_b)/(1/m_a + 1/m_b))."""
    mu, ratio = settings[FLUID_VISCOSITY.name], settings[MIN_GAP_RATIO.name]
    host = model.host
    if mu <= 0 or len(host["radius"]) == 0:
        return math.inf, ""
    m_over_r = float((host["mass"] / host["radius"]).min())
    t = m_over_r * ratio / (3.0 * math.pi * mu)
    return t, (f"liquid-bridge viscous bound 2 m*/c = (m/r) min_gap_ratio / (3 pi mu_f) with m/r = {m_over_r:g} kg/m, "
               f"mu_f = {mu:g} Pa s, min_gap_ratio = {ratio:g}")


_DEFINED = {}


def _functions(layout):
    """The contact and apart stages, defined once per Warp module (both stages share the helpers)."""
    key = id(layout.module)
    if key not in _DEFINED:
        _DEFINED[key] = _define_functions(layout)
    return _DEFINED[key]


def _define_functions(layout):
    theta_col = layout.columns[CONTACT_ANGLE_COLUMN.name]
    gamma_at, mu_at, content_at, ratio_at = (layout.settings[s.name] for s in (
        SURFACE_TENSION, FLUID_VISCOSITY, LIQUID_CONTENT, MIN_GAP_RATIO))
    lane = layout.history[BRIDGE.name]

    @wp.func(module=layout.module)
    def bridge_force(settings: layout.settings_type, table: PairTable, pair: int, g: ContactGeometry,
                     ra: float, rb: float, volume: float, theta: float):
        """Capillary plus viscous force on a along n [N] (< 0 attractive) of a bridge of ``volume`` [m^3]."""
        gap = wp.max(-g.overlap, 0.0)
        big = wp.max(ra, rb)
        log_v = wp.log(volume / (big * big * big))  # ln V*
        exponent = (-0.148 * log_v - 0.96) * theta * theta - 0.0082 * log_v + 0.48  # B
        if gap > 0.0:
            exponent = exponent - 1.1 * wp.exp(-0.53 * log_v) * gap / big  # + A s / R_2, A = -1.1 V*^-0.53
        capillary = wp.pi * settings[gamma_at] * wp.sqrt(ra * rb) * (wp.exp(exponent) + 0.0018 * log_v + 0.078)
        r_eff = g.radius_eff
        viscous = -6.0 * wp.pi * settings[mu_at] * r_eff * r_eff * wp.dot(g.v_rel, g.n) / wp.max(
            gap, settings[ratio_at] * r_eff)
        return viscous - capillary

    @wp.func(module=layout.module)
    def volume_of(settings: layout.settings_type, ra: float, rb: float):
        """Bridge volume [m^3] (module docstring)."""
        s = ra + rb
        film = 4.0 / 3.0 * wp.pi * settings[content_at]
        return 0.5 * film * (ra * ra * ra * (1.0 - wp.sqrt(1.0 - rb * rb / (s * s)))
                             + rb * rb * rb * (1.0 - wp.sqrt(1.0 - ra * ra / (s * s))))

    @wp.func(module=layout.module)
    def liquid_bridge(settings: layout.settings_type, table: PairTable, pair: int, g: ContactGeometry,
                      acc: ContactAccum, history: layout.history_type):
        """In contact: the bridge forms (sphere pairs only) and pulls with its force at zero gap."""
        a = acc
        h = history
        if g.radius_b > 0.0:
            h[lane] = 1.0
            ra = g.radius_a
            rb = g.radius_b
            volume = volume_of(settings, ra, rb)
            if volume >= SMALLEST_VOLUME:
                a.normal_force = a.normal_force + bridge_force(settings, table, pair, g, ra, rb, volume,
                                                               table.values[pair, theta_col])
        a.friction_normal = wp.abs(a.normal_force)  # the cap sees the bridge (LIGGGHTS: tangential_reduce)
        return a, h

    @wp.func(module=layout.module)
    def liquid_bridge_apart(settings: layout.settings_type, table: PairTable, pair: int, g: ContactGeometry,
                            acc: ContactAccum, history: layout.history_type):
        """Apart (gap -overlap > 0): a present bridge acts up to s_rup and breaks beyond it."""
        a = acc
        h = history
        if h[lane] == 1.0:
            ra = g.radius_a
            rb = g.radius_b
            volume = volume_of(settings, ra, rb)
            theta = table.values[pair, theta_col]
            stretch = 1.0 + 0.5 * theta
            gap = -g.overlap
            if gap * gap * gap < stretch * stretch * stretch * volume:  # s < s_rup = (1 + theta/2) V^(1/3)
                if volume >= SMALLEST_VOLUME:
                    a.normal_force = a.normal_force + bridge_force(settings, table, pair, g, ra, rb, volume, theta)
            else:
                h[lane] = 0.0
        return a, h

    return liquid_bridge, liquid_bridge_apart


def define(layout):
    return _functions(layout)[0]


def define_apart(layout):
    return _functions(layout)[1]


PART = register(ContactPart(
    kind="cohesion", name="liquid_bridge", aliases=("easo", "easo_capillary_viscous", "easo/capillary/viscous"),
    doc="liquid bridge, capillary (Soulie 2006) + viscous (6 pi mu R*^2 v_n/s), rupture at (1 + theta/2) V^(1/3) "
        "(LIGGGHTS easo/capillary/viscous)",
    define=define, define_apart=define_apart, reach=reach, critical_time=critical_time,
    pair_properties=(CONTACT_ANGLE,), pair_columns=(CONTACT_ANGLE_COLUMN,),
    settings=(SURFACE_TENSION, FLUID_VISCOSITY, LIQUID_CONTENT, MIN_GAP_RATIO), history=(BRIDGE,)))
