"""``warpdem sweep``: the command line of :mod:`warpdem.sweep` (registered by :mod:`warpdem.cli`).

::

    warpdem sweep SCENE --set tool.speed=0.5,1,1.5,2.4 --set tool.geometry.rake_deg=15,30,45 -o DIR
    warpdem sweep SCENE --set tool.speed=1,2 --set run.duration=0.2,0.1 --zip -o DIR
    warpdem sweep SCENE --plan plan.csv [--workers N] [--device cuda] [--scheduler tcp://HOST:8786] -o DIR
    warpdem sweep SCENE --plan plan.csv -o DIR --resume

Exit codes: 0 every run done, 1 some run failed (its row says why) or the sweep was stopped,
2 bad input (a plan problem, a busy folder): nothing ran.
"""

from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["add_parser"]


def add_parser(sub) -> None:
    """Add the ``sweep`` subcommand to an argparse subparsers object."""
    p = sub.add_parser("sweep", help="run a scene over a matrix of parameter values; one table, plots, a variant stage")
    p.add_argument("scene", help="scene file (.usda/.usdc/.usd)")
    p.add_argument("--set", action="append", default=[], metavar="PATH=V1,V2,...",
                   help="a scene parameter path and its values (repeat: every combination, or see --zip)")
    p.add_argument("--zip", action="store_true", help="take the i-th value of every --set together (equal lengths)")
    p.add_argument("--plan", help="CSV with one row per run; its columns are dotted scene paths")
    p.add_argument("-o", "--output", help="sweep folder (default out/<scene file name>_sweep)")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (0: in this process; default 1)")
    p.add_argument("--device", default="cpu",
                   help="cpu, cuda (every GPU, one a worker), or a Warp device such as cuda:1")
    p.add_argument("--scheduler", help="address of a running Dask scheduler (needs warpdem[dask])")
    p.add_argument("--window", help="travel window FROM,TO [m] of the force statistics (default: the second half)")
    p.add_argument("--share-bed", default="", metavar="PATH[,PATH...]",
                   help="paths (or prefixes such as contact) whose levels start from one bed, settled with the "
                        "scene's own values there")
    p.add_argument("--resume", action="store_true", help="continue a stopped sweep: rows already done are kept")
    p.add_argument("--no-previews", action="store_true", help="no PNG previews per run")
    p.add_argument("--batch", default="auto", metavar="auto|W",
                   help="runs that differ only in their tools share one simulation, W at most (auto: 16 on a GPU, "
                        "none on the CPU; 1: every run alone); results are those of each run alone")
    p.set_defaults(handler=_sweep)


def _batch_number(text: str) -> int:
    from .plan import PlanError

    try:
        value = int(text)
        assert value >= 1
    except (ValueError, AssertionError):
        raise PlanError([f"--batch {text}: give 'auto' or a number of runs >= 1"]) from None
    return value


def _devices(device: str, workers: int) -> tuple[str | None, list | None]:
    if device != "cuda":
        return device, None
    import warp as wp

    count = wp.get_cuda_device_count()
    if count == 0:
        return "cuda:0", None  # refused by the run itself, with Warp's message
    return "cuda:0", [f"cuda:{i}" for i in range(min(count, max(workers, 1)))]


def _sweep(args) -> int:
    import warp as wp

    from ..scene.usd import load_scene
    from .execute import run_sweep
    from .plan import PlanError, csv_plan, grid_plan

    wp.config.log_level = wp.LOG_WARNING
    wp.config.quiet = True
    scene = load_scene(args.scene)
    if args.plan and args.zip:
        raise PlanError(["--zip combines --set lists; with --plan every row is a run already"])
    if args.plan:
        plan = csv_plan(scene, args.plan, extra_sets=args.set)
    elif args.set:
        plan = grid_plan(scene, args.set, zip_factors=args.zip)
    else:
        raise PlanError(["nothing to sweep: give --set PATH=V1,V2,... or --plan PLAN.csv"])
    window = None
    if args.window:
        try:
            window = tuple(float(v) for v in args.window.split(","))
            assert len(window) == 2 and window[1] > window[0]
        except (ValueError, AssertionError):
            raise PlanError([f"--window {args.window}: expected FROM,TO [m] with TO > FROM"]) from None
    out = Path(args.output) if args.output else Path("out") / f"{Path(args.scene).stem}_sweep"
    device, devices = _devices(args.device, args.workers)
    print(f"sweep of {scene.name}: {len(plan)} runs over {', '.join(plan.factors)} -> {out}", file=sys.stderr)

    def progress(row):
        state = row["status"] if row["status"] == "done" else f"{row['status']}: {row['error']}"
        print(f"  run {int(row['run']):3d} {state} ({row.get('wall_time', 0):.1f} s)", file=sys.stderr)

    try:
        result = run_sweep(scene, plan, out, workers=args.workers, device=device, devices=devices,
                           scheduler=args.scheduler, resume=args.resume, window=window,
                           share_bed=tuple(p for p in args.share_bed.split(",") if p),
                           previews=not args.no_previews, on_row=progress,
                           batch=args.batch if args.batch == "auto" else _batch_number(args.batch))
    except KeyboardInterrupt:
        print(f"warpdem: error: stopped; finished rows are in {out / 'sweep.csv'}\n"
              f"  continue with: warpdem sweep {args.scene} ... -o {out} --resume", file=sys.stderr)
        return 1
    failed = [r for r in result.rows if r["status"] != "done"]
    print(f"done: {len(result.rows) - len(failed)} of {len(result.rows)} runs"
          + (f"; failed: {', '.join(str(r['run']) for r in failed)} (see the error column)" if failed else ""))
    print(f"  CSV : {result.csv}")
    print(f"  USD : {result.usd}")
    print(f"  PNG : {len(result.plots)} plots in {out / 'plots'}")
    return 1 if failed else 0
