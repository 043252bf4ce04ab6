"""Point Cloud Library PCD files (v0.5-0.7): the header, and the x y z fields of its points (and
their colours, where an `rgb` / `rgba` field packs them) in any of its three encodings (ascii; binary, one record per point; binary_compressed, LZF over
one array per field). An *organised* cloud (HEIGHT > 1, as depth sensors write it) keeps its
image grid: points (HEIGHT, WIDTH, 3), NaN where the sensor saw nothing.

    cloud = read_pcd("frame.pcd")      # cloud.points (H, W, 3) or (N, 3) float64, cloud.organised
    cloud.colours                      # (H, W, 3) or (N, 3) uint8 RGB, or None
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


class PcdError(ValueError):
    """An unreadable PCD file; the message names the file and what is wrong."""


@dataclass
class PointCloud:
    points: np.ndarray  # (H, W, 3) when organised, else (N, 3); float64, file units, NaN = no data
    organised: bool
    header: dict  # the header's fields as read (FIELDS, SIZE, TYPE, COUNT, WIDTH, HEIGHT, DATA, ...)
    colours: np.ndarray | None = None  # like points, (..., 3) uint8 RGB from an rgb / rgba field; None without


def _colours(column: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 RGB of a PCD rgb / rgba column (N,): 4 bytes per point, 0x00RRGGBB as PCL packs
    them (stored as a float or an unsigned integer, the same bytes either way)."""
    packed = np.ascontiguousarray(column).view("<u4").astype(np.uint32)
    return np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], 1).astype(np.uint8)


_NUMPY_TYPE = {("F", 4): "<f4", ("F", 8): "<f8", ("U", 1): "u1", ("U", 2): "<u2", ("U", 4): "<u4", ("U", 8): "<u8",
               ("I", 1): "i1", ("I", 2): "<i2", ("I", 4): "<i4", ("I", 8): "<i8"}


def lzf_decompress(data: bytes, size: int) -> bytes:
    """LZF (liblzf's format, which PCL writes): `size` bytes out, or PcdError when the stream
    does not give exactly that many. Literal runs and non-overlapping back references are copied
    as slices; an overlapping reference (a repeated pattern) is tiled."""
    out, i, n = bytearray(), 0, len(data)
    while i < n:
        ctrl = data[i]
        i += 1
        if ctrl < 32:  # a literal run of ctrl + 1 bytes
            out += data[i:i + ctrl + 1]
            i += ctrl + 1
            continue
        length = ctrl >> 5
        if length == 7:
            length += data[i]
            i += 1
        back = ((ctrl & 0x1F) << 8) + data[i] + 1
        i += 1
        length += 2
        start = len(out) - back
        if start < 0:
            raise PcdError("LZF back reference before the start of the data")
        if back >= length:
            out += out[start:start + length]
        else:  # the reference overlaps what it writes: the last `back` bytes repeat
            pattern = bytes(out[start:])
            out += (pattern * (length // back + 1))[:length]
    if len(out) != size:
        raise PcdError(f"LZF data gave {len(out)} bytes, the header says {size}")
    return bytes(out)


def _header(raw: bytes, path: Path) -> tuple[dict, int]:
    """(header fields, offset of the data) of a PCD file's bytes."""
    head, offset = {}, 0
    while True:
        end = raw.find(b"\n", offset)
        if end < 0:
            raise PcdError(f"{path}: the header ends before its DATA line; is this a PCD file?")
        line = raw[offset:end].decode("ascii", "replace").strip()
        offset = end + 1
        if not line or line.startswith("#"):
            continue
        key, _, value = line.partition(" ")
        head[key.upper()] = value.split()
        if key.upper() == "DATA":
            return head, offset
        if len(head) > 20:
            raise PcdError(f"{path}: no DATA line in the first header lines; is this a PCD file?")


def _layout(head: dict, path: Path) -> tuple[list[str], list[str], list[int], int, int]:
    """(field names, numpy dtypes, counts, width, height), checked."""
    try:
        names, sizes, types = head["FIELDS"], [int(s) for s in head["SIZE"]], head["TYPE"]
        counts = [int(c) for c in head.get("COUNT", ["1"] * len(names))]
        width, height = int(head["WIDTH"][0]), int(head.get("HEIGHT", ["1"])[0])
    except (KeyError, ValueError, IndexError) as e:
        raise PcdError(f"{path}: header lacks or garbles {e}; need FIELDS, SIZE, TYPE, WIDTH") from None
    if not (len(names) == len(sizes) == len(types) == len(counts)):
        raise PcdError(f"{path}: FIELDS, SIZE, TYPE and COUNT list {len(names)}, {len(sizes)}, {len(types)} and "
                       f"{len(counts)} entries")
    missing = {"x", "y", "z"} - set(names)
    if missing:
        raise PcdError(f"{path}: no {', '.join(sorted(missing))} field (FIELDS {' '.join(names)}); not a point cloud")
    try:
        dtypes = [_NUMPY_TYPE[(t.upper(), s)] for t, s in zip(types, sizes)]
    except KeyError as e:
        raise PcdError(f"{path}: unknown field type/size {e.args[0]}") from None
    return names, dtypes, counts, width, height


def read_pcd(path: Path | str) -> PointCloud:
    """The x y z of a PCD file (module doc); PcdError names what is wrong."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise PcdError(f"{path}: cannot read: {e}") from None
    head, offset = _header(raw, path)
    names, dtypes, counts, width, height = _layout(head, path)
    n = width * height
    encoding = head["DATA"][0].lower() if head["DATA"] else ""
    columns = [(name, np.dtype(dt), c) for name, dt, c in zip(names, dtypes, counts)]
    if encoding == "ascii":
        text = raw[offset:].decode("ascii", "replace").split()
        per_point = sum(counts)
        if len(text) < n * per_point:
            raise PcdError(f"{path}: {len(text)} numbers for {n} points of {per_point}; the file is cut short")
        table = np.array(text[:n * per_point], dtype=np.float64).reshape(n, per_point)
        first = np.cumsum([0] + counts)
        xyz = np.stack([table[:, first[names.index(k)]] for k in "xyz"], 1)
        # ascii writes the packed colour bytes as the float or integer they make
        arrays = {k: table[:, first[names.index(k)]].astype(dict(zip(names, dtypes))[k])
                  for k in ("rgb", "rgba") if k in names}
    elif encoding == "binary":
        record = np.dtype([(name, dt, (c,)) for name, dt, c in columns])
        if len(raw) - offset < n * record.itemsize:
            raise PcdError(f"{path}: {len(raw) - offset} data bytes for {n} points of {record.itemsize}; "
                           "the file is cut short")
        rec = np.frombuffer(raw, record, count=n, offset=offset)
        xyz = np.stack([rec[k][:, 0] for k in "xyz"], 1).astype(np.float64)
        arrays = {k: rec[k][:, 0] for k in ("rgb", "rgba") if k in names}
    elif encoding == "binary_compressed":
        if len(raw) - offset < 8:
            raise PcdError(f"{path}: no compressed block after the header")
        packed, size = np.frombuffer(raw, "<u4", count=2, offset=offset)
        body = lzf_decompress(raw[offset + 8:offset + 8 + int(packed)], int(size))
        arrays, at = {}, 0  # one array per field, one after another
        for name, dt, c in columns:
            nbytes = n * c * dt.itemsize
            arrays[name] = np.frombuffer(body, dt, count=n * c, offset=at).reshape(n, c)
            at += nbytes
        xyz = np.stack([arrays[k][:, 0] for k in "xyz"], 1).astype(np.float64)
        arrays = {k: arrays[k][:, 0] for k in ("rgb", "rgba") if k in arrays}
    else:
        raise PcdError(f"{path}: DATA {encoding!r}; PCD data is ascii, binary or binary_compressed")
    organised = height > 1
    shape = (height, width, 3) if organised else (n, 3)
    colour = next((arrays[k] for k in ("rgb", "rgba") if k in arrays), None)
    colours = None if colour is None else _colours(colour).reshape(shape)
    return PointCloud(points=xyz.reshape(shape), organised=organised, header=head, colours=colours)


def pcd_is_organised(path: Path | str) -> bool:
    """Whether a PCD file is an organised cloud (HEIGHT > 1: a depth sensor's image grid), from
    its header alone; False for anything that is not a readable PCD header."""
    try:
        with open(path, "rb") as fh:
            head, _ = _header(fh.read(4096), Path(path))
        return int(head.get("HEIGHT", ["1"])[0]) > 1
    except (OSError, PcdError, ValueError):
        return False
