"""Acceptance 4 of issue 14 at the CI scale (CPU): triaxial peaks rise with the confining pressure, and the phi they
give against the shear box's for the same soil.

    PYTHONPATH=. python tools/lab_triaxial_ci.py [--seeds 2] [--scale 1] [--out out/lab_triaxial_ci]
    PYTHONPATH=. python tools/lab_triaxial_ci.py --axial-speed 0.05     # seed 000's platen speed
    PYTHONPATH=. python tools/lab_triaxial_ci.py --plane-strain --set contact.normal=hertz \
        --set contact.cohesion=sjkr --set soil.friction=1.087 --set soil.cohesion_energy_density=2.81e6
        # the 40 mm box's calibrated material (docs/lab.md, "With 8 seeds")

The CI soil of scenes/lab_shear_ci.usda (friction 0.5, no cohesion, linear springs, dt 5e-6 s) in the default
TriaxialPrism (seed 000's 63.4 x 31.7 x 31.7 mm; ``--scale`` multiplies both dimensions) at seed 000's confining
pressures 18, 54 and 91 kPa, lattice seeds 1..S as replicates, all tests as batched worlds of one simulation a
phase (warpdem.lab.cli.run_triaxial_series, which writes the per-test outputs into ``--out``). The Mohr-Coulomb fit
of the peak circles (sigma_1 = N sigma_3 + 2 c sqrt N) pooled over the seeds (its standard errors carry the
replicate spread) and per seed; the shear box's phi of the same soil is docs/lab.md's (batched, 16 normal
stresses 10-85 kPa, one seed): 40.5 deg in the 40 mm box, 34.2 deg in the 80 mm box.
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

PRESSURES = (18e3, 54e3, 91e3)
SHEAR_BOX_PHI = {"40 mm box (7.3 d)": 40.5, "80 mm box (14.5 d)": 34.2}  # docs/lab.md, "Batched on a GPU"


def main():
    import dataclasses

    from warpdem.lab.cli import run_triaxial_series
    from warpdem.lab.mohr_coulomb import fit_mohr_coulomb_triaxial
    from warpdem.lab.triaxial import TriaxialPrism
    from warpdem.scene.file_bed import bed_radius_range
    from warpdem.scene.usd import load_scene

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--scale", type=float, default=1.0, help="prism size over seed 000's 63.4 x 31.7 mm")
    parser.add_argument("--axial-speed", type=float, default=None, help="platen speed [m/s] (default 0.02)")
    parser.add_argument("--plane-strain", action="store_true", help="hold the y walls in the axial loading")
    parser.add_argument("--out", default="out/lab_triaxial_ci")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--set", action="append", default=[], metavar="PATH=VALUE",
                        help="a scene setting of every test (repeatable), e.g. contact.normal=hertz")
    args = parser.parse_args()
    scene = load_scene("scenes/lab_shear_ci.usda")
    if args.set:
        from warpdem.calibration.cli import _value
        from warpdem.sweep.plan import scene_for

        pairs = [tuple(part.strip() for part in text.partition("=")[::2]) for text in args.set]
        for (path, value), text in zip(pairs, args.set):
            if not path or not value:
                parser.error(f"--set '{text}': give PATH=VALUE, e.g. contact.normal=hertz")
            if path.startswith("lab."):
                parser.error(f"--set '{text}': lab.* paths are the shear box's; the prism takes scene paths only")
        scene = scene_for(scene, {path: _value(path, value, "scenes/lab_shear_ci.usda") for path, value in pairs})
    base = TriaxialPrism()
    prism = dataclasses.replace(base, width=base.width * args.scale, height=base.height * args.scale,
                                plane_strain=args.plane_strain,
                                **({} if args.axial_speed is None else {"axial_speed": args.axial_speed}))
    d_mean = sum(bed_radius_range(scene.bed))
    seeds = list(range(1, args.seeds + 1))
    start = time.perf_counter()
    out = run_triaxial_series(scene, PRESSURES, args.out, prism=prism, seeds=seeds, device=args.device)
    wall = time.perf_counter() - start
    tests = [{"confining_pressure": r.confining_pressure, "seed": s, "particles": r.particles,
              "size": list(r.initial_size), "peak_at_end": r.peak_at_end,
              "sigma2_at_peak": float(r.intermediate_stress[r.peak_index]), **m}
             for r, m, s in zip(out["results"], out["measures"], [s for s in seeds for _ in PRESSURES])]

    def fit(rows):
        f = fit_mohr_coulomb_triaxial([t["confining_pressure"] for t in rows], [t["peak_axial_stress"] for t in rows])
        return {"cohesion": f.cohesion, "cohesion_se": f.cohesion_se, "friction_angle": f.friction_angle,
                "friction_angle_se": f.friction_angle_se}

    fits = {"pooled": fit(tests), **{f"seed {s}": fit([t for t in tests if t["seed"] == s]) for s in seeds}}
    rising = {s: bool(np.all(np.diff([t["peak_deviator_stress"] for t in tests if t["seed"] == s]) > 0)) for s in seeds}
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "lab_triaxial_ci.json").write_text(json.dumps({
        "tests": tests, "fits": fits, "rising": rising, "wall_s": wall, "device": args.device,
        "prism": dataclasses.asdict(prism), "settings": args.set,
        "shear_box_phi": None if args.set else SHEAR_BOX_PHI}, indent=1))
    size = np.mean([t["size"] for t in tests], axis=0)
    print(f"{len(tests)} tests, {wall:.0f} s ({wall / len(tests):.1f} s a test), {tests[0]['particles']} spheres; "
          f"prism at the start of the loading {1e3 * size[0]:.1f} x {1e3 * size[1]:.1f} x {1e3 * size[2]:.1f} mm = "
          f"{size[0] / d_mean:.1f} x {size[1] / d_mean:.1f} x {size[2] / d_mean:.1f} mean diameters\n")
    print("| σ3 [kPa] | seed | peak q [kPa] | ε_a at peak [%] | E [MPa] | ν | ε_v at peak [%] | ψ [deg] "
          "| servo error |")
    print("|---|---|---|---|---|---|---|---|---|")
    for t in tests:
        print(f"| {t['confining_pressure'] / 1e3:.0f} | {t['seed']} | {t['peak_deviator_stress'] / 1e3:.1f} | "
              f"{100 * t['axial_strain_at_peak']:.2f} | {t['youngs_modulus'] / 1e6:.2f} | {t['poisson_ratio']:.3f} | "
              f"{100 * t['volumetric_strain_at_peak']:.2f} | {t['dilatancy_angle']:.1f} | "
              f"{100 * t['confining_error']:.2f} % |")
    print("\n| fit | c [Pa] | φ [deg] |\n|---|---|---|")
    for name, f in fits.items():
        print(f"| {name} | {f['cohesion']:.0f} ± {f['cohesion_se']:.0f} | {f['friction_angle']:.1f} ± "
              f"{f['friction_angle_se']:.1f} |")
    print(f"\npeak deviator rises with σ3 for every seed: {all(rising.values())} ({rising})")
    phi = fits["pooled"]["friction_angle"]
    if args.set:  # another material: the box's phi of the CI soil does not apply
        print(f"settings {args.set}: compare with the shear box of the same material")
        return
    for box, value in SHEAR_BOX_PHI.items():
        print(f"shear box {box}: φ {value}°, triaxial − shear box {phi - value:+.1f}° "
              f"({'within' if abs(phi - value) <= 3 else 'not within'} 3°)")


if __name__ == "__main__":
    main()
