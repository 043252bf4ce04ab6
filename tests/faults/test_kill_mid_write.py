"""Fault injection beyond the engine: the process is killed (SIGKILL, at a failpoint: exactly
mid-write, not by timing) while it writes a training checkpoint or a shard dataset, then the
work is resumed; the result is byte-identical to an uninterrupted run's."""
from __future__ import annotations

import dataclasses
import os
import signal
from pathlib import Path

import numpy as np

from core.files import file_sha256


def _killed_at(point: str, count: int, work) -> None:
    """Run work() in a forked child that dies at the count-th pass of failpoint `point`."""
    pid = os.fork()
    if pid == 0:  # the child: arm the failpoint, work, and never return into pytest
        os.environ["NABC_FAILPOINTS"] = f"{point}={count}"
        try:
            work()
        finally:
            os._exit(0)
    _, status = os.waitpid(pid, 0)
    assert os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL, f"the child was not killed at {point}"


def test_kill_during_a_checkpoint_write_then_resume(demo, tmp_path):
    from model.train.checkpoint import latest_checkpoint
    from model.train.small import small_train_config
    from model.train.trainer import train

    base = small_train_config()
    cfg = dataclasses.replace(base, stages=("shape", "skinning"), checkpoint_every=4,
                              shape=dataclasses.replace(base.shape, steps=6),
                              skinning=dataclasses.replace(base.skinning, steps=10))
    reference = train(cfg, demo[0], tmp_path / "ref", progress=False)
    cut = tmp_path / "cut"
    # checkpoints: shape-4, shape-6 (stage end), skinning-4, skinning-8, ...: die writing skinning-8
    _killed_at("checkpoint.replace", 4, lambda: train(cfg, demo[0], cut, progress=False))
    assert latest_checkpoint(cut).name == "skinning-0000004"  # the killed write left no checkpoint
    assert any(p.name.startswith(".tmp-") for p in (cut / "checkpoints").iterdir())  # only its temp folder
    assert not (cut / "model.safetensors").exists()
    resumed = train(cfg, demo[0], cut, progress=False)
    for name in ("model.safetensors",):
        assert file_sha256(cut / name) == file_sha256(tmp_path / "ref" / name)
    assert reference.stages["skinning"]["steps"] == resumed.stages["skinning"]["steps"] == 10


def _records(n: int):
    from core.shards.writer import Record

    rng = np.random.default_rng(0)
    for i in range(n):
        g = rng.normal(size=(64, 3))
        yield "identity_sdf", Record(arrays={"points": rng.normal(size=(64, 3)).astype(np.float32),
                                              "sdf": rng.normal(size=64).astype(np.float32) * 0.01,
                                              "gradient": (g / np.linalg.norm(g, axis=1, keepdims=True)).astype(np.float32),
                                              "group": np.zeros(64, np.uint8)},
                                      sample_id=f"id{i:03d}", labels={"identity": f"id{i:03d}"})


def test_kill_during_shard_writing_then_rewrite(tmp_path):
    from core.shards.index import read_index
    from core.shards.writer import ShardConfig, write_dataset

    cfg = ShardConfig(max_records=3)
    write_dataset(tmp_path / "ref", _records(10), cfg)
    _killed_at("shards.file", 2, lambda: write_dataset(tmp_path / "cut", _records(10), cfg))
    cut = tmp_path / "cut"
    # killed after the second shard file: no index, so no reader takes the folder for a dataset
    assert not (cut / "index.json").exists()
    write_dataset(cut, _records(10), cfg)  # the rerun (the shards stage reruns the sample)
    files = sorted(p.relative_to(tmp_path / "ref") for p in (tmp_path / "ref").rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(cut) for p in cut.rglob("*") if p.is_file())
    for rel in files:
        assert file_sha256(tmp_path / "ref" / rel) == file_sha256(cut / rel), rel
    assert len(read_index(cut).kinds["identity_sdf"].shards) == 4
