"""The grasp search on tubes of known radius, the synthetic mug, and every preset hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from handhold import Mesh, analyze, synthetic
from handhold.grasp import GraspParams, GraspRegion, GraspResult, grasp, measure_against_mesh
from handhold.hand import DIGITS, PRESETS, HandModel

P50 = HandModel.preset("p50-male")


def bar(radius: float, half_length: float = 0.1) -> GraspRegion:
    """A straight tube along z through the origin."""
    return GraspRegion.from_polyline([[0, 0, -half_length], [0, 0, half_length]], [radius, radius])


def _check_valid(r: GraspResult, params: GraspParams, hand: HandModel = P50) -> None:
    assert r.success, r.reason
    assert set(params.fingers) <= set(r.touching)
    assert all(s.state != "inside" for s in r.segments)
    assert r.posture.within_limits(hand, tolerance=1e-9)
    for s in r.segments:
        if s.state == "touching":
            assert -params.touch_tolerance_m < s.clearance_m <= 0.0


@pytest.mark.parametrize("radius", [0.008, 0.012, 0.015, 0.02, 0.025])
@pytest.mark.parametrize("thumb", ["closed", "side"])
def test_cylinders_are_grasped(radius: float, thumb: str) -> None:
    params = GraspParams(thumb=thumb)  # type: ignore[arg-type]
    _check_valid(grasp(bar(radius), P50, params), params)


def test_smaller_radius_flexes_more() -> None:
    flex = []
    for radius in (0.025, 0.015, 0.008):
        r = grasp(bar(radius), P50, GraspParams(wrist_roll_rad=0.0))
        assert r.success, r.reason
        flex.append(float(r.posture.angles[1:, 1:].sum()))
    assert flex[0] < flex[1] < flex[2]


def test_thumb_modes_differ() -> None:
    closed = grasp(bar(0.015), P50, GraspParams(thumb="closed"))
    side = grasp(bar(0.015), P50, GraspParams(thumb="side"))
    assert closed.success and side.success
    assert np.abs(closed.posture.angles[0] - side.posture.angles[0]).max() > math.radians(10)
    # The side thumb's phalanges lie along the tube (z), within 35 degrees.
    by = {s.name: s for s in side.segments}
    d = np.subtract(by["thumb.distal"].end, by["thumb.proximal"].start)
    assert abs(d[2]) / np.linalg.norm(d) >= math.cos(math.radians(35))


def test_finger_selection() -> None:
    params = GraspParams(fingers=("thumb", "index", "middle"))
    r = grasp(bar(0.015), P50, params)
    _check_valid(r, params)
    # Unselected fingers curl in (they take no part, but must not stick out), and are
    # never inside the tube.
    assert np.all(r.posture.angles[3:, 1] > 0.0)
    assert all(s.state != "inside" for s in r.segments if s.name.startswith(("ring", "little")))


def test_spread_sets_abduction() -> None:
    a = grasp(bar(0.015), P50, GraspParams(spread_rad=0.0)).posture.angles
    b = grasp(bar(0.015), P50, GraspParams(spread_rad=math.radians(10))).posture.angles
    assert np.allclose(a[1:, 0], 0.0)
    assert np.allclose(b[1:, 0], np.radians([10, 0, -10, -20]))


@pytest.mark.parametrize(
    ("radius", "reason"),
    [
        (0.10, "the contacts do not surround the tube: it is too thick to wrap"),
        (0.001, "closed to its joint limits without touching the tube"),
    ],
)
def test_ungraspable_tubes_fail_with_a_reason(radius: float, reason: str) -> None:
    r = grasp(bar(radius), P50, GraspParams(max_postures=16))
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
    # Seed 0 tries the centre of every range first.
    centre = grasp(bar(0.015), P50, GraspParams(wrist_roll_rad=(-0.5, 0.5)))
    assert centre.wrist_params["roll_rad"] == 0.0 and centre.wrist_params["position"] == 0.5


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_every_preset_grasps_a_handle(preset: str) -> None:
    hand = HandModel.preset(preset)
    params = GraspParams()
    _check_valid(grasp(bar(0.015), hand, params), params, hand)


def test_left_hand_grasps_too() -> None:
    left = HandModel.preset("p50-male", side="left")
    params = GraspParams()
    _check_valid(grasp(bar(0.015), left, params), params, left)


@pytest.fixture(scope="module")
def mug() -> tuple[synthetic.SyntheticShape, object]:
    shape = synthetic.mug(edge_length=synthetic.edge_length_for_level(0))
    return shape, analyze(Mesh(shape.vertices, shape.faces))


def test_mug_handle_grasp_against_the_real_mesh(mug) -> None:  # type: ignore[no-untyped-def]
    shape, analysis = mug
    handle = analysis.tubes_of_kind("handle")[0]
    n = len(handle.sections)
    region = GraspRegion.from_analysis(analysis, handle.id, (1, n - 1))
    params = GraspParams(fingers=("thumb", "index", "middle"), wrist_position=(0.2, 0.8))
    r = grasp(region, HandModel.preset("p50-female"), params)
    assert r.success, r.reason
    q = measure_against_mesh(r, HandModel.preset("p50-female"), shape.vertices, shape.faces)
    assert q.within_limits
    assert q.deepest_m <= params.touch_tolerance_m + 0.001, (q.deepest_m, q.deepest_segment)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"wrist_position": (0.5, 1.5)}, r"wrist_position must lie in \[0, 1\]"),
        ({"touch_tolerance_m": 0.0}, "touch_tolerance_m must be positive"),
        ({"thumb": "up"}, "thumb must be 'closed' or 'side'"),
        ({"fingers": ("pinky",)}, "fingers must name at least one of thumb"),
        ({"max_postures": 0}, "max_postures must be a positive integer"),
        ({"spread_rad": (0.3, 0.1)}, r"spread_rad must be a finite value or a range \(lo <= hi\)"),
    ],
)
def test_bad_params(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        GraspParams(**kwargs)  # type: ignore[arg-type]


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
    assert set(params.fingers) <= set(r.touching)
    assert all(s.state != "inside" for s in r.segments)
    for s in r.segments:
        if s.state == "touching" and s.clearance_m > 0:
            # Resting on another part of the object: the field says so along its axis.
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
