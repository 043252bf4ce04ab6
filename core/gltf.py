"""An independent glTF 2.0 reader (numpy only): the file layer. A quality gate re-opens each `.glb`
we export from Blender without trusting Blender; posing (nodes, animations, skins) is in
core/gltf_pose.py.

- Containers: `.glb` (12-byte header, JSON chunk, BIN chunk), or `.gltf` JSON whose buffers are
  base64 data: URIs or files beside it.
- Accessors (`Gltf.accessor`): componentTypes 5120-5126, normalized ints -> float by the spec's
  rules (c / 255, max(c / 127, -1), ...), byteStride, sparse accessors (with or without a base
  bufferView), SCALAR / VECn / MATn; matrices are column-major on disk and returned as m[row, col].
- Refused with GltfError (a ValueError '<file>: <JSON path>: <what is wrong>', e.g.
  'a.glb: accessors[3].count: ... past the end of bufferViews[1]'): bad magic, version or length,
  truncated chunks or buffers, out-of-bounds views and accessors, unknown componentTypes and types,
  missing or mistyped required fields, bad indices, geometry-changing required extensions (Draco,
  meshopt, GPU instancing), MAT2/MAT3 of 1- or 2-byte components (padded columns).

Frames: glTF is Y-up, +Z forward, metres; ours is Z-up, -Y forward, metres (Blender's too):
ours (x, y, z) = glTF (x, -z, y) (`from_gltf_axes`, `GLTF_TO_OURS`), a +90 degree turn about X,
no mirror.
"""
from __future__ import annotations

import base64
import json
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn
from urllib.parse import unquote

import numpy as np

# componentType -> (little-endian dtype, divisor for normalized ints).
_COMPONENTS = {5120: ("<i1", 127.0), 5121: ("<u1", 255.0), 5122: ("<i2", 32767.0), 5123: ("<u2", 65535.0),
               5125: ("<u4", None), 5126: ("<f4", None)}
_TYPES = {"SCALAR": (), "VEC2": (2,), "VEC3": (3,), "VEC4": (4,), "MAT2": (2, 2), "MAT3": (3, 3), "MAT4": (4, 4)}
_JSON, _BIN = 0x4E4F534A, 0x004E4942
_REFUSED_EXTENSIONS = ("KHR_draco_mesh_compression", "EXT_meshopt_compression", "KHR_meshopt_compression",
                       "EXT_mesh_gpu_instancing")
_MISSING = object()
GLTF_TO_OURS = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # (3, 3): ours = GLTF_TO_OURS @ gltf


class GltfError(ValueError):
    """An invalid or unsupported glTF file; the message is '<file>: <json path>: <what is wrong>'."""


def _fail(path: Path, where: str, what: str) -> NoReturn:
    raise GltfError(f"{path}: {where}: {what}")


@dataclass(frozen=True)
class Gltf:
    """A parsed glTF: its file, JSON document and buffers (bytes, each cut to its byteLength)."""
    path: Path
    doc: dict
    buffers: tuple[bytes, ...]

    def fail(self, where: str, what: str) -> NoReturn:
        _fail(self.path, where, what)

    def field(self, obj: dict, key: str, where: str, kind: Any = int, default: Any = _MISSING) -> Any:
        """obj[key] checked to be a `kind` (int excludes bool), or default when absent and allowed."""
        if key not in obj:
            if default is _MISSING:
                self.fail(f"{where}.{key}", "required field is missing")
            return default
        value = obj[key]
        if not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool):
            self.fail(f"{where}.{key}", f"expected {getattr(kind, '__name__', kind)}, got {value!r}")
        return value

    def item(self, kind: str, index: Any, where: str) -> tuple[dict, str]:
        """(doc[kind][index], its JSON path), the index checked; `where` is the referring field."""
        items = self.doc.get(kind, [])
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(items):
            self.fail(where, f"{index!r} is not an index into {kind} (it has {len(items)})")
        if not isinstance(items[index], dict):
            self.fail(f"{kind}[{index}]", "is not a JSON object")
        return items[index], f"{kind}[{index}]"

    def name(self, kind: str, index: int) -> str:
        return str(self.doc[kind][index].get("name", f"{kind}[{index}]"))

    def accessor(self, index: Any, where: str = "accessor") -> np.ndarray:
        """Accessor `index` as (count,) + type shape: float64 for floats and normalized ints, else int64."""
        acc, jp = self.item("accessors", index, where)
        ctype = self.field(acc, "componentType", jp)
        if ctype not in _COMPONENTS:
            self.fail(f"{jp}.componentType", f"unsupported componentType {ctype} (glTF 2.0 has {sorted(_COMPONENTS)})")
        count = self.field(acc, "count", jp)
        if count < 1:
            self.fail(f"{jp}.count", f"must be >= 1, got {count}")
        shape = _TYPES.get(self.field(acc, "type", jp, str))
        if shape is None:
            self.fail(f"{jp}.type", f"unknown type {acc['type']!r} (expected one of {list(_TYPES)})")
        dtype, norm = np.dtype(_COMPONENTS[ctype][0]), _COMPONENTS[ctype][1]
        normalized = self.field(acc, "normalized", jp, bool, False)
        if normalized and norm is None:
            self.fail(f"{jp}.normalized", f"only integer componentTypes may be normalized, not {ctype}")
        if len(shape) == 2 and shape[0] * dtype.itemsize % 4:
            self.fail(f"{jp}.type", f"{acc['type']} of {dtype.itemsize}-byte components has padded columns: unsupported")
        ncomp = int(np.prod(shape, dtype=int))
        if "bufferView" in acc:
            offset = self.field(acc, "byteOffset", jp, default=0)
            data = self._view(acc["bufferView"], jp, offset, dtype, count, ncomp, strided=True)
        else:
            data = np.zeros((count, ncomp), dtype)
        if "sparse" in acc:
            data = self._sparse(self.field(acc, "sparse", jp, dict), f"{jp}.sparse", data)
        out = data.astype(np.float64) if (normalized or dtype.kind == "f") else data.astype(np.int64)
        if normalized:
            out = np.maximum(out / norm, -1.0)  # spec: signed ints map to [-1, 1] with -128 -> -1
        if len(shape) == 2:
            return out.reshape(count, *shape).transpose(0, 2, 1)
        return out.reshape((count,) + shape)

    def _view(self, index: Any, jp: str, offset: int, dtype: np.dtype, count: int, ncomp: int,
              strided: bool) -> np.ndarray:
        """(count, ncomp) elements of bufferView `index` from byte `offset`, bounds checked."""
        view, vp = self.item("bufferViews", index, f"{jp}.bufferView")
        b = self.field(view, "buffer", vp)
        self.item("buffers", b, f"{vp}.buffer")
        length, start = self.field(view, "byteLength", vp), self.field(view, "byteOffset", vp, default=0)
        if start + length > len(self.buffers[b]):
            self.fail(f"{vp}.byteLength", f"bytes {start}..{start + length} are past the end of buffers[{b}] "
                                          f"({len(self.buffers[b])} bytes)")
        elem = dtype.itemsize * ncomp
        stride = self.field(view, "byteStride", vp, default=elem) if strided else elem
        if stride < elem or stride > 252 or stride % 4 and stride != elem:
            self.fail(f"{vp}.byteStride", f"{stride} is invalid for {elem}-byte elements")
        need = offset + stride * (count - 1) + elem
        if need > length:
            self.fail(f"{jp}.count", f"{count} elements of {elem} bytes (stride {stride}) from byteOffset {offset} "
                                     f"need {need} bytes, past the end of {vp} (byteLength {length})")
        return np.ndarray((count, ncomp), dtype, buffer=self.buffers[b], offset=start + offset,
                          strides=(stride, dtype.itemsize)).copy()

    def _sparse(self, sparse: dict, sp: str, data: np.ndarray) -> np.ndarray:
        """`data` with the sparse accessor's values written at its indices."""
        n = self.field(sparse, "count", sp)
        ind, val = self.field(sparse, "indices", sp, dict), self.field(sparse, "values", sp, dict)
        ctype = self.field(ind, "componentType", f"{sp}.indices")
        if ctype not in (5121, 5123, 5125):
            self.fail(f"{sp}.indices.componentType", f"must be 5121, 5123 or 5125, got {ctype}")
        idx = self._view(self.field(ind, "bufferView", f"{sp}.indices"), f"{sp}.indices",
                         self.field(ind, "byteOffset", f"{sp}.indices", default=0), np.dtype(_COMPONENTS[ctype][0]),
                         n, 1, strided=False)[:, 0]
        if n and idx.max() >= len(data):
            self.fail(f"{sp}.indices", f"index {idx.max()} >= accessor count {len(data)}")
        data = data.copy()
        data[idx] = self._view(self.field(val, "bufferView", f"{sp}.values"), f"{sp}.values",
                               self.field(val, "byteOffset", f"{sp}.values", default=0), data.dtype, n,
                               data.shape[1], strided=False)
        return data


def read_glb(path: Path | str) -> Gltf:
    """Parse a binary .glb (or a .gltf JSON with data: URIs or .bin files beside it) and check its asset."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        _fail(path, "file", f"cannot read: {e}")
    if raw[:4] == b"glTF":
        doc, bin_chunk = _parse_glb(path, raw)
    elif path.suffix.lower() == ".gltf":
        doc, bin_chunk = _parse_json(path, raw, "file"), None
    else:
        _fail(path, "header.magic", f"expected b'glTF', found {raw[:4]!r}: not a binary glTF")
    version = str(doc.get("asset", {}).get("version", "")) if isinstance(doc.get("asset"), dict) else ""
    if not version.startswith("2."):
        _fail(path, "asset.version", f"expected glTF 2.x, got {version or 'nothing'!r}")
    refused = [e for e in doc.get("extensionsRequired", []) if e in _REFUSED_EXTENSIONS]
    if refused:
        _fail(path, "extensionsRequired", f"unsupported geometry extensions {refused}")
    return Gltf(path, doc, _load_buffers(path, doc, bin_chunk))


def _parse_json(path: Path, data: bytes, where: str) -> dict:
    try:
        doc = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as e:
        _fail(path, where, f"invalid JSON: {e}")
    if not isinstance(doc, dict):
        _fail(path, where, "the JSON is not an object")
    return doc


def _parse_glb(path: Path, raw: bytes) -> tuple[dict, bytes | None]:
    """(JSON document, BIN chunk or None) from the GLB container: 12-byte header, then chunks."""
    if len(raw) < 12:
        _fail(path, "header", f"{len(raw)} bytes, shorter than the 12-byte GLB header")
    _, version, length = struct.unpack_from("<4sII", raw)
    if version != 2:
        _fail(path, "header.version", f"GLB version {version}, expected 2")
    end, pos, chunks = min(length, len(raw)), 12, []
    while pos < end:
        where = f"chunks[{len(chunks)}]"
        if pos + 8 > end:
            _fail(path, where, f"truncated chunk header at byte {pos} (file has {len(raw)} bytes)")
        size, kind = struct.unpack_from("<II", raw, pos)
        name = {_JSON: "JSON", _BIN: "BIN"}.get(kind, hex(kind))
        if pos + 8 + size > end:
            _fail(path, f"{where}.chunkLength", f"{name} chunk declares {size} bytes but only {end - pos - 8} "
                                                f"remain (header.length {length}, file {len(raw)} bytes): truncated")
        chunks.append((kind, raw[pos + 8:pos + 8 + size]))
        pos += 8 + size
    if length != len(raw):
        _fail(path, "header.length", f"declares {length} bytes, the file has {len(raw)}")
    if not chunks or chunks[0][0] != _JSON:
        _fail(path, "chunks[0].chunkType", "the first chunk must be JSON")
    bin_chunk = chunks[1][1] if len(chunks) > 1 and chunks[1][0] == _BIN else None
    return _parse_json(path, chunks[0][1], "chunks[0]"), bin_chunk


def _load_buffers(path: Path, doc: dict, bin_chunk: bytes | None) -> tuple[bytes, ...]:
    """Each buffer's bytes (BIN chunk, data: URI or a file beside `path`), checked against byteLength."""
    out = []
    probe = Gltf(path, doc, ())
    for i, buf in enumerate(doc.get("buffers", [])):
        where = f"buffers[{i}]"
        length = probe.field(buf, "byteLength", where)
        uri = probe.field(buf, "uri", where, str, None)
        if uri is None:
            if i != 0 or bin_chunk is None:
                _fail(path, where, "has no uri and is not buffers[0] of a GLB with a BIN chunk")
            data, source = bin_chunk, "the BIN chunk"
        elif uri.startswith("data:"):
            head, _, payload = uri.partition(",")
            if not head.endswith(";base64"):
                _fail(path, f"{where}.uri", "only base64 data: URIs are supported")
            data, source = base64.b64decode(payload), "its data: URI"
        else:
            try:
                data, source = (path.parent / unquote(uri)).read_bytes(), repr(uri)
            except OSError as e:
                _fail(path, f"{where}.uri", f"cannot read {uri!r}: {e}")
        if len(data) < length:
            _fail(path, f"{where}.byteLength", f"declares {length} bytes but {source} holds {len(data)}: truncated")
        out.append(data[:length])
    return tuple(out)


def from_gltf_axes(points: np.ndarray) -> np.ndarray:
    """(..., 3) glTF Y-up (+Z forward) -> ours Z-up (-Y forward): (x, y, z) -> (x, -z, y)."""
    p = np.asarray(points)
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], -1)


def to_gltf_axes(points: np.ndarray) -> np.ndarray:
    """(..., 3) ours Z-up (-Y forward) -> glTF Y-up (+Z forward): (x, y, z) -> (x, z, -y)."""
    p = np.asarray(points)
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], -1)
