"""Tubes the sweep cannot find: short thick limbs, steps of a shaft, short through-holes.

Plumber's sweep rolls a sphere of radius ``R`` along a tube and needs about two steps of
``R`` to see one; a limb about as long as it is wide (a teddy bear's arm, a knob), a step
of a stepped shaft or a hole through a plate no longer than it is wide is shorter. The body
split (:mod:`handhold.constrictions`) already cuts such limbs off at their junctions; here
the pieces become tubes with sections and radii, found from plane sections across an axis:

- **Steps** (:func:`shaft_steps`): a connected part whose plane sections across its
  principal axis are round loops centred on it, and whose radius jumps from one constant
  value to another, is a stepped shaft; each step (a run of sections of one radius) is a
  tube, linked to its neighbours, the shaft's flat ends its caps. The shoulder between
  two steps is the end of the wider one.
- **Stubs** (:func:`stub_tubes`): a body part that hangs off one other part at a single
  cut, that no swept tube touches, and whose plane sections across the cut's normal are
  single round loops no wider than the cut (a bulb like a head is not a stub), is a
  protrusion: its end 0 is the cut (``stop="body"``), its end 1 the cap beyond the last
  section whose radius is at least :attr:`PartTubeParams.cap_radius_fraction` of the
  widest.

Every threshold is in :class:`PartTubeParams`, with its reason; they are ours (the paper
has none of this), chosen on the synthetic shapes and the PSB models.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

__all__ = ["PartTubeParams", "PlaneLoop", "StepParams", "plane_loops", "shaft_steps", "stub_tubes"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class PartTubeParams:
    """Thresholds of the tubes found from plane sections.

    Attributes
    ----------
    n_sections : int, default 8
        Planes across a stub's axis, evenly spaced from its cut to its tip.
    max_aspect : float, default 2.5
        A stub's every section must be at most this many times as long as it is wide
        (the loop's principal axes): a limb is round, a plate's corner or a wing is flat.
    max_bulge : float, default 1.25
        A stub's sections may be at most this times the cut's radius: a limb narrows or
        keeps its width beyond its junction; a head beyond a neck widens.
    axis_radius_fraction : float, default 0.85
        A stub's axis is the line through the centres of its sections at least this
        fraction of the widest (its shaft, not its round tip).
    axis_passes : int, default 6
        At most this many passes of slicing and refitting the axis (each pass stops
        early once the axis moves by less than half a degree).
    max_parent_ratio : float, default 0.5
        A stub's widest section may be at most this times the radius of the sphere with
        the area of the part it hangs off: a limb is thinner than its body; the top of a
        bust's head or an ant's abdomen is not.
    min_length_ratio : float, default 0.6
        A stub's skeleton must be at least this times its widest section's radius: a
        limb reaches out; the corner of a plate cut off by the body split is shorter.
    cap_radius_fraction : float, default 0.5
        The cap starts after the last section at least this fraction of the widest one:
        the round tip of a limb is its cap, as the sweep's last sphere swallows it.
    """

    n_sections: int = 8
    max_aspect: float = 2.5
    max_bulge: float = 1.25
    axis_radius_fraction: float = 0.85
    axis_passes: int = 6
    max_parent_ratio: float = 0.5
    min_length_ratio: float = 0.6
    cap_radius_fraction: float = 0.5


@dataclass(frozen=True, eq=False)
class PlaneLoop:
    """One closed loop where a plane cuts a set of faces.

    Attributes
    ----------
    points : (k, 3) float64
        The crossings, in order round the loop.
    faces : (k,) int64
        The face each segment (points ``i`` to ``i + 1``) lies in.
    centre : (3,) float64
        Length-weighted centre of the segments.
    radius : float
        Length-weighted mean distance of the segments' midpoints to the centre.
    perimeter : float
    aspect : float
        How much longer than wide: square root of the ratio of the two largest principal
        moments of the points.
    convexity : float
        Length-weighted mean cosine between the crossed faces' normals and the direction
        from the centre (> 0: the surface faces away from the centre).
    """

    points: FloatArray
    faces: IntArray
    centre: FloatArray
    radius: float
    perimeter: float
    aspect: float
    convexity: float


def plane_loops(
    vertices: FloatArray,
    faces: IntArray,
    face_ids: IntArray,
    origin: FloatArray,
    normal: FloatArray,
    normals: FloatArray,
) -> tuple[list[PlaneLoop], bool]:
    """The closed loops where the plane through ``origin`` with unit ``normal`` cuts the
    faces ``face_ids`` of the mesh, and True; no loops and False when some crossing does
    not close into a loop (the plane leaves the set of faces through its border)."""
    return _plane_loops(vertices, faces, face_ids, (vertices - origin) @ normal, normals)


def _plane_loops(
    vertices: FloatArray,
    faces: IntArray,
    face_ids: IntArray,
    d: FloatArray,
    normals: FloatArray,
) -> tuple[list[PlaneLoop], bool]:
    """:func:`plane_loops` with the vertices' signed distances ``d`` to the plane (in the
    core, ``parts::plane_loops``): vertices within 1e-12 of the plane count as above it,
    so every crossing is on an edge's interior; loops of fewer than three points are
    dropped."""
    from handhold import _core

    got = _core.plane_loops(
        np.ascontiguousarray(vertices, dtype=np.float64),
        np.ascontiguousarray(faces, dtype=np.int64),
        np.ascontiguousarray(face_ids, dtype=np.int64).ravel(),
        np.ascontiguousarray(d, dtype=np.float64),
        np.ascontiguousarray(normals, dtype=np.float64),
    )
    if got is None:
        return [], False
    return [
        PlaneLoop(
            points=pts,
            faces=fids,
            centre=np.asarray(centre, dtype=np.float64),
            radius=radius,
            perimeter=perimeter,
            aspect=aspect,
            convexity=convexity,
        )
        for pts, fids, centre, radius, perimeter, aspect, convexity in got
    ], True


class _Slicer:
    """Plane sections of the faces ``fids`` across ``axis`` at depths ``t`` from
    ``centre``: the vertices' depths are computed once, and each plane looks only at the
    faces whose depth range holds it."""

    def __init__(
        self,
        vertices: FloatArray,
        faces: IntArray,
        fids: IntArray,
        centre: FloatArray,
        axis: FloatArray,
        normals: FloatArray,
    ) -> None:
        self.vertices, self.faces, self.fids, self.normals = vertices, faces, fids, normals
        self.depth = (vertices - centre) @ axis
        fd = self.depth[faces[fids]]
        self.lo, self.hi = fd.min(axis=1), fd.max(axis=1)

    def __call__(self, t: float) -> tuple[list[PlaneLoop], bool]:
        near = self.fids[(self.lo <= t) & (self.hi >= t)]
        return _plane_loops(self.vertices, self.faces, near, self.depth - t, self.normals)


def loop_aspect(points: FloatArray) -> float:
    """Square root of the ratio of the two largest principal moments of ``points`` (1 for
    a circle, ``a / b`` for an ellipse), as the core's ``loop_aspect``."""
    c = points - points.mean(axis=0)
    ev = np.linalg.eigvalsh(c.T @ c / max(len(points), 1))
    return float(np.sqrt(ev[2] / ev[1])) if ev[1] > 0 else float("inf")


def _face_normals(vertices: FloatArray, faces: IntArray) -> FloatArray:
    """Unit normal of every face, zero for a degenerate one (in the core,
    ``parts::face_normals``: numpy's cross product and norm, bit for bit)."""
    from handhold import _core

    return _core.face_normals(
        np.ascontiguousarray(vertices, dtype=np.float64),
        np.ascontiguousarray(faces, dtype=np.int64),
    )


def _sections(
    vertices: FloatArray,
    faces: IntArray,
    fids: IntArray,
    centre: FloatArray,
    axis: FloatArray,
    t_max: float,
    cut_radius: float,
    normals: FloatArray,
    p: PartTubeParams,
) -> list[tuple[float, PlaneLoop]] | None:
    """Plane sections of a stub at ``n_sections`` depths along ``axis``; None when one is
    flat or wider than the cut allows, or fewer than two are single closed loops."""
    sections: list[tuple[float, PlaneLoop]] = []
    cut = _Slicer(vertices, faces, fids, centre, axis, normals)
    for k in range(p.n_sections):
        t = t_max * (k + 0.5) / p.n_sections
        loops, closed = cut(t)
        if len(loops) != 1 or not closed:
            if sections:
                break  # the tip is ragged: what was found so far is the tube
            continue  # the cut is not planar: the first planes may cross it
        lp = loops[0]
        if lp.aspect > p.max_aspect or lp.radius > p.max_bulge * cut_radius:
            return None
        sections.append((t, lp))
    return sections if len(sections) >= 2 else None


def _vertex_mask(n: int, faces: IntArray) -> npt.NDArray[np.bool_]:
    m = np.zeros(n, dtype=np.bool_)
    m[faces.ravel()] = True
    return m


def stub_tubes(
    vertices: FloatArray,
    faces: IntArray,
    face_body: IntArray,
    n_bodies: int,
    links: list[tuple[int, int]],
    touched: set[int],
    params: PartTubeParams | None = None,
) -> list[dict[str, Any]]:
    """Body parts that are short thick limbs, as tubes.

    Parameters
    ----------
    vertices, faces
        The mesh.
    face_body : (m,) int64
        Part id per face, -1 on tube faces (after :func:`~handhold.constrictions.split_bodies`).
    n_bodies : int
    links : list of (int, int)
        Parts that touch.
    touched : set of int
        Parts some swept tube's end touches: they are not stubs (a hoof at a leg's end).

    Returns
    -------
    list of dict
        Per stub: ``part`` (its body id), ``parent`` (the part it hangs off), ``faces``,
        ``cap_faces``, ``sections`` (list of :class:`PlaneLoop`, cut first) and
        ``convexity``.
    """
    p = params or PartTubeParams()
    neighbours: dict[int, list[int]] = {}
    for a, b in links:
        neighbours.setdefault(a, []).append(b)
        neighbours.setdefault(b, []).append(a)
    normals = _face_normals(vertices, faces)
    out = []
    for part in range(n_bodies):
        nb = neighbours.get(part, [])
        if len(nb) != 1 or part in touched:
            continue
        stub = _stub(vertices, faces, face_body, part, nb[0], normals, p)
        if stub is not None:
            out.append(stub)
    return out


def _stub(
    vertices: FloatArray,
    faces: IntArray,
    face_body: IntArray,
    part: int,
    parent: int,
    normals: FloatArray,
    p: PartTubeParams,
) -> dict[str, Any] | None:
    mine = face_body == part
    # A part is a leaf of the shape only if its parent is its sole neighbour in the whole
    # mesh (no tube face touches it either).
    n = len(vertices)
    in_part = _vertex_mask(n, faces[mine])
    border = in_part & _vertex_mask(n, faces[~mine])
    cut = in_part & _vertex_mask(n, faces[face_body == parent])
    if not cut.any() or np.any(border & ~cut):
        return None
    cut_pts = vertices[cut]
    centre = cut_pts.mean(axis=0)
    _, _, vt = np.linalg.svd(cut_pts - centre, full_matrices=False)
    axis = vt[2]
    fids = np.flatnonzero(mine)
    part_v = np.unique(faces[fids])
    cut_radius = float(np.linalg.norm(cut_pts - centre, axis=1).mean())
    found = None
    # The cut's normal is only near the limb's axis (a limb meets a body at a slant);
    # the centres of slanted sections of a cylinder still lie on its axis, so the line
    # through the centres of the wide sections (not the tip's: slanted sections of a
    # round tip are centred on the slant) is the axis of the next pass.
    for refine in (True,) * p.axis_passes + (False,):
        depth = (vertices[part_v] - centre) @ axis
        if abs(depth.max()) < abs(depth.min()):
            axis, depth = -axis, -depth
        t_max = float(depth.max())
        if t_max <= 0:
            return None
        found = _sections(vertices, faces, fids, centre, axis, t_max, cut_radius, normals, p)
        if found is None:
            return None
        if not refine:
            break
        widest = max(lp.radius for _, lp in found)
        cs = np.array(
            [lp.centre for _, lp in found if lp.radius >= p.axis_radius_fraction * widest]
        )
        if len(cs) < 2:
            break
        _, _, vt = np.linalg.svd(cs - cs.mean(axis=0), full_matrices=False)
        new_axis = vt[0] if vt[0] @ axis > 0 else -vt[0]
        if new_axis @ axis > np.cos(np.radians(0.5)):
            break
        centre = cs.mean(axis=0) - ((cs.mean(axis=0) - centre) @ new_axis) * new_axis
        axis = new_axis
    sections = found
    assert sections is not None
    widest = max(lp.radius for _, lp in sections)
    tri = vertices[faces[face_body == parent]]
    parent_area = (
        0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    )
    if widest > p.max_parent_ratio * np.sqrt(parent_area / (4 * np.pi)):
        return None
    last = max(i for i, s in enumerate(sections) if s[1].radius >= p.cap_radius_fraction * widest)
    keep = sections[: last + 1]
    if len(keep) < 2:
        return None
    centres = np.array([lp.centre for _, lp in keep])
    if np.linalg.norm(np.diff(centres, axis=0), axis=1).sum() < p.min_length_ratio * widest:
        return None
    t_last = keep[-1][0]
    face_depth = ((vertices[faces[fids]] - centre) @ axis).min(axis=1)
    cap = fids[face_depth > t_last]
    convexity = float(np.mean([lp.convexity for _, lp in keep]))
    if convexity <= 0:
        return None
    return {
        "part": part,
        "parent": parent,
        "faces": fids,
        "cap_faces": cap,
        "sections": [lp for _, lp in keep],
        "convexity": convexity,
    }


@dataclass(frozen=True)
class StepParams:
    """Thresholds of the stepped-shaft finder (:func:`shaft_steps`).

    Attributes
    ----------
    n_slices : int, default 120
        Planes across the shaft's axis, evenly spaced along it: a step shorter than
        about two spacings is not seen.
    n_probe : int, default 12
        Planes tried first; a part that fails on one of them is not a shaft (cheap).
    max_aspect : float, default 1.2
        Every loop of a shaft's section is round: at most this many times as long as
        wide.
    max_offset : float, default 0.05
        ... and centred on the axis: within this times the widest loop's radius.
    min_loop_fraction : float, default 0.25
        Loops smaller than this times the outer loop's radius are ignored (where a plane
        grazes a shoulder, a mesh's slivers give tiny loops).
    min_valid : float, default 0.85
        At least this fraction of the planes must give such sections (the planes at the
        very ends may graze a chamfer).
    min_step : float, default 0.08
        A step is where the radius jumps by at least this fraction between neighbouring
        planes; a taper changes it gradually.
    min_shoulder : float, default 0.3
        ... and between the two planes of a jump, the faces across the axis (normal
        within 26 degrees of it) must cover at least this fraction of the ring between
        the two radii: a shoulder. A round end or a cone is slanted there.
    min_run : int, default 3
        A run of fewer planes between two jumps (a chamfer, a groove) joins its
        neighbour.
    max_taper : float, default 0.1
        Each step is a cylinder: its radius varies by at most this fraction over its
        planes (the ``trim_fraction`` at each of its ends aside, where a chamfer that
        joined it lies); else the part is not a shaft (a vase's curve, a cone).
    trim_fraction : float, default 0.2
    max_sections : int, default 8
        Sections kept per step (evenly among its planes).
    min_faces : int, default 200
        Connected parts of fewer faces are not tried.
    """

    n_slices: int = 120
    n_probe: int = 12
    max_aspect: float = 1.2
    max_offset: float = 0.05
    min_loop_fraction: float = 0.25
    min_valid: float = 0.85
    min_step: float = 0.08
    min_shoulder: float = 0.3
    min_run: int = 3
    max_taper: float = 0.1
    trim_fraction: float = 0.2
    max_sections: int = 8
    min_faces: int = 200


def _shaft_slice(
    cut: _Slicer, centre: FloatArray, axis: FloatArray, t: float, p: StepParams
) -> PlaneLoop | None:
    """The outer loop of a round section centred on the axis at ``t``, else None."""
    loops, closed = cut(t)
    if not loops or not closed:
        return None
    outer = max(loops, key=lambda lp: lp.radius)
    for lp in loops:
        if lp.radius < p.min_loop_fraction * outer.radius:
            continue  # a sliver where the plane grazes a shoulder
        off = lp.centre - centre
        off -= (off @ axis) * axis
        if lp.aspect > p.max_aspect or np.linalg.norm(off) > p.max_offset * outer.radius:
            return None
    return outer


def shaft_steps(
    vertices: FloatArray, faces: IntArray, p: StepParams | None = None
) -> list[list[dict[str, Any]]]:
    """Connected parts of the mesh that are stepped shafts (round sections centred on one
    axis, whose radius jumps), cut into their steps.

    Returns
    -------
    list of list of dict
        Per shaft, its steps in order along the axis, each ``faces`` (its faces: the
        shoulder between two steps goes to the wider one, whose end it is),
        ``sections`` (:class:`PlaneLoop`, along the axis), ``cap_faces`` (per end: the
        shaft's flat end at end 0 of the first step and end 1 of the last, else empty)
        and ``convexity``.
    """
    from handhold.constrictions import _face_components

    p = p or StepParams()
    normals = _face_normals(vertices, faces)
    out = []
    for comp in _face_components(faces):
        if len(comp) < p.min_faces:
            continue
        steps = _steps_of(vertices, faces, comp, normals, p)
        if steps is not None:
            out.append(steps)
    return out


def _steps_of(
    vertices: FloatArray,
    faces: IntArray,
    fids: IntArray,
    normals: FloatArray,
    p: StepParams,
) -> list[dict[str, Any]] | None:
    # The axis: principal axis of the surface, area-weighted (a mesh's vertices are
    # denser where its edges were split, which would tilt a vertex fit).
    tri = vertices[faces[fids]]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if not area.sum() > 0:
        return None
    fc = tri.mean(axis=1)
    centre = (area[:, None] * fc).sum(axis=0) / area.sum()
    rel = fc - centre
    _, vec = np.linalg.eigh((area[:, None, None] * rel[:, :, None] * rel[:, None, :]).sum(0))
    axis = vec[:, 2]
    # The extremes of the depth over the part's vertices: its faces' depth ranges.
    cut = _Slicer(vertices, faces, fids, centre, axis, normals)
    lo, hi = float(cut.lo.min()), float(cut.hi.max())
    if not hi > lo:
        return None

    def at(k: int, n: int) -> float:
        return lo + (hi - lo) * (k + 0.5) / n

    for k in range(1, p.n_probe - 1):
        if _shaft_slice(cut, centre, axis, at(k, p.n_probe), p) is None:
            return None
    ts = np.array([at(k, p.n_slices) for k in range(p.n_slices)])
    loops = [_shaft_slice(cut, centre, axis, t, p) for t in ts]
    ok = np.array([lp is not None for lp in loops])
    if ok.mean() < p.min_valid:
        return None
    idx = np.flatnonzero(ok)
    r = np.array([loops[i].radius for i in idx])  # type: ignore[union-attr]
    jump = np.abs(np.diff(np.log(r))) > np.log1p(p.min_step)
    # A step has a shoulder: between the two planes of the jump, most of the surface is
    # across the axis (a round end or a cone has slanted faces there: no step).
    f_depth = (fc - centre) @ axis
    f_across = np.abs(normals[fids] @ axis) > 0.9
    jumps: list[int] = []
    for k in np.flatnonzero(jump).tolist():
        between = (f_depth > ts[idx[k]]) & (f_depth < ts[idx[k + 1]])
        ring = np.pi * abs(float(r[k + 1]) ** 2 - float(r[k]) ** 2)
        if float(area[between & f_across].sum()) >= p.min_shoulder * ring:
            jumps.append(int(k))
    # A run of fewer than min_run planes (a chamfer, a groove) joins its neighbour.
    while True:
        bounds = [0, *[k + 1 for k in jumps], len(idx)]
        lengths = [b - a for a, b in itertools.pairwise(bounds)]
        short = [k for k in range(len(lengths)) if lengths[k] < p.min_run]
        if not short or not jumps:
            break
        k = short[0]
        jumps.pop(min(k, len(jumps) - 1) if k > 0 else 0)
    if not jumps:
        return None
    bounds = [0, *[k + 1 for k in jumps], len(idx)]
    a: int
    b: int
    for a, b in itertools.pairwise(bounds):
        trim = max(1, int(p.trim_fraction * (b - a)))
        rr = r[a + trim : b - trim] if b - a > 2 * trim else r[a:b]
        if rr.max() > (1 + p.max_taper) * rr.min():
            return None  # not a cylinder: a vase's curve, a cone
    # Boundaries: midway between the two planes of each jump.
    cuts = [0.5 * (ts[idx[k]] + ts[idx[k + 1]]) for k in jumps]
    run = np.searchsorted(np.asarray(cuts), ts[idx])
    run_r = [float(np.median(r[run == k])) for k in range(len(cuts) + 1)]
    ft = (fc - centre) @ axis
    fstep = np.searchsorted(np.asarray(cuts), ft)
    # A shoulder (a face across the axis, by a cut) is the end of the wider step.
    across = np.abs(normals[fids] @ axis) > 0.9
    spacing = (hi - lo) / p.n_slices
    for j, c in enumerate(cuts):
        near = across & (np.abs(ft - c) < spacing)
        fstep[near] = j if run_r[j] > run_r[j + 1] else j + 1
    steps = []
    first_t, last_t = ts[idx[0]], ts[idx[-1]]
    for k in range(len(cuts) + 1):
        mine = idx[run == k]
        if len(mine) == 0:
            return None
        trim = max(1, int(p.trim_fraction * len(mine)))
        if len(mine) > 2 * trim + 1:
            mine = mine[trim:-trim]  # planes by a shoulder may cross its faces
        keep = mine[
            np.unique(
                np.linspace(0, len(mine) - 1, min(p.max_sections, len(mine))).round().astype(int)
            )
        ]
        secs = [loops[i] for i in keep]
        sf = fids[fstep == k]
        cap = [
            sf[ft[fstep == k] < first_t] if k == 0 else sf[:0],
            sf[ft[fstep == k] > last_t] if k == len(cuts) else sf[:0],
        ]
        steps.append(
            {
                "faces": sf,
                "sections": secs,
                "cap_faces": cap,
                "convexity": float(np.mean([lp.convexity for lp in secs])),
            }
        )
    return steps


@dataclass(frozen=True)
class HoleParams:
    """Thresholds of the short through-hole finder (:func:`short_holes`).

    Attributes
    ----------
    n_rays : int, default 600
        Faces (evenly spread) from which a ray is cast along the outward normal; one that
        meets the surface again facing back crosses a gap: a hole's centre is midway.
    min_opposed : float, default 0.8
        ... facing back: the cosine between the two faces' normals at most ``-`` this.
    radius_factors : tuple of float, default (1.1, 1.25, 1.45, 1.7, 2.0, 2.4)
        Spheres at a candidate centre, of these times the half-gap: the first that cuts
        the surface in a band round the hole (two loops, the rest of the surface still
        connected: a loop round a handle of the genus) starts the tunnel, and it grows
        while the band stays one and its loops stay short.
    growth_factor : float, default 1.5
        The band's loops may grow to this times their first length (a hole's mouth on a
        face of the block makes them much longer).
    min_concavity : float, default 0.5
        The band must face the centre (area-weighted mean cosine): the wall of a hole.
    max_candidates : int, default 40
        Candidate centres tried at most.
    wall_tolerance : float, default 0.1
        The tunnel then takes in the faces connected to its band that are as far from
        its axis as the band (within this fraction) and face it (``|cos|`` to the axis
        below 5 times this): the rest of the hole's wall, up to its mouths.
    n_sections : int, default 6
        Planes across the tunnel's axis.
    """

    n_rays: int = 600
    min_opposed: float = 0.8
    radius_factors: tuple[float, ...] = (1.1, 1.25, 1.45, 1.7, 2.0, 2.4)
    growth_factor: float = 1.5
    min_concavity: float = 0.5
    max_candidates: int = 40
    wall_tolerance: float = 0.1
    n_sections: int = 6


def genus(faces: IntArray, n_vertices: int) -> int:
    """Total genus of a closed mesh (sum over its connected parts; in the core,
    ``parts::genus``)."""
    from handhold import _core

    return int(_core.genus(np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3), n_vertices))


def _boundary_loops(faces: IntArray, sel: IntArray, n_vertices: int) -> list[IntArray]:
    """Vertex sets of the boundary loops of the faces ``sel``."""
    from handhold.constrictions import border_loops

    _, _, nodes, loop = border_loops(faces[sel], n_vertices)
    return [nodes[loop == k] for k in range(int(loop.max()) + 1 if len(loop) else 0)]


def short_holes(
    vertices: FloatArray,
    faces: IntArray,
    free: npt.NDArray[np.bool_],
    n_missing: int,
    p: HoleParams | None = None,
) -> list[dict[str, Any]]:
    """Through-holes the sweep missed, up to ``n_missing`` of them (the genus not yet
    accounted for by handles and tunnels), on the faces ``free`` (no tube's).

    Returns
    -------
    list of dict
        Per hole: ``faces`` (the band of wall round it), ``sections``
        (:class:`PlaneLoop` across its axis) and ``convexity`` (< 0).
    """
    from trimesh import Trimesh
    from trimesh.ray.ray_triangle import RayMeshIntersector

    from handhold.constrictions import _face_components, _face_pairs

    p = p or HoleParams()
    if n_missing <= 0:
        return []
    normals = _face_normals(vertices, faces)
    cent = vertices[faces].mean(axis=1)
    cand_faces = np.flatnonzero(free)
    if len(cand_faces) == 0:
        return []
    cand_faces = cand_faces[:: max(1, len(cand_faces) // p.n_rays)]
    mesh = Trimesh(vertices, faces, process=False)
    eps = 1e-6 * float(np.ptp(vertices, axis=0).max())
    origins = cent[cand_faces] + eps * normals[cand_faces]
    dirs = normals[cand_faces]
    caster = RayMeshIntersector(mesh)  # type: ignore[no-untyped-call]
    locs, rays, tris = caster.intersects_location(origins, dirs)  # type: ignore[no-untyped-call]
    # The nearest hit ahead of each ray (the intersector reports hits behind it too).
    ahead = ((locs - origins[rays]) * dirs[rays]).sum(axis=1)
    fwd = (ahead > 2 * eps) & (tris != cand_faces[rays])
    locs, rays, tris, ahead = locs[fwd], rays[fwd], tris[fwd], ahead[fwd]
    if len(rays) == 0:
        return []
    order0 = np.lexsort((ahead, rays))
    first = order0[np.r_[True, rays[order0][1:] != rays[order0][:-1]]]
    locs, rays, tris = locs[first], rays[first], tris[first]
    opposed = (normals[tris] * normals[cand_faces[rays]]).sum(axis=1) < -p.min_opposed
    rays, tris, locs = rays[opposed], tris[opposed], locs[opposed]
    gap = np.linalg.norm(locs - origins[rays], axis=1)
    centres = 0.5 * (locs + origins[rays])
    # Centres on a bore's axis crowd together: try the most crowded first.
    from scipy.spatial import cKDTree

    tree = cKDTree(centres)
    crowd = np.array(
        [len(tree.query_ball_point(c, 0.25 * g)) for c, g in zip(centres, gap, strict=True)]
    )
    order = np.argsort(-crowd, kind="stable")[: p.max_candidates]
    fa, fb = _face_pairs(faces)
    n = len(vertices)
    taken = np.zeros(len(faces), dtype=np.bool_)
    out: list[dict[str, Any]] = []
    for k in order:
        if len(out) >= n_missing:
            break
        c, r0 = centres[k], 0.5 * gap[k]
        start = cand_faces[rays[k]]
        if taken[start]:
            continue
        best, first_len = None, None
        for f in p.radius_factors:
            rho = f * r0
            inside_v = np.linalg.norm(vertices - c, axis=1) < rho
            inside = inside_v[faces].all(axis=1) & free & ~taken
            if not inside[start]:
                continue
            band = _grow(fa, fb, inside, start)
            loops = _boundary_loops(faces, band, n)
            rest = np.ones(len(faces), dtype=np.bool_)
            rest[band] = False
            ok = len(loops) == 2 and inside[tris[k]] and tris[k] in set(band.tolist())
            if ok:
                ok = len(_face_components(faces[rest])) == len(_face_components(faces))
            if ok:
                rel = c - cent[band]
                w = np.linalg.norm(
                    np.cross(
                        *(vertices[faces[band]][:, 1:] - vertices[faces[band]][:, :1]).transpose(
                            1, 0, 2
                        )
                    ),
                    axis=1,
                )
                cos = (normals[band] * rel).sum(axis=1) / np.maximum(
                    np.linalg.norm(rel, axis=1), 1e-300
                )
                ok = float((w * cos).sum() / max(w.sum(), 1e-300)) >= p.min_concavity
            if not ok:
                if best is not None:
                    break
                continue
            length = sum(float(np.ptp(vertices[lp], axis=0).max()) for lp in loops)
            if first_len is None:
                first_len = length
            elif length > p.growth_factor * first_len:
                break
            best = (band, loops)
        if best is None:
            continue
        band, loops = best
        ends = [vertices[lp].mean(axis=0) for lp in loops]
        axis = ends[1] - ends[0]
        span = float(np.linalg.norm(axis))
        if span <= 0:
            continue
        axis /= span
        # The band stops where the sphere meets the mouths; the wall goes on to them:
        # take the connected faces as far from the axis as the band's and facing it.
        rel = cent - ends[0]
        radial = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
        r_band = float(np.median(radial[band]))
        wall = (np.abs(radial - r_band) < p.wall_tolerance * r_band) & (
            np.abs(normals @ axis) < p.wall_tolerance * 5
        )
        allowed = free & ~taken & wall
        allowed[start] = True
        band = _grow(fa, fb, allowed, int(start))
        depth = rel[band] @ axis
        lo, hi = float(depth.min()), float(depth.max())
        ends = [ends[0] + lo * axis, ends[0] + hi * axis]
        span = hi - lo
        secs = []
        for j in range(p.n_sections):
            t = span * (j + 0.5) / p.n_sections
            found, closed = plane_loops(vertices, faces, band, ends[0] + t * axis, axis, normals)
            if len(found) == 1 and closed:
                secs.append(found[0])
        if len(secs) < 2:
            continue
        taken[band] = True
        out.append(
            {
                "faces": band,
                "sections": secs,
                "convexity": float(np.mean([lp.convexity for lp in secs])),
            }
        )
    return out


def _grow(fa: IntArray, fb: IntArray, allowed: npt.NDArray[np.bool_], start: int) -> IntArray:
    """The faces reachable from ``start`` through ``allowed`` faces sharing edges."""
    keep = allowed[fa] & allowed[fb]
    m = len(allowed)
    g = coo_matrix((np.ones(int(keep.sum())), (fa[keep], fb[keep])), shape=(m, m))
    _, lab = connected_components(g, directed=False)
    return np.flatnonzero((lab == lab[start]) & allowed)
