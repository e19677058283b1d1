"""Triaxial test: a prism of soil between two platens and four servo-controlled lateral walls (docs/lab.md).

::

    from warpdem.lab.triaxial import TriaxialPrism, triaxial_tests
    from warpdem.scene.usd import load_scene
    scene = load_scene("scenes/lab_shear_ci.usda")
    results = triaxial_tests(scene, [18e3, 54e3, 91e3])    # one test per confining pressure [Pa]
    results[0].peak_deviator_stress, results[0].curve()    # [Pa], the deviator-strain curve

Set-up: the prism of square cross-section ``width`` x ``width`` and height ``height`` [m] is the box between six
faces, each its own two-triangle tool of the box material (warpdem.lab.sample): the bottom platen (fixed), the
top platen, and the lateral walls x0, x1, y0, y1; each face reaches ``overhang`` [m] past the prism in its own
plane, so that the corners stay closed while the walls move. The sample is the shear box's: a jittered lattice
of the scene's soil spheres over the footprint (as many as fill the prism to the solid fraction ``fill``), falling
under gravity with inter-particle friction ``prep_friction``.

* Preparation (``settle_time``, by default the fall and 0.1 s): the top platen comes down at ``approach_speed``
  onto the falling sample and then holds sigma_3 (w_x w_y) under its servo; the lateral walls are held until
  ``fall_time`` (by default the platen's descent to ``height``), then each holds
  sigma_3 h w (the face's current area: the platens' gap h times the current width of the prism across the
  face), an isotropic consolidation to sigma_3.
* Axial loading: a new simulation takes the consolidated state (positions, velocities, spins, the faces'
  positions, the lateral servos' integrals) with the tested contact law; the top platen moves down at
  ``axial_speed`` (a :class:`~warpdem.lab.servo.StartDrive`) until the axial strain ``axial_strain``, the lateral
  walls keep sigma_3 on their current areas (the targets follow the faces' offsets on the device:
  warpdem.lab.kernels_triaxial), the bottom platen stays.

Measured per history row: sigma_1 = (F_top - F_bottom) / 2 / (w_x w_y) (the mean of the two platens' forces: the
bottom one also carries the sample's weight), the deviator q = sigma_1 - sigma_3 (sigma_3 the target), the
axial strain eps_a = 1 - h / h_0, the volumetric strain eps_v = 1 - V / V_0 (V = w_x w_y h; compression
positive) from the start of the axial loading, and each lateral wall's stress F . a / A.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
import warp as wp

from ..engine.simulation import Simulation
from ..interactions.tool import Tool
from ..interactions.tool_group import ToolGroup
from ..scene.file_bed import bed_radius_range
from .kernels_triaxial import confining_target_scales
from .sample import (BOX_MATERIAL, LabSample, face_stiffness, lattice_sample, preparation_scene, prism_faces,
                     rectangle_mesh, sample_builder, sample_key, servo_error)
from .servo import DriveGroup, DrivenTool, ServoDrive, StartDrive

__all__ = ["TriaxialPrism", "TriaxialResult", "TriaxialError", "triaxial_tests", "triaxial_measures", "build_worlds",
           "schedule", "prism_size", "LATERAL_FACES", "MIN_DIAMETERS", "TRIAXIAL_MEASURES"]

LATERAL_FACES = ("x0", "x1", "y0", "y1")
_OUTWARD = {"x0": (-1.0, 0.0, 0.0), "x1": (1.0, 0.0, 0.0), "y0": (0.0, -1.0, 0.0), "y1": (0.0, 1.0, 0.0)}
MIN_DIAMETERS = 4.0  # the prism's smallest dimension, in largest sphere diameters (smaller: refused)
PEAK_ROWS = 10  # the peak deviator is the largest mean of q over this many consecutive history rows
MODULUS_STRAIN = 0.002  # E and nu are secants from the start of the axial loading to this axial strain [-]
FALL_MARGIN = 0.02  # the default fall_time: the top platen's descent to the prism's height, plus this [s]
CONSOLIDATION_TIME = 0.1  # the default settle_time: fall_time plus this [s]
DILATANCY_WINDOW = 0.01  # the dilatancy at the peak: d eps_v / d eps_a over the rows within this of the peak [-]

# lab.csv columns of a triaxial test, measure -> (SI unit, what it is) (triaxial_measures)
TRIAXIAL_MEASURES = {
    "peak_deviator_stress": ("Pa", f"largest mean of q = sigma_1 - sigma_3 over {PEAK_ROWS} consecutive history rows"),
    "peak_axial_stress": ("Pa", "sigma_1 = sigma_3 + peak deviator (the peak Mohr circle's major principal stress)"),
    "axial_strain_at_peak": ("-", "axial strain at the centre of the peak's rows"),
    "youngs_modulus": ("Pa", f"secant E = (q - q_0) / eps_a from the start of the axial loading to eps_a = "
                             f"{MODULUS_STRAIN:g}"),
    "poisson_ratio": ("-", f"secant nu = -eps_lat / eps_a at eps_a = {MODULUS_STRAIN:g}"),
    "volumetric_strain_at_peak": ("-", "eps_v = 1 - V / V_0 at the peak (compression positive, dilation negative)"),
    "dilatancy_angle": ("deg", f"psi at the peak: sin psi = -s / (2 - s), s = d eps_v / d eps_a (least squares over "
                               f"the rows within {DILATANCY_WINDOW:g} axial strain of the peak)"),
    "confining_error": ("-", "largest |sigma_wall / sigma_3 - 1| of the four lateral walls over the axial loading "
                             "after its first 10 %"),
}


class TriaxialError(ValueError):
    """A triaxial test that cannot run (the message names the parameter)."""


@dataclass(frozen=True)
class TriaxialPrism(LabSample):
    """Geometry and schedule of the triaxial test (SI units); the sample's and servos' fields are
    :class:`~warpdem.lab.sample.LabSample`'s, with these meanings and defaults here.

    Attributes:
        width: Side of the square cross-section of the prism at the start [m] (seed 000: 31.7 mm).
        height: Height of the prism the sample fills at ``fill`` [m] (seed 000: 63.4 mm); the prepared sample's
            height h_0 is what the sample gives (reported), near this.
        axial_speed: Speed of the top platen in the axial loading [m/s]. The default 0.02 m/s is quasi-static
            for the CI soil: inertial number I = (v / h) d sqrt(rho / sigma_3) = 7.1e-4 < 1e-3 with the axial
            strain rate v / h = 0.32 /s, d = 5.5 mm, rho = 3000 kg/m^3, sigma_3 = 18 kPa (the lowest confining
            pressure of seed 000; higher ones give a lower I). Seed 000's platen moved at 0.05 m/s (I = 1.8e-3).
        axial_strain: Nominal axial strain at the end of the test, axial_speed t / height [-].
        settle_time: Time of the preparation (fall and isotropic consolidation) [s]; None: ``fall_time`` +
            :data:`CONSOLIDATION_TIME` (0.2 s for the default prism; at the CI scale the faces' forces settle within
            0.08 s of the lateral servos' start).
        fall_time: Time the lateral walls are held at the start of the preparation while the sample falls [s];
            None: the top platen's descent from the lattice's top to ``height`` at ``approach_speed``, plus 0.02 s
            (0.097 s for the default prism; with a fixed 0.1 s a 1.5 x prism's walls started before the platen had
            reached the sample and squeezed it 13 % narrower than its nominal width).
        fill: Solid volume of the sample over the prism's width^2 height [-] (sets the sphere count; 0.54 gives
            a consolidated height near ``height`` for the CI soil: 62.5-63.3 mm for 63.4 mm).
        overhang: How far each face reaches past the prism in its own plane [m] (None: width / 4).
        servo_alpha: The default gains' G K_est dt [-] (K_est = k_n times the spheres against the face:
            warpdem.lab.sample.face_stiffness; docs/lab.md, "The servo").
        servo_integral_time: Integral time T_i of the servos [s].
        servo_max_speed: Cap on a servo-driven face's speed [m/s].
        approach_speed: Speed of the top platen while it touches nothing (its descent onto the sample) [m/s].
        samples: Rows of the history over the axial loading (the record interval is set from it): 400, 0.02 % of
            axial strain a row at the defaults, fine enough for the secant E at 0.2 %.
        seed: Seed of the lattice jitter and radii.
        wall_friction: Friction between the soil and the faces [-]; 0, the default: frictionless platens and walls
            (no end restraint; None: the scene's soil-wall values).
        prep_friction: Inter-particle friction during the preparation [-] (0: a dense sample whatever the tested
            friction, as the shear box's; None: the tested friction throughout).
        prep_cohesion: As the shear box's (:class:`~warpdem.lab.sample.LabSample`): the preparation has the tested
            cohesion (the default since 2026-12-24), so that box and prism are prepared alike; the confining walls'
            servos would follow a sample that shrank when given its cohesion afterwards, the box's walls do not.
        plane_strain: In the axial loading, hold the y walls where the isotropic preparation left them (no strain
            along y, as the soil on a direct shear box's plane): sigma_3 is held on the x walls only, and the y
            walls' stress is the intermediate principal stress sigma_2 (``TriaxialResult.intermediate_stress``).
            False, the default: axisymmetric compression, sigma_3 on all four walls.
    """

    width: float = 0.0317
    height: float = 0.0634
    axial_speed: float = 0.02
    axial_strain: float = 0.08
    fall_time: float | None = None
    settle_time: float | None = None
    overhang: float | None = None
    fill: float = 0.54
    samples: int = 400
    plane_strain: bool = False


@dataclass
class TriaxialResult:
    """One triaxial test: the histories (one row a record block, both phases) and what follows from them (SI)."""

    confining_pressure: float      # target sigma_3 [Pa]
    time: np.ndarray               # end of each history block [s]
    axial_stress: np.ndarray       # sigma_1: mean of the platens' forces over w_x w_y [Pa]
    lateral_stress: np.ndarray     # (S, 4): each lateral wall's force over its current area [Pa] (LATERAL_FACES)
    width_x: np.ndarray            # current widths of the prism [m]
    width_y: np.ndarray
    height: np.ndarray             # current gap between the platens [m]
    shearing: np.ndarray           # bool: rows of the axial loading
    initial_size: tuple            # (w_x, w_y, h) [m] at the start of the axial loading
    particles: int
    steps: int
    wall_seconds: float
    info: dict = field(default_factory=dict)
    plane_strain: bool = False     # the y walls held in the axial loading (TriaxialPrism.plane_strain)

    @property
    def intermediate_stress(self) -> np.ndarray:
        """sigma_2 [Pa] per row: the mean stress on the y walls (in plane strain, the walls held; otherwise about
        sigma_3)."""
        return self.lateral_stress[:, 2:].mean(axis=1)

    @property
    def deviator_stress(self) -> np.ndarray:
        """q = sigma_1 - sigma_3 [Pa] (sigma_3 the target confining pressure), per row."""
        return self.axial_stress - self.confining_pressure

    @property
    def axial_strain(self) -> np.ndarray:
        """eps_a = 1 - h / h_0 [-] (h_0 the gap at the start of the axial loading; shortening positive)."""
        return 1.0 - self.height / self.initial_size[2]

    @property
    def volumetric_strain(self) -> np.ndarray:
        """eps_v = 1 - V / V_0 [-], V = w_x w_y h (compression positive, dilation negative)."""
        w0x, w0y, h0 = self.initial_size
        return 1.0 - self.width_x * self.width_y * self.height / (w0x * w0y * h0)

    @property
    def lateral_strain(self) -> np.ndarray:
        """eps_lat = mean of 1 - w_x / w_x0 and 1 - w_y / w_y0 [-] (compression positive: a bulging prism < 0)."""
        w0x, w0y, _ = self.initial_size
        return 0.5 * ((1.0 - self.width_x / w0x) + (1.0 - self.width_y / w0y))

    def loading_rows(self) -> np.ndarray:
        """Indices of the axial loading's rows, preceded by the last row of the preparation (the state the loading
        starts from, eps_a = 0)."""
        sel = np.flatnonzero(self.shearing)
        return np.concatenate([[sel[0] - 1], sel]) if sel[0] > 0 else sel

    def smoothed_deviator(self) -> tuple[np.ndarray, np.ndarray]:
        """(rows, q mean [Pa]): the mean of q over each run of :data:`PEAK_ROWS` consecutive rows of the axial
        loading, and the row at the centre of each run (indices in the full history)."""
        sel = np.flatnonzero(self.shearing)
        m = min(PEAK_ROWS, len(sel))
        mean = np.convolve(self.deviator_stress[sel], np.full(m, 1.0 / m), mode="valid")
        return sel[(m - 1) // 2: (m - 1) // 2 + len(mean)], mean

    @property
    def peak_deviator_stress(self) -> float:
        """The peak deviator [Pa]: the largest :meth:`smoothed_deviator` (q over :data:`PEAK_ROWS` rows)."""
        return float(self.smoothed_deviator()[1].max())

    @property
    def peak_at_end(self) -> bool:
        """True when the peak's rows end at the last row of the axial loading, or its centre lies in the last
        :data:`~warpdem.lab.shear_box.PEAK_END_FRACTION` of the axial strain: the deviator was still rising when the
        test ended, so the "peak" is a lower bound of the strength (lengthen ``axial_strain``)."""
        from .shear_box import PEAK_END_FRACTION

        rows, mean = self.smoothed_deviator()
        last = int(np.argmax(mean)) == len(mean) - 1
        eps = self.axial_strain
        return bool(last or eps[self.peak_index] >= (1.0 - PEAK_END_FRACTION) * float(eps[self.shearing][-1]))

    @property
    def peak_index(self) -> int:
        """Index (in the full history) of the row at the centre of the peak's run of rows."""
        rows, mean = self.smoothed_deviator()
        return int(rows[np.argmax(mean)])

    def confining_error(self, start_up: float = 0.1) -> float:
        """Largest |sigma_wall / sigma_3 - 1| [-] over the four lateral walls and the axial loading's rows after its
        first ``start_up`` fraction."""
        held = self.lateral_stress[:, :2] if self.plane_strain else self.lateral_stress  # x0, x1 (, y0, y1)
        return servo_error(held, self.confining_pressure, self.shearing, start_up)

    def curve(self) -> dict:
        """The axial loading: axial strain [-], deviator [Pa], volumetric strain [-], mean lateral stress [Pa]."""
        s = self.shearing
        return {"axial_strain [-]": self.axial_strain[s], "deviator_stress [Pa]": self.deviator_stress[s],
                "volumetric_strain [-]": self.volumetric_strain[s],
                "lateral_stress [Pa]": self.lateral_stress[s].mean(axis=1)}


def triaxial_measures(result: TriaxialResult) -> dict:
    """The measures of :data:`TRIAXIAL_MEASURES` [SI] of one test.

    E and nu are secants from the state the axial loading starts from (the isotropic state, q_0, eps_a = 0) to
    eps_a = :data:`MODULUS_STRAIN` (the rows interpolated linearly): for a linear isotropic elastic solid under
    constant sigma_3 these are its Young's modulus and Poisson ratio exactly (d sigma_1 = E d eps_a,
    d eps_lat = -nu d eps_a). The dilatancy angle follows Vermeer & de Borst (1984) for triaxial strain rates,
    sin psi = -d eps_v / (2 d eps_a - d eps_v) with compression positive.
    """
    rows = result.loading_rows()
    eps_a, q, eps_lat = result.axial_strain[rows], result.deviator_stress[rows], result.lateral_strain[rows]
    if eps_a[-1] < MODULUS_STRAIN:
        modulus = ratio = math.nan
    else:
        q_e = float(np.interp(MODULUS_STRAIN, eps_a, q))
        modulus = (q_e - q[0]) / (MODULUS_STRAIN - eps_a[0])
        ratio = -(float(np.interp(MODULUS_STRAIN, eps_a, eps_lat)) - eps_lat[0]) / (MODULUS_STRAIN - eps_a[0])
    peak = result.peak_index
    eps_v = result.volumetric_strain
    near = result.shearing & (np.abs(result.axial_strain - result.axial_strain[peak]) <= DILATANCY_WINDOW)
    slope = float(np.polyfit(result.axial_strain[near], eps_v[near], 1)[0]) if near.sum() >= 3 else math.nan
    sin_psi = -slope / (2.0 - slope) if math.isfinite(slope) and slope != 2.0 else math.nan
    return {"peak_deviator_stress": result.peak_deviator_stress,
            "peak_axial_stress": result.confining_pressure + result.peak_deviator_stress,
            "axial_strain_at_peak": float(result.axial_strain[peak]), "youngs_modulus": float(modulus),
            "poisson_ratio": float(ratio), "volumetric_strain_at_peak": float(eps_v[peak]),
            # |sin psi| > 1 (a volume change faster than the axial strain allows, e.g. a collapsing sample): no angle
            "dilatancy_angle": math.degrees(math.asin(sin_psi)) if abs(sin_psi) <= 1.0 else math.nan,
            "confining_error": result.confining_error()}


def prism_size(low, high, offsets: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(w_x, w_y, h) [m] of a prism whose faces were built at ``low`` = (x0, y0, z_bottom) and ``high`` = (x1, y1,
    z_top) [m] and moved by ``offsets`` (face name -> (S, 3) [m]); the host-side twin of
    warpdem.lab.kernels_triaxial.prism_size, which sets the servos' targets."""
    wx = (high[0] + offsets["x1"][:, 0]) - (low[0] + offsets["x0"][:, 0])
    wy = (high[1] + offsets["y1"][:, 1]) - (low[1] + offsets["y0"][:, 1])
    h = (high[2] + offsets["top"][:, 2]) - low[2]
    return wx, wy, h


def check(scene, prism: TriaxialPrism, confining_pressures) -> list[float]:
    """The confining pressures as floats [Pa]; raises :class:`TriaxialError` naming what is wrong."""
    problems = []
    values = []
    for v in confining_pressures:
        try:
            x = float(v)
        except (TypeError, ValueError):
            x = math.nan
        if not (math.isfinite(x) and x > 0):
            problems.append(f"confining pressure {v!r}: must be a positive stress [Pa]")
        values.append(x)
    if not values:
        problems.append("confining pressures: give at least one [Pa]")
    d = 2.0 * bed_radius_range(scene.bed)[1]
    for name in ("width", "height"):
        size = float(getattr(prism, name))
        if not (size >= MIN_DIAMETERS * d):
            problems.append(f"TriaxialPrism.{name} = {size:.4g} m is {size / d:.2g} sphere diameters (the largest, "
                            f"{d:.3g} m): a prism must be at least {MIN_DIAMETERS:g} diameters in each dimension")
    for name in ("axial_speed", "axial_strain", "fill", "servo_alpha", "servo_max_speed", "approach_speed"):
        if not (float(getattr(prism, name)) > 0):
            problems.append(f"TriaxialPrism.{name} = {getattr(prism, name)!r}: must be > 0")
    if problems:
        raise TriaxialError("; ".join(problems))
    fall, settle = schedule(scene, prism)
    if not (0 <= fall < settle):
        raise TriaxialError(f"TriaxialPrism.fall_time = {fall!r} s: must be in [0, settle_time = {settle!r} s)")
    return values


def schedule(scene, prism: TriaxialPrism) -> tuple[float, float]:
    """(fall_time, settle_time) [s] of the preparation: the prism's, or the defaults its docstring gives (from the
    lattice of its own seed: the other seeds' lattices differ in jitter only)."""
    fall = prism.fall_time
    if fall is None:
        positions, radii = lattice_sample(scene, prism.width, prism.height, prism.fill, prism.seed)
        top = _platen_start(prism, positions, radii)
        fall = max(0.0, top - prism.height) / prism.approach_speed + FALL_MARGIN
    settle = fall + CONSOLIDATION_TIME if prism.settle_time is None else prism.settle_time
    return float(fall), float(settle)


def _platen_start(prism: TriaxialPrism, positions, radii) -> float:
    """Height of the top platen at the start of the preparation [m]: above the lattice and ``height``."""
    return max(prism.height, float((positions[:, 2] + radii).max())) + 0.2 * float(radii.max())


class ConfiningAreas:
    """Sets the target scales of the lateral walls' (and the top platen's) servos of every world from the faces'
    current positions, each step on the device (warpdem.lab.kernels_triaxial.confining_target_scales). Put it
    after the faces' DriveGroups: a step's targets are those of the faces' positions after the step before.

    Args:
        drives: Face name -> the DriveGroup of that face of every world (LATERAL_FACES and "top").
        worlds: Per world, (low, high, nominal areas): the faces' positions at build (x0, y0, z_bottom),
            (x1, y1, z_top) [m] and the areas (A_x, A_y, A_z) [m^2] the targets were set for.
    """

    def __init__(self, drives: dict, worlds: list):
        self.drives = drives
        self.worlds = worlds
        self.name = "confining_areas"

    def bind(self, sim) -> None:
        device = sim.device
        self._low, self._high, self._area = (wp.array([w[i] for w in self.worlds], dtype=wp.vec3, device=device)
                                             for i in range(3))

    def on_rebuild(self, sim) -> None:
        pass

    def apply(self, sim) -> None:
        faces = (*LATERAL_FACES, "top")
        offsets = [self.drives[f].drive_array(sim, "offset") for f in faces]  # looked up each step (see DrivenTool)
        wp.launch(confining_target_scales, dim=len(self.worlds), device=sim.device,
                  inputs=[self._low, self._high, self._area, *offsets],
                  outputs=[self.drives[f].target_scale for f in faces])

    def parts(self) -> dict[str, str]:
        return {"drives:confining_areas": "servo targets sigma_3 x the faces' current areas (warpdem.lab.triaxial)"}


def _plan(scene, prism: TriaxialPrism) -> dict:
    """Step counts and the record interval (every world of a batch shares them)."""
    dt = float(scene.run.dt)
    shear_steps = int(round(prism.axial_strain * prism.height / prism.axial_speed / dt))
    every = max(1, shear_steps // prism.samples)
    fall, settle = schedule(scene, prism)
    return dict(dt=dt, every=every, settle_steps=int(math.ceil(round(settle / dt) / every)) * every,
                fall_steps=int(round(fall / dt)), shear_steps=int(math.ceil(shear_steps / every)) * every)


def _world_sample(scene, prism: TriaxialPrism, sample):
    """(positions, radii, velocities, spins, faces) of a world: the falling lattice (velocities and spins None;
    the faces around the footprint, the top platen above the lattice) or a prepared ``sample``."""
    if sample is not None:
        return (sample["positions"], sample["radii"], sample["velocities"], sample["angular_velocities"],
                dict(sample["faces"]))
    positions, radii = lattice_sample(scene, prism.width, prism.height, prism.fill, prism.seed)
    top = _platen_start(prism, positions, radii)
    return positions, radii, None, None, dict(x0=0.0, x1=prism.width, y0=0.0, y1=prism.width, bottom=0.0, top=top)


def _face_tools(prism: TriaxialPrism, faces: dict, sigma3: float, gains: tuple, plan: dict, *, loading: bool,
                world: int) -> tuple[dict, tuple]:
    """(face name -> tool, (low, high, nominal areas)) of one world: the six faces at ``faces`` (positions [m]);
    in the preparation (``loading`` False) the top platen under servo at sigma_3 w_x w_y, in the axial loading
    moving down at ``axial_speed``; the lateral walls under servo at sigma_3 h w (held until ``fall_time`` in the
    preparation)."""
    e = prism.width / 4.0 if prism.overhang is None else float(prism.overhang)
    x, y = (faces["x0"], faces["x1"]), (faces["y0"], faces["y1"])
    low, high = (x[0], y[0], faces["bottom"]), (x[1], y[1], faces["top"])
    h, wx, wy = high[2] - low[2], x[1] - x[0], y[1] - y[0]
    areas = (h * wy, h * wx, wx * wy)
    gain_platen, gain_wall = gains
    every = plan["every"]
    common = dict(integral_time=prism.servo_integral_time, max_speed=prism.servo_max_speed)
    span = ((x[0] - e, x[1] + e), (y[0] - e, y[1] + e))
    tools = {"bottom": Tool("bottom", *rectangle_mesh(*span, faces["bottom"]), BOX_MATERIAL, record_every=every,
                            world=world)}
    if loading:
        top_drive = StartDrive(velocity=(0.0, 0.0, -prism.axial_speed), start_step=0)
    else:
        top_drive = ServoDrive(axis=(0.0, 0.0, 1.0), target_force=sigma3 * areas[2], gain=gain_platen,
                               approach_speed=prism.approach_speed, **common)
    tools["top"] = DrivenTool("top", *rectangle_mesh(*span, faces["top"]), BOX_MATERIAL, record_every=every,
                              world=world, drive=top_drive)
    walls = prism_faces(x, y, (faces["bottom"] - e, faces["top"] + e), floor=False, overhang=e)
    for name, v, t in walls:
        if loading and prism.plane_strain and name[0] == "y":  # held where the preparation left it
            drive = StartDrive(velocity=(0.0, 0.0, 0.0), start_step=0)
        else:
            drive = ServoDrive(axis=_OUTWARD[name], target_force=sigma3 * areas[0 if name[0] == "x" else 1],
                               gain=gain_wall, start_step=0 if loading else plan["fall_steps"], **common)
        tools[name] = DrivenTool(name, v, t, BOX_MATERIAL, record_every=every, world=world, drive=drive)
    return tools, (low, high, areas)


def build_worlds(scene, tests: list, prism: TriaxialPrism = TriaxialPrism(), *, device=None, samples=None):
    """(sim, worlds, plan): the triaxial tests ``tests`` ((sigma_3 [Pa], lattice seed) each) as batched worlds of
    one simulation (warpdem.engine.model.ModelBuilder.begin_world), face j of every world one ToolGroup (with a
    DriveGroup where driven), then :class:`ConfiningAreas`. ``samples``: None (the preparation: falling lattices)
    or, per test, a prepared sample (the axial loading): positions, velocities, angular_velocities (N, 3)
    [m, m/s, rad/s], radii (N,) [m], faces (face name -> position [m]). worlds[k] = dict(tools, geometry, faces,
    radii)."""
    plan = _plan(scene, prism)
    builder, worlds = None, []
    for k, (sigma3, seed) in enumerate(tests):
        own = replace(prism, seed=int(seed))
        positions, radii, velocities, spins, faces = _world_sample(scene, own, None if samples is None else samples[k])
        if builder is None:
            builder = sample_builder(scene, None, radii, prism.wall_friction)
        else:
            builder.begin_world()
        builder.add_particles(positions, radii, scene.soil.name, velocities=velocities, angular_velocities=spins)
        gains = (prism.servo_alpha / (face_stiffness(scene, radii, prism.width, prism.width) * plan["dt"]),
                 prism.servo_alpha / (face_stiffness(scene, radii, prism.width, prism.height) * plan["dt"]))
        tools, geometry = _face_tools(prism, faces, sigma3, gains, plan, loading=samples is not None, world=k)
        worlds.append(dict(tools=tools, geometry=geometry, faces=faces, radii=radii))
    model = builder.finalize(device)
    interactions, drives = [], {}
    for face in ("bottom", "top", *LATERAL_FACES):
        group = ToolGroup([w["tools"][face] for w in worlds], name=face)
        interactions.append(group)
        if face != "bottom":
            drives[face] = DriveGroup(group)
            interactions.append(drives[face])
    interactions.append(ConfiningAreas(drives, [w["geometry"] for w in worlds]))
    sim = Simulation(model, dt=plan["dt"], contact=scene.contact, allow_large_dt=scene.run.allow_large_dt,
                     skin=scene.run.skin, interactions=interactions, check_interval=plan["every"] * 10)
    return sim, worlds, plan


def _prepared(sim, worlds) -> list[dict]:
    """Each world's state now as a prepared sample (see :func:`build_worlds`): the faces where they have moved."""
    x, v, w = sim.positions(), sim.velocities(), sim.angular_velocities()
    out = []
    for (a, n), world in zip(sim.model.world_ranges, worlds):
        faces = dict(world["faces"])
        for name in ("top", *LATERAL_FACES):
            off = world["tools"][name].offset()
            faces[name] += float(off[2] if name == "top" else off[0] if name[0] == "x" else off[1])
        out.append(dict(positions=x[a:a + n], velocities=v[a:a + n], angular_velocities=w[a:a + n],
                        radii=world["radii"], faces=faces))
    return out


def triaxial_tests(scene, confining_pressures, prism: TriaxialPrism = TriaxialPrism(), *, seeds=None,
                   device=None, samples=None, samples_cache=None) -> list[TriaxialResult]:
    """One triaxial test of ``scene``'s soil per confining pressure [Pa] (with each lattice seed of ``seeds``,
    default the prism's), all as batched worlds of one simulation a phase (each world as if it ran alone). The
    schedule (:func:`schedule`: the fall time from the lattice's top) is that of ``prism.seed`` for every test, so
    a test's numbers are those of the same test with the same ``prism`` alone, whatever the other tests' seeds.

    ``samples``: None (each test's sample prepared as the module docstring says), or per test a prepared sample
    (:func:`build_worlds`) to load at once (no preparation; e.g. a regular lattice with a known elastic answer).
    ``samples_cache``: a :class:`~warpdem.lab.sample.SampleCache` of prepared samples (with ``samples`` None). The
    preparation does not depend on the tested friction or rolling friction (nor on the cohesion with
    ``prep_cohesion`` False: :func:`~warpdem.lab.sample.preparation_scene`), so tests that differ only in those (a
    calibration's friction steps) share it: with every sample of the batch in the cache the axial loading starts at
    once (the results then hold the preparation's last row, the state the loading starts from, and the loading's
    rows; the loading and every measure are bitwise the same).

    Raises:
        TriaxialError: a confining pressure <= 0, a prism smaller than :data:`MIN_DIAMETERS` sphere diameters, a
            schedule value out of range.
    """
    pressures = check(scene, prism, confining_pressures)
    seeds = [prism.seed] * len(pressures) if seeds is None else [int(v) for v in seeds]
    if len(seeds) != len(pressures) or (samples is not None and len(samples) != len(pressures)):
        raise TriaxialError(f"{len(pressures)} confining pressures, {len(seeds)} seeds"
                            f"{'' if samples is None else f', {len(samples)} samples'}: give one of each a test")
    tests = list(zip(pressures, seeds))
    start = time.perf_counter()
    blocks = [[] for _ in tests]  # per test, its history rows phase by phase (_phase_rows)
    integrals = None  # per test, the lateral servos' integrals at the end of the preparation [N s]
    settled = [0] * len(tests)  # per test, the preparation's steps
    prep_steps = [0] * len(tests)  # per test, the steps its preparation took in this call
    if samples is None:
        prep_scene = scene if prism.prep_friction is None else preparation_scene(scene, prism)
        # the key holds the schedule the preparation runs (from prism.seed's lattice), not only the test's seed
        fall, settle = schedule(scene, prism)
        keys = [sample_key(prep_scene, replace(prism, seed=seed, fall_time=fall, settle_time=settle), sigma3, device)
                for sigma3, seed in tests]
        cached = [None if samples_cache is None else samples_cache.get(k) for k in keys]
        # a sample kept without its last row (by the code of 3ca7f7e-ee9a243, whose key may equal this one's when the
        # schedule was given) cannot start E and nu where a fresh one does: prepared again
        cached = [c if c is not None and "last_row" in c else None for c in cached]
        if all(c is not None for c in cached):
            samples = [{k: c[k] for k in _PREPARED} for c in cached]
            integrals = [c["integrals"] for c in cached]
            settled = [int(c["settle_steps"]) for c in cached]
            for k, c in enumerate(cached):  # the preparation's last row: the state the loading starts from
                blocks[k].append(c["last_row"])
        else:
            first, worlds1, plan = build_worlds(prep_scene, tests, prism, device=device)
            first.step(plan["settle_steps"])
            samples = _prepared(first, worlds1)
            integrals = [{name: w1["tools"][name]._drive(first, "integral").numpy().copy() for name in LATERAL_FACES}
                         for w1 in worlds1]
            settled = prep_steps = [first.state.step_count] * len(tests)
            for k, w1 in enumerate(worlds1):
                blocks[k].append(_phase_rows(first, w1, 0, False))
            if samples_cache is not None:
                for key, smp, integ, rows in zip(keys, samples, integrals, blocks):
                    last = {name: v[-1:] for name, v in rows[0].items()}
                    samples_cache.put(key, {**smp, "integrals": integ, "settle_steps": settled[0], "last_row": last})
    sim, worlds, plan = build_worlds(scene, tests, prism, device=device, samples=samples)
    for k, w2 in enumerate(worlds):
        if integrals is not None:  # the lateral servos' integrals carry over from the preparation
            for name in LATERAL_FACES:
                w2["tools"][name]._drive(sim, "integral").assign(integrals[k][name])
    sim.step(plan["shear_steps"])
    for k, w2 in enumerate(worlds):
        blocks[k].append(_phase_rows(sim, w2, settled[k], True))
    wall = time.perf_counter() - start
    return [_result(sigma3, rows, n, steps + sim.state.step_count, wall / len(tests), world["faces"], sim.dt,
                    bool(prism.plane_strain))
            for (sigma3, _), rows, (_, n), steps, world in zip(tests, blocks, sim.model.world_ranges, prep_steps,
                                                                worlds)]


_PREPARED = ("positions", "velocities", "angular_velocities", "radii", "faces")  # a prepared sample (build_worlds)


def _phase_rows(sim, world, step0: int, loading: bool) -> dict:
    """One world's history rows of one phase (a simulation ``sim`` whose first step is ``step0`` of the test; the
    axial loading or not): time [s], sigma_1 [Pa], the lateral walls' stresses (S, 4) [Pa], w_x, w_y, h [m], and
    whether each row is of the axial loading."""
    tools = world["tools"]
    low, high, _ = world["geometry"]
    offsets = {name: tools[name].offset_history() for name in ("top", *LATERAL_FACES)}
    wx, wy, h = prism_size(low, high, offsets)
    top, bottom = tools["top"].force_history(), tools["bottom"].force_history()
    lateral = []
    for name in LATERAL_FACES:
        force = tools[name].force_history()["force"] @ np.asarray(_OUTWARD[name])
        lateral.append(force / (h * (wy if name[0] == "x" else wx)))
    sigma1 = 0.5 * (top["force"][:, 2] - bottom["force"][:, 2]) / (wx * wy)
    return {"time": top["time"] + step0 * sim.dt, "sigma1": sigma1, "lateral": np.stack(lateral, axis=1), "wx": wx,
            "wy": wy, "h": h, "shearing": np.full(len(wx), loading)}


def _result(sigma3: float, blocks: list, particles: int, steps: int, wall_seconds: float, faces: dict, dt: float,
            plane_strain: bool) -> TriaxialResult:
    """The TriaxialResult of one world from its phases' rows (:func:`_phase_rows`, in order; a preparation from the
    cache is its last row), the faces at the start of the axial loading [m] and the time step [s]."""
    j = {k: np.concatenate([b[k] for b in blocks]) for k in blocks[0]}
    size = (faces["x1"] - faces["x0"], faces["y1"] - faces["y0"], faces["top"] - faces["bottom"])
    return TriaxialResult(confining_pressure=float(sigma3), time=j["time"], axial_stress=j["sigma1"],
                          lateral_stress=j["lateral"], width_x=j["wx"], width_y=j["wy"], height=j["h"],
                          shearing=j["shearing"].astype(bool), initial_size=size, particles=int(particles),
                          steps=int(steps), wall_seconds=wall_seconds, info=dict(dt=dt), plane_strain=plane_strain)
