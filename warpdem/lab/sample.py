"""What the lab tests share: the sample (a jittered lattice of the scene's soil spheres), the model builder of a
test (the soil, the box material, their pair), the faces of a box (one two-triangle tool each) and the default
servo stiffness of a face.

Used by the direct shear box (:mod:`warpdem.lab.shear_box`) and the triaxial prism (:mod:`warpdem.lab.triaxial`).
A tool contact takes the closest point of its mesh only, so every face of a box is its own mesh: a sphere in a
corner of one box-shaped mesh felt the nearest face and passed through the others (docs/lab.md).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..engine.model import ModelBuilder
from ..engine.packing import lattice_bed
from ..scene.file_bed import bed_radius_range

__all__ = ["LabSample", "BOX_MATERIAL", "PLATEN_MATERIAL", "servo_error", "servo_problem", "sample_builder", "lattice_sample", "face_stiffness",
           "rectangle_mesh", "prism_faces", "preparation_scene", "sample_key", "SampleCache"]

BOX_MATERIAL = "shear_box"  # the box's material in a lab test: the scene's wall material under this name
PLATEN_MATERIAL = "shear_box_platen"  # the shear box's lid and floor when their friction is their own (ShearBox)

_TWO_TRIANGLES = ((0, 1, 2), (0, 2, 3))


@dataclass(frozen=True)
class LabSample:
    """What the lab tests share: the sample's preparation, the servos' settings and the record (SI units); the
    tests' own dataclasses (ShearBox, TriaxialPrism) add their geometry and schedule and document these fields.

    Attributes:
        settle_time: Time of the fall and consolidation before the test proper [s].
        fill: Solid volume of the sample over the volume it is to fill [-] (sets the sphere count).
        servo_alpha: The default gains' G K_est dt [-] (K_est: :func:`face_stiffness`).
        servo_integral_time: Integral time T_i of the servos [s].
        servo_max_speed: Cap on a servo-driven face's speed [m/s].
        approach_speed: Speed of the loading face (lid, top platen) while it touches nothing [m/s].
        samples: Rows of the history over the test proper (the record interval is set from it).
        seed: Seed of the lattice jitter and radii.
        wall_friction: Friction between the soil and the faces [-] (0: frictionless; None: the scene's soil-wall
            values).
        prep_friction: Inter-particle friction during the preparation [-] (no rolling friction then; None: the
            tested friction throughout).
        prep_cohesion: Whether the preparation has the tested cohesion part (SJKR with its energy density) too.
            True, the default: the sample settles with its own attraction, and the hold does not shrink it (at
            3.12e6 J/m^3 it presses on the walls, at 6.24e6 it stands 0.7-1.0 mm off them after the preparation).
            Ignored with ``prep_friction`` None (the tested law throughout).
            False (the behaviour until 2026-12-24): the preparation does not depend on the cohesion and samples are
            shared between cohesion levels, but a sample given its cohesion only afterwards contracts under it:
            SJKR 6.24e6 J/m^3 pulled the 120 x 45 mm sample 2.3-2.5 mm off every wall and lowered the lid by 2.4 mm
            (3.12e6: 0.23-0.28 mm; CPU, docs/lab.md "2026-12-24: a sample given its cohesion afterwards shrinks").
        servo_error_limit: Largest servo error [-] (:func:`servo_error`) of a test that counts: a test whose servo
            did not hold its stress is not a test at that stress, and its row is refused
            (:func:`servo_problem`). 0.05 by default (the servo holds 2 % in the CI tests); a test that runs a
            deliberately short schedule to check plumbing, not physics, sets it higher.
    """

    settle_time: float = 0.2
    fill: float = 0.55
    servo_alpha: float = 0.4
    servo_integral_time: float = 2e-3
    servo_max_speed: float = 0.05
    approach_speed: float = 0.5
    samples: int = 40
    seed: int = 1
    wall_friction: float | None = 0.0
    prep_friction: float | None = 0.0
    prep_cohesion: bool = True
    servo_error_limit: float = 0.05


def servo_problem(error: float, limit: float, what: str = "normal stress") -> str | None:
    """Why a test whose servo error [-] exceeds ``limit`` [-] cannot be used (None when it can)."""
    if error <= limit:
        return None
    return (f"servo: the {what} was off its target by {100 * error:.1f} % during the test (limit "
            f"{100 * limit:g} %, lab.servo_error_limit): the sample was not consolidated when the test began or the "
            f"servo could not follow it; lengthen lab.settle_time or lower the speed")


def servo_error(measured: np.ndarray, target: float, testing: np.ndarray, start_up: float = 0.1,
                last: int | None = None) -> float:
    """Largest |measured / target - 1| [-] over the rows of the test proper (``testing``, bool per row) after the first
    ``start_up`` fraction of them (the servo's start-up) and up to row ``last`` (default: to the end; rows after it
    do not count); ``measured`` (S,) or (S, k) in the target's unit."""
    sel = np.flatnonzero(testing)
    sel = sel[int(math.ceil(start_up * len(sel))):]
    if last is not None:
        sel = sel[sel <= last]
    return float(np.abs(measured[sel] / target - 1.0).max()) if len(sel) else 0.0


def lattice_sample(scene, side: float, height: float, fill: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(positions (N, 3) [m], radii (N,) [m]): the scene's soil spheres (radii ``bed.radius_min``..``bed.radius_max``,
    a file bed's range) on a jittered lattice over the footprint [0, side]^2 [m], as many as fill a box of that
    footprint and ``height`` [m] to the solid fraction ``fill`` [-]; the lattice is taller (it falls)."""
    r0, r1 = bed_radius_range(scene.bed)
    nx = int(side // (2.1 * r1))
    spacing = side / nx
    mean_volume = 4.0 / 3.0 * math.pi * (r0 + r1) ** 3 / 8.0 * (1.0 + (r1 - r0) ** 2 / (r0 + r1) ** 2)
    count = fill * side ** 2 * height / mean_volume
    nz = max(2, int(math.ceil(count / nx ** 2)))
    return lattice_bed((nx, nx, nz), spacing, r0, r1, seed=seed)


def sample_builder(scene, positions, radii, wall_friction: float | None = None,
                   platen_friction: float | None = None) -> ModelBuilder:
    """The scene's soil, the box material (:data:`BOX_MATERIAL`: a copy of the scene's wall material), the
    soil-box pair, gravity and the sample (no bin walls, no tools; no particles if ``positions`` is None).

    The soil-box pair takes the scene's soil-wall values (its pair entry, or the soil's own where the walls
    are of soil); with ``wall_friction`` [-] given, the box is that rough (0: frictionless), with no rolling
    friction and no adhesion (cohesion energy density 0) against the soil. With ``platen_friction`` [-] given, a
    second material, :data:`PLATEN_MATERIAL` (the shear box's lid and floor), is that rough on the same terms.
    """
    builder = ModelBuilder(gravity=scene.run.gravity)
    soil, wall = scene.soil, scene.wall_material
    builder.add_material(soil)
    builder.add_material(dataclasses.replace(wall, name=BOX_MATERIAL))
    pair = next((p for p in scene.pairs if {p.a, p.b} == {soil.name, wall.name} and soil.name != wall.name), None)
    if pair is not None:
        values = dict(friction=pair.friction, restitution=pair.restitution, rolling_friction=pair.rolling_friction,
                      **pair.properties)
    else:  # walls of soil, or of a material that agrees with it (the scene's validation checked that)
        values = dict(friction=soil.friction, restitution=soil.restitution, rolling_friction=soil.rolling_friction,
                      **dict(soil.properties))
    if wall_friction is not None:
        values.update(friction=float(wall_friction), rolling_friction=0.0)
        if "cohesion_energy_density" in values or "cohesion_energy_density" in dict(soil.properties):
            values["cohesion_energy_density"] = 0.0
    builder.set_pair(soil.name, BOX_MATERIAL, **values)
    if platen_friction is not None:
        builder.add_material(dataclasses.replace(wall, name=PLATEN_MATERIAL))
        platen = dict(values, friction=float(platen_friction), rolling_friction=0.0)
        if "cohesion_energy_density" in platen:
            platen["cohesion_energy_density"] = 0.0
        builder.set_pair(soil.name, PLATEN_MATERIAL, **platen)
    if positions is not None:
        builder.add_particles(positions, radii, soil.name)
    return builder


def face_stiffness(scene, radii, width: float, height: float) -> float:
    """Stiffness [N/m] of a face of ``width`` x ``height`` [m] on the sample, the default servo gain's K_est:
    k_n times the spheres against the face, (width / mean diameter) (height / mean diameter).

    k_n is the soil's ``normal_stiffness`` (linear law) or, for Hertz, 2 E* sqrt(R delta) at an overlap of 1 % of
    the mean radius (docs/lab.md, "The servo": not an upper bound of the loaded sample's stiffness).
    """
    soil = scene.soil
    r = float(np.mean(radii))
    if scene.contact.normal == "linear":
        k = float(soil.normal_stiffness)
    else:
        e_star = soil.youngs_modulus / (2.0 * (1.0 - soil.poisson_ratio ** 2))
        k = 2.0 * e_star * math.sqrt(r * 0.01 * r)
    return k * ((width / (2.0 * r)) * (height / (2.0 * r)))


def rectangle_mesh(x: tuple, y: tuple, z: float) -> tuple[np.ndarray, np.ndarray]:
    """The rectangle [x0, x1] x [y0, y1] at height z [m] (a lid or a platen), two triangles."""
    (xa, xb), (ya, yb) = (float(v) for v in x), (float(v) for v in y)
    v = np.array([(xa, ya, z), (xb, ya, z), (xb, yb, z), (xa, yb, z)], dtype=np.float64)
    return v, np.array(_TWO_TRIANGLES, dtype=np.int32)


def prism_faces(x: tuple, y: tuple, z: tuple, *, floor: bool, overhang: float = 0.0) -> list[tuple[str, np.ndarray,
                                                                                                    np.ndarray]]:
    """The four side walls of the box [x0, x1] x [y0, y1] [m] from z0 to z1 [m] (and the floor at z0 if ``floor``),
    each its own two-triangle mesh: (name, vertices (4, 3) [m], triangles (2, 3)); names y0, y1, x0, x1, floor.

    Each wall (and the floor) reaches ``overhang`` [m] past the box's edges in its own plane, so that walls that
    move (a triaxial prism's, under servo) still close the corners between them.
    """
    (x0, x1), (y0, y1) = (float(v) for v in x), (float(v) for v in y)
    z0, z1 = (float(v) for v in z)
    e = float(overhang)
    xa, xb, ya, yb = x0 - e, x1 + e, y0 - e, y1 + e
    quads = {
        "y0": [(xa, y0, z0), (xb, y0, z0), (xb, y0, z1), (xa, y0, z1)],
        "y1": [(xa, y1, z0), (xa, y1, z1), (xb, y1, z1), (xb, y1, z0)],
        "x0": [(x0, ya, z0), (x0, ya, z1), (x0, yb, z1), (x0, yb, z0)],
        "x1": [(x1, ya, z0), (x1, yb, z0), (x1, yb, z1), (x1, ya, z1)],
    }
    if floor:
        quads["floor"] = [(xa, ya, z0), (xa, yb, z0), (xb, yb, z0), (xb, ya, z0)]
    triangles = np.array(_TWO_TRIANGLES, dtype=np.int32)
    return [(name, np.array(q, dtype=np.float64), triangles) for name, q in quads.items()]


def preparation_scene(scene, box: LabSample):
    """The scene of a sample's preparation (fall and consolidation under the lid): the inter-particle friction
    ``box.prep_friction`` and no rolling friction, so that the prepared packing does not depend on the friction a
    test or a calibration varies (bonds are made after packing); the scene's cohesion part with
    ``box.prep_cohesion`` (the default), none without (the packing then independent of the cohesion too)."""
    from ..sweep.plan import scene_for

    if box.prep_cohesion:
        return scene_for(scene, {"soil.friction": float(box.prep_friction), "soil.rolling_friction": 0.0})
    prep = scene_for(scene, {"soil.friction": float(box.prep_friction), "soil.rolling_friction": 0.0,
                             "contact.cohesion": "none"})
    # the cohesion energy densities are unused without the part: left out, so that they do not enter sample_key
    unused = "cohesion_energy_density"
    prep.soil = dataclasses.replace(prep.soil, properties={k: v for k, v in dict(prep.soil.properties).items()
                                                           if k != unused})
    for pair in prep.pairs:
        pair.properties.pop(unused, None)
    return prep


def sample_key(prep_scene, box: LabSample, normal_stress: float, device) -> str:
    """A digest of everything a prepared sample depends on: the preparation scene (its USD text), the test's
    geometry and schedule (a ShearBox, a TriaxialPrism, with its seed), the load [Pa] and the device (a GPU
    and the CPU round differently)."""
    import hashlib

    from ..scene.usd import scene_text

    import warp as wp

    name = str(wp.get_device(device)) if device is not None else str(wp.get_device())
    if getattr(box, "max_displacement", None) is not None:  # how far the shear goes does not shape the sample
        box = dataclasses.replace(box, max_displacement=None)
    text = repr((scene_text(prep_scene), box, float(normal_stress), name))
    return hashlib.sha256(text.encode()).hexdigest()[:32]


class SampleCache:
    """Prepared samples by :func:`sample_key`: in memory, and in ``folder`` (.npz, written whole)
    when one is given, so that worker processes and later runs share them. A sample is a dict of arrays, numbers
    and one level of dicts of those (a prism's face positions): kept as they are, read back as they were (a
    number as a Python float or int)."""

    def __init__(self, folder=None):
        from pathlib import Path

        self.folder = None if folder is None else Path(folder)
        self._memory: dict = {}

    def get(self, key: str):
        if key in self._memory:
            return self._memory[key]
        if self.folder is not None:
            path = self.folder / f"{key}.npz"
            if path.exists():
                with np.load(path) as f:
                    sample: dict = {}
                    for name in f.files:
                        value = f[name]
                        value = value.item() if value.ndim == 0 else value
                        outer, _, inner = name.partition(_NESTED)
                        if inner:
                            sample.setdefault(outer, {})[inner] = value
                        else:
                            sample[name] = value
                self._memory[key] = sample
                return sample
        return None

    def put(self, key: str, sample: dict) -> None:
        self._memory[key] = sample
        if self.folder is not None:
            from ..scene.files import atomic_save_npz

            flat = {}
            for name, value in sample.items():
                if isinstance(value, dict):
                    flat.update({f"{name}{_NESTED}{k}": np.asarray(v) for k, v in value.items()})
                else:
                    flat[name] = np.asarray(value)
            self.folder.mkdir(parents=True, exist_ok=True)
            atomic_save_npz(self.folder / f"{key}.npz", flat)


_NESTED = "__"  # a nested dict's entries in a sample file: "<outer>__<inner>"
