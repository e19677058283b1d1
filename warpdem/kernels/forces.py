"""Warp kernel of the sphere-sphere and sphere-wall contact forces (gather style, no atomics).

One thread per particle sums the contacts in its own neighbour list and against
every wall, and writes its own force, torque and contact history. A pair is
evaluated with the lower index as body ``a`` (see contact_laws), so both owners of
a pair compute identical numbers: forces are exact negatives, histories stay equal.
"""

import warp as wp

from .contact_laws import ROLLING_EPSD, ContactLawParts, PairTable, contact_pair

wp.set_module_options({"enable_backward": False})

# status slots shared with warpdem.guards
STATUS_OVERFLOW_COUNT = wp.constant(0)
STATUS_OVERFLOW_PARTICLE = wp.constant(1)
STATUS_NAN_STEP = wp.constant(2)
STATUS_NAN_PARTICLE = wp.constant(3)
STATUS_OVERLAP_STEP = wp.constant(4)
STATUS_OVERLAP_PARTICLE = wp.constant(5)
STATUS_OVERLAP_PERMILLE = wp.constant(6)


@wp.func
def flag_overlap(status: wp.array(dtype=wp.int32), step: int, particle: int, ratio: float):
    wp.atomic_min(status, STATUS_OVERLAP_STEP, step)
    wp.atomic_min(status, STATUS_OVERLAP_PARTICLE, particle)
    wp.atomic_max(status, STATUS_OVERLAP_PERMILLE, int(wp.min(ratio, 1.0e6) * 1000.0))


@wp.kernel
def contact_forces(
    # Model:
    parts: ContactLawParts,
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
    neighbor_index: wp.array2d(dtype=wp.int32),
    wall_near: wp.array(dtype=wp.int32),
    counters: wp.array(dtype=wp.int32),
    # State in/out:
    contact_tangential: wp.array2d(dtype=wp.vec3),
    contact_rolling: wp.array2d(dtype=wp.vec3),
    wall_tangential: wp.array2d(dtype=wp.vec3),
    wall_rolling: wp.array2d(dtype=wp.vec3),
    # State out:
    particle_force: wp.array(dtype=wp.vec3),
    particle_torque: wp.array(dtype=wp.vec3),
    status: wp.array(dtype=wp.int32),
):
    i = wp.tid()
    force = wp.vec3(0.0)
    torque = wp.vec3(0.0)
    m_count = table.material_count
    step = counters[0]
    with_rolling_history = parts.rolling == ROLLING_EPSD
    xi_self = particle_position[i]
    r_self = particle_radius[i]
    for s in range(neighbor_count[i]):
        j = neighbor_index[s, i]
        r_other = particle_radius[j]
        x_other = particle_position[j]
        # canonical order: a is the lower index
        self_is_a = i < j
        d = xi_self - x_other
        if not self_is_a:
            d = -d
        dist = wp.length(d)
        overlap = r_self + r_other - dist
        if overlap > 0.0 and dist > 0.0:
            a = wp.min(i, j)
            b = wp.max(i, j)
            ra = particle_radius[a]
            rb = particle_radius[b]
            n = d / dist
            arm_a = ra - 0.5 * overlap
            arm_b = rb - 0.5 * overlap
            wa = particle_angular_velocity[a]
            wb = particle_angular_velocity[b]
            v_rel = (particle_velocity[a] + wp.cross(wa, -arm_a * n)) - (particle_velocity[b] + wp.cross(wb, arm_b * n))
            ma = particle_mass[a]
            mb = particle_mass[b]
            ia = particle_inertia[a] + ma * ra * ra
            ib = particle_inertia[b] + mb * rb * rb
            pair = particle_material[a] * m_count + particle_material[b]
            roll_in = wp.vec3(0.0)
            if with_rolling_history:
                roll_in = contact_rolling[s, i]
            f, ta, tb, xi, roll = contact_pair(
                parts, table, pair, n, overlap, v_rel, wa - wb,
                ra * rb / (ra + rb), ma * mb / (ma + mb), ia * ib / (ia + ib), arm_a, arm_b,
                contact_tangential[s, i], roll_in, dt,
            )
            if self_is_a:
                force += f
                torque += ta
            else:
                force -= f
                torque += tb
            contact_tangential[s, i] = xi
            if with_rolling_history:
                contact_rolling[s, i] = roll
            ratio = overlap / wp.min(ra, rb)
            if ratio > overlap_limit:
                flag_overlap(status, step, i, ratio)
        else:
            # the pair is apart: its history is dropped (written only if there is one)
            if wp.length_sq(contact_tangential[s, i]) > 0.0:
                contact_tangential[s, i] = wp.vec3(0.0)
            if with_rolling_history:
                if wp.length_sq(contact_rolling[s, i]) > 0.0:
                    contact_rolling[s, i] = wp.vec3(0.0)

    # walls near this particle (bit w of wall_near, set at the neighbour-list build):
    # body a is the particle, b the wall (infinite mass, R* = r)
    x = xi_self
    r = r_self
    m = particle_mass[i]
    near = wall_near[i]
    for w in range(wall_count):
        if (near >> w) & 1 == 0:
            continue
        n = wall_normal[w]
        dist = wp.dot(x - wall_point[w], n)
        overlap = r - dist
        if overlap > 0.0:
            arm = r - overlap
            omega = particle_angular_velocity[i]
            v_rel = particle_velocity[i] + wp.cross(omega, -arm * n)
            pair = particle_material[i] * m_count + wall_material[w]
            f, ta, tb, xi, roll = contact_pair(
                parts, table, pair, n, overlap, v_rel, omega,
                r, m, particle_inertia[i] + m * r * r, arm, 0.0,
                wall_tangential[w, i], wall_rolling[w, i], dt,
            )
            force += f
            torque += ta
            wall_tangential[w, i] = xi
            wall_rolling[w, i] = roll
            if overlap > overlap_limit * r:
                flag_overlap(status, step, i, overlap / r)
        else:
            wall_tangential[w, i] = wp.vec3(0.0)
            wall_rolling[w, i] = wp.vec3(0.0)
    particle_force[i] = force
    particle_torque[i] = torque
