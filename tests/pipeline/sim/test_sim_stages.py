"""Stages drape and pose through the engine: a coarse skirt on a real body, then a walk pose."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline.dag import RunOptions, load_workflow, run_workflow
from pipeline.dag.report import store_status
from pipeline.sim import ClothMesh


def test_drape_then_pose_through_the_engine(tmp_path):
    wf = tmp_path / "wf.toml"
    wf.write_text(f'[run]\nname = "t"\nroot = "{tmp_path / "store"}"\n\n'
                  '[stages.bodies]\nmode = "explicit"\npreview = false\n'
                  '[[stages.bodies.bodies]]\nshape = { height = 0.3, weight = 0.3, age = 0.7 }\n\n'
                  '[stages.patterns]\ncount = 0\nedge_length = 0.03\ndesigns = [{ type = "skirt", style = "pencil" }]\n\n'
                  # a 3 cm test mesh: seams weld at about one edge length, and folds may touch (no self-contact)
                  '[stages.drape]\nretries = 0\n[stages.drape.quality]\nmax_self_intersection_ratio = 1.0\nmax_seam_gap = 0.08\n\n'
                  '[stages.pose]\nposes = ["walk"]\n[stages.pose.sim]\nframes = 15\nsettle_frames = 20\n'
                  '[stages.pose.quality]\nmax_self_intersection_ratio = 1.0\nrequire_settled = false\n')
    report = run_workflow(load_workflow(wf), RunOptions(progress=False, workers=1))
    assert report["stages"]["drape"]["ok"] == 1, report["problems"]
    assert report["stages"]["pose"]["ok"] == 1, report["problems"]
    root = tmp_path / "store"
    (drape_dir,) = [d for d in (root / "drape").iterdir() if (d / "manifest.json").is_file()]
    metrics = json.loads((drape_dir / "manifest.json").read_text())["metrics"]
    assert metrics["penetrating"] == 0 and metrics["settled"]
    garment = ClothMesh.read_npz(drape_dir / "garment.npz")
    (pose_dir,) = [d for d in (root / "pose").iterdir() if (d / "manifest.json").is_file()]
    poses = json.loads((pose_dir / "poses.json").read_text())
    assert poses["walk"]["ok"], poses
    walk = np.load(pose_dir / "pose_walk.npz")
    assert walk["garment_vertices"].shape == garment.vertices.shape
    assert (drape_dir / "drape.png").stat().st_size > 5000 and (pose_dir / "strip.png").is_file()
    assert store_status(load_workflow(wf))["problems"] == []
