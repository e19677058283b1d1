"""``warpdem calibrate --measured DATA.csv --scene SCENE.usda -o REPORT_DIR`` (docs/calibration.md)."""

from __future__ import annotations

import argparse
import logging
import sys

__all__ = ["add_parser"]

log = logging.getLogger("warpdem")


def add_parser(sub) -> None:
    """Add the ``calibrate`` subcommand to an argparse subparsers object."""
    p = sub.add_parser("calibrate", help="measured data -> the effect the model lacks -> add it, refit, report "
                                         "(docs/calibration.md)")
    p.add_argument("--measured", required=True, help="measured data CSV: header, units row, one row per condition "
                   "(tool runs, or lab tests: lab.normal_stress for direct shear, lab.confining_pressure for triaxial)")
    p.add_argument("--scene", required=True, help="scene file (.usda/.usdc/.usd) the conditions are applied to")
    p.add_argument("-o", "--output", required=True, help="report folder (report.md, report.json, calibrated.usda)")
    p.add_argument("--effects", default="all", help="candidate effects: all, or names (comma separated)")
    p.add_argument("--free", default="", help="base parameters refitted with every candidate, e.g. soil.friction")
    p.add_argument("--set", action="append", default=[], metavar="PATH=VALUE",
                   help="a setting of every run (repeatable): a scene path (changes the scene) or a lab test's "
                        "lab.* path, e.g. --set lab.displacement=0.005")
    p.add_argument("--window", help="travel window FROM,TO [m] of the force statistics (default: the second half)")
    p.add_argument("--replicates", type=int, default=3, help="realisations per condition (>= 2; default 3)")
    p.add_argument("--fit-top", type=int, default=3, metavar="N",
                   help="candidates fitted with real runs: the N leading ones by their interpolated ΔBIC, and every "
                        "other within the BIC margin of the best (default 3; fewer cost fewer runs)")
    p.add_argument("--combination-levels", type=int, default=None, metavar="N",
                   help="values of the added effect at which each pair of effects found to fit as well as the one "
                        "is run (default 3: the pair's, then half way nearer the scene's value while a pair fits; "
                        "0: no pairs sought)")
    p.add_argument("--common-offset", action="store_true",
                   help="take the replicate beds' offset common to every condition into chi2, the BIC and the "
                        "intervals (off by default: measured worse on the CI blade's data; docs/calibration.md)")
    p.add_argument("--device", default="cpu", help="cpu, cuda or a Warp device such as cuda:1")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (0: in this process; default 1)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler (needs warpdem[dask])")
    p.add_argument("--cache", help="run cache folder shared across data sets (default REPORT_DIR/cache)")
    p.add_argument("--overwrite", action="store_true", help="replace an earlier report in the folder")
    p.add_argument("--recheck-outliers", action=argparse.BooleanOptionalAction, default=True,
                   help="run a condition the baseline misses by 3 or more uncertainties, where the others fit, on as "
                        "many beds again before believing it (docs/calibration.md, step 1; on by default)")
    p.set_defaults(handler=_calibrate)


def _calibrate(args) -> int:
    from ..scene.tree import SceneError
    from .loop import calibrate

    window = None
    if args.window:
        try:
            window = tuple(float(v) for v in args.window.split(","))
            assert len(window) == 2 and window[0] < window[1]
        except (ValueError, AssertionError):
            raise SceneError([f"--window '{args.window}': give FROM,TO [m] with FROM < TO"],
                             source="warpdem calibrate") from None
    free = tuple(p.strip() for p in args.free.split(",") if p.strip())
    settings = {}
    for text in args.set:
        path, _, value = text.partition("=")
        if not path.strip() or not value.strip():
            raise SceneError([f"--set '{text}': give PATH=VALUE, e.g. lab.displacement=0.005"],
                             source="warpdem calibrate")
        settings[path.strip()] = _value(path.strip(), value.strip(), args.scene)

    def progress(text: str) -> None:
        print(f"[calibrate] {text}", file=sys.stderr, flush=True)

    from .effects import EffectError
    from .loop import CalibrationError
    from .runs import RunBroken, RunFailed, WorkerDied

    levels = {}
    if args.combination_levels is not None:
        if args.combination_levels < 0:
            raise SceneError([f"--combination-levels {args.combination_levels}: give 0 (no pairs sought) or more"],
                             source="warpdem calibrate")
        levels["combination_levels"] = args.combination_levels
    try:
        result = calibrate(args.measured, args.scene, args.output, effects=args.effects, free=free,
                           settings=settings, window=window,
                           replicates=args.replicates, fit_top=args.fit_top, device=args.device, workers=args.workers,
                           scheduler=args.scheduler, cache=args.cache, overwrite=args.overwrite,
                           recheck_outliers=args.recheck_outliers, common_offset=args.common_offset,
                           progress=progress, **levels)
    except (CalibrationError, EffectError) as exc:
        raise SceneError([str(exc)], source="warpdem calibrate") from None
    except (RunFailed, RunBroken, WorkerDied) as exc:
        log.error("warpdem calibrate: %s (finished runs are kept in the cache: run again to go on)", exc)
        return 1
    added = f" ({', '.join(result.effects_added)})" if result.effects_added else ""
    print(f"{args.output}: verdict {result.verdict}{added}; {result.runs} DEM runs ({result.runs_made} made), "
          f"{result.wall_s:.0f} s; report.md, report.json, calibrated.usda")
    for path, p in result.parameters.items():
        print(f"  {path} = {p['value']:.4g} {p['unit']}" + (f"  (68 %: {p['interval'][0]:.4g} .. {p['interval'][1]:.4g})"
                                                           if p.get("interval") else ""))
    return 0


def _value(path: str, text: str, scene_path: str):
    """The value of ``--set PATH=TEXT``: a number for a lab path, the scene's type for a scene path."""
    from ..lab.conditions import is_lab_path
    from ..scene.tree import SceneError
    from ..sweep.plan import _current, coerce

    try:
        if is_lab_path(path):
            return float(text)
        from ..scene.usd_read import load_scene

        return coerce(text, _current(load_scene(scene_path), path), path)
    except KeyError:
        raise SceneError([f"--set {path}: not a parameter of scene {scene_path}"], source="warpdem calibrate") from None
    except ValueError as exc:
        raise SceneError([f"--set {path}={text}: {exc}"], source="warpdem calibrate") from None
