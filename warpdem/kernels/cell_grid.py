"""Warp kernels of a hashed cell grid built from kernels alone (capturable inside a graph branch).

Space is cut into cubic cells of edge ``cell_size``; cell (ix, iy, iz) maps to bucket
(ix mod nx, iy mod ny, iz mod nz) of a table of nx x ny x nz buckets, each with
``bucket_capacity`` slots. The table wraps around (cells far apart may share a
bucket; queries check a particle's own cell), and neighbouring cells map to
neighbouring buckets, which keeps queries cache-friendly.
Batched worlds (engine.model.ModelBuilder.begin_world) share space but not cells: the cells of
world w are shifted by w x ``world_stride`` along x, so their particles never meet.
A build clears the buckets, inserts every particle with an integer atomic (which
only decides slot order) and then sorts each bucket by particle index, so that the
grid, and every neighbour list built from it, is the same run to run.

Why not ``wp.HashGrid``: its build sorts with CUB, which cannot run inside the
conditional branch (``wp.capture_if``) of a CUDA graph in Warp 1.19 (graph
instantiation fails), and the rebuild must be decided on the device.
"""

import warp as wp

from .status import STATUS_BUCKET_OVERFLOW

wp.set_module_options({"enable_backward": False})

@wp.func
def cell_coordinate(x: float, inverse_cell_size: float):
    return int(wp.floor(x * inverse_cell_size))


@wp.func
def cell_of(x: wp.vec3, inverse_cell_size: float):
    """The cell (ix, iy, iz) that holds point x [m]."""
    return wp.vec3i(cell_coordinate(x[0], inverse_cell_size), cell_coordinate(x[1], inverse_cell_size),
                    cell_coordinate(x[2], inverse_cell_size))


@wp.func
def wrap(i: int, n: int):
    r = i % n
    if r < 0:
        r += n
    return r


@wp.func
def bucket_of(ix: int, iy: int, iz: int, table_dims: wp.vec3i):
    """Bucket of cell (ix, iy, iz) in the wrapped nx x ny x nz table (x fastest)."""
    return wrap(ix, table_dims[0]) + table_dims[0] * (wrap(iy, table_dims[1]) + table_dims[1] * wrap(iz, table_dims[2]))


@wp.kernel
def clear_buckets(bucket_fill: wp.array(dtype=wp.int32)):
    bucket_fill[wp.tid()] = 0


@wp.kernel
def insert_particles(
    particle_position: wp.array(dtype=wp.vec3),
    particle_world: wp.array(dtype=wp.int32),
    world_stride: int,
    inverse_cell_size: float,
    table_dims: wp.vec3i,
    bucket_capacity: int,
    bucket_fill: wp.array(dtype=wp.int32),
    bucket_items: wp.array2d(dtype=wp.int32),
    particle_cell: wp.array(dtype=wp.vec3i),
    status: wp.array(dtype=wp.int32),
):
    i = wp.tid()
    cell = cell_of(particle_position[i], inverse_cell_size)
    # batched worlds share space but not cells: world w's cells are shifted by w * world_stride along x
    # (more than a world's extent in cells), so a query never finds a particle of another world
    cell = cell + wp.vec3i(particle_world[i] * world_stride, 0, 0)
    particle_cell[i] = cell
    b = bucket_of(cell[0], cell[1], cell[2], table_dims)
    slot = wp.atomic_add(bucket_fill, b, 1)
    if slot < bucket_capacity:
        bucket_items[b, slot] = i
    else:
        wp.atomic_max(status, STATUS_BUCKET_OVERFLOW, slot + 1)


@wp.kernel
def sort_buckets(bucket_capacity: int, bucket_fill: wp.array(dtype=wp.int32), bucket_items: wp.array2d(dtype=wp.int32)):
    """Insertion sort of each bucket by particle index (buckets hold a handful of entries)."""
    b = wp.tid()
    count = wp.min(bucket_fill[b], bucket_capacity)
    for k in range(1, count):
        item = bucket_items[b, k]
        m = k - 1
        while m >= 0 and bucket_items[b, m] > item:
            bucket_items[b, m + 1] = bucket_items[b, m]
            m -= 1
        bucket_items[b, m + 1] = item
