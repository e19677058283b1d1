"""Case T_narrow with SJKR cohesion between the particles, side by side with LIGGGHTS (issue 11,
acceptance 4, the SJKR part).

    python tools/run_t_narrow_sjkr.py [--steps 15000] [--k 7e5] [--device cpu] [--liggghts liggghts]
    python tools/run_t_narrow_sjkr.py --cohesion sjkr_reduce_off     # against LIGGGHTS' default, tangential_reduce off
    python tools/run_t_narrow_sjkr.py --evaluate WARPDEM.csv

The peers' T_narrow start state and blade (tools/run_t_narrow.py, ../shared/BENCHMARKS.md) with
``ContactLaw(cohesion="sjkr")`` and k = 7e5 J/m^3 on the particle-particle pair only: the bin walls
and the blade are a material of their own, equal to the soil in everything but k (0), with a
soil-wall pair entry of k = 0. LIGGGHTS does the same with tools/peers/t_narrow_sjkr/in.tool_sjkr:
``cohesion sjkr`` on the pair style, none on the fix wall/gran of the walls and the blade.
With ``--cohesion sjkr`` (the default) warpdem's friction cap sees the normal force after cohesion,
LIGGGHTS' ``tangential_reduce on``; with ``--cohesion sjkr_reduce_off`` the Hertz force alone, its
default ``off`` (the script's ``--treduce off`` reruns LIGGGHTS that way).

By default LIGGGHTS is not rerun: its force CSVs (one core, 15,000 steps, about 3 minutes each) are
read from tools/peers/t_narrow_sjkr/; ``--liggghts PATH`` reruns it on the same start state first
(the start state converted with shared/peers/tools/txt_to_data.py). The script prints the steady
(0.15-0.30 s) and early (0.005-0.029 s) window means of both codes and the relative deviation
(warpdem - LIGGGHTS)/|LIGGGHTS|; acceptance: the steady Fx and Fz within 5 %. The last line is one
JSON object.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time


HERE = os.path.dirname(os.path.abspath(__file__))
from warpdem.bench.case_t import (CASE_T_DT, CASE_T_SPEED, PEERS, WINDOWS, case_t_material, load_case_t, read_csv,
                                  window_mean, write_csv)

PEER_DIR = os.path.join(HERE, "peers", "t_narrow_sjkr")
LIGGGHTS_CSV = {tr: os.path.join(PEER_DIR, f"force_T_narrow_sjkr_treduce_{tr}_lig_np1.csv") for tr in ("on", "off")}
DEFAULT_CSV = os.path.join(tempfile.gettempdir(), "warpdem", "T_narrow_sjkr_force.csv")  # outside the project tree


def build(k: float, device="cpu", record_every: int = 50, cohesion: str = "sjkr"):
    """The T_narrow simulation with SJKR k [J/m^3] between particles, none against walls and blade; ``cohesion``:
    the part (sjkr: LIGGGHTS' tangential_reduce on; sjkr_reduce_off: its default, off)."""
    from warpdem import ContactLaw, ModelBuilder, Simulation
    from warpdem.interactions.tool import Tool, ToolMotion

    positions, radii, meta, vertices, triangles = load_case_t("T_narrow")
    soil = dataclasses.replace(case_t_material(), properties={"cohesion_energy_density": k})
    wall = dataclasses.replace(case_t_material(), name="caseS_wall")  # k = 0 (the part's default)
    b = ModelBuilder(gravity=(0.0, 0.0, -9.81))
    b.add_material(soil)
    b.add_material(wall)
    b.set_pair(soil.name, wall.name, friction=soil.friction, restitution=soil.restitution, cohesion_energy_density=0.0)
    b.add_particles(positions, radii, soil.name)
    b.add_box_walls((0.0, 0.0, 0.0), (meta["lx"], meta["ly"], meta["lz"]), wall.name, open_top=True)
    edge = (meta["xedge"], meta["ly"] / 2.0, float(vertices[:, 2].min()))
    tool = Tool("blade", vertices, triangles, wall.name, motion=ToolMotion(velocity=(CASE_T_SPEED, 0.0, 0.0)),
                reference_point=edge, record_every=record_every)
    sim = Simulation(b.finalize(device=device), dt=CASE_T_DT, contact=ContactLaw(cohesion=cohesion),
                     check_interval=500, interactions=[tool])
    return sim, tool


def run_liggghts(liggghts: str, steps: int, k: float, treduce: str) -> str:
    """Run LIGGGHTS on the peers' start state; returns the force CSV written into tools/peers/t_narrow_sjkr/."""
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "T_narrow.data")
        stem = os.path.join(PEERS, "data", "T_narrow")
        subprocess.run([sys.executable, os.path.join(PEERS, "tools", "txt_to_data.py"), stem + ".txt.xz",
                        stem + ".json", data], check=True, stdout=subprocess.DEVNULL)
        shutil.copy(stem + ".stl", os.path.join(tmp, "T_narrow.stl"))
        force = os.path.join(tmp, "force.txt")
        cmd = [liggghts, "-in", os.path.join(PEER_DIR, "in.tool_sjkr"), "-var", "datafile", data, "-var", "stlfile",
               os.path.join(tmp, "T_narrow.stl"), "-var", "nsteps", str(steps), "-var", "lx", "0.7", "-var", "ly", "0.12",
               "-var", "lz", "0.40", "-var", "kcoh", repr(k), "-var", "treduce", treduce, "-var", "forcefile", force,
               "-log", os.path.join(tmp, "log")]
        subprocess.run(cmd, check=True, cwd=tmp, stdout=subprocess.DEVNULL)
        rows = [line.split() for line in open(force) if line.strip() and not line.startswith("#")]
    out = LIGGGHTS_CSV[treduce]
    with open(out, "w") as f:
        f.write("time,Fx,Fy,Fz\n")
        for step, fx, fy, fz in rows:
            f.write(f"{int(step) * CASE_T_DT:.6f},{fx},{fy},{fz}\n")
    return out


def compare(time_s, force) -> dict:
    """Window means of warpdem and LIGGGHTS (each tangential_reduce CSV there is) and the deviations."""
    out = {}
    for label, (a, b) in WINDOWS.items():
        mean = window_mean(time_s, force, a, b)
        if mean is None:
            continue
        entry = {"window_s": [a, b], "Fx": round(float(mean[0]), 2), "Fz": round(float(mean[2]), 2)}
        for tr, path in LIGGGHTS_CSV.items():
            if not os.path.exists(path):
                continue
            ref = window_mean(*read_csv(path), a, b)
            dev = {k: (float(mean[i]) - float(ref[i])) / abs(float(ref[i])) for k, i in (("Fx", 0), ("Fz", 2))}
            entry[f"liggghts_treduce_{tr}"] = {"Fx": round(float(ref[0]), 2), "Fz": round(float(ref[2]), 2),
                                               "rel_dev": {k: round(v, 4) for k, v in dev.items()},
                                               "within_5pct": bool(all(abs(v) <= 0.05 for v in dev.values()))}
            print(f"{label} t = {a}-{b} s: warpdem Fx = {mean[0]:.1f} N, Fz = {mean[2]:.1f} N; LIGGGHTS "
                  f"(tangential_reduce {tr}) Fx = {ref[0]:.1f} N, Fz = {ref[2]:.1f} N; deviation Fx {dev['Fx']:+.1%}, "
                  f"Fz {dev['Fz']:+.1%}", file=sys.stderr)
        out[label] = entry
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=15000)
    p.add_argument("--k", type=float, default=7e5, help="cohesion energy density between particles [J/m^3]")
    p.add_argument("--device", default="cpu")
    p.add_argument("--cohesion", default="sjkr", choices=("sjkr", "sjkr_reduce_off"),
                   help="warpdem's part: sjkr (LIGGGHTS tangential_reduce on) or sjkr_reduce_off (its default, off)")
    p.add_argument("--csv", default=DEFAULT_CSV, help="warpdem's force CSV (default: the system's temporary folder)")
    p.add_argument("--liggghts", default=None, help="rerun LIGGGHTS (this executable) first")
    p.add_argument("--treduce", default="on", choices=("on", "off", "both"), help="LIGGGHTS' tangential_reduce to rerun")
    p.add_argument("--evaluate", default=None, help="only compare this warpdem force CSV (time,Fx,Fy,Fz)")
    args = p.parse_args(argv)
    if args.liggghts:
        for tr in (("on", "off") if args.treduce == "both" else (args.treduce,)):
            t0 = time.perf_counter()
            path = run_liggghts(args.liggghts, args.steps, args.k, tr)
            print(f"LIGGGHTS tangential_reduce {tr}: {time.perf_counter() - t0:.0f} s -> {path}", file=sys.stderr)
    if args.evaluate:
        print(json.dumps({"case": "T_narrow_sjkr", "csv": args.evaluate, **compare(*read_csv(args.evaluate))}))
        return 0
    import warp as wp
    wp.config.quiet = True
    wp.init()
    sim, tool = build(args.k, args.device, cohesion=args.cohesion)
    sim.step(1)
    start = time.perf_counter()
    sim.step(args.steps - 1)
    wall = time.perf_counter() - start
    write_csv(args.csv, tool)
    h = tool.force_history()
    n = sim.model.particle_count
    result = {"case": "T_narrow_sjkr", "cohesion": args.cohesion, "k": args.k, "n": n, "steps": args.steps, "device": str(sim.device),
              "wall_s": round(wall, 2), "ns_per_particle_step": round(1e9 * wall / (n * (args.steps - 1)), 1),
              "csv": args.csv}
    result.update(compare(h["time"], h["force"]))
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
