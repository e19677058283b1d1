"""The neighbour lists of a run: the cell grid, the previous lists (to carry each pair's history
over a rebuild) and the launches of a build. Slot capacity is measured here and grown, with a roll
back of the interval, in :mod:`.capacity`."""

from __future__ import annotations

import warp as wp

from ..kernels.integrate import count_rebuild
from ..kernels.neighbors import build_neighbor_list, save_previous_lists
from .neighbor_search import CellGrid
from .state import State, contact_slots, history_rows

__all__ = ["NeighborLists"]


class NeighborLists:
    """Builds the lists of a state (see warpdem.kernels.neighbors).

    Args:
        model: The model (radii, walls).
        skin: Neighbour-list skin [m].
        particle_major, history_type, keeps_history: Layout of the contact arrays (engine.state).
    """

    def __init__(self, model, skin: float, *, particle_major: bool, history_type, keeps_history: bool):
        self.device, self.skin = model.device, float(skin)
        self.particle_count = model.particle_count
        self.particle_major, self.history_type, self.keeps_history = particle_major, history_type, keeps_history
        self.cell_size = 2.0 * model.particle_radius_max + self.skin
        pos = model.host["position"]
        n = model.particle_count
        self.grid_extent = pos.max(axis=0) - pos.min(axis=0) if n else None  # [m], shapes cell-grid tables
        self.grid = CellGrid(n, self.cell_size, self.device, extent=self.grid_extent,
                             particle_world=model.particle_world, world_count=model.world_count)
        self.allocate(1)

    def allocate(self, capacity: int) -> None:
        """Scratch for the previous lists of ``capacity`` slots a particle."""
        n, device, pm = self.particle_count, self.device, self.particle_major
        self.previous_count = wp.zeros(n, dtype=wp.int32, device=device)
        self.previous_index = contact_slots(capacity, n, wp.int32, device, pm)
        self.previous_history = contact_slots(history_rows(capacity, self.keeps_history), n, self.history_type,
                                              device, pm)

    def launch_build(self, state: State, model) -> None:
        """Rebuild the lists of ``state`` (launches only): the old lists saved, the grid filled, each pair's
        history carried over from the old lists, the walls within reach marked, the rebuild counted.
        ``model``: the run's model now (a reorder gives the run its own, permuted copy)."""
        m = model
        wp.launch(save_previous_lists, dim=m.particle_count, device=self.device, inputs=[
            state.neighbor_count, state.neighbor_index, state.contact_history,
        ], outputs=[self.previous_count, self.previous_index, self.previous_history])
        self.grid.build(state.particle_position, state.status)
        wp.launch(build_neighbor_list, dim=m.particle_count, device=self.device, inputs=[
            *self.grid.query_arguments(), self.grid.bucket_fill, self.grid.bucket_items, self.grid.particle_cell,
            self.grid.particle_world, m.particle_radius, self.skin, state.neighbor_capacity, m.wall_count, m.wall_point, m.wall_normal,
            state.particle_position, self.previous_count, self.previous_index, self.previous_history,
        ], outputs=[
            state.neighbor_count, state.neighbor_index, state.contact_history, state.position_at_rebuild,
            state.wall_near, state.status,
        ])
        wp.launch(count_rebuild, dim=1, device=self.device, inputs=[state.counters, state.rebuild_flag])
