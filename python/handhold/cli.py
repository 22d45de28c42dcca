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
run       run a scene file's scripts; write the glTF, a GIF and the event log
batch     analyse many meshes into a folder (a local Dask cluster, or a remote one)
demo      make the bundled mug, analyse it, and write all outputs to a folder
simulate  a virtual human walks, reaches and grasps (mug, wheel); writes GLB, BVH, PNG, GIF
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


def _plural(n: int, word: str, plural: str | None = None) -> str:
    """``1 tube``, ``2 tubes``."""
    return f"{n} {word if n == 1 else (plural or word + 's')}"


def _note(text: str | None) -> None:
    if text:
        print(f"note: {text}", file=sys.stderr)


def _load(args: argparse.Namespace, path: Any = None) -> Any:
    """The mesh of ``args.mesh`` (or ``path``) in the given unit and up axis; a note when
    no unit was given and the size looks wrong for metres."""
    from handhold.mesh import load_mesh, size_hint

    mesh = load_mesh(path if path is not None else args.mesh, unit=args.unit, up=args.up or "+Y")
    _note(size_hint(mesh))
    return mesh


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
    from handhold.shape import PlumberParams, analyze

    mesh = _load(args)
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
    for n in analysis.notes:
        _note(n)
    print(
        f"{mesh.where}: {analysis.n_vertices} vertices, {analysis.n_faces} faces; "
        f"radii {', '.join(f'{r:.4g}' for r in analysis.radii_m)} m; "
        f"{_plural(len(analysis.tubes), 'tube')}, "
        f"{_plural(len(analysis.bodies), 'body', 'bodies')} in {seconds:.2f} s"
    )
    print(_summary(analysis))
    print(f"analysis: {out}")
    if args.glb:
        from handhold.shape_views import analysis_glb

        print(f"glb:      {analysis_glb(args.glb, mesh, analysis)}")
    if args.png:
        from handhold.shape_views import analysis_png

        title = f"{Path(mesh.where).name}: {_plural(len(analysis.tubes), 'tube')}"
        print(f"png:      {analysis_png(args.png, mesh, analysis, title=title)}")
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from handhold.mesh import check_mesh

    mesh = _load(args)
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
    for w in r.warnings():
        print(f"  warning: {w}")
    return 1 if problems else 0


def _cmd_bubble(args: argparse.Namespace) -> int:
    from handhold.shape import Analyzer

    mesh = _load(args)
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
    """An angle with its unit: ``10deg`` or ``0.17rad`` (a bare ``0`` needs none)."""
    t = text.strip().lower()
    try:
        if t.endswith("deg"):
            return math.radians(float(t[:-3]))
        if t.endswith("rad"):
            return float(t[:-3])
        value = float(t)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"not an angle: {text!r} (give its unit: 10deg or 0.17rad)"
        ) from None
    if value != 0:
        raise argparse.ArgumentTypeError(
            f"an angle needs its unit: {text!r} could be degrees or radians; write "
            f"{text}deg or {text}rad"
        )
    return 0.0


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


def _fraction_or_range(text: str) -> float | tuple[float, float]:
    """``0.9`` or a range ``0.8:1``, each in [0, 1]."""
    try:
        parts = [float(x) for x in text.split(":")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a fraction or LO:HI in [0, 1], e.g. 0.9 or 0.8:1, got {text!r}"
        ) from None
    if len(parts) > 2 or not all(0.0 <= x <= 1.0 for x in parts):
        raise argparse.ArgumentTypeError(
            f"expected a fraction or LO:HI in [0, 1], e.g. 0.9 or 0.8:1, got {text!r}"
        )
    return parts[0] if len(parts) == 1 else (parts[0], parts[1])


def _cmd_grasp(args: argparse.Namespace) -> int:
    from handhold._progress import run_with_progress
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
    if args.fingers and args.fingers != ["auto"]:
        kwargs["fingers"] = tuple(args.fingers)
    if args.grasp_type is not None:
        kwargs["grasp_type"] = args.grasp_type
    if args.depth is not None:
        kwargs["depth"] = args.depth
    params = GraspParams(**kwargs)
    _require_graspable(analysis, args.tube, region, hand)
    mesh = None
    mesh_path = args.mesh
    if mesh_path is None and analysis.source is not None:
        from handhold._io import OutsideFolderError, resolve_inside

        mesh_path = analysis.source  # as the reader resolved it (version 1: either way)
        try:
            if not args.allow_outside:
                mesh_path = resolve_inside(
                    Path(args.analysis).parent,
                    analysis.source_in_file or analysis.source,
                    what=f"{args.analysis}: source",
                )
        except OutsideFolderError as exc:
            raise OutsideFolderError(f"{exc} (or name the mesh with --mesh)") from None
    if mesh_path is not None and (not args.region_only or args.png or args.glb or args.check_mesh):
        # The analysis's mesh in the unit and up axis it was analysed in.
        unit = args.unit if args.unit is not None else analysis.unit
        mesh = run_with_progress(
            lambda: load_mesh(mesh_path, unit=unit, up=args.up or analysis.up),
            f"reading {mesh_path}",
        )
    obstacle = None
    if not args.region_only:
        if mesh is None:
            print("note: the analysis names no mesh file (--mesh): testing the region only")
        else:
            import warnings

            from handhold.grasp import ObjectSdf

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the note is printed below
                obstacle = ObjectSdf.from_mesh(mesh.vertices, mesh.faces, progress=True)
            _note(obstacle.note)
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
            "part": "yes" if result.digits[d].takes_part else "free",
            "region": "yes" if d in result.region_contacts else "no",
            "touching": "yes" if d in result.touching else "no",
            "winding": f"{np.degrees(result.digits[d].winding_rad):5.0f} deg "
            f"({result.digits[d].winding_fraction:.2f} of "
            f"{np.degrees(result.digits[d].ceiling_rad):.0f})",
        }
        for i, d in enumerate(DIGITS)
    ]
    print(
        _table(
            rows,
            [
                ("digit", "digit", ""),
                ("joints (deg)", "abd flex1 flex2 flex3", ""),
                ("part", "takes part", ""),
                ("region", "on region", ""),
                ("touching", "touching", ""),
                ("winding", "winding (of ceiling)", ""),
            ],
        )
    )
    if result.success and result.score is not None:
        sc = result.score
        print(
            f"{result.grasp_type} grasp; thumb "
            f"{'opposes' if result.thumb_opposes else 'does not oppose'} "
            f"({np.degrees(result.thumb_opposition_rad):.0f} deg round the tube); realism "
            f"score {sc.total:.2f} (winding {sc.winding:.2f}, contacts {sc.contacts:.2f}, "
            f"thumb {sc.thumb:.2f}, joints {sc.joints:.2f}, wrist {sc.wrist:.2f}) of "
            f"{result.accepted} accepted poses"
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


#: A tube whose radius is more than this fraction of the hand's length is thicker than
#: the hand can hold: a 19 cm hand's fingers (about 8 cm) and thumb reach round a
#: circumference of about 30 cm at most, a radius of 4.8 cm; the grasp benchmark's
#: handles go up to 2.5 cm for every preset hand.
MAX_GRASP_RADIUS_HAND_FRACTION = 0.25


def _require_graspable(analysis: Any, tube: int, region: Any, hand: Any) -> None:
    """Refuse at once a region no hand can hold, saying what size was seen and, when the
    analysis read its mesh without a unit, which option to use."""
    radius = float(region.radii.max())
    limit = MAX_GRASP_RADIUS_HAND_FRACTION * hand.hand_length_m
    if radius <= limit:
        return
    where = Path(analysis.source).name if analysis.source else "the mesh"
    msg = (
        f"tube {tube} has a radius of {radius:.4g} m: no hand can hold a tube that thick "
        f"(this hand is {hand.hand_length_m:.3g} m long; at most {limit:.3g} m)"
    )
    if analysis.unit is None:
        msg += (
            f"; the analysis read {where} as metres ({analysis.diagonal_m:.3g} m across): if "
            "it is in millimetres, centimetres or inches, analyse it again with --unit mm "
            "(cm, in)"
        )
    raise ValueError(msg)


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


def add_mesh_options(
    parser: argparse.ArgumentParser,
    *,
    unit_default: str = "metres, with a note when the size looks wrong for metres",
    up_default: str = "+Y",
) -> None:
    """``--unit`` and ``--up`` for a command that reads a mesh."""
    from handhold.mesh import UNIT_SCALE_M, UP_AXES

    parser.add_argument(
        "--unit",
        choices=list(UNIT_SCALE_M),
        help=f"the unit of the mesh file's numbers (default: {unit_default})",
    )
    parser.add_argument(
        "--up", choices=list(UP_AXES), help=f"the mesh file's up axis (default: {up_default})"
    )


def _sub(sub: Any, name: str, text: str) -> argparse.ArgumentParser:
    """A subcommand whose ``--help`` starts with the line the command list shows."""
    parser: argparse.ArgumentParser = sub.add_parser(name, help=text, description=text + ".")
    return parser


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="handhold",
        description="Handhold: find the tubular parts of a mesh (Plumber), for grasping.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    a = _sub(sub, "analyze", "run Plumber on a mesh: its tubes, caps, bodies and graph")
    a.add_argument("mesh", help="OBJ, PLY, STL, OFF, glTF or GLB file")
    add_mesh_options(a)
    a.add_argument(
        "--radii",
        type=float,
        nargs="+",
        metavar="R",
        help="sphere radii in metres",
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

    c = _sub(
        sub,
        "check",
        "say whether a mesh is closed, manifold and right side out, and what to do if not "
        "(exit 1 when Plumber cannot run on it)",
    )
    c.add_argument("mesh", help="OBJ, PLY, STL, OFF, glTF or GLB file")
    add_mesh_options(c)
    c.set_defaults(func=_cmd_check)

    b = _sub(
        sub,
        "bubble",
        "show the loops of one bubble (the surface inside a sphere at a vertex): count, "
        "length, radius, convexity, barycentre",
    )
    b.add_argument("mesh", help="OBJ, PLY, STL, OFF, glTF or GLB file")
    add_mesh_options(b)
    b.add_argument("--vertex", type=int, required=True, help="the sphere's centre vertex")
    g = b.add_mutually_exclusive_group(required=True)
    g.add_argument("--radius", type=float, help="in metres")
    g.add_argument("--relative-radius", type=float, help="fraction of the diagonal")
    b.set_defaults(func=_cmd_bubble)

    gr = _sub(sub, "grasp", "grasp a tube of an analysis with a hand of any size")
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
    gr.add_argument(
        "--spread",
        type=_angle_or_range,
        help="finger spread with its unit, e.g. 10deg, 0.17rad or 0:15deg",
    )
    gr.add_argument(
        "--roll",
        type=_angle_or_range,
        help="wrist roll around the tube with its unit, e.g. -90deg:90deg",
    )
    gr.add_argument(
        "--fingers",
        nargs="+",
        help="digits that must touch (default auto: the fingers that fit take part)",
    )
    gr.add_argument(
        "--grasp-type",
        choices=["auto", "power", "hook", "pinch"],
        help="grasp type (Feix et al.); default auto: power, else hook, else pinch",
    )
    gr.add_argument(
        "--depth",
        type=_fraction_or_range,
        help="where the tube sits in the hand: 0 palm (power) to 1 proximal phalanges "
        "(hook), a value or LO:HI",
    )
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
    add_mesh_options(
        gr, unit_default="as the analysis read it", up_default="as the analysis read it"
    )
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

    from handhold.script.cli import add_parser as add_run

    add_run(sub)

    from handhold.server.cli import add_parsers as add_server_parsers

    add_server_parsers(sub)  # design, view

    from handhold.human.scenarios import add_parser as add_simulate

    add_simulate(sub)

    from handhold.batch import add_parser as add_batch_parser

    add_batch_parser(sub)

    d = _sub(sub, "demo", "analyse the bundled mug and write every output")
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
