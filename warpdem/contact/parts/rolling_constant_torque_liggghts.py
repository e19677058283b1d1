"""Rolling part ``constant_torque_liggghts``: LIGGGHTS' own ``rolling_friction cdt`` (LIGGGHTS-PUBLIC
src/rolling_model_cdt.h, read 2026-12-24), for data made with it. It differs from ``constant_torque`` (type A as
../shared/PHYSICS.md gives it) in three ways:

- the torque's direction is the whole relative spin w_rel = w_a - w_b, normalised, and only then is its component
  along n (the twist) removed: tau = -mu_r F_e R* (w_rel - (w_rel . n) n) / |w_rel|, so a contact that twists as
  well as rolls gets less than mu_r F_e R* (``constant_torque``: the full mu_r |F_n| R* against the rolling part);
- F_e is the normal spring's elastic force (LIGGGHTS' k_n delta), without the normal dashpot or cohesion;
- no cap: the torque may reverse the relative spin within a step (it then flips sign from step to step).

One common arm R* (r against a wall or a tool), equal and opposite on the two bodies, as ``constant_torque``. On the
CI blade with LIGGGHTS' cdt mu_r 0.2, warpdem's ``constant_torque`` gave 1.055 x LIGGGHTS' draught on the same 96
start states (tools/BENCHMARKS.md, 2026-12-24)."""

import warp as wp

from ...kernels.contact_laws import ContactAccum, ContactGeometry, PairTable
from ..part import ContactPart
from ..registry import register
from .rolling_constant_torque import ROLLING_FRICTION, ROLLING_FRICTION_COLUMN


def define(layout):
    mu_col = layout.columns[ROLLING_FRICTION_COLUMN.name]

    @wp.func(module=layout.module)
    def rolling_constant_torque_liggghts(settings: layout.settings_type, table: PairTable, pair: int,
                                         g: ContactGeometry, acc: ContactAccum, history: layout.history_type):
        a = acc
        w = wp.length(g.omega_rel)
        if w > 0.0:
            omega_roll = g.omega_rel - wp.dot(g.omega_rel, g.n) * g.n
            torque = (table.values[pair, mu_col] * a.normal_elastic * g.radius_eff / w) * omega_roll
            a.torque_a = a.torque_a - torque
            a.torque_b = a.torque_b + torque
        return a, history

    return rolling_constant_torque_liggghts


PART = register(ContactPart(
    kind="rolling", name="constant_torque_liggghts", aliases=("cdt_liggghts",),
    doc="LIGGGHTS' cdt: mu_r F_elastic R* against the whole relative spin, its twist removed after; no cap",
    define=define, pair_properties=(ROLLING_FRICTION,), pair_columns=(ROLLING_FRICTION_COLUMN,)))
