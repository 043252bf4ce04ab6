"""Training shards, the data contract between the two halves (pipeline writes, model reads): a versioned schema of record kinds, safetensors-layout shard files, a dataset
index with checksums and labels, verification, and a streaming torch reader.

Modules (one job each): ``schema`` (record kinds, fields, dtypes, rules), ``fileformat`` (the
file layout, atomic writes), ``index`` (index.json), ``writer`` (``DatasetWriter``,
``write_dataset``), ``shard`` (opening and checking one shard), ``verify`` (``verify_dataset``),
``reader`` (``ShardDataset``, an IterableDataset safe with DataLoader workers).

torch is imported only by ``reader`` (this facade is lazy).
"""
from core.lazy import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "ShardFileError": "fileformat", "ShardDataset": "reader",
    "DatasetIndex": "index", "DatasetIndexError": "index", "read_index": "index",
    "FORMAT": "schema", "KINDS": "schema", "LABELS": "schema", "SCHEMA_VERSION": "schema",
    "SchemaError": "schema",
    "Problem": "verify", "VerifyReport": "verify", "verify_dataset": "verify",
    "DatasetWriter": "writer", "Record": "writer", "ShardConfig": "writer", "write_dataset": "writer",
})
