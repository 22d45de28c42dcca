"""Shared fixtures: where the real meshes are (``../shared/data``, never copied here)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

# CI replays the same examples every run (a failure there is reproducible); local runs
# keep exploring new ones.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

REPO = Path(__file__).resolve().parent.parent
SHARED_DATA = (REPO / ".." / "shared" / "data").resolve()


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The shared test meshes; a clear failure (not a skip) when they are missing."""
    if not (SHARED_DATA / "meshes").is_dir():
        pytest.fail(f"shared test data not found: expected it at {SHARED_DATA}")
    return SHARED_DATA
