"""Mesh input and validation: read any common mesh format, and say whether Plumber can run.

:func:`load_mesh` reads OBJ, PLY, STL, OFF and glTF/GLB through trimesh, merges duplicate
vertices and returns a :class:`Mesh`. :func:`check_mesh` counts what Plumber cares about
(boundary edges, non-manifold edges and vertices, components, degenerate faces, non-finite
coordinates) and :meth:`MeshReport.require_closed_manifold` turns a failed check into a
:class:`MeshError` that names the problem, its count, where it is and what to do.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["SUPPORTED_SUFFIXES", "Mesh", "MeshError", "MeshReport", "check_mesh", "load_mesh"]

#: File endings trimesh reads for us, mapped to the name used in messages.
SUPPORTED_SUFFIXES = {
    ".obj": "OBJ",
    ".ply": "PLY",
    ".stl": "STL",
    ".off": "OFF",
    ".gltf": "glTF",
    ".glb": "GLB",
}


class MeshError(ValueError):
    """A mesh that cannot be read or that Plumber cannot analyse. The message says why."""


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh.

    Attributes
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64
        Indices into ``vertices``, counter-clockwise seen from outside.
    path : Path or None
        The file it was read from, if any.
    """

    vertices: npt.NDArray[np.float64]
    faces: npt.NDArray[np.int64]
    path: Path | None = None

    def __post_init__(self) -> None:
        v = np.ascontiguousarray(self.vertices, dtype=np.float64)
        f = np.ascontiguousarray(self.faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3:
            raise MeshError(f"vertices must have shape (n, 3), got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3:
            raise MeshError(f"faces must have shape (m, 3), got {f.shape}")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)

    def __iter__(self) -> Iterator[Any]:
        """Unpack as ``vertices, faces = mesh``."""
        yield self.vertices
        yield self.faces

    @property
    def where(self) -> str:
        """How messages name this mesh."""
        return str(self.path) if self.path is not None else "the mesh"

    @property
    def diagonal(self) -> float:
        """Length of the bounding-box diagonal of the referenced vertices."""
        used = self.vertices[np.unique(self.faces)] if self.faces.size else self.vertices
        if used.size == 0:
            return 0.0
        return float(np.linalg.norm(used.max(axis=0) - used.min(axis=0)))


def load_mesh(path: str | os.PathLike[str]) -> Mesh:
    """Read a triangle mesh file and merge its duplicate vertices.

    Parameters
    ----------
    path : path-like
        An OBJ, PLY, STL, OFF, glTF or GLB file. A file with several meshes (a glTF
        scene) is flattened into one.

    Returns
    -------
    Mesh
        ``vertices`` (n, 3) float64 and ``faces`` (m, 3) int64, duplicates merged.

    Raises
    ------
    MeshError
        If the file is missing, empty, of an unknown kind, unreadable, has no faces or
        has non-finite coordinates. The message names the file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "tri.obj"
    >>> _ = p.write_text("v 0 0 0\\nv 1 0 0\\nv 0 1 0\\nv 1 0 0\\nf 1 2 3\\nf 2 4 3\\n")
    >>> m = load_mesh(p)
    >>> m.vertices.shape, m.faces.shape
    ((3, 3), (2, 3))
    """
    import trimesh

    p = Path(path)
    if not p.exists():
        raise MeshError(f"{p}: no such file")
    if p.is_dir():
        raise MeshError(f"{p}: is a folder, not a mesh file")
    kind = SUPPORTED_SUFFIXES.get(p.suffix.lower())
    if kind is None:
        known = ", ".join(sorted(SUPPORTED_SUFFIXES))
        raise MeshError(f"{p}: unknown mesh format {p.suffix!r}; use one of {known}")
    if p.stat().st_size == 0:
        raise MeshError(f"{p}: the file is empty")
    try:
        loaded = trimesh.load(p, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds; all mean "unreadable"
        raise MeshError(f"{p}: could not read it as {kind}: {exc}") from exc
    vertices = np.asarray(getattr(loaded, "vertices", np.empty((0, 3))), dtype=np.float64)
    faces = np.asarray(getattr(loaded, "faces", np.empty((0, 3))), dtype=np.int64)
    if faces.size == 0 or vertices.size == 0:
        raise MeshError(f"{p}: no triangles found in this {kind} file")
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise MeshError(
            f"{p}: {int(bad.sum())} vertices have non-finite (NaN or infinite) coordinates, "
            f"the first is vertex {first} {tuple(vertices[first])}; fix or remove them"
        )
    merged = trimesh.Trimesh(vertices, faces, process=False)
    merged.merge_vertices(merge_tex=True, merge_norm=True)
    return Mesh(np.asarray(merged.vertices), np.asarray(merged.faces), p)


@dataclass(frozen=True)
class MeshReport:
    """What :func:`check_mesh` found. Counts, and the first offender of each kind."""

    where: str
    n_vertices: int
    n_faces: int
    n_edges: int
    boundary_edges: int
    non_manifold_edges: int
    inconsistent_edges: int
    non_manifold_vertices: int
    unreferenced_vertices: int
    degenerate_faces: int
    non_finite_vertices: int
    components: int
    euler: int
    first_boundary_edge: tuple[int, int] | None = None
    first_non_manifold_edge: tuple[int, int] | None = None
    first_inconsistent_edge: tuple[int, int] | None = None
    first_non_manifold_vertex: int | None = None
    first_degenerate_face: int | None = None
    first_non_finite_vertex: int | None = None

    @property
    def is_closed(self) -> bool:
        """True when every edge has two faces."""
        return self.boundary_edges == 0

    @property
    def is_manifold(self) -> bool:
        """True when every edge has at most two faces, consistently oriented, and every
        vertex has a single fan of faces."""
        return (
            self.non_manifold_edges == 0
            and self.inconsistent_edges == 0
            and self.non_manifold_vertices == 0
        )

    @property
    def genus(self) -> int | None:
        """Genus of a closed, manifold mesh (``None`` otherwise)."""
        if not (self.is_closed and self.is_manifold and self.non_finite_vertices == 0):
            return None
        return (2 * self.components - self.euler) // 2

    def problems(self) -> list[str]:
        """One sentence per defect that stops Plumber, each with count, place and advice."""
        out: list[str] = []
        if self.non_finite_vertices:
            out.append(
                f"{self.non_finite_vertices} vertices have non-finite coordinates "
                f"(first: vertex {self.first_non_finite_vertex}); fix or remove them"
            )
        if self.boundary_edges:
            out.append(
                f"the mesh is open: {self.boundary_edges} boundary edges "
                f"(first: edge {self.first_boundary_edge}); close the holes "
                "(e.g. pymeshfix, or Blender's Fill Holes) or pass allow_defects=True "
                "(CLI: --allow-defects) for the degraded mode"
            )
        if self.non_manifold_edges:
            out.append(
                f"{self.non_manifold_edges} non-manifold edges shared by more than two faces "
                f"(first: edge {self.first_non_manifold_edge}); split or remove the extra faces"
            )
        if self.inconsistent_edges:
            out.append(
                f"{self.inconsistent_edges} edges whose two faces disagree in orientation "
                f"(first: edge {self.first_inconsistent_edge}); make the normals consistent "
                "(trimesh.repair.fix_winding)"
            )
        if self.non_manifold_vertices:
            out.append(
                f"{self.non_manifold_vertices} non-manifold vertices where separate fans of "
                f"faces meet (first: vertex {self.first_non_manifold_vertex}); split them"
            )
        return out

    def require_closed_manifold(self) -> None:
        """Raise :class:`MeshError` unless Plumber's input contract holds.

        Raises
        ------
        MeshError
            Listing every problem, e.g. ``"teapot.obj cannot be analysed: the mesh is open:
            160 boundary edges ..."``.
        """
        problems = self.problems()
        if problems:
            raise MeshError(f"{self.where} cannot be analysed: " + "; ".join(problems))


def check_mesh(mesh: Mesh, *, _core_analyzer: Any = None) -> MeshReport:
    """Count the defects of ``mesh`` that matter to Plumber.

    Parameters
    ----------
    mesh : Mesh
    _core_analyzer : handhold._core.Analyzer, optional
        Internal: the topology already built for ``mesh``, so it is not built twice.

    Returns
    -------
    MeshReport

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box()
    >>> r = check_mesh(Mesh(box.vertices, box.faces))
    >>> r.is_closed, r.is_manifold, r.components, r.genus
    (True, True, 1, 0)
    """
    from handhold import _core

    v, f = mesh.vertices, mesh.faces
    if f.size == 0:
        raise MeshError(f"{mesh.where}: the mesh has no faces")
    bad = ~np.isfinite(v).all(axis=1)
    n_bad = int(bad.sum())
    first_bad = int(np.flatnonzero(bad)[0]) if n_bad else None
    if n_bad:
        # Topology does not depend on coordinates: check it on a finite copy.
        v = np.where(np.isfinite(v), v, 0.0)
    if f.min() < 0 or f.max() >= len(v):
        i = int(np.flatnonzero((f < 0).any(axis=1) | (f >= len(v)).any(axis=1))[0])
        raise MeshError(
            f"{mesh.where}: face {i} refers to vertex indices {tuple(int(x) for x in f[i])} "
            f"but there are {len(v)} vertices"
        )
    try:
        core = _core_analyzer if _core_analyzer is not None and not n_bad else _core.Analyzer(v, f)
        raw = core.check()
    except ValueError as exc:
        raise MeshError(f"{mesh.where}: {exc}") from exc
    return MeshReport(
        where=mesh.where,
        non_finite_vertices=n_bad,
        first_non_finite_vertex=first_bad,
        **raw,
    )
