"""Run a scene end to end: settle the bed, step the tools through it, write frames, checkpoints and plots.

::

    result = run_scene(load_scene("scenes/default.usda"), "out/default")
    result = run_scene(scene, "out/default", resume=True)   # after a stop: from the last complete chunk

The loop steps ``steps_per_frame`` steps per frame (``sim.step`` reads the guard flags
once per call), hands each frame to the :class:`~warpdem.scene.results.ResultsWriter`, and after
every complete chunk saves the whole state (``checkpoint.npz``, atomically) so that
``resume=True`` continues from there and gives the same numbers as an uninterrupted run
on the same device.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

from .build import bed_control_volume, bonds_of, build_simulation, make_bed
from .file_bed import bed_spheres
from .files import atomic_save_npz, atomic_write_text
from .folder import OutputFolderError, claim_folder
from .placement import tool_surfaces
from ..measure.soil import porosity
from .results import ResultsWriter, ToolTrack
from .tree import Scene, SceneError
from .validate import validate
from .usd import save_scene, scene_text

__all__ = ["run_scene", "RunResult", "Progress", "pose_matrix", "OutputFolderError", "CHECKPOINT"]

CHECKPOINT = "checkpoint.npz"
log = logging.getLogger(__name__)


@dataclasses.dataclass
class RunResult:
    """Where a run's outputs went, and its report."""

    folder: Path
    usd: Path
    csv: Path
    png: list
    report: dict
    bonds_csv: Path | None = None


class Progress:
    """A one-line progress bar on stderr: steps/s, simulated time, ETA and the current draught."""

    def __init__(self, stream=None, enabled: bool = True):
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last = 0.0
        self._start = time.perf_counter()
        self._phase = None
        self._final_shown = None
        self._shown = 0  # length of the line open on a terminal (0: none)

    def begin(self, phase: str, done: int = 0) -> None:
        """Start a phase ("settle", "run") at ``done`` steps: the rate is measured from here."""
        self._phase, self._start, self._first, self._last = phase, time.perf_counter(), done, 0.0

    def update(self, phase: str, done: int, total: int, sim_time: float, draught: float | None = None) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if phase != self._phase:
            self.begin(phase, done)
        final = done >= total
        if (final and self._final_shown == phase) or (not final and now - self._last < (0.2 if self.tty else 10.0)):
            return
        if final:
            self._final_shown = phase
        self._last = now
        rate = (done - self._first) / max(now - self._start, 1e-9)
        eta = (total - done) / rate if rate > 0 else float("inf")
        width = 24
        filled = int(width * done / max(total, 1))
        line = (f"{phase:>6} [{'#' * filled}{'.' * (width - filled)}] {done}/{total} steps  {rate:,.0f} steps/s  "
                f"t = {sim_time:.4f} s  ETA {eta:,.0f} s")
        if draught is not None:
            line += f"  draught {draught:,.1f} N"
        if self.tty:  # padded to the last line's length, so that a shorter line leaves nothing of it
            self.stream.write("\r" + line.ljust(self._shown) + ("\n" if final else ""))
            self._shown = 0 if final else len(line)
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def end_line(self) -> None:
        """End a line left open on a terminal (before a message is printed below it, e.g. on Ctrl-C)."""
        if self.tty and self._shown:
            self.stream.write("\n")
            self.stream.flush()
        self._shown = 0


def _digest(scene: Scene) -> str:
    """Digest of the scene as written, duration excluded (a stopped run may be resumed for longer), and of a file
    bed's file (its content: an edited file is another scene)."""
    probe = dataclasses.replace(scene, run=dataclasses.replace(scene.run, duration=1.0))
    text = scene_text(probe) + (f"\nbed file sha256:{bed_spheres(scene.bed).digest}" if scene.bed.kind == "file" else "")
    return hashlib.sha256(text.encode()).hexdigest()


def _frame_loads(tool, seen: int):
    """Mean force [N] and torque [N m] of the samples after ``seen``, and the new samples themselves."""
    history = tool.force_history()
    new = {k: np.asarray(v)[seen:] for k, v in history.items()}
    if len(new["time"]) == 0:
        return (np.zeros(3), np.zeros(3)), new
    return (new["force"].mean(axis=0), new["torque"].mean(axis=0)), new


def _tool_tracks(scene: Scene, tools) -> list[ToolTrack]:
    return [ToolTrack(spec.name, tool.vertices, tool.triangles, spec.direction) for spec, tool in zip(scene.tools, tools)]


def pose_matrix(tool, t: float) -> np.ndarray:
    """The tool's transform at time t [s] as a 4x4 matrix in USD's row-vector convention (x' = x M)."""
    rotation, translation = tool.pose(t)
    m = np.eye(4)
    m[:3, :3] = np.asarray(rotation).T
    m[3, :3] = translation
    return m


def _restore_tool_history(tool, rows: np.ndarray) -> None:
    """Give a freshly bound Tool the force history of the stopped run (rows of force, torque up to the
    checkpoint, all flushed to the host since checkpoints fall after a completed ``sim.step``)."""
    tool._rows = [rows]
    tool._rows_flushed = len(rows)


def run_scene(scene: Scene, folder, *, device=None, resume: bool = False, overwrite: bool = False,
              progress: Progress | None = None, on_frame=None, previews: bool = True) -> RunResult:
    """Run ``scene`` into ``folder`` and return where the outputs went.

    Everything that can be checked without running is checked first, before the bed settles:
    the scene (values, tool placement and travel: :func:`warpdem.scene.tree.validate`), the
    device, and the folder (:func:`warpdem.scene.folder.claim_folder`: locked for this run).

    Args:
        scene: The scene (validated here).
        folder: Output folder (created; locked while the run lasts).
        device: Warp device ("cpu", "cuda:0"); default Warp's default.
        resume: Continue the stopped run in ``folder`` from its last complete chunk.
        overwrite: Replace the result of an earlier run in ``folder`` (refused without).
        progress: Progress bar (default: one on stderr).
        on_frame: Called as ``on_frame(frame)`` after each frame is added (tests use it to stop a run).
        previews: Write the PNG previews at the end.

    Raises:
        SceneError: invalid scene, an unknown device, or a resume that does not match the stopped run.
        OutputFolderError: the folder is a file, not writable, in use by another run, or holds a result.
        SimulationError: the run blew up (the complete chunks so far stay readable).
    """
    import warp as wp

    validate(scene)
    try:
        device = str(wp.get_device(device))
    except (ValueError, RuntimeError) as exc:
        names = ", ".join(str(d) for d in wp.get_devices())
        raise SceneError([f"device '{device}': {exc} (this machine has: {names})"], "device") from None
    run = scene.run
    if abs(run.simulated_time - run.duration) > 1e-9 * run.duration:
        log.warning("run.duration %g s is %.4g output intervals of %g s: the run goes on to %.6g s (%d frames)",
                    run.duration, run.duration / run.output_interval, run.output_interval, run.simulated_time,
                    run.frame_count)
    with claim_folder(folder, resume=resume, overwrite=overwrite) as folder:
        return _run(scene, folder, device, resume, progress or Progress(), on_frame, previews)


def _run(scene: Scene, folder: Path, device: str, resume: bool, progress: Progress, on_frame, previews: bool):
    digest = _digest(scene)
    checkpoint_path = folder / CHECKPOINT
    meta, saved_state, saved_rows = _read_checkpoint(scene, folder, digest, device) if resume else (None, None, None)
    if not resume:
        checkpoint_path.unlink(missing_ok=True)
    scene_file = folder / "scene.usda"
    save_scene(scene, scene_file)

    started = time.perf_counter()
    progress.begin("settle")
    bed = make_bed(scene, device=device, cache_dir=folder,
                   progress=lambda s, done, total: progress.update("settle", done, total, s.time))
    settle_seconds = time.perf_counter() - started
    built = time.perf_counter()
    surfaces = tool_surfaces(scene, bed.positions, bed.radii, bed.surface)
    sim, tools, bed = build_simulation(scene, bed, device=device, state=saved_state if meta is not None else None,
                                       surfaces=surfaces)
    bonds = bonds_of(sim)
    run = scene.run
    spf, frames = run.steps_per_frame, run.frame_count
    writer = ResultsWriter(folder, scene_file, bed.radii, bed.positions, _tool_tracks(scene, tools),
                           frame_interval=spf * run.dt, frames_per_chunk=run.frames_per_chunk, dt=run.dt,
                           steps_per_frame=spf, displacement="displacement" in run.measurements,
                           bonds=bonds is not None)
    record_forces = "forces" in run.measurements
    seen = [0] * len(tools)
    if meta is not None:
        for i, tool in enumerate(tools):
            _restore_tool_history(tool, saved_rows[i])
            seen[i] = len(saved_rows[i])
        writer.resume(meta["chunk_files"], meta["chunk_starts"], meta["frame"], meta["csv_bytes"],
                      meta.get("bonds_csv_bytes"))
        first = meta["frame"] + 1
    else:
        writer.start()
        writer.add_frame(0, sim.positions(), sim.velocities(), [pose_matrix(tool, 0.0) for tool in tools],
                         [(np.zeros(3), np.zeros(3))] * len(tools), bonds=_bond_frame(bonds, 0.0))
        first = 1
    total_steps = frames * spf
    build_seconds = time.perf_counter() - built  # tools placed, bed carved, model, bonds, first frame
    progress.begin("run", (first - 1) * spf)
    step_seconds = 0.0
    draught = None

    def save_checkpoint(frame: int, done: bool) -> None:
        _save_checkpoint(checkpoint_path, sim, tools, writer, {"scene_digest": digest, "device": device,
                                                                "frame": frame, "done": done})

    if first == 1 and writer.chunk_full:
        writer.finish_chunk()
        save_checkpoint(0, False)
    loop_start = time.perf_counter()
    for frame in range(first, frames + 1):
        t0 = time.perf_counter()
        sim.step(spf, progress=lambda s, done: progress.update("run", (frame - 1) * spf + done, total_steps, s.time,
                                                                draught))
        step_seconds += time.perf_counter() - t0
        loads = []
        for i, (spec, tool) in enumerate(zip(scene.tools, tools)):
            load, new = _frame_loads(tool, seen[i])
            seen[i] += len(new["time"])
            if record_forces:
                writer.add_force_rows(spec.name, new, spec.direction)
            loads.append(load)
        if loads:
            draught = -float(np.dot(loads[0][0], scene.tools[0].direction))
        t = sim.time
        writer.add_frame(frame, sim.positions(), sim.velocities(),
                         [pose_matrix(tool, t) for tool in tools], loads, bonds=_bond_frame(bonds, t))
        if writer.chunk_full or frame == frames:
            writer.finish_chunk()
            save_checkpoint(frame, frame == frames)
        progress.update("run", frame * spf, total_steps, t, draught)
        if on_frame is not None:
            on_frame(frame)

    loop_seconds = time.perf_counter() - loop_start
    report = _report(scene, sim, bed, bonds, frames=frames, steps_per_frame=spf, settle_seconds=settle_seconds,
                     build_seconds=build_seconds, step_seconds=step_seconds, write_seconds=writer.seconds,
                     loop_seconds=loop_seconds, surfaces=surfaces)
    writer.close(report)
    atomic_write_text(folder / "report.json", json.dumps(report, indent=2, default=str))
    pngs = _previews(folder, scene, bed, sim.positions(), sim.velocities(), sim.time, tools,
                     writer.csv_path) if previews else []
    return RunResult(folder, writer.root_path, writer.csv_path, pngs, report,
                     writer.bonds_csv_path if bonds is not None else None)


def _save_checkpoint(path: Path, sim, tools, writer, meta: dict) -> None:
    """The state, each tool's force rows and where the results stand (``meta`` plus the writer's files), in
    one file written atomically."""
    arrays = {f"state.{k}": v.numpy() for k, v in sim.state.arrays().items()}
    for i, tool in enumerate(tools):
        h = tool.force_history()
        arrays[f"tool{i}.rows"] = np.column_stack([h["force"], h["torque"]])
    meta = {**meta, "chunk_files": writer.chunk_files, "chunk_starts": writer.chunk_starts,
            "csv_bytes": writer.csv_bytes, "bonds_csv_bytes": writer.bonds_csv_bytes}
    atomic_save_npz(path, {**arrays, "meta": np.array(json.dumps(meta))})


def _previews(folder: Path, scene: Scene, bed, positions, velocities, time_s: float, tools, csv_path) -> list:
    """The PNG previews of the finished run (side view, forces) from its last positions [m] and velocities [m/s]
    at ``time_s`` [s]."""
    from .preview import write_previews

    return write_previews(folder, scene, bed, positions, velocities,
                          [tool.vertices_at(time_s) for tool in tools], [tool.triangles for tool in tools],
                          csv_path)


def _read_checkpoint(scene: Scene, folder: Path, digest: str, device: str):
    """(meta, saved state arrays, saved tool rows) of the stopped run in ``folder``, refused with a SceneError
    if there is none or it is of another scene or device."""
    checkpoint_path = folder / CHECKPOINT
    if not checkpoint_path.exists():
        raise SceneError([f"{folder}: no {CHECKPOINT} to resume from (run without --resume)"])
    with np.load(checkpoint_path) as data:
        meta = json.loads(str(data["meta"]))
        saved_state = {k[len("state."):]: data[k] for k in data.files if k.startswith("state.")}
        saved_rows = [data[f"tool{i}.rows"] for i in range(len(scene.tools))]
    if meta["scene_digest"] != digest:
        raise SceneError([f"{folder}: the scene differs from the one of the stopped run (only run.duration may "
                          "change on resume); run without --resume to start afresh"])
    if meta["device"] != device:
        raise SceneError([f"{folder}: the stopped run ran on {meta['device']}; resume it on the same device "
                          f"(--device {meta['device'].split(':')[0]})"])
    return meta, saved_state, saved_rows


def _report(scene: Scene, sim, bed, bonds, *, frames: int, steps_per_frame: int, settle_seconds: float,
            build_seconds: float, step_seconds: float, write_seconds: float, loop_seconds: float,
            positions=None, report: dict | None = None, surfaces=None) -> dict:
    """The run's report.json: the simulation's report (or ``report``), the run's timings [s], the bed, the soil
    surface each tool was placed on (``surfaces`` [m], ``tool_surfaces_m``), bonds and porosity (of ``positions``
    [m] at the end, default the simulation's)."""
    run = scene.run
    report = sim.report() if report is None else report
    report.update({
        "scene": scene.name, "frames": frames, "steps_per_frame": steps_per_frame,
        "settle_seconds": round(settle_seconds, 3),
        "settle_steps": int(round(scene.bed.settle_time / run.dt)), "build_seconds": round(build_seconds, 3),
        "step_seconds_this_process": round(step_seconds, 3), "write_seconds_this_process": round(write_seconds, 3),
        "output_seconds_this_process": round(loop_seconds - step_seconds, 3),  # frames, CSV, checkpoints
        "bed_surface_m": bed.surface, "bed_settled_for_s": bed.settled_for,
    })
    if surfaces is not None:
        report["tool_surfaces_m"] = [float(s) for s in surfaces]
    if bonds is not None:
        b = bonds.snapshot()
        report["bonds"] = {key: b[key] for key in ("bonds", "intact", "broken_tension", "broken_shear")}
        report["bonds"]["intact_fraction"] = b["intact"] / b["bonds"] if b["bonds"] else None
        report["bonds"]["model"] = report["parts"]["bonds"]
    if scene.profile.active:
        from .profile import describe, run_layers

        surfaces = report.get("tool_surfaces_m") or [None]
        report["profile"] = describe(scene, run_layers(scene, bed, surfaces[0]))
    if "porosity" in run.measurements:
        report.update(_porosity_report(scene, bed, sim.positions() if positions is None else positions))
    return report


def _bond_frame(bonds, t: float) -> dict | None:
    """The bonds' snapshot for a results frame at time ``t`` [s] (None without bonds)."""
    if bonds is None:
        return None
    return {**bonds.snapshot(), "time": t}


def _porosity_report(scene: Scene, bed, positions) -> dict:
    """Porosity of a control volume in the middle of the bed, before and after the run (``positions`` [m]) [-]."""
    lower, upper = bed_control_volume(scene, bed.surface)
    radii = bed.radii
    return {"porosity_control_volume_m": [lower, upper],
            "porosity_before": porosity(bed.positions, radii, lower, upper, resolution=0.25 * float(radii.min())),
            "porosity_after": porosity(positions, radii, lower, upper, resolution=0.25 * float(radii.min()))}
