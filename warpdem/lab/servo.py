"""Tools driven on the device: a servo-controlled lid and a half box that starts moving at a given step.

A :class:`DrivenTool` is a :class:`warpdem.interactions.tool.Tool` translated on the device every
step by an offset [m] kept in ``sim.state.extra`` (so that a re-run interval restores it) that a small
Warp kernel integrates from a velocity it also sets on the device; the contact kernels add both to the
tool's (zero) prescribed motion (warpdem.kernels.tool_contacts: ``drive_offset``, ``drive_velocity``),
so the mesh and its BVH stay as built, the surface velocity enters the contact's relative velocity,
and nothing is read back to the host inside a step (the run stays one graph, CUDA or CPU). Two drives:

* :class:`ServoDrive` (constant normal force): with f = F . a the component of the force of the
  particles ON the tool along the drive axis a (summed over this step, as the tool's per-step
  total :class:`~warpdem.engine.reduction.PairSum` keeps it on the device) and F* the target,

      e = f - F*,   v . a = clamp(G (e + I / T_i), -v_max, v_max),   I += e dt,   offset += v dt

  (I the integral of the error [N s], kept within |G I / T_i| <= v_max against wind-up; no
  integral term when ``integral_time`` T_i is 0). The integral term removes the steady error
  v / G that a proportional servo keeps while the sample compacts or dilates at speed v.

  While the sample does not push the tool (f <= 0: not yet on the sample) it moves along -a at
  ``approach_speed`` when that is > 0. A lid pressing down has a = +z: the particles push it up
  (f > 0); too much force lifts it, too little lowers it. G [m/(s N)] is the gain: with a sample of axial stiffness K [N/m] the
  force error relaxes as exp(-G K t), stable while G K dt < 2 (see docs/lab.md).
  A servo with ``start_step`` > 0 holds the tool at rest before that step (a triaxial prism's lateral walls
  while the sample falls, warpdem.lab.triaxial).
* :class:`StartDrive`: the velocity ``velocity`` [m/s] from step ``start_step`` on, at rest before.

The Tool's force history and torque are those of the translated mesh; ``triangle_load`` is in the
tool's frame. The candidate search runs again whenever the tool may have travelled ``margin`` (the
speed bound is ``v_max`` or ``|velocity|``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from ..interactions.tool import Tool, ToolError, ring_slots

__all__ = ["DrivenTool", "DriveGroup", "ServoDrive", "StartDrive"]


@dataclass(frozen=True)
class ServoDrive:
    """Force servo along ``axis``: target force [N], gain [m/(s N)], speed cap [m/s]."""

    axis: tuple = (0.0, 0.0, 1.0)
    target_force: float = 0.0
    gain: float = 1e-3
    max_speed: float = 0.05
    integral_time: float = 0.0   # T_i [s] of the integral term (0: proportional only)
    approach_speed: float = 0.0  # [m/s]: speed along -axis in a step where the tool feels no force (0: the servo law)
    start_step: int = 0          # the tool is held (at rest, the integral kept) before this step


@dataclass(frozen=True)
class StartDrive:
    """Constant ``velocity`` [m/s] from step ``start_step`` on (at rest before)."""

    velocity: tuple = (0.0, 0.0, 0.0)
    start_step: int = 0


@wp.func
def drive_law(servo: int, axis: wp.vec3, target: float, gain: float, max_speed: float, approach: float,
              integral_time: float, velocity: wp.vec3, start_step: int, dt: float, step: int, total_force: wp.vec3,
              integral: float):
    """This step's tool velocity [m/s] and the servo's new integral [N s] (the module docstring's law)."""
    v = wp.vec3(0.0)
    i_new = integral
    if step < start_step:  # held: at rest, the integral kept
        return v, i_new
    if servo == 1:
        f = wp.dot(total_force, axis)
        e = f - target
        i_term = float(0.0)
        if integral_time > 0.0:
            bound = max_speed * integral_time / gain
            i_new = wp.clamp(integral + e * dt, -bound, bound)
            i_term = i_new / integral_time
        s = wp.clamp(gain * (e + i_term), -max_speed, max_speed)
        if f <= 0.0 and approach > 0.0:
            s = -approach
            i_new = 0.0
        v = axis * s
    else:
        v = velocity
    return v, i_new


@wp.kernel
def drive_step(servo: int, axis: wp.vec3, target: float, gain: float, max_speed: float, approach: float,
               integral_time: float, velocity: wp.vec3,
               start_step: int, dt: float, counters: wp.array(dtype=wp.int32), total_force: wp.array(dtype=wp.vec3),
               target_scale: wp.array(dtype=float), tool_velocity: wp.array(dtype=wp.vec3),
               offset: wp.array(dtype=wp.vec3), integral: wp.array(dtype=float)):
    """Sets this step's tool velocity [m/s] and integrates the offset [m] (one thread)."""
    v, i_new = drive_law(servo, axis, target * target_scale[0], gain, max_speed, approach, integral_time, velocity,
                         start_step, dt, counters[0], total_force[0], integral[0])
    integral[0] = i_new
    tool_velocity[0] = v
    offset[0] = offset[0] + v * dt


@wp.struct
class DriveGroupParams:
    """The drives of a tool group (one per tool; a tool without a drive: servo 0, velocity 0), as drive_step's
    arguments indexed by tool."""

    servo: wp.array(dtype=wp.int32)
    axis: wp.array(dtype=wp.vec3)
    target: wp.array(dtype=float)  # [N]
    gain: wp.array(dtype=float)  # [m/(s N)]
    max_speed: wp.array(dtype=float)  # [m/s]
    approach: wp.array(dtype=float)  # [m/s]
    integral_time: wp.array(dtype=float)  # [s]
    velocity: wp.array(dtype=wp.vec3)  # [m/s]
    start_step: wp.array(dtype=wp.int32)
    target_scale: wp.array(dtype=float)  # [-]


@wp.kernel
def drive_group_step(params: DriveGroupParams, dt: float, counters: wp.array(dtype=wp.int32),
                     total_force: wp.array(dtype=wp.vec3), tool_velocity: wp.array(dtype=wp.vec3),
                     offset: wp.array(dtype=wp.vec3), integral: wp.array(dtype=float)):
    """:func:`drive_step` for tool ``tid`` of a group."""
    k = wp.tid()
    v, i_new = drive_law(params.servo[k], params.axis[k], params.target[k] * params.target_scale[k], params.gain[k],
                         params.max_speed[k], params.approach[k], params.integral_time[k], params.velocity[k],
                         params.start_step[k], dt, counters[0], total_force[k], integral[k])
    integral[k] = i_new
    tool_velocity[k] = v
    offset[k] = offset[k] + v * dt


@wp.kernel
def drive_group_record(record_every: int, ring_rows: int, counters: wp.array(dtype=wp.int32),
                       offset: wp.array(dtype=wp.vec3), ring: wp.array2d(dtype=wp.vec3)):
    """:func:`drive_record` for tool ``tid`` of a group: ring[tid, row]."""
    k = wp.tid()
    done = counters[0] + 1
    if done % record_every == 0:
        ring[k, (done / record_every - 1) % ring_rows] = offset[k]


@wp.kernel
def drive_record(record_every: int, ring_rows: int, counters: wp.array(dtype=wp.int32),
                 offset: wp.array(dtype=wp.vec3), ring: wp.array(dtype=wp.vec3)):
    done = counters[0] + 1
    if done % record_every == 0:
        ring[(done / record_every - 1) % ring_rows] = offset[0]


class DrivenTool(Tool):
    """A Tool translated on the device by a :class:`ServoDrive` or :class:`StartDrive` (see the module doc).

    Its force history is the Tool's; :meth:`offset_history` gives the translation [m] at the end of
    each history block.
    """

    def __init__(self, name, vertices, triangles, material, *, drive, record_every: int = 1, margin=None,
                 reference_point=(0.0, 0.0, 0.0), world: int | None = None):
        super().__init__(name, vertices, triangles, material, record_every=record_every, margin=margin,
                         reference_point=reference_point, world=world)
        if not isinstance(drive, (ServoDrive, StartDrive)):
            raise ToolError(f"tool '{self.name}': drive must be a ServoDrive or a StartDrive")
        if isinstance(drive, ServoDrive):
            axis = np.asarray(drive.axis, dtype=np.float64)
            if axis.shape != (3,) or np.linalg.norm(axis) == 0.0:
                raise ToolError(f"tool '{self.name}': ServoDrive.axis {drive.axis!r} must be a non-zero 3-vector")
            if not (drive.gain > 0 and drive.max_speed > 0):
                raise ToolError(f"tool '{self.name}': ServoDrive gain ({drive.gain}) and max_speed "
                                f"({drive.max_speed}) must be > 0")
        self.drive = drive
        self._offset_rows: list[np.ndarray] = []
        self._group = None  # (DriveGroup, index) when a DriveGroup drives it

    groupable = True  # (a ToolGroup may hold it, with a DriveGroup to drive the group)

    def prepare(self, sim) -> None:
        super().prepare(sim)
        d = self.drive
        if isinstance(d, ServoDrive):
            axis = np.asarray(d.axis, dtype=np.float64)
            self._axis = tuple(axis / np.linalg.norm(axis))
            self.speed_bound = float(max(d.max_speed, d.approach_speed))
        else:
            self._axis = (0.0, 0.0, 1.0)
            self.speed_bound = float(np.linalg.norm(d.velocity))

    def bind(self, sim) -> None:
        super().bind(sim)
        device = sim.device
        extra = sim.state.extra  # restored with the state when an interval is run again
        for key, dtype in (("offset", wp.vec3), ("velocity", wp.vec3), ("integral", float)):
            extra[f"tool/{self.name}/drive_{key}"] = wp.zeros(1, dtype=dtype, device=device)
        self.target_scale = wp.ones(1, dtype=float, device=device)  # the servo's target is target_force * this
        self._offset_ring = wp.zeros(self._ring_rows, dtype=wp.vec3, device=device)
        self._offset_rows = []
        self._offset_flushed = 0

    def _drive(self, sim, key: str) -> wp.array:
        # looked up each time: a capacity growth replaces sim.state (and its extra arrays)
        if self._group is not None:  # this tool's element of its drive group's arrays (a view)
            group, k = self._group
            return group.drive_array(sim, key)[k:k + 1]
        return sim.state.extra[f"tool/{self.name}/drive_{key}"]

    def drive_arrays(self, sim) -> tuple:
        # the offset and velocity in sim.state.extra: what a re-run of an interval after a contact-capacity
        # overflow restores; the contact kernels add them to the (zero) prescribed motion
        return self._drive(sim, "offset"), self._drive(sim, "velocity")

    def apply(self, sim) -> None:
        super().apply(sim)
        d = self.drive
        servo = isinstance(d, ServoDrive)
        wp.launch(drive_step, dim=1, device=sim.device, inputs=[
            int(servo), wp.vec3(*self._axis), float(d.target_force) if servo else 0.0,
            float(d.gain) if servo else 0.0, float(d.max_speed) if servo else 0.0,
            float(d.approach_speed) if servo else 0.0, float(d.integral_time) if servo else 0.0,
            wp.vec3(*(d.velocity if not servo else (0.0, 0.0, 0.0))), int(d.start_step),
            float(sim.dt), sim.state.counters, self._total.total_first, self.target_scale],
            outputs=[self._drive(sim, "velocity"), self._drive(sim, "offset"), self._drive(sim, "integral")])
        wp.launch(drive_record, dim=1, device=sim.device, inputs=[
            self.record_every, self._ring_rows, sim.state.counters, self._drive(sim, "offset")], outputs=[self._offset_ring])

    def after_interval(self, sim) -> None:
        slots, done = ring_slots(sim, self.record_every, self._offset_flushed, self._ring_rows)
        if slots is not None:
            self._offset_rows.append(self._offset_ring.numpy()[slots].astype(np.float64))
            self._offset_flushed = done
        super().after_interval(sim)

    def offset_history(self) -> np.ndarray:
        """(S, 3) translation of the tool [m] at the end of each history block (rows as force_history)."""
        self._require_bound()
        return np.concatenate(self._offset_rows) if self._offset_rows else np.zeros((0, 3))

    def offset(self) -> np.ndarray:
        """The tool's translation now [m] (reads the device)."""
        self._require_bound()
        return self._drive(self._sim, "offset").numpy()[0].astype(np.float64)

    def pose(self, t: float):
        raise ToolError(f"tool '{self.name}' is driven on the device: use offset_history(), not pose(t)")

    def parts(self) -> dict[str, str]:
        out = super().parts()
        out[f"tool:{self.name}"] += f", drive={type(self.drive).__name__}"
        return out


class DriveGroup:
    """The drives of a :class:`~warpdem.interactions.tool_group.ToolGroup` whose tools are DrivenTools (or plain
    Tools, at rest), run as one launch a step: each tool's drive as :class:`DrivenTool` runs it (the same
    :func:`drive_law`), reading the group's per-step totals and setting the group's drive arrays. Put it
    right after its group in the simulation's interactions (a DrivenTool alone drives itself right after
    its contacts: the same order). Each DrivenTool's ``offset()``, ``offset_history()`` and its drive's
    state read the group's arrays.

    Args:
        group: The ToolGroup (its tools' drives are read at bind).
    """

    def __init__(self, group):
        self.group = group
        self.name = f"{group.name}_drives"

    def bind(self, sim) -> None:
        g, device = self.group, sim.device
        if g._sim is not sim:
            raise ToolError(f"drive group '{self.name}': its tool group '{g.name}' must come before it in the "
                            "simulation's interactions")
        tools = g.tools
        T = len(tools)
        rows = {k: [] for k in ("servo", "axis", "target", "gain", "max_speed", "approach", "integral_time",
                                "velocity", "start_step")}
        for k, tool in enumerate(tools):
            d = getattr(tool, "drive", None)
            servo = isinstance(d, ServoDrive)
            rows["servo"].append(int(servo))
            rows["axis"].append(tool._axis if d is not None else (0.0, 0.0, 1.0))
            rows["target"].append(float(d.target_force) if servo else 0.0)
            rows["gain"].append(float(d.gain) if servo else 0.0)
            rows["max_speed"].append(float(d.max_speed) if servo else 0.0)
            rows["approach"].append(float(d.approach_speed) if servo else 0.0)
            rows["integral_time"].append(float(d.integral_time) if servo else 0.0)
            rows["velocity"].append(tuple(d.velocity) if isinstance(d, StartDrive) else (0.0, 0.0, 0.0))
            rows["start_step"].append(int(d.start_step) if d is not None else 0)
            if isinstance(tool, DrivenTool):
                tool._group = (self, k)
                tool._offset_rows = []
        p = DriveGroupParams()
        for key, dtype in (("servo", wp.int32), ("axis", wp.vec3), ("target", float), ("gain", float),
                           ("max_speed", float), ("approach", float), ("integral_time", float),
                           ("velocity", wp.vec3), ("start_step", wp.int32)):
            setattr(p, key, wp.array(rows[key], dtype=dtype, device=device))
        self.target_scale = wp.ones(T, dtype=float, device=device)  # each servo's target is target_force * this
        p.target_scale = self.target_scale
        self._params = p
        self._key = f"toolgroup/{g.name}/drive_integral"
        sim.state.extra[self._key] = wp.zeros(T, dtype=float, device=device)
        self._ring_rows = g._ring_rows
        self._ring = wp.zeros((T, self._ring_rows), dtype=wp.vec3, device=device)
        self._flushed = 0

    def drive_array(self, sim, key: str) -> wp.array:
        """The group's (T,) array of ``key`` ("offset" [m], "velocity" [m/s], "integral" [N s])."""
        if key == "integral":
            return sim.state.extra[self._key]
        offset, velocity = self.group.drive_arrays(sim)
        return offset if key == "offset" else velocity

    def on_rebuild(self, sim) -> None:
        pass

    def apply(self, sim) -> None:
        offset, velocity = self.group.drive_arrays(sim)
        T = len(self.group.tools)
        wp.launch(drive_group_step, dim=T, device=sim.device, inputs=[
            self._params, float(sim.dt), sim.state.counters, self.group.totals[0]],
            outputs=[velocity, offset, sim.state.extra[self._key]])
        wp.launch(drive_group_record, dim=T, device=sim.device, inputs=[
            self.group.record_every, self._ring_rows, sim.state.counters, offset], outputs=[self._ring])

    def after_interval(self, sim) -> None:
        slots, done = ring_slots(sim, self.group.record_every, self._flushed, self._ring_rows)
        if slots is None:
            return
        ring = self._ring.numpy()
        for k, tool in enumerate(self.group.tools):
            if isinstance(tool, DrivenTool):
                tool._offset_rows.append(ring[k, slots].astype(np.float64))
        self._flushed = done

    def parts(self) -> dict[str, str]:
        kinds = sorted({type(getattr(t, "drive", None)).__name__ for t in self.group.tools if hasattr(t, "drive")})
        return {f"drives:{self.group.name}": f"group drive of {len(self.group.tools)} tools ({', '.join(kinds)})"}
