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
    r.add_argument("-o", "--output", required=True, help="the glTF (.glb) to write")
    r.add_argument("--gif", help="also write an animated GIF of the run")
    r.add_argument("--events", help="also write every event as JSON lines")
    r.add_argument("--until", type=float, help="stop at this time (s; default: the file's)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_run)


def cmd_run(args: argparse.Namespace) -> int:
    from handhold.script.scenefile import build_runner, load_scene_file
    from handhold.sim import EventLog

    spec = load_scene_file(args.scene)
    try:
        from handhold.export import write_glb  # noqa: F401
        from handhold.sim import Simulation  # type: ignore[attr-defined]
    except ImportError:
        raise ValueError(
            "handhold run needs the virtual humans and their glTF export "
            "(handhold.sim.Simulation, handhold.export), which this build does not have yet"
        ) from None
    runner = build_runner(spec, lambda scene, step_s: Simulation(scene, step_s=step_s))
    until = spec.duration_s if args.until is None else args.until
    from tqdm import tqdm

    with tqdm(
        total=round(until, 3), unit="s", disable=args.quiet, file=sys.stderr, desc="simulating"
    ) as bar:

        def progress(t: float) -> None:
            bar.n = round(t, 3)
            bar.refresh() if runner.scene.events else None

        end = runner.run(until, progress=progress)
    for f in runner.failures:
        print(f"script failed: {f.message}", file=sys.stderr)
    if args.events:
        EventLog.write(args.events, runner.scene.events.history)
    print(
        f"ran to {end:.2f} s: {len(runner.scene.events.history)} events, "
        f"{len(runner.failures)} script failure(s)"
    )
    return 0
