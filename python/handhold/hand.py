"""Kinematic capsule model of a human hand: anthropometry, joint limits, postures and a
numpy reference forward kinematics.

Every length is in metres and every angle in radians. The arrays returned by
:meth:`HandModel.to_arrays` are the exact input of the Rust grasp search, which implements
the forward kinematics below; :func:`forward_kinematics` is the reference it is tested
against. Section numbers (§2.1 ...) refer to the research notes
``shared/reference/capsules-and-hands.md``.

Hand frame
----------
The frame of a RIGHT hand: origin at the wrist joint centre (the centre of the wrist
crease); **+x distal** (towards the middle fingertip of the flat hand), **+y radial**
(towards the thumb side), **+z dorsal** (out of the back of the hand). The palm faces -z.
The frame is right-handed.

Digits, joints and array order
------------------------------
Digit order everywhere is ``thumb, index, middle, ring, little`` (index 0..4). Each digit
has four angles ``(abd, flex1, flex2, flex3)`` and three segments:

========  ==========================================  ===================================
digit     angles (``<digit>.<joint>``)                segments (``<digit>.<segment>``)
========  ==========================================  ===================================
thumb     ``cmc_abd, cmc_flex, mcp_flex, ip_flex``     ``metacarpal, proximal, distal``
fingers   ``mcp_abd, mcp_flex, pip_flex, dip_flex``    ``proximal, middle, distal``
========  ==========================================  ===================================

Forward kinematics (exact definition)
-------------------------------------
With ``Ry(t) = [[cos t, 0, sin t], [0, 1, 0], [-sin t, 0, cos t]]`` (a positive flexion
turns local +x towards local -z, i.e. towards the palm) and
``Rz(t) = [[cos t, -sin t, 0], [sin t, cos t, 0], [0, 0, 1]]``, digit ``d`` with base
origin ``o = origins[d]`` (3,), base rotation ``B = rotations[d]`` (3, 3) whose COLUMNS
are the digit's base axes expressed in the hand frame, segment lengths
``L1, L2, L3 = lengths[d]``, radii ``r1, r2, r3 = radii[d]`` and angles
``a, f1, f2, f3`` is::

    R1 = B @ Rz(a) @ Ry(f1);   p0 = o;   p1 = p0 + R1 @ (L1, 0, 0)
    R2 = R1 @ Ry(f2);                    p2 = p1 + R2 @ (L2, 0, 0)
    R3 = R2 @ Ry(f3);                    p3 = p2 + R3 @ (L3, 0, 0)
    capsules: (p0, p1, r1), (p1, p2, r2), (p2, p3, r3)

i.e. the abduction and the first flexion share the base joint; each capsule runs from its
start joint centre to its end point. The palm is a fixed set of capsules
``palm_segments[k] = (q0, q1)``, radius ``palm_radii[k]``, in the same hand frame.

Then, in this order, for every capsule end point ``p`` (palm and digits):

1. **Mirror** (left hands only, ``mirror`` true): ``p <- (p_x, -p_y, p_z)``. The left
   hand is the reflection of the right hand in the x-z plane, so its thumb lies on -y;
   the frame stays right-handed, +x is still distal, +z still dorsal (the palm still faces
   -z). Lengths and radii are unchanged. Because the reflection is applied to points,
   positive abduction still moves a digit radially (towards the thumb, now -y) and
   positive flexion still moves it towards the palm. All model arrays (``origins``,
   ``rotations``, ``palm_segments``...) are stored in the right-hand (unmirrored) form.
2. **Wrist transform**: ``p_world = T[:3, :3] @ p + T[:3, 3]`` with ``T`` the 4 x 4 rigid
   wrist pose (identity by default).

:func:`forward_kinematics` lists the capsules in this order: palm ``palm.0`` ...
``palm.{P-1}``, then ``thumb.metacarpal, thumb.proximal, thumb.distal, index.proximal,
index.middle, index.distal, ..., little.distal``.

Geometry and its sources
------------------------
* **Lengths** (§2.1, Buchholz et al. 1992; coefficient x hand length HL). Fingers use the
  Buchholz proximal / middle / distal phalanx columns (index 0.245 / 0.143 / 0.097 ...),
  **not** the An et al. (1979)-derived proximal phalanges (0.265 / 0.277 / 0.259 / 0.206)
  that circulate under the Buchholz name. The thumb uses the Buchholz thumb row's
  metacarpal / proximal / distal columns (0.251 / 0.196 / 0.158); its 0.118 CMC segment is
  not a moving segment here (it lies between the wrist and the CMC centre, whose location
  already accounts for it).
* **Joint centres** (§2.1, Buchholz joint-centre locations from the wrist crease): the
  finger base origins are the MCP centres and the thumb base origin the thumb CMC centre,
  at ``x = axial x HL`` and ``y = radio-ulnar x HB`` (hand breadth), ``z = 0``. The notes
  list the axial coordinate with a minus sign (the source axis points proximally); it is
  negated here so that +x is distal.
* **Radii** (§2.3, Sancho-Bru thickness ratios, each the mean of its two end values):
  radius = ratio x HB / 2. Finger metacarpals (the palm) are 1.2 x their proximal phalanx
  (Sancho-Bru). The thumb "metacarpal" capsule uses Sancho-Bru's thumb metacarpal ratio
  0.438, which makes it a thick capsule that stands in for the thenar eminence.
* **Palm**: one capsule per finger metacarpal, from the finger's CMC centre (axial 0.073 HL,
  the Buchholz CMC offset of §2.1, and the radio-ulnar CMC offsets of the Sancho-Bru model,
  ``SetCS()`` of the ``SanchoHandKinematicModel.h`` the notes cite: index +0.126, middle 0,
  ring -0.129, little -0.223 x HB) to its MCP centre, radius = metacarpal thickness / 2;
  plus one transverse capsule across the MCP heads from the index to the little MCP centre
  with the smallest metacarpal radius (the little finger's), which closes the gaps between
  the metacarpal heads without bulging past them. ``palm.0..3`` are the index..little
  metacarpals and ``palm.4`` the MCP-head capsule. Thickness here is a breadth (§2.3): the
  real dorso-palmar depth is somewhat smaller, so the capsules are slightly conservative.
* **Thumb base rotation** (a design choice; the notes give no thumb axes):
  ``B_thumb = Rz(30 deg) @ Ry(20 deg) @ Rx(-60 deg)``. Read right to left in the thumb's own
  frame: an axial rotation of -60 deg about the thumb's long axis turns its nail (local +z)
  from dorsal towards radial, so that its pad (local -z) faces the fingers (ulnar-palmar);
  a palmar elevation of 20 deg puts the resting thumb in front of the palm; a radial yaw
  of 30 deg in the palm plane makes it point distally-radially. The columns are
  ``x ~ (0.814, 0.470, -0.342)`` (distal, radial, palmar: the rest direction),
  ``y ~ (-0.507, 0.285, -0.814)`` (the flexion axis; positive CMC abduction turns the
  thumb towards it, i.e. away from the palm: palmar abduction) and
  ``z ~ (-0.285, 0.836, 0.470)``. Flexion about local y turns the thumb towards local
  ``-z ~ (0.285, -0.836, -0.470)``: across the palm towards the little finger (-y) and in
  front of it (-z), which is opposition.
* **Joint limits** (§2.4, the "AnyBody-derived port (code)" column, the only column that
  covers every angle of this model and whose abduction limits are symmetric, so they do
  not depend on the sign convention of abduction): finger MCP flexion -30..90 deg, MCP
  abduction index +-20, middle +-15, ring +-15, little +-25 deg, PIP 0..110 deg, DIP 0..90
  deg; thumb CMC flexion -20..45, CMC abduction -20..45, MCP -10..60, IP -15..90 deg.
* **DIP-PIP coupling** (§2.4, DIP ~ 2/3 PIP, Rijpkema & Girard 1991): postures built with
  :meth:`Posture.from_angles` set ``dip = dip_pip_ratio x pip`` for the four fingers;
  :class:`HandModel` carries ``dip_pip_ratio`` (default 2/3) for the search to do the same.
  The forward kinematics itself uses the posture's stored DIP angles.
* **Presets** (§2.2, ANSUR II 2012 sample percentiles): ``p5-female`` HL 165 / HB 72 mm,
  ``p50-female`` 180 / 78, ``p50-male`` 193 / 88, ``p95-male`` 210 / 96. Length and breadth
  percentiles are taken separately (they correlate only ~0.58).

Examples
--------
>>> hand = HandModel.preset("p50-male")
>>> capsules = forward_kinematics(hand, Posture.relaxed())
>>> capsules[5][0], len(capsules)
('thumb.metacarpal', 20)
>>> round(float(hand.lengths[1, 0]), 6)  # index proximal phalanx, 0.245 x 0.193 m
0.047285
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Any, Final, Literal, TypedDict

import numpy as np
import numpy.typing as npt

from handhold._typing import FloatArray

__all__ = [
    "CAPSULE_NAMES",
    "DEFAULT_DIP_PIP_RATIO",
    "DIGITS",
    "FINGERS",
    "JOINT_NAMES",
    "PALM_CAPSULE_NAMES",
    "PRESETS",
    "SEGMENT_NAMES",
    "HandArrays",
    "HandModel",
    "Posture",
    "Side",
    "capsule_name",
    "forward_kinematics",
    "joint_positions",
    "segment_frames",
]

Side = Literal["right", "left"]
Capsule = tuple[str, FloatArray, FloatArray, float]

# --------------------------------------------------------------------------------------
# Names and order
# --------------------------------------------------------------------------------------

DIGITS: Final[tuple[str, ...]] = ("thumb", "index", "middle", "ring", "little")
"""Digit order of every (5, ...) array."""
FINGERS: Final[tuple[str, ...]] = DIGITS[1:]
"""The four fingers (digits with a DIP joint coupled to the PIP)."""

_JOINTS_BY_DIGIT: Final[Mapping[str, tuple[str, str, str, str]]] = MappingProxyType(
    {
        "thumb": ("cmc_abd", "cmc_flex", "mcp_flex", "ip_flex"),
        **{f: ("mcp_abd", "mcp_flex", "pip_flex", "dip_flex") for f in FINGERS},
    }
)
_SEGMENTS_BY_DIGIT: Final[Mapping[str, tuple[str, str, str]]] = MappingProxyType(
    {
        "thumb": ("metacarpal", "proximal", "distal"),
        **{f: ("proximal", "middle", "distal") for f in FINGERS},
    }
)

JOINT_NAMES: Final[tuple[str, ...]] = tuple(f"{d}.{j}" for d in DIGITS for j in _JOINTS_BY_DIGIT[d])
"""The 20 angle names in (5, 4) row-major order: ``thumb.cmc_abd, thumb.cmc_flex,
thumb.mcp_flex, thumb.ip_flex, index.mcp_abd, index.mcp_flex, index.pip_flex,
index.dip_flex, ...``."""
SEGMENT_NAMES: Final[tuple[str, ...]] = tuple(
    f"{d}.{s}" for d in DIGITS for s in _SEGMENTS_BY_DIGIT[d]
)
"""The 15 digit capsule names in (5, 3) row-major order (the order of
:func:`forward_kinematics` after the palm)."""
PALM_CAPSULE_NAMES: Final[tuple[str, ...]] = tuple(f"palm.{k}" for k in range(5))
"""The palm's capsules (:meth:`HandModel.palm_capsules`): ``palm.0..3`` the index..little
metacarpals, ``palm.4`` the MCP-head capsule."""
CAPSULE_NAMES: Final[tuple[str, ...]] = (*PALM_CAPSULE_NAMES, *SEGMENT_NAMES)
"""Every capsule of the hand in :func:`forward_kinematics` order (and the order of a grasp
result's segments): the palm, then ``thumb.metacarpal`` ... ``little.distal``."""


def capsule_name(digit: int, k: int) -> str:
    """The name of capsule ``k`` of ``digit`` (an index into :data:`DIGITS`; -1: the palm).

    Examples
    --------
    >>> capsule_name(-1, 4), capsule_name(1, 2)
    ('palm.4', 'index.distal')
    """
    return PALM_CAPSULE_NAMES[k] if digit < 0 else SEGMENT_NAMES[3 * digit + k]


# --------------------------------------------------------------------------------------
# Anthropometric constants (cited from the research notes)
# --------------------------------------------------------------------------------------

# Notes §2.1, Buchholz et al. (1992) segment-length table (coefficient x hand length).
# Thumb: the "proximal", "middle", "distal" columns = metacarpal 0.251, proximal phalanx
# 0.196, distal phalanx 0.158 (the 0.118 "CMC segment" column is not a moving segment).
# Fingers: the Buchholz "proximal", "middle", "distal" phalanx columns; the proximal
# phalanx is the Buchholz variant (0.245 / 0.266 / 0.244 / 0.204), NOT the An et al. (1979)
# derived 0.265 / 0.277 / 0.259 / 0.206 the notes warn about.
BUCHHOLZ_SEGMENT_LENGTH_RATIOS: Final[Mapping[str, tuple[float, float, float]]] = MappingProxyType(
    {
        "thumb": (0.251, 0.196, 0.158),
        "index": (0.245, 0.143, 0.097),
        "middle": (0.266, 0.170, 0.108),
        "ring": (0.244, 0.165, 0.107),
        "little": (0.204, 0.117, 0.093),
    }
)

# Notes §2.1, Buchholz joint-centre locations from the wrist crease as listed there
# (axial x HL, radio-ulnar x HB): thumb CMC, index..little MCP. The axial sign is the
# source's (negative = distal); _AXIAL_TO_X converts it to this module's +x distal.
BUCHHOLZ_JOINT_CENTRES: Final[Mapping[str, tuple[float, float]]] = MappingProxyType(
    {
        "thumb": (-0.073, +0.196),
        "index": (-0.447, +0.251),
        "middle": (-0.446, 0.000),
        "ring": (-0.409, -0.206),
        "little": (-0.368, -0.402),
    }
)
_AXIAL_TO_X: Final = -1.0
"""Sign from the notes' axial coordinate (negative distal) to the hand frame's +x distal."""

# Finger CMC centres (proximal ends of the palm's metacarpal capsules), axial x HL and
# radio-ulnar x HB in the notes' sign convention. Axial: the 0.073 HL CMC offset of notes
# §2.1 (the "derived" metacarpal variant). Radio-ulnar: Sancho-Bru model SetCS()
# (SanchoHandKinematicModel.h, the file notes §2.1 cite; the notes quote its index term
# 0.126 HB); middle 0, ring -0.129, little -0.223 HB.
SANCHO_FINGER_CMC_CENTRES: Final[Mapping[str, tuple[float, float]]] = MappingProxyType(
    {
        "index": (-0.073, +0.126),
        "middle": (-0.073, 0.000),
        "ring": (-0.073, -0.129),
        "little": (-0.073, -0.223),
    }
)

# Notes §2.3, Sancho-Bru SetBonesThickness() thickness / hand breadth (mean of the two end
# values), per segment in model order: thumb metacarpal / proximal / distal, fingers
# proximal / middle / distal phalanx. Capsule radius = ratio x DEPTH_OVER_BREADTH x HB / 2.
SANCHO_THICKNESS_RATIOS: Final[Mapping[str, tuple[float, float, float]]] = MappingProxyType(
    {
        "thumb": (0.438, 0.229, 0.212),
        "index": (0.229, 0.198, 0.1755),
        "middle": (0.216, 0.1965, 0.1795),
        "ring": (0.203, 0.182, 0.1675),
        "little": (0.183, 0.1645, 0.149),
    }
)
SANCHO_METACARPAL_THICKNESS_FACTOR: Final = 1.2
"""Notes §2.3 (Sancho-Bru): a finger metacarpal is 1.2 x as thick as its proximal phalanx."""
DEPTH_OVER_BREADTH: Final = 0.9
"""Notes §2.3: Sancho-Bru's thicknesses are breadths and a digit's dorso-palmar depth is
smaller; "a capsule radius of about 0.45 x breadth is slightly less conservative". The
depth is what a finger wrapped round a handle puts between the handle and its neighbour
or the object's body (a mug's handle opening), so capsule radii are 0.9 x breadth / 2."""

# Notes §2.4 joint ROM table, "AnyBody-derived port (code)" column, in degrees, per digit in
# angle order (abd, flex1, flex2, flex3) as (lower, upper). Fingers: MCP abduction, MCP
# flexion -30..90, PIP 0..110, DIP 0..90. Thumb: CMC A/A -20..45, CMC F/E -20..45,
# MCP -10..60, IP -15..90 (the column's "thumb IP -15...90" entry in the PIP row).
ANYBODY_ROM_DEG: Final[Mapping[str, tuple[tuple[float, float], ...]]] = MappingProxyType(
    {
        "thumb": ((-20.0, 45.0), (-20.0, 45.0), (-10.0, 60.0), (-15.0, 90.0)),
        "index": ((-20.0, 20.0), (-30.0, 90.0), (0.0, 110.0), (0.0, 90.0)),
        "middle": ((-15.0, 15.0), (-30.0, 90.0), (0.0, 110.0), (0.0, 90.0)),
        "ring": ((-15.0, 15.0), (-30.0, 90.0), (0.0, 110.0), (0.0, 90.0)),
        "little": ((-25.0, 25.0), (-30.0, 90.0), (0.0, 110.0), (0.0, 90.0)),
    }
)

# Thumb base rotation B = Rz(yaw) @ Ry(pitch) @ Rx(roll): a design choice of this module
# (the notes give no thumb axes), see the module docstring.
THUMB_BASE_YAW_DEG: Final = 30.0
"""Radial yaw of the resting thumb in the palm plane (design choice, module docstring)."""
THUMB_BASE_PITCH_DEG: Final = 20.0
"""Palmar elevation of the resting thumb (design choice, module docstring)."""
THUMB_BASE_ROLL_DEG: Final = -60.0
"""Axial rotation of the thumb, nail from dorsal towards radial (design choice)."""

DEFAULT_DIP_PIP_RATIO: Final = 2.0 / 3.0
"""Notes §2.4: DIP ~ (2/3) PIP coupling (Rijpkema & Girard 1991)."""

# Notes §2.4, functional "safe" posture: MCP 45, PIP 30, DIP 20 degrees (fingers). The
# notes give no thumb values; the relaxed thumb is its rest (all zero) posture.
RELAXED_MCP_DEG: Final = 45.0
"""Notes §2.4 functional rest posture, MCP flexion."""
RELAXED_PIP_DEG: Final = 30.0
"""Notes §2.4 functional rest posture, PIP flexion."""
RELAXED_DIP_DEG: Final = 20.0
"""Notes §2.4 functional rest posture, DIP flexion."""

# Notes §2.2, ANSUR II (2012) sample percentiles, hand length and hand breadth in mm.
ANSUR_II_HAND_MM: Final[Mapping[str, tuple[float, float]]] = MappingProxyType(
    {
        "p5-female": (165.0, 72.0),
        "p50-female": (180.0, 78.0),
        "p50-male": (193.0, 88.0),
        "p95-male": (210.0, 96.0),
    }
)
PRESETS: Final[Mapping[str, tuple[float, float]]] = MappingProxyType(
    {name: (hl / 1000.0, hb / 1000.0) for name, (hl, hb) in ANSUR_II_HAND_MM.items()}
)
"""Preset name -> (hand length m, hand breadth m), from :data:`ANSUR_II_HAND_MM` (notes
§2.2). Iterating gives the names: ``p5-female, p50-female, p50-male, p95-male``."""

HAND_LENGTH_RANGE_M: Final = (0.10, 0.30)
"""Accepted hand lengths (m): well beyond ANSUR II P5 female..P95 male (165..210 mm)."""
HAND_BREADTH_RANGE_M: Final = (0.05, 0.15)
"""Accepted hand breadths (m): well beyond ANSUR II P5 female..P95 male (72..96 mm)."""
DIP_PIP_RATIO_RANGE: Final = (0.0, 1.0)
"""Accepted DIP/PIP coupling ratios (0: DIP locked straight, 1: DIP follows PIP)."""

_HAND_JSON_FORMAT: Final = "handhold.hand"
_POSTURE_JSON_FORMAT: Final = "handhold.posture"
_JSON_VERSION: Final = 1
_RIGID_TOLERANCE: Final = 1e-6
"""Tolerance on orthonormality / last row when checking a wrist transform."""


# --------------------------------------------------------------------------------------
# Elementary rotations
# --------------------------------------------------------------------------------------


def _rot_x(t: float) -> FloatArray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(t: float) -> FloatArray:
    """``[[cos, 0, sin], [0, 1, 0], [-sin, 0, cos]]``: positive turns +x towards -z."""
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(t: float) -> FloatArray:
    """``[[cos, -sin, 0], [sin, cos, 0], [0, 0, 1]]``: positive turns +x towards +y."""
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _limits_rad(bound: int) -> FloatArray:
    """(5, 4) lower (``bound`` 0) or upper (1) limits of :data:`ANYBODY_ROM_DEG`, radians."""
    deg = np.array([[lim[bound] for lim in ANYBODY_ROM_DEG[d]] for d in DIGITS])
    out: FloatArray = np.radians(deg)
    return out


def _thumb_base_rotation() -> FloatArray:
    return (
        _rot_z(math.radians(THUMB_BASE_YAW_DEG))
        @ _rot_y(math.radians(THUMB_BASE_PITCH_DEG))
        @ _rot_x(math.radians(THUMB_BASE_ROLL_DEG))
    )


# --------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------


def _real(name: str, value: object) -> float:
    """``value`` as a float; ValueError if it is not a finite real number."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return v


def _size(name: str, value: object, lo: float, hi: float) -> float:
    v = _real(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be positive, got {v!r}")
    if not lo <= v <= hi:
        hint = " (values are in metres, not millimetres)" if v > 1.0 else ""
        raise ValueError(
            f"{name} must be between {lo} and {hi} m for a plausible hand, got {v!r}{hint}"
        )
    return v


def _ratio(value: object) -> float:
    v = _real("dip_pip_ratio", value)
    lo, hi = DIP_PIP_RATIO_RANGE
    if not lo <= v <= hi:
        raise ValueError(f"dip_pip_ratio must be between {lo} and {hi}, got {v!r}")
    return v


def _side(value: object) -> Side:
    if value == "right":
        return "right"
    if value == "left":
        return "left"
    raise ValueError(f"side must be 'right' or 'left', got {value!r}")


def _load_json_object(text: str | bytes, what: str, fmt: str) -> dict[str, Any]:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{what} JSON is not valid JSON: {exc}") from exc
    if not isinstance(doc, dict) or doc.get("format") != fmt:
        raise ValueError(f'{what} JSON must be an object with "format": "{fmt}"')
    if doc.get("version") != _JSON_VERSION:
        raise ValueError(
            f"{what} JSON version {doc.get('version')!r} is not supported "
            f"(expected {_JSON_VERSION})"
        )
    return doc


# --------------------------------------------------------------------------------------
# Hand model
# --------------------------------------------------------------------------------------


class HandArrays(TypedDict):
    """The plain arrays of a :class:`HandModel` (the Rust search's input).

    All float64, C-contiguous, row-major, in the right-hand (unmirrored) hand frame;
    digit order thumb, index, middle, ring, little. See the module docstring for the
    forward kinematics they define.
    """

    origins: FloatArray
    """(5, 3) digit base origins (thumb CMC, finger MCP centres), m."""
    rotations: FloatArray
    """(5, 3, 3) digit base rotations; columns = base axes in the hand frame."""
    lengths: FloatArray
    """(5, 3) segment lengths, m."""
    radii: FloatArray
    """(5, 3) segment capsule radii, m."""
    lower: FloatArray
    """(5, 4) lower joint limits (abd, flex1, flex2, flex3), rad."""
    upper: FloatArray
    """(5, 4) upper joint limits, rad."""
    palm_segments: FloatArray
    """(P, 2, 3) palm capsule end points, m."""
    palm_radii: FloatArray
    """(P,) palm capsule radii, m."""
    mirror: bool
    """True for a left hand: negate y of every point before the wrist transform."""
    dip_pip_ratio: float
    """DIP = ratio x PIP for the four fingers."""


@dataclass(frozen=True, kw_only=True)
class HandModel:
    """A right or left hand scaled from its length and breadth.

    Parameters
    ----------
    hand_length_m
        Hand length (wrist crease to middle fingertip), metres, in [0.10, 0.30].
    hand_breadth_m
        Hand breadth across the metacarpal heads, metres, in [0.05, 0.15].
    side
        ``"right"`` or ``"left"`` (the left hand is the mirrored right hand).
    dip_pip_ratio
        Finger DIP/PIP coupling ratio in [0, 1] (default 2/3, notes §2.4).

    Raises
    ------
    ValueError
        If a size is not a finite positive number in its plausible range, the side is not
        ``"right"``/``"left"``, or the ratio is outside [0, 1].

    Notes
    -----
    Every geometric array is recomputed on access, in the right-hand (unmirrored) frame;
    see the module docstring for the sources of every coefficient.
    """

    hand_length_m: float
    hand_breadth_m: float
    side: Side = "right"
    dip_pip_ratio: float = DEFAULT_DIP_PIP_RATIO

    def __post_init__(self) -> None:
        hl = _size("hand_length_m", self.hand_length_m, *HAND_LENGTH_RANGE_M)
        hb = _size("hand_breadth_m", self.hand_breadth_m, *HAND_BREADTH_RANGE_M)
        object.__setattr__(self, "hand_length_m", hl)
        object.__setattr__(self, "hand_breadth_m", hb)
        object.__setattr__(self, "side", _side(self.side))
        object.__setattr__(self, "dip_pip_ratio", _ratio(self.dip_pip_ratio))

    # ----------------------------------------------------------------- constructors

    @classmethod
    def from_anthropometry(
        cls, *, hand_length_m: float, hand_breadth_m: float, **options: Any
    ) -> HandModel:
        """The hand of the given length and breadth (metres); ``options`` are the other
        fields of :class:`HandModel` (``side``, ``dip_pip_ratio``), checked as there.

        Examples
        --------
        >>> HandModel.from_anthropometry(hand_length_m=0.18, hand_breadth_m=0.078).side
        'right'
        """
        return cls(hand_length_m=hand_length_m, hand_breadth_m=hand_breadth_m, **options)

    @classmethod
    def preset(cls, name: str, **options: Any) -> HandModel:
        """An ANSUR II percentile hand (notes §2.2): one of :data:`PRESETS`; ``options``
        are the other fields of :class:`HandModel` (``side``, ``dip_pip_ratio``).

        Raises
        ------
        ValueError
            If ``name`` is not a preset.

        Examples
        --------
        >>> HandModel.preset("p95-male").hand_length_m
        0.21
        """
        if name not in PRESETS:
            choices = ", ".join(repr(p) for p in PRESETS)
            raise ValueError(f"unknown hand preset {name!r}; choose one of {choices}")
        hl, hb = PRESETS[name]
        return cls(hand_length_m=hl, hand_breadth_m=hb, **options)

    # ----------------------------------------------------------------- geometry

    @property
    def mirror(self) -> bool:
        """True for a left hand (FK negates every point's y)."""
        return self.side == "left"

    @property
    def origins(self) -> FloatArray:
        """(5, 3) digit base origins in the hand frame (m): thumb CMC, finger MCPs."""
        hl, hb = self.hand_length_m, self.hand_breadth_m
        out = np.zeros((5, 3))
        for i, d in enumerate(DIGITS):
            axial, radio_ulnar = BUCHHOLZ_JOINT_CENTRES[d]
            out[i, 0] = _AXIAL_TO_X * axial * hl
            out[i, 1] = radio_ulnar * hb
        return out

    @property
    def rotations(self) -> FloatArray:
        """(5, 3, 3) digit base rotations; columns are the base axes in the hand frame.

        Fingers: identity. Thumb: ``Rz(30 deg) @ Ry(20 deg) @ Rx(-60 deg)``.
        """
        out = np.tile(np.eye(3), (5, 1, 1))
        out[0] = _thumb_base_rotation()
        return out

    @property
    def lengths(self) -> FloatArray:
        """(5, 3) segment lengths (m): Buchholz ratio x hand length (notes §2.1)."""
        ratios = np.array([BUCHHOLZ_SEGMENT_LENGTH_RATIOS[d] for d in DIGITS])
        return ratios * self.hand_length_m

    @property
    def radii(self) -> FloatArray:
        """(5, 3) segment capsule radii (m): Sancho-Bru ratio x 0.9 x hand breadth / 2 (§2.3,
        :data:`DEPTH_OVER_BREADTH`)."""
        ratios = np.array([SANCHO_THICKNESS_RATIOS[d] for d in DIGITS])
        return ratios * DEPTH_OVER_BREADTH * self.hand_breadth_m / 2.0

    @property
    def lower(self) -> FloatArray:
        """(5, 4) lower joint limits (rad), notes §2.4 AnyBody-derived column."""
        return _limits_rad(0)

    @property
    def upper(self) -> FloatArray:
        """(5, 4) upper joint limits (rad), notes §2.4 AnyBody-derived column."""
        return _limits_rad(1)

    def palm_capsules(self) -> tuple[FloatArray, FloatArray]:
        """The fixed palm capsules in the (right-hand, unmirrored) hand frame.

        Returns
        -------
        segments
            (P, 2, 3) end points (m), P = 5: index, middle, ring, little metacarpal (CMC
            centre to MCP centre), then the MCP-head capsule (index MCP to little MCP).
        radii
            (P,) radii (m): 1.2 x the proximal phalanx thickness ratio x HB / 2 for each
            metacarpal; the little finger's metacarpal radius for the MCP-head capsule.
        """
        hl, hb = self.hand_length_m, self.hand_breadth_m
        mcp = self.origins
        segments = np.zeros((len(FINGERS) + 1, 2, 3))
        radii = np.zeros(len(FINGERS) + 1)
        for k, f in enumerate(FINGERS):
            axial, radio_ulnar = SANCHO_FINGER_CMC_CENTRES[f]
            segments[k, 0] = (_AXIAL_TO_X * axial * hl, radio_ulnar * hb, 0.0)
            segments[k, 1] = mcp[1 + k]
            pp_ratio = SANCHO_THICKNESS_RATIOS[f][0]
            radii[k] = SANCHO_METACARPAL_THICKNESS_FACTOR * pp_ratio * DEPTH_OVER_BREADTH * hb / 2.0
        segments[-1, 0] = mcp[DIGITS.index("index")]
        segments[-1, 1] = mcp[DIGITS.index("little")]
        radii[-1] = radii[len(FINGERS) - 1]
        return segments, radii

    def to_arrays(self) -> HandArrays:
        """The model as plain float64 arrays: the exact input of the Rust search.

        Returns
        -------
        HandArrays
            ``origins`` (5, 3), ``rotations`` (5, 3, 3), ``lengths`` (5, 3), ``radii``
            (5, 3), ``lower`` (5, 4), ``upper`` (5, 4), ``palm_segments`` (P, 2, 3),
            ``palm_radii`` (P,), ``mirror`` (bool, left hand) and ``dip_pip_ratio``
            (float). Right-hand frame; digit order thumb, index, middle, ring, little.
        """
        palm_segments, palm_radii = self.palm_capsules()
        return HandArrays(
            origins=np.ascontiguousarray(self.origins, dtype=np.float64),
            rotations=np.ascontiguousarray(self.rotations, dtype=np.float64),
            lengths=np.ascontiguousarray(self.lengths, dtype=np.float64),
            radii=np.ascontiguousarray(self.radii, dtype=np.float64),
            lower=np.ascontiguousarray(self.lower, dtype=np.float64),
            upper=np.ascontiguousarray(self.upper, dtype=np.float64),
            palm_segments=np.ascontiguousarray(palm_segments, dtype=np.float64),
            palm_radii=np.ascontiguousarray(palm_radii, dtype=np.float64),
            mirror=self.mirror,
            dip_pip_ratio=float(self.dip_pip_ratio),
        )

    # ----------------------------------------------------------------- JSON

    def to_json(self) -> str:
        """The model's parameters as a JSON document (the arrays are derived from them).

        Examples
        --------
        >>> h = HandModel.preset("p50-female", side="left")
        >>> HandModel.from_json(h.to_json()) == h
        True
        """
        doc: dict[str, Any] = {"format": _HAND_JSON_FORMAT, "version": _JSON_VERSION}
        return json.dumps(doc | {f.name: getattr(self, f.name) for f in fields(self)})

    @classmethod
    def from_json(cls, text: str | bytes) -> HandModel:
        """Read :meth:`to_json` output.

        Raises
        ------
        ValueError
            If the document is not a version-1 ``handhold.hand`` object with exactly the
            keys of the fields (hand_length_m, hand_breadth_m, side and dip_pip_ratio), or
            a value is invalid (same messages as the constructor).
        """
        doc = _load_json_object(text, "hand", _HAND_JSON_FORMAT)
        keys = [f.name for f in fields(cls)]
        missing = [k for k in keys if k not in doc]
        if missing:
            raise ValueError(f"hand JSON is missing {', '.join(missing)}")
        unknown = sorted(set(doc) - {*keys, "format", "version"})
        if unknown:
            raise ValueError(f"hand JSON has unknown keys {', '.join(unknown)}")
        return cls(**{k: doc[k] for k in keys})


# --------------------------------------------------------------------------------------
# Posture
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False, kw_only=True)
class Posture:
    """The 20 joint angles of a hand (radians).

    Parameters
    ----------
    angles
        (5, 4) float64, row = digit (thumb, index, middle, ring, little), column =
        (abd, flex1, flex2, flex3): thumb (CMC abd, CMC flex, MCP, IP), fingers (MCP abd,
        MCP flex, PIP, DIP). Stored as a read-only copy. Names: :data:`JOINT_NAMES`.

    Raises
    ------
    ValueError
        If the array is not (5, 4) or holds non-finite values.

    Notes
    -----
    The stored DIP angles are used as they are; :meth:`from_angles` derives them from the
    PIP with the coupling ratio. Postures compare equal when their arrays are identical.
    """

    angles: FloatArray

    def __post_init__(self) -> None:
        a = np.array(self.angles, dtype=np.float64, copy=True)
        if a.shape != (5, 4):
            raise ValueError(
                "angles must have shape (5, 4) (digits thumb, index, middle, ring, little "
                f"x angles abd, flex1, flex2, flex3), got {a.shape}"
            )
        bad = [JOINT_NAMES[i] for i in np.flatnonzero(~np.isfinite(a.ravel()))]
        if bad:
            raise ValueError(f"angles must be finite; not finite: {', '.join(bad)}")
        a.setflags(write=False)
        object.__setattr__(self, "angles", a)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Posture):
            return NotImplemented
        return bool(np.array_equal(self.angles, other.angles))

    def __hash__(self) -> int:
        return hash(self.angles.tobytes())

    # ----------------------------------------------------------------- constructors

    @classmethod
    def from_angles(
        cls,
        *,
        thumb: Sequence[float] = (0.0, 0.0, 0.0, 0.0),
        index: Sequence[float] = (0.0, 0.0, 0.0),
        middle: Sequence[float] = (0.0, 0.0, 0.0),
        ring: Sequence[float] = (0.0, 0.0, 0.0),
        little: Sequence[float] = (0.0, 0.0, 0.0),
        dip_pip_ratio: float = DEFAULT_DIP_PIP_RATIO,
    ) -> Posture:
        """A posture with each finger's DIP coupled to its PIP (radians).

        Parameters
        ----------
        thumb
            4 angles: CMC abduction, CMC flexion, MCP flexion, IP flexion.
        index, middle, ring, little
            3 angles each: MCP abduction (positive radial), MCP flexion, PIP flexion.
            The DIP is set to ``dip_pip_ratio x PIP``.
        dip_pip_ratio
            Coupling ratio in [0, 1]; pass ``hand.dip_pip_ratio`` to follow a hand.

        Raises
        ------
        ValueError
            If a digit has the wrong number of angles, an angle is not finite or the
            ratio is outside [0, 1].

        Examples
        --------
        >>> p = Posture.from_angles(index=(0.0, 0.5, 0.6), dip_pip_ratio=0.5)
        >>> float(p.angle("index.dip_flex"))
        0.3
        """
        ratio = _ratio(dip_pip_ratio)
        rows = np.zeros((5, 4))
        given = {"thumb": thumb, "index": index, "middle": middle, "ring": ring, "little": little}
        for i, d in enumerate(DIGITS):
            names = _JOINTS_BY_DIGIT[d] if d == "thumb" else _JOINTS_BY_DIGIT[d][:3]
            if len(given[d]) != len(names):
                raise ValueError(
                    f"{d} needs {len(names)} angles ({', '.join(names)}), got {len(given[d])}"
                )
            values = [_real(f"{d}.{n}", v) for n, v in zip(names, given[d], strict=True)]
            if d == "thumb":
                rows[i] = values
            else:
                rows[i, :3] = values
                rows[i, 3] = ratio * values[2]
        return cls(angles=rows)

    @classmethod
    def open(cls) -> Posture:
        """The flat hand: every angle zero (fingers straight along +x, thumb at rest)."""
        return cls(angles=np.zeros((5, 4)))

    @classmethod
    def relaxed(cls) -> Posture:
        """The functional rest posture (notes §2.4): MCP 45, PIP 30, DIP 20 degrees for the
        four fingers, no abduction; the thumb at its rest (all zero)."""
        rows = np.zeros((5, 4))
        rows[1:, 1] = math.radians(RELAXED_MCP_DEG)
        rows[1:, 2] = math.radians(RELAXED_PIP_DEG)
        rows[1:, 3] = math.radians(RELAXED_DIP_DEG)
        return cls(angles=rows)

    # ----------------------------------------------------------------- access

    def angle(self, name: str) -> float:
        """One angle by name, e.g. ``"index.pip_flex"`` (radians).

        Raises
        ------
        ValueError
            If the name is not one of :data:`JOINT_NAMES`.
        """
        return float(self.angles.ravel()[_joint_index(name)])

    def to_dict(self) -> dict[str, float]:
        """Angle name -> value (radians), in :data:`JOINT_NAMES` order."""
        return {n: float(v) for n, v in zip(JOINT_NAMES, self.angles.ravel(), strict=True)}

    def with_angles(self, updates: Mapping[str, float]) -> Posture:
        """A copy with the named angles replaced (no coupling applied).

        Raises
        ------
        ValueError
            If a name is not one of :data:`JOINT_NAMES`.
        """
        flat = self.angles.ravel().copy()
        for name, value in updates.items():
            flat[_joint_index(name)] = _real(name, value)
        return Posture(angles=flat.reshape(5, 4))

    # ----------------------------------------------------------------- limits

    def clamped(self, hand: HandModel) -> Posture:
        """Every angle clipped into the hand's joint limits.

        Each angle is clipped independently: a coupled DIP stays coupled only if neither
        PIP nor DIP was clipped.
        """
        return Posture(angles=np.clip(self.angles, hand.lower, hand.upper))

    def violations(self, hand: HandModel, *, tolerance: float = 0.0) -> list[str]:
        """Names of the angles outside ``[lower - tolerance, upper + tolerance]``, in
        :data:`JOINT_NAMES` order (radians)."""
        out = (self.angles < hand.lower - tolerance) | (self.angles > hand.upper + tolerance)
        return [JOINT_NAMES[i] for i in np.flatnonzero(out.ravel())]

    def within_limits(self, hand: HandModel, *, tolerance: float = 0.0) -> bool:
        """True if no angle violates the hand's joint limits (see :meth:`violations`)."""
        return not self.violations(hand, tolerance=tolerance)

    # ----------------------------------------------------------------- JSON

    def to_json(self) -> str:
        """The angles as JSON: ``{"format": "handhold.posture", "version": 1, "units":
        "rad", "angles": {"thumb.cmc_abd": ..., ...}}``. Floats round-trip exactly.

        Examples
        --------
        >>> p = Posture.relaxed()
        >>> Posture.from_json(p.to_json()) == p
        True
        """
        return json.dumps(
            {
                "format": _POSTURE_JSON_FORMAT,
                "version": _JSON_VERSION,
                "units": "rad",
                "angles": self.to_dict(),
            }
        )

    @classmethod
    def from_json(cls, text: str | bytes) -> Posture:
        """Read :meth:`to_json` output.

        Raises
        ------
        ValueError
            If the document is not a version-1 ``handhold.posture`` object in radians
            holding exactly the 20 :data:`JOINT_NAMES`, each a finite number.
        """
        doc = _load_json_object(text, "posture", _POSTURE_JSON_FORMAT)
        if doc.get("units") != "rad":
            raise ValueError(f'posture JSON units must be "rad", got {doc.get("units")!r}')
        angles = doc.get("angles")
        if not isinstance(angles, dict):
            raise ValueError('posture JSON "angles" must be an object of name -> radians')
        missing = [n for n in JOINT_NAMES if n not in angles]
        if missing:
            raise ValueError(f"posture JSON is missing angles {', '.join(missing)}")
        unknown = sorted(set(angles) - set(JOINT_NAMES))
        if unknown:
            raise ValueError(f"posture JSON has unknown angles {', '.join(unknown)}")
        values = [_real(f"posture JSON angle {n}", angles[n]) for n in JOINT_NAMES]
        return cls(angles=np.array(values).reshape(5, 4))


def _joint_index(name: str) -> int:
    try:
        return JOINT_NAMES.index(name)
    except ValueError:
        raise ValueError(
            f"unknown joint {name!r}; names are <digit>.<joint>, e.g. 'index.pip_flex'"
        ) from None


# --------------------------------------------------------------------------------------
# Forward kinematics
# --------------------------------------------------------------------------------------


def _check_wrist(wrist_in_world: npt.ArrayLike | None) -> FloatArray:
    if wrist_in_world is None:
        return np.eye(4)
    t = np.asarray(wrist_in_world, dtype=np.float64)
    if t.shape != (4, 4):
        raise ValueError(f"wrist_in_world must be a 4x4 matrix, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("wrist_in_world must be finite")
    if not np.allclose(t[3], (0.0, 0.0, 0.0, 1.0), rtol=0.0, atol=_RIGID_TOLERANCE):
        raise ValueError("wrist_in_world must be a rigid transform: last row must be 0 0 0 1")
    r = t[:3, :3]
    if not (
        np.allclose(r.T @ r, np.eye(3), rtol=0.0, atol=_RIGID_TOLERANCE) and np.linalg.det(r) > 0.0
    ):
        raise ValueError(
            "wrist_in_world must be a rigid transform: its 3x3 block must be a rotation "
            "(orthonormal, determinant +1)"
        )
    return t


def _right_segment_frames(hand: HandModel, posture: Posture) -> FloatArray:
    """(5, 3, 4, 4) rigid frame of every digit segment, right-hand frame, no mirror."""
    origins, rotations, lengths = hand.origins, hand.rotations, hand.lengths
    out = np.tile(np.eye(4), (5, 3, 1, 1))
    for d in range(5):
        abd, f1, f2, f3 = (float(v) for v in posture.angles[d])
        rot = rotations[d] @ _rot_z(abd)
        p = origins[d].copy()
        for s, flex in enumerate((f1, f2, f3)):
            rot = rot @ _rot_y(flex)
            out[d, s, :3, :3] = rot
            out[d, s, :3, 3] = p
            p = p + rot[:, 0] * lengths[d, s]
    return out


def _right_joint_positions(hand: HandModel, posture: Posture) -> FloatArray:
    """(5, 4, 3) chain points p0..p3 per digit, right-hand frame, no mirror."""
    frames = _right_segment_frames(hand, posture)
    out = np.zeros((5, 4, 3))
    out[:, :3] = frames[:, :, :3, 3]
    out[:, 3] = frames[:, 2, :3, 3] + frames[:, 2, :3, 0] * hand.lengths[:, 2:3]
    return out


def segment_frames(
    hand: HandModel, posture: Posture, wrist_in_world: npt.ArrayLike | None = None
) -> FloatArray:
    """The rigid frame of every digit segment (the bones of a skinned hand).

    Segment ``s`` of digit ``d`` has its origin at its start joint centre (``p_s`` of the
    module docstring) and the rotation ``R_{s+1}`` as its 3 x 3 block: local +x runs
    along the segment, local y is its flexion axis. A left hand's frames are the right
    hand's conjugated by the mirror ``M = diag(1, -1, 1)`` (``M F M``), so they stay
    proper rotations and map the mirrored rest geometry onto the mirrored posed one.

    Parameters
    ----------
    hand
        The hand model.
    posture
        Its joint angles.
    wrist_in_world
        (4, 4) rigid wrist pose; identity when None.

    Returns
    -------
    FloatArray
        (5, 3, 4, 4) float64 homogeneous transforms, segment frame -> world, digit order
        thumb..little, segment order as :data:`SEGMENT_NAMES`.

    Examples
    --------
    >>> hand = HandModel.preset("p50-male")
    >>> f = segment_frames(hand, Posture.open())
    >>> bool(np.allclose(f[1, 1, :3, 3], joint_positions(hand, Posture.open())[1, 1]))
    True
    """
    t = _check_wrist(wrist_in_world)
    frames = _right_segment_frames(hand, posture)
    if hand.mirror:
        m = np.diag([1.0, -1.0, 1.0, 1.0])
        frames = m @ frames @ m
    return np.asarray(t @ frames, dtype=np.float64)


def joint_positions(
    hand: HandModel, posture: Posture, wrist_in_world: npt.ArrayLike | None = None
) -> FloatArray:
    """The chain points of every digit (mirrored for a left hand, then wrist-transformed).

    Parameters
    ----------
    hand
        The hand model.
    posture
        Its joint angles.
    wrist_in_world
        (4, 4) rigid wrist pose; identity when None.

    Returns
    -------
    FloatArray
        (5, 4, 3): per digit (thumb..little) the base joint, the two middle joints and the
        tip (thumb: CMC, MCP, IP, tip; fingers: MCP, PIP, DIP, tip), metres.
    """
    t = _check_wrist(wrist_in_world)
    pts = _right_joint_positions(hand, posture)
    if hand.mirror:
        pts[..., 1] *= -1.0
    return np.asarray(pts @ t[:3, :3].T + t[:3, 3], dtype=np.float64)


def forward_kinematics(
    hand: HandModel, posture: Posture, wrist_in_world: npt.ArrayLike | None = None
) -> list[Capsule]:
    """Every capsule of the hand in world coordinates (numpy reference implementation).

    Parameters
    ----------
    hand
        The hand model.
    posture
        Its joint angles (used as stored, DIPs included).
    wrist_in_world
        (4, 4) rigid transform of the hand frame in the world; identity when None.

    Returns
    -------
    list of (name, p0, p1, radius)
        Palm capsules ``palm.0`` ... ``palm.4`` first, then the 15 digit capsules in
        :data:`SEGMENT_NAMES` order; ``p0``, ``p1`` are (3,) float64 end points in metres
        (start joint, end point), ``radius`` in metres. Left hands are mirrored
        (y negated in the hand frame) before the wrist transform.

    Raises
    ------
    ValueError
        If ``wrist_in_world`` is not a finite 4 x 4 rigid transform.
    """
    t = _check_wrist(wrist_in_world)
    palm_segments, palm_radii = hand.palm_capsules()
    if hand.mirror:
        palm_segments[..., 1] *= -1.0
    palm_world = palm_segments @ t[:3, :3].T + t[:3, 3]
    joints = joint_positions(hand, posture, t)
    radii = hand.radii
    out: list[Capsule] = [
        (
            capsule_name(-1, k),
            palm_world[k, 0].copy(),
            palm_world[k, 1].copy(),
            float(palm_radii[k]),
        )
        for k in range(palm_world.shape[0])
    ]
    for d, digit in enumerate(DIGITS):
        for s, segment in enumerate(_SEGMENTS_BY_DIGIT[digit]):
            out.append(
                (
                    f"{digit}.{segment}",
                    joints[d, s].copy(),
                    joints[d, s + 1].copy(),
                    float(radii[d, s]),
                )
            )
    return out
