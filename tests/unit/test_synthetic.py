"""Tests of handhold.synthetic: every shape at two resolutions is a clean closed mesh whose
ground-truth tubes are where they claim to be."""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from handhold import synthetic as syn
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

NAMES = ["protrusions", "mug", "snake", "holed_block", "sphere"]
LEVELS = [0, 1]
CASES = [(name, level) for name in NAMES for level in LEVELS]
IDS = [f"{name}-L{level}" for name, level in CASES]

EXPECTED_GENUS = {"protrusions": 0, "mug": 1, "snake": 0, "holed_block": 1, "sphere": 0}
EXPECTED_KINDS = {
    "protrusions": ["protrusion", "protrusion", "protrusion"],
    "mug": ["handle"],
    "snake": ["protrusion"],
    "holed_block": ["tunnel", "well"],
    "sphere": [],
}

# Tolerances, relative to the tube radius unless stated.
WALL_TOLERANCE = 0.05
"""Wall-face centroids must lie within 5 % of the radius from the axis: the chord sag of the
coarsest level's 6 mm tubes costs up to ~4.5 %."""
VERTEX_MEDIAN_TOLERANCE = 0.005
"""Half of a tube's wall vertices lie within 0.5 % of the radius: parametric vertices are
exact; only seam vertices sit on the other, faceted surface."""
AREA_TOLERANCE = 0.04
"""A tube's masked area matches its analytic area within 4 % (facets lose ~1.5 %)."""


@functools.cache
def shape(name: str, level: int) -> Any:
    return syn.SHAPES[name](edge_length=syn.edge_length_for_level(level))


def edges_of(faces: np.ndarray) -> np.ndarray:
    return np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])


def brute_polyline_distance(points: np.ndarray, line: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance to a polyline and arc length of the nearest point, by checking every segment."""
    a, b = line[:-1], line[1:]
    ab = b - a
    seg_len = np.linalg.norm(ab, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    best_d = np.full(len(points), np.inf)
    best_s = np.zeros(len(points))
    for start in range(0, len(points), 512):
        p = points[start : start + 512]
        t = np.einsum("pkj,kj->pk", p[:, None, :] - a[None], ab) / (seg_len**2)
        t = np.clip(t, 0.0, 1.0)
        foot = a[None] + t[..., None] * ab[None]
        d = np.linalg.norm(p[:, None, :] - foot, axis=2)
        k = np.argmin(d, axis=1)
        rows = np.arange(len(p))
        best_d[start : start + 512] = d[rows, k]
        best_s[start : start + 512] = cum[k] + t[rows, k] * seg_len[k]
    return best_d, best_s


def face_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return np.asarray(0.5 * np.linalg.norm(cross, axis=1), dtype=np.float64)


# --------------------------------------------------------------------------------------
# Mesh validity
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(("name", "level"), CASES, ids=IDS)
def test_arrays_and_metadata(name: str, level: int) -> None:
    s = shape(name, level)
    assert s.name == name
    assert s.vertices.dtype == np.float64 and s.vertices.ndim == 2 and s.vertices.shape[1] == 3
    assert s.faces.dtype == np.int64 and s.faces.ndim == 2 and s.faces.shape[1] == 3
    assert not s.vertices.flags.writeable and not s.faces.flags.writeable
    assert s.edge_length_m == syn.edge_length_for_level(level)
    assert s.genus == EXPECTED_GENUS[name]
    assert [t.kind for t in s.tubes] == EXPECTED_KINDS[name]
    assert np.isfinite(s.vertices).all()
    assert s.faces.min() >= 0 and s.faces.max() < len(s.vertices)
    assert len(np.unique(s.faces)) == len(s.vertices), "unreferenced vertices"


@pytest.mark.parametrize(("name", "level"), CASES, ids=IDS)
def test_closed_oriented_two_manifold(name: str, level: int) -> None:
    s = shape(name, level)
    faces = s.faces
    n = len(s.vertices)
    assert (faces[:, 0] != faces[:, 1]).all() and (faces[:, 1] != faces[:, 2]).all()
    assert (faces[:, 0] != faces[:, 2]).all()
    directed = edges_of(faces)
    keys = directed[:, 0] * n + directed[:, 1]
    unique, counts = np.unique(keys, return_counts=True)
    assert counts.max() == 1, "a directed edge is used twice (inconsistent winding or non-manifold)"
    reverse = directed[:, 1] * n + directed[:, 0]
    assert np.isin(reverse, unique).all(), "an edge has no opposite half-edge (open boundary)"
    # Hence every undirected edge is in exactly two faces, with opposite orientations.
    assert face_areas(s.vertices, faces).min() > 0.0


@pytest.mark.parametrize(("name", "level"), CASES, ids=IDS)
def test_vertex_manifold(name: str, level: int) -> None:
    """Each vertex's faces form a single fan (no pinched vertices)."""
    s = shape(name, level)
    faces, n = s.faces, len(s.vertices)
    # Around vertex v, face (v, a, b) links a -> b; a single cycle per vertex means one fan.
    rolled = [faces, np.roll(faces, -1, axis=1), np.roll(faces, -2, axis=1)]
    center = np.concatenate([r[:, 0] for r in rolled])
    nxt = np.concatenate([r[:, 1] for r in rolled])
    prv = np.concatenate([r[:, 2] for r in rolled])
    valence = np.bincount(center, minlength=n)
    # Build per-vertex successor maps and walk one cycle from each vertex's first wedge.
    order = np.argsort(center, kind="stable")
    start = np.concatenate([[0], np.cumsum(valence)])
    for v in range(0, n, max(1, n // 2000)):  # a spread-out sample keeps this fast
        wedges = order[start[v] : start[v + 1]]
        succ = dict(zip(nxt[wedges].tolist(), prv[wedges].tolist(), strict=True))
        first = next(iter(succ))
        cur, steps = succ[first], 1
        while cur != first:
            cur = succ[cur]
            steps += 1
            assert steps <= valence[v]
        assert steps == valence[v], f"vertex {v} has more than one fan"


@pytest.mark.parametrize(("name", "level"), CASES, ids=IDS)
def test_no_duplicate_vertices(name: str, level: int) -> None:
    s = shape(name, level)
    pairs = cKDTree(s.vertices).query_pairs(1e-9)
    assert not pairs


@pytest.mark.parametrize(("name", "level"), CASES, ids=IDS)
def test_outward_positive_volume(name: str, level: int) -> None:
    s = shape(name, level)
    tri = s.vertices[s.faces]
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    assert volume > 0.0
    expected = {
        "sphere": 4.0 / 3.0 * math.pi * 0.05**3,
        "snake": math.pi * 0.01**2 * 0.4 + 4.0 / 3.0 * math.pi * 0.01**3,
        "holed_block": 0.12 * 0.06 * 0.06 - math.pi * 0.008**2 * (0.06 + 0.04),
    }
    if name in expected:
        assert volume == pytest.approx(expected[name], rel=0.02)


@pytest.mark.parametrize(("name", "level"), CASES, ids=IDS)
def test_single_component_and_genus(name: str, level: int) -> None:
    s = shape(name, level)
    faces, n = s.faces, len(s.vertices)
    e = edges_of(faces)
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    n_components, _ = connected_components(graph, directed=False)
    assert n_components == 1
    undirected = np.unique(np.sort(e, axis=1), axis=0)
    euler = n - len(undirected) + len(faces)
    assert euler == 2 - 2 * s.genus


@pytest.mark.parametrize(("name", "level"), CASES, ids=IDS)
def test_max_edge_length(name: str, level: int) -> None:
    s = shape(name, level)
    tri = s.vertices[s.faces]
    lengths = np.linalg.norm(tri - np.roll(tri, -1, axis=1), axis=2)
    assert lengths.max() <= s.edge_length_m
    # Reasonably uniform: no needle-thin or huge-range meshes.
    assert np.median(lengths) > 0.5 * s.edge_length_m


@pytest.mark.parametrize(("name", "level"), CASES, ids=IDS)
def test_triangle_quality(name: str, level: int) -> None:
    s = shape(name, level)
    tri = s.vertices[s.faces]
    worst = np.full(len(tri), np.pi)
    for i in range(3):
        u = tri[:, (i + 1) % 3] - tri[:, i]
        v = tri[:, (i + 2) % 3] - tri[:, i]
        cos = np.einsum("ij,ij->i", u, v) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
        worst = np.minimum(worst, np.arccos(np.clip(cos, -1, 1)))
    worst_deg = np.degrees(worst)
    assert np.percentile(worst_deg, 1) > 15.0
    assert worst_deg.min() > 2.0  # only CSG seams have thin triangles, and few of them


def test_face_counts_and_level_order() -> None:
    for name in NAMES:
        coarse, fine = shape(name, 0), shape(name, 1)
        assert len(coarse.faces) < len(fine.faces) < 40_000


def test_deterministic() -> None:
    for name in NAMES:
        a = syn.SHAPES[name](edge_length=0.005)
        b = syn.SHAPES[name](edge_length=0.005)
        assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
        for ta, tb in zip(a.tubes, b.tubes, strict=True):
            assert np.array_equal(ta.face_mask, tb.face_mask)


# --------------------------------------------------------------------------------------
# Ground truth
# --------------------------------------------------------------------------------------


def expected_tube_area(name: str, index: int) -> float:
    """Analytic area (m^2) of the faces a tube's mask should cover."""
    if name == "protrusions":
        radius, axis_len = [(0.006, 0.040), (0.009, 0.050), (0.012, 0.060)][index]
        body = 0.05
        exposed = axis_len + body - math.sqrt(body**2 - radius**2)
        return 2 * math.pi * radius * exposed + 2 * math.pi * radius**2
    if name == "mug":
        return 2 * math.pi * 0.006 * math.pi * 0.03
    if name == "snake":
        return 2 * math.pi * 0.01 * 0.4 + 4 * math.pi * 0.01**2
    if name == "holed_block":
        if index == 0:
            return 2 * math.pi * 0.008 * 0.06
        return 2 * math.pi * 0.008 * 0.04 + math.pi * 0.008**2
    raise AssertionError(name)


@pytest.mark.parametrize(("name", "level"), CASES, ids=IDS)
def test_tube_parameters(name: str, level: int) -> None:
    s = shape(name, level)
    for tube in s.tubes:
        assert tube.axis.dtype == np.float64 and tube.axis.shape[1] == 3
        assert tube.face_mask.dtype == np.bool_ and tube.face_mask.shape == (len(s.faces),)
        seg = np.linalg.norm(np.diff(tube.axis, axis=0), axis=1)
        assert seg.max() <= syn.AXIS_SAMPLE_SPACING_M * (1 + 1e-9)
        assert seg.sum() == pytest.approx(tube.length_m, rel=1e-9)
        assert tube.radius_m > 0
    radii = sorted(t.radius_m for t in s.tubes)
    expected = {
        "protrusions": [0.006, 0.009, 0.012],
        "mug": [0.006],
        "snake": [0.01],
        "holed_block": [0.008, 0.008],
        "sphere": [],
    }[name]
    assert radii == pytest.approx(expected)
    lengths = [t.length_m for t in s.tubes]
    expected_lengths = {
        "protrusions": [0.04, 0.05, 0.06],
        "mug": [math.pi * 0.03],
        "snake": [0.4],
        "holed_block": [0.06, 0.04],
        "sphere": [],
    }[name]
    assert lengths == pytest.approx(expected_lengths, rel=1e-4)


@pytest.mark.parametrize(("name", "level"), CASES, ids=IDS)
def test_tube_masks(name: str, level: int) -> None:
    s = shape(name, level)
    masks = [t.face_mask for t in s.tubes]
    for mask in masks:
        assert mask.any()
    if masks:
        assert (np.sum(masks, axis=0) <= 1).all(), "tube masks overlap"
    if name not in ("snake", "sphere"):
        # The body keeps some faces of its own.
        assert not np.any(masks, axis=0).all()
    areas = face_areas(s.vertices, s.faces)
    for k, tube in enumerate(s.tubes):
        area = areas[tube.face_mask].sum()
        assert area == pytest.approx(expected_tube_area(name, k), rel=AREA_TOLERANCE)


@pytest.mark.parametrize(("name", "level"), CASES, ids=IDS)
def test_tube_faces_lie_on_tube(name: str, level: int) -> None:
    s = shape(name, level)
    for tube in s.tubes:
        r = tube.radius_m
        faces = s.faces[tube.face_mask]
        centroids = s.vertices[faces].mean(axis=1)
        d, arc = brute_polyline_distance(centroids, tube.axis)
        # No masked face lies outside the tube (caps and a well's bottom lie inside it).
        assert d.max() <= r * (1 + WALL_TOLERANCE)
        # The wall: faces whose nearest axis point is not an end point.
        wall = (arc > 1e-9) & (arc < tube.length_m - 1e-9)
        assert wall.mean() > 0.5
        assert np.abs(d[wall] - r).max() <= WALL_TOLERANCE * r
        vertex_ids = np.unique(faces[wall])
        dv, _ = brute_polyline_distance(s.vertices[vertex_ids], tube.axis)
        assert np.median(np.abs(dv - r)) <= VERTEX_MEDIAN_TOLERANCE * r
        assert np.abs(dv - r).max() <= 2 * WALL_TOLERANCE * r
        if tube.kind == "well":
            bottom = faces[~wall]
            ys = s.vertices[bottom][..., 1]
            assert np.allclose(ys, tube.axis[-1, 1], atol=1e-12)


def test_protrusion_caps_and_body() -> None:
    s = shape("protrusions", 0)
    body = ~np.any([t.face_mask for t in s.tubes], axis=0)
    centroids = s.vertices[s.faces[body]].mean(axis=1)
    # Body faces are on the 5 cm sphere (up to chord sag).
    assert np.abs(np.linalg.norm(centroids, axis=1) - 0.05).max() < 5e-4
    for tube in s.tubes:
        tip = tube.axis[-1] + tube.radius_m * tube.axis[-1] / np.linalg.norm(tube.axis[-1])
        gap = np.linalg.norm(s.vertices - tip, axis=1).min()
        assert gap < 1e-9, "the hemispherical cap's pole is a vertex"
        # The axis starts on the body surface.
        assert np.linalg.norm(tube.axis[0]) == pytest.approx(0.05)


def test_mug_proportions() -> None:
    s = shape("mug", 1)
    lo, hi = s.vertices.min(axis=0), s.vertices.max(axis=0)
    assert lo[1] == pytest.approx(0.0, abs=1e-9) and hi[1] == pytest.approx(0.10, abs=2e-4)
    assert hi[2] - lo[2] == pytest.approx(0.08, rel=1e-3)  # the handle lies in the x-y plane
    assert hi[0] == pytest.approx(0.04 + 0.03 + 0.006, rel=1e-3)
    handle = s.tubes[0]
    # The handle axis runs outside the wall, from one attachment to the other.
    radial = np.hypot(handle.axis[:, 0], handle.axis[:, 2])
    assert radial.min() >= 0.04 - 1e-9
    assert handle.axis[0, 0] == pytest.approx(0.04) and handle.axis[-1, 0] == pytest.approx(0.04)


def test_snake_curvature() -> None:
    tube = shape("snake", 0).tubes[0]
    p = tube.axis
    a, b, c = p[:-2], p[1:-1], p[2:]
    # Circumradius of consecutive triples = local radius of curvature.
    ab, bc, ca = (np.linalg.norm(x, axis=1) for x in (b - a, c - b, a - c))
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    radius = ab * bc * ca / np.maximum(2 * area2, 1e-300)
    assert radius.min() > 5 * tube.radius_m


# --------------------------------------------------------------------------------------
# API
# --------------------------------------------------------------------------------------


def test_registry_and_all_shapes() -> None:
    assert list(syn.SHAPES) == NAMES
    shapes = syn.all_shapes(0)
    assert [s.name for s in shapes] == NAMES
    with pytest.raises(ValueError):
        syn.all_shapes(7)


@pytest.mark.parametrize("bad", [0.0, -0.001, 1e-5, 0.05, math.nan])
def test_edge_length_validation(bad: float) -> None:
    with pytest.raises(ValueError):
        syn.sphere(edge_length=bad)


def test_true_tube_validation() -> None:
    with pytest.raises(ValueError):
        syn.TrueTube("spout", 0.01, 0.1, np.zeros((2, 3)), np.zeros(4, bool))
    with pytest.raises(ValueError):
        syn.TrueTube("well", 0.01, 0.1, np.zeros((2, 2)), np.zeros(4, bool))


def test_polyline_distance_matches_brute_force() -> None:
    rng = np.random.default_rng(0)
    tube = shape("snake", 0).tubes[0]
    points = rng.uniform(-0.15, 0.15, size=(500, 3))
    d, s = syn.polyline_distance(points, tube.axis)
    d_ref, s_ref = brute_polyline_distance(points, tube.axis)
    near = d_ref < 0.03  # the function is exact for points near the (dense) axis
    assert np.allclose(d[near], d_ref[near], atol=1e-12)
    assert np.allclose(s[near], s_ref[near], atol=1e-9)
    assert (d >= d_ref - 1e-12).all()


def test_save_mug(tmp_path: Path) -> None:
    import trimesh

    path = syn.save_mug(tmp_path / "mug.obj", edge_length=syn.edge_length_for_level(0))
    assert path == (tmp_path / "mug.obj").resolve()
    mesh: Any = trimesh.load(path, process=False, force="mesh")
    s = shape("mug", 0)
    assert len(mesh.vertices) == len(s.vertices) and len(mesh.faces) == len(s.faces)
    assert np.allclose(mesh.vertices, s.vertices, atol=1e-7)
    assert mesh.is_watertight and mesh.volume > 0
    assert not list(tmp_path.glob(".*.tmp")), "temporary file left behind"
