"""A CI-scale soil bin and flat blade for the calibration loop's tests and examples: about 1,300 spheres
of 4-5 mm in a 0.24 x 0.08 m bin filled to 0.05 m, a 40 mm wide blade, 0.17 m of travel (a second or two
a run on one CPU core), and the 2 x 2 x 2 design over depth, rake and speed of issue 15.

The soil: Hertz-Mindlin with history friction 0.5, no rolling resistance, no cohesion (the effects the
loop may add are switched off), E = 50 MPa, 2600 kg/m^3; the blade steel with soil-steel friction 0.5.
Neighbour-list skin 3 mm (the default would be 1 mm): the blade at 1-2 m/s made the lists rebuild every 10
steps; with 3 mm every 28, and the 8 design runs are 18 % faster on the CPU with the same results bit for bit.

The blade's depth counts from the bed's top (``depth_from = "bed_top"``, the 99th percentile of the particles'
tops), not from the default, the mean of the column tops: the calibration loop's tests and the LIGGGHTS data of
tests/data were measured so. The column tops lie about 2.6 mm (0.6 radius) lower here, so the same depth
cuts deeper, and the beds' common draught offsets are smaller (sd over 12 beds 5.6 % from the top, 4.0 % from
the bed's column tops, 2.8 % from the blade's strip's: tools/bed_offsets.py; tools/BENCHMARKS.md, 2026-12-24); the
loop's recoveries of tests/test_calibration.py do not hold on the deeper cut (with ``"bed"`` rolling resistance
is fitted 39 % and soil friction 24 % high; with the rectangle the blade sweeps, rolling resistance ties with
cohesion rising with depth): a design to retune before this scene takes the default.
"""

from __future__ import annotations

from ..contact.law import ContactLaw
from ..contact.materials import Material
from ..scene.tree import BedSpec, BinSpec, PairSpec, RunSpec, Scene, ToolSpec

__all__ = ["blade_scene", "liggghts_law_scene", "condition_scene",
           "run_second_half_means", "DESIGN"]

# the tested conditions: depth [m], rake [deg], speed [m/s]
DESIGN = {"tool.depth": [0.02, 0.03], "tool.geometry.rake_deg": [30.0, 60.0], "tool.speed": [1.0, 2.0]}


def blade_scene() -> Scene:
    """The CI-scale blade scene (see the module docstring)."""
    soil = Material("soil", density=2600.0, youngs_modulus=5e7, poisson_ratio=0.3, friction=0.5,
                    rolling_friction=0.0, restitution=0.3)
    steel = Material("steel", density=7850.0, youngs_modulus=2e11, poisson_ratio=0.3, friction=0.5, restitution=0.5)
    return Scene(
        name="blade_ci",
        description="CI-scale soil bin and flat blade for the calibration loop (warpdem.bench.blade_ci)",
        soil=soil, wall=steel, bin=BinSpec(0.24, 0.08, 0.1),
        bed=BedSpec(kind="poured", fill_height=0.05, radius_min=0.004, radius_max=0.005, target_porosity=0.45,
                    seed=1, settle_time=0.15),
        tools=[ToolSpec("blade", shape="flat_blade", material=steel, depth=0.025, depth_from="bed_top", start_x=0.03,
                        speed=1.0,
                        geometry={"width": 0.04, "height": 0.08, "thickness": 0.008, "rake_deg": 45.0})],
        pairs=[PairSpec("soil", "steel", friction=0.5, restitution=0.3, rolling_friction=0.0)],
        contact=ContactLaw(normal="hertz", tangential="history", rolling="none"),
        run=RunSpec(dt=5e-5, duration=0.17, output_interval=0.01, frames_per_chunk=4, skin=0.003))


def liggghts_law_scene() -> Scene:
    """The CI blade scene with LIGGGHTS' tangential rule, ``history_stick`` (its ``tangential history``: the
    dashpot while sticking only; the scene's own is ``history``, the contact law's default): the scene that meets
    data LIGGGHTS makes on this design (tools/liggghts_blade_data.py). With cohesion the two rules part by a quarter
    in the blade's vertical force on the same start states (docs/effects/tangential.md)."""
    from ..sweep.plan import scene_for

    return scene_for(blade_scene(), {"contact.tangential": "history_stick"})


def condition_scene(base: Scene, condition: dict, settings: dict | None = None) -> Scene:
    """``base`` at one ``condition`` of the design (scene path -> value), the blade driven over the base scene's
    own travel (speed x duration [m]: a slower blade runs longer), with ``settings`` (scene path -> value) on top."""
    from ..sweep.plan import scene_for

    travel = base.tools[0].speed * base.run.duration
    return scene_for(base, {**condition, "run.duration": travel / condition["tool.speed"], **(settings or {})})


def run_second_half_means(sim, tool, scene: Scene) -> dict:
    """Runs ``sim`` over ``scene``'s whole output intervals (a duration of 0.085 s runs to 0.09 s) and returns the
    draught (-F_x) and vertical force (F_z) [N] of the particles on ``tool``, means over the second half of that
    time, the sweep's default window (warpdem.sweep.measures.default_window), with the steps and duration [s]."""
    import numpy as np

    from ..sweep.measures import default_window

    steps = scene.run.frame_count * scene.run.steps_per_frame
    duration = steps * scene.run.dt
    sim.step(steps)
    history = tool.force_history()
    t, f = np.asarray(history["time"]), np.asarray(history["force"])
    start, end = (x / scene.tools[0].speed for x in default_window(scene))  # travel [m] -> time [s]
    sel = (t > start + 1e-12) & (t <= end + 1e-12)
    return {"draught": float(-f[sel, 0].mean()), "vertical": float(f[sel, 2].mean()), "steps": steps,
            "duration": duration}
