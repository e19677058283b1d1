"""Triaxial tests as measured data through the calibration loop (issue 15 with issue 14's triaxial test), at the
CI scale: the CI soil (scenes/lab_shear_ci.usda, 400 spheres a prism of 31.7 x 31.7 x 63.4 mm) at seed 000's
confining pressures 18, 54 and 91 kPa, each test to 1.5 % of axial strain at 0.02 m/s (the prism's quasi-static
default; at seed 000's 0.05 m/s one of the data's tests at 18 kPa lost its confining pressure by 6 %, beyond the
5 % a test may; to 2 % the same verdicts and values within 0.04 at 10 % more time, 2026-12-25).

Data: warpdem itself at inter-particle friction 0.8 (the scene's is 0.5), the mean of four samples the loop never
uses (lattice seeds 101-104) at each confining pressure, no noise added: the samples' own spread is the noise, and
the data's stated uncertainty is its standard error, sd / sqrt(4) (without it the loop counts its own noise only:
with 400 spheres a sample, two samples a mean ran 3-18 % below the loop's two at the same friction). The loop's
candidates are the lab's soil effects that need no other contact part (soil friction and rolling resistance); it
uses 2 replicates (seeds 1, 2). Every test after the first of a seed and confining pressure starts from the
prepared sample it keeps (the preparation's friction is 0 whatever the tested one), and the second data set's
runs are the first's (one cache).

1. The peak deviator stress alone: over sigma_3 the two candidates raise it alike, so one is added with the error
   brought to the noise, and the two are reported indistinguishable, with a triaxial measure that separates them.
2. The same tests with the Young's modulus measured too (what the first report asks for): soil friction is named,
   its value within 20 % of 0.8.
"""

import json

import numpy as np
import pytest

from warpdem.calibration import calibrate
from warpdem.calibration.measured import measured_from_rows
from warpdem.calibration.stats import chi2_sf
from warpdem.lab.conditions import run_lab_many
from warpdem.scene.usd import load_scene

SCENE = "scenes/lab_shear_ci.usda"
CONFINING = (18e3, 54e3, 91e3)  # [Pa], seed 000's
PRISM = {"lab.axial_strain": 0.015}
TRUE_FRICTION = 0.8
DATA_SEEDS = (101, 102, 103, 104)
EFFECTS = "soil_friction,rolling_resistance"


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """(scene, folder, the data's mean peak deviator and secant E at each confining pressure and their standard
    errors [Pa])."""
    scene = load_scene(SCENE)
    out = tmp_path_factory.mktemp("triaxial_loop")
    tests = [{**PRISM, "soil.friction": TRUE_FRICTION, "lab.confining_pressure": s, "lab.seed": seed}
             for s in CONFINING for seed in DATA_SEEDS]
    rows = run_lab_many(scene, tests, workers=2, samples=out / "data_samples")
    assert all(r["status"] == "done" for r in rows), rows
    mean = {}
    for k in ("peak_deviator_stress", "youngs_modulus"):
        values = np.array([r[k] for r in rows]).reshape(len(CONFINING), len(DATA_SEEDS))
        mean[k] = values.mean(axis=1)
        mean[k + "_sd"] = values.std(axis=1, ddof=1) / np.sqrt(len(DATA_SEEDS))
    return scene, out, mean


def _loop(made, quantities, name):
    scene, out, mean = made
    columns = [c for q in quantities for c in (q, q + "_sd")]
    data = measured_from_rows(scene, ["lab.confining_pressure", *columns], ["Pa"] * (1 + len(columns)),
                              [[repr(s), *(repr(float(mean[c][k])) for c in columns)] for k, s in enumerate(CONFINING)])
    calibrate(data, scene, out / name, settings=PRISM, effects=EFFECTS, replicates=2, workers=2, cache=out / "cache")
    return json.loads((out / name / "report.json").read_text())


@pytest.fixture(scope="module")
def deviator_only(made):
    return _loop(made, ["peak_deviator_stress"], "q")


def test_triaxial_peaks_alone_cannot_tell_friction_from_rolling_and_say_what_would(deviator_only):
    report = deviator_only
    assert report["verdict"] == "effect_added" and report["chosen_effect"] in EFFECTS.split(","), report["verdict"]
    after = report["after"]["peak_deviator_stress"]
    dof = len(CONFINING) - 1
    assert chi2_sf(after["chi2_per_dof"] * dof, dof) >= 0.01, after
    pairs = [sorted(p["effects"]) for p in report["indistinguishable"]]
    assert sorted(EFFECTS.split(",")) in pairs, report["indistinguishable"]
    separating = report["indistinguishable"][pairs.index(sorted(EFFECTS.split(",")))]["separating_measurement"]
    assert separating and "triaxial test" in separating, separating
    mc = report["mohr_coulomb"]
    assert mc["test"] == "triaxial" and mc["strength"] == "peak_deviator_stress"
    assert abs(mc["after"]["friction_angle_error [deg]"]) < abs(mc["before"]["friction_angle_error [deg]"]), mc


def test_with_the_modulus_measured_the_loop_names_soil_friction(made):
    report = _loop(made, ["peak_deviator_stress", "youngs_modulus"], "q_and_e")
    assert report["chosen_effect"] == "soil_friction", (report["verdict"], report["ranking"])
    value = report["parameters"]["soil.friction"]["value"]
    assert value == pytest.approx(TRUE_FRICTION, rel=0.20), value
