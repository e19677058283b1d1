"""The hashed cell grid that the neighbour-list build queries (orchestration of kernels/cell_grid.py)."""

from __future__ import annotations

import warp as wp

from .kernels.cell_grid import clear_buckets, insert_particles, sort_buckets

__all__ = ["CellGrid"]


class CellGrid:
    """Buckets of particle indices by cell, rebuilt on the device with kernels only.

    Args:
        particle_count: N.
        cell_size: Cell edge [m], at least the largest neighbour cutoff (2 r_max + skin).
        device: Warp device.
        bucket_capacity: Slots per bucket (grows when a build overflows it).
    """

    def __init__(self, particle_count: int, cell_size: float, device, bucket_capacity: int = 16):
        self.cell_size = float(cell_size)
        self.inverse_cell_size = 1.0 / self.cell_size
        self.device = device
        buckets = 1
        while buckets < 2 * max(particle_count, 1):
            buckets *= 2
        self.bucket_count = buckets
        self.bucket_mask = buckets - 1
        self.allocate(bucket_capacity)

    def allocate(self, bucket_capacity: int) -> None:
        self.bucket_capacity = int(bucket_capacity)
        self.bucket_fill = wp.zeros(self.bucket_count, dtype=wp.int32, device=self.device)
        self.bucket_items = wp.zeros((self.bucket_count, self.bucket_capacity), dtype=wp.int32, device=self.device)

    def build(self, particle_position: wp.array, status: wp.array) -> None:
        """Bin the particles; a bucket overflow is flagged in ``status`` (slot 7)."""
        wp.launch(clear_buckets, dim=self.bucket_count, inputs=[self.bucket_fill], device=self.device)
        wp.launch(insert_particles, dim=particle_position.shape[0], device=self.device, inputs=[
            particle_position, self.inverse_cell_size, self.bucket_mask, self.bucket_capacity,
            self.bucket_fill, self.bucket_items, status])
        wp.launch(sort_buckets, dim=self.bucket_count, device=self.device,
                  inputs=[self.bucket_capacity, self.bucket_fill, self.bucket_items])

    def query_arguments(self) -> list:
        """The grid's leading arguments of kernels.neighbors.build_neighbor_list."""
        return [self.inverse_cell_size, self.bucket_mask, self.bucket_capacity]

    @property
    def nbytes(self) -> int:
        return self.bucket_count * (self.bucket_capacity + 1) * 4
