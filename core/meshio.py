"""Mesh files: binary little-endian PLY with float32 vertices, int32 triangles and optional
per-vertex scalar or vector attributes. Deterministic bytes (same arrays, same file).

Read with any PLY reader (Blender, MeshLab, trimesh); `read_ply` reads what `write_ply` writes and
plain ASCII/binary triangle PLYs from other tools, with errors that name the file.

`write_mesh` writes the user-facing outputs (`nabc model ... --mesh-format`) in any of
`MESH_FORMATS`: PLY through `write_ply`, the others through trimesh. Our PLY writer stays for
PLY because the pipeline's artifacts carry per-vertex properties trimesh does not write back as
given (a box mesh's `panel_id` and `uv_0`/`uv_1` columns), and because their bytes must be a
function of the arrays alone (the store's content hashes).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from core.files import atomic_writer

_PLY_TYPES = {"float": "<f4", "float32": "<f4", "double": "<f8", "float64": "<f8", "uchar": "u1", "uint8": "u1",
              "char": "i1", "int8": "i1", "short": "<i2", "int16": "<i2", "ushort": "<u2", "uint16": "<u2",
              "int": "<i4", "int32": "<i4", "uint": "<u4", "uint32": "<u4"}


class MeshFileError(ValueError):
    """A mesh file is unreadable or malformed; the message names the file and the problem."""


def write_ply(path: Path | str, vertices: np.ndarray, faces: np.ndarray,
              attributes: dict[str, np.ndarray] | None = None) -> None:
    """Write a triangle mesh atomically. vertices (V,3) metres, faces (F,3), attributes name ->
    (V,) or (V,k) arrays stored as float32 properties `name` or `name_0..name_{k-1}`."""
    v = np.ascontiguousarray(vertices, dtype=np.float32)
    f = np.ascontiguousarray(faces, dtype=np.int32)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"{path}: need vertices (V,3) and faces (F,3), got {v.shape} and {f.shape}")
    if not np.isfinite(v).all():
        raise ValueError(f"{path}: vertices contain NaN or inf")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"{path}: face index out of range [0, {len(v)})")
    cols, names = [v], ["x", "y", "z"]
    for name, a in (attributes or {}).items():
        a = np.asarray(a, dtype=np.float32).reshape(len(v), -1)
        cols.append(a)
        names += [name] if a.shape[1] == 1 else [f"{name}_{i}" for i in range(a.shape[1])]
    vert_block = np.ascontiguousarray(np.concatenate(cols, axis=1))
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(v)}"]
    header += [f"property float {n}" for n in names]
    header += [f"element face {len(f)}", "property list uchar int vertex_indices", "end_header"]
    face_block = np.empty(len(f), dtype=[("n", "u1"), ("i", "<i4", 3)])
    face_block["n"] = 3
    face_block["i"] = f
    with atomic_writer(path) as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        fh.write(vert_block.astype("<f4").tobytes())
        fh.write(face_block.tobytes())


MESH_FORMATS = ("ply", "obj", "stl", "off", "glb")


def write_mesh(path: Path | str, vertices: np.ndarray, faces: np.ndarray) -> Path:
    """Write a triangle mesh (vertices (V, 3) metres, faces (F, 3)) atomically in the format of
    its suffix, one of `MESH_FORMATS`; returns the path."""
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in MESH_FORMATS:
        raise ValueError(f"{path}: unknown mesh format {fmt!r}; write one of {', '.join(MESH_FORMATS)}")
    if fmt == "ply":
        write_ply(path, vertices, faces)
        return path
    import trimesh

    v, f = np.asarray(vertices, np.float64), np.asarray(faces, np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or not np.isfinite(v).all():
        raise ValueError(f"{path}: need finite vertices (V,3) and faces (F,3), got {v.shape} and {f.shape}")
    data = trimesh.Trimesh(v, f, process=False).export(file_type=fmt)
    with atomic_writer(path) as fh:
        fh.write(data.encode() if isinstance(data, str) else data)
    return path


def _parse_header(path: Path, fh) -> tuple[str, list[tuple[str, int, list]]]:
    if fh.readline().strip() != b"ply":
        raise MeshFileError(f"{path}: not a PLY file (no 'ply' magic line)")
    fmt, elements = "", []
    while True:
        line = fh.readline()
        if not line:
            raise MeshFileError(f"{path}: PLY header has no end_header")
        words = line.decode("ascii", "replace").split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            fmt = words[1]
        elif words[0] == "element":
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property":
            if not elements:
                raise MeshFileError(f"{path}: PLY property before any element")
            elements[-1][2].append(words[1:])
        elif words[0] == "end_header":
            return fmt, elements


def read_ply(path: Path | str) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Read a triangle PLY -> (vertices (V,3) float64, faces (F,3) int64, vertex attributes).

    Polygons with more than 3 corners are fan-triangulated."""
    path = Path(path)
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise MeshFileError(f"{path}: cannot open: {exc}") from None
    with fh:
        fmt, elements = _parse_header(path, fh)
        if fmt not in ("ascii", "binary_little_endian"):
            raise MeshFileError(f"{path}: PLY format '{fmt}' is not supported (ascii or binary_little_endian)")
        rest = fh.read()
        try:
            faces, data = _read_body(path, fmt, rest, elements)
        except (ValueError, IndexError) as exc:  # fewer bytes or numbers than the header declares
            raise MeshFileError(f"{path}: truncated or malformed PLY body ({exc}); the header declares "
                                f"{', '.join(f'{c} {n}' for n, c, _ in elements)}; re-export the file") from None
    if not all(k in data for k in "xyz"):
        raise MeshFileError(f"{path}: PLY has no vertex x, y, z properties")
    verts = np.stack([data.pop("x"), data.pop("y"), data.pop("z")], axis=1)
    if faces.size and (faces.min() < 0 or faces.max() >= len(verts)):
        raise MeshFileError(f"{path}: a face index is outside [0, {len(verts)})")
    return verts, faces, data


def _read_body(path, fmt, rest, elements):
    """(faces (F, 3), vertex columns) of the bytes after the header."""
    data: dict[str, np.ndarray] = {}
    faces = np.zeros((0, 3), np.int64)
    text = rest.decode("ascii", "replace").split() if fmt == "ascii" else None
    offset = 0
    for name, count, props in elements:
        if any(p[0] == "list" for p in props):
            faces, offset = _read_faces(path, rest, text, offset, count, props)
            if name != "face":
                faces = np.zeros((0, 3), np.int64)
            continue
        dt = np.dtype([(p[1], _PLY_TYPES[p[0]]) for p in props])
        if text is not None:
            arr = np.array(text[offset: offset + count * len(props)], dtype=np.float64).reshape(count, len(props))
            offset += count * len(props)
            cols = {p[1]: arr[:, i] for i, p in enumerate(props)}
        else:
            rec = np.frombuffer(rest, dtype=dt, count=count, offset=offset)
            offset += count * dt.itemsize
            cols = {p[1]: rec[p[1]].astype(np.float64) for p in props}
        if name == "vertex":
            data = cols
    return faces, data


def _read_faces(path, rest, text, offset, count, props):
    _, count_t, index_t, _ = props[0]
    tris = []
    if text is not None:
        for _ in range(count):
            n = int(text[offset])
            idx = [int(x) for x in text[offset + 1: offset + 1 + n]]
            offset += 1 + n
            tris += [(idx[0], idx[i], idx[i + 1]) for i in range(1, n - 1)]
        return np.array(tris, np.int64).reshape(-1, 3), offset
    ct, it = np.dtype(_PLY_TYPES[count_t]), np.dtype(_PLY_TYPES[index_t])
    if count == 0:  # a point cloud written with an empty face element
        return np.zeros((0, 3), np.int64), offset
    first_n = int(np.frombuffer(rest, ct, 1, offset)[0])
    fixed = np.dtype([("n", ct), ("i", it, first_n)])
    rec = np.frombuffer(rest, fixed, count, offset) if count else None
    if rec is not None and (rec["n"] == first_n).all():  # all faces the same size: one vectorised read
        idx = rec["i"].astype(np.int64)
        return np.concatenate([idx[:, [0, i, i + 1]] for i in range(1, first_n - 1)]), offset + count * fixed.itemsize
    raise MeshFileError(f"{path}: mixed polygon sizes in a binary PLY are not supported; triangulate it first")
