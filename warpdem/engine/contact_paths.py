"""Ways to the sphere-sphere contact forces (warpdem.kernels.forces), each an object that owns its
scratch arrays and its launches; and the policy that picks one.

- ``particle``: a thread per particle evaluates each pair in its list (each pair twice, once per
  owner) and its walls.
- ``once``: each pair evaluated once by its lower-index owner, which stores the pair's load in a
  slot; a gather adds the partners' loads (the history of a pair lives in the lower owner's slot).
- ``slot``: a thread per list slot, then a thread per particle sums its slots in order and adds
  its walls (a GPU with a bed too small to fill it).

The same physics; "slot" adds the very numbers of "particle" in the same order, "once" adds them
in another order (float32 sums).
"""

from __future__ import annotations

import warp as wp

from ..kernels.forces import PairLoad, gather_forces
from ..kernels.neighbors import build_neighbor_mirror
from ..kernels.reorder import copy_from_lower_owner
from .launches import particles_per_thread, thread_count
from .state import State, contact_slots

__all__ = ["CONTACT_PATHS", "DENSE_NEIGHBORS", "SLOT_THREADS_BELOW", "choose_contact_path", "contact_path"]

CONTACT_PATHS = ("particle", "once", "slot")
"""Ways to the sphere-sphere forces (see the module docstring)."""

SLOT_THREADS_BELOW = 65_536
"""On a GPU, a dense bed of fewer particles than this takes the "slot" contact path (a thread per
list slot), larger ones and loose beds the "particle" path. Measured on an H100: T_narrow (28,757)
2.84 against 3.08 ns/p-step, case T (181,704) 1.20 against 1.06 (tools/BENCHMARKS.md)."""

DENSE_NEIGHBORS = 4.0
"""Mean listed neighbours per particle at the first build from which "once" is the CPU default
(case T_narrow starts at 7.13, case S at 0.82; tools/BENCHMARKS.md)."""


def choose_contact_path(requested: str | None, pairs_once: bool | None, mean_neighbors: float, device,
                        particle_count: int) -> str:
    """The contact path: as requested (``contact_path`` or the older ``pairs_once``), else by device and bed:
    on the CPU "once" for a dense start, else "particle"; on a GPU "slot" for a dense bed of fewer than
    ``SLOT_THREADS_BELOW`` particles, else "particle"."""
    if requested is not None:
        if requested not in CONTACT_PATHS:
            raise ValueError(f"contact_path = {requested!r}: use one of {', '.join(CONTACT_PATHS)}")
        if pairs_once is not None and pairs_once != (requested == "once"):
            raise ValueError(f"pairs_once = {pairs_once} contradicts contact_path = {requested!r}: give one")
        return requested
    if pairs_once is not None:
        return "once" if pairs_once else "particle"
    dense = mean_neighbors >= DENSE_NEIGHBORS
    if wp.get_device(device).is_cpu:
        return "once" if dense else "particle"
    return "slot" if dense and particle_count < SLOT_THREADS_BELOW else "particle"


class ParticlePath:
    """A thread per particle, each pair evaluated by both owners."""

    name = "particle"

    def __init__(self, particle_count: int, device, particle_major: bool):
        self.particle_count, self.device, self.particle_major = particle_count, device, particle_major
        self.per_thread = particles_per_thread(device)  # particles a thread of its per-particle kernel
        self.allocate(1)

    def allocate(self, capacity: int) -> None:
        """Scratch for ``capacity`` slots a particle (none on this path)."""

    def on_rebuild(self, state: State) -> None:
        """After a neighbour-list build (launches only)."""

    def before_reorder(self, state: State) -> None:
        """Before the particles are renumbered: make both owners' copies of a pair's history current."""

    def launch(self, sim, state: State) -> None:
        """The sphere-sphere and wall forces of one step into state.particle_force / particle_torque."""
        k, m, s = sim.contact_kernels, sim.model, state
        per = self.per_thread
        wp.launch(k.contact_forces, dim=thread_count(m.particle_count, per), device=self.device, inputs=[
            *_model_arguments(sim), per, *_motion(s), s.neighbor_count, s.neighbor_index, s.wall_near, s.counters,
            s.contact_history, s.wall_history], outputs=[s.particle_force, s.particle_torque, s.status])


class OncePath(ParticlePath):
    """Each pair evaluated once by its lower-index owner, then a gather through the mirror slots."""

    name = "once"

    def allocate(self, capacity: int) -> None:
        n, device, pm = self.particle_count, self.device, self.particle_major
        self.serial_scatter = 1 if wp.get_device(device).is_cpu else 0  # pair_forces' serial_scatter
        self.lower = wp.zeros(n, dtype=wp.int32, device=device)  # partners of lower index, set at each build
        self.mirror = contact_slots(capacity, n, wp.int32, device, pm)  # slot of i in the partner's list
        self.load = contact_slots(capacity, n, PairLoad, device, pm)  # force on a, torque on b, per pair

    def on_rebuild(self, state: State) -> None:
        wp.launch(build_neighbor_mirror, dim=self.particle_count, device=self.device,
                  inputs=[state.neighbor_count, state.neighbor_index], outputs=[self.lower, self.mirror, self.load])

    def before_reorder(self, state: State) -> None:
        wp.launch(copy_from_lower_owner, dim=self.particle_count, device=self.device,
                  inputs=[self.lower, self.mirror, state.neighbor_index], outputs=[state.contact_history])

    def launch(self, sim, state: State) -> None:
        k, m, s = sim.contact_kernels, sim.model, state
        # the CPU runs a kernel's threads in index order: the pair's owner adds the partner's share itself
        serial = self.serial_scatter
        if serial:
            s.particle_force.zero_()
            s.particle_torque.zero_()
        per = self.per_thread
        wp.launch(k.pair_forces, dim=thread_count(m.particle_count, per), device=self.device, inputs=[
            *_model_arguments(sim), serial, per, *_motion(s), s.neighbor_count, s.neighbor_index, self.lower,
            s.wall_near, s.counters, s.contact_history, s.wall_history],
            outputs=[self.load, s.particle_force, s.particle_torque, s.status])
        if not serial:
            wp.launch(gather_forces, dim=m.particle_count, device=self.device, inputs=[
                s.neighbor_index, self.lower, self.mirror, self.load], outputs=[s.particle_force, s.particle_torque])


class SlotPath(ParticlePath):
    """A thread per list slot stores its particle's share; a thread per particle sums them in order."""

    name = "slot"

    def allocate(self, capacity: int) -> None:
        self.load = contact_slots(capacity, self.particle_count, PairLoad, self.device, self.particle_major)

    def launch(self, sim, state: State) -> None:
        k, m, s = sim.contact_kernels, sim.model, state
        settings, table = sim.contact_settings, sim.pair_table
        particles = [m.particle_radius, m.particle_mass, m.particle_inertia, m.particle_material]
        wp.launch(k.slot_forces, dim=(s.neighbor_capacity, m.particle_count), device=self.device, inputs=[
            settings, table, *particles, sim.dt, sim.overlap_limit, *_motion(s), s.neighbor_count,
            s.neighbor_index, s.counters, s.contact_history], outputs=[self.load, s.status])
        wp.launch(k.gather_slot_forces, dim=m.particle_count, device=self.device, inputs=[
            *_model_arguments(sim), *_motion(s), s.neighbor_count, self.load, s.wall_near, s.counters,
            s.wall_history], outputs=[s.particle_force, s.particle_torque, s.status])


_PATHS = {p.name: p for p in (ParticlePath, OncePath, SlotPath)}


def contact_path(name: str, particle_count: int, device, particle_major: bool) -> ParticlePath:
    """The path object of this name (:data:`CONTACT_PATHS`)."""
    return _PATHS[name](particle_count, device, particle_major)


def _model_arguments(sim) -> list:
    m = sim.model
    return [sim.contact_settings, sim.pair_table, m.particle_radius, m.particle_mass, m.particle_inertia,
            m.particle_material, m.wall_count, m.wall_point, m.wall_normal, m.wall_material, sim.dt,
            sim.overlap_limit]


def _motion(s: State) -> list:
    return [s.particle_position, s.particle_velocity, s.particle_angular_velocity]
