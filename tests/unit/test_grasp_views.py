"""Tests of handhold.grasp_views and handhold.gltf: the grasp picture (hand mesh, close-up,
touching phalanges green), the contact sheet, and the skinned GLB (Khronos validator: no
error, no warning; node rotations that reproduce the posture)."""

from __future__ import annotations

import dataclasses
import io
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import trimesh
from handhold import synthetic
from handhold.cli import main
from handhold.grasp import GraspRegion, GraspResult, grasp
from handhold.grasp_views import SheetCell, contact_sheet, grasp_glb, grasp_png, posed_hand
from handhold.hand import HandModel, forward_kinematics
from handhold.hand_mesh import HandMesh
from PIL import Image


@cache
def _bar() -> tuple[trimesh.Trimesh, GraspRegion]:
    bar = trimesh.creation.cylinder(radius=0.015, height=0.2, sections=48)
    region = GraspRegion.from_polyline([[0, 0, -0.1], [0, 0, 0.1]], [0.015, 0.015])
    return bar, region


@cache
def _grasp(side: str) -> tuple[HandModel, GraspResult]:
    hand = HandModel.preset("p50-female", side=side)  # type: ignore[arg-type]
    result = grasp(_bar()[1], hand)
    assert result.success
    return hand, result


def _with_states(result: GraspResult, touching: set[str]) -> GraspResult:
    segments = tuple(
        dataclasses.replace(s, state="touching" if s.name in touching else "outside")
        for s in result.segments
    )
    return dataclasses.replace(result, segments=segments)


def _green_fraction(png: Path) -> float:
    """Fraction of green pixels in the views (the legend strip at the bottom left out)."""
    rgb = np.asarray(Image.open(png).convert("RGB")).astype(int)[:-50]
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return float(((g > r + 40) & (g > b + 40)).mean())


def _skin_fraction(png: Path) -> float:
    rgb = np.asarray(Image.open(png).convert("RGB")).astype(int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return float(((r > g + 15) & (g > b + 10)).mean())


def test_png_shows_three_views_and_colours_only_touching_phalanges(tmp_path: Path) -> None:
    bar, _ = _bar()
    hand, result = _grasp("right")
    none = grasp_png(
        tmp_path / "none.png", _with_states(result, set()), bar.vertices, bar.faces, hand=hand
    )
    one = grasp_png(
        tmp_path / "one.png",
        _with_states(result, {"index.proximal"}),
        bar.vertices,
        bar.faces,
        hand=hand,
        title="index proximal phalanx",
    )
    width, _ = Image.open(one).size
    assert width == 3 * 640
    assert _green_fraction(none) == 0.0
    assert 0.001 < _green_fraction(one) < 0.06  # one phalanx: a small green patch
    full = grasp_png(tmp_path / "all.png", result, bar.vertices, bar.faces, hand=hand)
    assert _green_fraction(full) > 2 * _green_fraction(one)


def test_png_is_a_close_up_of_the_hand_even_on_a_long_object(tmp_path: Path) -> None:
    hand, result = _grasp("right")
    # A 3 m bar: framed whole, the hand would be a few pixels wide.
    pole = trimesh.creation.cylinder(radius=0.015, height=3.0, sections=48)
    out = grasp_png(tmp_path / "pole.png", result, pole.vertices, pole.faces, hand=hand)
    assert _skin_fraction(out) > 0.08


def test_png_capsule_debug_view_and_errors(tmp_path: Path) -> None:
    bar, _ = _bar()
    hand, result = _grasp("left")
    out = grasp_png(tmp_path / "c.png", result, bar.vertices, bar.faces, capsules=True)
    assert out.read_bytes()[:4] == b"\x89PNG"
    # The mesh is posed by the numpy kinematics; the capsules come from the Rust search:
    # the same posture and wrist put them in the same place.
    caps = forward_kinematics(hand, result.posture, result.wrist_in_object)
    for s, (name, a, b, _) in zip(result.segments, caps, strict=True):
        assert s.name == name and np.allclose([s.start, s.end], [a, b], atol=1e-9)
    v_mesh, _, _ = posed_hand(result, hand)
    v_caps, _, _ = posed_hand(result, capsules=True)
    assert np.allclose(v_mesh.min(axis=0), v_caps.min(axis=0), atol=0.005)
    assert np.allclose(v_mesh.max(axis=0), v_caps.max(axis=0), atol=0.005)
    with pytest.raises(ValueError, match="the hand mesh needs the HandModel of the grasp"):
        grasp_png(tmp_path / "x.png", result, bar.vertices, bar.faces)
    with pytest.raises(ValueError, match="unknown view 'top'; choose from thumb side"):
        grasp_png(tmp_path / "x.png", result, bar.vertices, bar.faces, hand=hand, views=("top",))
    other = HandModel.preset("p95-male", side="left")
    with pytest.raises(ValueError, match=r"the hand \(left, 210 x 96 mm\) is not the one this"):
        grasp_glb(tmp_path / "x.glb", result, bar.vertices, bar.faces, hand=other)
    with pytest.raises(ValueError, match="is not the one this grasp was found for"):
        grasp_png(tmp_path / "x.png", result, bar.vertices, bar.faces, hand=_grasp("right")[0])
    assert not (tmp_path / "x.png").exists() and not (tmp_path / "x.glb").exists()


def test_contact_sheet_grid_and_errors(tmp_path: Path) -> None:
    bar, _ = _bar()
    cells = []
    for side in ("right", "left"):
        hand, result = _grasp(side)
        for obj in ("bar", "bar again"):
            cells.append(
                SheetCell(
                    row=obj,
                    column=side,
                    vertices=bar.vertices,
                    faces=bar.faces,
                    result=result,
                    hand=hand,
                )
            )
    out = contact_sheet(cells[:3], tmp_path / "sheet.png", title="bars", cell_size=(300, 240))
    width, height = Image.open(out).size
    assert width > 2 * 300 and height > 2 * 240
    # The empty position (left, "bar again") is blank: no skin in the bottom-right cell.
    rgb = np.asarray(Image.open(out).convert("RGB")).astype(int)
    cell = rgb[height - 300 : height - 60, width - 300 :]
    assert not ((cell[..., 0] > cell[..., 1] + 15) & (cell[..., 1] > cell[..., 2] + 10)).any()
    with pytest.raises(ValueError, match="two cells at row 'bar', column 'right'"):
        contact_sheet([cells[0], cells[0]], tmp_path / "dup.png")
    with pytest.raises(ValueError, match="contact_sheet needs at least one cell"):
        contact_sheet([], tmp_path / "empty.png")


def _trs(node: object) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    m = np.eye(4)
    rotation = getattr(node, "rotation", None)
    translation = getattr(node, "translation", None)
    if rotation is not None:
        m[:3, :3] = Rotation.from_quat(rotation).as_matrix()
    if translation is not None:
        m[:3, 3] = translation
    return m


@pytest.mark.parametrize("side", ["right", "left"])
def test_glb_is_valid_skinned_and_opens_posed(tmp_path: Path, side: str, gltf_issues: Any) -> None:
    import pygltflib

    bar, _ = _bar()
    hand, result = _grasp(side)
    path = grasp_glb(tmp_path / "g.glb", result, bar.vertices, bar.faces, hand=hand)
    doc = pygltflib.GLTF2.load_binary(str(path))
    mesh = HandMesh.from_model(hand)
    names = [n.name for n in doc.nodes]
    for bone in mesh.bones:
        assert bone in names
    (skin,) = doc.skins
    assert [doc.nodes[j].name for j in skin.joints] == list(mesh.bones)
    hand_node = doc.nodes[names.index("hand")]
    attrs = doc.meshes[hand_node.mesh].primitives[0].attributes
    assert attrs.JOINTS_0 is not None and attrs.WEIGHTS_0 is not None
    # Node transforms, composed from the root, are the posed bone frames.
    world: dict[int, np.ndarray] = {}
    order = list(doc.scenes[0].nodes)
    parent: dict[int, int] = {c: i for i, n in enumerate(doc.nodes) for c in n.children}
    while order:
        i = order.pop(0)
        world[i] = (world[parent[i]] if i in parent else np.eye(4)) @ _trs(doc.nodes[i])
        order.extend(doc.nodes[i].children)
    expected = mesh.bone_matrices(result.posture, result.wrist_in_object)
    got = np.array([world[j] for j in skin.joints])
    assert np.allclose(got, expected, atol=1e-6)
    issues = gltf_issues(path)
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"]


def test_cli_grasp_writes_skinned_glb_and_capsule_debug_png(
    tmp_path: Path, gltf_issues: Any
) -> None:
    mesh = synthetic.save_mug(tmp_path / "mug.obj", edge_length=synthetic.edge_length_for_level(0))
    analysis = tmp_path / "a.json"
    assert main(["analyze", str(mesh), "-o", str(analysis), "-q"]) == 0
    args = ["grasp", str(analysis), "--tube", "0", "--hand", "p50-female", "--region-only"]
    args += ["-o", str(tmp_path / "g.json")]
    main([*args, "--glb", str(tmp_path / "g.glb"), "--png", str(tmp_path / "g.png")])
    main([*args, "--png", str(tmp_path / "c.png"), "--capsules"])
    assert Image.open(io.BytesIO((tmp_path / "c.png").read_bytes())).size[0] == 3 * 640
    issues = gltf_issues(tmp_path / "g.glb")
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"positions": np.zeros((3, 2))}, "tri: positions must be finite \\(n, 3\\)"),
        ({"triangles": np.array([[0, 1, 3]])}, "tri: triangle indices must be in \\[0, 3\\)"),
        ({"joints": np.zeros((3, 4), int)}, "tri: give both joints and weights, or neither"),
        (
            {"joints": np.zeros((3, 4), int), "weights": np.full((3, 4), 0.3)},
            "tri: weights must be non-negative and sum to 1",
        ),
    ],
)
def test_glb_builder_refuses_bad_meshes(kwargs: dict[str, object], message: str) -> None:
    from handhold.gltf import GlbBuilder, Material

    args: dict[str, object] = {
        "positions": np.eye(3),
        "triangles": np.array([[0, 1, 2]]),
        **kwargs,
    }
    with pytest.raises(ValueError, match=message):
        GlbBuilder().add_mesh("tri", material=Material("m"), **args)  # type: ignore[arg-type]


def test_glb_builder_refuses_a_non_rigid_node() -> None:
    from handhold.gltf import GlbBuilder

    with pytest.raises(ValueError, match="a node transform must be a finite rigid 4x4 matrix"):
        GlbBuilder().add_node("n", matrix=np.diag([2.0, 1.0, 1.0, 1.0]))
