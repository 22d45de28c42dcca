"""A small glTF 2.0 binary (GLB) builder with skins, on top of ``pygltflib``.

:class:`GlbBuilder` collects triangle meshes (positions, normals, optional per-vertex
colours, optional ``JOINTS_0`` / ``WEIGHTS_0``), nodes (TRS transforms, a parent, a mesh,
a skin) and skins (joint nodes and inverse bind matrices) into one binary buffer, and
writes a file the Khronos glTF validator accepts without errors or warnings. It is the
writer of the skinned grasp hand (:func:`handhold.grasp_views.grasp_glb`) and of any later
skinned figure; :func:`handhold.render.export_glb` stays the writer of plain coloured
meshes and lines (through trimesh, which has no skins).

Why pygltflib: it is a maintained, typed, dependency-free model of the glTF 2.0 schema that
packs the GLB chunks; the layout (accessors, alignment, min / max) is ours, below.

Conventions: metres, +Y up, right-handed; quaternions ``x y z w``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from handhold._io import atomic_write_bytes
from handhold._typing import FloatArray

__all__ = ["GlbBuilder", "Material", "matrix_to_trs"]


_ARRAY_BUFFER: Final = 34962
_ELEMENT_ARRAY_BUFFER: Final = 34963
_FLOAT: Final = 5126
_UNSIGNED_BYTE: Final = 5121
_UNSIGNED_SHORT: Final = 5123
_UNSIGNED_INT: Final = 5125
_RIGID_TOLERANCE: Final = 1e-6


@dataclass(frozen=True)
class Material:
    """A PBR material: base colour (multiplied by ``COLOR_0`` when a mesh has one)."""

    name: str
    rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    metallic: float = 0.0
    roughness: float = 0.8
    double_sided: bool = False


def matrix_to_trs(matrix: npt.ArrayLike) -> tuple[list[float], list[float]]:
    """Translation and unit quaternion ``(x, y, z, w)`` of a rigid 4 x 4 transform.

    Raises
    ------
    ValueError
        If the matrix is not a finite rigid transform (rotation + translation).

    Examples
    --------
    >>> t, q = matrix_to_trs(np.eye(4))
    >>> t, q
    ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])
    """
    from scipy.spatial.transform import Rotation

    m = np.asarray(matrix, dtype=np.float64)
    r = m[:3, :3]
    if (
        m.shape != (4, 4)
        or not np.all(np.isfinite(m))
        or not np.allclose(r.T @ r, np.eye(3), atol=_RIGID_TOLERANCE)
        or np.linalg.det(r) <= 0.0
    ):
        raise ValueError("a node transform must be a finite rigid 4x4 matrix")
    q = Rotation.from_matrix(r).as_quat()
    q = q / np.linalg.norm(q)
    return [float(x) for x in m[:3, 3]], [float(x) for x in q]


@dataclass
class _Node:
    name: str
    matrix: FloatArray | None
    mesh: int | None
    skin: int | None
    children: list[int] = field(default_factory=list)


class GlbBuilder:
    """Collects meshes, nodes and skins; :meth:`write` makes the GLB.

    Examples
    --------
    >>> b = GlbBuilder()
    >>> tri = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    >>> mesh = b.add_mesh("tri", tri, np.array([[0, 1, 2]]), Material("grey"))
    >>> node = b.add_node("tri", mesh=mesh)
    >>> len(b.to_bytes()) > 0
    True
    """

    def __init__(self) -> None:
        self._blob = bytearray()
        self._views: list[dict[str, Any]] = []
        self._accessors: list[dict[str, Any]] = []
        self._meshes: list[dict[str, Any]] = []
        self._materials: list[Material] = []
        self._nodes: list[_Node] = []
        self._roots: list[int] = []
        self._skins: list[dict[str, Any]] = []

    # ----------------------------------------------------------------- buffers

    def _view(self, data: bytes, target: int | None, stride: int | None = None) -> int:
        while len(self._blob) % 4:
            self._blob.append(0)
        view: dict[str, Any] = {"byteOffset": len(self._blob), "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        if stride is not None:
            view["byteStride"] = stride
        self._blob.extend(data)
        self._views.append(view)
        return len(self._views) - 1

    def _accessor(
        self,
        array: npt.NDArray[Any],
        kind: str,
        component: int,
        *,
        target: int | None,
        normalized: bool = False,
        bounds: bool = False,
    ) -> int:
        data = np.ascontiguousarray(array)
        n_comp = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[kind]
        # Vertex attributes need a stride that is a multiple of 4 bytes (glTF 3.6.2.4).
        stride = data.itemsize * n_comp if target == _ARRAY_BUFFER else None
        acc: dict[str, Any] = {
            "bufferView": self._view(data.tobytes(), target, stride),
            "componentType": component,
            "count": int(data.shape[0]) if kind != "SCALAR" else int(data.size),
            "type": kind,
        }
        if normalized:
            acc["normalized"] = True
        if bounds:
            acc["min"] = [float(x) for x in data.reshape(len(data), -1).min(axis=0)]
            acc["max"] = [float(x) for x in data.reshape(len(data), -1).max(axis=0)]
        self._accessors.append(acc)
        return len(self._accessors) - 1

    # ----------------------------------------------------------------- content

    def add_mesh(
        self,
        name: str,
        positions: npt.ArrayLike,
        triangles: npt.ArrayLike,
        material: Material,
        *,
        normals: npt.ArrayLike | None = None,
        colors_rgb: npt.ArrayLike | None = None,
        joints: npt.ArrayLike | None = None,
        weights: npt.ArrayLike | None = None,
    ) -> int:
        """Add a one-primitive triangle mesh; returns its index.

        Parameters
        ----------
        positions : (n, 3) float
        triangles : (m, 3) int, counter-clockwise seen from outside
        material : Material
        normals : (n, 3) float, optional
            Unit vertex normals; computed from the faces (area-weighted) when None.
        colors_rgb : (n, 3) float in [0, 1], optional
            ``COLOR_0`` (stored as normalised bytes with alpha 1).
        joints : (n, 4) int, optional
            ``JOINTS_0``: indices into the skin's joint list (with ``weights``).
        weights : (n, 4) float, optional
            ``WEIGHTS_0``: non-negative, summing to 1 per vertex.

        Raises
        ------
        ValueError
            If a shape is wrong, an index is out of range, or weights do not sum to 1.
        """
        pos = np.asarray(positions, dtype=np.float32)
        tri = np.asarray(triangles, dtype=np.int64)
        if pos.ndim != 2 or pos.shape[1] != 3 or not np.all(np.isfinite(pos)):
            raise ValueError(f"{name}: positions must be finite (n, 3), got {pos.shape}")
        if tri.ndim != 2 or tri.shape[1] != 3 or tri.size == 0:
            raise ValueError(f"{name}: triangles must be (m, 3) with m >= 1, got {tri.shape}")
        if tri.min() < 0 or tri.max() >= len(pos):
            raise ValueError(f"{name}: triangle indices must be in [0, {len(pos)})")
        nrm = _vertex_normals(pos, tri) if normals is None else np.asarray(normals, np.float32)
        nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
        attrs: dict[str, int] = {
            "POSITION": self._accessor(pos, "VEC3", _FLOAT, target=_ARRAY_BUFFER, bounds=True),
            "NORMAL": self._accessor(nrm.astype(np.float32), "VEC3", _FLOAT, target=_ARRAY_BUFFER),
        }
        if colors_rgb is not None:
            rgb = np.asarray(colors_rgb, dtype=np.float64)
            rgba = np.full((len(pos), 4), 255, dtype=np.uint8)
            rgba[:, :3] = np.clip(np.rint(rgb * 255.0), 0, 255)
            attrs["COLOR_0"] = self._accessor(
                rgba, "VEC4", _UNSIGNED_BYTE, target=_ARRAY_BUFFER, normalized=True
            )
        if (joints is None) != (weights is None):
            raise ValueError(f"{name}: give both joints and weights, or neither")
        if joints is not None and weights is not None:
            j = np.asarray(joints, dtype=np.int64)
            w = np.asarray(weights, dtype=np.float64)
            if j.shape != (len(pos), 4) or w.shape != (len(pos), 4):
                raise ValueError(f"{name}: joints and weights must be ({len(pos)}, 4)")
            if np.any(w < 0.0) or not np.allclose(w.sum(axis=1), 1.0, atol=1e-6):
                raise ValueError(f"{name}: weights must be non-negative and sum to 1")
            # Unused influences: weight 0 on joint 0 (the validator accepts repeats there).
            j = np.where(w > 0.0, j, 0)
            w32 = w.astype(np.float32)
            w32[:, 0] += np.float32(1.0) - w32.sum(axis=1)  # exact float32 sums of 1
            ctype, jtype = (
                (_UNSIGNED_BYTE, np.uint8) if j.max() < 256 else (_UNSIGNED_SHORT, np.uint16)
            )
            attrs["JOINTS_0"] = self._accessor(j.astype(jtype), "VEC4", ctype, target=_ARRAY_BUFFER)
            attrs["WEIGHTS_0"] = self._accessor(w32, "VEC4", _FLOAT, target=_ARRAY_BUFFER)
        index_type = (
            (_UNSIGNED_SHORT, np.uint16) if len(pos) < 65535 else (_UNSIGNED_INT, np.uint32)
        )
        indices = self._accessor(
            tri.astype(index_type[1]).ravel(), "SCALAR", index_type[0], target=_ELEMENT_ARRAY_BUFFER
        )
        if material not in self._materials:
            self._materials.append(material)
        self._meshes.append(
            {
                "name": name,
                "primitives": [
                    {
                        "attributes": attrs,
                        "indices": indices,
                        "material": self._materials.index(material),
                        "mode": 4,
                    }
                ],
            }
        )
        return len(self._meshes) - 1

    def add_node(
        self,
        name: str,
        *,
        matrix: npt.ArrayLike | None = None,
        parent: int | None = None,
        mesh: int | None = None,
        skin: int | None = None,
    ) -> int:
        """Add a node (a root unless ``parent``); ``matrix`` is its rigid local transform,
        written as translation + rotation. Returns its index."""
        m = None if matrix is None else np.asarray(matrix, dtype=np.float64)
        if m is not None:
            matrix_to_trs(m)  # validates
        self._nodes.append(_Node(name, m, mesh, skin))
        index = len(self._nodes) - 1
        if parent is None:
            self._roots.append(index)
        else:
            self._nodes[parent].children.append(index)
        return index

    def add_skin(self, name: str, joints: list[int], inverse_bind_matrices: npt.ArrayLike) -> int:
        """Add a skin over the joint nodes ``joints`` (the first is the skeleton root);
        ``inverse_bind_matrices`` is (len(joints), 4, 4), row-major. Returns its index."""
        ibm = np.asarray(inverse_bind_matrices, dtype=np.float64)
        if ibm.shape != (len(joints), 4, 4):
            raise ValueError(f"{name}: inverse bind matrices must be ({len(joints)}, 4, 4)")
        # glTF stores matrices column-major: the transpose's rows are the columns.
        cols = np.ascontiguousarray(np.transpose(ibm, (0, 2, 1)), dtype=np.float32)
        acc = self._accessor(cols.reshape(len(joints), 16), "MAT4", _FLOAT, target=None)
        self._skins.append(
            {
                "name": name,
                "joints": list(joints),
                "skeleton": joints[0],
                "inverseBindMatrices": acc,
            }
        )
        return len(self._skins) - 1

    # ----------------------------------------------------------------- output

    def to_bytes(self) -> bytes:
        """The GLB file's bytes."""
        import pygltflib as g

        nodes = []
        for n in self._nodes:
            node = g.Node(name=n.name, children=list(n.children))
            if n.matrix is not None:
                t, q = matrix_to_trs(n.matrix)
                if any(abs(x) > 0.0 for x in t):
                    node.translation = t
                if q != [0.0, 0.0, 0.0, 1.0]:
                    node.rotation = q
            node.mesh, node.skin = n.mesh, n.skin
            nodes.append(node)
        doc = g.GLTF2(
            asset=g.Asset(version="2.0", generator="handhold"),
            scene=0,
            scenes=[g.Scene(name="scene", nodes=list(self._roots))],
            nodes=nodes,
            meshes=[
                g.Mesh(
                    name=m["name"],
                    primitives=[
                        g.Primitive(
                            attributes=g.Attributes(**p["attributes"]),
                            indices=p["indices"],
                            material=p["material"],
                            mode=p["mode"],
                        )
                        for p in m["primitives"]
                    ],
                )
                for m in self._meshes
            ],
            materials=[
                g.Material(
                    name=m.name,
                    pbrMetallicRoughness=g.PbrMetallicRoughness(
                        baseColorFactor=list(m.rgba),
                        metallicFactor=m.metallic,
                        roughnessFactor=m.roughness,
                    ),
                    doubleSided=m.double_sided,
                )
                for m in self._materials
            ],
            skins=[g.Skin(**s) for s in self._skins],
            accessors=[g.Accessor(**a) for a in self._accessors],
            bufferViews=[g.BufferView(buffer=0, **v) for v in self._views],
            buffers=[g.Buffer(byteLength=len(self._blob))],
        )
        doc.set_binary_blob(bytes(self._blob))
        out: bytes = b"".join(doc.save_to_bytes())
        return out

    def write(self, path: str | os.PathLike[str]) -> Path:
        """Write the GLB atomically; returns the path."""
        written: Path = atomic_write_bytes(path, self.to_bytes())
        return written


def _vertex_normals(pos: npt.NDArray[np.float32], tri: npt.NDArray[np.int64]) -> FloatArray:
    p = pos.astype(np.float64)
    fn = np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]])
    vn = np.zeros_like(p)
    for k in range(3):
        np.add.at(vn, tri[:, k], fn)
    bad = np.linalg.norm(vn, axis=1) < 1e-20
    vn[bad] = (0.0, 0.0, 1.0)
    return vn
