"""Warp kernels of a fixed-order parallel sum (reproducible run to run, no float atomics).

Strided stages (any device): thread k of P sums the elements k, k + P, k + 2P, ... of its input in that
order (adjacent threads read adjacent memory), giving P partial sums; stages repeat until one sum
is left. Tree stages (a GPU): each block of :data:`TREE_BLOCK` threads sums 2,048 consecutive elements,
its lanes' partial sums added by ``wp.tile_sum`` (:func:`tree_sum_pair`); two stages hold a segment of up
to 4.2 M elements. warpdem.engine.reduction owns the launches. The order of the additions depends only
on the length of the input, never on thread timing.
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


TREE_BLOCK = 256
"""Threads a block of :func:`tree_sum_pair` (its tile; a GPU only: Warp's CPU backend runs a tiled launch with one
thread a block)."""
TREE_PER_THREAD = 8
"""Elements each thread of :func:`tree_sum_pair` adds before the block's tree: a block sums 2,048 elements."""


@wp.kernel
def tree_sum_pair(
    segment_count: wp.array(dtype=wp.int32),
    segment_start: wp.array(dtype=wp.int32),
    block_segment: wp.array(dtype=wp.int32),
    segment_first_block: wp.array(dtype=wp.int32),
    # In:
    first_in: wp.array(dtype=wp.vec3),
    second_in: wp.array(dtype=wp.vec3),
    # Out:
    first_out: wp.array(dtype=wp.vec3),
    second_out: wp.array(dtype=wp.vec3),
):
    """One block-level tree stage over S segments (a tiled launch, block b, lane l of TREE_BLOCK): block b of segment
    s = ``block_segment[b]`` is that segment's block j = b - ``segment_first_block[s]``; lane l adds the segment's
    elements j TREE_BLOCK TREE_PER_THREAD + e TREE_BLOCK + l, e = 0 .. TREE_PER_THREAD - 1 (< ``segment_count[s]``,
    from ``segment_start[s]``), in that order, then ``wp.tile_sum`` adds the block's lanes in its fixed tree (warp
    shuffles, then the warps in order) into ``first_out[b]`` (the same for second). The order depends only on the
    segment's own length: a segment's sum is bitwise that of the segment alone."""
    b, lane = wp.tid()
    s = block_segment[b]
    base = (b - segment_first_block[s]) * TREE_BLOCK * TREE_PER_THREAD
    start = segment_start[s]
    count = segment_count[s]
    a = wp.vec3(0.0)
    c = wp.vec3(0.0)
    for e in range(TREE_PER_THREAD):
        k = base + e * TREE_BLOCK + lane
        if k < count:
            a = a + first_in[start + k]
            c = c + second_in[start + k]
    total_a = wp.tile_sum(wp.tile(a, preserve_type=True))
    total_c = wp.tile_sum(wp.tile(c, preserve_type=True))
    if lane == 0:
        first_out[b] = total_a[0]
        second_out[b] = total_c[0]
