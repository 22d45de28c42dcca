"""``handhold run SCENE.scene.toml -o out.glb [--gif out.gif] [--events out.jsonl]``."""

from __future__ import annotations

import argparse
import sys
from typing import Any

__all__ = ["add_parser"]


def add_parser(sub: Any) -> None:
    """Add ``run`` to the CLI's subcommands."""
    text = "run a scene file's scripts to their end or its time limit; write glTF, GIF, events"
    r = sub.add_parser("run", help=text, description=text + ".")
    r.add_argument("scene", help="a scene file (*.scene.toml; see handhold.script.scenefile)")
    r.add_argument("-o", "--output", help="the glTF (.glb) to write")
    r.add_argument("--gif", help="also write an animated GIF of the run")
    r.add_argument("--events", help="also write every event as JSON lines")
    r.add_argument("--until", type=float, help="stop at this time (s; default: the file's)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_run)


def _exporter() -> Any:
    """The humans' glTF writer, when this build has it (the virtual-humans work)."""
    try:
        from handhold import export
    except ImportError:
        return None
    return export


def cmd_run(args: argparse.Namespace) -> int:
    """``handhold run``: 0 when every script ended or the time limit came, 1 on bad input."""
    from tqdm import tqdm

    from handhold.script.scenefile import build_runner, load_scene_file
    from handhold.sim import EventLog

    spec = load_scene_file(args.scene)
    if (args.output or args.gif) and _exporter() is None:
        raise ValueError(
            "writing the glTF and the GIF needs the virtual humans' export (handhold.export), "
            "which this build does not have yet; run with --events only"
        )
    runner = build_runner(spec)
    until = spec.duration_s if args.until is None else args.until
    with tqdm(
        total=round(until, 2),
        unit="s",
        disable=args.quiet,
        file=sys.stderr,
        desc="simulating",
        bar_format="{desc}: {n:.2f}/{total:.2f} s |{bar}| {elapsed}{postfix}",
    ) as bar:

        def progress(t: float) -> None:
            bar.n = round(t, 2)
            bar.set_postfix_str(f"{runner.running} script(s) running", refresh=False)
            bar.refresh()

        end = runner.run(until, progress=progress)
    for f in runner.failures:
        print(f"script failed: {f.message}", file=sys.stderr)
    if args.events:
        EventLog.write(args.events, runner.scene.events.history)
    if args.output:
        from handhold.export.gltf import export_run

        print(f"wrote {export_run(runner.sim, args.output, every=2)}")
    if args.gif:
        from handhold.export.pictures import animated_gif

        print(f"wrote {animated_gif(runner.sim, args.gif)}")
    state = "every script ended" if runner.running == 0 else f"{runner.running} still running"
    print(
        f"ran to {end:.2f} s ({state}): {len(runner.scene.events)} events, "
        f"{len(runner.failures)} script failure(s)"
        + (f"; events in {args.events}" if args.events else "")
    )
    return 0
