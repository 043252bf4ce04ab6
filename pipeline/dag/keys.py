"""Content keys and per-sample random generators.

A content key names a stage's output by *what produced it*, never by where it lives: the sha256 of
the canonical JSON of {stage, code_version, config, upstream keys, sample id, params, seed}. Paths
and mtimes never enter a key, so moving a dataset keeps its cache valid.
"""
from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np


def canonical_json(value: Any) -> str:
    """JSON with sorted keys, no whitespace and no NaN, so equal data always gives equal text."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False, ensure_ascii=True)


def content_key(material: dict[str, Any]) -> str:
    """Hex sha256 of the canonical JSON of `material` (64 characters)."""
    return hashlib.sha256(canonical_json(material).encode("utf-8")).hexdigest()


def rng_for(seed: int, stage: str, sample_id: str) -> np.random.Generator:
    """The random generator of one (root seed, stage, sample).

    Why hashing: SeedSequence needs integers; hashing the strings gives independent, stable streams
    for every stage and sample, whatever order a scheduler runs them in.
    """
    digest = hashlib.sha256(canonical_json([int(seed), stage, sample_id]).encode("utf-8")).digest()
    words = [int.from_bytes(digest[i : i + 4], "little") for i in range(0, 32, 4)]
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(words)))
