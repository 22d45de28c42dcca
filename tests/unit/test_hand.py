"""Tests of handhold.hand: the cited anthropometry, the forward-kinematics conventions, the
joint limits, mirroring, opposition of the thumb, JSON round trips and input validation."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from dataclasses import fields
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest


def _load_hand() -> ModuleType:
    """Import handhold.hand, or load it by path if the package cannot be imported (e.g. the
    compiled Rust extension is not built yet); the module needs only numpy."""
    try:
        from handhold import hand

        return hand
    except ImportError:
        path = Path(__file__).resolve().parents[2] / "python" / "handhold" / "hand.py"
        spec = importlib.util.spec_from_file_location("handhold_hand_standalone", path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # dataclasses look their module up by name
        spec.loader.exec_module(module)
        return module


hm = _load_hand()
HandModel = hm.HandModel
Posture = hm.Posture
forward_kinematics = hm.forward_kinematics
joint_positions = hm.joint_positions

DIGITS = ("thumb", "index", "middle", "ring", "little")
DEG = math.pi / 180.0

# The numbers of the research notes, typed in again here on purpose (not imported).
# §2.1 Buchholz segment lengths / HL: thumb metacarpal, proximal, distal; fingers proximal,
# middle, distal phalanx (the Buchholz proximal-phalanx variant, not An et al.).
NOTES_LENGTH_RATIOS = [
    [0.251, 0.196, 0.158],
    [0.245, 0.143, 0.097],
    [0.266, 0.170, 0.108],
    [0.244, 0.165, 0.107],
    [0.204, 0.117, 0.093],
]
# §2.3 Sancho-Bru thickness / HB.
NOTES_THICKNESS_RATIOS = [
    [0.438, 0.229, 0.212],
    [0.229, 0.198, 0.1755],
    [0.216, 0.1965, 0.1795],
    [0.203, 0.182, 0.1675],
    [0.183, 0.1645, 0.149],
]
# §2.1 joint-centre locations (axial x HL, radio-ulnar x HB), axial listed negative.
NOTES_JOINT_CENTRES = [(-0.073, 0.196), (-0.447, 0.251), (-0.446, 0.0), (-0.409, -0.206),
                       (-0.368, -0.402)]  # fmt: skip
# §2.2 ANSUR II hand length / breadth (mm).
NOTES_ANSUR = {
    "p5-female": (165, 72),
    "p50-female": (180, 78),
    "p50-male": (193, 88),
    "p95-male": (210, 96),
}
# §2.4 AnyBody-derived column (deg): (abd, flex1, flex2, flex3) lower / upper.
NOTES_LOWER_DEG = [[-20, -20, -10, -15], [-20, -30, 0, 0], [-15, -30, 0, 0], [-15, -30, 0, 0],
                   [-25, -30, 0, 0]]  # fmt: skip
NOTES_UPPER_DEG = [[45, 45, 60, 90], [20, 90, 110, 90], [15, 90, 110, 90], [15, 90, 110, 90],
                   [25, 90, 110, 90]]  # fmt: skip


@pytest.fixture(scope="module")
def male() -> Any:
    return HandModel.preset("p50-male")


def _capsules(hand: Any, posture: Any, wrist: Any = None) -> dict[str, tuple[Any, Any, float]]:
    return {n: (p0, p1, r) for n, p0, p1, r in forward_kinematics(hand, posture, wrist)}


def _error(excinfo: pytest.ExceptionInfo[ValueError]) -> str:
    return str(excinfo.value)


# --------------------------------------------------------------------------------------
# Anthropometry
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(NOTES_ANSUR))
def test_presets_match_ansur_ii(name: str) -> None:
    hl_mm, hb_mm = NOTES_ANSUR[name]
    hand = HandModel.preset(name)
    assert hand.hand_length_m == hl_mm / 1000.0
    assert hand.hand_breadth_m == hb_mm / 1000.0
    assert hand.side == "right"
    assert hand.dip_pip_ratio == 2.0 / 3.0
    assert tuple(hm.PRESETS) == ("p5-female", "p50-female", "p50-male", "p95-male")
    assert hm.PRESETS[name] == (hl_mm / 1000.0, hb_mm / 1000.0)


@pytest.mark.parametrize("name", list(NOTES_ANSUR))
def test_lengths_and_radii_are_the_cited_ratios(name: str) -> None:
    hand = HandModel.preset(name)
    hl, hb = hand.hand_length_m, hand.hand_breadth_m
    np.testing.assert_array_equal(hand.lengths, np.array(NOTES_LENGTH_RATIOS) * hl)
    # Radii: the notes' breadth ratios x 0.9 (dorso-palmar depth, notes §2.3).
    np.testing.assert_array_equal(hand.radii, np.array(NOTES_THICKNESS_RATIOS) * 0.9 * hb / 2.0)
    # spot checks written out by hand
    assert hand.lengths[1, 0] == 0.245 * hl  # index proximal phalanx, Buchholz variant
    assert hand.lengths[0, 0] == 0.251 * hl  # thumb metacarpal
    assert hand.radii[4, 2] == 0.149 * 0.9 * hb / 2.0  # little distal


def test_worked_example_of_the_notes(male: Any) -> None:
    """§2.1 worked example, male P50 (HL 193 mm), mm to 0.1 mm."""
    mm = male.lengths * 1000.0
    np.testing.assert_allclose(mm[1], [47.3, 27.6, 18.7], atol=0.051)
    np.testing.assert_allclose(mm[0], [48.4, 37.8, 30.5], atol=0.051)
    # §2.3: male P50 index half-breadths 10.1 / 8.7 / 7.7 mm; the radii are 0.9 of them
    np.testing.assert_allclose(male.radii[1] * 1000.0 / 0.9, [10.1, 8.7, 7.7], atol=0.051)


def test_origins_are_the_buchholz_joint_centres(male: Any) -> None:
    hl, hb = male.hand_length_m, male.hand_breadth_m
    for i, (axial, radio_ulnar) in enumerate(NOTES_JOINT_CENTRES):
        np.testing.assert_array_equal(male.origins[i], [-axial * hl, radio_ulnar * hb, 0.0])
    # index is radial (+y), little ulnar (-y), all distal of the wrist
    assert male.origins[1, 1] > 0 > male.origins[4, 1]
    assert np.all(male.origins[:, 0] > 0)


def test_joint_limits_are_the_anybody_column(male: Any) -> None:
    np.testing.assert_allclose(male.lower, np.array(NOTES_LOWER_DEG) * DEG, rtol=1e-15)
    np.testing.assert_allclose(male.upper, np.array(NOTES_UPPER_DEG) * DEG, rtol=1e-15)
    assert np.all(male.lower < male.upper)


def test_rotations(male: Any) -> None:
    rot = male.rotations
    for d in range(1, 5):
        np.testing.assert_array_equal(rot[d], np.eye(3))
    thumb = rot[0]
    np.testing.assert_allclose(thumb.T @ thumb, np.eye(3), atol=1e-15)
    assert np.linalg.det(thumb) == pytest.approx(1.0)
    x_axis = thumb[:, 0]  # rest direction: distal, radial, in front of the palm
    assert x_axis[0] > 0 and x_axis[1] > 0 and x_axis[2] < 0
    np.testing.assert_allclose(thumb[:, 0], [0.814, 0.470, -0.342], atol=5e-4)
    np.testing.assert_allclose(thumb[:, 1], [-0.507, 0.285, -0.814], atol=5e-4)
    np.testing.assert_allclose(thumb[:, 2], [-0.285, 0.836, 0.470], atol=5e-4)


def test_palm_capsules(male: Any) -> None:
    segs, radii = male.palm_capsules()
    assert segs.shape == (5, 2, 3) and radii.shape == (5,)
    hl, hb = male.hand_length_m, male.hand_breadth_m
    for k, cmc_y in enumerate((0.126, 0.0, -0.129, -0.223)):
        np.testing.assert_array_equal(segs[k, 0], [0.073 * hl, cmc_y * hb, 0.0])
        np.testing.assert_array_equal(segs[k, 1], male.origins[k + 1])
        assert radii[k] == 1.2 * NOTES_THICKNESS_RATIOS[k + 1][0] * 0.9 * hb / 2.0
    np.testing.assert_array_equal(segs[4], [male.origins[1], male.origins[4]])
    assert radii[4] == radii[3]
    assert np.all(segs[..., 2] == 0.0)


def test_to_arrays(male: Any) -> None:
    arrays = male.to_arrays()
    shapes = {
        "origins": (5, 3),
        "rotations": (5, 3, 3),
        "lengths": (5, 3),
        "radii": (5, 3),
        "lower": (5, 4),
        "upper": (5, 4),
        "palm_segments": (5, 2, 3),
        "palm_radii": (5,),
    }
    assert set(arrays) == {*shapes, "mirror", "dip_pip_ratio"}
    for key, shape in shapes.items():
        a = arrays[key]
        assert isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == shape, key
        assert a.flags.c_contiguous
    assert arrays["mirror"] is False
    assert HandModel.preset("p50-male", side="left").to_arrays()["mirror"] is True
    assert isinstance(arrays["dip_pip_ratio"], float) and arrays["dip_pip_ratio"] == 2.0 / 3.0
    np.testing.assert_array_equal(arrays["lengths"], male.lengths)


# --------------------------------------------------------------------------------------
# Forward kinematics
# --------------------------------------------------------------------------------------


def _reference_chain(arrays: Any, angles: Any) -> Any:
    """The module docstring's FK written out independently (right hand)."""

    def ry(t: float) -> Any:
        return np.array([[math.cos(t), 0, math.sin(t)], [0, 1, 0], [-math.sin(t), 0, math.cos(t)]])

    def rz(t: float) -> Any:
        return np.array([[math.cos(t), -math.sin(t), 0], [math.sin(t), math.cos(t), 0], [0, 0, 1]])

    out = np.zeros((5, 4, 3))
    for d in range(5):
        a, f1, f2, f3 = angles[d]
        length1, length2, length3 = arrays["lengths"][d]
        r1 = arrays["rotations"][d] @ rz(a) @ ry(f1)
        r2 = r1 @ ry(f2)
        r3 = r2 @ ry(f3)
        p0 = arrays["origins"][d]
        p1 = p0 + r1 @ [length1, 0, 0]
        p2 = p1 + r2 @ [length2, 0, 0]
        p3 = p2 + r3 @ [length3, 0, 0]
        out[d] = [p0, p1, p2, p3]
    return out


def test_capsule_names_and_order(male: Any) -> None:
    names = [c[0] for c in forward_kinematics(male, Posture.open())]
    assert names == [f"palm.{k}" for k in range(5)] + [
        "thumb.metacarpal", "thumb.proximal", "thumb.distal",
        "index.proximal", "index.middle", "index.distal",
        "middle.proximal", "middle.middle", "middle.distal",
        "ring.proximal", "ring.middle", "ring.distal",
        "little.proximal", "little.middle", "little.distal",
    ]  # fmt: skip
    assert names[5:] == list(hm.SEGMENT_NAMES)


def test_fk_matches_the_documented_chain(male: Any) -> None:
    rng = np.random.default_rng(7)
    arrays = male.to_arrays()
    for _ in range(20):
        angles = rng.uniform(arrays["lower"], arrays["upper"])
        posture = Posture(angles=angles)
        ref = _reference_chain(arrays, angles)
        np.testing.assert_allclose(joint_positions(male, posture), ref, atol=1e-15)
        caps = forward_kinematics(male, posture)
        for d in range(5):
            for s in range(3):
                _, p0, p1, r = caps[5 + 3 * d + s]
                np.testing.assert_allclose(p0, ref[d, s], atol=1e-15)
                np.testing.assert_allclose(p1, ref[d, s + 1], atol=1e-15)
                assert r == arrays["radii"][d, s]
        for k in range(5):
            _, p0, p1, r = caps[k]
            np.testing.assert_array_equal([p0, p1], arrays["palm_segments"][k])
            assert r == arrays["palm_radii"][k]


def test_open_fingers_point_along_x(male: Any) -> None:
    tips = joint_positions(male, Posture.open())
    for d in range(1, 5):
        expected = male.origins[d] + [male.lengths[d].sum(), 0.0, 0.0]
        np.testing.assert_allclose(tips[d, 3], expected, atol=1e-15)
        np.testing.assert_allclose(tips[d, 1], male.origins[d] + [male.lengths[d, 0], 0, 0])


def test_mcp_flexion_turns_the_phalanx_to_the_palm(male: Any) -> None:
    caps = _capsules(male, Posture.from_angles(index=(0.0, math.pi / 2, 0.0)))
    p0, p1, _ = caps["index.proximal"]
    np.testing.assert_allclose((p1 - p0) / male.lengths[1, 0], [0.0, 0.0, -1.0], atol=1e-15)
    # the rest of the (straight) finger continues along -z
    _, tip, _ = caps["index.distal"]
    np.testing.assert_allclose(tip - p0, [0.0, 0.0, -male.lengths[1].sum()], atol=1e-15)
    # the other fingers stay straight
    _, mid_tip, _ = caps["middle.distal"]
    assert mid_tip[2] == 0.0


def test_positive_finger_abduction_is_radial(male: Any) -> None:
    caps = _capsules(male, Posture.from_angles(little=(0.2, 0.0, 0.0)))
    p0, p1, _ = caps["little.proximal"]
    assert p1[1] > p0[1]
    np.testing.assert_allclose((p1 - p0) / male.lengths[4, 0], [math.cos(0.2), math.sin(0.2), 0])


def test_flexion_curls_towards_the_palm(male: Any) -> None:
    pts = joint_positions(male, Posture.relaxed())
    for d in range(1, 5):
        assert np.all(np.diff(pts[d, :, 2]) < 0)  # each joint further in front of the palm


def test_wrist_transform(male: Any) -> None:
    c, s = math.cos(0.7), math.sin(0.7)
    wrist = np.array([[c, -s, 0, 0.1], [s, c, 0, -0.2], [0, 0, 1, 0.3], [0, 0, 0, 1.0]])
    posture = Posture.relaxed()
    local = forward_kinematics(male, posture)
    world = forward_kinematics(male, posture, wrist)
    for (n0, a0, a1, r0), (n1, b0, b1, r1) in zip(local, world, strict=True):
        assert n0 == n1 and r0 == r1
        np.testing.assert_allclose(b0, wrist[:3, :3] @ a0 + wrist[:3, 3], atol=1e-15)
        np.testing.assert_allclose(b1, wrist[:3, :3] @ a1 + wrist[:3, 3], atol=1e-15)


# --------------------------------------------------------------------------------------
# DIP coupling, limits, postures
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("ratio", [2.0 / 3.0, 0.5, 1.0, 0.0])
def test_dip_pip_coupling(ratio: float) -> None:
    p = Posture.from_angles(
        index=(0.1, 0.2, 0.9), middle=(0.0, 0.4, 0.6), ring=(0, 0, 0.3), little=(0, 0, 1.2),
        dip_pip_ratio=ratio,
    )  # fmt: skip
    for d, pip in zip(range(1, 5), (0.9, 0.6, 0.3, 1.2), strict=True):
        assert p.angles[d, 2] == pip
        assert p.angles[d, 3] == ratio * pip
    assert p.angle("index.dip_flex") == ratio * 0.9
    assert p.angle("index.mcp_abd") == 0.1


def test_default_coupling_and_hand_ratio() -> None:
    p = Posture.from_angles(index=(0.0, 0.0, 0.6))
    assert p.angle("index.dip_flex") == pytest.approx(0.4, abs=1e-15)
    hand = HandModel.preset("p50-male", dip_pip_ratio=0.5)
    assert hand.dip_pip_ratio == 0.5
    q = Posture.from_angles(index=(0.0, 0.0, 0.6), dip_pip_ratio=hand.dip_pip_ratio)
    assert q.angle("index.dip_flex") == 0.3


def test_relaxed_and_open() -> None:
    relaxed = Posture.relaxed()
    for d in range(1, 5):
        np.testing.assert_allclose(relaxed.angles[d], np.array([0, 45, 30, 20]) * DEG)
    assert np.all(relaxed.angles[0] == 0.0)
    assert np.all(Posture.open().angles == 0.0)
    # the notes' rest posture is consistent with the 2/3 coupling
    assert relaxed.angles[1, 3] == pytest.approx(2 / 3 * relaxed.angles[1, 2])
    male = HandModel.preset("p50-male")
    assert relaxed.within_limits(male) and Posture.open().within_limits(male)


def test_limits_clamp_and_violations(male: Any) -> None:
    bad = Posture.open().with_angles(
        {"index.pip_flex": 2.5, "little.mcp_abd": -1.0, "thumb.ip_flex": -0.5}
    )
    assert not bad.within_limits(male)
    assert bad.violations(male) == ["thumb.ip_flex", "index.pip_flex", "little.mcp_abd"]
    fixed = bad.clamped(male)
    assert fixed.within_limits(male) and fixed.violations(male) == []
    assert fixed.angle("index.pip_flex") == 110 * DEG
    assert fixed.angle("little.mcp_abd") == -25 * DEG
    assert fixed.angle("thumb.ip_flex") == -15 * DEG
    # angles already in range are untouched
    inside = Posture.relaxed()
    assert inside.clamped(male) == inside
    # each bound is inclusive; tolerance widens it
    at_upper = Posture(angles=male.upper)
    assert at_upper.within_limits(male)
    just_over = Posture(angles=male.upper + 1e-9)
    assert len(just_over.violations(male)) == 20
    assert just_over.within_limits(male, tolerance=1e-8)


def test_coupling_beyond_dip_limit_is_a_violation(male: Any) -> None:
    p = Posture.from_angles(index=(0.0, 0.0, 100 * DEG), dip_pip_ratio=1.0)
    assert p.violations(male) == ["index.dip_flex"]
    assert p.clamped(male).angle("index.dip_flex") == 90 * DEG


def test_posture_is_frozen_and_copies() -> None:
    a = np.zeros((5, 4))
    p = Posture(angles=a)
    a[0, 0] = 1.0
    assert p.angles[0, 0] == 0.0
    with pytest.raises(ValueError):
        p.angles[0, 0] = 2.0
    with pytest.raises(AttributeError):
        p.angles = np.ones((5, 4))
    assert hash(p) == hash(Posture.open()) and p == Posture.open()
    assert p != Posture.relaxed()


# --------------------------------------------------------------------------------------
# Left hand, thumb
# --------------------------------------------------------------------------------------


def test_left_is_the_mirror_of_right() -> None:
    right = HandModel.preset("p50-female")
    left = HandModel.preset("p50-female", side="left")
    assert left.mirror and not right.mirror
    np.testing.assert_array_equal(left.lengths, right.lengths)
    np.testing.assert_array_equal(left.radii, right.radii)
    rng = np.random.default_rng(3)
    mirror = np.array([1.0, -1.0, 1.0])
    for _ in range(5):
        posture = Posture(angles=rng.uniform(right.lower, right.upper))
        for (nr, r0, r1, rr), (nl, l0, l1, rl) in zip(
            forward_kinematics(right, posture), forward_kinematics(left, posture), strict=True
        ):
            assert nr == nl and rr == rl
            np.testing.assert_array_equal(l0, r0 * mirror)
            np.testing.assert_array_equal(l1, r1 * mirror)
    # the left thumb is on -y
    assert joint_positions(left, Posture.open())[0, 0, 1] < 0


def test_left_mirror_happens_before_the_wrist_transform() -> None:
    left = HandModel.preset("p50-male", side="left")
    wrist = np.eye(4)
    wrist[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    wrist[:3, 3] = [1.0, 2.0, 3.0]
    local = joint_positions(left, Posture.relaxed())
    world = joint_positions(left, Posture.relaxed(), wrist)
    np.testing.assert_allclose(world, local @ wrist[:3, :3].T + wrist[:3, 3], atol=1e-15)


def test_thumb_opposition(male: Any) -> None:
    rest = joint_positions(male, Posture.open())[0, 3]
    hb = male.hand_breadth_m
    palm_front = -max(male.palm_capsules()[1])
    # at rest: distal, radial of the index MCP, in front of the palm
    assert rest[0] > male.origins[1, 0] and rest[1] > male.origins[1, 1] and rest[2] < palm_front
    previous = rest
    for k in range(1, 6):  # flex CMC, MCP and IP together, up to 45 / 60 / 75 deg
        f = k / 5
        p = Posture.from_angles(thumb=(0.0, f * 45 * DEG, f * 60 * DEG, f * 75 * DEG))
        tip = joint_positions(male, p)[0, 3]
        assert tip[1] < previous[1]  # towards the little finger
        assert tip[2] < palm_front  # stays in front of the palm
        previous = tip
    assert previous[1] < -0.3 * hb  # across the palm, ulnar of the middle axis
    # CMC flexion alone already swings the thumb ulnar and palmar
    cmc = joint_positions(male, Posture.from_angles(thumb=(0.0, 0.5, 0.0, 0.0)))[0, 3]
    assert cmc[1] < rest[1] and cmc[2] < rest[2]
    # positive CMC abduction lifts it away from the palm (palmar abduction)
    abd = joint_positions(male, Posture.from_angles(thumb=(0.5, 0.0, 0.0, 0.0)))[0, 3]
    assert abd[2] < rest[2]


def test_thumb_can_meet_the_index_tip(male: Any) -> None:
    """A pinch exists inside the limits: some thumb posture puts the two tip capsule ends
    within the sum of their radii of each other (coarse grid search)."""
    index_tip = joint_positions(male, Posture.from_angles(index=(0, 45 * DEG, 60 * DEG)))[1, 3]
    grid = np.linspace(0.0, 1.0, 9)
    lo, hi = male.lower[0], male.upper[0]
    best = math.inf
    for a in (0.0, 0.3):
        for f1 in grid:
            for f2 in grid:
                for f3 in (0.0, 0.3, 0.6):
                    angles = np.zeros((5, 4))
                    angles[0] = [a, lo[1] + f1 * (hi[1] - lo[1]), lo[2] + f2 * (hi[2] - lo[2]),
                                 f3]  # fmt: skip
                    tip = joint_positions(male, Posture(angles=angles))[0, 3]
                    best = min(best, float(np.linalg.norm(tip - index_tip)))
    assert best < male.radii[0, 2] + male.radii[1, 2]


# --------------------------------------------------------------------------------------
# JSON
# --------------------------------------------------------------------------------------


def test_posture_json_round_trip() -> None:
    rng = np.random.default_rng(11)
    p = Posture(angles=rng.normal(size=(5, 4)))
    text = p.to_json()
    doc = json.loads(text)
    assert doc["format"] == "handhold.posture" and doc["units"] == "rad"
    assert list(doc["angles"]) == list(hm.JOINT_NAMES)
    assert list(doc["angles"])[:5] == [
        "thumb.cmc_abd", "thumb.cmc_flex", "thumb.mcp_flex", "thumb.ip_flex", "index.mcp_abd",
    ]  # fmt: skip
    q = Posture.from_json(text)
    assert q == p
    np.testing.assert_array_equal(q.angles, p.angles)


@pytest.mark.parametrize("side", ["right", "left"])
def test_hand_json_round_trip(side: str) -> None:
    hand = HandModel.from_anthropometry(
        hand_length_m=0.1873, hand_breadth_m=0.0811, side=side, dip_pip_ratio=0.55
    )
    again = HandModel.from_json(hand.to_json())
    assert again == hand
    for key, value in hand.to_arrays().items():
        np.testing.assert_array_equal(again.to_arrays()[key], value)


def test_hand_json_is_the_fields_of_the_model() -> None:
    """The JSON is written and read from the dataclass fields (one place per parameter):
    every field, in declaration order, after the format and version."""
    hand = HandModel.preset("p50-female", side="left", dip_pip_ratio=0.5)
    assert hand.to_json() == (
        '{"format": "handhold.hand", "version": 1, "hand_length_m": 0.18, '
        '"hand_breadth_m": 0.078, "side": "left", "dip_pip_ratio": 0.5}'
    )
    assert list(json.loads(hand.to_json()))[2:] == [f.name for f in fields(HandModel)]
    # The constructors pass every other field through, checked as by the constructor.
    with pytest.raises(ValueError) as excinfo:
        HandModel.preset("p50-male", dip_pip_ratio=2.0)
    assert _error(excinfo) == "dip_pip_ratio must be between 0.0 and 1.0, got 2.0"
    with pytest.raises(TypeError, match="unexpected keyword argument 'colour'"):
        HandModel.from_anthropometry(hand_length_m=0.18, hand_breadth_m=0.08, colour="blue")


# --------------------------------------------------------------------------------------
# Validation messages
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"hand_length_m": -0.19}, "hand_length_m must be positive, got -0.19"),
        ({"hand_length_m": 0.0}, "hand_length_m must be positive, got 0.0"),
        ({"hand_breadth_m": -1}, "hand_breadth_m must be positive, got -1.0"),
        ({"hand_length_m": math.nan}, "hand_length_m must be finite, got nan"),
        ({"hand_breadth_m": math.inf}, "hand_breadth_m must be finite, got inf"),
        ({"hand_length_m": "0.19"}, "hand_length_m must be a real number, got str"),
        ({"hand_length_m": True}, "hand_length_m must be a real number, got bool"),
        ({"hand_length_m": None}, "hand_length_m must be a real number, got NoneType"),
        (
            {"hand_length_m": 0.05},
            "hand_length_m must be between 0.1 and 0.3 m for a plausible hand, got 0.05",
        ),
        (
            {"hand_length_m": 0.31},
            "hand_length_m must be between 0.1 and 0.3 m for a plausible hand, got 0.31",
        ),
        (
            {"hand_length_m": 193},
            "hand_length_m must be between 0.1 and 0.3 m for a plausible hand, got 193.0 "
            "(values are in metres, not millimetres)",
        ),
        (
            {"hand_breadth_m": 0.04},
            "hand_breadth_m must be between 0.05 and 0.15 m for a plausible hand, got 0.04",
        ),
        (
            {"hand_breadth_m": 0.2},
            "hand_breadth_m must be between 0.05 and 0.15 m for a plausible hand, got 0.2",
        ),
        ({"side": "up"}, "side must be 'right' or 'left', got 'up'"),
        ({"side": "Right"}, "side must be 'right' or 'left', got 'Right'"),
        ({"dip_pip_ratio": 1.5}, "dip_pip_ratio must be between 0.0 and 1.0, got 1.5"),
        ({"dip_pip_ratio": -0.1}, "dip_pip_ratio must be between 0.0 and 1.0, got -0.1"),
        ({"dip_pip_ratio": math.nan}, "dip_pip_ratio must be finite, got nan"),
    ],
)
def test_bad_anthropometry(kwargs: dict[str, Any], message: str) -> None:
    args: dict[str, Any] = {"hand_length_m": 0.19, "hand_breadth_m": 0.085, **kwargs}
    with pytest.raises(ValueError) as excinfo:
        HandModel.from_anthropometry(**args)
    assert _error(excinfo) == message
    with pytest.raises(ValueError) as excinfo:  # the constructor validates too
        HandModel(**args)
    assert _error(excinfo) == message


def test_sizes_at_the_range_ends_are_accepted() -> None:
    HandModel.from_anthropometry(hand_length_m=0.10, hand_breadth_m=0.05)
    HandModel.from_anthropometry(hand_length_m=0.30, hand_breadth_m=0.15, dip_pip_ratio=1)
    hand = HandModel.from_anthropometry(hand_length_m=np.float32(0.2), hand_breadth_m=0.09)
    assert type(hand.hand_length_m) is float


def test_keyword_only() -> None:
    with pytest.raises(TypeError):
        HandModel.from_anthropometry(0.19, 0.085)
    with pytest.raises(TypeError):
        HandModel(0.19, 0.085)


def test_bad_preset() -> None:
    with pytest.raises(ValueError) as excinfo:
        HandModel.preset("p99-male")
    assert _error(excinfo) == (
        "unknown hand preset 'p99-male'; choose one of 'p5-female', 'p50-female', "
        "'p50-male', 'p95-male'"
    )


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (
            lambda: Posture(angles=np.zeros((4, 5))),
            "angles must have shape (5, 4) (digits thumb, index, middle, ring, little x angles "
            "abd, flex1, flex2, flex3), got (4, 5)",
        ),
        (
            lambda: Posture(angles=np.where(np.eye(5, 4) > 0, np.nan, 0.0)),
            "angles must be finite; not finite: thumb.cmc_abd, index.mcp_flex, "
            "middle.pip_flex, ring.dip_flex",
        ),
        (
            lambda: Posture.from_angles(index=(0.0, 0.1, 0.2, 0.3)),
            "index needs 3 angles (mcp_abd, mcp_flex, pip_flex), got 4",
        ),
        (
            lambda: Posture.from_angles(thumb=(0.0, 0.1)),
            "thumb needs 4 angles (cmc_abd, cmc_flex, mcp_flex, ip_flex), got 2",
        ),
        (
            lambda: Posture.from_angles(ring=(0.0, math.nan, 0.0)),
            "ring.mcp_flex must be finite, got nan",
        ),
        (
            lambda: Posture.from_angles(thumb=(0.0, 0.1, "0.2", 0.0)),
            "thumb.mcp_flex must be a real number, got str",
        ),
        (
            lambda: Posture.from_angles(dip_pip_ratio=2.0),
            "dip_pip_ratio must be between 0.0 and 1.0, got 2.0",
        ),
        (
            lambda: Posture.open().angle("index.pip"),
            "unknown joint 'index.pip'; names are <digit>.<joint>, e.g. 'index.pip_flex'",
        ),
        (
            lambda: Posture.open().with_angles({"thumb.ip": 0.1}),
            "unknown joint 'thumb.ip'; names are <digit>.<joint>, e.g. 'index.pip_flex'",
        ),
        (
            lambda: Posture.open().with_angles({"thumb.ip_flex": math.inf}),
            "thumb.ip_flex must be finite, got inf",
        ),
    ],
)
def test_bad_posture(call: Any, message: str) -> None:
    with pytest.raises(ValueError) as excinfo:
        call()
    assert _error(excinfo) == message


def _posture_doc(**changes: Any) -> str:
    doc = json.loads(Posture.relaxed().to_json())
    doc.update(changes)
    return json.dumps(doc)


def _angles_with(**changes: Any) -> dict[str, Any]:
    angles: dict[str, Any] = json.loads(Posture.relaxed().to_json())["angles"]
    angles.update(changes)
    return angles


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{", "posture JSON is not valid JSON: Expecting property name enclosed in double "
              "quotes: line 1 column 2 (char 1)"),
        ("[]", 'posture JSON must be an object with "format": "handhold.posture"'),
        (_posture_doc(format="handhold.hand"),
         'posture JSON must be an object with "format": "handhold.posture"'),
        (_posture_doc(version=2), "posture JSON version 2 is not supported (expected 1)"),
        (_posture_doc(units="deg"), "posture JSON units must be \"rad\", got 'deg'"),
        (_posture_doc(angles=[1, 2]), 'posture JSON "angles" must be an object of name -> radians'),
        (_posture_doc(angles={k: v for k, v in _angles_with().items() if "little" not in k}),
         "posture JSON is missing angles little.mcp_abd, little.mcp_flex, little.pip_flex, "
         "little.dip_flex"),
        (_posture_doc(angles={**_angles_with(), "index.cmc_flex": 0.0}),
         "posture JSON has unknown angles index.cmc_flex"),
        (_posture_doc(angles=_angles_with(**{"ring.pip_flex": "0.5"})),
         "posture JSON angle ring.pip_flex must be a real number, got str"),
        (_posture_doc(angles=_angles_with(**{"ring.pip_flex": None})),
         "posture JSON angle ring.pip_flex must be a real number, got NoneType"),
    ],
)  # fmt: skip
def test_bad_posture_json(text: str, message: str) -> None:
    with pytest.raises(ValueError) as excinfo:
        Posture.from_json(text)
    assert _error(excinfo) == message


def _hand_doc(drop: str | None = None, **changes: Any) -> str:
    doc = json.loads(HandModel.preset("p50-male").to_json())
    doc.update(changes)
    if drop is not None:
        del doc[drop]
    return json.dumps(doc)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("nope", "hand JSON is not valid JSON: Expecting value: line 1 column 1 (char 0)"),
        ('{"format": "handhold.posture", "version": 1}',
         'hand JSON must be an object with "format": "handhold.hand"'),
        (_hand_doc(version="1"), "hand JSON version '1' is not supported (expected 1)"),
        (_hand_doc(drop="side"), "hand JSON is missing side"),
        (_hand_doc(colour="blue"), "hand JSON has unknown keys colour"),
        (_hand_doc(side="both"), "side must be 'right' or 'left', got 'both'"),
        (_hand_doc(hand_length_m=190),
         "hand_length_m must be between 0.1 and 0.3 m for a plausible hand, got 190.0 "
         "(values are in metres, not millimetres)"),
    ],
)  # fmt: skip
def test_bad_hand_json(text: str, message: str) -> None:
    with pytest.raises(ValueError) as excinfo:
        HandModel.from_json(text)
    assert _error(excinfo) == message


@pytest.mark.parametrize(
    ("wrist", "message"),
    [
        (np.eye(3), "wrist_in_world must be a 4x4 matrix, got shape (3, 3)"),
        (np.full((4, 4), np.nan), "wrist_in_world must be finite"),
        (np.eye(4) * 2.0, "wrist_in_world must be a rigid transform: last row must be 0 0 0 1"),
        (
            np.diag([2.0, 1.0, 1.0, 1.0]),
            "wrist_in_world must be a rigid transform: its 3x3 block must be a rotation "
            "(orthonormal, determinant +1)",
        ),
        (
            np.diag([1.0, -1.0, 1.0, 1.0]),
            "wrist_in_world must be a rigid transform: its 3x3 block must be a rotation "
            "(orthonormal, determinant +1)",
        ),
    ],
)
def test_bad_wrist(male: Any, wrist: Any, message: str) -> None:
    with pytest.raises(ValueError) as excinfo:
        forward_kinematics(male, Posture.open(), wrist)
    assert _error(excinfo) == message
