"""Posing the draped T-shirt: the body moves to target poses, the cloth follows without sinking
in; a strip picture is written."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.sim import DrapeConfig, PoseConfig, SettleConfig, garment_metrics, interpolate_poses, pose_garment


def test_interpolated_poses_end_on_target():
    from model.body.poses import named_pose

    t = named_pose("walk")
    path = interpolate_poses(np.zeros_like(t), t, 5)
    assert path.shape == (5,) + t.shape
    np.testing.assert_allclose(path[-1], t, atol=1e-9)
    assert np.linalg.norm(path[0]) < np.linalg.norm(path[2]) < np.linalg.norm(path[-1])


def test_pose_follows_the_body(drapes, small_body, tmp_path):
    from model.body.poses import named_pose
    from pipeline.sim import write_strip_png

    garment = drapes["tshirt"][0].garment
    cfg = PoseConfig(frames=20, settle_frames=25, min_settle_frames=5,
                     drape=DrapeConfig(settle=SettleConfig(speed=1e-3, window=3)))
    frames = pose_garment(garment, small_body, {"walk": named_pose("walk")}, cfg)
    assert len(frames) == 1 and frames[0].failure is None
    f = frames[0]
    assert f.garment_vertices.shape == garment.vertices.shape and f.body_vertices.shape == small_body.rest_vertices.shape
    q = garment_metrics(garment, f.body_vertices, small_body.faces, f.garment_vertices)
    assert q["penetrating"] <= 2 and q["max_depth"] < 0.01, q
    # the garment moved with the body (the walk swings the arms and twists the torso)
    assert np.abs(f.garment_vertices - garment.vertices).max() > 0.01
    png = write_strip_png(tmp_path / "strip.png", [(small_body.rest_vertices, garment.vertices),
                                                  (f.body_vertices, f.garment_vertices)], small_body.faces,
                          garment.faces, size=128)
    assert png.stat().st_size > 1000


def test_pose_rejects_bad_targets(drapes, small_body):
    garment = drapes["tshirt"][0].garment
    with pytest.raises(ValueError, match="at least one"):
        pose_garment(garment, small_body, {})
    with pytest.raises(ValueError, match="finite"):
        pose_garment(garment, small_body, [np.full((20, 3), np.nan)])
    from pipeline.sim import SimBody

    with pytest.raises(ValueError, match="posable"):
        pose_garment(garment, SimBody.static(small_body.rest_vertices, small_body.faces), [np.zeros((20, 3))])


def test_failed_poses_are_posed_again_with_self_contact(drapes, small_body):
    """A gate no pose can pass (negative self-intersection limit): every pose is retried once,
    with cloth self-contact, and the entry says so; a gate that passes retries nothing."""
    from model.body.poses import named_pose
    from pipeline.sim import QualityThresholds
    from pipeline.sim.posing import pose_and_judge

    garment = drapes["tshirt"][0].garment
    cfg = PoseConfig(frames=4, settle_frames=2, min_settle_frames=1, max_skin_speed=100.0)  # a short motion
    targets = {"walk": named_pose("walk")}
    strict = QualityThresholds(max_self_intersection_ratio=-1.0, require_settled=False)
    frames, entries = pose_and_judge(garment, small_body, targets, cfg, small_body.faces, strict)
    assert [f.name for f in frames] == ["walk"]
    e = entries["walk"]
    assert not e["ok"] and e["self_contact"] and "self_intersection_ratio" in e["first_reason"], e
    loose = QualityThresholds(max_self_intersection_ratio=10.0, max_penetrating=10**6, max_depth=1.0,
                              max_crossing_edges=10**6, max_stretch=10.0, max_mean_stretch=10.0, require_settled=False)
    _, entries = pose_and_judge(garment, small_body, targets, cfg, small_body.faces, loose)
    assert entries["walk"]["ok"] and not entries["walk"]["self_contact"] and "first_reason" not in entries["walk"]
    # an unsettled pose is retried with a longer budget, not with self-contact
    unsettled = dataclasses.replace(loose, require_settled=True)
    _, entries = pose_and_judge(garment, small_body, targets, cfg, small_body.faces, unsettled)
    e = entries["walk"]
    assert "not settled" in e["first_reason"] and not e["self_contact"], e
    assert e["metrics"]["frames"] > cfg.frames + cfg.settle_frames, e["metrics"]


def test_fast_motions_are_played_slower(drapes, small_body):
    """A motion whose skin under the garment would outrun `max_skin_speed` gets as many more frames
    as bring it down to that speed (up to the bound); a slow one keeps the least frames; the poses
    of one garment come back in order, each with its own motion frames."""
    from model.body.poses import named_pose
    from pipeline.sim.motion import motion_frames, skin_speed, skin_under
    from pipeline.sim.posing import pose_batch, PoseJob

    garment = drapes["tshirt"][0].garment
    under = skin_under(small_body, garment.vertices)
    assert 0 < len(under) < len(small_body.rest_vertices)
    zero, up, walk = np.zeros((20, 3)), named_pose("arms_up"), named_pose("walk")
    fast = skin_speed(small_body, under, zero, up, 10, 1 / 60)
    assert fast > 0.6, fast  # raising the arms in 10 frames moves the shoulders' skin fast
    n, speed = motion_frames(small_body, under, zero, up, 10, 0.3, 1000, 1 / 60)
    assert n > 10 and speed <= 0.3 and speed == skin_speed(small_body, under, zero, up, n, 1 / 60), (n, speed)
    assert motion_frames(small_body, under, zero, up, 10, 0.3, 15, 1 / 60)[0] == 15  # the bound holds
    slow = skin_speed(small_body, under, zero, walk, 10, 1 / 60)
    assert motion_frames(small_body, under, zero, walk, 10, slow * 1.01, 1000, 1 / 60) == (10, slow)

    walk4 = skin_speed(small_body, under, zero, walk, 4, 1 / 60)
    cfg = PoseConfig(frames=4, settle_frames=2, min_settle_frames=1, max_skin_speed=walk4 * 1.01)
    frames = pose_batch([PoseJob(garment, small_body, {"walk": walk, "arms_up": up}, cfg)])[0]
    assert [f.name for f in frames] == ["walk", "arms_up"]
    assert frames[0].metrics["motion_frames"] == 4 < frames[1].metrics["motion_frames"], [f.metrics for f in frames]
    assert all(f.metrics["skin_speed"] <= cfg.max_skin_speed for f in frames), [f.metrics for f in frames]
