"""Task functions for the batch tests that kill their worker, importable by the worker
processes (the tests put this folder on ``PYTHONPATH``)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from handhold.batch import Task, process


def die_on_crash_files(task: Task) -> dict[str, Any]:
    """Kill the worker process on every file named ``crash*``; analyse the others."""
    if Path(task.path).name.startswith("crash"):
        os._exit(3)
    return process(task)


def die_once_on_flaky_files(task: Task) -> dict[str, Any]:
    """Kill the worker the first time a ``flaky*`` file is run (a marker file beside it
    remembers), analyse it the second time."""
    path = Path(task.path)
    if path.name.startswith("flaky"):
        marker = path.with_suffix(".died")
        if not marker.exists():
            marker.write_text("died once")
            os._exit(3)
    return process(task)
