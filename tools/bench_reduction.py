"""The fixed-order tool force sum (warpdem.engine.reduction) alone: the tree method (a GPU) and the strided one for
each first-stage fan-in.

    python tools/bench_reduction.py [--device cuda:0] [--fan-in 32,16,8,4,2] [--repeats 200]

Three shapes: one segment of case T's 181,704 spheres (PairSum), 16 segments of T_narrow's 28,757
(SegmentedPairSum, a batch of 16 worlds) and one of case S's 1,003,104. Each sum is launched ``--repeats`` times
inside one captured graph (on a GPU; the arrays stay in L2 as they do after the tool kernel writes them), and the
time of a replay is divided by the repeats [us a sum]. The totals of every method are checked against a float64
sum, and a second launch against the first (bitwise). Prints one JSON line per shape and method.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import warp as wp

from warpdem.bench.profile import seconds_per_launch
from warpdem.engine.reduction import PairSum, SegmentedPairSum


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default=None)
    p.add_argument("--fan-in", default="32,16,8,4,2", help="first-stage fan-ins of the strided method to time")
    p.add_argument("--repeats", type=int, default=200)
    args = p.parse_args(argv)
    wp.config.quiet = True
    wp.init()
    device = wp.get_device(args.device)
    rng = np.random.default_rng(1)
    shapes = {"case_T": [181_704], "batch16_T_narrow": [28_757] * 16, "S_1M": [1_003_104]}
    methods = ([("tree", None)] if device.is_cuda else []) + [
        ("strided", int(v)) for v in args.fan_in.split(",")]
    for name, counts in shapes.items():
        size = sum(counts)
        starts = list(np.cumsum([0] + counts[:-1]))
        first = rng.normal(size=(size, 3)).astype(np.float32)
        second = rng.normal(size=(size, 3)).astype(np.float32)
        a, b = (wp.array(x, dtype=wp.vec3, device=device) for x in (first, second))
        exact = [first[s:s + c].astype(np.float64).sum(axis=0) for s, c in zip(starts, counts)]
        for method, fan_in in methods:
            total = (PairSum(size, device, fan_in, method=method) if len(counts) == 1
                     else SegmentedPairSum(counts, starts, device, fan_in, method=method))
            seconds = seconds_per_launch(lambda: total.launch(a, b), device, args.repeats)
            total.launch(a, b)
            got = total.total_first.numpy().reshape(-1, 3).copy()
            total.launch(a, b)
            again = total.total_first.numpy().reshape(-1, 3)
            error = max(float(np.max(np.abs(g - e))) for g, e in zip(got, exact))
            print(json.dumps({"shape": name, "elements": size, "segments": len(counts), "method": method,
                              "first_fan_in": fan_in, "launches": total.launches,
                              "us_per_sum": round(seconds * 1e6, 2), "repeat_bitwise": bool(np.array_equal(got, again)),
                              "max_abs_error": error, "device": str(device), "name": device.name}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
