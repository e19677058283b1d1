"""Direct shear box: a square box of two halves, a servo-controlled lid at constant normal stress.

::

    from warpdem.lab import ShearBox, shear_test
    from warpdem.scene.usd import load_scene
    scene = load_scene("scenes/lab_shear_ci.usda")
    result = shear_test(scene, normal_stress=50e3)          # one load [Pa]
    result.peak_shear_stress, result.curve()                 # [Pa], the tau-displacement curve

Set-up (docs/lab.md): the box of side ``side`` [m] is two open halves of height
``half_height`` [m] (triangle-mesh tools of the scene's wall material): the lower half
(floor and four sides, z in [0, H]) and the upper half (four sides, z in [H, top]). The sample
is a loose lattice of the scene's soil spheres (radii ``bed.radius_min``..``bed.radius_max``, a file bed's range)
that falls under gravity while the lid (a square of side ``side``, scene wall material)
comes down under :class:`~warpdem.lab.servo.ServoDrive` to the target normal force
sigma_n side^2; from ``settle_time`` [s] on, the lower half moves along +x at ``shear_speed``
[m/s] (a :class:`~warpdem.lab.servo.StartDrive`) while the upper half is held and the lid keeps
the normal force. The shear force is the x force of the particles on the held upper half and
the lid; the shear stress is that over the nominal area side^2 (no area correction).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..engine.simulation import Simulation
from ..interactions.tool import Tool
from .sample import (BOX_MATERIAL, PLATEN_MATERIAL, LabSample, SampleCache, face_stiffness, lattice_sample, preparation_scene,
                     prism_faces, rectangle_mesh, sample_builder, sample_key, servo_error)
from .servo import DrivenTool, ServoDrive, StartDrive

__all__ = ["ShearBox", "ShearResult", "shape_problem", "shear_test", "shear_tests", "build_worlds", "box_faces", "BoxHalf", "lid_mesh", "sample_builder",
           "BOX_MATERIAL"]


def box_faces(side: float, z0: float, z1: float, *, floor: bool) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The four side walls of a square box [0, side]^2 from z0 to z1 [m] (and the floor at z0 if ``floor``),
    each its own two-triangle mesh: (name, vertices (4, 3) [m], triangles (2, 3)) (warpdem.lab.sample.prism_faces).

    One mesh per face, because a tool contact takes the closest point of its mesh only: a sphere in a
    corner of one box-shaped mesh would feel the nearest face and pass through the other two (it did:
    a corner sphere of the moving lower half gained 17 m/s and ended 1.5 radii deep in the walls).
    """
    return prism_faces((0.0, side), (0.0, side), (z0, z1), floor=floor)


class BoxHalf:
    """The faces of one half of the box (one tool each) seen as one body: their summed force history and,
    for the driven lower half, its translation (every face has the same drive, so the same offsets)."""

    def __init__(self, tools: list):
        self.tools = list(tools)

    def force_history(self) -> dict[str, np.ndarray]:
        """"time" (S,) [s] and "force" (S, 3) [N]: the particles' force on all the faces (Tool.force_history)."""
        histories = [t.force_history() for t in self.tools]
        return {"time": histories[0]["time"], "force": np.sum([h["force"] for h in histories], axis=0)}

    def offset_history(self) -> np.ndarray:
        """(S, 3) translation of the half [m] at the end of each history block (DrivenTool.offset_history)."""
        return self.tools[0].offset_history()


def lid_mesh(side: float, z: float) -> tuple[np.ndarray, np.ndarray]:
    """A square [0, side]^2 at height z [m], two triangles."""
    return rectangle_mesh((0.0, side), (0.0, side), z)


@dataclass(frozen=True)
class ShearBox(LabSample):
    """Geometry and schedule of the direct shear test (SI units); the sample's and servos' fields are
    :class:`~warpdem.lab.sample.LabSample`'s, with these meanings here.

    Attributes:
        side: Inner side of the square box [m].
        half_height: Height of each half [m]; the shear plane is at z = half_height.
        shear_speed: Speed of the lower half along +x [m/s]. The default 0.02 m/s keeps the CI sample
            quasi-static: inertial number I = (v / 10 d) d sqrt(rho / sigma) = 6e-4 < 1e-3 for d = 5.5 mm,
            rho = 3000 kg/m^3, sigma = 30 kPa (a shear band of about ten diameters). At 0.05 m/s (I = 1.6e-3,
            the default until 2026-12-21) the peak stresses were 25-45 % higher and the lid force jumped
            above 2 % of its target when force chains collapsed.
        displacement: Shear displacement of the run [m]; where a test's shear stress is still rising there
            (:attr:`ShearResult.still_rising`) the shear goes on, a quarter of it at a time, up to
            ``max_displacement``: the laboratory's strength is the largest force of a curve that has levelled
            off (seed 000, docs/lab.md), and a curve still rising gives only a lower bound of it.
        max_displacement: The longest shear [m]; None: :data:`MAX_DISPLACEMENT_FACTOR` x ``displacement``;
            equal to ``displacement``: never longer. A test still rising at it is flagged (``still_rising``).
        settle_time: Time of the fall and consolidation under the lid before shearing [s]; None: the box's
            height 2 half_height times :data:`SETTLE_TIME_PER_HEIGHT` (0.2 s for the default 30 mm). Both parts grow
            with the height: the lid's descent at ``approach_speed`` and the compaction it then drives at
            ``servo_max_speed``. With a fixed 0.2 s a box of twice the height was still being compacted when the
            shear began (the lid at 18 of 80 kPa; servo error 37 %).
        fill: Solid volume of the sample over the volume of both halves [-] (sets the sphere count).
        servo_gain: Lid gain G [m/(s N)]; None: G = servo_alpha / (k_n n_lid dt) (docs/lab.md).
        servo_alpha: The default gain's G K_est dt [-]: 0.4 (at 1.5, the default until 2026-12-21, the lid
            oscillated: K_est underestimates the loaded sample's stiffness; docs/lab.md, "The servo").
        gap: Vertical gap between the halves [m] (None: the largest sphere radius, too narrow for a
            sphere to pass); the lower half's walls end at half_height - gap/2, the upper's start at
            half_height + gap/2.
        servo_integral_time: Integral time T_i of the lid servo [s] (docs/lab.md).
        servo_max_speed: Cap on the lid speed [m/s].
        approach_speed: Lid speed [m/s] while it touches nothing (the descent onto the sample).
        samples: Rows of the history over the shear (the record interval is set from it).
        seed: Seed of the lattice jitter and radii.
        wall_friction: Friction between the soil and the box (both halves and the lid) [-]; 0, the default,
            is a frictionless box, as DEM shear boxes usually are: the lid's force then reaches the shear
            plane without the part the walls carry by friction (Janssen), the normal stress that the
            Mohr-Coulomb fit takes. None: the scene's soil-wall values.
        platen_friction: Friction between the soil and the lid and the lower half's floor [-]; None, the default:
            theirs is ``wall_friction``. A laboratory box's platens are grooved or porous stones that carry shear
            into the sample; with a frictionless lid the upper half's trailing wall alone holds the upper soil, and
            the box's phi then follows its shape: linear soil of friction 0.5 (GPU, 2026-12-22, docs/lab.md) gave
            37.3 deg in a 120 x 120 x 45 mm box, 29.0 in 120 x 120 x 30 mm and 19.9 in 160 x 160 x 30 mm.
        prep_friction: Inter-particle friction [-] while the sample falls and consolidates under the lid
            (no rolling friction then); the test's own values take over at the start of the shear. 0, the
            default, gives a dense sample whatever the tested friction, as laboratory samples are prepared to
            a density; None: the test's own friction throughout (the higher it is, the looser the sample:
            at friction 1.05 the CI box gave phi 14 deg, no more than at 0.5).
        hold_time: With ``prep_friction`` set: the time the tested contact law acts on the prepared sample under
            the lid, the lower half at rest, before the shear [s] (rounded up to whole history blocks), so that
            the sample re-settles with its own law first: switched on at the shear's start, SJKR cohesion of
            4.7e6 J/m^3 contracted the CI sample by 1.25 mm and the lid's stress fell to 7 of 40 kPa for 10 ms
            (servo errors of 35-50 %); 0 shears at once (the behaviour until 2026-12-22).
    """

    side: float = 0.04
    half_height: float = 0.015
    shear_speed: float = 0.02
    displacement: float = 0.003
    gap: float | None = None
    servo_gain: float | None = None
    hold_time: float = 0.05
    settle_time: float | None = None
    platen_friction: float | None = None
    max_displacement: float | None = None


# A shear whose stress is still rising at lab.displacement goes on in steps of this fraction of it, up to
# MAX_DISPLACEMENT_FACTOR times it by default (ShearBox.max_displacement). Why (CPU, 2026-12-24, docs/lab.md
# "2026-12-24: a sample given its cohesion afterwards shrinks"): in the 80 mm calibration 26 of 72 tests had their
# largest stress in the last 5 % of 6 mm (peak_at_end), in the 120 x 45 mm box 7 of 8.
EXTENSION_FRACTION = 0.25
MAX_DISPLACEMENT_FACTOR = 2.0
RISING_TAIL_FRACTION = 0.1  # still_rising: the mean of this last fraction of the shear against the largest before


def schedule_problem(box: "ShearBox") -> str | None:
    """Why ``box``'s shear schedule cannot be run as asked (None when it can): a longest shear below the shear."""
    if box.max_displacement is not None and box.max_displacement < box.displacement:
        return (f"lab.max_displacement {box.max_displacement:g} m is below lab.displacement {box.displacement:g} m: "
                f"the longest shear must be at least the shear (or leave it out: {MAX_DISPLACEMENT_FACTOR:g} x)")
    return None


def max_shear_displacement(box: "ShearBox") -> float:
    """The longest shear of ``box`` [m] (:attr:`ShearBox.max_displacement`), never below its displacement."""
    limit = MAX_DISPLACEMENT_FACTOR * box.displacement if box.max_displacement is None else box.max_displacement
    return max(float(limit), float(box.displacement))


# The box's side over its height 2 half_height [-] beyond which its phi follows its shape, not the soil's
# (linear soil of friction 0.5, 2 seeds x 4 stresses each, GPU, 2026-12-22, docs/lab.md "The box's shape"): with a
# frictionless lid and floor, 4.9 deg below rough platens at 2.67 (80 mm), 7.6 at 4 and 12.4 at 5.3 (120, 160 mm);
# with platens of friction 1.0, 36.6 deg at 4 against 37.8 at 2.67 (120 mm), and 32.3 at 5.3 (160 mm).
SMOOTH_PLATEN_SHAPE_LIMIT = 2.0
ROUGH_PLATEN_SHAPE_LIMIT = 4.0


def shape_problem(box: ShearBox) -> str | None:
    """Why ``box`` is too flat to measure its soil's strength (None when it is not): a box wider than
    :data:`SMOOTH_PLATEN_SHAPE_LIMIT` times its height with a frictionless lid and floor, or than
    :data:`ROUGH_PLATEN_SHAPE_LIMIT` times with rough ones. A frictionless lid carries no shear, so the upper half's
    trailing wall alone holds the upper soil; in a flat box that wall gives way before the shear plane does."""
    height = 2.0 * box.half_height
    ratio = box.side / height
    platen = box.wall_friction if box.platen_friction is None else box.platen_friction
    smooth = platen is not None and float(platen) == 0.0
    limit = SMOOTH_PLATEN_SHAPE_LIMIT if smooth else ROUGH_PLATEN_SHAPE_LIMIT
    if ratio <= limit + 1e-9:
        return None
    if smooth:
        return (f"lab.side {box.side:g} m is {ratio:.2f} x the box's height 2 lab.half_height = {height:g} m, beyond "
                f"{limit:g} for a frictionless lid and floor: the upper half's wall alone holds the upper soil and phi "
                f"comes out low (7.6 deg at 4, 12.4 deg at 5.3, docs/lab.md); set lab.half_height >= "
                f"{box.side / (2 * limit):g} m, or lab.platen_friction (e.g. 1.0, grooved platens) with lab.half_height "
                f">= {box.side / (2 * ROUGH_PLATEN_SHAPE_LIMIT):g} m")
    return (f"lab.side {box.side:g} m is {ratio:.2f} x the box's height 2 lab.half_height = {height:g} m, beyond {limit:g} "
            f"even with rough platens (phi 5 deg low at 5.3, docs/lab.md); set lab.half_height >= "
            f"{box.side / (2 * limit):g} m")


SETTLE_TIME_PER_HEIGHT = 0.2 / 0.03  # the default settle time over the box's height [s/m]
PEAK_END_FRACTION = 0.05  # a peak within this last fraction of the shear displacement is at the end (peak_at_end)


def settle_time(box: ShearBox) -> float:
    """The preparation's time [s]: ``box.settle_time``, or the default from the box's height (ShearBox)."""
    return float(box.settle_time) if box.settle_time is not None else SETTLE_TIME_PER_HEIGHT * 2.0 * box.half_height


@dataclass
class ShearResult:
    """One shear test: the histories and the peak (SI units)."""

    normal_stress: float          # target sigma_n [Pa]
    area: float                   # nominal area [m^2]
    time: np.ndarray              # end of each history block [s]
    displacement: np.ndarray      # shear displacement of the lower half [m]
    shear_stress: np.ndarray      # tau = F_x(upper half + lid) / area [Pa]
    lid_force: np.ndarray         # normal force of the particles on the lid [N]
    lid_height: np.ndarray        # lid height [m]
    shearing: np.ndarray          # bool: rows after the shear started
    particles: int
    steps: int
    wall_seconds: float
    info: dict = field(default_factory=dict)

    @property
    def measured_normal_stress(self) -> np.ndarray:
        """Lid force over the nominal area [Pa], per history row."""
        return self.lid_force / self.area

    @property
    def peak_shear_stress(self) -> float:
        """Largest shear stress over the shear [Pa] (history rows are block means)."""
        return float(self.shear_stress[self.shearing].max())

    @property
    def peak_displacement(self) -> float:
        sel = np.flatnonzero(self.shearing)
        return float(self.displacement[sel[np.argmax(self.shear_stress[sel])]])

    @property
    def peak_at_end(self) -> bool:
        """True when the largest shear stress lies in the last :data:`PEAK_END_FRACTION` of the shear: the stress
        was still rising (or had just levelled off) when the test ended, so the "peak" is a lower bound of the
        strength, not a peak; a longer ``displacement`` tells which."""
        d = self.displacement[self.shearing]
        return bool(self.peak_displacement >= (1.0 - PEAK_END_FRACTION) * float(d[-1]))

    @property
    def sheared(self) -> float:
        """Shear displacement of the lower half at the end of the test [m] (longer than the box's displacement
        where the stress was still rising there)."""
        return float(self.displacement[self.shearing][-1])

    @property
    def still_rising(self) -> bool:
        """True when the shear stress was still climbing at the end: the mean over the last
        :data:`RISING_TAIL_FRACTION` of the displacement exceeds the largest stress before it. A curve that has
        levelled off (its largest block somewhere before, the last ones scattering about it) is not rising;
        the shear then measured its strength, else a lower bound of it."""
        d = self.displacement[self.shearing]
        tau = self.shear_stress[self.shearing]
        if len(d) < 2:
            return False
        late = d >= (1.0 - RISING_TAIL_FRACTION) * float(d[-1])
        if late.all() or not late.any():
            return False
        return bool(tau[late].mean() > tau[~late].max())

    def normal_stress_error(self, start_up: float = 0.1) -> float:
        """Largest |sigma_measured / sigma_target - 1| over the shear after the first ``start_up`` of its rows [-]."""
        return servo_error(self.measured_normal_stress, self.normal_stress, self.shearing, start_up)

    def peak_normal_stress_error(self, start_up: float = 0.1) -> float:
        """:meth:`normal_stress_error` up to the row of the peak shear stress [-]: whether the strength was measured
        at the normal stress asked for. What the sample does after its peak (a slip that the servo follows a row
        late) does not change the peak: a test is refused by this error, its whole-test error kept beside it."""
        sel = np.flatnonzero(self.shearing)
        peak_row = int(sel[np.argmax(self.shear_stress[sel])])
        return servo_error(self.measured_normal_stress, self.normal_stress, self.shearing, start_up, last=peak_row)

    def curve(self) -> dict:
        """The shear part of the run: displacement [m], shear stress [Pa], normal stress [Pa], lid height [m]."""
        s = self.shearing
        return {"displacement [m]": self.displacement[s], "shear_stress [Pa]": self.shear_stress[s],
                "normal_stress [Pa]": self.measured_normal_stress[s], "lid_height [m]": self.lid_height[s]}


def _sample(scene, box: ShearBox):
    """Lattice of the soil spheres over the box footprint, tall enough for ``fill`` of both halves."""
    return lattice_sample(scene, box.side, 2.0 * box.half_height, box.fill, box.seed)


def _sample_state(scene, box: ShearBox, sample):
    """(positions, radii, velocities, spins, top, lid height) of a test's sample: the falling lattice of ``box``
    (velocities and spins None) or the prepared ``sample`` (see :func:`build`)."""
    if sample is None:
        positions, radii = _sample(scene, box)
        top = max(2.0 * box.half_height, float((positions[:, 2] + radii).max())) + 0.2 * float(radii.max())
        return positions, radii, None, None, top, top
    return (sample["positions"], sample["radii"], sample["velocities"], sample["angular_velocities"], sample["top"],
            sample["lid"])


def _hold_steps(box: ShearBox, dt: float, record_every: int) -> int:
    """Steps of ``box.hold_time`` [s], rounded up to whole history blocks of ``record_every`` steps."""
    return int(math.ceil(int(round(box.hold_time / dt)) / record_every)) * record_every


def build(scene, normal_stress: float, box: ShearBox = ShearBox(), *, device=None, sample=None):
    """(sim, lower, upper, lid, plan): the shear test of ``scene``'s materials at ``normal_stress`` [Pa];
    lower and upper are :class:`BoxHalf` (a tool per face), lid a DrivenTool under the servo.

    ``sample``: None (the lattice, falling; the lower half starts at ``settle_time``), or a prepared sample
    to shear at once: a dict of ``positions``, ``velocities``, ``angular_velocities`` (N, 3) [m, m/s,
    rad/s], ``radii`` (N,) [m], ``top`` (the upper half's top) and ``lid`` (the lid's height) [m].
    """
    problem = shape_problem(box)
    if problem:
        raise ValueError(problem)
    positions, radii, velocities, spins, top, lid_z = _sample_state(scene, box, sample)
    gap = float(radii.max()) if box.gap is None else float(box.gap)
    builder = sample_builder(scene, None, radii, box.wall_friction, box.platen_friction)
    builder.add_particles(positions, radii, scene.soil.name, velocities=velocities, angular_velocities=spins)
    model = builder.finalize(device)
    dt = float(scene.run.dt)
    area = box.side ** 2
    settle_steps = int(round(settle_time(box) / dt))
    shear_steps = int(round(box.displacement / box.shear_speed / dt))
    record_every = max(1, shear_steps // box.samples)
    gain = box.servo_gain
    if gain is None:
        gain = box.servo_alpha / (_lid_stiffness(scene, box, radii) * dt)
    hold = _hold_steps(box, dt, record_every)
    start = settle_steps if sample is None else hold
    lower, upper, lid = _box_tools(box, gap, top, lid_z, normal_stress * area, gain, record_every, start)
    sim = Simulation(model, dt=dt, contact=scene.contact, allow_large_dt=scene.run.allow_large_dt,
                     skin=scene.run.skin, interactions=[*lower.tools, *upper.tools, lid], check_interval=record_every * 10)
    plan = dict(settle_steps=settle_steps, shear_steps=shear_steps, record_every=record_every, area=area,
                gain=gain, top=top, lid=lid_z, gap=gap, radii=radii, hold_steps=hold)
    return sim, lower, upper, lid, plan


def _box_tools(box: ShearBox, gap: float, top: float, lid_z: float, target_force: float, gain: float,
               record_every: int, start_step: int, world: int | None = None):
    """(lower BoxHalf, upper BoxHalf, lid DrivenTool) of one test: the lower half's faces driven along +x from
    ``start_step``, the upper half's at rest up to ``top`` [m], the lid at ``lid_z`` [m] under the servo at
    ``target_force`` [N] with ``gain`` [m/(s N)]; ``world``: the batched world they act on (None: alone)."""
    wall = BOX_MATERIAL
    platen = BOX_MATERIAL if box.platen_friction is None else PLATEN_MATERIAL
    lower = BoxHalf([DrivenTool(f"lower_{face}", v, t, platen if face == "floor" else wall,
                                record_every=record_every, world=world,
                                drive=StartDrive(velocity=(box.shear_speed, 0.0, 0.0), start_step=start_step))
                     for face, v, t in box_faces(box.side, 0.0, box.half_height - 0.5 * gap, floor=True)])
    upper = BoxHalf([Tool(f"upper_{face}", v, t, wall, record_every=record_every, world=world)
                     for face, v, t in box_faces(box.side, box.half_height + 0.5 * gap, top, floor=False)])
    lid = DrivenTool("lid", *lid_mesh(box.side, lid_z), platen, record_every=record_every, world=world,
                     drive=ServoDrive(axis=(0, 0, 1), target_force=target_force, gain=gain,
                                      max_speed=box.servo_max_speed,
                                      integral_time=box.servo_integral_time, approach_speed=box.approach_speed))
    return lower, upper, lid


def _lid_stiffness(scene, box: ShearBox, radii) -> float:
    """Stiffness [N/m] of the lid on the sample used by the default gain (warpdem.lab.sample.face_stiffness)."""
    return face_stiffness(scene, radii, box.side, box.side)


def shear_test(scene, normal_stress: float, box: ShearBox = ShearBox(), *, device=None, progress=None) -> ShearResult:
    """Run one direct shear test of ``scene``'s soil at the normal stress [Pa]; returns the histories.

    With ``box.prep_friction`` set (the default), the sample falls and is consolidated under the lid with
    that inter-particle friction and no rolling friction; then the test's own contact law takes over for
    the shear: a new simulation from the consolidated state (positions, velocities, spins, the lid's height
    and its servo's integral; the contacts' tangential springs start from zero). With None, one simulation
    with the test's contact law throughout (its friction then also sets how loose the sample packs).
    """
    import time as _time

    start = _time.perf_counter()
    if box.prep_friction is None:
        sim, lower, upper, lid, plan = build(scene, normal_stress, box, device=device)
        every = plan["record_every"]
        sim.step(int(math.ceil((plan["settle_steps"] + plan["shear_steps"]) / every)) * every)
        phases = [(sim, lower, upper, lid, 0, plan["top"])]
    else:
        prep = preparation_scene(scene, box)
        first, lower1, upper1, lid1, plan = build(prep, normal_stress, box, device=device)
        every = plan["record_every"]
        settle = int(math.ceil(plan["settle_steps"] / every)) * every
        first.step(settle)
        sample = dict(positions=first.positions(), velocities=first.velocities(),
                      angular_velocities=first.angular_velocities(), radii=plan["radii"], top=plan["top"],
                      lid=plan["lid"] + float(lid1.offset()[2]))
        sim, lower, upper, lid, _ = build(scene, normal_stress, box, device=device, sample=sample)
        key = f"tool/{lid.name}/drive_integral"
        sim.state.extra[key].assign(first.state.extra[key])
        sim.step(plan["hold_steps"] + int(math.ceil(plan["shear_steps"] / every)) * every)
        phases = [(first, lower1, upper1, lid1, 0, plan["top"]), (sim, lower, upper, lid, settle, sample["lid"])]
    drop, results = _shear_on(sim, box, plan, lambda: [_result(normal_stress, plan, phases, sim.model.particle_count)])
    return _cut(results[0], drop[0], every, _time.perf_counter() - start)


def _shear_on(sim, box: ShearBox, plan: dict, results_of) -> tuple[list[int], list]:
    """Shear on past ``box.displacement`` while a test's stress is still rising (:attr:`ShearResult.still_rising`),
    in steps of :data:`EXTENSION_FRACTION` of its shear (whole history blocks), the last step ending at
    :func:`max_shear_displacement` (rounded up to a whole block); ``sim`` has run the shear's first
    ``plan["shear_steps"]`` (rounded up to whole history blocks) and ``results_of()`` gives every test's ShearResult
    so far. Returns (per test the number of history rows recorded after its own stop, for :func:`_cut`; the
    results at the last check, which hold those rows): a test
    stops at the first check where it is no longer rising, whatever the others do, and the checks fall at the
    same steps however many tests share the simulation, so each batched world keeps the result it has alone."""
    every = plan["record_every"]
    base = int(math.ceil(plan["shear_steps"] / every)) * every
    chunk = max(every, int(math.ceil(EXTENSION_FRACTION * base / every)) * every)
    longest = int(math.ceil(max_shear_displacement(box) / box.shear_speed / sim.dt / every)) * every
    done = base
    results = results_of()
    stop = [None] * len(results)
    while True:
        for k, r in enumerate(results):
            if stop[k] is None and (done >= longest or not r.still_rising):
                stop[k] = done
        if all(v is not None for v in stop):
            return [(done - v) // every for v in stop], results
        more = min(chunk, longest - done)
        sim.step(more)
        done += more
        results = results_of()


def _cut(result: ShearResult, drop: int, record_every: int, wall_seconds: float) -> ShearResult:
    """``result`` without its last ``drop`` history rows (those recorded after its own stop, :func:`_shear_on`),
    with its share of the wall time [s]."""
    import dataclasses

    drop = int(drop)
    if drop <= 0:
        return dataclasses.replace(result, wall_seconds=wall_seconds)
    n = len(result.time) - drop
    info = dict(result.info)
    info["lower_force_x"] = info["lower_force_x"][:n]
    return dataclasses.replace(result, time=result.time[:n], displacement=result.displacement[:n],
                               shear_stress=result.shear_stress[:n], lid_force=result.lid_force[:n],
                               lid_height=result.lid_height[:n], shearing=result.shearing[:n],
                               steps=result.steps - drop * record_every, wall_seconds=wall_seconds, info=info)


def _result(normal_stress: float, plan: dict, phases: list, particles: int, wall_seconds: float = 0.0) -> ShearResult:
    """The ShearResult of one test from its phases: (sim, lower, upper, lid, first step, lid height [m])."""
    area = plan["area"]
    parts = {k: [] for k in ("time", "shear", "lid_force", "lid_height", "displacement", "lower_x", "shearing")}
    for s, lo, up, li, step0, lid_z in phases:
        h_up, h_lid = up.force_history(), li.force_history()
        t = h_up["time"] + step0 * s.dt
        parts["time"].append(t)
        parts["shear"].append((h_up["force"][:, 0] + h_lid["force"][:, 0]) / area)
        parts["lid_force"].append(h_lid["force"][:, 2])
        parts["lid_height"].append(lid_z + li.offset_history()[:, 2])
        parts["displacement"].append(lo.offset_history()[:, 0])
        parts["lower_x"].append(lo.force_history()["force"][:, 0])
        if len(phases) == 1 and step0 == 0:  # one simulation throughout: the lower half starts at settle_steps
            parts["shearing"].append(t > plan["settle_steps"] * s.dt + 1e-12)
        elif step0 == 0:  # the preparation
            parts["shearing"].append(np.zeros(len(t), dtype=bool))
        else:  # the tested law on the prepared sample: the hold, then the shear
            parts["shearing"].append(h_up["time"] > plan["hold_steps"] * s.dt + 1e-12)
    joined = {k: np.concatenate(v) for k, v in parts.items()}
    sim = phases[-1][0]
    return ShearResult(normal_stress=float(normal_stress), area=area, time=joined["time"],
                       displacement=joined["displacement"], shear_stress=joined["shear"],
                       lid_force=joined["lid_force"], lid_height=joined["lid_height"], shearing=joined["shearing"],
                       particles=particles, steps=int(sum(p[0].state.step_count for p in phases)),
                       wall_seconds=wall_seconds, info=dict(gain=plan["gain"], dt=sim.dt, lower_force_x=joined["lower_x"]))


def build_worlds(scene, tests: list, box: ShearBox = ShearBox(), *, device=None, samples=None):
    """(sim, [(lower, upper, lid, plan)]): the shear tests ``tests`` ((normal stress [Pa], lattice seed) each) as
    batched worlds of one simulation (warpdem.engine.model.ModelBuilder.begin_world): face j of every test's
    box is one ToolGroup (with a DriveGroup where it is driven), so a step is one set of launches for all.
    Each world is bitwise the test :func:`build` makes alone (tests/test_lab.py). ``samples``: None or, per
    test, a prepared sample as :func:`build`'s ``sample``."""
    import dataclasses

    from ..interactions.tool_group import ToolGroup
    from .servo import DriveGroup

    dt = float(scene.run.dt)
    problem = shape_problem(box)
    if problem:
        raise ValueError(problem)
    area = box.side ** 2
    settle_steps = int(round(settle_time(box) / dt))
    shear_steps = int(round(box.displacement / box.shear_speed / dt))
    record_every = max(1, shear_steps // box.samples)
    builder = None
    worlds = []
    for k, (normal_stress, seed) in enumerate(tests):
        own = dataclasses.replace(box, seed=int(seed))
        sample = None if samples is None else samples[k]
        positions, radii, velocities, spins, top, lid_z = _sample_state(scene, own, sample)
        if builder is None:
            builder = sample_builder(scene, None, radii, box.wall_friction, box.platen_friction)
        else:
            builder.begin_world()
        builder.add_particles(positions, radii, scene.soil.name, velocities=velocities, angular_velocities=spins)
        gap = float(radii.max()) if box.gap is None else float(box.gap)
        gain = box.servo_gain if box.servo_gain is not None else box.servo_alpha / (_lid_stiffness(scene, box, radii) * dt)
        hold = _hold_steps(box, dt, record_every)
        lower, upper, lid = _box_tools(box, gap, top, lid_z, normal_stress * area, gain, record_every,
                                       settle_steps if sample is None else hold, world=k)
        worlds.append((lower, upper, lid, dict(settle_steps=settle_steps, shear_steps=shear_steps,
                                               record_every=record_every, area=area, gain=gain, top=top, lid=lid_z,
                                               gap=gap, radii=radii, hold_steps=hold)))
    model = builder.finalize(device)
    interactions = []
    slots = [[w[0].tools[j] for w in worlds] for j in range(len(worlds[0][0].tools))]
    slots += [[w[1].tools[j] for w in worlds] for j in range(len(worlds[0][1].tools))]
    slots += [[w[2] for w in worlds]]
    for tools in slots:
        group = ToolGroup(tools, name=tools[0].name)
        interactions.append(group)
        if isinstance(tools[0], DrivenTool):
            interactions.append(DriveGroup(group))
    sim = Simulation(model, dt=dt, contact=scene.contact, allow_large_dt=scene.run.allow_large_dt,
                     skin=scene.run.skin, interactions=interactions, check_interval=record_every * 10)
    return sim, worlds


def prepare_samples(prep_scene, tests: list, box: ShearBox, device=None) -> tuple:
    """The preparation phase of :func:`shear_tests` (a box whose ``prep_friction`` is set): the tests ((normal
    stress [Pa], seed), ...) of ``prep_scene`` settled under their lids as batched worlds, to whole history blocks.
    Returns (the simulation, its worlds, per test the prepared sample that :func:`build_worlds` loads)."""
    first, worlds1 = build_worlds(prep_scene, tests, box, device=device)
    plan = worlds1[0][3]
    every = plan["record_every"]
    settle = int(math.ceil(plan["settle_steps"] / every)) * every
    first.step(settle)
    x, v, w = first.positions(), first.velocities(), first.angular_velocities()
    samples = []
    for (a, n), (_, _, lid1, p) in zip(first.model.world_ranges, worlds1):
        sl = slice(a, a + n)
        samples.append(dict(positions=x[sl], velocities=v[sl], angular_velocities=w[sl], radii=p["radii"],
                            top=p["top"], lid=p["lid"] + float(lid1.offset()[2]),
                            lid_integral=lid1._drive(first, "integral").numpy().copy(), settle_steps=settle))
    return first, worlds1, samples


def shear_tests(scene, normal_stresses, box: ShearBox = ShearBox(), *, seeds=None, device=None,
                samples_cache: "SampleCache | None" = None) -> list[ShearResult]:
    """:func:`shear_test` at each normal stress [Pa] (with each lattice seed of ``seeds``, default the box's), all
    as batched worlds of one simulation (each phase); the results are bitwise those of the tests run alone.
    On a GPU a test alone is launch-bound (tools/BENCHMARKS.md, "Virtual lab"): a batch costs about as much.

    ``samples_cache``: a :class:`SampleCache` of prepared samples. The preparation does not depend on the
    tested friction or rolling friction (nor on the cohesion with ``prep_cohesion`` False:
    :func:`preparation_scene`), so tests that differ only in those (a calibration's friction steps) share it: with
    every sample of the batch in the cache the batch shears at once (its results then hold the shear rows only; the
    shear is bitwise the same).
    """
    import dataclasses
    import time as _time

    stresses = [float(v) for v in normal_stresses]
    seeds = [box.seed] * len(stresses) if seeds is None else [int(v) for v in seeds]
    if len(seeds) != len(stresses):
        raise ValueError(f"{len(stresses)} normal stresses and {len(seeds)} seeds: give one seed a test")
    tests = list(zip(stresses, seeds))
    start = _time.perf_counter()
    if box.prep_friction is None:
        sim, worlds = build_worlds(scene, tests, box, device=device)
        plan = worlds[0][3]
        every = plan["record_every"]
        sim.step(int(math.ceil((plan["settle_steps"] + plan["shear_steps"]) / every)) * every)
        phases = [[(sim, lo, up, li, 0, p["top"])] for lo, up, li, p in worlds]
    else:
        prep = preparation_scene(scene, box)
        keys = [sample_key(prep, dataclasses.replace(box, seed=seed), sigma, device) for sigma, seed in tests]
        samples = [None if samples_cache is None else samples_cache.get(k) for k in keys]
        prepared = None
        if any(smp is None for smp in samples):
            first, worlds1, samples = prepare_samples(prep, tests, box, device)
            prepared = (first, worlds1)
            if samples_cache is not None:
                for k, smp in zip(keys, samples):
                    samples_cache.put(k, smp)
        sim, worlds = build_worlds(scene, tests, box, device=device, samples=samples)
        plan = worlds[0][3]
        every = plan["record_every"]
        settle = int(samples[0]["settle_steps"])
        for (_, _, lid2, _), smp in zip(worlds, samples):  # the lid servos' integrals carry over
            lid2._drive(sim, "integral").assign(smp["lid_integral"])
        sim.step(plan["hold_steps"] + int(math.ceil(plan["shear_steps"] / every)) * every)
        if prepared is not None:
            first, worlds1 = prepared
            phases = [[(first, lo1, up1, li1, 0, p1["top"]), (sim, lo, up, li, settle, smp["lid"])]
                      for (lo1, up1, li1, p1), (lo, up, li, _), smp in zip(worlds1, worlds, samples)]
        else:  # the preparation came from the cache: the shear alone (its rows are all shearing)
            phases = [[(sim, lo, up, li, settle, smp["lid"])] for (lo, up, li, _), smp in zip(worlds, samples)]
    ranges = sim.model.world_ranges
    drop, results = _shear_on(sim, box, plan, lambda: [_result(sigma, world[3], ph, n) for (sigma, _), world, ph, (_, n)
                                                       in zip(tests, worlds, phases, ranges)])
    share = (_time.perf_counter() - start) / len(tests)
    return [_cut(r, rows, every, share) for r, rows in zip(results, drop)]


