"""The composed contact law of one part set: its compile-time layout and its Warp function.

A :class:`PartSet` is the chosen parts in the order of their kinds. From their declarations it
lays out the pair-table columns, the run-time settings vector and the per-contact history record
(each part's lanes at fixed offsets), and :func:`define_contact_pair` builds ``contact_pair``:

    force_a, torque_a, torque_b, history = contact_pair(settings, table, pair, geometry, history)

calling the normal part, the parts that add to the normal force, then (after the normal force and
the friction cap are set) the tangential part, then rolling resistance. Only the code of the
chosen parts is compiled (one Warp module per part set, :mod:`warpdem.kernels.contact_kernels`).

A part set with parts that also act while two spheres are apart (``ContactPart.define_apart``,
e.g. a liquid bridge) has a second function, :func:`define_contact_apart`, of the same signature,
for the sphere pairs of the neighbour list that do not touch: it keeps the history lanes declared
``kept_apart`` (the others are zeroed, as for any pair apart) and calls only those parts' apart
stages. Part sets without such parts have no apart function, and their kernels are unchanged.
"""


from dataclasses import dataclass
from functools import cached_property

import numpy as np
import warp as wp

from ..kernels.contact_laws import ContactAccum, ContactGeometry, PairTable
from . import registry
from .part import ContactPart, PartLayout

__all__ = ["PartSet", "define_contact_pair", "define_contact_apart"]


@dataclass(frozen=True)
class PartSet:
    """The chosen parts, by kind in the law's order (a kind may have none, or several if multiple).

    Attributes:
        names: ``((kind, (part names...)), ...)`` for every kind of :data:`registry.KINDS`.
    """

    names: tuple

    @classmethod
    def of(cls, choices: dict[str, tuple[str, ...]]) -> "PartSet":
        """From {kind: (part names)} (registered names; missing kinds take none)."""
        return cls(tuple((k.name, tuple(choices.get(k.name, ()))) for k in registry.KINDS))

    @cached_property
    def parts(self) -> tuple[ContactPart, ...]:
        """The chosen parts in the order they run."""
        return tuple(registry.part(kind, name) for kind, names in self.names for name in names)

    def of_kind(self, kind: str) -> tuple[ContactPart, ...]:
        return tuple(p for p in self.parts if p.kind == kind)

    @property
    def key(self) -> str:
        """Identifier of the part set (module names, caches): ``hertz.none.history.epsd``."""
        return ".".join("+".join(names) or registry.NONE for _, names in self.names)

    @cached_property
    def columns(self) -> tuple:
        """Pair-table columns (PairColumn), each once, in the order the parts declare them."""
        out = {}
        for p in self.parts:
            for c in p.pair_columns:
                out.setdefault(c.name, c)
        return tuple(out.values())

    @cached_property
    def pair_properties(self) -> tuple:
        """The pair properties (PairProperty) the chosen parts read, each once."""
        out = {}
        for p in self.parts:
            for prop in p.pair_properties:
                out.setdefault(prop.name, prop)
        return tuple(out.values())

    @cached_property
    def settings(self) -> tuple:
        """Run-time settings (Setting) of the chosen parts, in order."""
        return tuple(s for p in self.parts for s in p.settings)

    @cached_property
    def history(self) -> tuple:
        """(field, first lane) of every history field of the chosen parts, in order."""
        out, lane = [], 0
        for p in self.parts:
            for f in p.history:
                out.append((f, lane))
                lane += f.size
        return tuple(out)

    @property
    def history_size(self) -> int:
        """Floats of history per contact (0: the law keeps none)."""
        return sum(f.size for f, _ in self.history)

    @cached_property
    def history_type(self):
        """Warp type of a contact's history record (a float vector; one unused lane if no part keeps history)."""
        return _float_vector(max(1, self.history_size))

    @cached_property
    def settings_type(self):
        """Warp type of the settings vector (one unused entry if no part has settings)."""
        return _float_vector(max(1, len(self.settings)))

    @property
    def acts_apart(self) -> bool:
        """Some chosen part also acts while two spheres are apart (``ContactPart.define_apart``)."""
        return any(p.define_apart is not None for p in self.parts)

    @property
    def apart_needs_record(self) -> bool:
        """Every apart stage acts only on pairs with a non-zero record (``ContactPart.apart_needs_record``)."""
        return all(p.apart_needs_record for p in self.parts if p.define_apart is not None)

    def history_kept_apart(self) -> np.ndarray:
        """Per lane: 1 where the record is kept while a sphere pair is apart (``HistoryField.kept_apart``), 0 else."""
        keep = np.zeros(max(1, self.history_size), dtype=np.float32)
        for f, lane in self.history:
            if f.kept_apart:
                keep[lane:lane + f.size] = 1.0
        return keep

    def reach(self, pair_table, settings: dict, radius_max: float) -> tuple[float, str]:
        """The largest gap [m] at which a chosen part acts between two spheres (0 if none acts apart), over
        every material pair of ``pair_table`` (warpdem.contact.materials.PairTable), and which part and pair
        set it. ``settings``: the run-time settings by name (defaults where missing)."""
        values = {s.name: float(settings.get(s.name, s.default)) for s in self.settings}
        names = [p.name for p in self.pair_properties]
        best, how = 0.0, ""
        count = len(pair_table.materials)
        for p in self.parts:
            if p.reach is None:
                continue
            for a in range(count):
                for b in range(a, count):
                    gap = float(p.reach(pair_table.pair_values(a, b, names), values, float(radius_max)))
                    if gap > best:
                        best = gap
                        how = (f"{p.kind} part '{p.name}' between '{pair_table.materials[a].name}' and "
                               f"'{pair_table.materials[b].name}'")
        return best, how

    def history_sign(self) -> np.ndarray:
        """Per lane: -1 where the quantity changes sign when bodies a and b swap (odd), +1 else."""
        sign = np.ones(max(1, self.history_size), dtype=np.float32)
        for f, lane in self.history:
            if f.odd:
                sign[lane:lane + f.size] = -1.0
        return sign

    def settings_vector(self, values: dict[str, float]):
        """The settings vector for these values (defaults where missing)."""
        v = self.settings_type()
        for k, s in enumerate(self.settings):
            v[k] = float(values.get(s.name, s.default))
        return v

    def layout(self, module) -> PartLayout:
        return PartLayout(
            module=module,
            columns={c.name: k for k, c in enumerate(self.columns)},
            settings={s.name: k for k, s in enumerate(self.settings)},
            history={f.name: lane for f, lane in self.history},
            settings_type=self.settings_type,
            history_type=self.history_type,
            kinds={kind: names for kind, names in self.names},
        )

    def describe(self) -> dict:
        """Columns, settings and history lanes, for reports."""
        return {
            "parts": {kind: list(names) for kind, names in self.names},
            "pair_columns": [f"{c.name} [{c.unit}]" for c in self.columns],
            "settings": [f"{s.name} [{s.unit}]" for s in self.settings],
            "history": [f"{f.name}[{lane}:{lane + f.size}] [{f.unit}]" for f, lane in self.history],
        }


_VECTORS = {}


def _float_vector(length: int):
    if length == 3:
        return wp.vec3
    if length not in _VECTORS:
        _VECTORS[length] = wp.types.vector(length=length, dtype=float)
    return _VECTORS[length]


def _chain(functions, module, name: str, layout):
    """One Warp function calling ``functions`` (all of the part signature) in order; None if empty."""
    if not functions:
        return None
    first, rest = functions[0], _chain(functions[1:], module, name + "_next", layout)
    if rest is None:
        return first

    def both(settings: layout.settings_type, table: PairTable, pair: int, g: ContactGeometry, acc: ContactAccum,
             history: layout.history_type):
        a, h = first(settings, table, pair, g, acc, history)
        return rest(settings, table, pair, g, a, h)

    return wp.func(both, name=name, module=module)


def define_contact_pair(part_set: PartSet, module) -> wp.Function:
    """The composed contact law of ``part_set`` as a Warp function registered in ``module``."""
    layout = part_set.layout(module)
    stage = {k.name: _chain([p.define(layout) for p in part_set.of_kind(k.name)], module, f"{k.name}_parts", layout)
             for k in registry.KINDS}
    normal, cohesion, tangential, rolling = (stage[k] for k in ("normal", "cohesion", "tangential", "rolling"))
    if normal is None:
        raise ValueError("a contact law needs a normal part")
    has_cohesion, has_tangential, has_rolling = cohesion is not None, tangential is not None, rolling is not None
    # (wp.static branches compile only the stages that exist; absent stages are never called)
    cohesion = cohesion or normal
    tangential = tangential or normal
    rolling = rolling or normal

    @wp.func(module=module)
    def contact_pair(settings: layout.settings_type, table: PairTable, pair: int, g: ContactGeometry,
                     history: layout.history_type):
        """One contact seen from body a (kernels.contact_laws): the total force on a [N], the torques on
        a and b about their centres [N m] and the contact's new history record."""
        acc = ContactAccum()
        acc, h = normal(settings, table, pair, g, acc, history)
        # the normal force that caps friction and rolling resistance: the normal part's; a cohesion part that
        # reduces it (LIGGGHTS' tangential_reduce on: sjkr, sjkr2, liquid_bridge) sets |F_n| after its own term
        acc.friction_normal = wp.abs(acc.normal_force)
        if wp.static(has_cohesion):
            acc, h = cohesion(settings, table, pair, g, acc, h)
        acc.force = acc.normal_force * g.n
        if wp.static(has_tangential):
            acc, h = tangential(settings, table, pair, g, acc, h)
            acc.force = acc.force + acc.tangential_force
        # torque of the tangential force about each centre: r_a = -arm_a n, r_b = +arm_b n
        n_cross_ft = wp.cross(g.n, acc.tangential_force)
        acc.torque_a = -g.arm_a * n_cross_ft
        acc.torque_b = -g.arm_b * n_cross_ft
        if wp.static(has_rolling):
            acc, h = rolling(settings, table, pair, g, acc, h)
        return acc.force, acc.torque_a, acc.torque_b, h

    return contact_pair


def define_contact_apart(part_set: PartSet, module) -> wp.Function | None:
    """The law of ``part_set`` for two spheres apart (a Warp function in ``module``), or None if no chosen
    part acts apart. Same signature and results as ``contact_pair``; ``g.overlap`` is minus the gap [m].
    Only the apart stages (``ContactPart.define_apart``) run, in the order of their kinds, on the record
    with the lanes not declared ``kept_apart`` zeroed; the force on a is the normal force they leave
    along n plus their tangential force, and the torques are theirs."""
    if not part_set.acts_apart:
        return None
    layout = part_set.layout(module)
    stage = _chain([p.define_apart(layout) for p in part_set.parts if p.define_apart is not None], module,
                   "apart_parts", layout)
    keep = layout.history_type(*part_set.history_kept_apart().tolist())

    @wp.func(module=module)
    def contact_apart(settings: layout.settings_type, table: PairTable, pair: int, g: ContactGeometry,
                      history: layout.history_type):
        """Two spheres apart, seen from body a: the force on a [N], the torques on a and b [N m] and the
        pair's new history record (the lanes kept while apart, as the apart stages leave them)."""
        acc = ContactAccum()
        acc, h = stage(settings, table, pair, g, acc, wp.cw_mul(history, keep))
        acc.force = acc.normal_force * g.n + acc.tangential_force
        return acc.force, acc.torque_a, acc.torque_b, h

    return contact_apart
