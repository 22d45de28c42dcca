"""Shared fixtures, and where the real meshes are.

Test data policy: tests that need the shared meshes find them at ``../shared/data``
beside the checkout, or wherever ``$HANDHOLD_TEST_DATA`` points. When they are missing,
those tests are skipped with one line saying where to put them, except under
``CI=true``, where missing data fails the run (CI must never pass by skipping).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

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


#: The Khronos glTF validator that ``make test`` installs (npm), or ``$HANDHOLD_GLTF_VALIDATOR``.
GLTF_VALIDATOR = Path(
    os.environ.get(
        "HANDHOLD_GLTF_VALIDATOR", REPO / ".venv" / "node" / "node_modules" / "gltf-validator"
    )
)
_VALIDATE_JS = """
const fs = require('fs');
const validator = require(process.argv[1]);
validator.validateBytes(new Uint8Array(fs.readFileSync(process.argv[2])), {maxIssues: 100})
  .then(r => console.log(JSON.stringify(r.issues)))
  .catch(e => { console.error(String(e)); process.exit(2); });
"""


@pytest.fixture(scope="session")
def gltf_issues() -> Callable[[Path], dict[str, Any]]:
    """A function giving the Khronos validator's issues for a GLB (skipped, or failed
    under ``CI=true``, when node or the validator is missing)."""
    node = shutil.which("node")
    missing = None
    if node is None:
        missing = "node is not installed: glTF validation skipped"
    elif not GLTF_VALIDATOR.exists():
        missing = f"the glTF validator is not at {GLTF_VALIDATOR} (make test installs it)"
    if missing is not None:
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(missing)
        pytest.skip(missing)
    assert node is not None

    def issues(path: Path) -> dict[str, Any]:
        out = subprocess.run(
            [node, "-e", _VALIDATE_JS, str(GLTF_VALIDATOR), str(path)],
            capture_output=True,
            text=True,
            timeout=120,
            check=True,
        )
        result: dict[str, Any] = json.loads(out.stdout)
        return result

    return issues
