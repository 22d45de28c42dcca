"""Exports of a simulation run: the GLB (Khronos validator, VRM bone names, skins, one
animation with the events), the BVH, the pictures, and ``handhold simulate``."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pygltflib
import pytest
from handhold.cli import main
from handhold.export.bvh import export_bvh
from handhold.export.gltf import export_run
from handhold.export.pictures import animated_gif, contact_sheet
from handhold.human import Human
from handhold.human.body import BODY_JOINTS
from handhold.sim import Simulation
from handhold.smartobject.xmlio import load as read
from PIL import Image

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(scope="module")
def short_run() -> Simulation:
    """A p5-female walks 1.2 m to the wheel's stand and grasps its left rim; 0.5 s of turn."""
    sim = Simulation()
    sim.add_object("wheel", read(EXAMPLES / "wheel" / "wheel.xml"), position=(0, 1.05, 0))
    h = sim.add_human(
        "ann", Human.preset("p5-female"), position=(0.0, 0.0, 1.65), facing=(0, 0, -1)
    )
    w = h.walk_to(("wheel", "FrontPosition"))
    sim.run_until(lambda: w.status != "running", max_s=10)
    g = h.grasp("left", ("wheel", "RimLeft"))
    sim.run_until(lambda: g.status != "running", max_s=5)
    sim.scene.start_animation("wheel", "Turn")
    sim.run(sim.time_s + 0.5)
    return sim


def test_glb_passes_the_validator(
    short_run: Simulation, tmp_path: Path, gltf_issues: Callable[[Path], dict[str, Any]]
) -> None:
    path = export_run(short_run, tmp_path / "run.glb", name="Scenario", every=3)
    issues = gltf_issues(path)
    assert (issues["numErrors"], issues["numWarnings"]) == (0, 0), issues["messages"][:5]


def test_glb_has_vrm_bones_skins_animation_and_events(
    short_run: Simulation, tmp_path: Path
) -> None:
    path = export_run(short_run, tmp_path / "run.glb", name="Scenario", every=3)
    doc = pygltflib.GLTF2().load(str(path))
    names = [n.name for n in doc.nodes]
    for bone in (
        "hips",
        "spine",
        "chest",
        "neck",
        "head",
        "leftUpperArm",
        "leftLowerArm",
        "leftHand",
        "leftIndexProximal",
        "rightThumbDistal",
        "leftToes",
    ):
        assert names.count(bone) == 1
    assert len(doc.skins) == 3  # body and two hands, over the same joint nodes
    assert set(doc.skins[1].joints) <= set(doc.skins[0].joints)
    (anim,) = doc.animations
    assert anim.name == "Scenario"
    kinds = [e["type"] for e in anim.extras["events"]]
    assert kinds[:1] == ["WalkReached"] and "GraspClosed" in kinds and "AnimStarted" in kinds
    targets = {(c.target.node, c.target.path) for c in anim.channels}
    wheel_part = names.index("wheel.wheel")
    assert (wheel_part, "rotation") in targets and (names.index("hips"), "rotation") in targets


def test_no_frames_is_refused(tmp_path: Path) -> None:
    sim = Simulation()
    with pytest.raises(ValueError, match="no recorded frames: run it with record=True first"):
        export_run(sim, tmp_path / "x.glb")
    assert not (tmp_path / "x.glb").exists()


def test_bvh_hierarchy_and_motion(short_run: Simulation, tmp_path: Path) -> None:
    text = export_bvh(short_run, "ann", tmp_path / "ann.bvh").read_text()
    head, motion = text.split("MOTION\n")
    assert head.count("JOINT ") + head.count("ROOT ") == len(BODY_JOINTS)
    lines = motion.strip().splitlines()
    assert lines[0] == f"Frames: {len(short_run.frames)}"
    channels = 6 + 3 * (len(BODY_JOINTS) - 1)
    assert all(len(ln.split()) == channels for ln in lines[2:])
    # The root's position is the hips' in centimetres: about 0.55 x 152.5 cm high.
    y = float(lines[2].split()[1])
    assert 75.0 < y < 86.0


def test_pictures(short_run: Simulation, tmp_path: Path) -> None:
    png = contact_sheet(short_run, tmp_path / "sheet.png", columns=3, size=(200, 160))
    gif = animated_gif(short_run, tmp_path / "run.gif", fps=4.0, size=(160, 120))
    sheet = np.asarray(Image.open(png).convert("RGB"))
    assert sheet.shape[1] == 600 and sheet.shape[0] % 160 == 0
    skin = np.all(np.abs(sheet.astype(int) - [222, 178, 148]) < 40, axis=2)
    assert skin.sum() > 50  # the human's face and hands are in the pictures
    with Image.open(gif) as im:
        assert im.n_frames == pytest.approx(short_run.time_s * 4, abs=2)


def test_cli_simulate_refuses_a_bad_body(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["simulate", "mug", "--body", "giant"])
    assert "invalid choice: 'giant'" in capsys.readouterr().err


def test_cli_simulate_missing_objects(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "wheel", "--objects", str(tmp_path), "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert (
        err.startswith("handhold: error: ")
        and "wheel.xml: the wheel smart object is missing" in err
    )


@pytest.mark.slow
def test_cli_simulate_mug(tmp_path: Path, gltf_issues: Callable[[Path], dict[str, Any]]) -> None:
    assert main(["simulate", "mug", "--out", str(tmp_path), "--fps", "4"]) == 0
    for ext in ("glb", "bvh", "png", "gif"):
        assert (tmp_path / f"mug-p50-male.{ext}").is_file()
    assert gltf_issues(tmp_path / "mug-p50-male.glb")["numErrors"] == 0
