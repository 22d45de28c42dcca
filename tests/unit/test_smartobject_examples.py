"""The example meshes and smart objects: closed manifolds, the expected tubes, valid files."""

from __future__ import annotations

import importlib.util
import itertools
import math
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from handhold import analyze, check_mesh, load_mesh, smartobject
from handhold import example_meshes as shapes
from handhold.smartobject import Rotate, check_file

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
NAMES = ("mug", "wheel", "door_handle", "teapot")


@pytest.mark.parametrize(
    ("make", "kinds"),
    [
        (shapes.wheel, ["handle"] * 6),  # three spokes and three rim arcs
        # The lever and the neck, cut at the corner where they meet (the limb split).
        (shapes.door_handle, ["protrusion", "protrusion"]),
        (shapes.teapot, ["handle", "protrusion"]),  # the handle and the spout
    ],
    ids=["wheel", "door_handle", "teapot"],
)
def test_generated_meshes_are_closed_manifolds_with_the_expected_tubes(
    make: Callable[[], shapes.PartMesh], kinds: list[str]
) -> None:
    part = make()
    assert check_mesh(part.to_mesh()).problems() == []
    spans = sorted(part.parts.values())
    assert spans[0][0] == 0 and spans[-1][1] == len(part.faces)
    assert all(a[1] == b[0] for a, b in itertools.pairwise(spans))
    assert [t.kind for t in analyze(part.to_mesh()).tubes] == kinds
    assert len(part.obj_bytes()) < 1_000_000


def test_generators_are_deterministic_and_check_their_input() -> None:
    a, b = shapes.door_handle(), shapes.door_handle()
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.faces, b.faces)
    with pytest.raises(ValueError, match=r"edge_length must be in \[0.001, 0.02\] m, got 0.5"):
        shapes.wheel(edge_length=0.5)


def test_the_door_lever_part_is_everything_in_front_of_the_rose() -> None:
    part = shapes.door_handle()
    start, stop = part.parts["lever"]
    z = part.vertices[part.faces].mean(axis=1)[:, 2]
    assert (z[start:stop] > shapes.DOOR_ROSE_THICKNESS_M).all()
    assert (z[:start] <= shapes.DOOR_ROSE_THICKNESS_M + 1e-6).all()


@pytest.mark.parametrize("name", NAMES)
def test_examples_are_valid_canonical_and_small(name: str) -> None:
    folder = EXAMPLES / name
    xml, mesh = folder / f"{name}.xml", folder / f"{name}.obj"
    assert check_file(xml, check_mesh=True) == []
    so = smartobject.load(xml)
    assert smartobject.to_xml(so) == xml.read_bytes()  # the committed file is the canonical form
    assert mesh.stat().st_size < 1_000_000
    assert so.load_mesh().faces.shape == (so.features.n_faces, 3)
    assert so.grasp_regions and so.hand_targets and so.positions and so.behaviours
    assert so.slots and so.get_property("material").value


def test_the_wheel_example_is_the_papers_wheel() -> None:
    so = smartobject.load(EXAMPLES / "wheel" / "wheel.xml")
    assert [r.name for r in so.grasp_regions] == ["RimLeft", "RimRight"]
    assert {h.name: (h.hand, h.node) for h in so.hand_targets} == {
        "LeftHand": ("left", "wheel"),
        "RightHand": ("right", "wheel"),
    }
    turn = so.animation("Turn")
    assert turn.node == "wheel" and isinstance(turn.motion, Rotate)
    assert turn.motion.angle_rad == -2 * math.pi and turn.duration_s == 6.0  # the full turn
    # ... turned hand over hand: 60 degree windows, the two hands half a window apart.
    rims = [(r.regrip_rad, r.regrip_phase) for r in so.grasp_regions]
    assert rims == [(math.radians(60.0), 0.5), (math.radians(60.0), 0.0)]
    assert so.position("FrontPosition").facing == (0.0, 0.0, -1.0)
    assert "until Event:Is(AnimFinished(Wheel.Turn))" in so.behaviour("TurnWheel").script
    # Each rim region lies on its side of the wheel (left: x < 0), away from the spokes.
    for region, sign in (("RimLeft", -1), ("RimRight", 1)):
        r = so.grasp_region(region)
        centres = so.features.tube(r.tube).centres[r.sections[0] : r.sections[1]]
        assert (np.sign(centres[:, 0]) == sign).all() and (centres[:, 1] > 0).all()


def test_the_door_handle_region_is_on_the_lever_not_the_neck() -> None:
    so = smartobject.load(EXAMPLES / "door_handle" / "door_handle.xml")
    r = so.grasp_region("Lever")
    centres = so.features.tube(r.tube).centres[r.sections[0] : r.sections[1]]
    np.testing.assert_allclose(centres[:, 2], shapes.DOOR_LEVER_HEIGHT_M, atol=0.004)
    assert so.node("lever").faces and r.node == "lever"


def test_the_teapot_region_is_the_handle_not_the_spout() -> None:
    so = smartobject.load(EXAMPLES / "teapot" / "teapot.xml")
    kinds = {t.id: t.kind for t in so.features.tubes}
    assert sorted(kinds.values()) == ["handle", "protrusion"]
    [region] = so.grasp_regions
    assert kinds[region.tube] == "handle"
    assert [p.name for p in region.params] == ["pour", "carry"]


def _make_examples() -> ModuleType:
    spec = importlib.util.spec_from_file_location("make_examples", EXAMPLES / "make_examples.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_the_script_rebuilds_the_committed_examples(name: str, tmp_path: Path) -> None:
    written = _make_examples().BUILDERS[name](tmp_path)
    assert written.read_bytes() == (EXAMPLES / name / f"{name}.xml").read_bytes()
    mesh = tmp_path / f"{name}.obj"
    assert mesh.read_bytes() == (EXAMPLES / name / f"{name}.obj").read_bytes()
    assert len(load_mesh(mesh).faces) == smartobject.load(written).features.n_faces
