"""The simulator's set-up on the host (issue 32: at 32 worlds it, not the GPU, set a drape's cost):
the vectorised tables equal what they replace, and a cloth whose start has a collapsed triangle
still builds with its pattern's rest shape."""
from __future__ import annotations

import warnings

import numpy as np

from pipeline.sim import DrapeConfig
from pipeline.sim.garment import from_box_mesh
from pipeline.sim.motion import smooth_weights
from pipeline.sim.newton_backend import ClothSim, WorldSpec, _rest_geometry, bending_edges


def test_bending_edges_are_newtons_table(boxes):
    from newton.utils import MeshAdjacency

    meshes = [np.asarray(box.faces) for box in boxes.values()]
    meshes.append(np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4], [2, 1, 5]]))  # edge 0-1 in three faces
    for faces in meshes:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # Newton warns about the non-manifold edge
            expected = np.asarray(MeshAdjacency(faces.tolist()).edge_indices)
        np.testing.assert_array_equal(bending_edges(faces), expected)


def _scatter_smooth(weights, faces, iterations):
    """The neighbour averaging as a scatter-add over the edge list (the form it replaced)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.concatenate([e, e[:, ::-1]])
    degree = np.bincount(e[:, 0], minlength=len(weights)).astype(np.float64)[:, None]
    w = np.asarray(weights, np.float64)
    for _ in range(iterations):
        acc = np.zeros_like(w)
        np.add.at(acc, e[:, 0], w[e[:, 1]])
        w = 0.5 * w + 0.5 * acc / np.maximum(degree, 1.0)
    return w


def test_smooth_weights_is_the_scatter_add_to_the_bit(boxes):
    faces = np.asarray(boxes["tshirt"].faces)
    rng = np.random.default_rng(3)
    w = rng.random((faces.max() + 2, 12))  # one vertex in no face keeps its weights
    w[:, [2, 7]] = 0.0  # joints no vertex uses
    w /= w.sum(1, keepdims=True)
    out = smooth_weights(w, faces, 20)
    np.testing.assert_array_equal(out, _scatter_smooth(w, faces, 20))
    assert not np.array_equal(out, w)


def test_a_start_with_a_collapsed_triangle_builds_with_the_pattern_rest_shape(boxes, small_body):
    """A collision push can move two corners of a triangle onto one skin point; the simulator
    used to refuse that start ("degenerate triangles"), which failed every world of its batch."""
    cloth, stitches = from_box_mesh(boxes["tshirt"])
    a, b, _ = cloth.faces[10]
    cloth.vertices[b] = cloth.vertices[a]
    cfg = DrapeConfig()
    sim = ClothSim([WorldSpec(cloth, small_body.rest_vertices, small_body.faces, stitches)], cfg.cloth, cfg.contact,
                   cfg.solver, "cpu")
    inv_d, area = _rest_geometry(cloth.face_uv)
    m = sim.model
    np.testing.assert_array_equal(m.tri_indices.numpy(), cloth.faces)
    np.testing.assert_allclose(m.tri_areas.numpy(), area, rtol=1e-6)
    np.testing.assert_allclose(m.tri_poses.numpy(), inv_d, rtol=1e-5)
    np.testing.assert_array_equal(sim.positions()[0], cloth.vertices.astype(np.float32))
