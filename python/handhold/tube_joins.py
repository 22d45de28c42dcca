"""Tubes joined where the sweep broke one feature in two.

The sweep stops where a section's loop grows (a body, a junction) or outgrows the
sphere (the feature is wider there than the scale). Two ways this cuts one feature a
person sees as one part:

- **Through a junction**: an airplane's fuselage, where the wings join it, is swept from
  the nose and from the tail; each sweep stops where the loop runs out onto the wing, and
  the fuselage becomes two tubes with a band of body between them.
- **Across scales**: a tapering limb (a wing, a plier's handle) is swept at a small scale
  from its thin tip until it outgrows that sphere, and its thick part is found again at a
  larger scale, as a second tube touching the first.

Two tube ends are joined when they face each other on one line and are about as thick
(:class:`JoinParams`), and meet directly (one sweep ran into the other tube) or through a
body within a few radii. A body that is more than the band between them is a junction:
the tube goes through it only if it is round and thicker than every other tube there
(wings on a fuselage), not when it is flat (a bird's wings through its body) or as thick
as what crosses it (a plier's jaw and handle through the pivot). The faces of the body
inside the cylinder between the two ends (the fuselage's skin under the wing roots) join
the tube, and one tube only goes through a junction (a thin bar crossing a thick one stays
two tubes); what is left of that body splits into its connected pieces. A piece that
touches one other tube only, at its end, is that tube's base (a wing's root, up to the
fuselage) and joins it; the rest are bodies, which the body split
(:mod:`handhold.constrictions`) then works on. The joined tube's
sections are the two tubes' in order, and it keeps the two far ends' stops. Every
threshold is ours, tuned on the Princeton Segmentation Benchmark subset
(``bench/psb_eval.py``: airplanes 0.194 -> 0.139, no category worse) and the synthetic
``winged_fuselage``, ``crossed_bars``, ``thick_thin_cross`` and ``tapered_horn``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["JoinParams", "join_tubes"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class JoinParams:
    """Thresholds for joining two tube ends. Lengths are relative to the two tubes' mean
    radius ``r`` (median section radius).

    Attributes
    ----------
    min_alignment : float, default 0.9
        The two tubes' axes at their ends (see ``axis_reach``) are within ``acos`` of this
        of each other, each pointing at the other (25 degrees).
    max_offset : float, default 1.0
        Each end's centre lies within this times ``r`` of the other tube's axis line (the
        PSB fuselages: up to 0.6; an armadillo's forearm against its upper arm's axis:
        1.0 and more, and people cut there).
    max_radius_ratio : float, default 1.7
        The two end sections' radii differ by at most this factor (a wing's tip tube and
        its root tube meet at 1.0-1.65).
    max_gap : float, default 4.0
        The ends are at most this times ``r`` apart along the axis (a fuselage's band
        under the wing roots on the PSB airplanes: 1.3-3.2; an ant's legs facing each
        other across its thorax: 9 and more).
    band_radius : float, default 1.3
        Body faces within this times ``r`` of the axis between the two ends join the tube.
    axis_reach : float, default 6.0
        A tube's axis at an end is the principal direction of its section centres within
        this times ``r`` of the end (at least three): a tube that bends away (a fuselage
        rising to its tail) is judged by its part next to the joint.
    max_gap_rest : float, default 3.0
        Two ends meeting through a body that is, besides the band between them, at most
        this times ``r**2`` (a few rings the sweep missed on a limb or a wing: 0-1.6) are
        always joined. Through a bigger body, a junction (8 and more), only under the two
        rules below.
    max_aspect : float, default 1.5
        Through a junction, both tubes' sections are at the median at most this many
        times as long as they are wide (a fuselage: 1.0-1.3; a bird's wings through its
        body: 3.1).
    min_thicker : float, default 1.25
        Through a junction, every other tube touching it is thinner than ``r`` by at
        least this factor (an airliner's wings against its fuselage: 1.36-2.9; a plier's
        other jaw and handle crossing at the pivot: 1.0-1.15).
    """

    min_alignment: float = 0.9
    max_offset: float = 1.0
    max_radius_ratio: float = 1.7
    max_gap: float = 4.0
    band_radius: float = 1.3
    axis_reach: float = 6.0
    max_gap_rest: float = 3.0
    max_aspect: float = 1.5
    min_thicker: float = 1.25


@dataclass
class _End:
    tube: int
    end: int
    point: FloatArray  # end centre, projected on the tube's axis
    out: FloatArray  # unit axis direction, pointing out of the tube at this end
    centre: FloatArray  # a point on the axis (mean of the section centres)
    axis: FloatArray
    radius: float  # the tube's median section radius
    end_radius: float  # the end section's radius


def _end_axis(sections: list[Any], end: int, reach: float) -> tuple[FloatArray, FloatArray] | None:
    """A point on the tube's axis near ``end`` and the unit axis direction there, pointing
    out of the tube: the principal direction of the section centres within ``reach`` of
    the end (along the tube), at least three when there are; None when they coincide."""
    c = np.array([s["barycentre"] for s in sections], dtype=np.float64).reshape(-1, 3)
    if end == 1:
        c = c[::-1]
    if len(c) < 2:
        return None
    along = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))]
    near = c[: max(3, int(np.searchsorted(along, reach, side="right")))]
    span = near[0] - near[-1]
    if float(np.linalg.norm(span)) <= 0:
        return None
    mean = near.mean(axis=0)
    if len(near) > 2:
        ax = np.linalg.svd(near - mean)[2][0]
        if float(ax @ span) < 0:
            ax = -ax
    else:
        ax = span / np.linalg.norm(span)
    return mean, ax


def _ends(raw: dict[str, Any], reach: float) -> list[_End]:
    out = []
    for ti, t in enumerate(raw["tubes"]):
        secs = t["sections"]
        radius = float(np.median([float(s["radius"]) for s in secs])) if secs else 0.0
        for e in (0, 1):
            if raw["graph"][ti][e][0] not in ("body", "tube"):
                continue
            got = _end_axis(secs, e, reach * radius)
            if got is None:
                continue
            mean, ax = got
            sec = secs[0 if e == 0 else -1]
            c = np.asarray(sec["barycentre"], dtype=np.float64)
            point = mean + float((c - mean) @ ax) * ax
            out.append(_End(ti, e, point, ax, mean, ax, radius, float(sec["radius"])))
    return out


def _off_axis(p: FloatArray, e: _End) -> float:
    d = p - e.centre
    return float(np.linalg.norm(d - float(d @ e.axis) * e.axis))


def _pairs(raw: dict[str, Any], p: JoinParams) -> list[tuple[float, _End, _End, int]]:
    """Candidate joins (gap / r, end a, end b, body between or -1), best first."""
    graph = raw["graph"]
    ends = _ends(raw, p.axis_reach)
    found = []
    for i, a in enumerate(ends):
        for b in ends[i + 1 :]:
            if a.tube == b.tube:
                continue
            ga, gb = graph[a.tube][a.end], graph[b.tube][b.end]
            if ga == ("tube", b.tube) or gb == ("tube", a.tube):
                body = -1
            elif ga[0] == "body" and ga == gb:
                body = int(ga[1])
            else:
                continue
            r = 0.5 * (a.radius + b.radius)
            ra, rb = sorted((a.end_radius, b.end_radius))
            if r <= 0 or ra <= 0 or rb > p.max_radius_ratio * ra:
                continue
            if float(-(a.out @ b.out)) < p.min_alignment:
                continue
            if max(_off_axis(b.point, a), _off_axis(a.point, b)) > p.max_offset * r:
                continue
            gap = float((b.point - a.point) @ a.out)
            if not -p.max_gap * r <= gap <= p.max_gap * r:
                continue
            found.append((abs(gap) / r, a, b, body))
    found.sort(key=lambda x: x[0])
    return found


def _band(
    centroids: FloatArray, candidates: IntArray, a: _End, b: _End, band_radius: float
) -> IntArray:
    """The faces of ``candidates`` inside the cylinder between the two ends."""
    seg = b.point - a.point
    length = float(np.linalg.norm(seg))
    if length <= 0:
        return candidates[:0]
    u = seg / length
    d = centroids[candidates] - a.point
    t = (d @ u) / length
    rho = np.linalg.norm(d - np.outer(d @ u, u), axis=1)
    r = a.radius + (b.radius - a.radius) * np.clip(t, 0.0, 1.0)
    inside = (t >= 0.0) & (t <= 1.0) & (rho <= band_radius * r)
    out: IntArray = candidates[inside]
    return out


class _MeshData:
    """Per-face data the joins need, computed once."""

    def __init__(self, vertices: FloatArray, faces: IntArray) -> None:
        from handhold.constrictions import _face_pairs

        tri = vertices[faces]
        self.faces = faces
        self.centroids: FloatArray = tri.mean(axis=1)
        self.area: FloatArray = 0.5 * np.linalg.norm(
            np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1
        )
        self.fa, self.fb = _face_pairs(faces)


def _loop_aspect(points: Any) -> float:
    """:func:`handhold.part_tubes.loop_aspect` of a section's points as the raw analysis
    holds them (nested lists or an array)."""
    from handhold.part_tubes import loop_aspect

    return loop_aspect(np.asarray(points, dtype=np.float64).reshape(-1, 3))


def _through_junction(
    mesh: _MeshData,
    raw: dict[str, Any],
    face_tube: IntArray,
    body_faces: IntArray,
    a: _End,
    b: _End,
    p: JoinParams,
) -> str | None:
    """Whether the body between two facing tube ends is the tubes' own continuation:
    ``"gap"`` (the band and next to nothing else), ``"junction"`` (with thinner parts
    branching off it: a fuselage under its wings), or None (a part of its own).

    A body that is no more than the band between the ends (a few rings the sweep missed)
    always is. Otherwise the two tubes must be round (median section aspect at most
    :attr:`JoinParams.max_aspect`: a bird's flat wings through its body are not a
    fuselage), and every other tube touching what is left of the body besides the band
    thinner than the two by :attr:`JoinParams.min_thicker` (two equal bars crossing, like
    a plier's jaw and handle through the pivot, or a chair's leg and the post in line
    with it through the seat the other legs meet, are parts of their own).
    """
    r = 0.5 * (a.radius + b.radius)
    band = _band(mesh.centroids, body_faces, a, b, p.band_radius)
    rest = np.setdiff1d(body_faces, band)
    rest_area = float(mesh.area[rest].sum())
    if rest_area <= p.max_gap_rest * r * r:
        return "gap"
    for t in (a.tube, b.tube):
        secs = raw["tubes"][t]["sections"]
        if float(np.median([_loop_aspect(s["points"]) for s in secs])) > p.max_aspect:
            return None
    in_rest = np.zeros(len(face_tube), dtype=np.bool_)
    in_rest[rest] = True
    nb = np.r_[mesh.fb[in_rest[mesh.fa]], mesh.fa[in_rest[mesh.fb]]]
    others = set(np.unique(face_tube[nb][face_tube[nb] >= 0]).tolist()) - {a.tube, b.tube}
    for t in others:
        secs = raw["tubes"][t]["sections"]
        if p.min_thicker * float(np.median([float(s["radius"]) for s in secs])) > r:
            return None
    return "junction"


def _oriented(t: dict[str, Any], joined_end: int, first: bool) -> tuple[list[Any], Any, Any]:
    """The tube's sections, far end and far cap, ordered so that the joined end is last
    (``first``: this tube comes first in the joined one) or first."""
    secs = list(t["sections"])
    far = 1 - joined_end
    # First tube: its far end must be end 0, so reverse when the joined end is end 0.
    if (first and joined_end == 0) or (not first and joined_end == 1):
        secs = secs[::-1]
    return secs, t["ends"][far], t["cap_faces"][far]


def join_tubes(
    vertices: FloatArray,
    faces: IntArray,
    raw: dict[str, Any],
    params: JoinParams | None = None,
) -> dict[str, Any]:
    """The core's result (``Analyzer.finish()``'s dict) with collinear tubes joined.

    Pairs are taken shortest gap first, each tube end at most once; a joined tube can be
    joined again at its other end (a chain). The body faces of the band between two
    joined ends move to the tube; the rest of that body is split into its connected
    pieces, and the tube ends that touched it move to the piece nearest them.

    Returns
    -------
    dict
        The same form as ``raw`` (tubes renumbered: a joined tube takes the lower id).
    """
    from handhold.constrictions import _face_components

    p = params or JoinParams()
    pairs = _pairs(raw, p)
    if not pairs:
        return raw
    mesh = _MeshData(vertices, faces)
    tubes = [dict(t) for t in raw["tubes"]]
    graph = [list(g) for g in raw["graph"]]
    face_tube = np.asarray(raw["face_tube"], dtype=np.int64).copy()
    face_body = np.asarray(raw["face_body"], dtype=np.int64).copy()
    centroids = mesh.centroids
    alive = [True] * len(tubes)
    # Which (tube, end) of the current tubes an original (tube, end) has become.
    where: dict[tuple[int, int], tuple[int, int]] = {
        (ti, e): (ti, e) for ti in range(len(tubes)) for e in (0, 1)
    }
    used: set[tuple[int, int]] = set()
    touched_bodies: set[int] = set()
    through: dict[int, int] = {}  # junction body -> the tube through it
    merged_into: dict[int, int] = {}  # joined tube -> the tube it joined
    for _, a, b, body in pairs:
        if (a.tube, a.end) in used or (b.tube, b.end) in used:
            continue
        (ta, ea), (tb, eb) = where[(a.tube, a.end)], where[(b.tube, b.end)]
        if ta == tb:  # already one tube: joining would close a loop
            continue
        if body in touched_bodies:
            continue  # one tube through a junction (a thin bar crossing a thick one)
        stops = (raw["tubes"][a.tube]["ends"][a.end][0], raw["tubes"][b.tube]["ends"][b.end][0])
        if body < 0 and "tube" not in stops:
            continue  # a limb on a trunk it branches from (a sweep stopped at a fork)
        # Through a body: that body's faces; a tube meeting a tube: the small bodies
        # they enclose between them.
        band = np.flatnonzero(face_tube < 0)
        band = band[face_body[band] == body] if body >= 0 else band[face_body[band] >= 0]
        kind = _through_junction(mesh, raw, face_tube, band, a, b, p) if body >= 0 else "gap"
        if kind is None:
            continue
        band = _band(centroids, band, a, b, p.band_radius)
        used |= {(a.tube, a.end), (b.tube, b.end)}
        touched_bodies |= set(np.unique(face_body[band]).tolist())
        keep, gone = min(ta, tb), max(ta, tb)
        if kind == "junction":
            through[body] = keep
        merged_into[gone] = keep
        first_t, first_e, second_t, second_e = (ta, ea, tb, eb) if keep == ta else (tb, eb, ta, ea)
        s1, end1, cap1 = _oriented(tubes[first_t], first_e, True)
        s2, end2, cap2 = _oriented(tubes[second_t], second_e, False)
        g1, g2 = graph[first_t][1 - first_e], graph[second_t][1 - second_e]
        n1, n2 = len(s1), len(s2)
        t1, t2 = tubes[first_t], tubes[second_t]
        merged_faces = np.unique(
            np.concatenate(
                [np.asarray(t1["faces"]), np.asarray(t2["faces"]), band.astype(np.uint32)]
            )
        ).astype(np.uint32)
        n_f1, n_f2 = len(t1["faces"]), len(t2["faces"])
        bigger = t1 if float(t1["scale_radius"]) >= float(t2["scale_radius"]) else t2
        tubes[keep] = dict(
            t1,
            scale_index=bigger["scale_index"],
            scale_radius=bigger["scale_radius"],
            sections=s1 + s2,
            ends=[end1, end2],
            cap_faces=[cap1, cap2],
            faces=merged_faces,
            convexity=(float(t1["convexity"]) * n1 + float(t2["convexity"]) * n2) / (n1 + n2),
        )
        del n_f1, n_f2
        graph[keep] = [g1, g2]
        alive[gone] = False
        face_tube[band] = keep
        face_tube[face_tube == gone] = keep
        face_body[band] = -1
        # Ends now: the far end of the first tube is end 0, of the second end 1.
        for (ot, oe), (ct, ce) in list(where.items()):
            if (ct, ce) == (first_t, 1 - first_e):
                where[(ot, oe)] = (keep, 0)
            elif (ct, ce) == (second_t, 1 - second_e):
                where[(ot, oe)] = (keep, 1)
            elif ct in (first_t, second_t):
                where[(ot, oe)] = (keep, -1)  # the joined ends: inside the tube now
        for g in graph:
            for k, (kind, target) in enumerate(g):
                if kind == "tube" and target == gone:
                    g[k] = ("tube", keep)
    if not any(not x for x in alive) and not touched_bodies:
        return raw
    # Renumber the tubes.
    new_t = np.full(len(tubes) + 1, -1, dtype=np.int64)
    kept = [ti for ti in range(len(tubes)) if alive[ti]]
    new_t[kept] = np.arange(len(kept))
    tubes = [tubes[ti] for ti in kept]
    graph = [
        [(k, int(new_t[t]) if k == "tube" and t >= 0 else int(t)) for k, t in graph[ti]]
        for ti in kept
    ]
    face_tube = np.where(face_tube >= 0, new_t[face_tube], -1)
    # Bodies a band was cut from split into their connected pieces.
    n_bodies = int(raw["n_bodies"])
    new_body = face_body.copy()
    n_new = n_bodies
    for j in sorted(touched_bodies):
        fj = np.flatnonzero(face_body == j)
        if not len(fj):
            continue
        comps = sorted(_face_components(faces[fj]), key=lambda c: -len(c))
        for k, c in enumerate(comps):
            new_body[fj[c]] = j if k == 0 else n_new
            n_new += k > 0
    # Bodies left empty are dropped (renumbered away).
    present = np.unique(new_body[new_body >= 0])
    remap = np.full(n_new + 1, -1, dtype=np.int64)
    remap[present] = np.arange(len(present))
    new_body = np.where(new_body >= 0, remap[new_body], -1)
    out = dict(
        raw,
        tubes=tubes,
        face_tube=face_tube,
        face_body=new_body,
        n_bodies=len(present),
    )
    out["graph"] = _regraph(faces, out, graph, face_body_before=face_body, remap=remap)
    for j, k in through.items():
        while k in merged_into:
            k = merged_into[k]
        pieces = np.unique(new_body[(face_body == j) & (new_body >= 0)])
        _bases_to_branches(mesh, out, int(new_t[k]), [int(c) for c in pieces])
    return out


def _bases_to_branches(mesh: _MeshData, out: dict[str, Any], trunk: int, pieces: list[int]) -> None:
    """Every piece of a junction (what is left of it besides the band the trunk tube
    goes through) that touches exactly one other tube, at an end of it, is that tube's
    base (a wing's root, up to where it meets the fuselage): its faces join that tube,
    whose end then touches the trunk. Empty bodies are renumbered away. In place."""
    graph = out["graph"]
    face_tube = out["face_tube"]
    face_body = out["face_body"]
    gone = []
    for c in pieces:
        fc = np.flatnonzero(face_body == c)
        in_c = np.zeros(len(face_body), dtype=np.bool_)
        in_c[fc] = True
        nb = np.r_[mesh.fb[in_c[mesh.fa]], mesh.fa[in_c[mesh.fb]]]
        branches = set(np.unique(face_tube[nb][face_tube[nb] >= 0]).tolist()) - {trunk}
        if len(branches) != 1:
            continue
        (ti,) = branches
        # Its end there: the one the graph has on this piece, else one that touches
        # nothing (its last section's ring lay all on other tubes).
        ends = [e for e in (0, 1) if tuple(graph[ti][e]) == ("body", c)]
        ends = ends or [e for e in (0, 1) if graph[ti][e][0] == "nothing"]
        if len(ends) != 1:
            continue
        e = ends[0]
        face_tube[fc] = ti
        face_body[fc] = -1
        t = out["tubes"][ti]
        out["tubes"][ti] = dict(t, faces=np.union1d(np.asarray(t["faces"]), fc).astype(np.uint32))
        graph[ti][e] = ("tube", trunk)
        gone.append(c)
    if not gone:
        return
    n = int(out["n_bodies"])
    keep = np.setdiff1d(np.arange(n), gone)
    remap = np.full(n + 1, -1, dtype=np.int64)
    remap[keep] = np.arange(len(keep))
    out["face_body"] = np.where(face_body >= 0, remap[face_body], -1)
    out["n_bodies"] = len(keep)
    out["graph"] = [
        [(k, int(remap[t]) if k == "body" and t >= 0 else t) for k, t in g] for g in graph
    ]


def _regraph(
    faces: IntArray,
    raw: dict[str, Any],
    graph: list[Any],
    face_body_before: IntArray,
    remap: IntArray,
) -> list[Any]:
    """Every body end moved to what now lies next to its last section's faces: the body
    (or tube) most of the faces next to them belong to."""
    from handhold.constrictions import _face_pairs

    face_tube = np.asarray(raw["face_tube"], dtype=np.int64)
    face_body = np.asarray(raw["face_body"], dtype=np.int64)
    fa, fb = _face_pairs(faces)
    out = []
    for ti, ends in enumerate(graph):
        t = raw["tubes"][ti]
        new_ends = []
        for e, (kind, target) in enumerate(ends):
            if kind == "body":
                sec = t["sections"][0 if e == 0 else -1]
                ring = np.zeros(len(face_tube), dtype=np.bool_)
                ring[np.asarray(sec["faces"], dtype=np.int64)] = True
                nb = np.r_[fb[ring[fa]], fa[ring[fb]]]
                nb = nb[face_tube[nb] != ti]
                bodies = face_body[nb][face_body[nb] >= 0]
                tubes_nb = face_tube[nb][face_tube[nb] >= 0]
                if len(bodies) >= len(tubes_nb) and len(bodies):
                    new_ends.append(("body", int(np.bincount(bodies).argmax())))
                elif len(tubes_nb):
                    new_ends.append(("tube", int(np.bincount(tubes_nb).argmax())))
                else:
                    old = int(target)
                    new_ends.append(("body", int(remap[old]) if old >= 0 else old))
            else:
                new_ends.append((kind, target))
        out.append(new_ends)
    return out
