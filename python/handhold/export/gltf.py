"""A simulation run as one glTF 2.0 binary: skinned humans, the objects, one animation.

:func:`export_run` writes every human of a :class:`~handhold.sim.Simulation` as a node tree
with VRM 1.0 humanoid joint names (``hips``, ``spine`` ... ``leftIndexProximal``) under a
root node named after the human, skinned by its body mesh
(:func:`~handhold.human.mesh.body_mesh`) and two hand meshes
(:class:`~handhold.hand_mesh.HandMesh`, each with its own skin over the same joint nodes);
every smart-object instance as a node with its mesh, its moving parts as child nodes; and
the recorded frames as one named animation whose channels are the nodes' translation and
rotation (linear), with the run's events in the animation's ``extras``
(``{"events": [{"type": "WalkReached", "time_s": 3.2, "human": "bob"}, ...]}``).
Files pass the Khronos glTF validator with no errors and no warnings.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from handhold._typing import FloatArray
from handhold.gltf import GlbBuilder, Material
from handhold.hand import Posture
from handhold.human.body import BODY_JOINTS, Human, Pose

if TYPE_CHECKING:
    from handhold.sim import Simulation

__all__ = ["events_json", "export_run", "human_joint_frames"]

SKIN: Final = Material("skin", (0.87, 0.70, 0.58, 1.0), roughness=0.7)
HANDS: Final = Material("hands", (0.84, 0.66, 0.55, 1.0), roughness=0.7)
OBJECT_COLOURS: Final = ((0.55, 0.62, 0.72, 1.0), (0.75, 0.55, 0.35, 1.0), (0.5, 0.7, 0.5, 1.0))


def human_joint_frames(body: Human, frames: list[tuple[Any, ...]]) -> FloatArray:
    """(F, J + 30, 4, 4) world matrices of every joint, for recorded frame tuples
    ``(root, hips_position, rotations, left_angles, right_angles)``."""
    out = []
    for root, hips, rot, la, ra in frames:
        pose = Pose(np.asarray(hips), np.asarray(rot), Posture(angles=la), Posture(angles=ra))
        out.append(body.joint_matrices(pose, root))
    return np.stack(out)


def _rigid_inv(m: FloatArray) -> FloatArray:
    out = np.zeros_like(m)
    rt = np.swapaxes(m[..., :3, :3], -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rt, m[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def _quats(m: FloatArray) -> FloatArray:
    """(F, 4) x y z w of (F, 3, 3) rotations, signs made continuous along F."""
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(m).as_quat()
    for k in range(1, len(q)):
        if float(q[k] @ q[k - 1]) < 0.0:
            q[k] = -q[k]
    return np.asarray(q, dtype=np.float64)


def events_json(sim: Simulation) -> list[dict[str, Any]]:
    """The run's events as JSON-ready dicts: ``type``, ``time_s`` and their fields."""
    out = []
    for e in sim.events.history:
        d: dict[str, Any] = {"type": type(e).__name__}
        for f in dataclasses.fields(e):
            v = getattr(e, f.name)
            d[f.name] = v if isinstance(v, str | int | float | bool) or v is None else str(v)
        out.append(d)
    return out


def export_run(
    sim: Simulation, path: str | os.PathLike[str], *, name: str = "run", every: int = 1
) -> Path:
    """Write the recorded run of ``sim`` as a GLB (module docstring); ``every`` keeps
    one frame in ``every``. Returns the path.

    Raises
    ------
    ValueError
        If the simulation recorded no frames.
    """
    from handhold.hand_mesh import HandMesh
    from handhold.human.mesh import body_mesh

    frames = sim.frames[::every]
    if not frames:
        raise ValueError("the simulation has no recorded frames: run it with record=True first")
    times = np.array([f.time_s for f in frames]) - frames[0].time_s
    b = GlbBuilder()
    channels: list[tuple[int, str, Any, Any]] = []

    def animate(node: int, local: FloatArray) -> None:
        channels.append((node, "translation", times, local[:, :3, 3]))
        channels.append((node, "rotation", times, _quats(local[:, :3, :3])))

    for hname, human in sim.humans.items():
        body = human.body
        world = human_joint_frames(body, [f.humans[hname] for f in frames])  # (F, J, 4, 4)
        roots = np.stack([f.humans[hname][0] for f in frames])
        parents = body.parents
        names = body.joint_names
        root_node = b.add_node(hname, matrix=roots[0])
        animate(root_node, roots)
        nodes: list[int] = []
        for j, parent in enumerate(parents):
            pw = roots if parent < 0 else world[:, parent]
            local = _rigid_inv(pw) @ world[:, j]
            nodes.append(
                b.add_node(
                    names[j], matrix=local[0], parent=root_node if parent < 0 else nodes[parent]
                )
            )
            animate(nodes[-1], local)
        # Bind pose: the T-pose with open hands at the origin.
        rest = body.joint_matrices(body.rest_pose())
        skin = b.add_skin(f"{hname}.body", nodes, np.linalg.inv(rest))
        bm = body_mesh(body.stature_m)
        mesh = b.add_mesh(
            f"{hname}.body", bm.vertices, bm.faces, SKIN, joints=bm.joints, weights=bm.weights
        )
        b.add_node(f"{hname}.skin", mesh=mesh, skin=skin)
        for side in ("left", "right"):
            hm = HandMesh.from_model(body.hand(side))
            hand_j = BODY_JOINTS.index(f"{side}Hand")
            base = len(BODY_JOINTS) + (0 if side == "left" else 15)
            joint_ids = [hand_j, *range(base, base + 15)]
            bind_world = rest[hand_j] @ hm.bind_matrices
            hskin = b.add_skin(
                f"{hname}.{side}Hand", [nodes[k] for k in joint_ids], np.linalg.inv(bind_world)
            )
            verts = hm.vertices @ rest[hand_j][:3, :3].T + rest[hand_j][:3, 3]
            hmesh = b.add_mesh(
                f"{hname}.{side}Hand", verts, hm.faces, HANDS, joints=hm.joints, weights=hm.weights
            )
            b.add_node(f"{hname}.{side}Hand.skin", mesh=hmesh, skin=hskin)
    for k, inst in enumerate(sim.scene.instances()):
        mats = np.stack([f.objects[inst.name] for f in frames])
        node = b.add_node(inst.name, matrix=mats[0])
        animate(node, mats)
        mesh_data = sim.object_mesh(inst.name)
        if mesh_data is None:
            continue
        verts, faces = mesh_data
        material = Material(
            inst.definition.name, OBJECT_COLOURS[k % len(OBJECT_COLOURS)], roughness=0.5
        )
        owned = np.full(len(faces), -1)
        parts = [n for n in inst.definition.nodes if n.faces]
        for p, part in enumerate(parts):
            for lo, hi in part.faces:
                owned[lo:hi] = p
        rest_faces = faces[owned < 0]
        if len(rest_faces):
            b.add_node(
                f"{inst.name}.mesh",
                parent=node,
                mesh=b.add_mesh(inst.definition.name, verts, rest_faces, material),
            )
        for p, part in enumerate(parts):
            sel = faces[owned == p]
            if not len(sel):
                continue
            part_rest = sim.scene._part_in_object(inst, part.name, None)
            local_verts = (verts - part_rest[:3, 3]) @ part_rest[:3, :3]
            part_local = np.stack(
                [sim.scene._part_in_object(inst, part.name, f.time_s) for f in frames]
            )
            pn = b.add_node(
                f"{inst.name}.{part.name}",
                matrix=part_local[0],
                parent=node,
                mesh=b.add_mesh(f"{inst.definition.name}.{part.name}", local_verts, sel, material),
            )
            animate(pn, part_local)
    b.add_animation(name, channels, extras={"events": events_json(sim)})
    b.extras = {"generator": "handhold simulate", "humans": sorted(sim.humans)}
    return b.write(path)
