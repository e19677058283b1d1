"""Case T / T_narrow of ../shared/BENCHMARKS.md: the peers' exact start state, bin walls and blade.

Reads ../shared/peers/data/<case>.txt.xz (x y z r per line [m]), <case>.json (bin size,
surface, blade placement) and <case>.stl (the 12-triangle blade, in metres), and builds the
set-up of shared/peers/liggghts/in.tool: plane walls at x = 0, lx, y = 0, ly and z = 0 (top
open), particles, walls and tool of the case-S material (rho 2600 kg/m^3, E 5e7 Pa, nu 0.3,
e 0.3, mu 0.5), the blade moving +x at 1.0 m/s, dt = 2e-5 s, Hertz-Mindlin with history.
"""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np

from ..contact.law import ContactLaw
from ..contact.materials import Material
from ..engine.model import ModelBuilder
from ..engine.simulation import Simulation
from ..interactions.mesh_io import load_tool_mesh
from ..interactions.tool import Tool, ToolMotion
from ..interactions.tool_shapes import flat_blade
from ..scene.file_bed import read_spheres

PEERS = os.environ.get("WARPDEM_PEERS", os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "peers"))
"""The peers' folder (../shared/peers of the project; WARPDEM_PEERS overrides)."""
CASE_T_DT = 2e-5  # [s]
CASE_T_SPEED = 1.0  # blade speed along +x [m/s]
# the peers' figures (mean force of the particles on the tool over t = 0.15-0.30 s) [N]
PEER_T_NARROW = {"liggghts": {"Fx": -78.1, "Fz": -29.5}, "yade": {"Fx": -78.7, "Fz": -29.8}}
CASE_FILES = {"T": "T_full", "T_full": "T_full", "T_narrow": "T_narrow"}


def case_t_material(rolling_friction: float = 0.0) -> Material:
    """Particles, walls and tool of case T: the case-S material (``rolling_friction`` mu_r [-]: 0 in the
    peers' case; issue 11 runs epsd2 with 0.3 on every contact: particles, walls and tool)."""
    return Material("caseS", density=2600.0, youngs_modulus=5e7, poisson_ratio=0.3, friction=0.5, restitution=0.3,
                    rolling_friction=rolling_friction)


def load_case_t(case: str, peers: str = PEERS):
    """(positions (N, 3) [m], radii (N,) [m], meta dict, blade vertices [m], blade triangles)."""
    stem = os.path.join(peers, "data", CASE_FILES[case])
    spheres = read_spheres(stem + ".txt.xz", file_format="text")
    with open(stem + ".json") as f:
        meta = json.load(f)
    vertices, triangles = load_tool_mesh(stem + ".stl", units="m")
    return spheres.positions.copy(), spheres.radii.copy(), meta, vertices, triangles


def fine_blade(meta: dict, resolution: float):
    """The case-T blade (50 x 300 x 10 mm, rake 45 deg) as a fine mesh, placed as the peers' STL."""
    v, t = flat_blade(0.05, 0.30, 0.01, 45.0, resolution=resolution)
    return v + np.array([meta["xedge"], meta["ly"] / 2.0, meta["tool_zlow"]]), t


def build_case_t(case: str, device="cpu", *, record_every: int = 50, tool_resolution: float | None = None,
                 skin: float | None = None, check_interval: int = 500, interactions=(),
                 pairs_once: bool | None = None, reorder_every: int | None = None, shuffle: int | None = None,
                 contact: ContactLaw | None = None, rolling_friction: float = 0.0, properties=None,
                 **simulation_options):
    """The simulation and the blade of case T (``"T"``) or T_narrow; returns (sim, tool, meta).

    ``interactions``: more interactions after the blade (e.g. bonds). ``shuffle``: list the
    particles in a random order of this seed (to measure what memory order costs).
    ``contact``: the contact law (default Hertz-Mindlin with ``history``, as the peers' case);
    ``rolling_friction``: mu_r [-] of the one material (particles, walls, tool); ``properties``: its pair
    properties of other contact parts (e.g. ``{"cohesion_energy_density": 7e5}`` [J/m^3]).
    ``simulation_options``: more keyword arguments of Simulation (e.g. contact_path)."""
    positions, radii, meta, vertices, triangles = load_case_t(case)
    if shuffle is not None:
        order = np.random.default_rng(shuffle).permutation(len(radii))
        positions, radii = positions[order], radii[order]
    if tool_resolution is not None:
        vertices, triangles = fine_blade(meta, tool_resolution)
    builder = ModelBuilder(gravity=(0.0, 0.0, -9.81))
    mat = builder.add_material(dataclasses.replace(case_t_material(rolling_friction), properties=properties or {}))
    builder.add_particles(positions, radii, mat)
    builder.add_box_walls((0.0, 0.0, 0.0), (meta["lx"], meta["ly"], meta["lz"]), mat, open_top=True)
    model = builder.finalize(device=device)
    # torque about the cutting edge's midpoint at t = 0
    edge = (meta["xedge"], meta["ly"] / 2.0, float(vertices[:, 2].min()))
    tool = Tool("blade", vertices, triangles, mat, motion=ToolMotion(velocity=(CASE_T_SPEED, 0.0, 0.0)),
                reference_point=edge, record_every=record_every)
    sim = Simulation(model, dt=CASE_T_DT, contact=contact or ContactLaw(normal="hertz", tangential="history"),
                     skin=skin, check_interval=check_interval, interactions=[tool, *interactions],
                     pairs_once=pairs_once, reorder_every=reorder_every, **simulation_options)
    return sim, tool, meta


# the peers' force windows and force files (shared/peers/tools/summarize.py)
WINDOWS = {"early": (0.005, 0.029), "steady": (0.15, 0.30)}  # [s], as shared/peers/tools/summarize.py


def window_mean(time, force, t0, t1):
    """Mean of the rows with t0 <= time <= t1 [s] (None if the run ends before t1 - one block)."""
    if time[-1] < t1 - 0.0015:
        return None
    sel = (time >= t0 - 1e-12) & (time <= t1 + 1e-12)
    return force[sel].mean(axis=0) if sel.any() else None


def read_csv(path):
    """(time [s], force [N] (S, 3)) of a force file written by :func:`write_csv` (or the peers' CSVs)."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 0], data[:, 1:4]


def write_csv(path, tool) -> None:
    """The tool's force history (time [s], force of the particles on it [N]) as ``time,Fx,Fy,Fz`` CSV."""
    h = tool.force_history()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    np.savetxt(path, np.column_stack([h["time"], h["force"]]), delimiter=",", header="time,Fx,Fy,Fz",
               comments="", fmt="%.6g")
