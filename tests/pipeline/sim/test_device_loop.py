"""The device-resident frame loop: per-world checks on the device (`pipeline.sim.monitor`), body
motion and stitch lengths written there, the substeps replayed from a captured graph. A world's
result must not depend on its batch mates, on how often the host polls, or on the graph."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.sim import DrapeConfig, DrapeItem, PoseConfig, SettleConfig, SewConfig, drape, drape_batch

# Seams close at different frames for the two garments (T-shirt 11, skirt 8, with a weld tolerance
# of 0.3 edges; the phase may run to 40), so a world that finished sewing must be frozen while its
# batch mate goes on.
SHORT = DrapeConfig(sew=SewConfig(close_frames=8, max_frames=40, lower_frames=4, weld_tolerance=0.3),
                    settle=SettleConfig(max_frames=10, min_frames=4, window=2))
SHORT_POSE = PoseConfig(frames=4, settle_frames=6, min_settle_frames=2, max_skin_speed=100.0, drape=SHORT)


@pytest.fixture(scope="module")
def alone(boxes, small_body):
    return {name: drape(boxes[name], small_body, SHORT) for name in ("tshirt", "skirt")}


def test_different_garments_in_one_batch_equal_their_single_world_drapes(boxes, small_body, alone):
    shirt, skirt = drape_batch([DrapeItem(boxes["tshirt"], small_body), DrapeItem(boxes["skirt"], small_body)], SHORT)
    assert alone["tshirt"].metrics["sew_frames"] != alone["skirt"].metrics["sew_frames"]  # the case that matters
    for batched, single in ((shirt, alone["tshirt"]), (skirt, alone["skirt"])):
        assert batched.failure is None and batched.metrics["worlds"] == 2
        assert np.array_equal(batched.garment.vertices, single.garment.vertices)
        for key in ("sew_frames", "seam_gap", "settle_frames", "settled", "moving_fraction"):
            assert batched.metrics[key] == single.metrics[key], key


def test_polling_less_often_changes_nothing(boxes, small_body, alone, monkeypatch):
    from pipeline.sim import motion

    monkeypatch.setitem(motion.POLL_EVERY, "cpu", 7)  # as on a GPU: the host looks every 7th frame
    res = drape(boxes["skirt"], small_body, SHORT)
    assert np.array_equal(res.garment.vertices, alone["skirt"].garment.vertices)
    assert res.metrics["settle_frames"] == alone["skirt"].metrics["settle_frames"]


def test_the_captured_graph_steps_like_plain_steps(drapes):
    from pipeline.sim.newton_backend import ClothSim, WorldSpec

    garment = drapes["skirt"][0].garment
    body = np.asarray(garment.vertices)  # any closed-enough collider will do; the cloth falls past it
    runs = []
    for graph in (True, False):
        cfg = DrapeConfig()
        sim = ClothSim([WorldSpec(garment, body, garment.faces)], cfg.cloth, cfg.contact, cfg.solver, use_graph=graph)
        sim.set_gravity(9.81)
        for _ in range(5):
            sim.step_frame()
        assert (sim.graph is not None) == graph
        runs.append(sim.positions()[0])
    assert np.array_equal(runs[0], runs[1])


def test_a_world_that_explodes_is_named_with_its_phase_and_frame(boxes, small_body):
    from pipeline.sim import GuardConfig

    cfg = DrapeConfig(sew=SHORT.sew, settle=SHORT.settle, guard=GuardConfig(max_speed=1e-6))
    res = drape(boxes["skirt"], small_body, cfg)  # any motion is "too fast" here
    assert res.failure.startswith("explosion: vertex speed") and "(sew frame 0)" in res.failure
    assert res.metrics["sew_frames"] == 1 and res.metrics["settle_frames"] == 0


@pytest.mark.slow  # 16 s (the default suite's 15-minute bar); the drape's batches keep their default-suite test
def test_poses_of_two_garments_in_one_model_equal_each_garment_posed_alone(drapes, small_body):
    from model.body.poses import named_pose
    from pipeline.sim import pose_garment
    from pipeline.sim.posing import PoseJob, pose_batch

    targets = {"walk": named_pose("walk"), "arms_up": named_pose("arms_up")}
    garments = [drapes[name][0].garment for name in ("tshirt", "skirt")]
    batched = pose_batch([PoseJob(g, small_body, targets, SHORT_POSE) for g in garments])
    for g, frames in zip(garments, batched):
        single = pose_garment(g, small_body, targets, SHORT_POSE)
        assert [f.name for f in frames] == ["walk", "arms_up"]
        for a, b in zip(frames, single):
            assert np.array_equal(a.garment_vertices, b.garment_vertices)
            assert a.metrics["frames"] == b.metrics["frames"]
