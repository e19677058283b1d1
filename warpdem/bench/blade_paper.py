"""The calibration loop's blade case at the paper's size (issue 15, acceptance 4): the CI-scale blade bin of
:mod:`warpdem.bench.blade_ci` three times larger in every length but the spheres', about 30,000 spheres of
4-5 mm (the seed-000 bin's count) in a 0.6 x 0.24 m bin filled to 0.15 m, a 120 mm wide blade at 60 and 90 mm
depth, 0.4 m of travel, and the same 2 x 2 x 2 design over depth, rake and speed.

The soil and the blade are those of the CI case (Hertz-Mindlin with history friction 0.5, no rolling
resistance, no cohesion; E = 50 MPa, 2600 kg/m^3; soil-steel friction 0.5): the loop's effects are switched
off, so that engine-made data with one switched on is data with an undeclared effect. The tool runs write a
frame every 0.04 s (the loop reads the force history, not the frames).
"""

from __future__ import annotations

import dataclasses

from ..scene.tree import Scene
from .blade_ci import blade_scene

__all__ = ["paper_blade_scene", "PAPER_DESIGN"]

SCALE = 3.0
"""Every length of the CI case but the spheres' is this many times larger [-]."""

# the tested conditions: depth [m], rake [deg], speed [m/s]
PAPER_DESIGN = {"tool.depth": [0.06, 0.09], "tool.geometry.rake_deg": [30.0, 60.0], "tool.speed": [1.0, 2.0]}


def paper_blade_scene() -> Scene:
    """The paper-sized blade scene (see the module docstring)."""
    ci = blade_scene()
    tool = ci.tools[0]
    geometry = {**tool.geometry, **{k: SCALE * tool.geometry[k] for k in ("width", "height", "thickness")}}
    blade = dataclasses.replace(tool, depth=SCALE * tool.depth, start_x=SCALE * tool.start_x, geometry=geometry)
    # the CI blade travels 0.17 m at 1 m/s; here 0.4 m (it stops 0.11 m before the far wall); the default skin (the
    # CI blade's 3 mm was measured on the CPU only, and the paper-sized loop's GPU figures are with the default)
    return dataclasses.replace(
        ci, name="blade_paper",
        description="paper-sized soil bin and flat blade for the calibration loop (warpdem.bench.blade_paper)",
        bin=dataclasses.replace(ci.bin, length=0.6, width=SCALE * ci.bin.width, height=0.25),
        bed=dataclasses.replace(ci.bed, fill_height=SCALE * ci.bed.fill_height, settle_time=0.3),
        tools=[blade], run=dataclasses.replace(ci.run, duration=0.4, output_interval=0.04, skin=None))
