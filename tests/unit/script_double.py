"""A stand-in simulation for the script tests that need no real bodies.

Kinematic humans: a walk moves the root straight to the goal at WALK_M_S, a reach moves the
hand frame straight to the target at REACH_M_S, then the hand holds the target (follows it
as it moves), with the real humans' verbs and events (``handhold.sim``). Cheap enough for
the script tests and the crowd benchmark's script costs. Also :func:`milestones`, the
Figure 5 steps of one human in a run's event records.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from handhold.scene import Scene
from handhold.sim import Clock, ReachReached, WalkReached

WALK_M_S = 1.2
REACH_M_S = 0.8


class Handle:
    def __init__(self, action: str) -> None:
        self.action, self.status, self.reason = action, "running", None

    def end(self, status: str, reason: str | None = None) -> None:
        if self.status == "running":
            self.status, self.reason = status, reason


class Human:
    def __init__(self, sim: DoubleSim, name: str, position: tuple[float, float, float]) -> None:
        self.sim, self.name = sim, name
        sim.scene.add_human(name, position=position)
        self.walk: tuple[np.ndarray, Handle] | None = None
        self.hands: dict[str, np.ndarray] = {
            "left": np.add(position, (-0.2, 1.0, 0.0)),
            "right": np.add(position, (0.2, 1.0, 0.0)),
        }
        self.reaches: dict[str, tuple[tuple[str, str], Handle, bool]] = {}

    @property
    def position(self) -> np.ndarray:
        return np.array(self.sim.scene.node(self.name).position)

    def walk_to(self, target: Any) -> Handle:
        h = Handle("walk_to")
        if isinstance(target, tuple) and len(target) == 2 and isinstance(target[0], str):
            goal = self.sim.scene.position_in_world(*target).position
        else:
            goal = np.asarray(target, dtype=float)
        if self.walk is not None:
            self.walk[1].end("failed", "replaced by walk_to")
        self.walk = (np.array([goal[0], 0.0, goal[2]]), h)
        return h

    def reach(self, hand: str, target: tuple[str, str]) -> Handle:
        h = Handle("reach")
        old = self.reaches.get(hand)
        if old is not None:
            old[1].end("failed", "replaced by reach")
        self.reaches[hand] = (target, h, False)
        return h

    def new_reach_target(self, hand: str, target: tuple[str, str]) -> Handle:
        h = self.reach(hand, target)
        h.action = "new_reach_target"
        return h

    def look_at(self, target: Any) -> Handle:
        h = Handle("look_at")
        h.end("done")
        return h

    def grasp(self, hand: str, region: tuple[str, str]) -> Handle:
        h = Handle("grasp")
        h.end("done")
        return h

    def release(self, hand: str) -> Handle:
        h = Handle("release")
        self.reaches.pop(hand, None)
        h.end("done")
        return h

    def update(self, t: float, dt: float) -> None:
        bus = self.sim.scene.events
        if self.walk is not None:
            goal, h = self.walk
            p = self.position
            d = goal - p
            n = float(np.linalg.norm(d))
            step = WALK_M_S * dt
            new = goal if n <= step else p + d / n * step
            self.sim.scene.set_transform(self.name, position=new)
            for side in self.hands:
                self.hands[side] = self.hands[side] + (new - p)
            if n <= step:
                self.walk = None
                h.end("done")
                bus.emit(WalkReached(t, self.name))
        for side, (target, h, held) in list(self.reaches.items()):
            goal = self.sim.scene.hand_target_in_world(*target, t=t)[:3, 3]
            if held:
                self.hands[side] = goal
                continue
            d = goal - self.hands[side]
            n = float(np.linalg.norm(d))
            step = REACH_M_S * dt
            if n <= step:
                self.hands[side] = goal
                self.reaches[side] = (target, h, True)
                h.end("done")
                bus.emit(ReachReached(t, self.name, side))
            else:
                self.hands[side] = self.hands[side] + d / n * step


class DoubleSim:
    def __init__(self, scene: Scene | None = None, *, step_s: float = 1 / 60) -> None:
        self.scene = scene or Scene()
        self.clock = Clock(step_s)
        self.humans: dict[str, Human] = {}

    def add_human(
        self,
        name: str,
        body: object = None,
        *,
        position: tuple[float, float, float] = (0, 0, 0),
        facing: object = None,
    ) -> Human:
        h = Human(self, name, tuple(position))  # type: ignore[arg-type]
        self.humans[name] = h
        return h

    def step(self) -> None:
        t = self.clock.tick()
        self.scene.advance_to(t)
        for h in self.humans.values():
            h.update(t, self.clock.step_s)


def milestones(records: list[dict[str, Any]], human: str) -> list[str]:
    """The Figure 5 steps of ``human`` in event records, in order, repeats folded: claim,
    walk, the two reaches (not the follow reaches once the wheel turns), the animation,
    ``Turned``, the claim's release."""
    out: list[str] = []
    for r in records:
        key = None
        following = "AnimStarted" in out  # NewReachTarget reaches while the wheel turns
        if r["type"] in ("WalkReached", "ReachReached") and r["human"] == human and not following:
            key = str(r["type"]) + (f":{r['hand']}" if "hand" in r else "")
        elif r["type"] in ("AnimStarted", "AnimFinished"):
            key = str(r["type"])
        elif r["type"] == "AttribChanged" and r["attribute"] == "Turned":
            key = f"Turned={r['value']}"
        elif r["type"] == "ClaimChanged" and r["user"] == human:
            key = f"claim:{r['new']}"
        if key and (not out or out[-1] != key):
            out.append(key)
    return out


def two_operators_in_turn(
    records: list[dict[str, Any]],
) -> tuple[list[tuple[str, str, float]], list[tuple[str, float]]]:
    """Check that ann claimed the wheel, freed it, then bob claimed and freed it, with two
    runs of the wheel's animation; return the claim changes ``(user, new, time_s)`` and the
    animation events ``(type, time_s)``."""
    claims = [(r["user"], r["new"], r["time_s"]) for r in records if r["type"] == "ClaimChanged"]
    assert [c[:2] for c in claims] == [
        ("ann", "claimed"),
        ("ann", "free"),
        ("bob", "claimed"),
        ("bob", "free"),
    ]
    anim = [(r["type"], r["time_s"]) for r in records if r["type"].startswith("Anim")]
    assert [a[0] for a in anim] == ["AnimStarted", "AnimFinished"] * 2
    return claims, anim
