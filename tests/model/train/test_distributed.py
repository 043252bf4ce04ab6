"""Data-parallel training: two gloo processes under torchrun end with identical replicas and
one set of checkpoints and resume; a world of one is bit-identical to no distribution; each rank
draws its own samples. The job itself is tests/model/train/ddp_job.py (analytic data, tiny nets)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from model.nets.model import FourSpaceModel
from model.train.distributed import Ranks, stream_seed
from model.train.trainer import _Run, _source, batches

from .ddp_job import tiny_config, tiny_data

JOB = Path(__file__).with_name("ddp_job.py")


def torchrun(nproc: int, mode: str, out: Path) -> None:
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", str(nproc),
           str(JOB), mode, str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]


def test_two_processes_end_with_identical_replicas_and_one_set_of_checkpoints(tmp_path):
    torchrun(2, "pair", tmp_path)
    a, b = load_file(tmp_path / "rank0.safetensors"), load_file(tmp_path / "rank1.safetensors")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    # the logged losses are means over both ranks' batches: the same record on each rank
    h0, h1 = (json.loads((tmp_path / f"rank{k}.json").read_text()) for k in range(2))
    assert h0["history"] == h1["history"] and set(h0["history"]) == {"identity", "clothing", "shape"}
    # rank 0 alone wrote: one folder per (stage, step), nothing half-written, one final model
    run = tmp_path / "run"
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == [
        "clothing-0000004", "clothing-0000006", "identity-0000004", "identity-0000006", "latest.json",
        "shape-0000004", "shape-0000006"]
    assert {p.name for p in run.iterdir()} >= {"model.safetensors", "history.json", "curves.png", "train_config.json"}
    assert not [p for p in run.rglob(".*tmp*")]
    # the second launch resumed: identity and clothing came from their checkpoint untouched
    before = load_file(run / "checkpoints" / "clothing-0000006" / "model.safetensors")
    assert all(torch.equal(before[k], a[k]) for k in a if not k.startswith("shape."))
    assert not all(torch.equal(before[k], a[k]) for k in a if k.startswith("shape."))


def test_a_world_of_one_is_bit_identical_to_no_distribution(tmp_path):
    torchrun(1, "single", tmp_path)
    hist = json.loads((tmp_path / "history.json").read_text())
    assert hist["plain"] == hist["ddp"] and len(hist["plain"]["shape"]) == 4
    plain, ddp = load_file(tmp_path / "plain.safetensors"), load_file(tmp_path / "ddp.safetensors")
    assert all(torch.equal(plain[k], ddp[k]) for k in plain)


class NoStreamSource:
    """A TrainingData without the optional `stream` hint (the trainer interleaves it)."""

    def __init__(self, data) -> None:
        self.data, self.identities, self.garments = data, data.identities, data.garments

    def stage(self, name, points=None):
        return self.data.stage(name, points)


def _first_points(data, ranks: Ranks, n: int = 3) -> list[torch.Tensor]:
    cfg = tiny_config(("identity",)).identity
    it = batches(_source(data, "identity", cfg, ranks), "identity", cfg, torch.device("cpu"), stream_seed(7, ranks.rank))
    return [next(it)["points"] for _ in range(n)]


def test_each_rank_draws_its_own_samples():
    data = tiny_data()
    single, r0, r1 = (_first_points(data, r) for r in (Ranks(), Ranks(rank=0, world=2), Ranks(rank=1, world=2)))
    assert all(torch.equal(a, b) for a, b in zip(single, r0))  # rank 0 draws what one process draws
    assert not any(torch.equal(a, b) for a, b in zip(r0, r1))
    # a source without streams: disjoint interleaved samples of the one stream
    plain = iter(NoStreamSource(data).stage("identity", {"points": 256}))
    raw = [next(plain)["points"] for _ in range(4)]
    cfg = tiny_config(("identity",)).identity
    stream1 = iter(_source(NoStreamSource(data), "identity", cfg, Ranks(rank=1, world=2)))
    assert all((next(stream1)["points"] == raw[k]).all() for k in (1, 3))
    # a source that serves this rank's share itself (rank, world_size) is read as it is
    split = NoStreamSource(data)
    split.rank, split.world_size = 1, 2
    own = iter(_source(split, "identity", cfg, Ranks(rank=1, world=2)))
    assert all((next(own)["points"] == raw[k]).all() for k in (0, 1))


def test_only_rank_0_writes_checkpoints(tmp_path):
    cfg = tiny_config(("shape",))
    data = tiny_data()
    model = FourSpaceModel(cfg.model, data.identities, data.garments)
    _Run(cfg, model, tmp_path, torch.device("cpu"), None, False, Ranks(rank=1, world=2)).checkpoint(None, "shape", 3)
    assert not (tmp_path / "checkpoints").exists()
    _Run(cfg, model, tmp_path, torch.device("cpu"), None, False, Ranks(rank=0, world=2)).checkpoint(None, "shape", 3)
    assert (tmp_path / "checkpoints" / "shape-0000003" / "state.json").is_file()


@pytest.mark.slow  # 8 s of torchrun start-up; the two-process replica test runs by default
def test_nabc_model_train_under_torchrun_reports_once(tmp_path):
    from core.config import config_to_data
    from core.files import write_json_atomic
    from model.train.data import save_npz_folder

    save_npz_folder(tiny_data(), str(tmp_path / "data"))
    write_json_atomic(tmp_path / "cfg.json", config_to_data(tiny_config(("identity", "shape"))))
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2", "-m",
           "pipeline.cli", "model", "train", str(tmp_path / "data"), str(tmp_path / "out"),
           "--config", str(tmp_path / "cfg.json"), "--no-progress"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    assert proc.stdout.count("model and curves in") == 1 and proc.stdout.count("shape: ") == 1
    assert (tmp_path / "out" / "model.safetensors").is_file()
