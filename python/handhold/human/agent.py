"""A virtual human inside a :class:`~handhold.sim.Simulation`: its state and its actions.

:class:`SimHuman` is what :meth:`Simulation.add_human <handhold.sim.Simulation.add_human>`
returns. Its action methods (``walk_to``, ``look_at``, ``reach``, ``new_reach_target``,
``grasp``, ``release``, ``pick_up``, ``put_down``) start an action and return an
:class:`~handhold.sim.ActionHandle`; the simulation advances every action one fixed step
at a time and emits the events of :mod:`handhold.sim` when they end or fail.

Decisions where the issue is silent:

- One action per channel: the root (walk), the gaze (look), each hand (reach / grasp /
  carry). A new action on a busy channel replaces the old one, whose handle fails with
  the reason ``"replaced by <action>"``. Look while walking, and two hands at once, work.
  A walk lets go of what the hands hold or reach for (not of a carried object).
- A reach ends (``ReachReached``, handle done) when the hand frame is on its target within
  :data:`REACH_TOLERANCE_M` and :data:`REACH_TOLERANCE_RAD`; the hand then *holds* the
  target (follows it if it moves) until released or sent elsewhere.
- The approach is minimum-jerk: ``s = 10u^3 - 15u^4 + 6u^5`` over a duration that grows
  with the distance (:data:`REACH_BASE_S` + distance / :data:`REACH_SPEED_M_S`); the
  interpolation runs towards the target's *current* frame, so a moving target is met.
- A target out of the arm's reach is first approached by bending the trunk forward,
  hinged at the hips and the spine together (:func:`~handhold.human.body.trunk_bend`:
  the pelvis pitches and moves back for balance), the knees crouching only for what
  the bend cannot reach (:data:`~handhold.human.stepper.CROUCH_COST`); a resting arm
  keeps hanging down meanwhile, and a hand that lets go brings its arm back to the side
  over :data:`REST_RETURN_S`. If even the bend is not enough, a step (a
  walk of at most one stride that ends facing the target, :data:`STEP_STAND` of an arm
  away) brings it closer, and only a target farther than that, or one whose floor is
  blocked, fails with the distance short. A target the wrist cannot meet within its limits fails
  with the orientation error.
- ``grasp`` computes :func:`handhold.grasp.grasp` for *this* human's hand on the region
  (so a small and a large hand grasp a handle differently), moves the hand to that wrist
  frame, then closes the fingers from open to the posture over :data:`CLOSE_S`.
- A hand target on a grasp region is one grasp of the region's parameter set, whose wrist
  roll spans a range: when the arm cannot meet the target's orientation exactly, the
  target is rolled about the region's tube (at the middle of the wrist-position range) by
  up to half that range (at most :data:`ROLL_MAX_RAD`) to the roll it meets. Likewise a
  grasp whose wrist frame the arm cannot meet, or whose wrist would rest on a table, is
  searched again with the roll and the wrist position narrowed to windows of the set's
  ranges, and the first that fits is taken (a tall man's big hand on a low mug).
- **What a hand holding a moving target may do** (follow, NewReachTarget): a hand on a
  grasp region (a grasp, or a hand target on a region) keeps where the region's tube
  crosses the hand (the grip point stays on the tube) and the tube's direction in the
  hand, but may *roll about the tube's axis* (the rim's tangent there): the power grasp
  round a tube is the same grasp turned about the tube. The roll stays within the
  region's wrist-roll range (for a grasp: the range left beside the grasp's own roll; for
  a hand target: half the range either way, at most :data:`ROLL_MAX_RAD`), turns at most
  :data:`FOLLOW_ROLL_RATE_RAD_S`, and is chosen each step as the one the arm meets within
  its joint limits and clear of the body, nearest the grasp's own (see
  :func:`handhold.human.stepper.follow_rolls`: every held hand of a step at once). A
  re-grip one window back keeps the roll. Any other
  turn of the hand off its target is an error the arm could not avoid (the wrist at a
  limit with the roll at the range's end, or the clearance search's slack). A target on
  no region (a bare frame) is held exactly, with no roll.
- The scene's tables (obstacles with a height: :meth:`Footprint.boxes
  <handhold.human.walk.Footprint.boxes>`) are solid for the body: a reach's path rises
  over a table's edge (:data:`APPROACH_ARCS`), the posture for a reach prefers a bend
  whose arm clears it, and the arm's clearance search swings the elbow off it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Final, Literal

import numpy as np
import numpy.typing as npt

from handhold._typing import FloatArray
from handhold.hand import Posture, _rot_x, _rot_y, _rot_z
from handhold.human.body import BODY_JOINTS, Human, Pose, trunk_bend_one
from handhold.human.walk import (
    Gait,
    PathBlockedError,
    WalkParams,
    heading_of,
    plan_path,
    split_at_corners,
)
from handhold.sim import (
    ActionFailed,
    ActionHandle,
    GraspClosed,
    LookEnded,
    LookStarted,
    ReachReached,
    Released,
    WalkReached,
)
from handhold.transforms import (
    quat_from_matrix,
    quat_slerp,
    quat_to_matrix,
    rigid_inverse,
)

if TYPE_CHECKING:
    from handhold.grasp import GraspResult
    from handhold.sim import Simulation

__all__ = ["CLOSE_S", "REACH_TOLERANCE_M", "REACH_TOLERANCE_RAD", "SimHuman", "TargetSpec"]

Side = Literal["left", "right"]
#: A hand target: a fixed (4, 4) world frame, an ``(object, hand target)`` pair of the
#: scene (followed as it moves), or a function of time giving a (4, 4) frame.
TargetSpec = Any

REACH_TOLERANCE_M: Final = 0.001
"""A reach has arrived when the wrist is this close to its target (m) ..."""
REACH_TOLERANCE_RAD: Final = math.radians(1.0)
"""... and the hand frame this close in angle."""
REACH_BASE_S: Final = 0.5
"""Shortest reach duration (s)."""
REACH_SPEED_M_S: Final = 0.8
"""Reach duration grows by distance / this (m/s): about 1.1 s for half a metre."""
POSTURE_CHECK_S: Final = 0.2
"""A held target near the arm's full reach re-plans the trunk's bend this often (s)."""
SETTLE_S: Final = 0.5
"""How long after its approach a reach may take to settle on its target before failing."""
REGRIP_S: Final = 0.4
"""Time a hand takes to let go of a rim and take hold again one window back (s)."""
REGRIP_JUMP_M: Final = 0.02
"""A held target that moves farther than this in one step jumped (a re-grip, m)."""
STEP_STAND: Final = 0.55
"""A step towards a target beyond the arm ends with the target this far (a fraction of
the arm's length) in front of the body, horizontally."""
ROLL_STEP_RAD: Final = math.radians(5.0)
"""A hand target on a grasp region whose orientation the arm cannot meet exactly is
rolled about the region's tube in these steps (nearest first) ..."""
ROLL_MAX_RAD: Final = math.radians(20.0)
"""... up to half its parameter set's wrist-roll range, and at most this far: the same
grasp of the handle, the hand turned round it a little (the grasp search's own range)."""
FOLLOW_ROLL_RATE_RAD_S: Final = math.radians(180.0)
"""Fastest turn (rad/s) of a hand holding a moving grasp region (a turning rim) about the
region's tube: the hand may roll round the tube it holds, the same grasp, to a roll its
arm meets within the joint limits (see :class:`_Grip`) ..."""
FOLLOW_ROLL_TRIES: Final = (-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0)
"""... trying each step these fractions of that rate's turn in one step (the arm solved
for each at once), to the one it meets with the least orientation error, of those it
meets exactly the one nearest the grasp's own roll."""
FOLLOW_DEPTH_COST: Final = 10.0
"""Radians of orientation error a metre of the arm sunk into the body costs when choosing
that roll (1 cm: 5.7 degrees)."""
APPROACH_CLEAR: Final = 0.04
"""A reach's hand passes a table's edge this far (a fraction of stature, 6 cm at 1.5 m)
above it, or as close as its goal lies, whichever is nearer ..."""
APPROACH_ARCS: Final = (0.0, 0.04, 0.08, 0.12, 0.16, 0.2)
"""... its path rising over the straight line by the least of these (m) that does."""
CLOSE_S: Final = 0.35
"""Time for the fingers to close from open to the grasp posture (s)."""
LOOK_TIME_S: Final = 0.15
"""Time constant of the gaze's smooth pursuit of its target (s)."""
LOOK_MAX_RATE: Final = 4.0
"""Fastest gaze turn (rad/s)."""
EYE_SHARE: Final = 0.3
"""Share of a gaze turn the eyes take (the rest goes to the neck and head)."""
LEAN_MAX_RAD: Final = math.radians(70.0)
"""Deepest trunk bend for a far reach: 40 degrees at the hips and 30 in the spine
(:func:`~handhold.human.body.trunk_bend`), within their 120 and 80."""
CROUCH_MAX: Final = 0.10
"""Deepest knee crouch for a low reach, as a fraction of stature (the pelvis lowered)."""
CROUCH_RATE: Final = 0.25
"""How fast the pelvis lowers or rises for a crouch (m/s)."""
ARM_REST_DOWN_RAD: Final = math.radians(84.0)
"""Arms hang 6 degrees out from the body at rest (the least with which the forearm's
capsule clears the pelvis's, :mod:`~handhold.human.capsules`) ..."""
ELBOW_REST_RAD: Final = math.radians(12.0)
"""... with the elbows slightly bent."""
REST_RETURN_S: Final = 0.6
"""A hand that lets go (a release, a walk off, a failed reach) brings its arm back to
the side over this long (minimum jerk from where it was), not in one frame."""

_SIDES: Final = ("left", "right")
_JOINT: Final = {name: k for k, name in enumerate(BODY_JOINTS)}
_SPINE: Final = slice(_JOINT["spine"], _JOINT["upperChest"] + 1)
_HIPS: Final = _JOINT["hips"]
assert _SPINE.stop - _SPINE.start == 3, "spine, chest, upperChest follow each other"
_EYE3: Final = np.eye(3)
_ROLL_TRIES: Final = np.array(FOLLOW_ROLL_TRIES)
#: Each side's resting upper arm (before the walk's swing) and elbow rotations.
_REST_ARM: Final = {
    side: (_rot_z(-sign * ARM_REST_DOWN_RAD), _rot_y(-sign * ELBOW_REST_RAD))
    for side, sign in (("left", 1.0), ("right", -1.0))
}


def _min_jerk(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return min(1.0, u**3 * (10 - 15 * u + 6 * u * u))


def _angle_between(a: FloatArray, b: FloatArray) -> float:
    c = (np.trace(a.T @ b) - 1.0) / 2.0
    return math.acos(min(1.0, max(-1.0, float(c))))


def _grasp_axis(segments: FloatArray, wrist_position: object) -> tuple[FloatArray, FloatArray]:
    """Where the hand holds a region's capsule chain ``segments`` (k, 2, 3) and the tube's
    direction there: the point at the middle of the parameter set's ``wrist_position``
    range (a fraction of the chain's length, or one value) and the unit chord across that
    range (the tangent there for a single value or a short range)."""
    a, b = segments[:, 0], segments[:, 1]
    lengths = np.linalg.norm(b - a, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(lengths)])

    def at(f: float) -> FloatArray:
        s = min(max(f, 0.0), 1.0) * cum[-1]
        k = min(int(np.searchsorted(cum, s, side="right")) - 1, len(lengths) - 1)
        u = (s - cum[k]) / max(float(lengths[k]), 1e-18)
        out: FloatArray = a[k] + u * (b[k] - a[k])
        return out

    lo, hi = wrist_position if isinstance(wrist_position, tuple) else (wrist_position,) * 2
    lo, hi = float(lo), float(hi)
    mid = (lo + hi) / 2
    if hi - lo < 0.1:
        lo, hi = mid - 0.05, mid + 0.05
    d = at(hi) - at(lo)
    return at(mid), d / max(float(np.linalg.norm(d)), 1e-18)


@dataclass(frozen=True)
class _Grip:
    """The tube a hand target on a grasp region holds, in the hand's own frame: the hand
    may turn about this line (the power grasp round a tube is the same grasp turned about
    the tube's axis) by a roll in ``roll_range_rad``, relative to the target's own roll.

    Attributes
    ----------
    point : (3,) float64
        Where the tube's axis crosses the hand (m, hand frame): the grasp's point on the
        region's centre line. It stays on the tube whatever the roll.
    axis : (3,) float64
        The tube's unit direction there (hand frame).
    roll_range_rad : tuple of float
        The rolls allowed (low, high), within the grasp's parameter set's wrist-roll range.
    """

    point: FloatArray
    axis: FloatArray
    roll_range_rad: tuple[float, float]

    def turns(self, rolls: FloatArray) -> FloatArray:
        """(k, 4, 4) the hand-frame rigid turns about the grip line by ``rolls`` (k,)."""
        a = np.asarray(rolls, dtype=np.float64)
        k = len(a)
        return grip_turns(
            np.broadcast_to(self.axis, (k, 3)), np.broadcast_to(self.point, (k, 3)), a
        )


def grip_turns(axis: FloatArray, point: FloatArray, angles: FloatArray) -> FloatArray:
    """(k, 4, 4) rigid turns by ``angles`` (k,) about the lines through ``point`` (k, 3)
    along the unit ``axis`` (k, 3) (Rodrigues' formula): :meth:`_Grip.turns` for many
    grips at once."""
    k = np.zeros((len(angles), 3, 3))
    x, y, z = axis[:, 0], axis[:, 1], axis[:, 2]
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -z, y, -x
    k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = z, -y, x
    r = (
        np.eye(3)
        + np.sin(angles)[:, None, None] * k
        + (1.0 - np.cos(angles))[:, None, None] * (k @ k)
    )
    out = np.tile(np.eye(4), (len(angles), 1, 1))
    out[:, :3, :3] = r
    out[:, :3, 3] = point - (r @ point[:, :, None])[:, :, 0]
    return out


def _grip_of(
    segments: FloatArray, wrist_position: object, local: FloatArray, roll_range_rad: object
) -> _Grip | None:
    """The :class:`_Grip` of the hand frame ``local`` (4, 4) on the region whose capsule
    chain is ``segments`` (k, 2, 3), both in the region's frame, held at ``wrist_position``
    (:func:`_grasp_axis`); None when ``roll_range_rad`` is no range."""
    if not isinstance(roll_range_rad, tuple) or roll_range_rad[1] <= roll_range_rad[0]:
        return None
    point, axis = _grasp_axis(segments, wrist_position)
    inv = rigid_inverse(local)
    return _Grip(
        point=inv[:3, :3] @ point + inv[:3, 3],
        axis=inv[:3, :3] @ axis,
        roll_range_rad=(float(roll_range_rad[0]), float(roll_range_rad[1])),
    )


@dataclass
class _Arm:
    """What one hand is doing."""

    mode: Literal["rest", "reach", "hold"] = "rest"
    target: Callable[[float], FloatArray] | None = None
    start_frame: FloatArray | None = None
    start_s: float = 0.0
    duration_s: float = 1.0
    handle: ActionHandle | None = None
    swivel: float = math.nan
    orientation_error: float = 0.0  # the wrist's miss of the goal orientation (rad)
    key: object = None  # the (object, hand target) reached, for NewReachTarget
    regrip: bool = False  # letting go of a rim to take hold one window back
    after: Callable[[float], None] | None = None  # called once on arrival
    # Grasp state
    posture: Posture = field(default_factory=Posture.open)
    closing: tuple[Posture, Posture, float, ActionHandle] | None = None
    holding: tuple[str, str] | None = None  # (object, region)
    carried: str | None = None
    object_in_hand: FloatArray | None = None
    last_frame: FloatArray | None = None  # the hand frame reached last step (world)
    posture_checked_s: float = -math.inf
    need: tuple[float, float] = (0.0, 0.0)  # the trunk bend and crouch this arm asked for
    arc_m: float = 0.0  # how high the approach's path rises over the straight line
    grip: _Grip | None = None  # the tube held, when the target is on a grasp region
    roll_rad: float = 0.0  # the hand's turn about the grip's tube, chosen while it holds
    # The grip's turn by roll_rad (grip, roll, (4, 4)): most steps of a hold keep the roll.
    turn: tuple[_Grip, float, FloatArray] | None = None
    posed: bool = False  # the arm was posed by its IK (not resting) last step
    rest_from: tuple[FloatArray, float] | None = None  # returning to rest: from, since


class SimHuman:
    """A virtual human in a simulation (see the module docstring for its actions).

    Attributes
    ----------
    name : str
        Its scene node.
    body : Human
    yaw : float
        Heading (rad): 0 faces +z.
    """

    def __init__(
        self,
        sim: Simulation,
        name: str,
        body: Human,
        *,
        position: npt.ArrayLike,
        facing: npt.ArrayLike,
        walk_params: WalkParams | None = None,
    ) -> None:
        self.sim = sim
        self.name = name
        self.body = body
        self.walk_params = walk_params or WalkParams()
        p = np.asarray(position, dtype=np.float64)
        self.root_xz = np.array([p[0], p[2]])
        self.floor_y = float(p[1])
        self.yaw = heading_of(facing)
        self.hips_offset = np.array([0.0, -0.004 * body.stature_m, 0.0])
        self.rotations = np.tile(np.eye(3), (len(BODY_JOINTS), 1, 1))
        self.arms = {s: _Arm() for s in _SIDES}
        self.lean = 0.0
        self.lean_target = 0.0
        self.crouch = 0.0
        self.crouch_target = 0.0
        self.arm_swing = 0.0
        self.gaze = np.zeros(2)  # yaw, pitch of the whole gaze (rad), relative to the chest
        self.look: tuple[Callable[[float], FloatArray], ActionHandle] | None = None
        self.gait: tuple[Gait, float, ActionHandle] | None = None
        self._walk_legs: list[tuple[FloatArray, float]] = []  # a walk's pieces still to go
        ankles = self._standing_ankles()
        self.ankles = ankles
        self.ankle_yaw = np.full(2, self.yaw)
        self.stance = np.ones(2, dtype=bool)
        self._rest_arms()

    # ---- geometry helpers ---------------------------------------------------------------

    def root_matrix(self) -> FloatArray:
        """(4, 4) world transform of the human node (on the floor, facing ``yaw``)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        x, z = self.root_xz
        return np.array(
            [[c, 0.0, s, x], [0.0, 1.0, 0.0, self.floor_y], [-s, 0.0, c, z], [0.0, 0.0, 0.0, 1.0]]
        )

    def _standing_ankles(self) -> FloatArray:
        off = self.body.offsets
        x = abs(off[BODY_JOINTS.index("leftUpperLeg")][0])
        ankle_y = 0.039 * self.body.stature_m
        m = self.root_matrix()
        pts = np.array([[x, ankle_y, 0.0], [-x, ankle_y, 0.0]])
        out: FloatArray = pts @ m[:3, :3].T + m[:3, 3]
        return out

    def pose(self) -> Pose:
        """The current :class:`~handhold.human.body.Pose` (copies)."""
        return Pose(
            self.body.offsets[0] + self.hips_offset,
            self.rotations.copy(),
            self.arms["left"].posture,
            self.arms["right"].posture,
        )

    def joint_matrices(self) -> FloatArray:
        """(J + 30, 4, 4) every joint's world matrix now (body, then fingers)."""
        return self.body.joint_matrices(self.pose(), self.root_matrix())

    def hand_frame(self, side: str) -> FloatArray:
        """(4, 4) the world hand frame (:class:`~handhold.hand.HandModel` axes) now."""
        m = self.body.body_matrices(self.pose(), self.root_matrix())
        return np.asarray(m[BODY_JOINTS.index(f"{side}Hand")])

    def _rest_arms(self) -> None:
        for side in _SIDES:
            arm = self.arms[side]
            j = _JOINT[f"{side}UpperArm"]
            if arm.mode != "rest":
                arm.posed, arm.rest_from = True, None
                continue
            if arm.posed:  # it just let go: return to the side from where it is
                arm.posed = False
                arm.rest_from = (self.rotations[j : j + 3].copy(), self.sim.time_s)
            # A resting arm hangs: the trunk's forward bend (pelvis and spine) is undone
            # at the shoulder, so it keeps pointing down however deep the bend.
            swing = self.arm_swing * (1.0 if side == "right" else -1.0) + self.lean
            down, elbow = _REST_ARM[side]
            self.rotations[j] = _rot_x(-swing) @ down if swing else down
            self.rotations[j + 1] = elbow
            self.rotations[j + 2] = _EYE3
            if arm.rest_from is not None:
                start, t0 = arm.rest_from
                u = _min_jerk((self.sim.time_s - t0) / REST_RETURN_S)
                if u >= 1.0:
                    arm.rest_from = None
                    continue
                for k in range(3):
                    q = quat_slerp(
                        quat_from_matrix(start[k]), quat_from_matrix(self.rotations[j + k]), u
                    )
                    self.rotations[j + k] = quat_to_matrix(q)

    # ---- actions ------------------------------------------------------------------------

    def _handle(self, action: str) -> ActionHandle:
        return ActionHandle(action=action, human=self.name, started_s=self.sim.time_s)

    def _fail(self, handle: ActionHandle, reason: str) -> ActionHandle:
        if handle.status == "running":
            handle._finish("failed", self.sim.time_s, reason)
            self.sim.events.emit(ActionFailed(self.sim.time_s, self.name, handle.action, reason))
        return handle

    def _done(self, handle: ActionHandle) -> None:
        if handle.status == "running":
            handle._finish("done", self.sim.time_s, None)

    def walk_to(self, position: Any, facing: npt.ArrayLike | None = None) -> ActionHandle:
        """Walk to ``position`` (world (3,) point, or a :class:`~handhold.scene.StandPose`
        / ``(object, position name)`` of the scene) and turn to ``facing`` (default: the
        stand pose's, else the direction walked). Ends with ``WalkReached``."""
        handle = self._handle("walk_to")
        if isinstance(position, tuple) and len(position) == 2 and isinstance(position[0], str):
            position = self.sim.scene.position_in_world(position[0], position[1])
        if hasattr(position, "facing") and hasattr(position, "position"):
            facing = position.facing if facing is None else facing
            position = position.position
        goal = np.asarray(position, dtype=np.float64)
        if goal.shape != (3,) or not np.all(np.isfinite(goal)):
            return self._fail(handle, f"walk_to needs a finite (x, y, z) point, got {position!r}")
        goal_xz = np.array([goal[0], goal[2]])
        try:
            path = plan_path(self.root_xz, goal_xz, self.sim.obstacles, params=self.walk_params)
        except PathBlockedError as e:
            return self._fail(handle, str(e))
        if facing is None:
            d = goal_xz - self.root_xz
            end_yaw = math.atan2(float(d[0]), float(d[1])) if np.linalg.norm(d) > 1e-6 else self.yaw
        else:
            f = np.asarray(facing, dtype=np.float64)
            if f.shape != (3,) or math.hypot(f[0], f[2]) < 1e-9:
                return self._fail(handle, f"facing must be a horizontal direction, got {facing!r}")
            end_yaw = heading_of(f)
        if self.gait is not None:
            self._fail(self.gait[2], "replaced by walk_to")
        self._let_go_to_walk()
        # Sharp corners are walked as walks of their own with a pivot turn at each.
        pieces = split_at_corners(path)
        ends = [heading_of((b[-1, 0] - b[0, 0], 0.0, b[-1, 1] - b[0, 1])) for b in pieces[1:]]
        self._walk_legs = [
            (piece, float(yaw)) for piece, yaw in zip(pieces, [*ends, end_yaw], strict=True)
        ]
        self._start_walk_leg(self.sim.time_s, handle)
        return handle

    def _start_walk_leg(self, t: float, handle: ActionHandle) -> None:
        """Start the next piece of a walk (:meth:`walk_to`) from where the feet are."""
        path, end_yaw = self._walk_legs.pop(0)
        spacing = 2 * abs(self.body.offsets[BODY_JOINTS.index("leftUpperLeg")][0])
        gait = Gait(
            path=path,
            end_yaw=end_yaw,
            start_yaw=self.yaw,
            stature_m=self.body.stature_m,
            foot_spacing_m=spacing,
            start_plants=self.ankles.copy(),
            params=self.walk_params,
        )
        self.gait = (gait, t, handle)

    def _let_go_to_walk(self) -> None:
        """A human that walks off lets go of what its hands hold or reach for (a grasp is
        released, a reach or hold ends as failed "replaced by walk_to"); a hand carrying
        an object keeps it."""
        for side, arm in self.arms.items():
            if arm.mode == "rest" or arm.carried is not None:
                continue
            if arm.holding is not None:
                self.release(side)
                continue
            if arm.handle is not None and arm.handle.status == "running":
                self._fail(arm.handle, "replaced by walk_to")
            arm.mode, arm.target, arm.handle, arm.last_frame = "rest", None, None, None
            arm.key, arm.regrip, arm.after = None, False, None
        if all(a.mode == "rest" for a in self.arms.values()):
            self.lean_target = 0.0
            self.crouch_target = 0.0

    def _target_fn(self, target: TargetSpec) -> Callable[[float], FloatArray]:
        scene = self.sim.scene
        if callable(target):
            return target  # type: ignore[no-any-return]
        if isinstance(target, tuple) and len(target) == 2 and isinstance(target[0], str):
            obj, name = target
            scene.instance(obj).definition.hand_target(name)  # KeyError if unknown
            return lambda t: scene.hand_target_in_world(obj, name, t=t)
        if hasattr(target, "matrix"):
            m = np.asarray(target.matrix, dtype=np.float64)
            return lambda t: m
        m = np.asarray(target, dtype=np.float64)
        if m.shape != (4, 4) or not np.all(np.isfinite(m)):
            raise ValueError(
                "a reach target is a (4, 4) world frame, an (object, hand target) pair or a "
                f"function of time; got {type(target).__name__}"
            )
        return lambda t: m

    def look_at(self, target: Any) -> ActionHandle:
        """Track ``target`` with the eyes, head and neck until :meth:`stop_looking` (or
        another look): a world point (3,), an ``(object, hand target)`` pair, a hand
        (``'left'`` / ``'right'``), or a function of time giving a point. ``LookStarted``
        now, ``LookEnded`` when it stops (the handle is then done)."""
        handle = self._handle("look_at")
        scene = self.sim.scene
        fn: Callable[[float], FloatArray]
        if isinstance(target, str) and target in _SIDES:
            side = target
            fn = lambda t: self.hand_frame(side)[:3, 3]  # noqa: E731
        elif callable(target):
            fn = target
        elif isinstance(target, tuple) and len(target) == 2 and isinstance(target[0], str):
            obj, name = target
            if any(h.name == name for h in scene.instance(obj).definition.hand_targets):
                fn = lambda t: scene.hand_target_in_world(obj, name, t=t)[:3, 3]  # noqa: E731
            else:
                fn = lambda t: scene.part_matrix(obj, name, t=t)[:3, 3]  # noqa: E731
        else:
            p = np.asarray(target, dtype=np.float64)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                return self._fail(
                    handle, f"look_at needs a point, a hand or a frame, got {target!r}"
                )
            fn = lambda t: p  # noqa: E731
        if self.look is not None:
            self.stop_looking()
        self.look = (fn, handle)
        self.sim.events.emit(LookStarted(self.sim.time_s, self.name, str(target)))
        return handle

    def stop_looking(self) -> None:
        """End the current look (``LookEnded``); the gaze returns ahead smoothly."""
        if self.look is not None:
            _, handle = self.look
            self.look = None
            self._done(handle)
            self.sim.events.emit(LookEnded(self.sim.time_s, self.name))

    def reach(
        self,
        hand: str,
        target: TargetSpec,
        *,
        duration_s: float | None = None,
        action: str = "reach",
        _handle: ActionHandle | None = None,
        _grip: _Grip | None = None,
        _queued: bool = False,
    ) -> ActionHandle:
        """Move ``hand`` to ``target`` (:data:`TargetSpec`) with a minimum-jerk approach;
        ``ReachReached`` on arrival, then the hand holds (follows) the target. A target
        beyond the arm even with the trunk bent is first approached by a step (a walk of
        at most a stride, turning to face it) when the floor is free. With the
        simulation's ``reach_starts_per_step`` used up in this step, the reach waits for
        the next step with room (its handle runs)."""
        handle = self._handle(action) if _handle is None else _handle
        if hand not in _SIDES:
            return self._fail(handle, f"a hand is 'left' or 'right', got {hand!r}")
        try:
            fn = self._target_fn(target)
        except (KeyError, ValueError) as e:
            return self._fail(handle, str(e).strip('"'))
        sim = self.sim
        budget = sim.reach_starts_per_step
        if budget is not None and action == "reach" and _handle is None and _grip is None:
            if sim._reach_queue or sim._reach_starts >= budget:
                sim._reach_queue.append((self, hand, target, duration_s, handle))
                return handle
            sim._reach_starts += 1
        arm = self.arms[hand]
        key = target if isinstance(target, tuple) else None
        same = key is not None and arm.key == key and arm.mode != "rest"
        on_way = arm.mode == "reach" and arm.handle is not None and arm.handle.status == "running"
        if same and action == "new_reach_target" and on_way and arm.handle is not None:
            return arm.handle  # already on its way there: let the reach go on
        if arm.handle is not None and arm.handle.status == "running":
            self._fail(arm.handle, f"replaced by {action}")
        start = self.hand_frame(hand) if arm.last_frame is None else arm.last_frame
        goal = fn(self.sim.time_s)
        if not np.all(np.isfinite(goal)):
            return self._fail(handle, "the reach target is not finite")
        jumped = float(np.linalg.norm(goal[:3, 3] - start[:3, 3])) > REGRIP_JUMP_M
        regrip = same and arm.mode == "hold" and jumped and duration_s is None
        if regrip:
            duration_s = REGRIP_S  # the held rim target jumped back a window: re-grip
        from handhold.human.stepper import posture_for

        found = posture_for(self, hand, goal)
        # A re-grip keeps the tube it holds and its roll about it (chosen as it follows).
        grip = arm.grip if regrip else _grip or self._target_grip(key)
        if found is not None and key is not None and not regrip:
            fn, goal, found, roll = self._rolled_to_fit(hand, grip, fn, goal, found)
            if grip is not None:
                lo, hi = grip.roll_range_rad
                grip = replace(grip, roll_range_rad=(lo - roll, hi - roll))
        if found is None:
            if (
                (_handle is None or _queued)
                and self.gait is None
                and self._step_towards(hand, target, goal, handle, duration_s, action, _grip)
            ):
                return handle
            shoulder = self._shoulder_at_lean(hand, LEAN_MAX_RAD)
            short = float(np.linalg.norm(goal[:3, 3] - shoulder)) - (
                self.body.upper_arm_m + self.body.forearm_m
            )
            return self._fail(
                handle,
                f"the {hand} hand target is out of reach: {short:.3f} m beyond the arm even "
                f"with the trunk bent {math.degrees(LEAN_MAX_RAD):.0f} deg (walk closer)",
            )
        lean, crouch = found
        arm.need = found
        others = [a for s, a in self.arms.items() if s != hand and a.mode != "rest"]
        self.lean_target = max([lean] + [self.lean_target] * bool(others))
        self.crouch_target = max([crouch] + [self.crouch_target] * bool(others))
        dist = float(np.linalg.norm(goal[:3, 3] - start[:3, 3]))
        arm.mode = "reach"
        arm.target = fn
        arm.key = key
        arm.regrip = regrip
        arm.grip = grip
        arm.roll_rad = arm.roll_rad if regrip else 0.0
        arm.start_frame = start.copy()
        arm.start_s = self.sim.time_s
        arm.duration_s = (
            duration_s if duration_s is not None else REACH_BASE_S + dist / REACH_SPEED_M_S
        )
        arm.handle = handle
        arm.after = None
        arm.arc_m = self._approach_arc(start[:3, 3], goal[:3, 3])
        return handle

    def _orientation_miss(self, side: str, goal: FloatArray, posture: tuple[float, float]) -> float:
        """How far (rad) the arm misses ``goal``'s orientation with the trunk bent and the
        knees crouched as ``posture`` (lean, crouch), a joint limit's excess counted ten
        times; inf when the wrist's position is out of reach."""
        from handhold.human.body import HAND_FRAME_IN_BONE
        from handhold.human.ik import solve_arms

        lean, crouch = posture
        saved_rot, saved_hips = self.rotations.copy(), self.hips_offset.copy()
        try:
            self._bend_trunk(lean)
            self.hips_offset = self._hips_for(lean, crouch)
            m = self.body.body_matrices(self.pose(), self.root_matrix())
        finally:
            self.rotations[:], self.hips_offset = saved_rot, saved_hips
        r = m[_JOINT[f"{side}Shoulder"], :3, :3]
        sol = solve_arms(
            upper_m=[self.body.upper_arm_m],
            lower_m=[self.body.forearm_m],
            right=[side == "right"],
            wrist_in_shoulder=[r.T @ (goal[:3, 3] - m[_JOINT[f"{side}UpperArm"], :3, 3])],
            hand_in_shoulder=[r.T @ goal[:3, :3] @ HAND_FRAME_IN_BONE[side].T],
        )
        if sol.error[0] is not None:
            return math.inf
        return float(sol.orientation_error[0] + 10.0 * sol.limit_excess[0])

    def _target_grip(self, key: tuple[str, str] | None) -> _Grip | None:
        """The :class:`_Grip` of hand target ``key = (object, name)`` on a grasp region,
        the hand held at the middle of its parameter set's wrist-position range and free
        to roll half the set's wrist-roll range (at most :data:`ROLL_MAX_RAD`) either way
        (the target's own roll is not recorded: taken as the range's middle); None for a
        target on no region (or no hand target)."""
        from handhold.transforms import transform_matrix

        if key is None:
            return None
        obj, name = key
        so = self.sim.scene.instance(obj).definition
        try:
            target = so.hand_target(name)
        except KeyError:
            return None
        if target.region is None:
            return None
        region = so.grasp_region(target.region)
        sets = [p for p in region.params if target.params in (None, p.name)]
        if not sets:
            return None
        roll = sets[0].params.wrist_roll_rad
        half = (roll[1] - roll[0]) / 2 if isinstance(roll, tuple) else 0.0
        limit = min(half, ROLL_MAX_RAD)
        return _grip_of(
            so.region_capsules(target.region).segments,
            sets[0].params.wrist_position,
            transform_matrix(target.position, target.rotation),
            (-limit, limit),
        )

    def _rolled_to_fit(
        self,
        side: str,
        grip: _Grip | None,
        fn: Callable[[float], FloatArray],
        goal: FloatArray,
        found: tuple[float, float],
    ) -> tuple[Callable[[float], FloatArray], FloatArray, tuple[float, float], float]:
        """A hand target on a grasp region (``grip``) that the arm cannot meet exactly,
        rolled about the region's tube (the same grasp, the hand turned round the handle,
        within the grip's roll range and :data:`ROLL_MAX_RAD`) to the nearest roll it
        meets exactly, else the least missed; unchanged when it is met, or ``grip`` is
        None. Returns the target function, its frame now, the posture and the roll."""
        from handhold.human.stepper import COMFORT_CROUCH, posture_cost, posture_for

        if grip is None:
            return fn, goal, found, 0.0
        comfort = COMFORT_CROUCH * self.body.stature_m

        def badness(miss: float, posture: tuple[float, float]) -> tuple[float, float]:
            return (miss if miss >= 1e-9 else 0.0, posture_cost(posture))

        def good(b: tuple[float, float], posture: tuple[float, float]) -> bool:
            return b[0] == 0.0 and posture[1] <= comfort + 1e-12

        first = badness(self._orientation_miss(side, goal, found), found)
        if good(first, found):
            return fn, goal, found, 0.0
        # Met only with a deep crouch, or not exactly: the nearest roll that the arm
        # meets exactly with the knees straight(er), else the least missed.
        lo, hi = grip.roll_range_rad
        limit = min(-lo, hi, ROLL_MAX_RAD)
        steps = int(limit / ROLL_STEP_RAD + 1e-9)
        best = (first, 0.0, goal, found)
        for k in range(1, steps + 1):
            for sign in (1.0, -1.0):
                roll = sign * k * ROLL_STEP_RAD
                g = goal @ grip.turns(np.array([roll]))[0]
                posture = posture_for(self, side, g)
                if posture is None:
                    continue
                b = badness(self._orientation_miss(side, g, posture), posture)
                if b < best[0]:
                    best = (b, roll, g, posture)
                if good(b, posture):
                    break
            if good(best[0], best[3]):
                break
        _, roll, g, posture = best
        if roll == 0.0:
            return fn, goal, found, 0.0
        c = grip.turns(np.array([roll]))[0]

        def rolled(t: float) -> FloatArray:
            out: FloatArray = fn(t) @ c
            return out

        return rolled, g, posture, roll

    def _grasp_that_fits(
        self, hand: str, obj: str, region: str, params: str | None, result: GraspResult
    ) -> GraspResult:
        """``result``, or when the arm cannot meet its wrist frame exactly from here, or
        the wrist would rest on the scene's solid boxes (a big hand's wrist on the table
        under a low handle), the grasp searched again in narrower windows of the
        parameter set's ranges: the wrist's roll in 2 x :data:`ROLL_STEP_RAD` windows
        (from the range's middle out), each on the whole wrist-position range, then its
        far and its near half. The first that fits is kept, else the least bad."""
        from handhold.human.capsules import CAPSULES, _box_signed_distance
        from handhold.human.stepper import (
            CLEARANCE_M,
            COMFORT_CROUCH,
            posture_cost,
            posture_for,
        )

        boxes = [b for o in self.sim.obstacles for b in o.boxes()]
        wrist_r = CAPSULES[f"{hand}LowerArm"][2] * self.body.stature_m
        comfort = COMFORT_CROUCH * self.body.stature_m

        def badness(r: GraspResult) -> tuple[bool, float, bool, float]:
            frame = self.sim.scene.region_follow(obj, region, t=self.sim.time_s) @ r.wrist_in_object
            on_box = (
                bool(boxes)
                and float(
                    _box_signed_distance(
                        frame[None, None, :3, 3],
                        np.array([b[0] for b in boxes])[None],
                        np.array([b[1] for b in boxes])[None],
                    ).min()
                )
                < wrist_r - CLEARANCE_M
            )
            posture = posture_for(self, hand, frame)
            if posture is None:
                return on_box, math.inf, True, math.inf
            miss = self._orientation_miss(hand, frame, posture)
            # Met exactly, a deep knee crouch is worse than a straighter grasp's.
            return (
                on_box,
                miss if miss >= 1e-9 else 0.0,
                posture[1] > comfort + 1e-12,
                posture_cost(posture),
            )

        def fits(b: tuple[bool, float, bool, float]) -> bool:
            return not b[0] and b[1] == 0.0 and not b[2]

        best = (badness(result), result)
        if fits(best[0]):
            return result
        spec = self.sim.scene.instance(obj).definition.grasp_region(region)
        sets = [p for p in spec.params if params in (None, p.name)]
        if not sets:
            return result
        roll, where = sets[0].params.wrist_roll_rad, sets[0].params.wrist_position
        rolls: list[tuple[float, float] | None] = [None]
        if isinstance(roll, tuple) and roll[1] - roll[0] > 2 * ROLL_STEP_RAD:
            lo, hi = roll
            mid = (lo + hi) / 2
            n = int((hi - lo) / 2 / ROLL_STEP_RAD + 1e-9)
            centres = [mid + k * ROLL_STEP_RAD for k in range(-n, n + 1)]
            centres = [c for c in centres if lo + ROLL_STEP_RAD <= c <= hi - ROLL_STEP_RAD + 1e-12]
            rolls += [
                (c - ROLL_STEP_RAD, c + ROLL_STEP_RAD)
                for c in sorted(centres, key=lambda c: abs(c - mid))
            ]
        spans: list[tuple[float, float] | None] = [None]
        if isinstance(where, tuple) and where[1] > where[0]:
            mid_w = (where[0] + where[1]) / 2
            spans += [(mid_w, where[1]), (where[0], mid_w)]
        hand_model = self.body.hand(hand)
        for span in spans:
            for window in rolls:
                if window is None and span is None:
                    continue
                got = self.sim.grasp_for(
                    hand_model, obj, region, params, roll_rad=window, position=span
                )
                if not got.success:
                    continue
                b = badness(got)
                if b < best[0]:
                    best = (b, got)
                if fits(b):
                    return got
        return best[1]

    def _approach_arc(self, start: FloatArray, goal: FloatArray) -> float:
        """How high (m) a reach's path from ``start`` to ``goal`` (hand points) rises at
        its middle (``arc * sin(pi u)`` over the straight line) so that the hand, as a
        ball of :data:`APPROACH_CLEAR` of stature, passes over the scene's solid boxes (a
        table's edge) on the way: the least of :data:`APPROACH_ARCS` that clears, else
        the highest; 0 with nothing in the way."""
        from handhold.human.capsules import _box_signed_distance

        boxes = [b for o in self.sim.obstacles for b in o.boxes()]
        if not boxes:
            return 0.0
        lo = np.array([b[0] for b in boxes])[None]
        hi = np.array([b[1] for b in boxes])[None]
        u = np.linspace(0.05, 0.85, 17)[:, None]
        clear = APPROACH_CLEAR * self.body.stature_m
        # Where the goal itself lies close to a box (a handle over a table) the path may
        # come as close as the goal does.
        near_goal = float(_box_signed_distance(goal[None, None], lo, hi).min())
        need = min(clear, near_goal)
        for arc in APPROACH_ARCS:
            pts = start + (goal - start) * u
            pts[:, 1] += arc * np.sin(np.pi * u[:, 0])
            if float(_box_signed_distance(pts[:, None], lo, hi).min()) >= need:
                return arc
        return APPROACH_ARCS[-1]

    def _step_towards(
        self,
        hand: str,
        target: TargetSpec,
        goal: FloatArray,
        handle: ActionHandle,
        duration_s: float | None,
        action: str,
        grip: _Grip | None,
    ) -> bool:
        """Start a step towards a target beyond the arm (then the reach); False when it
        would take more than a stride, or the floor there is not free."""
        arm_m = self.body.upper_arm_m + self.body.forearm_m
        g = np.array([goal[0, 3], goal[2, 3]])
        d = g - self.root_xz
        dist = float(np.linalg.norm(d))
        if dist < 1e-6:
            return False
        stand = g - d / dist * STEP_STAND * arm_m
        if float(np.linalg.norm(stand - self.root_xz)) > self.walk_params.stride * (
            self.body.stature_m
        ):
            return False
        facing = (float(d[0]), 0.0, float(d[1]))
        walk = self.walk_to((float(stand[0]), self.floor_y, float(stand[1])), facing)
        if walk.status == "failed":
            return False

        def then_reach(t: float) -> None:
            self.reach(
                hand, target, duration_s=duration_s, action=action, _handle=handle, _grip=grip
            )

        walk._on_done = then_reach
        return True

    def new_reach_target(self, hand: str, target: TargetSpec) -> ActionHandle:
        """Send ``hand`` to a new target (the paper's NewReachTarget): a short reach when
        it moved away, or straight on when it is already there."""
        return self.reach(hand, target, action="new_reach_target")

    def _shoulder_at_lean(self, side: str, lean: float) -> FloatArray:
        saved, saved_hips = self.rotations.copy(), self.hips_offset.copy()
        self._bend_trunk(lean)
        self.hips_offset = self._hips_for(lean, self.crouch)
        try:
            m = self.body.body_matrices(self.pose(), self.root_matrix())
            return np.asarray(m[BODY_JOINTS.index(f"{side}UpperArm"), :3, 3])
        finally:
            self.rotations[:], self.hips_offset = saved, saved_hips

    def _grasp_result(self, hand: str, obj: str, region: str, params: str | None) -> GraspResult:
        return self.sim.grasp_for(self.body.hand(hand), obj, region, params)

    def _grasp_grip(
        self, hand: str, obj: str, region: str, params: str | None, result: GraspResult
    ) -> _Grip | None:
        """The :class:`_Grip` of grasp ``result`` of ``obj``'s ``region``: the tube's
        axis where the grasp holds it (its wrist position), free to roll over what is left
        of the parameter set's wrist-roll range beside the grasp's own roll."""
        so = self.sim.scene.instance(obj).definition
        sets = [p for p in so.grasp_region(region).params if params in (None, p.name)]
        sets = [p for p in sets if hand in p.hands] or sets  # as Simulation.grasp_for
        roll = sets[0].params.wrist_roll_rad if sets else 0.0
        if not isinstance(roll, tuple):
            return None
        own = result.wrist_params["roll_rad"]
        return _grip_of(
            so.region_capsules(region).segments,
            result.wrist_params["position"],
            result.wrist_in_object,
            (roll[0] - own, roll[1] - own),
        )

    def grasp(self, hand: str, region: tuple[str, str], params: str | None = None) -> ActionHandle:
        """Grasp ``region = (object, region name)`` with ``hand`` using parameter set
        ``params`` (default: the region's first for this hand): the hand moves to this
        hand's grasp frame, then the fingers close; ``GraspClosed`` when they have."""
        handle = self._handle("grasp")
        if hand not in _SIDES:
            return self._fail(handle, f"a hand is 'left' or 'right', got {hand!r}")
        obj, name = region
        try:
            result = self._grasp_result(hand, obj, name, params)
        except (KeyError, ValueError) as e:
            return self._fail(handle, str(e).strip('"'))
        if not result.success:
            return self._fail(handle, f"no grasp of {obj}.{name} for this hand: {result.reason}")
        scene = self.sim.scene
        result = self._grasp_that_fits(hand, obj, name, params, result)
        wrist_in_object = result.wrist_in_object

        def frame(t: float) -> FloatArray:
            out: FloatArray = scene.region_follow(obj, name, t=t) @ wrist_in_object
            return out

        reach = self.reach(
            hand, frame, action="grasp", _grip=self._grasp_grip(hand, obj, name, params, result)
        )
        arm = self.arms[hand]
        # The grasp handle is the reach's: it ends when the fingers have closed.
        arm.handle = None

        def close(t: float) -> None:
            arm.closing = (arm.posture, result.posture, t, reach)
            arm.holding = (obj, name)

        arm.after = close
        arm.handle = reach
        reach._keep_running = True
        return reach

    def release(self, hand: str) -> ActionHandle:
        """Open ``hand`` and let go (``Released``); a carried object stays where it is."""
        handle = self._handle("release")
        arm = self.arms.get(hand)
        if arm is None:
            return self._fail(handle, f"a hand is 'left' or 'right', got {hand!r}")
        if arm.holding is None:
            return self._fail(handle, f"the {hand} hand holds nothing")
        obj = arm.holding[0]
        arm.holding = None
        arm.carried = None
        arm.object_in_hand = None
        arm.closing = None
        arm.posture = Posture.open()
        if arm.handle is not None and arm.handle.status == "running":
            self._fail(arm.handle, "replaced by release")
        arm.mode, arm.target, arm.handle, arm.last_frame = "rest", None, None, None
        if all(a.mode == "rest" for a in self.arms.values()):
            self.lean_target = 0.0
            self.crouch_target = 0.0
        self.sim.events.emit(Released(self.sim.time_s, self.name, hand, obj))
        self._done(handle)
        return handle

    def pick_up(
        self, hand: str, region: tuple[str, str], params: str | None = None, *, lift_m: float = 0.15
    ) -> ActionHandle:
        """Grasp ``region``, attach its object to the hand and lift it by ``lift_m``; done
        when lifted. The object then moves with the hand until :meth:`put_down`."""
        handle = self._handle("pick_up")
        g = self.grasp(hand, region, params)
        if g.status == "failed":
            return self._fail(handle, g.reason or "grasp failed")
        obj = region[0]
        arm = self.arms[hand]

        def lifted_frame(start: FloatArray) -> Callable[[float], FloatArray]:
            goal = start.copy()
            goal[1, 3] += lift_m
            return lambda t: goal

        def on_closed(t: float) -> None:
            hand_w = arm.last_frame if arm.last_frame is not None else self.hand_frame(hand)
            arm.carried = obj
            arm.object_in_hand = rigid_inverse(hand_w) @ self.sim.scene.world_matrix(obj)
            lift = self.reach(hand, lifted_frame(hand_w), action="pick_up")
            arm.handle = handle
            lift.status = "done"
            lift.ended_s = t

        g._on_done = on_closed
        return handle

    def put_down(self, hand: str, position: npt.ArrayLike) -> ActionHandle:
        """Carry the held object so its origin lands on ``position`` (world (3,), the
        object upright as picked) or at a (4, 4) world frame; done when it is there (the
        hand still holds it: :meth:`release` lets go)."""
        handle = self._handle("put_down")
        arm = self.arms.get(hand)
        if arm is None or arm.carried is None or arm.object_in_hand is None:
            return self._fail(handle, f"the {hand} hand carries nothing to put down")
        where = np.asarray(position, dtype=np.float64)
        goal_obj = self.sim.scene.world_matrix(arm.carried)
        if where.shape == (3,):
            goal_obj[:3, 3] = where
        elif where.shape == (4, 4):
            goal_obj = where
        else:
            return self._fail(
                handle, f"put_down needs a point (3,) or a frame (4, 4), got {where.shape}"
            )
        goal_hand = goal_obj @ rigid_inverse(arm.object_in_hand)
        self.reach(hand, goal_hand, action="put_down")
        arm.handle = handle
        return handle

    # ---- the step -----------------------------------------------------------------------

    def _update_walk(self, t: float) -> None:
        if self.gait is None:
            self.arm_swing = 0.0
            return
        gait, t0, handle = self.gait
        g = gait.at(t - t0)
        self.root_xz = np.asarray(g["root_xz"], dtype=np.float64)
        self.yaw = float(g["yaw"])  # type: ignore[arg-type]
        self.ankles = np.asarray(g["ankles"], dtype=np.float64)
        self.ankle_yaw = np.asarray(g["ankle_yaw"], dtype=np.float64)
        self.stance = np.asarray(g["stance"], dtype=bool)
        self.hips_offset = np.asarray(g["hips_offset"], dtype=np.float64)
        self.arm_swing = float(g["arm_swing"])  # type: ignore[arg-type]
        if g["done"] and self._walk_legs:
            self._start_walk_leg(t, handle)  # on from a sharp corner, after its pivot
        elif g["done"]:
            self.gait = None
            self._done(handle)
            self.sim.events.emit(WalkReached(t, self.name))
            if handle._on_done is not None:
                handle._on_done(t)

    def _update_look(self, dt: float, t: float) -> None:
        from handhold.human.body import JOINT_LIMITS_DEG

        if self.look is None and not self.gaze.any():
            return  # looking ahead, at rest: nothing to move
        want = np.zeros(2)
        if self.look is not None:
            fn, _ = self.look
            point = np.asarray(fn(t), dtype=np.float64)
            # The direction in the upper chest's frame (the spine's lean included).
            m = self.body.body_matrices(self.pose(), self.root_matrix())
            chest = m[BODY_JOINTS.index("upperChest")]
            eyes = 0.5 * (
                m[BODY_JOINTS.index("leftEye"), :3, 3] + m[BODY_JOINTS.index("rightEye"), :3, 3]
            )
            d = chest[:3, :3].T @ (point - eyes)
            if np.linalg.norm(d) > 1e-6:
                want = np.array([math.atan2(d[0], d[2]), math.atan2(-d[1], math.hypot(d[0], d[2]))])
        # Smooth pursuit: first order with a rate limit (no snapping).
        step = (want - self.gaze) * min(1.0, dt / LOOK_TIME_S)
        rate = float(np.linalg.norm(step)) / dt
        if rate > LOOK_MAX_RATE:
            step *= LOOK_MAX_RATE / rate
        self.gaze = self.gaze + step
        lim = JOINT_LIMITS_DEG
        yaw, pitch = self.gaze
        eye_yaw = float(np.clip(EYE_SHARE * yaw, *np.radians(lim["eye"]["yaw"])))
        eye_pitch = float(np.clip(EYE_SHARE * pitch, *np.radians(lim["eye"]["pitch"])))
        rest_yaw, rest_pitch = yaw - eye_yaw, pitch - eye_pitch
        tw = np.radians(lim["neck"]["twist"])
        fl = np.radians(lim["neck"]["flexion"])
        head_yaw = float(np.clip(rest_yaw / 2, *tw))
        head_pitch = float(np.clip(rest_pitch / 2, *fl))
        for name in ("neck", "head"):
            self.rotations[BODY_JOINTS.index(name)] = _rot_x(head_pitch) @ _rot_y(head_yaw)
        # What the neck and head could not take, the eyes take up to their limits.
        eye_yaw = float(np.clip(yaw - 2 * head_yaw, *np.radians(lim["eye"]["yaw"])))
        eye_pitch = float(np.clip(pitch - 2 * head_pitch, *np.radians(lim["eye"]["pitch"])))
        eye = _rot_x(eye_pitch) @ _rot_y(eye_yaw)
        self.rotations[BODY_JOINTS.index("leftEye")] = eye
        self.rotations[BODY_JOINTS.index("rightEye")] = eye

    def _update_lean(self, dt: float) -> None:
        rate = math.radians(60.0) * dt
        self.lean += min(max(self.lean_target - self.lean, -rate), rate)
        step = CROUCH_RATE * dt
        self.crouch += min(max(self.crouch_target - self.crouch, -step), step)
        pelvis, spine, (_, down, back) = trunk_bend_one(self.lean, self.body.stature_m)
        if self.gait is None:
            self.hips_offset = np.array(
                [0.0, -0.004 * self.body.stature_m - self.crouch + down, back]
            )
        if self.lean == 0.0:
            self.rotations[_HIPS] = self.rotations[_SPINE] = _EYE3
            return
        self.rotations[_HIPS] = _rot_x(pelvis)
        self.rotations[_SPINE] = _rot_x(spine)

    def _trunk_move(self, lean: float, crouch: float) -> FloatArray:
        """The hips joint's move (body frame) for a trunk bend ``lean`` and knee crouch
        ``crouch``: :func:`~handhold.human.body.trunk_bend`'s, lowered by the crouch."""
        _, _, (x, y, z) = trunk_bend_one(lean, self.body.stature_m)
        return np.array([x, y - crouch, z])

    def _hips_for(self, lean: float, crouch: float) -> FloatArray:
        """:attr:`hips_offset` with the trunk bent ``lean`` and the knees crouched
        ``crouch`` instead of as now (the walk's bob and sway kept)."""
        out: FloatArray = (
            self.hips_offset
            - self._trunk_move(self.lean, self.crouch)
            + self._trunk_move(lean, crouch)
        )
        return out

    def _bend_trunk(self, lean: float) -> None:
        """Set the pelvis's and the spine's rotations for a trunk bend ``lean``."""
        pelvis, spine, _ = trunk_bend_one(lean, self.body.stature_m)
        self.rotations[_HIPS] = _rot_x(pelvis)
        self.rotations[_SPINE] = _rot_x(spine)

    def _near_full_reach(self, side: str, goal: FloatArray, t: float) -> None:
        """A held target drifting towards the arm's full reach: bend and crouch for it
        (checked at most every POSTURE_CHECK_S)."""
        from handhold.human.stepper import posture_for

        arm = self.arms[side]
        if t - arm.posture_checked_s < POSTURE_CHECK_S:
            return
        arm.posture_checked_s = t
        turns = None
        if arm.grip is not None:
            # The hand may roll about the tube it holds: a posture that meets the target
            # at one of those rolls will do.
            lo, hi = arm.grip.roll_range_rad
            turns = arm.grip.turns(np.linspace(lo, hi, 5))
        found = posture_for(self, side, goal, exact_orientation=False, turns=turns)
        if found is not None:
            arm.need = found
            needs = [a.need for a in self.arms.values() if a.mode == "hold"]
            self.lean_target = max(n[0] for n in needs)
            self.crouch_target = max(n[1] for n in needs)

    def _still_approaching(self, side: str, t: float) -> bool:
        """The arm is on its way, holding, or the trunk is still bending for it."""
        arm = self.arms[side]
        on_way = arm.mode in ("reach", "hold") and t < arm.start_s + arm.duration_s
        return (
            on_way
            or abs(self.lean - self.lean_target) > 1e-9
            or abs(self.crouch - self.crouch_target) > 1e-9
        )

    def _arm_target(self, side: str, t: float) -> FloatArray | None:
        """The frame the ``side`` hand holds or reaches for now (:meth:`_held_frame`, with
        the roll of the last step), None at rest. A held target that jumped (a rim held
        hand over hand, one window back) starts the re-grip: the hand lets go and takes
        hold there with a quick reach."""
        arm = self.arms[side]
        if arm.mode == "rest" or arm.target is None:
            return None
        target = arm.target(t)
        goal = self._turned(side, target)
        if (
            arm.mode == "hold"
            and arm.last_frame is not None
            and float(np.linalg.norm(goal[:3, 3] - arm.last_frame[:3, 3])) > REGRIP_JUMP_M
        ):
            arm.mode, arm.start_frame, arm.handle = "reach", arm.last_frame.copy(), None
            arm.regrip = True
            arm.start_s, arm.duration_s = t - self.sim.clock.step_s, REGRIP_S
        return target

    def _follows_roll(self, side: str) -> bool:
        """Whether the ``side`` hand chooses its roll about the tube it holds this step
        (holding, or re-gripping, a target on a grasp region: the stepper's
        :func:`~handhold.human.stepper.follow_rolls`)."""
        arm = self.arms[side]
        return (
            arm.grip is not None and arm.target is not None and (arm.mode == "hold" or arm.regrip)
        )

    def _roll_tries(self, side: str) -> FloatArray:
        """The rolls the ``side`` hand may take this step: :data:`FOLLOW_ROLL_TRIES` x
        :data:`FOLLOW_ROLL_RATE_RAD_S` x step from the current one, within the grip's
        range (sorted, no repeats)."""
        arm = self.arms[side]
        assert arm.grip is not None
        lo, hi = arm.grip.roll_range_rad
        turn = FOLLOW_ROLL_RATE_RAD_S * self.sim.clock.step_s
        return np.unique(np.clip(arm.roll_rad + turn * _ROLL_TRIES, lo, hi))

    def _approach_u(self, side: str, t: float) -> float | None:
        """How far (0..1, minimum-jerk) the ``side`` hand is along its approach to its
        target this step; None once it is there (or holds it). On its way the hand's goal
        is the straight line from where it started (:attr:`_Arm.start_frame`) rising
        :attr:`_Arm.arc_m` over it, its orientation slerped
        (:func:`~handhold.human.stepper.approach_frames`)."""
        arm = self.arms[side]
        if arm.mode != "reach" or arm.start_frame is None:
            return None
        u = _min_jerk((t - arm.start_s) / max(arm.duration_s, 1e-9))
        return None if u >= 1.0 else u

    def _turned(self, side: str, target: FloatArray) -> FloatArray:
        """The target frame ``target`` (4, 4) turned about the tube the ``side`` hand grips
        by its roll."""
        arm = self.arms[side]
        if arm.grip is None or arm.roll_rad == 0.0:
            return target
        turn = arm.turn
        if turn is None or turn[0] is not arm.grip or turn[1] != arm.roll_rad:
            turn = arm.turn = (arm.grip, arm.roll_rad, arm.grip.turns(np.array([arm.roll_rad]))[0])
        out: FloatArray = target @ turn[2]
        return out

    def _held_frame(self, side: str, t: float) -> FloatArray:
        """The (4, 4) world frame the ``side`` hand holds at time ``t``: its target, turned
        about the tube it grips by the roll chosen as it follows
        (:func:`~handhold.human.stepper.follow_rolls`)."""
        arm = self.arms[side]
        assert arm.target is not None
        return self._turned(side, arm.target(t))

    def _after_arms(self, t: float, reached: dict[str, FloatArray], errors: dict[str, str]) -> None:
        for side in _SIDES:
            arm = self.arms[side]
            if side in errors and arm.handle is not None:
                reason = errors[side]
                self._fail(arm.handle, reason)
                arm.mode, arm.target, arm.handle = "rest", None, None
                continue
            if side in reached:
                arm.last_frame = reached[side]
            if arm.mode == "reach" and t >= arm.start_s + arm.duration_s and arm.target is not None:
                goal = self._held_frame(side, t)
                got = reached.get(side)
                if got is None:
                    continue
                dp = float(np.linalg.norm(got[:3, 3] - goal[:3, 3]))
                da = _angle_between(got[:3, :3], goal[:3, :3])
                if dp <= REACH_TOLERANCE_M and da <= REACH_TOLERANCE_RAD:
                    arm.mode, arm.regrip = "hold", False
                    self.sim.events.emit(ReachReached(t, self.name, side))
                    if arm.handle is not None and not arm.handle._keep_running:
                        self._done(arm.handle)
                        if arm.handle._on_done is not None:
                            arm.handle._on_done(t)
                    if arm.after is not None:
                        after, arm.after = arm.after, None
                        after(t)
                elif (
                    self._still_approaching(side, t) or t < arm.start_s + arm.duration_s + SETTLE_S
                ):
                    pass  # the trunk is still bending, or the wrist settling: wait
                elif arm.handle is not None:
                    self._fail(
                        arm.handle,
                        f"the {side} hand stopped {dp * 1000:.1f} mm and {math.degrees(da):.1f}"
                        " deg from its target (beyond the wrist's or shoulder's limits)",
                    )
                    arm.mode = "hold"
            if arm.closing is not None:
                a, b, t0, handle = arm.closing
                u = _min_jerk((t - t0) / CLOSE_S)
                arm.posture = Posture(angles=a.angles + (b.angles - a.angles) * u)
                if u >= 1.0:
                    arm.closing = None
                    obj = arm.holding[0] if arm.holding else ""
                    self.sim.events.emit(GraspClosed(t, self.name, side, obj))
                    handle._keep_running = False
                    self._done(handle)
                    if handle._on_done is not None:
                        handle._on_done(t)
            if arm.carried is not None and arm.object_in_hand is not None and side in reached:
                self.sim.scene_set_world(arm.carried, reached[side] @ arm.object_in_hand)
