"""A run described as a tree of parameters: soil, bin, bed, tools, contact law, bonds, run settings.

The same :class:`Scene` comes from a USD stage (:mod:`warpdem.scene.usd`) or from Python::

    scene = Scene(soil=Material("soil", density=2600.0, youngs_modulus=5e7, poisson_ratio=0.3))
    scene.tools.append(ToolSpec("blade", shape="flat_blade", geometry={"width": 0.05, ...}))
    set_parameter(scene, "tool.speed", 2.0)          # the first tool
    set_parameter(scene, "soil.rolling_friction", 0.05)
    get_parameter(scene, "run.dt")

Every leaf has a dotted path (:mod:`warpdem.scene.paths`: ``parameters`` lists them). ``tool`` is the first tool,
``tools.NAME`` (or ``tools[i]``) any tool, ``pairs.A_B`` a material pair; dictionaries
(``tool.geometry.rake_deg``) are walked by key. Frozen parts (:class:`Material`,
:class:`ContactLaw`) are replaced, never mutated, when a path below them is set.

:func:`warpdem.scene.validate.problems` checks every value and returns ``(path, message)`` pairs, so that a
scene file's loader can name the prim and attribute of each path: ranges, values implausible
for a soil bin (a unit mistake), time steps against the output interval, shape parameters,
and, once all of those pass, every tool's placement and travel against the bin
(:mod:`warpdem.scene.placement`). Units are SI
throughout (metres, kilograms, seconds; angles in degrees where the name says ``_deg``).
The bin's frame: x along travel, y across, z up, the bin's lower corner at the origin.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ..contact import registry
from ..contact.law import ContactLaw
from ..contact.materials import Material

__all__ = [
    "Scene", "BinSpec", "BedSpec", "ProfileSpec", "ToolSpec", "PairSpec", "BondSpec", "RunSpec", "Problem",
    "SceneError",
    "BED_KINDS", "BED_FILE_FORMATS", "SIZE_DISTRIBUTIONS", "TOOL_SHAPES", "DEPTH_REFERENCES", "MEASUREMENTS",
]

BED_KINDS = ("poured", "lattice", "file")
BED_FILE_FORMATS = ("auto", "text", "liggghts_data", "liggghts_dump")  # warpdem.scene.file_bed
SIZE_DISTRIBUTIONS = ("uniform",)
TOOL_SHAPES = ("flat_blade", "duck_foot_sweep", "mouldboard", "cutting_edge_wing", "mesh")
DEPTH_REFERENCES = ("bed", "path", "bed_top")  # what a tool's depth counts from: warpdem.scene.placement.tool_surfaces
MEASUREMENTS = ("forces", "displacement", "porosity")


@dataclass
class BinSpec:
    """The soil bin: an open-topped box with its lower corner at the origin.

    Attributes:
        length: Inner length along x, the direction of travel [m].
        width: Inner width along y [m].
        height: Wall height along z [m].
        open_start: No wall at x = 0 during the tool run (the bed still settles in the closed bin),
            so that a tool can start outside the bin and enter it from its x = 0 end.
    """

    length: float = 0.3
    width: float = 0.1
    height: float = 0.15
    open_start: bool = False


@dataclass
class BedSpec:
    """How the particle bed is made before the tools start.

    Attributes:
        kind: ``"poured"`` (spheres dropped from a loose lattice and settled; the count
            follows from target_porosity and fill_height), ``"lattice"`` (a jittered
            simple-cubic lattice up to fill_height, spacing from target_porosity) or ``"file"``
            (the spheres of ``file``, e.g. a lab's measured bed; :mod:`warpdem.scene.file_bed`).
            A file bed reads ``file``, ``file_format``, ``file_length_unit``, ``settle_time`` and
            ``settle_friction``; the generated kinds read the others (:meth:`fields_used`).
        fill_height: Height of the bed the count or spacing is computed for [m].
        radius_min, radius_max: Sphere radii [m].
        size_distribution: Distribution of radii in [radius_min, radius_max] (``"uniform"``).
        target_porosity: Porosity n = 1 - V_s/V [-] that sets the count (poured) or spacing (lattice);
            the porosity after settling is measured and reported.
        seed: Random seed of radii and jitter.
        settle_time: Time the bed settles under gravity before the tools start [s].
        settle_friction: Sliding friction of soil on soil while the bed settles [-] (None: the soil's own);
            lower packs denser. The tool run always uses the soil's own friction.
        porosity_tolerance: With a value (poured beds), the bed is settled again with other settling
            frictions until the porosity of its middle is within this of target_porosity [-]
            (warpdem.scene.build.settle_to_porosity); None: one settle, the porosity as it comes.
        file: The file of the spheres' centres and radii (kind ``"file"``): a path, relative to the current
            folder in Python; a scene read from USD holds the path resolved against its file's folder, and
            :func:`warpdem.scene.usd.save_scene` writes it absolute.
        file_format: How to read ``file``: one of BED_FILE_FORMATS (``"auto"``: by its content).
        file_length_unit: Unit of the file's lengths: ``"m"``, ``"cm"``, ``"mm"`` or ``"in"``.
    """

    kind: str = "poured"
    fill_height: float = 0.08
    radius_min: float = 0.004
    radius_max: float = 0.005
    size_distribution: str = "uniform"
    target_porosity: float = 0.45
    seed: int = 1
    settle_time: float = 0.3
    settle_friction: float | None = None
    porosity_tolerance: float | None = None
    file: str | None = None
    file_format: str = "auto"
    file_length_unit: str = "m"

    def fields_used(self) -> tuple[str, ...]:
        """The fields this kind of bed reads (the others are neither written to USD nor part of its repr)."""
        skip = _GENERATED_ONLY if self.kind == "file" else _FILE_ONLY
        return tuple(f.name for f in dataclasses.fields(self) if f.name not in skip)

    def __repr__(self) -> str:  # the fields used only, so that a generated bed's bed_key is as it was before file beds
        return f"BedSpec({', '.join(f'{name}={getattr(self, name)!r}' for name in self.fields_used())})"

    def mean_sphere_volume(self) -> float:
        """Mean sphere volume E[4/3 pi r^3] of the size distribution [m^3]."""
        a, b = self.radius_min, self.radius_max
        mean_r3 = a**3 if b <= a else (b**4 - a**4) / (4.0 * (b - a))  # uniform radii
        return 4.0 / 3.0 * math.pi * mean_r3

    def lattice_spacing(self) -> float:
        """Spacing [m] of a simple-cubic lattice whose porosity is target_porosity (kind 'lattice')."""
        return (self.mean_sphere_volume() / (1.0 - self.target_porosity)) ** (1.0 / 3.0)


_GENERATED_ONLY = ("fill_height", "radius_min", "radius_max", "size_distribution", "target_porosity", "seed",
                   "porosity_tolerance")
_FILE_ONLY = ("file", "file_format", "file_length_unit")


@dataclass
class ProfileSpec:
    """How the soil's properties change with depth below the settled bed's surface (a soil profile: a stronger
    subsoil under a loosened topsoil; :mod:`warpdem.scene.profile`). The bed settles as one soil, then each
    particle joins the layer of its centre's depth and the bed settles again in its layers for ``settle_time``;
    the layers, copies of the soil that differ in the values below, travel with their particles.

    Attributes:
        cohesion_gradient: Rise of the soil-soil cohesion energy density k with depth [J/m^3 per m = Pa/m]:
            k(z) = k_soil + cohesion_gradient min(z, depth_max) at depth z [m] below the surface (k_soil: the
            soil's own ``cohesion_energy_density``); needs an SJKR cohesion part. 0: no profile (a uniform soil).
        depth_max: Depth below which k stays at its value there [m] (a firm subsoil under the worked layer); None:
            k rises to the bin's floor.
        layer_thickness: Thickness of one layer [m]; None: the bed's largest sphere diameter. A contact between two
            layers takes the mean of their k (the linear profile's value at their mean depth).
        settle_time: Time the bed settles in its layers before the tools start [s]; None: half the bed's
            ``settle_time``.
    """

    cohesion_gradient: float = 0.0
    depth_max: float | None = None
    layer_thickness: float | None = None
    settle_time: float | None = None

    @property
    def active(self) -> bool:
        """Whether the soil's properties change with depth (else the scene's soil is uniform)."""
        return self.cohesion_gradient != 0.0


@dataclass
class ToolSpec:
    """A tool: a triangle mesh moved by prescription.

    The mesh (a parametric shape of :mod:`warpdem.interactions.tool_shapes`, or the given mesh) is
    placed so that its lowest point lies ``depth`` below the settled soil surface (``depth_from``), its
    foremost (largest x) point at x = ``start_x`` and its centre across the bin at the bin's
    centreline plus ``lateral_offset``; particles it overlaps there are removed before the run.

    Attributes:
        name: Name used in scene files, force tables and messages.
        shape: One of TOOL_SHAPES; ``"mesh"`` takes ``mesh_vertices``/``mesh_triangles``.
        geometry: Parameters of the parametric shape (lengths [m], angles [deg], e.g. ``rake_deg``).
        material: The tool's material.
        depth: Working depth: soil surface minus the tool's lowest point [m].
        depth_from: The soil surface the depth counts from, one of DEPTH_REFERENCES
            (warpdem.scene.placement.tool_surfaces): ``"bed"`` (default) the mean of the column tops over the
            whole bed, how the cross-code cases measure it; ``"path"`` the same over the tool's strip of the bed;
            ``"bed_top"`` the 99th percentile of the bed's particle tops (the rule before 2026-12-24: on a small
            bed a few particles' statistic, higher by up to a radius and noisier from bed to bed).
        start_x: x of the tool's leading point at t = 0 [m].
        lateral_offset: Offset of the tool's centre from the bin's centreline along y [m].
        speed: Travel speed [m/s].
        direction: Unit direction of travel [-].
        angular_velocity: Angular velocity about ``pivot`` [rad/s].
        pivot: Point the tool rotates about, at t = 0, relative to the placed tool's lowest
            leading point [m].
        record_every: Steps between force samples [-].
        mesh_vertices: (V, 3) vertices [m] for shape ``"mesh"`` (else None).
        mesh_triangles: (T, 3) int32 vertex indices for shape ``"mesh"`` (else None).
    """

    name: str = "tool"
    shape: str = "flat_blade"
    geometry: dict = field(default_factory=dict)
    material: Material | None = None
    depth: float = 0.05
    depth_from: str = "bed"
    start_x: float = 0.03
    lateral_offset: float = 0.0
    speed: float = 1.0
    direction: tuple = (1.0, 0.0, 0.0)
    angular_velocity: tuple = (0.0, 0.0, 0.0)
    pivot: tuple = (0.0, 0.0, 0.0)
    record_every: int = 10
    mesh_vertices: np.ndarray | None = None
    mesh_triangles: np.ndarray | None = None

    def __post_init__(self):
        if self.mesh_vertices is not None:  # float32, as USD stores points (so that scenes round-trip exactly)
            self.mesh_vertices = np.asarray(self.mesh_vertices, dtype=np.float32).reshape(-1, 3)
        if self.mesh_triangles is not None:
            self.mesh_triangles = np.asarray(self.mesh_triangles, dtype=np.int32).reshape(-1, 3)

    def __eq__(self, other):
        if not isinstance(other, ToolSpec):
            return NotImplemented
        for f in dataclasses.fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                if a is None or b is None or not np.array_equal(a, b):
                    return False
            elif a != b:
                return False
        return True


@dataclass
class PairSpec:
    """Friction, rolling friction and restitution of two unlike materials (never averaged).

    Attributes:
        a, b: Material names.
        friction: Sliding friction mu_s [-].
        rolling_friction: Rolling friction mu_r [-].
        restitution: Coefficient of restitution e [-].
        properties: Other pair properties that contact parts declare, by name (e.g.
            ``cohesion_energy_density`` [J/m^3]).
    """

    a: str
    b: str
    friction: float
    restitution: float
    rolling_friction: float = 0.0
    properties: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return f"{self.a}_{self.b}"

    def parameter_names(self) -> list[str]:
        """Scene parameter names: the fields but ``properties``, and every pair property a registered contact
        part declares beyond them (``pairs.<a>_<b>.cohesion_energy_density``)."""
        return [f.name for f in dataclasses.fields(self) if f.name != "properties"] + _extra_pair_properties()

    def __getattr__(self, name: str):
        if name.startswith("_") or name not in _extra_pair_properties():
            raise AttributeError(name)
        return self.properties.get(name, registry.pair_property(name).default)

    def with_parameter(self, key: str, value):
        if key in _extra_pair_properties():
            self.properties[key] = value
        else:
            setattr(self, key, value)
        return self


@dataclass
class BondSpec:
    """Parallel bonds (Potyondy & Cundall 2004, :mod:`warpdem.interactions.bonds`) between the bed's particles.

    They bond the pair (soil, soil), the one particle material of a scene (tools and walls
    are meshes and planes, which never bond). Bonds are made once, between every two
    particles whose surfaces are closer than ``bonding_gap``, at ``create_time`` into the
    tool run: 0 (the default) is after the bed has settled and the tools are placed (and
    the particles they overlap removed), before they move.

    Attributes:
        normal_stiffness: Normal stiffness per area S_n [Pa/m].
        shear_stiffness: Shear stiffness per area S_t [Pa/m].
        normal_strength: Mean tensile strength sigma_c [Pa].
        shear_strength: Mean shear strength tau_c [Pa].
        radius_multiplier: Bond radius R_B / min(R1, R2), lambda [-].
        bonding_gap: Largest surface gap of a bonded pair [m].
        normal_strength_spread: Standard deviation of sigma_c over the bonds [Pa] (0: all equal).
        shear_strength_spread: Standard deviation of tau_c over the bonds [Pa] (0: all equal).
        seed: Seed of the strength draws [-].
        create_time: When the bonds are made, from the start of the tool run [s].
    """

    normal_stiffness: float
    shear_stiffness: float
    normal_strength: float
    shear_strength: float
    radius_multiplier: float = 1.0
    bonding_gap: float = 0.0
    normal_strength_spread: float = 0.0
    shear_strength_spread: float = 0.0
    seed: int = 0
    create_time: float = 0.0


@dataclass
class RunSpec:
    """Time stepping and output.

    Attributes:
        dt: Time step [s].
        duration: Simulated time after settling, while the tools move [s].
        output_interval: Simulated time between result frames [s].
        frames_per_chunk: Frames held in memory and written as one file (one value clip) [-].
        gravity: Gravitational acceleration [m/s^2].
        measurements: What to measure, a subset of MEASUREMENTS: "forces" (forces.csv rows),
            "displacement" (the displacement primvar), "porosity" (before/after, in the report).
        allow_large_dt: Run even if dt is above 40 % of the critical time step.
        skin: Neighbour-list skin [m]: pairs within the sum of radii plus the skin are listed, and the lists
            are rebuilt once a particle has moved half of it (None: warpdem.engine.simulation.default_skin, 0.2 x
            the largest radius, 0.4 x in batched worlds). Results do not depend on it (every listed pair apart
            adds exactly zero); speed does: a larger skin rebuilds less often and lists more pairs (the CI blade:
            3 mm instead of 1 mm, a step 15 % and its 8 design runs 18 % faster on the CPU; case S, nearly
            contact-free, 18 % slower: tools/BENCHMARKS.md).
    """

    dt: float = 4e-5
    duration: float = 0.2
    output_interval: float = 0.01
    frames_per_chunk: int = 10
    gravity: tuple = (0.0, 0.0, -9.81)
    measurements: tuple = ("forces", "displacement", "porosity")
    allow_large_dt: bool = False
    skin: float | None = None

    @property
    def steps_per_frame(self) -> int:
        """Steps between frames (output_interval / dt, rounded) [-]."""
        return max(1, int(round(self.output_interval / self.dt)))

    @property
    def frame_count(self) -> int:
        """Frames after the initial one (duration / output_interval, rounded up) [-]."""
        return max(1, math.ceil(round(self.duration / (self.steps_per_frame * self.dt), 9)))

    @property
    def simulated_time(self) -> float:
        """Time the tool run simulates: frame_count x steps_per_frame x dt [s] (duration, rounded up to whole frames)."""
        return self.frame_count * self.steps_per_frame * self.dt


def _default_soil() -> Material:
    return Material("soil", density=2600.0, youngs_modulus=5e7, poisson_ratio=0.3, friction=0.5,
                    rolling_friction=0.05, restitution=0.3)


@dataclass
class Scene:
    """Everything a run needs (see the module docstring for paths and frames).

    Attributes:
        name: Name of the scene (used for output folders).
        description: What the scene is and where its values come from.
        soil: Material of the bed particles.
        wall: Material of the bin walls.
        bin, bed, profile, tools, pairs, contact, bonds, run: See their classes; ``bonds`` None = unbonded.
    """

    name: str = "scene"
    description: str = ""
    soil: Material = field(default_factory=_default_soil)
    wall: Material | None = None
    bin: BinSpec = field(default_factory=BinSpec)
    bed: BedSpec = field(default_factory=BedSpec)
    profile: ProfileSpec = field(default_factory=ProfileSpec)
    tools: list = field(default_factory=list)
    pairs: list = field(default_factory=list)
    contact: ContactLaw = field(default_factory=ContactLaw)
    bonds: BondSpec | None = None
    run: RunSpec = field(default_factory=RunSpec)

    @property
    def wall_material(self) -> Material:
        """The walls' material (the soil's when none is set)."""
        return self.wall if self.wall is not None else self.soil

    def materials(self) -> list[Material]:
        """Every distinct material: soil, walls, then the tools' (by name, first wins)."""
        out: dict[str, Material] = {}
        for m in [self.soil, self.wall_material] + [t.material for t in self.tools if t.material is not None]:
            out.setdefault(m.name, m)
        return list(out.values())


class SceneError(ValueError):
    """An invalid scene; ``problems`` lists every problem (each names where it is)."""

    def __init__(self, problems: list[str], source: str = "scene"):
        self.problems = list(problems)
        super().__init__(f"invalid {source} ({len(self.problems)} problem{'s' * (len(self.problems) != 1)}):\n  - "
                         + "\n  - ".join(self.problems))


@dataclass(frozen=True)
class Problem:
    """One invalid value: its dotted path in the scene and what is wrong."""

    path: str
    message: str


def _extra_pair_properties() -> list[str]:
    """Pair properties of the registered contact parts beyond a material's own fields."""
    own = {f.name for f in dataclasses.fields(Material)}
    return [p.name for p in registry.all_parts() for p in p.pair_properties if p.name not in own]
