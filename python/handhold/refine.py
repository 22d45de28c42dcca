"""Long-edge refinement: split the long thin triangles of CAD-style meshes before Plumber.

Plumber's bubbles sit on vertices, so a mesh whose long parts are single strips of long
triangles (a cylinder exported from CAD: one triangle pair per side, along its whole
length) has no vertex where a tube is. :func:`split_long_edges` bisects every edge longer
than a bound at its midpoint, splitting the triangles on both sides (Rivara's
longest-edge bisection, terminal edges first, so the mesh stays conforming: no
T-junction, the same surface, the same orientation) and records each new face's parent,
so results on the refined mesh map back to the faces of the original one.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["MAX_REFINED_FACES", "split_long_edges"]

#: Refinement stops (and says so) before the mesh grows beyond this many faces: memory
#: and time stay bounded whatever the bound asked for (Plumber takes about 20 s on a
#: million faces).
MAX_REFINED_FACES = 1_000_000
#: Bisection rounds at most; each halves the longest edges, so 60 rounds shrink an edge
#: by 2^-60 (far below any bound in metres).
_MAX_ROUNDS = 60


def _strip(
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


def split_long_edges(
    vertices: npt.ArrayLike,
    faces: npt.ArrayLike,
    max_edge: float,
    *,
    max_faces: int = MAX_REFINED_FACES,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64], npt.NDArray[np.int64], bool]:
    """Split edges until none is longer than ``max_edge``.

    Each pass cuts every long edge into equal pieces no longer than ``max_edge`` (the two
    faces of an edge share its new vertices, so the mesh stays conforming) and
    triangulates each face between its longest edge and the other two; passes repeat
    until no edge is too long (the new edges inside a large face may still be).

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int
    max_edge : float
        Longest edge allowed (same unit as ``vertices``).
    max_faces : int
        Stop before the refined mesh would have more faces.

    Returns
    -------
    vertices : (n', 3) float64
        The original vertices first, then the new ones (all on the original edges or
        faces: the surface does not change).
    faces : (m', 3) int64
        Same orientation as the faces they lie in.
    parent : (m',) int64
        For each face, the original face it lies in.
    complete : bool
        False when refinement stopped at ``max_faces`` with edges still too long.

    Examples
    --------
    >>> v = [[0, 0, 0], [4, 0, 0], [0, 1, 0]]
    >>> v2, f2, parent, complete = split_long_edges(v, [[0, 1, 2]], 1.5)
    >>> len(v2), len(f2), parent.tolist(), complete
    (8, 7, [0, 0, 0, 0, 0, 0, 0], True)
    """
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
            tris = _strip(p, q, tp, tq)
            out_f.append(np.asarray(tris, dtype=np.int64))
            out_p.append(np.full(len(tris), parent[fi], dtype=np.int64))
            grown += len(tris)
        if grown > max_faces:
            return v, f, parent, False
        v, f, parent = new_v, np.concatenate(out_f), np.concatenate(out_p)
    return v, f, parent, False
