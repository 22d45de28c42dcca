"""Pictures of a run, rendered on the CPU: a contact sheet of key frames and an animated GIF.

Each frame poses the humans' skinned meshes (body and hands, linear blend skinning, the
same rig the glTF carries) and the objects, and draws them with
:func:`handhold.render.render_array` from one steady camera that frames the whole run.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from handhold._io import atomic_write_bytes
from handhold._typing import FloatArray
from handhold.human.body import BODY_JOINTS

if TYPE_CHECKING:
    from handhold.human.walk import Footprint
    from handhold.sim import Frame, Simulation

__all__ = ["animated_gif", "contact_sheet", "key_frames", "render_frame"]

SKIN_RGB: Final = (0.87, 0.70, 0.58)
SHIRT_RGB: Final = (0.35, 0.45, 0.65)
TROUSERS_RGB: Final = (0.25, 0.27, 0.32)
OBJECT_RGB: Final = ((0.62, 0.66, 0.72), (0.80, 0.56, 0.36), (0.5, 0.7, 0.5))
FLOOR_RGB: Final = (0.82, 0.82, 0.80)
TABLE_RGB: Final = (0.55, 0.42, 0.30)

_TORSO = {
    "spine",
    "chest",
    "upperChest",
    "leftShoulder",
    "rightShoulder",
    "leftUpperArm",
    "rightUpperArm",
    "leftLowerArm",
    "rightLowerArm",
}
_LEGS = {"hips", "leftUpperLeg", "rightUpperLeg", "leftLowerLeg", "rightLowerLeg"}


def _lbs(
    verts: FloatArray, joints: np.ndarray, weights: FloatArray, skin: FloatArray
) -> FloatArray:
    blended = np.einsum("vi,vijk->vjk", weights, skin[joints])
    out = np.einsum("vjk,vk->vj", blended[:, :3, :3], verts) + blended[:, :3, 3]
    return np.asarray(out, dtype=np.float64)


def _human_parts(sim: Simulation, name: str, frame: Frame) -> list[tuple[Any, Any, Any]]:
    from handhold.export.gltf import human_joint_frames
    from handhold.hand_mesh import HandMesh
    from handhold.human.mesh import body_mesh

    body = sim.humans[name].body
    world = human_joint_frames(body, [frame.humans[name]])[0]
    rest = body.joint_matrices(body.rest_pose())
    skin = world @ np.linalg.inv(rest)
    bm = body_mesh(body.stature_m)
    v = _lbs(bm.vertices, bm.joints, bm.weights, skin)
    dominant = [BODY_JOINTS[j] for j in bm.joints[:, 0]]
    vert_rgb = np.array(
        [SHIRT_RGB if n in _TORSO else TROUSERS_RGB if n in _LEGS else SKIN_RGB for n in dominant]
    )
    face_rgb = vert_rgb[bm.faces].mean(axis=1)
    parts = [(v, bm.faces, face_rgb)]
    for side in ("left", "right"):
        hm = HandMesh.from_model(body.hand(side))
        hand_j = BODY_JOINTS.index(f"{side}Hand")
        base = len(BODY_JOINTS) + (0 if side == "left" else 15)
        ids = [hand_j, *range(base, base + 15)]
        hskin = world[ids] @ np.linalg.inv(rest[hand_j] @ hm.bind_matrices)
        hv = hm.vertices @ rest[hand_j][:3, :3].T + rest[hand_j][:3, 3]
        parts.append(
            (
                _lbs(hv, hm.joints, hm.weights, hskin),
                hm.faces,
                np.tile(SKIN_RGB, (len(hm.faces), 1)),
            )
        )
    return parts


def render_frame(
    sim: Simulation,
    frame: Frame,
    *,
    size: tuple[int, int] = (480, 360),
    view: Any = None,
    frame_points: FloatArray | None = None,
    title: str | None = None,
) -> np.ndarray:
    """(height, width, 3) uint8 picture of one recorded frame."""
    from handhold.render import View, render_array

    parts: list[tuple[Any, Any, Any]] = []
    for name in sim.humans:
        parts += _human_parts(sim, name, frame)
    for k, inst in enumerate(sim.scene.instances()):
        mesh = sim.object_mesh(inst.name)
        if mesh is None:
            continue
        verts, faces = mesh
        m = frame.objects[inst.name]
        # Moving parts at this frame's time.
        out = verts @ m[:3, :3].T + m[:3, 3]
        for node in inst.definition.nodes:
            if not node.faces:
                continue
            moved = sim.scene._part_in_object(inst, node.name, frame.time_s)
            rest = sim.scene._part_in_object(inst, node.name, None)
            delta = m @ moved @ np.linalg.inv(rest)
            for lo, hi in node.faces:
                idx = np.unique(faces[lo:hi])
                out[idx] = verts[idx] @ delta[:3, :3].T + delta[:3, 3]
        parts.append((out, faces, np.tile(OBJECT_RGB[k % 3], (len(faces), 1))))
    for o in sim.obstacles:
        if o.height_m > 0.0:
            parts.append(_table(o))
    pts = np.vstack([p[0] for p in parts]) if frame_points is None else frame_points
    lo, hi = pts.min(axis=0) - 0.4, pts.max(axis=0) + 0.4
    floor = np.array(
        [[lo[0], 0.0, lo[2]], [hi[0], 0.0, lo[2]], [hi[0], 0.0, hi[2]], [lo[0], 0.0, hi[2]]]
    )
    parts.append((floor, np.array([[0, 2, 1], [0, 3, 2]]), np.tile(FLOOR_RGB, (2, 1))))
    offset = 0
    vs, fs, cs = [], [], []
    for v, f, rgb in parts:
        vs.append(v)
        fs.append(np.asarray(f) + offset)
        cs.append(rgb)
        offset += len(v)
    return render_array(
        np.vstack(vs),
        np.vstack(fs),
        face_rgb=np.vstack(cs),
        size=size,
        view=view or View(azimuth_deg=60.0, elevation_deg=15.0),
        frame_points=frame_points,
        title=title,
    )


def _table(o: Footprint) -> tuple[Any, Any, Any]:
    """A table: its boxes (:meth:`Footprint.boxes`, the top and four legs)."""
    import trimesh

    parts = []
    for lo, hi in o.boxes():
        t = np.eye(4)
        t[:3, 3] = (lo + hi) / 2
        parts.append(trimesh.creation.box(extents=hi - lo, transform=t))
    m: Any = trimesh.util.concatenate(parts)
    faces = np.asarray(m.faces)
    return np.asarray(m.vertices), faces, np.tile(np.array(TABLE_RGB), (len(faces), 1))


def _frame_points(sim: Simulation, frame: Frame) -> FloatArray:
    """Points that frame the humans and objects of one frame (a contact sheet tile)."""
    pts = []
    for name, h in frame.humans.items():
        root = h[0][:3, 3]
        s = sim.humans[name].body.stature_m
        pts += [root + np.array([-0.4, 0.0, -0.4]), root + np.array([0.4, s, 0.4])]
    pts += [m[:3, 3] for m in frame.objects.values()]
    return np.array(pts)


def _run_points(sim: Simulation) -> FloatArray:
    """Points that frame every human's path and every object (a steady camera)."""
    pts = []
    for f in sim.frames[:: max(1, len(sim.frames) // 20)]:
        for name, h in f.humans.items():
            root = h[0][:3, 3]
            s = sim.humans[name].body.stature_m
            pts += [root, root + np.array([0.0, s, 0.0])]
        for m in f.objects.values():
            pts.append(m[:3, 3])
    return np.array(pts)


def key_frames(sim: Simulation) -> list[tuple[str, int]]:
    """(label, frame index) of the run's key moments: the start, every WalkReached,
    ReachReached, GraspClosed, Released and AnimFinished, and the end (in time order,
    at most one per event type and time)."""
    times = [("start", sim.frames[0].time_s)]
    seen = set()
    for e in sim.events.history:
        kind = type(e).__name__
        if kind in ("WalkReached", "ReachReached", "GraspClosed", "Released", "AnimFinished"):
            label = {
                "WalkReached": "arrival",
                "ReachReached": "reach",
                "GraspClosed": "grasp",
                "Released": "release",
                "AnimFinished": "animation end",
            }[kind]
            key = (label, round(e.time_s, 3))
            if key not in seen:
                seen.add(key)
                times.append((label, e.time_s))
    times.append(("end", sim.frames[-1].time_s))
    stamps = np.array([f.time_s for f in sim.frames])
    return [(lab, int(np.argmin(np.abs(stamps - t)))) for lab, t in times]


def contact_sheet(
    sim: Simulation,
    path: str | os.PathLike[str],
    *,
    columns: int = 4,
    size: tuple[int, int] = (400, 320),
) -> Path:
    """A PNG grid of :func:`key_frames`, each titled with its moment and time."""
    from PIL import Image

    keys = key_frames(sim)
    pts = _run_points(sim)
    del pts
    tiles = [
        render_frame(
            sim,
            sim.frames[i],
            size=size,
            frame_points=_frame_points(sim, sim.frames[i]),
            title=f"{lab}  t = {sim.frames[i].time_s:.2f} s",
        )
        for lab, i in keys
    ]
    rows = (len(tiles) + columns - 1) // columns
    sheet = np.full((rows * size[1], columns * size[0], 3), 255, dtype=np.uint8)
    for k, t in enumerate(tiles):
        r, c = divmod(k, columns)
        sheet[r * size[1] : (r + 1) * size[1], c * size[0] : (c + 1) * size[0]] = t
    buf = io.BytesIO()
    Image.fromarray(sheet).save(buf, format="PNG")
    return atomic_write_bytes(path, buf.getvalue())


def animated_gif(
    sim: Simulation,
    path: str | os.PathLike[str],
    *,
    fps: float = 10.0,
    size: tuple[int, int] = (360, 270),
) -> Path:
    """An animated GIF of the run at ``fps`` frames a second (looping)."""
    from PIL import Image

    step = max(1, round(1.0 / (fps * sim.clock.step_s)))
    pts = _run_points(sim)
    images = [
        Image.fromarray(render_frame(sim, f, size=size, frame_points=pts))
        for f in sim.frames[::step]
    ]
    buf = io.BytesIO()
    images[0].save(
        buf,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=round(1000 / fps),
        loop=0,
    )
    return atomic_write_bytes(path, buf.getvalue())
