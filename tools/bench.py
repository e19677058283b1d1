"""Benchmarks of ../shared/BENCHMARKS.md on the CPU or a GPU.

    python tools/bench.py --case S --n 30000 --steps 2000 --device cpu
    python tools/bench.py --case S --n 30000 --steps 2000 --bonds   # with and without parallel bonds

Only the stepping loop is timed (set-up, kernel compilation and 50 warm-up steps
are excluded, as in the peers' figures). The last line printed is one JSON object
with case, n, steps, device, wall_s, ns_per_particle_step and the run report.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import warp as wp

from warpdem import ContactLaw, Material, ModelBuilder, Simulation
from warpdem.bonds import BondParameters, Bonds
from warpdem.packing import box_for_lattice, lattice_bed

# case S lattices of shared/peers (spacing 10.5 mm): N -> (nx, ny, nz)
CASE_S_LATTICES = {10_000: (20, 20, 25), 30_000: (30, 40, 25), 100_000: (40, 50, 50)}
CASE_S_SPACING = 0.0105  # [m]
CASE_S_DT = 2e-5  # [s]
# bonded variant: the lattice's face neighbours are 0-3.0 mm apart (radii 4-5 mm, jitter
# 0.25 mm), its diagonals at least 4.0 mm: a 3.5 mm bonding gap bonds the six face neighbours
CASE_S_BONDING_GAP = 3.5e-3  # [m]


def mouldboard_bonds() -> BondParameters:
    """Bonds of the mouldboard case (shared/CASES.md 3, seed 002): S_n = S_t = 5e7 Pa/m,
    sigma_c = tau_c = 3e6 Pa; the paper gives no radius multiplier, lambda = 1 is chosen."""
    return BondParameters(normal_stiffness=5e7, shear_stiffness=5e7, normal_strength=3e6, shear_strength=3e6,
                          radius_multiplier=1.0)


def case_s_material() -> Material:
    """Case S particles and walls: rho 2600 kg/m^3, E 5e7 Pa, nu 0.3, e 0.3, mu 0.5."""
    return Material("caseS", density=2600.0, youngs_modulus=5e7, poisson_ratio=0.3, friction=0.5, restitution=0.3)


def case_s_lattice(n: int) -> tuple[int, int, int]:
    """The peers' lattice for n, or a near-cubic 4:5:5 block of about n sites for other sizes."""
    if n in CASE_S_LATTICES:
        return CASE_S_LATTICES[n]
    side = (n / 100.0) ** (1.0 / 3.0)
    return (max(1, round(4 * side)), max(1, round(5 * side)), max(1, round(5 * side)))


def build_case_s(n: int, variant: str, device, seed: int = 4242, skin: float | None = None,
                 interactions=()) -> Simulation:
    counts = case_s_lattice(n)
    r_min = 0.004 if variant == "poly" else 0.005
    positions, radii = lattice_bed(counts, CASE_S_SPACING, r_min, 0.005, seed=seed)
    lower, upper = box_for_lattice(counts, CASE_S_SPACING)
    builder = ModelBuilder(gravity=(0.0, 0.0, -9.81))
    mat = builder.add_material(case_s_material())
    builder.add_particles(positions, radii, mat)
    builder.add_box_walls(lower, upper, mat)
    model = builder.finalize(device=device)
    return Simulation(model, dt=CASE_S_DT, contact=ContactLaw(normal="hertz", tangential="history"), skin=skin,
                      interactions=interactions)


def run_case_s(args, bonded: bool = False) -> dict:
    t0 = time.perf_counter()
    bonds = Bonds(mouldboard_bonds(), gap=CASE_S_BONDING_GAP) if bonded else None
    sim = build_case_s(args.n, args.variant, args.device, skin=args.skin, interactions=[bonds] if bonded else ())
    if bonded:
        bonds.create(sim)  # at the start: the bonded lattice falls as one body
    sim.step(50)  # compiles the kernels and captures the 50-step graph that the timed loop replays
    setup = time.perf_counter() - t0
    wp.synchronize_device(sim.device)
    t0 = time.perf_counter()
    sim.step(args.steps)
    wp.synchronize_device(sim.device)
    wall = time.perf_counter() - t0
    n = sim.model.particle_count
    report = sim.report()
    extra = {}
    if bonded:
        bond_report = bonds.report()
        extra = {"bonds": bond_report["bonds"], "bonds_intact_end": bond_report["intact"]}
    return {
        "case": "S" + ("+bonds" if bonded else ""), "variant": args.variant, "n": n, "steps": args.steps, "device": str(sim.device),
        "wall_s": round(wall, 4), "setup_s": round(setup, 2),
        "ns_per_particle_step": round(1e9 * wall / (n * args.steps), 2),
        "particle_steps_per_s": round(n * args.steps / wall, 1),
        "rebuilds": report["rebuilds"], "skin_m": report["skin"], "neighbor_capacity": report["neighbor_capacity"],
        "contacts_end": sim.contact_count(), "kinetic_energy_end_J": sim.kinetic_energy(),
        "parts": report["parts"], **extra,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--case", default="S", choices=["S"])
    p.add_argument("--n", type=int, default=30_000, help="particles (case S: 10000, 30000, 100000 match the peers)")
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--device", default="cpu")
    p.add_argument("--variant", default="poly", choices=["poly", "mono"], help="radii in [4, 5] mm or 5 mm")
    p.add_argument("--skin", type=float, default=None, help="neighbour skin [m] (default 0.2 x largest radius)")
    p.add_argument("--bonds", action="store_true",
                   help="also run the bonded variant (face neighbours bonded, mouldboard-case bonds) and compare")
    args = p.parse_args(argv)
    wp.config.quiet = True
    wp.init()
    results = [run_case_s(args)]
    if args.bonds:
        results.append(run_case_s(args, bonded=True))
    for result in results:
        print(f"case {result['case']} ({result['variant']}) N={result['n']} steps={result['steps']} on "
              f"{result['device']}: {result['wall_s']} s, {result['ns_per_particle_step']} ns/particle-step",
              file=sys.stderr)
    if args.bonds:
        ratio = results[1]["ns_per_particle_step"] / results[0]["ns_per_particle_step"]
        print(f"bonds cost {ratio:.2f}x the unbonded step ({results[1]['bonds']} bonds)", file=sys.stderr)
        print(json.dumps({"plain": results[0], "bonded": results[1], "bonded_over_plain": round(ratio, 3)}))
    else:
        print(json.dumps(results[0]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
