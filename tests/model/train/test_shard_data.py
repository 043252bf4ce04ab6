"""ShardData: a shard dataset as the trainer's TrainingData (model.train.data contract)."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from core.shards import Record, ShardConfig, write_dataset
from model.train.data import DataError, check_sample
from model.train.shards import ShardData
from tests.core.shards.test_shards import PARAMS, pose_record, skin_record


def _identity_record(i: int, rng) -> Record:
    g = rng.normal(size=(40, 3))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    arrays = {"points": rng.normal(size=(40, 3)).astype(np.float32), "sdf": rng.normal(size=40).astype(np.float32),
              "gradient": g.astype(np.float32), "group": np.zeros(40, np.uint8)}
    return Record(arrays=arrays, sample_id=f"b{i}/identity_sdf", labels={"identity": f"id{i}"})


def _udf_record(name: str, identity: str, rng) -> Record:
    g = rng.normal(size=(50, 3))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    udf = rng.uniform(0, 0.1, 50).astype(np.float32)
    udf[:10] = 0  # surface points
    arrays = {"points": rng.normal(size=(50, 3)).astype(np.float32), "udf": udf, "gradient": g.astype(np.float32),
              "group": (udf > 0).astype(np.uint8)}
    return Record(arrays=arrays, sample_id=f"{name}/clothing_udf", labels={"garment": name.split("__")[0],
                                                                          "identity": identity})


@pytest.fixture(scope="module")
def shard_root(tmp_path_factory):
    rng = np.random.default_rng(0)
    root = tmp_path_factory.mktemp("ds") / "dataset"
    items = [("identity_sdf", _identity_record(i, rng)) for i in range(2)]
    items += [("clothing_udf", _udf_record(n, f"id{k}", rng)) for k, n in enumerate(["x000__b0", "x000__b1"])]
    for i in range(2):
        skin = skin_record(i, rng)
        skin.labels = {"identity": f"id{i}"}
        items.append(("skinning", skin))
    pose = pose_record(0, rng)
    pose.sample_id, pose.labels = "x000__b1/pose_walk", {"identity": "id1", "garment": "x000", "pose": "walk"}
    items.append(("pose", pose))
    write_dataset(root, items, ShardConfig(max_records=1), PARAMS)
    return root


def test_objects_are_identities_and_garment_samples(shard_root):
    data = ShardData(shard_root)
    assert data.identities == ["id0", "id1"]  # the identity vocabulary: code index = label code
    assert data.garments == ["x000"]  # one object per design, whatever bodies it was made for
    assert data.stage("shape") is None  # no shape_pairs records


@pytest.mark.parametrize("stage", ["identity", "clothing", "skinning", "pose"])
def test_samples_follow_the_contract(shard_root, stage):
    it = iter(ShardData(shard_root).stage(stage, {"points": 16, "x_c": 16}))
    for _ in range(5):  # several epochs of these one-record-per-shard kinds
        check_sample(stage, next(it))


def test_fields_are_mapped(shard_root):
    data = ShardData(shard_root)
    pose = next(iter(data.stage("pose", {"x_c": 25})))
    assert int(pose["garment"]) == 0 and int(pose["identity"]) == 1
    assert pose["garment_mask"].dtype == torch.bool
    clothing = next(iter(data.stage("clothing", {"points": 50})))
    on = clothing["udf"] == 0
    assert on.any() and (clothing["grad"][on] == 0).all()  # the contract: no gradient on the surface
    assert torch.allclose(clothing["grad"][~on].norm(dim=-1), torch.ones(int((~on).sum())), atol=1e-3)


def test_a_pose_of_a_garment_without_udf_is_refused(tmp_path):
    rng = np.random.default_rng(1)
    pose = pose_record(0, rng)
    pose.sample_id, pose.labels = "x009__b0/pose_walk", {"identity": "id0", "garment": "x009", "pose": "walk"}
    write_dataset(tmp_path / "d", [("pose", pose), ("clothing_udf", _udf_record("x000__b0", "id0", rng))],
                  ShardConfig(), PARAMS)
    with pytest.raises(DataError, match="x009__b0"):
        next(iter(ShardData(tmp_path / "d").stage("pose", {"x_c": 8})))


def test_nabc_model_train_reads_a_shard_dataset(shard_root, tmp_path):
    from typer.testing import CliRunner

    from model.train.checkpoint import load_model
    from pipeline.model_cli import app

    res = CliRunner().invoke(app, ["train", str(shard_root), str(tmp_path / "m"), "--budget", "4", "--no-progress",
                                   "--stage", "identity", "--stage", "skinning"])
    assert res.exit_code == 0, res.output
    model = load_model(tmp_path / "m")
    assert model.identity_codes.names == ["id0", "id1"] and model.garment_codes.names == ["x000"]


def test_a_held_out_split_keeps_its_records_out_of_training(tmp_path):
    from core.shards.writer import DatasetWriter

    rng = np.random.default_rng(1)
    with DatasetWriter(tmp_path / "d", ShardConfig(max_records=1), PARAMS) as w:
        for i in range(3):
            w.add("identity_sdf", _identity_record(i, rng))
        for k, name in enumerate(["x000__b0", "x001__b1", "x000__b2"]):
            w.add("clothing_udf", _udf_record(name, f"id{k}", rng))
        w.index.held_out = {"identity": ["id2"], "garment": ["x001"]}
    train = ShardData(tmp_path / "d")
    assert train.identities == ["id0", "id1"] and train.garments == ["x000"]
    seen = {int(next(it)["object"]) for it in [iter(train.stage("identity", {"points": 8}))] for _ in range(12)}
    assert seen == {0, 1}  # id2's SDF is never served
    clothing = iter(train.stage("clothing", {"points": 8}))
    assert {int(next(clothing)["identity"]) for _ in range(6)} == {0}  # only x000 on b0 (id0)
    whole = train.records_of("identity")  # what the trainer would hold on the device: this split's only
    assert sorted(int(r["object"]) for r in whole) == [0, 1] and all(len(r["points"]) == 40 for r in whole)
    held = ShardData(tmp_path / "d", split="held_out")
    assert held.identities == ["id1", "id2"] and held.garments == ["x000", "x001"]
    everything = ShardData(tmp_path / "d", split="all")
    assert everything.identities == ["id0", "id1", "id2"] and everything.garments == ["x000", "x001"]


def test_a_dataset_without_a_split_says_so(shard_root):
    with pytest.raises(DataError, match="no held-out split"):
        ShardData(shard_root, split="held_out")
    with pytest.raises(DataError, match="split must be one of"):
        ShardData(shard_root, split="test")


def test_whole_records_for_the_device_follow_the_contract_and_the_size_limit(shard_root):
    data = ShardData(shard_root)
    for stage in ("identity", "clothing", "skinning", "pose"):
        records = data.records_of(stage)
        assert records, stage
        for r in records:
            check_sample(stage, r)
    identity = data.records_of("identity")
    assert [int(r["object"]) for r in identity] == [0, 1] and len(identity[0]["points"]) == 40  # every point
    assert data.records_of("shape") is None  # no shape_pairs in this dataset
    assert data.records_of("identity", max_bytes=100) is None  # its shards are larger: stream instead
    with pytest.raises(DataError, match="unknown stage"):
        data.records_of("hair")
