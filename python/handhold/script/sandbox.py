"""The Lua 5.4 sandbox: one script, one Lua state, Handhold's API and nothing else.

Each script runs in its own Lua state (lupa's ``lua54`` runtime) with a memory cap, as a
coroutine whose every wait yields to the :class:`~handhold.sim.Scheduler`. The state is
built by ``prelude.lua`` (next to this file), which gives the script only Handhold's API
and the safe parts of the base, ``string``, ``table``, ``math`` and ``utf8`` libraries: no
``io``, ``os``, ``require``, ``load``, ``dofile``, ``debug``, ``collectgarbage`` or
``string.dump``, and scripts are compiled from text only (never bytecode). The Python side
(:class:`~handhold.script.api.ScriptHost`) is reached through one function the script cannot
see, which takes and returns plain values: no Python object ever enters the script's
world, and lupa's attribute access to Python objects is switched off besides.

Limits (:class:`ScriptLimits`): an instruction budget per simulation step and a time
limit per step (the CPU time of the simulation's thread, less the time spent in Handhold's
own calls: a busy machine that preempts the simulation does not stop its scripts),
checked by a count hook set on the script's coroutine and on every coroutine it creates;
a memory cap for the whole state; a bound on the cost of a Lua pattern search
(backtracking patterns run inside one C call, where no hook can stop them).
A script that passes a limit or raises an error stops with ``name:line: message`` (a
:class:`~handhold.sim.TaskFailed`); the simulation and the other scripts go on.

Why lupa and Lua 5.4 rather than Luau through mlua in the Rust core: scripts drive Python
objects (the scene graph, the humans' actions, the scheduler), so a Python binding keeps
every call in one process and one language with no FFI layer to write and keep in step;
lupa ships wheels that bundle Lua 5.4 itself (nothing to build, nothing on the system),
gives a per-state memory cap, and Lua 5.4 coroutines yield across ``pcall`` and metamethods,
which the paper's ``WaitUntilEvent`` style needs. Luau's stronger built-in sandbox
(read-only globals, interrupts) would cost a Rust<->Python bridge for every API call; the
escapes Luau closes by design are closed here by the prelude and tested one by one
(``tests/test_script_sandbox.py``).
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from importlib import resources
from typing import Any, Final

import lupa.lua54 as lua54

from handhold.sim import TaskFailed, Wait, event_record

__all__ = ["LuaScript", "ScriptLimits", "check_syntax"]


@dataclass(frozen=True)
class ScriptLimits:
    """The sandbox's limits, per script.

    Attributes
    ----------
    instructions_per_step : int
        Lua VM instructions one script may run in one simulation step (1 000 000, about
        10-30 ms of pure Lua: far above what a behaviour needs between two waits, far
        below a frame's worth of a hung loop at 60 Hz).
    cpu_s_per_step : float
        CPU seconds one script may run in one step (0.25 s: stops loops made of slow
        library calls, which use few instructions, well within a second). Measured on the
        simulation's thread, so time the machine gives to other processes does not count
        (on a loaded 2-core machine a wall clock stopped healthy scripts).
    memory_bytes : int
        The Lua state's memory cap (32 MiB; the API and the libraries need about 0.1 MiB).
    hook_every : int
        How many instructions pass between two checks of the limits (100: with the
        memory cap, a loop of the slowest library calls on the largest strings the cap
        allows still meets a check every 0.5 s or so).
    max_prints : int
        ``print`` lines kept in the event log per script (the rest are dropped).
    seed : int
        ``math.random``'s seed, so runs repeat.
    """

    instructions_per_step: int = 1_000_000
    cpu_s_per_step: float = 0.25
    memory_bytes: int = 32 << 20
    hook_every: int = 100
    max_prints: int = 1000
    seed: int = 0

    def __post_init__(self) -> None:
        if self.instructions_per_step < self.hook_every or self.hook_every < 1:
            raise ValueError("instructions_per_step must be at least hook_every (>= 1)")
        if not self.cpu_s_per_step > 0:
            raise ValueError("cpu_s_per_step must be > 0")
        if self.memory_bytes < 1 << 20:
            raise ValueError("memory_bytes must be at least 1 MiB (the API needs room)")


_PRELUDE: Final = resources.files("handhold.script").joinpath("prelude.lua").read_text("utf-8")


def _no_attributes(obj: object, name: object, is_setting: bool) -> Any:
    raise AttributeError("scripts cannot reach Python objects")


def _runtime(memory_bytes: int | None) -> Any:
    return lua54.LuaRuntime(
        register_eval=False,
        register_builtins=False,
        unpack_returned_tuples=True,
        attribute_filter=_no_attributes,
        max_memory=memory_bytes,
    )


def check_syntax(source: str, *, name: str = "script.lua") -> str | None:
    """The syntax error of a Lua script (``name:line: message``), or None when it parses.

    Examples
    --------
    >>> check_syntax("Wheel.Turned = true")
    >>> check_syntax("repeat\\n  x = 1\\n", name="turn.lua")
    "turn.lua:3: 'until' expected (to close 'repeat' at line 1) near <eof>"
    """
    lua = _runtime(16 << 20)
    compile_ = lua.eval(
        'function(src, name) local f, err = load(src, "@" .. name, "t", {}) return err end'
    )
    try:
        err = compile_(source, name)
    except lua54.LuaMemoryError:
        return f"{name}: the script is too large to compile"
    return None if err is None else str(err)


class LuaScript:
    """One Lua script as a :class:`~handhold.sim.Task`.

    Parameters
    ----------
    source : str
        The script's text.
    name : str
        How errors name it: ``wheel.xml#TurnWheel.lua``, ``turn.lua`` ...
    host : callable
        ``host(op, *args)``: the API's Python side (:class:`~handhold.script.api.ScriptHost`
        makes one); returns ``(True, results...)`` or ``(False, message)``.
    bindings : dict of str to str
        Globals the script starts with: ``{"Human": "human:bob", "Wheel": "object:wheel"}``.
    limits : ScriptLimits

    Raises
    ------
    ValueError
        If the script does not parse (the message is ``name:line: message``).
    """

    def __init__(
        self,
        source: str,
        *,
        name: str,
        host: Any,
        bindings: dict[str, str],
        limits: ScriptLimits | None = None,
    ) -> None:
        self.name = name
        self.limits = limits or ScriptLimits()
        self.error: str | None = None
        lim = self.limits
        self._lua = _runtime(lim.memory_bytes)
        build = self._lua.eval('function(src) return load(src, "=(handhold)", "t")() end')(_PRELUDE)
        table = self._lua.table_from(
            {
                "instructions": lim.instructions_per_step,
                "hook_every": lim.hook_every,
                "wall_s": lim.cpu_s_per_step,
                "max_prints": lim.max_prints,
                "seed": lim.seed,
                "bindings": self._lua.table_from(bindings),
            }
        )
        self._host = host
        host.table_from = self._lua.table_from
        got = build(host, time.thread_time, source, name, table)
        if isinstance(got, tuple):  # nil, the syntax error
            raise ValueError(str(got[1]))
        self._step = got
        self._frame = 0
        self._table_from = self._lua.table_from
        self._started = False

    def begin_step(self) -> None:
        """A new simulation step: the instruction budget and the time limit start again."""
        self._frame += 1

    def _lua_result(self, result: Any) -> Any:
        """A scheduler result as the Lua side wants it (see prelude.lua's waits)."""
        tf = self._table_from
        if result is True or result is None:
            return tf({"ok": result is True})
        if isinstance(result, list):
            return tf({"ok": True, "values": tf([self._value(v) for v in result])})
        index, value = result
        if index is None:
            return tf({})
        return self._value(value, index + 1)

    def _value(self, value: Any, index: int | None = None) -> Any:
        tf = self._table_from
        out: dict[str, Any] = {} if index is None else {"index": index}
        aid = self._host.action_id(value)
        if aid is not None:
            out["action"] = aid
        else:
            out["event"] = tf(event_record(value), recursive=True)
        return tf(out)

    def resume(self, result: Any) -> Wait | None:
        """Run the script until its next wait (returned) or its end (None)."""
        if self.error is not None:
            raise TaskFailed(self.error)
        try:
            r = self._step(self._lua_result(result) if self._started else None, self._frame)
        except lua54.LuaMemoryError:
            r = ("error", f"{self.name}: not enough memory")
        except lua54.LuaError as exc:
            r = ("error", f"{self.name}: {str(exc).splitlines()[0]}")
        self._started = True
        if not isinstance(r, tuple):
            r = (r,)
        status = r[0]
        if status == "done":
            self._close()
            return None
        if status == "error":
            message = str(r[1])
            if "not enough memory" in message:
                message += f" (the script's memory cap is {self.limits.memory_bytes >> 20} MiB)"
            self.error = message
            self._close()
            raise TaskFailed(message)
        try:
            wait: Wait = self._host.wait_from_lua(*r[1:5])
            return wait
        except ValueError as exc:
            self.error = f"{self.name}: {exc}"
            raise TaskFailed(self.error) from exc

    def _close(self) -> None:
        # Lift the cap so that tearing down cannot fail, and let the state go.
        with contextlib.suppress(Exception):  # a runtime without a cap: nothing to lift
            self._lua.set_max_memory(0)
