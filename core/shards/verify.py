"""`verify_dataset`: check a dataset folder end to end and report every problem by shard.

Checks: the index (readable, known schema version, known kinds, parameters present); per shard:
file present, size and sha256 as indexed, header and layout as the schema says (fields, dtypes,
shapes, offsets, labels, sample ids), values by their rules (no NaN/Inf; unit gradients; UDF in
[0, clip]; weights a partition of unity; part codes), label codes within the vocabularies.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from . import schema
from .fileformat import ShardFileError
from .index import DatasetIndexError, read_index
from .shard import open_shard


@dataclass
class Problem:
    """shard: the shard file (relative to the dataset), or "index.json"; what: the problem."""

    shard: str
    what: str

    def __str__(self) -> str:
        return f"{self.shard}: {self.what}"


@dataclass
class VerifyReport:
    """ok: no problems; shards / records: how many were checked; problems: each one found."""

    root: str
    shards: int = 0
    records: int = 0
    problems: list[Problem] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def bad_shards(self) -> list[str]:
        return sorted({p.shard for p in self.problems})

    def to_dict(self) -> dict:
        return {"root": self.root, "ok": self.ok, "shards": self.shards, "records": self.records,
                "problems": [str(p) for p in self.problems]}

    def summary(self) -> str:
        head = f"{self.root}: {self.shards} shards, {self.records} records: "
        return head + ("OK" if self.ok else f"{len(self.problems)} problems\n  " +
                       "\n  ".join(str(p) for p in self.problems))


def _value_problems(shard, params: dict, vocab: dict) -> list[str]:
    out = []
    for f in shard.kind.fields:
        for msg in schema.rule_violations(f, shard.arrays[f.name], params):
            out.append(f"{f.name}: {msg}")
    for k in schema.LABELS:
        lab = shard.arrays[f"_labels/{k}"]
        if len(lab) and (lab.min() < -1 or lab.max() >= len(vocab.get(k, []))):
            out.append(f"label {k!r} codes outside the vocabulary")
    return out


def verify_dataset(root: Path | str, check_values: bool = True) -> VerifyReport:
    """Verify the dataset at root; see the module doc. Never raises for a bad dataset: every
    problem is in the report (`report.ok`, `report.problems`, `report.summary()`)."""
    root = Path(root)
    report = VerifyReport(root=str(root))
    try:
        index = read_index(root)
    except DatasetIndexError as exc:
        report.problems.append(Problem("index.json", str(exc)))
        return report
    for kind_name, kind_index in index.kinds.items():
        if kind_name not in schema.KINDS:
            report.problems.append(Problem("index.json", f"unknown record kind {kind_name!r}"))
            continue
        missing = [p for p in schema.KINDS[kind_name].params if p not in kind_index.params]
        if missing:
            report.problems.append(Problem("index.json", f"kind {kind_name!r} lacks parameters {missing}"))
        for entry in kind_index.shards:
            report.shards += 1
            try:
                shard = open_shard(root, entry, kind_name, verify_sha=True)
            except ShardFileError as exc:
                report.problems.append(Problem(entry.file, str(exc).replace(f"{root / entry.file}: ", "")))
                continue
            report.records += shard.records
            if check_values:
                report.problems += [Problem(entry.file, m) for m in
                                    _value_problems(shard, kind_index.params, index.vocabulary)]
    return report
