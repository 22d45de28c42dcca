"""Many meshes at once: ``handhold batch`` on a Dask cluster, local by default.

Each mesh is one independent task: its path and the parameters go to a worker, which
reads, checks and analyses the mesh and writes that mesh's outputs into its own folder
of the output folder; a small record (counts, tubes by kind, suggested regions, the
error) comes back. Nothing is shared between tasks, so the same code runs on a local
cluster of worker processes (:class:`distributed.LocalCluster`, the default) or on a
running cluster given by its scheduler's address. Without ``distributed`` installed, the
tasks run in a :class:`concurrent.futures.ProcessPoolExecutor` of the machine's cores.

Outputs of one input ``lib/mug.obj`` go to ``OUT/mug-<key>/``: ``mug.obj`` (a copy, so
the folder is self-contained and ``handhold grasp`` finds the analysis's mesh inside it),
``mug.analysis.json``, ``mug.png`` and, with ``suggest_regions``, ``mug.xml`` (a smart
object). ``<key>`` is the start of a hash of the file's content and of every parameter
that changes the outputs (unit, up axis, hand, Plumber's and the grasp's defaults,
Handhold's version), so a changed file or another option set never reuses old results.
Every file is written atomically (:mod:`handhold._io`); ``record.json`` is written last,
by the client, and marks the folder done: with ``resume`` a folder whose record has the
same key is skipped, so an interrupted run loses nothing but the meshes in flight.

One bad mesh never stops the batch: its error (the message ``handhold check`` gives) is
recorded and the rest go on. A worker that dies (killed, out of memory, a crash in native
code) is retried once on another worker, then the file is marked failed; on a local
cluster the scheduler's ``allowed-failures`` is set to :data:`WORKER_RETRIES` for that
(a remote scheduler keeps its own setting: start it with
``DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES=1`` for the same rule). A mesh whose
analysis hangs does not hold its worker: a task still running ``timeout`` seconds
(:data:`DEFAULT_TIMEOUT_S`, ``--timeout``) after it was handed to a worker is stopped, its
worker restarted (by its Dask nanny; in the process pool, killed and the pool started
again) and the file marked failed ("analysis took longer than N s"); ``--resume`` with a
larger timeout runs it again.

The run ends with ``OUT/index.html`` (one sortable row per input: thumbnail, tubes by
kind, suggested regions, failures with their reasons) and ``OUT/summary.csv``.

On a cluster: the workers must see the input and output paths (a shared file system);
what goes over the wire is a task of about 500 bytes (paths, key, parameters) and a
record of about a kilobyte back, never a mesh or an output. A task holds one mesh, its
analysis and picture (a 388k-face mesh: about 225 MB over a worker's 180 MB) and, with
``suggest_regions``, its distance field (at most 128 MB, twice that while built) in
memory, and nothing stays on the worker after it. Each worker should run one task at a
time (``--nthreads 1``) with the Rust core's threads set by ``RAYON_NUM_THREADS`` (the
local cluster gives each worker ``cores // workers``). Figures: ``bench/README.md``.
"""

from __future__ import annotations

import contextlib
import csv
import glob
import hashlib
import html
import io
import json
import logging
import os
import re
import socket
import sys
import time
import traceback
import warnings
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal
from urllib.parse import quote

if TYPE_CHECKING:
    from handhold.kinds import TubeKind

__all__ = [
    "DEFAULT_TIMEOUT_S",
    "GRASPABLE_KINDS",
    "MIN_REALISM_SCORE",
    "RECORD_NAME",
    "WORKER_RETRIES",
    "BatchParams",
    "BatchResult",
    "Task",
    "expand_inputs",
    "process",
    "run_batch",
]

#: The record of a finished task, written last in its folder: the folder's done mark.
RECORD_NAME = "record.json"
RECORD_FORMAT = "handhold.batch.record"
RECORD_VERSION = 1
#: Hex digits of the key in a result folder's name (48 bits: no clash in any library).
KEY_DIGITS = 12
#: Times a task whose worker died is run again before the file is marked failed.
WORKER_RETRIES = 1
#: Tube kinds a hand wraps (convex); tunnels and wells are holes.
GRASPABLE_KINDS = ("handle", "protrusion")
#: A suggested region must be at least this many finger breadths (a quarter of the hand
#: breadth each) long: a shorter one cannot take even a one-finger hook.
MIN_REGION_FINGERS = 1
#: A grasp is suggested only when its realism score (:class:`handhold.grasp.RealismScore`,
#: 0 to 1) reaches this. Measured with the default parameters and a p50-male hand on the
#: whole object: the demo mug's handle 0.56 (a one-finger hook, the middle finger at 0.68 of
#: its winding ceiling), PSB cups 21-24 scaled to 10 cm 0.61-0.79 (hooks of three fingers,
#: a pinch); under 0.5 less than half of what the score weighs is met.
MIN_REALISM_SCORE = 0.5
#: The picture of each analysis (also the report's thumbnail, shown at 200 px wide).
PICTURE_SIZE = (800, 600)
#: How long connecting to a remote scheduler may take.
CONNECT_TIMEOUT_S = 10
#: The default of ``--timeout``: a task still running this many seconds after it was
#: handed to a worker is stopped, its worker restarted and the file marked failed. The
#: analysis of a mesh of a million faces, its picture and its grasps take a few minutes
#: at most on one core; ten minutes leaves room for a slow machine, and a mesh that hangs
#: costs ten minutes of one worker, not the batch.
DEFAULT_TIMEOUT_S = 600.0

Status = Literal["ok", "failed", "not run"]


# ---- parameters and tasks ----------------------------------------------------------------


@dataclass(frozen=True)
class BatchParams:
    """What every task of a batch is run with.

    Attributes
    ----------
    unit : {'m', 'cm', 'mm', 'in'} or None
        The unit of the mesh files' numbers (None: metres).
    up : {'+Y', '+Z'}
        The mesh files' up axis.
    suggest_regions : bool
        Also write a smart object with a grasp region on every tube the hand can hold,
        each with the default parameter set that gave a successful, realistic grasp.
    hand : str
        A preset of :data:`handhold.hand.PRESETS` (the hand the grasps are tried with).
    side : {'right', 'left'}
    follow_symlinks : bool
        Outputs that are symbolic links are written through (``--follow-symlinks``);
        not part of the key.
    """

    unit: str | None = None
    up: str = "+Y"
    suggest_regions: bool = False
    hand: str = "p50-male"
    side: Literal["right", "left"] = "right"
    follow_symlinks: bool = False

    def __post_init__(self) -> None:
        from handhold.hand import PRESETS
        from handhold.mesh import UNIT_SCALE_M, UP_AXES

        if self.unit is not None and self.unit not in UNIT_SCALE_M:
            raise ValueError(f"unknown unit {self.unit!r}; use one of {', '.join(UNIT_SCALE_M)}")
        if self.up not in UP_AXES:
            raise ValueError(f"unknown up axis {self.up!r}; use one of {', '.join(UP_AXES)}")
        if self.hand not in PRESETS:
            raise ValueError(f"unknown hand preset {self.hand!r}; use one of {', '.join(PRESETS)}")
        if self.side not in ("right", "left"):
            raise ValueError(f"unknown hand side {self.side!r}; use right or left")

    def fingerprint(self) -> dict[str, Any]:
        """Everything that changes a task's outputs, for its key."""
        from handhold import __version__
        from handhold.grasp import GraspParams
        from handhold.shape import DEFAULT_RELATIVE_RADII, PlumberParams

        out: dict[str, Any] = {
            "record": RECORD_VERSION,
            "handhold": __version__,
            "unit": self.unit,
            "up": self.up,
            "plumber": asdict(PlumberParams()),
            "radii": list(DEFAULT_RELATIVE_RADII),
            "picture": list(PICTURE_SIZE),
        }
        if self.suggest_regions:
            out["suggest"] = {
                "hand": self.hand,
                "side": self.side,
                "grasp": repr(GraspParams()),
                "min_score": MIN_REALISM_SCORE,
                "min_fingers": MIN_REGION_FINGERS,
            }
        return out


@dataclass(frozen=True)
class Task:
    """One mesh of a batch, as sent to a worker.

    Attributes
    ----------
    path : str
        The mesh file (absolute, so a worker in another folder finds it).
    shown : str
        The path as the user gave it (messages and the report).
    folder : str
        The absolute folder its outputs go to.
    stem : str
        The file name stem its outputs are named after.
    key : str
        Hash of the content and the parameters (hex).
    sha256 : str or None
        The file's content hash; None when it could not be read (the worker says why).
    params : BatchParams
    """

    path: str
    shown: str
    folder: str
    stem: str
    key: str
    sha256: str | None
    params: BatchParams


def _safe_stem(path: Path) -> str:
    """A file-system-safe stem: ``my mug (2).obj`` -> ``my_mug__2_``."""
    return re.sub(r"[^A-Za-z0-9._-]", "_", path.stem).lstrip(".")[:60] or "mesh"


def _sha256(path: Path) -> str | None:
    """The content hash of a regular file, or None (missing, unreadable, a pipe...)."""
    try:
        if not path.is_file():
            return None
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
        return h.hexdigest()
    except OSError:
        return None


def make_task(path: Path, shown: str, out_dir: Path, params: BatchParams) -> Task:
    """The task of one input: its key and output folder."""
    digest = _sha256(path)
    what = {"mesh": digest or f"unreadable:{path.resolve()}", "params": params.fingerprint()}
    key = hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()
    stem = _safe_stem(path)
    folder = out_dir.resolve() / f"{stem}-{key[:KEY_DIGITS]}"
    return Task(str(path.resolve()), shown, str(folder), stem, key, digest, params)


def expand_inputs(
    inputs: Sequence[str | os.PathLike[str]], *, exclude: Path | None = None
) -> tuple[list[tuple[str, Path]], list[str]]:
    """The mesh files named by ``inputs`` (files, folders walked for every supported
    format, globs), in the order given, each folder's and glob's sorted, without repeats.

    A file named explicitly is kept whatever it is (the task then says what is wrong
    with it); a folder contributes only files with a supported ending, not hidden ones,
    and nothing under ``exclude`` (the output folder).

    Returns
    -------
    files : list of (shown, path)
    notes : list of str
        One line per folder or glob that gave no mesh.
    """
    from handhold.mesh import SUPPORTED_SUFFIXES

    skip = exclude.resolve() if exclude is not None else None
    seen: set[Path] = set()
    files: list[tuple[str, Path]] = []
    notes: list[str] = []

    def add(shown: str, p: Path) -> None:
        real = p.resolve()
        if real not in seen:
            seen.add(real)
            files.append((shown, p))

    def meshes_in(folder: Path) -> list[Path]:
        found = []
        for root, dirs, names in os.walk(folder):
            here = Path(root)
            dirs[:] = sorted(
                d for d in dirs
                if not d.startswith(".") and (skip is None or (here / d).resolve() != skip)
            )  # fmt: skip
            found += [
                here / n
                for n in sorted(names)
                if not n.startswith(".") and Path(n).suffix.lower() in SUPPORTED_SUFFIXES
            ]
        return found

    for item in inputs:
        text = os.fspath(item)
        p = Path(text)
        if p.is_dir():
            got = meshes_in(p)
            if not got:
                notes.append(f"{text}: no mesh file ({', '.join(SUPPORTED_SUFFIXES)}) in it")
            for f in got:
                add(str(f), f)
        elif p.exists() or p.is_symlink() or not glob.has_magic(text):
            add(text, p)
        else:
            got = [Path(g) for g in sorted(glob.glob(text, recursive=True))]
            got = [g for g in got if g.is_file() and g.suffix.lower() in SUPPORTED_SUFFIXES]
            if not got:
                notes.append(f"{text}: the pattern matches no mesh file")
            for f in got:
                add(str(f), f)
    return files, notes


# ---- the work of one task (runs on a worker) -----------------------------------------------


def _base_record(task: Task) -> dict[str, Any]:
    return {
        "format": RECORD_FORMAT,
        "version": RECORD_VERSION,
        "input": task.shown,
        "key": task.key,
        "sha256": task.sha256,
        "status": "failed",
        "stage": "read",
        "error": None,
        "retry_on_resume": False,
        "mesh": None,
        "tubes": {},
        "notes": [],
        "regions": [],
        "tried": [],
        "files": {},
        "seconds": {},
        "worker": {"host": socket.gethostname(), "pid": os.getpid()},
    }


def process(task: Task) -> dict[str, Any]:
    """Read, check and analyse one mesh, write its outputs in ``task.folder`` and return
    its record (``status`` 'ok' or 'failed' with ``error``; never raises for bad input).
    """
    rec = _base_record(task)
    t_start, cpu_start = time.perf_counter(), time.process_time()
    try:
        from handhold._io import writing_through_symlinks

        with (
            warnings.catch_warnings(record=True) as caught,
            writing_through_symlinks(task.params.follow_symlinks),
        ):
            warnings.simplefilter("always")
            _process(task, rec)
        rec["notes"] += sorted({str(w.message) for w in caught})
        rec["status"] = "ok"
    except Exception as exc:
        rec["error"] = _error_text(exc)
    rec["seconds"]["total"] = time.perf_counter() - t_start
    rec["seconds"]["cpu"] = time.process_time() - cpu_start  # every thread of the worker
    return rec


def _error_text(exc: BaseException) -> str:
    """The message a user sees: ours as they are, anything else with its type and
    where it was raised (a bug in Handhold, not in the file)."""
    from handhold.mesh import MeshError

    if isinstance(exc, MeshError | ValueError | OSError):
        return str(exc)
    if isinstance(exc, MemoryError):
        return "out of memory: the mesh is too large for this worker"
    if isinstance(exc, RecursionError):
        return "the input is nested too deeply to be read"
    where = traceback.extract_tb(exc.__traceback__)[-1:] if exc.__traceback__ else []
    at = f" at {Path(where[0].filename).name}:{where[0].lineno}" if where else ""
    return f"internal error ({type(exc).__name__}{at}): {exc}; please report it"


def _process(task: Task, rec: dict[str, Any]) -> None:
    from handhold._io import atomic_write_bytes
    from handhold.mesh import load_mesh
    from handhold.shape import analyze
    from handhold.shape_views import analysis_png

    p = task.params
    src = Path(task.path)
    seconds = rec["seconds"]
    t0 = time.perf_counter()
    mesh = load_mesh(src, unit=p.unit, up=p.up)
    data = src.read_bytes()
    if task.sha256 is not None and hashlib.sha256(data).hexdigest() != task.sha256:
        raise ValueError(f"{task.shown}: the file changed while the batch ran; run it again")
    seconds["read"] = time.perf_counter() - t0
    rec["mesh"] = {
        "vertices": len(mesh.vertices),
        "faces": len(mesh.faces),
        "diagonal_m": mesh.diagonal,
    }
    rec["stage"] = "analyse"
    t0 = time.perf_counter()
    analysis = analyze(mesh)  # checks the mesh first: the message `handhold check` gives
    seconds["analyse"] = time.perf_counter() - t0
    rec["notes"] += list(analysis.notes)
    rec["tubes"] = {k: len(analysis.tubes_of_kind(k)) for k in _KINDS}

    rec["stage"] = "write"
    folder = Path(task.folder)
    folder.mkdir(parents=True, exist_ok=True)
    files = rec["files"]
    copy = folder / f"{task.stem}{src.suffix.lower()}"
    files["mesh"] = atomic_write_bytes(copy, data).name
    analysis = replace(analysis, source=str(copy))
    files["analysis"] = analysis.save(folder / f"{task.stem}.analysis.json").name
    rec["stage"] = "picture"
    t0 = time.perf_counter()
    tubes = len(analysis.tubes)
    title = f"{src.name}: {tubes} tube{'s' if tubes != 1 else ''}"
    png = analysis_png(folder / f"{task.stem}.png", mesh, analysis, size=PICTURE_SIZE, title=title)
    files["picture"] = png.name
    seconds["picture"] = time.perf_counter() - t0
    if p.suggest_regions:
        rec["stage"] = "grasp"
        t0 = time.perf_counter()
        files["object"] = _suggest(task, mesh, analysis, copy.name, rec).name
        seconds["grasp"] = time.perf_counter() - t0
    rec["stage"] = "done"


_KINDS: tuple[TubeKind, ...] = ("handle", "protrusion", "tunnel", "well")


def _suggest(task: Task, mesh: Any, analysis: Any, mesh_name: str, rec: dict[str, Any]) -> Path:
    """Write the smart object: a grasp region on every tube the hand can hold, with the
    default parameter set when that grasp, tried on the whole object, succeeds and
    scores at least :data:`MIN_REALISM_SCORE`. Each tube considered and why it was or was
    not suggested goes to ``rec['tried']``."""
    from handhold.cli import MAX_GRASP_RADIUS_HAND_FRACTION
    from handhold.grasp import GraspParams, GraspRegion, ObjectSdf, grasp
    from handhold.hand import HandModel
    from handhold.smartobject import xmlio
    from handhold.smartobject.cli import _object_name
    from handhold.smartobject.model import GraspParamSet, SmartObject

    p = task.params
    hand = HandModel.preset(p.hand, side=p.side)
    max_radius = MAX_GRASP_RADIUS_HAND_FRACTION * hand.hand_length_m
    min_length = MIN_REGION_FINGERS * hand.hand_breadth_m / 4
    obj = SmartObject.from_analysis(
        analysis,
        name=_object_name(Path(task.path)),
        mesh=mesh_name,
        unit=p.unit or "m",  # type: ignore[arg-type]
        up=p.up,  # type: ignore[arg-type]
    )
    params = GraspParams()
    obstacle = None
    for tube in analysis.tubes:
        entry: dict[str, Any] = {"tube": tube.id, "kind": tube.kind}
        if tube.kind not in GRASPABLE_KINDS or len(tube.sections) < 2:
            continue
        region = GraspRegion.from_analysis(analysis, tube.id)
        radius = float(region.radii.max())
        entry.update(radius_m=radius, length_m=region.length_m)
        rec["tried"].append(entry)
        if radius > max_radius:
            entry["outcome"] = f"too thick for a {p.hand} hand (radius over {max_radius:.3g} m)"
            continue
        if region.length_m < min_length:
            entry["outcome"] = f"too short for a finger (under {min_length:.3g} m)"
            continue
        if obstacle is None:
            obstacle = ObjectSdf.from_mesh(mesh.vertices, mesh.faces)
        result = grasp(region, hand, params, obstacle=obstacle)
        if not result.success or result.score is None:
            entry["outcome"] = f"no grasp: {result.reason}"
            continue
        entry.update(grasp_type=result.grasp_type, score=result.score.total)
        if result.score.total < MIN_REALISM_SCORE:
            entry["outcome"] = (
                f"{result.grasp_type} grasp scores {result.score.total:.2f}, under "
                f"{MIN_REALISM_SCORE}: not realistic enough"
            )
            continue
        name = f"Tube{tube.id}"
        set_name = re.sub(r"[^A-Za-z0-9_]", "_", p.hand)
        obj.add_grasp_region(
            name,
            tube=tube.id,
            params=[GraspParamSet.from_grasp_params(set_name, params, hands=(p.side,))],
        )
        entry["outcome"] = "suggested"
        rec["regions"].append(
            {
                "name": name,
                "tube": tube.id,
                "kind": tube.kind,
                "params": set_name,
                "grasp_type": result.grasp_type,
                "score": result.score.total,
                "accepted": result.accepted,
            }
        )
    return xmlio.save(obj, Path(task.folder) / f"{task.stem}.xml")


# ---- running tasks -------------------------------------------------------------------------


def _died(task: Task, rec: dict[str, Any] | None = None) -> dict[str, Any]:
    """The record of a task whose worker died on every try."""
    out = _base_record(task) if rec is None else rec
    out.update(
        stage="worker",
        error=f"the worker died while analysing it, {WORKER_RETRIES + 1} times (killed, out of "
        "memory, or a crash): marked failed; --resume tries it again",
        retry_on_resume=True,
    )
    return out


def _timed_out(task: Task, timeout: float) -> dict[str, Any]:
    """The record of a task stopped after ``timeout`` seconds."""
    out = _base_record(task)
    out.update(
        stage="timeout",
        error=f"analysis took longer than {timeout:g} s (--timeout): stopped and its worker "
        "restarted; --resume with a larger --timeout tries it again",
        timeout_s=timeout,
    )
    return out


def _overdue(started: dict[Any, float], timeout: float | None) -> list[Any]:
    """The keys of ``started`` (start times, :func:`time.monotonic`) past ``timeout``."""
    if timeout is None:
        return []
    now = time.monotonic()
    return [k for k, t0 in started.items() if now - t0 > timeout]


def _next_deadline(started: dict[Any, float], timeout: float | None) -> float | None:
    """Seconds to wait for a result before the first task in flight is overdue (None:
    no limit)."""
    if timeout is None or not started:
        return None
    return max(min(started.values()) + timeout - time.monotonic(), 0.01)


def _threads_per_worker(workers: int) -> int:
    """The Rust core's threads in each local worker: ``RAYON_NUM_THREADS`` when set,
    else the cores shared out between the workers."""
    given = os.environ.get("RAYON_NUM_THREADS", "")
    if given.isdigit() and int(given) > 0:
        return int(given)
    return max(1, _cores() // max(workers, 1))


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


#: In a process-pool worker: the queue it tells the parent which task it runs on.
_STARTED: Any = None


def _init_worker(threads: int, started: Any = None) -> None:
    """Before a worker process imports the Rust core: its thread pool's size; Ctrl-C is
    the parent's to handle; ``started``: where it says which task it starts."""
    import signal

    global _STARTED
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ["RAYON_NUM_THREADS"] = str(threads)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _STARTED = started


Work = Callable[[Task], dict[str, Any]]


def _pool_task(work: Work, task: Task) -> dict[str, Any]:
    """A task in a process-pool worker: say which process runs it (to stop it when it
    overruns its time), then run it."""
    if _STARTED is not None:
        _STARTED.put((task.folder, os.getpid()))
    return work(task)


def _kill_pool_task(started: Any, pids: dict[str, int], task: Task) -> bool:
    """Kill the pool worker running ``task`` (False: it has not said it started)."""
    import signal

    while not started.empty():
        folder, pid = started.get()
        pids[folder] = pid
    pid = pids.get(task.folder)
    if pid is None:
        return False
    with contextlib.suppress(OSError):  # it ended meanwhile
        os.kill(pid, getattr(signal, "SIGKILL", signal.SIGTERM))
    return True


def _lost(
    task: Task, overran: bool, killed: bool, solo: bool, timeout: float | None,
    todo: list[Task], alone: list[Task],
) -> dict[str, Any] | None:  # fmt: skip
    """A task in flight when its process pool broke: its record (it overran its time, or
    it killed its lone worker again), or None when it goes back into ``todo`` (the pool
    broke because a worker was killed for its time: not suspected) or ``alone`` (to run
    by itself: a worker died under it and the tasks beside it)."""
    if overran:
        return _timed_out(task, timeout or 0.0)
    if killed:
        todo.append(task)
    elif solo:
        return _died(task)
    else:
        alone.append(task)
    return None


def _run_futures(
    tasks: list[Task], workers: int, work: Work, timeout: float | None = None
) -> Iterator[tuple[Task, dict[str, Any]]]:
    """Run ``tasks`` in a process pool; yield each record as it ends.

    At most ``workers`` tasks are in flight. When a worker dies the pool breaks and every
    task in flight fails with it, so each of them runs again alone (the retry): one that
    kills that lone worker too is the culprit and is marked failed. A task still running
    ``timeout`` seconds after it was handed to the pool has its worker killed and is
    marked failed; the pool breaks with it, and the tasks in flight beside it run again
    in a new pool (not suspected: their worker was killed on purpose).
    """
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    todo = list(reversed(tasks))
    alone: list[Task] = []
    while todo or alone:
        solo = not todo
        batch = [alone.pop()] if solo else todo
        n = 1 if solo else workers
        said = ctx.SimpleQueue()
        pids: dict[str, int] = {}
        with ProcessPoolExecutor(
            n, mp_context=ctx, initializer=_init_worker,
            initargs=(_threads_per_worker(n), said),
        ) as pool:  # fmt: skip
            running: dict[Future[dict[str, Any]], Task] = {}
            started: dict[Future[dict[str, Any]], float] = {}
            stopped: set[Future[dict[str, Any]]] = set()  # killed for overrunning
            broken = False

            while (batch or running) and not broken:
                while batch and len(running) < n:
                    t = batch.pop()
                    try:
                        f = pool.submit(_pool_task, work, t)
                    except BrokenProcessPool:  # a worker died since the last wait
                        batch.append(t)
                        broken = True
                        break
                    running[f], started[f] = t, time.monotonic()
                if broken:
                    break
                done, _ = wait(
                    running, timeout=_next_deadline(started, timeout), return_when=FIRST_COMPLETED
                )
                for f in done:
                    t = running.pop(f)
                    started.pop(f, None)
                    try:
                        yield t, f.result()
                    except BrokenProcessPool:
                        broken = True
                        rec = _lost(t, f in stopped, bool(stopped), solo, timeout, todo, alone)
                        if rec is not None:
                            yield t, rec
                for f in _overdue(started, timeout):
                    if _kill_pool_task(said, pids, running[f]):
                        stopped.add(f)
                        del started[f]
                    else:  # not started yet (its worker is still starting): from now
                        started[f] = time.monotonic()
            if broken:
                for f, t in running.items():
                    if f.done() and f.exception() is None:
                        yield t, f.result()
                    else:
                        rec = _lost(t, f in stopped, bool(stopped), solo, timeout, todo, alone)
                        if rec is not None:
                            yield t, rec
                running.clear()


#: Dask settings of the local cluster, for a machine whose cores are all the workers'
#: (measured by ``bench/batch.py``: an idle cluster of 2 workers took 7.5-10 % of a core
#: with Dask's defaults, 1.3-2 % with these). The tasks keep no data on the cluster and are never
#: queued on a worker, so work stealing, the active memory manager and the worker's
#: statistical profiler (a sample of every thread's stack 100 times a second) have nothing
#: to do; the event loops' health tick (50 a second), the system monitor and the memory
#: monitor are slowed down. The memory limit still holds: the nanny checks its worker
#: twice a second and restarts it past 95 %.
LOCAL_DASK_CONFIG: dict[str, Any] = {
    "distributed.scheduler.allowed-failures": WORKER_RETRIES,
    # One task on a worker at a time (no queue on the worker): when a worker dies, only
    # the task it was running is suspected, not the innocent ones queued behind it.
    "distributed.scheduler.worker-saturation": 1.0,
    "distributed.scheduler.work-stealing": False,
    "distributed.scheduler.active-memory-manager.start": False,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.worker.memory.monitor-interval": "500ms",
    "distributed.client.scheduler-info-interval": "10s",
    "distributed.deploy.cluster-repr-interval": "10s",
}


def _local_cluster(workers: int, memory_limit: str | float) -> tuple[Any, Any]:
    """A local Dask cluster of ``workers`` single-threaded worker processes, each with
    ``cores // workers`` Rust threads, a task retried once when its worker dies.

    The scheduler and the nannies run in this process (on the client's event loop
    thread); only the workers are processes of their own. A nanny restarts its worker
    when it dies or a task overruns its time (:func:`_run_dask`).
    """
    import dask
    from distributed import Client, LocalCluster

    threads = str(_threads_per_worker(workers))
    with dask.config.set(LOCAL_DASK_CONFIG):
        cluster = LocalCluster(  # type: ignore[no-untyped-call]
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            # The scheduler always serves HTTP (health, metrics; the dashboard when bokeh
            # is there); None would mean Dask's 8787 on every interface, which another
            # cluster may hold: a free loopback port.
            dashboard_address="127.0.0.1:0",
            memory_limit=memory_limit,
            silence_logs=logging.ERROR,
            preload=["handhold.batch"],  # dask_setup: Ctrl-C is the client's to handle
            env={"RAYON_NUM_THREADS": threads, "OMP_NUM_THREADS": "1"},
        )
        return cluster, Client(cluster)  # type: ignore[no-untyped-call]


def dask_setup(worker: Any) -> None:
    """Run by each local Dask worker process as it starts (its ``preload``): Ctrl-C in
    the terminal reaches the whole process group; the client stops the cluster itself,
    so a worker ignores it instead of dying with a traceback."""
    import signal

    with contextlib.suppress(ValueError):  # not the main thread: nothing to do
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _remote_client(address: str) -> Any:
    from distributed import Client

    try:
        return Client(address, timeout=f"{CONNECT_TIMEOUT_S}s")  # type: ignore[no-untyped-call]
    except (OSError, TimeoutError) as exc:
        raise OSError(
            f"cannot reach the Dask scheduler at {address} within {CONNECT_TIMEOUT_S} s "
            f"({exc}); start one with `dask scheduler` and workers with `dask worker "
            f"{address} --nthreads 1`, or leave out --scheduler to run on this machine"
        ) from None


def _run_dask(
    client: Any, tasks: list[Task], work: Work, timeout: float | None = None
) -> Iterator[tuple[Task, dict[str, Any]]]:
    """Run ``tasks`` on the cluster; yield each record as it ends.

    No more tasks are in flight than the cluster has worker threads, so a task is only
    ever on a worker while it runs: when a worker dies, the scheduler suspects the one
    task it was running, never the ones that would have queued behind it. A task still
    running ``timeout`` seconds after it was submitted is cancelled and its worker
    restarted by its nanny (:func:`_stop_dask_task`); one still waiting for a worker (on
    a cluster busy with other clients' work) has its clock started again.
    """
    from distributed import wait as dask_wait
    from distributed.scheduler import KilledWorker

    todo = list(reversed(tasks))
    running: dict[Any, Task] = {}
    started: dict[Any, float] = {}

    def top_up() -> None:
        slots = max(1, sum(client.nthreads().values()))
        while todo and len(running) < slots:
            t = todo.pop()
            key = f"handhold-batch-{t.key[:KEY_DIGITS]}-{t.stem}"
            f = client.submit(work, t, key=key, pure=False)
            running[f], started[f] = t, time.monotonic()

    top_up()
    try:
        while running:
            try:
                done = dask_wait(  # type: ignore[no-untyped-call]
                    list(running),
                    timeout=_next_deadline(started, timeout),
                    return_when="FIRST_COMPLETED",
                ).done
            except TimeoutError:
                done = set()
            for f in done:
                t = running.pop(f)
                del started[f]
                try:
                    yield t, f.result()
                except KilledWorker:
                    yield t, _died(t)
            for f in _overdue(started, timeout):
                if not _stop_dask_task(client, f):  # not on a worker yet (a busy cluster)
                    started[f] = time.monotonic()
                    continue
                t = running.pop(f)
                del started[f]
                yield t, _timed_out(t, timeout or 0.0)
            top_up()
    finally:
        for f in running:
            f.cancel()


def _stop_dask_task(client: Any, future: Any) -> bool:
    """Free the worker running ``future``: cancel it (so its worker's restart is not
    counted against it, nor retried), then restart that worker through its nanny: a
    Python thread cannot be stopped from outside. A worker without a nanny is closed.
    False (and nothing done) when no worker is running it: it waits in the scheduler's
    queue, or has just ended."""
    where = [w for w, keys in client.processing().items() if future.key in keys]
    if not where or future.done():
        return False
    future.cancel()
    status = client.restart_workers(where, raise_for_error=False)
    unmanaged = [w for w, s in status.items() if s != "OK"]
    if unmanaged:
        with contextlib.suppress(Exception):
            client.retire_workers(unmanaged, close_workers=True)
    return True


def has_distributed() -> bool:
    """Whether Dask's ``distributed`` is installed."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


# ---- the batch -----------------------------------------------------------------------------


@dataclass
class BatchResult:
    """What :func:`run_batch` did.

    Attributes
    ----------
    rows : list of dict
        One record per input, in input order (see ``record.json``), each with
        ``folder`` (relative to the output folder) and ``resumed`` (skipped as done).
    analysed : int
        Tasks run in this call.
    skipped : int
        Tasks skipped because their folder was done (``resume``).
    index, summary : Path
        The report files.
    engine : str
        'dask (local, N workers)', 'dask (tcp://...)' or 'processes (N)'.
    interrupted : bool
    """

    rows: list[dict[str, Any]]
    analysed: int
    skipped: int
    index: Path
    summary: Path
    engine: str
    interrupted: bool = False
    notes: list[str] = field(default_factory=list)

    @property
    def failed(self) -> int:
        """Inputs that failed."""
        return sum(r["status"] == "failed" for r in self.rows)

    @property
    def not_run(self) -> int:
        """Inputs not reached before an interruption."""
        return sum(r["status"] == "not run" for r in self.rows)

    @property
    def done(self) -> int:
        """Inputs with their outputs written."""
        return sum(r["status"] == "ok" for r in self.rows)


def _read_record(folder: Path, key: str, timeout: float | None) -> dict[str, Any] | None:
    """The finished record in ``folder`` for ``key``, or None (none, another key, a
    worker death to try again, a task that overran a shorter timeout than ``timeout``,
    unreadable)."""
    try:
        rec = json.loads((folder / RECORD_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(rec, dict) or rec.get("format") != RECORD_FORMAT or rec.get("key") != key:
        return None
    if rec.get("retry_on_resume"):
        return None
    overran = rec.get("timeout_s")
    if isinstance(overran, int | float) and (timeout is None or timeout > overran):
        return None
    return rec


def run_batch(
    inputs: Sequence[str | os.PathLike[str]],
    out_dir: str | os.PathLike[str],
    *,
    params: BatchParams | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
    engine: Literal["auto", "dask", "processes"] = "auto",
    memory_limit: str | float = "auto",
    timeout: float | None = DEFAULT_TIMEOUT_S,
    work: Work = process,
) -> BatchResult:
    """Analyse every mesh of ``inputs`` into ``out_dir`` (see the module docstring).

    Parameters
    ----------
    inputs : sequence of path-like
        Files, folders (walked for every supported format) or glob patterns.
    out_dir : path-like
        Created if missing; one folder per mesh, ``index.html`` and ``summary.csv``.
    params : BatchParams, optional
    workers : int, optional
        Local worker processes (default: the machine's cores).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port``) instead of a local
        cluster.
    resume : bool, default False
        Skip the inputs whose outputs are already there for the same content and
        parameters.
    progress : bool, default True
        A progress bar on stderr: done, failed, left, rate, time left.
    engine : {'auto', 'dask', 'processes'}, default 'auto'
        'auto': Dask when ``distributed`` is installed, else a process pool.
    memory_limit : str or float, default 'auto'
        Per local Dask worker (Dask's ``memory_limit``).
    timeout : float or None, default :data:`DEFAULT_TIMEOUT_S`
        Seconds a task may run from when it is handed to a worker (the worker's first
        imports included); past it the task is stopped, its worker restarted and the
        file marked failed ("analysis took longer than N s"); the batch goes on. None:
        no limit. ``resume`` with a larger timeout runs the files that overran again.
    work : callable, default :func:`process`
        What each task runs (must be importable by the workers).

    Returns
    -------
    BatchResult
        ``interrupted`` is True after Ctrl-C (or SIGTERM turned into
        :class:`KeyboardInterrupt`): the finished tasks are kept and in the report.

    Raises
    ------
    ValueError
        If nothing matches ``inputs``, or for bad options.
    OSError
        If the output folder cannot be made, or the scheduler cannot be reached.
    """
    params = params or BatchParams()
    if workers is not None and workers < 1:
        raise ValueError(f"--workers must be at least 1, got {workers}")
    if timeout is not None and not timeout > 0:
        raise ValueError(f"--timeout must be a positive number of seconds (0: none), got {timeout}")
    if timeout == float("inf"):
        timeout = None
    if scheduler is not None and workers is not None:
        raise ValueError("give --workers or --scheduler, not both (a cluster has its own workers)")
    use_dask = engine == "dask" or (engine == "auto" and has_distributed())
    if (scheduler is not None or engine == "dask") and not has_distributed():
        raise ValueError(
            "Dask's `distributed` is not installed: pip install 'handhold[batch]' "
            "(or leave out --scheduler to use this machine's cores)"
        )
    out = Path(out_dir)
    files, notes = expand_inputs(inputs, exclude=out)
    if not files:
        raise ValueError("no mesh file to analyse: " + ("; ".join(notes) or "no input given"))
    out.mkdir(parents=True, exist_ok=True)
    tasks = [make_task(p, shown, out, params) for shown, p in files]
    unique: dict[str, Task] = {}
    for t in tasks:
        unique.setdefault(t.folder, t)
    records: dict[str, dict[str, Any]] = {}
    if resume:
        for folder, t in unique.items():
            rec = _read_record(Path(folder), t.key, timeout)
            if rec is not None:
                records[folder] = rec
    skipped = len(records)
    # The largest files first: the last tasks to end are then small ones, so no worker
    # waits long for the last one of another (longest-processing-time-first).
    todo = sorted(
        (t for f, t in unique.items() if f not in records), key=_file_size, reverse=True
    )
    n_workers = workers or _cores()
    interrupted = False
    bar = _Bar(len(unique), skipped, sum(r["status"] == "failed" for r in records.values()),
               enabled=progress)  # fmt: skip
    cluster = client = None
    label = "not started"
    try:
        if not todo:
            label = "nothing to do"
        elif use_dask:
            with _quiet_dask():
                if scheduler is not None:
                    client = _remote_client(scheduler)
                    label = f"dask ({scheduler})"
                else:
                    cluster, client = _local_cluster(n_workers, memory_limit)
                    label = f"dask (local, {_plural(n_workers, 'worker')})"
                stream = _run_dask(client, todo, work, timeout)
        else:
            label = f"processes ({n_workers})"
            stream = _run_futures(todo, n_workers, work, timeout)
        if todo:
            with _quiet_dask():
                for t, rec in stream:
                    _save_record(t, rec)
                    records[t.folder] = rec
                    bar.step(rec["status"] == "failed")
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        with _quiet_dask():
            if client is not None:
                with contextlib.suppress(Exception):
                    client.close()
            if cluster is not None:
                with contextlib.suppress(Exception):
                    cluster.close()
    ran = {t.folder for t in todo}
    rows = []
    for t in tasks:
        rec = records.get(t.folder)
        if rec is None:
            rec = _base_record(t)
            rec.update(status="not run", stage="not run", error="the batch was interrupted first")
        row = dict(rec, input=t.shown, folder=Path(t.folder).name)
        row["resumed"] = t.folder in records and t.folder not in ran
        rows.append(row)
    summary = _write_summary(out / "summary.csv", rows)
    index = _write_index(out / "index.html", rows, params, label)
    return BatchResult(
        rows, len(todo) if not interrupted else bar.ran, skipped, index, summary, label,
        interrupted, notes,
    )  # fmt: skip


def _file_size(task: Task) -> int:
    """The size of a task's mesh file in bytes (0 when it cannot be read)."""
    try:
        return os.stat(task.path).st_size
    except OSError:
        return 0


def _save_record(task: Task, rec: dict[str, Any]) -> None:
    from handhold._io import atomic_write_text

    folder = Path(task.folder)
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_text(folder / RECORD_NAME, json.dumps(rec, indent=1, sort_keys=True))


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    """Dask's own log lines (a worker restarting, a closed connection) stay out of the
    progress bar: what matters ends in the records."""
    loggers = [logging.getLogger(n) for n in ("distributed", "tornado", "asyncio")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for lg, lv in zip(loggers, levels, strict=True):
            lg.setLevel(lv)


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


class _Bar:
    """The progress bar: files done / failed / left, rate and time left (tqdm)."""

    def __init__(self, total: int, done: int, failed: int, *, enabled: bool) -> None:
        from tqdm import tqdm

        self.total, self.done, self.failed, self.ran = total, done, failed, 0
        self.bar = tqdm(
            total=total,
            desc=f"{done - failed} done, {failed} failed, {total - done} left",
            initial=done,
            unit="mesh",
            disable=not enabled,
            file=sys.stderr,
            dynamic_ncols=True,
            bar_format="batch {percentage:3.0f}%|{bar}| {desc} [{elapsed}<{remaining}, {rate_fmt}]",
        )
        self._postfix()

    def _postfix(self) -> None:
        left = self.total - self.done
        self.bar.set_description_str(
            f"{self.done - self.failed} done, {self.failed} failed, {left} left", refresh=False
        )

    def step(self, failed: bool) -> None:
        self.done += 1
        self.ran += 1
        self.failed += failed
        self._postfix()
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


# ---- the report ----------------------------------------------------------------------------

_CSV_COLUMNS = (
    "input", "status", "error", "vertices", "faces", "tubes", *_KINDS,
    "regions", "best_score", "seconds", "folder", "key",
)  # fmt: skip


def _csv_row(r: dict[str, Any]) -> dict[str, Any]:
    mesh = r.get("mesh") or {}
    tubes = r.get("tubes") or {}
    scores = [g["score"] for g in r["regions"]]
    seconds = r["seconds"].get("total")
    return {
        "input": r["input"],
        "status": r["status"],
        "error": r["error"] or "",
        "vertices": mesh.get("vertices", ""),
        "faces": mesh.get("faces", ""),
        "tubes": sum(tubes.values()) if tubes else "",
        **{k: tubes.get(k, "") for k in _KINDS},
        "regions": " ".join(g["name"] for g in r["regions"]),
        "best_score": f"{max(scores):.3f}" if scores else "",
        "seconds": f"{seconds:.2f}" if seconds is not None else "",
        "folder": r["folder"],
        "key": r["key"],
    }


def _write_summary(path: Path, rows: list[dict[str, Any]]) -> Path:
    from handhold._io import atomic_write_text

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=_CSV_COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow(_csv_row(r))
    return atomic_write_text(path, buf.getvalue())


_STYLE = """
body { font: 14px/1.4 system-ui, sans-serif; margin: 1.5em; color: #222; }
table { border-collapse: collapse; }
th, td { border-bottom: 1px solid #ddd; padding: 4px 8px; text-align: left; vertical-align: top; }
th { background: #f3f3f3; cursor: pointer; user-select: none; position: sticky; top: 0; }
th[aria-sort=ascending]::after { content: " \\25B2"; }
th[aria-sort=descending]::after { content: " \\25BC"; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.failed td { background: #fff1f0; }
td.error { color: #a8071a; max-width: 40em; }
img { width: 200px; display: block; }
td.regions { white-space: nowrap; }
td.regions .small { white-space: normal; max-width: 18em; }
.small { color: #666; font-size: 12px; }
"""

_SCRIPT = """
for (const th of document.querySelectorAll('#results th')) {
  th.addEventListener('click', () => {
    const i = th.cellIndex, tbody = document.querySelector('#results tbody');
    const up = th.getAttribute('aria-sort') !== 'ascending';
    for (const o of document.querySelectorAll('#results th')) o.removeAttribute('aria-sort');
    th.setAttribute('aria-sort', up ? 'ascending' : 'descending');
    const key = r => r.cells[i].dataset.sort ?? r.cells[i].textContent.trim();
    const rows = [...tbody.rows].sort((a, b) => {
      const x = key(a), y = key(b), nx = parseFloat(x), ny = parseFloat(y);
      const c = (!isNaN(nx) && !isNaN(ny)) ? nx - ny : x.localeCompare(y);
      return up ? c : -c;
    });
    tbody.append(...rows);
  });
}
"""


def _cell(text: Any, *, sort: Any = None, cls: str = "") -> str:
    attrs = f' class="{cls}"' if cls else ""
    if sort is not None:
        attrs += f' data-sort="{html.escape(str(sort))}"'
    return f"<td{attrs}>{text}</td>"


def _link(folder: str, name: str | None, label: str) -> str:
    if not name:
        return ""
    return f'<a href="{html.escape(quote(folder + "/" + name))}">{html.escape(label)}</a>'


def _html_row(r: dict[str, Any]) -> str:
    e = html.escape
    mesh = r.get("mesh") or {}
    tubes = r.get("tubes") or {}
    files = r.get("files") or {}
    folder = r["folder"]
    ok = r["status"] == "ok"
    thumb = ""
    if ok and files.get("picture"):
        src = e(quote(folder + "/" + files["picture"]))
        thumb = f'<img loading="lazy" alt="{e(r["input"])}" src="{src}">'

    regions = "<br>".join(
        f"{e(g['name'])} {e(g['kind'])}: {e(g['grasp_type'])} {g['score']:.2f}"
        for g in r["regions"]
    )
    not_suggested = [t for t in r.get("tried", []) if t.get("outcome") != "suggested"]
    if not_suggested:
        regions += (
            '<div class="small">'
            + "<br>".join(f"tube {t['tube']}: {e(t['outcome'])}" for t in not_suggested)
            + "</div>"
        )
    links = " ".join(
        x
        for x in (
            _link(folder, files.get("analysis"), "analysis"),
            _link(folder, files.get("picture"), "picture"),
            _link(folder, files.get("object"), "smart object"),
        )
        if x
    )
    message = r["error"] if not ok else "; ".join(r.get("notes") or [])
    seconds = r["seconds"].get("total")
    n_tubes = sum(tubes.values()) if tubes else ""
    cells = [
        _cell(thumb),
        _cell(e(r["input"]) + (' <span class="small">(done before)</span>' if r.get("resumed")
                               else "")),
        _cell(e(r["status"])),
        _cell(mesh.get("vertices", ""), cls="num"),
        _cell(mesh.get("faces", ""), cls="num"),
        _cell(n_tubes, cls="num", sort=n_tubes if n_tubes != "" else -1),
        *(_cell(tubes.get(k, ""), cls="num", sort=tubes.get(k, -1)) for k in _KINDS),
        _cell(regions, sort=len(r["regions"]), cls="regions"),
        _cell(f"{seconds:.2f}" if seconds is not None else "", cls="num"),
        _cell(e(message), cls="error" if not ok else "small"),
        _cell(links),
    ]  # fmt: skip
    return f'<tr class="{e(r["status"])}">' + "".join(cells) + "</tr>"


def _write_index(path: Path, rows: list[dict[str, Any]], params: BatchParams, engine: str) -> Path:
    from handhold._io import atomic_write_text

    e = html.escape
    ok = sum(r["status"] == "ok" for r in rows)
    regions = sum(len(r["regions"]) for r in rows)
    head = [
        "thumbnail", "input", "status", "vertices", "faces", "tubes", "handles",
        "protrusions", "tunnels", "wells", "regions suggested", "seconds",
        "error / notes", "files",
    ]  # fmt: skip
    opts = f"unit {params.unit or 'm'}, up {params.up}" + (
        f", regions for a {params.side} {params.hand} hand" if params.suggest_regions else ""
    )
    doc = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>handhold batch: {len(rows)} meshes</title>
<style>{_STYLE}</style></head>
<body>
<h1>handhold batch</h1>
<p id="counts">{len(rows)} inputs: {ok} analysed, {len(rows) - ok} failed; {regions} grasp
regions suggested (region tube-kind: grasp type and realism score). {e(opts)}; {e(engine)}.
Click a column header to sort.</p>
<table id="results"><thead><tr>{"".join(f"<th>{e(h)}</th>" for h in head)}</tr></thead>
<tbody>
{chr(10).join(_html_row(r) for r in rows)}
</tbody></table>
<script>{_SCRIPT}</script>
</body></html>
"""
    return atomic_write_text(path, doc)


# ---- the command line ----------------------------------------------------------------------


def add_parser(subparsers: Any) -> None:
    """Register ``batch`` on the ``handhold`` parser's sub-parsers."""
    from handhold.cli import add_mesh_options, add_output_options
    from handhold.hand import PRESETS

    text = (
        "analyse many meshes (files, folders, globs) into a folder: analysis JSON, picture and "
        "optionally a smart object each, an HTML report and a CSV; on a local Dask cluster "
        "by default"
    )
    b = subparsers.add_parser("batch", help=text, description=text + ".")
    b.add_argument("inputs", nargs="+", metavar="INPUT", help="mesh files, folders or globs")
    b.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="output folder")
    add_mesh_options(b)
    b.add_argument(
        "--suggest-regions",
        action="store_true",
        help="also write a smart object with a grasp region on every tube the hand holds in "
        "a successful, realistic grasp (tried on the whole object)",
    )
    b.add_argument(
        "--hand", default="p50-male", choices=list(PRESETS), help="hand the grasps are tried with"
    )
    b.add_argument("--side", choices=["right", "left"], default="right")
    g = b.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, help="local worker processes (default: the cores)")
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="a running Dask scheduler")
    b.add_argument(
        "--resume",
        action="store_true",
        help="skip the meshes whose outputs are already in OUTDIR for the same content and options",
    )
    b.add_argument(
        "--timeout",
        type=float,
        default=DEFAULT_TIMEOUT_S,
        metavar="SECONDS",
        help="stop a mesh still running after this long, restart its worker and mark it "
        f"failed (default {DEFAULT_TIMEOUT_S:g}; 0: no limit)",
    )
    b.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    add_output_options(b)
    b.set_defaults(func=cmd_batch)


def cmd_batch(args: Any) -> int:
    """``handhold batch``: 0 when every input was analysed, 1 when one failed, 130 when
    interrupted (run again with ``--resume``)."""
    import signal

    def terminate(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, terminate)
    t0 = time.perf_counter()
    try:
        res = run_batch(
            args.inputs,
            args.output,
            params=BatchParams(
                unit=args.unit,
                up=args.up or "+Y",
                suggest_regions=args.suggest_regions,
                hand=args.hand,
                side=args.side,
                follow_symlinks=args.follow_symlinks,
            ),
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
            progress=not args.quiet,
            timeout=args.timeout or None,
        )
    finally:
        signal.signal(signal.SIGTERM, old)
    for note in res.notes:
        print(f"note: {note}", file=sys.stderr)
    n = len(res.rows)
    print(
        f"batch: {_plural(n, 'input')}: {res.done} analysed, {res.failed} failed "
        f"({res.skipped} done before, {res.analysed} run now on {res.engine}) in "
        f"{time.perf_counter() - t0:.1f} s"
    )
    for r in res.rows:
        if r["status"] == "failed":  # each line names its file
            error = r["error"]
            if not error.startswith(r["input"]):
                error = f"{r['input']}: {error}"
            print(f"  failed: {error}")
    print(f"report:  {res.index}")
    print(f"summary: {res.summary}")
    if res.interrupted:
        print(
            f"handhold: interrupted: {res.done + res.failed} of {n} finished, {res.not_run} "
            "not run; run the same command with --resume to go on",
            file=sys.stderr,
        )
        return 130
    return 1 if res.failed else 0
