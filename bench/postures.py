"""How the virtual humans' postures read: the numbers behind the pictures (issue 11).

For the mug (walk, reach the handle, pick it up) and the wheel (walk, grasp both rims, the
turn, then walk home) with the p5 female, the p50 male and the p95 male:

- at the mug: the deepest pelvis drop (cm below standing) and knee flexion (deg) while
  the hand reaches and grasps, the trunk's bend split into hip flexion (the pelvis's
  pitch) and spine flexion (the three spine joints), and the resting (left) upper arm's
  angle from the vertical in the body's sagittal plane (+ forward, - backward);
- at the wheel: the deepest pelvis drop and knee flexion while the hands hold the rim;
- walking home from the wheel: the arms' distance from the body, as the upper arm's
  angle out from the trunk's side (deg) and the wrist's distance out from the hip (cm),
  the most of both arms from the first second of the walk on.

Also each run's CPU time (``time.process_time``) beside wall time. Run:
``.venv/bin/python bench/postures.py [--bodies p5-female p50-male p95-male] [--views DIR]``
(``--views`` writes a side view PNG of each body at the mug grasp).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from pathlib import Path

import numpy as np
from handhold.human import Human
from handhold.human.body import BODY_JOINTS, joint_angles
from handhold.sim import Simulation
from handhold.smartobject.xmlio import load as read

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
J = {n: k for k, n in enumerate(BODY_JOINTS)}


def _pitch(r: np.ndarray) -> float:
    """Forward pitch (deg) of a rotation about the body's x axis: + bends forward."""
    return math.degrees(math.atan2(r[2, 1], r[1, 1]))


def _state(h: object) -> dict[str, float]:
    """The posture numbers of human ``h`` now."""
    m = h.body.body_matrices(h.pose(), h.root_matrix())  # type: ignore[attr-defined]
    root = h.root_matrix()  # type: ignore[attr-defined]
    local = np.linalg.inv(root)
    rot = h.rotations  # type: ignore[attr-defined]
    hips_y = float(m[J["hips"], 1, 3] - root[1, 3])
    stand = float(h.body.offsets[0][1])  # type: ignore[attr-defined]
    knees = [
        math.degrees(joint_angles(f"{s}LowerLeg", rot[J[f"{s}LowerLeg"]])["flexion"])
        for s in ("left", "right")
    ]
    spine = sum(
        math.degrees(joint_angles(n, rot[J[n]])["flexion"])
        for n in ("spine", "chest", "upperChest")
    )
    pelvis = _pitch(rot[J["hips"]])
    out = {
        "drop_cm": 100 * (stand - hips_y),
        "knee_deg": max(knees),
        "hip_deg": pelvis,
        "spine_deg": spine,
    }
    for s in ("left", "right"):
        # The upper arm's direction (its bone's +x for the left, -x for the right) in the
        # body's frame: forward z, left x, up y.
        sign = 1.0 if s == "left" else -1.0
        d = local[:3, :3] @ (m[J[f"{s}UpperArm"], :3, :3] @ np.array([sign, 0.0, 0.0]))
        out[f"{s}_fwd_deg"] = math.degrees(math.atan2(d[2], -d[1]))
        # Out from the trunk's side: the angle of the arm out of the trunk's sagittal plane.
        trunk = m[J["upperChest"], :3, :3]
        dt = trunk.T @ (m[J[f"{s}UpperArm"], :3, :3] @ np.array([sign, 0.0, 0.0]))
        out[f"{s}_out_deg"] = math.degrees(math.asin(max(-1.0, min(1.0, sign * dt[0]))))
        wrist = local @ m[J[f"{s}Hand"], :, 3]
        hip = local @ m[J[f"{s}UpperLeg"], :, 3]
        out[f"{s}_wrist_out_cm"] = 100 * (abs(wrist[0]) - abs(hip[0]))
    return out


def mug(preset: str, views: Path | None) -> dict[str, float]:
    so = read(EXAMPLES / "mug" / "mug.xml")
    sim = Simulation()
    sim.add_object("mug", so, position=(0.0, 0.75, 0.0))
    sim.add_obstacle("table", min_xz=(-0.4, -0.3), max_xz=(0.4, 0.3), height_m=0.75)
    h = sim.add_human("human", Human.preset(preset), position=(0.0, 0.0, 4.45), facing=(0, 0, -1))
    w = h.walk_to(("mug", "Front"))
    sim.run_until(lambda: w.status != "running", max_s=30)
    r = h.reach("right", ("mug", "RightHand"))
    states = []
    sim.run_until(lambda: r.status != "running", max_s=6)
    g = h.grasp("right", ("mug", "Handle"))
    while g.status == "running" and sim.time_s < 60:
        sim.step()
        states.append(_state(h))
    assert g.status == "done", g.reason
    at = _state(h)
    if views is not None:
        from handhold.export.pictures import render_frame
        from handhold.render import View
        from PIL import Image

        img = render_frame(
            sim, sim.frames[-1], size=(480, 480), view=View(azimuth_deg=90, elevation_deg=5)
        )
        views.mkdir(parents=True, exist_ok=True)
        Image.fromarray(img).save(views / f"mug-side-{preset}.png")
    return {
        "drop_cm": max(s["drop_cm"] for s in states),
        "knee_deg": max(s["knee_deg"] for s in states),
        "hip_deg": at["hip_deg"],
        "spine_deg": at["spine_deg"],
        "rest_arm_fwd_deg": at["left_fwd_deg"],
    }


def wheel(preset: str) -> dict[str, float]:
    so = read(EXAMPLES / "wheel" / "wheel.xml")
    sim = Simulation()
    sim.add_object("wheel", so, position=(0.0, 1.05, 0.0))
    home = (1.2, 0.0, 2.5)
    h = sim.add_human("op", Human.preset(preset), position=home, facing=(0, 0, -1))
    w = h.walk_to(("wheel", "FrontPosition"))
    sim.run_until(lambda: w.status != "running", max_s=30)
    grips = [h.grasp("left", ("wheel", "RimLeft")), h.grasp("right", ("wheel", "RimRight"))]
    sim.run_until(lambda: all(g.status != "running" for g in grips), max_s=8)
    sim.scene.start_animation("wheel", "Turn")
    held = []
    for _ in range(round(so.animation("Turn").duration_s / sim.clock.step_s)):
        sim.step()
        held.append(_state(h))
    for s in ("left", "right"):
        h.release(s)
    back = h.walk_to(home)
    t0 = sim.time_s
    walking = []
    while back.status == "running" and sim.time_s < t0 + 20:
        sim.step()
        if sim.time_s > t0 + 1.0:
            walking.append(_state(h))
    return {
        "drop_cm": max(s["drop_cm"] for s in held),
        "knee_deg": max(s["knee_deg"] for s in held),
        "walk_out_deg": max(max(s["left_out_deg"], s["right_out_deg"]) for s in walking),
        "walk_wrist_out_cm": max(
            max(s["left_wrist_out_cm"], s["right_wrist_out_cm"]) for s in walking
        ),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bodies", nargs="+", default=["p5-female", "p50-male", "p95-male"])
    ap.add_argument("--views", type=Path, default=None)
    ap.add_argument("--only", choices=["mug", "wheel"], default=None, help="run one scenario")
    args = ap.parse_args()
    py = f"{platform.python_implementation()} {platform.python_version()}"
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {py}")
    print()
    print(
        "| body | mug: pelvis drop cm | knee deg | hip deg | spine deg | resting arm deg fwd "
        "| wheel: pelvis drop cm | knee deg | walk home: arm out deg | wrist out cm "
        "| CPU s | wall s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for preset in args.bodies:
        c0, w0 = time.process_time(), time.perf_counter()
        nan = dict.fromkeys(("drop_cm", "knee_deg", "hip_deg", "spine_deg"), math.nan)
        a = (
            mug(preset, args.views)
            if args.only != "wheel"
            else {**nan, "rest_arm_fwd_deg": math.nan}
        )
        b = (
            wheel(preset)
            if args.only != "mug"
            else {**nan, "walk_out_deg": math.nan, "walk_wrist_out_cm": math.nan}
        )
        c1, w1 = time.process_time(), time.perf_counter()
        print(
            f"| {preset} | {a['drop_cm']:.1f} | {a['knee_deg']:.0f} | {a['hip_deg']:.0f} "
            f"| {a['spine_deg']:.0f} | {a['rest_arm_fwd_deg']:+.0f} | {b['drop_cm']:.1f} "
            f"| {b['knee_deg']:.0f} | {b['walk_out_deg']:.0f} | {b['walk_wrist_out_cm']:.1f} "
            f"| {c1 - c0:.1f} | {w1 - w0:.1f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
