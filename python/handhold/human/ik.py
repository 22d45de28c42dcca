"""The limbs' inverse kinematics and the bodies' forward kinematics, in the Rust core.

:func:`solve_arms` solves many 7-DOF arms in one call of the core's analytic
Tolani-Goswami-Badler solver (``crates/handhold-core/src/ik.rs``: the elbow swivel is
chosen within the joint limits of :data:`~handhold.human.body.JOINT_LIMITS_DEG`, nearest
the previous frame's). :func:`solve_legs` is the analytic two-bone leg (hip, knee, ankle;
the knee in the plane of the hip-ankle line and the foot's forward direction) for many
legs at once, and :func:`body_matrices` the forward kinematics of many bodies at once
(both ``crates/handhold-core/src/kinematics.rs``). :func:`clear_arms` swings the elbow of
solved arms that sink into the body to the nearest swivel that clears it
(``crates/handhold-core/src/clearance.rs``). Every function is vectorised over its first
axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from handhold._typing import FloatArray
from handhold.human.body import _ARM_FORBIDDEN, BODY_PARENTS, JOINT_LIMITS_DEG

__all__ = [
    "ArmClearance",
    "ArmSolutions",
    "body_matrices",
    "clear_arms",
    "solve_arms",
    "solve_legs",
]


def _limit_arrays() -> tuple[FloatArray, FloatArray]:
    lim = JOINT_LIMITS_DEG
    ranges = [
        *lim["upperArm"]["twist"],
        *lim["lowerArm"]["flexion"],
        *lim["hand"]["pronation"],
        *lim["hand"]["flexion"],
        *lim["hand"]["deviation"],
    ]
    cones = [(*axis, math.radians(half)) for axis, half in _ARM_FORBIDDEN]
    return np.radians(np.array(ranges, dtype=np.float64)), np.array(cones, dtype=np.float64)


_RANGES, _CONES = _limit_arrays()
_PARENTS: Final = np.array(BODY_PARENTS, dtype=np.int64)
_X: Final = np.array([1.0, 0.0, 0.0])


@dataclass(frozen=True, eq=False)
class ArmSolutions:
    """The core's answer for ``n`` arms (rows in request order).

    Attributes
    ----------
    shoulder, elbow, wrist : (n, 3, 3) float64
        Pose rotations of ``<side>UpperArm``, ``<side>LowerArm`` and ``<side>Hand``.
    swivel : (n,) float64
        The elbow swivel angle (radians; 0 elbow down, + outward).
    orientation_error : (n,) float64
        Radians between the reached and the asked hand orientation (0 unless the wrist
        had to be clamped to its limits).
    limit_excess : (n,) float64
        Radians by which the shoulder stays outside its limits (0 when all hold).
    short_m : (n,) float64
        How far the wrist is out of reach (NaN where solved).
    error : list of (str or None)
        Why an arm could not be solved.
    """

    shoulder: FloatArray
    elbow: FloatArray
    wrist: FloatArray
    swivel: FloatArray
    orientation_error: FloatArray
    limit_excess: FloatArray
    short_m: FloatArray
    error: list[str | None]


def solve_arms(
    *,
    upper_m: npt.ArrayLike,
    lower_m: npt.ArrayLike,
    right: npt.ArrayLike,
    wrist_in_shoulder: npt.ArrayLike,
    hand_in_shoulder: npt.ArrayLike,
    swivel_hint: npt.ArrayLike | None = None,
) -> ArmSolutions:
    """Solve ``n`` arms at once.

    Parameters
    ----------
    upper_m, lower_m : (n,) float
        Upper arm and forearm lengths.
    right : (n,) bool
        Which side each arm is.
    wrist_in_shoulder : (n, 3) float
        The wrist joint centre in the shoulder frame (origin at the glenohumeral joint,
        axes of the clavicle joint's world frame).
    hand_in_shoulder : (n, 3, 3) float
        The hand *bone*'s goal rotation in the same frame (identity = T-pose, palm down).
    swivel_hint : (n,) float, optional
        The swivel to stay near (NaN: the preferred one).

    Examples
    --------
    >>> s = solve_arms(upper_m=[0.33], lower_m=[0.26], right=[False],
    ...                wrist_in_shoulder=[[0.0, 0.0, 0.7]], hand_in_shoulder=[np.eye(3)])
    >>> s.error[0].split(" (")[0]
    "the target is 0.1100 m beyond the arm's reach"
    """
    from handhold import _core

    up = np.ascontiguousarray(upper_m, dtype=np.float64).ravel()
    n = len(up)
    hint = np.full(n, np.nan) if swivel_hint is None else np.asarray(swivel_hint, np.float64)
    raw = _core.solve_arms(
        up,
        np.ascontiguousarray(lower_m, dtype=np.float64).ravel(),
        np.ascontiguousarray(right, dtype=np.bool_).ravel(),
        np.ascontiguousarray(wrist_in_shoulder, dtype=np.float64).reshape(n, 3),
        np.ascontiguousarray(hand_in_shoulder, dtype=np.float64).reshape(n, 3, 3),
        np.ascontiguousarray(hint, dtype=np.float64).ravel(),
        _RANGES,
        _CONES,
    )
    return ArmSolutions(
        shoulder=raw["shoulder"],
        elbow=raw["elbow"],
        wrist=raw["wrist"],
        swivel=raw["swivel"],
        orientation_error=raw["orientation_error"],
        limit_excess=raw["limit_excess"],
        short_m=raw["short_m"],
        error=list(raw["error"]),
    )


@dataclass(frozen=True, eq=False)
class ArmClearance:
    """The core's answer to :func:`clear_arms` for ``n`` arms (rows in request order).

    Attributes
    ----------
    depth_before, depth : (n,) float64
        The arm's deepest overlap with the body (m, 0 when clear) at its own swivel, and
        after the search (NaN where the arm could not be solved).
    changed : (n,) bool
        Whether the arm takes a new swivel (the rows below); else it keeps its own.
    shoulder, elbow, wrist : (n, 3, 3) float64
        The new pose rotations where ``changed`` (zeros elsewhere).
    swivel : (n,) float64
        The new swivel where ``changed`` (NaN elsewhere).
    error : list of (str or None)
        Why an arm could not be solved.
    """

    depth_before: FloatArray
    depth: FloatArray
    changed: npt.NDArray[np.bool_]
    shoulder: FloatArray
    elbow: FloatArray
    wrist: FloatArray
    swivel: FloatArray
    error: list[str | None]


def clear_arms(
    *,
    upper_m: npt.ArrayLike,
    lower_m: npt.ArrayLike,
    right: npt.ArrayLike,
    wrist_in_shoulder: npt.ArrayLike,
    hands_in_shoulder: npt.ArrayLike,
    swivel: npt.ArrayLike,
    max_orientation_error: npt.ArrayLike,
    arm_capsules: npt.ArrayLike,
    against: npt.ArrayLike,
    against_lower: npt.ArrayLike,
    to_world: npt.ArrayLike | None = None,
    boxes: npt.ArrayLike | None = None,
    search: bool = True,
) -> ArmClearance:
    """Keep ``n`` solved arms out of the body: an arm sunk deeper than 5 mm takes the
    nearest swivel that leaves it within 4 mm, its hand on the same point and every
    limit kept (``crates/handhold-core/src/clearance.rs`` has the search and its bounds).

    Parameters
    ----------
    upper_m, lower_m, right, wrist_in_shoulder :
        As :func:`solve_arms`.
    hands_in_shoulder : (n, t, 3, 3) float
        The hand rotations the arm may take, least off its goal first (``[:, 0]`` the
        goal itself).
    swivel : (n,) float
        The swivel each arm was solved with (:attr:`ArmSolutions.swivel`).
    max_orientation_error : (n,) float
        How far (rad) a new pose's wrist may miss its hand rotation (the arm's own
        :attr:`ArmSolutions.orientation_error`).
    arm_capsules : (n, 4) float
        The upper arm's capsule length and radius, then the forearm's (m; each runs from
        its joint along its bone).
    against : (n, k, 7) float
        The body capsules to stay out of, in the same shoulder frames: end a, end b,
        radius.
    against_lower : (k,) bool
        Whether each is tested against the forearm (else the upper arm).
    to_world : (n, 3, 4) float, optional
        Each shoulder frame in the world (rotation, origin), for ``boxes``.
    boxes : (b, 2, 3) float, optional
        Solid axis-aligned boxes (world corners low, high: a table's top and legs) the arm
        must stay out of as well.
    search : bool
        False: only measure ``depth_before`` (nothing changes).
    """
    from handhold import _core

    f64 = np.float64
    up = np.ascontiguousarray(upper_m, dtype=f64).ravel()
    n = len(up)
    hands = np.ascontiguousarray(hands_in_shoulder, dtype=f64)
    raw = _core.clear_arms(
        up,
        np.ascontiguousarray(lower_m, dtype=f64).ravel(),
        np.ascontiguousarray(right, dtype=np.bool_).ravel(),
        np.ascontiguousarray(wrist_in_shoulder, dtype=f64).reshape(n, 3),
        hands.reshape(n, -1, 3, 3) if n else hands.reshape(0, 1, 3, 3),
        np.ascontiguousarray(swivel, dtype=f64).ravel(),
        np.ascontiguousarray(max_orientation_error, dtype=f64).ravel(),
        np.ascontiguousarray(arm_capsules, dtype=f64).reshape(n, 4),
        np.ascontiguousarray(against, dtype=f64).reshape(n, -1, 7) if n else np.zeros((0, 0, 7)),
        np.ascontiguousarray(against_lower, dtype=np.bool_).ravel(),
        np.zeros((n, 3, 4)) if to_world is None else np.ascontiguousarray(to_world, dtype=f64),
        np.zeros((0, 2, 3))
        if boxes is None
        else np.ascontiguousarray(boxes, dtype=f64).reshape(-1, 2, 3),
        _RANGES,
        _CONES,
        search,
    )
    return ArmClearance(
        depth_before=raw["depth_before"],
        depth=raw["depth"],
        changed=raw["changed"],
        shoulder=raw["shoulder"],
        elbow=raw["elbow"],
        wrist=raw["wrist"],
        swivel=raw["swivel"],
        error=list(raw["error"]),
    )


def solve_legs(
    *,
    hip: FloatArray,
    ankle: FloatArray,
    forward: FloatArray,
    pelvis: FloatArray,
    thigh_m: FloatArray,
    shank_m: FloatArray,
    foot_pitch: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Two-bone legs with flat feet, ``n`` at once (all in one frame, e.g. the world).

    Parameters
    ----------
    hip, ankle : (n, 3)
        Hip joint centres and the ankles' goals.
    forward : (n, 3)
        Each foot's horizontal forward direction (the knee bends towards it).
    pelvis : (n, 3, 3)
        The hips joint's world rotation (the thigh's parent).
    thigh_m, shank_m : (n,)
    foot_pitch : (n,), optional
        Each foot's pitch about its lateral axis (rad, + toes down: a heel lifted off the
        floor); 0 (flat) when None.

    Returns
    -------
    thigh, knee, foot : (n, 3, 3)
        Pose rotations of ``UpperLeg``, ``LowerLeg``, ``Foot``.
    reached : (n, 3)
        Where the ankle is (the goal, or the nearest point of a straight leg).
    """
    from handhold import _core

    f64 = np.float64
    n = len(hip)
    pitch = np.zeros(n) if foot_pitch is None else foot_pitch
    thigh, knee, foot, reached = _core.solve_legs(
        *(np.ascontiguousarray(x, dtype=f64) for x in (hip, ankle, forward, pelvis)),
        *(np.ascontiguousarray(x, dtype=f64).reshape(n) for x in (thigh_m, shank_m, pitch)),
    )
    return thigh, knee, foot, reached


def body_matrices(
    offsets: FloatArray,
    rotations: FloatArray,
    hips_position: FloatArray,
    roots: FloatArray,
    rest: FloatArray,
) -> FloatArray:
    """(n, J, 4, 4) world matrices of ``n`` bodies at once (module docstring of
    :mod:`handhold.human.body`), by the core (``crates/handhold-core/src/kinematics.rs``,
    the bodies split across threads).

    Parameters
    ----------
    offsets : (n, J, 3)
    rotations : (n, J, 3, 3)
        Pose rotations.
    hips_position : (n, 3)
    roots : (n, 4, 4)
        Each human node's world transform.
    rest : (J, 3, 3)
        Rest rotations (the hands' frames).
    """
    from handhold import _core

    f64 = np.float64
    out: FloatArray = _core.body_matrices(
        _PARENTS,
        np.ascontiguousarray(rest, dtype=f64),
        np.ascontiguousarray(offsets, dtype=f64),
        np.ascontiguousarray(rotations, dtype=f64),
        np.ascontiguousarray(hips_position, dtype=f64),
        np.ascontiguousarray(roots, dtype=f64),
    )
    return out
