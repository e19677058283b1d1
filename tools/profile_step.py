"""Time each kernel of a step separately (CPU or GPU), on a case-T state after some steps.

    python tools/profile_step.py [--case T_narrow|T|S] [--n 30000] [--warm 500] [--steps 100] [--device cpu]

Runs ``--warm`` steps (graph replay, as a normal run), then ``--steps`` more steps launched
one kernel at a time (no graph) with every ``wp.launch`` / ``wp.copy`` timed on its own
(synchronised around each call, so the host overhead of a launch, ~10-50 us, is included:
compare the sum against the graph-replayed step time printed below it). The rebuild
kernels run only on the steps that rebuild; their per-step share is their total over the
steps. The per-interval work of ``Simulation.step`` (the roll-back snapshot copy and the
status read) is timed separately and divided by ``check_interval``.
The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import warp as wp

from warpdem.bench.profile import LaunchTimer, add_case_arguments, build_case


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_case_arguments(p, case="T_narrow", n=30_000)
    p.add_argument("--warm", type=int, default=500, help="steps run (graph) before profiling")
    p.add_argument("--steps", type=int, default=100, help="steps profiled kernel by kernel")
    p.add_argument("--device", default="cpu")
    args = p.parse_args(argv)
    wp.config.quiet = True
    wp.init()
    device = wp.get_device(args.device)
    sim = build_case(args.case, args.n, args.device, args.pairs_once,
                     args.reorder_every, args.shuffle, worlds=args.worlds, contact_path=args.contact_path,
                     skin=args.skin)
    n = sim.model.particle_count
    sim.step(args.warm)
    rebuilds0 = sim.state.rebuild_count

    # graph-replayed steps (the real cost per step), then kernel by kernel from the same state
    snapshot = sim.state.like()
    snapshot.assign(sim.state)
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    sim._run_steps(args.steps)
    wp.synchronize_device(device)
    graph_s = (time.perf_counter() - t0) / args.steps
    rebuilds_graph = sim.state.rebuild_count - rebuilds0
    sim.state.assign(snapshot)

    with LaunchTimer(device) as timer:
        for _ in range(args.steps):
            sim._launch_step()
    rebuilds_profiled = sim.state.rebuild_count - rebuilds0

    # per-interval work of Simulation.step
    reps = 20
    t0 = time.perf_counter()
    for _ in range(reps):
        snapshot.assign(sim.state)
    wp.synchronize_device(device)
    snap_s = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    for _ in range(reps):
        sim.state.status.numpy()
    status_s = (time.perf_counter() - t0) / reps

    rows = []
    for name, total in sorted(timer.total.items(), key=lambda kv: -kv[1]):
        per_step = total / args.steps
        rows.append({"kernel": name, "calls_per_step": round(timer.calls[name] / args.steps, 3),
                     "us_per_call": round(1e6 * total / timer.calls[name], 1),
                     "us_per_step": round(1e6 * per_step, 1), "ns_per_particle_step": round(1e9 * per_step / n, 1)})
    interval = sim.check_interval
    rows.append({"kernel": f"snapshot copy (once per {interval} steps)", "calls_per_step": round(1 / interval, 4),
                 "us_per_call": round(1e6 * snap_s, 1), "us_per_step": round(1e6 * snap_s / interval, 1),
                 "ns_per_particle_step": round(1e9 * snap_s / interval / n, 2)})
    rows.append({"kernel": f"status read (once per {interval} steps)", "calls_per_step": round(1 / interval, 4),
                 "us_per_call": round(1e6 * status_s, 1), "us_per_step": round(1e6 * status_s / interval, 2),
                 "ns_per_particle_step": round(1e9 * status_s / interval / n, 3)})
    summed = sum(r["us_per_step"] for r in rows)
    print(f"{args.case}: N = {n}, after {args.warm} steps, {args.steps} steps profiled on {device}; "
          f"rebuilds {rebuilds_profiled} (graph run of the same steps: {rebuilds_graph}); "
          f"neighbour capacity {sim.state.neighbor_capacity}, pairs_once {sim.pairs_once}", file=sys.stderr)
    print(f"{'kernel':52s} {'calls/step':>10s} {'us/call':>10s} {'us/step':>10s} {'ns/p-step':>10s} {'share':>6s}",
          file=sys.stderr)
    for r in rows:
        print(f"{r['kernel'][:52]:52s} {r['calls_per_step']:10} {r['us_per_call']:10} {r['us_per_step']:10} "
              f"{r['ns_per_particle_step']:10} {100 * r['us_per_step'] / summed:5.1f}%", file=sys.stderr)
    print(f"{'sum (launched one by one, host overhead included)':52s} {'':10s} {'':10s} {summed:10.1f} "
          f"{1e3 * summed / n:10.1f}", file=sys.stderr)
    print(f"{'graph-replayed step':52s} {'':10s} {'':10s} {1e6 * graph_s:10.1f} {1e9 * graph_s / n:10.1f}",
          file=sys.stderr)
    print(json.dumps({"case": args.case, "n": n, "warm": args.warm, "steps": args.steps, "device": str(device),
                      "rebuilds": rebuilds_profiled, "graph_us_per_step": round(1e6 * graph_s, 1),
                      "graph_ns_per_particle_step": round(1e9 * graph_s / n, 1), "rows": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
