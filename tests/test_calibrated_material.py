"""A calibrated material as a file that tillage scenes reference (issue 14, acceptance 6).

``warpdem calibrate`` writes ``calibrated_soil.usda`` (:func:`warpdem.scene.usd.write_material`): the soil's
material prim with its calibrated values and the contact-law parts they assume. A tillage scene uses it by
a USD reference from its own material prim; the loader composes it, and refuses the scene when its contact
law lacks a recorded part (a calibrated cohesion energy density is inert without the cohesion part).
"""

import csv
import dataclasses

import numpy as np
import pytest
from pxr import Usd

from sweep_helpers import tiny_scene
from test_bed_file import lattice_spheres, write_text
from warpdem.scene import BedSpec, set_parameter
from warpdem.scene.usd import load_scene, save_scene, write_material

CALIBRATED = {"soil.friction": 0.62, "soil.rolling_friction": 0.11, "soil.cohesion_energy_density": 4.0e5}


def calibrated_material(tmp_path):
    """The soil of a scene as a calibration leaves it (other values, SJKR cohesion switched on), written out."""
    lab = tiny_scene()
    set_parameter(lab, "contact.cohesion", "sjkr")
    for path, value in CALIBRATED.items():
        set_parameter(lab, path, value)
    return write_material(tmp_path / "calibrated_soil.usda", lab.soil, lab.contact, source="a test calibration")


def tillage_scene(tmp_path, cohesion: str):
    """tiny_scene (a blade through a lattice bed, used as it is) saved with its soil material prim replaced by a
    reference to calibrated_soil.usda (a relative path: resolved against the scene's folder)."""
    positions, radii = lattice_spheres()
    scene = tiny_scene()
    scene.bed = BedSpec(kind="file", file=str(write_text(tmp_path / "bed.txt", positions, radii)), settle_time=0.0)
    scene.contact = dataclasses.replace(scene.contact, cohesion=cohesion)
    scene.pairs = [dataclasses.replace(p, properties={"cohesion_energy_density": 0.0}) for p in scene.pairs]
    scene.run = dataclasses.replace(scene.run, duration=0.02, output_interval=0.01)  # 500 steps
    path = save_scene(scene, tmp_path / f"tillage_{cohesion}.usda")
    stage = Usd.Stage.Open(str(path))
    soil = stage.GetPrimAtPath("/Scene/Materials/soil")
    for attribute in soil.GetAuthoredAttributes():  # the scene's own values go: the file's are used
        soil.RemoveProperty(attribute.GetName())
    soil.GetReferences().AddReference("calibrated_soil.usda")
    stage.GetRootLayer().Save()
    return path


def test_a_tillage_scene_takes_the_calibrated_values_from_the_file(tmp_path):
    calibrated_material(tmp_path)
    scene = load_scene(tillage_scene(tmp_path, "sjkr"))
    for path, value in CALIBRATED.items():  # written as doubles or floats: float32 at most
        got = scene.soil.friction if path == "soil.friction" else (
            scene.soil.rolling_friction if path == "soil.rolling_friction" else dict(scene.soil.properties)["cohesion_energy_density"])
        assert got == pytest.approx(value, rel=1e-6)
    assert scene.soil.youngs_modulus == tiny_scene().soil.youngs_modulus  # the rest of the material came along too


def test_a_scene_without_the_calibrated_part_is_refused(tmp_path):
    calibrated_material(tmp_path)
    with pytest.raises(Exception) as refused:
        load_scene(tillage_scene(tmp_path, "none"))
    message = str(refused.value)
    assert "warpdem:material:calibratedWith" in message and "contact.cohesion = 'sjkr'" in message
    assert "warpdem:contact:cohesion on /Scene/Contact" in message  # says what to set, and where


def test_a_tillage_scene_runs_with_the_calibrated_material(tmp_path):
    from warpdem.scene.runner import Progress, run_scene

    calibrated_material(tmp_path)
    scene = load_scene(tillage_scene(tmp_path, "sjkr"))
    result = run_scene(scene, tmp_path / "out", device="cpu", progress=Progress(enabled=False), previews=False)
    assert result.report["parts"]["cohesion"] == "sjkr" and result.report["steps"] == 500
    with open(result.csv) as f:
        rows = list(csv.DictReader(f))
    draught = np.array([float(r["draught_N"]) for r in rows])
    assert len(draught) == 50 and np.isfinite(draught).all() and draught.max() > 0  # the blade met the soil
    ran = load_scene(result.folder / "scene.usda")  # the run's own copy of its scene: self-contained
    assert ran.soil.friction == pytest.approx(CALIBRATED["soil.friction"], rel=1e-6)
    assert dict(ran.soil.properties)["cohesion_energy_density"] == pytest.approx(4.0e5, rel=1e-6)
