"""Acceptance 1 of issue 14 at the CI scale (CPU): Mohr-Coulomb c and phi of the shear box, with replicates.

    PYTHONPATH=. python tools/lab_shear_ci.py [--seeds 4] [--workers 2] [--out out/lab_shear_ci]
    PYTHONPATH=. python tools/lab_shear_ci.py --device cuda:0 --workers 0 --side 0.08 --seeds 4   # on a GPU
    PYTHONPATH=. python tools/lab_shear_ci.py --set hertz_cohesion ...   # SJKR beside the Hertz spring
    PYTHONPATH=. python tools/lab_shear_ci.py --set hertz_cohesion --k 0,3.12e6,6.24e6 --side 0.12 \
        --lab lab.half_height=0.0225 --lab lab.platen_friction=1.0 --lab lab.displacement=0.006 \
        --stresses 20e3,40e3,60e3,80e3 --seeds 2 --device cuda:0 --workers 3   # c against k in a larger box
    PYTHONPATH=. python tools/lab_shear_ci.py --material "contact.normal=hertz,soil.friction=0.7" \
        --material "contact.normal=hertz,soil.friction=0.7,contact.cohesion=sjkr_reduce_off,\
soil.cohesion_energy_density=1.9e6" ...   # given materials (each a condition), no trends

Each condition of CONDITIONS (cohesionless beds at inter-particle friction 0.2, 0.5 and 0.8, rolling
friction 0.1 at friction 0.5, SJKR cohesion 2e5 and 5e5 J/m^3 at friction 0.5) runs the direct shear test
of scenes/lab_shear_ci.usda (the default ShearBox) at normal stresses 30, 50 and 70 kPa for lattice seeds
1..S (the replicates), through :func:`warpdem.lab.conditions.run_lab_many` (a local process pool; on a
GPU the tests of a condition run as batched worlds of one simulation). ``--side``: the box's inner side [m]
(``lab.side``; default the ShearBox's 40 mm).

Per condition: c and phi from all its S x 3 peaks (the residual scatter is the replicates' spread plus the
misfit of the line, so the standard errors carry it), and per seed. Between conditions, a trend is
"resolved" when the difference of the estimates exceeds twice its standard error (sqrt(se1^2 + se2^2)).
Writes ``lab_shear_ci.json`` (every test, every fit) and prints a markdown table for docs/lab.md.
"""

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

STRESSES = (30e3, 50e3, 70e3)
CONDITIONS = {
    "friction 0.2": {"soil.friction": 0.2},
    "friction 0.5": {"soil.friction": 0.5},
    "friction 0.8": {"soil.friction": 0.8},
    "friction 0.5, rolling 0.1": {"soil.friction": 0.5, "contact.rolling": "epsd2", "soil.rolling_friction": 0.1},
    "friction 0.5, SJKR 2e5 J/m³": {"soil.friction": 0.5, "contact.cohesion": "sjkr",
                                    "soil.cohesion_energy_density": 2e5},
    "friction 0.5, SJKR 5e5 J/m³": {"soil.friction": 0.5, "contact.cohesion": "sjkr",
                                    "soil.cohesion_energy_density": 5e5},
}
# (condition a, condition b, estimate, what acceptance 1 asks): b's estimate must exceed a's
TRENDS = [
    ("friction 0.2", "friction 0.5", "friction_angle", "phi rises with inter-particle friction"),
    ("friction 0.5", "friction 0.8", "friction_angle", "phi rises with inter-particle friction"),
    ("friction 0.5", "friction 0.5, rolling 0.1", "friction_angle", "phi rises with rolling friction"),
    ("friction 0.5", "friction 0.5, SJKR 2e5 J/m³", "cohesion", "c rises with the cohesion energy density"),
    ("friction 0.5, SJKR 2e5 J/m³", "friction 0.5, SJKR 5e5 J/m³", "cohesion", "c rises with the cohesion energy density"),
]
# --set hertz_cohesion: SJKR beside the Hertz spring (beside the scene's linear spring it only softens the
# contacts and holds no tension: docs/effects/sjkr.md); pull-off (2 pi/3) R* k delta*, delta* = (pi k sqrt(R*)/E*)^2:
# 0.044 / 0.35 / 1.18 N at k = 1.5e6 / 3e6 / 4.5e6 J/m^3 for the scene's 2.75 mm spheres and E = 1e8 Pa
HERTZ = {"contact.normal": "hertz", "soil.friction": 0.5}
HERTZ_CONDITIONS = {
    "Hertz, friction 0.5": dict(HERTZ),
    **{f"Hertz, friction 0.5, SJKR {k:.2g} J/m³": {**HERTZ, "contact.cohesion": "sjkr", "soil.cohesion_energy_density": k}
       for k in (1.5e6, 3e6, 4.5e6)},
}
_HERTZ_NAMES = list(HERTZ_CONDITIONS)
HERTZ_TRENDS = [(a, b, "cohesion", "c rises with the cohesion energy density") for a, b in zip(_HERTZ_NAMES, _HERTZ_NAMES[1:])]
SETS = {"acceptance1": (CONDITIONS, TRENDS, STRESSES),
        "hertz_cohesion": (HERTZ_CONDITIONS, HERTZ_TRENDS, (10e3, 25e3, 40e3, 55e3, 70e3, 85e3))}


def fit(sigma, tau) -> dict:
    from warpdem.lab import fit_mohr_coulomb

    f = fit_mohr_coulomb(sigma, tau)
    return {"cohesion": f.cohesion, "cohesion_se": f.cohesion_se, "friction_angle": f.friction_angle,
            "friction_angle_se": f.friction_angle_se}


def _material(text: str) -> dict:
    """Scene settings of a --material text (PATH=VALUE,...): numbers where they parse, else text."""
    settings = {}
    for item in text.split(","):
        path, _, value = item.strip().partition("=")
        if not path or not value or path.startswith("lab."):
            raise SystemExit(f"--material {text!r}: give scene PATH=VALUE pairs, comma separated (lab.* with --lab)")
        try:
            settings[path] = float(value)
        except ValueError:
            settings[path] = value
    return settings


def main():
    from warpdem.lab.conditions import run_lab_many
    from warpdem.scene.usd import load_scene

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="out/lab_shear_ci")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--side", type=float, default=None, help="box side [m] (lab.side)")
    parser.add_argument("--set", default="acceptance1", choices=sorted(SETS),
                        help="the conditions: acceptance1 (the linear law's) or hertz_cohesion (SJKR beside Hertz)")
    parser.add_argument("--k", help="hertz_cohesion's cohesion energy densities [J/m^3], comma separated (0: Hertz "
                                    "alone; default 0,1.5e6,3e6,4.5e6)")
    parser.add_argument("--stresses", help="normal stresses [Pa], comma separated (default the set's)")
    parser.add_argument("--lab", action="append", default=[], metavar="lab.PATH=VALUE",
                        help="a lab setting of every test (repeatable), e.g. lab.half_height=0.0225")
    parser.add_argument("--material", action="append", default=[], metavar="PATH=VALUE,...",
                        help="a condition of scene settings, comma separated (repeatable): replaces the set's "
                             "conditions; no trends are judged")
    args = parser.parse_args()
    conditions, trends_asked, stresses = SETS[args.set]
    if args.material:
        if args.k:
            raise SystemExit("--material and --k: give one")
        conditions, trends_asked = {m: _material(m) for m in args.material}, []
    if args.k:
        if args.set != "hertz_cohesion":
            raise SystemExit("--k goes with --set hertz_cohesion")
        def condition(k):
            return dict(HERTZ) if k == 0 else {**HERTZ, "contact.cohesion": "sjkr", "soil.cohesion_energy_density": k}

        conditions = {("Hertz, friction 0.5" if k == 0 else f"Hertz, friction 0.5, SJKR {k:.3g} J/m³"): condition(k)
                      for k in (float(v) for v in args.k.split(","))}
        names = list(conditions)
        trends_asked = [(a, b, "cohesion", "c rises with the cohesion energy density")
                        for a, b in zip(names, names[1:])]
    if args.stresses:
        stresses = tuple(float(v) for v in args.stresses.split(","))
    scene = load_scene("scenes/lab_shear_ci.usda")
    tasks = [(name, seed, sigma) for name in conditions for seed in range(1, args.seeds + 1) for sigma in stresses]
    box = {} if args.side is None else {"lab.side": args.side}
    for item in args.lab:
        path, _, value = item.partition("=")
        if not path.startswith("lab.") or not value:
            raise SystemExit(f"--lab {item!r}: give lab.PATH=VALUE")
        box[path] = float(value)
    settings = [{**conditions[name], **box, "lab.seed": seed, "lab.normal_stress": sigma} for name, seed, sigma in tasks]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    partial = {}

    def keep(indices, rows):  # every finished batch written at once: a run cut short keeps what it finished
        partial.update({i: {"condition": tasks[i][0], "seed": tasks[i][1], "normal_stress": tasks[i][2], **r}
                        for i, r in zip(indices, rows)})
        (out / "partial.json").write_text(json.dumps([partial[i] for i in sorted(partial)], indent=1))

    start = time.perf_counter()
    rows = run_lab_many(scene, settings, workers=args.workers, device=args.device, on_rows=keep)
    wall = time.perf_counter() - start
    tests = [{"condition": n, "seed": s, "normal_stress": sig, **row} for (n, s, sig), row in zip(tasks, rows)]
    failed = [t for t in tests if t["status"] != "done"]
    if failed:
        raise SystemExit(f"{len(failed)} tests failed: {failed[:3]}")
    fits = {}
    for name in conditions:
        mine = [t for t in tests if t["condition"] == name]
        sigma = np.array([t["normal_stress"] for t in mine])
        tau = np.array([t["shear_strength"] for t in mine])
        fits[name] = {"pooled": fit(sigma, tau),
                      "seeds": {s: fit(sigma[[t["seed"] == s for t in mine]], tau[[t["seed"] == s for t in mine]])
                                for s in range(1, args.seeds + 1)},
                      "servo_error_max": max(t["servo_error"] for t in mine),
                      "still_rising": sum(bool(t.get("still_rising")) for t in mine),
                      "sheared_mean": float(np.mean([t.get("sheared", np.nan) for t in mine])),
                      "peak_displacement_mean": float(np.mean([t["peak_displacement"] for t in mine]))}
    trends = []
    for a, b, key, what in trends_asked:
        fa, fb = fits[a]["pooled"], fits[b]["pooled"]
        diff = fb[key] - fa[key]
        se = math.hypot(fa[key + "_se"], fb[key + "_se"])
        trends.append({"from": a, "to": b, "estimate": key, "what": what, "difference": diff, "se": se,
                       "resolved": bool(diff > 2 * se)})
    (out / ("lab_shear_ci.json" if args.set == "acceptance1" else f"lab_shear_ci_{args.set}.json")).write_text(json.dumps({"tests": tests, "fits": fits, "trends": trends,
                                                       "wall_s": wall, "workers": args.workers,
                                                       "device": args.device, "side": args.side,
                                                       "set": args.set, "lab": box}, indent=1))
    print(f"{len(tests)} tests, {wall:.0f} s on {args.workers} workers "
          f"({np.mean([t['wall_time'] for t in tests]):.1f} s a test)\n")
    print("| condition | c [Pa] (pooled) | phi [deg] (pooled) | c per seed [Pa] | phi per seed [deg] "
          "| servo error (max) | still rising | sheared (mean) |")
    print("|---|---|---|---|---|---|---|---|")
    for name, f in fits.items():
        p = f["pooled"]
        c_seeds = ", ".join("%.0f" % s["cohesion"] for s in f["seeds"].values())
        phi_seeds = ", ".join("%.1f" % s["friction_angle"] for s in f["seeds"].values())
        print(f"| {name} | {p['cohesion']:.0f} ± {p['cohesion_se']:.0f} | {p['friction_angle']:.1f} ± "
              f"{p['friction_angle_se']:.1f} | {c_seeds} | {phi_seeds} | {100 * f['servo_error_max']:.2f} % | "
              f"{f['still_rising']} of {len([t for t in tests if t['condition'] == name])} | "
              f"{1e3 * f['sheared_mean']:.2f} mm |")
    print("\n| trend | difference | 2 se | resolved |\n|---|---|---|---|")
    for t in trends:
        unit = "Pa" if t["estimate"] == "cohesion" else "deg"
        print(f"| {t['what']}: {t['from']} → {t['to']} | {t['difference']:.3g} {unit} | {2 * t['se']:.3g} {unit} | "
              f"{'yes' if t['resolved'] else 'no'} |")


if __name__ == "__main__":
    main()
