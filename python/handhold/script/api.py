"""The script API's Python side: what ``Human:WalkTo(...)`` and ``Wheel.Turned = true`` do.

:class:`ScriptHost` serves one script (Lua or Python): it checks every argument, turns the
calls into the simulation's actions, the scene's animations, attributes, queries and
claims, keeps the action handles and claims the script holds, and tells the
:class:`~handhold.sim.Scheduler` which objects the script follows. It only ever hands the
Lua side plain values. A script commands only the humans it was started with (its
actors); it may query, animate and claim any object.

The simulation it drives (:class:`SimulationLike`) is the virtual-humans work's
``handhold.sim.Simulation``: a scene, a clock, humans by name whose verbs return action
handles (``.status`` running/done/failed, ``.reason``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any, Final, Protocol

import numpy as np

from handhold.scene import ClaimError, Scene
from handhold.sim import (
    Claim,
    Clock,
    Event,
    EventPattern,
    Scheduler,
    ScriptPrinted,
    UserEvent,
    Wait,
    event_record,
)

__all__ = ["FOLLOW_DISTANCE_M", "HumanLike", "ScriptHost", "SimulationLike"]

#: A hand this close to its new reach target follows it within one step (m): a rim point
#: of a wheel turning once in 4 s moves about 5 mm a frame; 5 cm covers ten frames of lag.
FOLLOW_DISTANCE_M: Final = 0.05


class HumanLike(Protocol):
    """A virtual human's verbs (the humans issue's contract); each returns an action handle."""

    def walk_to(self, target: Any) -> Any: ...
    def look_at(self, target: Any) -> Any: ...
    def reach(self, hand: str, target: Any) -> Any: ...
    def new_reach_target(self, hand: str, target: Any) -> Any: ...
    def grasp(self, hand: str, region: tuple[str, str]) -> Any: ...
    def release(self, hand: str) -> Any: ...


class SimulationLike(Protocol):
    """What scripts need of a simulation: its scene, humans by name and a step."""

    scene: Scene
    clock: Clock

    @property
    def humans(self) -> Mapping[str, HumanLike]: ...

    def step(self) -> Any: ...


class _CallError(Exception):
    """A bad call from a script: becomes ``script:line: message`` on the script's side."""


def _kinds(scene: Scene, obj: str) -> list[tuple[str, str, str]]:
    so = scene.instance(obj).definition
    out = [("position", p.name, "-") for p in so.positions]
    out += [("handTarget", h.name, h.hand) for h in so.hand_targets]
    out += [("animation", a.name, "-") for a in so.animations]
    out += [("slot", s.name, "-") for s in so.slots]
    out += [("graspRegion", r.name, "-") for r in so.grasp_regions]
    out += [("node", n.name, "-") for n in so.nodes]
    out += [("behaviour", b.name, "-") for b in so.behaviours]
    out += [("property", p, "-") for p in scene.instance(obj).attributes]
    return out


class ScriptHost:
    """The Python side of one script's API.

    Parameters
    ----------
    sim : SimulationLike
    scheduler : Scheduler
    script : str
        The script's name (events and messages).
    actors : list of str
        The humans the script may command.
    """

    def __init__(
        self, sim: SimulationLike, scheduler: Scheduler, *, script: str, actors: list[str]
    ) -> None:
        self.sim = sim
        self.scene = sim.scene
        self.scheduler = scheduler
        self.script = script
        self.actors = list(actors)
        self.task_id = -1
        self.actions: dict[int, Any] = {}
        self._ids: dict[int, int] = {}
        self.claims: dict[int, Claim] = {}
        self.table_from: Callable[..., Any] | None = None
        self._ops: dict[str, Callable[..., Any]] = {
            name[3:]: getattr(self, name) for name in dir(self) if name.startswith("op_")
        }

    # ---- the Lua entry point -----------------------------------------------------------

    def __call__(self, op: str, *args: Any) -> tuple[Any, ...]:
        fn = self._ops.get(str(op))
        if fn is None:
            return (False, f"unknown operation {op!r}")
        try:
            out = fn(*args)
        except (_CallError, ClaimError, ValueError, KeyError, TypeError) as exc:
            msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
            return (False, str(msg))
        if isinstance(out, tuple):
            return (True, *out)
        return (True, out)

    # ---- helpers -----------------------------------------------------------------------

    def _follow(self, obj: str) -> None:
        if self.task_id >= 0:
            self.scheduler.follow(self.task_id, obj)

    def _human(self, name: str) -> HumanLike:
        if name not in self.actors:
            raise _CallError(
                f"{self.script} may command only its own human{'s' if len(self.actors) > 1 else ''}"
                f" ({', '.join(self.actors) or 'none'}), not {name!r}"
            )
        humans = self.sim.humans
        if name not in humans:
            raise _CallError(f"the scene has no human {name!r}")
        return humans[name]

    def _action(self, handle: Any) -> int:
        aid = len(self.actions) + 1
        self.actions[aid] = handle
        self._ids[id(handle)] = aid
        return aid

    def action_id(self, value: Any) -> int | None:
        """The script's id of an action handle (None for anything else)."""
        return self._ids.get(id(value))

    def _target(self, kind: str, obj: str, name: str, *, walking: bool) -> Any:
        """Where to walk or look, as the humans' verbs take it: a walk goes to a standing
        position as ``(object, position)`` (its facing too) or to a world point; a look
        follows a hand target as ``(object, hand target)`` or looks at a world point."""
        if kind == "point":
            xyz = tuple(float(v) for v in str(obj).split())
            if len(xyz) != 3 or not all(math.isfinite(v) for v in xyz):
                raise _CallError("a point is three finite numbers {x, y, z}")
            return xyz
        if kind == "human":
            self.scene.node(obj)
            return self.scene.world_matrix(obj)[:3, 3].copy()
        self._follow(obj)
        if kind == "position":
            if walking:
                return (obj, name)
            return self.scene.position_in_world(obj, name).position
        if kind == "handTarget":
            if walking:
                return self.scene.hand_target_in_world(obj, name)[:3, 3].copy()
            return (obj, name)
        if kind == "object":
            return self.scene.world_matrix(obj)[:3, 3].copy()
        raise _CallError(f"{obj}.{name} is a {kind}: walk to or look at a position, a hand target, "
                    "an object, a human or {x, y, z}")  # fmt: skip

    def _hand_target(self, obj: str, name: str, hand: str) -> tuple[str, str]:
        h = self.scene.instance(obj).definition.hand_target(name)
        if hand not in ("left", "right"):
            raise _CallError(f"a hand is 'left' or 'right', not {hand!r}")
        if h.hand != hand:
            raise _CallError(f"{obj}.{name} is for the {h.hand} hand, not the {hand} hand")
        self._follow(obj)
        return (obj, name)

    # ---- operations (op_<name> is host("<name>", ...)) ---------------------------------------

    def op_now(self) -> float:
        return float(self.scene.time_s)

    def op_describe(self, obj: str) -> str:
        return "".join(f"{k} {n} {h}\n" for k, n, h in _kinds(self.scene, str(obj)))

    def op_get_attribute(self, obj: str, name: str, maybe: str | None = None) -> Any:
        inst = self.scene.instance(str(obj))
        if name not in inst.attributes:
            if maybe:
                return None
            raise _CallError(f"{obj} has no attribute {name!r}")
        value = inst.attributes[name]
        if isinstance(value, tuple):
            assert self.table_from is not None
            return self.table_from(list(value))
        return value

    def op_set_attribute(self, obj: str, name: str, value: Any) -> None:
        self._follow(str(obj))
        self.scene.set_attribute(str(obj), str(name), value)

    def op_start_anim(self, obj: str, name: str) -> None:
        self._follow(str(obj))
        self.scene.start_animation(str(obj), str(name))

    def op_walk_to(self, human: str, kind: str, obj: str, name: str) -> int:
        return self._action(self._human(human).walk_to(self._target(kind, obj, name, walking=True)))

    def op_look_at(self, human: str, kind: str, obj: str, name: str) -> int:
        return self._action(
            self._human(human).look_at(self._target(kind, obj, name, walking=False))
        )

    def op_reach(self, human: str, obj: str, name: str, hand: str) -> int:
        target = self._hand_target(obj, name, hand)
        return self._action(self._human(human).reach(hand, target))

    def op_new_reach_target(self, human: str, obj: str, name: str, hand: str) -> int:
        """The paper's NewReachTarget: a hand that is already on (or next to) its target
        follows it within one step, so a hand on a turning wheel stays on the rim; a hand
        farther away makes a new reach of its normal duration."""
        target = self._hand_target(obj, name, hand)
        h = self._human(human)
        frame = getattr(h, "hand_frame", None)
        if frame is not None:
            here = np.asarray(frame(hand))[:3, 3]
            goal = self.scene.hand_target_in_world(obj, name)[:3, 3]
            if float(np.linalg.norm(goal - here)) <= FOLLOW_DISTANCE_M:
                step_s = self.sim.clock.step_s
                return self._action(
                    h.reach(hand, target, duration_s=step_s, action="new_reach_target")  # type: ignore[call-arg]
                )
        return self._action(h.new_reach_target(hand, target))

    def op_grasp(self, human: str, obj: str, region: str, hand: str) -> int:
        spec = self.scene.instance(str(obj)).definition.grasp_region(str(region))
        if not hand:
            hand = spec.params[0].hands[0] if spec.params else "right"
        if hand not in ("left", "right"):
            raise _CallError(f"a hand is 'left' or 'right', not {hand!r}")
        self._follow(str(obj))
        return self._action(self._human(human).grasp(hand, (str(obj), str(region))))

    def op_release(self, human: str, hand: str) -> int:
        return self._action(self._human(human).release(str(hand)))

    def op_action_status(self, aid: int) -> tuple[str, str | None]:
        handle = self.actions.get(int(aid))
        if handle is None:
            raise _CallError(f"no action {aid}")
        return str(handle.status), getattr(handle, "reason", None)

    def op_try_claim(self, human: str, obj: str, kind: str, name: str) -> Any:
        self._human(human)
        self._follow(str(obj))
        try:
            if kind == "slot":
                claim = self.scene.claim_slot(human, obj, name)
            else:
                claim = self.scene.claim_hand_target(human, obj, name)
        except ClaimError as exc:
            return (None, str(exc))
        self.claims[claim.id] = claim
        return claim.id

    def _claim(self, cid: int) -> Claim:
        claim = self.claims.get(int(cid))
        if claim is None:
            raise _CallError(f"claim {cid} is not one of this script's")
        return claim

    def op_release_claim(self, cid: int) -> None:
        claim = self._claim(cid)
        self.scene.release(claim)
        del self.claims[claim.id]
        if self.task_id >= 0 and not any(c.object == claim.object for c in self.claims.values()):
            self.scheduler.unfollow(self.task_id, claim.object)

    def op_claim_state(self, cid: int) -> str:
        return self.scene.claim_state(self._claim(cid))

    def op_occupy(self, cid: int) -> None:
        self.scene.occupy(self._claim(cid))

    def op_objects_with(self, prop: str, value: Any = None) -> str:
        names = (
            self.scene.objects_with(str(prop))
            if value is None
            else self.scene.objects_with(str(prop), value)
        )
        return "".join(n + "\n" for n in names)

    def op_free_slots(self, obj: str, activity: str) -> str:
        so = self.scene.instance(str(obj)).definition
        free = set(self.scene.free_slots(str(obj)))
        return "".join(
            s.name + "\n"
            for s in so.slots
            if s.name in free and (not activity or activity in s.activities)
        )

    def op_free_slots_all(self, activity: str, near: str) -> str:
        """Free slots offering ``activity`` of every object, nearest to human ``near`` first
        (then by object and slot name): the scene's index of free slots."""
        here = self.scene.world_matrix(near)[:3, 3] if near else None
        hits = self.scene.free_slots_offering(str(activity), near=here)
        return "".join(f"{o} {s}\n" for o, s in hits)

    def op_send_event(self, name: str, *flat: Any) -> None:
        fields = tuple((str(flat[i]), flat[i + 1]) for i in range(0, len(flat) - 1, 2))
        self.scene.events.emit(UserEvent(self.scene.time_s, str(name), fields))

    def op_print(self, text: str) -> None:
        self.scene.events.emit(ScriptPrinted(self.scene.time_s, self.script, str(text)))

    def op_human_position(self, human: str) -> tuple[float, float, float]:
        p = self.scene.world_matrix(str(human))[:3, 3]
        return float(p[0]), float(p[1]), float(p[2])

    # ---- waits from Lua ------------------------------------------------------------------

    def wait_from_lua(self, mode: Any, items: Any, timeout: Any, next_event: Any) -> Wait:
        """The :class:`~handhold.sim.Wait` a Lua wait asked for."""
        out: list[Any] = []
        if items is not None:
            for item in items.values():
                if item["kind"] == "action":
                    handle = self.actions.get(int(item["id"]))
                    if handle is None:
                        raise _CallError(f"no action {item['id']}")
                    out.append(handle)
                else:
                    fields = tuple(sorted((str(k), _plain(v)) for k, v in item["fields"].items()))
                    out.append(EventPattern(str(item["type"]), fields))
        t = None if timeout is None else float(timeout)
        if mode == "time":
            return Wait((), "any", t)
        return Wait(tuple(out), "all" if mode == "all" else "any", t, bool(next_event))

    def release_all(self) -> list[Claim]:
        """Release every claim the script still holds (when it failed); returns them."""
        released = []
        for claim in list(self.claims.values()):
            if self.scene.claim_state(claim) != "released":
                self.scene.release(claim)
                released.append(claim)
        self.claims.clear()
        return released


def _plain(v: Any) -> Any:
    if v is None or isinstance(v, str | bool | int | float):
        return v
    return str(v)


def event_table(event: Event) -> dict[str, Any]:
    """An event as the plain dict a Lua script sees (its :func:`~handhold.sim.event_record`)."""
    return event_record(event)
