"""Mesh topology (watertight, components) and the closest-point search."""
from __future__ import annotations

import numpy as np

from core import mesh
from model.body.mesh import closest_points


def test_full_mesh_is_watertight_in_four_closed_components(body):
    assert mesh.is_watertight(body.faces)
    assert mesh.is_consistently_oriented(body.faces)
    labels = mesh.connected_components(body.faces, body.n_vertices)
    sizes = sorted(np.bincount(labels).tolist(), reverse=True)
    assert sizes == [13348, 226, 72, 72]  # skin, tongue, two eyes: every vertex is used


def test_skin_shell_is_one_closed_component(body):
    shell = body.shell_faces
    assert mesh.is_watertight(shell) and mesh.is_consistently_oriented(shell)
    assert len(np.unique(mesh.connected_components(shell)[np.unique(shell)])) == 1
    assert len(shell) == 26692


def test_closed_surface_encloses_positive_volume(mean_rest, body):
    v, _ = mean_rest
    f = body.shell_faces
    volume = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6
    assert 0.03 < volume < 0.12  # m^3, outward-facing triangles


def test_closest_points_match_brute_force(mean_rest, body, rng):
    v, _ = mean_rest
    f = body.shell_faces
    pts = v[rng.choice(np.unique(f), 50)] + rng.normal(0, 0.01, (50, 3))
    face, bary, dist = closest_points(pts, v, f)
    assert np.allclose(bary.sum(1), 1) and (bary >= -1e-12).all()
    foot = np.einsum("nc,ncd->nd", bary, v[f[face]])
    assert np.allclose(np.linalg.norm(foot - pts, axis=1), dist)
    # Brute force over every vertex: the surface is never farther than the nearest vertex.
    nearest_vertex = np.linalg.norm(pts[:, None] - v[None], axis=-1).min(1)
    assert (dist <= nearest_vertex + 1e-12).all()
