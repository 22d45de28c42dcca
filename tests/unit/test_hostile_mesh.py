"""Broken and hostile mesh files: every refusal a MeshError naming the file, the format and
what is wrong; nothing silently misread; nothing printed on a successful read."""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path

import numpy as np
import pytest
import trimesh
from handhold import Mesh, MeshError, analyze, check_mesh, load_mesh

_PLY_HEAD = (
    "ply\nformat ascii 1.0\nelement vertex {nv}\nproperty float x\nproperty float y\n"
    "property float z\nelement face {nf}\nproperty list uchar int vertex_indices\nend_header\n"
)
_TETRA_V = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n"


def _ply(vertices: str, faces: list[str]) -> str:
    nv = len(vertices.splitlines())
    return _PLY_HEAD.format(nv=nv, nf=len(faces)) + vertices + "".join(f + "\n" for f in faces)


def _glb_with_index(first_index: int) -> bytes:
    """A box GLB whose first face index is replaced by ``first_index`` (uint32)."""
    raw = bytearray(trimesh.creation.box().export(file_type="glb"))
    json_len = struct.unpack_from("<I", raw, 12)[0]
    doc = json.loads(raw[20 : 20 + json_len])
    assert doc["accessors"][0]["componentType"] == 5125  # uint32 indices first
    bin_start = 20 + json_len + 8
    struct.pack_into("<I", raw, bin_start, first_index)
    return bytes(raw)


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        (
            "out_of_range.ply",
            _ply("0 0 0\n1 0 0\n0 1 0\n", ["3 0 1 3"]),
            r"1 faces of this PLY file refer to vertices that do not exist; the first is face 0 "
            r"\(0, 1, 3\), with vertex 3, but the file has only 3 vertices \(0 to 2\)",
        ),
        (
            "minus_one.ply",
            _ply(_TETRA_V, ["3 0 2 1", "3 0 1 -1", "3 1 2 -1", "3 2 0 -1"]),
            r"3 faces of this PLY file refer to vertices that do not exist; the first is face 1 "
            r"\(0, 1, -1\), with the negative vertex index -1; PLY indices count from 0",
        ),
        (
            "too_negative.ply",
            _ply(_TETRA_V, ["3 0 2 -5"]),
            r"with the negative vertex index -5",
        ),
        (
            "minus_one.glb",
            _glb_with_index(2**32 - 1),
            r"faces of this GLB file refer to vertices that do not exist; the first is face 0 "
            r"\(4294967295, .*\), with vertex 4294967295 \(an unsigned -1\), but the file has "
            r"only 8 vertices",
        ),
        (
            "big_index.glb",
            _glb_with_index(8),
            r"with vertex 8, but the file has only 8 vertices \(0 to 7\)",
        ),
        (
            "huge.obj",
            "v 0 0 0\nv 1e300 0 0\nv 0 1 0\nf 1 2 3\n",
            r"1 vertices have coordinates out of range \(beyond ±1e\+10\), the first is vertex 1 "
            r"\(1e\+300, 0.0, 0.0\); the file is corrupt or in a wrong unit",
        ),
        (
            "text.glb",
            '{"asset": {"version": "2.0"}}',
            r"could not read it as GLB: it does not start with the GLB signature 'glTF' \(a JSON "
            r"\.gltf file saved as \.glb\? then rename it to \.gltf\)",
        ),
        (
            "really_ply.obj",
            _ply(_TETRA_V, ["3 0 2 1"]),
            r"could not read it as OBJ: its first bytes say it is a PLY file; rename it to \.ply",
        ),
        (
            "picture.stl",
            b"\x89PNG\r\n\x1a\n" + bytes(100),
            r"could not read it as STL: its first bytes say it is a PNG picture; export the "
            r"object as STL",
        ),
        (
            "truncated.stl",
            trimesh.creation.box().export(file_type="stl")[:-30],
            r"could not read it as STL: it is a binary STL whose header declares 12 triangles "
            r"\(684 bytes\) but the file has 654 bytes: it is truncated or corrupt",
        ),
        (
            "tiny.stl",
            b"abc",
            r"could not read it as STL: it has 3 bytes, less than the 84-byte header",
        ),
        (
            "truncated.glb",
            trimesh.creation.box().export(file_type="glb")[:300],
            r"could not read it as GLB: its header says \d+ bytes but the file has 300: it is "
            r"truncated",
        ),
        (
            "counts.ply",
            _PLY_HEAD.format(nv=4, nf=9) + _TETRA_V + "3 0 2 1\n",
            r"could not read it as PLY: its header declares 4 vertex, 9 face \(13 lines of data\) "
            r"but the file has 5: it is truncated",
        ),
        (
            "header.ply",
            "ply\nformat ascii 1.0\nproperty float x\nend_header\n",
            r"could not read it as PLY: its header is malformed \(it must start with 'ply', "
            r"declare each element and its properties, and end with 'end_header'\)",
        ),
        (
            "letters.off",
            "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 x\n",
            r"could not read it as OFF: ",
        ),
    ],
)
def test_broken_files_are_refused_in_words(
    tmp_path: Path, name: str, content: str | bytes, message: str
) -> None:
    p = tmp_path / name
    p.write_bytes(content.encode() if isinstance(content, str) else content)
    with pytest.raises(MeshError, match=message) as info:
        load_mesh(p)
    text = str(info.value)
    assert text.startswith(f"{p}: ")
    # No raw Python/trimesh jargon leaks out.
    for jargon in ("object is not iterable", "Traceback", "unexpected length!"):
        assert jargon not in text


def test_minus_one_tetrahedron_is_not_read_as_closed(tmp_path: Path) -> None:
    # Main read -1 as the last vertex and called this a closed genus-0 surface.
    p = tmp_path / "t.ply"
    p.write_text(_ply(_TETRA_V, ["3 0 2 1", "3 0 1 -1", "3 1 2 -1", "3 2 0 -1"]))
    with pytest.raises(MeshError, match="negative vertex index -1"):
        load_mesh(p)
    p.write_text(_ply(_TETRA_V, ["3 0 2 1", "3 0 1 3", "3 1 2 3", "3 2 0 3"]))
    r = check_mesh(load_mesh(p))
    assert r.is_closed and r.genus == 0


@pytest.mark.parametrize("suffix", [".obj", ".stl", ".off"])
def test_non_utf8_text_is_read(tmp_path: Path, suffix: str) -> None:
    # A Latin-1 byte in a comment once needed charset_normalizer, which was not installed.
    box = trimesh.creation.box()
    text = box.export(file_type=suffix[1:]) if suffix != ".stl" else (
        trimesh.exchange.stl.export_stl_ascii(box)
    )  # fmt: skip
    body = text.encode() if isinstance(text, str) else text
    if suffix == ".stl":
        body = body.replace(b"solid", b"solid caf\xe9", 1)
    elif suffix == ".off":
        body = body.replace(b"OFF\n", b"OFF\n# caf\xe9\n", 1)
    else:
        body = b"# caf\xe9\n" + body
    p = tmp_path / f"latin1{suffix}"
    p.write_bytes(body)
    m = load_mesh(p)
    assert m.faces.shape == (12, 3)


def test_successful_read_prints_nothing(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    # trimesh logs a traceback for a texture it cannot find; the geometry is fine.
    p = tmp_path / "tex.ply"
    p.write_text(
        "ply\nformat ascii 1.0\ncomment TextureFile missing.png\nelement vertex 3\n"
        "property float x\nproperty float y\nproperty float z\nproperty float s\n"
        "property float t\nelement face 1\nproperty list uchar int vertex_indices\n"
        "end_header\n0 0 0 0 0\n1 0 0 1 0\n0 1 0 0 1\n3 0 1 2\n"
    )
    assert load_mesh(p).faces.tolist() == [[0, 1, 2]]
    out, err = capfd.readouterr()
    assert (out, err) == ("", "")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_fifo_is_refused_without_blocking(tmp_path: Path) -> None:
    p = tmp_path / "pipe.obj"
    os.mkfifo(p)
    with pytest.raises(MeshError, match=r"is not a regular file \(a pipe, device or socket\)"):
        load_mesh(p)


def test_arrays_out_of_range_are_a_problem_not_an_infinite_radius() -> None:
    box = trimesh.creation.box()
    v = box.vertices * 1e300
    mesh = Mesh(v, box.faces)
    r = check_mesh(mesh)
    assert r.out_of_range_vertices == 8 and r.first_out_of_range_vertex == 0
    assert r.genus is None
    with pytest.raises(MeshError, match=r"8 vertices have coordinates out of range \(beyond "):
        analyze(mesh)
    with pytest.raises(MeshError, match="out of range"):
        analyze(mesh, allow_defects=True)
    assert np.isfinite(box.vertices).all()


def test_gltf_buffer_outside_its_folder_is_not_read(tmp_path: Path) -> None:
    (tmp_path / "in").mkdir()
    trimesh.creation.box().export(tmp_path / "in" / "box.gltf")
    doc = json.loads((tmp_path / "in" / "box.gltf").read_text())
    doc["buffers"][0]["uri"] = "../secret.bin"
    (tmp_path / "secret.bin").write_bytes(bytes(1000))
    evil = tmp_path / "in" / "evil.gltf"
    evil.write_text(json.dumps(doc))
    with pytest.raises(
        MeshError,
        match=r"evil\.gltf: could not read it as glTF: it refers to the file \.\./secret\.bin, "
        r"outside its own folder",
    ):
        load_mesh(evil)
    assert load_mesh(tmp_path / "in" / "box.gltf").faces.shape == (12, 3)


def test_a_mesh_over_the_size_limit_is_refused_without_being_read(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    p = tmp_path / "big.stl"
    trimesh.creation.box().export(p)  # 684 bytes of binary STL
    with pytest.raises(MeshError) as exc:
        load_mesh(p, max_bytes=600)
    assert str(exc.value) == (
        f"{p}: the file is 684 bytes, over the 600 bytes limit for a mesh file; it is not read "
        "(if you trust it, pass a larger max_bytes to load_mesh, or set HANDHOLD_MAX_MESH_BYTES "
        "for the command line)"
    )
    assert load_mesh(p, max_bytes=684).faces.shape == (12, 3)
    monkeypatch.setenv("HANDHOLD_MAX_MESH_BYTES", "100")
    with pytest.raises(MeshError, match="over the 100 bytes limit"):
        load_mesh(p)
    monkeypatch.setenv("HANDHOLD_MAX_MESH_BYTES", "lots")
    with pytest.raises(MeshError, match="HANDHOLD_MAX_MESH_BYTES='lots' is not a whole number"):
        load_mesh(p)
