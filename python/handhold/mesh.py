"""Mesh input and validation: read any common mesh format, and say whether Plumber can run.

:func:`load_mesh` reads OBJ, PLY, STL, OFF and glTF/GLB through trimesh, merges duplicate
vertices and returns a :class:`Mesh`. :func:`check_mesh` counts what Plumber cares about
(boundary edges, non-manifold edges and vertices, components, degenerate faces, non-finite
coordinates) and :meth:`MeshReport.require_closed_manifold` turns a failed check into a
:class:`MeshError` that names the problem, its count, where it is and what to do.
"""

from __future__ import annotations

import contextlib
import logging
import os
import stat
import struct
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from handhold._io import size_text

__all__ = [
    "IMPLAUSIBLE_SIZE_M",
    "MAX_ABS_COORDINATE",
    "MAX_MESH_BYTES",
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


def load_mesh(
    path: str | os.PathLike[str],
    *,
    unit: str | None = None,
    up: str = "+Y",
    max_bytes: int | None = None,
) -> Mesh:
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
    max_bytes : int, optional
        Refuse a larger file without reading it; default :data:`MAX_MESH_BYTES` (or the
        environment variable ``HANDHOLD_MAX_MESH_BYTES``).

    Returns
    -------
    Mesh
        ``vertices`` (n, 3) float64 in metres, +Y up, and ``faces`` (m, 3) int64,
        duplicates merged; ``unit`` and ``up`` record what was given.

    Raises
    ------
    MeshError
        If the file is missing, not a regular file, empty, over ``max_bytes``, of an
        unknown kind, of another
        kind than its name says, unreadable, has no faces, a face index out of range,
        non-finite coordinates or coordinates beyond :data:`MAX_ABS_COORDINATE`. The
        message names the file and the format and says what is wrong.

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
    kind = _file_kind(p, _mesh_byte_limit(max_bytes))
    if unit is not None and unit not in UNIT_SCALE_M:
        raise MeshError(f"{p}: unknown unit {unit!r}; use one of {', '.join(UNIT_SCALE_M)}")
    if up not in UP_AXES:
        raise MeshError(f"{p}: unknown up axis {up!r}; use one of {', '.join(UP_AXES)}")
    plain = _plain_off(p) if kind == "OFF" else None
    try:
        with _quiet_trimesh() as notes:
            try:
                if plain is not None:
                    vertices, faces = plain
                else:
                    loaded = trimesh.load(p, force="mesh", process=False)
                    vertices = np.asarray(
                        getattr(loaded, "vertices", np.empty((0, 3))), dtype=np.float64
                    )
                    faces = np.asarray(getattr(loaded, "faces", np.empty((0, 3))))
            except MeshError:
                raise
            except Exception as exc:  # trimesh raises many kinds; all mean "unreadable"
                raise MeshError(
                    f"{p}: could not read it as {kind}: {_reason(exc, kind, notes)}"
                ) from exc
    except RecursionError:
        raise MeshError(f"{p}: could not read it as {kind}: it is nested too deeply") from None
    if faces.size == 0 or vertices.size == 0:
        raise MeshError(f"{p}: no triangles found in this {kind} file")
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise MeshError(
            f"{p}: could not read it as {kind}: its vertices have shape {vertices.shape} and "
            f"its faces {faces.shape}; expected three coordinates x y z per vertex and three "
            "vertex indices per face"
        )
    if not np.issubdtype(faces.dtype, np.integer):
        raise MeshError(f"{p}: could not read it as {kind}: its face indices are not integers")
    faces = faces.astype(np.int64)
    _check_indices(p, kind, len(vertices), faces)
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise MeshError(
            f"{p}: {int(bad.sum())} vertices have non-finite (NaN or infinite) coordinates, "
            f"the first is vertex {first} {tuple(float(x) for x in vertices[first])}; fix or "
            "remove them"
        )
    far = _out_of_range(vertices)
    if far.any():
        first = int(np.flatnonzero(far)[0])
        raise MeshError(
            f"{p}: {int(far.sum())} vertices have coordinates out of range (beyond "
            f"±{MAX_ABS_COORDINATE:g}), the first is vertex {first} "
            f"{tuple(float(x) for x in vertices[first])}; "
            "the file is corrupt or in a wrong unit: fix those vertices or rescale the mesh"
        )
    # trimesh's merge_vertices (coordinates equal to tol.merge), in the core without
    # its sort: the same vertices kept, in the same order (tests/unit/test_part_kernels.py).
    from handhold import _core

    digits = trimesh.util.decimal_to_digits(trimesh.tol.merge)
    keep, faces = _core.merge_vertices(
        np.ascontiguousarray(vertices, dtype=np.float64), faces, digits
    )
    v = to_object_space(np.asarray(vertices, dtype=np.float64)[keep], unit=unit, up=up)
    return Mesh(v, faces, p, unit, up)


def _plain_off(p: Path) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]] | None:
    """The vertices and faces of a plain OFF file (the header ``OFF``, the counts, three
    coordinates per vertex, triangles ``3 a b c``, nothing else: no comments, colours or
    polygons), its numbers parsed in the core; None for anything else, which trimesh then
    reads (slower, in Python, with the same numbers: both round every decimal correctly)."""
    data = p.read_bytes()
    if b"#" in data or not data.lstrip().startswith(b"OFF"):
        return None
    head, _, rest = data.lstrip()[3:].partition(b"\n")
    if head.strip():
        return None  # counts on the header line: leave it to trimesh
    try:
        text = rest.decode("ascii")
    except UnicodeDecodeError:
        return None
    first, _, body = text.lstrip().partition("\n")
    counts = first.split()
    if len(counts) != 3 or not all(c.isdigit() for c in counts):
        return None
    nv, nf = int(counts[0]), int(counts[1])
    from handhold import _core

    nums = _core.parse_floats(body)  # numpy's fromstring's numbers, a few times faster
    if nums is None:
        return None
    if nv == 0 or nf == 0 or len(nums) != 3 * nv + 4 * nf:
        return None
    tri = nums[3 * nv :].reshape(nf, 4)
    idx = tri[:, 1:]
    integral = np.all(idx == np.round(idx)) and np.all(np.abs(idx) < 2**52)
    if not (np.all(tri[:, 0] == 3) and integral):
        return None
    if idx.min() < 0 or idx.max() >= nv:
        return None  # trimesh says which index is wrong
    return nums[: 3 * nv].reshape(nv, 3).copy(), idx.astype(np.int64)


#: Largest absolute vertex coordinate accepted (mesh units). Near 1e154 squared distances
#: overflow (the diagonal of 1e300 is infinite), and beyond 9e10 trimesh's vertex merging
#: (coordinates times 1e8 as int64) wraps round and merges the wrong vertices; 1e10 still
#: holds a 10,000 km object in millimetres, so only a corrupt file or a unit mistake hits it.
MAX_ABS_COORDINATE = 1e10


def _out_of_range(vertices: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
    """(n,) bool: finite vertices with a coordinate beyond :data:`MAX_ABS_COORDINATE`."""
    with np.errstate(invalid="ignore"):
        far = np.isfinite(vertices).all(axis=1) & (np.abs(vertices) > MAX_ABS_COORDINATE).any(1)
    return np.asarray(far, dtype=np.bool_)


def coordinates_in_range(vertices: npt.NDArray[np.float64]) -> bool:
    """True when every coordinate is finite and within :data:`MAX_ABS_COORDINATE`."""
    with np.errstate(invalid="ignore"):
        return bool(np.isfinite(vertices).all() and (np.abs(vertices) <= MAX_ABS_COORDINATE).all())


#: Largest mesh file read, in bytes: 512 MiB is a binary STL of 11 million triangles or an
#: OBJ of about 5 million, beyond what Plumber analyses in minutes; trimesh holds several
#: times the file's size in memory while reading. ``load_mesh(max_bytes=...)`` (or the
#: environment variable ``HANDHOLD_MAX_MESH_BYTES`` for the CLI) raises it.
MAX_MESH_BYTES = 512 * 2**20


def _mesh_byte_limit(max_bytes: int | None) -> int:
    if max_bytes is not None:
        return max_bytes
    env = os.environ.get("HANDHOLD_MAX_MESH_BYTES")
    if env is None:
        return MAX_MESH_BYTES
    try:
        return int(env)
    except ValueError:
        raise MeshError(f"HANDHOLD_MAX_MESH_BYTES={env!r} is not a whole number of bytes") from None


def _file_kind(p: Path, max_bytes: int = MAX_MESH_BYTES) -> str:
    """The format name of ``p`` from its suffix, after checking that it is a regular,
    non-empty file, not over ``max_bytes``, whose first bytes do not say it is another
    format."""
    try:
        st = p.stat()
    except FileNotFoundError:
        raise MeshError(f"{p}: no such file") from None
    except OSError as exc:
        raise MeshError(f"{p}: cannot read it: {exc.strerror}") from None
    if stat.S_ISDIR(st.st_mode):
        raise MeshError(f"{p}: is a folder, not a mesh file")
    kind = SUPPORTED_SUFFIXES.get(p.suffix.lower())
    if kind is None:
        known = ", ".join(sorted(SUPPORTED_SUFFIXES))
        raise MeshError(f"{p}: unknown mesh format {p.suffix!r}; use one of {known}")
    if not stat.S_ISREG(st.st_mode):
        # Opening a FIFO or a device would block or read forever.
        raise MeshError(f"{p}: is not a regular file (a pipe, device or socket); expected a "
                        f"{kind} file")  # fmt: skip
    if st.st_size == 0:
        raise MeshError(f"{p}: the file is empty")
    if st.st_size > max_bytes:
        raise MeshError(
            f"{p}: the file is {size_text(st.st_size)}, over the {size_text(max_bytes)} limit "
            "for a mesh file; it is not read (if you trust it, pass a larger max_bytes to "
            "load_mesh, or set HANDHOLD_MAX_MESH_BYTES for the command line)"
        )
    try:
        with p.open("rb") as handle:
            head = handle.read(_HEAD_BYTES)
    except OSError as exc:
        raise MeshError(f"{p}: cannot read it: {exc.strerror}") from None
    _check_head(p, kind, head, st.st_size)
    return kind


#: Bytes read to recognise a format by its first bytes.
_HEAD_BYTES = 512
#: What a file that starts with these bytes is (only the unambiguous signatures).
_SIGNATURES = (
    (b"glTF", "GLB"),
    (b"ply\n", "PLY"),
    (b"ply\r\n", "PLY"),
    (b"OFF", "OFF"),
    (b"\x89PNG", "a PNG picture"),
    (b"PK\x03\x04", "a ZIP archive"),
    (b"\x1f\x8b", "a gzip archive"),
    (b"%PDF", "a PDF document"),
    (b"<?xml", "an XML document"),
    (b"<!DOCTYPE html", "an HTML page"),
    (b"<html", "an HTML page"),
)
_SUFFIX_OF = {v: k for k, v in SUPPORTED_SUFFIXES.items()}


def _check_head(p: Path, kind: str, head: bytes, size: int) -> None:
    """Refuse a file whose first bytes say it is not ``kind``, and a binary STL or GLB
    whose header promises more bytes than the file has."""
    start = head.lstrip()
    for magic, other in _SIGNATURES:
        if start.startswith(magic) and other != kind:
            if other == "OFF" and kind in ("OBJ", "STL"):
                continue  # "OFF..." could begin a text line in those; let the reader say
            hint = (
                f"rename it to {_SUFFIX_OF[other]}"
                if other in _SUFFIX_OF
                else f"export the object as {kind}"
            )
            raise MeshError(
                f"{p}: could not read it as {kind}: its first bytes say it is "
                f"{other if other not in _SUFFIX_OF else 'a ' + other + ' file'}; {hint}"
            )
    if kind == "GLB":
        if not head.startswith(b"glTF"):
            raise MeshError(
                f"{p}: could not read it as GLB: it does not start with the GLB signature "
                "'glTF' (a JSON .gltf file saved as .glb? then rename it to .gltf)"
            )
        if len(head) >= 12:
            version, length = struct.unpack_from("<II", head, 4)
            if version != 2:
                raise MeshError(
                    f"{p}: could not read it as GLB: it is glTF version {version}; only "
                    "version 2 is supported (re-export it as glTF 2.0)"
                )
            if length > size:
                raise MeshError(
                    f"{p}: could not read it as GLB: its header says {length} bytes but the "
                    f"file has {size}: it is truncated (copy or export it again)"
                )
    if kind == "STL" and start[:5].lower() != b"solid" and size >= 84:
        with p.open("rb") as handle:
            handle.seek(80)
            (n,) = struct.unpack("<I", handle.read(4))
        expected = 84 + 50 * n
        if expected != size:
            raise MeshError(
                f"{p}: could not read it as STL: it is a binary STL whose header declares "
                f"{n} triangles ({expected} bytes) but the file has {size} bytes: it is "
                "truncated or corrupt (export it again)"
            )
    if kind == "PLY" and head.startswith(b"ply") and b"format ascii" in head:
        _check_ascii_ply_counts(p)
    if kind == "STL" and size < 84 and start[:5].lower() != b"solid":
        raise MeshError(
            f"{p}: could not read it as STL: it has {size} bytes, less than the 84-byte "
            "header of a binary STL, and does not start with 'solid' like a text STL"
        )


def _check_ascii_ply_counts(p: Path) -> None:
    """Refuse a text PLY with fewer data lines than its header declares elements (trimesh
    reads such a truncated file as a smaller mesh without a word)."""
    lines = p.read_bytes().splitlines()
    declared: list[tuple[str, int]] = []
    for i, line in enumerate(lines):
        words = line.split()
        if words[:1] == [b"element"] and len(words) == 3 and words[2].isdigit():
            declared.append((words[1].decode("ascii", "replace"), int(words[2])))
        elif words[:1] == [b"end_header"]:
            have = sum(1 for x in lines[i + 1 :] if x.strip())
            want = sum(n for _, n in declared)
            if have < want:
                counts = ", ".join(f"{n} {name}" for name, n in declared)
                raise MeshError(
                    f"{p}: could not read it as PLY: its header declares {counts} ({want} "
                    f"lines of data) but the file has {have}: it is truncated (copy or "
                    "export it again)"
                )
            return


def _check_indices(p: Path, kind: str, n: int, faces: npt.NDArray[np.int64]) -> None:
    """Refuse a face that refers to a vertex that does not exist (before any merging)."""
    bad = (faces < 0) | (faces >= n)
    if not bad.any():
        return
    rows = np.flatnonzero(bad.any(axis=1))
    i = int(rows[0])
    idx = int(faces[i][bad[i]][0])
    if idx < 0:
        what = f"the negative vertex index {idx}; {kind} indices count from 0"
    elif idx == 2**32 - 1:
        what = f"vertex {idx} (an unsigned -1), but the file has only {n} vertices"
    else:
        what = f"vertex {idx}, but the file has only {n} vertices (0 to {n - 1})"
    raise MeshError(
        f"{p}: {len(rows)} faces of this {kind} file refer to vertices that do not exist; "
        f"the first is face {i} {tuple(int(x) for x in faces[i])}, with {what}: fix or remove "
        "those faces"
    )


class _Notes(logging.Handler):
    """Collects trimesh's log messages during a read instead of printing them."""

    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


@contextlib.contextmanager
def _quiet_trimesh() -> Iterator[list[str]]:
    """Keep trimesh's warnings and logged tracebacks off stderr during a read; yields the
    messages, so a failed read can use them."""
    log = logging.getLogger("trimesh")
    notes = _Notes()
    propagate = log.propagate
    log.addHandler(notes)
    log.propagate = False
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            yield notes.messages
    finally:
        log.removeHandler(notes)
        log.propagate = propagate


#: trimesh's messages (a regular expression on ``type: message``) and what they mean.
_REASONS: tuple[tuple[str, str], ...] = (
    (r"UnicodeDecodeError", "it holds bytes that are not text where {kind} expects text "
     "(a binary file, or text in an unknown encoding)"),
    (r"'([^']*)' escapes resolver root", "it refers to the file {0}, outside its own folder; "
     "Handhold only reads the files a glTF names from its folder or below: move that file "
     "there"),
    (r"No module named '([^']+)'", "Handhold is missing the Python package {0}: reinstall "
     "Handhold (pip install handhold) to get it"),
    (r"JSONDecodeError: (.*)", "its JSON part is malformed ({0})"),
    (r"index (-?\d+) is out of bounds for axis 0 with size (\d+)", "a face refers to a vertex "
     "that does not exist (index {0} counting from 0; the file has {1} vertices): fix or "
     "remove that face"),
    (r"unexpected length|not expected length|could not be read to its end|cannot reshape|"
     r"buffer is smaller|unpack requires|not enough values to unpack|list index out of range|"
     r"too many values to unpack", "it is truncated or its counts do not match its data "
     "(a header that declares more or fewer elements than the file holds)"),
    (r"invalid literal for int\(\)|could not convert string|setting an array element",
     "a number in it is malformed or a count or index is not an integer"),
    (r"OverflowError", "a number in it is too large"),
    (r"Not a ply file|Header not terminated|Property defined before|data type '.*' not "
     r"understood|KeyError", "its header is malformed (it must start with 'ply', declare each "
     "element and its properties, and end with 'end_header')"),
    (r"incorrect header|no initial JSON header|only GLTF 2", "its binary header is not a "
     "glTF 2.0 header"),
)  # fmt: skip


def _reason(exc: BaseException, kind: str, notes: list[str]) -> str:
    """What a trimesh failure means, in words a user can act on."""
    import re

    raw = f"{type(exc).__name__}: {exc}".strip()
    for pattern, text in _REASONS:
        m = re.search(pattern, raw)
        if m:
            return text.format(*m.groups(), kind=kind)
    detail = str(exc).strip() or (notes[-1] if notes else type(exc).__name__)
    return (
        f"the {kind} data is malformed ({detail}); check that the file is complete and "
        f"really a {kind} file, or export it again"
    )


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
    out_of_range_vertices: int = 0
    first_out_of_range_vertex: int | None = None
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
        if not (
            self.is_closed
            and self.is_manifold
            and self.non_finite_vertices == 0
            and self.out_of_range_vertices == 0
        ):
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
        if self.out_of_range_vertices:
            out.append(
                f"{self.out_of_range_vertices} vertices have coordinates out of range (beyond "
                f"±{MAX_ABS_COORDINATE:g}; first: vertex {self.first_out_of_range_vertex}); "
                "fix them or rescale the mesh"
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
    far = _out_of_range(v)
    n_far = int(far.sum())
    if n_bad or n_far:
        # Topology does not depend on coordinates: check it on a tame copy.
        v = np.where(np.isfinite(v) & (np.abs(v) <= MAX_ABS_COORDINATE), v, 0.0)
    if f.min() < 0 or f.max() >= len(v):
        i = int(np.flatnonzero((f < 0).any(axis=1) | (f >= len(v)).any(axis=1))[0])
        raise MeshError(
            f"{mesh.where}: face {i} refers to vertex indices {tuple(int(x) for x in f[i])} "
            f"but there are {len(v)} vertices"
        )
    try:
        reuse = _core_analyzer is not None and not (n_bad or n_far)
        core = _core_analyzer if reuse else _core.Analyzer(v, f)
        raw = core.check()
    except ValueError as exc:
        raise MeshError(f"{mesh.where}: {exc}") from exc
    inverted, first_inverted, volume = 0, None, None
    if raw["boundary_edges"] == 0 and raw["inconsistent_edges"] == 0 and not (n_bad or n_far):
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
        out_of_range_vertices=n_far,
        first_out_of_range_vertex=int(np.flatnonzero(far)[0]) if n_far else None,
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
    from handhold import _core

    n = len(vertices)
    # scipy's connected_components of the faces' edges, numbered as scipy numbers them.
    label, n_comp = _core.vertex_components(np.ascontiguousarray(faces, dtype=np.int64), n)
    # The faces' components numbered 0.. in order (unused vertices' labels dropped):
    # np.unique's inverse, without sorting every face.
    first = label[faces[:, 0]]
    present = np.zeros(n_comp, dtype=bool)
    present[first] = True
    face_component = (np.cumsum(present) - 1)[first].astype(np.int64)
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    # Relative to the centre of the used vertices, so a far-off object loses no precision.
    used = np.zeros(n, dtype=bool)
    used[faces.ravel()] = True
    centre = vertices[used].mean(axis=0)
    tet = np.einsum("ij,ij->i", a - centre, np.cross(b - centre, c - centre)) / 6.0
    volume = np.asarray(np.bincount(face_component, weights=tet), dtype=np.float64)
    return face_component, volume
