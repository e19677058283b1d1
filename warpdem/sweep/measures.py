"""The measures of one finished run of a sweep, from its output folder (forces.csv, result.usda, report.json).

Each measure has a name and a unit (:data:`MEASURES`, the sweep table's header); the
formulas are in :mod:`warpdem.measure` (../shared/PHYSICS.md, "Soil measures"):

- forces of the first tool: mean, standard deviation and standard error (batch means) of the
  draught, vertical and side force over the travel window, their peaks over the whole run,
  and the work done against the draught;
- porosity before and after the pass in the tilled zone (the control volume the tool swept
  through: along x from where the tool entered the soil to where its rear at the surface
  ended, across the tool's width, from the tillage depth up to two radii below the surface),
  and the loosening there (the porosity increase);
- the displacement field (kept in result.usda): the mean displacement of the soil that
  started in the tool's path, and how far below the tillage depth soil within the tool's width
  moved forward by more than 1 mm (seed 003);
- the soil surface profile across the bin after the pass (over the tilled zone's length): the
  highest rise above the settled surface and the deepest furrow within the tool's width;
- bonds: the fraction broken, and the map of where they broke (side view, x-z).

Arrays (surface profile, porosity per layer before and after, breakage map) go to the run's
``measures.json``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..measure.forces import force_components, peak, read_force_csv, window_stats, work
from ..measure.soil import (bond_breakage, breakage_map, forward_movement_depth, layer_porosity, loosening, porosity,
                            surface_profile)
from ..scene.file_bed import bed_radius_range

__all__ = ["MEASURES", "run_measures", "run_tool_surface", "tilled_zone", "default_window"]

# name -> unit, in the order of the sweep table's columns
MEASURES = {
    "draught_mean": "N", "draught_sd": "N", "draught_se": "N",
    "vertical_mean": "N", "vertical_sd": "N", "vertical_se": "N",
    "side_mean": "N", "side_sd": "N", "side_se": "N",
    "draught_peak": "N", "vertical_peak": "N", "side_peak": "N",
    "draught_work": "J",
    "window_start": "m", "window_end": "m", "window_samples": "-",
    "porosity_before": "-", "porosity_after": "-", "loosening": "-",
    "displacement_mean": "m", "forward_movement_depth": "m",
    "surface_rise_max": "m", "furrow_depth": "m",
    "bonds_broken_fraction": "-",
    "bed_porosity": "-", "particles": "-",
}
# not plotted against the factors (bookkeeping of the window)
NOT_PLOTTED = ("window_start", "window_end", "window_samples")


def default_window(scene) -> tuple[float, float]:
    """The travel window [m] of the steady-state statistics: the second half of the first tool's travel."""
    tool = scene.tools[0]
    travel = tool.speed * scene.run.frame_count * scene.run.steps_per_frame * scene.run.dt
    return 0.5 * travel, travel


def _below_surface_extent(vertices: np.ndarray, triangles: np.ndarray, surface: float) -> tuple[float, float]:
    """x range [m] of the part of a mesh below the plane z = surface: its vertices below, and where its
    edges cross the plane."""
    below = vertices[vertices[:, 2] <= surface]
    xs = list(below[:, 0])
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    a, b = vertices[edges[:, 0]], vertices[edges[:, 1]]
    cross = (a[:, 2] - surface) * (b[:, 2] - surface) < 0
    if cross.any():
        s = (surface - a[cross, 2]) / (b[cross, 2] - a[cross, 2])
        xs += list(a[cross, 0] + s * (b[cross, 0] - a[cross, 0]))
    if not xs:
        return float(vertices[:, 0].min()), float(vertices[:, 0].max())
    return float(min(xs)), float(max(xs))


def tilled_zone(scene, tool, surface: float):
    """The control volume [m] (lower, upper) the first tool swept through during the run, or None
    when the run is too short for the tool's rear to pass any soil, or the tool does not travel
    along +x (the bin's length): see the module docstring."""
    spec = scene.tools[0]
    b = scene.bin
    r = bed_radius_range(scene.bed)[1]
    if not np.allclose(spec.direction, (1.0, 0.0, 0.0)):  # the zone is laid out along the bin's length
        return None
    vertices, triangles = np.asarray(tool.vertices, dtype=np.float64), np.asarray(tool.triangles)
    x_rear, x_front = _below_surface_extent(vertices, triangles, surface)
    travel = spec.speed * scene.run.frame_count * scene.run.steps_per_frame * scene.run.dt
    lower_x = max(x_front, 0.0) + 2 * r  # where the tip entered the soil (the bin's end when it starts outside)
    upper_x = min(x_rear + travel, b.length - 2 * r)  # where the rear at the surface ended
    y0, y1 = float(vertices[:, 1].min()), float(vertices[:, 1].max())
    lower = (lower_x, max(y0, 0.0), surface - spec.depth)
    upper = (upper_x, min(y1, b.width), surface - 2 * r)
    if upper_x - lower_x < 2 * r or upper[2] - lower[2] < 2 * r or upper[1] <= lower[1]:
        return None
    return lower, upper


def _read_particles(result_usd, frame: int):
    from pxr import Usd

    from ..scene import schema
    from ..scene.results import read_frame

    stage = Usd.Stage.Open(str(result_usd))
    widths = np.array(stage.GetPrimAtPath(schema.RESULTS["particles"]).GetAttribute("widths").Get(0), dtype=np.float64)
    return read_frame(result_usd, frame), 0.5 * widths


def run_tool_surface(report: dict) -> float:
    """The soil surface [m] the run's first tool was placed on (its ``tool_surfaces_m``; a report written before
    tools were placed by their own soil surface has only the bed's ``bed_surface_m``)."""
    placed = report.get("tool_surfaces_m")
    return float(placed[0]) if placed else float(report["bed_surface_m"])


def run_measures(scene, result, tools, *, window: tuple[float, float] | None = None, bed_porosity=None) -> dict:
    """The measures (:data:`MEASURES`) of a finished run: ``result`` the
    :class:`~warpdem.scene.runner.RunResult`, ``tools`` the run's placed tools
    (:func:`warpdem.scene.build.make_tool`), ``window`` the travel window [m] (default the second
    half of the travel). Also writes the run's ``measures.json``."""
    out = {name: float("nan") for name in MEASURES}
    folder = Path(result.folder)
    report = result.report
    spec = scene.tools[0]
    r_max = bed_radius_range(scene.bed)[1]  # [m]
    window = tuple(window) if window is not None else default_window(scene)
    rows = read_force_csv(result.csv).get(spec.name)
    extra: dict = {}
    if rows is not None and len(rows):
        c = force_components(rows, spec.direction)
        t0, t1 = (w / spec.speed if spec.speed > 0 else None for w in window)
        for name in ("draught", "vertical", "side"):
            stats = window_stats(c["time"], c[name], t0, t1)
            out[f"{name}_mean"], out[f"{name}_sd"], out[f"{name}_se"] = stats["mean"], stats["sd"], stats["se"]
            out[f"{name}_peak"] = peak(c[name])
            out["window_samples"] = stats["samples"]
        out["draught_work"] = work(np.concatenate([[0.0], c["time"]]), np.concatenate([[0.0], c["draught"]]),
                                   spec.speed)
    out["window_start"], out["window_end"] = window
    frames = int(report["frames"])
    first, radii = _read_particles(result.usd, 0)
    last, _ = _read_particles(result.usd, frames)
    before, after = first["positions"].astype(np.float64), last["positions"].astype(np.float64)
    surface = run_tool_surface(report)  # the soil surface the tool was placed on: its depth counts from it
    top = float(report["bed_surface_m"])  # the bed's top: the profile's strip maxima are measured against it
    tillage_z = surface - spec.depth
    out["particles"] = len(radii)
    zone = tilled_zone(scene, tools[0], surface)
    if zone is not None:
        lower, upper = zone
        resolution = 0.25 * float(radii.min())
        n0 = porosity(before, radii, lower, upper, resolution=resolution)
        n1 = porosity(after, radii, lower, upper, resolution=resolution)
        out["porosity_before"], out["porosity_after"] = n0, n1
        out["loosening"] = float(loosening(n0, n1))
        layers = max(1, int(round((upper[2] - lower[2]) / (2 * r_max))))
        z, nb = layer_porosity(before, radii, lower, upper, layers, resolution=resolution)
        _, na = layer_porosity(after, radii, lower, upper, layers, resolution=resolution)
        extra["tilled_zone_m"] = [list(lower), list(upper)]
        extra["porosity_layers"] = {"z_m": z.tolist(), "before": nb.tolist(), "after": na.tolist()}
        y_lo, y_hi = 0.0, scene.bin.width
        y, h = surface_profile(after, radii, (lower[0], y_lo, 0.0), (upper[0], y_hi, np.inf), 
                               max(2, int(scene.bin.width / (2 * r_max))))
        extra["surface_profile"] = {"y_m": y.tolist(), "height_m": [None if math.isnan(v) else v for v in h],
                                    "settled_surface_m": top, "tool_surface_m": surface}
        if np.isfinite(h).any():
            out["surface_rise_max"] = float(np.nanmax(h) - top)
            band = (y >= lower[1]) & (y <= upper[1]) & np.isfinite(h)
            out["furrow_depth"] = float(top - h[band].min()) if band.any() else float("nan")
        in_path = ((before[:, 0] >= lower[0]) & (before[:, 0] <= upper[0]) & (before[:, 1] >= lower[1])
                   & (before[:, 1] <= upper[1]) & (before[:, 2] >= tillage_z))
        if in_path.any():
            out["displacement_mean"] = float(np.linalg.norm(after[in_path] - before[in_path], axis=1).mean())
    vertices = np.asarray(tools[0].vertices)
    band = (float(vertices[:, 1].min()), float(vertices[:, 1].max()))
    out["forward_movement_depth"] = forward_movement_depth(before, after, tillage_z, direction=spec.direction,
                                                           band=band)
    if "bonds" in report:
        b = report["bonds"]
        out["bonds_broken_fraction"] = bond_breakage(int(b["intact"]), int(b["bonds"]))
        if "broken_positions" in last:
            bins = (max(1, int(scene.bin.length / (4 * r_max))), max(1, int(scene.bin.height / (4 * r_max))))
            extra["bond_breakage_map_xz"] = {
                "bins": list(bins), "lower_m": [0.0, 0.0, 0.0],
                "upper_m": [scene.bin.length, scene.bin.width, scene.bin.height],
                "counts": breakage_map(last["broken_positions"], (0, 0, 0),
                                       (scene.bin.length, scene.bin.width, scene.bin.height), bins).tolist()}
    if bed_porosity is not None:
        out["bed_porosity"] = float(bed_porosity)
    payload = {"units": MEASURES, "measures": out, **extra}
    (folder / "measures.json").write_text(json.dumps(payload, indent=1, default=float))
    return out
