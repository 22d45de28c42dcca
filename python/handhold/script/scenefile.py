"""Scene files: smart objects and humans placed in one TOML file, with their scripts.

Format (``*.scene.toml``, all lengths in metres, rotations ``x y z w``)::

    [run]
    duration_s = 20.0          # stop here if the scripts have not all ended (default 60)
    step_s = 0.016666666666667 # the simulation step (default 1/60)
    reach_starts_per_step = 2  # optional: at most this many reaches start in one step, the
                               # rest in the next steps (evens out a crowd's frames)

    [objects.wheel]            # an instance name
    file = "wheel.xml"         # a smart object, relative to this file's folder
    position = [0.0, 1.05, 0.0]
    rotation = [0.0, 0.0, 0.0, 1.0]

    [humans.ann]
    position = [0.3, 0.0, 2.0] # on the floor
    facing = [0.0, 0.0, -1.0]  # optional (default +Z)
    body = "p50-female"        # a body preset (handhold.human.PRESETS), or
    # stature_m = 1.75         # a body of this stature
    behaviour = "wheel.TurnWheel"   # run an object's behaviour with ann as its Human ...

    [humans.bob]
    position = [-0.6, 0.0, 2.0]
    script = "turn.lua"        # ... or a Lua file (relative to this folder) ...
    bindings = { Wheel = "wheel" }  # ... whose globals name objects (Human is bob)

Every path stays inside the file's folder: an absolute path or one that climbs out with
``..`` (or through a symbolic link) is refused. Unknown keys, wrong types and names that
match nothing are refused with ``file: [table] key: what was expected``.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from handhold._io import OutsideFolderError, resolve_inside

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["HumanSpec", "ObjectSpec", "SceneFileError", "SceneSpec", "load_scene_file"]

#: Scene files larger than this are refused before parsing (a scene is a few KiB).
MAX_SCENE_BYTES: Final = 1 << 20
DEFAULT_DURATION_S: Final = 60.0


class SceneFileError(ValueError):
    """A scene file that cannot be used; the message says where and what was expected."""


@dataclass(frozen=True)
class ObjectSpec:
    name: str
    file: Path
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class HumanSpec:
    name: str
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    stature_m: float | None = None
    body: str | None = None
    facing: tuple[float, float, float] | None = None
    behaviour: tuple[str, str] | None = None
    script: Path | None = None
    source: str | None = None
    bindings: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class SceneSpec:
    path: Path
    duration_s: float
    step_s: float
    objects: list[ObjectSpec]
    humans: list[HumanSpec]
    reach_starts_per_step: int | None = None


def _floats(where: str, v: Any, n: int) -> tuple[float, ...]:
    if not (
        isinstance(v, list)
        and len(v) == n
        and all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
    ):
        raise SceneFileError(f"{where}: expected a list of {n} numbers, got {v!r}")
    out = tuple(float(x) for x in v)
    if not all(math.isfinite(x) for x in out):
        raise SceneFileError(f"{where}: the numbers must be finite, got {v!r}")
    return out


def _keys(where: str, table: Any, allowed: set[str]) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise SceneFileError(f"{where}: expected a table, got {table!r}")
    extra = sorted(set(table) - allowed)
    if extra:
        raise SceneFileError(
            f"{where}: unknown key{'s' if len(extra) > 1 else ''} {', '.join(extra)}; "
            f"expected {', '.join(sorted(allowed))}"
        )
    return table


def _path(folder: Path, where: str, ref: Any, allow_outside: bool) -> Path:
    if not isinstance(ref, str) or not ref:
        raise SceneFileError(f"{where}: expected a file name, got {ref!r}")
    try:
        p = resolve_inside(folder, ref, what=where, allow_outside=allow_outside)
    except OutsideFolderError as exc:
        raise SceneFileError(str(exc)) from None
    if not p.is_file():
        raise SceneFileError(f"{where}: file {ref!r} not found (looked for {p})")
    return p


def load_scene_file(path: str | os.PathLike[str], *, allow_outside: bool = False) -> SceneSpec:
    """Read and check a scene file (see the module docstring for the format).

    Raises
    ------
    SceneFileError
        With ``file: [table] key: message`` for every kind of mistake.
    """
    p = Path(path)
    where = os.fspath(path)
    try:
        data = p.read_bytes()[: MAX_SCENE_BYTES + 1]
    except OSError as exc:
        raise SceneFileError(f"{where}: cannot read the scene file: {exc.strerror}") from None
    if len(data) > MAX_SCENE_BYTES:
        raise SceneFileError(f"{where}: larger than {MAX_SCENE_BYTES} bytes; a scene file is small")
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise SceneFileError(
            f"{where}: not UTF-8 text ({exc.reason} at byte {exc.start})"
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneFileError(f"{where}: not valid TOML: {exc}") from None
    _keys(where, doc, {"run", "objects", "humans"})
    run = _keys(
        f"{where}: [run]", doc.get("run", {}), {"duration_s", "step_s", "reach_starts_per_step"}
    )
    duration = run.get("duration_s", DEFAULT_DURATION_S)
    step = run.get("step_s", 1.0 / 60.0)
    for key, v in (("duration_s", duration), ("step_s", step)):
        if not (isinstance(v, int | float) and not isinstance(v, bool) and 0 < v < math.inf):
            raise SceneFileError(
                f"{where}: [run] {key}: expected a positive number of seconds, got {v!r}"
            )
    reach_starts = run.get("reach_starts_per_step")
    if reach_starts is not None:
        from handhold.sim import is_reach_start_budget  # only for a scene that sets it

        if not is_reach_start_budget(reach_starts):
            raise SceneFileError(
                f"{where}: [run] reach_starts_per_step: expected a whole number of reaches, "
                f"at least 1, got {reach_starts!r}"
            )
    folder = p.parent
    objects = []
    for name, t in _keys(
        f"{where}: [objects]", doc.get("objects", {}), set(doc.get("objects", {}))
    ).items():
        w = f"{where}: [objects.{name}]"
        _keys(w, t, {"file", "position", "rotation"})
        if "file" not in t:
            raise SceneFileError(f"{w}: file: missing; name the smart object's XML file")
        objects.append(
            ObjectSpec(
                name,
                _path(folder, f"{w} file", t["file"], allow_outside),
                _floats(f"{w} position", t.get("position", [0, 0, 0]), 3),  # type: ignore[arg-type]
                _floats(f"{w} rotation", t.get("rotation", [0, 0, 0, 1]), 4),  # type: ignore[arg-type]
            )
        )
    names = {o.name for o in objects}
    humans = []
    for name, t in _keys(
        f"{where}: [humans]", doc.get("humans", {}), set(doc.get("humans", {}))
    ).items():
        w = f"{where}: [humans.{name}]"
        _keys(w, t, {"position", "facing", "body", "stature_m", "behaviour", "script", "bindings"})
        body = t.get("body")
        if body is not None and not isinstance(body, str):
            raise SceneFileError(f"{w} body: expected a body preset name, got {body!r}")
        if body is not None and "stature_m" in t:
            raise SceneFileError(f"{w}: give body or stature_m, not both")
        facing = None if "facing" not in t else _floats(f"{w} facing", t["facing"], 3)
        if name in names:
            raise SceneFileError(f"{w}: the name {name!r} is already an object's; names are unique")
        stature = t.get("stature_m")
        if stature is not None and not (isinstance(stature, int | float) and 0.5 <= stature <= 2.5):
            raise SceneFileError(
                f"{w} stature_m: expected metres between 0.5 and 2.5, got {stature!r}"
            )
        behaviour = None
        script = source = None
        if "behaviour" in t and "script" in t:
            raise SceneFileError(f"{w}: give behaviour or script, not both")
        if "behaviour" in t:
            b = t["behaviour"]
            obj, _, bname = str(b).partition(".")
            if obj not in names or not bname:
                raise SceneFileError(
                    f"{w} behaviour: expected OBJECT.BEHAVIOUR with an object of this file "
                    f"({', '.join(sorted(names)) or 'none'}), got {b!r}"
                )
            behaviour = (obj, bname)
        if "script" in t:
            script = _path(folder, f"{w} script", t["script"], allow_outside)
            source = script.read_text("utf-8", errors="replace")
        bindings = _keys(f"{w} bindings", t.get("bindings", {}), set(t.get("bindings", {})))
        for glob, obj in bindings.items():
            if obj not in names:
                raise SceneFileError(f"{w} bindings: {glob} = {obj!r} names no object of this file")
        humans.append(
            HumanSpec(
                name,
                _floats(f"{w} position", t.get("position", [0, 0, 0]), 3),  # type: ignore[arg-type]
                None if stature is None else float(stature),
                body,
                facing,  # type: ignore[arg-type]
                behaviour,
                script,
                source,
                {str(k): str(v) for k, v in bindings.items()},
            )
        )
    return SceneSpec(p, float(duration), float(step), objects, humans, reach_starts)


def build_runner(spec: SceneSpec, make_sim: Any = None, *, limits: Any = None) -> Any:
    """Place the scene's objects and humans in a new simulation and add their scripts.

    ``make_sim(step_s)`` makes the simulation (default :class:`handhold.sim.Simulation`);
    its ``add_object(name, definition, position=, rotation=)`` and ``add_human(name, body,
    position=, facing=)`` place them. Returns the
    :class:`~handhold.script.runner.ScriptRunner`.
    """
    from handhold.human import Human
    from handhold.script.runner import ScriptRunner
    from handhold.sim import Simulation
    from handhold.smartobject import load as load_smart_object

    sim = (
        Simulation(step_s=spec.step_s, reach_starts_per_step=spec.reach_starts_per_step)
        if make_sim is None
        else make_sim(spec.step_s)
    )
    for o in spec.objects:
        sim.add_object(o.name, load_smart_object(o.file), position=o.position, rotation=o.rotation)
    for h in spec.humans:
        if h.stature_m is not None:
            body = Human.from_anthropometry(stature_m=h.stature_m)
        else:
            body = Human.preset(h.body or "p50-male")
        facing = {} if h.facing is None else {"facing": h.facing}
        sim.add_human(h.name, body, position=h.position, **facing)
    runner = ScriptRunner(sim, limits=limits)
    for h in spec.humans:
        if h.behaviour is not None:
            runner.add_behaviour(h.behaviour[0], h.behaviour[1], human=h.name)
        elif h.source is not None and h.script is not None:
            bindings = {"Human": f"human:{h.name}"}
            bindings.update({g: f"object:{o}" for g, o in h.bindings.items()})
            runner.add_lua(h.source, name=h.script.name, bindings=bindings)
    return runner
