"""Probe (GPU): the tool force sum as a block-level tree (wp.tile_sum) in two launches, against the engine's
strided stages (warpdem.engine.reduction.PairSum / SegmentedPairSum), on issue 16's two shapes.

    python tools/probes/tile_sum_probe.py [--device cuda:0]

Stage 1: each block of 256 threads sums 256 x 8 consecutive elements of one segment (each thread 8, 256 apart, in
order), then the block's 256 values by ``wp.tile_sum`` (a fixed tree: lanes by warp shuffles, warps by index);
stage 2 the same over each segment's block sums (one block a segment while a segment holds at most 2,048 blocks,
4.2 M elements). Prints, per shape: us a sum (200 sums captured in one graph) of both, whether a repeat is bitwise
the same, and the largest error against a float64 sum. Not used by the engine: what it measures decides.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import warp as wp

BLOCK = 256
PER_THREAD = 8


@wp.kernel
def tree_stage(segment_count: wp.array(dtype=wp.int32), segment_start: wp.array(dtype=wp.int32),
               block_segment: wp.array(dtype=wp.int32), segment_block0: wp.array(dtype=wp.int32),
               first_in: wp.array(dtype=wp.vec3), second_in: wp.array(dtype=wp.vec3),
               first_out: wp.array(dtype=wp.vec3), second_out: wp.array(dtype=wp.vec3)):
    b, lane = wp.tid()
    s = block_segment[b]
    base = (b - segment_block0[s]) * BLOCK * PER_THREAD
    start = segment_start[s]
    count = segment_count[s]
    a = wp.vec3(0.0)
    c = wp.vec3(0.0)
    for e in range(PER_THREAD):
        k = base + e * BLOCK + lane
        if k < count:
            a = a + first_in[start + k]
            c = c + second_in[start + k]
    ta = wp.tile_sum(wp.tile(a, preserve_type=True))
    tc = wp.tile_sum(wp.tile(c, preserve_type=True))
    if lane == 0:
        first_out[b] = ta[0]
        second_out[b] = tc[0]


class TreeSum:
    """Two-launch tree sums of S segments (counts, starts) of two vec3 arrays."""

    def __init__(self, counts, starts, device):
        self.device = device
        self.stages = []
        counts, starts = [int(c) for c in counts], [int(s) for s in starts]
        per_block = BLOCK * PER_THREAD
        while True:
            blocks = [-(-c // per_block) for c in counts]
            block0 = [int(v) for v in np.cumsum([0] + blocks[:-1])]
            segment = np.repeat(np.arange(len(counts)), blocks).astype(np.int32)
            arrays = [wp.array(np.asarray(v, dtype=np.int32), dtype=wp.int32, device=device)
                      for v in (counts, starts, segment, block0)]
            total = int(sum(blocks))
            outs = (wp.zeros(total, dtype=wp.vec3, device=device), wp.zeros(total, dtype=wp.vec3, device=device))
            self.stages.append((total, arrays, outs))
            if max(blocks) == 1:
                break
            counts, starts = blocks, block0

    def launch(self, first, second):
        for total, arrays, (out_a, out_b) in self.stages:
            wp.launch_tiled(tree_stage, dim=[total], inputs=[*arrays, first, second], outputs=[out_a, out_b],
                            block_dim=BLOCK, device=self.device)
            first, second = out_a, out_b

    @property
    def total_first(self):
        return self.stages[-1][2][0]


def main(argv=None) -> int:
    from warpdem.bench.profile import seconds_per_launch
    from warpdem.engine.reduction import PairSum, SegmentedPairSum

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cuda:0")
    args = p.parse_args(argv)
    wp.config.quiet = True
    wp.init()
    device = wp.get_device(args.device)
    if not device.is_cuda:
        raise SystemExit("tile_sum_probe: a GPU probe (Warp's CPU backend runs a tiled launch one thread a block)")
    rng = np.random.default_rng(1)
    for name, counts in {"case_T": [181_704], "batch16_T_narrow": [28_757] * 16, "S_1M": [1_003_104]}.items():
        size = sum(counts)
        starts = [int(v) for v in np.cumsum([0] + counts[:-1])]
        first = rng.normal(size=(size, 3)).astype(np.float32)
        second = rng.normal(size=(size, 3)).astype(np.float32)
        a, b = (wp.array(x, dtype=wp.vec3, device=device) for x in (first, second))
        exact = np.array([first[s:s + c].astype(np.float64).sum(axis=0) for s, c in zip(starts, counts)])
        engine = PairSum(size, device) if len(counts) == 1 else SegmentedPairSum(counts, starts, device)
        tree = TreeSum(counts, starts, device)
        out = {"shape": name, "elements": size, "segments": len(counts), "device": device.name}
        for label, s in (("engine", engine), ("tree", tree)):
            us = seconds_per_launch(lambda: s.launch(a, b), device) * 1e6
            s.launch(a, b)
            got = s.total_first.numpy().reshape(-1, 3).copy()
            s.launch(a, b)
            again = s.total_first.numpy().reshape(-1, 3)
            out[label] = {"us_per_sum": round(us, 2), "launches": len(getattr(s, "stages", None) or
                                                                     getattr(s, "stage_sizes", None) or s._stages),
                          "repeat_bitwise": bool(np.array_equal(got, again)),
                          "max_abs_error": float(np.abs(got - exact).max())}
        print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
