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
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Final, Literal, TypeVar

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
    "Frame",
    "GraspClosed",
    "LookEnded",
    "LookStarted",
    "ReachReached",
    "Released",
    "Simulation",
    "WalkReached",
]

ClaimKind = Literal["slot", "handTarget"]
ClaimState = Literal["free", "claimed", "occupied"]
ActionStatus = Literal["running", "done", "failed"]
_E = TypeVar("_E", bound="Event")

#: The default simulation rate: 60 steps a second, a display's frame rate.
DEFAULT_STEP_S: Final = 1.0 / 60.0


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
        self, scene: Scene | None = None, *, step_s: float = DEFAULT_STEP_S, record: bool = True
    ) -> None:
        from handhold.scene import Scene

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
        self, name: str, *, min_xz: tuple[float, float], max_xz: tuple[float, float]
    ) -> None:
        """Add a floor footprint (x-z rectangle, world) that walks go around."""
        from handhold.human.walk import Footprint

        self.obstacles.append(
            Footprint(
                name, (float(min_xz[0]), float(min_xz[1])), (float(max_xz[0]), float(max_xz[1]))
            )
        )

    def object_mesh(self, name: str) -> tuple[Any, Any] | None:
        """(vertices, faces) of an object in object space, if known."""
        return self._meshes.get(name)

    def grasp_for(self, hand: HandModel, obj: str, region: str, params: str | None) -> GraspResult:
        """The grasp of ``obj``'s region for ``hand`` (cached per hand size and side)."""
        from handhold.field import ObjectSdf
        from handhold.grasp import grasp

        so = self.scene.instance(obj).definition
        spec = so.grasp_region(region)
        sets = [p for p in spec.params if params is None or p.name == params]
        sets = [p for p in sets if hand.side in p.hands] or sets
        if not sets:
            raise KeyError(f"grasp region {region!r} of {obj!r} has no parameter set {params!r}")
        key = (so.name, region, sets[0].name, hand.side, hand.hand_length_m, hand.hand_breadth_m)
        if key not in self._grasps:
            mesh = self._meshes.get(obj)
            sdf = None
            if mesh is not None:
                if obj not in self._sdfs:
                    self._sdfs[obj] = ObjectSdf.from_mesh(*mesh)
                sdf = self._sdfs[obj]
            capsules = so.region_capsules(region)
            result = grasp(capsules, hand, sets[0].to_grasp_params(), obstacle=sdf)
            if not result.success and sdf is not None:
                result = grasp(capsules, hand, sets[0].to_grasp_params())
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
        if self.record:
            self.frames.append(self.snapshot())
        return self.events.since(first)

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
