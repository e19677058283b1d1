"""GPU benchmarks (../shared/BENCHMARKS.md, "GPU"): case S at growing N, determinism, bytes moved.

    PYTHONPATH=$PWD python3 tools/bench_gpu.py [--sizes 100000 1000000 4000000 16000000] [--steps 2000]
        [--tool-cases | --only-tool-cases] [--pairs-once auto|on|off|both] [--t-steps N] [--sweep]

For each size: build case S (poly radii), warm up 50 steps (compiles and captures the
CUDA graph), then time --steps steps with wp.synchronize() around them. Also runs case S at
1M for 2,000 steps twice (``--determinism N STEPS``), the dense T_narrow for 2,000 steps twice and
with bonds for 1,000 steps twice (``--only-determinism``: just these), to check that positions, velocities and spins (and the tool force, the bonds) are
bitwise identical run to run, and estimates
the bytes each particle-step moves (from the measured neighbour and contact counts)
against the card's bandwidth. Prints a table and one JSON line per case.

``--tool-cases`` adds cases T and T_narrow (and bonded S); ``--only-tool-cases`` runs just those
(no S sweep, no determinism check). ``--pairs-once`` applies to the T / T_narrow runs (``both``:
each runs twice, pairs evaluated twice then once; the rows say which in "pairs_once").
``--t-steps N`` shortens those runs (and the bonded one, ``--bonded-n`` particles) to at most
N steps for quick timing: the mean force over the peers' window is then partial or null
("window_coverage" < 1). ``--sweep full|quick`` adds the paper-sized sweep run end to end
(tools/run_sweep_paper.py, in its own process; its JSON line is passed on).
``--reorder-every`` / ``--shuffle`` / ``--t-cases``: see --help.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import warp as wp

from warpdem.bench.case_s import CASE_S_BONDING_GAP, build_case_s, mouldboard_bonds
from warpdem.bench.case_t import build_case_t
from warpdem.bench.ncu import PEAK_BANDWIDTH
from warpdem.bench.profile import PAIRS_ONCE
from warpdem.interactions.bonds import Bonds

# peers' mean force of the particles on the tool over the steady window (shared/peers/results/summary.md) [N]
PEER_FORCE = {"T": {"window": (0.15, 0.40), "liggghts": (-61.7, -20.8)},
              "T_narrow": {"window": (0.15, 0.30), "liggghts": (-78.1, -29.5), "yade": (-78.7, -29.8)}}

def card_name(device) -> str:
    name = device.name
    for key in PEAK_BANDWIDTH:
        if key in name:
            return key
    return name


def bytes_per_particle_step(neighbors: float, contacts: float) -> float:
    """Memory traffic of one step per particle [B], counted from the kernels' loads and stores.

    contact_forces: own position, radius, wall mask, count (32 B); per list entry the
    index, the other radius and position, history probe (4 + 4 + 12 + 12 B); per
    contact a and b velocities, spins, masses, inertias, materials (2 x 36 B) and the
    history write (12 B); force and torque out (24 B). integrate_particles: mass,
    inertia, flag, force, torque, position, velocity, spin, reference position in
    (84 B), position, velocity, spin out (36 B).
    """
    return 32 + neighbors * 32 + contacts * 84 + 24 + 84 + 36


def run_size(n: int, steps: int, device) -> dict:
    t0 = time.perf_counter()
    sim = build_case_s(n, "poly", device)
    sim.step(50)
    wp.synchronize_device(device)
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim.step(steps)
    wp.synchronize_device(device)
    wall = time.perf_counter() - t0
    n = sim.model.particle_count
    counts = sim.state.neighbor_count.numpy()
    contacts = sim.contact_count() if n <= 4_000_000 else None
    per_particle = 2.0 * contacts / n if contacts is not None else float("nan")
    rate = n * steps / wall
    traffic = bytes_per_particle_step(float(counts.mean()), per_particle) if contacts is not None else None
    card = card_name(device)
    result = {
        "case": "S", "variant": "poly", "n": n, "steps": steps, "device": str(device), "card": card,
        "wall_s": round(wall, 4), "setup_s": round(setup, 2), "warm_up_steps": 50,
        "timed": "the steps only (kernel compilation, graph capture and 50 warm-up steps before, excluded)",
        "particle_steps_per_s": float(f"{rate:.4g}"), "ns_per_particle_step": round(1e9 / rate, 4),
        "rebuilds": sim.state.rebuild_count, "neighbor_capacity": sim.state.neighbor_capacity,
        "neighbors_per_particle": round(float(counts.mean()), 3),
        "contacts_per_particle": None if contacts is None else round(per_particle, 3),
        "card_memory_in_use_GB": round((device.total_memory - device.free_memory) / 1e9, 2) if device.is_cuda else None,
    }
    if traffic is not None:
        result["bytes_per_particle_step"] = round(traffic, 1)
        if card in PEAK_BANDWIDTH:
            result["bandwidth_floor_particle_steps_per_s"] = float(f"{PEAK_BANDWIDTH[card] / traffic:.4g}")
            result["fraction_of_floor"] = round(rate * traffic / PEAK_BANDWIDTH[card], 3)
    return result


def _rounded(value: float, digits: int = 2) -> float | None:
    """``round``, but None for NaN (strict JSON has no NaN)."""
    return None if not np.isfinite(value) else round(float(value), digits)


def run_case_t(case: str, steps: int, device, fine_tool: float | None = None, pairs_once: bool | None = None,
               reorder_every: int | None = None, shuffle: int | None = None) -> dict:
    """Case T or T_narrow from the peers' start state; mean tool force over the peers' steady window."""
    warm = min(50, steps // 2)  # steps untimed (compile, capture)
    t0 = time.perf_counter()
    sim, tool, _ = build_case_t(case, device, tool_resolution=fine_tool, pairs_once=pairs_once,
                                reorder_every=reorder_every, shuffle=shuffle)
    sim.step(warm)
    wp.synchronize_device(device)
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim.step(steps - warm)
    wp.synchronize_device(device)
    wall = time.perf_counter() - t0
    n = sim.model.particle_count
    rate = n * (steps - warm) / wall
    h = tool.force_history()
    lo, hi = PEER_FORCE[case]["window"]
    sel = (h["time"] >= lo - 1e-12) & (h["time"] <= hi + 1e-12)
    mean = h["force"][sel].mean(axis=0) if sel.any() else np.full(3, np.nan)
    coverage = float(np.clip((min(steps * sim.dt, hi) - lo) / (hi - lo), 0.0, 1.0))
    return {
        "case": case + ("_fine_tool" if fine_tool else ""), "n": n, "steps": steps, "pairs_once": sim.pairs_once,
        "reorder_every": sim.reorder_every, "reorders": sim.reorders, "shuffled": shuffle is not None,
        "device": str(device), "card": card_name(device), "triangles": len(tool.triangles),
        "wall_s": round(wall, 3), "setup_s": round(setup, 2),
        "particle_steps_per_s": float(f"{rate:.4g}"), "ns_per_particle_step": round(1e9 / rate, 4),
        "rebuilds": sim.state.rebuild_count, "neighbor_capacity": sim.state.neighbor_capacity,
        "window_s": [lo, hi], "window_coverage": round(coverage, 3),
        "mean_Fx_N": _rounded(mean[0]), "mean_Fz_N": _rounded(mean[2]),
        "peers": {k: v for k, v in PEER_FORCE[case].items() if k != "window"},
    }


def run_bonded_s(n: int, steps: int, device) -> dict:
    """Case S with the lattice's face neighbours bonded (mouldboard-case bonds), against unbonded."""
    out = {}
    for bonded in (False, True):
        bonds = Bonds(mouldboard_bonds(), gap=CASE_S_BONDING_GAP) if bonded else None
        sim = build_case_s(n, "poly", device, interactions=[bonds] if bonded else ())
        if bonded:
            bonds.create(sim)
        sim.step(50)
        wp.synchronize_device(device)
        t0 = time.perf_counter()
        sim.step(steps)
        wp.synchronize_device(device)
        wall = time.perf_counter() - t0
        out["bonded" if bonded else "plain"] = sim.model.particle_count * steps / wall
        if bonded:
            out["bonds"] = bonds.bond_count()
    return {"case": "S+bonds", "n": sim.model.particle_count, "steps": steps, "device": str(device),
            "card": card_name(device), "particle_steps_per_s_bonded": float(f"{out['bonded']:.4g}"),
            "particle_steps_per_s_plain": float(f"{out['plain']:.4g}"), "bonds": out["bonds"],
            "cost_vs_plain": round(out["plain"] / out["bonded"], 2)}


def _state(sim) -> tuple:
    return sim.positions(), sim.velocities(), sim.angular_velocities()


def _same(a: tuple, b: tuple) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(a, b))


def determinism(device, n=1_000_000, steps=2000) -> dict:
    """Case S run twice: positions, velocities and spins bitwise the same."""
    states = []
    for _ in range(2):
        sim = build_case_s(n, "poly", device)
        sim.step(steps)
        states.append(_state(sim))
    return {"check": "determinism", "case": "S", "n": sim.model.particle_count, "steps": steps,
            "compared": "positions, velocities, spins", "identical": _same(*states)}


def determinism_dense(device, steps=2000, bonded: bool = False) -> dict:
    """T_narrow with the peers' bed and blade run twice (with ``bonded``: bonds between all touching spheres
    too): positions, velocities, spins, the tool force history (and bond states) bitwise the same (the GPU
    default for this bed is the slot path, bonds included). The bonded bed is far stiffer: past about 1,900
    steps the blade crushes it into the overlap guard, so that check runs 1,000 steps."""
    runs = []
    for _ in range(2):
        bonds = Bonds(mouldboard_bonds(), gap=0.0005) if bonded else None
        sim, tool, _ = build_case_t("T_narrow", device, interactions=[bonds] if bonded else [])
        if bonded:
            bonds.create(sim)
        sim.step(steps)
        runs.append((*_state(sim), tool.force_history()["force"], *([bonds.report()["state"]] if bonded else []),
                     sim.contact_path))
    path = runs[0][-1]
    same = _same(runs[0][:-1], runs[1][:-1])
    return {"check": "determinism", "case": "T_narrow+bonds" if bonded else "T_narrow", "contact_path": path,
            "steps": steps, "compared": "positions, velocities, spins, tool force history"
            + (", bond states" if bonded else ""), "identical": same}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", type=int, nargs="+", default=[100_000, 1_000_000, 4_000_000, 16_000_000])
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--device", default="cuda:0")
    p.add_argument("--tests", action="store_true", help="also run the physics tests on this device")
    p.add_argument("--tool-cases", action="store_true",
                   help="also case T (20,000 steps), T_narrow (15,000 steps, and with a 56k-triangle blade) "
                        "and bonded case S at 1M (needs the peers' data: WARPDEM_PEERS)")
    p.add_argument("--only-tool-cases", action="store_true",
                   help="just the --tool-cases runs: no case-S size sweep, no determinism check")
    p.add_argument("--pairs-once", choices=["auto", "on", "off", "both"], default="auto",
                   help="Simulation(pairs_once=...) of the T / T_narrow runs; both: each runs off, then on")
    p.add_argument("--t-steps", type=int, default=None,
                   help="at most this many steps in each tool-case run (T, T_narrow, bonded S; quick timing: "
                        "the window mean is then partial or null)")
    p.add_argument("--sweep", choices=["full", "quick"], default=None,
                   help="also the paper-sized sweep run end to end (tools/run_sweep_paper.py, quick: its --quick "
                        "set-up; its JSON line is passed on)")
    p.add_argument("--reorder-every", type=int, nargs="+", default=[-1],
                   help="Simulation(reorder_every=...) of the T / T_narrow runs, one run per value (-1: the default)")
    p.add_argument("--shuffle", type=int, default=None,
                   help="T / T_narrow: list the particles in a random order of this seed first")
    p.add_argument("--bonded-n", type=int, default=1_000_000, help="particles of the bonded case-S run (0: none)")
    p.add_argument("--determinism", type=int, nargs=2, default=[1_000_000, 2000], metavar=("N", "STEPS"),
                   help="case S run twice at N particles for STEPS steps, compared bit for bit (then T_narrow "
                        "2,000 steps and T_narrow with bonds 1,000 steps, twice each)")
    p.add_argument("--only-determinism", action="store_true", help="just the determinism checks")
    p.add_argument("--t-cases", nargs="+", default=["T_narrow", "T", "T_narrow_fine", "T_narrow_3000"],
                   choices=["T_narrow", "T", "T_narrow_fine", "T_narrow_3000"],
                   help="which tool-case runs (T_narrow 15,000 steps, T 20,000, T_narrow with a 56k-triangle "
                        "blade 3,000, T_narrow 3,000)")
    args = p.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING  # no greeting or module-load lines among the JSON lines
    wp.init()
    device = wp.get_device(args.device)
    print(f"device {device} ({device.name})", file=sys.stderr)
    rows = []
    if args.only_determinism:
        print(json.dumps(determinism(device, *args.determinism)), flush=True)
        print(json.dumps(determinism_dense(device, steps=2000)), flush=True)
        print(json.dumps(determinism_dense(device, steps=1000, bonded=True)), flush=True)
        return 0
    for n in ([] if args.only_tool_cases else args.sizes):
        try:
            row = run_size(n, args.steps, device)
        except Exception as exc:  # out of memory on the card: report it and go on
            row = {"case": "S", "n": n, "error": f"{type(exc).__name__}: {exc}"}
        rows.append(row)
        print(json.dumps(row), flush=True)
    if not args.only_tool_cases:
        print(json.dumps(determinism(device, *args.determinism)), flush=True)
        print(json.dumps(determinism_dense(device, steps=2000)), flush=True)
        print(json.dumps(determinism_dense(device, steps=1000, bonded=True)), flush=True)
    if args.tool_cases or args.only_tool_cases:
        pairs = [False, True] if args.pairs_once == "both" else [PAIRS_ONCE[args.pairs_once]]

        def t_steps(steps: int) -> int:
            return steps if args.t_steps is None else max(1, min(steps, args.t_steps))

        reorders = [None if every < 0 else every for every in args.reorder_every]
        cases = {"T_narrow": ("T_narrow", 15_000, None), "T": ("T", 20_000, None),
                 "T_narrow_fine": ("T_narrow", 3_000, 0.00106), "T_narrow_3000": ("T_narrow", 3_000, None)}
        jobs = [lambda po=po, case=case, steps=steps, fine=fine, every=every:
                run_case_t(case, t_steps(steps), device, fine, po, every, args.shuffle)
                for case, steps, fine in (cases[name] for name in args.t_cases)
                for po in pairs for every in reorders]
        if args.bonded_n > 0:
            jobs.append(lambda: run_bonded_s(args.bonded_n, t_steps(2000), device))
        for job in jobs:
            try:
                row = job()
            except Exception as exc:
                row = {"error": f"{type(exc).__name__}: {exc}"}
            print(json.dumps(row), flush=True)
    if args.sweep:
        command = [sys.executable, str(Path(__file__).resolve().parent / "run_sweep_paper.py"), "--device", str(device)]
        done = subprocess.run(command + (["--quick"] if args.sweep == "quick" else []), capture_output=True, text=True)
        last = done.stdout.strip().splitlines()[-1:] or [""]
        print(last[0] if done.returncode == 0 else json.dumps(
            {"case": "sweep_paper", "error": f"exit {done.returncode}: {done.stderr.strip()[-500:]}"}), flush=True)
    if rows:
        print("\n| N | steps | wall s | particle-steps/s | ns/p-step | B/p-step | of floor |", file=sys.stderr)
    for r in rows:
        if "error" in r:
            print(f"| {r['n']:,} | - | - | {r['error']} | | | |", file=sys.stderr)
            continue
        print(f"| {r['n']:,} | {r['steps']} | {r['wall_s']} | {r['particle_steps_per_s']:.3g} | "
              f"{r['ns_per_particle_step']} | {r.get('bytes_per_particle_step', '-')} | "
              f"{r.get('fraction_of_floor', '-')} |", file=sys.stderr)
    if args.tests:
        env = dict(__import__("os").environ, WARPDEM_TEST_DEVICE=str(device))
        code = subprocess.call([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests"], env=env)
        print(json.dumps({"check": "physics tests on " + str(device), "exit_code": code}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
