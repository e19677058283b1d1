"""The CI blade in cohesive soil against LIGGGHTS' recorded forces on the very same start states.

tests/data/liggghts_blade_ci_cohesion.csv holds LIGGGHTS 3.8.0's draught and vertical force on the blade
(tools/peers/blade_ci/in.blade: Hertz-Mindlin, ``tangential history``, ``cohesion sjkr`` 1.2e6 J/m^3 between soil
particles with its default ``tangential_reduce off``, none against steel) for the beds of seeds 14-19 and the
30-degree blade at 20 and 30 mm and 1 m/s, each bed settled by warpdem with LIGGGHTS' tangential rule
(warpdem.bench.blade_ci.liggghts_law_scene) and written to LIGGGHTS as it stood (tools/liggghts_blade_data.py).
warpdem runs the same start states with LIGGGHTS' law, ``history_stick`` + ``sjkr_reduce_off``, and with its own
default tangential rule, ``history`` (the dashpot always, the cap on the sum).
"""

import csv
import dataclasses
from pathlib import Path

import warp as wp

DATA = Path(__file__).parent / "data" / "liggghts_blade_ci_cohesion.csv"
COHESION = 1.2e6  # [J/m^3], soil-soil, as LIGGGHTS was given


def _recorded():
    with open(DATA) as fh:
        return list(csv.DictReader(line for line in fh if not line.startswith("#")))


def test_cohesive_blade_forces_meet_liggghts_with_its_tangential_rule():
    """Summed over the 12 runs, warpdem's vertical force with LIGGGHTS' law is within 20 % of LIGGGHTS' and its
    draught within 10 %; with ``history`` the vertical force lies at least 0.2 of LIGGGHTS' above that. The
    tolerances are the chaos of a 12-run sum: on these conditions the ratio was 1.04 on beds 14-19 and 0.88 on
    beds 20-25 with ``history_stick``; over all 96 runs of the design on beds 14-25 0.976 (bed bootstrap
    0.887-1.087) with ``history_stick`` and 1.243 (1.127-1.379) with ``history``, the draught 1.007 and 1.015
    (tools/BENCHMARKS.md, 2026-12-24). Without cohesion the two rules do not differ (0.992 and 1.005): the
    vertical force of cohesive contacts under LIGGGHTS' friction cap is where the dashpot rule shows."""
    wp.config.quiet = True
    from warpdem.bench.blade_ci import condition_scene, liggghts_law_scene, run_second_half_means
    from warpdem.scene.build import build_simulation, make_bed

    rows = _recorded()
    base = liggghts_law_scene()
    cohesion = {"contact.cohesion": "sjkr_reduce_off", "soil.cohesion_energy_density": COHESION,
                f"pairs.{base.soil.name}_{base.tools[0].material.name}.cohesion_energy_density": 0.0}
    sums = {rule: {"draught": 0.0, "vertical": 0.0} for rule in ("history_stick", "history", "liggghts")}
    for seed in sorted({int(r["seed"]) for r in rows}):
        seeded = dataclasses.replace(base, bed=dataclasses.replace(base.bed, seed=seed))
        bed = make_bed(seeded, device="cpu")
        for row in (r for r in rows if int(r["seed"]) == seed):
            condition = {k: float(row[k]) for k in ("tool.depth", "tool.geometry.rake_deg", "tool.speed")}
            for q in ("draught", "vertical"):
                sums["liggghts"][q] += float(row[q])
            for rule in ("history_stick", "history"):
                scene = condition_scene(seeded, condition, {**cohesion, "contact.tangential": rule})
                sim, tools, _ = build_simulation(scene, bed, device="cpu")
                means = run_second_half_means(sim, tools[0], scene)
                for q in ("draught", "vertical"):
                    sums[rule][q] += means[q]
    ratio = {rule: {q: sums[rule][q] / sums["liggghts"][q] for q in ("draught", "vertical")}
             for rule in ("history_stick", "history")}
    assert abs(ratio["history_stick"]["vertical"] - 1.0) <= 0.2, ratio
    assert abs(ratio["history_stick"]["draught"] - 1.0) <= 0.1, ratio
    assert ratio["history"]["vertical"] >= ratio["history_stick"]["vertical"] + 0.2, ratio
