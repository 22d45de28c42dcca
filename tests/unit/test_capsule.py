"""Capsule kernel: segment distance against an exact rational oracle, the touch test."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import numpy.typing as npt
import pytest
from handhold import _core
from handhold.capsule import (
    Capsule,
    TouchState,
    capsule_touch,
    classify_touch,
    distance_matrix,
    segment_distance,
    segment_distances,
    segments_of,
    touch_matrix,
)

_EXACT_PATH = Path(__file__).resolve().parents[2] / "bench" / "_exact.py"


def _load_exact() -> ModuleType:
    spec = importlib.util.spec_from_file_location("handhold_bench_exact", _EXACT_PATH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


exact = _load_exact()

Pairs = npt.NDArray[np.float64]


def _ours(pairs: Pairs) -> tuple[Pairs, Pairs, Pairs]:
    d, s, t = segment_distances(pairs[:, :2], pairs[:, 2:])
    return d, s, t


def _worst(pairs: Pairs) -> float:
    """Worst absolute error of our distances on ``pairs``; also checks no NaN, s, t."""
    d, s, t = _ours(pairs)
    assert np.all(np.isfinite(d)), "NaN or inf distance"
    assert np.all((s >= 0) & (s <= 1)) and np.all((t >= 0) & (t <= 1))
    # The distance is the one between the returned closest points.
    ps = pairs[:, 0] + s[:, None] * (pairs[:, 1] - pairs[:, 0])
    qt = pairs[:, 2] + t[:, None] * (pairs[:, 3] - pairs[:, 2])
    scale = 1.0 + np.abs(pairs).max(axis=(1, 2))
    np.testing.assert_array_less(np.abs(np.linalg.norm(ps - qt, axis=1) - d), 1e-14 * scale)
    err = exact.errors(exact.exact_distances(pairs), d)
    assert not np.any(np.isnan(err))
    return float(err.max())


def test_oracle_known_values() -> None:
    # Perpendicular skew, parallel overlapping, crossing, point vs segment.
    assert exact.exact_sq_distance([0, 0, 0], [2, 0, 0], [1, -1, 1], [1, 1, 1]) == 1
    assert exact.exact_sq_distance([0, 0, 0], [2, 0, 0], [1, 1, 0], [3, 1, 0]) == 1
    assert exact.exact_sq_distance([-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 3, 0]) == 0
    assert exact.exact_sq_distance([0.5, 2, 0], [0.5, 2, 0], [0, 0, 0], [1, 0, 0]) == 4
    assert exact.exact_sq_distance([0, 0, 0], [1, 0, 0], [2, 0, 1], [2, 0, 3]) == 2


def test_random_pairs_within_1e_12() -> None:
    assert _worst(exact.random_pairs(2000, seed=10)) <= 1e-12


def test_near_parallel_pairs_within_1e_7() -> None:
    pairs = exact.near_parallel_pairs(1000, seed=11, min_angle=1e-9)
    assert _worst(pairs) <= 1e-7


def test_near_parallel_angle_sweep_within_1e_7() -> None:
    """A unit segment and copies turned by 1e-2 ... 1e-9 rad, crossing or offset."""
    rows = []
    for k in range(2, 10):
        th = 10.0**-k
        c, s = np.cos(th), np.sin(th)
        for off in (0.0, 1e-9, 1e-6, 1e-3):
            for pivot in (0.0, 0.3, 1.0):
                p0 = np.array([0.0, 0.0, 0.0])
                p1 = np.array([1.0, 0.0, 0.0])
                # Q = P turned about z through (pivot, 0, 0), lifted by off in z.
                q0 = np.array([pivot - pivot * c, -pivot * s, off])
                q1 = np.array([pivot + (1 - pivot) * c, (1 - pivot) * s, off])
                rows.append([p0, p1, q0, q1])
    assert _worst(np.array(rows)) <= 1e-7


def test_finger_scale_pairs_within_1e_12() -> None:
    assert _worst(exact.finger_pairs(1000, seed=12)) <= 1e-12


def test_collinear_crossing_degenerate_within_1e_12() -> None:
    assert _worst(exact.degenerate_pairs(seed=13)) <= 1e-12


def test_special_cases_exact_values() -> None:
    cases = [
        # (p0, p1, q0, q1, distance, s, t)
        ([0, 0, 0], [2, 0, 0], [1, -1, 1], [1, 1, 1], 1.0, 0.5, 0.5),  # perpendicular
        ([0, 0, 0], [1, 0, 0], [3, 0, 1], [4, 0, 1], 5**0.5, 1.0, 0.0),  # parallel disjoint
        ([0, 0, 0], [1, 1, 1], [3, 3, 3], [2, 2, 2], 3**0.5, 1.0, 1.0),  # collinear
        ([-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 3, 0], 0.0, 0.5, 0.25),  # crossing
        ([0.5, 2, 0], [0.5, 2, 0], [0, 0, 0], [1, 0, 0], 2.0, 0.0, 0.5),  # point vs segment
        ([1, 2, 3], [1, 2, 3], [4, 6, 3], [4, 6, 3], 5.0, 0.0, 0.0),  # point vs point
    ]
    for p0, p1, q0, q1, d, s, t in cases:
        r = segment_distance(p0, p1, q0, q1)
        assert r == pytest.approx((d, s, t), abs=1e-15), (p0, p1, q0, q1, r)


def test_parallel_overlapping_returns_a_valid_pair() -> None:
    r = segment_distance([0, 0, 0], [2, 0, 0], [1, 1, 0], [3, 1, 0])
    assert r.distance == 1.0
    assert 2 * r.s == pytest.approx(1 + 2 * r.t, abs=1e-15)


def test_no_nan_on_degenerate_and_huge_input() -> None:
    pts = np.array(
        [
            [[0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]],
            [[1e300, 0, 0], [-1e300, 0, 0], [0, 1e300, 1e299], [0, -1e300, 1e299]],
            [[1e-300, 0, 0], [0, 0, 0], [0, 5e-324, 0], [0, 0, 5e-324]],
            [[1e200, 0, 0], [1e200, 0, 0], [-1e200, 0, 0], [-1e200, 0, 0]],
        ],
        dtype=np.float64,
    )
    d, s, t = _ours(pts)
    assert not np.any(np.isnan(d) | np.isnan(s) | np.isnan(t))
    assert d[0] == 0.0
    assert d[1] == pytest.approx(1e299, rel=1e-15)
    assert d[3] == 2e200


def test_batch_equals_single_bit_for_bit() -> None:
    pairs = np.concatenate(
        [
            exact.random_pairs(200, seed=14),
            exact.near_parallel_pairs(200, seed=15),
            exact.finger_pairs(200, seed=16),
            exact.degenerate_pairs(seed=17),
        ]
    )
    d, s, t = _ours(pairs)
    single = np.array([_core.segment_distance(*(x.tolist() for x in p)) for p in pairs])
    assert np.array_equal(single.view(np.uint64), np.stack([d, s, t], 1).view(np.uint64))
    # Non-contiguous input (read by the binding as it is) gives the same bits.
    a = pairs[:, :2]
    b = np.asfortranarray(pairs[:, 2:])
    assert not a.flags.c_contiguous and not b.flags.c_contiguous
    d2, _, _ = _core.segment_distances(a, b)
    assert np.array_equal(d.view(np.uint64), d2.view(np.uint64))
    # The matrix is the single distance of every (i, j).
    sa, sb = pairs[:40, :2], pairs[100:130, 2:]
    m = distance_matrix(sa, sb)
    assert m.shape == (40, 30)
    want = np.array(
        [[_core.segment_distance(*(x.tolist() for x in (*pa, *pb)))[0] for pb in sb] for pa in sa]
    )
    assert np.array_equal(m.view(np.uint64), want.view(np.uint64))
    assert distance_matrix(sa, np.empty((0, 2, 3))).shape == (40, 0)
    assert segment_distances(np.empty((0, 2, 3)), np.empty((0, 2, 3))).distance.shape == (0,)


def test_classify_three_cases_at_exact_boundaries() -> None:
    for rsum, eps in ((0.75, 0.125), (0.02, 0.002), (0.0187, 0.0013)):
        d = np.array(
            [
                np.nextafter(rsum, np.inf),  # just outside
                rsum,  # D == Rsum: touching
                np.nextafter(rsum - eps, np.inf),  # just above Rsum - eps: touching
                rsum - eps,  # D == Rsum - eps: inside
                0.0,
                np.inf,
            ]
        )
        codes = classify_touch(d, rsum, eps)
        assert codes.dtype == np.int8
        assert codes.tolist() == [0, 1, 1, 2, 2, 0], (rsum, eps)
        # An array of radius sums gives the same.
        assert classify_touch(d, np.full(d.shape, rsum), eps).tolist() == codes.tolist()
    # Zero tolerance: the touching band is empty, D == Rsum is inside.
    assert classify_touch([1.0, 0.5], 0.5, 0.0).tolist() == [0, 2]
    # Shape is kept.
    assert classify_touch(np.ones((2, 3)), 2.0, 0.5).shape == (2, 3)


def test_capsule_touch_on_real_capsules() -> None:
    # Axes parallel at exactly 0.75 apart; radii 0.25 + 0.5 = 0.75 = D: touching.
    a = Capsule([0, 0, 0], [1, 0, 0], 0.25)
    b = Capsule([0, 0.75, 0], [1, 0.75, 0], 0.5)
    assert capsule_touch(a, b, 0.125) == (TouchState.TOUCHING, 0.75)
    # Radii 0.25 + 0.625 = 0.875, eps 0.125: D == Rsum - eps, inside.
    c = Capsule([0, 0.75, 0], [1, 0.75, 0], 0.625)
    assert capsule_touch(a, c, 0.125).state is TouchState.INSIDE
    d = Capsule([0, 0.75, 0], [1, 0.75, 0], 0.25)
    assert capsule_touch(a, d, 0.125).state is TouchState.OUTSIDE
    states, dist = touch_matrix([a], [b, c, d], 0.125)
    assert states.tolist() == [[1, 2, 0]]
    assert dist.tolist() == [[0.75, 0.75, 0.75]]
    assert segments_of([a, b]).shape == (2, 2, 3)


def test_capsule_validation() -> None:
    with pytest.raises(ValueError, match=re.escape("p0 must have shape (3,), got (2,)")):
        Capsule([0, 0], [1, 0, 0], 0.1)
    with pytest.raises(ValueError, match=re.escape("p1 must be finite, got [1.0, nan, 0.0]")):
        Capsule([0, 0, 0], [1, np.nan, 0], 0.1)
    with pytest.raises(ValueError, match=re.escape("radius_m must be a finite number >= 0")):
        Capsule([0, 0, 0], [1, 0, 0], -0.1)
    c = Capsule((0, 0, 0), (0, 0, 0.04), 0.009)
    assert c.p0.dtype == np.float64 and not c.p0.flags.writeable
    assert c.length_m == pytest.approx(0.04)


@pytest.mark.parametrize(
    ("a", "b", "message"),
    [
        (np.zeros((5, 3)), np.zeros((5, 2, 3)), "a must have shape (n, 2, 3), got (5, 3)"),
        (np.zeros((5, 3, 2)), np.zeros((5, 2, 3)), "a must have shape (n, 2, 3), got (5, 3, 2)"),
        (
            np.zeros((5, 2, 3)),
            np.zeros((4, 2, 3)),
            "b must have shape (5, 2, 3) like a, got (4, 2, 3)",
        ),
        (np.zeros((5, 2, 3)), np.zeros(6), "b must have shape (5, 2, 3) like a, got (6,)"),
    ],
)
def test_pairwise_bad_shapes(a: Pairs, b: Pairs, message: str) -> None:
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        segment_distances(a, b)
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        _core.segment_distances(a, b)


def test_matrix_bad_shapes_and_non_finite() -> None:
    with pytest.raises(ValueError, match=re.escape("b must have shape (n, 2, 3), got (2, 2)")):
        distance_matrix(np.zeros((3, 2, 3)), np.zeros((2, 2)))
    bad = np.zeros((3, 2, 3))
    bad[2, 1, 0] = np.nan
    with pytest.raises(ValueError, match=re.escape("a must be finite, but a[2, 1, 0] is NaN")):
        distance_matrix(bad, np.zeros((2, 2, 3)))
    bad[2, 1, 0] = np.inf
    with pytest.raises(ValueError, match=re.escape("b must be finite, but b[2, 1, 0] is inf")):
        segment_distances(np.zeros((3, 2, 3)), bad)


def test_single_bad_points() -> None:
    with pytest.raises(ValueError, match=re.escape("q1 must have shape (3,), got (4,)")):
        segment_distance([0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 1, 0, 0])
    with pytest.raises(ValueError, match=re.escape("p0 must be finite, got [0.0, inf, 0.0]")):
        segment_distance([0, np.inf, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0])
    with pytest.raises(
        ValueError, match=re.escape("q0 must be 3 finite numbers (shape (3,)), got [NaN, 0, 0]")
    ):
        _core.segment_distance([0, 0, 0], [1, 0, 0], [np.nan, 0, 0], [1, 1, 0])


def test_classify_bad_input() -> None:
    with pytest.raises(
        ValueError,
        match=re.escape(
            "radius_sum must be a float or an array of shape (3,) like d, got shape (2,)"
        ),
    ):
        classify_touch(np.ones(3), np.ones(2), 0.1)
    with pytest.raises(ValueError, match=re.escape("d must not contain NaN, but d[1] is NaN")):
        classify_touch([1.0, np.nan], 1.0, 0.1)
    with pytest.raises(
        ValueError, match=re.escape("tolerance must be a finite number >= 0, got -1")
    ):
        classify_touch([1.0], 1.0, -1.0)
    with pytest.raises(ValueError, match=re.escape("radius_sum must be finite, got inf")):
        classify_touch([1.0], np.inf, 0.1)
    with pytest.raises(
        ValueError, match=re.escape("radius_sum must be finite, but radius_sum[0] is NaN")
    ):
        classify_touch([1.0], [np.nan], 0.1)


def test_a_matrix_too_large_for_memory_is_a_memory_error() -> None:
    # Under a 2 GiB address-space limit a 40,000 x 40,000 matrix (12 GiB) cannot be had:
    # it used to abort the process (rc 134); it must raise MemoryError and carry on.
    import subprocess
    import sys

    script = (
        "import resource, numpy as np\n"
        "resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))\n"
        "from handhold.capsule import distance_matrix\n"
        "a = np.zeros((40000, 2, 3))\n"
        "try:\n"
        "    distance_matrix(a, a)\n"
        "except MemoryError as exc:\n"
        "    print(exc)\n"
        "print(distance_matrix(a[:2], a[:3]).shape)\n"
    )
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines() == [
        "a 40000 × 40000 distance matrix needs 11.9 GiB, more than this machine can give; "  # noqa: RUF001
        "compute it in blocks of rows",
        "(2, 3)",
    ]
