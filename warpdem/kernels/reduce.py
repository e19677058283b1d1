"""Warp kernels of a fixed-order parallel sum (reproducible run to run, no float atomics).

One stage: thread k of P sums the elements k, k + P, k + 2P, ... of its input in that order
(adjacent threads read adjacent memory), giving P partial sums; stages repeat until one sum
is left (warpdem.engine.reduction owns the launches). The order of the additions depends only on
the length of the input, never on thread timing.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def strided_sum_pair(
    count: int,
    partial_count: int,
    # In:
    first_in: wp.array(dtype=wp.vec3),
    second_in: wp.array(dtype=wp.vec3),
    # Out:
    first_out: wp.array(dtype=wp.vec3),
    second_out: wp.array(dtype=wp.vec3),
):
    """first_out[k] = sum of first_in[k::partial_count] (the same for second), k < partial_count."""
    k = wp.tid()
    a = wp.vec3(0.0)
    b = wp.vec3(0.0)
    for i in range(k, count, partial_count):
        a += first_in[i]
        b += second_in[i]
    first_out[k] = a
    second_out[k] = b


@wp.kernel
def segmented_strided_sum_pair(
    segment_count: wp.array(dtype=wp.int32),
    segment_partials: wp.array(dtype=wp.int32),
    segment_start: wp.array(dtype=wp.int32),
    segment_out: wp.array(dtype=wp.int32),
    # In:
    first_in: wp.array(dtype=wp.vec3),
    second_in: wp.array(dtype=wp.vec3),
    # Out:
    first_out: wp.array(dtype=wp.vec3),
    second_out: wp.array(dtype=wp.vec3),
):
    """:func:`strided_sum_pair` of S segments at once (thread (s, k)): segment s is ``segment_count[s]``
    elements from ``segment_start[s]``, summed into ``segment_partials[s]`` partials at
    ``first_out[segment_out[s] + k]`` (the same order of additions as that segment alone)."""
    s, k = wp.tid()
    partials = segment_partials[s]
    if k >= partials:
        return
    base = segment_start[s]
    a = wp.vec3(0.0)
    b = wp.vec3(0.0)
    for i in range(k, segment_count[s], partials):
        a += first_in[base + i]
        b += second_in[base + i]
    first_out[segment_out[s] + k] = a
    second_out[segment_out[s] + k] = b
