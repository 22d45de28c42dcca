"""Plumber on synthetic shapes whose tubes, radii and axes are known, at two resolutions."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
from handhold import Mesh, PlumberParams, ShapeAnalysis, _core, analyze, load_mesh, synthetic
from handhold.shape import _CORE_PARAMS, Analyzer
from handhold.synthetic import SyntheticShape, TrueTube, polyline_distance

LEVELS = (0, 1)
SHAPES = ("protrusions", "mug", "snake", "holed_block", "sphere")

#: How each true tube's sweep stops, sorted per tube, in the shape's tube order: a tube
#: reaching the body stops at ``body`` (the loop grows by more than ``growth_factor``),
#: not at ``wide`` (longer than any section), and a free end at ``cap``.
EXPECTED_STOPS = {
    "protrusions": [["body", "cap"]] * 3,
    "mug": [["body", "body"]],
    "snake": [["cap", "cap"]],
    "holed_block": [["body", "body"], ["body", "cap"]],
    "sphere": [],
}

#: A section "lies on the tube wall" when every loop point is this close (relative to
#: the true radius) to the true tube surface; junction loops flare onto the body.
ON_WALL = 0.10


@pytest.fixture(
    scope="module",
    params=[(s, lv) for s in SHAPES for lv in LEVELS],
    ids=lambda p: f"{p[0]}-level{p[1]}",
)
def case(request: pytest.FixtureRequest) -> tuple[SyntheticShape, ShapeAnalysis]:
    name, level = request.param
    shape = synthetic.SHAPES[name](edge_length=synthetic.edge_length_for_level(level))
    return shape, analyze(Mesh(shape.vertices, shape.faces))


def _match(shape: SyntheticShape, a: ShapeAnalysis, tt: TrueTube) -> int:
    """The found tube that holds most of the true tube's faces."""
    counts = [int(np.sum(a.face_labels[tt.face_mask] == t.id)) for t in a.tubes]
    assert counts and max(counts) > 0, f"{shape.name}: no tube covers the true {tt.kind}"
    return int(np.argmax(counts))


def _wall_sections(tt: TrueTube, tube) -> list:  # type: ignore[no-untyped-def]
    out = []
    for s in tube.sections:
        d, arc = polyline_distance(s.points, tt.axis)
        # On the wall: near radius r from the axis, and beside it rather than beyond an
        # end (a point on a hemispherical cap is at distance r from the axis's end point).
        inside = (arc > 0) & (arc < tt.length_m)
        if np.all(np.abs(d - tt.radius_m) <= ON_WALL * tt.radius_m) and inside.all():
            out.append(s)
    return out


def test_tube_count_and_kinds(case: tuple[SyntheticShape, ShapeAnalysis]) -> None:
    shape, a = case
    assert len(a.tubes) == len(shape.tubes), [t.kind for t in a.tubes]
    found = sorted(a.tubes[_match(shape, a, tt)].kind for tt in shape.tubes)
    assert found == sorted(tt.kind for tt in shape.tubes)
    assert len({_match(shape, a, tt) for tt in shape.tubes}) == len(shape.tubes)


def test_faces_labelled(case: tuple[SyntheticShape, ShapeAnalysis]) -> None:
    shape, a = case
    for tt in shape.tubes:
        t = _match(shape, a, tt)
        covered = float(np.mean(a.face_labels[tt.face_mask] == t))
        assert covered >= 0.90, f"{tt.kind}: only {covered:.0%} of its faces labelled"
    if not shape.tubes:
        assert a.face_labels.max() == len(a.tubes) + len(a.bodies) - 1 == 0


def test_sections_and_skeleton(case: tuple[SyntheticShape, ShapeAnalysis]) -> None:
    shape, a = case
    for tt in shape.tubes:
        tube = a.tubes[_match(shape, a, tt)]
        wall = _wall_sections(tt, tube)
        assert len(wall) >= 2, f"{tt.kind}: {len(wall)} sections on the tube wall"
        # The wall sections span most of the tube (junction and cap loops aside).
        centres = np.array([s.centre for s in wall])
        assert np.linalg.norm(centres[0] - centres[-1]) >= 0.4 * tt.length_m or len(wall) >= 3
        for s in wall:
            assert abs(s.radius_m - tt.radius_m) <= 0.05 * tt.radius_m, s.radius_m
            d, _ = polyline_distance(s.centre[None, :], tt.axis)
            assert d[0] <= 0.10 * tt.radius_m, f"skeleton node {d[0]:.2g} m off the axis"
        # Junction flares: at most two sections per end off the wall.
        assert len(tube.sections) - len(wall) <= 4


def test_graph_and_ends(case: tuple[SyntheticShape, ShapeAnalysis]) -> None:
    shape, a = case
    g = a.graph.to_networkx()
    for i, tt in enumerate(shape.tubes):
        tube = a.tubes[_match(shape, a, tt)]
        stops = sorted(e.stop for e in tube.ends)
        assert stops == EXPECTED_STOPS[shape.name][i], f"{tt.kind}: stops {stops}"
        if tt.kind in ("protrusion", "well"):
            assert "cap" in stops
            assert len(tube.caps) == stops.count("cap")
            assert all(len(c.faces) > 0 for c in tube.caps)
        else:
            assert "cap" not in stops
            assert all(e.touches == "body" for e in tube.ends)
        assert g.degree(("tube", tube.id)) == 2


def test_face_labels_partition(case: tuple[SyntheticShape, ShapeAnalysis]) -> None:
    shape, a = case
    n = len(a.tubes) + len(a.bodies)
    assert a.face_labels.shape == (len(shape.faces),)
    assert set(np.unique(a.face_labels)) == set(range(n))
    for t in a.tubes:
        assert np.array_equal(np.sort(t.faces), np.flatnonzero(a.face_labels == t.id))
    assert set(np.unique(a.face_part)) <= {0, 1, 2}


def test_json_round_trip(case: tuple[SyntheticShape, ShapeAnalysis], tmp_path) -> None:  # type: ignore[no-untyped-def]
    _, a = case
    path = a.save(tmp_path / "a.json")
    b = ShapeAnalysis.load(path)
    assert b.to_json() == a.to_json()
    assert path.read_text() == b.save(tmp_path / "b.json").read_text()


def test_growth_factor_decides_where_a_tube_ends() -> None:
    """A tighter growth bound (1.1) still finds the mug's handle, but the first loops that
    flare towards the wall stop its sweeps there: the handle ends short of the walls the
    default (1.5) lets it reach, both ends still stopping at the body."""
    shape = synthetic.mug(edge_length=synthetic.edge_length_for_level(0))
    mesh = Mesh(shape.vertices, shape.faces)
    [loose] = analyze(mesh).tubes
    [strict] = analyze(mesh, params=PlumberParams(growth_factor=1.1)).tubes
    assert loose.kind == strict.kind == "handle"
    assert [e.stop for e in strict.ends] == [e.stop for e in loose.ends] == ["body", "body"]
    assert loose.length_m > 0.98 * shape.tubes[0].length_m
    assert len(strict.sections) < len(loose.sections)
    assert strict.length_m < 0.97 * loose.length_m


def test_a_doubled_growth_factor_stops_at_wide_not_body() -> None:
    """The body-stop threshold matters: at twice the default the junction loops pass the
    growth test and the sweeps stop only where a loop is longer than any section."""
    shape = synthetic.mug(edge_length=synthetic.edge_length_for_level(0))
    mesh = Mesh(shape.vertices, shape.faces)
    doubled = PlumberParams(growth_factor=2 * PlumberParams().growth_factor)
    [tube] = analyze(mesh, params=doubled).tubes
    assert [e.stop for e in tube.ends] == ["wide", "wide"]


def test_end_refinement_reaches_the_junction() -> None:
    shape = synthetic.protrusions(edge_length=synthetic.edge_length_for_level(0))
    mesh = Mesh(shape.vertices, shape.faces)
    plain = analyze(mesh, params=PlumberParams(end_refinements=0))
    refined = analyze(mesh)
    for tt in shape.tubes:
        cover = [
            float(np.mean(x.face_labels[tt.face_mask] == _match(shape, x, tt)))
            for x in (plain, refined)
        ]
        assert cover[1] >= cover[0]
    assert sum(len(t.faces) for t in refined.tubes) > sum(len(t.faces) for t in plain.tubes)


def test_sampled_seeds_agree_with_exact() -> None:
    shape = synthetic.snake(edge_length=synthetic.edge_length_for_level(0))
    mesh = Mesh(shape.vertices, shape.faces)
    exact = analyze(mesh, params=PlumberParams(sample_spacing_factor=0.0))
    sampled = analyze(mesh)
    assert [t.kind for t in exact.tubes] == [t.kind for t in sampled.tubes] == ["protrusion"]
    assert abs(exact.tubes[0].length_m - sampled.tubes[0].length_m) < 0.1 * shape.tubes[0].length_m


def test_too_small_radius_finds_nothing_and_min_cluster_matters() -> None:
    shape = synthetic.snake(edge_length=synthetic.edge_length_for_level(0))
    mesh = Mesh(shape.vertices, shape.faces)
    r = shape.tubes[0].radius_m
    # Below the tube's diameter the bubble is a disc: one loop, no seeds.
    assert analyze(mesh, radii=[1.5 * r]).tubes == ()
    assert len(analyze(mesh, radii=[3 * r]).tubes) == 1
    huge = PlumberParams(min_seed_cluster=10**9)
    assert analyze(mesh, radii=[3 * r], params=huge).tubes == ()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"growth_factor": 0.5},
            "PlumberParams.growth_factor = 0.5 is out of range: expected >= 1",
        ),
        (
            {"max_loop_factor": float("nan")},
            "PlumberParams.max_loop_factor = NaN is out of range: expected > 0",
        ),
        (
            {"sample_spacing_factor": 2.0},
            "PlumberParams.sample_spacing_factor = 2.0 is out of range: expected in [0, 1]",
        ),
        (
            {"min_seed_cluster": 0},
            "PlumberParams.min_seed_cluster = 0 is out of range: expected an integer >= 1",
        ),
        (
            {"max_steps": 2.5},
            "PlumberParams.max_steps = 2.5 is out of range: expected an integer >= 1",
        ),
        (
            {"end_refinements": -1},
            "PlumberParams.end_refinements = -1 is out of range: expected an integer >= 0",
        ),
        (
            {"min_length_factor": float("-inf")},
            "PlumberParams.min_length_factor = -inf is out of range: expected >= 0",
        ),
        (
            {"seed_loop_ratio": 0.99},
            "PlumberParams.seed_loop_ratio = 0.99 is out of range: expected >= 1",
        ),
        # The two that act outside the core are checked in Python, in the same words.
        (
            {"max_edge_factor": -1.0},
            "PlumberParams.max_edge_factor = -1.0 is out of range: expected >= 0",
        ),
        (
            {"split_bodies": 1},
            "PlumberParams.split_bodies = 1 is out of range: expected True or False",
        ),
    ],
)
def test_bad_params(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError) as info:
        PlumberParams(**kwargs)  # type: ignore[arg-type]
    assert str(info.value) == message


def test_the_core_is_the_one_plumber_validator() -> None:
    """Python asks the core (``_core.check_plumber_param``); the core refuses the same value
    in the same words when it is handed it directly (``Analyzer.start``)."""
    mesh = _snake_mesh()[1]
    core = _core.Analyzer(mesh.vertices, mesh.faces)
    bad = {**PlumberParams()._core(), "growth_factor": 0.5}
    message = "PlumberParams.growth_factor = 0.5 is out of range: expected >= 1"
    for call in (
        lambda: core.start(bad),  # type: ignore[arg-type]
        lambda: core.classify(1.0, bad),  # type: ignore[arg-type]
        lambda: _core.check_plumber_param("growth_factor", 0.5),
    ):
        with pytest.raises(ValueError) as info:
            call()
        assert str(info.value) == message
    with pytest.raises(ValueError) as info:
        _core.check_plumber_param("growth", 1.0)
    assert str(info.value) == 'PlumberParams has no field "growth"'
    with pytest.raises(ValueError) as info:
        core.start({"growth_factor": 1.5})
    assert str(info.value) == "PlumberParams.max_loop_factor is missing"
    # Every range edge is accepted.
    PlumberParams(seed_loop_ratio=1, growth_factor=1, min_seed_cluster=1, end_refinements=0)
    PlumberParams(sample_spacing_factor=0.0, min_length_factor=0.0, max_edge_factor=0.0)
    PlumberParams(sample_spacing_factor=1.0)


def test_loop_counts_are_exact_at_every_vertex() -> None:
    """``loop_counts`` passes the parameters to the core with ``sample_spacing_factor`` 0:
    every vertex blows its own bubble. On the snake at R = 3r the tube's vertices have two
    loops; sampled (spacing 1) they would copy a neighbour's count."""
    shape, mesh = _snake_mesh()
    a = Analyzer(mesh)
    r = 3 * shape.tubes[0].radius_m
    counts = a.loop_counts(r)
    assert counts.shape == (len(mesh.vertices),)
    one = _core.Analyzer(mesh.vertices, mesh.faces)
    for v in (0, len(mesh.vertices) // 2, len(mesh.vertices) - 1):
        assert counts[v] == len(a.bubble(vertex=v, radius=r).loops)
    sampled, _, _ = one.classify(r, PlumberParams(sample_spacing_factor=1.0)._core())
    assert not np.array_equal(sampled, counts)


def test_rust_defaults_are_the_python_defaults() -> None:
    """``shape.PlumberParams`` is the one source of the defaults: the run passes every field
    to the core, and the core's ``Default`` (Rust callers, the Rust tests, the exact
    ``loop_counts``) must hold the same values, field for field."""
    python = {f.name: f.default for f in fields(PlumberParams) if f.name in _CORE_PARAMS}
    assert set(python) == _CORE_PARAMS
    assert _core.plumber_defaults() == python


@pytest.mark.parametrize("radius", [0.0, -1.0, float("inf")])
def test_bad_radius(radius: float) -> None:
    shape = synthetic.sphere(edge_length=synthetic.edge_length_for_level(0))
    with pytest.raises(ValueError, match="every radius must be a positive number"):
        analyze(Mesh(shape.vertices, shape.faces), radii=[radius])


def _snake_mesh() -> tuple[SyntheticShape, Mesh]:
    shape = synthetic.snake(edge_length=synthetic.edge_length_for_level(0))
    return shape, Mesh(shape.vertices, shape.faces)


def test_max_loop_factor_bounds_sections() -> None:
    """At R = 3r a section is 2πr ≈ 0.67 πR long: a bound of 0.5 πR admits no seed."""
    shape, mesh = _snake_mesh()
    r = shape.tubes[0].radius_m
    assert len(analyze(mesh, radii=[3 * r]).tubes) == 1
    tight = analyze(mesh, radii=[3 * r], params=PlumberParams(max_loop_factor=0.5))
    assert tight.tubes == () and tight.stats[0]["seed_vertices"] == 0


def test_seed_loop_ratio_filters_unequal_loops() -> None:
    shape, mesh = _snake_mesh()
    r = shape.tubes[0].radius_m
    loose = analyze(mesh, radii=[3 * r]).stats[0]["seed_vertices"]
    strict = analyze(mesh, radii=[3 * r], params=PlumberParams(seed_loop_ratio=1.0))
    assert strict.stats[0]["seed_vertices"] < loose


def test_min_length_factor_drops_short_tubes() -> None:
    shape, mesh = _snake_mesh()
    r = shape.tubes[0].radius_m
    a = analyze(mesh, radii=[3 * r], params=PlumberParams(min_length_factor=1000.0))
    assert a.tubes == () and a.stats[0]["tubes_dropped_short"] == 1
    assert np.all(a.face_part == 0)


def test_max_steps_stalls_the_sweep() -> None:
    shape, mesh = _snake_mesh()
    r = shape.tubes[0].radius_m
    full = analyze(mesh, radii=[3 * r]).tubes[0]
    short = analyze(mesh, radii=[3 * r], params=PlumberParams(max_steps=1)).tubes[0]
    assert [e.stop for e in short.ends] == ["stalled", "stalled"]
    assert short.length_m < 0.5 * full.length_m


def test_section_radii_are_metres_whatever_the_file_unit(tmp_path: Path) -> None:
    """``Section.radius_m`` is metres: the same snake written in millimetres and loaded
    with ``unit="mm"`` gives the section radii of the metre mesh (and the true radius),
    at the same sphere radii in metres."""
    import trimesh

    shape, mesh = _snake_mesh()
    r = shape.tubes[0].radius_m
    path = tmp_path / "snake_mm.obj"
    trimesh.Trimesh(mesh.vertices * 1000.0, mesh.faces, process=False).export(path)
    in_mm = load_mesh(path, unit="mm")
    assert in_mm.diagonal == pytest.approx(mesh.diagonal, rel=1e-9)
    a_m, a_mm = (analyze(m, radii=[3 * r]) for m in (mesh, in_mm))
    assert len(a_m.tubes) == len(a_mm.tubes) == 1
    radii_m = [s.radius_m for s in a_m.tubes[0].sections]
    radii_mm = [s.radius_m for s in a_mm.tubes[0].sections]
    assert radii_mm == pytest.approx(radii_m, rel=1e-6)
    assert a_mm.tubes[0].average_radius_m == pytest.approx(r, rel=0.02)
