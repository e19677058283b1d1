"""The calibration loop's DEM runs: every (condition, effect settings, replicate) is one run of the
sweep machinery (:func:`warpdem.sweep.run_sweep`), kept in a cache folder so that runs that depend
only on the scene, the design and the effect library (the baseline, the replicates, the sensitivity
levels) are made once and reused by every data set calibrated against the same scene.

A run's key is the SHA-256 of the scene's USD text, its settings and warpdem's source (:func:`code_digest`:
another version of the code runs it again; a tool run's key leaves out the lab's source); its measures are kept as
``<cache>/runs/<key>.json`` (written whole, then renamed: a stopped calibration loses no finished
run); a run the physics refused (an overlap or time-step guard) is kept as ``<key>.refused`` with its
error, so that the same settings are not run again. The runs of one stage go out together (one sweep
folder ``<cache>/stages/<stage>-<digest>``; a local process pool, a Dask cluster, or in this process),
sharing the settled beds of the cache (``<cache>/beds``): every run of one replicate starts from that
replicate's bed, whatever the contact-law settings (measured conditions start from one bed, as in a
soil bin).

Replicates are realisations of the same condition (:func:`replicate_settings`): beds settled from
other seeds, or, for a bed read from a file, the tool shifted sideways by half a particle diameter.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from ..lab.conditions import is_lab_path
from ..scene.paths import get_parameter
from ..scene.tree import Scene
from .measured import QUANTITIES, measure_key

__all__ = ["RunCache", "with_travel", "replicate_settings", "RunFailed", "WorkerDied"]


# modules that do not shape a run's numbers (the loop's statistics, its report, the command lines; the effect
# library, which reaches a run only as its settings, and those are in the key; the lab's target search and
# Mohr-Coulomb fit, which read the tests' measures)
_NOT_IN_RUNS = {"calibration/loop.py", "calibration/stats.py", "calibration/report.py", "calibration/cli.py",
                "calibration/synthetic.py", "calibration/effects.py", "cli.py",
                "lab/targets.py", "lab/cli.py", "lab/mohr_coulomb.py", "lab/kept.py"}


_NOT_IN_TOOL_RUNS = ("lab/", "bench/")
"""Folders of the package a tool run never imports (the lab tests; benchmark cases, which reach a run only as
a scene, and the scene is in the key): a change there leaves the cached tool runs valid."""


@functools.lru_cache(maxsize=2)
def code_digest(lab: bool = True) -> str:
    """SHA-256 of warpdem's source files that make a run (every .py of the package but :data:`_NOT_IN_RUNS`,
    by relative path; with ``lab`` False, a tool run's, without :data:`_NOT_IN_TOOL_RUNS` too): part of every
    cache key, so that a run cached by other code (another version, a change to the engine or the lab tests)
    is run again rather than reused."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        name = path.relative_to(root).as_posix()
        if name not in _NOT_IN_RUNS and (lab or not name.startswith(_NOT_IN_TOOL_RUNS)):
            h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


# the errors of a run the physics refuses (an overlap or time-step guard, a lab test whose servo lost its target,
# warpdem.lab.sample.servo_problem): the same settings and code fail again, so they are kept beside the finished
# runs (``<key>.refused``) and not run a second time
_REFUSALS = ("SimulationError:", "TimeStepError:", "servo:")


class RunFailed(RuntimeError):
    """A DEM run of the calibration failed (its error and folder in the message): the physics refused it
    (an overlap or time-step guard, a scene error), so that setting is out of reach."""


class RunBroken(RuntimeError):
    """A DEM run of the calibration raised an error that no physics or scene check raises (a TypeError, an
    IndexError, ...: :data:`_BUG_ERRORS`): a fault in warpdem or its installation, not a setting out of reach.
    The calibration stops rather than take it for a refusal (which would drop that level or bound the search
    there and go on to a plausible-looking answer); finished runs are kept in the cache."""


# error types that signal a fault in the code, not a physics refusal or a scene error: a run failing with one of
# them stops the calibration (RunBroken)
_BUG_ERRORS = ("TypeError", "AttributeError", "NameError", "UnboundLocalError", "IndexError", "KeyError",
               "ZeroDivisionError", "AssertionError", "ImportError", "ModuleNotFoundError", "NotImplementedError",
               "RecursionError", "SyntaxError")


def _is_bug(error: str) -> bool:
    """Whether a run's error (``Type: text``, as a sweep row holds it) is one of :data:`_BUG_ERRORS`."""
    return str(error).split(":", 1)[0].strip() in _BUG_ERRORS


def _stop_if_broken(broken: list, total: int, stage: str, where: str) -> None:
    if broken:
        raise RunBroken(f"{len(broken)} of {total} runs of stage '{stage}' failed with an error no physics or scene "
                        f"check raises ({where}; each run's error.txt holds the traceback): " + "; ".join(broken[:2])
                        + ". This is a fault in warpdem or its installation, not a setting out of reach: the "
                        "calibration stops (finished runs are kept in the cache); please report it with that folder")


class WorkerDied(RuntimeError):
    """A worker process running a DEM run died (killed, out of memory, a broken import): nothing about the
    run's settings; the calibration stops (finished runs are kept in the cache)."""


def with_travel(scene: Scene, condition: dict) -> dict:
    """``condition`` with ``run.duration`` set so the tool travels the scene's own distance when the
    condition changes the tool's speed (and does not set the duration itself) [s]."""
    out = dict(condition)
    speed_paths = [p for p in out if p in ("tool.speed", f"tools.{scene.tools[0].name}.speed", "tools[0].speed")]
    if speed_paths and "run.duration" not in out:
        travel = float(scene.tools[0].speed) * float(scene.run.duration)
        speed = float(out[speed_paths[0]])
        if speed > 0:
            out["run.duration"] = travel / speed
    return out


def replicate_settings(scene: Scene, count: int, *, mode: str = "auto", shift: float | None = None,
                       first: int = 0) -> list[dict]:
    """The settings (path -> value) of ``count`` replicates (realisations of one condition).

    ``mode``: ``"seed"`` — each replicate settles its own bed from another seed (``bed.seed`` + first + k;
    the cleanest realisation: no geometry changes); ``"lab"`` — lab tests, each replicate its own sample
    (``lab.seed``); ``"shift"`` — one bed, the tool shifted sideways by
    0, +s, -s, +2s, ... (s = ``shift``, default half a mean particle diameter), for beds read from a file,
    which cannot be reseeded; ``"auto"`` — seed, or shift for a file bed.
    """
    if mode == "auto":
        mode = "shift" if scene.bed.kind == "file" else "seed"
    if mode == "lab":
        from ..lab.shear_box import ShearBox

        return [{"lab.seed": int(ShearBox().seed) + first + k} for k in range(count)]
    if mode == "seed":
        return [{"bed.seed": int(scene.bed.seed) + first + k} for k in range(count)]
    if mode != "shift":
        raise ValueError(f"replicate mode '{mode}': use seed, shift or auto")
    from ..scene.file_bed import bed_radius_range

    s = float(shift) if shift is not None else 0.5 * float(sum(bed_radius_range(scene.bed)))
    base = float(scene.tools[0].lateral_offset)
    steps = [0.0]
    k = 1
    while len(steps) < first + count:
        steps += [k * s, -k * s]
        k += 1
    path = f"tools.{scene.tools[0].name}.lateral_offset"
    return [{path: base + o} for o in steps[first:first + count]]


def _text(value) -> str:
    if isinstance(value, float):
        return repr(float(value))
    if isinstance(value, (tuple, list)):
        return ";".join(_text(v) for v in value)
    return str(value)


@dataclasses.dataclass
class RunCache:
    """Cached DEM runs of one scene.

    Attributes:
        scene: The scene every run applies its settings to.
        folder: The cache folder (created).
        device: Warp device of the runs ("cpu", "cuda:0").
        workers: Local worker processes (0: in this process).
        scheduler: Address of a Dask scheduler (runs go there instead), or a ``client``.
        window: Travel window [m] of the force statistics (None: the second half of the travel).
        batch: Batched worlds of the stage's runs (:func:`warpdem.sweep.run_sweep`'s ``batch``; "auto" by default).
        runs_made: Runs this object has made (not taken from the cache).
        runs_used: Distinct runs this object has returned (made or cached).
    """

    scene: Scene
    folder: Path
    device: str = "cpu"
    workers: int = 0
    scheduler: str | None = None
    client: object = None
    window: tuple | None = None
    progress: object = None
    batch: object = "auto"  # runs that differ only in their tools as batched worlds (run_sweep: 16 on a GPU, off on the CPU)
    runs_made: int = 0
    runs_used: set = dataclasses.field(default_factory=set)

    def __post_init__(self):
        from ..scene.usd import scene_text

        self.folder = Path(self.folder)
        (self.folder / "runs").mkdir(parents=True, exist_ok=True)
        (self.folder / "beds").mkdir(parents=True, exist_ok=True)
        self._scene_digest = hashlib.sha256(scene_text(self.scene).encode()).hexdigest()
        self._memory: dict = {}

    def key(self, settings: dict) -> str:
        """The cache key of a run: the scene, its settings (path -> value) and the code that runs it."""
        lab = any(is_lab_path(p) for p in settings)
        text = json.dumps({"scene": self._scene_digest, "code": code_digest(lab=lab),
                           "window": list(self.window) if self.window else None,
                           "settings": {k: _text(v) for k, v in sorted(settings.items())}}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:24]

    def _load(self, key: str):
        if key in self._memory:
            return self._memory[key]
        path = self.folder / "runs" / f"{key}.json"
        if path.exists():
            row = json.loads(path.read_text())
            self._memory[key] = row
            return row
        return None

    def _store(self, key: str, row: dict) -> None:
        path = self.folder / "runs" / f"{key}.json"
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(json.dumps(row, default=str))
        os.replace(tmp, path)
        self._memory[key] = row

    def _refusal(self, key: str) -> str | None:
        """The error of a run the physics refused earlier (:data:`_REFUSALS`), or None."""
        path = self.folder / "runs" / f"{key}.refused"
        return path.read_text() if path.exists() else None

    def _store_refusal(self, key: str, message: str) -> None:
        path = self.folder / "runs" / f"{key}.refused"
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(message)
        os.replace(tmp, path)

    def run(self, settings_list: list, stage: str) -> list[dict]:
        """The measures of every run in ``settings_list`` (each a dict path -> value), running those not
        in the cache as one stage. Returns one dict a run: quantity name -> value [SI] (see
        :data:`warpdem.calibration.measured.QUANTITIES`), plus ``wall_time`` [s].

        Raises:
            RunFailed: a run failed (the others are kept in the cache).
        """
        from ..sweep.execute import run_sweep
        from ..sweep.plan import Plan

        keys = [self.key(s) for s in settings_list]
        refused = {k: m for k in dict.fromkeys(keys) if (m := self._refusal(k)) is not None}
        todo = {}
        for k, s in zip(keys, settings_list):
            if k not in refused and self._load(k) is None and k not in todo:
                todo[k] = s
        lab = {k: s for k, s in todo.items() if any(is_lab_path(p) for p in s)}
        if lab:
            self._run_lab(lab, stage)
        todo = {k: s for k, s in todo.items() if k not in lab}
        if refused and not todo:
            raise RunFailed(f"{len(refused)} of {len(keys)} runs of stage '{stage}' failed (in an earlier stage: the "
                            "same settings and code): " + "; ".join(list(refused.values())[:3]))
        if todo:
            factors = sorted({p for s in todo.values() for p in s})
            conditions = [{f: s[f] if f in s else get_parameter(self.scene, f) for f in factors} for s in todo.values()]
            digest = hashlib.sha256("".join(sorted(todo)).encode()).hexdigest()[:10]
            folder = self.folder / "stages" / f"{stage}-{digest}"
            folder.mkdir(parents=True, exist_ok=True)
            beds = folder / "beds"
            if not beds.exists():
                os.symlink(os.path.relpath(self.folder / "beds", folder), beds)
            start = time.perf_counter()
            if self.progress:
                self.progress(f"{stage}: {len(todo)} DEM runs ({len(keys) - len(todo)} from the cache)")
            resume = (folder / "sweep.csv").exists()
            todo_keys = list(todo)

            def keep(row: dict) -> None:
                # each run is kept as its row comes: a stage stopped half way keeps the runs it made
                if row.get("status") == "done":
                    self._store(todo_keys[int(row["run"])], self._measures(row))

            result = run_sweep(self.scene, Plan(factors, conditions), folder, workers=self.workers,
                               device=self.device, client=self.client, scheduler=self.scheduler, resume=resume,
                               window=self.window, share_bed=tuple(f for f in factors if not f.startswith("bed.")),
                               previews=False, plots=False, batch=self.batch, on_row=keep)
            failed, died, broken = [], [], []
            for k, row in zip(todo, result.rows):
                if row.get("status") != "done":
                    message = f"{row.get('folder')}: {row.get('error')}"
                    if _is_bug(row.get("error", "")):
                        broken.append(message)
                    (died if str(row.get("error", "")).startswith("the worker running it died") else failed).append(
                        message)
                    if str(row.get("error", "")).startswith(_REFUSALS):
                        self._store_refusal(k, f"{folder}/{message}")
                    continue
                if self._load(k) is None:  # kept already as its row came (keep), unless resumed from a sweep.csv
                    self._store(k, self._measures(row))
            self.runs_made += len(todo) - len(failed)
            if self.progress:
                self.progress(f"{stage}: done in {time.perf_counter() - start:.1f} s")
            if died:
                raise WorkerDied(f"{len(died)} of {len(todo)} runs of stage '{stage}' lost their worker (under "
                                 f"{folder}): " + "; ".join(died[:2]))
            _stop_if_broken(broken, len(todo), stage, f"under {folder}")
            if failed or refused:
                raise RunFailed(f"{len(failed) + len(refused)} of {len(todo) + len(refused)} runs of stage '{stage}' "
                                f"failed (under {folder}): " + "; ".join((failed + list(refused.values()))[:3]))
        self.runs_used.update(keys)
        return [dict(self._load(k)) for k in keys]

    @staticmethod
    def _measures(row: dict) -> dict:
        """The cached measures of a sweep row: quantity name -> value [SI], and ``wall_time`` [s]."""
        out = {q: float(row.get(measure_key(q), math.nan)) for q in QUANTITIES}
        out["wall_time"] = float(row.get("wall_time", math.nan))
        return out

    def _run_lab(self, todo: dict, stage: str) -> None:
        """Run the lab tests of ``todo`` (key -> settings) and keep their measures (see :meth:`run`)."""
        from ..lab.conditions import run_lab_many

        start = time.perf_counter()
        if self.progress:
            self.progress(f"{stage}: {len(todo)} lab tests")
        # prepared samples do not depend on friction or cohesion: shared by every stage (by this code only)
        samples = None if self.client is not None or self.scheduler is not None else \
            self.folder / "lab_samples" / code_digest()
        rows = run_lab_many(self.scene, list(todo.values()), device=self.device, workers=self.workers,
                            client=self.client, scheduler=self.scheduler, samples=samples)
        failed, died, broken = [], [], []
        for k, row in zip(todo, rows):
            if row.get("status") != "done":
                (died if str(row.get("error", "")).startswith("the worker running it died") else failed).append(
                    f"{todo[k]}: {row.get('error')}")
                if _is_bug(row.get("error", "")):
                    broken.append(f"{todo[k]}: {row.get('error')}")
                if str(row.get("error", "")).startswith(_REFUSALS):
                    self._store_refusal(k, f"lab test {todo[k]}: {row.get('error')}")
                continue
            out = {q: float(row.get(measure_key(q), math.nan)) for q in QUANTITIES}
            out["wall_time"] = float(row["wall_time"])
            self._store(k, out)
            self.runs_made += 1
        if self.progress:
            self.progress(f"{stage}: done in {time.perf_counter() - start:.1f} s")
        if died:
            raise WorkerDied(f"{len(died)} of {len(todo)} lab tests of stage '{stage}' lost their worker: "
                             + "; ".join(died[:2]))
        _stop_if_broken(broken, len(todo), stage, "lab tests")
        if failed:
            raise RunFailed(f"{len(failed)} of {len(todo)} lab tests of stage '{stage}' failed: " + "; ".join(failed[:3]))

    def means_many(self, conditions: list, replicas: list, quantities: list, extras: list, stage: str) -> list:
        """:meth:`means` of several settings dicts, run as one stage (one pool, one sweep folder)."""
        settings = []
        for extra in extras:
            for c in conditions:
                for r in replicas:
                    settings.append({**with_travel(self.scene, c), **extra, **r})
        rows = self.run(settings, stage)
        values = np.array([[r[q] for q in quantities] for r in rows], float)
        return list(values.reshape(len(extras), len(conditions), len(replicas), len(quantities)))

    def means(self, conditions: list, replicas: list, quantities: list, extra: dict, stage: str) -> np.ndarray:
        """Replicate values (conditions, replicates, quantities) of every condition with ``extra``
        settings, one replicate a settings dict of ``replicas`` (:func:`replicate_settings`) [SI of each
        quantity]."""
        settings = []
        for c in conditions:
            for r in replicas:
                settings.append({**with_travel(self.scene, c), **extra, **r})
        rows = self.run(settings, stage)
        values = np.array([[r[q] for q in quantities] for r in rows], float)
        return values.reshape(len(conditions), len(replicas), len(quantities))

    def wall_time(self) -> float:
        """Sum of the wall times [s] of the distinct runs used."""
        return float(sum(self._load(k).get("wall_time", 0.0) for k in self.runs_used))
