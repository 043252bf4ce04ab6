"""The artifact store: `<root>/<stage>/<key>/`, complete exactly when its manifest.json exists.

A sample's files are written into `<root>/<stage>/_tmp/<key>.<random>/`; the manifest (files with
sizes and sha256, dependency versions, timings, metrics) is written into that folder last, and the
folder is then renamed into place with one `os.replace`. A killed process therefore leaves only a
temp folder, which never looks complete and is cleared by the next run. Failures are records in
`<root>/<stage>/_failed/<key>.json`; they are retried by the next run.
"""
from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil
import time
import uuid
from pathlib import Path
from typing import Any

from core.files import file_sha256, write_json_atomic

MANIFEST = "manifest.json"
MANIFEST_SCHEMA = 1
#: A stage name becomes a folder of the store root: a plain name, and "_" starts the store's own
#: folders (_tmp, _failed, _logs, _runs).
_STAGE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")
#: A key names a sample's folder: `keys.content_key` makes hex digests; any plain name is accepted.
_KEY = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,127}")
#: One component of a file name inside an artifact: no separators and no control characters
#: ("." and ".." are refused separately).
_PART = re.compile(r"[^/\\\x00-\x1f]+")


class StoreError(ValueError):
    """A store entry that cannot be trusted (a name that leaves the store, a corrupt manifest);
    the message names the file and the key."""


def check_stage_name(name: str, where: str) -> str:
    """name, if it can be a stage folder of the store; StoreError naming `where` otherwise."""
    if not isinstance(name, str) or not _STAGE.fullmatch(name):
        raise StoreError(f"{where}: stage name {name!r} is not a plain name: use letters, digits, '_' and '-' "
                         f"(up to 64, not starting with '_' or '-'): it becomes a folder of the store")
    return name


def check_key(key: str, where: str) -> str:
    """key, if it can name a folder of the store (a plain name); StoreError naming `where` otherwise."""
    if not isinstance(key, str) or not _KEY.fullmatch(key):
        raise StoreError(f"{where}: key {key!r} is not a plain name (letters, digits, '_', '-'); keys are the "
                         "plan's content digests")
    return key


def check_file_name(name: str, where: str) -> str:
    """name, if it is a relative POSIX path of plain components inside an artifact folder."""
    parts = name.split("/") if isinstance(name, str) else []
    if not parts or any(p in ("", ".", "..") or not _PART.fullmatch(p) for p in parts):
        raise StoreError(f"{where}: file name {name!r} leaves the artifact folder or is not a plain relative "
                         f"name; a manifest lists files as written by the stage (a/b.npz, never ../ or /)")
    return name


@dataclasses.dataclass(frozen=True)
class Artifact:
    """A complete stage output: its folder and manifest. `ok` is False for a rejected sample."""

    stage: str
    key: str
    sample_id: str
    path: Path
    manifest: dict[str, Any]

    @property
    def ok(self) -> bool:
        return self.manifest.get("status") == "ok"

    @property
    def metrics(self) -> dict[str, Any]:
        return self.manifest.get("metrics", {})

    @property
    def params(self) -> dict[str, Any]:
        return self.manifest.get("params", {})

    def file(self, name: str) -> Path:
        """Path of one of this artifact's files; a clear error if the stage never wrote it, and
        StoreError if the name or a symlink on the way leads outside the artifact's folder."""
        if name not in self.manifest.get("files", {}):
            raise FileNotFoundError(f"{self.path}: no file '{name}' in this {self.stage} artifact "
                                    f"(has: {', '.join(sorted(self.manifest.get('files', {})))})")
        check_file_name(name, f"{self.path / MANIFEST}: files")
        path = self.path / name
        folder = self.path.resolve()
        if not path.resolve().is_relative_to(folder):
            raise StoreError(f"{path}: resolves to {path.resolve()}, outside its artifact folder {folder} (a symlink "
                             f"in the store); remove it and rerun the {self.stage} stage (nabc data run --force "
                             f"{self.stage})")
        return path


class Store:
    """Filesystem store rooted at `root` (shared by every worker of a run)."""

    def __init__(self, root: Path | str):
        self.root = Path(root).resolve()
        self._made: set[Path] = set()

    def stage_dir(self, stage: str) -> Path:
        return self.root / check_stage_name(stage, "store")

    def artifact_dir(self, stage: str, key: str) -> Path:
        return self.stage_dir(stage) / check_key(key, f"{self.root / stage}")

    def load(self, stage: str, key: str) -> Artifact | None:
        """The complete artifact of (stage, key), or None if absent or incomplete. StoreError when
        its manifest lists a file name that would leave the folder."""
        folder = self.artifact_dir(stage, key)
        try:
            manifest = json.loads((folder / MANIFEST).read_text())
        except (FileNotFoundError, NotADirectoryError, json.JSONDecodeError):
            return None
        if not isinstance(manifest, dict) or not isinstance(manifest.get("files", {}), dict):
            raise StoreError(f"{folder / MANIFEST}: not a manifest (an object with a 'files' table); remove the "
                             f"folder and rerun the {stage} stage")
        for name in manifest.get("files", {}):
            check_file_name(name, f"{folder / MANIFEST}: files")
        return Artifact(stage, key, manifest.get("sample_id", ""), folder, manifest)

    # -- writing ---------------------------------------------------------------------------------

    def new_temp_dir(self, stage: str, key: str) -> Path:
        tmp = self.stage_dir(stage) / "_tmp" / f"{check_key(key, str(self.root / stage))}.{uuid.uuid4().hex[:12]}"
        tmp.mkdir(parents=True)
        return tmp

    def commit(self, stage: str, key: str, tmp: Path, manifest: dict[str, Any], replace: bool = False) -> Artifact:
        """Seal `tmp` with its manifest and move it to the artifact's place.

        An existing complete artifact of the key is replaced only if `replace` (forced or stale);
        otherwise it came from a duplicate task (same key, same output) and is kept.
        """
        files = {}
        for p in sorted(tmp.rglob("*")):
            if p.is_file():
                files[p.relative_to(tmp).as_posix()] = {"size": p.stat().st_size, "sha256": file_sha256(p)}
        if MANIFEST in files:
            raise RuntimeError(f"stage {stage} wrote its own {MANIFEST}; that name is the store's")
        manifest = dict(manifest, schema=MANIFEST_SCHEMA, files=files)
        write_json_atomic(tmp / MANIFEST, manifest)
        final = self.artifact_dir(stage, key)
        if final.exists():
            if not replace and (final / MANIFEST).is_file():
                shutil.rmtree(tmp, ignore_errors=True)
                return self.load(stage, key)  # type: ignore[return-value]
            self._discard(stage, final)
        os.replace(tmp, final)
        self.clear_failure(stage, key)
        return Artifact(stage, key, manifest.get("sample_id", ""), final, manifest)

    def _discard(self, stage: str, folder: Path) -> None:
        """Move a folder out of the way atomically, then delete it."""
        trash = self.root / stage / "_tmp" / f"trash.{uuid.uuid4().hex[:12]}"
        trash.parent.mkdir(parents=True, exist_ok=True)
        os.replace(folder, trash)
        shutil.rmtree(trash, ignore_errors=True)

    def clear_temp(self, stage: str, older_than_s: float = 0.0) -> int:
        """Delete temp folders left by killed runs; returns how many were removed."""
        tmp_root = self.root / stage / "_tmp"
        if not tmp_root.is_dir():
            return 0
        now, removed = time.time(), 0
        for p in tmp_root.iterdir():
            if now - p.stat().st_mtime >= older_than_s:
                shutil.rmtree(p, ignore_errors=True)
                removed += 1
        return removed

    # -- failures --------------------------------------------------------------------------------

    def failure_path(self, stage: str, key: str) -> Path:
        return self.stage_dir(stage) / "_failed" / f"{check_key(key, str(self.root / stage))}.json"

    def record_failure(self, stage: str, key: str, record: dict[str, Any]) -> None:
        path = self.failure_path(stage, key)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json_atomic(path, record)

    def load_failure(self, stage: str, key: str) -> dict[str, Any] | None:
        try:
            return json.loads(self.failure_path(stage, key).read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            return None

    def clear_failure(self, stage: str, key: str) -> None:
        self.failure_path(stage, key).unlink(missing_ok=True)

    def log_path(self, stage: str, key: str) -> Path:
        folder = self.stage_dir(stage) / "_logs"
        if folder not in self._made:
            folder.mkdir(parents=True, exist_ok=True)
            self._made.add(folder)
        return folder / f"{check_key(key, str(folder))}.log"
