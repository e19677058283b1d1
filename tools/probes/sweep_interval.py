"""Where the paper-sized sweep run's step goes beyond its graph (issue 16, target 3).

    python tools/probes/sweep_interval.py [--device cuda:0] [--far 20000] [--quick]

`tools/run_sweep_paper.py` ran its 50,000 steps at 309 us a step on an H200 (2026-12-25) while
`tools/gpu_kernel_times.py --case sweep` replayed its graph at 186 us a step. This builds the same simulation
(the paper scene, its settled bed, its tool and bonds: warpdem.bench.sweep_paper, scene.build) and times, at the
run's start and again ``--far`` steps into it (the sweep engaged):

- ``graph``: ``Simulation._run_steps(500)`` and a synchronisation (graph replays only);
- ``step``: ``Simulation.step(500)`` (one checked interval: the roll-back snapshot, the status read, the
  interactions' after_interval);

each three times, one JSON line a measurement. Their difference is the interval's own cost; a graph time that
grows with the travel is the engaged tool's.
"""

from __future__ import annotations

import argparse
import json
import time

import warp as wp


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cuda:0")
    p.add_argument("--far", type=int, default=20000, help="steps run before the second set of timings")
    p.add_argument("--quick", action="store_true", help="the quick paper scene (a smoke test on the CPU)")
    p.add_argument("--bvh", default=None, help="the tool mesh's BVH constructor (default: the Tool's)")
    p.add_argument("--only-far", action="store_true", help="time only after --far steps")
    args = p.parse_args(argv)
    wp.config.quiet = True
    wp.init()
    from warpdem.bench.sweep_paper import paper_scene
    from warpdem.scene.build import build_simulation, make_bed

    if args.bvh:
        import warpdem.interactions.tool as tool_module
        tool_module.TOOL_BVH_CONSTRUCTOR = args.bvh
    scene = paper_scene(quick=args.quick)
    t0 = time.perf_counter()
    bed = make_bed(scene, device=args.device)
    sim, tools, _ = build_simulation(scene, bed, device=args.device)
    print(json.dumps({"built_s": round(time.perf_counter() - t0, 2), "n": sim.model.particle_count,
                      "contact_path": sim.contact_path, "check_interval": sim.check_interval}), flush=True)
    sim.step(500)  # compile, capture
    for where in (("far",) if args.only_far else ("start", "far")):
        if where == "far":
            sim.step(args.far)
        for _ in range(3):
            wp.synchronize_device(sim.device)
            t = time.perf_counter()
            sim._run_steps(500)
            wp.synchronize_device(sim.device)
            graph = time.perf_counter() - t
            for interaction in sim.interactions:  # (the tool's history ring holds one interval: flush it)
                getattr(interaction, "after_interval", lambda s: None)(sim)
            t = time.perf_counter()
            sim.step(500)
            step = time.perf_counter() - t
            print(json.dumps({"at_step": sim.state.step_count, "where": where, "bvh": args.bvh or "default",
                              "graph_us_per_step": round(graph / 500 * 1e6, 1),
                              "step_us_per_step": round(step / 500 * 1e6, 1),
                              "draught_N": round(float(-tools[0].mean_force(sim.time - 0.01)[0]), 1)}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
