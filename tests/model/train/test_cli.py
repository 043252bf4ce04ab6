"""The `model` commands end to end on a tiny trained model (extraction at a coarse grid)."""
from __future__ import annotations

import dataclasses
import json

import pytest
from typer.testing import CliRunner

from model.train.small import small_train_config
from model.train.trainer import train
from pipeline.model_cli import app

runner = CliRunner()


@pytest.fixture(scope="module")
def model_dir(demo, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli_model")
    cfg = small_train_config(scale=0.05)
    train(dataclasses.replace(cfg, checkpoint_every=10 ** 9), demo[0], out, progress=False)
    return out


@pytest.mark.parametrize("command", ["train", "eval", "export", "fit", "generate", "interpolate", "edit", "animate",
                                     "make-demo-data", "default"])
def test_help(command):
    res = runner.invoke(app, [command, "--help"])
    assert res.exit_code == 0 and "Usage" in res.output


def test_generate_interpolate_edit_animate(model_dir, tmp_path):
    sample = json.dumps({"identity": "random", "garment": 1, "shape": {"height": 0.7}, "pose": "walk"})
    res = runner.invoke(app, ["generate", str(model_dir), str(tmp_path / "g"), "--sample", sample, "--resolution", "40",
                              "--unified"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "g" / "sample000_clothed.ply").stat().st_size > 1000  # the unified field's one surface
    assert (tmp_path / "g" / "sample000_body.ply").is_file() and (tmp_path / "g" / "sample000.png").is_file()
    _assert_garment_outside(tmp_path / "g" / "sample000")
    res = runner.invoke(app, ["interpolate", str(model_dir), str(tmp_path / "i"), "--space", "shape",
                              "--b", '{"shape": {"weight": 1.0}}', "--steps", "3", "--resolution", "40"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "i" / "interpolate_shape.png").is_file()
    res = runner.invoke(app, ["edit", str(model_dir), str(tmp_path / "e"), "--swap", "clothing", "--swap", "pose",
                              "--b", '{"garment": 1, "pose": "sit"}', "--resolution", "40"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "e" / "a_with_b_clothing_pose_body.ply").is_file()
    res = runner.invoke(app, ["animate", str(model_dir), str(tmp_path / "a"), "--poses", "canonical,walk",
                              "--resolution", "40"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "a" / "frame0001_body.ply").is_file()
    _assert_garment_outside(tmp_path / "a" / "frame0001")
    res = runner.invoke(app, ["animate", str(model_dir), str(tmp_path / "o"), "--poses", "walk", "--resolution", "40",
                              "--mesh-format", "OBJ"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "o" / "frame0000_body.obj").read_text().count("\nf ") > 100
    res = runner.invoke(app, ["generate", str(model_dir), str(tmp_path / "x"), "--mesh-format", "dae"])
    said = " ".join(res.output.replace("│", " ").split())  # rich wraps the message in a box
    assert res.exit_code == 2 and "'dae' is not a mesh format; use one of ply, obj" in said, res.output
    assert not (tmp_path / "x").exists()


def _assert_garment_outside(stem) -> None:
    """The collision fix ran: no vertex of <stem>_garment.ply is inside <stem>_body.ply."""
    import igl
    import numpy as np

    from core.meshio import read_ply

    bv, bf, _ = read_ply(f"{stem}_body.ply")
    gv, _, _ = read_ply(f"{stem}_garment.ply")
    assert len(gv) > 0
    w = igl.fast_winding_number(bv.astype(np.float64), bf.astype(np.int64), gv.astype(np.float64))
    assert (np.abs(w) <= 0.5).all()


def test_errors_are_messages(model_dir, tmp_path):
    res = runner.invoke(app, ["generate", str(tmp_path / "nowhere"), str(tmp_path / "o")])
    assert res.exit_code == 2 and "model.json: missing" in res.output
    res = runner.invoke(app, ["generate", str(model_dir), str(tmp_path / "o"), "--sample", '{"garment": 7}'])
    assert res.exit_code == 2 and "out of range" in res.output
    res = runner.invoke(app, ["interpolate", str(model_dir), str(tmp_path / "o"), "--space", "colour"])
    assert res.exit_code == 2 and "space must be" in res.output


def test_a_command_given_no_model_uses_the_default_one(model_dir, tmp_path, monkeypatch):
    """OUT alone: the default model ($NABC_MODEL here, the shipped checkpoint otherwise); a
    default that holds no model is named with the fix; three paths are refused."""
    monkeypatch.setenv("NABC_MODEL", str(model_dir))
    res = runner.invoke(app, ["generate", str(tmp_path / "g"), "--resolution", "32"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "g" / "sample000_body.ply").is_file()
    res = runner.invoke(app, ["default"])
    assert res.exit_code == 0 and json.loads(res.output)["folder"] == str(model_dir)
    monkeypatch.setenv("NABC_MODEL", str(tmp_path / "empty"))
    res = runner.invoke(app, ["generate", str(tmp_path / "g2")])
    assert res.exit_code == 2 and "NABC_MODEL" in res.output and "lacks model.json" in res.output
    res = runner.invoke(app, ["generate", str(model_dir), str(tmp_path / "a"), str(tmp_path / "b")])
    assert res.exit_code == 2 and "give [MODEL] OUT" in res.output


def test_train_reads_a_toml_config_and_names_a_bad_one(tmp_path):
    (tmp_path / "bad.toml").write_text("[clothing]\nsteps = \n")
    res = runner.invoke(app, ["train", "demo", str(tmp_path / "o"), "--config", str(tmp_path / "bad.toml")])
    assert res.exit_code == 2 and "bad.toml: not valid TOML" in res.output
    (tmp_path / "typo.toml").write_text("[clothing]\nstepz = 3\n")
    res = runner.invoke(app, ["train", "demo", str(tmp_path / "o"), "--config", str(tmp_path / "typo.toml")])
    assert res.exit_code == 2 and "stepz" in res.output


def test_fit_an_image_by_its_parsing_map(model_dir, tmp_path):
    """A clothed body the model generates, rendered into the parsing map a perfect parser would
    write (LIP labels), is fitted through `fit IMAGE --parsing` (a few steps per stage): the
    silhouettes' IoUs in fit.json, the design start chosen by the rendered overlap, the overlay,
    a sample spec; and the refusals of what an image cannot take."""
    import numpy as np
    from PIL import Image

    from core.meshio import read_ply
    from model.fit.inputs import Camera
    from model.fit.parsing import parts_as_labels, render_parts

    res = runner.invoke(app, ["generate", str(model_dir), str(tmp_path / "g"), "--sample",
                              json.dumps({"garment": 0, "pose": "a_pose"}), "--resolution", "40"])
    assert res.exit_code == 0, res.output
    body, garment = (read_ply(tmp_path / "g" / f"sample000_{part}.ply")[:2] for part in ("body", "garment"))
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = [[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]], [0.0, -3.0, 0.0]
    intrinsics = (300.0, 300.0, 79.5, 119.5)
    parts = render_parts(body, garment, Camera(pose=pose, intrinsics=intrinsics, size=(160, 240)))
    Image.fromarray(parts_as_labels(parts, "lip")).save(tmp_path / "person.png")
    out = tmp_path / "fit"
    args = ["fit", str(tmp_path / "person.png"), "--parsing", str(tmp_path / "person.png"), "--model", str(model_dir),
            "--intrinsics", *map(str, intrinsics), "--steps", "20", "20", "10", "--resolution", "32", "--out", str(out)]
    res = runner.invoke(app, args + ["--refine", "10"])
    assert res.exit_code == 0, res.output
    assert "silhouette IoU" in res.output and "distance_m: " in res.output and "refined (10 steps)" in res.output
    report = json.loads((out / "fit.json").read_text())
    assert set(report["refinement"]["after"]) == {"iou_skin", "iou_garment", "silhouette_iou"}
    m, start = report["metrics"], report["clothing_start"]
    assert m["silhouette_iou"] > 0.6 and 0 <= m["iou_skin"] <= 1 and 0 <= m["iou_garment"] <= 1, m
    assert start["design"] == max(start["iou"], key=start["iou"].get) and len(start["iou"]) == 2
    assert report["placement"]["scale"] == 1.0 and report["placement"]["translation_m"][1] == 0.0  # not seen
    assert {"overlay.png", "overlay_refined.png", "sample.json", "fit_body.ply", "fit_garment.ply",
            "fit_refined_garment.ply"} <= {p.name for p in out.iterdir()}
    res = runner.invoke(app, args + ["--labels", "nine"])
    assert res.exit_code == 2 and "--labels 'nine'" in res.output


def test_fit_a_foreign_scan_and_reuse_the_fit(model_dir, tmp_path):
    """A real posed body as a third party would hand it over (centimetres, Y up, noise) is read
    into our frame, fitted (a few steps per stage), and the fit comes back as meshes, metrics,
    a picture and a sample spec that `generate` takes."""
    import numpy as np
    import torch

    from model.body import BodyModel
    from model.body.poses import named_pose

    body = BodyModel()
    posed = body(beta_s=[[0.5] * 6], theta=torch.as_tensor(named_pose("walk")[None])).vertices[0].double().numpy()
    scan = np.stack([posed[:, 0], posed[:, 2], -posed[:, 1]], 1) * 100  # ours (x, y, z) -> Y-up (x, z, -y), cm
    scan += np.random.default_rng(0).normal(scale=0.2, size=scan.shape)
    np.save(tmp_path / "scan.npy", scan)
    out = tmp_path / "fit"
    res = runner.invoke(app, ["fit", str(tmp_path / "scan.npy"), "--model", str(model_dir), "--out", str(out),
                              "--steps", "10", "10", "10", "--resolution", "32"])
    assert res.exit_code == 0, res.output
    assert "units: cm" in res.output and "up: +y" in res.output
    # progress while it runs (not a terminal: lines), every stage to its last step (the body
    # stage's 10 steps are all the yaw candidates' probe)
    for stage in ("rigid (yaw 0.00, a_pose)", "rigid (yaw 3.14, arms_up)", "body (yaw 0.00, ", "body (yaw 3.14, ",
                  "clothed"):
        assert f"fit {stage}" in res.output and "step 10/10, loss" in res.output.split(f"fit {stage}")[1].split("\n")[0], \
            res.output
    report = json.loads((out / "fit.json").read_text())
    placement = report["placement_start"]  # every start recorded, the one kept among them
    assert len(placement["starts"]) == 6 and {"yaw": placement["yaw"], "pose": placement["pose"]} in [
        {"yaw": st["yaw"], "pose": st["pose"]} for st in placement["starts"] if "probe_loss" in st]
    m = report["metrics"]
    assert m["chamfer_cm"] < 50 and 0 <= m["f_score"] <= 1 and report["input"]["units"]["value"] == "cm"
    start = report["clothing_start"]  # the clothed stage starts from the design that explains the scan best
    scores = start["unified_field_m"]
    assert set(scores) == {"tshirt", "skirt"} and start["design"] == min(scores, key=scores.get)
    assert {"fit_body.ply", "fit.png", "sample.json", "pose.npy"} <= {p.name for p in out.iterdir()}
    again = runner.invoke(app, ["generate", str(model_dir), str(tmp_path / "again"), "--sample",
                                str(out / "sample.json"), "--resolution", "32"])
    assert again.exit_code == 0, again.output


def test_fit_a_depth_map_and_refine_it(model_dir, tmp_path):
    """A real posed body rendered by a pinhole camera into a 16-bit PNG (millimetres, a wall
    behind) with its mask is fitted as a depth map (the camera's view only, the free-space term)
    and refined; the image metrics, the residual picture and the refined meshes come out."""
    import numpy as np
    import torch
    from PIL import Image

    from model.body import BodyModel
    from model.body.poses import named_pose
    from model.fit.camera import render_depth
    from model.fit.inputs import Camera

    body = BodyModel()
    posed = body(beta_s=[[0.5] * 6], theta=torch.as_tensor(named_pose("walk")[None])).vertices[0].double().numpy()
    used, faces = np.unique(np.asarray(body.shell_faces, np.int64), return_inverse=True)
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # camera x, y (down), z (forward) in ours
    pose[:3, 3] = [0.0, -3.0, 0.0]
    intr = (200.0, 200.0, 79.5, 99.5)
    depth = render_depth(posed[used], faces.reshape(-1, 3), Camera(pose=pose, intrinsics=intr, size=(160, 200)))
    Image.fromarray(np.where(depth > 0, np.round(depth * 1000), 5000).astype(np.uint16)).save(tmp_path / "d.png")
    Image.fromarray(((depth > 0) * 255).astype(np.uint8)).save(tmp_path / "m.png")
    out = tmp_path / "dfit"
    res = runner.invoke(app, ["fit", str(tmp_path / "d.png"), "--model", str(model_dir), "--out", str(out),
                              "--intrinsics", *map(str, intr), "--mask", str(tmp_path / "m.png"),
                              "--steps", "10", "10", "10", "--resolution", "32", "--refine", "20"])
    assert res.exit_code == 0, res.output
    assert "silhouette IoU" in res.output and "refined (20 steps)" in res.output
    report = json.loads((out / "fit.json").read_text())
    m, ref = report["metrics"], report["refinement"]
    assert 0.3 < m["silhouette_iou"] <= 1 and m["depth_error_cm"] < 30 and report["source"] == "depth"
    assert ref["after"]["silhouette_iou"] > 0.3 and ref["before"] == m and ref["steps"] == 20
    assert {"residual.png", "fit_refined_body.ply", "fit_refined.png", "fit.png", "sample.json"} <= {
        p.name for p in out.iterdir()}
    assert not (tmp_path / ".dfit.partial").exists()


def test_fit_refuses_unusable_input(model_dir, tmp_path):
    import numpy as np
    from PIL import Image

    np.save(tmp_path / "nan.npy", np.full((100, 3), np.nan))
    res = runner.invoke(app, ["fit", str(tmp_path / "nan.npy"), "--model", str(model_dir)])
    assert res.exit_code == 2 and "nan.npy" in res.output
    res = runner.invoke(app, ["fit", str(tmp_path / "nan.npy"), "--model", str(model_dir), "--mask", "m.png"])
    assert res.exit_code == 2 and "--intrinsics" in res.output
    # a refused input leaves no output folder behind, not even a partial one
    Image.fromarray(np.full((40, 30), 120, np.uint8)).save(tmp_path / "eight_bit.png")
    res = runner.invoke(app, ["fit", str(tmp_path / "eight_bit.png"), "--model", str(model_dir), "--out",
                              str(tmp_path / "never"), "--intrinsics", "30", "30", "15", "20"])
    assert res.exit_code == 2 and "eight_bit.png: 8-bit greyscale PNG" in res.output
    assert not any(p.name.endswith("never") or "never" in p.name for p in tmp_path.iterdir())
    # an organised .pcd is a depth frame without --intrinsics: its box is checked as one
    from tests.model.fit.test_depth_frames import write_pcd

    v, u = np.mgrid[0:40, 0:30]
    z = np.full((40, 30), 2.0)
    write_pcd(tmp_path / "frame.pcd", np.stack([(u - 14.5) * z / 30, (v - 19.5) * z / 30, z], -1), "binary")
    res = runner.invoke(app, ["fit", str(tmp_path / "frame.pcd"), "--model", str(model_dir), "--box", "50", "0", "60", "9"])
    assert res.exit_code == 2 and "frame.pcd: the box [50, 0, 60, 9] covers 0x9 pixels" in res.output, res.output


def test_raised_arms_are_fitted_from_a_raised_arms_start(model_dir):
    """A person with raised arms is placed from the start pose that explains them (from the
    rest pose alone such an input was fitted turned round, its arms never raised) and faces
    the way it was read. The input is the model's own mean body with raised arms, so the
    choice does not depend on how well this small model was trained."""
    import numpy as np
    import torch

    from model.body import BodyModel
    from model.body.poses import named_pose
    from model.extract.grid import GridConfig
    from model.fit.optimise import FitConfig, fit_points
    from model.generate import compose
    from model.train.checkpoint import load_model

    model, body = load_model(model_dir), BodyModel()
    z_i = model.identity_codes.codes.detach().mean(0, keepdim=True)
    z_c = model.garment_codes.codes.detach().mean(0, keepdim=True)
    v, _ = compose.body_mesh(model, z_i, GridConfig(resolution=48))
    beta = torch.full((1, 6), 0.5)
    theta = torch.as_tensor(named_pose("arms_up")[None], dtype=torch.float32)
    with torch.no_grad():
        posed = model.deform(torch.as_tensor(v, dtype=torch.float32)[None], z_i, z_c, beta, theta,
                             body.rest_joints(beta).float())["x_p"][0].numpy()
    cfg = FitConfig(clothing=False, steps={"rigid": 60, "body": 10, "clothed": 0}, candidate_steps=10)
    res = fit_points(model, body, posed + [0.03, -0.02, 0.01], cfg)
    assert res.placement_start["pose"] == "arms_up", res.placement_start["starts"]
    assert abs(np.angle(np.exp(1j * res.yaw))) < 0.3, res.yaw


def test_only_each_yaws_best_start_takes_the_whole_rigid_budget(model_dir):
    """Every start gets `start_steps` rigid steps; only each yaw's best goes on to the rest of the
    rigid budget and the body probe. The body stage of a clothed fit poses with skinning weights
    fixed per extraction, and they are recomputed when the clothed stage re-extracts."""
    import numpy as np
    import torch

    from model.body import BodyModel
    from model.fit.optimise import FitConfig, _Surfaces, fit_points
    from model.train.checkpoint import load_model

    model, body = load_model(model_dir), BodyModel()
    counts: dict[str, int] = {}
    progress = lambda label, step, steps, loss: counts.__setitem__(label, counts.get(label, 0) + 1)  # noqa: E731
    cfg = FitConfig(steps={"rigid": 12, "body": 6, "clothed": 4}, start_steps=4, candidate_steps=3,
                    scan_points=300, surface_points=300, resolution=32, reextract_every=2)
    scan = np.random.default_rng(0).normal(scale=[0.15, 0.1, 0.45], size=(2000, 3))
    res = fit_points(model, body, scan, cfg, progress=progress)
    rigid = {k: n for k, n in counts.items() if k.startswith("rigid")}
    assert len(rigid) == len(cfg.yaw_candidates) * len(cfg.start_poses)
    assert sorted(rigid.values()) == [4] * 4 + [12] * 2, rigid
    assert all(counts[f"body (yaw {y:.2f}, {p})"] == 3 for k, n in rigid.items() if n == 12
               for y, p in [(float(k.split()[2].rstrip(",")), k.split()[3].rstrip(")"))])
    assert len(res.history["rigid"]) == 12 and len(res.history["body"]) == 6 and len(res.history["clothed"]) == 4
    assert all(np.isfinite(v).all() for v in res.history.values())

    surfaces = _Surfaces(model, cfg, np.random.default_rng(0))
    codes = model.identity_codes.codes.detach()
    surfaces.extract(codes[:1], None)
    first = surfaces.skinning_weights()
    with torch.no_grad():
        assert torch.allclose(first, model.skinning(surfaces.points[None]))
    surfaces.extract(codes[-1:], model.garment_codes.codes.detach()[:1])
    with torch.no_grad():
        assert torch.allclose(surfaces.skinning_weights(), model.skinning(surfaces.points[None]))


def test_the_fit_command_defaults_to_the_optimiser_step_budgets():
    """`nabc model fit --steps` defaults to `FitConfig`'s budgets (a literal there, so that the
    CLI's start-up does not import torch)."""
    import inspect

    from model.fit.optimise import DEFAULT_STEPS, STAGES
    from pipeline.model_cli import fit

    assert inspect.signature(fit).parameters["steps"].default == tuple(DEFAULT_STEPS[s] for s in STAGES)
