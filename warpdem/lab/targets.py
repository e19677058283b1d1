"""Calibration of DEM micro-parameters to macro soil properties (``warpdem lab calibrate``, docs/lab.md).

A soil's cohesion c [Pa] and friction angle phi [deg] can be measured; the contact law's inter-particle
friction, rolling friction and cohesion energy density cannot. This module searches the free
micro-parameters until the Mohr-Coulomb fit of a series of virtual direct shear tests
(:mod:`warpdem.lab.shear_box`, :mod:`warpdem.lab.mohr_coulomb`), or with ``test="triaxial"`` of triaxial tests
(:mod:`warpdem.lab.triaxial`: the envelope of the peak Mohr circles), gives the target c and phi::

    from warpdem.lab.targets import calibrate_targets
    result = calibrate_targets(scene, {"c": 12056.0, "phi": 39.0},
                               ["soil.friction", "soil.cohesion_energy_density"], folder="out/cal")

The search (deterministic: the same tests, seeds and devices give the same path):

1. An *evaluation* at parameters p runs the shear test at every normal stress of the series with every
   lattice seed (the same stresses and seeds at every evaluation, so that two evaluations differ by p
   only: common random numbers) and fits tau = c + sigma tan(phi) to all peaks; its standard errors
   are those of the fit.
2. Each free parameter is searched in its own coordinate u (:data:`FREE_PARAMETERS`): the friction
   coefficients as they are, the cohesion energy density in log k (it spans decades, and the pull-off
   force of SJKR beside Hertz grows as k^3: docs/effects/sjkr.md).
3. The errors e_i = (y_i - y*_i) / s_i of the targets (s_i = |y*_i|, or 1 kPa / 1 deg for a target 0;
   c in asinh(c / s) coordinates, :func:`_model_errors`) at the start and at one step h_j along each free
   coordinate (these n + 1 evaluations do not depend on each other and run together, as one set of tests:
   on a GPU in parallel processes, on the CPU over the workers); each next point solves the local linear
   model e ~ a + B (u - u_c), fitted by weighted least squares to the 2 (n + 1) evaluations nearest the
   current centre u_c, each coordinate's step capped at its largest step and kept within its bounds. The
   search stops when every target is within ``tolerance`` (relative), when a step would repeat an
   evaluation, or after ``max_evaluations``.
4. The result is the evaluation whose errors, smoothed by the local linear model over its nearest
   evaluations, are the smallest (an evaluation's own errors carry its tests' sampling noise, and the
   smallest of a few noisy errors is often a lucky draw: :func:`search_targets`), unless the local model's
   misfit there exceeds the tests' noise (the response is not linear there: the own errors choose); a search
   that ends with a free parameter at its bound says so (the targets may be out of reach); its parameters are run
   again with the ``verify_seeds`` (beds never used in the search), so that the report also says how far
   the fitted c and phi move on other samples.

Starting point: the scene's values; a cohesion energy density of 0 (no cohesion part in the scene) starts
from the k whose SJKR pull-off force beside the Hertz spring, spread over the contacts of a random packing
(Rumpf: sigma_t = phi_s Z F / (pi d^2), phi_s 0.6, Z 6), would give the tensile strength c / tan(phi) of
the targets (:func:`first_cohesion_guess`): a guess, which the search corrects.

With an output folder every test is kept as it finishes (``DIR/tests``, :class:`warpdem.lab.kept.LabRowCache`):
the same command run again, after a time limit or a lost machine, takes the finished tests from there and goes
on where it stopped, along the same path (the search is deterministic).

SJKR beside the linear spring holds no tension (warpdem.engine.guards.check_cohesion_spring): freeing the
cohesion energy density of a linear-law scene is refused before any test runs.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import time
from pathlib import Path

import numpy as np

__all__ = ["TARGETS", "FREE_PARAMETERS", "TargetError", "Evaluation", "TargetResult", "calibrate_targets",
           "search_targets", "first_cohesion_guess", "parse_targets", "sample_spread"]

log = logging.getLogger("warpdem")

# target name -> (SI unit, what it is, scale of its error when the target is 0)
TARGETS = {
    "c": ("Pa", "cohesion: the intercept of the Mohr-Coulomb line through the direct shear peaks (or of the "
                "envelope of the triaxial peaks' circles)", 1000.0),
    "phi": ("deg", "friction angle: the angle of that line's slope", 1.0),
}


@dataclasses.dataclass(frozen=True)
class LabTest:
    """What a target search runs and fits: the stress path of its tests, the measure the Mohr-Coulomb fit reads, the
    fit, and what a row keeps."""

    name: str           # "shear" (the direct shear box) or "triaxial" (the prism)
    stress: str         # the lab path of the tests' stress [Pa]
    strength: str       # the measure fitted against it [Pa]
    what: str           # how the report names the tests
    kept: tuple         # the row's measures kept in each evaluation's tests

    def fit(self, stress, strength):
        """The Mohr-Coulomb fit of the tests' strengths against their stresses (warpdem.lab.mohr_coulomb)."""
        from .mohr_coulomb import fit_mohr_coulomb, fit_mohr_coulomb_triaxial

        return (fit_mohr_coulomb if self.name == "shear" else fit_mohr_coulomb_triaxial)(stress, strength)


TESTS = {
    "shear": LabTest("shear", "lab.normal_stress", "shear_strength", "Shear tests",
                     ("shear_strength", "servo_error", "peak_at_end", "still_rising", "sheared", "wall_time")),
    "triaxial": LabTest("triaxial", "lab.confining_pressure", "peak_axial_stress", "Triaxial tests",
                        ("peak_axial_stress", "peak_deviator_stress", "youngs_modulus", "servo_error", "peak_at_end",
                         "wall_time")),
}
"""The lab tests a target search can run: the direct shear box (c and phi of the line through the peak shear
stresses) and the triaxial prism (c and phi of the envelope of the peak Mohr circles, sigma_1 against sigma_3)."""


@dataclasses.dataclass(frozen=True)
class FreeParameter:
    """How a free micro-parameter is searched (its value x in SI units, its search coordinate u)."""

    path: str
    unit: str
    low: float             # bounds of x [unit]
    high: float
    log: bool              # u = ln x (else u = x)
    step: float            # the finite-difference step in u
    max_step: float        # the largest step in u of one Gauss-Newton move

    def to_u(self, x: float) -> float:
        return math.log(x) if self.log else float(x)

    def to_x(self, u: float) -> float:
        return float(math.exp(u) if self.log else u)

    def clip(self, u: float) -> float:
        return min(max(u, self.to_u(self.low)), self.to_u(self.high))


FREE_PARAMETERS = {p.path: p for p in (
    # first steps large enough to stand out of a CI-size series' noise (phi se 1-2 deg, c se 1.5-2.5 kPa):
    # friction 0.15 moved phi by -0.3 deg there, against the +2-3 deg of a noise-free response
    FreeParameter("soil.friction", "-", 0.05, 1.5, False, 0.3, 0.3),
    FreeParameter("soil.rolling_friction", "-", 0.0, 0.6, False, 0.1, 0.15),
    FreeParameter("soil.cohesion_energy_density", "J/m^3", 1.0e3, 1.0e9, True, math.log(2.0), math.log(3.0)),
)}


class TargetError(ValueError):
    """A target calibration that cannot run (an unknown target or free parameter, a law that cannot give c)."""


@dataclasses.dataclass
class Evaluation:
    """One evaluation: the parameters, the Mohr-Coulomb fit of its tests and the targets' errors."""

    parameters: dict          # path -> value [SI]
    values: dict              # target -> fitted value ("c" [Pa], "phi" [deg])
    standard_errors: dict     # target -> standard error of the fit
    errors: dict              # target -> (value - target) / scale [-]
    tests: list               # the lab rows (lab.normal_stress, lab.seed, shear_strength, ...)
    wall_s: float             # [s]; evaluations run together share their set's wall time equally
    purpose: str = ""         # "start", "step along <path>", "Gauss-Newton", "verification"

    @property
    def worst(self) -> float:
        return max(abs(v) for v in self.errors.values())

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass
class TargetResult:
    targets: dict
    free: list
    evaluations: list         # Evaluation, in the order run
    best: int                 # index of the result (search_targets: the smallest smoothed errors)
    verification: Evaluation | None
    converged: bool
    tolerance: float
    runs: int                 # DEM tests used (run here or taken from the folder's kept tests)
    wall_s: float
    notes: list
    runs_made: int | None = None  # DEM tests run by this call (None: as runs, nothing kept)

    @property
    def start(self) -> Evaluation:
        return self.evaluations[0]

    @property
    def final(self) -> Evaluation:
        return self.evaluations[self.best]


def parse_targets(text: str) -> dict:
    """``"c=12056,phi=39"`` -> {"c": 12056.0, "phi": 39.0} (c [Pa], phi [deg]); raises TargetError."""
    out = {}
    for item in (t.strip() for t in str(text).split(",") if t.strip()):
        name, _, value = item.partition("=")
        name = name.strip()
        if name not in TARGETS:
            raise TargetError(f"--target {item!r}: unknown target '{name}' (targets: "
                              + ", ".join(f"{k} [{v[0]}]" for k, v in TARGETS.items()) + ")")
        try:
            out[name] = float(value)
        except ValueError:
            raise TargetError(f"--target {item!r}: give NAME=VALUE, e.g. c=12056,phi=39 (c in Pa, phi in degrees)") from None
        if not math.isfinite(out[name]) or (name == "phi" and not 0.0 < out[name] < 90.0) or (name == "c" and out[name] < 0):
            raise TargetError(f"--target {item!r}: c must be >= 0 Pa and phi within (0, 90) degrees")
    if not out:
        raise TargetError("no target given: e.g. --target c=12056,phi=39 (c in Pa, phi in degrees)")
    return out


def first_cohesion_guess(scene, targets: dict) -> float:
    """A first cohesion energy density k [J/m^3] for a target c (module docstring): the k whose SJKR pull-off
    force beside the Hertz spring, carried by the contacts of a random packing (Rumpf), gives the tensile
    strength sigma_t = c / tan(phi) (warpdem.contact.parts.cohesion_sjkr.energy_density_for_tensile_strength,
    spheres of the bed's mean radius)."""
    from ..contact.parts.cohesion_sjkr import energy_density_for_tensile_strength
    from ..scene.file_bed import bed_radius_range

    soil = scene.soil
    r0, r1 = bed_radius_range(scene.bed)
    e_star = soil.youngs_modulus / (2.0 * (1.0 - soil.poisson_ratio ** 2))
    c = max(float(targets.get("c", 0.0)), 1.0)
    sigma_t = c / math.tan(math.radians(float(targets.get("phi", 35.0))))
    return float(energy_density_for_tensile_strength(sigma_t, e_star, 0.5 * (r0 + r1)))


def _errors(values: dict, targets: dict) -> dict:
    return {k: (values[k] - t) / (abs(t) if t != 0 else TARGETS[k][2]) for k, t in targets.items()}


def _model_errors(ev, targets: dict) -> tuple[np.ndarray, np.ndarray]:
    """The targets' errors in the coordinates of the search's linear model, and their standard errors.

    phi: (phi - phi*) / phi*. c: asinh(c / s) - asinh(c* / s) with s = c* / 10 (1 kPa for c* = 0): like
    ln(c / c*) near and above the target (c grows as k^3 beside Hertz, so ln c is about linear in ln k)
    and linear through 0, where a cohesionless series scatters to either sign."""
    e, se = [], []
    for k, t in targets.items():
        y, s_y = ev.values[k], ev.standard_errors.get(k, 0.0)
        s_y = s_y if np.isfinite(s_y) else 0.0
        if k == "c":
            s0 = 0.1 * t if t > 0 else TARGETS["c"][2]
            e.append(math.asinh(y / s0) - math.asinh(t / s0))
            se.append(s_y / math.hypot(s0, y))
        else:
            scale = abs(t) if t != 0 else TARGETS[k][2]
            e.append((y - t) / scale)
            se.append(s_y / scale)
    return np.array(e), np.array(se)


def search_targets(evaluate, targets: dict, free: list, start: dict, *, tolerance: float = 0.05,
                   max_evaluations: int = 8, evaluate_many=None, smoothed: bool = True) -> tuple[list, int, bool, list]:
    """The search of the module docstring over ``evaluate(parameters, purpose) -> Evaluation``.

    After the start and one step along each free coordinate, each next point solves the local linear model
    e ~ a + B u of the targets' errors (in the coordinates of :func:`_model_errors`) fitted by weighted least
    squares to the evaluations nearest the
    current centre (2 (n + 1) of them for n free parameters, weights 1 / se^2 of the errors with a floor of
    the tolerance): a model over several noisy evaluations, not a secant through two, because a DEM
    series' c and phi carry a sampling error that two neighbouring evaluations do not average out. The
    step from the centre is capped (each coordinate's ``max_step``, the direction kept) and kept within
    the bounds; the new point is the next centre.

    Args:
        evaluate: Runs one evaluation at ``parameters`` (path -> value [SI]).
        targets: target -> value (c [Pa], phi [deg]).
        free: FreeParameter of each free path.
        start: path -> starting value [SI] of each free parameter.
        tolerance: Largest relative error of every target at which the search stops [-].
        max_evaluations: Most evaluations (the start and the finite-difference steps included).
        evaluate_many: Runs several evaluations at once, ``evaluate_many([(parameters, purpose), ...]) ->
            [Evaluation, ...]``: the start and the steps, which do not depend on each other (None: one by one,
            each step only if the start missed the targets).
        smoothed: The result is the evaluation whose errors, smoothed by the local linear model over its 2 (n + 1)
            nearest evaluations, are the smallest (False: the evaluation of the smallest errors of its own). An
            evaluation's c and phi carry the sampling error of its tests (at the 80 mm box with 2 seeds, c to
            20-25 %), so the smallest of a few noisy errors is often a lucky draw; measured on a noisy analytic
            stand-in of that box (tools/lab_search_noise.py, tools/BENCHMARKS.md 2026-12-24) the smoothed choice
            ends within 10 % of both targets more often.

    Returns:
        (evaluations, index of the result (see ``smoothed``; where an evaluation of the first set meets the
        tolerance, the search stops and the result is the best of those), converged (the result's own errors within
        the tolerance), notes).
    """
    names = list(targets)
    notes: list[str] = []
    n = len(free)
    steps = np.array([p.step for p in free])
    caps = np.array([p.max_step for p in free])
    u0 = np.array([p.clip(p.to_u(start[p.path])) for p in free])
    evals: list = []
    points: list = []  # (u, e, se of e)

    def params_of(u):
        # rounded to 12 digits: a model step's value comes out of a least-squares solve, whose last bits may differ
        # between machines; rounded, a resumed search asks for the tests it kept (warpdem.lab.kept), not new ones
        return {p.path: float(f"{p.to_x(v):.12g}") for p, v in zip(free, u)}

    def keep(u, ev):
        evals.append(ev)
        e, se = _model_errors(ev, targets)
        points.append((np.asarray(u, dtype=float), e, np.maximum(se, tolerance)))
        return bool(np.all(np.abs([ev.errors[k] for k in names]) <= tolerance))

    def run(u, purpose):
        return keep(u, evaluate(params_of(u), purpose))

    first = [(u0, "start")]
    for j, p in enumerate(free):
        u = u0.copy()
        u[j] = u0[j] + p.step
        if u[j] > p.clip(u[j]):  # at the upper bound: step down
            u[j] = u0[j] - p.step
        first.append((u, f"step along {p.path}"))
    first = first[:max(1, max_evaluations)]
    if evaluate_many is not None:
        done = [keep(u, ev) for (u, _), ev in zip(first, evaluate_many([(params_of(u), purpose)
                                                                          for u, purpose in first]))]
        if any(done):
            best = min((i for i, d in enumerate(done) if d), key=lambda i: evals[i].worst)
            return evals, best, True, notes
    else:
        for u, purpose in first:
            if run(u, purpose):
                return evals, len(evals) - 1, True, notes
    centre = u0
    converged = False
    while len(evals) < max_evaluations:
        A, B = _local_model(points, centre, steps, len(names))
        if not np.any(B):
            notes.append("no target responds to any free parameter over its step: the search cannot go on")
            break
        step = -np.linalg.pinv(B) @ A
        scale = np.max(np.abs(step) / caps)
        if scale > 1.0:
            step = step / scale  # the whole step shortened: its direction kept
        u_new = np.array([p.clip(v) for p, v in zip(free, centre + step)])
        if any(np.all(np.abs((u_new - q[0]) / steps) < 1e-6) for q in points):
            notes.append("the next point would repeat an evaluation (at a bound, or the targets out of reach): stopped")
            break
        centre = u_new
        if run(u_new, "model step"):
            converged = True
            break
    best = min(range(len(evals)), key=lambda i: evals[i].worst)
    if not converged and evals[best].worst <= tolerance:
        converged = True
    if not converged:
        notes.extend(_bound_notes(free, [q[0] for q in points], evals, names))
    if smoothed and len(points) > n + 1:
        # each evaluation's errors as the local model over its nearest evaluations gives them: the one of smallest
        # smoothed errors is the result, not the luckiest single draw of the tests' noise (tools/lab_search_noise.py)
        smooth = [float(np.max(np.abs(_local_model(points, q[0], steps, len(names))[0]))) for q in points]
        pick = int(np.argmin(smooth))
        misfit = _model_misfit(points, points[pick][0], steps, len(names)) if pick != best else None
        if misfit is not None and misfit[0] > misfit[1]:
            notes.append(f"the result is evaluation {best} by its own errors: the local model's misfit over the "
                         f"evaluations nearest evaluation {pick} (smallest smoothed errors) is chi2 {misfit[0]:.1f}, "
                         f"beyond the tests' noise (99 % of noise alone below {misfit[1]:.1f}), so smoothing "
                         "there would not average out noise but blur a response the linear model does not follow")
        elif pick != best:
            near = min(len(points), 2 * (n + 1))
            notes.append(f"the result is evaluation {pick} ({evals[pick].purpose}), whose errors smoothed over its "
                         f"{near} nearest evaluations are the smallest (largest {smooth[pick]:.3f} in the search's "
                         f"error coordinates, its own largest relative error {100 * evals[pick].worst:.1f} %); "
                         f"evaluation {best}'s own errors were smaller ({100 * evals[best].worst:.1f} %), its smoothed "
                         f"{smooth[best]:.3f}: the tests' noise")
            best = pick
            # converged: the result itself within the tolerance on its own samples
            converged = evals[best].worst <= tolerance
    return evals, best, converged, notes


def sample_spread(evaluation: Evaluation) -> dict | None:
    """How much an evaluation's c and phi owe to its particular samples: the Mohr-Coulomb fit of each lattice
    seed's tests alone, their standard deviations over the seeds (c [Pa], phi [deg]), and those over sqrt(seeds),
    the uncertainty of the evaluation's values from the choice of samples. Every evaluation of a search uses the
    same seeds (common random numbers), so this part of the error does not average out over evaluations: the
    search fits its samples, and other samples give other values (docs/lab.md: on the 40 mm box one seed's c
    scatters by 3.5 kPa, 29 % of seed 000's 12.06 kPa, over 32 seeds). None with fewer than two seeds of at least
    two finished tests at two stresses."""
    by_seed: dict = {}
    for t in evaluation.tests:
        if t.get("status") == "done":
            test = TESTS["triaxial" if "lab.confining_pressure" in t else "shear"]
            point = (float(t[test.stress]), float(t[test.strength]))
            by_seed.setdefault(int(t["lab.seed"]), []).append(point)
    fits = {}
    for seed, pts in sorted(by_seed.items()):
        if len({p[0] for p in pts}) >= 2:
            try:
                f = test.fit([p[0] for p in pts], [p[1] for p in pts])
            except ValueError:  # e.g. one seed's triaxial peaks with sigma_1 rising slower than sigma_3
                continue
            fits[seed] = (float(f.cohesion), float(f.friction_angle))
    if len(fits) < 2:
        return None
    c = np.array([v[0] for v in fits.values()])
    phi = np.array([v[1] for v in fits.values()])
    n = len(fits)
    return {"seeds": list(fits), "c_per_seed": c.tolist(), "phi_per_seed": phi.tolist(),
            "c_sd": float(c.std(ddof=1)), "phi_sd": float(phi.std(ddof=1)),
            "c_from_samples": float(c.std(ddof=1) / math.sqrt(n)),
            "phi_from_samples": float(phi.std(ddof=1) / math.sqrt(n))}


def _bound_notes(free: list, us: list, evals: list, names: list) -> list[str]:
    """Why a search that did not converge may have stopped short: a free parameter at a bound in its last
    evaluations (the targets may lie beyond what the contact law gives within the bounds)."""
    notes = []
    last = us[-2:] if len(us) >= 2 else us
    for j, p in enumerate(free):
        for bound, name in ((p.to_u(p.low), "lower"), (p.to_u(p.high), "upper")):
            if last and all(abs(u[j] - bound) <= 1e-9 * max(1.0, abs(bound)) for u in last):
                worst = max(names, key=lambda k: abs(evals[-1].errors[k]))
                unit = "" if p.unit == "-" else f" {p.unit}"
                other = ("free another parameter (e.g. soil.rolling_friction) or " if "soil.rolling_friction" not in
                         [q.path for q in free] else "")
                notes.append(f"{p.path} is at its {name} bound {p.to_x(bound):.6g}{unit} in the last {len(last)} "
                             f"evaluations and the worst target, {worst}, is still "
                             f"{100 * evals[-1].errors[worst]:+.1f} % off: the targets may be out of this contact "
                             f"law's reach within the bounds; {other}change the law (e.g. "
                             "contact.cohesion=sjkr_reduce_off, whose friction sees the repulsive force)")
    return notes


def _chi2_quantile_99(dof: int) -> float:
    """The 99 % quantile of chi-square with ``dof`` degrees of freedom (Wilson-Hilferty; within 1 % from 3 dof)."""
    h = 2.0 / (9.0 * dof)
    return float(dof * (1.0 - h + 2.3263 * math.sqrt(h)) ** 3)


def _model_misfit(points: list, centre: np.ndarray, steps: np.ndarray, targets: int) -> tuple[float, float] | None:
    """(chi2 of the local linear model's residuals over the evaluations nearest ``centre``, in units of their
    errors' standard errors; its 99 % quantile for noise alone), None when the model has no degree of freedom
    left. A chi2 beyond the quantile: the response is not linear there, whatever the tests' noise."""
    n = len(centre)
    near = _nearest(points, centre, steps)
    dof = targets * (len(near) - (n + 1))
    if dof <= 0:
        return None
    A, B = _local_model(points, centre, steps, targets)
    chi2 = 0.0
    for i in near:
        u, e, se = points[i]
        chi2 += float(np.sum(((e - (A + B @ (u - centre))) / se) ** 2))
    return chi2, _chi2_quantile_99(dof)


def _nearest(points: list, centre: np.ndarray, steps: np.ndarray) -> list[int]:
    """Indices of the 2 (n + 1) evaluations nearest ``centre`` (distance in finite-difference steps), the local
    model's support."""
    n = len(centre)
    near = sorted(range(len(points)), key=lambda i: float(np.sum(((points[i][0] - centre) / steps) ** 2)))
    return near[:max(2 * (n + 1), n + 1)]


def _local_model(points: list, centre: np.ndarray, steps: np.ndarray, targets: int) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of e_t ~ A_t + B_t (u - centre), one weighted least-squares fit a target (weights 1 / se^2) over the
    2 (n + 1) evaluations nearest ``centre`` (distance in finite-difference steps); ``points`` are (u, e, se)."""
    near = _nearest(points, centre, steps)
    X = np.hstack([np.ones((len(near), 1)), np.array([points[i][0] - centre for i in near])])
    A = np.zeros(targets)
    B = np.zeros((targets, len(centre)))
    for t in range(targets):
        w = np.array([1.0 / points[i][2][t] ** 2 for i in near])
        y = np.array([points[i][1][t] for i in near])
        coef, *_ = np.linalg.lstsq(X * np.sqrt(w)[:, None], y * np.sqrt(w), rcond=None)
        A[t], B[t] = coef[0], coef[1:]
    return A, B


def calibrate_targets(scene, targets: dict, free, *, normal_stresses=(20e3, 40e3, 60e3, 80e3), seeds=(1, 2),
                      verify_seeds=(101, 102), settings: dict | None = None, start: dict | None = None,
                      tolerance: float = 0.05, max_evaluations: int = 8, device: str = "cpu", workers: int = 0,
                      folder=None, progress=None, test: str = "shear") -> TargetResult:
    """Search ``free`` micro-parameters until the shear box (or the triaxial prism) gives ``targets`` (see the
    module docstring).

    Args:
        scene: The scene (its soil, wall material, contact law and dt), or a scene file.
        targets: {"c": [Pa], "phi": [deg]} (either or both).
        free: Free parameter paths (keys of :data:`FREE_PARAMETERS`), a list or comma-separated text.
        normal_stresses: The series' stresses [Pa]: the direct shear tests' normal stresses, or with ``test``
            "triaxial" the triaxial tests' confining pressures.
        test: "shear" (the direct shear box, :mod:`warpdem.lab.shear_box`) or "triaxial" (the prism,
            :mod:`warpdem.lab.triaxial`: c and phi of the envelope of the peak Mohr circles); ``lab.*`` settings are
            that test's (warpdem.lab.conditions).
        seeds: Lattice seeds of every evaluation's tests (replicates at each stress).
        verify_seeds: Seeds of the verification of the result (not used by the search; empty: none).
        settings: Settings of every test (scene paths and ``lab.*`` box paths, e.g. ``lab.side``).
        start: Starting values of free parameters (default: the scene's; see the docstring for k).
        tolerance: Relative error of every target at which the search stops [-].
        max_evaluations: Most evaluations of the search.
        device, workers: Where the tests run (:func:`warpdem.lab.conditions.run_lab_many`: batched worlds on a
            GPU, a process pool of ``workers`` on the CPU).
        folder: Where ``targets.json``, ``targets.md``, ``targets.png``, ``lab.csv`` and the calibrated
            material ``calibrated_soil.usda`` go (None: nothing written).
        progress: Called with a line of text after each evaluation (default: the log).

    Raises:
        TargetError: an unknown target or free parameter, or a law that cannot give the target (before any test).
    """
    from ..scene.paths import get_parameter
    from ..scene.usd_read import load_scene
    from ..sweep.plan import scene_for
    from .conditions import LabConditionError, check_lab, run_lab_many
    from .kept import LabRowCache

    began = time.perf_counter()
    if isinstance(scene, (str, Path)):
        scene = load_scene(scene)
    say = progress or log.info
    free_paths = [p.strip() for p in (free.split(",") if isinstance(free, str) else free) if p.strip()]
    unknown = [p for p in free_paths if p not in FREE_PARAMETERS]
    if unknown or not free_paths:
        raise TargetError(f"free parameters {unknown or '(none)'}: choose among {', '.join(FREE_PARAMETERS)}")
    for k in targets:
        if k not in TARGETS:
            raise TargetError(f"unknown target '{k}' (targets: {', '.join(TARGETS)})")
    settings = dict(settings or {})
    stresses = [float(s) for s in normal_stresses]
    if len(set(stresses)) < 2 or any(not s > 0 for s in stresses):
        what = "confining pressures" if test == "triaxial" else "normal stresses"
        raise TargetError(f"{what} {stresses}: give at least two different positive stresses [Pa]")
    if not seeds:
        raise TargetError("give at least one lattice seed")
    if test not in TESTS:
        raise TargetError(f"test {test!r}: one of {', '.join(TESTS)}")
    lab_test = TESTS[test]
    base = scene_for(scene, {k: v for k, v in settings.items() if not k.startswith("lab.")})
    try:  # bad lab paths refused now, and a prism too small for the scene's spheres
        kind, _, shape = check_lab({**settings, lab_test.stress: stresses[0]})
        if kind == "triaxial":
            from .triaxial import TriaxialError, check

            try:
                check(base, shape, stresses)
            except TriaxialError as exc:
                raise LabConditionError(str(exc)) from None
    except LabConditionError as exc:
        raise TargetError(f"{lab_test.what}: {exc}") from None
    cohesion_free = "soil.cohesion_energy_density" in free_paths
    switch = {}
    if cohesion_free:
        parts = [n for n in str(base.contact.cohesion).split(",") if n and n != "none"]
        if base.contact.normal == "linear":
            raise TargetError(
                "soil.cohesion_energy_density is free but the scene's normal law is linear: SJKR beside a linear "
                "spring holds no tension and gives no cohesion (docs/effects/sjkr.md); use --set contact.normal=hertz "
                "(or hysteretic)")
        from ..contact.parts.cohesion_sjkr import SJKR_AREA_OF

        if not any(p in SJKR_AREA_OF for p in parts):
            switch["contact.cohesion"] = ",".join(parts + ["sjkr"])
    free_list = [FREE_PARAMETERS[p] for p in free_paths]
    start = dict(start or {})
    for p in free_list:
        if p.path not in start:
            value = float(get_parameter(base, p.path))
            if p.path == "soil.cohesion_energy_density" and (value <= 0 or "contact.cohesion" in switch):
                value = first_cohesion_guess(base, targets)
            if p.path == "soil.rolling_friction" and base.contact.rolling == "none":
                switch["contact.rolling"] = "epsd2"
            start[p.path] = min(max(value, p.low), p.high)
    runs = [0]
    rows_all = []
    # the preparations do not depend on the friction: shared by the evaluations of one k (each k prepares anew)
    scratch = None
    if folder is not None:
        samples = Path(folder) / "samples"
    else:
        import tempfile

        scratch = tempfile.TemporaryDirectory(prefix="warpdem_samples_")
        samples = Path(scratch.name)

    kept_tests = None if folder is None else LabRowCache(Path(folder) / "tests", scene, device)

    def tests_of(params: dict, test_seeds) -> list:
        condition = {**settings, **switch, **params}
        return [{**condition, lab_test.stress: s, "lab.seed": int(seed)} for seed in test_seeds for s in stresses]

    def run_tests(tests: list) -> list:
        if kept_tests is None:
            return run_lab_many(scene, tests, device=device, workers=workers, samples=samples)
        before = kept_tests.made
        rows = kept_tests.rows(tests, workers=workers, samples=samples)
        if kept_tests.made == before:
            say(f"{len(tests)} tests from {kept_tests.folder} (run before)")
        return rows

    def evaluate_many(points: list, test_seeds=seeds) -> list:
        """The evaluations of several (parameters, purpose) at once: their tests go out as one set."""
        t0 = time.perf_counter()
        tests = [tests_of(params, test_seeds) for params, _ in points]
        rows = run_tests([t for group in tests for t in group])
        wall = (time.perf_counter() - t0) / len(points)
        out, k = [], 0
        for (params, purpose), group in zip(points, tests):
            out.append(_evaluation(params, purpose, group, rows[k:k + len(group)], wall))
            k += len(group)
        return out

    def evaluate(params: dict, purpose: str, test_seeds=seeds) -> Evaluation:
        return evaluate_many([(params, purpose)], test_seeds)[0]

    def _evaluation(params: dict, purpose: str, tests: list, rows: list, wall: float) -> Evaluation:
        failed = [r for r in rows if r.get("status") != "done"]
        kept = [(t, r) for t, r in zip(tests, rows) if r.get("status") == "done"]
        if failed and (len(kept) < 3 or len({t[lab_test.stress] for t, _ in kept}) < 2):
            raise TargetError(f"{len(failed)} of {len(rows)} {lab_test.what.lower()} failed at {params}: "
                              f"{failed[0].get('error')}")
        for t, r in zip(tests, rows):  # a refused test (e.g. its servo did not hold) is left out of the fit, said
            if r.get("status") != "done":
                say(f"{purpose}: the test at {t[lab_test.stress]:.6g} Pa, seed {t['lab.seed']} is left out: "
                    f"{r.get('error')}")
        rising = sum(1 for _, r in kept if r.get("still_rising"))
        if rising:
            say(f"{purpose}: {rising} of {len(kept)} tests were still rising at lab.max_displacement: their strengths "
                "are lower bounds (a longer lab.max_displacement measures them)")
        at_end = sum(1 for _, r in kept if r.get("peak_at_end")) if test == "triaxial" else 0
        if at_end:
            say(f"{purpose}: {at_end} of {len(kept)} tests peaked at the end of the axial loading: their strengths "
                "are lower bounds (a longer lab.axial_strain measures them)")
        runs[0] += len(rows)
        sigma = [t[lab_test.stress] for t, _ in kept]
        strength = [r[lab_test.strength] for _, r in kept]
        try:
            fit = lab_test.fit(sigma, strength)
        except ValueError as exc:  # triaxial peaks whose sigma_1 does not rise faster than sigma_3
            raise TargetError(f"{purpose} at {params}: {exc}") from None
        values = {"c": fit.cohesion, "phi": fit.friction_angle}
        se = {"c": fit.cohesion_se, "phi": fit.friction_angle_se}
        e = Evaluation(parameters=dict(params), values={k: values[k] for k in targets},
                       standard_errors={k: se[k] for k in targets}, errors=_errors(values, targets),
                       tests=[{lab_test.stress: t[lab_test.stress], "lab.seed": t["lab.seed"],
                               "status": r.get("status"), **{k: r.get(k, math.nan) for k in lab_test.kept}}
                              for t, r in zip(tests, rows)],
                       wall_s=wall, purpose=purpose)
        rows_all.extend({"evaluation": purpose, **params, **row} for row in e.tests)
        say(f"{purpose}: " + ", ".join(f"{k} = {v:.5g}" for k, v in params.items()) + " -> "
            + ", ".join(f"{k} = {e.values[k]:.4g} +- {e.standard_errors[k]:.2g} ({100 * e.errors[k]:+.1f} %)"
                        for k in targets) + f" [{len(rows)} tests, {e.wall_s:.0f} s]")
        return e

    evaluations, best, converged, notes = search_targets(evaluate, targets, free_list, start, tolerance=tolerance,
                                                         max_evaluations=max_evaluations, evaluate_many=evaluate_many)
    verification = None
    if verify_seeds:
        verification = evaluate(evaluations[best].parameters, "verification", test_seeds=verify_seeds)
    if scratch is not None:
        scratch.cleanup()
    if not converged:
        notes.append(f"not converged: the result is {100 * evaluations[best].worst:.1f} % off a target "
                     f"(tolerance {100 * tolerance:.0f} %) after {len(evaluations)} evaluations")
    rising = sum(1 for t in evaluations[best].tests if t.get("status") == "done" and t.get("still_rising") is True)
    if rising:
        notes.append(f"{rising} of the result's {len(evaluations[best].tests)} tests were still rising at "
                     "lab.max_displacement: their strengths are lower bounds and c, phi with them")
    result = TargetResult(targets=dict(targets), free=free_paths, evaluations=evaluations, best=best,
                          verification=verification, converged=converged, tolerance=tolerance, runs=runs[0],
                          wall_s=time.perf_counter() - began, notes=notes,
                          runs_made=None if kept_tests is None else kept_tests.made)
    if folder is not None:
        _write(Path(folder), result, scene_for(base, {**switch, **evaluations[best].parameters}), rows_all,
               dict(stresses=stresses, seeds=list(seeds), verify_seeds=list(verify_seeds), settings=settings,
                    device=device, test=test))
    return result


def _write(folder: Path, result: TargetResult, calibrated, rows: list, setup: dict) -> None:
    """targets.json, targets.md, lab.csv, targets.png and calibrated_soil.usda (each written whole)."""
    import csv
    import io

    from ..scene.files import atomic_write_text
    from ..scene.usd import write_material

    folder.mkdir(parents=True, exist_ok=True)
    report = {"targets": result.targets, "free": result.free, "converged": result.converged,
              "tolerance": result.tolerance, "runs": result.runs,
              "runs_made": result.runs if result.runs_made is None else result.runs_made, "wall_s": result.wall_s,
              "notes": result.notes,
              "best": result.best, "setup": setup,
              "evaluations": [{k: v for k, v in e.as_dict().items() if k != "tests"} for e in result.evaluations],
              "verification": None if result.verification is None else
              {k: v for k, v in result.verification.as_dict().items() if k != "tests"},
              "sample_spread": {"final": sample_spread(result.final),
                                "verification": None if result.verification is None else
                                sample_spread(result.verification)}}
    atomic_write_text(folder / "targets.json", json.dumps(report, indent=1))
    buffer = io.StringIO()
    keys = list(dict.fromkeys(k for r in rows for k in r))
    w = csv.DictWriter(buffer, fieldnames=keys)
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(folder / "lab.csv", buffer.getvalue())
    atomic_write_text(folder / "targets.md", _markdown(result, setup))
    write_material(folder / "calibrated_soil.usda", calibrated.soil, calibrated.contact,
                   source=f"warpdem lab calibrate to {result.targets}")
    _plot(folder / "targets.png", result)


def _markdown(result: TargetResult, setup: dict) -> str:
    units = {k: TARGETS[k][0] for k in result.targets}
    start, final = result.start, result.final
    lines = [f"# Calibration of micro-parameters to {', '.join(f'{k} = {v:g} {units[k]}' for k, v in result.targets.items())}",
             "", f"Free: {', '.join(result.free)}. {TESTS[setup.get('test', 'shear')].what} at "
             f"{'sigma_3 = ' if setup.get('test') == 'triaxial' else ''}"
             f"{', '.join(f'{s / 1e3:g}' for s in setup['stresses'])} kPa, "
             f"seeds {setup['seeds']} (every evaluation), {result.runs} DEM tests, {result.wall_s:.0f} s on {setup['device']}. "
             f"{'Converged' if result.converged else 'Not converged'} (tolerance {100 * result.tolerance:.0f} %).", "",
             "| target | value | start | error | final | error | se of final |", "|---|---|---|---|---|---|---|"]
    for k, v in result.targets.items():
        lines.append(f"| {k} [{units[k]}] | {v:g} | {start.values[k]:.4g} | {100 * start.errors[k]:+.1f} % | "
                     f"{final.values[k]:.4g} | {100 * final.errors[k]:+.1f} % | {final.standard_errors[k]:.2g} |")
    spread = sample_spread(final)
    if spread is not None:
        per_c = ", ".join(f"{v:.4g}" for v in spread["c_per_seed"])
        per_phi = ", ".join(f"{v:.3g}" for v in spread["phi_per_seed"])
        lines += ["", f"From its samples: the fit of each seed alone gives c {per_c} Pa and phi {per_phi} deg (seeds "
                  f"{spread['seeds']}): the final values carry +- {spread['c_from_samples']:.2g} Pa and +- "
                  f"{spread['phi_from_samples']:.2g} deg from the choice of samples (sd over the seeds / sqrt(seeds)). "
                  "Every evaluation used these samples, so the search fitted them: on other samples expect "
                  "differences of that size (the verification below); more seeds or a larger sample narrow them."
                  + (f" With {len(spread['seeds'])} seeds this spread is itself a rough estimate ("
                     f"{len(spread['seeds']) - 1} degree(s) of freedom): on the 40 mm box one seed's c scattered by "
                     "3.5 kPa over 32 seeds (docs/lab.md)." if len(spread["seeds"]) < 5 else "")]
    if result.verification is not None:
        ver = result.verification
        lines += ["", f"Verification at the final parameters on seeds {setup['verify_seeds']} (not used by the search): "
                  + ", ".join(f"{k} = {ver.values[k]:.4g} +- {ver.standard_errors[k]:.2g} {units[k]} "
                              f"({100 * ver.errors[k]:+.1f} %)" for k in result.targets)]
    lines += ["", "| # | purpose | " + " | ".join(result.free) + " | " + " | ".join(result.targets) + " |",
              "|---|---|" + "---|" * (len(result.free) + len(result.targets))]
    for i, e in enumerate(result.evaluations):
        lines.append(f"| {i}{' (best)' if i == result.best else ''} | {e.purpose} | "
                     + " | ".join(f"{e.parameters[p]:.5g}" for p in result.free) + " | "
                     + " | ".join(f"{e.values[k]:.4g}" for k in result.targets) + " |")
    lines += [""] + [f"- {n}" for n in result.notes]
    return "\n".join(lines) + "\n"


def _plot(path: Path, result: TargetResult) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..scene.files import atomic_write_bytes

    names = list(result.targets)
    fig, axes = plt.subplots(1, len(names), figsize=(4.5 * len(names), 3.5), squeeze=False)
    for ax, k in zip(axes[0], names):
        x = np.arange(len(result.evaluations))
        y = [e.values[k] for e in result.evaluations]
        s = [e.standard_errors[k] for e in result.evaluations]
        scale = 1e-3 if k == "c" else 1.0
        ax.errorbar(x, np.array(y) * scale, yerr=np.array(s) * scale, fmt="o-", capsize=3, label="evaluations")
        target = result.targets[k] * scale
        ax.axhspan(target * (1 - result.tolerance), target * (1 + result.tolerance), color="g", alpha=0.2,
                   label=f"target ± {100 * result.tolerance:.0f} %")
        if result.verification is not None:
            ax.errorbar([len(x)], [result.verification.values[k] * scale],
                        yerr=[result.verification.standard_errors[k] * scale], fmt="s", color="k", capsize=3,
                        label="verification (other seeds)")
        ax.set_xlabel("evaluation")
        ax.set_ylabel(f"{k} [{'kPa' if k == 'c' else 'deg'}]")
        ax.legend(fontsize=7)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())
