"""Closest surface points on a triangle mesh (torch, CPU, float64, imported lazily so that
measuring or slicing never imports torch). Topology, normals, welding and surface sampling are
numpy and live in ``core.mesh``."""
from __future__ import annotations

import numpy as np

from core.mesh import vertex_faces

_TINY_DENOMINATOR = 1e-300


def closest_barycentrics(p: torch.Tensor, a: torch.Tensor, b: torch.Tensor,
                         c: torch.Tensor) -> torch.Tensor:
    """Barycentrics (..., 3) of the closest point to p on triangle (a, b, c), all (..., 3).

    Voronoi-region classification (vertex, edge, interior; Ericson, Real-Time Collision
    Detection 5.1.5). Vertex and edge regions get exact zeros, which `feature_normals` uses to
    tell which feature (vertex, edge, face) the closest point lies on. Any torch device and dtype.
    """
    import torch

    ab, ac = b - a, c - a
    ap, bp, cp = p - a, p - b, p - c
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    one, zero = torch.ones_like(d1), torch.zeros_like(d1)
    # 1. Interior by default; then each boundary region overrides, lowest priority first, so
    #    that a point on a region border ends in the vertex/edge region (exact zeros).
    denom = (va + vb + vc).clamp_min(_TINY_DENOMINATOR)
    v, w = vb / denom, vc / denom
    bary = torch.stack([1 - v - w, v, w], -1)

    def put(mask, u0, u1, u2):
        return torch.where(mask[..., None], torch.stack([u0, u1, u2], -1), bary)

    t = ((d4 - d3) / ((d4 - d3) + (d5 - d6)).clamp_min(_TINY_DENOMINATOR)).clamp(0, 1)
    bary = put((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), zero, 1 - t, t)  # edge bc
    t = (d2 / (d2 - d6).clamp_min(_TINY_DENOMINATOR)).clamp(0, 1)
    bary = put((vb <= 0) & (d2 >= 0) & (d6 <= 0), 1 - t, zero, t)  # edge ac
    bary = put((d6 >= 0) & (d5 <= d6), zero, zero, one)  # vertex c
    t = (d1 / (d1 - d3).clamp_min(_TINY_DENOMINATOR)).clamp(0, 1)
    bary = put((vc <= 0) & (d1 >= 0) & (d3 <= 0), 1 - t, t, zero)  # edge ab
    bary = put((d3 >= 0) & (d4 <= d3), zero, one, zero)  # vertex b
    return put((d1 <= 0) & (d2 <= 0), one, zero, zero)  # vertex a


def closest_points(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, k: int = 8,
                   chunk: int = 4096) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest surface point of each query point, among the triangles around its k nearest
    vertices (exact for points near the surface, where the nearest triangle touches one of
    them; an approximation far away).

    Args:
        points: (N, 3) queries; vertices (V, 3); faces (F, 3); all metres.
    Returns:
        face (N,) int64, barycentrics (N, 3) float64, distance (N,) float64 (m).
    """
    import torch

    vts = torch.as_tensor(np.asarray(vertices), dtype=torch.float64)
    tri = torch.as_tensor(np.asarray(faces, dtype=np.int64))
    ring = torch.as_tensor(vertex_faces(np.asarray(faces), len(vts)))
    qs = torch.as_tensor(np.asarray(points), dtype=torch.float64).reshape(-1, 3)
    out_face, out_bary, out_dist = [], [], []
    for start in range(0, len(qs), chunk):
        q = qs[start:start + chunk]
        # 1. k nearest vertices, then the faces around them (padding -1 -> duplicate face 0,
        #    masked by an infinite distance).
        near = torch.cdist(q, vts).topk(min(k, len(vts)), largest=False).indices
        cand = ring[near].reshape(len(q), -1)
        valid = cand >= 0
        cand = cand.clamp_min(0)
        corners = vts[tri[cand]]  # (n, C, 3, 3)
        # 2. Exact closest point on every candidate triangle, keep the nearest.
        qq = q[:, None, :].expand(-1, cand.shape[1], -1)
        bary = closest_barycentrics(qq, corners[..., 0, :], corners[..., 1, :], corners[..., 2, :])
        foot = (bary[..., None] * corners).sum(-2)
        dist = torch.where(valid, (foot - qq).norm(dim=-1), torch.full_like(bary[..., 0], np.inf))
        best = dist.argmin(1)
        rows = torch.arange(len(q))
        out_face.append(cand[rows, best])
        out_bary.append(bary[rows, best])
        out_dist.append(dist[rows, best])
    return (torch.cat(out_face).numpy(), torch.cat(out_bary).numpy(),
            torch.cat(out_dist).numpy())
