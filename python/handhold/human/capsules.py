"""The body as capsules: its collision and touch model, and the shape its skin is made from.

Every body bone carries one capsule (two end points in the bone's rest axes, relative to
its joint, and a radius), all as fractions of stature so that every size gets the same
figure: the torso as three horizontal capsules (wider than deep), the pelvis likewise, the
limbs along their bones. The hands are the hand model's own capsules
(:func:`handhold.hand.forward_kinematics`). :data:`SELF_COLLISION_PAIRS` names the pairs
that must not pass through each other (an arm through the torso, a hand through a thigh,
one arm through the other); neighbours along the chain overlap by design and are not
tested.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Final

import numpy as np

from handhold._typing import FloatArray
from handhold.human.body import BODY_JOINTS

__all__ = [
    "CAPSULES",
    "SELF_COLLISION_PAIRS",
    "arm_penetration",
    "body_capsules",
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


def arm_penetration(stature_m: FloatArray, bodies: FloatArray, side: str) -> FloatArray:
    """(n,) the deepest overlap (m, 0 when clear) of ``side``'s arm with the rest of
    the body (its pairs in :data:`SELF_COLLISION_PAIRS`), for ``n`` bodies at once.

    ``stature_m`` (n,) and ``bodies`` (n, J, 4, 4) are the bodies' statures and joint
    matrices.
    """
    from handhold.capsule import segment_distances

    pairs = [p for p in SELF_COLLISION_PAIRS if side in p[0].lower() or side in p[1].lower()]
    names = tuple(CAPSULES)
    k = len(pairs)
    n = len(bodies)
    ends = np.array([[CAPSULES[b][0], CAPSULES[b][1]] for b in names])  # (c, 2, 3)
    radius = np.array([CAPSULES[b][2] for b in names])
    idx = np.array([BODY_JOINTS.index(b) for b in names])
    m = bodies[:, idx]  # (n, c, 4, 4)
    st = np.asarray(stature_m, dtype=np.float64).reshape(n)
    pts = np.einsum("ncij,cej->ncei", m[:, :, :3, :3], ends) * st[:, None, None, None]
    pts = pts + m[:, :, None, :3, 3]
    i = [names.index(p) for p, _ in pairs]
    j = [names.index(q) for _, q in pairs]
    d = np.asarray(
        segment_distances(pts[:, i].reshape(n * k, 2, 3), pts[:, j].reshape(n * k, 2, 3))[0],
        dtype=np.float64,
    ).reshape(n, k)
    depth = (radius[i] + radius[j])[None, :] * st[:, None] - d
    out: FloatArray = np.maximum(depth.max(axis=1), 0.0)
    return out
