"""From a :class:`~warpdem.scene.Scene` to a run: the bed (placed, then settled), the model, the tools.

::

    bed = make_bed(scene, device="cpu", cache_dir="out/default")   # settled once, cached by its inputs
    sim, tools, bed = build_simulation(scene, bed, device="cpu")
    bonds = bonds_of(sim)                                           # the Bonds interaction, or None

A bed is placed (poured, lattice) or read from its file (kind ``"file"``, :mod:`warpdem.scene.file_bed`),
then settles in a run of its own (bin walls, gravity, the scene's contact law) for
``bed.settle_time`` (0: used as placed); the tool run then starts from the settled positions and velocities
(contact history starts afresh). Tools are placed on the settled soil surface
(:func:`~warpdem.scene.placement.tool_surfaces` by each tool's ``depth_from``; by default the mean of the column tops
over the bed): their lowest point ``depth`` below it. With ``scene.bonds``, the bonds are made once the tools are
placed, before they move (or at ``bonds.create_time`` into the tool run, on the device).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from pathlib import Path

import numpy as np

from .files import atomic_save_npz
from ..engine.model import ModelBuilder
from ..engine.packing import lattice_bed
from ..measure.soil import bed_surface
from .file_bed import bed_radius_range, bed_spheres
from .placement import placed_mesh, placement_problems, tool_surfaces
from .profile import add_profile_materials, particle_materials, run_layers
from .tree import PairSpec, Scene, SceneError, ToolSpec
from .validate import validate

__all__ = ["Bed", "bed_placement", "bed_parameters", "bed_key", "bed_file", "bed_control_volume", "bed_report",
           "bed_middle_porosity", "make_bed", "placed_bed", "settle_to_porosity", "model_builder", "build_simulation",
           "tool_mesh", "make_tool", "bed_surface", "make_bonds", "bond_parameters", "bonds_of"]


@dataclasses.dataclass
class Bed:
    """A particle bed: centres [m] (N, 3), radii [m] (N,), velocities [m/s] and angular velocities [rad/s] (N, 3)."""

    positions: np.ndarray
    radii: np.ndarray
    velocities: np.ndarray
    angular_velocities: np.ndarray
    settled_for: float = 0.0  # [s]
    surface: float = 0.0  # height of the settled bed's top [m] (bed_surface), kept when particles are carved out
    layers: np.ndarray | None = None  # (N,) each particle's profile layer (warpdem.scene.profile); None: uniform soil

    def without(self, remove: np.ndarray) -> "Bed":
        """The bed less the particles where ``remove`` (N,) is true."""
        keep = ~np.asarray(remove, dtype=bool)
        return Bed(self.positions[keep], self.radii[keep], self.velocities[keep], self.angular_velocities[keep],
                   self.settled_for, self.surface, None if self.layers is None else self.layers[keep])


def bed_placement(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Initial centres (N, 3) [m] and radii (N,) [m] of the bed, before settling (a file bed's: its file's)."""
    bed, b = scene.bed, scene.bin
    if bed.kind == "file":
        spheres = bed_spheres(bed)
        return spheres.positions.copy(), spheres.radii.copy()
    if bed.kind == "lattice":
        spacing = bed.lattice_spacing()
        counts = (int(b.length // spacing), int(b.width // spacing), max(1, int(bed.fill_height // spacing)))
        count = None
    else:
        spacing = 2.0 * bed.radius_max * 1.1  # loose: the pour settles it
        count = int(round((1.0 - bed.target_porosity) * b.length * b.width * bed.fill_height / bed.mean_sphere_volume()))
        nx, ny = int(b.length // spacing), int(b.width // spacing)
        counts = (nx, ny, max(1, math.ceil(count / max(nx * ny, 1))))
    if min(counts) < 1:
        raise SceneError([f"bin.width: the bin ({b.length} x {b.width} m) is narrower than one particle spacing "
                          f"({spacing:.4g} m)"])
    origin = ((b.length - counts[0] * spacing) / 2.0, (b.width - counts[1] * spacing) / 2.0, 0.0)
    positions, radii = lattice_bed(counts, spacing, bed.radius_min, bed.radius_max, seed=bed.seed, origin=origin)
    if count is not None:  # the lowest layers first (lattice order is x fastest, z slowest)
        positions, radii = positions[:count], radii[:count]
    return positions, radii


def model_builder(scene: Scene, positions, radii, *, velocities=None, angular_velocities=None,
                  open_start: bool = False, layers=None) -> ModelBuilder:
    """A ModelBuilder with the scene's materials, pairs, gravity, bin walls and the given particles.

    ``open_start``: leave out the wall at x = 0 (``bin.open_start``, for the tool run). ``layers``: each particle's
    layer of the soil profile (``Bed.layers``, :mod:`warpdem.scene.profile`), None: the soil's own material. A scene
    with a profile always has its layers' materials and pairs (so that a check of the pair table sees them).
    """
    builder = ModelBuilder(gravity=scene.run.gravity)
    for m in scene.materials():
        builder.add_material(m)
    for pair in scene.pairs:
        builder.set_pair(pair.a, pair.b, friction=pair.friction, restitution=pair.restitution,
                         rolling_friction=pair.rolling_friction, **pair.properties)
    if scene.profile.active:
        add_profile_materials(builder, scene)
    builder.add_particles(positions, radii, particle_materials(scene, layers), velocities=velocities,
                          angular_velocities=angular_velocities)
    top = max(scene.bin.height, float((positions[:, 2] + radii).max()) + 1e-9)  # a pour may start above the walls
    wall = scene.wall_material.name
    if not open_start:
        builder.add_box_walls((0.0, 0.0, 0.0), (scene.bin.length, scene.bin.width, top), wall, open_top=True)
        return builder
    b = scene.bin  # planes of the box less x = 0 (and the top)
    for point, normal, name in (((b.length, 0, 0), (-1, 0, 0), "x_max"), ((0, 0, 0), (0, 1, 0), "y_min"),
                                ((0, b.width, 0), (0, -1, 0), "y_max"), ((0, 0, 0), (0, 0, 1), "z_min")):
        builder.add_wall(point, normal, wall, name=name)
    return builder


def bed_parameters(scene: Scene) -> tuple:
    """Everything the settled bed depends on: the bed spec, the bin (its walls as they are while settling),
    the soil, the walls' material and the (soil, wall) pair, the contact law, dt, gravity and the dt guard.
    Tools, their materials and pairs, bonds (made after settling) and the tool run's settings are not in it.
    A file bed is named by its file's content (sha256), not its path: an edited file is another bed, a moved one
    the same."""
    soil, wall = scene.soil.name, scene.wall_material.name
    pairs = tuple(p for p in scene.pairs if {p.a, p.b} == {soil, wall})
    bed = scene.bed
    if bed.kind == "file":
        bed = dataclasses.replace(bed, file=f"sha256:{bed_spheres(bed).digest}")
    out = (bed, dataclasses.replace(scene.bin, open_start=False), scene.soil, scene.wall_material, pairs,
           scene.contact, scene.run.dt, tuple(scene.run.gravity), scene.run.allow_large_dt)
    return out + (scene.profile,) if scene.profile.active else out  # (a uniform soil's key as before profiles)


def bed_key(scene: Scene) -> str:
    """A digest of :func:`bed_parameters`: two scenes with the same key settle the same bed."""
    return hashlib.sha256(repr(bed_parameters(scene)).encode()).hexdigest()[:16]


def bed_file(scene: Scene, cache_dir) -> Path:
    """Where :func:`make_bed` caches the scene's settled bed in ``cache_dir``."""
    return Path(cache_dir) / f"bed-{bed_key(scene)}.npz"


def make_bed(scene: Scene, *, device=None, cache_dir=None, progress=None) -> Bed:
    """The settled bed of a scene; with ``cache_dir`` it is saved there and reused while its inputs are the same.

    With ``bed.porosity_tolerance`` (poured beds) the bed is settled again with other settling
    frictions (:func:`settle_to_porosity`) until the porosity of its middle
    (:func:`bed_control_volume`) is within the tolerance of ``bed.target_porosity``.
    ``progress(sim, steps_done, steps_total)`` is called while settling.
    """
    validate(scene)
    cache = bed_file(scene, cache_dir) if cache_dir is not None else None
    if cache is not None and cache.exists():
        with np.load(cache) as data:
            return Bed(*(data[k] for k in ("positions", "radii", "velocities", "angular_velocities")),
                       settled_for=float(data["settled_for"]), surface=float(data["surface"]),
                       layers=data["layers"] if "layers" in data.files else None)
    if scene.profile.active:  # the uniform soil's bed (cached as such), then settled again in its layers
        uniform = make_bed(dataclasses.replace(scene, profile=type(scene.profile)()), device=device,
                           cache_dir=cache_dir, progress=progress)
        bed = _settle_in_layers(scene, uniform, device=device, progress=progress)
        if cache is not None:
            cache.parent.mkdir(parents=True, exist_ok=True)
            atomic_save_npz(cache, {**{k: v for k, v in dataclasses.asdict(bed).items() if v is not None},
                                    "settled_for": np.float64(bed.settled_for), "surface": np.float64(bed.surface)})
        return bed
    positions, radii = bed_placement(scene)
    steps = int(round(scene.bed.settle_time / scene.run.dt))
    if scene.bed.porosity_tolerance is not None and scene.bed.kind == "poured" and steps > 0:
        bed, _ = settle_to_porosity(scene, device=device, progress=progress)
    else:
        bed = _settle(scene, positions, radii, scene.bed.settle_friction, device=device, progress=progress)
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        atomic_save_npz(cache, {**{k: v for k, v in dataclasses.asdict(bed).items() if v is not None},
                                "settled_for": np.float64(bed.settled_for),
                                "surface": np.float64(bed.surface)})
    return bed


def _settling_scene(scene: Scene, friction: float) -> Scene:
    """The scene the bed settles in with the soil's sliding friction replaced by ``friction`` (soil on soil;
    walls of the soil's own material too); walls of another material keep their (soil, wall) pair."""
    soil = dataclasses.replace(scene.soil, friction=float(friction))
    out = dataclasses.replace(scene, soil=soil, tools=[], bonds=None)
    if scene.wall is None or scene.wall.name == scene.soil.name:
        out.wall = None
        out.pairs = []
        return out
    wall = scene.wall_material
    pairs = [p for p in scene.pairs if {p.a, p.b} == {soil.name, wall.name}]
    if not pairs:  # alike before: the pair keeps what both had
        pairs = [PairSpec(soil.name, wall.name, friction=scene.soil.friction, restitution=scene.soil.restitution,
                          rolling_friction=scene.soil.rolling_friction)]
    out.pairs = pairs
    return out


def _settle(scene: Scene, positions, radii, friction, *, device=None, progress=None) -> Bed:
    """The bed placed at ``positions`` settled for ``bed.settle_time`` (with the settling ``friction``, None:
    the soil's own)."""
    from ..engine.simulation import Simulation

    steps = int(round(scene.bed.settle_time / scene.run.dt))
    if steps <= 0:
        return placed_bed(positions, radii)
    settling = scene if friction is None else _settling_scene(scene, friction)
    model = model_builder(settling, positions, radii).finalize(device)
    sim = Simulation(model, dt=scene.run.dt, contact=scene.contact, allow_large_dt=scene.run.allow_large_dt,
                     skin=scene.run.skin)
    sim.step(steps, progress=None if progress is None else (lambda s, done: progress(s, done, steps)))
    settled = sim.positions()
    return Bed(settled, model.host["radius"].copy(), sim.velocities(), sim.angular_velocities(),
               settled_for=steps * scene.run.dt, surface=bed_surface(settled, model.host["radius"]))


def _settle_in_layers(scene: Scene, uniform: Bed, *, device=None, progress=None) -> Bed:
    """``uniform`` (the bed settled as one soil) with each particle in its depth's layer of the soil profile
    (:func:`warpdem.scene.profile.particle_layers` below :func:`~warpdem.scene.profile.layer_surface`), settled again
    for ``profile.settle_time`` with the layers' values, so that the tool run starts from a bed at rest in its profile
    (switched on at rest, the attraction pulls the contacts to their new equilibrium and past it)."""
    from ..engine.simulation import Simulation
    from .profile import layer_surface, particle_layers, profile_settle_time

    layers = particle_layers(scene, uniform.positions,
                             layer_surface(scene, uniform.positions, uniform.radii, uniform.surface))
    steps = int(round(profile_settle_time(scene) / scene.run.dt))
    settling = dataclasses.replace(scene, tools=[], bonds=None)
    model = model_builder(settling, uniform.positions, uniform.radii, velocities=uniform.velocities,
                          angular_velocities=uniform.angular_velocities, layers=layers).finalize(device)
    sim = Simulation(model, dt=scene.run.dt, contact=scene.contact, allow_large_dt=scene.run.allow_large_dt,
                     skin=scene.run.skin)
    sim.step(steps, progress=None if progress is None else (lambda s, done: progress(s, done, steps)))
    settled = sim.positions()
    return Bed(settled, model.host["radius"].copy(), sim.velocities(), sim.angular_velocities(),
               settled_for=uniform.settled_for + steps * scene.run.dt,
               surface=bed_surface(settled, model.host["radius"]), layers=layers)


def placed_bed(positions, radii) -> Bed:
    """A bed at rest as placed: centres (N, 3) [m] and radii (N,) [m] as float32, as the model holds them."""
    zeros = np.zeros((len(positions), 3), dtype=np.float32)
    return Bed(np.asarray(positions, dtype=np.float32), np.asarray(radii, dtype=np.float32), zeros, zeros.copy(),
               surface=bed_surface(positions, radii))


SETTLE_FRICTION_MAX = 1.5  # [-] the loosest pour tried by settle_to_porosity
SETTLE_TRIES = 8


def bed_middle_porosity(scene: Scene, bed: Bed) -> float:
    """Porosity [-] of the bed's middle (:func:`bed_control_volume`)."""
    from ..measure.soil import porosity

    lower, upper = bed_control_volume(scene, bed.surface)
    return porosity(bed.positions, bed.radii, lower, upper, resolution=0.25 * float(bed.radii.min()))


def settle_to_porosity(scene: Scene, *, device=None, progress=None) -> tuple[Bed, list]:
    """A poured bed whose middle has ``bed.target_porosity`` within ``bed.porosity_tolerance``.

    The pour is settled with a settling friction mu_s (soil on soil, for the settling only; the
    tool run uses the soil's own): frictionless spheres pack densest (n about 0.37 for 4-5 mm
    spheres), rough ones loosest (about 0.46 at mu_s = 1). Starting from ``bed.settle_friction``
    (or the soil's friction), mu_s is found by bisection between 0 and SETTLE_FRICTION_MAX,
    each try a settle of its own. Returns the bed and the tries [(mu_s, n)]; raises SceneError when
    the target is outside what the two ends reach, or is not met in SETTLE_TRIES settles.
    """
    target, tolerance = scene.bed.target_porosity, scene.bed.porosity_tolerance
    positions, radii = bed_placement(scene)
    tries = []

    def attempt(mu):
        bed = _settle(scene, positions, radii, mu, device=device, progress=progress)
        n = bed_middle_porosity(scene, bed)
        tries.append((float(mu), float(n)))
        return bed, n

    mu = scene.bed.settle_friction if scene.bed.settle_friction is not None else scene.soil.friction
    bed, n = attempt(mu)
    if abs(n - target) <= tolerance:
        return bed, tries
    lo, hi = (0.0, mu) if n > target else (mu, SETTLE_FRICTION_MAX)
    end_bed, end_n = attempt(lo if n > target else hi)
    if abs(end_n - target) <= tolerance:
        return end_bed, tries
    if (n > target) == (end_n > target):
        reach = sorted(v for _, v in tries)
        raise SceneError([f"bed.target_porosity: {target} is out of reach of a poured bed of these spheres "
                          f"(settling friction 0 to {SETTLE_FRICTION_MAX} gives {reach[0]:.3f} to {reach[-1]:.3f}; "
                          "rolling friction or another size distribution moves the range)"])
    while len(tries) < SETTLE_TRIES:
        mid = 0.5 * (lo + hi)
        bed, n = attempt(mid)
        if abs(n - target) <= tolerance:
            return bed, tries
        if n > target:
            hi = mid
        else:
            lo = mid
    raise SceneError([f"bed.target_porosity: {target} not reached within {tolerance} in {len(tries)} settles "
                      f"(settling friction, porosity: {', '.join(f'{m:.3g}: {v:.4f}' for m, v in tries)})"])


def bed_control_volume(scene: Scene, surface: float) -> tuple[tuple, tuple]:
    """The control volume [m] (lower, upper corners) of the bed's middle where its porosity is measured:
    the middle half of the length, two diameters clear of the side walls and the floor, two
    diameters below the surface (as the run report's porosity)."""
    b = scene.bin
    margin = 2.0 * bed_radius_range(scene.bed)[1]
    return ((b.length * 0.25, margin, margin),
            (b.length * 0.75, b.width - margin, max(surface - 2 * margin, 2 * margin + 1e-3)))


def bed_report(scene: Scene, bed: Bed) -> dict:
    """What a settled bed is: particles, surface height [m], porosity of its middle [-]
    (:func:`bed_control_volume`) and per layer of about two diameters [-] (heights of the layers' middles [m])."""
    from ..measure.soil import layer_porosity, porosity

    lower, upper = bed_control_volume(scene, bed.surface)
    resolution = 0.25 * float(bed.radii.min())
    layers = max(1, int(round((upper[2] - lower[2]) / (4.0 * bed_radius_range(scene.bed)[1]))))
    z, n = layer_porosity(bed.positions, bed.radii, lower, upper, layers, resolution=resolution)
    return {"particles": int(len(bed.radii)), "surface_m": float(bed.surface), "settled_for_s": float(bed.settled_for),
            "control_volume_m": [list(lower), list(upper)],
            "porosity": porosity(bed.positions, bed.radii, lower, upper, resolution=resolution),
            "layers": {"z_m": [round(float(v), 6) for v in z], "porosity": [round(float(v), 6) for v in n]}}


def tool_mesh(tool: ToolSpec) -> tuple[np.ndarray, np.ndarray]:
    """The tool's mesh in its own frame: vertices (V, 3) [m], triangles (T, 3) int32."""
    if tool.shape == "mesh":
        return np.asarray(tool.mesh_vertices, dtype=np.float64), np.asarray(tool.mesh_triangles, dtype=np.int32)
    from ..interactions import tool_shapes

    vertices, triangles = getattr(tool_shapes, tool.shape)(**tool.geometry)
    return np.asarray(vertices, dtype=np.float64), np.asarray(triangles, dtype=np.int32)


def make_bonds(scene: Scene, *, capacity: int | None = None):
    """The :class:`warpdem.interactions.bonds.Bonds` of ``scene.bonds`` (None without): the pair (soil, soil), made at
    ``create_time`` into the tool run on the device, or, for 0, by :func:`build_simulation` before the first step.
    ``capacity``: bond slots per particle (a resumed run passes the stopped run's)."""
    from ..interactions.bonds import Bonds

    spec = scene.bonds
    if spec is None:
        return None
    options = {} if capacity is None else {"capacity": int(capacity)}
    return Bonds({(scene.soil.name, scene.soil.name): bond_parameters(spec)}, gap=spec.bonding_gap, seed=int(spec.seed),
                 create_at_time=spec.create_time if spec.create_time > 0 else None, **options)


def bond_parameters(spec):
    """The :class:`warpdem.interactions.bonds.BondParameters` of a :class:`~warpdem.scene.BondSpec`."""
    from ..interactions.bonds import BondParameters

    return BondParameters(
        normal_stiffness=spec.normal_stiffness, shear_stiffness=spec.shear_stiffness,
        normal_strength=spec.normal_strength, shear_strength=spec.shear_strength,
        radius_multiplier=spec.radius_multiplier, normal_strength_spread=spec.normal_strength_spread,
        shear_strength_spread=spec.shear_strength_spread)


def bonds_of(sim):
    """The :class:`warpdem.interactions.bonds.Bonds` interaction of a simulation, or None."""
    from ..interactions.bonds import Bonds

    return next((i for i in sim.interactions if isinstance(i, Bonds)), None)


def build_simulation(scene: Scene, bed: Bed, *, device=None, state: dict | None = None, surfaces=None,
                     **simulation_options):
    """The Simulation of the tool run and its tools (in scene order), and the bed it starts from: ``bed``
    less the particles that the tools overlap at their starting pose (as the peers' prep_bin.py does).

    Each tool is placed on its soil surface (``surfaces`` [m], one a tool; default
    :func:`warpdem.scene.placement.tool_surfaces` of ``bed``, what the run's report gives as ``tool_surfaces_m``).

    With ``scene.bonds`` the simulation also has a :class:`warpdem.interactions.bonds.Bonds` interaction
    (:func:`bonds_of`), after the tools; bonds due at ``create_time`` 0 are made here, before
    the first step. ``state``: host arrays of ``sim.state.arrays()`` of a stopped run (a
    checkpoint) to continue from; then no bonds are made here (they are in the state).
    """
    from ..engine.simulation import Simulation
    from ..interactions.tool import particles_overlapping

    validate(scene)
    surfaces = tool_surfaces(scene, bed.positions, bed.radii, bed.surface) if surfaces is None else list(surfaces)
    misplaced = placement_problems(scene, surface=surfaces)  # again, on the settled surface
    if misplaced:
        raise SceneError([f"{p.path}: {p.message}" for p in misplaced])
    tools = [make_tool(tool, surface, scene.bin.width) for tool, surface in zip(scene.tools, surfaces)]
    remove = np.zeros(len(bed.positions), dtype=bool)
    for tool in tools:
        remove |= particles_overlapping(tool.vertices, tool.triangles, bed.positions, bed.radii, device=device)
    bed = bed.without(remove)
    builder = model_builder(scene, bed.positions, bed.radii, velocities=bed.velocities,
                            angular_velocities=bed.angular_velocities, open_start=scene.bin.open_start,
                            layers=run_layers(scene, bed, surfaces[0] if surfaces else None))
    model = builder.finalize(device)
    saved_slots = None if state is None or "bond_partner" not in state else state["bond_partner"].shape[0]
    bonds = make_bonds(scene, capacity=saved_slots)
    simulation_options.setdefault("skin", scene.run.skin)
    sim = Simulation(model, dt=scene.run.dt, contact=scene.contact, allow_large_dt=scene.run.allow_large_dt,
                     interactions=tools + ([bonds] if bonds is not None else []), **simulation_options)
    if state is not None:
        sim.load_state(state)
    elif bonds is not None and bonds.create_at_time is None:
        bonds.create(sim)
    return sim, tools, bed


def make_tool(tool: ToolSpec, surface: float, bin_width: float):
    """The :class:`warpdem.interactions.tool.Tool` of a ToolSpec, placed on the bed: lowest point ``depth`` below
    ``surface`` [m] (its soil surface, :func:`warpdem.scene.placement.tool_surfaces`), foremost
    (largest x) point at ``start_x``, centred across at the bin's centreline
    plus ``lateral_offset``. Its reference point (for torques) is that lowest foremost centre point."""
    from ..interactions.tool import Tool, ToolMotion

    vertices, triangles, reference = placed_mesh(tool, surface, bin_width)
    motion = ToolMotion(velocity=tuple(float(tool.speed * c) for c in tool.direction),
                        angular_velocity=tuple(tool.angular_velocity), pivot=tuple(reference + np.asarray(tool.pivot)))
    return Tool(tool.name, vertices, triangles, tool.material, motion=motion, reference_point=tuple(reference),
                record_every=int(tool.record_every))
