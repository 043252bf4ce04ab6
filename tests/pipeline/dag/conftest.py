from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.workflows import write_workflow

TOY = "tests.pipeline.dag.toy_stages"


def toy_workflow(folder: Path, body: str, *, seed: int = 0, name: str = "wf.toml", root: str = "store") -> Path:
    """Write a workflow using the toy stages; `body` holds the [stages.*] tables."""
    return write_workflow(folder, body, name=name, root=root, seed=seed, modules=(TOY,))


def trace_counts(path: Path) -> dict[tuple[str, str], int]:
    counts: dict[tuple[str, str], int] = {}
    if path.exists():
        for line in path.read_text().splitlines():
            stage, sample, _pid = line.split()
            counts[(stage, sample)] = counts.get((stage, sample), 0) + 1
    return counts


def complete_samples(root: Path, stage: str) -> set[str]:
    """Sample ids of the complete artifacts of `stage` (folders with a manifest)."""
    out = set()
    folder = root / stage
    if folder.is_dir():
        for d in folder.iterdir():
            m = d / "manifest.json"
            if not d.name.startswith("_") and m.is_file():
                out.add(json.loads(m.read_text())["sample_id"])
    return out


@pytest.fixture(scope="module")
def client():
    """One LocalCluster (2 processes) shared by a test module, as `nabc data run` would start."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=":0",
                      resources={"blender": 1}) as cluster, Client(cluster) as c:
        yield c
