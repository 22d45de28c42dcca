"""The scene's index of free slots (``Scene.free_slots_offering``) and its cached world
transforms give the answers of a full scan, after claims, releases and moves."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from handhold import smartobject
from handhold.scene import Scene
from handhold.sim import Claim

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _scan(scene: Scene, activity: str, near: np.ndarray | None) -> list[tuple[str, str]]:
    """Every object's free slots offering ``activity``, by (distance^2, object, slot)."""
    hits = []
    for inst in scene.instances():
        d = (
            0.0
            if near is None
            else float(((scene.world_matrix(inst.name)[:3, 3] - near) ** 2).sum())
        )
        for s in inst.definition.slots:
            if s.name in scene.free_slots(inst.name) and (not activity or activity in s.activities):
                hits.append((d, inst.name, s.name))
    return [(o, s) for _, o, s in sorted(hits)]


@pytest.fixture(scope="module")
def crowd_scene() -> Scene:
    rng = np.random.default_rng(7)
    defs = [
        smartobject.load(EXAMPLES / n / f"{n}.xml")
        for n in ("wheel", "mug", "teapot", "door_handle")
    ]
    scene = Scene()
    scene.add_group("room", position=(1.0, 0.0, 0.0))
    for k in range(60):
        parent = "room" if k % 3 == 0 else None
        scene.add_object(f"o{k:02d}", defs[k % 4], parent=parent, position=rng.uniform(-10, 10, 3))
    return scene


@pytest.mark.parametrize("activity", ["", "turn", "drink", "pour", "open", "dance"])
def test_free_slot_index_equals_the_scan_through_claims_and_releases(
    crowd_scene: Scene, activity: str
) -> None:
    rng = np.random.default_rng(len(activity))
    scene = crowd_scene
    held: list[Claim] = []
    checked = 0
    for step in range(150):
        free = scene.free_slots_offering()
        if free and (not held or rng.random() < 0.6):
            obj, slot = free[int(rng.integers(len(free)))]
            held.append(scene.claim_slot(f"u{step}", obj, slot))
        elif held:
            scene.release(held.pop(int(rng.integers(len(held)))))
        if step % 10 == 0:
            scene.set_transform("room", position=rng.uniform(-3, 3, 3))  # moves its children
        near = None if step % 4 == 0 else rng.uniform(-10, 10, 3)
        got = scene.free_slots_offering(activity, near=near)
        assert got == _scan(scene, activity, near), step
        checked += len(got)
    assert checked > 0 or activity == "dance"
    for c in held:
        scene.release(c)
    assert len(scene.free_slots_offering()) == 60


def test_world_transforms_follow_a_moved_parent() -> None:
    scene = Scene()
    scene.add_group("table", position=(1.0, 0.0, 0.0))
    scene.add_group("cup", parent="table", position=(0.0, 1.0, 0.0))
    assert scene.world_matrix("cup")[:3, 3].tolist() == [1.0, 1.0, 0.0]
    scene.set_transform("table", position=(2.0, 0.0, 0.0))
    assert scene.world_matrix("cup")[:3, 3].tolist() == [2.0, 1.0, 0.0]
    scene.set_transform("cup", position=(0.0, 0.5, 0.0))
    assert scene.world_matrix("cup")[:3, 3].tolist() == [2.0, 0.5, 0.0]
    m = scene.world_matrix("cup")
    m[0, 3] = 99.0  # a copy: the scene is not changed through it
    assert scene.world_matrix("cup")[0, 3] == 2.0
