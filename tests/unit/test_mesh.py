"""Mesh input and validation: every bad input gets its own clear error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from handhold import Mesh, MeshError, analyze, check_mesh, load_mesh
from handhold.shape import Analyzer


def _write(tmp_path: Path, name: str, content: str | bytes) -> Path:
    p = tmp_path / name
    p.write_bytes(content if isinstance(content, bytes) else content.encode())
    return p


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".off", ".glb"])
def test_formats_round_trip_and_merge(tmp_path: Path, suffix: str) -> None:
    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    p = tmp_path / f"box{suffix}"
    box.export(p)
    m = load_mesh(p)
    assert m.vertices.dtype == np.float64 and m.vertices.shape == (8, 3)
    assert m.faces.shape == (12, 3)
    r = check_mesh(m)
    assert r.is_closed and r.is_manifold and r.genus == 0 and r.components == 1


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("empty.obj", b"", "the file is empty"),
        ("junk.ply", b"\x00\x01 not a ply at all", "could not read it as PLY"),
        ("mesh.xyz", b"1 2 3", "unknown mesh format '.xyz'"),
        ("nofaces.obj", "v 0 0 0\nv 1 0 0\n", "no triangles found in this OBJ file"),
        (
            "nan.obj",
            "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n",
            r"1 vertices have non-finite \(NaN or infinite\) coordinates, the first is vertex 1",
        ),
    ],
)
def test_bad_files(tmp_path: Path, name: str, content: str | bytes, message: str) -> None:
    p = _write(tmp_path, name, content)
    with pytest.raises(MeshError, match=message) as info:
        load_mesh(p)
    assert str(p) in str(info.value)


def test_missing_file_and_folder(tmp_path: Path) -> None:
    with pytest.raises(MeshError, match="no such file"):
        load_mesh(tmp_path / "nope.obj")
    with pytest.raises(MeshError, match="is a folder"):
        load_mesh(tmp_path)


def test_open_teapot_is_refused_with_count(shared_data: Path) -> None:
    teapot = load_mesh(shared_data / "meshes" / "teapot.obj")
    r = check_mesh(teapot)
    assert not r.is_closed and r.boundary_edges == 160
    with pytest.raises(MeshError, match=r"the mesh is open: 160 boundary edges .* allow_defects"):
        analyze(teapot)
    # The documented degraded mode runs and never crashes on it.
    a = analyze(teapot, allow_defects=True)
    assert a.face_labels.shape == (len(teapot.faces),)


def test_non_manifold_edge() -> None:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    f = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    r = check_mesh(Mesh(v, f))
    assert r.non_manifold_edges == 1 and r.first_non_manifold_edge == (0, 1)
    with pytest.raises(MeshError, match="1 non-manifold edges shared by more than two faces"):
        Analyzer(Mesh(v, f))


def test_inconsistent_orientation() -> None:
    box = trimesh.creation.box()
    faces = box.faces.copy()
    faces[0] = faces[0][::-1]
    r = check_mesh(Mesh(box.vertices, faces))
    assert r.inconsistent_edges == 3
    assert "disagree in orientation" in r.problems()[0]


def test_nan_vertices_in_memory() -> None:
    box = trimesh.creation.box()
    v = box.vertices.copy()
    v[5, 1] = np.nan
    r = check_mesh(Mesh(v, box.faces))
    assert r.non_finite_vertices == 1 and r.first_non_finite_vertex == 5
    with pytest.raises(
        MeshError, match=r"1 vertices have non-finite coordinates \(first: vertex 5\)"
    ):
        analyze(Mesh(v, box.faces), allow_defects=True)


def test_index_out_of_range_and_shape() -> None:
    with pytest.raises(MeshError, match=r"face 0 refers to vertex indices \(0, 1, 7\)"):
        check_mesh(Mesh(np.zeros((3, 3)), np.array([[0, 1, 7]])))
    with pytest.raises(MeshError, match=r"vertices must have shape \(n, 3\)"):
        Mesh(np.zeros((3, 2)), np.array([[0, 1, 2]]))


def test_components_and_genus() -> None:
    a = trimesh.creation.torus(major_radius=1.0, minor_radius=0.3)
    b = trimesh.creation.icosphere()
    b.vertices += [5.0, 0.0, 0.0]
    both = trimesh.util.concatenate([a, b])
    r = check_mesh(Mesh(both.vertices, both.faces))
    assert r.components == 2 and r.euler == 2 and r.genus == 1
