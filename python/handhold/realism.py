"""Realism measures of a grasp, in numpy: the winding angle of a digit round a tube, and
the classic cylinder-wrap model of Buchholz & Armstrong (1992) to compare postures with.

The grasp search computes the winding and the rest of its realism report in Rust
(:class:`handhold.grasp.DigitRealism`); :func:`winding_rad` is the reference it is tested
against. :func:`cylinder_wrap_angles` is the kinematic model of *A kinematic model of the
human hand to evaluate its prehensile capabilities* (J. Biomech. 25(2):149-162, 1992; see
``reference/capsules-and-hands.md`` §5): each phalanx in turn, from the proximal one out,
flexes about its joint until it rests tangent to (or with its end on) a cylinder of radius
R plus its own half-thickness, with the phalanges beyond it straight. Against six subjects
grasping circular cylinders that model predicted flexion 2.8 deg +- 12.2 deg larger than
measured, which makes it the usual reference for cylinder grasps.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from handhold._typing import FloatArray
from handhold.hand import DIGITS, HandModel, Posture, forward_kinematics

__all__ = ["cylinder_wrap_angles", "fingertip_path", "winding_rad", "wrap_model_error_deg"]


#: Angle step of the wrap model's sweep before bisection (rad): 0.5 deg.
_WRAP_STEP_RAD = math.radians(0.5)


def _plane_basis(axis: FloatArray) -> tuple[FloatArray, FloatArray]:
    t = axis / np.linalg.norm(axis)
    helper = np.array([0.0, 1.0, 0.0]) if abs(t[1]) < 0.9 else np.array([0.0, 0.0, 1.0])
    n0 = helper - t * (helper @ t)
    n0 /= np.linalg.norm(n0)
    return n0, np.cross(t, n0)


def winding_rad(points: npt.ArrayLike, axis_point: npt.ArrayLike, axis_dir: npt.ArrayLike) -> float:
    """The angle a polyline winds round an axis, in the plane across it.

    Parameters
    ----------
    points : (n, 3) float64
        The polyline (a digit's joint centres from its base joint to its tip).
    axis_point, axis_dir : (3,) float64
        A point on the axis and its direction.

    Returns
    -------
    float
        ``|sum of the turns between consecutive points|`` (each turn wrapped into
        (-pi, pi]), in radians.

    Examples
    --------
    >>> round(winding_rad([[1, 0, 0], [0, 1, 0], [-1, 0, 0]], [0, 0, 0], [0, 0, 1]), 6)
    3.141593
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    a = np.asarray(axis_point, dtype=np.float64).reshape(3)
    n0, b0 = _plane_basis(np.asarray(axis_dir, dtype=np.float64).reshape(3))
    q = p - a
    ang = np.arctan2(q @ b0, q @ n0)
    turns = (np.diff(ang) + np.pi) % (2 * np.pi) - np.pi
    return float(abs(turns.sum()))


def fingertip_path(
    hand: HandModel, posture: Posture, wrist_in_object: npt.ArrayLike, digit: str
) -> FloatArray:
    """A digit's base joint, its two other joint centres and its tip (the end of the
    distal capsule), (4, 3), in object space."""
    caps = [
        c
        for c in forward_kinematics(hand, posture, wrist_in_object)
        if c[0].startswith(f"{digit}.")
    ]
    (_, p0, p1, _), (_, _, p2, _), (_, q, p3, r) = caps
    tip = p3 + r * (p3 - q) / np.linalg.norm(p3 - q)
    return np.array([p0, p1, p2, tip])


def _segment_gap(start: FloatArray, end: FloatArray, p0: FloatArray, t: FloatArray) -> float:
    """Distance from the axis (p0, t) to a phalanx segment, in the plane across the axis
    (the plane of a wrapping finger)."""
    n0, b0 = _plane_basis(t)
    pa = np.array([(start - p0) @ n0, (start - p0) @ b0])
    d = np.array([(end - start) @ n0, (end - start) @ b0])
    dd = float(d @ d)
    s = 0.0 if dd == 0.0 else float(np.clip(-(pa @ d) / dd, 0.0, 1.0))
    return float(np.hypot(*(pa + s * d)))


def cylinder_wrap_angles(
    hand: HandModel,
    posture: Posture,
    wrist_in_object: npt.ArrayLike,
    axis_point: npt.ArrayLike,
    axis_dir: npt.ArrayLike,
    radius_m: float,
    *,
    dip_pip_ratio: float | None = None,
) -> FloatArray:
    """Flexion angles (MCP, PIP, DIP) of the four fingers wrapped round a free cylinder.

    The wrist pose and the finger abductions are those of ``posture``. Each finger wraps
    the cylinder of radius ``radius_m`` (+ each phalanx's own radius) joint by joint, as
    in Buchholz & Armstrong's model: the MCP flexes until the proximal phalanx rests on it
    (and opens back if the straight phalanges beyond would then be inside it); the PIP
    flexes, with the DIP at ``dip_pip_ratio`` x PIP (the hand's ratio by default; 0 keeps
    the distal phalanx straight), until the middle or distal phalanx rests; the DIP then
    flexes alone until the distal phalanx rests. A joint that never gets there stops at
    its limit.

    Returns
    -------
    (4, 3) float64
        Rows index, middle, ring, little; columns MCP, PIP, DIP flexion (rad).
    """
    ratio = hand.dip_pip_ratio if dip_pip_ratio is None else float(dip_pip_ratio)
    p0 = np.asarray(axis_point, dtype=np.float64).reshape(3)
    t = np.asarray(axis_dir, dtype=np.float64).reshape(3)
    out = np.zeros((4, 3))
    for row, d in enumerate(DIGITS[1:]):
        wrap = _FingerWrap(hand, wrist_in_object, DIGITS.index(d), p0, t, radius_m)
        out[row] = wrap.close(posture.angles, ratio)
    return out


class _FingerWrap:
    """One finger of the wrap model: its gaps to the cylinder and its joint sweeps."""

    def __init__(
        self,
        hand: HandModel,
        wrist: npt.ArrayLike,
        digit: int,
        p0: FloatArray,
        t: FloatArray,
        radius_m: float,
    ) -> None:
        self.hand, self.wrist, self.digit = hand, wrist, digit
        self.p0, self.t, self.radius_m = p0, t, radius_m

    def gap(self, first: int, last: int, angles: FloatArray) -> float:
        return _wrap_gap(
            self.hand, angles, self.wrist, self.digit, first, last, self.p0, self.t, self.radius_m
        )

    def _with(self, angles: FloatArray, **joints: float) -> FloatArray:
        b = angles.copy()
        for k, v in joints.items():
            b[self.digit, int(k[1])] = v
        return b

    def close(self, start: FloatArray, ratio: float) -> FloatArray:
        di, hand = self.digit, self.hand
        a = start.copy()
        a[di, 1:] = 0.0
        base = a

        def mcp(x: float) -> FloatArray:
            return self._with(base, j1=x)

        a = _rest(lambda x: self.gap(0, 1, mcp(x)), float(hand.upper[di, 1]), 0.0, mcp)
        if self.gap(1, 3, a) <= 0:
            top = float(a[di, 1])
            a = _rest(lambda x: -self.gap(1, 3, mcp(x)), top, 0.0, mcp, opening=True)
        dip_hi = float(hand.upper[di, 3])
        after_mcp = a

        def pip(x: float) -> FloatArray:
            return self._with(after_mcp, j2=x, j3=min(ratio * x, dip_hi))

        a = _rest(lambda x: self.gap(1, 3, pip(x)), float(hand.upper[di, 2]), 0.0, pip)
        after_pip = a

        def dip(x: float) -> FloatArray:
            return self._with(after_pip, j3=x)

        a = _rest(lambda x: self.gap(2, 3, dip(x)), dip_hi, float(a[di, 3]), dip)
        return np.asarray(a[di, 1:], dtype=np.float64)


def _rest(
    gap: Callable[[float], float],
    upper: float,
    lower: float,
    pose: Callable[[float], FloatArray],
    *,
    opening: bool = False,
) -> FloatArray:
    """The posture at the first angle from ``lower`` to ``upper`` where ``gap`` reaches 0
    (0.5 deg steps, then bisection); ``opening`` sweeps from ``upper`` down instead."""
    start, stop = (upper, lower) if opening else (lower, upper)
    if gap(start) <= 0 and not opening:
        return pose(start)
    n = max(1, math.ceil(abs(stop - start) / _WRAP_STEP_RAD))
    prev = start
    for i in range(1, n + 1):
        x = start + (stop - start) * i / n
        if gap(x) <= 0:
            lo, hi = prev, x
            for _ in range(30):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if gap(mid) <= 0 else (mid, hi)
            return pose(hi if opening else lo)
        prev = x
    return pose(stop)


def _wrap_gap(
    hand: HandModel,
    angles: FloatArray,
    wrist: npt.ArrayLike,
    digit: int,
    first: int,
    last: int,
    p0: FloatArray,
    t: FloatArray,
    radius_m: float,
) -> float:
    """Least gap between the cylinder and phalanges ``first:last`` of a finger."""
    caps = forward_kinematics(hand, Posture(angles=angles), wrist)[-15:]
    return min(
        _segment_gap(start, end, p0, t) - radius_m - r
        for _, start, end, r in caps[3 * digit + first : 3 * digit + last]
    )


def wrap_model_error_deg(
    hand: HandModel,
    posture: Posture,
    wrist_in_object: npt.ArrayLike,
    axis_point: npt.ArrayLike,
    axis_dir: npt.ArrayLike,
    radius_m: float,
    *,
    dip_pip_ratio: float | None = None,
) -> float:
    """Mean absolute difference (deg) between a posture's finger flexions (MCP, PIP, DIP
    of the four fingers) and :func:`cylinder_wrap_angles` for the same wrist pose."""
    model = cylinder_wrap_angles(
        hand, posture, wrist_in_object, axis_point, axis_dir, radius_m, dip_pip_ratio=dip_pip_ratio
    )
    return float(np.degrees(np.abs(posture.angles[1:, 1:] - model)).mean())
