"""Pictures and glTF files of a grasp: the object, its grasp region, and the posed hand.

The hand's capsules become small triangle meshes, coloured by state (touching green,
outside skin, inside red) so a person sees at once which fingers hold the tube.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import numpy.typing as npt

from handhold.grasp import GraspResult
from handhold.render import BODY_RGB, export_glb, render_png

__all__ = ["grasp_glb", "grasp_png", "hand_mesh"]

SKIN_RGB = np.array([0.93, 0.76, 0.64])
TOUCH_RGB = np.array([0.30, 0.69, 0.31])
INSIDE_RGB = np.array([0.85, 0.15, 0.15])
REGION_RGB = np.array([0.95, 0.55, 0.16])
#: Capsule tessellation: enough to look round at a finger's size in a 1024-px picture.
CAPSULE_COUNT = (10, 12)


def _capsule(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64], r: float):  # type: ignore[no-untyped-def]
    import trimesh

    axis = b - a
    length = float(np.linalg.norm(axis))
    cap = trimesh.creation.capsule(height=max(length, 1e-9), radius=r, count=list(CAPSULE_COUNT))
    # trimesh's capsule runs along +z from 0 to height: rotate +z onto the axis.
    z = np.array([0.0, 0.0, 1.0])
    u = axis / length if length > 0 else z
    transform = trimesh.geometry.align_vectors(z, u)  # type: ignore[no-untyped-call]
    transform[:3, 3] = a
    cap.apply_transform(transform)
    return cap


def hand_mesh(
    result: GraspResult,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """The posed hand as one mesh: vertices (n, 3), faces (m, 3), face colours (m, 3)."""
    verts, faces, colours = [], [], []
    offset = 0
    for s in result.segments:
        cap = _capsule(np.asarray(s.start), np.asarray(s.end), s.radius_m)
        rgb = {"touching": TOUCH_RGB, "inside": INSIDE_RGB}.get(s.state, SKIN_RGB)
        verts.append(np.asarray(cap.vertices))
        faces.append(np.asarray(cap.faces) + offset)
        colours.append(np.tile(rgb, (len(cap.faces), 1)))
        offset += len(cap.vertices)
    return np.vstack(verts), np.vstack(faces).astype(np.int64), np.vstack(colours)


def _scene(
    result: GraspResult,
    vertices: npt.ArrayLike,
    faces: npt.ArrayLike,
    region_faces: npt.ArrayLike | None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    rgb = np.tile(BODY_RGB, (len(f), 1))
    if region_faces is not None:
        rgb[np.asarray(region_faces, dtype=np.int64)] = REGION_RGB
    hv, hf, hc = hand_mesh(result)
    return np.vstack([v, hv]), np.vstack([f, hf + len(v)]), np.vstack([rgb, hc])


def grasp_png(
    path: str | os.PathLike[str],
    result: GraspResult,
    vertices: npt.ArrayLike,
    faces: npt.ArrayLike,
    *,
    region_faces: npt.ArrayLike | None = None,
    title: str | None = None,
) -> Path:
    """Render the object (region faces highlighted) with the posed hand to a PNG."""
    v, f, rgb = _scene(result, vertices, faces, region_faces)
    legend = [
        ("touching segment", TOUCH_RGB),
        ("hand", SKIN_RGB),
        ("grasp region", REGION_RGB),
    ]
    if any(s.state == "inside" for s in result.segments):
        legend.append(("inside (error)", INSIDE_RGB))
    return render_png(path, v, f, face_rgb=rgb, title=title, legend=legend)


def grasp_glb(
    path: str | os.PathLike[str],
    result: GraspResult,
    vertices: npt.ArrayLike,
    faces: npt.ArrayLike,
    *,
    region_faces: npt.ArrayLike | None = None,
) -> Path:
    """Write the object and the posed hand as one GLB, faces coloured as in the PNG."""
    v, f, rgb = _scene(result, vertices, faces, region_faces)
    return export_glb(path, v, f, face_rgb=rgb)
