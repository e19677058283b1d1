"""Sweeps with batched worlds (issue 16): runs that differ only in their tools share one simulation
(warpdem.scene.batch), and the sweep's table is the one of the runs made one by one, to the last digit.

The reference is the same sweep made run by run (each run's physics is checked elsewhere: tests of the
contacts against analytic solutions, T_narrow against LIGGGHTS); what is checked here is that batching
changes no number, that runs which cannot share a simulation are kept apart, and that a failing run in a
batch is still a row with its own reason while the others are done.
"""

from sweep_helpers import tiny_scene

from warpdem.sweep import grid_plan, read_table, run_sweep
from warpdem.sweep.execute import batch_size, batches

PLAN = ["tool.depth=0.02,0.03", "tool.geometry.rake_deg=45,90"]


def _cells(rows):
    """Every cell of each row of sweep.csv, less the wall time and the batch size (how it ran, not what it gave)."""
    return [{k: v for k, v in row.items() if not k.startswith(("wall_time", "batch"))} for row in rows]


def test_a_batched_sweep_gives_the_table_of_runs_made_one_by_one(tmp_path):
    scene = tiny_scene()
    plan = grid_plan(scene, PLAN)
    alone = run_sweep(scene, plan, tmp_path / "alone", workers=0, previews=False, plots=False, batch=1)
    batched = run_sweep(scene, plan, tmp_path / "batched", workers=0, previews=False, plots=False, batch=4)
    assert [r["status"] for r in alone.rows] == ["done"] * 4, [r["error"] for r in alone.rows]
    assert [r["batch"] for r in alone.rows] == [1] * 4
    assert [r["batch"] for r in batched.rows] == [4] * 4  # one simulation of four worlds
    assert _cells(read_table(batched.csv)[1]) == _cells(read_table(alone.csv)[1])  # as written: every digit
    for a, b in zip(alone.rows, batched.rows):  # each run's force history, byte for byte
        assert (tmp_path / "alone" / a["folder"] / "forces.csv").read_bytes() == \
            (tmp_path / "batched" / b["folder"] / "forces.csv").read_bytes()
    # the tools differ: the draughts do
    assert len({round(r["draught_mean"], 9) for r in batched.rows}) == 4


def test_worlds_with_beds_of_their_own_are_their_runs_made_one_by_one(tmp_path):
    # the calibration loop's replicates: other bed seeds, each world its own settled bed, one simulation
    scene = tiny_scene()
    plan = grid_plan(scene, ["bed.seed=1,2", "tool.depth=0.02,0.03"])
    alone = run_sweep(scene, plan, tmp_path / "alone", workers=0, previews=False, plots=False, batch=1)
    batched = run_sweep(scene, plan, tmp_path / "batched", workers=0, previews=False, plots=False, batch=4)
    assert [r["status"] for r in batched.rows] == ["done"] * 4, [r["error"] for r in batched.rows]
    assert [r["batch"] for r in batched.rows] == [4] * 4
    assert len({r["bed"] for r in batched.rows}) == 2  # two beds in the one simulation
    assert _cells(read_table(batched.csv)[1]) == _cells(read_table(alone.csv)[1])
    for a, b in zip(alone.rows, batched.rows):
        assert (tmp_path / "alone" / a["folder"] / "forces.csv").read_bytes() == \
            (tmp_path / "batched" / b["folder"] / "forces.csv").read_bytes()
    # the beds differ: the same depth on the other bed gives another draught
    by = {(r["bed.seed"], r["tool.depth"]): r["draught_mean"] for r in batched.rows}
    assert by[(1, 0.02)] != by[(2, 0.02)] and by[(1, 0.03)] != by[(2, 0.03)]


def test_runs_that_cannot_share_a_simulation_are_kept_apart(tmp_path):
    scene = tiny_scene()
    tasks = [{"index": k, "scene": scene, "condition": c, "folder": str(tmp_path)}
             for k, c in enumerate(grid_plan(scene, ["tool.depth=0.02,0.03", "run.duration=0.06,0.08"]).conditions)]
    groups = batches(tasks, 8)
    # the run's length is not a tool setting: two groups (one per duration) of two depths each
    assert sorted(sorted(t["condition"]["tool.depth"] for t in g) for g in groups) == [[0.02, 0.03], [0.02, 0.03]]
    assert all(len({t["condition"]["run.duration"] for t in g}) == 1 for g in groups)
    assert [len(g) for g in batches(tasks[:2], 1)] == [1, 1]
    assert batch_size("auto", "cpu") == 1 and batch_size(3, "cpu") == 3


def test_a_batch_that_fails_is_made_run_by_run(tmp_path, monkeypatch):
    # one world's error stops the whole simulation: then each run is made alone, so that a failing run is a
    # row with its own reason and the others are done (here the batch itself is made to fail)
    import warpdem.scene.batch

    def broken(*args, **kwargs):
        raise RuntimeError("a world of the batch failed")

    monkeypatch.setattr(warpdem.scene.batch, "run_batch", broken)
    scene = tiny_scene()
    result = run_sweep(scene, grid_plan(scene, ["tool.depth=0.02,0.03"]), tmp_path, workers=0, previews=False,
                       plots=False, batch=2)
    assert [r["status"] for r in result.rows] == ["done", "done"], [r["error"] for r in result.rows]
    assert [r["batch"] for r in result.rows] == [1, 1]


def test_a_batch_whose_one_world_fails_is_made_again_without_it(tmp_path, monkeypatch):
    # the error names the failing world (SimulationError.world, tests/test_worlds.py): on a GPU that run is made
    # alone and the others again as one batch (here the stand-in fails any batch that holds the 0.03 m run, and
    # the device is taken for a GPU: on the CPU each run is made alone, as in the test above)
    import warpdem.engine.guards
    import warpdem.scene.batch
    from warpdem.engine.guards import SimulationError

    monkeypatch.setattr(warpdem.engine.guards, "runs_on_gpu", lambda device: True)

    real = warpdem.scene.batch.run_batch
    made = []

    def failing_world(scenes, folders, **kwargs):
        depths = [round(s.tools[0].depth, 6) for s in scenes]
        made.append(depths)
        if 0.03 in depths:
            failure = SimulationError("overlap of 0.6 radii (limit 0.5) at step 3", particle=0)
            failure.world = depths.index(0.03)
            raise failure
        return real(scenes, folders, **kwargs)

    monkeypatch.setattr(warpdem.scene.batch, "run_batch", failing_world)
    scene = tiny_scene()
    result = run_sweep(scene, grid_plan(scene, ["tool.depth=0.02,0.03,0.025"]), tmp_path, workers=0,
                       previews=False, plots=False, batch=3)
    assert made == [[0.02, 0.03, 0.025], [0.02, 0.025]]  # the failing run then alone (run_one, not a batch)
    assert [r["status"] for r in result.rows] == ["done"] * 3, [r["error"] for r in result.rows]
    assert [r["batch"] for r in result.rows] == [2, 1, 2]
