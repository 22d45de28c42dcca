"""A virtual human's body: segment lengths from stature, a VRM-named skeleton, joint limits.

:meth:`Human.from_anthropometry` sizes a whole body from its stature (and its hands from
hand length and breadth, with the existing :class:`~handhold.hand.HandModel`);
:meth:`Human.preset` gives the four ANSUR II percentile bodies that match the hand presets
(``p5-female``, ``p50-female``, ``p50-male``, ``p95-male``).

Body frame
----------
The human's own frame (its scene node): origin on the floor midway between the feet, +y up,
**+z forward** (the way the person faces; glTF's front), so **+x is the person's left**.
The rest pose is the VRM T-pose: standing straight, arms out along +-x, palms down, fingers
straight. Every body joint's rest frame is aligned with the body frame, so a joint's pose
rotation is expressed in axes that at rest are the body's (x left, y up, z forward); the
two hand joints additionally carry the :class:`~handhold.hand.HandModel` hand frame
(+x distal, +y radial, +z dorsal) as their rest rotation (:data:`HAND_FRAME_IN_BONE`), and
the finger joints are the hand model's segments.

World matrix of joint ``j`` (``parent`` = its parent's world matrix)::

    world[j] = world[parent] @ T(offset[j]) @ R(pose[j]) @ R(rest[j])

Segment lengths (:data:`DRILLIS_CONTINI`)
-----------------------------------------
Fractions of stature H after Drillis, Contini & Bluestein (1964), *Body segment
parameters*, Artificial Limbs 8(1):44-66, as reproduced in D. A. Winter, *Biomechanics and
Motor Control of Human Movement* (4th ed., 2009), Fig. 4.1: shoulder height 0.818 H, hip
(greater trochanter) 0.530 H, knee 0.285 H, ankle 0.039 H, upper arm 0.186 H, forearm
0.146 H, shoulder width 0.259 H, hip width 0.191 H, foot length 0.152 H, foot width
0.055 H, eye height 0.936 H, chin 0.870 H. Where the table is silent (the spine joints'
heights, the hip joint centres' spacing, the eye spacing) the choices are ours and are
named in :data:`DRILLIS_CONTINI` as such.

Joint limits (:data:`JOINT_LIMITS_DEG`)
--------------------------------------
Normal active ranges of motion of the American Academy of Orthopaedic Surgeons, *Joint
Motion: Method of Measuring and Recording* (AAOS, 1965; the same values are tabulated in
Greene & Heckman, *The Clinical Measurement of Joint Motion*, AAOS 1994): shoulder flexion
180, extension 60, abduction 180, horizontal extension 45, internal rotation 70, external
rotation 90; elbow flexion 150; forearm pronation 80, supination 80; wrist flexion 80,
extension 70, radial deviation 20, ulnar deviation 30; hip flexion 120, extension 30,
abduction 45, adduction 30, internal and external rotation 45; knee flexion 135; ankle
dorsiflexion 20, plantar flexion 50, inversion 35, eversion 15; cervical spine flexion 45,
extension 45, lateral bending 45, rotation 60; thoracolumbar flexion 80, extension 25,
lateral bending 35, rotation 45; great toe extension 70, flexion 45. A spine range is split
evenly over the spine joints (three thoracolumbar, two cervical). The eyes' range
(+-35 degrees yaw, +-25 pitch) is ours, inside the human oculomotor range of about +-50
degrees (Guitton & Volle 1987, J. Neurophysiol. 58:427-459), where gaze shifts stay
comfortable without the head.

How a rotation becomes anatomical angles is :func:`joint_angles` (documented there); the
fingers keep the hand model's limits (:meth:`~handhold.hand.Posture.within_limits`).

Statures (:data:`ANSUR_II_STATURE_M`)
-------------------------------------
ANSUR II (2012) stature percentiles, Gordon et al. (2014), *2012 Anthropometric Survey of
U.S. Army Personnel*, NATICK/TR-15/007, summary statistics table for stature, rounded to the
centimetre: female P5 152.5 cm, P50 162.9 cm; male P50 175.6 cm, P95 186.9 cm.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

from handhold._typing import FloatArray
from handhold.hand import PRESETS as HAND_PRESETS
from handhold.hand import HandModel, Posture, segment_frames
from handhold.hand_mesh import bone_names as hand_bone_names

__all__ = [
    "ANSUR_II_STATURE_M",
    "BODY_JOINTS",
    "DRILLIS_CONTINI",
    "HAND_FRAME_IN_BONE",
    "JOINT_LIMITS_DEG",
    "PRESETS",
    "Human",
    "Pose",
    "joint_angles",
    "limit_violations",
    "trunk_bend",
    "trunk_bend_one",
]

Side = Literal["left", "right"]

ANSUR_II_STATURE_M: Final[Mapping[str, float]] = MappingProxyType(
    {"p5-female": 1.525, "p50-female": 1.629, "p50-male": 1.756, "p95-male": 1.869}
)
"""Preset name -> stature (m); see the module docstring for the source."""

PRESETS: Final = tuple(ANSUR_II_STATURE_M)
"""The body presets, the same names as the hand presets."""

STATURE_RANGE_M: Final = (1.0, 2.5)
"""Accepted statures (m): far beyond the ANSUR II P5 female..P95 male range."""

DRILLIS_CONTINI: Final[Mapping[str, float]] = MappingProxyType(
    {
        # Winter Fig. 4.1 (Drillis & Contini):
        "shoulder_height": 0.818,
        "hip_height": 0.530,
        "knee_height": 0.285,
        "ankle_height": 0.039,
        "upper_arm": 0.186,
        "forearm": 0.146,
        "shoulder_width": 0.259,
        "hip_width": 0.191,
        "foot_length": 0.152,
        "foot_width": 0.055,
        "eye_height": 0.936,
        "chin_height": 0.870,
        # Ours (the table is silent):
        "pelvis_height": 0.550,  # hips joint (pelvis centre) just above the hip joints
        "hip_joint_spacing": 0.100,  # between the hip joint centres (~0.52 x hip width)
        "spine_height": 0.610,  # lumbar joint
        "chest_height": 0.680,  # thoracolumbar joint
        "upper_chest_height": 0.750,  # mid-thoracic joint
        "neck_height": 0.840,  # C7, the neck's base
        "head_joint_height": 0.890,  # atlanto-occipital joint, near chin level
        "shoulder_joint_spacing": 0.210,  # glenohumeral centres, inside the acromia
        "clavicle_root_offset": 0.020,  # sternoclavicular joint beside the midline
        "eye_spacing": 0.036,  # interpupillary distance (63 mm at 1.75 m)
        "eye_forward": 0.045,  # eyes in front of the head joint
        "heel_back": 0.040,  # heel behind the ankle (foot length 0.152 H in all)
        "ball_forward": 0.080,  # ball of the foot (toe joint) in front of the ankle
        "ball_height": 0.015,
    }
)
"""Segment proportions as fractions of stature (module docstring: sources)."""

# Anatomical angle names and ranges in degrees, (low, high); module docstring: sources.
# Which rotation component each name is, and its sign, is joint_angles().
_SPINE = {"flexion": (-25 / 3, 80 / 3), "lateral": (-35 / 3, 35 / 3), "twist": (-15.0, 15.0)}
_CERVICAL = {"flexion": (-22.5, 22.5), "lateral": (-22.5, 22.5), "twist": (-30.0, 30.0)}
JOINT_LIMITS_DEG: Final[Mapping[str, Mapping[str, tuple[float, float]]]] = MappingProxyType(
    {
        "spine": _SPINE,
        "chest": _SPINE,
        "upperChest": _SPINE,
        "neck": _CERVICAL,
        "head": _CERVICAL,
        "eye": {"yaw": (-35.0, 35.0), "pitch": (-25.0, 25.0)},
        "shoulder": {"elevation": (-10.0, 30.0), "protraction": (-15.0, 15.0)},
        # The arm's swing: the forbidden cones (into the chest; straight back) are
        # _ARM_FORBIDDEN; the twist is the humeral axial rotation (+ internal).
        "upperArm": {"twist": (-90.0, 70.0)},
        "lowerArm": {"flexion": (0.0, 150.0)},
        "hand": {"pronation": (-80.0, 80.0), "flexion": (-70.0, 80.0), "deviation": (-30.0, 20.0)},
        "upperLeg": {"flexion": (-30.0, 120.0), "abduction": (-30.0, 45.0), "twist": (-45.0, 45.0)},
        "lowerLeg": {"flexion": (0.0, 135.0)},
        "foot": {
            "dorsiflexion": (-50.0, 20.0),
            "inversion": (-15.0, 35.0),
            "abduction": (-10.0, 10.0),
        },
        "toes": {"extension": (-45.0, 70.0)},
    }
)
"""Joint kind -> anatomical angle -> (low, high) degrees (signs: :func:`joint_angles`)."""

_ARM_FORBIDDEN: Final = (
    # (axis in the canonical left shoulder frame, half-angle deg): the upper arm may not
    # point into the chest (horizontal adduction is at most 135 deg from the side) nor
    # straight back (horizontal extension at most 45 deg, extension at most 60 deg).
    ((-1.0, 0.0, 0.0), 40.0),
    ((0.0, 0.287, -0.958), 45.0),
)

_ONE_DOF_TOLERANCE_DEG: Final = 0.5
"""A joint with fewer than three degrees of freedom (elbow, knee, toe: one; eye,
clavicle: two) may turn about its missing axes by at most this (numerical noise)."""

_MIRROR: Final = np.diag([-1.0, 1.0, 1.0])

HAND_FRAME_IN_BONE: Final[Mapping[str, FloatArray]] = MappingProxyType(
    {
        # Columns: the hand frame's +x distal, +y radial, +z dorsal in the bone's axes at
        # the T-pose (palms down): the left hand points +x with its thumb forward (-y of
        # the mirrored hand), the right hand points -x with its thumb forward.
        "left": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
        "right": np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]),
    }
)
"""(3, 3) rest rotation of each hand joint: the hand model's frame in the bone's axes."""


def _body_joint_table() -> tuple[tuple[str, str | None, str], ...]:
    """(VRM name, parent, kind) of every body joint, parents first."""
    rows: list[tuple[str, str | None, str]] = [
        ("hips", None, "hips"),
        ("spine", "hips", "spine"),
        ("chest", "spine", "chest"),
        ("upperChest", "chest", "upperChest"),
        ("neck", "upperChest", "neck"),
        ("head", "neck", "head"),
        ("leftEye", "head", "eye"),
        ("rightEye", "head", "eye"),
    ]
    for s in ("left", "right"):
        rows += [
            (f"{s}Shoulder", "upperChest", "shoulder"),
            (f"{s}UpperArm", f"{s}Shoulder", "upperArm"),
            (f"{s}LowerArm", f"{s}UpperArm", "lowerArm"),
            (f"{s}Hand", f"{s}LowerArm", "hand"),
        ]
    for s in ("left", "right"):
        rows += [
            (f"{s}UpperLeg", "hips", "upperLeg"),
            (f"{s}LowerLeg", f"{s}UpperLeg", "lowerLeg"),
            (f"{s}Foot", f"{s}LowerLeg", "foot"),
            (f"{s}Toes", f"{s}Foot", "toes"),
        ]
    return tuple(rows)


_TABLE: Final = _body_joint_table()
BODY_JOINTS: Final[tuple[str, ...]] = tuple(r[0] for r in _TABLE)
"""The body joints' VRM 1.0 humanoid names, parents before children (fingers: see
:attr:`Human.joint_names`)."""
BODY_PARENTS: Final[tuple[int, ...]] = tuple(
    -1 if r[1] is None else BODY_JOINTS.index(r[1]) for r in _TABLE
)
JOINT_KIND: Final[Mapping[str, str]] = MappingProxyType({r[0]: r[2] for r in _TABLE})


def _check_stature(value: object) -> float:
    try:
        h = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"stature_m must be a number of metres, got {value!r}") from None
    lo, hi = STATURE_RANGE_M
    if not (math.isfinite(h) and lo <= h <= hi):
        raise ValueError(f"stature_m must be within [{lo}, {hi}] m, got {value!r}")
    return h


def _offsets(h: float) -> FloatArray:
    """(J, 3) rest offset of every body joint from its parent, metres (body frame axes)."""
    r = {k: v * h for k, v in DRILLIS_CONTINI.items()}
    pos: dict[str, tuple[float, float, float]] = {
        "hips": (0.0, r["pelvis_height"], 0.0),
        "spine": (0.0, r["spine_height"], 0.0),
        "chest": (0.0, r["chest_height"], 0.0),
        "upperChest": (0.0, r["upper_chest_height"], 0.0),
        "neck": (0.0, r["neck_height"], 0.0),
        "head": (0.0, r["head_joint_height"], 0.0),
    }
    eye_y = r["eye_height"]
    pos["leftEye"] = (r["eye_spacing"] / 2, eye_y, r["eye_forward"])
    pos["rightEye"] = (-r["eye_spacing"] / 2, eye_y, r["eye_forward"])
    shoulder_y = r["shoulder_height"] - 0.015 * h  # the joint centre below the acromion
    for sign, s in ((1.0, "left"), (-1.0, "right")):
        x_gh = sign * r["shoulder_joint_spacing"] / 2
        pos[f"{s}Shoulder"] = (sign * r["clavicle_root_offset"], shoulder_y, 0.0)
        pos[f"{s}UpperArm"] = (x_gh, shoulder_y, 0.0)
        pos[f"{s}LowerArm"] = (x_gh + sign * r["upper_arm"], shoulder_y, 0.0)
        pos[f"{s}Hand"] = (x_gh + sign * (r["upper_arm"] + r["forearm"]), shoulder_y, 0.0)
        x_hip = sign * r["hip_joint_spacing"] / 2
        pos[f"{s}UpperLeg"] = (x_hip, r["hip_height"], 0.0)
        pos[f"{s}LowerLeg"] = (x_hip, r["knee_height"], 0.0)
        pos[f"{s}Foot"] = (x_hip, r["ankle_height"], 0.0)
        pos[f"{s}Toes"] = (x_hip, r["ball_height"], r["ball_forward"])
    world = np.array([pos[n] for n in BODY_JOINTS])
    out = world.copy()
    for j, p in enumerate(BODY_PARENTS):
        if p >= 0:
            out[j] = world[j] - world[p]
    return out


@dataclass(frozen=True, eq=False)
class Pose:
    """A body pose: the hips' place and every joint's rotation, plus the finger postures.

    Attributes
    ----------
    hips_position : (3,) float64
        The hips joint in the human's frame (rest: ``(0, 0.55 H, 0)``).
    rotations : (J, 3, 3) float64
        Each body joint's pose rotation (``R(pose[j])`` of the module docstring), in
        :data:`BODY_JOINTS` order; the hips' is the pelvis orientation in the human frame.
    left, right : Posture
        The finger postures of the hands.
    """

    hips_position: FloatArray
    rotations: FloatArray
    left: Posture = field(default_factory=Posture.open)
    right: Posture = field(default_factory=Posture.open)


@dataclass(frozen=True, eq=False)
class Human:
    """A whole body sized from its stature, with its two hands.

    Parameters
    ----------
    stature_m
        Standing height (m), within :data:`STATURE_RANGE_M`.
    hand_length_m, hand_breadth_m
        The hands' size (m); :class:`~handhold.hand.HandModel` checks them.
    name
        A label (the preset's name, or ``"custom"``).

    Raises
    ------
    ValueError
        If a size is not a finite number in its plausible range.

    Examples
    --------
    >>> body = Human.preset("p50-male")
    >>> round(body.upper_arm_m, 3), round(body.forearm_m, 3), body.left_hand.side
    (0.327, 0.256, 'left')
    >>> body.joint_names[:4]
    ('hips', 'spine', 'chest', 'upperChest')
    """

    stature_m: float
    hand_length_m: float
    hand_breadth_m: float
    name: str = "custom"
    left_hand: HandModel = field(init=False)
    right_hand: HandModel = field(init=False)
    offsets: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "stature_m", _check_stature(self.stature_m))
        right = HandModel(hand_length_m=self.hand_length_m, hand_breadth_m=self.hand_breadth_m)
        left = HandModel(
            hand_length_m=self.hand_length_m, hand_breadth_m=self.hand_breadth_m, side="left"
        )
        object.__setattr__(self, "right_hand", right)
        object.__setattr__(self, "left_hand", left)
        offsets = _offsets(self.stature_m)
        offsets.setflags(write=False)
        object.__setattr__(self, "offsets", offsets)

    @classmethod
    def from_anthropometry(
        cls,
        *,
        stature_m: float,
        hand_length_m: float | None = None,
        hand_breadth_m: float | None = None,
        name: str = "custom",
    ) -> Human:
        """The body of the given stature; hands default to the Drillis-Contini hand
        length 0.108 H and the ANSUR II breadth/length ratio 0.445 (mean of both sexes).

        Examples
        --------
        >>> round(Human.from_anthropometry(stature_m=1.8).hand_length_m, 4)
        0.1944
        """
        h = _check_stature(stature_m)
        hl = 0.108 * h if hand_length_m is None else hand_length_m
        hb = 0.445 * hl if hand_breadth_m is None else hand_breadth_m
        return cls(stature_m=h, hand_length_m=hl, hand_breadth_m=hb, name=name)

    @classmethod
    def preset(cls, name: str) -> Human:
        """An ANSUR II percentile body with the matching hand preset.

        Raises
        ------
        ValueError
            If ``name`` is not one of :data:`PRESETS`.
        """
        if name not in ANSUR_II_STATURE_M:
            choices = ", ".join(repr(p) for p in PRESETS)
            raise ValueError(f"unknown body preset {name!r}; choose one of {choices}")
        hl, hb = HAND_PRESETS[name]
        return cls(
            stature_m=ANSUR_II_STATURE_M[name], hand_length_m=hl, hand_breadth_m=hb, name=name
        )

    # ----------------------------------------------------------------- dimensions

    @property
    def upper_arm_m(self) -> float:
        """Shoulder (glenohumeral) to elbow."""
        return float(np.linalg.norm(self.offsets[BODY_JOINTS.index("leftLowerArm")]))

    @property
    def forearm_m(self) -> float:
        """Elbow to wrist."""
        return float(np.linalg.norm(self.offsets[BODY_JOINTS.index("leftHand")]))

    @property
    def thigh_m(self) -> float:
        """Hip to knee."""
        return float(np.linalg.norm(self.offsets[BODY_JOINTS.index("leftLowerLeg")]))

    @property
    def shank_m(self) -> float:
        """Knee to ankle."""
        return float(np.linalg.norm(self.offsets[BODY_JOINTS.index("leftFoot")]))

    @property
    def stride_m(self) -> float:
        """A comfortable walking stride (two steps): 0.83 x stature, the walking-speed
        literature's stride-to-height ratio at a normal pace (e.g. Grieve & Gear 1966)."""
        return 0.83 * self.stature_m

    @property
    def walk_speed_m_s(self) -> float:
        """A comfortable walking speed: stride x cadence, cadence 0.9 strides/s."""
        return self.stride_m * 0.9

    def hand(self, side: str) -> HandModel:
        """The ``'left'`` or ``'right'`` hand model."""
        if side == "left":
            return self.left_hand
        if side == "right":
            return self.right_hand
        raise ValueError(f"a hand is 'left' or 'right', got {side!r}")

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Every joint: :data:`BODY_JOINTS`, then the left and the right fingers (VRM
        1.0 names, 15 each, thumb to little, proximal to distal)."""
        return (*BODY_JOINTS, *hand_bone_names("left")[1:], *hand_bone_names("right")[1:])

    @property
    def parents(self) -> tuple[int, ...]:
        """Parent index of every joint of :attr:`joint_names` (-1 for the hips)."""
        out = list(BODY_PARENTS)
        for side in ("left", "right"):
            hand = BODY_JOINTS.index(f"{side}Hand")
            base = len(out)
            for b in range(15):
                out.append(hand if b % 3 == 0 else base + b - 1)
        return tuple(out)

    def rest_pose(self) -> Pose:
        """The T-pose: identity rotations, hips at rest height, open hands."""
        return Pose(self.offsets[0].copy(), np.tile(np.eye(3), (len(BODY_JOINTS), 1, 1)))

    def rest_rotations(self) -> FloatArray:
        """(J, 3, 3) rest rotation of every body joint (identity but the hands')."""
        out = np.tile(np.eye(3), (len(BODY_JOINTS), 1, 1))
        for side in ("left", "right"):
            out[BODY_JOINTS.index(f"{side}Hand")] = HAND_FRAME_IN_BONE[side]
        return out

    def body_matrices(self, pose: Pose, root: npt.ArrayLike | None = None) -> FloatArray:
        """(J, 4, 4) world matrix of every body joint (module docstring) for ``pose``;
        ``root`` is the human node's (4, 4) world transform (identity when None)."""
        base = np.eye(4) if root is None else np.asarray(root, dtype=np.float64)
        rest = self.rest_rotations()
        out = np.empty((len(BODY_JOINTS), 4, 4))
        for j, p in enumerate(BODY_PARENTS):
            local = np.eye(4)
            local[:3, :3] = pose.rotations[j] @ rest[j]
            local[:3, 3] = pose.hips_position if p < 0 else self.offsets[j]
            if p < 0:
                out[j] = base @ local
            else:
                parent = out[p].copy()
                parent[:3, :3] = parent[:3, :3] @ rest[p].T  # children hang off the bone axes
                out[j] = parent @ local
        return out

    def joint_matrices(self, pose: Pose, root: npt.ArrayLike | None = None) -> FloatArray:
        """(J + 30, 4, 4) world matrix of every joint of :attr:`joint_names`: the body's,
        then the fingers' (hand model segment frames from the hands' world frames)."""
        body = self.body_matrices(pose, root)
        parts = [body]
        for side, posture in (("left", pose.left), ("right", pose.right)):
            wrist = body[BODY_JOINTS.index(f"{side}Hand")]
            parts.append(segment_frames(self.hand(side), posture, wrist).reshape(15, 4, 4))
        return np.concatenate(parts)


# --------------------------------------------------------------------------------------
# The trunk's forward bend: shared between the hips and the spine
# --------------------------------------------------------------------------------------

HIP_SHARE: Final = (0.4, 0.7)
"""Share of a forward trunk bend the hips take (pelvis pitch, i.e. hip flexion) over its
first :data:`HIP_SHARE_KNEE_RAD` and beyond it; the rest is the spine's (lumbar and
thoracic flexion). The lumbopelvic rhythm of standing forward bending: the lumbar spine
leads early in the bend and the pelvis (the hips) dominates late, the pelvis taking over
half of a deep bend (Vazirian, Van Dillen & Bazrgari 2016, *Lumbopelvic rhythm in the
sagittal plane: a review of the effects of participants and task characteristics*,
Int. Musculoskelet. Med. 38(2):51-58; Esola et al. 1996, Spine 21(1):71-78). The two
shares are ours within that pattern: at a 45 degree bend the hips take 50 %, at the 70
degree deepest 57 % (40 of the 80 degrees of hip flexion the trunk may use, and the
spine's 30 of its 80)."""
HIP_SHARE_KNEE_RAD: Final = math.radians(30.0)
"""Where the hips' share of the bend changes (see :data:`HIP_SHARE`)."""
BALANCE_BACK: Final = 0.07
"""A bent trunk moves the pelvis back by this x stature x sin(bend) (6.1 cm at a 30
degree bend for 1.76 m), so the body's centre of mass stays over the feet: the pelvic
posterior shift of a standing forward bend. Ours: the trunk, head and arms (68 % of the
body's mass, Winter 2009, Table 4.1) have their centre about 0.14 H above the hip
joints, so keeping it exactly over the ankles would take about 0.1 H sin(bend). The
feet give some 0.06 H of support in front of the ankle's normal centre of pressure, so
less than that is needed; the coefficient 0.07 is ours, and the shift is applied from
the first degree of bend (smooth), not only once that margin is used up."""
_STAND_LEG: Final = 0.487
"""The standing hip-to-ankle height (/ stature; the knees just soft, 0.4 % below
straight): a pelvis moved back keeps this leg length, lowering a little."""


def trunk_bend(
    lean_rad: npt.ArrayLike, stature_m: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """How a forward trunk bend of ``lean_rad`` (radians, the trunk's pitch from upright;
    one angle or an array) is made: the pelvis pitch (hip flexion), the pitch of each of
    the three spine joints (``spine``, ``chest``, ``upperChest``: the spine's share split
    evenly), and the hips joint's move (3,) in the body frame (back by
    :data:`BALANCE_BACK`, down by what keeps the legs' standing length).

    Examples
    --------
    >>> pelvis, spine, move = trunk_bend(math.radians(45.0), 1.75)
    >>> round(math.degrees(float(pelvis)), 1), round(math.degrees(3 * float(spine)), 1)
    (22.5, 22.5)
    >>> [round(float(v), 3) for v in move]
    [0.0, -0.004, -0.087]
    """
    a = np.asarray(lean_rad, dtype=np.float64)
    early, late = HIP_SHARE
    pelvis = early * np.minimum(a, HIP_SHARE_KNEE_RAD) + late * np.maximum(
        a - HIP_SHARE_KNEE_RAD, 0.0
    )
    spine = (a - pelvis) / 3.0
    back = BALANCE_BACK * stature_m * np.sin(np.maximum(a, 0.0))
    leg = _STAND_LEG * stature_m
    down = leg - np.sqrt(np.maximum(leg * leg - back * back, 0.0))
    move = np.stack([np.zeros_like(a), -down, -back], axis=-1)
    return pelvis, spine, move


def trunk_bend_one(
    lean_rad: float, stature_m: float
) -> tuple[float, float, tuple[float, float, float]]:
    """:func:`trunk_bend` of one angle, in plain floats (a simulation step's)."""
    early, late = HIP_SHARE
    k = HIP_SHARE_KNEE_RAD
    pelvis = early * min(lean_rad, k) + late * max(lean_rad - k, 0.0)
    back = BALANCE_BACK * stature_m * math.sin(max(lean_rad, 0.0))
    leg = _STAND_LEG * stature_m
    down = leg - math.sqrt(max(leg * leg - back * back, 0.0))
    return pelvis, (lean_rad - pelvis) / 3.0, (0.0, -down, -back)


# --------------------------------------------------------------------------------------
# Anatomical angles and limits
# --------------------------------------------------------------------------------------


def _euler_xzy(r: FloatArray) -> tuple[float, float, float]:
    """Intrinsic x, then z, then y angles: ``r = Rx(a) @ Rz(b) @ Ry(c)``."""
    from scipy.spatial.transform import Rotation

    a, b, c = Rotation.from_matrix(r).as_euler("XZY")
    return float(a), float(b), float(c)


def _humeral_twist(r: FloatArray) -> float:
    """Twist about the hanging arm's axis (-y) of ``r @ Rz(pi/2)``, after its swing: the
    axial rotation from the anatomical zero (arm at the side, palm to the thigh)."""
    from scipy.spatial.transform import Rotation

    hang = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # Rz(pi/2)
    _x, y, _z, w = Rotation.from_matrix(r @ hang).as_quat()
    if w < 0:
        y, w = -y, -w
    t = 2.0 * math.atan2(-y, w)
    return (t + math.pi) % (2 * math.pi) - math.pi


def joint_angles(name: str, rotation: npt.ArrayLike) -> dict[str, float]:
    """The anatomical angles (radians) of body joint ``name``'s pose rotation.

    A right-side joint is first mirrored into the left side's axes (``M R M`` with
    ``M = diag(-1, 1, 1)``) so both sides share the signs below. Angles, in the body
    axes (x left, y up, z forward), of ``R = Rx(a) Rz(b) Ry(c)`` (intrinsic):

    - spine, chest, upperChest, neck, head: flexion ``a`` (forward bend), lateral ``-b``
      (bend to the right is +), twist ``c``.
    - eye: pitch ``a`` (down +), yaw ``c`` (left +).
    - shoulder (clavicle): elevation ``b``, protraction ``-c`` (forward +).
    - upperArm: the direction ``R x`` must stay out of the two forbidden cones (into the
      chest, straight back), reported as ``cone_margin`` (radians to the nearest cone's
      edge, >= 0 when allowed); ``twist`` is the humeral axial rotation, internal +:
      the twist about the hanging arm's axis (-y) of ``R Rz(pi/2)`` after its swing, so
      zero is the anatomical position's (arm at the side, palm to the thigh) carried
      along the shortest swing.
    - lowerArm, hand: the forearm's zero is the T-pose palm down, which the swing down
      to the side turns palm-to-thigh: the anatomical neutral of pronation.
    - lowerArm: flexion ``-c`` (the hinge), plus ``off_axis`` (hinge error).
    - hand: pronation ``a``, flexion ``-b``, deviation ``-c`` (radial +).
    - upperLeg: flexion ``-a``, abduction ``b``, twist ``c``.
    - lowerLeg: flexion ``a``; foot: dorsiflexion ``-a``, inversion ``b``; toes:
      extension ``-a``. The foot's ``abduction`` ``c`` (the forefoot's turn in or out
      at the transverse tarsal joint, +-10 degrees: ours, AAOS lists none) takes the
      small twist a lifted heel leaves on turning steps.

    Examples
    --------
    >>> from scipy.spatial.transform import Rotation
    >>> r = Rotation.from_euler("y", -0.5).as_matrix()
    >>> round(joint_angles("leftLowerArm", r)["flexion"], 6)
    0.5
    """
    r = np.asarray(rotation, dtype=np.float64)
    kind = JOINT_KIND[name]
    if name.startswith("right"):
        r = _MIRROR @ r @ _MIRROR
    if kind == "upperArm":
        d = r @ np.array([1.0, 0.0, 0.0])
        twist = _humeral_twist(r)
        margin = min(
            math.acos(float(np.clip(np.dot(d, np.asarray(ax) / np.linalg.norm(ax)), -1, 1)))
            - math.radians(half)
            for ax, half in _ARM_FORBIDDEN
        )
        return {"twist": twist, "cone_margin": margin}
    if kind == "hips":
        return {}
    a, b, c = _euler_xzy(r)
    if kind in ("spine", "chest", "upperChest", "neck", "head"):
        return {"flexion": a, "lateral": -b, "twist": c}
    if kind == "eye":
        return {"pitch": a, "yaw": c, "off_axis": abs(b)}
    if kind == "shoulder":
        return {"elevation": b, "protraction": -c, "off_axis": abs(a)}
    if kind == "lowerArm":
        return {"flexion": -c, "off_axis": math.hypot(a, b)}
    if kind == "hand":
        return {"pronation": a, "flexion": -b, "deviation": -c}
    if kind == "upperLeg":
        return {"flexion": -a, "abduction": b, "twist": c}
    if kind == "lowerLeg":
        return {"flexion": a, "off_axis": math.hypot(b, c)}
    if kind == "foot":
        return {"dorsiflexion": -a, "inversion": b, "abduction": c}
    return {"extension": -a, "off_axis": math.hypot(b, c)}  # toes


def limit_violations(pose: Pose, *, tolerance_deg: float = 0.01) -> list[str]:
    """Every joint angle of ``pose`` outside :data:`JOINT_LIMITS_DEG` (body and fingers),
    as ``'<joint>.<angle> = <value> deg outside [lo, hi]'``; empty when all hold."""
    out: list[str] = []
    tol = math.radians(tolerance_deg)
    for j, name in enumerate(BODY_JOINTS):
        kind = JOINT_KIND[name]
        angles = joint_angles(name, pose.rotations[j])
        limits = JOINT_LIMITS_DEG.get(kind, {})
        for k, v in angles.items():
            if k == "cone_margin":
                if v < -tol:
                    out.append(
                        f"{name}.direction is {math.degrees(-v):.2f} deg inside a forbidden cone"
                    )
            elif k == "off_axis":
                if v > math.radians(_ONE_DOF_TOLERANCE_DEG):
                    out.append(f"{name}.off_axis = {math.degrees(v):.2f} deg (a hinge)")
            else:
                lo, hi = limits[k]
                if not math.radians(lo) - tol <= v <= math.radians(hi) + tol:
                    out.append(f"{name}.{k} = {math.degrees(v):.2f} deg outside [{lo}, {hi}]")
    for side, posture in (("left", pose.left), ("right", pose.right)):
        out += [f"{side} hand: {v}" for v in posture.violations(HandModel.preset("p50-male"))]
    return out
