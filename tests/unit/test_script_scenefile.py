"""Scene files: the wheel example runs; mistakes and paths outside the folder are refused."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from handhold.script.scenefile import SceneFileError, build_runner, load_scene_file
from handhold.sim import EventLog

from .script_double import DoubleSim

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "wheel"


class DoubleWithObjects(DoubleSim):
    def add_object(self, name, definition, **where):  # type: ignore[no-untyped-def]
        self.scene.add_object(name, definition, **where)


def double(step_s):  # type: ignore[no-untyped-def]
    return DoubleWithObjects(step_s=step_s)


def test_the_wheel_scene_runs_both_operators(tmp_path: Path) -> None:
    spec = load_scene_file(EXAMPLE / "wheel.scene.toml")
    assert [o.name for o in spec.objects] == ["wheel"] and [h.name for h in spec.humans] == [
        "ann",
        "bob",
    ]
    runner = build_runner(spec, double)
    runner.run(spec.duration_s)
    assert runner.failures == [] and runner.running == 0
    log = tmp_path / "events.jsonl"
    EventLog.write(log, runner.scene.events.history)
    with log.open() as f:
        records = EventLog.read(f)
    turned = [
        r["time_s"]
        for r in records
        if r["type"] == "AttribChanged" and r.get("attribute") == "Turned"
    ]
    assert len(turned) == 2


def write(folder: Path, text: str) -> Path:
    shutil.copy(EXAMPLE / "wheel.xml", folder / "wheel.xml")
    shutil.copy(EXAMPLE / "wheel.obj", folder / "wheel.obj")
    p = folder / "s.scene.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            '[objects.w]\nfile = "../wheel.xml"\n',
            "[objects.w] file '../wheel.xml' is outside the folder",
        ),
        (
            '[objects.w]\nfile = "/etc/passwd"\n',
            "[objects.w] file '/etc/passwd' is outside the folder",
        ),
        (
            '[objects.w]\nfile = "wheel.xml"\n[humans.a]\nscript = "../x.lua"\n',
            "[humans.a] script '../x.lua' is outside the folder",
        ),
        ('[objects.w]\nfile = "nope.xml"\n', "[objects.w] file: file 'nope.xml' not found"),
        ('[objects.w]\nfile = "wheel.xml"\ncolour = 3\n', "[objects.w]: unknown key colour"),
        (
            '[objects.w]\nfile = "wheel.xml"\nposition = [1, 2]\n',
            "[objects.w] position: expected a list of 3 numbers",
        ),
        ('[humans.a]\nbehaviour = "w.Turn"\n', "[humans.a] behaviour: expected OBJECT.BEHAVIOUR"),
        ("[run]\nduration_s = -1\n", "[run] duration_s: expected a positive number"),
        (
            "[run]\nreach_starts_per_step = 0\n",
            "[run] reach_starts_per_step: expected a whole number of reaches, at least 1, got 0",
        ),
        (
            "[run]\nreach_starts_per_step = 1.5\n",
            "[run] reach_starts_per_step: expected a whole number of reaches, at least 1, got 1.5",
        ),
        (
            "[run]\nreach_starts_per_step = true\n",
            "[run] reach_starts_per_step: expected a whole number of reaches, at least 1, got True",
        ),
        ("[objects.w\n", "not valid TOML"),
    ],
)
def test_bad_scene_files_are_refused(tmp_path: Path, text: str, message: str) -> None:
    p = write(tmp_path, text)
    with pytest.raises(SceneFileError) as err:
        load_scene_file(p)
    assert message in str(err.value)


def test_the_run_table_sets_the_reach_start_budget(tmp_path: Path) -> None:
    text = '[run]\nreach_starts_per_step = 2\n[objects.w]\nfile = "wheel.xml"\n'
    spec = load_scene_file(write(tmp_path, text))
    assert spec.reach_starts_per_step == 2
    assert build_runner(spec).sim.reach_starts_per_step == 2
    plain = load_scene_file(write(tmp_path, '[objects.w]\nfile = "wheel.xml"\n'))
    assert plain.reach_starts_per_step is None
    assert build_runner(plain).sim.reach_starts_per_step is None
