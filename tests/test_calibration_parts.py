"""The calibration loop's parts that need no DEM run: the measured-data reader (units, errors naming row
and column), the χ² tail against tabulated values, what a residual follows, the effect library and the
pre-flight check of the runs."""

import csv
import dataclasses
import math

import numpy as np
import pytest

from warpdem.bench.blade_ci import blade_scene
from warpdem.calibration import MeasuredDataError, read_measured
from warpdem.calibration.effects import EffectError, library, select, settings_of
from warpdem.calibration.loop import preflight
from warpdem.calibration.runs import RunCache, RunFailed, replicate_settings, with_travel
from warpdem.calibration.stats import (bed_offsets, chi2_sf, common_offset_sd, consistent_with_noise, noise_model,
                                       residual_structure)


def _write(path, rows):
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(rows)
    return path


def test_measured_units_are_converted_to_si(tmp_path):
    path = _write(tmp_path / "d.csv", [
        ["# a comment line"],
        ["tool.depth", "tool.geometry.rake_deg", "tool.speed", "draught", "draught_sd", "vertical", "holdout"],
        ["mm", "rad", "km/h", "kN", "N", "N", "-"],
        ["20", str(math.pi / 6), "3.6", "0.0061", "0.5", "2.5", "0"],
        ["30", str(math.pi / 3), "7.2", "0.012", "0.7", "", "1"],
    ])
    data = read_measured(path, blade_scene())
    assert data.factors == ["tool.depth", "tool.geometry.rake_deg", "tool.speed"]
    assert data.quantities == ["draught", "vertical"]
    c0, c1 = data.conditions
    assert c0["tool.depth"] == pytest.approx(0.02, rel=1e-12) and c1["tool.depth"] == pytest.approx(0.03, rel=1e-12)
    assert c0["tool.geometry.rake_deg"] == pytest.approx(30.0, rel=1e-12)
    assert c1["tool.speed"] == pytest.approx(2.0, rel=1e-12)  # 7.2 km/h
    assert data.values[0, 0] == pytest.approx(6.1, rel=1e-12)  # kN -> N
    assert data.sd[0, 0] == 0.5 and data.sd_given == [True, False]
    assert math.isnan(data.values[1, 1])  # not measured in that row
    assert list(data.holdout) == [False, True] and list(data.fitted) == [0]


def test_measured_errors_name_row_and_column(tmp_path):
    path = _write(tmp_path / "bad.csv", [
        ["tool.depth", "tool.sped", "draught", "vertical"],
        ["m", "m/s", "kg", "N"],
        ["0.02", "1", "5", "x"],
        ["0.03", "1", "5"],
    ])
    with pytest.raises(MeasuredDataError) as err:
        read_measured(path, blade_scene())
    text = str(err.value)
    assert "column 2 'tool.sped'" in text and "neither a measured quantity" in text
    assert "column 3 'draught'" in text and "unit 'kg'" in text
    path = _write(tmp_path / "bad2.csv", [
        ["tool.depth", "draught"], ["mm", "N"], ["20", "5"], ["abc", "6"], ["30"]])
    with pytest.raises(MeasuredDataError) as err:
        read_measured(path, blade_scene())
    text = str(err.value)
    assert "row 4, column 'tool.depth': 'abc' is not a number" in text
    assert "row 5: 1 values for 2 columns" in text


def test_measured_condition_outside_the_bin_is_refused_before_any_run(tmp_path):
    # 0.1 m/s for the scene's 0.17 s keeps the travel, but a depth of 0.2 m is deeper than the 0.05 m bed
    path = _write(tmp_path / "deep.csv", [["tool.depth", "draught"], ["m", "N"], ["0.2", "5"]])
    with pytest.raises(MeasuredDataError) as err:
        read_measured(path, blade_scene())
    assert "data row 0" in str(err.value)


def test_replicates_and_fitted_candidates_below_their_minimum_are_refused_before_any_run(tmp_path):
    from warpdem.calibration import calibrate
    from warpdem.calibration.loop import CalibrationError

    path = _write(tmp_path / "one.csv", [["tool.depth", "draught"], ["m", "N"], ["0.02", "5"]])
    with pytest.raises(CalibrationError, match="replicates must be >= 2"):
        calibrate(path, blade_scene(), tmp_path / "r1", replicates=1)
    with pytest.raises(CalibrationError, match="--fit-top 1 or more"):
        calibrate(path, blade_scene(), tmp_path / "f0", fit_top=0)
    assert not (tmp_path / "r1" / "cache").exists() and not (tmp_path / "f0" / "cache").exists()


def test_chi2_tail_against_tabulated_values():
    # quantiles of the chi-square distribution (NIST/SEMATECH e-Handbook, table 1.3.6.7.4)
    for x, dof, p in [(3.841, 1, 0.05), (6.635, 1, 0.01), (18.307, 10, 0.05), (23.209, 10, 0.01),
                      (31.410, 20, 0.05), (37.566, 20, 0.01), (2.558, 10, 0.99)]:
        assert chi2_sf(x, dof) == pytest.approx(p, rel=2e-3)
    assert consistent_with_noise(10.0, 10) and not consistent_with_noise(40.0, 10)


def test_noise_model_follows_a_noise_that_grows_with_the_force():
    # replicates drawn from a known noise (the reference): 3 replicates of 8 conditions whose means are the CI
    # blade's draughts (6-25 N), 400 data sets each. A relative sd of 11 % (the CI blade's: sd proportional to
    # the force) must be found as relative in 4 data sets of 5 at least (351 of 400 when written), each
    # condition's modelled variance within 0.85-1.4 x the true one on average (0.91-1.35 x when written; the
    # pooled variance is off by 0.36-6.3 x there); an absolute sd of 1 N mostly as the pooled variance (taken
    # for relative in 41 of 400 when written, the modelled variance then 0.93-1.30 x the true one on average);
    # means of both signs (a side force) always the pooled variance.
    rng = np.random.default_rng(5)
    m = np.array([6.5, 15.2, 6.0, 14.4, 10.0, 21.8, 10.7, 25.2])
    for true_sd, relative in ((0.11 * m, True), (np.full(8, 1.0), False), (np.full(8, 1.0), None)):
        means = m if relative is not None else np.array([0.3, -0.5, 0.1, 0.8, -0.2, 0.05, 0.4, -0.6])
        ratio, chose_relative = [], 0
        for _ in range(400):
            x = means[:, None] + rng.normal(size=(8, 3)) * true_sd[:, None]
            var = x.var(axis=1, ddof=1)
            target, a, b = noise_model(x.mean(axis=1)[:, None], var[:, None])
            ratio.append(target[:, 0] / true_sd**2)
            chose_relative += b[0] > 0
            if b[0] == 0:
                assert np.allclose(target[:, 0], var.mean()) and a[0] == pytest.approx(math.sqrt(var.mean()))
        ratio = np.mean(ratio, axis=0)
        if relative:
            assert chose_relative >= 320, chose_relative
            assert np.all((ratio > 0.85) & (ratio < 1.4)), ratio
        elif relative is False:
            assert chose_relative <= 80, chose_relative
            assert np.all((ratio > 0.85) & (ratio < 1.4)), ratio
        else:
            assert chose_relative == 0


def test_bed_offsets_common_to_every_condition_are_found():
    # the reference: 22 run sets of 8 conditions on 3 beds that run -6 %, +3 %, +3 % at every condition (the CI
    # blade's), each value with 10 % independent noise on top: the offsets come back within 1.5 % and their sd over
    # the beds within 1.5 % of the 5.2 % built in; with no common part the sd is what the noise leaves (< 1.5 %)
    rng = np.random.default_rng(2)
    means = rng.uniform(5.0, 25.0, size=(8, 2))
    for factor, expected in (([0.94, 1.03, 1.03], [-0.06, 0.03, 0.03]), ([1.0, 1.0, 1.0], [0.0, 0.0, 0.0])):
        sets = [means[:, None, :] * np.asarray(factor)[None, :, None] * (1 + 0.1 * rng.normal(size=(8, 3, 2)))
                for _ in range(22)]
        offsets, sd = bed_offsets(sets)
        built = np.asarray(expected) - np.mean(expected)
        assert np.all(np.abs(offsets - built[:, None]) < 0.015), offsets
        assert np.all(np.abs(sd - np.std(built, ddof=1)) < 0.015), sd
    assert bed_offsets([np.ones((8, 1, 2))])[0].size == 0  # one bed: nothing to compare
    side = np.stack([means[:, None, 0] * np.ones((8, 3)), rng.normal(size=(8, 3))], axis=2)  # a force about zero
    offsets, sd = bed_offsets([side])
    assert np.isfinite(sd[0]) and np.isnan(sd[1]) and np.all(np.isnan(offsets[:, 1]))


def test_common_offset_sd_takes_the_independent_noise_out():
    # the reference: beds drawn with a known common offset (sd 4 %, the CI blade's) and 10 % independent noise, 3
    # beds, 8 conditions, 2 or 22 run sets, 2,000 draws: the mean of the estimated offset variance within 15 % of
    # 0.04² (an unbiased estimate but for its floor at 0); with no common part, bed_offsets' variance is the noise's
    # (0.1² / 8 S on average), which common_offset_sd takes out but for its floor: s² of 3 beds is σ² X / 2 with
    # X ~ χ²(2), and E[max(s² − σ², 0)] = σ² E[max(X/2 − 1, 0)] = σ² / e (within 15 %; the estimate's division by
    # 1 − 1/(8 S) adds 6 % at S = 2)
    rng = np.random.default_rng(7)
    means = rng.uniform(5.0, 25.0, size=(8, 1))
    for sets_count in (2, 22):
        for true_sd in (0.04, 0.0):
            estimated, raw = [], []
            for _ in range(2000):
                bed = 1.0 + true_sd * rng.normal(size=3)
                sets = [means[:, None, :] * bed[None, :, None] * (1 + 0.1 * rng.normal(size=(8, 3, 1)))
                        for _ in range(sets_count)]
                estimated.append(common_offset_sd(sets)[0] ** 2)
                raw.append(bed_offsets(sets)[1][0] ** 2)
            if true_sd:
                assert np.mean(estimated) == pytest.approx(true_sd**2, rel=0.15), (sets_count, np.mean(estimated))
            else:
                assert np.mean(estimated) == pytest.approx(np.mean(raw) / math.e, rel=0.15), (
                    sets_count, np.mean(estimated), np.mean(raw))
    assert common_offset_sd([np.ones((8, 1, 2))]).size == 0


def test_problem_whitens_with_the_common_offset_as_the_full_covariance_does():
    # the reference: the explicit covariance of a quantity's residuals, diag(u² − c²) + c cᵀ with c = κ p (u² = sd² +
    # var/R, the point's whole uncertainty, of which c² is the part every condition shares), inverted by numpy: χ² =
    # rᵀ Σ⁻¹ r, the deviance χ² + ln det Σ, the free step (Jᵀ Σ⁻¹ J)⁻¹ Jᵀ Σ⁻¹ r, per quantity and summed; one point
    # left out (a mask) is whitened over the rest alone; a single point's error is r / u
    from types import SimpleNamespace

    from warpdem.calibration.loop import _Problem

    rng = np.random.default_rng(3)
    C, Q, P = 8, 2, 1
    pred = rng.uniform(5.0, 25.0, size=(C, Q))
    y = pred * (1.0 + 0.05 + 0.1 * rng.normal(size=(C, Q)))
    sd = 0.05 * np.abs(y)
    var = (0.1 * pred) ** 2
    J = rng.normal(size=(C, Q, P)) * pred[..., None]
    common = np.array([0.03, 0.05])  # below √(0.9 × 0.1² / 3) = 0.055: c is κ p itself
    data = SimpleNamespace(values=y, sd=sd, fitted=np.arange(C))
    problem = _Problem(data, 3, J, common=common)
    mask = np.ones((C, Q), bool)
    mask[2, 1] = False
    u = np.sqrt(sd**2 + var / 3)

    def sigma(q, rows):
        c = common[q] * pred[rows, q]
        return np.diag(u[rows, q] ** 2 - c**2) + np.outer(c, c)

    chi2_ref = dev_ref = 0.0
    a_ref, b_ref = np.zeros((P, P)), np.zeros(P)
    for q in range(Q):
        rows = mask[:, q]
        inv = np.linalg.inv(sigma(q, rows))
        r = (y - pred)[rows, q]
        chi2_ref += r @ inv @ r
        dev_ref += r @ inv @ r + np.linalg.slogdet(sigma(q, rows))[1]
        a_ref += J[rows, q].T @ inv @ J[rows, q]
        b_ref += J[rows, q].T @ inv @ r
    chi2, dev = problem.chi2(pred, var, mask)
    assert chi2 == pytest.approx(chi2_ref, rel=1e-10) and dev == pytest.approx(dev_ref, rel=1e-10)
    delta_ref = np.linalg.solve(a_ref, b_ref)
    chi2_left_ref = 0.0
    for q in range(Q):
        r = (y - pred - J @ delta_ref)[mask[:, q], q]
        chi2_left_ref += r @ np.linalg.solve(sigma(q, mask[:, q]), r)
    delta, chi2_left, _ = problem.fit_free(pred, var, mask)
    assert delta == pytest.approx(delta_ref, rel=1e-9) and chi2_left == pytest.approx(chi2_left_ref, rel=1e-9)
    one = np.zeros((C, Q), bool)
    one[4] = True
    assert np.allclose(np.abs(problem.whitened(pred, var, one)), np.abs((y - pred)[4] / u[4]), rtol=1e-12)
    assert np.allclose(problem.u(var), u, rtol=1e-12)
    # without the common offset: the independent errors' χ² as before
    plain = _Problem(data, 3, J)
    assert plain.chi2(pred, var)[0] == pytest.approx(float(np.sum(((y - pred) / u) ** 2)), rel=1e-12)
    # a common part larger than a point's simulation variance allows is capped at 0.9 of it (the rest independent)
    big = _Problem(data, 3, J, common=np.array([0.5, 0.5]))
    d, c = big._scales(pred, var)
    assert np.allclose(c**2, 0.9 * var / 3) and np.allclose(d**2 + c**2, u**2)


def test_residual_structure_names_the_factor_it_follows():
    conditions = [{"tool.depth": d, "tool.speed": v} for d in (0.02, 0.03) for v in (1.0, 2.0)] * 2
    depth = np.array([c["tool.depth"] for c in conditions])
    rng = np.random.default_rng(0)
    residual = np.column_stack([400.0 * (depth - 0.025) + 0.1 * rng.normal(size=8), rng.normal(size=8)])
    out = residual_structure(residual, conditions, ["tool.depth", "tool.speed"], ["draught", "vertical"])
    assert out[0]["quantity"] == "draught" and out[0]["follows"] == "tool.depth" and out[0]["slope_sign"] == 1
    assert out[0]["r2"] > 0.95


def test_library_of_the_blade_scene_and_merged_settings():
    scene = blade_scene()
    names = [e.name for e in library(scene)]
    assert names[:5] == ["cohesion", "adhesion", "cohesion_gradient", "rolling_resistance", "rate"]
    assert "wall_friction" not in names  # walls and blade are one material (steel): not separable
    by = {e.name: e for e in library(scene)}
    merged = settings_of(scene, [(by["cohesion"], 5e5), (by["rate"], 0.5)])
    # a scene without SJKR takes LIGGGHTS' default friction cap (tangential_reduce off; effects.py)
    assert merged["contact.cohesion"] == "sjkr_reduce_off,liquid_bridge"
    assert merged["soil.cohesion_energy_density"] == 5e5 and merged["contact.fluid_viscosity"] == 0.5
    assert merged["pairs.soil_steel.cohesion_energy_density"] == 0.0  # the soil-tool pair keeps its own
    assert settings_of(scene, [(by["soil_friction"], scene.soil.friction)]) == {}  # off: no change
    assert by["rolling_resistance"].settings(0.2)["contact.rolling"] == "epsd2"
    with pytest.raises(EffectError, match="not in the library"):
        select(scene, "cohesion,plasticity")
    assert "soil_friction" not in [e.name for e in select(scene, "all", free=("soil.friction",))]


def test_preflight_finds_a_run_that_would_fail():
    scene = blade_scene()
    assert preflight(scene, [(e.name, settings_of(scene, [(e, e.bounds[1])])) for e in library(scene)]) == []
    cohesion = next(e for e in library(scene) if e.name == "cohesion")
    broken = dataclasses.replace(cohesion, switch=(("contact.cohesion", "sjkr"),))  # soil-steel pair left unset
    found = preflight(scene, [("broken", settings_of(scene, [(broken, 1e6)]))])
    assert len(found) == 1 and "cohesion_energy_density" in found[0] and "set_pair('soil', 'steel'" in found[0]


def test_replicates_and_travel():
    scene = blade_scene()
    assert replicate_settings(scene, 3) == [{"bed.seed": 1}, {"bed.seed": 2}, {"bed.seed": 3}]
    shifts = replicate_settings(scene, 3, mode="shift")
    assert [r["tools.blade.lateral_offset"] for r in shifts] == pytest.approx([0.0, 0.0045, -0.0045])
    assert with_travel(scene, {"tool.speed": 2.0})["run.duration"] == pytest.approx(0.085)
    assert with_travel(scene, {"tool.speed": 2.0, "run.duration": 0.1})["run.duration"] == 0.1


def test_a_run_the_physics_refused_is_not_made_again(tmp_path, monkeypatch):
    """A run refused by a guard (overlap, time step) is kept as refused: the same settings fail again at once,
    with the error; a run that failed otherwise (here a file error) is made again."""
    from types import SimpleNamespace

    from warpdem.calibration.measured import QUANTITIES, measure_key
    from warpdem.sweep import execute

    made = []
    errors = {9.0: "SimulationError: overlap of 0.6 radii (limit 0.5) at step 8", 8.0: "OSError: no space left"}

    def sweep(scene, plan, folder, **options):
        made.extend(c["soil.friction"] for c in plan.conditions)
        rows = []
        for i, c in enumerate(plan.conditions):
            error = errors.get(c["soil.friction"])
            rows.append({"status": "failed", "error": error, "folder": f"runs/run_{i:03d}"} if error else
                        {"status": "done", "wall_time": 0.1, **{measure_key(q): 1.0 for q in QUANTITIES}})
        return SimpleNamespace(rows=rows)

    monkeypatch.setattr(execute, "run_sweep", sweep)
    runs = RunCache(blade_scene(), tmp_path)
    with pytest.raises(RunFailed, match="overlap of 0.6 radii"):
        runs.run([{"soil.friction": 9.0}, {"soil.friction": 0.4}], "first")
    assert made == [9.0, 0.4] and runs.runs_made == 1
    with pytest.raises(RunFailed, match="1 of 1 runs of stage 'again' failed.*overlap of 0.6 radii"):
        runs.run([{"soil.friction": 9.0}], "again")
    with pytest.raises(RunFailed, match="overlap"):  # the others of a stage are made, then it fails
        runs.run([{"soil.friction": 9.0}, {"soil.friction": 0.3}], "mixed")
    assert made == [9.0, 0.4, 0.3] and runs.runs_made == 2
    for _ in range(2):
        with pytest.raises(RunFailed, match="no space left"):
            runs.run([{"soil.friction": 8.0}], "disk")
    assert made == [9.0, 0.4, 0.3, 8.0, 8.0]
    assert runs.run([{"soil.friction": 0.4}], "cached")[0]["draught"] == 1.0 and len(made) == 5



def test_a_lab_test_the_servo_refused_is_not_made_again(tmp_path, monkeypatch):
    """A lab test refused for its servo error (warpdem.lab.sample.servo_problem: the normal stress off its target
    past lab.servo_error_limit) is kept as refused, as a run refused by a guard: the same settings fail again at
    once, with the error, and are not run again (seed 000's shear data: a refused test reran 11 s a stage)."""
    from warpdem.calibration.measured import QUANTITIES, measure_key
    from warpdem.lab import conditions
    from warpdem.lab.sample import servo_problem
    from warpdem.scene.usd import load_scene

    made = []
    refusal = servo_problem(0.107, 0.02)

    def run_lab_many(scene, settings_list, **options):
        made.extend(s["lab.normal_stress"] for s in settings_list)
        return [{"status": "failed", "error": refusal} if s["lab.normal_stress"] > 6e4 else
                {"status": "done", "wall_time": 0.1, **{measure_key(q): 1.0 for q in QUANTITIES}}
                for s in settings_list]

    monkeypatch.setattr(conditions, "run_lab_many", run_lab_many)
    runs = RunCache(load_scene("scenes/lab_shear_ci.usda"), tmp_path)
    tests = [{"lab.normal_stress": 6.67e4, "soil.friction": 0.66}, {"lab.normal_stress": 4.87e4, "soil.friction": 0.66}]
    with pytest.raises(RunFailed, match="servo: the normal stress was off its target by 10.7 %"):
        runs.run(tests, "first")
    assert made == [6.67e4, 4.87e4] and runs.runs_made == 1
    with pytest.raises(RunFailed, match="1 of 1 runs of stage 'again' failed.*servo: the normal stress"):
        runs.run(tests[:1], "again")
    assert made == [6.67e4, 4.87e4]
    assert runs.run(tests[1:], "cached")[0]["shear_strength"] == 1.0 and len(made) == 2


def test_a_stage_stopped_half_way_keeps_the_runs_it_made(tmp_path, monkeypatch):
    """Each run of a stage is kept in the cache as its row comes (run_sweep's on_row), so that a stage stopped
    half way (a killed process, a device call's time limit) makes only the runs it had not made when run again."""
    from types import SimpleNamespace

    from warpdem.calibration.measured import QUANTITIES, measure_key
    from warpdem.sweep import execute

    made = []

    def sweep(scene, plan, folder, on_row=None, **options):
        for i, c in enumerate(plan.conditions):
            if c["soil.friction"] == 0.3 and not made.count(0.3):
                made.append(0.3)
                raise KeyboardInterrupt  # stopped while making the second run
            made.append(c["soil.friction"])
            on_row({"run": i, "status": "done", "wall_time": 0.1,
                    **{measure_key(q): c["soil.friction"] for q in QUANTITIES}})
        return SimpleNamespace(rows=[{"status": "done", "wall_time": 0.1,
                                      **{measure_key(q): c["soil.friction"] for q in QUANTITIES}}
                                     for c in plan.conditions])

    monkeypatch.setattr(execute, "run_sweep", sweep)
    settings = [{"soil.friction": 0.2}, {"soil.friction": 0.3}]
    with pytest.raises(KeyboardInterrupt):
        RunCache(blade_scene(), tmp_path).run(settings, "stopped")
    again = RunCache(blade_scene(), tmp_path)  # a new process: only the disk cache
    assert [r["draught"] for r in again.run(settings, "again")] == [0.2, 0.3]
    assert made == [0.2, 0.3, 0.3] and again.runs_made == 1  # the first run was not made again


def test_lab_measured_data_and_their_errors(tmp_path):
    """Lab tests as measured data: lab.normal_stress in kPa converted to Pa, shear_strength a quantity; a lab
    column beside tool-run quantities, an unknown lab path and a non-positive normal stress are refused,
    each named."""
    from warpdem.scene.usd import load_scene

    scene = load_scene("scenes/lab_shear_ci.usda")
    data = read_measured("scenes/measured/tamas2013_direct_shear.csv", scene)
    assert data.factors == ["lab.normal_stress"] and data.quantities == ["shear_strength"]
    assert [c["lab.normal_stress"] for c in data.conditions] == [48697.8, 54130.9, 66741.6, 79352.1]
    path = _write(tmp_path / "kpa.csv", [["lab.normal_stress", "shear_strength", "shear_strength_sd"],
                                         ["kPa", "kPa", "kPa"], ["48.7", "51.5", "2"]])
    d = read_measured(path, scene)
    assert d.conditions[0]["lab.normal_stress"] == pytest.approx(48.7e3, rel=1e-12)
    assert d.values[0, 0] == pytest.approx(51.5e3, rel=1e-12) and d.sd[0, 0] == pytest.approx(2e3, rel=1e-12)
    bad = _write(tmp_path / "bad.csv", [["lab.normal_stress", "lab.sidee", "shear_strength", "draught"],
                                        ["kPa", "m", "kPa", "N"], ["-5", "0.04", "51.5", "3"]])
    with pytest.raises(MeasuredDataError) as e:
        read_measured(bad, scene)
    assert "lab.sidee" in str(e.value)
    mixed = _write(tmp_path / "mixed.csv", [["lab.normal_stress", "shear_strength", "draught"],
                                            ["kPa", "kPa", "N"], ["-5", "51.5", "3"]])
    with pytest.raises(MeasuredDataError) as e:
        read_measured(mixed, scene)
    text = str(e.value)
    assert "draught" in text and "two data files" in text and "lab.normal_stress" in text and "positive" in text
    lonely = _write(tmp_path / "lonely.csv", [["tool.depth", "shear_strength"], ["mm", "kPa"], ["20", "51.5"]])
    with pytest.raises(MeasuredDataError, match="lab.normal_stress column"):
        read_measured(lonely, scene)


def test_lab_effects_and_replicates():
    """A lab test of the soil alone sees soil effects only: tool adhesion and tool friction are not candidates
    there (asked for by name: refused, naming what the lab sees); the test that would separate cohesion, where the
    data are shear tests already, is more of them at low normal stress (not "a direct shear box test"); lab
    replicates are sample seeds."""
    from warpdem.lab.conditions import LabConditionError, box_of

    scene = blade_scene()
    lab = [e.name for e in select(scene, "all", lab=True)]
    cohesion = {e.name: e for e in select(scene, "all", lab=True)}["cohesion"]
    assert "low normal stress" in cohesion.separates_by, cohesion.separates_by
    assert "direct shear box" in {e.name: e for e in select(scene, "all")}["cohesion"].separates_by
    assert "cohesion" in lab and "soil_friction" in lab and "rolling_resistance" in lab
    assert "adhesion" not in lab and "tool_friction" not in lab
    with pytest.raises(EffectError, match="do not act in a lab test"):
        select(scene, "cohesion,adhesion", lab=True)
    assert replicate_settings(scene, 3, mode="lab") == [{"lab.seed": 1}, {"lab.seed": 2}, {"lab.seed": 3}]
    sigma, box = box_of({"lab.normal_stress": 5e4, "lab.seed": 7, "lab.displacement": 0.005, "soil.friction": 0.3})
    assert sigma == 5e4 and box.seed == 7 and box.displacement == 0.005
    with pytest.raises(LabConditionError, match="needs its normal stress"):
        box_of({"lab.side": 0.04})


def test_cohesion_is_a_candidate_only_where_sjkr_holds_a_tension():
    """Beside the linear spring SJKR holds no tension (docs/effects/sjkr.md): the lab CI soil (linear) has no
    cohesion candidate, and asking for it says why. Beside Hertz the levels are the energy densities whose
    pull-off force, found here by maximising k A(delta) - F_Hertz(delta) numerically (equal spheres, the exact
    area) and spread by Rumpf's estimate, gives the tensile strengths 0.25, 2 and 16 kPa (within 3 %: the
    small-overlap form and the two-digit rounding); for the CI blade these are the 5e5, 1e6, 2e6 J/m^3 its
    calibration tests were written with."""
    from warpdem.calibration.effects import COHESION_LEVEL_STRENGTHS, cohesion_levels
    from warpdem.scene.usd import load_scene
    from warpdem.sweep.plan import scene_for

    linear = load_scene("scenes/lab_shear_ci.usda")
    assert "cohesion" not in [e.name for e in library(linear)]
    with pytest.raises(EffectError, match="no tension beside the linear spring.*contact.normal = hertz"):
        select(linear, "cohesion", lab=False)
    assert cohesion_levels(blade_scene()) == (5.0e5, 1.0e6, 2.0e6)
    hertz = scene_for(linear, {"contact.normal": "hertz"})
    soil = hertz.soil
    r = 0.5 * (hertz.bed.radius_min + hertz.bed.radius_max)
    e_star = soil.youngs_modulus / (2.0 * (1.0 - soil.poisson_ratio ** 2))
    delta = np.linspace(1e-12, 0.5 * r, 1_000_001)
    for k, strength in zip(cohesion_levels(hertz), COHESION_LEVEL_STRENGTHS):
        pull_off = np.max(k * math.pi / 4.0 * delta * (4.0 * r - delta)
                          - 4.0 / 3.0 * e_star * math.sqrt(0.5 * r) * delta ** 1.5)
        assert 0.6 * 6.0 * pull_off / (math.pi * (2.0 * r) ** 2) == pytest.approx(strength, rel=0.03)


def _analytic_loop(tmp_path, monkeypatch, true, refuse_above=None, uncertainty=2e-3,
                   error="TimeStepError: time step too large", twin=False, quantities=("draught", "vertical"),
                   free=(), data_friction=0.5, refuse_friction=None, intermittent=None, data_scale=None, jitter=0.0,
                   bed_spread=1e-3, holdout=(), **options):
    """calibrate() on the CI blade design with run_sweep replaced by an analytic response: draught and vertical
    force follow depth, rake and speed and rise as 1 + 4 mu_r^2 (1 + 2 mu_r^2) with the soil's rolling friction
    mu_r; the other candidates change nothing; the replicates' beds (seeds 1-3) shift the forces by +0.1, 0,
    -0.1 % (``bed_spread``); runs with mu_r above ``refuse_above`` fail with ``error`` (as a time-step guard refuses them). The data: the
    response at mu_r = ``true``, with a relative ``uncertainty`` (0.2 %), of ``quantities``. With ``twin`` the soil's
    sliding friction mu raises the draught exactly as rolling friction does (1 + 4 (mu - 0.5)^2 above the scene's
    0.5) and leaves the vertical force alone: by the draught alone the two are the same effect. ``free``: the
    loop's free parameters; ``data_friction``: the soil friction of the data; runs whose soil friction lies inside
    the open interval ``refuse_friction`` fail with ``error`` too. ``intermittent`` = (k, spread): at the k-th
    condition of the design the beds from seed 4 on scatter the forces by +-spread (seeds 4, 5, 6: +, -, +), as an
    intermittent force does, while seeds 1-3 agree as everywhere; ``data_scale`` {k: factor} scales the data of the
    k-th condition; ``jitter``: every run at a rolling friction mu_r > 0 is off by jitter * sin(1e4 mu_r) (the same
    at every condition and bed), as runs at nearby parameter values scatter (DEM trajectories part); ``holdout``: the
    design's conditions (indices) kept out of every fit; ``options`` go to calibrate."""
    from types import SimpleNamespace

    from warpdem.bench.blade_ci import DESIGN
    from warpdem.calibration import calibrate
    from warpdem.calibration.measured import QUANTITIES, MeasuredData, measure_key
    from warpdem.calibration.synthetic import full_design
    from warpdem.sweep import execute

    def forces(c, mu_r, seed, mu=0.5):
        base = (1.0 + c["tool.depth"] / 0.02) * (1.0 + c["tool.geometry.rake_deg"] / 90.0) * (1.0 + 0.3 * c["tool.speed"])
        shift = 1.0 + bed_spread * (2 - seed) if seed else 1.0
        sliding = 4.0 * max(mu - 0.5, 0.0) ** 2 if twin else 0.0
        return (10.0 * base * (1.0 + 4.0 * mu_r ** 2 + sliding) * shift,
                4.0 * base * (1.0 + 2.0 * mu_r ** 2) * shift)

    def sweep(scene_, plan, folder, on_row=None, **options):
        rows = []
        for i, c in enumerate(plan.conditions):
            mu_r = float(c.get("soil.rolling_friction", 0.0))
            mu = float(c.get("soil.friction", 0.5))
            if (refuse_above is not None and mu_r > refuse_above) or (
                    refuse_friction is not None and refuse_friction[0] < mu < refuse_friction[1]):
                rows.append({"run": i, "status": "failed", "folder": f"runs/run_{i:03d}",
                             "error": f"{error} at mu_r = {mu_r:g}"})
                continue
            seed = int(c.get("bed.seed", 1))
            d, v = forces({k: float(c.get(k, DESIGN[k][0])) for k in DESIGN}, mu_r, min(seed, 3),
                          float(c.get("soil.friction", 0.5)))
            if jitter and mu_r > 0.0:
                d, v = (x * (1.0 + jitter * math.sin(1e4 * mu_r)) for x in (d, v))
            if intermittent is not None and seed >= 4 and _design_index(c) == intermittent[0]:
                d, v = (x * (1.0 + intermittent[1] * (1 if seed % 2 == 0 else -1)) for x in (d, v))
            row = {"run": i, "status": "done", "wall_time": 0.0, **{measure_key(q): math.nan for q in QUANTITIES},
                   measure_key("draught"): d, measure_key("vertical"): v}
            if on_row is not None:
                on_row(row)
            rows.append(row)
        return SimpleNamespace(rows=rows)

    monkeypatch.setattr(execute, "run_sweep", sweep)
    conditions = full_design(DESIGN)
    columns = [["draught", "vertical"].index(q) for q in quantities]
    values = np.array([forces(c, true, 0, data_friction) for c in conditions])[:, columns]
    for k, factor in (data_scale or {}).items():
        values[k] *= factor
    held = np.isin(np.arange(len(conditions)), list(holdout))
    data = MeasuredData(list(DESIGN), conditions, list(quantities), values, uncertainty * values,
                        held, sd_given=[True] * len(quantities))
    return calibrate(data, blade_scene(), tmp_path / "out", replicates=3, cache=tmp_path / "cache", plots=False,
                     effects="rolling_resistance,cohesion,soil_friction", free=free, **options)


def _design_index(condition: dict) -> int:
    """The index of a run's condition in the CI blade's full design (warpdem.calibration.synthetic.full_design)."""
    from warpdem.bench.blade_ci import DESIGN
    from warpdem.calibration.synthetic import full_design

    for k, c in enumerate(full_design(DESIGN)):
        if all(abs(float(condition.get(f, DESIGN[f][0])) - float(v)) < 1e-12 for f, v in c.items()):
            return k
    return -1


def test_a_precise_fit_goes_on_to_the_value_itself(tmp_path, monkeypatch):
    """The loop against an analytic response instead of DEM runs (run_sweep replaced): draught and vertical force
    follow depth, rake and speed and rise as 1 + 4 mu_r^2 with the soil's rolling friction mu_r, the other
    candidates of the library change nothing, and the replicates' beds shift the forces by +0.1, 0, -0.1 %. The data are
    that response at mu_r = 0.173 with a 0.2 % uncertainty: the interpolation between the library's levels
    (0, 0.1, 0.25) misses the optimum, and a fit that stopped within 3 % of it would leave chi2 far above the
    noise (the paper-sized bed's cohesion, tools/BENCHMARKS.md). The reference is the generating value: the fit
    must come within 0.5 % of it, inside its own interval, with chi2 at the noise."""
    true = 0.173
    result = _analytic_loop(tmp_path, monkeypatch, true)
    assert result.chosen_effect == "rolling_resistance", (result.verdict, result.ranking[:3])
    fit = result.parameters["soil.rolling_friction"]
    assert abs(fit["value"] - true) <= 0.005 * true, fit
    assert fit["interval"][0] <= fit["value"] <= fit["interval"][1], fit
    assert fit["interval"][0] < true < fit["interval"][1], fit  # the data are the response itself, no noise
    fitted = next(r for r in result.ranking if r.get("stage") == "fitted" and r["effect"] == "rolling_resistance")
    assert fitted["on_library_level"] is False and fitted["evaluations"] >= 1, fitted


def test_a_fit_that_ends_on_a_library_level_says_its_interval_comes_from_the_levels(tmp_path, monkeypatch):
    """The data are the analytic response at mu_r = 0.1, a level of the library (0, 0.1, 0.25): the interpolated
    optimum is that level, a real run set already, and the fit stops there without a run of its own (the
    construction). Its interval then comes from the straight lines to 0 and 0.25 alone; the report says so (the CI
    blade on the bed rule ended so on 0.25 with its truth at 0.18, far outside the interval, tools/BENCHMARKS.md)."""
    result = _analytic_loop(tmp_path, monkeypatch, 0.1)
    assert result.chosen_effect == "rolling_resistance", (result.verdict, result.ranking[:3])
    assert result.parameters["soil.rolling_friction"]["value"] == pytest.approx(0.1)
    fitted = next(r for r in result.ranking if r.get("stage") == "fitted" and r["effect"] == "rolling_resistance")
    assert fitted["on_library_level"] is True and fitted["evaluations"] == 0, fitted
    assert any("is a level of the library" in n and "0, 0.25" in n for n in result.notes), result.notes


def test_an_interval_narrower_than_the_grid_step_is_resolved(tmp_path, monkeypatch):
    """The paper-sized cohesion fit (tools/BENCHMARKS.md, 2026-12-22 H100) reported 1.175e6 J/m^3 with the interval
    [1.1875e6, 1.1875e6]: one value of the grid of 801 it was read from (a step of 1/800 of the plausible range),
    the fitted value outside it, and the optimum itself found on a grid of 1/400 of the range (2 % of that value).
    Here the analytic response of _analytic_loop with data at mu_r = 0.173 known to 0.02 %: its interval is
    narrower than such a step. Reference: the generating value (the data are the response itself, no noise) must
    lie inside an interval of nonzero width that also holds the fitted value, within 0.1 % of the truth."""
    true = 0.173
    result = _analytic_loop(tmp_path, monkeypatch, true, uncertainty=2e-4)
    assert result.chosen_effect == "rolling_resistance", (result.verdict, result.ranking[:3])
    fit = result.parameters["soil.rolling_friction"]
    lo, hi = fit["interval"]
    assert lo < hi and lo <= fit["value"] <= hi and lo < true < hi, fit
    assert abs(fit["value"] - true) <= 1e-3 * true, fit
    assert result.verdict == "effect_added" and chi2_sf(result.design["chi2_final"], result.design["dof_final"]) >= 0.01


def test_a_refused_value_bounds_the_search_half_way_back(tmp_path, monkeypatch):
    """The analytic response of _analytic_loop with runs above mu_r = 0.33 refused (as the liquid bridge's
    viscous bound refuses high viscosities): the data at 0.31 lie past the library's last level (0.25), the
    search steps past it into the refused range, and the next try must bracket the limit (half way from the last
    value that ran to the refused one), not step back 1 % of the range at a time (which spent every evaluation
    on refusals) nor give up the values between (which ended at the bound of what ran, rejected). Reference: the
    generating value, within 1 %."""
    true = 0.31
    result = _analytic_loop(tmp_path, monkeypatch, true, refuse_above=0.33)
    assert result.verdict == "effect_added" and result.chosen_effect == "rolling_resistance", (
        result.verdict, result.ranking[:2], result.notes)
    fit = result.parameters["soil.rolling_friction"]
    assert abs(fit["value"] - true) <= 0.01 * true, (fit, result.notes)
    assert any("runs failed" in n for n in result.notes)  # the refusal is reported


def test_a_refusal_past_the_last_level_is_bracketed_from_that_level(tmp_path, monkeypatch):
    """The paper-sized rate fit (tools/BENCHMARKS.md, 2026-12-22 H100): data at 1.3 Pa s past the library's last
    level (1.0), the step past that level (1.7) refused by the time step, and the search stepped back from the
    refused value 0.1 at a time (1.6, 1.5: refused) until its evaluations ran out, ending on the level, 23 % low:
    the step past the outermost level did not bracket the refusal from the level that ran. Here the analytic
    response of _analytic_loop with runs above mu_r = 0.30 refused and data at 0.255, 2 % past the last level
    (0.25), so that the interpolated optimum is pinned on that level (within 3 % of it, as the rate's 1.025 was
    on 1.0) but outside its interval at 0.2 % uncertainty: the step past the level (0.40) and the next tries must
    approach the limit half way from 0.25 each time (the step of 1 % of the range at a time spent the evaluations
    on 0.40, 0.394, 0.388 and ended on 0.2569, outside its own interval 0.2545-0.2555). Reference: the generating
    value, within 0.5 % (as test_a_precise_fit_goes_on_to_the_value_itself), inside the fit's interval."""
    true = 0.255
    result = _analytic_loop(tmp_path, monkeypatch, true, refuse_above=0.30)
    assert result.verdict == "effect_added" and result.chosen_effect == "rolling_resistance", (
        result.verdict, result.ranking[:2], result.notes)
    fit = result.parameters["soil.rolling_friction"]
    assert abs(fit["value"] - true) <= 0.005 * true, (fit, result.notes)
    assert fit["interval"][0] <= fit["value"] <= fit["interval"][1], (fit, result.notes)


def test_a_run_failing_with_a_fault_in_the_code_stops_the_loop(tmp_path, monkeypatch):
    """A run that fails with an error no physics or scene check raises (here a TypeError, as a kernel launched with
    the wrong arguments raises) is not a refusal: taken for one, the loop dropped that level or bounded its search
    there and went on to a plausible-looking answer (the notes the only trace). It must stop, naming the error
    and saying it is a fault, not a setting out of reach."""
    from warpdem.calibration.runs import RunBroken

    with pytest.raises(RunBroken, match=r"TypeError.*fault in warpdem"):
        _analytic_loop(tmp_path, monkeypatch, 0.173, refuse_above=0.2,
                       error="TypeError: pair_forces() takes 22 positional arguments but 21 were given")


def test_a_value_near_the_refusal_limit_but_clear_of_it_is_accepted(tmp_path, monkeypatch):
    """The CI blade's rate data at 1.3 Pa s (2026-12-22, /tmp exploration with the test set-up): the rate fit reached
    1.266 Pa s with chi2 at the noise and the best BIC, its interval 1.237-1.282, but was rejected as "at the bound"
    because the time step refused 1.53 and the runnable range ended 0.17 above it, within 2 % of the plausible span
    (10 Pa s): a cohesion was chosen instead and the verdict was unexplained. A limit of what can be run bounds the
    value only where the data want more: where the fit's interval reaches it. Here the analytic response of
    _analytic_loop with runs above mu_r = 0.31 refused and data at 0.308, 0.011 below the runnable limit (0.319)
    and so within 2 % of the span 0.6, the interval clear of it. Reference: the generating value, within 0.5 %."""
    true = 0.308
    result = _analytic_loop(tmp_path, monkeypatch, true, refuse_above=0.31)
    assert result.verdict == "effect_added" and result.chosen_effect == "rolling_resistance", (
        result.verdict, [(r["effect"], r.get("rejected_because")) for r in result.ranking if r["stage"] == "fitted"])
    fit = result.parameters["soil.rolling_friction"]
    assert abs(fit["value"] - true) <= 0.005 * true, (fit, result.notes)


def test_fits_that_bic_cannot_separate_are_told_apart_by_their_cross_validated_error():
    """Step 4 names two criteria, BIC and the leave-one-condition-out error. Where accepted fits lie within
    bic_margin (6) of the lowest BIC, BIC gives no strong evidence between them and the smaller cross-validated
    error decides; a BIC lower by more than the margin decides alone; a rejected fit is never adopted. (The
    CI blade's data made with soil friction 0.2 gave exactly the first case: soil-tool friction ΔBIC -150 with
    LOO 0.92, soil friction -149 with LOO 0.72; tests/test_calibration.py runs it.)"""
    from warpdem.calibration.loop import _select

    def fit(name, bic, loo, accepted=True):
        return {"effect": name, "bic": bic, "cross_validated_rmse": loo, "accepted": accepted}

    tied = [fit("tool_friction", -150.0, 0.92), fit("soil_friction", -149.0, 0.72)]
    assert _select(tied, 6.0)["effect"] == "soil_friction"
    clear = [fit("tool_friction", -160.0, 0.92), fit("soil_friction", -149.0, 0.72)]
    assert _select(clear, 6.0)["effect"] == "tool_friction"
    rejected = [fit("tool_friction", -150.0, 0.92), fit("soil_friction", -149.0, 0.72, accepted=False)]
    assert _select(rejected, 6.0)["effect"] == "tool_friction"
    assert _select([fit("rate", -10.0, 0.5, accepted=False)], 6.0) is None
    # equal cross-validated errors: the lower BIC
    assert _select([fit("a", -150.0, 0.8), fit("b", -149.0, 0.8)], 6.0)["effect"] == "a"


def test_effects_the_draught_alone_cannot_separate_are_named_with_the_measurement_that_can(tmp_path, monkeypatch):
    """The analytic response with a twin (run_sweep replaced): the soil's sliding friction raises the draught exactly as
    rolling friction does, over every condition, and leaves the vertical force alone (the issue: "draught and
    vertical force separate effects that draught alone cannot"). Data made with rolling friction 0.173 that measure
    the draught alone: either effect fits them to the noise, so the loop must add one, report the two
    indistinguishable and name the vertical force as what separates them, and report that the two together fit as
    well, with real runs on the line of pairs that do. The references: the twin's construction (its draught pattern
    is the rolling one, cosine 1; the pairs of the same mu_r^2 + (mu - 0.5)^2) and the vertical force it leaves
    unchanged."""
    result = _analytic_loop(tmp_path, monkeypatch, 0.173, twin=True, quantities=("draught",))
    assert result.verdict == "effect_added", (result.verdict, result.ranking[:3])
    assert result.chosen_effect in ("rolling_resistance", "soil_friction"), result.ranking[:3]
    pair = next((i for i in result.indistinguishable if set(i["effects"]) == {"rolling_resistance", "soil_friction"}),
                None)
    assert pair is not None, result.indistinguishable
    assert pair["pattern_cosine"] > 0.99, pair
    assert (pair["separating_measurement"] or "").startswith("measure vertical"), pair
    # by the draught alone the chosen one nearer its scene value with the other on top fits as well, by
    # construction: any mu_r^2 + (mu - 0.5)^2 = 0.173^2. The interpolation finds such a pair, but the other's library
    # levels (0.5, 0.75, ...) interpolate its quadratic response piecewise-linearly, so the pair's own run set misses
    # the data (known to 0.2 %); fitted with real runs at that value (and run again at the one effect's value halved
    # while that keeps 10 % of its change), the pairs must land on the line.
    # Tolerance 7e-4 in s = mu_r^2 + (mu - 0.5)^2: 3.5 standard errors from 8 draughts at 0.2 % (d ln F / d s =
    # 4 / (1 + 4 * 0.173^2) = 3.57)
    first = next(c for c in result.combinations if set(c["effects"]) == {"rolling_resistance", "soil_friction"})
    one = first["effects"][0]
    off = {"rolling_resistance": 0.0, "soil_friction": 0.5}[one]  # the scene's value of the one effect
    assert first["tried"][0]["how"] == "interpolated" and not first["tried"][0]["fits"], first["tried"]
    fitting = [row for row in first["tried"] if row["fits"]]
    assert first["tried"][1]["how"] == "fitted" and fitting, first["tried"]
    # every pair on the line fits, so the search goes on to its floor: the one effect at 10 % of its change (below,
    # the pair is the other effect alone, already reported indistinguishable)
    assert first["stopped"] == "floor", first
    for row in fitting:
        mu_r, mu = row["values"]["rolling_resistance"], row["values"]["soil_friction"]
        assert mu_r ** 2 + (mu - 0.5) ** 2 == pytest.approx(0.173 ** 2, abs=7e-4), row
        # a material shift of the one effect, which still acts (loop.COMBINATION_SHIFT of its change at least)
        change = abs(first["single_value"] - off)
        assert abs(row["values"][one] - first["single_value"]) >= 0.1 * change, row
        assert abs(row["values"][one] - off) >= 0.1 * change, row
    assert abs(first["values"][one] - off) == min(abs(row["values"][one] - off) for row in fitting), first
    assert len({(row["values"][one], row["values"][first["effects"][1]]) for row in first["tried"]}) == len(
        first["tried"]), first["tried"]  # no pair judged twice
    # with the vertical force measured too, the same data name rolling friction, and the two are told apart
    both = _analytic_loop(tmp_path / "both", monkeypatch, 0.173, twin=True)
    assert both.verdict == "effect_added" and both.chosen_effect == "rolling_resistance", both.ranking[:3]
    assert not any(set(i["effects"]) == {"rolling_resistance", "soil_friction"} for i in both.indistinguishable)
    assert not any("soil_friction" in c["effects"] for c in both.combinations), both.combinations
    # soil friction improves strongly on the null model by itself (the draught), so the pair is run though no
    # interpolated pair fits the vertical force: its run set misses too (the twin leaves the vertical force alone),
    # and the note gives the run rows
    ran = [n for n in both.notes if "soil_friction by itself improving strongly" in n and "interpolated: chi2" in n]
    assert ran, both.notes


def test_a_pair_that_fits_as_well_is_judged_on_held_out_conditions_too(tmp_path, monkeypatch):
    """A pair of effects that fits as well is also compared with the one effect on conditions kept out of every fit
    (the issue: error before and after on held-out conditions). The draught-only twin of the test above with its
    last condition held out: every pair on the line mu_r^2 + (mu - 0.5)^2 = 0.173^2 gives the very draught of the data
    at every condition, the held-out one too (the construction), so both the one effect and the pair predict the
    held-out draught within the fitted pairs' distance from the line (7e-4 in s: 0.25 % of the draught against the
    data's 0.2 % uncertainty, chi2 < 4 for its one point); the report gives both and names the held-out points."""
    result = _analytic_loop(tmp_path, monkeypatch, 0.173, twin=True, quantities=("draught",), holdout=(7,))
    assert result.verdict == "effect_added", (result.verdict, result.ranking[:3])
    first = next(c for c in result.combinations if set(c["effects"]) == {"rolling_resistance", "soil_friction"})
    assert first["heldout_points"] == 1, first
    assert 0.0 <= first["single_heldout_chi2"] < 4.0 and 0.0 <= first["heldout_chi2"] < 4.0, first
    assert all(row["heldout_chi2"] is not None for row in first["tried"]), first["tried"]
    assert result.heldout["rows"] == [7]
    text = (tmp_path / "out" / "report.md").read_text()
    assert "On the 1 held-out point (kept out of every fit)" in text and "held-out χ²" in text
    assert any("on the 1 held-out point (in no fit)" in n for n in result.notes), result.notes


@pytest.mark.parametrize("common_offset", [False, True])
def test_what_data_the_model_already_fits_leave_open_is_reported(tmp_path, monkeypatch, common_offset):
    """Data the model as given fits (the analytic response of _analytic_loop at mu_r = 0, known to 0.2 %): the
    verdict is nothing_to_add, and the report says how far each candidate could go and still fit as well (deviance
    within 4 of the model as given). The reference for rolling friction, independent of the loop's search: between
    its levels 0 and 0.1 the interpolated response is the chord, draught and vertical force rising by 0.4 theta and
    0.2 theta of their values, so the deviance rises by theta^2 s^T Sigma^-1 s per quantity, with s those slopes
    times the values and Sigma the residuals' covariance: diag(u^2) (the default), or with ``common_offset``
    diag(u^2 - kappa^2 p^2) + kappa^2 p p^T (u the points' whole
    uncertainty the report gives, of which kappa p is shared: kappa the common offset of the beds' mean, p the
    prediction), inverted by numpy:
    the edge is 2 / sqrt(sum over the quantities of s^T Sigma^-1 s) (within 2 %: u itself grows with the force, and
    the deviance holds ln det Sigma, together below 1 % at that edge). Cohesion, which
    changes nothing here, is left open over every simulated value, and its edge is the last simulated value, not
    the data."""
    result = _analytic_loop(tmp_path, monkeypatch, 0.0, common_offset=common_offset)
    assert result.verdict == "nothing_to_add", (result.verdict, result.design["chi2_null"])
    ranges = {c["effect"]: c for c in result.consistent_ranges}
    rolling = ranges["rolling_resistance"]
    values = result.tables["measured"]
    slopes = values * np.array([0.4, 0.2])  # d(value)/d(theta) of draught, vertical on the chord 0 - 0.1
    information = 0.0
    for j, q in enumerate(("draught", "vertical")):
        kappa = result.noise[q]["common_offset_sd_of_mean_relative"] if common_offset else 0.0
        assert result.noise[q]["common_offset_in_likelihood"] is common_offset
        p = result.tables["null"][:, j]
        u2 = result.tables["u"][:, j] ** 2  # a point's whole uncertainty; κ p the part all conditions share
        assert np.all((kappa * p) ** 2 < u2)
        sigma = np.diag(u2 - (kappa * p) ** 2) + kappa**2 * np.outer(p, p)
        information += float(slopes[:, j] @ np.linalg.solve(sigma, slopes[:, j]))
    edge = 2.0 / math.sqrt(information)
    assert rolling["consistent"][0] == 0.0 and rolling["lower_edge"] == "plausible range", rolling
    assert abs(rolling["consistent"][1] - edge) <= 0.02 * edge, (rolling, edge)
    assert rolling["upper_edge"] == "data" and not rolling["open"], rolling
    cohesion = ranges["cohesion"]
    assert cohesion["open"] and cohesion["upper_edge"] == "last simulated value", cohesion
    assert any("do not exclude" in n and "cohesion" in n for n in result.notes), result.notes
    assert "What the data leave open" in (tmp_path / "out" / "report.md").read_text()


def test_a_free_step_the_physics_refuses_is_tried_at_half_then_not_taken(tmp_path, monkeypatch):
    """Seed 000's shear data (2026-12-23, CPU): the free friction's linear step 0.5 -> 0.66 ran, but one lab test
    of it lost its normal stress (the servo guard), and the loop stopped with an error. A refused step now counts
    as no better than none: the half step is run, and if the physics refuses that too the null model keeps the
    parameters as given, with a note naming the refusal. Here the analytic twin response (the soil friction raises
    the draught as 1 + 4 (mu - 0.5)^2) with data at mu 0.6, free soil friction, and every run with a friction
    between 0.58 and 0.75 refused (the finite-difference run at 0.55 runs; the linear step goes to 0.7 and its half
    to 0.6): both steps fail; the reference is the refusal window itself."""
    result = _analytic_loop(tmp_path, monkeypatch, 0.0, twin=True, free=("soil.friction",), data_friction=0.6,
                            refuse_friction=(0.58, 0.75))
    refused = [n for n in result.notes if n.startswith("the free parameters' step") and "runs failed" in n]
    assert len(refused) == 2, result.notes  # the whole step and the half step
    assert any("could not be run" in n and "keeps the parameters as given" in n for n in result.notes), result.notes
    assert result.parameters["soil.friction"]["value"] == 0.5, result.parameters
    # a candidate fitted at its own off value, the free step refitted there, is refused for the free parameters'
    # values, not its own: its search is not limited by it (it was limited to "0 .. -0.01", an empty range)
    for note in result.notes:
        if "its search is limited to" in note:
            low, high = (float(v) for v in note.split("its search is limited to ")[1].split(" ")[0:3:2])
            assert low <= high, note
    assert any("the scene's own" in n and "not limited" in n for n in result.notes), result.notes


def test_a_condition_whose_replicates_agree_by_chance_is_replicated_again(tmp_path, monkeypatch):
    """LIGGGHTS-made data of the CI blade (docs/calibration.md, "Cross-code data"): at one condition warpdem's beds
    1-3 gave 4.31, 4.82 and 4.90 N, its beds 11-13 10.98, 7.01 and 4.03 N, and the loop took that condition's
    residual for an effect (rate, at p = 0.0097). The analytic response with the same shape: every condition's
    beds 1-3 agree to 0.1 %, but at condition 7 the beds from seed 4 on scatter by +-20 %; the data are the
    model itself except there, 8 % high (0.4 of the scatter the six beds show, 40 of the three first beds' spread).
    The reference is the construction (the data hold no effect): with the recheck the verdict is nothing_to_add,
    and the note names condition 8's noise (1-based) as understated; without it the loop adds an effect."""
    result = _analytic_loop(tmp_path, monkeypatch, 0.0, intermittent=(7, 0.2), uncertainty=2e-3,
                            data_scale={7: 1.08}, recheck_outliers=True)
    assert result.verdict == "nothing_to_add", (result.verdict, result.design["chi2_null"], result.notes)
    assert any("condition 8" in n and "understated" in n for n in result.notes), result.notes
    without = _analytic_loop(tmp_path / "without", monkeypatch, 0.0, intermittent=(7, 0.2), uncertainty=2e-3,
                             data_scale={7: 1.08}, recheck_outliers=False)
    assert without.verdict != "nothing_to_add", (without.verdict, without.design["chi2_null"])


def test_a_residual_over_the_whole_design_is_not_rechecked(tmp_path, monkeypatch):
    """The recheck is for a few points that carry the residual alone. Data with an effect (rolling friction 0.2 in
    the analytic response: every condition 16-20 % above the model as given, at 0.2 % uncertainty) are missed
    everywhere: the loop says so in a note, runs no recheck, and gives the same verdict and value as without it
    (the reference: the construction, rolling friction 0.2)."""
    result = _analytic_loop(tmp_path, monkeypatch, 0.2)
    assert result.verdict == "effect_added" and result.chosen_effect == "rolling_resistance", result.verdict
    assert any("a residual over the design, not rechecked" in n for n in result.notes), result.notes
    assert not any("understated" in n for n in result.notes), result.notes
    without = _analytic_loop(tmp_path / "without", monkeypatch, 0.2, recheck_outliers=False)
    assert result.runs == without.runs, (result.runs, without.runs)
    value = result.parameters["soil.rolling_friction"]["value"]
    assert value == without.parameters["soil.rolling_friction"]["value"]
    assert value == pytest.approx(0.2, rel=0.01)


def test_the_value_reported_lies_inside_its_interval(tmp_path, monkeypatch):
    """Runs at nearby values scatter (here each run at mu_r off by 0.4 % sin(1e4 mu_r), twice the data's uncertainty):
    the last run of the fit, made when its evaluations ran out, moved the interpolated optimum away from itself
    (cross-code data: rolling friction kept at 0.1943 with an interval 0.1956 .. 0.2008). The value reported is the
    simulated value inside the interval nearest the optimum, and a note says which run it replaced; the reference is
    the construction (the data made at mu_r = 0.15)."""
    result = _analytic_loop(tmp_path, monkeypatch, 0.15, jitter=0.004)
    assert result.verdict == "effect_added", result.verdict
    fitted = result.parameters["soil.rolling_friction"]
    lo, hi = fitted["interval"]
    assert lo <= fitted["value"] <= hi, fitted
    assert any("its last run" in n and "is kept" in n for n in result.notes), result.notes
    assert fitted["value"] == pytest.approx(0.15, rel=0.01)


def test_runs_that_scatter_within_their_noise_give_an_interval_of_the_noise(tmp_path, monkeypatch):
    """Runs at nearby values scatter as much as their replicates say (DEM trajectories part; CI blade runs: 0.75-1.8
    of the replicate noise about a quadratic, tools/BENCHMARKS.md 2026-12-23): here the beds shift the forces by +-1 %
    and every run at mu_r > 0 is off by 0.8 % sin(1e4 mu_r) (the same at every condition), the data known to 1 %. A
    piecewise-linear interpolation through such points has local slopes steeper than the response's: the interval
    was a fraction of what the noise allows (CI rolling data: 0.197-0.206 about 0.205, the truth 0.18). Reference:
    the standard uncertainty of mu_r from linear error propagation through the analytic response (draught
    10 b (1 + 4 mu_r^2), vertical 4 b (1 + 2 mu_r^2)) with the loop's documented noise (u^2 = u_meas^2 + s^2/R, s^2
    half-way to the pooled variance): the interval's half-width must be at least 0.7 of it, and the value within
    two half-widths of the truth (0.15)."""
    from warpdem.bench.blade_ci import DESIGN
    from warpdem.calibration.synthetic import full_design

    true, spread, meas = 0.15, 0.01, 0.01
    result = _analytic_loop(tmp_path, monkeypatch, true, uncertainty=meas, jitter=0.008, bed_spread=spread)
    assert result.verdict == "effect_added" and result.chosen_effect == "rolling_resistance", result.ranking[:3]
    fitted = result.parameters["soil.rolling_friction"]
    lo, hi = fitted["interval"]
    half = 0.5 * (hi - lo)
    # the analytic standard uncertainty at the truth
    base = np.array([(1.0 + c["tool.depth"] / 0.02) * (1.0 + c["tool.geometry.rake_deg"] / 90.0)
                     * (1.0 + 0.3 * c["tool.speed"]) for c in full_design(DESIGN)])
    information = 0.0
    for scale, k in ((10.0, 4.0), (4.0, 2.0)):
        y = scale * base * (1.0 + k * true ** 2)
        slope = scale * base * 2.0 * k * true
        replicate_var = (spread * y) ** 2  # beds at +1, 0, -1 %: the sample variance of the three
        s2 = 0.5 * (replicate_var + replicate_var.mean())
        information += float(np.sum(slope ** 2 / ((meas * y) ** 2 + s2 / 3)))
    sigma = information ** -0.5
    assert half >= 0.7 * sigma, (fitted, sigma, result.notes)
    assert abs(fitted["value"] - true) <= 2.0 * half, (fitted, sigma)
    assert any("scatter about a quadratic" in n for n in result.notes), result.notes


def test_an_unexplained_cohesive_fit_names_the_tangential_rule_that_parts_from_liggghts():
    """Beside SJKR cohesion under LIGGGHTS' friction cap (``sjkr_reduce_off``) the tangential dashpot rule moves the
    blade's vertical force by about a quarter against LIGGGHTS on the same start states (12 beds: ``history`` 1.24,
    ``history_stick`` 0.98 of LIGGGHTS'; tools/BENCHMARKS.md, 2026-12-24): an unexplained verdict with that pairing
    says so and names the rule to declare; LIGGGHTS' own rule, another verdict or no such cohesion says nothing."""
    import dataclasses

    from warpdem.calibration.loop import formulation_notes
    from warpdem.contact.law import ContactLaw

    def model(tangential, cohesion):
        return dataclasses.replace(blade_scene(), contact=ContactLaw(tangential=tangential, cohesion=cohesion))

    notes = formulation_notes("unexplained", model("history", "sjkr_reduce_off"))
    assert len(notes) == 1 and "history_stick" in notes[0] and "contact.tangential" in notes[0], notes
    assert formulation_notes("unexplained", model("history_compressive", "sjkr2_reduce_off"))
    assert formulation_notes("unexplained", model("history_stick", "sjkr_reduce_off")) == []
    assert formulation_notes("effect_added", model("history", "sjkr_reduce_off")) == []
    assert formulation_notes("unexplained", model("history", "sjkr")) == []
    assert formulation_notes("unexplained", model("history", "none")) == []


def test_an_effect_whose_part_the_library_chose_says_its_value_is_that_formulations():
    """LIGGGHTS' constant-torque rolling friction (cdt) 0.2 on the CI blade was named rolling resistance and fitted
    at 0.149 as the library's epsd2 (tools/BENCHMARKS.md, 2026-12-24): the report says whose parameter the value is,
    and how to meet another formulation; not where the scene declared the part itself (its own formulation fitted),
    nor for an effect without a part of its own (a friction coefficient)."""
    import dataclasses

    from warpdem.calibration.loop import library_part_notes
    from warpdem.contact.law import ContactLaw

    plain = blade_scene()
    by = {e.name: e for e in library(plain)}
    notes = library_part_notes([(by["rolling_resistance"], 0.1485)], plain)
    assert len(notes) == 1 and "'epsd2'" in notes[0] and "constant_torque" in notes[0], notes
    assert "contact.rolling" in notes[0]
    declared = dataclasses.replace(plain, contact=ContactLaw(rolling="constant_torque"))
    own = {e.name: e for e in library(declared)}["rolling_resistance"]
    assert library_part_notes([(own, 0.19)], declared) == []
    assert library_part_notes([(by["soil_friction"], 0.2)], plain) == []
    cohesion = library_part_notes([(by["cohesion"], 1.2e6)], plain)
    assert len(cohesion) == 1 and "'sjkr_reduce_off'" in cohesion[0] and "sjkr," in cohesion[0], cohesion
    rate = library_part_notes([(by["rate"], 1.3)], plain)  # its switch holds settings too (surface tension 0)
    assert len(rate) == 1 and "'liquid_bridge'" in rate[0], rate


@pytest.mark.parametrize("flag", [[], ["--common-offset"]])
def test_the_command_line_passes_the_common_offset_option_on(tmp_path, monkeypatch, flag):
    """`warpdem calibrate --common-offset` reaches calibrate(common_offset=True); without it, False (the default:
    measured worse on the CI blade's data, docs/calibration.md). calibrate itself is replaced: only the wiring."""
    from warpdem.calibration import loop
    from warpdem.cli import main

    seen = {}

    def fake(*args, **kwargs):
        seen.update(kwargs)
        raise loop.CalibrationError("stop here")

    monkeypatch.setattr(loop, "calibrate", fake)
    code = main(["calibrate", "--measured", str(tmp_path / "data.csv"), "--scene", str(tmp_path / "s.usda"), "-o",
                 str(tmp_path / "out"), *flag])
    assert code != 0 and seen["common_offset"] is bool(flag), seen


@pytest.mark.parametrize("levels", [None, "0", "2", "-1"])
def test_the_command_line_passes_the_combination_levels_on(tmp_path, monkeypatch, capsys, levels):
    """`warpdem calibrate --combination-levels N` reaches calibrate(combination_levels=N); without it calibrate's own
    default (loop.COMBINATION_LEVELS) holds; a negative N is refused, naming the option, before calibrate is called.
    calibrate itself is replaced: only the wiring."""
    from warpdem.calibration import loop
    from warpdem.cli import main

    seen = {}

    def fake(*args, **kwargs):
        seen.update(kwargs, called=True)
        raise loop.CalibrationError("stop here")

    monkeypatch.setattr(loop, "calibrate", fake)
    code = main(["calibrate", "--measured", str(tmp_path / "data.csv"), "--scene", str(tmp_path / "s.usda"), "-o",
                 str(tmp_path / "out"), *([] if levels is None else ["--combination-levels", levels])])
    assert code != 0
    if levels == "-1":
        assert "called" not in seen and "--combination-levels -1" in capsys.readouterr().err
    elif levels is None:
        assert seen["called"] and "combination_levels" not in seen, seen
    else:
        assert seen["combination_levels"] == int(levels), seen


def test_triaxial_measured_data_and_their_errors(tmp_path):
    """Triaxial tests as measured data: lab.confining_pressure in kPa converted to Pa, the triaxial measures
    quantities; refused before any run, each named: a row with a measure of the other test, a row of both stresses,
    a path of the other test, and (in calibrate) a prism narrower than 4 sphere diameters."""
    from warpdem.calibration.loop import CalibrationError, calibrate
    from warpdem.lab.conditions import LabConditionError, check_lab, prism_of
    from warpdem.scene.usd import load_scene

    scene = load_scene("scenes/lab_shear_ci.usda")
    path = _write(tmp_path / "tri.csv", [["lab.confining_pressure", "peak_deviator_stress", "youngs_modulus"],
                                         ["kPa", "kPa", "MPa"], ["18", "52.0", "3.6"], ["54", "183", "5.7"]])
    d = read_measured(path, scene)
    assert d.factors == ["lab.confining_pressure"] and d.quantities == ["peak_deviator_stress", "youngs_modulus"]
    assert d.conditions[1]["lab.confining_pressure"] == pytest.approx(54e3, rel=1e-12)
    assert d.values[1, 1] == pytest.approx(5.7e6, rel=1e-12)
    both = _write(tmp_path / "both.csv", [["lab.normal_stress", "lab.confining_pressure", "peak_deviator_stress"],
                                          ["kPa", "kPa", "kPa"], ["20", "", "50"], ["", "18", "52"]])
    with pytest.raises(MeasuredDataError) as e:  # a shear row with a triaxial measure
        read_measured(both, scene)
    assert "data row 1, columns peak_deviator_stress: not measures of the direct shear test" in str(e.value)
    assert "data row 2" not in str(e.value)
    wrong = _write(tmp_path / "wrong.csv", [["lab.confining_pressure", "shear_strength"], ["kPa", "kPa"],
                                            ["18", "52"]])
    with pytest.raises(MeasuredDataError, match="shear_strength: not measures of the triaxial test"):
        read_measured(wrong, scene)
    with pytest.raises(MeasuredDataError, match="not both"):
        read_measured(_write(tmp_path / "two.csv", [["lab.normal_stress", "lab.confining_pressure", "shear_strength"],
                                                    ["kPa", "kPa", "kPa"], ["20", "18", "50"]]), scene)
    with pytest.raises(LabConditionError, match="lab.side: settings of the direct shear test"):
        check_lab({"lab.confining_pressure": 18e3, "lab.side": 0.08})
    sigma3, prism = prism_of({"lab.confining_pressure": 18e3, "lab.plane_strain": 1, "lab.axial_strain": 0.03})
    assert sigma3 == 18e3 and prism.plane_strain is True and prism.axial_strain == 0.03
    with pytest.raises(CalibrationError, match=r"data row 1 with --set lab.width: TriaxialPrism.width = 0.02 m"):
        calibrate(path, scene, tmp_path / "out", settings={"lab.width": 0.02}, effects="soil_friction")
    assert not (tmp_path / "out" / "cache").exists()  # nothing ran


def test_shear_data_report_the_mohr_coulomb_line_before_and_after(tmp_path, monkeypatch):
    """calibrate() on direct shear data with the lab runs replaced by an analytic soil, tau = c + sigma tan(phi) with
    phi = atan(friction) and c = 0, replicates differing by a small seed-dependent offset: data made at friction 0.7
    and c = 0 (the scene's friction 0.5, free). The report's Mohr-Coulomb summary is the straight line through the
    measured points (c 0, phi atan 0.7 = 34.99 deg, exactly) and through the model's before (atan 0.5 = 26.57 deg)
    and after (the fitted friction's), and mohr_coulomb.png is drawn."""
    import json

    from warpdem.calibration.loop import calibrate
    from warpdem.calibration.measured import QUANTITIES, measure_key
    from warpdem.lab import conditions
    from warpdem.scene.usd import load_scene

    def soil(s):
        seed_offset = 1 + 1e-3 * int(s.get("lab.seed", 1))
        tau = float(s["lab.normal_stress"]) * float(s.get("soil.friction", 0.5)) * seed_offset
        return {"status": "done", "wall_time": 0.1, **{measure_key(q): math.nan for q in QUANTITIES},
                "shear_strength": tau}

    monkeypatch.setattr(conditions, "run_lab_many", lambda scene, settings_list, **o: [soil(s) for s in settings_list])
    scene = load_scene("scenes/lab_shear_ci.usda")
    stresses = (20e3, 40e3, 60e3, 80e3)
    rows = [[repr(s), repr(0.7 * s), repr(0.01 * s)] for s in stresses]
    path = _write(tmp_path / "shear.csv", [["lab.normal_stress", "shear_strength", "shear_strength_sd"],
                                           ["Pa", "Pa", "Pa"]] + rows)
    calibrate(path, scene, tmp_path / "out", effects="rolling_resistance", free=("soil.friction",), replicates=2)
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    mc = report["mohr_coulomb"]
    assert mc["test"] == "shear" and mc["strength"] == "shear_strength"
    assert mc["measured"]["friction_angle [deg]"] == pytest.approx(math.degrees(math.atan(0.7)), abs=1e-9)
    assert mc["measured"]["cohesion [Pa]"] == pytest.approx(0.0, abs=1e-6)
    assert mc["before"]["friction_angle [deg]"] == pytest.approx(math.degrees(math.atan(0.5 * 1.0015)), abs=1e-6)
    friction = report["parameters"]["soil.friction"]["value"]
    assert mc["after"]["friction_angle [deg]"] == pytest.approx(math.degrees(math.atan(friction * 1.0015)), abs=1e-6)
    assert abs(mc["after"]["friction_angle_error [deg]"]) < 0.5 < abs(mc["before"]["friction_angle_error [deg]"])
    assert (tmp_path / "out" / "mohr_coulomb.png").stat().st_size > 1000


def test_shear_and_triaxial_rows_in_one_file_are_fitted_together(tmp_path, monkeypatch):
    """One data file of direct shear rows (shear_strength at lab.normal_stress) and triaxial rows (peak_deviator_stress
    at lab.confining_pressure), the other test's columns left empty, through calibrate() with the lab runs replaced by
    an analytic soil, linear in the friction f: tau = sigma f and the triaxial peak q = 4 f sigma_3 (a cohesionless
    soil: phi = atan f in the box, asin((N - 1) / (N + 1)) with N = 1 + 4 f in the prism), times (1 + 0.001 x the
    seed's last digit). Data at f = 0.7 on seed 101, the scene's 0.5 free: the free fit reaches f = 0.7 (within the
    seeds' 0.05 % offset) from both tests at once, nothing to add, and the report has the Mohr-Coulomb summary of
    each test (table and plot). (A response curved in f: the next test.)"""
    import json

    from warpdem.calibration.loop import calibrate
    from warpdem.calibration.measured import QUANTITIES, measure_key
    from warpdem.lab import conditions
    from warpdem.scene.usd import load_scene

    def soil(s):
        f, offset = float(s.get("soil.friction", 0.5)), 1 + 1e-3 * (int(s.get("lab.seed", 1)) % 10)
        out = {"status": "done", "wall_time": 0.1, **{measure_key(q): math.nan for q in QUANTITIES}}
        if "lab.normal_stress" in s:
            out["shear_strength"] = float(s["lab.normal_stress"]) * f * offset
        else:  # N = sigma_1 / sigma_3 = 1 + 4 f
            out["peak_deviator_stress"] = 4.0 * f * float(s["lab.confining_pressure"]) * offset
        return out

    monkeypatch.setattr(conditions, "run_lab_many", lambda scene, settings_list, **o: [soil(s) for s in settings_list])
    rows = [[repr(s), "", repr(v), repr(0.01 * v), "", ""] for s in (20e3, 40e3, 80e3)
            for v in [soil({"soil.friction": 0.7, "lab.normal_stress": s, "lab.seed": 101})["shear_strength"]]]
    rows += [["", repr(s), "", "", repr(v), repr(0.01 * v)] for s in (18e3, 54e3, 91e3) for v in
             [soil({"soil.friction": 0.7, "lab.confining_pressure": s, "lab.seed": 101})["peak_deviator_stress"]]]
    path = _write(tmp_path / "both.csv", [["lab.normal_stress", "lab.confining_pressure", "shear_strength",
                                           "shear_strength_sd", "peak_deviator_stress", "peak_deviator_stress_sd"],
                                          ["Pa"] * 6] + rows)
    calibrate(path, load_scene("scenes/lab_shear_ci.usda"), tmp_path / "out", effects="rolling_resistance",
              free=("soil.friction",), replicates=2)
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["verdict"] == "nothing_to_add", report["verdict"]
    assert report["parameters"]["soil.friction"]["value"] == pytest.approx(0.7, rel=2e-3)
    assert [m["test"] for m in report["mohr_coulomb_tests"]] == ["shear", "triaxial"]
    assert report["mohr_coulomb"]["test"] == "shear"
    phi = {"shear": math.degrees(math.atan(0.7)), "triaxial": math.degrees(math.asin(2.8 / 4.8))}  # 34.99, 35.69
    for mc in report["mohr_coulomb_tests"]:
        assert mc["measured"]["friction_angle [deg]"] == pytest.approx(phi[mc["test"]], abs=0.05)
        assert abs(mc["after"]["friction_angle_error [deg]"]) < 0.1 < abs(mc["before"]["friction_angle_error [deg]"])
    text = (tmp_path / "out" / "report.md").read_text()
    assert "lab data: direct shear tests" in text and "lab data: triaxial tests" in text
    from warpdem.calibration.synthetic import write_measured  # the same data written and read back, cell for cell

    data = read_measured(path, load_scene("scenes/lab_shear_ci.usda"))
    again = read_measured(write_measured(tmp_path / "again.csv", data), load_scene("scenes/lab_shear_ci.usda"))
    assert again.conditions == data.conditions and np.array_equal(np.isnan(again.values), np.isnan(data.values))
    assert np.allclose(again.values[~np.isnan(data.values)], data.values[~np.isnan(data.values)], rtol=1e-15)
    for name in ("mohr_coulomb.png", "mohr_coulomb_triaxial.png", "residual_vs_factors.png"):
        assert (tmp_path / "out" / name).stat().st_size > 1000


def test_a_free_parameter_whose_response_curves_is_iterated_to_the_data(tmp_path, monkeypatch):
    """The free parameters' fit is iterated where their response curves (2026-12-25: one linearised step and a half
    step ended 1.5 % off, `unexplained`). Triaxial rows with the lab runs replaced by an analytic cohesionless soil
    whose peak follows the Mohr-Coulomb envelope, q = sigma_3 (N - 1), N = (1 + sin phi) / (1 - sin phi), phi =
    atan f (curved in f: dq/df at f = 0.7 is 1.9 x that at 0.5), times (1 + 0.001 x the seed's last digit); data at
    f = 0.7 on seed 101 with 1 % uncertainties, the scene's 0.5 free, the one candidate (rolling resistance) without
    effect on it. The reference is the generating f itself: the fit reaches it within the seeds' offset (0.05 % of
    q: under 0.1 % of f), chi2 within the noise, nothing to add, its interval the analytic standard error of f;
    the iterations are reported, and the measured c (zero but for round-off) gets no relative error."""
    import json

    from warpdem.calibration.loop import calibrate
    from warpdem.calibration.measured import QUANTITIES, measure_key
    from warpdem.lab import conditions
    from warpdem.scene.usd import load_scene

    def soil(s):
        f, offset = float(s.get("soil.friction", 0.5)), 1 + 1e-3 * (int(s.get("lab.seed", 1)) % 10)
        sin_phi = math.sin(math.atan(f))
        q = float(s["lab.confining_pressure"]) * ((1 + sin_phi) / (1 - sin_phi) - 1)
        return {"status": "done", "wall_time": 0.1, **{measure_key(q_): math.nan for q_ in QUANTITIES},
                "peak_deviator_stress": q * offset}

    monkeypatch.setattr(conditions, "run_lab_many", lambda scene, settings_list, **o: [soil(s) for s in settings_list])
    stresses = (18e3, 36e3, 54e3, 72e3, 91e3)
    made = [soil({"soil.friction": 0.7, "lab.confining_pressure": s, "lab.seed": 101}) for s in stresses]
    rows = [[repr(s), repr(m["peak_deviator_stress"]), repr(0.01 * m["peak_deviator_stress"])]
            for s, m in zip(stresses, made)]
    path = _write(tmp_path / "triaxial.csv", [["lab.confining_pressure", "peak_deviator_stress",
                                               "peak_deviator_stress_sd"], ["Pa"] * 3] + rows)
    calibrate(path, load_scene("scenes/lab_shear_ci.usda"), tmp_path / "out", effects="rolling_resistance",
              free=("soil.friction",), replicates=2)
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["parameters"]["soil.friction"]["value"] == pytest.approx(0.7, rel=1e-3), report["notes"]
    assert report["verdict"] == "nothing_to_add", (report["verdict"], report["notes"])
    after = report["after"]["peak_deviator_stress"]
    assert chi2_sf(after["chi2_per_dof"] * (len(stresses) - 1), len(stresses) - 1) >= 0.01, after
    assert any("Gauss-Newton iteration: 3 step(s)" in n for n in report["notes"]), report["notes"]
    # its 68 % interval against the analytic standard error of f from five points of 1 % (the replicates' 0.05 %
    # offsets add nothing that counts): 1 / sd_f^2 = sum_i (d ln q / d f / 0.01)^2, d ln q / d f = N'(f) / (N - 1);
    # within 15 %: the interval is linearised with the iteration's Jacobian, here the secant of the first step
    # (0.5 -> 0.72; the later steps were shorter than half the finite-difference step), 10 % below the slope at 0.7
    n_of = lambda f: (1 + math.sin(math.atan(f))) / (1 - math.sin(math.atan(f)))  # noqa: E731
    dlnq = (n_of(0.7 + 1e-6) - n_of(0.7 - 1e-6)) / 2e-6 / (n_of(0.7) - 1)
    sd_f = 0.01 / (math.sqrt(len(stresses)) * dlnq)
    low, high = report["parameters"]["soil.friction"]["interval"]
    assert low < 0.7 < high and 0.5 * (high - low) == pytest.approx(sd_f, rel=0.15), (low, high, sd_f)
    # a cohesionless soil's c is round-off (1e-11 Pa): no relative error of it, and no note that c is missed
    assert report["mohr_coulomb"]["after"]["cohesion_error [-]"] is None, report["mohr_coulomb"]  # NaN in JSON
    assert not any("Mohr-Coulomb line" in n for n in report["notes"]), report["notes"]


def test_free_parameters_covariance_is_the_least_squares_one_and_infinite_where_unconstrained():
    """_Problem.free_covariance against the normal equations of a straight-line fit (4 points of sd 0.1, the
    design [[1, 1], [2, 1], [3, 1], [4, 1]]: (XᵀX)⁻¹ = [[0.002, -0.005], [-0.005, 0.015]] exactly), and a free
    parameter the data do not feel (a zero column) gets an infinite variance, not zero (the interval reported
    None), while the other keeps its own, 0.01 / (1 + 4 + 9 + 16)."""
    from types import SimpleNamespace

    from warpdem.calibration.loop import _Problem

    y = np.array([[1.0], [2.0], [3.0], [4.0]])
    data = SimpleNamespace(values=y, sd=np.full_like(y, 0.1), fitted=list(range(4)))
    jac = np.zeros((4, 1, 2))
    jac[:, 0, 0] = [1, 2, 3, 4]
    jac[:, 0, 1] = 1.0
    cov = _Problem(data, 2, jac).free_covariance(y, np.zeros_like(y))
    assert np.allclose(cov, [[0.002, -0.005], [-0.005, 0.015]], rtol=1e-9, atol=0)
    jac[:, 0, 1] = 0.0
    cov = _Problem(data, 2, jac).free_covariance(y, np.zeros_like(y))
    assert cov[0, 0] == pytest.approx(0.01 / 30, rel=1e-9) and cov[1, 1] == math.inf
