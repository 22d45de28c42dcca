"""Tests of handhold.hand_mesh: a closed 2-manifold surface for every hand, VRM bone names
and hierarchy, skinning weights that are normalised, smooth and stay on their digit, and a
posed mesh that lies on the posed capsules; a left hand is the mirrored right hand."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from handhold.grasp import GraspParams, GraspRegion, grasp
from handhold.hand import PRESETS, HandModel, Posture, forward_kinematics
from handhold.hand_mesh import BIND_POSTURE, CAPSULE_NAMES, HandMesh
from handhold.mesh import Mesh, check_mesh

# Typed out on purpose (VRM 1.0 humanoid, VRMC_vrm humanoid.humanBones), not imported.
RIGHT_BONES = (
    "rightHand",
    "rightThumbMetacarpal",
    "rightThumbProximal",
    "rightThumbDistal",
    "rightIndexProximal",
    "rightIndexIntermediate",
    "rightIndexDistal",
    "rightMiddleProximal",
    "rightMiddleIntermediate",
    "rightMiddleDistal",
    "rightRingProximal",
    "rightRingIntermediate",
    "rightRingDistal",
    "rightLittleProximal",
    "rightLittleIntermediate",
    "rightLittleDistal",
)
PARENTS = (-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14)
DEG = math.pi / 180.0

POWER = Posture.from_angles(
    thumb=(0.4, 0.5, 0.5, 0.6),
    index=(0.05, 1.0, 1.2),
    middle=(0.0, 1.05, 1.25),
    ring=(-0.05, 1.1, 1.3),
    little=(-0.1, 1.15, 1.3),
)


@cache
def _mesh(name: str, side: str = "right") -> HandMesh:
    return HandMesh.from_model(HandModel.preset(name, side=side))  # type: ignore[arg-type]


def _wrist(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    t = np.eye(4)
    t[:3, :3] = q
    t[:3, 3] = rng.uniform(-0.5, 0.5, 3)
    return t


@pytest.mark.parametrize("name", list(PRESETS))
@pytest.mark.parametrize("side", ["right", "left"])
def test_surface_is_closed_manifold_and_outward(name: str, side: str) -> None:
    mesh = _mesh(name, side)
    report = check_mesh(Mesh(mesh.vertices, mesh.faces))
    assert report.problems() == []
    assert report.components == 1 and report.euler == 2  # one sphere-like surface
    assert 10_000 <= len(mesh.faces) <= 30_000
    # Outward: the divergence theorem gives a positive volume.
    v = mesh.vertices[mesh.faces]
    volume = np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0
    assert volume > 0.0
    # The hand's extent is the capsules' (fingertip to wrist end, within 1 mm).
    caps = forward_kinematics(mesh.hand, BIND_POSTURE)
    tip = max(float(c[2][0]) + c[3] for c in caps)
    assert abs(float(mesh.vertices[:, 0].max()) - tip) < 1e-3


def test_bones_are_vrm_names_with_their_hierarchy() -> None:
    right, left = _mesh("p50-male"), _mesh("p50-male", "left")
    assert right.bones == RIGHT_BONES
    assert left.bones == tuple("left" + b[len("right") :] for b in RIGHT_BONES)
    assert right.parents == PARENTS
    # Bind frames: the hand bone is the wrist; each digit bone starts at its joint centre.
    assert np.allclose(right.bind_matrices[0], np.eye(4))
    caps = forward_kinematics(right.hand, BIND_POSTURE)
    for b in range(1, 16):
        start = caps[4 + b][1]
        assert np.allclose(right.bind_matrices[b][:3, 3], start)


@pytest.mark.parametrize("name", ["p5-female", "p95-male"])
def test_weights_are_normalised_smooth_and_stay_on_their_digit(name: str) -> None:
    mesh = _mesh(name)
    w, j = mesh.weights, mesh.joints
    assert w.shape == j.shape == (len(mesh.vertices), 4)
    assert np.all(w >= 0.0) and np.allclose(w.sum(axis=1), 1.0)
    assert np.all(np.diff(w, axis=1) <= 0.0)  # largest first
    dense = mesh.weight_matrix()
    # Smooth across joints: no edge jumps by more than about a third of a bone's weight
    # (a one-hot rig jumps by 1; the depth-based digit radii put the small hand's worst
    # edge at 0.343), and vertices are shared between bones at every joint.
    e = np.vstack([mesh.faces[:, [0, 1]], mesh.faces[:, [1, 2]], mesh.faces[:, [2, 0]]])
    assert np.abs(dense[e[:, 0]] - dense[e[:, 1]]).max() < 0.36
    for b in range(1, 16):
        parent = PARENTS[b]
        shared = (dense[:, b] > 0.2) & (dense[:, parent] > 0.2)
        assert shared.sum() >= 10, mesh.bones[b]
    # A finger's vertices (beyond its base joint) carry no weight of another finger.
    digit_of_bone = np.array([-1, *[d for d in range(5) for _ in range(3)]])
    for d in range(1, 5):
        tips = mesh.vertex_capsule == CAPSULE_NAMES.index(
            ("index", "middle", "ring", "little")[d - 1] + ".distal"
        )
        others = (digit_of_bone >= 0) & (digit_of_bone != d)
        assert dense[tips][:, others].max() == 0.0


def test_bind_pose_and_wrist_are_exact() -> None:
    mesh = _mesh("p50-female")
    assert np.allclose(mesh.pose(BIND_POSTURE), mesh.vertices, atol=1e-12)
    wrist = _wrist(3)
    posed = mesh.pose(POWER)
    moved = mesh.pose(POWER, wrist)
    assert np.allclose(moved, posed @ wrist[:3, :3].T + wrist[:3, 3], atol=1e-12)


@pytest.mark.parametrize("name", list(PRESETS))
def test_posed_mesh_lies_on_the_posed_capsules(name: str) -> None:
    mesh = _mesh(name)
    hand = mesh.hand
    hb = hand.hand_breadth_m
    bar = GraspRegion.from_polyline([[0, 0, -0.1], [0, 0, 0.1]], [0.015, 0.015])
    found = grasp(bar, hand, GraspParams(seed=1))
    assert found.success
    cases = [
        (BIND_POSTURE, None),
        (Posture.relaxed(), _wrist(1)),
        (POWER, _wrist(2)),
        (found.posture, found.wrist_in_object),
    ]
    rest = mesh.capsule_gap(BIND_POSTURE, None)
    # At rest the smooth union only adds material, at most ~4.5 % of the breadth (4 mm).
    assert rest.min() > -2.5e-4 and rest.max() < 0.045 * hb  # -: marching cubes, 0.25 mm
    rigid = mesh.weights[:, 0] > 0.95
    for posture, wrist in cases:
        err = mesh.capsule_gap(posture, wrist)
        # Vertices moved by one bone keep their rest distance to their capsules.
        assert np.abs(err[rigid]).max() < 0.045 * hb
        # Nearly all vertices lie within 3 mm of their part's capsules; the rest are the
        # LBS shrink of bent joints and the stretched thumb web (documented in the module).
        assert np.percentile(np.abs(err), 95) < 0.003
        assert np.percentile(np.abs(err), 99) < 0.0075
        # The worst vertex: the thumb web stretched between a fully wrapped thumb and the
        # palm (linear-blend skinning has no corrective shapes), up to 16 mm on the male
        # hands' bar grasps.
        assert np.abs(err).max() < 0.018


def test_left_hand_is_the_mirrored_right_hand() -> None:
    right, left = _mesh("p50-female"), _mesh("p50-female", "left")
    mirror = np.array([1.0, -1.0, 1.0])
    assert np.array_equal(left.vertices, right.vertices * mirror)
    assert np.array_equal(left.faces, right.faces[:, ::-1])
    assert np.array_equal(left.weights, right.weights)
    assert np.allclose(left.pose(POWER), right.pose(POWER) * mirror, atol=1e-12)
    caps_r = forward_kinematics(right.hand, POWER)
    caps_l = forward_kinematics(left.hand, POWER)
    assert np.allclose(caps_l[10][1], caps_r[10][1] * mirror)
    # Every bone frame is a proper rigid transform for the left hand too.
    for m in left.bone_matrices(POWER, _wrist(4)):
        assert np.isclose(np.linalg.det(m[:3, :3]), 1.0)


def test_local_matrices_rebuild_the_world_frames() -> None:
    mesh = _mesh("p50-male", "left")
    local = mesh.local_matrices(POWER)
    world = mesh.bone_matrices(POWER)
    rebuilt = np.empty_like(local)
    for b, p in enumerate(mesh.parents):
        rebuilt[b] = local[b] if p < 0 else rebuilt[p] @ local[b]
    assert np.allclose(rebuilt, world, atol=1e-12)


def test_cached_per_size_and_bad_wrist_is_refused() -> None:
    a = HandMesh.from_model(HandModel.preset("p50-female"))
    b = HandMesh.from_model(HandModel.preset("p50-female", dip_pip_ratio=0.5))
    assert a.vertices is b.vertices  # same size: the cached geometry
    assert not a.vertices.flags.writeable
    skew = np.eye(4)
    skew[0, 1] = 0.5
    with pytest.raises(ValueError, match="wrist_in_world must be a rigid transform"):
        a.pose(POWER, skew)
    with pytest.raises(ValueError, match="wrist_in_world must be a 4x4 matrix"):
        a.pose(POWER, np.eye(3))
