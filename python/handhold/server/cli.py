"""``handhold design`` and ``handhold view``: open the browser tool on a file."""

from __future__ import annotations

import argparse
import time
from typing import Any

__all__ = ["add_parsers"]


def _cmd_design(args: argparse.Namespace) -> int:
    from handhold.server.launch import serve
    from handhold.server.session import Session

    t0 = time.perf_counter()
    print(f"opening {args.file} (Plumber runs on the mesh first)…", flush=True)
    session = Session.for_design(args.file, output=args.output, unit=args.unit, up=args.up)
    n = len(session.analysis.tubes) if session.analysis is not None else 0
    print(f"ready in {time.perf_counter() - t0:.1f} s: {n} tube(s); saving to {session.target}")
    return serve(session, port=args.port, open_browser=not args.no_browser)


def _cmd_view(args: argparse.Namespace) -> int:
    from handhold.server.launch import serve
    from handhold.server.session import Session

    session = Session.for_view(args.file)
    return serve(session, port=args.port, open_browser=not args.no_browser)


def _serve_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", type=int, default=0, help="port on 127.0.0.1 (default: a free one)")
    p.add_argument("--no-browser", action="store_true", help="print the URL, do not open it")


def add_parsers(sub: Any) -> None:
    """Add ``design`` and ``view`` to the ``handhold`` subcommands."""
    from handhold.cli import _sub, add_mesh_options

    d = _sub(sub, "design", "open the design tool in the browser on a mesh or a smart object")
    d.add_argument("file", metavar="MESH|object.xml")
    d.add_argument(
        "-o", "--output", help="the smart object to save (default: the .xml itself, or MESH.xml)"
    )
    add_mesh_options(d)
    _serve_options(d)
    d.set_defaults(func=_cmd_design)

    v = _sub(sub, "view", "play a GLB's animations (a run, a grasp) or a smart object's")
    v.add_argument("file", metavar="FILE.glb|object.xml|run-folder")
    _serve_options(v)
    v.set_defaults(func=_cmd_view)
