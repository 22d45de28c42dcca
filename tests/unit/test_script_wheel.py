"""The paper's Figure 5 runs as written on the wheel, and two humans share it by claims."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from handhold.scene import Scene
from handhold.script.runner import PyScript, ScriptRunner
from handhold.sim import EventLog, ScriptFailed
from handhold.smartobject import load as load_smart_object

from .script_double import DoubleSim, milestones, two_operators_in_turn

WHEEL = Path(__file__).resolve().parents[2] / "examples" / "wheel" / "wheel.xml"


def wheel_sim(humans: list[tuple[str, tuple[float, float, float]]]) -> DoubleSim:
    scene = Scene()
    scene.add_object("wheel", load_smart_object(WHEEL), position=(0, 1.05, 0))
    sim = DoubleSim(scene)
    for name, at in humans:
        sim.add_human(name, position=at)
    return sim


def test_figure5_event_order_hands_on_the_rim_and_turned() -> None:
    sim = wheel_sim([("bob", (0.3, 0.0, 2.0))])
    runner = ScriptRunner(sim)
    runner.add_behaviour("wheel", "TurnWheel", human="bob")
    gaps: list[float] = []
    turning = False
    last: dict[str, np.ndarray] = {}
    regrip: set[str] = set()

    def watch(t: float) -> None:
        nonlocal turning
        p = sim.scene.animation_progress("wheel", "Turn")
        turning = p is not None and p < 1.0
        if turning:
            h = sim.humans["bob"]
            for side, target in (("left", "LeftHand"), ("right", "RightHand")):
                goal = sim.scene.hand_target_in_world("wheel", target)[:3, 3]
                gap = float(np.linalg.norm(h.hands[side] - goal))
                # The target jumps one window back when the hand re-grips the rim (hand
                # over hand); the hand is off the rim until it is on the target again.
                if side in last and np.linalg.norm(goal - last[side]) > 0.02:
                    regrip.add(side)
                elif gap < 1e-9:
                    regrip.discard(side)
                last[side] = goal
                if side not in regrip:
                    gaps.append(gap)
            assert len(regrip) < 2, "both hands let go of the rim at once"

    runner.run(20.0, progress=watch)
    records = EventLog.records(sim.scene.events.history)
    assert runner.failures == []
    assert runner.running == 0
    assert milestones(records, "bob") == [
        "claim:claimed",
        "WalkReached",
        "ReachReached:left",
        "ReachReached:right",
        "AnimStarted",
        "AnimFinished",
        "Turned=True",
        "claim:free",
    ] or milestones(records, "bob") == [
        "claim:claimed",
        "WalkReached",
        "ReachReached:right",
        "ReachReached:left",
        "AnimStarted",
        "AnimFinished",
        "Turned=True",
        "claim:free",
    ]
    assert sim.scene.instance("wheel").attributes["Turned"] is True
    # the hands followed the rim all through the full turn (6 s at 60 Hz), each hand
    # re-gripping every 60 degrees of the turn
    assert len(gaps) >= 0.55 * 2 * 360
    assert max(gaps) <= 0.005


def test_two_humans_share_one_wheel_by_its_claim() -> None:
    sim = wheel_sim([("ann", (0.3, 0.0, 2.0)), ("bob", (-0.6, 0.0, 2.0))])
    runner = ScriptRunner(sim)
    runner.add_behaviour("wheel", "TurnWheel", human="ann")
    runner.add_behaviour("wheel", "TurnWheel", human="bob")
    runner.run(40.0)
    assert runner.failures == []
    records = EventLog.records(sim.scene.events.history)
    claims, anim = two_operators_in_turn(records)
    # bob's turn starts after ann let go
    assert anim[2][1] >= claims[1][2]
    assert sim.scene.instance("wheel").attributes["Turned"] is True


def test_the_same_scene_from_trusted_python() -> None:
    sim = wheel_sim([("bob", (0.3, 0.0, 2.0))])
    runner = ScriptRunner(sim)

    def turn(s: PyScript):  # type: ignore[no-untyped-def]
        human, wheel = s.human, s.object("wheel")
        claim = yield from s.claim(wheel["operator"])
        human.walk_to(wheel["FrontPosition"])
        yield from s.wait_until_event(s.pattern("WalkReached", human="bob"))
        left, right = human.reach(wheel["LeftHand"]), human.reach(wheel["RightHand"])
        yield from s.wait_all(left, right)
        wheel.start_anim("Turn")
        finished = s.pattern("AnimFinished", object="wheel", animation="Turn")
        while True:
            event = yield from s.wait_and_receive_event()
            if s.pattern("AttribChanged", object="wheel", attribute="LeftHand").matches(event):
                human.new_reach_target(wheel["LeftHand"])
            if finished.matches(event):
                break
        wheel.set("Turned", True)
        human.release_claim(claim)

    runner.add_python(turn, human="bob")
    runner.run(20.0)
    assert runner.failures == [] and runner.running == 0
    assert sim.scene.instance("wheel").attributes["Turned"] is True


@pytest.mark.parametrize(
    ("source", "message"),
    [
        (
            "local e = WaitUntilEvent(AnimFinished(Wheel.Turn), 0.5)\nprint(e)\n"
            "Wheel.Turned = e ~= nil",
            None,
        ),
        ("Wheel.FrontPosition = 3", "s.lua:1: wheel.FrontPosition is a position, not an attribute"),
        ("Human:Reach(Wheel.FrontPosition)", "s.lua:1: Reach: expected a hand target"),
        # A tail call leaves no frame of the script on the stack: the line is still given.
        (
            "local x = 1\nreturn Human:Reach(Wheel.FrontPosition)",
            "s.lua:2: Reach: expected a hand target",
        ),
        (
            "local function go()\n  return Human:Reach(Wheel.FrontPosition)\nend\n"
            "Human:WalkTo(Wheel.FrontPosition)\ngo()",
            "s.lua:2: Reach: expected a hand target",
        ),
        ("return Object('nothing')", "s.lua:1: the scene has no smart object 'nothing'"),
        ("Other = Object('nothing')", "s.lua:1: the scene has no smart object 'nothing'"),
    ],
)
def test_waits_with_timeouts_and_api_errors(source: str, message: str | None) -> None:
    sim = wheel_sim([("bob", (0.3, 0.0, 2.0))])
    runner = ScriptRunner(sim)
    runner.add_lua(source, name="s.lua", bindings={"Human": "human:bob", "Wheel": "object:wheel"})
    end = runner.run(5.0)
    failures = [f.message for f in runner.failures]
    if message is None:
        assert failures == [] and abs(end - 0.5) < 0.02
        assert sim.scene.instance("wheel").attributes["Turned"] is False
    else:
        assert len(failures) == 1 and failures[0].startswith(message), failures
        assert isinstance(sim.scene.events.history[-1], ScriptFailed)
