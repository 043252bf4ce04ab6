"""Long-range tethers (pipeline.sim.tethers): each vertex's limit is its rest geodesic distance to
the nearest held vertex (plus the slack), anchors themselves are not tethered, and a vertex cut
off from every anchor gets no tether."""
from __future__ import annotations

import numpy as np

from pipeline.sim import ClothMesh
from pipeline.sim.tethers import geodesic_tethers


def _strip(nx: int = 4, ny: int = 6, h: float = 0.1) -> ClothMesh:
    """A flat nx x ny grid of h-spaced vertices hanging down from its top row (rest = placed)."""
    uv = np.array([(i * h, -j * h) for j in range(ny) for i in range(nx)], np.float64)
    faces = []
    for j in range(ny - 1):
        for i in range(nx - 1):
            a, b, c, d = j * nx + i, j * nx + i + 1, (j + 1) * nx + i, (j + 1) * nx + i + 1
            faces += [(a, c, b), (b, c, d)]
    f = np.array(faces, np.int64)
    v = np.c_[uv[:, 0], np.zeros(len(uv)), uv[:, 1]]
    return ClothMesh(v, f, uv[f], np.zeros(len(f), np.int64), np.full(len(v), -1, np.int64))


def test_tethers_follow_the_rest_geodesic_to_the_nearest_anchor():
    cloth = _strip()
    top = np.arange(4)
    ids, anchors, length = geodesic_tethers(cloth, top, slack=0.02)
    assert set(ids.tolist()) == set(range(4, 24))          # every vertex but the anchors
    assert np.isin(anchors, top).all()
    row = ids // 4
    straight_below = anchors == ids % 4                      # its own column's top vertex
    np.testing.assert_allclose(length[straight_below], 1.02 * 0.1 * row[straight_below], rtol=1e-9)
    # the nearest anchor is the one straight above: no other is closer along the cloth
    assert straight_below.all()


def test_no_anchor_no_tether_and_unreachable_vertices_are_free():
    cloth = _strip()
    ids, anchors, length = geodesic_tethers(cloth, np.zeros(0, np.int64), slack=0.02)
    assert len(ids) == len(anchors) == len(length) == 0
    # two strips side by side, anchors only on the first: the second is not tethered
    two = ClothMesh(np.r_[cloth.vertices, cloth.vertices + [1.0, 0, 0]], np.r_[cloth.faces, cloth.faces + 24],
                    np.r_[cloth.face_uv, cloth.face_uv], np.zeros(2 * len(cloth.faces), np.int64),
                    np.full(48, -1, np.int64))
    ids, _, _ = geodesic_tethers(two, np.arange(4), slack=0.0)
    assert ids.max() < 24
