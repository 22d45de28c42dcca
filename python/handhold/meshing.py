"""The meshing toolkit the procedural shapes are built with.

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

:mod:`handhold.synthetic` (the test shapes with their ground truth) builds every shape from
these pieces: curves and their rotation-minimising frames (:class:`Curve`), rings of points
(:class:`Ring`) stitched into bands (:func:`stitch_closed`, :func:`stitch_open`) by a
:class:`Builder`, tube, revolution and sphere primitives, the exact surfaces the face masks
are measured against (:class:`Surface` and its kinds), and the manifold3d union with the
seam clean-up (:func:`union`, :func:`finish`). :func:`polyline_distance` measures points
against a polyline (a true axis).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Final, Protocol

import numpy as np
import numpy.typing as npt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from handhold._typing import BoolArray, FloatArray, IndexArray

SPACING_SAFETY: Final = 0.95
"""Target point spacing as a fraction of the requested edge length: 5 % slack for
chord/diagonal rounding, so equal-size staggered rings meet the bound without refinement."""
ROW_FACTOR: Final = math.sqrt(3.0) / 2.0
"""Ring-to-ring spacing as a fraction of the along-ring spacing: staggered rings at this
ratio give equilateral triangles."""
DENSE_CURVE_SPACING_M: Final = 1e-4
"""Sampling (m) of the internal dense curves that rings are interpolated from (0.1 mm:
linear-interpolation sag below 1 µm even on the 2 mm radius of the mug's rim)."""
MERGE_TOLERANCE_M: Final = 1e-9
"""Vertices of separately built pieces closer than this (m) are the same vertex."""
KEEP_SEAM_BONUS: Final = math.radians(10.0)
"""When collapsing a seam needle, keeping the seam vertex counts as this much extra
smallest angle (radians): the crease stays exact unless the other choice is clearly
better."""
SEAM_SHIFT_FRACTION: Final = 0.1
"""A seam vertex may be merged into a nearby off-seam vertex only if they are closer than
this fraction of the edge length: the crease then moves by less than the chord sag of a
6 mm tube (e.g. 0.4 mm at 4 mm edges)."""
CAP_ANGLE: Final = math.radians(140.0)
"""Triangles with an angle above this (radians) are "caps" whose long edge gets flipped."""
FLIP_MAX_DIHEDRAL: Final = math.radians(20.0)
"""An edge is flipped only between faces whose normals differ by less than this (radians),
so the flip stays on one smooth surface and never cuts a crease."""
SHORT_EDGE_FRACTION: Final = 0.3
"""Edges shorter than this fraction of the edge length are collapsed after a boolean: the
parametric parts have none (their shortest edges are over 0.4 of it), so only the needles
along CSG seams are affected."""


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
    distance, arclength, _ = polyline_nearest(points, polyline)
    return distance, arclength


def polyline_nearest(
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


def unit(v: npt.ArrayLike) -> FloatArray:
    a = np.asarray(v, dtype=np.float64)
    return np.asarray(a / np.linalg.norm(a, axis=-1, keepdims=True), dtype=np.float64)


def polyline_length(line: FloatArray) -> float:
    return float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum())


def resample(line: FloatArray, spacing: float) -> FloatArray:
    """Resample a polyline at equal arc-length steps no longer than ``spacing``."""
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(1, math.ceil(cum[-1] / spacing))
    s = np.linspace(0.0, cum[-1], n + 1)
    return np.stack([np.interp(s, cum, line[:, c]) for c in range(line.shape[1])], axis=1)


class Curve:
    """A smooth curve given by a dense polyline: positions and unit tangents by arc length."""

    def __init__(self, dense: FloatArray) -> None:
        self.points = np.asarray(dense, dtype=np.float64)
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        self.cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self.cum[-1])
        tangents = np.gradient(self.points, self.cum, axis=0)
        self.tangents = unit(tangents)
        turning = np.arccos(
            np.clip(np.einsum("ij,ij->i", self.tangents[:-1], self.tangents[1:]), -1.0, 1.0)
        )
        self.max_curvature = float(np.max(turning / np.maximum(seg, 1e-300))) if len(seg) else 0.0

    def at(self, s: FloatArray) -> tuple[FloatArray, FloatArray]:
        pos = np.stack([np.interp(s, self.cum, self.points[:, c]) for c in range(3)], axis=1)
        tan = np.stack([np.interp(s, self.cum, self.tangents[:, c]) for c in range(3)], axis=1)
        return pos, unit(tan)


def perpendicular(t: FloatArray) -> FloatArray:
    """A unit vector perpendicular to the unit vector ``t``."""
    helper = np.eye(3)[int(np.argmin(np.abs(t)))]
    return unit(np.cross(t, helper))


def rotation_minimizing_normals(x: FloatArray, t: FloatArray, n0: FloatArray) -> FloatArray:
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


@dataclass
class Ring:
    """Points of one ring (closed loop) or row (open) with their parameters in [0, 1)."""

    points: FloatArray
    params: FloatArray


def stitch_closed(ia: IndexArray, ua: FloatArray, ib: IndexArray, ub: FloatArray) -> IndexArray:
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


def stitch_open(ia: IndexArray, ua: FloatArray, ib: IndexArray, ub: FloatArray) -> IndexArray:
    """Triangulate the strip between two open rows that share their end parameters.

    Same orientation rule and diagonal choice as :func:`stitch_closed`.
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


class Builder:
    """Accumulates pieces (vertices + faces), orients each piece and merges shared vertices."""

    def __init__(self) -> None:
        self._points: list[FloatArray] = []
        self._faces: list[IndexArray] = []
        self._count = 0

    def add_rings(
        self,
        rings: Sequence[Ring],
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
        stitch = stitch_closed if closed else stitch_open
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
        return merge_vertices(np.concatenate(self._points), np.concatenate(self._faces))


def merge_vertices(points: FloatArray, faces: IndexArray) -> tuple[FloatArray, IndexArray]:
    pairs = cKDTree(points).query_pairs(MERGE_TOLERANCE_M, output_type="ndarray")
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


def ring_count(circumference: float, spacing: float) -> int:
    return max(3, math.ceil(circumference / spacing))


def circle_ring(
    centre: FloatArray, u: FloatArray, v: FloatArray, radius: float, n: int, offset: float
) -> Ring:
    """``n`` points ``centre + radius (cos a u + sin a v)``, a = 2 pi (i + offset) / n."""
    frac = (np.arange(n) + offset) / n
    ang = 2.0 * np.pi * frac
    pts = centre + radius * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)
    return Ring(pts, frac % 1.0)


def pole(point: FloatArray) -> Ring:
    return Ring(np.asarray(point, dtype=np.float64).reshape(1, 3), np.zeros(1))


def tube_rings(curve: Curve, radius: float, spacing: float, caps: tuple[str, str]) -> list[Ring]:
    """Rings of a tube of ``radius`` swept along ``curve``, with end caps.

    ``caps`` gives the start and end cap: ``"hemi"`` (hemisphere) or ``"flat"`` (disc).
    Rings are staggered by half a step; the axial step shrinks with curvature so the
    outside of bends keeps edges below ``spacing``.
    """
    n = ring_count(2.0 * np.pi * radius, spacing)
    row = spacing * ROW_FACTOR
    axial_step = row / (1.0 + radius * curve.max_curvature)
    m = max(1, math.ceil(curve.length / axial_step))
    s = np.linspace(0.0, curve.length, m + 1)
    x, t = curve.at(s)
    normals = rotation_minimizing_normals(x, t, perpendicular(t[0]))
    binormals = np.cross(t, normals)

    def cap(end: int, kind: str) -> list[Ring]:
        centre, tangent = x[end], t[end] * (1.0 if end == -1 else -1.0)
        u, v = normals[end], binormals[end]
        rings: list[Ring] = []
        if kind == "hemi":
            q = max(2, math.ceil(0.5 * np.pi * radius / row))
            for j in range(1, q):
                phi = 0.5 * np.pi * j / q
                rr = radius * math.cos(phi)
                c = centre + radius * math.sin(phi) * tangent
                rings.append(
                    circle_ring(c, u, v, rr, ring_count(2 * np.pi * rr, spacing), 0.5 * (j % 2))
                )
            rings.append(pole(centre + radius * tangent))
        elif kind == "flat":
            q = max(2, math.ceil(radius / row))
            for j in range(1, q):
                rr = radius * (1.0 - j / q)
                rings.append(
                    circle_ring(
                        centre, u, v, rr, ring_count(2 * np.pi * rr, spacing), 0.5 * (j % 2)
                    )
                )
            rings.append(pole(centre))
        else:
            raise ValueError(f"unknown cap {kind!r}")
        return rings

    body = [
        circle_ring(x[k], normals[k], binormals[k], radius, n, 0.5 * (k % 2)) for k in range(m + 1)
    ]
    return cap(0, caps[0])[::-1] + body + cap(-1, caps[1])


def revolution_rings(profile: FloatArray, spacing: float) -> list[Ring]:
    """Rings of the surface made by turning a (radius, y) profile about the +Y axis.

    ``profile`` (k, 2) must start and end on the axis (radius 0); those become poles.
    Points are ``(r cos a, y, -r sin a)``; the returned surface's outward side is decided
    by the caller.
    """
    pts = resample(profile, spacing * ROW_FACTOR)
    rings: list[Ring] = []
    for k, (r, y) in enumerate(pts):
        if k in (0, len(pts) - 1):
            rings.append(pole(np.array([0.0, y, 0.0])))
            continue
        rings.append(
            circle_ring(
                np.array([0.0, y, 0.0]),
                np.array([1.0, 0.0, 0.0]),
                np.array([0.0, 0.0, -1.0]),
                float(r),
                ring_count(2.0 * np.pi * float(r), spacing),
                0.5 * (k % 2),
            )
        )
    return rings


def geodesic_sphere(
    centre: FloatArray, radius: float, spacing: float
) -> tuple[FloatArray, IndexArray]:
    """Class-I geodesic sphere: each icosahedron face split into f x f, projected.

    The frequency f is the smallest whose longest edge is at most ``spacing``.
    """
    phi = (1.0 + math.sqrt(5.0)) / 2.0
    ico_v = unit(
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
        pts = unit(pts).reshape(-1, 3)
        tris = []
        for i in range(freq):
            for j in range(freq - i):
                tris.append((local[i, j], local[i + 1, j], local[i, j + 1]))
                if i + j + 1 < freq:
                    tris.append((local[i + 1, j], local[i + 1, j + 1], local[i, j + 1]))
        tri_local = np.array(tris, dtype=np.int64)
        per_face = len(ii)
        faces = (tri_local[None, :, :] + per_face * np.arange(20)[:, None, None]).reshape(-1, 3)
        vertices, faces = merge_vertices(pts, faces)
        if max_edge(vertices * radius, faces) <= spacing:
            return centre + radius * vertices, faces
        freq += 1


def max_edge(vertices: FloatArray, faces: IndexArray) -> float:
    tri = vertices[faces]
    lengths = np.linalg.norm(tri - np.roll(tri, -1, axis=1), axis=2)
    return float(lengths.max())


class Surface(Protocol):
    """The exact surface of one primitive a shape is built from."""

    def distance(self, points: FloatArray) -> FloatArray:
        """Unsigned distance (p,) from points (p, 3) to the surface."""
        ...

    def project(self, points: FloatArray) -> FloatArray:
        """Nearest surface points (p, 3) of points (p, 3)."""
        ...


@dataclass(frozen=True)
class SphereSurface:
    centre: FloatArray
    radius: float

    def distance(self, points: FloatArray) -> FloatArray:
        distance = np.abs(np.linalg.norm(points - self.centre, axis=1) - self.radius)
        return np.asarray(distance, dtype=np.float64)

    def project(self, points: FloatArray) -> FloatArray:
        return np.asarray(self.centre + self.radius * unit(points - self.centre), dtype=np.float64)


@dataclass(frozen=True)
class TubeSurface:
    """Points at distance ``radius`` from a polyline (a swept tube with round ends)."""

    axis: FloatArray
    radius: float

    def distance(self, points: FloatArray) -> FloatArray:
        d, _, _ = polyline_nearest(points, self.axis)
        return np.abs(d - self.radius)

    def project(self, points: FloatArray) -> FloatArray:
        _, _, foot = polyline_nearest(points, self.axis)
        return np.asarray(foot + self.radius * unit(points - foot), dtype=np.float64)


@dataclass(frozen=True)
class RevolutionSurface:
    """The surface swept by a (radius, y) profile turning about the +Y axis."""

    profile: FloatArray

    def _nearest(self, points: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        radial = np.hypot(points[:, 0], points[:, 2])
        flat = np.column_stack([radial, points[:, 1], np.zeros(len(points))])
        line = np.column_stack([self.profile, np.zeros(len(self.profile))])
        d, _, foot = polyline_nearest(flat, line)
        return d, radial, foot

    def distance(self, points: FloatArray) -> FloatArray:
        return self._nearest(points)[0]

    def project(self, points: FloatArray) -> FloatArray:
        _, radial, foot = self._nearest(points)
        scale = foot[:, 0] / np.maximum(radial, 1e-300)
        return np.column_stack([points[:, 0] * scale, foot[:, 1], points[:, 2] * scale])


@dataclass(frozen=True)
class BoxSurface:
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
class WellSurface:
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


def nearest_surface(points: FloatArray, surfaces: Sequence[Surface]) -> IndexArray:
    """Index of the surface nearest to each point (ties: the lowest index, the body)."""
    distances = np.stack([srf.distance(points) for srf in surfaces], axis=1)
    return np.asarray(np.argmin(distances, axis=1), dtype=np.int64)


def to_manifold(vertices: FloatArray, faces: IndexArray) -> object:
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


def union(
    parts: Sequence[tuple[FloatArray, IndexArray]],
) -> tuple[FloatArray, IndexArray, BoolArray]:
    """Union of closed, outward-oriented meshes with manifold3d.

    Returns the vertices (n, 3), faces (m, 3) and a mask (n,) of the vertices the boolean
    created (those on the intersection curves).
    """
    import manifold3d

    solids = [to_manifold(v, f) for v, f in parts]
    result = manifold3d.Manifold.batch_boolean(solids, manifold3d.OpType.Add)
    vertices, faces = from_manifold(result)
    dist, _ = cKDTree(np.concatenate([v for v, _ in parts])).query(vertices)
    return vertices, faces, dist > MERGE_TOLERANCE_M


def triangle_min_angle(tri: FloatArray) -> FloatArray:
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


def collapse_short_edges(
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
            cos = np.einsum("ij,ij->i", unit(n_old), unit(n_new))
            if not np.all(cos > 0.5):
                continue
            if max_edge(vertices, new) > max_length:
                continue
            before = float(triangle_min_angle(vertices[faces[list(shared) + moved]]).min())
            quality = float(triangle_min_angle(new_tri).min())
            score = quality + (KEEP_SEAM_BONUS if keep[kept] and not keep[dropped] else 0.0)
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


def flip_caps(vertices: FloatArray, faces: IndexArray) -> IndexArray:
    """Flip the long edge of "cap" slivers (an angle above :data:`CAP_ANGLE`).

    A flip is done only if the two faces sharing the edge are nearly coplanar (normals
    within :data:`FLIP_MAX_DIHEDRAL`, so creases are not cut), the new diagonal is not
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
    for f in np.nonzero(ang.max(axis=1) > CAP_ANGLE)[0].tolist():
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
        n_old = unit(np.cross(old_tri[:, 1] - old_tri[:, 0], old_tri[:, 2] - old_tri[:, 0]))
        n_new = unit(np.cross(new_tri[:, 1] - new_tri[:, 0], new_tri[:, 2] - new_tri[:, 0]))
        if float(n_old[0] @ n_old[1]) < math.cos(FLIP_MAX_DIHEDRAL):
            continue
        if float(np.min(n_new @ n_old.T)) < math.cos(FLIP_MAX_DIHEDRAL):
            continue
        if triangle_min_angle(new_tri).min() <= triangle_min_angle(old_tri).min():
            continue
        faces[f], faces[g] = new[0], new[1]
    return faces


def finish(
    vertices: FloatArray,
    faces: IndexArray,
    edge_length: float,
    surfaces: Sequence[Surface],
    seam: BoolArray | None = None,
) -> tuple[FloatArray, IndexArray]:
    """Clean up a closed mesh: orient it outward, remove seam needles, bound edge lengths.

    1. Flip the mesh if its volume is negative.
    2. If it came from a boolean (``seam`` given), collapse edges shorter than
       :data:`SHORT_EDGE_FRACTION` of ``edge_length`` (see :func:`collapse_short_edges`).
    3. Staggered rings of equal size never exceed the bound, but a band between rings of
       different sizes can hold a quad diagonal of up to ~1.3 spacings; manifold3d's
       ``refine_to_length`` bisects exactly the long edges (conformingly), and the new
       vertices are moved onto the nearest exact ``surfaces`` (chord midpoints would sit
       inside curved surfaces). Repeated until no edge exceeds ``edge_length``.
    """
    vertices, faces = orient_outward(vertices, faces)
    if seam is not None:
        for _ in range(2):  # a second pass catches needles whose neighbours changed
            kept_seam = seam
            before = len(vertices)
            vertices, faces, seam = collapse_short_edges(
                vertices,
                faces,
                kept_seam,
                SHORT_EDGE_FRACTION * edge_length,
                edge_length,
                SEAM_SHIFT_FRACTION * edge_length,
            )
            if len(vertices) == before:
                break
        faces = flip_caps(vertices, faces)
    for _ in range(4):
        if max_edge(vertices, faces) <= edge_length:
            return vertices, faces
        refined = to_manifold(vertices, faces).refine_to_length(  # type: ignore[attr-defined]
            edge_length * SPACING_SAFETY
        )
        new_vertices, faces = from_manifold(refined)
        dist, _ = cKDTree(vertices).query(new_vertices)
        added = dist > MERGE_TOLERANCE_M
        if surfaces and added.any():
            pts = new_vertices[added]
            label = nearest_surface(pts, surfaces)
            for k, srf in enumerate(surfaces):
                sel = label == k
                if sel.any():
                    pts[sel] = srf.project(pts[sel])
            new_vertices[added] = pts
        vertices = new_vertices
    raise RuntimeError("refinement left an edge longer than the requested length")


def from_manifold(solid: object) -> tuple[FloatArray, IndexArray]:
    mesh = solid.to_mesh64()  # type: ignore[attr-defined]
    vertices = np.array(mesh.vert_properties, dtype=np.float64)[:, :3]
    faces = np.array(mesh.tri_verts, dtype=np.int64)
    used = np.unique(faces)
    if len(used) != len(vertices):
        remap = -np.ones(len(vertices), dtype=np.int64)
        remap[used] = np.arange(len(used))
        vertices, faces = vertices[used], remap[faces]
    return vertices, faces


def face_labels(vertices: FloatArray, faces: IndexArray, surfaces: Sequence[Surface]) -> IndexArray:
    """The face-mask rule: each face goes to the surface nearest to its centroid."""
    return nearest_surface(centroids(vertices, faces), surfaces)


def centroids(vertices: FloatArray, faces: IndexArray) -> FloatArray:
    return np.asarray(vertices[faces].mean(axis=1), dtype=np.float64)


def signed_volume(vertices: FloatArray, faces: IndexArray) -> float:
    tri = vertices[faces]
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0)


def orient_outward(vertices: FloatArray, faces: IndexArray) -> tuple[FloatArray, IndexArray]:
    """Flip a consistently wound closed mesh if its volume is negative."""
    if signed_volume(vertices, faces) < 0.0:
        faces = faces[:, ::-1].copy()
    return vertices, faces


def arc(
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


def square_boundary(cx: float, cz: float, half: float, n_side: int, y: float) -> Ring:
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
    return Ring(pts, ang)


def blend_rings(
    cx: float,
    cz: float,
    half: float,
    hole_radius: float,
    y: float,
    n_side: int,
    n_hole: int,
    spacing: float,
) -> list[Ring]:
    """Rings tiling a square (x-z plane at height y) around a central circular hole of
    ``hole_radius`` (or around a centre pole if it is 0), from the hole out to the square's
    boundary. Intermediate rings blend the circle into the square and carry points at equal
    arc length."""
    ang = np.linspace(0.0, 2.0 * np.pi, 4097)[:-1]
    square_r = half / np.maximum(np.abs(np.cos(ang)), np.abs(np.sin(ang)))
    gap = float(np.max(square_r) - hole_radius)
    n_rings = max(2, math.ceil(gap / (spacing * ROW_FACTOR)))
    rings: list[Ring] = []
    if hole_radius > 0.0:
        rings.append(
            circle_ring(
                np.array([cx, y, cz]),
                np.array([1.0, 0.0, 0.0]),
                np.array([0.0, 0.0, 1.0]),
                hole_radius,
                n_hole,
                0.0,
            )
        )
    else:
        rings.append(pole(np.array([cx, y, cz])))
    for k in range(1, n_rings):
        t = k / n_rings
        rad = (1.0 - t) * hole_radius + t * square_r
        loop = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
        closed = np.vstack([loop, loop[:1]])
        seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        n = ring_count(float(cum[-1]), spacing)
        target = (np.arange(n) + 0.5 * (k % 2)) / n * cum[-1]
        ang_ext = np.append(ang, 2.0 * np.pi)
        a = np.interp(target, cum, ang_ext)
        r = np.interp(a, ang_ext, np.append(rad, rad[0]))
        pts = np.column_stack([cx + r * np.cos(a), np.full(n, y), cz + r * np.sin(a)])
        rings.append(Ring(pts, a / (2.0 * np.pi) % 1.0))
    rings.append(square_boundary(cx, cz, half, n_side, y))
    return rings


def rows(
    origin: FloatArray, u: FloatArray, v: FloatArray, len_u: float, n_u: int, len_v: float, n_v: int
) -> list[Ring]:
    """Staggered rows tiling the rectangle ``origin + a u + b v`` (a in [0, len_u],
    b in [0, len_v]). Even rows have ``n_u`` equal segments; odd rows are shifted by half
    a segment (with half segments at both ends). ``n_v`` must be even so that the first and
    last rows are unshifted."""
    rows: list[Ring] = []
    for k in range(n_v + 1):
        if k % 2 == 0:
            a = np.linspace(0.0, 1.0, n_u + 1)
        else:
            a = np.concatenate([[0.0], (np.arange(n_u) + 0.5) / n_u, [1.0]])
        b = k / n_v * len_v
        rows.append(Ring(origin + (a * len_u)[:, None] * u + b * v, a))
    return rows


def constant_direction(direction: FloatArray) -> Callable[[FloatArray], FloatArray]:
    """An ``outward`` callback for a flat piece: the same direction at every centroid."""

    def outward(centroids: FloatArray) -> FloatArray:
        return np.tile(direction, (len(centroids), 1))

    return outward
