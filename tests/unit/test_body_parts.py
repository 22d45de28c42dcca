"""Body parts and the tubes the sweep is too coarse for (issue 15): stubby limbs as long
as they are wide are cut off the body at their junction and made tubes with radii and
axes, a plate on legs stays one body, a flat bar is no tube, each step of a stepped shaft
is a tube of its own radius, and the parts are linked in the shape graph. Known answers
from synthetic shapes, at two resolutions."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
from handhold import Mesh, PlumberParams, ShapeAnalysis, analyze, load_mesh, synthetic
from handhold.constrictions import BodySplitParams, split_bodies
from handhold.part_tubes import loop_aspect
from handhold.synthetic import SyntheticShape

LEVELS = (0, 1)


def _shape(name: str, level: int) -> SyntheticShape:
    return synthetic.PART_SHAPES[name](edge_length=synthetic.edge_length_for_level(level))


@functools.cache
def _analysed(name: str, level: int) -> tuple[SyntheticShape, ShapeAnalysis]:
    shape = _shape(name, level)
    return shape, analyze(Mesh(shape.vertices, shape.faces))


@pytest.fixture(scope="module")
def stubby() -> tuple[SyntheticShape, ShapeAnalysis]:
    """The stubby body split into parts, the stubs left as parts (linked bodies)."""
    shape = _shape("stubby_body", 0)
    return shape, analyze(
        Mesh(shape.vertices, shape.faces), params=PlumberParams(short_tubes=False)
    )


def _main_label(labels: np.ndarray) -> tuple[int, float]:
    """The most common label and the fraction of faces it holds."""
    vals, counts = np.unique(labels, return_counts=True)
    k = int(np.argmax(counts))
    return int(vals[k]), float(counts[k] / counts.sum())


@pytest.mark.parametrize("level", LEVELS)
def test_stubby_limbs_are_parts(level: int) -> None:
    shape, a = _analysed("stubby_body", level)
    rest = ~np.any([t.face_mask for t in shape.tubes], axis=0)
    core, share = _main_label(a.face_labels[rest])
    assert share >= 0.95, f"the ball is cut: only {share:.0%} of it in one part"
    limb_labels = []
    for k, tt in enumerate(shape.tubes):
        lab, share = _main_label(a.face_labels[tt.face_mask])
        # The nearest-surface mask reaches a little onto the junction's fillet.
        assert lab != core, f"limb {k} stays in the body"
        assert share >= 0.6, f"limb {k}: only {share:.0%} in one part"
        limb_labels.append(lab)
    assert len(set(limb_labels)) == 4
    # Each limb is a tube hanging off the ball (one body: the graph links them).
    assert len(a.bodies) == 1 and core == len(a.tubes) and a.graph.body_links == ()
    for lab in limb_labels:
        assert lab < len(a.tubes), "a stub is a tube"
        t = a.tubes[lab]
        assert t.kind == "protrusion"
        assert (t.ends[0].touches, t.ends[0].touches_id) == ("body", 0)
        assert t.ends[1].stop == "cap" and len(t.caps) == 1


@pytest.mark.parametrize("level", LEVELS)
def test_stubby_limbs_have_radii_and_axes(level: int) -> None:
    """Each stub's shaft sections have the limb's radius (16 or 18 mm) and their centres
    lie along its axis."""
    shape, a = _analysed("stubby_body", level)
    for tt in shape.tubes:
        lab, _ = _main_label(a.face_labels[tt.face_mask])
        t = a.tubes[lab]
        assert len(t.sections) >= 4
        widest = max(s.radius_m for s in t.sections)
        assert widest == pytest.approx(tt.radius_m, rel=0.03)
        shaft = [s for s in t.sections if s.radius_m >= 0.9 * widest]
        assert len(shaft) >= 2
        true_dir = tt.axis[-1] - tt.axis[0]
        true_dir /= np.linalg.norm(true_dir)
        ours = t.skeleton[-1] - t.skeleton[0]
        ours /= np.linalg.norm(ours)
        assert ours @ true_dir > np.cos(np.radians(10)), (ours, true_dir)
        # The skeleton runs from the junction towards the tip.
        assert (t.skeleton[0] - tt.axis[0]) @ true_dir < (t.skeleton[-1] - tt.axis[0]) @ true_dir
        for s in shaft:
            off = s.centre - tt.axis[0]
            assert np.linalg.norm(off - (off @ true_dir) * true_dir) < 0.2 * tt.radius_m


@pytest.mark.parametrize("level", LEVELS)
def test_two_legs_come_off_without_the_belly(level: int) -> None:
    """A ball on two stubby legs side by side is the ball and two legs: three parts.
    Below the crotch every level loop runs round both legs, so a cut there would take
    the lower belly with the legs; each leg is cut where it joins the ball
    (``BodySplitParams.join_cut``), and the belly stays with the ball."""
    shape, a = _analysed("two_legged_ball", level)
    assert len(np.unique(a.face_labels)) == 3, np.unique(a.face_labels, return_counts=True)
    rest = ~np.any([t.face_mask for t in shape.tubes], axis=0)
    core, share = _main_label(a.face_labels[rest])
    assert share >= 0.97, f"the ball is cut: only {share:.0%} of it in one part"
    legs = []
    for k, tt in enumerate(shape.tubes):
        lab, share = _main_label(a.face_labels[tt.face_mask])
        # The nearest-surface mask reaches a little onto the ball (measured 100 %).
        assert lab != core and share >= 0.9, f"leg {k}: {share:.0%} in label {lab}"
        legs.append(lab)
    assert len(set(legs)) == 2


@pytest.mark.parametrize(
    ("params", "ball_whole"),
    [
        (BodySplitParams(min_sibling=0, join_cut=False), False),
        (BodySplitParams(min_sibling=0), True),
        (BodySplitParams(join_cut=False), True),
        (BodySplitParams(), True),
    ],
)
def test_two_legs_take_the_belly_without_either_rule(
    params: BodySplitParams, ball_whole: bool
) -> None:
    """Either rule keeps the belly on the ball: the cut at each leg's join, or the level
    cut moved above where the sibling joins (``min_sibling``). Without both one part
    holds the lower belly and both legs' bases."""
    shape = _shape("two_legged_ball", 0)
    fb = np.zeros(len(shape.faces), dtype=np.int64)
    out, n, _ = split_bodies(shape.vertices, shape.faces, fb, 1, params)
    rest = ~np.any([t.face_mask for t in shape.tubes], axis=0)
    _, share = _main_label(out[rest])
    if ball_whole:
        assert n == 3 and share >= 0.97, f"{n} parts, {share:.0%} of the ball in one"
    else:
        assert share < 0.9, f"{share:.0%} of the ball in one part"


def _cut_offsets(shape: SyntheticShape, labels: np.ndarray) -> list[np.ndarray]:
    """Per limb, where its cut lies along its axis, from where the limb's cylinder meets
    the ball (``sqrt(R**2 - r**2)`` from the centre), in limb radii: the midpoints of the
    edges between the limb's part and the ball's."""
    from handhold.constrictions import _face_pairs

    rest = ~np.any([t.face_mask for t in shape.tubes], axis=0)
    core, _ = _main_label(labels[rest])
    pa, pb = _face_pairs(shape.faces)
    out = []
    for tt in shape.tubes:
        lab, _ = _main_label(labels[tt.face_mask])
        assert lab != core
        cut = ((labels[pa] == lab) & (labels[pb] == core)) | (
            (labels[pb] == lab) & (labels[pa] == core)
        )
        fa, fb = np.sort(shape.faces[pa[cut]], axis=1), np.sort(shape.faces[pb[cut]], axis=1)
        # The shared edge of two faces: the two vertices of one that the other has.
        shared = np.array([np.intersect1d(x, y) for x, y in zip(fa, fb, strict=True)])
        mid = shape.vertices[shared].mean(axis=1)
        axis = tt.axis[-1] - tt.axis[0]
        axis /= np.linalg.norm(axis)
        join = np.sqrt(BALL_RADIUS_M**2 - tt.radius_m**2)
        out.append((mid @ axis - join) / tt.radius_m)
    return out


#: The ball of ``stubby_body`` and ``two_legged_ball``.
BALL_RADIUS_M = 0.05


@pytest.mark.parametrize("level", LEVELS)
@pytest.mark.parametrize("name", ["stubby_body", "two_legged_ball"])
def test_limbs_are_cut_where_they_join_the_ball(name: str, level: int) -> None:
    """Each stubby limb's cut lies where its cylinder meets the ball, 90 % of it within
    a third of the limb's radius along the axis (measured 0.02-0.23); the level set's
    cut (``join_cut=False``) lies up to a radius further out (0.33-1.1)."""
    shape = _shape(name, level)
    fb = np.zeros(len(shape.faces), dtype=np.int64)
    out, n, _ = split_bodies(shape.vertices, shape.faces, fb, 1)
    assert n == len(shape.tubes) + 1
    for k, off in enumerate(_cut_offsets(shape, out)):
        far = float(np.percentile(np.abs(off), 90))
        assert far <= 1 / 3, f"limb {k}: 90 % of its cut within {far:.2f} radii of the join"
    old, _, _ = split_bodies(shape.vertices, shape.faces, fb, 1, BodySplitParams(join_cut=False))
    worst = max(float(np.percentile(np.abs(off), 90)) for off in _cut_offsets(shape, old))
    assert worst > 1 / 3, f"the level cut is within {worst:.2f} radii too"


def test_stubby_limbs_are_linked_parts_without_short_tubes(
    stubby: tuple[SyntheticShape, ShapeAnalysis],
) -> None:
    _, a = stubby
    assert a.tubes == () and len(a.bodies) == 5
    assert a.graph.body_links == ((0, 1), (0, 2), (0, 3), (0, 4))


def test_stubby_limbs_stay_in_the_body_without_splitting() -> None:
    shape = _shape("stubby_body", 0)
    a = analyze(Mesh(shape.vertices, shape.faces), params=PlumberParams(split_bodies=False))
    assert a.tubes == () and len(a.bodies) == 1 and a.graph.body_links == ()


@pytest.mark.parametrize("level", LEVELS)
def test_plate_on_legs(level: int) -> None:
    """The plate stays one body: its corners are convex tips whose cut lies at no
    concave fold (``BodySplitParams.min_crease``); the legs are tubes."""
    shape, a = _analysed("plate_on_legs", level)
    assert sorted(t.kind for t in a.tubes) == ["protrusion"] * 4
    for k, tt in enumerate(shape.tubes):
        lab, share = _main_label(a.face_labels[tt.face_mask])
        assert lab < len(a.tubes) and share >= 0.9, f"leg {k}: {share:.0%} in label {lab}"
    plate = ~np.any([t.face_mask for t in shape.tubes], axis=0)
    lab, share = _main_label(a.face_labels[plate])
    assert lab >= len(a.tubes), "the plate is not a tube"
    assert share >= 0.9, f"{share:.0%} of the plate in its body"
    # The legs' tubes reach onto the plate's underside; no other body holds any of it.
    on_bodies = a.face_labels[plate][a.face_labels[plate] >= len(a.tubes)]
    _, body_share = _main_label(on_bodies)
    assert body_share >= 0.99, f"the plate is cut: {body_share:.1%} in one body"


def test_body_links_round_trip(stubby: tuple[SyntheticShape, ShapeAnalysis], tmp_path) -> None:  # type: ignore[no-untyped-def]
    _, a = stubby
    b = ShapeAnalysis.load(a.save(tmp_path / "a.json"))
    assert b.graph.body_links == a.graph.body_links != ()
    g = b.graph.to_networkx()
    a0, a1 = a.graph.body_links[0]
    assert g.has_edge(("body", a0), ("body", a1))


def test_bad_body_links_are_refused(stubby: tuple[SyntheticShape, ShapeAnalysis]) -> None:
    _, a = stubby
    data = a.to_json()
    data["body_links"] = [[0, len(a.bodies)]]
    with pytest.raises(ValueError, match=r"x.json: body_links: expected a list of \[a, b\]"):
        ShapeAnalysis.from_json(data, where="x.json")


def test_split_disabled_keeps_bodies() -> None:
    shape = _shape("stubby_body", 0)
    fb = np.zeros(len(shape.faces), dtype=np.int64)
    out, n, links = split_bodies(shape.vertices, shape.faces, fb, 1, BodySplitParams(enabled=False))
    assert n == 1 and links == [] and np.all(out == 0)
    out, n, links = split_bodies(shape.vertices, shape.faces, fb, 1)
    assert n == 5 and links == [(0, 1), (0, 2), (0, 3), (0, 4)]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"min_kink": -1.0}, "BodySplitParams.min_kink = -1.0 is out of range"),
        ({"min_roundness": 2.0}, "BodySplitParams.min_roundness = 2.0 is out of range"),
        ({"depth": -1}, "BodySplitParams.depth = -1 is out of range"),
        ({"min_sibling": -0.5}, "BodySplitParams.min_sibling = -0.5 is out of range"),
        ({"join_cut": 1}, "BodySplitParams.join_cut = 1 is out of range"),
        ({"whole_n_sources": 0}, "BodySplitParams.whole_n_sources = 0 is out of range"),
    ],
)
def test_bad_split_params(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        BodySplitParams(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("level", LEVELS)
def test_flat_bar_is_not_a_tube(level: int) -> None:
    """A sphere rolls along a flat bar in two loops as along a tube; its sections are six
    times as long as wide, so the sweep drops it (and keeps it without the bound)."""
    shape = _shape("flat_bar", level)
    mesh = Mesh(shape.vertices, shape.faces)
    a = analyze(mesh)
    assert a.tubes == () and len(a.bodies) == 1
    assert sum(s["tubes_dropped_flat"] for s in a.stats) >= 1
    loose = analyze(mesh, params=PlumberParams(max_section_aspect=0.0))
    assert [t.kind for t in loose.tubes] == ["protrusion"]
    aspects = [loop_aspect(s.points) for s in loose.tubes[0].sections]
    # A w x t rectangle's perimeter has principal moments (w^3/6 + w^2 t/2) and
    # (t^3/6 + t^2 w/2) (over 2 (w + t)): 4.13 for 30 x 5 mm.
    w, t = 30.0, 5.0
    want = np.sqrt((w**3 / 6 + w**2 * t / 2) / (t**3 / 6 + t**2 * w / 2))
    assert float(np.median(aspects)) == pytest.approx(want, rel=0.05)


def test_bad_section_aspect_is_refused() -> None:
    with pytest.raises(ValueError, match=r"PlumberParams.max_section_aspect = 0.5 is out of range"):
        PlumberParams(max_section_aspect=0.5)


def test_no_tube_without_length(shared_data: Path) -> None:
    """PSB glasses 41: the sweep at the bridge stops at once on both sides (one section,
    length 0); that is not a tube. The two temples are."""
    path = shared_data / "psb" / "off" / "41.off"
    if not path.exists():
        pytest.skip(f"{path} missing")
    a = analyze(load_mesh(path))
    assert all(len(t.sections) >= 2 and t.length_m > 0 for t in a.tubes)
    assert sum(s["tubes_dropped_short"] for s in a.stats) >= 1
    assert [t.kind for t in a.tubes] == ["protrusion", "protrusion"]


def test_dropped_bridge_is_a_part(shared_data: Path) -> None:
    """PSB glasses 41: the bridge's faces, where the degenerate tube was dropped, are a
    body of their own between the two rims: every human segmentation with one small
    segment (the bridge, under 5 % of the faces) has at least 90 % of it in one of our
    bodies, and that body holds under a third of each of the human's big segments (at
    least 10 % of the faces: the rims, the temples); before, it was in a rim's body."""
    seg_dir = shared_data / "psb" / "seg" / "41"
    path = shared_data / "psb" / "off" / "41.off"
    if not path.exists() or not seg_dir.exists():
        pytest.skip(f"{path} or {seg_dir} missing")
    a = analyze(load_mesh(path))
    humans = [np.loadtxt(f, dtype=np.int64) for f in sorted(seg_dir.glob("41_*.seg"))]
    checked = 0
    for h in humans:
        ids, counts = np.unique(h, return_counts=True)
        small = ids[counts < 0.05 * len(h)]
        if len(small) != 1:
            continue
        bridge = h == small[0]
        lab, share = _main_label(a.face_labels[bridge])
        assert lab >= len(a.tubes) and share >= 0.9, f"bridge: {share:.0%} in label {lab}"
        for sid in ids[counts >= 0.1 * len(h)]:
            held = float(np.mean(a.face_labels[h == sid] == lab))
            assert held < 0.35, f"the bridge's body holds {held:.0%} of segment {sid}"
        checked += 1
    assert checked >= 1


@functools.cache
def _shaft(level: int) -> tuple[SyntheticShape, ShapeAnalysis]:
    return _analysed("stepped_shaft", level)


@pytest.mark.parametrize("level", LEVELS)
def test_stepped_shaft_steps_are_tubes(level: int) -> None:
    """Each step of a stepped shaft (radius 12, 20, 15 mm; the middle one shorter than it
    is wide) is a tube with its own radius, the steps linked in a chain, the flat ends
    the end steps' caps."""
    shape, a = _shaft(level)
    assert len(a.tubes) == 3 and a.bodies == ()
    found = []
    for tt in shape.tubes:
        lab, _ = _main_label(a.face_labels[tt.face_mask])
        t = a.tubes[lab]
        mine = a.face_labels == lab
        iou = (mine & tt.face_mask).sum() / (mine | tt.face_mask).sum()
        assert iou >= 0.95, f"step of radius {tt.radius_m}: IoU {iou:.2f}"
        assert t.kind == "protrusion" and len(t.sections) >= 4
        for s in t.sections:
            assert s.radius_m == pytest.approx(tt.radius_m, rel=0.03)
            assert np.hypot(s.centre[0], s.centre[2]) < 0.05 * tt.radius_m
        lo, hi = tt.axis[0][1], tt.axis[-1][1]
        ys = t.skeleton[:, 1]
        assert lo - 1e-9 <= ys.min() and ys.max() <= hi + 1e-9
        found.append(t)
    ids = [t.id for t in found]
    assert len(set(ids)) == 3
    bottom, middle, top = found

    def touches(t: object) -> set[tuple[str, int]]:
        return {(e.touches, e.touches_id) for e in t.ends}  # type: ignore[attr-defined]

    assert touches(middle) == {("tube", bottom.id), ("tube", top.id)}
    assert ("cap", -1) in touches(bottom) and ("tube", middle.id) in touches(bottom)
    assert ("cap", -1) in touches(top) and ("tube", middle.id) in touches(top)
    assert len(bottom.caps) == 1 and len(top.caps) == 1 and middle.caps == ()


def test_stepped_shaft_without_short_tubes_is_swept() -> None:
    shape = _shape("stepped_shaft", 0)
    a = analyze(Mesh(shape.vertices, shape.faces), params=PlumberParams(short_tubes=False))
    assert len(a.tubes) != 3 or a.bodies != ()


@pytest.mark.parametrize("level", LEVELS)
def test_short_hole_is_a_tunnel(level: int) -> None:
    """A 3 cm hole through a 2 cm plate (shorter than wide): the sweep finds nothing; the
    genus (1) and the loops round the hole give a tunnel of radius 15 mm on the hole's
    wall, both ends on the plate's body."""
    shape, a = _analysed("short_hole_block", level)
    tunnels = a.tubes_of_kind("tunnel")
    assert len(tunnels) == 1
    # The plate's corners are not limbs (a corner the body split cuts off is too short).
    assert a.tubes_of_kind("protrusion") == []
    t, tt = tunnels[0], shape.tubes[0]
    mine = a.face_labels == t.id
    iou = (mine & tt.face_mask).sum() / (mine | tt.face_mask).sum()
    assert iou >= 0.95, f"IoU {iou:.2f}"
    for s in t.sections:
        assert s.radius_m == pytest.approx(tt.radius_m, rel=0.02)
        assert np.hypot(s.centre[0], s.centre[2]) < 0.02 * tt.radius_m
    assert 0.5 * tt.length_m < t.length_m <= tt.length_m
    assert abs(t.sections[0].axis[1]) > 0.99
    ends = {(e.touches, e.touches_id) for e in t.ends}
    assert len(ends) == 1 and next(iter(ends))[0] == "body"
    plain = analyze(Mesh(shape.vertices, shape.faces), params=PlumberParams(short_tubes=False))
    assert plain.tubes_of_kind("tunnel") == []


def test_rocker_arm_bore_is_a_tunnel(shared_data: Path) -> None:
    """The rocker arm (genus 1): its bore, shorter than wide, is a tunnel."""
    a = analyze(load_mesh(shared_data / "meshes" / "rocker-arm.obj"))
    tunnels = a.tubes_of_kind("tunnel")
    assert len(tunnels) == 1
    t = tunnels[0]
    assert t.average_radius_m == pytest.approx(0.124, rel=0.03)
    assert 0 < t.length_m < 2 * t.average_radius_m


@pytest.mark.parametrize("level", LEVELS)
@pytest.mark.parametrize("height", [0.0, 0.03])
def test_cut_loop_length_is_the_level_circle(level: int, height: float) -> None:
    """The own cut loop of a piece (``_loop_length``, the band test's ``L``): on the 5 cm
    sphere with ``f = z``, the cap ``z >= h`` is cut by the circle of radius
    ``sqrt(R^2 - h^2)``; the polygon inscribed in it is at most 1 % shorter. A piece
    whose faces do not cross the level has no loop of its own (0)."""
    from handhold.constrictions import _loop_length

    s = synthetic.sphere(edge_length=synthetic.edge_length_for_level(level))
    f = s.vertices[:, 2].copy()
    cap = f >= height
    want = 2 * np.pi * np.sqrt(0.05**2 - height**2)
    got = _loop_length(f, s.faces, s.vertices, cap, height)
    assert want * 0.99 <= got <= want * 1.0001, (got, want)
    top = f >= 0.049
    assert _loop_length(f, s.faces, s.vertices, top, 0.0) == 0.0
