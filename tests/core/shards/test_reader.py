"""The streaming reader: with DataLoader workers every record comes exactly once per epoch, the
order is shuffled across shards and seeded per epoch, and rows can be subsampled per record."""
from __future__ import annotations

import numpy as np
import pytest
from torch.utils.data import DataLoader

from core.shards import ShardConfig, ShardDataset, write_dataset

from .test_shards import PARAMS, udf_record


@pytest.fixture(scope="module")
def ds_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("reader") / "ds"
    rng = np.random.default_rng(0)
    write_dataset(root, [("clothing_udf", udf_record(i, rng)) for i in range(23)], ShardConfig(max_records=4), PARAMS)
    return root


def _epoch_ids(ds, epoch, workers):
    ds.set_epoch(epoch)
    loader = DataLoader(ds, batch_size=None, num_workers=workers)
    return [item["sample_id"] for item in loader]


def test_every_record_once_per_epoch_with_two_workers(ds_root):
    ds = ShardDataset(ds_root, "clothing_udf", seed=7, buffer_size=5)
    expected = sorted(f"g{i % 4}__b{i}" for i in range(23))
    orders = []
    for epoch in range(2):
        ids = _epoch_ids(ds, epoch, workers=2)
        assert sorted(ids) == expected  # exactly once each
        orders.append(ids)
    assert orders[0] != orders[1]  # reshuffled per epoch
    assert _epoch_ids(ds, 0, workers=2) == orders[0]  # and reproducible
    assert len(ds) == 23


def test_workers_read_disjoint_shards(ds_root):
    ds = ShardDataset(ds_root, "clothing_udf", seed=1)
    slots = [set(ds.shard_assignment(s, 3)) for s in range(3)]
    assert set().union(*slots) == set(range(6)) and sum(len(s) for s in slots) == 6


def test_shuffle_crosses_shards(ds_root):
    ds = ShardDataset(ds_root, "clothing_udf", seed=3, buffer_size=8)
    ids = _epoch_ids(ds, 0, workers=0)
    unshuffled = [it["sample_id"] for it in ShardDataset(ds_root, "clothing_udf", shuffle=False)]
    assert sorted(ids) == sorted(unshuffled) and ids != unshuffled
    # records of the first shard read do not all come out first (the buffer mixes shards)
    first = set(ids[:4])
    shard_of = {sid: k // 4 for k, sid in enumerate(unshuffled)}
    assert len({shard_of[s] for s in first}) > 1


def test_rank_split(ds_root):
    ids = []
    for rank in range(2):
        ds = ShardDataset(ds_root, "clothing_udf", seed=5, rank=rank, world_size=2)
        ids += [it["sample_id"] for it in ds]
    assert sorted(ids) == sorted(f"g{i % 4}__b{i}" for i in range(23))


def test_points_per_record_batches(ds_root):
    ds = ShardDataset(ds_root, "clothing_udf", points_per_record=16)
    batch = next(iter(DataLoader(ds, batch_size=4, num_workers=0)))
    assert tuple(batch["points"].shape) == (4, 16, 3) and tuple(batch["udf"].shape) == (4, 16)
    assert batch["garment"].shape == (4,) and len(batch["sample_id"]) == 4


def test_unknown_kind(ds_root):
    with pytest.raises(KeyError, match="pose"):
        ShardDataset(ds_root, "pose")
