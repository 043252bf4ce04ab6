"""Shape removal: move a canonical garment from its body's shape to the mean shape.

Each garment vertex is bound to its closest body surface point (triangle + barycentrics) with its
offset expressed in that point's local frame (tangent t1 from the triangle's first edge, t2, and
the smooth normal n); bodies share the topology, so the same triangle and barycentrics on the
mean body, with the mean body's frame there, give the vertex's new position. The displacement
field (new - old position) is then smoothed a few Laplacian steps over the garment (the
closest-point binding jumps where the body is concave, e.g. a skirt between the legs binds to
either thigh, and the thighs move differently; smoothing the displacement rather than the local
coordinates keeps a garment that does not move exactly in place), and vertices that end up
inside the mean body or closer than `min_clearance` are pushed out along the signed distance's
gradient. The result and its source are the correspondence (garment on the shaped body <-> on
the mean body) the shape network trains on; `bind` / `unbind` move any point set the same way.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core import mesh as cmesh

from . import meshops
from .config import ShapeTransferConfig


@dataclass
class SurfaceBinding:
    """Points bound to a body surface: face (N,) int64, bary (N, 3), offset (N, 3) coordinates
    (t1, t2, n) of point - surface point in the local frame there (m)."""

    face: np.ndarray
    bary: np.ndarray
    offset: np.ndarray


def local_frames(vertices: np.ndarray, faces: np.ndarray, face: np.ndarray, bary: np.ndarray,
                 vertex_normals: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Surface points (N, 3) and orthonormal frames (N, 3, 3), rows (t1, t2, n), at
    (face, bary) of a mesh: n the interpolated unit vertex normal, t1 the triangle's first edge
    projected normal to n, t2 = n x t1."""
    v = np.asarray(vertices, np.float64)
    corners = np.asarray(faces, np.int64)[face]
    vn = cmesh.vertex_normals(v, faces) if vertex_normals is None else vertex_normals
    n = np.einsum("nc,ncd->nd", bary, vn[corners])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    e = v[corners[:, 1]] - v[corners[:, 0]]
    t1 = e - (e * n).sum(1, keepdims=True) * n
    t1 /= np.maximum(np.linalg.norm(t1, axis=1, keepdims=True), 1e-300)
    return np.einsum("nc,ncd->nd", bary, v[corners]), np.stack([t1, np.cross(n, t1), n], axis=1)


def bind(points: np.ndarray, body_vertices: np.ndarray, body_faces: np.ndarray,
         backend: str = "auto") -> SurfaceBinding:
    """Bind points (N, 3) to their closest points on a body (V, 3) / (F, 3)."""
    from pipeline.fields.query import MeshQuery

    c = MeshQuery(body_vertices, body_faces, backend=backend).closest(points)
    face, bary = c.face.numpy(), c.bary.numpy()
    foot, frame = local_frames(body_vertices, body_faces, face, bary)
    offset = np.einsum("nkd,nd->nk", frame, np.asarray(points, np.float64) - foot)
    return SurfaceBinding(face=face, bary=bary, offset=offset)


def unbind(binding: SurfaceBinding, body_vertices: np.ndarray, body_faces: np.ndarray,
           offset: np.ndarray | None = None) -> np.ndarray:
    """Points (N, 3) at the binding's triangles/barycentrics/local offsets (or the given
    offsets (N, 3)) on a body with the same topology."""
    foot, frame = local_frames(body_vertices, body_faces, binding.face, binding.bary)
    off = binding.offset if offset is None else offset
    return foot + np.einsum("nkd,nk->nd", frame, off)


@dataclass
class ShapeTransfer:
    """vertices (N, 3) the garment on the mean body; source (N, 3) on the shaped body (input);
    binding: to the shaped body; pushed (N,) bool: moved out by the clearance step; metrics (m)."""

    vertices: np.ndarray
    source: np.ndarray
    binding: SurfaceBinding
    pushed: np.ndarray
    metrics: dict


def _push_out(points: np.ndarray, mean_vertices, body_faces, cfg: ShapeTransferConfig, backend: str):
    """Points pushed out to min_clearance from the mean body; returns (points, moved (N,) bool,
    inside-before count, final signed distances)."""
    from pipeline.fields.sdf import SignedDistanceField

    field = SignedDistanceField(mean_vertices, body_faces, backend=backend)
    x = points.copy()
    moved = np.zeros(len(x), bool)
    res = field(x)
    sdf = res.sdf.numpy()
    inside_before = int((sdf < 0).sum())
    for _ in range(cfg.push_iterations):
        bad = sdf < cfg.min_clearance
        if not bad.any():
            break
        x[bad] += (cfg.min_clearance - sdf[bad])[:, None] * res.gradient.numpy()[bad]
        moved |= bad
        res = field(x)
        sdf = res.sdf.numpy()
    return x, moved, inside_before, sdf


def transfer_to_mean(garment_vertices: np.ndarray, garment_faces: np.ndarray, body_vertices: np.ndarray,
                     mean_vertices: np.ndarray, body_faces: np.ndarray,
                     cfg: ShapeTransferConfig = ShapeTransferConfig(), *, seams: np.ndarray | None = None,
                     backend: str = "auto") -> ShapeTransfer:
    """Transfer a canonical garment (N, 3) on a body (V, 3) to the mean body (V, 3) (same body
    topology body_faces (F, 3), the closed skin shell; both aligned, rest pose)."""
    gv = np.asarray(garment_vertices, np.float64)
    # 1. Bind to the shaped body, re-apply on the mean body.
    binding = bind(gv, body_vertices, body_faces, backend)
    target = unbind(binding, mean_vertices, body_faces)
    # 2. Smooth the displacement over the garment; 3. keep it outside.
    shift = meshops.smooth(target - gv, cmesh.edges(garment_faces, seams), cfg.smoothing_iterations,
                           cfg.smoothing_step)
    out, pushed, inside_before, sdf = _push_out(gv + shift, mean_vertices, body_faces, cfg, backend)
    change = np.abs(sdf - binding.offset[:, 2])
    metrics = {"vertices": int(len(gv)), "inside_before_push": inside_before, "pushed": int(pushed.sum()),
               "min_clearance_m": float(sdf.min()) if len(sdf) else 0.0,
               "offset_change_median_m": float(np.median(change)) if len(change) else 0.0,
               "offset_change_max_m": float(change.max()) if len(change) else 0.0}
    return ShapeTransfer(vertices=out, source=gv, binding=binding, pushed=pushed, metrics=metrics)
