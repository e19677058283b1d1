"""Virtual laboratory (issue 14): the triaxial test (warpdem.lab.triaxial, docs/lab.md "Triaxial test").

Independent references:

* the Mohr-Coulomb envelope of triaxial peaks: circles built tangent to a known line (the geometry of the Mohr
  diagram, not the fit's principal-stress formula) give back c and phi; the delta-method standard errors agree
  with the spread of the estimates over many noisy replicates (Monte Carlo);
* a simple-cubic lattice of equal frictionless spheres between the platens and walls: every column is springs in
  series, so E = n^2 K_col h_0 / w^2 with 1 / K_col = (m - 1) / k_ss + 2 / k_sw, and no lateral coupling (nu = 0);
* the CI soil at three confining pressures: the lateral walls' stresses (each wall's force history over its
  current area) against the target, the peak deviator against the confining pressure.
"""

import csv
import json
import math

import numpy as np
import pytest

from warpdem.lab.mohr_coulomb import fit_mohr_coulomb_triaxial
from warpdem.lab.triaxial import TriaxialError, TriaxialPrism, triaxial_measures, triaxial_tests
from warpdem.scene.usd import load_scene

from helpers import DEVICE

SCENE = "scenes/lab_shear_ci.usda"  # (the suite runs from the project root)


def _tangent_circles(c, phi_deg, sigma3):
    """sigma_1 of the Mohr circles through sigma_3 that touch tau = c + sigma tan(phi): the distance from the centre
    (s, 0) to the line, (s tan phi + c) cos phi, equals the radius t (solved for sigma_1 by bisection)."""
    phi = math.radians(phi_deg)
    out = []
    for s3 in sigma3:
        lo, hi = s3, 100.0 * s3 + 100.0 * c
        for _ in range(200):
            s1 = 0.5 * (lo + hi)
            gap = 0.5 * (s1 - s3) - (0.5 * (s1 + s3) * math.tan(phi) + c) * math.cos(phi)
            lo, hi = (s1, hi) if gap < 0 else (lo, s1)
        out.append(0.5 * (lo + hi))
    return np.array(out)


def test_triaxial_fit_recovers_the_envelope_of_tangent_circles():
    """Circles tangent to tau = 8 kPa + sigma tan(32 deg) at seed 000's confining pressures give c and phi back to
    1e-9 and zero standard errors; the fitted line touches every circle (centre-line distance = radius)."""
    c, phi = 8000.0, 32.0
    sigma3 = np.array([18e3, 54e3, 91e3])
    sigma1 = _tangent_circles(c, phi, sigma3)
    fit = fit_mohr_coulomb_triaxial(sigma3, sigma1)
    assert fit.cohesion == pytest.approx(c, rel=1e-9)
    assert fit.friction_angle == pytest.approx(phi, rel=1e-9)
    assert fit.cohesion_se == pytest.approx(0.0, abs=1e-6 * c)
    t, s = 0.5 * (sigma1 - sigma3), 0.5 * (sigma1 + sigma3)
    distance = (s * fit.slope + fit.cohesion) / math.sqrt(1.0 + fit.slope ** 2)
    assert distance == pytest.approx(t, rel=1e-9)


def test_triaxial_fit_standard_errors_match_the_replicate_spread():
    """sigma_1 with noise (sd 3 kPa) at 18, 54 and 91 kPa, twice each: over 4000 replicate data sets the standard
    deviation of the fitted c and phi equals the mean delta-method standard error within 8 % (the delta method is
    first order; the residual-variance estimate of 6 points makes each se scatter, not its mean: E[s] = 0.94 sigma
    for 4 degrees of freedom, hence the reference is the root mean square of the se)."""
    rng = np.random.default_rng(7)
    sigma3 = np.repeat([18e3, 54e3, 91e3], 2)
    exact = _tangent_circles(2000.0, 30.0, sigma3)
    phis, cs, se_phi, se_c = [], [], [], []
    for _ in range(4000):
        fit = fit_mohr_coulomb_triaxial(sigma3, exact + rng.normal(0.0, 3e3, sigma3.size))
        phis.append(fit.friction_angle)
        cs.append(fit.cohesion)
        se_phi.append(fit.friction_angle_se)
        se_c.append(fit.cohesion_se)
    assert np.std(phis) == pytest.approx(math.sqrt(np.mean(np.square(se_phi))), rel=0.08)
    assert np.std(cs) == pytest.approx(math.sqrt(np.mean(np.square(se_c))), rel=0.08)
    assert np.mean(phis) == pytest.approx(30.0, abs=0.1)
    with pytest.raises(ValueError, match="two different confining pressures"):
        fit_mohr_coulomb_triaxial([50e3, 50e3], [120e3, 130e3])
    with pytest.raises(ValueError, match="no friction angle"):
        fit_mohr_coulomb_triaxial([20e3, 60e3], [60e3, 90e3])  # N = 0.75: sigma_1 rising slower than sigma_3


def test_elastic_lattice_gives_series_spring_modulus_and_no_lateral_strain():
    """A simple-cubic lattice (5 x 5 x 10) of equal frictionless spheres (r = 2.75 mm, the CI soil's k = 2e5 N/m)
    touching the walls and platens, loaded at 5 mm/s under sigma_3 = 20 kPa: each column is m springs in series
    (m - 1 sphere-sphere contacts of k_ss, two sphere-platen contacts of k_sw, each the series stiffness of its
    bodies), so d sigma_1 / d eps_a = n^2 K_col h_0 / w^2 (w = 2 r n); the columns do not push on each other
    (normal springs only, all aligned), so the widths stay (nu = 0). Slopes fitted over eps_a 0.05-0.3 % (after
    the start-up wave: a column's transit is 0.5 ms, 0.05 % takes 5.5 ms). Tolerance 2 % on E, the fitted slope
    and triaxial_measures' secant (neglected: the rows' lateral compression, 0.1 % of w, the overlaps' 0.2 % of
    h_0; measured 0.3 %), |nu| < 0.01 (measured 0.003; the secant nu of triaxial_measures is not asserted here:
    the walls close onto the lattice in its first rows, a start-up a prepared sample does not have); the walls
    hold sigma_3 within 0.1 % from eps_a = 0.1 % on (their integral action settles by then)."""
    from warpdem.contact.materials import series_stiffness
    from warpdem.sweep.plan import scene_for

    scene = scene_for(load_scene(SCENE), {"soil.friction": 0.0})
    r, n, m, sigma3 = 0.00275, 5, 10, 20e3
    w, h = 2 * r * n, 2 * r * m
    k, j, i = np.meshgrid(np.arange(m), np.arange(n), np.arange(n), indexing="ij")
    positions = (np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1) + 0.5) * 2 * r
    count = len(positions)
    sample = dict(positions=positions, radii=np.full(count, r), velocities=np.zeros((count, 3)),
                  angular_velocities=np.zeros((count, 3)), faces=dict(x0=0.0, x1=w, y0=0.0, y1=w, bottom=0.0, top=h))
    prism = TriaxialPrism(width=w, height=h, axial_speed=0.005, axial_strain=0.003, samples=60)
    result, = triaxial_tests(scene, [sigma3], prism, samples=[sample], device=DEVICE)
    k_soil, k_wall = scene.soil.normal_stiffness, scene.wall_material.normal_stiffness
    k_column = 1.0 / ((m - 1) / series_stiffness(k_soil, k_soil) + 2.0 / series_stiffness(k_soil, k_wall))
    expected = n * n * k_column * h / (w * w)
    eps = result.axial_strain
    use = (eps >= 0.0005) & (eps <= 0.003)
    assert use.sum() >= 20
    modulus = np.polyfit(eps[use], result.axial_stress[use], 1)[0]
    assert modulus == pytest.approx(expected, rel=0.02)
    nu = -np.polyfit(eps[use], result.lateral_strain[use], 1)[0]
    assert abs(nu) < 0.01
    assert triaxial_measures(result)["youngs_modulus"] == pytest.approx(expected, rel=0.02)
    settled = eps >= 0.001
    assert np.abs(result.lateral_stress[settled] / sigma3 - 1.0).max() < 0.001


@pytest.fixture(scope="module")
def ci_series(tmp_path_factory):
    """``run_triaxial_series`` (what ``warpdem lab triaxial`` runs) on the CI soil at seed 000's confining pressures
    18, 54 and 91 kPa, one seed, to 3 % axial strain (three batched worlds; about 50 s on 2 CPU cores)."""
    from warpdem.lab.cli import run_triaxial_series

    out = tmp_path_factory.mktemp("triaxial")
    prism = TriaxialPrism(axial_strain=0.03)
    series = run_triaxial_series(load_scene(SCENE), [18e3, 54e3, 91e3], out, prism=prism, seeds=[1], device=DEVICE)
    return out, series


def test_confining_servo_holds_sigma3_on_every_wall(ci_series):
    """Each lateral wall's stress (its force history along its outward normal over its current area h w) stays
    within 2 % of sigma_3 during the axial loading after its first 10 % of rows (start-up), in every test; the
    result's confining_error is that largest deviation."""
    _, series = ci_series
    for r in series["results"]:
        rows = np.flatnonzero(r.shearing)
        late = rows[int(math.ceil(0.1 * len(rows))):]
        worst = np.abs(r.lateral_stress[late] / r.confining_pressure - 1.0).max()
        assert worst < 0.02, (r.confining_pressure, worst)
        assert r.confining_error() == pytest.approx(worst, rel=1e-12)


def test_peak_deviator_rises_with_confining_pressure(ci_series):
    """At the CI scale the peak deviator rises with sigma_3 (18 -> 54 -> 91 kPa), each step by more than 30 kPa:
    to 8 % axial strain the peaks of four samples (two seeds, two preparations) at one sigma_3 spread by up to
    33 kPa and the steps are 57-78 kPa (docs/lab.md, "Triaxial test"); here to 3 % only, before most 54 and 91 kPa
    peaks (at 2-5 %), which lowers them but keeps each step above 30 kPa. lab.csv holds the same peaks and the
    fit's files are written."""
    out, series = ci_series
    peaks = [m["peak_deviator_stress"] for m in series["measures"]]
    assert np.all(np.diff(peaks) > 30e3), peaks
    with open(out / "lab.csv") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["lab.confining_pressure [Pa]"]) for r in rows] == [18e3, 54e3, 91e3]
    assert [float(r["peak_deviator_stress [Pa]"]) for r in rows] == pytest.approx(peaks, rel=1e-8)
    fit = json.loads((out / "mohr_coulomb.json").read_text())["fit"]
    assert math.isfinite(fit["friction_angle [deg]"]) and (out / "mohr_coulomb.md").exists()
    assert (out / "curves.png").stat().st_size > 1000


def test_bad_triaxial_input_is_refused_with_its_name(tmp_path, capsys):
    """A confining pressure <= 0 and a prism narrower than 4 sphere diameters are refused before anything runs,
    by the API (TriaxialError naming the parameter) and by the CLI (exit 2, the option or field named)."""
    from warpdem.cli import main

    scene = load_scene(SCENE)
    with pytest.raises(TriaxialError, match="confining pressure -5000.0"):
        triaxial_tests(scene, [18e3, -5e3])
    with pytest.raises(TriaxialError, match=r"TriaxialPrism.width = 0.02 m is 3.3 sphere diameters"):
        triaxial_tests(scene, [18e3], TriaxialPrism(width=0.02))
    assert main(["lab", "triaxial", SCENE, "--confining=-5e3", "-o", str(tmp_path)]) == 2
    assert "--confining" in capsys.readouterr().err
    assert main(["lab", "triaxial", SCENE, "--confining", "18e3", "--width", "0.01", "-o", str(tmp_path)]) == 2
    assert "TriaxialPrism.width" in capsys.readouterr().err


def test_batched_triaxial_tests_are_bitwise_each_test_alone():
    """Two tests (18 kPa on lattice seed 1, 54 kPa on seed 2) as batched worlds of one simulation a phase give, array
    for array, the histories of each test run alone (the servos' targets are set per world from that world's faces;
    a short preparation and 0.5 % of axial strain keep it quick)."""
    scene = load_scene(SCENE)
    prism = TriaxialPrism(settle_time=0.04, fall_time=0.02, axial_strain=0.005, samples=20)
    batch = triaxial_tests(scene, [18e3, 54e3], prism, seeds=[1, 2], device=DEVICE)
    for result, (sigma3, seed) in zip(batch, [(18e3, 1), (54e3, 2)]):
        alone, = triaxial_tests(scene, [sigma3], prism, seeds=[seed], device=DEVICE)
        assert result.particles == alone.particles and result.initial_size == alone.initial_size
        for name in ("time", "axial_stress", "lateral_stress", "width_x", "width_y", "height", "shearing"):
            assert np.array_equal(getattr(result, name), getattr(alone, name)), name
    assert not np.array_equal(batch[0].axial_stress, batch[1].axial_stress)  # two different tests


def test_a_deviator_still_rising_at_the_end_is_called_so():
    """TriaxialResult.peak_at_end: a deviator still rising when the loading ends (hyperbolic hardening, Kondner's
    q = eps / (a + b eps)) is no peak; one that peaks at 3 % of an 8 % loading and softens is (analytic curves, no
    simulation: the histories a test would record)."""
    from warpdem.lab.triaxial import TriaxialResult

    rows = 81
    eps = np.linspace(0.0, 0.08, rows)
    h0, w0 = 0.0634, 0.0317
    shearing = np.ones(rows, dtype=bool)
    shearing[0] = False  # the last row of the preparation

    def result(q):
        return TriaxialResult(confining_pressure=50e3, time=np.arange(rows) * 0.01, axial_stress=50e3 + q,
                              lateral_stress=np.full((rows, 4), 50e3), width_x=np.full(rows, w0),
                              width_y=np.full(rows, w0), height=h0 * (1.0 - eps), shearing=shearing,
                              initial_size=(w0, w0, h0), particles=1, steps=1, wall_seconds=0.0)

    rising = result(eps / (2e-7 + 5e-6 * eps))
    softening = result(150e3 * (eps / 0.03) * np.exp(1.0 - eps / 0.03))
    assert rising.peak_at_end and rising.peak_deviator_stress < 200e3
    assert not softening.peak_at_end
    assert softening.axial_strain[softening.peak_index] == pytest.approx(0.03, abs=0.002)


def test_plane_strain_holds_the_y_walls_and_sigma2_lies_between():
    """TriaxialPrism.plane_strain: in the axial loading the y walls stay where the isotropic preparation left them
    (w_y constant, bit for bit) while the x walls hold sigma_3 (2 %, as in axisymmetric compression) and the prism
    bulges along x; the y walls' stress sigma_2 then lies between sigma_3 and sigma_1 (from the isotropic state an
    elastic solid gives d sigma_2 = nu d sigma_1, 0 < nu < 1/2; a granular one stays inside the same bounds)."""
    prism = TriaxialPrism(axial_strain=0.02, plane_strain=True)
    r, = triaxial_tests(load_scene(SCENE), [54e3], prism, seeds=[1], device=DEVICE)
    s = r.shearing
    assert r.plane_strain and np.all(r.width_y[s] == r.initial_size[1])
    assert r.width_x[s][-1] > r.initial_size[0]  # bulging along x only
    assert r.confining_error() < 0.02
    k = r.peak_index
    sigma2, sigma1 = r.intermediate_stress[k], r.axial_stress[k]
    assert r.confining_pressure < sigma2 < sigma1, (r.confining_pressure, sigma2, sigma1)


def test_a_cached_preparation_gives_the_same_loading(tmp_path):
    """With a SampleCache (what the calibration loop's lab runs pass) the first batch prepares and keeps its samples;
    a second batch at another inter-particle friction (the preparation's friction is prep_friction, 0, whatever the
    tested one) loads them from the folder and starts the axial loading at once: its loading rows are, array for
    array, those of the same test prepared afresh (the preparation is the same; the servos' integrals carry over)."""
    from warpdem.lab.sample import SampleCache
    from warpdem.sweep.plan import scene_for

    scene = load_scene(SCENE)
    prism = TriaxialPrism(settle_time=0.04, fall_time=0.02, axial_strain=0.005, samples=20)
    cache = SampleCache(tmp_path / "samples")
    first = triaxial_tests(scene, [18e3, 54e3], prism, seeds=[1, 2], device=DEVICE, samples_cache=cache)
    assert len(list((tmp_path / "samples").glob("*.npz"))) == 2
    other = scene_for(scene, {"soil.friction": 0.8})
    fresh = triaxial_tests(other, [18e3, 54e3], prism, seeds=[1, 2], device=DEVICE)
    cached = triaxial_tests(other, [18e3, 54e3], prism, seeds=[1, 2], device=DEVICE,
                            samples_cache=SampleCache(tmp_path / "samples"))  # a new process: from the files
    for a, b, c in zip(fresh, cached, first):
        assert (~b.shearing).sum() == 1 and (~a.shearing).sum() > 1  # the cached run keeps the preparation's last row
        assert b.steps < a.steps and b.initial_size == a.initial_size
        rows_a, rows_b = a.loading_rows(), b.loading_rows()  # that row, then the loading
        for name in ("time", "axial_stress", "lateral_stress", "width_x", "width_y", "height"):
            assert np.array_equal(getattr(a, name)[rows_a], getattr(b, name)[rows_b]), name
        measures_a, measures_b = triaxial_measures(a), triaxial_measures(b)
        assert measures_a.keys() == measures_b.keys()
        for key in measures_a:  # E and nu start from the preparation's last row: the same in both
            same = measures_a[key] == measures_b[key]
            assert same or (math.isnan(measures_a[key]) and math.isnan(measures_b[key])), key
        assert not np.array_equal(a.axial_stress[a.shearing], c.axial_stress[c.shearing])  # the friction matters
    for path in (tmp_path / "samples").glob("*.npz"):  # a sample kept without its last row (an older format)
        with np.load(path) as f:
            older = {k: f[k] for k in f.files if not k.startswith("last_row")}
        np.savez(path, **older)
    again = triaxial_tests(other, [18e3, 54e3], prism, seeds=[1, 2], device=DEVICE,
                           samples_cache=SampleCache(tmp_path / "samples"))
    assert all((~r.shearing).sum() > 1 for r in again)  # prepared again, not loaded without its start


def test_a_lab_row_does_not_depend_on_the_batch_it_runs_in():
    """run_lab_many groups triaxial tests into batches by their settings; a test's row is the same whichever tests
    share its batch and whichever comes first (the schedule's fall time is taken from one lattice seed for all, not
    from the first test's): here seed 2 at 54 kPa alone, and after a test of seed 3 in one batch."""
    from warpdem.lab.conditions import run_lab_many

    scene = load_scene(SCENE)
    base = {"lab.settle_time": 0.12, "lab.axial_strain": 0.005, "lab.confining_pressure": 54e3,
            "lab.servo_error_limit": 1.0}  # (the default fall time, about 0.1 s; a short test: plumbing, not physics)
    alone, = run_lab_many(scene, [{**base, "lab.seed": 2}], device=DEVICE)
    other, second = run_lab_many(scene, [{**base, "lab.seed": 3}, {**base, "lab.seed": 2}], device=DEVICE, batch=2)
    assert alone["status"] == second["status"] == "done"
    for key in ("peak_deviator_stress", "youngs_modulus", "poisson_ratio", "servo_error"):
        assert alone[key] == second[key], key
    assert other["peak_deviator_stress"] != second["peak_deviator_stress"]
