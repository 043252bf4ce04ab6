"""Cloth meshes for the simulator (numpy only): the box mesh as separate panels, validation with
clear ValueErrors, and welding of stitched vertex pairs into one garment mesh.

The rest shape is kept per face corner (`face_uv` (F, 3, 2), metres): a welded vertex joins
corners of different panels, each with its own 2-D pattern coordinates, so per-vertex rest
coordinates would not do; every triangle's rest shape is its own flat pattern triangle.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core import mesh as cmesh


@dataclass
class ClothMesh:
    """A triangle mesh with its flat rest shape. Shapes: vertices (N, 3) float64 m, faces (F, 3)
    int64, face_uv (F, 3, 2) float64 m (rest 2-D coordinates of each face corner), face_panel (F,)
    int64 panel index, vertex_label (N,) int64 edge label (-1 inside a panel), panel_names,
    label_names. A welded garment also keeps `weld_map` (N_box,) int64: box vertex -> this mesh's
    vertex."""

    vertices: np.ndarray
    faces: np.ndarray
    face_uv: np.ndarray
    face_panel: np.ndarray
    vertex_label: np.ndarray
    panel_names: list[str] = field(default_factory=list)
    label_names: list[str] = field(default_factory=list)
    weld_map: np.ndarray | None = None

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    def label_vertices(self, label: str) -> np.ndarray:
        """(K,) indices of the vertices on edges labelled `label` (empty if the label is absent)."""
        if label not in self.label_names:
            return np.zeros(0, np.int64)
        return np.nonzero(self.vertex_label == self.label_names.index(label))[0]

    def rest_edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Unique edges (E, 2) int64 (sorted pairs) and their rest lengths (E,) m from face_uv
        (the first face listing an edge gives its length; stitched edges have equal lengths)."""
        corners = np.array([[0, 1], [1, 2], [2, 0]])
        e = self.faces[:, corners].reshape(-1, 2)
        uv = self.face_uv[:, corners].reshape(-1, 2, 2)
        length = np.linalg.norm(uv[:, 0] - uv[:, 1], axis=1)
        e = np.sort(e, axis=1)
        key, first = np.unique(e[:, 0] * len(self.vertices) + e[:, 1], return_index=True)
        return e[first], length[first]

    def write_npz(self, path) -> Path:
        """float32/int32 arrays plus names as JSON (DESIGN.md: float32 on disk)."""
        import json

        path = Path(path)
        arrays = dict(vertices=self.vertices.astype(np.float32), faces=self.faces.astype(np.int32),
                      face_uv=self.face_uv.astype(np.float32), face_panel=self.face_panel.astype(np.int32),
                      vertex_label=self.vertex_label.astype(np.int32),
                      names=np.array(json.dumps({"panels": self.panel_names, "labels": self.label_names})))
        if self.weld_map is not None:
            arrays["weld_map"] = self.weld_map.astype(np.int32)
        np.savez_compressed(path, **arrays)
        return path

    @staticmethod
    def read_npz(path) -> "ClothMesh":
        import json

        with np.load(path) as z:
            names = json.loads(str(z["names"]))
            return ClothMesh(z["vertices"].astype(np.float64), z["faces"].astype(np.int64),
                             z["face_uv"].astype(np.float64), z["face_panel"].astype(np.int64),
                             z["vertex_label"].astype(np.int64), names["panels"], names["labels"],
                             z["weld_map"].astype(np.int64) if "weld_map" in z else None)


def _check_finite(name: str, a: np.ndarray) -> None:
    if not np.isfinite(a).all():
        bad = np.unique(np.nonzero(~np.isfinite(a))[0])
        raise ValueError(f"{name}: {len(bad)} rows are not finite (first: {bad[:5].tolist()})")


def validate_cloth(cloth: ClothMesh, stitches: np.ndarray | None = None) -> None:
    """ValueError naming the problem: empty mesh, non-finite or badly shaped arrays, face or
    stitch indices out of range, degenerate rest triangles."""
    v, f = np.asarray(cloth.vertices), np.asarray(cloth.faces)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ValueError(f"cloth vertices must be a non-empty (N, 3) array, got shape {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ValueError(f"cloth faces must be a non-empty (F, 3) array, got shape {f.shape}")
    if cloth.face_uv.shape != (len(f), 3, 2):
        raise ValueError(f"face_uv must be (F, 3, 2) = {(len(f), 3, 2)}, got {cloth.face_uv.shape}")
    _check_finite("cloth vertices", v)
    _check_finite("cloth rest coordinates", cloth.face_uv.reshape(len(f), -1))
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"cloth faces index vertices out of range [0, {len(v)}): min {f.min()}, max {f.max()}")
    q, r = cloth.face_uv[:, 1] - cloth.face_uv[:, 0], cloth.face_uv[:, 2] - cloth.face_uv[:, 0]
    area = 0.5 * np.abs(q[:, 0] * r[:, 1] - q[:, 1] * r[:, 0])
    if (area <= 1e-12).any():
        raise ValueError(f"{int((area <= 1e-12).sum())} cloth triangles have zero rest area")
    if stitches is not None and len(stitches):
        s = np.asarray(stitches)
        if s.ndim != 2 or s.shape[1] != 2:
            raise ValueError(f"stitch pairs must be (S, 2), got shape {s.shape}")
        if s.min() < 0 or s.max() >= len(v):
            raise ValueError(f"stitch index out of range [0, {len(v)}): min {s.min()}, max {s.max()}")
        if (s[:, 0] == s[:, 1]).any():
            raise ValueError("a stitch pairs a vertex with itself")


def validate_body(vertices: np.ndarray, faces: np.ndarray) -> None:
    """ValueError for an empty, non-finite or badly indexed body mesh."""
    v, f = np.asarray(vertices), np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ValueError(f"body mesh must be non-empty (V, 3) vertices and (F, 3) faces, got {v.shape}, {f.shape}")
    _check_finite("body vertices", v)
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"body faces index vertices out of range [0, {len(v)})")


def from_box_mesh(box) -> tuple[ClothMesh, np.ndarray]:
    """(separate-panel ClothMesh, stitch pairs (S, 2) int64) of a `pipeline.patterns.BoxMesh`;
    raises ValueError for bad input (see `validate_cloth`)."""
    v = np.asarray(box.vertices, np.float64)
    f = np.asarray(box.faces, np.int64)
    uv = np.asarray(box.rest_uv, np.float64)
    if uv.shape != (len(v), 2):
        raise ValueError(f"rest_uv must be (N, 2) = {(len(v), 2)}, got {uv.shape}")
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"box-mesh faces index vertices out of range [0, {len(v)})")
    pid = np.asarray(box.panel_id, np.int64)
    cloth = ClothMesh(v, f, uv[f] if len(f) else np.zeros((0, 3, 2)), pid[f[:, 0]] if len(f) else pid[:0],
                      np.asarray(box.edge_label, np.int64), list(box.panel_names), list(box.label_names))
    stitches = np.asarray(box.stitch_pairs, np.int64).reshape(-1, 2)
    validate_cloth(cloth, stitches)
    return cloth, stitches


def weld_groups(n: int, stitches: np.ndarray) -> np.ndarray:
    """(n,) int64 weld map: vertex -> welded index, merging every stitched pair (transitively:
    a seam corner can be in several seams). Indices follow the first vertex of each group, so
    an unstitched mesh maps to itself."""
    return cmesh.graph_components(stitches, n).astype(np.int64)


def weld(cloth: ClothMesh, stitches: np.ndarray, positions: np.ndarray | None = None) -> ClothMesh:
    """One garment mesh with stitched pairs merged: a welded vertex sits at the mean of its group
    (positions (N, 3), default cloth.vertices); faces are re-indexed, face_uv kept; faces that
    collapse (two corners merged) are dropped. A welded vertex keeps its group's edge label
    where the group agrees on one (a skirt's waist corners); one merged from differently labelled
    edges (a dress's skirt waist sewn to its bodice's hem) lies inside the garment: label -1.
    Returns a ClothMesh with weld_map set."""
    x = cloth.vertices if positions is None else positions
    pos, faces, wmap, keep = cmesh.weld(x, cloth.faces, stitches)
    m = len(pos)
    lo = np.full(m, np.iinfo(np.int64).max)
    np.minimum.at(lo, wmap, cloth.vertex_label)
    hi = np.full(m, -1, np.int64)
    np.maximum.at(hi, wmap, cloth.vertex_label)
    label = np.where(lo == hi, hi, -1)
    return ClothMesh(pos, faces, cloth.face_uv[keep], cloth.face_panel[keep], label,
                     list(cloth.panel_names), list(cloth.label_names), wmap)
