"""The core's kernels of the passes after the sweep (``crates/handhold-core/src/parts.rs``)
against the numpy/scipy code they replaced, kept here as the reference: the same pairs,
components, genus, refined meshes and graph walks exactly, and the same plane sections
(points, faces, radii, aspects) to 1e-9, on synthetic shapes at two resolutions and on PSB
models; and the whole analysis's labels on PSB models against a labelling made with the
numpy passes."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from handhold import _core, load_mesh, synthetic
from handhold.constrictions import (
    _absorb_slivers,
    _agd,
    _border_loop_lengths,
    _component,
    _convexity,
    _distances,
    _face_components,
    _face_means,
    _face_pairs,
    _faces_within,
    _graph,
    _inside,
    _piece_at,
    _split_geometry,
    border_loops,
    limb_profile,
)
from handhold.mesh import Mesh
from handhold.part_tubes import PlaneLoop, _face_normals, _plane_loops, genus, loop_aspect
from handhold.refine import _MAX_ROUNDS, MAX_REFINED_FACES, split_long_edges
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

IntArray = npt.NDArray[np.int64]
IndexArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


# ---- The numpy/scipy references (the code before the kernels, unchanged) ----


def _agd_ref(g: csr_matrix, n: int, n_sources: int) -> FloatArray:
    """Mean geodesic distance to ``n_sources`` farthest-point samples."""
    src = [0]
    d = dijkstra(g, indices=0)
    acc = np.zeros(n)
    nearest = d.copy()
    for _ in range(n_sources):
        acc += np.where(np.isfinite(d), d, 0.0)
        nxt = int(np.argmax(np.where(np.isfinite(nearest), nearest, -1.0)))
        if len(src) >= n_sources:
            break
        src.append(nxt)
        d = dijkstra(g, indices=nxt)
        nearest = np.minimum(nearest, d)
    return acc / len(src)


def _component_ref(g: csr_matrix, mask: npt.NDArray[np.bool_], start: int) -> npt.NDArray[np.bool_]:
    """Vertices of ``mask`` reachable from ``start`` through ``mask``."""
    from scipy.sparse.csgraph import breadth_first_order

    idx = np.flatnonzero(mask)
    if not mask[start]:
        return np.zeros_like(mask)
    sub = g[idx][:, idx]
    local_start = int(np.searchsorted(idx, start))
    reached = breadth_first_order(sub, local_start, directed=False, return_predecessors=False)
    out = np.zeros_like(mask)
    out[idx[reached]] = True
    return out


def _face_pairs_ref(faces: IndexArray) -> tuple[IntArray, IntArray]:
    """Pairs ``(a, b)`` of indices into ``faces`` whose triangles share an edge."""
    e = np.sort(np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    key = e[:, 0] * (int(faces.max()) + 1) + e[:, 1]
    order = np.argsort(key, kind="stable")
    ks, fs = key[order], np.repeat(np.arange(len(faces)), 3)[order]
    same = ks[1:] == ks[:-1]
    return fs[:-1][same], fs[1:][same]


def _face_components_ref(faces: IndexArray) -> list[IntArray]:
    """Connected components (through shared edges) of a face set, as local indices."""
    from scipy.sparse.csgraph import connected_components

    m = len(faces)
    a, b = _face_pairs_ref(faces)
    n, lab = connected_components(
        coo_matrix((np.ones(len(a)), (a, b)), shape=(m, m)), directed=False
    )
    return [np.flatnonzero(lab == k) for k in range(n)]


def _plane_loops_ref(
    vertices: FloatArray,
    faces: IntArray,
    face_ids: IntArray,
    d: FloatArray,
    normals: FloatArray,
) -> tuple[list[PlaneLoop], bool]:
    """:func:`plane_loops` with the vertices' signed distances ``d`` to the plane."""
    tri = faces[face_ids]
    # Nudge vertices off the plane so that every crossing is on an edge's interior.
    d = np.where(np.abs(d) < 1e-12, 1e-12, d)
    s = d[tri] > 0
    crossing = s.any(axis=1) & ~s.all(axis=1)
    if not crossing.any():
        return [], True
    tri, fids = tri[crossing], face_ids[crossing]
    # The two edges of each crossing face whose ends differ in sign.
    ends = []
    for k in range(3):
        a, b = tri[:, k], tri[:, (k + 1) % 3]
        ends.append((a, b, s[crossing][:, k] != s[crossing][:, (k + 1) % 3]))
    pairs = []
    for a, b, cut in ends:
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        pairs.append(np.where(cut, lo * len(vertices) + hi, -1))
    keys = np.stack(pairs, axis=1)
    seg = np.sort(keys, axis=1)[:, 1:]  # the two edge keys of each face (-1 sorts first)
    edge_keys, inv = np.unique(seg.ravel(), return_inverse=True)
    inv = inv.reshape(-1, 2)
    ea, eb = edge_keys // len(vertices), edge_keys % len(vertices)
    t = d[ea] / (d[ea] - d[eb])
    pts = vertices[ea] + t[:, None] * (vertices[eb] - vertices[ea])
    degree = np.bincount(inv.ravel(), minlength=len(edge_keys))
    if np.any(degree != 2):
        return [], False
    loops = []
    for order, seg_order in _cycles_ref(inv):
        if len(seg_order) >= 3:
            loops.append(_loop_ref(pts[order], fids[seg_order], normals[fids[seg_order]]))
    return loops, True


def _cycles_ref(inv: IntArray) -> list[tuple[IntArray, IntArray]]:
    """The cycles of segments ``inv`` (node pairs; every node on exactly two), each as
    its nodes and its segments in order."""
    flat = inv.ravel()
    order = np.argsort(flat, kind="stable")
    pair_l = (order // 2).reshape(-1, 2).tolist()  # per node: its two segments
    ends_l = inv.tolist()
    seen = [False] * len(ends_l)
    out = []
    for s0 in range(len(ends_l)):
        if seen[s0]:
            continue
        start = ends_l[s0][0]
        nodes, seq = [start], []
        node, seg = start, s0
        while not seen[seg]:
            seen[seg] = True
            seq.append(seg)
            e0, e1 = ends_l[seg]
            node = e1 if e0 == node else e0
            if node == start:
                break
            nodes.append(node)
            a, b = pair_l[node]
            seg = b if a == seg else a
        out.append((np.asarray(nodes, dtype=np.int64), np.asarray(seq, dtype=np.int64)))
    return out


def _loop_ref(points: FloatArray, faces: IntArray, normals: FloatArray) -> PlaneLoop:
    nxt = np.roll(points, -1, axis=0)
    mid, length = 0.5 * (points + nxt), np.linalg.norm(nxt - points, axis=1)
    total = float(length.sum())
    w = length / total if total > 0 else np.full(len(length), 1.0 / len(length))
    centre = (w[:, None] * mid).sum(axis=0)
    rel = mid - centre
    dist = np.linalg.norm(rel, axis=1)
    radial = np.divide(rel, dist[:, None], out=np.zeros_like(rel), where=dist[:, None] > 0)
    convexity = float((w * np.einsum("ij,ij->i", normals, radial)).sum())
    return PlaneLoop(
        points=points,
        faces=faces,
        centre=centre,
        radius=float((w * dist).sum()),
        perimeter=total,
        aspect=loop_aspect(points),
        convexity=convexity,
    )


def genus_ref(faces: IntArray, n_vertices: int) -> int:
    """Total genus of a closed mesh (sum over its connected parts)."""

    e = np.sort(np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    n_edges = len(np.unique(e[:, 0] * n_vertices + e[:, 1]))
    used = len(np.unique(faces))
    chi = used - n_edges + len(faces)
    return max(0, (2 * len(_face_components_ref(faces)) - chi) // 2)


def _strip_ref(
    p: list[int], q: list[int], tp: list[float], tq: list[float]
) -> list[tuple[int, int, int]]:
    """Triangulate between polylines ``p`` (the longest edge, a to b) and ``q`` (a to c to
    b) that share their ends, zigzagging by arc parameter; counter-clockwise when
    ``a, b, c`` are. No triangle takes three points of one edge of the face."""
    k, m = len(p) - 1, len(q) - 1
    out = [(p[0], p[1], q[1])]
    i, j = 1, 1
    while i < k - 1 or j < m - 1:
        if j >= m - 1 or (i < k - 1 and tp[i + 1] <= tq[j + 1]):
            out.append((p[i], p[i + 1], q[j]))
            i += 1
        else:
            out.append((p[i], q[j + 1], q[j]))
            j += 1
    out.append((p[k - 1], p[k], q[m - 1]))
    return out


def split_long_edges_ref(
    vertices: npt.ArrayLike,
    faces: npt.ArrayLike,
    max_edge: float,
    *,
    max_faces: int = MAX_REFINED_FACES,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64], npt.NDArray[np.int64], bool]:
    """``refine.split_long_edges`` before the core (the reference)."""
    if not (np.isfinite(max_edge) and max_edge > 0):
        raise ValueError(f"max_edge must be a positive length, got {max_edge!r}")
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    parent = np.arange(len(f), dtype=np.int64)
    for _ in range(_MAX_ROUNDS):
        ends = np.stack([f, np.roll(f, -1, axis=1)], axis=2)  # edge k runs f[k] -> f[k+1]
        lo, hi = ends.min(axis=2).ravel(), ends.max(axis=2).ravel()
        _, first, eid = np.unique(lo * len(v) + hi, return_index=True, return_inverse=True)
        elo, ehi = lo[first], hi[first]
        eid = eid.reshape(-1, 3)
        pieces = np.ceil(np.linalg.norm(v[ehi] - v[elo], axis=1) / max_edge).astype(np.int64)
        pieces = np.maximum(pieces, 1)
        if pieces.max() <= 1:
            return v, f, parent, True
        # New vertices: edge e gets pieces[e] - 1 of them, from its lower vertex id up.
        start = len(v) + np.concatenate([[0], np.cumsum(pieces - 1)[:-1]])
        t = [np.arange(1, n) / n for n in pieces]
        new_v = np.concatenate(
            [v]
            + [
                v[a] + tt[:, None] * (v[b] - v[a])
                for a, b, tt in zip(elo, ehi, t, strict=True)
                if len(tt)
            ]
        )

        def edge_points(
            e: int, u: int, start: Any = start, elo: Any = elo, pieces: Any = pieces
        ) -> list[int]:
            """The new vertices of edge ``e``, from its end ``u``."""
            inner = list(range(int(start[e]), int(start[e] + pieces[e] - 1)))
            return inner if u == elo[e] else inner[::-1]

        keep = pieces[eid].max(axis=1) <= 1
        out_f = [f[keep]]
        out_p = [parent[keep]]
        grown = int(keep.sum())
        for fi in np.flatnonzero(~keep):
            k = int(np.argmax(pieces[eid[fi]]))
            a, b, c = (int(f[fi, (k + d) % 3]) for d in range(3))
            e_ab, e_bc, e_ca = (int(eid[fi, (k + d) % 3]) for d in range(3))
            p = [a, *edge_points(e_ab, a), b]
            q = [a, *edge_points(e_ca, c)[::-1], c, *edge_points(e_bc, b)[::-1], b]
            tp = list(np.linspace(0.0, 1.0, len(p)))
            lq = np.linalg.norm(np.diff(new_v[q], axis=0), axis=1)
            tq = list(np.concatenate([[0.0], np.cumsum(lq)]) / lq.sum())
            tris = _strip_ref(p, q, tp, tq)
            out_f.append(np.asarray(tris, dtype=np.int64))
            out_p.append(np.full(len(tris), parent[fi], dtype=np.int64))
            grown += len(tris)
        if grown > max_faces:
            return v, f, parent, False
        v, f, parent = new_v, np.concatenate(out_f), np.concatenate(out_p)
    return v, f, parent, False


def _face_normals_ref(vertices: FloatArray, faces: IntArray) -> FloatArray:
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    out: FloatArray = np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)
    return out


# ---- The comparisons ----


def _split_geometry_ref(
    vertices: FloatArray, faces: IndexArray
) -> tuple[IntArray, IndexArray, csr_matrix, IntArray, IntArray, FloatArray, FloatArray]:
    verts, lf, g = _graph(vertices, faces)
    tri = vertices[faces]
    pa, pb = _face_pairs_ref(lf)
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
    fc = tri.mean(axis=1)
    bend = 1.0 - np.einsum("ij,ij->i", fn[pa], fn[pb])
    concave = np.einsum("ij,ij->i", fc[pb] - fc[pa], fn[pa]) > 0
    pair_concave = np.where(concave, bend, 0.0)
    shared = (lf[pa][:, :, None] == lf[pb][:, None, :]).any(axis=2)
    ends = vertices[verts[lf[pa][shared].reshape(-1, 2)]]
    pair_turn = np.where(
        concave,
        np.arccos(np.clip(1.0 - bend, -1.0, 1.0)) * np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1),
        0.0,
    )
    return verts, lf, g, pa, pb, pair_concave, pair_turn


def _piece_at_ref(
    g: csr_matrix, lf: IntArray, mask: npt.NDArray[np.bool_], start: int
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """The piece of ``mask`` holding ``start``, its ring and its faces (``_part_at``)."""
    n = g.shape[0]
    piece = _component_ref(g, mask, start)
    outside = np.bincount(g.indices[np.repeat(~piece, np.diff(g.indptr))], minlength=n)
    return piece, piece & (outside > 0), piece[lf].sum(axis=1) >= 2


def _convexity_ref(
    vertices: FloatArray, faces: IndexArray, area: FloatArray, sel: npt.NDArray[np.bool_]
) -> float:
    """Area-weighted mean cosine between the faces' normals and their directions from
    the faces' centre (``constrictions._convexity``)."""
    tri, area = vertices[faces[sel]], area[sel]
    c = tri.mean(axis=1)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    d = c - np.average(c, axis=0, weights=area)
    dn = np.linalg.norm(d, axis=1) * np.linalg.norm(n, axis=1)
    cos = np.einsum("ij,ij->i", n, d) / np.maximum(dn, 1e-300)
    return float(np.average(cos, weights=area)) if area.sum() > 0 else 0.0


def _border_loop_lengths_ref(faces: IndexArray, points: FloatArray) -> list[float]:
    """Length of every loop of border edges of a face set."""
    n = int(faces.max()) + 1 if len(faces) else 0
    edges, count, nodes, loop = border_loops(faces, n)
    border = edges[count == 1]
    if len(border) == 0:
        return []
    a, b = border[:, 0], border[:, 1]
    length = np.linalg.norm(points[a] - points[b], axis=1)
    return [float(x) for x in np.bincount(loop[np.searchsorted(nodes, a)], weights=length)]


def _absorb_slivers_ref(faces: IndexArray, fb: IntArray, local: IntArray) -> None:
    """Labels grown into the unlabelled faces of ``fb`` (in place)."""
    a, b = _face_pairs_ref(faces[fb])
    pa, pb = fb[np.r_[a, b]], fb[np.r_[b, a]]
    for _ in range(len(fb)):
        give = (local[pa] < 0) & (local[pb] >= 0)
        if not give.any():
            return
        local[pa[give]] = local[pb[give]]


def _distances_ref(g: csr_matrix, source: int) -> FloatArray:
    return np.asarray(dijkstra(g, indices=source), dtype=np.float64)


def limb_profile_ref(
    vertices: FloatArray, faces: IndexArray, base: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """A tube's girth profile from its base (``constrictions.limb_profile``)."""
    verts, local = np.unique(faces, return_inverse=True)
    lf = local.reshape(-1, 3)
    n = len(verts)
    uniq, _, on, loops = border_loops(lf, n)
    if len(on) == 0:
        return None
    w = np.maximum(
        np.linalg.norm(vertices[verts[uniq[:, 0]]] - vertices[verts[uniq[:, 1]]], axis=1), 1e-300
    )
    g = csr_matrix(
        coo_matrix(
            (np.r_[w, w], (np.r_[uniq[:, 0], uniq[:, 1]], np.r_[uniq[:, 1], uniq[:, 0]])),
            shape=(n, n),
        )
    )
    pts = vertices[verts[on]]
    mean_d = np.bincount(loops, weights=np.linalg.norm(pts - base, axis=1)) / np.maximum(
        np.bincount(loops), 1
    )
    present = np.unique(loops)
    rim_loop = present[np.argmin(mean_d[present])]
    src = on[loops == rim_loop]
    dist = dijkstra(g, indices=src, min_only=True)
    finite = np.isfinite(dist)
    dist[~finite] = float(dist[finite].max()) if finite.any() else 0.0
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    return dist[lf].mean(axis=1), area, vertices[verts[src]]


SHAPES = ("stubby_body", "stepped_shaft", "short_hole_block", "flat_bar")
PSB = (21, 161, 341)


@functools.cache
def _synthetic(name: str, level: int) -> Mesh:
    shape = synthetic.PART_SHAPES[name](edge_length=synthetic.edge_length_for_level(level))
    return Mesh(shape.vertices, shape.faces)


@functools.cache
def _psb(shared: Path, i: int) -> Mesh:
    return load_mesh(shared / "psb" / "off" / f"{i}.off")


def _meshes(shared: Path) -> list[tuple[str, Mesh]]:
    out = [(f"{n}@{lv}", _synthetic(n, lv)) for n in SHAPES for lv in (0, 1)]
    return out + [(f"psb {i}", _psb(shared, i)) for i in PSB]


def test_face_pairs_components_and_genus(shared_data: Path) -> None:
    for name, m in _meshes(shared_data):
        a, b = _face_pairs(m.faces)
        ra, rb = _face_pairs_ref(m.faces)
        assert np.array_equal(a, ra) and np.array_equal(b, rb), name
        got, want = _face_components(m.faces), _face_components_ref(m.faces)
        assert len(got) == len(want), name
        assert all(np.array_equal(x, y) for x, y in zip(got, want, strict=True)), name
        # A sub-set of faces falls apart into several components.
        sub = m.faces[::3]
        got, want = _face_components(sub), _face_components_ref(sub)
        assert [c.tolist() for c in got] == [c.tolist() for c in want], name
        assert genus(m.faces, len(m.vertices)) == genus_ref(m.faces, len(m.vertices)), name
        ref = _face_normals_ref(m.vertices, m.faces)
        assert np.array_equal(_face_normals(m.vertices, m.faces), ref), name  # bit for bit


def test_known_genus() -> None:
    """The short-hole block has one hole, the stubby body none."""
    hole, body = _synthetic("short_hole_block", 0), _synthetic("stubby_body", 0)
    assert genus(hole.faces, len(hole.vertices)) == 1
    assert genus(body.faces, len(body.vertices)) == 0


def _same_loops(got: list[PlaneLoop], want: list[PlaneLoop], what: str) -> None:
    assert len(got) == len(want), what
    for g, w in zip(got, want, strict=True):
        assert np.array_equal(g.faces, w.faces), what
        np.testing.assert_allclose(g.points, w.points, rtol=0, atol=1e-12, err_msg=what)
        np.testing.assert_allclose(g.centre, w.centre, rtol=0, atol=1e-12, err_msg=what)
        for k in ("radius", "perimeter", "aspect", "convexity"):
            assert getattr(g, k) == pytest.approx(getattr(w, k), rel=1e-9, abs=1e-12), (what, k)


def test_plane_loops(shared_data: Path) -> None:
    n_loops = 0
    for name, m in _meshes(shared_data):
        normals = _face_normals(m.vertices, m.faces)
        centre = m.vertices.mean(axis=0)
        span = np.ptp(m.vertices, axis=0)
        for axis in np.eye(3):
            for f in (-0.3, 0.0, 0.4):
                d = (m.vertices - centre) @ axis - f * float(span @ axis)
                for ids in (np.arange(len(m.faces)), np.arange(0, len(m.faces) // 2)):
                    got, closed = _plane_loops(m.vertices, m.faces, ids, d, normals)
                    want, wclosed = _plane_loops_ref(m.vertices, m.faces, ids, d, normals)
                    assert closed == wclosed, name
                    _same_loops(got, want, f"{name} axis {axis} at {f}")
                    n_loops += len(got)
    assert n_loops > 100


def test_plane_loops_on_a_vertex() -> None:
    """A plane through vertices: they count as 1e-12 above it, as before."""
    m = _synthetic("stepped_shaft", 0)
    normals = _face_normals(m.vertices, m.faces)
    d = m.vertices[:, 1] - m.vertices[0, 1]
    ids = np.arange(len(m.faces))
    got, closed = _plane_loops(m.vertices, m.faces, ids, d, normals)
    want, wclosed = _plane_loops_ref(m.vertices, m.faces, ids, d, normals)
    assert closed == wclosed
    _same_loops(got, want, "through vertex 0")


def test_split_long_edges(shared_data: Path) -> None:
    cases: list[tuple[str, Any, Any, float]] = [
        ("docstring triangle", [[0, 0, 0], [4, 0, 0], [0, 1, 0]], [[0, 1, 2]], 1.5),
        ("sliver", [[0, 0, 0], [10, 0, 0], [5, 0.01, 0]], [[0, 1, 2]], 0.7),
    ]
    for i in (21, 341):
        m = _psb(shared_data, i)
        longest = float(
            np.linalg.norm(m.vertices[m.faces] - m.vertices[np.roll(m.faces, -1, 1)], axis=2).max()
        )
        cases.append((f"psb {i}", m.vertices, m.faces, longest / 7))
    for name, v, f, max_edge in cases:
        got = split_long_edges(v, f, max_edge)
        want = split_long_edges_ref(v, f, max_edge)
        for g, w in zip(got[:3], want[:3], strict=True):
            assert np.array_equal(g, w), name
        assert got[3] == want[3], name
    # The face budget stops it the same way.
    v, f = cases[0][1], cases[0][2]
    assert split_long_edges(v, f, 0.01, max_faces=50)[3] is False
    got, want = (
        split_long_edges(v, f, 0.3, max_faces=50),
        split_long_edges_ref(v, f, 0.3, max_faces=50),
    )
    assert all(np.array_equal(g, w) for g, w in zip(got[:3], want[:3], strict=True))


def test_split_long_edges_refuses_bad_bounds() -> None:
    with pytest.raises(ValueError, match=r"max_edge must be a positive length, got 0"):
        split_long_edges([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], 0)
    with pytest.raises(ValueError, match="face 0 refers to vertex 5, but the mesh has only 3"):
        split_long_edges([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 5]], 0.5)


def test_agd_and_component(shared_data: Path) -> None:
    for name, m in _meshes(shared_data):
        _, _, g = _graph(m.vertices, m.faces)
        n = g.shape[0]
        f = _agd(g, n, 12)
        ref = _agd_ref(g, n, 12)
        np.testing.assert_allclose(f, ref, rtol=1e-9, atol=0, err_msg=name)
        assert np.array_equal(f, ref), name  # the same sums: bit for bit
        mask = f >= np.median(f)
        start = int(np.argmax(f))
        assert np.array_equal(_component(g, mask, start), _component_ref(g, mask, start)), name
        assert not _component(g, mask, int(np.argmin(f))).any()


def test_split_geometry(shared_data: Path) -> None:
    """The body split's graph, face pairs, concavity and turning, bit for bit, on whole
    meshes and on face sets with a rim (every third face, the first half)."""
    concave_seen = 0
    for name, m in _meshes(shared_data):
        for sel in (m.faces, m.faces[::3], m.faces[: len(m.faces) // 2]):
            got = _split_geometry(m.vertices, sel)
            want = _split_geometry_ref(m.vertices, sel)
            for k in (0, 1, 3, 4, 5, 6):
                assert np.array_equal(got[k], want[k]), (name, k)
            g, h = got[2], want[2]
            assert np.array_equal(g.indptr, h.indptr), name
            assert np.array_equal(g.indices, h.indices), name
            assert np.array_equal(g.data, h.data), name
            concave_seen += int((got[6] > 0).sum())
    assert concave_seen > 0
    with pytest.raises(ValueError, match="face 0 refers to vertex 5, but the mesh has only 3"):
        _split_geometry(np.zeros((3, 3)), np.array([[0, 1, 5]]))


def test_piece_at_and_distances(shared_data: Path) -> None:
    """The body split's candidate piece (vertices, ring, faces) and its ball round a tip,
    bit for bit, on superlevel sets of the AGD of whole meshes and of face sets with a
    rim; a start outside the mask gives an empty piece."""
    for name, m in _meshes(shared_data):
        for sel in (m.faces, m.faces[: len(m.faces) // 2]):
            _, lf, g, *_ = _split_geometry(m.vertices, sel)
            f = _agd(g, g.shape[0], 4)
            top = int(np.argmax(f))
            for q in (0.3, 0.6, 0.9):
                mask = f >= np.quantile(f, q)
                got = _piece_at(g, lf, mask, top)
                want = _piece_at_ref(g, lf, mask, top)
                for k in range(3):
                    assert np.array_equal(got[k], want[k]), (name, q, k)
                assert got[1].any() and got[2].any(), (name, q)
            out = _piece_at(g, lf, f >= np.median(f), int(np.argmin(f)))
            assert not any(a.any() for a in out), name
            for src in (top, 0):
                assert np.array_equal(_distances(g, src), _distances_ref(g, src)), name
    with pytest.raises(ValueError, match="sources"):
        _distances(g, g.shape[0])


def test_face_masks_convexity_loops_and_slivers(shared_data: Path) -> None:
    """Faces within a mask, faces' means, the convexity of a face set, its border loops'
    lengths and the sliver rounds, bit for bit against numpy on the AGD's superlevel
    sets of whole meshes and of face sets with a rim."""
    for name, m in _meshes(shared_data):
        for sel in (m.faces, m.faces[: len(m.faces) // 2]):
            verts, lf, g, *_ = _split_geometry(m.vertices, sel)
            f = _agd(g, g.shape[0], 4)
            assert np.array_equal(_face_means(lf, f), f[lf].mean(axis=1)), name
            tri = m.vertices[sel]
            area = 0.5 * np.linalg.norm(
                np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1
            )
            for q in (0.0, 0.5, 0.9):
                mask = f >= np.quantile(f, q)
                within = _faces_within(lf, mask)
                assert np.array_equal(within, mask[lf].all(axis=1)), (name, q)
                got = _convexity(m.vertices, sel, area, within)
                assert got == _convexity_ref(m.vertices, sel, area, within), (name, q)
                points = m.vertices[verts]
                assert _border_loop_lengths(lf[within], points) == _border_loop_lengths_ref(
                    lf[within], points
                ), (name, q)
            none = np.zeros(len(sel), dtype=np.bool_)
            assert _convexity(m.vertices, sel, area, none) == 0.0
            # Labels on a tenth of the faces, grown into the rest.
            fb = np.arange(len(m.faces), dtype=np.int64)
            local = np.where(np.arange(len(fb)) % 10 == 0, np.arange(len(fb)) // 10, -1)
            want = local.copy()
            _absorb_slivers(m.faces, fb, local)
            _absorb_slivers_ref(m.faces, fb, want)
            assert np.array_equal(local, want) and (local >= 0).all(), name


def test_branch_region(shared_data: Path) -> None:
    """The body split's branch region (the branch, and below where it dies the piece of
    the superlevel set that holds its tip), its faces and face pairs, as the numpy code
    had them, for every persistent maximum of the AGD's merge tree."""
    from handhold.constrictions import _branches

    n_below = 0
    for name, m in _meshes(shared_data):
        _, lf, g, pa, pb, *_ = _split_geometry(m.vertices, m.faces)
        ip, ix = g.indptr.astype(np.int64), g.indices.astype(np.int64)
        f = _agd(g, g.shape[0], 6)
        label, persistent = _branches(f, g.indptr, g.indices, 0.02 * float(np.ptp(f)))
        for top, dies in persistent.items():
            in_branch = label == top
            region, below = in_branch, None
            if np.isfinite(dies):
                t_low = max(float(f.min()), dies - (f[top] - dies))
                region = in_branch | (_component_ref(g, f >= t_low, top) & (f < dies))
                below = (t_low, float(dies))
                n_below += 1
            got = _core.branch_region(ip, ix, lf, pa, pb, f, label, top, below)
            face_in = region[lf].all(axis=1)
            want = (in_branch, face_in, region[lf[pa]].all(axis=1) & region[lf[pb]].all(axis=1))
            for k in range(3):
                assert np.array_equal(got[k], want[k]), (name, top, k)
    assert n_below > 0
    with pytest.raises(ValueError, match=r"label = \d+ is out of range: one label per node"):
        _core.branch_region(ip, ix, lf, pa, pb, f, label[:-1], 0)


def test_limb_profile(shared_data: Path) -> None:
    """A tube's girth profile, bit for bit, from either end of face sets with a rim (a
    half, a third of the faces: several pieces and loops); None on a closed surface."""
    seen = 0
    for name, m in _meshes(shared_data):
        assert limb_profile(m.vertices, m.faces, m.vertices[0]) is None, name
        for sel in (m.faces[: len(m.faces) // 2], m.faces[::3]):
            for base in (m.vertices.min(axis=0), m.vertices.max(axis=0)):
                got = limb_profile(m.vertices, sel, base)
                want = limb_profile_ref(m.vertices, sel, base)
                assert got is not None and want is not None, name
                for k in range(3):
                    assert np.array_equal(got[k], want[k]), (name, k)
                seen += 1
    assert seen == 4 * len(_meshes(shared_data))


def test_inside_reuses_the_hierarchy() -> None:
    m = _synthetic("stubby_body", 0)
    c = m.vertices.mean(axis=0)
    far = c + 10 * np.ptp(m.vertices, axis=0)
    d, _ = _core.signed_distance(m.vertices, m.faces, np.array([c, far]))
    assert _inside(m.vertices, m.faces, c) == (d[0] < 0)
    assert _inside(m.vertices, m.faces, far) is False
    other = _synthetic("flat_bar", 0)
    assert _inside(other.vertices, other.faces, other.vertices.mean(axis=0)) is True


def _ref_inside(vertices: FloatArray, faces: IndexArray, point: FloatArray) -> bool:
    d, _ = _core.signed_distance(vertices, faces, np.asarray(point, dtype=np.float64).reshape(1, 3))
    return bool(d[0] < 0)


@pytest.mark.parametrize("model", [161, 341])
def test_psb_labels_as_with_the_numpy_passes(
    shared_data: Path, model: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The whole analysis (body split, stubs, shafts, holes, refinement) labels every face
    as it does with the numpy passes swapped back in: teddy 161 (stubs), bearing 341
    (stepped shafts, long edges split)."""
    from handhold import analyze, constrictions, part_tubes, refine

    off = shared_data / "psb" / "off" / f"{model}.off"
    mesh = load_mesh(off)
    fast = analyze(mesh)
    for mod, name, ref in [
        (constrictions, "_face_pairs", _face_pairs_ref),
        (constrictions, "_split_geometry", _split_geometry_ref),
        (constrictions, "_face_components", _face_components_ref),
        (constrictions, "_agd", _agd_ref),
        (constrictions, "_component", _component_ref),
        (constrictions, "_inside", _ref_inside),
        (constrictions, "_piece_at", _piece_at_ref),
        (constrictions, "_distances", _distances_ref),
        (constrictions, "limb_profile", limb_profile_ref),
        (constrictions, "_convexity", _convexity_ref),
        (constrictions, "_border_loop_lengths", _border_loop_lengths_ref),
        (constrictions, "_absorb_slivers", _absorb_slivers_ref),
        (part_tubes, "_plane_loops", _plane_loops_ref),
        (part_tubes, "genus", genus_ref),
        (part_tubes, "_face_normals", _face_normals_ref),
        (refine, "split_long_edges", split_long_edges_ref),
    ]:
        monkeypatch.setattr(mod, name, ref)
    slow = analyze(mesh)
    assert np.array_equal(fast.face_labels, slow.face_labels)
    assert np.array_equal(fast.face_part, slow.face_part)
    assert [t.kind for t in fast.tubes] == [t.kind for t in slow.tubes]
    assert len(fast.tubes) > 1


@pytest.mark.parametrize("model", PSB)
def test_plain_off_reads_as_trimesh(shared_data: Path, model: int) -> None:
    import trimesh
    from handhold.mesh import _plain_off

    off = shared_data / "psb" / "off" / f"{model}.off"
    got = _plain_off(off)
    assert got is not None
    ref = trimesh.load(off, force="mesh", process=False)
    assert np.array_equal(got[0], np.asarray(ref.vertices, dtype=np.float64))
    assert np.array_equal(got[1], np.asarray(ref.faces))


@pytest.mark.parametrize(
    "text",
    [
        "OFF\n# a comment\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
        "OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
        "OFF\n4 1 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n4 0 1 3 2\n",
        "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2 255 0 0\n",
        "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
        "OFF\n3 1 0\n0 0 0\n1 0 0x1\n0 1 0\n3 0 1 2\n",
    ],
    ids=[
        "comment",
        "counts on the header line",
        "quad",
        "face colour",
        "index out of range",
        "a word that is no decimal",
    ],
)
def test_other_off_files_go_to_trimesh(tmp_path: Path, text: str) -> None:
    from handhold.mesh import _plain_off

    p = tmp_path / "m.off"
    p.write_text(text)
    assert _plain_off(p) is None


def _merge_ref(v: FloatArray, f: IndexArray) -> tuple[FloatArray, IndexArray]:
    """trimesh's merge_vertices, as load_mesh called it before the kernel."""
    import trimesh

    m = trimesh.Trimesh(v, f, process=False)
    m.merge_vertices(merge_tex=True, merge_norm=True)
    return np.asarray(m.vertices), np.asarray(m.faces)


def _merge(v: FloatArray, f: IndexArray) -> tuple[FloatArray, IndexArray]:
    import trimesh

    keep, faces = _core.merge_vertices(v, f, trimesh.util.decimal_to_digits(trimesh.tol.merge))
    return v[keep], faces


def test_merge_vertices_as_trimesh(shared_data: Path) -> None:
    rng = np.random.default_rng(3)
    for name, m in _meshes(shared_data):
        v, f = m.vertices, m.faces
        # Split every vertex in two copies (one moved by far less than 1e-8, one by 2e-8,
        # which rounds apart), shuffle them and add unused vertices.
        n = len(v)
        copies = np.concatenate([v, v + 2e-10, v + 2e-8, rng.normal(size=(5, 3))])
        pick = rng.integers(0, 3, size=f.shape) * n + f
        order = rng.permutation(len(copies))
        where = np.empty_like(order)
        where[order] = np.arange(len(order))
        vv, ff = np.ascontiguousarray(copies[order]), where[pick].astype(np.int64)
        got, want = _merge(vv, ff), _merge_ref(vv, ff)
        assert len(got[0]) < len(vv) - 5, name  # the near copies were merged
        assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1]), name
        got, want = _merge(v, f), _merge_ref(v, f)
        assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1]), name
    # Half-way keys round to even, as numpy's round: 0.5e-8 and 1.5e-8 stay apart, 2.5e-8
    # goes with 2e-8.
    v = np.array([[0.5e-8, 0, 0], [1.5e-8, 0, 0], [2.5e-8, 0, 0], [2e-8, 0, 0]])
    f = np.array([[0, 1, 2], [1, 2, 3]], dtype=np.int64)
    got, want = _merge(v, f), _merge_ref(v, f)
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    with pytest.raises(ValueError, match="vertex"):
        _core.merge_vertices(v, np.array([[0, 1, 4]], dtype=np.int64), 8)


def test_vertex_components_as_scipy(shared_data: Path) -> None:
    from scipy.sparse.csgraph import connected_components

    for name, m in _meshes(shared_data):
        n = len(m.vertices) + 3  # three vertices of no face: one component each
        shuffled = m.faces[np.random.default_rng(1).permutation(len(m.faces))]
        for f in (m.faces, m.faces[::3], shuffled):
            rows = np.concatenate([f[:, 0], f[:, 1]])
            cols = np.concatenate([f[:, 1], f[:, 2]])
            g = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n, n))
            want_n, want = connected_components(g, directed=False)
            got, got_n = _core.vertex_components(np.ascontiguousarray(f), n)
            assert got_n == want_n and np.array_equal(got, want), name


def test_longest_edge_as_numpy(shared_data: Path) -> None:
    for name, m in _meshes(shared_data):
        v, f = m.vertices, m.faces
        want = float(np.linalg.norm(v[f] - v[np.roll(f, -1, axis=1)], axis=2).max())
        assert _core.longest_edge(v, f) == want, name  # bit for bit
        sub = np.ascontiguousarray(f[::7])
        want = float(np.linalg.norm(v[sub] - v[np.roll(sub, -1, axis=1)], axis=2).max())
        assert _core.longest_edge(v, sub) == want, name
    with pytest.raises(ValueError, match="vertex"):
        _core.longest_edge(np.zeros((2, 3)), np.array([[0, 1, 2]], dtype=np.int64))
