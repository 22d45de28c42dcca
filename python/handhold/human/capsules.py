"""The body as capsules: its collision and touch model, and the shape its skin is made from.

Every body bone carries one capsule (two end points in the bone's rest axes, relative to
its joint, and a radius), all as fractions of stature so that every size gets the same
figure: the torso as three horizontal capsules (wider than deep), the pelvis likewise, the
limbs along their bones. The hands are the hand model's own capsules
(:func:`handhold.hand.forward_kinematics`). :data:`SELF_COLLISION_PAIRS` names the pairs
that must not pass through each other (an arm through the torso, a hand through a thigh,
one arm through the other); neighbours along the chain overlap by design and are not
tested. :func:`environment_penetration` tests the body against the scene's solid
boxes (a table's top and legs, :meth:`handhold.human.walk.Footprint.boxes`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Final

import numpy as np

from handhold._typing import FloatArray
from handhold.human.body import BODY_JOINTS

__all__ = [
    "CAPSULES",
    "SELF_COLLISION_PAIRS",
    "arm_box_penetration",
    "arm_pairs",
    "arm_penetration",
    "body_capsules",
    "box_penetration",
    "capsule_ends",
    "environment_penetration",
    "self_penetration",
]

_Cap = tuple[tuple[float, float, float], tuple[float, float, float], float]


def _table() -> dict[str, _Cap]:
    t: dict[str, _Cap] = {
        "hips": ((-0.05, 0.0, 0.0), (0.05, 0.0, 0.0), 0.062),
        "spine": ((-0.045, 0.02, 0.0), (0.045, 0.02, 0.0), 0.055),
        "chest": ((-0.05, 0.03, 0.0), (0.05, 0.03, 0.0), 0.058),
        "upperChest": ((-0.06, 0.03, 0.0), (0.06, 0.03, 0.0), 0.058),
        "neck": ((0.0, 0.0, 0.0), (0.0, 0.05, 0.0), 0.028),
        "head": ((0.0, 0.025, 0.01), (0.0, 0.055, 0.01), 0.055),
    }
    for side, s in (("left", 1.0), ("right", -1.0)):
        t[f"{side}Shoulder"] = ((0.0, 0.0, 0.0), (s * 0.085, 0.0, 0.0), 0.03)
        t[f"{side}UpperArm"] = ((0.0, 0.0, 0.0), (s * 0.186, 0.0, 0.0), 0.026)
        t[f"{side}LowerArm"] = ((0.0, 0.0, 0.0), (s * 0.146, 0.0, 0.0), 0.019)
        t[f"{side}UpperLeg"] = ((0.0, 0.0, 0.0), (0.0, -0.245, 0.0), 0.045)
        t[f"{side}LowerLeg"] = ((0.0, 0.0, 0.0), (0.0, -0.246, 0.0), 0.031)
        t[f"{side}Foot"] = ((0.0, -0.024, -0.035), (0.0, -0.024, 0.08), 0.015)
        t[f"{side}Toes"] = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.03), 0.013)
    return t


CAPSULES: Final[Mapping[str, _Cap]] = MappingProxyType(_table())
"""Bone -> (end a, end b, radius), all / stature, in the bone's rest axes (x left, y up,
z forward) from its joint. The radii are ours, sized to a person's girths (e.g. the
upper arm 0.026 H = 46 mm at 1.76 m); the torso and pelvis are several-part rounded boxes
in a real body, here horizontal capsules."""

_TORSO = ("hips", "spine", "chest", "upperChest")
SELF_COLLISION_PAIRS: Final[tuple[tuple[str, str], ...]] = tuple(
    [(f"{s}{p}", t) for s in ("left", "right") for p in ("LowerArm",) for t in (*_TORSO, "head")]
    + [(f"{s}LowerArm", f"{o}UpperLeg") for s in ("left", "right") for o in ("left", "right")]
    + [
        ("leftLowerArm", "rightLowerArm"),
        ("leftUpperArm", "rightUpperArm"),
        ("leftLowerArm", "rightUpperArm"),
        ("rightLowerArm", "leftUpperArm"),
    ]
    + [
        (f"left{a}", f"right{b}")
        for a in ("UpperLeg", "LowerLeg", "Foot")
        for b in ("UpperLeg", "LowerLeg", "Foot")
        if {a, b} != {"UpperLeg", "Foot"}
    ]
)
"""Bone pairs whose capsules must stay apart: the arm-through-torso kind of error, one
arm through the other, and one leg through the other (thigh, shank and foot against the
other leg's; thighs may touch, as in many people, within the 1 cm the tests allow)."""


def body_capsules(
    stature_m: float, body_world: FloatArray
) -> tuple[tuple[str, ...], FloatArray, FloatArray, FloatArray]:
    """The body capsules in the world for joint matrices ``body_world`` (J, 4, 4).

    Returns names, ``a`` (k, 3), ``b`` (k, 3) and ``radius`` (k,), in :data:`CAPSULES`
    order. The hand joints' rest rotation (the hand frame) is not used: the capsules hang
    off the bone axes (hands carry none here).
    """
    names = tuple(CAPSULES)
    idx = [BODY_JOINTS.index(n) for n in names]
    ends = np.array([[CAPSULES[n][0], CAPSULES[n][1]] for n in names]) * stature_m  # (k,2,3)
    m = body_world[idx]
    rot, pos = m[:, :3, :3], m[:, :3, 3]
    a = np.einsum("kij,kj->ki", rot, ends[:, 0]) + pos
    b = np.einsum("kij,kj->ki", rot, ends[:, 1]) + pos
    r = np.array([CAPSULES[n][2] for n in names]) * stature_m
    return names, a, b, r


def self_penetration(stature_m: float, body_world: FloatArray) -> dict[tuple[str, str], float]:
    """How deep each pair of :data:`SELF_COLLISION_PAIRS` overlaps (m, > 0 only)."""
    from handhold.capsule import segment_distances

    names, a, b, r = body_capsules(stature_m, body_world)
    i = [names.index(p) for p, _ in SELF_COLLISION_PAIRS]
    j = [names.index(q) for _, q in SELF_COLLISION_PAIRS]
    segs_a = np.stack([a[i], b[i]], axis=1)
    segs_b = np.stack([a[j], b[j]], axis=1)
    d = np.asarray(segment_distances(segs_a, segs_b)[0], dtype=np.float64)
    depth = r[i] + r[j] - d
    return {pair: float(x) for pair, x in zip(SELF_COLLISION_PAIRS, depth, strict=True) if x > 0}


#: Bones tested against the scene's boxes: all but the feet and toes, which stand on the
#: floor (a table's legs stand there too, but a foot is kept off them by the walk).
ENVIRONMENT_BONES: Final = tuple(n for n in CAPSULES if "Foot" not in n and "Toes" not in n)

_Boxes = Sequence[tuple[FloatArray, FloatArray]]


def _box_signed_distance(p: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Signed distance of points ``p`` (..., 3) to the boxes ``lo``-``hi`` (..., 3)
    (negative inside)."""
    c, e = (lo + hi) / 2, (hi - lo) / 2
    q = np.abs(p - c) - e
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(q.max(axis=-1), 0.0)
    out: FloatArray = outside + inside
    return out


def box_penetration(
    a: FloatArray, b: FloatArray, radius: FloatArray, lo: FloatArray, hi: FloatArray
) -> FloatArray:
    """How deep capsules ``a``-``b`` (k, 3) of ``radius`` (k,) sink into the boxes
    ``lo``-``hi`` (k, 3) (m, 0 when clear), exactly: a box's signed distance is convex,
    so along a segment it has one minimum, found by golden-section search (to 1e-7 of
    the segment)."""
    d = b - a
    x0, x1 = np.zeros(len(a)), np.ones(len(a))
    g = (math.sqrt(5.0) - 1.0) / 2.0

    def f(u: FloatArray) -> FloatArray:
        return _box_signed_distance(a + u[:, None] * d, lo, hi)

    c, e = x1 - g * (x1 - x0), x0 + g * (x1 - x0)
    fc, fe = f(c), f(e)
    for _ in range(34):
        left = fc < fe  # the minimum lies in [x0, e]: drop (e, x1]
        x1 = np.where(left, e, x1)
        x0 = np.where(left, x0, c)
        new = np.where(left, x1 - g * (x1 - x0), x0 + g * (x1 - x0))
        fn = f(new)
        c, e = np.where(left, new, e), np.where(left, c, new)
        fc, fe = np.where(left, fn, fe), np.where(left, fc, fn)
    ends = np.minimum(f(np.zeros(len(a))), f(np.ones(len(a))))
    best = np.minimum(np.minimum(fc, fe), ends)
    out: FloatArray = np.maximum(radius - best, 0.0)
    return out


def environment_penetration(
    stature_m: float, body_world: FloatArray, boxes: _Boxes
) -> dict[str, float]:
    """How deep each bone of :data:`ENVIRONMENT_BONES` sinks into the scene's ``boxes``
    (``(lo, hi)`` world corners, e.g. :meth:`Footprint.boxes
    <handhold.human.walk.Footprint.boxes>`), the deepest box per bone (m, > 0 only)."""
    if not boxes:
        return {}
    names, a, b, r = body_capsules(stature_m, body_world)
    keep = [k for k, n in enumerate(names) if n in ENVIRONMENT_BONES]
    nb = len(boxes)
    lo = np.tile(np.array([x for x, _ in boxes]), (len(keep), 1))
    hi = np.tile(np.array([y for _, y in boxes]), (len(keep), 1))
    depth = (
        box_penetration(
            np.repeat(a[keep], nb, axis=0),
            np.repeat(b[keep], nb, axis=0),
            np.repeat(r[keep], nb),
            lo,
            hi,
        )
        .reshape(len(keep), nb)
        .max(axis=1)
    )
    return {names[k]: float(x) for k, x in zip(keep, depth, strict=True) if x > 0}


def arm_box_penetration(
    stature_m: FloatArray, bodies: FloatArray, side: str, boxes: _Boxes
) -> FloatArray:
    """(n,) the deepest overlap (m, 0 when clear) of ``side``'s upper arm and forearm
    with the scene's ``boxes``, for ``n`` bodies (n, J, 4, 4) of statures (n,) at once."""
    n = len(bodies)
    if not boxes:
        return np.zeros(n)
    bones = [f"{side}UpperArm", f"{side}LowerArm"]
    ends = np.array([[CAPSULES[b][0], CAPSULES[b][1]] for b in bones])  # (2, 2, 3)
    st = np.asarray(stature_m, dtype=np.float64).reshape(n)
    m = bodies[:, [BODY_JOINTS.index(b) for b in bones]]  # (n, 2, 4, 4)
    pts = np.einsum("ncij,cej->ncei", m[:, :, :3, :3], ends) * st[:, None, None, None]
    pts = (pts + m[:, :, None, :3, 3]).reshape(-1, 2, 3)  # (2n, 2, 3)
    r = (np.array([CAPSULES[b][2] for b in bones])[None, :] * st[:, None]).reshape(-1)
    nb = len(boxes)
    lo = np.tile(np.array([x for x, _ in boxes]), (len(pts), 1))
    hi = np.tile(np.array([y for _, y in boxes]), (len(pts), 1))
    depth = box_penetration(
        np.repeat(pts[:, 0], nb, axis=0),
        np.repeat(pts[:, 1], nb, axis=0),
        np.repeat(r, nb),
        lo,
        hi,
    )
    out: FloatArray = depth.reshape(n, -1).max(axis=1)
    return out


def arm_pairs(side: str) -> tuple[tuple[str, str], ...]:
    """The pairs of :data:`SELF_COLLISION_PAIRS` that hold one of ``side``'s arm bones
    (``<side>UpperArm``, ``<side>LowerArm``), that bone first: what the arm must stay out
    of (the torso, the head, the thighs, the other arm)."""
    own = (f"{side}UpperArm", f"{side}LowerArm")
    return tuple(
        (p, q) if p in own else (q, p) for p, q in SELF_COLLISION_PAIRS if p in own or q in own
    )


def capsule_ends(
    stature_m: FloatArray, bodies: FloatArray, bones: tuple[str, ...]
) -> tuple[FloatArray, FloatArray]:
    """The capsules of ``bones`` for ``n`` bodies at once: ends (n, c, 2, 3) in the
    bodies' frame and radii (n, c), from statures (n,) and joint matrices (n, J, 4, 4)."""
    ends = np.array([[CAPSULES[b][0], CAPSULES[b][1]] for b in bones])  # (c, 2, 3)
    radius = np.array([CAPSULES[b][2] for b in bones])
    m = bodies[:, [BODY_JOINTS.index(b) for b in bones]]  # (n, c, 4, 4)
    st = np.asarray(stature_m, dtype=np.float64).reshape(len(bodies))
    # (n, c, 2, 3): each end turned by its bone's rotation (matmul: einsum is slower here)
    pts = np.swapaxes(m[:, :, :3, :3] @ np.swapaxes(ends, 1, 2)[None], 2, 3)
    return pts * st[:, None, None, None] + m[:, :, None, :3, 3], radius[None, :] * st[:, None]


def arm_penetration(
    stature_m: FloatArray, bodies: FloatArray, side: str, boxes: _Boxes = ()
) -> FloatArray:
    """(n,) the deepest overlap (m, 0 when clear) of ``side``'s arm with the rest of
    the body (its pairs :func:`arm_pairs`), for ``n`` bodies at once.

    ``stature_m`` (n,) and ``bodies`` (n, J, 4, 4) are the bodies' statures and joint
    matrices. With ``boxes`` (the scene's, :func:`environment_penetration`) the arm's
    upper arm and forearm are also tested against them.
    """
    from handhold.capsule import segment_distances

    pairs = arm_pairs(side)
    k, n = len(pairs), len(bodies)
    pts_a, r_a = capsule_ends(stature_m, bodies, tuple(p for p, _ in pairs))
    pts_b, r_b = capsule_ends(stature_m, bodies, tuple(q for _, q in pairs))
    d = np.asarray(
        segment_distances(pts_a.reshape(n * k, 2, 3), pts_b.reshape(n * k, 2, 3))[0],
        dtype=np.float64,
    ).reshape(n, k)
    out: FloatArray = np.maximum((r_a + r_b - d).max(axis=1), 0.0)
    if boxes:
        st = np.asarray(stature_m, dtype=np.float64).reshape(n)
        out = np.maximum(out, arm_box_penetration(st, bodies, side, boxes))
    return out
