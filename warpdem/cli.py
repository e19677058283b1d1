"""The ``warpdem`` command (also ``python -m warpdem``).

::

    warpdem run SCENE [-o OUT] [--device cpu|cuda] [--duration SECONDS] [--resume | --overwrite]
    warpdem info SCENE
    warpdem import-tool part.stl --units mm -o scenes/tools/part.usda
    warpdem sweep SCENE --set tool.speed=0.5,1 --set tool.geometry.rake_deg=15,30 -o DIR   (warpdem/sweep/cli.py)
    warpdem lab shear SCENE --normal-stress 48.7e3,54.1e3 -o DIR   (warpdem/lab/cli.py, docs/lab.md)
    warpdem lab triaxial SCENE --confining 18e3,54e3,91e3 -o DIR
    warpdem --version

Exit codes: 0 done, 2 bad input (scene, file, arguments, device, output folder: found before
any settling starts), 1 failure during the run. Messages go to stderr through ``logging``
(warpdem's own under the ``warpdem`` logger); Warp's banner and module-load lines are off
unless ``-v`` is given.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
import textwrap
import warnings
from pathlib import Path

__all__ = ["main"]

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
log = logging.getLogger("warpdem")


def _error(message: str) -> None:
    log.error("%s", message)


class _StderrHandler(logging.Handler):
    """Writes records to the sys.stderr of the moment (so that a caller's redirection is honoured)."""

    def emit(self, record):
        try:
            sys.stderr.write(self.format(record) + "\n")
        except Exception:  # noqa: BLE001 - logging must never stop a run
            self.handleError(record)


class _WarpLogger:
    """Warp's messages (banner, module loads, warnings) routed into logging ``warpdem.warp``."""

    def __init__(self):
        self.log = logging.getLogger("warpdem.warp")

    def debug(self, message):
        self.log.debug(message)

    def info(self, message):
        self.log.info(message)

    def warning(self, message, category=None, stacklevel=1):
        self.log.warning(message)

    def error(self, message):
        self.log.error(message)


class _Formatter(logging.Formatter):
    def format(self, record):
        return f"warpdem: {record.levelname.lower()}: {record.getMessage()}"


_HANDLER = _StderrHandler()
_HANDLER.setFormatter(_Formatter())
_WARP_HANDLER = _StderrHandler()  # Warp's lines as Warp writes them
_WARP_HANDLER.setFormatter(logging.Formatter("%(message)s"))


def _configure_output(verbose: int) -> None:
    """warpdem's log to stderr (warnings, or info with -v); Warp's own lines only with -v."""
    import warp as wp

    wp.config.log_level = wp.LOG_INFO if verbose else wp.LOG_WARNING  # before Warp initialises: no banner
    wp.set_logger(_WarpLogger())
    warnings.showwarning = _show_warning  # warnings.warn (e.g. mesh repairs) through logging too
    for name, handler in (("warpdem", _HANDLER), ("warpdem.warp", _WARP_HANDLER)):
        logger = logging.getLogger(name)
        if handler not in logger.handlers:
            logger.addHandler(handler)
    logging.getLogger("warpdem.warp").propagate = False  # not again through "warpdem"
    log.setLevel(logging.INFO if verbose else logging.WARNING)


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """A Python warning as one line of warpdem's log (the message says what happened; no source lines)."""
    log.warning("%s", message)


def _load(path: str):
    from .scene.usd import load_scene

    return load_scene(path)


def _run(args) -> int:
    from .engine.guards import SimulationError, TimeStepError
    from .engine.model import ModelError
    from .scene.folder import OutputFolderError, earlier_result
    from .scene.runner import CHECKPOINT, Progress, run_scene
    from .scene.tree import SceneError

    scene = _load(args.scene)
    if args.duration is not None:
        scene.run = dataclasses.replace(scene.run, duration=args.duration)
    out = Path(args.output) if args.output else Path("out") / Path(args.scene).stem
    device = "cuda:0" if args.device == "cuda" else args.device
    progress = Progress()

    def where_now() -> str:  # what a stopped run leaves, and whether --resume can continue it
        if (out / CHECKPOINT).exists():
            return (f"  complete frames so far: {out / 'result.usda'}\n"
                    f"  continue with: warpdem run {args.scene} -o {out} --resume")
        again = " with --overwrite" if earlier_result(out) else ""
        return f"  no chunk was complete, so there is nothing to resume: run it again{again}"

    try:
        result = run_scene(scene, out, device=device, resume=args.resume, overwrite=args.overwrite,
                           progress=progress)
    except (SceneError, TimeStepError, ModelError, OutputFolderError) as exc:
        progress.end_line()
        raise _BadInput(str(exc)) from None
    except KeyboardInterrupt:
        progress.end_line()
        _error(f"stopped (interrupted)\n{where_now()}")
        return EXIT_FAILED
    except Exception as exc:  # noqa: BLE001 - any failure during the run is reported, exit 1
        progress.end_line()
        kind = "" if isinstance(exc, SimulationError) else f"{type(exc).__name__}: "
        _error(f"the run failed: {kind}{exc}\n{where_now()}")
        return EXIT_FAILED
    report = result.report
    print(f"done: {report['scene']}: {report['particle_count']} particles, {report['steps']} steps "
          f"({report['parts']['normal']} {report['parts']['tangential']} rolling={report['parts']['rolling']})")
    if "bonds" in report:
        b = report["bonds"]
        print(f"  bonds {report['parts']['bonds']}: {b['bonds']} made, {b['intact']} intact, "
              f"{b['broken_tension']} broken in tension, {b['broken_shear']} in shear")
    print(f"  USD : {result.usd}")
    print(f"  CSV : {result.csv}")
    if result.bonds_csv is not None:
        print(f"  CSV : {result.bonds_csv}")
    for png in result.png:
        print(f"  PNG : {png}")
    return EXIT_OK


def _info(args) -> int:
    from .scene.build import bed_placement, model_builder
    from .engine.guards import critical_time_step

    scene = _load(args.scene)
    positions, radii = bed_placement(scene)
    model = model_builder(scene, positions, radii).finalize("cpu")
    t_crit, how = critical_time_step(model, scene.contact.normal, scene.contact)
    n = model.particle_count
    run = scene.run
    slots = 16  # neighbour slots per particle of a settled bed (the run grows them if needed)
    walls = model.wall_count
    state_bytes = n * (6 * 12 + 2 * 4 + slots * (4 + 12 + 12) * 2 + walls * 24 + 5 * 4)
    chunk_bytes = run.frames_per_chunk * n * 40
    first = scene.description.strip().split("\n\n")[0] if scene.description else ""
    print(textwrap.fill(f"{scene.name}: {' '.join(first.split())}", width=100, initial_indent="scene     ",
                        subsequent_indent=" " * 10))
    print(f"contact   {scene.contact.describe()}")
    print(f"materials {', '.join(m.name for m in scene.materials())}")
    if scene.bed.kind == "file":
        _print_file_bed(scene, positions, radii)
    else:
        print(f"bin       {scene.bin.length} x {scene.bin.width} x {scene.bin.height} m; bed {scene.bed.kind}, "
              f"fill {scene.bed.fill_height} m, radii {scene.bed.radius_min}-{scene.bed.radius_max} m, "
              f"target porosity {scene.bed.target_porosity}")
    print(f"particles N = {n} placed; the run starts with these less the ones the tools overlap at their start "
          "(it prints its count)")
    for tool in scene.tools:
        print(f"tool      {tool.name}: {tool.shape} {tool.geometry}, depth {tool.depth} m, {tool.speed} m/s")
    if scene.bonds is not None:
        from .interactions.bonds import bond_critical_time
        from .scene.build import bond_parameters

        params = bond_parameters(scene.bonds)
        lightest = int(model.host["mass"].argmin())
        mass, radius = float(model.host["mass"][lightest]), float(model.host["radius"][lightest])
        fractions = ", ".join(f"{run.dt / bond_critical_time(mass, radius, params, c):.1%} with {c}"
                              for c in (1, 6, 12))
        print(f"bonds     parallel_bond({params.describe()} gap={scene.bonds.bonding_gap:g} m), made "
              f"{'after settling' if scene.bonds.create_time == 0 else f'at t = {scene.bonds.create_time:g} s'}; "
              f"dt = {fractions} bonds of the bond critical time of the lightest sphere")
    if scene.profile.active:
        from .scene import profile

        p, count = scene.profile, profile.layer_count(scene)
        print(f"profile   soil-soil cohesion rising {p.cohesion_gradient:g} J/m^3 per m below the surface"
              f"{'' if p.depth_max is None else f' to {p.depth_max:g} m'}: {count} layers of "
              f"{profile.layer_thickness(scene):g} m, k {profile.layer_energy_density(scene, 0):.3g} to "
              f"{profile.layer_energy_density(scene, count - 1):.3g} J/m^3; the bed settles again in them for "
              f"{profile.profile_settle_time(scene):g} s")
    print(f"dt        {run.dt:g} s = {run.dt / t_crit:.1%} of the critical time {t_crit:.3g} s ({how})")
    layered = "" if not scene.profile.active else \
        f" + {round(profile.profile_settle_time(scene) / run.dt)} in the layers"
    print(f"steps     settle {round(scene.bed.settle_time / run.dt)}{layered} + run "
          f"{run.frame_count * run.steps_per_frame}; "
          f"{run.frame_count + 1} frames every {run.steps_per_frame} steps, {run.frames_per_chunk} per chunk")
    print(f"memory    about {(state_bytes + chunk_bytes) / 2**20:.0f} MiB (state {state_bytes / 2**20:.0f} MiB with "
          f"{slots} neighbour slots, output chunk {chunk_bytes / 2**20:.0f} MiB)")
    return EXIT_OK


def _print_file_bed(scene, positions, radii) -> None:
    """``warpdem info``'s lines of a bed of kind 'file': the file, its spheres, top and porosity, and (a bed used as
    it is) the soil surface each tool is placed on."""
    import numpy as np

    from .scene.build import bed_middle_porosity, placed_bed
    from .scene.file_bed import bed_spheres
    from .scene.placement import tool_surfaces

    spheres = bed_spheres(scene.bed)
    bed = placed_bed(positions, radii)
    settle = (f"settles {scene.bed.settle_time:g} s first" if scene.bed.settle_time > 0 else "used as it is")
    print(f"bin       {scene.bin.length} x {scene.bin.width} x {scene.bin.height} m; bed from the file "
          f"{spheres.path} ({spheres.format}, lengths in {scene.bed.file_length_unit}), {settle}")
    print(f"bed file  {spheres.count} spheres, radii {radii.min():.4g}-{radii.max():.4g} m, top z = "
          f"{bed.surface:.4g} m (99th percentile of the tops), porosity of its middle "
          f"{bed_middle_porosity(scene, bed):.3f}")
    if settle == "used as it is":  # where the tools go on this bed (a bed that settles first moves)
        for tool, surface in zip(scene.tools, tool_surfaces(scene, positions, radii, bed.surface)):
            print(f"          {tool.name}: soil surface z = {surface:.4g} m ({tool.depth_from}), its lowest point at "
                  f"z = {surface - tool.depth:.4g} m")
    if spheres.densities is not None and not np.allclose(spheres.densities, scene.soil.density, rtol=1e-3):
        print(f"          the file's densities ({spheres.densities.min():g}-{spheres.densities.max():g} kg/m^3) are "
              f"not used: the soil's density is {scene.soil.density:g} kg/m^3")


def _import_tool(args) -> int:
    import numpy as np

    from .interactions.mesh_io import MeshError, load_tool_mesh
    from .scene.usd import write_tool_mesh

    try:
        vertices, triangles = load_tool_mesh(args.mesh, units=args.units)
    except (MeshError, OSError) as exc:
        raise _BadInput(str(exc)) from None
    out = Path(args.output) if args.output else Path("scenes/tools") / (Path(args.mesh).stem + ".usda")
    try:
        write_tool_mesh(out, vertices, triangles, name=args.name or Path(args.mesh).stem, source=args.mesh)
    except OSError as exc:
        raise _BadInput(f"{out}: cannot write the tool mesh ({exc.strerror or exc}): choose another -o") from None
    print(f"{out}: {len(triangles)} triangles, bounding box {vertices.min(0).round(4)} .. {vertices.max(0).round(4)} m")
    extent = float(np.linalg.norm(np.ptp(vertices, axis=0)))
    if not 0.005 <= extent <= 5.0:  # tillage tools are millimetres to metres: likely the wrong --units
        log.warning("%s is %.4g m across with --units %s: if that is not the tool's size, import it again with the "
                    "right --units (m, cm, mm, in)", args.mesh, extent, args.units)
    return EXIT_OK


class _BadInput(Exception):
    pass


def _parser() -> argparse.ArgumentParser:
    from . import __version__

    p = argparse.ArgumentParser(prog="warpdem", description="DEM soil-tool runs described as USD scenes.")
    p.add_argument("--version", action="version", version=f"warpdem {__version__}")
    verbose = argparse.ArgumentParser(add_help=False)
    verbose.add_argument("-v", "--verbose", action="count", default=argparse.SUPPRESS,
                         help="more messages: warpdem's progress notes and Warp's own lines")
    p.add_argument("-v", "--verbose", action="count", default=0, help=verbose._actions[0].help)
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", parents=[verbose], help="run a scene; writes USD, CSV and PNG results")
    run.add_argument("scene", help="scene file (.usda/.usdc/.usd)")
    run.add_argument("-o", "--output", help="output folder (default out/<scene file name>)")
    run.add_argument("--device", default="cpu", help="cpu, cuda or a Warp device name such as cuda:1")
    run.add_argument("--duration", type=float, help="simulated time of the tool run [s] (overrides the scene's)")
    again = run.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true", help="continue a stopped run from its last complete chunk")
    again.add_argument("--overwrite", action="store_true", help="replace the result of an earlier run in the folder")
    run.set_defaults(handler=_run)
    info = sub.add_parser("info", parents=[verbose], help="what a scene holds: parts, N, dt against the critical time, memory")
    info.add_argument("scene")
    info.set_defaults(handler=_info)
    tool = sub.add_parser("import-tool", parents=[verbose], help="convert an STL/OBJ mesh into a USD tool mesh")
    tool.add_argument("mesh", help="mesh file (.stl, .obj, ...)")
    tool.add_argument("--units", default="m", help="length unit of the mesh file: m, cm, mm, in")
    tool.add_argument("--name", help="prim name (default: the file name)")
    tool.add_argument("-o", "--output", help="output .usda (default scenes/tools/<name>.usda)")
    tool.set_defaults(handler=_import_tool)
    _add_sweep_parser(sub)
    _add_lab_parser(sub)
    _add_calibrate_parser(sub)
    return p


def _add_calibrate_parser(sub) -> None:
    """``warpdem calibrate`` (warpdem/calibration/cli.py)."""
    from .calibration.cli import add_parser

    add_parser(sub)


def _add_lab_parser(sub) -> None:
    """``warpdem lab`` (warpdem/lab/cli.py)."""
    from .lab.cli import add_parser

    add_parser(sub)


def _add_sweep_parser(sub) -> None:
    """``warpdem sweep`` (warpdem/sweep/cli.py)."""
    from .sweep.cli import add_parser

    add_parser(sub)


def main(argv=None) -> int:
    """Entry point of the ``warpdem`` console script; returns the exit code."""
    from .scene.tree import SceneError

    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on bad arguments
        return int(exc.code or 0)
    _configure_output(args.verbose)
    try:
        return args.handler(args)
    except (SceneError, _BadInput) as exc:
        _error(str(exc))
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
