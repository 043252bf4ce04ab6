"""The collision-resolution pass (pipeline.sim.resolve) on a real drape: it moves exactly the
vertices inside the body, puts them outside at the cloth's offset, records its work, and a drape
that starts tangled beyond `sew.max_tangle` fails at once with its reason."""
from __future__ import annotations

import dataclasses

import numpy as np

from pipeline.sim import DrapeConfig, garment_metrics
from pipeline.sim.config import ResolveConfig
from pipeline.sim.resolve import inside_body, push_out, resolve_batch


def _sunk(result, body, k: int = 6, depth: float = 0.01):
    """The draped garment's positions with its k vertices nearest the skin moved `depth` m into the
    body along their outward offset; returns (positions, the sunk ids)."""
    import igl

    x = result.garment.vertices.copy()
    s, _, c = igl.signed_distance(x, body.rest_vertices, body.faces)[:3]
    ids = np.argsort(s)[:k]
    out = (x[ids] - c[ids]) / np.linalg.norm(x[ids] - c[ids], axis=1, keepdims=True)
    x[ids] = c[ids] - depth * out
    return x, np.sort(ids)


def test_push_out_moves_exactly_the_inside_vertices(drapes, small_body):
    result, _ = drapes["tshirt"]
    x, sunk = _sunk(result, small_body)
    ids, depth = inside_body(x, small_body.rest_vertices, small_body.faces)
    assert set(sunk) <= set(ids.tolist()) and len(ids) >= len(sunk)
    assert depth.max() > 0.005
    y = push_out(x, ids, small_body.rest_vertices, small_body.faces, 0.007)
    moved = np.nonzero((y != x).any(1))[0]
    np.testing.assert_array_equal(moved, ids)  # the inside vertices, and no other
    assert len(inside_body(y, small_body.rest_vertices, small_body.faces)[0]) == 0


def test_resolve_records_its_work_and_leaves_nothing_inside(drapes, small_body):
    result, _ = drapes["tshirt"]
    g = result.garment
    x, sunk = _sunk(result, small_body)
    cfg = DrapeConfig(resolve=ResolveConfig(rounds=1, frames=4))
    (y,), (report,) = resolve_batch([g], [x], [small_body.rest_vertices], [small_body.faces], cfg, [False])
    assert report.inside >= len(sunk) and report.max_depth > 0.005
    assert report.rounds == 1 and report.frames == 4
    m = garment_metrics(g, small_body.rest_vertices, small_body.faces, x=y)
    assert m["penetrating"] == 0, m
    # the settle spreads the push: the garment far from the sunk vertices barely moves (a drape
    # counts as settled with up to 1% of its vertices still moving, so not none of it)
    far = np.linalg.norm(g.vertices - g.vertices[sunk].mean(0), axis=1) > 0.15
    assert np.quantile(np.linalg.norm(y[far] - x[far], axis=1), 0.95) < 0.002
    metrics = report.metrics()
    assert set(metrics) == {"resolve_inside", "resolve_max_depth", "resolve_rounds", "resolve_frames",
                            "resolve_final_push", "resolve_left_inside"}


def test_resolve_without_rounds_is_a_pure_push_and_skips_failed_worlds(drapes, small_body):
    result, _ = drapes["tshirt"]
    g = result.garment
    x, _ = _sunk(result, small_body)
    cfg = DrapeConfig(resolve=ResolveConfig(rounds=0))
    (y, z), (r, r_skip) = resolve_batch([g, g], [x, x], [small_body.rest_vertices] * 2, [small_body.faces] * 2,
                                         cfg, [False, False], skip=[False, True])
    ids, _ = inside_body(x, small_body.rest_vertices, small_body.faces)
    np.testing.assert_array_equal(np.nonzero((y != x).any(1))[0], ids)
    assert r.final_push == len(ids) and r.rounds == 0 and r.frames == 0 and r.left_inside == 0
    np.testing.assert_array_equal(z, x)  # a failed world is left as it is
    assert r_skip.inside == 0


def test_drape_metrics_report_the_pass(drapes):
    """A drape's metrics say what the pass did, consistently: a round of frames per push, none
    where nothing was inside, and its frames counted in the drape's."""
    r = DrapeConfig().resolve
    for name in ("tshirt", "skirt"):
        m = drapes[name][0].metrics
        assert (m["resolve_rounds"] == 0) == (m["resolve_inside"] == 0), m
        assert m["resolve_frames"] == r.frames * m["resolve_rounds"] <= r.frames * r.rounds
        assert m["frames"] == m["sew_frames"] + m["settle_frames"] + m["resolve_frames"]
        assert m["broken_start"] is False and m["start_tangle"] <= DrapeConfig().sew.max_tangle


def test_a_tangled_start_fails_fast_with_its_reason(boxes, small_body):
    """A broken placement: the skirt's front panel mirrored onto its back (sewn, it starts with
    ~0.12 intersecting pairs per triangle; a good skirt has ~0). With the limit below that, the
    drape fails after sewing, before settling, and says why."""
    from pipeline.sim import drape

    box = boxes["skirt"]
    v = box.vertices.copy()
    front = box.panel_id == box.panel_names.index("skirt_front")
    v[front, 1] = -v[front, 1]
    cfg = DrapeConfig()
    cfg = dataclasses.replace(cfg, sew=dataclasses.replace(cfg.sew, max_tangle=0.05))
    res = drape(dataclasses.replace(box, vertices=v), small_body, cfg)
    assert res.metrics["start_tangle"] > 0.05 and res.metrics["broken_start"] is True
    assert res.failure is not None and res.failure.startswith("tangled start:"), res.failure
    assert "placement" in res.failure
    assert res.metrics["settle_frames"] == 0 and res.metrics["resolve_rounds"] == 0


def test_a_push_into_the_part_across_a_crease_is_pushed_again():
    """Two closed parts 4 mm apart (a crease narrower than the 7 mm offset): a point sunk in one,
    next to the gap, lands inside the other on the first push; the next push, from there and
    nearer the skin, leaves it in the gap, outside both."""
    from tests.model.eval.test_metrics import uv_sphere

    v, f = uv_sphere(0.1)
    body_v = np.concatenate([v, v + [0.204, 0.0, 0.0]])
    body_f = np.concatenate([f, f + len(v)])
    x = np.array([[0.098, 0.0, 0.0], [0.0, 0.0, 0.3]])  # 2 mm inside the first part's side facing the other; outside
    ids, _ = inside_body(x, body_v, body_f)
    assert ids.tolist() == [0]
    y = push_out(x, ids, body_v, body_f, 0.007)
    assert len(inside_body(y, body_v, body_f)[0]) == 0
    assert 0.1 < y[0, 0] < 0.104  # in the gap
    np.testing.assert_array_equal(y[1], x[1])
