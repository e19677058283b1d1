"""Sweeps end to end on the CPU (acceptance 2 and 4 of issue 13): a 2 x 2 sweep through the local pool and through
a Dask LocalCluster gives the same table and settles its bed once; a failed run is a row with its reason; a sweep
killed part-way resumes without re-running finished rows; two sweeps into one folder are refused."""

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from sweep_helpers import tiny_scene

from warpdem.scene.build import bed_key
from warpdem.scene.usd import save_scene
from warpdem.sweep import BedCache, MEASURES, SweepError, grid_plan, read_table, run_sweep
from warpdem.sweep.bed_cache import file_lock

ROOT = Path(__file__).resolve().parent.parent
PLAN = ["tool.speed=0.5,1", "tool.geometry.rake_deg=45,90"]


def _measures(rows):
    """Every cell of each row as written, less the wall time (the only column that may differ)."""
    return [{k: v for k, v in row.items() if k != "wall_time"} for row in rows]


def test_local_pool_and_dask_give_the_same_table_and_settle_the_bed_once(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    scene = tiny_scene()
    plan = grid_plan(scene, PLAN)
    local = run_sweep(scene, plan, tmp_path / "local", workers=2, previews=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        # the scheduler's address, as `warpdem sweep --scheduler ADDRESS` gives it
        dask = run_sweep(scene, plan, tmp_path / "dask", scheduler=cluster.scheduler_address, previews=False,
                         plots=False)
        with distributed.Client(cluster) as client:  # a Client of the user's, from Python
            one = run_sweep(scene, grid_plan(scene, ["tool.speed=1"]), tmp_path / "client", client=client,
                            previews=False, plots=False)
    assert one.rows[0]["status"] == "done" and one.rows[0]["draught_mean"] == pytest.approx(
        float(read_table(local.csv)[1][2]["draught_mean"]), rel=1e-12)  # run 2 of the grid: speed 1, rake 45
    columns, local_rows = read_table(local.csv)
    _, dask_rows = read_table(dask.csv)
    assert [r["status"] for r in local_rows] == ["done"] * 4, [r["error"] for r in local_rows]
    assert _measures(local_rows) == _measures(dask_rows)  # bit for bit: same device, same bed, same kernels
    assert set(MEASURES) <= set(local_rows[0])
    assert all(math.isfinite(float(r["draught_mean"])) for r in local_rows)
    # one settled bed for the four runs, settled once, in each sweep's cache; every run read it
    for result in (local, dask):
        cache = BedCache(result.folder / "beds")
        assert [p["key"] for p in cache.preparations()] == [bed_key(scene)]
        assert len(list((result.folder / "beds").glob("bed-*.npz"))) == 1
        info = cache.info(scene)
        assert len(info["layers"]["porosity"]) >= 1 and 0.3 < info["porosity"] < 0.6
    assert "draught_mean [N]" in columns and "tool.speed [m/s]" in columns
    # plots: one a measure against each factor
    assert (local.folder / "plots" / "draught_mean__tool_speed.png").exists()
    assert (local.folder / "plots" / "draught_mean__tool_geometry_rake_deg.png").exists()
    # sweep.usda: each run a variant; flipping the variant flips the particles
    from pxr import Usd

    stage = Usd.Stage.Open(str(local.usd))
    prim = stage.GetDefaultPrim()
    variants = prim.GetVariantSets().GetVariantSet("run")
    assert variants.GetVariantNames() == ["run_000", "run_001", "run_002", "run_003"]
    ends = []
    for name in ("run_000", "run_003"):
        variants.SetVariantSelection(name)
        points = stage.GetPrimAtPath("/Sweep/Particles").GetAttribute("points").Get(stage.GetEndTimeCode())
        ends.append(sum(p[0] for p in points))
    assert ends[0] != ends[1]


def _row_stamp(folder, run):
    return (folder / "runs" / f"run_{run:03d}" / "report.json").stat().st_mtime_ns


def test_a_killed_sweep_resumes_and_a_failed_run_is_a_row(tmp_path):
    """Run 2 asks for a time step 12 times the critical one: its bed preparation refuses it, so it fails with
    that reason while the others run. The sweep is killed (SIGKILL) after its first row and resumed."""
    scene = tiny_scene()
    scene_file = save_scene(scene, tmp_path / "tiny.usda")
    plan_file = tmp_path / "plan.csv"
    plan_file.write_text("tool.speed,run.dt\n0.5,4e-05\n1,4e-05\n1,0.0005\n1.5,4e-05\n")
    out = tmp_path / "sweep"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT)] + sys.path))
    command = [sys.executable, "-m", "warpdem.cli", "sweep", str(scene_file), "--plan", str(plan_file), "-o", str(out),
               "--workers", "0", "--no-previews"]
    proc = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.time() + 120
    try:
        while time.time() < deadline:
            if (out / "sweep.csv").exists() and any(r["status"] == "done" for r in read_table(out / "sweep.csv")[1]):
                break
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep's own process group (started above)
        proc.wait()
    _, rows = read_table(out / "sweep.csv")
    finished = {int(r["run"]): r for r in rows if r["status"] == "done"}
    assert finished and len(finished) < 4, "the sweep was killed before its end"
    stamps = {run: _row_stamp(out, run) for run in finished}
    # the stopped sweep's folder is free (the lock died with it), but it is not swept afresh
    from warpdem.scene.usd import load_scene
    from warpdem.sweep import csv_plan

    scene = load_scene(scene_file)
    plan = csv_plan(scene, plan_file)
    with pytest.raises(SweepError, match="--resume"):
        run_sweep(scene, plan, out, workers=0, previews=False)
    result = run_sweep(scene, plan, out, workers=0, resume=True, previews=False, plots=False)
    assert sorted(result.ran) == sorted(set(range(4)) - set(finished))
    _, rows = read_table(result.csv)
    assert [r["status"] for r in rows] == ["done", "done", "failed", "done"]
    assert "TimeStepError" in rows[2]["error"] and "critical" in rows[2]["error"]
    for run, row in finished.items():  # kept as they were: not run again
        assert rows[run] == row and _row_stamp(out, run) == stamps[run]
    # a second sweep into a folder that a running sweep holds is refused
    with file_lock(out / "sweep.lock"):
        with pytest.raises(SweepError, match="another sweep is running"):
            run_sweep(scene, plan, out, workers=0, resume=True)


def test_the_soil_measures_of_a_bonded_run(tmp_path):
    """One run of the tiny bed with weak bonds (sigma_c = tau_c = 2 kPa: a 4 mm sphere's weight over a bond's
    area is about 0.2 kPa, the blade's pressure far more): the blade breaks bonds, loosens the soil it passes
    and heaves the surface; the breakage map counts every broken bond."""
    import json

    from warpdem.scene import BondSpec

    scene = tiny_scene()
    scene.bonds = BondSpec(normal_stiffness=5e7, shear_stiffness=5e7, normal_strength=2e3, shear_strength=2e3,
                           bonding_gap=5e-4)
    result = run_sweep(scene, grid_plan(scene, ["tool.depth=0.03"]), tmp_path, workers=0, previews=False,
                       plots=False)
    row = result.rows[0]
    assert row["status"] == "done", row["error"]
    assert 0.0 < row["bonds_broken_fraction"] <= 1.0
    assert row["porosity_after"] > row["porosity_before"] and row["loosening"] > 0.0
    assert row["surface_rise_max"] > 0.0 and row["displacement_mean"] > 1e-3
    assert row["draught_work"] > 0.0 and row["draught_peak"] >= row["draught_mean"]
    saved = json.loads((tmp_path / row["folder"] / "measures.json").read_text())
    report = json.loads((tmp_path / row["folder"] / "report.json").read_text())
    broken = report["bonds"]["broken_tension"] + report["bonds"]["broken_shear"]
    assert sum(map(sum, saved["bond_breakage_map_xz"]["counts"])) == broken > 0
    assert saved["units"]["porosity_after"] == "-" and len(saved["surface_profile"]["y_m"]) >= 2


def test_levels_of_a_contact_law_setting_share_one_bed_when_asked(tmp_path):
    """The bed settles with the contact law, so each level of contact.local_damping settles its own bed; with
    share_bed=("contact",) both runs start from the one bed of the scene's own law (the same packing)."""
    scene = tiny_scene()
    plan = grid_plan(scene, ["contact.local_damping=0,0.3"])
    own = run_sweep(scene, plan, tmp_path / "own", workers=0, previews=False, plots=False)
    shared = run_sweep(scene, plan, tmp_path / "shared", workers=0, share_bed=("contact",), previews=False,
                       plots=False)
    assert len(BedCache(own.folder / "beds").preparations()) == 2
    assert [p["key"] for p in BedCache(shared.folder / "beds").preparations()] == [bed_key(scene)]
    assert [r["bed"] for r in shared.rows] == [bed_key(scene)] * 2
    assert all(r["status"] == "done" for r in own.rows + shared.rows)
    # the damping-free level is the scene's own law: the same bed, the same run
    assert shared.rows[0]["draught_mean"] == own.rows[0]["draught_mean"]
    assert shared.rows[1]["draught_mean"] != own.rows[1]["draught_mean"]  # another bed under the same law


def test_a_tool_that_would_reach_the_end_wall(tmp_path):
    """At 3 m/s for 0.08 s the blade would travel 0.24 m from x = 0.03 m in a 0.16 m bin. Today the run stops
    when the blade crushes the soil against the end wall (overlap guard): a failed row with its reason, the other
    run done. Where the scene's validation checks travel against the bin (issue 12), the plan is refused before
    anything runs instead, naming that run."""
    from warpdem.sweep import PlanError

    scene = tiny_scene()
    try:
        plan = grid_plan(scene, ["tool.speed=1,3"])
    except PlanError as exc:
        assert "run 1" in str(exc)
        return
    result = run_sweep(scene, plan, tmp_path, workers=0, previews=False, plots=False)
    assert [r["status"] for r in result.rows] == ["done", "failed"]
    assert "SimulationError" in result.rows[1]["error"] and "overlap" in result.rows[1]["error"]


def test_a_worker_that_dies_is_a_failed_row(tmp_path):
    """A run whose worker process died (a crash, the kernel's OOM killer) comes back from the pool as a future
    holding BrokenProcessPool (from Dask: KilledWorker): it becomes a failed row saying so, the sweep goes on."""
    import concurrent.futures as cf
    from concurrent.futures.process import BrokenProcessPool

    from warpdem.sweep import execute

    class Dead(cf.Future):
        def __init__(self):
            super().__init__()
            self.set_exception(BrokenProcessPool("a process in the pool was terminated abruptly"))

    (row,) = execute._result(Dead(), [{"index": 3, "condition": {"tool.speed": 2.0}, "folder": str(tmp_path),
                                       "device": "cpu"}])  # a group of one task (a batch gives one row a task)
    assert row["run"] == 3 and row["status"] == "failed" and row["tool.speed"] == 2.0
    assert "worker running it died" in row["error"] and "BrokenProcessPool" in row["error"]
    assert math.isnan(row["draught_mean"])
