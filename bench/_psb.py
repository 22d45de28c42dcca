"""Princeton Segmentation Benchmark (PSB) helpers for Handhold benchmarks.

The PSB subset lives outside the repository, in ``../shared/data/psb`` relative to
the repository root (see ``../shared/data/README.md``)::

    psb/off/<id>.off              the mesh
    psb/seg/<id>/<id>_<k>.seg     one human segmentation per file, one id per face

Segmentation quality is scored the PSB way (Chen, Golovinskiy and Funkhouser,
"A Benchmark for 3D Mesh Segmentation", SIGGRAPH 2009): one minus the Rand Index
over faces between a computed labelling and each human labelling of the model,
averaged over the humans (lower is better). Every face counts as one element,
whatever its area, and pairs are counted over all ``n (n - 1) / 2`` face pairs.

This module is not part of the ``handhold`` package; tests import it by path.
The data directory is only checked when a function needs it, so
:func:`rand_index_error` works without the data.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import numpy.typing as npt

__all__ = [
    "CATEGORIES",
    "PSB_ROOT",
    "category",
    "human_segmentations",
    "model_ids",
    "off_path",
    "psb_score",
    "rand_index_error",
]

#: Repository root: this file is ``<repo>/bench/_psb.py``.
_REPO_ROOT = Path(__file__).resolve().parent.parent

#: Where the PSB subset is expected: ``$HANDHOLD_TEST_DATA/psb``, else
#: ``<repo>/../shared/data/psb``.
PSB_ROOT: Path = (
    Path(os.environ["HANDHOLD_TEST_DATA"]) / "psb"
    if os.environ.get("HANDHOLD_TEST_DATA")
    else _REPO_ROOT / ".." / "shared" / "data" / "psb"
).resolve()

#: PSB model id ranges present in the subset, and their category names
#: (from ``../shared/data/README.md``). PSB numbers 20 models per category;
#: the subset keeps the first four of each listed category.
CATEGORIES: dict[range, str] = {
    range(1, 5): "human",
    range(21, 25): "cup",
    range(41, 45): "glasses",
    range(61, 65): "airplane",
    range(81, 85): "ant",
    range(101, 105): "chair",
    range(121, 125): "octopus",
    range(141, 145): "table",
    range(161, 165): "teddy",
    range(181, 185): "hand",
    range(201, 205): "plier",
    range(221, 225): "fish",
    range(241, 245): "bird",
    range(281, 285): "armadillo",
    range(301, 305): "bust",
    range(321, 325): "mech",
    range(341, 345): "bearing",
    range(361, 365): "vase",
    range(381, 385): "fourleg",
}


def _require_root() -> Path:
    """Return :data:`PSB_ROOT`, or raise if the PSB data is not there.

    Returns
    -------
    pathlib.Path
        The PSB data directory.

    Raises
    ------
    FileNotFoundError
        If ``PSB_ROOT/off`` or ``PSB_ROOT/seg`` does not exist.
    """
    for sub in ("off", "seg"):
        if not (PSB_ROOT / sub).is_dir():
            raise FileNotFoundError(
                f"PSB data not found: expected the directory {PSB_ROOT / sub} "
                f"(the repository's ../shared/data/psb, resolved from {_REPO_ROOT}); "
                "see ../shared/data/README.md"
            )
    return PSB_ROOT


def category(model_id: int) -> str:
    """Return the PSB category name of a model id.

    Parameters
    ----------
    model_id : int
        PSB model id.

    Returns
    -------
    str
        Category name, a value of :data:`CATEGORIES`.

    Raises
    ------
    KeyError
        If the id is in none of the ranges of :data:`CATEGORIES`.

    Examples
    --------
    >>> category(121)
    'octopus'
    """
    for ids, name in CATEGORIES.items():
        if model_id in ids:
            return name
    raise KeyError(f"PSB model id {model_id} is not in any category of the subset")


def model_ids() -> list[int]:
    """List the ids of the PSB models present on disk.

    Returns
    -------
    list of int
        Sorted ids of every ``off/<id>.off`` file.

    Raises
    ------
    FileNotFoundError
        If the PSB data directory is missing.
    """
    root = _require_root()
    return sorted(int(p.stem) for p in (root / "off").glob("*.off") if p.stem.isdigit())


def off_path(model_id: int) -> Path:
    """Return the path of a PSB model's OFF mesh.

    Parameters
    ----------
    model_id : int
        PSB model id.

    Returns
    -------
    pathlib.Path
        ``PSB_ROOT/off/<id>.off``.

    Raises
    ------
    FileNotFoundError
        If the data directory or this model's file is missing.
    """
    path = _require_root() / "off" / f"{model_id}.off"
    if not path.is_file():
        raise FileNotFoundError(f"PSB mesh not found: expected {path}")
    return path


def _read_seg(path: Path) -> npt.NDArray[np.int64]:
    """Read a ``.seg`` file (one integer segment id per line).

    Parameters
    ----------
    path : pathlib.Path
        File to read.

    Returns
    -------
    numpy.ndarray
        1-D int64 array, one entry per face.
    """
    return np.array(path.read_text().split(), dtype=np.int64)


def _seg_index(path: Path) -> int:
    """Return ``k`` from a file named ``<id>_<k>.seg``."""
    return int(path.stem.rsplit("_", 1)[1])


def human_segmentations(model_id: int) -> list[npt.NDArray[np.int64]]:
    """Load every human segmentation of a PSB model.

    Parameters
    ----------
    model_id : int
        PSB model id.

    Returns
    -------
    list of numpy.ndarray
        One 1-D int64 array of per-face segment ids per ``<id>_<k>.seg`` file,
        sorted by ``k`` numerically (so ``_10`` comes after ``_9``).

    Raises
    ------
    FileNotFoundError
        If the data directory is missing or the model has no ``.seg`` files.
    """
    seg_dir = _require_root() / "seg" / str(model_id)
    files = sorted(seg_dir.glob(f"{model_id}_*.seg"), key=_seg_index)
    if not files:
        raise FileNotFoundError(f"no PSB human segmentations found: expected {seg_dir}/*.seg")
    return [_read_seg(f) for f in files]


def _pairs(counts: npt.NDArray[np.int64]) -> int:
    """Return ``sum(c * (c - 1) / 2)``: the number of unordered pairs within groups.

    Parameters
    ----------
    counts : numpy.ndarray
        Int64 group sizes.

    Returns
    -------
    int
        Exact pair count (a Python int; int64 cannot overflow for any mesh that
        fits in memory, since ``c * (c - 1) < 2**63`` for ``c < 3e9``).
    """
    return int(np.sum(counts * (counts - 1)) // 2)


def rand_index_error(labels_a: npt.ArrayLike, labels_b: npt.ArrayLike) -> float:
    """Return one minus the Rand Index between two labellings of the same faces.

    Each face is one element (no area weighting). Over all ``n (n - 1) / 2``
    unordered face pairs, the result is the fraction of pairs on which the two
    labellings disagree (same segment in one, different segments in the other)::

        1 - RI = (sum_i C(a_i, 2) + sum_j C(b_j, 2) - 2 sum_ij C(n_ij, 2)) / C(n, 2)

    where ``n_ij`` is the contingency table (faces labelled ``i`` in ``a`` and
    ``j`` in ``b``) and ``a_i``, ``b_j`` its row and column sums. It is computed
    from the contingency table in O(n log n), with exact integer pair counts.
    Labels are arbitrary values compared for equality only, so the result is
    invariant to renaming labels. Segment ids are taken as given: a label that
    covers several disconnected patches counts as one segment.

    Parameters
    ----------
    labels_a, labels_b : array_like
        1-D per-face labels of equal length.

    Returns
    -------
    float
        ``1 - RI`` in ``[0, 1]``; 0 means identical partitions. With fewer than
        two faces there are no pairs and the result is 0.

    Raises
    ------
    ValueError
        If the inputs are not 1-D or their lengths differ.

    Examples
    --------
    >>> rand_index_error([0, 0, 1, 1], [5, 5, 7, 7])
    0.0
    >>> round(rand_index_error([0, 0, 1, 1], [0, 1, 1, 1]), 4)  # 3 of 6 pairs differ
    0.5
    """
    a = np.asarray(labels_a)
    b = np.asarray(labels_b)
    if a.ndim != 1 or b.ndim != 1:
        raise ValueError(f"labellings must be 1-D, got shapes {a.shape} and {b.shape}")
    if a.shape != b.shape:
        raise ValueError(f"labellings differ in length: {a.shape[0]} vs {b.shape[0]} faces")
    n = a.shape[0]
    if n < 2:  # fewer than two faces: no pairs to disagree on
        return 0.0
    _, ia = np.unique(a, return_inverse=True)
    _, ib = np.unique(b, return_inverse=True)
    ia = ia.astype(np.int64).ravel()
    ib = ib.astype(np.int64).ravel()
    n_b = int(ib.max()) + 1
    # Sparse contingency table: count each occupied (label_a, label_b) cell.
    _, cell_counts = np.unique(ia * n_b + ib, return_counts=True)
    a_counts = np.bincount(ia).astype(np.int64)
    b_counts = np.bincount(ib).astype(np.int64)
    disagreeing = _pairs(a_counts) + _pairs(b_counts) - 2 * _pairs(cell_counts.astype(np.int64))
    total = n * (n - 1) // 2
    return float(disagreeing) / float(total)


def psb_score(labels: npt.ArrayLike, model_id: int) -> float:
    """Score a labelling of a PSB model: mean ``1 - RI`` over its human segmentations.

    Parameters
    ----------
    labels : array_like
        1-D per-face segment ids, in the face order of ``off_path(model_id)``.
    model_id : int
        PSB model id.

    Returns
    -------
    float
        Mean of :func:`rand_index_error` against each human segmentation
        (lower is better).

    Raises
    ------
    FileNotFoundError
        If the PSB data for this model is missing.
    ValueError
        If ``labels`` does not have one entry per face.
    """
    humans = human_segmentations(model_id)
    return float(np.mean([rand_index_error(labels, h) for h in humans]))


def scaled_cups(size_m: float) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """PSB cups 21-24 centred and scaled so each one's largest extent is ``size_m`` (a
    real cup's size): (name, vertices (n, 3), faces (m, 3))."""
    import handhold

    out = []
    for i in (21, 22, 23, 24):
        m = handhold.load_mesh(off_path(i))
        v = m.vertices - m.vertices.mean(axis=0)
        v *= size_m / float((v.max(axis=0) - v.min(axis=0)).max())
        out.append((f"PSB cup {i}", v, m.faces))
    return out
