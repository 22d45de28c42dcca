"""The Lua sandbox refuses the escapes people know, and a bad script never stops the rest."""

from __future__ import annotations

import time

import pytest
from handhold.script import ScriptLimits, check_syntax
from handhold.script.runner import ScriptRunner
from handhold.sim import ScriptFailed, ScriptPrinted

from .script_double import DoubleSim


def run_one(
    source: str, *, seconds: float = 0.5, limits: ScriptLimits | None = None, name: str = "evil.lua"
) -> tuple[ScriptRunner, list[str]]:
    sim = DoubleSim()
    sim.add_human("bob")
    runner = ScriptRunner(sim, limits=limits)
    runner.add_lua(source, name=name, bindings={"Human": "human:bob"})
    runner.run(seconds)
    return runner, [f.message for f in runner.failures]


def printed(runner: ScriptRunner) -> list[str]:
    return [e.text for e in runner.scene.events.history if isinstance(e, ScriptPrinted)]


@pytest.mark.parametrize(
    "name",
    [
        "io",
        "os",
        "require",
        "load",
        "loadfile",
        "dofile",
        "debug",
        "package",
        "collectgarbage",
        "python",
        "loadstring",
        "_G",
    ],
)
def test_dangerous_globals_are_absent(name: str) -> None:
    runner, failures = run_one(f"print(type({name}))")
    assert failures == [] and printed(runner) == ["nil"]


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("print(string.dump)", "nil"),
        ('print(("").dump)', "nil"),
        ('print(getmetatable(""))', "false"),
        ("print(getmetatable(Human))", "locked"),
        # every value the script can see is plain Lua: no Python object (userdata) at all
        (
            "local n = 0 for k, v in pairs(_ENV) do if type(v) == 'userdata' then n = n + 1 end "
            "end print(n)",
            "0",
        ),
        ("print(pcall(function() return Human.__class__ end))", "true"),
    ],
)
def test_library_escapes_are_closed(source: str, expected: str) -> None:
    runner, failures = run_one(source)
    assert failures == []
    assert printed(runner)[0].split("\t")[0] == expected


@pytest.mark.parametrize(
    ("source", "message"),
    [
        # the plain endless loop
        (
            "local x = 0\nwhile true do\n  x = x + 1\nend",
            "evil.lua:3: stopped: more than 1000000 instructions in one simulation step",
        ),
        # an endless loop that catches the stop with pcall, again and again
        (
            "while true do\n  pcall(function() while true do end end)\nend",
            "evil.lua:2: stopped: more than 1000000 instructions",
        ),
        (
            "while true do\n  xpcall(function() while true do end end,\n"
            "    function() return 1 end)\nend",
            "evil.lua:2: stopped: more than 1000000 instructions",
        ),
        # a loop hidden in a coroutine the script made (a new thread has no hook of its own)
        (
            "local co = coroutine.wrap(function()\n  while true do end\nend)\nco()",
            "evil.lua:2: stopped: more than 1000000 instructions",
        ),
        (
            "local co = coroutine.create(function() while true do end end)\n"
            "while true do coroutine.resume(co) end",
            "evil.lua:1: stopped: more than 1000000 instructions",
        ),
        # memory: string.rep bombs and huge tables hit the cap
        ("local s = string.rep('x', 2^30)", "evil.lua:1: not enough memory"),
        (
            "local s = ('x'):rep(2^20)\nlocal t = {}\nfor i = 1, 1e6 do t[i] = s .. i end",
            "evil.lua:3: not enough memory",
        ),
        ("local t = {}\nfor i = 1, 1e9 do t[i] = {i, i, i} end", "evil.lua:"),
        # deep recursion
        ("local function f(n) return 1 + f(n + 1) end\nf(1)", "evil.lua:1: "),
        # metamethod recursion through C
        (
            "local t = setmetatable({}, {})\n"
            "getmetatable(t).__index = function(s, k) return s[k] end\n"
            "return t.x",
            "evil.lua:2:",
        ),
        # finalizers would run outside the script's limits
        (
            "setmetatable({}, {__gc = function() while true do end end})",
            "evil.lua:1: setmetatable: __gc metamethods are not allowed",
        ),
        # yielding to the scheduler by hand
        ("coroutine.yield('anything')", "evil.lua:1: coroutine.yield in the script's own body"),
        # waiting from inside a coroutine of its own
        (
            "coroutine.wrap(function() Wait(1) end)()",
            "evil.lua:1: waits are for the script's own body",
        ),
        # a pattern that backtracks for years inside one C call
        (
            "local s = ('a'):rep(1e5)\nlocal i = s:find(('.-'):rep(12) .. 'b')",
            "evil.lua:2: string.find: the pattern",
        ),
        ("local f = load('return 1')()", "evil.lua:1: attempt to call a nil value (global 'load')"),
        ("Human:WalkTo(nil)", "evil.lua:1: WalkTo: expected a position"),
        ("error('my own message')", "evil.lua:1: my own message"),
    ],
)
def test_escapes_and_bombs_are_stopped(source: str, message: str) -> None:
    start = time.thread_time()
    _, failures = run_one(source)
    assert time.thread_time() - start < 3.0
    assert len(failures) == 1, failures
    assert failures[0].startswith(message), failures[0]


def test_an_endless_loop_stops_within_a_second_and_the_others_go_on() -> None:
    sim = DoubleSim()
    sim.add_human("bob")
    sim.add_human("ann")
    runner = ScriptRunner(sim)
    runner.add_lua(
        "Wait(0.1)\nwhile true do\nend", name="hang.lua", bindings={"Human": "human:bob"}
    )
    runner.add_lua(
        "for i = 1, 30 do Wait(0.05) end\nprint('done', Now())",
        name="good.lua",
        bindings={"Human": "human:ann"},
    )
    start = time.thread_time()
    runner.run(5.0)
    assert time.thread_time() - start < 1.0 + 1.0  # CPU s; the loop stops well under 1 s
    assert [(f.script, f.message) for f in runner.failures] == [
        (
            "hang.lua",
            "hang.lua:2: stopped: more than 1000000 instructions in one simulation "
            "step (an endless loop?)",
        )
    ]
    assert printed(runner) == ["done\t1.5"]


def test_a_slow_loop_of_library_calls_is_stopped_by_the_time_limit() -> None:
    limits = ScriptLimits(cpu_s_per_step=0.2, instructions_per_step=10**9)
    start = time.thread_time()
    _, failures = run_one(
        "local s = ('x'):rep(2^22)\nwhile true do\n  local u = s:upper()\nend", limits=limits
    )
    assert time.thread_time() - start < 1.0
    assert len(failures) == 1 and failures[0].startswith(
        "evil.lua:3: stopped: ran for more than 0.20 s of CPU time"
    )


def test_memory_cap_leaves_the_process_alone() -> None:
    _, failures = run_one(
        "local t = {} for i = 1, 100 do t[i] = ('y'):rep(2^20) .. i end",
        limits=ScriptLimits(memory_bytes=8 << 20),
    )
    assert failures == ["evil.lua:1: not enough memory (the script's memory cap is 8 MiB)"]


def test_bytecode_is_never_loaded() -> None:
    # scripts are compiled as text only: a binary chunk is refused as a syntax error
    assert check_syntax("\x1bLua\x54\x00", name="b.lua") is not None
    assert "attempt to load a binary chunk" in str(check_syntax("\x1bLuaT", name="b.lua"))


@pytest.mark.parametrize(
    ("source", "error"),
    [
        ("Human:WalkTo(Wheel.FrontPosition)", None),
        ("repeat\n  x = 1\n", "s.lua:3: 'until' expected (to close 'repeat' at line 1) near <eof>"),
        ("if x then", "s.lua:1: 'end' expected near <eof>"),
        ("x = = 1", "s.lua:1: unexpected symbol near '='"),
    ],
)
def test_check_syntax(source: str, error: str | None) -> None:
    assert check_syntax(source, name="s.lua") == error


def test_a_failed_script_is_an_event_with_its_message() -> None:
    runner, _ = run_one("Wait(0.2)\nlocal x = nil + 1")
    failed = [e for e in runner.scene.events.history if isinstance(e, ScriptFailed)]
    assert [(round(e.time_s, 3), e.message) for e in failed] == [
        (0.2, "evil.lua:2: attempt to perform arithmetic on a nil value")
    ]


def test_the_papers_dot_calls_work_as_lua_method_calls() -> None:
    runner, failures = run_one(
        "local a = Human.WalkTo({1, 0, 1})\nlocal b = Human:WalkTo({1, 0, 1})\n"
        "print(a:Status(), b:Status(), Human.Position[1])"
    )
    assert failures == []
    assert printed(runner) == ["failed\trunning\t0.0"]
