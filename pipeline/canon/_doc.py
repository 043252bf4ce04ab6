"""`doc_field`: a dataclass field with its one-line doc in metadata["doc"], the DAG engine's
convention (pipeline.dag.doc_field, which `nabc data stages` shows), without importing the engine
(and dask) into a library that also runs where only torch and numpy are installed."""
from __future__ import annotations

import dataclasses
from typing import Any


def doc_field(doc: str, default: Any = dataclasses.MISSING, *, default_factory: Any = dataclasses.MISSING):
    return dataclasses.field(default=default, default_factory=default_factory, metadata={"doc": doc})
