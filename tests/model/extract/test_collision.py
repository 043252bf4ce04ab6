"""The collision fix after extraction: no garment vertex stays inside the body."""
from __future__ import annotations

import numpy as np

from core.mesh import vertex_normals
from model.extract.collision import push_out


def _inside(points, v, f) -> np.ndarray:
    import igl

    return np.abs(igl.fast_winding_number(v, f.astype(np.int64), points)) > 0.5


def test_vertices_inside_the_body_are_pushed_out_and_the_others_stay(body_model):
    out = body_model.mean_body()
    v, f = out.rest_vertices[0].double().numpy(), np.asarray(body_model.shell_faces, np.int64)
    rng = np.random.default_rng(0)
    pick = rng.choice(len(v), 400, replace=False)
    depth = rng.uniform(-0.008, 0.008, len(pick))  # half 0-8 mm inside, half outside
    garment = v[pick] + depth[:, None] * vertex_normals(v, f)[pick]
    was_inside = _inside(garment, v, f)
    assert 100 < was_inside.sum() < 300
    for faces in (f, f[:, ::-1]):  # outward and inside-out bodies
        fixed, moved = push_out(garment, v, faces, margin=0.003)
        assert moved == was_inside.sum()
        assert not _inside(fixed, v, f).any()
        assert np.array_equal(fixed[~was_inside], garment[~was_inside])
        gap = np.linalg.norm(fixed[was_inside] - garment[was_inside], axis=1)
        assert gap.max() < 0.02  # out by the shortest way, not across the body


def test_nothing_to_fix_returns_the_input(body_model):
    out = body_model.mean_body()
    v, f = out.rest_vertices[0].double().numpy(), np.asarray(body_model.shell_faces, np.int64)
    far = v[:50] + [0.0, 0.0, 3.0]
    fixed, moved = push_out(far, v, f)
    assert moved == 0 and np.array_equal(fixed, far)
    assert push_out(np.zeros((0, 3)), v, f)[1] == 0
