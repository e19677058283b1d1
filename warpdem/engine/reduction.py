"""Fixed-order sums of per-particle vectors on the device (orchestration of kernels/reduce.py).

A :class:`PairSum` sums two vec3 arrays of length N (e.g. the force and torque of each particle on a tool) into
one value each; a :class:`SegmentedPairSum` does so for S segments of one array at once (the tools of batched
worlds), each total bitwise that of its segment alone. Two methods (``method``, :func:`sum_method` by default):

- ``tree`` (a GPU): block-level trees (kernels.reduce.tree_sum_pair), each block 2,048 consecutive elements of
  one segment, 8 a thread, then ``wp.tile_sum`` over its 256 lanes; a second launch sums each segment's block
  sums the same way (one launch more per factor 2,048). Its probe (the same kernel), H100, 2026-12-23, 200 sums
  in a graph: case T's 181,704 elements 9.5 us a sum against 19.3 for four strided stages, 16 segments of
  28,757 10.0 against 28.1, 1M elements 11.5 against 28.0 (tools/BENCHMARKS.md; tools/bench_reduction.py).
- ``strided`` (any device; the CPU's): stages of ``first`` elements a thread, then :data:`FAN_IN`:
  N -> ceil(N / first) -> ceil(. / 32) -> ... -> 1, each one coalesced launch (a single thread walking the whole
  array would be latency-bound: one dependent load per element).

Either way the order of the additions is fixed by N, the method and the device kind alone, so the total is the
same run to run and on replay of a captured graph.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..kernels.reduce import (TREE_BLOCK, TREE_PER_THREAD, segmented_strided_sum_pair, strided_sum_pair,
                              tree_sum_pair)

__all__ = ["PairSum", "SegmentedPairSum", "FAN_IN", "FIRST_FAN_IN_GPU", "first_fan_in", "sum_method"]

FAN_IN = 32
"""Elements summed by one thread in each strided stage after the first (and in the first on the CPU)."""

FIRST_FAN_IN_GPU = 8
"""Elements summed by one thread in the first strided stage on a GPU (the engine sums by trees there: this is the
strided method's, tools/bench_reduction.py). tools/bench_reduction.py, H100, 2026-12-23: case T's 181,704 elements
21.8 us a sum at 32, 19.3 at 16, 19.0 at 8, 22.4 at 4 (a fifth stage); 16 segments of 28,757 the same within 5 % at
every fan-in (27.6-29.2 us). In the steps (tools/gpu_batch.sh ab, two rounds): case T 189.0 / 189.7 -> 181.0 / 181.1
us a step, the 16-world batch 386.1 / 385.3 -> 378.9 / 378.8 us."""


def first_fan_in(device) -> int:
    """The first strided stage's elements a thread on ``device``: :data:`FIRST_FAN_IN_GPU` on CUDA, :data:`FAN_IN`
    on the CPU (whose one thread gains nothing from more, shorter threads)."""
    return FIRST_FAN_IN_GPU if wp.get_device(device).is_cuda else FAN_IN


def sum_method(device) -> str:
    """The method of a sum on ``device`` by default: ``tree`` on CUDA, ``strided`` on the CPU (Warp's CPU backend
    runs a tiled launch with one thread a block: no tree there)."""
    return "tree" if wp.get_device(device).is_cuda else "strided"


def _method(device, method: str | None, first: int | None) -> str:
    if method is None:
        return "strided" if first is not None else sum_method(device)
    if method not in ("tree", "strided"):
        raise ValueError(f"a device sum's method is 'tree' or 'strided', not {method!r}")
    if method == "tree" and not wp.get_device(device).is_cuda:
        raise ValueError(f"a tree sum runs on a GPU only (device {device}): use method 'strided' on the CPU")
    return method


def stage_sizes(count: int, first: int = FAN_IN) -> list[int]:
    """Partial counts of the strided stages of a sum of ``count`` elements: N -> ceil(N / first) -> ceil(. /
    FAN_IN) ... -> 1."""
    sizes = []
    n, fan_in = max(int(count), 1), int(first)
    if fan_in < 2:
        raise ValueError(f"stage_sizes: a stage must sum 2 or more elements a thread, not {first}")
    while n > 1:
        n = -(-n // fan_in)
        sizes.append(n)
        fan_in = FAN_IN
    return sizes or [1]


class _TreeStages:
    """The tree stages of S segments (counts, starts): each segment's blocks of TREE_BLOCK x TREE_PER_THREAD
    elements (one at least, so every segment keeps its own block to the end), then the same over each segment's
    block sums, until one block a segment is left: its totals, (S,) vec3, in ``outputs``."""

    def __init__(self, counts: list, starts: list, device):
        self.device = device
        self.stages = []
        per_block = TREE_BLOCK * TREE_PER_THREAD
        while True:
            blocks = [max(1, -(-int(c) // per_block)) for c in counts]
            first_block = [int(v) for v in np.cumsum([0] + blocks[:-1])]
            segment = np.repeat(np.arange(len(counts)), blocks)
            arrays = [wp.array(np.asarray(v, dtype=np.int32), dtype=wp.int32, device=device)
                      for v in (counts, starts, segment, first_block)]
            total = int(sum(blocks))
            outputs = (wp.zeros(total, dtype=wp.vec3, device=device), wp.zeros(total, dtype=wp.vec3, device=device))
            self.stages.append((total, arrays, outputs))
            if max(blocks) == 1:
                break
            counts, starts = blocks, first_block
        self.stage_sizes = [total for total, _, _ in self.stages]
        self.outputs = self.stages[-1][2]

    def launch(self, first: wp.array, second: wp.array) -> None:
        for total, arrays, (out_first, out_second) in self.stages:
            wp.launch_tiled(tree_sum_pair, dim=[total], inputs=[*arrays, first, second],
                            outputs=[out_first, out_second], block_dim=TREE_BLOCK, device=self.device)
            first, second = out_first, out_second


class PairSum:
    """Sums of two vec3 arrays of length ``count`` into ``total_first[0]`` and ``total_second[0]``.

    Args:
        count: Length N of the inputs.
        device: Warp device.
        first: Elements a thread of the first strided stage (default :func:`first_fan_in` of the device); given,
            the method is ``strided``.
        method: ``tree`` (a GPU) or ``strided`` (default :func:`sum_method` of the device).
    """

    def __init__(self, count: int, device, first: int | None = None, method: str | None = None):
        self.count = int(count)
        self.device = device
        self.method = _method(device, method, first)
        if self.method == "tree":
            self._tree = _TreeStages([self.count], [0], device)
            self.stage_sizes = self._tree.stage_sizes
            self._stages = [self._tree.outputs]  # the last stage's (first, second) outputs, as a strided sum's
            return
        sizes = stage_sizes(self.count, first_fan_in(device) if first is None else first)
        self.stage_sizes = sizes
        self._stages = [(wp.zeros(size, dtype=wp.vec3, device=device), wp.zeros(size, dtype=wp.vec3, device=device))
                        for size in sizes]

    @property
    def launches(self) -> int:
        """Kernel launches of one sum."""
        return len(self.stage_sizes)

    @property
    def total_first(self) -> wp.array:
        """The sum of the first input, a vec3 array of length 1 (valid after :meth:`launch`)."""
        return self._stages[-1][0]

    @property
    def total_second(self) -> wp.array:
        """The sum of the second input, a vec3 array of length 1."""
        return self._stages[-1][1]

    def launch(self, first: wp.array, second: wp.array) -> None:
        """Sum ``first`` and ``second`` (launches only: capturable, no host synchronisation)."""
        if self.method == "tree":
            self._tree.launch(first, second)
            return
        count = self.count
        for size, (out_first, out_second) in zip(self.stage_sizes, self._stages):
            wp.launch(strided_sum_pair, dim=size, device=self.device, inputs=[count, size, first, second],
                      outputs=[out_first, out_second])
            first, second, count = out_first, out_second, size


class SegmentedPairSum:
    """:class:`PairSum` of S segments at once (e.g. the tools of batched worlds): segment s is ``counts[s]``
    elements from ``starts[s]``; each total is bitwise what a PairSum of that segment alone gives (the same
    stages, the same order of additions), in ``total_first[s]`` and ``total_second[s]``. Segments with fewer
    stages than the longest carry their total through the extra stages unchanged (a sum of one element).

    Args:
        counts: Length of each segment, (S,) ints.
        starts: First element of each segment, (S,) ints.
        device: Warp device.
        first: Elements a thread of the first strided stage (default :func:`first_fan_in` of the device); given,
            the method is ``strided``.
        method: ``tree`` (a GPU) or ``strided`` (default :func:`sum_method` of the device).
    """

    def __init__(self, counts, starts, device, first: int | None = None, method: str | None = None):
        counts = [int(c) for c in counts]
        starts = [int(s) for s in starts]
        if len(counts) != len(starts) or not counts:
            raise ValueError(f"SegmentedPairSum: {len(counts)} counts and {len(starts)} starts: give one of each "
                             "per segment, at least one")
        self.segments = S = len(counts)
        self.device = device
        self.method = _method(device, method, first)
        if self.method == "tree":
            self._tree = _TreeStages(counts, starts, device)
            self._stages = [(None, None, self._tree.outputs)]  # (width, arrays, outputs) as a strided stage's
            return
        first = first_fan_in(device) if first is None else first
        plans = [stage_sizes(c, first) for c in counts]
        depth = max(len(p) for p in plans)
        plans = [p + [1] * (depth - len(p)) for p in plans]  # a total carried through: one element, one partial
        self._stages = []
        inputs, in_starts = counts, starts
        for d in range(depth):
            partials = [plans[s][d] for s in range(S)]
            out_starts = [int(v) for v in np.cumsum([0] + partials[:-1])]
            arrays = [wp.array(np.asarray(v, dtype=np.int32), dtype=wp.int32, device=device)
                      for v in (inputs, partials, in_starts, out_starts)]
            total = int(sum(partials))
            outputs = (wp.zeros(total, dtype=wp.vec3, device=device), wp.zeros(total, dtype=wp.vec3, device=device))
            self._stages.append((max(partials), arrays, outputs))
            inputs, in_starts = partials, out_starts

    @property
    def launches(self) -> int:
        """Kernel launches of one sum."""
        return len(self._tree.stages) if self.method == "tree" else len(self._stages)

    @property
    def total_first(self) -> wp.array:
        """The segments' sums of the first input, (S,) vec3 (valid after :meth:`launch`)."""
        return self._stages[-1][2][0]

    @property
    def total_second(self) -> wp.array:
        return self._stages[-1][2][1]

    def launch(self, first: wp.array, second: wp.array) -> None:
        """Sum every segment of ``first`` and ``second`` (launches only: capturable)."""
        if self.method == "tree":
            self._tree.launch(first, second)
            return
        for width, arrays, (out_first, out_second) in self._stages:
            wp.launch(segmented_strided_sum_pair, dim=(self.segments, width), device=self.device,
                      inputs=[*arrays, first, second], outputs=[out_first, out_second])
            first, second = out_first, out_second
