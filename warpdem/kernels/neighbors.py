"""Warp kernel of the neighbour list: built from the hashed cell grid, with contact history carried over.

Layout: slot-major 2-D arrays of shape (capacity, particle_count), so that the
threads of neighbouring particles read neighbouring memory for the same slot.
Each particle keeps every other particle within r_i + r_j + skin, sorted by index
(a full list: the pair appears in both particles' lists); the contact history of a
pair is stored in both lists (kernels.forces says which copy is kept up to date). The same build marks, per
particle, the walls within reach (a bit mask, so at most 32 walls).
"""

from typing import Any

import warp as wp

from .cell_grid import bucket_of
from .status import flag_list_overflow
from .forces import PairLoad

wp.set_module_options({"enable_backward": False})


@wp.kernel
def build_neighbor_list(
    # Cell grid:
    inverse_cell_size: float,
    table_dims: wp.vec3i,
    bucket_capacity: int,
    bucket_fill: wp.array(dtype=wp.int32),
    bucket_items: wp.array2d(dtype=wp.int32),
    particle_cell: wp.array(dtype=wp.vec3i),
    # Model:
    particle_world: wp.array(dtype=wp.int32),
    particle_radius: wp.array(dtype=float),
    skin: float,
    capacity: int,
    wall_count: int,
    wall_point: wp.array(dtype=wp.vec3),
    wall_normal: wp.array(dtype=wp.vec3),
    # State in:
    particle_position: wp.array(dtype=wp.vec3),
    previous_count: wp.array(dtype=wp.int32),
    previous_index: wp.array2d(dtype=wp.int32),
    previous_history: wp.array2d(dtype=Any),
    # State out:
    neighbor_count: wp.array(dtype=wp.int32),
    neighbor_index: wp.array2d(dtype=wp.int32),
    contact_history: wp.array2d(dtype=Any),
    position_at_rebuild: wp.array(dtype=wp.vec3),
    wall_near: wp.array(dtype=wp.int32),
    status: wp.array(dtype=wp.int32),
):
    i = wp.tid()
    x = particle_position[i]
    r = particle_radius[i]
    count = int(0)
    old_count = wp.min(previous_count[i], capacity)
    home = particle_cell[i]
    world = particle_world[i]
    # the cell edge is 2 r_max + skin, so every partner lies in the 27 cells around x
    for dz in range(-1, 2):
        for dy in range(-1, 2):
            for dx in range(-1, 2):
                cell = home + wp.vec3i(dx, dy, dz)
                b = bucket_of(cell[0], cell[1], cell[2], table_dims)
                for k in range(wp.min(bucket_fill[b], bucket_capacity)):
                    j = bucket_items[b, k]
                    # buckets are shared by hashed cells: take j only in its own cell
                    # (and of its own world: batched worlds' cells differ, this guards against aliasing)
                    if j != i and particle_cell[j] == cell and particle_world[j] == world:
                        xj = particle_position[j]
                        cutoff = r + particle_radius[j] + skin
                        d = x - xj
                        if wp.dot(d, d) < cutoff * cutoff:
                            if count < capacity:
                                neighbor_index[count, i] = j
                            count += 1
    # sorted by index (the cells are visited in a fixed order, but sorting also puts the
    # lower-index partners first, as kernels.forces.pair_forces expects), then the history
    # of each pair carried over from the previous list
    used = wp.min(count, capacity)
    for k in range(1, used):
        item = neighbor_index[k, i]
        m = k - 1
        while m >= 0 and neighbor_index[m, i] > item:
            neighbor_index[m + 1, i] = neighbor_index[m, i]
            m -= 1
        neighbor_index[m + 1, i] = item
    # (the history has one row, never read, where the contact law keeps none: engine.state)
    history_slots = wp.min(contact_history.shape[0], previous_history.shape[0])
    for k in range(wp.min(used, history_slots)):
        j = neighbor_index[k, i]
        record = contact_history.dtype()
        for s in range(wp.min(old_count, history_slots)):
            if previous_index[s, i] == j:
                record = previous_history[s, i]
        contact_history[k, i] = record
    if count > capacity:
        flag_list_overflow(status, count, i)
    neighbor_count[i] = wp.min(count, capacity)
    position_at_rebuild[i] = x
    # walls within r + skin: a particle moves less than skin / 2 before the next build
    near = int(0)
    for w in range(wall_count):
        if wp.dot(x - wall_point[w], wall_normal[w]) < r + skin:
            near = near | (1 << w)
    wall_near[i] = near


@wp.kernel
def build_neighbor_mirror(
    neighbor_count: wp.array(dtype=wp.int32),
    neighbor_index: wp.array2d(dtype=wp.int32),
    # Out:
    neighbor_lower: wp.array(dtype=wp.int32),
    neighbor_mirror: wp.array2d(dtype=wp.int32),
    pair_load: wp.array2d(dtype=PairLoad),
):
    """For the lists sorted by index: neighbor_lower[i], how many partners of i have a lower
    index (they fill the first slots); neighbor_mirror[s, i] for those slots, the slot of i in
    the list of j = neighbor_index[s, i] (-1 if absent, which only an overflowed, truncated
    list can give). Zeroes the pair slots of the new list (kernels.forces.pair_forces)."""
    i = wp.tid()
    lower = int(0)
    for s in range(neighbor_count[i]):
        pair_load[s, i] = PairLoad()
        j = neighbor_index[s, i]
        if j < i:
            m = int(-1)
            for k in range(neighbor_count[j]):
                if neighbor_index[k, j] == i:
                    m = k
            neighbor_mirror[s, i] = m
            lower += 1
    neighbor_lower[i] = lower


@wp.kernel
def save_previous_lists(
    neighbor_count: wp.array(dtype=wp.int32),
    neighbor_index: wp.array2d(dtype=wp.int32),
    contact_history: wp.array2d(dtype=Any),
    # Out:
    previous_count: wp.array(dtype=wp.int32),
    previous_index: wp.array2d(dtype=wp.int32),
    previous_history: wp.array2d(dtype=Any),
):
    """Copy the used slots of each list (and its count) before a build (any memory layout)."""
    i = wp.tid()
    count = neighbor_count[i]
    previous_count[i] = count
    history_slots = wp.min(contact_history.shape[0], previous_history.shape[0])
    for s in range(count):
        previous_index[s, i] = neighbor_index[s, i]
        if s < history_slots:
            previous_history[s, i] = contact_history[s, i]
