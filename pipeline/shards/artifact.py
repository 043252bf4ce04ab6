"""The `shards` stage's artifact, owned here: where its dataset lies (read it with
pipeline.shards.read_index / ShardDataset, or model.train.shards.ShardData)."""
from __future__ import annotations

from pathlib import Path

DATASET = "dataset"  # the dataset folder (index.json + shards) inside the artifact


def dataset_path(artifact) -> Path:
    """The dataset folder of a `shards` artifact."""
    return artifact.path / DATASET
