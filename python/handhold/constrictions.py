"""Body parts: split Plumber's bodies where they narrow (a neck, a waist, a stubby limb's
junction), so a body gets the parts a person would name.

Plumber's sweep finds tubes at least about as long as they are wide; a teddy bear's arm, a
bust's head or an ant's abdomen is shorter, or not tubular at all, and stays in the body.
Here each body is cut along level sets of its *average geodesic distance* (AGD: the mean
distance along the surface to a spread of sample points; low in the middle of a shape, high
at its tips, the same on both sides of a limb). Every tip of the body is a maximum of the
AGD; a tip whose branch of the merge tree (``crates/handhold-core/src/merge_tree.rs``) is
tall enough (:attr:`BodySplitParams.min_persistence`) may be a part. Walking down from the
tip, the area of the branch per unit AGD is its level-set perimeter; it bends upwards where
a limb meets a wider body and at a neck, and only downwards over a round end or a plate.
The part ends at a neck (a level much narrower than the widest both above and below it,
:attr:`BodySplitParams.max_neck_ratio`), else at the most concave band near the strongest
upward bend (:attr:`BodySplitParams.min_kink`): a person cuts a limb off at the crease
where it meets the body (the minima rule), which the bend only brackets; the bend itself
when the crease's cut fails. A cut is kept if it is a round loop across the part
(:attr:`BodySplitParams.min_roundness`, :attr:`BodySplitParams.min_facing`), lies at a
neck or a concave fold (:attr:`BodySplitParams.min_crease`: the corner of a convex plate
turns only outwards) and the part is big enough. Below the level where a sibling limb's
branch joins the part's (two legs at the crotch) the level loop runs round both, so the
cut is tried first just above that level (:attr:`BodySplitParams.min_sibling`). What is
left is the core; the core and every part are split again the same way (a head is a part
of the core once the ears are off; a part cut off with both legs and the belly between
them loses its legs),
:attr:`BodySplitParams.depth` rounds deep; a tip on an earlier cut gives a band between two
cuts, kept only if it is a long tube (:attr:`BodySplitParams.min_band_length`: an ant's
thorax, not a cow's middle).

The AGD finds the parts; where a limb's cut lies is then decided on the geodesic distance
from its tip (:attr:`BodySplitParams.join_cut`, :func:`_cut_at_join`): the cut level of the
AGD is often not the cut (its level loop runs round a sibling leg and the belly between
them, or the part is the whole merge-tree branch, bounded by the branch border), while a
ball round the tip grows along the limb and spreads once it reaches the body; the limb is
cut at the most concave band before that, its own closed loop where it joins the body.

After those rounds the core is split once more along the AGD of the *whole* mesh, tubes
included, at necks and deep folds (:attr:`BodySplitParams.whole_agd`): a head whose ears
and snout are tubes is a tip of the whole animal, not of its body.

Tubes are cut too (:func:`limb_segments`, called by the analysis for every protrusion):
the girth of a limb, walking from its rim on the body to its tip, is the area per unit
geodesic distance from the rim; an arm narrows at the elbow and the wrist and widens into
the hand. A level is a cut when it is much narrower than the widest levels on both sides
(:attr:`LimbSplitParams.max_neck_ratio`) or the limb widens from it into a much wider tip
(:attr:`LimbSplitParams.max_blob_ratio`), and it lies at a concave fold
(:attr:`LimbSplitParams.min_crease`): a tentacle's smooth taper, a finger and a plier's
handle stay whole.

The parts are bodies like any other; :func:`split_bodies` also returns which parts touch,
the links of the shape graph between bodies. Every threshold is ours, tuned on the
Princeton Segmentation Benchmark subset (``bench/psb_eval.py``).

The walks and masks repeated for every candidate part (a branch's region, a candidate's
piece, ring and faces, its convexity, the ball round a tip, a tube's girth profile) run in
the core (``crates/handhold-core/src/body_split.rs``), with the same numbers as the numpy
code they replaced; the level-set histograms and the cut's shape stay in numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from scipy.sparse import coo_matrix, csr_matrix

if TYPE_CHECKING:
    from handhold import _core

__all__ = ["BodySplitParams", "LimbSplitParams", "limb_segments", "split_bodies"]

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class BodySplitParams:
    """Thresholds of the body split. Lengths are relative to the square root of the
    body's area, so one set serves every scale.

    Attributes
    ----------
    enabled : bool, default True
        False keeps every body whole (the paper's bodies).
    n_sources : int, default 12
        Farthest-point samples whose mean geodesic distance is the AGD; more is smoother
        and slower (one Dijkstra each).
    min_persistence : float, default 0.06
        A tip is a part only if its merge-tree branch is at least this tall (AGD, times
        sqrt(area)); lower tips are bumps.
    min_extent : float, default 0.5
        A part must reach at least this times its cut's radius (perimeter / 2 pi) beyond
        the cut: a stub half as long as it is wide is a part, a dimple is not.
    min_area : float, default 0.01
        A part must hold at least this fraction of the body's area.
    max_area : float, default 0.6
        A part may hold at most this fraction of the body's area (else it is the body).
    min_kink : float, default 0.15
        A part ends where the level-set perimeter, walking down from its tip, bends
        upwards most (a limb's junction with a wider body, a neck); the bend (change of
        slope, per unit AGD) must be at least this times ``2 pi``. A round end or a plate
        only bends downwards.
    max_neck_ratio : float, default 0.7
        A level whose perimeter is under this times the widest level's both above it
        (towards the tip) and below it is a neck (an ant's waist, a head's neck): it is
        tried as the cut before the bend's.
    min_crease : float, default 0.15
        A cut that is no neck must lie at a concave fold: the concave turning of the
        surface (dihedral angle times edge length) within half the cut's radius of it,
        per unit of its perimeter, at least this (radians). A limb meets its body in a
        fold (the synthetic stubby limbs at 0.30-0.97; the PSB cuts are unchanged up to
        0.25); the corner of a convex plate turns only outwards (0). 0 turns it off.
    min_sibling : float, default 0.35
        A cut that is no neck is tried first just above the level where another uncut
        tip's branch joins the part's, when that branch holds at least this times the
        part's area and its tip reaches about as far (within 40 % of the part's depth,
        the tip's level less the cut's): a leg beside a leg is a limb of its own, an ear
        on a head or an arm below a foot is not. On the two-legged ball the legs then
        come off without the belly; the PSB teddies went from 0.138 to 0.117 (before
        :attr:`join_cut`, which now cuts each leg at its own join). 0 turns it off.
    min_band_length : float, default 3.0
        A part whose tip lies on an earlier cut is a band between two cuts (an ant's
        thorax between its abdomen's cut and its head); it is kept only if it is a tube
        at least this many radii long, measured on its own cut: its area at least this
        times ``L**2 / (2 pi)``, ``L`` the length of the level loop where it is cut (a
        tube's area is ``L`` times its length, ``L = 2 pi r``). A fat body's band (a
        cow's middle) is shorter than it is wide; a piece bounded by the merge tree's
        border, with no level loop of its own, is refused. 0: no part has its tip on an
        earlier cut.
    min_roundness : float, default 0.35
        The cut's loop must be at least this round (width over length, from its
        principal axes): a limb's cut is round, the level set across a plate is flat.
    min_facing : float, default 0.3
        The cut's loop must face the part's tip: ``|cos|`` of the angle between the
        loop's normal and the direction to the tip at least this. A cut round a
        plate's corner lies in the plate (0), a limb's cut is across the limb (1).
    min_convexity : float, default 0.3
        A part's surface must face outwards from its centre (area-weighted mean cosine
        at least this): a limb or a head does (near 1); the inside of a cup, cut off at
        its rim, faces inwards.
    depth : int, default 3
        Rounds of splitting (the core and the parts of one round are split again).
    min_faces : int, default 200
        Bodies with fewer faces are not split.
    join_cut : bool, default True
        Place a limb's cut where the limb joins the body, on the geodesic distance from
        its tip (:func:`_cut_at_join`), instead of at the AGD level: a level set runs
        round a leg's neighbour and the belly between them, a geodesic ball from the
        foot only round its own leg. False keeps the level set's cut (the earlier
        rule).
    whole_agd : bool, default True
        After the rounds above, split the core of the biggest body once more along the
        AGD of the whole mesh (tubes included): a head whose ears and snout are tubes
        is a tip of the whole animal though not of its body, whose own AGD peaks at the
        tubes' rims (PSB armadillo 284: head and shell come off, 0.141 to 0.104; 281:
        the head, 0.106 to 0.091). Skipped on a mesh with no tubes (the AGDs are the
        same).
    whole_min_crease : float, default 4.0
        In that round a cut that is no neck must lie at a fold this deep (as
        :attr:`min_crease`): armadillo 281's head comes off at 7.8 and a piece of 284's
        at 4.8, where a bend of the whole shape's AGD would cut the octopi's, the
        hands' and the vases' bodies at 0.2-2.1, a human's at 2.5-3.0 and a cow's
        flank (fourleg 381, 0.279 to 0.312) at 3.1.
    whole_n_sources : int, default 16
        Farthest-point sources of the whole mesh's AGD. With few sources the AGD leans
        towards them and the round's cuts come and go: on the PSB armadillos 6 sources
        lost 281's head (0.091 -> 0.106) and 8 cut 284's torso in bands (0.139), while
        16, 24 and 32 give 0.099-0.100 on the category. About 2 ms of CPU per source
        on a 25k-vertex mesh.
    whole_resplit : bool, default True
        Split every part the whole-shape round cuts off once more, by one round of its
        own AGD with the thresholds above: armadillo 284's head and back shell come
        off that round as one part, then the head comes off the shell (armadillo
        1 - RI 0.0993 -> 0.0968; human 2 0.1174 -> 0.1179, every other PSB model
        unchanged). False keeps the parts whole (the earlier rule).
    """

    enabled: bool = True
    n_sources: int = 12
    min_persistence: float = 0.06
    min_extent: float = 0.5
    min_area: float = 0.01
    max_area: float = 0.6
    min_kink: float = 0.15
    max_neck_ratio: float = 0.7
    min_crease: float = 0.15
    min_sibling: float = 0.35
    min_band_length: float = 3.0
    min_roundness: float = 0.35
    min_facing: float = 0.3
    min_convexity: float = 0.3
    depth: int = 3
    min_faces: int = 200
    join_cut: bool = True
    whole_agd: bool = True
    whole_min_crease: float = 4.0
    whole_n_sources: int = 16
    whole_resplit: bool = True

    def __post_init__(self) -> None:
        checks = {
            "n_sources": self.n_sources >= 1,
            "min_persistence": self.min_persistence >= 0,
            "min_extent": self.min_extent >= 0,
            "min_area": 0 <= self.min_area <= 1,
            "max_area": 0 < self.max_area <= 1,
            "min_kink": self.min_kink >= 0,
            "max_neck_ratio": 0 <= self.max_neck_ratio <= 1,
            "min_crease": self.min_crease >= 0,
            "min_sibling": self.min_sibling >= 0,
            "min_band_length": self.min_band_length >= 0,
            "min_roundness": 0 <= self.min_roundness <= 1,
            "min_facing": 0 <= self.min_facing <= 1,
            "min_convexity": -1 <= self.min_convexity <= 1,
            "depth": self.depth >= 0,
            "min_faces": self.min_faces >= 1,
            "join_cut": isinstance(self.join_cut, bool),
            "whole_min_crease": self.whole_min_crease >= 0,
            "whole_n_sources": self.whole_n_sources >= 1,
            "whole_resplit": isinstance(self.whole_resplit, bool),
        }
        _check_ranges(self, checks)


IndexArray = npt.NDArray[np.int64]


def _check_ranges(params: object, checks: dict[str, bool]) -> None:
    """Raise for the first field of ``params`` whose check failed, naming it and its
    value."""
    for name, ok in checks.items():
        if not ok:
            raise ValueError(
                f"{type(params).__name__}.{name} = {getattr(params, name)!r} is out of range"
            )


def _graph(vertices: FloatArray, faces: IndexArray) -> tuple[IntArray, IndexArray, csr_matrix]:
    """Local vertex ids of a face set: the global ids (k,), the faces in local ids
    (m, 3), and the edge graph (CSR, edge lengths)."""
    verts, local = np.unique(faces, return_inverse=True)
    lf = local.reshape(-1, 3).astype(np.int64)
    a = lf.ravel()
    b = np.roll(lf, -1, axis=1).ravel()
    w = np.linalg.norm(vertices[verts[a]] - vertices[verts[b]], axis=1)
    w = np.maximum(w, 1e-300)  # a zero-length edge still connects
    n = len(verts)
    g = csr_matrix(coo_matrix((np.r_[w, w], (np.r_[a, b], np.r_[b, a])), shape=(n, n)))
    return verts.astype(np.int64), lf, g


def _split_geometry(
    vertices: FloatArray, faces: IndexArray
) -> tuple[IntArray, IndexArray, csr_matrix, IntArray, IntArray, FloatArray, FloatArray]:
    """:func:`_graph` of a face set, its face pairs (:func:`_face_pairs` of the local
    faces), and per pair the concavity (``1 - cos`` of the angle between the unit
    normals where the centre of the second face lies above the plane of the first, else
    0) and the turning (the dihedral angle times the shared edge's length where concave,
    else 0), in one pass of the core (``parts::split_geometry``: the same bits as the
    numpy code it replaced, ``tests/unit/test_part_kernels.py``)."""
    from handhold import _core

    verts, lf, indptr, indices, data, pa, pb, concave, length = _core.split_geometry(
        np.ascontiguousarray(vertices, dtype=np.float64),
        np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3),
    )
    n = len(verts)
    g = csr_matrix((data, indices, indptr), shape=(n, n))
    # numpy's arccos (its last bits are not libm's); 0 on convex pairs (length 0).
    turn = np.arccos(np.clip(1.0 - concave, -1.0, 1.0)) * length
    return verts, lf, g, pa, pb, concave, turn


def _agd(g: csr_matrix, n: int, n_sources: int) -> FloatArray:
    """Mean geodesic distance to ``n_sources`` farthest-point samples (the first at
    vertex 0; in the core, ``parts::agd``: the same distances as scipy's ``dijkstra``)."""
    from handhold import _core

    return _core.agd(
        np.asarray(g.indptr, dtype=np.int64),
        np.asarray(g.indices, dtype=np.int64),
        np.ascontiguousarray(g.data, dtype=np.float64),
        int(n_sources),
    )


def _branches(
    f: FloatArray, indptr: IntArray, indices: IntArray, min_pers: float
) -> tuple[IntArray, dict[int, float]]:
    """Merge tree of the superlevel sets of ``f`` (in the core): per vertex, the
    persistent maximum whose branch it belongs to, and per persistent maximum the level
    where it dies (merges into a higher branch; ``-inf`` for the highest)."""
    from handhold import _core

    label, pers = _core.merge_tree(
        np.ascontiguousarray(f, dtype=np.float64),
        np.ascontiguousarray(indptr, dtype=np.int64),
        np.ascontiguousarray(indices, dtype=np.int64),
        float(min_pers),
    )
    return np.asarray(label, dtype=np.int64), dict(pers)


def _cut_level(
    ff: FloatArray,
    sel: npt.NDArray[np.bool_],
    area: FloatArray,
    t_top: float,
    t_low: float,
    bin_w: float,
    p: BodySplitParams,
    crease: tuple[FloatArray, FloatArray] | None = None,
) -> list[tuple[float, float, bool]]:
    """The AGD levels where a part that peaks at ``t_top`` may end, and the perimeter
    there, best first; none when the branch never narrows into a part. ``ff`` is every
    face's mean AGD, ``sel`` the faces of the region below the tip (all its vertices in).

    The perimeter of the level sets, walking down from the tip, bends upwards at a
    junction (a plateau along a limb, then a steep rise onto the body) and at a neck (a
    fall, then a rise); on a round end or a plate it only bends downwards. The cut is
    where it bends upwards most (weighted by the depth below the tip), if the bend (the
    rise below minus the rise above, per unit AGD) is at least
    :attr:`BodySplitParams.min_kink` times ``2 pi``. Given ``crease`` (the level and
    concavity of every pair of faces across an edge), the most concave band near that
    bend (:func:`_snap_to_crease`) comes first.
    """
    span = t_top - t_low
    if not (span > 4 * bin_w):
        return []
    n_bins = int(min(200, max(12, span / bin_w)))
    edges = np.linspace(t_low, t_top, n_bins + 1)
    hist, _ = np.histogram(ff[sel], bins=edges, weights=area[sel])
    width = edges[1] - edges[0]
    per = np.convolve(hist / width, np.ones(3) / 3, mode="same")
    w = max(2, n_bins // 10)
    ks = np.arange(w, n_bins - w)
    if len(ks) == 0:
        return []
    below = (per[ks - w] - per[ks]) / (w * width)  # rise going down, into the body
    above = (per[ks] - per[ks + w]) / (w * width)  # rise over the window above
    kink = below - above
    # Deeper bends win over shallow ones of the same size: the bend where a limb's
    # rounded tip meets its shaft is no junction.
    depth = (t_top - edges[ks]) / span
    best = int(np.argmax(kink * depth))
    if kink[best] < p.min_kink * 2 * np.pi:
        return []
    k = int(ks[best])
    out = [(float(edges[k]), float(per[k]), False)]
    j = k
    if crease is not None:
        j = _snap_to_crease(k, 2 * w, edges, crease)
        if j != k:
            out.insert(0, (float(edges[j]), float(per[j]), False))
    # A neck: a level much narrower than the widest level both above and below it.
    above = np.maximum.accumulate(per[::-1])[::-1]
    below = np.maximum.accumulate(per)
    ratio = per[ks] / np.maximum(np.minimum(above[ks], below[ks]), 1e-300)
    neck = int(np.argmin(ratio))
    if ratio[neck] < p.max_neck_ratio:
        kn = int(ks[neck])
        out = [(float(edges[kn]), float(per[kn]), True)] + [c for c in out if c[0] != edges[kn]]
    return out


def _snap_to_crease(
    k: int,
    w: int,
    edges: FloatArray,
    crease: tuple[FloatArray, FloatArray],
) -> int:
    """The bin within ``w`` of bin ``k`` whose band is the most concave (the mean
    concavity of the face pairs whose level falls in it): a person cuts a limb off at
    the crease where it meets the body (the minima rule), which the bend of the
    perimeter only brackets."""
    level, weight = crease
    lo, hi = max(0, k - w), min(len(edges) - 2, k + w)
    sel = (level >= edges[lo]) & (level < edges[hi + 1])
    if not sel.any():
        return k
    idx = np.searchsorted(edges, level[sel], side="right") - 1
    n = hi - lo + 1
    tot = np.bincount(idx - lo, weights=weight[sel], minlength=n)[:n]
    cnt = np.bincount(idx - lo, minlength=n)[:n]
    mean = np.where(cnt > 0, tot / np.maximum(cnt, 1), -np.inf)
    return lo + int(np.argmax(mean))


def _split_once(
    vertices: FloatArray,
    faces: IndexArray,
    p: BodySplitParams,
    rim: npt.NDArray[np.bool_] | None = None,
    solid: IndexArray | None = None,
    whole_agd: FloatArray | None = None,
) -> list[IntArray]:
    """Split one connected face set; returns per-part arrays of local face indices
    (the core first), or a single part. ``rim`` (per mesh vertex): the cuts of earlier
    rounds (the rim of a cut is a maximum of the core's AGD, and the band below it would
    be cut off as a ring): a part with its tip there must be a long band
    (:attr:`BodySplitParams.min_band_length`). ``solid``: the faces of the
    whole closed mesh, for telling whether a cut's centre is inside it."""
    whole = [np.arange(len(faces), dtype=np.int64)]
    if len(faces) < p.min_faces:
        return whole
    from handhold import _core

    verts, lf, g, pa, pb, pair_concave, pair_turn = _split_geometry(vertices, faces)
    n = len(verts)
    indptr = np.asarray(g.indptr, dtype=np.int64)
    indices = np.asarray(g.indices, dtype=np.int64)
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    total = float(area.sum())
    if total <= 0:
        return whole
    scale = float(np.sqrt(total))
    f = _agd(g, n, p.n_sources) if whole_agd is None else whole_agd[verts]
    label, persistent = _branches(f, g.indptr, g.indices, p.min_persistence * scale)
    edge_len = float(np.mean(g.data)) if g.nnz else scale
    bin_w = 1.5 * edge_len
    # The concavity of every pair of faces across an edge and its turning came with the
    # graph (:func:`_split_geometry`); both at the pair's level.
    ffc = _face_means(lf, f)
    pair_level = 0.5 * (ffc[pa] + ffc[pb])
    # The area of every branch (a face belongs to its first vertex's).
    branch_area = np.asarray(
        np.bincount(label[lf[:, 0]], weights=area, minlength=n), dtype=np.float64
    )
    part_of = np.zeros(n, dtype=np.int64)  # 0 = core
    n_parts = 0
    fmin = float(f.min())
    near_rim = np.zeros(n, dtype=np.bool_)
    if rim is not None:
        on = rim[verts]
        near_rim[g.indices[np.repeat(on, np.diff(g.indptr))]] = True
        near_rim |= on
    for m, dies in sorted(persistent.items(), key=lambda kv: -f[kv[0]]):
        from_rim = bool(near_rim[m])
        if from_rim and p.min_band_length <= 0:
            continue
        t_low, below = fmin, None
        if np.isfinite(dies):
            # Look below the level where the branch meets an older one too (a stub's
            # junction is often just there), in the superlevel component of its tip.
            t_low = max(fmin, dies - (f[m] - dies))
            below = (t_low, float(dies))
        # The branch, and the faces and face pairs of the region (in the core).
        in_branch, face_in, pair_in = _core.branch_region(
            indptr, indices, lf, pa, pb, f, label, int(m), below
        )
        level_in = pair_level[pair_in]
        crease = (level_in, pair_concave[pair_in])
        turn = (level_in, pair_turn[pair_in])
        # The crease's cut first, the bend's if the crease's is no limb's cut.
        cuts = _cut_level(ffc, face_in, area, float(f[m]), t_low, bin_w, p, crease)
        piece = None
        for cut in cuts:
            # Above where a sibling limb joins first, where the level set says if that
            # is no part.
            lifted = _above_siblings(
                cut, m, f, g, lf, area, label, branch_area, persistent, part_of, p
            )
            for c in dict.fromkeys((lifted, cut)):
                piece = _part_at(
                    turn,
                    c,
                    m,
                    f,
                    g,
                    lf,
                    area,
                    faces,
                    total,
                    in_branch,
                    part_of,
                    vertices,
                    verts,
                    p,
                    solid,
                    from_rim,
                )
                if piece is not None:
                    break
            if piece is not None:
                if p.join_cut and not cut[2] and not from_rim:
                    piece = _cut_at_join(
                        m,
                        piece,
                        persistent,
                        g,
                        lf,
                        area,
                        faces,
                        total,
                        part_of,
                        vertices,
                        verts,
                        p,
                        solid,
                        (pa, pb, pair_turn),
                        bin_w,
                    )
                n_parts += 1
                part_of[piece] = n_parts
                break
    if n_parts == 0:
        return whole
    a, b, c = part_of[lf].T
    # A face goes to a part when two of its vertices are in it; else the core (0).
    face_part = np.where((a == b) | (a == c), a, np.where(b == c, b, 0))
    return [np.flatnonzero(face_part == k) for k in range(n_parts + 1)]


#: A sibling limb reaches within this fraction of the part's depth (its tip's level
#: less the cut's) as far as the part's own tip (:func:`_above_siblings`).
_SIBLING_GAP = 0.4
#: ... and the body left below where they join holds at least this fraction of the
#: part's area (the two ends of a dumbbell, a pair of glasses' bridge, are no limbs).
_CORE_BELOW = 0.5


def _above_siblings(
    cut: tuple[float, float, bool],
    m: int,
    f: FloatArray,
    g: csr_matrix,
    lf: IntArray,
    area: FloatArray,
    label: IntArray,
    branch_area: FloatArray,
    persistent: dict[int, float],
    part_of: IntArray,
    p: BodySplitParams,
) -> tuple[float, float, bool]:
    """The cut moved up to just above the level where a sibling limb joins the part.

    Below the level where another tip's branch merges into the part's (two legs
    meeting at the crotch), the level loop of the cut runs round both: the part would
    take the other limb's base and the belly between them, and be bounded by the
    merge tree's border instead of its loop. A sibling whose branch holds at least
    :attr:`BodySplitParams.min_sibling` times the part's area, and whose tip reaches
    within ``_SIBLING_GAP`` of the part's depth as far as the part's own, is a limb of
    its own, and the cut goes just above where the highest such one joins: each leg is
    then cut at the crotch's level. A smaller or much lower one is a feature of the
    part (an ear on a head; an armadillo's arm below its foot), and a neck's cut stays
    where it is; so does the cut of a dumbbell's end, with less than ``_CORE_BELOW``
    times the part's area left below the join. The caller tries the cut where it was
    when the lifted one is no part."""
    t_cut, perimeter, is_neck = cut
    if is_neck or p.min_sibling <= 0:
        return cut
    joined = [
        b for b, dies in persistent.items() if b != m and part_of[b] == 0 and t_cut < dies < f[b]
    ]
    if not joined:
        return cut
    free = (f >= t_cut) & (part_of == 0)
    reach = _component(g, free, m)
    own = _faces_within(lf, reach & (label == m))
    least = p.min_sibling * float(area[own].sum())
    depth = float(f[m]) - t_cut
    levels = [
        persistent[b]
        for b in joined
        if reach[b] and branch_area[b] >= least and f[m] - f[b] <= _SIBLING_GAP * depth
    ]
    if not levels:
        return cut
    level = float(max(levels))
    # Two ends of a dumbbell are no limbs: a body must be left below where they join.
    below = _faces_within(lf, (f < level) & (part_of == 0))
    if float(area[below].sum()) < _CORE_BELOW * float(area[own].sum()):
        return cut
    return (level, perimeter, False)


def _part_at(
    turn: tuple[FloatArray, FloatArray],
    cut: tuple[float, float, bool],
    m: int,
    f: FloatArray,
    g: csr_matrix,
    lf: IntArray,
    area: FloatArray,
    faces: IndexArray,
    total: float,
    in_branch: npt.NDArray[np.bool_],
    part_of: IntArray,
    vertices: FloatArray,
    verts: IntArray,
    p: BodySplitParams,
    solid: IndexArray | None,
    from_rim: bool = False,
) -> npt.NDArray[np.bool_] | None:
    """The vertices of the part with tip ``m`` cut at ``cut`` (level, perimeter), or
    None when it is no part: too short for its cut, a flat or sideways cut, a cut round
    a hollow, too small or too big, or a surface facing inwards; with ``from_rim`` (the
    tip on an earlier cut: the part is a band), also a band shorter than
    :attr:`BodySplitParams.min_band_length` radii of its own cut loop."""
    t_cut, perimeter, is_neck = cut
    if f[m] - t_cut < p.min_extent * perimeter / (2 * np.pi):
        return None
    if not is_neck and p.min_crease > 0:
        # A cut that is no neck must be at a crease: a limb meets its body in a concave
        # fold; the corner of a convex plate turns only outwards.
        level, amount = turn
        half = 0.5 * perimeter / (2 * np.pi)
        near = np.abs(level - t_cut) <= half
        if float(amount[near].sum()) / max(perimeter, 1e-300) < p.min_crease:
            return None
    cand = in_branch & (f >= t_cut) & (part_of == 0)
    # The connected piece that holds the tip, its cut (the piece's vertices with a
    # neighbour outside it) and its faces (two vertices in it or more).
    piece, ring, fsel = _piece_at(g, lf, cand, m)
    loop = vertices[verts[ring]]
    round_, facing = _cut_shape(loop, vertices[verts[m]])
    if round_ < p.min_roundness or facing < p.min_facing:
        return None  # a flat cut, or one along the surface: a plate's end, not a limb
    if solid is not None and not _inside(vertices, solid, loop.mean(axis=0)):
        return None  # a cut round a hollow (a cup's wall), not across a limb
    a = float(area[fsel].sum())
    if a < p.min_area * total or a > p.max_area * total:
        return None
    if _convexity(vertices, faces, area, fsel) < p.min_convexity:
        return None  # its surface faces inwards: a cup's inside, not a limb
    if from_rim:
        length = _loop_length(f, lf, vertices[verts], piece, t_cut)
        if not length > 0 or a < p.min_band_length * length**2 / (2 * np.pi):
            return None  # a band shorter than it is wide, or no level loop of its own
    return piece


#: The join is looked for up to this fraction of the way to the nearest other tip, and
#: no further than this many times the level set's part reaches (:func:`_cut_at_join`).
_JOIN_REACH = (0.9, 3.0)
#: Past a tip's round end: the perimeter grows at less than one over this of its mean
#: rate from the tip (a hemisphere's end, a cone's point).
_CAP_RATE = 3.0
#: The ball has spread onto the body once its perimeter is this many times the
#: narrowest past the round end.
_JOIN_SPREAD = 2.0
#: Parts (face sets, by area) overlap when this much of one is in the other.
_JOIN_COVER = 0.9
#: The rest of a level set's part beyond a limb's join is a band round the body (a
#: belly between two legs) when its area is under this times ``L**2 / (2 pi)``, ``L``
#: its longest border loop (a tube this many radii long); else a part of its own (a
#: head, of which the limb is an ear).
_REST_RADII = 0.5


def _cut_at_join(
    m: int,
    piece: npt.NDArray[np.bool_],
    persistent: dict[int, float],
    g: csr_matrix,
    lf: IntArray,
    area: FloatArray,
    faces: IndexArray,
    total: float,
    part_of: IntArray,
    vertices: FloatArray,
    verts: IntArray,
    p: BodySplitParams,
    solid: IndexArray | None,
    pairs: tuple[IntArray, IntArray, FloatArray],
    bin_w: float,
) -> npt.NDArray[np.bool_]:
    """The part of tip ``m`` cut where the limb joins the body; ``piece`` (the level
    set's part) when there is no such cut or it should stay.

    People cut a teddy's legs, arms and ears where they meet the body, at the crease
    there (the minima rule). The cut level of the AGD is often not that: its level set
    runs round a sibling leg and the belly between them, and where it has no loop of
    its own the part is the whole merge-tree branch, bounded by the branch border.
    Here the geodesic distance ``d`` from the tip is used instead: a ball round the tip
    grows along the limb with about the limb's perimeter, then spreads onto the body
    (the perimeter, from the area per unit ``d``, :data:`_JOIN_SPREAD` times its
    narrowest past the round end). The cut is the most concave band (concave turning
    per unit area) between the round end and the spread, stopping at a neck's
    narrowest (an ant's waist); the part is the ball there, which may take faces of
    parts cut before it in this round (an ear's base, left to the head) but no other
    tip. It is checked as every part (:func:`_part_at`).

    It replaces the level set's part unless that part holds it and the rest is a part
    of its own (:data:`_REST_RADII`: a head, of which the tip is an ear; the next round
    cuts the ear).
    """
    pa, pb, pair_turn = pairs
    d = _distances(g, m)
    others = [float(d[b]) for b in persistent if b != m]
    reach = min([_JOIN_REACH[0] * x for x in others] + [_JOIN_REACH[1] * float(d[piece].max())])
    if not (np.isfinite(reach) and reach > 4 * bin_w):
        return piece
    n_bins = int(min(400, max(12, reach / bin_w)))
    edges = np.linspace(0.0, reach, n_bins + 1)
    width = edges[1] - edges[0]
    mid = 0.5 * (edges[:-1] + edges[1:])
    fd = _face_means(lf, d)
    ball: npt.NDArray[np.bool_] = np.asarray(d <= reach, dtype=np.bool_)
    sel = np.asarray(ball[lf].all(axis=1), dtype=np.bool_)
    hist, _ = np.histogram(fd[sel], bins=edges, weights=area[sel])
    per = np.convolve(hist / width, np.ones(3) / 3, mode="same")
    w = 3
    ahead = np.full(n_bins, np.inf)
    ahead[: n_bins - w] = (per[w:] - per[:-w]) / (w * width)
    ends = np.flatnonzero(ahead < per / (_CAP_RATE * mid))
    if len(ends) == 0:
        return piece
    past_cap = np.arange(n_bins) >= ends[0]
    narrowest = np.minimum.accumulate(np.where(past_cap, per, np.inf))
    spread = np.flatnonzero(per >= _JOIN_SPREAD * narrowest)
    if len(spread) == 0:
        return piece
    last = min(n_bins, int(spread[0]) + w + 1)
    # No further than a neck's narrowest (an ant's waist beyond its abdomen).
    dropped = np.flatnonzero(past_cap & (per <= p.max_neck_ratio * np.maximum.accumulate(per)))
    if len(dropped):
        q = int(dropped[0])
        while q + 1 < n_bins and per[q + 1] <= per[q]:
            q += 1
        last = min(last, q + w + 1)
    pair_d = 0.5 * (fd[pa] + fd[pb])
    pin = sel[pa] & sel[pb]
    turning, _ = np.histogram(pair_d[pin], bins=edges, weights=pair_turn[pin])
    crease = turning / np.maximum(per * width, 1e-300)
    crease = np.where(past_cap & (per >= 0.5 * narrowest), crease, -1.0)[:last]
    k = int(np.argmax(crease))
    if crease[k] <= 0:
        return piece
    got = _part_at(
        (-pair_d[pin], pair_turn[pin]),
        (-float(mid[k]), float(per[k]), False),
        m,
        -d,
        g,
        lf,
        area,
        faces,
        total,
        ball,
        np.zeros_like(part_of),
        vertices,
        verts,
        p,
        solid,
    )
    if got is None or any(got[b] for b in persistent if b != m):
        return piece
    return got if _prefer_join(piece, got, lf, area, vertices[verts]) else piece


def _prefer_join(
    level: npt.NDArray[np.bool_],
    join: npt.NDArray[np.bool_],
    lf: IntArray,
    area: FloatArray,
    points: FloatArray,
) -> bool:
    """Does the join's part (vertex mask ``join``) replace the level set's (``level``)?
    Yes, unless the level set's part holds it and the rest is no band round the body
    but a part of its own (:data:`_REST_RADII`)."""
    a_sel = level[lf].sum(axis=1) >= 2
    j_sel = join[lf].sum(axis=1) >= 2
    shared = float(area[a_sel & j_sel].sum())
    if shared >= _JOIN_COVER * float(area[a_sel].sum()):
        return True  # the limb reaches further in than the level set's cut
    if shared < _JOIN_COVER * float(area[j_sel].sum()):
        return True  # the two cross: the join is the limb's own
    rest = float(area[a_sel & ~j_sel].sum())
    longest = max(_border_loop_lengths(lf[a_sel], points), default=0.0)
    return rest < _REST_RADII * longest**2 / (2 * np.pi)


def _border_loop_lengths(faces: IndexArray, points: FloatArray) -> list[float]:
    """Length of every loop of border edges (edges of one face only) of a face set (in
    the core, ``body_split::border_loop_lengths``; the loops as :func:`border_loops`)."""
    from handhold import _core

    return _core.border_loop_lengths(
        np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3),
        np.ascontiguousarray(points, dtype=np.float64),
    )


def border_loops(faces: IndexArray, n: int) -> tuple[IndexArray, IntArray, IntArray, IntArray]:
    """The edges of a face set (vertex ids below ``n``), each once with its vertices in
    order (k, 2), and how many of the faces hold each; then the vertices on the border
    (the edges of one face only), sorted, and the border loop each lies on (0, 1, ... in
    order of the loops' least vertex)."""
    from scipy.sparse.csgraph import connected_components

    e = np.sort(np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    key, count = np.unique(e[:, 0] * n + e[:, 1], return_counts=True)
    edges = np.stack([key // n, key % n], axis=1)
    border = edges[count == 1]
    nodes, inv = np.unique(border.ravel(), return_inverse=True)
    if len(nodes) == 0:
        return edges, count, nodes, np.zeros(0, dtype=np.int64)
    k = len(border)
    ends = inv.reshape(k, 2)
    adj = coo_matrix((np.ones(k), (ends[:, 0], ends[:, 1])), shape=(len(nodes), len(nodes)))
    _, loop = connected_components(adj, directed=False)
    return edges, count, nodes, loop.astype(np.int64)


def _loop_length(
    f: FloatArray, lf: IntArray, points: FloatArray, piece: npt.NDArray[np.bool_], t: float
) -> float:
    """Length of the level set ``f = t`` across the faces that touch ``piece``: the
    piece's own cut loop (0 when no such face crosses the level)."""
    fv = f[lf]
    above = fv >= t
    n_above = above.sum(axis=1)
    sel = piece[lf].any(axis=1) & (n_above > 0) & (n_above < 3)
    fv, above, tri = fv[sel], above[sel], points[lf[sel]]
    crossings = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        crosses = above[:, a] != above[:, b]
        den = np.where(crosses, fv[:, b] - fv[:, a], 1.0)
        s = np.where(crosses, (t - fv[:, a]) / den, 0.0)
        crossings.append((crosses, tri[:, a] + s[:, None] * (tri[:, b] - tri[:, a])))
    # A face across the level has exactly two edges across it: its segment joins them.
    cross = np.stack([c for c, _ in crossings], axis=1)
    point = np.stack([q for _, q in crossings], axis=1)
    first = np.argmax(cross, axis=1)
    last = 2 - np.argmax(cross[:, ::-1], axis=1)
    rows = np.arange(len(cross))
    seg = point[rows, first] - point[rows, last]
    return float(np.linalg.norm(seg, axis=1).sum())


#: The last mesh :func:`_inside` built a hierarchy for: (vertices, faces, test). The
#: arrays are held, so their identity names the mesh; callers do not change them in
#: place between calls (``split_bodies`` asks about one mesh many times).
_INSIDE_CACHE: list[tuple[FloatArray, IndexArray, _core.InsideTest]] = []


def _inside(vertices: FloatArray, faces: IndexArray, point: FloatArray) -> bool:
    """Is ``point`` inside the closed mesh? (The core's signed distance is negative; the
    mesh's hierarchy is built once for repeated calls on the same arrays.)"""
    from handhold import _core

    if not (_INSIDE_CACHE and _INSIDE_CACHE[0][0] is vertices and _INSIDE_CACHE[0][1] is faces):
        test = _core.InsideTest(
            np.ascontiguousarray(vertices, dtype=np.float64),
            np.ascontiguousarray(faces, dtype=np.int64),
        )
        _INSIDE_CACHE[:] = [(vertices, faces, test)]
    test = _INSIDE_CACHE[0][2]
    d = test.signed_distance(np.ascontiguousarray(point, dtype=np.float64).reshape(1, 3))
    return bool(d[0] < 0)


def _convexity(
    vertices: FloatArray, faces: IndexArray, area: FloatArray, sel: npt.NDArray[np.bool_]
) -> float:
    """Area-weighted mean cosine between the normal of each face of ``sel`` (of
    ``faces``, areas ``area``) and the direction from those faces' centre to the face:
    near 1 for a limb or a head, below 0 where the surface faces inwards (the inside of
    a cup). In the core (``body_split::convexity``: the numpy code's numbers)."""
    from handhold import _core

    return _core.convexity(
        np.ascontiguousarray(vertices, dtype=np.float64),
        np.ascontiguousarray(faces, dtype=np.int64),
        np.ascontiguousarray(area, dtype=np.float64),
        np.ascontiguousarray(sel, dtype=np.bool_),
    )


def _cut_shape(points: FloatArray, tip: FloatArray) -> tuple[float, float]:
    """How round a cut loop is, and how squarely it faces the part's tip.

    Returns width over length of the loop (square root of its second over first
    principal variance: 1 round, 0 a flat sliver) and ``|cos|`` of the angle between the
    loop's normal (its least principal axis) and the direction from its centre to the
    tip: a limb's cut is a ring across the limb (1), the arc cut round a plate's corner
    lies in the plate (0).
    """
    if len(points) < 3:
        return 0.0, 0.0
    centre = points.mean(axis=0)
    ev, vec = np.linalg.eigh(np.cov((points - centre).T))
    round_ = float(np.sqrt(max(ev[1], 0.0) / ev[2])) if ev[2] > 0 else 0.0
    to_tip = tip - centre
    norm = float(np.linalg.norm(to_tip))
    facing = abs(float(vec[:, 0] @ to_tip)) / norm if norm > 0 else 0.0
    return round_, facing


def _component(g: csr_matrix, mask: npt.NDArray[np.bool_], start: int) -> npt.NDArray[np.bool_]:
    """Vertices of ``mask`` reachable from ``start`` through ``mask`` (in the core,
    ``parts::component``)."""
    from handhold import _core

    return _core.component(
        np.asarray(g.indptr, dtype=np.int64),
        np.asarray(g.indices, dtype=np.int64),
        np.ascontiguousarray(mask, dtype=np.bool_),
        int(start),
    )


def _piece_at(
    g: csr_matrix, lf: IntArray, mask: npt.NDArray[np.bool_], start: int
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """The vertices of ``mask`` reachable from ``start`` through it (:func:`_component`),
    those of them with a neighbour outside (the piece's cut), and the faces of ``lf``
    with two or more vertices in it (in the core, ``body_split::piece_at``)."""
    from handhold import _core

    return _core.piece_at(
        np.asarray(g.indptr, dtype=np.int64),
        np.asarray(g.indices, dtype=np.int64),
        np.ascontiguousarray(lf, dtype=np.int64),
        np.ascontiguousarray(mask, dtype=np.bool_),
        int(start),
    )


def _face_means(lf: IntArray, values: FloatArray) -> FloatArray:
    """Every face's mean of a per-vertex value (``values[lf].mean(axis=1)``, in the
    core)."""
    from handhold import _core

    return _core.face_means(
        np.ascontiguousarray(lf, dtype=np.int64), np.ascontiguousarray(values, dtype=np.float64)
    )


def _faces_within(lf: IntArray, mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
    """The faces of ``lf`` with all three vertices in ``mask`` (``mask[lf].all(axis=1)``,
    in the core)."""
    from handhold import _core

    return _core.faces_within(
        np.ascontiguousarray(lf, dtype=np.int64), np.ascontiguousarray(mask, dtype=np.bool_)
    )


def _distances(g: csr_matrix, source: int) -> FloatArray:
    """Geodesic distance along the graph's edges from ``source`` (``inf`` where
    unreachable; in the core, ``body_split::distances``: scipy's ``dijkstra``'s numbers)."""
    from handhold import _core

    return _core.graph_distances(
        np.asarray(g.indptr, dtype=np.int64),
        np.asarray(g.indices, dtype=np.int64),
        np.ascontiguousarray(g.data, dtype=np.float64),
        np.array([source], dtype=np.int64),
    )


def _face_pairs(faces: IndexArray) -> tuple[IntArray, IntArray]:
    """Pairs ``(a, b)`` of indices into ``faces`` whose triangles share an edge: the edges
    sorted by their vertices, each run of equal ones giving its consecutive pairs (in the
    core, ``parts::face_pairs``)."""
    from handhold import _core

    a, b = _core.face_pairs(np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3))
    return a, b


def _face_components(faces: IndexArray) -> list[IntArray]:
    """Connected components (through shared edges) of a face set, as local indices, in
    order of their first face (in the core, ``parts::face_components``)."""
    from handhold import _core

    lab, n = _core.face_components(np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3))
    order = np.argsort(lab, kind="stable")
    return np.split(order, np.cumsum(np.bincount(lab, minlength=n))[:-1]) if n else []


def split_bodies(
    vertices: FloatArray,
    faces: IndexArray,
    face_body: IntArray,
    n_bodies: int,
    params: BodySplitParams | None = None,
) -> tuple[IntArray, int, list[tuple[int, int]]]:
    """Split every body at its constrictions.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int
    face_body : (m,) int64
        Body id per face, -1 for tube faces.
    n_bodies : int
    params : BodySplitParams, optional

    Returns
    -------
    face_part : (m,) int64
        New body id per face (-1 for tube faces). Parts of old body ``j`` come in order
        of ``j``; the first part of each old body is its core, so a body that is not
        split keeps its place.
    n_parts : int
    links : list of (int, int)
        Pairs of new body ids that share an edge, sorted.
    """
    p = params or BodySplitParams()
    faces = np.asarray(faces, dtype=np.int64)
    out = np.full(len(faces), -1, dtype=np.int64)
    n_out = 0
    sizes = np.bincount(face_body[face_body >= 0], minlength=n_bodies)
    # The whole shape's round: on the biggest body (the torso a head sits on), when there
    # are tubes (without, the whole mesh's AGD is the bodies').
    torso = int(np.argmax(sizes)) if n_bodies > 0 and (face_body < 0).any() else -1
    for j in range(n_bodies):
        fb = np.flatnonzero(face_body == j)
        if not p.enabled or len(fb) == 0:
            out[fb] = n_out
            n_out += 1
            continue
        pieces = _split_piece(vertices, faces, fb, p, np.zeros(len(vertices), np.bool_), 0)
        if j == torso:
            pieces = _split_whole(vertices, faces, pieces, p)
        # A core may fall apart into several pieces once parts are cut off; slivers
        # along a cut (under min_area of the body) join a neighbouring piece.
        final: list[IntArray] = []
        for piece in pieces:
            comps = _face_components(faces[piece]) if len(piece) else []
            final.extend(piece[c] for c in sorted(comps, key=lambda c: -len(c)))
        min_piece = max(1, int(p.min_area * len(fb)))
        big = [q for q in final if len(q) >= min_piece] or final[:1]
        local = np.full(len(faces), -1, dtype=np.int64)
        for k, q in enumerate(big):
            local[q] = k
        _absorb_slivers(faces, fb, local)
        for k in range(len(big)):
            out[fb[local[fb] == k]] = n_out + k
        n_out += len(big)
    return out, n_out, _links(faces, out)


def _split_piece(
    vertices: FloatArray,
    faces: IndexArray,
    piece: IntArray,
    p: BodySplitParams,
    rim: npt.NDArray[np.bool_],
    depth: int,
) -> list[IntArray]:
    """Split ``piece`` (face indices) at its constrictions, then its core again and
    each part again (a part cut off with two legs and the belly between them gets its
    legs cut off; a head its ears), up to :attr:`BodySplitParams.depth` rounds in all;
    the core first. ``rim`` marks the vertices on earlier cuts (a tip there gives a band)."""
    if depth >= p.depth:
        return [piece]
    parts = _split_once(vertices, faces[piece], p, rim, faces)
    if len(parts) == 1:
        return [piece]
    subs = [piece[q] for q in parts]
    # The rims of the new cuts: the vertices two pieces share.
    count = np.zeros(len(vertices), dtype=np.int64)
    for q in subs:
        seen = np.zeros(len(vertices), dtype=np.bool_)
        seen[faces[q]] = True
        count += seen
    rim = rim | (count > 1)
    out: list[IntArray] = []
    for q in subs:
        out.extend(_split_piece(vertices, faces, q, p, rim, depth + 1))
    return out


def _split_whole(
    vertices: FloatArray, faces: IndexArray, pieces: list[IntArray], p: BodySplitParams
) -> list[IntArray]:
    """One more round on the core of a body (its first piece), with the whole mesh's
    AGD (:func:`_whole_agd`), cutting at necks only: a head whose ears and snout are
    tubes is a tip of the whole shape, though not of its body. Every part that round
    cuts off is then split by one round of its own AGD (:func:`_split_once`, the body
    split's thresholds). The core's own core stays first. The earlier cuts are no rims
    here: the whole shape's tips are not on them."""
    core = pieces[0]
    if len(core) < p.min_faces:
        return pieces  # no core to split (a shaft all steps, a bearing all tubes)
    agd = _whole_agd(vertices, faces, p)
    if agd is None:
        return pieces
    strict = replace(p, min_crease=max(p.min_crease, p.whole_min_crease))
    got = [core[r] for r in _split_once(vertices, faces[core], strict, None, faces, agd)]
    if not p.whole_resplit:
        return got + pieces[1:]
    # Each part it cut off is split once more on its own AGD, like any part of a round
    # (the head and shell of an armadillo come off as one part; then the head).
    rim = np.zeros(len(vertices), dtype=np.bool_)
    parts = [
        q for part in got[1:] for q in _split_piece(vertices, faces, part, p, rim, p.depth - 1)
    ]
    return got[:1] + parts + pieces[1:]


#: The whole mesh's AGD of the last :func:`_whole_agd` call: (vertices, faces, agd).
_WHOLE_AGD_CACHE: list[tuple[FloatArray, IndexArray, FloatArray]] = []


def _whole_agd(vertices: FloatArray, faces: IndexArray, p: BodySplitParams) -> FloatArray | None:
    """Per mesh vertex, the AGD over the whole mesh, tubes included
    (:attr:`BodySplitParams.whole_agd`; None when off): a head is far from the middle
    of the animal even when its ears and snout are tubes, whose rims would be the
    tips of the body's own AGD. Computed once per mesh, from
    :attr:`BodySplitParams.whole_n_sources` sources."""
    if not p.whole_agd or len(faces) == 0:
        return None
    if _WHOLE_AGD_CACHE and _WHOLE_AGD_CACHE[0][0] is vertices and _WHOLE_AGD_CACHE[0][1] is faces:
        return _WHOLE_AGD_CACHE[0][2]
    verts, _, g, *_ = _split_geometry(vertices, faces)  # the core's graph: faster
    out = np.zeros(len(vertices), dtype=np.float64)
    out[verts] = _agd(g, len(verts), p.whole_n_sources)
    _WHOLE_AGD_CACHE[:] = [(vertices, faces, out)]
    return out


def _absorb_slivers(faces: IndexArray, fb: IntArray, local: IntArray) -> None:
    """Give every face of ``fb`` still labelled -1 in ``local`` the label of a labelled
    neighbour (across an edge), growing inwards until none is left (in place; the
    rounds in the core, ``body_split::absorb_slivers``: one neighbour's label per face
    and round, the last pair listed)."""
    from handhold import _core

    a, b = _face_pairs(faces[fb])
    pa, pb = fb[np.r_[a, b]], fb[np.r_[b, a]]
    local[:] = _core.absorb_slivers(pa, pb, local, len(fb))


def _links(faces: IndexArray, face_part: IntArray) -> list[tuple[int, int]]:
    """Pairs of parts (>= 0) that share a mesh edge, sorted."""
    if len(faces) == 0:
        return []
    fa, fb = _face_pairs(faces)
    a, b = face_part[fa], face_part[fb]
    ok = (a >= 0) & (b >= 0) & (a != b)
    pairs = {(int(min(x, y)), int(max(x, y))) for x, y in zip(a[ok], b[ok], strict=True)}
    return sorted(pairs)


@dataclass(frozen=True)
class LimbSplitParams:
    """Thresholds of the limb split (:func:`limb_segments`): a long protrusion cut into
    segments where it narrows (an arm at the elbow and the wrist, a leg at the knee).

    Along the tube, the perimeter of the level sets of the geodesic distance from its
    base (its rim on the body) is its cross-section's girth; a segment boundary is a
    level much narrower than the widest level both towards the base and towards the tip
    (a wrist between a forearm and a hand). Lengths are in units of the tube's mean
    section radius.

    Attributes
    ----------
    enabled : bool, default True
        False keeps every tube whole.
    max_neck_ratio : float, default 0.95
        A level is a cut when its girth is under this times the smaller of the widest
        girths before it (towards the base) and after it (towards the tip), within the
        segment being split. A taper (a tentacle, a horn) has no wider level after it
        at all; the fold test (:attr:`min_crease`) keeps a finger's knuckle or a
        tentacle's sucker whole. A joint's groove is narrow: smoothed over a quarter
        radius the girth dips only 5-10 % there (the synthetic ``jointed_limb``), so
        0.9 missed such joints (armadillo 1 - RI 0.0968 ->
        0.0959; humans 1 and 3, vase 362 and fourleg 382 move by under 0.0003, every
        other PSB model is unchanged).
    min_segment : float, default 1.0
        Every segment is at least this long (radii) along the tube.
    bin_width : float, default 0.25
        Width of the girth profile's bins (radii; at least half a mean edge length).
    smooth : float, default 0.25
        The girth profile is smoothed with a Gaussian of this many radii (at least 1.5
        mean edge lengths): a joint is a feature at the scale of the limb's radius.
    max_blob_ratio : float, default 0.6
        A level is also a cut when the limb widens from it (by :attr:`min_rise` within
        a radius) into a tip whose widest girth is over ``1 / max_blob_ratio`` times its
        own: a hand beyond a wrist as thin as the forearm.
    min_rise : float, default 1.15
        See :attr:`max_blob_ratio`.
    min_length : float, default 3.0
        Tubes shorter than this (radii) are not split. A forearm with its hand, whose
        mean radius is near the hand's, is 3.5-3.9 radii long (PSB armadillo 284's
        arms, cut at the wrist by humans): 4.0 kept them whole (armadillo 284's 1 - RI
        0.102 -> 0.100).
    min_faces : int, default 300
        Tubes with fewer faces are not split (their girth profile is too coarse).
    min_crease : float, default 0.8
        A neck is a joint only at a concave fold: the concave turning of the surface
        (dihedral angle times edge length) within half a radius of it, per unit of its
        girth, at least this (radians). An armadillo's elbow, wrist and knee are at
        1.2-2.7, the narrowings along the PSB octopi's smooth tentacles at 0-0.6.
        0 turns it off.
    """

    enabled: bool = True
    max_neck_ratio: float = 0.95
    min_segment: float = 1.0
    bin_width: float = 0.25
    min_length: float = 3.0
    min_faces: int = 300
    min_crease: float = 0.8
    smooth: float = 0.25
    max_blob_ratio: float = 0.6
    min_rise: float = 1.15

    def __post_init__(self) -> None:
        checks = {
            "min_crease": self.min_crease >= 0,
            "smooth": self.smooth >= 0,
            "max_blob_ratio": 0 <= self.max_blob_ratio <= 1,
            "min_rise": self.min_rise >= 1,
            "max_neck_ratio": 0 <= self.max_neck_ratio <= 1,
            "min_segment": self.min_segment > 0,
            "bin_width": self.bin_width > 0,
            "min_length": self.min_length >= 0,
            "min_faces": self.min_faces >= 1,
        }
        _check_ranges(self, checks)


def limb_profile(
    vertices: FloatArray,
    faces: IndexArray,
    base: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """The girth profile of a tube's faces from its base.

    ``faces`` (m, 3) are the tube's faces (mesh vertex ids), ``base`` a point near the
    rim the profile starts from (the centre of the tube's section at that end). Returns
    per face its geodesic distance from the rim (the border loop of the faces nearest
    ``base``: the mean over its vertices, along the edge graph), the faces' areas, and
    the rim's vertices' positions; None when the faces have no border (a closed surface
    has no base). In the core (``body_split::limb_profile``: the same numbers as the
    numpy/scipy code it replaced, ``tests/unit/test_part_kernels.py``)."""
    from handhold import _core

    got = _core.limb_profile(
        np.ascontiguousarray(vertices, dtype=np.float64),
        np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3),
        (float(base[0]), float(base[1]), float(base[2])),
    )
    if got is None:
        return None
    s, area, rim = got
    return s, area, vertices[rim]


def limb_cut_levels(
    s: FloatArray,
    area: FloatArray,
    radius: float,
    edge: float,
    p: LimbSplitParams,
    turn: tuple[FloatArray, FloatArray] | None = None,
) -> list[float]:
    """The distances from the base where a limb is cut (sorted), from its faces'
    distances ``s`` and areas: the girth (area per unit distance, in bins of
    :attr:`LimbSplitParams.bin_width` radii, smoothed over three) is split at its
    deepest neck (:attr:`LimbSplitParams.max_neck_ratio`) that lies at a fold, then
    each side again. ``turn``: the distance and the concave turning (dihedral angle
    times edge length) of every pair of faces across an edge; a neck is a fold when the
    turning within half a radius of it, per unit of its girth, is at least
    :attr:`LimbSplitParams.min_crease` (None: every neck is)."""
    width = max(p.bin_width * radius, 0.5 * edge)
    length = float(s.max()) if len(s) else 0.0
    if not (radius > 0) or length < p.min_length * radius:
        return []
    n_bins = max(3, int(np.ceil(length / width)))
    hist, edges = np.histogram(s, bins=n_bins, range=(0.0, n_bins * width), weights=area)
    # Smoothed at the scale of a joint (a Gaussian of p.smooth radii, at least 1.5 edge
    # lengths): a face's area falls in one bin while its level spans several, and the
    # rings of a mesh alias with the bins, which is noise, not girth.
    sigma = max(p.smooth * radius, 1.5 * edge) / width
    half = int(np.ceil(3 * sigma))
    kern = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma) ** 2)
    norm = np.convolve(np.ones(n_bins), kern, mode="same")
    girth = np.convolve(hist / width, kern, mode="same") / norm
    centre = 0.5 * (edges[:-1] + edges[1:])
    seg = p.min_segment * radius
    rise = max(1, round(radius / width))
    fold = np.zeros(n_bins)
    if turn is not None:
        bins = np.clip(np.searchsorted(edges, turn[0], side="right") - 1, 0, n_bins - 1)
        fold = np.bincount(bins, weights=turn[1], minlength=n_bins).astype(np.float64)
    cuts: list[float] = []

    def split(lo: int, hi: int) -> None:
        # bins lo..hi-1; a cut at bin k leaves [lo, k) and [k, hi)
        ks = [k for k in range(lo, hi) if min(centre[k] - edges[lo], edges[hi] - centre[k]) >= seg]
        if not ks:
            return
        part = girth[lo:hi]
        before = np.maximum.accumulate(part)
        after = np.maximum.accumulate(part[::-1])[::-1]
        idx = np.asarray(ks) - lo
        g = part[idx]
        # A neck: narrower than the widest level on both sides (an elbow, a waist).
        neck = g / np.maximum(np.minimum(before[idx], after[idx]), 1e-300) / p.max_neck_ratio
        # A blob: the limb widens from here into a tip much wider than it (a hand
        # beyond a wrist as thin as the forearm).
        ahead = part[np.minimum(idx + rise, len(part) - 1)]
        blob = np.where(
            ahead >= p.min_rise * g, g / np.maximum(after[idx], 1e-300) / p.max_blob_ratio, np.inf
        )
        score = np.minimum(neck, blob)
        if turn is not None:
            level, amount = turn
            for j in np.flatnonzero(score < 1):
                near = np.abs(level - centre[ks[j]]) <= 0.5 * radius
                if float(amount[near].sum()) < p.min_crease * girth[ks[j]]:
                    score[j] = np.inf  # a smooth narrowing (a tentacle's): no joint
        best = int(np.argmin(score))
        if score[best] >= 1:
            return
        k = int(ks[best])
        if turn is not None:
            # At the crease itself: the most concave bin within a radius (the girth's
            # turn only brackets it), keeping both sides long enough.
            near = [j for j in ks if abs(j - k) <= rise]
            k = max(near, key=lambda j: float(fold[j]))
        cuts.append(float(centre[k]))
        split(lo, k)
        split(k, hi)

    split(0, n_bins)
    return sorted(cuts)


def limb_segments(
    vertices: FloatArray,
    faces: IndexArray,
    tube_faces: IntArray,
    base: FloatArray,
    radius: float,
    p: LimbSplitParams | None = None,
) -> list[IntArray]:
    """A tube's faces cut into segments where it narrows (:class:`LimbSplitParams`).

    ``tube_faces`` index ``faces``; ``base`` is the centre of the tube's section at the
    end it is attached by, ``radius`` its mean section radius. Returns the segments as
    arrays of entries of ``tube_faces`` (sorted), from the base to the tip; one segment
    (all of them) when the tube does not narrow. A face goes to the segment its mean
    distance from the rim falls in."""
    p = p or LimbSplitParams()
    tube_faces = np.asarray(tube_faces, dtype=np.int64)
    whole = [np.sort(tube_faces)]
    if not p.enabled or len(tube_faces) < p.min_faces:
        return whole
    sub = faces[tube_faces]
    prof = limb_profile(vertices, sub, np.asarray(base, dtype=np.float64))
    if prof is None:
        return whole
    s, area, _ = prof
    edge = float(np.mean(np.linalg.norm(vertices[sub[:, 0]] - vertices[sub[:, 1]], axis=1)))
    # Without the fold test every neck is a candidate: no cut then, none with it (the
    # folds are measured only for a limb that narrows somewhere).
    cuts = limb_cut_levels(s, area, radius, edge, p)
    if cuts and p.min_crease > 0:
        _, _, _, pa, pb, _, pair_turn = _split_geometry(vertices, sub)
        cuts = limb_cut_levels(s, area, radius, edge, p, (0.5 * (s[pa] + s[pb]), pair_turn))
    if not cuts:
        return whole
    which = np.searchsorted(np.asarray(cuts), s, side="right")
    return [np.sort(tube_faces[which == k]) for k in range(len(cuts) + 1)]
