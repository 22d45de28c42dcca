"""One simulation step of every virtual human, with the limbs solved in batches.

Order within a step (all humans at once where it says *batch*): each human's walk, trunk
lean and resting arms; the bodies' forward kinematics (*batch*, numpy); the gaze; every
arm that has a target, in one call of the Rust arm solver (*batch*); every leg
(*batch*, numpy two-bone IK); the forward kinematics again to read where the hands are;
then each human's arrivals, finger closing and carried objects.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from handhold._typing import FloatArray
from handhold.human.body import BODY_JOINTS, HAND_FRAME_IN_BONE, JOINT_LIMITS_DEG
from handhold.human.ik import ArmSolutions, body_matrices, solve_arms, solve_legs

if TYPE_CHECKING:
    from handhold.human.agent import SimHuman
    from handhold.sim import Simulation

ELBOW_MAX_RAD = math.radians(JOINT_LIMITS_DEG["lowerArm"]["flexion"][1])
CROUCH_COST = 100.0
"""Degrees of trunk bend a metre of knee crouch costs when choosing a posture: a 10 cm
crouch weighs as much as a 10 degree bend."""
LOOKAHEAD_S = 0.6
"""How far ahead (s) a held, moving target is checked against the arm's reach."""
FULL_REACH = 0.97
"""Fraction of the arm's length beyond which a held target makes the trunk bend."""

CLEARANCE_M = 0.005
"""An arm sunk deeper than this into the body (m) looks for a clearer elbow swivel."""
SWIVEL_TRIES_DEG = np.array([d * s for d in range(10, 181, 10) for s in (1, -1)][:-1], float)
"""Swivels tried for that, nearest the current one first (degrees from it)."""
HAND_SLACK_DEG = (0.45, 0.9)
"""When no swivel clears the body with the hand exactly on its goal orientation (a tight
wrist leaves one swivel), the hand may turn this far off it about one of its axes (its
position stays on the target): within the 1 degree a reach arrives within ..."""
HAND_SLACK_MOVING_DEG = (3.0, 6.0)
"""... and this far on its way to a target, or holding one that moves (a turning rim,
where only the position is held)."""


def _axis_turns(slack: tuple[float, ...]) -> FloatArray:
    from scipy.spatial.transform import Rotation

    turns = [np.eye(3)]
    for a in slack:
        for axis in np.eye(3):
            for sign in (1.0, -1.0):
                turns.append(Rotation.from_rotvec(axis * sign * math.radians(a)).as_matrix())
    return np.array(turns)


_HAND_TURNS = _axis_turns(HAND_SLACK_DEG)
_HAND_TURNS_MOVING = _axis_turns(HAND_SLACK_MOVING_DEG)

__all__ = ["fk_all", "step_humans"]

_J = {name: k for k, name in enumerate(BODY_JOINTS)}
HEEL_OFF_RAD = math.radians(15.0)
"""Ankle dorsiflexion beyond which a stance foot lifts its heel (the limit is 20 deg)."""


def fk_all(humans: list[SimHuman]) -> FloatArray:
    """(n, J, 4, 4) world matrices of the humans' bodies now (one vectorised pass)."""
    if not humans:
        return np.zeros((0, len(BODY_JOINTS), 4, 4))
    offsets = np.stack([h.body.offsets for h in humans])
    rotations = np.stack([h.rotations for h in humans])
    hips = np.stack([h.body.offsets[0] + h.hips_offset for h in humans])
    roots = np.stack([h.root_matrix() for h in humans])
    rest = humans[0].body.rest_rotations()
    return body_matrices(offsets, rotations, hips, roots, rest)


def _foot_forward(yaw: FloatArray) -> FloatArray:
    return np.stack([np.sin(yaw), np.zeros_like(yaw), np.cos(yaw)], axis=-1)


def step_humans(sim: Simulation, t: float, dt: float) -> None:
    """Advance every human of ``sim`` to time ``t`` (module docstring)."""
    humans = list(sim.humans.values())
    if not humans:
        return
    for h in humans:
        h._update_walk(t)
        h._update_lean(dt)
        h._rest_arms()
    for h in humans:
        h._update_look(dt, t)
    m = fk_all(humans)
    # ---- arms, one batch
    rows: list[tuple[int, str]] = []
    wrists, hands, uppers, lowers, rights, hints = [], [], [], [], [], []
    for i, h in enumerate(humans):
        for side in ("left", "right"):
            goal = h._arm_goal(side, t)
            if goal is None:
                continue
            parent = m[i, _J[f"{side}Shoulder"]]
            shoulder = m[i, _J[f"{side}UpperArm"], :3, 3]
            r = parent[:3, :3]
            rows.append((i, side))
            wrists.append(r.T @ (goal[:3, 3] - shoulder))
            hands.append(r.T @ goal[:3, :3] @ HAND_FRAME_IN_BONE[side].T)
            uppers.append(h.body.upper_arm_m)
            lowers.append(h.body.forearm_m)
            rights.append(side == "right")
            hints.append(h.arms[side].swivel)
    errors: dict[int, dict[str, str]] = {}
    if rows:
        w_arr = np.array(wrists)

        def solve() -> ArmSolutions:
            return solve_arms(
                upper_m=uppers,
                lower_m=lowers,
                right=rights,
                wrist_in_shoulder=w_arr,
                hand_in_shoulder=np.array(hands),
                swivel_hint=np.array(hints),
            )

        sol = solve()
        # A held target that moves (a turning wheel) is looked at LOOKAHEAD_S ahead: if it
        # will be near the arm's full reach, the trunk starts bending for it now.
        for k, (i, side) in enumerate(rows):
            arm = humans[i].arms[side]
            if arm.mode != "hold" or arm.target is None:
                continue
            ahead = arm.target(t + LOOKAHEAD_S)
            j = _J[f"{side}UpperArm"]
            far = np.linalg.norm(ahead[:3, 3] - m[i, j, :3, 3]) > FULL_REACH * (
                uppers[k] + lowers[k]
            )
            if far:
                humans[i]._near_full_reach(side, ahead, t)
        # While the trunk is still bending towards a far target, or a held target moves a
        # little out of reach, aim at the nearest reachable point on the way instead.
        short = [
            k
            for k, (i, side) in enumerate(rows)
            if sol.error[k] is not None
            and np.isfinite(sol.short_m[k])
            and (humans[i]._still_approaching(side, t) or humans[i].arms[side].mode == "hold")
        ]
        if short:
            l1, l2 = np.array(uppers)[short], np.array(lowers)[short]
            reach = (l1 + l2) * (1 - 1e-9)
            folded = np.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * math.cos(ELBOW_MAX_RAD)) * (1 + 1e-9)
            d = np.linalg.norm(w_arr[short], axis=1)
            w_short = w_arr[short] * (np.clip(d, folded, reach) / d)[:, None]
            w_arr[short] = w_short
            sol = solve()
        for k, (i, side) in enumerate(rows):
            h = humans[i]
            err = sol.error[k]
            if err is not None:
                errors.setdefault(i, {})[side] = f"the {side} hand cannot reach: {err}"
                continue
            j = _J[f"{side}UpperArm"]
            h.rotations[j] = sol.shoulder[k]
            h.rotations[j + 1] = sol.elbow[k]
            h.rotations[j + 2] = sol.wrist[k]
            h.arms[side].swivel = float(sol.swivel[k])
            h.arms[side].orientation_error = float(sol.orientation_error[k])
        _clear_of_the_body(humans, rows, w_arr, np.array(hands), uppers, lowers, errors, t, dt)
    # ---- legs, one batch
    hip_pts, ankle_goals, forwards, pelvis, thighs, shanks = [], [], [], [], [], []
    for i, h in enumerate(humans):
        for s, side in enumerate(("left", "right")):
            hip_pts.append(m[i, _J[f"{side}UpperLeg"], :3, 3])
            ankle_goals.append(h.ankles[s])
            forwards.append(_foot_forward(np.array(h.ankle_yaw[s])))
            pelvis.append(m[i, _J["hips"], :3, :3])
            thighs.append(h.body.thigh_m)
            shanks.append(h.body.shank_m)
    legs = {
        "hip": np.array(hip_pts),
        "forward": np.array(forwards),
        "pelvis": np.array(pelvis),
        "thigh_m": np.array(thighs),
        "shank_m": np.array(shanks),
    }
    ankles = np.array(ankle_goals)
    thigh, knee, foot, _ = solve_legs(ankle=ankles, **legs)
    # Heel-off: a foot whose ankle would dorsiflex past HEEL_OFF_RAD pivots about its
    # ball (which stays planted) so the heel lifts, as in the push-off of a step.
    ball = np.array(
        [h.body.offsets[_J[f"{side}Toes"]] for h in humans for side in ("left", "right")]
    )
    pitch = np.zeros(len(ankles))
    for _ in range(3):
        dorsi = -np.arctan2(foot[:, 2, 1], foot[:, 1, 1])
        pitch = np.maximum(0.0, pitch + dorsi - HEEL_OFF_RAD)
        if not np.any(pitch > 0.0):
            break
        f = legs["forward"]
        up = np.broadcast_to([0.0, 1.0, 0.0], f.shape)
        ball_w = ankles + ball[:, 1:2] * up + ball[:, 2:3] * f  # the ball when flat
        c, sn = np.cos(pitch)[:, None], np.sin(pitch)[:, None]
        # The ankle relative to the ball, (0, -dy, -dz) in the flat foot, turned by pitch.
        dy, dz = -ball[:, 1:2], -ball[:, 2:3]
        rel = (dy * c - dz * sn) * up + (dy * sn + dz * c) * f
        thigh, knee, foot, _ = solve_legs(ankle=ball_w + rel, foot_pitch=pitch, **legs)
    toes_pitch = pitch
    k = 0
    for h in humans:
        for side in ("left", "right"):
            j = _J[f"{side}UpperLeg"]
            h.rotations[j], h.rotations[j + 1], h.rotations[j + 2] = thigh[k], knee[k], foot[k]
            cp, sp = math.cos(toes_pitch[k]), math.sin(toes_pitch[k])
            h.rotations[j + 3] = np.array([[1.0, 0, 0], [0, cp, sp], [0, -sp, cp]])  # toes flat
            k += 1
    # ---- where the hands are now
    m = fk_all(humans)
    for i, h in enumerate(humans):
        reached = {
            side: m[i, _J[f"{side}Hand"]]
            for side in ("left", "right")
            if h.arms[side].mode != "rest"
        }
        h._after_arms(t, reached, errors.get(i, {}))


def _clear_of_the_body(
    humans: list[SimHuman],
    rows: list[tuple[int, str]],
    wrists: FloatArray,
    hands: FloatArray,
    uppers: list[float],
    lowers: list[float],
    errors: dict[int, dict[str, str]],
    t: float,
    dt: float,
) -> None:
    """An arm whose capsules sink into the torso, the head or the other arm by more than
    CLEARANCE_M swings its elbow round (other swivels, nearest first, the hand on the same
    point, every limit kept; the hand's orientation off by HAND_SLACK_DEG at most, least
    first) to the first that clears the body, or else the least deep."""
    from handhold.human.capsules import arm_penetration

    solved = [k for k, (i, side) in enumerate(rows) if side not in errors.get(i, {})]
    if not solved:
        return
    m = fk_all(humans)
    statures = np.array([h.body.stature_m for h in humans])
    depth_now = {side: arm_penetration(statures, m, side) for side in ("left", "right")}
    for k in solved:
        i, side = rows[k]
        h = humans[i]
        if depth_now[side][i] <= CLEARANCE_M:
            continue
        here = h.arms[side].swivel
        # Hand orientations a little off the goal (least first), each with every swivel.
        arm = h.arms[side]
        on_way = arm.mode == "reach" and t < arm.start_s + arm.duration_s
        moving = (
            arm.mode == "hold"
            and arm.target is not None
            and not np.allclose(arm.target(t), arm.target(t - dt))
        )
        turns = hands[k] @ (_HAND_TURNS_MOVING if on_way or moving else _HAND_TURNS)
        hints = np.tile(here + np.radians(SWIVEL_TRIES_DEG), len(turns))
        goals = np.repeat(turns, len(SWIVEL_TRIES_DEG), axis=0)
        n = len(hints)
        sol = solve_arms(
            upper_m=np.full(n, uppers[k]),
            lower_m=np.full(n, lowers[k]),
            right=np.full(n, side == "right"),
            wrist_in_shoulder=np.repeat(wrists[k : k + 1], n, axis=0),
            hand_in_shoulder=goals,
            swivel_hint=hints,
        )
        j = _J[f"{side}UpperArm"]
        trial = np.repeat(h.rotations[None], n, axis=0)
        trial[:, j], trial[:, j + 1], trial[:, j + 2] = sol.shoulder, sol.elbow, sol.wrist
        missed = h.arms[side].orientation_error + 1e-9  # no worse a wrist than now
        ok = np.array(
            [
                e is None and x < 1e-9 and o <= missed
                for e, x, o in zip(sol.error, sol.limit_excess, sol.orientation_error, strict=True)
            ]
        )
        if not ok.any():
            continue
        root = np.repeat(h.root_matrix()[None], n, axis=0)
        bodies = body_matrices(
            np.repeat(h.body.offsets[None], n, axis=0),
            trial,
            np.repeat((h.body.offsets[0] + h.hips_offset)[None], n, axis=0),
            root,
            h.body.rest_rotations(),
        )
        depth = arm_penetration(np.full(n, h.body.stature_m), bodies, side)
        good = np.flatnonzero(ok & (depth <= CLEARANCE_M))
        pick = int(good[0]) if len(good) else int(np.argmin(np.where(ok, depth, np.inf)))
        h.rotations[j], h.rotations[j + 1], h.rotations[j + 2] = (
            sol.shoulder[pick],
            sol.elbow[pick],
            sol.wrist[pick],
        )
        h.arms[side].swivel = float(sol.swivel[pick])


def posture_for(
    h: SimHuman, side: str, goal: FloatArray, *, exact_orientation: bool = True
) -> tuple[float, float] | None:
    """The least trunk bend and knee crouch ``(lean_rad, crouch_m)`` with which ``side``'s
    arm meets ``goal`` exactly within its limits (or, failing that, reaches its position
    with the least orientation error); None when no bend and crouch bring it within reach.

    With ``exact_orientation`` False only the wrist's position counts (a held, moving
    target near full reach), and the posture leaves the arm some slack.

    Candidates: lean 0..LEAN_MAX_RAD in 5 degree steps, crouch 0..CROUCH_MAX of stature in
    2 % steps; the cost is degrees of lean + CROUCH_COST x metres of crouch.
    """
    from handhold.hand import _rot_x
    from handhold.human.agent import CROUCH_MAX, LEAN_MAX_RAD

    leans = np.arange(0.0, LEAN_MAX_RAD + 1e-9, math.radians(5.0))
    crouches = np.arange(0.0, CROUCH_MAX + 1e-9, 0.02) * h.body.stature_m
    cands = [(float(a), float(c)) for a in leans for c in crouches]
    saved_r, saved_h = h.rotations.copy(), h.hips_offset.copy()
    wrists, hands = [], []
    try:
        for lean, crouch in cands:
            for name in ("spine", "chest", "upperChest"):
                h.rotations[_J[name]] = _rot_x(lean / 3)
            h.hips_offset = saved_h - [0.0, crouch - h.crouch, 0.0]
            m = fk_all([h])[0]
            r = m[_J[f"{side}Shoulder"], :3, :3]
            wrists.append(r.T @ (goal[:3, 3] - m[_J[f"{side}UpperArm"], :3, 3]))
            hands.append(r.T @ goal[:3, :3] @ HAND_FRAME_IN_BONE[side].T)
    finally:
        h.rotations[:] = saved_r
        h.hips_offset = saved_h
    n = len(cands)
    sol = solve_arms(
        upper_m=np.full(n, h.body.upper_arm_m),
        lower_m=np.full(n, h.body.forearm_m),
        right=np.full(n, side == "right"),
        wrist_in_shoulder=np.array(wrists),
        hand_in_shoulder=np.array(hands),
    )
    cost = np.array([math.degrees(a) + CROUCH_COST * c for a, c in cands])
    ok = np.array([e is None for e in sol.error])
    if not ok.any():
        return None
    if exact_orientation:
        exact = ok & (sol.orientation_error < 1e-9) & (sol.limit_excess < 1e-9)
        if exact.any():
            return cands[int(np.argmin(np.where(exact, cost, np.inf)))]
        # The orientation cannot be met: the cheapest posture within 5 degrees of the best.
        err = sol.orientation_error + 10 * sol.limit_excess
        best = float(np.min(np.where(ok, err, np.inf)))
        near = ok & (err <= best + math.radians(5.0))
        return cands[int(np.argmin(np.where(near, cost, np.inf)))]
    # Reach only: the cheapest posture that leaves some slack in the arm.
    dist = np.linalg.norm(np.array(wrists), axis=1)
    slack = ok & (dist <= FULL_REACH * (h.body.upper_arm_m + h.body.forearm_m))
    pick = slack if slack.any() else ok
    return cands[int(np.argmin(np.where(pick, cost, np.inf)))]
