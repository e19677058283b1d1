"""Run a sweep: every condition of a plan as a run of its own, on a local process pool or a Dask cluster.

::

    result = run_sweep(scene, plan, "out/sweep", workers=2, device="cpu")
    result = run_sweep(scene, plan, "out/sweep", client=dask_client)       # an existing Dask cluster
    result = run_sweep(scene, plan, "out/sweep", resume=True)              # after a stop: the rows not done

Layout of the sweep's folder::

    sweep.csv        one row a run (warpdem.sweep.table), rewritten as each run ends
    sweep.usda       every done run as a variant of /Sweep's variant set "run"
    sweep.json       the plan, the scene's digest, the devices
    scene.usda       the scene the conditions are applied to
    plots/           one PNG per measure against each factor
    beds/            the settled beds (warpdem.sweep.bed_cache), one per distinct bed
    runs/run_NNN/    each run's own outputs (result.usda, forces.csv, report.json, measures.json, ...)
    sweep.lock       held while a sweep runs here: a second sweep into the folder is refused

A run that raises is a row with status ``failed`` and the error; the other runs go on. With
``resume`` the rows already ``done`` are kept as they are and only the others run (the plan
and the scene must be the ones of the stopped sweep).

Workers: ``workers`` processes started with ``spawn`` (each imports Warp afresh), each on one
device of ``devices`` (round robin: ``["cuda:0", "cuda:1"]`` puts one worker on each GPU);
``workers=0`` runs everything in this process. The pool is kept for the next sweep of this process
with the same workers and devices (stopped at exit, or when a worker died or a sweep was interrupted).
With a Dask ``client`` (or ``scheduler``, the address of a running scheduler) the runs are submitted
to that cluster instead; every worker must import this warpdem and see the sweep's folder (a shared
file system), and each run uses ``device`` (give a GPU worker its own card with
``CUDA_VISIBLE_DEVICES``, as dask-cuda does).
"""

from __future__ import annotations

import atexit
import concurrent.futures as cf
import dataclasses
import hashlib
import inspect
import json
import multiprocessing
import os
import time
import traceback
from pathlib import Path

from ..scene.tree import Scene, SceneError
from .bed_cache import BedCache, file_lock
from .measures import MEASURES, run_tool_surface
from .plan import Plan, _text, scene_for
from .table import read_table, write_plots, write_sweep_stage, write_table

__all__ = ["run_sweep", "run_one", "run_batch_tasks", "batches", "batch_size", "SweepResult", "SweepError"]

TABLE, STAGE, META, LOCK = "sweep.csv", "sweep.usda", "sweep.json", "sweep.lock"


class SweepError(SceneError):
    """A sweep that cannot start (the folder is busy, or a resume does not match)."""

    def __init__(self, problems_: list[str]):
        super().__init__(problems_, source="sweep")


@dataclasses.dataclass
class SweepResult:
    """Where a sweep's outputs went, and its rows (dicts keyed by factor path, measure and status keys)."""

    folder: Path
    csv: Path
    usd: Path
    plots: list
    rows: list
    ran: list  # the run numbers that ran in this call (not kept from a stopped sweep)


def _digest(scene: Scene) -> str:
    from ..scene.usd import scene_text

    return hashlib.sha256(scene_text(scene).encode()).hexdigest()


# --------------------------------------------------------------------------------------------
# one run (in a worker process)

_WORKER_DEVICE = None


def _init_worker(devices, counter) -> None:
    """Pool initializer: this worker's device (the next of ``devices``), Warp quiet and initialised."""
    global _WORKER_DEVICE
    with counter.get_lock():
        index = counter.value
        counter.value += 1
    _WORKER_DEVICE = devices[index % len(devices)]
    import warp as wp

    _quiet(wp)
    wp.init()


def _shared(path: str, shared: tuple) -> bool:
    """Whether ``path`` is one of the ``share_bed`` paths or lies below one."""
    return any(path == p or path.startswith(p + ".") for p in shared)


def _quiet(wp) -> None:
    """No Warp greeting or module-load lines from the workers (warnings still show)."""
    wp.config.quiet = True
    if hasattr(wp, "LOG_WARNING"):
        wp.config.log_level = wp.LOG_WARNING


def run_one(task: dict) -> dict:
    """Run one condition of a sweep and return its row; never raises (a failure is the row's ``error``).

    ``task``: ``index``, ``scene`` (the sweep's scene), ``condition`` (path -> value), ``folder``
    (the sweep's folder), ``device`` (None: the worker's own), ``window`` (travel window [m] or
    None), ``previews`` (write each run's PNGs), ``share_bed`` (paths whose values settle no bed
    of their own: the run starts from the bed of the sweep's scene's values there).
    """
    import warp as wp

    _quiet(wp)
    from ..scene.build import bed_key, make_tool
    from ..scene.runner import Progress, run_scene
    from .measures import run_measures

    start = time.perf_counter()
    index = int(task["index"])
    folder = Path(task["folder"])
    run_folder = folder / "runs" / f"run_{index:03d}"
    device = task.get("device") or _WORKER_DEVICE
    row = {"run": index, **task["condition"], **{m: float("nan") for m in MEASURES}, "status": "failed",
           "error": "", "device": str(device), "batch": 1, "bed": "", "folder": str(run_folder.relative_to(folder))}
    try:
        scene, bed_scene = _task_scenes(task)
        row["bed"] = bed_key(bed_scene)
        device = str(wp.get_device(device))
        row["device"] = device
        cache = BedCache(folder / "beds")
        cache.prepare(bed_scene, device=device)
        cache.link_into(bed_scene, run_folder, as_scene=scene)
        # the run's folder holds its bed already (and a failed try's files on resume): let run_scene write
        # over them where it knows an overwrite flag (the output-folder guard of issue 12)
        options = {"overwrite": True} if "overwrite" in inspect.signature(run_scene).parameters else {}
        result = run_scene(scene, run_folder, device=device, progress=Progress(enabled=False),
                           previews=bool(task.get("previews", True)), **options)
        tools = [make_tool(scene.tools[0], run_tool_surface(result.report), scene.bin.width)]
        row.update(run_measures(scene, result, tools, window=task.get("window"),
                                bed_porosity=cache.info(bed_scene).get("porosity")))
        row["status"] = "done"
    except Exception as exc:  # noqa: BLE001 - a failed run is a row, the sweep goes on
        message = " ".join(f"{type(exc).__name__}: {exc}".split())
        row["error"] = message[:2000]
        run_folder.mkdir(parents=True, exist_ok=True)
        (run_folder / "error.txt").write_text(traceback.format_exc())
    row["wall_time"] = round(time.perf_counter() - start, 3)
    return row


def _task_scenes(task: dict):
    """(the run's scene, the scene its bed is settled with) of a task."""
    shared = tuple(task.get("share_bed") or ())
    scene = scene_for(task["scene"], task["condition"])
    bed_scene = scene_for(task["scene"], {p: v for p, v in task["condition"].items() if not _shared(p, shared)})
    return scene, bed_scene


def run_batch_tasks(tasks: list[dict], isolations_left: int | None = None) -> list[dict]:
    """Run tasks that can share a simulation (:func:`batches`) as batched worlds (warpdem.scene.batch) and return
    their rows; never raises. If the batch fails (one world's error stops them all), it runs again: on a GPU, where
    the error names its world (``SimulationError.world``: an overlap or a NaN in one run), that task alone and the
    others as one batch, up to (n - 1) // 2 times (warpdem.engine.guards.world_to_rerun_without); otherwise each
    task alone. Either way a failing run is a row with its own reason and the others are done."""
    if len(tasks) == 1:
        return [run_one(tasks[0])]
    import warp as wp

    _quiet(wp)
    from ..scene.batch import run_batch
    from ..scene.build import bed_key, make_tool
    from .measures import run_measures

    start = time.perf_counter()
    folder = Path(tasks[0]["folder"])
    try:
        device = str(wp.get_device(tasks[0].get("device") or _WORKER_DEVICE))
        scenes, bed_scenes, folders = [], [], []
        cache = BedCache(folder / "beds")
        for task in tasks:
            scene, bed_scene = _task_scenes(task)
            run_folder = folder / "runs" / f"run_{int(task['index']):03d}"
            cache.prepare(bed_scene, device=device)
            cache.link_into(bed_scene, run_folder, as_scene=scene)
            scenes.append(scene)
            bed_scenes.append(bed_scene)
            folders.append(run_folder)
        results = run_batch(scenes, folders, device=device, overwrite=True, previews=bool(tasks[0].get("previews", True)))
        wall = time.perf_counter() - start
        rows = []
        for task, scene, bed_scene, run_folder, result in zip(tasks, scenes, bed_scenes, folders, results):
            row = {"run": int(task["index"]), **task["condition"], **{m: float("nan") for m in MEASURES},
                   "status": "done", "error": "", "device": device, "batch": len(tasks), "bed": bed_key(bed_scene),
                   "folder": str(run_folder.relative_to(folder))}
            tools = [make_tool(scene.tools[0], run_tool_surface(result.report), scene.bin.width)]
            row.update(run_measures(scene, result, tools, window=task.get("window"),
                                    bed_porosity=cache.info(bed_scene).get("porosity")))
            row["wall_time"] = round(wall / len(tasks), 3)  # its share: the rows' wall times add up to the batch's
            rows.append(row)
        return rows
    except Exception as exc:  # noqa: BLE001 - the batch failed
        from ..engine.guards import world_to_rerun_without

        left = (len(tasks) - 1) // 2 if isolations_left is None else isolations_left
        world = world_to_rerun_without(exc, len(tasks), tasks[0].get("device") or _WORKER_DEVICE, left)
        if world is not None:
            rest = run_batch_tasks(tasks[:world] + tasks[world + 1:], left - 1)
            return rest[:world] + [run_one(tasks[world])] + rest[world:]
        return [run_one(task) for task in tasks]


def batches(tasks: list[dict], size: int) -> list[list[dict]]:
    """The tasks in groups that can share a simulation (warpdem.scene.batch.batch_key: they differ only in their
    tools and beds), at most ``size`` a group, in plan order within each group; a task that cannot be batched is
    a group of its own."""
    from ..scene.batch import batch_key, batch_problems

    groups: dict = {}
    for task in tasks:
        scene, _ = _task_scenes(task)
        key = batch_key(scene) if not batch_problems([scene]) else ("alone", task["index"])
        groups.setdefault(key, []).append(task)
    out = []
    for group in groups.values():
        out += [group[k:k + size] for k in range(0, len(group), max(1, int(size)))]
    return out


def batch_size(batch, device) -> int:
    """Worlds a batch: ``batch`` as given (an int), or for "auto" 16 on a GPU (the measured best of
    tools/bench_batch.py on an H200: 3 x the single run's throughput; 32 gave less) and 1 on the CPU (one thread:
    a batch runs no faster than its runs one after another)."""
    if batch in (None, "", 0, 1, "1"):
        return 1
    if batch == "auto":
        from ..engine.guards import runs_on_gpu

        return 16 if runs_on_gpu(device) else 1
    size = int(batch)
    if size < 1:
        raise SweepError([f"batch = {batch}: give a number of worlds >= 1, or 'auto'"])
    return size


# --------------------------------------------------------------------------------------------
# the sweep


def _pending_row(index: int, condition: dict, folder: Path) -> dict:
    return {"run": index, **condition, "status": "pending", "error": "", "device": "", "bed": "",
            "folder": str(Path("runs") / f"run_{index:03d}")}


def _resume_rows(folder: Path, plan: Plan, digest: str, share_bed: tuple = ()) -> dict:
    """The done rows of a stopped sweep (as text), by run number; SweepError when it is not this plan's."""
    meta = json.loads((folder / META).read_text()) if (folder / META).exists() else None
    if meta is None or not (folder / TABLE).exists():
        raise SweepError([f"{folder}: no {TABLE} and {META} of a stopped sweep to resume (run without --resume)"])
    conditions = [{k: _text(v) for k, v in c.items()} for c in plan.conditions]
    if (meta["scene_digest"] != digest or meta["factors"] != plan.factors or meta["conditions"] != conditions
            or meta.get("share_bed", []) != list(share_bed)):
        raise SweepError([f"{folder}: the scene, the plan or the shared-bed paths differ from the stopped sweep's; "
                          "resume with the same ones, or sweep into another folder"])
    _, rows = read_table(folder / TABLE)
    return {int(r["run"]): _typed(r, plan.conditions[int(r["run"])]) for r in rows if r.get("status") == "done"}


def _typed(row: dict, condition: dict) -> dict:
    """A done row read back from sweep.csv with numbers as numbers and the plan's own condition values."""
    out = dict(row)
    out["run"] = int(row["run"])
    out.update(condition)
    for key in list(MEASURES) + ["wall_time", "batch"]:
        text = row.get(key, "")
        try:
            out[key] = int(text) if text.lstrip("-").isdigit() else float(text) if text else float("nan")
        except ValueError:
            pass
    return out


def run_sweep(scene: Scene, plan: Plan, folder, *, workers: int = 1, device: str | None = "cpu",
              devices: list | None = None, client=None, scheduler: str | None = None, resume: bool = False,
              window: tuple[float, float] | None = None, share_bed: tuple = (), previews: bool = True,
              plots: bool = True, on_row=None, batch=None) -> SweepResult:
    """Run every condition of ``plan`` on ``scene`` into ``folder`` (see the module docstring).

    Args:
        scene: The scene the conditions are applied to (not changed).
        plan: From :func:`warpdem.sweep.plan.grid_plan` or :func:`~warpdem.sweep.plan.csv_plan`.
        folder: The sweep's folder (created).
        workers: Local worker processes (0: in this process). Ignored with a Dask client.
        device: Warp device of every run ("cpu", "cuda:0"), unless ``devices`` is given.
        devices: One device a local worker, round robin (e.g. ["cuda:0", "cuda:1"]).
        client: A ``dask.distributed.Client``; ``scheduler``: the address of one to connect to.
        resume: Keep the done rows of the stopped sweep in ``folder`` and run the others.
        window: Travel window [m] (from, to) of the steady-state force statistics (default: the second
            half of the travel).
        share_bed: Paths (or prefixes, e.g. ``"contact"``) that the bed settles with but that shall
            not give each level a bed of its own: every run starts from the bed settled with the
            scene's own values there (the same packing, another law for the tool run).
        previews: Each run's PNG previews.  plots: The sweep's PNGs.
        on_row: Called as ``on_row(row)`` after each run's row is written.
        batch: Runs that differ only in their tools share one simulation as batched worlds, this many at
            most ("auto": 16 on a GPU, none on the CPU: :func:`batch_size`; None or 1: every run alone).
            Each run's results are bitwise those of the run alone on the same device; a batch is one task of
            the pool or cluster.

    Raises:
        SweepError: another sweep holds the folder, the folder holds a sweep and ``resume`` is off,
            or a resume that does not match.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    try:
        lock = file_lock(folder / LOCK, blocking=False)
        lock.__enter__()
    except BlockingIOError:
        raise SweepError([f"{folder}: another sweep is running into this folder"]) from None
    try:
        return _run_locked(scene, plan, folder, workers=workers, device=device, devices=devices, client=client,
                           scheduler=scheduler, resume=resume, window=window, share_bed=tuple(share_bed),
                           previews=previews, plots=plots, on_row=on_row,
                           batch=batch_size(batch, (devices or [device])[0]))
    finally:
        lock.__exit__(None, None, None)


def _run_locked(scene, plan, folder, *, workers, device, devices, client, scheduler, resume, window, share_bed,
                previews, plots, on_row, batch) -> SweepResult:
    from ..scene.usd import save_scene

    digest = _digest(scene)
    if resume:
        kept = _resume_rows(folder, plan, digest, share_bed)
    else:
        if (folder / TABLE).exists():
            raise SweepError([f"{folder}: holds a sweep already ({TABLE}); continue it with --resume, or sweep "
                              "into another folder"])
        kept = {}
    save_scene(scene, folder / "scene.usda")
    meta = {"scene": scene.name, "scene_digest": digest, "factors": plan.factors,
            "conditions": [{k: _text(v) for k, v in c.items()} for c in plan.conditions],
            "window_m": list(window) if window is not None else None, "share_bed": list(share_bed),
            "executor": "dask" if (client is not None or scheduler) else ("local" if workers else "in-process"),
            "devices": devices or [device], "batch": batch}
    (folder / META).write_text(json.dumps(meta, indent=2))
    rows = {i: kept.get(i) or _pending_row(i, c, folder) for i, c in enumerate(plan.conditions)}
    write_table(folder / TABLE, plan.factors, list(rows.values()))
    todo = [i for i in rows if i not in kept]
    tasks = [{"index": i, "scene": scene, "condition": plan.conditions[i], "folder": str(folder),
              "device": None if (devices and client is None and scheduler is None and workers) else device,
              "window": window, "share_bed": share_bed, "previews": previews} for i in todo]

    def record(rows_done: list) -> None:
        for row in rows_done:
            rows[int(row["run"])] = row
        write_table(folder / TABLE, plan.factors, list(rows.values()))
        if on_row is not None:
            for row in rows_done:
                on_row(row)

    groups = batches(tasks, batch) if batch > 1 else [[task] for task in tasks]
    if client is not None or scheduler:
        _run_dask(groups, record, client, scheduler)
    elif workers and groups:
        _run_pool(groups, record, workers, devices or [device])
    else:
        for group in groups:
            record(run_batch_tasks(group))
    ordered = [rows[i] for i in sorted(rows)]
    usd = write_sweep_stage(folder / STAGE, plan.factors, ordered)
    pngs = write_plots(folder / "plots", plan.factors, ordered) if plots else []
    return SweepResult(folder, folder / TABLE, usd, pngs, ordered, todo)


def _result(future, group: list) -> list:
    """The rows of a finished future (a group of tasks); failed rows when its worker died (run_batch_tasks itself
    never raises)."""
    try:
        return future.result()
    except Exception as exc:  # noqa: BLE001 - a worker process that died (a crash, killed for memory)
        rows = []
        for task in group:
            row = _pending_row(int(task["index"]), task["condition"], Path(task["folder"]))
            row.update({m: float("nan") for m in MEASURES})
            row.update(status="failed", error=f"the worker running it died: {type(exc).__name__}: {exc}"[:2000],
                       device=str(task.get("device") or ""), wall_time=float("nan"), batch=len(group))
            rows.append(row)
        return rows


# the local pools of this process, by (workers, devices): kept from one sweep to the next, so that a caller
# making many small sweeps (the calibration loop: a stage each) starts and initialises its workers once
_POOLS: dict = {}


def _pool(workers: int, devices: list) -> cf.ProcessPoolExecutor:
    """The live local pool of ``workers`` processes on ``devices`` (started on first use; its workers start
    as runs are submitted to it)."""
    key = (int(workers), tuple(devices))
    pool = _POOLS.get(key)
    if pool is not None and not getattr(pool, "_broken", False):
        return pool
    if pool is not None:
        _close_pool(key)
    context = multiprocessing.get_context("spawn")
    counter = context.Value("i", 0)
    pool = cf.ProcessPoolExecutor(max_workers=int(workers), mp_context=context, initializer=_init_worker,
                                  initargs=(list(devices), counter))
    _POOLS[key] = pool
    return pool


def _close_pool(key) -> None:
    pool = _POOLS.pop(key, None)
    if pool is not None:
        pool.shutdown(wait=True, cancel_futures=True)


def _close_pools() -> None:
    """Stop every kept pool's workers (at exit)."""
    for key in list(_POOLS):
        _close_pool(key)


atexit.register(_close_pools)


def _run_pool(groups, record, workers: int, devices: list) -> None:
    key = (int(workers), tuple(devices))
    pool = _pool(workers, devices)
    futures = {pool.submit(run_batch_tasks, group): group for group in groups}
    try:
        for future in cf.as_completed(futures):
            record(_result(future, futures[future]))
    except BaseException:  # a stop (an interrupt, a failed record): the pool is not kept half-busy
        for f in futures:
            f.cancel()
        _close_pool(key)
        raise
    if getattr(pool, "_broken", False):  # a worker died: the next sweep starts a fresh pool
        _close_pool(key)


def _run_dask(groups, record, client, scheduler) -> None:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise SweepError(["a Dask cluster needs the optional extra: python -m pip install 'warpdem[dask]'"]) from None
    own = client is None
    if own:
        client = Client(scheduler)
    try:
        futures = {client.submit(run_batch_tasks, group, pure=False,
                                 key=f"warpdem-run-{group[0]['index']}-{os.getpid()}"): group for group in groups}
        for future in as_completed(futures):
            record(_result(future, futures[future]))
    finally:
        if own:
            client.close()
