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

__all__ = [
    "IMPLAUSIBLE_SIZE_M",
    "SUPPORTED_SUFFIXES",
    "UNIT_SCALE_M",
    "UP_AXES",
    "Mesh",
    "MeshError",
    "MeshReport",
    "check_mesh",
    "load_mesh",
    "size_hint",
    "to_object_space",
]

#: Metres per mesh-file unit (the smart object schema's ``MeshUnit``).
UNIT_SCALE_M = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
#: Up axes a mesh file may have (the schema's ``UpAxis``). Loaded meshes are turned to
#: +Y up, glTF's convention and Handhold's.
UP_AXES = ("+Y", "+Z")
#: Bounding-box diagonals (m) outside which an object read as metres is probably in
#: another unit: under 5 mm (a mesh in metres modelled at 1/1000 scale) or over 20 m (a
#: mug in millimetres is 150 m across).
IMPLAUSIBLE_SIZE_M = (0.005, 20.0)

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
    unit : {'m', 'cm', 'mm', 'in'} or None
        The unit of the numbers in that file, as given to :func:`load_mesh`; None when
        none was given (the numbers were read as metres). ``vertices`` are in metres.
    up : {'+Y', '+Z'}
        The file's up axis; ``vertices`` are turned to +Y up.
    """

    vertices: npt.NDArray[np.float64]
    faces: npt.NDArray[np.int64]
    path: Path | None = None
    unit: str | None = None
    up: str = "+Y"

    def __post_init__(self) -> None:
        v = np.ascontiguousarray(self.vertices, dtype=np.float64)
        f = np.ascontiguousarray(self.faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3:
            raise MeshError(f"vertices must have shape (n, 3), got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3:
            raise MeshError(f"faces must have shape (m, 3), got {f.shape}")
        if self.unit is not None and self.unit not in UNIT_SCALE_M:
            raise MeshError(f"unknown unit {self.unit!r}; use one of {', '.join(UNIT_SCALE_M)}")
        if self.up not in UP_AXES:
            raise MeshError(f"unknown up axis {self.up!r}; use one of {', '.join(UP_AXES)}")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)

    def __repr__(self) -> str:
        where = f", path={str(self.path)!r}" if self.path is not None else ""
        unit = f", unit={self.unit!r}" if self.unit is not None else ""
        up = f", up={self.up!r}" if self.up != "+Y" else ""
        return (
            f"Mesh({len(self.vertices)} vertices, {len(self.faces)} faces, "
            f"diagonal {self.diagonal:.4g} m{where}{unit}{up})"
        )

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


def to_object_space(
    vertices: npt.ArrayLike, *, unit: str | None = None, up: str = "+Y"
) -> npt.NDArray[np.float64]:
    """Mesh-file coordinates to object space: metres, +Y up.

    A +Z-up file is turned by -90° about +X, ``(x, y, z) -> (x, z, -y)`` (as Blender's
    glTF export does); a rotation, so faces keep their orientation.

    Examples
    --------
    >>> to_object_space([[0, 0, 1000]], unit="mm", up="+Z")
    array([[0., 1., 0.]])
    """
    if unit is not None and unit not in UNIT_SCALE_M:
        raise MeshError(f"unknown unit {unit!r}; use one of {', '.join(UNIT_SCALE_M)}")
    if up not in UP_AXES:
        raise MeshError(f"unknown up axis {up!r}; use one of {', '.join(UP_AXES)}")
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3) * UNIT_SCALE_M[unit or "m"]
    if up == "+Z":
        v = np.stack([v[:, 0], v[:, 2], -v[:, 1]], axis=1)
    return np.ascontiguousarray(v) + 0.0  # no negative zeros


def size_hint(mesh: Mesh) -> str | None:
    """One line when a mesh read without a unit has a size no object has in metres.

    Examples
    --------
    >>> m = Mesh([[0, 0, 0], [150, 0, 0], [0, 90, 0]], [[0, 1, 2]], unit=None)
    >>> print(size_hint(m).split(";")[0])
    the mesh is 174.9 m across when its numbers are read as metres
    """
    if mesh.unit is not None:
        return None
    d = mesh.diagonal
    lo, hi = IMPLAUSIBLE_SIZE_M
    if d > hi:
        return (
            f"{mesh.where} is {d:.4g} m across when its numbers are read as metres; if it was "
            "modelled in millimetres, centimetres or inches, give the unit (--unit mm, cm or in)"
        )
    if 0 < d < lo:
        return (
            f"{mesh.where} is {d * 1e3:.3g} mm across when its numbers are read as metres; "
            "if that is not its real size, give its unit (--unit) or scale the file"
        )
    return None


def load_mesh(path: str | os.PathLike[str], *, unit: str | None = None, up: str = "+Y") -> Mesh:
    """Read a triangle mesh file, merge its duplicate vertices, and bring it to object
    space (metres, +Y up).

    Parameters
    ----------
    path : path-like
        An OBJ, PLY, STL, OFF, glTF or GLB file. A file with several meshes (a glTF
        scene) is flattened into one.
    unit : {'m', 'cm', 'mm', 'in'}, optional
        The unit of the file's numbers. When not given they are read as metres (and
        :func:`size_hint` says when that looks wrong).
    up : {'+Y', '+Z'}, default '+Y'
        The file's up axis.

    Returns
    -------
    Mesh
        ``vertices`` (n, 3) float64 in metres, +Y up, and ``faces`` (m, 3) int64,
        duplicates merged; ``unit`` and ``up`` record what was given.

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
    if unit is not None and unit not in UNIT_SCALE_M:
        raise MeshError(f"{p}: unknown unit {unit!r}; use one of {', '.join(UNIT_SCALE_M)}")
    if up not in UP_AXES:
        raise MeshError(f"{p}: unknown up axis {up!r}; use one of {', '.join(UP_AXES)}")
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
    v = to_object_space(np.asarray(merged.vertices), unit=unit, up=up)
    return Mesh(v, np.asarray(merged.faces), p, unit, up)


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
    inverted_components: int = 0
    first_inverted_face: int | None = None
    signed_volume: float | None = None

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

    @property
    def is_inverted(self) -> bool:
        """True when a closed component of the mesh is inside out (negative volume)."""
        return self.inverted_components > 0

    def warnings(self) -> list[str]:
        """One sentence per defect that does not stop Plumber but changes its result."""
        out: list[str] = []
        if self.inverted_components:
            out.append(
                f"{self.inverted_components} of {self.components} components are inside out "
                f"(negative volume; first: the one holding face {self.first_inverted_face}): "
                "`analyze` turns them right side out; to fix the file, flip their faces "
                "(trimesh.Trimesh.invert)"
            )
        if self.degenerate_faces:
            out.append(
                f"{self.degenerate_faces} degenerate faces of zero area "
                f"(first: face {self.first_degenerate_face}); Plumber skips them"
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
    inverted, first_inverted, volume = 0, None, None
    if raw["boundary_edges"] == 0 and raw["inconsistent_edges"] == 0 and not n_bad:
        comp, vol = component_volumes(v, f)
        volume = float(vol.sum())
        bad_comp = np.flatnonzero(vol < 0)
        inverted = len(bad_comp)
        if inverted:
            first_inverted = int(np.flatnonzero(np.isin(comp, bad_comp))[0])
    return MeshReport(
        where=mesh.where,
        non_finite_vertices=n_bad,
        first_non_finite_vertex=first_bad,
        inverted_components=inverted,
        first_inverted_face=first_inverted,
        signed_volume=volume,
        **raw,
    )


def component_volumes(
    vertices: npt.NDArray[np.float64], faces: npt.NDArray[np.int64]
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """The component of every face (faces sharing a vertex are connected) and each
    component's signed volume (negative when it is inside out).

    Returns
    -------
    face_component : (m,) int64
    volume : (c,) float64
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(vertices)
    rows = np.concatenate([faces[:, 0], faces[:, 1]])
    cols = np.concatenate([faces[:, 1], faces[:, 2]])
    graph = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    face_component = np.unique(label[faces[:, 0]], return_inverse=True)[1].astype(np.int64)
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    # Relative to the centre, so a far-off object loses no precision.
    centre = vertices[np.unique(faces)].mean(axis=0)
    tet = np.einsum("ij,ij->i", a - centre, np.cross(b - centre, c - centre)) / 6.0
    volume = np.asarray(np.bincount(face_component, weights=tet), dtype=np.float64)
    return face_component, volume
