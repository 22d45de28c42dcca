"""Limb segments (issue 15): a long protrusion is cut where it narrows at a fold (an arm at
the wrist before a hand wider than it), and a uniform limb is not cut. Known answers from
synthetic shapes at two resolutions; the wiring of the segments into the shape graph on a
PSB armadillo."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from handhold import PlumberParams, ShapeAnalysis, analyze, load_mesh, synthetic
from handhold.constrictions import LimbSplitParams, limb_segments

LEVELS = (0, 1)


def _cut_along(shape: synthetic.SyntheticShape, segs: list[np.ndarray]) -> float:
    """Where the cut between the first two segments lies: the mean of the vertices both
    hold, along the first true tube's axis from its start (m)."""
    shared = np.intersect1d(np.unique(shape.faces[segs[0]]), np.unique(shape.faces[segs[1]]))
    axis = shape.tubes[0].axis
    d = (axis[-1] - axis[0]) / np.linalg.norm(axis[-1] - axis[0])
    return float(np.mean((shape.vertices[shared] - axis[0]) @ d))


@pytest.mark.parametrize("level", LEVELS)
def test_arm_is_cut_at_the_wrist(level: int) -> None:
    """The forearm (radius 8 mm) and the hand (a ball twice as wide) as one tube: it is
    cut in two, within one forearm radius of the wrist (where the cylinder meets the
    hand's ball), the forearm's faces in the first segment, the hand's in the second."""
    shape = synthetic.arm_with_hand(edge_length=synthetic.edge_length_for_level(level))
    arm, hand = (t.face_mask for t in shape.tubes)
    faces = np.flatnonzero(arm | hand)
    r = shape.tubes[0].radius_m
    segs = limb_segments(shape.vertices, shape.faces, faces, shape.tubes[0].axis[0], r)
    assert len(segs) == 2
    assert np.array_equal(np.sort(np.concatenate(segs)), faces)
    assert arm[segs[0]].sum() >= 0.9 * arm.sum()
    assert hand[segs[1]].sum() >= 0.97 * hand.sum()
    at, wrist = _cut_along(shape, segs), shape.tubes[0].length_m
    assert abs(at - wrist) <= r, f"cut {at * 1e3:.1f} mm along the arm, wrist {wrist * 1e3:.1f}"


@pytest.mark.parametrize("level", LEVELS)
def test_a_short_forearm_is_cut_at_the_wrist(level: int) -> None:
    """A forearm only 3.2 cm long before the hand (``arm_length_m`` = the hand's
    diameter), measured in radii of the hand (16 mm, as a forearm-and-hand tube's mean
    radius is near its hand's): under 4 radii long, at least
    :attr:`LimbSplitParams.min_length` (3), so it is cut in two within one forearm radius
    of the wrist; with ``min_length=4`` (the earlier default) it stays whole."""
    shape = synthetic.arm_with_hand(
        edge_length=synthetic.edge_length_for_level(level), arm_length_m=0.032
    )
    arm, hand = (t.face_mask for t in shape.tubes)
    faces = np.flatnonzero(arm | hand)
    base, r = shape.tubes[0].axis[0], shape.tubes[1].radius_m
    segs = limb_segments(shape.vertices, shape.faces, faces, base, r)
    assert len(segs) == 2
    assert arm[segs[0]].sum() >= 0.9 * arm.sum()
    assert hand[segs[1]].sum() >= 0.9 * hand.sum()
    at, wrist = _cut_along(shape, segs), shape.tubes[0].length_m
    arm_r = shape.tubes[0].radius_m
    assert abs(at - wrist) <= arm_r, f"cut {at * 1e3:.1f} mm, wrist {wrist * 1e3:.1f}"
    longer = LimbSplitParams(min_length=4.0)
    assert len(limb_segments(shape.vertices, shape.faces, faces, base, r, longer)) == 1


def test_arm_length_is_checked() -> None:
    with pytest.raises(ValueError, match=r"arm_with_hand: arm_length_m = 0\.01 must be in"):
        synthetic.arm_with_hand(arm_length_m=0.01)


@pytest.mark.parametrize("level", LEVELS)
def test_a_narrow_joint_is_cut(level: int) -> None:
    """Two equal capsules end to end, their round ends overlapping in a groove 0.1 radii
    wide (``jointed_limb``: a knee): the smoothed girth dips only 5-10 % there, which
    :attr:`LimbSplitParams.max_neck_ratio` (0.95) takes for a neck at the groove's fold,
    so the limb is cut in two within a tenth of a radius of the groove, each capsule's
    faces on their own side; at 0.9 (the earlier default) it stays whole."""
    shape = synthetic.jointed_limb(edge_length=synthetic.edge_length_for_level(level))
    upper, lower = (t.face_mask for t in shape.tubes)
    faces = np.flatnonzero(upper | lower)
    base, r = shape.tubes[0].axis[0], shape.tubes[0].radius_m
    segs = limb_segments(shape.vertices, shape.faces, faces, base, r)
    assert len(segs) == 2
    assert upper[segs[0]].mean() >= 0.95 and lower[segs[1]].mean() >= 0.95
    at, joint = _cut_along(shape, segs), shape.tubes[0].length_m
    assert abs(at - joint) <= 0.1 * r, f"cut {at * 1e3:.2f} mm, joint {joint * 1e3:.2f}"
    old = LimbSplitParams(max_neck_ratio=0.9)
    assert len(limb_segments(shape.vertices, shape.faces, faces, base, r, old)) == 1


@pytest.mark.parametrize("level", LEVELS)
def test_uniform_limbs_are_not_cut(level: int) -> None:
    """The three cylindrical protrusions of ``protrusions`` (radii 6-12 mm, 4-8 radii
    long) stay whole: one segment each, and three tubes in the analysis."""
    shape = synthetic.protrusions(edge_length=synthetic.edge_length_for_level(level))
    for t in shape.tubes:
        faces = np.flatnonzero(t.face_mask)
        segs = limb_segments(
            shape.vertices, shape.faces, faces, t.axis[0], t.radius_m, LimbSplitParams(min_faces=1)
        )
        assert len(segs) == 1 and np.array_equal(segs[0], faces)
    from handhold import Mesh

    a = analyze(Mesh(shape.vertices, shape.faces))
    assert [t.kind for t in a.tubes] == ["protrusion"] * 3


def test_a_smooth_narrowing_is_no_joint() -> None:
    """A narrowing is a joint only at a concave fold: asked for more fold than the
    synthetic wrist has (``min_crease``), the arm stays whole; with the fold test off,
    the girth's ripples along the forearm are cut too, beside the wrist (the fold keeps
    a smooth tentacle's narrowings whole)."""
    shape = synthetic.arm_with_hand(edge_length=synthetic.edge_length_for_level(0))
    faces = np.flatnonzero(shape.tubes[0].face_mask | shape.tubes[1].face_mask)
    r, base = shape.tubes[0].radius_m, shape.tubes[0].axis[0]
    args = (shape.vertices, shape.faces, faces, base, r)
    assert len(limb_segments(*args, LimbSplitParams(min_crease=50.0))) == 1
    assert len(limb_segments(*args, LimbSplitParams(min_crease=0.0))) >= 3
    assert len(limb_segments(*args, LimbSplitParams(enabled=False))) == 1


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"max_neck_ratio": 1.5}, "LimbSplitParams.max_neck_ratio = 1.5 is out of range"),
        ({"min_segment": 0.0}, "LimbSplitParams.min_segment = 0.0 is out of range"),
        ({"min_rise": 0.5}, "LimbSplitParams.min_rise = 0.5 is out of range"),
    ],
)
def test_bad_limb_params(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        LimbSplitParams(**kwargs)  # type: ignore[arg-type]


def test_bad_split_limbs_flag() -> None:
    with pytest.raises(ValueError, match=r"PlumberParams.split_limbs = 2 is out of range"):
        PlumberParams(split_limbs=2)  # type: ignore[arg-type]


def test_armadillo_arms_are_segments(shared_data: Path, tmp_path: Path) -> None:
    """PSB armadillo 281: its arms and legs come in segments (more tubes than without the
    split), each segment a protrusion whose ``tube`` ends name its neighbour and point
    back, the faces of each unsplit tube shared out among its segments, and the result
    survives a save and load."""
    path = shared_data / "psb" / "off" / "281.off"
    if not path.exists():
        pytest.skip(f"{path} missing")
    mesh = load_mesh(path)
    a = analyze(mesh)
    whole = analyze(mesh, params=PlumberParams(split_limbs=False))
    assert len(a.tubes) >= len(whole.tubes) + 3
    assert {t.kind for t in a.tubes} == {"protrusion"}
    for t in a.tubes[len(whole.tubes) :]:
        # A new segment: its end 0 touches the segment before it (towards the tube's
        # end 0), whose end 1 touches it back.
        end = t.ends[0]
        assert (end.stop, end.touches) == ("tube", "tube"), f"segment {t.id}: {end}"
        back_end = a.tubes[end.touches_id].ends[1]
        assert (back_end.touches, back_end.touches_id) == ("tube", t.id)
    for t in a.tubes:
        assert np.all(a.face_labels[t.faces] == t.id)
        assert all(np.isin(c.faces, t.faces).all() for c in t.caps)
    # Tube faces stay tube faces, body faces body faces.
    assert np.array_equal(a.face_labels < len(a.tubes), whole.face_labels < len(whole.tubes))
    back = ShapeAnalysis.load(a.save(tmp_path / "281.json"))
    assert np.array_equal(back.face_labels, a.face_labels)
    assert len(back.tubes) == len(a.tubes)


def _best_iou(labels: np.ndarray, seg: np.ndarray) -> dict[int, float]:
    """Per human segment, its IoU with the part of ``labels`` that holds most of it."""
    out = {}
    for sid in np.unique(seg):
        h = seg == sid
        ids, counts = np.unique(labels[h], return_counts=True)
        inter = int(counts.max())
        out[int(sid)] = inter / int(h.sum() + (labels == ids[np.argmax(counts)]).sum() - inter)
    return out


def test_whole_shape_round_cuts_the_armadillos_shell(
    shared_data: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """PSB armadillo 284: the body split's last round, on the whole mesh's AGD
    (``BodySplitParams.whole_agd``), cuts its back shell off the torso: for at least half
    the humans, a segment of theirs (at least 5 % of the faces) is matched by one of our
    parts (IoU >= 0.5) that without the round matched it at most 0.4."""
    import functools

    from handhold import constrictions

    root = shared_data / "psb"
    path, seg_dir = root / "off" / "284.off", root / "seg" / "284"
    if not path.exists() or not seg_dir.exists():
        pytest.skip(f"{path} or {seg_dir} missing")
    mesh = load_mesh(path)
    with_round = analyze(mesh).face_labels
    params = functools.partial(constrictions.BodySplitParams, whole_agd=False)
    monkeypatch.setattr(constrictions, "BodySplitParams", params)
    without = analyze(mesh).face_labels
    humans = [np.loadtxt(f, dtype=np.int64) for f in sorted(seg_dir.glob("284_*.seg"))]
    hits = 0
    for h in humans:
        a, b = _best_iou(with_round, h), _best_iou(without, h)
        big = [s for s in a if np.mean(h == s) >= 0.05]
        hits += any(a[s] >= 0.5 and b[s] <= 0.4 for s in big)
    assert hits >= len(humans) / 2, f"{hits} of {len(humans)} humans"


#: PSB models where a limb's end segment held only its cut's section before
#: ``shape._far_section`` (a tube of one section and length 0).
ONE_SECTION_MODELS = (2, 163, 281, 282, 283, 284, 361, 362, 382, 384)


def test_no_segment_is_a_tube_of_one_section(shared_data: Path) -> None:
    """A segment between a cut and the limb's end gets a second section at its far end (a
    plane section halfway to a tip, its border loop where it meets the body): on the PSB
    models whose limb segments had only their cut's section, every tube has at least two
    sections and a length of at least a tenth of its radius."""
    for i in ONE_SECTION_MODELS:
        path = shared_data / "psb" / "off" / f"{i}.off"
        if not path.exists():
            pytest.skip(f"{path} missing")
        a = analyze(load_mesh(path))
        for t in a.tubes:
            assert len(t.sections) >= 2, f"PSB {i} tube {t.id}: {len(t.sections)} section"
            assert t.length_m >= 0.1 * t.average_radius_m, f"PSB {i} tube {t.id}: {t.length_m}"
