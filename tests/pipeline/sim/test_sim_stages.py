"""The dataset stages through the engine on one coarse A-line skirt and one real body: drape, pose
(walk), canon, fields, shards and a tiny train; then a rerun that finds everything done."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.dag import RunOptions, load_workflow, run_workflow
from pipeline.dag.report import store_status
from pipeline.sim import ClothMesh


WORKFLOW = (
    '[stages.bodies]\nmode = "explicit"\npreview = false\n'
    '[[stages.bodies.bodies]]\nshape = { height = 0.3, weight = 0.3, age = 0.7 }\n\n'
    '[stages.patterns]\ncount = 0\nedge_length = 0.03\ndesigns = [{ type = "skirt", style = "aline" }]\n\n'
    # the product's default drape gates, on a 3 cm test mesh
    '[stages.drape]\nretries = 0\n\n'
    # a short walk (15 frames of motion) that need not settle; the other pose gates are the defaults
    '[stages.pose]\nposes = ["walk"]\n[stages.pose.sim]\nframes = 15\nsettle_frames = 20\n'
    '[stages.pose.quality]\nrequire_settled = false\n\n'
    '[stages.canon]\npreview = false\n\n'
    '[stages.fields]\nsdf = { near_counts = [3000, 3000], uniform_count = 500 }\n'
    'udf = { surface_count = 1000, near_counts = [1000, 1000, 300], uniform_count = 300, body_near_count = 1000 }\n'
    'shape = { body_surface_count = 1000, body_near_count = 1000, garment_surface_count = 1000 }\n'
    'skinning = { surface_count = 1000, near_counts = [500, 500], garment_count = 1000 }\n'
    'pose = { body_surface_count = 1000, garment_surface_count = 1000, '
    'query_mix = { surface_count = 0, near_counts = [500, 500, 100], uniform_count = 100 } }\n\n'
    '[stages.shards]\nshard = { max_records = 2 }\n\n'
    '[stages.train]\nbudget_s = 15\nscale = 0.05\nresolution = 32\n')


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("dataset")
    wf = tmp_path / "wf.toml"
    wf.write_text(f'[run]\nname = "t"\nroot = "{tmp_path / "store"}"\n\n' + WORKFLOW)
    report = run_workflow(load_workflow(wf), RunOptions(progress=False, workers=1))
    return wf, tmp_path / "store", report


def _one(root: Path, stage: str) -> Path:
    (folder,) = [d for d in (root / stage).iterdir() if (d / "manifest.json").is_file()]
    return folder


def test_drape_then_pose_through_the_engine(run):
    wf, root, report = run
    assert report["stages"]["drape"]["ok"] == 1, report["problems"]
    assert report["stages"]["pose"]["ok"] == 1, report["problems"]
    drape_dir = _one(root, "drape")
    metrics = json.loads((drape_dir / "manifest.json").read_text())["metrics"]
    assert metrics["penetrating"] == 0 and metrics["settled"]
    garment = ClothMesh.read_npz(drape_dir / "garment.npz")
    pose_dir = _one(root, "pose")
    poses = json.loads((pose_dir / "poses.json").read_text())
    assert poses["walk"]["ok"], poses
    walk = np.load(pose_dir / "pose_walk.npz")
    assert walk["garment_vertices"].shape == garment.vertices.shape
    assert (drape_dir / "drape.png").stat().st_size > 5000 and (pose_dir / "strip.png").is_file()
    assert store_status(load_workflow(wf))["problems"] == []


def test_canon_fields_shards_and_train_follow(run):
    wf, root, report = run
    for stage in ("canon", "fields", "shards", "train"):
        assert report["stages"][stage]["ok"] == report["stages"][stage]["total"], (stage, report["problems"])
    assert report["stages"]["fields"]["total"] == 2  # the body and the garment
    canon = json.loads((_one(root, "canon") / "canon.json").read_text())
    assert canon["poses"]["walk"]["round_trip_max"] < 1e-5 and canon["failures"] == []
    # The dataset verifies from the workflow file, and its records carry their labels.
    from typer.testing import CliRunner

    from pipeline.cli import app

    res = CliRunner().invoke(app, ["data", "verify", str(wf), "--json"])
    assert res.exit_code == 0, res.output
    # body: identity_sdf, skinning, shape_pairs; garment: clothing_udf, skinning, shape_pairs, pose
    assert json.loads(res.output)["records"] == 7
    from core.shards import read_index

    index = read_index(_one(root, "shards") / "dataset")
    assert set(index.kinds) == {"identity_sdf", "clothing_udf", "shape_pairs", "skinning", "pose"}
    assert index.vocabulary["pose"] == ["walk"] and index.vocabulary["garment"] == ["x000"]
    # The trained model loads back and has one code per identity and per garment.
    from model.train.checkpoint import load_model

    model = load_model(_one(root, "train") / "model")
    assert len(model.identity_codes) == 1 and len(model.garment_codes) == 1
    res = CliRunner().invoke(app, ["data", "outputs", str(wf), "train"])
    assert res.exit_code == 0 and str(_one(root, "train")) in res.output
    # A rerun finds every sample done.
    again = run_workflow(load_workflow(wf), RunOptions(progress=False, workers=1))
    assert all(r["cached"] == r["total"] for r in again["stages"].values()), again["stages"]
