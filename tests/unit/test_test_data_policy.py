"""The test data policy of ``tests/conftest.py``: skip with one line, fail under CI."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest


def _conftest() -> ModuleType:
    path = Path(__file__).resolve().parents[1] / "conftest.py"
    spec = importlib.util.spec_from_file_location("_handhold_tests_conftest", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


conftest = _conftest()


def test_missing_data_is_skipped_with_where_to_put_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("HANDHOLD_TEST_DATA", str(tmp_path / "nowhere"))
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception) as info:
        conftest.require_shared_data("meshes")
    msg = str(info.value)
    assert msg.startswith(f"shared test data missing: {tmp_path / 'nowhere' / 'meshes'} not found")
    assert str(conftest.DEFAULT_SHARED_DATA) in msg and "$HANDHOLD_TEST_DATA" in msg
    assert "\n" not in msg


def test_missing_data_fails_under_ci(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HANDHOLD_TEST_DATA", str(tmp_path / "nowhere"))
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI=true: missing data is a failure"):
        conftest.require_shared_data("meshes")


def test_data_found_through_the_variable(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "meshes").mkdir()
    monkeypatch.setenv("HANDHOLD_TEST_DATA", str(tmp_path))
    assert conftest.require_shared_data("meshes") == tmp_path / "meshes"
