"""The core's arm clearance search (``crates/handhold-core/src/clearance.rs``) against the
Python capsule model: the same overlap, and a clear swivel whenever a dense scan of
full IK solutions finds one."""

from __future__ import annotations

import math

import numpy as np
import pytest
from handhold.human import Human
from handhold.human.body import BODY_JOINTS, HAND_FRAME_IN_BONE
from handhold.human.capsules import arm_penetration
from handhold.human.ik import clear_arms, solve_arms
from handhold.human.stepper import _AGAINST_LOWER, _ARM_CAPSULES, arm_obstacles, fk_all
from handhold.sim import Simulation

J = {name: k for k, name in enumerate(BODY_JOINTS)}


def _reaching(preset: str, side: str, local: tuple[float, float, float]) -> Simulation:
    """A human reaching across its body (the forearm near the torso) for a hand frame it
    can take exactly: the one it reaches for an unrotated goal there."""
    rotation = np.eye(3)
    for attempt in range(2):
        sim = Simulation(record=False)
        h = sim.add_human("h", Human.preset(preset), position=(0, 0, 0), facing=(0, 0, 1))
        goal = np.eye(4)
        goal[:3, :3], goal[:3, 3] = rotation, local
        h.reach(side, lambda t, goal=goal: goal, duration_s=0.3)
        if attempt == 0:
            sim.run(0.5)
            rotation = h.hand_frame(side)[:3, :3]
    return sim


def _arm_problem(sim: Simulation, side: str) -> dict[str, np.ndarray]:
    """The stepper's clearance inputs for ``side``'s arm of the only human, now."""
    h = sim.humans["h"]
    m = fk_all([h])
    parent, upper = J[f"{side}Shoulder"], J[f"{side}UpperArm"]
    r_t = m[0, parent, :3, :3].T
    goal = h.arms[side].target(sim.time_s)  # type: ignore[misc]
    wrist = r_t @ (goal[:3, 3] - m[0, upper, :3, 3])
    hand = r_t @ goal[:3, :3] @ HAND_FRAME_IN_BONE[side].T
    stature = np.array([h.body.stature_m])
    return {
        "upper_m": np.array([h.body.upper_arm_m]),
        "lower_m": np.array([h.body.forearm_m]),
        "right": np.array([side == "right"]),
        "wrist_in_shoulder": wrist[None],
        "hand": hand,
        "swivel": np.array([h.arms[side].swivel]),
        "max_orientation_error": np.array([h.arms[side].orientation_error]),
        "arm_capsules": _ARM_CAPSULES[None] * stature[:, None],
        "against": arm_obstacles(m, stature, np.array([0]), [side]),
        "against_lower": _AGAINST_LOWER,
        "m": m,
        "stature": stature,
    }


def _depth_of(sim: Simulation, side: str, p: dict[str, np.ndarray], sol: object) -> float:
    """arm_penetration (numpy) of the body with ``side``'s arm set to ``sol`` (row 0)."""
    h = sim.humans["h"]
    rot = h.rotations.copy()[None]
    j = J[f"{side}UpperArm"]
    rot[0, j], rot[0, j + 1], rot[0, j + 2] = sol.shoulder[0], sol.elbow[0], sol.wrist[0]  # type: ignore[attr-defined]
    return float(arm_penetration(p["stature"], fk_all([h], rot), side)[0])


CASES = [  # (sunk swivels and clear ones; or sunk at every swivel, the last two)
    ("p5-female", "right", (0.0, 1.0, 0.15)),
    ("p5-female", "right", (0.0, 1.0, 0.3)),
    ("p50-male", "right", (0.1, 1.2, 0.3)),
    ("p50-male", "right", (0.0, 1.2, 0.15)),
    ("p50-male", "right", (-0.1, 1.0, 0.15)),
    ("p50-male", "left", (-0.1, 1.0, 0.15)),
    ("p95-male", "left", (0.0, 1.0, 0.15)),
]


@pytest.mark.parametrize(("preset", "side", "local"), CASES)
def test_core_overlap_equals_the_capsule_model(
    preset: str, side: str, local: tuple[float, float, float]
) -> None:
    sim = _reaching(preset, side, local)
    sim.run(0.15)  # on the way: the arm crosses the body
    p = _arm_problem(sim, side)
    args = {k: v for k, v in p.items() if k not in ("hand", "m", "stature")}
    for swivel in np.radians([-90.0, -30.0, 0.0, 40.0, 120.0]):
        sol = solve_arms(
            upper_m=p["upper_m"],
            lower_m=p["lower_m"],
            right=p["right"],
            wrist_in_shoulder=p["wrist_in_shoulder"],
            hand_in_shoulder=p["hand"][None],
            swivel_hint=[swivel],
        )
        core = clear_arms(
            **{**args, "swivel": sol.swivel},
            hands_in_shoulder=p["hand"][None, None],
            search=False,
        ).depth_before[0]
        assert core == pytest.approx(_depth_of(sim, side, p, sol), abs=1e-12)


@pytest.mark.parametrize(("preset", "side", "local"), CASES)
def test_search_clears_the_arm_when_a_dense_scan_can(
    preset: str, side: str, local: tuple[float, float, float]
) -> None:
    sim = _reaching(preset, side, local)
    sim.run(0.15)
    p = _arm_problem(sim, side)
    args = {k: v for k, v in p.items() if k not in ("hand", "m", "stature")}
    # The swivel it would keep, then a sunk one: the worst of a coarse scan.
    scan = np.radians(np.arange(-180.0, 180.0, 1.0))
    n = len(scan)
    sols = solve_arms(
        upper_m=np.repeat(p["upper_m"], n),
        lower_m=np.repeat(p["lower_m"], n),
        right=np.repeat(p["right"], n),
        wrist_in_shoulder=np.repeat(p["wrist_in_shoulder"], n, axis=0),
        hand_in_shoulder=np.repeat(p["hand"][None], n, axis=0),
        swivel_hint=scan,
    )
    exact = (sols.limit_excess < 1e-9) & (sols.orientation_error < 1e-9)
    depth = clear_arms(
        **{
            k: (np.repeat(v, n, axis=0) if k not in ("against_lower",) else v)
            for k, v in args.items()
        }
        | {"swivel": sols.swivel, "max_orientation_error": np.zeros(n)},
        hands_in_shoulder=np.repeat(p["hand"][None, None], n, axis=0),
        search=False,
    ).depth_before
    sunk = np.flatnonzero(exact & (depth > 0.02))
    assert len(sunk), "the case must sink the arm at some exact swivel"
    start = int(sunk[0])
    got = clear_arms(
        **args | {"swivel": sols.swivel[start : start + 1], "max_orientation_error": np.zeros(1)},
        hands_in_shoulder=p["hand"][None, None],
    )
    assert got.depth_before[0] == pytest.approx(depth[start])
    clear = exact & (depth <= 0.004)
    if not clear.any():
        assert not got.changed[0] or got.depth[0] < got.depth_before[0] - 0.001
        return
    # A clear swivel exists: the search takes one, within 4 mm, no further from the start
    # than the nearest clear swivel of the scan (plus one scan step), limits kept.
    assert got.changed[0] and got.depth[0] <= 0.004 + 1e-12
    gap = np.abs(
        np.remainder(sols.swivel[clear] - sols.swivel[start] + math.pi, 2 * math.pi) - math.pi
    )
    moved = abs(math.remainder(got.swivel[0] - sols.swivel[start], 2 * math.pi))
    assert moved <= gap.min() + math.radians(1.0) + 1e-9
    sol = type(sols)(
        shoulder=got.shoulder,
        elbow=got.elbow,
        wrist=got.wrist,
        swivel=got.swivel,
        orientation_error=np.zeros(1),
        limit_excess=np.zeros(1),
        short_m=np.full(1, np.nan),
        error=[None],
    )
    assert _depth_of(sim, side, p, sol) == pytest.approx(got.depth[0], abs=1e-12)
