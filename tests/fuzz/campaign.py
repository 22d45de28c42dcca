"""The long fuzz run (``make fuzz``): generated inputs for every reader, each in a worker
process, until the time budget or the input count is reached; prints the goals table.

Goals (issue 10): per reader 10,000 inputs with 0 tracebacks, 0 aborts (a worker killed by
a signal: a Rust panic across the binding, a segfault, an allocation abort), 0 hangs (no
answer within ``--hang-seconds``), every refusal in under 2 s, and peak memory under 1 GB.
Every input that breaks a goal is written to ``--crashers`` (default
``tests/fuzz/crashers/READER/``; hangs and slow refusals as ``hang-*``), where
``tests/fuzz/test_fuzz.py`` replays it from then on (``hang-*`` in a subprocess with a
timeout). Commit the ones worth keeping; delete the rest.

Run: ``.venv/bin/python tests/fuzz/campaign.py --budget 1200`` (seconds, shared by the
readers); ``--inputs`` sets the per-reader count, ``--readers mesh xml`` a subset.
Exit code 1 when a goal is missed.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import os
import platform
import random
import resource
import sys
import tempfile
import time
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fuzzlib

#: Goals of issue 10.
GOAL_INPUTS = 10_000
GOAL_REFUSAL_S = 2.0
GOAL_PEAK_MB = 1024.0
#: A worker's address space is capped at this, so a runaway allocation fails (and is
#: counted) instead of taking the machine down.
WORKER_MEMORY_BYTES = 4 << 30


@dataclass
class Tally:
    inputs: int = 0
    accepted: int = 0
    refused: int = 0
    tracebacks: int = 0
    aborts: int = 0
    hangs: int = 0
    slow: int = 0
    max_refusal_s: float = 0.0
    peak_mb: float = 0.0
    examples: list[str] = field(default_factory=list)


def _worker(conn: Connection) -> None:
    resource.setrlimit(resource.RLIMIT_AS, (WORKER_MEMORY_BYTES, WORKER_MEMORY_BYTES))
    folder = Path(tempfile.mkdtemp(prefix="handhold-fuzz-"))
    while True:
        try:
            job = conn.recv()
        except EOFError:
            return
        if job is None:
            return
        reader, seed = job
        case = fuzzlib.GENERATORS[reader](random.Random(seed))
        t0 = time.perf_counter()
        try:
            outcome, message = fuzzlib.run_case(case, folder), ""
        except fuzzlib.TracebackError as exc:
            outcome, message = "traceback", str(exc)
        seconds = time.perf_counter() - t0
        peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        conn.send((outcome, seconds, peak_mb, message))


class _Pool:
    """Worker processes that each run one case at a time, replaced when they die or hang."""

    def __init__(self, n: int) -> None:
        self.ctx = multiprocessing.get_context("fork")
        self.workers: list[tuple[Any, Connection]] = [self._start() for _ in range(n)]

    def _start(self) -> tuple[Any, Connection]:
        parent, child = self.ctx.Pipe()
        proc = self.ctx.Process(target=_worker, args=(child,), daemon=True)
        proc.start()
        child.close()
        return proc, parent

    def replace(self, i: int) -> None:
        proc, conn = self.workers[i]
        if proc.is_alive():
            proc.kill()
        proc.join()
        conn.close()
        self.workers[i] = self._start()

    def close(self) -> None:
        for proc, conn in self.workers:
            with contextlib.suppress(OSError):
                conn.send(None)
            proc.join(timeout=2)
            if proc.is_alive():
                proc.kill()


def run_reader(
    pool: _Pool, reader: str, *, inputs: int, seconds: float, hang_s: float, crashers: Path,
    seed0: int,
) -> Tally:  # fmt: skip
    tally = Tally()
    busy: dict[int, tuple[int, float]] = {}  # worker -> (seed, start time)
    next_seed = seed0
    deadline = time.monotonic() + seconds

    def keep(seed: int, why: str) -> None:
        case = fuzzlib.GENERATORS[reader](random.Random(seed))
        path = fuzzlib.save_crasher(case, crashers, hang=why.startswith(("hang", "slow")))
        if len(tally.examples) < 5:
            tally.examples.append(f"{why} (seed {seed}) -> {path}")

    while True:
        for i, (_, conn) in enumerate(pool.workers):
            if i not in busy and next_seed - seed0 < inputs and time.monotonic() < deadline:
                conn.send((reader, next_seed))
                busy[i] = (next_seed, time.monotonic())
                next_seed += 1
        if not busy:
            return tally
        conns = {pool.workers[i][1]: i for i in busy}
        ready = wait(list(conns), timeout=0.5)
        for conn in ready:
            i = conns[conn]  # type: ignore[index]
            seed, _ = busy.pop(i)
            tally.inputs += 1
            try:
                outcome, secs, peak_mb, message = conn.recv()  # type: ignore[union-attr]
            except (EOFError, OSError):
                proc = pool.workers[i][0]
                proc.join(timeout=5)
                tally.aborts += 1
                keep(seed, f"abort: exit code {proc.exitcode}")
                pool.replace(i)
                continue
            tally.peak_mb = max(tally.peak_mb, peak_mb)
            if outcome == "traceback":
                tally.tracebacks += 1
                keep(seed, message[:160])
            elif outcome == "refused":
                tally.refused += 1
                tally.max_refusal_s = max(tally.max_refusal_s, secs)
                if secs > GOAL_REFUSAL_S:
                    tally.slow += 1
                    keep(seed, f"slow refusal: {secs:.1f} s")
            else:
                tally.accepted += 1
        now = time.monotonic()
        for i, (seed, start) in list(busy.items()):
            if now - start > hang_s:
                busy.pop(i)
                tally.inputs += 1
                tally.hangs += 1
                keep(seed, f"hang: no answer in {hang_s:g} s")
                pool.replace(i)


def _mark(ok: bool) -> str:
    return "ok" if ok else "MISSED"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=float, default=1200.0, help="seconds for the whole run")
    ap.add_argument("--inputs", type=int, default=GOAL_INPUTS, help="inputs per reader")
    ap.add_argument("--readers", nargs="+", choices=fuzzlib.READERS, default=fuzzlib.READERS)
    ap.add_argument("--hang-seconds", type=float, default=10.0)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--seed", type=int, default=0, help="first seed (cases are seeds + reader)")
    ap.add_argument("--crashers", type=Path, default=fuzzlib.CRASHERS)
    args = ap.parse_args(argv)

    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; {args.workers} workers, budget {args.budget:g} s, "
        f"{args.inputs} inputs per reader"
    )
    pool = _Pool(args.workers)
    tallies: dict[str, Tally] = {}
    t0 = time.monotonic()
    try:
        for k, reader in enumerate(args.readers):
            share = (args.budget - (time.monotonic() - t0)) / (len(args.readers) - k)
            tallies[reader] = run_reader(
                pool, reader, inputs=args.inputs, seconds=share, hang_s=args.hang_seconds,
                crashers=args.crashers, seed0=args.seed + 1_000_000 * k,
            )  # fmt: skip
    finally:
        pool.close()

    head = ("reader", "inputs", "accepted", "refused", "tracebacks", "aborts", "hangs",
            "max refusal s", "peak MB")  # fmt: skip
    rows = [head]
    met = True
    for reader, t in tallies.items():
        counts = (t.inputs, t.accepted, t.refused, t.tracebacks, t.aborts, t.hangs)
        rows.append((reader, *map(str, counts), f"{t.max_refusal_s:.3f}", f"{t.peak_mb:.0f}"))
        goals = (
            t.inputs >= args.inputs, t.tracebacks == 0, t.aborts == 0, t.hangs == 0,
            t.max_refusal_s < GOAL_REFUSAL_S, t.peak_mb < GOAL_PEAK_MB,
        )  # fmt: skip
        met &= all(goals)
        rows.append(("  goal", f"{_mark(goals[0])} >= {args.inputs}", "", "",
                     f"{_mark(goals[1])} 0", f"{_mark(goals[2])} 0", f"{_mark(goals[3])} 0",
                     f"{_mark(goals[4])} < 2", f"{_mark(goals[5])} < 1024"))  # fmt: skip
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
    for reader, t in tallies.items():
        for line in t.examples:
            print(f"{reader}: {line}")
    print(f"total {time.monotonic() - t0:.0f} s; goals {'met' if met else 'MISSED'}")
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
