"""Files the user did not name are never opened or replaced, and every bad input ends as
one clear CLI error line (exit 1 or 2), never a traceback."""

from __future__ import annotations

import json
import os
import shutil
import stat
from pathlib import Path

import pytest
from handhold import smartobject, synthetic
from handhold._io import OutsideFolderError
from handhold.cli import main

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _mug_object(tmp_path: Path, mesh_attr: str) -> Path:
    """The example mug's XML in tmp/obj/ with its geometry mesh attribute replaced; the mug
    mesh itself sits at tmp/secret/secret.obj (outside the object's folder)."""
    (tmp_path / "obj").mkdir()
    (tmp_path / "secret").mkdir()
    shutil.copy(EXAMPLES / "mug" / "mug.obj", tmp_path / "secret" / "secret.obj")
    text = (EXAMPLES / "mug" / "mug.xml").read_text()
    assert 'mesh="mug.obj"' in text
    xml = tmp_path / "obj" / "mug.xml"
    xml.write_text(text.replace('mesh="mug.obj"', f'mesh="{mesh_attr}"'))
    return xml


@pytest.mark.parametrize(
    ("mesh_attr", "why"),
    [
        ("../secret/secret.obj", "it climbs out with '..'"),
        ("link.obj", "a symbolic link leads to "),
    ],
)
def test_validate_does_not_open_a_mesh_outside(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], mesh_attr: str, why: str
) -> None:
    xml = _mug_object(tmp_path, mesh_attr)
    (tmp_path / "obj" / "link.obj").symlink_to(tmp_path / "secret" / "secret.obj")
    assert main(["validate", str(xml)]) == 1
    out = capsys.readouterr().out
    assert f"geometry: mesh {mesh_attr!r} is outside the folder {xml.parent} ({why}" in out
    assert "vertices" not in out  # the secret mesh was not read
    assert main(["validate", "--allow-outside", str(xml)]) == 0, capsys.readouterr().out
    obj = smartobject.load(xml)
    with pytest.raises(OutsideFolderError, match="outside the folder"):
        obj.load_mesh()
    with pytest.raises(OutsideFolderError):
        _ = obj.mesh_path
    assert obj.load_mesh(allow_outside=True).faces.shape[1] == 3


def test_validate_refuses_a_link_to_etc_passwd(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    xml = _mug_object(tmp_path, "x.obj")
    (tmp_path / "obj" / "x.obj").symlink_to("/etc/passwd")
    assert main(["validate", str(xml)]) == 1
    assert "a symbolic link leads to /etc/passwd" in capsys.readouterr().out


@pytest.fixture(scope="module")
def mug_analysis(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("mug")
    mesh = synthetic.save_mug(d / "mug.obj", edge_length=synthetic.edge_length_for_level(0))
    out = d / "a.json"
    assert main(["analyze", str(mesh), "-o", str(out), "-q"]) == 0
    return out


def test_analysis_source_is_relative_and_resolved_in_its_folder(
    mug_analysis: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = json.loads(mug_analysis.read_text())
    assert data["source"] == "mug.obj"
    args = ["--tube", "0", "--region-only", "--check-mesh", "-o", str(tmp_path / "g.json")]
    main(["grasp", str(mug_analysis), *args])
    assert "against the mesh" in capsys.readouterr().out
    # An absolute source (or one with ..) is refused before the mesh is opened.
    for source in (str(mug_analysis.parent / "mug.obj"), f"../{mug_analysis.parent.name}/mug.obj"):
        data["source"] = source
        bad = tmp_path / "abs.json"
        bad.write_text(json.dumps(data))
        assert main(["grasp", str(bad), *args]) == 1
        err = capsys.readouterr().err
        assert f"{bad}: source {source!r} is outside the folder" in err
        assert "--allow-outside" in err and "--mesh" in err
        main(["grasp", str(bad), *args, "--allow-outside"])
        assert "against the mesh" in capsys.readouterr().out


def test_outputs_never_replace_special_files(
    mug_analysis: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    grasp = ["grasp", str(mug_analysis), "--tube", "0", "--region-only"]
    assert main([*grasp, "-o", str(fifo)]) == 1
    assert "it is a FIFO (named pipe), not a regular file" in capsys.readouterr().err
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    real = tmp_path / "real.json"
    real.write_text("keep")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    assert main([*grasp, "-o", str(link)]) == 1
    assert "it is a symbolic link" in capsys.readouterr().err
    assert real.read_text() == "keep" and link.is_symlink()
    assert main([*grasp, "-o", str(link), "--follow-symlinks"]) in (0, 1)
    assert json.loads(real.read_text())["format"] == "handhold.grasp" and link.is_symlink()
    obj = smartobject.load(EXAMPLES / "mug" / "mug.xml")
    with pytest.raises(OSError, match="it is a FIFO"):
        smartobject.save(obj, fifo)


def test_new_refuses_a_mesh_outside_the_objects_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mesh = synthetic.save_mug(tmp_path / "mug.obj", edge_length=synthetic.edge_length_for_level(0))
    (tmp_path / "objects").mkdir()
    out = tmp_path / "objects" / "mug.xml"
    assert main(["new", str(mesh), "-o", str(out), "-q"]) == 1
    assert "is outside the folder of" in capsys.readouterr().err and not out.exists()
    assert main(["new", str(mesh), "-o", str(out), "-q", "--allow-outside"]) == 0
    assert 'mesh="../mug.obj"' in out.read_text()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (
            ["--seed", str(2**64)],
            "argument --seed: must be in [0, 2**64 - 1], got 18446744073709551616",
        ),
        (["--seed", "-1"], "argument --seed: must be in [0, 2**64 - 1], got -1"),
        (["--seed", "x"], "argument --seed: not an integer: 'x'"),
    ],
)
def test_grasp_numbers_out_of_range_are_usage_errors(
    mug_analysis: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    extra: list[str],
    message: str,
) -> None:
    with pytest.raises(SystemExit) as info:
        main(["grasp", str(mug_analysis), "--tube", "0", "-o", str(tmp_path / "g"), *extra])
    assert info.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    ("exc", "text"),
    [
        (
            OverflowError("int too big to convert"),
            "a number is out of range: int too big to convert",
        ),
        (MemoryError(), "out of memory: the input is too large for this machine"),
        (RecursionError("maximum recursion depth"), "the input is nested too deeply to be read"),
    ],
)
def test_cli_turns_any_input_error_into_one_line(
    monkeypatch: pytest.MonkeyPatch,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    exc: BaseException,
    text: str,
) -> None:
    import handhold.mesh

    def boom(*_: object, **__: object) -> None:
        raise exc

    monkeypatch.setattr(handhold.mesh, "load_mesh", boom)
    assert main(["check", str(tmp_path / "m.obj")]) == 1
    assert capsys.readouterr().err == f"handhold: error: {text}\n"
