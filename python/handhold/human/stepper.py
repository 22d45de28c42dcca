"""One simulation step of every virtual human, with the limbs solved in batches.

Order within a step (all humans at once where it says *batch*): each human's walk, trunk
lean and resting arms; the bodies' forward kinematics (*batch*, numpy); the gaze; the roll
of every hand holding a moving grasp region (*batch*, :func:`follow_rolls`); every
arm that has a target, in one call of the Rust arm solver (*batch*); every leg
(*batch*, numpy two-bone IK); the forward kinematics again to read where the hands are;
then each human's arrivals, finger closing and carried objects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from handhold._typing import FloatArray
from handhold.human.body import BODY_JOINTS, HAND_FRAME_IN_BONE, JOINT_LIMITS_DEG
from handhold.human.ik import ArmSolutions, body_matrices, clear_arms, solve_arms, solve_legs

if TYPE_CHECKING:
    from handhold.human.agent import SimHuman
    from handhold.human.body import Human
    from handhold.sim import Simulation

ELBOW_MAX_RAD = math.radians(JOINT_LIMITS_DEG["lowerArm"]["flexion"][1])
CROUCH_COST = 600.0
"""Degrees of trunk bend a metre of knee crouch costs when choosing a posture: a 5 cm
crouch weighs as much as a 30 degree bend. A standing person reaching down to table
height hinges at the hips and barely flexes the knees; the knees bend for what the
bent trunk cannot reach (a low shelf, the floor)."""
CROUCH_STEPS = (0.0, 0.01, 0.02, 0.04, 0.07, 0.10)
"""The knee crouches tried (fractions of stature, up to
:data:`~handhold.human.agent.CROUCH_MAX`): finer where a small one will do."""
LOOKAHEAD_S = 0.6
"""How far ahead (s) a held, moving target is checked against the arm's reach."""
FULL_REACH = 0.97
"""Fraction of the arm's length beyond which a held target makes the trunk bend."""

CLEARANCE_M = 0.005
"""An arm sunk deeper than this into the body (m) looks for a clearer elbow swivel (the
core's ``ClearanceParams::sunk_m``; it swings to within 4 mm)."""
HAND_SLACK_DEG = (0.45, 0.9)
"""When no swivel clears the body with the hand exactly on its goal orientation (a tight
wrist leaves one swivel), the hand may turn this far off it about one of its axes (its
position stays on the target): within the 1 degree a reach arrives within ..."""
HAND_SLACK_MOVING_DEG = (3.0, 6.0)
"""... and this far on its way to a target, or holding one that moves (a turning rim,
where only the position is held)."""


def _axis_turns(slack: tuple[float, ...]) -> FloatArray:
    """The identity, then turns by each angle of ``slack`` (degrees) about +-x, +-y, +-z
    (Rodrigues' formula: no scipy import on a simulation's first step)."""
    turns = [np.eye(3)]
    for a in slack:
        for axis in np.eye(3):
            for sign in (1.0, -1.0):
                k = np.cross(np.eye(3), axis * sign)  # the cross-product matrix of the axis
                t = math.radians(a)
                turns.append(np.eye(3) + math.sin(t) * k + (1.0 - math.cos(t)) * (k @ k))
    return np.array(turns)


_HAND_TURNS = _axis_turns(HAND_SLACK_DEG)
_HAND_TURNS_MOVING = _axis_turns(HAND_SLACK_MOVING_DEG)

__all__ = ["approach_frames", "fk_all", "follow_rolls", "step_humans"]

_J = {name: k for k, name in enumerate(BODY_JOINTS)}
HEEL_OFF_RAD = math.radians(15.0)
"""Ankle dorsiflexion beyond which a stance foot lifts its heel (the limit is 20 deg)."""


_SIDES = ("left", "right")
_HIPS = _J["hips"]
_LEGS = np.array([_J["leftUpperLeg"], _J["rightUpperLeg"]])
_TOES = np.array([_J["leftToes"], _J["rightToes"]])
_ARM = {side: (_J[f"{side}Shoulder"], _J[f"{side}UpperArm"]) for side in _SIDES}
_HAND_BONE_T = {side: np.ascontiguousarray(HAND_FRAME_IN_BONE[side].T) for side in _SIDES}


@dataclass(frozen=True, eq=False)
class _Bodies:
    """What does not change from frame to frame for a list of bodies (stacked)."""

    offsets: FloatArray  # (n, J, 3)
    hips_rest: FloatArray  # (n, 3) the hips joint's rest offset
    upper: FloatArray  # (n,) upper arm, forearm, thigh, shank lengths
    lower: FloatArray
    thigh: FloatArray  # (2n,) per leg, left then right of each human
    shank: FloatArray
    ball: FloatArray  # (2n, 3) the toes joints' offsets (the balls of the feet)
    rest: FloatArray  # (J, 3, 3) rest rotations


_cache: dict[tuple[Human, ...], _Bodies] = {}


def _bodies(humans: list[SimHuman]) -> _Bodies:
    key = tuple(h.body for h in humans)
    got = _cache.get(key)
    if got is None:
        offsets = np.stack([b.offsets for b in key])
        got = _Bodies(
            offsets=offsets,
            hips_rest=offsets[:, 0].copy(),
            upper=np.array([b.upper_arm_m for b in key]),
            lower=np.array([b.forearm_m for b in key]),
            thigh=np.repeat([b.thigh_m for b in key], 2),
            shank=np.repeat([b.shank_m for b in key], 2),
            ball=offsets[:, _TOES].reshape(-1, 3),
            rest=key[0].rest_rotations(),
        )
        _cache.clear()  # one scene at a time: keep the last
        _cache[key] = got
    return got


def _roots(humans: list[SimHuman]) -> FloatArray:
    """(n, 4, 4) the humans' node transforms (:meth:`SimHuman.root_matrix`, batched)."""
    yaw = np.array([h.yaw for h in humans])
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.zeros((len(humans), 4, 4))
    out[:, 0, 0], out[:, 0, 2], out[:, 2, 0], out[:, 2, 2] = c, s, -s, c
    out[:, 1, 1] = out[:, 3, 3] = 1.0
    out[:, :3, 3] = [(h.root_xz[0], h.floor_y, h.root_xz[1]) for h in humans]
    return out


def _placement(humans: list[SimHuman]) -> tuple[FloatArray, FloatArray]:
    """The bodies' hips positions (n, 3) and node transforms (n, 4, 4) now: fixed while a
    step solves the limbs."""
    b = _bodies(humans)
    return b.hips_rest + np.stack([h.hips_offset for h in humans]), _roots(humans)


def fk_all(
    humans: list[SimHuman],
    rotations: FloatArray | None = None,
    placement: tuple[FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """(n, J, 4, 4) world matrices of the humans' bodies now (one vectorised pass);
    ``rotations`` (n, J, 3, 3) stands in for the humans' own pose rotations and
    ``placement`` (:func:`_placement`) for their hips and nodes."""
    if not humans:
        return np.zeros((0, len(BODY_JOINTS), 4, 4))
    b = _bodies(humans)
    if rotations is None:
        rotations = np.stack([h.rotations for h in humans])
    hips, roots = _placement(humans) if placement is None else placement
    return body_matrices(b.offsets, rotations, hips, roots, b.rest)


def _foot_forward(yaw: FloatArray) -> FloatArray:
    return np.stack([np.sin(yaw), np.zeros_like(yaw), np.cos(yaw)], axis=-1)


def _rot_x_batch(a: FloatArray) -> FloatArray:
    """(n, 3, 3) rotations about x by the angles ``a`` (n,)."""
    c, s = np.cos(a), np.sin(a)
    out = np.zeros((len(a), 3, 3))
    out[:, 0, 0] = 1.0
    out[:, 1, 1], out[:, 1, 2], out[:, 2, 1], out[:, 2, 2] = c, -s, s, c
    return out


def start_queued_reaches(sim: Simulation) -> None:
    """A new step's room for reach starts (``Simulation(reach_starts_per_step=...)``):
    the reaches waiting since earlier steps start first, in call order; what is left is
    for the scripts after this step."""
    sim._reach_starts = 0
    budget = sim.reach_starts_per_step
    queue = sim._reach_queue
    while queue and budget is not None and sim._reach_starts < budget:
        h, hand, target, duration_s, handle = queue.pop(0)
        if handle.status == "running":
            sim._reach_starts += 1
            h.reach(hand, target, duration_s=duration_s, _handle=handle, _queued=True)


def step_humans(sim: Simulation, t: float, dt: float) -> None:
    """Advance every human of ``sim`` to time ``t`` (module docstring)."""
    humans = list(sim.humans.values())
    if not humans:
        return
    start_queued_reaches(sim)
    for h in humans:
        h._update_walk(t)
        h._update_lean(dt)
        h._rest_arms()
    for h in humans:
        h._update_look(dt, t)
    bodies = _bodies(humans)
    rot = np.stack([h.rotations for h in humans])  # written back after the limbs
    place = _placement(humans)
    m = fk_all(humans, rot, place)
    # ---- arms, one batch
    targets: dict[tuple[int, str], FloatArray] = {}
    for i, h in enumerate(humans):
        for side in _SIDES:
            target = h._arm_target(side, t)
            if target is not None:
                targets[i, side] = target
    held = [(i, side) for i, side in targets if humans[i]._follows_roll(side)]
    follow_rolls(humans, m, held, [targets[row] for row in held])
    rows = list(targets)
    goals = [humans[i]._turned(side, target) for (i, side), target in targets.items()]
    # The hands on their way: the goal on the approach, all at once.
    on_way = [
        (k, u)
        for k, (i, side) in enumerate(rows)
        if (u := humans[i]._approach_u(side, t)) is not None
    ]
    if on_way:
        arms = [humans[rows[k][0]].arms[rows[k][1]] for k, _ in on_way]
        frames = approach_frames(
            np.array([a.start_frame for a in arms]),
            np.array([goals[k] for k, _ in on_way]),
            np.array([u for _, u in on_way]),
            np.array([a.arc_m for a in arms]),
        )
        for (k, _), frame in zip(on_way, frames, strict=True):
            goals[k] = frame
    errors: dict[int, dict[str, str]] = {}
    if rows:
        who = np.array([i for i, _ in rows])
        parent_j = np.array([_ARM[side][0] for _, side in rows])
        upper_j = parent_j + 1
        g = np.array(goals)
        r = m[who, parent_j, :3, :3]
        r_t = np.swapaxes(r, 1, 2)
        w_arr = np.einsum("kij,kj->ki", r_t, g[:, :3, 3] - m[who, upper_j, :3, 3])
        hands = r_t @ g[:, :3, :3] @ np.array([_HAND_BONE_T[side] for _, side in rows])
        uppers, lowers = bodies.upper[who], bodies.lower[who]
        rights = np.array([side == "right" for _, side in rows])
        hints = np.array([humans[i].arms[side].swivel for i, side in rows])

        def solve() -> ArmSolutions:
            return solve_arms(
                upper_m=uppers,
                lower_m=lowers,
                right=rights,
                wrist_in_shoulder=w_arr,
                hand_in_shoulder=hands,
                swivel_hint=hints,
            )

        sol = solve()
        # A held target that moves (a turning wheel) is looked at LOOKAHEAD_S ahead: if it
        # will be near the arm's full reach, the trunk starts bending for it now.
        from handhold.human.agent import POSTURE_CHECK_S

        for k, (i, side) in enumerate(rows):
            arm = humans[i].arms[side]
            if arm.mode != "hold" or arm.target is None:
                continue
            if t - arm.posture_checked_s < POSTURE_CHECK_S:
                continue  # checked a moment ago (_near_full_reach would not look again)
            ahead = arm.target(t + LOOKAHEAD_S)
            far = np.linalg.norm(ahead[:3, 3] - m[i, upper_j[k], :3, 3]) > FULL_REACH * (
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
            l1, l2 = uppers[short], lowers[short]
            reach = (l1 + l2) * (1 - 1e-9)
            folded = np.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * math.cos(ELBOW_MAX_RAD)) * (1 + 1e-9)
            d = np.linalg.norm(w_arr[short], axis=1)
            w_short = w_arr[short] * (np.clip(d, folded, reach) / d)[:, None]
            w_arr[short] = w_short
            sol = solve()
        ok = np.array([e is None for e in sol.error])
        for k, (i, side) in enumerate(rows):
            err = sol.error[k]
            if err is not None:
                errors.setdefault(i, {})[side] = f"the {side} hand cannot reach: {err}"
            else:
                humans[i].arms[side].swivel = float(sol.swivel[k])
                humans[i].arms[side].orientation_error = float(sol.orientation_error[k])
        wo, jo = who[ok], upper_j[ok]
        rot[wo, jo] = sol.shoulder[ok]
        rot[wo, jo + 1] = sol.elbow[ok]
        rot[wo, jo + 2] = sol.wrist[ok]
        _clear_of_the_body(humans, rot, place, rows, g, w_arr, hands, uppers, lowers, errors, t, dt)
    # ---- legs, one batch (left then right leg of each human)
    legs = {
        "hip": m[:, _LEGS][:, :, :3, 3].reshape(-1, 3),
        "forward": _foot_forward(np.stack([h.ankle_yaw for h in humans]).reshape(-1)),
        "pelvis": np.repeat(m[:, _HIPS, :3, :3], 2, axis=0),
        "thigh_m": bodies.thigh,
        "shank_m": bodies.shank,
    }
    ankles = np.stack([h.ankles for h in humans]).reshape(-1, 3)
    thigh, knee, foot, _ = solve_legs(ankle=ankles, **legs)
    # Heel-off: a foot whose ankle would dorsiflex past HEEL_OFF_RAD pivots about its
    # ball (which stays planted) so the heel lifts, as in the push-off of a step.
    # Only the legs whose heel lifted (in any round) are solved again: the others' goals
    # are unchanged.
    pitch = np.zeros(len(ankles))
    lifted = np.zeros(len(ankles), dtype=bool)
    for _ in range(3):
        dorsi = -np.arctan2(foot[:, 2, 1], foot[:, 1, 1])
        pitch = np.maximum(0.0, pitch + dorsi - HEEL_OFF_RAD)
        if not np.any(pitch > 0.0):
            break
        lifted |= pitch > 0.0
        a = np.flatnonzero(lifted)
        ball = bodies.ball[a]
        f = legs["forward"][a]
        up = np.broadcast_to([0.0, 1.0, 0.0], f.shape)
        ball_w = ankles[a] + ball[:, 1:2] * up + ball[:, 2:3] * f  # the ball when flat
        c, sn = np.cos(pitch[a])[:, None], np.sin(pitch[a])[:, None]
        # The ankle relative to the ball, (0, -dy, -dz) in the flat foot, turned by pitch.
        dy, dz = -ball[:, 1:2], -ball[:, 2:3]
        rel = (dy * c - dz * sn) * up + (dy * sn + dz * c) * f
        sub = {k: v[a] for k, v in legs.items()}
        thigh[a], knee[a], foot[a], _ = solve_legs(ankle=ball_w + rel, foot_pitch=pitch[a], **sub)
    # Toes flat: the toes joint undoes the foot's pitch.
    toes = _rot_x_batch(-pitch)
    for s, j in enumerate(_LEGS):
        rot[:, j] = thigh[s::2]
        rot[:, j + 1] = knee[s::2]
        rot[:, j + 2] = foot[s::2]
        rot[:, j + 3] = toes[s::2]
    for i, h in enumerate(humans):
        h.rotations[:] = rot[i]
    # ---- where the hands are now
    m = fk_all(humans, rot, place)
    hand_j = {side: _J[f"{side}Hand"] for side in _SIDES}
    for i, h in enumerate(humans):
        reached = {side: m[i, hand_j[side]] for side in _SIDES if h.arms[side].mode != "rest"}
        h._after_arms(t, reached, errors.get(i, {}))


def _arm_tables() -> tuple[dict[str, tuple[str, ...]], FloatArray, FloatArray]:
    """Per side, the body bones its arm must stay out of (the forearm's first, then the
    upper arm's; both sides in the same order of arm bones); which of them the forearm
    is tested against; the arm's own capsules (upper length, radius, forearm length,
    radius) / stature."""
    from handhold.human.capsules import CAPSULES, arm_pairs

    against: dict[str, tuple[str, ...]] = {}
    lower: list[list[bool]] = []
    for side in _SIDES:
        pairs = sorted(arm_pairs(side), key=lambda pq: not pq[0].endswith("LowerArm"))
        against[side] = tuple(q for _, q in pairs)
        lower.append([p.endswith("LowerArm") for p, _ in pairs])
    if lower[0] != lower[1]:
        raise AssertionError("the arms' collision pairs differ between the sides")
    own = []
    for bone in ("UpperArm", "LowerArm"):
        a, b, r = CAPSULES[f"left{bone}"]
        # The core runs each arm capsule from its joint along its bone's axis.
        if a != (0.0, 0.0, 0.0) or b[1:] != (0.0, 0.0):
            raise AssertionError(f"{bone}'s capsule must start at its joint along x")
        own += [abs(b[0]), r]
    return against, np.array(lower[0]), np.array(own)


_AGAINST, _AGAINST_LOWER, _ARM_CAPSULES = _arm_tables()
_BONES = tuple(sorted({b for bones in _AGAINST.values() for b in bones}))
_COLUMNS = {side: [_BONES.index(b) for b in _AGAINST[side]] for side in _SIDES}


def _clear_of_the_body(
    humans: list[SimHuman],
    rot: FloatArray,
    place: tuple[FloatArray, FloatArray],
    rows: list[tuple[int, str]],
    goals: FloatArray,
    wrists: FloatArray,
    hands: FloatArray,
    uppers: FloatArray,
    lowers: FloatArray,
    errors: dict[int, dict[str, str]],
    t: float,
    dt: float,
) -> None:
    """An arm whose capsules sink into the torso, the head, a thigh, the other arm or the
    scene's solid boxes (a table) by more than CLEARANCE_M swings its elbow to the nearest
    swivel that clears them (the hand on the same point, every limit kept; the hand's
    orientation off by HAND_SLACK_DEG at most, least first), or else the least deep: the
    core's :func:`~handhold.human.ik.clear_arms`. ``rot`` (n, J, 3, 3) are the humans' pose
    rotations this step, the arms' solutions in them (updated); ``goals`` (rows, 4, 4) the
    hand frames the arms were solved for.

    A human's second arm is measured and cleared with its first arm's new pose."""
    solved = [k for k, (i, side) in enumerate(rows) if side not in errors.get(i, {})]
    if not solved:
        return
    waves: tuple[list[int], list[int]] = ([], [])
    seen: set[int] = set()
    for k in solved:
        waves[rows[k][0] in seen].append(k)
        seen.add(rows[k][0])
    statures = np.array([h.body.stature_m for h in humans])
    m = fk_all(humans, rot, place)
    moved: set[int] = set()
    for wave in waves:
        if not wave:
            continue
        if any(rows[k][0] in moved for k in wave):
            m = fk_all(humans, rot, place)
        moved |= _clear_wave(
            humans, rot, rows, m, statures, wave, goals, wrists, hands, uppers, lowers, t, dt
        )


def arm_obstacles(
    m: FloatArray, statures: FloatArray, who: npt.NDArray[np.intp], sides: list[str]
) -> FloatArray:
    """(r, k, 7) the body capsules that arm ``r`` (of body ``who[r]``, side ``sides[r]``)
    must stay out of (:func:`~handhold.human.capsules.arm_pairs`, forearm pairs first), in
    that arm's shoulder frame (origin at its upper arm's joint, axes of its shoulder
    joint): end a, end b, radius. ``m`` (n, J, 4, 4) and ``statures`` (n,) are the bodies'.
    """
    from handhold.human.capsules import capsule_ends

    bodies, row = np.unique(who, return_inverse=True)  # each body's capsules once
    pts, rad = capsule_ends(statures[bodies], m[bodies], _BONES)
    cols = np.array([_COLUMNS[side] for side in sides])
    ends, radius = pts[row[:, None], cols], rad[row[:, None], cols]
    parent_j = np.array([_ARM[side][0] for side in sides])
    r_t = np.swapaxes(m[who, parent_j, :3, :3], 1, 2)
    origin = m[who, parent_j + 1, :3, 3]
    rel = (ends - origin[:, None, None, :]).reshape(len(who), -1, 3)
    local = rel @ np.swapaxes(r_t, 1, 2)  # each row's points turned by r_t
    out: FloatArray = np.concatenate([local.reshape(len(who), -1, 6), radius[..., None]], axis=2)
    return out


def approach_frames(
    starts: FloatArray, goals: FloatArray, u: FloatArray, arcs: FloatArray
) -> FloatArray:
    """(k, 4, 4) the hand frames ``u`` (k,) of the way (0..1) from ``starts`` to
    ``goals`` (k, 4, 4): the position on the straight line, raised by ``arcs`` (k,) x
    sin(pi u) (over a table's edge), the rotation by quaternion slerp, the short way
    round (as :func:`handhold.transforms.quat_slerp`, linear where the rotations differ
    by less than 3.6 degrees)."""
    from handhold.transforms import _SLERP_LINEAR_DOT

    out = np.zeros((len(u), 4, 4))
    out[:, 3, 3] = 1.0
    out[:, :3, 3] = starts[:, :3, 3] + (goals[:, :3, 3] - starts[:, :3, 3]) * u[:, None]
    out[:, 1, 3] += arcs * np.sin(np.pi * u)
    qa, qb = _quats_of(starts[:, :3, :3]), _quats_of(goals[:, :3, :3])
    dot = np.einsum("ki,ki->k", qa, qb)
    qb = np.where(dot[:, None] < 0, -qb, qb)
    dot = np.abs(dot)
    theta = np.arccos(np.minimum(dot, 1.0))
    st = np.sin(theta)
    linear = dot > _SLERP_LINEAR_DOT
    st = np.where(linear, 1.0, st)
    ka = np.where(linear, 1.0 - u, np.sin((1.0 - u) * theta) / st)
    kb = np.where(linear, u, np.sin(u * theta) / st)
    q = ka[:, None] * qa + kb[:, None] * qb
    q /= np.linalg.norm(q, axis=1)[:, None]
    x, y, z, w = q.T
    out[:, 0, :3] = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], 1)
    out[:, 1, :3] = np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], 1)
    out[:, 2, :3] = np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], 1)
    return out


def _quats_of(r: FloatArray) -> FloatArray:
    """(k, 4) the unit quaternions ``x y z w`` (``w >= 0``) of rotations ``r`` (k, 3, 3):
    :func:`handhold.transforms.quat_from_matrix` (Shepperd's method) for many at once."""
    r00, r11, r22 = r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]
    tr = r00 + r11 + r22
    case = np.where(tr > 0, 0, np.where((r00 > r11) & (r00 > r22), 1, np.where(r11 > r22, 2, 3)))
    # The square root of each row's own case (the largest of the four, so positive).
    s = 2.0 * np.sqrt(
        np.choose(
            case, [tr + 1.0, 1.0 + r00 - r11 - r22, 1.0 + r11 - r00 - r22, 1.0 + r22 - r00 - r11]
        )
    )
    d21, d02, d10 = r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]
    s01, s02, s12 = r[:, 0, 1] + r[:, 1, 0], r[:, 0, 2] + r[:, 2, 0], r[:, 1, 2] + r[:, 2, 1]
    q = np.choose(
        case[:, None],
        [
            np.stack([d21 / s, d02 / s, d10 / s, 0.25 * s], 1),
            np.stack([0.25 * s, s01 / s, s02 / s, d21 / s], 1),
            np.stack([s01 / s, 0.25 * s, s12 / s, d02 / s], 1),
            np.stack([s02 / s, s12 / s, 0.25 * s, d10 / s], 1),
        ],
    )
    q /= np.linalg.norm(q, axis=1)[:, None]
    return np.where(q[:, 3:] < 0, -q, q)


def follow_rolls(
    humans: list[SimHuman],
    m: FloatArray,
    rows: list[tuple[int, str]],
    targets: list[FloatArray],
) -> None:
    """Choose this step's roll about the tube it holds for every hand of ``rows``
    (human index, side): each holds a moving target on a grasp region (a turning rim),
    whose frame now is ``targets`` (4, 4) each; ``m`` (n, J, 4, 4) are the bodies'
    matrices this step. Sets each arm's ``roll_rad``.

    The hand's position on the tube and the tube's place in the hand are kept, but its
    turn about the tube's axis is free within the grip's roll range (the grasp region's
    wrist-roll range): the same power grasp round the tube, the hand turned about it.
    Each step the arm is tried at the rolls :meth:`SimHuman._roll_tries
    <handhold.human.agent.SimHuman._roll_tries>` (:data:`~handhold.human.agent.FOLLOW_ROLL_TRIES`
    x :data:`~handhold.human.agent.FOLLOW_ROLL_RATE_RAD_S` x step from the current one,
    kept within the range), with the trunk and shoulder as they are now and the elbow's
    swivel hinted by the last (:func:`_roll_misses`); of the rolls the arm meets exactly
    within its joint limits and clear of the body, the one nearest the target's own roll
    (0) is taken, else the one it misses least (the wrist at a limit). The roll turns at
    most at that rate, so the hand turns smoothly.

    The try nearest the target's own roll wins whenever the arm meets it exactly, so it
    alone is tried first (most steps of a hold), for every hand at once; the other tries
    only for the hands that missed it, again all at once."""
    from handhold.human.agent import FOLLOW_ROLL_RATE_RAD_S, FOLLOW_ROLL_TRIES

    if not rows:
        return
    arms = [humans[i].arms[side] for i, side in rows]
    # Each hand's tries (:meth:`SimHuman._roll_tries`, ascending: the clip keeps their
    # order), and of them the nearest the target's own roll.
    turn = FOLLOW_ROLL_RATE_RAD_S * humans[0].sim.clock.step_s
    ranges = np.array([a.grip.roll_range_rad for a in arms])  # type: ignore[union-attr]
    roll = np.array([a.roll_rad for a in arms])
    cand = np.clip(
        roll[:, None] + turn * np.array(FOLLOW_ROLL_TRIES)[None], ranges[:, :1], ranges[:, 1:]
    )
    near = cand[np.arange(len(rows)), np.argmin(np.abs(cand), axis=1)]
    first = _roll_misses(humans, m, rows, targets, [near[q : q + 1] for q in range(len(rows))])
    again = []
    for q, arm in enumerate(arms):
        if first[q] < 1e-9:
            arm.roll_rad = float(near[q])
        else:
            again.append(q)
    if not again:
        return
    # The hands that missed it: their next nearest try (most often the pick), then the
    # rest of the tries of those that missed that too. Each miss is the arm's own (the
    # solver and the depth measure work arm by arm), so the pick is the one the whole
    # set of tries at once would give.
    tries = [humans[rows[q][0]]._roll_tries(rows[q][1]) for q in again]
    order = [np.lexsort((np.arange(len(r)), np.abs(r))).tolist() for r in tries]  # nearest first
    miss = [np.full(len(r), np.nan) for r in tries]
    for q, o, got in zip(again, order, miss, strict=True):
        got[o[0]] = first[q]  # the nearest try is the first pass's
    wave = [(b, o[1:2]) for b, o in enumerate(order)]
    for _ in range(2):
        wave = [(b, ks) for b, ks in wave if ks]
        if not wave:
            break
        got = _roll_misses(
            humans,
            m,
            [rows[again[b]] for b, _ in wave],
            [targets[again[b]] for b, _ in wave],
            [tries[b][ks] for b, ks in wave],
        )
        lo = 0
        for b, ks in wave:
            miss[b][ks] = got[lo : lo + len(ks)]
            lo += len(ks)
        # The next wave: the remaining tries of the hands whose tries so far all missed.
        wave = [(b, order[b][2:]) for b, _ in wave if not (miss[b] < 1e-9).any()]
    for b, q in enumerate(again):
        got, rolls = miss[b], tries[b]
        exact = got < 1e-9
        if exact.any():
            arms[q].roll_rad = float(rolls[int(np.argmin(np.where(exact, np.abs(rolls), np.inf)))])
        elif np.isfinite(got).any():
            arms[q].roll_rad = float(rolls[int(np.argmin(got))])
        # else out of reach at every roll: the roll is kept


def _roll_misses(
    humans: list[SimHuman],
    m: FloatArray,
    rows: list[tuple[int, str]],
    targets: list[FloatArray],
    rolls: list[FloatArray],
) -> FloatArray:
    """How far each arm of ``rows`` misses its target frame (``targets``) turned by each
    of its ``rolls`` about its grip's tube, all flattened in order: solved with the trunk
    and shoulder of the bodies ``m`` and the swivel hinted by the arm's last, the wrist's
    orientation error plus 10 x its limit excess plus
    :data:`~handhold.human.agent.FOLLOW_DEPTH_COST` x its depth in the body and the
    scene's boxes beyond :data:`CLEARANCE_M` (an arm sunk deeper would be swung clear with
    the hand turned off the grip, :func:`_clear_of_the_body`): 0 when met exactly, inf
    when the wrist is out of reach. One arm solve and one depth measure (the core's
    :func:`~handhold.human.ik.clear_arms`, no search) for all the tries."""
    from handhold.human.agent import FOLLOW_DEPTH_COST, grip_turns

    counts = [len(r) for r in rolls]
    who = np.repeat([i for i, _ in rows], counts)
    sides = [side for (_, side), c in zip(rows, counts, strict=True) for _ in range(c)]
    grips = [humans[i].arms[side].grip for i, side in rows]
    turns = grip_turns(
        np.repeat([g.axis for g in grips], counts, axis=0),  # type: ignore[union-attr]
        np.repeat([g.point for g in grips], counts, axis=0),  # type: ignore[union-attr]
        np.concatenate(rolls),
    )
    goals = np.repeat(np.array(targets), counts, axis=0) @ turns
    parent_j = np.array([_ARM[side][0] for side in sides])
    r_t = np.swapaxes(m[who, parent_j, :3, :3], 1, 2)
    wrists = np.einsum("kij,kj->ki", r_t, goals[:, :3, 3] - m[who, parent_j + 1, :3, 3])
    hands = r_t @ goals[:, :3, :3] @ np.array([_HAND_BONE_T[side] for side in sides])
    bodies = _bodies(humans)
    right = np.array([side == "right" for side in sides])
    sol = solve_arms(
        upper_m=bodies.upper[who],
        lower_m=bodies.lower[who],
        right=right,
        wrist_in_shoulder=wrists,
        hand_in_shoulder=hands,
        swivel_hint=np.repeat([humans[i].arms[side].swivel for i, side in rows], counts),
    )
    reached = np.array([e is None for e in sol.error])
    miss = np.where(reached, sol.orientation_error + 10.0 * sol.limit_excess, np.inf)
    ok = np.flatnonzero(reached)
    if not len(ok):
        return miss
    statures = np.array([h.body.stature_m for h in humans])
    w = who[ok]
    depth = clear_arms(
        upper_m=bodies.upper[w],
        lower_m=bodies.lower[w],
        right=right[ok],
        wrist_in_shoulder=wrists[ok],
        hands_in_shoulder=hands[ok][:, None],
        swivel=sol.swivel[ok],
        max_orientation_error=sol.orientation_error[ok],
        arm_capsules=_ARM_CAPSULES[None, :] * statures[w][:, None],
        against=arm_obstacles(m, statures, w, [sides[k] for k in ok]),
        against_lower=_AGAINST_LOWER,
        to_world=np.concatenate(
            [m[w, parent_j[ok], :3, :3], m[w, parent_j[ok] + 1, :3, 3, None]], axis=2
        ),
        boxes=_scene_boxes(humans),
        search=False,
    ).depth_before
    miss[ok] += FOLLOW_DEPTH_COST * np.maximum(depth - CLEARANCE_M, 0.0)
    return miss


def _scene_boxes(humans: list[SimHuman]) -> FloatArray:
    """(b, 2, 3) the scene's solid boxes (a table's top and legs: world corners low, high)."""
    return np.array([box for o in humans[0].sim.obstacles for box in o.boxes()]).reshape(-1, 2, 3)


def _clear_wave(
    humans: list[SimHuman],
    rot: FloatArray,
    rows: list[tuple[int, str]],
    m: FloatArray,
    statures: FloatArray,
    wave: list[int],
    goals: FloatArray,
    wrists: FloatArray,
    hands: FloatArray,
    uppers: FloatArray,
    lowers: FloatArray,
    t: float,
    dt: float,
) -> set[int]:
    """:func:`_clear_of_the_body` for the arms ``wave`` (rows, one per human), with the
    bodies' matrices ``m`` now; returns the humans whose arm moved."""
    ks = np.array(wave)
    who = np.array([rows[k][0] for k in wave])
    sides = [rows[k][1] for k in wave]
    against = arm_obstacles(m, statures, who, sides)
    parent_j = np.array([_ARM[side][0] for side in sides])
    arms = [humans[i].arms[side] for i, side in (rows[k] for k in wave)]
    common = {
        "upper_m": uppers[ks],
        "lower_m": lowers[ks],
        "right": np.array([side == "right" for side in sides]),
        "wrist_in_shoulder": wrists[ks],
        "swivel": np.array([a.swivel for a in arms]),
        "max_orientation_error": np.array([a.orientation_error for a in arms]),
        "arm_capsules": _ARM_CAPSULES[None, :] * statures[who][:, None],
        "against": against,
        "against_lower": _AGAINST_LOWER,
        "to_world": np.concatenate(
            [m[who, parent_j, :3, :3], m[who, parent_j + 1, :3, 3, None]], axis=2
        ),
        # The scene's solid boxes (a table's top and legs) count as the body does.
        "boxes": _scene_boxes(humans),
    }
    depth = clear_arms(**common, hands_in_shoulder=hands[ks][:, None], search=False).depth_before
    sunk = np.flatnonzero(depth > CLEARANCE_M)
    if not len(sunk):
        return set()
    # Hand orientations a little off the goal (least first): more slack on the way to a
    # target or holding one that moves (a held arm's goal is its target now).
    slack = np.zeros(len(sunk), dtype=bool)
    held: list[int] = []
    for b, a in enumerate(sunk):
        arm = arms[a]
        slack[b] = arm.mode == "reach" and t < arm.start_s + arm.duration_s
        if arm.mode == "hold" and arm.target is not None:
            held.append(b)
    if held:
        before = np.array([arms[sunk[b]].target(t - dt) for b in held])
        now = goals[np.array(wave)[sunk[held]]]
        # np.allclose's test, row by row
        same = (np.abs(now - before) <= 1e-8 + 1e-5 * np.abs(before)).all(axis=(1, 2))
        slack[held] = ~same
    tables = np.where(slack[:, None, None, None], _HAND_TURNS_MOVING[None], _HAND_TURNS[None])
    picked = clear_arms(
        **{k: v if k in ("against_lower", "boxes") else v[sunk] for k, v in common.items()},
        hands_in_shoulder=hands[ks[sunk]][:, None] @ tables,
    )
    out = set()
    for c in np.flatnonzero(picked.changed):
        i, side = rows[wave[sunk[c]]]
        j = _ARM[side][1]
        rot[i, j : j + 3] = picked.shoulder[c], picked.elbow[c], picked.wrist[c]
        humans[i].arms[side].swivel = float(picked.swivel[c])
        out.add(i)
    return out


def _clear_of_the_scene(
    h: SimHuman,
    side: str,
    ok: npt.NDArray[np.bool_],
    rot: FloatArray,
    hips: FloatArray,
    sol: ArmSolutions,
) -> npt.NDArray[np.bool_]:
    """Of the postures ``ok``, those whose arm (as solved in ``sol``) keeps clear of the
    scene's solid boxes (a table's top) within CLEARANCE_M; all of ``ok`` when none
    does or the scene has none."""
    from handhold.human.capsules import arm_box_penetration

    boxes = [box for o in h.sim.obstacles for box in o.boxes()]
    if not boxes:
        return ok
    idx = np.flatnonzero(ok)
    j = _ARM[side][1]
    trial = rot[idx].copy()
    trial[:, j], trial[:, j + 1], trial[:, j + 2] = (
        sol.shoulder[idx],
        sol.elbow[idx],
        sol.wrist[idx],
    )
    n = len(idx)
    m = body_matrices(
        np.repeat(h.body.offsets[None], n, axis=0),
        trial,
        hips[idx],
        np.repeat(h.root_matrix()[None], n, axis=0),
        h.body.rest_rotations(),
    )
    clear = ok.copy()
    clear[idx] = arm_box_penetration(np.full(n, h.body.stature_m), m, side, boxes) <= CLEARANCE_M
    return clear if clear.any() else ok


COMFORT_CROUCH = 0.02
"""A posture whose knee crouch is deeper than this (a fraction of stature) is worth
another grasp of the same region, or a roll of the hand about its handle, that the arm
meets with the knees straighter (:meth:`SimHuman._rolled_to_fit
<handhold.human.agent.SimHuman._rolled_to_fit>`, ``_grasp_that_fits``)."""


def posture_cost(posture: tuple[float, float]) -> float:
    """The cost :func:`posture_for` weighs a ``(lean_rad, crouch_m)`` posture by:
    degrees of trunk bend + :data:`CROUCH_COST` x metres of knee crouch."""
    return math.degrees(posture[0]) + CROUCH_COST * posture[1]


def posture_for(
    h: SimHuman,
    side: str,
    goal: FloatArray,
    *,
    exact_orientation: bool = True,
    turns: FloatArray | None = None,
) -> tuple[float, float] | None:
    """The least trunk bend and knee crouch ``(lean_rad, crouch_m)`` with which ``side``'s
    arm meets ``goal`` exactly within its limits (or, failing that, reaches its position
    with the least orientation error); None when no bend and crouch bring it within reach.

    With ``exact_orientation`` False (a held, moving target near full reach) the posture
    leaves the arm some slack, and of those the cheapest whose wrist meets the goal's
    orientation within its limits, else the cheapest with slack; ``turns`` (k, 4, 4),
    hand-frame turns the held hand may take (its rolls about the tube it grips), count a
    posture as meeting the orientation when the arm meets any of them.

    Candidates: lean 0..LEAN_MAX_RAD in 5 degree steps (shared between the hips and the
    spine, :func:`~handhold.human.body.trunk_bend`), crouch :data:`CROUCH_STEPS` of
    CROUCH_MAX; the cost is degrees of lean + CROUCH_COST x metres of crouch.
    """
    from handhold.human.agent import CROUCH_MAX, LEAN_MAX_RAD
    from handhold.human.body import trunk_bend

    leans = np.arange(0.0, LEAN_MAX_RAD + 1e-9, math.radians(5.0))
    crouches = np.minimum(CROUCH_STEPS, CROUCH_MAX) * h.body.stature_m
    cands = [(float(a), float(c)) for a in leans for c in crouches]
    n = len(cands)
    # Every candidate's body at once: the pelvis pitched and the spine bent, the hips
    # moved back for balance and lowered by the crouch.
    rot = np.repeat(h.rotations[None], n, axis=0)
    cand_lean = np.array([lean for lean, _ in cands])
    pelvis, spine, move = trunk_bend(cand_lean, h.body.stature_m)
    rot[:, _HIPS] = _rot_x_batch(pelvis)
    bend = _rot_x_batch(spine)
    for name in ("spine", "chest", "upperChest"):
        rot[:, _J[name]] = bend
    move[:, 1] -= np.array([c for _, c in cands])
    hips = h.body.offsets[0] + h._hips_for(0.0, 0.0) + move
    m = body_matrices(
        np.repeat(h.body.offsets[None], n, axis=0),
        rot,
        hips,
        np.repeat(h.root_matrix()[None], n, axis=0),
        h.body.rest_rotations(),
    )
    r_t = np.swapaxes(m[:, _J[f"{side}Shoulder"], :3, :3], 1, 2)
    wrists = np.einsum("nij,nj->ni", r_t, goal[:3, 3] - m[:, _J[f"{side}UpperArm"], :3, 3])
    hands = r_t @ goal[:3, :3] @ HAND_FRAME_IN_BONE[side].T
    cost = np.array([math.degrees(a) + CROUCH_COST * c for a, c in cands])
    l1, l2 = h.body.upper_arm_m, h.body.forearm_m
    dist = np.linalg.norm(wrists, axis=1)
    sol = solve_arms(
        upper_m=np.full(n, l1),
        lower_m=np.full(n, l2),
        right=np.full(n, side == "right"),
        wrist_in_shoulder=wrists,
        hand_in_shoulder=hands,
    )
    ok = np.array([e is None for e in sol.error])
    if not ok.any():
        return None
    ok = _clear_of_the_scene(h, side, ok, rot, hips, sol)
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
    # Of those, the ones whose wrist also meets the target's orientation within its
    # limits (a rim held upright, near full reach, would turn the hand off the rim).
    slack = ok & (dist <= FULL_REACH * (l1 + l2))
    met = slack & (sol.orientation_error < 1e-9) & (sol.limit_excess < 1e-9)
    if turns is not None and len(turns) and slack.any():
        idx = np.flatnonzero(slack & ~met)
        k = len(turns)
        g = goal[None] @ turns  # (k, 4, 4)
        sub = m[idx]
        r_k = np.repeat(np.swapaxes(sub[:, _J[f"{side}Shoulder"], :3, :3], 1, 2), k, axis=0)
        origin = np.repeat(sub[:, _J[f"{side}UpperArm"], :3, 3], k, axis=0)
        g_k = np.tile(g, (len(idx), 1, 1))
        rolled = solve_arms(
            upper_m=np.full(len(idx) * k, l1),
            lower_m=np.full(len(idx) * k, l2),
            right=np.full(len(idx) * k, side == "right"),
            wrist_in_shoulder=np.einsum("nij,nj->ni", r_k, g_k[:, :3, 3] - origin),
            hand_in_shoulder=r_k @ g_k[:, :3, :3] @ HAND_FRAME_IN_BONE[side].T,
        )
        exact = np.array([e is None for e in rolled.error])
        exact &= (rolled.orientation_error < 1e-9) & (rolled.limit_excess < 1e-9)
        met[idx] = exact.reshape(len(idx), k).any(axis=1)
    pick = met if met.any() else slack if slack.any() else ok
    return cands[int(np.argmin(np.where(pick, cost, np.inf)))]
