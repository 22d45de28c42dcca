"""The scene graph: nodes, smart-object instances, object animations, semantic queries, claims.

A :class:`Scene` holds named nodes with local transforms (position + quaternion ``x y z w``)
and parents: plain groups, virtual humans, and smart-object instances
(:meth:`Scene.add_object`), each an instance of a shared
:class:`~handhold.smartobject.SmartObject` definition with its own run-time attributes (a
copy of the definition's properties that scripts may change). Inside an instance, the
definition's nodes (moving parts) play the definition's animations: an animation started
at ``t0`` (:meth:`Scene.start_animation`) moves its node from rest to its last pose over
its duration and then holds it, so every query that takes a time ``t`` — world frames of
hand targets, standing positions, grasp regions — follows the animated parts. Before an
animation starts its node is at rest; starting it again plays it again from its start.

A grasp region with a ``regrip`` window (a wheel's rim) is held hand over hand: its hand
targets follow the node's turn over one window, then jump one window back, onto the same
rim (:meth:`Scene.region_follow`), so no hand is asked to turn with the wheel beyond a
wrist's and shoulder's range, and a turn of whole windows leaves the targets where they
started (the next operator finds them there).

Queries: :meth:`Scene.objects_with` (a property, or a property with a value),
:meth:`Scene.grasp_regions_near` (by name or activity, sorted by distance),
:meth:`Scene.hand_targets`, :meth:`Scene.position_in_world`, :meth:`Scene.free_slots`,
:meth:`Scene.free_hand_targets`.

Claims: a user claims a slot or a hand target (:meth:`Scene.claim_slot`,
:meth:`Scene.claim_hand_target`), uses it (:meth:`Scene.occupy`) and releases it
(:meth:`Scene.release`); a second claim of a held target is refused and releasing twice is
an error, both with :class:`ClaimError`. Every change is an event on :attr:`Scene.events`:
:class:`ClaimChanged`, :class:`AttribChanged` (a property set, or a hand target or
position moved by an animation), :class:`AnimStarted` and :class:`AnimFinished`, emitted
by :meth:`Scene.advance_to` as the clock moves.

Conventions: metres, radians, seconds; right-handed, +Y up; world matrices are (4, 4)
float64 with the translation in the last column.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

from handhold._typing import FloatArray
from handhold.sim import (
    AnimFinished,
    AnimStarted,
    AttribChanged,
    Claim,
    ClaimChanged,
    ClaimKind,
    ClaimState,
    Event,
    EventBus,
)
from handhold.smartobject.model import (
    Animation,
    Keyframes,
    Node,
    Property,
    PropertyValue,
    Rotate,
    SmartObject,
    Translate,
)
from handhold.transforms import (
    Quat,
    Vec3,
    quat_from_axis_angle,
    quat_from_matrix,
    quat_slerp,
    rigid_inverse,
    transform_matrix,
)

__all__ = [
    "ClaimError",
    "HandTargetPose",
    "ObjectInstance",
    "RegionHit",
    "Scene",
    "SceneNode",
    "StandPose",
]

NodeKind = Literal["group", "object", "human"]


# Rest transforms of a smart object's nodes and hand targets (frozen values, so cached by
# value): a crowd's held hands ask for their moving targets every step.
@functools.lru_cache(maxsize=4096)
def _rest_matrix(position: Vec3, rotation: Quat) -> FloatArray:
    """:func:`~handhold.transforms.transform_matrix` of a rest frame (read-only)."""
    m = transform_matrix(position, rotation)
    m.setflags(write=False)
    return m


@functools.lru_cache(maxsize=1024)
def _chain_at_rest(chain: tuple[Node, ...]) -> FloatArray:
    """A node chain's rest transform in its object (read-only)."""
    m = np.eye(4)
    for node in chain:
        m = m @ _rest_matrix(node.position, node.rotation)
    m.setflags(write=False)
    return m


@functools.lru_cache(maxsize=1024)
def _chain_at_rest_inverse(chain: tuple[Node, ...]) -> FloatArray:
    """The inverse of :func:`_chain_at_rest` (read-only)."""
    m = rigid_inverse(_chain_at_rest(chain))
    m.setflags(write=False)
    return m


class ClaimError(RuntimeError):
    """A claim refused (the target is held) or misused (released twice, unknown)."""


# ---- scene contents --------------------------------------------------------------------


@dataclass(frozen=True)
class SceneNode:
    """A node of the scene: a group, a virtual human or a smart-object instance.

    Attributes
    ----------
    name : str
        Unique in the scene.
    kind : {'group', 'object', 'human'}
    parent : str or None
    position : (float, float, float)
        Relative to the parent, metres.
    rotation : (float, float, float, float)
        Relative to the parent, x y z w.
    """

    name: str
    kind: NodeKind
    parent: str | None
    position: Vec3 = (0.0, 0.0, 0.0)
    rotation: Quat = (0.0, 0.0, 0.0, 1.0)


@dataclass(eq=False)
class ObjectInstance:
    """A smart object placed in a scene.

    Attributes
    ----------
    name : str
        Its scene node's name.
    definition : SmartObject
        Shared between instances; never changed by the scene.
    attributes : dict of str to property value
        Run-time state: the definition's properties, then whatever scripts set.
    """

    name: str
    definition: SmartObject
    attributes: dict[str, PropertyValue] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class RegionHit:
    """A grasp region found by :meth:`Scene.grasp_regions_near`.

    Attributes
    ----------
    object : str
    region : str
    distance_m : float
        From the query point to the region's centre line, in the world at the query time.
    closest_point : (3,) float64
        The nearest point of the centre line, world space.
    activities : tuple of str
    """

    object: str
    region: str
    distance_m: float
    closest_point: FloatArray
    activities: tuple[str, ...]


@dataclass(frozen=True, eq=False)
class HandTargetPose:
    """A hand target in world space at a time.

    Attributes
    ----------
    object, name : str
    hand : {'left', 'right'}
    matrix : (4, 4) float64
        The wrist frame in the world (``target_in_world``).
    """

    object: str
    name: str
    hand: str
    matrix: FloatArray

    @property
    def position(self) -> FloatArray:
        """(3,) float64: the wrist position."""
        return self.matrix[:3, 3].copy()

    @property
    def rotation(self) -> Quat:
        """The wrist rotation, x y z w."""
        return quat_from_matrix(self.matrix)


@dataclass(frozen=True, eq=False)
class StandPose:
    """A standing position in world space: where to stand and the unit direction to face."""

    object: str
    name: str
    position: FloatArray
    facing: FloatArray


_ANY: Final = object()


def _segment_distances(point: FloatArray, line: FloatArray) -> tuple[float, FloatArray]:
    """Distance from ``point`` (3,) to the polyline ``line`` (k, 3) and the nearest point."""
    if len(line) == 1:
        return float(np.linalg.norm(point - line[0])), line[0].copy()
    a, b = line[:-1], line[1:]
    d = b - a
    dd = np.einsum("ij,ij->i", d, d)
    u = np.divide(np.einsum("ij,ij->i", point - a, d), dd, out=np.zeros(len(d)), where=dd > 0)
    p = a + np.clip(u, 0.0, 1.0)[:, None] * d
    dist = np.linalg.norm(p - point, axis=1)
    i = int(np.argmin(dist))
    return float(dist[i]), p[i]


class Scene:
    """A scene graph with smart-object instances, a clock, claims and an event bus.

    Examples
    --------
    >>> from handhold.smartobject import SmartObject, Features, Geometry, Rotate
    >>> so = SmartObject("Wheel", Geometry("w.obj"), Features(0, 0, 0.0, ()))
    >>> _ = so.add_node("rim")
    >>> _ = so.add_hand_target("Left", hand="left", position=(-0.2, 0, 0), node="rim")
    >>> _ = so.add_animation("Turn", node="rim", duration_s=2.0,
    ...                      motion=Rotate((0, 0, 1), -math.pi))
    >>> scene = Scene()
    >>> _ = scene.add_object("wheel", so, position=(0, 1, 0))
    >>> scene.start_animation("wheel", "Turn")
    >>> scene.hand_target_in_world("wheel", "Left", t=2.0)[:3, 3].round(6) + 0.0
    array([0.2, 1. , 0. ])
    """

    def __init__(self) -> None:
        self._nodes: dict[str, SceneNode] = {}
        self._objects: dict[str, ObjectInstance] = {}
        self._starts: dict[tuple[str, str], float] = {}
        self._claims: dict[int, tuple[Claim, ClaimState | Literal["released"]]] = {}
        self._holders: dict[tuple[str, ClaimKind, str], int] = {}
        # The free slots by activity ("" for any): kept up to date by claims and releases,
        # so that a crowd's queries need not scan every object.
        self._free_slots: dict[str, set[tuple[str, str]]] = {"": set()}
        # World transforms of nodes, dropped when a node (or, for a parent, any) moves.
        self._world: dict[str, FloatArray] = {}
        self._parents: set[str] = set()
        self._next_claim = 1
        self.time_s = 0.0
        self.events = EventBus()

    def __repr__(self) -> str:
        objects = ", ".join(sorted(self._objects)[:8]) + (", …" if len(self._objects) > 8 else "")
        held = sum(1 for _, state in self._claims.values() if state != "released")
        return (
            f"Scene({len(self._nodes)} nodes, {len(self._objects)} objects [{objects}], "
            f"{held} active claims)"
        )

    # ---- building ---------------------------------------------------------------------

    def _add(self, node: SceneNode) -> SceneNode:
        if node.name in self._nodes:
            raise ValueError(f"the scene already has a node {node.name!r}; names are unique")
        if node.parent is not None and node.parent not in self._nodes:
            raise KeyError(f"parent {node.parent!r} of {node.name!r} is not in the scene")
        self._nodes[node.name] = node
        if node.parent is not None:
            self._parents.add(node.parent)
        return node

    def add_group(
        self,
        name: str,
        *,
        parent: str | None = None,
        position: Iterable[float] = (0.0, 0.0, 0.0),
        rotation: Iterable[float] = (0.0, 0.0, 0.0, 1.0),
    ) -> SceneNode:
        """Add a plain node (a room, a table ...) to group others under."""
        return self._add(SceneNode(name, "group", parent, _v3(position), _q(rotation)))

    def add_human(
        self,
        name: str,
        *,
        parent: str | None = None,
        position: Iterable[float] = (0.0, 0.0, 0.0),
        rotation: Iterable[float] = (0.0, 0.0, 0.0, 1.0),
    ) -> SceneNode:
        """Add a virtual human's root node (its skeleton is the animation work's)."""
        return self._add(SceneNode(name, "human", parent, _v3(position), _q(rotation)))

    def add_object(
        self,
        name: str,
        definition: SmartObject,
        *,
        parent: str | None = None,
        position: Iterable[float] = (0.0, 0.0, 0.0),
        rotation: Iterable[float] = (0.0, 0.0, 0.0, 1.0),
    ) -> ObjectInstance:
        """Place an instance of ``definition``; its attributes start as its properties."""
        self._add(SceneNode(name, "object", parent, _v3(position), _q(rotation)))
        inst = ObjectInstance(name, definition, {p.name: p.value for p in definition.properties})
        self._objects[name] = inst
        for slot in definition.slots:
            self._index_slot(name, slot.name, free=True)
        return inst

    def set_transform(
        self,
        name: str,
        *,
        position: Iterable[float] | None = None,
        rotation: Iterable[float] | None = None,
    ) -> SceneNode:
        """Move a node relative to its parent (e.g. a human that walked)."""
        old = self.node(name)
        new = SceneNode(
            name,
            old.kind,
            old.parent,
            old.position if position is None else _v3(position),
            old.rotation if rotation is None else _q(rotation),
        )
        self._nodes[name] = new
        if name in self._parents:
            self._world.clear()
        else:
            self._world.pop(name, None)
        return new

    def node(self, name: str) -> SceneNode:
        """The node ``name`` (KeyError if none)."""
        try:
            return self._nodes[name]
        except KeyError:
            raise KeyError(f"the scene has no node {name!r}") from None

    def nodes(self, kind: NodeKind | None = None) -> list[SceneNode]:
        """The nodes (of one kind), in the order they were added."""
        return [n for n in self._nodes.values() if kind is None or n.kind == kind]

    def children(self, name: str | None) -> list[str]:
        """Names of the nodes whose parent is ``name`` (None: the top level), in order."""
        return [n.name for n in self._nodes.values() if n.parent == name]

    def instance(self, name: str) -> ObjectInstance:
        """The smart-object instance ``name`` (KeyError if none)."""
        try:
            return self._objects[name]
        except KeyError:
            raise KeyError(f"the scene has no smart object {name!r}") from None

    def instances(self) -> list[ObjectInstance]:
        """Every instance, sorted by name."""
        return [self._objects[k] for k in sorted(self._objects)]

    # ---- transforms -------------------------------------------------------------------

    def world_matrix(self, name: str) -> FloatArray:
        """(4, 4) world transform of scene node ``name``."""
        got = self._world.get(name)
        if got is None:
            got = self._world[name] = self._compose(name)
        return got.copy()

    def _compose(self, name: str) -> FloatArray:
        m = np.eye(4)
        cur: str | None = name
        seen = 0
        while cur is not None:
            n = self.node(cur)
            m = transform_matrix(n.position, n.rotation) @ m
            cur = n.parent
            seen += 1
            if seen > len(self._nodes):
                raise RuntimeError("the scene graph has a cycle")
        return m

    def _fraction(self, obj: str, a: Animation, t: float) -> float | None:
        start = self._starts.get((obj, a.name))
        if start is None or t < start:
            return None
        return min(1.0, (t - start) / a.duration_s)

    def _delta(
        self, obj: str, a: Animation, t: float, regrip: tuple[float, float] | None = None
    ) -> FloatArray:
        frac = self._fraction(obj, a, t)
        if frac is None:
            return np.eye(4)
        m = a.motion
        if isinstance(m, Rotate):
            angle = m.angle_rad * frac
            if regrip is not None:
                # Hand over hand: a hand on a rim follows it over one window of `period`,
                # then takes hold again one window back (module docstring).
                period, phase = regrip
                turned = abs(angle)
                back = turned - period * math.floor(phase + turned / period)
                angle = back if angle >= 0 else -back
            return transform_matrix(rotation=quat_from_axis_angle(m.axis, angle))
        if isinstance(m, Translate):
            axis = np.asarray(m.axis) / np.linalg.norm(m.axis)
            return transform_matrix(position=axis * m.distance_m * frac)
        return _keyframe(m, frac * a.duration_s)

    def _part_in_object(
        self,
        inst: ObjectInstance,
        part: str,
        t: float | None,
        regrip: tuple[float, float] | None = None,
    ) -> FloatArray:
        chain = inst.definition.node_chain(part)
        if t is None:
            return _chain_at_rest(tuple(chain)).copy()
        m = np.eye(4)
        for node in chain:
            m = m @ _rest_matrix(node.position, node.rotation)
            for a in inst.definition.animations:
                if a.node == node.name:
                    m = m @ self._delta(inst.name, a, t, regrip if a.node == part else None)
        return m

    def _follow(
        self, obj: str, part: str | None, t: float | None, regrip: tuple[float, float] | None = None
    ) -> FloatArray:
        """Object-space points attached to ``part`` at rest -> world at time ``t``
        (``regrip``: the (window, phase) of a rim held hand over hand)."""
        inst = self.instance(obj)
        world = self.world_matrix(obj)
        if part is None:
            return world
        now = self.time_s if t is None else t
        moved = self._part_in_object(inst, part, now, regrip)
        rest_inverse = _chain_at_rest_inverse(tuple(inst.definition.node_chain(part)))
        out: FloatArray = world @ moved @ rest_inverse
        return out

    def part_matrix(self, obj: str, part: str, *, t: float | None = None) -> FloatArray:
        """(4, 4) world frame of moving part ``part`` of instance ``obj`` at time ``t``
        (default: now)."""
        inst = self.instance(obj)
        return self.world_matrix(obj) @ self._part_in_object(
            inst, part, self.time_s if t is None else t
        )

    # ---- frames of an instance ----------------------------------------------------------

    def region_follow(self, obj: str, region: str, *, t: float | None = None) -> FloatArray:
        """Object-space points held on grasp region ``region`` -> world at time ``t``: the
        region's node's motion, and for a region with a ``regrip`` window (a rim turned
        hand over hand) the turn within the current window only."""
        r = self.instance(obj).definition.grasp_region(region)
        regrip = None if r.regrip_rad is None else (r.regrip_rad, r.regrip_phase)
        return self._follow(obj, r.node, t, regrip)

    def hand_target_in_world(self, obj: str, name: str, *, t: float | None = None) -> FloatArray:
        """(4, 4) world wrist frame of hand target ``name`` of ``obj`` at time ``t`` (a
        target on a region turned hand over hand follows it as :meth:`region_follow`)."""
        so = self.instance(obj).definition
        h = so.hand_target(name)
        local = _rest_matrix(h.position, h.rotation)
        if h.region is not None and h.node is not None:
            r = so.grasp_region(h.region)
            if r.regrip_rad is not None and r.node == h.node:
                return self.region_follow(obj, h.region, t=t) @ local
        return self._follow(obj, h.node, t) @ local

    def hand_targets(
        self, obj: str, *, t: float | None = None, hand: str | None = None
    ) -> list[HandTargetPose]:
        """Every hand target of ``obj`` (of one ``hand``) in world space, in file order."""
        return [
            HandTargetPose(obj, h.name, h.hand, self.hand_target_in_world(obj, h.name, t=t))
            for h in self.instance(obj).definition.hand_targets
            if hand is None or h.hand == hand
        ]

    def position_in_world(self, obj: str, name: str, *, t: float | None = None) -> StandPose:
        """Standing position ``name`` of ``obj`` in world space (``facing`` normalised)."""
        p = self.instance(obj).definition.position(name)
        m = self._follow(obj, p.node, t)
        facing = m[:3, :3] @ np.asarray(p.facing)
        return StandPose(
            obj,
            name,
            m[:3, :3] @ np.asarray(p.position) + m[:3, 3],
            facing / np.linalg.norm(facing),
        )

    def positions(self, obj: str, *, t: float | None = None) -> list[StandPose]:
        """Every standing position of ``obj`` in world space, in file order."""
        return [
            self.position_in_world(obj, p.name, t=t)
            for p in self.instance(obj).definition.positions
        ]

    def region_centre_line(self, obj: str, region: str, *, t: float | None = None) -> FloatArray:
        """(k, 3) float64: the section centres of grasp region ``region`` in the world."""
        so = self.instance(obj).definition
        r = so.grasp_region(region)
        centres = so.features.tube(r.tube).centres[r.sections[0] : r.sections[1]]
        m = self._follow(obj, r.node, t)
        out: FloatArray = centres @ m[:3, :3].T + m[:3, 3]
        return out

    # ---- animations and the clock -------------------------------------------------------

    def start_animation(self, obj: str, name: str) -> None:
        """Start animation ``name`` of ``obj`` now (again from its start if it ran before)."""
        self.instance(obj).definition.animation(name)
        self._starts[(obj, name)] = self.time_s
        self.events.emit(AnimStarted(self.time_s, obj, name))

    def animation_progress(self, obj: str, name: str, *, t: float | None = None) -> float | None:
        """How far animation ``name`` of ``obj`` is at ``t``: None before it starts, then
        0 to 1 (1 once finished)."""
        a = self.instance(obj).definition.animation(name)
        return self._fraction(obj, a, self.time_s if t is None else t)

    def advance_to(self, t: float) -> tuple[Event, ...]:
        """Move the clock to ``t`` and emit what happened in between, in this order: an
        :class:`AttribChanged` for every hand target and position that a playing
        animation moved (instances by name, then file order), then an
        :class:`AnimFinished` for every animation that ended (by end time).

        Returns
        -------
        tuple of Event
            The events of this step.

        Raises
        ------
        ValueError
            If ``t`` is before the current time.
        """
        t0 = self.time_s
        if not t >= t0:
            raise ValueError(f"time runs forward: the scene is at {t0!r} s, asked for {t!r} s")
        first = len(self.events)
        moved: dict[str, set[str]] = {}
        finished: list[tuple[float, str, str]] = []
        for (obj, name), start in self._starts.items():
            a = self.instance(obj).definition.animation(name)
            end = start + a.duration_s
            if t > start and t0 < end:
                moved.setdefault(obj, set()).add(a.node)
            if t0 < end <= t:
                finished.append((end, obj, name))
        self.time_s = float(t)
        for obj in sorted(moved):
            so = self.instance(obj).definition
            for h in so.hand_targets:
                if h.node is not None and moved[obj] & set(_chain(so, h.node)):
                    self.events.emit(AttribChanged(self.time_s, obj, h.name, "handTarget"))
            for p in so.positions:
                if p.node is not None and moved[obj] & set(_chain(so, p.node)):
                    self.events.emit(AttribChanged(self.time_s, obj, p.name, "position"))
        for end, obj, name in sorted(finished):
            self.events.emit(AnimFinished(end, obj, name))
        return self.events.since(first)

    # ---- attributes and queries ---------------------------------------------------------

    def set_attribute(self, obj: str, name: str, value: PropertyValue) -> None:
        """Set a run-time attribute of ``obj`` and emit :class:`AttribChanged`.

        Raises
        ------
        ValueError
            If the attribute exists with another type (a boolean stays a boolean).
        """
        inst = self.instance(obj)
        old = next((p for p in inst.definition.properties if p.name == name), None)
        checked = Property(name, value, old.type if old is not None else None)
        inst.attributes[name] = checked.value
        self.events.emit(AttribChanged(self.time_s, obj, name, "property", checked.value))

    def objects_with(self, attribute: str, value: object = _ANY) -> list[str]:
        """Names of the instances that have ``attribute`` (equal to ``value`` when given),
        sorted.

        Examples
        --------
        >>> Scene().objects_with("material", "steel")
        []
        """
        return sorted(
            name
            for name, inst in self._objects.items()
            if attribute in inst.attributes
            and (value is _ANY or inst.attributes[attribute] == value)
        )

    def grasp_regions_near(
        self,
        point: npt.ArrayLike,
        *,
        activity: str | None = None,
        name: str | None = None,
        max_distance_m: float = math.inf,
        t: float | None = None,
    ) -> list[RegionHit]:
        """Grasp regions of every instance near ``point`` (world), nearest first.

        Parameters
        ----------
        point : (3,) float
        activity : str, optional
            Only regions listing this activity.
        name : str, optional
            Only regions with this name.
        max_distance_m : float
            Only regions whose centre line comes this close.
        t : float, optional
            The time (default: now): regions on moving parts are where they are then.

        Returns
        -------
        list of RegionHit
            Sorted by distance, then instance name, then region name.
        """
        p = np.asarray(point, dtype=np.float64).reshape(3)
        hits = []
        for obj in sorted(self._objects):
            for r in self._objects[obj].definition.grasp_regions:
                if activity is not None and activity not in r.activities:
                    continue
                if name is not None and r.name != name:
                    continue
                d, q = _segment_distances(p, self.region_centre_line(obj, r.name, t=t))
                if d <= max_distance_m:
                    hits.append(RegionHit(obj, r.name, d, q, r.activities))
        return sorted(hits, key=lambda h: (h.distance_m, h.object, h.region))

    # ---- claims -----------------------------------------------------------------------

    def _claim(self, user: str, obj: str, kind: ClaimKind, target: str, free: list[str]) -> Claim:
        key = (obj, kind, target)
        held = self._holders.get(key)
        if held is not None:
            holder = self._claims[held][0]
            what = "slot" if kind == "slot" else "hand target"
            others = ", ".join(free) if free else "none"
            raise ClaimError(
                f"{what} {target!r} of {obj!r} is already held by {holder.user!r} (claim "
                f"{holder.id}); wait for its release or take a free {what}: {others}"
            )
        claim = Claim(self._next_claim, user, obj, kind, target)
        self._next_claim += 1
        self._claims[claim.id] = (claim, "claimed")
        self._holders[key] = claim.id
        if kind == "slot":
            self._index_slot(obj, target, free=False)
        self.events.emit(ClaimChanged(self.time_s, claim, "free", "claimed"))
        return claim

    def claim_slot(self, user: str, obj: str, slot: str) -> Claim:
        """Claim slot ``slot`` of ``obj`` for ``user``.

        Raises
        ------
        ClaimError
            If someone holds it (the message names the holder and the free slots).
        KeyError
            If the instance or the slot does not exist.
        """
        self.instance(obj).definition.slot(slot)
        return self._claim(user, obj, "slot", slot, self.free_slots(obj))

    def claim_hand_target(self, user: str, obj: str, hand_target: str) -> Claim:
        """Claim hand target ``hand_target`` of ``obj`` for ``user`` (see :meth:`claim_slot`)."""
        self.instance(obj).definition.hand_target(hand_target)
        return self._claim(user, obj, "handTarget", hand_target, self.free_hand_targets(obj))

    def _active(self, claim: Claim, action: str) -> ClaimState:
        entry = self._claims.get(claim.id)
        if entry is None or entry[0] != claim:
            raise ClaimError(f"{claim} does not belong to this scene")
        state = entry[1]
        if state == "released":
            raise ClaimError(f"cannot {action} {claim}: it was already released")
        return state

    def occupy(self, claim: Claim) -> None:
        """Start using a claimed target (``claimed`` -> ``occupied``).

        Raises
        ------
        ClaimError
            If the claim was released or is already in use.
        """
        if self._active(claim, "use") == "occupied":
            raise ClaimError(f"{claim} is already in use")
        self._claims[claim.id] = (claim, "occupied")
        self.events.emit(ClaimChanged(self.time_s, claim, "claimed", "occupied"))

    def release(self, claim: Claim) -> None:
        """Release a claim (its target becomes free).

        Raises
        ------
        ClaimError
            If it was already released.
        """
        state = self._active(claim, "release")
        self._claims[claim.id] = (claim, "released")
        del self._holders[(claim.object, claim.kind, claim.target)]
        if claim.kind == "slot":
            self._index_slot(claim.object, claim.target, free=True)
        self.events.emit(ClaimChanged(self.time_s, claim, state, "free"))

    def claim_state(self, claim: Claim) -> ClaimState | Literal["released"]:
        """``claimed``, ``occupied`` or ``released``."""
        entry = self._claims.get(claim.id)
        if entry is None:
            raise ClaimError(f"{claim} does not belong to this scene")
        return entry[1]

    def holder(self, obj: str, kind: ClaimKind, target: str) -> Claim | None:
        """The claim holding ``target`` of ``obj``, if any."""
        held = self._holders.get((obj, kind, target))
        return None if held is None else self._claims[held][0]

    def claims(self, user: str | None = None) -> list[Claim]:
        """Active (not released) claims, of ``user`` if given, by id."""
        return [
            c
            for c, state in sorted(self._claims.values(), key=lambda e: e[0].id)
            if state != "released" and (user is None or c.user == user)
        ]

    def free_slots(self, obj: str) -> list[str]:
        """The slots of ``obj`` nobody holds, in file order."""
        so = self.instance(obj).definition
        return [s.name for s in so.slots if (obj, "slot", s.name) not in self._holders]

    def _index_slot(self, obj: str, slot: str, *, free: bool) -> None:
        activities = self._objects[obj].definition.slot(slot).activities
        for activity in ("", *activities):
            entries = self._free_slots.setdefault(activity, set())
            if free:
                entries.add((obj, slot))
            else:
                entries.discard((obj, slot))

    def free_slots_offering(
        self, activity: str = "", *, near: npt.ArrayLike | None = None
    ) -> list[tuple[str, str]]:
        """Every free slot that offers ``activity`` ("" for any), as (object, slot): nearest
        first to the point ``near`` (world; by the object's origin), then by object and slot
        name. From an index kept by claims and releases: the cost grows with the free slots
        offering the activity, not with the scene.

        Examples
        --------
        >>> Scene().free_slots_offering("turn")
        []
        """
        hits = self._free_slots.get(activity, set())
        if near is None:
            return sorted(hits)
        here = np.asarray(near, dtype=np.float64).reshape(3)
        objects = sorted({obj for obj, _ in hits})
        if not objects:
            return []
        where = np.array([self.world_matrix(obj)[:3, 3] for obj in objects])
        d2 = dict(zip(objects, ((where - here) ** 2).sum(axis=1).tolist(), strict=True))
        return sorted(hits, key=lambda h: (d2[h[0]], h[0], h[1]))

    def free_hand_targets(self, obj: str, *, hand: str | None = None) -> list[str]:
        """The hand targets of ``obj`` (of one ``hand``) nobody holds, in file order."""
        so = self.instance(obj).definition
        return [
            h.name
            for h in so.hand_targets
            if (obj, "handTarget", h.name) not in self._holders and (hand is None or h.hand == hand)
        ]


def _chain(so: SmartObject, part: str) -> list[str]:
    return [n.name for n in so.node_chain(part)]


def _keyframe(m: Keyframes, time_s: float) -> FloatArray:
    keys = m.keys
    if time_s <= keys[0].time_s:
        return transform_matrix(keys[0].position, keys[0].rotation)
    for a, b in itertools.pairwise(keys):
        if time_s < b.time_s:
            u = (time_s - a.time_s) / (b.time_s - a.time_s)
            pos = np.asarray(a.position) + u * (np.asarray(b.position) - np.asarray(a.position))
            return transform_matrix(pos, quat_slerp(a.rotation, b.rotation, u))
    return transform_matrix(keys[-1].position, keys[-1].rotation)


def _v3(v: Iterable[float]) -> Vec3:
    x, y, z = (float(c) for c in v)
    if not all(math.isfinite(c) for c in (x, y, z)):
        raise ValueError(f"a position must be finite, got {(x, y, z)}")
    return (x, y, z)


def _q(v: Iterable[float]) -> Quat:
    x, y, z, w = (float(c) for c in v)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not (math.isfinite(n) and abs(n - 1.0) < 1e-6):
        raise ValueError(f"a rotation must be a unit quaternion x y z w, got {(x, y, z, w)}")
    return (x, y, z, w)
