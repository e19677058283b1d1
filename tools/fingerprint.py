"""Bit-for-bit fingerprints of small runs over every contact-part set, contact path, walls, a tool and bonds.

A refactor that must not change the numbers (same float operations in the same order) keeps every
line of this script's output the same: run it before and after, on the same device, and diff.

    python tools/fingerprint.py > before.txt   # ... change the code ...
    python tools/fingerprint.py | diff before.txt -
"""

from __future__ import annotations

import argparse
import hashlib

import numpy as np
import warp as wp

wp.config.quiet = True  # (before the package's modules load)

from warpdem import ContactLaw, Material, ModelBuilder, Simulation
from warpdem.interactions.bonds import BondParameters, Bonds
from warpdem.engine.packing import lattice_bed
from warpdem.interactions.tool import Tool, ToolMotion
from warpdem.interactions.tool_shapes import flat_blade


def digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def block(device, contact, path, *, tool=False, bonds=False, linear=False, cohesion=0.0):
    counts, spacing = (8, 6, 6), 0.0085  # 288 spheres: past the CPU's run of 256 a thread (engine.launches)
    positions, radii = lattice_bed(counts, 0.0105, 0.004, 0.005, seed=7)
    positions = positions * (spacing / 0.0105)
    b = ModelBuilder(gravity=(0.0, 0.0, -9.81))
    extra = dict(normal_stiffness=2e5, shear_stiffness=1e5) if linear else {}
    m = b.add_material(Material("soil", density=2600.0, youngs_modulus=5e7, poisson_ratio=0.3, friction=0.5,
                                restitution=0.3, rolling_friction=0.1, **extra,
                                properties={"cohesion_energy_density": cohesion} if cohesion else {}))
    b.add_particles(positions, radii, m)
    size = np.array(counts) * spacing + 0.001
    b.add_box_walls((0.0, 0.0, 0.0), size, m)
    interactions = []
    blade = None
    if tool:
        v, t = flat_blade(0.02, 0.03, 0.004, 45.0)
        v = v + np.array([0.0, 0.5 * size[1], 0.01])
        blade = Tool("blade", v - np.array([0.012, 0.0, 0.0]), t, m, motion=ToolMotion(velocity=(0.5, 0.0, 0.0)),
                     reference_point=(0.0, 0.0, 0.0), record_every=10)
        interactions.append(blade)
    bond = None
    if bonds:
        bond = Bonds(BondParameters(normal_stiffness=5e9, shear_stiffness=5e9, normal_strength=2e5,
                                    shear_strength=2e5), gap=0.5e-3)
        interactions.append(bond)
    sim = Simulation(b.finalize(device), dt=2e-6, contact=contact, contact_path=path, check_interval=50,
                     interactions=interactions)
    if bond is not None:
        bond.create(sim)
    return sim, blade, bond


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cpu")
    p.add_argument("--steps", type=int, default=300)
    args = p.parse_args()
    cases = []
    for normal in ("hertz", "linear"):
        for tangential in ("history", "none"):
            for rolling in ("none", "constant_torque", "epsd"):
                cases.append((ContactLaw(normal=normal, tangential=tangential, rolling=rolling), {}))
    cases.append((ContactLaw(local_damping=0.3), {}))
    cases.append((ContactLaw(rolling="epsd"), {"tool": True}))
    cases.append((ContactLaw(), {"tool": True}))
    cases.append((ContactLaw(rolling="constant_torque"), {"bonds": True}))
    # the cohesion parts (k = 3e5 J/m^3 between everything: spheres, walls, the blade)
    cases.append((ContactLaw(cohesion="sjkr"), {"tool": True, "cohesion": 3e5}))
    cases.append((ContactLaw(cohesion="sjkr2", rolling="epsd2"), {"cohesion": 3e5}))
    cases.append((ContactLaw(cohesion="liquid_bridge"), {"tool": True}))
    cases.append((ContactLaw(cohesion="sjkr,liquid_bridge", tangential="history_stick"), {"cohesion": 3e5}))
    for contact, kw in cases:
        for path in ("particle", "once", "slot"):
            sim, blade, bond = block(args.device, contact, path, linear=contact.normal == "linear", **kw)
            sim.step(args.steps)
            parts = [sim.positions(), sim.velocities(), sim.angular_velocities()]
            if blade is not None:
                h = blade.force_history()
                parts += [h["force"], h["torque"]]
            if bond is not None:
                r = bond.report()
                parts += [r["failure_step"], r["normal_force"], r["shear_force"], r["bend_moment"]]
            print(f"{contact.describe():<70} {str(kw):<16} {path:<8} {digest(*parts)}", flush=True)


if __name__ == "__main__":
    main()
