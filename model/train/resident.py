"""Training batches drawn where the step runs, from a stage's records held there.

    held = ResidentRecords.build("identity", records, device)      # once per stage
    stream = held.batches(8, {"points": 16384}, seed)              # endless {key: (8, ...) tensors}

The streaming path (`trainer.host_batches`) reads, draws and collates every batch on the host:
13-17 ms for 8 x 16,384 identity points from the demo's shards on this project's 2-core CPU (20 ms
on the GPU machine's host), against a compiled identity step of 8.3 ms on an H200, so the GPU
waits on the host. Here a stage's whole-object records (every point) are put on the device once,
each point group padded to its largest record; a batch is then two random draws and one gather
per key on the device (2.8 ms for the same batch on that CPU: `benchmarks/train.py --dataset`).

Draws: B records uniformly at random (as `data.RecordSampler` does), then per point group n points
of each with replacement, index floor(u * count) of the record's own count (the streaming path
draws a subset without replacement where a record has enough points; at 16k of some 10^5 points
the two differ in about 8% repeated points per batch). The generator is torch's, on the device,
seeded per call, so the batches are a function of the seed on one device type (CUDA's and the
CPU's generators differ).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator, Mapping, Sequence

import numpy as np
import torch

from model.train.data import POINT_GROUPS, SCHEMA, DataError, check_sample


@dataclass
class ResidentRecords:
    """A stage's records on one device.

    per_record: key -> (R, ...) tensor of the keys outside the point groups (codes, betas, poses);
    grouped: key -> (R, P_g, ...) tensor, padded per group to its largest record's count P_g;
    counts: group -> (R,) int64 points of each record; groups: group -> its keys present here.
    """

    stage: str
    per_record: dict[str, torch.Tensor]
    grouped: dict[str, torch.Tensor]
    counts: dict[str, torch.Tensor]
    groups: dict[str, tuple[str, ...]]

    @classmethod
    def build(cls, stage: str, records: Sequence[Mapping[str, object]], device: torch.device | str
              ) -> ResidentRecords:
        """Stack whole-object records (the data contract's keys, any point count per record)
        onto `device`. Raises DataError for no records, differing keys or an empty point group."""
        if not records:
            raise DataError(f"{stage}: no records to hold on the device")
        keys = set(records[0]) & set(SCHEMA[stage])  # the contract's keys (extras go unused anyway)
        for k, r in enumerate(records):
            if set(r) & set(SCHEMA[stage]) != keys:
                raise DataError(f"{stage}: record {k} has keys {sorted(r)}, record 0 {sorted(records[0])}")
            check_sample(stage, r)
        groups = {g: tuple(k for k in ks if k in keys) for g, ks in POINT_GROUPS[stage].items()}
        groups = {g: ks for g, ks in groups.items() if ks}
        in_group = {k for ks in groups.values() for k in ks}
        arrays = [{k: np.asarray(r[k]) for k in keys} for r in records]
        per_record = {k: torch.as_tensor(np.stack([a[k] for a in arrays])).to(device)
                      for k in sorted(keys - in_group)}
        grouped, counts = {}, {}
        for g, ks in groups.items():
            n = np.array([len(a[ks[0]]) for a in arrays], np.int64)
            if (n == 0).any():
                raise DataError(f"{stage}: record {int(np.argmin(n))} has no {g!r} points")
            counts[g] = torch.as_tensor(n).to(device)
            for k in ks:
                first = arrays[0][k]
                padded = np.zeros((len(arrays), int(n.max()), *first.shape[1:]), first.dtype)
                for r, a in enumerate(arrays):
                    padded[r, :len(a[k])] = a[k]
                grouped[k] = torch.as_tensor(padded).to(device)
        return cls(stage, per_record, grouped, counts, groups)

    @property
    def records(self) -> int:
        return len(next(iter(self.counts.values())))

    def nbytes(self) -> int:
        """Device bytes held."""
        return sum(t.numel() * t.element_size() for t in (*self.per_record.values(), *self.grouped.values()))

    def draw(self, gen: torch.Generator, b: int, points: Mapping[str, int]) -> dict[str, torch.Tensor]:
        """One batch: b records, `points[group]` points of each (groups not named: 1024)."""
        device = next(iter(self.counts.values())).device
        rows = torch.randint(self.records, (b,), generator=gen, device=device)
        batch = {k: v[rows] for k, v in self.per_record.items()}
        for g, ks in self.groups.items():
            n = int(points.get(g, 1024))
            count = self.counts[g][rows, None]  # (b, 1)
            # floor(u * count) < count for u in [0, 1); the minimum guards float rounding at u ~ 1
            pick = torch.minimum((torch.rand((b, n), generator=gen, device=device) * count).long(), count - 1)
            # one index_select on the flattened (R * P_g) rows: 2.4x faster than 2-D advanced
            # indexing on the CPU, the same values
            flat = (rows[:, None] * self.grouped[ks[0]].shape[1] + pick).view(-1)
            for k in ks:
                table = self.grouped[k]
                batch[k] = table.view(-1, *table.shape[2:]).index_select(0, flat).view(b, n, *table.shape[2:])
        return batch

    def batches(self, b: int, points: Mapping[str, int], seed: int) -> Iterator[dict[str, torch.Tensor]]:
        """Endless batches from a generator of its own, seeded with `seed`."""
        gen = torch.Generator(device=next(iter(self.counts.values())).device).manual_seed(seed)
        while True:
            yield self.draw(gen, b, points)

