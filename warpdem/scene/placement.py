"""Where the tools are, and where they go, against the soil bin: the one check of placement and travel.

Every run path (the ``warpdem`` command, :func:`warpdem.scene.runner.run_scene`, sweeps that
call it) validates the scene through :func:`warpdem.scene.tree.problems`, which ends with
:func:`placement_problems`, so a tool that would miss the soil, cut into the floor, pass a
side wall or run into the end wall is refused before the bed settles, with the tool, the
value and what to change::

    tools.blade.speed: travel 0.36 m (2 m/s x 0.18 s) takes the tool's front to x = 0.41 m,
        past the bin's end wall at x = 0.3 m ...: shorten run.duration to <= 0.12 s or lower the speed ...

The tool is placed as :func:`warpdem.scene.build.make_tool` places it (:func:`placed_mesh`):
its lowest point ``depth`` below the soil surface, its foremost point at ``start_x``, centred
across at the centreline plus ``lateral_offset``. Before settling the surface is taken as the
bed's ``fill_height`` (the settled surface is close to it); after settling,
:func:`warpdem.scene.build.build_simulation` checks again with each tool's settled soil surface
(:func:`tool_surfaces`: by default the mean of the column tops, as the cross-code cases measure the depth).

What counts is the part of the tool below the bed surface (the part that meets particles;
a blade's upper end may lean out over a wall) swept over the run: the start pose moved by
velocity x simulated time (the box of a translated mesh is spanned by its two end poses). A
spinning tool counts whole, each vertex on its full circle about the spin axis. Clearances:
the tool's lowest point stays one particle radius above the floor and its front one particle
diameter short of the end wall (grains caught in a narrower gap are crushed: the overlap
guard would stop the run).
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math

import numpy as np

from .file_bed import bed_radius_range

__all__ = ["placed_mesh", "placement_problems", "shape_parameter_problems", "surface_estimate", "swept_box",
           "tool_surfaces"]


def surface_estimate(scene) -> float:
    """The bed surface [m] assumed before settling: the bed's fill height (a file bed's: its file's surface)."""
    if scene.bed.kind == "file":
        from ..measure.soil import bed_surface
        from .file_bed import bed_spheres

        spheres = bed_spheres(scene.bed)
        return bed_surface(spheres.positions, spheres.radii)
    return float(scene.bed.fill_height)


@functools.lru_cache(maxsize=16)
def _shape_mesh(shape: str, geometry: tuple) -> tuple[np.ndarray, np.ndarray]:
    from ..interactions import tool_shapes

    vertices, triangles = getattr(tool_shapes, shape)(**dict(geometry))
    return np.asarray(vertices, dtype=np.float64), np.asarray(triangles, dtype=np.int32)


def _tool_mesh(tool) -> tuple[np.ndarray, np.ndarray]:
    """The tool's mesh in its own frame (parametric shapes cached: validation runs several times a run)."""
    if tool.shape == "mesh":
        return np.asarray(tool.mesh_vertices, dtype=np.float64), np.asarray(tool.mesh_triangles, dtype=np.int32)
    return _shape_mesh(tool.shape, tuple(sorted(tool.geometry.items())))


def placed_mesh(tool, surface: float, bin_width: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices (V, 3) [m] of the tool at t = 0 in the bin's frame, its triangles (T, 3), and its
    reference point [m]: x = start_x, y = bin centreline + lateral_offset, z = surface - depth."""
    vertices, triangles = _tool_mesh(tool)
    reference = np.array([tool.start_x, 0.5 * bin_width + tool.lateral_offset, surface - tool.depth])
    v = vertices.copy()
    v[:, 2] += reference[2] - v[:, 2].min()
    v[:, 0] += reference[0] - v[:, 0].max()
    v[:, 1] += reference[1] - 0.5 * (v[:, 1].min() + v[:, 1].max())
    return v, triangles.copy(), reference


def shape_parameter_problems(tool, path: str) -> list:
    """Geometry keys a parametric shape does not take (with the nearest it does) or needs and lacks."""
    import difflib

    from ..interactions import tool_shapes
    from .tree import Problem

    signature = inspect.signature(getattr(tool_shapes, tool.shape))
    known = list(signature.parameters)
    out = []
    for key in tool.geometry:
        if key not in signature.parameters:
            near = difflib.get_close_matches(key, known, n=1)
            hint = f"did you mean '{near[0]}'? " if near else ""
            out.append(Problem(f"{path}.geometry.{key}", f"'{key}' is not a parameter of {tool.shape} ({hint}it takes: "
                                                         f"{', '.join(known)})"))
    for name, parameter in signature.parameters.items():
        if parameter.default is inspect.Parameter.empty and name not in tool.geometry:
            out.append(Problem(f"{path}.geometry.{name}", f"missing: {tool.shape} needs '{name}'"))
    return out


def _box_below(vertices: np.ndarray, triangles: np.ndarray, z_cut: float):
    """Bounding box (lower, upper) of the part of a mesh at or below z = z_cut (None if none): its vertices
    below plus the points where its edges cross the plane."""
    below = vertices[vertices[:, 2] <= z_cut]
    a = vertices[triangles.reshape(-1)]
    b = vertices[np.roll(triangles, -1, axis=1).reshape(-1)]
    crossing = (a[:, 2] - z_cut) * (b[:, 2] - z_cut) < 0
    s = ((z_cut - a[crossing, 2]) / (b[crossing, 2] - a[crossing, 2]))[:, None]
    points = np.concatenate([below, a[crossing] + s * (b[crossing] - a[crossing])])
    if len(points) == 0:
        return None
    return points.min(axis=0), points.max(axis=0)


def _orbit_box(vertices: np.ndarray, pivot: np.ndarray, omega: np.ndarray):
    """Bounding box of the circles the vertices describe spinning about the axis through ``pivot`` along ``omega``."""
    n = omega / np.linalg.norm(omega)
    rel = vertices - pivot
    centres = pivot + np.outer(rel @ n, n)
    radius = np.linalg.norm(rel - np.outer(rel @ n, n), axis=1)[:, None]
    reach = radius * np.sqrt(np.clip(1.0 - n * n, 0.0, None))[None, :]
    return (centres - reach).min(axis=0), (centres + reach).max(axis=0)


def swept_box(tool, vertices, triangles, reference, surface: float, duration: float):
    """Bounding box (lower, upper) [m] over the run of the tool's part below ``surface`` (all of it if it spins),
    and its travel (3,) [m]."""
    travel = tool.speed * np.asarray(tool.direction, dtype=np.float64) * duration
    omega = np.asarray(tool.angular_velocity, dtype=np.float64)
    if np.linalg.norm(omega) > 0:
        lower, upper = _orbit_box(vertices, reference + np.asarray(tool.pivot, dtype=np.float64), omega)
    else:  # parts that travel down into the bed count from the start
        box = _box_below(vertices, triangles, surface + max(0.0, -travel[2]))
        lower, upper = box if box is not None else (vertices.min(axis=0), vertices.max(axis=0))
    return np.minimum(lower, lower + travel), np.maximum(upper, upper + travel), travel


def _mesh_unusable(tool) -> str | None:
    """Why the mesh of a tool of shape 'mesh' cannot be used (what the Tool would raise later), or None."""
    import hashlib

    v = np.ascontiguousarray(tool.mesh_vertices, dtype=np.float64)
    t = np.ascontiguousarray(tool.mesh_triangles, dtype=np.int64)
    return _mesh_check(hashlib.blake2b(v.tobytes() + b"|" + t.tobytes(), digest_size=16).hexdigest(), v, t)


_MESH_CHECKS: dict = {}


def _mesh_check(key: str, vertices, triangles) -> str | None:
    if key not in _MESH_CHECKS:
        import warnings

        from ..interactions.mesh_io import MeshError, validate_mesh

        try:
            with warnings.catch_warnings():  # repairs are reported once, when the Tool is made
                warnings.simplefilter("ignore")
                validate_mesh(vertices, triangles, name="the mesh")
            _MESH_CHECKS[key] = None
        except MeshError as exc:
            _MESH_CHECKS[key] = str(exc).removeprefix("the mesh: ")
        if len(_MESH_CHECKS) > 64:
            _MESH_CHECKS.pop(next(iter(_MESH_CHECKS)))
    return _MESH_CHECKS[key]


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def tool_surfaces(scene, positions, radii, top: float) -> list[float]:
    """The soil surface [m] each tool of ``scene`` is placed on (its depth counts from it), one a tool, from the bed
    of ``positions`` (N, 3) [m] and ``radii`` (N,) [m] by the tool's ``depth_from``:

    - ``"bed"``: :func:`warpdem.measure.soil.soil_surface` over the whole bed (the mean of the column tops, as the
      cross-code cases measure the surface);
    - ``"path"``: the same over the tool's strip: across, the y range that its part below ``top`` sweeps over the
      run; along, the whole bed for a tool that travels along x without spinning, else the x range it sweeps
      (clipped to the bed; the whole bed where the strip misses it or the tool cannot be made:
      :func:`placement_problems` reports that);
    - ``"bed_top"``: ``top`` [m], the bed's 99th percentile of the particles' tops.

    Measured (tools/bed_offsets.py, tools/BENCHMARKS.md 2026-12-24): the sd of the beds' common draught offsets
    over the calibration design, against the sd the runs' own noise gives them: on 12 CI blade beds of 1,366
    spheres bed_top 5.6 % (3.2 %), bed 4.0 % (3.2 %), path 2.8 % (3.2 %); on 8 paper-sized beds of 30,000
    spheres bed_top 0.56 % (0.52 %), bed 0.60 % (0.49 %), path 0.96 % (0.37 %). ``"bed"`` is never far from the
    best; the 99th percentile of a small bed is a statistic of its top dozen particles.
    """
    from ..measure.soil import soil_surface

    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    bed_lo, bed_hi = (p[:, :2] - r[:, None]).min(axis=0), (p[:, :2] + r[:, None]).max(axis=0)
    whole = soil_surface(p, r)
    out = []
    for tool in scene.tools:
        if tool.depth_from in ("bed_top", "bed"):
            out.append(float(top) if tool.depth_from == "bed_top" else whole)
            continue
        try:
            vertices, triangles, reference = placed_mesh(tool, top, scene.bin.width)
            lower, upper, _ = swept_box(tool, vertices, triangles, reference, top, scene.run.simulated_time)
        except (TypeError, ValueError):
            out.append(whole)
            continue
        lower, upper = lower[:2].copy(), upper[:2].copy()
        along_x = abs(float(tool.direction[0])) > 1.0 - 1e-9 and not np.any(np.asarray(tool.angular_velocity))
        if along_x:
            lower[0], upper[0] = bed_lo[0], bed_hi[0]
        lo, hi = np.maximum(lower, bed_lo), np.minimum(upper, bed_hi)
        local = soil_surface(p, r, lo, hi) if (hi > lo).all() else float("nan")
        out.append(local if math.isfinite(local) else whole)
    return out


def placement_problems(scene, surface=None) -> list:
    """Every tool whose start or travel does not fit the bin, as :class:`~warpdem.scene.tree.Problem` s
    naming the value to change (empty when all fit). ``surface``: the soil surface [m] the tools are placed on,
    one for all or a sequence of one a tool (:func:`tool_surfaces`; default :func:`surface_estimate`). Call only on
    a scene whose values are otherwise valid."""
    from .tree import Problem

    out: list = []
    b, run = scene.bin, scene.run
    settled = surface is not None
    if surface is None or np.ndim(surface) == 0:  # one surface for every tool
        surface = surface_estimate(scene) if surface is None else surface
        surfaces = [surface] * len(scene.tools)
    else:
        surfaces = list(surface)
    if len(surfaces) != len(scene.tools):
        raise ValueError(f"placement_problems: {len(surfaces)} surfaces for {len(scene.tools)} tools")
    before = ("the file's bed surface, z = " if scene.bed.kind == "file" else "bed.fill_height = ")
    r = bed_radius_range(scene.bed)[1]
    duration = run.simulated_time
    bin_diagonal = math.sqrt(b.length**2 + b.width**2 + b.height**2)
    for tool, surface in zip(scene.tools, surfaces):
        surface = float(surface)
        settled_as = {"bed_top": "the settled bed's top", "path": "the settled soil surface over its path"}.get(
            tool.depth_from, "the settled soil surface")
        where_surface = (f"{settled_as} (z = {_fmt(surface)} m)" if settled else
                         f"the bed surface (taken as {before}{_fmt(surface)} m before settling)")
        p = f"tools.{tool.name}"
        mesh_problem = _mesh_problem(tool, p, bin_diagonal) if tool.shape == "mesh" else None
        if mesh_problem is not None:
            out.append(mesh_problem)
            continue
        try:
            vertices, triangles, reference = placed_mesh(tool, surface, b.width)
        except (TypeError, ValueError) as exc:
            out.append(Problem(f"{p}.geometry", f"the {tool.shape} cannot be made from these parameters: {exc}"))
            continue
        lower, upper, travel = swept_box(tool, vertices, triangles, reference, surface, duration)
        start_lower, start_upper, _ = swept_box(tool, vertices, triangles, reference, surface, 0.0)
        moving = f"travel {_fmt(np.linalg.norm(travel))} m ({_fmt(tool.speed)} m/s x {_fmt(duration)} s)"
        speed_x = tool.speed * float(tool.direction[0])

        box = _Swept(tool, p, lower, upper, travel, start_lower, start_upper, moving, speed_x)
        out += _floor_problems(box, r, surface, reference, where_surface,
                               "a bed file of more layers" if scene.bed.kind == "file" else "bed.fill_height")
        out += _end_wall_problems(box, scene, r, duration)
        out += _side_wall_problems(box, scene)
    return out


@dataclasses.dataclass
class _Swept:
    """A tool's box below the bed surface at the start and swept over the run [m], for the wall checks."""

    tool: object
    path: str
    lower: np.ndarray
    upper: np.ndarray
    travel: np.ndarray
    start_lower: np.ndarray
    start_upper: np.ndarray
    moving: str
    speed_x: float


def _mesh_problem(tool, p: str, bin_diagonal: float):
    """A mesh of implausible size for the bin (likely its units) or one the tool would reject, or None."""
    from .tree import Problem

    if tool.shape == "mesh":
        v = np.asarray(tool.mesh_vertices, dtype=np.float64)
        extent = float(np.linalg.norm(np.ptp(v, axis=0)))
        if not bin_diagonal / 300.0 <= extent <= 3.0 * bin_diagonal:
            from ..interactions.mesh_io import UNITS

            large = extent > bin_diagonal
            factor = {u: (UNITS[u] if large else 1.0 / UNITS[u]) for u in UNITS if u != "m"}
            u = min(factor, key=lambda u: abs(math.log(extent * factor[u] / (0.3 * bin_diagonal))))
            guess = f"its numbers are {u} read as m" if large else f"its numbers are m read as {u}"
            return (Problem(f"{p}.mesh_vertices", f"the tool's mesh is {_fmt(extent)} m across, implausible "
                               f"in a bin {_fmt(bin_diagonal)} m across: its units are likely wrong (if {guess}, "
                               f"it is {_fmt(extent * factor[u])} m; set the mesh's metersPerUnit, or import "
                               "it with warpdem import-tool --units)"))
        unusable = _mesh_unusable(tool)
        if unusable:
            return (Problem(f"{p}.mesh_triangles", unusable))
    return None


def _floor_problems(box: _Swept, r: float, surface: float, reference, where_surface: str, deeper: str) -> list:
    """The tool's lowest point at the start and over the run against the bin floor (one particle radius);
    ``deeper``: how to make the bed deeper."""
    from .tree import Problem

    out, tool, p = [], box.tool, box.path
    lower, start_lower, moving = box.lower, box.start_lower, box.moving
    # the floor
    floor_gap = float(lower[2])
    if floor_gap < r:
        if start_lower[2] < r:
            limit = surface - r - (reference[2] - start_lower[2])
            out.append(Problem(f"{p}.depth", f"{_fmt(tool.depth)} m below {where_surface} puts the tool's lowest "
                               f"point at z = {_fmt(start_lower[2])} m, "
                               f"{'below' if start_lower[2] < 0 else 'within one particle radius of'} the bin "
                               f"floor (z = 0): use a depth <= {_fmt(max(limit, 0.0))} m or a deeper bed "
                               f"({deeper})"))
        else:
            out.append(Problem(f"{p}.direction", f"{moving} along {tuple(tool.direction)} takes the tool's lowest "
                               f"point down to z = {_fmt(floor_gap)} m, into the bin floor: keep it above "
                               f"z = {_fmt(r)} m (shorten run.duration or level the direction)"))
    return out


def _end_wall_problems(box: _Swept, scene, r: float, duration: float) -> list:
    """The tool's front and back against the end walls (one particle diameter), and whether it meets the bed."""
    from .tree import Problem

    out, tool, p, b, run = [], box.tool, box.path, scene.bin, scene.run
    lower, upper, start_upper, moving, speed_x = box.lower, box.upper, box.start_upper, box.moving, box.speed_x
    # the end walls along x
    end = b.length - 2.0 * r
    if start_upper[0] > end:
        out.append(Problem(f"{p}.start_x", f"{_fmt(tool.start_x)} m puts the tool's front at x = "
                           f"{_fmt(start_upper[0])} m, at or past the bin's end wall at x = {_fmt(b.length)} m "
                           f"(less one particle diameter): use start_x <= {_fmt(tool.start_x - start_upper[0] + end)} m"))
    elif upper[0] > end:
        room = end - start_upper[0]
        t_max = room / speed_x if speed_x > 0 else 0.0
        t_max = math.floor(t_max / run.output_interval + 1e-9) * run.output_interval
        v_max = room / duration / float(tool.direction[0]) if tool.direction[0] > 0 else 0.0
        out.append(Problem(f"{p}.speed", f"{moving} takes the tool's front to x = {_fmt(upper[0])} m, past the "
                           f"bin's end wall at x = {_fmt(b.length)} m (less one particle diameter, "
                           f"{_fmt(2 * r)} m): shorten run.duration to <= {_fmt(t_max)} s, lower the speed to "
                           f"<= {_fmt(v_max)} m/s, start further back (start_x) or lengthen the bin"))
    if not b.open_start and lower[0] < 2.0 * r and speed_x < 0:
        out.append(Problem(f"{p}.direction", f"{moving} backwards takes the tool's back to x = {_fmt(lower[0])} m, "
                           f"into the bin's start wall at x = 0: shorten run.duration or start further forward"))
    if start_upper[0] <= end and (upper[0] <= 0.0 or lower[0] >= b.length):
        out.append(Problem(f"{p}.start_x", f"the tool never reaches the bed (x = 0 .. {_fmt(b.length)} m): below "
                           f"the bed surface it spans x = {_fmt(lower[0])} .. {_fmt(upper[0])} m over the run; "
                           "move start_x into the bin or travel further"))
    return out


def _side_wall_problems(box: _Swept, scene) -> list:
    """The tool's width and lateral place against the side walls, at the start and over the run."""
    from .tree import Problem

    out, tool, p, b = [], box.tool, box.path, scene.bin
    lower, upper, travel, start_lower, start_upper = box.lower, box.upper, box.travel, box.start_lower, box.start_upper
    moving = box.moving
    # the side walls
    if lower[1] < 0.0 or upper[1] > b.width:
        span = upper[1] - lower[1]
        if start_upper[1] - start_lower[1] > b.width:
            key = "mesh_vertices" if tool.shape == "mesh" else "geometry.width" if "width" in tool.geometry \
                else "geometry"
            out.append(Problem(f"{p}.{key}", f"the tool is {_fmt(start_upper[1] - start_lower[1])} m wide below "
                               f"the bed surface, wider than the bin ({_fmt(b.width)} m): use a narrower tool or a "
                               "wider bin"))
        elif abs(travel[1]) > 1e-12 and start_lower[1] >= 0.0 and start_upper[1] <= b.width:
            out.append(Problem(f"{p}.direction", f"{moving} along {tuple(tool.direction)} takes the tool to "
                               f"y = {_fmt(lower[1])} .. {_fmt(upper[1])} m, through a side wall of the bin "
                               f"(y = 0 .. {_fmt(b.width)} m): shorten run.duration or travel along x"))
        else:
            half = 0.5 * (start_upper[1] - start_lower[1])
            centre = 0.5 * (start_upper[1] + start_lower[1]) - 0.5 * b.width - tool.lateral_offset
            low, high = half - centre - 0.5 * b.width, 0.5 * b.width - half - centre
            out.append(Problem(f"{p}.lateral_offset", f"{_fmt(tool.lateral_offset)} m puts the tool at y = "
                               f"{_fmt(lower[1])} .. {_fmt(upper[1])} m below the bed surface ({_fmt(span)} m "
                               f"wide), outside the bin's side walls at y = 0 and {_fmt(b.width)} m: use a "
                               f"lateral_offset in [{_fmt(low)}, {_fmt(high)}] m"))
    return out
