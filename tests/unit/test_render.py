"""Tests for handhold.render: CPU pictures (PNG) and glTF binaries (GLB)."""

from __future__ import annotations

import importlib.util
import json
import re
import struct
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

PYTHON_DIR = Path(__file__).resolve().parents[2] / "python"


def _load_render() -> ModuleType:
    """Import handhold.render, or load it by file path when the package cannot import
    (e.g. the compiled Rust extension is not built yet)."""
    if str(PYTHON_DIR) not in sys.path:
        sys.path.insert(0, str(PYTHON_DIR))
    try:
        import handhold.render as module

        return module
    except ImportError:
        pass
    name = "handhold.render"
    spec = importlib.util.spec_from_file_location(name, PYTHON_DIR / "handhold" / "render.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up in sys.modules
    spec.loader.exec_module(module)
    return module


render = _load_render()

SIZE = (320, 240)
# Cube seen from the +Z/+X/+Y corner: exactly the +X, +Y and +Z faces are visible.
CUBE_VIEW = render.View(
    azimuth_deg=30.0,
    elevation_deg=20.0,
    orthographic=True,
    target=(0.0, 0.0, 0.0),
    distance=1.0,
    fit=False,
)
# Colours of the visible faces (all with blue <= green) and of the hidden ones (all
# strongly magenta, blue >> green): no blend of visible colours, background and outline
# can have blue - green above 0.03, while every shade of a hidden colour has >= 0.2.
FRONT_RGB = {
    (1, 0, 0): (0.90, 0.30, 0.20),  # +X red
    (0, 1, 0): (0.30, 0.80, 0.25),  # +Y green
    (0, 0, 1): (0.95, 0.80, 0.10),  # +Z yellow
}
BACK_RGB = {
    (-1, 0, 0): (0.90, 0.05, 0.90),
    (0, -1, 0): (0.60, 0.00, 1.00),
    (0, 0, -1): (1.00, 0.10, 0.80),
}


def unit_cube() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Unit cube centred at the origin: vertices (8, 3), faces (12, 3) counter-clockwise
    from outside, outward unit normals (12, 3) and colours (12, 3) by normal."""
    verts = np.array(
        [[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], dtype=float
    )
    quads = [
        (0, 1, 3, 2),  # -X
        (4, 6, 7, 5),  # +X
        (0, 4, 5, 1),  # -Y
        (2, 3, 7, 6),  # +Y
        (0, 2, 6, 4),  # -Z
        (1, 5, 7, 3),  # +Z
    ]
    faces = np.array([tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))])
    v0, v1, v2 = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    normals = np.cross(v1 - v0, v2 - v0)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    colours = {**FRONT_RGB, **BACK_RGB}
    rgb = np.array([colours[tuple(round(float(c)) for c in n)] for n in normals])
    return verts, faces, normals, rgb


def expected_shade(rgb: np.ndarray, normal: np.ndarray, camera: render.Camera) -> np.ndarray:
    lambert = max(0.0, float(np.dot(normal, camera.light_direction)))
    return np.asarray(rgb) * (render.AMBIENT + render.DIFFUSE * lambert)


def pixel(image: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Colour in [0, 1] of the pixel containing the point ``xy`` (x right, y down)."""
    x, y = (int(np.floor(c)) for c in xy)
    return image[y, x].astype(float) / 255.0


# ----------------------------------------------------------------------------- palette


def test_palette_shape_range_determinism_and_distinctness() -> None:
    colours = render.part_palette(30)
    assert colours.shape == (30, 3)
    assert colours.dtype == np.float64
    assert np.all((colours >= 0.0) & (colours <= 1.0))
    np.testing.assert_array_equal(colours, render.part_palette(30))
    np.testing.assert_array_equal(colours[:5], render.part_palette(5))
    gaps = np.linalg.norm(colours[:, None, :] - colours[None, :, :], axis=2)
    assert gaps[~np.eye(30, dtype=bool)].min() > 0.05
    # Every part colour is clearly unlike the body grey.
    assert np.linalg.norm(colours - render.BODY_RGB, axis=1).min() > 0.15
    assert render.part_palette(0).shape == (0, 3)


def test_palette_rejects_negative() -> None:
    with pytest.raises(ValueError, match=re.escape("n must be a non-negative integer, got -1")):
        render.part_palette(-1)


# ----------------------------------------------------------------------------- camera


def test_camera_axes_match_the_view_convention() -> None:
    camera = render.resolve_camera(np.zeros((1, 3)), SIZE, CUBE_VIEW)
    az, el = np.radians(30.0), np.radians(20.0)
    towards_eye = np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
    np.testing.assert_allclose(camera.forward, -towards_eye, atol=1e-12)
    np.testing.assert_allclose(camera.right, [np.cos(az), 0.0, -np.sin(az)], atol=1e-12)
    assert camera.up[1] > 0.9  # +Y is up in the image
    # Orthographic, fit=False, distance 1: 2 m fill the height, target at the centre.
    xy, _ = camera.project([[0.0, 0.0, 0.0], list(camera.right * 0.5)])
    np.testing.assert_allclose(xy[0], [SIZE[0] / 2, SIZE[1] / 2])
    np.testing.assert_allclose(xy[1], [SIZE[0] / 2 + SIZE[1] / 4, SIZE[1] / 2])


# ----------------------------------------------------------------------------- pictures


def test_cube_visible_faces_have_their_shaded_colour(tmp_path: Path) -> None:
    verts, faces, _, rgb = unit_cube()
    camera = render.resolve_camera(verts, SIZE, CUBE_VIEW)
    out = render.render_png(
        tmp_path / "cube.png", verts, faces, face_rgb=rgb, size=SIZE, view=CUBE_VIEW
    )
    assert out == (tmp_path / "cube.png").resolve()
    from PIL import Image

    with Image.open(out) as handle:
        assert handle.size == SIZE
        image = np.asarray(handle.convert("RGB"))
    for normal, colour in FRONT_RGB.items():
        centre = 0.5 * np.asarray(normal, dtype=float)
        xy, _ = camera.project(centre[None, :])
        expected = expected_shade(np.asarray(colour), np.asarray(normal, dtype=float), camera)
        np.testing.assert_allclose(pixel(image, xy[0]), expected, atol=2.5 / 255)
        # The lighting actually varies between faces (they are not all the same shade).
        assert expected.max() < 1.0 or normal == (0, 0, 1)


def test_cube_hidden_faces_appear_nowhere_and_background_is_around() -> None:
    verts, faces, _, rgb = unit_cube()
    image = render.render_array(verts, faces, face_rgb=rgb, size=SIZE, view=CUBE_VIEW)
    assert image.shape == (SIZE[1], SIZE[0], 3)
    assert image.dtype == np.uint8
    img = image.astype(float) / 255.0
    assert (img[:, :, 2] - img[:, :, 1]).max() < 0.05  # no magenta shade anywhere
    for colour in BACK_RGB.values():
        for shade in (render.AMBIENT, 1.0):
            close = np.abs(img - np.asarray(colour) * shade).max(axis=2) < 0.1
            assert not close.any()
    background = np.rint(render.BACKGROUND_RGB * 255)
    for y, x in [(0, 0), (0, -1), (-1, 0), (-1, -1), (SIZE[1] // 2, 5), (5, SIZE[0] // 2)]:
        np.testing.assert_array_equal(image[y, x], background)
    # The cube covers the middle of the picture.
    assert not np.array_equal(image[SIZE[1] // 2, SIZE[0] // 2], background)


def test_back_faces_are_culled() -> None:
    verts, faces, normals, rgb = unit_cube()
    camera = render.resolve_camera(verts, SIZE, CUBE_VIEW)
    back = (normals @ camera.forward) > 0  # facing away from the camera
    assert back.sum() == 6
    image = render.render_array(verts, faces[back], face_rgb=rgb[back], size=SIZE, view=CUBE_VIEW)
    np.testing.assert_array_equal(
        image, np.broadcast_to(np.rint(render.BACKGROUND_RGB * 255), image.shape)
    )


def test_default_view_fits_the_mesh_in_the_picture() -> None:
    verts, faces, _, rgb = unit_cube()
    image = render.render_array(verts * 0.01, faces, face_rgb=rgb, size=SIZE)
    background = np.rint(render.BACKGROUND_RGB * 255)
    covered = np.any(image != background, axis=2)
    rows, cols = np.flatnonzero(covered.any(axis=1)), np.flatnonzero(covered.any(axis=0))
    # Touches neither edge, but fills most of the height or width.
    assert rows[0] > 0 and cols[0] > 0 and rows[-1] < SIZE[1] - 1 and cols[-1] < SIZE[0] - 1
    assert max((rows[-1] - rows[0]) / SIZE[1], (cols[-1] - cols[0]) / SIZE[0]) > 0.8


def test_polyline_changes_pixels_where_drawn() -> None:
    verts, faces, _, rgb = unit_cube()
    camera = render.resolve_camera(verts, SIZE, CUBE_VIEW)
    plain = render.render_array(verts, faces, face_rgb=rgb, size=SIZE, view=CUBE_VIEW)
    # A line across the bottom of the picture, clear of the cube (over background).
    low = -0.93 * camera.up
    line = np.array([low - 0.6 * camera.right, low + 0.6 * camera.right])
    blue = np.array([0.1, 0.2, 0.9])
    drawn = render.render_array(
        verts,
        faces,
        face_rgb=rgb,
        size=SIZE,
        view=CUBE_VIEW,
        polylines=[(line, blue, False, 5.0)],
    )
    xy, _ = camera.project(line.mean(axis=0)[None, :])
    np.testing.assert_allclose(pixel(plain, xy[0]), render.BACKGROUND_RGB, atol=1 / 255)
    np.testing.assert_allclose(pixel(drawn, xy[0]), blue, atol=2 / 255)
    # Only pixels near the line changed.
    changed = np.any(drawn != plain, axis=2)
    ys = np.flatnonzero(changed.any(axis=1))
    assert abs(ys.mean() - xy[0, 1]) < 1.5 and np.ptp(ys) < 12


def test_hidden_polyline_is_drawn_translucent() -> None:
    verts, faces, _, rgb = unit_cube()
    camera = render.resolve_camera(verts, SIZE, CUBE_VIEW)
    # A short line inside the cube, behind the +Z face centre.
    centre = np.array([0.0, 0.0, 0.5])
    inner = centre + 0.3 * camera.forward  # straight behind it, seen from the camera
    line = np.array([inner - 0.1 * camera.right, inner + 0.1 * camera.right])
    black = np.zeros(3)
    image = render.render_array(
        verts,
        faces,
        face_rgb=rgb,
        size=SIZE,
        view=CUBE_VIEW,
        polylines=[(line, black, False, 5.0)],
    )
    ends, _ = camera.project(line)
    along = [pixel(image, ends[0] + t * (ends[1] - ends[0])) for t in np.linspace(0.1, 0.9, 40)]
    darkest = min(along, key=lambda c: float(c.sum()))
    face = expected_shade(np.asarray(FRONT_RGB[(0, 0, 1)]), np.array([0.0, 0.0, 1.0]), camera)
    # Darker than the face, but the face still shows through: a translucent line.
    assert 0.15 * face.sum() < darkest.sum() < 0.6 * face.sum()
    np.testing.assert_allclose(darkest / darkest.sum(), face / face.sum(), atol=0.03)


def test_title_and_legend_are_drawn() -> None:
    verts, faces, _, rgb = unit_cube()
    plain = render.render_array(verts, faces, face_rgb=rgb, size=SIZE, view=CUBE_VIEW)
    labelled = render.render_array(
        verts,
        faces,
        face_rgb=rgb,
        size=SIZE,
        view=CUBE_VIEW,
        title="Cube",
        legend=[("part 0", (1.0, 0.0, 0.0))],
    )
    top = slice(0, SIZE[1] // 8)
    assert np.any(labelled[top] != plain[top])
    # The legend swatch is pure red somewhere in the lower right quarter.
    corner = labelled[SIZE[1] // 2 :, SIZE[0] // 2 :].astype(int)
    assert np.any((corner[:, :, 0] > 250) & (corner[:, :, 1] < 5) & (corner[:, :, 2] < 5))


# ----------------------------------------------------------------------------- GLB


def _glb_json(path: Path) -> dict:
    data = path.read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and version == 2 and length == len(data)
    chunk_len, chunk_type = struct.unpack_from("<I4s", data, 12)
    assert chunk_type == b"JSON"
    return json.loads(data[20 : 20 + chunk_len])


def _face_colours(mesh: object) -> np.ndarray:
    """Per-face RGB (uint8) of a loaded mesh whose three corners share one colour."""
    visual = mesh.visual  # type: ignore[attr-defined]
    if hasattr(visual, "face_colors"):
        return np.asarray(visual.face_colors)[:, :3]
    # With a material, trimesh keeps COLOR_0 as a vertex attribute of TextureVisuals.
    corners = np.asarray(visual.vertex_attributes["color"])[mesh.faces][:, :, :3]  # type: ignore[attr-defined]
    np.testing.assert_array_equal(corners.min(axis=1), corners.max(axis=1))
    return corners[:, 0]


def test_glb_round_trip(tmp_path: Path) -> None:
    import trimesh

    verts, faces, _, rgb = unit_cube()
    skeleton = np.array([[0.0, -0.5, 0.0], [0.0, 0.0, 0.0], [0.0, 0.5, 0.0]])
    ring = np.array([[0.6 * np.cos(a), 0.0, 0.6 * np.sin(a)] for a in np.linspace(0, 6, 12)])
    out = render.export_glb(
        tmp_path / "cube.glb",
        verts,
        faces,
        face_rgb=rgb,
        polylines=[(skeleton, (1.0, 0.0, 0.0), False), (ring, (0.0, 0.0, 1.0), True, 2.0)],
        node_names=["skeleton_0", "section_0_3"],
    )
    assert out == (tmp_path / "cube.glb").resolve()

    tree = _glb_json(out)
    assert {node.get("name") for node in tree["nodes"]} >= {"mesh", "skeleton_0", "section_0_3"}
    modes = sorted(p.get("mode", 4) for m in tree["meshes"] for p in m["primitives"])
    assert modes == [1, 1, 4]
    for mesh in tree["meshes"]:
        for prim in mesh["primitives"]:
            assert "COLOR_0" in prim["attributes"]
            material = tree["materials"][prim["material"]]
            assert material["pbrMetallicRoughness"].get("metallicFactor", 1.0) == 0.0

    scene = trimesh.load(out)
    assert isinstance(scene, trimesh.Scene)
    assert {"mesh", "skeleton_0", "section_0_3"} <= set(scene.graph.nodes_geometry)
    meshes = [g for g in scene.geometry.values() if isinstance(g, trimesh.Trimesh)]
    paths = [g for g in scene.geometry.values() if isinstance(g, trimesh.path.Path3D)]
    assert len(meshes) == 1 and len(paths) == 2
    (mesh,) = meshes
    assert len(mesh.faces) == 12
    np.testing.assert_array_equal(_face_colours(mesh), np.rint(rgb * 255))
    # Faces keep their geometry (vertices were duplicated per face, not moved).
    np.testing.assert_allclose(
        np.sort(mesh.triangles.reshape(-1, 9), axis=0),
        np.sort(verts[faces].reshape(-1, 9), axis=0),
        atol=1e-6,
    )
    # Line segment end points survive: 2 segments for the skeleton, 12 for the loop.
    counts = sorted(len(p.vertices) for p in paths)
    assert counts == [4, 24]


def test_glb_default_node_names(tmp_path: Path) -> None:
    verts, faces, _, rgb = unit_cube()
    line = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    loop = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    out = render.export_glb(
        tmp_path / "a.glb",
        verts,
        faces,
        face_rgb=rgb,
        polylines=[(line, (1.0, 0.0, 0.0), False), (loop, (0.0, 1.0, 0.0), True)],
    )
    names = {node.get("name") for node in _glb_json(out)["nodes"]}
    assert {"mesh", "skeleton_0", "section_0"} <= names


# ----------------------------------------------------------------------------- errors


def _cube_kwargs() -> dict:
    verts, faces, _, rgb = unit_cube()
    return {"vertices": verts, "faces": faces, "face_rgb": rgb}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            {"face_rgb": np.zeros((11, 3))},
            "face_rgb must have shape (n_faces, 3) = (12, 3) or (3,), got shape (11, 3)",
        ),
        (
            {"face_rgb": np.full((12, 3), 2.0)},
            "face_rgb must be RGB floats in [0, 1] (or uint8 in [0, 255])",
        ),
        (
            {"faces": np.array([[0, 1, 8]])},
            "faces must index vertices in [0, 8); face 0 has index 8",
        ),
        (
            {"faces": np.array([[0.0, 1.0, 2.0]])},
            "faces must be integer vertex indices, got dtype float64",
        ),
        ({"faces": np.array([0, 1, 2])}, "faces must have shape (n_faces, 3), got shape (3,)"),
        (
            {"vertices": np.zeros((8, 2))},
            "vertices must have shape (n_vertices, 3), got shape (8, 2)",
        ),
    ],
)
def test_bad_mesh_arguments(tmp_path: Path, change: dict, message: str) -> None:
    kwargs = {**_cube_kwargs(), **change}
    if "faces" in change:
        kwargs["face_rgb"] = (0.5, 0.5, 0.5)  # one colour for any number of faces
    verts, faces = kwargs.pop("vertices"), kwargs.pop("faces")
    with pytest.raises(ValueError, match=re.escape(message)):
        render.render_png(tmp_path / "x.png", verts, faces, **kwargs)
    with pytest.raises(ValueError, match=re.escape(message)):
        render.export_glb(tmp_path / "x.glb", verts, faces, **kwargs)
    assert not list(tmp_path.iterdir())


def test_non_finite_vertices(tmp_path: Path) -> None:
    kwargs = _cube_kwargs()
    kwargs["vertices"] = kwargs["vertices"].copy()
    kwargs["vertices"][3, 1] = np.nan
    with pytest.raises(
        ValueError,
        match=re.escape("vertices must be finite; vertex 3 is [-0.5, nan, 0.5] (1 non-finite"),
    ):
        render.render_array(kwargs.pop("vertices"), kwargs.pop("faces"), **kwargs)


@pytest.mark.parametrize(
    ("polylines", "message"),
    [
        (
            [(np.zeros((1, 3)), (1, 0, 0), False)],
            "polylines[0] points must have shape (k, 3) with k >= 2, got (1, 3)",
        ),
        ([(np.zeros((2, 3)), (1, 0), False)], "polylines[0] rgb must have shape (3,), got (2,)"),
        ([(np.zeros((2, 3)), (1, 0, 0), "yes")], "polylines[0] closed must be a bool, got 'yes'"),
        (
            [(np.zeros((2, 3)), (1, 0, 0), False, -1.0)],
            "polylines[0] width must be a positive number of pixels, got -1.0",
        ),
        (
            [(np.zeros((2, 3)), (1, 0, 0), False), (np.zeros((2, 3)),)],
            "polylines[1] must be a tuple (points (k, 3), rgb (3,), closed[, width]), "
            "got tuple of length 1",
        ),
    ],
)
def test_bad_polylines(polylines: list, message: str) -> None:
    kwargs = _cube_kwargs()
    with pytest.raises(ValueError, match=re.escape(message)):
        render.render_array(
            kwargs.pop("vertices"), kwargs.pop("faces"), polylines=polylines, **kwargs
        )


def test_bad_size_view_and_node_names(tmp_path: Path) -> None:
    kwargs = _cube_kwargs()
    verts, faces = kwargs.pop("vertices"), kwargs.pop("faces")
    with pytest.raises(
        ValueError,
        match=re.escape("size must be (width, height) with integers in [16, 8192], got (0, 10)"),
    ):
        render.render_array(verts, faces, size=(0, 10), **kwargs)
    with pytest.raises(
        ValueError, match=re.escape("view.fov_deg must be in (0, 120] degrees, got 170.0")
    ):
        render.render_array(verts, faces, view=render.View(fov_deg=170.0), **kwargs)
    line = (np.zeros((2, 3)), (1.0, 0.0, 0.0), False)
    with pytest.raises(
        ValueError, match=re.escape("node_names must have one name per polyline (1), got 2")
    ):
        render.export_glb(
            tmp_path / "x.glb", verts, faces, polylines=[line], node_names=["a", "b"], **kwargs
        )
    with pytest.raises(ValueError, match=re.escape("node_names must be unique and not 'mesh'")):
        render.export_glb(
            tmp_path / "x.glb", verts, faces, polylines=[line], node_names=["mesh"], **kwargs
        )


def test_missing_folder_is_reported(tmp_path: Path) -> None:
    verts, faces, _, rgb = unit_cube()
    with pytest.raises(FileNotFoundError):
        render.render_png(tmp_path / "nope" / "x.png", verts, faces, face_rgb=rgb, size=SIZE)


def test_glb_is_indexed_with_buffer_view_targets(tmp_path: Path, gltf_issues: Any) -> None:
    """A vertex is shared by the faces of one colour around it, split where colours
    meet; every buffer view says whether it holds vertex data or indices."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=3)
    rgb = np.where((sphere.triangles_center[:, 0] > 0)[:, None], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    out = render.export_glb(tmp_path / "s.glb", sphere.vertices, sphere.faces, face_rgb=rgb)
    tree = _glb_json(out)
    (prim,) = tree["meshes"][0]["primitives"]
    n_vertices = tree["accessors"][prim["attributes"]["POSITION"]]["count"]
    seam = len(
        np.unique(
            sphere.faces[
                np.isin(sphere.faces, sphere.faces[rgb[:, 0] > 0]).any(axis=1) & (rgb[:, 0] == 0)
            ]
        )
    )
    # 642 shared vertices, plus one copy of each vertex on the colour seam.
    assert len(sphere.vertices) < n_vertices <= len(sphere.vertices) + seam
    targets = {v.get("target") for v in tree["bufferViews"]}
    assert targets == {render.GLTF_ARRAY_BUFFER, render.GLTF_ELEMENT_ARRAY_BUFFER}
    assert tree["bufferViews"][tree["accessors"][prim["indices"]]["bufferView"]]["target"] == (
        render.GLTF_ELEMENT_ARRAY_BUFFER
    )
    back = trimesh.load(out).geometry["mesh"]
    assert len(back.faces) == len(sphere.faces)
    np.testing.assert_allclose(back.area, sphere.area, rtol=1e-6)
    issues = gltf_issues(out)
    assert (issues["numErrors"], issues["numWarnings"]) == (0, 0), issues["messages"]


def test_palette_neighbours_and_passes_differ() -> None:
    """Part 9 starts the second pass: it must not repeat part 0's hue (it used to be a
    darker orange); neighbours differ too."""
    p = render.part_palette(36)
    dist = lambda a, b: float(np.linalg.norm(p[a] - p[b]))  # noqa: E731
    assert min(dist(i, i + 1) for i in range(35)) > 0.15
    assert min(dist(i, i + 9) for i in range(27)) > 0.12
    assert dist(0, 9) > 0.3


def test_legend_is_kept_off_the_model() -> None:
    """The camera leaves the legend's strip at the right free: no mesh pixel there."""
    verts = unit_cube()[0]
    legend = [("tube 0: handle, r = 0.00633", (1.0, 0.5, 0.0)), ("body (1)", (0.8, 0.8, 0.8))]
    size = (1024, 768)
    frac = render.legend_margin(legend, size)
    assert 0.1 < frac < 0.42
    cam = render.resolve_camera(verts, size, right_margin=frac)
    xy, _ = cam.project(verts)
    assert xy[:, 0].max() < size[0] * (1 - frac)
    plain = render.resolve_camera(verts, size)
    assert plain.project(verts)[0][:, 0].max() > size[0] * (1 - frac)
    assert render.legend_margin([], size) == 0.0
