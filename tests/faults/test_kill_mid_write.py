"""Fault injection beyond the engine: the process is killed (SIGKILL, at a failpoint: exactly
mid-write, not by timing) while it writes a training checkpoint or a shard dataset, then the
work is resumed; the result is byte-identical to an uninterrupted run's."""
from __future__ import annotations

import dataclasses
import os
import signal
from pathlib import Path

import numpy as np
import pytest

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


def _drape_workflow(folder: Path, root: str) -> Path:
    from tests.workflows import write_workflow

    return write_workflow(folder, "[stages.bodies]\nmode = \"grid\"\nidentities = 1\nshapes = 1\n"
                                  "[stages.patterns]\ncount = 0\nbodies_per_design = 1\nedge_length = 0.03\n"
                                  "designs = [{ type = \"tshirt\" }]\n[stages.drape]\n",
                          name=f"{root}.toml", root=root)


@pytest.mark.slow
def test_kill_during_a_drape_subprocess_then_resume(tmp_path, monkeypatch):
    """The drape runs in a process of its own (isolate = True): killed mid-simulation, the run
    records a retryable failure and exits non-zero; the next run drapes it again, to the same bytes."""
    import json

    from pipeline.dag import RunOptions, load_workflow, run_workflow

    opts = RunOptions(progress=False, workers=1)
    ref = run_workflow(load_workflow(_drape_workflow(tmp_path, "ref")), opts)
    assert ref["stages"]["drape"]["ok"] == 1, ref
    wf = load_workflow(_drape_workflow(tmp_path, "cut"))
    monkeypatch.setenv("NABC_FAILPOINTS", "sim.frame=20")  # the isolated child inherits it
    cut = run_workflow(wf, opts)
    assert cut["stages"]["drape"]["failed"] == 1 and cut["errors"], cut
    failure = next((tmp_path / "cut" / "drape" / "_failed").glob("*.json"))
    assert "isolated process died (signal 9)" in json.loads(failure.read_text())["reason"]
    monkeypatch.delenv("NABC_FAILPOINTS")
    again = run_workflow(wf, opts)
    assert again["stages"]["drape"]["ok"] == 1 and again["stages"]["bodies"]["cached"] == 1
    a, b = (next(d for d in (tmp_path / r / "drape").iterdir() if not d.name.startswith("_")) for r in ("ref", "cut"))
    assert a.name == b.name  # the same key
    files = json.loads((a / "manifest.json").read_text())["files"]
    assert files == json.loads((b / "manifest.json").read_text())["files"]  # every file's sha256


def test_every_training_segment_draws_its_own_samples(demo):
    """The restart at a checkpoint step must not replay the stream's beginning: segment k has
    its own draws, and the same ones each time it is asked for."""
    import itertools

    from model.train.trainer import stream_of

    source = demo[0].stage("shape", points={"points": 64})
    first = [next(stream_of(source, k))["points_mean"] for k in (0, 1, 2)]
    assert not np.array_equal(first[0], first[1]) and not np.array_equal(first[1], first[2])
    again = list(itertools.islice(stream_of(source, 1), 3))
    assert np.array_equal(again[0]["points_mean"], first[1])
