"""Garbage in a store: what no current key of its workflows references.

    garbage = find_garbage(store, [workflow, ...])     # list
    removed = remove_garbage(store, garbage)            # delete (under the store's run lock)

A content key changes whenever a config, an upstream output or a stage's code_version does, and
the old key's folder stays behind: that is what makes a run resumable and a rollback free, but it
grows. An entry is garbage when no current key of any of the given workflows names it:
- a sample folder `<stage>/<key>/` whose key is not planned (complete or not);
- a failure record `<stage>/_failed/<key>.json` or log `<stage>/_logs/<key>.log` of such a key;
- a temp folder `<stage>/_tmp/*` (a killed run's leftovers; a live run holds the lock);
- a stage folder that no given workflow defines (a renamed or removed stage).
A complete current sample is never garbage. Several workflows may share one root (a variant of
the demo writing into runs/demo): pass all of them, or their artifacts count as garbage.
"""
from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

from .plan import make_plan
from .store import Store
from .workflow import Workflow

#: folders of the store root that are not stages (run reports)
_NOT_STAGES = {"_runs"}


@dataclasses.dataclass(frozen=True)
class Garbage:
    path: Path
    stage: str
    kind: str  # "sample" | "failure" | "log" | "temp" | "stage"
    bytes: int


def _size(path: Path) -> int:
    if path.is_file():
        return path.stat().st_size
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file() and not p.is_symlink())


def current_keys(workflows: list[Workflow]) -> dict[str, set[str]]:
    """stage name -> the keys every given workflow plans for it now."""
    keys: dict[str, set[str]] = {}
    for wf in workflows:
        for stage, planned in make_plan(wf).samples.items():
            keys.setdefault(stage, set()).update(p.key for p in planned)
    return keys


def find_garbage(store: Store, workflows: list[Workflow]) -> list[Garbage]:
    """Every entry of the store that no current key references (module doc), sorted by path."""
    keys = current_keys(workflows)
    out: list[Garbage] = []
    if not store.root.is_dir():
        return out
    for stage_dir in sorted(p for p in store.root.iterdir() if p.is_dir() and p.name not in _NOT_STAGES):
        stage = stage_dir.name
        if stage not in keys:
            out.append(Garbage(stage_dir, stage, "stage", _size(stage_dir)))
            continue
        live = keys[stage]
        for entry in sorted(stage_dir.iterdir()):
            if entry.name == "_tmp":
                out += [Garbage(p, stage, "temp", _size(p)) for p in sorted(entry.iterdir())]
            elif entry.name in ("_failed", "_logs"):
                kind = "failure" if entry.name == "_failed" else "log"
                out += [Garbage(p, stage, kind, _size(p)) for p in sorted(entry.iterdir())
                        if p.name.rsplit(".", 1)[0] not in live]
            elif entry.is_dir() and entry.name not in live:
                out.append(Garbage(entry, stage, "sample", _size(entry)))
    return out


def remove_garbage(store: Store, garbage: list[Garbage]) -> int:
    """Delete the listed entries; returns the bytes freed. Call under `runner.run_lock(store.root)`
    so that no run writes meanwhile. Each entry is first moved aside (one rename), so a reader
    never sees half a folder."""
    freed = 0
    for g in garbage:
        if not g.path.exists() and not g.path.is_symlink():
            continue
        trash = g.path.with_name(f".gc-{g.path.name}")
        g.path.rename(trash)
        if trash.is_dir() and not trash.is_symlink():
            shutil.rmtree(trash, ignore_errors=True)
        else:
            trash.unlink(missing_ok=True)
        freed += g.bytes
    return freed
