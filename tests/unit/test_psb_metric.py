"""Tests for the PSB Rand Index error in ``bench/_psb.py``.

``bench`` is not a package, so the module is imported by file path.
"""

from __future__ import annotations

import importlib.util
import itertools
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

_PSB_FILE = Path(__file__).resolve().parents[2] / "bench" / "_psb.py"

#: Smallest mesh of the PSB subset (octopus, 6,198 faces): keeps the data test fast.
_SMALL_MODEL = 124

#: Upper plausibility bound for a human labelling's PSB score: humans agree to 0.103
#: on average over PSB (0.024 on octopuses); a single segment scores 0.655.
_HUMAN_SCORE_BOUND = 0.2


def _load_psb() -> ModuleType:
    """Import ``bench/_psb.py`` by path under a private module name."""
    name = "_handhold_bench_psb"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, _PSB_FILE)
    assert spec is not None and spec.loader is not None, f"cannot import {_PSB_FILE}"
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


psb = _load_psb()


def _brute_force_error(a: np.ndarray, b: np.ndarray) -> float:
    """Reference 1 - RI: count disagreeing pairs over all unordered face pairs."""
    pairs = list(itertools.combinations(range(len(a)), 2))
    disagree = sum((a[i] == a[j]) != (b[i] == b[j]) for i, j in pairs)
    return disagree / len(pairs)


def test_identical_labellings_give_zero() -> None:
    labels = np.array([0, 0, 1, 2, 2, 2, 1])
    assert psb.rand_index_error(labels, labels) == 0.0


def test_label_permutation_is_invariant() -> None:
    labels = np.array([0, 0, 1, 2, 2, 2, 1, 3])
    renamed = np.array([7, 3, 9, 5])[labels]  # a bijective renaming of 0..3
    assert psb.rand_index_error(labels, renamed) == 0.0


def test_hand_computed_four_faces() -> None:
    # Pairs: (0,1) split by b only, (1,2) and (1,3) split by a only -> 3 of 6 disagree.
    assert psb.rand_index_error([0, 0, 1, 1], [0, 1, 1, 1]) == pytest.approx(0.5)


def test_hand_computed_five_faces() -> None:
    # Same-segment pairs: a {01, 02, 12, 34}, b {01, 23}; the symmetric difference
    # {02, 12, 34, 23} has 4 of the C(5, 2) = 10 pairs.
    a = [0, 0, 0, 1, 1]
    b = [0, 0, 1, 1, 2]
    assert psb.rand_index_error(a, b) == pytest.approx(0.4)
    assert psb.rand_index_error(b, a) == pytest.approx(0.4)


@pytest.mark.parametrize("n", [2, 3, 10, 1001])
def test_one_segment_vs_all_distinct_is_one(n: int) -> None:
    # One segment puts every pair together, all-distinct puts none together: every
    # pair disagrees, so RI = 0 and 1 - RI = 1 exactly.
    assert psb.rand_index_error(np.zeros(n, dtype=int), np.arange(n)) == 1.0


def test_matches_brute_force_on_random_labellings() -> None:
    rng = np.random.default_rng(20090803)
    for _ in range(20):
        n = int(rng.integers(2, 40))
        a = rng.integers(0, 4, size=n)
        b = rng.integers(0, 6, size=n)
        assert psb.rand_index_error(a, b) == pytest.approx(_brute_force_error(a, b), abs=1e-12)


def test_no_overflow_with_many_int32_faces() -> None:
    # C(n, 2) = 2e10 does not fit in int32. One segment vs two halves of n faces:
    # disagreeing pairs = (n / 2)**2, so 1 - RI = n / (2 (n - 1)).
    n = 200_000
    halves = (np.arange(n, dtype=np.int32) >= n // 2).astype(np.int32)
    one = np.zeros(n, dtype=np.int32)
    assert psb.rand_index_error(one, halves) == pytest.approx(n / (2 * (n - 1)), rel=1e-12)


def test_fewer_than_two_faces_is_zero() -> None:
    assert psb.rand_index_error([3], [4]) == 0.0


def test_rejects_mismatched_lengths() -> None:
    with pytest.raises(ValueError, match="length"):
        psb.rand_index_error([0, 1, 2], [0, 1])


def test_missing_data_raises_with_expected_path(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    missing = tmp_path / "no-psb-here"
    monkeypatch.setattr(psb, "PSB_ROOT", missing)
    with pytest.raises(FileNotFoundError, match="no-psb-here"):
        psb.model_ids()


@pytest.mark.shared_data
def test_psb_score_of_a_human_segmentation_is_plausible(
    shared_data: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(psb, "PSB_ROOT", shared_data / "psb")
    humans = psb.human_segmentations(_SMALL_MODEL)
    assert len(humans) > 1
    n_faces = len(humans[0])
    assert all(len(h) == n_faces for h in humans)
    score = psb.psb_score(humans[0], _SMALL_MODEL)
    # The mean includes the zero self-comparison, and the humans do not all agree.
    assert 0.0 < score < _HUMAN_SCORE_BOUND
    single = psb.psb_score(np.zeros(n_faces, dtype=int), _SMALL_MODEL)
    assert score < single
