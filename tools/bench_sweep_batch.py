"""A 12-run sweep of the T_narrow bed on one GPU, batched worlds against one run at a time (issue 16, target 5).

    PYTHONPATH=$PWD python3 tools/bench_sweep_batch.py --device cuda:0 --out $OUT/sweep_batch
    PYTHONPATH=$PWD python3 tools/bench_sweep_batch.py --device cpu --quick --out /tmp/sweep_batch   # a check

The scene: the peers' T_narrow start state as a file bed (28,757 spheres in the 0.7 x 0.12 x 0.4 m bin,
warpdem.bench.case_t, ../shared/peers/data; WARPDEM_PEERS overrides), the case-S material for spheres, walls
and blade, Hertz-Mindlin with history, dt 2e-5 s, a flat blade 50 mm wide (300 x 10 mm, as the peers')
starting at x = 0.25 m and travelling at 1 m/s for 0.2 s (10,000 steps; the bed settles 0.01 s first).
The sweep: rake 30 / 45 / 60 / 75 deg x depth 100 / 125 / 150 mm (12 runs, one speed: one duration), run
through :func:`warpdem.sweep.run_sweep` end to end twice, each into a fresh folder: ``batch=1`` (every run
alone, in this process) and ``batch=12`` (the 12 runs as batched worlds of one simulation). The kernels are
compiled before either timing (a one-run sweep first, not timed). Prints one JSON line: both wall times,
their ratio, every row's draught, and whether the two tables agree cell for cell (they must: a batched run
is bitwise its run alone).

``--quick``: 2 rakes x 2 depths over 0.02 s (the set-up and the equality, in a minute on a CPU).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RAKES, DEPTHS, DURATION = (30.0, 45.0, 60.0, 75.0), (0.100, 0.125, 0.150), 0.2
QUICK_RAKES, QUICK_DEPTHS, QUICK_DURATION = (45.0, 75.0), (0.100, 0.150), 0.02


def t_narrow_scene(duration: float):
    """The T_narrow bed and blade as a scene (see the module docstring)."""
    import json as _json
    import os

    from warpdem.bench.case_t import CASE_FILES, CASE_T_DT, PEERS, case_t_material
    from warpdem.contact.law import ContactLaw
    from warpdem.scene.tree import BedSpec, BinSpec, PairSpec, RunSpec, Scene, ToolSpec

    stem = os.path.join(PEERS, "data", CASE_FILES["T_narrow"])
    with open(stem + ".json") as f:
        meta = _json.load(f)
    soil = case_t_material()
    return Scene(
        name="t_narrow_sweep", description="T_narrow bed (the peers' start state) and flat blade, tools/bench_sweep_batch.py",
        soil=soil, wall=soil, bin=BinSpec(meta["lx"], meta["ly"], meta["lz"]),
        bed=BedSpec(kind="file", file=stem + ".txt.xz", file_format="text", file_length_unit="m", settle_time=0.01),
        tools=[ToolSpec("blade", shape="flat_blade", material=soil, depth=0.15, start_x=meta["xedge"], speed=1.0,
                        record_every=50, geometry={"width": 0.05, "height": 0.30, "thickness": 0.01, "rake_deg": 45.0})],
        pairs=[PairSpec(soil.name, soil.name, friction=0.5, restitution=0.3)],
        contact=ContactLaw(normal="hertz", tangential="history"),
        run=RunSpec(dt=CASE_T_DT, duration=duration, output_interval=0.01, frames_per_chunk=10))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cuda:0")
    p.add_argument("--out", default=str(ROOT / "out" / "sweep_batch"))
    p.add_argument("--quick", action="store_true")
    args = p.parse_args(argv)
    import warp as wp

    wp.config.quiet = True
    wp.init()
    from warpdem.sweep import grid_plan, read_table, run_sweep

    rakes, depths, duration = (QUICK_RAKES, QUICK_DEPTHS, QUICK_DURATION) if args.quick else (RAKES, DEPTHS, DURATION)
    scene = t_narrow_scene(duration)
    sets = ["tool.geometry.rake_deg=" + ",".join(f"{r:g}" for r in rakes), "tool.depth=" + ",".join(f"{d:g}" for d in depths)]
    plan = grid_plan(scene, sets)
    out = Path(args.out)
    shutil.rmtree(out, ignore_errors=True)
    warm = grid_plan(scene, ["tool.depth=0.1", "run.duration=0.01"])
    run_sweep(scene, warm, out / "warm_up", workers=0, device=args.device, plots=False, previews=False, batch=1)
    run_sweep(scene, grid_plan(scene, ["tool.depth=0.1,0.11", "run.duration=0.01"]), out / "warm_up_batch",
              workers=0, device=args.device, plots=False, previews=False, batch=2)  # the group kernels too
    timings, results = {}, {}
    for name, batch in (("alone", 1), ("batched", len(plan))):
        start = time.perf_counter()
        results[name] = run_sweep(scene, plan, out / name, workers=0, device=args.device, batch=batch)
        timings[name] = time.perf_counter() - start
        print(f"{name}: {len(plan)} runs in {timings[name]:.1f} s", file=sys.stderr)

    def cells(csv):
        return [{k: v for k, v in row.items() if not k.startswith(("wall_time", "batch"))} for row in read_table(csv)[1]]

    rows = results["batched"].rows
    figures = {
        "bench": "sweep_batch", "case": scene.name, "device": rows[0]["device"],
        "card": wp.get_device(args.device).name, "runs": len(plan), "particles": rows[0]["particles"],
        "steps_per_run": int(round(duration / scene.run.dt)),
        "alone_s": round(timings["alone"], 2), "batched_s": round(timings["batched"], 2),
        "alone_over_batched": round(timings["alone"] / timings["batched"], 2),
        "failed": [r["run"] for r in rows if r["status"] != "done"],
        "batch_sizes": sorted({r["batch"] for r in rows}),
        "tables_equal": cells(results["alone"].csv) == cells(results["batched"].csv),
        "draught_mean_N": {f"rake {r['tool.geometry.rake_deg']:g}, depth {r['tool.depth']:g}": round(r["draught_mean"], 3)
                           for r in rows if r["status"] == "done"},
        "output": str(out),
    }
    print(json.dumps(figures))
    return 0 if not figures["failed"] and figures["tables_equal"] else 1


if __name__ == "__main__":
    sys.exit(main())
