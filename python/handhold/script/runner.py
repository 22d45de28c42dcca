"""Run many scripts on one simulation: Lua behaviours in the sandbox and trusted Python.

:class:`ScriptRunner` owns a :class:`~handhold.sim.Scheduler` over the scene's event bus.
Each step it advances the simulation one fixed step, then resumes every script whose wait
is over. A script that fails (an error, a limit) is reported as a
:class:`~handhold.sim.ScriptFailed` event with ``name:line: message``, its claims are
released, and the others go on.

Trusted Python scripts are generator functions taking a :class:`PyScript`; every wait is a
``yield from``, with the Lua API's verbs in snake case::

    def turn(s):
        human, wheel = s.human, s.object("wheel")
        human.walk_to(wheel["FrontPosition"])
        yield from s.wait_until_event(s.pattern("WalkReached", human=human.name))
        ...
"""

from __future__ import annotations

from collections.abc import Callable, Generator, Iterable
from typing import Any

from handhold.script.api import ScriptHost, SimulationLike
from handhold.script.sandbox import LuaScript, ScriptLimits
from handhold.sim import Event, EventPattern, ScriptFailed, Wait, generator_task

__all__ = ["PyScript", "ScriptRunner"]


class ScriptRunner:
    """Scripts on a simulation.

    Parameters
    ----------
    sim : SimulationLike
        The simulation (scene, humans, ``step()``).
    limits : ScriptLimits, optional
        The sandbox's limits for every Lua script.
    """

    def __init__(self, sim: SimulationLike, *, limits: ScriptLimits | None = None) -> None:
        from handhold.sim import Scheduler

        self.sim = sim
        self.scene = sim.scene
        self.limits = limits or ScriptLimits()
        self.scheduler = Scheduler(self.scene.events, now=lambda: self.scene.time_s)
        self.hosts: dict[int, ScriptHost] = {}
        self.failures: list[ScriptFailed] = []
        self._started = False
        self.scene.events.subscribe(self.failures.append, ScriptFailed)

    def _add(self, task: Any, host: ScriptHost, follows: Iterable[str]) -> int:
        def ended(message: str | None) -> None:
            if message is not None:
                host.release_all()

        tid = self.scheduler.add(task, follows=follows, on_end=ended)
        host.task_id = tid
        self.hosts[tid] = host
        return tid

    def add_lua(
        self,
        source: str,
        *,
        name: str,
        bindings: dict[str, str],
        limits: ScriptLimits | None = None,
    ) -> int:
        """Add a Lua script; ``bindings`` maps its globals to ``human:NAME`` or
        ``object:NAME`` (``{"Human": "human:bob", "Wheel": "object:wheel"}``).

        Raises
        ------
        ValueError
            If the script does not parse, or a binding names nothing in the scene.
        """
        actors, follows = self._check_bindings(bindings, name)
        host = ScriptHost(self.sim, self.scheduler, script=name, actors=actors)
        task = LuaScript(
            source, name=name, host=host, bindings=bindings, limits=limits or self.limits
        )
        return self._add(task, host, follows)

    def _check_bindings(self, bindings: dict[str, str], name: str) -> tuple[list[str], list[str]]:
        actors, follows = [], []
        for glob, what in bindings.items():
            kind, _, target = what.partition(":")
            if kind == "human":
                if target not in self.sim.humans:
                    raise ValueError(f"{name}: {glob} names no human of the scene: {target!r}")
                actors.append(target)
            elif kind == "object":
                self.scene.instance(target)
            else:
                raise ValueError(
                    f"{name}: binding {glob}={what!r} must be human:NAME or object:NAME"
                )
            follows.append(target)
        return actors, follows

    def add_behaviour(
        self, obj: str, behaviour: str, *, human: str, limits: ScriptLimits | None = None
    ) -> int:
        """Run behaviour ``behaviour`` of instance ``obj`` with ``human`` as its actor: the
        script sees ``Human``, the object under its definition's name (``Wheel``) and
        ``Self``."""
        inst = self.scene.instance(obj)
        b = inst.definition.behaviour(behaviour)
        where = inst.definition.source.name if inst.definition.source else inst.definition.name
        return self.add_lua(
            b.script,
            name=f"{where}#{b.name}",
            bindings={
                "Human": f"human:{human}",
                inst.definition.name: f"object:{obj}",
                "Self": f"object:{obj}",
            },
            limits=limits,
        )

    def add_python(
        self,
        fn: Callable[[PyScript], Generator[Wait, Any, Any]],
        *,
        human: str,
        name: str | None = None,
    ) -> int:
        """Add a trusted Python script: ``fn(PyScript)`` returning a generator."""
        label = str(name or getattr(fn, "__name__", "script"))
        actors, follows = self._check_bindings({"Human": f"human:{human}"}, label)
        host = ScriptHost(self.sim, self.scheduler, script=label, actors=actors)
        return self._add(generator_task(label, fn(PyScript(host, human))), host, follows)

    def step(self) -> None:
        """One simulation step, then every script that can go on."""
        if not self._started:
            self._started = True
            self.scheduler.run_ready()
        self.sim.step()
        self.scheduler.run_ready()

    @property
    def running(self) -> int:
        """How many scripts have not ended."""
        return self.scheduler.running

    def run(self, until_s: float, *, progress: Callable[[float], None] | None = None) -> float:
        """Step until every script has ended or the scene reaches ``until_s``; returns the
        time reached. ``progress(t)`` is called after each step."""
        if not self._started:
            self._started = True
            self.scheduler.run_ready()
        while self.running and self.scene.time_s < until_s - 1e-9:
            self.sim.step()
            self.scheduler.run_ready()
            if progress is not None:
                progress(self.scene.time_s)
        return self.scene.time_s


# ---- trusted Python scripts ---------------------------------------------------------------


class PyRef:
    """A named part of an object (position, hand target, animation, slot ...)."""

    def __init__(self, obj: str, name: str, kind: str, hand: str | None) -> None:
        self.object, self.name, self.kind, self.hand = obj, name, kind, hand

    def __repr__(self) -> str:
        return f"{self.object}.{self.name}"


class PyObject:
    """An object instance as a Python script sees it: ``obj["LeftHand"]``, ``obj.get()``."""

    def __init__(self, host: ScriptHost, name: str) -> None:
        self._host, self.name = host, name
        self._parts = {n: (k, h) for k, n, h in _parts(host, name)}

    def __getitem__(self, part: str) -> PyRef:
        kind, hand = self._parts[part]
        return PyRef(self.name, part, kind, None if hand == "-" else hand)

    def start_anim(self, animation: str) -> None:
        _ok(self._host("start_anim", self.name, animation))

    def get(self, attribute: str) -> Any:
        return _ok(self._host("get_attribute", self.name, attribute))[0]

    def set(self, attribute: str, value: Any) -> None:
        _ok(self._host("set_attribute", self.name, attribute, value))


def _parts(host: ScriptHost, name: str) -> list[tuple[str, str, str]]:
    text = _ok(host("describe", name))[0]
    return [(a, b, c) for a, b, c in (line.split(" ") for line in text.splitlines())]


def _ok(r: tuple[Any, ...]) -> tuple[Any, ...]:
    if not r[0]:
        raise ValueError(r[1])
    return r[1:]


class PyHuman:
    """The script's human: the Lua verbs in snake case, each returning the action handle."""

    def __init__(self, host: ScriptHost, name: str) -> None:
        self._host, self.name = host, name

    def _place(self, target: Any) -> tuple[str, str, str]:
        if isinstance(target, PyRef):
            return target.kind, target.object, target.name
        if isinstance(target, PyObject):
            return "object", target.name, ""
        x, y, z = (float(v) for v in target)
        return "point", f"{x!r} {y!r} {z!r}", ""

    def _act(self, *call: Any) -> Any:
        aid = _ok(self._host(*call))[0]
        return self._host.actions[aid]

    def walk_to(self, target: Any) -> Any:
        return self._act("walk_to", self.name, *self._place(target))

    def look_at(self, target: Any) -> Any:
        return self._act("look_at", self.name, *self._place(target))

    def reach(self, target: PyRef, hand: str | None = None) -> Any:
        return self._act("reach", self.name, target.object, target.name, hand or target.hand)

    def new_reach_target(self, target: PyRef, hand: str | None = None) -> Any:
        return self._act(
            "new_reach_target", self.name, target.object, target.name, hand or target.hand
        )

    def grasp(self, region: PyRef, hand: str | None = None) -> Any:
        return self._act("grasp", self.name, region.object, region.name, hand or "")

    def release(self, hand: str) -> Any:
        return self._act("release", self.name, hand)

    def try_claim(self, ref: PyRef) -> Any:
        """The claim, or None when someone holds it."""
        cid = _ok(self._host("try_claim", self.name, ref.object, ref.kind, ref.name))[0]
        return None if cid is None else self._host.claims[cid]

    def release_claim(self, claim: Any) -> None:
        _ok(self._host("release_claim", claim.id))


class PyScript:
    """What a trusted Python script gets: its human, objects, patterns and waits.

    Every wait is a generator: ``event = yield from s.wait_until_event(pattern)``.
    """

    def __init__(self, host: ScriptHost, human: str) -> None:
        self._host = host
        self.human = PyHuman(host, human)

    @property
    def now(self) -> float:
        """The simulated time, seconds."""
        return self._host.op_now()

    def object(self, name: str) -> PyObject:
        """Instance ``name`` of the scene."""
        return PyObject(self._host, name)

    @staticmethod
    def pattern(type_: str, **fields: Any) -> EventPattern:
        """An event pattern: ``s.pattern("AnimFinished", object="wheel", animation="Turn")``."""
        return EventPattern(type_, tuple(sorted(fields.items())))

    def wait_until_event(
        self, *patterns: EventPattern, timeout_s: float | None = None
    ) -> Generator[Wait, Any, Event | None]:
        """The next event matching one of ``patterns`` (None at the timeout)."""
        _, event = yield Wait.event(*patterns, timeout_s=timeout_s)
        return event  # type: ignore[no-any-return]

    def wait_and_receive_event(
        self, timeout_s: float | None = None
    ) -> Generator[Wait, Any, Event | None]:
        """The next event about the script's human or the objects it uses."""
        _, event = yield Wait((), "any", timeout_s, next_event=True)
        return event  # type: ignore[no-any-return]

    def wait(self, seconds: float) -> Generator[Wait, Any, None]:
        """``seconds`` of simulated time."""
        yield Wait.time(seconds)

    def wait_all(
        self, *items: Any, timeout_s: float | None = None
    ) -> Generator[Wait, Any, list[Any] | None]:
        """Every event pattern and action of ``items`` (their events and actions; None at
        the timeout)."""
        return (yield Wait(tuple(items), "all", timeout_s))  # type: ignore[no-any-return]

    def wait_any(
        self, *items: Any, timeout_s: float | None = None
    ) -> Generator[Wait, Any, tuple[int | None, Any]]:
        """The first of ``items`` to happen: (index, event or action); (None, None) at the
        timeout."""
        return (yield Wait(tuple(items), "any", timeout_s))  # type: ignore[no-any-return]

    def claim(self, ref: PyRef, timeout_s: float | None = None) -> Generator[Wait, Any, Any]:
        """Wait until ``ref`` (a slot or hand target) is free, then claim it (None at the
        timeout)."""
        start = self.now
        while (claim := self.human.try_claim(ref)) is None:
            left = None if timeout_s is None else timeout_s - (self.now - start)
            if left is not None and left <= 0:
                return None
            free = self.pattern("ClaimChanged", object=ref.object, target=ref.name, new="free")
            yield Wait.event(free, timeout_s=left)
        return claim

    def send_event(self, name: str, **fields: Any) -> None:
        """Emit a :class:`~handhold.sim.UserEvent`."""
        flat = [x for kv in sorted(fields.items()) for x in kv]
        _ok(self._host("send_event", name, *flat))
