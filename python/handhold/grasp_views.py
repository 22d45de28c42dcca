"""Pictures and glTF files of a grasp: the object, its grasp region, and the posed hand.

* :func:`grasp_png` draws the skinned hand mesh (:mod:`handhold.hand_mesh`) in the grasp
  posture on the object, from two or three views side by side, each a close-up of the hand
  and the part it holds; phalanges that touch are green, any inside the object red.
  ``capsules=True`` draws the bare capsules of the search instead (a debug view).
* :func:`grasp_glb` writes the object and the skinned hand (glTF 2.0 skin with VRM
  humanoid bone names, posed by its node rotations) so any viewer opens it in the grasp.
* :func:`contact_sheet` puts many grasps in one picture, a grid of objects x hands, so a
  person can judge them all at a glance.
"""

from __future__ import annotations

import io
import math
import os
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from handhold._io import atomic_write_bytes
from handhold._typing import FloatArray, IndexArray
from handhold.grasp import GraspResult
from handhold.hand import HandModel, forward_kinematics
from handhold.hand_mesh import CAPSULE_NAMES, HandMesh
from handhold.render import BACKGROUND_RGB, BODY_RGB, View, render_array

__all__ = [
    "GRASP_VIEWS",
    "SheetCell",
    "contact_sheet",
    "grasp_glb",
    "grasp_png",
    "grasp_scene",
    "posed_hand",
]


SKIN_RGB: Final = np.array([0.93, 0.76, 0.64])
TOUCH_RGB: Final = np.array([0.30, 0.69, 0.31])
INSIDE_RGB: Final = np.array([0.85, 0.15, 0.15])
REGION_RGB: Final = np.array([0.95, 0.55, 0.16])
#: Capsule tessellation (debug view): enough to look round at a finger's size.
CAPSULE_COUNT: Final = (10, 12)

#: The views of :func:`grasp_png`, as directions towards the camera in the HAND frame
#: (x distal, y radial = thumb side, z dorsal = back of the hand), with their labels.
#: "thumb side" looks along the held part, across the fingers' flexion planes, so it
#: shows how far they wrap; "back of the hand" shows which fingers take part; "fingertips"
#: looks back at the palm from beyond the fingertips and shows the thumb's opposition.
GRASP_VIEWS: Final[tuple[tuple[str, tuple[float, float, float]], ...]] = (
    ("thumb side", (0.25, 1.0, 0.35)),
    ("back of the hand", (0.35, -0.2, 1.0)),
    ("fingertips", (1.0, 0.3, -0.45)),
)
_VIEW_NAMES: Final = tuple(name for name, _ in GRASP_VIEWS)
#: A hand whose capsules are farther than this from a result's is not the result's hand.
_SAME_HAND_TOLERANCE_M: Final = 1e-6
#: The palm and thenar show contact only on faces within this angle of the palm's normal.
_PALMAR_CONE_DEG: Final = 60.0
#: Frame the hand and the held part closer than this many hand lengths from the wrist.
_FRAME_RADIUS_HAND_LENGTHS: Final = 0.75
#: Image up is the world's +Y unless the view looks within this angle of it (then distal).
_UP_CONE_DEG: Final = 20.0
_PANEL_SIZE: Final = (640, 560)
_SHEET_CELL_SIZE: Final = (420, 360)
_TITLE_PX: Final = 22.0
_LABEL_PX: Final = 15.0
_DPI: Final = 100.0


# --------------------------------------------------------------------------------------
# The posed hand
# --------------------------------------------------------------------------------------


def _capsule(a: FloatArray, b: FloatArray, r: float) -> Any:
    import trimesh

    axis = b - a
    length = float(np.linalg.norm(axis))
    cap = trimesh.creation.capsule(height=max(length, 1e-9), radius=r, count=list(CAPSULE_COUNT))
    # trimesh's capsule lies along z (centred on the origin in trimesh >= 4, from 0 to
    # height before): centre it, then rotate +z onto the axis and move it to the midpoint.
    lo, hi = cap.bounds[:, 2]
    cap.apply_translation([0.0, 0.0, -(lo + hi) / 2.0])
    z = np.array([0.0, 0.0, 1.0])
    u = axis / length if length > 0 else z
    transform = trimesh.geometry.align_vectors(z, u)  # type: ignore[no-untyped-call]
    transform[:3, 3] = (a + b) / 2.0
    cap.apply_transform(transform)
    return cap


def _state_rgb(state: str) -> FloatArray:
    return {"touching": TOUCH_RGB, "inside": INSIDE_RGB}.get(state, SKIN_RGB)


def _capsule_states(result: GraspResult) -> list[str]:
    """State of each capsule in :data:`CAPSULE_NAMES` order ("outside" if not reported)."""
    by_name = {s.name: s.state for s in result.segments}
    return [by_name.get(name, "outside") for name in CAPSULE_NAMES]


def _vertex_rgb(mesh: HandMesh, result: GraspResult) -> FloatArray:
    """(n, 3) colour of each hand-mesh vertex from its capsule's state.

    A touching or inside phalanx colours its whole part of the mesh. The palm and the
    thenar (thumb metacarpal) are large: only their palmar surface (bind normal within
    :data:`_PALMAR_CONE_DEG` of -z, where an object can meet them) takes the colour.
    """
    states = _capsule_states(result)
    capsule_rgb = np.array([_state_rgb(s) for s in states])
    rgb = capsule_rgb[mesh.vertex_capsule]
    broad = mesh.vertex_capsule <= CAPSULE_NAMES.index("thumb.metacarpal")
    dorsal = mesh.normals[:, 2] > -math.cos(math.radians(_PALMAR_CONE_DEG))
    rgb[broad & dorsal] = SKIN_RGB
    return rgb


def _check_same_hand(result: GraspResult, hand: HandModel) -> None:
    """ValueError unless ``hand`` in the result's posture puts its capsules where the
    search put them (a grasp found for another hand size or side)."""
    caps = forward_kinematics(hand, result.posture, result.wrist_in_object)
    by_name = {s.name: s for s in result.segments}
    for name, a, b, _ in caps:
        s = by_name.get(name)
        if s is None:
            continue
        off = max(float(np.linalg.norm(a - s.start)), float(np.linalg.norm(b - s.end)))
        if off > _SAME_HAND_TOLERANCE_M:
            raise ValueError(
                f"the hand ({hand.side}, {hand.hand_length_m * 1e3:.0f} x "
                f"{hand.hand_breadth_m * 1e3:.0f} mm) is not the one this grasp was found "
                f"for: its {name} is {off * 1e3:.1f} mm from the result's; pass the grasp's hand"
            )


def posed_hand(
    result: GraspResult, hand: HandModel | None = None, *, capsules: bool = False
) -> tuple[FloatArray, IndexArray, FloatArray]:
    """The hand of ``result`` as one coloured triangle mesh in object space.

    Parameters
    ----------
    result
        A grasp (its posture, wrist pose and segment states).
    hand
        The hand that made it; required unless ``capsules``.
    capsules
        Draw the search's capsules (a debug view) instead of the skinned hand mesh.

    Returns
    -------
    vertices : (n, 3) float64
    faces : (m, 3) int64
    face_rgb : (m, 3) float64
        Skin colour, or green where the part's capsule touches and red where it is
        inside (a mesh face takes the state of the capsule nearest its first vertex).

    Raises
    ------
    ValueError
        If ``hand`` is missing for the mesh view.
    """
    if capsules:
        parts_v, parts_f, parts_rgb = [], [], []
        offset = 0
        for s in result.segments:
            cap = _capsule(np.asarray(s.start), np.asarray(s.end), s.radius_m)
            parts_v.append(np.asarray(cap.vertices))
            parts_f.append(np.asarray(cap.faces) + offset)
            parts_rgb.append(np.tile(_state_rgb(s.state), (len(cap.faces), 1)))
            offset += len(cap.vertices)
        return np.vstack(parts_v), np.vstack(parts_f).astype(np.int64), np.vstack(parts_rgb)
    if hand is None:
        raise ValueError("the hand mesh needs the HandModel of the grasp: pass hand=")
    _check_same_hand(result, hand)
    mesh = HandMesh.from_model(hand)
    verts = mesh.pose(result.posture, result.wrist_in_object)
    rgb = _vertex_rgb(mesh, result)[mesh.faces[:, 0]]
    return verts, np.asarray(mesh.faces, dtype=np.int64), rgb


def grasp_scene(
    result: GraspResult,
    vertices: npt.ArrayLike,
    faces: npt.ArrayLike,
    *,
    hand: HandModel | None = None,
    region_faces: npt.ArrayLike | None = None,
    capsules: bool = False,
) -> tuple[FloatArray, IndexArray, FloatArray, int]:
    """The object (region faces orange) and the posed hand as one coloured mesh.

    Returns
    -------
    vertices (n, 3), faces (m, 3), face_rgb (m, 3), and the index of the first hand
    vertex (the object's vertices come first).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    rgb = np.tile(BODY_RGB, (len(f), 1))
    if region_faces is not None:
        rgb[np.asarray(region_faces, dtype=np.int64)] = REGION_RGB
    hv, hf, hc = posed_hand(result, hand, capsules=capsules)
    return np.vstack([v, hv]), np.vstack([f, hf + len(v)]), np.vstack([rgb, hc]), len(v)


# --------------------------------------------------------------------------------------
# Cameras aimed at the grasp
# --------------------------------------------------------------------------------------


def _camera_rotation(back: FloatArray, hint_up: FloatArray) -> FloatArray:
    """Rows (right, up, back): world -> a frame where the camera looks down -z."""
    back = back / np.linalg.norm(back)
    world_up = np.array([0.0, 1.0, 0.0])
    up = world_up if abs(float(back @ world_up)) < math.cos(math.radians(_UP_CONE_DEG)) else hint_up
    right = np.cross(up, back)
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(back, right), back])


def _focus_points(
    scene_vertices: FloatArray,
    scene_faces: IndexArray,
    first_hand_vertex: int,
    region_faces: npt.ArrayLike | None,
    reach_m: float,
) -> FloatArray:
    """The hand's vertices and the region's vertices within ``reach_m`` of the hand."""
    hand = scene_vertices[first_hand_vertex:]
    if region_faces is None:
        return hand
    idx = np.unique(scene_faces[np.asarray(region_faces, dtype=np.int64)])
    region = scene_vertices[idx]
    centre = hand.mean(axis=0)
    near = region[np.linalg.norm(region - centre, axis=1) < reach_m]
    return np.vstack([hand, near]) if len(near) else hand


def _panels(
    result: GraspResult,
    vertices: npt.ArrayLike,
    faces: npt.ArrayLike,
    *,
    hand: HandModel | None,
    region_faces: npt.ArrayLike | None,
    capsules: bool,
    views: Sequence[str],
    size: tuple[int, int],
) -> list[npt.NDArray[np.uint8]]:
    sv, sf, rgb, first = grasp_scene(
        result, vertices, faces, hand=hand, region_faces=region_faces, capsules=capsules
    )
    length = hand.hand_length_m if hand is not None else _capsule_hand_length(result)
    focus = _focus_points(sv, sf, first, region_faces, _FRAME_RADIUS_HAND_LENGTHS * length)
    wrist = np.asarray(result.wrist_in_object)
    mirror = np.diag([1.0, -1.0 if hand is not None and hand.mirror else 1.0, 1.0])
    known = dict(GRASP_VIEWS)
    out = []
    for name in views:
        if name not in known:
            raise ValueError(f"unknown view {name!r}; choose from {', '.join(known)}")
        back = wrist[:3, :3] @ mirror @ np.asarray(known[name])
        rot = _camera_rotation(back, wrist[:3, 0])
        out.append(
            render_array(
                sv @ rot.T,
                sf,
                face_rgb=rgb,
                size=size,
                view=View(azimuth_deg=0.0, elevation_deg=0.0),
                frame_points=focus @ rot.T,
            )
        )
    return out


def _capsule_hand_length(result: GraspResult) -> float:
    """A hand length for framing when only capsules are known: wrist to farthest tip."""
    wrist = np.asarray(result.wrist_in_object)[:3, 3]
    return max(float(np.linalg.norm(np.asarray(s.end) - wrist)) for s in result.segments)


# --------------------------------------------------------------------------------------
# Picture composition (matplotlib's Agg canvas: text as in render.py)
# --------------------------------------------------------------------------------------


def _legend(result: GraspResult, *, region: bool) -> list[tuple[str, FloatArray]]:
    entries = [("touching", TOUCH_RGB), ("hand", SKIN_RGB)]
    if region:
        entries.append(("grasp region", REGION_RGB))
    if any(s.state == "inside" for s in result.segments):
        entries.append(("inside (error)", INSIDE_RGB))
    return entries


def _compose(
    cells: Sequence[Sequence[npt.NDArray[np.uint8]]],
    *,
    title: str | None = None,
    column_labels: Sequence[str] = (),
    row_labels: Sequence[str] = (),
    cell_captions: Sequence[Sequence[tuple[str, FloatArray]]] = (),
    legend: Sequence[tuple[str, FloatArray]] = (),
) -> npt.NDArray[np.uint8]:
    """A grid of equal-size images with a title, column / row labels, a caption under each
    image (text, colour) and a legend strip, as one RGB array."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    n_rows, n_cols = len(cells), max(len(r) for r in cells)
    ch, cw = cells[0][0].shape[:2]
    pt = 72.0 / _DPI
    top = (int(2.2 * _TITLE_PX) if title else 0) + (int(2.0 * _LABEL_PX) if column_labels else 0)
    left = int(9.0 * _LABEL_PX) if row_labels else 0
    caption_h = int(2.0 * _LABEL_PX) if cell_captions else 0
    bottom = int(2.6 * _LABEL_PX) if legend else 0
    width = left + n_cols * cw
    height = top + n_rows * (ch + caption_h) + bottom
    canvas_rgb = np.empty((height, width, 3), dtype=np.uint8)
    canvas_rgb[:] = np.rint(BACKGROUND_RGB * 255).astype(np.uint8)
    for i, row in enumerate(cells):
        for j, img in enumerate(row):
            y0 = top + i * (ch + caption_h)
            canvas_rgb[y0 : y0 + ch, left + j * cw : left + (j + 1) * cw] = img
    fig = Figure(figsize=(width / _DPI, height / _DPI), dpi=_DPI)
    canvas: Any = FigureCanvasAgg(fig)  # Any: matplotlib's Agg methods are untyped
    fig.figimage(canvas_rgb, xo=0, yo=0, origin="upper")
    dark = (0.15, 0.15, 0.17)

    def text(x_px: float, y_px: float, s: str, px: float, **kw: Any) -> None:
        fig.text(
            x_px / width,
            1.0 - y_px / height,
            s,
            fontsize=px * pt,
            color=kw.pop("color", dark),
            **kw,
        )

    if title:
        text(width / 2, 0.4 * _TITLE_PX, title, _TITLE_PX, ha="center", va="top")
    label_y = top - 1.6 * _LABEL_PX
    for j, label in enumerate(column_labels):
        text(left + (j + 0.5) * cw, label_y, label, _LABEL_PX, ha="center", va="top")
    for i, label in enumerate(row_labels):
        y = top + i * (ch + caption_h) + ch / 2
        wrapped = "\n".join(textwrap.wrap(label, 14)) or label
        text(0.5 * _LABEL_PX, y, wrapped, _LABEL_PX, ha="left", va="center")
    for i, row_caps in enumerate(cell_captions):
        for j, (caption, rgb) in enumerate(row_caps):
            y = top + i * (ch + caption_h) + ch + 0.2 * _LABEL_PX
            short = textwrap.shorten(caption, width=int(cw / (0.55 * _LABEL_PX)), placeholder="…")
            text(
                left + (j + 0.5) * cw,
                y,
                short,
                _LABEL_PX * 0.9,
                ha="center",
                va="top",
                color=tuple(rgb),
            )
    if legend:
        handles = [
            Patch(facecolor=tuple(rgb), edgecolor=(0.3, 0.3, 0.3), linewidth=0.6, label=label)
            for label, rgb in legend
        ]
        fig.legend(
            handles=handles,
            loc="lower center",
            ncol=len(handles),
            fontsize=_LABEL_PX * pt,
            frameon=False,
            bbox_to_anchor=(0.5, 0.0),
        )
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    return np.ascontiguousarray(rgba[:height, :width, :3])


def _write_png(path: str | os.PathLike[str], pixels: npt.NDArray[np.uint8]) -> Path:
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(pixels, mode="RGB").save(buffer, format="PNG")
    written: Path = atomic_write_bytes(path, buffer.getvalue())
    return written


# --------------------------------------------------------------------------------------
# Public pictures
# --------------------------------------------------------------------------------------


def grasp_png(
    path: str | os.PathLike[str],
    result: GraspResult,
    vertices: npt.ArrayLike,
    faces: npt.ArrayLike,
    *,
    hand: HandModel | None = None,
    region_faces: npt.ArrayLike | None = None,
    title: str | None = None,
    capsules: bool = False,
    views: Sequence[str] = _VIEW_NAMES,
    panel_size: tuple[int, int] = _PANEL_SIZE,
) -> Path:
    """Picture of a grasp: the posed hand mesh on the object, from several views.

    Each view is a close-up of the hand and the part of the region within
    0.75 hand lengths of it (the rest of the object is drawn where it falls in the
    picture), seen from a direction fixed to the hand (:data:`GRASP_VIEWS`) with the
    world's +Y up where possible. Touching phalanges are green, inside ones red.

    Parameters
    ----------
    path
        Destination PNG (its folder must exist); written atomically.
    result
        The grasp.
    vertices, faces
        The object's mesh: (n, 3) float64 metres, (m, 3) int.
    hand
        The grasp's hand (required for the hand mesh; optional with ``capsules``).
    region_faces
        Face indices of the grasp region, drawn orange.
    title
        Text above the views.
    capsules
        Draw the search's capsules instead of the skinned mesh (debug view).
    views
        Names from :data:`GRASP_VIEWS`, left to right.
    panel_size
        (width, height) of each view in pixels.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    ValueError
        If ``hand`` is missing for the mesh view, a view name is unknown, or an array has
        the wrong shape.
    """
    panels = _panels(
        result,
        vertices,
        faces,
        hand=hand,
        region_faces=region_faces,
        capsules=capsules,
        views=views,
        size=panel_size,
    )
    pixels = _compose(
        [panels],
        title=title,
        column_labels=list(views),
        legend=_legend(result, region=region_faces is not None),
    )
    return _write_png(path, pixels)


@dataclass(frozen=True, eq=False)
class SheetCell:
    """One grasp of a :func:`contact_sheet`.

    Attributes
    ----------
    row, column
        Labels of the cell's row (e.g. the object) and column (e.g. the hand); cells with
        the same labels share a row / column, in order of first appearance.
    vertices, faces
        The object's mesh, (n, 3) float64 metres and (m, 3) int.
    result
        The grasp.
    hand
        The hand that made it.
    region_faces
        Face indices of the grasp region (orange), or None.
    caption
        Text under the picture; None: "grasped" or the failure reason.
    """

    row: str
    column: str
    vertices: npt.ArrayLike
    faces: npt.ArrayLike
    result: GraspResult
    hand: HandModel
    region_faces: npt.ArrayLike | None = None
    caption: str | None = None


def contact_sheet(
    cells: Sequence[SheetCell],
    path: str | os.PathLike[str],
    *,
    title: str | None = None,
    view: str = GRASP_VIEWS[0][0],
    cell_size: tuple[int, int] = _SHEET_CELL_SIZE,
    capsules: bool = False,
) -> Path:
    """One PNG of many grasps in a grid, rows x columns (e.g. objects x hands).

    Each cell is one close-up view (as in :func:`grasp_png`) with a caption: "grasped" in
    green or the failure reason in red (or the cell's own caption). Empty grid positions
    stay blank.

    Parameters
    ----------
    cells
        The grasps; their ``row`` / ``column`` labels place them.
    path
        Destination PNG (its folder must exist); written atomically.
    title
        Text above the grid.
    view
        One of :data:`GRASP_VIEWS`.
    cell_size
        (width, height) of each picture in pixels.
    capsules
        Draw capsules instead of the hand mesh.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    ValueError
        If ``cells`` is empty, two cells share a position, or a view name is unknown.

    Examples
    --------
    >>> from handhold.grasp import GraspRegion, grasp
    >>> import trimesh, tempfile, pathlib
    >>> bar = trimesh.creation.cylinder(radius=0.015, height=0.2)
    >>> region = GraspRegion.from_polyline([[0, 0, -0.1], [0, 0, 0.1]], [0.015, 0.015])
    >>> hands = {n: HandModel.preset(n) for n in ("p5-female", "p95-male")}
    >>> sheet = [SheetCell(row="bar", column=n, vertices=bar.vertices, faces=bar.faces,
    ...                    result=grasp(region, h), hand=h) for n, h in hands.items()]
    >>> out = contact_sheet(sheet, pathlib.Path(tempfile.mkdtemp()) / "sheet.png")
    >>> out.read_bytes()[:4]
    b'\\x89PNG'
    """
    if not cells:
        raise ValueError("contact_sheet needs at least one cell")
    rows = list(dict.fromkeys(c.row for c in cells))
    cols = list(dict.fromkeys(c.column for c in cells))
    grid: dict[tuple[int, int], SheetCell] = {}
    for cell in cells:
        key = (rows.index(cell.row), cols.index(cell.column))
        if key in grid:
            raise ValueError(f"two cells at row {cell.row!r}, column {cell.column!r}")
        grid[key] = cell
    blank = np.empty((cell_size[1], cell_size[0], 3), dtype=np.uint8)
    blank[:] = np.rint(BACKGROUND_RGB * 255).astype(np.uint8)
    images: list[list[npt.NDArray[np.uint8]]] = []
    captions: list[list[tuple[str, FloatArray]]] = []
    for i in range(len(rows)):
        images.append([])
        captions.append([])
        for j in range(len(cols)):
            c = grid.get((i, j))
            if c is None:
                images[i].append(blank)
                captions[i].append(("", BODY_RGB))
                continue
            images[i].extend(
                _panels(
                    c.result,
                    c.vertices,
                    c.faces,
                    hand=c.hand,
                    region_faces=c.region_faces,
                    capsules=capsules,
                    views=(view,),
                    size=cell_size,
                )
            )
            ok = c.result.success
            text = c.caption or ("grasped" if ok else f"no grasp: {c.result.reason}")
            captions[i].append((text, np.array([0.1, 0.45, 0.15]) if ok else INSIDE_RGB))
    legend = [("touching", TOUCH_RGB), ("hand", SKIN_RGB), ("grasp region", REGION_RGB)]
    pixels = _compose(
        images,
        title=title,
        column_labels=cols,
        row_labels=rows,
        cell_captions=captions,
        legend=legend,
    )
    return _write_png(path, pixels)


# --------------------------------------------------------------------------------------
# GLB
# --------------------------------------------------------------------------------------


def grasp_glb(
    path: str | os.PathLike[str],
    result: GraspResult,
    vertices: npt.ArrayLike,
    faces: npt.ArrayLike,
    *,
    hand: HandModel | None = None,
    region_faces: npt.ArrayLike | None = None,
    capsules: bool = False,
) -> Path:
    """Write the object and the hand in its grasp as one GLB.

    The object is node ``object`` (flat per-face colours, the region orange). The hand is
    the skinned :class:`~handhold.hand_mesh.HandMesh`: node ``hand`` holds the mesh
    (``JOINTS_0``, ``WEIGHTS_0``, ``COLOR_0`` green on touching phalanges) and skin ``hand``;
    the joints are nodes named after the VRM 1.0 humanoid bones (``rightHand`` at the
    wrist pose, then ``rightThumbMetacarpal`` ...), whose rotations are the grasp posture,
    so a viewer opens it posed and can re-pose it. ``capsules=True`` writes the search's
    capsules as plain triangles instead (a debug view, through
    :func:`handhold.render.export_glb`).

    Parameters
    ----------
    path
        Destination ``.glb`` (its folder must exist); written atomically.
    result
        The grasp.
    vertices, faces
        The object's mesh, (n, 3) float64 metres and (m, 3) int.
    hand
        The grasp's hand (required unless ``capsules``).
    region_faces
        Face indices of the grasp region, drawn orange.
    capsules
        Write capsules instead of the skinned mesh.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    ValueError
        If ``hand`` is missing for the skinned hand or an array has the wrong shape.
    """
    if capsules:
        from handhold.render import export_glb

        sv, sf, rgb, _ = grasp_scene(
            result, vertices, faces, hand=hand, region_faces=region_faces, capsules=True
        )
        return export_glb(path, sv, sf, face_rgb=rgb)
    if hand is None:
        raise ValueError("the skinned hand needs the HandModel of the grasp: pass hand=")
    _check_same_hand(result, hand)
    from handhold.gltf import GlbBuilder, Material

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    face_rgb = np.tile(BODY_RGB, (len(f), 1))
    if region_faces is not None:
        face_rgb[np.asarray(region_faces, dtype=np.int64)] = REGION_RGB
    glb = GlbBuilder()
    # Every face its own three vertices: flat colours and normals in any viewer.
    obj = glb.add_mesh(
        "object",
        v[f].reshape(-1, 3),
        np.arange(3 * len(f)).reshape(-1, 3),
        Material("object", double_sided=True),
        colors_rgb=np.repeat(face_rgb, 3, axis=0),
    )
    glb.add_node("object", mesh=obj)

    mesh = HandMesh.from_model(hand)
    skin_mesh = glb.add_mesh(
        "hand",
        mesh.vertices,
        mesh.faces,
        Material("skin", roughness=0.6),
        normals=mesh.normals,
        colors_rgb=_vertex_rgb(mesh, result),
        joints=mesh.joints,
        weights=mesh.weights,
    )
    local = mesh.local_matrices(result.posture)
    local[0] = np.asarray(result.wrist_in_object) @ local[0]
    nodes: list[int] = []
    for b, name in enumerate(mesh.bones):
        parent = mesh.parents[b]
        nodes.append(
            glb.add_node(name, matrix=local[b], parent=None if parent < 0 else nodes[parent])
        )
    skin = glb.add_skin("hand", nodes, np.linalg.inv(mesh.bind_matrices))
    glb.add_node("hand", mesh=skin_mesh, skin=skin)
    return glb.write(path)
