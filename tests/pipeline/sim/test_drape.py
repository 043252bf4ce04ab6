"""Real drapes on a real Anny body (coarse meshes): no penetration, settled within budget, seams
closed and welded, pictures written; a deliberately unstable setting is reported, not raised."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.sim import (DrapeConfig, QualityThresholds, SettleConfig, SewConfig, SolverConfig, check_quality,
                          garment_metrics)


@pytest.mark.parametrize("name", ["tshirt", "skirt"])
def test_drape_has_no_penetration_and_settles(name, drapes, small_body, boxes):
    result, _ = drapes[name]  # its seconds are benchmarks/drape.py's business: a test times nothing
    m = {**result.metrics, **garment_metrics(result.garment, small_body.rest_vertices, small_body.faces)}
    assert result.failure is None
    # 2.5-3 cm edges can chord a few millimetres into the armpit crease between two vertices
    # that both rest outside; allow a couple of such edges at this test resolution
    assert m["penetrating"] == 0 and m["crossing_edges"] <= 2, m
    assert m["settled"] and m["frames"] <= DrapeConfig().sew.max_frames + DrapeConfig().settle.max_frames
    assert m["seam_gap"] < DrapeConfig().sew.weld_tolerance
    ok, reason = check_quality(m, QualityThresholds(max_crossing_edges=2))
    assert ok, reason
    # the welded garment: one vertex per stitched group, the weld map covers the box mesh
    box = boxes[name]
    wm = result.weld_map
    assert wm.shape == (len(box.vertices),) and (wm[box.stitch_pairs[:, 0]] == wm[box.stitch_pairs[:, 1]]).all()
    np.testing.assert_allclose(result.box_vertices, result.garment.vertices[wm])
    # it hangs on the body: the garment stays within the body's height range, below its top
    lo, hi = small_body.rest_vertices.min(0), small_body.rest_vertices.max(0)
    assert result.garment.vertices[:, 2].max() < hi[2] and result.garment.vertices[:, 2].min() > lo[2]


def test_drape_pictures(drapes, small_body, tmp_path):
    from PIL import Image

    from pipeline.sim import write_drape_png

    result, _ = drapes["tshirt"]
    path = write_drape_png(tmp_path / "drape.png", small_body.rest_vertices, small_body.faces,
                           result.garment.vertices, result.garment.faces, size=256)
    img = np.asarray(Image.open(path)).astype(int)
    assert img.shape == (256, 2 * 192, 3)
    garment = (img[..., 0] > img[..., 2] + 40)  # warm garment colour vs the blue-grey body
    assert 0.05 < garment.mean() < 0.5


def test_unstable_setting_is_reported_not_raised(boxes, small_body):
    from pipeline.sim import ClothMaterial, drape

    cfg = DrapeConfig(cloth=ClothMaterial(stretch_ke=1e13, area_ka=1e13), solver=SolverConfig(frame_dt=0.5, substeps=1),
                      sew=SewConfig(close_frames=2, max_frames=4), settle=SettleConfig(max_frames=4, min_frames=1))
    result = drape(boxes["skirt"], small_body, cfg)
    assert result.failure is not None and ("nan" in result.failure or "explosion" in result.failure), result.failure
    ok, reason = check_quality(result.metrics)
    assert not ok and reason == result.failure


def test_same_inputs_same_result_on_cpu(boxes, small_body):
    """Bitwise: the CPU path is serial, so two runs agree exactly."""
    from pipeline.sim import drape

    cfg = DrapeConfig(sew=SewConfig(close_frames=5, max_frames=5, lower_frames=4),
                      settle=SettleConfig(max_frames=6, min_frames=6))
    a = drape(boxes["skirt"], small_body, cfg)
    b = drape(boxes["skirt"], small_body, cfg)
    assert a.failure is None and np.array_equal(a.garment.vertices, b.garment.vertices)


def test_trousers_sew_without_crumpling(body_model, small_body):
    """A trouser box mesh starts sheared (each leg panel is wrapped around a tapering, bulging
    leg); the sewing phase's damping lets it relax without springing into crumples, so the
    welded garment starts untangled (measured: 0.0 intersecting pairs per triangle; 0.047 with
    SewConfig.damping = 0) and self-contact can be used from there on."""
    from dataclasses import replace

    from pipeline.sim import drape

    from .conftest import make_box

    box = make_box(body_model, small_body, {"type": "trousers"}, 0.03)
    cfg = DrapeConfig()
    cfg = replace(cfg, settle=replace(cfg.settle, max_frames=1))  # the sewing is what is tested
    result = drape(box, small_body, cfg)
    assert result.failure is None
    assert result.metrics["start_tangle"] <= cfg.self_contact.max_start_tangle, result.metrics
    assert result.metrics["seam_gap"] < 0.03, result.metrics


def test_long_hanging_garments_get_more_substeps(body_model, small_body, boxes):
    """Trousers hang from the waist hold far below it: they drape (and pose) with
    solver.long_substeps; a T-shirt (no hold) and a knee-length skirt (held, short) keep the default."""
    from pipeline.sim import from_box_mesh
    from pipeline.sim.holds import hangs_long, solver_for
    from pipeline.sim.stage import PoseStageConfig, with_drape_settings

    from .conftest import make_box

    cfg = DrapeConfig()
    trousers = from_box_mesh(make_box(body_model, small_body, {"type": "trousers"}, 0.03))[0]
    assert hangs_long(trousers, cfg) and solver_for(trousers, cfg).solver.substeps == cfg.solver.long_substeps
    for name in ("tshirt", "skirt"):
        cloth = from_box_mesh(boxes[name])[0]
        assert not hangs_long(cloth, cfg) and solver_for(cloth, cfg) == cfg
    pose = PoseStageConfig().sim
    posed = with_drape_settings(pose, {"substeps": cfg.solver.long_substeps, "self_contact": False})
    assert posed.drape.solver.substeps == cfg.solver.long_substeps and not posed.drape.self_contact.enabled
    assert with_drape_settings(pose, {"substeps": cfg.solver.substeps}) == pose
