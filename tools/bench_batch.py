"""Batched worlds on one device (issue 16, target 1): W copies of the T_narrow bed in one simulation, each world
its own blade at its own speed, against the single run.

    PYTHONPATH=$PWD python3 tools/bench_batch.py --device cuda:0 --worlds 1 4 16 32 [--steps 3000]
    PYTHONPATH=$PWD python3 tools/bench_batch.py --device cpu --worlds 1 2 --steps 100     # a quick check

The bed, walls, material and dt are case T_narrow's (warpdem.bench.case_t: the peers' 28,757 spheres and
12-triangle blade, Hertz-Mindlin with history, dt 2e-5 s); world k's blade moves at 1.0 + 0.05 k m/s. For each
W: build, 200 warm-up steps (kernel loads, graph capture: excluded), then ``--steps`` timed steps with the
device synchronised around them; the figure is the aggregate W N steps / wall. The contact path is the
automatic choice for each size (on a GPU the slot path below 65,536 spheres, the particle path above), as a
user would get it; that choice alone sums the same forces in another order.

``--tools separate group`` (both by default): the W blades as W Tool interactions (about six launches a
step each) and as one ToolGroup (the same launches once for all).

Equality: unless ``--no-check``, the largest batch is run once more with the single run's contact
path (with a ToolGroup where "group" is asked for), and worlds 0 and W-1 are compared with those two runs made alone, each for warm-up + steps steps:
positions and the blade's force history bit for bit (tests/test_worlds.py asserts the same on the CPU).

One JSON line per run (``"bench": "batch"``), then a summary line.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import warp as wp

from warpdem.bench.batch_t import build_batch_t as build, speed_of

WARM = 200


def timed(worlds: int, device, steps: int, contact_path: str | None = None, first_world: int = 0,
          group: bool = False, skin: float | None = None) -> dict:
    t0 = time.perf_counter()
    sim, tools = build(worlds, device, first_world=first_world, contact_path=contact_path, group=group, skin=skin)
    sim.step(WARM)
    wp.synchronize_device(device)
    built = time.perf_counter() - t0
    start = time.perf_counter()
    sim.step(steps)
    wp.synchronize_device(device)
    wall = time.perf_counter() - start
    n = sim.model.particle_count
    return {"bench": "batch", "device": str(device), "card": wp.get_device(device).name, "worlds": worlds,
            "particles": n, "particles_per_world": n // worlds, "steps": steps, "warm_up_steps": WARM,
            "tools": "group" if group and worlds > 1 else "separate", "skin_m": sim.skin, "contact_path": sim.contact_path, "wall_s": round(wall, 4), "setup_and_warm_up_s": round(built, 2),
            "us_per_step": round(1e6 * wall / steps, 2), "aggregate_particle_steps_per_s": n * steps / wall,
            "rebuilds": sim.report()["rebuilds"],
            "mean_draught_N": [round(float(-t.force_history()["force"][:, 0].mean()), 4) for t in tools],
            "_sim": sim, "_tools": tools}


def public(row: dict) -> dict:
    return {k: v for k, v in row.items() if not k.startswith("_")}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cuda:0")
    p.add_argument("--worlds", type=int, nargs="+", default=[1, 4, 16, 32])
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--tools", nargs="+", choices=["separate", "group"], default=["separate", "group"],
                   help="the blades as separate Tool interactions and/or as one ToolGroup (W > 1)")
    p.add_argument("--no-check", action="store_true", help="skip the equality check")
    p.add_argument("--skins", type=float, nargs="+", default=[None],
                   help="neighbour-list skins to time [m] (default: warpdem.engine.simulation.default_skin)")
    p.add_argument("--contact-path", default=None, choices=["slot", "particle"],
                   help="the contact path of every timed run (default: the automatic choice)")
    args = p.parse_args()
    wp.init()
    device = wp.get_device(args.device)
    rows = []
    for w in args.worlds:
        for mode, skin in ((m, k) for m in (["separate"] if w == 1 else args.tools) for k in args.skins):
            row = timed(w, device, args.steps, group=mode == "group", skin=skin, contact_path=args.contact_path)
            print(json.dumps(public(row)), flush=True)
            rows.append(row)
            row.pop("_sim"), row.pop("_tools")
    single = next((r for r in rows if r["worlds"] == 1), None)
    summary = {"bench": "batch_summary", "card": device.name, "steps": args.steps}
    if single:
        for r in rows:
            key = f"W{r['worlds']}_{r['tools']}" + (f"_skin{r['skin_m']:g}" if len(args.skins) > 1 else "")
            summary[f"{key}_over_single"] = round(r["aggregate_particle_steps_per_s"]
                                                  / single["aggregate_particle_steps_per_s"], 2)
            summary[f"{key}_in_time_of_singles"] = round(r["wall_s"] / single["wall_s"], 2)
    if not args.no_check:
        largest = max(args.worlds)
        path = single["contact_path"] if single else None
        batch = timed(largest, device, args.steps, contact_path=path, group="group" in args.tools)
        x = batch["_sim"].positions()
        check = {}
        for k in sorted({0, largest - 1}):
            alone = timed(1, device, args.steps, contact_path=batch["contact_path"], first_world=k)
            first, count = batch["_sim"].model.world_ranges[k]
            same_x = bool(np.array_equal(x[first:first + count], alone["_sim"].positions()))
            fa = alone["_tools"][0].force_history()["force"]
            fb = batch["_tools"][k].force_history()["force"]
            check[f"world{k}"] = {"speed": speed_of(k), "positions_bitwise": same_x,
                                  "force_history_bitwise": bool(np.array_equal(fa, fb)),
                                  "draught_alone_N": alone["mean_draught_N"][0],
                                  "draught_batched_N": batch["mean_draught_N"][k]}
        summary["check"] = {"worlds": largest, "tools": batch["tools"], "contact_path": batch["contact_path"], **check}
    print(json.dumps(summary), flush=True)


if __name__ == "__main__":
    main()
