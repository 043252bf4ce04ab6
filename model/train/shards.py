"""The training data of a shard dataset (core.shards, as the `shards` stage writes it), as a
``TrainingData`` source for the trainer (see model.train.data for the contract).

    data = ShardData("runs/demo/shards/<key>/dataset")
    train(cfg, data, "runs/model")

Record kinds map to training stages: identity_sdf -> identity, clothing_udf -> clothing,
shape_pairs -> shape, skinning -> skinning, pose -> pose. Objects:
- identities: the dataset's identity vocabulary, less the held-out ones in the train split;
- garments: one per garment *design* (the part of a record's sample id before "__", which the
  `garment` label also holds): every body a design is made to measure for contributes its
  canonicalised garment (on the mean shape) to the same clothing code, so the clothing space holds
  designs and the fit of a design on a body is left to the shape space (the paper's
  disentanglement; one code per (design, body) pair would let a code absorb the body).
Pose samples use the mean-shape points as x^c (the model shapes, then poses them), the posed drape
unposed by reverse LBS as x^u, and the posed-space UDF queries with their exact distances as
query_p / query_udf (the posed_udf term). UDF gradients on the garment surface (udf 0) are
zeroed, as the contract asks: there the sign of a UDF gradient is undefined.
Streaming: every stage reads its shards through ``ShardDataset`` (shuffled across shards,
checked when opened), epoch after epoch, so a dataset larger than memory trains too.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Iterator, Mapping

import torch
from torch.utils.data import IterableDataset

from core.shards.index import read_index
from core.shards.reader import ShardDataset

from .data import POINT_GROUPS, DataError

#: Training stage -> the shard record kind it reads.
STAGE_KINDS = {"identity": "identity_sdf", "clothing": "clothing_udf", "shape": "shape_pairs",
               "skinning": "skinning", "pose": "pose"}


def garment_object(sample_id: str) -> str:
    """The garment object of a record: its design (`<design>__<body>/<record>` -> `<design>`)."""
    return sample_id.split("/", 1)[0].split("__", 1)[0]


SPLITS = ("train", "held_out", "all")


#: Epochs reserved per training segment: a segment never reads as many, so segments never share one.
_SEGMENT_EPOCHS = 1 << 20


class _Endless(IterableDataset):
    """Epoch after epoch of a ShardDataset (whose `keep` applies the split), each item converted
    by `convert`."""

    def __init__(self, dataset: ShardDataset, convert: Callable[[dict], dict]) -> None:
        super().__init__()
        self.dataset, self.convert = dataset, convert

    def __iter__(self) -> Iterator[dict]:
        return self.segment_stream(0)

    def segment_stream(self, segment: int) -> Iterator[dict]:
        """The items of training segment `segment` (the steps between two checkpoints): it starts
        at an epoch of its own (a fresh shuffle), so that a run resumed at a checkpoint reads what
        an uninterrupted one does. Segment 0 starts at epoch 0."""
        epoch = segment * _SEGMENT_EPOCHS
        while True:
            self.dataset.set_epoch(epoch)
            got = False
            for item in self.dataset:
                got = True
                yield self.convert(item)
            if not got:
                raise DataError(f"{self.dataset.root}: no {self.dataset.kind.name} records for this rank/worker")
            epoch += 1


class ShardData:
    """A ``TrainingData`` over the shard dataset at root.

    Args:
        root: the dataset folder (with index.json).
        seed: base seed of the readers' shuffles (the stage's seed is added per stage).
        verify_sha: check each shard's sha256 when it is opened.
        rank / world_size: this process's share of the shards in a distributed run.
        split: "train" (default) skips every record with a label the index holds out (a held-out
            identity, garment design or pose; see the shards stage's `held_out`), "held_out"
            serves only those, "all" everything. The code tables (identities, garments) hold
            the split's objects.
    """

    def __init__(self, root: Path | str, *, seed: int = 0, verify_sha: bool = True, rank: int = 0,
                 world_size: int = 1, split: str = "train") -> None:
        if split not in SPLITS:
            raise DataError(f"split must be one of {SPLITS}, got {split!r}")
        self.root = Path(root)
        self.index = read_index(self.root)  # raises DatasetIndexError naming the file and problem
        if split == "held_out" and not self.index.held_out:
            raise DataError(f"{self.root}: this dataset has no held-out split (index.json 'held_out'); build it "
                            "with [stages.shards] held_out = {{ identities = 0.2, designs = 0.2, poses = 0.2 }}")
        self.seed, self.verify_sha, self.rank, self.world_size = seed, verify_sha, rank, world_size
        self.split = split
        self._held = {label: set(names) for label, names in self.index.held_out.items()}
        identities, designs = set(), set()
        for kind, k in self.index.kinds.items():  # the split's objects, from the index's record labels
            for sh in k.shards:
                for i, sample in enumerate(sh.samples):
                    names = {label: self.index.label_name(label, int(codes[i])) for label, codes in sh.labels.items()}
                    if self._in_split(names):
                        identities.add(names.get("identity"))
                        if kind == "clothing_udf":
                            designs.add(garment_object(sample))
        self.identities = [n for n in self.index.vocabulary["identity"] if n in identities]
        self._identity_index = {n: k for k, n in enumerate(self.identities)}
        self.garments = sorted(designs)
        self._garment_index = {g: k for k, g in enumerate(self.garments)}

    def _in_split(self, names: Mapping[str, str | None]) -> bool:
        """Whether a record with these label names belongs to this split."""
        held = any(n is not None and n in self._held.get(label, ()) for label, n in names.items())
        return self.split == "all" or held == (self.split == "held_out")

    def _keep(self, item: Mapping[str, Any]) -> bool:
        names = {label: self.index.label_name(label, int(item[label])) for label in ("identity", "garment", "pose")
                 if label in item}
        return self._in_split(names)

    def stage(self, name: str, points: Mapping[str, int] | None = None) -> IterableDataset | None:
        if name not in STAGE_KINDS:
            raise DataError(f"unknown stage {name!r}; stages: {', '.join(STAGE_KINDS)}")
        kind = STAGE_KINDS[name]
        if kind not in self.index.kinds:
            return None
        first = next(iter(POINT_GROUPS[name]))
        n = int((points or {}).get(first, 4096))
        queries = int((points or {}).get("query_p", 1024)) if name == "pose" else 1
        ds = ShardDataset(self.root, kind, seed=self.seed + list(STAGE_KINDS).index(name), points_per_record=n,
                          queries_per_record=queries, verify_sha=self.verify_sha, rank=self.rank,
                          world_size=self.world_size, keep=self._keep)  # the split, before any gather
        return _Endless(ds, getattr(self, f"_{name}"))

    def records_of(self, name: str, max_bytes: float | None = None) -> list[dict] | None:
        """The stage's whole records of this split (every point), in shard order, or None when
        the dataset has none or its shards of that kind exceed `max_bytes` (checked on the index,
        before anything is read). Every rank gets them all (draws on the device differ by seed)."""
        if name not in STAGE_KINDS:
            raise DataError(f"unknown stage {name!r}; stages: {', '.join(STAGE_KINDS)}")
        kind = STAGE_KINDS[name]
        if kind not in self.index.kinds or (
                max_bytes is not None and sum(sh.bytes for sh in self.index.kinds[kind].shards) > max_bytes):
            return None
        ds = ShardDataset(self.root, kind, shuffle=False, verify_sha=self.verify_sha, keep=self._keep)
        convert = getattr(self, f"_{name}")
        return [convert(item) for item in ds] or None

    # One converter per stage: shard item (tensors + label codes + sample_id) -> contract sample.
    def _code(self, item: Mapping[str, Any], label: str) -> torch.Tensor:
        """The identity code index of a record (its position in `identities`)."""
        code = int(item[label])
        if code < 0:
            raise DataError(f"{self.root}: record {item['sample_id']} has no {label} label")
        return torch.tensor(self._identity_index[self.index.label_name(label, code)], dtype=torch.int64)

    def _garment(self, item: Mapping[str, Any]) -> torch.Tensor:
        name = garment_object(item["sample_id"])
        if name not in self._garment_index:
            raise DataError(f"{self.root}: record {item['sample_id']} belongs to garment design {name!r}, which has "
                            "no clothing_udf record (its code would never be trained)")
        return torch.tensor(self._garment_index[name], dtype=torch.int64)

    def _identity(self, item):
        return {"object": self._code(item, "identity"), "points": item["points"], "sdf": item["sdf"],
                "normals": item["gradient"]}

    def _clothing(self, item):
        on_surface = (item["udf"] == 0)[:, None]
        return {"object": self._garment(item), "identity": self._code(item, "identity"), "points": item["points"],
                "udf": item["udf"], "grad": torch.where(on_surface, 0.0, item["gradient"])}

    def _shape(self, item):
        return {"points_mean": item["mean"], "points_shaped": item["shaped"], "beta_s": item["beta_s"]}

    def _skinning(self, item):
        return {"points": item["points"], "weights": item["weights"]}

    def _pose(self, item):
        return {"identity": self._code(item, "identity"), "garment": self._garment(item), "beta_s": item["beta_s"],
                "theta": item["theta"], "rest_joints": item["rest_joints"], "x_c": item["mean"],
                "x_p": item["posed"], "garment_mask": item["part"] == 1, "x_u": item["unposed"],
                "query_p": item["query"], "query_udf": item["query_udf"]}
