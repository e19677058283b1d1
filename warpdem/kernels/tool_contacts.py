"""Warp kernels of particle-triangle-mesh (tool) contacts. No I/O; launched by warpdem.interactions.tool.

A tool is a ``wp.Mesh`` built once in its own frame (the vertices as given, at t = 0)
and moved by a rigid pose, so its BVH is never refitted. At step k (t = k dt, read
from ``counters[0]`` on the device) a point x0 of the tool is at

    x(t) = R(t) (x0 - pivot) + pivot + v t,    R(t) = rotation by |omega| t about omega,

i.e. the tool translates at v and spins at omega about the pivot, which travels with it; a tool
driven on the device (warpdem.lab.servo) adds the translation ``drive_offset[0]`` [m] that its
drive integrates, moving at ``drive_velocity[0]`` [m/s] (both zero for a prescribed motion). The
surface velocity of the contact point, v + drive velocity + omega x (c - pivot(t)), enters the
contact's relative velocity. Particle centres are taken into the tool frame for the BVH query.

Contact (../shared/PHYSICS.md, "Tool (triangle mesh) contacts"): one contact per
(particle, tool), at the closest point of the whole mesh to the centre
(``wp.mesh_query_point_no_sign``). That point lies on a face, an edge or a vertex; a
particle over an edge or vertex shared by several triangles gets that one point, so seams
count once, and the normal is the closest-feature normal (centre minus closest point),
which turns smoothly over edges and corners. The winding of the triangles is not used,
so a thin or open tool pushes a particle back to the side it is on. The side the particle
approached from is remembered (the last contact normal, in the tool frame): should its
centre ever cross the surface (overlap above its radius), it is pushed back to that side,
never through. A particle in a concave corner that touches two faces at once feels only
the closer one (documented limitation: LIGGGHTS-style per-triangle contacts with
edge/corner de-duplication would be needed there).

The contact law is :func:`contact_pair` with body a = the particle and body b = the
tool (infinite mass, R* = r), exactly as for the plane walls in :mod:`.forces`. Like the
sphere kernels, :func:`tool_contact_forces` is specialised on the contact-law parts
(:func:`define_tool_contact_forces`, built by :mod:`.contact_kernels`); the other kernels
here read no contact law and are defined once.

Gather style: each thread writes only its own particle's force, torque and history.
The per-tool total is a fixed-order reduction (warpdem.engine.reduction, then
:func:`tool_record`), so it is reproducible. The per-triangle load map is accumulated
with int64 fixed-point atomics (quantum ``LOAD_QUANTUM`` N s): integer addition is
associative, so the map too is exact and independent of thread order.
"""

from typing import Any

import warp as wp

from .contact_laws import ContactGeometry, PairTable
from .status import OVERLAP_WITH_TOOL, flag_overlap

wp.set_module_options({"enable_backward": False})

LOAD_QUANTUM = 1.0e-12
"""Impulse quantum of the per-triangle load map [N s]."""
LOAD_SCALE = wp.constant(1.0e12)  # 1 / LOAD_QUANTUM [1/(N s)]


@wp.struct
class ToolMotionParams:
    """Prescribed rigid motion of a tool (see the module docstring)."""

    velocity: wp.vec3  # translation velocity v [m/s]
    angular_velocity: wp.vec3  # omega [rad/s]
    pivot: wp.vec3  # centre of the rotation at t = 0 [m]
    reference_point: wp.vec3  # point (at t = 0) about which the torque is reported [m]


@wp.func
def tool_rotation(motion: ToolMotionParams, t: float):
    """R(t) as a quaternion: rotation by |omega| t about omega (identity for omega = 0)."""
    rate = wp.length(motion.angular_velocity)
    if rate > 0.0:
        return wp.quat_from_axis_angle(motion.angular_velocity / rate, rate * t)
    return wp.quat_identity()


@wp.func
def tool_translation(motion: ToolMotionParams, q: wp.quat, t: float):
    """T(t) with x(t) = R(t) x0 + T(t) [m]."""
    return motion.pivot + motion.velocity * t - wp.quat_rotate(q, motion.pivot)


@wp.func
def tool_apart(k: int, tool_history: wp.array(dtype=Any), tool_normal: wp.array(dtype=wp.vec3),
               force_on_tool: wp.array(dtype=wp.vec3), torque_on_tool: wp.array(dtype=wp.vec3)):
    """The tool's particle k does not touch the tool: no reaction, and its tool history dropped (written only
    if there is one)."""
    force_on_tool[k] = wp.vec3(0.0)
    torque_on_tool[k] = wp.vec3(0.0)
    if wp.length_sq(tool_normal[k]) > 0.0:
        tool_history[k] = tool_history.dtype()
        tool_normal[k] = wp.vec3(0.0)


@wp.kernel
def tool_candidates(
    # Model:
    mesh: wp.uint64,
    motion: ToolMotionParams,
    drive_offset: wp.array(dtype=wp.vec3),
    first: int,
    dt: float,
    reach: float,
    particle_radius: wp.array(dtype=float),
    # State in:
    particle_position: wp.array(dtype=wp.vec3),
    counters: wp.array(dtype=wp.int32),
    # Out:
    near: wp.array(dtype=wp.int32),
    tool_history: wp.array(dtype=Any),
    tool_normal: wp.array(dtype=wp.vec3),
    force_on_tool: wp.array(dtype=wp.vec3),
    torque_on_tool: wp.array(dtype=wp.vec3),
):
    """near[k] = 1 if the centre of particle i = first + k is within r + reach [m] of the tool now (the tool
    acts on particles first .. first + launch size - 1: its world; its own arrays are indexed by k). A particle
    that is not near gets its reaction on the tool and its tool history zeroed here, so that
    :func:`tool_contact_forces` need not look at it until the next search."""
    k = wp.tid()
    i = first + k
    t = float(counters[0]) * dt
    q = tool_rotation(motion, t)
    x_local = wp.quat_rotate_inv(q, particle_position[i] - (tool_translation(motion, q, t) + drive_offset[0]))
    query = wp.mesh_query_point_no_sign(mesh, x_local, particle_radius[i] + reach)
    if query.result:
        near[k] = 1
    else:
        near[k] = 0
        tool_apart(k, tool_history, tool_normal, force_on_tool, torque_on_tool)


@wp.kernel
def tool_mark_built(counters: wp.array(dtype=wp.int32), built_step: wp.array(dtype=wp.int32),
                    rebuild: wp.array(dtype=wp.int32)):
    """Remember the step of the candidate build and clear the tool's rebuild flag."""
    built_step[0] = counters[0]
    rebuild[0] = 0


@wp.kernel
def tool_check_travel(counters: wp.array(dtype=wp.int32), built_step: wp.array(dtype=wp.int32), dt: float,
                      speed_bound: float, margin: float, rebuild: wp.array(dtype=wp.int32)):
    """Ask for a candidate rebuild once the tool may have moved ``margin`` [m] since the last one.

    ``speed_bound`` [m/s] bounds the speed of every tool point (|v| + |omega| max |x0 - pivot|).
    """
    if float(counters[0] - built_step[0]) * dt * speed_bound > margin:
        rebuild[0] = 1


def define_tool_contact_forces(part_set, contact_pair: wp.Function, module: wp.Module):
    """:func:`tool_contact_forces` (one tool) and :func:`tool_group_contact_forces` (a group of tools, one per
    batched world) for the parts ``part_set`` (warpdem.contact.compose.PartSet), registered in ``module``;
    ``contact_pair`` is the composed law of the same parts. Both evaluate one contact with :func:`tool_contact`."""
    SettingsVec = part_set.settings_type
    HistoryVec = part_set.history_type
    keeps_history = part_set.history_size > 0

    @wp.func(module=module)
    def tool_contact(
        settings: SettingsVec,
        table: PairTable,
        mesh: wp.uint64,
        motion: ToolMotionParams,
        drive_offset: wp.vec3,
        drive_velocity: wp.vec3,
        tool_material: int,
        i: int,
        k: int,
        face_offset: int,
        particle_radius: wp.array(dtype=float),
        particle_mass: wp.array(dtype=float),
        particle_inertia: wp.array(dtype=float),
        particle_material: wp.array(dtype=wp.int32),
        dt: float,
        overlap_limit: float,
        particle_position: wp.array(dtype=wp.vec3),
        particle_velocity: wp.array(dtype=wp.vec3),
        particle_angular_velocity: wp.array(dtype=wp.vec3),
        step: int,
        tool_history: wp.array(dtype=HistoryVec),
        tool_normal: wp.array(dtype=wp.vec3),
        triangle_load: wp.array2d(dtype=wp.int64),
        particle_force: wp.array(dtype=wp.vec3),
        particle_torque: wp.array(dtype=wp.vec3),
        force_on_tool: wp.array(dtype=wp.vec3),
        torque_on_tool: wp.array(dtype=wp.vec3),
        status: wp.array(dtype=wp.int32),
    ):
        """The contact of particle i with the tool (its slot k in the tool's arrays; its triangles' rows of
        ``triangle_load`` start at ``face_offset``): adds the force and torque to the particle, writes the
        reaction on the tool, or clears the slot when apart."""
        in_contact = int(0)
        t = float(step) * dt
        q = tool_rotation(motion, t)
        shift = tool_translation(motion, q, t) + drive_offset
        x = particle_position[i]
        r = particle_radius[i]
        x_local = wp.quat_rotate_inv(q, x - shift)
        query = wp.mesh_query_point_no_sign(mesh, x_local, r)
        if query.result:
            c_local = wp.mesh_eval_position(mesh, query.face, query.u, query.v)
            d_local = x_local - c_local
            dist = wp.length(d_local)
            n_prev = tool_normal[k]
            overlap = r - dist
            n_local = wp.vec3(0.0)
            if dist > 1.0e-6 * r:
                n_local = d_local / dist
                if wp.dot(n_local, n_prev) < 0.0 and dist < 0.5 * r:
                    # the centre has crossed the surface: push it back to the side it came from.
                    # (A flip with the centre still far from the surface is no crossing: in an
                    # acute concave corner the closest point jumps between faces whose normals
                    # are more than 90 degrees apart; that contact is taken as it is.)
                    n_local = -n_local
                    overlap = r + dist
            else:
                n_local = wp.mesh_eval_face_normal(mesh, query.face)
                if wp.dot(n_local, n_prev) < 0.0:
                    n_local = -n_local
            if overlap > 0.0:
                in_contact = 1
                n = wp.quat_rotate(q, n_local)
                contact = wp.quat_rotate(q, c_local) + shift
                g = ContactGeometry()
                g.n = n
                g.overlap = overlap
                g.arm_a = wp.max(r - overlap, 0.0)
                omega = particle_angular_velocity[i]
                # velocity of the tool surface at the contact point
                centre = motion.pivot + motion.velocity * t + drive_offset
                v_tool = motion.velocity + drive_velocity + wp.cross(motion.angular_velocity, contact - centre)
                g.v_rel = particle_velocity[i] + wp.cross(omega, -g.arm_a * n) - v_tool
                g.omega_rel = omega - motion.angular_velocity
                m = particle_mass[i]
                g.radius_eff = r
                g.radius_a = r
                g.mass_eff = m
                g.rolling_inertia = particle_inertia[i] + m * r * r
                g.spin_inertia = particle_inertia[i]
                g.dt = dt
                pair = particle_material[i] * table.material_count + tool_material
                f, ta, tb, h = contact_pair(settings, table, pair, g, tool_history[k])
                particle_force[i] = particle_force[i] + f
                particle_torque[i] = particle_torque[i] + ta
                if wp.static(keeps_history):
                    tool_history[k] = h
                tool_normal[k] = n_local
                reference = wp.quat_rotate(q, motion.reference_point) + shift
                force_on_tool[k] = -f
                torque_on_tool[k] = wp.cross(contact - reference, -f) + tb
                impulse = wp.quat_rotate_inv(q, -f) * (dt * LOAD_SCALE)
                for c in range(3):
                    wp.atomic_add(triangle_load, face_offset + query.face, c, wp.int64(wp.round(impulse[c])))
                if overlap > overlap_limit * r:
                    flag_overlap(status, step, i, overlap / r, OVERLAP_WITH_TOOL)
        if in_contact == 0:
            tool_apart(k, tool_history, tool_normal, force_on_tool, torque_on_tool)

    @wp.kernel(name="tool_contact_forces", module=module)
    def tool_contact_forces(
        # Model:
        settings: SettingsVec,
        table: PairTable,
        mesh: wp.uint64,
        motion: ToolMotionParams,
        drive_offset: wp.array(dtype=wp.vec3),
        drive_velocity: wp.array(dtype=wp.vec3),
        tool_material: int,
        first: int,
        particle_radius: wp.array(dtype=float),
        particle_mass: wp.array(dtype=float),
        particle_inertia: wp.array(dtype=float),
        particle_material: wp.array(dtype=wp.int32),
        dt: float,
        overlap_limit: float,
        particles_per_thread: int,
        # State in:
        particle_position: wp.array(dtype=wp.vec3),
        particle_velocity: wp.array(dtype=wp.vec3),
        particle_angular_velocity: wp.array(dtype=wp.vec3),
        counters: wp.array(dtype=wp.int32),
        near: wp.array(dtype=wp.int32),
        # State in/out:
        tool_history: wp.array(dtype=HistoryVec),
        tool_normal: wp.array(dtype=wp.vec3),
        triangle_load: wp.array2d(dtype=wp.int64),
        particle_force: wp.array(dtype=wp.vec3),
        particle_torque: wp.array(dtype=wp.vec3),
        # Out:
        force_on_tool: wp.array(dtype=wp.vec3),
        torque_on_tool: wp.array(dtype=wp.vec3),
        status: wp.array(dtype=wp.int32),
    ):
        """Adds each particle's tool contact to its force and torque; writes the reaction on the tool.

        The tool acts on particles i = first + k for the launch's k (its world's range); its own arrays
        (near, tool_history, tool_normal, force_on_tool, torque_on_tool) are indexed by k.
        tool_history: the contact's history record (world frame; warpdem.contact.compose); tool_normal:
        last contact normal in the tool frame [-] (zero when apart); triangle_load: impulse on
        each triangle in the tool frame, in units of LOAD_QUANTUM [N s]; force_on_tool [N] and
        torque_on_tool [N m] (about the moving reference point): this particle's reaction.
        Thread t takes k = t n .. t n + n - 1, n = ``particles_per_thread`` (warpdem.engine.launches).
        """
        start = wp.tid() * particles_per_thread
        for k in range(start, wp.min(start + particles_per_thread, near.shape[0])):
            if near[k] != 0:  # (zeroed by tool_candidates when it found the particle not near)
                tool_contact(settings, table, mesh, motion, drive_offset[0], drive_velocity[0], tool_material,
                             first + k, k, 0, particle_radius, particle_mass, particle_inertia, particle_material,
                             dt, overlap_limit, particle_position, particle_velocity, particle_angular_velocity,
                             counters[0], tool_history, tool_normal, triangle_load, particle_force,
                             particle_torque, force_on_tool, torque_on_tool, status)

    @wp.kernel(name="tool_group_contact_forces", module=module)
    def tool_group_contact_forces(
        # Model:
        settings: SettingsVec,
        table: PairTable,
        group: ToolGroupParams,
        drive_offset: wp.array(dtype=wp.vec3),
        drive_velocity: wp.array(dtype=wp.vec3),
        particle_world: wp.array(dtype=wp.int32),
        particle_radius: wp.array(dtype=float),
        particle_mass: wp.array(dtype=float),
        particle_inertia: wp.array(dtype=float),
        particle_material: wp.array(dtype=wp.int32),
        dt: float,
        overlap_limit: float,
        particles_per_thread: int,
        # State in:
        particle_position: wp.array(dtype=wp.vec3),
        particle_velocity: wp.array(dtype=wp.vec3),
        particle_angular_velocity: wp.array(dtype=wp.vec3),
        counters: wp.array(dtype=wp.int32),
        near: wp.array(dtype=wp.int32),
        # State in/out:
        tool_history: wp.array(dtype=HistoryVec),
        tool_normal: wp.array(dtype=wp.vec3),
        triangle_load: wp.array2d(dtype=wp.int64),
        particle_force: wp.array(dtype=wp.vec3),
        particle_torque: wp.array(dtype=wp.vec3),
        # Out:
        force_on_tool: wp.array(dtype=wp.vec3),
        torque_on_tool: wp.array(dtype=wp.vec3),
        status: wp.array(dtype=wp.int32),
    ):
        """:func:`tool_contact_forces` for every tool of a group at once: particle i's tool is the one of its world
        (``group.world_tool``, -1: none); the group's arrays are indexed by particle, the drive offset [m] and
        velocity [m/s] by tool (zero for a prescribed motion). Thread t takes the particles t n .. t n + n - 1,
        n = ``particles_per_thread`` (warpdem.engine.launches)."""
        start = wp.tid() * particles_per_thread
        for i in range(start, wp.min(start + particles_per_thread, near.shape[0])):
            tool = group.world_tool[particle_world[i]]
            if tool >= 0 and near[i] != 0:
                tool_contact(settings, table, group.mesh[tool], group.motion[tool], drive_offset[tool],
                             drive_velocity[tool], group.material[tool], i, i, group.face_offset[tool],
                             particle_radius, particle_mass, particle_inertia, particle_material, dt, overlap_limit,
                             particle_position, particle_velocity, particle_angular_velocity, counters[0],
                             tool_history, tool_normal, triangle_load, particle_force, particle_torque,
                             force_on_tool, torque_on_tool, status)

    return tool_contact_forces, tool_group_contact_forces


@wp.struct
class ToolGroupParams:
    """The tools of a group (one per batched world; warpdem.interactions.tool_group), indexed by tool."""

    mesh: wp.array(dtype=wp.uint64)  # BVH ids
    motion: wp.array(dtype=ToolMotionParams)
    material: wp.array(dtype=wp.int32)  # index in the pair table
    face_offset: wp.array(dtype=wp.int32)  # first row of the tool's triangles in the group's triangle_load
    speed_bound: wp.array(dtype=float)  # [m/s], as tool_check_travel
    margin: wp.array(dtype=float)  # [m]
    world_tool: wp.array(dtype=wp.int32)  # tool of each world, -1 where none


@wp.kernel
def tool_group_candidates(
    group: ToolGroupParams,
    drive_offset: wp.array(dtype=wp.vec3),
    particle_world: wp.array(dtype=wp.int32),
    dt: float,
    skin: float,
    particle_radius: wp.array(dtype=float),
    particle_position: wp.array(dtype=wp.vec3),
    counters: wp.array(dtype=wp.int32),
    # Out:
    near: wp.array(dtype=wp.int32),
    tool_history: wp.array(dtype=Any),
    tool_normal: wp.array(dtype=wp.vec3),
    force_on_tool: wp.array(dtype=wp.vec3),
    torque_on_tool: wp.array(dtype=wp.vec3),
):
    """:func:`tool_candidates` for every tool of a group (thread i: particle i and the tool of its world;
    each tool's reach is skin + its margin [m])."""
    i = wp.tid()
    tool = group.world_tool[particle_world[i]]
    if tool < 0:
        return
    motion = group.motion[tool]
    t = float(counters[0]) * dt
    q = tool_rotation(motion, t)
    x_local = wp.quat_rotate_inv(q, particle_position[i] - (tool_translation(motion, q, t) + drive_offset[tool]))
    query = wp.mesh_query_point_no_sign(group.mesh[tool], x_local, particle_radius[i] + skin + group.margin[tool])
    if query.result:
        near[i] = 1
    else:
        near[i] = 0
        tool_apart(i, tool_history, tool_normal, force_on_tool, torque_on_tool)


@wp.kernel
def tool_group_check_travel(group: ToolGroupParams, counters: wp.array(dtype=wp.int32),
                            built_step: wp.array(dtype=wp.int32), dt: float, rebuild: wp.array(dtype=wp.int32)):
    """:func:`tool_check_travel` for tool ``tid`` of a group: the group's candidates are searched again once any
    of its tools may have moved its margin [m] since the last search (a search of a particle that did not
    need one changes nothing: a particle in contact is always near)."""
    k = wp.tid()
    if float(counters[0] - built_step[0]) * dt * group.speed_bound[k] > group.margin[k]:
        rebuild[0] = 1


@wp.func
def record_block(record_every: int, ring_rows: int, step: int, f_sum: wp.vec3, g_sum: wp.vec3):
    """The history block rule: (ring row of the block that ends with this step, or -1; the block's means of
    the force [N] and torque [N m] sums; the sums to carry on: zero after a block's end)."""
    row = int(-1)
    f_mean = wp.vec3(0.0)
    g_mean = wp.vec3(0.0)
    done = step + 1
    if done % record_every == 0:
        row = (done / record_every - 1) % ring_rows
        scale = 1.0 / float(record_every)
        f_mean = f_sum * scale
        g_mean = g_sum * scale
        f_sum = wp.vec3(0.0)
        g_sum = wp.vec3(0.0)
    return row, f_mean, g_mean, f_sum, g_sum


@wp.kernel
def tool_record(
    record_every: int,
    ring_rows: int,
    counters: wp.array(dtype=wp.int32),
    total_force: wp.array(dtype=wp.vec3),
    total_torque: wp.array(dtype=wp.vec3),
    block_sum: wp.array(dtype=wp.vec3),
    ring: wp.array2d(dtype=wp.vec3),
):
    """Adds this step's total (force [N] and torque [N m] on the tool) to the block sum; at a block's end writes its mean.

    block_sum: [sum of force [N], sum of torque [N m]] over the steps of the current block.
    ring: (rows, 2) block means, row q of the run in slot q % rows; block q ends after
    step (q + 1) record_every - 1.
    """
    row, f_mean, g_mean, f_sum, g_sum = record_block(record_every, ring_rows, counters[0],
                                                     block_sum[0] + total_force[0], block_sum[1] + total_torque[0])
    if row >= 0:
        ring[row, 0] = f_mean
        ring[row, 1] = g_mean
    block_sum[0] = f_sum
    block_sum[1] = g_sum


@wp.kernel
def tool_group_record(
    record_every: int,
    ring_rows: int,
    counters: wp.array(dtype=wp.int32),
    total_force: wp.array(dtype=wp.vec3),
    total_torque: wp.array(dtype=wp.vec3),
    block_sum: wp.array2d(dtype=wp.vec3),
    ring: wp.array3d(dtype=wp.vec3),
):
    """:func:`tool_record` for tool ``tid`` of a group: its total is ``total_*[tid]``, its block sum
    ``block_sum[tid]``, its ring ``ring[tid]``."""
    k = wp.tid()
    row, f_mean, g_mean, f_sum, g_sum = record_block(record_every, ring_rows, counters[0],
                                                     block_sum[k, 0] + total_force[k], block_sum[k, 1] + total_torque[k])
    if row >= 0:
        ring[k, row, 0] = f_mean
        ring[k, row, 1] = g_mean
    block_sum[k, 0] = f_sum
    block_sum[k, 1] = g_sum
