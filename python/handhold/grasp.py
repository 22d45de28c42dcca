"""Grasping: a region of a tube, the designer's grasp parameters, the posture search.

A :class:`GraspRegion` is a chain of consecutive sections of one tube of a
:class:`~handhold.shape.ShapeAnalysis`, turned into a chain of capsules in object space
(one capsule between each pair of consecutive section centres, its radius the mean of
the two section radii). :class:`GraspParams` holds every parameter of the paper (§5):
wrist position along the region, wrist orientation around the tube and its tilt, the
touch tolerance, the thumb mode, the finger spread, the digits that take part, the
maximum number of postures to test and a seed. :func:`grasp` runs the dichotomy search
of the Rust core (``crates/handhold-core/src/grasp.rs``) and returns a
:class:`GraspResult`. The whole object's field :class:`ObjectSdf` and
:func:`measure_against_mesh` (a result checked against the real mesh rather than the
capsules) live in :mod:`handhold.field` and are re-exported here.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal, overload

import numpy as np
import numpy.typing as npt

from handhold._io import atomic_write_text
from handhold._typing import FloatArray
from handhold.field import MeshQuality, ObjectSdf, measure_against_mesh
from handhold.hand import DIGITS, HandModel, Posture, capsule_name
from handhold.shape import ShapeAnalysis

__all__ = [
    "GRASP_TYPES",
    "DigitRealism",
    "GraspBatch",
    "GraspParams",
    "GraspRegion",
    "GraspRequest",
    "GraspResult",
    "MeshQuality",
    "ObjectSdf",
    "RealismScore",
    "SegmentState",
    "grasp",
    "grasp_many",
    "hand_capsules",
    "measure_against_mesh",
]

ValueOrRange = float | tuple[float, float]
ThumbMode = Literal["closed", "side"]

#: Default touch tolerance: how far a segment may sink into the tube. 2 mm is the
#: paper's "relaxed suggestion" at finger scale and far above the capsule distance's
#: error (reference/capsules-and-hands.md §1, goal 1: 1-2 mm).
DEFAULT_TOUCH_TOLERANCE_M = 0.002
#: Default finger spread: fingers nearly together, as in a power grasp of a handle.
DEFAULT_SPREAD_RAD = math.radians(5.0)
#: Largest coordinate or radius (metres) a grasp region may have: 1000 km, far beyond any
#: object; larger values are a unit mistake, and near 1e154 the hand's frame overflows to NaN.
MAX_REGION_COORDINATE_M = 1e6
#: Default number of wrist poses tried before giving up.
DEFAULT_MAX_POSTURES = 64


@dataclass(frozen=True, eq=False)
class GraspRegion:
    """A chain of capsules along a tube, in object space.

    Attributes
    ----------
    segments : (k, 2, 3) float64
        Capsule axes, end to end.
    radii : (k,) float64
    tube : int
        The tube id in its analysis (-1 when built from a polyline).
    sections : (int, int)
        The section range ``start:stop`` (Python slice, stop exclusive).
    """

    segments: FloatArray
    radii: FloatArray
    tube: int = -1
    sections: tuple[int, int] = (0, 0)

    def __post_init__(self) -> None:
        seg = np.ascontiguousarray(self.segments, dtype=np.float64)
        rad = np.ascontiguousarray(self.radii, dtype=np.float64)
        if seg.ndim != 3 or seg.shape[1:] != (2, 3) or len(seg) == 0:
            raise ValueError(
                f"a grasp region needs (k, 2, 3) capsule axes, k >= 1; got {seg.shape}"
            )
        if rad.shape != (len(seg),):
            raise ValueError(
                f"a grasp region needs one radius per capsule: {len(seg)}, got {rad.shape}"
            )
        if not (np.isfinite(seg).all() and np.isfinite(rad).all() and (rad > 0).all()):
            raise ValueError("a grasp region's points must be finite and its radii positive")
        far = max(float(np.abs(seg).max()), float(rad.max()))
        if far > MAX_REGION_COORDINATE_M:
            raise ValueError(
                f"a grasp region's coordinates are out of range: {far:g} m is beyond "
                f"±{MAX_REGION_COORDINATE_M:g} m (a hand's frame there overflows); give the "
                "region in metres, near the object's origin"
            )
        object.__setattr__(self, "segments", seg)
        object.__setattr__(self, "radii", rad)

    @classmethod
    def from_polyline(cls, centres: npt.ArrayLike, radii: npt.ArrayLike) -> GraspRegion:
        """Capsules between consecutive ``centres`` (k, 3) with section ``radii`` (k,)."""
        c = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
        r = np.asarray(radii, dtype=np.float64).reshape(-1)
        if len(c) < 2 or len(r) != len(c):
            raise ValueError(
                f"a grasp region needs at least 2 sections with one radius each; got {len(c)} "
                f"centres and {len(r)} radii"
            )
        seg = np.stack([c[:-1], c[1:]], axis=1)
        return cls(seg, 0.5 * (r[:-1] + r[1:]), -1, (0, len(c)))

    @classmethod
    def from_analysis(
        cls, analysis: ShapeAnalysis, tube: int, sections: tuple[int, int] | None = None
    ) -> GraspRegion:
        """The region of ``sections`` (``start:stop``, default all) of tube ``tube``.

        Raises
        ------
        ValueError
            If the tube does not exist or the section range is out of bounds or holds
            fewer than two sections.
        """
        if not 0 <= tube < len(analysis.tubes):
            raise ValueError(
                f"tube {tube} does not exist: the analysis has {len(analysis.tubes)} tubes"
            )
        t = analysis.tubes[tube]
        n = len(t.sections)
        start, stop = sections if sections is not None else (0, n)
        if not (0 <= start < stop <= n) or stop - start < 2:
            raise ValueError(
                f"sections {start}:{stop} are out of bounds for tube {tube}, which has {n} "
                "sections (a region needs at least 2)"
            )
        secs = t.sections[start:stop]
        region = cls.from_polyline([s.centre for s in secs], [s.radius_m for s in secs])
        return cls(region.segments, region.radii, tube, (start, stop))

    @property
    def length_m(self) -> float:
        """Length of the centre line."""
        return float(np.linalg.norm(self.segments[:, 1] - self.segments[:, 0], axis=1).sum())


def _as_range(name: str, v: ValueOrRange) -> tuple[float, float]:
    if isinstance(v, bool):
        raise ValueError(f"GraspParams.{name} must be a number or a (lo, hi) range, got {v!r}")
    try:
        lo, hi = (v, v) if isinstance(v, int | float) else v
        lo, hi = float(lo), float(hi)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(
            f"GraspParams.{name} must be a number or a (lo, hi) range, got {v!r}"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi < lo:
        raise ValueError(
            f"GraspParams.{name} must be a finite value or a range (lo <= hi), got {v!r}"
        )
    return lo, hi


def _within(name: str, v: ValueOrRange, lo: float, hi: float, unit: str) -> tuple[float, float]:
    r = _as_range(name, v)
    if r[0] < lo or r[1] > hi:
        raise ValueError(f"GraspParams.{name} must lie in [{lo:g}, {hi:g}] {unit}, got {v!r}")
    return r


#: Grasp types (Feix et al., *The GRASP Taxonomy of Human Grasp Types*, 2016): ``power``
#: (medium wrap: the tube in the palm, the thumb opposing), ``hook`` (the tube across the
#: proximal phalanges, thumb free: mug and bag handles), ``pinch`` (palmar pinch: thumb and
#: index pads on a thin part) and ``auto`` (pinch below 3 mm radius, else power or hook,
#: whichever fits the room round the tube and scores better).
GRASP_TYPES: tuple[str, ...] = ("auto", "power", "hook", "pinch")
GraspType = Literal["auto", "power", "hook", "pinch"]
#: Bounds that keep the search meaningful (a spread of 100 rad or a roll of 1e300 is a
#: typing slip, not a grasp).
SPREAD_BOUNDS_RAD = (0.0, math.pi / 6)
ROLL_BOUNDS_RAD = (-2 * math.pi, 2 * math.pi)
TILT_BOUNDS_RAD = (-math.pi / 2, math.pi / 2)
TOLERANCE_MAX_M = 0.02
MAX_POSTURES_LIMIT = 100_000


@dataclass(frozen=True)
class GraspParams:
    """Every grasp parameter of the paper, each a fixed value or a ``(lo, hi)`` range,
    plus where the tube sits in the hand and the grasp type.

    Attributes
    ----------
    wrist_position : float or (float, float), default (0.3, 0.7)
        Where the hand meets the region, as a fraction of its length (0 first section).
    wrist_roll_rad : float or (float, float), default (-pi, pi)
        Rotation of the hand around the tube axis, within +-2 pi. When :func:`grasp` is
        given the whole object, 0 turns the palm to the object's centre, so the fingers
        curl round a handle into the opening between it and the body, and the search
        tries rolls near 0 first; without it, 0 puts the back of the hand towards +Y
        (towards +Z for a vertical tube).
    wrist_tilt_rad : float or (float, float), default 0
        Tilt of the hand's flexion axis away from the tube axis, within +-pi/2. A power
        grasp adds its own tilt that lays the tube along the line of the MCP joints,
        obliquely across the palm (about 15 degrees), as a bar lies in a person's medium
        wrap.
    depth : float or (float, float) or None, default None
        Where the tube sits in the hand: 0 deep in the palm (power grasp: the tube on the
        palm along the MCP line, each MCP joint 40 degrees round it; a tube thinner than
        2 cm radius lies off the palm in the curled fingers, by up to 0.14 of the middle
        finger's length at 1 cm and below, as in the small-diameter wrap), 1 across the
        proximal phalanges (hook grasp, the thumb free: it rests over the handle's top
        or curls). None: the grasp type's range (power 0-0.1,
        hook 0.8-1).
    grasp_type : {'auto', 'power', 'hook', 'pinch'}, default 'auto'
        See :data:`GRASP_TYPES`.
    touch_tolerance_m : float, default 0.002
        How far a segment may sink into the tube (the paper's epsilon), at most 2 cm.
    thumb : {'closed', 'side'}, default 'closed'
        Closed: the thumb wraps the tube opposite the fingers. Side: it lies along it.
    spread_rad : float or (float, float), default 5 deg
        Angle between neighbouring fingers (the middle finger is the reference), 0-30 deg.
    fingers : 'auto' or tuple of str, default 'auto'
        'auto': the fingers whose planes meet the region and that have room take part,
        the others curl freely beside or below. A tuple of digits (thumb, index, middle,
        ring, little): these must touch the region.
    max_postures : int, default 64
        Wrist poses tried at most (1 to 100,000).
    seed : int, default 0
        0 tries the centre of every range first and returns the best-scoring grasp;
        another seed explores in another (reproducible) order and returns one of the
        good ones, so repeated grasps differ.
    """

    wrist_position: ValueOrRange = (0.3, 0.7)
    wrist_roll_rad: ValueOrRange = (-math.pi, math.pi)
    wrist_tilt_rad: ValueOrRange = 0.0
    touch_tolerance_m: float = DEFAULT_TOUCH_TOLERANCE_M
    thumb: ThumbMode = "closed"
    spread_rad: ValueOrRange = DEFAULT_SPREAD_RAD
    fingers: tuple[str, ...] | Literal["auto"] = "auto"
    max_postures: int = DEFAULT_MAX_POSTURES
    seed: int = 0
    depth: ValueOrRange | None = None
    grasp_type: GraspType = "auto"

    def __post_init__(self) -> None:
        _within("wrist_position", self.wrist_position, 0.0, 1.0, "(fraction of the region)")
        _within("wrist_roll_rad", self.wrist_roll_rad, *ROLL_BOUNDS_RAD, "rad")
        _within("wrist_tilt_rad", self.wrist_tilt_rad, *TILT_BOUNDS_RAD, "rad")
        _within("spread_rad", self.spread_rad, *SPREAD_BOUNDS_RAD, "rad")
        if self.depth is not None:
            _within("depth", self.depth, 0.0, 1.0, "(0 palm, 1 proximal phalanges)")
        tol = self.touch_tolerance_m
        if isinstance(tol, bool) or not isinstance(tol, int | float):
            raise ValueError(f"GraspParams.touch_tolerance_m must be a number, got {tol!r}")
        if not (math.isfinite(tol) and 0 < tol <= TOLERANCE_MAX_M):
            raise ValueError(
                f"GraspParams.touch_tolerance_m must be in (0, {TOLERANCE_MAX_M}] m, got {tol!r}"
            )
        if self.thumb not in ("closed", "side"):
            raise ValueError(f"GraspParams.thumb must be 'closed' or 'side', got {self.thumb!r}")
        if self.grasp_type not in GRASP_TYPES:
            raise ValueError(
                f"GraspParams.grasp_type must be one of {', '.join(GRASP_TYPES)}, "
                f"got {self.grasp_type!r}"
            )
        if self.fingers != "auto":
            fingers = tuple(self.fingers) if isinstance(self.fingers, list | tuple) else ()
            unknown = [f for f in fingers if f not in DIGITS]
            if unknown or not fingers or len(set(fingers)) != len(fingers):
                raise ValueError(
                    "GraspParams.fingers must be 'auto' or name each of some of "
                    f"{', '.join(DIGITS)} once; got {self.fingers!r}"
                )
            object.__setattr__(self, "fingers", fingers)
        for name, bound in (("max_postures", MAX_POSTURES_LIMIT), ("seed", 2**64 - 1)):
            v = getattr(self, name)
            low = 1 if name == "max_postures" else 0
            if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= bound:
                raise ValueError(
                    f"GraspParams.{name} must be an integer from {low} to {bound}, got {v!r}"
                )

    @property
    def selected(self) -> tuple[str, ...]:
        """The digits that may take part, in digit order."""
        return DIGITS if self.fingers == "auto" else tuple(d for d in DIGITS if d in self.fingers)

    def _core(self) -> dict[str, Any]:
        return {
            "position": _as_range("wrist_position", self.wrist_position),
            "roll_rad": _as_range("wrist_roll_rad", self.wrist_roll_rad),
            "tilt_rad": _as_range("wrist_tilt_rad", self.wrist_tilt_rad),
            "spread_rad": _as_range("spread_rad", self.spread_rad),
            "depth": None if self.depth is None else _as_range("depth", self.depth),
            "tolerance_m": float(self.touch_tolerance_m),
            "thumb": self.thumb,
            "grasp_type": self.grasp_type,
            "digits": [d in self.selected for d in DIGITS],
            "auto_fingers": self.fingers == "auto",
            "max_postures": int(self.max_postures),
            "seed": int(self.seed),
        }


@dataclass(frozen=True)
class SegmentState:
    """A capsule of the posed hand: the paper's three cases against the region and the
    object, and whether its touch is with the region itself."""

    name: str
    state: Literal["outside", "touching", "inside"]
    clearance_m: float
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    radius_m: float
    on_region: bool = False


def _segment_state(
    name: str,
    state: Literal["outside", "touching", "inside"],
    clearance_m: float,
    start: tuple[float, float, float],
    end: tuple[float, float, float],
    radius_m: float,
    on_region: bool,
) -> SegmentState:
    """A :class:`SegmentState` equal to ``SegmentState(name, state, ...)``, made without
    the frozen dataclass's ``__init__``, which sets each field through
    ``object.__setattr__``: a result's 21 capsules were most of the time it takes to
    make a :class:`GraspResult` (1.6 against 6.6 us each under load)."""
    s = object.__new__(SegmentState)
    s.__dict__.update(
        name=name,
        state=state,
        clearance_m=clearance_m,
        start=start,
        end=end,
        radius_m=radius_m,
        on_region=on_region,
    )
    return s


@dataclass(frozen=True)
class DigitRealism:
    """Realism measures of one digit of a grasp.

    Attributes
    ----------
    takes_part : bool
        Selected and (with ``fingers='auto'``) fitting the region.
    touches_region : bool
        Some segment touches the grasp region (not merely another part of the object).
    winding_rad : float
        Angle the digit winds round the local tube axis, from its base joint (MCP, thumb
        CMC) to its tip, in the plane across the axis (:func:`handhold.realism.winding_rad`).
    ceiling_rad : float
        The physical ceiling L / (R + r): digit length over tube radius plus mean digit
        radius.
    """

    takes_part: bool
    touches_region: bool
    winding_rad: float
    ceiling_rad: float

    @property
    def winding_fraction(self) -> float:
        """``winding_rad / ceiling_rad``."""
        return self.winding_rad / self.ceiling_rad if self.ceiling_rad > 0 else 0.0


@dataclass(frozen=True)
class RealismScore:
    """How much a grasp looks like a person's, each term in [0, 1].

    ``total = 0.35 winding + 0.25 contacts + 0.15 thumb + 0.15 joints + 0.10 wrist``:
    winding is the mean over the fingers the grasp type wants (the selected ones; the
    index for a pinch) of winding / (0.85 ceiling), capped at 1, a finger that found no
    room counting 0; contacts the fraction of taking-part digits touching the region; thumb its
    opposition (power: the angle round the axis from the palm to the thumb tip over
    135 deg; pinch: from the index tip over 180 deg), 0.5 for a hook's free thumb; joints
    1 - mean(((angle - mid) / half range)^4) over the flexion joints (comfort: away from
    the limits); wrist the mean of 1 - (tilt / 90 deg)^2 and 1 - (2 |position - 0.5|)^2.
    """

    total: float
    winding: float
    contacts: float
    thumb: float
    joints: float
    wrist: float


_REASONS = {
    "empty_region": "the region has no capsule",
    "off_region": "the {digit}'s finger plane does not meet the region (it lies beyond its ends)",
    "never_touched": "the {digit} closed to its joint limits without touching the tube",
    "hit_object": "the {digit} met another part of the object before touching the tube",
    "starts_inside": "the {digit} is inside the tube before it closes",
    "thumb_not_parallel": "the thumb could not lie along the tube",
    "thumb_not_opposed": "the thumb does not reach round the far side of the tube",
    "no_wrap": "the fingers do not wind round the tube: it is too thick, or the hand has no "
    "room round it",
    "penetration": "the palm, a curled finger or the thumb would be inside the tube or object",
}


@dataclass(frozen=True, eq=False)
class GraspResult:
    """The outcome of :func:`grasp`.

    Attributes
    ----------
    success : bool
    wrist_in_object : (4, 4) float64
        The hand frame in object space (the first pose tried when it failed).
    posture : Posture
    segments : tuple of SegmentState
        Palm capsules, then thumb, index, middle, ring, little (3 each).
    postures_tried : int
    seconds : float
        Wall time of the search.
    reason : str or None
        Why it failed (the most common reason over the poses tried), else None.
    wrap_rad : float
        Angle over which the region contacts surround the tube.
    wrist_params : dict
        The wrist position, roll, tilt, spread and depth of the returned pose.
    grasp_type : str
        The type of the returned grasp (power, hook or pinch).
    digits : dict of str to DigitRealism
        Winding, ceiling and region contact of each digit.
    thumb_opposition_rad : float
        Angle round the tube axis from the palm (pinch: the index tip) to the thumb tip.
    thumb_opposes : bool
    score : RealismScore or None
        The realism score of a successful grasp.
    accepted : int
        Accepted wrist poses the result was chosen from.
    """

    success: bool
    wrist_in_object: FloatArray
    posture: Posture
    segments: tuple[SegmentState, ...]
    postures_tried: int
    seconds: float
    reason: str | None
    wrap_rad: float
    wrist_params: dict[str, float] = field(default_factory=dict)
    grasp_type: str = "power"
    digits: dict[str, DigitRealism] = field(default_factory=dict)
    thumb_opposition_rad: float = 0.0
    thumb_opposes: bool = False
    score: RealismScore | None = None
    accepted: int = 0

    @property
    def touching(self) -> tuple[str, ...]:
        """Digits with at least one touching segment (region or object), in digit order."""
        names = {s.name.split(".")[0] for s in self.segments if s.state == "touching"}
        return tuple(d for d in DIGITS if d in names)

    @property
    def region_contacts(self) -> tuple[str, ...]:
        """Digits touching the grasp region itself, in digit order."""
        return tuple(d for d in DIGITS if d in self.digits and self.digits[d].touches_region)

    def winding_deg(self) -> dict[str, float]:
        """Winding angle of each taking-part finger, in degrees (for tables)."""
        return {
            d: math.degrees(r.winding_rad)
            for d, r in self.digits.items()
            if d != "thumb" and r.takes_part
        }

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (format ``handhold.grasp``, version 2)."""
        return {
            "format": "handhold.grasp",
            "version": 2,
            "success": self.success,
            "reason": self.reason,
            "grasp_type": self.grasp_type,
            "wrist_in_object": self.wrist_in_object.tolist(),
            "posture": json.loads(self.posture.to_json()),
            "segments": [s.__dict__ for s in self.segments],
            "postures_tried": self.postures_tried,
            "accepted": self.accepted,
            "seconds": self.seconds,
            "wrap_rad": self.wrap_rad,
            "wrist_params": self.wrist_params,
            "digits": {d: r.__dict__ for d, r in self.digits.items()},
            "thumb_opposition_rad": self.thumb_opposition_rad,
            "thumb_opposes": self.thumb_opposes,
            "score": None if self.score is None else self.score.__dict__,
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write :meth:`to_json` atomically."""
        return atomic_write_text(path, json.dumps(self.to_json(), indent=1))


def _core_params(
    params: GraspParams, region: GraspRegion, obstacle: ObjectSdf | None
) -> dict[str, Any]:
    core = params._core()
    if obstacle is not None and obstacle.centre is not None:
        # Roll 0 then turns the palm to the object's centre: the fingers curl round a
        # handle into the opening between it and the body, as a hand takes a mug.
        mid = region.segments[len(region.segments) // 2].mean(axis=0)
        core["toward"] = [float(x) for x in obstacle.centre - mid]
    return core


#: The columns of :attr:`GraspBatch.score`, in order.
SCORE_TERMS: tuple[str, ...] = ("total", "winding", "contacts", "thumb", "joints", "wrist")
#: The columns of :attr:`GraspBatch.wrist_params`, in order.
WRIST_PARAMS: tuple[str, ...] = ("position", "roll_rad", "tilt_rad", "spread_rad", "depth")


def _reason(code: str, digit: int) -> str:
    """The failure reason of core code ``code`` for digit ``digit`` (-1: none)."""
    return _REASONS[code].format(digit=DIGITS[digit] if digit >= 0 else "")


def _result(raw: dict[str, Any], seconds: float) -> GraspResult:
    wrist = np.eye(4)
    wrist[:3, :3] = np.asarray(raw["wrist_rotation"])
    wrist[:3, 3] = np.asarray(raw["wrist_origin"])
    # The core gives floats, bools and (x, y, z) tuples already: no conversion.
    segments = tuple(
        _segment_state(capsule_name(d, k), state, c, a, b, r, on)
        for d, k, state, on, c, a, b, r in raw["segments"]
    )
    reason = None
    if raw["failure"] is not None and not raw["success"]:
        reason = _reason(*raw["failure"])
    w = raw["wrist_params"]
    digits = {
        name: DigitRealism(bool(p), bool(t), float(wd), float(c))
        for name, (p, t, wd, c) in zip(DIGITS, raw["digits"], strict=True)
    }
    success = bool(raw["success"])
    return GraspResult(
        success=success,
        wrist_in_object=wrist,
        posture=Posture(angles=np.asarray(raw["angles"], dtype=np.float64)),
        segments=segments,
        postures_tried=int(raw["postures_tried"]),
        seconds=seconds,
        reason=reason,
        wrap_rad=float(raw["wrap"]),
        wrist_params=dict(zip(WRIST_PARAMS, w, strict=True)),
        grasp_type=str(raw["grasp_type"]),
        digits=digits,
        thumb_opposition_rad=float(raw["thumb_opposition"]),
        thumb_opposes=bool(raw["thumb_opposes"]),
        score=RealismScore(*(float(x) for x in raw["score"])) if success else None,
        accepted=int(raw["accepted"]),
    )


@lru_cache(maxsize=64)
def _core_hand(hand: HandModel) -> Any:
    """The hand converted for the core once (a frozen model of four numbers is its own
    key): a repeated grasp skips computing and reading its arrays."""
    from handhold import _core

    return _core.Hand(dict(hand.to_arrays()))


def grasp(
    region: GraspRegion,
    hand: HandModel,
    params: GraspParams | None = None,
    *,
    obstacle: ObjectSdf | None = None,
) -> GraspResult:
    """Search a grasp of ``region`` for ``hand``.

    Parameters
    ----------
    region : GraspRegion
    hand : HandModel
    params : GraspParams, optional
    obstacle : ObjectSdf, optional
        The whole object: fingers stop when they meet any part of it (it stops them, it
        does not make a grasp), no capsule may sink into it deeper than the tolerance
        plus one grid pitch, and roll 0 turns the palm to its centre. Without it only
        the region is tested (the paper's method).

    Returns
    -------
    GraspResult
        ``success`` False with a ``reason`` when no posture within ``max_postures``
        satisfies every constraint; otherwise the best-scoring accepted posture (with a
        non-zero seed, one of the good ones).

    Examples
    --------
    >>> from handhold.hand import HandModel
    >>> bar = GraspRegion.from_polyline([[0, 0, -0.1], [0, 0, 0.1]], [0.015, 0.015])
    >>> r = grasp(bar, HandModel.preset("p50-male"))
    >>> r.success, r.grasp_type, r.region_contacts, r.thumb_opposes
    (True, 'power', ('index', 'middle', 'ring', 'little'), True)
    """
    from handhold import _core

    params = params or GraspParams()
    t0 = time.perf_counter()
    raw = _core.grasp(
        _core_hand(hand),
        region.segments,
        region.radii,
        _core_params(params, region, obstacle),
        None if obstacle is None else obstacle._handle,
    )
    return _result(raw, time.perf_counter() - t0)


@dataclass(frozen=True)
class GraspRequest:
    """One grasp of a batch: a region, a hand, parameters and optionally the object."""

    region: GraspRegion
    hand: HandModel
    params: GraspParams = field(default_factory=lambda: GraspParams())
    obstacle: ObjectSdf | None = None


class GraspBatch(Sequence[GraspResult]):
    """The results of :func:`grasp_many` as arrays, one row per request, in order.

    ``batch[i]`` is the :class:`GraspResult` of request ``i`` (made on first access and
    kept; equal field by field to what :func:`grasp` returns for it), so a batch can be
    used as the list of results; the arrays give every result at once without making
    them. Rows of failed grasps hold what :class:`GraspResult` holds for them (the
    first pose tried); their ``score`` row is NaN.

    Attributes
    ----------
    success : (n,) bool
    wrist_in_object : (n, 4, 4) float64
    angles : (n, 5, 4) float64
        Posture joint angles (thumb, index, middle, ring, little).
    postures_tried, accepted : (n,) int64
    grasp_type : (n,) str
    wrist_params : (n, 5) float64
        Columns :data:`WRIST_PARAMS` (position, roll, tilt, spread, depth).
    wrap_rad : (n,) float64
    takes_part, touches_region : (n, 5) bool
    winding_rad, ceiling_rad : (n, 5) float64
    thumb_opposition_rad : (n,) float64
    thumb_opposes : (n,) bool
    score : (n, 6) float64
        Columns :data:`SCORE_TERMS` (total first); NaN where ``success`` is False.
    segment_offsets : (n + 1,) int64
        Grasp ``i``'s capsules are rows ``segment_offsets[i]:segment_offsets[i + 1]`` of
        the ``segment_*`` arrays (palm capsules, then the digits' 3 each).
    segment_digit, segment_index : (m,) int64
        The digit (-1 for the palm) and the capsule within it.
    segment_state : (m,) str
    segment_on_region : (m,) bool
    segment_clearance_m, segment_radius_m : (m,) float64
    segment_start, segment_end : (m, 3) float64
    seconds : float
        The batch's wall time divided by its size (each result's ``seconds``).
    """

    def __init__(self, raw: dict[str, Any], seconds: float) -> None:
        types = np.asarray(raw["type_names"] or [""], dtype=str)
        states = np.asarray(raw["state_names"] or [""], dtype=str)
        self.success: npt.NDArray[np.bool_] = raw["success"]
        self.wrist_in_object: FloatArray = raw["wrist"]
        self.angles: FloatArray = raw["angles"]
        self.postures_tried: npt.NDArray[np.int64] = raw["postures_tried"]
        self.accepted: npt.NDArray[np.int64] = raw["accepted"]
        self.grasp_type: npt.NDArray[np.str_] = types[raw["grasp_type"]]
        self.wrist_params: FloatArray = raw["wrist_params"]
        self.wrap_rad: FloatArray = raw["wrap"]
        self.takes_part: npt.NDArray[np.bool_] = raw["takes_part"]
        self.touches_region: npt.NDArray[np.bool_] = raw["touches_region"]
        self.winding_rad: FloatArray = raw["winding"]
        self.ceiling_rad: FloatArray = raw["ceiling"]
        self.thumb_opposition_rad: FloatArray = raw["thumb_opposition"]
        self.thumb_opposes: npt.NDArray[np.bool_] = raw["thumb_opposes"]
        score: FloatArray = raw["score"]
        score[~self.success] = np.nan
        self.score = score
        self.segment_offsets: npt.NDArray[np.int64] = raw["seg_offsets"]
        self.segment_digit: npt.NDArray[np.int64] = raw["seg_digit"]
        self.segment_index: npt.NDArray[np.int64] = raw["seg_index"]
        self.segment_state: npt.NDArray[np.str_] = states[raw["seg_state"]]
        self.segment_on_region: npt.NDArray[np.bool_] = raw["seg_on_region"]
        self.segment_clearance_m: FloatArray = raw["seg_clearance"]
        self.segment_start: FloatArray = raw["seg_start"]
        self.segment_end: FloatArray = raw["seg_end"]
        self.segment_radius_m: FloatArray = raw["seg_radius"]
        self.seconds = seconds
        self._failure: npt.NDArray[np.int64] = raw["failure"]
        self._failure_digit: npt.NDArray[np.int64] = raw["failure_digit"]
        self._failure_names: list[str] = raw["failure_names"]
        self._made: dict[int, GraspResult] = {}

    def __len__(self) -> int:
        return len(self.success)

    @overload
    def __getitem__(self, i: int) -> GraspResult: ...
    @overload
    def __getitem__(self, i: slice) -> list[GraspResult]: ...
    def __getitem__(self, i: int | slice) -> GraspResult | list[GraspResult]:
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        n = len(self)
        k = int(i) + n if int(i) < 0 else int(i)
        if not 0 <= k < n:
            raise IndexError(f"grasp batch index {i} out of range for {n} results")
        made = self._made.get(k)
        if made is None:
            made = self._made[k] = self._result(k)
        return made

    def __iter__(self) -> Iterator[GraspResult]:
        return (self[k] for k in range(len(self)))

    def reason(self, i: int) -> str | None:
        """Why grasp ``i`` failed (as :attr:`GraspResult.reason`), None for a success."""
        code = int(self._failure[i])
        if code < 0 or self.success[i]:
            return None
        digit = int(self._failure_digit[i])
        return _reason(self._failure_names[code], digit)

    def _result(self, i: int) -> GraspResult:
        a, b = int(self.segment_offsets[i]), int(self.segment_offsets[i + 1])
        digit, index = self.segment_digit[a:b].tolist(), self.segment_index[a:b].tolist()
        segments = tuple(
            _segment_state(capsule_name(d, k), state, c, tuple(p), tuple(q), r, on)
            for d, k, state, c, p, q, r, on in zip(
                digit,
                index,
                self.segment_state[a:b].tolist(),
                self.segment_clearance_m[a:b].tolist(),
                self.segment_start[a:b].tolist(),
                self.segment_end[a:b].tolist(),
                self.segment_radius_m[a:b].tolist(),
                self.segment_on_region[a:b].tolist(),
                strict=True,
            )
        )
        success = bool(self.success[i])
        digits = {
            name: DigitRealism(bool(p), bool(t), float(w), float(c))
            for name, p, t, w, c in zip(
                DIGITS,
                self.takes_part[i],
                self.touches_region[i],
                self.winding_rad[i],
                self.ceiling_rad[i],
                strict=True,
            )
        }
        return GraspResult(
            success=success,
            wrist_in_object=self.wrist_in_object[i].copy(),
            posture=Posture(angles=self.angles[i].copy()),
            segments=segments,
            postures_tried=int(self.postures_tried[i]),
            seconds=self.seconds,
            reason=self.reason(i),
            wrap_rad=float(self.wrap_rad[i]),
            wrist_params=dict(zip(WRIST_PARAMS, self.wrist_params[i].tolist(), strict=True)),
            grasp_type=str(self.grasp_type[i]),
            digits=digits,
            thumb_opposition_rad=float(self.thumb_opposition_rad[i]),
            thumb_opposes=bool(self.thumb_opposes[i]),
            score=RealismScore(*self.score[i].tolist()) if success else None,
            accepted=int(self.accepted[i]),
        )


def grasp_many(requests: Sequence[GraspRequest], *, threads: int | None = None) -> GraspBatch:
    """Run many searches at once in the Rust core on all cores (or ``threads`` threads).

    The results are the same as calling :func:`grasp` on each request, in order, on any
    number of threads. They come back as a :class:`GraspBatch`: arrays with one row per
    request, which also acts as the list of :class:`GraspResult` (each made on first
    access), so a crowd's grasps cost no Python object per grasp unless asked for. Each
    result's ``seconds`` is the batch's wall time divided by its size. Requests sharing
    the same parameters, region and object have their inputs converted once (no result
    is shared: every request is searched).

    Raises
    ------
    ValueError
        If a request is refused by the core (its index and the reason are given), or
        ``threads`` is not a positive integer.
    """
    from handhold import _core

    if threads is not None and (
        isinstance(threads, bool) or not isinstance(threads, int) or threads < 1
    ):
        raise ValueError(f"threads must be a positive integer, got {threads!r}")

    batch = []
    # One params dict per distinct (params, region, object), so the core reads it once.
    # (The requests hold the objects, so their ids stay distinct while this runs.)
    core: dict[tuple[int, int, int], dict[str, Any]] = {}
    for r in requests:
        key = (id(r.params), id(r.region), id(r.obstacle))
        c = core.get(key)
        if c is None:
            c = core[key] = _core_params(r.params, r.region, r.obstacle)
        batch.append(
            (
                _core_hand(r.hand),
                r.region.segments,
                r.region.radii,
                c,
                None if r.obstacle is None else r.obstacle._handle,
            )
        )
    t0 = time.perf_counter()
    raw = _core.grasp_many(batch, threads)
    each = (time.perf_counter() - t0) / max(len(batch), 1)
    if raw["errors"]:
        i, why = raw["errors"][0]
        raise ValueError(f"grasp request {i}: {why}")
    return GraspBatch(raw, each)


def hand_capsules(result: GraspResult) -> list[tuple[str, FloatArray, FloatArray, float]]:
    """The posed hand's capsules in object space: (name, start (3,), end (3,), radius)."""
    return [(s.name, np.asarray(s.start), np.asarray(s.end), s.radius_m) for s in result.segments]
