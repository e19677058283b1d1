"""The tools of batched worlds run as one interaction: one launch a step for all their contacts.

::

    builder.add_particles(bed_positions, bed_radii, "soil")
    builder.replicate_world(W - 1)                     # W copies of one settled bed
    tools = [Tool(f"blade{k}", v, t, "steel", motion=ToolMotion(velocity=(speeds[k], 0, 0)), world=k)
             for k in range(W)]
    sim = Simulation(model, dt=2e-5, interactions=[ToolGroup(tools)])
    sim.step(15000)
    tools[3].force_history()                           # as if each tool had run alone

Each :class:`~warpdem.interactions.tool.Tool` run on its own costs about six launches a step (travel check,
contact kernel, three stages of its force total, record), a few microseconds each on a GPU whatever the
number of particles: W tools cost W times that, which is most of a batched step of small worlds
(tools/BENCHMARKS.md, "Batched worlds"). A ToolGroup makes the same launches once for all its tools:
thread i is particle i with the tool of its world, the force totals are one segmented sum
(:class:`warpdem.engine.reduction.SegmentedPairSum`, the order of additions of each tool alone), the
records one launch over the tools. The physics is the Tool's (the same :func:`tool_contact` of
warpdem.kernels.tool_contacts); each tool's force history, mean force and triangle load are read from the
Tool objects as usual, bit for bit those of the tool run alone (tests/test_worlds.py).

Limits (refused with a message): Tools of prescribed motion (driven tools only with a drive for the whole
group, :class:`warpdem.lab.servo.DriveGroup`, which sets the group's drive arrays), one tool of the group
per world, one ``record_every``.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..engine.launches import thread_count
from ..engine.reduction import SegmentedPairSum
from ..kernels.tool_contacts import (
    ToolGroupParams,
    ToolMotionParams,
    tool_group_candidates,
    tool_group_check_travel,
    tool_group_record,
    tool_mark_built,
)
from .tool import Tool, ToolError, ring_slots

__all__ = ["ToolGroup"]


class ToolGroup:
    """Tools of different batched worlds as one interaction (see the module docstring).

    Args:
        tools: The tools, each with its ``world`` set, each in a world of its own.
        name: Name of the group (state arrays, messages).
    """

    def __init__(self, tools, name: str = "tools"):
        self.tools = list(tools)
        self.name = str(name)
        if not self.tools:
            raise ToolError(f"tool group '{self.name}': give it at least one tool")
        for tool in self.tools:
            if not isinstance(tool, Tool) or (type(tool) is not Tool and not getattr(tool, "groupable", False)):
                raise ToolError(f"tool group '{self.name}': tool '{getattr(tool, 'name', tool)}' is a "
                                f"{type(tool).__name__}; a group runs Tools (and driven tools with a group drive, "
                                "warpdem.lab.servo.DriveGroup)")
            if tool.world is None:
                raise ToolError(f"tool group '{self.name}': tool '{tool.name}' has no world: "
                                "give each tool of a group its world (Tool(..., world=k))")
        worlds = [t.world for t in self.tools]
        if len(set(worlds)) != len(worlds):
            raise ToolError(f"tool group '{self.name}': two tools in one world ({worlds}): a group holds one "
                            "tool a world; put the others in a second group")
        every = {t.record_every for t in self.tools}
        if len(every) != 1:
            raise ToolError(f"tool group '{self.name}': the tools record every {sorted(every)} steps: "
                            "a group needs one record_every")
        self.record_every = every.pop()
        self._sim = None

    # Interaction protocol ----------------------------------------------------------------
    def bind(self, sim) -> None:
        model, device = sim.model, sim.device
        for tool in self.tools:
            tool.prepare(sim)
        self._sim = sim
        n, T = model.particle_count, len(self.tools)
        faces = np.cumsum([0] + [len(t.triangles) for t in self.tools])
        world_tool = np.full(model.world_count, -1, dtype=np.int32)
        for k, tool in enumerate(self.tools):
            world_tool[tool.world] = k
        g = ToolGroupParams()
        g.mesh = wp.array([t.mesh.id for t in self.tools], dtype=wp.uint64, device=device)
        g.motion = wp.array([t.motion.params(t.reference_point) for t in self.tools], dtype=ToolMotionParams,
                            device=device)
        g.material = wp.array([t.material_index for t in self.tools], dtype=wp.int32, device=device)
        g.face_offset = wp.array(faces[:-1].astype(np.int32), dtype=wp.int32, device=device)
        g.speed_bound = wp.array([t.speed_bound for t in self.tools], dtype=float, device=device)
        g.margin = wp.array([t.margin for t in self.tools], dtype=float, device=device)
        g.world_tool = wp.array(world_tool, dtype=wp.int32, device=device)
        self._params = g
        extra = sim.state.extra
        keys = {k: f"toolgroup/{self.name}/{k}" for k in ("history", "normal", "block_sum", "triangle_load",
                                                           "drive_offset", "drive_velocity")}
        if any(key in extra for key in keys.values()):
            raise ToolError(f"two tool groups are named '{self.name}': give each its own name")
        self._keys = keys
        extra[keys["history"]] = wp.zeros(n, dtype=sim.part_set.history_type, device=device)
        extra[keys["normal"]] = wp.zeros(n, dtype=wp.vec3, device=device)
        extra[keys["block_sum"]] = wp.zeros((T, 2), dtype=wp.vec3, device=device)
        extra[keys["triangle_load"]] = wp.zeros((int(faces[-1]), 3), dtype=wp.int64, device=device)
        # each tool's translation [m] and its velocity [m/s] set on the device by a drive (zero without one:
        # warpdem.lab.servo.DriveGroup drives a group's DrivenTools)
        extra[keys["drive_offset"]] = wp.zeros(T, dtype=wp.vec3, device=device)
        extra[keys["drive_velocity"]] = wp.zeros(T, dtype=wp.vec3, device=device)
        self._near = wp.zeros(n, dtype=wp.int32, device=device)
        self._force = wp.zeros(n, dtype=wp.vec3, device=device)
        self._torque = wp.zeros(n, dtype=wp.vec3, device=device)
        self._total = SegmentedPairSum([t.particle_span for t in self.tools], [t.first for t in self.tools], device)
        self._rebuild = wp.ones(1, dtype=wp.int32, device=device)
        self._built_step = wp.zeros(1, dtype=wp.int32, device=device)
        self._ring_rows = sim.check_interval // self.record_every + 2
        self._ring = wp.zeros((T, self._ring_rows, 2), dtype=wp.vec3, device=device)
        self._rows_flushed = 0
        for k, tool in enumerate(self.tools):
            tool._keys = {"triangle_load": keys["triangle_load"]}
            tool._triangle_rows = slice(int(faces[k]), int(faces[k + 1]))
            tool._rows, tool._rows_flushed = [], 0

    def on_rebuild(self, sim) -> None:
        self._launch_candidates(sim)

    def apply(self, sim) -> None:
        s, m = sim.state, sim.model
        wp.launch(tool_group_check_travel, dim=len(self.tools), device=sim.device, inputs=[
            self._params, s.counters, self._built_step, sim.dt], outputs=[self._rebuild])
        wp.capture_if(self._rebuild, on_true=lambda: self._launch_candidates(sim))
        x = s.extra
        per = sim.particles_per_thread
        inputs = [
            sim.contact_settings, sim.pair_table, self._params, *self.drive_arrays(sim), m.particle_world,
            m.particle_radius, m.particle_mass, m.particle_inertia, m.particle_material, sim.dt, sim.overlap_limit, per,
            s.particle_position, s.particle_velocity, s.particle_angular_velocity, s.counters, self._near,
            x[self._keys["history"]], x[self._keys["normal"]], x[self._keys["triangle_load"]],
            s.particle_force, s.particle_torque,
        ]
        wp.launch(sim.contact_kernels.tool_group_contact_forces, dim=thread_count(m.particle_count, per),
                  device=sim.device, inputs=inputs, outputs=[self._force, self._torque, s.status])
        self._total.launch(self._force, self._torque)
        wp.launch(tool_group_record, dim=len(self.tools), device=sim.device, inputs=[
            self.record_every, self._ring_rows, s.counters, self._total.total_first, self._total.total_second],
            outputs=[x[self._keys["block_sum"]], self._ring])

    def drive_arrays(self, sim) -> tuple:
        """(offset [m], velocity [m/s]) of every tool, (T,) vec3 on the device (in ``sim.state.extra``: looked up at
        each launch, a capacity growth replaces the state)."""
        x = sim.state.extra
        return x[self._keys["drive_offset"]], x[self._keys["drive_velocity"]]

    @property
    def totals(self):
        """The per-step force [N] and torque [N m] of the particles on each tool, (T,) vec3 each (valid after
        this step's :meth:`apply`)."""
        return self._total.total_first, self._total.total_second

    def after_interval(self, sim) -> None:
        """Copy the completed history rows of every tool from the device ring to its Tool (outside any step)."""
        slots, done = ring_slots(sim, self.record_every, self._rows_flushed, self._ring_rows)
        if slots is None:
            return
        ring = self._ring.numpy()
        for k, tool in enumerate(self.tools):
            tool._rows.append(ring[k, slots].reshape(-1, 6).astype(np.float64))
        self._rows_flushed = done

    def parts(self) -> dict[str, str]:
        out = {}
        for tool in self.tools:  # (tools of different worlds may share a name: the key names the world)
            (key, text), = tool.parts().items()
            out[f"{key}[world {tool.world}]"] = f"{text}, group={self.name}"
        return out

    def _launch_candidates(self, sim) -> None:
        s = sim.state
        x = s.extra
        wp.launch(tool_group_candidates, dim=sim.model.particle_count, device=sim.device, inputs=[
            self._params, self.drive_arrays(sim)[0], sim.model.particle_world, float(sim.dt), float(sim.skin),
            sim.model.particle_radius,
            s.particle_position, s.counters], outputs=[
            self._near, x[self._keys["history"]], x[self._keys["normal"]], self._force, self._torque])
        wp.launch(tool_mark_built, dim=1, device=sim.device, inputs=[s.counters, self._built_step, self._rebuild])

