"""Bonded-particle soil: parallel bonds that form, carry load and break (../shared/PHYSICS.md, "Bonded particles").

The model is Potyondy & Cundall's (2004) parallel bond, EDEM's "Hertz-Mindlin with bonding":
bonds are made between particles whose surface gap is below a bonding gap at a chosen
moment; a bond of radius R_B = lambda min(R_1, R_2), area A = pi R_B^2, I = pi R_B^4 / 4 and
J = pi R_B^4 / 2 carries incremental normal and shear forces and twisting and bending
moments (stiffness per area S_n, S_t [Pa/m]) and breaks for good when
sigma_max = -F_n/A + |M_t| R_B / I >= sigma_c or tau_max = |F_t|/A + |M_n| R_B / J >= tau_c.
The ordinary contact law still acts where a bonded pair overlaps. ::

    bonds = Bonds(BondParameters(normal_stiffness=5e7, shear_stiffness=5e7,
                                 normal_strength=3e6, shear_strength=3e6), gap=1e-3)
    sim = Simulation(model, dt=2e-5, interactions=[bonds])
    sim.step(20000)                  # settle
    bonds.create(sim)                # bond pairs closer than 1 mm (or: Bonds(..., create_at_step=20000))
    sim.step(50000)
    bonds.report()["intact_fraction"], bonds.history()

Per-run bond state lives in ``sim.state.extra`` (names ``bond_*``), so it is checkpointed
and rolled back with the rest of the state. The kernels are in :mod:`warpdem.kernels.bonds`.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import warp as wp

from ..engine.guards import SimulationError, TimeStepError
from ..kernels.bonds import (
    BOND_STATUS_CREATED,
    BOND_STATUS_NEEDED,
    BOND_STATUS_SIZE,
    BondTable,
    add_bond_slots,
    bond_forces,
    bond_slot_forces,
    bonding_due,
    create_bonds,
)
from ..kernels.cell_grid import STATUS_BUCKET_OVERFLOW
from ..engine.launches import thread_count
from ..engine.neighbor_search import CellGrid
from .bond_parameters import BondParameters, bond_critical_time
from .bond_report import _ODD_SLOT_ARRAYS, _SLOT_ARRAYS, _SLOT_VALUES, BOND_STATES, BondReports

__all__ = ["BondParameters", "Bonds", "BOND_STATES", "bond_critical_time"]



class Bonds(BondReports):
    """Parallel bonds between particles, an :class:`~warpdem.engine.simulation.Interaction`.

    Args:
        parameters: One :class:`BondParameters` for every pair of particle materials, or a
            dict {(material_a, material_b): BondParameters} (materials by name, object or
            index); pairs not listed never bond.
        gap: Bonding gap [m] >= 0: pairs whose surface gap is below it are bonded.
        create_at_step: Make the bonds on the device at this step (no host synchronisation).
        create_at_time: The same at this simulated time [s] (the first step at or after it).
        capacity: Bond slots per particle (grown as needed by :meth:`create`; fixed for a
            scheduled creation, which stops the run with an error if it is too small).
        seed: Seed of the strength draws (used where a spread is set).

    Bonds can also be made between steps with :meth:`create` or :meth:`create_after_settling`.
    """

    name = "bonds"

    def __init__(self, parameters: BondParameters | dict, *, gap: float = 0.0, create_at_step: int | None = None,
                 create_at_time: float | None = None, capacity: int = 12, seed: int = 0):
        if isinstance(parameters, BondParameters):
            self._by_pair = None
            self.parameters = parameters
        elif isinstance(parameters, dict) and parameters:
            for key, value in parameters.items():
                if not (isinstance(key, tuple) and len(key) == 2 and isinstance(value, BondParameters)):
                    raise ValueError(f"bond parameters entry {key!r}: {value!r} must map a material pair (a, b) "
                                     "to a BondParameters")
            self._by_pair = dict(parameters)
            self.parameters = None
        else:
            raise ValueError(f"bond parameters {parameters!r} must be a BondParameters or a non-empty dict "
                             "{(material_a, material_b): BondParameters}")
        self.gap = _check_gap(gap)
        if create_at_step is not None and create_at_time is not None:
            raise ValueError(f"give create_at_step ({create_at_step}) or create_at_time ({create_at_time}), not both")
        if create_at_step is not None and not (isinstance(create_at_step, (int, np.integer)) and create_at_step >= 0):
            raise ValueError(f"create_at_step = {create_at_step!r} must be an integer >= 0")
        if create_at_time is not None and not (math.isfinite(create_at_time) and create_at_time >= 0):
            raise ValueError(f"create_at_time = {create_at_time!r} s must be a finite time >= 0")
        if not (isinstance(capacity, (int, np.integer)) and capacity >= 1):
            raise ValueError(f"bond capacity = {capacity!r} must be an integer >= 1")
        self.create_at_step = create_at_step
        self.create_at_time = create_at_time
        self.capacity = int(capacity)
        self.seed = int(seed)
        self.critical_time = math.inf
        self._sim = None
        self._creation_step = None
        self._coordination_checked = False

    # Interaction protocol ----------------------------------------------------------
    def bind(self, sim) -> None:
        """Build the pair table, check the time step, allocate the bond slots in ``sim.state.extra``."""
        if self._sim is not None and self._sim is not sim:
            raise ValueError("this Bonds object is already bound to another Simulation: make one per run")
        self._sim = sim
        model = sim.model
        if model.world_count > 1:
            raise ValueError(f"bonds in a model of {model.world_count} batched worlds are not supported yet: "
                             "run bonded beds one world a simulation")
        self._pairs = self._resolve_pairs(model)
        self.table = self._table_struct(model)
        self.critical_time, self._critical_basis = self._pair_critical_time(model, coordination=1)
        self._check_time_step(sim, self.critical_time, self._critical_basis, refuse=True)
        n = model.particle_count
        extra = sim.state.extra
        extra["bond_count"] = wp.zeros(n, dtype=wp.int32, device=sim.device)
        for name, dtype in _SLOT_ARRAYS.items():
            extra[name] = wp.zeros((self.capacity, n), dtype=dtype, device=sim.device)
        extra["bond_status"] = wp.zeros(BOND_STATUS_SIZE, dtype=wp.int32, device=sim.device)
        self._due = wp.zeros(1, dtype=wp.int32, device=sim.device)
        self._allocate_slot_loads(sim)
        # the bonding search's cell grid (allocated here: a scheduled creation runs inside the captured loop)
        self._grid = CellGrid(n, 2.0 * model.particle_radius_max + self.gap, sim.device, extent=sim.lists.grid_extent)
        if self.create_at_time is not None:
            self._creation_step = int(math.ceil(self.create_at_time / sim.dt - 1e-9))
        else:
            self._creation_step = self.create_at_step

    def apply(self, sim) -> None:
        """Scheduled bonding (decided on the device), then the bond forces and moments."""
        s, m = sim.state, sim.model
        x = s.extra
        if self._creation_step is not None:
            wp.launch(bonding_due, dim=1, device=sim.device,
                      inputs=[s.counters, self._creation_step, x["bond_status"]], outputs=[self._due])
            wp.capture_if(self._due, on_true=lambda: self._launch_create(sim, self.gap, count_only=False))
        slot_inputs = [
            self.table, m.particle_radius, m.particle_material, sim.dt,
            s.particle_position, s.particle_velocity, s.particle_angular_velocity, s.counters,
            x["bond_count"], x["bond_partner"], x["bond_normal_strength"], x["bond_shear_strength"],
        ]
        slot_state = [x["bond_state"], x["bond_failure_step"], x["bond_failure_position"],
                      x["bond_normal_force"], x["bond_shear_force"], x["bond_twist_moment"], x["bond_bend_moment"]]
        if sim.contact_path == "slot":  # a thread per bond slot, as the contacts (a GPU and a small bed)
            loads = self._loads
            wp.launch(bond_slot_forces, dim=x["bond_partner"].shape, device=sim.device, inputs=slot_inputs,
                      outputs=[*slot_state, *loads, x["bond_status"]])
            wp.launch(add_bond_slots, dim=m.particle_count, device=sim.device,
                      inputs=[x["bond_count"], *loads], outputs=[s.particle_force, s.particle_torque])
        else:
            per = sim.particles_per_thread
            wp.launch(bond_forces, dim=thread_count(m.particle_count, per), device=sim.device,
                      inputs=[per, *slot_inputs],
                      outputs=[*slot_state, s.particle_force, s.particle_torque, x["bond_status"]])

    def _allocate_slot_loads(self, sim) -> None:
        """Scratch of the thread-per-slot path: each slot's force [N] and torque [N m] on its particle
        (allocated between steps, never inside a captured step)."""
        shape = (self.capacity, sim.model.particle_count) if sim.contact_path == "slot" else (1, 1)
        self._loads = (wp.zeros(shape, dtype=wp.vec3, device=sim.device),
                       wp.zeros(shape, dtype=wp.vec3, device=sim.device))

    def on_rebuild(self, sim) -> None:
        """Nothing: bond slots do not depend on the neighbour list."""

    def reorder(self, sim, reordering) -> None:
        """Permute the bond slots with the particles and renumber the partners (warpdem.engine.reorder); the
        shear force and bending moment, kept on the lower-index body, change sign where it swaps."""
        x = sim.state.extra
        reordering.slots(x["bond_count"], x["bond_partner"], [x[name] for name in _SLOT_VALUES],
                         odd=[x[name] for name in _ODD_SLOT_ARRAYS])

    def after_interval(self, sim) -> None:
        """After each checked interval: stop on a scheduled creation that overflowed its slots; check the time step."""
        if self._creation_step is None or self._coordination_checked:
            return
        status = sim.state.extra["bond_status"].numpy()
        if status[BOND_STATUS_CREATED] == 0:
            return
        if status[STATUS_BUCKET_OVERFLOW] > 0:
            raise SimulationError(
                f"scheduled bonding at step {self._creation_step}: a cell of the bonding search held "
                f"{int(status[STATUS_BUCKET_OVERFLOW])} particles, more than its {self._grid.bucket_capacity} slots; "
                "make the bonds with create() between steps instead (it grows the cells)")
        if status[BOND_STATUS_NEEDED] > self.capacity:
            raise SimulationError(
                f"scheduled bonding at step {self._creation_step}: a particle needs {int(status[BOND_STATUS_NEEDED])} "
                f"bond slots but capacity = {self.capacity}; pass capacity={int(status[BOND_STATUS_NEEDED])} "
                "(or more) to Bonds")
        self._check_coordination(sim)

    def parts(self) -> dict[str, str]:
        """The bond model that runs, for the run report."""
        if self._by_pair is None:
            return {"bonds": f"parallel_bond({self.parameters.describe()} gap={self.gap:g} m)"}
        entries = ", ".join(f"{a}-{b}: {p.describe()}" for (a, b), p in self._by_pair.items())
        return {"bonds": f"parallel_bond({entries}; gap={self.gap:g} m)"}

    # making bonds -----------------------------------------------------------------------
    def create(self, sim, gap: float | None = None) -> int:
        """Bond, now, every pair of bonding materials with a surface gap below ``gap`` [m] (default: ``self.gap``).

        Pairs bonded before (intact or broken) are kept as they are. The slots grow if a
        particle needs more. Returns the number of bonds made by this call.
        """
        self._check_bound(sim)
        gap = self.gap if gap is None else _check_gap(gap)
        before = self.bond_count()
        status = sim.state.extra["bond_status"]
        status[BOND_STATUS_NEEDED:BOND_STATUS_NEEDED + 1].zero_()
        while True:
            self._launch_create(sim, gap, count_only=True)
            overflow = int(status.numpy()[STATUS_BUCKET_OVERFLOW])
            if overflow == 0:
                break
            self._grid.allocate(2 * overflow)
            status[STATUS_BUCKET_OVERFLOW:STATUS_BUCKET_OVERFLOW + 1].zero_()
        needed = int(status.numpy()[BOND_STATUS_NEEDED])
        if needed > self.capacity:
            self._grow(sim, needed)
        self._launch_create(sim, gap, count_only=False)
        self._check_coordination(sim)
        return self.bond_count() - before

    def create_after_settling(self, sim, *, gap: float | None = None, speed: float = 1e-3, check_every: int = 500,
                              max_steps: int = 200_000) -> int:
        """Step until no particle moves faster than ``speed`` [m/s], then :meth:`create`; returns the steps run.

        The speeds are read every ``check_every`` steps; raises SimulationError if the bed
        has not settled after ``max_steps``.
        """
        self._check_bound(sim)
        if not (speed > 0):
            raise ValueError(f"settling speed = {speed!r} m/s must be > 0")
        done = 0
        while True:
            fastest = float(np.linalg.norm(sim.velocities(), axis=1).max())
            if fastest < speed:
                self.create(sim, gap)
                return done
            if done >= max_steps:
                raise SimulationError(f"the bed has not settled after {done} steps: the fastest particle moves at "
                                      f"{fastest:.3g} m/s (asked for < {speed:g} m/s)")
            sim.step(check_every)
            done += check_every

    def _launch_create(self, sim, gap: float, count_only: bool) -> None:
        s, m = sim.state, sim.model
        x = s.extra
        cell = 2.0 * m.particle_radius_max + gap  # every pair to bond lies within one cell
        if self._grid.cell_size < cell:  # a create() with a larger gap than the scheduled one
            self._grid = CellGrid(m.particle_count, cell, sim.device, extent=sim.lists.grid_extent)
        self._grid.build(s.particle_position, x["bond_status"])
        wp.launch(create_bonds, dim=m.particle_count, device=sim.device, inputs=[
            *self._grid.query_arguments(), self.table, m.particle_radius, m.particle_material, gap,
            self.seed, x["bond_partner"].shape[0], int(count_only), s.particle_position, s.particle_order, s.counters,
            self._grid.bucket_fill, self._grid.bucket_items,
        ], outputs=[x["bond_count"]] + [x[name] for name in _SLOT_ARRAYS] + [x["bond_status"]])

    def _grow(self, sim, capacity: int) -> None:
        """Re-allocate the slots for ``capacity`` bonds per particle, keeping the bonds (a host round trip)."""
        x = sim.state.extra
        for name, dtype in _SLOT_ARRAYS.items():
            old = x[name].numpy()
            new = np.zeros((capacity,) + old.shape[1:], dtype=old.dtype)
            new[: old.shape[0]] = old
            x[name] = wp.array(new, dtype=dtype, device=sim.device)
        self.capacity = capacity
        self._allocate_slot_loads(sim)
        sim.state_changed()

    # reading results (host synchronisations) ------------------------------------------------
    def _check_bound(self, sim) -> None:
        if self._sim is None:
            raise ValueError("Bonds is not part of a Simulation yet: pass it as Simulation(..., interactions=[bonds])")
        if sim is not self._sim:
            raise ValueError("this Bonds object belongs to another Simulation")

    def _resolve_pairs(self, model) -> dict[tuple[int, int], BondParameters]:
        """{(ia, ib): parameters} for both orders of every bonding material pair."""
        table = model.pair_table
        if self._by_pair is None:
            count = len(table.materials)
            return {(a, b): self.parameters for a in range(count) for b in range(count)}
        out = {}
        for (ma, mb), p in self._by_pair.items():
            ia, ib = table.index(ma), table.index(mb)
            if (ia, ib) in out and out[(ia, ib)] != p:
                raise ValueError(f"bond parameters for the pair ({ma!r}, {mb!r}) are given twice, differently")
            out[(ia, ib)] = out[(ib, ia)] = p
        return out

    def _table_struct(self, model) -> BondTable:
        count = len(model.pair_table.materials)
        keys = ("normal_stiffness", "shear_stiffness", "radius_multiplier", "normal_strength",
                "normal_strength_spread", "shear_strength", "shear_strength_spread")
        values = {k: np.zeros(count * count, dtype=np.float32) for k in keys}
        enabled = np.zeros(count * count, dtype=np.int32)
        for (a, b), p in self._pairs.items():
            enabled[a * count + b] = 1
            for k in keys:
                values[k][a * count + b] = getattr(p, k)
        table = BondTable()
        table.material_count = count
        table.enabled = wp.array(enabled, dtype=wp.int32, device=model.device)
        for k in keys:
            setattr(table, k, wp.array(values[k], dtype=float, device=model.device))
        return table

    def _pair_critical_time(self, model, coordination: int) -> tuple[float, str]:
        """The smallest :func:`bond_critical_time` over the bonding material pairs present, and how it was found."""
        host = model.host
        best = (math.inf, "")
        for (a, b), p in self._pairs.items():
            mask = (host["material"] == a) | (host["material"] == b)
            if not ((host["material"] == a).any() and (host["material"] == b).any()):
                continue
            i = int(np.argmin(np.where(mask, host["mass"], np.inf)))
            mass, radius = float(host["mass"][i]), float(host["radius"][i])
            t = bond_critical_time(mass, radius, p, coordination)
            how = (f"bond critical time 2/omega_max of the lightest bonded sphere (m = {mass:g} kg, r = {radius:g} m, "
                   f"{p.describe()}, {coordination} bond{'s' if coordination > 1 else ''})")
            best = min(best, (t, how))
        return best

    def _check_time_step(self, sim, t_crit: float, how: str, refuse: bool) -> None:
        fraction = sim.dt_fraction_limit
        if sim.dt <= fraction * t_crit or sim.allow_large_dt:
            return
        message = (f"time step dt = {sim.dt:g} s is {sim.dt / t_crit:.1%} of the {how}: {t_crit:g} s; the limit is "
                   f"{fraction:.0%}. Use dt <= {fraction * t_crit:.3g} s, softer bonds, or allow_large_dt=True")
        if refuse:
            raise TimeStepError(message)
        warnings.warn(message + " (a conservative bound for the most bonded particle)", RuntimeWarning, stacklevel=3)

    def _check_coordination(self, sim) -> None:
        """Warn if dt is above the limit for the most bonded particle (Gershgorin bound)."""
        coordination = int(sim.state.extra["bond_count"].numpy().max(initial=0))
        self._coordination_checked = True
        if coordination > 1:
            t, how = self._pair_critical_time(sim.model, coordination)
            self._check_time_step(sim, t, how, refuse=False)


def _check_gap(gap) -> float:
    if isinstance(gap, bool) or not isinstance(gap, (int, float)) or not math.isfinite(gap) or gap < 0:
        raise ValueError(f"bonding gap = {gap!r} m must be a finite distance >= 0")
    return float(gap)

