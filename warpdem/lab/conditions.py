"""Lab tests as conditions of measured data and of the calibration loop: the ``lab.*`` paths, one
place for their names and units, and one lab test run from a settings dict.

Two tests, told apart by the stress a row names:

* a **direct shear test** (:mod:`warpdem.lab.shear_box`) names its normal stress ``lab.normal_stress`` [Pa];
  its measures are :data:`SHEAR_MEASURES` (``shear_strength``, the peak shear stress, ...)::

    lab.normal_stress,shear_strength
    kPa,kPa
    48.7,51.5

* a **triaxial test** (:mod:`warpdem.lab.triaxial`) names its confining pressure ``lab.confining_pressure`` [Pa];
  its measures are the triaxial test's (``peak_deviator_stress``, ``peak_axial_stress``, ``youngs_modulus``, ...:
  :data:`warpdem.lab.triaxial.TRIAXIAL_MEASURES`)::

    lab.confining_pressure,peak_deviator_stress
    kPa,kPa
    18,52.0

The other ``lab.*`` paths (:data:`LAB_PARAMETERS`) set the box (:class:`~warpdem.lab.shear_box.ShearBox`) or the
prism (:class:`~warpdem.lab.triaxial.TriaxialPrism`) of every run; each belongs to one test or to both
(:data:`SHEAR_ONLY`, :data:`TRIAXIAL_ONLY`); ``lab.seed`` is how replicates of one condition differ (the
sample's lattice jitter and radii). Scene paths (``soil.friction``, ``contact.cohesion``, ...) in the same settings
dict change the scene first, as in a sweep.
"""

from __future__ import annotations

import dataclasses
import math
import time

from .shear_box import ShearBox, schedule_problem, shape_problem
from .triaxial import TRIAXIAL_MEASURES, TriaxialPrism

__all__ = ["LAB_PARAMETERS", "LAB_MEASURES", "SHEAR_MEASURES", "TRIAXIAL_LAB_MEASURES", "SHEAR_ONLY",
           "TRIAXIAL_ONLY", "is_lab_path", "lab_unit", "lab_test_of", "measures_of_test", "check_lab", "box_of",
           "prism_of", "run_lab", "run_lab_many", "LabConditionError"]

SHEAR = "shear"
TRIAXIAL = "triaxial"

# lab path -> (SI unit, what it is); lab.<field> of ShearBox / TriaxialPrism sets that field
LAB_PARAMETERS = {
    "lab.normal_stress": ("Pa", "normal stress held by the lid's servo during the shear (a direct shear test)"),
    "lab.confining_pressure": ("Pa", "confining pressure sigma_3 held by the lateral walls' servos (a triaxial test)"),
    "lab.seed": ("-", "seed of the sample's lattice jitter and radii (replicates differ by it)"),
    "lab.side": ("m", "inner side of the square box"),
    "lab.half_height": ("m", "height of each half of the box"),
    "lab.shear_speed": ("m/s", "speed of the lower half"),
    "lab.displacement": ("m", "shear displacement of the test (longer while its stress is still rising)"),
    "lab.max_displacement": ("m", "longest shear of a test whose stress is still rising (default 2 x "
                                  "lab.displacement)"),
    "lab.width": ("m", "side of the triaxial prism's square cross-section"),
    "lab.height": ("m", "height of the triaxial prism"),
    "lab.axial_speed": ("m/s", "speed of the triaxial test's top platen in the axial loading"),
    "lab.axial_strain": ("-", "nominal axial strain at the end of a triaxial test"),
    "lab.plane_strain": ("-", "1: the triaxial test in plane strain (the y walls held); 0: axisymmetric, the default"),
    "lab.fall_time": ("s", "time the triaxial prism's lateral walls are held while the sample falls"),
    "lab.settle_time": ("s", "time of the fall and consolidation before the shear or the axial loading"),
    "lab.fill": ("-", "solid volume of the sample over the volume of the box or prism"),
    "lab.approach_speed": ("m/s", "speed of the lid or top platen while it touches nothing (its descent onto the "
                                  "sample)"),
    "lab.servo_max_speed": ("m/s", "cap on a servo-driven face's speed"),
    "lab.wall_friction": ("-", "friction between the soil and the box or prism (0: frictionless, the default)"),
    "lab.platen_friction": ("-", "friction between the soil and the lid and floor (default: lab.wall_friction's)"),
    "lab.prep_friction": ("-", "inter-particle friction while the sample is prepared (0: dense, the default)"),
    "lab.prep_cohesion": ("-", "1: the sample is prepared with its cohesion (the default); 0: without, shared"),
    "lab.hold_time": ("s", "time the tested contact law acts on the prepared sample before the lower half moves"),
    "lab.servo_error_limit": ("-", "largest servo error of a test that counts (a test beyond it is refused)"),
}
SHEAR_ONLY = ("lab.normal_stress", "lab.side", "lab.half_height", "lab.shear_speed", "lab.displacement",
              "lab.max_displacement", "lab.platen_friction", "lab.hold_time")
"""The paths of the direct shear test alone (the others but :data:`TRIAXIAL_ONLY` set both tests)."""
TRIAXIAL_ONLY = ("lab.confining_pressure", "lab.width", "lab.height", "lab.axial_speed", "lab.axial_strain",
                 "lab.plane_strain", "lab.fall_time")
"""The paths of the triaxial test alone."""

_ZERO_ALLOWED = ("lab.seed", "lab.wall_friction", "lab.platen_friction", "lab.prep_friction", "lab.hold_time",
                 "lab.prep_cohesion", "lab.plane_strain", "lab.fall_time")  # may be 0
_SWITCHES = ("lab.prep_cohesion", "lab.plane_strain")  # 0 or 1

# measure key of a lab run -> (SI unit, what it is)
SHEAR_MEASURES = {
    "shear_strength": ("Pa", "peak shear stress of the direct shear test at lab.normal_stress"),
    "residual_shear_stress": ("Pa", "shear stress at the end of the direct shear test (mean of its last tenth)"),
    "peak_displacement": ("m", "shear displacement at the peak shear stress"),
    "dilation": ("m", "rise of the lid from the start of the shear to the peak"),
}
TRIAXIAL_LAB_MEASURES = {name: (unit, f"triaxial test at lab.confining_pressure: {what}")
                         for name, (unit, what) in TRIAXIAL_MEASURES.items() if name != "confining_error"}
"""The triaxial test's measures a data file may give (its servo check, ``confining_error``, is the row's
``servo_error``)."""
LAB_MEASURES = {**SHEAR_MEASURES, **TRIAXIAL_LAB_MEASURES}
_TEST_MEASURES = {SHEAR: SHEAR_MEASURES, TRIAXIAL: TRIAXIAL_LAB_MEASURES}


class LabConditionError(ValueError):
    """A lab condition that cannot run (an unknown ``lab.*`` path, a value out of range)."""


def is_lab_path(path: str) -> bool:
    return str(path).startswith("lab.")


def lab_unit(path: str) -> str | None:
    """The SI unit of a ``lab.*`` path, None if it is not one."""
    entry = LAB_PARAMETERS.get(path)
    return entry[0] if entry else None


def lab_test_of(settings: dict) -> str:
    """``"shear"`` or ``"triaxial"``: the test a settings dict's ``lab.*`` entries describe (by the stress it names).

    Raises:
        LabConditionError: neither stress or both, or a path of the other test.
    """
    shear = "lab.normal_stress" in settings
    triaxial = "lab.confining_pressure" in settings
    if shear and triaxial:
        raise LabConditionError("lab.normal_stress and lab.confining_pressure: a lab run is a direct shear test (the "
                                "normal stress) or a triaxial test (the confining pressure), not both")
    if not (shear or triaxial):
        raise LabConditionError("a lab run needs its normal stress (lab.normal_stress [Pa]: a direct shear test) or "
                                "its confining pressure (lab.confining_pressure [Pa]: a triaxial test)")
    kind = SHEAR if shear else TRIAXIAL
    other = TRIAXIAL_ONLY if shear else SHEAR_ONLY
    wrong = [p for p in settings if p in other and p not in ("lab.normal_stress", "lab.confining_pressure")]
    if wrong:
        raise LabConditionError(f"{', '.join(wrong)}: settings of the {'triaxial' if shear else 'direct shear'} "
                                f"test, but this is a {'direct shear' if shear else 'triaxial'} test")
    return kind


def measures_of_test(kind: str) -> dict:
    """The measures (name -> (SI unit, what it is)) of the lab test ``kind`` ("shear", "triaxial")."""
    return _TEST_MEASURES[kind]


def _lab_values(settings: dict) -> tuple[list, dict, float | None]:
    """(problems, field changes of the test's dataclass, its stress [Pa]) of the ``lab.*`` entries."""
    problems, changes, stress = [], {}, None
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
        if path in ("lab.normal_stress", "lab.confining_pressure"):
            stress = v
            continue
        if path in _SWITCHES and v not in (0.0, 1.0):
            problems.append(f"{path} = {value!r}: must be 0 or 1")
            continue
        field = path.split(".", 1)[1]
        changes[field] = int(v) if field == "seed" else bool(v) if path in _SWITCHES else v
    return problems, changes, stress


def box_of(settings: dict, box: ShearBox = ShearBox()) -> tuple[float, ShearBox]:
    """(normal stress [Pa], the box) of a direct shear test's settings dict (its ``lab.*`` entries).

    Raises:
        LabConditionError: an unknown lab path, no or a non-positive normal stress, a box value <= 0, a path of the
            triaxial test, a box too flat (shape_problem) or a shear schedule that cannot run.
    """
    return _test_of(settings, SHEAR, box)


def prism_of(settings: dict, prism: TriaxialPrism = TriaxialPrism()) -> tuple[float, TriaxialPrism]:
    """(confining pressure [Pa], the prism) of a triaxial test's settings dict (its ``lab.*`` entries). The prism's
    size against the scene's spheres is checked where the test runs (:func:`warpdem.lab.triaxial.check`).

    Raises:
        LabConditionError: an unknown lab path, no or a non-positive confining pressure, a prism value <= 0, a path
            of the direct shear test.
    """
    return _test_of(settings, TRIAXIAL, prism)


def _test_of(settings: dict, kind: str, base):
    """(stress [Pa], ``base`` with the settings' fields) of a lab test of ``kind``; every problem named at once."""
    problems, changes, stress = _lab_values(settings)
    if not problems:
        try:
            if lab_test_of(settings) != kind:
                problems.append("lab.normal_stress: a direct shear test needs its normal stress [Pa]" if kind == SHEAR
                                else "lab.confining_pressure: a triaxial test needs its confining pressure [Pa]")
        except LabConditionError as exc:
            problems.append(str(exc))
    if not problems:
        shaped = dataclasses.replace(base, **changes)
        problem = (shape_problem(shaped) or schedule_problem(shaped)) if kind == SHEAR else None
        if problem:
            problems.append(problem)
    if problems:
        raise LabConditionError("; ".join(problems))
    return stress, shaped


def check_lab(settings: dict):
    """(kind, stress [Pa], the box or prism) of a lab settings dict; raises :class:`LabConditionError` naming what
    is wrong (see :func:`box_of`, :func:`prism_of`)."""
    try:
        kind = lab_test_of(settings)
    except LabConditionError:
        kind = SHEAR  # box_of names every problem
    stress, shape = (box_of if kind == SHEAR else prism_of)(settings)
    return kind, stress, shape


def run_lab(scene, settings: dict, device: str = "cpu") -> dict:
    """One lab test of ``scene`` with ``settings`` (scene paths and ``lab.*`` paths): a direct shear test
    (``lab.normal_stress``) or a triaxial test (``lab.confining_pressure``).

    Returns the test's measures (:data:`SHEAR_MEASURES` or :data:`TRIAXIAL_LAB_MEASURES`) [SI], ``servo_error`` [-],
    ``particles``, ``steps`` and ``wall_time`` [s] (the whole call, build included).
    """
    return run_lab_batch(scene, [settings], device)[0]


def _measures(result, wall_time: float, servo_error_limit: float) -> dict:
    """The lab measures of a ShearResult (see :func:`run_lab`); status "failed" with the reason where the servo did
    not hold the normal stress within ``servo_error_limit`` [-] up to the peak (the measures are kept for the record;
    ``servo_error_whole_test``: the same over the whole shear, after the peak too)."""
    from .sample import servo_problem

    sel = result.shearing
    tau = result.shear_stress[sel]
    tail = max(1, len(tau) // 10)
    i_peak = int(tau.argmax())
    lid = result.lid_height[sel]
    error = result.peak_normal_stress_error()  # to the peak: the strength's own condition
    problem = servo_problem(error, servo_error_limit)
    return {"status": "done" if problem is None else "failed", **({} if problem is None else {"error": problem}),
            "shear_strength": float(tau[i_peak]), "residual_shear_stress": float(tau[-tail:].mean()),
            "peak_displacement": float(result.displacement[sel][i_peak]),
            "dilation": float(lid[i_peak] - lid[0]), "servo_error": error,
            "servo_error_whole_test": result.normal_stress_error(), "peak_at_end": result.peak_at_end,
            "still_rising": result.still_rising, "sheared": result.sheared,
            "particles": int(result.particles), "steps": int(result.steps), "wall_time": wall_time}


def _triaxial_row(result, wall_time: float, servo_error_limit: float) -> dict:
    """The lab measures of a TriaxialResult (:data:`TRIAXIAL_LAB_MEASURES`); status "failed" with the reason where
    the lateral walls did not hold sigma_3 within ``servo_error_limit`` [-] (``confining_error``, the row's
    ``servo_error``; the measures are kept for the record)."""
    from .sample import servo_problem
    from .triaxial import triaxial_measures

    m = triaxial_measures(result)
    error = float(m.pop("confining_error"))
    problem = servo_problem(error, servo_error_limit, "confining pressure")
    return {"status": "done" if problem is None else "failed", **({} if problem is None else {"error": problem}),
            **{k: float(v) for k, v in m.items()}, "servo_error": error, "peak_at_end": bool(result.peak_at_end),
            "particles": int(result.particles), "steps": int(result.steps), "wall_time": wall_time}


def batch_key(settings: dict) -> str:
    """Settings that may share one simulation as batched worlds (warpdem.lab.shear_box.shear_tests,
    warpdem.lab.triaxial.triaxial_tests) have the same key: the same test, scene settings and box or prism,
    whatever their stress and lattice seed."""
    kind, _, shape = check_lab(settings)
    scene_part = sorted((k, repr(v)) for k, v in settings.items() if not is_lab_path(k))
    return repr((kind, scene_part, dataclasses.replace(shape, seed=0)))


_SAMPLE_CACHES: dict = {}


def sample_cache(folder):
    """The process's :class:`~warpdem.lab.shear_box.SampleCache` of ``folder`` (one object a folder, so that its
    memory lasts between calls; None: no cache)."""
    from .sample import SampleCache

    if folder is None:
        return None
    key = str(folder)
    if key not in _SAMPLE_CACHES:
        _SAMPLE_CACHES[key] = SampleCache(folder)
    return _SAMPLE_CACHES[key]


def run_lab_batch(scene, settings_list: list, device: str = "cpu", samples=None) -> list[dict]:
    """:func:`run_lab` of settings that share a :func:`batch_key`, as batched worlds of one simulation (bitwise
    each test alone); each row's ``wall_time`` is its share of the batch's. ``samples``: a folder of prepared
    samples shared by tests that differ only in friction or rolling friction (and cohesion, with
    ``lab.prep_cohesion`` 0: :func:`warpdem.lab.shear_box.shear_tests`, :func:`warpdem.lab.triaxial.triaxial_tests`)."""
    from ..sweep.plan import scene_for

    start = time.perf_counter()
    tests = [check_lab(s) for s in settings_list]
    if len({batch_key(s) for s in settings_list}) != 1:
        raise LabConditionError("run_lab_batch: the settings differ in more than the stress and seed")
    first = settings_list[0]
    changed = scene_for(scene, {k: v for k, v in first.items() if not is_lab_path(k)})
    kind, _, shape = tests[0]
    stresses, seeds = [t[1] for t in tests], [t[2].seed for t in tests]
    if kind == TRIAXIAL:
        from .triaxial import TriaxialError, triaxial_tests

        try:  # the schedule comes from the prism's own seed (its fall time from that lattice): one seed for every
            # test, so that a test's numbers do not depend on which test came first in its batch
            results = triaxial_tests(changed, stresses, dataclasses.replace(shape, seed=TriaxialPrism().seed),
                                     seeds=seeds, device=device, samples_cache=sample_cache(samples))
        except TriaxialError as exc:
            raise LabConditionError(str(exc)) from None
        row = _triaxial_row
    else:
        from .shear_box import shear_tests

        results = shear_tests(changed, stresses, shape, seeds=seeds, device=device, samples_cache=sample_cache(samples))
        row = _measures
    share = (time.perf_counter() - start) / len(results)
    return [row(r, share, shape.servo_error_limit) for r in results]


def _run_task(task, isolations_left: int | None = None) -> list:
    """The rows of one batch. A batch that fails runs again: on a GPU, where the failure names its world (an
    overlap or a NaN in one test, ``SimulationError.world``), that test alone and the others as one batch (each
    world's numbers are those of its test alone, so the others' stand), up to (n - 1) // 2 times
    (warpdem.engine.guards.world_to_rerun_without); otherwise each test alone, so each row says why it failed."""
    from ..engine.guards import world_to_rerun_without

    scene, group, device, samples = task
    if isolations_left is None:
        isolations_left = (len(group) - 1) // 2
    try:
        return run_lab_batch(scene, group, device, samples)
    except Exception as exc:  # noqa: BLE001 - a failed batch
        world = world_to_rerun_without(exc, len(group), device, isolations_left)
        if world is not None:
            rest = _run_task((scene, group[:world] + group[world + 1:], device, samples), isolations_left - 1)
            return rest[:world] + _run_task((scene, [group[world]], device, samples)) + rest[world:]
        if len(group) > 1:
            return [row for s in group for row in _run_task((scene, [s], device, samples))]
        return [{"status": "failed", "error": f"{type(exc).__name__}: {exc}"[:2000]}]


def _groups(settings_list: list, size: int) -> list[list[int]]:
    """Indices of ``settings_list`` in batches of at most ``size`` that share a batch key, in order."""
    by_key: dict = {}
    for i, s in enumerate(settings_list):
        by_key.setdefault(batch_key(s), []).append(i)
    return [idx[k:k + size] for idx in by_key.values() for k in range(0, len(idx), max(1, size))]


def run_lab_many(scene, settings_list: list, *, device: str = "cpu", workers: int = 0, client=None,
                 scheduler: str | None = None, batch="auto", samples=None, on_rows=None) -> list[dict]:
    """:func:`run_lab` of every settings dict: in this process (``workers`` 0), a local process pool, or a
    Dask cluster; tests that differ only in their stress and seed run as batched worlds of one simulation
    (``batch``: at most this many a simulation; "auto": 16 on a GPU, on the CPU as many as spread the tests
    over the workers; 1: each alone). The numbers are those of each test alone. A run that fails is a row
    ``{"status": "failed", "error": ...}``; the others go on. ``samples``: a folder where prepared samples are
    kept and shared (by tests that differ only in friction or rolling friction; None: none kept).
    ``on_rows(indices, rows)``: called as each batch finishes (indices into ``settings_list``), so that a caller
    can keep finished tests before the rest are done (on a Dask cluster: when all are)."""
    for s in settings_list:  # bad lab paths are refused before anything runs
        check_lab(s)
    n = len(settings_list)
    if batch == "auto":
        from ..engine.guards import runs_on_gpu

        size = 16 if runs_on_gpu(device) else max(1, math.ceil(n / max(1, int(workers) if client is None and scheduler is None else 1)))
    else:
        size = max(1, int(batch))
    groups = _groups(settings_list, size)
    tasks = [(scene, [settings_list[i] for i in g], device, None if samples is None else str(samples)) for g in groups]
    if client is not None or scheduler is not None:
        from dask.distributed import Client

        own = client is None
        client = client or Client(scheduler)
        try:
            rows = client.gather(client.map(_run_task, tasks, pure=False))
        finally:
            if own:
                client.close()
    elif workers and len(tasks) > 1:
        import concurrent.futures as cf
        import multiprocessing

        with cf.ProcessPoolExecutor(max_workers=min(int(workers), len(tasks)),
                                    mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {pool.submit(_run_task, t): k for k, t in enumerate(tasks)}
            rows = [None] * len(tasks)
            for f in cf.as_completed(futures):
                k = futures[f]
                try:
                    rows[k] = f.result()
                except Exception as exc:  # noqa: BLE001 - the worker died
                    rows[k] = [{"status": "failed", "error": f"the worker running it died: {type(exc).__name__}: "
                                f"{exc}"}] * len(groups[k])
                if on_rows is not None:
                    on_rows(groups[k], rows[k])
            on_rows = None  # each batch told as it finished
    else:
        rows = []
        for g, t in zip(groups, tasks):
            rows.append(_run_task(t))
            if on_rows is not None:
                on_rows(g, rows[-1])
        on_rows = None
    out = [None] * n
    for g, group_rows in zip(groups, rows):
        for i, row in zip(g, group_rows):
            out[i] = row
        if on_rows is not None:  # a Dask cluster's batches, all at once
            on_rows(g, group_rows)
    return out
