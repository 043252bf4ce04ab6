"""The `bodies` stage through the real engine on the real Anny model."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from core.meshio import read_ply
from model.body import spaces
from pipeline.dag import RunOptions, WorkflowError, load_workflow, run_workflow
from tests.workflows import write_workflow


def write_wf(folder: Path, body: str, root: str = "store", seed: int = 0) -> Path:
    return write_workflow(folder, f"[stages.bodies]\n{body}", name=f"{root}.toml", root=root, seed=seed)


def artifacts(root: Path) -> dict[str, Path]:
    out = {}
    for d in (root / "bodies").iterdir():
        if (d / "manifest.json").is_file():
            out[json.loads((d / "manifest.json").read_text())["sample_id"]] = d
    return out


@pytest.fixture(scope="module")
def grid_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bodies")
    wf = write_wf(folder, "mode = \"grid\"\nidentities = 2\nshapes = 2\ngenders = [0.0, 1.0]\npreview = true\n")
    report = run_workflow(load_workflow(wf), RunOptions(progress=False, workers=2))
    return folder, report


def test_grid_ties_identities_and_shapes(grid_run):
    folder, report = grid_run
    assert report["stages"]["bodies"]["ok"] == 4, report["problems"]
    arts = artifacts(folder / "store")
    meta = {k: json.loads((d / "body.json").read_text()) for k, d in arts.items()}
    assert meta["id000_shape000"]["beta_i"] == meta["id000_shape001"]["beta_i"]
    assert meta["id000_shape000"]["beta_i"] != meta["id001_shape000"]["beta_i"]
    assert meta["id000_shape001"]["beta_s"] == meta["id001_shape001"]["beta_s"]
    assert meta["id000_shape000"]["beta_s"]["gender"] == 0.0 and meta["id000_shape001"]["beta_s"]["gender"] == 1.0
    # the mean-shape identity mesh depends on identity only: equal bytes along an identity row
    row = [(arts[f"id000_shape00{m}"] / "mean_shape_identity.ply").read_bytes() for m in (0, 1)]
    assert row[0] == row[1]
    # identity moves only the head: below the neck, two identities of one shape coincide
    v0, f, _ = read_ply(arts["id000_shape000"] / "canonical.ply")
    v1, _, _ = read_ply(arts["id001_shape000"] / "canonical.ply")
    joints = np.load(arts["id000_shape000"] / "joints.npy")
    below = v0[:, 2] < joints[spaces.POSE_JOINTS.index("neck"), 2] - 0.02
    assert np.abs(v0[below] - v1[below]).max() < 5e-4
    assert len(v0) == 13718 and f.shape[1] == 3


def test_outputs_are_plausible_and_complete(grid_run):
    folder, _ = grid_run
    for d in artifacts(folder / "store").values():
        m = json.loads((d / "measurements.json").read_text())
        v, _, _ = read_ply(d / "canonical.ply")
        assert abs(m["height"] - (v[:, 2].max() - v[:, 2].min())) < 0.01
        assert 1.3 < m["height"] < 2.2 and 0.5 < m["waist"] < m["hips"] + 0.3
        w = np.load(d / "skin_weights.npy")
        assert w.shape == (13718, len(spaces.POSE_JOINTS)) and np.allclose(w.sum(1), 1, atol=1e-4)
        body = json.loads((d / "body.json").read_text())
        assert body["alignment"]["landmark_rms_m"] < 0.1 and np.allclose(np.linalg.det(body["alignment"]["r"]), 1)
        assert (d / "preview.png").stat().st_size > 10_000


def test_same_seed_same_bytes_other_seed_differs(grid_run, tmp_path):
    folder, _ = grid_run
    run_workflow(load_workflow(write_wf(tmp_path, "count = 1\npreview = false\n", root="a", seed=3)),
                 RunOptions(progress=False, workers=1))
    run_workflow(load_workflow(write_wf(tmp_path, "count = 1\npreview = false\n", root="b", seed=3)),
                 RunOptions(progress=False, workers=1))
    run_workflow(load_workflow(write_wf(tmp_path, "count = 1\npreview = false\n", root="c", seed=4)),
                 RunOptions(progress=False, workers=1))
    a, b, c = (artifacts(tmp_path / r)["body0000"] for r in "abc")
    for name in ("canonical.ply", "mean_shape_identity.ply", "joints.npy", "measurements.json", "body.json"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert (a / "canonical.ply").read_bytes() != (c / "canonical.ply").read_bytes()


@pytest.mark.parametrize("body, message", [
    ('mode = "explicit"\n', "needs at least one"),
    ('mode = "explicit"\n[[stages.bodies.bodies]]\nshape = { hieght = 0.5 }\n', "bodies[0]"),
    ('mode = "explicit"\n[[stages.bodies.bodies]]\nshape = { height = 1.5 }\n', "bodies[0]"),
    ('shape_ranges = { age = [0.9, 0.1] }\n', "shape_ranges.age"),
    ('count = 0\n', "count must be >= 1"),
    ('mode = "sphere"\n', "stages.bodies.mode: expected one of"),
])
def test_bad_body_blocks_are_named(tmp_path, body, message):
    with pytest.raises(WorkflowError) as info:
        load_workflow(write_wf(tmp_path, body))
    assert "stages.bodies" in str(info.value) and message in str(info.value), str(info.value)


def test_explicit_bodies(tmp_path):
    wf = write_wf(tmp_path, 'mode = "explicit"\npreview = false\n'
                            '[[stages.bodies.bodies]]\nshape = { height = 0.3, age = 0.7 }\n'
                            '[[stages.bodies.bodies]]\nshape = { height = 0.6, age = 0.7 }\n')
    run_workflow(load_workflow(wf), RunOptions(progress=False, workers=1))
    arts = artifacts(tmp_path / "store")
    h = [json.loads((arts[f"body000{i}"] / "measurements.json").read_text())["height"] for i in (0, 1)]
    assert h[1] > h[0] + 0.1
