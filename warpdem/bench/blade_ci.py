"""A CI-scale soil bin and flat blade for the calibration loop's tests and examples: about 1,300 spheres
of 4-5 mm in a 0.24 x 0.08 m bin filled to 0.05 m, a 40 mm wide blade, 0.17 m of travel (a second or two
a run on one CPU core), and the 2 x 2 x 2 design over depth, rake and speed of issue 15.

The soil: Hertz-Mindlin with history friction 0.5, no rolling resistance, no cohesion (the effects the
loop may add are switched off), E = 50 MPa, 2600 kg/m^3; the blade steel with soil-steel friction 0.5.
Neighbour-list skin 3 mm (the default would be 1 mm): the blade at 1-2 m/s made the lists rebuild every 10
steps; with 3 mm every 28, and the 8 design runs are 18 % faster on the CPU with the same results bit for bit.
"""

from __future__ import annotations

from ..contact.law import ContactLaw
from ..contact.materials import Material
from ..scene.tree import BedSpec, BinSpec, PairSpec, RunSpec, Scene, ToolSpec

__all__ = ["blade_scene", "DESIGN"]

# the tested conditions: depth [m], rake [deg], speed [m/s]
DESIGN = {"tool.depth": [0.02, 0.03], "tool.geometry.rake_deg": [30.0, 60.0], "tool.speed": [1.0, 2.0]}


def blade_scene() -> Scene:
    """The CI-scale blade scene (see the module docstring)."""
    soil = Material("soil", density=2600.0, youngs_modulus=5e7, poisson_ratio=0.3, friction=0.5,
                    rolling_friction=0.0, restitution=0.3)
    steel = Material("steel", density=7850.0, youngs_modulus=2e11, poisson_ratio=0.3, friction=0.5, restitution=0.5)
    return Scene(
        name="blade_ci", description="CI-scale soil bin and flat blade for the calibration loop (warpdem.bench.blade_ci)",
        soil=soil, wall=steel, bin=BinSpec(0.24, 0.08, 0.1),
        bed=BedSpec(kind="poured", fill_height=0.05, radius_min=0.004, radius_max=0.005, target_porosity=0.45,
                    seed=1, settle_time=0.15),
        tools=[ToolSpec("blade", shape="flat_blade", material=steel, depth=0.025, start_x=0.03, speed=1.0,
                        geometry={"width": 0.04, "height": 0.08, "thickness": 0.008, "rake_deg": 45.0})],
        pairs=[PairSpec("soil", "steel", friction=0.5, restitution=0.3, rolling_friction=0.0)],
        contact=ContactLaw(normal="hertz", tangential="history", rolling="none"),
        run=RunSpec(dt=5e-5, duration=0.17, output_interval=0.01, frames_per_chunk=4, skin=0.003))
