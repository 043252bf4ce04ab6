"""Physics animation of a fitted garment (`nabc model animate --physics`): the garment made
simulable (clean-up, rest metric, holds), simulated along a BVH clip by the pose stage's code in
chunks, judged per frame by the pose gates. Fast tests use the small real Anny body, a draped
coarse skirt taken as if it were a fitted garment (its rest shape its draped shape) and a few
frames of the tests' CMU-style walk; the end-to-end run with a trained model is slow-marked."""
from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.sim import DrapeConfig, PoseConfig, SettleConfig

# A short lead-in and settle keep the default tests fast (the pose tests' settings).
FAST = PoseConfig(frames=10, settle_frames=30, min_settle_frames=3,
                  drape=DrapeConfig(settle=SettleConfig(speed=1e-3, window=3)))


@pytest.fixture(scope="module")
def skirt(boxes, small_body):
    from pipeline.sim import drape

    res = drape(boxes["skirt"], small_body, DrapeConfig())
    assert res.failure is None
    return res.garment


@pytest.fixture(scope="module")
def walk_thetas(tmp_path_factory):
    """The first frames of a 1.1 s gait cycle (CMU-style BVH at 120 fps) retargeted at 60 fps."""
    from model.body.retarget import load_bvh
    from tests.bvh_files import walk, write_cmu

    path = write_cmu(tmp_path_factory.mktemp("clip") / "walk.bvh", *walk(132))
    return load_bvh(path, fps=60.0).theta


def _heights(body_model, body):
    from pipeline.sim.fitted import _body_heights
    from tests.pipeline.sim.conftest import SMALL_BETA

    return _body_heights(body_model, np.array(SMALL_BETA), body.rest_vertices)


def _fitted(garment, body, body_model):
    """The draped skirt as a fitted garment: rest metric from its draped shape, held by the rule."""
    from pipeline.sim.fitted import resting_anchors, rest_cloth, waist_vertices

    held = waist_vertices(garment.vertices, garment.faces, *_heights(body_model, body))
    cloth = rest_cloth(garment.vertices, garment.faces, held)
    return cloth, np.union1d(resting_anchors(cloth.vertices, body.rest_vertices, body.faces, DrapeConfig()), held)


def _open_marching_cubes_shell(body):
    """A real marching-cubes surface 8 mm off the small body's skin, cut to the torso (hips to
    armpits, two open loops) and with one pinhole: what an extracted garment looks like."""
    import igl
    import torch

    from model.extract.grid import GridConfig
    from model.extract.sdf import extract_sdf

    bv, bf = body.rest_vertices, body.faces

    def field(p):
        return torch.as_tensor(igl.signed_distance(p.double().numpy(), bv, bf)[0] - 0.008, dtype=torch.float32)

    lo, hi = bv.min(0) - 0.03, bv.max(0) + 0.03
    v, f = extract_sdf(field, GridConfig(resolution=64, lo=tuple(lo), hi=tuple(hi)))
    v = v.astype(np.float64)
    centre = v[f].mean(1)
    arms = np.abs(centre[:, 0]) > 0.16  # the arms and hands beside the torso go
    keep = (centre[:, 2] > -0.15) & (centre[:, 2] < 0.25) & ~arms
    f = f[keep]
    mid = np.argmin(np.linalg.norm(v[f].mean(1) - np.array([0.0, -0.2, 0.05]), axis=1))
    f = np.delete(f, mid, axis=0)  # a pinhole on the belly
    from core.mesh import compact

    return compact(v, f)


def test_clean_garment_mesh_closes_pinholes_and_removes_slivers(small_body):
    from core.mesh import boundary_loops, unique_edges
    from pipeline.sim.remesh import CleanConfig, clean_garment_mesh

    v, f = _open_marching_cubes_shell(small_body)
    loops = boundary_loops(f)
    assert loops >= 3, loops  # hips, armpits/neck, the pinhole
    out_v, out_f, report = clean_garment_mesh(v, f, CleanConfig(max_vertices=len(v)))
    assert report["holes_closed"] == 1 and boundary_loops(out_f) == loops - 1, report

    def short(vv, ff):
        e, _ = unique_edges(ff)
        length = np.linalg.norm(vv[e[:, 0]] - vv[e[:, 1]], axis=1)
        return int((length < 0.1 * np.median(length)).sum())

    assert short(v, f) > 20 and short(out_v, out_f) <= 0.1 * short(v, f), (short(v, f), short(out_v, out_f))
    assert report["after"]["quality_p01"] > 2 * report["before"]["quality_p01"], report
    # the surface stays where it was (tangential smoothing, collapses of short edges)
    import igl

    d = np.abs(igl.signed_distance(out_v, v, f)[0])
    assert np.percentile(d, 99) < 0.2 * report["before"]["median_edge_m"], np.percentile(d, 99)
    # a vertex budget below the mesh's count decimates to it
    small_v, _, _ = clean_garment_mesh(v, f, CleanConfig(max_vertices=len(v) // 2))
    assert len(small_v) <= len(v) // 2


def test_rest_metric_is_the_garments_own_shape(skirt):
    from pipeline.sim.fitted import rest_cloth
    from pipeline.sim.quality import stretch

    cloth = rest_cloth(skirt.vertices, skirt.faces, np.zeros(0, np.int64))
    e, rest = cloth.rest_edges()
    np.testing.assert_allclose(rest, np.linalg.norm(skirt.vertices[e[:, 0]] - skirt.vertices[e[:, 1]], axis=1),
                               rtol=1e-9)
    assert stretch(cloth) == pytest.approx((1.0, 1.0), abs=1e-9)


def test_waist_rule_finds_the_pattern_waist(skirt, small_body, body_model):
    """The mesh rule holds a lower garment where its pattern labels its waist, and a garment that
    reaches the armpits not at all."""
    from pipeline.sim.fitted import waist_vertices

    waist_z, neck_z = _heights(body_model, small_body)
    found = set(waist_vertices(skirt.vertices, skirt.faces, waist_z, neck_z).tolist())
    labelled = set(skirt.label_vertices("waist").tolist())
    assert labelled and len(found & labelled) / len(found | labelled) > 0.8, (len(found), len(labelled))
    v, f = _open_marching_cubes_shell(small_body)
    assert len(waist_vertices(v, f, waist_z, neck_z)) == 0


def test_clip_follows_the_body_in_chunks(skirt, small_body, body_model, walk_thetas):
    """Frames come back in order across chunks, the same as in one chunk; the skirt moves with
    the hips, stays near its skinned (pose-space-like) position on a slow clip, and every frame
    gets the pose gate's metrics."""
    from pipeline.sim.clip import play_clip
    from pipeline.sim.motion import skin_points, smooth_weights
    from pipeline.sim.physics_animate import PhysicsConfig, judge_frame

    cloth, anchors = _fitted(skirt, small_body, body_model)
    held = cloth.label_vertices("waist")
    assert len(held) and set(held.tolist()) <= set(anchors.tolist())  # a skirt hangs from its waist
    thetas = walk_thetas[:13]
    chunks = list(play_clip(cloth, small_body, thetas, FAST, chunk_frames=4, tether_anchors=anchors))
    assert [c.start for c in chunks] == [0, 1, 5, 9] and all(c.failure is None for c in chunks)
    lead = chunks[0].lead_in  # the pose stage's schedule into the clip's first frame, then its settling budget
    assert FAST.frames <= lead["motion_frames"] <= lead["frames"] <= lead["motion_frames"] + FAST.settle_frames, lead
    x = np.concatenate([c.garment for c in chunks])
    body = np.concatenate([c.body for c in chunks])
    assert x.shape == (13,) + cloth.vertices.shape and body.shape == (13,) + small_body.rest_vertices.shape
    np.testing.assert_allclose(body, small_body.pose(thetas)[0], atol=1e-6)
    whole = list(play_clip(cloth, small_body, thetas, FAST, chunk_frames=100, tether_anchors=anchors))
    np.testing.assert_allclose(np.concatenate([c.garment for c in whole]), x, atol=1e-5)
    # the skirt follows the body: its distance to the rest skirt skinned along the clip (what a
    # pose space does) is its re-sag under gravity (~3.5 cm: its rest metric is its draped shape)
    # and hardly grows while the skinned skirt moves; the waist rides on the hips
    weights = smooth_weights(small_body.point_weights(cloth.vertices), cloth.faces)
    transforms = small_body.pose(thetas)[1]
    skinned = np.stack([skin_points(cloth.vertices, weights, t) for t in transforms])
    d = np.linalg.norm(x - skinned, axis=2).mean(axis=1)
    moved = np.linalg.norm(skinned[-1] - skinned[0], axis=1).mean()
    assert np.isfinite(d).all() and d.max() < 0.05 and d[-1] - d[0] < 0.5 * moved, (d, moved)
    assert np.linalg.norm(x[:, held] - skinned[:, held], axis=2).mean() < 0.04  # the hold is soft (hold_ke)
    assert np.abs(x[-1] - x[0]).max() > 0.01  # it moved
    cfg = PhysicsConfig(pose=FAST)
    for k in (0, len(x) - 1):
        written, entry = judge_frame(cloth, x[k], body[k], small_body.faces, cfg)
        assert {"penetrating", "crossing_edges", "self_intersection_ratio", "max_stretch"} <= set(entry["gate"])
        assert entry["gate"]["penetrating"] <= entry["raw"]["penetrating"] and written.shape == cloth.vertices.shape
        assert entry["gate"]["mean_stretch"] < 1.1, entry


def test_play_clip_rejects_bad_clips(skirt, small_body, body_model):
    from pipeline.sim.clip import play_clip

    cloth, _ = _fitted(skirt, small_body, body_model)
    with pytest.raises(ValueError, match="finite"):
        next(play_clip(cloth, small_body, np.full((3, 20, 3), np.nan), FAST))
    with pytest.raises(ValueError, match="joints"):
        next(play_clip(cloth, small_body, np.zeros((3, 5, 3)), FAST))


@pytest.mark.parametrize("args, message", [
    (["--physics", "{\"identity\": 0}", "--bvh", "CLIP"], "no \"garment\" code"),
    (["--physics", "NOWHERE.json", "--bvh", "CLIP"], "no such sample file"),
    (["--physics", "SAMPLE", "--bvh", "BAD"], "cannot read the clip"),
    (["--physics", "SAMPLE", "--poses", "walk"], "give --bvh"),
    (["--physics", "SAMPLE", "--bvh", "CLIP", "--fps", "30"], "--every"),
])
def test_cli_errors_name_the_file_and_the_fix(tmp_path, args, message):
    """Bad inputs fail before any model is loaded, with the file and what to give instead."""
    from typer.testing import CliRunner

    from pipeline.model_cli import app
    from tests.bvh_files import walk, write_cmu

    sample = tmp_path / "sample.json"
    sample.write_text(json.dumps({"identity": 0, "garment": 0}))
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nnonsense\n")
    clip = write_cmu(tmp_path / "walk.bvh", *walk(8))
    table = {"SAMPLE": str(sample), "CLIP": str(clip), "BAD": str(bad), "NOWHERE.json": str(tmp_path / "no.json")}
    res = CliRunner().invoke(app, ["animate", str(tmp_path / "model"), str(tmp_path / "out"),
                                   *[table.get(a, a) for a in args]])
    assert res.exit_code == 2 and message in res.output, res.output
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_animate_physics_end_to_end(tmp_path):
    """A small trained model's garment simulated along a walk through the CLI: frames, gates per
    frame, the pose-space difference, pictures, and a complete folder."""
    import dataclasses

    from typer.testing import CliRunner

    from model.train.small import small_train_config
    from model.train.trainer import train
    from pipeline.model_cli import app
    from pipeline.training.demo_data import DemoDataConfig, make_demo_data
    from tests.bvh_files import walk, write_cmu

    data = make_demo_data(DemoDataConfig(identities=2, shapes=2, poses_per_body=1, sdf_points=30000,
                                         udf_points=30000, pose_points=2000))[0]
    model = tmp_path / "model"
    train(dataclasses.replace(small_train_config(scale=0.05), checkpoint_every=10 ** 9), data, model, progress=False)
    rotations, root = walk(132)  # the first 0.2 s of a 1.1 s gait cycle at 120 fps: 12 frames at 60
    clip = write_cmu(tmp_path / "walk.bvh", {k: v[:24] for k, v in rotations.items()}, root[:24])
    out = tmp_path / "phys"
    res = CliRunner().invoke(app, ["animate", str(model), str(out), "--physics", '{"identity": 0, "garment": 0}',
                                   "--bvh", str(clip), "--resolution", "64", "--chunk-frames", "5", "--every", "2"])
    assert res.exit_code == 0, res.output
    report = json.loads((out / "physics.json").read_text())
    frames = report["frames"]
    assert [f["frame"] for f in frames] == list(range(12)) and report["summary"]["simulated"] == 12
    # finite only: this barely trained model's garment is no garment its body carries, so the cloth falls
    # away from the pose-space one (0.94 m on average, measured); the demo model's fit stays at 3.9 cm
    # (benchmarks/physics_animate.py, README)
    assert all(np.isfinite(f["pose_space"]["max_m"]) and np.isfinite(f["pose_space"]["mean_m"]) for f in frames)
    summary = report["summary"]
    assert summary["passed"] == sum(f["ok"] for f in frames)
    assert summary["passed_raw"] == sum(f["ok_raw"] for f in frames)
    assert report["garment"]["vertices"] == len(np.load(out / "garment_rest.npz")["vertices"])
    assert all({"ok", "ok_raw", "gate", "raw"} <= set(f) for f in frames)
    arms = report["arm_clearance"]  # the arms' raise per frame, reported (the walk's hands brush the hips)
    assert len(arms["degrees"]) == 12 and arms["distance_m"] == 0.08 and arms["frames_not_cleared"] == 0, arms
    assert len(list((out / "frames").glob("frame*_garment.ply"))) == 6
    for png in ("physics_strip.png", "physics_vs_pose.png"):
        assert (out / png).stat().st_size > 2000
    assert not list(tmp_path.glob(".phys.*"))
    assert "frames pass the pose gate" in res.output
