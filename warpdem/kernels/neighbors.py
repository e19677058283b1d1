"""Warp kernels of the neighbour list: built from a wp.HashGrid, with contact history carried over.

Layout: slot-major 2-D arrays of shape (capacity, particle_count), so that the
threads of neighbouring particles read neighbouring memory for the same slot.
Each particle keeps every other particle within r_i + r_j + skin (a full list: the
pair appears in both particles' lists); the contact history of a pair is stored
in both lists and updated identically by both owners. The same build marks, per
particle, the walls within reach (a bit mask, so at most 32 walls).
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def build_neighbor_list(
    # Model:
    grid: wp.uint64,
    particle_radius: wp.array(dtype=float),
    radius_max: float,
    skin: float,
    capacity: int,
    wall_count: int,
    wall_point: wp.array(dtype=wp.vec3),
    wall_normal: wp.array(dtype=wp.vec3),
    # State in:
    particle_position: wp.array(dtype=wp.vec3),
    previous_count: wp.array(dtype=wp.int32),
    previous_index: wp.array2d(dtype=wp.int32),
    previous_tangential: wp.array2d(dtype=wp.vec3),
    previous_rolling: wp.array2d(dtype=wp.vec3),
    # State out:
    neighbor_count: wp.array(dtype=wp.int32),
    neighbor_index: wp.array2d(dtype=wp.int32),
    contact_tangential: wp.array2d(dtype=wp.vec3),
    contact_rolling: wp.array2d(dtype=wp.vec3),
    position_at_rebuild: wp.array(dtype=wp.vec3),
    wall_near: wp.array(dtype=wp.int32),
    status: wp.array(dtype=wp.int32),
):
    i = wp.tid()
    x = particle_position[i]
    r = particle_radius[i]
    query = wp.hash_grid_query(grid, x, r + radius_max + skin)
    count = int(0)
    old_count = wp.min(previous_count[i], capacity)
    j = int(0)
    while wp.hash_grid_query_next(query, j):
        if j != i:
            cutoff = r + particle_radius[j] + skin
            d = x - particle_position[j]
            if wp.dot(d, d) < cutoff * cutoff:
                if count < capacity:
                    neighbor_index[count, i] = j
                    xi = wp.vec3(0.0)
                    roll = wp.vec3(0.0)
                    for s in range(old_count):
                        if previous_index[s, i] == j:
                            xi = previous_tangential[s, i]
                            roll = previous_rolling[s, i]
                    contact_tangential[count, i] = xi
                    contact_rolling[count, i] = roll
                count += 1
    if count > capacity:
        wp.atomic_max(status, 0, count)
        wp.atomic_min(status, 1, i)
    neighbor_count[i] = wp.min(count, capacity)
    position_at_rebuild[i] = x
    # walls within r + skin: a particle moves less than skin / 2 before the next build
    near = int(0)
    for w in range(wall_count):
        if wp.dot(x - wall_point[w], wall_normal[w]) < r + skin:
            near = near | (1 << w)
    wall_near[i] = near
