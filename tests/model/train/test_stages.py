"""Each training stage on tiny real data: the loss falls below a stated threshold; the identity
network's body matches its training mesh; stages leave other spaces untouched."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from model.train.small import small_train_config
from model.train.trainer import train


def run_stage(demo, tmp_path, stage: str, steps: int, **overrides):
    cfg = small_train_config()
    scfg = dataclasses.replace(cfg.stage(stage), steps=steps, **overrides)
    cfg = dataclasses.replace(cfg, stages=(stage,), checkpoint_every=10 ** 9, **{stage: scfg})
    return train(cfg, demo[0], tmp_path / stage, progress=False)


@pytest.fixture(scope="module")
def identity_run(demo, tmp_path_factory):
    """The identity stage: 300 steps of a 3 x 128 SIREN on two real Anny bodies (~30 s)."""
    return run_stage(demo, tmp_path_factory.mktemp("id"), "identity", 300)


def test_identity_loss_and_body_within_a_centimetre(identity_run, demo):
    from model.extract.grid import GridConfig
    from model.extract.meshops import chamfer
    from model.generate.compose import body_mesh

    rows = np.asarray(identity_run.history["identity"])
    assert rows[-1, 1] < 0.02 and rows[-1, 1] < 0.2 * rows[0, 1]  # weighted total
    model = identity_run.model
    for k in range(2):
        v, f = body_mesh(model, model.identity_codes.codes[k:k + 1].detach(), GridConfig(resolution=96))
        c = chamfer(v, f, *demo[1][f"identity/{k}"], n=8000)
        assert c["chamfer"] < 0.01, c  # symmetric mean distance (m) to the training body


def test_clothing_stage_leaves_the_body_sdf_bit_identical(identity_run, demo, tmp_path):
    from model.train.checkpoint import save_checkpoint

    out = tmp_path / "clothing"
    save_checkpoint(out, identity_run.model, None, {"stage": "identity", "step": 300,
                                                     "completed": ["identity"], "history": {}, "summary": {}})
    x = torch.as_tensor(demo[0].records["identity"][0]["points"][:2000])[None]
    z = identity_run.model.identity_codes.codes[:1].detach().clone()
    before = identity_run.model.body_sdf(x, z).detach()
    cfg = small_train_config()
    cfg = dataclasses.replace(cfg, stages=("identity", "clothing"), checkpoint_every=10 ** 9,
                              clothing=dataclasses.replace(cfg.clothing, steps=100))
    (out / "train_config.json").unlink(missing_ok=True)
    res = train(cfg, demo[0], out, progress=False)
    rows = np.asarray(res.history["clothing"])
    assert rows[-1, 1] < 0.02 and rows[-1, 1] < 0.6 * rows[0, 1]  # UDF L1 (m) + latent prior
    assert torch.equal(res.model.identity_codes.codes.detach()[:1], z)
    assert torch.equal(res.model.body_sdf(x, z).detach(), before)
    with torch.no_grad():  # a different clothing code, same body
        res.model.garment_codes.codes.mul_(-3.0)
    assert torch.equal(res.model.body_sdf(x, z).detach(), before)


def test_shape_stage(demo, tmp_path):
    rows = np.asarray(run_stage(demo, tmp_path, "shape", 150).history["shape"])
    assert rows[-1, 1] < 0.3 * rows[0, 1] and rows[-1, 1] < 0.04  # mean point error (m)


@pytest.mark.slow
def test_skinning_reproduces_body_weights(demo, tmp_path):
    """Slow (~1 min; the default run has the same check, same tolerance, on the pipeline's own
    shards: tests/test_end_to_end.py). Tolerance: on the 13,718 body vertices the predicted weights differ from Anny's by a mean
    L1 (summed over the 20 joints) below 0.25, and the dominant joint agrees on > 85% of them."""
    res = run_stage(demo, tmp_path, "skinning", 300)
    rows = np.asarray(res.history["skinning"])
    assert rows[-1, 1] < 0.3 and rows[-1, 1] < 0.3 * rows[0, 1]
    rec = demo[0].records["skinning"][0]
    n_body = 13718
    x = torch.as_tensor(rec["points"][:n_body])[None]
    with torch.no_grad():
        w = res.model.skinning(x)[0].numpy()
    truth = rec["weights"][:n_body]
    l1 = np.abs(w - truth).sum(1)
    agree = (w.argmax(1) == truth.argmax(1)).mean()
    print(f"skinning on body vertices: mean L1 {l1.mean():.3f}, dominant joint agreement {agree:.3f}")
    assert l1.mean() < 0.25 and agree > 0.85


def test_pose_stage(demo, tmp_path):
    res = run_stage(demo, tmp_path, "pose", 60)
    rows = np.asarray(res.history["pose"])
    assert rows[-1, 1] < 0.8 * rows[0, 1]
    summary = res.stages["pose"]
    assert set(summary["terms"]) == {"collision", "displacement", "landmark", "udf_consistency"}


def _garment_check(model, demo, k: int, resolution: int):
    from core.mesh import boundary_loops
    from model.extract.grid import GridConfig
    from model.extract.meshops import chamfer
    from model.generate.compose import garment_mesh

    v, f = garment_mesh(model, model.garment_codes.codes[k:k + 1].detach(), GridConfig(resolution=resolution))
    name = demo[0].garments[k]
    return boundary_loops(f), chamfer(v, f, *demo[1][f"garment/{name}"], n=8000)


@pytest.mark.slow
def test_udf_extraction_of_a_trained_garment(demo, tmp_path):
    """~1.5 min: 900 clothing steps, then MeshUDF at 128. The extracted garment is open (has
    boundary loops: hem, cuffs, collar and the box mesh's open seams), covers its training
    garment (training samples within 1.5 cm on average; last measured 1.52 cm, a known near-miss)
    and lies within 2 cm of it (symmetric mean chamfer)."""
    res = run_stage(demo, tmp_path, "clothing", 900)
    loops, c = _garment_check(res.model, demo, 0, 128)
    print("trained garment:", loops, c)
    assert loops >= 1 and c["b_to_a"] < 0.015 and c["chamfer"] < 0.02, c


@pytest.mark.slow  # 17 s of training; test_shape_stage and the e2e train and extract garments by default
def test_udf_extraction_of_a_briefly_trained_garment(demo, tmp_path):
    """~30 s: 250 clothing steps; loose bounds (the field is still rough): open, and the training
    garment lies within 3 cm on average of the extracted one."""
    res = run_stage(demo, tmp_path, "clothing", 250)
    loops, c = _garment_check(res.model, demo, 1, 96)
    print("briefly trained garment:", loops, c)
    assert loops >= 1 and c["b_to_a"] < 0.03, c


@pytest.mark.gpu
def test_stages_run_on_cuda_with_bf16(demo, tmp_path):
    if not torch.cuda.is_available():
        pytest.skip("no CUDA")
    cfg = small_train_config(scale=0.1)
    res = train(dataclasses.replace(cfg, checkpoint_every=10 ** 9), demo[0], tmp_path, device="cuda", progress=False)
    for stage, rows in res.history.items():
        assert np.isfinite(np.asarray(rows)[:, 1]).all(), stage


def test_train_stage_rejects_a_required_space_without_data():
    """The `train` DAG stage never silently skips a model stage: a required space whose records
    are missing (every drape rejected: no clothing, no pose) rejects it, naming space and source."""
    from model.train.shards import STAGE_KINDS
    from pipeline.dag import Rejected, WorkflowError
    from pipeline.dag.config import build_config
    from pipeline.training.stage import SPACES, TrainStageConfig, check_required

    assert {s: k for s, (k, _) in SPACES.items()} == STAGE_KINDS
    body_only = {"identity_sdf", "shape_pairs", "skinning"}
    with pytest.raises(Rejected) as info:
        check_required(TrainStageConfig().require, body_only, {"canon": (0, 4), "bodies": (4, 4)})
    reason = info.value.reason
    assert "clothing, pose" in reason and "clothing: no clothing_udf records" in reason and "drape" in reason
    assert "0 of 4 canon samples usable" in reason and info.value.metrics == {"missing_spaces": ["clothing", "pose"]}
    check_required(("identity", "shape"), body_only, {})  # an explicit subset: allowed to skip the rest
    check_required(TrainStageConfig().require, set(STAGE_KINDS.values()), {})
    with pytest.raises(WorkflowError, match="require: unknown space"):
        build_config(TrainStageConfig, {"require": ["identity", "clothes"]}, "wf.toml: stages.train")
