"""The object field (``handhold.field``): exact where it matters, bounded, and clear
errors for bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from handhold import _core
from handhold.field import ObjectSdf, measure_against_mesh
from handhold.grasp import GraspRegion, grasp
from handhold.hand import HandModel


@pytest.fixture(scope="module")
def sphere() -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=3, radius=0.05)


def test_field_matches_exact_distances_near_the_surface(sphere: trimesh.Trimesh) -> None:
    sdf = ObjectSdf.from_mesh(sphere.vertices, sphere.faces, pitch_m=0.002)
    rng = np.random.default_rng(1)
    pts = rng.uniform(-0.08, 0.08, size=(2000, 3))
    exact = -trimesh.proximity.signed_distance(sphere, pts)  # trimesh: positive inside
    got = sdf.sample(pts)
    near = np.abs(exact) < 2 * sdf.pitch_m - sdf.pitch_m * math.sqrt(3) / 2
    # Trilinear between exact node values: within half a cell diagonal of the truth.
    assert np.abs(got[near] - exact[near]).max() < sdf.pitch_m * math.sqrt(3) / 2
    # Everywhere: the right side, never farther than the truth by more than trilinear slack.
    far = np.abs(exact) > 2 * sdf.pitch_m
    assert (np.sign(got[far]) == np.sign(exact[far])).all()
    assert (np.abs(got[far]) <= np.abs(exact[far]) + sdf.pitch_m).all()


def test_exact_signed_distance_agrees_with_trimesh(sphere: trimesh.Trimesh) -> None:
    pts = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.049, 0.0]])
    d, faces = _core.signed_distance(sphere.vertices, sphere.faces.astype(np.int64), pts)
    ref = -trimesh.proximity.signed_distance(sphere, pts)
    assert np.allclose(d, ref, atol=1e-12)
    assert len(faces) == 3


def test_a_grid_too_fine_is_coarsened_with_a_note(sphere: trimesh.Trimesh) -> None:
    with pytest.warns(UserWarning, match="coarsened from 0.01 mm to"):
        sdf = ObjectSdf.from_mesh(sphere.vertices, sphere.faces, pitch_m=1e-5, max_nodes=200_000)
    assert sdf.note is not None and "200,000 nodes" in sdf.note
    assert math.prod(sdf.shape) <= 200_000
    assert sdf.sample([[0, 0, 0]])[0] < -0.04


@pytest.mark.parametrize("pitch", [0.0, -0.001, math.nan, math.inf])
def test_bad_pitch_is_refused(sphere: trimesh.Trimesh, pitch: float) -> None:
    with pytest.raises(ValueError, match=r"pitch_m must be a positive number of metres, got "):
        ObjectSdf.from_mesh(sphere.vertices, sphere.faces, pitch_m=pitch)


def test_nan_points_are_refused(sphere: trimesh.Trimesh) -> None:
    sdf = ObjectSdf.from_mesh(sphere.vertices, sphere.faces, pitch_m=0.004)
    with pytest.raises(
        ValueError, match=r"ObjectSdf.sample: point 1 \(nan, 0.0, 0.0\) is not finite \(1 of 2"
    ):
        sdf.sample([[0, 0, 0], [math.nan, 0, 0]])


def test_bad_face_index_is_a_clear_error(sphere: trimesh.Trimesh) -> None:
    faces = sphere.faces.copy()
    faces[7, 1] = 10_000
    n = len(sphere.vertices)
    msg = f"face 7 refers to vertex 10000, but the mesh has only {n} vertices"
    with pytest.raises(ValueError, match=f"ObjectSdf.from_mesh: {msg}"):
        ObjectSdf.from_mesh(sphere.vertices, faces)
    bar = GraspRegion.from_polyline([[0, 0, -0.1], [0, 0, 0.1]], [0.015, 0.015])
    hand = HandModel.preset("p50-male")
    r = grasp(bar, hand)
    with pytest.raises(ValueError, match=f"measure_against_mesh: {msg}"):
        measure_against_mesh(r, hand, sphere.vertices, faces)
    faces[7, 1] = -1
    with pytest.raises(ValueError, match="face 7 refers to vertex -1, but indices start at 0"):
        ObjectSdf.from_mesh(sphere.vertices, faces)


def test_repr_is_short(sphere: trimesh.Trimesh) -> None:
    sdf = ObjectSdf.from_mesh(sphere.vertices, sphere.faces, pitch_m=0.004)
    assert repr(sdf).startswith("ObjectSdf(shape=(") and len(repr(sdf)) < 120
    assert sdf.values.shape == sdf.shape


def test_values_in_give_the_same_values_and_samples_out() -> None:
    """The core stores the field in bricks; what goes in comes back unchanged, and samples
    are the trilinear interpolation of the given values (scipy's, a peer) on a grid whose
    sides are not whole bricks."""
    from scipy.interpolate import RegularGridInterpolator

    rng = np.random.default_rng(4)
    vals = rng.uniform(-0.01, 0.01, size=(21, 10, 17)).astype(np.float32)
    origin, pitch = np.array([0.01, -0.02, 0.03]), 0.002
    sdf = ObjectSdf(origin, pitch, vals)
    flat = np.asarray(sdf._handle.values_flat(), dtype=np.float32)
    assert np.array_equal(flat.reshape(17, 10, 21).transpose(2, 1, 0), vals)
    axes = [origin[k] + pitch * np.arange(vals.shape[k]) for k in range(3)]
    peer = RegularGridInterpolator(axes, vals.astype(np.float64))
    pts = origin + rng.uniform(0, 1, size=(3000, 3)) * (np.array(vals.shape) - 1) * pitch
    assert np.abs(sdf.sample(pts) - peer(pts)).max() < 1e-12
