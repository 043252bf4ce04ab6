"""`ShardDataset`: a streaming torch IterableDataset over one record kind of a dataset.

Shuffling is two-level, seeded by (seed, epoch): the shard order is permuted, then the records
pass through a shuffle buffer (records of a shard permuted, then mixed with those of earlier
shards). With DataLoader workers (and optionally several ranks) the permuted shard list is dealt
round-robin to the (rank, worker) slots, so slots read disjoint shards and each record comes
exactly once per epoch. Call `set_epoch(e)` before each epoch (with persistent_workers=False,
the default, the workers get the dataset anew each epoch).

Every shard is checked when opened (size, sha256, header, layout; see shard.open_shard): a
corrupt or truncated shard raises `ShardFileError` naming the file instead of yielding data.

Items: {field: torch tensor (a copy), "identity"/"shape"/"garment"/"pose": int label codes,
"sample_id": str}; with points_per_record / queries_per_record, that many rows of the group are
drawn per record (without replacement when there are enough), so items batch with the default
collate.
"""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import IterableDataset, get_worker_info

from . import schema
from .index import read_index
from .shard import Shard, open_shard


class ShardDataset(IterableDataset):
    """Records of one kind from the dataset at root.

    Args:
        root: dataset folder (with index.json); kind: a schema.KINDS name.
        seed: base seed of the shuffles; shuffle: off = index order, no buffer.
        buffer_size: records held by the shuffle buffer.
        points_per_record / queries_per_record: rows drawn per record from the "points" /
            "queries" group (None: all rows).
        verify_sha: check each shard's sha256 when opening it (size and header are always checked).
        rank / world_size: this process's place in a distributed run.
        keep: a predicate on a record's label codes ({"identity": int, ...}); records it refuses
            are skipped before their arrays are read (a held-out split costs no gathers).
    """

    def __init__(self, root: Path | str, kind: str, *, seed: int = 0, shuffle: bool = True, buffer_size: int = 64,
                 points_per_record: int | None = None, queries_per_record: int | None = None,
                 verify_sha: bool = True, rank: int = 0, world_size: int = 1,
                 keep: Callable[[dict], bool] | None = None) -> None:
        super().__init__()
        self.keep = keep
        self.root = Path(root)
        self.kind = schema.kind(kind)
        index = read_index(self.root)
        if kind not in index.kinds:
            raise KeyError(f"{self.root}: no records of kind {kind!r} (has {', '.join(index.kinds) or 'none'})")
        self.entries = index.kinds[kind].shards
        self.vocabulary = index.vocabulary
        self.seed, self.shuffle, self.buffer_size = int(seed), bool(shuffle), max(1, int(buffer_size))
        self.rows = {"points": points_per_record, "queries": queries_per_record}
        self.verify_sha = verify_sha
        if not 0 <= rank < world_size:
            raise ValueError(f"need 0 <= rank < world_size, got {rank}, {world_size}")
        self.rank, self.world_size = int(rank), int(world_size)
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return sum(e.records for e in self.entries)

    def shard_assignment(self, slot: int, slots: int) -> list[int]:
        """Indices of the shards slot `slot` of `slots` reads this epoch."""
        order = np.arange(len(self.entries))
        if self.shuffle:
            order = np.random.default_rng([self.seed, self.epoch]).permutation(len(self.entries))
        return order[slot::slots].tolist()

    def _item(self, shard: Shard, i: int, rng: np.random.Generator) -> dict:
        arrays = shard.record(i)
        pick = {}
        for group, n in self.rows.items():
            if n is None or group not in self.kind.groups:
                continue
            total = len(arrays[next(f.name for f in self.kind.fields if f.group == group)])
            pick[group] = rng.choice(total, size=n, replace=total < n) if total else np.zeros(0, np.int64)
        item: dict = {}
        for f in self.kind.fields:
            # np.take makes the copy (writable); it gathers rows ~4x faster than a[pick]
            a = np.array(arrays[f.name]) if f.group not in pick else np.take(arrays[f.name], pick[f.group], axis=0)
            item[f.name] = torch.from_numpy(a)
        item.update(shard.labels(i))
        item["sample_id"] = shard.entry.samples[i]
        return item

    def __iter__(self):
        info = get_worker_info()
        worker, workers = (info.id, info.num_workers) if info is not None else (0, 1)
        slot, slots = self.rank * workers + worker, self.world_size * workers
        rng = np.random.default_rng([self.seed, self.epoch, slot, 1])
        buffer: list = []
        for s in self.shard_assignment(slot, slots):
            shard = open_shard(self.root, self.entries[s], self.kind.name, verify_sha=self.verify_sha)
            order = rng.permutation(shard.records) if self.shuffle else range(shard.records)
            for i in order:
                if self.keep is not None and not self.keep(shard.labels(int(i))):
                    continue
                item = self._item(shard, int(i), rng)
                if not self.shuffle:
                    yield item
                elif len(buffer) < self.buffer_size:
                    buffer.append(item)
                else:
                    j = int(rng.integers(len(buffer)))
                    buffer[j], item = item, buffer[j]
                    yield item
        order = rng.permutation(len(buffer)) if buffer else []
        for j in order:
            yield buffer[j]
