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
import shutil
import time
import uuid
from pathlib import Path
from typing import Any

from core.files import file_sha256, write_json_atomic

MANIFEST = "manifest.json"
MANIFEST_SCHEMA = 1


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
        """Path of one of this artifact's files; a clear error if the stage never wrote it."""
        if name not in self.manifest.get("files", {}):
            raise FileNotFoundError(f"{self.path}: no file '{name}' in this {self.stage} artifact "
                                    f"(has: {', '.join(sorted(self.manifest.get('files', {})))})")
        return self.path / name


class Store:
    """Filesystem store rooted at `root` (shared by every worker of a run)."""

    def __init__(self, root: Path | str):
        self.root = Path(root).resolve()
        self._made: set[Path] = set()

    def stage_dir(self, stage: str) -> Path:
        return self.root / stage

    def artifact_dir(self, stage: str, key: str) -> Path:
        return self.root / stage / key

    def load(self, stage: str, key: str) -> Artifact | None:
        """The complete artifact of (stage, key), or None if absent or incomplete."""
        folder = self.artifact_dir(stage, key)
        try:
            manifest = json.loads((folder / MANIFEST).read_text())
        except (FileNotFoundError, NotADirectoryError, json.JSONDecodeError):
            return None
        return Artifact(stage, key, manifest.get("sample_id", ""), folder, manifest)

    # -- writing ---------------------------------------------------------------------------------

    def new_temp_dir(self, stage: str, key: str) -> Path:
        tmp = self.root / stage / "_tmp" / f"{key}.{uuid.uuid4().hex[:12]}"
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
        return self.root / stage / "_failed" / f"{key}.json"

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
        folder = self.root / stage / "_logs"
        if folder not in self._made:
            folder.mkdir(parents=True, exist_ok=True)
            self._made.add(folder)
        return folder / f"{key}.log"
