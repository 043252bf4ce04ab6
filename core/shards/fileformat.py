"""Shard files in the safetensors layout (readable by the `safetensors` package where it is
installed; written and read here with numpy alone; no pickles).

Layout: an 8-byte little-endian unsigned header length n; n bytes of UTF-8 JSON, padded with
spaces to a multiple of 8: {"__metadata__": {str: str}, name: {"dtype": "F32", "shape": [...],
"data_offsets": [begin, end]}, ...}; then the tensors' bytes, row-major little-endian, in offset
order, back to back (offsets relative to the end of the header).
Writes are atomic (core.files.write_bytes_atomic).
"""
from __future__ import annotations

import hashlib
import json
import os
import struct
import time
from pathlib import Path

import numpy as np

_DTYPES = {"F64": "<f8", "F32": "<f4", "F16": "<f2", "I64": "<i8", "I32": "<i4", "I16": "<i2", "I8": "i1",
           "U8": "u1", "U16": "<u2", "U32": "<u4", "U64": "<u8", "BOOL": "?"}
_CODES = {np.dtype(v).str: k for k, v in _DTYPES.items()}
MAX_HEADER = 100 * 1024 * 1024  # bytes: a larger header means a corrupt file


class ShardFileError(ValueError):
    """A shard file is missing, truncated or malformed; the message names the file."""


def _code(a: np.ndarray) -> str:
    key = np.dtype(a.dtype).newbyteorder("<").str if a.dtype.byteorder not in "|" else a.dtype.str
    if key not in _CODES:
        raise ValueError(f"dtype {a.dtype} cannot be stored in a shard")
    return _CODES[key]


def encode(tensors: dict[str, np.ndarray], metadata: dict[str, str]) -> bytes:
    """The file's bytes for named arrays and string metadata."""
    header: dict = {"__metadata__": {str(k): str(v) for k, v in metadata.items()}}
    offset, chunks = 0, []
    for name, a in tensors.items():
        a = np.ascontiguousarray(a)
        code = _code(a)
        data = a.astype(_DTYPES[code], copy=False).tobytes()
        header[name] = {"dtype": code, "shape": list(a.shape), "data_offsets": [offset, offset + len(data)]}
        chunks.append(data)
        offset += len(data)
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    return struct.pack("<Q", len(text)) + text + b"".join(chunks)


def decode(data: bytes, name: str = "<bytes>") -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """(arrays (read-only views into data), metadata) of a shard's bytes; ShardFileError names
    `name` and what is wrong (truncated, bad header, overlapping or missing bytes)."""
    if len(data) < 8:
        raise ShardFileError(f"{name}: truncated ({len(data)} bytes, no header)")
    (n,) = struct.unpack("<Q", data[:8])
    if n > MAX_HEADER or 8 + n > len(data):
        raise ShardFileError(f"{name}: truncated or corrupt header (length {n}, file {len(data)} bytes)")
    try:
        header = json.loads(data[8:8 + n].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ShardFileError(f"{name}: corrupt header ({exc})") from None
    meta = header.pop("__metadata__", {}) if isinstance(header, dict) else None
    if not isinstance(header, dict) or not isinstance(meta, dict):
        raise ShardFileError(f"{name}: header is not a JSON object of tensors")
    body = memoryview(data)[8 + n:]
    arrays, end = {}, 0
    for key, spec in sorted(header.items(), key=lambda kv: kv[1].get("data_offsets", [0])[0]):
        try:
            begin, stop = (int(x) for x in spec["data_offsets"])
            dtype = np.dtype(_DTYPES[spec["dtype"]])
            shape = tuple(int(s) for s in spec["shape"])
        except (KeyError, TypeError, ValueError):
            raise ShardFileError(f"{name}: bad entry for tensor {key!r}") from None
        if begin != end or stop < begin or stop > len(body) or (stop - begin) != dtype.itemsize * int(np.prod(shape)):
            raise ShardFileError(f"{name}: tensor {key!r} bytes [{begin}, {stop}) do not fit "
                                 f"(data section {len(body)} bytes; truncated?)")
        arrays[key] = np.frombuffer(body[begin:stop], dtype=dtype).reshape(shape)
        end = stop
    if end != len(body):
        raise ShardFileError(f"{name}: {len(body) - end} trailing bytes after the last tensor")
    return arrays, {str(k): str(v) for k, v in meta.items()}


# Files whose sha256 matched in this process, by (path, inode, size, mtime, expected digest): a
# training run re-opens every shard each epoch, and hashing them again was a third of the host
# time of a batch. A rewrite (atomic rename: a new inode) or an edit in place (a new mtime) misses
# the cache. Only files whose mtime was over a second old when hashed are remembered, so an edit
# within the clock's granularity of the hash cannot hide behind an unchanged mtime (git's
# "racily clean" rule).
_VERIFIED: set[tuple] = set()
_SETTLED_NS = 1_000_000_000


def _stamp(path: Path, sha256: str) -> tuple:
    st = os.stat(path)
    return (str(path.resolve()), st.st_ino, st.st_size, st.st_mtime_ns, sha256)


def read(path: Path | str, sha256: str | None = None, size: int | None = None) -> tuple[dict, dict]:
    """Read and decode a shard, checking its size and sha256 first when given (a file unchanged
    since it last matched in this process is not hashed again)."""
    path = Path(path)
    if not path.is_file():
        raise ShardFileError(f"{path}: missing")
    stamp = _stamp(path, sha256) if sha256 is not None else None
    data = path.read_bytes()
    if size is not None and len(data) != size:
        raise ShardFileError(f"{path}: {len(data)} bytes, the index says {size} (truncated or replaced)")
    if sha256 is not None and stamp not in _VERIFIED:
        digest = hashlib.sha256(data).hexdigest()
        if digest != sha256:
            raise ShardFileError(f"{path}: sha256 {digest[:16]}... does not match the index ({sha256[:16]}...)")
        if time.time_ns() - stamp[3] > _SETTLED_NS and _stamp(path, sha256) == stamp:
            _VERIFIED.add(stamp)
    return decode(data, str(path))
