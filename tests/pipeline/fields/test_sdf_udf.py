"""Signed and unsigned distances: signs agree with igl's fast-winding-number signed distance on the
Anny body, distances with igl's closest points; exact on a cube; self-intersections handled;
UDF non-negative, clipped, with unit gradients."""
from __future__ import annotations

import igl
import numpy as np
import pytest
import torch

from pipeline.fields import SdfMix, SignConfig, SignedDistanceField, UnsignedDistanceField, mix_points
from pipeline.fields.query import MeshQuery, warp_available

BACKENDS = ["igl"] + (["warp"] if warp_available() else [])


def cube(centre=(0.0, 0.0, 0.0), half=0.5):
    """A closed outward-oriented cube: vertices (8, 3), faces (12, 3)."""
    c = np.asarray(centre, float)
    v = c + half * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = np.array([t for a, b, c_, d in quads for t in ((a, b, c_), (a, c_, d))], np.int64)
    return v, f


def cube_sdf(p, half=0.5):
    q = np.abs(p) - half
    return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(1), 0)


@pytest.fixture(scope="module")
def mean_body():
    from tests.pipeline.canon.helpers import body

    return body()


@pytest.fixture(scope="module")
def body_points(mean_body):
    mix = SdfMix(near_counts=(14_000, 14_000), uniform_count=2_000)
    return mix_points(mean_body.vertices, mean_body.faces, mix, np.random.default_rng(0)).points


@pytest.mark.parametrize("backend", BACKENDS)
def test_body_signs_and_distances_match_igl(mean_body, body_points, backend):
    v, f = mean_body.vertices, mean_body.faces
    s_ref, _, c_ref, _ = igl.signed_distance(body_points, v, f, sign_type=igl.SIGNED_DISTANCE_TYPE_FAST_WINDING_NUMBER)
    res = SignedDistanceField(v, f, backend=backend)(body_points)
    sdf = res.sdf.numpy()
    assert np.mean(np.sign(sdf) == np.sign(s_ref)) >= 0.999
    # igl's FWN signed distance is (1 - 2w) d; compare the distance with |P - C|.
    assert np.abs(np.abs(sdf) - np.linalg.norm(body_points - c_ref, axis=1)).max() < 1e-6
    np.testing.assert_allclose(np.linalg.norm(res.gradient.numpy(), axis=1), 1, atol=1e-9)


def test_winding_sign_method_agrees_everywhere(mean_body, body_points):
    v, f = mean_body.vertices, mean_body.faces
    s_ref = igl.signed_distance(body_points, v, f, sign_type=igl.SIGNED_DISTANCE_TYPE_FAST_WINDING_NUMBER)[0]
    sdf = SignedDistanceField(v, f, sign=SignConfig(method="winding_number"))(body_points).sdf.numpy()
    assert np.mean(np.sign(sdf) == np.sign(s_ref)) >= 0.9999


@pytest.mark.parametrize("backend", BACKENDS)
def test_cube_is_exact(backend):
    v, f = cube()
    rng = np.random.default_rng(1)
    p = rng.uniform(-1, 1, (5000, 3))
    res = SignedDistanceField(v, f, backend=backend)(p)
    np.testing.assert_allclose(res.sdf.numpy(), cube_sdf(p), atol=1e-12)
    # The gradient points along the steepest ascent: a small step along it grows the SDF by the step.
    g = res.gradient.numpy()
    far = np.abs(res.sdf.numpy()) > 0.05
    np.testing.assert_allclose(cube_sdf(p[far] + 1e-4 * g[far]) - cube_sdf(p[far]), 1e-4, atol=2e-6)
    # On the surface (a vertex, an edge, a face point) the gradient is the outward pseudonormal.
    on = np.array([[0.5, 0.5, 0.5], [0.5, 0.5, 0.0], [0.5, 0.1, 0.2]])
    r = SignedDistanceField(v, f, backend=backend)(on)
    assert np.abs(r.sdf.numpy()).max() < 1e-12
    np.testing.assert_allclose(r.gradient.numpy(), [np.ones(3) / np.sqrt(3), [1 / np.sqrt(2)] * 2 + [0], [1, 0, 0]],
                               atol=1e-12)


def test_self_intersections_get_the_winding_sign():
    """Two overlapping cubes as one mesh: points inside A near B's faces buried in A are inside;
    the pseudonormal at their closest point (on B) says outside, the hybrid sign does not."""
    va, fa = cube((0.0, 0.0, 0.0))
    vb, fb = cube((0.6, 0.0, 0.0))
    v, f = np.concatenate([va, vb]), np.concatenate([fa, fb + 8])
    rng = np.random.default_rng(2)
    p = rng.uniform([-0.6, -0.6, -0.6], [1.2, 0.6, 0.6], (20_000, 3))
    inside = (cube_sdf(p) < 0) | (cube_sdf(p - [0.6, 0, 0]) < 0)
    hybrid = SignedDistanceField(v, f)
    pseudo = SignedDistanceField(v, f, sign=SignConfig(method="pseudonormal"))
    assert np.array_equal(hybrid(p).sdf.numpy() < 0, inside)
    assert (pseudo(p).sdf.numpy() < 0).tolist() != inside.tolist()
    assert hybrid.suspect.any()


@pytest.mark.parametrize("backend", BACKENDS)
def test_udf_is_clipped_nonnegative_with_unit_gradients(mean_body, body_points, backend):
    # An open surface: the body's front half only.
    v, f = mean_body.vertices, mean_body.faces
    front = f[v[f].mean(1)[:, 1] < 0]
    res = UnsignedDistanceField(v, front, clip=0.1, backend=backend)(body_points)
    udf, grad = res.udf.numpy(), res.gradient.numpy()
    assert udf.min() >= 0 and udf.max() <= 0.1
    np.testing.assert_allclose(np.linalg.norm(grad, axis=1), 1, atol=1e-9)
    d_ref = np.sqrt(igl.point_mesh_squared_distance(body_points, v, front)[0])
    assert np.abs(udf - np.minimum(d_ref, 0.1)).max() < 1e-6
    # gradient = unit vector from the closest point
    moved = res.closest.distance.numpy() > 1e-6
    expect = (body_points - res.closest.point.numpy())[moved]
    np.testing.assert_allclose(grad[moved], expect / np.linalg.norm(expect, axis=1, keepdims=True), atol=1e-9)


def test_query_rejects_non_finite_points():
    v, f = cube()
    with pytest.raises(ValueError, match="finite"):
        MeshQuery(v, f).closest(np.array([[0.0, np.nan, 0.0]]))


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available() or not warp_available(), reason="needs CUDA and warp")
def test_cuda_matches_cpu(mean_body, body_points):
    v, f = mean_body.vertices, mean_body.faces
    cpu = SignedDistanceField(v, f)(body_points).sdf.numpy()
    gpu = SignedDistanceField(v, f, device="cuda")(torch.as_tensor(body_points, device="cuda")).sdf.cpu().numpy()
    assert np.mean(np.sign(cpu) == np.sign(gpu)) >= 0.9999 and np.abs(cpu - gpu).max() < 1e-6


def test_nested_component_is_handled():
    """A small cube wholly inside a big one, same orientation (winding number 2 inside both):
    inside the small cube the points are inside; the pseudonormal of the small cube's faces
    would call the points between the cubes outside of it, yet they are inside the big one."""
    vb, fb = cube(half=1.0)
    vs, fs = cube(half=0.3)
    v, f = np.concatenate([vb, vs]), np.concatenate([fb, fs + 8])
    p = np.random.default_rng(4).uniform(-1.2, 1.2, (5000, 3))
    inside = cube_sdf(p, 1.0) < 0
    field = SignedDistanceField(v, f)
    assert np.array_equal(field(p).sdf.numpy() < 0, inside)
    assert field.suspect[12:].all() and not field.suspect[:12].any()


def test_face_components_are_cached_by_topology():
    from pipeline.fields.sdf import face_components

    faces = np.array([[0, 1, 2], [2, 1, 3], [4, 5, 6]])
    first = face_components(faces)
    assert first.tolist() == [0, 0, 1]
    assert face_components(faces.copy()) is first  # the same topology: computed once
    assert face_components(faces[[2, 0, 1]]).tolist() == [1, 0, 0]  # another face order: another entry
