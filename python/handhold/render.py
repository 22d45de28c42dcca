"""Pictures (PNG) and 3D files (GLB) of a segmented mesh, made on the CPU.

Handhold labels every face of a triangle mesh with the tubular part it belongs to
(or with the body) and gives each tube a skeleton polyline and cross-section loops.
This module turns that result into something a person can look at:

* :func:`part_palette`, :func:`body_palette` and :data:`BODY_RGB` give the colours;
* :func:`render_array` / :func:`render_png` draw a picture without any GPU or OpenGL:
  a numpy z-buffer rasteriser (supersampled for smooth edges) with flat Lambert
  shading, back-face culling and silhouette outlines, then matplotlib's Agg canvas
  for the polylines, the title and the legend;
* :func:`export_glb` writes a glTF 2.0 binary with per-face colours and the polylines
  as line primitives, for any glTF viewer (Blender, three.js, ``gltf-viewer``...).

Conventions: units are metres, +Y is up, right-handed. A face is front-facing when
its vertices run counter-clockwise seen from the camera (outward normals).

Examples
--------
>>> import numpy as np
>>> part_palette(3).shape
(3, 3)
>>> bool(np.all((part_palette(40) >= 0.0) & (part_palette(40) <= 1.0)))
True
"""

from __future__ import annotations

import colorsys
import io
import itertools
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from handhold._typing import FloatArray, IndexArray

try:  # normal case: the package is importable
    from handhold._io import atomic_write_bytes
except ImportError:  # pragma: no cover - handhold not installed/built: load _io.py by path
    import importlib.util
    import sys

    _IO_PATH = Path(__file__).with_name("_io.py")
    _spec = importlib.util.spec_from_file_location("handhold._io", _IO_PATH)
    if _spec is None or _spec.loader is None:
        raise
    _io_module = importlib.util.module_from_spec(_spec)
    sys.modules.setdefault("handhold._io", _io_module)
    _spec.loader.exec_module(_io_module)
    atomic_write_bytes = _io_module.atomic_write_bytes

__all__ = [
    "AMBIENT",
    "BACKGROUND_RGB",
    "BODY_RGB",
    "DIFFUSE",
    "Camera",
    "View",
    "body_palette",
    "export_glb",
    "part_palette",
    "render_array",
    "render_png",
    "resolve_camera",
    "shade_faces",
]

Polyline = tuple[Any, ...]  # (points (k, 3), rgb (3,), closed: bool[, width_px: float])

# --------------------------------------------------------------------------- colours

#: Colour of faces that belong to no part: a light, very slightly warm grey, so any
#: palette colour stands out against it and shading stays readable.
BODY_RGB: FloatArray = np.array([0.80, 0.79, 0.77])

#: Picture background: off-white, so white-ish parts and the image edge stay visible.
BACKGROUND_RGB: FloatArray = np.array([0.965, 0.965, 0.97])

# Tableau 10 (2016 revision) without its grey (grey is the body): a qualitative palette
# designed to be distinct and pleasant, ordered so the first few parts differ most.
_BASE_PALETTE_HEX = (
    "#f28e2b",  # orange
    "#4e79a7",  # blue
    "#59a14f",  # green
    "#e15759",  # red
    "#b07aa1",  # purple
    "#76b7b2",  # teal
    "#edc948",  # yellow
    "#ff9da7",  # pink
    "#9c755f",  # brown
)

# After each full pass through the base palette the lightness (HLS) is shifted, darker
# and lighter in turn, and the hues are taken in another order (a stride coprime with
# the palette's length), so colours stay distinct for a few dozen parts and part i never
# repeats the hue of part i - 9 or of its neighbours.
_PALETTE_PASS_STRIDE = 4
_PALETTE_LIGHTNESS_SHIFTS = (0.0, -0.16, 0.12, -0.28, 0.22)
# ...and past those, the hue is also rotated a little per extra pass (fraction of a turn).
_PALETTE_HUE_STEP = 0.04
# Lightness is clamped here so no colour collapses to black or white.
_PALETTE_LIGHTNESS_RANGE = (0.18, 0.88)


def _hex_to_rgb(code: str) -> tuple[float, float, float]:
    value = int(code.lstrip("#"), 16)
    return ((value >> 16) / 255.0, ((value >> 8) & 0xFF) / 255.0, (value & 0xFF) / 255.0)


def part_palette(n: int) -> FloatArray:
    """Return ``n`` distinct, deterministic colours for parts.

    The first nine are the Tableau 10 colours (without grey, which is reserved for the
    body, see :data:`BODY_RGB`); later ones take the same hues in another order with
    shifted lightness (and, after five passes, slightly rotated hue), so neighbours and
    parts nine apart differ in hue.

    Parameters
    ----------
    n : int
        Number of colours, ``n >= 0``.

    Returns
    -------
    numpy.ndarray of float64, shape (n, 3)
        RGB in ``[0, 1]``; row ``i`` is the colour of part ``i``.

    Raises
    ------
    ValueError
        If ``n`` is negative or not an integer.

    Examples
    --------
    >>> part_palette(2).round(3).tolist()
    [[0.949, 0.557, 0.169], [0.306, 0.475, 0.655]]
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise ValueError(f"n must be a non-negative integer, got {n!r}")
    if n < 0:
        raise ValueError(f"n must be a non-negative integer, got {n}")
    base = len(_BASE_PALETTE_HEX)
    lo, hi = _PALETTE_LIGHTNESS_RANGE
    out = np.empty((int(n), 3), dtype=np.float64)
    for i in range(int(n)):
        rnd, slot = divmod(i, base)
        slot = (slot + _PALETTE_PASS_STRIDE * rnd) % base
        r, g, b = _hex_to_rgb(_BASE_PALETTE_HEX[slot])
        if rnd == 0:
            out[i] = (r, g, b)
            continue
        hue, light, sat = colorsys.rgb_to_hls(r, g, b)
        shifts = _PALETTE_LIGHTNESS_SHIFTS
        light = min(hi, max(lo, light + shifts[rnd % len(shifts)]))
        hue = (hue + _PALETTE_HUE_STEP * (rnd // len(shifts))) % 1.0
        out[i] = colorsys.hls_to_rgb(hue, light, sat)
    return np.clip(out, 0.0, 1.0)


#: Body parts are tints of the part palette's hues: this lightness and saturation (HLS)
#: keep them pale, so every tube (full colour) stands out against any of them, yet two
#: neighbouring parts differ in hue.
_BODY_TINT_LIGHTNESS = 0.80
_BODY_TINT_SATURATION = 0.45
#: The order body parts take the base hues in: cool and warm in turn, so the parts that
#: touch (found one after another) differ most.
_BODY_HUE_ORDER = (5, 6, 4, 2, 0, 1, 8, 3, 7)
#: Past nine parts the hues repeat, a little darker and lighter in turn.
_BODY_TINT_PASS_SHIFTS = (0.0, -0.08, 0.07)


def body_palette(n: int) -> FloatArray:
    """Return ``n`` pale, distinct colours for the parts of the bodies.

    One body is :data:`BODY_RGB` (grey). Several parts (a body split where it narrows)
    take the hues of :func:`part_palette` (the first nine in another order: teal, yellow,
    purple, green, ..., so the first body parts and the first tubes differ in hue), pale:
    lightness 0.80 (past nine parts 0.72 and 0.87 in turn), saturation 0.45.

    Parameters
    ----------
    n : int
        Number of colours, ``n >= 0``.

    Returns
    -------
    numpy.ndarray of float64, shape (n, 3)

    Examples
    --------
    >>> body_palette(1).tolist() == [BODY_RGB.tolist()]
    True
    >>> b = body_palette(3)
    >>> bool(np.all(b.min(axis=1) > 0.6)) and len({tuple(c) for c in b.round(3)}) == 3
    True
    """
    hues = part_palette(max(n, len(_BASE_PALETTE_HEX)) if isinstance(n, int) and n > 0 else n)
    if n == 1:
        return np.asarray([BODY_RGB], dtype=np.float64)
    base = len(_BASE_PALETTE_HEX)
    out = np.empty((int(n), 3), dtype=np.float64)
    for i in range(int(n)):
        rnd, slot = divmod(i, base)
        r, g, b = hues[_BODY_HUE_ORDER[slot]] if rnd == 0 else hues[i]
        hue, _, _ = colorsys.rgb_to_hls(r, g, b)
        light = _BODY_TINT_LIGHTNESS + _BODY_TINT_PASS_SHIFTS[rnd % len(_BODY_TINT_PASS_SHIFTS)]
        out[i] = colorsys.hls_to_rgb(hue, light, _BODY_TINT_SATURATION)
    return np.clip(out, 0.0, 1.0)


# --------------------------------------------------------------------------- shading

#: Light that reaches every visible face regardless of orientation (fraction of the
#: face colour). Keeps faces seen edge-on from turning black.
AMBIENT = 0.35
#: Lambert (diffuse) weight of the headlight; ``AMBIENT + DIFFUSE == 1`` so a face
#: facing the light is shown in exactly its own colour.
DIFFUSE = 0.65

# The headlight sits at the camera, nudged up and to the left (in camera axes, as
# multiples of the view direction) so faces seen head-on are not all equally lit
# and the shape reads better; it moves with the camera.
_LIGHT_UP = 0.35
_LIGHT_LEFT = 0.12

# --------------------------------------------------------------------------- camera

# Default 3/4 view: turned 35 degrees about +Y from the +Z side and looking 25 degrees
# down, the classic product-shot angle showing front, side and top at once.
_DEFAULT_AZIMUTH_DEG = 35.0
_DEFAULT_ELEVATION_DEG = 25.0
# Vertical field of view: mild perspective, close to a 50 mm-ish lens look.
_DEFAULT_FOV_DEG = 30.0
# Fraction of the image (each side) kept free around the fitted geometry.
_FIT_MARGIN = 0.07
# Extra room above the geometry when a title is drawn (fraction of the height).
_TITLE_MARGIN = 0.07
# Points closer to the camera than this (fraction of the camera distance) are clipped;
# triangles touching that near plane are dropped.
_NEAR_FRACTION = 1e-3


@dataclass(frozen=True)
class View:
    """Where the camera looks from, in terms a person can pick.

    Parameters
    ----------
    azimuth_deg : float
        Rotation of the camera about +Y, in degrees, starting from the +Z side and
        turning towards +X (so ``azimuth_deg=90`` looks from +X towards -X).
    elevation_deg : float
        Angle of the camera above the horizontal plane, in degrees, in ``[-90, 90]``
        (positive looks down on the object).
    fov_deg : float
        Vertical field of view in degrees for a perspective camera, in ``(0, 120]``.
        Ignored when ``orthographic`` is true.
    orthographic : bool
        Parallel projection instead of perspective.
    target : tuple of 3 float or None
        Point looked at, in metres. ``None``: centre of the geometry's bounding box.
    distance : float or None
        Camera distance from ``target`` in metres. ``None``: far enough for the
        geometry's bounding sphere to fit the field of view. Either way the picture is
        then zoomed and panned (in the image plane) so the geometry fills the image.
    fit : bool
        Zoom and pan so the geometry fills the image (with a margin). With
        ``fit=False`` the target is at the image centre and, for a perspective camera,
        the zoom is the true one of ``fov_deg``; an orthographic camera then shows
        ``2 * distance`` metres vertically.

    Notes
    -----
    Faces turned away from the camera are culled, so a camera placed inside a closed
    mesh sees nothing of it.
    """

    azimuth_deg: float = _DEFAULT_AZIMUTH_DEG
    elevation_deg: float = _DEFAULT_ELEVATION_DEG
    fov_deg: float = _DEFAULT_FOV_DEG
    orthographic: bool = False
    target: tuple[float, float, float] | None = None
    distance: float | None = None
    fit: bool = True


@dataclass(frozen=True)
class Camera:
    """A resolved camera: pose, projection and image size.

    Pixel coordinates are ``(x, y)`` with ``x`` to the right and ``y`` down, pixel
    ``(i, j)`` covering ``[i, i+1) x [j, j+1)``, so its centre is ``(i + 0.5, j + 0.5)``.

    Attributes
    ----------
    eye : numpy.ndarray of float64, shape (3,)
        Camera position (for an orthographic camera: a point on the far side of the
        view direction, used only for depth).
    right, up, forward : numpy.ndarray of float64, shape (3,)
        Orthonormal camera axes in world coordinates; ``forward`` points into the scene.
    orthographic : bool
        Parallel projection when true.
    focal : float
        Pixels per unit of ``x/z`` (perspective) or pixels per metre (orthographic).
    center : tuple of 2 float
        Pixel position of the optical axis.
    width, height : int
        Image size in pixels.
    """

    eye: FloatArray
    right: FloatArray
    up: FloatArray
    forward: FloatArray
    orthographic: bool
    focal: float
    center: tuple[float, float]
    width: int
    height: int

    def to_camera(self, points: ArrayLike) -> FloatArray:
        """Camera-frame coordinates ``(x right, y up, z depth)`` of world points.

        Parameters
        ----------
        points : array_like of float, shape (k, 3)

        Returns
        -------
        numpy.ndarray of float64, shape (k, 3)
        """
        rel = np.asarray(points, dtype=np.float64).reshape(-1, 3) - self.eye
        basis = np.stack([self.right, self.up, self.forward], axis=1)
        return np.asarray(rel @ basis, dtype=np.float64)

    def project(self, points: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Project world points to pixels.

        Parameters
        ----------
        points : array_like of float, shape (k, 3)
            World positions in metres.

        Returns
        -------
        xy : numpy.ndarray of float64, shape (k, 2)
            Pixel coordinates (``x`` right, ``y`` down). Points at or behind the
            camera of a perspective view get ``nan``.
        depth : numpy.ndarray of float64, shape (k,)
            Distance along the view direction (larger is farther).
        """
        cam = self.to_camera(points)
        depth = cam[:, 2].copy()
        if self.orthographic:
            sx, sy = cam[:, 0], cam[:, 1]
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                safe = np.where(depth > 0.0, depth, np.nan)
                sx, sy = cam[:, 0] / safe, cam[:, 1] / safe
        xy = np.empty((cam.shape[0], 2), dtype=np.float64)
        xy[:, 0] = self.center[0] + self.focal * sx
        xy[:, 1] = self.center[1] - self.focal * sy
        return xy, depth

    @property
    def light_direction(self) -> FloatArray:
        """Unit vector from the surface towards the headlight, world frame, shape (3,)."""
        light = -self.forward + _LIGHT_UP * self.up - _LIGHT_LEFT * self.right
        return np.asarray(light / np.linalg.norm(light), dtype=np.float64)


def _camera_axes(view: View) -> tuple[FloatArray, FloatArray, FloatArray]:
    az = math.radians(float(view.azimuth_deg))
    el = math.radians(float(view.elevation_deg))
    # Direction from the target towards the eye.
    back = np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])
    forward = -back
    world_up = np.array([0.0, 1.0, 0.0])
    right = np.cross(forward, world_up)
    if np.linalg.norm(right) < 1e-9:  # looking straight up or down: +Y is ambiguous
        right = np.array([math.cos(az), 0.0, -math.sin(az)])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return right, up / np.linalg.norm(up), forward


def resolve_camera(
    points: ArrayLike,
    size: tuple[int, int] = (1024, 768),
    view: View | None = None,
    *,
    top_margin: float = 0.0,
    right_margin: float = 0.0,
) -> Camera:
    """Place a camera that shows ``points`` nicely.

    Parameters
    ----------
    points : array_like of float, shape (k, 3), k >= 1
        Geometry to frame (mesh vertices, polyline points), metres.
    size : tuple of 2 int
        Image ``(width, height)`` in pixels.
    view : View or None
        Camera choice; ``None`` is the default 3/4 view (:class:`View` defaults).
    top_margin : float
        Extra fraction of the height kept free at the top (room for a title).
    right_margin : float
        Fraction of the width kept free at the right (room for a legend).

    Returns
    -------
    Camera
    """
    view = View() if view is None else view
    if not isinstance(view, View):
        raise ValueError(f"view must be a handhold.render.View or None, got {type(view).__name__}")
    width, height = _check_size(size)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    target = (lo + hi) / 2.0 if view.target is None else _as_point(view.target, "view.target")
    radius = float(np.max(np.linalg.norm(pts - target, axis=1)))
    radius = radius if radius > 0.0 else 1.0
    fov_deg = float(view.fov_deg)
    if not view.orthographic and not 0.0 < fov_deg <= 120.0:
        raise ValueError(f"view.fov_deg must be in (0, 120] degrees, got {fov_deg}")
    if not -90.0 <= float(view.elevation_deg) <= 90.0:
        raise ValueError(f"view.elevation_deg must be in [-90, 90], got {view.elevation_deg}")
    right, up, forward = _camera_axes(view)
    half_v = math.radians(fov_deg) / 2.0
    half_h = math.atan(math.tan(half_v) * width / height)
    if view.distance is not None:
        distance = float(view.distance)
        if not (math.isfinite(distance) and distance > 0.0):
            raise ValueError(f"view.distance must be a positive number, got {view.distance}")
    elif view.orthographic:
        distance = 3.0 * radius  # only depth ordering depends on it
    else:
        distance = radius / math.sin(min(half_v, half_h))
    eye = target - distance * forward
    # Orthographic: 2 * distance metres fill the height; perspective: the true fov zoom.
    focal = (height / 2.0) / (distance if view.orthographic else math.tan(half_v))
    center = (width / 2.0, height / 2.0)
    camera = Camera(eye, right, up, forward, bool(view.orthographic), focal, center, width, height)
    if not view.fit:
        return camera
    # Zoom and pan in the image plane so the projected geometry fills the frame.
    cam = camera.to_camera(pts)
    near = _NEAR_FRACTION * distance
    if not view.orthographic:
        cam = cam[cam[:, 2] > near]
        if cam.shape[0] == 0:
            return camera
        u, v = cam[:, 0] / cam[:, 2], cam[:, 1] / cam[:, 2]
    else:
        u, v = cam[:, 0], cam[:, 1]
    u_lo, u_hi, v_lo, v_hi = float(u.min()), float(u.max()), float(v.min()), float(v.max())
    avail_w = width * (1.0 - 2.0 * _FIT_MARGIN - right_margin)
    avail_h = height * (1.0 - 2.0 * _FIT_MARGIN - top_margin)
    span_u, span_v = max(u_hi - u_lo, 1e-12), max(v_hi - v_lo, 1e-12)
    focal = min(avail_w / span_u, avail_h / span_v)
    cx = width * (0.5 - right_margin / 2.0) - focal * (u_lo + u_hi) / 2.0
    cy = height * (0.5 + top_margin / 2.0) + focal * (v_lo + v_hi) / 2.0
    return Camera(eye, right, up, forward, bool(view.orthographic), focal, (cx, cy), width, height)


# --------------------------------------------------------------------------- validation


def _check_size(size: Any) -> tuple[int, int]:
    try:
        width, height = (int(s) for s in size)
        ok = all(float(s) == int(s) for s in size)
    except (TypeError, ValueError):
        raise ValueError(f"size must be (width, height) in pixels, got {size!r}") from None
    if not ok or not (_MIN_SIZE <= width <= _MAX_SIZE and _MIN_SIZE <= height <= _MAX_SIZE):
        raise ValueError(
            f"size must be (width, height) with integers in [{_MIN_SIZE}, {_MAX_SIZE}], "
            f"got {size!r}"
        )
    return width, height


# Image sizes accepted: below 16 px nothing is recognisable; above 8192 px the
# supersampled buffers would need several GB.
_MIN_SIZE = 16
_MAX_SIZE = 8192


def _as_point(value: Any, name: str) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be 3 finite numbers (x, y, z), got {value!r}")
    return arr


def _check_mesh(
    vertices: ArrayLike, faces: ArrayLike, face_rgb: ArrayLike
) -> tuple[FloatArray, IndexArray, FloatArray]:
    verts = np.asarray(vertices)
    if verts.ndim != 2 or verts.shape[1] != 3:
        raise ValueError(f"vertices must have shape (n_vertices, 3), got shape {verts.shape}")
    if not (np.issubdtype(verts.dtype, np.floating) or np.issubdtype(verts.dtype, np.integer)):
        raise ValueError(f"vertices must be numbers, got dtype {verts.dtype}")
    verts = verts.astype(np.float64)
    finite = np.isfinite(verts).all(axis=1)
    if not finite.all():
        bad = int(np.flatnonzero(~finite)[0])
        raise ValueError(
            f"vertices must be finite; vertex {bad} is {verts[bad].tolist()} "
            f"({int((~finite).sum())} non-finite vertices)"
        )
    tris = np.asarray(faces)
    if tris.ndim != 2 or tris.shape[1] != 3:
        raise ValueError(f"faces must have shape (n_faces, 3), got shape {tris.shape}")
    if tris.size and not np.issubdtype(tris.dtype, np.integer):
        raise ValueError(f"faces must be integer vertex indices, got dtype {tris.dtype}")
    tris = tris.astype(np.int64)
    n_v = verts.shape[0]
    if tris.size:
        bad_mask = (tris < 0) | (tris >= n_v)
        if bad_mask.any():
            face, corner = (int(x) for x in np.argwhere(bad_mask)[0])
            raise ValueError(
                f"faces must index vertices in [0, {n_v}); face {face} has index "
                f"{int(tris[face, corner])}"
            )
    rgb = np.asarray(face_rgb)
    n_f = tris.shape[0]
    if rgb.shape == (3,):
        rgb = np.broadcast_to(rgb, (n_f, 3))
    if rgb.shape != (n_f, 3):
        raise ValueError(
            f"face_rgb must have shape (n_faces, 3) = ({n_f}, 3) or (3,), got shape {rgb.shape}"
        )
    rgb = _as_rgb_array(rgb, "face_rgb")
    return verts, tris, rgb


def _as_rgb_array(rgb: NDArray[Any], name: str) -> FloatArray:
    if np.issubdtype(rgb.dtype, np.integer) and rgb.dtype == np.uint8:
        return rgb.astype(np.float64) / 255.0
    if not (np.issubdtype(rgb.dtype, np.floating) or np.issubdtype(rgb.dtype, np.integer)):
        raise ValueError(f"{name} must be numbers, got dtype {rgb.dtype}")
    out = rgb.astype(np.float64)
    if out.size and not (np.isfinite(out).all() and out.min() >= 0.0 and out.max() <= 1.0):
        raise ValueError(f"{name} must be RGB floats in [0, 1] (or uint8 in [0, 255])")
    return np.ascontiguousarray(out)


@dataclass(frozen=True)
class _Line:
    points: FloatArray  # (k, 3); closed loops already repeat the first point at the end
    rgb: FloatArray  # (3,)
    closed: bool
    width: float | None  # pixels; None: default for its kind


def _check_polylines(polylines: Sequence[Polyline]) -> list[_Line]:
    if isinstance(polylines, np.ndarray) or not isinstance(polylines, Sequence):
        raise ValueError(
            "polylines must be a sequence of (points (k, 3), rgb (3,), closed[, width]) tuples"
        )
    out: list[_Line] = []
    for i, item in enumerate(polylines):
        name = f"polylines[{i}]"
        if not isinstance(item, (tuple, list)) or len(item) not in (3, 4):
            raise ValueError(
                f"{name} must be a tuple (points (k, 3), rgb (3,), closed[, width]), "
                f"got {type(item).__name__}"
                + (f" of length {len(item)}" if isinstance(item, (tuple, list)) else "")
            )
        pts = np.asarray(item[0])
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
            raise ValueError(f"{name} points must have shape (k, 3) with k >= 2, got {pts.shape}")
        pts = pts.astype(np.float64)
        if not np.isfinite(pts).all():
            raise ValueError(f"{name} points must be finite")
        rgb = np.asarray(item[1])
        if rgb.shape != (3,):
            raise ValueError(f"{name} rgb must have shape (3,), got {rgb.shape}")
        rgb = _as_rgb_array(rgb, f"{name} rgb")
        closed = item[2]
        if not isinstance(closed, (bool, np.bool_)):
            raise ValueError(f"{name} closed must be a bool, got {closed!r}")
        width: float | None = None
        if len(item) == 4:
            try:
                width = float(item[3])
            except (TypeError, ValueError):
                width = float("nan")
            if not (math.isfinite(width) and width > 0.0):
                raise ValueError(
                    f"{name} width must be a positive number of pixels, got {item[3]!r}"
                )
        if closed:
            pts = np.vstack([pts, pts[:1]])
        out.append(_Line(pts, rgb, bool(closed), width))
    return out


# --------------------------------------------------------------------------- rasteriser

# Each output pixel is the average of SUPERSAMPLE x SUPERSAMPLE samples: smooth edges
# at 4x the rasteriser's work, which is what keeps 200k faces within a few seconds.
SUPERSAMPLE = 2
# Samples expanded per numpy batch: bounds memory to some tens of MB whatever the mesh,
# while keeping batches large enough for numpy to be efficient.
_BATCH_SAMPLES = 1 << 20
# Barycentric slack so pixel centres exactly on a shared edge are never missed.
_EDGE_EPS = 1e-9
# Silhouette/occlusion outlines: neighbouring samples whose depths differ by more than
# this fraction of the scene radius are an outline on the nearer side...
_OUTLINE_DEPTH_FRACTION = 0.04
# ...drawn by mixing this much of the outline colour into the pixel.
_OUTLINE_STRENGTH = 0.75
_OUTLINE_RGB = np.array([0.18, 0.18, 0.2])


def shade_faces(
    vertices: ArrayLike, faces: ArrayLike, face_rgb: ArrayLike, camera: Camera
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Flat Lambert shading and back-face culling, per face.

    ``shaded = face_rgb * (AMBIENT + DIFFUSE * max(0, n . l))`` with ``n`` the unit
    face normal (counter-clockwise winding) and ``l`` :attr:`Camera.light_direction`.

    Parameters
    ----------
    vertices : array_like of float, shape (n, 3)
    faces : array_like of int, shape (m, 3)
    face_rgb : array_like of float, shape (m, 3)
        Unshaded colours in ``[0, 1]``.
    camera : Camera

    Returns
    -------
    shaded : numpy.ndarray of float64, shape (m, 3)
        Shaded RGB in ``[0, 1]``.
    front : numpy.ndarray of bool, shape (m,)
        True for faces turned towards the camera (and not degenerate).
    """
    verts = np.asarray(vertices, dtype=np.float64)
    tris = np.asarray(faces, dtype=np.int64)
    rgb = np.asarray(face_rgb, dtype=np.float64)
    v0, v1, v2 = verts[tris[:, 0]], verts[tris[:, 1]], verts[tris[:, 2]]
    normal = np.cross(v1 - v0, v2 - v0)
    length = np.linalg.norm(normal, axis=1)
    ok = length > 0.0
    normal[ok] /= length[ok, None]
    if camera.orthographic:
        facing = normal @ (-camera.forward)
    else:
        facing = np.einsum("ij,ij->i", normal, camera.eye - (v0 + v1 + v2) / 3.0)
    front = ok & (facing > 0.0)
    lambert = np.clip(normal @ camera.light_direction, 0.0, 1.0)
    shaded = rgb * (AMBIENT + DIFFUSE * lambert)[:, None]
    return np.clip(shaded, 0.0, 1.0), front


def _rasterize(
    xy: FloatArray, nearness: FloatArray, width: int, height: int
) -> tuple[NDArray[np.int64], FloatArray]:
    """Z-buffer triangles given in sample coordinates, one scanline span at a time.

    Each triangle is cut into rows; on each row the exact span of covered sample
    centres comes from the three barycentric half-planes, so no work is spent on
    samples outside the triangle. Spans are expanded to samples in numpy batches and
    resolved with ``np.maximum.at`` on the nearness buffer.

    Parameters
    ----------
    xy : (t, 3, 2) float64, corner positions in sample units (centre of sample j at j+0.5)
    nearness : (t, 3) float64, a quantity linear in screen space, larger is nearer
    width, height : buffer size in samples

    Returns
    -------
    owner : (height, width) int64, triangle index per sample, -1 for none
    near : (height, width) float64, nearness of the owner (-inf for none)
    """
    owner = np.full(width * height, -1, dtype=np.int64)
    near = np.full(width * height, -np.inf, dtype=np.float64)
    shape = (height, width)
    if xy.shape[0] == 0:
        return owner.reshape(shape), near.reshape(shape)
    x, y = xy[:, :, 0], xy[:, :, 1]
    x_lo = np.maximum(x.min(axis=1), 0.0)
    x_hi = np.minimum(x.max(axis=1), float(width))
    y0 = np.clip(np.ceil(y.min(axis=1) - 0.5), 0, height).astype(np.int64)
    y1 = np.clip(np.floor(y.max(axis=1) - 0.5), -1, height - 1).astype(np.int64)
    xa, xb, xc = x[:, 0], x[:, 1], x[:, 2]
    ya, yb, yc = y[:, 0], y[:, 1], y[:, 2]
    denom = (yb - yc) * (xa - xc) + (xc - xb) * (ya - yc)
    keep = (y1 >= y0) & (x_hi > x_lo) & (np.abs(denom) > 1e-12)
    tri_ids = np.flatnonzero(keep)
    if tri_ids.size == 0:
        return owner.reshape(shape), near.reshape(shape)
    # Barycentric coordinates l0, l1 as affine functions of the sample position.
    d = denom[tri_ids]
    a0, b0 = (yb - yc)[tri_ids] / d, (xc - xb)[tri_ids] / d
    a1, b1 = (yc - ya)[tri_ids] / d, (xa - xc)[tri_ids] / d
    c0 = -(a0 * xc[tri_ids] + b0 * yc[tri_ids])
    c1 = -(a1 * xc[tri_ids] + b1 * yc[tri_ids])
    # nearness = nc + l0 (na - nc) + l1 (nb - nc), also affine in the position.
    na, nb, nc = (nearness[tri_ids, k] for k in range(3))
    dn0, dn1 = na - nc, nb - nc
    n_x, n_y, n_c = dn0 * a0 + dn1 * a1, dn0 * b0 + dn1 * b1, nc + dn0 * c0 + dn1 * c1

    # One entry per (triangle, row).
    rows = y1[tri_ids] - y0[tri_ids] + 1
    rt = np.repeat(np.arange(tri_ids.size), rows)
    ry = y0[tri_ids][rt] + (np.arange(rt.size) - np.repeat(np.cumsum(rows) - rows, rows))
    fy = ry + 0.5
    lo, hi = x_lo[tri_ids][rt], x_hi[tri_ids][rt]
    ra0, ra1 = a0[rt], a1[rt]
    k0 = b0[rt] * fy + c0[rt]
    k1 = b1[rt] * fy + c1[rt]
    empty = np.zeros(rt.size, dtype=bool)
    # Each half-plane a * x + k >= -eps bounds the span on one side.
    for a, k in ((ra0, k0), (ra1, k1), (-(ra0 + ra1), 1.0 - k0 - k1)):
        with np.errstate(divide="ignore", invalid="ignore"):
            edge = (-_EDGE_EPS - k) / a
        pos, neg = a > 0.0, a < 0.0
        lo = np.where(pos, np.maximum(lo, edge), lo)
        hi = np.where(neg, np.minimum(hi, edge), hi)
        empty |= (a == 0.0) & (k < -_EDGE_EPS)
    first = np.maximum(np.ceil(lo - 0.5), 0.0)
    last = np.minimum(np.floor(hi - 0.5), float(width - 1))
    count = np.where(empty | ~(last >= first), 0, last - first + 1).astype(np.int64)
    live = np.flatnonzero(count > 0)
    rt, ry, count = rt[live], ry[live], count[live]
    first_i = first[live].astype(np.int64)
    # Nearness at each span's first sample and its step per sample to the right.
    step = n_x[rt]
    n_first = step * (first_i + 0.5) + n_y[rt] * (ry + 0.5) + n_c[rt]
    pix_first = ry * width + first_i
    ends = np.cumsum(count)
    if ends.size == 0:
        return owner.reshape(shape), near.reshape(shape)
    cuts = np.searchsorted(ends, np.arange(_BATCH_SAMPLES, int(ends[-1]), _BATCH_SAMPLES))
    bounds = np.unique(np.concatenate([[0], cuts + 1, [rt.size]]))
    for start, stop in itertools.pairwise(bounds[bounds <= rt.size].tolist()):
        cnt = count[start:stop]
        total = int(cnt.sum())
        span = np.repeat(np.arange(stop - start), cnt)
        offset = np.repeat(np.cumsum(cnt) - cnt, cnt)  # first sample of each span
        k = np.arange(total) - offset
        pix = pix_first[start:stop][span] + k
        nval = n_first[start:stop][span] + step[start:stop][span] * k
        np.maximum.at(near, pix, nval)
        won = nval >= near[pix]
        owner[pix[won]] = tri_ids[rt[start:stop][span[won]]]
    return owner.reshape(shape), near.reshape(shape)


def _outline_mask(depth: FloatArray, threshold: float) -> NDArray[np.bool_]:
    """Samples on the near side of a depth jump (or of the silhouette)."""
    mask = np.zeros(depth.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        dx = depth[:, 1:] - depth[:, :-1]
        mask[:, :-1] |= dx > threshold
        mask[:, 1:] |= dx < -threshold
        dy = depth[1:, :] - depth[:-1, :]
        mask[:-1, :] |= dy > threshold
        mask[1:, :] |= dy < -threshold
    return mask


# --------------------------------------------------------------------------- polylines

# Default polyline widths in pixels at a 768-pixel-high picture (scaled with height):
# open polylines are skeletons (thick), closed ones cross-sections (thinner).
_SKELETON_WIDTH_PX = 3.5
_SECTION_WIDTH_PX = 1.8
_REFERENCE_HEIGHT = 768.0
# Parts of a polyline hidden behind the surface are still drawn (a skeleton is always
# inside its tube), dashed like hidden lines in a technical drawing and this opaque, so
# they read as "behind" while keeping their colour...
_HIDDEN_ALPHA = 0.7
_HIDDEN_DASHES = (2.0, 1.2)  # dash, gap, in multiples of the line width
# ...and visible parts get a dark edge this many pixels wide on each side.
_LINE_HALO_PX = 0.9
_LINE_HALO_DARKEN = 0.45
# A polyline point is hidden when the surface is nearer than it by more than this
# fraction of the scene radius (lines lying on the surface must count as visible).
_OCCLUSION_TOLERANCE = 0.015
# Polylines are tested for visibility about every this many output pixels.
_VISIBILITY_STEP_PX = 1.5
# Text sizes in pixels at a 768-pixel-high picture.
_TITLE_FONT_PX = 22.0
_LEGEND_FONT_PX = 15.0
# Smallest text size in pixels, so small pictures keep readable labels.
_MIN_FONT_PX = 9.0
# Matplotlib figure resolution; only the ratio to the pixel size matters.
_DPI = 100.0


def _visibility_runs(
    line: _Line, camera: Camera, depth: FloatArray, tolerance: float
) -> list[tuple[FloatArray, bool]]:
    """Split a polyline into screen-space runs that are visible / hidden."""
    pts = line.points
    xy, _ = camera.project(pts)
    seg_px = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    seg_px = np.where(np.isfinite(seg_px), seg_px, 1.0)
    steps = np.clip(np.ceil(seg_px / _VISIBILITY_STEP_PX), 1, 10_000).astype(np.int64)
    seg = np.repeat(np.arange(pts.shape[0] - 1), steps)
    frac = (np.arange(seg.size) - np.repeat(np.cumsum(steps) - steps, steps)) / steps[seg]
    dense = pts[seg] + (pts[seg + 1] - pts[seg]) * frac[:, None]
    dense = np.vstack([dense, pts[-1:]])
    dxy, dz = camera.project(dense)
    ss = SUPERSAMPLE
    h, w = depth.shape
    ix = np.floor(dxy[:, 0] * ss)
    iy = np.floor(dxy[:, 1] * ss)
    inside = np.isfinite(ix) & np.isfinite(iy) & (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
    surface = np.full(dense.shape[0], np.inf)
    surface[inside] = depth[iy[inside].astype(np.int64), ix[inside].astype(np.int64)]
    visible = ~(dz > surface + tolerance)
    # A segment between two samples is visible when both ends are.
    seg_visible = visible[:-1] & visible[1:]
    runs: list[tuple[FloatArray, bool]] = []
    start = 0
    for k in range(1, seg_visible.size + 1):
        if k == seg_visible.size or seg_visible[k] != seg_visible[start]:
            runs.append((dxy[start : k + 1], bool(seg_visible[start])))
            start = k
    return runs


# --------------------------------------------------------------------------- picture


def render_array(
    vertices: ArrayLike,
    faces: ArrayLike,
    *,
    face_rgb: ArrayLike,
    polylines: Sequence[Polyline] = (),
    size: tuple[int, int] = (1024, 768),
    view: View | None = None,
    title: str | None = None,
    legend: Sequence[tuple[str, ArrayLike]] | None = None,
    frame_points: ArrayLike | None = None,
) -> NDArray[np.uint8]:
    """Render the mesh and polylines to an RGB image array (see :func:`render_png`).

    Returns
    -------
    numpy.ndarray of uint8, shape (height, width, 3)
    """
    verts, tris, rgb = _check_mesh(vertices, faces, face_rgb)
    lines = _check_polylines(polylines)
    width, height = _check_size(size)
    entries = _check_legend(legend)
    if title is not None and not isinstance(title, str):
        raise ValueError(f"title must be a string or None, got {type(title).__name__}")
    used = verts[np.unique(tris)] if tris.size else np.empty((0, 3))
    frame_pts = np.vstack([used, *[ln.points for ln in lines]]) if lines else used
    if frame_pts.shape[0] == 0:
        raise ValueError("nothing to render: faces and polylines are both empty")
    if frame_points is not None:
        frame_pts = np.asarray(frame_points, dtype=np.float64)
        if frame_pts.ndim != 2 or frame_pts.shape[1] != 3 or frame_pts.shape[0] == 0:
            raise ValueError(f"frame_points must have shape (k, 3), k >= 1, got {frame_pts.shape}")
        if not np.all(np.isfinite(frame_pts)):
            raise ValueError("frame_points must be finite")
    right = legend_margin(entries, (width, height))
    camera = resolve_camera(
        frame_pts,
        (width, height),
        view,
        top_margin=_TITLE_MARGIN if title else 0.0,
        right_margin=right,
    )
    radius = float(np.max(np.linalg.norm(frame_pts - frame_pts.mean(axis=0), axis=1)))
    radius = radius if radius > 0.0 else 1.0

    ss = SUPERSAMPLE
    sw, sh = width * ss, height * ss
    shaded, front = shade_faces(verts, tris, rgb, camera)
    cam_v = camera.to_camera(verts)
    xy_v, _ = camera.project(verts)
    z_v = cam_v[:, 2]
    near_plane = _NEAR_FRACTION * float(np.linalg.norm(camera.eye - frame_pts.mean(axis=0)))
    if not camera.orthographic:
        front &= (z_v[tris] > near_plane).all(axis=1)
    face_ids = np.flatnonzero(front)
    corners = xy_v[tris[face_ids]] * ss  # (t, 3, 2)
    z_corners = z_v[tris[face_ids]]
    nearness = -z_corners if camera.orthographic else 1.0 / z_corners
    owner, near = _rasterize(corners, nearness, sw, sh)
    # View-space depth per sample (inf where nothing was drawn), for outlines and lines.
    depth = np.full((sh, sw), np.inf)
    if camera.orthographic:
        np.negative(near, out=depth, where=owner >= 0)
    else:
        np.divide(1.0, near, out=depth, where=owner >= 0)

    # Colour look-up table: row 0 is the background, row i + 1 the shaded face_ids[i].
    lut = np.vstack([BACKGROUND_RGB, shaded[face_ids]]).astype(np.float32)
    samples = lut[owner + 1]
    edge = _outline_mask(depth, _OUTLINE_DEPTH_FRACTION * radius)
    samples[edge] += np.float32(_OUTLINE_STRENGTH) * (
        _OUTLINE_RGB.astype(np.float32) - samples[edge]
    )
    # Box-filter the SUPERSAMPLE x SUPERSAMPLE samples of each pixel.
    image = np.zeros((height, width, 3), dtype=np.float32)
    for dy in range(ss):
        for dx in range(ss):
            image += samples[dy::ss, dx::ss]
    image *= np.float32(255.0 / (ss * ss))
    base: NDArray[np.uint8] = np.clip(np.rint(image), 0, 255).astype(np.uint8)

    if not lines and not title and not entries:
        return base
    return _overlay(
        base, camera, depth, lines, title, entries, _OCCLUSION_TOLERANCE * radius, right
    )


#: Widest legend strip, as a fraction of the picture's width (a legend of longer labels
#: runs off the picture's edge rather than over the model).
_MAX_LEGEND_FRACTION = 0.42
#: Average glyph width of the legend font, in font sizes (DejaVu Sans).
_GLYPH_WIDTH = 0.6


def legend_margin(entries: Sequence[tuple[str, Any]], size: tuple[int, int]) -> float:
    """The fraction of the width kept at the right for a legend of ``entries``, so the
    legend never covers the model (0 without a legend)."""
    if not entries:
        return 0.0
    width, height = size
    font = max(_LEGEND_FONT_PX * height / _REFERENCE_HEIGHT, _MIN_FONT_PX)
    chars = max(len(label) for label, _ in entries)
    # Text, the colour patch and the frame's padding (about 4.5 font sizes).
    px = font * (_GLYPH_WIDTH * chars + 4.5)
    return float(min(px / width, _MAX_LEGEND_FRACTION))


def _check_legend(legend: Sequence[tuple[str, ArrayLike]] | None) -> list[tuple[str, FloatArray]]:
    if legend is None:
        return []
    if isinstance(legend, (str, bytes)) or not isinstance(legend, Sequence):
        raise ValueError("legend must be a sequence of (label, rgb) pairs or None")
    out: list[tuple[str, FloatArray]] = []
    for i, item in enumerate(legend):
        if not isinstance(item, (tuple, list)) or len(item) != 2 or not isinstance(item[0], str):
            raise ValueError(f"legend[{i}] must be a (label: str, rgb (3,)) pair, got {item!r}")
        rgb = np.asarray(item[1])
        if rgb.shape != (3,):
            raise ValueError(f"legend[{i}] rgb must have shape (3,), got {rgb.shape}")
        out.append((item[0], _as_rgb_array(rgb, f"legend[{i}] rgb")))
    return out


def _overlay(
    base: NDArray[np.uint8],
    camera: Camera,
    depth: FloatArray,
    lines: list[_Line],
    title: str | None,
    entries: list[tuple[str, FloatArray]],
    tolerance: float,
    legend_fraction: float = 0.0,
) -> NDArray[np.uint8]:
    """Draw polylines, title and legend over ``base`` with matplotlib's Agg canvas; the
    legend sits in the strip of ``legend_fraction`` of the width at the right, which the
    camera kept free of the model."""
    from matplotlib import patheffects
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    height, width = base.shape[:2]
    scale = height / _REFERENCE_HEIGHT
    pt = 72.0 / _DPI  # points per pixel
    fig = Figure(figsize=(width / _DPI, height / _DPI), dpi=_DPI)
    canvas: Any = FigureCanvasAgg(fig)  # Any: matplotlib's Agg methods are untyped
    fig.figimage(base, xo=0, yo=0, origin="upper")
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0), zorder=1.0)  # above the figure image
    ax.set_xlim(0.0, width)
    ax.set_ylim(height, 0.0)
    ax.set_axis_off()

    hidden: list[tuple[FloatArray, FloatArray, float]] = []
    shown: list[tuple[FloatArray, FloatArray, float]] = []
    for line in lines:
        default = _SECTION_WIDTH_PX if line.closed else _SKELETON_WIDTH_PX
        px = line.width if line.width is not None else default * scale
        for xy, vis in _visibility_runs(line, camera, depth, tolerance):
            (shown if vis else hidden).append((xy, line.rgb, px))
    for xy, rgb, px in hidden:
        ax.add_line(
            Line2D(
                xy[:, 0],
                xy[:, 1],
                color=(*rgb, _HIDDEN_ALPHA),
                linewidth=px * pt,
                linestyle=(0.0, _HIDDEN_DASHES),
                dash_capstyle="round",
                dash_joinstyle="round",
            )
        )
    for xy, rgb, px in shown:
        halo = patheffects.withStroke(
            linewidth=(px + 2 * _LINE_HALO_PX * scale) * pt,
            foreground=tuple(rgb * _LINE_HALO_DARKEN),
        )
        ax.add_line(
            Line2D(
                xy[:, 0],
                xy[:, 1],
                color=tuple(rgb),
                linewidth=px * pt,
                solid_capstyle="round",
                solid_joinstyle="round",
                path_effects=[halo],
            )
        )
    if title:
        fig.text(
            0.5,
            1.0 - 0.02,
            title,
            ha="center",
            va="top",
            color=(0.15, 0.15, 0.17),
            fontsize=max(_TITLE_FONT_PX * scale, _MIN_FONT_PX) * pt,
        )
    if entries:
        handles = [
            Patch(facecolor=tuple(rgb), edgecolor=(0.3, 0.3, 0.3), linewidth=0.6, label=label)
            for label, rgb in entries
        ]
        legend_px = max(_LEGEND_FONT_PX * scale, _MIN_FONT_PX)
        ax.legend(
            handles=handles,
            loc="center left",
            bbox_to_anchor=(1.0 - legend_fraction, 0.5),
            borderaxespad=0.2,
            fontsize=legend_px * pt,
            frameon=True,
            framealpha=0.85,
            facecolor="white",
            edgecolor=(0.8, 0.8, 0.8),
        )
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    if rgba.shape[:2] != (height, width):  # pragma: no cover - matplotlib rounding guard
        raise RuntimeError(f"matplotlib drew {rgba.shape[:2]} instead of {(height, width)}")
    return np.ascontiguousarray(rgba[:, :, :3])


def render_png(
    path: str | os.PathLike[str],
    vertices: ArrayLike,
    faces: ArrayLike,
    *,
    face_rgb: ArrayLike,
    polylines: Sequence[Polyline] = (),
    size: tuple[int, int] = (1024, 768),
    view: View | None = None,
    title: str | None = None,
    legend: Sequence[tuple[str, ArrayLike]] | None = None,
    frame_points: ArrayLike | None = None,
) -> Path:
    """Render a coloured mesh with polylines to a PNG file, on the CPU.

    The mesh is seen from ``view`` (default: a 3/4 view from the +Z/+X side, looking
    25 degrees down, fitted to the geometry), z-buffered, back-face culled and flat
    shaded (``AMBIENT`` plus a ``DIFFUSE`` headlight from just above-left of the
    camera), with dark outlines at silhouettes and occlusions. Polylines are drawn on
    top: parts behind the surface at reduced opacity, visible parts opaque with a dark
    edge. About half a second for 200k faces at 1024 x 768 on one laptop core.

    Parameters
    ----------
    path : path-like
        Destination PNG; its folder must exist. Written atomically.
    vertices : array_like of float, shape (n, 3)
        Vertex positions in metres; must be finite.
    faces : array_like of int, shape (m, 3)
        Triangles as vertex indices in ``[0, n)``, counter-clockwise seen from outside.
    face_rgb : array_like of float, shape (m, 3) or (3,)
        Colour of each face in ``[0, 1]`` (uint8 in ``[0, 255]`` also accepted), e.g.
        ``part_palette(k)[label]`` with :data:`BODY_RGB` for body faces.
    polylines : sequence of tuple
        Each ``(points, rgb, closed)`` or ``(points, rgb, closed, width)``: points of
        shape (k, 3) with k >= 2, rgb of shape (3,), ``closed`` a bool (a loop: the
        last point joins the first), ``width`` in pixels. Default widths: open
        polylines (skeletons) thick, closed ones (sections) thinner.
    size : tuple of 2 int
        ``(width, height)`` in pixels, each in ``[16, 8192]``.
    view : View or None
        Camera; ``None`` for the default view.
    title : str or None
        Text at the top centre.
    legend : sequence of (str, rgb) or None
        Legend entries drawn as coloured boxes in the lower right corner.
    frame_points : array_like of float, shape (k, 3), or None
        Points the camera frames (a close-up: the rest of the geometry is drawn where it
        falls in the picture, cut by the image border); ``None`` frames everything.

    Returns
    -------
    pathlib.Path
        The resolved path written.

    Raises
    ------
    ValueError
        If an argument has the wrong shape, type or range (the message names it).
    FileNotFoundError
        If the destination folder does not exist.
    """
    from PIL import Image

    pixels = render_array(
        vertices,
        faces,
        face_rgb=face_rgb,
        polylines=polylines,
        size=size,
        view=view,
        title=title,
        legend=legend,
        frame_points=frame_points,
    )
    buffer = io.BytesIO()
    Image.fromarray(pixels, mode="RGB").save(buffer, format="PNG")
    written: Path = atomic_write_bytes(path, buffer.getvalue())
    return written


# --------------------------------------------------------------------------- GLB

# glTF material for the mesh: white base (the per-vertex COLOR_0 carries the face
# colours), non-metallic and fairly rough so viewers show the colours as flat paint;
# double-sided so open meshes do not show holes from behind.
_GLB_MESH_MATERIAL: dict[str, Any] = {
    "name": "handhold_face_colors",
    "pbrMetallicRoughness": {
        "baseColorFactor": [1.0, 1.0, 1.0, 1.0],
        "metallicFactor": 0.0,
        "roughnessFactor": 0.8,
    },
    "doubleSided": True,
}
_MESH_NODE = "mesh"


def _default_node_names(lines: list[_Line]) -> list[str]:
    names: list[str] = []
    n_open = n_closed = 0
    for line in lines:
        if line.closed:
            names.append(f"section_{n_closed}")
            n_closed += 1
        else:
            names.append(f"skeleton_{n_open}")
            n_open += 1
    return names


#: glTF ``bufferView.target`` values: vertex attributes and indices.
GLTF_ARRAY_BUFFER = 34962
GLTF_ELEMENT_ARRAY_BUFFER = 34963


def _set_buffer_view_targets(tree: dict[str, Any]) -> None:
    """Give each buffer view used only by vertex attributes or only by indices its
    ``target``, as the glTF specification recommends for GPU upload."""
    accessors = tree.get("accessors", [])
    views = tree.get("bufferViews", [])
    uses: dict[int, set[int]] = {}
    for gltf_mesh in tree.get("meshes", []):
        for prim in gltf_mesh.get("primitives", []):
            pairs = [(a, GLTF_ARRAY_BUFFER) for a in prim.get("attributes", {}).values()]
            if "indices" in prim:
                pairs.append((prim["indices"], GLTF_ELEMENT_ARRAY_BUFFER))
            for acc, target in pairs:
                view = accessors[acc].get("bufferView")
                if view is not None:
                    uses.setdefault(view, set()).add(target)
    for view, targets in uses.items():
        if len(targets) == 1:
            views[view]["target"] = targets.pop()


def export_glb(
    path: str | os.PathLike[str],
    vertices: ArrayLike,
    faces: ArrayLike,
    *,
    face_rgb: ArrayLike,
    polylines: Sequence[Polyline] = (),
    node_names: Sequence[str] | None = None,
) -> Path:
    """Write the coloured mesh and polylines as a glTF 2.0 binary (GLB).

    The mesh is the node ``"mesh"``, indexed: a vertex is shared by the faces around it
    that have its colour, and split only where colours meet (``COLOR_0``), so the file
    is a few times smaller than one vertex per face corner. Each polyline is a node with
    a line primitive (mode 1, ``LINES``) coloured by ``COLOR_0``. Every buffer view says
    what it holds (``target``: vertex data or indices). Units are metres and +Y is up,
    as glTF expects.

    Parameters
    ----------
    path : path-like
        Destination ``.glb``; its folder must exist. Written atomically.
    vertices : array_like of float, shape (n, 3)
        Vertex positions in metres; must be finite.
    faces : array_like of int, shape (m, 3)
        Triangles as vertex indices in ``[0, n)``.
    face_rgb : array_like of float, shape (m, 3) or (3,)
        Colour of each face in ``[0, 1]`` (uint8 also accepted).
    polylines : sequence of tuple
        ``(points (k, 3), rgb (3,), closed[, width])`` as for :func:`render_png`
        (``width`` is ignored: glTF lines are one pixel wide).
    node_names : sequence of str or None
        One unique name per polyline, e.g. ``"skeleton_0"``, ``"section_0_3"``.
        ``None``: ``skeleton_<i>`` for open and ``section_<i>`` for closed polylines,
        counted separately.

    Returns
    -------
    pathlib.Path
        The resolved path written.

    Raises
    ------
    ValueError
        If an argument has the wrong shape, type or range (the message names it).
    """
    import trimesh
    from trimesh.path.entities import Line as _TrimeshLine

    line_entity: Any = _TrimeshLine  # Any: trimesh is untyped

    verts, tris, rgb = _check_mesh(vertices, faces, face_rgb)
    lines = _check_polylines(polylines)
    if node_names is None:
        names = _default_node_names(lines)
    else:
        if isinstance(node_names, str) or not isinstance(node_names, Sequence):
            raise ValueError("node_names must be a sequence of str, one per polyline, or None")
        names = list(node_names)
        if len(names) != len(lines):
            raise ValueError(
                f"node_names must have one name per polyline ({len(lines)}), got {len(names)}"
            )
        if not all(isinstance(name, str) and name for name in names):
            raise ValueError("node_names must be non-empty strings")
        if len(set(names)) != len(names) or _MESH_NODE in names:
            raise ValueError(f"node_names must be unique and not {_MESH_NODE!r}")

    rgba = np.empty((tris.shape[0], 4), dtype=np.uint8)
    rgba[:, :3] = np.clip(np.rint(rgb * 255.0), 0, 255)
    rgba[:, 3] = 255
    # One vertex per (position, colour) pair in use.
    colours, colour_of_face = np.unique(rgba, axis=0, return_inverse=True)
    corner = tris.astype(np.int64) * len(colours) + colour_of_face.reshape(-1, 1)
    keys, new_index = np.unique(corner.ravel(), return_inverse=True)
    mesh = trimesh.Trimesh(
        vertices=verts[keys // len(colours)],
        faces=new_index.reshape(-1, 3),
        vertex_colors=colours[keys % len(colours)],
        process=False,
    )
    scene: Any = trimesh.Scene()
    scene.add_geometry(mesh, node_name=_MESH_NODE, geom_name=_MESH_NODE)
    for line, name in zip(lines, names, strict=True):
        color = np.append(np.clip(np.rint(line.rgb * 255.0), 0, 255), 255).astype(np.uint8)
        n_pts = line.points.shape[0] - (1 if line.closed else 0)
        index = np.arange(n_pts)
        if line.closed:
            index = np.append(index, 0)
        path3d = trimesh.path.Path3D(
            entities=[line_entity(points=index, color=color)],
            vertices=line.points[:n_pts],
            process=False,
        )
        scene.add_geometry(path3d, node_name=name, geom_name=name)

    def _postprocess(tree: dict[str, Any]) -> None:
        _set_buffer_view_targets(tree)
        # Give primitives without a material (the vertex-coloured mesh) a matte one:
        # the glTF default material is fully metallic and renders dark in most viewers.
        materials = tree.setdefault("materials", [])
        index: int | None = None
        for gltf_mesh in tree.get("meshes", []):
            for prim in gltf_mesh.get("primitives", []):
                if "material" not in prim:
                    if index is None:
                        index = len(materials)
                        materials.append(_GLB_MESH_MATERIAL)
                    prim["material"] = index

    data = scene.export(file_type="glb", tree_postprocessor=_postprocess)
    written: Path = atomic_write_bytes(path, bytes(data))
    return written
