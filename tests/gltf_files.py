"""A tiny glTF 2.0 writer for tests (numpy + struct): build the JSON document and one BIN buffer
by hand, so the reader in core/gltf.py is checked against files whose every byte we chose."""
from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

DTYPES = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
TYPES = {(): "SCALAR", (2,): "VEC2", (3,): "VEC3", (4,): "VEC4", (4, 4): "MAT4"}


class GlbWriter:
    """Accumulates a glTF document and its binary buffer; `glb()` gives the file's bytes."""

    def __init__(self):
        self.doc = {"asset": {"version": "2.0", "generator": "tests/gltf_files.py"}, "buffers": [{"byteLength": 0}],
                    "bufferViews": [], "accessors": []}
        self.bin = bytearray()

    def add(self, kind: str, obj: dict) -> int:
        """Append obj to doc[kind]; its index."""
        self.doc.setdefault(kind, []).append(obj)
        return len(self.doc[kind]) - 1

    def view(self, data: bytes, stride: int | None = None) -> int:
        """A bufferView over `data` appended to the BIN buffer (4-byte aligned)."""
        self.bin += b"\0" * (-len(self.bin) % 4)
        view = {"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(data)}
        if stride:
            view["byteStride"] = stride
        self.bin += data
        return self.add("bufferViews", view)

    def accessor(self, array, ctype: int = 5126, normalized: bool = False, view: int | None = None,
                 offset: int = 0, count: int | None = None) -> int:
        """An accessor for array (n,), (n, k) or (n, 4, 4) (stored column-major), in its own view
        unless `view` is given (then `offset` bytes into it)."""
        a = np.asarray(array)
        shape = a.shape[1:]
        if shape == (4, 4):
            a = a.transpose(0, 2, 1)
        if view is None:
            view = self.view(np.ascontiguousarray(a, DTYPES[ctype]).tobytes())
        acc = {"bufferView": view, "byteOffset": offset, "componentType": ctype, "count": count or len(a),
               "type": TYPES[shape]}
        if normalized:
            acc["normalized"] = True
        if shape == (3,) and ctype == 5126:
            acc["min"], acc["max"] = a.min(0).tolist(), a.max(0).tolist()
        return self.add("accessors", acc)

    def interleaved(self, arrays: list[np.ndarray], pad: int = 0) -> list[int]:
        """float32 accessors (n, k_i) sharing one strided view (stride = sum of sizes + pad bytes)."""
        n = len(arrays[0])
        rows = np.concatenate([np.asarray(a, "<f4") for a in arrays] + [np.zeros((n, pad // 4), "<f4")], 1)
        view = self.view(rows.tobytes(), stride=rows.shape[1] * 4)
        offsets = np.cumsum([0] + [a.shape[1] * 4 for a in arrays])
        return [self.accessor(a, view=view, offset=int(o)) for a, o in zip(arrays, offsets)]

    def glb(self, byte_length: int | None = None) -> bytes:
        """The .glb bytes: header, JSON chunk (space padded), BIN chunk (zero padded); byte_length
        overrides buffers[0].byteLength (to make broken files)."""
        self.doc["buffers"][0]["byteLength"] = len(self.bin) if byte_length is None else byte_length
        text = json.dumps(self.doc).encode()
        text += b" " * (-len(text) % 4)
        data = bytes(self.bin) + b"\0" * (-len(self.bin) % 4)
        body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(data), 0x004E4942) + data
        return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body

    def write(self, path: Path) -> Path:
        path.write_bytes(self.glb())
        return path


def trs_matrix(t=(0, 0, 0), angle: float = 0.0, axis: int = 2) -> np.ndarray:
    """(4, 4) translation t after a rotation by `angle` radians about axis 0/1/2."""
    m = np.eye(4)
    c, s = np.cos(angle), np.sin(angle)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    m[:3, 3] = t
    return m


def quat(angle: float, axis: int = 2) -> list[float]:
    """Quaternion (x, y, z, w) of a rotation by `angle` radians about axis 0/1/2."""
    q = [0.0, 0.0, 0.0, float(np.cos(angle / 2))]
    q[axis] = float(np.sin(angle / 2))
    return q
