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
    from handhold import _core

    v = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    # In the core (``parts::split_long_edges``): the same rounds, vertices and faces.
    v2, f2, parent, complete = _core.split_long_edges(v, f, float(max_edge), max_faces, _MAX_ROUNDS)
    return v2, f2, parent, bool(complete)
