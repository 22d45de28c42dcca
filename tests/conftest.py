"""Shared fixtures, and where the real meshes are.

Test data policy: tests that need the shared meshes find them at ``../shared/data``
beside the checkout, or wherever ``$HANDHOLD_TEST_DATA`` points. When they are missing,
those tests are skipped with one line saying where to put them, except under
``CI=true``, where missing data fails the run (CI must never pass by skipping).
"""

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
#: Where the shared meshes are looked for when ``$HANDHOLD_TEST_DATA`` is not set.
DEFAULT_SHARED_DATA = (REPO / ".." / "shared" / "data").resolve()


def shared_data_dir() -> Path:
    """The shared test data folder (``$HANDHOLD_TEST_DATA``, else ``../shared/data``)."""
    env = os.environ.get("HANDHOLD_TEST_DATA")
    return Path(env).resolve() if env else DEFAULT_SHARED_DATA


def require_shared_data(*parts: str) -> Path:
    """The path ``parts`` inside the shared test data; skip the test (fail under
    ``CI=true``) with one line saying where to put the data when it is missing."""
    root = shared_data_dir()
    path = root.joinpath(*parts)
    if not path.exists():
        msg = (
            f"shared test data missing: {path} not found; put the shared meshes at "
            f"{DEFAULT_SHARED_DATA} or point $HANDHOLD_TEST_DATA at them"
        )
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(msg + " (CI=true: missing data is a failure)")
        pytest.skip(msg)
    return path


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The shared test meshes (see the module docstring for the policy)."""
    return require_shared_data("meshes").parent
