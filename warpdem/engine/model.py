"""What does not change during a run: particles' radii, masses and materials, the pair table, walls.

Build a :class:`Model` with :class:`ModelBuilder`::

    builder = ModelBuilder(gravity=(0.0, 0.0, -9.81))
    soil = builder.add_material(Material("soil", density=2600.0, youngs_modulus=5e7, poisson_ratio=0.3))
    builder.add_particles(positions, radii, material=soil)
    builder.add_box_walls((0, 0, 0), (0.2, 0.2, 0.3), material=soil)
    model = builder.finalize(device="cpu")

Every input is validated in :meth:`ModelBuilder.finalize`, which raises a
:class:`ModelError` listing all the problems found, each naming the value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from ..contact.materials import Material, PairTable

__all__ = ["Model", "ModelBuilder", "ModelError", "Wall"]


class ModelError(ValueError):
    """Invalid model input; the message lists every problem found."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("invalid model:\n  - " + "\n  - ".join(self.problems))


@dataclass(frozen=True)
class Wall:
    """An infinite plane wall.

    Attributes:
        point: A point on the plane [m].
        normal: Unit normal pointing into the region where particles live [-].
        material: Index of the wall's material in the pair table.
        name: Name used in messages and force reports.
    """

    point: tuple[float, float, float]
    normal: tuple[float, float, float]
    material: int
    name: str = "wall"


@dataclass
class Model:
    """Static data of a run, on one device. Arrays are indexed by particle or wall.

    Host copies (numpy) of every per-particle quantity are kept in ``host`` for
    reporting, scene writing and checks.
    """

    device: wp.context.Device
    particle_count: int
    particle_radius: wp.array  # [m], float32 (N,)
    particle_mass: wp.array  # [kg], float32 (N,)
    particle_inertia: wp.array  # moment of inertia 2/5 m r^2 [kg m^2], float32 (N,)
    particle_material: wp.array  # material index, int32 (N,)
    particle_dynamic: wp.array  # 1 = integrated, 2 = translation only (rotation locked), 0 = fixed (moves with its initial velocity), int32 (N,)
    wall_count: int
    wall_point: wp.array  # [m], vec3 (W,)
    wall_normal: wp.array  # [-], vec3 (W,)
    wall_material: wp.array  # int32 (W,)
    pair_table: PairTable
    gravity: tuple[float, float, float]  # [m/s^2]
    walls: list[Wall]
    host: dict[str, np.ndarray] = field(default_factory=dict)
    particle_radius_max: float = 0.0  # [m]
    particle_radius_min: float = 0.0  # [m]
    world_ranges: tuple = ()  # ((first particle, count), ...) of each world, in order (batched worlds)
    particle_world: wp.array | None = None  # world index, int32 (N,)

    @property
    def world_count(self) -> int:
        """Independent runs this model holds (batched worlds, :meth:`ModelBuilder.begin_world`); 1 for a plain model."""
        return max(1, len(self.world_ranges))

    @property
    def materials(self) -> list[Material]:
        return self.pair_table.materials

    def initial_positions(self) -> np.ndarray:
        """Positions [m] given to the builder, (N, 3) float32."""
        return self.host["position"]


class ModelBuilder:
    """Collects particles, materials and walls, and validates them into a :class:`Model`.

    Args:
        gravity: Gravitational acceleration [m/s^2].
    """

    def __init__(self, *, gravity=(0.0, 0.0, -9.81)):
        self.gravity = tuple(float(g) for g in gravity)
        self.pair_table = PairTable()
        self._positions: list[np.ndarray] = []
        self._radii: list[np.ndarray] = []
        self._materials: list[np.ndarray] = []
        self._velocities: list[np.ndarray] = []
        self._angular_velocities: list[np.ndarray] = []
        self._dynamic: list[np.ndarray] = []
        self.walls: list[Wall] = []
        self._box: tuple[np.ndarray, np.ndarray] | None = None
        self._count = 0
        self._world_starts: list[int] = [0]  # first particle of each world

    # worlds ----------------------------------------------------------------------
    def begin_world(self) -> int:
        """Start a new world: the particles added from now on form an independent run that shares the walls,
        materials and time step but never touches the particles of other worlds (batched worlds: each
        world's particles may occupy the same region of space as the others'). Returns its index.

        Worlds are contiguous index ranges in the order they are begun; a world needs particles.
        """
        if self._count == self._world_starts[-1]:
            raise ModelError([f"world {len(self._world_starts) - 1} has no particles: add its particles "
                              "before begin_world() starts the next"])
        self._world_starts.append(self._count)
        return len(self._world_starts) - 1

    def replicate_world(self, copies: int) -> list[int]:
        """Add ``copies`` more worlds, each a copy of the particles of world 0 (its only world so far);
        returns their indices. E.g. one settled bed run under W different tools."""
        if len(self._world_starts) != 1 or self._count == 0:
            raise ModelError(["replicate_world() copies world 0: call it once, after adding world 0's "
                              "particles and before begin_world()"])
        parts = [list(p) for p in (self._positions, self._radii, self._materials, self._velocities,
                                   self._angular_velocities, self._dynamic)]
        worlds = []
        for _ in range(int(copies)):
            worlds.append(self.begin_world())
            for store, part in zip((self._positions, self._radii, self._materials, self._velocities,
                                    self._angular_velocities, self._dynamic), parts):
                store.extend(a.copy() for a in part)
            self._count += self._world_starts[1]
        return worlds

    # materials ---------------------------------------------------------------
    def add_material(self, material: Material) -> int:
        """Add a material; returns its index (reused if the same material was added before)."""
        return self.pair_table.add(material)

    def set_pair(self, a, b, *, friction: float, restitution: float, rolling_friction: float = 0.0,
                 **properties) -> None:
        """Friction, rolling friction and restitution of the material pair (a, b), by name, object or index,
        and any pair property a contact part declares (e.g. ``cohesion_energy_density`` [J/m^3])."""
        self.pair_table.set_pair(a, b, friction=friction, rolling_friction=rolling_friction, restitution=restitution,
                                 **properties)

    # particles ---------------------------------------------------------------
    @property
    def particle_count(self) -> int:
        return self._count

    def add_particle(self, position, radius: float, material, *, velocity=(0.0, 0.0, 0.0),
                     angular_velocity=(0.0, 0.0, 0.0), fixed: bool = False, lock_rotation: bool = False) -> int:
        """Add one sphere; returns its index. A fixed sphere keeps its initial velocity."""
        first = self._count
        self.add_particles([position], [radius], material, velocities=[velocity],
                           angular_velocities=[angular_velocity], fixed=[fixed], lock_rotation=[lock_rotation])
        return first

    def add_particles(self, positions, radii, material, *, velocities=None, angular_velocities=None,
                      fixed=None, lock_rotation=None) -> range:
        """Add spheres in bulk; returns the range of their indices.

        Args:
            positions: (N, 3) centres [m].
            radii: (N,) radii [m], or one radius for all.
            material: Material (object, name or index), or one per sphere (N,) (a layered soil).
            velocities, angular_velocities: (N, 3) [m/s], [rad/s]; zero if omitted.
            fixed: (N,) booleans; fixed spheres are not moved by forces.
            lock_rotation: (N,) booleans; such spheres translate but keep their angular velocity.
        """
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        n = len(positions)
        radii = np.broadcast_to(np.asarray(radii, dtype=np.float64), (n,)).copy()
        if isinstance(material, (str, int, np.integer)) or not hasattr(material, "__len__"):
            mat = np.full(n, self.pair_table.index(material), dtype=np.int32)
        else:
            if len(material) != n:
                raise ModelError([f"{len(material)} materials for {n} spheres: give one material, or one a sphere"])
            index = {m: self.pair_table.index(m) for m in dict.fromkeys(material)}
            mat = np.array([index[m] for m in material], dtype=np.int32)
        zeros = np.zeros((n, 3))
        velocities = zeros if velocities is None else np.asarray(velocities, dtype=np.float64).reshape(n, 3)
        angular = zeros if angular_velocities is None else np.asarray(angular_velocities, dtype=np.float64).reshape(n, 3)
        dynamic = np.ones(n, dtype=np.int32)
        if lock_rotation is not None:
            dynamic[np.asarray(lock_rotation, dtype=bool).reshape(n)] = 2
        if fixed is not None:
            dynamic[np.asarray(fixed, dtype=bool).reshape(n)] = 0
        self._positions.append(positions)
        self._radii.append(radii)
        self._materials.append(mat)
        self._velocities.append(velocities)
        self._angular_velocities.append(angular)
        self._dynamic.append(dynamic)
        self._count += n
        return range(self._count - n, self._count)

    # walls ---------------------------------------------------------------------
    def add_wall(self, point, normal, material, *, name: str | None = None) -> int:
        """Add an infinite plane through ``point`` [m] whose ``normal`` points towards the particles."""
        normal = np.asarray(normal, dtype=np.float64)
        length = float(np.linalg.norm(normal))
        if not math.isfinite(length) or length == 0.0:
            raise ModelError([f"wall normal {_point(normal)} must be a non-zero finite vector"])
        normal = normal / length
        wall = Wall(tuple(float(p) for p in point), tuple(float(c) for c in normal),
                    self.pair_table.index(material), name or f"wall{len(self.walls)}")
        self.walls.append(wall)
        return len(self.walls) - 1

    def add_box_walls(self, lower, upper, material, *, open_top: bool = False) -> list[int]:
        """Six walls of the axis-aligned box [lower, upper] [m] (five with ``open_top``, z up).

        Particles must lie inside the box; :meth:`finalize` checks it.
        """
        lo = np.asarray(lower, dtype=np.float64)
        hi = np.asarray(upper, dtype=np.float64)
        if np.any(hi <= lo):
            raise ModelError([f"box upper corner {_point(hi)} must exceed lower corner {_point(lo)} on every axis"])
        self._box = (lo, hi)
        ids = []
        names = "xyz"
        for axis in range(3):
            normal = np.zeros(3)
            normal[axis] = 1.0
            ids.append(self.add_wall(lo, normal, material, name=f"{names[axis]}_min"))
            if axis == 2 and open_top:
                continue
            ids.append(self.add_wall(hi, -normal, material, name=f"{names[axis]}_max"))
        return ids

    # finish ----------------------------------------------------------------------
    def _problems(self, pos, radius, mat) -> list[str]:
        problems = []
        for m in self.pair_table.materials:
            problems += [f"material '{m.name}': {p}" for p in m.problems()]
        if len(pos) == 0:
            problems.append("the model has no particles: add some with add_particles()")
            return problems
        bad = np.flatnonzero(~np.isfinite(pos).all(axis=1))
        if len(bad):
            problems.append(f"particle {bad[0]} has a non-finite position {_point(pos[bad[0]])} "
                            f"({len(bad)} particles in all)")
        for name, parts in (("velocity", self._velocities), ("angular velocity", self._angular_velocities)):
            values = np.concatenate(parts)
            bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
            if len(bad):
                problems.append(f"particle {bad[0]} has a non-finite {name} {_point(values[bad[0]])}")
        bad = np.flatnonzero(~(radius > 0) | ~np.isfinite(radius))
        if len(bad):
            problems.append(f"particle {bad[0]} has radius {radius[bad[0]]} m: radii must be finite and > 0 "
                            f"({len(bad)} particles in all)")
        if len(self._world_starts) > 1 and self._world_starts[-1] >= len(pos):
            problems.append(f"world {len(self._world_starts) - 1} has no particles: add them after begin_world()")
        if len(self.walls) > 32:
            problems.append(f"{len(self.walls)} walls: at most 32 plane walls are supported "
                            "(use a triangle-mesh wall for more complex containers)")
        for w in self.walls:
            if not np.isfinite(w.point).all():
                problems.append(f"wall '{w.name}' has a non-finite point {w.point}")
        if self._box is not None and not problems:
            lo, hi = self._box
            outside = np.flatnonzero(((pos < lo) | (pos > hi)).any(axis=1))
            if len(outside):
                i = outside[0]
                problems.append(
                    f"particle {i} at {_point(pos[i])} m lies outside the box "
                    f"{_point(lo)} .. {_point(hi)} m ({len(outside)} particles in all): move it inside or enlarge the box")
        try:
            self.pair_table.arrays()
        except ValueError as exc:
            problems.append(str(exc))
        return problems

    def finalize(self, device=None) -> Model:
        """Validate everything and copy it to ``device`` (default: Warp's default device)."""
        device = wp.get_device(device)
        cat = (lambda parts, shape, dt: np.concatenate(parts).astype(dt) if parts else np.zeros(shape, dt))
        pos = cat(self._positions, (0, 3), np.float64)
        radius = cat(self._radii, (0,), np.float64)
        mat = cat(self._materials, (0,), np.int32)
        problems = self._problems(pos, radius, mat)
        if problems:
            raise ModelError(problems)
        density = np.array([m.density for m in self.pair_table.materials])[mat]
        mass = 4.0 / 3.0 * np.pi * radius**3 * density
        inertia = 0.4 * mass * radius**2
        host = {
            "position": pos.astype(np.float32),
            "velocity": cat(self._velocities, (0, 3), np.float32),
            "angular_velocity": cat(self._angular_velocities, (0, 3), np.float32),
            "radius": radius.astype(np.float32),
            "mass": mass.astype(np.float32),
            "inertia": inertia.astype(np.float32),
            "material": mat,
            "dynamic": cat(self._dynamic, (0,), np.int32),
        }
        starts = self._world_starts + [len(pos)]
        world_ranges = tuple((starts[k], starts[k + 1] - starts[k]) for k in range(len(starts) - 1))
        world = np.repeat(np.arange(len(world_ranges), dtype=np.int32), [c for _, c in world_ranges])
        host["world"] = world
        walls = self.walls
        wall_point = np.array([w.point for w in walls], dtype=np.float32).reshape(-1, 3)
        wall_normal = np.array([w.normal for w in walls], dtype=np.float32).reshape(-1, 3)
        wall_material = np.array([w.material for w in walls], dtype=np.int32)
        return Model(
            device=device,
            particle_count=len(pos),
            particle_radius=wp.array(host["radius"], dtype=float, device=device),
            particle_mass=wp.array(host["mass"], dtype=float, device=device),
            particle_inertia=wp.array(host["inertia"], dtype=float, device=device),
            particle_material=wp.array(mat, dtype=wp.int32, device=device),
            particle_dynamic=wp.array(host["dynamic"], dtype=wp.int32, device=device),
            wall_count=len(walls),
            wall_point=wp.array(wall_point, dtype=wp.vec3, device=device),
            wall_normal=wp.array(wall_normal, dtype=wp.vec3, device=device),
            wall_material=wp.array(wall_material, dtype=wp.int32, device=device),
            pair_table=self.pair_table,
            gravity=self.gravity,
            walls=list(walls),
            host=host,
            particle_radius_max=float(radius.max()),
            particle_radius_min=float(radius.min()),
            world_ranges=world_ranges,
            particle_world=wp.array(world, dtype=wp.int32, device=device),
        )


def _point(p) -> str:
    """A point as '(x, y, z)' with plain numbers, for messages."""
    return "(" + ", ".join(f"{float(c):.6g}" for c in p) + ")"
