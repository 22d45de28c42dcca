"""The whole object's signed distance, for keeping a hand out of it and checking a grasp.

:class:`ObjectSdf` is the object's signed distance field on a regular grid (positive
outside), built in the Rust core (``crates/handhold-core/src/sdf.rs``): exact distances
near the surface, a distance transform beyond, the sign from winding numbers, and a node
budget so that no input can exhaust memory (a grid too fine is coarsened, with a note).
The grasp search (:func:`handhold.grasp.grasp`) takes it as its ``obstacle``.
:func:`measure_against_mesh` checks a grasp against the real mesh with exact distances
(``crates/handhold-core/src/bvh.rs``) rather than the grid. Both are re-exported by
:mod:`handhold.grasp`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from handhold._progress import run_with_progress
from handhold._typing import FloatArray

if TYPE_CHECKING:
    from handhold.grasp import GraspResult
    from handhold.hand import HandModel

__all__ = [
    "SDF_MARGIN_M",
    "SDF_MAX_NODES",
    "SDF_PITCH_BOUNDS_M",
    "SDF_PITCH_FRACTION",
    "MeshQuality",
    "ObjectSdf",
    "measure_against_mesh",
]


#: Default signed-distance grid resolution: this fraction of the object's bounding-box
#: diagonal, within [0.5 mm, 3 mm]. The search lets a capsule sink into the object by at
#: most the touch tolerance plus one pitch, so a finer grid is a tighter guarantee.
SDF_PITCH_FRACTION = 1.0 / 250
SDF_PITCH_BOUNDS_M = (0.0005, 0.003)
#: Space added around the object (m), so every capsule of a hand touching it (the
#: thickest, the thenar, is about 2 cm in radius) has its axis inside the grid.
SDF_MARGIN_M = 0.03
#: Most grid nodes a field may hold: 32 Mi nodes are 128 MB of float32, and building
#: them needs twice that, so a field stays well under 500 MB for any input. A finer grid
#: is coarsened to fit, with a note.
SDF_MAX_NODES = 32 * 1024 * 1024


def _finite_points(points: npt.ArrayLike, what: str) -> FloatArray:
    """(n, 3) float64 points, or a ValueError naming the first non-finite one."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.size % 3:
        raise ValueError(f"{what}: points must have shape (n, 3), got {pts.shape}")
    pts = pts.reshape(-1, 3)
    bad = ~np.isfinite(pts).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{what}: point {i} {tuple(float(x) for x in pts[i])} is not finite "
            f"({int(bad.sum())} of {len(pts)} points are NaN or infinite)"
        )
    return pts


def _mesh_arrays(
    vertices: npt.ArrayLike, faces: npt.ArrayLike, what: str
) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if f.dtype.kind not in "iu":
        raise ValueError(f"{what}: faces must be integer vertex indices, got {f.dtype}")
    f = np.ascontiguousarray(f, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(
            f"{what}: vertices and faces must have shapes (n, 3) and (m, 3), got "
            f"{v.shape} and {f.shape}"
        )
    return v, f


def _volume_centre(v: FloatArray, f: npt.NDArray[np.int64]) -> FloatArray:
    """Centre of mass of the solid (signed tetrahedra from the origin), or of the
    vertices when the surface encloses no volume."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    vol = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    total = float(vol.sum())
    if not math.isfinite(total) or abs(total) <= 1e-15 * max(1.0, float(np.ptp(v)) ** 3):
        return np.asarray(v[np.unique(f)].mean(axis=0), dtype=np.float64)
    return np.asarray(((a + b + c) / 4.0 * vol[:, None]).sum(axis=0) / total, dtype=np.float64)


class ObjectSdf:
    """The whole object's signed distance field (positive outside), for keeping the hand
    out of every part of the object, not only the grasp region.

    Parameters
    ----------
    origin : (3,) float64
        Position of node (0, 0, 0).
    pitch_m : float
        Node spacing.
    values : (nx, ny, nz) float32
        Signed distance at the nodes, ``values[i, j, k]`` at ``origin + pitch * (i, j, k)``.
    centre : (3,) float64, optional
        The object's centre of mass (the grasp search turns the palm towards it).

    Attributes
    ----------
    note : str or None
        Set when :meth:`from_mesh` had to coarsen the grid to its node budget.
    """

    def __init__(
        self,
        origin: npt.ArrayLike,
        pitch_m: float,
        values: npt.ArrayLike,
        centre: npt.ArrayLike | None = None,
    ) -> None:
        from handhold import _core

        vals = np.asarray(values, dtype=np.float32)
        if vals.ndim != 3 or min(vals.shape) < 2:
            raise ValueError(
                f"an object field needs (nx, ny, nz) values, each >= 2; got {vals.shape}"
            )
        o = [float(x) for x in np.asarray(origin, dtype=np.float64).reshape(3)]
        self._init(_core.Sdf(o, float(pitch_m), vals), centre, None)
        self._values: npt.NDArray[np.float32] | None = vals

    def _init(self, handle: Any, centre: npt.ArrayLike | None, note: str | None) -> None:
        self._handle = handle
        self.centre = None if centre is None else np.asarray(centre, dtype=np.float64)
        self.note = note
        self._values = None

    @property
    def origin(self) -> FloatArray:
        """(3,) float64: position of node (0, 0, 0)."""
        return np.asarray(self._handle.origin, dtype=np.float64)

    @property
    def pitch_m(self) -> float:
        """Node spacing (m)."""
        return float(self._handle.pitch)

    @property
    def shape(self) -> tuple[int, int, int]:
        """(nx, ny, nz): nodes per axis."""
        nx, ny, nz = self._handle.dims
        return int(nx), int(ny), int(nz)

    @property
    def values(self) -> npt.NDArray[np.float32]:
        """(nx, ny, nz) float32: the node values (copied out of the core on first use)."""
        if self._values is None:
            nx, ny, nz = self.shape
            flat = np.asarray(self._handle.values_flat(), dtype=np.float32)
            self._values = flat.reshape(nz, ny, nx).transpose(2, 1, 0)
        return self._values

    def __repr__(self) -> str:
        o = ", ".join(f"{x:.4g}" for x in self.origin)
        return f"ObjectSdf(shape={self.shape}, pitch_m={self.pitch_m:.4g}, origin=({o}))"

    def sample(self, points: npt.ArrayLike) -> FloatArray:
        """The field at points (n, 3); outside the grid a lower bound of the distance.

        Raises
        ------
        ValueError
            For a point with a NaN or infinite coordinate (naming the first).
        """
        pts = _finite_points(points, "ObjectSdf.sample")
        return np.asarray(self._handle.sample(pts), dtype=np.float64)

    @classmethod
    def from_mesh(
        cls,
        vertices: npt.ArrayLike,
        faces: npt.ArrayLike,
        *,
        pitch_m: float | None = None,
        margin_m: float = SDF_MARGIN_M,
        max_nodes: int = SDF_MAX_NODES,
        progress: bool = False,
    ) -> ObjectSdf:
        """The field of a closed mesh, built in the Rust core.

        Exact within two pitches of the surface; beyond, a lower bound at most
        ``√3 · pitch`` below the true distance (the object never looks farther than it is).

        Parameters
        ----------
        vertices : (n, 3) float64
        faces : (m, 3) int
        pitch_m : float, optional
            Node spacing; by default :data:`SDF_PITCH_FRACTION` of the diagonal within
            :data:`SDF_PITCH_BOUNDS_M`.
        margin_m : float, default :data:`SDF_MARGIN_M`
        max_nodes : int, default :data:`SDF_MAX_NODES`
            A grid that would need more nodes is coarsened to fit; :attr:`note` says so
            and a :class:`UserWarning` is issued.
        progress : bool, default False
            Show the seconds on stderr when the build takes over a second (a mesh of a few
            million faces).

        Raises
        ------
        ValueError
            For a non-positive or non-finite pitch, a face index out of range, or a
            non-finite vertex.

        Examples
        --------
        >>> import trimesh
        >>> s = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
        >>> sdf = ObjectSdf.from_mesh(s.vertices, s.faces, pitch_m=0.002)
        >>> [round(float(x), 4) for x in sdf.sample([[0.048, 0, 0], [0.052, 0, 0]])]
        [-0.002, 0.002]
        >>> bool(0.03 - 2 * 0.002 * 3**0.5 <= sdf.sample([[0.08, 0, 0]])[0] <= 0.03)  # lower bound
        True
        """
        from handhold import _core

        v, f = _mesh_arrays(vertices, faces, "ObjectSdf.from_mesh")
        if pitch_m is not None and not (
            isinstance(pitch_m, int | float) and math.isfinite(pitch_m) and pitch_m > 0
        ):
            raise ValueError(
                f"ObjectSdf.from_mesh: pitch_m must be a positive number of metres, got {pitch_m!r}"
            )
        if not (math.isfinite(margin_m) and margin_m >= 0):
            raise ValueError(f"ObjectSdf.from_mesh: margin_m must be >= 0, got {margin_m!r}")
        used = v[np.unique(f[(f >= 0).all(axis=1) & (f < len(v)).all(axis=1)])]
        with np.errstate(over="ignore", invalid="ignore"):
            ext = np.ptp(used, axis=0) if len(used) else np.zeros(3)
            # Scaled so that huge coordinates do not overflow.
            top = float(np.max(ext))
            diag = top * float(np.linalg.norm(ext / top)) if top > 0 else 0.0
        pitch = (
            float(pitch_m)
            if pitch_m is not None
            else float(np.clip(diag * SDF_PITCH_FRACTION, *SDF_PITCH_BOUNDS_M))
        )
        try:
            handle = run_with_progress(
                lambda: _core.Sdf.from_mesh(v, f, pitch, float(margin_m), int(max_nodes)),
                f"object field of {len(f):,} faces",
                enabled=progress,
            )
        except ValueError as exc:
            raise ValueError(f"ObjectSdf.from_mesh: {exc}") from None
        note = None
        if handle.pitch > pitch * (1 + 1e-9):
            note = (
                f"the object field's grid was coarsened from {pitch * 1e3:.3g} mm to "
                f"{handle.pitch * 1e3:.3g} mm to stay within {max_nodes:,} nodes (the object is "
                f"{diag:.4g} m across); if that size is wrong, give the mesh's unit"
            )
            warnings.warn(note, UserWarning, stacklevel=2)
        out = cls.__new__(cls)
        with np.errstate(over="ignore", invalid="ignore"):
            centre = _volume_centre(v, f)
        out._init(handle, centre, note)
        return out

    def _core(self) -> dict[str, Any]:
        return {
            "origin": [float(x) for x in self.origin],
            "pitch": float(self.pitch_m),
            "values": self.values,
        }


@dataclass(frozen=True)
class MeshQuality:
    """A grasp checked against the object's real mesh.

    Attributes
    ----------
    deepest_m : float
        Deepest point of the hand inside the mesh (0 when nothing is inside).
    deepest_segment : str or None
    touching : tuple of str
        Digits with a segment within the touch tolerance of the mesh surface.
    within_limits : bool
    """

    deepest_m: float
    deepest_segment: str | None
    touching: tuple[str, ...]
    within_limits: bool


#: Points sampled on each capsule surface for the inside test: rings along the axis times
#: points around; 12 x 16 spaces samples at most a few mm apart on a finger segment.
_RINGS, _AROUND = 12, 16


def _capsule_surface(a: FloatArray, b: FloatArray, r: float) -> FloatArray:
    axis = b - a
    length = float(np.linalg.norm(axis))
    u = axis / length if length > 0 else np.array([1.0, 0.0, 0.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    v = np.cross(u, helper)
    v /= np.linalg.norm(v)
    w = np.cross(u, v)
    t = np.linspace(0.0, 1.0, _RINGS)[:, None, None]
    ang = np.linspace(0, 2 * np.pi, _AROUND, endpoint=False)[None, :, None]
    ring = r * (np.cos(ang) * v + np.sin(ang) * w)
    pts = (a + t * axis + ring).reshape(-1, 3)
    caps = np.vstack([a - r * u, b + r * u])
    return np.vstack([pts, caps])


def measure_against_mesh(
    result: GraspResult,
    hand: HandModel,
    vertices: npt.ArrayLike,
    faces: npt.ArrayLike,
    *,
    tolerance_m: float | None = None,
) -> MeshQuality:
    """Check a grasp against the real mesh: the deepest point of any capsule inside it
    (sampled capsule surfaces, exact signed distances), which digits touch the surface
    within the tolerance (along each capsule's axis), and the joint limits.

    Raises
    ------
    ValueError
        For a face index out of range or a non-finite vertex, naming the face or vertex.
    """
    from handhold import _core
    from handhold.grasp import DEFAULT_TOUCH_TOLERANCE_M, hand_capsules
    from handhold.hand import DIGITS

    v, f = _mesh_arrays(vertices, faces, "measure_against_mesh")
    tol = tolerance_m if tolerance_m is not None else DEFAULT_TOUCH_TOLERANCE_M
    capsules = hand_capsules(result)
    blocks: list[FloatArray] = []
    for _, a, b, r in capsules:
        blocks.append(_capsule_surface(a, b, r))
        blocks.append(a + np.linspace(0, 1, _RINGS)[:, None] * (b - a))
    try:
        sd, _ = _core.signed_distance(v, f, _finite_points(np.vstack(blocks), "hand capsules"))
    except ValueError as exc:
        raise ValueError(f"measure_against_mesh: {exc}") from None
    signed = np.asarray(sd, dtype=np.float64)
    deepest, where = 0.0, None
    touching: set[str] = set()
    at = 0
    for (name, _, _, r), surface, axis in zip(capsules, blocks[::2], blocks[1::2], strict=True):
        depth = float(-signed[at : at + len(surface)].min())
        at += len(surface)
        if depth > deepest:
            deepest, where = depth, name
        clearance = signed[at : at + len(axis)] - r
        at += len(axis)
        if not name.startswith("palm") and clearance.min() <= tol:
            touching.add(name.split(".")[0])
    return MeshQuality(
        deepest_m=deepest,
        deepest_segment=where,
        touching=tuple(d for d in DIGITS if d in touching),
        within_limits=result.posture.within_limits(hand, tolerance=1e-9),
    )
