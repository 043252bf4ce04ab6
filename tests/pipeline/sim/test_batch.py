"""Several garment-body pairs as worlds of one Newton model: each world sees only its own body."""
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
