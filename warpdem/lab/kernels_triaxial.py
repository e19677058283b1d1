"""Warp kernels of the triaxial prism (warpdem.lab.triaxial): the faces' current areas, from which the servos'
targets follow on the device (no host sync inside a step).

The prism of a batched world k is the box between its six faces: the bottom platen at z_b (fixed), the top platen
at z_t, the lateral walls at x0, x1, y0, y1 (their positions at build plus their drive offsets). Its current
dimensions are

    w_x = (x1 + o_x1.x) - (x0 + o_x0.x),   w_y = (y1 + o_y1.y) - (y0 + o_y0.y),   h = (z_t + o_t.z) - z_b

and the areas of its faces A_x = h w_y (the walls normal to x), A_y = h w_x, A_z = w_x w_y (the platens).
The host-side twin of :func:`prism_size` is warpdem.lab.triaxial.prism_size (the histories' dimensions).
"""

from __future__ import annotations

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def prism_size(low: wp.vec3, high: wp.vec3, offset_x0: wp.vec3, offset_x1: wp.vec3, offset_y0: wp.vec3,
               offset_y1: wp.vec3, offset_top: wp.vec3):
    """(w_x, w_y, h) [m] of the prism whose faces were built at ``low`` = (x0, y0, z_b) and ``high`` = (x1, y1, z_t)
    [m] and have moved by the offsets [m] (the module docstring)."""
    wx = (high[0] + offset_x1[0]) - (low[0] + offset_x0[0])
    wy = (high[1] + offset_y1[1]) - (low[1] + offset_y0[1])
    h = (high[2] + offset_top[2]) - low[2]
    return wx, wy, h


@wp.kernel
def confining_target_scales(
    # Model:
    low: wp.array(dtype=wp.vec3),
    high: wp.array(dtype=wp.vec3),
    nominal_area: wp.array(dtype=wp.vec3),
    # State in:
    offset_x0: wp.array(dtype=wp.vec3),
    offset_x1: wp.array(dtype=wp.vec3),
    offset_y0: wp.array(dtype=wp.vec3),
    offset_y1: wp.array(dtype=wp.vec3),
    offset_top: wp.array(dtype=wp.vec3),
    # State out:
    scale_x0: wp.array(dtype=float),
    scale_x1: wp.array(dtype=float),
    scale_y0: wp.array(dtype=float),
    scale_y1: wp.array(dtype=float),
    scale_top: wp.array(dtype=float),
):
    """World k: each servo's target scale [-], the face's current area over the ``nominal_area`` [m^2] its target
    force was set for ((A_x, A_y, A_z) of the walls normal to x, to y, and the platens): the servos then hold
    sigma_3 A (current) on every lateral wall (and on the top platen while it is under servo)."""
    k = wp.tid()
    wx, wy, h = prism_size(low[k], high[k], offset_x0[k], offset_x1[k], offset_y0[k], offset_y1[k], offset_top[k])
    a = nominal_area[k]
    sx = h * wy / a[0]
    sy = h * wx / a[1]
    scale_x0[k] = sx
    scale_x1[k] = sx
    scale_y0[k] = sy
    scale_y1[k] = sy
    scale_top[k] = wx * wy / a[2]
