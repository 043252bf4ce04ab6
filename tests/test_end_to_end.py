"""End to end through the engine: two real bodies, one coarse A-line skirt on each, drape, pose
(walk), canon, rig (Blender exports, re-checked), fields, shards and a tiny train; then a rerun
that finds everything done. The
final checks assert invariants of the data, in the manner of a physics example's final check:
finite, outside the body, signs that agree with the winding number, unit gradients, weights that
sum to one, and two samples that never share random draws (the cross-sample bug a one-body run
cannot show).

The whole module is `slow` (about 5 minutes, a third of the default suite): CI runs it after the
default suite (`.ci/run`), and `bash dev.sh test tests/test_end_to_end.py -m "not gpu"` runs it
alone. The stages it chains each keep their own default-suite tests."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from core.mesh import largest_component_faces
from core.meshio import read_ply
from pipeline.dag import RunOptions, load_workflow, run_workflow
from pipeline.dag.report import store_status
from pipeline.sim import ClothMesh
from tests.workflows import write_workflow

pytestmark = pytest.mark.slow

WORKFLOW = (
    '[stages.bodies]\nmode = "explicit"\npreview = false\n'
    '[[stages.bodies.bodies]]\nshape = { height = 0.3, weight = 0.3, age = 0.7 }\n'
    '[[stages.bodies.bodies]]\nshape = { height = 0.4, weight = 0.5, age = 0.7, gender = 1.0 }\n\n'
    '[stages.patterns]\ncount = 0\nedge_length = 0.03\ndesigns = [{ type = "skirt", style = "aline" }]\n\n'
    # the product's default drape gates and retry, on a 3 cm test mesh; both skirts as worlds of one
    # model (on a fresh machine one of them ends its first attempt just short of settled, 1.1% of
    # its vertices still moving against the gate's 1%, and the retry's longer budget settles it)
    '[stages.drape]\nbatch_size = 2\n\n'
    # a short walk (15 frames of motion) that need not settle; the other pose gates are the defaults
    '[stages.pose]\nposes = ["walk"]\n[stages.pose.sim]\nframes = 15\nsettle_frames = 20\n'
    '[stages.pose.quality]\nrequire_settled = false\n\n'
    '[stages.canon]\npreview = false\n\n'
    '[stages.rig]\nformats = ["glb", "fbx"]\npicture_size = 64\n\n'
    '[stages.fields]\nsdf = { near_counts = [3000, 3000], uniform_count = 500 }\n'
    'udf = { surface_count = 1000, near_counts = [1000, 1000, 300], uniform_count = 300, body_near_count = 1000 }\n'
    'shape = { body_surface_count = 1000, body_near_count = 1000, garment_surface_count = 1000 }\n'
    'skinning = { surface_count = 1000, near_counts = [500, 500], garment_count = 1000 }\n'
    'pose = { body_surface_count = 1000, garment_surface_count = 1000, '
    'query_mix = { surface_count = 0, near_counts = [500, 500, 100], uniform_count = 100 } }\n\n'
    '[stages.shards]\nshard = { max_records = 2 }\n\n'
    '[stages.train]\nscale = 0.05\nresolution = 32\n')


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("dataset")
    wf = write_workflow(tmp_path, WORKFLOW)
    report = run_workflow(load_workflow(wf), RunOptions(progress=False, workers=1))
    return wf, tmp_path / "store", report


def _all(root: Path, stage: str) -> list[Path]:
    """The complete artifact folders of `stage`, by sample id."""
    found = [(json.loads((d / "manifest.json").read_text())["sample_id"], d) for d in (root / stage).iterdir()
             if (d / "manifest.json").is_file()]
    return [d for _, d in sorted(found)]


def _one(root: Path, stage: str) -> Path:
    (folder,) = _all(root, stage)
    return folder


def _sample_ids(root: Path, stage: str) -> list[str]:
    return [json.loads((d / "manifest.json").read_text())["sample_id"] for d in _all(root, stage)]


def _records(root: Path, name: str) -> list[dict]:
    """Every fields artifact's record `name` (e.g. identity_sdf), as arrays, in sample order."""
    out = []
    for d in _all(root, "fields"):
        if (d / f"{name}.npz").is_file():
            with np.load(d / f"{name}.npz") as z:
                out.append({k: z[k] for k in z.files})
    return out


def test_drape_then_pose_through_the_engine(run):
    wf, root, report = run
    assert report["stages"]["drape"]["ok"] == 2, report["problems"]
    assert report["stages"]["pose"]["ok"] == 2, report["problems"]
    drapes = [json.loads((d / "manifest.json").read_text())["metrics"] for d in _all(root, "drape")]
    retried = sum(m["attempt"] > 0 for m in drapes)  # the failed members of a batch retry together
    for metrics in drapes:
        assert metrics["worlds"] == (2 if metrics["attempt"] == 0 else retried)
    for drape_dir, pose_dir, body_dir in zip(_all(root, "drape"), _all(root, "pose"), _all(root, "bodies")):
        metrics = json.loads((drape_dir / "manifest.json").read_text())["metrics"]
        assert metrics["penetrating"] == 0 and metrics["settled"]
        garment = ClothMesh.read_npz(drape_dir / "garment.npz")
        body_v = read_ply(body_dir / "canonical.ply")[0]
        # final check: finite, and the skirt hangs between the waist and the floor
        assert np.isfinite(garment.vertices).all()
        assert body_v[:, 2].min() < garment.vertices[:, 2].min() and garment.vertices[:, 2].max() < body_v[:, 2].max()
        poses = json.loads((pose_dir / "poses.json").read_text())
        assert poses["walk"]["ok"], poses
        walk = np.load(pose_dir / "pose_walk.npz")
        assert walk["garment_vertices"].shape == garment.vertices.shape
        assert (drape_dir / "drape.png").stat().st_size > 5000 and (pose_dir / "strip.png").is_file()
    assert store_status(load_workflow(wf))["problems"] == []


def test_rigged_exports_pass_their_own_check(run):
    """Each dressed sample's .glb, re-read with core.gltf and posed by its own skin, is our LBS."""
    from core.gltf import read_glb
    from core.gltf_pose import posed_meshes

    _, root, report = run
    assert report["stages"]["rig"]["ok"] == 2, report["problems"]
    for rig_dir in _all(root, "rig"):
        check = json.loads((rig_dir / "rig.json").read_text())
        assert check["ok"] and check["max_error_m"] < 1e-4 and set(check["poses"]) == {"walk"}
        names = {m.name for m in posed_meshes(read_glb(rig_dir / "rig.glb"))}
        assert names == {"body", "garment"}
        assert (rig_dir / "rig.fbx").stat().st_size > 0 and not (rig_dir / "rig.blend").exists()


def test_canon_fields_shards_and_train_follow(run):
    wf, root, report = run
    for stage in ("canon", "fields", "shards", "train"):
        assert report["stages"][stage]["ok"] == report["stages"][stage]["total"], (stage, report["problems"])
    assert report["stages"]["fields"]["total"] == 4  # two bodies and their two garments
    for d in _all(root, "canon"):
        canon = json.loads((d / "canon.json").read_text())
        assert canon["poses"]["walk"]["round_trip_max"] < 1e-5 and canon["failures"] == []
    # The dataset verifies from the workflow file, and its records carry their labels.
    from typer.testing import CliRunner

    from pipeline.cli import app

    res = CliRunner().invoke(app, ["data", "verify", str(wf), "--json"])
    assert res.exit_code == 0, res.output
    # per body: identity_sdf, skinning, shape_pairs; per garment: skinning, shape_pairs, pose, and one
    # clothing_udf for the design both bodies wear (its first body's: one design, one sheet)
    assert json.loads(res.output)["records"] == 13
    from core.shards import read_index

    index = read_index(_one(root, "shards") / "dataset")
    assert set(index.kinds) == {"identity_sdf", "clothing_udf", "shape_pairs", "skinning", "pose"}
    assert index.vocabulary["pose"] == ["walk"] and index.vocabulary["garment"] == ["x000"]
    assert index.vocabulary["identity"] == ["id000", "id001"]
    # The design's openings, the hole bar of `nabc model eval`: a skirt has its waist and its hem.
    assert index.kinds["clothing_udf"].params["openings"] == {"x000": 2}
    (udf_shard,) = index.kinds["clothing_udf"].shards
    assert udf_shard.samples == [f"{sorted(_sample_ids(root, 'canon'))[0]}/clothing_udf"]
    # The trained model loads back with one code per identity and one per garment design: both
    # bodies wear design x000, so they share its clothing code (the fit on each body is left to
    # the shape space).
    from model.train.checkpoint import load_model

    model = load_model(_one(root, "train") / "model")
    assert len(model.identity_codes) == 2 and model.garment_codes.names == ["x000"]
    res = CliRunner().invoke(app, ["data", "outputs", str(wf), "train"])
    assert res.exit_code == 0 and str(_one(root, "train")) in res.output
    # A rerun finds every sample done.
    again = run_workflow(load_workflow(wf), RunOptions(progress=False, workers=1))
    assert all(r["cached"] == r["total"] for r in again["stages"].values()), again["stages"]


def test_final_checks_on_the_data(run, body_model):
    import igl

    _, root, _ = run
    bodies = _all(root, "bodies")
    sdf, udf, skin = _records(root, "identity_sdf"), _records(root, "clothing_udf"), _records(root, "skinning")
    assert len(sdf) == 2 and len(udf) == 2 and len(skin) == 4
    for rec in sdf + udf + skin:
        assert all(np.isfinite(a).all() for a in rec.values() if a.dtype.kind == "f")
    # Two samples never share draws: the bodies' SDF queries (on near-identical mean-shape
    # identity meshes) and the garments' UDF queries differ point for point.
    for a, b in ((sdf[0]["points"], sdf[1]["points"]), (udf[0]["points"], udf[1]["points"])):
        assert len(a) == len(b) and np.mean(np.linalg.norm(a - b, axis=1) < 1e-4) < 0.01
    # SDF signs agree with the winding number of each body's identity mesh (away from the surface).
    for rec, body_dir in zip(sdf, bodies):
        v, f, _ = read_ply(body_dir / "mean_shape_identity.ply")
        shell = largest_component_faces(f)
        far = np.abs(rec["sdf"]) > 0.003
        inside = igl.fast_winding_number(v.astype(np.float64), shell, rec["points"][far].astype(np.float64)) > 0.5
        assert np.mean(inside == (rec["sdf"][far] < 0)) > 0.99
        assert np.allclose(np.linalg.norm(rec["gradient"], axis=1), 1, atol=1e-3)
    # UDFs are distances: non-negative, clipped, unit gradients off the surface.
    for rec in udf:
        assert rec["udf"].min() >= 0 and rec["udf"].max() <= 0.1 + 1e-6
        off = rec["udf"] > 1e-4
        assert np.allclose(np.linalg.norm(rec["gradient"][off], axis=1), 1, atol=1e-3)
    # Skinning weights are a partition of unity.
    for rec in skin:
        assert rec["weights"].min() >= 0 and np.allclose(rec["weights"].sum(1), 1, atol=1e-4)
    # One frame: skinning points lie where the skinning field is evaluated, on the mean-shape
    # body (group 0: surface) and on each garment's mean-shape mesh (group 254), whatever the
    # body's own shape.
    mv = body_model.mean_body().rest_vertices[0].double().numpy()
    mf = np.asarray(body_model.shell_faces, np.int64)
    canon = {json.loads((d / "manifest.json").read_text())["sample_id"]: d for d in _all(root, "canon")}
    for d in _all(root, "fields"):
        sid = json.loads((d / "manifest.json").read_text())["sample_id"]
        with np.load(d / "skinning.npz") as z:
            p, group = z["points"].astype(np.float64), z["group"]
        if sid in canon:
            gv, gf, _ = read_ply(canon[sid] / "mean_shape.ply")
            target, faces, on = gv.astype(np.float64), gf.astype(np.int64), group == 254
        else:
            target, faces, on = mv, mf, group == 0
        assert on.sum() > 100
        d2, _, _ = igl.point_mesh_squared_distance(p[on], target, faces)
        assert np.sqrt(d2).max() < 1e-4, sid


def test_the_skinning_field_trained_from_the_shards_reproduces_the_body_weights(run, body_model, tmp_path):
    """Frames agree end to end: a skinning field trained only on the pipeline's shards, evaluated
    where `FourSpaceModel.deform` evaluates it (mean-shape points), gives Anny's weights there.
    Tolerance as in tests/model/train/test_stages.py: on the 13,718 mean-body vertices a mean L1
    (summed over the 20 joints) below 0.25, the dominant joint right on > 85%. 600 steps: half of
    this dataset's draws are garment-only batches (2 bodies, 2 skirts, 2 objects a step), and at
    300 steps the field had not learned the legs yet (L1 0.52 in an environment set up afresh on
    2026-12-24, down to commits whose CI had passed at 300; 0.135 at 600)."""
    import dataclasses

    from model.train.shards import ShardData
    from model.train.small import small_train_config
    from model.train.trainer import train

    _, root, _ = run
    cfg = small_train_config()
    cfg = dataclasses.replace(cfg, stages=("skinning",), checkpoint_every=10 ** 9,
                              skinning=dataclasses.replace(cfg.skinning, steps=600, points=2048))
    res = train(cfg, ShardData(_one(root, "shards") / "dataset"), tmp_path / "skin", progress=False)
    mean = body_model.mean_body().rest_vertices[0].float()
    with torch.no_grad():
        w = res.model.skinning(mean[None])[0].numpy()
    truth = body_model.skin_weights.detach().double().numpy()  # (V, 20) over POSE_JOINTS
    l1 = np.abs(w - truth).sum(1)
    agree = (w.argmax(1) == truth.argmax(1)).mean()
    print(f"shard-trained skinning on the mean body: mean L1 {l1.mean():.3f}, dominant joint {agree:.3f}")
    assert l1.mean() < 0.25 and agree > 0.85


@pytest.mark.slow  # 19 s of shape-space training on the shards
def test_one_design_code_and_the_shape_space_carries_the_fit(run, tmp_path):
    """Both bodies wear design x000 and share its one clothing code; a shape field trained on the
    shards moves that one mean-shape garment to each body's shape, and the moved garment lies
    closer to the garment as really draped on that body than the unmoved one does (measured on
    the shards' garment correspondences: less than half the error). The design (its code and its
    canonical mesh) is the same for both; only the fit differs."""
    import dataclasses

    from model.generate import compose
    from model.train.shards import ShardData
    from model.train.small import small_train_config
    from model.train.trainer import train

    _, root, _ = run
    data = ShardData(_one(root, "shards") / "dataset")
    assert data.garments == ["x000"]
    cfg = small_train_config()
    cfg = dataclasses.replace(cfg, stages=("shape",), checkpoint_every=10 ** 9,
                              shape=dataclasses.replace(cfg.shape, steps=300, points=2048))
    model = train(cfg, data, tmp_path / "shape", progress=False).model
    pairs = [r for r in _records(root, "shape_pairs") if (r["part"] == 2).any()]  # the two garments
    assert len(pairs) == 2
    z_c = model.garment_codes.codes[:1].detach()
    moved = []
    for rec in pairs:
        on = rec["part"] == 2
        mean, shaped = rec["mean"][on], rec["shaped"][on]
        pred = compose.deform_vertices(model, mean, model.identity_codes.codes[:1].detach(), z_c, rec["beta_s"], None, None)
        err = np.linalg.norm(pred - shaped, axis=1).mean()
        unmoved = np.linalg.norm(mean - shaped, axis=1).mean()
        print(f"garment on beta_s {np.round(rec['beta_s'], 2)}: shape field error {1000 * err:.1f} mm, "
              f"unmoved {1000 * unmoved:.1f} mm")
        assert err < 0.5 * unmoved
        moved.append(pred - mean)
    # the two bodies' fits differ (measured: the garment moves ~6 and ~20 mm on average)
    sizes = [np.linalg.norm(m, axis=1).mean() for m in moved]
    assert abs(sizes[0] - sizes[1]) > 0.002

@pytest.mark.slow  # 30 s: a second data run with a held-out split, then the evaluation
def test_held_out_evaluation_fits_the_unseen_identity(run, tmp_path):
    """The same workflow with one of its two identities held out (on a copy of the store, so
    only shards and train rerun): the model never gets that identity's code, and `nabc model
    eval` fits one to its samples and reports every space it has held-out records for; the
    original dataset, without a split, is refused with the fix named."""
    import shutil

    from typer.testing import CliRunner

    from model.train.checkpoint import load_model
    from pipeline.cli import app

    wf, root, _ = run
    shutil.copytree(root, tmp_path / "store")
    held = write_workflow(tmp_path, WORKFLOW.replace("[stages.shards]\n", "[stages.shards]\nheld_out = { identities = 0.5 }\n"))
    report = run_workflow(load_workflow(held), RunOptions(progress=False, workers=1))
    assert report["stages"]["bodies"]["cached"] == 2 and report["stages"]["train"]["ok"] == 1, report["problems"]
    dataset = _newest(_all(tmp_path / "store", "shards")) / "dataset"  # copies keep their times: the new one
    index = json.loads((dataset / "index.json").read_text())
    (unseen,) = index["held_out"]["identity"]
    model_dir = _newest(_all(tmp_path / "store", "train")) / "model"
    assert unseen not in load_model(model_dir).identity_codes.names
    out = tmp_path / "eval"
    res = CliRunner().invoke(app, ["model", "eval", str(model_dir), str(dataset), "--out", str(out),
                                   "--fit-steps", "30", "--fit-points", "2048", "--resolution", "48",
                                   "--max-per-space", "1"])
    assert res.exit_code == 0, res.output
    ev = json.loads((out / "eval.json").read_text())
    assert set(ev["summary"]) == {"identity", "shape", "pose"}  # one design, one pose: neither held out
    assert list(ev["fitted_codes"]) == [f"identity/{unseen}"]
    for row in ev["samples"]:
        assert np.isfinite(row["chamfer_cm"]) and 0 <= row["f_score"] <= 1 and (out / row["picture"]).is_file()
    assert "chamfer_cm" in (out / "eval.txt").read_text()
    refused = CliRunner().invoke(app, ["model", "eval", str(model_dir), str(_one(root, "shards") / "dataset")])
    assert refused.exit_code == 2 and "held_out" in refused.output and "no held-out split" in refused.output


def _newest(folders: list[Path]) -> Path:
    """The most recently written of several artifact folders."""
    return max(folders, key=lambda d: (d / "manifest.json").stat().st_mtime)
