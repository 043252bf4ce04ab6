"""The held-out records of a shard dataset, grouped by the space they test.

    split = read_held_out("runs/demo/shards/<key>/dataset")
    split.identities["id003"], split.designs["x007"], split.shapes, split.poses

The shards stage marks identities, garment designs and poses held out (index.json `held_out`);
training never sees a record with one of those labels (model.train.shards, split "train"). Here:
- identities: each held-out identity's SDF samples (its body on the mean shape);
- designs: the UDF samples on the mean shape of each design with a held-out record (held out
  itself, or made for a held-out body), as made for the first such body; the evaluator reports
  the designs the model has no code for (a design trained on other bodies is not unseen);
- shapes: the shape correspondences of each held-out identity's bodies, one record per
  (identity, shape) (their shaped surfaces);
- poses: every pose record with a held-out label (pose, identity or design).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core.shards.index import read_index
from core.shards.shard import open_shard
from model.train.data import DataError
from model.train.shards import garment_object


@dataclass
class HeldOutRecord:
    """One record: its sample id, label names (identity, shape, garment, pose; None where not
    applicable) and arrays (numpy, the record's full point sets)."""

    sample_id: str
    labels: dict[str, str | None]
    arrays: dict[str, np.ndarray]


@dataclass
class HeldOutSplit:
    """A dataset's held-out records by space (see the module doc)."""

    root: Path
    held_out: dict[str, list[str]]
    clip: float
    #: design -> the openings of its sewn garment (index params; empty for datasets made before them)
    openings: dict[str, int] = field(default_factory=dict)
    identities: dict[str, HeldOutRecord] = field(default_factory=dict)
    designs: dict[str, HeldOutRecord] = field(default_factory=dict)
    shapes: dict[tuple[str, str | None], HeldOutRecord] = field(default_factory=dict)
    poses: list[HeldOutRecord] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.identities) + len(self.designs) + len(self.shapes) + len(self.poses)


def _records(root: Path, index, kind: str, verify_sha: bool, keep):
    """The records of a kind that `keep(sample id, label names)` accepts, in index order (only
    those have their arrays copied out of the shard)."""
    k = index.kinds.get(kind)
    for entry in (k.shards if k else []):
        shard = open_shard(root, entry, kind, verify_sha=verify_sha)
        for i, sample in enumerate(entry.samples):
            names = {label: index.label_name(label, code) for label, code in shard.labels(i).items()}
            if keep(sample, names):
                yield HeldOutRecord(sample, names, {n: np.array(a) for n, a in shard.record(i).items()})


def read_held_out(root: Path | str, verify_sha: bool = True) -> HeldOutSplit:
    """The held-out records of the dataset at root; DataError naming the file and the fix when
    it has no held-out split."""
    root = Path(root)
    index = read_index(root)
    if not any(index.held_out.values()):
        raise DataError(f"{root / 'index.json'}: this dataset has no held-out split ('held_out' is empty), so "
                        "there is nothing unseen to evaluate on; rebuild the shards with [stages.shards] held_out = "
                        "{ identities = 0.2, designs = 0.2, poses = 0.2 } and train on the result")
    held = {label: set(names) for label, names in index.held_out.items()}
    is_held = lambda label, name: name is not None and name in held.get(label, ())  # noqa: E731
    udf_params = index.kinds["clothing_udf"].params if "clothing_udf" in index.kinds else {}
    split = HeldOutSplit(root=root, held_out={k: list(v) for k, v in index.held_out.items()},
                         clip=float(udf_params.get("clip", 0.1)),
                         openings={str(k): int(v) for k, v in udf_params.get("openings", {}).items()})
    for rec in _records(root, index, "identity_sdf", verify_sha, lambda _, n: is_held("identity", n["identity"])):
        split.identities.setdefault(rec.labels["identity"], rec)
    # a held-out design, or a design's record held out by its identity (a design made only for
    # held-out bodies is never trained either: its code must be fitted like a held-out one's)
    for rec in _records(root, index, "clothing_udf", verify_sha,
                        lambda sid, n: is_held("garment", garment_object(sid)) or is_held("identity", n["identity"])):
        split.designs.setdefault(garment_object(rec.sample_id), rec)
    # the body samples' records (a garment sample's shape pairs hold garment points only)
    for rec in _records(root, index, "shape_pairs", verify_sha,
                        lambda _, n: is_held("identity", n["identity"]) and not n.get("garment")):
        split.shapes.setdefault((rec.labels["identity"], rec.labels["shape"]), rec)  # one body per (identity, shape)
    for rec in _records(root, index, "pose", verify_sha,
                        lambda _, n: any(is_held(label, n.get(label)) for label in ("identity", "garment", "pose"))):
        split.poses.append(rec)
    return split
