"""Rolling part ``constant_torque`` (type A, EDEM; ../shared/PHYSICS.md, "Rolling resistance"; LIGGGHTS' ``cdt``
differs from it in three ways and is ``constant_torque_liggghts``): a torque of magnitude mu_r |F_n| R* against the
rolling part of the relative spin, equal and opposite on the two bodies (one common arm R*; r against a wall or a
tool). It never reverses the relative spin within one step: the torque is capped at I_c |omega_r| / dt, with I_c the
centroidal moments of the two bodies in series (the inertia the torque turns: Delta omega_r =
tau dt (1/I_a + 1/I_b)), so that a spin comes to rest instead of flipping sign every step."""

import warp as wp

from ...kernels.contact_laws import ContactAccum, ContactGeometry, PairTable
from ..part import ContactPart, PairColumn, PairProperty
from ..registry import register

ROLLING_FRICTION = PairProperty("rolling_friction", "-", "rolling friction coefficient mu_r", default=0.0)
ROLLING_FRICTION_COLUMN = PairColumn("rolling_friction", "-", lambda a, b, p: p["rolling_friction"])


def define(layout):
    mu_col = layout.columns[ROLLING_FRICTION_COLUMN.name]

    @wp.func(module=layout.module)
    def rolling_constant_torque(settings: layout.settings_type, table: PairTable, pair: int, g: ContactGeometry,
                                acc: ContactAccum, history: layout.history_type):
        a = acc
        omega_roll = g.omega_rel - wp.dot(g.omega_rel, g.n) * g.n
        w = wp.length(omega_roll)
        if w > 0.0:
            arm = g.radius_eff
            magnitude = table.values[pair, mu_col] * a.friction_normal * arm
            # never reverse the relative spin within one step
            magnitude = wp.min(magnitude, g.spin_inertia * w / g.dt)
            torque = magnitude * (omega_roll / w)
            a.torque_a = a.torque_a - torque
            a.torque_b = a.torque_b + torque
        return a, history

    return rolling_constant_torque


PART = register(ContactPart(
    kind="rolling", name="constant_torque", aliases=("type_a", "a", "cdt"),
    doc="type A: constant torque mu_r |F_n| R* against the rolling spin (EDEM)",
    define=define, pair_properties=(ROLLING_FRICTION,), pair_columns=(ROLLING_FRICTION_COLUMN,)))
