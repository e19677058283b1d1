"""A bed from a file: the spheres of a scene whose bed is of kind ``"file"`` (:class:`~warpdem.scene.tree.BedSpec`).

::

    spheres = read_spheres("lab_bed.txt.xz", length_unit="mm")   # centres (N, 3) [m], radii (N,) [m]
    spheres = bed_spheres(scene.bed)                             # the same, cached while the file is unchanged
    r_min, r_max = bed_radius_range(scene.bed)                   # [m], of a bed of any kind
    file_bed_problems(scene)                                     # the file against the bin (validation)

This is the one reader of sphere files. Formats (``BedSpec.file_format``, :data:`~warpdem.scene.tree.BED_FILE_FORMATS`):

- ``"text"``: one sphere a line, columns x y z r separated by white space or commas; ``#`` starts a
  comment. An optional first line names the columns (``x y z r``, ``x,y,z,radius``, ``id x y z
  diameter`` ...): then columns are taken by name (a diameter is halved; other columns are skipped).
  Without one the lines must have exactly the four columns x y z r.
- ``"liggghts_data"``: a LIGGGHTS/LAMMPS data file (``read_data``, ``write_data``) of atom_style sphere
  (LIGGGHTS: granular): its ``Atoms`` section, columns ``atom-ID atom-type diameter density x y z``
  (image flags after them are ignored). The diameter is halved; densities are kept
  (:attr:`Spheres.densities`) but the soil material's density is the one used.
- ``"liggghts_dump"``: a LIGGGHTS/LAMMPS custom dump (``ITEM: ATOMS id type x y z radius ...``): its
  last snapshot, columns by the names of the ``ITEM: ATOMS`` line (x y z or xu yu zu; radius, or
  diameter halved).
- ``"auto"`` (the default): a dump if the file starts with ``ITEM:``, a data file if its header has a
  line ``N atoms``, else text.

Files may be gzip or xz compressed (found by their first bytes, whatever the name). Data and dump
files list their atoms in any order: the spheres are sorted by atom ID. Numbers are in
``BedSpec.file_length_unit`` (metres by default; ``"mm"``, ``"cm"``, ``"in"``), converted to metres here.
"""

from __future__ import annotations

import dataclasses
import functools
import gzip
import hashlib
import lzma
import math
import os
import re

import numpy as np

from ..interactions.mesh_io import UNITS
from ..measure.soil import bed_surface, overlapping_pairs

__all__ = ["Spheres", "SphereFileError", "read_spheres", "bed_spheres", "bed_radius_range", "file_bed_problems",
           "OVERLAP_LIMIT"]

OVERLAP_LIMIT = 0.2
"""Largest overlap of two spheres of a file bed, and of a sphere with a wall, as a fraction of the (smaller)
radius [-]: a packing read from a file has overlaps of a few per cent; more, and its contact forces would
blow it apart in the first steps (or its numbers are not what the format says)."""


class SphereFileError(ValueError):
    """A sphere file that cannot be read; the message names the file (and the line) and what to do."""


@dataclasses.dataclass(frozen=True, eq=False)
class Spheres:
    """The spheres of a file.

    Attributes:
        path: The file read.
        format: The format it was read as (never ``"auto"``).
        positions: Centres (N, 3) [m], read-only.
        radii: Radii (N,) [m], read-only.
        lines: Line of the file each sphere was read from (N,), 1-based, for messages.
        digest: sha256 of the file's bytes (as stored, compressed or not).
        densities: Particle densities (N,) [kg/m^3] of a data file (else None).
    """

    path: str
    format: str
    positions: np.ndarray
    radii: np.ndarray
    lines: np.ndarray
    digest: str
    densities: np.ndarray | None = None

    @property
    def count(self) -> int:
        """Number of spheres [-]."""
        return int(len(self.radii))


_NAMES = {"x": "x", "xu": "x", "y": "y", "yu": "y", "z": "z", "zu": "z", "r": "radius", "radius": "radius",
          "rad": "radius", "d": "diameter", "diameter": "diameter", "diam": "diameter", "id": "id"}
"""Column names (lower case) of text headers and dump files -> what they hold."""


def _decompressed(raw: bytes) -> bytes:
    if raw[:2] == b"\x1f\x8b":
        return gzip.decompress(raw)
    if raw[:6] == b"\xfd7zXZ\x00":
        return lzma.decompress(raw)
    return raw


def _sniff(lines: list[str]) -> str:
    """The format of a file from its lines (see the module docstring, ``"auto"``)."""
    first = next((line.strip() for line in lines if line.strip()), "")
    if first.startswith("ITEM:"):
        return "liggghts_dump"
    for line in lines[1:60]:  # a data file's header: its title line, then "N atoms", "M atom types", ...
        text = line.split("#")[0].strip()
        if re.fullmatch(r"\d+\s+atoms", text):
            return "liggghts_data"
    return "text"


def _numbers(path: str, rows: list[tuple[int, str]], columns: int) -> np.ndarray:
    """(len(rows), columns) float64 of the numbered lines ``rows``, each of exactly ``columns`` numbers."""
    tokens = " ".join(text for _, text in rows).replace(",", " ").split()
    if len(tokens) != len(rows) * columns:  # find the line
        for number, text in rows:
            parts = text.replace(",", " ").split()
            if len(parts) != columns:
                raise SphereFileError(f"{path}: line {number} has {len(parts)} columns, expected {columns}: "
                                      f"{text.strip()!r}")
    try:
        return np.array(tokens, dtype=np.float64).reshape(len(rows), columns)
    except ValueError:
        for number, text in rows:
            for t in text.replace(",", " ").split():
                try:
                    float(t)
                except ValueError:
                    raise SphereFileError(f"{path}: line {number}: {t!r} is not a number") from None
        raise


def _columns(path: str, names: list[str], where: str) -> dict:
    """Which column holds x, y, z and the radius (or diameter) and id, from column names."""
    found = {}
    for k, name in enumerate(names):
        what = _NAMES.get(re.split(r"[\[(]", name.lower())[0])
        if what is not None and what not in found:
            found[what] = k
    missing = [c for c in ("x", "y", "z") if c not in found]
    if missing or ("radius" not in found and "diameter" not in found):
        raise SphereFileError(f"{path}: {where} names the columns {' '.join(names)}, which lack "
                              f"{' '.join(missing + ([] if 'radius' in found or 'diameter' in found else ['radius']))}"
                              " (columns x y z and radius, or diameter, are needed)")
    return found


def _from_columns(data: np.ndarray, found: dict, sort: bool):
    radius = data[:, found["radius"]] if "radius" in found else 0.5 * data[:, found["diameter"]]
    positions = data[:, [found["x"], found["y"], found["z"]]]
    order = np.argsort(data[:, found["id"]], kind="stable") if sort and "id" in found else np.arange(len(data))
    return positions, radius, order


def _read_text(path: str, lines: list[str]):
    texts = [line.partition("#")[0] for line in lines]
    rows = [(k + 1, text) for k, text in enumerate(texts) if not text.isspace() and text]
    if not rows:
        return np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=np.int64), None
    names = rows[0][1].replace(",", " ").split()
    header = any(re.match(r"[A-Za-z_]", t) and not re.fullmatch(r"(?i)[+-]?(nan|inf(inity)?)", t) for t in names)
    if header:
        names = [t for t in names if not re.fullmatch(r"[\[(].*[\])]", t)]  # units such as "[m]" are not columns
        found = _columns(path, names, f"the header on line {rows[0][0]}")
        rows = rows[1:]
        data = _numbers(path, rows, len(names))
    else:
        found = {"x": 0, "y": 1, "z": 2, "radius": 3}
        first = len(rows[0][1].replace(",", " ").split())
        if first != 4:
            raise SphereFileError(f"{path}: line {rows[0][0]} has {first} columns: without a header line naming the "
                                  "columns (e.g. 'x y z r' or 'id x y z diameter'), lines must be x y z r")
        data = _numbers(path, rows, 4)
    positions, radii, _ = _from_columns(data, found, sort=False)
    return positions, radii, np.array([k for k, _ in rows], dtype=np.int64), None


def _read_data(path: str, lines: list[str]):
    """The Atoms section of a LAMMPS/LIGGGHTS data file of atom_style sphere (granular)."""
    count = None
    start = None
    for k, line in enumerate(lines[1:], start=1):  # the first line is the title
        text = line.split("#")[0].strip()
        match = re.fullmatch(r"(\d+)\s+atoms", text)
        if match:
            count = int(match.group(1))
        if text == "Atoms":
            start = k
            style = line.split("#", 1)[1].strip() if "#" in line else ""
            if style and style.split()[0] not in ("sphere", "granular"):
                raise SphereFileError(f"{path}: line {k + 1}: the Atoms section is of atom_style '{style}': only "
                                      "sphere (granular) is read, columns atom-ID atom-type diameter density x y z")
            break
    if start is None:
        raise SphereFileError(f"{path}: no 'Atoms' section (a LIGGGHTS data file of atom_style sphere is expected)")
    rows = []
    for k in range(start + 1, len(lines)):
        text = lines[k].split("#")[0].strip()
        if not text:
            continue
        if re.match(r"[A-Za-z]", text):  # the next section (Velocities, Bonds, ...)
            break
        rows.append((k + 1, text))
    if count is not None and len(rows) != count:
        raise SphereFileError(f"{path}: the header says {count} atoms, the Atoms section has {len(rows)} lines")
    if not rows:
        return np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=np.int64), None
    width = len(rows[0][1].split())
    if width not in (7, 10):
        raise SphereFileError(f"{path}: line {rows[0][0]} has {width} columns: atom_style sphere has 7 "
                              "(atom-ID atom-type diameter density x y z) or 10 (and image flags ix iy iz)")
    data = _numbers(path, rows, width)
    found = {"id": 0, "diameter": 2, "x": 4, "y": 5, "z": 6}
    positions, radii, order = _from_columns(data, found, sort=True)
    return positions[order], radii[order], np.array([k for k, _ in rows], dtype=np.int64)[order], data[order, 3]


def _read_dump(path: str, lines: list[str]):
    """The last snapshot of a LAMMPS/LIGGGHTS custom dump file."""
    heads = [k for k, line in enumerate(lines) if line.startswith("ITEM: ATOMS")]
    if not heads:
        raise SphereFileError(f"{path}: no 'ITEM: ATOMS' line (a LIGGGHTS custom dump is expected)")
    head = heads[-1]
    counts = [k for k in range(head) if lines[k].startswith("ITEM: NUMBER OF ATOMS")]
    if not counts:
        raise SphereFileError(f"{path}: no 'ITEM: NUMBER OF ATOMS' line before line {head + 1}")
    try:
        count = int(lines[counts[-1] + 1].split()[0])
    except (IndexError, ValueError):
        raise SphereFileError(f"{path}: line {counts[-1] + 2}: no atom count after 'ITEM: NUMBER OF ATOMS'") from None
    names = lines[head].split()[2:]
    if any(n in ("xs", "ys", "zs") for n in names) and not any(n in ("x", "xu") for n in names):
        raise SphereFileError(f"{path}: line {head + 1}: scaled coordinates (xs ys zs) are not read: dump x y z")
    found = _columns(path, names, f"line {head + 1}")
    rows = [(k + 1, lines[k]) for k in range(head + 1, min(head + 1 + count, len(lines)))]
    if len(rows) != count:
        raise SphereFileError(f"{path}: the last snapshot has {len(rows)} of its {count} atoms (a truncated file?)")
    data = _numbers(path, rows, len(names))
    positions, radii, order = _from_columns(data, found, sort=True)
    return positions[order], radii[order], np.array([k for k, _ in rows], dtype=np.int64)[order], None


_READERS = {"text": _read_text, "liggghts_data": _read_data, "liggghts_dump": _read_dump}


def read_spheres(path, *, file_format: str = "auto", length_unit: str = "m") -> Spheres:
    """The spheres of a file (formats in the module docstring), in metres.

    Args:
        path: The file (optionally gzip or xz compressed).
        file_format: ``"auto"``, ``"text"``, ``"liggghts_data"`` or ``"liggghts_dump"``.
        length_unit: Unit of the file's lengths: ``"m"``, ``"cm"``, ``"mm"`` or ``"in"``.

    Raises:
        SphereFileError: the file is missing or unreadable, or not of its format (naming the file and line).
    """
    path = os.fspath(path)
    if file_format != "auto" and file_format not in _READERS:
        raise SphereFileError(f"{path}: unknown file format '{file_format}' (choose one of: auto, "
                              f"{', '.join(_READERS)})")
    if length_unit not in UNITS:
        raise SphereFileError(f"{path}: unknown length unit '{length_unit}' (choose one of: {', '.join(UNITS)})")
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except FileNotFoundError:
        raise SphereFileError(f"{path}: no such file (a relative path in a scene file is relative to the scene "
                              "file's folder)") from None
    except OSError as exc:
        raise SphereFileError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    try:
        text = _decompressed(raw).decode("utf-8", errors="replace")
    except (OSError, EOFError, lzma.LZMAError) as exc:
        raise SphereFileError(f"{path}: a damaged compressed file ({exc})") from None
    lines = text.splitlines()
    chosen = _sniff(lines) if file_format == "auto" else file_format
    positions, radii, numbers, densities = _READERS[chosen](path, lines)
    scale = UNITS[length_unit]
    positions, radii = positions * scale, radii * scale
    for a in (positions, radii, numbers) + ((densities,) if densities is not None else ()):
        a.setflags(write=False)
    return Spheres(path, chosen, positions, radii, numbers, hashlib.sha256(raw).hexdigest(), densities)


@functools.lru_cache(maxsize=8)
def _cached(path: str, stamp: tuple, file_format: str, length_unit: str) -> Spheres:
    return read_spheres(path, file_format=file_format, length_unit=length_unit)


def bed_spheres(bed) -> Spheres:
    """The spheres of a bed of kind ``"file"``, read once while the file keeps its size and modification time.

    Raises:
        SphereFileError: as :func:`read_spheres`.
    """
    path = os.path.abspath(os.fspath(bed.file))
    try:
        stat = os.stat(path)
        stamp = (stat.st_mtime_ns, stat.st_size)
    except OSError:
        return read_spheres(path, file_format=bed.file_format, length_unit=bed.file_length_unit)  # raises
    return _cached(path, stamp, bed.file_format, bed.file_length_unit)


def bed_radius_range(bed) -> tuple[float, float]:
    """The smallest and largest radius of a bed [m]: ``radius_min``, ``radius_max`` of a generated bed, the
    file's of a file bed."""
    if bed.kind != "file":
        return float(bed.radius_min), float(bed.radius_max)
    radii = bed_spheres(bed).radii
    return float(radii.min()), float(radii.max())


# ---------------------------------------------------------------------------------------------
# validation


def _where(spheres: Spheres, k: int) -> str:
    p = spheres.positions[k]
    return (f"line {int(spheres.lines[k])}: centre ({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g}) m, "
            f"r = {spheres.radii[k]:.4g} m")


def _unit_hint(spheres: Spheres, bin_size: np.ndarray, unit: str) -> str:
    """'units off by 1000?' and the unit that would fit, when the spheres span far more (or less) than the bin."""
    p, r = spheres.positions, spheres.radii[:, None]
    span = (p + r).max(axis=0) - (p - r).min(axis=0)
    ratio = float(np.max(span[:2] / bin_size[:2]))
    if 0.01 <= ratio <= 3.0:
        return ""
    guess = min(UNITS, key=lambda u: abs(math.log(ratio * UNITS[u] / UNITS[unit])))  # the unit that fills the bin
    factor = UNITS[unit] / UNITS[guess] if guess != unit else 10.0 ** round(math.log10(ratio))  # about
    sizes = " x ".join(f"{v:.4g}" for v in span)
    fix = (f"if the file's numbers are in {guess}, set bed.file_length_unit = '{guess}'" if guess != unit else
           f"check the file's length unit (bed.file_length_unit = '{unit}'; {', '.join(UNITS)} are known)")
    return (f"; units off by {max(factor, 1.0 / factor):.4g}? the spheres span {sizes} m, the bin is "
            f"{' x '.join(f'{v:.4g}' for v in bin_size)} m: {fix}")


def _content_problems(spheres: Spheres, bin_size: tuple, unit: str) -> list[str]:
    """What is wrong with a file's spheres in a bin of ``bin_size`` (length, width, height) [m]: the first problem
    found, in the order of the checks (each assumes the ones before it passed)."""
    path, p, r = spheres.path, spheres.positions, spheres.radii
    if spheres.count == 0:
        return [f"{path}: holds no spheres (read as {spheres.format})"]
    bad = ~(np.isfinite(p).all(axis=1) & np.isfinite(r))
    if bad.any():
        return [f"{path}: {int(bad.sum())} of {spheres.count} spheres have a coordinate or radius that is not a finite "
                f"number (first on line {int(spheres.lines[np.flatnonzero(bad)[0]])})"]
    if (r <= 0).any():
        return [f"{path}: {int((r <= 0).sum())} of {spheres.count} spheres have a radius <= 0 (first: "
                f"{_where(spheres, int(np.flatnonzero(r <= 0)[0]))})"]
    size = np.asarray(bin_size, dtype=np.float64)
    # how far each sphere reaches through the four walls and the floor [m]
    through = np.stack([r - p[:, 0], p[:, 0] + r - size[0], r - p[:, 1], p[:, 1] + r - size[1], r - p[:, 2]], axis=1)
    names = ("the wall x = 0", f"the wall x = {size[0]:.4g} m", "the wall y = 0", f"the wall y = {size[1]:.4g} m",
             "the floor z = 0")
    depth = through.max(axis=1)
    outside = depth > OVERLAP_LIMIT * r
    hint = _unit_hint(spheres, size, unit)
    if outside.any():
        worst = int(np.argmax(depth / r))
        centres_in = bool(((p[:, :2] >= 0) & (p[:, :2] <= size[:2])).all() and (p[:, 2] >= 0).all())
        if hint:
            fix = hint
        elif centres_in:
            fix = ": every centre lies in the bin, so the radii are too large" + (
                " (if the fourth column is a diameter, name the columns in a first line 'x y z diameter')"
                if spheres.format == "text" else "")
        else:
            fix = ": move the spheres or enlarge the bin (bin.length, bin.width)"
        return [f"{path}: {int(outside.sum())} of {spheres.count} spheres lie outside the bin (more than "
                f"{OVERLAP_LIMIT * 100:g} % of their radius through a wall or the floor; worst: "
                f"{_where(spheres, worst)}, {depth[worst]:.4g} m through {names[int(np.argmax(through[worst]))]}){fix}"]
    if hint:
        return [f"{path}: the bed is not the size of the bin{hint}"]
    surface = bed_surface(p, r)
    if surface > size[2]:
        return [f"{path}: the bed's surface is at z = {surface:.4g} m, above the bin's walls "
                f"(bin.height = {size[2]:.4g} m)"]
    i, j, delta = overlapping_pairs(p, r)
    fraction = delta / np.minimum(r[i], r[j])
    heavy = fraction > OVERLAP_LIMIT
    if heavy.any():
        worst = int(np.argmax(fraction))
        return [f"{path}: {int(heavy.sum())} pairs of spheres overlap by more than {OVERLAP_LIMIT * 100:g} % of the "
                f"smaller radius (worst: lines {int(spheres.lines[i[worst]])} and {int(spheres.lines[j[worst]])}, "
                f"by {fraction[worst] * 100:.0f} %): a bed from a file must be a packing, or its contact forces blow "
                "it apart; check that the radius column is not a diameter, or settle the bed again where it was made"]
    return []


@functools.lru_cache(maxsize=8)
def _checked(spheres: Spheres, bin_size: tuple, unit: str) -> tuple:
    return tuple(_content_problems(spheres, bin_size, unit))


def file_bed_problems(scene) -> list[str]:
    """Every problem of a file bed (kind ``"file"``) in its scene's bin, as messages naming the file: a
    missing, unreadable or empty file, non-finite or non-positive radii, spheres outside the bin (with
    a unit hint where the bed's size is far from the bin's), a surface above the walls, and pairs that
    overlap by more than :data:`OVERLAP_LIMIT`. Checked once per file and bin (cached)."""
    bed, b = scene.bed, scene.bin
    try:
        spheres = bed_spheres(bed)
    except SphereFileError as exc:
        return [str(exc)]
    return list(_checked(spheres, (float(b.length), float(b.width), float(b.height)), bed.file_length_unit))
