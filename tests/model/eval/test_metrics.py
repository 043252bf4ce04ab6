"""The reconstruction metrics on surfaces whose answers are known: a mesh against its own
samples, the same mesh moved by a known distance, a sparse reference, a mesh in pieces."""
from __future__ import annotations

import numpy as np
import pytest

from core.mesh import sample_surface, surface_points
from model.eval.metrics import largest_component_share, surface_from_distance_samples, surface_metrics


def uv_sphere(radius: float = 0.3, rings: int = 48, segments: int = 96) -> tuple[np.ndarray, np.ndarray]:
    """A closed UV sphere (V, 3) m, (F, 3)."""
    theta = np.linspace(0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    v = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3)
    v = np.concatenate([[[0, 0, 1]], v, [[0, 0, -1]]]) * radius
    faces = []
    ring = lambda r, s: 1 + r * segments + s % segments  # noqa: E731
    for s in range(segments):
        faces.append([0, ring(0, s), ring(0, s + 1)])
        faces.append([len(v) - 1, ring(rings - 2, s + 1), ring(rings - 2, s)])
        for r in range(rings - 2):
            faces += [[ring(r, s), ring(r + 1, s), ring(r + 1, s + 1)], [ring(r, s), ring(r + 1, s + 1), ring(r, s + 1)]]
    return v, np.asarray(faces, np.int64)


def reference(v, f, n: int, seed: int = 1):
    """n area samples of a mesh and their (unit) normals."""
    rng = np.random.default_rng(seed)
    face, bary = sample_surface(v, f, n, rng)
    pts = surface_points(v, f, face, bary)
    return pts, pts / np.linalg.norm(pts, axis=1, keepdims=True)  # a sphere's normals


@pytest.fixture(scope="module")
def sphere():
    return uv_sphere()


def test_a_mesh_matches_its_own_surface(sphere):
    m = surface_metrics(*sphere, *reference(*sphere, 30000))
    assert m["chamfer_cm"] < 0.05 and m["f_score"] > 0.999  # random samples leave a few gaps over 1 cm
    assert m["normal_consistency"] > 0.99 and m["largest_component"] == 1.0


@pytest.mark.parametrize("offset, chamfer_cm, f_score", [(0.003, 0.3, 1.0), (0.02, 2.0, 0.0)])
def test_a_moved_surface_costs_its_distance(sphere, offset, chamfer_cm, f_score):
    v, f = sphere
    grown = v * (1 + offset / 0.3)  # every point `offset` m farther out
    m = surface_metrics(grown, f, *reference(v, f, 30000))
    assert m["chamfer_cm"] == pytest.approx(chamfer_cm, rel=0.1)
    assert m["f_score"] == pytest.approx(f_score, abs=1e-3)


def test_a_sparse_reference_does_not_charge_its_spacing(sphere):
    """2,000 points on 1.1 m^2 (2.4 cm apart): point-to-point distances alone would read ~0.8 cm
    for a perfect mesh; the estimated tangent planes (no normals given) bring it near 0."""
    pts, _ = reference(*sphere, 2000)
    m = surface_metrics(*sphere, pts, None)
    assert m["chamfer_cm"] < 0.1 and m["f_score"] > 0.99 and m["normal_consistency"] > 0.95


def test_a_mesh_in_pieces_is_not_whole(sphere):
    v, f = sphere
    patch = f[:len(f) // 10]  # a tenth of the faces, moved away as a separate piece
    v2 = np.concatenate([v, v + [2.0, 0, 0]])
    f2 = np.concatenate([f[len(f) // 10:], patch + len(v)])
    share = largest_component_share(v2, f2)
    assert 0.8 < share < 0.99
    assert largest_component_share(*sphere) == 1.0


def test_distance_samples_land_on_the_surface():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(500, 3))
    p *= rng.uniform(0.1, 0.5, (500, 1)) / np.linalg.norm(p, axis=1, keepdims=True)
    sdf = np.linalg.norm(p, axis=1) - 0.3  # a 0.3 m sphere
    grad = p / np.linalg.norm(p, axis=1, keepdims=True)
    pts, normals = surface_from_distance_samples(p, sdf, grad, below=0.15)
    assert len(pts) == int((np.abs(sdf) < 0.15).sum())
    assert np.allclose(np.linalg.norm(pts, axis=1), 0.3, atol=1e-9)
    assert np.allclose(normals, pts / 0.3, atol=1e-9)


def test_an_empty_reconstruction_scores_nothing(sphere):
    m = surface_metrics(np.zeros((0, 3)), np.zeros((0, 3), np.int64), *reference(*sphere, 100))
    assert m["f_score"] == 0.0 and m["chamfer_cm"] == float("inf")
