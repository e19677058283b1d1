"""Virtual laboratory (issue 14): the shear-box lid servo and the Mohr-Coulomb fit.

Independent references: the fit's estimate and standard errors against numpy's own weighted
polyfit covariance and the closed-form straight-line formulas (Draper & Smith, Applied
Regression Analysis, ch. 1: se(b1) = s / sqrt(Sxx), se(b0) = s sqrt(1/n + xbar^2 / Sxx));
the servo against its target force (acceptance 2: within 2 % during shearing, measured from
the lid's force history, the first 10 % of the shear rows excluded as start-up).

Acceptance 1 (c ~ 0 for a cohesionless bed, phi rising with friction, c > 0 with SJKR) takes
a dozen shear tests: tools/lab_shear_ci.py runs it and docs/lab.md records its numbers.
"""

import dataclasses
import math

import numpy as np
import pytest

from warpdem.lab import ShearBox, fit_mohr_coulomb
from warpdem.lab.servo import DrivenTool

from helpers import DEVICE


def test_mohr_coulomb_recovers_exact_line():
    """Points on tau = c + sigma tan(phi) give c and phi to round-off and zero standard errors."""
    c, phi = 12056.0, 39.0
    sigma = np.array([48.7e3, 54.1e3, 66.7e3, 79.4e3])
    fit = fit_mohr_coulomb(sigma, c + sigma * math.tan(math.radians(phi)))
    assert fit.cohesion == pytest.approx(c, rel=1e-9)
    assert fit.friction_angle == pytest.approx(phi, rel=1e-12)
    assert fit.cohesion_se == pytest.approx(0.0, abs=1e-6 * c)


def test_mohr_coulomb_standard_errors_are_textbook():
    """Noisy data: estimate and standard errors equal numpy's polyfit (cov='unscaled' scaled by the
    residual variance) and the closed-form straight-line formulas; se(phi) by the delta method."""
    rng = np.random.default_rng(3)
    sigma = np.linspace(20e3, 100e3, 7)
    tau = 5e3 + 0.7 * sigma + rng.normal(0.0, 800.0, sigma.size)
    fit = fit_mohr_coulomb(sigma, tau)
    n = sigma.size
    b, cov = np.polyfit(sigma, tau, 1, cov="unscaled")
    resid = tau - np.polyval(b, sigma)
    s2 = resid @ resid / (n - 2)
    sxx = ((sigma - sigma.mean()) ** 2).sum()
    assert fit.slope == pytest.approx(b[0], rel=1e-10)
    assert fit.cohesion == pytest.approx(b[1], rel=1e-10)
    assert fit.cohesion_se == pytest.approx(math.sqrt(s2 * cov[1, 1]), rel=1e-9)
    assert fit.cohesion_se == pytest.approx(math.sqrt(s2 * (1 / n + sigma.mean() ** 2 / sxx)), rel=1e-9)
    se_slope = math.sqrt(s2 / sxx)
    assert math.sqrt(fit.covariance[1, 1]) == pytest.approx(se_slope, rel=1e-9)
    assert fit.friction_angle_se == pytest.approx(math.degrees(se_slope / (1 + b[0] ** 2)), rel=1e-9)


def test_mohr_coulomb_absolute_weights():
    """With given standard deviations the covariance is (X^T W X)^-1 (numpy polyfit w = 1/s, cov='unscaled')."""
    sigma = np.array([30e3, 50e3, 70e3])
    tau = np.array([20e3, 31e3, 44e3])
    sd = np.array([500.0, 1000.0, 2000.0])
    fit = fit_mohr_coulomb(sigma, tau, sigma=sd)
    b, cov = np.polyfit(sigma, tau, 1, w=1 / sd, cov="unscaled")
    assert fit.cohesion == pytest.approx(b[1], rel=1e-9)
    assert fit.cohesion_se == pytest.approx(math.sqrt(cov[1, 1]), rel=1e-9)
    with pytest.raises(ValueError, match="two different normal stresses"):
        fit_mohr_coulomb([1e3, 1e3], [1.0, 2.0])


@pytest.fixture(scope="module")
def lab_run(tmp_path_factory):
    """``warpdem lab shear scenes/lab_shear_ci.usda --normal-stress 30e3,50e3`` (two tests, about 30 s)."""
    from warpdem.cli import main

    out = tmp_path_factory.mktemp("lab")
    code = main(["lab", "shear", "scenes/lab_shear_ci.usda", "--normal-stress", "30e3,50e3", "-o", str(out),
                 "--device", DEVICE])
    assert code == 0
    return out


def _csv(path):
    import csv

    with open(path) as f:
        return list(csv.DictReader(f))


def test_servo_holds_normal_stress_while_shearing(lab_run):
    """Acceptance 2: the lid's normal stress (lid force history / area, curves.csv) stays within 2 %
    of the target (30 and 50 kPa) while the lower half shears the sample 3 mm; the first 10 % of
    the shear rows are excluded as the start-up."""
    rows = _csv(lab_run / "curves.csv")
    for target in (30e3, 50e3):
        mine = [r for r in rows if float(r["lab.normal_stress [Pa]"]) == target]
        assert len(mine) >= 30
        measured = np.array([float(r["normal_stress [Pa]"]) for r in mine])
        displacement = np.array([float(r["displacement [m]"]) for r in mine])
        assert ShearBox().displacement * 0.95 <= displacement[-1] <= 2.0 * ShearBox().displacement  # on while rising
        late = measured[int(math.ceil(0.1 * len(measured))):]
        assert np.abs(late / target - 1.0).max() < 0.02


def test_lab_outputs(lab_run):
    """lab.csv holds the columns the calibration loop reads; the fit and the plot are written."""
    rows = _csv(lab_run / "lab.csv")
    assert [float(r["lab.normal_stress [Pa]"]) for r in rows] == [30e3, 50e3]
    curves = _csv(lab_run / "curves.csv")
    for r in rows:
        # the sample resists the shear, within what spheres can: a plausibility check against a wrong sign or
        # unit, not a physics reference (a dense sample, 2.7 diameters a half: tau / sigma 0.8-1.02 measured)
        assert 0.1 < float(r["shear_strength [Pa]"]) / float(r["lab.normal_stress [Pa]"]) < math.tan(math.radians(60))
        mine = [c for c in curves if c["lab.normal_stress [Pa]"] == r["lab.normal_stress [Pa]"]]
        measured = np.array([float(c["normal_stress [Pa]"]) for c in mine])
        relative = measured / float(r["lab.normal_stress [Pa]"]) - 1.0
        start = int(math.ceil(0.1 * len(measured)))
        peak = int(np.argmax([float(c["shear_stress [Pa]"]) for c in mine]))
        # the curves' own: to the peak (the refusal's criterion), and over the whole shear
        assert float(r["servo_error [-]"]) == pytest.approx(np.abs(relative[start:peak + 1]).max(), rel=1e-4)
        assert float(r["servo_error_whole_test [-]"]) == pytest.approx(np.abs(relative[start:]).max(), rel=1e-4)
    fit = _csv(lab_run / "mohr_coulomb.csv")[0]
    assert set(fit) >= {"cohesion [Pa]", "cohesion_se [Pa]", "friction_angle [deg]", "friction_angle_se [deg]"}
    assert (lab_run / "curves.png").stat().st_size > 1000


def test_lab_bad_normal_stress(tmp_path, capsys):
    from warpdem.cli import main

    assert main(["lab", "shear", "scenes/lab_shear_ci.usda", "--normal-stress", "abc", "-o", str(tmp_path)]) == 2
    assert "--normal-stress" in capsys.readouterr().err


def test_a_driven_plate_drags_a_sphere_to_two_sevenths_of_its_speed():
    """The drive's velocity is the tool surface's velocity in the contact: a sphere resting on a plate that
    starts moving at V along +x slides (friction mu m g, forward), spins up and rolls without slipping from
    then on at (2/7) V (a solid sphere: m a = mu m g, I alpha = mu m g r, I = 2/5 m r^2; slipping stops when
    v + omega r = V, i.e. v = 2/7 V). Tolerance 2 % (the Hertz-Mindlin contact's tangential compliance and
    the normal oscillation left from the drop). With the plate's surface velocity left out (before
    2026-12-21) the sphere saw a plate at rest and stayed at 0."""
    from warpdem import ModelBuilder, Simulation
    from warpdem.lab.servo import StartDrive
    from warpdem.lab.shear_box import lid_mesh

    from helpers import material

    speed, r, dt = 0.1, 0.01, 1e-5
    b = ModelBuilder(gravity=(0.0, 0.0, -9.81))
    b.add_material(material("soil", friction=0.5))
    b.add_particle((0.5, 0.5, r * 0.999), r, "soil")  # resting on the plate at z = 0
    plate = DrivenTool("plate", *lid_mesh(1.0, 0.0), "soil", record_every=100,
                       drive=StartDrive(velocity=(speed, 0.0, 0.0), start_step=5000))
    sim = Simulation(b.finalize(DEVICE), dt=dt, interactions=[plate])
    sim.step(5000)  # 0.05 s: the sphere settles on the plate, which is at rest
    assert abs(sim.velocities()[0, 0]) < 1e-6
    mu_g = 0.5 * 9.81
    slip_time = speed / (3.5 * mu_g)  # v + omega r = a t + (5/2) a t = V
    sim.step(int(round(0.5 * slip_time / dt)))  # half-way through the slip: v = a t
    assert sim.velocities()[0, 0] == pytest.approx(mu_g * 0.5 * slip_time, rel=0.02)
    sim.step(int(round(3.0 * slip_time / dt)))  # well after: rolling without slipping
    assert sim.velocities()[0, 0] == pytest.approx(2.0 / 7.0 * speed, rel=0.02)
    assert plate.offset()[0] == pytest.approx(speed * sim.dt * (sim.state.step_count - 5000), rel=1e-3)


def test_batched_shear_tests_are_bitwise_each_test_alone():
    """Two tests (30 kPa on lattice seed 1, 50 kPa on seed 2) as batched worlds of one simulation (each phase:
    preparation at friction 0, then the shear) give, array for array, the histories of the tests run alone
    (warpdem.lab.shear_box.shear_tests; a short preparation and 0.5 mm of shear keep it quick). At 0.5 mm both
    are still rising, so both shear on (up to 1 mm): each ends at one of the checks, a quarter of the shear apart,
    where it levelled off or at the cap. The same without a preparation of its own (one simulation throughout, its
    settle steps not a whole number of history blocks): the shear ends at a check, not a row short of it."""
    import dataclasses

    from warpdem.lab import shear_tests
    from warpdem.lab.shear_box import shear_test
    from warpdem.scene.usd import load_scene

    scene = load_scene("scenes/lab_shear_ci.usda")  # (the suite runs from the project root, as the tests above)
    box = dataclasses.replace(ShearBox(), settle_time=0.05, displacement=0.0005)
    batch = shear_tests(scene, [30e3, 50e3], box, seeds=[1, 2], device=DEVICE)
    checks = box.displacement * (1.0 + 0.25 * np.arange(5))  # [m]: 0.5, 0.625, ..., 1 mm
    for result, (sigma, seed) in zip(batch, [(30e3, 1), (50e3, 2)]):
        alone = shear_test(scene, sigma, dataclasses.replace(box, seed=seed), device=DEVICE)
        assert result.normal_stress == sigma and result.particles == alone.particles and result.steps == alone.steps
        for name in ("time", "shear_stress", "lid_force", "lid_height", "displacement", "shearing"):
            assert np.array_equal(getattr(result, name), getattr(alone, name)), name
        assert np.array_equal(result.info["lower_force_x"], alone.info["lower_force_x"])
        sheared = float(result.displacement[result.shearing][-1])
        # (the drive's offset is float32: 5e-9 m off a check)
        assert sheared > box.displacement * 1.2 and np.min(np.abs(checks - sheared)) < 1e-3 * box.displacement
        assert sheared == pytest.approx(checks[-1], rel=1e-3) or not result.still_rising
    assert not np.array_equal(batch[0].shear_stress, batch[1].shear_stress)  # two different tests
    one = dataclasses.replace(box, prep_friction=None, settle_time=0.0501, max_displacement=box.displacement)
    single = shear_test(scene, 30e3, one, device=DEVICE)
    every = int(round((box.displacement / box.shear_speed / single.info["dt"]))) // box.samples
    assert round(0.0501 / single.info["dt"]) % every != 0
    row = box.shear_speed * single.info["dt"] * every  # one history row of shear [m]
    assert box.displacement <= single.displacement[single.shearing][-1] < box.displacement + row


def test_lab_runs_batch_what_can_share_a_simulation():
    """run_lab_many (the calibration loop's lab runs) puts the tests that differ only in normal stress and seed
    into one batch and keeps the others apart; every row is what run_lab gives for that test alone."""
    from warpdem.lab.conditions import _groups, run_lab, run_lab_many
    from warpdem.scene.usd import load_scene

    scene = load_scene("scenes/lab_shear_ci.usda")
    # a short schedule (plumbing, not physics): the servo has no time to hold, so its limit is lifted
    short = {"lab.settle_time": 0.05, "lab.displacement": 0.0005, "lab.servo_error_limit": 10.0}
    settings = [{**short, "lab.normal_stress": 30e3, "lab.seed": 1}, {**short, "soil.friction": 0.3, "lab.normal_stress": 30e3},
                {**short, "lab.normal_stress": 50e3, "lab.seed": 2}]
    assert _groups(settings, 16) == [[0, 2], [1]]
    assert _groups(settings, 1) == [[0], [2], [1]]
    rows = run_lab_many(scene, settings, device=DEVICE, batch=16)
    assert [r["status"] for r in rows] == ["done"] * 3, rows
    for k in (0, 1):
        alone = run_lab(scene, settings[k], device=DEVICE)
        assert rows[k]["shear_strength"] == alone["shear_strength"] and rows[k]["dilation"] == alone["dilation"]


def test_a_batch_whose_one_world_fails_is_made_again_without_it(monkeypatch):
    """A world's overlap or NaN stops its whole batch; the error names the world (engine: tests/test_worlds.py).
    On a GPU (a batch costs about what one test does) that test then runs alone (its row says why it failed) and
    the others again as one batch, up to (n - 1) // 2 times, then each alone; on the CPU (a batch costs in
    proportion to its tests) each alone at once. Stand-in batches: the order of the rows and the batches made are
    what is checked; batched == alone is checked above and in tests/test_worlds.py."""
    import warpdem.engine.guards as guards
    import warpdem.lab.conditions as conditions
    from warpdem.engine.guards import SimulationError

    made = []
    failing = set()

    def stand_in(scene, group, device="cpu", samples=None):
        made.append([s["lab.normal_stress"] for s in group])
        bad = [k for k, sigma in enumerate(made[-1]) if sigma in failing]
        if bad:
            failure = SimulationError("overlap of 0.533 radii (limit 0.5) at step 7", particle=3)
            failure.world = bad[0] if len(group) > 1 else None
            raise failure
        return [{"status": "done", "shear_strength": s["lab.normal_stress"] / 2} for s in group]

    monkeypatch.setattr(conditions, "run_lab_batch", stand_in)
    group = [{"lab.normal_stress": s} for s in (10e3, 20e3, 30e3, 40e3)]

    def run(device, bad):
        made.clear()
        failing.clear()
        failing.update(bad)
        return conditions._run_task((None, group, device, None))

    rows = run("cpu", {20e3})  # the CPU: each alone
    assert made == [[10e3, 20e3, 30e3, 40e3], [10e3], [20e3], [30e3], [40e3]]
    monkeypatch.setattr(guards, "runs_on_gpu", lambda device: True)
    rows = run("cuda:0", {20e3})  # a GPU: the failing test alone, the others as one batch
    assert made == [[10e3, 20e3, 30e3, 40e3], [10e3, 30e3, 40e3], [20e3]]
    assert [r["status"] for r in rows] == ["done", "failed", "done", "done"]
    assert [r.get("shear_strength") for r in rows] == [5e3, None, 15e3, 20e3]
    assert rows[1]["error"] == "SimulationError: overlap of 0.533 radii (limit 0.5) at step 7"
    rows = run("cuda:0", {20e3, 30e3})  # (4 - 1) // 2 = 1 isolation pays; the second failure: each alone
    assert made == [[10e3, 20e3, 30e3, 40e3], [10e3, 30e3, 40e3], [10e3], [30e3], [40e3], [20e3]]
    assert [r["status"] for r in rows] == ["done", "failed", "failed", "done"]


def test_a_prepared_sample_is_shared_by_tests_that_differ_in_friction_or_cohesion(tmp_path):
    """The preparation (fall and consolidation at friction 0, no rolling friction; with lab.prep_cohesion 0 no
    cohesion either) is the same for every tested friction and cohesion: one sample_key, so a calibration's
    evaluations prepare once; with the default prep_cohesion the cohesion is in the preparation and in its key,
    the friction still not. A batch sheared from the cached samples gives, row for row, the shear rows of the
    batch that prepared them (bitwise), and another friction from the same cache gives other peaks."""
    import dataclasses

    from warpdem.lab.sample import SampleCache, preparation_scene, sample_key
    from warpdem.lab.shear_box import shear_tests
    from warpdem.sweep.plan import scene_for
    from warpdem.scene.usd import load_scene

    scene = scene_for(load_scene("scenes/lab_shear_ci.usda"), {"contact.normal": "hertz"})
    box = dataclasses.replace(ShearBox(), settle_time=0.05, displacement=0.0005, max_displacement=0.0005,
                              prep_cohesion=False)  # no shear past 0.5 mm: the tests below compare row for row
    cohesive = scene_for(scene, {"soil.friction": 0.8, "contact.cohesion": "sjkr", "soil.cohesion_energy_density": 2e6})
    keys = {sample_key(preparation_scene(s, box), box, 30e3, DEVICE) for s in (scene, cohesive)}
    assert len(keys) == 1
    own = dataclasses.replace(box, prep_cohesion=True)
    with_cohesion = {sample_key(preparation_scene(s, own), own, 30e3, DEVICE)
                     for s in (cohesive, scene_for(cohesive, {"soil.friction": 0.3}))}
    assert len(with_cohesion) == 1 and with_cohesion.isdisjoint(
        {sample_key(preparation_scene(s, own), own, 30e3, DEVICE) for s in (scene,
         scene_for(cohesive, {"soil.cohesion_energy_density": 3e6}))})
    assert sample_key(preparation_scene(scene, box), box, 50e3, DEVICE) not in keys  # the stress is in the key
    cache = SampleCache(tmp_path / "samples")
    first = shear_tests(scene, [30e3, 50e3], box, seeds=[1, 2], device=DEVICE, samples_cache=cache)
    assert len(list((tmp_path / "samples").glob("*.npz"))) == 2
    again = shear_tests(scene, [30e3, 50e3], box, seeds=[1, 2], device=DEVICE, samples_cache=SampleCache(tmp_path / "samples"))
    for a, b in zip(first, again):
        n = len(b.time)  # the hold and the shear only: the preparation came from the files
        assert n < len(a.time) and b.shearing.any() and not b.shearing[0]
        for name in ("shear_stress", "lid_force", "lid_height", "displacement", "time", "shearing"):
            assert np.array_equal(getattr(a, name)[-n:], getattr(b, name)), name
    other = shear_tests(cohesive, [30e3, 50e3], box, seeds=[1, 2], device=DEVICE, samples_cache=cache)
    assert all(len(o.time) == len(b.time) for o, b in zip(other, again))
    assert not np.array_equal(other[0].shear_stress, again[0].shear_stress)


def test_a_test_whose_servo_did_not_hold_is_refused_with_the_reason():
    """No silent wrong answers: sheared after 0.02 s, while the lid is still coming down onto the sample, the
    normal stress is far from its target during the shear; the row is refused (status failed, the error names
    the servo error and lab.settle_time) instead of entering a Mohr-Coulomb fit as a test at that stress. The
    same test with its limit lifted is done and reports the same servo error (the measures are kept)."""
    from warpdem.lab.conditions import run_lab
    from warpdem.scene.usd import load_scene

    scene = load_scene("scenes/lab_shear_ci.usda")
    rushed = {"lab.settle_time": 0.02, "lab.hold_time": 0.0, "lab.displacement": 0.0005, "lab.normal_stress": 30e3}
    row = run_lab(scene, rushed, device=DEVICE)
    assert row["status"] == "failed" and row["servo_error"] > 0.05
    assert "servo" in row["error"] and "lab.settle_time" in row["error"]
    lifted = run_lab(scene, {**rushed, "lab.servo_error_limit": 10.0}, device=DEVICE)
    assert lifted["status"] == "done" and lifted["servo_error"] == row["servo_error"]


def test_the_servo_error_that_refuses_a_test_is_the_one_up_to_its_peak():
    """A slip after the peak that the servo follows a row late (seed 000's shear data, 66.7 kPa at friction 0.66: the
    last row of 40, 2.9 mm after the peak, 10.7 % off, every row before within 1.2 %) does not change the strength
    measured at the peak: the refusal's error is the one up to the peak row, the whole test's is kept beside it
    (analytic rows, no simulation; the reference is the construction)."""
    from warpdem.lab.shear_box import ShearResult

    d = np.linspace(0.0, 0.005, 41)
    area, sigma = 0.0016, 66.7e3
    tau = 70e3 * np.exp(-((d - 0.002) / 0.0015) ** 2)  # peak at 2 mm
    relative = np.full_like(d, 0.01)
    relative[-1] = -0.107  # the last row: after the peak
    result = ShearResult(normal_stress=sigma, area=area, time=d / 0.02, displacement=d, shear_stress=tau,
                         lid_force=sigma * area * (1.0 + relative), lid_height=np.full_like(d, 0.03),
                         shearing=np.ones_like(d, dtype=bool), particles=1, steps=1, wall_seconds=0.0)
    assert result.peak_normal_stress_error() == pytest.approx(0.01, rel=1e-9)
    assert result.normal_stress_error() == pytest.approx(0.107, rel=1e-9)
    before = relative.copy()
    before[16] = -0.107  # the same excursion before the peak (row 16 = 2 mm): refused
    early = ShearResult(normal_stress=sigma, area=area, time=d / 0.02, displacement=d, shear_stress=tau,
                        lid_force=sigma * area * (1.0 + before), lid_height=np.full_like(d, 0.03),
                        shearing=np.ones_like(d, dtype=bool), particles=1, steps=1, wall_seconds=0.0)
    assert early.peak_normal_stress_error() == pytest.approx(0.107, rel=1e-9)


def _analytic_shear(d, tau, sigma=30e3, side=0.04):
    """A ShearResult of the shear curve tau(d) [Pa, m] at 0.02 m/s, the servo exact, every row shearing."""
    from warpdem.lab.shear_box import ShearResult

    return ShearResult(normal_stress=sigma, area=side ** 2, time=d / 0.02, displacement=d, shear_stress=tau,
                       lid_force=np.full_like(d, sigma * side ** 2), lid_height=np.full_like(d, 0.03),
                       shearing=np.ones_like(d, dtype=bool), particles=1, steps=1, wall_seconds=0.0)


def test_a_peak_at_the_end_of_the_shear_is_called_so():
    """ShearResult.peak_at_end: a shear stress still rising when the test ends (largest at its last row) is no
    peak; one that peaks at half the displacement and softens is (analytic curves, no simulation)."""
    d = np.linspace(0.0, 0.003, 61)
    rising = _analytic_shear(d, 20e3 * (1.0 - np.exp(-d / 0.002)))
    softening = _analytic_shear(d, 20e3 * (d / 0.0015) * np.exp(1.0 - d / 0.0015))
    assert rising.peak_at_end and rising.peak_displacement == pytest.approx(0.003)
    assert not softening.peak_at_end and softening.peak_displacement == pytest.approx(0.0015)


def test_a_shear_stress_still_rising_is_told_from_one_that_levelled_off():
    """ShearResult.still_rising (the criterion that makes a test shear on): a saturating curve still 1 % below its
    asymptote's climb over its last tenth is rising; one that peaks and softens, and a plateau scattering by
    +-3 % about its level (seeded noise), are not (analytic curves, no simulation)."""
    d = np.linspace(0.0, 0.006, 41)

    def result(tau):
        return _analytic_shear(d, tau)

    saturating = 20e3 * (1.0 - np.exp(-d / 0.0025))  # rises 2.5 % of its asymptote over the last 0.6 mm
    assert result(saturating).still_rising
    assert not result(20e3 * (d / 0.002) * np.exp(1.0 - d / 0.002)).still_rising
    rng = np.random.default_rng(7)
    plateau = np.minimum(d / 0.002, 1.0) * 20e3 * (1.0 + 0.03 * rng.uniform(-1.0, 1.0, d.size))
    assert not result(plateau).still_rising


def test_a_shear_still_rising_goes_on_until_it_levels_off():
    """_shear_on stops each test at the first check (every quarter of the shear past lab.displacement) where it is
    no longer rising, and one that never levels off at lab.max_displacement (default twice the displacement; the last
    step shortened to end there); the rows it drops are those recorded after each test's own stop, whatever the
    others in the batch do (a stand-in simulation whose tests stop rising after 0, 7,000 and never steps of shear:
    5,000 steps the shear, 125 a history row, checks at 5,000, 6,250, 7,500, 8,750 and 10,000 steps)."""
    from types import SimpleNamespace

    from warpdem.lab.shear_box import _shear_on

    class Counter:
        dt = 1e-5
        steps = 0

        def step(self, n):
            self.steps += n

    box = ShearBox(displacement=0.001, shear_speed=0.02)  # 5,000 steps at dt 1e-5 s
    plan = dict(shear_steps=5000, record_every=125)
    rising_below = [0, 7000, 10 ** 9]

    def run(limits, box=box):
        sim = Counter()
        def results():
            return [SimpleNamespace(still_rising=5000 + sim.steps < r) for r in limits]

        drop, _ = _shear_on(sim, box, plan, results)
        return drop, sim.steps

    assert run(rising_below) == ([40, 20, 0], 5000)  # stops at 5,000, 7,500 and the cap 10,000 steps
    assert run(rising_below[:2]) == ([20, 0], 2500)  # alone or beside others: the same stops
    assert run(rising_below[1:2]) == ([0], 2500) and run(rising_below[:1]) == ([0], 0)
    assert run(rising_below, dataclasses.replace(box, max_displacement=0.001)) == ([0, 0, 0], 0)
    # a cap 1.2 x the displacement: one step of 1,000 (not a quarter), the rising tests stopped at the cap
    assert run(rising_below, dataclasses.replace(box, max_displacement=0.0012)) == ([8, 0, 0], 1000)


def test_a_longest_shear_below_the_shear_and_a_non_boolean_prep_cohesion_are_refused():
    """lab.max_displacement below lab.displacement, and lab.prep_cohesion other than 0 or 1, are refused by name
    before anything runs; 0 and 1 set the field."""
    from warpdem.lab.conditions import LabConditionError, box_of

    with pytest.raises(LabConditionError, match="lab.max_displacement 0.002 m is below lab.displacement 0.003 m"):
        box_of({"lab.normal_stress": 30e3, "lab.displacement": 0.003, "lab.max_displacement": 0.002})
    with pytest.raises(LabConditionError, match="lab.prep_cohesion = 0.5: must be 0 or 1"):
        box_of({"lab.normal_stress": 30e3, "lab.prep_cohesion": 0.5})
    assert box_of({"lab.normal_stress": 30e3, "lab.prep_cohesion": 0})[1].prep_cohesion is False
    assert box_of({"lab.normal_stress": 30e3})[1].prep_cohesion is True


def test_rough_platens_drag_the_soil_and_the_walls_stay_frictionless():
    """lab.platen_friction: the shear box's lid and floor get a material of their own (PLATEN_MATERIAL) that is
    that rough against the soil while the walls keep ``wall_friction``. Reference: a sphere of the CI soil resting
    on a plate that starts moving at V slides with the plate's friction, a = mu g (half-way through the slip, as in
    the driven-plate test above; 2 %), on a platen of friction 0.7; on a wall-material plate (frictionless) it
    stays at rest."""
    from warpdem import Simulation
    from warpdem.lab.sample import BOX_MATERIAL, PLATEN_MATERIAL, sample_builder
    from warpdem.lab.servo import StartDrive
    from warpdem.lab.shear_box import lid_mesh
    from warpdem.scene.usd import load_scene

    scene = load_scene("scenes/lab_shear_ci.usda")
    r, speed, mu = 0.5 * (scene.bed.radius_min + scene.bed.radius_max), 0.1, 0.7
    g = abs(scene.run.gravity[2])
    weight = scene.soil.density * 4.0 / 3.0 * math.pi * r ** 3 * g
    z = r - weight / scene.soil.normal_stiffness  # at rest on the plate (the linear spring's static overlap)
    for material, expected in ((PLATEN_MATERIAL, mu * g), (BOX_MATERIAL, 0.0)):
        b = sample_builder(scene, np.array([[0.5, 0.5, z]]), np.array([r]), wall_friction=0.0, platen_friction=mu)
        plate = DrivenTool("plate", *lid_mesh(1.0, 0.0), material, record_every=100,
                           drive=StartDrive(velocity=(speed, 0.0, 0.0), start_step=2000))
        sim = Simulation(b.finalize(DEVICE), dt=scene.run.dt, contact=scene.contact, interactions=[plate])
        sim.step(2000)
        assert abs(sim.velocities()[0, 2]) < 1e-4  # resting
        slip_time = speed / (3.5 * mu * g)
        steps = int(round(0.5 * slip_time / sim.dt))
        sim.step(steps)
        v = sim.velocities()[0, 0]
        if expected:
            assert v == pytest.approx(expected * steps * sim.dt, rel=0.02), material
        else:
            assert abs(v) < 1e-6, material  # (float32 rounding: 6e-8 m/s against 0.014 on the platen)


def test_a_box_too_flat_for_its_platens_is_refused_before_it_runs():
    """A frictionless lid carries no shear: in a box wider than twice its height the upper half's wall alone holds
    the upper soil and phi comes out low (GPU series, docs/lab.md "The box's shape": 19.9 deg at 160 x 30 mm against
    32.3 with rough platens). Such a box is refused, naming the setting and the height that would do; rough
    platens allow 4 x."""
    import dataclasses

    from warpdem.lab.conditions import LabConditionError, box_of
    from warpdem.lab.shear_box import shape_problem

    assert shape_problem(ShearBox()) is None  # 40 x 30 mm
    flat = dataclasses.replace(ShearBox(), side=0.08)
    problem = shape_problem(flat)
    assert "lab.half_height >= 0.02" in problem and "lab.platen_friction" in problem, problem
    assert shape_problem(dataclasses.replace(flat, half_height=0.02)) is None
    assert shape_problem(dataclasses.replace(flat, platen_friction=1.0)) is None  # 2.67 x with rough platens
    assert "even with rough platens" in shape_problem(dataclasses.replace(flat, side=0.16, platen_friction=1.0))
    with pytest.raises(LabConditionError, match="lab.side 0.08 m is 2.67 x"):
        box_of({"lab.normal_stress": 4e4, "lab.side": 0.08})
    with pytest.raises(ValueError, match="lab.half_height"):
        from warpdem.lab import shear_tests
        from warpdem.scene.usd import load_scene

        shear_tests(load_scene("scenes/lab_shear_ci.usda"), [4e4], flat, device=DEVICE)
