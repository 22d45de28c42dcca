"""Capsules and the capsule touch test of the grasp search.

A capsule is every point within ``radius_m`` of a segment ``[p0, p1]``: a finger
phalanx, or a piece of a tube's medial axis. Two capsules are compared through the
distance ``D`` between their axis segments and the sum ``Rsum`` of their radii. With a
touch band ``eps > 0`` (the tolerance, typically 1-2 mm) there are exactly three cases:

- **outside**: ``D > Rsum`` — a gap separates the surfaces;
- **touching**: ``Rsum >= D > Rsum - eps`` — in contact, interpenetrating by less
  than ``eps``; ``D == Rsum`` is touching;
- **inside**: ``D <= Rsum - eps`` — interpenetrating by ``eps`` or more;
  ``D == Rsum - eps`` is inside.

So the test is only as good as ``D``. It is computed in Rust by a port of David Eberly's
robust segment-segment distance (Geometric Tools ``DistSegmentSegment::ComputeRobust``):
a conjugate-gradient minimisation of the squared distance over the parameter square
that divides only where the quotient is known to lie in [0, 1]. It is accurate to about
1e-16 relative on generic pairs and stays finite (never NaN) on parallel, nearly
parallel, collinear, crossing and zero-length segments; on nearly parallel segments that
nearly cross, the error of ``D`` is of the order of 1e-8 times the segments' size.

All lengths are in metres. Segments in batch form are float64 arrays of shape
(n, 2, 3): ``a[i, 0]`` and ``a[i, 1]`` are the two ends of segment ``i``.

Examples
--------
>>> finger = Capsule([0.0, 0.0, 0.0], [0.03, 0.0, 0.0], 0.008)
>>> tube = Capsule([0.015, -0.05, 0.023], [0.015, 0.05, 0.023], 0.015)
>>> state, d = capsule_touch(finger, tube, tolerance_m=0.002)
>>> state, round(d, 6)
(<TouchState.TOUCHING: 1>, 0.023)
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from handhold import _core
from handhold._typing import FloatArray

__all__ = [
    "Capsule",
    "CapsuleTouch",
    "SegmentDistance",
    "SegmentDistances",
    "TouchState",
    "capsule_touch",
    "classify_touch",
    "distance_matrix",
    "segment_distance",
    "segment_distances",
    "segments_of",
    "touch_matrix",
]



class TouchState(enum.IntEnum):
    """Where two capsules are relative to each other; the values are the int8 codes
    returned by :func:`classify_touch`."""

    #: ``D > Rsum``: a gap between the surfaces.
    OUTSIDE = 0
    #: ``Rsum >= D > Rsum - eps``: in contact within the tolerance.
    TOUCHING = 1
    #: ``D <= Rsum - eps``: interpenetrating by at least the tolerance.
    INSIDE = 2


class SegmentDistance(NamedTuple):
    """Distance between two segments and the parameters of the closest points."""

    #: ``|P(s) - Q(t)|``, metres.
    distance: float
    #: Parameter of the closest point on the first segment, ``P0 + s (P1 - P0)``, in [0, 1].
    s: float
    #: Parameter of the closest point on the second segment, in [0, 1].
    t: float


class SegmentDistances(NamedTuple):
    """Pairwise distances and closest parameters, each float64 (n,)."""

    distance: FloatArray
    s: FloatArray
    t: FloatArray


class CapsuleTouch(NamedTuple):
    """Result of :func:`capsule_touch`."""

    #: The touch state.
    state: TouchState
    #: Distance ``D`` between the two axis segments, metres (the surfaces' gap is
    #: ``D - Rsum``, negative when they interpenetrate).
    distance_m: float


def _point(name: str, value: npt.ArrayLike) -> FloatArray:
    arr = np.array(value, dtype=np.float64)
    if arr.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Capsule:
    """The points within ``radius_m`` of the segment ``[p0, p1]``.

    Parameters
    ----------
    p0, p1 : array_like of float, shape (3,)
        Ends of the axis segment, metres; they may coincide (a sphere). Stored as
        read-only float64 arrays.
    radius_m : float
        Radius, metres, finite and >= 0.

    Raises
    ------
    ValueError
        If an end is not 3 finite numbers or the radius is negative or not finite.

    Examples
    --------
    >>> c = Capsule([0, 0, 0], [0, 0, 0.04], 0.009)
    >>> round(c.length_m, 3), c.segment.shape
    (0.04, (2, 3))
    """

    p0: FloatArray
    p1: FloatArray
    radius_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "p0", _point("p0", self.p0))
        object.__setattr__(self, "p1", _point("p1", self.p1))
        r = float(self.radius_m)
        if not (np.isfinite(r) and r >= 0.0):
            raise ValueError(f"radius_m must be a finite number >= 0, got {self.radius_m!r}")
        object.__setattr__(self, "radius_m", r)

    @property
    def segment(self) -> FloatArray:
        """The axis as a (2, 3) array ``[p0, p1]``."""
        return np.stack([self.p0, self.p1])

    @property
    def length_m(self) -> float:
        """Length of the axis segment, metres."""
        return float(np.linalg.norm(self.p1 - self.p0))


def _segments(name: str, value: npt.ArrayLike) -> FloatArray:
    """``value`` as a C-contiguous float64 array; the shape is checked by the core."""
    try:
        return np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a float array of shape (n, 2, 3): {exc}") from exc


def segments_of(capsules: Sequence[Capsule]) -> FloatArray:
    """The axes of ``capsules`` as an (n, 2, 3) float64 array.

    Examples
    --------
    >>> segments_of([Capsule([0, 0, 0], [1, 0, 0], 0.1)]).shape
    (1, 2, 3)
    """
    if len(capsules) == 0:
        return np.empty((0, 2, 3), dtype=np.float64)
    return np.stack([c.segment for c in capsules])


def segment_distance(
    p0: npt.ArrayLike, p1: npt.ArrayLike, q0: npt.ArrayLike, q1: npt.ArrayLike
) -> SegmentDistance:
    """Distance between segments ``[p0, p1]`` and ``[q0, q1]``.

    Parameters
    ----------
    p0, p1, q0, q1 : array_like of float, shape (3,)
        End points; either segment may have zero length.

    Returns
    -------
    SegmentDistance
        ``(distance, s, t)``: the closest points are ``p0 + s (p1 - p0)`` and
        ``q0 + t (q1 - q0)``. When they are not unique (parallel overlapping
        segments), one such pair.

    Raises
    ------
    ValueError
        If a point is not 3 finite numbers; the message names it.

    Examples
    --------
    >>> segment_distance([0, 0, 0], [2, 0, 0], [1, -1, 1], [1, 1, 1])
    SegmentDistance(distance=1.0, s=0.5, t=0.5)
    """
    pts = [_point(n, v) for n, v in (("p0", p0), ("p1", p1), ("q0", q0), ("q1", q1))]
    d, s, t = _core.segment_distance(*(p.tolist() for p in pts))
    return SegmentDistance(d, s, t)


def segment_distances(a: npt.ArrayLike, b: npt.ArrayLike) -> SegmentDistances:
    """Pairwise distances between segments ``a[i]`` and ``b[i]``.

    Runs in Rust without the GIL, one thread.

    Parameters
    ----------
    a, b : array_like of float, shape (n, 2, 3)
        Segments, end points in metres.

    Returns
    -------
    SegmentDistances
        ``(distance, s, t)``, each float64 (n,); bit-for-bit what
        :func:`segment_distance` returns for each pair.

    Raises
    ------
    ValueError
        If ``a`` is not (n, 2, 3), ``b`` is not of ``a``'s shape, or either holds a
        NaN or infinity; the message names the argument and the shape expected.

    Examples
    --------
    >>> a = np.array([[[0, 0, 0], [1, 0, 0]]], dtype=float)
    >>> b = np.array([[[0, 2, 0], [1, 2, 0]]], dtype=float)
    >>> segment_distances(a, b).distance
    array([2.])
    """
    d, s, t = _core.segment_distances(_segments("a", a), _segments("b", b))
    return SegmentDistances(d, s, t)


def distance_matrix(a: npt.ArrayLike, b: npt.ArrayLike) -> FloatArray:
    """All distances between the segments of ``a`` and of ``b``.

    Parameters
    ----------
    a : array_like of float, shape (n, 2, 3)
    b : array_like of float, shape (m, 2, 3)

    Returns
    -------
    numpy.ndarray
        float64 (n, m); entry ``[i, j]`` is the distance between ``a[i]`` and ``b[j]``.

    Raises
    ------
    ValueError
        If a shape is wrong or a coordinate is not finite.

    Examples
    --------
    >>> a = np.array([[[0, 0, 0], [1, 0, 0]]], dtype=float)
    >>> distance_matrix(a, np.concatenate([a, a + 3.0])).round(6)
    array([[0.      , 4.690416]])
    """
    out: FloatArray = _core.distance_matrix(_segments("a", a), _segments("b", b))
    return out


def classify_touch(
    distance: npt.ArrayLike, radius_sum: npt.ArrayLike, tolerance_m: float
) -> npt.NDArray[np.int8]:
    """The three-case touch test, elementwise.

    Parameters
    ----------
    distance : array_like of float
        Axis distances ``D``, any shape; NaN is refused.
    radius_sum : float or array_like of float
        ``Rsum``: one value, or one per distance (same shape).
    tolerance_m : float
        The touch band ``eps``, finite and >= 0.

    Returns
    -------
    numpy.ndarray
        int8 of ``distance``'s shape: :class:`TouchState` codes, 0 outside
        (``D > Rsum``), 1 touching (``Rsum >= D > Rsum - eps``), 2 inside.

    Raises
    ------
    ValueError
        If a shape does not match, a value is NaN (or ``radius_sum`` infinite), or the
        tolerance is negative.

    Examples
    --------
    >>> classify_touch([3.0, 2.0, 1.75, 1.5], 2.0, 0.5)
    array([0, 1, 1, 2], dtype=int8)
    """
    d = np.ascontiguousarray(distance, dtype=np.float64)
    rs: float | FloatArray
    if np.ndim(radius_sum) == 0:
        rs = float(np.asarray(radius_sum, dtype=np.float64))
    else:
        rs = np.ascontiguousarray(radius_sum, dtype=np.float64)
    out: npt.NDArray[np.int8] = _core.classify_touch(d, rs, float(tolerance_m))
    return out


def capsule_touch(a: Capsule, b: Capsule, tolerance_m: float) -> CapsuleTouch:
    """Touch state of two capsules, and the distance between their axes.

    Parameters
    ----------
    a, b : Capsule
    tolerance_m : float
        The touch band ``eps`` (metres), finite and >= 0.

    Returns
    -------
    CapsuleTouch
        ``(state, distance_m)`` with ``D = distance_m`` and ``Rsum = a.radius_m +
        b.radius_m`` in the three cases of the module docstring.

    Examples
    --------
    >>> a = Capsule([0, 0, 0], [0, 0, 0.03], 0.01)
    >>> capsule_touch(a, Capsule([0.05, 0, 0], [0.05, 0, 0.03], 0.01), 0.002).state
    <TouchState.OUTSIDE: 0>
    """
    d = _core.segment_distance(a.p0.tolist(), a.p1.tolist(), b.p0.tolist(), b.p1.tolist())[0]
    code = _core.classify_touch(np.array([d]), a.radius_m + b.radius_m, float(tolerance_m))
    return CapsuleTouch(TouchState(int(code[0])), d)


def touch_matrix(
    a: Sequence[Capsule], b: Sequence[Capsule], tolerance_m: float
) -> tuple[npt.NDArray[np.int8], FloatArray]:
    """Touch states and axis distances of every capsule of ``a`` against every one of ``b``.

    Parameters
    ----------
    a : sequence of Capsule
        n capsules (e.g. the phalanges of a hand).
    b : sequence of Capsule
        m capsules (e.g. the pieces of a tube).
    tolerance_m : float
        The touch band ``eps`` (metres), finite and >= 0.

    Returns
    -------
    states : numpy.ndarray
        int8 (n, m) :class:`TouchState` codes.
    distances : numpy.ndarray
        float64 (n, m) axis distances ``D``.

    Examples
    --------
    >>> f = [Capsule([0, 0, 0], [0.03, 0, 0], 0.008)]
    >>> t = [Capsule([0, 0.02, -1], [0, 0.02, 1], 0.012), Capsule([0, 1, 0], [0, 2, 0], 0.01)]
    >>> touch_matrix(f, t, 0.002)[0]
    array([[1, 0]], dtype=int8)
    """
    dist = distance_matrix(segments_of(a), segments_of(b))
    ra = np.array([c.radius_m for c in a], dtype=np.float64)
    rb = np.array([c.radius_m for c in b], dtype=np.float64)
    states = classify_touch(dist, ra[:, None] + rb[None, :], tolerance_m)
    return states, dist
