"""Procedurally generated test shapes whose tubular parts are known exactly.

Every shape is a closed, outward-oriented, 2-manifold, single-component triangle mesh in
metres (+Y up, right-handed) together with its ground truth: the genus and a tuple of
:class:`TrueTube` records (kind, radius, length, a dense axis polyline and the mask of the
faces a person would call that tube's). Tests run each shape at two or more resolutions;
the demo (``handhold`` CLI) analyses :func:`mug` by default.

Shapes
------
``protrusions``
    A sphere (radius 5 cm) with three capsule-ended cylinders of radii 6, 9 and 12 mm
    sticking out 40, 50 and 60 mm in different directions. Genus 0.
``mug``
    A 10 cm tall, 8 cm wide thin-walled cup (4 mm wall, 6 mm bottom, rounded rim) with a
    half-torus handle (tube radius 6 mm, centreline radius 3 cm). Genus 1.
``snake``
    A 40 cm long, 1 cm radius tube bent into a rising S (two helical arcs), capped by a
    hemisphere at both ends. Genus 0.
``holed_block``
    A 12 x 6 x 6 cm block with a vertical through-hole (radius 8 mm, a "tunnel") and a
    blind hole (radius 8 mm, 4 cm deep, a "well"). Genus 1.
``sphere``
    A geodesic sphere of radius 5 cm; no tubes. Genus 0.

Resolution
----------
Every shape function takes one keyword, ``edge_length`` (metres): no edge of the mesh is
longer than it. :data:`LEVEL_EDGE_LENGTH_M` maps the integer levels used by
:func:`all_shapes` to edge lengths (level 0 is coarse, level 1 fine). Generation is
deterministic: the same ``edge_length`` always gives the same arrays.

Meshing
-------
Surfaces are built parametrically from "rings" (closed loops of points) stitched together
by a zipper that takes the shorter diagonal (in ring parameter), with consecutive rings
staggered by half a step, so triangles are close to equilateral and every vertex lies
exactly on the true surface. Flat faces are tiled with staggered rows, or with rings that
blend a hole's circle into a square. Vertices that pieces share are merged (tolerance
1 nm), so there are no duplicates. Only the unions of a body with its tubes
(``protrusions``, ``mug``) go through manifold3d's CSG; its seams are the only place with
thin triangles, and they are cleaned up: needles are collapsed onto their end points and
obtuse "caps" on smooth parts are edge-flipped. Where a band joins rings of different
sizes (discs, caps, fillets) a quad diagonal can exceed the bound; manifold3d's
``refine_to_length`` then bisects just those edges and the new vertices are projected onto
the exact surface. The result: no edge longer than ``edge_length``, 99 % of triangles with
smallest angle above ~20 degrees, and every vertex on the true surface (seam vertices within
the chord sag, < 0.05 mm).

Face masks
----------
Each shape is a union or difference of *primitives* whose exact surfaces are known: the
body and one primitive per tube. After meshing, each face goes to the primitive whose exact
surface is nearest to the face's centroid (ties go to the body); a tube's ``face_mask`` is
the set of faces given to its primitive. The body surfaces are: ``protrusions``, the 5 cm
sphere; ``mug``, the cup's surface of revolution (distance measured to its profile in the
(radius, y) half-plane); ``holed_block``, the box's boundary. The tube surfaces are

* protrusion: points at distance ``radius_m`` from the segment joining a point buried in
  the body (half-way to the centre) to the centre of the hemispherical end cap, i.e. the
  exposed wall plus the cap;
* handle: points at distance ``radius_m`` from the handle's centreline extended by the
  2 mm straight stubs buried in the cup wall, i.e. the torus segment between the two
  attachment curves (plus the thin sliver of stub left outside the curved wall);
* snake: the whole surface (its mask is all faces);
* tunnel: points at distance ``radius_m`` from the hole's axis segment (the hole wall);
* well: the hole wall and its flat bottom disc.

Faces on a CSG seam may go either way. Every masked face's centroid lies within ~5 % of
``radius_m`` from the axis (only chord sag) and never further than ``1.05 * radius_m``.
"""

from __future__ import annotations

import importlib.util
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final, Protocol

import numpy as np
import numpy.typing as npt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from handhold.kinds import TUBE_KINDS, TubeKind

__all__ = [
    "AXIS_SAMPLE_SPACING_M",
    "LEVEL_EDGE_LENGTH_M",
    "MAX_EDGE_LENGTH_M",
    "MIN_EDGE_LENGTH_M",
    "SHAPES",
    "ShapeFunction",
    "SyntheticShape",
    "TrueTube",
    "all_shapes",
    "edge_length_for_level",
    "holed_block",
    "mug",
    "polyline_distance",
    "protrusions",
    "save_mug",
    "snake",
    "sphere",
]

FloatArray = npt.NDArray[np.float64]
IndexArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

# --------------------------------------------------------------------------------------
# Public constants
# --------------------------------------------------------------------------------------

LEVEL_EDGE_LENGTH_M: Final[tuple[float, ...]] = (0.004, 0.0025)
"""Maximum edge length (m) per resolution level. Level 0 (4 mm) still puts 10 segments
around the thinnest tube (6 mm radius) and builds every shape in well under 0.5 s; level 1
(2.5 mm) keeps every shape under ~40k faces and 3 s."""

MIN_EDGE_LENGTH_M: Final = 0.0005
"""Smallest accepted edge length (m): face counts grow as 1/L^2, and at 0.5 mm the mug
already has ~0.7 million faces."""
MAX_EDGE_LENGTH_M: Final = 0.008
"""Largest accepted edge length (m): beyond 8 mm the 6 mm tubes get fewer than 5 sides."""

AXIS_SAMPLE_SPACING_M: Final = 0.0005
"""Spacing (m) of the points of each TrueTube axis polyline: at 0.5 mm the polyline stays
within ~1 µm of the smooth axis (3 cm bend radius) and its length within 1e-5."""

# --------------------------------------------------------------------------------------
# Internal meshing constants
# --------------------------------------------------------------------------------------

_SPACING_SAFETY: Final = 0.95
"""Target point spacing as a fraction of the requested edge length: 5 % slack for
chord/diagonal rounding, so equal-size staggered rings meet the bound without refinement."""
_ROW_FACTOR: Final = math.sqrt(3.0) / 2.0
"""Ring-to-ring spacing as a fraction of the along-ring spacing: staggered rings at this
ratio give equilateral triangles."""
_DENSE_CURVE_SPACING_M: Final = 1e-4
"""Sampling (m) of the internal dense curves that rings are interpolated from (0.1 mm:
linear-interpolation sag below 1 µm even on the 2 mm radius of the mug's rim)."""
_MERGE_TOLERANCE_M: Final = 1e-9
"""Vertices of separately built pieces closer than this (m) are the same vertex."""
_KEEP_SEAM_BONUS: Final = math.radians(10.0)
"""When collapsing a seam needle, keeping the seam vertex counts as this much extra
smallest angle (radians): the crease stays exact unless the other choice is clearly
better."""
_SEAM_SHIFT_FRACTION: Final = 0.1
"""A seam vertex may be merged into a nearby off-seam vertex only if they are closer than
this fraction of the edge length: the crease then moves by less than the chord sag of a
6 mm tube (e.g. 0.4 mm at 4 mm edges)."""
_CAP_ANGLE: Final = math.radians(140.0)
"""Triangles with an angle above this (radians) are "caps" whose long edge gets flipped."""
_FLIP_MAX_DIHEDRAL: Final = math.radians(20.0)
"""An edge is flipped only between faces whose normals differ by less than this (radians),
so the flip stays on one smooth surface and never cuts a crease."""
_SHORT_EDGE_FRACTION: Final = 0.3
"""Edges shorter than this fraction of the edge length are collapsed after a boolean: the
parametric parts have none (their shortest edges are over 0.4 of it), so only the needles
along CSG seams are affected."""

# Protrusions (a sphere with three capsule-ended cylinders).
_PROTRUSION_BODY_RADIUS_M: Final = 0.05
"""Body sphere radius (m): a 10 cm ball, four times the largest protrusion's diameter."""
_PROTRUSION_SPECS: Final[tuple[tuple[float, float, tuple[float, float, float]], ...]] = (
    # (tube radius m, axis length outside the body m, direction)
    (0.006, 0.040, (1.0, 0.25, 0.15)),
    (0.009, 0.050, (-0.55, 0.75, 0.35)),
    (0.012, 0.060, (-0.25, -0.55, -0.8)),
)
"""Radius, length and direction of each protrusion: three different radii (6, 9, 12 mm,
all below a quarter of the body radius) and lengths, pointing > 90 degrees apart."""
_PROTRUSION_BURY_FRACTION: Final = 0.5
"""The protrusion cylinders start this fraction of the body radius from the centre, deep
enough that their buried flat end never reaches the body surface."""

# Mug.
_MUG_HEIGHT_M: Final = 0.10
"""Overall height (m) of the mug, base to rim."""
_MUG_OUTER_RADIUS_M: Final = 0.04
"""Outer radius (m): an 8 cm wide mug."""
_MUG_WALL_M: Final = 0.004
"""Side wall thickness (m); the rim is a half-round of this diameter."""
_MUG_BOTTOM_M: Final = 0.006
"""Bottom thickness (m)."""
_MUG_OUTER_FILLET_M: Final = 0.005
"""Radius (m) of the rounded edge between base and outer wall."""
_MUG_INNER_FILLET_M: Final = 0.004
"""Radius (m) of the rounded edge between the inner bottom and the inner wall."""
_MUG_HANDLE_TUBE_RADIUS_M: Final = 0.006
"""Handle tube radius (m): a 12 mm thick handle."""
_MUG_HANDLE_ARC_RADIUS_M: Final = 0.03
"""Handle centreline radius (m): a half circle leaving 24 mm of finger room."""
_MUG_HANDLE_CENTRE_Y_M: Final = 0.054
"""Height (m) of the handle arc's centre (on the outer wall): the handle spans
y = 18-90 mm, clear of the base fillet and of the rim."""
_MUG_HANDLE_STUB_M: Final = 0.002
"""Length (m) of the straight stubs that carry the handle tube into the wall: they end
mid-wall, so the flat stub ends stay inside the 4 mm wall (never reach the cavity)."""

# Snake.
_SNAKE_TUBE_RADIUS_M: Final = 0.01
"""Snake tube radius (m)."""
_SNAKE_AXIS_LENGTH_M: Final = 0.40
"""Snake axis length (m), between the centres of its two end caps."""
_SNAKE_BEND_RADIUS_M: Final = 0.07
"""Horizontal radius (m) of each of the two arcs of the S. With the rise, the axis's
curvature radius is about 7.3 cm, over seven tube radii."""
_SNAKE_RISE_M: Final = 0.08
"""Vertical rise (m) of the axis from one end to the other (a gentle helix-like climb)."""

# Holed block.
_BLOCK_HALF_SIZE_M: Final = (0.06, 0.03, 0.03)
"""Half extents (m) of the block along x, y, z: a 12 x 6 x 6 cm block."""
_BLOCK_HOLE_RADIUS_M: Final = 0.008
"""Radius (m) of both holes."""
_BLOCK_TUNNEL_X_M: Final = -0.03
"""x (m) of the vertical through-hole's axis (z = 0): the centre of the block's left half."""
_BLOCK_WELL_X_M: Final = 0.03
"""x (m) of the blind hole's axis (z = 0): centre of the right half, 44 mm from the tunnel
wall."""
_BLOCK_WELL_DEPTH_M: Final = 0.04
"""Depth (m) of the blind hole from the top face; 2 cm of material remain below it."""

# Sphere.
_SPHERE_RADIUS_M: Final = 0.05
"""Radius (m) of the plain sphere."""


# --------------------------------------------------------------------------------------
# Data classes
# --------------------------------------------------------------------------------------


def _frozen_array(array: npt.ArrayLike, dtype: npt.DTypeLike) -> npt.NDArray[np.generic]:
    out = np.array(array, dtype=dtype, copy=True)
    out.flags.writeable = False
    return out


@dataclass(frozen=True, eq=False)
class TrueTube:
    """Ground truth for one tubular part of a :class:`SyntheticShape`.

    Parameters
    ----------
    kind : str
        One of :data:`handhold.kinds.TUBE_KINDS`.
    radius_m : float
        Tube radius (m).
    length_m : float
        Length (m) of the axis polyline (``axis``). For a protrusion the axis runs from
        where it leaves the body surface to the centre of the end cap, so the tip lies
        ``radius_m`` beyond its end; for the snake it joins the two cap centres.
    axis : ndarray, shape (k, 3), float64
        The true axis, sampled every :data:`AXIS_SAMPLE_SPACING_M` or closer.
    face_mask : ndarray, shape (m,), bool
        Faces of the shape that belong to this tube (see the module docstring).

    Arrays are copied and made read-only.
    """

    kind: TubeKind
    radius_m: float
    length_m: float
    axis: FloatArray
    face_mask: BoolArray

    def __post_init__(self) -> None:
        if self.kind not in TUBE_KINDS:
            raise ValueError(f"unknown tube kind {self.kind!r}; expected one of {TUBE_KINDS}")
        axis = _frozen_array(self.axis, np.float64)
        mask = _frozen_array(self.face_mask, np.bool_)
        if axis.ndim != 2 or axis.shape[1] != 3 or axis.shape[0] < 2:
            raise ValueError(f"axis must have shape (k >= 2, 3), got {axis.shape}")
        if mask.ndim != 1:
            raise ValueError(f"face_mask must be 1-D, got shape {mask.shape}")
        if not (self.radius_m > 0.0 and self.length_m > 0.0):
            raise ValueError("radius_m and length_m must be positive")
        object.__setattr__(self, "axis", axis)
        object.__setattr__(self, "face_mask", mask)


@dataclass(frozen=True, eq=False)
class SyntheticShape:
    """A generated test mesh with its known tubular parts.

    Parameters
    ----------
    name : str
        Registry name (a key of :data:`SHAPES`).
    vertices : ndarray, shape (n, 3), float64
        Vertex positions (m); no two coincide.
    faces : ndarray, shape (m, 3), int64
        Vertex indices of each triangle, counter-clockwise seen from outside.
    tubes : tuple of TrueTube
        The tubular parts; each ``face_mask`` has length ``m``.
    genus : int
        Genus of the closed surface (Euler characteristic ``2 - 2 * genus``).
    edge_length_m : float
        The requested maximum edge length (m) the mesh was built for.

    Arrays are copied and made read-only.
    """

    name: str
    vertices: FloatArray
    faces: IndexArray
    tubes: tuple[TrueTube, ...]
    genus: int
    edge_length_m: float = math.nan

    def __post_init__(self) -> None:
        vertices = _frozen_array(self.vertices, np.float64)
        faces = _frozen_array(self.faces, np.int64)
        if vertices.ndim != 2 or vertices.shape[1] != 3:
            raise ValueError(f"vertices must have shape (n, 3), got {vertices.shape}")
        if faces.ndim != 2 or faces.shape[1] != 3:
            raise ValueError(f"faces must have shape (m, 3), got {faces.shape}")
        if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
            raise ValueError("faces index outside the vertex array")
        for tube in self.tubes:
            if tube.face_mask.shape != (len(faces),):
                raise ValueError("a tube's face_mask does not match the number of faces")
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "faces", faces)
        object.__setattr__(self, "tubes", tuple(self.tubes))

    def to_trimesh(self) -> object:
        """Return the mesh as a ``trimesh.Trimesh`` (``process=False``: arrays as stored)."""
        import trimesh

        return trimesh.Trimesh(
            vertices=np.array(self.vertices), faces=np.array(self.faces), process=False
        )


class ShapeFunction(Protocol):
    """Signature of every shape generator in :data:`SHAPES`."""

    def __call__(self, *, edge_length: float = ...) -> SyntheticShape: ...


# --------------------------------------------------------------------------------------
# Geometry helpers
# --------------------------------------------------------------------------------------


def polyline_distance(
    points: npt.ArrayLike, polyline: npt.ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Distance from points to a polyline, and the arc length of the nearest point.

    Parameters
    ----------
    points : array_like, shape (p, 3), float
        Query points.
    polyline : array_like, shape (k, 3), float, k >= 2
        Polyline vertices, in order.

    Returns
    -------
    distance : ndarray, shape (p,), float64
        Euclidean distance to the nearest point of the polyline.
    arclength : ndarray, shape (p,), float64
        Arc length from ``polyline[0]`` to that nearest point, in ``[0, length]``.

    Notes
    -----
    Candidate segments are those touching the 8 polyline vertices nearest to each point,
    which is exact for polylines sampled densely compared with the distances involved (as
    the TrueTube axes are) and for single segments.

    Examples
    --------
    >>> d, s = polyline_distance([[0.5, 1.0, 0.0]], [[0, 0, 0], [1, 0, 0]])
    >>> float(d[0]), float(s[0])
    (1.0, 0.5)
    """
    distance, arclength, _ = _polyline_nearest(points, polyline)
    return distance, arclength


def _polyline_nearest(
    points: npt.ArrayLike, polyline: npt.ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`polyline_distance` plus the nearest points themselves, shape (p, 3)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    line = np.asarray(polyline, dtype=np.float64).reshape(-1, 3)
    if len(line) < 2:
        raise ValueError("a polyline needs at least two points")
    seg_start = line[:-1]
    seg_vec = line[1:] - line[:-1]
    seg_len2 = np.einsum("ij,ij->i", seg_vec, seg_vec)
    seg_len = np.sqrt(seg_len2)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    k = min(8, len(line))
    _, nearest = cKDTree(line).query(pts, k=k)
    nearest = np.asarray(nearest, dtype=np.int64).reshape(len(pts), k)
    n_seg = len(seg_vec)
    candidates = np.concatenate(
        [np.clip(nearest - 1, 0, n_seg - 1), np.clip(nearest, 0, n_seg - 1)], axis=1
    )
    best_d2 = np.full(len(pts), np.inf)
    best_s = np.zeros(len(pts))
    best_foot = np.zeros_like(pts)
    safe_len2 = np.where(seg_len2 > 0.0, seg_len2, 1.0)
    for col in range(candidates.shape[1]):
        seg = candidates[:, col]
        rel = pts - seg_start[seg]
        t = np.einsum("ij,ij->i", rel, seg_vec[seg]) / safe_len2[seg]
        t = np.where(seg_len2[seg] > 0.0, np.clip(t, 0.0, 1.0), 0.0)
        foot = seg_start[seg] + t[:, None] * seg_vec[seg]
        d2 = np.einsum("ij,ij->i", pts - foot, pts - foot)
        better = d2 < best_d2
        best_d2 = np.where(better, d2, best_d2)
        best_s = np.where(better, cum[seg] + t * seg_len[seg], best_s)
        best_foot = np.where(better[:, None], foot, best_foot)
    return np.sqrt(best_d2), best_s, best_foot


def _unit(v: npt.ArrayLike) -> FloatArray:
    a = np.asarray(v, dtype=np.float64)
    return np.asarray(a / np.linalg.norm(a, axis=-1, keepdims=True), dtype=np.float64)


def _polyline_length(line: FloatArray) -> float:
    return float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum())


def _resample(line: FloatArray, spacing: float) -> FloatArray:
    """Resample a polyline at equal arc-length steps no longer than ``spacing``."""
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(1, math.ceil(cum[-1] / spacing))
    s = np.linspace(0.0, cum[-1], n + 1)
    return np.stack([np.interp(s, cum, line[:, c]) for c in range(line.shape[1])], axis=1)


class _Curve:
    """A smooth curve given by a dense polyline: positions and unit tangents by arc length."""

    def __init__(self, dense: FloatArray) -> None:
        self.points = np.asarray(dense, dtype=np.float64)
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        self.cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self.cum[-1])
        tangents = np.gradient(self.points, self.cum, axis=0)
        self.tangents = _unit(tangents)
        turning = np.arccos(
            np.clip(np.einsum("ij,ij->i", self.tangents[:-1], self.tangents[1:]), -1.0, 1.0)
        )
        self.max_curvature = float(np.max(turning / np.maximum(seg, 1e-300))) if len(seg) else 0.0

    def at(self, s: FloatArray) -> tuple[FloatArray, FloatArray]:
        pos = np.stack([np.interp(s, self.cum, self.points[:, c]) for c in range(3)], axis=1)
        tan = np.stack([np.interp(s, self.cum, self.tangents[:, c]) for c in range(3)], axis=1)
        return pos, _unit(tan)


def _perpendicular(t: FloatArray) -> FloatArray:
    """A unit vector perpendicular to the unit vector ``t``."""
    helper = np.eye(3)[int(np.argmin(np.abs(t)))]
    return _unit(np.cross(t, helper))


def _rotation_minimizing_normals(x: FloatArray, t: FloatArray, n0: FloatArray) -> FloatArray:
    """Double-reflection rotation-minimizing frame (Wang et al. 2008): normals along x."""
    normals = np.empty_like(x)
    normals[0] = n0
    for i in range(len(x) - 1):
        v1 = x[i + 1] - x[i]
        c1 = float(v1 @ v1)
        if c1 < 1e-300:
            normals[i + 1] = normals[i]
            continue
        r_l = normals[i] - (2.0 / c1) * float(v1 @ normals[i]) * v1
        t_l = t[i] - (2.0 / c1) * float(v1 @ t[i]) * v1
        v2 = t[i + 1] - t_l
        c2 = float(v2 @ v2)
        nxt = r_l - (2.0 / c2) * float(v2 @ r_l) * v2 if c2 > 1e-300 else r_l
        nxt = nxt - float(nxt @ t[i + 1]) * t[i + 1]
        normals[i + 1] = nxt / np.linalg.norm(nxt)
    return normals


# --------------------------------------------------------------------------------------
# Ring stitching
# --------------------------------------------------------------------------------------


@dataclass
class _Ring:
    """Points of one ring (closed loop) or row (open) with their parameters in [0, 1)."""

    points: FloatArray
    params: FloatArray


def _stitch_closed(ia: IndexArray, ua: FloatArray, ib: IndexArray, ub: FloatArray) -> IndexArray:
    """Triangulate the band between two closed rings (either may be a single pole point).

    ``ua``/``ub`` are cyclic parameters in [0, 1) (e.g. angle / 2 pi) increasing along each
    ring. With A the first ring, B the next, ``e_u`` the direction of increasing
    parameter and ``e_ab`` the direction from A to B, the triangles' normals point along
    ``e_u x e_ab``. The zipper advances along the ring whose next edge midpoint comes
    first, which is the shorter-diagonal choice in parameter space.
    """
    na, nb = len(ia), len(ib)
    if na == 1 and nb == 1:
        raise ValueError("cannot stitch two poles")
    if na == 1:
        j = np.arange(nb)
        return np.stack([np.full(nb, ia[0]), ib[(j + 1) % nb], ib[j]], axis=1)
    if nb == 1:
        i = np.arange(na)
        return np.stack([ia[i], ia[(i + 1) % na], np.full(na, ib[0])], axis=1)
    ka = (ua - ua[0]) % 1.0
    d = ((ub - ua[0] + 0.5) % 1.0) - 0.5
    j0 = int(np.argmin(np.abs(d)))
    roll = (j0 + np.arange(nb)) % nb
    kb = d[j0] + ((ub[roll] - ub[j0]) % 1.0)
    ka_ext = np.append(ka, 1.0)
    kb_ext = np.append(kb, kb[0] + 1.0)
    keys = np.concatenate([(ka_ext[:-1] + ka_ext[1:]) / 2.0, (kb_ext[:-1] + kb_ext[1:]) / 2.0])
    is_a = np.concatenate([np.ones(na, bool), np.zeros(nb, bool)])[np.argsort(keys, kind="stable")]
    i_before = np.cumsum(is_a) - is_a
    j_before = np.cumsum(~is_a) - (~is_a)
    a_cur = ia[i_before % na]
    a_next = ia[(i_before + 1) % na]
    b_cur = ib[roll[j_before % nb]]
    b_next = ib[roll[(j_before + 1) % nb]]
    second = np.where(is_a, a_next, b_next)
    return np.stack([a_cur, second, b_cur], axis=1)


def _stitch_open(ia: IndexArray, ua: FloatArray, ib: IndexArray, ub: FloatArray) -> IndexArray:
    """Triangulate the strip between two open rows that share their end parameters.

    Same orientation rule and diagonal choice as :func:`_stitch_closed`.
    """
    na, nb = len(ia), len(ib)
    keys = np.concatenate([(ua[:-1] + ua[1:]) / 2.0, (ub[:-1] + ub[1:]) / 2.0])
    is_a = np.concatenate([np.ones(na - 1, bool), np.zeros(nb - 1, bool)])
    is_a = is_a[np.argsort(keys, kind="stable")]
    i_before = np.cumsum(is_a) - is_a
    j_before = np.cumsum(~is_a) - (~is_a)
    second = np.where(
        is_a, ia[np.minimum(i_before + 1, na - 1)], ib[np.minimum(j_before + 1, nb - 1)]
    )
    return np.stack([ia[i_before], second, ib[j_before]], axis=1)


class _Builder:
    """Accumulates pieces (vertices + faces), orients each piece and merges shared vertices."""

    def __init__(self) -> None:
        self._points: list[FloatArray] = []
        self._faces: list[IndexArray] = []
        self._count = 0

    def add_rings(
        self,
        rings: Sequence[_Ring],
        *,
        closed: bool,
        outward: Callable[[FloatArray], FloatArray] | None = None,
    ) -> None:
        """Add the surface stitched through ``rings`` in order.

        ``outward`` maps face centroids (f, 3) to vectors that should point out of the
        solid; the piece is flipped as a whole if most face normals disagree.
        """
        offsets = []
        for ring in rings:
            offsets.append(self._count)
            self._points.append(np.asarray(ring.points, dtype=np.float64))
            self._count += len(ring.points)
        stitch = _stitch_closed if closed else _stitch_open
        piece = []
        for k in range(len(rings) - 1):
            a, b = rings[k], rings[k + 1]
            ia = offsets[k] + np.arange(len(a.points), dtype=np.int64)
            ib = offsets[k + 1] + np.arange(len(b.points), dtype=np.int64)
            piece.append(stitch(ia, a.params, ib, b.params))
        faces = np.concatenate(piece).astype(np.int64)
        if outward is not None:
            pts = np.concatenate(self._points)
            tri = pts[faces]
            normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            expected = outward(tri.mean(axis=1))
            if float(np.einsum("ij,ij->i", normals, expected).sum()) < 0.0:
                faces = faces[:, ::-1].copy()
        self._faces.append(faces)

    def mesh(self) -> tuple[FloatArray, IndexArray]:
        """Merged vertices (n, 3) and faces (m, 3); pieces closer than the tolerance merge."""
        return _merge_vertices(np.concatenate(self._points), np.concatenate(self._faces))


def _merge_vertices(points: FloatArray, faces: IndexArray) -> tuple[FloatArray, IndexArray]:
    pairs = cKDTree(points).query_pairs(_MERGE_TOLERANCE_M, output_type="ndarray")
    n = len(points)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    # Representative = first vertex of each component, in first-seen order.
    _, first = np.unique(labels, return_index=True)
    order = np.argsort(first)
    new_id = np.empty(len(first), dtype=np.int64)
    new_id[order] = np.arange(len(first))
    remap = new_id[labels]
    merged_faces = remap[faces]
    vertices = points[np.sort(first)]
    degenerate = (
        (merged_faces[:, 0] == merged_faces[:, 1])
        | (merged_faces[:, 1] == merged_faces[:, 2])
        | (merged_faces[:, 0] == merged_faces[:, 2])
    )
    if degenerate.any():
        raise RuntimeError(f"{int(degenerate.sum())} degenerate faces after merging vertices")
    return vertices, merged_faces


def _ring_count(circumference: float, spacing: float) -> int:
    return max(3, math.ceil(circumference / spacing))


def _circle_ring(
    centre: FloatArray, u: FloatArray, v: FloatArray, radius: float, n: int, offset: float
) -> _Ring:
    """``n`` points ``centre + radius (cos a u + sin a v)``, a = 2 pi (i + offset) / n."""
    frac = (np.arange(n) + offset) / n
    ang = 2.0 * np.pi * frac
    pts = centre + radius * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)
    return _Ring(pts, frac % 1.0)


def _pole(point: FloatArray) -> _Ring:
    return _Ring(np.asarray(point, dtype=np.float64).reshape(1, 3), np.zeros(1))


# --------------------------------------------------------------------------------------
# Parametric primitives
# --------------------------------------------------------------------------------------


def _tube_rings(curve: _Curve, radius: float, spacing: float, caps: tuple[str, str]) -> list[_Ring]:
    """Rings of a tube of ``radius`` swept along ``curve``, with end caps.

    ``caps`` gives the start and end cap: ``"hemi"`` (hemisphere) or ``"flat"`` (disc).
    Rings are staggered by half a step; the axial step shrinks with curvature so the
    outside of bends keeps edges below ``spacing``.
    """
    n = _ring_count(2.0 * np.pi * radius, spacing)
    row = spacing * _ROW_FACTOR
    axial_step = row / (1.0 + radius * curve.max_curvature)
    m = max(1, math.ceil(curve.length / axial_step))
    s = np.linspace(0.0, curve.length, m + 1)
    x, t = curve.at(s)
    normals = _rotation_minimizing_normals(x, t, _perpendicular(t[0]))
    binormals = np.cross(t, normals)

    def cap(end: int, kind: str) -> list[_Ring]:
        centre, tangent = x[end], t[end] * (1.0 if end == -1 else -1.0)
        u, v = normals[end], binormals[end]
        rings: list[_Ring] = []
        if kind == "hemi":
            q = max(2, math.ceil(0.5 * np.pi * radius / row))
            for j in range(1, q):
                phi = 0.5 * np.pi * j / q
                rr = radius * math.cos(phi)
                c = centre + radius * math.sin(phi) * tangent
                rings.append(
                    _circle_ring(c, u, v, rr, _ring_count(2 * np.pi * rr, spacing), 0.5 * (j % 2))
                )
            rings.append(_pole(centre + radius * tangent))
        elif kind == "flat":
            q = max(2, math.ceil(radius / row))
            for j in range(1, q):
                rr = radius * (1.0 - j / q)
                rings.append(
                    _circle_ring(
                        centre, u, v, rr, _ring_count(2 * np.pi * rr, spacing), 0.5 * (j % 2)
                    )
                )
            rings.append(_pole(centre))
        else:
            raise ValueError(f"unknown cap {kind!r}")
        return rings

    body = [
        _circle_ring(x[k], normals[k], binormals[k], radius, n, 0.5 * (k % 2)) for k in range(m + 1)
    ]
    return cap(0, caps[0])[::-1] + body + cap(-1, caps[1])


def _revolution_rings(profile: FloatArray, spacing: float) -> list[_Ring]:
    """Rings of the surface made by turning a (radius, y) profile about the +Y axis.

    ``profile`` (k, 2) must start and end on the axis (radius 0); those become poles.
    Points are ``(r cos a, y, -r sin a)``; the returned surface's outward side is decided
    by the caller.
    """
    pts = _resample(profile, spacing * _ROW_FACTOR)
    rings: list[_Ring] = []
    for k, (r, y) in enumerate(pts):
        if k in (0, len(pts) - 1):
            rings.append(_pole(np.array([0.0, y, 0.0])))
            continue
        rings.append(
            _circle_ring(
                np.array([0.0, y, 0.0]),
                np.array([1.0, 0.0, 0.0]),
                np.array([0.0, 0.0, -1.0]),
                float(r),
                _ring_count(2.0 * np.pi * float(r), spacing),
                0.5 * (k % 2),
            )
        )
    return rings


def _geodesic_sphere(
    centre: FloatArray, radius: float, spacing: float
) -> tuple[FloatArray, IndexArray]:
    """Class-I geodesic sphere: each icosahedron face split into f x f, projected.

    The frequency f is the smallest whose longest edge is at most ``spacing``.
    """
    phi = (1.0 + math.sqrt(5.0)) / 2.0
    ico_v = _unit(
        np.array(
            [[-1, phi, 0], [1, phi, 0], [-1, -phi, 0], [1, -phi, 0],
             [0, -1, phi], [0, 1, phi], [0, -1, -phi], [0, 1, -phi],
             [phi, 0, -1], [phi, 0, 1], [-phi, 0, -1], [-phi, 0, 1]],
            dtype=np.float64,
        )
    )  # fmt: skip
    ico_f = np.array(
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
         [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
         [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
         [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]],
        dtype=np.int64,
    )  # fmt: skip
    freq = max(1, math.floor(1.0515 * radius / spacing))
    while True:
        ii, jj = np.meshgrid(np.arange(freq + 1), np.arange(freq + 1), indexing="ij")
        keep = ii + jj <= freq
        ii, jj = ii[keep], jj[keep]
        local = -np.ones((freq + 1, freq + 1), dtype=np.int64)
        local[ii, jj] = np.arange(len(ii))
        a0, a1, a2 = ico_v[ico_f[:, 0]], ico_v[ico_f[:, 1]], ico_v[ico_f[:, 2]]
        bary_i = ii / freq
        bary_j = jj / freq
        pts = (
            a0[:, None, :]
            + bary_i[None, :, None] * (a1 - a0)[:, None, :]
            + bary_j[None, :, None] * (a2 - a0)[:, None, :]
        )
        pts = _unit(pts).reshape(-1, 3)
        tris = []
        for i in range(freq):
            for j in range(freq - i):
                tris.append((local[i, j], local[i + 1, j], local[i, j + 1]))
                if i + j + 1 < freq:
                    tris.append((local[i + 1, j], local[i + 1, j + 1], local[i, j + 1]))
        tri_local = np.array(tris, dtype=np.int64)
        per_face = len(ii)
        faces = (tri_local[None, :, :] + per_face * np.arange(20)[:, None, None]).reshape(-1, 3)
        vertices, faces = _merge_vertices(pts, faces)
        if _max_edge(vertices * radius, faces) <= spacing:
            return centre + radius * vertices, faces
        freq += 1


def _max_edge(vertices: FloatArray, faces: IndexArray) -> float:
    tri = vertices[faces]
    lengths = np.linalg.norm(tri - np.roll(tri, -1, axis=1), axis=2)
    return float(lengths.max())


# --------------------------------------------------------------------------------------
# CSG and post-processing
# --------------------------------------------------------------------------------------


class _Surface(Protocol):
    """The exact surface of one primitive a shape is built from."""

    def distance(self, points: FloatArray) -> FloatArray:
        """Unsigned distance (p,) from points (p, 3) to the surface."""
        ...

    def project(self, points: FloatArray) -> FloatArray:
        """Nearest surface points (p, 3) of points (p, 3)."""
        ...


@dataclass(frozen=True)
class _SphereSurface:
    centre: FloatArray
    radius: float

    def distance(self, points: FloatArray) -> FloatArray:
        distance = np.abs(np.linalg.norm(points - self.centre, axis=1) - self.radius)
        return np.asarray(distance, dtype=np.float64)

    def project(self, points: FloatArray) -> FloatArray:
        return np.asarray(self.centre + self.radius * _unit(points - self.centre), dtype=np.float64)


@dataclass(frozen=True)
class _TubeSurface:
    """Points at distance ``radius`` from a polyline (a swept tube with round ends)."""

    axis: FloatArray
    radius: float

    def distance(self, points: FloatArray) -> FloatArray:
        d, _, _ = _polyline_nearest(points, self.axis)
        return np.abs(d - self.radius)

    def project(self, points: FloatArray) -> FloatArray:
        _, _, foot = _polyline_nearest(points, self.axis)
        return np.asarray(foot + self.radius * _unit(points - foot), dtype=np.float64)


@dataclass(frozen=True)
class _RevolutionSurface:
    """The surface swept by a (radius, y) profile turning about the +Y axis."""

    profile: FloatArray

    def _nearest(self, points: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        radial = np.hypot(points[:, 0], points[:, 2])
        flat = np.column_stack([radial, points[:, 1], np.zeros(len(points))])
        line = np.column_stack([self.profile, np.zeros(len(self.profile))])
        d, _, foot = _polyline_nearest(flat, line)
        return d, radial, foot

    def distance(self, points: FloatArray) -> FloatArray:
        return self._nearest(points)[0]

    def project(self, points: FloatArray) -> FloatArray:
        _, radial, foot = self._nearest(points)
        scale = foot[:, 0] / np.maximum(radial, 1e-300)
        return np.column_stack([points[:, 0] * scale, foot[:, 1], points[:, 2] * scale])


@dataclass(frozen=True)
class _BoxSurface:
    """The boundary of the axis-aligned box ``|x_i| <= half_size_i``."""

    half_size: FloatArray

    def distance(self, points: FloatArray) -> FloatArray:
        gap = self.half_size - np.abs(points)
        inside = np.min(gap, axis=1)
        outside = np.linalg.norm(np.maximum(-gap, 0.0), axis=1)
        return np.asarray(np.where(inside >= 0.0, inside, outside), dtype=np.float64)

    def project(self, points: FloatArray) -> FloatArray:
        out = np.clip(points, -self.half_size, self.half_size)
        gap = self.half_size - np.abs(out)
        face = np.argmin(gap, axis=1)
        rows = np.arange(len(out))
        out[rows, face] = np.copysign(self.half_size[face], points[rows, face])
        return out


@dataclass(frozen=True)
class _WellSurface:
    """Wall and bottom of a vertical blind hole: radius, mouth height, depth, axis x/z."""

    x: float
    z: float
    radius: float
    top: float
    depth: float

    def _parts(self, points: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        rho = np.hypot(points[:, 0] - self.x, points[:, 2] - self.z)
        depth = self.top - points[:, 1]
        wall = np.hypot(rho - self.radius, depth - np.clip(depth, 0.0, self.depth))
        bottom = np.hypot(depth - self.depth, np.maximum(rho - self.radius, 0.0))
        return rho, depth, wall, bottom

    def distance(self, points: FloatArray) -> FloatArray:
        _, _, wall, bottom = self._parts(points)
        return np.minimum(wall, bottom)

    def project(self, points: FloatArray) -> FloatArray:
        rho, depth, wall, bottom = self._parts(points)
        direction = np.column_stack([points[:, 0] - self.x, points[:, 2] - self.z])
        direction = direction / np.maximum(rho, 1e-300)[:, None]
        on_wall = wall <= bottom
        new_rho = np.where(on_wall, self.radius, np.minimum(rho, self.radius))
        new_depth = np.where(on_wall, np.clip(depth, 0.0, self.depth), self.depth)
        return np.column_stack(
            [
                self.x + new_rho * direction[:, 0],
                self.top - new_depth,
                self.z + new_rho * direction[:, 1],
            ]
        )


def _nearest_surface(points: FloatArray, surfaces: Sequence[_Surface]) -> IndexArray:
    """Index of the surface nearest to each point (ties: the lowest index, the body)."""
    distances = np.stack([srf.distance(points) for srf in surfaces], axis=1)
    return np.asarray(np.argmin(distances, axis=1), dtype=np.int64)


def _to_manifold(vertices: FloatArray, faces: IndexArray) -> object:
    import manifold3d

    solid = manifold3d.Manifold(
        manifold3d.Mesh64(
            vert_properties=np.ascontiguousarray(vertices, dtype=np.float64),
            tri_verts=np.ascontiguousarray(faces, dtype=np.uint64),
        )
    )
    if solid.is_empty():
        raise RuntimeError(f"manifold3d rejected a mesh: {solid.status()}")
    return solid


def _union(
    parts: Sequence[tuple[FloatArray, IndexArray]],
) -> tuple[FloatArray, IndexArray, BoolArray]:
    """Union of closed, outward-oriented meshes with manifold3d.

    Returns the vertices (n, 3), faces (m, 3) and a mask (n,) of the vertices the boolean
    created (those on the intersection curves).
    """
    import manifold3d

    solids = [_to_manifold(v, f) for v, f in parts]
    result = manifold3d.Manifold.batch_boolean(solids, manifold3d.OpType.Add)
    vertices, faces = _from_manifold(result)
    dist, _ = cKDTree(np.concatenate([v for v, _ in parts])).query(vertices)
    return vertices, faces, dist > _MERGE_TOLERANCE_M


def _triangle_min_angle(tri: FloatArray) -> FloatArray:
    """Smallest interior angle (radians) of each triangle (t, 3, 3)."""
    worst = np.full(len(tri), np.pi)
    for i in range(3):
        u = tri[:, (i + 1) % 3] - tri[:, i]
        v = tri[:, (i + 2) % 3] - tri[:, i]
        cos = np.einsum("ij,ij->i", u, v) / np.maximum(
            np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1), 1e-300
        )
        worst = np.minimum(worst, np.arccos(np.clip(cos, -1.0, 1.0)))
    return worst


def _collapse_short_edges(
    vertices: FloatArray,
    faces: IndexArray,
    keep: BoolArray,
    min_length: float,
    max_length: float,
    max_seam_shift: float,
) -> tuple[FloatArray, IndexArray, BoolArray]:
    """Collapse edges shorter than ``min_length`` (the needles a boolean leaves on its seams).

    An edge is collapsed onto one of its end points (so every vertex stays where it was
    built, on the true surfaces), preferring to keep a ``keep`` vertex (a seam vertex, so
    the crease stays exact) unless dropping it gives a much better triangle; a seam vertex
    is only ever dropped onto a non-seam vertex closer than ``max_seam_shift``, which bounds
    how far the crease moves. A collapse is done only if it keeps the mesh 2-manifold (link
    condition), flips no face (normals turn < 60 degrees), creates no edge longer than
    ``max_length`` and raises the smallest angle of the faces involved.
    """
    tri_edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges = np.unique(np.sort(tri_edges, axis=1), axis=0)
    lengths = np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)
    short = np.argsort(lengths)[: int(np.count_nonzero(lengths < min_length))]
    if len(short) == 0:
        return vertices, faces, keep
    faces = faces.copy()
    alive = np.ones(len(faces), dtype=bool)
    removed = np.zeros(len(vertices), dtype=bool)
    touched = set(edges[short].ravel().tolist())
    vert_faces: dict[int, set[int]] = {v: set() for v in touched}
    for f in np.nonzero(np.isin(faces, list(touched)).any(axis=1))[0].tolist():
        for v in faces[f].tolist():
            if v in vert_faces:
                vert_faces[v].add(f)

    def faces_of(v: int) -> set[int]:
        if v not in vert_faces:
            vert_faces[v] = set(np.nonzero((faces == v).any(axis=1) & alive)[0].tolist())
        return vert_faces[v]

    for u, v in edges[short].tolist():
        if removed[u] or removed[v]:
            continue
        fu, fv = faces_of(u), faces_of(v)
        shared = fu & fv
        if len(shared) != 2:
            continue
        opposite = set(faces[list(shared)].ravel().tolist()) - {u, v}
        ring_u = set(faces[list(fu)].ravel().tolist()) - {u}
        ring_v = set(faces[list(fv)].ravel().tolist()) - {v}
        if (ring_u & ring_v) != opposite:
            continue
        best: tuple[float, int, int, list[int], IndexArray] | None = None
        length = float(np.linalg.norm(vertices[u] - vertices[v]))
        for kept, dropped in ((u, v), (v, u)):
            if keep[dropped] and not keep[kept] and length > max_seam_shift:
                continue
            moved = [f for f in faces_of(dropped) if f not in shared]
            new = faces[moved].copy()
            new[new == dropped] = kept
            old_tri, new_tri = vertices[faces[moved]], vertices[new]
            n_old = np.cross(old_tri[:, 1] - old_tri[:, 0], old_tri[:, 2] - old_tri[:, 0])
            n_new = np.cross(new_tri[:, 1] - new_tri[:, 0], new_tri[:, 2] - new_tri[:, 0])
            cos = np.einsum("ij,ij->i", _unit(n_old), _unit(n_new))
            if not np.all(cos > 0.5):
                continue
            if _max_edge(vertices, new) > max_length:
                continue
            before = float(_triangle_min_angle(vertices[faces[list(shared) + moved]]).min())
            quality = float(_triangle_min_angle(new_tri).min())
            score = quality + (_KEEP_SEAM_BONUS if keep[kept] and not keep[dropped] else 0.0)
            if quality > before and (best is None or score > best[0]):
                best = (score, kept, dropped, moved, new)
        if best is None:
            continue
        _, kept, dropped, moved, new = best
        faces[moved] = new
        for f in shared:
            alive[f] = False
        faces_of(kept).update(moved)
        faces_of(kept).difference_update(shared)
        for o in opposite:
            faces_of(o).difference_update(shared)
        vert_faces[dropped] = set()
        removed[dropped] = True
    faces = faces[alive]
    used = np.unique(faces)
    remap = -np.ones(len(vertices), dtype=np.int64)
    remap[used] = np.arange(len(used))
    return vertices[used], remap[faces], keep[used]


def _flip_caps(vertices: FloatArray, faces: IndexArray) -> IndexArray:
    """Flip the long edge of "cap" slivers (an angle above :data:`_CAP_ANGLE`).

    A flip is done only if the two faces sharing the edge are nearly coplanar (normals
    within :data:`_FLIP_MAX_DIHEDRAL`, so creases are not cut), the new diagonal is not
    already an edge, and the pair's smallest angle grows.
    """

    def angles(tri: FloatArray) -> FloatArray:
        out = np.empty((len(tri), 3))
        for i in range(3):
            u = tri[:, (i + 1) % 3] - tri[:, i]
            v = tri[:, (i + 2) % 3] - tri[:, i]
            cos = np.einsum("ij,ij->i", u, v) / np.maximum(
                np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1), 1e-300
            )
            out[:, i] = np.arccos(np.clip(cos, -1.0, 1.0))
        return out

    faces = faces.copy()
    ang = angles(vertices[faces])
    for f in np.nonzero(ang.max(axis=1) > _CAP_ANGLE)[0].tolist():
        tri = faces[f]
        corner = int(np.argmax(angles(vertices[tri][None])[0]))
        c, a, b = int(tri[corner]), int(tri[(corner + 1) % 3]), int(tri[(corner + 2) % 3])
        # f is (c, a, b): directed edge a -> b; its neighbour holds b -> a.
        nbr = np.nonzero(
            ((faces[:, 0] == b) & (faces[:, 1] == a))
            | ((faces[:, 1] == b) & (faces[:, 2] == a))
            | ((faces[:, 2] == b) & (faces[:, 0] == a))
        )[0]
        if len(nbr) != 1:
            continue
        g = int(nbr[0])
        d = int(next(x for x in faces[g].tolist() if x not in (a, b)))
        has_cd = ((faces == c).any(axis=1) & (faces == d).any(axis=1)).any()
        if has_cd:
            continue
        old = np.array([[c, a, b], faces[g]])
        new = np.array([[c, a, d], [c, d, b]])
        old_tri, new_tri = vertices[old], vertices[new]
        n_old = _unit(np.cross(old_tri[:, 1] - old_tri[:, 0], old_tri[:, 2] - old_tri[:, 0]))
        n_new = _unit(np.cross(new_tri[:, 1] - new_tri[:, 0], new_tri[:, 2] - new_tri[:, 0]))
        if float(n_old[0] @ n_old[1]) < math.cos(_FLIP_MAX_DIHEDRAL):
            continue
        if float(np.min(n_new @ n_old.T)) < math.cos(_FLIP_MAX_DIHEDRAL):
            continue
        if _triangle_min_angle(new_tri).min() <= _triangle_min_angle(old_tri).min():
            continue
        faces[f], faces[g] = new[0], new[1]
    return faces


def _finish(
    vertices: FloatArray,
    faces: IndexArray,
    edge_length: float,
    surfaces: Sequence[_Surface],
    seam: BoolArray | None = None,
) -> tuple[FloatArray, IndexArray]:
    """Clean up a closed mesh: orient it outward, remove seam needles, bound edge lengths.

    1. Flip the mesh if its volume is negative.
    2. If it came from a boolean (``seam`` given), collapse edges shorter than
       :data:`_SHORT_EDGE_FRACTION` of ``edge_length`` (see :func:`_collapse_short_edges`).
    3. Staggered rings of equal size never exceed the bound, but a band between rings of
       different sizes can hold a quad diagonal of up to ~1.3 spacings; manifold3d's
       ``refine_to_length`` bisects exactly the long edges (conformingly), and the new
       vertices are moved onto the nearest exact ``surfaces`` (chord midpoints would sit
       inside curved surfaces). Repeated until no edge exceeds ``edge_length``.
    """
    vertices, faces = _orient_outward(vertices, faces)
    if seam is not None:
        for _ in range(2):  # a second pass catches needles whose neighbours changed
            kept_seam = seam
            before = len(vertices)
            vertices, faces, seam = _collapse_short_edges(
                vertices,
                faces,
                kept_seam,
                _SHORT_EDGE_FRACTION * edge_length,
                edge_length,
                _SEAM_SHIFT_FRACTION * edge_length,
            )
            if len(vertices) == before:
                break
        faces = _flip_caps(vertices, faces)
    for _ in range(4):
        if _max_edge(vertices, faces) <= edge_length:
            return vertices, faces
        refined = _to_manifold(vertices, faces).refine_to_length(  # type: ignore[attr-defined]
            edge_length * _SPACING_SAFETY
        )
        new_vertices, faces = _from_manifold(refined)
        dist, _ = cKDTree(vertices).query(new_vertices)
        added = dist > _MERGE_TOLERANCE_M
        if surfaces and added.any():
            pts = new_vertices[added]
            label = _nearest_surface(pts, surfaces)
            for k, srf in enumerate(surfaces):
                sel = label == k
                if sel.any():
                    pts[sel] = srf.project(pts[sel])
            new_vertices[added] = pts
        vertices = new_vertices
    raise RuntimeError("refinement left an edge longer than the requested length")


def _from_manifold(solid: object) -> tuple[FloatArray, IndexArray]:
    mesh = solid.to_mesh64()  # type: ignore[attr-defined]
    vertices = np.array(mesh.vert_properties, dtype=np.float64)[:, :3]
    faces = np.array(mesh.tri_verts, dtype=np.int64)
    used = np.unique(faces)
    if len(used) != len(vertices):
        remap = -np.ones(len(vertices), dtype=np.int64)
        remap[used] = np.arange(len(used))
        vertices, faces = vertices[used], remap[faces]
    return vertices, faces


def _face_labels(
    vertices: FloatArray, faces: IndexArray, surfaces: Sequence[_Surface]
) -> IndexArray:
    """The face-mask rule: each face goes to the surface nearest to its centroid."""
    return _nearest_surface(_centroids(vertices, faces), surfaces)


def _centroids(vertices: FloatArray, faces: IndexArray) -> FloatArray:
    return np.asarray(vertices[faces].mean(axis=1), dtype=np.float64)


def _check_edge_length(edge_length: float) -> float:
    value = float(edge_length)
    if not (MIN_EDGE_LENGTH_M <= value <= MAX_EDGE_LENGTH_M):
        raise ValueError(
            f"edge_length must be in [{MIN_EDGE_LENGTH_M}, {MAX_EDGE_LENGTH_M}] m, got {value}"
        )
    return value


def _dense_axis(curve_points: FloatArray) -> FloatArray:
    return _resample(curve_points, AXIS_SAMPLE_SPACING_M)


# --------------------------------------------------------------------------------------
# Shapes
# --------------------------------------------------------------------------------------


def protrusions(*, edge_length: float = LEVEL_EDGE_LENGTH_M[0]) -> SyntheticShape:
    """A 10 cm ball with three capsule-ended cylindrical protrusions.

    The body is a sphere of radius 5 cm at the origin. The protrusions have radii 6, 9 and
    12 mm and axis lengths 40, 50 and 60 mm (from where the axis leaves the sphere to the
    centre of the hemispherical cap; each tip is one radius further), pointing in three
    directions more than 90 degrees apart.

    Parameters
    ----------
    edge_length : float
        Maximum edge length (m), in [:data:`MIN_EDGE_LENGTH_M`, :data:`MAX_EDGE_LENGTH_M`].

    Returns
    -------
    SyntheticShape
        ``name="protrusions"``, genus 0, three tubes of kind ``"protrusion"`` (in the order
        6, 9, 12 mm). Face mask rule: nearest primitive surface among the body sphere and
        each capsule (see the module docstring).
    """
    edge = _check_edge_length(edge_length)
    spacing = edge * _SPACING_SAFETY
    body_r = _PROTRUSION_BODY_RADIUS_M
    origin = np.zeros(3)
    parts = [_geodesic_sphere(origin, body_r, spacing)]
    surfaces: list[_Surface] = [_SphereSurface(origin, body_r)]
    axes: list[FloatArray] = []
    for radius, length, direction in _PROTRUSION_SPECS:
        d = _unit(direction)
        start = _PROTRUSION_BURY_FRACTION * body_r * d
        tip_centre = (body_r + length) * d
        dense = _resample(np.stack([start, tip_centre]), _DENSE_CURVE_SPACING_M)
        builder = _Builder()
        builder.add_rings(
            _tube_rings(_Curve(dense), radius, spacing, ("flat", "hemi")), closed=True
        )
        parts.append(_orient_outward(*builder.mesh()))
        surfaces.append(_TubeSurface(np.stack([start, tip_centre]), radius))
        axes.append(_dense_axis(np.stack([body_r * d, tip_centre])))
    vertices, faces, seam = _union(parts)
    vertices, faces = _finish(vertices, faces, edge, surfaces, seam)
    label = _face_labels(vertices, faces, surfaces)
    tubes = tuple(
        TrueTube("protrusion", spec[0], _polyline_length(axis), axis, label == k + 1)
        for k, (axis, spec) in enumerate(zip(axes, _PROTRUSION_SPECS, strict=True))
    )
    return SyntheticShape("protrusions", vertices, faces, tubes, 0, edge)


def _signed_volume(vertices: FloatArray, faces: IndexArray) -> float:
    tri = vertices[faces]
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0)


def _orient_outward(vertices: FloatArray, faces: IndexArray) -> tuple[FloatArray, IndexArray]:
    """Flip a consistently wound closed mesh if its volume is negative."""
    if _signed_volume(vertices, faces) < 0.0:
        faces = faces[:, ::-1].copy()
    return vertices, faces


def _arc(
    centre: FloatArray,
    u: FloatArray,
    v: FloatArray,
    radius: float,
    a0: float,
    a1: float,
    spacing: float,
) -> FloatArray:
    """Points of ``centre + radius (cos a u + sin a v)`` for a from a0 to a1."""
    n = max(2, math.ceil(abs(a1 - a0) * radius / spacing))
    a = np.linspace(a0, a1, n + 1)
    return np.asarray(
        centre + radius * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * v), dtype=np.float64
    )


def _mug_profile() -> FloatArray:
    """Dense (radius, y) profile of the mug body, from the base centre to the inner bottom
    centre: base, outer fillet, outer wall, half-round rim, inner wall, inner fillet,
    inner bottom."""
    r_o, h, w = _MUG_OUTER_RADIUS_M, _MUG_HEIGHT_M, _MUG_WALL_M
    r_i, b = r_o - w, _MUG_BOTTOM_M
    f_o, f_i = _MUG_OUTER_FILLET_M, _MUG_INNER_FILLET_M
    step = _DENSE_CURVE_SPACING_M
    ex, ey = np.array([1.0, 0.0]), np.array([0.0, 1.0])

    def line(p: tuple[float, float], q: tuple[float, float]) -> FloatArray:
        n = max(1, math.ceil(math.dist(p, q) / step))
        return np.linspace(p, q, n + 1)

    def arc2(c: tuple[float, float], r: float, a0: float, a1: float) -> FloatArray:
        n = max(2, math.ceil(abs(a1 - a0) * r / step))
        a = np.linspace(a0, a1, n + 1)
        return np.asarray(np.array(c) + r * (np.cos(a)[:, None] * ex + np.sin(a)[:, None] * ey))

    pieces = [
        line((0.0, 0.0), (r_o - f_o, 0.0)),
        arc2((r_o - f_o, f_o), f_o, -0.5 * np.pi, 0.0),
        line((r_o, f_o), (r_o, h - w / 2)),
        arc2((r_o - w / 2, h - w / 2), w / 2, 0.0, np.pi),
        line((r_i, h - w / 2), (r_i, b + f_i)),
        arc2((r_i - f_i, b + f_i), f_i, 0.0, -0.5 * np.pi),
        line((r_i - f_i, b), (0.0, b)),
    ]
    out = [pieces[0]] + [p[1:] for p in pieces[1:]]
    return np.concatenate(out)


def _mug_handle_centreline(spacing: float) -> tuple[FloatArray, FloatArray]:
    """The handle's centreline (arc only) and the same extended by the buried stubs."""
    r_o, a = _MUG_OUTER_RADIUS_M, _MUG_HANDLE_ARC_RADIUS_M
    centre = np.array([r_o, _MUG_HANDLE_CENTRE_Y_M, 0.0])
    ex, ey = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    arc = _arc(centre, ex, ey, a, -0.5 * np.pi, 0.5 * np.pi, spacing)
    stub = _MUG_HANDLE_STUB_M
    n_stub = max(1, math.ceil(stub / spacing))
    bottom = np.linspace(arc[0] - stub * ex, arc[0], n_stub + 1)[:-1]
    top = np.linspace(arc[-1], arc[-1] - stub * ex, n_stub + 1)[1:]
    return arc, np.concatenate([bottom, arc, top])


def mug(*, edge_length: float = LEVEL_EDGE_LENGTH_M[0]) -> SyntheticShape:
    """A coffee mug: thin-walled cup with a half-torus handle (the CLI's demo object).

    The cup is 10 cm tall and 8 cm across, with a 4 mm side wall, a 6 mm bottom, a
    half-round rim and rounded base edges, standing on y = 0 with its axis on +Y. The
    handle is a tube of radius 6 mm whose centreline is a half circle of radius 3 cm in
    the x-y plane, centred on the outer wall at (0.04, 0.054, 0); it joins the wall at
    heights 24 mm and 84 mm.

    Parameters
    ----------
    edge_length : float
        Maximum edge length (m), in [:data:`MIN_EDGE_LENGTH_M`, :data:`MAX_EDGE_LENGTH_M`].

    Returns
    -------
    SyntheticShape
        ``name="mug"``, genus 1, one tube of kind ``"handle"`` whose axis is the half
        circle (length 3 pi cm). Face mask rule: nearest primitive surface among the cup
        (distance to its profile in the (radius, y) half-plane) and the handle tube.
    """
    edge = _check_edge_length(edge_length)
    spacing = edge * _SPACING_SAFETY
    profile = _mug_profile()
    builder = _Builder()
    builder.add_rings(_revolution_rings(profile, spacing), closed=True)
    cup = _orient_outward(*builder.mesh())
    arc, extended = _mug_handle_centreline(_DENSE_CURVE_SPACING_M)
    builder = _Builder()
    builder.add_rings(
        _tube_rings(_Curve(extended), _MUG_HANDLE_TUBE_RADIUS_M, spacing, ("flat", "flat")),
        closed=True,
    )
    handle = _orient_outward(*builder.mesh())
    surfaces: list[_Surface] = [
        _RevolutionSurface(profile),
        _TubeSurface(extended, _MUG_HANDLE_TUBE_RADIUS_M),
    ]
    vertices, faces, seam = _union([cup, handle])
    vertices, faces = _finish(vertices, faces, edge, surfaces, seam)
    label = _face_labels(vertices, faces, surfaces)
    axis = _dense_axis(arc)
    tube = TrueTube(
        "handle", _MUG_HANDLE_TUBE_RADIUS_M, _polyline_length(axis), axis, label == 1
    )
    return SyntheticShape("mug", vertices, faces, (tube,), 1, edge)


def save_mug(path: str | os.PathLike[str], *, edge_length: float = LEVEL_EDGE_LENGTH_M[1]) -> Path:
    """Write :func:`mug` as a Wavefront OBJ file (atomically) and return its path.

    Parameters
    ----------
    path : path-like
        Destination ``.obj`` file; its folder must exist.
    edge_length : float
        Maximum edge length (m) of the written mesh (default: the fine level).

    Returns
    -------
    pathlib.Path
        The resolved destination.
    """
    import trimesh

    shape = mug(edge_length=edge_length)
    mesh = trimesh.Trimesh(
        vertices=np.array(shape.vertices), faces=np.array(shape.faces), process=False
    )
    data = trimesh.exchange.obj.export_obj(  # type: ignore[no-untyped-call]
        mesh, include_normals=False, include_texture=False
    )
    return _atomic_write_bytes()(path, data.encode("utf-8"))


def _atomic_write_bytes() -> Callable[[str | os.PathLike[str], bytes], Path]:
    """``handhold._io.atomic_write_bytes``, or the sibling ``_io.py`` loaded by path when
    the package itself cannot be imported (e.g. before the Rust extension is built)."""
    try:
        from handhold._io import atomic_write_bytes
    except ImportError:
        spec = importlib.util.spec_from_file_location(
            "_handhold_io_standalone", Path(__file__).with_name("_io.py")
        )
        if spec is None or spec.loader is None:
            raise
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        atomic_write_bytes = module.atomic_write_bytes
    return atomic_write_bytes


def _snake_axis() -> FloatArray:
    """Dense axis of the snake: two helical arcs forming a rising S, centred at the origin.

    The second arc is ``(rho sin p, c p, rho (1 - cos p))`` for p in [0, theta]; the first
    is its point reflection through the origin, so the tangent (+x) is continuous there.
    """
    rho, half_len, half_rise = _SNAKE_BEND_RADIUS_M, _SNAKE_AXIS_LENGTH_M / 2, _SNAKE_RISE_M / 2
    theta = math.sqrt(half_len**2 - half_rise**2) / rho
    c = half_rise / theta
    n = math.ceil(half_len / _DENSE_CURVE_SPACING_M)
    p = np.linspace(0.0, theta, n + 1)
    second = np.column_stack([rho * np.sin(p), c * p, rho * (1.0 - np.cos(p))])
    first = -second[::-1]
    return np.concatenate([first, second[1:]])


def snake(*, edge_length: float = LEVEL_EDGE_LENGTH_M[0]) -> SyntheticShape:
    """A 40 cm long, 1 cm radius tube bent into a rising S, with hemispherical ends.

    The axis is two helical arcs of horizontal radius 7 cm (3-D curvature radius about
    7.3 cm) through the origin, rising 8 cm from end to end; the shape spans about
    14 x 10 x 29 cm.

    Parameters
    ----------
    edge_length : float
        Maximum edge length (m), in [:data:`MIN_EDGE_LENGTH_M`, :data:`MAX_EDGE_LENGTH_M`].

    Returns
    -------
    SyntheticShape
        ``name="snake"``, genus 0, one tube of kind ``"protrusion"`` capped at **both**
        ends; its axis joins the two cap centres (length 0.4 m) and its face mask is every
        face.
    """
    edge = _check_edge_length(edge_length)
    spacing = edge * _SPACING_SAFETY
    dense = _snake_axis()
    builder = _Builder()
    builder.add_rings(
        _tube_rings(_Curve(dense), _SNAKE_TUBE_RADIUS_M, spacing, ("hemi", "hemi")), closed=True
    )
    vertices, faces = _finish(*builder.mesh(), edge, [_TubeSurface(dense, _SNAKE_TUBE_RADIUS_M)])
    axis = _dense_axis(dense)
    tube = TrueTube(
        "protrusion",
        _SNAKE_TUBE_RADIUS_M,
        _polyline_length(axis),
        axis,
        np.ones(len(faces), bool),
    )
    return SyntheticShape("snake", vertices, faces, (tube,), 0, edge)


def _square_boundary(cx: float, cz: float, half: float, n_side: int, y: float) -> _Ring:
    """Closed ring along the square of half-side ``half`` (x-z plane at height y), with
    ``n_side`` equal segments per side, in increasing angle about the centre."""
    t = np.arange(n_side) / n_side * 2.0 - 1.0  # [-1, 1) along a side
    sides = [
        np.column_stack([np.ones(n_side), t]),  # x = +half, z rising
        np.column_stack([-t, np.ones(n_side)]),  # z = +half, x falling
        np.column_stack([-np.ones(n_side), -t]),  # x = -half, z falling
        np.column_stack([t, -np.ones(n_side)]),  # z = -half, x rising
    ]
    local = np.concatenate(sides) * half
    start = int(np.argmin(np.abs(np.arctan2(local[:, 1], local[:, 0]) - 0.0)))
    local = np.roll(local, -start, axis=0)
    ang = np.arctan2(local[:, 1], local[:, 0]) / (2.0 * np.pi) % 1.0
    pts = np.column_stack([cx + local[:, 0], np.full(len(local), y), cz + local[:, 1]])
    return _Ring(pts, ang)


def _blend_rings(
    cx: float,
    cz: float,
    half: float,
    hole_radius: float,
    y: float,
    n_side: int,
    n_hole: int,
    spacing: float,
) -> list[_Ring]:
    """Rings tiling a square (x-z plane at height y) around a central circular hole of
    ``hole_radius`` (or around a centre pole if it is 0), from the hole out to the square's
    boundary. Intermediate rings blend the circle into the square and carry points at equal
    arc length."""
    ang = np.linspace(0.0, 2.0 * np.pi, 4097)[:-1]
    square_r = half / np.maximum(np.abs(np.cos(ang)), np.abs(np.sin(ang)))
    gap = float(np.max(square_r) - hole_radius)
    n_rings = max(2, math.ceil(gap / (spacing * _ROW_FACTOR)))
    rings: list[_Ring] = []
    if hole_radius > 0.0:
        rings.append(
            _circle_ring(
                np.array([cx, y, cz]),
                np.array([1.0, 0.0, 0.0]),
                np.array([0.0, 0.0, 1.0]),
                hole_radius,
                n_hole,
                0.0,
            )
        )
    else:
        rings.append(_pole(np.array([cx, y, cz])))
    for k in range(1, n_rings):
        t = k / n_rings
        rad = (1.0 - t) * hole_radius + t * square_r
        loop = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
        closed = np.vstack([loop, loop[:1]])
        seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        n = _ring_count(float(cum[-1]), spacing)
        target = (np.arange(n) + 0.5 * (k % 2)) / n * cum[-1]
        ang_ext = np.append(ang, 2.0 * np.pi)
        a = np.interp(target, cum, ang_ext)
        r = np.interp(a, ang_ext, np.append(rad, rad[0]))
        pts = np.column_stack([cx + r * np.cos(a), np.full(n, y), cz + r * np.sin(a)])
        rings.append(_Ring(pts, a / (2.0 * np.pi) % 1.0))
    rings.append(_square_boundary(cx, cz, half, n_side, y))
    return rings


def _rows(
    origin: FloatArray, u: FloatArray, v: FloatArray, len_u: float, n_u: int, len_v: float, n_v: int
) -> list[_Ring]:
    """Staggered rows tiling the rectangle ``origin + a u + b v`` (a in [0, len_u],
    b in [0, len_v]). Even rows have ``n_u`` equal segments; odd rows are shifted by half
    a segment (with half segments at both ends). ``n_v`` must be even so that the first and
    last rows are unshifted."""
    rows: list[_Ring] = []
    for k in range(n_v + 1):
        if k % 2 == 0:
            a = np.linspace(0.0, 1.0, n_u + 1)
        else:
            a = np.concatenate([[0.0], (np.arange(n_u) + 0.5) / n_u, [1.0]])
        b = k / n_v * len_v
        rows.append(_Ring(origin + (a * len_u)[:, None] * u + b * v, a))
    return rows


def _constant_direction(direction: FloatArray) -> Callable[[FloatArray], FloatArray]:
    """An ``outward`` callback for a flat piece: the same direction at every centroid."""

    def outward(centroids: FloatArray) -> FloatArray:
        return np.tile(direction, (len(centroids), 1))

    return outward


def holed_block(*, edge_length: float = LEVEL_EDGE_LENGTH_M[0]) -> SyntheticShape:
    """A 12 x 6 x 6 cm block with a vertical through-hole and a vertical blind hole.

    The block is centred at the origin. Both holes have radius 8 mm and vertical axes
    (parallel to +Y) at z = 0: the through-hole ("tunnel") at x = -3 cm, the blind hole
    ("well", 4 cm deep, opening in the top face) at x = +3 cm.

    Parameters
    ----------
    edge_length : float
        Maximum edge length (m), in [:data:`MIN_EDGE_LENGTH_M`, :data:`MAX_EDGE_LENGTH_M`].

    Returns
    -------
    SyntheticShape
        ``name="holed_block"``, genus 1, tubes ``(tunnel, well)``. The tunnel's axis runs
        from the top face down to the bottom face (6 cm); the well's from its mouth down
        to its bottom (4 cm). Face mask rule: nearest primitive surface among the box,
        the tunnel wall and the well (wall + bottom disc).
    """
    edge = _check_edge_length(edge_length)
    spacing = edge * _SPACING_SAFETY
    hx, hy, hz = _BLOCK_HALF_SIZE_M
    r = _BLOCK_HOLE_RADIUS_M
    if not math.isclose(hx, 2.0 * hz):
        raise AssertionError("the block's top is tiled by two squares: need hx == 2 hz")
    half = hz  # each top/bottom square is 2 hz wide
    n_side = math.ceil(2.0 * half / spacing)  # segments per square side (also along z)
    g = 2.0 * half / n_side
    n_vert = 2 * math.ceil(2.0 * hy / (g * _ROW_FACTOR) / 2.0)  # even number of rows
    n_hole = _ring_count(2.0 * np.pi * r, spacing)
    ex, ey, ez = np.eye(3)
    b = _Builder()
    square_centres = (_BLOCK_TUNNEL_X_M, _BLOCK_WELL_X_M)

    def up(c: FloatArray) -> FloatArray:
        return np.tile(ey, (len(c), 1))

    def down(c: FloatArray) -> FloatArray:
        return np.tile(-ey, (len(c), 1))

    # Top face: both squares have a hole. Bottom face: only the tunnel's square.
    for cx in square_centres:
        b.add_rings(
            _blend_rings(cx, 0.0, half, r, hy, n_side, n_hole, spacing), closed=True, outward=up
        )
    b.add_rings(
        _blend_rings(_BLOCK_TUNNEL_X_M, 0.0, half, r, -hy, n_side, n_hole, spacing),
        closed=True,
        outward=down,
    )
    b.add_rings(
        _blend_rings(_BLOCK_WELL_X_M, 0.0, half, 0.0, -hy, n_side, n_hole, spacing),
        closed=True,
        outward=down,
    )

    # Side faces: staggered rows rising in y.
    for sign in (1.0, -1.0):
        origin = np.array([-hx, -hy, sign * hz])
        b.add_rings(
            _rows(origin, ex, ey, 2 * hx, 2 * n_side, 2 * hy, n_vert),
            closed=False,
            outward=_constant_direction(sign * ez),
        )
        origin = np.array([sign * hx, -hy, -hz])
        b.add_rings(
            _rows(origin, ez, ey, 2 * hz, n_side, 2 * hy, n_vert),
            closed=False,
            outward=_constant_direction(sign * ex),
        )

    # Hole walls: staggered rings; both ends of the tunnel unshifted to meet the squares.
    def inward_from(cx: float) -> Callable[[FloatArray], FloatArray]:
        def outward(c: FloatArray) -> FloatArray:
            radial = np.asarray(c - np.array([cx, 0.0, 0.0]), dtype=np.float64)
            radial[:, 1] = 0.0
            return -radial

        return outward

    def wall(cx: float, y_top: float, y_bottom: float, even: bool) -> list[_Ring]:
        n_rows = math.ceil((y_top - y_bottom) / (spacing * _ROW_FACTOR))
        if even:
            n_rows += n_rows % 2
        ys = np.linspace(y_top, y_bottom, n_rows + 1)
        return [
            _circle_ring(np.array([cx, y, 0.0]), ex, ez, r, n_hole, 0.5 * (k % 2))
            for k, y in enumerate(ys)
        ]

    b.add_rings(
        wall(_BLOCK_TUNNEL_X_M, hy, -hy, True), closed=True, outward=inward_from(_BLOCK_TUNNEL_X_M)
    )
    y_bottom = hy - _BLOCK_WELL_DEPTH_M
    well_wall = wall(_BLOCK_WELL_X_M, hy, y_bottom, False)
    b.add_rings(well_wall, closed=True, outward=inward_from(_BLOCK_WELL_X_M))
    q = max(2, math.ceil(r / (spacing * _ROW_FACTOR)))
    disc = [well_wall[-1]]
    for j in range(1, q):
        rr = r * (1.0 - j / q)
        disc.append(
            _circle_ring(
                np.array([_BLOCK_WELL_X_M, y_bottom, 0.0]),
                ex,
                ez,
                rr,
                _ring_count(2 * np.pi * rr, spacing),
                0.5 * ((len(well_wall) - 1 + j) % 2),
            )
        )
    disc.append(_pole(np.array([_BLOCK_WELL_X_M, y_bottom, 0.0])))
    b.add_rings(disc, closed=True, outward=up)

    vertices, faces = b.mesh()
    if _signed_volume(vertices, faces) <= 0.0:
        raise RuntimeError("holed_block came out inside-out")
    tunnel_axis = _dense_axis(
        np.array([[_BLOCK_TUNNEL_X_M, hy, 0.0], [_BLOCK_TUNNEL_X_M, -hy, 0.0]])
    )
    well_axis = _dense_axis(
        np.array([[_BLOCK_WELL_X_M, hy, 0.0], [_BLOCK_WELL_X_M, y_bottom, 0.0]])
    )
    surfaces: list[_Surface] = [
        _BoxSurface(np.array(_BLOCK_HALF_SIZE_M)),
        _TubeSurface(tunnel_axis[[0, -1]], r),
        _WellSurface(_BLOCK_WELL_X_M, 0.0, r, hy, _BLOCK_WELL_DEPTH_M),
    ]
    vertices, faces = _finish(vertices, faces, edge, surfaces)
    label = _face_labels(vertices, faces, surfaces)
    tubes = (
        TrueTube("tunnel", r, _polyline_length(tunnel_axis), tunnel_axis, label == 1),
        TrueTube("well", r, _polyline_length(well_axis), well_axis, label == 2),
    )
    return SyntheticShape("holed_block", vertices, faces, tubes, 1, edge)


def sphere(*, edge_length: float = LEVEL_EDGE_LENGTH_M[0]) -> SyntheticShape:
    """A geodesic sphere of radius 5 cm at the origin, with no tubes.

    Parameters
    ----------
    edge_length : float
        Maximum edge length (m), in [:data:`MIN_EDGE_LENGTH_M`, :data:`MAX_EDGE_LENGTH_M`].

    Returns
    -------
    SyntheticShape
        ``name="sphere"``, genus 0, no tubes.
    """
    edge = _check_edge_length(edge_length)
    vertices, faces = _geodesic_sphere(np.zeros(3), _SPHERE_RADIUS_M, edge * _SPACING_SAFETY)
    return SyntheticShape("sphere", vertices, faces, (), 0, edge)


# --------------------------------------------------------------------------------------
# Registry
# --------------------------------------------------------------------------------------

SHAPES: Final[dict[str, ShapeFunction]] = {
    "protrusions": protrusions,
    "mug": mug,
    "snake": snake,
    "holed_block": holed_block,
    "sphere": sphere,
}
"""Shape name -> generator; every generator takes the keyword ``edge_length`` (m)."""


def edge_length_for_level(level: int) -> float:
    """Maximum edge length (m) of resolution ``level`` (see :data:`LEVEL_EDGE_LENGTH_M`).

    Examples
    --------
    >>> edge_length_for_level(0)
    0.004
    """
    if not 0 <= level < len(LEVEL_EDGE_LENGTH_M):
        raise ValueError(f"level must be in [0, {len(LEVEL_EDGE_LENGTH_M) - 1}], got {level}")
    return LEVEL_EDGE_LENGTH_M[level]


def all_shapes(level: int = 0) -> list[SyntheticShape]:
    """Every shape of :data:`SHAPES`, in registry order, at resolution ``level``.

    Parameters
    ----------
    level : int
        Index into :data:`LEVEL_EDGE_LENGTH_M` (0 coarse, 1 fine).

    Returns
    -------
    list of SyntheticShape
    """
    edge = edge_length_for_level(level)
    return [make(edge_length=edge) for make in SHAPES.values()]
