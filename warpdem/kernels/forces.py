"""Warp kernels of the sphere-sphere and sphere-wall contact forces (gather style, no atomics).

Three ways to the forces (the same physics; float32 sums in another order):

- :func:`contact_forces`: one thread per particle sums the contacts in its own neighbour
  list and against every wall, and writes its own force, torque and contact history. A
  pair is evaluated with the lower index as body ``a`` (see contact_laws), so both owners
  of a pair compute identical numbers: forces are exact negatives, histories stay equal.
  Each pair is evaluated twice.
- :func:`pair_forces` then :func:`gather_forces`: each pair is evaluated once, by its
  lower-index owner ``a``, which keeps the pair's history (the other owner's copy is then
  stale and never read), sums the force and torque on itself with its walls, and stores
  the force on a and the torque on b in the pair's slot (zero while apart). The gather
  adds to each particle the negated force and the torque stored in the slots of its
  lower-index partners, found through ``neighbor_mirror`` (lists are sorted by index,
  lower partners first, see kernels.neighbors). It costs a pass, and a store and a load
  of two vectors per pair in contact. On the CPU (``serial_scatter``) there is no gather: Warp's
  CPU backend runs a kernel's threads one after another in index order, so thread i may add a
  pair's negated force and torque to its higher-index partner j directly (j's thread runs later
  and starts from what its lower partners added): a fixed order, run to run, with no atomics.
- :func:`slot_forces` then :func:`gather_slot_forces`: one thread per list slot (s, i)
  evaluates that pair as in :func:`contact_forces` (both owners, body a the lower index) and
  stores particle i's share in the slot; one thread per particle then sums its slots in
  order and adds its walls. Many more threads than particles: a GPU hides the latency of
  the partner's loads where a bed has too few particles to fill the card.

The kernels that evaluate contacts are specialised on the contact-law parts:
:func:`define_sphere_kernels` defines them for one part set; the orchestration gets them
from :func:`warpdem.kernels.contact_kernels.contact_kernels`. :func:`gather_forces` reads no
contact law and is defined once.
"""

from typing import NamedTuple

import warp as wp

from .contact_laws import ContactGeometry, PairTable
from .status import OVERLAP_WITH_PARTICLE, OVERLAP_WITH_WALL, flag_overlap

wp.set_module_options({"enable_backward": False})

PairLoad = wp.types.vector(length=6, dtype=float)
"""A pair's force on a [N] (0-2) and torque on b [N m] (3-5), side by side: the gather reads one line."""

@wp.func
def pair_gap(particle_position: wp.array(dtype=wp.vec3), particle_radius: wp.array(dtype=float), a: int, b: int):
    """d = x_a - x_b [m], |d| [m] and the overlap r_a + r_b - |d| [m] of the pair (a, b)."""
    d = particle_position[a] - particle_position[b]
    dist = wp.length(d)
    return d, dist, particle_radius[a] + particle_radius[b] - dist


@wp.func
def sphere_geometry(
    particle_velocity: wp.array(dtype=wp.vec3),
    particle_angular_velocity: wp.array(dtype=wp.vec3),
    particle_mass: wp.array(dtype=float),
    particle_inertia: wp.array(dtype=float),
    a: int,
    b: int,
    ra: float,
    rb: float,
    d: wp.vec3,
    dist: float,
    overlap: float,
    dt: float,
):
    """The contact of spheres a and b seen from a (kernels.contact_laws.ContactGeometry): d = x_a - x_b [m],
    |d| [m], overlap [m] (< 0: the gap of a pair apart), radii [m], time step [s]."""
    g = ContactGeometry()
    g.n = d / dist
    g.overlap = overlap
    g.arm_a = ra - 0.5 * overlap
    g.arm_b = rb - 0.5 * overlap
    wa = particle_angular_velocity[a]
    wb = particle_angular_velocity[b]
    g.v_rel = (particle_velocity[a] + wp.cross(wa, -g.arm_a * g.n)) - (
        particle_velocity[b] + wp.cross(wb, g.arm_b * g.n))
    g.omega_rel = wa - wb
    ma = particle_mass[a]
    mb = particle_mass[b]
    ia = particle_inertia[a] + ma * ra * ra
    ib = particle_inertia[b] + mb * rb * rb
    g.radius_eff = ra * rb / (ra + rb)
    g.radius_a = ra
    g.radius_b = rb
    g.mass_eff = ma * mb / (ma + mb)
    g.rolling_inertia = ia * ib / (ia + ib)
    ca = particle_inertia[a]
    cb = particle_inertia[b]
    g.spin_inertia = ca * cb / (ca + cb)
    g.dt = dt
    return g


@wp.func
def touching(dist: float, overlap: float):
    """1 if a pair at centre distance ``dist`` [m] with this overlap [m] is in contact."""
    return overlap > 0.0 and dist > 0.0


@wp.kernel
def gather_forces(
    neighbor_index: wp.array2d(dtype=wp.int32),
    neighbor_lower: wp.array(dtype=wp.int32),
    neighbor_mirror: wp.array2d(dtype=wp.int32),
    pair_load: wp.array2d(dtype=PairLoad),
    # In/out:
    particle_force: wp.array(dtype=wp.vec3),
    particle_torque: wp.array(dtype=wp.vec3),
):
    """Second pass: particle i adds the pairs with its lower-index partners j, read from the
    partner's slot (the mirror slot; zero while the pair is apart), in slot order."""
    i = wp.tid()
    lower = neighbor_lower[i]
    if lower > 0:
        force = particle_force[i]
        torque = particle_torque[i]
        for s in range(lower):
            m = neighbor_mirror[s, i]
            if m >= 0:
                j = neighbor_index[s, i]
                load = pair_load[m, j]
                force -= wp.vec3(load[0], load[1], load[2])
                torque += wp.vec3(load[3], load[4], load[5])
        particle_force[i] = force
        particle_torque[i] = torque


class SphereKernels(NamedTuple):
    """The sphere-sphere and sphere-wall kernels of one part set (see the module docstring)."""

    contact_forces: wp.Kernel
    pair_forces: wp.Kernel
    slot_forces: wp.Kernel
    gather_slot_forces: wp.Kernel


def define_sphere_kernels(part_set, contact_pair: wp.Function, module: wp.Module,
                          contact_apart: wp.Function | None = None) -> SphereKernels:
    """The part-dependent functions and kernels of this module for the parts ``part_set``
    (warpdem.contact.compose.PartSet), registered in ``module``; ``contact_pair`` is the composed law of
    the same parts (warpdem.contact.compose.define_contact_pair), ``contact_apart`` their law for two
    spheres apart (warpdem.contact.compose.define_contact_apart; None if no part acts apart: the
    kernels are then those of a law that acts in contact only, compiled from the very same code)."""
    SettingsVec = part_set.settings_type
    HistoryVec = part_set.history_type
    keeps_history = part_set.history_size > 0
    lanes = part_set.history_size
    acts_apart = contact_apart is not None
    # pairs apart with an empty record are skipped where every apart stage needs one (a bridge formed at contact)
    apart_gated = acts_apart and part_set.apart_needs_record and keeps_history
    contact_apart = contact_apart or contact_pair  # (never called unless acts_apart: wp.static branch)

    @wp.func(module=module)
    def has_history(h: HistoryVec):
        """1 if any lane of the record is non-zero."""
        nonzero = int(0)
        for k in range(wp.static(lanes)):
            if h[k] != 0.0:
                nonzero = 1
        return nonzero

    @wp.func(module=module)
    def sphere_pair(
        settings: SettingsVec,
        table: PairTable,
        particle_radius: wp.array(dtype=float),
        particle_mass: wp.array(dtype=float),
        particle_inertia: wp.array(dtype=float),
        particle_material: wp.array(dtype=wp.int32),
        dt: float,
        overlap_limit: float,
        step: int,
        particle_position: wp.array(dtype=wp.vec3),
        particle_velocity: wp.array(dtype=wp.vec3),
        particle_angular_velocity: wp.array(dtype=wp.vec3),
        a: int,
        b: int,
        s: int,
        i: int,
        contact_history: wp.array2d(dtype=HistoryVec),
        status: wp.array(dtype=wp.int32),
    ):
        """The pair (a < b) held in slot s of particle i's list: force on a, torques on a and b
        (zero when apart) and 1 if they touch (:func:`touching`); updates the slot's history and
        flags an overlap above the limit. With parts that act apart (``acts_apart``) a pair apart
        is evaluated by ``contact_apart`` (overlap = -gap; only if its record is not empty where
        the parts need one, ``apart_gated``) and then counts as touching (it may carry a load);
        its record keeps the lanes kept while apart."""
        d, dist, overlap = pair_gap(particle_position, particle_radius, a, b)
        ra = particle_radius[a]
        rb = particle_radius[b]
        f = wp.vec3(0.0)
        ta = wp.vec3(0.0)
        tb = wp.vec3(0.0)
        touch = touching(dist, overlap)
        if touch:
            g = sphere_geometry(particle_velocity, particle_angular_velocity, particle_mass, particle_inertia, a, b,
                                ra, rb, d, dist, overlap, dt)
            pair = particle_material[a] * table.material_count + particle_material[b]
            f, ta, tb, h = contact_pair(settings, table, pair, g, contact_history[s, i])
            if wp.static(keeps_history):
                contact_history[s, i] = h
            ratio = overlap / wp.min(ra, rb)
            if ratio > overlap_limit:
                flag_overlap(status, step, i, ratio, OVERLAP_WITH_PARTICLE)
        elif wp.static(acts_apart):
            evaluate = dist > 0.0
            if wp.static(apart_gated):
                evaluate = evaluate and has_history(contact_history[s, i]) != 0
            if evaluate:
                # apart, still listed: only the parts that act apart (same geometry, overlap = -gap < 0)
                g = sphere_geometry(particle_velocity, particle_angular_velocity, particle_mass, particle_inertia, a,
                                    b, ra, rb, d, dist, overlap, dt)
                pair = particle_material[a] * table.material_count + particle_material[b]
                f, ta, tb, h = contact_apart(settings, table, pair, g, contact_history[s, i])
                contact_history[s, i] = h
                touch = True
        else:
            # the pair is apart: its history is dropped (written only if there is one)
            if wp.static(keeps_history):
                if has_history(contact_history[s, i]):
                    contact_history[s, i] = HistoryVec()
        return f, ta, tb, touch

    @wp.func(module=module)
    def wall_contacts(
        settings: SettingsVec,
        table: PairTable,
        particle_radius: wp.array(dtype=float),
        particle_mass: wp.array(dtype=float),
        particle_inertia: wp.array(dtype=float),
        particle_material: wp.array(dtype=wp.int32),
        wall_count: int,
        wall_point: wp.array(dtype=wp.vec3),
        wall_normal: wp.array(dtype=wp.vec3),
        wall_material: wp.array(dtype=wp.int32),
        dt: float,
        overlap_limit: float,
        step: int,
        particle_position: wp.array(dtype=wp.vec3),
        particle_velocity: wp.array(dtype=wp.vec3),
        particle_angular_velocity: wp.array(dtype=wp.vec3),
        wall_near: wp.array(dtype=wp.int32),
        wall_history: wp.array2d(dtype=HistoryVec),
        status: wp.array(dtype=wp.int32),
        i: int,
        force_in: wp.vec3,
        torque_in: wp.vec3,
    ):
        """Adds particle i's wall contacts to (force_in, torque_in), wall by wall: body a is the
        particle, b the wall (infinite mass, R* = r). Only walls whose bit is set in wall_near
        (at the neighbour-list build) are looked at."""
        force = force_in
        torque = torque_in
        x = particle_position[i]
        r = particle_radius[i]
        m = particle_mass[i]
        near = wall_near[i]
        for w in range(wall_count):
            if (near >> w) == 0:
                break  # no wall from w on is within reach (most particles: none at all)
            if (near >> w) & 1 == 0:
                continue
            n = wall_normal[w]
            dist = wp.dot(x - wall_point[w], n)
            overlap = r - dist
            if overlap > 0.0:
                g = ContactGeometry()
                g.n = n
                g.overlap = overlap
                g.arm_a = r - overlap
                omega = particle_angular_velocity[i]
                g.v_rel = particle_velocity[i] + wp.cross(omega, -g.arm_a * n)
                g.omega_rel = omega
                g.radius_eff = r
                g.radius_a = r
                g.mass_eff = m
                g.rolling_inertia = particle_inertia[i] + m * r * r
                g.spin_inertia = particle_inertia[i]
                g.dt = dt
                pair = particle_material[i] * table.material_count + wall_material[w]
                f, ta, tb, h = contact_pair(settings, table, pair, g, wall_history[w, i])
                force += f
                torque += ta
                if wp.static(keeps_history):
                    wall_history[w, i] = h
                if overlap > overlap_limit * r:
                    flag_overlap(status, step, i, overlap / r, OVERLAP_WITH_WALL)
            elif wp.static(keeps_history):
                wall_history[w, i] = HistoryVec()
        return force, torque

    @wp.func(module=module)
    def particle_contact_forces(
        settings: SettingsVec,
        table: PairTable,
        particle_radius: wp.array(dtype=float),
        particle_mass: wp.array(dtype=float),
        particle_inertia: wp.array(dtype=float),
        particle_material: wp.array(dtype=wp.int32),
        wall_count: int,
        wall_point: wp.array(dtype=wp.vec3),
        wall_normal: wp.array(dtype=wp.vec3),
        wall_material: wp.array(dtype=wp.int32),
        dt: float,
        overlap_limit: float,
        step: int,
        particle_position: wp.array(dtype=wp.vec3),
        particle_velocity: wp.array(dtype=wp.vec3),
        particle_angular_velocity: wp.array(dtype=wp.vec3),
        neighbor_count: wp.array(dtype=wp.int32),
        neighbor_index: wp.array2d(dtype=wp.int32),
        wall_near: wp.array(dtype=wp.int32),
        contact_history: wp.array2d(dtype=HistoryVec),
        wall_history: wp.array2d(dtype=HistoryVec),
        particle_force: wp.array(dtype=wp.vec3),
        particle_torque: wp.array(dtype=wp.vec3),
        status: wp.array(dtype=wp.int32),
        i: int,
    ):
        """Particle i's contacts: each pair of its list (evaluated by both owners) and its walls."""
        force = wp.vec3(0.0)
        torque = wp.vec3(0.0)
        for s in range(neighbor_count[i]):
            j = neighbor_index[s, i]
            f, ta, tb, touch = sphere_pair(settings, table, particle_radius, particle_mass, particle_inertia,
                                           particle_material, dt, overlap_limit, step, particle_position,
                                           particle_velocity, particle_angular_velocity, wp.min(i, j), wp.max(i, j),
                                           s, i, contact_history, status)
            if i < j:
                force += f
                torque += ta
            else:
                force -= f
                torque += tb
        force, torque = wall_contacts(settings, table, particle_radius, particle_mass, particle_inertia,
                                      particle_material, wall_count, wall_point, wall_normal, wall_material, dt,
                                      overlap_limit, step, particle_position, particle_velocity,
                                      particle_angular_velocity, wall_near, wall_history, status, i,
                                      force, torque)
        particle_force[i] = force
        particle_torque[i] = torque

    # at most 64 registers a thread (the compiler takes 71 for Hertz-Mindlin without rolling resistance,
    # 86 with EPSD): 4 blocks of 256 threads per multiprocessor instead of 3 (or 2). Measured
    # (tools/BENCHMARKS.md): H200, specialised kernels, case S 1M 6.32e9 -> 7.20e9 p-steps/s against a
    # cap of 80, case T 0.995 -> 1.008 ns/p-step (even); H100, before the specialisation, the cap of 80
    # against none: S +20 %, T +10 %. With EPSD rolling the cap is unmeasured.
    @wp.kernel(name="contact_forces", module=module, cuda_max_registers=64)
    def contact_forces(
        # Model:
        settings: SettingsVec,
        table: PairTable,
        particle_radius: wp.array(dtype=float),
        particle_mass: wp.array(dtype=float),
        particle_inertia: wp.array(dtype=float),
        particle_material: wp.array(dtype=wp.int32),
        wall_count: int,
        wall_point: wp.array(dtype=wp.vec3),
        wall_normal: wp.array(dtype=wp.vec3),
        wall_material: wp.array(dtype=wp.int32),
        dt: float,
        overlap_limit: float,
        particles_per_thread: int,
        # State in:
        particle_position: wp.array(dtype=wp.vec3),
        particle_velocity: wp.array(dtype=wp.vec3),
        particle_angular_velocity: wp.array(dtype=wp.vec3),
        neighbor_count: wp.array(dtype=wp.int32),
        neighbor_index: wp.array2d(dtype=wp.int32),
        wall_near: wp.array(dtype=wp.int32),
        counters: wp.array(dtype=wp.int32),
        # State in/out:
        contact_history: wp.array2d(dtype=HistoryVec),
        wall_history: wp.array2d(dtype=HistoryVec),
        # State out:
        particle_force: wp.array(dtype=wp.vec3),
        particle_torque: wp.array(dtype=wp.vec3),
        status: wp.array(dtype=wp.int32),
    ):
        """Each pair evaluated by both owners (see the module docstring); thread t takes the particles
        t k .. t k + k - 1, k = ``particles_per_thread`` (warpdem.engine.launches)."""
        step = counters[0]
        first = wp.tid() * particles_per_thread
        for i in range(first, wp.min(first + particles_per_thread, particle_position.shape[0])):
            particle_contact_forces(settings, table, particle_radius, particle_mass, particle_inertia,
                                    particle_material, wall_count, wall_point, wall_normal, wall_material, dt,
                                    overlap_limit, step, particle_position, particle_velocity,
                                    particle_angular_velocity, neighbor_count, neighbor_index, wall_near,
                                    contact_history, wall_history, particle_force, particle_torque, status, i)

    @wp.func(module=module)
    def particle_pair_forces(
        settings: SettingsVec,
        table: PairTable,
        particle_radius: wp.array(dtype=float),
        particle_mass: wp.array(dtype=float),
        particle_inertia: wp.array(dtype=float),
        particle_material: wp.array(dtype=wp.int32),
        wall_count: int,
        wall_point: wp.array(dtype=wp.vec3),
        wall_normal: wp.array(dtype=wp.vec3),
        wall_material: wp.array(dtype=wp.int32),
        dt: float,
        overlap_limit: float,
        serial_scatter: int,
        step: int,
        particle_position: wp.array(dtype=wp.vec3),
        particle_velocity: wp.array(dtype=wp.vec3),
        particle_angular_velocity: wp.array(dtype=wp.vec3),
        neighbor_count: wp.array(dtype=wp.int32),
        neighbor_index: wp.array2d(dtype=wp.int32),
        neighbor_lower: wp.array(dtype=wp.int32),
        wall_near: wp.array(dtype=wp.int32),
        contact_history: wp.array2d(dtype=HistoryVec),
        wall_history: wp.array2d(dtype=HistoryVec),
        pair_load: wp.array2d(dtype=PairLoad),
        particle_force: wp.array(dtype=wp.vec3),
        particle_torque: wp.array(dtype=wp.vec3),
        status: wp.array(dtype=wp.int32),
        i: int,
    ):
        """Particle i's part of :func:`pair_forces`."""
        force = wp.vec3(0.0)
        torque = wp.vec3(0.0)
        if serial_scatter != 0:
            force = particle_force[i]
            torque = particle_torque[i]
        for s in range(neighbor_lower[i], neighbor_count[i]):
            j = neighbor_index[s, i]
            f, ta, tb, touch = sphere_pair(settings, table, particle_radius, particle_mass, particle_inertia,
                                           particle_material, dt, overlap_limit, step, particle_position,
                                           particle_velocity, particle_angular_velocity, i, j, s, i,
                                           contact_history, status)
            if touch:
                force += f
                torque += ta
                if serial_scatter != 0:
                    particle_force[j] = particle_force[j] - f
                    particle_torque[j] = particle_torque[j] + tb
                else:
                    pair_load[s, i] = PairLoad(f[0], f[1], f[2], tb[0], tb[1], tb[2])
            elif serial_scatter == 0 and wp.length_sq(pair_load[s, i]) != 0.0:
                # apart: the slot is zero (written only if it was not; the build zeroes new slots)
                pair_load[s, i] = PairLoad()
        force, torque = wall_contacts(settings, table, particle_radius, particle_mass, particle_inertia,
                                      particle_material, wall_count, wall_point, wall_normal, wall_material, dt,
                                      overlap_limit, step, particle_position, particle_velocity,
                                      particle_angular_velocity, wall_near, wall_history, status, i,
                                      force, torque)
        particle_force[i] = force
        particle_torque[i] = torque

    @wp.kernel(name="pair_forces", module=module)
    def pair_forces(
        # Model:
        settings: SettingsVec,
        table: PairTable,
        particle_radius: wp.array(dtype=float),
        particle_mass: wp.array(dtype=float),
        particle_inertia: wp.array(dtype=float),
        particle_material: wp.array(dtype=wp.int32),
        wall_count: int,
        wall_point: wp.array(dtype=wp.vec3),
        wall_normal: wp.array(dtype=wp.vec3),
        wall_material: wp.array(dtype=wp.int32),
        dt: float,
        overlap_limit: float,
        serial_scatter: int,
        particles_per_thread: int,
        # State in:
        particle_position: wp.array(dtype=wp.vec3),
        particle_velocity: wp.array(dtype=wp.vec3),
        particle_angular_velocity: wp.array(dtype=wp.vec3),
        neighbor_count: wp.array(dtype=wp.int32),
        neighbor_index: wp.array2d(dtype=wp.int32),
        neighbor_lower: wp.array(dtype=wp.int32),
        wall_near: wp.array(dtype=wp.int32),
        counters: wp.array(dtype=wp.int32),
        # State in/out:
        contact_history: wp.array2d(dtype=HistoryVec),
        wall_history: wp.array2d(dtype=HistoryVec),
        # Out:
        pair_load: wp.array2d(dtype=PairLoad),
        particle_force: wp.array(dtype=wp.vec3),
        particle_torque: wp.array(dtype=wp.vec3),
        status: wp.array(dtype=wp.int32),
    ):
        """First pass of the pairs-once path: particle i evaluates the pairs with its higher-index
        partners j (the slots from neighbor_lower[i] on), stores the force on i and the torque on j
        [N, N m] in the pair's slot (zero when apart), and writes the sum of its part of them and
        its walls. With ``serial_scatter`` (1: the CPU only, whose threads run in index order; force
        and torque zeroed before the launch) it adds them to j instead of storing them, and i's sum
        starts from what its lower partners added: no gather follows. Thread t takes the particles
        t k .. t k + k - 1 in index order, k = ``particles_per_thread`` (warpdem.engine.launches)."""
        step = counters[0]
        first = wp.tid() * particles_per_thread
        for i in range(first, wp.min(first + particles_per_thread, particle_position.shape[0])):
            particle_pair_forces(settings, table, particle_radius, particle_mass, particle_inertia, particle_material,
                                 wall_count, wall_point, wall_normal, wall_material, dt, overlap_limit, serial_scatter,
                                 step, particle_position, particle_velocity, particle_angular_velocity, neighbor_count,
                                 neighbor_index, neighbor_lower, wall_near, contact_history, wall_history, pair_load,
                                 particle_force, particle_torque, status, i)

    @wp.kernel(name="slot_forces", module=module)
    def slot_forces(
        # Model:
        settings: SettingsVec,
        table: PairTable,
        particle_radius: wp.array(dtype=float),
        particle_mass: wp.array(dtype=float),
        particle_inertia: wp.array(dtype=float),
        particle_material: wp.array(dtype=wp.int32),
        dt: float,
        overlap_limit: float,
        # State in:
        particle_position: wp.array(dtype=wp.vec3),
        particle_velocity: wp.array(dtype=wp.vec3),
        particle_angular_velocity: wp.array(dtype=wp.vec3),
        neighbor_count: wp.array(dtype=wp.int32),
        neighbor_index: wp.array2d(dtype=wp.int32),
        counters: wp.array(dtype=wp.int32),
        # State in/out:
        contact_history: wp.array2d(dtype=HistoryVec),
        # Out:
        slot_load: wp.array2d(dtype=PairLoad),
        status: wp.array(dtype=wp.int32),
    ):
        """Thread (s, i): the pair in slot s of particle i's list; stores the force [N] and torque [N m]
        on i in slot_load[s, i] (zero when apart)."""
        s, i = wp.tid()
        if s >= neighbor_count[i]:
            return
        j = neighbor_index[s, i]
        f, ta, tb, touch = sphere_pair(settings, table, particle_radius, particle_mass, particle_inertia,
                                       particle_material, dt, overlap_limit, counters[0], particle_position,
                                       particle_velocity, particle_angular_velocity, wp.min(i, j), wp.max(i, j),
                                       s, i, contact_history, status)
        if i < j:
            slot_load[s, i] = PairLoad(f[0], f[1], f[2], ta[0], ta[1], ta[2])
        else:
            slot_load[s, i] = PairLoad(-f[0], -f[1], -f[2], tb[0], tb[1], tb[2])

    @wp.kernel(name="gather_slot_forces", module=module)
    def gather_slot_forces(
        # Model:
        settings: SettingsVec,
        table: PairTable,
        particle_radius: wp.array(dtype=float),
        particle_mass: wp.array(dtype=float),
        particle_inertia: wp.array(dtype=float),
        particle_material: wp.array(dtype=wp.int32),
        wall_count: int,
        wall_point: wp.array(dtype=wp.vec3),
        wall_normal: wp.array(dtype=wp.vec3),
        wall_material: wp.array(dtype=wp.int32),
        dt: float,
        overlap_limit: float,
        # State in:
        particle_position: wp.array(dtype=wp.vec3),
        particle_velocity: wp.array(dtype=wp.vec3),
        particle_angular_velocity: wp.array(dtype=wp.vec3),
        neighbor_count: wp.array(dtype=wp.int32),
        slot_load: wp.array2d(dtype=PairLoad),
        wall_near: wp.array(dtype=wp.int32),
        counters: wp.array(dtype=wp.int32),
        # State in/out:
        wall_history: wp.array2d(dtype=HistoryVec),
        # Out:
        particle_force: wp.array(dtype=wp.vec3),
        particle_torque: wp.array(dtype=wp.vec3),
        status: wp.array(dtype=wp.int32),
    ):
        """Particle i: the sum of its slots (in slot order, as :func:`contact_forces` adds them) and its walls."""
        i = wp.tid()
        force = wp.vec3(0.0)
        torque = wp.vec3(0.0)
        for s in range(neighbor_count[i]):
            load = slot_load[s, i]
            force += wp.vec3(load[0], load[1], load[2])
            torque += wp.vec3(load[3], load[4], load[5])
        force, torque = wall_contacts(settings, table, particle_radius, particle_mass, particle_inertia,
                                      particle_material, wall_count, wall_point, wall_normal, wall_material, dt,
                                      overlap_limit, counters[0], particle_position, particle_velocity,
                                      particle_angular_velocity, wall_near, wall_history, status, i,
                                      force, torque)
        particle_force[i] = force
        particle_torque[i] = torque

    return SphereKernels(contact_forces, pair_forces, slot_forces, gather_slot_forces)
