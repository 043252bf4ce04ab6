"""Training shards: a versioned schema of record kinds, safetensors-layout shard files, a dataset
index with checksums and labels, verification, and a streaming torch reader.

Modules (one job each): ``schema`` (record kinds, fields, dtypes, rules), ``fileformat`` (the
file layout, atomic writes), ``index`` (index.json), ``writer`` (``DatasetWriter``,
``write_dataset``), ``shard`` (opening and checking one shard), ``verify`` (``verify_dataset``),
``reader`` (``ShardDataset``, an IterableDataset safe with DataLoader workers).

torch is imported only by ``reader``.
"""
from .fileformat import ShardFileError
from .index import DatasetIndex, DatasetIndexError, read_index
from .schema import FORMAT, KINDS, LABELS, SCHEMA_VERSION, SchemaError
from .verify import Problem, VerifyReport, verify_dataset
from .writer import DatasetWriter, Record, ShardConfig, write_dataset

__all__ = [
    "DatasetIndex", "DatasetIndexError", "DatasetWriter", "FORMAT", "KINDS", "LABELS", "Problem", "Record",
    "SCHEMA_VERSION", "SchemaError", "ShardConfig", "ShardDataset", "ShardFileError", "VerifyReport",
    "read_index", "verify_dataset", "write_dataset",
]


def __getattr__(name: str):
    # Lazy: the reader imports torch; writing and verifying do not need it.
    if name == "ShardDataset":
        from .reader import ShardDataset

        return ShardDataset
    raise AttributeError(f"module 'pipeline.shards' has no attribute {name!r}")
