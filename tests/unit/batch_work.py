"""Task functions for the batch tests that kill or hang their worker, importable by the worker
processes (the tests put this folder on ``PYTHONPATH``)."""

from __future__ import annotations

import os
import time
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


def hang_on_hang_files(task: Task) -> dict[str, Any]:
    """Hang (as an analysis stuck in a loop would) on every file named ``hang*``, after
    writing the worker's process id beside it; analyse the others. After ten minutes it
    gives up and analyses the file (a test that expected it stopped then fails, not hangs).
    """
    path = Path(task.path)
    if path.name.startswith("hang"):
        path.with_suffix(".pid").write_text(str(os.getpid()))
        end = time.monotonic() + 600
        while time.monotonic() < end:
            time.sleep(0.5)
    return process(task)
