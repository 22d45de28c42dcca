"""The simulation: its clock, its event bus, and the virtual humans' actions over time.

:class:`Clock` is the fixed-step simulated time (default 60 Hz): time is ``frame * step_s``,
never a running float sum, so the same inputs give the same frames. :class:`EventBus`
delivers time-stamped :class:`Event` values to subscribers and keeps every one, in order.
The scene graph's events are defined here too, so a script or a virtual human imports the
events without the scene: :class:`ClaimChanged`, :class:`AttribChanged`,
:class:`AnimStarted` and :class:`AnimFinished` (the paper's names).

Interface contract (for scripts and schedulers built on top)
------------------------------------------------------------
:class:`Simulation` owns a :class:`~handhold.scene.Scene` (``sim.scene``; its event bus is
``sim.events``), a :class:`Clock` (``sim.clock``, ``sim.time_s``), the virtual humans
(``sim.add_human(name, body, position=, facing=)`` returns a
:class:`~handhold.human.agent.SimHuman`; ``sim.humans`` by name) and their action queues
(one running action per channel: the walk, the gaze, each hand; a new action on a busy
channel replaces the old, whose handle fails with ``"replaced by <action>"``).
``sim.step()`` advances one frame (the scene's animations, then every human's actions,
then the arm and leg IK of all humans in one batch) and returns that frame's events;
``sim.run(until_s)`` steps until the clock reaches ``until_s``. Same inputs, same frames.

Every action started from Python returns an :class:`ActionHandle` at once:
``human.walk_to(position, facing)``, ``human.look_at(target)``, ``human.reach(hand,
target)``, ``human.new_reach_target(hand, target)``, ``human.grasp(hand, (object,
region), params)``, ``human.release(hand)``, ``human.pick_up(hand, (object, region))``,
``human.put_down(hand, position)``. ``handle.status`` is ``'running'``, ``'done'`` or
``'failed'``; ``handle.reason`` says why it failed (None otherwise); ``handle.action`` is
the action's name. An action that cannot start (bad input, a blocked path) returns a
handle that has already failed and emits :class:`ActionFailed` in the same frame.

Events, emitted on ``sim.events`` with ``time_s`` (the frame's time):
:class:`WalkReached` ``(human)``, :class:`ReachReached` ``(human, hand)``,
:class:`GraspClosed` ``(human, hand, object)``, :class:`Released` ``(human, hand,
object)``, :class:`LookStarted` ``(human, target)`` / :class:`LookEnded` ``(human)``,
:class:`ActionFailed` ``(human, action, reason)``, beside the scene's
:class:`AnimStarted`, :class:`AnimFinished`, :class:`AttribChanged`, :class:`ClaimChanged`.
Hands are ``'left'`` / ``'right'``; humans and objects are scene node names.

Scripts add the events :class:`UserEvent` (any name, any flat fields),
:class:`ScriptFailed` and :class:`ScriptPrinted`. Every event flattens to one record of
plain values (:func:`event_record`): its type name, its time and its fields, a human or a
claim given by name. That record is what the event log holds (:class:`EventLog`, JSON
lines), what :class:`EventPattern` matches and what a Lua script sees. :class:`Scheduler`
runs tasks -- Lua scripts, Python generators -- that wait for events (with a timeout), for
actions to end, for several of those at once, or for a time; see its docstring for the
delivery rules.
"""

from __future__ import annotations

import dataclasses
import heapq
import json
import math
import os
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import IO, TYPE_CHECKING, Any, Final, Literal, Protocol, TypeAlias, TypeVar

import numpy as np
import numpy.typing as npt

from handhold.smartobject.model import PropertyValue

if TYPE_CHECKING:
    from handhold.field import ObjectSdf
    from handhold.grasp import GraspResult
    from handhold.hand import HandModel
    from handhold.human.agent import SimHuman
    from handhold.human.body import Human
    from handhold.human.walk import Footprint
    from handhold.scene import Scene
    from handhold.smartobject.model import SmartObject

__all__ = [
    "ActionFailed",
    "ActionHandle",
    "ActionStatus",
    "AnimFinished",
    "AnimStarted",
    "AttribChanged",
    "Claim",
    "ClaimChanged",
    "ClaimKind",
    "ClaimState",
    "Clock",
    "Event",
    "EventBus",
    "EventLog",
    "EventPattern",
    "Frame",
    "GraspClosed",
    "LookEnded",
    "LookStarted",
    "ReachReached",
    "Released",
    "Scheduler",
    "ScriptFailed",
    "ScriptPrinted",
    "Simulation",
    "Task",
    "UserEvent",
    "Wait",
    "WalkReached",
    "event_record",
    "is_reach_start_budget",
]

ClaimKind = Literal["slot", "handTarget"]
ClaimState = Literal["free", "claimed", "occupied"]
ActionStatus = Literal["running", "done", "failed"]
_E = TypeVar("_E", bound="Event")

#: The default simulation rate: 60 steps a second, a display's frame rate.
DEFAULT_STEP_S: Final = 1.0 / 60.0


def is_reach_start_budget(value: object) -> bool:
    """Whether ``value`` may be a :class:`Simulation`'s ``reach_starts_per_step``: None
    or a whole number of reaches, at least 1 (a bool is not a number here)."""
    return value is None or (isinstance(value, int) and not isinstance(value, bool) and value >= 1)


class Clock:
    """Fixed-step simulated time.

    Examples
    --------
    >>> clock = Clock(step_s=0.25)
    >>> [clock.tick() for _ in range(3)], clock.frame
    ([0.25, 0.5, 0.75], 3)
    """

    def __init__(self, step_s: float = DEFAULT_STEP_S) -> None:
        if not (step_s > 0 and step_s < float("inf")):
            raise ValueError(f"the simulation step must be a positive number of seconds: {step_s}")
        self.step_s: Final = float(step_s)
        self.frame = 0

    @property
    def time_s(self) -> float:
        """The simulated time of the current frame."""
        return self.frame * self.step_s

    def tick(self) -> float:
        """Advance one step; returns the new time."""
        self.frame += 1
        return self.time_s


@dataclass(frozen=True)
class Event:
    """Something that happened in the scene at ``time_s``."""

    time_s: float


@dataclass(frozen=True)
class Claim:
    """A handle on a claimed slot or hand target.

    Attributes
    ----------
    id : int
        Unique in the scene, increasing.
    user : str
        Who holds it (a virtual human's node name, or any id).
    object : str
        The instance.
    kind : {'slot', 'handTarget'}
    target : str
        The slot's or hand target's name.
    """

    id: int
    user: str
    object: str
    kind: ClaimKind
    target: str

    def __str__(self) -> str:
        what = "slot" if self.kind == "slot" else "hand target"
        return f"claim {self.id} ({what} {self.target!r} of {self.object!r} by {self.user!r})"


@dataclass(frozen=True)
class ClaimChanged(Event):
    """A claim went from ``old`` to ``new``: ``free`` -> ``claimed`` -> ``occupied`` -> ``free``."""

    claim: Claim
    old: ClaimState
    new: ClaimState


@dataclass(frozen=True)
class AttribChanged(Event):
    """An attribute of an instance changed.

    Attributes
    ----------
    object : str
    attribute : str
        A property's name, or the name of a hand target or position that an animation
        moved (the paper's ``AttribChanged(Wheel.LeftHand)``).
    kind : {'property', 'handTarget', 'position'}
    value : property value or None
        The new value of a property; None for a moved frame (query it at ``time_s``).
    """

    object: str
    attribute: str
    kind: Literal["property", "handTarget", "position"]
    value: PropertyValue | None = None


@dataclass(frozen=True)
class AnimStarted(Event):
    """Animation ``animation`` of instance ``object`` started."""

    object: str
    animation: str


@dataclass(frozen=True)
class AnimFinished(Event):
    """Animation ``animation`` of instance ``object`` reached its end (at ``time_s``)."""

    object: str
    animation: str


class EventBus:
    """Delivers events to subscribers and keeps them all, in order.

    Examples
    --------
    >>> bus = EventBus()
    >>> seen = []
    >>> cancel = bus.subscribe(seen.append, AnimFinished)
    >>> bus.emit(AnimStarted(0.0, "wheel", "Turn")); bus.emit(AnimFinished(4.0, "wheel", "Turn"))
    >>> [type(e).__name__ for e in seen], len(bus.history)
    (['AnimFinished'], 2)
    """

    def __init__(self) -> None:
        self._subscribers: list[tuple[int, tuple[type[Event], ...], Callable[[Any], None]]] = []
        self._history: list[Event] = []
        self._next = 0

    def subscribe(self, callback: Callable[[_E], None], *types: type[_E]) -> Callable[[], None]:
        """Call ``callback(event)`` for every later event of one of ``types`` (all events
        when none is given), in emission order. Returns a function that unsubscribes."""
        token = self._next
        self._next += 1
        self._subscribers.append((token, tuple(types) or (Event,), callback))

        def cancel() -> None:
            self._subscribers = [s for s in self._subscribers if s[0] != token]

        return cancel

    def emit(self, event: Event) -> None:
        """Record ``event`` and deliver it (an exception in a callback propagates)."""
        self._history.append(event)
        for _, types, callback in list(self._subscribers):
            if isinstance(event, types):
                callback(event)

    def __len__(self) -> int:
        """How many events were emitted so far."""
        return len(self._history)

    @property
    def history(self) -> tuple[Event, ...]:
        """Every event emitted so far, oldest first."""
        return tuple(self._history)

    def since(self, index: int) -> tuple[Event, ...]:
        """The events after the first ``index`` ones."""
        return tuple(self._history[index:])


# ---- the virtual humans' events ------------------------------------------------------------


@dataclass(frozen=True)
class WalkReached(Event):
    """``human`` arrived at its walk's goal, facing the asked way, both feet planted."""

    human: str


@dataclass(frozen=True)
class ReachReached(Event):
    """``human``'s ``hand`` ('left' / 'right') is on its reach target (1 mm, 1 degree)."""

    human: str
    hand: str


@dataclass(frozen=True)
class GraspClosed(Event):
    """``human``'s ``hand`` closed its fingers on ``object``."""

    human: str
    hand: str
    object: str


@dataclass(frozen=True)
class Released(Event):
    """``human``'s ``hand`` let go of ``object``."""

    human: str
    hand: str
    object: str


@dataclass(frozen=True)
class LookStarted(Event):
    """``human`` started tracking ``target`` (its description) with its gaze."""

    human: str
    target: str


@dataclass(frozen=True)
class LookEnded(Event):
    """``human`` stopped tracking its gaze target."""

    human: str


@dataclass(frozen=True)
class ActionFailed(Event):
    """``human``'s ``action`` failed; ``reason`` says why (and by how much)."""

    human: str
    action: str
    reason: str


class ActionHandle:
    """A started action: its name, status and, when it failed, the reason.

    Attributes
    ----------
    action : str
        ``'walk_to'``, ``'look_at'``, ``'reach'``, ``'new_reach_target'``, ``'grasp'``,
        ``'release'``, ``'pick_up'`` or ``'put_down'``.
    human : str
    status : {'running', 'done', 'failed'}
    reason : str or None
    started_s, ended_s : float, float or None
    """

    def __init__(self, *, action: str, human: str, started_s: float) -> None:
        self.action = action
        self.human = human
        self.status: ActionStatus = "running"
        self.reason: str | None = None
        self.started_s = started_s
        self.ended_s: float | None = None
        # Internal: a reach that is part of a longer action (grasp) stays running on
        # arrival; _on_done runs once when the handle is done.
        self._keep_running = False
        self._on_done: Callable[[float], None] | None = None

    def _finish(self, status: ActionStatus, time_s: float, reason: str | None) -> None:
        self.status, self.ended_s, self.reason = status, time_s, reason

    def __repr__(self) -> str:
        why = f", reason={self.reason!r}" if self.reason else ""
        return f"ActionHandle({self.action!r} of {self.human!r}: {self.status}{why})"


@dataclass(frozen=True)
class Frame:
    """One recorded frame of a run.

    Attributes
    ----------
    time_s : float
    humans : dict of str to (root (4, 4), hips_position (3,), rotations (J, 3, 3),
        left finger angles (5, 4), right finger angles (5, 4))
    objects : dict of str to (4, 4)
        Each smart-object instance's world matrix.
    """

    time_s: float
    humans: dict[str, tuple[Any, Any, Any, Any, Any]]
    objects: dict[str, Any]


class Simulation:
    """A deterministic fixed-step simulation of a scene with virtual humans.

    Parameters
    ----------
    scene : Scene, optional
        The scene (a new empty one when None). Its clock must be at 0.
    step_s : float
        The fixed step (default 1/60 s).
    record : bool
        Keep every frame in :attr:`frames` (for export and pictures).
    reach_starts_per_step : int, optional
        At most this many reaches (:meth:`SimHuman.reach <handhold.human.agent.SimHuman.
        reach>`) start in one step, the rest wait in call order and start in the next
        steps (their handles run meanwhile): a crowd whose humans all arrive together
        spreads the reaches' posture search (2-3 ms each) over the steps. None (the
        default): every reach starts when it is called.

    Examples
    --------
    >>> from handhold.human import Human
    >>> sim = Simulation()
    >>> ada = sim.add_human("ada", Human.preset("p50-female"))
    >>> walk = ada.walk_to((0.0, 0.0, 1.0))
    >>> sim.run(4.0)[-1] if False else walk.status
    'running'
    >>> _ = sim.run(6.0); walk.status, type(sim.events.history[-1]).__name__
    ('done', 'WalkReached')
    """

    def __init__(
        self,
        scene: Scene | None = None,
        *,
        step_s: float = DEFAULT_STEP_S,
        record: bool = True,
        reach_starts_per_step: int | None = None,
    ) -> None:
        from handhold.scene import Scene

        if not is_reach_start_budget(reach_starts_per_step):
            raise ValueError(
                "reach_starts_per_step is a whole number of reaches, at least 1, or None; "
                f"got {reach_starts_per_step!r}"
            )

        self.scene = Scene() if scene is None else scene
        if self.scene.time_s != 0.0:
            raise ValueError(
                f"a simulation starts at time 0; the scene is at {self.scene.time_s} s"
            )
        self.clock = Clock(step_s)
        self.humans: dict[str, SimHuman] = {}
        self.obstacles: list[Footprint] = []
        self.record = record
        self.frames: list[Frame] = []
        self._meshes: dict[str, tuple[Any, Any]] = {}
        self._sdfs: dict[str, ObjectSdf] = {}
        self._grasps: dict[tuple[Any, ...], GraspResult] = {}
        self.reach_starts_per_step = reach_starts_per_step
        self._reach_starts = 0  # reaches started since the last step began
        # Reaches waiting for a step with room: (human, hand, target, duration, handle).
        self._reach_queue: list[tuple[SimHuman, str, Any, float | None, ActionHandle]] = []

    @property
    def events(self) -> EventBus:
        """The scene's event bus."""
        return self.scene.events

    @property
    def time_s(self) -> float:
        """The current simulated time."""
        return self.clock.time_s

    # ---- building -----------------------------------------------------------------------

    def add_human(
        self,
        name: str,
        body: Human,
        *,
        position: npt.ArrayLike = (0.0, 0.0, 0.0),
        facing: npt.ArrayLike = (0.0, 0.0, 1.0),
    ) -> SimHuman:
        """Add a virtual human standing at ``position`` (on the floor) facing ``facing``."""
        from handhold.human.agent import SimHuman

        human = SimHuman(self, name, body, position=position, facing=facing)
        from handhold.transforms import quat_from_matrix

        m = human.root_matrix()
        self.scene.add_human(name, position=m[:3, 3], rotation=quat_from_matrix(m))
        self.humans[name] = human
        return human

    def add_object(
        self,
        name: str,
        definition: SmartObject,
        *,
        position: npt.ArrayLike = (0.0, 0.0, 0.0),
        rotation: npt.ArrayLike = (0.0, 0.0, 0.0, 1.0),
        mesh: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
        obstacle: bool = True,
    ) -> None:
        """Place a smart object. ``mesh`` = (vertices, faces) in object space (default:
        the definition's mesh file, when it has one); its floor footprint becomes an
        obstacle for walking unless ``obstacle`` is False."""
        self.scene.add_object(
            name,
            definition,
            position=tuple(np.asarray(position, float)),
            rotation=tuple(np.asarray(rotation, float)),
        )
        if mesh is None and definition.source is not None:
            m = definition.load_mesh()
            mesh = (m.vertices, m.faces)
        if mesh is not None:
            v = np.asarray(mesh[0], dtype=np.float64)
            self._meshes[name] = (v, np.asarray(mesh[1], dtype=np.int64))
            if obstacle:
                w = self.scene.world_matrix(name)
                pts = v @ w[:3, :3].T + w[:3, 3]
                self.add_obstacle(
                    name,
                    min_xz=(pts[:, 0].min(), pts[:, 2].min()),
                    max_xz=(pts[:, 0].max(), pts[:, 2].max()),
                )

    def add_obstacle(
        self,
        name: str,
        *,
        min_xz: tuple[float, float],
        max_xz: tuple[float, float],
        height_m: float = 0.0,
    ) -> None:
        """Add a floor footprint (x-z rectangle, world) that walks go around; with a
        ``height_m`` the pictures draw it as a box (a table)."""
        from handhold.human.walk import Footprint

        lo = (float(min_xz[0]), float(min_xz[1]))
        hi = (float(max_xz[0]), float(max_xz[1]))
        if not all(np.isfinite([*lo, *hi, height_m])) or lo[0] >= hi[0] or lo[1] >= hi[1]:
            raise ValueError(
                f"obstacle {name!r}: min_xz {min_xz} must be below max_xz {max_xz} on both axes"
            )
        self.obstacles.append(Footprint(name, lo, hi, float(height_m)))

    def object_mesh(self, name: str) -> tuple[Any, Any] | None:
        """(vertices, faces) of an object in object space, if known."""
        return self._meshes.get(name)

    def grasp_for(
        self,
        hand: HandModel,
        obj: str,
        region: str,
        params: str | None,
        roll_rad: tuple[float, float] | None = None,
        position: tuple[float, float] | None = None,
    ) -> GraspResult:
        """The grasp of ``obj``'s region for ``hand`` (cached per hand size and side);
        ``roll_rad`` and ``position`` narrow the parameter set's wrist roll and wrist
        position to those windows."""
        from dataclasses import replace

        from handhold.field import ObjectSdf
        from handhold.grasp import grasp

        so = self.scene.instance(obj).definition
        spec = so.grasp_region(region)
        sets = [p for p in spec.params if params is None or p.name == params]
        sets = [p for p in sets if hand.side in p.hands] or sets
        if not sets:
            raise KeyError(f"grasp region {region!r} of {obj!r} has no parameter set {params!r}")
        key = (
            so.name, region, sets[0].name, hand.side, hand.hand_length_m, hand.hand_breadth_m,
            roll_rad, position,
        )  # fmt: skip
        chosen = sets[0].to_grasp_params()
        if roll_rad is not None:
            chosen = replace(chosen, wrist_roll_rad=roll_rad)
        if position is not None:
            chosen = replace(chosen, wrist_position=position)
        if key not in self._grasps:
            mesh = self._meshes.get(obj)
            sdf = None
            if mesh is not None:
                if obj not in self._sdfs:
                    self._sdfs[obj] = ObjectSdf.from_mesh(*mesh)
                sdf = self._sdfs[obj]
            capsules = so.region_capsules(region)
            result = grasp(capsules, hand, chosen, obstacle=sdf)
            if not result.success and sdf is not None:
                result = grasp(capsules, hand, chosen)
            self._grasps[key] = result
        return self._grasps[key]

    def scene_set_world(self, name: str, matrix: npt.ArrayLike) -> None:
        """Move node ``name`` so that its world matrix is ``matrix`` (a carried object)."""
        from handhold.transforms import quat_from_matrix, rigid_inverse

        m = np.asarray(matrix, dtype=np.float64)
        node = self.scene.node(name)
        if node.parent is not None:
            m = rigid_inverse(self.scene.world_matrix(node.parent)) @ m
        self.scene.set_transform(name, position=m[:3, 3], rotation=quat_from_matrix(m))

    # ---- running ------------------------------------------------------------------------

    def step(self) -> tuple[Event, ...]:
        """Advance one fixed step; returns the events of this frame."""
        from handhold.human.stepper import step_humans

        first = len(self.events.history)
        t = self.clock.tick()
        self.scene.advance_to(t)
        step_humans(self, t, self.clock.step_s)
        self._sync_human_nodes()
        if self.record:
            self.frames.append(self.snapshot())
        return self.events.since(first)

    def _sync_human_nodes(self) -> None:
        """Move each human's scene node to where the human now stands (its root: on the
        floor, facing its heading), so scene queries near a human (``FreeSlots(activity,
        human)``, ``HumanPosition``) see where it walked, not where it was added."""
        from handhold.transforms import quat_from_axis_angle

        for name, h in self.humans.items():
            node = self.scene.node(name)
            x, z = h.root_xz
            # The root matrix: on the floor at (x, z), turned about +y by the heading.
            position, rotation = (x, h.floor_y, z), quat_from_axis_angle((0.0, 1.0, 0.0), h.yaw)
            if node.position != position or node.rotation != rotation:
                self.scene.set_transform(name, position=position, rotation=rotation)

    def run(self, until_s: float) -> tuple[Event, ...]:
        """Step until the clock reaches ``until_s``; returns the events of those frames."""
        first = len(self.events.history)
        n = round(until_s / self.clock.step_s)
        while self.clock.frame < n:
            self.step()
        return self.events.since(first)

    def run_until(self, done: Callable[[], bool], *, max_s: float) -> tuple[Event, ...]:
        """Step until ``done()`` is true or ``max_s`` simulated seconds passed."""
        first = len(self.events.history)
        end = self.clock.frame + round(max_s / self.clock.step_s)
        while not done() and self.clock.frame < end:
            self.step()
        return self.events.since(first)

    def snapshot(self) -> Frame:
        """The current frame (copies)."""
        humans = {
            name: (
                h.root_matrix(),
                h.body.offsets[0] + h.hips_offset,
                h.rotations.copy(),
                h.arms["left"].posture.angles.copy(),
                h.arms["right"].posture.angles.copy(),
            )
            for name, h in self.humans.items()
        }
        objects = {i.name: self.scene.world_matrix(i.name) for i in self.scene.instances()}
        return Frame(self.time_s, humans, objects)


# ---- events that scripts add -------------------------------------------------------------

#: A plain value of an event record: what a field of a pattern or a log line can hold.
Plain: TypeAlias = str | int | float | bool | None

_RESERVED_FIELDS: Final = frozenset({"type", "time_s"})


@dataclass(frozen=True)
class UserEvent(Event):
    """An event a script made up (``SendEvent("DoorOpened", {door = "front"})`` in Lua).

    Attributes
    ----------
    name : str
        What happened, e.g. ``DoorOpened``.
    fields : tuple of (str, plain value)
        Flat fields, sorted by key; ``type`` and ``time_s`` are reserved.
    """

    name: str
    fields: tuple[tuple[str, Plain], ...] = ()

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("a user event needs a name")
        for key, value in self.fields:
            if key in _RESERVED_FIELDS or key == "name":
                raise ValueError(f"user event {self.name!r}: the field name {key!r} is reserved")
            if not (value is None or isinstance(value, str | int | float | bool)):
                raise ValueError(
                    f"user event {self.name!r}: field {key!r} must be a string, number or "
                    f"boolean, not {type(value).__name__}"
                )
        object.__setattr__(self, "fields", tuple(sorted(self.fields)))


@dataclass(frozen=True)
class ScriptFailed(Event):
    """A script stopped with an error (``script.lua:line: message``); the others go on."""

    script: str
    message: str


@dataclass(frozen=True)
class ScriptPrinted(Event):
    """A line a script printed (``print`` in Lua), kept in the log."""

    script: str
    text: str


# ---- records and patterns ----------------------------------------------------------------


def _plain(value: object) -> Any:
    if value is None or isinstance(value, str | bool | int | float):
        return value
    if isinstance(value, tuple | list) and all(isinstance(v, int | float) for v in value):
        return [float(v) for v in value]
    name = getattr(value, "name", None)
    if isinstance(name, str):
        return name
    return str(value)


_FIELDS: dict[type, tuple[str, ...]] = {}


def event_record(event: Event) -> dict[str, Any]:
    """One event as a flat dict of plain values: ``type`` (the class name), ``time_s``, then
    its fields. A human or any value with a ``name`` is given by that name; a
    :class:`ClaimChanged` gives its claim as ``claim`` (id), ``user``, ``object``, ``kind``
    and ``target``; a :class:`UserEvent` gives ``name`` and its own fields.

    Examples
    --------
    >>> event_record(AnimFinished(4.0, "wheel", "Turn"))
    {'type': 'AnimFinished', 'time_s': 4.0, 'object': 'wheel', 'animation': 'Turn'}
    >>> event_record(UserEvent(1.5, "Alarm", (("level", 3),)))
    {'type': 'UserEvent', 'time_s': 1.5, 'name': 'Alarm', 'level': 3}
    """
    rec: dict[str, Any] = {"type": type(event).__name__, "time_s": event.time_s}
    if isinstance(event, UserEvent):
        rec["name"] = event.name
        rec.update(event.fields)
        return rec
    if isinstance(event, ClaimChanged):
        c = event.claim
        rec.update(
            claim=c.id, user=c.user, object=c.object, kind=c.kind, target=c.target,
            old=event.old, new=event.new,
        )  # fmt: skip
        return rec
    names = _FIELDS.get(type(event))
    if names is None:
        names = tuple(f.name for f in dataclasses.fields(event) if f.name != "time_s")
        _FIELDS[type(event)] = names
    for n in names:
        rec[n] = _plain(getattr(event, n))
    return rec


#: The record fields that name who or what an event is about (see :class:`Scheduler`).
SUBJECT_FIELDS: Final = ("human", "object", "user")


@dataclass(frozen=True)
class EventPattern:
    """Matches events of one type whose record has the given field values.

    Examples
    --------
    >>> p = EventPattern("AnimFinished", (("object", "wheel"),))
    >>> p.matches(AnimFinished(4.0, "wheel", "Turn")), p.matches(AnimFinished(4.0, "door", "Turn"))
    (True, False)
    """

    type: str
    fields: tuple[tuple[str, Plain], ...] = ()

    def matches(self, event: Event) -> bool:
        """Whether ``event`` is of this type and has these field values."""
        return self.matches_record(event_record(event))

    def matches_record(self, rec: Mapping[str, Any]) -> bool:
        """Like :meth:`matches` on an :func:`event_record`."""
        return rec["type"] == self.type and all(rec.get(k) == v for k, v in self.fields)

    @property
    def subjects(self) -> tuple[str, ...]:
        """The names this pattern is about (its ``human``, ``object`` or ``user`` fields)."""
        return tuple(str(v) for k, v in self.fields if k in SUBJECT_FIELDS and v is not None)

    def __str__(self) -> str:
        inner = ", ".join(f"{k}={v!r}" for k, v in self.fields)
        return f"{self.type}({inner})"


class EventLog:
    """Every event of a run as JSON lines: one :func:`event_record` per line, in order.

    Examples
    --------
    >>> print(EventLog.dumps([AnimStarted(0.0, "wheel", "Turn")]), end="")
    {"type": "AnimStarted", "time_s": 0.0, "object": "wheel", "animation": "Turn"}
    """

    @staticmethod
    def records(events: Iterable[Event]) -> list[dict[str, Any]]:
        """The records of ``events``, in order."""
        return [event_record(e) for e in events]

    @staticmethod
    def dumps(events: Iterable[Event]) -> str:
        """The JSON-lines text of ``events`` (one line each, ``\\n`` after each)."""
        return "".join(json.dumps(r, allow_nan=False) + "\n" for r in EventLog.records(events))

    @staticmethod
    def write(path: str | os.PathLike[str], events: Iterable[Event]) -> None:
        """Write ``events`` to ``path`` atomically (JSON lines)."""
        from handhold._io import atomic_write_text

        atomic_write_text(path, EventLog.dumps(events))

    @staticmethod
    def gltf_extras(events: Iterable[Event]) -> dict[str, Any]:
        """The events as a glTF ``extras`` value, as the viewer reads it (``handhold
        view`` puts them on the timeline): ``{"events": [{"name": type, "time": seconds,
        ...the record's other fields}, ...]}``.

        Examples
        --------
        >>> EventLog.gltf_extras([AnimFinished(4.0, "wheel", "Turn")])
        {'events': [{'name': 'AnimFinished', 'time': 4.0, 'object': 'wheel', 'animation': 'Turn'}]}
        """
        out = []
        for rec in EventLog.records(events):
            name, time_s = rec.pop("type"), rec.pop("time_s")
            out.append({"name": name, "time": time_s, **rec})
        return {"events": out}

    @staticmethod
    def read(stream: IO[str]) -> list[dict[str, Any]]:
        """The records of a JSON-lines log."""
        return [json.loads(line) for line in stream if line.strip()]


# ---- waiting -----------------------------------------------------------------------------


class ActionLike(Protocol):
    """What a wait needs of an action handle: its ``status``."""

    @property
    def status(self) -> str: ...


Waitable: TypeAlias = "EventPattern | ActionLike"


@dataclass(frozen=True, eq=False)
class Wait:
    """What a task waits for; a task yields one and is resumed with the result.

    Attributes
    ----------
    items : tuple of EventPattern or action handle
        Events to wait for (the next matching one) and actions to wait the end of.
    mode : {'any', 'all'}
        Resume at the first item that happens (result ``(index, event or action)``), or
        once every item has happened (result: the list of events and actions, in order).
    timeout_s : float or None
        Give up after this many simulated seconds: the result is then ``(None, None)``
        (``any``) or ``None`` (``all``). With no items it is a plain wait (result ``True``).
    next_event : bool
        Take the next event about anything the task follows (the paper's
        ``WaitAndReceiveEvent``); the result is ``(0, event)``.
    """

    items: tuple[Any, ...] = ()
    mode: Literal["any", "all"] = "any"
    timeout_s: float | None = None
    next_event: bool = False

    def __post_init__(self) -> None:
        if self.timeout_s is not None and not (self.timeout_s >= 0 and self.timeout_s < math.inf):
            raise ValueError(f"a timeout is a number of seconds >= 0, got {self.timeout_s!r}")
        if not self.items and self.timeout_s is None and not self.next_event:
            raise ValueError("a wait needs something to wait for: events, actions or a time")
        for item in self.items:
            if not isinstance(item, EventPattern) and not hasattr(item, "status"):
                raise ValueError(f"cannot wait for {item!r}: not an event pattern or an action")

    @classmethod
    def event(cls, *patterns: EventPattern, timeout_s: float | None = None) -> Wait:
        """The next event matching one of ``patterns``."""
        return cls(tuple(patterns), "any", timeout_s)

    @classmethod
    def time(cls, seconds: float) -> Wait:
        """``seconds`` of simulated time."""
        return cls((), "any", seconds)


class Task(Protocol):
    """Something the scheduler runs: a Lua script or a Python generator.

    ``resume(result)`` runs it until it waits again (returns the :class:`Wait`) or ends
    (returns None); it raises :class:`TaskFailed` when the task stops with an error.
    ``begin_step()`` is called once per simulation step before any resume (budgets)."""

    name: str

    def resume(self, result: Any) -> Wait | None: ...

    def begin_step(self) -> None: ...


class TaskFailed(Exception):  # noqa: N818 - "a task failed" reads as the event it is
    """A task stopped with an error; the message is ``script.lua:line: what``."""


@dataclass(eq=False)
class _State:
    id: int
    task: Task
    interest: set[str]
    pinned: frozenset[str]
    inbox: deque[tuple[dict[str, Any], Event]] = field(default_factory=deque)
    wait: Wait | None = None
    wait_seq: int = 0
    got: list[Any] | None = None
    ready: bool = True
    result: Any = None
    done: bool = False
    on_end: Callable[[str | None], None] | None = None


#: Events kept for a task that follows a busy subject but has not waited for a while.
MAX_INBOX: Final = 100_000


class Scheduler:
    """Runs tasks that wait for events, actions and time, over an :class:`EventBus`.

    Delivery rules (what a reader of a script can rely on):

    - A task *follows* subjects (names of humans and objects): the ones it was started with
      (its human, its object), every one it waits for by name, and every one its script
      layer adds with :meth:`follow` (an object it used) until :meth:`unfollow`.
    - Every event about a followed subject (its record's ``human``, ``object`` or ``user``)
      goes into the task's inbox in emission order, also while the task runs or waits for
      something else, so an event that happens before the task waits for it is not lost
      (``WalkTo`` then ``WaitUntilEvent(WalkReached(Human))`` never misses a walk that ends
      at once). A wait takes the first matching event of the inbox and drops the events
      before it; ``WaitAndReceiveEvent`` takes the first one.
    - An event pattern about no subject (a :class:`UserEvent` by name) sees the events
      emitted while the task waits for it.
    - Actions are checked once per step (an action that ended resumes its waiter).
    - A time or timeout is met at the first step whose time reaches it.
    - :meth:`run_ready` resumes ready tasks in rounds, in the order they were added; a task
      made ready by another's events in the same step runs in the next round, at most
      ``max_rounds`` rounds per step (then the next step).
    """

    def __init__(self, bus: EventBus, *, now: Callable[[], float], max_rounds: int = 16) -> None:
        self.bus = bus
        self.now = now
        self.max_rounds = max_rounds
        self._tasks: dict[int, _State] = {}
        self._interest: dict[str, set[int]] = {}
        self._global: dict[str, set[int]] = {}
        self._action_waiters: set[int] = set()
        self._timers: list[tuple[float, int, int, int]] = []
        self._ready: list[int] = []
        self._next = 0
        self._seq = 0
        self._cancel = bus.subscribe(self._on_event)

    # ---- tasks -------------------------------------------------------------------------

    def add(
        self,
        task: Task,
        *,
        follows: Iterable[str] = (),
        on_end: Callable[[str | None], None] | None = None,
    ) -> int:
        """Add ``task`` (it starts at the next :meth:`run_ready`); returns its id.

        ``on_end(message)`` is called when it ends: None when it finished, the error
        message when it failed."""
        tid = self._next
        self._next += 1
        names = frozenset(follows)
        st = _State(tid, task, set(names), names, on_end=on_end)
        self._tasks[tid] = st
        for n in names:
            self._interest.setdefault(n, set()).add(tid)
        self._ready.append(tid)
        return tid

    def follow(self, tid: int, subject: str) -> None:
        """Task ``tid`` follows ``subject`` from now on."""
        st = self._tasks[tid]
        if subject not in st.interest:
            st.interest.add(subject)
            self._interest.setdefault(subject, set()).add(tid)

    def unfollow(self, tid: int, subject: str) -> None:
        """Task ``tid`` stops following ``subject`` (not one it was started with)."""
        st = self._tasks[tid]
        if subject in st.interest and subject not in st.pinned:
            st.interest.discard(subject)
            self._interest[subject].discard(tid)

    @property
    def running(self) -> int:
        """How many tasks have not ended."""
        return sum(1 for st in self._tasks.values() if not st.done)

    def waiting_for(self, tid: int) -> Wait | None:
        """What task ``tid`` waits for now (None when it is ready or ended)."""
        st = self._tasks[tid]
        return None if st.done or st.ready else st.wait

    def is_done(self, tid: int) -> bool:
        """Whether task ``tid`` has ended."""
        return self._tasks[tid].done

    # ---- events ------------------------------------------------------------------------

    def _on_event(self, event: Event) -> None:
        rec = event_record(event)
        seen: set[int] = set()
        for key in SUBJECT_FIELDS:
            name = rec.get(key)
            if not isinstance(name, str):
                continue
            for tid in self._interest.get(name, ()):
                if tid in seen:
                    continue
                seen.add(tid)
                st = self._tasks[tid]
                st.inbox.append((rec, event))
                if len(st.inbox) > MAX_INBOX:
                    st.inbox.popleft()
                if not st.ready and st.wait is not None:
                    self._drain(st)
        for tid in list(self._global.get(rec["type"], ())):
            st = self._tasks[tid]
            if tid not in seen and not st.ready and st.wait is not None:
                self._offer(st, rec, event)

    def _offer(self, st: _State, rec: dict[str, Any], event: Event) -> bool:
        """Give one event to a waiting task; True when it made the task ready."""
        w = st.wait
        assert w is not None
        if w.next_event:
            self._deliver(st, (0, event))
            return True
        for i, item in enumerate(w.items):
            if isinstance(item, EventPattern) and item.matches_record(rec):
                if w.mode == "any":
                    self._deliver(st, (i, event))
                    return True
                assert st.got is not None
                if st.got[i] is None:
                    st.got[i] = event
                    break
        if w.mode == "all" and st.got is not None and all(g is not None for g in st.got):
            self._deliver(st, list(st.got))
            return True
        return False

    def _drain(self, st: _State) -> None:
        while st.inbox and not st.ready:
            rec, event = st.inbox.popleft()
            self._offer(st, rec, event)

    def _deliver(self, st: _State, result: Any) -> None:
        w = st.wait
        if w is not None:
            for item in w.items:
                if isinstance(item, EventPattern) and not item.subjects:
                    self._global.get(item.type, set()).discard(st.id)
        self._action_waiters.discard(st.id)
        st.ready = True
        st.result = result
        st.wait = None
        st.got = None
        self._ready.append(st.id)

    def _check_actions(self, st: _State) -> None:
        w = st.wait
        if w is None or st.ready:
            return
        for i, item in enumerate(w.items):
            if isinstance(item, EventPattern) or item.status == "running":
                continue
            if w.mode == "any":
                self._deliver(st, (i, item))
                return
            assert st.got is not None
            st.got[i] = item
        if w.mode == "all" and st.got is not None and all(g is not None for g in st.got):
            self._deliver(st, list(st.got))

    def _register(self, st: _State, w: Wait) -> None:
        st.wait = w
        st.ready = False
        st.wait_seq += 1
        st.got = [None] * len(w.items) if w.mode == "all" else None
        has_actions = False
        for item in w.items:
            if isinstance(item, EventPattern):
                if item.subjects:
                    for s in item.subjects:
                        self.follow(st.id, s)
                else:
                    self._global.setdefault(item.type, set()).add(st.id)
            else:
                has_actions = True
        if w.timeout_s is not None:
            self._seq += 1
            heapq.heappush(self._timers, (self.now() + w.timeout_s, self._seq, st.id, st.wait_seq))
        self._drain(st)
        if has_actions and not st.ready:
            self._action_waiters.add(st.id)
            self._check_actions(st)

    # ---- running -----------------------------------------------------------------------

    def _timeouts(self) -> None:
        now = self.now() + 1e-9
        while self._timers and self._timers[0][0] <= now:
            _, _, tid, seq = heapq.heappop(self._timers)
            st = self._tasks[tid]
            if st.done or st.ready or st.wait_seq != seq or st.wait is None:
                continue
            w = st.wait
            if not w.items and not w.next_event:
                self._deliver(st, True)
            else:
                self._deliver(st, None if w.mode == "all" else (None, None))

    def _end(self, st: _State, message: str | None) -> None:
        st.done = True
        st.ready = False
        st.wait = None
        st.inbox.clear()
        for n in st.interest:
            self._interest.get(n, set()).discard(st.id)
        for waiting in self._global.values():
            waiting.discard(st.id)
        self._action_waiters.discard(st.id)
        if message is not None:
            self.bus.emit(ScriptFailed(self.now(), st.task.name, message))
        if st.on_end is not None:
            st.on_end(message)

    def run_ready(self) -> int:
        """Resume every task that can go on now; returns how many resumes ran.

        Call once per simulation step, after the step's events were emitted."""
        for st in self._tasks.values():
            if not st.done:
                st.task.begin_step()
        for tid in sorted(self._action_waiters):
            self._check_actions(self._tasks[tid])
        self._timeouts()
        resumed = 0
        for _ in range(self.max_rounds):
            if not self._ready:
                break
            batch, self._ready = sorted(set(self._ready)), []
            for tid in batch:
                st = self._tasks[tid]
                if st.done or not st.ready:
                    continue
                result, st.result = st.result, None
                resumed += 1
                try:
                    w = st.task.resume(result)
                except TaskFailed as exc:
                    self._end(st, str(exc))
                    continue
                if w is None:
                    self._end(st, None)
                else:
                    self._register(st, w)
        return resumed

    def close(self) -> None:
        """Stop listening to the bus."""
        self._cancel()


def generator_task(name: str, gen: Iterator[Any] | Any) -> Task:
    """A :class:`Task` from a Python generator that yields :class:`Wait` values and gets
    each wait's result back (trusted code: its exceptions are reported as
    ``file:line: message`` of the innermost frame)."""
    return _GeneratorTask(name, gen)


class _GeneratorTask:
    def __init__(self, name: str, gen: Any) -> None:
        self.name = name
        self._gen = gen
        self._started = False

    def begin_step(self) -> None:
        pass

    def resume(self, result: Any) -> Wait | None:
        try:
            if not self._started:
                self._started = True
                w = next(self._gen)
            else:
                w = self._gen.send(result)
        except StopIteration:
            return None
        except Exception as exc:
            import traceback

            frames: Sequence[traceback.FrameSummary] = traceback.extract_tb(exc.__traceback__)
            where = (
                f"{os.path.basename(frames[-1].filename)}:{frames[-1].lineno}: " if frames else ""
            )
            raise TaskFailed(f"{where}{type(exc).__name__}: {exc}") from exc
        if not isinstance(w, Wait):
            raise TaskFailed(f"{self.name}: a script task must yield a Wait, got {w!r}")
        return w
