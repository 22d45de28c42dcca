"""``handhold validate`` checks behaviour scripts; ``handhold run`` refuses bad scene files."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from handhold.cli import main

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_validate_reports_a_behaviour_that_does_not_parse_at_its_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = (EXAMPLES / "wheel" / "wheel.xml").read_text()
    lines = text.splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("until Event:Is"))
    lines[at] = "until Event:Is(AnimFinished(Wheel.Turn)"  # one ')' short
    bad = tmp_path / "wheel.xml"
    bad.write_text("\n".join(lines) + "\n")
    assert main(["validate", str(bad)]) == 1
    out = capsys.readouterr().out
    # Lua sees the mistake at the next token, on the line after
    assert f"{bad}:{at + 2}:0: behaviour 'TurnWheel': the Lua script does not parse" in out
    assert "')' expected (to close '(' at line" in out


def test_validate_accepts_every_example(capsys: pytest.CaptureFixture[str]) -> None:
    files = sorted(str(p) for p in EXAMPLES.glob("*/*.xml"))
    assert main(["validate", *files]) == 0
    assert capsys.readouterr().out.count(": valid") == len(files)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('[objects.w]\nfile = "../wheel.xml"\n', "is outside the folder"),
        ("[objects.w\n", "not valid TOML"),
    ],
)
def test_run_refuses_a_bad_scene_file_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, message: str
) -> None:
    shutil.copy(EXAMPLES / "wheel" / "wheel.xml", tmp_path / "wheel.xml")
    scene = tmp_path / "s.scene.toml"
    scene.write_text(text)
    assert main(["run", str(scene), "-o", str(tmp_path / "out.glb"), "-q"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("handhold: error: ") and message in err and err.count("\n") == 1
    assert not (tmp_path / "out.glb").exists()
