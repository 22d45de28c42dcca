"""Finding the system programs the end-to-end tests drive (Debian's chromium, blender)."""

from __future__ import annotations

import os
import shutil

import pytest


def system_tool(*names: str, why: str) -> str:
    """The path of the first of ``names`` on PATH; skip the test without it (fail it when
    CI=true, where `make test` installs it). ``why`` says what installs it."""
    for name in names:
        path = shutil.which(name)
        if path is not None:
            return path
    msg = f"{names[0]} not found: {why}"
    if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
        pytest.fail(msg + f" (CI=true: the tests that need {names[0]} must run)")
    pytest.skip(msg)
