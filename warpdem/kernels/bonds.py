"""Warp kernels and functions of parallel bonds (../shared/PHYSICS.md, "Bonded particles"). No I/O.

The model is Potyondy & Cundall's (2004) parallel bond, as in EDEM's "Hertz-Mindlin with
bonding": a cylinder of radius R_B = lambda min(R_a, R_b) glued between two spheres carries
a normal force F_n, a shear force F_t, a twisting moment M_n and a bending moment M_t, all
built incrementally from the relative motion and carried in the rotating bond frame. The
bond breaks for good when sigma_max >= sigma_c (tension) or tau_max >= tau_c (shear).

Layout: per-particle bond slots, slot-major arrays of shape (capacity, particle_count)
like the neighbour lists. A bond between particles a < b sits in one slot of a and one
slot of b; both owners evaluate it in the canonical order (body a = the lower index, the
normal n from b to a), so both compute the very same numbers: the forces they feel are
exact negatives and the two copies of the bond state stay equal. Each thread writes only
its own particle's slots, force and torque (no atomics but the rare breakage counter).

Sign conventions (those of :mod:`warpdem.kernels.contact_laws`): the stored normal force
F_n [N] is the force on a along n, so a bond in tension has F_n < 0; F_t [N] is the shear
force on a; M_n [N m] (twist, along n) and M_t [N m] (bending, normal to n) are the
moments on a. b feels the opposite force and moments.
"""

import warp as wp

from .cell_grid import bucket_of, cell_of
from .contact_laws import onto_tangent_plane

wp.set_module_options({"enable_backward": False})

# slot states (warpdem.interactions.bonds.BOND_STATES names them)
BOND_EMPTY = wp.constant(0)
BOND_INTACT = wp.constant(1)
BOND_BROKEN_TENSION = wp.constant(2)
BOND_BROKEN_SHEAR = wp.constant(3)

# entries of the bond status array (see warpdem.interactions.bonds)
BOND_STATUS_CREATED = wp.constant(0)  # bonding done (scheduled creation): 0 or 1
BOND_STATUS_NEEDED = wp.constant(1)  # largest slot count a particle needed at the last creation
BOND_STATUS_BROKEN = wp.constant(2)  # bonds broken so far (counted once per bond)
BOND_STATUS_CREATION_STEP = wp.constant(3)  # step of the last creation
# entry 7: bucket overflow of the bonding search's cell grid (kernels.cell_grid.STATUS_BUCKET_OVERFLOW)
BOND_STATUS_SIZE = 8


@wp.struct
class BondTable:
    """Bond parameters per material pair, flattened row-major (a * material_count + b), symmetric."""

    material_count: int
    enabled: wp.array(dtype=wp.int32)  # 1 where the pair bonds
    normal_stiffness: wp.array(dtype=float)  # S_n [Pa/m]
    shear_stiffness: wp.array(dtype=float)  # S_t [Pa/m]
    radius_multiplier: wp.array(dtype=float)  # lambda [-]
    normal_strength: wp.array(dtype=float)  # mean sigma_c [Pa]
    normal_strength_spread: wp.array(dtype=float)  # standard deviation of sigma_c [Pa]
    shear_strength: wp.array(dtype=float)  # mean tau_c [Pa]
    shear_strength_spread: wp.array(dtype=float)  # standard deviation of tau_c [Pa]


@wp.func
def bond_section(radius_bond: float):
    """Area A = pi R_B^2 [m^2], bending moment of area I = pi R_B^4 / 4 [m^4], polar J = pi R_B^4 / 2 [m^4]."""
    area = wp.pi * radius_bond * radius_bond
    inertia = 0.25 * area * radius_bond * radius_bond
    return area, inertia, 2.0 * inertia


@wp.func
def bond_stresses(normal_force: float, shear_force: wp.vec3, twist_moment: float, bend_moment: wp.vec3,
                  radius_bond: float):
    """Largest tensile stress sigma_max = -F_n/A + |M_t| R_B / I and shear stress tau_max = |F_t|/A + |M_n| R_B / J [Pa]."""
    area, inertia, polar = bond_section(radius_bond)
    sigma = -normal_force / area + wp.length(bend_moment) * radius_bond / inertia
    tau = wp.length(shear_force) / area + wp.abs(twist_moment) * radius_bond / polar
    return sigma, tau


@wp.func
def bond_failure(sigma: float, tau: float, normal_strength: float, shear_strength: float):
    """BOND_INTACT, or the failure mode: tension if sigma >= sigma_c, shear if tau >= tau_c (the larger ratio if both)."""
    tension = sigma >= normal_strength
    shear = tau >= shear_strength
    if tension and shear:
        if sigma * shear_strength >= tau * normal_strength:
            return BOND_BROKEN_TENSION
        return BOND_BROKEN_SHEAR
    if tension:
        return BOND_BROKEN_TENSION
    if shear:
        return BOND_BROKEN_SHEAR
    return BOND_INTACT


@wp.func
def rotate_about_normal(v: wp.vec3, n: wp.vec3, cos_angle: float, sin_angle: float):
    """Rotate v (normal to the unit vector n) about n by the angle of that cosine and sine."""
    return v * cos_angle + wp.cross(n, v) * sin_angle


@wp.func
def bond_increment(
    n: wp.vec3,
    v_rel: wp.vec3,
    omega_rel: wp.vec3,
    spin_n: float,
    normal_stiffness: float,
    shear_stiffness: float,
    radius_bond: float,
    normal_force: float,
    shear_force: wp.vec3,
    twist_moment: float,
    bend_moment: wp.vec3,
    dt: float,
):
    """Advance one bond by dt, seen from body a (Potyondy & Cundall 2004, eq. 6-9).

    The stored shear force and bending moment are first carried into the current bond
    frame: tilted onto the plane normal to n (length kept), then turned about n by the
    mean spin of the two bodies, spin_n dt. Then, with v_n, v_t the normal and tangential
    parts of v_rel and omega_n, omega_t those of omega_rel:
    dF_n = -v_n S_n A dt, dF_t = -v_t S_t A dt, dM_n = -omega_n S_t J dt, dM_t = -omega_t S_n I dt.

    Args:
        n: Unit bond normal from b to a [-].
        v_rel: Velocity of a minus that of b at the bond centre [m/s].
        omega_rel: Angular velocity of a minus that of b [rad/s].
        spin_n: Mean angular velocity of a and b about n [rad/s].
        normal_stiffness, shear_stiffness: S_n, S_t [Pa/m].
        radius_bond: R_B [m].
        normal_force [N], shear_force [N], twist_moment [N m], bend_moment [N m]: stored loads on a.
        dt: Time step [s].

    Returns:
        The new F_n [N], F_t [N], M_n [N m], M_t [N m].
    """
    area, inertia, polar = bond_section(radius_bond)
    turn = spin_n * dt
    cos_turn = wp.cos(turn)
    sin_turn = wp.sin(turn)
    shear = rotate_about_normal(onto_tangent_plane(shear_force, n), n, cos_turn, sin_turn)
    bend = rotate_about_normal(onto_tangent_plane(bend_moment, n), n, cos_turn, sin_turn)
    v_n = wp.dot(v_rel, n)
    v_t = v_rel - v_n * n
    w_n = wp.dot(omega_rel, n)
    w_t = omega_rel - w_n * n
    new_normal = normal_force - v_n * normal_stiffness * area * dt
    new_shear = shear - v_t * shear_stiffness * area * dt
    new_twist = twist_moment - w_n * shear_stiffness * polar * dt
    new_bend = bend - w_t * normal_stiffness * inertia * dt
    return new_normal, new_shear, new_twist, new_bend


@wp.func
def bond_strength_draw(seed: int, a: int, b: int, stream: int, mean: float, spread: float):
    """sigma_c or tau_c [Pa] of the bond (a, b): mean + spread * N(0, 1), at least 0; the same for both owners."""
    if spread <= 0.0:
        return mean
    state = wp.rand_init(seed, a)
    state = wp.rand_init(int(state), b)
    state = wp.rand_init(int(state), stream)
    return wp.max(mean + spread * wp.randn(state), 0.0)


@wp.kernel
def bonding_due(
    counters: wp.array(dtype=wp.int32),
    creation_step: int,
    bond_status: wp.array(dtype=wp.int32),
    due: wp.array(dtype=wp.int32),
):
    """due[0] = 1 on the first step at or after ``creation_step`` if the scheduled bonding has not run."""
    due[0] = 0
    if bond_status[BOND_STATUS_CREATED] == 0 and counters[0] >= creation_step:
        due[0] = 1
        bond_status[BOND_STATUS_CREATED] = 1


@wp.func
def bonds_with(
    table: BondTable,
    particle_position: wp.array(dtype=wp.vec3),
    particle_radius: wp.array(dtype=float),
    particle_material: wp.array(dtype=wp.int32),
    bonding_gap: float,
    i: int,
    j: int,
    old_count: int,
    bond_partner: wp.array2d(dtype=wp.int32),
):
    """True if i should now bond with j: bonding materials, surface gap below bonding_gap [m], not bonded before.

    The gap is computed in the canonical order, so that both owners take the same decision.
    """
    a = wp.min(i, j)
    b = wp.max(i, j)
    if table.enabled[particle_material[a] * table.material_count + particle_material[b]] == 0:
        return False
    surface_gap = wp.length(particle_position[a] - particle_position[b]) - (particle_radius[a] + particle_radius[b])
    if surface_gap >= bonding_gap:
        return False
    for s in range(old_count):
        if bond_partner[s, i] == j:
            return False
    return True


@wp.func
def new_bond(
    table: BondTable,
    particle_material: wp.array(dtype=wp.int32),
    particle_order: wp.array(dtype=wp.int32),
    seed: int,
    i: int,
    j: int,
    s: int,
    bond_partner: wp.array2d(dtype=wp.int32),
    bond_state: wp.array2d(dtype=wp.int32),
    bond_failure_step: wp.array2d(dtype=wp.int32),
    bond_failure_position: wp.array2d(dtype=wp.vec3),
    bond_normal_force: wp.array2d(dtype=float),
    bond_shear_force: wp.array2d(dtype=wp.vec3),
    bond_twist_moment: wp.array2d(dtype=float),
    bond_bend_moment: wp.array2d(dtype=wp.vec3),
    bond_normal_strength: wp.array2d(dtype=float),
    bond_shear_strength: wp.array2d(dtype=float),
):
    """Write an unloaded, intact bond with partner j into slot s of particle i, its strengths drawn
    from the pair's original indices (particle_order: the same draw whatever the current numbering)."""
    a = wp.min(i, j)
    b = wp.max(i, j)
    first = wp.min(particle_order[i], particle_order[j])
    second = wp.max(particle_order[i], particle_order[j])
    pair = particle_material[a] * table.material_count + particle_material[b]
    bond_partner[s, i] = j
    bond_state[s, i] = BOND_INTACT
    bond_failure_step[s, i] = -1
    bond_failure_position[s, i] = wp.vec3(0.0)
    bond_normal_force[s, i] = 0.0
    bond_shear_force[s, i] = wp.vec3(0.0)
    bond_twist_moment[s, i] = 0.0
    bond_bend_moment[s, i] = wp.vec3(0.0)
    bond_normal_strength[s, i] = bond_strength_draw(
        seed, first, second, 0, table.normal_strength[pair], table.normal_strength_spread[pair])
    bond_shear_strength[s, i] = bond_strength_draw(
        seed, first, second, 1, table.shear_strength[pair], table.shear_strength_spread[pair])


@wp.kernel
def create_bonds(
    # Model:
    inverse_cell_size: float,
    table_dims: wp.vec3i,
    bucket_capacity: int,
    table: BondTable,
    particle_radius: wp.array(dtype=float),
    particle_material: wp.array(dtype=wp.int32),
    bonding_gap: float,
    seed: int,
    capacity: int,
    count_only: int,
    # State in:
    particle_position: wp.array(dtype=wp.vec3),
    particle_order: wp.array(dtype=wp.int32),
    counters: wp.array(dtype=wp.int32),
    bucket_fill: wp.array(dtype=wp.int32),
    bucket_items: wp.array2d(dtype=wp.int32),
    # State in/out:
    bond_count: wp.array(dtype=wp.int32),
    bond_partner: wp.array2d(dtype=wp.int32),
    bond_state: wp.array2d(dtype=wp.int32),
    bond_failure_step: wp.array2d(dtype=wp.int32),
    bond_failure_position: wp.array2d(dtype=wp.vec3),
    bond_normal_force: wp.array2d(dtype=float),
    bond_shear_force: wp.array2d(dtype=wp.vec3),
    bond_twist_moment: wp.array2d(dtype=float),
    bond_bend_moment: wp.array2d(dtype=wp.vec3),
    bond_normal_strength: wp.array2d(dtype=float),
    bond_shear_strength: wp.array2d(dtype=float),
    bond_status: wp.array(dtype=wp.int32),
):
    """Bond every pair of bonding materials whose surface gap is below ``bonding_gap`` [m].

    The candidates come from the hashed cell grid (kernels.cell_grid) built with cells of
    edge 2 r_max + bonding_gap, so every partner lies in the 27 cells around a particle
    (nothing O(N^2)); the grid sorts its buckets, so slots fill in the same order every run.
    Pairs already in a particle's slots (intact or broken) are left as they are, so a
    broken bond stays broken. With ``count_only`` the slots are not written: only the
    number of slots each particle would need goes to bond_status[BOND_STATUS_NEEDED].
    """
    i = wp.tid()
    x = particle_position[i]
    r = particle_radius[i]
    old_count = bond_count[i]
    count = old_count
    home = cell_of(x, inverse_cell_size)
    for dz in range(-1, 2):
        for dy in range(-1, 2):
            for dx in range(-1, 2):
                cell = home + wp.vec3i(dx, dy, dz)
                bucket = bucket_of(cell[0], cell[1], cell[2], table_dims)
                for k in range(wp.min(bucket_fill[bucket], bucket_capacity)):
                    j = bucket_items[bucket, k]
                    # buckets are shared by hashed cells: take j only in its own cell
                    if j == i or not (cell_of(particle_position[j], inverse_cell_size) == cell):
                        continue
                    if bonds_with(table, particle_position, particle_radius, particle_material, bonding_gap, i, j,
                                  old_count, bond_partner):
                        if count_only == 0 and count < capacity:
                            new_bond(table, particle_material, particle_order, seed, i, j, count, bond_partner, bond_state,
                                     bond_failure_step, bond_failure_position, bond_normal_force, bond_shear_force,
                                     bond_twist_moment, bond_bend_moment, bond_normal_strength, bond_shear_strength)
                        count += 1
    wp.atomic_max(bond_status, BOND_STATUS_NEEDED, count)
    if count_only == 0:
        bond_count[i] = wp.min(count, capacity)
        if i == 0:
            bond_status[BOND_STATUS_CREATION_STEP] = counters[0]


@wp.func
def bond_slot(
    table: BondTable,
    particle_radius: wp.array(dtype=float),
    particle_material: wp.array(dtype=wp.int32),
    dt: float,
    particle_position: wp.array(dtype=wp.vec3),
    particle_velocity: wp.array(dtype=wp.vec3),
    particle_angular_velocity: wp.array(dtype=wp.vec3),
    counters: wp.array(dtype=wp.int32),
    bond_partner: wp.array2d(dtype=wp.int32),
    bond_normal_strength: wp.array2d(dtype=float),
    bond_shear_strength: wp.array2d(dtype=float),
    bond_state: wp.array2d(dtype=wp.int32),
    bond_failure_step: wp.array2d(dtype=wp.int32),
    bond_failure_position: wp.array2d(dtype=wp.vec3),
    bond_normal_force: wp.array2d(dtype=float),
    bond_shear_force: wp.array2d(dtype=wp.vec3),
    bond_twist_moment: wp.array2d(dtype=float),
    bond_bend_moment: wp.array2d(dtype=wp.vec3),
    bond_status: wp.array(dtype=wp.int32),
    s: int,
    i: int,
):
    """Advance the bond in slot s of particle i (intact ones only) and return its force [N] and
    torque [N m] on i (zero once broken, or for a broken bond)."""
    force = wp.vec3(0.0)
    torque = wp.vec3(0.0)
    if bond_state[s, i] != BOND_INTACT:
        return force, torque
    j = bond_partner[s, i]
    a = wp.min(i, j)
    b = wp.max(i, j)
    ra = particle_radius[a]
    rb = particle_radius[b]
    xa = particle_position[a]
    d = xa - particle_position[b]
    dist = wp.length(d)
    n = d / wp.max(dist, 1.0e-30)
    # the bond centre lies halfway across the surface gap (or overlap)
    half_gap = 0.5 * (dist - ra - rb)
    arm_a = ra + half_gap
    arm_b = rb + half_gap
    wa = particle_angular_velocity[a]
    wb = particle_angular_velocity[b]
    v_rel = (particle_velocity[a] + wp.cross(wa, -arm_a * n)) - (particle_velocity[b] + wp.cross(wb, arm_b * n))
    pair = particle_material[a] * table.material_count + particle_material[b]
    radius_bond = table.radius_multiplier[pair] * wp.min(ra, rb)
    f_n, f_t, m_n, m_t = bond_increment(
        n, v_rel, wa - wb, 0.5 * wp.dot(wa + wb, n),
        table.normal_stiffness[pair], table.shear_stiffness[pair], radius_bond,
        bond_normal_force[s, i], bond_shear_force[s, i], bond_twist_moment[s, i], bond_bend_moment[s, i], dt)
    sigma, tau = bond_stresses(f_n, f_t, m_n, m_t, radius_bond)
    state = bond_failure(sigma, tau, bond_normal_strength[s, i], bond_shear_strength[s, i])
    if state != BOND_INTACT:
        bond_state[s, i] = state
        bond_failure_step[s, i] = counters[0]
        bond_failure_position[s, i] = xa - arm_a * n
        if i == a:
            wp.atomic_add(bond_status, BOND_STATUS_BROKEN, 1)
        f_n = 0.0
        f_t = wp.vec3(0.0)
        m_n = 0.0
        m_t = wp.vec3(0.0)
    bond_normal_force[s, i] = f_n
    bond_shear_force[s, i] = f_t
    bond_twist_moment[s, i] = m_n
    bond_bend_moment[s, i] = m_t
    # loads on a: F = F_n n + F_t, moment M_n n + M_t plus that of F_t at r_a = -arm_a n;
    # on b: the opposite force and moment, plus that of -F_t at r_b = +arm_b n
    moment = m_n * n + m_t
    n_cross_ft = wp.cross(n, f_t)
    if i == a:
        force = f_n * n + f_t
        torque = moment - arm_a * n_cross_ft
    else:
        force = -(f_n * n + f_t)
        torque = -moment - arm_b * n_cross_ft
    return force, torque


@wp.func
def particle_bond_forces(
    table: BondTable,
    particle_radius: wp.array(dtype=float),
    particle_material: wp.array(dtype=wp.int32),
    dt: float,
    particle_position: wp.array(dtype=wp.vec3),
    particle_velocity: wp.array(dtype=wp.vec3),
    particle_angular_velocity: wp.array(dtype=wp.vec3),
    counters: wp.array(dtype=wp.int32),
    bond_count: wp.array(dtype=wp.int32),
    bond_partner: wp.array2d(dtype=wp.int32),
    bond_normal_strength: wp.array2d(dtype=float),
    bond_shear_strength: wp.array2d(dtype=float),
    bond_state: wp.array2d(dtype=wp.int32),
    bond_failure_step: wp.array2d(dtype=wp.int32),
    bond_failure_position: wp.array2d(dtype=wp.vec3),
    bond_normal_force: wp.array2d(dtype=float),
    bond_shear_force: wp.array2d(dtype=wp.vec3),
    bond_twist_moment: wp.array2d(dtype=float),
    bond_bend_moment: wp.array2d(dtype=wp.vec3),
    particle_force: wp.array(dtype=wp.vec3),
    particle_torque: wp.array(dtype=wp.vec3),
    bond_status: wp.array(dtype=wp.int32),
    i: int,
):
    """Advance every intact bond of particle i and add its force and torque to i's (a broken bond acts no more)."""
    force = wp.vec3(0.0)
    torque = wp.vec3(0.0)
    for s in range(bond_count[i]):
        f, t = bond_slot(table, particle_radius, particle_material, dt, particle_position, particle_velocity,
                         particle_angular_velocity, counters, bond_partner, bond_normal_strength,
                         bond_shear_strength, bond_state, bond_failure_step, bond_failure_position,
                         bond_normal_force, bond_shear_force, bond_twist_moment, bond_bend_moment, bond_status, s, i)
        force += f
        torque += t
    particle_force[i] = particle_force[i] + force
    particle_torque[i] = particle_torque[i] + torque


@wp.kernel
def bond_forces(
    particles_per_thread: int,
    # Model:
    table: BondTable,
    particle_radius: wp.array(dtype=float),
    particle_material: wp.array(dtype=wp.int32),
    dt: float,
    # State in:
    particle_position: wp.array(dtype=wp.vec3),
    particle_velocity: wp.array(dtype=wp.vec3),
    particle_angular_velocity: wp.array(dtype=wp.vec3),
    counters: wp.array(dtype=wp.int32),
    bond_count: wp.array(dtype=wp.int32),
    bond_partner: wp.array2d(dtype=wp.int32),
    bond_normal_strength: wp.array2d(dtype=float),
    bond_shear_strength: wp.array2d(dtype=float),
    # State in/out:
    bond_state: wp.array2d(dtype=wp.int32),
    bond_failure_step: wp.array2d(dtype=wp.int32),
    bond_failure_position: wp.array2d(dtype=wp.vec3),
    bond_normal_force: wp.array2d(dtype=float),
    bond_shear_force: wp.array2d(dtype=wp.vec3),
    bond_twist_moment: wp.array2d(dtype=float),
    bond_bend_moment: wp.array2d(dtype=wp.vec3),
    particle_force: wp.array(dtype=wp.vec3),
    particle_torque: wp.array(dtype=wp.vec3),
    bond_status: wp.array(dtype=wp.int32),
):
    """:func:`particle_bond_forces` of every particle; thread t takes the particles t k .. t k + k - 1,
    k = ``particles_per_thread`` (warpdem.engine.launches)."""
    first = wp.tid() * particles_per_thread
    for i in range(first, wp.min(first + particles_per_thread, particle_position.shape[0])):
        particle_bond_forces(table, particle_radius, particle_material, dt, particle_position, particle_velocity,
                             particle_angular_velocity, counters, bond_count, bond_partner, bond_normal_strength,
                             bond_shear_strength, bond_state, bond_failure_step, bond_failure_position,
                             bond_normal_force, bond_shear_force, bond_twist_moment, bond_bend_moment,
                             particle_force, particle_torque, bond_status, i)


@wp.kernel
def bond_slot_forces(
    # Model:
    table: BondTable,
    particle_radius: wp.array(dtype=float),
    particle_material: wp.array(dtype=wp.int32),
    dt: float,
    # State in:
    particle_position: wp.array(dtype=wp.vec3),
    particle_velocity: wp.array(dtype=wp.vec3),
    particle_angular_velocity: wp.array(dtype=wp.vec3),
    counters: wp.array(dtype=wp.int32),
    bond_count: wp.array(dtype=wp.int32),
    bond_partner: wp.array2d(dtype=wp.int32),
    bond_normal_strength: wp.array2d(dtype=float),
    bond_shear_strength: wp.array2d(dtype=float),
    # State in/out:
    bond_state: wp.array2d(dtype=wp.int32),
    bond_failure_step: wp.array2d(dtype=wp.int32),
    bond_failure_position: wp.array2d(dtype=wp.vec3),
    bond_normal_force: wp.array2d(dtype=float),
    bond_shear_force: wp.array2d(dtype=wp.vec3),
    bond_twist_moment: wp.array2d(dtype=float),
    bond_bend_moment: wp.array2d(dtype=wp.vec3),
    # Out:
    bond_force: wp.array2d(dtype=wp.vec3),
    bond_torque: wp.array2d(dtype=wp.vec3),
    bond_status: wp.array(dtype=wp.int32),
):
    """Thread (s, i): the bond in slot s of particle i, its force [N] and torque [N m] on i stored in the slot
    (a thread per slot: for a GPU with too few particles to fill it; :func:`add_bond_slots` sums them)."""
    s, i = wp.tid()
    if s >= bond_count[i]:
        return
    f, t = bond_slot(table, particle_radius, particle_material, dt, particle_position, particle_velocity,
                     particle_angular_velocity, counters, bond_partner, bond_normal_strength,
                     bond_shear_strength, bond_state, bond_failure_step, bond_failure_position,
                     bond_normal_force, bond_shear_force, bond_twist_moment, bond_bend_moment, bond_status, s, i)
    bond_force[s, i] = f
    bond_torque[s, i] = t


@wp.kernel
def add_bond_slots(
    bond_count: wp.array(dtype=wp.int32),
    bond_force: wp.array2d(dtype=wp.vec3),
    bond_torque: wp.array2d(dtype=wp.vec3),
    # In/out:
    particle_force: wp.array(dtype=wp.vec3),
    particle_torque: wp.array(dtype=wp.vec3),
):
    """Particle i adds the loads of its bond slots, in slot order (the sums of :func:`bond_forces`)."""
    i = wp.tid()
    count = bond_count[i]
    if count == 0:
        return
    force = wp.vec3(0.0)
    torque = wp.vec3(0.0)
    for s in range(count):
        force += bond_force[s, i]
        torque += bond_torque[s, i]
    particle_force[i] = particle_force[i] + force
    particle_torque[i] = particle_torque[i] + torque
