"""How much the replicate beds of a blade design run above or below one another, with each depth rule.

    python tools/bed_offsets.py --scene ci --beds 12 [--workers 2] [--rules bed_top,bed,path] [-o offsets.json]
    python tools/bed_offsets.py --scene paper --beds 8 --device cuda:0

Runs the calibration design (warpdem.bench.blade_ci's or blade_paper's 2 depths x 2 rakes x 2 speeds, no effect)
on ``--beds`` beds (seeds 1..N) once for each depth rule of ``--rules`` (the tool's ``depth_from``: ``bed_top``, the
bed's 99th percentile of particle tops; ``bed``, the mean of the column tops over the bed; ``path``, the same over
the tool's strip; warpdem.scene.placement.tool_surfaces), and prints per rule and quantity:

- each bed's offset: the mean over the conditions of its run's value relative to the condition's mean over the
  beds (a bed that runs 5 % high at every condition has offset +5 %);
- their sd over the beds (the common offsets of tools/BENCHMARKS.md, 2026-12-24);
- the sd an offset would have if the runs' errors were independent from condition to condition (what is left
  after each bed's offset is taken out, over the square root of the conditions): where the offsets' sd is no
  larger, the beds have no common offset beyond the runs' own noise.

The runs go through the calibration's run cache (warpdem.calibration.runs.RunCache), so a second call with the same
``--cache`` reads them back. Writes the figures as JSON with ``-o``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

QUANTITIES = ("draught", "vertical")


def offsets(values: np.ndarray) -> dict:
    """Bed offsets of replicate values (conditions, beds, quantities) [N]: per quantity the beds' relative offsets,
    their sd and the sd an offset would have from independent errors alone [-]."""
    rel = values / values.mean(axis=1, keepdims=True) - 1.0
    off = rel.mean(axis=0)  # (beds, quantities)
    left = rel - off[None]
    c, r = rel.shape[:2]
    independent = np.sqrt((left**2).sum(axis=(0, 1)) / ((c - 1) * (r - 1))) / np.sqrt(c)
    return {q: {"offsets": off[:, k].tolist(), "sd": float(off[:, k].std(ddof=1)),
                "independent_sd": float(independent[k]), "condition_means_N": values[:, :, k].mean(axis=1).tolist()}
            for k, q in enumerate(QUANTITIES)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scene", choices=("ci", "paper"), default="ci")
    parser.add_argument("--beds", type=int, default=12)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--workers", type=int, default=0)
    parser.add_argument("--cache", default="out/bed_offsets")
    parser.add_argument("--rules", default="bed_top,bed,path", help="depth rules (warpdem.scene.tree.DEPTH_REFERENCES)")
    parser.add_argument("-o", "--out", default=None, help="write the figures here (JSON)")
    args = parser.parse_args(argv)
    if args.beds < 3:
        parser.error("--beds: at least 3 (an sd over the beds)")
    from warpdem.scene.tree import DEPTH_REFERENCES

    unknown = [r for r in args.rules.split(",") if r not in DEPTH_REFERENCES]
    if unknown:
        parser.error(f"--rules: unknown {', '.join(unknown)} (choose from {', '.join(DEPTH_REFERENCES)})")

    import warp as wp

    wp.config.quiet = True
    from warpdem.calibration.runs import RunCache, replicate_settings
    from warpdem.calibration.synthetic import full_design

    if args.scene == "ci":
        from warpdem.bench.blade_ci import DESIGN, blade_scene

        base, design = blade_scene(), DESIGN
    else:
        from warpdem.bench.blade_paper import PAPER_DESIGN, paper_blade_scene

        base, design = paper_blade_scene(), PAPER_DESIGN
    conditions = full_design(design)
    result = {"scene": base.name, "beds": args.beds, "conditions": conditions, "device": args.device,
              "card": wp.get_device(args.device).name, "rules": {}}
    for rule in args.rules.split(","):
        scene = dataclasses.replace(base, tools=[dataclasses.replace(t, depth_from=rule) for t in base.tools])
        runs = RunCache(scene, Path(args.cache) / rule, device=args.device, workers=args.workers)
        values = runs.means(conditions, replicate_settings(scene, args.beds), list(QUANTITIES), {}, "baseline")
        result["rules"][rule] = figures = offsets(values)
        result["rules"][rule]["wall_s"] = runs.wall_time()
        for q in QUANTITIES:
            f = figures[q]
            print(f"{base.name} {rule:8s} {q:9s} offsets % {np.round(100 * np.array(f['offsets']), 1).tolist()} "
                  f"sd {100 * f['sd']:.2f} % (independent errors alone {100 * f['independent_sd']:.2f} %)", flush=True)
        print(f"{base.name} {rule:8s} mean draught a condition [N] "
              f"{np.round(figures['draught']['condition_means_N'], 2).tolist()}", flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
