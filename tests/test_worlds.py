"""Batched worlds (issue 16): one simulation holding W independent runs that share space, walls, materials and
the time step (engine.model.ModelBuilder.begin_world / replicate_world, a tool per world).

What is asserted: each world of a batched run is, bit for bit, the same run made alone on the same device
(positions, velocities, spins and the tool's force history), although every world's spheres sit in the same
place as the others' (if worlds touched, spheres at identical positions would fly apart at once). The
physics of the single run itself is checked by the other tests (contacts against analytic solutions,
T_narrow against LIGGGHTS in tools/BENCHMARKS.md); this file checks that batching changes nothing.
"""

import numpy as np
import pytest

from warpdem import ContactLaw, ModelBuilder, Simulation
from warpdem.engine.simulation import CONTACT_PATHS
from warpdem.engine.guards import SimulationError, world_of_particle
from warpdem.engine.model import ModelError
from warpdem.interactions.tool import Tool, ToolError, ToolMotion, particles_overlapping
from warpdem.interactions.tool_group import ToolGroup
from warpdem.interactions.tool_shapes import flat_blade

from helpers import DEVICE, material

BOX = (0.12, 0.05, 0.08)  # [m]
RADIUS = 0.003  # [m]
DT = 2e-5  # [s]


def _bed(seed: int = 3, worlds=None) -> np.ndarray:
    """A jittered lattice of spheres filling the lower half of the box [m], (N, 3), less those that the blades
    of ``worlds`` (default: all of WORLDS) overlap."""
    rng = np.random.default_rng(seed)
    step = 2.05 * RADIUS
    axes = [np.arange(RADIUS * 1.1, extent - RADIUS * 1.1, step) for extent in (BOX[0], BOX[1], 0.5 * BOX[2])]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    bed = grid + rng.uniform(-0.02, 0.02, grid.shape) * RADIUS
    keep = np.ones(len(bed), dtype=bool)
    for rake, depth, _ in (WORLDS if worlds is None else worlds):  # room for the blades
        keep &= ~particles_overlapping(*_blade(rake, depth), bed, np.full(len(bed), 1.2 * RADIUS))
    return bed[keep]


def _blade(rake: float, depth: float):
    v, t = flat_blade(0.03, 0.06, 0.006, rake)
    surface = 0.5 * BOX[2] - 1.5 * RADIUS
    return v + np.array([0.015, 0.5 * BOX[1], surface - depth]), t


# each world: (rake [deg], depth [m], speed [m/s])
WORLDS = [(45.0, 0.012, 1.0), (60.0, 0.018, 2.0), (30.0, 0.010, 1.5)]


def _run(worlds, steps: int, positions, path: str = "particle", group: bool = False):
    """Run the given worlds in one simulation (their tools as separate interactions, or as one ToolGroup);
    returns per world (positions, velocities, spins, force history, triangle load) and the simulation."""
    soil = material("soil")
    builder = ModelBuilder()
    builder.add_material(soil)
    builder.set_pair("soil", "soil", friction=0.5, restitution=0.3)
    beds = positions if isinstance(positions, list) else None
    builder.add_particles(beds[0] if beds else positions, RADIUS, soil)
    if beds:  # a bed of its own for each world
        for bed in beds[1:]:
            builder.begin_world()
            builder.add_particles(bed, RADIUS, soil)
    elif len(worlds) > 1:
        builder.replicate_world(len(worlds) - 1)
    builder.add_box_walls((0.0, 0.0, 0.0), BOX, soil, open_top=True)
    model = builder.finalize(device=DEVICE)
    tools = []
    for k, (rake, depth, speed) in enumerate(worlds):
        v, t = _blade(rake, depth)
        tools.append(Tool(f"blade{k}", v, t, soil, motion=ToolMotion(velocity=(speed, 0.0, 0.0)), record_every=10,
                          world=k if len(worlds) > 1 else None))
    # the same contact path for every size (the automatic choice depends on the particle count on a GPU)
    interactions = [ToolGroup(tools)] if group else tools
    sim = Simulation(model, dt=DT, contact=ContactLaw(normal="hertz", tangential="history"), interactions=interactions,
                     check_interval=200, contact_path=path)
    sim.step(steps)
    x, v, w = sim.positions(), sim.velocities(), sim.angular_velocities()
    out = []
    for k, (first, count) in enumerate(model.world_ranges):
        sl = slice(first, first + count)
        out.append((x[sl], v[sl], w[sl], tools[k].force_history()["force"], tools[k].triangle_load()))
    return out, sim


@pytest.mark.parametrize("path,group", [(p, False) for p in CONTACT_PATHS] + [("particle", True), ("slot", True)])
def test_each_world_is_bitwise_its_run_alone(path, group):
    positions = _bed()
    steps = 1200
    batched, sim = _run(WORLDS, steps, positions, path, group)
    model = sim.model
    assert model.world_count == len(WORLDS)
    assert model.world_ranges == tuple((k * len(positions), len(positions)) for k in range(len(WORLDS)))
    rebuilds = []
    for k, world in enumerate(WORLDS):
        (alone,), single = _run([world], steps, positions, path)
        rebuilds.append(single.report()["rebuilds"])
        for name, a, b in zip(("positions", "velocities", "spins", "tool force", "triangle load"), batched[k], alone):
            assert a.shape == b.shape
            assert np.array_equal(a, b), f"world {k}: {name} differ from its run alone (largest {np.abs(a - b).max():g})"
    # the batch rebuilds its lists whenever any world needs it, with a skin twice a single run's (default_skin):
    # at other steps than each world alone (here 75, 203 and 109 rebuilds alone, 103 batched), so the equality
    # above holds whatever the rebuild timing
    assert sim.skin == pytest.approx(2.0 * single.skin, rel=1e-12)
    assert sum(r != sim.report()["rebuilds"] for r in rebuilds) >= 2, (rebuilds, sim.report()["rebuilds"])
    # the worlds did run different tools into the same bed: their forces differ, and the blades did cut
    forces = [np.abs(w[3][:, 0]).mean() for w in batched]
    assert min(forces) > 0.1, forces  # [N]
    assert len({round(f, 6) for f in forces}) == len(WORLDS), forces


def test_worlds_of_different_beds_in_a_tool_group():
    # each world carved for its own blade only (the sweep's case: worlds of unequal size): each world is still
    # bitwise its run alone
    beds = [_bed(worlds=[w]) for w in WORLDS]
    assert len({len(b) for b in beds}) > 1  # unequal worlds
    batched, sim = _run(WORLDS, 600, beds, "particle", group=True)
    for k, world in enumerate(WORLDS):
        (alone,), _ = _run([world], 600, beds[k], "particle")
        for name, a, b in zip(("positions", "velocities", "spins", "tool force", "triangle load"), batched[k], alone):
            assert np.array_equal(a, b), f"world {k}: {name} differ from its run alone"


def test_world_errors_are_clear():
    soil = material("soil")
    builder = ModelBuilder()
    builder.add_material(soil)
    builder.set_pair("soil", "soil", friction=0.5, restitution=0.3)
    with pytest.raises(ModelError, match="world 0 has no particles"):
        builder.begin_world()
    builder.add_particles(_bed()[:50], RADIUS, soil)
    builder.replicate_world(1)
    with pytest.raises(ModelError, match="replicate_world"):
        builder.replicate_world(1)
    builder.add_box_walls((0.0, 0.0, 0.0), BOX, soil, open_top=True)
    model = builder.finalize(device=DEVICE)
    v, t = _blade(45.0, 0.01)
    with pytest.raises(ToolError, match="give the tool its world"):
        Simulation(model, dt=DT, interactions=[Tool("blade", v, t, soil)])
    with pytest.raises(ToolError, match="world 5 does not exist"):
        Simulation(model, dt=DT, interactions=[Tool("blade", v, t, soil, world=5)])
    with pytest.raises(ValueError, match="batched worlds"):
        Simulation(model, dt=DT, reorder_every=100)
    empty = ModelBuilder()
    empty.add_material(soil)
    empty.set_pair("soil", "soil", friction=0.5, restitution=0.3)
    empty.add_particles(_bed()[:10], RADIUS, soil)
    empty.begin_world()
    with pytest.raises(ModelError, match="world 1 has no particles"):
        empty.finalize(device=DEVICE)


def test_tool_group_errors_are_clear():
    soil = material("soil")
    v, t = _blade(45.0, 0.01)
    with pytest.raises(ToolError, match="has no world"):
        ToolGroup([Tool("a", v, t, soil)])
    with pytest.raises(ToolError, match="two tools in one world"):
        ToolGroup([Tool("a", v, t, soil, world=0), Tool("b", v, t, soil, world=0)])
    with pytest.raises(ToolError, match="one record_every"):
        ToolGroup([Tool("a", v, t, soil, world=0), Tool("b", v, t, soil, world=1, record_every=5)])


def test_a_failing_world_is_named_by_the_error():
    # three worlds of 20 spheres each; world 1 alone holds a pair created 0.6 radii into each other (the overlap
    # guard's limit is 0.5): the error must name that world (and a particle of its index range), so that a batch
    # can be made again without it; the same bed without the pair runs
    soil = material("soil")
    bed = _bed()[:20]
    bad = bed.copy()
    bad[1] = bad[0] + np.array([1.4 * RADIUS, 0.0, 0.0])  # centres 1.4 r apart: overlap 0.6 r
    builder = ModelBuilder()
    builder.add_material(soil)
    builder.set_pair("soil", "soil", friction=0.5, restitution=0.3)
    for k, positions in enumerate((bed, bad, bed)):
        if k:
            builder.begin_world()
        builder.add_particles(positions, RADIUS, soil)
    builder.add_box_walls((0.0, 0.0, 0.0), BOX, soil, open_top=True)
    model = builder.finalize(device=DEVICE)
    sim = Simulation(model, dt=DT, contact=ContactLaw(normal="hertz", tangential="history"), check_interval=10)
    with pytest.raises(SimulationError, match="overlap") as failure:
        sim.step(10)
    first, count = model.world_ranges[1]
    assert failure.value.world == 1
    assert first <= failure.value.particle < first + count
    assert world_of_particle(model.world_ranges, model.world_ranges[2][0]) == 2
    assert world_of_particle(model.world_ranges, model.particle_count) is None
