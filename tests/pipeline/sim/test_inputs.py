"""Bad inputs give clear ValueErrors before any simulation; welding and guards as plain numpy."""
from __future__ import annotations

import copy

import numpy as np
import pytest

from pipeline.sim import ClothMesh, GuardConfig, from_box_mesh, validate_body, weld, weld_groups


class _Box:
    """A minimal box mesh: two triangles per panel, two panels sewn along one edge."""

    def __init__(self):
        uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float) * 0.1
        self.vertices = np.concatenate([np.c_[uv, np.zeros(4)], np.c_[uv, np.full(4, 0.05)]])
        self.faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
        self.rest_uv = np.concatenate([uv, uv])
        self.panel_id = np.repeat([0, 1], 4)
        self.stitch_pairs = np.array([[1, 5], [2, 6]])
        self.edge_label = np.array([-1, 0, 0, -1, -1, 0, 0, -1])
        self.panel_names, self.label_names = ["a", "b"], ["side"]


def test_box_mesh_converts_and_welds():
    cloth, stitches = from_box_mesh(_Box())
    assert cloth.face_uv.shape == (4, 3, 2) and stitches.shape == (2, 2)
    g = weld(cloth, stitches)
    assert g.n_vertices == 6 and g.weld_map[1] == g.weld_map[5] and g.weld_map[2] == g.weld_map[6]
    np.testing.assert_allclose(g.vertices[g.weld_map[1]], [0.1, 0, 0.025])
    assert (g.vertex_label[g.weld_map[[1, 2]]] == 0).all()


def test_a_seam_of_two_different_edges_is_unlabelled_and_not_pinned():
    """Panel a's edge is a 'waist', sewn to panel b's 'hem' (a dress's skirt to its bodice): the
    welded seam lies inside the garment (label -1), and neither the sewing nor the settling pins
    it to the skin; a waist sewn to a waist (a skirt's side seam top) keeps its label and its pins."""
    from pipeline.sim import DrapeConfig
    from pipeline.sim.draping import _pins

    box = _Box()
    box.label_names, box.edge_label = ["hem", "waist"], np.array([-1, 1, 1, -1, -1, 0, 0, -1])
    cloth, stitches = from_box_mesh(box)
    body_v = np.array([[0, 0, -1.0], [1, 0, -1], [0, 1, -1]])
    body_f = np.array([[0, 1, 2]])
    assert len(_pins(cloth, body_v, body_f, DrapeConfig(), stitches)[0]) == 0
    g = weld(cloth, stitches)
    assert (g.vertex_label[g.weld_map[[1, 2]]] == -1).all()
    assert len(_pins(g, body_v, body_f, DrapeConfig())[0]) == 0
    box.edge_label = np.array([-1, 1, 1, -1, -1, 1, 1, -1])   # waist sewn to waist
    cloth, stitches = from_box_mesh(box)
    assert _pins(cloth, body_v, body_f, DrapeConfig(), stitches)[0].tolist() == [1, 2, 5, 6]
    g = weld(cloth, stitches)
    assert (g.vertex_label[g.weld_map[[1, 2]]] == 1).all()


def test_weld_groups_are_transitive():
    wm = weld_groups(6, np.array([[0, 3], [3, 5], [1, 2]]))
    assert wm[0] == wm[3] == wm[5] and wm[1] == wm[2] and len(set(wm.tolist())) == 3


@pytest.mark.parametrize("breakage, message", [
    (lambda b: b.vertices.__setitem__((2, 1), np.nan), "not finite"),
    (lambda b: setattr(b, "stitch_pairs", np.array([[1, 99]])), "stitch index out of range"),
    (lambda b: setattr(b, "faces", np.zeros((0, 3), int)), "non-empty"),
    (lambda b: setattr(b, "vertices", np.zeros((0, 3))), "rest_uv must be"),
    (lambda b: b.faces.__setitem__((0, 0), 50), "out of range"),
    (lambda b: b.rest_uv.__setitem__(slice(0, 4), 0.0), "zero rest area"),
])
def test_bad_box_mesh_raises_value_error(breakage, message):
    box = copy.deepcopy(_Box())
    breakage(box)
    with pytest.raises(ValueError, match=message):
        from_box_mesh(box)


def test_bad_body_raises_value_error():
    with pytest.raises(ValueError, match="not finite"):
        validate_body(np.full((3, 3), np.nan), np.array([[0, 1, 2]]))
    with pytest.raises(ValueError, match="non-empty"):
        validate_body(np.zeros((0, 3)), np.zeros((0, 3), int))


def test_drape_rejects_bad_inputs_before_simulating():
    from pipeline.sim import SimBody, drape

    body = SimBody.static(np.eye(3), np.array([[0, 1, 2]]))
    box = _Box()
    box.stitch_pairs = np.array([[0, 8]])
    with pytest.raises(ValueError, match="stitch"):
        drape(box, body)
    with pytest.raises(ValueError, match="body"):
        drape(_Box(), SimBody.static(np.full((3, 3), np.nan), np.array([[0, 1, 2]])))


def test_guard_reasons():
    from pipeline.sim import guard_failure

    lo, hi, g = np.zeros(3), np.ones(3), GuardConfig(max_speed=10, max_extent=0.5)
    x, v = np.full((4, 3), 0.5), np.zeros((4, 3))
    assert guard_failure(x, v, lo, hi, g) is None
    assert guard_failure(np.where(np.eye(4, 3) > 0, np.nan, x), v, lo, hi, g).startswith("nan")
    assert "speed" in guard_failure(x, v + 20, lo, hi, g)
    assert "outside" in guard_failure(x + 3, v, lo, hi, g)


def test_cloth_mesh_npz_roundtrip(tmp_path):
    cloth, stitches = from_box_mesh(_Box())
    g = weld(cloth, stitches)
    back = ClothMesh.read_npz(g.write_npz(tmp_path / "g.npz"))
    np.testing.assert_allclose(back.vertices, g.vertices, atol=1e-6)
    assert np.array_equal(back.faces, g.faces) and np.array_equal(back.weld_map, g.weld_map)
    assert back.label_names == ["side"] and back.label_vertices("side").tolist() == g.label_vertices("side").tolist()
