"""The batched T_narrow case (issue 16, target 1): W copies of the peers' T_narrow bed in one simulation, world k's
blade at 1.0 + 0.05 k m/s; built by tools/bench_batch.py and the profilers (``--case batch --worlds W``)."""

from __future__ import annotations

from ..contact.law import ContactLaw
from ..engine.model import ModelBuilder
from ..engine.simulation import Simulation
from ..interactions.tool import Tool, ToolMotion
from ..interactions.tool_group import ToolGroup
from .case_t import CASE_T_DT, case_t_material, load_case_t

__all__ = ["build_batch_t", "speed_of"]


def speed_of(world: int) -> float:
    """Blade speed of world k [m/s]."""
    return 1.0 + 0.05 * world


def build_batch_t(worlds: int, device, *, first_world: int = 0, contact_path: str | None = None, group: bool = False,
                  skin: float | None = None):
    """T_narrow with ``worlds`` worlds (speeds of worlds first_world, first_world + 1, ...), the blades as
    separate interactions or as one ToolGroup, the neighbour lists' ``skin`` [m] (default: Simulation's);
    (sim, tools)."""
    positions, radii, meta, vertices, triangles = load_case_t("T_narrow")
    builder = ModelBuilder(gravity=(0.0, 0.0, -9.81))
    mat = builder.add_material(case_t_material())
    builder.add_particles(positions, radii, mat)
    if worlds > 1:
        builder.replicate_world(worlds - 1)
    builder.add_box_walls((0.0, 0.0, 0.0), (meta["lx"], meta["ly"], meta["lz"]), mat, open_top=True)
    model = builder.finalize(device=device)
    edge = (meta["xedge"], meta["ly"] / 2.0, float(vertices[:, 2].min()))
    tools = [Tool(f"blade{k}", vertices, triangles, mat, reference_point=edge, record_every=50,
                  motion=ToolMotion(velocity=(speed_of(first_world + k), 0.0, 0.0)),
                  world=k if worlds > 1 else None) for k in range(worlds)]
    interactions = [ToolGroup(tools)] if group and worlds > 1 else tools
    sim = Simulation(model, dt=CASE_T_DT, contact=ContactLaw(normal="hertz", tangential="history"),
                     interactions=interactions, contact_path=contact_path, skin=skin)
    return sim, tools
