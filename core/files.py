"""Atomic file writes and folder replacement, and checksums: the one implementation both top
packages use.

A write goes to a temporary file beside the target (same filesystem), is flushed and fsynced,
then `os.replace`d over the target: a reader sees the old file or the new one, never half, and a
killed process leaves at most a hidden `.<name>.<hex>.tmp` behind (removed on failure).
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import uuid
from pathlib import Path
from typing import IO, Any, Iterator


def temp_path(path: Path | str) -> Path:
    """A unique hidden temporary path beside `path` (for writers that need a file name, e.g. a
    library's save function; finish with os.replace(tmp, path))."""
    path = Path(path)
    return path.with_name(f".{path.name}.{uuid.uuid4().hex[:12]}.tmp")


@contextlib.contextmanager
def atomic_writer(path: Path | str, mode: str = "wb") -> Iterator[IO]:
    """Open a temporary file for writing that replaces `path` when the block ends without an
    exception (flushed and fsynced first); on an exception the temporary file is removed and
    `path` is untouched. The parent folder is created if needed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path(path)
    try:
        with open(tmp, mode) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_bytes_atomic(path: Path | str, data: bytes) -> str:
    """Write `data` atomically; returns its sha256 hex digest."""
    with atomic_writer(path) as fh:
        fh.write(data)
    return hashlib.sha256(data).hexdigest()


def write_text_atomic(path: Path | str, text: str) -> None:
    write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: Path | str, data: Any, allow_nan: bool = False) -> Path:
    """Write JSON (sorted keys, indent 1, trailing newline; NaN refused unless allowed) atomically;
    returns the path."""
    write_text_atomic(path, json.dumps(data, indent=1, sort_keys=True, allow_nan=allow_nan) + "\n")
    return Path(path)


def file_sha256(path: Path | str, chunk: int = 1 << 20) -> str:
    """sha256 hex digest of a file's bytes, read in chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def replace_folder(tmp: Path | str, out: Path | str) -> Path:
    """Move the complete folder `tmp` to `out`, replacing a previous `out` whole (renamed aside,
    then removed), so that `out` is never a mix of two runs nor missing for longer than two
    renames. Returns out."""
    import shutil

    tmp, out = Path(tmp), Path(out)
    if out.exists():
        old = out.parent / f".{out.name}.old"
        shutil.rmtree(old, ignore_errors=True)
        out.rename(old)
        tmp.rename(out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        tmp.rename(out)
    return out
