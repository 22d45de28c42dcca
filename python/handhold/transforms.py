"""Rotations and rigid transforms: quaternions ``x y z w`` and (4, 4) matrices.

One place for the small geometry every moving thing needs: the scene graph, the virtual
humans, the exporters. Conventions: right-handed, +Y up, quaternions ``x y z w``, (4, 4)
float64 matrices with the translation in the last column.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Final

import numpy as np
import numpy.typing as npt

from handhold._typing import FloatArray, Quat, Vec3

__all__ = [
    "Quat",
    "Vec3",
    "quat_from_axis_angle",
    "quat_from_matrix",
    "quat_multiply",
    "quat_slerp",
    "quat_to_matrix",
    "rigid_inverse",
    "transform_matrix",
]


#: Quaternions closer than this in dot product are interpolated linearly (slerp's sine
#: denominator vanishes); the result is renormalised.
_SLERP_LINEAR_DOT: Final = 0.9995


def quat_to_matrix(q: Sequence[float]) -> FloatArray:
    """(3, 3) rotation of the unit quaternion ``q = (x, y, z, w)``.

    Examples
    --------
    >>> (quat_to_matrix(quat_from_axis_angle((0, 0, 1), math.pi / 2)) @ [1, 0, 0]).round(12) + 0
    array([0., 1., 0.])
    """
    return np.array(_quat_rows(q))


def _quat_rows(q: Sequence[float]) -> list[list[float]]:
    """The rows of :func:`quat_to_matrix` as Python floats (scene queries build many)."""
    x, y, z, w = (float(v) for v in q)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]


def quat_from_matrix(m: npt.ArrayLike) -> Quat:
    """The unit quaternion ``(x, y, z, w)``, ``w >= 0``, of a rotation matrix (3, 3) or the
    rotation part of a (4, 4) transform (Shepperd's method)."""
    # Python floats: this runs per hand per frame, where numpy scalars cost more than the
    # arithmetic.
    r = np.asarray(m, dtype=np.float64)[:3, :3].tolist()
    tr = r[0][0] + r[1][1] + r[2][2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (
            (r[2][1] - r[1][2]) / s,
            (r[0][2] - r[2][0]) / s,
            (r[1][0] - r[0][1]) / s,
            0.25 * s,
        )
    elif r[0][0] > r[1][1] and r[0][0] > r[2][2]:
        s = 2.0 * math.sqrt(1.0 + r[0][0] - r[1][1] - r[2][2])
        q = (0.25 * s, (r[0][1] + r[1][0]) / s, (r[0][2] + r[2][0]) / s, (r[2][1] - r[1][2]) / s)
    elif r[1][1] > r[2][2]:
        s = 2.0 * math.sqrt(1.0 + r[1][1] - r[0][0] - r[2][2])
        q = ((r[0][1] + r[1][0]) / s, 0.25 * s, (r[1][2] + r[2][1]) / s, (r[0][2] - r[2][0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + r[2][2] - r[0][0] - r[1][1])
        q = ((r[0][2] + r[2][0]) / s, (r[1][2] + r[2][1]) / s, 0.25 * s, (r[1][0] - r[0][1]) / s)
    n = math.sqrt(sum(c * c for c in q))
    sign = -1.0 if q[3] < 0 else 1.0
    x, y, z, w = (float(sign * c / n) for c in q)
    return (x, y, z, w)


def quat_multiply(a: Sequence[float], b: Sequence[float]) -> Quat:
    """The rotation ``a`` after ``b`` (Hamilton product ``a * b``), both ``x y z w``."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quat_from_axis_angle(axis: Sequence[float], angle_rad: float) -> Quat:
    """The rotation by ``angle_rad`` about ``axis`` (any non-zero length)."""
    ax, ay, az = (float(v) for v in axis)
    n = math.sqrt(ax * ax + ay * ay + az * az)
    s = math.sin(0.5 * angle_rad)
    return (ax / n * s, ay / n * s, az / n * s, math.cos(0.5 * angle_rad))


def quat_slerp(a: Sequence[float], b: Sequence[float], u: float) -> Quat:
    """Spherical interpolation from ``a`` (u = 0) to ``b`` (u = 1), the short way round."""
    ax, ay, az, aw = (float(v) for v in a)
    bx, by, bz, bw = (float(v) for v in b)
    dot = ax * bx + ay * by + az * bz + aw * bw
    if dot < 0:
        bx, by, bz, bw, dot = -bx, -by, -bz, -bw, -dot
    if dot > _SLERP_LINEAR_DOT:
        ka, kb = 1.0 - u, u
    else:
        theta = math.acos(min(1.0, dot))
        st = math.sin(theta)
        ka, kb = math.sin((1 - u) * theta) / st, math.sin(u * theta) / st
    q = (ka * ax + kb * bx, ka * ay + kb * by, ka * az + kb * bz, ka * aw + kb * bw)
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def transform_matrix(
    position: Sequence[float] = (0.0, 0.0, 0.0), rotation: Sequence[float] = (0, 0, 0, 1)
) -> FloatArray:
    """(4, 4) rigid transform: rotate by ``rotation`` (x y z w), then translate."""
    rows = _quat_rows(rotation)
    px, py, pz = (float(v) for v in position)
    return np.array([[*rows[0], px], [*rows[1], py], [*rows[2], pz], [0.0, 0.0, 0.0, 1.0]])


def rigid_inverse(m: FloatArray) -> FloatArray:
    """The inverse of a (4, 4) rigid transform (rotation transposed, translation undone)."""
    out = np.zeros((4, 4))
    r_t = m[:3, :3].T
    out[:3, :3] = r_t
    out[:3, 3] = -r_t @ m[:3, 3]
    out[3, 3] = 1.0
    return out
