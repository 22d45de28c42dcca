"""The simulation's clock and event bus: what happened, when, delivered in order.

:class:`Clock` is the fixed-step simulated time (default 60 Hz): time is ``frame * step_s``,
never a running float sum, so the same inputs give the same frames. :class:`EventBus`
delivers time-stamped :class:`Event` values to subscribers and keeps every one, in order.
The scene graph's events are defined here too, so a script or a virtual human imports the
events without the scene: :class:`ClaimChanged`, :class:`AttribChanged`,
:class:`AnimStarted` and :class:`AnimFinished` (the paper's names).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final, Literal, TypeVar

from handhold.smartobject.model import PropertyValue

__all__ = [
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
]

ClaimKind = Literal["slot", "handTarget"]
ClaimState = Literal["free", "claimed", "occupied"]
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
