"""Lab tests as conditions of measured data and of the calibration loop: the ``lab.*`` paths, one
place for their names and units, and one shear test run from a settings dict.

A measured-data row of a direct shear test names its normal stress as ``lab.normal_stress`` [Pa]
and its measured quantity as ``shear_strength`` [Pa] (the peak shear stress)::

    lab.normal_stress,shear_strength
    kPa,kPa
    48.7,51.5

The other ``lab.*`` paths (:data:`LAB_PARAMETERS`) set the box (:class:`~warpdem.lab.shear_box.ShearBox`)
of every run; ``lab.seed`` is how replicates of one condition differ (the sample's lattice jitter
and radii). Scene paths (``soil.friction``, ``contact.cohesion``, ...) in the same settings dict change
the scene first, as in a sweep.
"""

from __future__ import annotations

import dataclasses
import math
import time

from .shear_box import ShearBox

__all__ = ["LAB_PARAMETERS", "LAB_MEASURES", "is_lab_path", "lab_unit", "box_of", "run_lab", "run_lab_many",
           "LabConditionError"]

# lab path -> (SI unit, what it is); lab.<field> of ShearBox sets that field
LAB_PARAMETERS = {
    "lab.normal_stress": ("Pa", "normal stress held by the lid's servo during the shear"),
    "lab.seed": ("-", "seed of the sample's lattice jitter and radii (replicates differ by it)"),
    "lab.side": ("m", "inner side of the square box"),
    "lab.half_height": ("m", "height of each half of the box"),
    "lab.shear_speed": ("m/s", "speed of the lower half"),
    "lab.displacement": ("m", "shear displacement at the end of the test"),
    "lab.settle_time": ("s", "time of the fall and consolidation under the lid before the shear"),
    "lab.fill": ("-", "solid volume of the sample over the volume of both halves"),
    "lab.approach_speed": ("m/s", "speed of the lid while it touches nothing (its descent onto the sample)"),
    "lab.servo_max_speed": ("m/s", "cap on the lid's speed under the servo"),
    "lab.wall_friction": ("-", "friction between the soil and the box (0: frictionless, the default)"),
    "lab.prep_friction": ("-", "inter-particle friction while the sample is prepared (0: dense, the default)"),
}

_ZERO_ALLOWED = ("lab.seed", "lab.wall_friction", "lab.prep_friction")  # may be 0

# measure key of a lab run -> (SI unit, what it is)
LAB_MEASURES = {
    "shear_strength": ("Pa", "peak shear stress of the direct shear test at lab.normal_stress"),
    "residual_shear_stress": ("Pa", "shear stress at the end of the direct shear test (mean of its last tenth)"),
    "peak_displacement": ("m", "shear displacement at the peak shear stress"),
    "dilation": ("m", "rise of the lid from the start of the shear to the peak"),
}


class LabConditionError(ValueError):
    """A lab condition that cannot run (an unknown ``lab.*`` path, a value out of range)."""


def is_lab_path(path: str) -> bool:
    return str(path).startswith("lab.")


def lab_unit(path: str) -> str | None:
    """The SI unit of a ``lab.*`` path, None if it is not one."""
    entry = LAB_PARAMETERS.get(path)
    return entry[0] if entry else None


def box_of(settings: dict, box: ShearBox = ShearBox()) -> tuple[float, ShearBox]:
    """(normal stress [Pa], the box) of a settings dict's ``lab.*`` entries.

    Raises:
        LabConditionError: an unknown lab path, no or a non-positive normal stress, a box value <= 0.
    """
    problems, changes, sigma = [], {}, None
    for path, value in settings.items():
        if not is_lab_path(path):
            continue
        if path not in LAB_PARAMETERS:
            problems.append(f"{path}: not a lab parameter (one of {', '.join(LAB_PARAMETERS)})")
            continue
        v = float(value)
        if not math.isfinite(v) or (path not in _ZERO_ALLOWED and v <= 0) or v < 0:
            bound = "a number >= 0" if path in _ZERO_ALLOWED else "a positive number"
            problems.append(f"{path} = {value!r}: must be {bound} [{LAB_PARAMETERS[path][0]}]")
            continue
        if path == "lab.normal_stress":
            sigma = v
        else:
            field = path.split(".", 1)[1]
            changes[field] = int(v) if field == "seed" else v
    if sigma is None and not problems:
        problems.append("lab.normal_stress: a lab run needs its normal stress [Pa]")
    if problems:
        raise LabConditionError("; ".join(problems))
    return sigma, dataclasses.replace(box, **changes)


def run_lab(scene, settings: dict, device: str = "cpu") -> dict:
    """One direct shear test of ``scene`` with ``settings`` (scene paths and ``lab.*`` paths).

    Returns the measures of :data:`LAB_MEASURES` [SI], ``servo_error`` [-], ``particles``, ``steps`` and
    ``wall_time`` [s] (the whole call, build included).
    """
    from ..sweep.plan import scene_for
    from .shear_box import shear_test

    start = time.perf_counter()
    sigma, box = box_of(settings)
    changed = scene_for(scene, {k: v for k, v in settings.items() if not is_lab_path(k)})
    result = shear_test(changed, sigma, box, device=device)
    sel = result.shearing
    tau = result.shear_stress[sel]
    tail = max(1, len(tau) // 10)
    i_peak = int(tau.argmax())
    lid = result.lid_height[sel]
    return {"shear_strength": float(tau[i_peak]), "residual_shear_stress": float(tau[-tail:].mean()),
            "peak_displacement": float(result.displacement[sel][i_peak]),
            "dilation": float(lid[i_peak] - lid[0]), "servo_error": result.normal_stress_error(),
            "particles": int(result.particles), "steps": int(result.steps),
            "wall_time": time.perf_counter() - start}


def _run_task(task) -> dict:
    scene, settings, device = task
    try:
        return {"status": "done", **run_lab(scene, settings, device)}
    except Exception as exc:  # noqa: BLE001 - reported in the run's row; the others go on
        return {"status": "failed", "error": f"{type(exc).__name__}: {exc}"[:2000]}


def run_lab_many(scene, settings_list: list, *, device: str = "cpu", workers: int = 0, client=None,
                 scheduler: str | None = None) -> list[dict]:
    """:func:`run_lab` of every settings dict: in this process (``workers`` 0), a local process pool, or a
    Dask cluster. A run that fails is a row ``{"status": "failed", "error": ...}``; the others go on."""
    for s in settings_list:  # bad lab paths are refused before anything runs
        box_of(s)
    tasks = [(scene, s, device) for s in settings_list]
    if client is not None or scheduler is not None:
        from dask.distributed import Client

        own = client is None
        client = client or Client(scheduler)
        try:
            return client.gather(client.map(_run_task, tasks, pure=False))
        finally:
            if own:
                client.close()
    if workers and len(tasks) > 1:
        import concurrent.futures as cf
        import multiprocessing

        with cf.ProcessPoolExecutor(max_workers=min(int(workers), len(tasks)),
                                    mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = [pool.submit(_run_task, t) for t in tasks]
            out = []
            for f in futures:
                try:
                    out.append(f.result())
                except Exception as exc:  # noqa: BLE001 - the worker died
                    out.append({"status": "failed", "error": f"the worker running it died: {type(exc).__name__}: {exc}"})
            return out
    return [_run_task(t) for t in tasks]
