"""A skinned triangle mesh of a :class:`~handhold.hand.HandModel`: the surface a person sees.

:meth:`HandMesh.from_model` turns the hand's capsules, at a fixed bind posture (straight
fingers, slightly spread so that neighbouring fingers do not fuse), into one smooth,
closed, 2-manifold surface, rigs it with linear-blend-skinning weights on 16 bones named
after the VRM 1.0 humanoid convention, and :meth:`HandMesh.pose` bends it into any
:class:`~handhold.hand.Posture` so that it lies on the posed capsules.

Surface
-------
The signed distance of a smooth union of the capsules (negative inside), meshed by
marching cubes (scikit-image) on a grid whose pitch is a fixed fraction of the hand length
(so every hand size gets about the same number of triangles), then each vertex moved onto
the exact zero level by a Newton step. The union is smooth where a person's skin is: within
the palm (the metacarpal capsules, which leave grooves on their own), along each digit (the
joint creases) and between each digit and the palm (the webs, the thenar eminence); two
different digits are joined by a hard minimum, so fingers that lie close stay separate
fingers. Quadratic smooth minimum: ``smin(a, b, k) = min(a, b) - k h^2 / 4`` with
``h = max(k - |a - b|, 0) / k``, which adds at most ``k / 4`` of material where surfaces meet.

Bones and weights
-----------------
``<side>Hand`` (the root, at the wrist joint centre, frame = hand frame) and per digit three
bones, one per capsule: thumb ``Metacarpal, Proximal, Distal``, fingers ``Proximal,
Intermediate, Distal`` (e.g. ``rightIndexIntermediate`` = capsule ``index.middle``). A bone's
frame is :func:`~handhold.hand.segment_frames`: origin at its start joint, +x along it.
Each vertex is first given to one bone, that of its nearest capsule at the bind pose (a
palm capsule: the hand). Those one-hot weights are then blurred in space with a Gaussian
(:data:`SKIN_BLEND_FRACTION` sets its width) over the neighbouring vertices, leaving out
the pairs that face each other across air from two different fingers: the weights become
smooth across every joint and web without leaking from one finger to the next. Each
vertex keeps its :data:`MAX_INFLUENCES` largest weights, renormalised to sum 1 (glTF's
``JOINTS_0`` / ``WEIGHTS_0``).

Plain LBS shrinks a bending joint: a vertex shared half and half by two bones turned by an
angle t lands ``r (1 - cos(t / 2))`` inside a capsule of radius r (about 2.5 mm for a
finger bent 90 degrees), and the skin between the thumb and the palm stretches over the
gap that opens between their capsules (up to about 12 mm off them for a thumb abducted to
its limit). Viewers show the same for any LBS rig; the tests bound both.

Examples
--------
>>> from handhold.hand import HandModel, Posture
>>> mesh = HandMesh.from_model(HandModel.preset("p50-female"))
>>> mesh.bones[:3]
('rightHand', 'rightThumbMetacarpal', 'rightThumbProximal')
>>> posed = mesh.pose(Posture.relaxed())
>>> posed.shape == mesh.vertices.shape
True
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from handhold._typing import FloatArray, IndexArray
from handhold.hand import (
    CAPSULE_NAMES,
    DIGITS,
    HandModel,
    Posture,
    Side,
    _check_wrist,
    forward_kinematics,
    segment_frames,
)

__all__ = [
    "BIND_POSTURE",
    "BONE_PARENTS",
    "CAPSULE_NAMES",
    "MAX_INFLUENCES",
    "HandMesh",
    "bone_names",
]


# --------------------------------------------------------------------------------------
# Parameters (one place; lengths as fractions of the hand's own size)
# --------------------------------------------------------------------------------------

GRID_PITCH_FRACTION: Final = 1.0 / 78.0
"""Marching-cubes grid pitch / hand length: 2.3 mm for a 180 mm hand, ~19k triangles."""
PALM_BLEND_FRACTION: Final = 0.10
"""Smooth-union width within the palm / hand breadth: fills the grooves between the
metacarpal capsules (about 8 mm, adding at most 2 mm)."""
JOINT_BLEND_FRACTION: Final = 0.03
"""Smooth-union width between the segments of one digit / hand breadth (joint creases)."""
FINGER_WEB_BLEND_FRACTION: Final = 0.06
"""Smooth-union width between a finger and the palm / hand breadth (the finger webs)."""
THUMB_WEB_BLEND_FRACTION: Final = 0.12
"""Smooth-union width between the thumb and the palm / hand breadth (thenar, first web)."""
SKIN_BLEND_FRACTION: Final = 0.025
"""Width (Gaussian sigma) of the weight blur / hand length (4.5 mm for a 180 mm hand)."""
_BLUR_REACH_SIGMAS: Final = 2.0
"""Neighbours farther than this many blend widths do not count (their Gaussian < 14 %)."""
_FACING_SINE: Final = math.sin(math.radians(20.0))
"""Two vertices face each other across air when each sees the other more than 20 degrees
in front of its tangent plane."""
_FACING_MIN_PITCHES: Final = 2.5
"""Vertices closer than this many grid pitches always count for each other: they are
neighbours on the skin (as across the crease where two fingers' bases meet)."""
MAX_INFLUENCES: Final = 4
"""Bones per vertex (glTF ``JOINTS_0`` / ``WEIGHTS_0`` hold four)."""
NEWTON_STEPS: Final = 1
"""Newton steps that move each marching-cubes vertex onto the exact zero level (one
leaves it within 0.25 mm of it)."""
_GRID_MARGIN_CELLS: Final = 3
"""Empty cells around the hand so marching cubes closes the surface."""
_GRADIENT_STEP_FRACTION: Final = 1e-3
"""Forward-difference step of the SDF gradient / grid pitch."""

BIND_SPREAD_DEG: Final = (0.0, 10.0, 0.0, -8.0, -16.0)
"""Abduction of each digit in the bind posture (degrees; thumb, index..little). Straight
fingers touch each other in the capsule model (the middle and ring proximal capsules
overlap by 0.3 mm); this fan opens 5-7 mm gaps between them at the PIP joints."""

BIND_POSTURE: Final = Posture(
    angles=np.array([[math.radians(a), 0.0, 0.0, 0.0] for a in BIND_SPREAD_DEG])
)
"""The posture the mesh is modelled and rigged in (glTF's bind pose): straight digits,
thumb at rest, fingers fanned by :data:`BIND_SPREAD_DEG`."""


_VRM_DIGIT: Final = {
    "thumb": "Thumb",
    "index": "Index",
    "middle": "Middle",
    "ring": "Ring",
    "little": "Little",
}
_VRM_SEGMENTS: Final = {
    "thumb": ("Metacarpal", "Proximal", "Distal"),
    **{f: ("Proximal", "Intermediate", "Distal") for f in DIGITS[1:]},
}

BONE_PARENTS: Final[tuple[int, ...]] = (-1, *(b - 1 if b % 3 != 1 else 0 for b in range(1, 16)))
"""Parent bone index of each bone (-1 for the hand): a digit's first bone hangs from the
hand, each other bone from the previous one of its digit. Parents come before children."""


def bone_names(side: Side) -> tuple[str, ...]:
    """The 16 VRM 1.0 humanoid bone names of a hand, in bone order.

    ``<side>Hand``, then ``<side>ThumbMetacarpal, …ThumbProximal, …ThumbDistal``, then
    ``Proximal, Intermediate, Distal`` of the index, middle, ring and little fingers.

    Examples
    --------
    >>> bone_names("left")[4]
    'leftIndexProximal'
    """
    return (
        f"{side}Hand",
        *(f"{side}{_VRM_DIGIT[d]}{s}" for d in DIGITS for s in _VRM_SEGMENTS[d]),
    )


# Capsule k (CAPSULE_NAMES order) -> bone: the palm is the hand bone, digit segment i is
# bone 1 + i.
_CAPSULE_BONE: Final = np.array([0] * 5 + list(range(1, 16)), dtype=np.int64)


# --------------------------------------------------------------------------------------
# Signed distance of the smooth union
# --------------------------------------------------------------------------------------


def _smin(a: FloatArray, b: FloatArray, k: float) -> FloatArray:
    h = np.maximum(k - np.abs(a - b), 0.0) / k
    return np.asarray(np.minimum(a, b) - h * h * k / 4.0, dtype=np.float64)


def _capsule_distance(points: FloatArray, a: FloatArray, b: FloatArray, r: float) -> FloatArray:
    ab = b - a
    t = np.clip(((points - a) @ ab) / float(ab @ ab), 0.0, 1.0)
    return np.asarray(np.linalg.norm(points - a - t[:, None] * ab, axis=1) - r)


@dataclass(frozen=True)
class _Capsules:
    """Bind-pose capsules of a right hand: ends (20, 2, 3), radii (20,), breadth."""

    ends: FloatArray
    radii: FloatArray
    breadth_m: float

    def distances(self, points: FloatArray, cutoff: float = math.inf) -> FloatArray:
        """(k, 20) signed distance of every point to every capsule, clamped to ``cutoff``
        (computed only inside each capsule's box grown by ``cutoff``: fast on a grid)."""
        out = np.full((len(points), len(self.radii)), cutoff)
        for c in range(len(self.radii)):
            a, b, r = self.ends[c, 0], self.ends[c, 1], float(self.radii[c])
            if math.isinf(cutoff):
                out[:, c] = _capsule_distance(points, a, b, r)
                continue
            lo = np.minimum(a, b) - r - cutoff
            hi = np.maximum(a, b) + r + cutoff
            near = np.flatnonzero(np.all((points >= lo) & (points <= hi), axis=1))
            out[near, c] = np.minimum(_capsule_distance(points[near], a, b, r), cutoff)
        return out

    def sdf(self, points: FloatArray, cutoff: float = math.inf) -> FloatArray:
        """(k,) signed distance of the hand surface (negative inside), exact where it is
        below ``cutoff`` minus the widest blend, and at least that far elsewhere."""
        d = self.distances(points, cutoff)
        hb = self.breadth_m
        palm = d[:, 0]
        for c in range(1, 5):
            palm = _smin(palm, d[:, c], PALM_BLEND_FRACTION * hb)
        out = np.full(len(points), np.inf)
        for digit in range(5):
            first = 5 + 3 * digit
            chain = d[:, first]
            for c in (first + 1, first + 2):
                chain = _smin(chain, d[:, c], JOINT_BLEND_FRACTION * hb)
            web = THUMB_WEB_BLEND_FRACTION if digit == 0 else FINGER_WEB_BLEND_FRACTION
            out = np.minimum(out, _smin(palm, chain, web * hb))
        return out

    def gradient(
        self, points: FloatArray, step: float, cutoff: float = math.inf
    ) -> tuple[FloatArray, FloatArray]:
        """:meth:`sdf` (k,) and its forward-difference gradient (k, 3)."""
        f = self.sdf(points, cutoff)
        g = np.empty_like(points)
        for axis in range(3):
            e = np.zeros(3)
            e[axis] = step
            g[:, axis] = (self.sdf(points + e, cutoff) - f) / step
        return f, g


def _bind_capsules(hand: HandModel) -> _Capsules:
    right = HandModel(hand_length_m=hand.hand_length_m, hand_breadth_m=hand.hand_breadth_m)
    caps = forward_kinematics(right, BIND_POSTURE)
    ends = np.array([[c[1], c[2]] for c in caps])
    radii = np.array([c[3] for c in caps])
    return _Capsules(ends, radii, hand.hand_breadth_m)


def _cutoff(caps: _Capsules, pitch: float) -> float:
    """Distance beyond which a capsule's exact value cannot change the surface (the widest
    blend plus a margin of grid cells)."""
    return 4.0 * pitch + THUMB_WEB_BLEND_FRACTION * caps.breadth_m


def _surface(caps: _Capsules, pitch: float) -> tuple[FloatArray, IndexArray]:
    """Marching cubes of the smooth union, vertices snapped to the zero level."""
    from skimage.measure import marching_cubes

    lo = (caps.ends.reshape(-1, 3) - caps.radii.max()).min(axis=0) - _GRID_MARGIN_CELLS * pitch
    hi = (caps.ends.reshape(-1, 3) + caps.radii.max()).max(axis=0) + _GRID_MARGIN_CELLS * pitch
    shape = np.ceil((hi - lo) / pitch).astype(int) + 1
    axes = [lo[i] + pitch * np.arange(shape[i]) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    # Far from every capsule the exact value does not matter, only its sign: clamp there.
    cutoff = _cutoff(caps, pitch)
    # Coarse to fine: every other grid point first; the SDF is 1-Lipschitz, so a fine point
    # whose coarse neighbour is farther from the surface than they are from each other has
    # that neighbour's sign, and only points near the surface need their exact value.
    coarse = caps.sdf(grid[::2, ::2, ::2].reshape(-1, 3), cutoff).reshape(
        grid[::2, ::2, ::2].shape[:3]
    )
    volume = coarse.repeat(2, 0).repeat(2, 1).repeat(2, 2)[: shape[0], : shape[1], : shape[2]]
    band = np.abs(volume) < 2.0 * math.sqrt(3.0) * pitch
    volume[band] = caps.sdf(grid[band], cutoff)
    verts, faces, _, _ = marching_cubes(  # type: ignore[no-untyped-call]
        volume, level=0.0, spacing=(pitch,) * 3
    )
    verts = np.asarray(verts, dtype=np.float64) + lo
    step = _GRADIENT_STEP_FRACTION * pitch
    for _ in range(NEWTON_STEPS):
        f, g = caps.gradient(verts, step, cutoff)
        g2 = np.maximum(np.einsum("ij,ij->i", g, g), 1e-12)
        move = (f / g2)[:, None] * g
        # A Newton step never moves a vertex out of its own grid cell.
        norm = np.linalg.norm(move, axis=1, keepdims=True)
        verts = verts - move * np.minimum(1.0, pitch / np.maximum(norm, 1e-300))
    # With the inside negative ("descent"), skimage's faces are counter-clockwise outside.
    return verts, np.ascontiguousarray(faces, dtype=np.int64)


# --------------------------------------------------------------------------------------
# Skinning weights
# --------------------------------------------------------------------------------------


def _bind_bones(hand: HandModel) -> FloatArray:
    """(16, 4, 4) bone frames of the RIGHT hand at the bind posture, hand frame."""
    right = HandModel(hand_length_m=hand.hand_length_m, hand_breadth_m=hand.hand_breadth_m)
    out = np.tile(np.eye(4), (16, 1, 1))
    out[1:] = segment_frames(right, BIND_POSTURE).reshape(15, 4, 4)
    return out


def _one_hot_bones(nearest_capsule: IndexArray) -> IndexArray:
    """Bone of each vertex: the bone of its nearest capsule (a palm capsule: the hand)."""
    return np.asarray(_CAPSULE_BONE[nearest_capsule], dtype=np.int64)


def _blurred_weights(
    verts: FloatArray,
    normals: FloatArray,
    vertex_capsule: IndexArray,
    sigma: float,
    pitch: float,
) -> FloatArray:
    """(n, 16) weights: the one-hot bones averaged with a Gaussian of width ``sigma`` over
    the vertices around each vertex (Nadaraya-Watson; a mesh-independent blur, where
    averaging over mesh edges would imprint the marching-cubes pattern on the weights and
    wrinkle the posed skin). Two vertices that face each other across air (each in front
    of the other's tangent plane), more than :data:`_FACING_MIN_PITCHES` apart and on two
    different digits (two fingers side by side) do not count for each other, so a finger
    does not take weight from its neighbour, while the skin that joins two digits, or a
    digit and the palm, blends them."""
    from scipy.spatial import cKDTree

    pairs = cKDTree(verts).query_pairs(_BLUR_REACH_SIGMAS * sigma, output_type="ndarray")
    digit = np.where(vertex_capsule < 5, -1, (vertex_capsule - 5) // 3)  # palm: -1
    i, j = pairs[:, 0], pairs[:, 1]
    gap = verts[j] - verts[i]
    reach = np.linalg.norm(gap, axis=1) * _FACING_SINE
    across = (
        (np.einsum("ij,ij->i", normals[i], gap) > reach)
        & (np.einsum("ij,ij->i", normals[j], -gap) > reach)
        & (reach > _FACING_SINE * _FACING_MIN_PITCHES * pitch)
        & (digit[i] != digit[j])
        & (digit[i] >= 0)
        & (digit[j] >= 0)
    )
    i, j = i[~across], j[~across]
    d2 = np.einsum("ij,ij->i", verts[i] - verts[j], verts[i] - verts[j])
    k = np.exp(-d2 / (2.0 * sigma * sigma))
    n = len(verts)
    kernel = sp.coo_matrix(
        (
            np.concatenate([k, k, np.ones(n)]),
            (np.concatenate([i, j, np.arange(n)]), np.concatenate([j, i, np.arange(n)])),
        ),
        shape=(n, n),
    ).tocsr()
    w = np.zeros((n, 16))
    w[np.arange(n), _one_hot_bones(vertex_capsule)] = 1.0
    blurred = kernel @ w
    return np.asarray(blurred / blurred.sum(axis=1, keepdims=True), dtype=np.float64)


def _top_influences(w: FloatArray) -> tuple[IndexArray, FloatArray]:
    """The MAX_INFLUENCES largest weights per vertex (descending), renormalised."""
    order = np.argsort(-w, axis=1, kind="stable")[:, :MAX_INFLUENCES]
    top = np.take_along_axis(w, order, axis=1)
    top /= top.sum(axis=1, keepdims=True)
    return order.astype(np.int64), top


# --------------------------------------------------------------------------------------
# The mesh
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _RightGeometry:
    vertices: FloatArray
    faces: IndexArray
    normals: FloatArray
    joints: IndexArray
    weights: FloatArray
    vertex_capsule: IndexArray
    bind_bones: FloatArray


@functools.lru_cache(maxsize=16)
def _right_geometry(hand_length_m: float, hand_breadth_m: float) -> _RightGeometry:
    hand = HandModel(hand_length_m=hand_length_m, hand_breadth_m=hand_breadth_m)
    caps = _bind_capsules(hand)
    pitch = GRID_PITCH_FRACTION * hand_length_m
    verts, faces = _surface(caps, pitch)
    cutoff = _cutoff(caps, pitch)
    _, g = caps.gradient(verts, _GRADIENT_STEP_FRACTION * pitch, cutoff)
    normals = g / np.linalg.norm(g, axis=1, keepdims=True)
    bones = _bind_bones(hand)
    vertex_capsule = np.argmin(caps.distances(verts, cutoff), axis=1).astype(np.int64)
    sigma = SKIN_BLEND_FRACTION * hand_length_m
    joints, weights = _top_influences(
        _blurred_weights(verts, normals, vertex_capsule, sigma, pitch)
    )
    for a in (verts, faces, normals, joints, weights, vertex_capsule, bones):
        a.setflags(write=False)
    return _RightGeometry(verts, faces, normals, joints, weights, vertex_capsule, bones)


_MIRROR: Final = np.diag([1.0, -1.0, 1.0, 1.0])


@dataclass(frozen=True, eq=False)
class HandMesh:
    """A closed, skinned triangle mesh of one hand, in its bind pose and hand frame.

    Build it with :meth:`from_model` (cached per hand size); all arrays are read-only.

    Attributes
    ----------
    hand : HandModel
        The hand it was made from (its side decides the mirror and the bone names).
    vertices : (n, 3) float64
        Bind-pose positions in the hand frame (metres; wrist at the origin, +x distal).
    faces : (m, 3) int64
        Triangles, counter-clockwise seen from outside.
    normals : (n, 3) float64
        Unit outward vertex normals at the bind pose (the SDF gradient).
    bones : tuple of 16 str
        VRM 1.0 humanoid names (:func:`bone_names`), parents before children.
    parents : tuple of 16 int
        :data:`BONE_PARENTS`: index of each bone's parent, -1 for the hand.
    bind_matrices : (16, 4, 4) float64
        Each bone's frame in the hand frame at :data:`BIND_POSTURE` (bone -> hand);
        glTF's inverse bind matrices are their inverses.
    joints : (n, 4) int64
        Bone indices of each vertex's influences, largest weight first.
    weights : (n, 4) float64
        The influences' weights, non-negative, summing to 1 per vertex.
    vertex_capsule : (n,) int64
        Index in :data:`CAPSULE_NAMES` of the capsule nearest each vertex at the bind pose
        (which part of the hand a vertex shows: to colour a touching phalanx).
    """

    hand: HandModel
    vertices: FloatArray
    faces: IndexArray
    normals: FloatArray
    bones: tuple[str, ...]
    parents: tuple[int, ...]
    bind_matrices: FloatArray
    joints: IndexArray
    weights: FloatArray
    vertex_capsule: IndexArray

    @classmethod
    def from_model(cls, hand: HandModel) -> HandMesh:
        """Mesh and rig ``hand`` (about 0.4 s of CPU the first time for a size, then cached).

        A left hand is the right hand's mesh mirrored in the x-z plane (faces re-wound to
        stay outward), with the bone frames conjugated by the mirror, as in
        :func:`~handhold.hand.segment_frames`.
        """
        g = _right_geometry(hand.hand_length_m, hand.hand_breadth_m)
        verts, faces, normals, bind = g.vertices, g.faces, g.normals, g.bind_bones
        if hand.mirror:
            verts = verts * (1.0, -1.0, 1.0)
            normals = normals * (1.0, -1.0, 1.0)
            faces = np.ascontiguousarray(faces[:, ::-1])
            bind = _MIRROR @ bind @ _MIRROR
            for a in (verts, normals, faces, bind):
                a.setflags(write=False)
        return cls(
            hand=hand,
            vertices=verts,
            faces=faces,
            normals=normals,
            bones=bone_names(hand.side),
            parents=BONE_PARENTS,
            bind_matrices=bind,
            joints=g.joints,
            weights=g.weights,
            vertex_capsule=g.vertex_capsule,
        )

    # ----------------------------------------------------------------- posing

    def bone_matrices(
        self, posture: Posture, wrist_in_world: npt.ArrayLike | None = None
    ) -> FloatArray:
        """(16, 4, 4) each bone's frame in the world for ``posture`` (bone -> world).

        Raises
        ------
        ValueError
            If ``wrist_in_world`` is not a finite 4 x 4 rigid transform.
        """
        wrist = _check_wrist(wrist_in_world)
        frames = segment_frames(self.hand, posture, wrist)
        out = np.empty((16, 4, 4))
        out[0] = wrist
        out[1:] = frames.reshape(15, 4, 4)
        return out

    def local_matrices(self, posture: Posture) -> FloatArray:
        """(16, 4, 4) each bone's frame relative to its parent (the hand's: to the wrist),
        i.e. the node transforms of a glTF or any scene-graph rig for ``posture``."""
        world = self.bone_matrices(posture)
        out = world.copy()
        for b, p in enumerate(self.parents):
            if p >= 0:
                out[b] = np.linalg.inv(world[p]) @ world[b]
        return out

    def skin_matrices(
        self, posture: Posture, wrist_in_world: npt.ArrayLike | None = None
    ) -> FloatArray:
        """(16, 4, 4) ``bone_matrices @ inv(bind_matrices)``: bind-pose hand frame -> world."""
        return np.asarray(
            self.bone_matrices(posture, wrist_in_world) @ np.linalg.inv(self.bind_matrices)
        )

    def pose(self, posture: Posture, wrist_in_world: npt.ArrayLike | None = None) -> FloatArray:
        """The vertices bent into ``posture`` by linear blend skinning, in the world.

        Parameters
        ----------
        posture
            The joint angles (as the grasp search returns them).
        wrist_in_world
            (4, 4) rigid pose of the hand frame, e.g. ``GraspResult.wrist_in_object``;
            identity when None.

        Returns
        -------
        (n, 3) float64
            ``sum_i weights[:, i] * (skin[joints[:, i]] @ vertex)``; the faces are
            :attr:`faces`.

        Raises
        ------
        ValueError
            If ``wrist_in_world`` is not a finite 4 x 4 rigid transform.
        """
        skin = self.skin_matrices(posture, wrist_in_world)
        blended = np.einsum("vi,vijk->vjk", self.weights, skin[self.joints])  # (n, 4, 4)
        out = np.einsum("vjk,vk->vj", blended[:, :3, :3], self.vertices) + blended[:, :3, 3]
        return np.asarray(out, dtype=np.float64)

    def capsule_gap(
        self, posture: Posture, wrist_in_world: npt.ArrayLike | None = None
    ) -> FloatArray:
        """How closely the skin follows the capsules the grasp search uses.

        Returns
        -------
        (n,) float64
            Signed distance (m) of each posed vertex (:meth:`pose`) to the union of the
            posed capsules of the bones that move it (weight > 5 %): its own part of the
            hand, not a finger it touches. 0 on a capsule's surface, < 0 inside.
        """
        verts = self.pose(posture, wrist_in_world)
        caps = forward_kinematics(self.hand, posture, wrist_in_world)
        d = np.empty((len(verts), len(caps)))
        for c, (_, a, b, r) in enumerate(caps):
            ab = b - a
            t = np.clip(((verts - a) @ ab) / (ab @ ab), 0.0, 1.0)
            d[:, c] = np.linalg.norm(verts - a - t[:, None] * ab, axis=1) - r
        moves = np.zeros((len(verts), len(self.bones)), dtype=bool)
        moves[np.arange(len(verts))[:, None], self.joints] = self.weights > 0.05
        return np.asarray(np.where(moves[:, _CAPSULE_BONE], d, np.inf).min(axis=1))

    def weight_matrix(self) -> FloatArray:
        """(n, 16) dense weights: column b is bone b's weight on every vertex."""
        w = np.zeros((len(self.vertices), len(self.bones)))
        np.add.at(w, (np.arange(len(self.vertices))[:, None], self.joints), self.weights)
        return w

    def dominant_bone(self) -> IndexArray:
        """(n,) the bone with the largest weight on each vertex."""
        return np.asarray(self.joints[:, 0], dtype=np.int64)
