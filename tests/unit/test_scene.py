"""The scene graph: transforms, animated parts, semantic queries, claims and events."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from handhold import smartobject
from handhold.scene import ClaimError, Scene
from handhold.sim import AnimFinished, AnimStarted, AttribChanged, Claim, ClaimChanged, Clock
from handhold.smartobject import Features, Geometry, Rotate, SmartObject, Translate
from handhold.transforms import (
    quat_from_axis_angle,
    quat_from_matrix,
    quat_multiply,
    quat_slerp,
    quat_to_matrix,
    rigid_inverse,
    transform_matrix,
)
from hypothesis import given, settings
from hypothesis import strategies as st

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def lever() -> SmartObject:
    """An arm pivoting about +Z at (0, 0.1, 0) with a sliding tip 0.2 m out along +X."""
    so = SmartObject("Lever", Geometry("lever.obj"), Features(0, 0, 0.0, ()))
    so.add_node("arm", position=(0.0, 0.1, 0.0))
    so.add_node("tip", parent="arm", position=(0.2, 0.0, 0.0))
    so.add_hand_target("Grip", hand="right", position=(0.2, 0.1, 0.0), node="tip")
    so.add_hand_target("Fixed", hand="left", position=(0.0, 0.0, 0.3))
    so.add_position("OnArm", position=(0.1, 0.1, 0.0), facing=(2.0, 0.0, 0.0), node="arm")
    so.add_position("Front", position=(0.0, 0.0, 0.5), facing=(0.0, 0.0, -1.0))
    so.add_animation("Lift", node="arm", duration_s=2.0, motion=Rotate((0, 0, 1), math.pi / 2))
    so.add_animation("Extend", node="tip", duration_s=1.0, motion=Translate((1, 0, 0), 0.1))
    so.add_slot("user", positions=["Front"], hand_targets=["Grip"])
    so.add_slot("helper", positions=["Front"], hand_targets=["Fixed"])
    so.set_property("material", "steel")
    return so


def position_of(m: np.ndarray) -> list[float]:
    return [round(float(x), 12) + 0.0 for x in m[:3, 3]]


# ---- rotations -------------------------------------------------------------------------

UNIT = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4).filter(
    lambda q: math.sqrt(sum(c * c for c in q)) > 0.1
)


def normalised(q: tuple[float, ...]) -> tuple[float, float, float, float]:
    n = math.sqrt(sum(c * c for c in q))
    x, y, z, w = (c / n for c in q)
    return (x, y, z, w)


@settings(max_examples=200, deadline=None)
@given(UNIT, UNIT)
def test_quaternion_helpers_agree_with_matrices(a: tuple[float, ...], b: tuple[float, ...]) -> None:
    qa, qb = normalised(a), normalised(b)
    ra, rb = quat_to_matrix(qa), quat_to_matrix(qb)
    np.testing.assert_allclose(ra @ ra.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(ra) == pytest.approx(1.0)
    back = quat_from_matrix(ra)
    assert back[3] >= 0
    assert abs(abs(float(np.dot(back, qa))) - 1.0) < 1e-9  # the same rotation (q or -q)
    np.testing.assert_allclose(quat_to_matrix(quat_multiply(qa, qb)), ra @ rb, atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(quat_slerp(qa, qb, 0.0)), ra, atol=1e-9)
    np.testing.assert_allclose(quat_to_matrix(quat_slerp(qa, qb, 1.0)), rb, atol=1e-9)


def test_slerp_halves_the_angle() -> None:
    q = quat_slerp((0, 0, 0, 1), quat_from_axis_angle((0, 1, 0), 1.2), 0.5)
    np.testing.assert_allclose(q, quat_from_axis_angle((0, 1, 0), 0.6), atol=1e-15)
    m = transform_matrix((1, 2, 3), quat_from_axis_angle((0, 0, 1), math.pi / 2))
    assert position_of(m @ transform_matrix((1, 0, 0))) == [1.0, 3.0, 3.0]
    np.testing.assert_allclose(rigid_inverse(m) @ m, np.eye(4), atol=1e-15)
    np.testing.assert_allclose(rigid_inverse(m) @ [1.0, 3.0, 3.0, 1.0], [1, 0, 0, 1], atol=1e-15)


def test_clock_counts_frames_without_drift() -> None:
    clock = Clock()
    for _ in range(60 * 3600):
        clock.tick()
    assert clock.frame == 216000
    assert clock.time_s == 3600.0  # a running sum of 1/60 would be off by ~1e-9
    with pytest.raises(ValueError, match=r"positive number of seconds: 0\.0"):
        Clock(0.0)
    with pytest.raises(ValueError, match="positive number of seconds: nan"):
        Clock(float("nan"))


# ---- transforms and animated parts -----------------------------------------------------


@pytest.fixture
def scene() -> Scene:
    s = Scene()
    s.add_group("room", position=(10.0, 0.0, 0.0))
    s.add_object("lever", lever(), parent="room", position=(1.0, 0.0, 2.0),
                 rotation=quat_from_axis_angle((0, 1, 0), math.pi))  # fmt: skip
    return s


def test_world_frames_compose_parents(scene: Scene) -> None:
    # The object is at (11, 0, 2), turned half a turn about +Y: (x, y, z) -> (-x, y, -z).
    assert position_of(scene.hand_target_in_world("lever", "Grip")) == [10.8, 0.1, 2.0]
    assert position_of(scene.hand_target_in_world("lever", "Fixed")) == [11.0, 0.0, 1.7]
    front = scene.position_in_world("lever", "Front")
    assert front.position.round(12).tolist() == [11.0, 0.0, 1.5]
    assert (front.facing.round(12) + 0.0).tolist() == [0.0, 0.0, 1.0]
    on_arm = scene.position_in_world("lever", "OnArm")
    assert (on_arm.facing.round(12) + 0.0).tolist() == [-1.0, 0.0, 0.0]  # normalised
    scene.set_transform("room", position=(0.0, 0.0, 0.0))
    assert position_of(scene.hand_target_in_world("lever", "Grip")) == [0.8, 0.1, 2.0]
    assert position_of(scene.part_matrix("lever", "tip")) == [0.8, 0.1, 2.0]


def test_hand_targets_follow_animated_parts(scene: Scene) -> None:
    scene.set_transform("lever", rotation=(0, 0, 0, 1))
    scene.set_transform("room", position=(0.0, 0.0, 0.0))
    scene.add_object("still", lever(), position=(0.0, 0.0, 5.0))
    scene.start_animation("lever", "Lift")
    scene.start_animation("lever", "Extend")
    # Grip = pivot (1, 0.1, 2) + R(theta) (0.2 + 0.1 s, 0, 0).
    c = math.cos(math.pi / 4)
    assert position_of(scene.hand_target_in_world("lever", "Grip", t=0.0)) == [1.2, 0.1, 2.0]
    at_1 = scene.hand_target_in_world("lever", "Grip", t=1.0)
    assert at_1[:3, 3] == pytest.approx([1.0 + 0.3 * c, 0.1 + 0.3 * c, 2.0], abs=1e-12)
    np.testing.assert_allclose(at_1[:3, :3], quat_to_matrix(quat_from_axis_angle((0, 0, 1),
                               math.pi / 4)), atol=1e-12)  # fmt: skip
    for t in (2.0, 7.0):  # finished: holds the last pose
        assert position_of(scene.hand_target_in_world("lever", "Grip", t=t)) == [1.0, 0.4, 2.0]
    assert position_of(scene.hand_target_in_world("lever", "Fixed", t=1.0)) == [1.0, 0.0, 2.3]
    on_arm = scene.position_in_world("lever", "OnArm", t=2.0)
    assert (on_arm.facing.round(12) + 0.0).tolist() == [0.0, 1.0, 0.0]
    # The other instance shares the definition but not the animation.
    assert position_of(scene.hand_target_in_world("still", "Grip", t=1.0)) == [0.2, 0.1, 5.0]
    assert scene.animation_progress("lever", "Lift", t=0.5) == 0.25
    assert scene.animation_progress("still", "Lift", t=0.5) is None
    targets = scene.hand_targets("lever", t=2.0)
    assert [(h.name, h.hand) for h in targets] == [("Grip", "right"), ("Fixed", "left")]
    assert targets[0].position.round(12).tolist() == [1.0, 0.4, 2.0]
    assert [h.name for h in scene.hand_targets("lever", hand="left")] == ["Fixed"]


def test_advance_emits_moves_then_ends(scene: Scene) -> None:
    scene.start_animation("lever", "Lift")
    scene.start_animation("lever", "Extend")
    assert [type(e).__name__ for e in scene.events.history] == ["AnimStarted", "AnimStarted"]
    assert scene.advance_to(0.5) == (
        AttribChanged(0.5, "lever", "Grip", "handTarget"),
        AttribChanged(0.5, "lever", "OnArm", "position"),
    )
    assert scene.advance_to(1.5) == (
        AttribChanged(1.5, "lever", "Grip", "handTarget"),
        AttribChanged(1.5, "lever", "OnArm", "position"),
        AnimFinished(1.0, "lever", "Extend"),
    )
    assert scene.advance_to(3.0)[-1] == AnimFinished(2.0, "lever", "Lift")
    assert scene.advance_to(4.0) == ()
    with pytest.raises(ValueError, match=r"time runs forward: the scene is at 4.0 s, asked for"):
        scene.advance_to(3.9)
    scene.start_animation("lever", "Extend")  # again, from its start
    assert scene.events.history[-1] == AnimStarted(4.0, "lever", "Extend")
    # Only the tip moves now: the position on the arm does not.
    assert scene.advance_to(4.5) == (AttribChanged(4.5, "lever", "Grip", "handTarget"),)


def test_figure_5_turn_loop_on_the_example_wheel() -> None:
    wheel = smartobject.load(EXAMPLES / "wheel" / "wheel.xml")
    scene = Scene()
    scene.add_object("Wheel", wheel, position=(0.0, 1.05, 0.0))
    front = scene.position_in_world("Wheel", "FrontPosition")
    assert front.position.round(12).tolist() == [0.0, 0.0, 0.45]
    scene.add_human("Human", position=front.position)
    claim = scene.claim_slot("Human", "Wheel", "operator")
    scene.occupy(claim)
    start = scene.hand_target_in_world("Wheel", "LeftHand")
    scene.start_animation("Wheel", "Turn")
    retargets, t = 0, 0.0
    while t < 10.0:  # Repeat ... Until Event.Is(AnimFinished(Wheel.Turn))
        t += 0.5
        events = scene.advance_to(t)
        retargets += sum(isinstance(e, AttribChanged) and e.attribute == "LeftHand" for e in events)
        if AnimFinished(6.0, "Wheel", "Turn") in events:
            break
    scene.set_attribute("Wheel", "Turned", True)
    assert retargets == 12 and t == 6.0
    assert scene.events.history[-1] == AttribChanged(6.0, "Wheel", "Turned", "property", True)
    # The wheel turns a whole turn clockwise about +Z in 6 s (60 deg/s); the rim's hand
    # targets follow it over their 60 deg re-grip window (within 30 deg either side of
    # where they start), then jump one window back, so they stay on the rim and are back
    # at the start when the turn ends.
    centre = np.array([0.0, 1.05, 0.0])
    rel = start[:3, 3] - centre
    for when in np.arange(0.0, 6.0 + 1e-9, 0.125):
        got = scene.hand_target_in_world("Wheel", "LeftHand", t=float(when))[:3, 3] - centre
        turned = -60.0 * when  # degrees about +Z
        expected = -math.radians((30.0 - turned) % 60.0 - 30.0)
        c, sn = math.cos(expected), math.sin(expected)
        want = np.array([c * rel[0] - sn * rel[1], sn * rel[0] + c * rel[1], rel[2]])
        np.testing.assert_allclose(got, want, atol=1e-12, err_msg=f"t = {when} s")
    end = scene.hand_target_in_world("Wheel", "LeftHand")
    np.testing.assert_allclose(end[:3, 3], start[:3, 3], atol=1e-12)
    scene.release(claim)


# ---- queries on a scene of several objects ----------------------------------------------


@pytest.fixture(scope="module")
def examples() -> dict[str, SmartObject]:
    return {
        name: smartobject.load(EXAMPLES / name / f"{name}.xml")
        for name in ("mug", "wheel", "door_handle", "teapot")
    }


@pytest.fixture
def kitchen(examples: dict[str, SmartObject]) -> Scene:
    s = Scene()
    s.add_group("table", position=(-1.5, 0.75, 0.0))
    s.add_object("mug", examples["mug"], parent="table", position=(0.5, 0.0, 0.0))
    s.add_object("teapot", examples["teapot"], parent="table", position=(-0.5, 0.0, 0.0))
    s.add_object("wheel", examples["wheel"], position=(0.0, 1.05, 0.0))
    s.add_object("door", examples["door_handle"], position=(2.0, 1.0, 0.0))
    return s


def test_objects_with_a_property_or_a_value(kitchen: Scene) -> None:
    assert kitchen.objects_with("material") == ["door", "mug", "teapot", "wheel"]
    assert kitchen.objects_with("material", "steel") == ["wheel"]
    assert kitchen.objects_with("mass") == ["mug", "teapot", "wheel"]
    assert kitchen.objects_with("Contents", "tea") == ["teapot"]
    assert kitchen.objects_with("Turned", True) == []
    kitchen.set_attribute("wheel", "Turned", True)
    assert kitchen.objects_with("Turned", True) == ["wheel"]
    assert kitchen.objects_with("colour") == []
    with pytest.raises(ValueError, match="property 'Turned': expected true or false, got 'yes'"):
        kitchen.set_attribute("wheel", "Turned", "yes")
    # The definition is shared and untouched.
    assert kitchen.instance("wheel").definition.get_property("Turned").value is False


def test_grasp_regions_by_activity_near_a_point_sorted_by_distance(kitchen: Scene) -> None:
    left_of_wheel = (-0.15, 1.14, 0.0)
    hits = kitchen.grasp_regions_near(left_of_wheel)
    assert [(h.object, h.region) for h in hits] == [
        ("wheel", "RimLeft"), ("wheel", "RimRight"), ("mug", "Handle"), ("teapot", "Handle"),
        ("door", "Lever"),
    ]  # fmt: skip
    distances = [h.distance_m for h in hits]
    assert distances == sorted(distances) and distances[0] < 0.05
    assert np.linalg.norm(hits[0].closest_point - left_of_wheel) == pytest.approx(distances[0])
    assert [h.object for h in kitchen.grasp_regions_near(left_of_wheel, activity="pour")] == [
        "teapot"
    ]
    assert [(h.object, h.region) for h in kitchen.grasp_regions_near((0, 0, 0), name="Handle")
            ] == [("mug", "Handle"), ("teapot", "Handle")]  # fmt: skip
    assert [h.region for h in kitchen.grasp_regions_near(left_of_wheel, max_distance_m=0.3)] == [
        "RimLeft",
        "RimRight",
    ]
    assert kitchen.grasp_regions_near(left_of_wheel, activity="fly") == []
    # Half a turn later (3 s of the 6 s Turn) the right rim is where the left one was.
    kitchen.start_animation("wheel", "Turn")
    assert kitchen.grasp_regions_near(left_of_wheel, activity="turn", t=3.0)[0].region == (
        "RimRight"
    )
    line = kitchen.region_centre_line("wheel", "RimLeft", t=3.0)
    centre = kitchen.world_matrix("wheel")[:3, 3]
    rest = kitchen.region_centre_line("wheel", "RimLeft")
    np.testing.assert_allclose(line, (rest - centre) * [-1, -1, 1] + centre, atol=1e-12)


def test_door_handle_press_keyframes_move_the_hand_target(kitchen: Scene) -> None:
    rest = kitchen.hand_target_in_world("door", "RightHand")
    kitchen.start_animation("door", "Press")
    pivot = np.array([2.0, 1.0, 0.0])
    for t, angle in ((0.2, -17.5), (0.4, -35.0), (0.8, -35.0), (1.6, 0.0)):
        m = kitchen.hand_target_in_world("door", "RightHand", t=t)
        turn = quat_to_matrix(quat_from_axis_angle((0, 0, 1), math.radians(angle)))
        np.testing.assert_allclose(m[:3, 3], turn @ (rest[:3, 3] - pivot) + pivot, atol=1e-12)


# ---- claims ------------------------------------------------------------------------------


def test_claim_use_release_life_cycle(kitchen: Scene) -> None:
    seen: list[ClaimChanged] = []
    cancel = kitchen.events.subscribe(seen.append, ClaimChanged)
    claim = kitchen.claim_slot("Bob", "wheel", "operator")
    assert claim == Claim(1, "Bob", "wheel", "slot", "operator")
    assert kitchen.free_slots("wheel") == []
    with pytest.raises(ClaimError) as err:
        kitchen.claim_slot("Ann", "wheel", "operator")
    assert str(err.value) == (
        "slot 'operator' of 'wheel' is already held by 'Bob' (claim 1); wait for its release "
        "or take a free slot: none"
    )
    kitchen.occupy(claim)
    assert kitchen.claim_state(claim) == "occupied"
    with pytest.raises(ClaimError, match=r"^claim 1 \(slot 'operator' of 'wheel' by 'Bob'\) is "
                       r"already in use$"):  # fmt: skip
        kitchen.occupy(claim)
    kitchen.release(claim)
    assert kitchen.free_slots("wheel") == ["operator"]
    assert kitchen.claim_state(claim) == "released"
    with pytest.raises(ClaimError) as err:
        kitchen.release(claim)
    assert str(err.value) == (
        "cannot release claim 1 (slot 'operator' of 'wheel' by 'Bob'): it was already released"
    )
    with pytest.raises(ClaimError, match=r"cannot use claim 1 .* it was already released"):
        kitchen.occupy(claim)
    assert [(e.claim.id, e.old, e.new) for e in seen] == [
        (1, "free", "claimed"), (1, "claimed", "occupied"), (1, "occupied", "free"),
    ]  # fmt: skip
    cancel()
    again = kitchen.claim_slot("Ann", "wheel", "operator")
    assert again.id == 2 and len(seen) == 3
    assert kitchen.holder("wheel", "slot", "operator") == again


def test_hand_target_claims(kitchen: Scene) -> None:
    left = kitchen.claim_hand_target("Bob", "wheel", "LeftHand")
    assert kitchen.free_hand_targets("wheel") == ["RightHand"]
    assert kitchen.free_hand_targets("wheel", hand="left") == []
    with pytest.raises(ClaimError) as err:
        kitchen.claim_hand_target("Ann", "wheel", "LeftHand")
    assert str(err.value) == (
        "hand target 'LeftHand' of 'wheel' is already held by 'Bob' (claim 1); wait for its "
        "release or take a free hand target: RightHand"
    )
    right = kitchen.claim_hand_target("Ann", "wheel", "RightHand")
    mug = kitchen.claim_slot("Bob", "mug", "drinker")
    assert kitchen.claims("Bob") == [left, mug]
    assert kitchen.claims() == [left, right, mug]
    kitchen.release(left)
    assert kitchen.claims("Bob") == [mug]
    with pytest.raises(KeyError, match="no slot 'driver'; expected one of the object's slots: "
                       "operator"):  # fmt: skip
        kitchen.claim_slot("Bob", "wheel", "driver")
    with pytest.raises(KeyError, match="the scene has no smart object 'car'"):
        kitchen.claim_slot("Bob", "car", "driver")
    with pytest.raises(ClaimError, match="does not belong to this scene"):
        Scene().release(right)


def test_event_bus_filters_and_keeps_history(kitchen: Scene) -> None:
    everything: list[object] = []
    anims: list[object] = []
    kitchen.events.subscribe(everything.append)
    kitchen.events.subscribe(anims.append, AnimStarted, AnimFinished)
    kitchen.start_animation("door", "Press")
    kitchen.claim_slot("Bob", "door", "opener")
    kitchen.advance_to(2.0)
    assert [type(e).__name__ for e in anims] == ["AnimStarted", "AnimFinished"]
    assert [type(e).__name__ for e in everything] == [
        "AnimStarted", "ClaimChanged", "AttribChanged", "AnimFinished",
    ]  # fmt: skip
    assert kitchen.events.history == tuple(everything)


def test_scene_building_errors() -> None:
    s = Scene()
    s.add_human("Bob")
    with pytest.raises(ValueError, match="the scene already has a node 'Bob'; names are unique"):
        s.add_group("Bob")
    with pytest.raises(KeyError, match="parent 'room' of 'cup' is not in the scene"):
        s.add_object("cup", lever(), parent="room")
    with pytest.raises(ValueError, match="a rotation must be a unit quaternion"):
        s.add_group("g", rotation=(0, 0, 0, 2))
    with pytest.raises(KeyError, match="no animation 'Spin'; expected one of the object's "
                       "animations: Lift, Extend"):  # fmt: skip
        s.add_object("lever", lever())
        s.start_animation("lever", "Spin")
    assert [n.name for n in s.nodes("human")] == ["Bob"]
    assert s.children(None) == ["Bob", "lever"]
    assert [i.name for i in s.instances()] == ["lever"]


@pytest.mark.parametrize(
    ("target", "turned_deg", "expected_deg"),
    [
        # LeftHand: window 60 deg, its rest place in the middle (phase 0.5): it follows
        # the turn (-z: clockwise) to 30 deg, then jumps back to +30 and follows again.
        ("LeftHand", 20.0, -20.0),
        ("LeftHand", 40.0, 20.0),
        ("LeftHand", 100.0, 20.0),
        ("LeftHand", 360.0, 0.0),
        # RightHand: phase 0, its rest place at the window's start.
        ("RightHand", 50.0, -50.0),
        ("RightHand", 70.0, -10.0),
        ("RightHand", 180.0, 0.0),
    ],
)
def test_rim_targets_are_held_hand_over_hand(
    target: str, turned_deg: float, expected_deg: float
) -> None:
    so = smartobject.load(EXAMPLES / "wheel" / "wheel.xml")
    scene = Scene()
    scene.add_object("wheel", so, position=(0.0, 1.05, 0.0))
    scene.start_animation("wheel", "Turn")
    turn = so.animation("Turn")
    t = turned_deg / 360.0 * turn.duration_s  # the full turn at a constant rate
    rest = scene.hand_target_in_world("wheel", target, t=0.0)
    got = scene.hand_target_in_world("wheel", target, t=t)
    want = quat_to_matrix(quat_from_axis_angle((0, 0, 1), math.radians(expected_deg)))
    centre = np.array([0.0, 1.05, 0.0])
    np.testing.assert_allclose(got[:3, 3] - centre, want @ (rest[:3, 3] - centre), atol=1e-9)
    np.testing.assert_allclose(got[:3, :3], want @ rest[:3, :3], atol=1e-9)
    # The wheel itself turns the whole way.
    wheel = scene.part_matrix("wheel", "wheel", t=t)[:3, :3]
    full = quat_to_matrix(quat_from_axis_angle((0, 0, 1), -math.radians(turned_deg)))
    np.testing.assert_allclose(wheel, full, atol=1e-9)


def test_a_regrip_phase_outside_0_1_is_refused(tmp_path: Path) -> None:
    text = (EXAMPLES / "wheel" / "wheel.xml").read_text()
    bad = tmp_path / "wheel.xml"
    bad.write_text(text.replace('regripPhase="0.5"', 'regripPhase="1.5"', 1))
    (tmp_path / "wheel.obj").symlink_to(EXAMPLES / "wheel" / "wheel.obj")
    with pytest.raises(smartobject.SmartObjectError, match=r"wheel\.xml:93:.*regripPhase"):
        smartobject.load(bad)
