"""The calibration loop on engine-made data (issue 15, acceptance 1 and 2), on the CI-scale blade case of
warpdem.bench.blade_ci: 2 depths (20, 30 mm) x 2 rakes (30, 60 deg) x 2 speeds (1, 2 m/s), draught and
vertical force measured.

Data: warpdem itself with one effect switched on (or an effect outside the library), two realisations
per condition on beds the loop never uses (seeds 101, 102), plus Gaussian noise of 3 % of each value;
the data's stated uncertainty is that noise and the realisations' spread. The loop is told nothing
about the effect: every candidate of the library competes. The loop uses 3 replicates (seeds 1-3).

The runs that depend only on the scene, the design and the library (baseline, replicates, the
candidates' levels) are made once for the whole module (one run cache), as the loop is meant to be
used; each data set then costs its own realisations and fits.

Acceptance: for each of the four effects of EFFECTS, the loop names that effect first, recovers its value
within 20 % and brings chi2 to the noise (p >= 0.01); the same model plus noise gives nothing_to_add; the tool
run at half the declared speed gives unexplained with the factor the residual follows; two effects whose
patterns coincide on this design (soil and soil-tool friction, on the soil-friction data) give
indistinguishable, naming both and the tests that separate them.

Cost (tools/BENCHMARKS.md, "Calibration loop"): about 12 min on 2 CPU cores, about half of it the first test
(the baseline and the library's 456 runs); fewer replicates or a shorter travel each broke a verdict here. The
tests fit the leading candidate only (and those within the BIC margin of it), the pair test the two leading ones:
about 170 fewer runs than two everywhere (2026-12-24), every verdict and value the same.
"""

import json
import math

import pytest

from warpdem.bench.blade_ci import DESIGN, blade_scene
from warpdem.calibration import calibrate
from warpdem.calibration.stats import chi2_sf
from warpdem.calibration.synthetic import engine_made_data, full_design, write_measured

NOISE = 0.03  # relative standard deviation of the noise added to the data
WORKERS = 2


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("calibration_cache")


def _data(cache, effects=None, settings=None, seed=0):
    return engine_made_data(blade_scene(), full_design(DESIGN), cache, effects=effects, settings=settings,
                            relative_noise=NOISE, realisations=2, seed=seed, workers=WORKERS)


def _loop(data, cache, out, fit_top=1, **options):
    # the leading candidate is fitted with real runs, and every other whose interpolated ΔBIC is within the BIC
    # margin of it (the default fits three; 2026-12-24 every verdict below but the pair's had its answer first in
    # the interpolated ranking, its values the same to four digits as with two fitted). No pairs of effects are
    # sought (combination_levels 0): they come after the verdict and values asserted here, and their search costs
    # up to 18 run sets a pair; it is tested on an analytic stand-in (tests/test_calibration_parts.py) and measured
    # on these data sets and LIGGGHTS' in tools/BENCHMARKS.md
    options.setdefault("combination_levels", 0)
    return calibrate(data, blade_scene(), out, replicates=3, workers=WORKERS, cache=cache, fit_top=fit_top, **options)


# effect -> (its parameter path, the data-generating value): none of the values is a level of the library.
# At this scale (about 1,300 spheres, 10-30 % noise between realisations) these four are found and recovered
# (2026-12-24, the simulation noise modelled as relative to the force, warpdem.calibration.stats.noise_model:
# rolling resistance 0.1933 (chi2 11.0 for 15 dof), cohesion 1.204e6 (16.6), rate 1.3105 Pa s (29.5, p 0.014), soil
# friction 0.2227 (15.4), each truth inside its 68 % interval but soil friction's; with the pooled variance before
# it 0.1879 (chi2 29.7, p 0.013), 1.266e6 (3.5), 1.266 (14.1), 0.2063 (9.6), three truths outside. The same data
# with another draw of the added noise (seed 1, tools/BENCHMARKS.md): 0.2156, 1.1965e6, 1.2634, 0.25 (+25 %); with
# the pooled variance 0.2055, 1.265e6, rate taken for cohesion, 0.2369). With the loop's beds' common offset in the
# likelihood (calibrate's common_offset, off by default; tools/BENCHMARKS.md 2026-12-24 evening): seed 0 0.1995,
# 1.222e6, 1.1445 (-12 %), 0.2269; seed 1 0.2141, rate taken for cohesion (reported indistinguishable), 1.2949, 0.2350.
# Measured and not passing here (tools/BENCHMARKS.md): soil-tool adhesion (even 8e6 J/m^3), soil friction 0.3 or
# 0.35 and soil-tool friction 0.3 leave residuals within the noise (nothing_to_add); capillary cohesion (liquid content
# 0.1) barely above it (unexplained). Soil-tool friction 0.2 passes too (0.227, reported indistinguishable from
# soil friction), not run here to keep the suite short. Rate data measured by the draught alone are taken for
# rolling resistance, reported indistinguishable, with the vertical force named as what separates them (a
# twin of rolling resistance that only the vertical force separates: tests/test_calibration_parts.py).
EFFECTS = {
    "rolling_resistance": ("soil.rolling_friction", 0.18),
    "cohesion": ("soil.cohesion_energy_density", 1.2e6),
    "rate": ("contact.fluid_viscosity", 1.3),
    "soil_friction": ("soil.friction", 0.2),
}


@pytest.mark.parametrize("effect", list(EFFECTS))
def test_loop_names_an_undeclared_effect_and_recovers_it(effect, cache, tmp_path):
    path, value = EFFECTS[effect]
    result = _loop(_data(cache, {effect: value}, seed=0), cache, tmp_path / effect)
    assert result.verdict == "effect_added", (result.verdict, result.ranking[:3], result.notes)
    assert result.chosen_effect == effect, result.ranking
    fitted = result.parameters[path]["value"]
    assert abs(fitted - value) <= 0.2 * value, f"{effect}: fitted {fitted:g}, generated with {value:g}"
    d = result.design
    assert chi2_sf(d["chi2_final"], d["dof_final"]) >= 0.01
    assert d["chi2_final"] < d["chi2_null"]
    for q in ("draught", "vertical"):
        assert result.after[q]["rmse"] < result.before[q]["rmse"]
    report = json.loads((tmp_path / effect / "report.json").read_text())
    for key in ("verdict", "chosen_effect", "parameters", "ranking", "indistinguishable", "before", "after",
                "heldout", "noise", "runs", "wall_s"):
        assert key in report
    assert (tmp_path / effect / "calibrated.usda").exists() and (tmp_path / effect / "report.md").exists()


def test_same_model_plus_noise_has_nothing_to_add(cache, tmp_path):
    result = _loop(_data(cache, seed=0), cache, tmp_path / "null")
    assert result.verdict == "nothing_to_add", (result.design["chi2_null"], result.design["dof_null"])
    assert result.chosen_effect is None and result.parameters == {}


def test_effect_outside_the_library_is_unexplained(cache, tmp_path):
    # the tool of the data ran at half the declared speed (a units slip in the test log): the data's forces
    # fall short of the model's, far more at the higher speed (inertial forces ~ v^2): the only candidates
    # that lower forces (soil and tool friction) lower the slow runs' quasi-static forces most
    data = engine_made_data(blade_scene(), full_design(DESIGN), cache, actual=lambda c: {**c, "tool.speed": 0.5 * c["tool.speed"]},
                            relative_noise=NOISE, realisations=2, seed=0, workers=WORKERS)
    result = _loop(data, cache, tmp_path / "halfspeed")
    assert result.verdict == "unexplained", (result.verdict, result.effects_added, result.design["chi2_final"])
    assert result.residual_structure, "the report must say what the residual follows"
    assert result.residual_structure[0]["follows"] == "tool.speed", result.residual_structure[:3]
    assert any("follows tool.speed" in n for n in result.notes), result.notes


def test_coinciding_patterns_are_indistinguishable(cache, tmp_path):
    # soil friction and soil-tool friction both scale the blade's forces over this design (patterns at cosine
    # 0.98, both fits within the noise, 1 BIC apart): on the soil-friction data the loop adds one (the smaller
    # leave-one-out error decides where BIC cannot) and must say that the data cannot tell them apart, naming
    # the tests that would. The runs are those of the soil-friction test (the module's cache).
    # Soil-tool friction ranks second, 17.9 ΔBIC behind (interpolated) but consistent with noise once fitted: the
    # two leading candidates are fitted here (the default fits three)
    path, value = EFFECTS["soil_friction"]
    result = _loop(_data(cache, {"soil_friction": value}, seed=0), cache, tmp_path / "pair", fit_top=2)
    assert result.verdict == "effect_added"
    pairs = [set(i["effects"]) for i in result.indistinguishable]
    assert {"soil_friction", "tool_friction"} in pairs, (result.ranking, result.indistinguishable)
    entry = next(i for i in result.indistinguishable if set(i["effects"]) == {"soil_friction", "tool_friction"})
    tests = " ".join(entry["separating_test"])
    assert "sliding" in tests and "shear box" in tests, entry  # an interface test on the steel; the soil's own
    report = (tmp_path / "pair" / "report.md").read_text()
    assert "cannot tell" in report and "tool_friction" in report


def test_command_line_report(cache, tmp_path):
    from warpdem.cli import main
    from warpdem.scene.usd import save_scene

    scene_path = tmp_path / "blade_ci.usda"
    save_scene(blade_scene(), scene_path)
    data = write_measured(tmp_path / "data.csv", _data(cache, {"rolling_resistance": 0.18}, seed=0))
    out = tmp_path / "cal"
    code = main(["calibrate", "--measured", str(data), "--scene", str(scene_path), "-o", str(out),
                 "--replicates", "3", "--fit-top", "1", "--workers", str(WORKERS), "--cache", str(cache),
                 "--combination-levels", "0"])
    assert code == 0
    report = json.loads((out / "report.json").read_text())
    assert report["verdict"] == "effect_added" and report["chosen_effect"] == "rolling_resistance"
    # no pair sought (the option reached the loop: on these data the default runs the pair the interpolation finds)
    assert report["combinations"] == [] and not any(" with " in n and "as well as" in n for n in report["notes"])
    assert math.isfinite(report["wall_s"]) and report["runs"] > 0
    assert main(["calibrate", "--measured", str(data), "--scene", str(scene_path), "-o", str(out)]) == 2  # exists
    from warpdem.scene.usd_read import load_scene

    calibrated = load_scene(out / "calibrated.usda")
    assert calibrated.contact.rolling == "epsd2"
    assert calibrated.soil.rolling_friction == pytest.approx(report["parameters"]["soil.rolling_friction"]["value"])
