"""A Handhold run exported as glTF and read back by its VRM bone names gives its poses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from handhold.export.gltf import export_run
from handhold.human import Human
from handhold.human.body import BODY_JOINTS
from handhold.human.retarget import read_humanoid_motion
from handhold.sim import Simulation


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Simulation, Path]:
    sim = Simulation()
    ann = sim.add_human("ann", Human.preset("p5-female"), position=(0, 0, 0))
    bob = sim.add_human("bob", Human.preset("p95-male"), position=(1.5, 0, 0))
    ann.walk_to((0.5, 0.0, 1.2), (1.0, 0.0, 0.0))
    bob.look_at((0.0, 1.0, 2.0))
    target = np.eye(4)
    target[:3, 3] = (1.7, 1.1, 0.4)
    bob.reach("left", target)
    sim.run(2.0)
    path = tmp_path_factory.mktemp("retarget") / "run.glb"
    export_run(sim, path, name="run")
    return sim, path


@pytest.mark.parametrize("who", ["ann", "bob"])
def test_exported_human_reimported_by_vrm_names_gives_the_same_poses(
    run: tuple[Simulation, Path], who: str
) -> None:
    sim, path = run
    motion = read_humanoid_motion(path, human=who)
    frames = [f.humans[who] for f in sim.frames]
    assert motion.missing == () and len(motion.times_s) == len(frames)
    root = np.stack([f[0] for f in frames])
    hips = np.stack([f[1] for f in frames])
    rotations = np.stack([f[2] for f in frames])
    # float32 in the file: the same poses to 1e-5 rad and 10 micrometres.
    assert np.abs(motion.rotations - rotations).max() < 1e-5
    assert np.abs(motion.hips_position - hips).max() < 1e-5
    assert np.abs(motion.root - root).max() < 1e-5
    # The poses move (a walk, a reach): not a comparison of two rest poses.
    spread = np.abs(rotations - rotations[:1]).max(axis=(0, 2, 3))
    moving = {BODY_JOINTS[j] for j in np.flatnonzero(spread > 0.1)}
    assert (
        {"leftUpperArm", "leftLowerArm"} <= moving if who == "bob" else {"leftUpperLeg"} <= moving
    )


def test_a_file_without_a_humanoid_is_refused(tmp_path: Path) -> None:
    bad = tmp_path / "x.glb"
    bad.write_bytes(b"not a glb at all")
    with pytest.raises(ValueError, match=r"x\.glb: not a glTF file"):
        read_humanoid_motion(bad)


def test_the_wrong_human_name_is_refused(run: tuple[Simulation, Path]) -> None:
    _, path = run
    with pytest.raises(ValueError, match=r"no skin with VRM humanoid bone names .* node .eve."):
        read_humanoid_motion(path, human="eve")
