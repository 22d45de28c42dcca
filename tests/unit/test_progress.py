"""Progress lines for long single calls (the object field of a big mesh, reading it)."""

from __future__ import annotations

import time

import pytest
import trimesh
from handhold import _progress
from handhold._progress import run_with_progress
from handhold.field import ObjectSdf


def test_quick_work_shows_nothing(capsys: pytest.CaptureFixture[str]) -> None:
    assert run_with_progress(lambda: 42, "answering") == 42
    assert capsys.readouterr().err == ""


def test_slow_work_shows_its_seconds(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(_progress, "DELAY_S", 0.05)
    monkeypatch.setattr(_progress, "TICK_S", 0.02)
    assert run_with_progress(lambda: time.sleep(0.2) or "ok", "waiting") == "ok"
    err = capsys.readouterr().err
    assert "waiting: 0." in err and err.rstrip().endswith("s") and "done in 0.2 s" in err
    assert run_with_progress(lambda: time.sleep(0.2) or 1, "quiet", enabled=False) == 1
    assert capsys.readouterr().err == ""


def test_errors_reach_the_caller() -> None:
    def boom() -> None:
        raise ValueError("the mesh is open")

    with pytest.raises(ValueError, match="the mesh is open"):
        run_with_progress(boom, "failing")


def test_the_object_field_reports_its_build(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(_progress, "DELAY_S", 0.0)
    monkeypatch.setattr(_progress, "TICK_S", 0.0005)
    s = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    sdf = ObjectSdf.from_mesh(s.vertices, s.faces, pitch_m=0.001, progress=True)
    assert sdf.sample([[0.0, 0.0, 0.0]])[0] < -0.04
    assert f"object field of {len(s.faces):,} faces: done in" in capsys.readouterr().err
