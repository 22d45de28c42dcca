"""Grasping: a region of a tube, the designer's grasp parameters, the posture search.

A :class:`GraspRegion` is a chain of consecutive sections of one tube of a
:class:`~handhold.shape.ShapeAnalysis`, turned into a chain of capsules in object space
(one capsule between each pair of consecutive section centres, its radius the mean of
the two section radii). :class:`GraspParams` holds every parameter of the paper (§5):
wrist position along the region, wrist orientation around the tube and its tilt, the
touch tolerance, the thumb mode, the finger spread, the digits that take part, the
maximum number of postures to test and a seed. :func:`grasp` runs the dichotomy search
of the Rust core (``crates/handhold-core/src/grasp.rs``) and returns a
:class:`GraspResult`; :func:`measure_against_mesh` checks a result against the real
mesh rather than the capsules.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from handhold._io import atomic_write_text
from handhold.hand import DIGITS, HandModel, Posture
from handhold.shape import ShapeAnalysis

__all__ = [
    "GraspParams",
    "GraspRegion",
    "GraspResult",
    "MeshQuality",
    "ObjectSdf",
    "SegmentState",
    "grasp",
    "hand_capsules",
    "measure_against_mesh",
]

FloatArray = npt.NDArray[np.float64]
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
    lo, hi = (v, v) if isinstance(v, int | float) else v
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi < lo:
        raise ValueError(
            f"GraspParams.{name} must be a finite value or a range (lo <= hi), got {v!r}"
        )
    return lo, hi


@dataclass(frozen=True)
class GraspParams:
    """Every grasp parameter of the paper, each a fixed value or a ``(lo, hi)`` range.

    Attributes
    ----------
    wrist_position : float or (float, float), default (0.3, 0.7)
        Where the palm meets the region, as a fraction of its length (0 first section).
    wrist_roll_rad : float or (float, float), default (-pi, pi)
        Rotation of the hand around the tube axis. 0 puts the back of the hand towards the
        object's +Y (towards +Z for a vertical tube), or, when :func:`grasp` is given the
        whole object, away from the object's centre (the palm facing the object).
    wrist_tilt_rad : float or (float, float), default 0
        Tilt of the hand's flexion axis away from the tube axis.
    touch_tolerance_m : float, default 0.002
        How far a segment may sink into the tube (the paper's ε).
    thumb : {'closed', 'side'}, default 'closed'
        Closed: the thumb wraps the tube opposite the fingers. Side: it lies along it.
    spread_rad : float or (float, float), default 5°
        Angle between neighbouring fingers (the middle finger is the reference).
    fingers : tuple of str, default all five
        Digits that take part, from thumb, index, middle, ring, little.
    max_postures : int, default 64
        Wrist poses tried at most.
    seed : int, default 0
        0 tries the centre of every range first; another seed explores in another
        (reproducible) order, so repeated grasps differ.
    """

    wrist_position: ValueOrRange = (0.3, 0.7)
    wrist_roll_rad: ValueOrRange = (-math.pi, math.pi)
    wrist_tilt_rad: ValueOrRange = 0.0
    touch_tolerance_m: float = DEFAULT_TOUCH_TOLERANCE_M
    thumb: ThumbMode = "closed"
    spread_rad: ValueOrRange = DEFAULT_SPREAD_RAD
    fingers: tuple[str, ...] = DIGITS
    max_postures: int = DEFAULT_MAX_POSTURES
    seed: int = 0

    def __post_init__(self) -> None:
        pos = _as_range("wrist_position", self.wrist_position)
        if pos[0] < 0 or pos[1] > 1:
            raise ValueError(
                f"GraspParams.wrist_position must lie in [0, 1], got {self.wrist_position!r}"
            )
        _as_range("wrist_roll_rad", self.wrist_roll_rad)
        _as_range("wrist_tilt_rad", self.wrist_tilt_rad)
        _as_range("spread_rad", self.spread_rad)
        if not (math.isfinite(self.touch_tolerance_m) and self.touch_tolerance_m > 0):
            raise ValueError(
                f"GraspParams.touch_tolerance_m must be positive, got {self.touch_tolerance_m!r}"
            )
        if self.thumb not in ("closed", "side"):
            raise ValueError(f"GraspParams.thumb must be 'closed' or 'side', got {self.thumb!r}")
        unknown = [f for f in self.fingers if f not in DIGITS]
        if unknown or not self.fingers:
            raise ValueError(
                f"GraspParams.fingers must name at least one of {', '.join(DIGITS)}; "
                f"got {self.fingers!r}"
            )
        if not (isinstance(self.max_postures, int) and self.max_postures >= 1):
            raise ValueError(
                f"GraspParams.max_postures must be a positive integer, got {self.max_postures!r}"
            )
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise ValueError(f"GraspParams.seed must be a non-negative integer, got {self.seed!r}")

    def _core(self) -> dict[str, Any]:
        return {
            "position": _as_range("wrist_position", self.wrist_position),
            "roll": _as_range("wrist_roll_rad", self.wrist_roll_rad),
            "tilt": _as_range("wrist_tilt_rad", self.wrist_tilt_rad),
            "spread": _as_range("spread_rad", self.spread_rad),
            "tolerance": float(self.touch_tolerance_m),
            "thumb": self.thumb,
            "digits": [d in self.fingers for d in DIGITS],
            "max_postures": int(self.max_postures),
            "seed": int(self.seed),
        }


@dataclass(frozen=True)
class SegmentState:
    """A capsule of the posed hand against the region: the paper's three cases."""

    name: str
    state: Literal["outside", "touching", "inside"]
    clearance_m: float
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    radius_m: float


_SEGMENT_NAMES = {0: ("metacarpal", "proximal", "distal")}
_FINGER_SEGMENTS = ("proximal", "middle", "distal")


def _segment_name(digit: int, k: int) -> str:
    if digit < 0:
        return f"palm.{k}"
    names = _SEGMENT_NAMES.get(digit, _FINGER_SEGMENTS)
    return f"{DIGITS[digit]}.{names[k]}"


_REASONS = {
    "empty_region": "the region has no capsule",
    "off_region": "the {digit}'s finger plane does not meet the region (it lies beyond its ends)",
    "never_touched": "the {digit} closed to its joint limits without touching the tube",
    "hit_palm": "the {digit} curled into the palm before touching: the tube is too thin to grasp",
    "hit_object": "the {digit} met another part of the object before touching the tube",
    "starts_inside": "the {digit} is inside the tube before it closes",
    "thumb_not_parallel": "the thumb could not lie along the tube",
    "no_wrap": "the contacts do not surround the tube: it is too thick to wrap",
    "penetration": "a fixed digit or the palm would be inside the tube",
}


@dataclass(frozen=True, eq=False)
class GraspResult:
    """The outcome of :func:`grasp`.

    Attributes
    ----------
    success : bool
    wrist_in_object : (4, 4) float64
        The hand frame in object space (the last pose tried when it failed).
    posture : Posture
    segments : tuple of SegmentState
        Palm capsules, then thumb, index, middle, ring, little (3 each).
    postures_tried : int
    seconds : float
        Wall time of the search.
    reason : str or None
        Why it failed (the most common reason over the poses tried), else None.
    wrap_rad : float
        Angle over which the contacts surround the tube.
    wrist_params : dict
        The wrist position, roll, tilt and spread of the returned pose.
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

    @property
    def touching(self) -> tuple[str, ...]:
        """Digits with at least one touching segment, in digit order."""
        names = {s.name.split(".")[0] for s in self.segments if s.state == "touching"}
        return tuple(d for d in DIGITS if d in names)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (format ``handhold.grasp``, version 1)."""
        return {
            "format": "handhold.grasp",
            "version": 1,
            "success": self.success,
            "reason": self.reason,
            "wrist_in_object": self.wrist_in_object.tolist(),
            "posture": json.loads(self.posture.to_json()),
            "segments": [s.__dict__ for s in self.segments],
            "postures_tried": self.postures_tried,
            "seconds": self.seconds,
            "wrap_rad": self.wrap_rad,
            "wrist_params": self.wrist_params,
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write :meth:`to_json` atomically."""
        return atomic_write_text(path, json.dumps(self.to_json(), indent=1))


#: Default signed-distance grid resolution: this fraction of the object's bounding-box
#: diagonal, within [0.5 mm, 3 mm]. The search lets a capsule sink into the object by at
#: most the touch tolerance plus one pitch, so a finer grid is a tighter guarantee.
SDF_PITCH_FRACTION = 1.0 / 250
SDF_PITCH_BOUNDS_M = (0.0005, 0.003)
#: Space added around the object (m), so every capsule of a hand touching it (the
#: thickest, the thenar, is about 2 cm in radius) has its axis inside the grid.
SDF_MARGIN_M = 0.03


@dataclass(frozen=True, eq=False)
class ObjectSdf:
    """The whole object's signed distance field (positive outside), for keeping the hand
    out of every part of the object, not only the grasp region.

    Attributes
    ----------
    origin : (3,) float64
        Position of node (0, 0, 0).
    pitch_m : float
        Node spacing.
    values : (nx, ny, nz) float32
        Signed distance at the nodes, ``values[i, j, k]`` at ``origin + pitch * (i, j, k)``.
    """

    origin: FloatArray
    pitch_m: float
    values: npt.NDArray[np.float32]
    centre: FloatArray | None = None
    _handle: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        from handhold import _core

        values = np.ascontiguousarray(self.values, dtype=np.float32)
        if values.ndim != 3 or min(values.shape) < 2:
            raise ValueError(
                f"an object field needs (nx, ny, nz) values, each >= 2; got {values.shape}"
            )
        object.__setattr__(self, "values", values)
        origin = [float(x) for x in np.asarray(self.origin, dtype=np.float64).reshape(3)]
        object.__setattr__(self, "_handle", _core.Sdf(origin, float(self.pitch_m), values))

    def sample(self, points: npt.ArrayLike) -> FloatArray:
        """The field at points (n, 3); outside the grid a lower bound of the distance."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return np.asarray(self._handle.sample(pts), dtype=np.float64)

    @classmethod
    def from_mesh(
        cls, vertices: npt.ArrayLike, faces: npt.ArrayLike, *, pitch_m: float | None = None
    ) -> ObjectSdf:
        """Voxelise a closed mesh and take Euclidean distance transforms inside and out.

        The field is exact to about half a pitch near the surface.
        """
        import trimesh
        from scipy import ndimage

        mesh = trimesh.Trimesh(
            np.asarray(vertices, dtype=np.float64), np.asarray(faces), process=False
        )
        diag = float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))
        pitch = pitch_m or float(np.clip(diag * SDF_PITCH_FRACTION, *SDF_PITCH_BOUNDS_M))
        grid = mesh.voxelized(pitch).fill()
        margin = math.ceil(SDF_MARGIN_M / pitch)
        occ = np.pad(np.asarray(grid.matrix, dtype=bool), margin)
        outside = ndimage.distance_transform_edt(~occ) * pitch
        inside = ndimage.distance_transform_edt(occ) * pitch
        # Voxel centres on either side of the surface are about half a pitch from it.
        sdf = np.where(occ, -(inside - 0.5 * pitch), outside - 0.5 * pitch).astype(np.float32)
        origin = np.asarray(grid.transform[:3, 3], dtype=np.float64) - margin * pitch
        return cls(origin, pitch, sdf, np.asarray(mesh.center_mass, dtype=np.float64))

    def _core(self) -> dict[str, Any]:
        return {
            "origin": [float(x) for x in self.origin],
            "pitch": float(self.pitch_m),
            "values": self.values,
        }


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
        The whole object: fingers stop when they meet any part of it, and no capsule may
        sink into it deeper than the tolerance plus one grid pitch. Without it only the
        region is tested (the paper's method).

    Returns
    -------
    GraspResult
        ``success`` False with a ``reason`` when no posture within ``max_postures``
        satisfies every constraint.

    Examples
    --------
    >>> import numpy as np
    >>> from handhold.hand import HandModel
    >>> bar = GraspRegion.from_polyline([[0, 0, -0.1], [0, 0, 0.1]], [0.015, 0.015])
    >>> r = grasp(bar, HandModel.preset("p50-male"))
    >>> r.success, r.touching
    (True, ('thumb', 'index', 'middle', 'ring', 'little'))
    """
    from handhold import _core

    params = params or GraspParams()
    arrays = dict(hand.to_arrays())
    core_params = params._core()
    if obstacle is not None and obstacle.centre is not None:
        # Roll 0 then puts the back of the hand away from the object's centre: the palm
        # faces the object and the fingers wrap between the tube and the body, as a hand
        # takes a mug by its handle.
        mid = region.segments[len(region.segments) // 2].mean(axis=0)
        core_params["up"] = [float(x) for x in mid - obstacle.centre]
    t0 = time.perf_counter()
    raw = _core.grasp(
        arrays,
        region.segments,
        region.radii,
        params._core(),
        None if obstacle is None else obstacle._handle,
    )
    seconds = time.perf_counter() - t0
    wrist = np.eye(4)
    wrist[:3, :3] = np.asarray(raw["wrist_rotation"])
    wrist[:3, 3] = np.asarray(raw["wrist_origin"])
    segments = tuple(
        SegmentState(
            name=_segment_name(int(d), int(k)),
            state=state,
            clearance_m=float(c),
            start=tuple(float(x) for x in a),  # type: ignore[arg-type]
            end=tuple(float(x) for x in b),  # type: ignore[arg-type]
            radius_m=float(r),
        )
        for d, k, state, c, a, b, r in raw["segments"]
    )
    reason = None
    if raw["failure"] is not None and not raw["success"]:
        code, digit = raw["failure"]
        reason = _REASONS[code].format(digit=DIGITS[digit] if digit >= 0 else "")
    w = raw["wrist_params"]
    return GraspResult(
        success=bool(raw["success"]),
        wrist_in_object=wrist,
        posture=Posture(angles=np.asarray(raw["angles"], dtype=np.float64)),
        segments=segments,
        postures_tried=int(raw["postures_tried"]),
        seconds=seconds,
        reason=reason,
        wrap_rad=float(raw["wrap"]),
        wrist_params={"position": w[0], "roll_rad": w[1], "tilt_rad": w[2], "spread_rad": w[3]},
    )


def hand_capsules(result: GraspResult) -> list[tuple[str, FloatArray, FloatArray, float]]:
    """The posed hand's capsules in object space: (name, start (3,), end (3,), radius)."""
    return [(s.name, np.asarray(s.start), np.asarray(s.end), s.radius_m) for s in result.segments]


@dataclass(frozen=True)
class MeshQuality:
    """A grasp checked against the object's real mesh.

    Attributes
    ----------
    deepest_m : float
        Deepest point of the hand inside the mesh (0 when nothing is inside).
    deepest_segment : str or None
    touching : tuple of str
        Digits with a segment within the touch tolerance of the mesh surface.
    within_limits : bool
    """

    deepest_m: float
    deepest_segment: str | None
    touching: tuple[str, ...]
    within_limits: bool


#: Points sampled on each capsule surface for the inside test: rings along the axis times
#: points around; 12 x 16 spaces samples at most a few mm apart on a finger segment.
_RINGS, _AROUND = 12, 16


def _capsule_surface(a: FloatArray, b: FloatArray, r: float) -> FloatArray:
    axis = b - a
    length = float(np.linalg.norm(axis))
    u = axis / length if length > 0 else np.array([1.0, 0.0, 0.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    v = np.cross(u, helper)
    v /= np.linalg.norm(v)
    w = np.cross(u, v)
    t = np.linspace(0.0, 1.0, _RINGS)[:, None, None]
    ang = np.linspace(0, 2 * np.pi, _AROUND, endpoint=False)[None, :, None]
    ring = r * (np.cos(ang) * v + np.sin(ang) * w)
    pts = (a + t * axis + ring).reshape(-1, 3)
    caps = np.vstack([a - r * u, b + r * u])
    return np.vstack([pts, caps])


def measure_against_mesh(
    result: GraspResult,
    hand: HandModel,
    vertices: npt.ArrayLike,
    faces: npt.ArrayLike,
    *,
    tolerance_m: float | None = None,
) -> MeshQuality:
    """Check a grasp against the real mesh: the deepest point of any capsule inside it
    (sampled capsule surfaces against the mesh's inside test), which digits touch the
    surface within the tolerance, and the joint limits."""
    import trimesh

    mesh = trimesh.Trimesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces), process=False)
    tol = tolerance_m if tolerance_m is not None else DEFAULT_TOUCH_TOLERANCE_M
    deepest, where = 0.0, None
    touching: set[str] = set()
    for name, a, b, r in hand_capsules(result):
        pts = _capsule_surface(a, b, r)
        sd = trimesh.proximity.signed_distance(mesh, pts)  # type: ignore[no-untyped-call]
        if sd.max() > deepest:
            deepest, where = float(sd.max()), name
        axis_pts = a + np.linspace(0, 1, _RINGS)[:, None] * (b - a)
        _, dist, _ = trimesh.proximity.closest_point(mesh, axis_pts)  # type: ignore[no-untyped-call]
        inside = mesh.contains(axis_pts)
        clearance = np.where(inside, -dist, dist) - r
        if not name.startswith("palm") and clearance.min() <= tol:
            touching.add(name.split(".")[0])
    return MeshQuality(
        deepest_m=deepest,
        deepest_segment=where,
        touching=tuple(d for d in DIGITS if d in touching),
        within_limits=result.posture.within_limits(hand, tolerance=1e-9),
    )
