"""Soil measures computed on the host from particle positions (../shared/PHYSICS.md, "Soil measures").

::

    porosity(positions, radii, lower, upper)                   # n = 1 - V_s / V of a box [-]
    porosity_cells(positions, radii, lower, upper, (4, 1, 3))  # n of each control volume of a grid [-]
    layer_porosity(positions, radii, lower, upper, 5)          # z of each layer's middle [m], n per layer [-]
    loosening(n_before, n_after)                               # porosity increase [-]
    forward_movement_depth(before, after, tillage_z)           # [m] below tillage depth (seed 003)
    surface_profile(positions, radii, lower, upper, 20)        # y [m], surface height [m]
    bed_surface(positions, radii)                              # height of a bed's top [m] (99th percentile)
    soil_surface(positions, radii, lower_xy, upper_xy)         # the soil surface over an area [m] (column tops)
    overlapping_pairs(positions, radii)                        # i, j, overlap [m] of spheres that overlap
    bond_breakage(intact, bonds); breakage_map(points, lower, upper, (20, 10))

Porosity clips spheres at the faces of the control volume by sampling: the box is cut into
cells of side ``resolution`` and a cell counts as solid when its centre lies inside a sphere
(the midpoint rule in 3-D; the error falls as the cell shrinks, and is well under 0.5 % at a
tenth of the smallest radius for a box a few diameters wide, tests/test_measures.py). A grid in step
with a regular lattice (a box whose faces fall on lattice planes) errs by about 1 %; a random bed does not.
"""

from __future__ import annotations

import numpy as np

__all__ = ["porosity", "solid_fraction", "occupancy", "porosity_cells", "layer_porosity", "loosening",
           "bulk_density", "displacement", "forward_movement_depth", "surface_profile", "bond_breakage",
           "breakage_map", "bed_surface", "soil_surface", "overlapping_pairs"]


def _box(lower, upper):
    lo = np.asarray(lower, dtype=np.float64)
    hi = np.asarray(upper, dtype=np.float64)
    if np.any(hi <= lo):
        raise ValueError(f"control volume upper corner {tuple(hi)} must exceed lower corner {tuple(lo)}")
    return lo, hi


def occupancy(positions, radii, lower, upper, *, resolution: float | None = None) -> np.ndarray:
    """Boolean grid (nx, ny, nz) over the box [lower, upper] [m]: cell centres inside a sphere.

    The cell side is about ``resolution`` [m] (default a tenth of the smallest radius), adjusted
    so that a whole number of cells fills the box along each axis.
    """
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    radii = np.asarray(radii, dtype=np.float64).reshape(-1)
    lo, hi = _box(lower, upper)
    h = resolution or 0.1 * float(radii.min())
    counts = np.maximum(1, np.round((hi - lo) / h).astype(int))
    h3 = (hi - lo) / counts
    inside = np.zeros(counts, dtype=bool)
    axes = [lo[k] + (np.arange(counts[k]) + 0.5) * h3[k] for k in range(3)]
    reach = (positions + radii[:, None] > lo).all(1) & (positions - radii[:, None] < hi).all(1)
    for c, r in zip(positions[reach], radii[reach]):
        sl = []
        for k in range(3):
            a = int(np.searchsorted(axes[k], c[k] - r))
            b = int(np.searchsorted(axes[k], c[k] + r))
            sl.append(slice(a, b))
        dx = (axes[0][sl[0]] - c[0]) ** 2
        dy = (axes[1][sl[1]] - c[1]) ** 2
        dz = (axes[2][sl[2]] - c[2]) ** 2
        inside[sl[0], sl[1], sl[2]] |= dx[:, None, None] + dy[None, :, None] + dz[None, None, :] <= r * r
    return inside


def solid_fraction(positions, radii, lower, upper, *, resolution: float | None = None) -> float:
    """Fraction V_s / V of the box [lower, upper] [m] occupied by spheres [-] (see :func:`occupancy`)."""
    return float(occupancy(positions, radii, lower, upper, resolution=resolution).mean())


def porosity(positions, radii, lower, upper, *, resolution: float | None = None) -> float:
    """Porosity n = 1 - V_s / V of the control volume [lower, upper] [m] (seed 000, Eq. 1) [-]."""
    return 1.0 - solid_fraction(positions, radii, lower, upper, resolution=resolution)


def _block_means(grid: np.ndarray, cells) -> np.ndarray:
    """Means of ``grid`` over ``cells`` (cx, cy, cz) blocks of near-equal size [-]."""
    out = np.zeros(tuple(int(c) for c in cells))
    edges = [np.linspace(0, grid.shape[k], int(cells[k]) + 1).round().astype(int) for k in range(3)]
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            for k in range(out.shape[2]):
                block = grid[edges[0][i]:edges[0][i + 1], edges[1][j]:edges[1][j + 1], edges[2][k]:edges[2][k + 1]]
                out[i, j, k] = block.mean() if block.size else np.nan
    return out


def porosity_cells(positions, radii, lower, upper, cells, *, resolution: float | None = None) -> np.ndarray:
    """Porosity [-] of each control volume of a (cx, cy, cz) grid of boxes filling [lower, upper] [m]."""
    cells = tuple(int(c) for c in cells)
    h = resolution or 0.1 * float(np.min(radii))
    lo, hi = _box(lower, upper)
    per_cell = np.maximum(1, np.round((hi - lo) / np.asarray(cells) / h).astype(int))  # whole sampling cells a box
    grid = occupancy(positions, radii, lo, hi, resolution=float(np.min((hi - lo) / (per_cell * cells))))
    return 1.0 - _block_means(grid, cells)


def layer_porosity(positions, radii, lower, upper, layers: int, *, resolution: float | None = None):
    """Porosity [-] of ``layers`` horizontal layers of equal thickness filling [lower, upper] [m], bottom first;
    returns the heights of the layers' middles [m] and their porosities [-]."""
    lo, hi = _box(lower, upper)
    n = porosity_cells(positions, radii, lo, hi, (1, 1, int(layers)), resolution=resolution)[0, 0, :]
    z = lo[2] + (np.arange(int(layers)) + 0.5) * (hi[2] - lo[2]) / int(layers)
    return z, n


def loosening(porosity_before, porosity_after):
    """Loosening of the soil [-]: the increase of its porosity, n_after - n_before (seed 000 estimates
    loosening as porosity: 0.42 before, up to 0.489 after its sweep passed)."""
    return np.asarray(porosity_after) - np.asarray(porosity_before)


def bulk_density(porosity_value, particle_density: float):
    """Bulk density rho_b = (1 - n) rho_particle [kg/m^3]."""
    return (1.0 - np.asarray(porosity_value)) * particle_density


def displacement(before, after) -> np.ndarray:
    """Displacement of each particle from its position before the tool passed [m] (N, 3)."""
    return np.asarray(after, dtype=np.float64) - np.asarray(before, dtype=np.float64)


def forward_movement_depth(before, after, tillage_z: float, *, direction=(1.0, 0.0, 0.0),
                           threshold: float = 1e-3, band: tuple | None = None) -> float:
    """How far below the tillage depth soil moved forward by more than ``threshold`` (seed 003) [m].

    Of the particles whose centre started below the tillage plane z = ``tillage_z`` [m] and moved
    more than ``threshold`` [m] (default 1 mm) along the direction of travel, the depth of the
    deepest starting centre below that plane; 0 when none did. ``band`` (y0, y1) [m]: only the
    particles that started within it across the bin (the tool's width).
    """
    before = np.asarray(before, dtype=np.float64)
    forward = displacement(before, after) @ np.asarray(direction, dtype=np.float64)
    below = tillage_z - before[:, 2]
    moved = (below > 0) & (forward > threshold)
    if band is not None:  # only the soil in the tool's path (across travel)
        moved &= (before[:, 1] >= band[0]) & (before[:, 1] <= band[1])
    return float(below[moved].max()) if moved.any() else 0.0


def surface_profile(positions, radii, lower, upper, bins: int, *, axis: int = 1):
    """The soil surface across ``axis`` (default y) within the box [lower, upper] [m]: the top of the
    highest particle (z + r) in each of ``bins`` strips; returns the strips' middles [m] and heights [m]
    (NaN where a strip holds no particle)."""
    positions = np.asarray(positions, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    lo, hi = _box(lower, upper)
    inside = ((positions >= lo) & (positions <= hi)).all(axis=1)
    p, top = positions[inside], positions[inside, 2] + radii[inside]
    edges = np.linspace(lo[axis], hi[axis], int(bins) + 1)
    index = np.clip(np.searchsorted(edges, p[:, axis], side="right") - 1, 0, int(bins) - 1)
    height = np.full(int(bins), -np.inf)
    np.maximum.at(height, index, top)
    height[~np.isfinite(height)] = np.nan
    return 0.5 * (edges[1:] + edges[:-1]), height


def bond_breakage(intact: int, bonds: int) -> float:
    """Fraction of the bonds made that broke [-] (NaN without bonds)."""
    return float("nan") if bonds <= 0 else 1.0 - intact / bonds


def breakage_map(points, lower, upper, bins, *, plane: str = "xz") -> np.ndarray:
    """Where bonds broke: counts of broken-bond points [m] in a (b0, b1) grid over the ``plane``
    (two of x, y, z) of the box [lower, upper] [m]."""
    axes = ["xyz".index(c) for c in plane]
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    lo, hi = _box(lower, upper)
    counts, _, _ = np.histogram2d(p[:, axes[0]], p[:, axes[1]], bins=bins,
                                  range=[[lo[axes[0]], hi[axes[0]]], [lo[axes[1]], hi[axes[1]]]])
    return counts.astype(int)


def bed_surface(positions, radii) -> float:
    """Height of a bed's top [m]: the 99th percentile of the particles' tops z + r (robust to a few strays). It
    bounds the bed (control volumes, layers); a tool's depth is measured from :func:`soil_surface` instead."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    return float(np.percentile(positions[:, 2] + np.asarray(radii, dtype=np.float64).reshape(-1), 99.0))


SURFACE_COLUMN_DIAMETERS = 2.0
"""Side of the columns of :func:`soil_surface`, in mean particle diameters (the peers' prep_bin.py: 20 mm for
spheres of 8-10 mm)."""


def soil_surface(positions, radii, lower_xy=None, upper_xy=None) -> float:
    """Height of the soil surface [m] over the rectangle ``lower_xy`` .. ``upper_xy`` (x, y) [m] (default: the
    bed's extent, spheres included): the mean over square columns of the highest particle top z + r in each.

    What a levelled bin's profile gives, how ../shared/peers/tools/prep_bin.py measures the surface that the
    cross-code cases' depth counts from, and what a tool's depth counts from by default
    (warpdem.scene.placement.tool_surfaces). The rectangle is tiled by max(1, floor(side / c)) columns an axis,
    c = SURFACE_COLUMN_DIAMETERS mean diameters; a particle belongs to the column of its centre; columns without
    a particle are left out (NaN when none has one). The 99th percentile of a small bed's tops (bed_surface)
    strays from this mean level by up to a particle radius (tools/BENCHMARKS.md, 2026-12-24).
    """
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    if len(r) == 0:
        return float("nan")
    lo = (p[:, :2] - r[:, None]).min(axis=0) if lower_xy is None else np.asarray(lower_xy, dtype=np.float64)
    hi = (p[:, :2] + r[:, None]).max(axis=0) if upper_xy is None else np.asarray(upper_xy, dtype=np.float64)
    side = SURFACE_COLUMN_DIAMETERS * 2.0 * float(r.mean())
    count = np.maximum(np.floor((hi - lo) / side).astype(np.int64), 1)
    width = (hi - lo) / count
    if not (width > 0).all():
        raise ValueError(f"soil_surface: an empty rectangle {lo.tolist()} .. {hi.tolist()} m")
    column = np.floor((p[:, :2] - lo) / width).astype(np.int64)
    inside = ((column >= 0) & (column < count)).all(axis=1)
    tops = np.full(int(count[0] * count[1]), -np.inf)
    np.maximum.at(tops, column[inside, 0] * count[1] + column[inside, 1], p[inside, 2] + r[inside])
    tops = tops[np.isfinite(tops)]
    return float(tops.mean()) if len(tops) else float("nan")


# the 13 neighbour cells of a cell that follow it (dx, dy, dz) > (0, 0, 0): each pair of cells once
_LATER_CELLS = [(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1) if (dx, dy, dz) > (0, 0, 0)]


def overlapping_pairs(positions, radii) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every pair of spheres that overlap: indices i < j (K,) and overlaps delta = r_i + r_j - |x_i - x_j| > 0 [m] (K,).

    Found on a grid of cells at least the largest diameter wide, so that every overlapping pair lies in one
    cell or two neighbouring ones (memory of the order of 14 N candidate pairs). Positions must be finite.
    """
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    n = len(r)
    empty = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0))
    if n < 2:
        return empty
    lo = p.min(axis=0)
    side = max(2.0 * float(r.max()), float(np.ptp(p, axis=0).max()) / 2**20)  # at most 2^20 cells an axis
    cell = np.floor((p - lo) / side).astype(np.int64) + 1  # one empty layer below: offsets never wrap
    dims = cell.max(axis=0) + 2
    key = (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    found_i, found_j = [], []
    for dx, dy, dz in [(0, 0, 0)] + _LATER_CELLS:
        other = key + (dx * dims[1] + dy) * dims[2] + dz
        start = np.searchsorted(sorted_key, other, side="left")
        count = np.searchsorted(sorted_key, other, side="right") - start
        i = np.repeat(np.arange(n), count)
        j = order[np.repeat(start, count) + np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)]
        if (dx, dy, dz) == (0, 0, 0):
            keep = i < j
            i, j = i[keep], j[keep]
        near = np.einsum("ij,ij->i", p[i] - p[j], p[i] - p[j]) < (r[i] + r[j]) ** 2
        found_i.append(i[near])
        found_j.append(j[near])
    i, j = np.concatenate(found_i), np.concatenate(found_j)
    i, j = np.minimum(i, j), np.maximum(i, j)
    delta = r[i] + r[j] - np.linalg.norm(p[i] - p[j], axis=1)
    keep = delta > 0
    return i[keep], j[keep], delta[keep]
