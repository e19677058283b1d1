"""Acceptance 7 of issue 4: case T_narrow against LIGGGHTS and Yade (../shared/BENCHMARKS.md).

    python tools/run_t_narrow.py [--steps 15000] [--device cpu] [--csv tools/out/T_narrow_force.csv]

Runs the peers' exact start state (28,757 settled spheres, 0.70 x 0.12 m bin, the 12-triangle
blade at rake 45 deg, 150 mm deep, +x at 1 m/s) for 15,000 steps of 2e-5 s, records the
force of the particles on the blade in 50-step block means (as the peers' CSVs), and prints
the mean Fx and Fz over t = 0.15-0.30 s beside the peers' (LIGGGHTS -78.1 / -29.5 N, Yade
-78.7 / -29.8 N); acceptance: within 5 % of their mean. Shorter runs also print the
0.005-0.03 s window, which the peers report too (LIGGGHTS -65.6 / -31.7 N, Yade -66.8 / -30.9 N).
The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
import warp as wp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from case_t import PEER_T_NARROW, build_case_t  # noqa: E402

PEER_EARLY = {"liggghts": {"Fx": -65.6, "Fz": -31.7}, "yade": {"Fx": -66.8, "Fz": -30.9}}


def window_mean(history, t0, t1):
    sel = (history["time"] > t0 + 1e-12) & (history["time"] <= t1 + 1e-12)
    return history["force"][sel].mean(axis=0) if sel.any() else None


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=15000)
    p.add_argument("--device", default="cpu")
    p.add_argument("--csv", default=os.path.join(os.path.dirname(__file__), "out", "T_narrow_force.csv"))
    p.add_argument("--tool-resolution", type=float, default=None, help="use a fine parametric blade [m edge]")
    args = p.parse_args(argv)
    wp.config.quiet = True
    wp.init()
    t0 = time.perf_counter()
    sim, tool, meta = build_case_t("T_narrow", args.device, tool_resolution=args.tool_resolution)
    sim.step(1)
    setup = time.perf_counter() - t0

    def progress(s, done):
        if done % 2500 == 0:
            print(f"  step {done + 1}/{args.steps}, {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)

    start = time.perf_counter()
    sim.step(args.steps - 1, progress=progress)
    wall = time.perf_counter() - start
    h = tool.force_history()
    os.makedirs(os.path.dirname(os.path.abspath(args.csv)), exist_ok=True)
    np.savetxt(args.csv, np.column_stack([h["time"], h["force"]]), delimiter=",", header="time,Fx,Fy,Fz",
               comments="", fmt="%.6g")
    n = sim.model.particle_count
    result = {"case": "T_narrow", "n": n, "steps": args.steps, "device": str(sim.device),
              "triangles": len(tool.triangles), "wall_s": round(wall, 2), "setup_s": round(setup, 2),
              "ns_per_particle_step": round(1e9 * wall / (n * (args.steps - 1)), 1), "csv": args.csv}
    for label, (a, b), peers in (("early", (0.005, 0.03), PEER_EARLY), ("steady", (0.15, 0.30), PEER_T_NARROW)):
        mean = window_mean(h, a, b) if h["time"][-1] >= b - 1e-9 else None
        if mean is None:
            continue
        ref = {k: 0.5 * (peers["liggghts"][k] + peers["yade"][k]) for k in ("Fx", "Fz")}
        dev = {k: (float(mean[i]) - ref[k]) / abs(ref[k]) for k, i in (("Fx", 0), ("Fz", 2))}
        result[label] = {"window_s": [a, b], "Fx": round(float(mean[0]), 2), "Fy": round(float(mean[1]), 2),
                         "Fz": round(float(mean[2]), 2), "peers_mean": ref,
                         "rel_dev": {k: round(v, 4) for k, v in dev.items()},
                         "within_5pct": bool(all(abs(v) <= 0.05 for v in dev.values()))}
        print(f"{label} t = {a}-{b} s: warpdem Fx = {mean[0]:.1f} N, Fz = {mean[2]:.1f} N; peers' mean "
              f"Fx = {ref['Fx']:.1f} N, Fz = {ref['Fz']:.2f} N (LIGGGHTS {peers['liggghts']}, Yade "
              f"{peers['yade']}); deviation Fx {dev['Fx']:+.1%}, Fz {dev['Fz']:+.1%}", file=sys.stderr)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
