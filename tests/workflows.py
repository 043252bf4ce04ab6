"""The tests' one workflow writer: a [run] table plus the given [stages.*] tables."""
from __future__ import annotations

from pathlib import Path


def write_workflow(folder: Path, stages: str, *, name: str = "wf.toml", root: str = "store", seed: int = 0,
                   modules: tuple[str, ...] = ()) -> Path:
    """Write `folder/name` with [run] (store `folder/root`, `seed`, plugin `modules`) followed by
    `stages`, the [stages.*] tables as TOML text; returns its path."""
    path = Path(folder) / name
    extra = "modules = [" + ", ".join(f'"{m}"' for m in modules) + "]\n" if modules else ""
    path.write_text(f'[run]\nname = "test"\nroot = "{Path(folder) / root}"\nseed = {seed}\n{extra}\n{stages}')
    return path
