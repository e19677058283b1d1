"""The CI blade in cohesive soil against LIGGGHTS' recorded forces on the very same start states.

tests/data/liggghts_blade_ci_cohesion.csv holds LIGGGHTS 3.8.0's draught and vertical force on the blade
(tools/peers/blade_ci/in.blade: Hertz-Mindlin, ``tangential history``, ``cohesion sjkr`` 1.2e6 J/m^3 between soil
particles with its default ``tangential_reduce off``, none against steel) for the beds of seeds 14-19 and the
30-degree blade at 20 and 30 mm and 1 m/s, each bed settled by warpdem with LIGGGHTS' tangential rule
(warpdem.bench.blade_ci.liggghts_law_scene) and written to LIGGGHTS as it stood (tools/liggghts_blade_data.py).
warpdem runs the same start states with LIGGGHTS' law, ``history_stick`` + ``sjkr_reduce_off``, and with its own
default tangential rule, ``history`` (the dashpot always, the cap on the sum).

tests/data/liggghts_blade_ci_gradient.csv: the same runs with the cohesion rising 3e7 J/m^3 per m with depth (a soil
profile, warpdem.scene.profile), LIGGGHTS given each 10 mm layer as an atom type of its own (k at its mid-depth, a
contact of two layers their mean); warpdem runs them with the scene's ``Profile``.
"""

import csv
import dataclasses
from pathlib import Path

import pytest
import warp as wp

DATA = Path(__file__).parent / "data" / "liggghts_blade_ci_cohesion.csv"
GRADIENT_DATA = Path(__file__).parent / "data" / "liggghts_blade_ci_gradient.csv"
COHESION = 1.2e6  # [J/m^3], soil-soil, as LIGGGHTS was given
GRADIENT = 3.0e7  # [J/m^3 per m], soil-soil, as LIGGGHTS was given


def _recorded(path=DATA):
    with open(path) as fh:
        return list(csv.DictReader(line for line in fh if not line.startswith("#")))


@pytest.fixture(scope="module")
def beds():
    """The beds of seeds 14-19, settled by warpdem with LIGGGHTS' tangential rule: seed -> (scene, bed)."""
    wp.config.quiet = True
    from warpdem.bench.blade_ci import liggghts_law_scene
    from warpdem.scene.build import make_bed

    base = liggghts_law_scene()
    out = {}
    for seed in sorted({int(r["seed"]) for r in _recorded()}):
        seeded = dataclasses.replace(base, bed=dataclasses.replace(base.bed, seed=seed))
        out[seed] = (seeded, make_bed(seeded, device="cpu"))
    return out


def _sums(rows, beds, settings_of_rule: dict) -> dict:
    """Summed LIGGGHTS forces of ``rows`` and warpdem's on the same start states, one sum per named settings."""
    from warpdem.bench.blade_ci import condition_scene, run_second_half_means
    from warpdem.scene.build import build_simulation

    sums = {name: {"draught": 0.0, "vertical": 0.0} for name in [*settings_of_rule, "liggghts"]}
    for row in rows:
        seeded, bed = beds[int(row["seed"])]
        condition = {k: float(row[k]) for k in ("tool.depth", "tool.geometry.rake_deg", "tool.speed")}
        for q in ("draught", "vertical"):
            sums["liggghts"][q] += float(row[q])
        for name, settings in settings_of_rule.items():
            scene = condition_scene(seeded, condition, settings)
            sim, tools, _ = build_simulation(scene, bed, device="cpu")
            means = run_second_half_means(sim, tools[0], scene)
            for q in ("draught", "vertical"):
                sums[name][q] += means[q]
    return {name: {q: sums[name][q] / sums["liggghts"][q] for q in ("draught", "vertical")}
            for name in settings_of_rule}


def test_cohesive_blade_forces_meet_liggghts_with_its_tangential_rule(beds):
    """Summed over the 12 runs, warpdem's vertical force with LIGGGHTS' law is within 20 % of LIGGGHTS' and its
    draught within 10 %; with ``history`` the vertical force lies at least 0.2 of LIGGGHTS' above that. The
    tolerances are the chaos of a 12-run sum: on these conditions the ratio was 1.04 on beds 14-19 and 0.88 on
    beds 20-25 with ``history_stick``; over all 96 runs of the design on beds 14-25 0.976 (bed bootstrap
    0.887-1.087) with ``history_stick`` and 1.243 (1.127-1.379) with ``history``, the draught 1.007 and 1.015
    (tools/BENCHMARKS.md, 2026-12-24). Without cohesion the two rules do not differ (0.992 and 1.005): the
    vertical force of cohesive contacts under LIGGGHTS' friction cap is where the dashpot rule shows."""
    from warpdem.bench.blade_ci import liggghts_law_scene

    base = liggghts_law_scene()
    cohesion = {"contact.cohesion": "sjkr_reduce_off", "soil.cohesion_energy_density": COHESION,
                f"pairs.{base.soil.name}_{base.tools[0].material.name}.cohesion_energy_density": 0.0}
    ratio = _sums(_recorded(), beds, {rule: {**cohesion, "contact.tangential": rule}
                                      for rule in ("history_stick", "history")})
    assert abs(ratio["history_stick"]["vertical"] - 1.0) <= 0.2, ratio
    assert abs(ratio["history_stick"]["draught"] - 1.0) <= 0.1, ratio
    assert ratio["history"]["vertical"] >= ratio["history_stick"]["vertical"] + 0.2, ratio


def test_cohesion_rising_with_depth_meets_liggghts_in_layers_of_atom_types(beds):
    """The soil profile against LIGGGHTS' layered atom types, summed over the 12 runs: the draught within 10 % and the
    vertical force within 20 % of LIGGGHTS', the tolerances of the uniform cohesion's test above (the chaos of a
    12-run sum). Measured (tools/BENCHMARKS.md, 2026-12-24): on these 12 runs 0.935 and 0.843; over all 72 runs of
    the design on beds 11-19 0.988 (bed bootstrap 0.957-1.019) and 0.937 (0.876-0.990). The profile is what
    LIGGGHTS' data need: its draught there is 1.25 of its plain soil's on beds 11-13, so the uniform soil
    would miss it by far more than 10 %."""
    from warpdem.bench.blade_ci import liggghts_law_scene

    base = liggghts_law_scene()
    profile = {"contact.cohesion": "sjkr_reduce_off", "profile.cohesion_gradient": GRADIENT,
               f"pairs.{base.soil.name}_{base.tools[0].material.name}.cohesion_energy_density": 0.0,
               "contact.tangential": "history_stick"}
    ratio = _sums(_recorded(GRADIENT_DATA), beds, {"profile": profile})["profile"]
    assert abs(ratio["draught"] - 1.0) <= 0.1, ratio
    assert abs(ratio["vertical"] - 1.0) <= 0.2, ratio
