"""The ``new``, ``validate`` and ``info`` commands, end to end on small files."""

from __future__ import annotations

import argparse
import os
import shutil
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from handhold import smartobject, synthetic
from handhold.smartobject import cli


def run(argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(prog="handhold")
    sub = parser.add_subparsers(dest="command", required=True)
    cli.add_parsers(sub)
    args = parser.parse_args(argv)
    return int(args.func(args))


@pytest.fixture(scope="module")
def mug_obj(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("mug")
    return synthetic.save_mug(folder / "mug.obj", edge_length=synthetic.edge_length_for_level(0))


def test_add_parsers_registers_the_three_commands() -> None:
    parser = argparse.ArgumentParser()
    cli.add_parsers(parser.add_subparsers(dest="command"))
    assert parser.parse_args(["new", "m.obj", "-o", "m.xml"]).func is cli.cmd_new
    assert parser.parse_args(["validate", "a.xml", "b.xml"]).func is cli.cmd_validate
    assert parser.parse_args(["info", "a.xml"]).func is cli.cmd_info


def test_new_writes_every_tube_then_validate_and_info(
    mug_obj: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "objects" / "mug.xml"
    out.parent.mkdir()
    # The mesh is outside the object's folder: allowed only when asked (issue 10).
    new = ["new", str(mug_obj), "-o", str(out), "-q", "--suggest-regions", "--allow-outside"]
    assert run(new) == 0
    text = capsys.readouterr().out
    assert "1 tubes in" in text and "suggested grasp regions: Tube0" in text
    assert f"smart object 'mug': {out}" in text
    so = smartobject.load(out)
    rel = Path(os.path.relpath(mug_obj, out.parent)).as_posix()
    assert so.geometry.mesh == rel and rel.startswith("../")
    [tube] = so.features.tubes
    assert tube.kind == "handle" and len(tube.sections) >= 8
    assert so.grasp_region("Tube0").sections == (0, len(tube.sections))

    assert run(["validate", "--allow-outside", str(out)]) == 0
    assert capsys.readouterr().out == f"{out}: valid\n"

    assert run(["info", str(out)]) == 0
    info = capsys.readouterr().out
    assert info.startswith(f"smart object mug  ({out})\n")
    assert f"  mesh: {rel} (unit m, up +Y); " in info
    assert "    0     handle" in info and "    Tube0  tube 0 sections 0:" in info


def test_new_converts_millimetres_and_z_up(
    mug_obj: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = []
    for line in mug_obj.read_text().splitlines():
        if line.startswith("v "):
            x, y, z = (float(c) * 1000 for c in line.split()[1:])
            line = f"v {x!r} {-z!r} {y!r}"  # +Y up in metres -> +Z up in millimetres
        lines.append(line)
    mm = tmp_path / "mug_mm.obj"
    mm.write_text("\n".join(lines) + "\n")
    out = tmp_path / "mm.xml"
    assert run(["new", str(mm), "-o", str(out), "-q", "--unit", "mm", "--up", "+Z",
                "--name", "MugMM"]) == 0  # fmt: skip
    capsys.readouterr()
    so = smartobject.load(out)
    metres = smartobject.load(_new_in_metres(mug_obj, tmp_path, capsys))
    assert (so.name, so.geometry.unit, so.geometry.up) == ("MugMM", "mm", "+Z")
    assert so.features.diagonal_m == pytest.approx(metres.features.diagonal_m, rel=1e-9)
    a, b = so.features.tubes[0], metres.features.tubes[0]
    np.testing.assert_allclose(a.centres, b.centres, atol=1e-9)
    mesh = so.load_mesh()
    assert mesh.vertices[:, 1].min() == pytest.approx(0.0, abs=1e-9)  # standing on y = 0


def _new_in_metres(mug_obj: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> Path:
    out = tmp_path / "m.xml"
    mesh = shutil.copy(mug_obj, tmp_path / "mug.obj")  # beside the object: no --allow-outside
    assert run(["new", str(mesh), "-o", str(out), "-q"]) == 0
    capsys.readouterr()
    return out


def test_validate_prints_every_problem_and_fails(
    mug_obj: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = _new_in_metres(mug_obj, tmp_path, capsys)
    text = good.read_text()
    bad = tmp_path / "bad.xml"
    bad.write_text(text.replace('nFaces="', 'nFaces="x').replace('kind="handle"', 'kind="knob"'))
    assert run(["validate", str(good), str(bad)]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"{good}: valid"
    assert out[1].startswith(f"{bad}:4:30: <features> attribute nFaces: 'x")
    assert out[1].endswith("' is not an integer >= 0.")
    assert out[2].startswith(f"{bad}:5:") and "attribute kind: The value 'knob'" in out[2]
    assert out[3] == f"{bad}: 2 problems"


def test_validate_checks_the_mesh(
    mug_obj: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = _new_in_metres(mug_obj, tmp_path, capsys)
    moved = tmp_path / "sub" / "moved.xml"
    moved.parent.mkdir()
    moved.write_bytes(good.read_bytes())
    assert run(["validate", str(moved)]) == 1
    [problem, summary] = capsys.readouterr().out.splitlines()
    assert problem.startswith(f"{moved}:3:13: geometry: mesh file '")
    assert problem.endswith("not found (looked for " + str(moved.parent) + "/"
                            + good.read_text().split('mesh="')[1].split('"')[0]
                            + "); expected a path relative to this file")  # fmt: skip
    assert summary == f"{moved}: 1 problem"
    assert run(["validate", "--no-mesh", str(moved)]) == 0
    capsys.readouterr()
    changed = tmp_path / "changed.xml"
    changed.write_text(good.read_text().replace('nFaces="', 'nFaces="1'))
    assert run(["validate", str(changed)]) == 1
    assert "the features were found on" in capsys.readouterr().out


def test_info_on_a_broken_file_fails_with_its_problems(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.xml"
    bad.write_text('<smartObject xmlns="urn:handhold:smartobject:1" name="X"/>\n')
    assert run(["info", str(bad)]) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == (
        f"{bad}:1:1: <smartObject>: Missing child element(s). Expected is one of ( "
        "description, geometry ).\n"
    )


def test_info_on_the_wheel_example(capsys: pytest.CaptureFixture[str]) -> None:
    wheel = Path(__file__).resolve().parents[2] / "examples" / "wheel" / "wheel.xml"
    assert run(["info", str(wheel)]) == 0
    out = capsys.readouterr().out
    for line in [
        "  nodes:\n    mount  at (0, 0, 0)\n      wheel  at (0, 0, 0)  faces 0:",
        "    RimLeft  tube ",
        "    FrontPosition  stand at (0, -1.05, 0.45) facing (0, 0, -1)",
        "    Turn  on wheel, 6 s: rotate -6.283 rad (-360 deg) about (0, 0, 1)",
        "    mass = 4.5 kg  (float)",
        "    operator  positions FrontPosition; hand targets LeftHand RightHand; activities turn",
        "    TurnWheel (turn): 23 lines, first: -- The paper's Figure 5 in Lua, with both "
        "hands on the rim and the wheel claimed while in",
    ]:
        assert line in out
