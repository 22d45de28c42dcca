"""The canned scenarios of ``handhold simulate``: the mug and the paper's wheel.

``mug``: a human walks about 4 m to the mug on a table (0.75 m), reaches its hand target,
picks the mug up by its handle (lifted 0.15 m), puts it back down, lets go and
straightens up.
``wheel``: a human walks to the wheel's ``FrontPosition``, grasps both rim regions, and
the wheel's ``Turn`` animation plays while the hands follow it.

:func:`run_scenario` builds and runs one; :func:`add_parser` adds the CLI command, which
writes the run as GLB, GIF, contact-sheet PNG and BVH.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, Final

from handhold.human.body import PRESETS, Human
from handhold.sim import Simulation

__all__ = ["SCENARIOS", "add_parser", "run_scenario"]

SCENARIOS: Final = ("mug", "wheel")
END_UPRIGHT_MAX_S: Final = 3.0
"""How long (s) the mug scenario waits after the release for the trunk to straighten."""
_EXAMPLES: Final = Path(__file__).resolve().parents[3] / "examples"


def _wait(sim: Simulation, handles: list[Any], max_s: float, what: str) -> None:
    sim.run_until(lambda: all(h.status != "running" for h in handles), max_s=max_s)
    failed = [h for h in handles if h.status != "done"]
    if failed:
        h = failed[0]
        raise ValueError(f"{what}: {h.action} {h.status}: {h.reason or 'did not finish in time'}")


def run_scenario(name: str, preset: str = "p50-male", *, objects: Path | None = None) -> Simulation:
    """Build and run scenario ``name`` (one of :data:`SCENARIOS`) for body ``preset``.

    Raises
    ------
    ValueError
        For an unknown scenario or preset, a missing smart object, or an action that
        failed (the message says which and why).
    """
    from handhold.smartobject.xmlio import load as read

    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    body = Human.preset(preset)
    folder = objects or _EXAMPLES
    xml = folder / name / f"{name}.xml"
    if not xml.is_file():
        raise ValueError(f"{xml}: the {name} smart object is missing (give --objects DIR)")
    so = read(xml)
    sim = Simulation()
    if name == "mug":
        sim.add_object("mug", so, position=(0.0, 0.75, 0.0))
        sim.add_obstacle("table", min_xz=(-0.4, -0.3), max_xz=(0.4, 0.3), height_m=0.75)
        h = sim.add_human("human", body, position=(0.0, 0.0, 4.45), facing=(0.0, 0.0, -1.0))
        _wait(sim, [h.walk_to(("mug", "Front"))], 30, "walk to the mug")
        h.look_at(("mug", "RightHand"))
        _wait(sim, [h.reach("right", ("mug", "RightHand"))], 6, "reach the mug")
        _wait(sim, [h.pick_up("right", ("mug", "Handle"))], 6, "pick up the mug")
        sim.run(sim.time_s + 0.5)
        _wait(sim, [h.put_down("right", (0.0, 0.75, 0.0))], 6, "put the mug down")
        _wait(sim, [h.release("right")], 1, "release the mug")
        h.stop_looking()
        # The end: the trunk straightens (60 deg/s: over a second from the deepest bend)
        # and the released arm swings back to the side, then the human stands a moment.
        sim.run_until(lambda: h.lean == 0.0 and h.crouch == 0.0, max_s=END_UPRIGHT_MAX_S)
        sim.run(sim.time_s + 0.5)
    else:
        sim.add_object("wheel", so, position=(0.0, 1.05, 0.0))
        h = sim.add_human("human", body, position=(1.2, 0.0, 2.5), facing=(0.0, 0.0, -1.0))
        _wait(sim, [h.walk_to(("wheel", "FrontPosition"))], 30, "walk to the wheel")
        h.look_at(("wheel", "wheel"))
        grips = [h.grasp("left", ("wheel", "RimLeft")), h.grasp("right", ("wheel", "RimRight"))]
        _wait(sim, grips, 8, "grasp the rim")
        sim.scene.start_animation("wheel", "Turn")
        turn = so.animation("Turn").duration_s
        sim.run(sim.time_s + turn + 0.25)
    return sim


def _cmd_simulate(args: argparse.Namespace) -> int:
    from handhold.export.bvh import export_bvh
    from handhold.export.gltf import export_run
    from handhold.export.pictures import animated_gif, contact_sheet

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sim = run_scenario(
        args.scenario, args.body, objects=Path(args.objects) if args.objects else None
    )
    stem = out / f"{args.scenario}-{args.body}"
    written = [export_run(sim, stem.with_suffix(".glb"), name=args.scenario, every=2)]
    written.append(export_bvh(sim, "human", stem.with_suffix(".bvh")))
    if not args.no_pictures:
        written.append(contact_sheet(sim, stem.with_suffix(".png")))
        written.append(animated_gif(sim, stem.with_suffix(".gif"), fps=args.fps))
    kinds = sorted({type(e).__name__ for e in sim.events.history})
    print(
        f"{args.scenario} with a {args.body} body: {sim.time_s:.2f} s simulated, "
        f"{len(sim.frames)} frames, events: {', '.join(kinds)}"
    )
    for p in written:
        print(f"wrote {p}")
    return 0


def add_parser(sub: Any) -> None:
    """Add ``handhold simulate`` to the CLI's subcommands."""
    text = "run a canned scenario (mug, wheel) and write GLB, BVH, contact sheet and GIF"
    p = sub.add_parser("simulate", help=text, description=text + ".")
    p.add_argument("scenario", choices=SCENARIOS)
    p.add_argument(
        "--body",
        default="p50-male",
        choices=PRESETS,
        help="the human's body preset (default p50-male)",
    )
    p.add_argument("--out", default="out/simulate", help="output folder (default out/simulate)")
    p.add_argument(
        "--objects",
        help="folder with mug/mug.xml and wheel/wheel.xml (default: the repository's examples/)",
    )
    p.add_argument("--fps", type=float, default=10.0, help="GIF frames a second (default 10)")
    p.add_argument("--no-pictures", action="store_true", help="write only the GLB and BVH")
    p.add_argument(
        "--follow-symlinks",
        action="store_true",
        help="an output path that is a symbolic link: replace the file it points to",
    )
    p.set_defaults(func=_cmd_simulate)
