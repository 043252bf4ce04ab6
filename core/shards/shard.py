"""One shard opened against its index entry: integrity and structure checked, records sliced out.

`open_shard` reads the file, checks its size and (by default) its sha256 against the index, then
its header against the schema (kind, fields, dtypes, shapes, offsets, labels); any failure raises
`ShardFileError` naming the file. `Shard.record(i)` returns record i's arrays (views).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import schema
from .fileformat import ShardFileError, read
from .index import ShardEntry


@dataclass
class Shard:
    """An opened shard: path, kind (schema.RecordKind), arrays by tensor name, entry (index)."""

    path: Path
    kind: schema.RecordKind
    arrays: dict[str, np.ndarray]
    entry: ShardEntry

    @property
    def records(self) -> int:
        return self.entry.records

    def record(self, i: int) -> dict[str, np.ndarray]:
        """Record i's arrays (read-only views into the shard's bytes)."""
        out = {}
        for f in self.kind.fields:
            a = self.arrays[f.name]
            if f.group == schema.R:
                out[f.name] = a[i]
            else:
                off = self.arrays[f"_offsets/{f.group}"]
                out[f.name] = a[off[i]:off[i + 1]]
        return out

    def labels(self, i: int) -> dict[str, int]:
        return {k: int(self.arrays[f"_labels/{k}"][i]) for k in schema.LABELS}


def structure_problems(kind: schema.RecordKind, arrays: dict[str, np.ndarray], meta: dict[str, str],
                       entry: ShardEntry) -> list[str]:
    """What is wrong with a decoded shard's layout (empty when it matches the schema and index)."""
    out = []
    if meta.get("format") != schema.FORMAT or meta.get("kind") != kind.name:
        return [f"header says format {meta.get('format')!r} kind {meta.get('kind')!r}, "
                f"expected {schema.FORMAT!r} {kind.name!r}"]
    if meta.get("schema_version") != str(schema.SCHEMA_VERSION):
        out.append(f"schema version {meta.get('schema_version')}, expected {schema.SCHEMA_VERSION}")
    r = entry.records
    try:
        if json.loads(meta.get("samples", "[]")) != list(entry.samples):
            out.append("sample ids differ from the index")
    except json.JSONDecodeError:
        out.append("sample ids in the header are not JSON")
    for g in kind.groups:
        off = arrays.get(f"_offsets/{g}")
        if off is None or off.shape != (r + 1,) or off[0] != 0 or (np.diff(off) < 0).any():
            out.append(f"offsets of group {g!r} missing or malformed")
        elif int(off[-1]) != entry.counts.get(g):
            out.append(f"group {g!r} holds {int(off[-1])} rows, the index says {entry.counts.get(g)}")
    for f in kind.fields:
        a = arrays.get(f.name)
        if a is None:
            out.append(f"field {f.name!r} missing")
            continue
        lead = r if f.group == schema.R else entry.counts.get(f.group)
        if a.dtype != np.dtype(f.dtype) or a.shape != (lead, *f.shape):
            out.append(f"field {f.name!r} is {a.dtype} {a.shape}, expected {f.dtype} {(lead, *f.shape)}")
    for k in schema.LABELS:
        lab = arrays.get(f"_labels/{k}")
        if lab is None or lab.shape != (r,) or lab.tolist() != list(entry.labels.get(k, [])):
            out.append(f"labels {k!r} missing or different from the index")
    return out


def open_shard(root: Path | str, entry: ShardEntry, kind_name: str, verify_sha: bool = True) -> Shard:
    """Open and check one shard (see the module doc)."""
    path = Path(root) / entry.file
    arrays, meta = read(path, sha256=entry.sha256 if verify_sha else None, size=entry.bytes)
    kind = schema.kind(kind_name)
    problems = structure_problems(kind, arrays, meta, entry)
    if problems:
        raise ShardFileError(f"{path}: " + "; ".join(problems))
    return Shard(path=path, kind=kind, arrays=arrays, entry=entry)
