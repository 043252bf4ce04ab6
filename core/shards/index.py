"""The dataset index (`index.json`): per record kind its parameters and shards, per shard its
file, sha256, size, record count, point counts and the labels of every record; the vocabularies
that map label codes to the DAG's ids (identity, shape, garment, pose).

    {"format": "nabc-shards", "schema_version": 3,
     "vocabulary": {"identity": ["b000", ...], "shape": [...], "garment": [...], "pose": [...]},
     "held_out": {"identity": ["b003"], "garment": ["x007"], "pose": ["sit"]},   (optional)
     "kinds": {"identity_sdf": {"params": {}, "records": 12, "shards": [
         {"file": "identity_sdf/00000.safetensors", "sha256": "...", "bytes": 123, "records": 4,
          "counts": {"points": 1000000}, "samples": ["b000", ...],
          "labels": {"identity": [0, 1, 2, 3], "shape": [-1, ...], ...}}]}}}
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from core.files import write_bytes_atomic

from . import schema

INDEX_NAME = "index.json"


class DatasetIndexError(ValueError):
    """The index is missing or malformed; the message names the file and the problem."""


@dataclass
class ShardEntry:
    file: str
    sha256: str
    bytes: int
    records: int
    counts: dict[str, int]
    samples: list[str]
    labels: dict[str, list[int]]


@dataclass
class KindIndex:
    params: dict
    shards: list[ShardEntry] = field(default_factory=list)

    @property
    def records(self) -> int:
        return sum(s.records for s in self.shards)


@dataclass
class DatasetIndex:
    vocabulary: dict[str, list[str]] = field(default_factory=lambda: {k: [] for k in schema.LABELS})
    kinds: dict[str, KindIndex] = field(default_factory=dict)
    schema_version: int = schema.SCHEMA_VERSION
    #: label -> names held out of training (identities, garment designs, poses; see ShardData)
    held_out: dict[str, list[str]] = field(default_factory=dict)

    def to_json(self) -> str:
        """Indented JSON with one line per shard entry (the label lists stay readable)."""
        def line(x) -> str:
            return json.dumps(x, separators=(",", ":"))

        kinds = []
        for name, k in self.kinds.items():
            shards = ",\n".join("    " + line(s.__dict__) for s in k.shards)
            kinds.append(f'  {line(name)}: {{"params": {line(k.params)}, "records": {k.records}, '
                         f'"shards": [\n{shards}\n  ]}}')
        return (f'{{"format": {line(schema.FORMAT)}, "schema_version": {self.schema_version},\n'
                f' "vocabulary": {line(self.vocabulary)},\n "held_out": {line(self.held_out)},\n'
                ' "kinds": {\n' + ",\n".join(kinds) + "\n }}\n")

    @staticmethod
    def from_json(text: str, name: str = INDEX_NAME) -> "DatasetIndex":
        try:
            raw = json.loads(text)
            if raw.get("format") != schema.FORMAT:
                raise DatasetIndexError(f"{name}: not a {schema.FORMAT} index (format {raw.get('format')!r})")
            if raw.get("schema_version") != schema.SCHEMA_VERSION:
                raise DatasetIndexError(f"{name}: schema version {raw.get('schema_version')}, this reader knows "
                                  f"{schema.SCHEMA_VERSION}")
            kinds = {k: KindIndex(params=dict(v.get("params", {})), shards=[ShardEntry(**s) for s in v["shards"]])
                     for k, v in raw["kinds"].items()}
            held = {k: [str(n) for n in v] for k, v in raw.get("held_out", {}).items()}
            unknown = sorted(set(held) - set(schema.LABELS))
            if unknown:
                raise DatasetIndexError(f"{name}: held_out names unknown label(s) {unknown}; labels: {schema.LABELS}")
            return DatasetIndex(vocabulary={k: list(v) for k, v in raw["vocabulary"].items()}, kinds=kinds,
                                held_out=held)
        except (json.JSONDecodeError, KeyError, TypeError, AttributeError) as exc:
            raise DatasetIndexError(f"{name}: malformed index ({type(exc).__name__}: {exc})") from None

    def label_name(self, label: str, code: int) -> str | None:
        """The DAG id of a label code (None for -1)."""
        return None if code < 0 else self.vocabulary[label][code]


def read_index(root: Path | str) -> DatasetIndex:
    path = Path(root) / INDEX_NAME
    if not path.is_file():
        raise DatasetIndexError(f"{path}: missing (not a dataset folder, or writing did not finish)")
    return DatasetIndex.from_json(path.read_text(), str(path))


def write_index(root: Path | str, index: DatasetIndex) -> Path:
    path = Path(root) / INDEX_NAME
    write_bytes_atomic(path, index.to_json().encode())
    return path
