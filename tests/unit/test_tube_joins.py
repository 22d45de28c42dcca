"""Tubes joined where the sweep broke one feature in two (:mod:`handhold.tube_joins`):
a fuselage through its wing is one tube; two equal bars crossing stay four arms."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from handhold import synthetic
from handhold.mesh import Mesh
from handhold.shape import PlumberParams, ShapeAnalysis, analyze
from handhold.synthetic import SyntheticShape
from handhold.tube_joins import JoinParams


@functools.cache
def _analysed(name: str, level: int, join: bool = True) -> tuple[SyntheticShape, ShapeAnalysis]:
    shape = synthetic.PART_SHAPES[name](edge_length=synthetic.edge_length_for_level(level))
    a = analyze(Mesh(shape.vertices, shape.faces), params=PlumberParams(join_tubes=join))
    return shape, a


def _share(tube_faces: np.ndarray, mask: np.ndarray) -> float:
    """The fraction of the faces of ``mask`` that the tube holds."""
    return float(np.isin(np.flatnonzero(mask), tube_faces).mean())


@pytest.mark.parametrize("level", [0, 1])
def test_winged_fuselage_is_one_tube(level: int) -> None:
    """The fuselage, swept from each end up to the wing, is one tube from cap to cap;
    the wing is flat (no tube) and its two halves are bodies."""
    shape, a = _analysed("winged_fuselage", level)
    (fuselage,) = shape.tubes
    assert len(a.tubes) == 1
    (t,) = a.tubes
    assert _share(t.faces, fuselage.face_mask) >= 0.97
    wing = ~fuselage.face_mask
    # Of the wing, the tube holds only the strip next to the fuselage: faces within
    # JoinParams.band_radius fuselage radii of its axis (X), one edge of slack.
    held = np.intersect1d(t.faces, np.flatnonzero(wing))
    c = shape.vertices[shape.faces[held]].mean(axis=1)
    limit = JoinParams().band_radius * fuselage.radius_m + shape.edge_length_m
    assert np.hypot(c[:, 1], c[:, 2]).max() <= limit
    assert _share(t.faces, wing) <= 0.05
    assert [e.stop for e in t.ends] == ["cap", "cap"]
    # The skeleton runs from cap to cap: the true axis joins the cap centres, the first
    # and last sections lie a little inside the caps.
    assert fuselage.length_m <= t.length_m <= fuselage.length_m + 2 * fuselage.radius_m
    assert t.average_radius_m == pytest.approx(fuselage.radius_m, rel=0.1)
    centres = np.array([s.centre for s in t.sections])
    step = np.diff(centres[:, 0])  # sections in order along the fuselage, either way
    assert np.all(step > 0) or np.all(step < 0)
    halves = sorted(len(b.faces) for b in a.bodies)
    assert len(halves) == 2 and halves[0] >= 0.45 * int(wing.sum())


def test_winged_fuselage_without_joins_is_two_tubes() -> None:
    """What the join mends: the plain sweep gives the fuselage as two tubes, each
    stopped at the wing (``PlumberParams(join_tubes=False)``)."""
    shape, a = _analysed("winged_fuselage", 0, join=False)
    (fuselage,) = shape.tubes
    assert len(a.tubes) == 2
    for t in a.tubes:
        assert 0.35 <= _share(t.faces, fuselage.face_mask) <= 0.55


@pytest.mark.parametrize("level", [0, 1])
def test_crossed_bars_stay_four_arms(level: int) -> None:
    """Two equal bars crossing: the arms of each bar face each other through the
    crossing, but the other bar is as thick, so none goes through (a plier's jaw and
    the handle in line with it are two parts)."""
    shape, a = _analysed("crossed_bars", level)
    assert len(a.tubes) == 4
    for bar in shape.tubes:
        shares = sorted(_share(t.faces, bar.face_mask) for t in a.tubes)
        assert shares[-1] <= 0.6 and shares[-2] >= 0.3  # two arms of about half each


@pytest.mark.parametrize("level", [0, 1])
def test_thick_bar_goes_through_a_thin_one(level: int) -> None:
    """A thick bar crossed by a thin one: the thick one is one tube through the
    crossing, the thin one two tubes, each ending on the thick one (the junction is used
    by one tube only)."""
    shape, a = _analysed("thick_thin_cross", level)
    thick, thin = shape.tubes
    assert len(a.tubes) == 3
    (trunk,) = [t for t in a.tubes if _share(t.faces, thick.face_mask) >= 0.9]
    assert [e.stop for e in trunk.ends] == ["cap", "cap"]
    arms = [t for t in a.tubes if t is not trunk]
    for t in arms:
        assert 0.4 <= _share(t.faces, thin.face_mask) <= 0.6
        assert ("tube", trunk.id) in [(e.touches, e.touches_id) for e in t.ends]


@pytest.mark.parametrize("level", [0, 1])
def test_tapered_horn_tip_and_next_scale_are_one_tube(level: int) -> None:
    """The horn's thin end, swept at a small scale until it outgrew the sphere, and the
    stretch a larger scale found next to it are one tube: exactly the faces of the two
    plain-sweep tubes (and the few rings between), from the tip's cap on, thickening."""
    _, plain = _analysed("tapered_horn", level, join=False)
    shape, a = _analysed("tapered_horn", level)
    assert len(plain.tubes) == 2
    assert sorted(e.stop for t in plain.tubes for e in t.ends) == ["cap", "tube", "wide", "wide"]
    assert len(a.tubes) == 1
    (t,) = a.tubes
    both = np.union1d(plain.tubes[0].faces, plain.tubes[1].faces)
    assert np.isin(both, t.faces).all()
    # Besides them, exactly the small body the plain sweep left between the two.
    extra = np.setdiff1d(t.faces, both)
    assert any(np.array_equal(np.sort(b.faces), extra) for b in plain.bodies)
    assert len(extra) < 0.1 * len(both)
    assert t.ends[0].stop == "cap"
    y = np.array([s.centre[1] for s in t.sections])
    assert np.all(np.diff(y) > 0)  # from the tip (y = 0) towards the base
    radii = [s.radius_m for s in t.sections]
    assert radii[-1] > 1.5 * radii[0]
    assert t.scale_index == max(p.scale_index for p in plain.tubes)
    del shape


def test_join_tubes_param_is_checked() -> None:
    with pytest.raises(
        ValueError, match=r"^PlumberParams\.join_tubes = 1 is out of range: expected True or False$"
    ):
        PlumberParams(join_tubes=1)  # type: ignore[arg-type]
