"""A glTF/VRM humanoid's animation read back as Handhold body poses, by VRM bone names.

:func:`read_humanoid_motion` opens a glTF 2.0 file (``.glb`` or ``.gltf`` with embedded
buffers), finds the skin whose joints carry VRM 1.0 humanoid names (``hips``, ``spine``,
``leftUpperArm`` ... as :data:`~handhold.human.body.BODY_JOINTS`), samples the file's
animation at its key times and turns every bone's motion into the pose rotation of the
Handhold joint of the same name. So a humanoid made elsewhere drives the same skeleton, and
a run exported by :func:`handhold.export.gltf.export_run` comes back as the poses it was
made from.

How a bone's motion becomes a pose rotation: the skin's inverse bind matrices give each
bone's rest (bind) frame, which VRM requires to be a T-pose; the animation gives its frame
at time t. ``D_j = R_t(j) R_bind(j)^T`` is how bone ``j`` has turned from the T-pose, in
the humanoid's root frame, whatever the axes its author gave the bone; Handhold's pose
rotation is then ``D_parent^T D_j`` (its joint frames are the body's axes at the T-pose),
and the hips' place is the hips bone's position in the root frame. A VRM bone the file
lacks (``upperChest``, the eyes, the toes are optional in VRM) keeps its parent's motion
(identity rotation).

Not read: the finger bones (Handhold's hands move by the hand model's 20 angles, see
:class:`~handhold.hand.Posture`) and morph targets.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from handhold._typing import FloatArray
from handhold.human.body import BODY_JOINTS, BODY_PARENTS

__all__ = ["HumanoidMotion", "read_humanoid_motion"]

_COMPONENTS: Final = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}


@dataclass(frozen=True, eq=False)
class HumanoidMotion:
    """Body poses sampled from a humanoid's animation.

    Attributes
    ----------
    times_s : (F,) float64
        The animation's key times.
    root : (F, 4, 4) float64
        The humanoid root's world frame (the node above ``hips``).
    hips_position : (F, 3) float64
        The hips joint in the root frame (:attr:`~handhold.human.body.Pose.hips_position`).
    rotations : (F, J, 3, 3) float64
        Pose rotations in :data:`~handhold.human.body.BODY_JOINTS` order.
    missing : tuple of str
        VRM body bones the file does not have.
    """

    times_s: FloatArray
    root: FloatArray
    hips_position: FloatArray
    rotations: FloatArray
    missing: tuple[str, ...]


def _accessor(gltf: Any, blob: bytes, index: int) -> FloatArray:
    acc = gltf.accessors[index]
    if acc.componentType != 5126:
        raise ValueError(f"accessor {index}: only float data is read, got type {acc.componentType}")
    view = gltf.bufferViews[acc.bufferView]
    width = _COMPONENTS[acc.type]
    stride = view.byteStride or 4 * width
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    raw = np.frombuffer(
        blob, dtype=np.uint8, count=stride * (acc.count - 1) + 4 * width, offset=start
    )
    rows = np.lib.stride_tricks.as_strided(
        raw, shape=(acc.count, 4 * width), strides=(stride, 1)
    ).copy()
    return np.asarray(rows.view("<f4").reshape(acc.count, width), dtype=np.float64)


def _quat_matrix(q: FloatArray) -> FloatArray:
    from scipy.spatial.transform import Rotation

    return np.asarray(Rotation.from_quat(q).as_matrix(), dtype=np.float64)


def _local_at(node: Any) -> FloatArray:
    m = np.eye(4)
    if node.matrix is not None:
        return np.asarray(node.matrix, dtype=np.float64).reshape(4, 4).T
    if node.rotation is not None:
        m[:3, :3] = _quat_matrix(np.asarray(node.rotation))
    if node.scale is not None:
        m[:3, :3] = m[:3, :3] * np.asarray(node.scale)
    if node.translation is not None:
        m[:3, 3] = node.translation
    return m


def read_humanoid_motion(
    path: str | os.PathLike[str], *, human: str | None = None
) -> HumanoidMotion:
    """Read the animation of the VRM-named humanoid in glTF file ``path`` (module docstring).

    Parameters
    ----------
    human : str, optional
        The humanoid's root node name when the file holds several (a Handhold run: the
        human's name); default: the first skin with a ``hips`` joint.

    Raises
    ------
    ValueError
        If the file is not glTF, holds no skin with VRM bone names, or no animation.
    """
    import pygltflib

    p = Path(path)
    try:
        gltf = pygltflib.GLTF2().load(str(p))
    except Exception as exc:  # pygltflib raises many kinds on a bad file
        raise ValueError(f"{p}: not a glTF file ({exc})") from None
    if gltf is None:
        raise ValueError(f"{p}: not a glTF file")
    blob = gltf.binary_blob() or b""
    nodes = gltf.nodes
    parent = {c: i for i, n in enumerate(nodes) for c in (n.children or [])}
    skin = None
    for s in gltf.skins:
        names = {nodes[j].name: j for j in s.joints}
        hips = names.get("hips")
        if hips is None:
            continue
        if human is None or (hips in parent and nodes[parent[hips]].name == human):
            skin = s
            break
    if skin is None:
        who = f" under a node {human!r}" if human else ""
        raise ValueError(f"{p}: no skin with VRM humanoid bone names (a 'hips' joint){who}")
    if not gltf.animations:
        raise ValueError(f"{p}: the file has no animation")
    joint_of = {nodes[j].name: k for k, j in enumerate(skin.joints)}
    ibm = _accessor(gltf, blob, skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    bind = np.linalg.inv(ibm)
    # Every node's local frame over the key times: its rest TRS, overridden by channels.
    anim = gltf.animations[0]
    times = np.unique(
        np.concatenate([_accessor(gltf, blob, s.input).ravel() for s in anim.samplers])
    )
    f = len(times)
    trs: dict[int, dict[str, FloatArray]] = {}
    for ch in anim.channels:
        sampler = anim.samplers[ch.sampler]
        t = _accessor(gltf, blob, sampler.input).ravel()
        v = _accessor(gltf, blob, sampler.output)
        cols = [np.interp(times, t, v[:, c]) for c in range(v.shape[1])]
        trs.setdefault(ch.target.node, {})[ch.target.path] = np.stack(cols, axis=1)
    local: dict[int, FloatArray] = {}

    def frames_of(i: int) -> FloatArray:
        if i not in local:
            base = np.repeat(_local_at(nodes[i])[None], f, axis=0)
            got = trs.get(i, {})
            if "rotation" in got or "scale" in got:
                q = got.get("rotation")
                r = (
                    _quat_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))
                    if q is not None
                    else None
                )
                if r is not None:
                    base[:, :3, :3] = r * (got["scale"][:, None, :] if "scale" in got else 1.0)
            if "translation" in got:
                base[:, :3, 3] = got["translation"]
            local[i] = base
        return local[i]

    world: dict[int, FloatArray] = {}

    def world_of(i: int) -> FloatArray:
        if i not in world:
            w = frames_of(i)
            world[i] = world_of(parent[i]) @ w if i in parent else w
        return world[i]

    hips_node = skin.joints[joint_of["hips"]]
    root_node = parent.get(hips_node)
    root = world_of(root_node) if root_node is not None else np.repeat(np.eye(4)[None], f, 0)
    root_inv = np.linalg.inv(root)
    turned = np.repeat(np.eye(3)[None, None], f, axis=0).repeat(len(BODY_JOINTS), axis=1)
    missing = []
    hips_position = np.zeros((f, 3))
    for j, name in enumerate(BODY_JOINTS):
        k = joint_of.get(name)
        if k is None:
            missing.append(name)
            p_ = BODY_PARENTS[j]
            if p_ >= 0:
                turned[:, j] = turned[:, p_]
            continue
        in_root = root_inv @ world_of(skin.joints[k])
        turned[:, j] = in_root[:, :3, :3] @ bind[k, :3, :3].T
        if name == "hips":
            hips_position = in_root[:, :3, 3]
    rotations = np.empty_like(turned)
    for j, p_ in enumerate(BODY_PARENTS):
        up = np.eye(3)[None] if p_ < 0 else turned[:, p_]
        rotations[:, j] = np.swapaxes(up, -1, -2) @ turned[:, j]
    return HumanoidMotion(times, root, hips_position, rotations, tuple(missing))
