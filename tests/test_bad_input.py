"""No silent wrong answers (issue 12): a battery of bad scenes, files and arguments.

Each case runs the ``warpdem`` command as a user would and checks that it stops with exit
code 2 and a message that names the prim and attribute (or the file, argument or folder)
and what to do, before any settling starts (no settled bed is cached in the output
folder), and that nothing already written is lost. The cases issue 12 found come first,
then those handled before, so that they stay handled.
"""

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from helpers import DEVICE
from test_results_resume import small_scene

from warpdem import cli
from warpdem.scene.folder import LOCK_FILE, OutputFolderError
from warpdem.scene.runner import run_scene
from warpdem.scene.usd import save_scene

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = (ROOT / "scenes" / "default.usda").read_text()
BLADE = "/Scene/Tools/blade"


def edited(old: str, new: str) -> str:
    """The default scene's text with one line changed (the line must be there)."""
    assert old in DEFAULT, old
    return DEFAULT.replace(old, new)


def mesh_tool(text: str, change) -> str:
    """The default scene with its blade as a mesh tool whose points are ``change(points)``."""
    stage = Usd.Stage.CreateInMemory()
    stage.GetRootLayer().ImportFromString(text)
    prim = stage.GetPrimAtPath(BLADE)
    prim.GetAttribute("warpdem:tool:shape").Set("mesh")
    for a in prim.GetAttributes():
        if a.GetName().startswith("warpdem:tool:geometry:"):
            prim.RemoveProperty(a.GetName())
    points = UsdGeom.Mesh(prim).GetPointsAttr()
    points.Set([tuple(float(c) for c in p) for p in change(np.array(points.Get(), dtype=np.float64))])
    return stage.GetRootLayer().ExportToString()


def flattened(points):
    """Every point on one line: every triangle has zero area."""
    out = points.copy()
    out[:, 1:] = 0.0
    return out


# (what is wrong, the scene text, the start of the message (prim: attribute:), words the message must hold)
BAD_SCENES = [
    # tool placement and travel
    ("tool below the floor", edited("warpdem:tool:depth = 0.04", "warpdem:tool:depth = 0.1"),
     f"{BLADE}: warpdem:tool:depth:", ["below the bin floor", "use a depth <="]),
    ("tool past the bin's end", edited("warpdem:tool:startX = 0.05", "warpdem:tool:startX = 0.35"),
     f"{BLADE}: warpdem:tool:startX:", ["end wall", "use start_x <="]),
    ("tool outside a side wall", edited("warpdem:tool:lateralOffset = 0", "warpdem:tool:lateralOffset = 0.06"),
     f"{BLADE}: warpdem:tool:lateralOffset:", ["side walls", "use a lateral_offset in"]),
    ("travel into the end wall", edited("warpdem:motion:speed = 1", "warpdem:motion:speed = 2"),
     f"{BLADE}: warpdem:motion:speed:", ["past the bin's end wall", "shorten run.duration to <= 0.12 s"]),
    ("tool wider than the bin", edited("warpdem:tool:geometry:width = 0.05", "warpdem:tool:geometry:width = 0.2"),
     f"{BLADE}: warpdem:tool:geometry", ["wider than the bin"]),
    # types and names
    ("int where a length is a double", edited("custom double warpdem:tool:depth = 0.04", "custom int warpdem:tool:depth = 1"),
     f"{BLADE}: warpdem:tool:depth:", ["has type int, expected double", "declare it `double"]),
    ("misspelt optional attribute", edited("warpdem:tool:lateralOffset", "warpdem:tool:lateralOfset"),
     f"{BLADE}: warpdem:tool:lateralOfset:", ["unknown attribute", "did you mean warpdem:tool:lateralOffset?"]),
    ("misspelt shape parameter", edited("warpdem:tool:geometry:rake_deg", "warpdem:tool:geometry:rake_dg"),
     f"{BLADE}: warpdem:tool:geometry:rake_dg:", ["not a parameter of flat_blade", "did you mean 'rake_deg'?"]),
    ("misspelt part prim", edited('    def Scope "Contact"', '    def Scope "Bond"\n    {\n    }\n\n    def Scope "Contact"'),
     "/Scene/Bond:", ["unknown prim", "did you mean Bonds?"]),
    # units
    ("mesh in mm declared as metres", mesh_tool(DEFAULT, lambda p: 1000.0 * p),
     f"{BLADE}: points:", ["implausible", "units are likely wrong", "if its numbers are mm read as m, it is 0.1676 m"]),
    ("mesh in metres scaled as mm", mesh_tool(DEFAULT, lambda p: p / 1000.0),
     f"{BLADE}: points:", ["implausible", "if its numbers are m read as mm, it is 0.1676 m"]),
    ("mesh with no area", mesh_tool(DEFAULT, flattened),
     f"{BLADE}: faceVertexIndices:", ["all 12 triangles have zero area"]),
    ("wrong metersPerUnit", edited("metersPerUnit = 1", "metersPerUnit = 0.01"),
     "/Scene/Bin: warpdem:bin:length:", ["not a plausible bin length", "metersPerUnit"]),
    ("wrong kilogramsPerUnit", edited("kilogramsPerUnit = 1", "kilogramsPerUnit = 1000"),
     "/Scene/Materials/soil: physics:density:", ["not a plausible density", "kilogramsPerUnit"]),
    # time
    ("output interval longer than the run", edited("warpdem:run:outputInterval = 0.01", "warpdem:run:outputInterval = 0.5"),
     "/Scene/Run: warpdem:run:outputInterval:", ["longer than the tool run", "at most the duration"]),
    ("dt that does not divide the interval", edited("warpdem:run:dt = 0.00004", "warpdem:run:dt = 0.00003"),
     "/Scene/Run: warpdem:run:outputInterval:", ["not a whole number of time steps", "use 0.00999 s (333 steps)"]),
    # handled before issue 12
    ("negative radius", edited("warpdem:bed:radiusMin = 0.004", "warpdem:bed:radiusMin = -0.004"),
     "/Scene/Bed: warpdem:bed:radiusMin:", ["must be > 0"]),
    ("missing required attribute", edited("        custom double warpdem:motion:speed = 1\n", ""),
     f"{BLADE}: warpdem:motion:speed:", ["missing (expected double [speed])"]),
    ("unknown contact part", edited('warpdem:contact:normal = "hertz"', 'warpdem:contact:normal = "hooke"'),
     "/Scene/Contact: warpdem:contact:normal:", ["unknown normal contact part 'hooke'"]),
    ("unknown tool shape", edited('warpdem:tool:shape = "flat_blade"', 'warpdem:tool:shape = "spade"'),
     f"{BLADE}: warpdem:tool:shape:", ["unknown tool shape 'spade'"]),
    ("wrong type", edited("custom double warpdem:bin:length = 0.3", 'custom string warpdem:bin:length = "0.3"'),
     "/Scene/Bin: warpdem:bin:length:", ["has type string, expected double"]),
    ("unreadable file", "#usda 1.0\n def Xform \"x\" {{{", "", ["not a readable USD stage"]),
]


@pytest.mark.parametrize("what, text, where, words", BAD_SCENES, ids=[c[0] for c in BAD_SCENES])
def test_a_bad_scene_exits_2_naming_prim_attribute_and_remedy_before_settling(what, text, where, words, tmp_path,
                                                                             capsys):
    """Exit 2; the message starts with PRIM: ATTRIBUTE: and says what to change; no output folder is made."""
    scene = tmp_path / "bad.usda"
    scene.write_text(text)
    out = tmp_path / "out"
    assert cli.main(["run", str(scene), "-o", str(out), "--device", DEVICE]) == 2
    err = capsys.readouterr().err
    lines = [line.strip().removeprefix("- ") for line in err.splitlines()]
    assert any(line.startswith(where) and all(w in line for w in words) for line in lines), err
    assert not out.exists()  # refused before anything was written, let alone settled


def test_a_duration_override_that_runs_the_tool_into_the_wall_exits_2_before_settling(tmp_path, capsys):
    """--duration is checked like the scene's own: travel 0.3 m at 1 m/s from x = 0.05 m meets the end wall."""
    scene = tmp_path / "default.usda"
    scene.write_text(DEFAULT)
    out = tmp_path / "out"
    assert cli.main(["run", str(scene), "-o", str(out), "--duration", "0.3"]) == 2
    err = capsys.readouterr().err
    assert "tools.blade.speed: travel 0.3 m (1 m/s x 0.3 s)" in err and "shorten run.duration to <= 0.24 s" in err
    assert not out.exists()


def test_run_scene_refuses_the_readme_speed_example_before_settling(tmp_path):
    """The Python path goes through the same check: the default scene at 2 m/s for 0.18 s reaches x = 0.41 m."""
    from warpdem.scene import SceneError, set_parameter
    from warpdem.scene.usd import load_scene

    scene = load_scene(ROOT / "scenes" / "default.usda")
    set_parameter(scene, "tool.speed", 2.0)
    with pytest.raises(SceneError, match=r"tools.blade.speed: travel 0.36 m .* to x = 0.41 m, past the bin's end"):
        run_scene(scene, tmp_path / "out", device=DEVICE)
    assert not (tmp_path / "out").exists()


def test_a_duration_that_is_not_whole_frames_is_run_to_the_next_frame_with_a_warning(tmp_path, caplog):
    """0.037 s at 5 ms a frame is 7.4 frames: the run goes on to 0.04 s, and says so before anything runs."""
    import dataclasses

    scene = small_scene()
    scene.run = dataclasses.replace(scene.run, duration=0.037)
    in_the_way = tmp_path / "file"
    in_the_way.write_text("")
    with caplog.at_level("WARNING", logger="warpdem"), pytest.raises(OutputFolderError):
        run_scene(scene, in_the_way, device=DEVICE)
    assert "run.duration 0.037 s is 7.4 output intervals of 0.005 s: the run goes on to 0.04 s (8 frames)" in caplog.text


def test_a_tool_misplaced_on_the_settled_surface_is_refused_by_build_simulation():
    """After settling, the placement is checked again on the settled surface (here 40 mm below the fill height)."""
    from warpdem.scene import SceneError
    from warpdem.scene.build import Bed, build_simulation

    scene = small_scene()  # fill height 40 mm, blade 15 mm deep
    n = 4
    bed = Bed(np.zeros((n, 3), np.float32) + 0.01, np.full(n, 0.004, np.float32), np.zeros((n, 3), np.float32),
              np.zeros((n, 3), np.float32), surface=0.01)
    # the soil surface by the blade's depth_from: the mean of the column tops (over the bed, or over the blade's
    # strip), here every sphere's top z + r = 14 mm; the bed's top as given, 10 mm; an unknown rule is named
    expected = {"bed": r"tools.blade.depth: .* the settled soil surface \(z = 0.014 m\) .* below the bin floor",
                "path": r"tools.blade.depth: .* the settled soil surface over its path \(z = 0.014 m\) .* below the "
                        r"bin floor",
                "bed_top": r"tools.blade.depth: .* the settled bed's top \(z = 0.01 m\) .* below the bin floor",
                "top": r"tools.blade.depth_from: unknown depth reference 'top' \(choose one of: bed, path, bed_top\)"}
    for rule, message in expected.items():
        placed = dataclasses.replace(scene, tools=[dataclasses.replace(scene.tools[0], depth_from=rule)])
        with pytest.raises(SceneError, match=message):
            build_simulation(placed, bed, device=DEVICE)


# ---------------------------------------------------------------------------------------------
# arguments, files and folders


@pytest.fixture
def small_file(tmp_path):
    return save_scene(small_scene(), tmp_path / "small.usda")


def test_an_unknown_device_exits_2_naming_it(small_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["run", str(small_file), "-o", str(out), "--device", "cuda:7"]) == 2
    err = capsys.readouterr().err
    assert "device 'cuda:7'" in err and "this machine has: cpu" in err and "--resume" not in err
    assert not out.exists()


def test_an_output_path_that_is_a_file_exits_2(small_file, tmp_path, capsys):
    out = tmp_path / "taken"
    out.write_text("keep me")
    assert cli.main(["run", str(small_file), "-o", str(out), "--device", DEVICE]) == 2
    err = capsys.readouterr().err
    assert f"{out}: is a file, not a folder" in err and "--resume" not in err
    assert out.read_text() == "keep me"


def test_an_output_folder_that_cannot_be_made_exits_2(small_file, capsys):
    out = Path("/proc/warpdem-out")  # not writable, even by root
    assert cli.main(["run", str(small_file), "-o", str(out), "--device", DEVICE]) == 2
    err = capsys.readouterr().err
    assert f"{out}: cannot create the output folder" in err and "--resume" not in err


def test_import_tool_into_an_unwritable_path_exits_2(tmp_path, capsys):
    stl = tmp_path / "plate.stl"
    from warpdem.interactions.tool_shapes import rectangle, write_mesh

    write_mesh(stl, *rectangle(0.1, 0.05))
    assert cli.main(["import-tool", str(stl), "-o", "/proc/warpdem/plate.usda"]) == 2
    assert "/proc/warpdem/plate.usda: cannot write the tool mesh" in capsys.readouterr().err


def test_import_tool_warns_of_a_mesh_whose_size_suggests_other_units(tmp_path, capsys):
    """A 56 x 20 mm plate written in millimetres, imported with the default --units m, is 59 m across: it is written
    (a scene run refuses it against its bin), with a warning that names the file and --units."""
    from warpdem.interactions.tool_shapes import rectangle, write_mesh

    stl = tmp_path / "plate_mm.stl"
    write_mesh(stl, *rectangle(0.056, 0.02), units="mm")
    assert cli.main(["import-tool", str(stl), "-o", str(tmp_path / "plate.usda")]) == 0
    err = capsys.readouterr().err
    assert f"warpdem: warning: {stl} is 59.46 m across with --units m" in err and "right --units" in err


def test_a_corrupt_stl_exits_2_naming_the_file(tmp_path, capsys):
    bad = tmp_path / "broken.stl"
    bad.write_bytes(b"solid broken\nfacet normal 0 0 1\n outer loop\n  vertex 0 0 x\n" + os.urandom(64))
    assert cli.main(["import-tool", str(bad), "-o", str(tmp_path / "broken.usda")]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:" in err and "Traceback" not in err and "ModuleNotFoundError" not in err


def test_a_reader_package_missing_is_named_as_such(tmp_path, monkeypatch):
    """trimesh imports some readers (charset_normalizer for text STL) only when a file needs them: the message
    names the package to install and the file, not a bare ModuleNotFoundError."""
    import trimesh

    from warpdem.interactions.mesh_io import MeshError, load_tool_mesh

    def load(*args, **kwargs):
        raise ModuleNotFoundError("No module named 'charset_normalizer'", name="charset_normalizer")

    monkeypatch.setattr(trimesh, "load", load)
    stl = tmp_path / "part.stl"
    stl.write_text("solid part\nendsolid part\n")
    with pytest.raises(MeshError, match=rf"{stl}: cannot be read: .* needs the Python package 'charset_normalizer'"):
        load_tool_mesh(stl)
    text = (ROOT / "pyproject.toml").read_text()
    assert '"charset-normalizer' in text.split("dependencies = [")[1].split("]")[0]  # and it is a dependency


def test_a_folder_with_an_earlier_result_is_not_overwritten_without_overwrite(small_file, tmp_path, capsys):
    """Exit 2 naming --overwrite; the earlier files are untouched, byte for byte."""
    out = tmp_path / "out"
    out.mkdir()
    earlier = {"result.usda": "#usda 1.0\n", "forces.csv": "tool,time_s\nblade,0.1\n", "report.json": "{}"}
    for name, text in earlier.items():
        (out / name).write_text(text)
    assert cli.main(["run", str(small_file), "-o", str(out), "--device", DEVICE]) == 2
    err = capsys.readouterr().err
    assert "holds the result of an earlier run" in err and "--overwrite" in err
    assert {name: (out / name).read_text() for name in earlier} == earlier
    assert not list(out.glob("bed-*.npz")) and not (out / LOCK_FILE).exists()


def test_a_stopped_run_is_not_overwritten_and_resume_is_offered(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "checkpoint.npz").write_bytes(b"x")
    with pytest.raises(OutputFolderError, match="holds a stopped run .* --resume to continue it"):
        run_scene(small_scene(), out, device=DEVICE)
    assert (out / "checkpoint.npz").read_bytes() == b"x"


def test_overwrite_replaces_an_earlier_result(tmp_path):
    """run_scene(..., overwrite=True) removes the earlier result files first and writes its own."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "forces.csv").write_text("tool,time_s\nold,1\n")
    (out / "bonds.csv").write_text("stale")
    result = run_scene(small_scene(), out, device=DEVICE, overwrite=True, previews=False)
    assert "old" not in result.csv.read_text() and not (out / "bonds.csv").exists()
    assert not (out / LOCK_FILE).exists()  # released at the end


def test_ctrl_c_during_settling_gives_no_resume_advice_and_releases_the_folder(small_file, tmp_path, monkeypatch,
                                                                                capsys):
    import warpdem.scene.runner as runner

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "make_bed", interrupted)
    out = tmp_path / "out"
    assert cli.main(["run", str(small_file), "-o", str(out), "--device", DEVICE]) == 1
    err = capsys.readouterr().err
    assert "stopped (interrupted)" in err and "nothing to resume" in err and "--resume" not in err
    assert not (out / LOCK_FILE).exists()


def test_a_lock_left_by_a_dead_run_is_taken_over_with_a_warning(tmp_path, monkeypatch, caplog):
    """A lock file nobody holds (its process died) does not block the folder; a warning says whose it was."""
    import warpdem.scene.runner as runner

    class Settling(Exception):
        pass

    def settle(*args, **kwargs):
        raise Settling  # got past the folder checks: enough

    monkeypatch.setattr(runner, "make_bed", settle)
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_FILE).write_text("process 4194303 on somewhere since 2026-01-01 00:00:00\n")
    with caplog.at_level("WARNING", logger="warpdem"), pytest.raises(Settling):
        run_scene(small_scene(), out, device=DEVICE)
    assert "took over the lock left by a run that stopped without releasing it (process 4194303" in caplog.text


def test_two_concurrent_runs_into_one_folder_the_second_is_refused_and_the_first_completes(small_file, tmp_path):
    """Two processes: the second exits 2 naming the first; the first exits 0 with every force row once, in order."""
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    command = [sys.executable, "-m", "warpdem", "run", str(small_file), "-o", str(out), "--device", DEVICE]
    first = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lock = out / LOCK_FILE
    deadline = time.time() + 120
    while not (lock.exists() and lock.read_text().startswith("process")) and first.poll() is None:
        assert time.time() < deadline, "the first run never took the lock"
        time.sleep(0.05)
    assert first.poll() is None, first.communicate()
    os.kill(first.pid, signal.SIGSTOP)  # held mid-run (with its lock), however fast it would have finished
    try:
        second = subprocess.run(command, env=env, capture_output=True, text=True, timeout=120)
    finally:
        os.kill(first.pid, signal.SIGCONT)
    assert second.returncode == 2, second.stderr
    assert f"in use by another warpdem run (process {first.pid} on" in second.stderr
    stdout, stderr = first.communicate(timeout=300)
    assert first.returncode == 0, stderr
    assert "done:" in stdout
    times = np.loadtxt(out / "forces.csv", delimiter=",", skiprows=1, usecols=1)
    scene = small_scene()
    assert len(times) == scene.run.frame_count * scene.run.steps_per_frame // scene.tools[0].record_every
    assert np.all(np.diff(times) > 0)


# ---------------------------------------------------------------------------------------------
# small things


def test_version_and_python_m_warpdem(capsys):
    from warpdem import __version__

    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"warpdem {__version__}"
    done = subprocess.run([sys.executable, "-m", "warpdem", "--version"], capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == f"warpdem {__version__}"


def test_info_prints_the_whole_first_paragraph_and_says_which_count_it_shows(capsys):
    assert cli.main(["info", str(ROOT / "scenes" / "default.usda")]) == 0
    out = capsys.readouterr().out
    assert "moving 0.18 m at 1 m/s." in " ".join(out.split())  # the description's first paragraph, not its first line
    assert "placed; the run starts with these less the ones the tools overlap" in out


def test_warp_lines_stay_off_stdout_unless_verbose(small_file):
    """`warpdem info` prints only its own lines on stdout: no Warp banner or module-load lines; -v shows the banner,
    on stderr."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    quiet = subprocess.run([sys.executable, "-m", "warpdem", "info", str(small_file)], capture_output=True, text=True,
                           env=env, timeout=120)
    assert quiet.returncode == 0, quiet.stderr
    assert "Warp" not in quiet.stdout and "initialized" not in quiet.stderr  # (a CPU machine's CUDA note may stay)
    assert all(line[:10].rstrip() in ("scene", "contact", "materials", "bin", "particles", "tool", "bonds", "dt",
                                      "steps", "memory", "") for line in quiet.stdout.splitlines()), quiet.stdout
    loud = subprocess.run([sys.executable, "-m", "warpdem", "info", "-v", str(small_file)], capture_output=True,
                          text=True, env=env, timeout=120)
    assert "initialized" in loud.stderr and "Warp" not in loud.stdout


def test_the_progress_line_leaves_no_stray_characters_and_ends_before_a_message():
    """On a terminal a shorter line is padded over the longer one before it; end_line() closes an open line."""
    import io

    from warpdem.scene.runner import Progress

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    stream = Terminal()
    progress = Progress(stream=stream)
    progress.begin("run")
    progress.update("run", 10, 1000, 0.001, draught=12345.6)
    progress._last = 0.0
    progress.update("run", 20, 1000, 0.002)  # no draught: a shorter line
    first, second = stream.getvalue().split("\r")[1:]
    assert len(second) >= len(first)
    progress.end_line()
    assert stream.getvalue().endswith("\n")


def test_run_t_narrow_writes_outside_the_project_tree_by_default():
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import run_t_narrow
    finally:
        sys.path.remove(str(ROOT / "tools"))
    assert not Path(run_t_narrow.DEFAULT_CSV).resolve().is_relative_to(ROOT)
