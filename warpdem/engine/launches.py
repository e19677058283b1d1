"""How many particles one thread of a per-particle kernel takes, by device (orchestration; no I/O).

A kernel launched with one thread a particle costs, on Warp's CPU backend, the reload of every argument
(array pointers, shapes and strides) at each thread: the threads are calls of one function in a loop,
and the compiler cannot keep the arguments in registers across calls. For the sphere contact kernel,
with some twenty arguments, that is most of the cost of a particle without contacts. A thread that
takes a run of particles (a loop inside the kernel) loads them once. On a GPU each thread takes one
particle, as before. The particles' order, and so every number, is the same either way. A run's value is
``Simulation.particles_per_thread`` (its contact path keeps its own); the interactions read it there.
"""

from __future__ import annotations

import warp as wp

__all__ = ["CPU_PARTICLES_PER_THREAD", "particles_per_thread", "thread_count"]

CPU_PARTICLES_PER_THREAD = 256
"""Particles a thread takes on the CPU (any value from a few tens on costs the same)."""


def particles_per_thread(device) -> int:
    """Particles one thread takes on ``device``: :data:`CPU_PARTICLES_PER_THREAD` on the CPU, 1 on a GPU."""
    return CPU_PARTICLES_PER_THREAD if wp.get_device(device).is_cpu else 1


def thread_count(particle_count: int, per_thread: int) -> int:
    """Threads of a launch over ``particle_count`` particles, ``per_thread`` a thread."""
    return -(-int(particle_count) // int(per_thread))
