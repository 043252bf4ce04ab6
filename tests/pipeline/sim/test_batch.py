"""Several garment-body pairs as worlds of one Newton model: each world sees only its own body, a
failing world fails alone, and a batched world is its single-world drape."""
from __future__ import annotations

import numpy as np

from pipeline.sim import DrapeConfig, DrapeItem, SettleConfig, SewConfig, drape_batch


def test_two_worlds_run_independently(boxes, small_body):
    from pipeline.sim import SimBody

    cfg = DrapeConfig(sew=SewConfig(close_frames=8, max_frames=8, lower_frames=4),
                      settle=SettleConfig(max_frames=8, min_frames=8))
    far = SimBody(small_body.rest_vertices + [2.0, 0.0, 0.0], small_body.faces, small_body.skin_weights, None)
    box_far = type("Box", (), {k: getattr(boxes["skirt"], k) for k in (
        "faces", "rest_uv", "panel_id", "stitch_pairs", "edge_label", "panel_names", "label_names")})()
    box_far.vertices = boxes["skirt"].vertices + [2.0, 0.0, 0.0]
    a, b = drape_batch([DrapeItem(boxes["skirt"], small_body), DrapeItem(box_far, far)], cfg)
    assert a.failure is None and b.failure is None
    assert a.metrics["worlds"] == 2 and a.garment.n_vertices == b.garment.n_vertices
    # world 1 is world 0 shifted by 2 m (sewn without raising the arms: its body is static);
    # both skirts stay on their own body
    assert np.abs(a.garment.vertices[:, 0]).max() < 0.5
    assert np.abs(b.garment.vertices[:, 0] - 2.0).max() < 0.5


def _shifted(box, dx: float):
    """The same box mesh moved `dx` m along x (a copy; the other arrays shared)."""
    out = type("Box", (), {k: getattr(box, k) for k in (
        "faces", "rest_uv", "panel_id", "stitch_pairs", "edge_label", "panel_names", "label_names")})()
    out.vertices = box.vertices + [dx, 0.0, 0.0]
    return out


def test_a_failing_world_fails_alone_and_the_others_match_their_single_world_drapes(boxes, small_body):
    """World 1's cloth starts 1.5 m off its body (the guard calls it an explosion at the first
    check); worlds 0 and 2 finish as they do alone."""
    from pipeline.sim import drape

    cfg = DrapeConfig(sew=SewConfig(close_frames=8, max_frames=8, lower_frames=4),
                      settle=SettleConfig(max_frames=8, min_frames=8))
    items = [DrapeItem(boxes["skirt"], small_body), DrapeItem(_shifted(boxes["skirt"], 1.5), small_body),
             DrapeItem(boxes["skirt"], small_body)]
    a, bad, c = drape_batch(items, cfg)
    assert bad.failure is not None and "explosion" in bad.failure
    assert a.failure is None and c.failure is None and a.metrics["worlds"] == 3
    alone = drape(boxes["skirt"], small_body, cfg)
    # Each world is colored on its own (newton_backend._per_world_coloring), so on the CPU a batched
    # world is the single-world drape bit for bit (with one coloring of the whole model they differed
    # by up to 9 mm after these 16 unsettled frames).
    for res in (a, c):
        assert np.array_equal(res.garment.vertices, alone.garment.vertices)
        assert res.metrics["seam_gap"] == alone.metrics["seam_gap"]
