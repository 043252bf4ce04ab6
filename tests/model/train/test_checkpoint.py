"""Checkpoints: exact round trips, resuming mid-stage, corrupt files named in the error."""
from __future__ import annotations

import dataclasses
import json

import pytest
import torch

from model.train.checkpoint import CheckpointError, latest_checkpoint, load_checkpoint, load_model
from model.train.small import small_train_config
from model.train.trainer import train


def _cfg(steps: int, every: int):
    cfg = small_train_config()
    return dataclasses.replace(cfg, stages=("shape", "skinning"), checkpoint_every=every,
                               shape=dataclasses.replace(cfg.shape, steps=steps),
                               skinning=dataclasses.replace(cfg.skinning, steps=steps))


@pytest.fixture(scope="module")
def trained(demo, tmp_path_factory):
    out = tmp_path_factory.mktemp("ckpt")
    return train(_cfg(12, 5), demo[0], out, progress=False)


def test_round_trip_gives_identical_outputs(trained):
    model = load_model(trained.out_dir)
    x = torch.randn(1, 500, 3) * 0.4
    beta = torch.rand(1, 6)
    for a, b in [(model.shape(x, beta), trained.model.shape(x, beta)),
                 (model.skinning(x), trained.model.skinning(x)),
                 (model.body_sdf(x, model.identity_codes.codes[:1]),
                  trained.model.body_sdf(x, trained.model.identity_codes.codes[:1]))]:
        assert torch.equal(a, b)
    assert model.garment_codes.names == trained.model.garment_codes.names
    assert (trained.out_dir / "curves.png").stat().st_size > 1000
    files = {p.name for p in latest_checkpoint(trained.out_dir).iterdir()}
    assert files == {"model.safetensors", "model.json", "optimizer.safetensors", "state.json"}


def test_a_bf16_export_is_half_the_size_and_loads_back(trained, tmp_path):
    from typer.testing import CliRunner

    from pipeline.cli import app

    res = CliRunner().invoke(app, ["model", "export", str(trained.out_dir), str(tmp_path / "ship")])
    assert res.exit_code == 0, res.output
    full, half = (d / "model.safetensors" for d in (trained.out_dir, tmp_path / "ship"))
    assert half.stat().st_size < 0.55 * full.stat().st_size
    model = load_model(tmp_path / "ship")
    x = torch.randn(1, 500, 3) * 0.4
    a = model.skinning(x)
    b = trained.model.skinning(x)
    assert a.dtype == torch.float32 and (a - b).abs().max() < 0.05  # bf16 weights: ~3 significant digits
    assert not (tmp_path / "ship" / "checkpoints").exists()


def test_resume_continues_where_it_stopped(demo, tmp_path):
    out = tmp_path / "run"
    train(dataclasses.replace(_cfg(10, 4), stages=("shape",)), demo[0], out, progress=False)
    _, state, opt = load_checkpoint(latest_checkpoint(out))
    assert state["completed"] == ["shape"] and state["step"] == 10 and opt["state"]
    res = train(_cfg(10, 4), demo[0], out, progress=False)  # shape done: only skinning runs now
    assert res.stages["shape"]["steps"] == 10 and res.stages["skinning"]["steps"] == 10
    # interrupted mid-stage: fake the pointer back to the step-4 skinning checkpoint
    mid = out / "checkpoints" / "skinning-0000008"
    assert mid.is_dir()
    (out / "checkpoints" / "latest.json").write_text(json.dumps({"name": mid.name}))
    res = train(_cfg(10, 4), demo[0], out, progress=False)
    assert res.history["skinning"][-1][0] == 9  # resumed at step 8, ran steps 8 and 9


def test_corrupt_checkpoint_names_the_file(trained, tmp_path):
    import shutil

    folder = tmp_path / "copy"
    shutil.copytree(latest_checkpoint(trained.out_dir), folder)
    target = folder / "model.safetensors"
    data = bytearray(target.read_bytes())
    data[len(data) // 2] ^= 0xFF
    target.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="model.safetensors"):
        load_checkpoint(folder)
    target.write_bytes(b"\x00" * 16)
    with pytest.raises(CheckpointError, match=r"model.safetensors: corrupt or unreadable"):
        load_model(folder)
    (folder / "model.json").write_text("{not json")
    with pytest.raises(CheckpointError, match=r"model.json: corrupt JSON"):
        load_model(folder)


def test_changed_model_config_refuses_to_resume(trained, demo):
    cfg = _cfg(12, 5)
    bigger = dataclasses.replace(cfg.model, code_init_std=0.5)
    with pytest.raises(CheckpointError, match="model config differs"):
        train(dataclasses.replace(cfg, model=bigger), demo[0], trained.out_dir, progress=False)
