"""Virtual humans: body sizes, joint limits, the arm IK, and the simulation's actions.

The scenario tests run the issue's canned scenes (a mug on a table, the paper's wheel)
and check what a person would see go wrong: the hand off its target, a joint beyond its
limit, a stance foot sliding, a walk ending in the wrong place, an impossible reach that
does not say why.
"""

from __future__ import annotations

import itertools
import math
import re
from pathlib import Path

import numpy as np
import pytest
from handhold.human import Human, limit_violations
from handhold.human.body import BODY_JOINTS, HAND_FRAME_IN_BONE, joint_angles
from handhold.human.ik import solve_arms
from handhold.sim import (
    ActionFailed,
    GraspClosed,
    ReachReached,
    Released,
    Simulation,
    WalkReached,
)
from handhold.smartobject.xmlio import load as read
from scipy.spatial.transform import Rotation

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


# ---- the body ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("preset", "stature", "hand_length"),
    [
        ("p5-female", 1.525, 0.165),
        ("p50-female", 1.629, 0.180),
        ("p50-male", 1.756, 0.193),
        ("p95-male", 1.869, 0.210),
    ],
)
def test_presets_scale_the_segments_with_stature(
    preset: str, stature: float, hand_length: float
) -> None:
    body = Human.preset(preset)
    assert body.stature_m == stature and body.hand_length_m == hand_length
    # Drillis & Contini: upper arm 0.186 H, forearm 0.146 H, thigh 0.245 H, shank 0.246 H.
    assert body.upper_arm_m == pytest.approx(0.186 * stature)
    assert body.forearm_m == pytest.approx(0.146 * stature)
    assert body.thigh_m == pytest.approx(0.245 * stature)
    assert body.shank_m == pytest.approx(0.246 * stature)
    m = body.body_matrices(body.rest_pose())
    head = m[BODY_JOINTS.index("head"), 1, 3]
    assert head == pytest.approx(0.89 * stature)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"stature_m": 0.3}, "stature_m must be within [1.0, 2.5] m, got 0.3"),
        ({"stature_m": float("nan")}, "stature_m must be within [1.0, 2.5] m, got nan"),
        ({"stature_m": "tall"}, "stature_m must be a number of metres, got 'tall'"),
    ],
)
def test_bad_statures_are_refused(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match="^" + re.escape(message) + "$"):
        Human.from_anthropometry(**kwargs)  # type: ignore[arg-type]


def test_unknown_preset_names_the_choices() -> None:
    with pytest.raises(
        ValueError, match="unknown body preset 'p99-male'; choose one of 'p5-female'"
    ):
        Human.preset("p99-male")


def test_vrm_bone_names() -> None:
    names = Human.preset("p50-male").joint_names
    for n in (
        "hips",
        "spine",
        "chest",
        "neck",
        "head",
        "leftUpperArm",
        "leftLowerArm",
        "leftHand",
        "leftIndexProximal",
        "rightThumbDistal",
        "leftToes",
        "rightEye",
    ):
        assert n in names
    assert len(set(names)) == len(names)


@pytest.mark.parametrize(
    ("joint", "rotation", "angle", "value_deg"),
    [
        ("leftLowerArm", Rotation.from_euler("y", -60, degrees=True), "flexion", 60.0),
        ("rightLowerArm", Rotation.from_euler("y", 60, degrees=True), "flexion", 60.0),
        ("leftLowerLeg", Rotation.from_euler("x", 45, degrees=True), "flexion", 45.0),
        ("leftUpperLeg", Rotation.from_euler("x", -30, degrees=True), "flexion", 30.0),
        ("spine", Rotation.from_euler("x", 10, degrees=True), "flexion", 10.0),
        # The arm hanging at the side (palm to the thigh) is the humeral zero ...
        ("leftUpperArm", Rotation.from_euler("z", -90, degrees=True), "twist", 0.0),
        # ... and turning it about its own axis (-y) inwards is internal rotation (+).
        (
            "leftUpperArm",
            Rotation.from_euler("y", -30, degrees=True)
            * Rotation.from_euler("z", -90, degrees=True),
            "twist",
            30.0,
        ),
    ],
)
def test_anatomical_angles(joint: str, rotation: Rotation, angle: str, value_deg: float) -> None:
    got = joint_angles(joint, rotation.as_matrix())[angle]
    assert math.degrees(got) == pytest.approx(value_deg, abs=1e-9)


def test_limits_catch_a_hyperextended_knee() -> None:
    body = Human.preset("p50-male")
    pose = body.rest_pose()
    pose.rotations[BODY_JOINTS.index("leftLowerLeg")] = Rotation.from_euler(
        "x", -10, degrees=True
    ).as_matrix()
    assert limit_violations(pose) == ["leftLowerLeg.flexion = -10.00 deg outside [0.0, 135.0]"]


@pytest.mark.parametrize(
    ("a", "b", "radius", "depth"),
    [
        ((0.5, 1.2, -1.0), (0.5, 1.2, 2.0), 0.3, 0.1),  # above the top face, 0.2 m off
        ((2.0, 0.5, 0.5), (1.5, 0.5, 0.5), 0.6, 0.1),  # its end 0.5 m off a side
        ((1.1, 1.1, -3.0), (1.1, 1.1, 3.0), 0.2, 0.2 - math.hypot(0.1, 0.1)),  # an edge
        ((0.5, 0.6, 0.5), (0.5, 0.6, 0.7), 0.05, 0.45),  # inside: 0.4 m from the top
        ((3.0, 3.0, 3.0), (2.0, 4.0, 3.0), 0.5, 0.0),  # clear
        ((-0.5, -1.0, 0.5), (1.5, 3.0, 0.5), 0.01, 0.01 + 1 / 3),  # through it, y = 2x
    ],
)
def test_capsule_in_box_depth_is_exact(
    a: tuple[float, ...], b: tuple[float, ...], radius: float, depth: float
) -> None:
    from handhold.human.capsules import box_penetration

    got = box_penetration(
        np.array([a]), np.array([b]), np.array([radius]), np.zeros((1, 3)), np.ones((1, 3))
    )
    assert got[0] == pytest.approx(depth, abs=1e-6)


def test_a_table_is_its_top_and_four_legs() -> None:
    from handhold.human.walk import Footprint

    boxes = Footprint("t", (-0.4, -0.3), (0.4, 0.3), 0.75).boxes()
    assert len(boxes) == 5 and Footprint("wall", (0, 0), (1, 1)).boxes() == []
    top_lo, top_hi = boxes[0]
    assert top_lo.tolist() == pytest.approx([-0.4, 0.71, -0.3])
    assert top_hi.tolist() == pytest.approx([0.4, 0.75, 0.3])
    assert boxes[1][0].tolist() == pytest.approx([-0.385, 0.0, -0.285])
    assert boxes[1][1].tolist() == pytest.approx([-0.335, 0.71, -0.235])


# ---- the arm solver ---------------------------------------------------------------------


def _forward_target(
    body: Human, side: str, shoulder: Rotation, elbow_deg: float, wrist: Rotation
) -> tuple[np.ndarray, np.ndarray]:
    """A wrist goal made by FK of known angles (in the shoulder frame)."""
    sign = 1.0 if side == "left" else -1.0
    s = shoulder.as_matrix()
    e = Rotation.from_euler("y", -sign * elbow_deg, degrees=True).as_matrix()
    axis = np.array([sign, 0.0, 0.0])
    w = s @ axis * body.upper_arm_m + s @ e @ axis * body.forearm_m
    return w, s @ e @ wrist.as_matrix()


@pytest.mark.parametrize("side", ["left", "right"])
@pytest.mark.parametrize("seed", range(6))
def test_arm_ik_meets_feasible_targets_exactly(side: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    body = Human.preset("p50-female")
    sign = 1.0 if side == "left" else -1.0
    shoulder = Rotation.from_euler(
        "yz", [sign * rng.uniform(-80, -20), sign * rng.uniform(-70, 10)], degrees=True
    )
    wrist = Rotation.from_euler("xz", [rng.uniform(-40, 40), rng.uniform(-30, 30)], degrees=True)
    w, hand = _forward_target(body, side, shoulder, rng.uniform(20, 120), wrist)
    sol = solve_arms(
        upper_m=[body.upper_arm_m],
        lower_m=[body.forearm_m],
        right=[side == "right"],
        wrist_in_shoulder=[w],
        hand_in_shoulder=[hand],
    )
    assert sol.error == [None]
    s, e, wr = sol.shoulder[0], sol.elbow[0], sol.wrist[0]
    axis = np.array([sign, 0.0, 0.0])
    got = s @ axis * body.upper_arm_m + s @ e @ axis * body.forearm_m
    assert np.linalg.norm(got - w) < 1e-9
    err = Rotation.from_matrix((s @ e @ wr).T @ hand).magnitude()
    assert err < 1e-6 and sol.orientation_error[0] == 0.0
    names = [f"{side}UpperArm", f"{side}LowerArm", f"{side}Hand"]
    pose = body.rest_pose()
    for n, r in zip(names, (s, e, wr), strict=True):
        pose.rotations[BODY_JOINTS.index(n)] = r
    assert [v for v in limit_violations(pose) if side in v.lower()] == []


def test_swivel_stays_continuous_along_a_moving_target() -> None:
    body = Human.preset("p50-male")
    hint = math.nan
    last = None
    for k in range(60):
        a = k / 59 * math.pi / 2
        w = np.array([0.15 + 0.1 * math.cos(a), -0.25, 0.35 + 0.1 * math.sin(a)])
        sol = solve_arms(
            upper_m=[body.upper_arm_m],
            lower_m=[body.forearm_m],
            right=[False],
            wrist_in_shoulder=[w],
            hand_in_shoulder=[Rotation.from_euler("y", -60, degrees=True).as_matrix()],
            swivel_hint=[hint],
        )
        assert sol.error == [None]
        hint = float(sol.swivel[0])
        if last is not None:
            assert abs(hint - last) < math.radians(5)
        last = hint


# ---- the simulation: the mug -----------------------------------------------------------


# Scenarios 1 and 2 for the three bodies (3: the p5 female and the p95 male).
SCENARIO_BODIES = ["p50-male", "p5-female", "p95-male"]


@pytest.fixture(scope="module", params=SCENARIO_BODIES)
def mug_run(request: pytest.FixtureRequest) -> dict[str, object]:
    return _mug_run(request.param)


def _mug_run(preset: str) -> dict[str, object]:
    from handhold.human.capsules import environment_penetration, self_penetration

    so = read(EXAMPLES / "mug" / "mug.xml")
    sim = Simulation()
    sim.add_object("mug", so, position=(0, 0.75, 0))
    sim.add_obstacle("table", min_xz=(-0.4, -0.3), max_xz=(0.4, 0.3), height_m=0.75)
    boxes = sim.obstacles[0].boxes()
    h = sim.add_human("bob", Human.preset(preset), position=(0.0, 0.0, 4.45), facing=(0, 0, -1))
    out: dict[str, object] = {"sim": sim, "human": h}
    table: list[float] = []
    table_pairs: list[tuple[float, dict[str, float]]] = []
    hand_errors: list[tuple[float, float]] = []
    violations: list[str] = []
    deepest: list[float] = []
    deep_pairs: list[tuple[float, dict[tuple[str, str], float]]] = []
    postures: list[dict[str, float]] = []

    def watch() -> None:
        if h.gait is None:
            postures.append(_posture_now(h))
        for side in ("left", "right"):
            arm = h.arms[side]
            if arm.mode == "hold" and arm.target is not None:
                got, want = h.hand_frame(side), arm.target(sim.time_s)
                hand_errors.append(
                    (
                        float(np.linalg.norm(got[:3, 3] - want[:3, 3])),
                        Rotation.from_matrix(got[:3, :3].T @ want[:3, :3]).magnitude(),
                    )
                )
        violations.extend(limit_violations(h.pose()))
        m = h.body.body_matrices(h.pose(), h.root_matrix())
        deep = self_penetration(h.body.stature_m, m)
        deepest.append(max(deep.values(), default=0.0))
        if deepest[-1] > 0.01:
            deep_pairs.append((sim.time_s, deep))
        env = environment_penetration(h.body.stature_m, m, boxes)
        table.append(max(env.values(), default=0.0))
        if table[-1] > 0.01:
            table_pairs.append((sim.time_s, env))

    def run(handle: object, max_s: float) -> None:
        end = sim.time_s + max_s
        while handle.status == "running" and sim.time_s < end:  # type: ignore[attr-defined]
            sim.step()
            watch()

    out["walk"] = w = h.walk_to(("mug", "Front"))
    run(w, 20)
    out["walk_end"] = (h.root_xz.copy(), h.yaw)
    out["reach"] = r = h.reach("right", ("mug", "RightHand"))
    run(r, 5)
    out["pick"] = g = h.pick_up("right", ("mug", "Handle"))
    run(g, 5)
    out["lifted"] = sim.scene.world_matrix("mug")[:3, 3].copy()
    out["put"] = p = h.put_down("right", (0.0, 0.75, 0.0))
    run(p, 5)
    out["placed"] = sim.scene.world_matrix("mug")[:3, 3].copy()
    out["release"] = h.release("right")
    sim.run(sim.time_s + 0.5)
    out["hand_errors"], out["violations"] = hand_errors, violations
    out["deepest"] = max(deepest)
    out["deep_pairs"] = deep_pairs
    out["table_deepest"], out["table_pairs"] = max(table), table_pairs
    out["postures"] = postures
    return out


def _posture_now(h: object) -> dict[str, float]:
    """What a person sees of human ``h``'s posture now: the pelvis's drop below standing
    (m), its forward pitch (hip flexion, deg), the spine's flexion (its three joints,
    deg), and each upper arm's angle from the vertical in the body's sagittal plane (deg,
    + forward)."""
    rot = h.rotations  # type: ignore[attr-defined]
    m = h.body.body_matrices(h.pose(), h.root_matrix())  # type: ignore[attr-defined]
    inv = np.linalg.inv(h.root_matrix())  # type: ignore[attr-defined]
    hips = rot[BODY_JOINTS.index("hips")]
    out = {
        "drop": float(h.body.offsets[0][1] - (inv @ m[0, :, 3])[1]),  # type: ignore[attr-defined]
        "hip": math.degrees(math.atan2(hips[2, 1], hips[1, 1])),
        "spine": sum(
            math.degrees(joint_angles(n, rot[BODY_JOINTS.index(n)])["flexion"])
            for n in ("spine", "chest", "upperChest")
        ),
    }
    for side, sign in (("left", 1.0), ("right", -1.0)):
        j = BODY_JOINTS.index(f"{side}UpperArm")
        d = inv[:3, :3] @ m[j, :3, :3] @ np.array([sign, 0.0, 0.0])
        out[f"{side}_arm"] = math.degrees(math.atan2(d[2], -d[1]))
        out[f"{side}_rest"] = float(h.arms[side].mode == "rest")  # type: ignore[attr-defined]
    return out


def test_mug_every_action_succeeds_in_order(mug_run: dict[str, object]) -> None:
    sim = mug_run["sim"]
    for k in ("walk", "reach", "pick", "put", "release"):
        assert mug_run[k].status == "done", mug_run[k]  # type: ignore[attr-defined]
    kinds = [
        type(e)
        for e in sim.events.history  # type: ignore[attr-defined]
        if isinstance(e, WalkReached | ReachReached | GraspClosed | Released | ActionFailed)
    ]
    assert kinds[0] is WalkReached and ActionFailed not in kinds
    assert kinds.index(GraspClosed) < kinds.index(Released)


def test_mug_walk_ends_on_the_stand_position(mug_run: dict[str, object]) -> None:
    xz, yaw = mug_run["walk_end"]  # type: ignore[misc]
    assert np.linalg.norm(xz - [0.0, 0.55]) <= 0.02
    assert abs(math.remainder(yaw - math.pi, 2 * math.pi)) <= math.radians(5)


def test_mug_is_lifted_and_put_back(mug_run: dict[str, object]) -> None:
    lifted, placed = mug_run["lifted"], mug_run["placed"]
    assert lifted[1] == pytest.approx(0.90, abs=0.002)  # type: ignore[index]
    assert np.linalg.norm(placed - [0.0, 0.75, 0.0]) <= 0.002  # type: ignore[operator]


def test_mug_hand_on_target_and_limits_hold(mug_run: dict[str, object]) -> None:
    errors = np.array(mug_run["hand_errors"])
    assert len(errors) > 10
    assert errors[:, 0].max() <= 0.001 and errors[:, 1].max() <= math.radians(1)
    assert mug_run["violations"] == []


def test_mug_body_capsules_stay_apart(mug_run: dict[str, object]) -> None:
    assert mug_run["deepest"] <= 0.01, mug_run["deep_pairs"][:3]  # type: ignore[index]


def test_mug_body_keeps_out_of_the_table(mug_run: dict[str, object]) -> None:
    # The table's top and legs (Footprint.boxes) against every body capsule but the feet,
    # every frame of the walk, the reach, the lift and the put-down.
    assert mug_run["table_deepest"] <= 0.01, mug_run["table_pairs"][:3]  # type: ignore[index]


@pytest.mark.parametrize("stature_m", [1.52, 1.76, 1.87])
def test_a_steps_trunk_bend_is_the_vectorised_one(stature_m: float) -> None:
    # trunk_bend_one is trunk_bend in plain floats for the per-frame path; the two must
    # not drift apart (both sides of the hips' share knee, upright and a back bend).
    from handhold.human.body import HIP_SHARE_KNEE_RAD, trunk_bend, trunk_bend_one

    leans = [-0.2, 0.0, 0.1, HIP_SHARE_KNEE_RAD, 0.9, math.radians(70.0)]
    pelvis, spine, move = trunk_bend(leans, stature_m)
    for i, lean in enumerate(leans):
        p1, s1, m1 = trunk_bend_one(lean, stature_m)
        assert p1 == pytest.approx(float(pelvis[i]), abs=1e-15)
        assert s1 == pytest.approx(float(spine[i]), abs=1e-15)
        assert m1 == pytest.approx(tuple(move[i]), abs=1e-15)
    # and the bend is all there: the hips' pitch plus the spine's three joints
    assert pelvis + 3 * spine == pytest.approx(leans, abs=1e-15)


# The posture a person takes for a mug on a table at 0.25 m from its edge: a hip hinge,
# the knees barely bent. Before the hip hinge (the trunk bent at the spine only, a knee
# crouch cheap) the pelvis dropped 15.9 / 18.3 / 19.4 cm (p5-f / p50-m / p95-m, 0.10 of
# stature: the deepest crouch allowed), the pelvis did not pitch, and the resting arm,
# fixed to the bent trunk, swung back 20 / 45 / 70 degrees from the vertical.
MUG_DROP_MAX = 0.05  # of stature
HIP_SHARE_MIN = 0.4  # of the trunk's bend, once it bends more than 20 degrees
REST_ARM_MAX_DEG = 5.0  # from the vertical


def test_mug_reach_bends_at_the_hips_not_the_knees(mug_run: dict[str, object]) -> None:
    h, postures = mug_run["human"], mug_run["postures"]
    stature = h.body.stature_m  # type: ignore[attr-defined]
    drop = max(p["drop"] for p in postures)  # type: ignore[attr-defined]
    assert drop <= MUG_DROP_MAX * stature, f"the pelvis dropped {100 * drop:.1f} cm"
    bent = [p for p in postures if p["hip"] + p["spine"] > 20.0]  # type: ignore[attr-defined]
    assert bent, "the trunk never bent for the mug"
    share = min(p["hip"] / (p["hip"] + p["spine"]) for p in bent)
    assert share >= HIP_SHARE_MIN - 1e-9, f"the hips took only {100 * share:.0f} % of the bend"


def test_mug_resting_arm_hangs_while_the_trunk_bends(mug_run: dict[str, object]) -> None:
    postures = mug_run["postures"]
    rest = [p for p in postures if p["left_rest"] and p["hip"] + p["spine"] > 20.0]  # type: ignore[attr-defined]
    assert rest, "the left arm never rested while the trunk bent"
    worst = max(abs(p["left_arm"]) for p in rest)
    assert worst <= REST_ARM_MAX_DEG, f"the resting arm is {worst:.0f} deg off the vertical"


# A person at 0.25 m from a table's edge takes a mug with the trunk bent some 20-35
# degrees. With the mug's hand target level on the upright handle (wristTilt 0: the
# wrist 4 cm over the table, 0.61 m below the p50's shoulder and 0.44 m ahead of it)
# the forearm had to come in nearly level (20 degrees of radial deviation), and the
# trunk bent 56 / 70 / 70 degrees (p5-f / p50-m / p95-m, hips + spine), the head over
# the table. The hand target is now pitched 30 degrees fingers-down on the handle
# (examples/make_examples.py, HANDLE_TILT_CANDIDATES): 40 / 45 / 50.
MUG_TRUNK_BEND_MAX_DEG = 50.0


def test_mug_trunk_bend_is_moderate(mug_run: dict[str, object]) -> None:
    postures = mug_run["postures"]
    bend = max(p["hip"] + p["spine"] for p in postures)  # type: ignore[attr-defined]
    assert bend <= MUG_TRUNK_BEND_MAX_DEG + 1e-6, f"the trunk bent {bend:.0f} deg for the mug"


def test_mug_scenario_ends_standing_upright() -> None:
    # The canned scenario's last frame (the contact sheet's "end"): the trunk straight
    # again and both arms hanging at rest. It used to end 0.5 s after the release, the
    # trunk still bent 40 degrees (it straightens at 60 deg/s from 70).
    from handhold.human.scenarios import run_scenario

    sim = run_scenario("mug", "p50-male")
    h = sim.humans["human"]
    now = _posture_now(h)
    assert abs(now["hip"]) + abs(now["spine"]) < 0.5, now
    assert all(a.mode == "rest" for a in h.arms.values())
    assert max(abs(now["left_arm"]), abs(now["right_arm"])) <= REST_ARM_MAX_DEG, now
    assert np.allclose(sim.frames[-1].humans["human"][2], h.rotations)


# ---- failures say why -------------------------------------------------------------------


def test_unreachable_target_fails_with_the_distance_short() -> None:
    sim = Simulation()
    h = sim.add_human("ann", Human.preset("p5-female"))
    far = np.eye(4)
    far[:3, 3] = (0.0, 1.2, 2.0)
    r = h.reach("right", far)
    assert r.status == "failed"
    assert r.reason is not None and r.reason.startswith("the right hand target is out of reach: ")
    assert "m beyond the arm even with the trunk bent 70 deg (walk closer)" in r.reason
    assert isinstance(sim.events.history[-1], ActionFailed)


def test_a_target_beyond_the_bent_trunk_is_reached_after_a_step() -> None:
    sim = Simulation()
    h = sim.add_human("ann", Human.preset("p50-male"))
    goal = np.eye(4)
    goal[:3, 3] = (0.15, 1.1, 0.95)  # 0.24 m beyond the arm with the trunk bent 70 deg
    goal[:3, :3] = Rotation.from_euler("y", -90, degrees=True).as_matrix()
    r = h.reach("right", goal)
    assert r.status == "running" and h.gait is not None  # stepping first
    sim.run_until(lambda: r.status != "running", max_s=8)
    assert r.status == "done", r.reason
    kinds = [type(e) for e in sim.events.history]
    assert kinds.index(WalkReached) < kinds.index(ReachReached)
    stepped = float(np.linalg.norm(h.root_xz))
    assert 0.3 < stepped <= 0.42 * h.body.stature_m  # at most a stride
    got = h.hand_frame("right")
    assert np.linalg.norm(got[:3, 3] - goal[:3, 3]) <= 0.001
    assert Rotation.from_matrix(got[:3, :3].T @ goal[:3, :3]).magnitude() <= math.radians(1)


def test_blocked_walk_fails_naming_the_obstacle() -> None:
    sim = Simulation()
    sim.add_obstacle("table", min_xz=(-0.5, 1.0), max_xz=(0.5, 2.0))
    h = sim.add_human("ann", Human.preset("p5-female"))
    w = h.walk_to((0.0, 0.0, 1.5))
    assert w.status == "failed"
    assert (
        w.reason == "the goal (0.000, 1.500) is 0.000 m from obstacle 'table'; a walker needs 0.1 m"
    )


@pytest.mark.parametrize(
    ("call", "reason"),
    [
        (lambda h: h.reach("middle", np.eye(4)), "a hand is 'left' or 'right', got 'middle'"),
        (lambda h: h.release("left"), "the left hand holds nothing"),
        (lambda h: h.put_down("left", (0, 0, 0)), "the left hand carries nothing to put down"),
        (
            lambda h: h.walk_to((0, float("nan"), 0)),
            "walk_to needs a finite (x, y, z) point, got (0, nan, 0)",
        ),
    ],
)
def test_bad_actions_fail_at_once_with_a_reason(call: object, reason: str) -> None:
    sim = Simulation()
    h = sim.add_human("ann", Human.preset("p50-female"))
    handle = call(h)  # type: ignore[operator]
    assert (handle.status, handle.reason) == ("failed", reason)


def test_same_inputs_same_frames() -> None:
    def run() -> list[np.ndarray]:
        sim = Simulation()
        h = sim.add_human("ann", Human.preset("p50-female"))
        h.walk_to((1.0, 0.0, 1.5), (1.0, 0.0, 0.0))
        h.look_at((2.0, 1.5, 2.0))
        sim.run(2.0)
        return [f.humans["ann"][2] for f in sim.frames]

    a, b = run(), run()
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_hand_frame_constant_is_a_rotation() -> None:
    for m in HAND_FRAME_IN_BONE.values():
        assert np.allclose(m @ m.T, np.eye(3)) and np.linalg.det(m) == pytest.approx(1.0)


# ---- walking ----------------------------------------------------------------------------


@pytest.mark.parametrize("preset", ["p5-female", "p95-male"])
def test_walk_around_a_table_plants_feet_and_ends_on_the_mark(preset: str) -> None:
    from handhold.human.capsules import self_penetration

    sim = Simulation()
    sim.add_obstacle("table", min_xz=(-0.5, 1.0), max_xz=(0.5, 1.6))
    h = sim.add_human("w", Human.preset(preset))
    goal, facing = np.array([0.3, 0.0, 2.4]), np.array([-1.0, 0.0, 0.0])
    walk = h.walk_to(goal, facing)
    toes = [BODY_JOINTS.index("leftToes"), BODY_JOINTS.index("rightToes")]
    planted: list[dict[int, np.ndarray]] = [{}, {}]
    slide, deepest, legs, path = 0.0, 0.0, 0.0, []
    violations: list[str] = []
    while walk.status == "running" and sim.time_s < 30:
        sim.step()
        m = h.body.body_matrices(h.pose(), h.root_matrix())
        path.append(h.root_xz.copy())
        for s in (0, 1):
            p = m[toes[s], :3, 3]
            if h.stance[s]:
                key = 0
                start = planted[s].setdefault(key, p.copy())
                slide = max(slide, float(np.linalg.norm(p - start)))
            else:
                planted[s].clear()
        for pair, depth in self_penetration(h.body.stature_m, m).items():
            if "Leg" in pair[0] or "Foot" in pair[0]:
                legs = max(legs, depth)
            else:
                deepest = max(deepest, depth)
        violations += limit_violations(h.pose())
    assert walk.status == "done"
    assert slide <= 0.005
    assert np.linalg.norm(h.root_xz - goal[[0, 2]]) <= 0.02
    assert abs(
        math.remainder(h.yaw - math.atan2(facing[0], facing[2]), 2 * math.pi)
    ) <= math.radians(5)
    assert h.stance.all()
    assert deepest <= 0.01 and violations == []
    assert legs <= 0.01  # the path's sharp corners are turned in pivot steps
    # It went round the table (grown by the walker's radius), not through it.
    pts = np.array(path)
    inside = (np.abs(pts[:, 0]) < 0.5) & (pts[:, 1] > 1.0) & (pts[:, 1] < 1.6)
    assert not inside.any()


def _leg_gap(h: object) -> float:
    """The least distance (m) between a left leg capsule and a right one (thigh, shank,
    foot; negative: they overlap)."""
    from handhold.capsule import segment_distances
    from handhold.human.capsules import SELF_COLLISION_PAIRS, body_capsules

    legs = [p for p in SELF_COLLISION_PAIRS if p[0].startswith("left") and "Arm" not in p[0]]
    m = h.body.body_matrices(h.pose(), h.root_matrix())  # type: ignore[attr-defined]
    names, a, b, r = body_capsules(h.body.stature_m, m)  # type: ignore[attr-defined]
    i = [names.index(p) for p, _ in legs]
    j = [names.index(q) for _, q in legs]
    d = segment_distances(np.stack([a[i], b[i]], 1), np.stack([a[j], b[j]], 1))[0]
    return float(np.min(np.asarray(d) - r[i] - r[j]))


@pytest.mark.parametrize("preset", SCENARIO_BODIES)
@pytest.mark.parametrize(
    ("path", "facing"),
    [
        ([(0.0, 0.0), (0.0, 1.5), (1.5, 1.5)], (1.0, 0.0, 0.0)),  # a 90 degree corner
        ([(0.0, 0.0), (0.0, 1.5), (0.3, 0.0)], (1.0, 0.0, 0.0)),  # a 169 degree hairpin
        ([(0.0, 0.0), (0.0, 0.0)], (0.0, 0.0, -1.0)),  # a half turn on the spot
        ([(0.0, 0.0), (0.0, 0.0)], (1.0, 0.0, 0.0)),  # a quarter turn on the spot, left
    ],
    ids=["corner", "hairpin", "half-turn", "quarter-turn"],
)
def test_sharp_turns_are_pivot_steps_the_legs_never_cross(
    preset: str,
    path: list[tuple[float, float]],
    facing: tuple[float, float, float],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import handhold.human.agent as agent

    monkeypatch.setattr(agent, "plan_path", lambda *a, **k: np.array(path))
    sim = Simulation()
    h = sim.add_human("w", Human.preset(preset))
    walk = h.walk_to((path[-1][0], 0.0, path[-1][1]), facing)
    toes = [BODY_JOINTS.index("leftToes"), BODY_JOINTS.index("rightToes")]
    planted: list[np.ndarray | None] = [None, None]
    gap, slide = math.inf, 0.0
    while walk.status == "running" and sim.time_s < 30:
        sim.step()
        gap = min(gap, _leg_gap(h))
        m = h.body.body_matrices(h.pose(), h.root_matrix())
        for s in (0, 1):
            if not h.stance[s]:
                planted[s] = None
                continue
            start = planted[s] = m[toes[s], :3, 3].copy() if planted[s] is None else planted[s]
            slide = max(slide, float(np.linalg.norm(m[toes[s], :3, 3] - start)))
    assert walk.status == "done"
    assert gap > 0.0 and slide <= 0.005
    assert np.linalg.norm(h.root_xz - path[-1]) <= 0.02
    want = math.atan2(facing[0], facing[2])
    assert abs(math.remainder(h.yaw - want, 2 * math.pi)) <= math.radians(5)


def test_pieces_of_a_path_at_its_sharp_corners() -> None:
    from handhold.human.walk import split_at_corners

    path = np.array([[0.0, 0.0], [0.0, 1.0], [0.3, 1.9], [1.3, 1.9], [1.3, 0.0]])
    # 18 deg at (0, 1) is walked through; 72 and 90 deg are pivots.
    pieces = split_at_corners(path)
    assert [p.tolist() for p in pieces] == [
        [[0.0, 0.0], [0.0, 1.0], [0.3, 1.9]],
        [[0.3, 1.9], [1.3, 1.9]],
        [[1.3, 1.9], [1.3, 0.0]],
    ]


# ---- the wheel: both hands follow the turning rim ---------------------------------------


def _wheel_run(preset: str) -> dict[str, object]:
    from handhold.human.capsules import self_penetration

    so = read(EXAMPLES / "wheel" / "wheel.xml")
    sim = Simulation()
    sim.add_object("wheel", so, position=(0, 1.05, 0))
    h = sim.add_human("op", Human.preset(preset), position=(1.2, 0.0, 2.5), facing=(0, 0, -1))
    w = h.walk_to(("wheel", "FrontPosition"))
    sim.run_until(lambda: w.status != "running", max_s=20)
    grips = [h.grasp("left", ("wheel", "RimLeft")), h.grasp("right", ("wheel", "RimRight"))]
    sim.run_until(lambda: all(g.status != "running" for g in grips), max_s=6)
    # Where each hand's grip (the tube's axis in the hand) lies on the rim before it turns.
    on_rim = 0.0
    for side, region in (("left", "RimLeft"), ("right", "RimRight")):
        grip = h.arms[side].grip
        assert grip is not None, f"the {side} hand holds no tube"
        line = sim.scene.region_centre_line("wheel", region)
        p = h.arms[side].target(sim.time_s)  # type: ignore[misc]
        point = p[:3, :3] @ grip.point + p[:3, 3]
        on_rim = max(on_rim, _to_polyline(point, line))
    sim.scene.start_animation("wheel", "Turn")
    worst, deepest, held, regrips, drop = 0.0, 0.0, 0, 0, 0.0
    grip_worst, off_worst, roll_outside = 0.0, 0.0, 0.0
    modes = {"left": "hold", "right": "hold"}
    violations: list[str] = []
    for _ in range(round(so.animation("Turn").duration_s / sim.clock.step_s)):
        sim.step()
        m = h.body.body_matrices(h.pose(), h.root_matrix())
        for side in ("left", "right"):
            mode = "regrip" if h.arms[side].regrip else h.arms[side].mode
            regrips += modes[side] == "hold" and mode == "regrip"
            modes[side] = mode
            if mode != "hold":
                continue  # re-gripping: letting go and taking hold one window back
            held += 1
            arm = h.arms[side]
            got = m[BODY_JOINTS.index(f"{side}Hand")]
            wrist = h._held_frame(side, sim.time_s)  # the target turned by the hand's roll
            worst = max(worst, float(np.linalg.norm(got[:3, 3] - wrist[:3, 3])))
            # Against the unturned target: the grip point stays on the rim, the hand turns
            # only about the rim's tangent there, within the grip's roll range.
            want = arm.target(sim.time_s)  # type: ignore[misc]
            assert arm.grip is not None
            g = arm.grip.point
            grip_worst = max(
                grip_worst,
                float(
                    np.linalg.norm(got[:3, :3] @ g + got[:3, 3] - want[:3, :3] @ g - want[:3, 3])
                ),
            )
            turn = Rotation.from_matrix(got[:3, :3] @ want[:3, :3].T).as_rotvec()
            tangent = want[:3, :3] @ arm.grip.axis
            roll = float(turn @ tangent)
            off_worst = max(off_worst, float(np.linalg.norm(turn - roll * tangent)))
            lo, hi = arm.grip.roll_range_rad
            roll_outside = max(roll_outside, lo - roll, roll - hi)
        assert any(v == "hold" for v in modes.values()), "both hands let go of the rim"
        drop = max(drop, _posture_now(h)["drop"])
        deepest = max([deepest, *self_penetration(h.body.stature_m, m).values()])
        violations += limit_violations(h.pose())
    return {
        "sim": sim,
        "grips": grips,
        "worst": worst,
        "deepest": deepest,
        "violations": violations,
        "held": held,
        "regrips": regrips,
        "on_rim": on_rim,
        "grip": grip_worst,
        "off_axis": off_worst,
        "roll_outside": roll_outside,
        "drop": drop,
    }


def _to_polyline(point: np.ndarray, line: np.ndarray) -> float:
    """Distance (m) from ``point`` (3,) to the polyline ``line`` (k, 3)."""
    a, b = line[:-1], line[1:]
    u = np.clip(np.einsum("ij,ij->i", point - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
    return float(np.min(np.linalg.norm(a + u[:, None] * (b - a) - point, axis=1)))


@pytest.fixture(scope="module", params=SCENARIO_BODIES)
def wheel_run(request: pytest.FixtureRequest) -> dict[str, object]:
    return _wheel_run(request.param)


def test_wheel_hands_follow_the_turn(wheel_run: dict[str, object]) -> None:
    sim = wheel_run["sim"]
    assert [g.status for g in wheel_run["grips"]] == ["done", "done"]  # type: ignore[attr-defined]
    assert sim.scene.animation_progress("wheel", "Turn") == pytest.approx(1.0)  # type: ignore[attr-defined]
    # The full turn (360 deg in 6 s) hand over hand: each hand re-grips every 60 deg of
    # the turn (6 times), one hand always on the rim, held within 5 mm every frame.
    assert wheel_run["regrips"] == 12
    assert wheel_run["held"] >= 360 * 2 * 0.6  # type: ignore[operator]
    assert wheel_run["worst"] <= 0.005  # type: ignore[operator]
    assert wheel_run["violations"] == []


# A held hand may turn about the rim's tangent only (agent.py, "What a hand holding a
# moving target may do"). Without the roll (the old code) it turned off the tangent by up
# to 5.96 / 12.2 / 7.42 deg (p50-m / p5-f / p95-m) and its grip point left the rim by
# 11 / 20 / 16 mm; with it, 0.69 / 0.33 / 1.09 deg and at most 2.3 mm.
WHEEL_OFF_AXIS_DEG = 1.5
WHEEL_GRIP_M = 0.005


def test_wheel_hands_turn_only_about_the_rim(wheel_run: dict[str, object]) -> None:
    assert wheel_run["on_rim"] <= 0.002  # type: ignore[operator]
    assert math.degrees(wheel_run["off_axis"]) <= WHEEL_OFF_AXIS_DEG  # type: ignore[arg-type]
    assert wheel_run["grip"] <= WHEEL_GRIP_M  # type: ignore[operator]
    assert wheel_run["roll_outside"] <= 1e-6  # type: ignore[operator]


# The wheel's centre is at 1.05 m, between waist and chest: the operator turns it
# standing. Before, the trunk's bend for the rim's low side was costed like a deep knee
# crouch and the pelvis dropped 3.7 / 11.2 / 15.7 cm while the hands held (p5-f / p50-m
# / p95-m).
WHEEL_DROP_MAX = 0.015  # of stature


def test_wheel_operator_stands_upright(wheel_run: dict[str, object]) -> None:
    stature = wheel_run["sim"].humans["op"].body.stature_m  # type: ignore[attr-defined]
    drop = wheel_run["drop"]
    assert drop <= WHEEL_DROP_MAX * stature, f"the pelvis dropped {100 * drop:.1f} cm"  # type: ignore[operator]


def test_a_hand_let_go_returns_its_arm_to_the_side_smoothly() -> None:
    # Walking off after holding a target in front of the chest: the arm comes down to
    # the side over REST_RETURN_S (before: in one frame, 80 degrees) and then hangs
    # ARM_REST_DOWN_RAD from the horizontal, swinging only fore and aft with the gait.
    from handhold.human.agent import ARM_REST_DOWN_RAD, REST_RETURN_S

    sim = Simulation()
    h = sim.add_human("ann", Human.preset("p50-male"), facing=(0, 0, 1))
    target = np.eye(4)
    target[:3, :3] = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    target[:3, 3] = (-0.2, 1.2, 0.45)
    r = h.reach("right", target)
    sim.run_until(lambda: r.status != "running", max_s=3)
    assert r.status == "done", r.reason
    j = BODY_JOINTS.index("rightUpperArm")

    def arm() -> np.ndarray:
        m = h.body.body_matrices(h.pose(), h.root_matrix())
        d = np.linalg.inv(h.root_matrix())[:3, :3] @ m[j, :3, :3] @ np.array([-1.0, 0.0, 0.0])
        return np.asarray(d)

    w = h.walk_to((0.0, 0.0, 2.0))
    dirs = [arm()]
    for _ in range(round(1.5 / sim.clock.step_s)):
        sim.step()
        dirs.append(arm())
    assert w.status == "running"
    steps = [math.degrees(math.acos(np.clip(a @ b, -1, 1))) for a, b in itertools.pairwise(dirs)]
    assert max(steps) <= 5.0, f"the arm jumped {max(steps):.1f} deg in one frame"
    after = dirs[round(REST_RETURN_S / sim.clock.step_s) + 1 :]
    out = [math.degrees(math.asin(-d[0])) for d in after]  # the right arm out to -x
    assert max(abs(o - (90.0 - math.degrees(ARM_REST_DOWN_RAD))) for o in out) <= 0.5


def test_wheel_arms_stay_clear_of_the_body(wheel_run: dict[str, object]) -> None:
    assert wheel_run["deepest"] <= 0.01  # type: ignore[operator]


def test_grasped_mug_is_not_penetrated(mug_run: dict[str, object]) -> None:
    from handhold.hand import forward_kinematics

    sim, h = mug_run["sim"], mug_run["human"]
    result = sim.grasp_for(h.body.right_hand, "mug", "Handle", None)  # type: ignore[attr-defined]
    sdf = sim._sdfs["mug"]  # type: ignore[attr-defined]
    tol = 0.002  # the mug's touch tolerance (mug.xml)
    caps = forward_kinematics(h.body.right_hand, result.posture, result.wrist_in_object)
    u = np.linspace(0.0, 1.0, 9)[:, None]
    depth = max(float(r - sdf.sample(p0 + u * (p1 - p0)).min()) for _, p0, p1, r in caps)
    assert depth <= tol + 0.001


def test_look_tracks_a_moving_point_smoothly_within_limits() -> None:
    from handhold.human.agent import LOOK_MAX_RATE

    sim = Simulation()
    h = sim.add_human("ann", Human.preset("p50-female"))

    def point(t: float) -> np.ndarray:  # a point sweeping from the left to the right
        return np.array([1.5 * math.cos(0.6 * t), 1.5, 2.0])

    look = h.look_at(point)
    gaze, errors = [], []
    for _ in range(240):
        sim.step()
        m = h.body.body_matrices(h.pose(), h.root_matrix())
        eye = m[BODY_JOINTS.index("leftEye")]
        direction = eye[:3, :3] @ [0.0, 0.0, 1.0]
        to = point(sim.time_s) - eye[:3, 3]
        errors.append(math.degrees(math.acos(np.clip(direction @ to / np.linalg.norm(to), -1, 1))))
        gaze.append(h.gaze.copy())
        assert limit_violations(h.pose()) == []
    steps = [float(np.linalg.norm(b - a)) for a, b in itertools.pairwise(gaze)]
    assert max(steps) <= LOOK_MAX_RATE * sim.clock.step_s + 1e-12  # no snapping
    assert max(errors[60:]) < 5.0  # tracked once it caught up
    h.stop_looking()
    assert look.status == "done"


def test_small_and_large_hands_grasp_the_handle_differently(mug_run: dict[str, object]) -> None:
    sim = mug_run["sim"]
    small = sim.grasp_for(Human.preset("p5-female").right_hand, "mug", "Handle", None)  # type: ignore[attr-defined]
    large = sim.grasp_for(Human.preset("p95-male").right_hand, "mug", "Handle", None)  # type: ignore[attr-defined]
    assert small.success and large.success
    assert not np.allclose(small.posture.angles, large.posture.angles, atol=1e-3)
    assert not np.allclose(small.wrist_in_object, large.wrist_in_object, atol=1e-4)


def test_the_scene_node_follows_the_human_that_walks() -> None:
    # Scene queries near a human (FreeSlots(activity, human), HumanPosition) read its scene
    # node: after a walk and a turn it is where the human stands, facing its heading.
    sim = Simulation()
    h = sim.add_human("ann", Human.preset("p50-female"))
    start = sim.scene.world_matrix("ann")[:3, 3].copy()
    w = h.walk_to((1.0, 0.0, 1.5), facing=(1.0, 0.0, 0.0))
    sim.run_until(lambda: w.status != "running", max_s=20.0)
    assert w.status == "done"
    m = sim.scene.world_matrix("ann")
    np.testing.assert_allclose(m, h.root_matrix(), atol=1e-12)
    assert np.linalg.norm(m[:3, 3] - start) > 1.7  # it moved about 1.8 m
    np.testing.assert_allclose(m[:3, 0], (0.0, 0.0, -1.0), atol=0.09)  # facing +x: 5 deg


# ---- reach starts spread over steps -----------------------------------------------------


def _three_reaching(budget: int | None) -> tuple[Simulation, list[object], list[object]]:
    sim = Simulation(record=False, reach_starts_per_step=budget)
    humans, handles = [], []
    for k in range(3):
        h = sim.add_human(f"h{k}", Human.preset("p50-male"), position=(2.0 * k, 0.0, 0.0))
        goal = h.hand_frame("right")
        goal[:3, 3] += h.root_matrix()[:3, :3] @ np.array([0.0, 0.1, 0.15])
        humans.append(h)
        handles.append(h.reach("right", goal))
    return sim, humans, handles


def test_reach_starts_beyond_the_step_budget_wait_for_the_next_steps() -> None:
    sim, humans, handles = _three_reaching(1)
    started = [[h.arms["right"].mode == "reach" for h in humans]]  # type: ignore[attr-defined]
    for _ in range(2):
        sim.step()
        started.append([h.arms["right"].mode == "reach" for h in humans])  # type: ignore[attr-defined]
    assert started == [[True, False, False], [True, True, False], [True, True, True]]
    assert all(r.status == "running" for r in handles)  # type: ignore[attr-defined]
    starts = [h.arms["right"].start_s for h in humans]  # type: ignore[attr-defined]
    assert starts == [0.0, sim.clock.step_s, 2 * sim.clock.step_s]
    sim.run_until(lambda: all(r.status != "running" for r in handles), max_s=4)  # type: ignore[attr-defined]
    assert [r.status for r in handles] == ["done"] * 3  # type: ignore[attr-defined]
    # Without a budget every reach starts when it is called.
    _, humans, _ = _three_reaching(None)
    assert [h.arms["right"].mode for h in humans] == ["reach"] * 3  # type: ignore[attr-defined]


def test_a_waiting_reach_out_of_range_fails_with_its_reason_when_it_starts() -> None:
    sim = Simulation(reach_starts_per_step=1)
    a = sim.add_human("a", Human.preset("p50-male"))
    b = sim.add_human("b", Human.preset("p5-female"), position=(2.0, 0.0, 0.0))
    a.reach("right", a.hand_frame("right"))
    far = np.eye(4)
    far[:3, 3] = (2.0, 1.2, 2.0)
    r = b.reach("right", far)
    assert r.status == "running"
    sim.step()
    assert r.status == "failed" and r.reason is not None
    assert r.reason.startswith("the right hand target is out of reach: ")
    assert any(isinstance(e, ActionFailed) and e.human == "b" for e in sim.events.history)


@pytest.mark.parametrize("bad", [0, -2, 1.5, True, "4"])
def test_reach_starts_per_step_must_be_a_positive_count(bad: object) -> None:
    with pytest.raises(ValueError) as e:
        Simulation(reach_starts_per_step=bad)  # type: ignore[arg-type]
    assert str(e.value) == (
        f"reach_starts_per_step is a whole number of reaches, at least 1, or None; got {bad!r}"
    )
