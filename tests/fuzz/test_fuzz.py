"""A short fuzz run of every reader under hypothesis (seconds), and a replay of every kept
crasher. The long run with its goals table is ``make fuzz`` (``tests/fuzz/campaign.py``)."""

from __future__ import annotations

import importlib.util
import random
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

_spec = importlib.util.spec_from_file_location(
    "fuzzlib", Path(__file__).resolve().parent / "fuzzlib.py"
)
assert _spec is not None and _spec.loader is not None
fuzzlib = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fuzzlib)

#: Kept crashers of code another change owns, expected to fail until it lands (strict: a
#: fix makes the test fail, so the entry is removed then).
KNOWN_FAILING: dict[str, str] = {}
#: Kept crashers that hang until another change lands: not run (a hang would stall the
#: suite); run them by hand once it has.
KNOWN_HANGING: dict[str, str] = {}


def _marks(key: str) -> list[pytest.MarkDecorator]:
    if key in KNOWN_HANGING:
        return [pytest.mark.skip(reason=KNOWN_HANGING[key])]
    if key in KNOWN_FAILING:
        return [pytest.mark.xfail(strict=True, reason=KNOWN_FAILING[key])]
    return []


def _run(case: object) -> str:
    with tempfile.TemporaryDirectory() as folder:
        return str(fuzzlib.run_case(case, Path(folder)))


@pytest.mark.parametrize("reader", ["mesh", "json", "xml"])
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rng=st.randoms(use_true_random=False))
def test_reader_accepts_or_refuses_cleanly(reader: str, rng: random.Random) -> None:
    assert _run(fuzzlib.GENERATORS[reader](rng)) in ("accepted", "refused")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rng=st.randoms(use_true_random=False))
def test_grasp_parameters_accept_or_refuse_cleanly(rng: random.Random) -> None:
    # Counts stay small here so every case runs in milliseconds; make fuzz uses any size.
    assert _run(fuzzlib.make_grasp(rng, full_range=False)) in ("accepted", "refused")


_CRASHERS = [
    pytest.param(reader, path, id=f"{reader}/{path.name}", marks=_marks(f"{reader}/{path.name}"))
    for reader in fuzzlib.READERS
    for path in fuzzlib.crasher_files(reader)
]


@pytest.mark.parametrize(("reader", "path"), _CRASHERS)
def test_kept_crashers_are_refused_cleanly(reader: str, path: Path) -> None:
    assert _run(fuzzlib.case_from_file(reader, path)) in ("accepted", "refused")


_HANGS = [
    pytest.param(reader, path, id=f"{reader}/{path.name}", marks=_marks(f"{reader}/{path.name}"))
    for reader in fuzzlib.READERS
    for path in fuzzlib.crasher_files(reader, hangs=True)
]
#: A kept input that once hung must now finish within this (seconds, with imports).
HANG_REPLAY_S = 60


@pytest.mark.parametrize(("reader", "path"), _HANGS)
def test_kept_hangs_finish(reader: str, path: Path) -> None:
    import subprocess
    import sys

    script = (
        "import sys, tempfile, pathlib\n"
        "sys.path.insert(0, sys.argv[1])\n"
        "import fuzzlib as f\n"
        "case = f.case_from_file(sys.argv[2], pathlib.Path(sys.argv[3]))\n"
        "print(f.run_case(case, pathlib.Path(tempfile.mkdtemp())))\n"
    )
    lib = str(Path(__file__).resolve().parent)
    res = subprocess.run(
        [sys.executable, "-c", script, lib, reader, str(path)],
        capture_output=True,
        text=True,
        timeout=HANG_REPLAY_S,
    )
    assert res.stdout.strip() in ("accepted", "refused"), res.stderr[-2000:]


def test_crashers_are_kept() -> None:
    # The files found by the first campaign (IndexError on PLY/GLB face indices, a
    # 2-coordinate OBJ) must stay in the repository.
    assert len(fuzzlib.crasher_files("mesh")) >= 10
