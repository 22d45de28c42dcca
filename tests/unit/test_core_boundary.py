"""The core validates what it is given: bad values handed to ``handhold._core`` directly
(past every Python check) are refused by the core itself, with a message that says what
and where, never searched or silently accepted. The binding only converts."""

from __future__ import annotations

import numpy as np
import pytest
from handhold import _core
from handhold.grasp import GraspParams
from handhold.hand import HandModel

HAND = dict(HandModel.preset("p50-male").to_arrays())
BAR = np.array([[[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]])
RADII = np.array([0.015])


def _grasp_error(segments: np.ndarray, radii: np.ndarray, **params: object) -> str:
    with pytest.raises(ValueError) as info:
        _core.grasp(HAND, segments, radii, {**GraspParams()._core(), **params})
    return str(info.value)


@pytest.mark.parametrize(
    ("tolerance", "message"),
    [
        (-1.0, "grasp parameter tolerance_m: must be in (0, 0.05] m, got -1"),
        (float("nan"), "grasp parameter tolerance_m: must be in (0, 0.05] m, got NaN"),
        (0.0, "grasp parameter tolerance_m: must be in (0, 0.05] m, got 0"),
    ],
)
def test_grasp_refuses_a_bad_tolerance(tolerance: float, message: str) -> None:
    assert _grasp_error(BAR, RADII, tolerance_m=tolerance) == message


def test_grasp_refuses_a_bad_region() -> None:
    nan = BAR.copy()
    nan[0, 1, 2] = np.nan
    assert _grasp_error(nan, RADII) == (
        "grasp region capsule 0: points must be finite and within 1000 km"
    )
    assert _grasp_error(BAR, np.array([-1.0])) == (
        "grasp region capsule 0: radius must be positive, got -1"
    )
    assert _grasp_error(BAR, np.array([np.nan])) == (
        "grasp region capsule 0: radius must be positive, got NaN"
    )


def test_capsule_checks_are_the_cores() -> None:
    """Shapes and finiteness of the capsule arrays are checked by
    ``handhold_core::capsule::arrays``; non-contiguous input is converted, not refused."""
    with pytest.raises(ValueError) as info:
        _core.classify_touch(np.array([1.0]), 1.0, float("nan"))
    assert str(info.value) == "tolerance must be a finite number >= 0, got NaN"
    bad = np.zeros((2, 2, 3))
    bad[1, 0, 2] = -np.inf
    with pytest.raises(ValueError) as info:
        _core.distance_matrix(np.zeros((1, 2, 3)), bad)
    assert str(info.value) == "b must be finite, but b[1, 0, 2] is -inf"
    with pytest.raises(ValueError) as info:
        _core.segment_distances(np.zeros((2, 2, 3)), np.zeros((2, 3, 2)))
    assert str(info.value) == "b must have shape (2, 2, 3) like a, got (2, 3, 2)"
    a = np.arange(24.0).reshape(2, 2, 3, 2)[..., 0]  # strided view, (2, 2, 3)
    assert not a.flags.c_contiguous
    d, _, _ = _core.segment_distances(a, np.ascontiguousarray(a))
    assert d.tolist() == [0.0, 0.0]
    codes = _core.classify_touch(np.array([[3.0, 2.0], [1.75, 1.5]]).T, 2.0, 0.5)
    assert codes.tolist() == [[0, 1], [1, 2]]


def test_a_converted_hand_grasps_as_its_arrays() -> None:
    """``_core.Hand`` (converted once, as ``grasp`` caches it) gives the same search as the
    arrays it was made from; anything else is refused by name."""
    core = GraspParams(seed=2)._core()
    region = np.array([[[0.0, 0.0, -0.1], [0.0, 0.0, 0.1]]])
    by_dict = _core.grasp(HAND, region, RADII, core)
    by_hand = _core.grasp(_core.Hand(HAND), region, RADII, core)
    assert by_dict["success"] and by_hand == by_dict
    with pytest.raises(ValueError) as info:
        _core.grasp([1, 2], region, RADII, core)  # type: ignore[arg-type]
    assert str(info.value) == "hand: expected a dict of hand arrays or a _core.Hand, got list"
    with pytest.raises(ValueError, match='hand arrays: missing key "origins"'):
        _core.Hand({})
