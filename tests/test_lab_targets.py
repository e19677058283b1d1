"""Calibration of micro-parameters to macro targets (issue 14: ``warpdem lab calibrate --target``;
warpdem/lab/targets.py).

* The search on an analytic response (no DEM): phi and c of two free parameters through known,
  coupled, nonlinear functions (c ~ k^3 as SJKR's pull-off beside Hertz); the exact inverse is found by
  bisection here, independently; the search reaches every target within its tolerance in at most 8
  evaluations (tolerance 2 %) and its parameters lie within 5 % of the exact inverse.
* The first guess of the cohesion energy density against a numerical maximisation of k A(delta) -
  F_Hertz(delta) with the exact area (docs/effects/sjkr.md), spread over the contacts as Rumpf's formula:
  within 3 % (the guess's small-overlap area is 1.2 % off there).
* Refusals before any test: unknown targets, unknown free parameters, a cohesion freed beside the
  linear spring (SJKR holds no tension there).
* The command end to end on the CI shear box, shortened (two stresses, one seed, 0.5 mm of shear, two
  evaluations): the files, the DEM test count, the calibrated material loading as a material, and the same
  command run again taking every test from the folder (a search stopped half way goes on where it stopped).
* The start and its steps run as one set give the same evaluations along the same path as one by one.
* Evaluations drawn with noise about a known response: the result chosen by its smoothed errors misses the
  targets (on the noise-free response) less often than the luckiest single evaluation.
* The spread of an evaluation's c and phi over its samples: each seed's exact line recovered, the sd numpy's.
* Kept tests (warpdem.lab.kept): finished and servo-refused tests kept batch by batch, a lost worker's not.
"""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from warpdem.lab.targets import (FREE_PARAMETERS, Evaluation, TargetError, calibrate_targets, first_cohesion_guess,
                                 parse_targets, sample_spread, search_targets)
from warpdem.scene.usd import load_scene

ROOT = Path(__file__).resolve().parents[1]
LAB_SCENE = ROOT / "scenes" / "lab_shear_ci.usda"


def _response(mu: float, k: float) -> dict:
    """An analytic stand-in for the shear box: phi [deg] from friction and (a little) cohesion, c [Pa]
    growing as k^3 and (a little) with friction."""
    phi = math.degrees(math.atan(0.35 + 0.6 * mu + 0.01 * k / 1e6))
    c = 450.0 * (k / 1e6) ** 3 * (1.0 + 0.3 * mu)
    return {"phi": phi, "c": c}


def _exact_inverse(targets):
    """(mu, k) of the targets by nested bisection (phi is monotonic in mu, c in k)."""
    def mu_of(k):
        lo, hi = 0.0, 2.0
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _response(mid, k)["phi"] < targets["phi"] else (lo, mid)
        return 0.5 * (lo + hi)
    lo, hi = 1e5, 1e8
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if _response(mu_of(mid), mid)["c"] < targets["c"] else (lo, mid)
    k = math.sqrt(lo * hi)
    return mu_of(k), k


def _exact_evaluation(params, purpose, response, targets):
    """An Evaluation of ``response(friction, k)`` without noise (standard errors 0)."""
    values = response(params["soil.friction"], params["soil.cohesion_energy_density"])
    errors = {k: (values[k] - t) / t for k, t in targets.items()}
    return Evaluation(parameters=params, values=values, standard_errors={"c": 0.0, "phi": 0.0}, errors=errors,
                      tests=[], wall_s=0.0, purpose=purpose)


def test_the_search_reaches_analytic_targets_and_their_exact_inverse():
    targets = {"c": 12056.0, "phi": 39.0}
    free = [FREE_PARAMETERS["soil.friction"], FREE_PARAMETERS["soil.cohesion_energy_density"]]

    def evaluate(params, purpose):
        return _exact_evaluation(params, purpose, _response, targets)

    evals, best, converged, notes = search_targets(evaluate, targets, free,
                                                   {"soil.friction": 0.5, "soil.cohesion_energy_density": 1.0e6},
                                                   tolerance=0.02, max_evaluations=8)
    assert converged, (notes, [(e.parameters, e.values) for e in evals])
    assert len(evals) <= 8
    final = evals[best]
    for k, t in targets.items():
        assert abs(final.values[k] - t) <= 0.02 * t
    mu, k = _exact_inverse(targets)
    assert final.parameters["soil.friction"] == pytest.approx(mu, rel=0.05)
    assert final.parameters["soil.cohesion_energy_density"] == pytest.approx(k, rel=0.05)
    assert evals[0].purpose == "start" and [e.purpose for e in evals[1:3]] == [
        "step along soil.friction", "step along soil.cohesion_energy_density"]

    # the start and its steps as one set (evaluate_many): the same evaluations along the same path
    sets = []

    def evaluate_many(points):
        sets.append([purpose for _, purpose in points])
        return [evaluate(params, purpose) for params, purpose in points]

    again, best_again, converged_again, _ = search_targets(
        evaluate, targets, free, {"soil.friction": 0.5, "soil.cohesion_energy_density": 1.0e6}, tolerance=0.02,
        max_evaluations=8, evaluate_many=evaluate_many)
    assert sets == [["start", "step along soil.friction", "step along soil.cohesion_energy_density"]]
    assert (best_again, converged_again) == (best, converged)
    assert [(e.purpose, e.parameters) for e in again] == [(e.purpose, e.parameters) for e in evals]
    # a start that meets the targets: the first set is all run, and the result is the best of it, within them
    at_inverse, best_at, converged_at, _ = search_targets(
        evaluate, targets, free, {"soil.friction": mu, "soil.cohesion_energy_density": k}, tolerance=0.02,
        max_evaluations=8, evaluate_many=evaluate_many)
    assert converged_at and len(at_inverse) == 3 and at_inverse[best_at].worst <= 0.02


def test_a_search_pinned_at_a_bound_says_the_targets_may_be_out_of_reach():
    """A response whose phi cannot reach the target within soil.friction's bounds (phi = atan(0.2 + 0.35 mu), at
    most 35.9 deg at the bound 1.5; target 39 deg): the search ends at the bound, not converged, and its notes name
    the parameter, the bound and a way out (measured so on the 80 mm box, H100 2026-12-24: docs/lab.md)."""
    targets = {"c": 12056.0, "phi": 39.0}
    free = [FREE_PARAMETERS["soil.friction"], FREE_PARAMETERS["soil.cohesion_energy_density"]]

    def capped(mu, k):
        return {"phi": math.degrees(math.atan(0.2 + 0.35 * mu)), "c": 450.0 * (k / 1e6) ** 3}

    def evaluate(params, purpose):
        return _exact_evaluation(params, purpose, capped, targets)

    evals, best, converged, notes = search_targets(evaluate, targets, free,
                                                   {"soil.friction": 0.5, "soil.cohesion_energy_density": 1.0e6},
                                                   tolerance=0.02, max_evaluations=8)
    assert not converged and evals[-1].parameters["soil.friction"] == pytest.approx(1.5)
    assert any("soil.friction is at its upper bound 1.5 " in n and "out of this contact law's reach" in n
               for n in notes)


def test_the_local_model_misfit_tells_a_curved_response_from_noise():
    """_model_misfit: evaluations on an exactly linear response fit with chi2 ~ 0; on a quadratic one with small
    standard errors far beyond the 99 % quantile of chi2, which is the chi-square table's (11.345 at 3 degrees of
    freedom, 16.812 at 6, 23.209 at 10: Abramowitz & Stegun table 26.8) within 1 %."""
    from warpdem.lab.targets import _chi2_quantile_99, _model_misfit

    for dof, table in ((3, 11.345), (6, 16.812), (10, 23.209)):
        assert _chi2_quantile_99(dof) == pytest.approx(table, rel=0.01)
    steps = np.array([0.3, math.log(2.0)])
    us = [np.array(u) for u in ((0.5, 14.9), (0.8, 14.9), (0.5, 15.6), (0.8, 15.3), (1.1, 15.1), (0.9, 15.8))]
    se = np.array([0.05, 0.05])
    linear = [(u, np.array([0.2 * u[0] - 0.1, 0.5 * (u[1] - 15.0)]), se) for u in us]
    chi2, q = _model_misfit(linear, us[1], steps, 2)
    assert chi2 == pytest.approx(0.0, abs=1e-12) and q == pytest.approx(16.812, rel=0.01)
    curved = [(u, np.array([5.0 * (u[0] - 0.8) ** 2, 0.5 * (u[1] - 15.0)]), se) for u in us]
    assert _model_misfit(curved, us[1], steps, 2)[0] > 4 * q


def test_the_result_smoothed_over_nearby_evaluations_misses_the_targets_less_than_the_luckiest_draw():
    """Evaluations drawn about a known response with the 80 mm box's sampling errors (2 seeds: c se 2.5 kPa, phi
    se 1.5 deg): over 200 searches, the result chosen by its errors smoothed over its nearest evaluations ends
    within 10 % of both targets (judged on the noise-free response) more often than the evaluation of the
    smallest errors of its own, and its median true error is smaller. Measured with tools/lab_search_noise.py
    (400 trials): 0.495 against 0.42 within 10 %, median 10.3 % against 12.4 %; here at least 0.03 better."""
    sys.path.insert(0, str(ROOT / "tools"))
    from lab_search_noise import trial  # the stand-in's response and one seeded search, judged on its truth

    true_errors = {b: [trial(seed, 2500.0, 1.5, b, 8, 0.05)[0] for seed in range(200)] for b in (False, True)}
    own, smooth = (np.array(true_errors[b]) for b in (False, True))
    assert np.mean(smooth <= 0.10) >= np.mean(own <= 0.10) + 0.03, (np.mean(smooth <= 0.10), np.mean(own <= 0.10))
    assert np.median(smooth) < np.median(own)


def test_the_spread_over_an_evaluations_samples_is_that_of_each_seeds_own_line():
    """Each seed's peaks lie exactly on its own line tau = c_k + sigma tan(phi_k): the per-seed fits return those
    lines, and the spread is their sample sd (numpy) over the seeds, divided by sqrt(seeds) for the evaluation's."""
    lines = {1: (9000.0, 36.0), 2: (12500.0, 39.5), 3: (15000.0, 41.0)}
    tests = [{"lab.seed": k, "lab.normal_stress": s, "status": "done",
              "shear_strength": c + s * math.tan(math.radians(phi))}
             for k, (c, phi) in lines.items() for s in (20e3, 40e3, 60e3, 80e3)]
    tests.append({"lab.seed": 3, "lab.normal_stress": 50e3, "status": "failed", "shear_strength": 0.0})  # left out
    ev = Evaluation(parameters={}, values={}, standard_errors={}, errors={}, tests=tests, wall_s=0.0)
    spread = sample_spread(ev)
    c = np.array([v[0] for v in lines.values()])
    phi = np.array([v[1] for v in lines.values()])
    assert spread["seeds"] == [1, 2, 3]
    assert spread["c_per_seed"] == pytest.approx(c.tolist(), rel=1e-9)
    assert spread["phi_per_seed"] == pytest.approx(phi.tolist(), rel=1e-9)
    assert spread["c_from_samples"] == pytest.approx(c.std(ddof=1) / math.sqrt(3), rel=1e-9)
    assert spread["phi_sd"] == pytest.approx(phi.std(ddof=1), rel=1e-9)
    one_seed = Evaluation(parameters={}, values={}, standard_errors={}, errors={}, tests=tests[:4], wall_s=0.0)
    assert sample_spread(one_seed) is None


def test_kept_tests_are_kept_as_each_batch_finishes_and_only_finished_or_refused_ones(tmp_path, monkeypatch):
    """warpdem.lab.kept.LabRowCache against a stand-in for run_lab_many: a finished test and one the servo refused
    are kept, one whose worker died is not (it runs again); a batch is kept as it finishes, before a later one
    fails; an unreadable kept file counts as not kept."""
    import warpdem.lab.kept as kept

    calls = []

    def fake_run_lab_many(scene, settings_list, *, device, on_rows=None, **options):
        calls.append([s["lab.seed"] for s in settings_list])
        rows = []
        for s in settings_list:
            seed = s["lab.seed"]
            rows.append({"status": "done", "shear_strength": 1000.0 * seed} if seed != 3 and seed != 4 else
                        {"status": "failed", "error": "servo: off its target" if seed == 3 else
                         "the worker running it died: BrokenProcessPool"})
        half = len(rows) // 2
        on_rows(list(range(half)), rows[:half])  # the first batch finished ...
        if options.get("crash"):
            raise RuntimeError("the machine went away")  # ... and the second never does
        on_rows(list(range(half, len(rows))), rows[half:])
        return rows

    monkeypatch.setattr(kept, "run_lab_many", fake_run_lab_many)
    scene = load_scene(LAB_SCENE)
    cache = kept.LabRowCache(tmp_path / "tests", scene, "cpu")
    tests = [{"lab.normal_stress": 20e3, "lab.seed": k} for k in (1, 2, 3, 4)]
    rows = cache.rows(tests)
    assert [r["status"] for r in rows] == ["done", "done", "failed", "failed"] and cache.made == 4
    assert len(list((tmp_path / "tests").glob("*.json"))) == 3  # the lost worker's test is not kept
    again = cache.rows(tests)
    assert calls[-1] == [4] and again[:3] == rows[:3]  # only the lost worker's test ran again
    # a crash after the first batch: that batch is kept all the same
    more = [{"lab.normal_stress": 40e3, "lab.seed": k} for k in (5, 6, 7, 8)]
    with pytest.raises(RuntimeError):
        cache.rows(more, crash=True)
    assert sum(cache._load(cache.key(t)) is not None for t in more) == 2
    # a kept file cut short counts as not kept
    path = tmp_path / "tests" / f"{cache.key(tests[0])}.json"
    path.write_text(path.read_text()[:10])
    cache.rows(tests)
    assert calls[-1] == [1, 4]


def test_the_first_cohesion_guess_gives_the_tensile_strength_by_a_numerical_pull_off():
    scene = load_scene(LAB_SCENE)
    targets = {"c": 12056.0, "phi": 39.0}
    k = first_cohesion_guess(scene, targets)
    soil = scene.soil
    r = 0.5 * (scene.bed.radius_min + scene.bed.radius_max)
    e_star = soil.youngs_modulus / (2.0 * (1.0 - soil.poisson_ratio ** 2))
    delta = np.linspace(1e-12, 0.5 * r, 2_000_001)
    area = math.pi * delta * (4.0 * r - delta) * (2.0 * r - delta) ** 2 / (4.0 * (2.0 * r - delta) ** 2)  # equal spheres
    hertz = 4.0 / 3.0 * e_star * math.sqrt(0.5 * r) * delta ** 1.5
    pull_off = float(np.max(k * area - hertz))
    sigma_t = 0.6 * 6.0 * pull_off / (math.pi * (2.0 * r) ** 2)
    # the closed form takes the small-overlap area A = 2 pi R* delta; the exact area of two equal spheres is
    # pi r delta (1 - delta / 4 r), smaller by delta*/4r ~ 0.4 % at delta* ~ 1.5 % of r, and the k^3 law
    # triples that: 1.2 % here. Within 3 %.
    assert sigma_t == pytest.approx(targets["c"] / math.tan(math.radians(targets["phi"])), rel=0.03)


def test_bad_targets_and_free_parameters_are_refused_before_any_test():
    assert parse_targets("c=12056, phi=39") == {"c": 12056.0, "phi": 39.0}
    with pytest.raises(TargetError, match="unknown target 'E'"):
        parse_targets("c=1,E=5e6")
    with pytest.raises(TargetError, match="phi within"):
        parse_targets("phi=95")
    scene = load_scene(LAB_SCENE)
    with pytest.raises(TargetError, match="choose among"):
        calibrate_targets(scene, {"phi": 35.0}, "soil.density")
    with pytest.raises(TargetError, match="linear spring holds no tension.*contact.normal=hertz"):
        calibrate_targets(scene, {"c": 1e4, "phi": 35.0}, "soil.friction,soil.cohesion_energy_density")


def test_the_command_writes_its_report_and_a_material_a_scene_can_reference(tmp_path):
    from warpdem.cli import main

    out = tmp_path / "cal"
    argv = ["lab", "calibrate", str(LAB_SCENE), "--target", "phi=45", "--free", "soil.friction",
            "--normal-stress", "20e3,60e3", "--seeds", "1", "--verify-seeds", "", "--max-evaluations", "2",
            "--set", "lab.displacement=0.0005", "--set", "lab.settle_time=0.05", "--set", "lab.hold_time=0.01",
            "--set", "lab.servo_error_limit=10", "-o", str(out)]
    code = main(argv)
    report = json.loads((out / "targets.json").read_text())
    assert code == (0 if report["converged"] else 2)  # 2: not converged, said so
    assert report["runs"] == 4 and len(report["evaluations"]) == 2
    assert [e["purpose"] for e in report["evaluations"]] == ["start", "step along soil.friction"]
    first, second = report["evaluations"]
    assert second["parameters"]["soil.friction"] == pytest.approx(first["parameters"]["soil.friction"] + 0.3)
    for name in ("targets.md", "targets.png", "lab.csv", "calibrated_soil.usda"):
        assert (out / name).stat().st_size > 0
    from pxr import Usd

    stage = Usd.Stage.Open(str(out / "calibrated_soil.usda"))
    prim = stage.GetDefaultPrim()
    best = report["evaluations"][report["best"]]["parameters"]["soil.friction"]
    assert prim.GetAttribute("physics:dynamicFriction").Get() == pytest.approx(best, rel=1e-6)
    assert report["runs_made"] == 4 and len(list((out / "tests").glob("*.json"))) == 4
    assert report["sample_spread"]["final"] is None  # one seed: no spread to give

    # the same command again (as after a time limit): every test from the folder's kept tests, the same search
    code_again = main(argv)
    again = json.loads((out / "targets.json").read_text())
    assert code_again == code and again["runs"] == 4 and again["runs_made"] == 0
    assert [(e["parameters"], e["values"]) for e in again["evaluations"]] == [
        (e["parameters"], e["values"]) for e in report["evaluations"]]


def test_the_triaxial_prism_as_the_test_reaches_a_friction_angle(tmp_path, capsys):
    """`warpdem lab calibrate --test triaxial`: the search reads c and phi from the envelope of the prism's peak
    circles (CI soil, one seed, 18/54/91 kPa to 2 % of axial strain; about 26 deg at the scene's friction 0.5 and
    29-30 deg at 0.8 there, tests/test_calibration_triaxial.py) and reaches phi = 28 deg within its 5 % tolerance
    by varying soil.friction; the report names the test. A shear box's option with the triaxial test is refused."""
    from warpdem.cli import main

    out = tmp_path / "tri"
    argv = ["lab", "calibrate", str(LAB_SCENE), "--test", "triaxial", "--target", "phi=28", "--free", "soil.friction",
            "--seeds", "1", "--verify-seeds", "", "--max-evaluations", "5", "--set", "lab.axial_strain=0.02",
            "--workers", "0", "-o", str(out)]
    assert main(argv) == 0
    report = json.loads((out / "targets.json").read_text())
    final = report["evaluations"][report["best"]]
    assert report["converged"] and report["setup"]["test"] == "triaxial"
    assert abs(final["values"]["phi"] - 28.0) <= 0.05 * 28.0, final
    assert 0.5 < final["parameters"]["soil.friction"] < 1.0
    assert "Triaxial tests at sigma_3 = 18, 54, 91 kPa" in (out / "targets.md").read_text()
    assert main(["lab", "calibrate", str(LAB_SCENE), "--test", "triaxial", "--target", "phi=28", "--free",
                 "soil.friction", "--normal-stress", "20e3,40e3", "-o", str(tmp_path / "x")]) == 2
    assert "--normal-stress goes with the shear test" in capsys.readouterr().err
