"""Measures of warpdem.measure against analytic values: porosity of regular packings, batch-means standard
error of a correlated series, work of a constant force, forward movement, surface profile, the soil surface
a tool's depth counts from, bond breakage."""

import math

import numpy as np
import pytest

from warpdem.measure.forces import batch_means_se, force_components, peak, travel_window, window_stats, work
from warpdem.measure.soil import (bond_breakage, breakage_map, bulk_density, forward_movement_depth,
                                  layer_porosity, loosening, porosity, porosity_cells, soil_surface, surface_profile)


def simple_cubic(cells: int, a: float):
    """Touching spheres (r = a/2) on a simple-cubic lattice of ``cells``^3 sites, spacing a [m]."""
    i = np.arange(cells + 2) - 1  # one layer beyond the box on every side, so its faces clip spheres
    g = np.stack(np.meshgrid(i, i, i, indexing="ij"), axis=-1).reshape(-1, 3)
    return g * a, np.full(len(g), a / 2)


def face_centred_cubic(cells: int, a: float):
    """Touching spheres (r = a sqrt(2)/4) on an FCC lattice (cubic cell a [m], 4 sites a cell)."""
    corners, _ = simple_cubic(cells, a)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]) * a
    p = (corners[:, None, :] + basis[None]).reshape(-1, 3)
    return p, np.full(len(p), a * math.sqrt(2) / 4)


# A box of whole lattice cells, shifted off the lattice so that its faces cut spheres: its porosity is the
# packing's own. Sampling at a tenth of the radius errs by far less than the 0.5 % allowed (acceptance 1).
@pytest.mark.parametrize("packing, expected", [(simple_cubic, 1 - math.pi / 6),
                                               (face_centred_cubic, 1 - math.pi / (3 * math.sqrt(2)))])
def test_porosity_of_regular_packings(packing, expected):
    a = 0.01
    positions, radii = packing(5, a)
    shift = np.array([0.37, 0.21, 0.53]) * a
    n = porosity(positions, radii, shift, shift + 4 * a)
    assert expected == pytest.approx([0.4764, 0.2595][packing is face_centred_cubic], abs=1e-4)
    assert n == pytest.approx(expected, rel=5e-3)


def test_porosity_per_layer_and_per_control_volume():
    """Simple cubic: every layer of whole cells and every cubic control volume of whole cells has 1 - pi/6
    (boxes shifted off the lattice, as in a real bed: a sampling grid in step with a lattice errs by ~1 %)."""
    a = 0.01
    positions, radii = simple_cubic(7, a)
    o = np.array([0.37, 0.21, 0.53]) * a
    z, n = layer_porosity(positions, radii, o, o + 6 * a, 3)
    assert z == pytest.approx(o[2] + np.array([a, 3 * a, 5 * a]))
    assert n == pytest.approx(np.full(3, 1 - math.pi / 6), rel=5e-3)
    cells = porosity_cells(positions, radii, o, o + (6 * a, 6 * a, 4 * a), (3, 3, 2))
    assert cells.shape == (3, 3, 2) and cells == pytest.approx(np.full((3, 3, 2), 1 - math.pi / 6), rel=5e-3)
    # an empty upper half: the layer there is all void
    top = layer_porosity(positions[positions[:, 2] < 2.5 * a], radii[:1].repeat((positions[:, 2] < 2.5 * a).sum()),
                         (0, 0, 0), (6 * a, 6 * a, 6 * a), 2)[1]
    assert top[1] == pytest.approx(1.0)


def test_loosening_and_bulk_density():
    # seed 000: from 0.42 before to 0.489 after its 45-degree sweep at 4 m/s
    assert loosening(0.42, 0.489) == pytest.approx(0.069)
    assert loosening(0.4, 0.4) == 0.0
    assert bulk_density(0.42, 3190.0) == pytest.approx(1850.2)  # seed 000: 1850 kg/m^3 at n = 0.42


def test_batch_means_standard_error_of_an_ar1_series():
    """AR(1) x_k = phi x_(k-1) + e_k, sd(e) = s: the mean of M samples has variance
    s^2 / (1 - phi)^2 / M for M much longer than the correlation time; batch means must find it
    (the naive sd/sqrt(M) is too small by sqrt((1 + phi) / (1 - phi)) = 4.4 at phi = 0.9).
    Over 200 series the mean estimate is within 10 % (sampling spread of 20 batches: ~16 % each)."""
    rng = np.random.default_rng(3)
    phi, s, m = 0.9, 1.0, 20_000
    estimates = []
    for _ in range(200):
        e = rng.normal(0.0, s, m)
        x = np.empty(m)
        x[0] = e[0] / math.sqrt(1 - phi**2)
        for k in range(1, m):
            x[k] = phi * x[k - 1] + e[k]
        estimates.append(batch_means_se(x, 20))
    exact = s / (1 - phi) / math.sqrt(m)
    assert np.mean(estimates) == pytest.approx(exact, rel=0.10)
    naive = math.sqrt(s**2 / (1 - phi**2) / m)
    assert exact / naive == pytest.approx(math.sqrt((1 + phi) / (1 - phi)))


def test_window_statistics_peak_and_work():
    t = np.linspace(0.0, 1.0, 1001)
    f = np.where(t > 0.5, 100.0, 0.0) + 5.0 * np.sin(2 * math.pi * 40 * t)
    stats = window_stats(t, f, 0.5, 1.0, batches=10)
    assert stats["samples"] == 500 and stats["mean"] == pytest.approx(100.0, abs=0.05)
    assert stats["sd"] == pytest.approx(5.0 / math.sqrt(2), rel=0.01)  # sd of a sine of amplitude 5
    assert stats["se"] < 0.1  # whole periods in each batch: the batch means barely differ
    assert peak([1.0, -7.0, 3.0]) == -7.0
    # work of a constant draught F over the distance v T: F v T
    assert work(t, np.full_like(t, 250.0), 2.0) == pytest.approx(250.0 * 2.0 * 1.0)
    assert travel_window(-0.05, 1.0, 0.3, 0.8) == pytest.approx((0.35, 0.85))


def test_force_components_of_a_tool_moving_along_x_and_y():
    rows = np.array([[0.0, -10.0, 2.0, 3.0, 0, 0, 0, 10.0]])
    c = force_components(rows, (1.0, 0.0, 0.0))
    assert c["draught"][0] == 10.0 and c["vertical"][0] == 3.0 and c["side"][0] == 2.0
    c = force_components(rows, (0.0, 1.0, 0.0))  # travelling along +y: draught -fy, side to the left (-x)
    assert c["draught"][0] == -2.0 and c["side"][0] == 10.0


def test_forward_movement_below_tillage_depth():
    before = np.array([[0.0, 0, 0.10], [0.0, 0, 0.05], [0.0, 0, 0.03], [0.0, 0, 0.02]])
    after = before + np.array([[0.02, 0, 0], [0.004, 0, 0], [0.0009, 0, 0], [-0.01, 0, 0]])
    # tillage plane at z = 0.07: moved forward > 1 mm below it: the one at 0.05 (20 mm below); 0.03 moved 0.9 mm
    assert forward_movement_depth(before, after, 0.07) == pytest.approx(0.02)
    assert forward_movement_depth(before, before, 0.07) == 0.0
    assert forward_movement_depth(before, after, 0.07, band=(0.01, 0.02)) == 0.0  # none started in that band


def test_surface_profile_and_bond_breakage():
    positions = np.array([[0.1, 0.01, 0.05], [0.1, 0.012, 0.07], [0.1, 0.03, 0.04], [0.9, 0.03, 0.2]])
    radii = np.full(4, 0.005)
    y, h = surface_profile(positions, radii, (0, 0, 0), (0.5, 0.04, 0.3), 2)
    assert y == pytest.approx([0.01, 0.03]) and h == pytest.approx([0.075, 0.045])  # the point at x = 0.9 is outside
    assert bond_breakage(75, 100) == pytest.approx(0.25) and math.isnan(bond_breakage(0, 0))
    m = breakage_map([[0.1, 0, 0.05], [0.1, 0, 0.06], [0.9, 0, 0.05]], (0, 0, 0), (1, 1, 0.1), (2, 1))
    assert m.tolist() == [[2], [1]]


def test_soil_surface_is_the_mean_of_the_column_tops():
    # a simple-cubic stack of touching spheres (d = 10 mm), 12 x 6 columns of 3, tops at z = 0.03 m; the columns of
    # soil_surface are 2 diameters wide: 6 x 3 of them, 4 stacks each
    a = 0.01
    g = np.stack(np.meshgrid(np.arange(12), np.arange(6), np.arange(3), indexing="ij"), axis=-1).reshape(-1, 3)
    positions, radii = (g + 0.5) * a, np.full(len(g), a / 2)
    assert soil_surface(positions, radii) == pytest.approx(0.03, abs=1e-12)
    # one sphere resting on top of one stack raises only its column's top, by a diameter: the mean by a / 18
    # (the bed's 99th percentile of tops, bed_surface, would not see it at all: 1 of 217 spheres)
    stray = np.vstack([positions, [[0.005, 0.005, 0.035]]]), np.append(radii, a / 2)
    assert soil_surface(*stray) == pytest.approx(0.03 + a / 18, abs=1e-12)
    # a step: the half x < 0.06 m two layers deeper; over each half its own level, over the whole the mean
    deeper = positions[:, 0] > 0.06
    step = np.vstack([positions, positions[deeper] + [0, 0, 3 * a]]), np.concatenate([radii, radii[deeper]])
    assert soil_surface(*step, (0.0, 0.0), (0.06, 0.06)) == pytest.approx(0.03, abs=1e-12)
    assert soil_surface(*step, (0.06, 0.0), (0.12, 0.06)) == pytest.approx(0.06, abs=1e-12)
    assert soil_surface(*step) == pytest.approx(0.045, abs=1e-12)
    # a rectangle narrower than a column is one column; one with no particle centre in it has no surface
    assert soil_surface(*step, (0.082, 0.022), (0.088, 0.028)) == pytest.approx(0.06, abs=1e-12)
    assert math.isnan(soil_surface(positions, radii, (0.5, 0.5), (0.6, 0.6)))
