"""Warp kernels of a fixed-order parallel sum (reproducible run to run, no float atomics).

One stage: thread k of P sums the elements k, k + P, k + 2P, ... of its input in that order
(adjacent threads read adjacent memory), giving P partial sums; stages repeat until one sum
is left (warpdem.engine.reduction owns the launches). The order of the additions depends only on
the length of the input, never on thread timing.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


UNROLL = 8
"""Elements a thread loads before it adds them (in the same order as one at a time): a thread's loads are then 8
in flight instead of one, each stage's latency chain 8 times shorter (a stage of FAN_IN 32 was 32 dependent loads
a thread, latency-bound: case T's four stages ~14 us each on an H100, tools/BENCHMARKS.md)."""


@wp.func
def load_strided8(values: wp.array(dtype=wp.vec3), j: int, stride: int):
    """values[j], values[j + stride], ..., values[j + 7 stride]: eight independent loads, issued together."""
    return (values[j], values[j + stride], values[j + 2 * stride], values[j + 3 * stride], values[j + 4 * stride],
            values[j + 5 * stride], values[j + 6 * stride], values[j + 7 * stride])


@wp.func
def add_in_order8(a: wp.vec3, v0: wp.vec3, v1: wp.vec3, v2: wp.vec3, v3: wp.vec3, v4: wp.vec3, v5: wp.vec3,
                  v6: wp.vec3, v7: wp.vec3):
    """((((a + v0) + v1) + ...) + v7): the additions one after another, as a loop over them would make them."""
    return a + v0 + v1 + v2 + v3 + v4 + v5 + v6 + v7


@wp.func
def strided_pair_sum(first_in: wp.array(dtype=wp.vec3), second_in: wp.array(dtype=wp.vec3), base: int, k: int,
                     count: int, stride: int):
    """(sum of first_in[base + i], the same of second_in) over i = k, k + stride, ... < count, added in that
    order; the elements are loaded UNROLL at a time ahead of their additions."""
    a = wp.vec3(0.0)
    b = wp.vec3(0.0)
    i = k
    while i + (UNROLL - 1) * stride < count:
        f0, f1, f2, f3, f4, f5, f6, f7 = load_strided8(first_in, base + i, stride)
        g0, g1, g2, g3, g4, g5, g6, g7 = load_strided8(second_in, base + i, stride)
        a = add_in_order8(a, f0, f1, f2, f3, f4, f5, f6, f7)
        b = add_in_order8(b, g0, g1, g2, g3, g4, g5, g6, g7)
        i += UNROLL * stride
    while i < count:
        a = a + first_in[base + i]
        b = b + second_in[base + i]
        i += stride
    return a, b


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
    a, b = strided_pair_sum(first_in, second_in, 0, k, count, partial_count)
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
    a, b = strided_pair_sum(first_in, second_in, segment_start[s], k, segment_count[s], partials)
    first_out[segment_out[s] + k] = a
    second_out[segment_out[s] + k] = b
