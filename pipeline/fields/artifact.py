"""The `fields` stage's artifact, owned here: one <record>.npz per shard record (laid out as
`core.shards.schema` says for its kind) and labels.json, the table of them: {record name: {kind,
labels, rows[, clip]}}. The shards stage reads it through `read_table` and `read_record`."""
from __future__ import annotations

import json

import numpy as np

TABLE = "labels.json"


def record_file(name: str) -> str:
    return f"{name}.npz"


class FieldsArtifactError(ValueError):
    """A `fields` artifact whose table or records are missing or malformed."""


def write_record(out_dir, name: str, kind: str, arrays: dict, labels: dict, table: dict, **params) -> None:
    """Write one record as <name>.npz and list it in `table` (written by `write_table`) with the
    parameters its shard rules need (clip)."""
    np.savez(out_dir / record_file(name), **arrays)
    table[name] = {"kind": kind, "labels": labels, "rows": len(next(iter(arrays.values()))), **params}


def write_table(out_dir, table: dict) -> None:
    (out_dir / TABLE).write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")


def read_table(artifact) -> dict:
    """labels.json of a `fields` artifact, checked: every entry has a kind and labels and its file."""
    path = artifact.file(TABLE)
    try:
        table = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise FieldsArtifactError(f"{path}: cannot read the record table: {exc}") from None
    for name, entry in table.items():
        if not isinstance(entry, dict) or "kind" not in entry or "labels" not in entry:
            raise FieldsArtifactError(f"{path}: entry {name!r} lacks 'kind' or 'labels'")
        if not artifact.file(record_file(name)).is_file():
            raise FieldsArtifactError(f"{path}: record {name!r} has no file {record_file(name)}")
    return table


def read_record(artifact, name: str) -> dict[str, np.ndarray]:
    with np.load(artifact.file(record_file(name))) as z:
        return {k: z[k] for k in z.files}
