"""Writing a dataset: records of each kind packed into shards of a configurable size, the index
written last (a dataset without `index.json` is incomplete).

    with DatasetWriter(root, ShardConfig(), params={"clothing_udf": {"clip": 0.1}}) as w:
        w.add("identity_sdf", Record(arrays=identity_sdf_samples(...), sample_id="b003",
                                     labels={"identity": "b003"}))
    # or: write_dataset(root, [(kind, record), ...], cfg, params)

A shard holds records of one kind: every field concatenated over its records along the group
axis, `_offsets/<group>` (R + 1,) int64 where each record starts, `_labels/<label>` (R,) int32.
Records are validated against the schema (names, dtypes, shapes, value rules) before they are
accepted, so a bad sample fails where it is made, naming its id and field.
"""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

import numpy as np

from core.config import doc_field
from core.failpoints import failpoint
from core.files import write_bytes_atomic

from . import schema
from .fileformat import encode
from .index import INDEX_NAME, DatasetIndex, KindIndex, ShardEntry, write_index


@dataclasses.dataclass(frozen=True, kw_only=True)
class ShardConfig:
    """Shard sizes: a shard is closed when either limit is reached."""

    max_records: int = doc_field("records per shard at most", 256)
    max_bytes: int = doc_field("bytes per shard at most (a single larger record gets a shard of its own)",
                               256 * 1024 * 1024)

    def __post_init__(self) -> None:
        if self.max_records < 1 or self.max_bytes < 1:
            raise ValueError("max_records and max_bytes must be >= 1")


@dataclass
class Record:
    """One sample of one kind: arrays by field name (see schema.KINDS), its DAG sample id, and
    its labels: label name (schema.LABELS) -> DAG id string, or None when not applicable."""

    arrays: dict[str, np.ndarray]
    sample_id: str
    labels: dict[str, str | None] = field(default_factory=dict)


def _nbytes(arrays: dict[str, np.ndarray]) -> int:
    return int(sum(np.asarray(a).nbytes for a in arrays.values()))


class DatasetWriter:
    """Streams records into shards under `root` (created; must not hold a dataset yet).

    Args:
        root: the dataset folder.
        cfg: shard sizes.
        params: per kind the parameters its rules need (schema.RecordKind.params, e.g. clip).
    """

    def __init__(self, root: Path | str, cfg: ShardConfig = ShardConfig(),
                 params: dict[str, dict] | None = None) -> None:
        self.root = Path(root)
        if (self.root / INDEX_NAME).exists():
            raise FileExistsError(f"{self.root} already holds a dataset ({INDEX_NAME}); use a new folder")
        self.root.mkdir(parents=True, exist_ok=True)
        self.cfg = cfg
        self.params = {k: dict(v) for k, v in (params or {}).items()}
        self.index = DatasetIndex()
        self._codes: dict[str, dict[str, int]] = {k: {} for k in schema.LABELS}
        self._pending: dict[str, list[tuple[Record, dict[str, int]]]] = {}
        self._pending_bytes: dict[str, int] = {}

    def _code(self, label: str, value: str | None) -> int:
        if value is None:
            return -1
        table = self._codes[label]
        if value not in table:
            table[value] = len(table)
            self.index.vocabulary[label].append(str(value))
        return table[value]

    def add(self, kind: str, record: Record) -> None:
        """Validate and buffer one record; writes a shard when the buffer is full."""
        rk = schema.kind(kind)
        params = self.params.setdefault(kind, {})
        missing = [p for p in rk.params if p not in params]
        if missing:
            raise schema.SchemaError(f"kind {kind!r} needs parameters {missing} (DatasetWriter params)")
        unknown = [k for k in record.labels if k not in schema.LABELS]
        if unknown:
            raise schema.SchemaError(f"sample {record.sample_id}: unknown labels {unknown}; known {schema.LABELS}")
        try:
            counts = schema.group_counts(rk, record.arrays)
        except schema.SchemaError as exc:
            raise schema.SchemaError(f"sample {record.sample_id}: {exc}") from None
        for f in rk.fields:
            bad = schema.rule_violations(f, np.asarray(record.arrays[f.name]), params)
            if bad:
                raise schema.SchemaError(f"sample {record.sample_id}: {kind}.{f.name}: {'; '.join(bad)}")
        buf = self._pending.setdefault(kind, [])
        size = _nbytes(record.arrays)
        if buf and (len(buf) >= self.cfg.max_records or self._pending_bytes[kind] + size > self.cfg.max_bytes):
            self._flush(kind)
            buf = self._pending.setdefault(kind, [])
        buf.append((record, counts))
        self._pending_bytes[kind] = self._pending_bytes.get(kind, 0) + size

    def _flush(self, kind: str) -> None:
        items = self._pending.pop(kind, [])
        self._pending_bytes[kind] = 0
        if not items:
            return
        rk = schema.kind(kind)
        kind_index = self.index.kinds.setdefault(kind, KindIndex(params=self.params.get(kind, {})))
        tensors: dict[str, np.ndarray] = {}
        for f in rk.fields:
            parts = [np.asarray(r.arrays[f.name]) for r, _ in items]
            tensors[f.name] = np.stack(parts) if f.group == schema.R else np.concatenate(parts)
        counts = {}
        for g in rk.groups:
            lengths = np.array([c[g] for _, c in items], np.int64)
            tensors[f"_offsets/{g}"] = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
            counts[g] = int(lengths.sum())
        labels = {k: [self._code(k, r.labels.get(k)) for r, _ in items] for k in schema.LABELS}
        for k, codes in labels.items():
            tensors[f"_labels/{k}"] = np.asarray(codes, np.int32)
        samples = [r.sample_id for r, _ in items]
        meta = {"format": schema.FORMAT, "schema_version": str(schema.SCHEMA_VERSION), "kind": kind,
                "records": str(len(items)), "samples": json.dumps(samples)}
        data = encode(tensors, meta)
        rel = f"{kind}/{len(kind_index.shards):05d}.safetensors"
        digest = write_bytes_atomic(self.root / rel, data)
        failpoint("shards.file")  # fault-injection tests die here: shards written, no index yet
        kind_index.shards.append(ShardEntry(file=rel, sha256=digest, bytes=len(data), records=len(items),
                                            counts=counts, samples=samples, labels=labels))

    def close(self) -> DatasetIndex:
        """Write the remaining shards, then the index (last, atomically)."""
        for kind in list(self._pending):
            self._flush(kind)
        write_index(self.root, self.index)
        return self.index

    def __enter__(self) -> "DatasetWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()


def write_dataset(root: Path | str, records: Iterable[tuple[str, Record]], cfg: ShardConfig = ShardConfig(),
                  params: dict[str, dict] | None = None) -> DatasetIndex:
    """Write (kind, Record) pairs as a dataset under root; returns the index."""
    with DatasetWriter(root, cfg, params) as writer:
        for kind, record in records:
            writer.add(kind, record)
    return writer.index
