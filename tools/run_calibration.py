"""The calibration loop end to end on engine-made data (issue 15, acceptance 1 and 4): wall time and DEM runs.

    python tools/run_calibration.py --effect rolling_resistance=0.18 --out /tmp/cal_roll             # CI scale, CPU
    python tools/run_calibration.py --effect cohesion=1.2e6 --device cuda:0 --workers 1 --out out/cal # on a GPU
    python tools/run_calibration.py --settings tools.blade.geometry.thickness=0.02 --out /tmp/cal_thick
    python tools/run_calibration.py --effect cohesion_gradient=3e7 --replicates 3 --fit-top 1 --out /tmp/cal_grad

The scene is warpdem.bench.blade_ci (about 1,300 spheres, 2 x 2 x 2 design over depth, rake and speed)
unless --scene names another scene file (its first tool's depth, rake and speed are the factors; give
--depths, --rakes, --speeds). Data: the effect switched on, two realisations on beds the loop never uses,
3 % Gaussian noise. Prints one JSON line: verdict, chosen effect, fitted value, runs used and made, wall
time of the loop (the cache folder --cache is kept: a second call with other data reuses the library's
runs, which is how the loop is meant to be used).
"""

from __future__ import annotations

import argparse
import json
import time


def _pairs(items):
    out = {}
    for item in items or ():
        key, value = item.split("=", 1)
        out[key.strip()] = float(value)
    return out


def main() -> None:
    from warpdem.bench.blade_ci import DESIGN, blade_scene
    from warpdem.calibration import calibrate
    from warpdem.calibration.synthetic import engine_made_data, full_design
    from warpdem.scene.usd_read import load_scene

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--effect", action="append", help="NAME=VALUE of an effect of the library in the data")
    p.add_argument("--settings", action="append", help="PATH=VALUE of other scene settings in the data")
    p.add_argument("--scene", help="scene file (default: warpdem.bench.blade_ci)")
    p.add_argument("--depths", help="comma-separated depths [m] (default the CI design's)")
    p.add_argument("--rakes", help="comma-separated rakes [deg]")
    p.add_argument("--speeds", help="comma-separated speeds [m/s]")
    p.add_argument("--replicates", type=int, default=2)
    p.add_argument("--device", default="cpu")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", required=True)
    p.add_argument("--cache", help="run cache (default OUT/cache)")
    p.add_argument("--fit-top", type=int, default=3, help="candidates fitted with real runs (tests: 1)")
    args = p.parse_args()
    scene = load_scene(args.scene) if args.scene else blade_scene()
    design = dict(DESIGN)
    for key, text in (("tool.depth", args.depths), ("tool.geometry.rake_deg", args.rakes), ("tool.speed", args.speeds)):
        if text:
            design[key] = [float(v) for v in text.split(",")]
    cache = args.cache or f"{args.out}/cache"
    start = time.perf_counter()
    data = engine_made_data(scene, full_design(design), cache, effects=_pairs(args.effect),
                            settings=_pairs(args.settings), device=args.device, workers=args.workers, progress=print)
    made = time.perf_counter() - start
    result = calibrate(data, scene, f"{args.out}/report", replicates=args.replicates, device=args.device,
                       workers=args.workers, cache=cache, overwrite=True, progress=print, fit_top=args.fit_top)
    print(json.dumps({"data": data.source, "verdict": result.verdict, "effects_added": result.effects_added,
                      "parameters": {k: v["value"] for k, v in result.parameters.items()},
                      "indistinguishable": [i["effects"] for i in result.indistinguishable],
                      "chi2_before": result.design["chi2_before"], "chi2_final": result.design["chi2_final"],
                      "runs": result.runs, "runs_made": result.runs_made, "loop_wall_s": round(result.wall_s, 1),
                      "data_wall_s": round(made, 1), "device": args.device, "conditions": len(data)}))


if __name__ == "__main__":
    main()
