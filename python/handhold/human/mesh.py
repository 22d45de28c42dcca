"""The body's skin: a closed, smooth, skinned triangle mesh made from the body capsules.

:func:`body_mesh` meshes the signed distance of the body capsules
(:data:`~handhold.human.capsules.CAPSULES`) at the T-pose with marching cubes on a grid
whose pitch is a fixed fraction of stature (every size gets the same triangle count). Bones
that are neighbours along the skeleton (upper arm and forearm, pelvis and thigh ...) are
joined by a smooth minimum, as in :mod:`handhold.hand_mesh`; any other two (the two thighs,
an arm and the chest) by a hard minimum, so they stay separate surfaces where they come
close. The hands are the hand model's own skinned meshes
(:class:`~handhold.hand_mesh.HandMesh`), placed at the T-pose hand frames.

Weights: each vertex goes to its nearest capsule's bone and that bone's parent and
children, weighted ``exp(-(d - d_min) / sigma)`` by their distances ``d`` to it
(``sigma`` = :data:`SKIN_SIGMA` of stature), the four largest kept and normalised: smooth
across the elbows and knees, never from one leg to the other.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Final

import numpy as np

from handhold._typing import FloatArray
from handhold.hand_mesh import _capsule_distance, _smin
from handhold.human.body import BODY_JOINTS, BODY_PARENTS, Human
from handhold.human.capsules import CAPSULES, body_capsules

__all__ = ["SKIN_SIGMA", "BodyMesh", "body_mesh"]

PITCH: Final = 0.0065
"""Grid pitch / stature (11 mm at 1.76 m)."""
BLEND: Final = 0.03
"""Smooth-minimum width between neighbouring bones / stature."""
SKIN_SIGMA: Final = 0.012
"""Width of the weight fall-off between neighbouring bones / stature."""


@dataclass(frozen=True, eq=False)
class BodyMesh:
    """The body's skin at the T-pose in the human's frame (no hands).

    Attributes
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64, counter-clockwise seen from outside
    joints : (n, 4) int64, indices into :data:`~handhold.human.body.BODY_JOINTS`
    weights : (n, 4) float64, each row sums to 1
    """

    vertices: FloatArray
    faces: np.ndarray
    joints: np.ndarray
    weights: FloatArray


def _neighbours() -> list[set[int]]:
    bones = list(CAPSULES)
    out = [set[int]() for _ in bones]
    for i, name in enumerate(bones):
        p = BODY_PARENTS[BODY_JOINTS.index(name)]
        while p >= 0 and BODY_JOINTS[p] not in CAPSULES:
            p = BODY_PARENTS[p]
        if p >= 0:
            j = bones.index(BODY_JOINTS[p])
            out[i].add(j)
            out[j].add(i)
    return out


@functools.lru_cache(maxsize=8)
def body_mesh(stature_m: float) -> BodyMesh:
    """Mesh and rig the body of stature ``stature_m`` (about a second; cached)."""
    from skimage.measure import marching_cubes

    body = Human.from_anthropometry(stature_m=stature_m)
    world = body.body_matrices(body.rest_pose())
    names, a, b, r = body_capsules(stature_m, world)
    pitch = PITCH * stature_m
    lo = np.minimum(a, b).min(axis=0) - r.max() - 2 * pitch
    hi = np.maximum(a, b).max(axis=0) + r.max() + 2 * pitch
    axes = [np.arange(lo[k], hi[k] + pitch, pitch) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    pts = grid.reshape(-1, 3)
    d = np.stack([_capsule_distance(pts, a[i], b[i], r[i]) for i in range(len(names))], axis=1)
    field = d.min(axis=1)
    k = BLEND * stature_m
    for i, near in enumerate(_neighbours()):
        for j in near:
            if j > i:
                field = np.minimum(field, _smin(d[:, i], d[:, j], k))
    vol = field.reshape(grid.shape[:3])
    verts, faces, _, _ = marching_cubes(  # type: ignore[no-untyped-call]
        vol, level=0.0, spacing=(pitch, pitch, pitch)
    )
    verts = verts + lo
    faces = np.asarray(faces, dtype=np.int64)  # marching cubes winds them outward here
    dv = np.stack([_capsule_distance(verts, a[i], b[i], r[i]) for i in range(len(names))], axis=1)
    nearest = dv.argmin(axis=1)
    allowed = np.zeros((len(names), len(names)), dtype=bool)
    for i, near in enumerate(_neighbours()):
        allowed[i, i] = True
        allowed[i, sorted(near)] = True
    rel = dv - dv.min(axis=1, keepdims=True)
    w = np.where(allowed[nearest], np.exp(-rel / (SKIN_SIGMA * stature_m)), 0.0)
    top = np.argsort(-w, axis=1)[:, :4]
    wt = np.take_along_axis(w, top, axis=1)
    wt = wt / wt.sum(axis=1, keepdims=True)
    bone_index = np.array([BODY_JOINTS.index(n) for n in names])
    joints = bone_index[top]
    return BodyMesh(np.asarray(verts, dtype=np.float64), faces, joints, wt)
