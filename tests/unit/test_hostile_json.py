"""The analysis JSON reader: wrong types and deep nesting are clear ValueErrors naming the
file and the JSON path, never a TypeError or RecursionError traceback."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest
from handhold import Mesh, analyze, synthetic
from handhold.shape import ShapeAnalysis


@pytest.fixture(scope="module")
def mug_json() -> dict[str, Any]:
    shape = synthetic.mug(edge_length=synthetic.edge_length_for_level(0))
    return analyze(Mesh(shape.vertices, shape.faces)).to_json()


def _set(data: dict[str, Any], path: tuple[str | int, ...], value: Any) -> dict[str, Any]:
    out = json.loads(json.dumps(data))
    node = out
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return out


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (("tubes", 0, "sections", 0, "centre"), [{}, 0, 0], r"tubes\[0\]\.sections\[0\]\.centre: "
         r"expected 3 finite numbers, got \[\{\}, 0, 0\]"),
        (("tubes", 0, "sections", 0, "axis"), [True, 0, 0],
         r"tubes\[0\]\.sections\[0\]\.axis: expected 3 finite numbers"),
        (("radii_m",), [0.01, None], r"radii_m\[1\]: expected a finite number, got None"),
        (("radii_m",), [[1]], r"radii_m\[0\]: expected a finite number, got \[1\]"),
        (("stats",), 5, r"stats: expected a list of objects, got 5"),
        (("n_bodies",), 2**70, r"n_bodies: expected 0 to \d+, got 1180591620717411303424"),
        (("stats",), [1, 2], r"stats: expected a list of objects, got \[1, 2\]"),
        (("source",), {"path": "x"}, r"source: expected a file path or null"),
        (("tubes", 0, "sections", 0, "is_medial"), "yes",
         r"tubes\[0\]\.sections\[0\]\.is_medial: expected true or false"),
        (("mesh", "unit"), [], r"mesh\.unit: expected null or one of m, cm, mm, in, got \[\]"),
        (("mesh", "unit"), {"a": 1}, r"mesh\.unit: expected null or one of m, cm, mm, in"),
        (("mesh", "unit"), "km", r"mesh\.unit: expected null or one of m, cm, mm, in"),
        (("mesh", "up"), ["+Y"], r"mesh\.up: expected one of \+Y, \+Z, got \['\+Y'\]"),
    ],
)  # fmt: skip
def test_wrong_types_name_the_field(
    mug_json: dict[str, Any], path: tuple[str | int, ...], value: Any, message: str
) -> None:
    with pytest.raises(ValueError, match=r"^a\.json: " + message):
        ShapeAnalysis.from_json(_set(mug_json, path, value), where="a.json")


def test_deep_nesting_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "deep.json"
    p.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ValueError, match=r"deep\.json: the JSON is nested too deeply to read"):
        ShapeAnalysis.load(p)


def test_special_files_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="is a folder, not an analysis file"):
        ShapeAnalysis.load(tmp_path)
    if hasattr(os, "mkfifo"):
        os.mkfifo(tmp_path / "fifo.json")
        with pytest.raises(ValueError, match="is not a regular file"):
            ShapeAnalysis.load(tmp_path / "fifo.json")


def test_an_analysis_over_the_size_limit_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "a.json"
    p.write_text(" " * 2000 + "{}", encoding="utf-8")
    with pytest.raises(ValueError) as exc:
        ShapeAnalysis.load(p, max_bytes=1024)
    assert str(exc.value) == (
        f"{p}: the file is 2.0 KiB, over the 1.0 KiB limit for an analysis file; it is not read "
        "(if you trust it, pass a larger max_bytes)"
    )
    with pytest.raises(ValueError, match=r"format: expected 'handhold\.shape-analysis', got None"):
        ShapeAnalysis.load(p, max_bytes=4096)  # read, then refused for what it holds
