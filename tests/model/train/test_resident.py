"""Records held on the device (model.train.resident): draws are rows of their records, uniform,
a function of the seed; the trainer holds them when asked and within its limit, and a run resumed
from a checkpoint draws what an uninterrupted one does."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch

from model.train.data import DataError
from model.train.resident import ResidentRecords
from model.train.small import small_train_config
from model.train.trainer import train


def _identity_records(counts=(100, 250, 7), seed=0) -> list[dict]:
    rng = np.random.default_rng(seed)
    out = []
    for k, n in enumerate(counts):
        g = rng.normal(size=(n, 3))
        out.append({"object": np.int64(k), "points": rng.normal(size=(n, 3)).astype(np.float32),
                    "sdf": rng.normal(size=n).astype(np.float32),
                    "normals": (g / np.linalg.norm(g, axis=1, keepdims=True)).astype(np.float32)})
    return out


CUDA = pytest.param("cuda", marks=[pytest.mark.gpu, pytest.mark.skipif(not torch.cuda.is_available(),
                                                                         reason="needs CUDA")])


@pytest.mark.parametrize("device", ["cpu", CUDA])
def test_every_drawn_point_is_a_row_of_its_own_record(device):
    records = _identity_records()
    held = ResidentRecords.build("identity", records, device)
    assert held.records == 3 and held.grouped["points"].shape == (3, 250, 3)
    batch = held.draw(torch.Generator(device=device).manual_seed(0), 16, {"points": 64})
    assert batch["points"].device.type == device
    batch = {k: v.cpu() for k, v in batch.items()}
    assert batch["points"].shape == (16, 64, 3) and batch["sdf"].shape == (16, 64) and batch["object"].shape == (16,)
    for b in range(16):
        rec = records[int(batch["object"][b])]
        # each drawn point is one row of its record (not padding), and sdf/normal are that row's
        match = (batch["points"][b, :, None, :] == torch.as_tensor(rec["points"])[None]).all(-1)  # (64, n)
        assert (match.sum(1) == 1).all()
        row = match.float().argmax(1)
        assert torch.equal(batch["sdf"][b], torch.as_tensor(rec["sdf"])[row])
        assert torch.equal(batch["normals"][b], torch.as_tensor(rec["normals"])[row])


def test_records_and_points_are_drawn_uniformly():
    held = ResidentRecords.build("identity", _identity_records((10, 40)), "cpu")
    batch = held.draw(torch.Generator().manual_seed(1), 4000, {"points": 50})
    per_record = torch.bincount(batch["object"], minlength=2).double()
    assert ((per_record - 2000).abs() < 4 * (4000 * 0.25) ** 0.5).all()  # binomial, 4 sigma
    small = batch["points"][batch["object"] == 0].reshape(-1, 3)  # ~100k draws of 10 points
    rec = torch.as_tensor(_identity_records((10, 40))[0]["points"])
    hits = (small[:, None, :] == rec[None]).all(-1).sum(0).double()  # (10,)
    n = len(small)
    assert hits.sum() == n and ((hits - n / 10).abs() < 4 * (n * 0.1 * 0.9) ** 0.5).all()


def test_the_same_seed_gives_the_same_batches():
    held = ResidentRecords.build("identity", _identity_records(), "cpu")
    a, b, c = (next(held.batches(8, {"points": 32}, seed)) for seed in (5, 5, 6))
    assert all(torch.equal(a[k], b[k]) for k in a) and not torch.equal(a["points"], c["points"])


def test_pose_groups_keep_their_own_counts_and_per_record_keys_travel_along():
    rng = np.random.default_rng(2)
    records = []
    for k, (n, m) in enumerate([(30, 12), (45, 20)]):
        records.append({"identity": np.int64(k), "garment": np.int64(0), "beta_s": np.full(6, k, np.float32),
                        "theta": rng.normal(size=(20, 3)).astype(np.float32),
                        "rest_joints": rng.normal(size=(20, 3)).astype(np.float32),
                        "x_c": rng.normal(size=(n, 3)).astype(np.float32), "x_p": rng.normal(size=(n, 3)).astype(np.float32),
                        "garment_mask": rng.random(n) < 0.5, "x_u": rng.normal(size=(n, 3)).astype(np.float32),
                        "query_p": rng.normal(size=(m, 3)).astype(np.float32),
                        "query_udf": rng.random(m).astype(np.float32)})
    held = ResidentRecords.build("pose", records, "cpu")
    batch = held.draw(torch.Generator().manual_seed(3), 6, {"x_c": 16, "query_p": 5})
    assert batch["x_c"].shape == (6, 16, 3) and batch["garment_mask"].dtype == torch.bool
    assert batch["query_p"].shape == (6, 5, 3) and batch["query_udf"].shape == (6, 5)
    for b in range(6):
        k = int(batch["identity"][b])
        assert (batch["beta_s"][b] == k).all() and torch.equal(batch["theta"][b], torch.as_tensor(records[k]["theta"]))
        rows = (batch["query_p"][b, :, None] == torch.as_tensor(records[k]["query_p"])[None]).all(-1).float().argmax(1)
        assert torch.equal(batch["query_udf"][b], torch.as_tensor(records[k]["query_udf"])[rows])


def test_records_that_cannot_be_held_say_why():
    good = _identity_records((5, 6))
    with pytest.raises(DataError, match="no records"):
        ResidentRecords.build("identity", [], "cpu")
    with pytest.raises(DataError, match="record 1 has keys"):
        ResidentRecords.build("identity", [good[0], {k: v for k, v in good[1].items() if k != "normals"}], "cpu")
    empty = dict(good[1], points=np.zeros((0, 3), np.float32), sdf=np.zeros(0, np.float32),
                 normals=np.zeros((0, 3), np.float32))
    with pytest.raises(DataError, match="record 1 has no 'points' points"):
        ResidentRecords.build("identity", [good[0], empty], "cpu")


def _cfg(steps: int, every: int, **kw):
    cfg = small_train_config()
    return dataclasses.replace(cfg, stages=("skinning",), checkpoint_every=every,
                               skinning=dataclasses.replace(cfg.skinning, steps=steps), **kw)


def test_the_trainer_holds_records_when_asked_and_within_its_limit(demo, tmp_path):
    data = demo[0]
    n = len(data.records["skinning"])
    held = train(_cfg(3, 100, resident="on"), data, tmp_path / "on", progress=False)
    assert held.stages["skinning"]["resident_records"] == n
    for name, kw in (("auto", {}), ("off", {"resident": "off"}), ("big", {"resident": "on", "resident_max_gib": 1e-6})):
        res = train(_cfg(3, 100, **kw), data, tmp_path / name, progress=False)
        assert res.stages["skinning"]["resident_records"] == 0, name  # the CPU streams by default
    with pytest.raises(ValueError, match="resident = 'yes'"):
        _cfg(3, 100, resident="yes")


def test_a_resumed_resident_run_draws_what_an_uninterrupted_one_does(demo, tmp_path):
    cfg = _cfg(10, 4, resident="on")
    whole = train(cfg, demo[0], tmp_path / "whole", progress=False)
    out = tmp_path / "resumed"
    train(cfg, demo[0], out, progress=False)
    mid = out / "checkpoints" / "skinning-0000008"  # interrupted after step 7: back to that checkpoint
    (out / "checkpoints" / "latest.json").write_text(json.dumps({"name": mid.name}))
    again = train(cfg, demo[0], out, progress=False)
    assert again.history["skinning"][-1][0] == 9
    for a, b in zip(whole.model.skinning.parameters(), again.model.skinning.parameters()):
        assert torch.equal(a, b)
