"""Issue 14, acceptances 4 and 5, on a GPU: the shear box's Mohr-Coulomb c and phi against the box's size in
sphere diameters, and against coarse graining (the same soil of spheres f times larger, warpdem.scene.coarse).

    PYTHONPATH=. python tools/lab_size_series.py --condition linear --sides 0.04,0.08,0.12,0.16 --device cuda:0
    PYTHONPATH=. python tools/lab_size_series.py --condition hertz_sjkr --sides 0.16 --half-height 0.03 \\
        --displacement 0.006 --coarse 1,1.5 --device cuda:0

Conditions (the soil of scenes/lab_shear_ci.usda, d = 5.5 mm mean, friction 0.5): ``linear`` (the scene's linear
springs, no cohesion: the soil of tools/lab_triaxial_ci.py, so its phi is the one acceptance 4 compares) and
``hertz_sjkr`` (the Hertz spring with SJKR cohesion 3e6 J/m^3: c about 8 kPa in the 40 mm box). Each (coarse factor,
side) is one batch of every seed x normal stress (batched worlds of one simulation on a GPU); c and phi from all
its peaks (the standard errors carry the replicates' spread), per seed too, and how many of its "peaks" lie in the
last 5 % of the shear (still rising at the end: the fit then underestimates the strength; lengthen --displacement). The JSON (``--out``) is rewritten
after every batch, so a run stopped by ``--budget`` [s] keeps what it finished; a batch is not started once the
budget is spent.
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

CONDITIONS = {
    "linear": {"soil.friction": 0.5},
    "hertz_sjkr": {"contact.normal": "hertz", "soil.friction": 0.5, "contact.cohesion": "sjkr",
                   "soil.cohesion_energy_density": 3e6},
}


def _floats(text):
    return [float(v) for v in text.split(",") if v.strip()]


def main():
    from lab_shear_ci import fit

    from warpdem.lab.conditions import run_lab_many
    from warpdem.scene.coarse import coarse_grained
    from warpdem.scene.usd import load_scene

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--condition", choices=sorted(CONDITIONS), default="linear")
    parser.add_argument("--sides", default="0.04,0.08", help="box sides [m], comma separated")
    parser.add_argument("--half-height", type=float, default=None, help="lab.half_height [m] (default the box's)")
    parser.add_argument("--displacement", type=float, default=None, help="lab.displacement [m] (default the box's)")
    parser.add_argument("--platen-friction", type=float, default=None,
                        help="lab.platen_friction: the lid's and floor's friction [-] (default: frictionless, the walls')")
    parser.add_argument("--coarse", default="1", help="coarse-graining factors, comma separated")
    parser.add_argument("--stresses", default="20e3,40e3,60e3,80e3", help="normal stresses [Pa]")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--workers", type=int, default=0, help="local worker processes on the CPU (0: this one)")
    parser.add_argument("--budget", type=float, default=float("inf"), help="no batch starts after this many s")
    parser.add_argument("--out", default="out/lab_size_series.json")
    args = parser.parse_args()

    base = load_scene("scenes/lab_shear_ci.usda")
    stresses = _floats(args.stresses)
    box = {k: v for k, v in (("lab.half_height", args.half_height), ("lab.displacement", args.displacement),
                             ("lab.platen_friction", args.platen_friction)) if v is not None}
    radius_mean = 0.5 * (base.bed.radius_min + base.bed.radius_max)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    record = {"condition": args.condition, "settings": CONDITIONS[args.condition], "box": box,
              "device": args.device, "batches": []}
    start = time.perf_counter()
    for factor in _floats(args.coarse):
        scene = base if factor == 1 else coarse_grained(base, factor)
        for side in _floats(args.sides):
            if time.perf_counter() - start > args.budget:
                print(f"budget spent: f {factor}, side {side} not run", flush=True)
                continue
            tasks = [(seed, sigma) for seed in range(1, args.seeds + 1) for sigma in stresses]
            settings = [{**CONDITIONS[args.condition], **box, "lab.side": side, "lab.seed": seed,
                         "lab.normal_stress": sigma} for seed, sigma in tasks]
            t0 = time.perf_counter()
            rows = run_lab_many(scene, settings, device=args.device, workers=args.workers)
            wall = time.perf_counter() - t0
            tests = [{"seed": s, "normal_stress": sig, **row} for (s, sig), row in zip(tasks, rows)]
            done = [t for t in tests if t["status"] == "done"]
            entry = {"coarse_factor": factor, "side": side, "diameters": side / (2 * radius_mean * factor),
                     "wall_s": wall, "tests": tests, "failed": len(tests) - len(done)}
            if len(done) >= 3:
                sigma = np.array([t["normal_stress"] for t in done])
                tau = np.array([t["shear_strength"] for t in done])
                entry["pooled"] = fit(sigma, tau)
                entry["seeds"] = {s: fit(sigma[[t["seed"] == s for t in done]], tau[[t["seed"] == s for t in done]])
                                  for s in range(1, args.seeds + 1) if sum(t["seed"] == s for t in done) >= 2}
                entry["servo_error_max"] = max(t["servo_error"] for t in done)
                entry["peaks_at_end"] = sum(bool(t["peak_at_end"]) for t in done)  # (ShearResult.peak_at_end)
                entry["particles"] = done[0]["particles"]
                p = entry["pooled"]
                print(f"| {args.condition} | {factor:g} | {1000 * side:.0f} mm ({entry['diameters']:.1f} d) | "
                      f"{entry['particles']} | {p['cohesion']:.0f} ± {p['cohesion_se']:.0f} | "
                      f"{p['friction_angle']:.1f} ± {p['friction_angle_se']:.1f} | "
                      f"{100 * entry['servo_error_max']:.2f} % | {entry['peaks_at_end']} of {len(done)} | {wall:.0f} s |",
                      flush=True)
            else:
                print(f"f {factor}, side {side}: {entry['failed']} of {len(tests)} tests failed: "
                      f"{[t.get('error') for t in tests if t['status'] != 'done'][:2]}", flush=True)
            record["batches"].append(entry)
            record["wall_s"] = time.perf_counter() - start
            tmp = out.with_suffix(".tmp")
            tmp.write_text(json.dumps(record, indent=1))
            tmp.replace(out)


if __name__ == "__main__":
    main()
