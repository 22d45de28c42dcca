"""Progress for long single calls: a line that appears only when the work takes longer
than a second, counting the seconds while a worker thread runs the call.

Used where the work is one call into the Rust core or trimesh with no steps of its own to
count (building the object field of a large mesh, reading a large mesh file). The call
runs in a thread; its result or exception is returned or raised unchanged.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from typing import TypeVar

__all__ = ["run_with_progress"]

T = TypeVar("T")

#: Seconds before the line appears: shorter work shows nothing.
DELAY_S = 1.0
#: How often the line is refreshed.
TICK_S = 0.25


def run_with_progress(fn: Callable[[], T], what: str, *, enabled: bool = True) -> T:
    """Run ``fn()``; when it takes over :data:`DELAY_S` and ``enabled``, show
    ``"{what}: N.N s"`` on stderr until it returns.

    Examples
    --------
    >>> run_with_progress(lambda: 6 * 7, "answering")
    42
    """
    if not enabled:
        return fn()
    box: dict[str, object] = {}

    def work() -> None:
        try:
            box["value"] = fn()
        except BaseException as exc:  # re-raised in the caller's thread
            box["error"] = exc

    worker = threading.Thread(target=work, daemon=True)
    t0 = time.perf_counter()
    worker.start()
    shown = False
    while worker.is_alive():
        worker.join(TICK_S)
        elapsed = time.perf_counter() - t0
        if worker.is_alive() and elapsed >= DELAY_S:
            sys.stderr.write(f"\r{what}: {elapsed:.1f} s")
            sys.stderr.flush()
            shown = True
    if shown:
        sys.stderr.write(f"\r{what}: done in {time.perf_counter() - t0:.1f} s\n")
        sys.stderr.flush()
    if "error" in box:
        raise box["error"]  # type: ignore[misc]
    return box["value"]  # type: ignore[return-value]
