"""Cross-code data for the calibration loop: the CI blade design (warpdem.bench.blade_ci) run by LIGGGHTS.

    python tools/liggghts_blade_data.py -o out/lig_plain [--seeds 11,12,13] [--mur 0.0] [--ced 0.0] [--warpdem] \
        [--liggghts liggghts]
    python tools/liggghts_blade_data.py -o out/lig_plain --calibrate [--cache DIR] [--workers 2]

The scene is the CI blade's with LIGGGHTS' tangential rule, ``history_stick``
(warpdem.bench.blade_ci.liggghts_law_scene).
For each bed (settled by warpdem from ``bed.seed`` = each of ``--seeds``, seeds the loop's replicates do not use)
and each of the 8 conditions (depth x rake x speed of ``DESIGN``), the bed less the spheres the blade overlaps at its
start, and the blade's triangles at that start, are written as a LIGGGHTS data file and an STL, and LIGGGHTS
3.8.0 runs tools/peers/blade_ci/in.blade: Hertz-Mindlin with history (the same E, nu, restitution and friction
per type pair as the scene: soil 1, steel 2 for the bin walls and the blade), dt 5e-5 s, the blade moved at the
condition's speed over the scene's own travel (0.17 m), its force the mean of each block of 10 steps (as warpdem
records it). ``--mur`` > 0 adds LIGGGHTS' ``rolling_friction epsd2`` between soil particles (coefficientRollingFriction
mu_r soil-soil, 0 against steel): an effect the scene does not declare, in another code's own formulation
(PHYSICS.md: LIGGGHTS' epsd2 keeps the stored torque in the world frame; warpdem's rotates it onto the tangent plane).
``--rolling-model cdt`` takes LIGGGHTS' constant directional torque model instead (``--warpdem`` runs warpdem's
``constant_torque_liggghts``, that formulation): the loop's rolling resistance is epsd2, so such data ask it to name
the effect across formulations.
``--soil-mu`` sets the soil-soil friction of the blade's run (the bed settled by warpdem at the scene's 0.5, as the
loop's own runs of a soil-friction level keep their beds). ``--tool-mu`` sets the soil-steel friction (the
blade's and the walls', one material in both codes; the scene's 0.5
else). ``--ced`` > 0 adds LIGGGHTS' ``cohesion sjkr`` between soil particles (cohesionEnergyDensity [J/m^3] soil-soil, 0
against steel), with LIGGGHTS'
default ``tangential_reduce off`` (friction capped by the normal model's force alone): warpdem's ``sjkr_reduce_off``,
the loop's cohesion effect where a scene has no SJKR part (warpdem.calibration.effects). ``--gradient`` > 0 makes
that cohesion rise with depth below the bed's surface (``--depth-max``: constant below that depth): each sphere an
atom type of its depth's layer, as warpdem.scene.profile layers a profiled soil (one type a layer, the steel the
last; a contact of two layers the mean of their k); the loop is not told (its candidate is ``cohesion_gradient``).

Writes ``measured.csv`` (the loop's data format: conditions, units row, draught and vertical force [N] as the
sweep measures them, means over the second half of the travel; the mean over the beds, and where there are more
than one, ``_sd`` columns: the pooled relative sd between the beds of a condition, of their mean: the data's own
realisation noise, which a single realisation would leave out and the loop could then take for a signal),
``runs.csv`` (every run; with ``--warpdem`` warpdem's own means on the very same start states beside LIGGGHTS', with
the same effect switched on: :func:`same_physics`)
and each run's files in ``runs/``.

``--calibrate`` then runs the calibration loop on ``measured.csv`` (made first if it is not there) with that
scene (``--declare PATH=VALUE``: a setting of it, e.g. ``contact.rolling=constant_torque`` to declare the data's
rolling formulation; ``--report``: the report folder's name), as tests/test_calibration.py does with the CI blade's
own (3 replicates, fit_top 2, every candidate of the
library competing; ``--no-recheck-outliers``: without its step-1 recheck), into ``OUT/calibration``, and prints its
verdict as a last JSON line.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
INPUT = HERE / "peers" / "blade_ci" / "in.blade"
ROLLING_MODELS = {"epsd2": "epsd2", "cdt": "constant_torque_liggghts"}  # LIGGGHTS' rolling model -> warpdem's part


def write_data_file(path: Path, positions, radii, velocities, angular_velocities, density: float, box,
                    types=None, type_count: int = 2) -> None:
    """A LIGGGHTS read_data file (atom_style granular: id type diameter density x y z; then the Velocities
    section: id vx vy vz wx wy wz): atom types ``types`` (N,) (None: all 1), ``type_count`` of them (the last the
    steel of walls and blade); ``box`` the domain ((xlo, xhi), (ylo, yhi), (zlo, zhi)) [m]."""
    types = np.ones(len(radii), dtype=int) if types is None else np.asarray(types, dtype=int)
    lines = ["LIGGGHTS data file from tools/liggghts_blade_data.py", "", f"{len(radii)} atoms",
             f"{type_count} atom types", ""]
    lines += [f"{lo:.9g} {hi:.9g} {a}lo {a}hi" for (lo, hi), a in zip(box, "xyz")]
    lines += ["", "Atoms", ""]
    lines += [f"{i} {t} {2.0 * r:.10g} {density:.10g} {x:.10g} {y:.10g} {z:.10g}"
              for i, (t, r, (x, y, z)) in enumerate(zip(types, radii, positions), 1)]
    lines += ["", "Velocities", ""]
    lines += [f"{i} {v[0]:.10g} {v[1]:.10g} {v[2]:.10g} {w[0]:.10g} {w[1]:.10g} {w[2]:.10g}"
              for i, (v, w) in enumerate(zip(velocities, angular_velocities), 1)]
    path.write_text("\n".join(lines) + "\n")


def material_tables(soil_k: list, mur: float, mut: float, mus: float = 0.5) -> str:
    """The ``fix property/global`` lines in.blade includes: atom types 1..L the soil's (one a layer of a soil profile
    whose soil-soil cohesion energy density is ``soil_k[l]`` [J/m^3]; one type without a profile), type L + 1 steel
    (bin walls and blade). The values are the CI blade scene's (soil E 5e7 Pa, steel 2e11, nu 0.3; restitution 0.3
    soil-soil and soil-steel, 0.5 steel-steel; friction ``mus`` soil-soil (the scene's 0.5), 0.5 steel-steel, ``mut``
    soil-steel), rolling
    friction ``mur`` soil-soil, and a contact of layers l and m k = (k_l + k_m) / 2, as warpdem.scene.profile
    mixes them; 0 against steel."""
    n = len(soil_k) + 1
    steel = n - 1

    def table(value) -> str:
        return " ".join(repr(float(value(i, j))) for i in range(n) for j in range(n))

    def soil_soil(inside, steel_steel, soil_steel):
        return lambda i, j: inside(i, j) if max(i, j) < steel else (steel_steel if i == j else soil_steel)

    lines = [
        "fix m1 all property/global youngsModulus peratomtype " + " ".join(["5.e7"] * (n - 1) + ["2.e11"]),
        "fix m2 all property/global poissonsRatio peratomtype " + " ".join(["0.3"] * n),
        f"fix m3 all property/global coefficientRestitution peratomtypepair {n} "
        + table(soil_soil(lambda i, j: 0.3, 0.5, 0.3)),
        f"fix m4 all property/global coefficientFriction peratomtypepair {n} "
        + table(soil_soil(lambda i, j: mus, 0.5, mut)),
        f"fix m5 all property/global coefficientRollingFriction peratomtypepair {n} "
        + table(soil_soil(lambda i, j: mur, 0.0, 0.0)),
        f"fix m6 all property/global cohesionEnergyDensity peratomtypepair {n} "
        + table(soil_soil(lambda i, j: 0.5 * (soil_k[i] + soil_k[j]), 0.0, 0.0)),
    ]
    return "\n".join(lines) + "\n"


def write_stl(path: Path, vertices, triangles) -> None:
    """An ASCII STL of the triangles (LIGGGHTS reads ASCII)."""
    out = ["solid blade"]
    for tri in np.asarray(triangles):
        a, b, c = (np.asarray(vertices[k], dtype=np.float64) for k in tri)
        n = np.cross(b - a, c - a)
        n = n / (np.linalg.norm(n) or 1.0)
        out += [f"facet normal {n[0]:.9g} {n[1]:.9g} {n[2]:.9g}", "outer loop"]
        out += [f"vertex {p[0]:.10g} {p[1]:.10g} {p[2]:.10g}" for p in (a, b, c)]
        out += ["endloop", "endfacet"]
    out.append("endsolid blade")
    path.write_text("\n".join(out) + "\n")


def window_means(force_file: Path, dt: float, duration: float) -> dict:
    """Means over the second half of the run (the sweep's default travel window, in time) of the draught
    (-Fx) and vertical force (Fz) [N] of the particles on the blade, from LIGGGHTS' ave/time file."""
    rows = np.loadtxt(force_file, comments="#", ndmin=2)
    t = rows[:, 0] * dt
    sel = (t > 0.5 * duration + 1e-12) & (t <= duration + 1e-12)
    return {"draught": float(-rows[sel, 1].mean()), "vertical": float(rows[sel, 3].mean()), "samples": int(sel.sum())}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-o", "--out", required=True)
    p.add_argument("--seeds", default="11,12,13", help="bed.seed of the data's beds, comma separated (the loop's "
                   "replicates use 1-3); the data are their mean, with _sd from their spread where more than one")
    p.add_argument("--mur", type=float, default=0.0, help="soil-soil rolling friction of LIGGGHTS' epsd2 (0: none)")
    p.add_argument("--rolling-model", choices=ROLLING_MODELS, default="epsd2",
                   help="LIGGGHTS' rolling friction model of --mur: epsd2 (default) or cdt (constant directional "
                        "torque)")
    p.add_argument("--tool-mu", type=float, default=None,
                   help="soil-steel friction (the blade's and the bin walls', one material in LIGGGHTS as in the "
                        "scene; default the scene's)")
    p.add_argument("--soil-mu", type=float, default=0.5,
                   help="soil-soil friction of the blade's run (the scene's 0.5; the bed is settled at the scene's)")
    p.add_argument("--ced", type=float, default=0.0,
                   help="soil-soil cohesion energy density of LIGGGHTS' cohesion sjkr [J/m^3] (0: none)")
    p.add_argument("--gradient", type=float, default=0.0,
                   help="soil-soil cohesion rising with depth [J/m^3 per m] (0: none): LIGGGHTS' cohesion sjkr with "
                        "the soil in depth layers, one atom type each (warpdem.scene.profile's layers and values)")
    p.add_argument("--depth-max", type=float, default=None,
                   help="with --gradient: the depth [m] below which k stays constant (default: none)")
    p.add_argument("--liggghts", default="liggghts")
    p.add_argument("--warpdem", action="store_true", help="also run warpdem on each start state (runs.csv)")
    p.add_argument("--calibrate", action="store_true", help="run the calibration loop on measured.csv")
    p.add_argument("--cache", help="the loop's run cache (default OUT/cache; share it between data sets)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--declare", action="append", default=[], metavar="PATH=VALUE",
                   help="with --calibrate: a setting of the scene the loop is given (repeatable), e.g. "
                        "contact.rolling=constant_torque to declare the data's rolling formulation at mu_r 0")
    p.add_argument("--report", default="calibration", help="with --calibrate: the report's folder under OUT")
    p.add_argument("--recheck-outliers", action=argparse.BooleanOptionalAction, default=True,
                   help="the loop's outlier recheck (docs/calibration.md; on by default, as in the loop)")
    args = p.parse_args(argv)
    out = Path(args.out)
    if not (out / "measured.csv").exists():
        make_data(args, out)
    if args.calibrate:
        declared = dict(text.split("=", 1) for text in args.declare)
        calibrate_data(out, Path(args.cache) if args.cache else out / "cache", args.workers, args.recheck_outliers,
                       declared, args.report)
    return 0


def calibrate_data(out: Path, cache: Path, workers: int, recheck: bool, declared: dict | None = None,
                   report: str = "calibration") -> None:
    """The calibration loop on ``out/measured.csv`` (see the module docstring), with the scene's ``declared``
    settings (scene path -> value as text), into ``out/report``."""
    from warpdem.bench.blade_ci import liggghts_law_scene
    from warpdem.calibration import calibrate
    from warpdem.sweep.plan import plan_of

    scene = liggghts_law_scene()
    # the declared settings checked and typed as a sweep's are (errors name the path), then given to the loop as the
    # settings of every run: they are part of the scene it calibrates
    settings = plan_of(scene, list(declared), [declared]).conditions[0] if declared else None
    start = time.perf_counter()
    result = calibrate(out / "measured.csv", scene, out / report, settings=settings, replicates=3, workers=workers,
                       cache=cache, fit_top=2, overwrite=True, recheck_outliers=recheck,
                       progress=lambda t: print("  ", t, flush=True))
    print(json.dumps({"verdict": result.verdict, "chosen_effect": result.chosen_effect,
                      "parameters": {p: v["value"] for p, v in result.parameters.items()},
                      "chi2_null": result.design["chi2_null"], "dof_null": result.design["dof_null"],
                      "chi2_final": result.design["chi2_final"], "dof_final": result.design["dof_final"],
                      "indistinguishable": [i["effects"] for i in result.indistinguishable],
                      "ranking": [(r["effect"], round(r["delta_bic"], 1)) for r in result.ranking[:4]],
                      "combinations": [{k: c.get(k) for k in ("effects", "values", "chi2", "single_chi2",
                                                               "delta_bic_real", "stopped")}
                                       for c in result.combinations],
                      "runs": result.runs, "runs_made": result.runs_made,
                      "wall_s": round(time.perf_counter() - start, 1)}))


def make_data(args, out: Path) -> None:
    """The LIGGGHTS runs of the design on every bed, and measured.csv (see the module docstring)."""
    import warp as wp

    wp.config.quiet = True
    from warpdem.bench.blade_ci import DESIGN, liggghts_law_scene

    seeds = [int(v) for v in str(args.seeds).split(",") if v.strip()]
    base = liggghts_law_scene()
    tool_mu = tool_friction(base, args)
    rows = [row for seed in seeds for row in run_bed(args, out, base, DESIGN, seed)]
    factors = list(DESIGN)
    conditions = list(dict.fromkeys(tuple(r[f] for f in factors) for r in rows))  # in the design's order
    values = {q: np.array([[r[f"liggghts_{q}"] for r in rows if tuple(r[f] for f in factors) == c] for c in conditions])
              for q in ("draught", "vertical")}  # (conditions, beds) [N]
    means = {q: v.mean(axis=1) for q, v in values.items()}
    sd = {}
    if len(seeds) > 1:  # the data's own realisation noise: the pooled relative sd between beds, of a mean of them
        for q, v in values.items():
            relative = np.sqrt(np.mean((v.std(axis=1, ddof=1) / v.mean(axis=1)) ** 2))
            sd[q] = relative * means[q] / math.sqrt(len(seeds))
    with open(out / "measured.csv", "w", newline="") as fh:
        fh.write(f"# The CI blade design (warpdem.bench.blade_ci) run by LIGGGHTS 3.8.0 on warpdem's beds of seeds "
                 f"{','.join(map(str, seeds))}, their mean; soil-soil {args.rolling_model} rolling friction "
                 f"{args.mur:g}, "
                 f"soil-steel friction {tool_mu:g}, soil-soil friction {args.soil_mu:g}, "
                 f"soil-soil sjkr cohesion energy density {args.ced:g} J/m^3"
                 + (f" rising {args.gradient:g} J/m^3 per m with depth"
                    + ("" if args.depth_max is None else f" to {args.depth_max:g} m") if args.gradient > 0 else "")
                 + ("; _sd: the pooled relative sd between the beds, of their mean" if sd else "")
                 + " (tools/liggghts_blade_data.py)\n")
        w = csv.writer(fh)
        quantities = [q for q in ("draught", "vertical") for q in ([q, f"{q}_sd"] if sd else [q])]
        w.writerow(factors + quantities)
        w.writerow(["m", "deg", "m/s"] + ["N"] * len(quantities))
        for k, c in enumerate(conditions):
            cells = []
            for q in ("draught", "vertical"):
                cells += [f"{means[q][k]:.6g}"] + ([f"{sd[q][k]:.6g}"] if sd else [])
            w.writerow(list(c) + cells)
    with open(out / "runs.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(json.dumps({"out": str(out), "runs": len(rows), "mur": args.mur, "rolling": args.rolling_model,
                      "ced": args.ced, "gradient": args.gradient, "depth_max": args.depth_max,
                      "tool_mu": tool_mu, "soil_mu": args.soil_mu, "seeds": seeds,
                      "relative_sd_of_one_bed": {q: float(sd[q][0] / means[q][0] * math.sqrt(len(seeds)))
                                                 for q in sd},
                      "liggghts_wall_s": round(sum(r["liggghts_wall_s"] for r in rows), 1)}))


def same_physics(scene, args) -> dict:
    """The scene settings that give warpdem LIGGGHTS' contact law and the effects LIGGGHTS is given, for
    ``--warpdem``'s runs on the same start states: the tangential part ``history_stick`` (LIGGGHTS' ``tangential
    history``: the dashpot while sticking only), ``--mur``: epsd2 rolling friction between soil particles;
    ``--ced``: SJKR cohesion between soil particles with LIGGGHTS' default friction cap, ``sjkr_reduce_off``,
    none against steel."""
    out = {"contact.tangential": "history_stick"}
    if args.mur > 0.0:
        out.update({"contact.rolling": ROLLING_MODELS[args.rolling_model], "soil.rolling_friction": args.mur})
    if args.tool_mu is not None:
        out[f"pairs.{scene.soil.name}_{scene.tools[0].material.name}.friction"] = args.tool_mu
    if args.soil_mu != 0.5:
        out["soil.friction"] = args.soil_mu
    if args.ced > 0.0 or args.gradient > 0.0:
        out.update({"contact.cohesion": "sjkr_reduce_off", "soil.cohesion_energy_density": args.ced,
                    f"pairs.{scene.soil.name}_{scene.tools[0].material.name}.cohesion_energy_density": 0.0})
    if args.gradient > 0.0:
        out["profile.cohesion_gradient"] = args.gradient
        if args.depth_max is not None:
            out["profile.depth_max"] = args.depth_max
    return out


def soil_types(scene, args, carved) -> tuple:
    """The LIGGGHTS atom type of each sphere of ``carved`` (the bed less the spheres the blade overlaps) and the soil
    types' cohesion energy densities [J/m^3]: one soil type (k = ``--ced``) without ``--gradient``; with it, a type a
    layer of the soil profile (warpdem.scene.profile: each sphere in its depth's layer below the bed's surface, as
    warpdem's runs on a shared bed take them as the tools start)."""
    from warpdem.scene import profile
    from warpdem.sweep.plan import scene_for

    if args.gradient <= 0.0:
        return None, [args.ced]
    profiled = scene_for(scene, same_physics(scene, args))
    layers = profile.particle_layers(profiled, carved.positions, carved.surface)
    return layers + 1, [profile.layer_energy_density(profiled, k) for k in range(profile.layer_count(profiled))]


def tool_friction(scene, args) -> float:
    """The soil-steel friction LIGGGHTS is given: ``--tool-mu``, else the scene's soil-tool pair's (that of the bin
    walls too: one material, steel, in both codes)."""
    from warpdem.scene.paths import get_parameter

    if args.tool_mu is not None:
        return float(args.tool_mu)
    return float(get_parameter(scene, f"pairs.{scene.soil.name}_{scene.tools[0].material.name}.friction"))


def run_bed(args, out: Path, base, design: dict, seed: int) -> list:
    """LIGGGHTS (and with ``--warpdem`` warpdem) on the bed of ``seed``, every condition of ``design``: rows."""
    from warpdem.bench.blade_ci import condition_scene, run_second_half_means
    from warpdem.calibration.synthetic import full_design
    from warpdem.scene.build import build_simulation, make_bed

    base = dataclasses.replace(base, bed=dataclasses.replace(base.bed, seed=seed))
    bed = make_bed(base, device="cpu")
    rows = []
    for k, condition in enumerate(full_design(design)):
        scene = condition_scene(base, condition, same_physics(base, args) if args.warpdem else None)
        sim, tools, carved = build_simulation(scene, bed, device="cpu")
        tool = tools[0]
        run = out / "runs" / f"seed_{seed}" / f"run_{k:03d}"
        run.mkdir(parents=True, exist_ok=True)
        vertices = np.asarray(tool.vertices, dtype=np.float64)
        # the domain holds the bin and the blade over its whole travel (a raked blade starts partly behind x = 0;
        # LIGGGHTS stops on a mesh outside its domain); the bin's walls are the planes x = 0, lx, y = 0, ly, z = 0
        box = ((min(0.0, float(vertices[:, 0].min()) - 0.01), scene.bin.length), (0.0, scene.bin.width),
               (0.0, max(scene.bin.height, float(vertices[:, 2].max()) + 0.01)))
        radii = sim.model.particle_radius.numpy()
        types, soil_k = soil_types(base, args, carved)
        write_data_file(run / "bed.data", sim.positions(), radii, sim.velocities(), sim.angular_velocities(),
                        scene.soil.density, box, types, len(soil_k) + 1)
        (run / "materials.in").write_text(material_tables(soil_k, args.mur, tool_friction(base, args), args.soil_mu))
        write_stl(run / "blade.stl", vertices, tool.triangles)
        # the run as warpdem makes it: whole output intervals (a duration of 0.085 s runs to 0.09 s), and the
        # sweep's window the second half of that travel (warpdem.sweep.measures.default_window)
        steps = scene.run.frame_count * scene.run.steps_per_frame
        duration = steps * scene.run.dt
        cmd = [args.liggghts, "-in", str(INPUT), "-log", "log.liggghts"]  # (LIGGGHTS 3.8.0 crashes with -screen none)
        for name, value in (("datafile", "bed.data"), ("stlfile", "blade.stl"), ("forcefile", "force.txt"),
                            ("nsteps", steps), ("vtool", condition["tool.speed"]), ("lx", scene.bin.length),
                            ("ly", scene.bin.width), ("mur", args.mur), ("rolling", args.rolling_model),
                            ("cohesive", int(max(soil_k) > 0.0)), ("matfile", "materials.in"),
                            ("steel", len(soil_k) + 1)):
            cmd += ["-var", name, str(value)]
        start = time.perf_counter()
        with open(run / "screen.txt", "w") as screen:
            subprocess.run(cmd, check=True, cwd=run, stdout=screen, stderr=subprocess.STDOUT)
        wall = time.perf_counter() - start
        means = window_means(run / "force.txt", scene.run.dt, duration)
        row = {**condition, "seed": seed, "spheres": len(radii), "steps": steps,
               "liggghts_draught": means["draught"], "liggghts_vertical": means["vertical"],
               "samples": means["samples"], "liggghts_wall_s": round(wall, 2)}
        if args.warpdem:
            own = run_second_half_means(sim, tool, scene)
            row["warpdem_draught"], row["warpdem_vertical"] = own["draught"], own["vertical"]
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


if __name__ == "__main__":
    raise SystemExit(main())
