"""A data-parallel training job for the tests, run as `torchrun --nproc_per_node N ddp_job.py MODE OUT`.

MODE pair:   train identity + clothing, then resume the same out dir adding the shape stage
             (train() joins the process group from torchrun's environment); every rank then
             writes its parameters to OUT/rank<k>.safetensors and its history to OUT/rank<k>.json.
MODE single: (one process) the same config trained without distribution into OUT/plain and as a
             world of one into OUT/ddp; parameters go to OUT/{plain,ddp}.safetensors.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import torch
from safetensors.torch import save_file

from model.nets.clothing import ClothingConfig
from model.nets.encoding import EncodingConfig
from model.nets.fields import PoseConfig, ShapeConfig, SkinningConfig
from model.nets.mlp import MLPConfig
from model.nets.model import ModelConfig
from model.nets.siren import IdentityConfig
from model.train.analytic_data import AnalyticDataConfig, make_analytic_data
from model.train.config import ClothingStage, IdentityStage, ShapeStage, TrainConfig
from model.train.trainer import train


def tiny_config(stages: tuple[str, ...]) -> TrainConfig:
    """Networks of width 16-32 and a few steps per stage: seconds on one CPU core."""
    mlp = MLPConfig(hidden=32, layers=2, skips=(1,), encoding=EncodingConfig(frequencies=2))
    model = ModelConfig(identity=IdentityConfig(code_dim=8, hidden=32, layers=2, mapping_hidden=16),
                        clothing=ClothingConfig(code_dim=8, hidden=32, blocks=1, encoding=EncodingConfig(frequencies=2)),
                        shape=ShapeConfig(mlp=mlp), skinning=SkinningConfig(mlp=mlp), pose=PoseConfig(mlp=mlp),
                        code_init_std=0.1)
    common = dict(steps=6, batch_objects=2, points=256, warmup_steps=2)
    return TrainConfig(model=model, stages=stages, identity=IdentityStage(**common, code_lr=1e-2),
                       clothing=ClothingStage(**common, code_lr=1e-2), shape=ShapeStage(**common, lr=1e-3),
                       checkpoint_every=4, keep_checkpoints=100, log_every=2)


def tiny_data():
    return make_analytic_data(AnalyticDataConfig(points=1024))


def _save(model, path: Path) -> None:
    save_file({k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}, str(path))


def main(mode: str, out: Path) -> None:
    torch.set_num_threads(1)
    data = tiny_data()
    if mode == "pair":
        train(tiny_config(("identity", "clothing")), data, out / "run", progress=False)
        res = train(tiny_config(("identity", "clothing", "shape")), data, out / "run", progress=False)
        _save(res.model, out / f"rank{res.rank}.safetensors")
        (out / f"rank{res.rank}.json").write_text(json.dumps({"history": res.history, "stages": res.stages}))
    elif mode == "single":
        cfg = tiny_config(("identity", "shape"))
        plain = train(cfg, data, out / "plain", progress=False, distributed=False)
        ddp = train(cfg, data, out / "ddp", progress=False)
        assert torch.distributed.is_initialized() and torch.distributed.get_world_size() == 1
        _save(plain.model, out / "plain.safetensors")
        _save(ddp.model, out / "ddp.safetensors")
        (out / "history.json").write_text(json.dumps({"plain": plain.history, "ddp": ddp.history}))
    else:
        raise SystemExit(f"unknown mode {mode!r}; use pair or single")


if __name__ == "__main__":
    main(sys.argv[1], Path(sys.argv[2]))
