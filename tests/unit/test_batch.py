"""``handhold batch``: a library of meshes on a local Dask cluster (2 worker processes),
broken files among them, a run killed half-way and resumed, workers that die, a remote
scheduler, the process-pool fallback, and the HTML report in Chromium."""

from __future__ import annotations

import csv
import importlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import trimesh
from handhold import batch, cli, smartobject, synthetic
from handhold.batch import BatchParams, expand_inputs, run_batch
from handhold.grasp import ObjectSdf, grasp
from handhold.hand import HandModel
from handhold.mesh import load_mesh
from handhold.shape import ShapeAnalysis

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
sys.path.insert(0, str(HERE))
# task functions that kill their worker; the workers import them through PYTHONPATH
batch_work = importlib.import_module("batch_work")

#: A Dask worker of the tests: small, as a CI machine's share.
WORKER_MEMORY = "1.5GiB"


def _save(path: Path, mesh: trimesh.Trimesh) -> Path:
    mesh.export(path)
    return path


def _snake(scale: float = 1.0) -> trimesh.Trimesh:
    """The synthetic snake: one protrusion, 1 cm thick and 40 cm long (times ``scale``)."""
    s = synthetic.snake()
    return trimesh.Trimesh(s.vertices * scale, s.faces, process=False)


def _broken(folder: Path, shared_data: Path) -> dict[str, Path]:
    """Open, NaN, empty and garbage files."""
    folder.mkdir(parents=True, exist_ok=True)
    open_mesh = folder / "open.obj"
    shutil.copy(shared_data / "meshes" / "teapot.obj", open_mesh)
    nan = folder / "nan.off"
    nan.write_text("OFF\n4 4 0\n0 0 0\nnan 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n")
    empty = folder / "empty.obj"
    empty.write_bytes(b"")
    garbage = folder / "garbage.stl"
    garbage.write_bytes(np.random.default_rng(14).integers(0, 256, 3000, dtype=np.uint8).tobytes())
    return {"open": open_mesh, "nan": nan, "empty": empty, "garbage": garbage}


@pytest.fixture(scope="module")
def library(tmp_path_factory: pytest.TempPathFactory, shared_data: Path) -> dict[str, Path]:
    """Meshes nobody here made (spot), the demo mug, two snakes, and four broken files."""
    lib = tmp_path_factory.mktemp("library")
    files = {
        "spot": lib / "spot.obj",
        "mug": synthetic.save_mug(lib / "mug.obj"),
        "snake": _save(lib / "snake.obj", _snake()),
        "big_snake": _save(lib / "big_snake.obj", _snake(6.0)),
    }
    shutil.copy(shared_data / "meshes" / "spot.obj", files["spot"])
    files.update(_broken(lib / "broken", shared_data))
    return files


@pytest.fixture(scope="module")
def batch_run(library: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> Any:
    """The library through a local Dask cluster of 2 worker processes, with regions."""
    out = tmp_path_factory.mktemp("out")
    lib = library["mug"].parent
    res = run_batch(
        [lib],
        out,
        params=BatchParams(suggest_regions=True),
        workers=2,
        engine="dask",
        memory_limit=WORKER_MEMORY,
        progress=False,
    )
    return res, out


def _check_message(path: Path, capsys: pytest.CaptureFixture[str]) -> str:
    """What ``handhold check`` says is wrong with ``path``, as one message: the problems
    it lists (joined as Plumber's refusal joins them), or its error line."""
    code = cli.main(["check", str(path)])
    out, err = capsys.readouterr()
    assert code == 1
    problems = re.findall(r"^  problem: (.*)$", out, flags=re.M)
    if problems:
        return f"{path} cannot be analysed: " + "; ".join(problems)
    return err.strip().removeprefix("handhold: error: ")


def test_every_good_file_has_its_outputs_and_every_bad_one_its_check_error(
    batch_run: Any, library: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    res, out = batch_run
    rows = {Path(r["input"]).name: r for r in res.rows}
    assert len(res.rows) == len(library) and res.engine == "dask (local, 2 workers)"
    for name in ("spot", "mug", "snake", "big_snake"):
        r = rows[library[name].name]
        assert r["status"] == "ok", r["error"]
        folder = out / r["folder"]
        analysis = ShapeAnalysis.load(folder / r["files"]["analysis"])
        # the analysis finds its mesh in its own folder (a copy of the input)
        assert Path(analysis.source or "").resolve() == (folder / r["files"]["mesh"]).resolve()
        assert (folder / r["files"]["mesh"]).read_bytes() == library[name].read_bytes()
        assert sum(r["tubes"].values()) == len(analysis.tubes)
        assert (folder / r["files"]["picture"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert smartobject.load(folder / r["files"]["object"]).name == name
    assert rows["snake.obj"]["tubes"] == {"handle": 0, "protrusion": 1, "tunnel": 0, "well": 0}
    assert rows["mug.obj"]["tubes"]["handle"] == 1
    for name in ("open", "nan", "empty", "garbage"):
        r = rows[library[name].name]
        assert r["status"] == "failed"
        assert r["error"] == _check_message(library[name], capsys)
        assert not (out / r["folder"] / f"{name}.analysis.json").exists()
    assert rows["empty.obj"]["error"] == f"{library['empty']}: the file is empty"
    assert rows["nan.off"]["error"] == (
        f"{library['nan']}: 1 vertices have non-finite (NaN or infinite) coordinates, the "
        "first is vertex 1 (nan, 0.0, 0.0); fix or remove them"
    )


def test_suggested_region_is_a_grasp_that_was_tried_and_holds(
    batch_run: Any, library: dict[str, Path]
) -> None:
    res, out = batch_run
    mug = next(r for r in res.rows if r["input"].endswith("mug.obj"))
    assert [(g["name"], g["kind"]) for g in mug["regions"]] == [("Tube0", "handle")]
    assert mug["regions"][0]["score"] >= batch.MIN_REALISM_SCORE
    obj = smartobject.load(out / mug["folder"] / mug["files"]["object"])
    (region,) = obj.grasp_regions
    (param_set,) = region.params
    assert (region.tube, param_set.name, param_set.hands) == (0, "p50_male", ("right",))
    # The smart object's own region and parameters, grasped again on the whole object,
    # give the grasp the batch reported.
    mesh = load_mesh(out / mug["folder"] / obj.geometry.mesh)
    again = grasp(
        obj.region_capsules(region.name),
        HandModel.preset("p50-male"),
        param_set.to_grasp_params(),
        obstacle=ObjectSdf.from_mesh(mesh.vertices, mesh.faces),
    )
    assert again.success and again.score is not None
    assert again.score.total == pytest.approx(mug["regions"][0]["score"])
    # the snake's protrusion (1 cm thick) is held in a hook; six times as thick it is not
    # tried: no hand closes round it
    (snake,) = (r for r in res.rows if r["input"].endswith("/snake.obj"))
    assert [(g["name"], g["kind"]) for g in snake["regions"]] == [("Tube0", "protrusion")]
    (big,) = (r for r in res.rows if r["input"].endswith("/big_snake.obj"))
    limit = cli.MAX_GRASP_RADIUS_HAND_FRACTION * HandModel.preset("p50-male").hand_length_m
    assert big["regions"] == [] and [t["outcome"] for t in big["tried"]] == [
        f"too thick for a p50-male hand (radius over {limit:.3g} m)"
    ]
    assert "score" not in big["tried"][0]


def test_report_lists_every_input_with_its_reason(batch_run: Any) -> None:
    res, out = batch_run
    with open(out / "summary.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert [t["input"] for t in table] == [r["input"] for r in res.rows]
    assert {t["status"] for t in table if "broken" in t["input"]} == {"failed"}
    assert all(t["error"] for t in table if t["status"] == "failed")
    page = (out / "index.html").read_text()
    body = page.split("<tbody>")[1].split("</tbody>")[0]
    assert body.count("<tr ") == len(res.rows) == 8
    assert body.count('<tr class="failed">') == 4
    assert "the file is empty" in page and "Tube0 handle: " in page


def test_resume_after_a_kill_equals_an_uninterrupted_run(tmp_path: Path, shared_data: Path) -> None:
    lib = tmp_path / "lib"
    lib.mkdir()
    shutil.copy(shared_data / "meshes" / "spot.obj", lib / "spot.obj")
    _save(lib / "snake.obj", _snake())
    for i, (r, t) in enumerate([(0.05, 0.012), (0.05, 0.02), (0.08, 0.015), (0.04, 0.01)]):
        _save(lib / f"torus{i}.obj", trimesh.creation.torus(r, t))
    for i in range(3):
        _save(lib / f"capsule{i}.stl", trimesh.creation.capsule(0.1 + 0.05 * i, 0.02))
    (lib / "empty.obj").write_bytes(b"")
    n = 10
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "handhold.cli", "batch", str(lib), "-o", str(out), "-q",
           "--workers", "2"]  # fmt: skip
    proc = subprocess.Popen(
        cmd, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    deadline = time.monotonic() + 300
    try:
        while len(list(out.glob("*/record.json"))) < 3:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the client and its cluster's processes
        proc.wait()
    before = {p.parent.name: p.read_bytes() for p in out.glob("*/record.json")}
    assert 3 <= len(before) < n, "the run finished before it could be killed"

    resumed = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 1, resumed.stderr  # the empty file
    assert f"({len(before)} done before, {n - len(before)} run now" in resumed.stdout
    after = {p.parent.name: p.read_bytes() for p in out.glob("*/record.json")}
    for folder, rec in before.items():  # done before the kill: not analysed again
        assert after[folder] == rec

    ref = tmp_path / "uninterrupted"
    plain = run_batch([lib], ref, workers=2, engine="processes", progress=False)
    assert plain.analysed == n
    assert sorted(after) == sorted(p.parent.name for p in ref.glob("*/record.json"))
    for folder in after:
        assert _comparable(out / folder) == _comparable(ref / folder)
    assert _csv_without_times(out) == _csv_without_times(ref)


def _comparable(folder: Path) -> dict[str, Any]:
    """A result folder's files, and its record without timings and worker."""
    rec = json.loads((folder / "record.json").read_text())
    rec.pop("seconds")
    rec.pop("worker")
    files = {p.name: p.read_bytes() for p in folder.iterdir() if p.name != "record.json"}
    return {"record": rec, "files": files}


def _csv_without_times(out: Path) -> list[dict[str, str]]:
    with open(out / "summary.csv", newline="") as f:
        return [{k: v for k, v in row.items() if k != "seconds"} for row in csv.DictReader(f)]


def _library_of_copies(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, names: tuple[str, ...], mesh: trimesh.Trimesh
) -> Path:
    """``tmp_path/lib`` with ``mesh`` saved under each name, for the task functions of
    ``batch_work`` (which the workers import through ``PYTHONPATH``)."""
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))
    lib = tmp_path / "lib"
    lib.mkdir()
    for name in names:
        _save(lib / f"{name}.obj", mesh)
    return lib


@pytest.mark.parametrize("engine", ["dask", "processes"])
def test_a_dead_worker_is_retried_once_then_the_file_fails(
    engine: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # the same content under three names: three folders, three tasks (one crashes)
    lib = _library_of_copies(tmp_path, monkeypatch, ("crash", "flaky", "good"),
                             trimesh.creation.torus(0.05, 0.012))  # fmt: skip
    work = batch_work.die_on_crash_files
    res = run_batch([lib], tmp_path / "out", workers=2, engine=engine,  # type: ignore[arg-type]
                    memory_limit=WORKER_MEMORY, progress=False, work=work)  # fmt: skip
    rows = {Path(r["input"]).stem: r for r in res.rows}
    assert rows["crash"]["status"] == "failed" and rows["crash"]["retry_on_resume"]
    assert rows["crash"]["error"] == (
        "the worker died while analysing it, 2 times (killed, out of memory, or a crash): "
        "marked failed; --resume tries it again"
    )
    assert rows["good"]["status"] == rows["flaky"]["status"] == "ok"
    if engine == "dask":
        return  # resuming is the same for both engines; a second cluster costs 10 s
    res = run_batch([lib], tmp_path / "out", workers=2, engine=engine,  # type: ignore[arg-type]
                    memory_limit=WORKER_MEMORY, progress=False, resume=True,
                    work=batch_work.die_once_on_flaky_files)  # fmt: skip
    # only the failed worker-death is run again; it passes now
    assert (res.skipped, res.analysed, res.failed) == (2, 1, 0)


#: The time limit of the hanging-task test: above what the snake's task takes in a
#: fresh worker (imports included) on a loaded 2-core machine.
HANG_TIMEOUT_S = 15.0


@pytest.mark.parametrize("engine", ["dask", "processes"])
def test_a_task_past_its_time_is_stopped_and_its_worker_freed(
    engine: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # one worker: the files after the hanging one (all of one size, so in this order) run
    # only if its worker is freed
    lib = _library_of_copies(tmp_path, monkeypatch, ("hang", "later0", "later1"), _snake())
    t0 = time.monotonic()
    res = run_batch([lib], tmp_path / "out", workers=1, engine=engine,  # type: ignore[arg-type]
                    memory_limit=WORKER_MEMORY, progress=False, timeout=HANG_TIMEOUT_S,
                    work=batch_work.hang_on_hang_files)  # fmt: skip
    took = time.monotonic() - t0
    rows = {Path(r["input"]).stem: r for r in res.rows}
    assert rows["hang"]["status"] == "failed" and rows["hang"]["stage"] == "timeout"
    assert rows["hang"]["error"] == (
        "analysis took longer than 15 s (--timeout): stopped and its worker restarted; "
        "--resume with a larger --timeout tries it again"
    )
    assert rows["later0"]["status"] == rows["later1"]["status"] == "ok"
    assert rows["later0"]["tubes"]["protrusion"] == 1  # analysed for real
    # by another process: the hanging one was stopped, and is gone
    hung = int((lib / "hang.pid").read_text())
    assert rows["later0"]["worker"]["pid"] != hung and rows["later1"]["worker"]["pid"] != hung
    with pytest.raises(ProcessLookupError):
        os.kill(hung, 0)
    assert took < HANG_TIMEOUT_S + 120, f"the batch took {took:.0f} s"
    # resumed with the same limit, the file that overran is done; with a larger one, or
    # none, it runs again
    folder = tmp_path / "out" / rows["hang"]["folder"]
    assert batch._read_record(folder, rows["hang"]["key"], HANG_TIMEOUT_S) is not None
    assert batch._read_record(folder, rows["hang"]["key"], 2 * HANG_TIMEOUT_S) is None
    assert batch._read_record(folder, rows["hang"]["key"], None) is None


def test_in_flight_tasks_when_a_pool_breaks(tmp_path: Path) -> None:
    """The process pool's rule for the tasks in flight when it broke: the one killed for
    its time fails with the reason, the ones beside it run again unsuspected; after a
    worker death they run alone, and one that kills its lone worker fails."""
    task = batch.make_task(tmp_path / "m.obj", "m.obj", tmp_path / "out", BatchParams())
    todo: list[batch.Task] = []
    alone: list[batch.Task] = []
    rec = batch._lost(task, True, True, False, 15.0, todo, alone)
    assert rec is not None and rec["stage"] == "timeout" and rec["timeout_s"] == 15.0
    assert rec["error"].startswith("analysis took longer than 15 s (--timeout)")
    assert batch._lost(task, False, True, False, 15.0, todo, alone) is None
    assert (todo, alone) == ([task], [])
    assert batch._lost(task, False, False, False, 15.0, todo, alone) is None
    assert (todo, alone) == ([task], [task])
    rec = batch._lost(task, False, False, True, 15.0, todo, alone)
    assert rec is not None and rec["stage"] == "worker" and rec["retry_on_resume"]


def test_timeout_option(
    tmp_path: Path, library: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["batch", str(library["empty"]), "-o", str(tmp_path), "-q", "--workers", "1"]
    assert cli.main([*argv, "--timeout", "-1"]) == 1
    assert capsys.readouterr().err == (
        "handhold: error: --timeout must be a positive number of seconds (0: none), got -1.0\n"
    )
    with pytest.raises(SystemExit):
        cli.main(["batch", "--help"])
    assert "(default 600; 0: no limit)" in " ".join(capsys.readouterr().out.split())
    assert cli._parser().parse_args(argv).timeout == batch.DEFAULT_TIMEOUT_S == 600


def test_cli_names_the_file_of_every_failure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A message of the batch's own (a timeout, a dead worker) does not name the file: the
    summary line puts it in front; a message that starts with the file is kept."""
    stopped = batch._timed_out(batch.make_task(tmp_path / "a.obj", "lib/a.obj", tmp_path,
                                               BatchParams()), 15.0)  # fmt: skip
    empty = dict(stopped, input="lib/b.obj", error="lib/b.obj: the file is empty")
    result = batch.BatchResult([stopped, empty], 2, 0, tmp_path / "i", tmp_path / "s", "x")
    monkeypatch.setattr(batch, "run_batch", lambda *a, **k: result)
    assert cli.main(["batch", "lib", "-o", str(tmp_path), "-q"]) == 1
    lines = [x for x in capsys.readouterr().out.splitlines() if x.startswith("  failed: ")]
    assert lines == [
        "  failed: lib/a.obj: analysis took longer than 15 s (--timeout): stopped and its "
        "worker restarted; --resume with a larger --timeout tries it again",
        "  failed: lib/b.obj: the file is empty",
    ]


def test_a_running_scheduler_by_address(tmp_path: Path, library: dict[str, Path]) -> None:
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
        host="127.0.0.1", memory_limit=WORKER_MEMORY,
    ) as cluster:  # fmt: skip
        address = cluster.scheduler_address
        res = run_batch([library["snake"], library["empty"]], tmp_path, scheduler=address,
                        progress=False)  # fmt: skip
    assert res.engine == f"dask ({address})"
    assert [r["status"] for r in res.rows] == ["ok", "failed"]


def test_unreachable_scheduler_says_what_to_do(
    tmp_path: Path, library: dict[str, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(batch, "CONNECT_TIMEOUT_S", 1)
    with pytest.raises(OSError, match=r"^cannot reach the Dask scheduler at tcp://127.0.0.1:9 "):
        run_batch([library["snake"]], tmp_path, scheduler="tcp://127.0.0.1:9", progress=False)


def test_inputs_folders_globs_and_files(tmp_path: Path) -> None:
    lib = tmp_path / "lib"
    (lib / "sub").mkdir(parents=True)
    (lib / ".hidden").mkdir()
    for p in ("b.obj", "a.STL", "sub/c.ply", ".hidden/d.obj", ".e.obj", "notes.txt"):
        (lib / p).write_text("x")
    out = lib / "out"
    (out / "x").mkdir(parents=True)
    (out / "x" / "copy.obj").write_text("x")
    files, notes = expand_inputs(
        [lib, str(lib / "sub" / "*.ply"), lib / "notes.txt", str(tmp_path / "*.off")], exclude=out
    )
    assert [Path(s).relative_to(lib).as_posix() for s, _ in files] == [
        "a.STL", "b.obj", "sub/c.ply", "notes.txt"
    ]  # fmt: skip
    assert notes == [f"{tmp_path / '*.off'}: the pattern matches no mesh file"]
    with pytest.raises(ValueError, match=r"^no mesh file to analyse: .*matches no mesh file$"):
        run_batch([str(tmp_path / "*.off")], tmp_path / "o", progress=False)


def test_cli_prints_the_failures_and_exits_1(
    tmp_path: Path, library: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    argv = ["batch", str(library["snake"]), str(library["empty"]), "-o", str(out), "-q"]
    assert cli.main([*argv, "--workers", "1"]) == 1
    text = capsys.readouterr().out
    assert f"  failed: {library['empty']}: the file is empty" in text
    assert "batch: 2 inputs: 1 analysed, 1 failed (0 done before, 2 run now on dask" in text
    assert cli.main([*argv, "--resume"]) == 1
    assert "(2 done before, 0 run now on nothing to do)" in capsys.readouterr().out
    assert cli.main([*argv, "--workers", "0"]) == 1
    assert capsys.readouterr().err == "handhold: error: --workers must be at least 1, got 0\n"


def test_report_in_chromium(batch_run: Any) -> None:
    """The page opens in a real Chromium: one row per input, thumbnails load, a header
    click sorts."""
    sync_api = pytest.importorskip("playwright.sync_api")  # make test installs it
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:  # as tests/e2e: make test installs Debian's chromium
        missing = "chromium not found: the batch report's browser test is skipped"
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(missing + " (CI=true: it must run)")
        pytest.skip(missing)
    res, out = batch_run
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        page = browser.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto((out / "index.html").as_uri())
        page.wait_for_load_state("load")
        assert page.locator("#results tbody tr").count() == len(res.rows)
        loaded = page.eval_on_selector_all(
            "#results img", "imgs => imgs.map(i => i.complete && i.naturalWidth > 0)"
        )
        assert loaded == [True] * 4
        page.click("#results th:text-is('faces')")
        faces = page.eval_on_selector_all(
            "#results tbody tr td:nth-child(5)", "tds => tds.map(t => t.textContent)"
        )
        numbers = [int(x) for x in faces if x]
        assert numbers == sorted(numbers) and len(numbers) == 5  # 4 good + the open teapot
        browser.close()
    assert errors == []
