"""The scheduler's waits: events with timeouts, actions, several at once, time; nothing lost."""

from __future__ import annotations

from typing import Any

import pytest
from handhold.sim import (
    AnimFinished,
    AnimStarted,
    EventBus,
    EventLog,
    EventPattern,
    Scheduler,
    UserEvent,
    Wait,
    generator_task,
)


class World:
    """A bus and a clock the tests move by hand."""

    def __init__(self) -> None:
        self.bus = EventBus()
        self.t = 0.0
        self.sched = Scheduler(self.bus, now=lambda: self.t)

    def step(self, dt: float = 0.25, *events: Any) -> None:
        self.t += dt
        for e in events:
            self.bus.emit(e)
        self.sched.run_ready()


class Action:
    def __init__(self) -> None:
        self.status = "running"


FIN = EventPattern("AnimFinished", (("animation", "Turn"), ("object", "wheel")))


def test_wait_for_an_event_and_for_time() -> None:
    w = World()
    got: list[Any] = []

    def task():  # type: ignore[no-untyped-def]
        got.append((yield Wait.time(0.5)))
        got.append((yield Wait.event(FIN)))
        got.append(w.t)

    w.sched.add(generator_task("t", task()), follows=["wheel"])
    w.sched.run_ready()
    w.step(0.25)
    assert got == []
    w.step(0.25)
    assert got == [True]
    w.step(0.25, AnimFinished(0.75, "door", "Turn"))
    assert len(got) == 1
    w.step(0.25, AnimFinished(1.0, "wheel", "Turn"))
    assert got[1] == (0, AnimFinished(1.0, "wheel", "Turn")) and got[2] == 1.0
    assert w.sched.running == 0


def test_an_event_before_the_wait_is_not_lost() -> None:
    w = World()
    got: list[Any] = []

    def task():  # type: ignore[no-untyped-def]
        # the event happens while the task runs, before it waits for it
        w.bus.emit(AnimFinished(w.t, "wheel", "Turn"))
        got.append((yield Wait.event(FIN)))

    w.sched.add(generator_task("t", task()), follows=["wheel"])
    w.sched.run_ready()
    w.sched.run_ready()
    assert got == [(0, AnimFinished(0.0, "wheel", "Turn"))]


def test_timeout_any_all_and_actions() -> None:
    w = World()
    a, b = Action(), Action()
    got: list[Any] = []

    def task():  # type: ignore[no-untyped-def]
        got.append((yield Wait.event(FIN, timeout_s=0.5)))
        got.append((yield Wait((a, FIN), "any")))
        got.append((yield Wait((a, b), "all", timeout_s=10.0)))
        got.append((yield Wait((b, FIN), "all", timeout_s=0.5)))

    w.sched.add(generator_task("t", task()), follows=["wheel"])
    w.sched.run_ready()
    w.step(0.5)
    assert got == [(None, None)]
    a.status = "done"
    w.step()
    assert got[1] == (0, a)
    w.step()
    assert len(got) == 2
    b.status = "failed"
    w.step()
    assert got[2] == [a, b]
    w.step(0.5)
    assert got[3] is None  # b ended but FIN never came


def test_next_event_takes_every_event_about_the_followed_in_order() -> None:
    w = World()
    got: list[str] = []

    def task():  # type: ignore[no-untyped-def]
        for _ in range(3):
            _, e = yield Wait((), "any", None, next_event=True)
            got.append(type(e).__name__ + ":" + e.object)

    w.sched.add(generator_task("t", task()), follows=["wheel"])
    w.sched.run_ready()
    w.step(
        0.25,
        AnimStarted(0.25, "wheel", "Turn"),
        AnimStarted(0.25, "door", "Open"),
        AnimFinished(0.25, "wheel", "Turn"),
        AnimStarted(0.25, "wheel", "Turn"),
    )
    assert got == ["AnimStarted:wheel", "AnimFinished:wheel", "AnimStarted:wheel"]


def test_user_events_need_no_subject() -> None:
    w = World()
    got: list[Any] = []
    alarm = EventPattern("UserEvent", (("name", "Alarm"),))

    def listener():  # type: ignore[no-untyped-def]
        got.append((yield Wait.event(alarm)))

    def sender():  # type: ignore[no-untyped-def]
        yield Wait.time(0.25)
        w.bus.emit(UserEvent(w.t, "Alarm", (("level", 3),)))

    w.sched.add(generator_task("l", listener()))
    w.sched.add(generator_task("s", sender()))
    w.sched.run_ready()
    w.step()
    assert got == [(0, UserEvent(0.25, "Alarm", (("level", 3),)))]
    assert EventLog.records([got[0][1]]) == [
        {"type": "UserEvent", "time_s": 0.25, "name": "Alarm", "level": 3}
    ]


def test_a_python_task_that_raises_fails_alone() -> None:
    w = World()
    ended: list[str | None] = []

    def bad():  # type: ignore[no-untyped-def]
        yield Wait.time(0.25)
        raise RuntimeError("oops")

    def good():  # type: ignore[no-untyped-def]
        yield Wait.time(0.5)

    w.sched.add(generator_task("bad", bad()), on_end=ended.append)
    w.sched.add(generator_task("good", good()), on_end=ended.append)
    w.sched.run_ready()
    w.step()
    w.step()
    assert ended[0] is not None and ended[0].endswith("RuntimeError: oops")
    assert ended[0].startswith("test_sim_scheduler.py:")
    assert ended[1] is None


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({}, "a wait needs something to wait for"),
        ({"timeout_s": -1.0}, "a timeout is a number of seconds >= 0"),
        ({"items": ("x",)}, "cannot wait for 'x'"),
    ],
)
def test_bad_waits(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Wait(**kwargs)
