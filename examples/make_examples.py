"""Build the example smart objects: a mug, the paper's wheel, a door handle and a teapot.

Run from the repository root::

    .venv/bin/python examples/make_examples.py            # writes examples/<name>/
    .venv/bin/python examples/make_examples.py --out DIR  # somewhere else

For each object this script generates its mesh (:mod:`handhold.example_meshes`),
writes it as OBJ, reads it back as a user would (:func:`handhold.load_mesh`), runs Plumber
on it, and then says what a designer would say: which sections of which tube are grasp
regions and with which parameters, where to stand, the hand targets, the moving parts
and their animations, properties, slots and behaviour scripts. The hand targets are not
typed in: each is the wrist frame of a grasp that :func:`handhold.grasp.grasp` finds on
its region for a 50th-percentile male hand, with the whole object as an obstacle where a
hand fits, turned (among the rolls that succeed) so that the forearm points towards the
shoulder of a person standing at the object's front position. Everything is
deterministic: running it twice gives the same files.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
from handhold import ShapeAnalysis, analyze, load_mesh, smartobject
from handhold import example_meshes as shapes
from handhold.grasp import ObjectSdf, grasp
from handhold.hand import HandModel
from handhold.smartobject import GraspParamSet, Key, Keyframes, Rotate, SmartObject
from handhold.transforms import quat_from_matrix

HERE = Path(__file__).resolve().parent
HAND_PRESET = "p50-male"
#: Wrist rolls tried when choosing a hand target (radians, 15 degree steps).
ROLL_CANDIDATES = tuple(math.radians(d) for d in range(-180, 180, 15))
#: Half-width of the roll range stored with a hand target's parameter set: the run-time
#: search explores this far either side of the designer's roll.
ROLL_HALF_RANGE_RAD = math.radians(20)
#: Wrist tilts tried for a vessel's handle (radians): the hand pitched fingers-down on the
#: upright handle, as a person takes a mug from a table, so the forearm comes down to it.
HANDLE_TILT_CANDIDATES = tuple(math.radians(d) for d in (0, -15, -30, 15, 30))
#: Shoulder height above the floor and half the shoulder width of an average adult (m).
SHOULDER_HEIGHT_M = 1.4
SHOULDER_HALF_WIDTH_M = 0.18

#: The paper's Figure 5 in Lua: the wheel's behaviour is the scene's script file
#: (`wheel/turn.lua`, which `wheel.scene.toml` runs), kept in one place.
WHEEL_SCRIPT = "\n" + (HERE / "wheel" / "turn.lua").read_text(encoding="utf-8")

DOOR_SCRIPT = """
local claim = Human:Claim(DoorHandle.opener)
Human:WalkTo(DoorHandle.Front)
WaitUntilEvent(WalkReached(Human))
Human:Reach(DoorHandle.RightHand)
WaitUntilEvent(ReachReached(Human))
DoorHandle:StartAnim(DoorHandle.Press)
repeat
  Event = WaitAndReceiveEvent()
  if Event:Is(AttribChanged(DoorHandle.RightHand)) then
    Human:NewReachTarget(DoorHandle.RightHand)
  end
until Event:Is(AnimFinished(DoorHandle.Press))
DoorHandle.Unlatched = true
claim:Release()
"""

TEAPOT_SCRIPT = """
local claim = Human:Claim(Teapot.pourer)
Human:WalkTo(Teapot.Front)
WaitUntilEvent(WalkReached(Human))
Human:Grasp(Teapot.Handle)
WaitUntilEvent(GraspClosed(Human))
Teapot:StartAnim(Teapot.Pour)
repeat
  Event = WaitAndReceiveEvent()
until Event:Is(AnimFinished(Teapot.Pour))
Human:Release("right")
Teapot.Contents = "empty"
claim:Release()
"""

MUG_SCRIPT = """
local claim = Human:Claim(Mug.drinker)
Human:WalkTo(Mug.Front)
WaitUntilEvent(WalkReached(Human))
Human:Grasp(Mug.Handle)
WaitUntilEvent(GraspClosed(Human))
Mug.Contents = "empty"
Human:Release("right")
claim:Release()
"""


def _mesh_and_analysis(part: shapes.PartMesh, folder: Path) -> tuple[Path, ShapeAnalysis]:
    """Write the mesh, read it back as a user would, and run Plumber on it."""
    path = part.save_obj(folder / f"{part.name}.obj")
    return path, analyze(load_mesh(path))


def _angle_deg(p: np.ndarray) -> float:
    return math.degrees(math.atan2(float(p[1]), float(p[0]))) % 360.0


def _sections_where(
    so: SmartObject, tube: int, keep: Callable[[np.ndarray], bool]
) -> tuple[int, int]:
    """The longest run of consecutive sections of ``tube`` whose centre passes ``keep``."""
    runs, start = [], None
    secs = so.features.tube(tube).sections
    for i, s in enumerate(secs):
        if keep(np.asarray(s.centre)):
            start = i if start is None else start
        elif start is not None:
            runs.append((start, i))
            start = None
    if start is not None:
        runs.append((start, len(secs)))
    best = max(runs, key=lambda r: r[1] - r[0])
    if best[1] - best[0] < 2:
        raise RuntimeError(f"tube {tube}: fewer than 2 sections where expected")
    return best


def _shoulder(so: SmartObject, stand: str, side: str) -> np.ndarray:
    """Where the ``side`` shoulder of a person of average height standing at ``stand`` is."""
    p = so.position(stand)
    facing = np.asarray(p.facing, dtype=np.float64)
    facing = facing / np.linalg.norm(facing)
    right = np.cross(facing, [0.0, 1.0, 0.0])
    sign = 1.0 if side == "right" else -1.0
    return (
        np.asarray(p.position)
        + [0.0, SHOULDER_HEIGHT_M, 0.0]
        + sign * SHOULDER_HALF_WIDTH_M * right
    )


def _hand_target(
    so: SmartObject,
    region: str,
    *,
    side: str,
    stand: str,
    sdf: ObjectSdf,
    base: GraspParamSet,
    tilts: Sequence[float] = (0.0,),
) -> tuple[GraspParamSet, np.ndarray]:
    """Grasp ``region`` with a p50 hand at every candidate roll (and tilt of ``tilts``);
    keep the successful grasp
    whose forearm (-x of the hand frame) points most towards the shoulder of a person
    standing at position ``stand``.

    Returns the parameter set (``base`` with its roll narrowed around the chosen roll) and
    the wrist frame (4, 4) in object space.
    """
    hand = HandModel.preset(HAND_PRESET, side=side)  # type: ignore[arg-type]
    capsules = so.region_capsules(region)
    shoulder = _shoulder(so, stand, side)
    best: tuple[float, float, float, np.ndarray] | None = None
    # With the whole object as an obstacle first; a region too tight for any whole-object
    # grasp falls back to the paper's region-only test (none of the examples needs it
    # since the search puts fingers through a handle's opening).
    for obstacle in (sdf, None):
        for tilt in tilts:
            for roll in ROLL_CANDIDATES:
                params = replace(
                    base.params, wrist_position=0.5, wrist_roll_rad=roll, wrist_tilt_rad=tilt
                )
                result = grasp(capsules, hand, params, obstacle=obstacle)
                if not result.success:
                    continue
                wrist = result.wrist_in_object
                to_shoulder = shoulder - wrist[:3, 3]
                score = float(-wrist[:3, 0] @ (to_shoulder / np.linalg.norm(to_shoulder)))
                if best is None or score > best[0] + 1e-9:
                    best = (score, roll, tilt, wrist)
        if best is not None:
            if obstacle is None:
                print(
                    f"{so.name}.{region}: no {side} grasp keeps the whole hand out of the "
                    "object; the hand target is a region-only grasp (the paper's test)"
                )
            break
    if best is None:
        raise RuntimeError(f"no grasp of region {region!r} for a {side} {HAND_PRESET} hand")
    _, roll, tilt, wrist = best
    roll_range = (roll - ROLL_HALF_RANGE_RAD, roll + ROLL_HALF_RANGE_RAD)
    chosen = replace(
        base, params=replace(base.params, wrist_roll_rad=roll_range, wrist_tilt_rad=tilt)
    )
    return chosen, wrist


def _frame(m: np.ndarray) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    x, y, z = (round(float(c), 6) for c in m[:3, 3])
    return (x, y, z), quat_from_matrix(m)


def _add_region_with_target(
    so: SmartObject,
    *,
    region: str,
    tube: int,
    sections: tuple[int, int],
    activities: Sequence[str],
    params: GraspParamSet,
    target: str,
    stand: str,
    sdf: ObjectSdf,
    node: str | None = None,
    regrip: tuple[float, float] | None = None,
    tilts: Sequence[float] = (0.0,),
) -> None:
    side = params.hands[0]
    so.add_grasp_region(
        region,
        tube=tube,
        sections=sections,
        params=[params],
        node=node,
        activities=activities,
        regrip_rad=None if regrip is None else regrip[0],
        regrip_phase=0.0 if regrip is None else regrip[1],
    )
    chosen, wrist = _hand_target(
        so, region, side=side, stand=stand, sdf=sdf, base=params, tilts=tilts
    )
    i = next(k for k, r in enumerate(so.grasp_regions) if r.name == region)
    so.grasp_regions[i] = replace(so.grasp_regions[i], params=(chosen,))
    position, rotation = _frame(wrist)
    so.add_hand_target(
        target,
        hand=params.hands[0],
        position=position,
        rotation=rotation,
        node=node,
        region=region,
        params=chosen.name,
    )


def _add_handle_region(
    so: SmartObject, part: shapes.PartMesh, activity: str, *, node: str | None = None
) -> None:
    """A vessel's handle (without its end sections) grasped by the right hand from
    ``Front`` for ``activity`` and for carrying: the region and its hand target."""
    handle = next(t for t in so.features.tubes if t.kind == "handle")
    _add_region_with_target(
        so,
        region="Handle",
        tube=handle.id,
        sections=(1, len(handle.sections) - 1),
        activities=[activity, "carry"],
        params=GraspParamSet.of(activity, hands=("right",), wrist_position=(0.4, 0.6)),
        target="RightHand",
        stand="Front",
        sdf=ObjectSdf.from_mesh(part.vertices, part.faces),
        node=node,
        tilts=HANDLE_TILT_CANDIDATES,
    )


def build_wheel(folder: Path) -> Path:
    """The paper's wheel: two rim regions, a front position, two hand targets that move
    with the ``Turn`` animation, and the Figure 5 script."""
    part = shapes.wheel()
    mesh_path, analysis = _mesh_and_analysis(part, folder)
    so = SmartObject.from_analysis(
        analysis,
        name="Wheel",
        mesh=mesh_path.name,
        description="A machine's hand wheel, turned with both hands (Abaci et al., Figure 4). "
        "Object origin: the wheel's centre, 1.05 m above the floor.",
    )
    so.add_node("mount")
    so.add_node("wheel", parent="mount", faces=[part.parts["wheel"]])
    so.add_position("FrontPosition", position=(0.0, -1.05, 0.45), facing=(0.0, 0.0, -1.0))
    sdf = ObjectSdf.from_mesh(part.vertices, part.faces)
    rim = [t for t in so.features.tubes if len(t.sections) >= 10]  # the three rim arcs
    # Hand over hand: each hand follows the rim over a 60 degree window of the turn, then
    # takes hold again 60 degrees back; the left hand's window is centred on its rest
    # place and the right hand's starts there, so the two re-grip half a window apart
    # and one hand always holds. (Kept on the rim for a whole turn, the hands would have
    # to turn with it past the forearm's 160 degrees of pronation and supination.)
    window = math.radians(60.0)
    for name, target, centre_deg, side, phase in (
        ("RimLeft", "LeftHand", 150.0, "left", 0.5),
        ("RimRight", "RightHand", 30.0, "right", 0.0),
    ):

        def near(c: np.ndarray, centre: float = centre_deg) -> bool:
            return abs((_angle_deg(c) - centre + 180.0) % 360.0 - 180.0) <= 30.0

        tube = max(rim, key=lambda t: sum(near(np.asarray(s.centre)) for s in t.sections))
        _add_region_with_target(
            so,
            region=name,
            tube=tube.id,
            sections=_sections_where(so, tube.id, near),
            activities=["turn"],
            params=GraspParamSet.of("turn", hands=(side,), wrist_position=(0.3, 0.7)),  # type: ignore[arg-type]
            target=target,
            stand="FrontPosition",
            sdf=sdf,
            node="wheel",
            regrip=(window, phase),
        )
    # The paper's full turn, at 60 degrees a second (one re-grip a second per hand).
    so.add_animation(
        "Turn", node="wheel", duration_s=6.0, motion=Rotate((0.0, 0.0, 1.0), -2.0 * math.pi)
    )
    so.set_property("mass", 4.5)
    so.set_property("material", "steel")
    so.set_property("diameter", 0.368, unit="m")
    so.set_property("Turned", False)
    so.add_slot(
        "operator",
        positions=["FrontPosition"],
        hand_targets=["LeftHand", "RightHand"],
        activities=["turn"],
    )
    so.add_behaviour("TurnWheel", WHEEL_SCRIPT, activity="turn")
    return smartobject.save(so, folder / "wheel.xml")


def build_door_handle(folder: Path) -> Path:
    """A lever handle: grasp the lever, not the neck; the lever (with the neck) turns."""
    part = shapes.door_handle()
    mesh_path, analysis = _mesh_and_analysis(part, folder)
    so = SmartObject.from_analysis(
        analysis,
        name="DoorHandle",
        mesh=mesh_path.name,
        description="A lever door handle on a door in the x-y plane (front +Z), 1 m above the "
        "floor. Grasp the lever, not the neck; pressing turns the lever down.",
    )
    so.add_node("lever", faces=[part.parts["lever"]])
    so.add_position("Front", position=(0.05, -1.0, 0.5), facing=(0.0, 0.0, -1.0))
    sdf = ObjectSdf.from_mesh(part.vertices, part.faces)
    tube = max(so.features.tubes, key=lambda t: len(t.sections))
    lever_z = shapes.DOOR_LEVER_HEIGHT_M

    def on_lever(c: np.ndarray) -> bool:
        # The lever's axis is at z = 6 cm; keep clear of the neck's corner and of the tip.
        x, z = float(c[0]), float(c[2])
        return abs(z - lever_z) < 0.004 and 0.03 <= x <= shapes.DOOR_LEVER_LENGTH_M - 0.01

    _add_region_with_target(
        so,
        region="Lever",
        tube=tube.id,
        sections=_sections_where(so, tube.id, on_lever),
        activities=["open"],
        params=GraspParamSet.of("press", hands=("right",), wrist_position=(0.3, 0.7)),
        target="RightHand",
        stand="Front",
        sdf=sdf,
        node="lever",
    )
    down = math.radians(-35.0)
    press = Keyframes(
        (
            Key(0.0),
            Key(0.4, rotation=_axis_quat((0.0, 0.0, 1.0), down)),
            Key(1.2, rotation=_axis_quat((0.0, 0.0, 1.0), down)),
            Key(1.6),
        )
    )
    so.add_animation("Press", node="lever", duration_s=1.6, motion=press)
    so.set_property("material", "brass")
    so.set_property("Unlatched", False)
    so.add_slot("opener", positions=["Front"], hand_targets=["RightHand"], activities=["open"])
    so.add_behaviour("OpenDoor", DOOR_SCRIPT, activity="open")
    return smartobject.save(so, folder / "door_handle.xml")


def _axis_quat(axis: Sequence[float], angle: float) -> tuple[float, float, float, float]:
    a = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    s = math.sin(0.5 * angle)
    return (float(a[0] * s), float(a[1] * s), float(a[2] * s), math.cos(0.5 * angle))


def build_teapot(folder: Path) -> Path:
    """A teapot-like pot: grasp the handle, not the spout; two parameter sets."""
    part = shapes.teapot()
    mesh_path, analysis = _mesh_and_analysis(part, folder)
    so = SmartObject.from_analysis(
        analysis,
        name="Teapot",
        mesh=mesh_path.name,
        description="A teapot on a table (its base at the origin, the floor 0.75 m below). "
        "Hot tea: grasp it by the handle, never by the spout.",
    )
    so.add_node("pot", position=(0.0, shapes.POT_BODY_CENTRE_Y_M, 0.0), faces=[part.parts["pot"]])
    so.add_position("Front", position=(0.0, -0.75, -0.45), facing=(0.0, 0.0, 1.0))
    _add_handle_region(so, part, "pour", node="pot")
    so.add_grasp_params(
        "Handle",
        GraspParamSet.of(
            "carry",
            hands=("right", "left"),
            thumb="side",
            fingers=("thumb", "index", "middle", "ring"),
        ),
    )
    so.add_animation(
        "Pour", node="pot", duration_s=2.0, motion=Rotate((0.0, 0.0, 1.0), math.radians(-50.0))
    )
    so.set_property("mass", 0.9)
    so.set_property("material", "porcelain")
    so.set_property("Contents", "tea")
    so.set_property("temperature", 353.15, unit="K")
    so.set_property("capacity", 0.0012, unit="m3")
    so.add_slot("pourer", positions=["Front"], hand_targets=["RightHand"], activities=["pour"])
    so.add_behaviour("PourTea", TEAPOT_SCRIPT, activity="pour")
    return smartobject.save(so, folder / "teapot.xml")


def build_mug(folder: Path) -> Path:
    """The bundled mug: one handle region, drunk from with the right hand."""
    part = shapes.mug()
    mesh_path, analysis = _mesh_and_analysis(part, folder)
    so = SmartObject.from_analysis(
        analysis,
        name="Mug",
        mesh=mesh_path.name,
        description="A coffee mug on a table (its base at the origin, the floor 0.75 m below).",
    )
    # 0.25 m from the table's edge (the table is 0.6 m deep): a person's thighs and arms
    # keep clear of it, and the hand reaches the handle with the arm out in front, not
    # folded against the belly.
    so.add_position("Front", position=(0.0, -0.75, 0.55), facing=(0.0, 0.0, -1.0))
    _add_handle_region(so, part, "drink")
    so.set_property("mass", 0.35)
    so.set_property("material", "ceramic")
    so.set_property("Contents", "coffee")
    so.add_slot("drinker", positions=["Front"], hand_targets=["RightHand"], activities=["drink"])
    so.add_behaviour("Drink", MUG_SCRIPT, activity="drink")
    return smartobject.save(so, folder / "mug.xml")


BUILDERS: dict[str, Callable[[Path], Path]] = {
    "mug": build_mug,
    "wheel": build_wheel,
    "door_handle": build_door_handle,
    "teapot": build_teapot,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Build every example (or those named) under ``--out``."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("names", nargs="*", help=f"some of {', '.join(BUILDERS)} (default: all)")
    p.add_argument("--out", default=str(HERE), help="folder to write <name>/ folders into")
    args = p.parse_args(argv)
    unknown = [n for n in args.names if n not in BUILDERS]
    if unknown:
        p.error(f"unknown example {unknown[0]!r}; choose from {', '.join(BUILDERS)}")
    for name in args.names or BUILDERS:
        folder = Path(args.out) / name
        folder.mkdir(parents=True, exist_ok=True)
        written = BUILDERS[name](folder)
        obj = smartobject.load(written)
        print(
            f"{written}: {len(obj.features.tubes)} tubes, {len(obj.grasp_regions)} grasp "
            f"regions, {len(obj.hand_targets)} hand targets, {len(obj.animations)} animations"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
