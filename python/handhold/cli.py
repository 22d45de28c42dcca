"""The ``handhold`` command line.

========  ==============================================================================
command   what it does
========  ==============================================================================
analyze   run Plumber on a mesh; write the analysis JSON, and optionally a GLB and a PNG
check     say whether a mesh is closed and manifold, and what to do if not
bubble    show the loops of one bubble (a vertex and a radius)
grasp     find a hand posture that grasps a tube of an analysis (a region of sections)
new       analyse a mesh and write a smart object XML with its tubular features
validate  check smart object files against the schema and the semantic rules
info      a readable summary of a smart object
demo      make the bundled mug, analyse it, and write all outputs to a folder
========  ==============================================================================
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["main"]


def _table(rows: list[dict[str, Any]], columns: list[tuple[str, str, str]]) -> str:
    """Aligned text table; ``columns`` are (key, header, format)."""
    cells = [[h for _, h, _ in columns]]
    for r in rows:
        cells.append([format(r[k], f) if f else str(r[k]) for k, _, f in columns])
    widths = [max(len(row[i]) for row in cells) for i in range(len(columns))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _summary(analysis: Any) -> str:
    rows = analysis.summary_rows()
    if not rows:
        return "no tubes found"
    return _table(
        rows,
        [
            ("tube", "tube", ""),
            ("kind", "kind", ""),
            ("scale_m", "scale R", ".4g"),
            ("avg_radius_m", "avg radius", ".4g"),
            ("length_m", "length", ".4g"),
            ("sections", "sections", ""),
            ("ends", "ends (stop→touches)", ""),
        ],
    )


def _cmd_analyze(args: argparse.Namespace) -> int:
    from handhold.mesh import load_mesh
    from handhold.shape import PlumberParams, analyze

    mesh = load_mesh(args.mesh)
    t0 = time.perf_counter()
    analysis = analyze(
        mesh,
        radii=args.radii,
        relative_radii=args.relative_radii,
        params=PlumberParams(),
        allow_defects=args.allow_defects,
        progress=not args.quiet,
    )
    dt = time.perf_counter() - t0
    return _write_outputs(args, mesh, analysis, dt)


def _write_outputs(args: argparse.Namespace, mesh: Any, analysis: Any, seconds: float) -> int:
    out = analysis.save(args.output)
    print(
        f"{mesh.where}: {analysis.n_vertices} vertices, {analysis.n_faces} faces; "
        f"radii {', '.join(f'{r:.4g}' for r in analysis.radii_m)} (mesh units); "
        f"{len(analysis.tubes)} tubes, {len(analysis.bodies)} bodies in {seconds:.2f} s"
    )
    print(_summary(analysis))
    print(f"analysis: {out}")
    if args.glb:
        from handhold.shape_views import analysis_glb

        print(f"glb:      {analysis_glb(args.glb, mesh, analysis)}")
    if args.png:
        from handhold.shape_views import analysis_png

        title = f"{Path(mesh.where).name}: {len(analysis.tubes)} tubes"
        print(f"png:      {analysis_png(args.png, mesh, analysis, title=title)}")
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from handhold.mesh import check_mesh, load_mesh

    mesh = load_mesh(args.mesh)
    r = check_mesh(mesh)
    print(
        f"{mesh.where}: {r.n_vertices} vertices, {r.n_faces} faces, {r.components} "
        f"component(s), closed: {'yes' if r.is_closed else 'no'}, manifold: "
        f"{'yes' if r.is_manifold else 'no'}"
        + (f", genus {r.genus}" if r.genus is not None else "")
        + (f", {r.degenerate_faces} degenerate faces" if r.degenerate_faces else "")
    )
    problems = r.problems()
    for p in problems:
        print(f"  problem: {p}")
    return 1 if problems else 0


def _cmd_bubble(args: argparse.Namespace) -> int:
    from handhold.mesh import load_mesh
    from handhold.shape import Analyzer

    mesh = load_mesh(args.mesh)
    an = Analyzer(mesh, allow_defects=True)
    radius = args.radius if args.radius is not None else args.relative_radius * an.diagonal
    b = an.bubble(args.vertex, radius)
    print(
        f"bubble at vertex {args.vertex}, R = {radius:.4g}: {len(b.vertices)} vertices, "
        f"{len(b.faces)} faces, {len(b.loops)} loop(s)"
    )
    rows = [
        {
            "loop": i,
            "closed": "yes" if lp.closed else "no",
            "points": len(lp.points),
            "length": lp.length,
            "radius": lp.radius,
            "convexity": lp.convexity,
            "barycentre": " ".join(f"{x:.4g}" for x in lp.barycentre),
        }
        for i, lp in enumerate(b.loops)
    ]
    if rows:
        print(
            _table(
                rows,
                [
                    ("loop", "loop", ""),
                    ("closed", "closed", ""),
                    ("points", "points", ""),
                    ("length", "length", ".4g"),
                    ("radius", "radius", ".4g"),
                    ("convexity", "convexity", "+.2f"),
                    ("barycentre", "barycentre", ""),
                ],
            )
        )
    return 0


def _angle(text: str) -> float:
    """An angle in radians, or in degrees with a ``deg`` suffix (``10deg``)."""
    t = text.strip().lower()
    try:
        return math.radians(float(t[:-3])) if t.endswith("deg") else float(t)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an angle: {text!r} (use 0.17 or 10deg)") from None


def _angle_or_range(text: str) -> float | tuple[float, float]:
    """``10deg`` or a range ``-30deg:30deg``."""
    if ":" in text:
        lo, hi = text.split(":", 1)
        return (_angle(lo), _angle(hi))
    return _angle(text)


def _seed(text: str) -> int:
    """A seed: an integer in [0, 2**64)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 0 <= value < 2**64:
        raise argparse.ArgumentTypeError(f"must be in [0, 2**64 - 1], got {text}")
    return value


def _cmd_grasp(args: argparse.Namespace) -> int:
    from handhold.grasp import GraspParams, GraspRegion, grasp, measure_against_mesh
    from handhold.hand import DIGITS, HandModel
    from handhold.mesh import load_mesh
    from handhold.shape import ShapeAnalysis

    analysis = ShapeAnalysis.load(args.analysis)
    sections = None
    if args.sections:
        try:
            a, b = (int(x) for x in args.sections.split(":"))
        except ValueError:
            raise ValueError(
                f"--sections must be START:STOP (e.g. 1:5), got {args.sections!r}"
            ) from None
        sections = (a, b)
    region = GraspRegion.from_analysis(analysis, args.tube, sections)
    if args.hand_length is not None or args.hand_breadth is not None:
        if args.hand_length is None or args.hand_breadth is None:
            raise ValueError("give both --hand-length and --hand-breadth (metres)")
        hand = HandModel.from_anthropometry(
            hand_length_m=args.hand_length, hand_breadth_m=args.hand_breadth, side=args.side
        )
    else:
        hand = HandModel.preset(args.hand, side=args.side)
    kwargs: dict[str, Any] = {"thumb": args.thumb, "seed": args.seed}
    if args.spread is not None:
        kwargs["spread_rad"] = args.spread
    if args.roll is not None:
        kwargs["wrist_roll_rad"] = args.roll
    if args.fingers:
        kwargs["fingers"] = tuple(args.fingers)
    params = GraspParams(**kwargs)
    mesh = None
    mesh_path = args.mesh
    if mesh_path is None and analysis.source is not None:
        from handhold._io import OutsideFolderError, resolve_inside

        try:
            mesh_path = resolve_inside(
                Path(args.analysis).parent,
                analysis.source,
                what=f"{args.analysis}: source",
                allow_outside=args.allow_outside,
            )
        except OutsideFolderError as exc:
            raise OutsideFolderError(f"{exc} (or name the mesh with --mesh)") from None
    if mesh_path is not None and (not args.region_only or args.png or args.glb or args.check_mesh):
        mesh = load_mesh(mesh_path)
    obstacle = None
    if not args.region_only:
        if mesh is None:
            print("note: the analysis names no mesh file (--mesh): testing the region only")
        else:
            from handhold.grasp import ObjectSdf

            obstacle = ObjectSdf.from_mesh(mesh.vertices, mesh.faces)
    result = grasp(region, hand, params, obstacle=obstacle)
    out = result.save(args.output)
    state = "grasped" if result.success else f"no grasp: {result.reason}"
    print(
        f"tube {args.tube} sections {region.sections[0]}:{region.sections[1]} "
        f"({region.length_m:.4g} long, radius {region.radii.mean():.4g}): {state}; "
        f"{result.postures_tried} postures in {result.seconds * 1e3:.2f} ms"
    )
    rows = [
        {
            "digit": d,
            "joints (deg)": " ".join(f"{np.degrees(x):6.1f}" for x in result.posture.angles[i]),
            "touching": "yes" if d in result.touching else "no",
        }
        for i, d in enumerate(DIGITS)
    ]
    print(
        _table(
            rows,
            [
                ("digit", "digit", ""),
                ("joints (deg)", "abd flex1 flex2 flex3", ""),
                ("touching", "touching", ""),
            ],
        )
    )
    print(f"grasp: {out}")
    if args.png or args.glb or args.check_mesh:
        if mesh is None:
            raise ValueError("the analysis names no mesh file: pass --mesh")
        region_faces = analysis.tubes[args.tube].faces
        if args.check_mesh:
            q = measure_against_mesh(
                result, hand, mesh.vertices, mesh.faces, tolerance_m=params.touch_tolerance_m
            )
            print(
                f"against the mesh: deepest {q.deepest_m * 1e3:.2f} mm inside "
                f"({q.deepest_segment}), touching: {', '.join(q.touching) or 'none'}"
            )
        if args.png:
            from handhold.grasp_views import grasp_png

            title = f"{Path(mesh.where).name}: {state}"
            png = grasp_png(
                args.png,
                result,
                mesh.vertices,
                mesh.faces,
                hand=hand,
                region_faces=region_faces,
                title=title,
                capsules=args.capsules,
            )
            print(f"png:   {png}")
        if args.glb:
            from handhold.grasp_views import grasp_glb

            glb = grasp_glb(
                args.glb,
                result,
                mesh.vertices,
                mesh.faces,
                hand=hand,
                region_faces=region_faces,
                capsules=args.capsules,
            )
            print(f"glb:   {glb}")
    return 0 if result.success else 1


def _cmd_demo(args: argparse.Namespace) -> int:
    from handhold import synthetic
    from handhold.mesh import load_mesh
    from handhold.shape import analyze

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mesh_path = synthetic.save_mug(out / "mug.obj")
    print(f"made the bundled demo object: {mesh_path}")
    mesh = load_mesh(mesh_path)
    t0 = time.perf_counter()
    analysis = analyze(mesh, progress=not args.quiet)
    dt = time.perf_counter() - t0
    ns = argparse.Namespace(
        output=out / "mug.analysis.json", glb=out / "mug.glb", png=out / "mug.png"
    )
    _write_outputs(ns, mesh, analysis, dt)
    handles = analysis.tubes_of_kind("handle")
    if not handles:
        print("demo: no handle found on the mug", file=sys.stderr)
        return 1
    print(f"demo outputs are in {out.resolve()}")
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="handhold",
        description="Handhold: find the tubular parts of a mesh (Plumber), for grasping.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    a = sub.add_parser("analyze", help="run Plumber on a mesh")
    a.add_argument("mesh", help="OBJ, PLY, STL, OFF, glTF or GLB file")
    a.add_argument(
        "--radii",
        type=float,
        nargs="+",
        metavar="R",
        help="sphere radii in mesh units (metres for a mesh in metres)",
    )
    a.add_argument(
        "--relative-radii",
        type=float,
        nargs="+",
        metavar="F",
        help="sphere radii as fractions of the bounding-box diagonal "
        "(default 0.03 0.04 0.05 0.065 0.08 0.1 0.12 when no radius is given)",
    )
    a.add_argument("-o", "--output", required=True, help="analysis JSON to write")
    a.add_argument("--glb", help="also write a GLB: faces coloured by part, skeletons")
    a.add_argument("--png", help="also write a PNG picture of the result")
    a.add_argument(
        "--allow-defects", action="store_true", help="degraded mode for open or non-manifold meshes"
    )
    a.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    add_output_options(a)
    a.set_defaults(func=_cmd_analyze)

    c = sub.add_parser("check", help="is this mesh closed and manifold?")
    c.add_argument("mesh")
    c.set_defaults(func=_cmd_check)

    b = sub.add_parser("bubble", help="the loops of one bubble")
    b.add_argument("mesh")
    b.add_argument("--vertex", type=int, required=True)
    g = b.add_mutually_exclusive_group(required=True)
    g.add_argument("--radius", type=float, help="in mesh units")
    g.add_argument("--relative-radius", type=float, help="fraction of the diagonal")
    b.set_defaults(func=_cmd_bubble)

    gr = sub.add_parser("grasp", help="grasp a tube of an analysis with a hand of any size")
    gr.add_argument("analysis", help="analysis JSON written by `handhold analyze`")
    gr.add_argument("--tube", type=int, required=True, help="tube id")
    gr.add_argument("--sections", help="section range START:STOP (default: all)")
    gr.add_argument(
        "--hand", default="p50-male", help="preset: p5-female, p50-female, p50-male, p95-male"
    )
    gr.add_argument("--hand-length", type=float, help="hand length in metres (with --hand-breadth)")
    gr.add_argument("--hand-breadth", type=float, help="hand breadth in metres")
    gr.add_argument("--side", choices=["right", "left"], default="right")
    gr.add_argument("--thumb", choices=["closed", "side"], default="closed")
    gr.add_argument("--spread", type=_angle_or_range, help="finger spread, e.g. 10deg or 0:15deg")
    gr.add_argument(
        "--roll", type=_angle_or_range, help="wrist roll around the tube, e.g. -90deg:90deg"
    )
    gr.add_argument("--fingers", nargs="+", help="digits taking part (default all five)")
    gr.add_argument("--seed", type=_seed, default=0, help="0 to 2**64 - 1 (default 0)")
    gr.add_argument("-o", "--output", required=True, help="grasp JSON to write")
    gr.add_argument("--png", help="picture of the posed hand on the object")
    gr.add_argument("--glb", help="GLB of the posed hand on the object")
    gr.add_argument(
        "--capsules",
        action="store_true",
        help="draw the search's capsules instead of the skinned hand (debug view)",
    )
    gr.add_argument("--mesh", help="the object mesh (default: the analysis's source)")
    gr.add_argument(
        "--allow-outside",
        action="store_true",
        help="accept an analysis whose source mesh lies outside the analysis file's folder",
    )
    gr.add_argument(
        "--check-mesh", action="store_true", help="measure the grasp against the real mesh"
    )
    gr.add_argument(
        "--region-only",
        action="store_true",
        help="test the region's capsules only (the paper's method), not the whole object",
    )
    add_output_options(gr)
    gr.set_defaults(func=_cmd_grasp)

    from handhold.smartobject.cli import add_parsers

    add_parsers(sub)  # new, validate, info

    d = sub.add_parser("demo", help="analyse the bundled mug and write every output")
    d.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    d.add_argument("-q", "--quiet", action="store_true")
    add_output_options(d)
    d.set_defaults(func=_cmd_demo)
    return p


def add_output_options(parser: argparse.ArgumentParser) -> None:
    """Options of every command that writes files."""
    parser.add_argument(
        "--follow-symlinks",
        action="store_true",
        help="an output path that is a symbolic link: replace the file it points to "
        "(default: refuse to write through links)",
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0 ok, 1 failed check or error, 2 usage).

    Every error a user's input can cause ends as one ``handhold: error: ...`` line on
    stderr and exit code 1, never a traceback.
    """
    from handhold._io import writing_through_symlinks

    args = _parser().parse_args(argv)
    try:
        with writing_through_symlinks(bool(getattr(args, "follow_symlinks", False))):
            return int(args.func(args))
    except BrokenPipeError:
        # The reader of our output went away (`handhold ... | head`): not an error.
        sys.stderr.close()
        return 0
    except (ValueError, OSError) as exc:
        message = str(exc)
    except OverflowError as exc:
        message = f"a number is out of range: {exc}"
    except MemoryError:
        message = "out of memory: the input is too large for this machine"
    except RecursionError:
        message = "the input is nested too deeply to be read"
    print(f"handhold: error: {message}", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
