"""The smart object commands of the ``handhold`` command line: ``new``, ``validate``, ``info``.

=========  ============================================================================
command    what it does
=========  ============================================================================
new        run Plumber on a mesh and write a smart object holding every tube and section
validate   check smart object files against the schema and the format's rules; exit 1
           and print every problem as ``file:line:column: message`` when one fails
info       print a readable summary of a smart object
=========  ============================================================================

:func:`add_parsers` registers the three on the ``handhold`` parser's sub-parsers; each
``cmd_*`` takes the parsed arguments and returns the exit code.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from handhold.kinds import CONVEX_KINDS
from handhold.smartobject import xmlio
from handhold.smartobject.errors import SmartObjectError
from handhold.smartobject.model import (
    GraspParamSet,
    Keyframes,
    Rotate,
    SmartObject,
    Translate,
    ValueOrRange,
)

__all__ = ["add_parsers", "cmd_info", "cmd_new", "cmd_validate"]


def add_parsers(subparsers: Any) -> None:
    """Register ``new``, ``validate`` and ``info`` on ``subparsers`` (the object returned
    by :meth:`argparse.ArgumentParser.add_subparsers`); each sets ``func``."""
    from handhold.cli import add_mesh_options, add_output_options

    text = "run Plumber on a mesh and write a smart object with its features"
    n = subparsers.add_parser("new", help=text, description=text + ".")
    n.add_argument("mesh", help="OBJ, PLY, STL, OFF, glTF or GLB file")
    n.add_argument("-o", "--output", required=True, help="smart object XML to write")
    n.add_argument("--name", help="the object's name in scripts (default: from the file name)")
    add_mesh_options(n)
    n.add_argument(
        "--allow-defects",
        action="store_true",
        help="degraded mode for open or non-manifold meshes (results near defects are unreliable)",
    )
    n.add_argument(
        "--radii", type=float, nargs="+", metavar="R", help="Plumber sphere radii in metres"
    )
    n.add_argument(
        "--relative-radii",
        type=float,
        nargs="+",
        metavar="F",
        help="sphere radii as fractions of the bounding-box diagonal (Plumber's default)",
    )
    n.add_argument(
        "--suggest-regions",
        action="store_true",
        help="also add a grasp region (default parameters, right hand) on every handle and "
        "protrusion",
    )
    n.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    n.add_argument(
        "--allow-outside",
        action="store_true",
        help="accept a mesh outside the smart object's folder (readers then need "
        "--allow-outside too)",
    )
    add_output_options(n)
    n.set_defaults(func=cmd_new)

    text = "check smart object files against the schema and the semantic rules; exit 1 on a problem"
    v = subparsers.add_parser("validate", help=text, description=text + ".")
    v.add_argument("files", nargs="+", metavar="FILE", help="smart object XML files")
    v.add_argument(
        "--no-mesh",
        action="store_true",
        help="do not check the mesh file (that it exists and matches the features' counts)",
    )
    v.add_argument("--max-bytes", type=int, help="refuse larger files (default 16 MiB)")
    v.add_argument(
        "--allow-outside",
        action="store_true",
        help="open a mesh outside the smart object's folder (by .., an absolute path or a "
        "symbolic link) when checking it",
    )
    v.set_defaults(func=cmd_validate)

    text = "a readable summary of a smart object"
    i = subparsers.add_parser("info", help=text, description=text + ".")
    i.add_argument("file", help="smart object XML file")
    i.set_defaults(func=cmd_info)


# ---- new -------------------------------------------------------------------------------


def _object_name(path: Path) -> str:
    """A script-friendly name from a file name: ``door handle.obj`` -> ``door_handle``."""
    name = re.sub(r"[^A-Za-z0-9_]", "_", path.stem)[:64] or "Object"
    return name if not name[0].isdigit() else "_" + name[:63]


def cmd_new(args: argparse.Namespace) -> int:
    """``handhold new MESH -o OUT.xml``: Plumber's features as a new smart object."""
    from handhold.mesh import load_mesh, size_hint
    from handhold.shape import analyze
    from handhold.smartobject.model import Geometry

    mesh_path = Path(args.mesh)
    out = Path(args.output)
    try:
        rel = os.path.relpath(mesh_path.resolve(), out.resolve().parent)
    except ValueError:
        raise ValueError(
            f"{mesh_path} and {out} are on different drives; a smart object refers to its "
            "mesh by a relative path: put them on the same drive"
        ) from None
    if not args.allow_outside and (".." in Path(rel).parts or Path(rel).is_absolute()):
        raise ValueError(
            f"{mesh_path} is outside the folder of {out}: a smart object only opens meshes in "
            "its own folder or below; write the smart object next to the mesh (or in a "
            "folder above it), or pass --allow-outside (readers then need it too)"
        )
    geometry = Geometry(Path(rel).as_posix(), args.unit or "m", args.up or "+Y")
    # load_mesh brings the file to object space (metres, +Y up) as the geometry says.
    mesh = load_mesh(mesh_path, unit=args.unit, up=geometry.up)
    hint = size_hint(mesh)
    if hint:
        print(f"note: {hint}", file=sys.stderr)
    t0 = time.perf_counter()
    analysis = analyze(
        mesh,
        radii=args.radii,
        relative_radii=args.relative_radii,
        allow_defects=args.allow_defects,
        progress=not args.quiet,
    )
    for note in analysis.notes:
        print(f"note: {note}", file=sys.stderr)
    seconds = time.perf_counter() - t0
    obj = SmartObject.from_analysis(
        analysis,
        name=args.name or _object_name(mesh_path),
        mesh=geometry.mesh,
        unit=geometry.unit,
        up=geometry.up,
    )
    if args.suggest_regions:
        for t in obj.features.tubes:
            if t.kind in CONVEX_KINDS and len(t.sections) >= 2:
                obj.add_grasp_region(
                    f"Tube{t.id}", tube=t.id, params=[GraspParamSet("default", hands=("right",))]
                )
    written = xmlio.save(obj, out)
    print(
        f"{mesh.where}: {analysis.n_vertices} vertices, {analysis.n_faces} faces; "
        f"{len(analysis.tubes)} tubes in {seconds:.2f} s"
    )
    print(_tube_table(obj))
    if obj.grasp_regions:
        print(f"suggested grasp regions: {', '.join(r.name for r in obj.grasp_regions)}")
    print(f"smart object {obj.name!r}: {written}")
    return 0


# ---- validate --------------------------------------------------------------------------


def cmd_validate(args: argparse.Namespace) -> int:
    """``handhold validate FILE...``: 0 when every file is valid, else 1 (problems printed)."""
    from handhold.smartobject.xmlio import check_file

    failed = 0
    for f in args.files:
        problems = check_file(
            f,
            max_bytes=args.max_bytes,
            check_mesh=not args.no_mesh,
            allow_outside=args.allow_outside,
        )
        for p in problems:
            print(p)
        if problems:
            failed += 1
            print(f"{f}: {len(problems)} problem{'s' if len(problems) != 1 else ''}")
        else:
            print(f"{f}: valid")
    return 1 if failed else 0


# ---- info ------------------------------------------------------------------------------


def _g(x: float) -> str:
    return f"{x:.4g}"


def _vec(v: Any) -> str:
    return "(" + ", ".join(_g(float(c)) for c in v) + ")"


def _span(v: ValueOrRange, unit: str = "") -> str:
    if isinstance(v, tuple):
        return f"{_g(v[0])}..{_g(v[1])}{unit}"
    return f"{_g(v)}{unit}"


def _table(rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _tube_table(obj: SmartObject) -> str:
    if not obj.features.tubes:
        return "no tubes"
    rows = [["tube", "kind", "sections", "avg radius m", "length m", "ends (stop→touches)"]]
    for t in obj.features.tubes:
        c = t.centres
        length = float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum()) if len(c) > 1 else 0.0
        radius = sum(s.radius_m for s in t.sections) / len(t.sections)
        ends = " / ".join(
            f"{e.stop}→{e.touches}" + (f" {e.touches_id}" if e.touches_id >= 0 else "")
            for e in t.ends
        )
        rows.append([str(t.id), t.kind, str(len(t.sections)), _g(radius), _g(length), ends])
    return _table(rows)


def _indent(text: str, n: int = 4) -> str:
    return "\n".join(" " * n + line for line in text.splitlines())


def summary(obj: SmartObject, where: str = "") -> str:
    """The text ``handhold info`` prints for ``obj``."""
    out = [f"smart object {obj.name}" + (f"  ({where})" if where else "")]
    if obj.description:
        out.append(f"  description: {obj.description.strip().splitlines()[0]}")
    g, f = obj.geometry, obj.features
    out.append(
        f"  mesh: {g.mesh} (unit {g.unit}, up {g.up}); {f.n_vertices} vertices, "
        f"{f.n_faces} faces, diagonal {_g(f.diagonal_m)} m"
    )
    if obj.nodes:
        out.append("  nodes:")
        depth: dict[str, int] = {}
        for n in obj.nodes:
            d = 0 if n.parent is None else depth[n.parent] + 1
            depth[n.name] = d
            faces = " ".join(f"{a}:{b}" for a, b in n.faces)
            out.append(
                "    " + "  " * d + f"{n.name}  at {_vec(n.position)}"
                + ("" if n.rotation == (0.0, 0.0, 0.0, 1.0) else f" rotation {_vec(n.rotation)}")
                + (f"  faces {faces}" if faces else "")
            )  # fmt: skip
    radii = ", ".join(_g(r) for r in f.radii_m)
    out.append(f"  features: {len(f.tubes)} tubes, Plumber radii {radii} m")
    out.append(_indent(_tube_table(obj)))
    if obj.grasp_regions:
        out.append("  grasp regions:")
        for r in obj.grasp_regions:
            where_ = f" on {r.node}" if r.node else ""
            acts = f"  activities: {' '.join(r.activities)}" if r.activities else ""
            out.append(
                f"    {r.name}  tube {r.tube} sections {r.sections[0]}:{r.sections[1]}"
                f"{where_}{acts}"
            )
            for ps in r.params:
                p = ps.params
                if p.fingers == "auto":
                    fingers = "auto"
                else:
                    fingers = "all" if len(p.fingers) == 5 else " ".join(p.fingers)
                out.append(
                    f"      {ps.name}: hands {' '.join(ps.hands)}, thumb {p.thumb}, wrist at "
                    f"{_span(p.wrist_position)}, roll {_span(p.wrist_roll_rad, ' rad')}, "
                    f"tilt {_span(p.wrist_tilt_rad, ' rad')}, spread "
                    f"{_span(p.spread_rad, ' rad')}, tolerance {_g(p.touch_tolerance_m)} m, "
                    f"fingers {fingers}, {p.max_postures} postures, seed {p.seed}"
                )
    if obj.positions:
        out.append("  positions:")
        for pos in obj.positions:
            on = f" on {pos.node}" if pos.node else ""
            out.append(
                f"    {pos.name}  stand at {_vec(pos.position)} facing {_vec(pos.facing)}{on}"
            )
    if obj.hand_targets:
        out.append("  hand targets:")
        for h in obj.hand_targets:
            on = f" on {h.node}" if h.node else ""
            for_ = f"  for {h.region}" + (f"/{h.params}" if h.params else "") if h.region else ""
            out.append(
                f"    {h.name}  {h.hand} hand at {_vec(h.position)} rotation "
                f"{_vec(h.rotation)}{on}{for_}"
            )
    if obj.animations:
        out.append("  animations:")
        for a in obj.animations:
            m = a.motion
            if isinstance(m, Rotate):
                what = (
                    f"rotate {_g(m.angle_rad)} rad ({_g(math.degrees(m.angle_rad))} deg) "
                    f"about {_vec(m.axis)}"
                )
            elif isinstance(m, Translate):
                what = f"translate {_g(m.distance_m)} m along {_vec(m.axis)}"
            else:
                assert isinstance(m, Keyframes)
                what = f"{len(m.keys)} keyframes"
            out.append(f"    {a.name}  on {a.node}, {_g(a.duration_s)} s: {what}")
    if obj.properties:
        out.append("  properties:")
        for prop in obj.properties:
            value = _vec(prop.value) if prop.type == "vec3" else repr(prop.value)
            unit = f" {prop.unit}" if prop.unit and prop.unit != "1" else ""
            out.append(f"    {prop.name} = {value}{unit}  ({prop.type})")
    if obj.slots:
        out.append("  slots:")
        for s in obj.slots:
            parts = [
                f"positions {' '.join(s.positions)}" if s.positions else "",
                f"hand targets {' '.join(s.hand_targets)}" if s.hand_targets else "",
                f"activities {' '.join(s.activities)}" if s.activities else "",
            ]
            out.append(f"    {s.name}  " + "; ".join(p for p in parts if p))
    if obj.behaviours:
        out.append("  behaviours:")
        for b in obj.behaviours:
            lines = [x for x in b.script.strip().splitlines() if x.strip()]
            act = f" ({b.activity})" if b.activity else ""
            first = f", first: {lines[0].strip()}" if lines else ""
            out.append(f"    {b.name}{act}: {len(lines)} lines{first}")
    return "\n".join(out)


def cmd_info(args: argparse.Namespace) -> int:
    """``handhold info FILE``: a readable summary; 1 (problems printed) if it is invalid."""
    from handhold.mesh import SUPPORTED_SUFFIXES

    kind = SUPPORTED_SUFFIXES.get(Path(args.file).suffix.lower())
    if kind is not None:
        print(
            f"{args.file}: this is a {kind} mesh, not a smart object XML file; "
            f"`handhold check {args.file}` describes a mesh, and `handhold new {args.file} "
            "-o OBJECT.xml` makes a smart object from it",
            file=sys.stderr,
        )
        return 1
    try:
        obj = xmlio.load(args.file)
    except SmartObjectError as exc:
        for p in exc.problems:
            print(p, file=sys.stderr)
        return 1
    print(summary(obj, args.file))
    return 0
