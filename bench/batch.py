"""Throughput of ``handhold batch``: meshes per minute with 1 and 2 local Dask workers,
against the same work in a plain loop, and the scheduler's overhead per file.

Meshes: every PSB model in ``../shared/data/psb/off`` and the shared meshes (the open
teapot fails fast, as in a real library). Each task does what ``handhold batch`` does per
mesh: read, check, analyse at the default radii, write the analysis JSON, a copy of the
mesh and an 800 x 600 picture (no ``--suggest-regions``).

Runs, each in a fresh process and into a fresh output folder, ``--repeat`` times:

- ``loop``: one Python process calling :func:`handhold.batch.process` on each task in
  turn: the same work without any scheduler (what a script would do);
- ``loop x2``: two such processes at once, each on half the files (split by size): what
  this machine gives two processes with no scheduler at all, the ceiling of any 2-worker
  run here (two busy cores run each task slower than one busy core does);
- ``dask 1`` and ``dask 2``: ``run_batch`` on a local cluster of 1 and 2 worker processes
  (cluster start, worker imports, report writing and shutdown included).

For the dask runs, every thread's CPU time is taken as the last task ends (before the
cluster closes): the client's main thread (hashing, records, report), its event loop
thread (the scheduler, the nannies and the client's messages: all in the client process),
each worker's event loop (Dask's worker: heartbeats, messages) and its task and Rust
threads. So the cluster's own CPU per file and the tasks' split over the workers are
printed as CPU seconds, which other load on the machine changes little, with the least
wall time they allow on two idle cores. Also printed: the bytes of a task and of its
record over the wire, and each worker's peak memory.

Every run uses one Rust thread per process (``RAYON_NUM_THREADS=1``), so 2 workers can
only be faster by running two meshes at once; ``dask 1 (default)`` is what ``handhold
batch --workers 1`` does by default (its one worker gets both cores' Rust threads).

Overhead per file = (dask 1 wall - loop wall) / files, and the same in CPU seconds of
every process of the run. The scheduler's own overhead per file is measured on 200 empty
files (tasks that fail at once at a stat): run_batch's wall time less the cluster's start
and less the same tasks in a plain loop, over the files.
The machine is shared with other engineers' builds and tests while this runs: figures
are medians over the repeats, and the load average is printed with them.

Run: ``.venv/bin/python bench/batch.py [--repeat 3] [--psb N]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _peers

SHARED = Path(__file__).resolve().parent.parent / ".." / "shared" / "data"
#: Goals of issue 14.
GOAL_SPEEDUP = 1.8
GOAL_OVERHEAD_S = 0.050

_LOOP = r"""
import json, sys, time
t0 = time.perf_counter()
from pathlib import Path
from handhold.batch import BatchParams, make_task, process
paths, out = [Path(p) for p in json.loads(sys.argv[1])], Path(sys.argv[2])
tasks = [make_task(p, str(p), out, BatchParams()) for p in paths]
busy = analysed = task_cpu = 0.0
for t in tasks:
    s = time.perf_counter()
    rec = process(t)
    busy += time.perf_counter() - s
    analysed += rec["seconds"].get("analyse", 0.0)
    task_cpu += rec["seconds"]["cpu"]
print(json.dumps({"wall": time.perf_counter() - t0, "busy": busy, "analyse": analysed,
                  "task_cpu": task_cpu}))
"""

_DASK = r"""
import json, os, pickle, statistics, sys, threading, time
t0 = time.perf_counter()
from pathlib import Path
import psutil
from handhold import batch
workers = int(sys.argv[3])


def threads():
    # this process's threads: CPU seconds by Python thread name (native ones by id)
    names = {t.native_id: t.name for t in threading.enumerate()}
    me = psutil.Process()
    return me.pid, {names.get(t.id, f"native {t.id}"): t.user_time + t.system_time
                    for t in me.threads()}


def peak_rss():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    return 0


snap = {}
run_dask = batch._run_dask


def measured(client, *args):
    # the batch's own stream, then (before the cluster closes) every thread's CPU time
    yield from run_dask(client, *args)
    snap["client"] = threads()[1]
    snap["workers"] = {str(pid): cpu for pid, cpu in client.run(threads).values()}
    snap["peak_rss"] = list(client.run(peak_rss).values())


local_cluster = batch._local_cluster


def timed(*args):
    # the cluster's start, inside the run
    s = time.perf_counter()
    out = local_cluster(*args)
    snap["start"] = time.perf_counter() - s
    return out


batch._run_dask, batch._local_cluster = measured, timed
if __name__ == "__main__":
    s = time.perf_counter()
    res = batch.run_batch(json.loads(sys.argv[1]), sys.argv[2], workers=workers,
                          progress=False, engine="dask")
    wall = time.perf_counter() - s
    busy = sum(r["seconds"]["total"] for r in res.rows)
    tasks = [batch.make_task(Path(r["input"]), r["input"], Path(sys.argv[2]),
                             batch.BatchParams()) for r in res.rows]
    print(json.dumps({"wall": wall, "busy": busy, "start": snap["start"], "ok": res.done,
                      "failed": res.failed, "snap": snap,
                      "task_bytes": [len(pickle.dumps(t)) for t in tasks],
                      "record_bytes": [len(pickle.dumps(r)) for r in res.rows]}))
"""


def _run(code: str, args: list[str], threads: int | None) -> dict[str, Any]:
    """Run ``code`` in a fresh interpreter; its JSON line, plus ``cpu``: the CPU seconds
    of it and every process it started (the cluster's too: each is waited for)."""
    return _run_side_by_side(code, [args], threads)[0]


def _run_side_by_side(
    code: str, argv: list[list[str]], threads: int | None
) -> list[dict[str, Any]]:
    """Run ``code`` once per argument list, all at the same time, each in a fresh
    interpreter; their JSON lines, the first with ``cpu``: the CPU seconds of them all."""
    env = dict(os.environ)
    env.pop("RAYON_NUM_THREADS", None)
    if threads is not None:
        env["RAYON_NUM_THREADS"] = str(threads)
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as f:
        f.write(code)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    try:
        procs = [subprocess.Popen([sys.executable, f.name, *args], env=env,
                                  stdout=subprocess.PIPE, text=True) for args in argv]  # fmt: skip
        outs = [p.communicate()[0] for p in procs]
        if any(p.returncode for p in procs):
            raise RuntimeError(f"a run failed: exit {[p.returncode for p in procs]}")
    finally:
        os.unlink(f.name)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    results: list[dict[str, Any]] = [json.loads(o.strip().splitlines()[-1]) for o in outs]
    results[0]["cpu"] = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return results


def two_loops(paths: list[str], out: str) -> dict[str, Any]:
    """The plain loop in two processes at once, each on half the files (split by size,
    the larger first to the lighter half): what the machine gives two processes with no
    scheduler at all, the ceiling of any 2-worker run here."""
    halves: list[list[str]] = [[], []]
    weight = [0, 0]
    for p in sorted(paths, key=lambda q: os.stat(q).st_size, reverse=True):
        i = weight.index(min(weight))
        halves[i].append(p)
        weight[i] += os.stat(p).st_size
    a, b = _run_side_by_side(
        _LOOP, [[json.dumps(h), str(Path(out) / str(i))] for i, h in enumerate(halves)], 1
    )
    return {"wall": max(a["wall"], b["wall"]), "cpu": a["cpu"], "halves": [a["wall"], b["wall"]],
            "task_cpu": a["task_cpu"] + b["task_cpu"]}  # fmt: skip


_EMPTY = r"""
import json, sys, time
from pathlib import Path
from handhold import batch
if __name__ == "__main__":
    files, out, workers = sys.argv[1], sys.argv[2], int(sys.argv[3])
    s = time.perf_counter()
    cluster, client = batch._local_cluster(workers, "auto")
    start = time.perf_counter() - s
    s = time.perf_counter()
    res = batch.run_batch([files], out, workers=workers, progress=False, engine="dask")
    wall = time.perf_counter() - s
    n = len(res.rows)
    client.close()
    cluster.close()
    # the same tasks in a loop, no scheduler
    tasks = [batch.make_task(Path(r["input"]), r["input"], Path(out) / "loop",
                             batch.BatchParams()) for r in res.rows]
    s = time.perf_counter()
    for t in tasks:
        batch.process(t)
    loop = time.perf_counter() - s
    print(json.dumps({"wall": wall, "start": start, "n": n, "loop": loop}))
"""


_IDLE = r"""
import json, sys, time
import psutil
from handhold import batch
if __name__ == "__main__":
    if sys.argv[2] == "dask-defaults":  # all but what the batch's rules need
        batch.LOCAL_DASK_CONFIG = {k: v for k, v in batch.LOCAL_DASK_CONFIG.items()
                                   if "allowed-failures" in k or "worker-saturation" in k}
    cluster, client = batch._local_cluster(2, "auto")
    procs = [psutil.Process(), *psutil.Process().children(recursive=True)]
    def cpu():
        return sum(p.cpu_times().user + p.cpu_times().system for p in procs)
    time.sleep(3)
    c0, t0 = cpu(), time.perf_counter()
    time.sleep(float(sys.argv[1]))
    print(json.dumps({"share": (cpu() - c0) / (time.perf_counter() - t0),
                      "processes": len(procs)}))
    client.close()
    cluster.close()
"""


def idle_cluster_cpu(seconds: float = 20.0) -> float:
    """The share of a core a local cluster of two workers uses while it waits (heartbeats,
    the memory monitor): CPU that grows with the run's wall time, not with its files; with
    the batch's settings (``LOCAL_DASK_CONFIG``) and with Dask's defaults."""
    shares = {}
    for which in ("batch", "dask-defaults"):
        r = _run(_IDLE, [str(seconds), which], 1)
        shares[which] = r["share"]
        print(f"an idle local cluster of 2 workers ({r['processes']:.0f} processes, "
              f"{'the batch settings' if which == 'batch' else 'Dask defaults'}) uses "
              f"{100 * r['share']:.1f}% of a core (over {seconds:.0f} s, load "
              f"{os.getloadavg()[0]:.1f})")  # fmt: skip
    return shares["batch"]


def scheduler_overhead(n: int, repeat: int) -> None:
    """Per-file cost of the batch machinery alone: ``n`` empty files, each a task that
    fails at once (a stat), through ``run_batch`` on a local cluster of 1 worker: client
    hashing, submit, the scheduler's round trip, the record and the report."""
    with tempfile.TemporaryDirectory() as d:
        lib = Path(d) / "empty"
        lib.mkdir()
        for i in range(n):
            (lib / f"e{i:04d}.obj").write_bytes(b"")
        rows = []
        for _ in range(repeat):
            with tempfile.TemporaryDirectory() as out:
                r = _run(_EMPTY, [str(lib), out, "1"], 1)
            r["load"] = os.getloadavg()[0]
            rows.append(r)
            print(f"  {n} empty files: run_batch {r['wall']:.2f} s (cluster start "
                  f"{r['start']:.2f} s measured apart), plain loop {r['loop']:.3f} s, load "
                  f"{r['load']:.1f}", flush=True)  # fmt: skip
    per = statistics.median((r["wall"] - r["start"] - r["loop"]) / n for r in rows)
    print(f"scheduler overhead per file (median of {repeat}; run_batch wall - cluster start - "
          f"the same tasks in a loop, over {n} files): {1e3 * per:.1f} ms (goal < "
          f"{1e3 * GOAL_OVERHEAD_S:.0f} ms): {'met' if per < GOAL_OVERHEAD_S else 'NOT met'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--psb", type=int, help="only the first N PSB models by id (default all)")
    ap.add_argument("--overhead-files", type=int, default=200)
    ap.add_argument("--overhead-only", action="store_true", help="only the empty-file runs")
    args = ap.parse_args()
    if args.overhead_only:
        print(f"machine: {_peers.machine_description()}")
        scheduler_overhead(args.overhead_files, args.repeat)
        return
    meshes = sorted((SHARED / "psb" / "off").glob("*.off"), key=lambda p: int(p.stem))
    meshes = meshes[: args.psb] if args.psb else meshes
    meshes += sorted((SHARED / "meshes").iterdir())
    files = json.dumps([str(p.resolve()) for p in meshes])
    n = len(meshes)
    print(f"machine: {_peers.machine_description()}")
    print(f"{n} meshes ({sum(1 for p in meshes if p.suffix == '.off')} PSB), "
          f"{args.repeat} repeats, load average at start {os.getloadavg()[0]:.1f}")  # fmt: skip
    runs: dict[str, list[dict[str, Any]]] = {}
    plan = [
        ("loop", _LOOP, ["loop"], 1),
        ("dask 1", _DASK, ["1"], 1),
        ("dask 2", _DASK, ["2"], 1),
        ("dask 1 (default)", _DASK, ["1"], None),
    ]
    plan.insert(1, ("loop x2", "", [], 1))
    for rep in range(args.repeat):
        for name, code, extra, threads in plan:
            with tempfile.TemporaryDirectory() as out:
                if name == "loop x2":
                    r = two_loops(json.loads(files), out)
                else:
                    r = _run(code, [files, out, *extra], threads)
            r["load"] = os.getloadavg()[0]
            runs.setdefault(name, []).append(r)
            print(f"  repeat {rep + 1} {name:17s} {r['wall']:7.1f} s wall {r['cpu']:7.1f} s CPU"
                  f"  (load {r['load']:.1f})", flush=True)  # fmt: skip

    def med(name: str, key: str) -> float:
        return statistics.median(r[key] for r in runs[name])

    print()
    print(f"{'run':18s} {'wall s':>8s} {'meshes/min':>11s} {'vs loop':>8s} {'CPU s':>8s} "
          f"{'load':>5s}")  # fmt: skip
    for name, *_ in plan:
        wall = med(name, "wall")
        print(f"{name:18s} {wall:8.1f} {60 * n / wall:11.1f} {med('loop', 'wall') / wall:8.2f}"
              f" {med(name, 'cpu'):8.1f} {med(name, 'load'):5.1f}")  # fmt: skip
    speedup = statistics.median(
        a["wall"] / b["wall"] for a, b in zip(runs["dask 1"], runs["dask 2"], strict=True)
    )
    overhead = (med("dask 1", "wall") - med("loop", "wall")) / n
    print()
    print(f"2 workers / 1 worker: {speedup:.2f}x (goal >= {GOAL_SPEEDUP}x): "
          f"{'met' if speedup >= GOAL_SPEEDUP else 'NOT met'}")  # fmt: skip
    ceiling = statistics.median(
        a["wall"] / b["wall"] for a, b in zip(runs["loop"], runs["loop x2"], strict=True)
    )
    print(f"the machine's own ceiling, two plain loops at once / one: {ceiling:.2f}x (halves "
          f"{' and '.join(f'{w:.1f}' for w in runs['loop x2'][0]['halves'])} s; their tasks' "
          f"CPU {med('loop x2', 'task_cpu'):.1f} s against one loop's "
          f"{med('loop', 'task_cpu'):.1f} s: two busy cores make each slower)")  # fmt: skip
    cpu_overhead = (med("dask 1", "cpu") - med("loop", "cpu")) / n
    print(f"overhead vs the plain loop: {1e3 * overhead:.0f} ms per file of wall time "
          f"(cluster start {med('dask 1', 'start'):.1f} s included), {1e3 * cpu_overhead:.0f} "
          "ms per file of CPU time (every process of the run: the load of other work on the "
          "machine does not change it)")
    scheduler_overhead(args.overhead_files, args.repeat)
    idle = idle_cluster_cpu()
    print(f"  of which waiting: {idle * med('dask 1', 'wall'):.0f} s of the dask 1 run's CPU "
          f"({1e3 * idle * med('dask 1', 'wall') / n:.0f} ms per file at this run's wall time)")
    print(f"analysis is {med('loop', 'analyse') / med('loop', 'busy'):.0%} of a task's time "
          "(the rest: reading, the picture, the JSON, the mesh copy)")
    cpu_breakdown(runs, n, med("loop", "cpu"))
    wire(runs["dask 2"][0])


def _split(r: dict[str, Any]) -> dict[str, Any]:
    """A dask run's CPU seconds by who spent them, from every thread's CPU time taken as
    its tasks ended (before the cluster closed) and the run's total."""
    client = r["snap"]["client"]
    main = client.get("MainThread", 0.0)
    loop = client.get("IO loop", 0.0)
    task, wloop, wother = [], [], 0.0
    for threads in r["snap"]["workers"].values():
        task.append(sum(c for name, c in threads.items()
                        if "Dask-Default-Threads" in name or name.startswith("native")))
        wloop.append(threads.get("MainThread", 0.0))
        wother += sum(threads.values()) - task[-1] - wloop[-1]
    seen = sum(client.values()) + sum(task) + sum(wloop) + wother
    return {
        "client main thread (hashing, records, report)": main,
        "client event loop (scheduler, nannies, client)": loop,
        "worker event loops (Dask's worker)": sum(wloop),
        "other threads": sum(client.values()) - main - loop + wother,
        "start, imports, shutdown (the rest)": r["cpu"] - seen,
        "tasks (task threads + Rust threads)": sum(task),
        "_task": task,
        "_worker": [t + w for t, w in zip(task, wloop, strict=True)],
        "_all": r["cpu"],
    }


def cpu_breakdown(runs: dict[str, list[dict[str, Any]]], n: int, loop_cpu: float) -> None:
    """Where each dask run's CPU went, per file: figures the machine's load does not
    change (unlike wall times), and what they mean for the wall time on two idle cores."""
    names = ["dask 1", "dask 2"]
    parts = {k: [_split(r) for r in runs[k]] for k in names}

    def med(k: str, key: str) -> float:
        return statistics.median(p[key] for p in parts[k])

    print()
    print(f"CPU of the dask runs by who spent it (median of the repeats; ms per file, {n} files):")
    print(f"{'':50s} {'dask 1':>8s} {'dask 2':>8s}")
    own = dict.fromkeys(names, 0.0)
    for row in (k for k in parts["dask 1"][0] if not k.startswith("_")):
        vals = {k: med(k, row) for k in names}
        if not row.startswith("tasks"):
            for k in names:
                own[k] += vals[k]
        print(f"{row:50s} " + " ".join(f"{1e3 * vals[k] / n:8.0f}" for k in names))
    print(f"{'= the cluster own CPU (all but the tasks)':50s} "
          + " ".join(f"{1e3 * own[k] / n:8.0f}" for k in names))  # fmt: skip
    print(f"{'the same tasks in the plain loop (all its CPU)':50s} {1e3 * loop_cpu / n:8.0f}")
    for k in names:
        busiest = statistics.median(max(p["_task"]) for p in parts[k])
        total = med(k, "tasks (task threads + Rust threads)")
        print(f"{k}: tasks {total:.1f} s CPU ({total - loop_cpu:+.1f} s on the plain loop's "
              f"{loop_cpu:.1f} s: each worker's first imports and calls, and with 2 two processes "
              f"sharing caches and memory); busiest worker {busiest:.1f} s: split "
              f"{total / busiest:.2f}x")  # fmt: skip
    # On two idle cores a run takes at least its busiest worker's CPU and half of all its
    # CPU, after the cluster's start (wall, measured apart).
    bound = {}
    for k in names:
        busiest = statistics.median(max(p["_worker"]) for p in parts[k])
        half = med(k, "_all") / 2
        bound[k] = statistics.median(r["start"] for r in runs[k]) + max(busiest, half)
        print(f"{k} on 2 idle cores: at least {bound[k]:.1f} s (start + max(busiest worker "
              f"{busiest:.1f} s, all CPU / 2 = {half:.1f} s))")  # fmt: skip
    bare = bound["dask 2"] - own["dask 2"] / 2
    print(f"2 workers / 1 worker on idle cores, from CPU: at most "
          f"{bound['dask 1'] / bound['dask 2']:.2f}x (goal {GOAL_SPEEDUP}x; without the "
          f"cluster's own CPU: {bound['dask 1'] / bare:.2f}x)")  # fmt: skip


def wire(r: dict[str, Any]) -> None:
    """What goes over the wire per task, and what a worker holds (for bench/README)."""
    t, rec = r["task_bytes"], r["record_bytes"]
    print(f"over the wire per task: {statistics.median(t):.0f} B sent (max {max(t)}), its "
          f"record back {statistics.median(rec) / 1e3:.1f} kB (max {max(rec) / 1e3:.1f} kB), "
          "pickled")  # fmt: skip
    print("peak memory (VmHWM) of each worker of the dask 2 run: "
          + ", ".join(f"{b / 2**20:.0f} MiB" for b in r["snap"]["peak_rss"]))


if __name__ == "__main__":
    main()
