"""Tools (and mesh walls) as triangle meshes with a prescribed rigid motion.

::

    builder.add_material(steel)
    builder.set_pair("soil", "steel", friction=0.5, restitution=0.3)
    vertices, triangles = load_tool_mesh("blade.stl", units="mm")
    blade = Tool("blade", vertices, triangles, "steel", motion=ToolMotion(velocity=(1.0, 0, 0)),
                 reference_point=(0.25, 0.06, 0.10))
    sim = Simulation(model, dt=2e-5, interactions=[blade])
    sim.step(15000)
    h = blade.force_history()          # time [s], force [N], torque [N m] of the particles ON the tool
    draught = blade.draught()          # -F . (travel direction) [N]

The contact physics and its choices are in :mod:`warpdem.kernels.tool_contacts`. This
module owns the launches: candidate search at each neighbour rebuild (particles within
r + skin + margin of the tool) and again whenever the tool may have moved ``margin``
since; one contact kernel and a fixed-order reduction per step; the force history goes
into a device ring buffer that is copied to the host after each checked interval of the
run (``after_interval``), never inside a step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..kernels.tool_contacts import (
    LOAD_QUANTUM,
    ToolMotionParams,
    tool_candidates,
    tool_check_travel,
    tool_mark_built,
    tool_record,
)
from ..contact.materials import Material
from .mesh_io import MeshError, triangle_areas, validate_mesh
from ..engine.launches import thread_count
from ..engine.reduction import PairSum

__all__ = ["Tool", "ToolMotion", "ToolError", "rotation_matrix", "place_mesh", "particles_overlapping"]


class ToolError(ValueError):
    """A tool that cannot be bound to a simulation; the message names the tool and what to do."""


TOOL_BVH_CONSTRUCTOR = None
"""How a tool mesh's BVH is built (``wp.Mesh(bvh_constructor=...)``): None is Warp's default, ``"sah"`` (the
surface-area heuristic, built on the host) on the CPU and ``"lbvh"`` on a GPU. Warp documents ``"sah"`` as the
best for queries; a tool mesh is built once (the tool moves by its frame), and on the paper-sized sweep (55,412
triangles) the step's closest-point query of each particle near the tool was 73 % of the engaged step on an H100
(tools/BENCHMARKS.md, 2026-12-25). ``tools/probes/sweep_interval.py --bvh sah`` measures the alternative on a GPU
(not yet measured)."""


def rotation_matrix(axis, angle: float) -> np.ndarray:
    """Rotation by ``angle`` [rad] about ``axis`` (right hand), (3, 3)."""
    axis = np.asarray(axis, dtype=np.float64)
    length = np.linalg.norm(axis)
    if length == 0.0 or angle == 0.0:
        return np.eye(3)
    k = axis / length
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * cross + (1.0 - math.cos(angle)) * cross @ cross


@dataclass(frozen=True)
class ToolMotion:
    """Prescribed rigid motion: translation at ``velocity`` and spin ``angular_velocity`` about ``pivot``.

    A point x0 of the tool (as given, at t = 0) is at
    x(t) = R(t) (x0 - pivot) + pivot + velocity t, with R(t) the rotation by
    |angular_velocity| t about angular_velocity: the pivot travels with the tool (a disc's hub).

    Attributes:
        velocity: Translation velocity [m/s].
        angular_velocity: Angular velocity [rad/s] (a rotating disc; zero for a blade).
        pivot: Centre of the rotation at t = 0 [m].
    """

    velocity: tuple = (0.0, 0.0, 0.0)
    angular_velocity: tuple = (0.0, 0.0, 0.0)
    pivot: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        for name in ("velocity", "angular_velocity", "pivot"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != (3,) or not np.isfinite(value).all():
                raise ToolError(f"ToolMotion.{name} = {getattr(self, name)!r} must be three finite numbers")
            object.__setattr__(self, name, tuple(float(c) for c in value))

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(R, T) with x(t) = R x0 + T: rotation (3, 3) and translation [m] at time t [s]."""
        omega = np.asarray(self.angular_velocity)
        rot = rotation_matrix(omega, float(np.linalg.norm(omega)) * t)
        pivot = np.asarray(self.pivot)
        return rot, pivot + np.asarray(self.velocity) * t - rot @ pivot

    def speed_bound(self, vertices: np.ndarray) -> float:
        """Largest speed of any tool point [m/s]: |v| + |omega| max |x0 - pivot|."""
        reach = float(np.linalg.norm(vertices - np.asarray(self.pivot), axis=1).max()) if len(vertices) else 0.0
        return float(np.linalg.norm(self.velocity)) + float(np.linalg.norm(self.angular_velocity)) * reach

    def params(self, reference_point) -> ToolMotionParams:
        p = ToolMotionParams()
        p.velocity = wp.vec3(*self.velocity)
        p.angular_velocity = wp.vec3(*self.angular_velocity)
        p.pivot = wp.vec3(*self.pivot)
        p.reference_point = wp.vec3(*reference_point)
        return p


def place_mesh(vertices, *, lowest_z: float | None = None, front_x: float | None = None,
               center_y: float | None = None) -> np.ndarray:
    """Translate a mesh: lowest point at ``lowest_z``, foremost (largest x) point at ``front_x``,
    y-centre of its bounding box at ``center_y`` [m]; None leaves that axis alone.

    For a depth d below a soil surface at z_s, pass ``lowest_z = z_s - d``.
    """
    v = np.array(vertices, dtype=np.float64)
    if lowest_z is not None:
        v[:, 2] += lowest_z - v[:, 2].min()
    if front_x is not None:
        v[:, 0] += front_x - v[:, 0].max()
    if center_y is not None:
        v[:, 1] += center_y - 0.5 * (v[:, 1].min() + v[:, 1].max())
    return v


def particles_overlapping(vertices, triangles, positions, radii, *, device=None) -> np.ndarray:
    """(N,) bool: the spheres (centres [m] (N, 3), radii [m] (N,)) that the mesh (vertices [m], triangles) touches or
    holds inside, e.g. to remove them before a run (the overlap guard stops a run that starts with them)."""
    from ..kernels.carve import particles_overlapping_mesh

    device = wp.get_device(device)
    positions = np.asarray(positions, dtype=np.float32).reshape(-1, 3)
    radii = np.asarray(radii, dtype=np.float32).reshape(-1)
    if len(positions) == 0:
        return np.zeros(0, dtype=bool)
    mesh = wp.Mesh(points=wp.array(np.asarray(vertices, dtype=np.float32), dtype=wp.vec3, device=device),
                   indices=wp.array(np.asarray(triangles, dtype=np.int32).reshape(-1), dtype=wp.int32, device=device))
    hit = wp.zeros(len(positions), dtype=wp.int32, device=device)
    wp.launch(particles_overlapping_mesh, dim=len(positions), device=device, inputs=[
        mesh.id, wp.array(radii, dtype=float, device=device), 2.0 * float(radii.max()),
        wp.array(positions, dtype=wp.vec3, device=device)], outputs=[hit])
    return hit.numpy().astype(bool)


def ring_slots(sim, record_every: int, flushed: int, ring_rows: int):
    """(slots of a device history ring holding the rows completed since ``flushed``, rows done now), or
    (None, flushed) when none is new: what an ``after_interval`` copies to the host."""
    done = sim.state.step_count // record_every
    if done <= flushed:
        return None, flushed
    return np.arange(flushed, done) % ring_rows, done


class Tool:
    """A rigid triangle-mesh tool moved by prescription; implements :class:`warpdem.engine.simulation.Interaction`.

    Args:
        name: Name of the tool (in messages, reports and state arrays); unique per simulation.
        vertices: (V, 3) [m] at t = 0.
        triangles: (T, 3) vertex indices.
        material: The tool's Material, or its name/index in the model's pair table (the
            builder must have it: ``builder.add_material`` and ``set_pair`` with the soil).
        motion: The prescribed :class:`ToolMotion` (default: at rest).
        reference_point: Point [m] (at t = 0, moving with the tool) about which the torque is reported.
        record_every: Each history row is the mean over this many steps.
        margin: Tool travel [m] allowed between candidate searches (default: the skin).
        world: The batched world whose particles the tool acts on (engine.model.ModelBuilder.begin_world);
            None: every particle of a one-world model. In a model of several worlds each tool names its world.
    """

    def __init__(self, name: str, vertices, triangles, material, *, motion: ToolMotion | None = None,
                 reference_point=(0.0, 0.0, 0.0), record_every: int = 1, margin: float | None = None,
                 world: int | None = None):
        self.name = str(name)
        self.vertices, self.triangles = validate_mesh(vertices, triangles, name=f"tool '{self.name}'")
        self.material = material
        self.motion = motion or ToolMotion()
        if not isinstance(self.motion, ToolMotion):
            raise ToolError(f"tool '{self.name}': motion must be a ToolMotion, got {type(motion).__name__}")
        self.reference_point = tuple(float(c) for c in np.asarray(reference_point, dtype=np.float64).reshape(3))
        if int(record_every) < 1:
            raise ToolError(f"tool '{self.name}': record_every = {record_every} must be >= 1")
        self.record_every = int(record_every)
        if margin is not None and not (margin > 0):
            raise ToolError(f"tool '{self.name}': margin = {margin} m must be > 0")
        self._margin = margin
        if world is not None and (not isinstance(world, (int, np.integer)) or world < 0):
            raise ToolError(f"tool '{self.name}': world = {world!r} must be a world index >= 0")
        self.world = None if world is None else int(world)
        self._triangle_rows = slice(None)  # its rows of the triangle-load array (a ToolGroup's are shared)
        self._sim = None
        self._rows: list[np.ndarray] = []

    # Interaction protocol ----------------------------------------------------------------
    def bind(self, sim) -> None:
        """Resolve the material, build the BVH and allocate the arrays (history into ``sim.state.extra``)."""
        self.prepare(sim)
        device, n = sim.device, self.particle_span
        self._motion = self.motion.params(self.reference_point)
        extra = sim.state.extra
        keys = {k: f"tool/{self.name}/{k}" for k in ("history", "normal", "block_sum", "triangle_load")}
        if any(key in extra for key in keys.values()):
            raise ToolError(f"two tools are named '{self.name}': give each tool of a simulation its own name")
        self._keys = keys
        extra[keys["history"]] = wp.zeros(n, dtype=sim.part_set.history_type, device=device)
        extra[keys["normal"]] = wp.zeros(n, dtype=wp.vec3, device=device)
        extra[keys["block_sum"]] = wp.zeros(2, dtype=wp.vec3, device=device)
        extra[keys["triangle_load"]] = wp.zeros((len(self.triangles), 3), dtype=wp.int64, device=device)
        self._near = wp.zeros(n, dtype=wp.int32, device=device)
        self._force = wp.zeros(n, dtype=wp.vec3, device=device)
        self._torque = wp.zeros(n, dtype=wp.vec3, device=device)
        self._total = PairSum(n, device)
        self._rebuild = wp.ones(1, dtype=wp.int32, device=device)
        self._no_drive = wp.zeros(1, dtype=wp.vec3, device=device)  # a prescribed motion: no device-side offset
        self._built_step = wp.zeros(1, dtype=wp.int32, device=device)
        self._ring_rows = sim.check_interval // self.record_every + 2
        self._ring = wp.zeros((self._ring_rows, 2), dtype=wp.vec3, device=device)
        self._rows = []
        self._rows_flushed = 0

    def on_rebuild(self, sim) -> None:
        """Find the particles within r + skin + margin of the tool (launches only)."""
        self._launch_candidates(sim)

    def prepare(self, sim) -> None:
        """What every way of running the tool needs (its own launches or a ToolGroup's): the material index, the
        particle range (its world), the BVH, the margin [m], reach [m] and speed bound [m/s]."""
        model, device = sim.model, sim.device
        self.material_index = self._resolve_material(model, sim.contact.normal)
        self._sim = sim
        self.first, self.particle_span = self._particle_range(model)  # it acts on first .. first + span - 1
        self.mesh = wp.Mesh(points=wp.array(self.vertices.astype(np.float32), dtype=wp.vec3, device=device),
                            indices=wp.array(self.triangles.reshape(-1), dtype=wp.int32, device=device),
                            bvh_constructor=TOOL_BVH_CONSTRUCTOR)
        self.margin = float(self._margin if self._margin is not None else sim.skin)
        self.reach = sim.skin + self.margin
        self.speed_bound = self.motion.speed_bound(self.vertices)

    def _particle_range(self, model) -> tuple[int, int]:
        """(first particle, count) the tool acts on: its world's, or every particle of a one-world model."""
        worlds = model.world_ranges or ((0, model.particle_count),)
        if self.world is None:
            if len(worlds) > 1:
                raise ToolError(f"tool '{self.name}': the model holds {len(worlds)} batched worlds: give the tool "
                                "its world (Tool(..., world=k))")
            return 0, model.particle_count
        if self.world >= len(worlds):
            raise ToolError(f"tool '{self.name}': world {self.world} does not exist (the model has {len(worlds)} "
                            f"world{'s' if len(worlds) > 1 else ''})")
        return int(worlds[self.world][0]), int(worlds[self.world][1])

    def reorder(self, sim, reordering) -> None:
        """Permute the per-particle contact history and scratch with the particles (warpdem.engine.reorder)."""
        x = sim.state.extra
        for array in (x[self._keys["history"]], x[self._keys["normal"]],
                      self._near, self._force, self._torque):
            reordering.gather(array)

    def apply(self, sim) -> None:
        """Tool contact forces of this step and the reaction on the tool (launches only)."""
        s, m = sim.state, sim.model
        wp.launch(tool_check_travel, dim=1, device=sim.device, inputs=[
            s.counters, self._built_step, sim.dt, self.speed_bound, self.margin], outputs=[self._rebuild])
        wp.capture_if(self._rebuild, on_true=lambda: self._launch_candidates(sim))
        x = s.extra
        per = sim.particles_per_thread
        inputs = [
            sim.contact_settings, sim.pair_table, self.mesh.id, self._motion, *self.drive_arrays(sim), self.material_index,
            self.first, m.particle_radius, m.particle_mass, m.particle_inertia, m.particle_material,
            sim.dt, sim.overlap_limit, per,
            s.particle_position, s.particle_velocity, s.particle_angular_velocity, s.counters, self._near,
            x[self._keys["history"]], x[self._keys["normal"]],
            x[self._keys["triangle_load"]], s.particle_force, s.particle_torque,
        ]
        wp.launch(sim.contact_kernels.tool_contact_forces, dim=thread_count(self.particle_span, per),
                  device=sim.device, inputs=inputs, outputs=[self._force, self._torque, s.status])
        self._total.launch(self._force, self._torque)
        wp.launch(tool_record, dim=1, device=sim.device, inputs=[
            self.record_every, self._ring_rows, s.counters, self._total.total_first,
            self._total.total_second], outputs=[x[self._keys["block_sum"]], self._ring])

    def drive_arrays(self, sim) -> tuple:
        """(offset [m], velocity [m/s]) on the device that a drive adds to the prescribed motion (index 0 of each;
        zeros here: :class:`warpdem.lab.servo.DrivenTool` gives its own)."""
        return self._no_drive, self._no_drive

    def after_interval(self, sim) -> None:
        """Copy the history rows completed so far from the device ring to the host (outside any step)."""
        slots, done = ring_slots(sim, self.record_every, self._rows_flushed, self._ring_rows)
        if slots is None:
            return
        self._rows.append(self._ring.numpy()[slots].reshape(-1, 6).astype(np.float64))
        self._rows_flushed = done

    def parts(self) -> dict[str, str]:
        material = self._sim.model.materials[self.material_index].name if self._sim else self._material_name()
        return {f"tool:{self.name}": f"mesh(triangles={len(self.triangles)}, contact=closest-point, "
                                     f"material={material})"}

    def _launch_candidates(self, sim) -> None:
        s = sim.state
        x = s.extra
        wp.launch(tool_candidates, dim=self.particle_span, device=sim.device, inputs=[
            wp.uint64(self.mesh.id), self._motion, self.drive_arrays(sim)[0], self.first, float(sim.dt), float(self.reach),
            sim.model.particle_radius,
            s.particle_position, s.counters], outputs=[
            self._near, x[self._keys["history"]], x[self._keys["normal"]],
            self._force, self._torque])
        wp.launch(tool_mark_built, dim=1, device=sim.device, inputs=[s.counters, self._built_step, self._rebuild])

    # results (host) ----------------------------------------------------------------------
    def force_history(self) -> dict[str, np.ndarray]:
        """The tool's load history.

        Returns:
            "time" (S,) [s]: the end of each block of ``record_every`` steps;
            "force" (S, 3) [N]: mean force of the particles ON the tool over the block
            (so the draught is -Fx for travel along +x);
            "torque" (S, 3) [N m]: mean torque of those forces about the reference point,
            which moves with the tool.
        """
        self._require_bound()
        rows = np.concatenate(self._rows) if self._rows else np.zeros((0, 6))
        time = (np.arange(len(rows)) + 1) * self.record_every * self._sim.dt
        return {"time": time, "force": rows[:, :3], "torque": rows[:, 3:]}

    def draught(self, *, direction=None) -> np.ndarray:
        """Draught history [N]: the force component opposing the travel, -F . u (positive when it resists).

        ``direction`` defaults to the direction of ``motion.velocity``; give it for a tool at rest.
        """
        u = np.asarray(self.motion.velocity if direction is None else direction, dtype=np.float64)
        length = np.linalg.norm(u)
        if length == 0.0:
            raise ToolError(f"tool '{self.name}' does not translate: pass direction=(ux, uy, uz) to draught()")
        return -self.force_history()["force"] @ (u / length)

    def mean_force(self, t_start: float = 0.0, t_end: float = math.inf) -> np.ndarray:
        """Mean force of the particles on the tool [N] over history rows with t_start < time <= t_end [s]."""
        h = self.force_history()
        sel = (h["time"] > t_start) & (h["time"] <= t_end)
        if not sel.any():
            raise ToolError(f"tool '{self.name}': no force history between t = {t_start} and {t_end} s")
        return h["force"][sel].mean(axis=0)

    def triangle_load(self) -> np.ndarray:
        """Impulse of the particles on each triangle since the start [N s], (T, 3), in the tool's own frame.

        Divided by the elapsed time and the triangle areas (:meth:`triangle_areas`) it is the
        mean traction; its normal part is a pressure map, its tangential part a wear indicator.
        A contact at an edge or vertex is booked to one of the triangles that share it.
        """
        self._require_bound()
        load = self._sim.state.extra[self._keys["triangle_load"]].numpy()[self._triangle_rows]
        return load.astype(np.float64) * LOAD_QUANTUM

    def triangle_areas(self) -> np.ndarray:
        """Area of each triangle [m^2], (T,)."""
        return triangle_areas(self.vertices, self.triangles)

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(R, T) [-, m] with x(t) = R x0 + T at time t [s]."""
        return self.motion.pose(t)

    def vertices_at(self, t: float) -> np.ndarray:
        """Vertex positions [m] at time t [s], (V, 3)."""
        rot, shift = self.pose(t)
        return self.vertices @ rot.T + shift

    # helpers ------------------------------------------------------------------------------
    def _require_bound(self):
        if self._sim is None:
            raise ToolError(f"tool '{self.name}' has not run: pass it to Simulation(..., interactions=[tool])")

    def _material_name(self) -> str:
        m = self.material
        return m.name if isinstance(m, Material) else str(m)

    def _resolve_material(self, model, normal: str) -> int:
        table = model.pair_table
        names = ", ".join(m.name for m in table.materials)
        wanted = self._material_name()
        index = None
        for k, m in enumerate(table.materials):
            if (isinstance(self.material, (int, np.integer)) and k == int(self.material)) or m.name == wanted:
                if isinstance(self.material, Material) and m != self.material:
                    raise ToolError(f"tool '{self.name}': its material '{wanted}' differs from the model's material "
                                    "of that name: pass the name, or the same Material object")
                index = k
        if index is None:
            raise ToolError(f"tool '{self.name}': material '{wanted}' is not in the model's pair table "
                            f"(known: {names}): add it with builder.add_material(...) and set its pairs with "
                            "builder.set_pair(soil, tool_material, ...) before finalize()")
        material = table.materials[index]
        if normal == "linear" and not (material.normal_stiffness and material.shear_stiffness):
            raise ToolError(f"tool '{self.name}': the linear contact law needs normal_stiffness and shear_stiffness "
                            f"[N/m] on the tool material '{material.name}'")
        return index


__all__ += ["MeshError"]
