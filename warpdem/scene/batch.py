"""Several scenes run as batched worlds of one simulation: the same outputs as :func:`run_scene` for each.

::

    results = run_batch([scene_a, scene_b, scene_c], ["out/a", "out/b", "out/c"], device="cuda:0")

Scenes can share a simulation when they differ only in their tools (depth, speed, rake, shape, start...)
and their beds (another seed: the replicates of the calibration loop; another fill): the same bin, materials,
pairs, contact law, time step and frames (:func:`batch_key`). Each scene's bed is its own settled bed (made
once for the scenes that share it) carved for its own tools (as :func:`warpdem.scene.build.build_simulation`
does for one run), each scene is a world (warpdem.engine.model.ModelBuilder.begin_world), and tool j of
every scene is one :class:`~warpdem.interactions.tool_group.ToolGroup`, so a step is one set of launches
for them all. Each world's results (frames, forces.csv, report.json, previews) are written into its own
folder as a run alone would write them, and they are bit for bit the run alone's on the same device
(tests/test_worlds.py, tests/test_sweep_batch.py): the batch only changes how fast they come.

Not batched (refused here; the sweep then runs such scenes one by one): bonds, resume from a checkpoint
(a batch writes none: a stopped batch is run again), scenes whose :func:`batch_key` differ.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import time

import numpy as np

from .build import bed_key, make_bed, make_tool, model_builder
from .files import atomic_write_text
from .folder import claim_folder
from .placement import placement_problems, tool_surfaces
from .profile import particle_materials, run_layers
from .results import ResultsWriter
from .runner import RunResult, _frame_loads, _previews, _report, _tool_tracks, pose_matrix
from .tree import Scene, SceneError
from .usd import save_scene
from .validate import validate

__all__ = ["run_batch", "batch_key", "batch_problems"]


def batch_key(scene: Scene) -> str:
    """A digest of everything but the tools' own specs (their count stays in) and the bed: scenes with the same
    key can run as worlds of one simulation, each world with its own bed (worlds never touch)."""
    rest = tuple((f.name, getattr(scene, f.name)) for f in dataclasses.fields(scene)
                 if f.name not in ("name", "description", "tools", "bed"))
    text = repr((rest, tuple(repr(t.material) for t in scene.tools)))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def batch_problems(scenes: list[Scene]) -> list[str]:
    """Why these scenes cannot run as one batch ([] if they can)."""
    problems = []
    if not scenes:
        return ["a batch needs at least one scene"]
    keys = [batch_key(s) for s in scenes]
    for k, (scene, key) in enumerate(zip(scenes, keys)):
        if key != keys[0]:
            problems.append(f"scene {k} ('{scene.name}') differs from scene 0 in more than its tools and bed (bin, "
                            "materials, pairs, contact law or run settings): run it in a batch of its own")
        if scene.bonds is not None:
            problems.append(f"scene {k} ('{scene.name}') has bonds: bonded beds are not batched yet")
        if not scene.tools:
            problems.append(f"scene {k} ('{scene.name}') has no tool")
    return problems


def run_batch(scenes: list[Scene], folders: list, *, device=None, overwrite: bool = False, previews: bool = True,
              progress=None) -> list[RunResult]:
    """Run ``scenes`` as the worlds of one simulation, each into its folder; returns their RunResults in order.

    ``progress``: called as ``progress(steps_done, total_steps)`` after each frame. Raises SceneError when the
    scenes cannot share a simulation (:func:`batch_problems`) or one is invalid, before anything runs.
    """
    import warp as wp

    if len(scenes) != len(folders):
        raise SceneError([f"{len(scenes)} scenes and {len(folders)} folders: give one folder a scene"], "batch")
    for scene in scenes:
        validate(scene)
    problems = batch_problems(scenes)
    if problems:
        raise SceneError(problems, "batch")
    device = str(wp.get_device(device))
    with contextlib.ExitStack() as stack:
        claimed = [stack.enter_context(claim_folder(f, resume=False, overwrite=overwrite)) for f in folders]
        return _run(scenes, claimed, device, previews, progress)


def _run(scenes, folders, device, previews, progress):
    from ..engine.simulation import Simulation
    from ..interactions.tool import particles_overlapping
    from ..interactions.tool_group import ToolGroup

    started = time.perf_counter()
    scene_files = []
    for scene, folder in zip(scenes, folders):
        (folder / "checkpoint.npz").unlink(missing_ok=True)
        scene_files.append(folder / "scene.usda")
        save_scene(scene, scene_files[-1])
    # each scene's own bed, settled once for the scenes that share it (each folder holds it where the sweep
    # linked it there)
    settled = {}
    for scene, folder in zip(scenes, folders):
        if bed_key(scene) not in settled:
            settled[bed_key(scene)] = make_bed(scene, device=device, cache_dir=folder)
    settle_seconds = time.perf_counter() - started
    built = time.perf_counter()
    beds, tools, surfaces = [], [], []
    for k, scene in enumerate(scenes):
        bed = settled[bed_key(scene)]
        surfaces.append(tool_surfaces(scene, bed.positions, bed.radii, bed.surface))
        misplaced = placement_problems(scene, surface=surfaces[-1])
        if misplaced:
            raise SceneError([f"scene {k} ('{scene.name}'): {p.path}: {p.message}" for p in misplaced], "batch")
        own = [make_tool(t, surface, scene.bin.width) for t, surface in zip(scene.tools, surfaces[-1])]
        remove = np.zeros(len(bed.positions), dtype=bool)
        for tool in own:
            tool.world = k
            remove |= particles_overlapping(tool.vertices, tool.triangles, bed.positions, bed.radii, device=device)
        beds.append(bed.without(remove))
        tools.append(own)
    first = scenes[0]
    builder = model_builder(first, beds[0].positions, beds[0].radii, velocities=beds[0].velocities,
                            angular_velocities=beds[0].angular_velocities, open_start=first.bin.open_start,
                            layers=run_layers(first, beds[0], surfaces[0][0] if surfaces[0] else None))
    for k, b in enumerate(beds[1:], 1):  # each world's bed in its own layers (the layers' materials are the scenes')
        builder.begin_world()
        own_surface = surfaces[k][0] if surfaces[k] else None
        builder.add_particles(b.positions, b.radii, particle_materials(first, run_layers(first, b, own_surface)),
                              velocities=b.velocities, angular_velocities=b.angular_velocities)
    model = builder.finalize(device)
    groups = [ToolGroup([tools[k][j] for k in range(len(scenes))], name=f"tools{j}") for j in range(len(first.tools))]
    sim = Simulation(model, dt=first.run.dt, contact=first.contact, allow_large_dt=first.run.allow_large_dt,
                     skin=first.run.skin, interactions=groups)
    run = first.run
    spf, frames = run.steps_per_frame, run.frame_count
    ranges = [slice(a, a + n) for a, n in model.world_ranges]
    writers = [ResultsWriter(folder, scene_file, b.radii, b.positions, _tool_tracks(scene, own),
                             frame_interval=spf * run.dt, frames_per_chunk=run.frames_per_chunk, dt=run.dt,
                             steps_per_frame=spf, displacement="displacement" in run.measurements, bonds=False)
               for folder, scene_file, b, scene, own in zip(folders, scene_files, beds, scenes, tools)]
    x, v = sim.positions(), sim.velocities()
    for writer, sl, own in zip(writers, ranges, tools):
        writer.start()
        writer.add_frame(0, x[sl], v[sl], [pose_matrix(t, 0.0) for t in own], [(np.zeros(3), np.zeros(3))] * len(own))
        if writer.chunk_full:
            writer.finish_chunk()
    build_seconds = time.perf_counter() - built
    record_forces = "forces" in run.measurements
    seen = [[0] * len(own) for own in tools]
    step_seconds = 0.0
    loop_start = time.perf_counter()
    for frame in range(1, frames + 1):
        t0 = time.perf_counter()
        sim.step(spf)
        step_seconds += time.perf_counter() - t0
        x, v, t = sim.positions(), sim.velocities(), sim.time
        for k, (scene, writer, sl, own) in enumerate(zip(scenes, writers, ranges, tools)):
            loads = []
            for j, (spec, tool) in enumerate(zip(scene.tools, own)):
                load, new = _frame_loads(tool, seen[k][j])
                seen[k][j] += len(new["time"])
                if record_forces:
                    writer.add_force_rows(spec.name, new, spec.direction)
                loads.append(load)
            writer.add_frame(frame, x[sl], v[sl], [pose_matrix(tool, t) for tool in own], loads)
            if writer.chunk_full or frame == frames:
                writer.finish_chunk()
        if progress is not None:
            progress(frame * spf, frames * spf)
    loop_seconds = time.perf_counter() - loop_start
    batch_report = sim.report()
    results = []
    x, v = sim.positions(), sim.velocities()
    for k, (scene, folder, writer, sl, b, own, placed_on) in enumerate(zip(scenes, folders, writers, ranges, beds,
                                                                            tools, surfaces)):
        report = {**batch_report, "particle_count": sl.stop - sl.start,
                  "parts": {p.removesuffix(f"[world {k}]"): d for p, d in batch_report["parts"].items()
                            if not p.startswith("tool:") or p.endswith(f"[world {k}]")},
                  "batch": {"worlds": len(scenes), "world": k, "particles_in_batch": model.particle_count,
                            "timings": "settle, build, step and output seconds are the whole batch's"}}
        report = _report(scene, sim, b, None, frames=frames, steps_per_frame=spf, settle_seconds=settle_seconds,
                         build_seconds=build_seconds, step_seconds=step_seconds, write_seconds=writer.seconds,
                         loop_seconds=loop_seconds, positions=x[sl], report=report, surfaces=placed_on)
        writer.close(report)
        atomic_write_text(folder / "report.json", json.dumps(report, indent=2, default=str))
        pngs = _previews(folder, scene, b, x[sl], v[sl], sim.time, own, writer.csv_path) if previews else []
        results.append(RunResult(folder, writer.root_path, writer.csv_path, pngs, report, None))
    return results
