"""Warp kernel that marks the particles a tool mesh overlaps at its starting pose (removed before the run)."""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def particles_overlapping_mesh(
    # Model:
    mesh: wp.uint64,
    particle_radius: wp.array(dtype=float),
    reach: float,
    # State in:
    particle_position: wp.array(dtype=wp.vec3),
    # Out:
    overlapping: wp.array(dtype=wp.int32),
):
    """overlapping[i] = 1 if sphere i touches the mesh surface or its centre lies inside the (closed) mesh."""
    i = wp.tid()
    x = particle_position[i]
    query = wp.mesh_query_point(mesh, x, reach)
    if query.result:
        closest = wp.mesh_eval_position(mesh, query.face, query.u, query.v)
        if wp.length(x - closest) < particle_radius[i] or query.sign < 0.0:
            overlapping[i] = 1
