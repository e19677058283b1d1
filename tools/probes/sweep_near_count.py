"""How many particles the paper-sized sweep's contact kernel queries its mesh for, as the sweep engages (issue 16,
target 3).

    python tools/probes/sweep_near_count.py [--device cuda:0]

The paper scene (warpdem.bench.sweep_paper) built as `warpdem run` builds it; at a few steps of the run, the
particles marked near the tool by its last candidate search (each is a BVH query of the 55,412-triangle mesh
every step: tools/probes/sweep_interval.py found tool_contact_forces 73 % of the engaged step) and those in
contact with it (a tool normal set). One JSON line a step.
"""

import argparse
import json

import numpy as np
import warp as wp


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cuda:0")
    p.add_argument("--steps", type=int, nargs="+", default=[3000, 12500, 25000, 40000])
    args = p.parse_args(argv)
    wp.config.quiet = True
    wp.init()
    from warpdem.bench.sweep_paper import paper_scene
    from warpdem.scene.build import build_simulation, make_bed

    scene = paper_scene()
    sim, tools, _ = build_simulation(scene, make_bed(scene, device=args.device), device=args.device)
    tool = tools[0]
    for target in args.steps:
        sim.step(target - sim.state.step_count)
        normals = sim.state.extra[tool._keys["normal"]].numpy()
        print(json.dumps({"step": int(sim.state.step_count), "particles": int(sim.model.particle_count),
                          "near": int(tool._near.numpy().sum()),
                          "touching": int((np.abs(normals).sum(axis=1) > 0).sum())}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
