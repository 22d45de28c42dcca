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
The shapes are built with :mod:`handhold.meshing` (rings stitched by a zipper, exact
surfaces, manifold3d unions with their seams cleaned); see there for the triangle quality
it guarantees.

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

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Final, Protocol

import numpy as np
import numpy.typing as npt

from handhold import meshing as mh
from handhold._io import atomic_write_bytes
from handhold._typing import BoolArray, FloatArray, IndexArray
from handhold.kinds import TUBE_KINDS, TubeKind
from handhold.meshing import polyline_distance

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


# --------------------------------------------------------------------------------------
# Ring stitching
# --------------------------------------------------------------------------------------


# --------------------------------------------------------------------------------------
# Parametric primitives
# --------------------------------------------------------------------------------------


# --------------------------------------------------------------------------------------
# CSG and post-processing
# --------------------------------------------------------------------------------------


def _check_edge_length(edge_length: float) -> float:
    value = float(edge_length)
    if not (MIN_EDGE_LENGTH_M <= value <= MAX_EDGE_LENGTH_M):
        raise ValueError(
            f"edge_length must be in [{MIN_EDGE_LENGTH_M}, {MAX_EDGE_LENGTH_M}] m, got {value}"
        )
    return value


def _dense_axis(curve_points: FloatArray) -> FloatArray:
    return mh.resample(curve_points, AXIS_SAMPLE_SPACING_M)


# --------------------------------------------------------------------------------------
# Shapes
# --------------------------------------------------------------------------------------


def _capsule(
    start: FloatArray, end: FloatArray, radius: float, spacing: float, caps: tuple[str, str]
) -> tuple[tuple[FloatArray, IndexArray], mh.Surface]:
    """A tube of ``radius`` from ``start`` to ``end`` with the given end caps (see
    :func:`handhold.meshing.tube_rings`), outward, and its primitive surface."""
    dense = mh.resample(np.stack([start, end]), mh.DENSE_CURVE_SPACING_M)
    builder = mh.Builder()
    builder.add_rings(mh.tube_rings(mh.Curve(dense), radius, spacing, caps), closed=True)
    return mh.orient_outward(*builder.mesh()), mh.TubeSurface(np.stack([start, end]), radius)


def _ball_with_limbs(
    name: str,
    specs: tuple[tuple[float, float, tuple[float, float, float]], ...],
    edge_length: float,
) -> SyntheticShape:
    """The 5 cm ball with capsule-ended limbs ``(radius, length, direction)`` buried
    to half its radius: :func:`protrusions` and :func:`stubby_body`."""
    edge = _check_edge_length(edge_length)
    spacing = edge * mh.SPACING_SAFETY
    body_r = _PROTRUSION_BODY_RADIUS_M
    origin = np.zeros(3)
    parts = [mh.geodesic_sphere(origin, body_r, spacing)]
    surfaces: list[mh.Surface] = [mh.SphereSurface(origin, body_r)]
    axes: list[FloatArray] = []
    for radius, length, direction in specs:
        d = mh.unit(direction)
        start = _PROTRUSION_BURY_FRACTION * body_r * d
        tip_centre = (body_r + length) * d
        part, surface = _capsule(start, tip_centre, radius, spacing, ("flat", "hemi"))
        parts.append(part)
        surfaces.append(surface)
        axes.append(_dense_axis(np.stack([body_r * d, tip_centre])))
    vertices, faces, seam = mh.union(parts)
    vertices, faces = mh.finish(vertices, faces, edge, surfaces, seam)
    label = mh.face_labels(vertices, faces, surfaces)
    tubes = tuple(
        TrueTube("protrusion", spec[0], mh.polyline_length(axis), axis, label == k + 1)
        for k, (axis, spec) in enumerate(zip(axes, specs, strict=True))
    )
    return SyntheticShape(name, vertices, faces, tubes, 0, edge)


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
    return _ball_with_limbs("protrusions", _PROTRUSION_SPECS, edge_length)


def _mug_profile() -> FloatArray:
    """Dense (radius, y) profile of the mug body, from the base centre to the inner bottom
    centre: base, outer fillet, outer wall, half-round rim, inner wall, inner fillet,
    inner bottom."""
    r_o, h, w = _MUG_OUTER_RADIUS_M, _MUG_HEIGHT_M, _MUG_WALL_M
    r_i, b = r_o - w, _MUG_BOTTOM_M
    f_o, f_i = _MUG_OUTER_FILLET_M, _MUG_INNER_FILLET_M
    step = mh.DENSE_CURVE_SPACING_M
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
    arc = mh.arc(centre, ex, ey, a, -0.5 * np.pi, 0.5 * np.pi, spacing)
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
    spacing = edge * mh.SPACING_SAFETY
    profile = _mug_profile()
    builder = mh.Builder()
    builder.add_rings(mh.revolution_rings(profile, spacing), closed=True)
    cup = mh.orient_outward(*builder.mesh())
    arc, extended = _mug_handle_centreline(mh.DENSE_CURVE_SPACING_M)
    builder = mh.Builder()
    builder.add_rings(
        mh.tube_rings(mh.Curve(extended), _MUG_HANDLE_TUBE_RADIUS_M, spacing, ("flat", "flat")),
        closed=True,
    )
    handle = mh.orient_outward(*builder.mesh())
    surfaces: list[mh.Surface] = [
        mh.RevolutionSurface(profile),
        mh.TubeSurface(extended, _MUG_HANDLE_TUBE_RADIUS_M),
    ]
    vertices, faces, seam = mh.union([cup, handle])
    vertices, faces = mh.finish(vertices, faces, edge, surfaces, seam)
    label = mh.face_labels(vertices, faces, surfaces)
    axis = _dense_axis(arc)
    tube = TrueTube("handle", _MUG_HANDLE_TUBE_RADIUS_M, mh.polyline_length(axis), axis, label == 1)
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
    return atomic_write_bytes(path, data.encode("utf-8"))


def _snake_axis() -> FloatArray:
    """Dense axis of the snake: two helical arcs forming a rising S, centred at the origin.

    The second arc is ``(rho sin p, c p, rho (1 - cos p))`` for p in [0, theta]; the first
    is its point reflection through the origin, so the tangent (+x) is continuous there.
    """
    rho, half_len, half_rise = _SNAKE_BEND_RADIUS_M, _SNAKE_AXIS_LENGTH_M / 2, _SNAKE_RISE_M / 2
    theta = math.sqrt(half_len**2 - half_rise**2) / rho
    c = half_rise / theta
    n = math.ceil(half_len / mh.DENSE_CURVE_SPACING_M)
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
    spacing = edge * mh.SPACING_SAFETY
    dense = _snake_axis()
    builder = mh.Builder()
    builder.add_rings(
        mh.tube_rings(mh.Curve(dense), _SNAKE_TUBE_RADIUS_M, spacing, ("hemi", "hemi")), closed=True
    )
    vertices, faces = mh.finish(
        *builder.mesh(), edge, [mh.TubeSurface(dense, _SNAKE_TUBE_RADIUS_M)]
    )
    axis = _dense_axis(dense)
    tube = TrueTube(
        "protrusion",
        _SNAKE_TUBE_RADIUS_M,
        mh.polyline_length(axis),
        axis,
        np.ones(len(faces), bool),
    )
    return SyntheticShape("snake", vertices, faces, (tube,), 0, edge)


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
    spacing = edge * mh.SPACING_SAFETY
    hx, hy, hz = _BLOCK_HALF_SIZE_M
    r = _BLOCK_HOLE_RADIUS_M
    if not math.isclose(hx, 2.0 * hz):
        raise AssertionError("the block's top is tiled by two squares: need hx == 2 hz")
    half = hz  # each top/bottom square is 2 hz wide
    n_side = math.ceil(2.0 * half / spacing)  # segments per square side (also along z)
    g = 2.0 * half / n_side
    n_vert = 2 * math.ceil(2.0 * hy / (g * mh.ROW_FACTOR) / 2.0)  # even number of rows
    n_hole = mh.ring_count(2.0 * np.pi * r, spacing)
    ex, ey, ez = np.eye(3)
    b = mh.Builder()
    square_centres = (_BLOCK_TUNNEL_X_M, _BLOCK_WELL_X_M)

    def up(c: FloatArray) -> FloatArray:
        return np.tile(ey, (len(c), 1))

    def down(c: FloatArray) -> FloatArray:
        return np.tile(-ey, (len(c), 1))

    # Top face: both squares have a hole. Bottom face: only the tunnel's square.
    for cx in square_centres:
        b.add_rings(
            mh.blend_rings(cx, 0.0, half, r, hy, n_side, n_hole, spacing), closed=True, outward=up
        )
    b.add_rings(
        mh.blend_rings(_BLOCK_TUNNEL_X_M, 0.0, half, r, -hy, n_side, n_hole, spacing),
        closed=True,
        outward=down,
    )
    b.add_rings(
        mh.blend_rings(_BLOCK_WELL_X_M, 0.0, half, 0.0, -hy, n_side, n_hole, spacing),
        closed=True,
        outward=down,
    )

    # Side faces: staggered rows rising in y.
    for sign in (1.0, -1.0):
        origin = np.array([-hx, -hy, sign * hz])
        b.add_rings(
            mh.rows(origin, ex, ey, 2 * hx, 2 * n_side, 2 * hy, n_vert),
            closed=False,
            outward=mh.constant_direction(sign * ez),
        )
        origin = np.array([sign * hx, -hy, -hz])
        b.add_rings(
            mh.rows(origin, ez, ey, 2 * hz, n_side, 2 * hy, n_vert),
            closed=False,
            outward=mh.constant_direction(sign * ex),
        )

    # Hole walls: staggered rings; both ends of the tunnel unshifted to meet the squares.
    def inward_from(cx: float) -> Callable[[FloatArray], FloatArray]:
        def outward(c: FloatArray) -> FloatArray:
            radial = np.asarray(c - np.array([cx, 0.0, 0.0]), dtype=np.float64)
            radial[:, 1] = 0.0
            return -radial

        return outward

    def wall(cx: float, y_top: float, y_bottom: float, even: bool) -> list[mh.Ring]:
        n_rows = math.ceil((y_top - y_bottom) / (spacing * mh.ROW_FACTOR))
        if even:
            n_rows += n_rows % 2
        ys = np.linspace(y_top, y_bottom, n_rows + 1)
        return [
            mh.circle_ring(np.array([cx, y, 0.0]), ex, ez, r, n_hole, 0.5 * (k % 2))
            for k, y in enumerate(ys)
        ]

    b.add_rings(
        wall(_BLOCK_TUNNEL_X_M, hy, -hy, True), closed=True, outward=inward_from(_BLOCK_TUNNEL_X_M)
    )
    y_bottom = hy - _BLOCK_WELL_DEPTH_M
    well_wall = wall(_BLOCK_WELL_X_M, hy, y_bottom, False)
    b.add_rings(well_wall, closed=True, outward=inward_from(_BLOCK_WELL_X_M))
    q = max(2, math.ceil(r / (spacing * mh.ROW_FACTOR)))
    disc = [well_wall[-1]]
    for j in range(1, q):
        rr = r * (1.0 - j / q)
        disc.append(
            mh.circle_ring(
                np.array([_BLOCK_WELL_X_M, y_bottom, 0.0]),
                ex,
                ez,
                rr,
                mh.ring_count(2 * np.pi * rr, spacing),
                0.5 * ((len(well_wall) - 1 + j) % 2),
            )
        )
    disc.append(mh.pole(np.array([_BLOCK_WELL_X_M, y_bottom, 0.0])))
    b.add_rings(disc, closed=True, outward=up)

    vertices, faces = b.mesh()
    if mh.signed_volume(vertices, faces) <= 0.0:
        raise RuntimeError("holed_block came out inside-out")
    tunnel_axis = _dense_axis(
        np.array([[_BLOCK_TUNNEL_X_M, hy, 0.0], [_BLOCK_TUNNEL_X_M, -hy, 0.0]])
    )
    well_axis = _dense_axis(
        np.array([[_BLOCK_WELL_X_M, hy, 0.0], [_BLOCK_WELL_X_M, y_bottom, 0.0]])
    )
    surfaces: list[mh.Surface] = [
        mh.BoxSurface(np.array(_BLOCK_HALF_SIZE_M)),
        mh.TubeSurface(tunnel_axis[[0, -1]], r),
        mh.WellSurface(_BLOCK_WELL_X_M, 0.0, r, hy, _BLOCK_WELL_DEPTH_M),
    ]
    vertices, faces = mh.finish(vertices, faces, edge, surfaces)
    label = mh.face_labels(vertices, faces, surfaces)
    tubes = (
        TrueTube("tunnel", r, mh.polyline_length(tunnel_axis), tunnel_axis, label == 1),
        TrueTube("well", r, mh.polyline_length(well_axis), well_axis, label == 2),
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
    vertices, faces = mh.geodesic_sphere(np.zeros(3), _SPHERE_RADIUS_M, edge * mh.SPACING_SAFETY)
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


# ---------------------------------------------------------------------------------------
# Shapes for body parts (issue 15): parts a person names that Plumber's sweep cannot find
# (limbs as short as they are wide), and a plate that must not be cut. Kept apart from the
# registry above (:data:`SHAPES`): their ground truth is a segmentation, not a tube list.
# ---------------------------------------------------------------------------------------

#: Stubby limbs of :func:`stubby_body`: (radius (m), axis length beyond the ball (m),
#: direction). Each is about as long as it is wide, like a teddy bear's arm or leg.
_STUB_SPECS: Final = (
    (0.016, 0.018, (1.0, -0.25, 0.0)),
    (0.016, 0.018, (-1.0, -0.25, 0.0)),
    (0.018, 0.016, (0.3, -1.0, 0.35)),
    (0.018, 0.016, (-0.3, -1.0, -0.35)),
)
#: The two legs of :func:`two_legged_ball`: a teddy bear's, sitting (radius, length, direction).
_TWO_LEG_SPECS: Final = (
    (0.018, 0.02, (0.45, -1.0, 0.25)),
    (0.018, 0.02, (-0.45, -1.0, 0.25)),
)
#: Half sizes (m) of the plate of :func:`plate_on_legs`, and its legs' radius and length.
_PLATE_HALF_M: Final = (0.09, 0.008, 0.06)
_LEG_RADIUS_M: Final = 0.008
_LEG_LENGTH_M: Final = 0.07


def stubby_body(*, edge_length: float = LEVEL_EDGE_LENGTH_M[0]) -> SyntheticShape:
    """A ball of radius 5 cm with four stubby limbs (radius 16-18 mm, 16-18 mm long).

    Returns
    -------
    SyntheticShape
        ``name="stubby_body"``, genus 0; the limbs as four ``"protrusion"`` tubes (face
        mask: nearest primitive surface). Their length is about their radius, so the sweep
        finds none of them; body splitting (:mod:`handhold.constrictions`) must.
    """
    return _ball_with_limbs("stubby_body", _STUB_SPECS, edge_length)


def two_legged_ball(*, edge_length: float = LEVEL_EDGE_LENGTH_M[0]) -> SyntheticShape:
    """A ball of radius 5 cm on two stubby legs side by side (radius 18 mm, 20 mm long,
    50 degrees apart), like a sitting teddy bear's.

    Returns
    -------
    SyntheticShape
        ``name="two_legged_ball"``, genus 0; the legs as two ``"protrusion"`` tubes (face
        mask: nearest primitive surface). The right split is the ball and each leg: the
        lower belly between the legs is neither a part of its own nor part of a leg.
    """
    return _ball_with_limbs("two_legged_ball", _TWO_LEG_SPECS, edge_length)


def plate_on_legs(*, edge_length: float = LEVEL_EDGE_LENGTH_M[0]) -> SyntheticShape:
    """A table: an 18 x 12 cm plate, 16 mm thick, on four legs of radius 8 mm and 7 cm.

    Returns
    -------
    SyntheticShape
        ``name="plate_on_legs"``, genus 0; the legs as four ``"protrusion"`` tubes. The
        plate is a body that must stay whole: not a tube (its sections are flat), not cut
        into parts (it narrows nowhere).
    """
    import manifold3d

    edge = _check_edge_length(edge_length)
    spacing = edge * mh.SPACING_SAFETY
    half = np.array(_PLATE_HALF_M, dtype=np.float64)
    box = manifold3d.Manifold.cube(tuple(2 * half), True)
    parts = [mh.from_manifold(box)]
    surfaces: list[mh.Surface] = [mh.BoxSurface(half)]
    axes: list[FloatArray] = []
    for sx, sz in ((1, 1), (-1, 1), (1, -1), (-1, -1)):
        top = np.array([sx * (half[0] - 0.02), 0.0, sz * (half[2] - 0.02)])
        tip = top - np.array([0.0, half[1] + _LEG_LENGTH_M, 0.0])
        dense = mh.resample(np.stack([top, tip]), mh.DENSE_CURVE_SPACING_M)
        builder = mh.Builder()
        builder.add_rings(
            mh.tube_rings(mh.Curve(dense), _LEG_RADIUS_M, spacing, ("flat", "hemi")), closed=True
        )
        parts.append(mh.orient_outward(*builder.mesh()))
        surfaces.append(mh.TubeSurface(np.stack([top, tip]), _LEG_RADIUS_M))
        axes.append(_dense_axis(np.stack([top - np.array([0.0, half[1], 0.0]), tip])))
    vertices, faces, seam = mh.union(parts)
    vertices, faces = mh.finish(vertices, faces, edge, surfaces, seam)
    label = mh.face_labels(vertices, faces, surfaces)
    tubes = tuple(
        TrueTube("protrusion", _LEG_RADIUS_M, mh.polyline_length(axis), axis, label == k + 1)
        for k, axis in enumerate(axes)
    )
    return SyntheticShape("plate_on_legs", vertices, faces, tubes, 0, edge)


#: Steps (radius, length) in metres of :func:`stepped_shaft`, from y = 0 up.
_SHAFT_STEPS_M: Final = ((0.012, 0.03), (0.02, 0.015), (0.015, 0.04))


def stepped_shaft(*, edge_length: float = LEVEL_EDGE_LENGTH_M[0]) -> SyntheticShape:
    """A shaft along +Y from y = 0: steps of radius 12, 20 and 15 mm, 30, 15 and 40 mm
    long, with flat ends and flat shoulders.

    Returns
    -------
    SyntheticShape
        ``name="stepped_shaft"``, genus 0; each step a ``"protrusion"`` with its radius,
        its axis the segment of the Y axis it spans. Face mask: the faces whose centroid
        lies within the step's span; a shoulder (a face across the axis at a step's end)
        belongs to the wider step, whose end it is.
    """
    edge = _check_edge_length(edge_length)
    spacing = edge * mh.SPACING_SAFETY
    profile = [(0.0, 0.0)]
    y = 0.0
    for r, length in _SHAFT_STEPS_M:
        profile += [(r, y), (r, y + length)]
        y += length
    profile.append((0.0, y))
    prof = np.array(profile, dtype=np.float64)
    builder = mh.Builder()
    builder.add_rings(mh.revolution_rings(prof, spacing), closed=True)
    vertices, faces = mh.finish(*builder.mesh(), edge, [mh.RevolutionSurface(prof)])
    c = mh.centroids(vertices, faces)
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    across = np.abs(n[:, 1]) > 0.9 * np.linalg.norm(n, axis=1)
    bounds = np.cumsum([0.0] + [length for _, length in _SHAFT_STEPS_M])
    step = np.clip(np.searchsorted(bounds, c[:, 1]) - 1, 0, len(_SHAFT_STEPS_M) - 1)
    radii = [r for r, _ in _SHAFT_STEPS_M]
    for j in range(1, len(radii)):
        shoulder = across & np.isclose(c[:, 1], bounds[j], atol=1e-6)
        step[shoulder] = j - 1 if radii[j - 1] > radii[j] else j
    tubes = tuple(
        TrueTube(
            "protrusion",
            r,
            length,
            _dense_axis(np.array([[0.0, bounds[k], 0.0], [0.0, bounds[k + 1], 0.0]])),
            step == k,
        )
        for k, (r, length) in enumerate(_SHAFT_STEPS_M)
    )
    return SyntheticShape("stepped_shaft", vertices, faces, tubes, 0, edge)


#: Half sizes (m) of :func:`flat_bar`: 20 x 0.5 x 3 cm.
_BAR_HALF_M: Final = (0.10, 0.0025, 0.015)


def flat_bar(*, edge_length: float = LEVEL_EDGE_LENGTH_M[0]) -> SyntheticShape:
    """A flat bar (a ruler): 20 cm long, 3 cm wide, 5 mm thick, centred at the origin.

    Returns
    -------
    SyntheticShape
        ``name="flat_bar"``, genus 0, no tubes: a sphere rolls along it in two loops like
        along a tube, but its sections are six times as long as they are wide (a plate).
    """
    import manifold3d

    edge = _check_edge_length(edge_length)
    half = np.array(_BAR_HALF_M, dtype=np.float64)
    v, f = mh.from_manifold(manifold3d.Manifold.cube(tuple(2 * half), True))
    vertices, faces = mh.finish(v, f, edge, [mh.BoxSurface(half)])
    return SyntheticShape("flat_bar", vertices, faces, (), 0, edge)


#: Half sizes (m) of the plate of :func:`short_hole_block` and its hole's radius.
_SHORT_HOLE_HALF_M: Final = (0.05, 0.01, 0.05)
_SHORT_HOLE_RADIUS_M: Final = 0.015


def short_hole_block(*, edge_length: float = LEVEL_EDGE_LENGTH_M[0]) -> SyntheticShape:
    """A 10 x 2 x 10 cm block with a round through-hole of diameter 3 cm along +Y at its
    centre: the hole (2 cm) is shorter than it is wide.

    Returns
    -------
    SyntheticShape
        ``name="short_hole_block"``, genus 1, one ``"tunnel"``: radius 15 mm, its axis
        the Y axis from the bottom face to the top (2 cm). Face mask: nearest primitive
        surface (the box or the hole's wall).
    """
    import manifold3d

    edge = _check_edge_length(edge_length)
    half = np.array(_SHORT_HOLE_HALF_M, dtype=np.float64)
    r = _SHORT_HOLE_RADIUS_M
    box = manifold3d.Manifold.cube(tuple(2 * half), True)
    n_seg = max(32, mh.ring_count(2 * np.pi * r, edge * mh.SPACING_SAFETY))
    bore = manifold3d.Manifold.cylinder(4 * half[1], r, r, n_seg, True).rotate((90.0, 0.0, 0.0))
    v, f = mh.from_manifold(box - bore)
    axis = np.array([[0.0, -half[1], 0.0], [0.0, half[1], 0.0]])
    wall = mh.TubeSurface(np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]]), r)
    surfaces: list[mh.Surface] = [mh.BoxSurface(half), wall]
    vertices, faces = mh.finish(v, f, edge, surfaces)
    label = mh.face_labels(vertices, faces, surfaces)
    tube = TrueTube("tunnel", r, 2 * half[1], _dense_axis(axis), label == 1)
    return SyntheticShape("short_hole_block", vertices, faces, (tube,), 1, edge)


#: :func:`winged_fuselage`: the fuselage's radius and length (cap centre to cap centre,
#: along X), and the wing plate's half sizes (chord along X, thickness, span along Z).
_FUSELAGE_RADIUS_M: Final = 0.015
_FUSELAGE_LENGTH_M: Final = 0.3
_WING_HALF_M: Final = (0.03, 0.003, 0.15)
#: :func:`thick_thin_cross`: the thin bar's radius (the thick one is the fuselage's).
_SPAR_RADIUS_M: Final = 0.007
#: :func:`crossed_bars`: the two bars' radius and length (cap centre to cap centre).
_BAR_RADIUS_M: Final = 0.012
_BAR_LENGTH_M: Final = 0.24


def _capsules_and_boxes(
    name: str,
    capsules: tuple[tuple[FloatArray, FloatArray, float], ...],
    boxes: tuple[tuple[float, float, float], ...],
    edge_length: float,
) -> SyntheticShape:
    """The union of capsules ``(start, end, radius)`` and origin-centred boxes (half
    sizes); each capsule is a ``"protrusion"`` (face mask: nearest primitive surface),
    its axis and length from cap centre to cap centre, as the snake's."""
    import manifold3d

    edge = _check_edge_length(edge_length)
    spacing = edge * mh.SPACING_SAFETY
    parts = []
    surfaces: list[mh.Surface] = []
    for start, end, radius in capsules:
        part, surface = _capsule(start, end, radius, spacing, ("hemi", "hemi"))
        parts.append(part)
        surfaces.append(surface)
    for half in boxes:
        parts.append(mh.from_manifold(manifold3d.Manifold.cube(tuple(2 * np.array(half)), True)))
        surfaces.append(mh.BoxSurface(np.array(half, dtype=np.float64)))
    vertices, faces, seam = mh.union(parts)
    vertices, faces = mh.finish(vertices, faces, edge, surfaces, seam)
    label = mh.face_labels(vertices, faces, surfaces)
    tubes = tuple(
        TrueTube(
            "protrusion",
            radius,
            float(np.linalg.norm(end - start)),
            _dense_axis(np.stack([start, end])),
            label == k,
        )
        for k, (start, end, radius) in enumerate(capsules)
    )
    return SyntheticShape(name, vertices, faces, tubes, 0, edge)


def winged_fuselage(*, edge_length: float = LEVEL_EDGE_LENGTH_M[0]) -> SyntheticShape:
    """An airplane's fuselage and wing: a capsule of radius 15 mm, 33 cm long along X
    (30 cm between its cap centres), through the middle of a flat wing plate 6 cm (chord,
    along X) by 6 mm by 30 cm (span, along Z).

    Returns
    -------
    SyntheticShape
        ``name="winged_fuselage"``, genus 0; the fuselage as one ``"protrusion"`` tube
        (face mask: nearest primitive surface), its axis the segment between the cap
        centres. The sweep, from either end, stops where its loops run out onto the wing;
        the fuselage is one tube through it all the same. The wing is flat: no tube.
    """
    half = _FUSELAGE_LENGTH_M / 2
    capsule = (np.array([-half, 0.0, 0.0]), np.array([half, 0.0, 0.0]), _FUSELAGE_RADIUS_M)
    return _capsules_and_boxes("winged_fuselage", (capsule,), (_WING_HALF_M,), edge_length)


def crossed_bars(*, edge_length: float = LEVEL_EDGE_LENGTH_M[0]) -> SyntheticShape:
    """Two equal bars crossing at their middles at right angles (a plier's pivot seen
    as a cross): capsules of radius 12 mm, 26.4 cm long, along X and along Z.

    Returns
    -------
    SyntheticShape
        ``name="crossed_bars"``, genus 0; the bars as two ``"protrusion"`` tubes (face
        mask: nearest primitive surface). Each arm is a tube of its own: neither bar goes
        through the crossing, since the other is as thick.
    """
    half = _BAR_LENGTH_M / 2
    bars = (
        (np.array([-half, 0.0, 0.0]), np.array([half, 0.0, 0.0]), _BAR_RADIUS_M),
        (np.array([0.0, 0.0, -half]), np.array([0.0, 0.0, half]), _BAR_RADIUS_M),
    )
    return _capsules_and_boxes("crossed_bars", bars, (), edge_length)


def thick_thin_cross(*, edge_length: float = LEVEL_EDGE_LENGTH_M[0]) -> SyntheticShape:
    """A thick bar crossed by a thin one at their middles (a fuselage and a round wing
    spar): capsules of radius 15 mm along X and 7 mm along Z, 30 cm between cap centres.

    Returns
    -------
    SyntheticShape
        ``name="thick_thin_cross"``, genus 0; the thick bar then the thin one as
        ``"protrusion"`` tubes (face mask: nearest primitive surface). The thick bar goes
        through the crossing as one tube; the thin one is two, each ending on it.
    """
    half = _FUSELAGE_LENGTH_M / 2
    bars = (
        (np.array([-half, 0.0, 0.0]), np.array([half, 0.0, 0.0]), _FUSELAGE_RADIUS_M),
        (np.array([0.0, 0.0, -half]), np.array([0.0, 0.0, half]), _SPAR_RADIUS_M),
    )
    return _capsules_and_boxes("thick_thin_cross", bars, (), edge_length)


#: :func:`tapered_horn`: radius at the tip and at the base, and the length along +Y.
_HORN_RADII_M: Final = (0.004, 0.02)
_HORN_LENGTH_M: Final = 0.24


def tapered_horn(*, edge_length: float = LEVEL_EDGE_LENGTH_M[0]) -> SyntheticShape:
    """A horn along +Y: a cone 24 cm long, from a round tip of radius 4 mm at y = 0 to a
    flat base of radius 20 mm, like a tapering wing or a plier's handle.

    Returns
    -------
    SyntheticShape
        ``name="tapered_horn"``, genus 0; the whole horn as one ``"protrusion"`` (radius:
        its mean, 12 mm; axis: the Y axis from the tip's centre to the base). The sweep
        finds its thin end at a small scale until the horn outgrows that sphere, and the
        next stretch again at a larger scale, as a second tube touching the first: they
        are one tube.
    """
    edge = _check_edge_length(edge_length)
    spacing = edge * mh.SPACING_SAFETY
    r_tip, r_base = _HORN_RADII_M
    ys = np.linspace(0.0, _HORN_LENGTH_M, 25)
    prof = np.array(
        [(0.0, -r_tip)]
        + [(r_tip + (r_base - r_tip) * y / _HORN_LENGTH_M, y) for y in ys]
        + [(0.0, _HORN_LENGTH_M)],
        dtype=np.float64,
    )
    builder = mh.Builder()
    builder.add_rings(mh.revolution_rings(prof, spacing), closed=True)
    vertices, faces = mh.finish(*builder.mesh(), edge, [mh.RevolutionSurface(prof)])
    axis = _dense_axis(np.array([[0.0, 0.0, 0.0], [0.0, _HORN_LENGTH_M, 0.0]]))
    horn = TrueTube(
        "protrusion",
        0.5 * (r_tip + r_base),
        _HORN_LENGTH_M,
        axis,
        np.ones(len(faces), dtype=np.bool_),
    )
    return SyntheticShape("tapered_horn", vertices, faces, (horn,), 0, edge)


#: The arm of :func:`arm_with_hand`: radius (m), length from the ball's surface to the
#: hand's centre (m), and the hand ball's radius (m).
_ARM_R_M: Final = 0.008
_ARM_LENGTH_M: Final = 0.09
_HAND_R_M: Final = 0.016


def arm_with_hand(
    *, edge_length: float = LEVEL_EDGE_LENGTH_M[0], arm_length_m: float = _ARM_LENGTH_M
) -> SyntheticShape:
    """A ball of radius 5 cm with a long arm (radius 8 mm) that ends in a hand: a ball of
    radius 16 mm centred ``arm_length_m`` (default 9 cm) from the ball's surface, twice as
    wide as the wrist.

    Returns
    -------
    SyntheticShape
        ``name="arm_with_hand"``, genus 0; two ``"protrusion"`` tubes: the forearm (the
        cylinder's faces, nearest primitive surface) and the hand (the hand ball's). The
        right split cuts the limb at the wrist, where the cylinder meets the hand ball
        (``arm_length_m - sqrt(_HAND_R_M**2 - _ARM_R_M**2)`` from the ball's surface).
    """
    edge = _check_edge_length(edge_length)
    if not (2 * _HAND_R_M <= arm_length_m <= 1.0):
        raise ValueError(
            f"arm_with_hand: arm_length_m = {arm_length_m!r} must be in [{2 * _HAND_R_M}, 1]"
        )
    spacing = edge * mh.SPACING_SAFETY
    body_r = _PROTRUSION_BODY_RADIUS_M
    origin = np.zeros(3)
    d = mh.unit((1.0, -0.2, 0.1))
    start = _PROTRUSION_BURY_FRACTION * body_r * d
    hand = (body_r + arm_length_m) * d
    arm, arm_surface = _capsule(start, hand, _ARM_R_M, spacing, ("flat", "hemi"))
    parts = [
        mh.geodesic_sphere(origin, body_r, spacing),
        arm,
        mh.geodesic_sphere(hand, _HAND_R_M, spacing),
    ]
    surfaces: list[mh.Surface] = [
        mh.SphereSurface(origin, body_r),
        arm_surface,
        mh.SphereSurface(hand, _HAND_R_M),
    ]
    vertices, faces, seam = mh.union(parts)
    vertices, faces = mh.finish(vertices, faces, edge, surfaces, seam)
    label = mh.face_labels(vertices, faces, surfaces)
    wrist = body_r + arm_length_m - float(np.sqrt(_HAND_R_M**2 - _ARM_R_M**2))
    arm_axis = _dense_axis(np.stack([body_r * d, wrist * d]))
    hand_axis = _dense_axis(np.stack([wrist * d, hand]))
    tubes = (
        TrueTube("protrusion", _ARM_R_M, mh.polyline_length(arm_axis), arm_axis, label == 1),
        TrueTube("protrusion", _HAND_R_M, mh.polyline_length(hand_axis), hand_axis, label == 2),
    )
    return SyntheticShape("arm_with_hand", vertices, faces, tubes, 0, edge)


#: The limb of :func:`jointed_limb`: radius (m), each segment's length from its joint
#: end's cap centre (m), and the gap between the two segments' cap centres at the joint
#: (in radii): the segments' hemispherical ends overlap into a groove of radius
#: ``sqrt(1 - 0.6**2) = 0.8`` radii, a sharp fold only 0.1 radii wide.
_JOINT_R_M: Final = 0.008
_JOINT_SEGMENT_M: Final = 0.05
_JOINT_GAP_RADII: Final = 1.2


def jointed_limb(*, edge_length: float = LEVEL_EDGE_LENGTH_M[0]) -> SyntheticShape:
    """A ball of radius 5 cm with a limb of two equal capsules (radius 8 mm, 5 cm each)
    end to end, their round ends overlapping in a narrow groove: a knee or an elbow.
    The groove is deep (0.8 radii) but narrow, so the girth smoothed over a quarter
    radius dips only 5-10 %.

    Returns
    -------
    SyntheticShape
        ``name="jointed_limb"``, genus 0; two ``"protrusion"`` tubes: the upper segment
        (from the ball to the joint, nearest primitive surface) and the lower one. The
        right split cuts the limb at the groove, ``_JOINT_SEGMENT_M + _JOINT_GAP_RADII *
        _JOINT_R_M / 2`` from the ball's surface along the limb.
    """
    edge = _check_edge_length(edge_length)
    spacing = edge * mh.SPACING_SAFETY
    body_r = _PROTRUSION_BODY_RADIUS_M
    d = mh.unit((1.0, -0.2, 0.1))
    start = _PROTRUSION_BURY_FRACTION * body_r * d
    knee_a = (body_r + _JOINT_SEGMENT_M) * d
    knee_b = knee_a + _JOINT_GAP_RADII * _JOINT_R_M * d
    tip = knee_b + _JOINT_SEGMENT_M * d
    upper, upper_surface = _capsule(start, knee_a, _JOINT_R_M, spacing, ("flat", "hemi"))
    lower, lower_surface = _capsule(knee_b, tip, _JOINT_R_M, spacing, ("hemi", "hemi"))
    parts = [mh.geodesic_sphere(np.zeros(3), body_r, spacing), upper, lower]
    surfaces: list[mh.Surface] = [
        mh.SphereSurface(np.zeros(3), body_r),
        upper_surface,
        lower_surface,
    ]
    vertices, faces, seam = mh.union(parts)
    vertices, faces = mh.finish(vertices, faces, edge, surfaces, seam)
    label = mh.face_labels(vertices, faces, surfaces)
    joint = 0.5 * (knee_a + knee_b)
    upper_axis = _dense_axis(np.stack([body_r * d, joint]))
    lower_axis = _dense_axis(np.stack([joint, tip]))
    tubes = (
        TrueTube("protrusion", _JOINT_R_M, mh.polyline_length(upper_axis), upper_axis, label == 1),
        TrueTube("protrusion", _JOINT_R_M, mh.polyline_length(lower_axis), lower_axis, label == 2),
    )
    return SyntheticShape("jointed_limb", vertices, faces, tubes, 0, edge)


PART_SHAPES: Final[dict[str, ShapeFunction]] = {
    "stubby_body": stubby_body,
    "arm_with_hand": arm_with_hand,
    "jointed_limb": jointed_limb,
    "two_legged_ball": two_legged_ball,
    "plate_on_legs": plate_on_legs,
    "stepped_shaft": stepped_shaft,
    "flat_bar": flat_bar,
    "short_hole_block": short_hole_block,
    "winged_fuselage": winged_fuselage,
    "crossed_bars": crossed_bars,
    "thick_thin_cross": thick_thin_cross,
    "tapered_horn": tapered_horn,
}
"""Shapes whose truth is a segmentation (issue 15); same signature as :data:`SHAPES`."""
