"""Warp kernels that advance spheres in time (symplectic Euler) and keep the step counters.

v(t+dt) = v(t) + dt F/m, x(t+dt) = x(t) + dt v(t+dt): the leap-frog scheme of
LIGGGHTS' nve/sphere and Yade's NewtonIntegrator, with velocities reported at the
end of the step. PFC local damping F_d = -alpha |F| sign(v) acts per component.

Positions are float32; the position update is compensated (Kahan summation, the
rounding error of each update carried in ``particle_position_error``), so that slow
motion is not lost: at x = 0.3 m a float32 step is 3e-8 m, and a plain update would
freeze a particle slower than about 0.75 mm/s at dt = 2e-5 s.
"""

import warp as wp

from .status import STATUS_NAN_PARTICLE, STATUS_NAN_STEP

wp.set_module_options({"enable_backward": False})


@wp.func
def local_damping(f: wp.vec3, v: wp.vec3, alpha: float):
    """PFC local damping: each component of f reduced by alpha |f_k| against the sign of v_k."""
    return wp.vec3(
        f[0] - alpha * wp.abs(f[0]) * wp.sign(v[0]),
        f[1] - alpha * wp.abs(f[1]) * wp.sign(v[1]),
        f[2] - alpha * wp.abs(f[2]) * wp.sign(v[2]),
    )


@wp.func
def all_finite(x: wp.vec3, v: wp.vec3, w: wp.vec3):
    """Whether every component of x, v and w is finite: one test of their sum, which is NaN or infinite if any
    component is (NaN propagates, inf + -inf is NaN). On Warp's CPU backend nine wp.isfinite calls cost about
    12 ns a particle, half the integration; the sum and one call cost under 1 ns (tools/BENCHMARKS.md, "CPU
    integration"). A sum that overflows needs components near 1e38, far past any guard."""
    s = (x[0] + x[1] + x[2]) + (v[0] + v[1] + v[2]) + (w[0] + w[1] + w[2])
    return s - s == 0.0  # false for NaN and for an infinity (inf - inf is NaN); no call into the C library


@wp.func
def integrate_particle(
    # Model:
    particle_mass: wp.array(dtype=float),
    particle_inertia: wp.array(dtype=float),
    particle_dynamic: wp.array(dtype=wp.int32),
    gravity: wp.vec3,
    alpha: float,
    dt: float,
    half_skin: float,
    rebuild_every: int,
    # State in:
    particle_force: wp.array(dtype=wp.vec3),
    particle_torque: wp.array(dtype=wp.vec3),
    position_at_rebuild: wp.array(dtype=wp.vec3),
    counters: wp.array(dtype=wp.int32),
    # State in/out:
    particle_position: wp.array(dtype=wp.vec3),
    particle_position_error: wp.array(dtype=wp.vec3),
    particle_velocity: wp.array(dtype=wp.vec3),
    particle_angular_velocity: wp.array(dtype=wp.vec3),
    # State out:
    rebuild_flag: wp.array(dtype=wp.int32),
    status: wp.array(dtype=wp.int32),
    i: int,
):
    """Particle i's step (see the module docstring)."""
    v = particle_velocity[i]
    w = particle_angular_velocity[i]
    if particle_dynamic[i] != 0:
        m = particle_mass[i]
        f = particle_force[i] + m * gravity
        t = particle_torque[i]
        if alpha > 0.0:
            f = local_damping(f, v, alpha)
            t = local_damping(t, w, alpha)
        v = v + f * (dt / m)
        if particle_dynamic[i] == 1:
            w = w + t * (dt / particle_inertia[i])
        particle_velocity[i] = v
        particle_angular_velocity[i] = w
    x_old = particle_position[i]
    dx = v * dt + particle_position_error[i]
    x = x_old + dx
    particle_position[i] = x
    particle_position_error[i] = dx - (x - x_old)
    if not all_finite(x, v, w):
        wp.atomic_min(status, STATUS_NAN_STEP, counters[0])
        wp.atomic_min(status, STATUS_NAN_PARTICLE, i)
    moved = x - position_at_rebuild[i]
    if wp.dot(moved, moved) > half_skin * half_skin:
        rebuild_flag[0] = 1
    if rebuild_every > 0 and i == 0:
        if (counters[0] + 1) % rebuild_every == 0:
            rebuild_flag[0] = 1


@wp.kernel
def integrate_particles(
    # Model:
    particle_mass: wp.array(dtype=float),
    particle_inertia: wp.array(dtype=float),
    particle_dynamic: wp.array(dtype=wp.int32),
    gravity: wp.vec3,
    alpha: float,
    dt: float,
    half_skin: float,
    rebuild_every: int,
    particles_per_thread: int,
    # State in:
    particle_force: wp.array(dtype=wp.vec3),
    particle_torque: wp.array(dtype=wp.vec3),
    position_at_rebuild: wp.array(dtype=wp.vec3),
    counters: wp.array(dtype=wp.int32),
    # State in/out:
    particle_position: wp.array(dtype=wp.vec3),
    particle_position_error: wp.array(dtype=wp.vec3),
    particle_velocity: wp.array(dtype=wp.vec3),
    particle_angular_velocity: wp.array(dtype=wp.vec3),
    # State out:
    rebuild_flag: wp.array(dtype=wp.int32),
    status: wp.array(dtype=wp.int32),
):
    """Thread t advances the particles t k .. t k + k - 1, k = ``particles_per_thread`` (warpdem.engine.launches)."""
    first = wp.tid() * particles_per_thread
    for i in range(first, wp.min(first + particles_per_thread, particle_position.shape[0])):
        integrate_particle(particle_mass, particle_inertia, particle_dynamic, gravity, alpha, dt, half_skin,
                           rebuild_every, particle_force, particle_torque, position_at_rebuild, counters,
                           particle_position, particle_position_error, particle_velocity, particle_angular_velocity,
                           rebuild_flag, status, i)


@wp.kernel
def advance_counters(counters: wp.array(dtype=wp.int32)):
    """counters[0]: steps taken; counters[1]: neighbour-list rebuilds (counted elsewhere)."""
    counters[0] = counters[0] + 1


@wp.kernel
def count_rebuild(counters: wp.array(dtype=wp.int32), rebuild_flag: wp.array(dtype=wp.int32)):
    counters[1] = counters[1] + 1
    rebuild_flag[0] = 0
