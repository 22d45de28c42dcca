"""The grasp search on tubes of known radius, the synthetic mug, and every preset hand."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Literal

import numpy as np
import pytest
from handhold import Mesh, analyze, synthetic
from handhold.grasp import (
    GraspParams,
    GraspRegion,
    GraspRequest,
    GraspResult,
    grasp,
    grasp_many,
    measure_against_mesh,
)
from handhold.hand import DIGITS, FINGERS, PRESETS, HandModel
from handhold.realism import (
    cylinder_wrap_angles,
    fingertip_path,
    winding_rad,
    wrap_model_error_deg,
)

P50 = HandModel.preset("p50-male")


def bar(radius: float, half_length: float = 0.1) -> GraspRegion:
    """A straight tube along z through the origin."""
    return GraspRegion.from_polyline([[0, 0, -half_length], [0, 0, half_length]], [radius, radius])


def _check_valid(r: GraspResult, params: GraspParams, hand: HandModel = P50) -> None:
    assert r.success, r.reason
    assert set(params.selected if params.fingers != "auto" else ()) <= set(r.region_contacts)
    assert all(s.state != "inside" for s in r.segments)
    assert r.posture.within_limits(hand, tolerance=1e-9)
    for s in r.segments:
        if s.state == "touching" and s.on_region:
            assert -params.touch_tolerance_m < s.clearance_m <= 0.0


def _bar_winding(r: GraspResult, hand: HandModel, finger: str) -> float:
    """The numpy reference winding of a finger round the bar's z axis."""
    return winding_rad(
        fingertip_path(hand, r.posture, r.wrist_in_object, finger), [0, 0, 0], [0, 0, 1]
    )


@pytest.mark.parametrize("radius", [0.008, 0.012, 0.015, 0.02, 0.025])
@pytest.mark.parametrize("thumb", ["closed", "side"])
def test_cylinders_are_grasped(radius: float, thumb: str) -> None:
    params = GraspParams(thumb=thumb)  # type: ignore[arg-type]
    r = grasp(bar(radius), P50, params)
    _check_valid(r, params)
    assert r.grasp_type in ("power", "hook")
    assert len([d for d in FINGERS if r.digits[d].touches_region]) >= 2


#: The least winding fraction of every finger on a free bar: the issue's goal 0.7 at
#: every radius from 8 to 25 mm (below 12.5 mm it needs the thin bar held off the palm
#: in the curled fingers, the small-diameter wrap; with the bar on the palm the middle
#: finger reached 0.57-0.62 at 8 mm).
BAR_FLOOR = dict.fromkeys((0.008, 0.010, 0.0125, 0.015, 0.0175, 0.020, 0.025), 0.7)


@pytest.mark.parametrize("preset", sorted(PRESETS))
@pytest.mark.parametrize("radius", sorted(BAR_FLOOR))
@pytest.mark.parametrize("seed", [0, 3])
def test_fingers_wind_round_free_bars(preset: str, radius: float, seed: int) -> None:
    """Every finger goes round a free bar in a power grasp: winding at least 0.7 of its
    ceiling L / (R + r) from 8 mm (the numpy reference agrees with the core's), the
    thumb opposes (also for a small hand on a thick bar, where the thumb's farthest
    open abduction is the adducted one), and the score is reported."""
    hand = HandModel.preset(preset)
    r = grasp(bar(radius), hand, GraspParams(seed=seed))
    assert r.success, r.reason
    assert r.grasp_type == "power"
    for d in FINGERS:
        rep = r.digits[d]
        assert rep.takes_part and rep.touches_region
        assert rep.winding_rad == pytest.approx(_bar_winding(r, hand, d), abs=1e-9)
        length = float(hand.lengths[DIGITS.index(d)].sum())
        ceiling = length / (radius + float(hand.radii[DIGITS.index(d)].mean()))
        assert rep.ceiling_rad == pytest.approx(ceiling)
        assert rep.winding_fraction >= BAR_FLOOR[radius], (d, rep)
    assert r.thumb_opposes and r.thumb_opposition_rad >= math.pi / 2
    assert r.score is not None and 0.0 < r.score.total <= 1.0


@pytest.mark.parametrize("radius", [0.010, 0.020, 0.038])
def test_postures_match_the_cylinder_wrap_model(radius: float) -> None:
    """Buchholz & Armstrong's wrap (each phalanx brought to rest on the cylinder in
    turn, DIP coupled while the PIP closes) from the same wrist pose: within 3 degrees;
    with a straight distal phalanx (no coupling) the DIP differs, by design."""
    r = grasp(bar(radius), P50, GraspParams(grasp_type="power", spread_rad=0.0))
    assert r.success, r.reason
    args = (P50, r.posture, r.wrist_in_object, [0, 0, 0], [0, 0, 1], radius)
    assert wrap_model_error_deg(*args) <= 3.0
    free = cylinder_wrap_angles(*args, dip_pip_ratio=0.0)
    assert np.all(np.abs(free[:, 0] - r.posture.angles[1:, 1]) <= math.radians(4))


def test_smaller_radius_flexes_more() -> None:
    flex = []
    for radius in (0.025, 0.015, 0.008):
        r = grasp(bar(radius), P50, GraspParams(wrist_roll_rad=0.0, grasp_type="power"))
        assert r.success, r.reason
        flex.append(float(r.posture.angles[1:, 1:].sum()))
    assert flex[0] < flex[1] < flex[2]


def test_thumb_modes_differ() -> None:
    closed = grasp(bar(0.015), P50, GraspParams(thumb="closed", grasp_type="power"))
    side = grasp(bar(0.015), P50, GraspParams(thumb="side", grasp_type="power"))
    assert closed.success and side.success, (closed.reason, side.reason)
    assert closed.thumb_opposes
    # The closed thumb wraps: MCP and IP flexed.
    assert closed.posture.angles[0, 2] + closed.posture.angles[0, 3] >= math.radians(10)
    assert np.abs(closed.posture.angles[0] - side.posture.angles[0]).max() > math.radians(10)
    # The side thumb's phalanges lie along the tube (z), within 35 degrees.
    by = {s.name: s for s in side.segments}
    d = np.subtract(by["thumb.distal"].end, by["thumb.proximal"].start)
    assert abs(d[2]) / np.linalg.norm(d) >= math.cos(math.radians(35))


def test_finger_selection() -> None:
    params = GraspParams(fingers=("thumb", "index", "middle"))
    r = grasp(bar(0.015), P50, params)
    _check_valid(r, params)
    assert not r.digits["ring"].takes_part and not r.digits["little"].takes_part
    # Unselected fingers curl in (they take no part, but must not stick out), and are
    # never inside the tube.
    assert np.all(r.posture.angles[3:, 1] > 0.0)
    assert all(s.state != "inside" for s in r.segments if s.name.startswith(("ring", "little")))


def test_auto_fingers_skip_those_off_a_short_region() -> None:
    """A handle shorter than the hand: the default grasp uses the fingers that fit and
    curls the others; naming all four still requires each."""
    short = GraspRegion.from_polyline([[0, 0, -0.012], [0, 0, 0.012]], [0.010, 0.010])
    r = grasp(short, P50, GraspParams(wrist_position=0.5))
    assert r.success, r.reason
    assert not all(r.digits[d].takes_part for d in FINGERS)
    strict = grasp(short, P50, GraspParams(wrist_position=0.5, fingers=DIGITS, max_postures=8))
    assert not strict.success
    assert strict.reason is not None and "finger plane does not meet the region" in strict.reason


def test_spread_sets_abduction() -> None:
    a = grasp(bar(0.015), P50, GraspParams(spread_rad=0.0)).posture.angles
    b = grasp(bar(0.015), P50, GraspParams(spread_rad=math.radians(10))).posture.angles
    assert np.allclose(a[1:, 0], 0.0)
    assert np.allclose(b[1:, 0], np.radians([10, 0, -10, -20]))


@pytest.mark.parametrize(
    ("kind", "radius", "expected"),
    [
        ("auto", 0.002, "pinch"),
        ("auto", 0.015, "power"),
        ("hook", 0.015, "hook"),
        ("pinch", 0.004, "pinch"),
    ],
)
def test_grasp_types(kind: str, radius: float, expected: str) -> None:
    r = grasp(bar(radius), P50, GraspParams(grasp_type=kind))  # type: ignore[arg-type]
    assert r.success, r.reason
    assert r.grasp_type == expected
    if expected == "pinch":
        # Thumb and index pads on the part, facing each other across it.
        assert {"thumb", "index"} <= set(r.region_contacts)
        assert r.thumb_opposes and r.thumb_opposition_rad >= 2 * math.pi / 3
    if expected == "hook":
        assert r.wrist_params["depth"] >= 0.8
        assert not any(
            s.state == "touching" and s.on_region for s in r.segments if s.name.startswith("palm")
        )


@pytest.mark.parametrize(
    ("radius", "reason"),
    [
        (0.10, "the fingers do not wind round the tube"),
        # 10 cm across is still held in a power grasp (Feix et al.'s large diameter).
        (0.065, "the fingers do not wind round the tube"),
    ],
)
def test_ungraspable_tubes_fail_with_a_reason(radius: float, reason: str) -> None:
    r = grasp(bar(radius), P50, GraspParams(max_postures=16, grasp_type="power"))
    assert not r.success
    assert r.reason is not None and reason in r.reason
    assert r.postures_tried == 16


def test_seeds_vary_within_ranges_and_reproduce() -> None:
    params = [GraspParams(seed=s, wrist_roll_rad=(-0.5, 0.5)) for s in (1, 2, 3)]
    results = [grasp(bar(0.015), P50, p) for p in params]
    for r in results:
        assert r.success, r.reason
        assert 0.3 <= r.wrist_params["position"] <= 0.7
        assert -0.5 <= r.wrist_params["roll_rad"] <= 0.5
    rolls = {round(r.wrist_params["roll_rad"], 9) for r in results}
    assert len(rolls) == 3
    again = grasp(bar(0.015), P50, params[0])
    assert np.array_equal(again.posture.angles, results[0].posture.angles)
    assert np.array_equal(again.wrist_in_object, results[0].wrist_in_object)
    # Seed 0 tries the centre of every range first, and returns the best score found.
    one = GraspParams(wrist_roll_rad=(-0.5, 0.5), grasp_type="power", max_postures=1)
    centre = grasp(bar(0.02), P50, one)
    assert centre.success, centre.reason
    assert centre.wrist_params["roll_rad"] == 0.0 and centre.wrist_params["position"] == 0.5
    best = grasp(bar(0.02), P50, GraspParams(wrist_roll_rad=(-0.5, 0.5), grasp_type="power"))
    assert best.score is not None and centre.score is not None
    assert best.score.total >= centre.score.total


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_every_preset_grasps_a_handle(preset: str) -> None:
    hand = HandModel.preset(preset)
    params = GraspParams()
    _check_valid(grasp(bar(0.015), hand, params), params, hand)


def test_left_hand_grasps_too() -> None:
    left = HandModel.preset("p50-male", side="left")
    params = GraspParams()
    r = grasp(bar(0.015), left, params)
    _check_valid(r, params, left)
    assert all(r.digits[d].winding_fraction >= 0.6 for d in FINGERS)


def test_grasp_many_equals_one_by_one() -> None:
    reqs = [
        GraspRequest(bar(radius), HandModel.preset(p), GraspParams(seed=s))
        for radius in (0.01, 0.02)
        for p in ("p5-female", "p95-male")
        for s in (0, 3)
    ]
    many = grasp_many(reqs)
    for q, m in zip(reqs, many, strict=True):
        one = grasp(q.region, q.hand, q.params)
        assert np.array_equal(one.posture.angles, m.posture.angles)
        assert np.array_equal(one.wrist_in_object, m.wrist_in_object)
        assert one.success == m.success and one.score == m.score
    # One thread and two give the same results in the same order.
    for threads in (1, 2):
        other = grasp_many(reqs, threads=threads)
        for a, b in zip(many, other, strict=True):
            assert np.array_equal(a.posture.angles, b.posture.angles)
            assert a.success == b.success and a.score == b.score


@pytest.mark.parametrize("threads", [0, -2, 1.5, True])
def test_grasp_many_refuses_a_bad_thread_count(threads: object) -> None:
    req = GraspRequest(bar(0.01), HandModel.preset("p50-male"))
    with pytest.raises(ValueError, match=f"threads must be a positive integer, got {threads!r}"):
        grasp_many([req], threads=threads)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def mug() -> tuple[synthetic.SyntheticShape, object]:
    shape = synthetic.mug(edge_length=synthetic.edge_length_for_level(0))
    return shape, analyze(Mesh(shape.vertices, shape.faces))


def test_mug_handle_grasp_against_the_real_mesh(mug) -> None:  # type: ignore[no-untyped-def]
    shape, analysis = mug
    handle = analysis.tubes_of_kind("handle")[0]
    n = len(handle.sections)
    region = GraspRegion.from_analysis(analysis, handle.id, (1, n - 1))
    params = GraspParams(fingers=("index", "middle"), wrist_position=(0.2, 0.8))
    r = grasp(region, HandModel.preset("p50-female"), params)
    assert r.success, r.reason
    q = measure_against_mesh(r, HandModel.preset("p50-female"), shape.vertices, shape.faces)
    assert q.within_limits
    assert q.deepest_m <= params.touch_tolerance_m + 0.001, (q.deepest_m, q.deepest_segment)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"wrist_position": (0.5, 1.5)}, r"wrist_position must lie in \[0, 1\]"),
        ({"touch_tolerance_m": 0.0}, r"touch_tolerance_m must be in \(0, 0.02\] m"),
        ({"touch_tolerance_m": 10.0}, r"touch_tolerance_m must be in \(0, 0.02\] m"),
        ({"thumb": "up"}, "thumb must be 'closed' or 'side'"),
        ({"grasp_type": "grip"}, "grasp_type must be one of auto, power, hook, pinch"),
        ({"fingers": ("pinky",)}, "fingers must be 'auto' or name each of some of thumb"),
        ({"fingers": ("thumb", "thumb")}, "fingers must be 'auto' or name each of some of thumb"),
        ({"max_postures": 0}, "max_postures must be an integer from 1 to 100000"),
        ({"max_postures": True}, "max_postures must be an integer from 1 to 100000"),
        ({"max_postures": 10**6}, "max_postures must be an integer from 1 to 100000"),
        ({"seed": 2**64}, "seed must be an integer from 0 to 18446744073709551615"),
        ({"spread_rad": (0.3, 0.1)}, r"spread_rad must be a finite value or a range \(lo <= hi\)"),
        ({"spread_rad": -1.0}, r"spread_rad must lie in \[0, 0.523599\] rad"),
        ({"spread_rad": 100.0}, r"spread_rad must lie in \[0, 0.523599\] rad"),
        ({"wrist_roll_rad": 1e300}, r"wrist_roll_rad must lie in \[-6.28319, 6.28319\] rad"),
        ({"depth": (0.2, 1.5)}, r"depth must lie in \[0, 1\]"),
    ],
)
def test_bad_params(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        GraspParams(**kwargs)  # type: ignore[arg-type]


def test_the_core_refuses_what_python_would() -> None:
    """The core validates its input itself (a NaN region or a negative tolerance reaching
    ``_core.grasp`` directly is refused, not searched)."""
    from handhold import _core

    core = GraspParams()._core()
    region = bar(0.015)
    with pytest.raises(ValueError, match="grasp parameter tolerance_m: must be in"):
        _core.grasp(
            dict(P50.to_arrays()), region.segments, region.radii, {**core, "tolerance_m": -1.0}
        )
    with pytest.raises(ValueError, match='unknown thumb mode "up"'):
        _core.grasp(dict(P50.to_arrays()), region.segments, region.radii, {**core, "thumb": "up"})
    nan = region.segments.copy()
    nan[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="grasp region capsule 0: points must be finite"):
        _core.grasp(dict(P50.to_arrays()), nan, region.radii, core)


def test_bad_regions(mug) -> None:  # type: ignore[no-untyped-def]
    _, analysis = mug
    with pytest.raises(ValueError, match="tube 9 does not exist: the analysis has 1 tubes"):
        GraspRegion.from_analysis(analysis, 9)
    n = len(analysis.tubes[0].sections)
    with pytest.raises(ValueError, match=f"sections 0:{n + 5} are out of bounds for tube 0"):
        GraspRegion.from_analysis(analysis, 0, (0, n + 5))
    with pytest.raises(ValueError, match="at least 2 sections"):
        GraspRegion.from_polyline([[0, 0, 0]], [0.01])
    assert DIGITS[0] == "thumb"


def test_object_field_keeps_the_hand_out_of_the_body(mug) -> None:  # type: ignore[no-untyped-def]
    """With the whole object's distance field, no capsule sinks into any part of the mug
    deeper than the tolerance plus one grid pitch; the real-mesh check confirms it."""
    from handhold.grasp import ObjectSdf

    shape, _ = mug
    scale = 0.015 / shape.tubes[0].radius_m
    v = shape.vertices * scale
    analysis = analyze(Mesh(v, shape.faces))
    handle = analysis.tubes_of_kind("handle")[0]
    region = GraspRegion.from_analysis(analysis, handle.id, (1, len(handle.sections) - 1))
    sdf = ObjectSdf.from_mesh(v, shape.faces)
    # The field is right where it is known: negative inside the handle, positive far out.
    inside = sdf.sample(region.segments[:, 0])
    assert np.all(inside < 0)
    # Far outside the grid the field is a lower bound: the distance to the grid's box.
    far = sdf.sample([[10.0, 10.0, 10.0]])[0]
    assert 10.0 < far < np.inf
    hand = HandModel.preset("p50-female")
    params = GraspParams()
    r = grasp(region, hand, params, obstacle=sdf)
    assert r.success, r.reason
    assert len(r.region_contacts) >= 2
    assert all(s.state != "inside" for s in r.segments)
    for s in r.segments:
        if s.state == "touching" and not s.on_region and not s.name.startswith("thumb"):
            # Resting on another part of the object: the field says so along its axis
            # (the thumb may rest on the fingers instead).
            axis = np.linspace(s.start, s.end, 32)
            assert sdf.sample(axis).min() - s.radius_m <= 1e-9
    q = measure_against_mesh(r, hand, v, shape.faces)
    assert q.deepest_m <= params.touch_tolerance_m + sdf.pitch_m, (q.deepest_m, q.deepest_segment)


@pytest.mark.parametrize("scale", [1e300, -1e300, 2e6])
def test_a_region_out_of_range_is_refused_not_a_nan_wrist(scale: float) -> None:
    from handhold.grasp import GraspRegion

    with pytest.raises(
        ValueError, match=r"a grasp region's coordinates are out of range: .* m is beyond ±1e\+06 m"
    ):
        GraspRegion.from_polyline([[scale, 0, 0], [scale, 0.1, 0]], [0.02, 0.02])
    GraspRegion.from_polyline([[1e5, 0, 0], [1e5, 0.1, 0]], [0.02, 0.02])


def test_roll_zero_turns_the_palm_to_the_object(mug) -> None:  # type: ignore[no-untyped-def]
    """With the whole object given, roll 0 turns the palm (the hand's -z) to the object's
    centre, so the fingers curl round the handle into its opening. (The hint was once
    computed and never passed to the core; this test fails if it is dropped again.)"""
    from handhold.grasp import ObjectSdf

    shape, analysis = mug
    handle = analysis.tubes_of_kind("handle")[0]
    region = GraspRegion.from_analysis(analysis, handle.id, (1, len(handle.sections) - 1))
    sdf = ObjectSdf.from_mesh(shape.vertices, shape.faces)
    r = grasp(region, P50, GraspParams(wrist_roll_rad=0.0, max_postures=1), obstacle=sdf)
    mid = region.segments[len(region.segments) // 2].mean(axis=0)
    toward = (sdf.centre - mid) / np.linalg.norm(sdf.centre - mid)
    assert r.wrist_in_object[:3, 2] @ toward < -0.85
    away = grasp(region, P50, GraspParams(wrist_roll_rad=math.pi, max_postures=1), obstacle=sdf)
    assert away.wrist_in_object[:3, 2] @ toward > 0.85


def test_mug_handle_fingers_go_round_it(mug) -> None:  # type: ignore[no-untyped-def]
    """On the bundled mug a small hand puts two fingers through the opening: each winds
    at least half a turn round the handle and touches it, and nothing is inside."""
    from handhold.grasp import ObjectSdf

    shape, analysis = mug
    handle = analysis.tubes_of_kind("handle")[0]
    region = GraspRegion.from_analysis(analysis, handle.id, (1, len(handle.sections) - 1))
    sdf = ObjectSdf.from_mesh(shape.vertices, shape.faces)
    hand = HandModel.preset("p5-female")
    r = grasp(region, hand, GraspParams(), obstacle=sdf)
    assert r.success, r.reason
    assert r.grasp_type == "hook"
    round_ = [
        d for d in FINGERS if r.digits[d].touches_region and r.digits[d].winding_rad >= math.pi
    ]
    assert len(round_) >= 2, {d: r.digits[d] for d in FINGERS}
    assert all(s.state != "inside" for s in r.segments)


def test_a_seeded_large_hand_still_puts_two_fingers_through_the_mug(mug) -> None:  # type: ignore[no-untyped-def]
    """On the bundled mug the largest hand's seeded orders find one-finger hooks only;
    the search then tries the centre-first order too, so every seed gives two fingers
    round the handle, within max_postures."""
    from handhold.grasp import ObjectSdf

    shape, analysis = mug
    handle = analysis.tubes_of_kind("handle")[0]
    region = GraspRegion.from_analysis(analysis, handle.id, (1, len(handle.sections) - 1))
    sdf = ObjectSdf.from_mesh(shape.vertices, shape.faces)
    hand = HandModel.preset("p95-male")
    for seed in (1, 2, 4):
        r = grasp(region, hand, GraspParams(seed=seed), obstacle=sdf)
        assert r.success and r.grasp_type == "hook", (seed, r.reason)
        round_ = [
            d for d in FINGERS if r.digits[d].touches_region and r.digits[d].winding_rad >= math.pi
        ]
        assert len(round_) >= 2, (seed, {d: r.digits[d] for d in FINGERS})
        assert r.postures_tried <= GraspParams().max_postures


def test_fingers_without_room_curl_beside_the_others(mug) -> None:  # type: ignore[no-untyped-def]
    """With auto fingers, a finger that takes no part curls as far as it can without
    going inside anything: it does not stay straight because its side rests on the mug
    (the design page once showed a finger sticking out straight)."""
    from handhold.grasp import ObjectSdf

    shape, analysis = mug
    handle = analysis.tubes_of_kind("handle")[0]
    region = GraspRegion.from_analysis(analysis, handle.id, (1, len(handle.sections) - 1))
    sdf = ObjectSdf.from_mesh(shape.vertices, shape.faces)
    free = 0
    for preset in sorted(PRESETS):
        r = grasp(region, HandModel.preset(preset), GraspParams(), obstacle=sdf)
        assert r.success, r.reason
        for i, d in enumerate(FINGERS, start=1):
            if not r.digits[d].takes_part:
                free += 1
                assert r.posture.angles[i, 1:].sum() >= math.radians(20), (preset, d)
        assert all(s.state != "inside" for s in r.segments)
    assert free >= 4


def _round_handle(r: GraspResult) -> list[str]:
    """Fingers that take part, touch the region and wind at least a half-turn round it."""
    return [
        d
        for d in FINGERS
        if r.digits[d].takes_part
        and r.digits[d].touches_region
        and r.digits[d].winding_rad >= math.pi
    ]


def _handle(analysis):  # type: ignore[no-untyped-def]
    tube = max(analysis.tubes_of_kind("handle"), key=lambda t: t.length_m)
    return GraspRegion.from_analysis(analysis, tube.id, (1, len(tube.sections) - 1))


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_every_hand_puts_two_fingers_round_the_mug_handle_at_every_seed(mug, preset: str) -> None:  # type: ignore[no-untyped-def]
    """The issue's handle goal on the bundled mug, every preset hand and seeds 0-4: two
    fingers round the handle (>= 180 deg) touching it. The handle's mesh bulges past
    the capsules of its mean section radius, so a finger stopped on the mesh hovered
    just above the region (p50-male, seed 1: one finger round) until a phalanx resting
    on the region's own surface was let sink into it by half the tolerance."""
    from handhold.grasp import ObjectSdf

    shape, analysis = mug
    region = _handle(analysis)
    sdf = ObjectSdf.from_mesh(shape.vertices, shape.faces)
    hand = HandModel.preset(preset)
    wrists = set()
    for seed in range(5):
        r = grasp(region, hand, GraspParams(seed=seed), obstacle=sdf)
        assert r.success and r.grasp_type == "hook", (seed, r.reason)
        assert len(_round_handle(r)) >= 2, (seed, {d: r.digits[d] for d in FINGERS})
        assert all(s.state != "inside" for s in r.segments)
        wrists.add(tuple(round(v, 9) for v in r.wrist_params.values()))
    # The seeds still give different grasps: their orders reach different good hooks.
    assert len(wrists) >= 4, wrists


@pytest.mark.parametrize(("cup", "preset"), [(21, "p95-male"), (23, "p50-male")])
def test_small_psb_handles_take_two_fingers_of_a_large_hand(
    shared_data: Path, cup: int, preset: str
) -> None:
    """PSB cups 21 and 23 scaled to 10 cm, where the last search missed (p95-male on
    cup 21 in every seed, p50-male on cup 23 in two of five): two fingers round."""
    from handhold import load_mesh
    from handhold.grasp import ObjectSdf

    m = load_mesh(shared_data / "psb" / "off" / f"{cup}.off")
    v = m.vertices - m.vertices.mean(axis=0)
    v *= 0.10 / float((v.max(axis=0) - v.min(axis=0)).max())
    f = m.faces
    region = _handle(analyze(Mesh(v, f)))
    sdf = ObjectSdf.from_mesh(v, f)
    hand = HandModel.preset(preset)
    for seed in range(5):
        r = grasp(region, hand, GraspParams(seed=seed), obstacle=sdf)
        assert r.success, (seed, r.reason)
        assert len(_round_handle(r)) >= 2, (seed, r.grasp_type, {d: r.digits[d] for d in FINGERS})


def test_a_hooks_free_thumb_rests_on_the_handle_or_curls(mug) -> None:  # type: ignore[no-untyped-def]
    """A person's free thumb in a hook rests over the handle's top or curls; it does not
    lie straight along the cup (the small hands' thumbs did: MCP + IP 17 deg)."""
    from handhold.grasp import ObjectSdf

    shape, analysis = mug
    region = _handle(analysis)
    sdf = ObjectSdf.from_mesh(shape.vertices, shape.faces)
    for preset in sorted(PRESETS):
        r = grasp(region, HandModel.preset(preset), GraspParams(), obstacle=sdf)
        assert r.success and r.grasp_type == "hook", (preset, r.reason)
        thumb = r.posture.angles[0]
        curl = float(thumb[2] + thumb[3])
        on_handle = any(s.name.startswith("thumb") and s.on_region for s in r.segments)
        assert curl >= math.radians(30), (preset, np.degrees(thumb))
        assert on_handle or curl >= math.radians(90), (preset, np.degrees(thumb))
        assert all(s.state != "inside" for s in r.segments)


def _fields_equal(a: GraspResult, b: GraspResult) -> None:
    """Every field of two results equal (not ``seconds``), arrays to the bit."""
    for f in dataclasses.fields(GraspResult):
        if f.name == "seconds":
            continue
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "posture":
            x, y = x.angles, y.angles
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and np.array_equal(x, y), f.name
        else:
            assert x == y, (f.name, x, y)


def test_a_varied_batch_equals_one_by_one_and_its_arrays_the_results(mug) -> None:  # type: ignore[no-untyped-def]
    """Bars, a pinch, the mug's handle with the whole object, a tube too thick to wrap
    (a failure), explicit fingers; three hands (one left), two seeds: each batch result
    equals the one-by-one grasp field by field, on 1 and 2 threads, and the batch's
    arrays hold the same values as its results."""
    from handhold.grasp import GraspBatch, ObjectSdf

    shape, analysis = mug
    handle, sdf = _handle(analysis), ObjectSdf.from_mesh(shape.vertices, shape.faces)
    hands = [
        HandModel.preset("p5-female"),
        HandModel.preset("p95-male"),
        HandModel.preset("p50-male", side="left"),
    ]
    three: tuple[str, ...] | Literal["auto"] = ("thumb", "index", "middle")
    cases: list[tuple[GraspRegion, ObjectSdf | None, tuple[str, ...] | Literal["auto"]]] = [
        (bar(0.012), None, "auto"),
        (bar(0.002), None, "auto"),
        (bar(0.08), None, "auto"),
        (bar(0.02), None, three),
        (handle, sdf, "auto"),
    ]
    reqs = [
        GraspRequest(region, hand, GraspParams(seed=seed, fingers=fingers), obstacle)
        for region, obstacle, fingers in cases
        for hand in hands
        for seed in (0, 2)
    ]
    one = [grasp(q.region, q.hand, q.params, obstacle=q.obstacle) for q in reqs]
    assert {r.grasp_type for r in one} >= {"power", "hook", "pinch"}
    assert not all(r.success for r in one) and any(r.success for r in one)
    for threads in (1, 2):
        many = grasp_many(reqs, threads=threads)
        assert isinstance(many, GraspBatch) and len(many) == len(reqs)
        for a, b in zip(one, many, strict=True):
            _fields_equal(a, b)
    # The arrays are the results' fields, row by row.
    assert np.array_equal(many.success, [r.success for r in one])
    assert np.array_equal(many.postures_tried, [r.postures_tried for r in one])
    assert list(many.grasp_type) == [r.grasp_type for r in one]
    for i, r in enumerate(one):
        assert np.array_equal(many.angles[i], r.posture.angles)
        assert np.array_equal(many.wrist_in_object[i], r.wrist_in_object)
        assert many.reason(i) == r.reason
        assert list(many.wrist_params[i]) == list(r.wrist_params.values())
        assert list(many.winding_rad[i]) == [r.digits[d].winding_rad for d in DIGITS]
        assert list(many.touches_region[i]) == [r.digits[d].touches_region for d in DIGITS]
        if r.score is None:
            assert np.isnan(many.score[i]).all()
        else:
            assert list(many.score[i]) == list(dataclasses.astuple(r.score))
        a, b = many.segment_offsets[i], many.segment_offsets[i + 1]
        assert list(many.segment_state[a:b]) == [s.state for s in r.segments]
        assert [tuple(p) for p in many.segment_start[a:b]] == [s.start for s in r.segments]
    # Indexing as a list: negative indices, slices, out of range named.
    assert many[-1] is many[len(many) - 1]
    assert [r.success for r in many[1:3]] == [r.success for r in one[1:3]]
    with pytest.raises(IndexError, match=f"grasp batch index {len(reqs)} out of range"):
        many[len(reqs)]
    empty = grasp_many([])
    assert len(empty) == 0 and empty.angles.shape == (0, 5, 4) and list(empty) == []


def test_a_refused_batch_request_is_named_by_its_index() -> None:
    good = GraspRequest(bar(0.01), HandModel.preset("p50-male"))
    region = GraspRegion(np.array([[[0.0, 0, 0], [0, 0, 0.1]]]), np.array([0.01]))
    object.__setattr__(region, "radii", np.array([-1.0]))
    bad = GraspRequest(region, HandModel.preset("p50-male"))
    with pytest.raises(ValueError, match="grasp request 1: "):
        grasp_many([good, bad])


def test_segment_states_made_without_init_equal_the_dataclass() -> None:
    """The results' capsules are made without the frozen dataclass's __init__ (for
    speed): they must be the same objects in every way a user can see."""
    from handhold.grasp import SegmentState, _segment_state

    fields = ("index.distal", "touching", -0.0005, (0.0, 1.0, 2.0), (3.0, 4.0, 5.0), 0.008, True)
    fast, slow = _segment_state(*fields), SegmentState(*fields)
    assert fast == slow and hash(fast) == hash(slow) and repr(fast) == repr(slow)
    assert dataclasses.astuple(fast) == fields
    assert fast != SegmentState(*fields[:-1], on_region=False)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.state = "inside"  # type: ignore[misc]
