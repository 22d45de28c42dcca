"""Figure 5 with the real virtual humans: event order, both hands on the rim, Turned."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from handhold.human import Human
from handhold.script.runner import ScriptRunner
from handhold.sim import EventLog, Simulation
from handhold.smartobject import load as load_smart_object

from .script_double import milestones, two_operators_in_turn

WHEEL = Path(__file__).resolve().parents[2] / "examples" / "wheel" / "wheel.xml"


def wheel_sim(humans: list[tuple[str, tuple[float, float, float]]]) -> Simulation:
    sim = Simulation(record=False)
    sim.add_object("wheel", load_smart_object(WHEEL), position=(0.0, 1.05, 0.0))
    for name, at in humans:
        sim.add_human(name, Human.preset("p50-male"), position=at, facing=(0.0, 0.0, -1.0))
    return sim


def test_figure5_with_real_humans() -> None:
    sim = wheel_sim([("bob", (0.3, 0.0, 1.6))])
    runner = ScriptRunner(sim)
    runner.add_behaviour("wheel", "TurnWheel", human="bob")
    gaps: list[float] = []

    def watch(t: float) -> None:
        p = sim.scene.animation_progress("wheel", "Turn")
        if p is not None and 0.0 < p < 1.0:
            h = sim.humans["bob"]
            held = [s for s in ("left", "right") if not h.arms[s].regrip]
            assert held, "both hands let go of the rim at once"
            for side, target in (("left", "LeftHand"), ("right", "RightHand")):
                if side not in held:
                    continue  # re-gripping the rim one window back (hand over hand)
                goal = sim.scene.hand_target_in_world("wheel", target)[:3, 3]
                gaps.append(float(np.linalg.norm(h.hand_frame(side)[:3, 3] - goal)))

    runner.run(30.0, progress=watch)
    records = EventLog.records(sim.events.history)
    # Each NewReachTarget replaces the follow reach of the frame before (the humans'
    # one-action-per-hand rule): those end as failed with that reason, nothing else fails
    # while bob uses the wheel. When he steps back after the claim, his hands let go of
    # the rim by failing their holds (the humans have no verb to let go of a reach).
    freed = next(r["time_s"] for r in records if r["type"] == "ClaimChanged" and r["new"] == "free")
    failed = [
        r
        for r in records
        if r["type"] == "ActionFailed"
        and r["reason"] != "replaced by new_reach_target"
        and r["time_s"] < freed
    ]
    assert runner.failures == [], runner.failures
    assert failed == []
    got = milestones(records, "bob")
    hands = {"ReachReached:left", "ReachReached:right"}
    assert got[:2] == ["claim:claimed", "WalkReached"] and set(got[2:4]) == hands
    assert got[4:] == ["AnimStarted", "AnimFinished", "Turned=True", "claim:free"]
    walks = [r["time_s"] for r in records if r["type"] == "WalkReached"]
    assert len(walks) == 2 and walks[1] > freed  # he stepped back home
    assert sim.scene.instance("wheel").attributes["Turned"] is True
    assert len(gaps) >= 0.55 * 2 * 360  # the full turn, less the re-grips
    assert max(gaps) <= 0.005, f"hands left the rim by up to {max(gaps) * 1000:.1f} mm"


def test_two_real_humans_share_the_wheel_by_its_claim() -> None:
    # ann and bob both run the wheel's TurnWheel behaviour; bob waits for ann's claim to
    # be released, then walks in and turns the wheel a full turn himself. The rim is held
    # hand over hand, so after ann's whole turn the hand targets are back where they
    # started and bob's reach is the same as hers.
    sim = wheel_sim([("ann", (0.3, 0.0, 1.6)), ("bob", (-0.9, 0.0, 1.6))])
    runner = ScriptRunner(sim)
    runner.add_behaviour("wheel", "TurnWheel", human="ann")
    runner.add_behaviour("wheel", "TurnWheel", human="bob")
    gaps: dict[str, list[float]] = {"ann": [], "bob": []}

    def watch(t: float) -> None:
        p = sim.scene.animation_progress("wheel", "Turn")
        if p is None or not 0.0 < p < 1.0:
            return
        claim = sim.scene.holder("wheel", "slot", "operator")
        assert claim is not None, "the wheel turns with nobody holding its claim"
        h = sim.humans[claim.user]
        for side, target in (("left", "LeftHand"), ("right", "RightHand")):
            if not h.arms[side].regrip:
                goal = sim.scene.hand_target_in_world("wheel", target)[:3, 3]
                gaps[claim.user].append(float(np.linalg.norm(h.hand_frame(side)[:3, 3] - goal)))

    runner.run(60.0, progress=watch)
    assert runner.failures == [], runner.failures
    records = EventLog.records(sim.events.history)
    claims, anim = two_operators_in_turn(records)
    assert anim[1][1] <= claims[1][2] <= claims[2][2] <= anim[2][1]  # bob's turn after ann's
    reached = [r["human"] for r in records if r["type"] == "ReachReached"]
    assert {"ann", "bob"} <= set(reached)
    failed = [
        r
        for r in records
        if r["type"] == "ActionFailed"
        and r["reason"] != "replaced by new_reach_target"
        and r["time_s"] < claims[-1][2]
        and not (r["human"] == "ann" and r["time_s"] >= claims[1][2])
    ]
    assert failed == []
    for who in ("ann", "bob"):
        assert len(gaps[who]) >= 0.55 * 2 * 360, who
        assert max(gaps[who]) <= 0.005, (who, max(gaps[who]))
    assert sim.scene.instance("wheel").attributes["Turned"] is True
