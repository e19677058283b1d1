"""The fixed-order tool force sum (warpdem.engine.reduction) alone, for each first-stage fan-in.

    python tools/bench_reduction.py [--device cuda:0] [--fan-in 32,16,8,4,2] [--repeats 200]

Two shapes of issue 16's cases: one segment of case T's 181,704 spheres (PairSum) and 16 segments of
T_narrow's 28,757 (SegmentedPairSum, a batch of 16 worlds). Each sum is launched ``--repeats`` times inside one
captured graph (on a GPU; the arrays stay in L2 as they do after the tool kernel writes them), and the time of
a replay is divided by the repeats [us a sum]. The totals of every fan-in are checked against a float64 sum.
Prints one JSON line per shape and fan-in.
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
    p.add_argument("--fan-in", default="32,16,8,4,2", help="first-stage fan-ins to time")
    p.add_argument("--repeats", type=int, default=200)
    args = p.parse_args(argv)
    wp.config.quiet = True
    wp.init()
    device = wp.get_device(args.device)
    rng = np.random.default_rng(1)
    shapes = {"case_T": [181_704], "batch16_T_narrow": [28_757] * 16}
    for name, counts in shapes.items():
        size = sum(counts)
        starts = list(np.cumsum([0] + counts[:-1]))
        first = rng.normal(size=(size, 3)).astype(np.float32)
        second = rng.normal(size=(size, 3)).astype(np.float32)
        a, b = (wp.array(x, dtype=wp.vec3, device=device) for x in (first, second))
        exact = [first[s:s + c].astype(np.float64).sum(axis=0) for s, c in zip(starts, counts)]
        for fan_in in (int(v) for v in args.fan_in.split(",")):
            total = (PairSum(size, device, fan_in) if len(counts) == 1
                     else SegmentedPairSum(counts, starts, device, fan_in))
            seconds = seconds_per_launch(lambda: total.launch(a, b), device, args.repeats)
            got = total.total_first.numpy().reshape(-1, 3)
            error = max(float(np.max(np.abs(g - e))) for g, e in zip(got, exact))
            stages = total.stage_sizes if len(counts) == 1 else [w for w, _, _ in total._stages]
            print(json.dumps({"shape": name, "elements": size, "segments": len(counts), "first_fan_in": fan_in,
                              "stages": stages, "us_per_sum": round(seconds * 1e6, 2),
                              "max_abs_error": error, "device": str(device), "name": device.name}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
