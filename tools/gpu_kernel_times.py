"""Where the GPU time of a step goes: per-kernel device times from Warp's CUDA activity timer.

    python3 tools/gpu_kernel_times.py --case T|T_narrow|S [--n 1000000] [--warm 200] [--steps 200]
        [--device cuda:0] [--pairs-once {auto,on,off}] [--no-graph-timing]

Builds the case (S: ``--n`` particles, poly radii; T / T_narrow: the peers' start state from
WARPDEM_PEERS, ``--n`` unused), runs ``--warm`` steps as a normal run (graph replay), then
``--steps`` steps with the graph off inside ``wp.timing_begin(TIMING_KERNEL | TIMING_KERNEL_BUILTIN
| TIMING_MEMCPY | TIMING_MEMSET)`` / ``wp.timing_end()``: CUDA events around each launch, so the
times are the device's. Per kernel: calls (the rebuild kernels run only on the steps that
rebuild: their calls are below one a step), total, us a step, share of the sum. Then the same
number of steps replayed as a CUDA graph (captured first, untimed) are timed with
``wp.synchronize`` around them; the ratio sum-of-activities / graph step shows how much of the
graph step is kernel time (below 1: gaps between graph nodes; above 1: see the notes).

Notes on reading the figures:
- Without the graph, ``wp.capture_if`` reads the rebuild flag on the host every step: one
  ``memcpy DtoH`` (and a stream sync) a step that the graphed step does not have.
- The events bracket each launch on the stream; when the host is slower than the kernels (small
  kernels, ~5 us of launch work each), a kernel's span can include the wait for its own launch,
  so short kernels read high here. ncu's ``gpu__time_duration`` (tools/ncu_bytes.sh) is exact.
- On a CPU device the activity timer records nothing: the steps are then timed with a
  synchronised wall clock around each ``wp.launch`` / ``wp.copy`` (as tools/profile_step.py),
  host overhead included, and the output says so ("timing": "wall-per-launch").
- On CUDA, cuProfilerStart / cuProfilerStop bracket the un-graphed steps, so that
  ``ncu --profile-from-start off`` profiles just those.

Prints a markdown table to stderr and one JSON line on stdout at the end.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import sys
import time
from collections import defaultdict

import warp as wp

from warpdem.bench.ncu import kernel_key
from warpdem.bench.profile import LaunchTimer, add_case_arguments, build_case

ACTIVITY_FILTER = wp.TIMING_KERNEL | wp.TIMING_KERNEL_BUILTIN | wp.TIMING_MEMCPY | wp.TIMING_MEMSET
KINDS = {wp.TIMING_KERNEL: "kernel", wp.TIMING_KERNEL_BUILTIN: "builtin", wp.TIMING_MEMCPY: "memcpy",
         wp.TIMING_MEMSET: "memset"}


def cuda_profiler(device, start: bool) -> bool:
    """cuProfilerStart / cuProfilerStop on the device's context (no effect without a profiler)."""
    if not device.is_cuda:
        return False
    try:
        lib = ctypes.CDLL("libcuda.so.1")
        device.make_current()
        return (lib.cuProfilerStart if start else lib.cuProfilerStop)() == 0
    except (OSError, AttributeError):
        return False


def ungraphed_steps(sim, steps: int, device) -> tuple[dict, dict, dict, float, str, int]:
    """Run ``steps`` steps without the graph, timed per activity.

    Returns (total seconds, calls, kind by name, wall seconds of the steps, timing mode, rebuilds)."""
    sim.use_graph, sim._graph = False, None
    rebuilds = sim.state.rebuild_count
    wp.synchronize_device(device)
    profiling = cuda_profiler(device, True)
    wp.timing_begin(cuda_filter=ACTIVITY_FILTER)
    try:
        t0 = time.perf_counter()
        sim.step(steps)
        wp.synchronize_device(device)
        wall = time.perf_counter() - t0
    finally:  # (an error in the steps: stop recording before it propagates)
        results = wp.timing_end()
        if profiling:
            cuda_profiler(device, False)
    total, calls, kind = defaultdict(float), defaultdict(int), {}
    for r in results:
        name = kernel_key(r.name)
        total[name] += 1e-3 * r.elapsed
        calls[name] += 1
        kind[name] = KINDS.get(r.filter, str(r.filter))
    if results:
        return total, calls, kind, wall, "cuda-activity", sim.state.rebuild_count - rebuilds
    # the CPU (or a build without CUDA timing): synchronised wall clock around each launch
    print(f"wp.timing_end() recorded nothing on {device}: timing each wp.launch / wp.copy with a synchronised "
          "wall clock instead (host overhead included)", file=sys.stderr)
    rebuilds = sim.state.rebuild_count
    with LaunchTimer(device) as timer:
        sim.step(steps)
    kind = {name: "copy" if name == "wp.copy" else "kernel" for name in timer.total}
    return timer.total, timer.calls, kind, wall, "wall-per-launch", sim.state.rebuild_count - rebuilds


def graph_step_seconds(sim, steps: int, device) -> tuple[float, bool]:
    """Seconds a step of ``steps`` steps replayed as a graph (captured by an untimed run first),
    and whether the timed run had to capture again (chunks of other lengths)."""
    sim.use_graph, sim._graph = True, None
    sim.step(steps)  # capture (and compile, if needed) outside the timing
    graph = sim._graph
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    sim.step(steps)
    wp.synchronize_device(device)
    return (time.perf_counter() - t0) / steps, sim._graph is not graph


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_case_arguments(p, case="T", n=1_000_000)
    p.add_argument("--warm", type=int, default=200, help="steps run (graph) before timing")
    p.add_argument("--steps", type=int, default=200, help="steps timed kernel by kernel (and as a graph)")
    p.add_argument("--device", default="cuda:0")
    p.add_argument("--no-graph-timing", action="store_true",
                   help="only the un-graphed steps (e.g. under ncu: tools/ncu_bytes.sh)")
    args = p.parse_args(argv)
    if args.steps < 1:
        p.error("--steps must be >= 1")
    wp.config.log_level = wp.LOG_WARNING  # no greeting or module-load lines on stdout (the JSON goes there)
    wp.init()
    device = wp.get_device(args.device)
    t0 = time.perf_counter()
    sim = build_case(args.case, args.n, device, args.pairs_once,
                     args.reorder_every, args.shuffle, worlds=args.worlds, contact_path=args.contact_path,
                     skin=args.skin)
    n = sim.model.particle_count
    sim.step(args.warm)
    wp.synchronize_device(device)
    setup = time.perf_counter() - t0
    print(f"{args.case}: N = {n:,} on {device} ({device.name}), pairs_once {sim.pairs_once}, "
          f"check_interval {sim.check_interval}; set-up + {args.warm} warm steps {setup:.1f} s", file=sys.stderr)

    total, calls, kind, wall, mode, rebuilds = ungraphed_steps(sim, args.steps, device)
    summed = sum(total.values())
    graph_s, recaptured = (None, False) if args.no_graph_timing else graph_step_seconds(sim, args.steps, device)

    rows = []
    for name, seconds in sorted(total.items(), key=lambda kv: -kv[1]):
        rows.append({"name": name, "kind": kind[name], "calls": calls[name],
                     "calls_per_step": round(calls[name] / args.steps, 4),
                     "total_ms": round(1e3 * seconds, 4), "us_per_call": round(1e6 * seconds / calls[name], 2),
                     "us_per_step": round(1e6 * seconds / args.steps, 3),
                     "share": round(seconds / summed, 4) if summed > 0 else None})
    print(f"\n{args.steps} un-graphed steps ({mode}); rebuilds in them: {rebuilds}\n", file=sys.stderr)
    print("| kernel | kind | calls | calls/step | total ms | us/call | us/step | share |", file=sys.stderr)
    print("|---|---|---:|---:|---:|---:|---:|---:|", file=sys.stderr)
    for r in rows:
        print(f"| {r['name']} | {r['kind']} | {r['calls']} | {r['calls_per_step']} | {r['total_ms']:.3f} | "
              f"{r['us_per_call']:.1f} | {r['us_per_step']:.1f} | {100 * (r['share'] or 0):.1f} % |", file=sys.stderr)
    sum_us = 1e6 * summed / args.steps
    kernel_us = 1e6 * sum(total[r["name"]] for r in rows if r["kind"] in ("kernel", "builtin")) / args.steps
    print(f"| **sum** | | | | {1e3 * summed:.3f} | | {sum_us:.1f} | 100 % |", file=sys.stderr)
    print(f"\nun-graphed step, wall clock (with the timing's own overhead): {1e6 * wall / args.steps:.1f} us",
          file=sys.stderr)
    out = {"case": args.case, "n": n, "warm": args.warm, "steps": args.steps, "device": str(device),
           "device_name": device.name, "pairs_once": sim.pairs_once, "timing": mode, "rebuilds": rebuilds,
           "sum_us_per_step": round(sum_us, 3), "kernel_sum_us_per_step": round(kernel_us, 3),
           "ungraphed_wall_us_per_step": round(1e6 * wall / args.steps, 3), "graph_us_per_step": None,
           "sum_over_graph": None}
    if graph_s is not None:
        out["graph_us_per_step"] = round(1e6 * graph_s, 3)
        out["sum_over_graph"] = round(sum_us / (1e6 * graph_s), 4)
        out["graph_recaptured_while_timed"] = recaptured
        print(f"graph-replayed step: {1e6 * graph_s:.1f} us; sum of activities / graph step = "
              f"{out['sum_over_graph']:.3f} (warp kernels only: {kernel_us / (1e6 * graph_s):.3f})"
              + ("; NOTE: the graph was re-captured inside the timed run" if recaptured else ""), file=sys.stderr)
    out["kernels"] = rows
    print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
