"""A bed from a file (BedSpec kind "file", warpdem/scene/file_bed.py): the three formats read back what was
written, the scene's USD attributes round-trip, a run starts from the file's spheres, the bed cache follows
the file's content, and every bad file is refused before any simulation, naming warpdem:bed:file."""

import dataclasses
import gzip
import lzma
import os
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from sweep_helpers import tiny_scene  # noqa: E402

from warpdem.scene import BedSpec, SceneError, validate  # noqa: E402
from warpdem.scene.build import bed_key, bed_placement, make_bed  # noqa: E402
from warpdem.scene.file_bed import SphereFileError, bed_radius_range, read_spheres  # noqa: E402
from warpdem.scene.usd import load_scene, save_scene, scene_text  # noqa: E402

SPACING = 0.0105  # [m] lattice spacing of the test bed: > the largest diameter 0.01 m plus twice the jitter
JITTER = 2e-4  # [m]


def lattice_spheres(nx=15, ny=5, nz=4, seed=7):
    """A loose packing that fits tiny_scene's bin (0.16 x 0.06 x 0.1 m): a jittered simple-cubic lattice of
    radii 4-5 mm, no two spheres touching (nearest centres >= SPACING - 2 JITTER = 10.1 mm > 10 mm), every
    sphere inside the walls (centre >= SPACING / 2 - JITTER = 5.05 mm from a wall > r). Full-precision
    doubles, so that an exact round trip is a real test of the reader."""
    rng = np.random.default_rng(seed)
    grid = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"), axis=-1).reshape(-1, 3)
    positions = (grid + 0.5) * SPACING + rng.uniform(-JITTER, JITTER, (len(grid), 3))
    radii = rng.uniform(0.004, 0.005, len(grid))
    return positions, radii


def write_text(path, positions, radii, *, sep=" ", header=None, diameter=False, opener=open):
    lines = ["# a lab bed: x y z r [m]", ""] + ([header] if header else [])
    for p, r in zip(positions, radii):
        lines.append(sep.join(repr(float(v)) for v in (*p, 2 * r if diameter else r)) + "   # a sphere")
    with opener(path, "wt") as f:
        f.write("\n".join(lines) + "\n")
    return path


def write_data(path, positions, radii, density=2600.0, order=None):
    """A LIGGGHTS data file (atom_style sphere: atom-ID atom-type diameter density x y z), atoms listed in ``order``."""
    n = len(radii)
    order = np.arange(n) if order is None else order
    positions, radii = positions.tolist(), radii.tolist()  # Python floats: repr() is the shortest exact decimal
    lines = ["LIGGGHTS data file written by hand", "", f"{n} atoms", "1 atom types", "",
             "0 0.16 xlo xhi", "0 0.06 ylo yhi", "0 0.1 zlo zhi", "", "Atoms # sphere", ""]
    lines += [f"{k + 1} 1 {2 * radii[k]!r} {density!r} {positions[k][0]!r} {positions[k][1]!r} {positions[k][2]!r}"
              for k in order]
    lines += ["", "Velocities", ""] + [f"{k + 1} 0 0 0 0 0 0" for k in order]
    Path(path).write_text("\n".join(lines) + "\n")
    return path


def write_dump(path, positions, radii, order):
    """A LIGGGHTS custom dump of two snapshots (the first of other positions), atoms listed in ``order``."""
    n = len(radii)
    positions, radii = positions.tolist(), radii.tolist()
    lines = []
    for step, shift in ((0, 0.01), (1000, 0.0)):
        lines += ["ITEM: TIMESTEP", str(step), "ITEM: NUMBER OF ATOMS", str(n), "ITEM: BOX BOUNDS ff ff ff",
                  "0 0.16", "0 0.06", "0 0.1", "ITEM: ATOMS id type x y z vx vy vz radius"]
        lines += [f"{k + 1} 1 {positions[k][0] + shift!r} {positions[k][1]!r} {positions[k][2]!r} 0 0 0 {radii[k]!r}"
                  for k in order]
    Path(path).write_text("\n".join(lines) + "\n")
    return path


def file_scene(path, **bed):
    """tiny_scene with its bed from ``path``, used as it is (settle_time 0) unless told."""
    scene = tiny_scene()
    scene.bed = BedSpec(kind="file", file=str(path), **{"settle_time": 0.0, **bed})
    return scene


def assert_same_spheres(spheres, positions, radii):
    # the file holds repr() of each double: reading it back is exact (1e-12 leaves room for nothing else)
    np.testing.assert_allclose(spheres.positions, positions, rtol=1e-12, atol=0)
    np.testing.assert_allclose(spheres.radii, radii, rtol=1e-12, atol=0)


# ---------------------------------------------------------------------------------------------
# reading


def test_text_files_read_back_what_was_written(tmp_path):
    positions, radii = lattice_spheres()
    plain = read_spheres(write_text(tmp_path / "bed.txt", positions, radii))
    assert plain.format == "text" and plain.count == len(radii)
    assert_same_spheres(plain, positions, radii)
    assert plain.lines[0] == 3  # two comment / blank lines above the first sphere
    # commas and a header naming a diameter column (halved), gzip compressed whatever the name
    csv = read_spheres(write_text(tmp_path / "bed.csv", positions, radii, sep=",", header="x,y,z,diameter",
                                  diameter=True, opener=gzip.open))
    assert_same_spheres(csv, positions, radii)
    xz = read_spheres(write_text(tmp_path / "bed.txt.xz", positions, radii, header="x y z radius [m]",
                                 opener=lzma.open))
    assert_same_spheres(xz, positions, radii)
    # millimetres: every length times 1e-3
    mm = read_spheres(write_text(tmp_path / "bed_mm.txt", positions * 1e3, radii * 1e3), length_unit="mm")
    np.testing.assert_allclose(mm.positions, positions, rtol=1e-12)
    np.testing.assert_allclose(mm.radii, radii, rtol=1e-12)


def test_liggghts_data_and_dump_files_read_back_in_atom_id_order(tmp_path):
    positions, radii = lattice_spheres()
    shuffled = np.random.default_rng(3).permutation(len(radii))  # write_data lists atoms in any order
    data = read_spheres(write_data(tmp_path / "data.bed", positions, radii, order=shuffled))
    assert data.format == "liggghts_data"  # by its content: the "N atoms" header line
    assert_same_spheres(data, positions, radii)  # the diameter column halved, sorted by atom-ID
    assert np.array_equal(data.densities, np.full(len(radii), 2600.0))
    dump = read_spheres(write_dump(tmp_path / "bed.dump", positions, radii, shuffled))
    assert dump.format == "liggghts_dump"
    assert_same_spheres(dump, positions, radii)  # the last snapshot (the first is shifted 10 mm in x)


def test_unreadable_files_are_refused_naming_the_file_and_line(tmp_path):
    positions, radii = lattice_spheres(2, 2, 1)
    bad = write_text(tmp_path / "bad.txt", positions, radii)
    bad.write_text(bad.read_text().replace(repr(float(positions[2, 1])), "0.0l2", 1))
    with pytest.raises(SphereFileError, match=r"bad\.txt: line 5: '0\.0l2' is not a number"):
        read_spheres(bad)
    five = tmp_path / "five.txt"
    five.write_text("0.1 0.02 0.01 0.004 7\n")
    with pytest.raises(SphereFileError, match="without a header line naming the columns"):
        read_spheres(five)
    data = write_data(tmp_path / "short.data", positions, radii)
    data.write_text(data.read_text().replace("4 atoms", "5 atoms"))
    with pytest.raises(SphereFileError, match=r"short\.data: the header says 5 atoms, the Atoms section has 4"):
        read_spheres(data)


# ---------------------------------------------------------------------------------------------
# scenes


def test_usd_attributes_round_trip_and_a_relative_path_resolves_against_the_scene_folder(tmp_path):
    positions, radii = lattice_spheres()
    (tmp_path / "beds").mkdir()
    path = write_text(tmp_path / "beds" / "lab.txt", positions * 1e3, radii * 1e3)
    scene = file_scene(path, file_format="text", file_length_unit="mm", settle_time=0.05, settle_friction=0.2)
    loaded = load_scene(save_scene(scene, tmp_path / "scene.usda"))
    assert loaded.bed == scene.bed and loaded == scene
    text = (tmp_path / "scene.usda").read_text()
    assert f"asset warpdem:bed:file = @{path}@" in text and 'warpdem:bed:fileLengthUnit = "mm"' in text
    assert "radiusMin" not in text and "fillHeight" not in text  # a file bed reads neither
    assert "warpdem:bed:file" not in scene_text(tiny_scene())  # a poured bed is written as before
    # a hand-written scene names its bed relative to its own folder; the scene read holds the resolved path
    (tmp_path / "elsewhere").mkdir()
    moved = tmp_path / "elsewhere" / "scene.usda"
    moved.write_text(text.replace(f"@{path}@", "@../beds/lab.txt@"))
    assert load_scene(moved).bed.file == str(path)
    assert bed_radius_range(load_scene(moved).bed) == pytest.approx((radii.min(), radii.max()), rel=1e-12)


def test_a_run_from_a_file_bed_starts_from_the_files_spheres(tmp_path):
    from warpdem.measure.soil import bed_surface
    from warpdem.scene.build import make_tool
    from warpdem.scene.placement import tool_surfaces
    from warpdem.scene.results import read_frame
    from warpdem.scene.runner import Progress, run_scene

    positions, radii = lattice_spheres()
    scene = file_scene(write_text(tmp_path / "bed.txt", positions, radii))
    scene.run = dataclasses.replace(scene.run, duration=0.01, output_interval=0.01)  # one frame, 250 steps
    result = run_scene(scene, tmp_path / "out", device="cpu", progress=Progress(enabled=False), previews=False)
    first = read_frame(result.usd, 0)["positions"]
    # frame 0 is the file's spheres (as float32, as the simulation holds them), in file order, less those the
    # blade overlaps at its start: the float32 rows must match file rows exactly, in increasing order
    rows = {tuple(p): k for k, p in enumerate(positions.astype(np.float32))}
    kept = np.array([rows[tuple(p)] for p in first])
    assert np.all(np.diff(kept) > 0) and result.report["particle_count"] == len(kept)
    removed = np.setdiff1d(np.arange(len(radii)), kept)
    assert 0 < len(removed) < 40  # the blade's 30 mm x 8 mm x 25 mm section near x = 0.03 m
    # placed on the soil surface over its path: the mean of column tops, each one of the lattice's top layer
    placed_on = result.report["tool_surfaces_m"][0]
    tops = (positions[:, 2] + radii)[positions[:, 2] > 3 * SPACING]
    assert tops.min() < placed_on < tops.max()
    expected = tool_surfaces(scene, positions, radii, bed_surface(positions, radii))[0]
    assert placed_on == pytest.approx(expected, rel=1e-7)
    tool = make_tool(scene.tools[0], placed_on, scene.bin.width)
    lower, upper = tool.vertices.min(axis=0), tool.vertices.max(axis=0)
    inside = np.all((positions[removed] > lower - radii[removed, None])
                    & (positions[removed] < upper + radii[removed, None]), axis=1)
    assert inside.all()  # every sphere removed touches the blade's box
    assert result.report["bed_settled_for_s"] == 0.0
    assert result.report["bed_surface_m"] == pytest.approx(bed_surface(positions, radii), rel=1e-12)


def test_the_bed_cache_follows_the_files_content_not_its_path(tmp_path):
    positions, radii = lattice_spheres(4, 3, 4)
    a = file_scene(write_text(tmp_path / "a.txt", positions, radii))
    copy = file_scene(write_text(tmp_path / "copy.txt", positions, radii))
    assert bed_key(copy) == bed_key(a)  # the same spheres elsewhere: the same bed
    assert bed_key(dataclasses.replace(a, bed=dataclasses.replace(a.bed, settle_time=0.1))) != bed_key(a)
    first = make_bed(a, cache_dir=tmp_path / "cache")
    np.testing.assert_array_equal(first.positions, positions.astype(np.float32))  # settle_time 0: as in the file
    before = bed_key(a)
    positions[0, 2] += 1e-4  # the lab edits one sphere: another bed, settled (here: taken) anew
    write_text(tmp_path / "a.txt", positions, radii)
    os.utime(tmp_path / "a.txt", ns=(1, 1))  # a new modification time even on a coarse clock
    assert bed_key(a) != before
    second = make_bed(a, cache_dir=tmp_path / "cache")
    assert second.positions[0, 2] == np.float32(positions[0, 2])
    assert len(list((tmp_path / "cache").glob("bed-*.npz"))) == 2
    assert np.array_equal(bed_placement(a)[1], radii)


def test_a_file_bed_with_a_settle_time_settles_under_gravity(tmp_path):
    """Lifted 1 mm off the floor, with 0.1 mm or more between neighbours, the spheres fall freely for the 4 ms
    of settling: each falls g t^2 / 2 = 78.5 um (the integrator's sum over 100 steps: 1 % more) at v = -g t."""
    positions, radii = lattice_spheres(4, 3, 2)
    positions[:, 2] += 1e-3
    scene = file_scene(write_text(tmp_path / "bed.txt", positions, radii), settle_time=0.004)
    scene.tools[0].depth = 0.01  # two layers: a shallow cut
    bed = make_bed(scene, device="cpu")
    t, g = 0.004, 9.81
    assert bed.settled_for == pytest.approx(t, rel=1e-9)
    np.testing.assert_allclose(positions[:, 2] - bed.positions[:, 2], 0.5 * g * t**2, rtol=0.02)
    np.testing.assert_allclose(bed.velocities[:, 2], -g * t, rtol=1e-3)
    np.testing.assert_allclose(bed.positions[:, :2], positions[:, :2], atol=1e-7)  # straight down


def test_warpdem_info_describes_a_file_bed(tmp_path, capsys):
    from warpdem.cli import main
    from warpdem.measure.soil import bed_surface
    from warpdem.scene.build import bed_control_volume

    positions, radii = lattice_spheres(seed=2)
    scene = file_scene(write_text(tmp_path / "bed.txt", positions, radii))
    assert main(["info", str(save_scene(scene, tmp_path / "s.usda"))]) == 0
    out = capsys.readouterr().out
    assert f"300 spheres, radii {radii.min():.4g}-{radii.max():.4g} m" in out and "used as it is" in out
    porosity = float(out.split("porosity of its middle ")[1].split()[0])
    # the reference: Monte Carlo over the bed's middle (100,000 points: standard error 0.0014), against info's
    # grid of cells a quarter of the smallest radius wide (its error: about 0.001 here)
    lower, upper = bed_control_volume(scene, bed_surface(positions, radii))
    points = np.random.default_rng(0).uniform(lower, upper, (100_000, 3))
    solid = np.zeros(len(points), dtype=bool)
    for centre, r in zip(positions, radii):
        solid |= ((points - centre) ** 2).sum(axis=1) < r * r
    assert porosity == pytest.approx(1.0 - solid.mean(), abs=0.008)
    assert 0.6 < porosity < 0.8  # a loose lattice: 1 - (4/3 pi r^3) / s^3 = 0.65 to 0.70 for r = 4.5 +- 0.5 mm
    # where the blade goes on it: on the mean of the column tops over its strip, each a top of the lattice's top layer
    line = next(x for x in out.splitlines() if x.strip().startswith(f"{scene.tools[0].name}: soil surface z = "))
    surface = float(line.split("soil surface z = ")[1].split()[0])
    tops = (positions[:, 2] + radii)[positions[:, 2] > 3 * SPACING]
    assert tops.min() < surface < tops.max() and f"lowest point at z = {surface - scene.tools[0].depth:.4g} m" in line


# ---------------------------------------------------------------------------------------------
# validation: every bad file refused by the loader, naming the attribute and the file, before any simulation


def refused(tmp_path, scene) -> str:
    """The loader's message for ``scene`` saved to a .usda of its own (which must be refused)."""
    path = save_scene(scene, tmp_path / f"scene-{Path(scene.bed.file).stem}.usda")
    with pytest.raises(SceneError) as info:
        load_scene(path)
    message = str(info.value)
    assert "/Scene/Bed: warpdem:bed:file: " in message, message
    return message


def test_bad_bed_files_are_refused_before_any_simulation(tmp_path, monkeypatch):
    from warpdem.engine import simulation
    from warpdem.scene.runner import Progress, run_scene

    def no_simulation(*args, **kwargs):
        raise AssertionError("a simulation was started for an invalid scene")

    monkeypatch.setattr(simulation.Simulation, "__init__", no_simulation)
    positions, radii = lattice_spheres()

    missing = file_scene(tmp_path / "nowhere.txt")
    assert "nowhere.txt: no such file" in refused(tmp_path, missing)

    mm = file_scene(write_text(tmp_path / "mm.txt", positions * 1e3, radii * 1e3))  # a mm file read as m
    message = refused(tmp_path, mm)
    assert "300 of 300 spheres lie outside the bin" in message and "units off by 1000?" in message
    assert "set bed.file_length_unit = 'mm'" in message
    validate(dataclasses.replace(mm, bed=dataclasses.replace(mm.bed, file_length_unit="mm")))  # with the unit: fine

    out = positions.copy()
    out[[10, 20], 0] += [0.20, -0.03]  # two spheres moved past the end walls; the first by far the worst
    message = refused(tmp_path, file_scene(write_text(tmp_path / "out.txt", out, radii)))
    assert "2 of 300 spheres lie outside the bin" in message and "worst: line 13:" in message
    assert "units off" not in message

    overlapping = positions.copy()
    for k in (5, 50, 150):  # three spheres moved onto their upper neighbour: centres half a diameter apart
        overlapping[k] = positions[k + 1] - [0.0, 0.0, 0.5 * (radii[k] + radii[k + 1])]
    message = refused(tmp_path, file_scene(write_text(tmp_path / "overlap.txt", overlapping, radii)))
    assert "3 pairs of spheres overlap by more than 20 % of the smaller radius" in message

    tall = file_scene(write_text(tmp_path / "tall.txt", positions, radii))
    tall.bin = dataclasses.replace(tall.bin, height=0.03)  # the lattice's top is at about 0.042 m
    assert "above the bin's walls (bin.height = 0.03 m)" in refused(tmp_path, tall)

    bad_radius = radii.copy()
    bad_radius[7] = -0.004
    message = refused(tmp_path, file_scene(write_text(tmp_path / "neg.txt", positions, bad_radius)))
    assert "1 of 300 spheres have a radius <= 0 (first: line 10:" in message

    # the same scenes in Python: the run refuses them (SceneError naming bed.file) before settling or stepping
    for scene in (missing, mm):
        with pytest.raises(SceneError, match=r"bed\.file: "):
            run_scene(scene, tmp_path / "run", device="cpu", progress=Progress(enabled=False))
    assert not (tmp_path / "run").exists()  # refused before the output folder is even made


def test_a_file_bed_takes_no_radii_and_a_poured_bed_no_file(tmp_path):
    positions, radii = lattice_spheres(2, 2, 1)
    text = scene_text(file_scene(write_text(tmp_path / "bed.txt", positions, radii)))
    path = tmp_path / "radii.usda"  # one file a case: a stage still open elsewhere keeps its layer's old text
    kind = 'custom token warpdem:bed:kind = "file"'
    path.write_text(text.replace(kind, kind + "\n        custom double warpdem:bed:radiusMin = 0.004"))
    with pytest.raises(SceneError, match="warpdem:bed:radiusMin: is not read by a bed of kind 'file'"):
        load_scene(path)
    path = tmp_path / "poured.usda"
    path.write_text(text.replace('custom token warpdem:bed:kind = "file"', 'custom token warpdem:bed:kind = "poured"'))
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert "warpdem:bed:file: is not read by a bed of kind 'poured'" in str(info.value)
    assert "warpdem:bed:radiusMin: missing" in str(info.value)
    path = tmp_path / "string.usda"
    path.write_text(text.replace("asset warpdem:bed:file", "string warpdem:bed:file").replace(
        f"@{tmp_path / 'bed.txt'}@", f'"{tmp_path / "bed.txt"}"'))
    with pytest.raises(SceneError, match="declare it `asset warpdem:bed:file = @"):
        load_scene(path)
