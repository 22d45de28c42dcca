"""Bubbles on shapes where the loops are known exactly: a sphere and a cylinder."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from handhold import Mesh
from handhold.shape import Analyzer, bubble


@pytest.fixture(scope="module", params=[4, 5], ids=["ico4", "ico5"])
def unit_sphere(request: pytest.FixtureRequest) -> Mesh:
    s = trimesh.creation.icosphere(subdivisions=request.param, radius=1.0)
    return Mesh(s.vertices, s.faces)


@pytest.mark.parametrize("rho", [0.2, 0.5, 1.0, 1.6])
def test_sphere_bubble_is_one_circle(unit_sphere: Mesh, rho: float) -> None:
    b = bubble(unit_sphere, 0, rho)
    assert len(b.loops) == 1 and b.loops[0].closed
    # A ball of radius rho centred on the unit sphere cuts it in a circle of radius
    # rho * sqrt(1 - rho^2 / 4).
    expected = 2 * math.pi * rho * math.sqrt(1 - rho**2 / 4)
    assert b.loops[0].length == pytest.approx(expected, rel=0.01)
    # Its normals lean out of the circle's plane by the polar angle theta of the circle:
    # the mean outward component is sin(theta), theta = 2 asin(rho / 2).
    assert b.loops[0].convexity == pytest.approx(math.sin(2 * math.asin(rho / 2)), rel=0.02)


def test_sphere_swallowed(unit_sphere: Mesh) -> None:
    b = bubble(unit_sphere, 0, 2.5)
    assert b.loops == () and len(b.vertices) == len(unit_sphere.vertices)


def _closed_cylinder(n_around: int, n_along: int, height: float = 20.0) -> Mesh:
    """Radius 1 along z in [-h/2, h/2], rings offset by half a step, fan caps."""
    rings = []
    for j in range(n_along + 1):
        a = 2 * np.pi * (np.arange(n_around) + 0.5 * (j % 2)) / n_around
        z = -height / 2 + height * j / n_along
        rings.append(np.column_stack([np.cos(a), np.sin(a), np.full(n_around, z)]))
    v = np.vstack([*rings, [[0, 0, -height / 2], [0, 0, height / 2]]])
    f = []
    for j in range(n_along):
        for i in range(n_around):
            a, b = j * n_around + i, j * n_around + (i + 1) % n_around
            c, d = (j + 1) * n_around + i, (j + 1) * n_around + (i + 1) % n_around
            f += [[a, b, c], [b, d, c]] if j % 2 == 0 else [[a, b, d], [a, d, c]]
    lo, hi = len(v) - 2, len(v) - 1
    top = n_along * n_around
    for i in range(n_around):
        f.append([lo, (i + 1) % n_around, i])
        f.append([hi, top + i, top + (i + 1) % n_around])
    return Mesh(v, np.array(f))


@pytest.fixture(scope="module", params=[(32, 160), (64, 320)], ids=["n32", "n64"])
def cylinder(request: pytest.FixtureRequest) -> Mesh:
    return _closed_cylinder(*request.param)


def test_cylinder_axis_bubble_two_circles(cylinder: Mesh) -> None:
    an = Analyzer(cylinder)
    wall = int(
        np.argmin(
            np.abs(cylinder.vertices[:, 2])
            + np.abs(np.linalg.norm(cylinder.vertices[:, :2], axis=1) - 1)
        )
    )
    b = an.bubble(centre=[0.0, 0.0, 0.0], radius=2.0, seeds=[wall])
    assert len(b.loops) == 2
    for lp in b.loops:
        assert lp.closed
        assert lp.radius == pytest.approx(1.0, rel=0.01)
        assert lp.length == pytest.approx(2 * math.pi, rel=0.01)
        assert abs(abs(lp.barycentre[2]) - math.sqrt(3)) < 0.02
        assert np.linalg.norm(lp.barycentre[:2]) < 1e-6


def test_cylinder_wall_bubble_counts(cylinder: Mesh) -> None:
    an = Analyzer(cylinder)
    v = int(
        np.argmin(
            np.abs(cylinder.vertices[:, 2])
            + np.abs(np.linalg.norm(cylinder.vertices[:, :2], axis=1) - 1)
        )
    )
    assert len(an.bubble(v, 0.5).loops) == 1  # smaller than the diameter: a disc
    assert len(an.bubble(v, 3.0).loops) == 2  # wider than the tube: two sections
    counts = an.loop_counts(3.0)
    mid = np.abs(cylinder.vertices[:, 2]) < 5
    assert np.all(counts[mid] == 2)


def test_thin_wall_counts_only_the_centre_component() -> None:
    """A thin-walled cup: the ball reaches the inner wall, but it is another component."""
    outer = trimesh.creation.cylinder(radius=1.0, height=4.0, sections=64)
    inner = trimesh.creation.cylinder(radius=0.95, height=4.0, sections=64)
    inner.invert()
    both = trimesh.util.concatenate([outer, inner])
    v, f = trimesh.remesh.subdivide_to_size(both.vertices, both.faces, max_edge=0.1)
    m = trimesh.Trimesh(v, f)
    m.merge_vertices()
    mesh = Mesh(m.vertices, m.faces)
    i = int(
        np.argmin(np.abs(m.vertices[:, 2]) + np.abs(np.linalg.norm(m.vertices[:, :2], axis=1) - 1))
    )
    b = Analyzer(mesh, allow_defects=True).bubble(i, 0.5)
    assert len(b.loops) == 1
    assert np.all(np.linalg.norm(m.vertices[b.vertices, :2], axis=1) > 0.99)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"vertex": 10**6, "radius": 1.0}, "vertex 1000000 does not exist"),
        ({"vertex": 0, "radius": -1.0}, "radius must be a positive finite number"),
        ({"vertex": None, "radius": 1.0}, "bubble\\(\\) needs a vertex"),
    ],
)
def test_bubble_errors(unit_sphere: Mesh, kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Analyzer(unit_sphere).bubble(**kwargs)  # type: ignore[arg-type]
