"""Writes the bundled scenes (scenes/*.usda) from the Scene definitions below.

    python tools/make_scenes.py            # rewrites scenes/*.usda

The seed cases of ../shared/CASES.md at full size, with the papers' values; where a paper
leaves a value out, the scene's description says what was chosen and why. tests/test_scenes.py
checks that the committed files are what this script writes.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from warpdem import ContactLaw, Material
from warpdem.scene import BedSpec, BinSpec, BondSpec, PairSpec, RunSpec, Scene, ToolSpec
from warpdem.scene.usd import save_scene

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def default() -> Scene:
    """A small bin and a 45-degree blade: about a minute on a CPU (the README's first command)."""
    soil = Material("soil", density=2600.0, youngs_modulus=5e7, poisson_ratio=0.3, friction=0.5,
                    rolling_friction=0.05, restitution=0.3)
    steel = Material("steel", density=7850.0, youngs_modulus=2e11, poisson_ratio=0.3, friction=0.3,
                     restitution=0.5)
    return Scene(
        name="default",
        description=("Small soil bin (0.3 x 0.1 m, about 3,400 spheres of 4-5 mm, the particles of benchmark case S)\n"
                     "and a 50 mm flat blade at 45 deg rake, 40 mm deep, moving 0.18 m at 1 m/s.\n"
                     "Sized to run end to end in about a minute on a CPU."),
        soil=soil, wall=steel,
        bin=BinSpec(length=0.3, width=0.1, height=0.15),
        bed=BedSpec(kind="poured", fill_height=0.08, radius_min=0.004, radius_max=0.005, target_porosity=0.45,
                    seed=1, settle_time=0.3),
        tools=[ToolSpec("blade", shape="flat_blade", material=steel, depth=0.04, start_x=0.05, speed=1.0,
                        geometry={"width": 0.05, "height": 0.15, "thickness": 0.01, "rake_deg": 45.0})],
        pairs=[PairSpec("soil", "steel", friction=0.5, restitution=0.3, rolling_friction=0.05)],
        contact=ContactLaw(normal="hertz", tangential="history", rolling="epsd"),
        run=RunSpec(dt=4e-5, duration=0.18, output_interval=0.01, frames_per_chunk=5),
    )


def sweep() -> Scene:
    """Case 1 (seed 000, Tamas, Jori & Mouazen 2013): duck-foot sweep, 30,000 spheres, linear contacts."""
    soil = Material("soil", density=3190.0, youngs_modulus=1e6, poisson_ratio=0.38, friction=0.6,
                    restitution=0.5, normal_stiffness=2e6, shear_stiffness=1e6)
    steel = Material("steel", density=7850.0, youngs_modulus=2e11, poisson_ratio=0.3, friction=0.6,
                     restitution=0.5, normal_stiffness=1e9, shear_stiffness=0.5e9)
    return Scene(
        name="sweep",
        description=("Seed 000: duck-foot sweep (512 mm long, 220 mm wide, cutting angle 63 deg, rake 30 deg) in a\n"
                     "1.0 x 0.5 x 0.3 m bin, 200 mm deep, 1 m/s (the validation rake at one of its speeds).\n"
                     "Paper: 30,000 spheres, porosity 0.42, bulk density 1850 kg/m^3 (particle density\n"
                     "1850 / (1 - 0.42) = 3190 kg/m^3), friction 0.6 (particle and wall), local damping 0.5,\n"
                     "k_n 2e6 / k_s 1e6 N/m, tool 1e9 / 0.5e9 N/m, E 1e6 Pa, nu 0.38.\n"
                     "Parallel bonds as the paper: pb_kn 3e4, pb_ks 1e4 Pa/m, normal strength 5e3 Pa, shear 1e3 Pa\n"
                     "(read as stresses). With these a bond of R_B = 7.3 mm holds 0.84 N in tension, 16 times a\n"
                     "sphere's weight, and breaks only once stretched by sigma_c / S_n = 0.17 m or sheared by\n"
                     "tau_c / S_t = 0.1 m: soft, long-reaching bonds.\n"
                     "Chosen: radii 7.3-9.3 mm filling 0.25 m (about 30,000 spheres: the paper gives no radii),\n"
                     "restitution 0.5 (the linear model's viscous part; the paper damps locally), soil-steel\n"
                     "friction 0.6 as particle-wall; bond radius multiplier 1 and bonding gap 1 mm (the paper\n"
                     "gives neither), bonds made once the bed has settled and the sweep is placed."),
        soil=soil, wall=None,
        bin=BinSpec(length=1.0, width=0.5, height=0.3),
        bed=BedSpec(kind="poured", fill_height=0.25, radius_min=0.0073, radius_max=0.0093, target_porosity=0.42,
                    seed=1, settle_time=0.5),
        tools=[ToolSpec("sweep", shape="duck_foot_sweep", material=steel, depth=0.2, start_x=0.55, speed=1.0,
                        geometry={"length": 0.512, "width": 0.22, "cutting_angle_deg": 63.0, "rake_deg": 30.0})],
        pairs=[PairSpec("soil", "steel", friction=0.6, restitution=0.5)],
        contact=ContactLaw(normal="linear", tangential="history", rolling="none", local_damping=0.5),
        bonds=BondSpec(normal_stiffness=3e4, shear_stiffness=1e4, normal_strength=5e3, shear_strength=1e3,
                       radius_multiplier=1.0, bonding_gap=1e-3),
        run=RunSpec(dt=2e-5, duration=0.4, output_interval=0.01, frames_per_chunk=10),
    )


def narrow_blade() -> Scene:
    """Case 2 (seed 001): narrow blade at 45 deg rake, 150 mm deep, linear contacts k_n = k_s = 1e8 N/m."""
    soil = Material("soil", density=3000.0, youngs_modulus=1e8, poisson_ratio=0.3, friction=0.5, restitution=0.5,
                    normal_stiffness=1e8, shear_stiffness=1e8)
    steel = Material("steel", density=7850.0, youngs_modulus=2e11, poisson_ratio=0.3, friction=0.5,
                     restitution=0.5, normal_stiffness=1e8, shear_stiffness=1e8)
    return Scene(
        name="narrow_blade",
        description=("Seed 001: narrow blade (rake 45 deg, one of 22.5-112.5) at 150 mm depth in a 2 x 0.5 x 1 m\n"
                     "box filled to 0.6 m with spheres of 10-15 mm, particle density 3000 kg/m^3,\n"
                     "k_n = k_s = 1e8 N/m (linear), friction 0.5.\n"
                     "Chosen: blade 50 mm wide (the paper's rake study does not state it), 1 m/s over 1 m,\n"
                     "porosity 0.42 for the count (about 41,000 spheres), restitution 0.5, tool springs as soil."),
        soil=soil,
        bin=BinSpec(length=2.0, width=0.5, height=1.0),
        bed=BedSpec(kind="poured", fill_height=0.6, radius_min=0.010, radius_max=0.015, target_porosity=0.42,
                    seed=1, settle_time=0.6),
        tools=[ToolSpec("blade", shape="flat_blade", material=steel, depth=0.15, start_x=0.3, speed=1.0,
                        geometry={"width": 0.05, "height": 0.4, "thickness": 0.01, "rake_deg": 45.0})],
        contact=ContactLaw(normal="linear", tangential="history"),
        run=RunSpec(dt=8e-6, duration=1.0, output_interval=0.01, frames_per_chunk=10),
    )


def mouldboard() -> Scene:
    """Case 3 (seed 002, Mari et al., EDEM): mouldboard plough, 50,000 spheres of 8-10 mm, Hertz-Mindlin."""
    soil = Material("soil", density=1560.0, youngs_modulus=2.5e6, poisson_ratio=0.25, friction=0.63,
                    rolling_friction=0.03, restitution=0.3)
    steel = Material("steel", density=7850.0, youngs_modulus=2.6e10, poisson_ratio=0.3, friction=0.2,
                     rolling_friction=0.01, restitution=0.7)
    return Scene(
        name="mouldboard",
        description=("Seed 002: mouldboard plough (share, twisted board) 100 mm deep (of 5, 10, 15 cm).\n"
                     "Paper: 50,000 spheres 8-10 mm; soil nu 0.25, G 1e6 Pa (E = 2G(1+nu) = 2.5e6 Pa), density\n"
                     "1560 kg/m^3, restitution 0.3, friction 0.63, rolling friction 0.03; steel nu 0.3, G 1e10 Pa\n"
                     "(E 2.6e10 Pa), 7850 kg/m^3; soil-steel restitution 0.7, friction 0.2, rolling 0.01.\n"
                     "Chosen: a 1.5 x 0.8 x 0.4 m bin (the paper's is 6 x 2 x 0.75 m; CASES.md allows a shorter\n"
                     "one) filled to 0.22 m so that 50,000 spheres fit at porosity 0.42; 1 m/s over 0.8 m;\n"
                     "rolling resistance type A (constant torque, as EDEM).\n"
                     "Bonds as the paper: normal and shear stiffness 5e7 Pa/m, strengths 3e6 Pa; chosen: radius\n"
                     "multiplier 1 and bonding gap 1 mm (not given), made once the bed has settled and the plough\n"
                     "is placed. A bond of R_B = 8 mm then holds 600 N and breaks only once stretched by\n"
                     "sigma_c / S_n = 60 mm: a strong, cemented soil. dt = 5e-5 s, 28 % of the bond critical time\n"
                     "of the lightest sphere held by 6 bonds (2 / omega_max, warpdem.interactions.bonds.bond_critical_time)."),
        soil=soil, wall=steel,
        bin=BinSpec(length=1.5, width=0.8, height=0.4),
        bed=BedSpec(kind="poured", fill_height=0.22, radius_min=0.008, radius_max=0.010, target_porosity=0.42,
                    seed=1, settle_time=0.6),
        tools=[ToolSpec("mouldboard", shape="mouldboard", material=steel, depth=0.10, start_x=0.5, speed=1.0,
                        geometry={"width": 0.30, "height": 0.30})],
        pairs=[PairSpec("soil", "steel", friction=0.2, restitution=0.7, rolling_friction=0.01)],
        contact=ContactLaw(normal="hertz", tangential="history", rolling="constant_torque"),
        bonds=BondSpec(normal_stiffness=5e7, shear_stiffness=5e7, normal_strength=3e6, shear_strength=3e6,
                       radius_multiplier=1.0, bonding_gap=1e-3),
        run=RunSpec(dt=5e-5, duration=0.8, output_interval=0.01, frames_per_chunk=10),
    )


def cutting_edge() -> Scene:
    """Case 4 (seed 003, Ucgul et al. 2018): cutting edge of a low-rake sweep at 33 mm/s, 70 mm deep."""
    soil = Material("soil", density=2780.0, youngs_modulus=1e7, poisson_ratio=0.3, friction=0.5,
                    rolling_friction=0.1, restitution=0.3)
    steel = Material("steel", density=7850.0, youngs_modulus=2e11, poisson_ratio=0.3, friction=0.4,
                     restitution=0.5)
    return Scene(
        name="cutting_edge",
        description=("Seed 003: wing section of a low-rake sweep with a 3 mm cutting edge, 70 mm deep, 33 mm/s, in\n"
                     "a glass-sided bin 800 x 110 x 300 mm; sandy loam of bulk density 1670 kg/m^3.\n"
                     "Chosen (the paper calibrates its own particles): spheres of 4-5 mm filling 0.2 m at\n"
                     "porosity 0.4 (particle density 1670 / 0.6 = 2780 kg/m^3, about 27,000 spheres),\n"
                     "E 1e7 Pa, nu 0.3, friction 0.5, rolling friction 0.1 (EPSD) for the sand's angularity,\n"
                     "soil-steel friction 0.4; 150 mm of travel, where the paper reads the peak forces."),
        soil=soil, wall=None,
        bin=BinSpec(length=0.8, width=0.11, height=0.3),
        bed=BedSpec(kind="poured", fill_height=0.2, radius_min=0.004, radius_max=0.005, target_porosity=0.4,
                    seed=1, settle_time=0.5),
        tools=[ToolSpec("wing", shape="cutting_edge_wing", material=steel, depth=0.07, start_x=0.2, speed=0.033,
                        geometry={"width": 0.10, "chord": 0.08, "rake_deg": 10.0, "edge_height": 0.003,
                                  "rub_length": 0.010, "clearance_deg": 5.0})],
        pairs=[PairSpec("soil", "steel", friction=0.4, restitution=0.3, rolling_friction=0.05)],
        contact=ContactLaw(normal="hertz", tangential="history", rolling="epsd"),
        run=RunSpec(dt=5e-5, duration=0.15 / 0.033, output_interval=0.05, frames_per_chunk=10),
    )


def sweep_ci() -> Scene:
    """Case 1 (seed 000) at a CI scale for sweeps: the paper's soil, contact law and bonds; a smaller bin, a
    sweep scaled to it, coarse spheres (about 3,600), 0.2 m of travel."""
    scene = sweep()
    scene.name = "sweep_ci"
    scene.description = ("Seed 000 at a CI scale, for the rake x speed sweep (scenes/plans/seed000_rake_speed_ci.csv):\n"
                         "the paper's soil (linear k_n 2e6 / k_s 1e6 N/m, friction 0.6, local damping 0.5, particle\n"
                         "density 3190 kg/m^3) and parallel bonds as scenes/sweep.usda; chosen for a short run on a CPU:\n"
                         "a 0.4 x 0.2 x 0.15 m bin filled to 0.1 m with spheres of 6-7.5 mm (about 3,600), a duck-foot\n"
                         "sweep scaled to 150 mm high and 80 mm wide (wings 25 mm deep), 60 mm deep, rake 30 deg, 1 m/s\n"
                         "over 0.2 m (the tip ends 80 mm short of the far wall), dt 2.5e-5 s (33 % of the critical time).\n"
                         "The bed settles for 0.9 s (local damping halves the fall) to the paper's porosity 0.42 +- 0.01 in\n"
                         "its middle: poured with the soil's friction 0.6 it stays at 0.49, so the settling friction is\n"
                         "found by bisection (bed.porosity_tolerance; 0.15 on the CPU, four settles, about 100 s there).")
    scene.bin = BinSpec(length=0.4, width=0.2, height=0.15)
    scene.bed = BedSpec(kind="poured", fill_height=0.1, radius_min=0.006, radius_max=0.0075, target_porosity=0.42,
                        seed=1, settle_time=0.9, porosity_tolerance=0.01)
    scene.tools[0] = ToolSpec("sweep", shape="duck_foot_sweep", material=scene.tools[0].material, depth=0.06,
                              start_x=0.12, speed=1.0,
                              geometry={"length": 0.15, "width": 0.08, "cutting_angle_deg": 63.0, "rake_deg": 30.0,
                                        "thickness": 0.004, "wing_chord": 0.025, "shank_width": 0.015,
                                        "shank_thickness": 0.008, "resolution": 0.005})
    scene.run = RunSpec(dt=2.5e-5, duration=0.2, output_interval=0.01, frames_per_chunk=10)
    return scene


def narrow_blade_ci() -> Scene:
    """Case 2 (seed 001) at a CI scale for sweeps: the paper's spheres (10-15 mm) and contacts in a smaller box,
    about 3,700 spheres, 0.2 m of travel."""
    scene = narrow_blade()
    scene.name = "narrow_blade_ci"
    scene.description = ("Seed 001 at a CI scale, for the blade sweep (scenes/plans/seed001_blade.csv): the paper's spheres\n"
                         "(10-15 mm, 3000 kg/m^3, linear k_n = k_s = 1e8 N/m, friction 0.5); chosen for a short run on a\n"
                         "CPU: a 0.6 x 0.3 x 0.4 m box filled to 0.3 m (about 3,700 spheres), the blade 50 mm wide at\n"
                         "45 deg, 150 mm deep, 1 m/s over 0.2 m, dt 1.25e-5 s (39 % of the critical time), 0.6 s of settling\n"
                         "(the bed's middle then at porosity 0.415).")
    scene.bin = BinSpec(length=0.6, width=0.3, height=0.4)
    scene.bed = BedSpec(kind="poured", fill_height=0.3, radius_min=0.010, radius_max=0.015, target_porosity=0.42,
                        seed=1, settle_time=0.6)
    scene.tools[0].start_x = 0.2
    scene.run = RunSpec(dt=1.25e-5, duration=0.2, output_interval=0.01, frames_per_chunk=10)
    return scene


def lab_shear_ci() -> Scene:
    """The shear box at a CI scale (warpdem lab shear, docs/lab.md): narrow_blade_ci's soil with small, soft spheres."""
    from warpdem.scene import set_parameter

    scene = narrow_blade_ci()
    scene.name = "lab_shear_ci"
    scene.description = ("Shear box at a CI scale (warpdem lab shear, docs/lab.md): the soil of narrow_blade_ci.usda\n"
                         "(3000 kg/m^3, friction 0.5, restitution 0.5, linear law) with spheres of 2.5-3 mm and k_n = k_s =\n"
                         "2e5 N/m (the overlap under 70 kPa stays below 1 % of the radius), dt 5e-6 s (0.14 sqrt(m/k):\n"
                         "at 2e-5 s, 0.55 sqrt(m/k), the sticking contacts' tangential-rotational mode was unstable and\n"
                         "the peak shear stress 2-5 x too low, docs/lab.md); the blade and the bin are not used by the lab.")
    for path, value in (("soil.normal_stiffness", 2e5), ("soil.shear_stiffness", 2e5), ("bed.radius_min", 0.0025),
                        ("bed.radius_max", 0.003), ("run.dt", 5e-6)):
        set_parameter(scene, path, value)
    return scene


ALL = {"default": default, "sweep": sweep, "narrow_blade": narrow_blade, "mouldboard": mouldboard,
       "cutting_edge": cutting_edge, "sweep_ci": sweep_ci, "narrow_blade_ci": narrow_blade_ci,
       "lab_shear_ci": lab_shear_ci}


def _rake_speed_rows(travel: float, output_interval: float = 0.01) -> list:
    """Seed 000's study: rakes 15, 30, 45 deg x speeds 1, 2, 3, 4 m/s, each over (up to) the same travel [m]:
    the run's duration is travel / speed rounded down to whole frames (a run lasts whole frames)."""
    frames = lambda speed: math.floor(round(travel / speed / output_interval, 6))  # noqa: E731
    return [[rake, speed, round(frames(speed) * output_interval, 6)] for rake in (15.0, 30.0, 45.0)
            for speed in (1.0, 2.0, 3.0, 4.0)]


def _blade_rows() -> list:
    """Seed 001's blade matrix: rake 22.5-112.5 deg at 150 mm; depth 50-200 mm at 90 deg; depth/width 1-4 at
    90 deg and 50 mm (each condition once)."""
    rows = [[rake, 0.15, 0.05] for rake in (22.5, 45.0, 67.5, 90.0, 112.5)]
    rows += [[90.0, depth, 0.05] for depth in (0.05, 0.1, 0.2)]
    rows += [[90.0, 0.05, round(0.05 / ratio, 6)] for ratio in (2.0, 3.0, 4.0)]
    return rows


RAKE_SPEED = ["tool.geometry.rake_deg", "tool.speed", "run.duration"]
BLADE = ["tool.geometry.rake_deg", "tool.depth", "tool.geometry.width"]
# plan file -> (comment, columns, rows, the scenes it is for)
PLANS = {
    "seed000_rake_speed.csv": ("seed 000 (Tamas et al. 2013): rake x speed over 0.4 m of travel, for scenes/sweep.usda",
                               RAKE_SPEED, _rake_speed_rows(0.4), ["sweep"]),
    "seed000_rake_speed_ci.csv": ("seed 000 at a CI scale: rake x speed over 0.2 m of travel, for scenes/sweep_ci.usda",
                                  RAKE_SPEED, _rake_speed_rows(0.2), ["sweep_ci"]),
    "seed001_blade.csv": ("seed 001: rake at 150 mm; depth at 90 deg; depth/width 1-4 at 90 deg, 50 mm deep "
                          "(scenes/narrow_blade.usda, narrow_blade_ci.usda)", BLADE, _blade_rows(),
                          ["narrow_blade", "narrow_blade_ci"]),
}


def plan_text(name: str) -> str:
    """The text of a plan file of PLANS."""
    comment, columns, rows, _ = PLANS[name]
    lines = [f"# {comment}", ",".join(columns)] + [",".join(f"{v:g}" for v in row) for row in rows]
    return "\n".join(lines) + "\n"


def main() -> int:
    for name, make in ALL.items():
        path = save_scene(make(), SCENES / f"{name}.usda")
        print(path)
    (SCENES / "plans").mkdir(exist_ok=True)
    for name in PLANS:
        path = SCENES / "plans" / name
        path.write_text(plan_text(name))
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
