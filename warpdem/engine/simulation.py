"""The step loop: neighbour search, contact forces, interactions, integration, guards.

::

    sim = Simulation(model, dt=2e-5, contact=ContactLaw(normal="hertz", rolling="epsd"))
    sim.step(1000)
    print(sim.report())

Per step, on the device and with no host synchronisation: rebuild the neighbour
list if a particle has moved more than half the skin (decided by a device flag
through ``wp.capture_if``), evaluate the contact forces, let each interaction add
its forces (tools, bonds), integrate. The contact forces are evaluated once per pair
with a gather pass (the default on the CPU for a dense bed) or twice, by both owners of a pair (the
default on a GPU), see kernels/forces.py. On CUDA the steps are captured in a CUDA
graph. The host reads the guard flags once every ``check_interval`` steps; if a
neighbour list overflowed, the interval is rolled back and re-run with more slots.
"""

from __future__ import annotations

import dataclasses
import logging
import time
import warnings
from typing import Callable, Protocol

import numpy as np
import warp as wp

from ..contact.law import ContactLaw
from ..contact.kernel_set import contact_kernels
from ..kernels.contact_laws import PairTable
from ..kernels.integrate import advance_counters, integrate_particles
from .capacity import allocate_scratch, grow_buckets, grow_capacity, measure_capacity
from .contact_paths import CONTACT_PATHS, DENSE_NEIGHBORS, SLOT_THREADS_BELOW, choose_contact_path
from .contact_paths import contact_path as make_contact_path
from .guards import (ContactOverflow, SimulationError, check_cohesion_overlap, check_cohesion_spring, check_time_step,
                     read_status, world_of_particle)
from .launches import particles_per_thread, thread_count
from .model import Model
from .neighbor_lists import NeighborLists
from .readers import SimulationReaders
from .reorder import Reordering, spatial_order, to_original
from .state import State

__all__ = ["Simulation", "Interaction", "CONTACT_PATHS", "DENSE_NEIGHBORS", "SLOT_THREADS_BELOW"]

class Interaction(Protocol):
    """Something that adds forces to the particles each step (a tool mesh, bonds, ...).

    ``bind`` allocates its arrays (per-run state goes into ``sim.state.extra`` so that it is
    checkpointed and rolled back with the rest; read it from there at every launch, since
    the state object can be replaced); ``apply`` launches kernels that add to
    ``sim.state.particle_force`` / ``particle_torque`` (each thread its own particle);
    ``on_rebuild`` runs when the neighbour list is rebuilt; ``parts`` names what runs.
    An optional ``reorder(sim, reordering)`` permutes the interaction's per-particle arrays
    when the particles are renumbered (:class:`warpdem.engine.reorder.Reordering`); a simulation
    with an interaction that has none is never reordered.
    No method may synchronise with the host: they are captured in CUDA graphs. An optional
    ``after_interval(sim)`` runs on the host after each checked interval of :meth:`Simulation.step`
    (outside the graph), e.g. to copy a device history buffer to the host.
    """

    name: str

    def bind(self, sim: "Simulation") -> None: ...

    def apply(self, sim: "Simulation") -> None: ...

    def on_rebuild(self, sim: "Simulation") -> None: ...

    def parts(self) -> dict[str, str]: ...


class Simulation(SimulationReaders):
    """A run of a :class:`~warpdem.engine.model.Model`.

    Args:
        model: The static model.
        dt: Time step [s].
        contact: The contact law parts (default Hertz-Mindlin with history, no rolling resistance).
        skin: Neighbour-list skin [m] (default :func:`default_skin`: 0.2 x the largest radius, 0.4 x in a batch).
        neighbor_capacity: Initial neighbour slots per particle (grows on overflow).
        dt_fraction_limit: Largest dt as a fraction of the critical time (Rayleigh time for Hertz).
        allow_large_dt: Run even if dt is above that limit.
        overlap_limit: Stop when an overlap exceeds this fraction of the smaller radius.
        check_interval: Steps between reads of the guard flags (and roll-back points).
        use_graph: Capture the steps in a graph (CUDA graph, or Warp's CPU capture); default on.
        rebuild_every: Also rebuild the neighbour list every this many steps (0: only when needed).
        interactions: Extra force contributions (tools, bonds), see :class:`Interaction`.
        pairs_once: Evaluate each sphere pair once and gather (True), or twice, once by each
            owner (False). The same physics, with float32 sums in another order. Default: True on
            the CPU for a dense start (at least ``DENSE_NEIGHBORS`` listed neighbours per particle
            at the first build, e.g. a settled bed), where it is faster, else False (on a GPU, and
            for a loose start such as case S, where the extra pass costs more than it saves).
            If contact_path is given too, the two must agree.
            Where True on the CPU the contact arrays are particle-major (state.contact_slots).
        contact_path: One of :data:`CONTACT_PATHS` ("once" is pairs_once=True, "particle" False;
            "slot": a thread per neighbour-list slot, then a gather, for a GPU with a bed too
            small to fill it). Default: as pairs_once on the CPU; on a GPU "slot" for a dense bed
            of fewer than ``SLOT_THREADS_BELOW`` particles (in its largest world, for batched worlds:
            each world then runs the path of its run alone), else "particle".
        reorder_every: Renumber the particles in the spatial order of their cells (warpdem.engine.reorder)
            at the end of the first checked interval that reaches each multiple of this many steps
            (0: never, the default). Pays where a bed's particle data outgrows the caches and
            its memory order has been scrambled (tools/BENCHMARKS.md, "Reorder"). Needs every
            interaction to support it (see :class:`Interaction`); results are always reported
            in the original numbering.
    """

    def __init__(self, model: Model, *, dt: float, contact: ContactLaw | None = None, skin: float | None = None,
                 neighbor_capacity: int | None = None, dt_fraction_limit: float = 0.4,
                 allow_large_dt: bool = False, overlap_limit: float = 0.5, check_interval: int = 500,
                 use_graph: bool | None = None, rebuild_every: int = 0, interactions=(),
                 pairs_once: bool | None = None, reorder_every: int | None = None, contact_path: str | None = None,
                 kernels=None):
        self.model = model
        self.device = model.device
        self.contact = contact or ContactLaw()
        self.dt = float(dt)
        self.dt_fraction_limit = float(dt_fraction_limit)
        self.allow_large_dt = bool(allow_large_dt)
        self.critical_time, self.critical_time_basis = check_time_step(
            model, self.dt, self.contact.normal, dt_fraction_limit, allow_large_dt, self.contact)
        self.skin = default_skin(model) if skin is None else float(skin)
        if not (self.skin > 0):
            raise ValueError(f"skin = {skin} m must be > 0")
        self.skin = skin_for_reach(model, self.contact, self.skin, given=skin is not None)
        if not (overlap_limit > 0):
            raise ValueError(f"overlap_limit = {overlap_limit} must be > 0")
        self.overlap_limit = float(overlap_limit)
        self.check_interval = max(1, int(check_interval))
        self.rebuild_every = max(0, int(rebuild_every))
        self.particles_per_thread = particles_per_thread(self.device)  # of the per-particle kernels (engine.launches)
        self.use_graph = True if use_graph is None else bool(use_graph)
        # the parts are compile-time constants of the contact kernels, their settings run-time arguments
        self.part_set = self.contact.part_set
        self.contact_kernels = kernels(self.part_set) if kernels is not None else contact_kernels(self.part_set)
        self.contact_settings = self.part_set.settings_vector(self.contact.settings_values())
        self.pair_table = pair_table(model, self.part_set)
        self.gravity = wp.vec3(*model.gravity)
        self.interactions = list(interactions)
        keeps_history = self.part_set.history_size > 0
        self.lists = NeighborLists(model, self.skin, particle_major=False, history_type=self.part_set.history_type,
                                   keeps_history=keeps_history)
        self.path = make_contact_path("particle", model.particle_count, self.device, False)
        measured, mean_neighbors = measure_capacity(self)
        capacity = neighbor_capacity or measured
        # batched worlds take the path of their largest world run alone: each world's numbers are then its own
        world_size = max(c for _, c in model.world_ranges) if model.world_count > 1 else model.particle_count
        self.contact_path = choose_contact_path(contact_path, pairs_once, mean_neighbors, self.device, world_size)
        self.particle_major = self.contact_path == "once" and self.device.is_cpu
        self.lists.particle_major = self.particle_major
        self.path = make_contact_path(self.contact_path, model.particle_count, self.device, self.particle_major)
        self.state = State(model, capacity, particle_major=self.particle_major,
                           history_type=self.part_set.history_type, keeps_history=keeps_history)
        allocate_scratch(self, capacity)
        for interaction in self.interactions:
            interaction.bind(self)
        tools = [t for i in self.interactions for t in (getattr(i, "tools", None) or [i])]
        surfaces = {int(t.material_index) for t in tools if getattr(t, "material_index", None) is not None}
        for message in check_cohesion_spring(model, self.contact, surfaces):
            warnings.warn(message, RuntimeWarning, stacklevel=2)
        for message in check_cohesion_overlap(model, self.contact, self.overlap_limit, surfaces):
            warnings.warn(message, RuntimeWarning, stacklevel=2)
        self.reorder_every = self._reorder_interval(reorder_every)
        self.reorders = 0
        self._next_reorder = self.reorder_every  # step count at which the next reorder is due
        self._order_host: np.ndarray | None = None  # host copy of state.particle_order (None: identity)
        self._model_private = False
        self._snapshot: State | None = None
        self._graph = None
        self._graph_steps = 0
        self.capacity_growths = 0
        self.wall_seconds = 0.0
        self.steps_run = 0

    # set-up --------------------------------------------------------------------
    @property
    def pairs_once(self) -> bool:
        """Each sphere pair evaluated once (contact_path "once"), not by both owners."""
        return self.contact_path == "once"

    @property
    def grid(self):
        """The cell grid of the neighbour search."""
        return self.lists.grid

    def _reorder_interval(self, reorder_every: int | None) -> int:
        every = 0 if reorder_every is None else int(reorder_every)
        if every < 0:
            raise ValueError(f"reorder_every = {reorder_every} steps must be >= 0 (0: never reorder)")
        unable = self._not_renumberable()
        if every > 0 and self.model.world_count > 1:
            raise ValueError(f"reorder_every = {reorder_every}: a model of {self.model.world_count} batched worlds "
                             "keeps each world's particles in one index range; pass reorder_every=0")
        if every > 0 and unable:
            raise ValueError(f"reorder_every = {reorder_every}: the interactions {unable} cannot be renumbered "
                             "(they have no reorder method); pass reorder_every=0")
        return every

    def _not_renumberable(self) -> list[str]:
        """Names of the interactions without a ``reorder`` method (they block a reorder)."""
        return [getattr(i, "name", type(i).__name__) for i in self.interactions if not hasattr(i, "reorder")]

    def _schedule_next_reorder(self) -> None:
        """The next reorder is due at the next multiple of reorder_every steps (a host read of the counter)."""
        if self.reorder_every:
            self._next_reorder = (self.state.step_count // self.reorder_every + 1) * self.reorder_every

    # one step --------------------------------------------------------------------
    def _launch_rebuild(self, state: State) -> None:
        self.lists.launch_build(state, self.model)
        self.path.on_rebuild(state)
        for interaction in self.interactions:
            interaction.on_rebuild(self)

    def _launch_step(self) -> None:
        s, m = self.state, self.model
        wp.capture_if(s.rebuild_flag, on_true=lambda: self._launch_rebuild(s))
        self.path.launch(self, s)
        for interaction in self.interactions:
            interaction.apply(self)
        per = self.particles_per_thread
        wp.launch(integrate_particles, dim=thread_count(m.particle_count, per), device=self.device, inputs=[
            m.particle_mass, m.particle_inertia, m.particle_dynamic, self.gravity,
            self.contact.local_damping, self.dt, 0.5 * self.skin, self.rebuild_every, per,
            s.particle_force, s.particle_torque, s.position_at_rebuild, s.counters,
            s.particle_position, s.particle_position_error, s.particle_velocity, s.particle_angular_velocity,
        ], outputs=[s.rebuild_flag, s.status])
        wp.launch(advance_counters, dim=1, device=self.device, inputs=[s.counters])

    def _run_steps(self, count: int) -> None:
        if not self.use_graph:
            for _ in range(count):
                self._launch_step()
            return
        # steps a graph: on a GPU 50 (a graph launch costs a few microseconds); on the CPU a replayed step costs
        # the same whatever the graph's length, but capturing costs ~5 ms a step (~0.25 s a run of 50): 10
        graph_steps = min(count, 10 if self.device.is_cpu else 50)
        if self._graph is None or self._graph_steps != graph_steps:
            with wp.ScopedCapture(device=self.device, force_module_load=True) as capture:
                for _ in range(graph_steps):
                    self._launch_step()
            # the capture ran nothing: discard nothing, the steps start now
            self._graph, self._graph_steps = capture.graph, graph_steps
        full, rest = divmod(count, graph_steps)
        for _ in range(full):
            wp.capture_launch(self._graph)
        for _ in range(rest):
            self._launch_step()

    # public ------------------------------------------------------------------------
    def step(self, count: int = 1, *, progress: Callable[["Simulation", int], None] | None = None) -> None:
        """Advance ``count`` steps; ``progress(sim, steps_done)`` is called after each checked interval.

        Raises:
            SimulationError: a particle's state became non-finite or an overlap passed its bound (with batched
                worlds its ``world`` names the world that failed).
        """
        done = 0
        start = time.perf_counter()
        while done < count:
            chunk = min(self.check_interval, count - done)
            if self._snapshot is None:
                self._snapshot = self.state.like()
            self._snapshot.assign(self.state)
            while True:
                self._run_steps(chunk)
                try:
                    read_status(self.state.status.numpy(), self.dt, self.overlap_limit)
                    break
                except SimulationError as failure:
                    if failure.particle is not None and self.model.world_count > 1:
                        failure.world = world_of_particle(self.model.world_ranges, failure.particle)
                    raise
                except ContactOverflow as overflow:
                    if overflow.kind == "bucket":
                        grow_buckets(self, overflow.needed)
                    else:
                        grow_capacity(self, overflow.needed)
            for interaction in self.interactions:
                after = getattr(interaction, "after_interval", None)
                if after is not None:
                    after(self)
            done += chunk
            self.steps_run += chunk
            if self.reorder_every and self.state.step_count >= self._next_reorder:
                self.reorder()
            if progress is not None:
                progress(self, done)
        wp.synchronize_device(self.device)
        self.wall_seconds += time.perf_counter() - start

    def reorder(self) -> None:
        """Renumber the particles in the spatial order of their cells now (between steps; see
        warpdem.engine.reorder). The next step rebuilds the neighbour lists; the physics is unchanged
        (float32 sums may run in another order)."""
        unable = self._not_renumberable()
        if unable:
            raise ValueError(f"the interactions {unable} cannot be renumbered (they have no reorder method)")
        if self.model.world_count > 1:
            raise ValueError(f"a model of {self.model.world_count} batched worlds cannot be reordered "
                             "(each world's particles keep one index range)")
        self._own_model()
        s = self.state
        r = spatial_order(s.particle_position, self.grid.inverse_cell_size)
        self.path.before_reorder(s)  # (pairs evaluated once: the higher owner's stale copy refreshed)
        for interaction in self.interactions:
            interaction.reorder(self, r)
        sign = self.part_set.history_sign()
        signs = {} if (sign == -1.0).all() else {id(s.contact_history): sign}
        r.slots(s.neighbor_count, s.neighbor_index, [s.contact_history], odd=[s.contact_history], signs=signs)
        for name in State._per_particle:
            if name != "neighbor_count":  # (gathered with its lists)
                r.gather(getattr(s, name))
        for name in State._wall:
            r.gather(getattr(s, name))
        self._reorder_model(r)
        s.rebuild_flag.fill_(1)
        self._order_host = None
        self.reorders += 1
        self._schedule_next_reorder()

    def _own_model(self) -> None:
        """Give this run its own copy of the model's per-particle device arrays (a reorder permutes them;
        the model passed in stays as it was). The captured graph is dropped once, for the new arrays."""
        if self._model_private:
            return
        m = self.model
        self.model = dataclasses.replace(m, **{name: wp.clone(getattr(m, name)) for name in _MODEL_PARTICLE_ARRAYS})
        self._model_private = True
        self._graph = None

    def _reorder_model(self, r: Reordering) -> None:
        for name in _MODEL_PARTICLE_ARRAYS:
            r.gather(getattr(self.model, name))

    def particle_order(self) -> np.ndarray | None:
        """Original index of the particle in each slot, (N,) int32, or None while that is the identity."""
        if self.reorders == 0 and not self._model_private:
            return None
        if self._order_host is None:
            self._order_host = self.state.particle_order.numpy()
        return self._order_host

    def to_original(self, values: np.ndarray) -> np.ndarray:
        """Host values per slot, (N, ...), as a copy in the original (builder's) particle order."""
        return to_original(self.particle_order(), values)

    def state_changed(self) -> None:
        """Arrays of ``self.state`` were replaced between steps (an interaction grew its slots):
        forget the captured graph and the roll-back snapshot, which point at the old arrays."""
        self._graph = None
        self._snapshot = None

    def load_state(self, arrays: dict) -> None:
        """Restore every state array from host copies of ``state.arrays()`` (e.g. to resume a stopped run).

        The contact slots take the saved capacity; a captured graph is dropped. Stepping on from a
        loaded state gives the same numbers as stepping on from the state that was saved.
        """
        capacity = int(arrays["neighbor_index"].shape[0])
        if capacity != self.state.neighbor_capacity:
            self.state.allocate_contacts(capacity)
            allocate_scratch(self, capacity)
        mine = self.state.arrays()
        if set(mine) != set(arrays):
            raise ValueError(f"saved state has arrays {sorted(arrays)}, this run has {sorted(mine)}")
        for name, array in mine.items():
            array.assign(arrays[name])
        order = np.asarray(arrays["particle_order"])
        if self._model_private or not np.array_equal(order, np.arange(len(order))):
            self._own_model()
            for name, key in _MODEL_PARTICLE_ARRAYS.items():
                getattr(self.model, name).assign(self.model.host[key][order])
        self._order_host = None
        self._schedule_next_reorder()
        self.path.on_rebuild(self.state)
        self._graph = None
        self._snapshot = None


# the model's per-particle device arrays and their host copies (Model.host)
_MODEL_PARTICLE_ARRAYS = {"particle_radius": "radius", "particle_mass": "mass", "particle_inertia": "inertia",
                          "particle_material": "material", "particle_dynamic": "dynamic"}


def default_skin(model: Model) -> float:
    """The neighbour-list skin [m] when none is given: 0.2 x the largest radius, 0.4 x in a batch of worlds. A run is
    bitwise the same at any skin (a listed pair apart adds exactly zero), so this is speed alone: a batch rebuilds
    whenever any of its worlds needs it, far more often than each alone (T_narrow x 16 on an H100: 251 rebuilds in
    3,200 steps against 138), and the larger skin took its step from 438 to 384 us on the particle path (536 to
    495 on the slot path) while a single run's was unchanged and case T's 4 % slower (tools/BENCHMARKS.md)."""
    factor = 0.4 if model.world_count > 1 else 0.2
    return factor * model.particle_radius_max


def skin_for_reach(model: Model, contact: ContactLaw, skin: float, *, given: bool) -> float:
    """The skin [m] for a law whose parts act at a gap (``ContactPart.reach``, e.g. a liquid bridge up to its
    rupture distance): a pair must stay in the neighbour list while it acts, which holds where its gap is
    below the skin (the list keeps every pair within r_a + r_b + skin at each build). The default skin
    grows to 1.1 x the reach (logged); a skin given too small is refused."""
    reach, how = contact.part_set.reach(model.pair_table, contact.settings_values(), model.particle_radius_max)
    if reach < skin:
        return skin
    if given:
        raise ValueError(
            f"skin = {skin:g} m is not above the largest gap at which the contact law acts, {reach:g} m ({how}, "
            f"at the largest radius {model.particle_radius_max:g} m): pass skin > {reach:g} m (or leave it out "
            "to have it enlarged), or lower the settings that set that gap (for the liquid bridge: liquid_content, "
            "contact_angle)")
    logging.getLogger("warpdem").warning(
        "skin enlarged from %g m to %g m: the contact law acts up to a gap of %g m (%s)", skin, 1.1 * reach, reach,
        how)
    return 1.1 * reach


def pair_table(model: Model, part_set) -> PairTable:
    """The device pair table of the chosen parts' columns (warpdem.contact.compose.PartSet.columns)."""
    values = model.pair_table.columns(part_set.columns, part_set.pair_properties)
    table = PairTable()
    table.material_count = len(model.materials)
    table.values = wp.array(values, dtype=float, device=model.device)
    return table
