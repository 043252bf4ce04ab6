"""Shape removal: a garment moved from a heavy body to the mean body stays outside it, near its
original offset, and the binding re-applies exactly."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.canon import ShapeTransferConfig, alignment_to_mean, bind, transfer_to_mean, unbind
from pipeline.fields import signed_distance

from .helpers import HEAVY, body, garment


@pytest.mark.parametrize("design", [(("type", "skirt"), ("style", "pencil")), (("type", "tshirt"),)])
def test_heavy_to_mean_stays_outside_near_its_offset(design):
    heavy, mean = body(tuple(HEAVY)), body()
    g = garment(design, tuple(HEAVY))
    al = alignment_to_mean(heavy.joints, mean.joints)
    gv, hv = al.points(g.vertices), al.points(heavy.vertices)
    before = signed_distance(gv, hv, heavy.faces)
    cfg = ShapeTransferConfig()
    out = transfer_to_mean(gv, g.faces, hv, mean.vertices, mean.faces, cfg)
    after = signed_distance(out.vertices, mean.vertices, mean.faces)
    assert after.min() >= cfg.min_clearance - 1e-6, after.min()
    # Near the original offset: the distance to the body barely changes where the garment was
    # clear of the shaped body (the box mesh may start inside it at the armpits).
    clear = before > 0.005
    change = np.abs(after - before)[clear]
    assert np.median(change) < 0.003 and np.percentile(change, 90) < 0.012, np.percentile(change, [50, 90, 99])
    assert out.metrics["vertices"] == len(gv) and out.binding.face.shape == (len(gv),)
    assert np.isfinite(out.vertices).all()


def test_mean_to_mean_is_nearly_identity():
    mean = body()
    g = garment((("type", "skirt"), ("style", "pencil")))
    out = transfer_to_mean(g.vertices, g.faces, mean.vertices, mean.vertices, mean.faces,
                           ShapeTransferConfig(smoothing_iterations=0))
    assert np.abs(out.vertices - g.vertices).max() < 1e-9
    smoothed = transfer_to_mean(g.vertices, g.faces, mean.vertices, mean.vertices, mean.faces)
    assert np.median(np.linalg.norm(smoothed.vertices - g.vertices, axis=1)) < 0.002


def test_bind_unbind_round_trip():
    mean = body()
    rng = np.random.default_rng(0)
    pts = mean.vertices[rng.choice(len(mean.vertices), 500)] + rng.normal(0, 0.01, (500, 3))
    b = bind(pts, mean.vertices, mean.faces)
    np.testing.assert_allclose(unbind(b, mean.vertices, mean.faces), pts, atol=1e-10)
