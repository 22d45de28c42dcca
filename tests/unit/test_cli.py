"""The command line, end to end on small files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from handhold import ShapeAnalysis, synthetic
from handhold.cli import main


def test_analyze_writes_json_glb_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    mesh = synthetic.save_mug(tmp_path / "mug.obj", edge_length=synthetic.edge_length_for_level(0))
    out = tmp_path / "a.json"
    rc = main(
        [
            "analyze",
            str(mesh),
            "-o",
            str(out),
            "--glb",
            str(tmp_path / "a.glb"),
            "--png",
            str(tmp_path / "a.png"),
            "-q",
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "handle" in text and "body→body 0 / body→body 0" in text
    a = ShapeAnalysis.load(out)
    assert [t.kind for t in a.tubes] == ["handle"]
    assert (tmp_path / "a.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "a.glb").read_bytes()[:4] == b"glTF"


def test_check_open_mesh_exit_code(shared_data: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(shared_data / "meshes" / "teapot.obj")]) == 1
    assert "the mesh is open: 160 boundary edges" in capsys.readouterr().out
    assert main(["check", str(shared_data / "meshes" / "spot.obj")]) == 0


def test_analyze_open_mesh_error(
    shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc = main(
        [
            "analyze",
            str(shared_data / "meshes" / "teapot.obj"),
            "-o",
            str(tmp_path / "x.json"),
            "-q",
        ]
    )
    assert rc == 1
    err = capsys.readouterr().err
    assert "teapot.obj cannot be analysed: the mesh is open: 160 boundary edges" in err
    assert not (tmp_path / "x.json").exists()


def test_bubble_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    mesh = synthetic.save_mug(tmp_path / "mug.obj", edge_length=synthetic.edge_length_for_level(0))
    assert main(["bubble", str(mesh), "--vertex", "0", "--relative-radius", "0.05"]) == 0
    assert "loop(s)" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("{", "line 1, column 2: not valid JSON"),
        ('{"format": "other"}', "format: expected 'handhold.shape-analysis'"),
        (
            '{"format": "handhold.shape-analysis", "version": 99}',
            "version: this Handhold reads versions 1, 2",
        ),
    ],
)
def test_bad_analysis_json(tmp_path: Path, content: str, message: str) -> None:
    p = tmp_path / "bad.json"
    p.write_text(content)
    with pytest.raises(ValueError, match=message):
        ShapeAnalysis.load(p)


def test_bad_field_names_its_path(tmp_path: Path) -> None:
    shape = synthetic.mug(edge_length=synthetic.edge_length_for_level(0))
    from handhold import Mesh, analyze

    data = analyze(Mesh(shape.vertices, shape.faces)).to_json()
    data["tubes"][0]["sections"][1]["radius_m"] = "wide"
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(data))
    with pytest.raises(
        ValueError, match=r"tubes\[0\]\.sections\[1\]\.radius_m: expected a finite number"
    ):
        ShapeAnalysis.load(p)


def test_grasp_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    mesh = synthetic.save_mug(tmp_path / "mug.obj", edge_length=synthetic.edge_length_for_level(0))
    analysis = tmp_path / "a.json"
    assert main(["analyze", str(mesh), "-o", str(analysis), "-q"]) == 0
    out = tmp_path / "g.json"
    rc = main(
        [
            "grasp",
            str(analysis),
            "--tube",
            "0",
            "--sections",
            "1:10",
            "--hand",
            "p50-female",
            "-o",
            str(out),
            "--png",
            str(tmp_path / "g.png"),
            "--check-mesh",
        ]
    )
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "grasped" in text and "against the mesh: deepest" in text
    assert "hook grasp" in text and "realism score" in text and "of ceiling" in text
    data = json.loads(out.read_text())
    assert data["format"] == "handhold.grasp" and data["success"] is True
    assert (tmp_path / "g.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # A thick-tube failure is an exit code 1 with the reason; bad ranges are errors.
    assert main(["grasp", str(analysis), "--tube", "3", "-o", str(out)]) == 1
    assert "tube 3 does not exist" in capsys.readouterr().err
    assert main(["grasp", str(analysis), "--tube", "0", "--sections", "5", "-o", str(out)]) == 1
    assert "--sections must be START:STOP" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("text", "expected"),
    [("10deg", 0.17453292519943295), ("0.17rad", 0.17), ("0", 0.0), ("-5deg", -0.0872664626)],
)
def test_angles_with_units(text: str, expected: float) -> None:
    from handhold.cli import _angle

    assert _angle(text) == pytest.approx(expected)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("10", "an angle needs its unit: '10' could be degrees or radians; write 10deg or 10rad"),
        ("ten", "not an angle: 'ten' (give its unit: 10deg or 0.17rad)"),
    ],
)
def test_angles_without_units_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, message: str
) -> None:
    with pytest.raises(SystemExit) as info:
        main(["grasp", str(tmp_path / "a.json"), "--tube", "0", "-o", "g.json", "--spread", text])
    assert info.value.code == 2
    assert f"argument --spread: {message}" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("command", "description"),
    [
        ("check", "say whether a mesh is closed, manifold and right side out"),
        ("bubble", "show the loops of one bubble"),
        ("analyze", "run Plumber on a mesh"),
        ("new", "run Plumber on a mesh and write a smart object"),
    ],
)
def test_every_help_has_a_description(
    capsys: pytest.CaptureFixture[str], command: str, description: str
) -> None:
    with pytest.raises(SystemExit):
        main([command, "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert description in out
    assert "--unit {m,cm,mm,in}" in out and "--up {+Y,+Z}" in out


def test_info_on_a_mesh_says_it_is_a_mesh(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import trimesh

    stl = tmp_path / "box.stl"
    trimesh.creation.box().export(stl)
    assert main(["info", str(stl)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"{stl}: this is a STL mesh, not a smart object XML file; ")
    assert "Document is empty" not in err


def test_short_reprs() -> None:
    from handhold import analyze
    from handhold.mesh import Mesh
    from handhold.scene import Scene

    shape = synthetic.snake()
    mesh = Mesh(shape.vertices, shape.faces)
    a = analyze(mesh, relative_radii=[0.08])
    assert repr(mesh).startswith(f"Mesh({len(mesh.vertices)} vertices, {len(mesh.faces)} faces")
    assert repr(a) == (
        f"ShapeAnalysis({a.n_vertices} vertices, {a.n_faces} faces, 1 tube [protrusion], "
        f"{len(a.bodies)} bod{'y' if len(a.bodies) == 1 else 'ies'})"
    )
    assert repr(Scene()) == "Scene(0 nodes, 0 objects [], 0 active claims)"
