"""``warpdem lab shear SCENE --normal-stress 48.7e3,54.1e3 -o DIR``, ``warpdem lab triaxial SCENE --confining
18e3,54e3,91e3 -o DIR`` and ``warpdem lab calibrate SCENE --target c=12056,phi=39 --free
soil.friction,soil.cohesion_energy_density -o DIR`` (docs/lab.md)."""

from __future__ import annotations

import csv
import logging
import sys
from pathlib import Path


__all__ = ["add_parser", "run_shear_series", "run_triaxial_series"]

log = logging.getLogger("warpdem")


def add_parser(sub) -> None:
    """Add the ``lab`` subcommand (with ``shear`` and ``triaxial``) to an argparse subparsers object."""
    lab = sub.add_parser("lab", help="virtual laboratory: direct shear box, triaxial test (docs/lab.md)")
    tests = lab.add_subparsers(dest="lab_test", required=True)
    p = tests.add_parser("shear", help="direct shear tests at constant normal stress; Mohr-Coulomb fit")
    p.add_argument("scene", help="scene file (.usda/.usdc/.usd): its soil, wall material, contact law and dt")
    p.add_argument("--normal-stress", required=True, help="normal stresses [Pa], comma separated")
    p.add_argument("-o", "--output", help="output folder (default out/<scene file name>_shear)")
    p.add_argument("--device", default="cpu", help="cpu, cuda or a Warp device such as cuda:1")
    p.add_argument("--side", type=float, help="inner side of the square box [m] (default 0.04)")
    p.add_argument("--half-height", type=float, help="height of each half of the box [m] (default 0.015); the box "
                                                     "is at most 2 x as wide as high (4 x with --platen-friction)")
    p.add_argument("--platen-friction", type=float, help="friction of the lid and floor against the soil [-] "
                                                         "(default 0, frictionless; 1.0: grooved platens)")
    p.add_argument("--displacement", type=float, help="shear displacement [m] (default 0.003; longer, up to "
                                                      "--max-displacement, while a test's stress is still rising)")
    p.add_argument("--max-displacement", type=float, help="longest shear [m] (default 2 x --displacement)")
    p.add_argument("--shear-speed", type=float, help="speed of the lower half [m/s] (default 0.02)")
    p.add_argument("--seeds", default="1", help="lattice seeds, comma separated: each is a replicate at every "
                                                "normal stress (default 1)")
    p.set_defaults(handler=_shear)
    t = tests.add_parser("triaxial", help="triaxial tests at constant confining pressure; Mohr-Coulomb fit")
    t.add_argument("scene", help="scene file (.usda/.usdc/.usd): its soil, wall material, contact law and dt")
    t.add_argument("--confining", required=True, help="confining pressures sigma_3 [Pa], comma separated")
    t.add_argument("-o", "--output", help="output folder (default out/<scene file name>_triaxial)")
    t.add_argument("--device", default="cpu", help="cpu, cuda or a Warp device such as cuda:1")
    t.add_argument("--seeds", default="1", help="lattice seeds, comma separated: each is a replicate at every "
                                                "confining pressure (default 1)")
    t.add_argument("--width", type=float, help="side of the prism's square cross-section [m] (default 0.0317)")
    t.add_argument("--height", type=float, help="height of the prism [m] (default 0.0634)")
    t.add_argument("--axial-speed", type=float, help="speed of the top platen [m/s] (default 0.02; seed 000: 0.05)")
    t.add_argument("--axial-strain", type=float, help="axial strain at the end of the test [-] (default 0.08)")
    t.set_defaults(handler=_triaxial)
    c = tests.add_parser("calibrate", help="search micro-parameters until the shear box (or the triaxial prism) "
                                           "gives target c and phi (warpdem/lab/targets.py)")
    c.add_argument("scene", help="scene file: its soil, wall material, contact law and dt")
    c.add_argument("--target", required=True, help="targets NAME=VALUE, comma separated: c [Pa], phi [deg], "
                                                   "e.g. c=12056,phi=39")
    c.add_argument("--free", required=True, help="free micro-parameters, comma separated: soil.friction, "
                                                 "soil.rolling_friction, soil.cohesion_energy_density")
    c.add_argument("--test", choices=("shear", "triaxial"), default="shear",
                   help="the lab test whose Mohr-Coulomb c and phi are the targets' (default shear: the direct shear "
                        "box; triaxial: the prism, the envelope of its peak circles)")
    c.add_argument("--normal-stress", default=None,
                   help="normal stresses [Pa] of every evaluation's shear tests (default 20e3,40e3,60e3,80e3)")
    c.add_argument("--confining", default=None,
                   help="confining pressures [Pa] of every evaluation's triaxial tests (default 18e3,54e3,91e3)")
    c.add_argument("--seeds", default="1,2", help="lattice seeds of every evaluation (default 1,2)")
    c.add_argument("--verify-seeds", default="101,102",
                   help="seeds of the verification at the result, never used by the search ('' for none)")
    c.add_argument("--set", action="append", default=[], metavar="PATH=VALUE",
                   help="a setting of every test (repeatable): a scene path or a lab.* path, e.g. "
                        "--set contact.normal=hertz --set lab.side=0.08 --set lab.half_height=0.02")
    c.add_argument("--tolerance", type=float, default=0.05, help="relative error of every target at which the "
                                                                 "search stops (default 0.05)")
    c.add_argument("--max-evaluations", type=int, default=8, help="most evaluations of the search (default 8)")
    c.add_argument("-o", "--output", help="output folder (default out/<scene file name>_targets)")
    c.add_argument("--device", default="cpu", help="cpu, cuda or a Warp device such as cuda:1")
    c.add_argument("--workers", type=int, default=1, help="local worker processes (0: in this process); on a GPU they "
                                                          "share the card: the start and its steps run side by side")
    c.set_defaults(handler=_calibrate)


def _stresses(text: str, option: str = "--normal-stress", command: str = "warpdem lab shear",
              example: str = "48.7e3,54.1e3") -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        values = []
    if not values or any(not (v > 0) for v in values):
        from ..scene.tree import SceneError

        raise SceneError([f"{option} '{text}': give positive stresses [Pa], e.g. {example}"], source=command)
    return values


def run_shear_series(scene, normal_stresses, folder, *, box=None, device=None, seeds=None) -> dict:
    """Run one shear test per normal stress and lattice seed (``seeds``: replicates at every stress; default the
    box's seed), all as batched worlds of one simulation (the same numbers as one after another, in a fraction
    of the time), and write the outputs into ``folder``.

    Writes ``curves.csv`` (every test's shear stress-displacement curve, servo normal stress
    and lid height), ``curves.png``, ``lab.csv`` (one row per test: ``lab.normal_stress [Pa]``,
    ``shear_strength [Pa]``, the peak displacement, the measured normal stress and the servo
    error) and ``mohr_coulomb.csv`` (c, phi and their standard errors). Returns
    {"results": [ShearResult], "fit": MohrCoulombFit or None}.
    """
    from .mohr_coulomb import fit_mohr_coulomb
    from .shear_box import ShearBox, shear_tests

    box = box or ShearBox()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    log.info("shear tests at %s Pa, as batched worlds of one simulation", ", ".join(f"{s:.4g}" for s in normal_stresses))
    seeds = [int(box.seed)] if not seeds else [int(v) for v in seeds]
    tests = [(float(sigma), seed) for seed in seeds for sigma in normal_stresses]
    results = shear_tests(scene, [sigma for sigma, _ in tests], box, seeds=[seed for _, seed in tests],
                          device=device)  # bitwise each test alone
    _write_curves(folder / "curves.csv", "lab.normal_stress [Pa]", [r.normal_stress for r in results], tests,
                  results, ("displacement [m]", "shear_stress [Pa]", "normal_stress [Pa]", "lid_height [m]"))
    with open(folder / "lab.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["lab.normal_stress [Pa]", "lab.seed", "shear_strength [Pa]", "peak_displacement [m]",
                    "measured_normal_stress [Pa]", "servo_error [-]", "servo_error_whole_test [-]", "peak_at_end",
                    "still_rising", "sheared [m]", "particles", "steps", "wall_time [s]"])
        for r, (_, seed) in zip(results, tests):
            sel = r.shearing
            w.writerow([f"{r.normal_stress:.9g}", seed, f"{r.peak_shear_stress:.9g}", f"{r.peak_displacement:.9g}",
                        f"{r.measured_normal_stress[sel].mean():.9g}", f"{r.peak_normal_stress_error():.6g}",
                        f"{r.normal_stress_error():.6g}", int(r.peak_at_end), int(r.still_rising),
                        f"{r.sheared:.9g}", r.particles, r.steps,
                        f"{r.wall_seconds:.3f}"])
    fit = None
    if len({r.normal_stress for r in results}) >= 2:
        fit = fit_mohr_coulomb([r.normal_stress for r in results], [r.peak_shear_stress for r in results])
        _write_fit(folder / "mohr_coulomb.csv", fit)
    _plot(folder / "curves.png", results)
    return {"results": results, "fit": fit}


def _write_curves(path: Path, load_column: str, loads: list, tests: list, results: list, keys: tuple) -> None:
    """curves.csv of a lab series: a row per test and history row of its test proper (``result.curve()``'s
    ``keys``), each named by its load [Pa] and lattice seed (``tests``: (load, seed) pairs)."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([load_column, "lab.seed", "time [s]", *keys])
        for r, load, (_, seed) in zip(results, loads, tests):
            c = r.curve()
            t = r.time[r.shearing]
            for k in range(len(t)):
                w.writerow([f"{load:.9g}", seed, f"{t[k]:.9g}"] + [f"{c[key][k]:.9g}" for key in keys])


def _write_fit(path: Path, fit) -> None:
    """The Mohr-Coulomb fit as a one-row CSV (c, phi and their standard errors)."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        row = fit.as_dict()
        w.writerow(list(row))
        w.writerow([f"{v:.9g}" if isinstance(v, float) else v for v in row.values()])


def run_triaxial_series(scene, confining_pressures, folder, *, prism=None, seeds=(1,), device=None) -> dict:
    """Run one triaxial test per confining pressure and seed (all as batched worlds of one simulation a phase) and
    write the outputs into ``folder``.

    Writes ``curves.csv`` (every test's deviator, volumetric strain and lateral stress against the axial strain),
    ``curves.png`` (deviator-strain and volumetric-strain curves), ``lab.csv`` (one row per test: ``lab.confining
    _pressure [Pa]``, ``lab.seed``, the measures of warpdem.lab.triaxial.TRIAXIAL_MEASURES, particles, steps, wall
    time, the prism's size at the start of the loading) and, with two confining pressures or more, the
    Mohr-Coulomb fit of the peak circles (warpdem.lab.mohr_coulomb.fit_mohr_coulomb_triaxial) as
    ``mohr_coulomb.csv``, ``mohr_coulomb.json`` and ``mohr_coulomb.md``. Returns {"results": [TriaxialResult],
    "measures": [dict], "fit": MohrCoulombFit or None}.
    """
    import json

    from .mohr_coulomb import fit_mohr_coulomb_triaxial
    from .triaxial import TRIAXIAL_MEASURES, TriaxialPrism, triaxial_measures, triaxial_tests

    prism = prism or TriaxialPrism()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tests = [(float(p), int(s)) for s in seeds for p in confining_pressures]
    log.info("triaxial tests at %s Pa (seeds %s), as batched worlds of one simulation",
             ", ".join(f"{p:.4g}" for p in confining_pressures), ", ".join(str(s) for s in seeds))
    results = triaxial_tests(scene, [p for p, _ in tests], prism, seeds=[s for _, s in tests], device=device)
    measures = [triaxial_measures(r) for r in results]
    _write_curves(folder / "curves.csv", "lab.confining_pressure [Pa]", [r.confining_pressure for r in results],
                  tests, results, ("axial_strain [-]", "deviator_stress [Pa]", "volumetric_strain [-]",
                                   "lateral_stress [Pa]"))
    with open(folder / "lab.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["lab.confining_pressure [Pa]", "lab.seed"]
                   + [f"{k} [{u}]" for k, (u, _) in TRIAXIAL_MEASURES.items()]
                   + ["peak_at_end", "particles", "steps", "wall_time [s]", "width_x [m]", "width_y [m]", "height [m]"])
        for r, m, (_, seed) in zip(results, measures, tests):
            w.writerow([f"{r.confining_pressure:.9g}", seed] + [f"{m[k]:.9g}" for k in TRIAXIAL_MEASURES]
                       + [int(r.peak_at_end), r.particles, r.steps, f"{r.wall_seconds:.3f}"]
                       + [f"{v:.9g}" for v in r.initial_size])
    fit = None
    if len({p for p, _ in tests}) >= 2:
        fit = fit_mohr_coulomb_triaxial([r.confining_pressure for r in results],
                                        [m["peak_axial_stress"] for m in measures])
        _write_fit(folder / "mohr_coulomb.csv", fit)
        (folder / "mohr_coulomb.json").write_text(json.dumps({
            "fit": fit.as_dict(), "method": "sigma_1 = N sigma_3 + 2 c sqrt(N) at the peaks (docs/lab.md)",
            "peaks": [{"confining_pressure [Pa]": r.confining_pressure, "seed": s,
                       "peak_axial_stress [Pa]": m["peak_axial_stress"]} for r, m, (_, s) in
                      zip(results, measures, tests)]}, indent=1))
        lines = ["| sigma_3 [kPa] | seed | peak q [kPa] | sigma_1 [kPa] |", "|---|---|---|---|"]
        lines += [f"| {r.confining_pressure / 1e3:.4g} | {s} | {m['peak_deviator_stress'] / 1e3:.4g} | "
                  f"{m['peak_axial_stress'] / 1e3:.4g} |" for r, m, (_, s) in zip(results, measures, tests)]
        lines += ["", f"c = {fit.cohesion:.4g} ± {fit.cohesion_se:.3g} Pa, φ = {fit.friction_angle:.4g} ± "
                      f"{fit.friction_angle_se:.3g}° ({fit.points} peaks; σ1 = N σ3 + 2c√N)"]
        (folder / "mohr_coulomb.md").write_text("\n".join(lines) + "\n")
    _plot_triaxial(folder / "curves.png", results, tests)
    return {"results": results, "measures": measures, "fit": fit}


def _plot(path: Path, results) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for r in results:
        c = r.curve()
        ax.plot(1e3 * c["displacement [m]"], 1e-3 * c["shear_stress [Pa]"], label=f"{r.normal_stress / 1e3:.4g} kPa")
    ax.set_xlabel("shear displacement [mm]")
    ax.set_ylabel("shear stress [kPa]")
    ax.legend(title="normal stress")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _plot_triaxial(path: Path, results, tests) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6, 6), sharex=True)
    for r, (_, seed) in zip(results, tests):
        c = r.curve()
        label = f"{r.confining_pressure / 1e3:.4g} kPa" + (f", seed {seed}" if len({s for _, s in tests}) > 1 else "")
        line, = top.plot(100 * c["axial_strain [-]"], 1e-3 * c["deviator_stress [Pa]"], label=label)
        bottom.plot(100 * c["axial_strain [-]"], 100 * c["volumetric_strain [-]"], color=line.get_color())
    top.set_ylabel("deviator q [kPa]")
    top.legend(title="confining pressure", fontsize=8)
    bottom.set_xlabel("axial strain [%]")
    bottom.set_ylabel("volumetric strain [%]\n(compression +)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _triaxial(args) -> int:
    import dataclasses

    from ..scene.usd import load_scene
    from .triaxial import TriaxialError, TriaxialPrism

    pressures = _stresses(args.confining, "--confining", "warpdem lab triaxial", "18e3,54e3,91e3")
    seeds = _seeds(args.seeds, "--seeds", "warpdem lab triaxial")
    if not seeds:
        from ..scene.tree import SceneError

        raise SceneError([f"--seeds '{args.seeds}': give integer lattice seeds, e.g. 1,2"],
                         source="warpdem lab triaxial")
    scene = load_scene(args.scene)
    changes = {k: v for k, v in (("width", args.width), ("height", args.height), ("axial_speed", args.axial_speed),
                                 ("axial_strain", args.axial_strain)) if v is not None}
    prism = dataclasses.replace(TriaxialPrism(), **changes)
    folder = Path(args.output or Path("out") / f"{Path(args.scene).stem}_triaxial")
    try:
        out = run_triaxial_series(scene, pressures, folder, prism=prism, seeds=seeds, device=args.device)
    except TriaxialError as exc:  # a prism too small for the spheres, a schedule value out of range
        from ..scene.tree import SceneError

        raise SceneError([str(exc)], source="warpdem lab triaxial") from None
    for r, m in zip(out["results"], out["measures"]):
        print(f"sigma_3 {r.confining_pressure:.6g} Pa: peak deviator {m['peak_deviator_stress']:.6g} Pa at axial "
              f"strain {100 * m['axial_strain_at_peak']:.2f} %, E {m['youngs_modulus']:.4g} Pa, nu "
              f"{m['poisson_ratio']:.3f} (servo error {100 * m['confining_error']:.2f} %, {r.wall_seconds:.1f} s)")
    fit = out["fit"]
    if fit is not None:
        print(f"c = {fit.cohesion:.6g} +- {fit.cohesion_se:.3g} Pa, phi = {fit.friction_angle:.4g} +- "
              f"{fit.friction_angle_se:.3g} deg")
    print(f"results in {folder}")
    _warn_peaks_at_end([(f"sigma_3 {r.confining_pressure:.6g} Pa: the deviator", r.peak_at_end)
                        for r in out["results"]], "--axial-strain")
    return _servo_verdict([(f"sigma_3 {r.confining_pressure:.6g} Pa", m["confining_error"])
                           for r, m in zip(out["results"], out["measures"])], prism.servo_error_limit,
                          "confining pressure")


def _warn_peaks_at_end(tests: list, option: str) -> None:
    """Warn (stderr) about each test whose largest stress is at the end of its loading (``tests``: (label, peak at
    end) each): its strength is a lower bound, and the Mohr-Coulomb fit underestimates the peak strength."""
    at_end = [label for label, flag in tests if flag]
    for label in at_end:
        print(f"warning: {label} is largest at the end of the test: no peak within it, its strength is a lower "
              f"bound; lengthen {option}", file=sys.stderr)
    if at_end:
        print(f"warning: {len(at_end)} of {len(tests)} tests end before their peak: the fit above underestimates "
              "the peak strength", file=sys.stderr)


def _servo_verdict(tests: list, limit: float, what: str) -> int:
    """0, or 2 after saying which tests' servos did not hold (``tests``: (label, servo error [-]) each)."""
    from .sample import servo_problem

    bad = [(label, problem) for label, error in tests if (problem := servo_problem(error, limit, what)) is not None]
    for label, problem in bad:
        print(f"error: {label}: {problem}", file=sys.stderr)
    if bad:
        print(f"error: {len(bad)} of {len(tests)} tests are not valid tests at their {what}: the fit above includes "
              "them; do not use it", file=sys.stderr)
    return 2 if bad else 0


def _shear(args) -> int:
    import dataclasses

    from ..scene.usd import load_scene
    from .shear_box import ShearBox, schedule_problem, shape_problem

    stresses = _stresses(args.normal_stress)
    scene = load_scene(args.scene)
    changes = {k: v for k, v in (("side", args.side), ("displacement", args.displacement),
                                 ("shear_speed", args.shear_speed), ("half_height", args.half_height),
                                 ("max_displacement", args.max_displacement),
                                 ("platen_friction", args.platen_friction)) if v is not None}
    box = dataclasses.replace(ShearBox(), **changes)
    problem = shape_problem(box) or schedule_problem(box)
    if problem:  # before any sample is built
        from ..scene.tree import SceneError

        raise SceneError([problem.replace("lab.side", "--side").replace("lab.half_height", "--half-height")
                          .replace("lab.platen_friction", "--platen-friction")
                          .replace("lab.max_displacement", "--max-displacement")
                          .replace("lab.displacement", "--displacement")], source="warpdem lab shear")
    folder = Path(args.output or Path("out") / f"{Path(args.scene).stem}_shear")
    out = run_shear_series(scene, stresses, folder, box=box, device=args.device,
                           seeds=_seeds(args.seeds, "--seeds", "warpdem lab shear"))
    fit = out["fit"]
    for r in out["results"]:
        print(f"sigma_n {r.normal_stress:.6g} Pa: shear strength {r.peak_shear_stress:.6g} Pa "
              f"(servo error {100 * r.peak_normal_stress_error():.2f} % to the peak, "
              f"{100 * r.normal_stress_error():.2f} % over the shear, {r.wall_seconds:.1f} s)")
    if fit is not None:
        print(f"c = {fit.cohesion:.6g} +- {fit.cohesion_se:.3g} Pa, phi = {fit.friction_angle:.4g} +- "
              f"{fit.friction_angle_se:.3g} deg")
    print(f"results in {folder}")
    _warn_peaks_at_end([(f"sigma_n {r.normal_stress:.6g} Pa: the shear stress (still rising at "
                         f"{1e3 * r.sheared:.3g} mm)", r.still_rising) for r in out["results"]],
                       "--max-displacement")
    return _servo_verdict([(f"sigma_n {r.normal_stress:.6g} Pa", r.peak_normal_stress_error())
                           for r in out["results"]], box.servo_error_limit, "normal stress")


def _seeds(text: str, option: str, command: str = "warpdem lab calibrate") -> list[int]:
    from ..scene.tree import SceneError

    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SceneError([f"{option} '{text}': give integer seeds, comma separated, e.g. 1,2"],
                         source=command) from None


def _calibrate(args) -> int:
    import sys

    from ..calibration.cli import _value
    from ..scene.tree import SceneError
    from ..scene.usd import load_scene
    from .targets import TargetError, calibrate_targets, parse_targets

    try:
        targets = parse_targets(args.target)
    except TargetError as exc:
        raise SceneError([str(exc)], source="warpdem lab calibrate") from None
    own, other = ("--normal-stress", "--confining") if args.test == "shear" else ("--confining", "--normal-stress")
    if getattr(args, other[2:].replace("-", "_")) is not None:
        raise SceneError([f"{other} goes with the {'triaxial' if args.test == 'shear' else 'shear'} test; --test "
                          f"{args.test} takes {own}"], source="warpdem lab calibrate")
    given = getattr(args, own[2:].replace("-", "_"))
    stresses = _stresses(given if given is not None else "20e3,40e3,60e3,80e3" if args.test == "shear"
                         else "18e3,54e3,91e3", own, "warpdem lab calibrate",
                         "20e3,40e3,60e3" if args.test == "shear" else "18e3,54e3,91e3")
    seeds = _seeds(args.seeds, "--seeds")
    verify = _seeds(args.verify_seeds, "--verify-seeds")
    settings = {}
    for text in args.set:
        path, _, value = text.partition("=")
        if not path.strip() or not value.strip():
            raise SceneError([f"--set '{text}': give PATH=VALUE, e.g. contact.normal=hertz"], source="warpdem lab calibrate")
        settings[path.strip()] = _value(path.strip(), value.strip(), args.scene)
    scene = load_scene(args.scene)
    folder = Path(args.output or Path("out") / f"{Path(args.scene).stem}_targets")

    def progress(text: str) -> None:
        print(f"[lab calibrate] {text}", file=sys.stderr, flush=True)

    try:
        result = calibrate_targets(scene, targets, args.free, normal_stresses=stresses, seeds=seeds,
                                   verify_seeds=verify, settings=settings, tolerance=args.tolerance,
                                   max_evaluations=args.max_evaluations, device=args.device, workers=args.workers,
                                   folder=folder, progress=progress, test=args.test)
    except TargetError as exc:
        raise SceneError([str(exc)], source="warpdem lab calibrate") from None
    final = result.final
    state = "converged" if result.converged else "NOT converged"
    made = "" if result.runs_made in (None, result.runs) else \
        f" ({result.runs_made} run now, the rest kept in {folder}/tests)"
    print(f"{folder}: {state}; {result.runs} DEM tests{made} in {len(result.evaluations)} evaluations, "
          f"{result.wall_s:.0f} s")
    for k, v in result.targets.items():
        print(f"  {k}: target {v:g}, start {result.start.values[k]:.5g} ({100 * result.start.errors[k]:+.1f} %), "
              f"final {final.values[k]:.5g} ({100 * final.errors[k]:+.1f} %)")
    for path, value in final.parameters.items():
        print(f"  {path} = {value:.5g}")
    for note in result.notes:
        print(f"  note: {note}")
    return 0 if result.converged else 2
