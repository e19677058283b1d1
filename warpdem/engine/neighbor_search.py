"""The hashed cell grid that the neighbour-list build queries (orchestration of kernels/cell_grid.py)."""

from __future__ import annotations

import numpy as np
import warp as wp

from ..kernels.cell_grid import clear_buckets, insert_particles, sort_buckets

__all__ = ["CellGrid"]


class CellGrid:
    """Buckets of particle indices by cell, rebuilt on the device with kernels only.

    Args:
        particle_count: N.
        cell_size: Cell edge [m], at least the largest neighbour cutoff (2 r_max + skin).
        device: Warp device.
        bucket_capacity: Slots per bucket (grows when a build overflows it).
        extent: Size [m] of the region the particles occupy, (3,); shapes the bucket table.
    """

    def __init__(self, particle_count: int, cell_size: float, device, bucket_capacity: int = 16, extent=None,
                 particle_world: wp.array | None = None, world_count: int = 1):
        self.cell_size = float(cell_size)
        self.inverse_cell_size = 1.0 / self.cell_size
        self.device = device
        self.world_count = max(1, int(world_count))
        self.world_stride = world_stride(extent, self.cell_size, self.world_count)
        self.particle_world = (particle_world if particle_world is not None
                               else wp.zeros(particle_count, dtype=wp.int32, device=device))
        table_extent = extent
        if self.world_count > 1:  # the worlds side by side along x, in cells of their own
            table_extent = np.asarray(extent, float).copy()
            table_extent[0] = self.world_count * self.world_stride * self.cell_size
        self.table_dims = table_dimensions(table_extent, self.cell_size, particle_count)
        self.bucket_count = int(np.prod(self.table_dims))
        self.particle_cell = wp.zeros(particle_count, dtype=wp.vec3i, device=device)
        self.allocate(bucket_capacity)

    def allocate(self, bucket_capacity: int) -> None:
        self.bucket_capacity = int(bucket_capacity)
        self.bucket_fill = wp.zeros(self.bucket_count, dtype=wp.int32, device=self.device)
        self.bucket_items = wp.zeros((self.bucket_count, self.bucket_capacity), dtype=wp.int32, device=self.device)

    def build(self, particle_position: wp.array, status: wp.array) -> None:
        """Bin the particles; a bucket overflow is flagged in ``status`` (slot 7)."""
        wp.launch(clear_buckets, dim=self.bucket_count, inputs=[self.bucket_fill], device=self.device)
        wp.launch(insert_particles, dim=particle_position.shape[0], device=self.device, inputs=[
            particle_position, self.particle_world, self.world_stride, self.inverse_cell_size, wp.vec3i(*self.table_dims), self.bucket_capacity,
            self.bucket_fill, self.bucket_items, self.particle_cell, status])
        wp.launch(sort_buckets, dim=self.bucket_count, device=self.device,
                  inputs=[self.bucket_capacity, self.bucket_fill, self.bucket_items])

    def query_arguments(self) -> list:
        """The grid's scalar arguments of a query kernel: inverse cell size [1/m], bucket mask, capacity."""
        return [self.inverse_cell_size, wp.vec3i(*self.table_dims), self.bucket_capacity]

    @property
    def nbytes(self) -> int:
        return self.bucket_count * (self.bucket_capacity + 1) * 4


def world_stride(extent, cell_size: float, world_count: int) -> int:
    """Cells [-] between the cell grids of neighbouring batched worlds along x: a world's extent [m] in
    cells plus a margin (its particles may spread), so that no cell, and no neighbour of a cell, of one
    world is a cell of another. 0 for a single world."""
    if world_count <= 1:
        return 0
    span = float(np.asarray(extent, float)[0]) if extent is not None else cell_size
    return int(np.ceil(3.0 * max(span, cell_size) / cell_size)) + 4


def table_dimensions(extent, cell_size: float, particle_count: int) -> tuple[int, int, int]:
    """Buckets per axis: one per cell of ``extent`` [m] (plus a margin), at most about 4 N in all."""
    extent = np.ones(3) * cell_size * max(1.0, np.cbrt(max(particle_count, 1))) if extent is None else np.asarray(extent, float)
    dims = np.maximum(1, np.ceil(1.2 * np.maximum(extent, cell_size) / cell_size) + 2)
    limit = 4.0 * max(particle_count, 64)
    if dims.prod() > limit:
        dims = np.maximum(1, np.floor(dims * (limit / dims.prod()) ** (1.0 / 3.0)))
    return int(dims[0]), int(dims[1]), int(dims[2])
