"""The calibration loop of issue 15 (acceptance 1's loop) on the paper-sized blade case, on one GPU (acceptance 4).

    python tools/calibration_paper_gpu.py --cache /tmp/paper_cache -o /tmp/paper_out \\
        --effect rolling_resistance=0.18 [--effect tool_friction=0.75 ...] [--device cuda:0]
        --effect rolling_resistance=0.15+cohesion=8e5      (two effects in one data set)

The scene and design are :mod:`warpdem.bench.blade_paper` (about 30,000 spheres, 2 depths x 2 rakes x 2 speeds,
draught and vertical force). Each ``--effect NAME=VALUE`` is one engine-made data set (that effect switched on,
two realisations on beds the loop never uses, 3 % Gaussian noise, as tests/test_calibration.py does at the CI
scale), calibrated by the loop told nothing about the effect (every candidate of the library competes; 3
replicates; the two leading candidates fitted with real runs). ``--effect none`` is the same model plus noise.
Data sets share one run cache, so the first pays for the baseline and the library and the others for their own
realisations and fits. On a GPU the runs of a stage go out as batched worlds (warpdem.sweep.run_sweep's ``batch``:
runs that differ in their tools and beds share one simulation).

Writes ``summary.json`` into the output folder (per data set: verdict, chosen effect, fitted values against the
generating value, chi2 before and after, DEM runs made and used, wall time) and prints one line a data set.
Data sets already in that summary are skipped, so the same command can be given again after a device call's time
limit cut it (with the run cache kept: on a warm device machine an ignored folder such as ``out/`` stays between
calls), and goes on with the data sets it had not finished.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--effect", action="append", default=[], help="NAME=VALUE of the data's effect, or none")
    parser.add_argument("--cache", required=True, help="run cache folder (shared by the data sets)")
    parser.add_argument("-o", "--out", required=True, help="report folders and summary.json go here")
    parser.add_argument("--device", default="cuda:0")
    parser.add_argument("--replicates", type=int, default=3)
    parser.add_argument("--noise", type=float, default=0.03, help="relative sd of the noise added to the data")
    args = parser.parse_args(argv)

    import warp as wp

    wp.config.quiet = True
    from warpdem.bench.blade_paper import PAPER_DESIGN, paper_blade_scene
    from warpdem.calibration import calibrate
    from warpdem.calibration.effects import library
    from warpdem.calibration.synthetic import engine_made_data, full_design

    scene = paper_blade_scene()
    paths = {e.name: e.parameter for e in library(scene)}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary_path = out / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else []
    done = {row["data"] for row in summary}
    for text in args.effect or ["rolling_resistance=0.18"]:
        if text in done:  # made by an earlier call with this output folder (a device call's limit cut the list)
            print(f"== {text}: in {summary_path} already (a fresh -o makes it again)", flush=True)
            continue
        effects = {}
        for part in text.split("+"):  # several effects at once: NAME=VALUE+NAME=VALUE
            name, _, value = part.partition("=")
            if name == "none":
                continue
            if name not in paths:
                parser.error(f"--effect {text}: the library of this scene has {', '.join(paths)}")
            try:
                effects[name] = float(value)
            except ValueError:
                parser.error(f"--effect {text}: '{value}' is not a number (NAME=VALUE)")
        name = "+".join(effects) or "none"
        start = time.perf_counter()
        data = engine_made_data(scene, full_design(PAPER_DESIGN), args.cache, effects=effects,
                                relative_noise=args.noise, realisations=2, seed=0, device=args.device,
                                progress=lambda t: print("  data:", t, flush=True))
        data_s = time.perf_counter() - start
        result = calibrate(data, scene, out / name, replicates=args.replicates, device=args.device,
                           cache=args.cache, fit_top=2, overwrite=True, plots=False,
                           progress=lambda t: print("  ", t, flush=True))
        report = json.loads((out / name / "report.json").read_text())
        row = {"data": text, "verdict": result.verdict, "chosen_effect": result.chosen_effect,
               "parameters": {p: v["value"] for p, v in result.parameters.items()},
               "generated": {paths[n]: v for n, v in effects.items()},
               "chi2_null": result.design.get("chi2_null"), "dof_null": result.design.get("dof_null"),
               "chi2_final": result.design.get("chi2_final"), "dof_final": result.design.get("dof_final"),
               "indistinguishable": [i["effects"] for i in result.indistinguishable],
               "ranking": [{k: r.get(k) for k in ("effect", "value", "delta_bic", "stage", "pinned")}
                           for r in result.ranking[:5]],
               "effects_added": result.effects_added,
               "combinations": [{k: c.get(k) for k in ("effects", "values", "chi2", "single_chi2", "delta_bic_real",
                                                       "tried")} for c in result.combinations],
               "runs": report["runs"], "loop_wall_s": report["wall_s"], "data_wall_s": round(data_s, 1),
               "device": args.device, "card": wp.get_device(args.device).name}
        summary.append(row)
        summary_path.write_text(json.dumps(summary, indent=2, default=str))
        print(f"== {text}: {row['verdict']}, chosen {row['chosen_effect']}, {row['parameters']} "
              f"(generated {row['generated']}), chi2 {row['chi2_null']:.1f}/{row['dof_null']} -> "
              f"{row['chi2_final']:.1f}/{row['dof_final']}, runs {row['runs']}, loop {row['loop_wall_s']:.0f} s, "
              f"data {data_s:.0f} s, indistinguishable {row['indistinguishable']}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
