"""Fuzzing Handhold's readers: input generators and the property every input must keep.

Four readers, each with a generator ``make_*(rng) -> Case`` (a seeded ``random.Random``
decides everything, so a case is reproduced from its seed and saved as a file) and a
target that feeds the case to the public API:

===========  =================================================================================
reader       what is fed
===========  =================================================================================
mesh         OBJ, PLY (text and binary), STL (text and binary), OFF and GLB files, valid ones
             with structural damage (face indices out of range or negative, coordinates NaN
             or 1e300, wrong counts, truncation) or random byte damage; ``load_mesh``, then
             ``check_mesh`` and ``analyze`` on what loads
json         analysis JSON of the synthetic mug with fields replaced by values of every JSON
             type, deleted, byte-damaged, or nested 100,000 deep; ``ShapeAnalysis.load``
xml          the four example smart objects with attributes replaced by hostile values,
             elements deleted or repeated, entity and DOCTYPE tricks, byte damage;
             ``check_bytes`` and, for what is valid, a canonical write
grasp        ``GraspParams`` fields and a ``GraspRegion`` of every type and range, then
             ``grasp``
===========  =================================================================================

The property (:func:`run_case`): the call returns, or raises the reader's documented error
(``MeshError``, ``ValueError`` with the file named, ``SmartObjectError``); anything else is
a *traceback*. ``tests/fuzz/campaign.py`` (``make fuzz``) runs each case in a worker
process to count aborts, hangs, refusal times and peak memory too; the unit test
``tests/fuzz/test_fuzz.py`` runs a few hundred cases under hypothesis and replays every
crasher kept in ``tests/fuzz/crashers/``.
"""

from __future__ import annotations

import json
import math
import random
import struct
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
CRASHERS = Path(__file__).resolve().parent / "crashers"
READERS = ("mesh", "json", "xml", "grasp")


@dataclass(frozen=True)
class Case:
    """One generated input: the file name it is saved under and its bytes."""

    reader: str
    name: str
    data: bytes


class TracebackError(AssertionError):
    """The reader raised something other than its documented refusal."""


# ---- mesh ------------------------------------------------------------------------------

_MESH_FORMATS = ("obj", "ply", "plyb", "stl", "stla", "off", "glb")
_HOSTILE_INTS = (-1, -2, -(2**31), 2**31 - 1, 2**32 - 1, 2**63 - 1, 7, 8, 9, 100000)
_HOSTILE_FLOATS = ("nan", "inf", "-inf", "1e300", "-1e300", "1e400", "1e-320", "0x10", "")


@cache
def _base_meshes() -> list[Any]:
    import trimesh

    return [
        trimesh.creation.box(),
        trimesh.creation.icosphere(subdivisions=1),
        trimesh.Trimesh(
            [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
            [[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]],
        ),
    ]


def _export(mesh: Any, fmt: str) -> bytes:
    import trimesh

    if fmt == "ply":
        return bytes(mesh.export(file_type="ply", encoding="ascii"))
    if fmt == "plyb":
        return bytes(mesh.export(file_type="ply"))
    if fmt == "stla":
        return trimesh.exchange.stl.export_stl_ascii(mesh).encode()
    out = mesh.export(file_type=fmt)
    return out.encode() if isinstance(out, str) else bytes(out)


def _damaged(rng: random.Random, mesh: Any, fmt: str) -> bytes:
    """``mesh`` in ``fmt`` with face indices or coordinates made hostile: out of range,
    negative, NaN, infinite, 1e300, or too few faces for the header."""
    v = np.array(mesh.vertices, dtype=np.float64)
    f = np.array(mesh.faces, dtype=np.int64)
    for _ in range(rng.randint(1, 3)):
        what = rng.random()
        if what < 0.5 and fmt not in ("stl", "stla") and len(f):
            f[rng.randrange(len(f)), rng.randrange(3)] = rng.choice(_HOSTILE_INTS)
        elif what < 0.85:
            v[rng.randrange(len(v)), rng.randrange(3)] = rng.choice(
                (math.nan, math.inf, 1e300, -1e300, 1e13)
            )
        else:
            f = f[: rng.randrange(len(f) + 1)]
    if fmt in ("obj", "ply", "off"):
        return _text_mesh(fmt, v, f, declared_faces=len(mesh.faces))
    if fmt == "glb":
        import trimesh

        raw = bytearray(_export(mesh, "glb"))
        (json_len,) = struct.unpack_from("<I", raw, 12)
        start = 20 + json_len + 8  # the first accessor is the uint32 index buffer
        for _ in range(rng.randint(1, 3)):
            at = start + 4 * rng.randrange(3 * len(mesh.faces))
            struct.pack_into("<I", raw, at, rng.choice(_HOSTILE_INTS) % 2**32)
        del trimesh
        return bytes(raw)
    import trimesh

    clean = trimesh.Trimesh(v, np.array(mesh.faces), process=False, validate=False)
    with np.errstate(all="ignore"):
        return _export(clean, fmt)


def _text_mesh(fmt: str, v: Any, f: Any, *, declared_faces: int) -> bytes:
    """An OBJ, text PLY or OFF written by hand, so any index can be written (and the PLY
    or OFF header can declare more faces than follow)."""
    verts = "".join(f"{'v ' if fmt == 'obj' else ''}{x!r} {y!r} {z!r}\n" for x, y, z in v)
    if fmt == "obj":
        faces = "".join(f"f {a + 1 if a >= 0 else a} {b + 1} {c + 1}\n" for a, b, c in f)
        return (verts + faces).encode()
    faces = "".join(f"3 {a} {b} {c}\n" for a, b, c in f)
    if fmt == "off":
        return f"OFF\n{len(v)} {declared_faces} 0\n{verts}{faces}".encode()
    head = (
        f"ply\nformat ascii 1.0\nelement vertex {len(v)}\nproperty float x\n"
        f"property float y\nproperty float z\nelement face {declared_faces}\n"
        "property list uchar int vertex_indices\nend_header\n"
    )
    return (head + verts + faces).encode()


def mutate_bytes(rng: random.Random, data: bytes, tokens: tuple[bytes, ...] = ()) -> bytes:
    """Random byte damage: flips, deletions, insertions of hostile tokens, truncation,
    duplicated spans."""
    b = bytearray(data)
    extra = (b"-1", b"99999", b"4294967295", b"\xff", b"nan", b"1e300", b" ", b"\n", b"0", *tokens)
    for _ in range(rng.randint(1, 6)):
        op = rng.random()
        if op < 0.3 and b:
            b[rng.randrange(len(b))] = rng.randrange(256)
        elif op < 0.5 and b:
            i = rng.randrange(len(b))
            del b[i : i + rng.randint(1, 50)]
        elif op < 0.7:
            i = rng.randrange(len(b) + 1)
            b[i:i] = rng.choice(extra)
        elif op < 0.85 and b:
            b = b[: rng.randrange(len(b))]
        else:
            i, j = sorted((rng.randrange(len(b) + 1), rng.randrange(len(b) + 1)))
            k = rng.randrange(len(b) + 1)
            b[k:k] = b[i:j][:200]
    return bytes(b)


def make_mesh(rng: random.Random) -> Case:
    fmt = rng.choice(_MESH_FORMATS)
    mesh = rng.choice(_base_meshes())
    style = rng.random()
    if style < 0.35:
        with np.errstate(all="ignore"):
            data = _damaged(rng, mesh, fmt)
    elif style < 0.9:
        data = mutate_bytes(rng, _export(mesh, fmt))
    else:
        data = _export(mesh, fmt)  # valid: must load
    suffix = {"plyb": "ply", "stla": "stl"}.get(fmt, fmt)
    return Case("mesh", f"case.{suffix}", data)


def _run_mesh(path: Path) -> str:
    from handhold import MeshError, analyze, check_mesh, load_mesh

    try:
        mesh = load_mesh(path)
        report = check_mesh(mesh)
        if not report.problems() and len(mesh.faces) <= 2000:
            analyze(mesh, relative_radii=[0.2])
    except MeshError as exc:
        _names_file(exc, path)
        return "refused"
    return "accepted"


# ---- analysis JSON ---------------------------------------------------------------------

_JSON_VALUES: tuple[Any, ...] = (
    None, True, False, 0, -1, 2**70, 1.5, -1e308, 1e308, "x", "", [], {}, [1, 2], {"a": 1},
    [[1, 2, 3]], [None, None, None], [1e308, 1e308, 1e308], "../../etc/passwd",
)  # fmt: skip


@cache
def _base_json() -> str:
    from handhold import Mesh, analyze, synthetic

    shape = synthetic.mug(edge_length=synthetic.edge_length_for_level(0))
    data = analyze(Mesh(shape.vertices, shape.faces)).to_json()
    # Keep cases small: a few faces' labels are enough to exercise the reader.
    return json.dumps(data)


def _json_paths(d: Any, pre: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out: list[tuple[Any, ...]] = []
    if isinstance(d, dict):
        for k, v in d.items():
            out.append((*pre, k))
            out.extend(_json_paths(v, (*pre, k)))
    elif isinstance(d, list):
        for i, v in enumerate(d[:2]):
            out.append((*pre, i))
            out.extend(_json_paths(v, (*pre, i)))
    return out


def make_json(rng: random.Random) -> Case:
    style = rng.random()
    if style < 0.05:
        depth = rng.choice((1000, 100_000))
        return Case("json", "case.json", b"[" * depth + b"]" * depth)
    base = json.loads(_base_json())
    if style < 0.2:
        return Case(
            "json", "case.json", mutate_bytes(rng, _base_json().encode(), (b"{", b"[", b'"'))
        )
    paths = _json_paths(base)
    for _ in range(rng.randint(1, 3)):
        path = rng.choice(paths)
        node = base
        try:
            for key in path[:-1]:
                node = node[key]
            if isinstance(node, dict) and rng.random() < 0.2:
                node.pop(path[-1], None)
            else:
                node[path[-1]] = rng.choice(_JSON_VALUES)
        except (KeyError, IndexError, TypeError):
            pass
    return Case("json", "case.json", json.dumps(base).encode())


def _run_json(path: Path) -> str:
    from handhold.shape import ShapeAnalysis

    try:
        ShapeAnalysis.load(path)
    except ValueError as exc:
        _names_file(exc, path)
        return "refused"
    return "accepted"


# ---- smart object XML ------------------------------------------------------------------

_XML_VALUES = (
    "", "NaN", "INF", "-0", "1e400", "-1", "0", "4294967296", "99999999999999999999", "x",
    "1 2", "1 2 3 4 5", "0 0 0", "0 0 0 0", "../../secret.obj", "/etc/passwd", "a" * 300,
    "\u00e9\u4e2d", "0:0", "5:2", "1:99999", "&amp;", "thumb thumb", "left left",
)  # fmt: skip
_XML_TOKENS = (
    b"<!DOCTYPE x [<!ENTITY e SYSTEM 'file:///etc/passwd'>]>", b"&e;", b"<![CDATA[", b"]]>",
    b"<!--", b"-->", b"<?pi x?>", b"xmlns:q='urn:q'", b"</geometry>", b"<node name='N'/>",
)  # fmt: skip


@cache
def _base_xml() -> tuple[str, ...]:
    return tuple(
        (EXAMPLES / n / f"{n}.xml").read_text(encoding="utf-8")
        for n in ("mug", "wheel", "door_handle", "teapot")
    )


def make_xml(rng: random.Random) -> Case:
    import re

    text = rng.choice(_base_xml())
    style = rng.random()
    if style < 0.25:
        return Case("xml", "case.xml", mutate_bytes(rng, text.encode(), _XML_TOKENS))
    for _ in range(rng.randint(1, 4)):
        op = rng.random()
        attrs = list(re.finditer(r'(\w+)="([^"]*)"', text))
        if op < 0.5 and attrs:
            m = rng.choice(attrs)
            value = rng.choice(_XML_VALUES).replace("&", "&amp;").replace('"', "&quot;")
            text = text[: m.start(2)] + value + text[m.end(2) :]
        elif op < 0.65 and attrs:
            m = rng.choice(attrs)
            text = text[: m.start()] + text[m.end() :]
        elif op < 0.8 and attrs:
            m = rng.choice(attrs)
            text = text[: m.end()] + " " + m.group() + text[m.end() :]  # duplicate attribute
        else:
            lines = text.splitlines(keepends=True)
            i = rng.randrange(1, max(2, len(lines) - 1))
            if rng.random() < 0.5:
                del lines[i]
            else:
                lines.insert(i, lines[rng.randrange(1, len(lines) - 1)])
            text = "".join(lines)
    return Case("xml", "case.xml", text.encode())


def _run_xml(path: Path) -> str:
    from handhold.smartobject.errors import SmartObjectError
    from handhold.smartobject.xmlio import check_bytes, to_xml

    data = path.read_bytes()
    obj, problems = check_bytes(data, where=str(path))
    if obj is None:
        if not problems or any(not str(p).startswith(str(path)) for p in problems):
            raise TracebackError(f"refusal without a located problem: {problems[:2]}")
        return "refused"
    try:
        to_xml(obj)
    except SmartObjectError:
        return "refused"
    return "accepted"


# ---- grasp parameters ------------------------------------------------------------------

_GRASP_NUMBERS: tuple[Any, ...] = (
    0, 1, -1, 0.5, 2, 100, 1e300, -1e300, math.nan, math.inf, 2**31, 2**64, 2**70, True,
    "x", None, (0.1, 0.2), (0.3, 0.1), (math.nan, 1.0), [0.1, 0.2], (1, 2, 3),
)  # fmt: skip
_GRASP_FIELDS = (
    "wrist_position", "wrist_roll_rad", "wrist_tilt_rad", "touch_tolerance_m", "spread_rad",
    "max_postures", "seed", "thumb", "fingers", "depth", "grasp_type",
)  # fmt: skip


def make_grasp(rng: random.Random, *, full_range: bool = True) -> Case:
    """GraspParams keyword arguments and a region; ``full_range=False`` keeps the counts
    small (max_postures, seed) so that a case runs in milliseconds."""
    kwargs: dict[str, Any] = {}
    for name in rng.sample(_GRASP_FIELDS, rng.randint(0, 4)):
        if name == "thumb":
            kwargs[name] = rng.choice(("closed", "side", "open", 3))
        elif name == "fingers":
            kwargs[name] = rng.choice(
                (("thumb", "thumb"), (), ("index",), ("pinky",), "index", ("thumb", "index"),
                 "auto")
            )  # fmt: skip
        elif name == "grasp_type":
            kwargs[name] = rng.choice(("auto", "power", "hook", "pinch", "grip", 3, None))
        elif name in ("max_postures", "seed") and not full_range:
            kwargs[name] = rng.randint(0, 64)
        else:
            kwargs[name] = rng.choice(_GRASP_NUMBERS)
    scale = rng.choice((1.0, 1.0, 1.0, 1e300, 1e6, -1e300, math.nan))
    radius = rng.choice((0.015, 0.015, 0.0, -0.01, 10.0, 1e300))
    region = {"centres": [[scale * 0.01 * i, 0.0, 0.0] for i in range(4)], "radius": radius}
    return Case("grasp", "case.json", json.dumps({"params": kwargs, "region": region}).encode())


def _run_grasp(path: Path) -> str:
    from handhold.grasp import GraspParams, GraspRegion, grasp
    from handhold.hand import HandModel

    spec = json.loads(path.read_text())
    kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in spec["params"].items()}
    region_spec = spec["region"]
    try:
        params = GraspParams(**kwargs)
        region = GraspRegion.from_polyline(
            region_spec["centres"], [region_spec["radius"]] * len(region_spec["centres"])
        )
        grasp(region, HandModel.preset("p50-male"), params)
    except (ValueError, TypeError):
        return "refused"
    return "accepted"


# ---- running ---------------------------------------------------------------------------

GENERATORS: dict[str, Callable[[random.Random], Case]] = {
    "mesh": make_mesh,
    "json": make_json,
    "xml": make_xml,
    "grasp": make_grasp,
}
_TARGETS: dict[str, Callable[[Path], str]] = {
    "mesh": _run_mesh,
    "json": _run_json,
    "xml": _run_xml,
    "grasp": _run_grasp,
}


def _names_file(exc: BaseException, path: Path) -> None:
    if not str(exc).startswith(f"{path}: "):
        raise TracebackError(f"refusal that does not start with the file name: {exc}") from exc


def run_case(case: Case, folder: Path) -> str:
    """Write ``case`` into ``folder`` and feed it to its reader: ``"accepted"`` or
    ``"refused"``.

    Raises
    ------
    TracebackError
        If the reader raised anything but its documented refusal (the original exception
        is chained), or refused without naming the file.
    """
    path = folder / case.name
    path.write_bytes(case.data)
    try:
        return _TARGETS[case.reader](path)
    except TracebackError:
        raise
    except Exception as exc:
        raise TracebackError(f"{type(exc).__name__}: {exc}") from exc


def crasher_files(reader: str, *, hangs: bool = False) -> list[Path]:
    """The kept regression inputs of ``reader``, sorted: those that raised, or (``hangs``)
    those that hung or were slow, named ``hang-*`` (replayed in a subprocess with a
    timeout, so one that still hangs fails instead of stalling the suite)."""
    return sorted(
        p
        for p in (CRASHERS / reader).glob("*")
        if p.is_file() and p.name.startswith("hang-") == hangs
    )


def case_from_file(reader: str, path: Path) -> Case:
    suffix = path.suffix if reader == "mesh" else {"xml": ".xml"}.get(reader, ".json")
    return Case(reader, f"case{suffix}", path.read_bytes())


def save_crasher(case: Case, folder: Path = CRASHERS, *, hang: bool = False) -> Path:
    """Keep ``case`` as ``folder/READER/[hang-]SHA1.EXT`` (a regression input)."""
    import hashlib

    suffix = Path(case.name).suffix
    stem = ("hang-" if hang else "") + hashlib.sha1(case.data).hexdigest()[:16]
    out = folder / case.reader / f"{stem}{suffix}"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(case.data)
    return out
