"""Exact segment-segment distance oracle, and the test sets it is used on.

The oracle takes the float64 input as exact rationals (``fractions.Fraction``) and finds
the exact minimum of the squared distance

    R(s, t) = |P0 + s (P1 - P0) - Q0 - t (Q1 - Q0)|^2
            = a s^2 - 2 b s t + c t^2 + 2 d s - 2 e t + f

over the unit square: the interior critical point when the 2 x 2 system is
non-singular and its solution lies inside, the clamped minimum of each of the four
edges, and the four corners. ``R`` is convex, so the smallest of these values is the
exact minimum. Its square root is taken with :mod:`decimal` at 50 significant digits.

The generators make the three benchmark sets (random unit-scale pairs, near-parallel
GTE-style pairs, finger-scale pairs in metres) and a set of special pairs (collinear,
crossing, parallel, zero-length). Every set is an array of shape (n, 4, 3): for pair
``i``, ``x[i, 0]`` and ``x[i, 1]`` are P0, P1 and ``x[i, 2]`` and ``x[i, 3]`` are Q0, Q1.

Used by ``bench/capsule_distance.py`` and ``tests/unit/test_capsule.py`` (which loads it
by path); it is not part of the ``handhold`` package.
"""

from __future__ import annotations

import decimal
from collections.abc import Sequence
from fractions import Fraction

import numpy as np
import numpy.typing as npt

__all__ = [
    "DIGITS",
    "degenerate_pairs",
    "errors",
    "exact_distance",
    "exact_distances",
    "exact_sq_distance",
    "finger_pairs",
    "near_parallel_pairs",
    "random_pairs",
]

#: Significant digits of the exact square roots.
DIGITS = 50

Pairs = npt.NDArray[np.float64]
_Vec = tuple[Fraction, Fraction, Fraction]


def _vec(p: Sequence[float]) -> _Vec:
    return (Fraction(float(p[0])), Fraction(float(p[1])), Fraction(float(p[2])))


def _sub(u: _Vec, v: _Vec) -> _Vec:
    return (u[0] - v[0], u[1] - v[1], u[2] - v[2])


def _dot(u: _Vec, v: _Vec) -> Fraction:
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def exact_sq_distance(
    p0: Sequence[float], p1: Sequence[float], q0: Sequence[float], q1: Sequence[float]
) -> Fraction:
    """Exact squared distance between segments ``[p0, p1]`` and ``[q0, q1]``.

    Parameters
    ----------
    p0, p1, q0, q1 : sequence of float
        The segments' end points (3 coordinates each), taken as exact binary rationals.

    Returns
    -------
    fractions.Fraction
        ``min R(s, t)`` over ``[0, 1]^2``, exactly.

    Examples
    --------
    >>> exact_sq_distance([0, 0, 0], [2, 0, 0], [1, -1, 1], [1, 1, 1])
    Fraction(1, 1)
    >>> exact_sq_distance([0, 0, 0], [0, 0, 0], [3, 4, 0], [3, 4, 0])
    Fraction(25, 1)
    """
    pp0, pp1, qq0, qq1 = _vec(p0), _vec(p1), _vec(q0), _vec(q1)
    u = _sub(pp1, pp0)
    v = _sub(qq1, qq0)
    w = _sub(pp0, qq0)
    a, b, c = _dot(u, u), _dot(u, v), _dot(v, v)
    d, e, f = _dot(u, w), _dot(v, w), _dot(w, w)
    zero, one = Fraction(0), Fraction(1)

    def r(s: Fraction, t: Fraction) -> Fraction:
        return a * s * s - 2 * b * s * t + c * t * t + 2 * d * s - 2 * e * t + f

    def clamp(x: Fraction) -> Fraction:
        return min(max(x, zero), one)

    best = min(r(zero, zero), r(zero, one), r(one, zero), r(one, one))
    if c > 0:
        best = min(best, r(zero, clamp(e / c)), r(one, clamp((b + e) / c)))
    if a > 0:
        best = min(best, r(clamp(-d / a), zero), r(clamp((b - d) / a), one))
    det = a * c - b * b
    if det > 0:
        s = (b * e - c * d) / det
        t = (a * e - b * d) / det
        if zero <= s <= one and zero <= t <= one:
            best = min(best, r(s, t))
    return best


def _sqrt(x: Fraction) -> decimal.Decimal:
    with decimal.localcontext() as ctx:
        ctx.prec = DIGITS
        return (decimal.Decimal(x.numerator) / decimal.Decimal(x.denominator)).sqrt()


def exact_distance(
    p0: Sequence[float], p1: Sequence[float], q0: Sequence[float], q1: Sequence[float]
) -> decimal.Decimal:
    """Distance between two segments, correct to :data:`DIGITS` significant digits.

    Examples
    --------
    >>> str(exact_distance([0, 0, 0], [1, 0, 0], [2, 0, 1], [2, 0, 3]))[:12]
    '1.4142135623'
    """
    return _sqrt(exact_sq_distance(p0, p1, q0, q1))


def exact_distances(pairs: Pairs) -> list[decimal.Decimal]:
    """:func:`exact_distance` of every pair of an (n, 4, 3) array."""
    return [exact_distance(x[0], x[1], x[2], x[3]) for x in np.asarray(pairs, dtype=np.float64)]


def errors(exact: Sequence[decimal.Decimal], computed: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Absolute errors ``|computed[i] - exact[i]|`` (NaN stays NaN).

    Parameters
    ----------
    exact : sequence of decimal.Decimal
        From :func:`exact_distances`.
    computed : array_like of float
        Distances to check, one per pair.

    Returns
    -------
    numpy.ndarray
        float64 (n,).
    """
    comp = np.asarray(computed, dtype=np.float64).ravel()
    if comp.shape[0] != len(exact):
        raise ValueError(f"{comp.shape[0]} computed distances for {len(exact)} exact ones")
    out = np.empty(len(exact), dtype=np.float64)
    with decimal.localcontext() as ctx:
        ctx.prec = DIGITS
        for i, (x, y) in enumerate(zip(exact, comp.tolist(), strict=True)):
            out[i] = float(abs(decimal.Decimal(y) - x)) if np.isfinite(y) else np.nan
    return out


def _unit(v: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    out: npt.NDArray[np.float64] = v / np.linalg.norm(v, axis=-1, keepdims=True)
    return out


def _perpendicular(rng: np.random.Generator, u: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """A random unit vector perpendicular to each row of ``u`` (unit rows)."""
    r = rng.normal(size=u.shape)
    r -= np.sum(r * u, axis=-1, keepdims=True) * u
    return _unit(r)


def _rotate(
    v: npt.NDArray[np.float64], axis: npt.NDArray[np.float64], angle: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """Rodrigues rotation of rows ``v`` about unit rows ``axis`` by ``angle`` (n,)."""
    c = np.cos(angle)[:, None]
    s = np.sin(angle)[:, None]
    k = axis
    out: npt.NDArray[np.float64] = (
        v * c + np.cross(k, v) * s + k * np.sum(k * v, axis=-1, keepdims=True) * (1.0 - c)
    )
    return out


def random_pairs(n: int, seed: int = 0) -> Pairs:
    """``n`` pairs with every coordinate uniform in [-1, 1].

    Examples
    --------
    >>> random_pairs(5).shape
    (5, 4, 3)
    """
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.0, 1.0, size=(n, 4, 3))


def near_parallel_pairs(n: int, seed: int = 1, min_angle: float = 1e-9) -> Pairs:
    """GTE-style near-parallel pairs: a segment and a copy turned by a tiny angle.

    Segment P has random ends in [-1, 1]^3. Q is P rotated about a random axis
    perpendicular to P, through a random point of P, by an angle log-uniform in
    ``[min_angle, 1e-2]`` rad; then moved along P by up to half its length and off it
    by a distance log-uniform in [1e-12, 1e-1] (exactly 0 for one pair in four, so
    that many pairs cross or nearly cross). One pair in eight uses angle 0 (exactly
    parallel up to the rounding of the construction).

    Examples
    --------
    >>> near_parallel_pairs(8).shape
    (8, 4, 3)
    """
    rng = np.random.default_rng(seed)
    p0 = rng.uniform(-1.0, 1.0, size=(n, 3))
    p1 = rng.uniform(-1.0, 1.0, size=(n, 3))
    u = p1 - p0
    length = np.linalg.norm(u, axis=1)
    dirn = u / length[:, None]
    axis = _perpendicular(rng, dirn)
    angle = 10.0 ** rng.uniform(np.log10(min_angle), -2.0, size=n)
    angle[rng.random(n) < 0.125] = 0.0
    pivot = p0 + rng.uniform(0.0, 1.0, size=(n, 1)) * u
    q0 = pivot + _rotate(p0 - pivot, axis, angle)
    q1 = pivot + _rotate(p1 - pivot, axis, angle)
    shift = rng.uniform(-0.5, 0.5, size=(n, 1)) * u
    off = 10.0 ** rng.uniform(-12.0, -1.0, size=(n, 1))
    off[rng.random(n) < 0.25] = 0.0
    move = shift + off * _perpendicular(rng, dirn)
    return np.stack([p0, p1, q0 + move, q1 + move], axis=1)


def finger_pairs(n: int, seed: int = 2) -> Pairs:
    """Finger-scale pairs, in metres: a phalanx axis near a tube axis.

    The tube segment Q is 20-50 mm long, anywhere in a 0.6 m cube around the origin.
    The phalanx segment P is 20-50 mm long, turned from Q's direction by an angle that
    is log-uniform in [1e-9, 1e-2] rad for half the pairs (lying along the tube) and
    uniform in [0, pi/2] for the others, centred off a random point of Q by 1-2 mm
    perpendicular to Q.

    Examples
    --------
    >>> bool(np.all(np.abs(finger_pairs(10)) < 0.4))
    True
    """
    rng = np.random.default_rng(seed)
    centre = rng.uniform(-0.3, 0.3, size=(n, 3))
    dq = _unit(rng.normal(size=(n, 3)))
    lq = rng.uniform(0.020, 0.050, size=(n, 1))
    q0 = centre - 0.5 * lq * dq
    q1 = centre + 0.5 * lq * dq
    along = rng.random(n) < 0.5
    angle = np.where(
        along,
        10.0 ** rng.uniform(-9.0, -2.0, size=n),
        rng.uniform(0.0, 0.5 * np.pi, size=n),
    )
    dp = _rotate(dq, _perpendicular(rng, dq), angle)
    lp = rng.uniform(0.020, 0.050, size=(n, 1))
    gap = rng.uniform(0.001, 0.002, size=(n, 1))
    mid = q0 + rng.uniform(0.0, 1.0, size=(n, 1)) * (q1 - q0) + gap * _perpendicular(rng, dq)
    return np.stack([mid - 0.5 * lp * dp, mid + 0.5 * lp * dp, q0, q1], axis=1)


def degenerate_pairs(seed: int = 3) -> Pairs:
    """Special pairs: collinear, crossing, exactly parallel, and zero-length segments.

    About 400 pairs: fixed cases plus random ones of each kind (crossing pairs are
    built to meet at a point that is exactly representable, so their distance is 0
    up to the rounding of the construction; the oracle decides exactly).

    Examples
    --------
    >>> degenerate_pairs().shape[1:]
    (4, 3)
    """
    rng = np.random.default_rng(seed)
    fixed = [
        # collinear: disjoint, overlapping, nested, touching at an end, reversed
        [[0, 0, 0], [1, 1, 1], [2, 2, 2], [3, 3, 3]],
        [[0, 0, 0], [2, 0, 0], [1, 0, 0], [3, 0, 0]],
        [[0, 0, 0], [4, 0, 0], [3, 0, 0], [1, 0, 0]],
        [[0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 0, 0]],
        # crossing in the middle, at an end (T), at both ends (V)
        [[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 3, 0]],
        [[0, 0, 0], [4, 0, 0], [1, 0, 0], [1, 0, 5]],
        [[0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 1, 0]],
        # exactly parallel: overlapping, disjoint, antiparallel
        [[0, 0, 0], [2, 0, 0], [1, 1, 0], [3, 1, 0]],
        [[0, 0, 0], [1, 0, 0], [3, 0, 1], [4, 0, 1]],
        [[0, 0, 0], [2, 0, 0], [3, 0, 1], [1, 0, 1]],
        # zero length: point vs segment (both orders), point vs point, coincident points
        [[0.5, 2, 0], [0.5, 2, 0], [0, 0, 0], [1, 0, 0]],
        [[0, 0, 0], [1, 0, 0], [0.5, 2, 0], [0.5, 2, 0]],
        [[1, 2, 3], [1, 2, 3], [4, 6, 3], [4, 6, 3]],
        [[1, 1, 1], [1, 1, 1], [1, 1, 1], [1, 1, 1]],
        # a point on a segment
        [[0.25, 0, 0], [0.25, 0, 0], [0, 0, 0], [1, 0, 0]],
    ]
    out = [np.asarray(fixed, dtype=np.float64)]
    m = 64
    # collinear random: both segments on one random line
    o = rng.uniform(-1, 1, size=(m, 1, 3))
    dirn = rng.uniform(-1, 1, size=(m, 1, 3))
    out.append(o + rng.uniform(-2, 2, size=(m, 4, 1)) * dirn)
    # crossing random: both pass through a common point x at interior parameters
    x = rng.integers(-8, 8, size=(m, 1, 3)) / 8.0
    u = rng.uniform(-1, 1, size=(m, 2, 3))
    s = rng.uniform(0.1, 0.9, size=(m, 2, 1))
    starts = x - s * u
    out.append(
        np.stack([starts[:, 0], starts[:, 0] + u[:, 0], starts[:, 1], starts[:, 1] + u[:, 1]], 1)
    )
    # exactly parallel random: the same direction vector, added exactly
    p0 = rng.integers(-64, 64, size=(m, 3)) / 32.0
    q0 = rng.integers(-64, 64, size=(m, 3)) / 32.0
    dv = rng.integers(-64, 64, size=(m, 3)) / 32.0
    k = rng.choice([-1.0, 0.5, 2.0], size=(m, 1))
    out.append(np.stack([p0, p0 + dv, q0, q0 + k * dv], 1))
    # zero-length random: point vs segment, segment vs point, point vs point
    pts = rng.uniform(-1, 1, size=(3, m, 3))
    seg = rng.uniform(-1, 1, size=(2, 2, m, 3))
    out.append(np.stack([pts[0], pts[0], seg[0, 0], seg[0, 1]], 1))
    out.append(np.stack([seg[1, 0], seg[1, 1], pts[1], pts[1]], 1))
    out.append(np.stack([pts[2], pts[2], pts[1], pts[1]], 1))
    return np.concatenate(out, axis=0)
