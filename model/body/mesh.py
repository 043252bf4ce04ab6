"""Triangle-mesh utilities: topology checks, connected components, closest surface points.

numpy for topology; torch (CPU, float64, imported lazily) for the closest-point search, the heavy
part, so that measuring or slicing never imports torch.
"""
from __future__ import annotations

import numpy as np


def unique_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undirected edges (E, 2) (sorted vertex pairs) of triangles (F, 3) and how many faces
    share each (E,)."""
    faces = np.asarray(faces, dtype=np.int64)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0, return_counts=True)


def is_watertight(faces: np.ndarray) -> bool:
    """Every edge is shared by exactly two triangles (closed 2-manifold edges)."""
    _, counts = unique_edges(faces)
    return bool((counts == 2).all())


def is_consistently_oriented(faces: np.ndarray) -> bool:
    """Every directed edge occurs once (neighbouring triangles wind the same way)."""
    faces = np.asarray(faces, dtype=np.int64)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return len(np.unique(e, axis=0)) == len(e)


def graph_components(edges: np.ndarray, n_nodes: int) -> np.ndarray:
    """Component label per node (n,) of an undirected graph with edges (E, 2), labels 0..C-1
    in order of their smallest node."""
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    label = np.arange(int(n_nodes))
    # Min-label propagation with pointer jumping: converges in O(log diameter) rounds.
    while len(edges):
        low = np.minimum(label[edges[:, 0]], label[edges[:, 1]])
        new = label.copy()
        np.minimum.at(new, edges[:, 0], low)
        np.minimum.at(new, edges[:, 1], low)
        new = new[new]
        if np.array_equal(new, label):
            break
        label = new
    return np.unique(label, return_inverse=True)[1]


def connected_components(faces: np.ndarray, n_vertices: int | None = None) -> np.ndarray:
    """Component label per vertex (V,) of a triangle mesh (vertices used by no face get their
    own labels)."""
    faces = np.asarray(faces, dtype=np.int64)
    n = int(faces.max()) + 1 if n_vertices is None else int(n_vertices)
    return graph_components(unique_edges(faces)[0], n)


def largest_component_faces(faces: np.ndarray) -> np.ndarray:
    """The triangles (Fs, 3) of the component with the most faces (same vertex indexing)."""
    faces = np.asarray(faces, dtype=np.int64)
    face_label = connected_components(faces)[faces[:, 0]]
    return faces[face_label == np.bincount(face_label).argmax()]


def vertex_faces(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """(V, D) the faces around each vertex, padded with -1 (D = the largest valence)."""
    faces = np.asarray(faces, dtype=np.int64)
    vert = faces.reshape(-1)
    face = np.repeat(np.arange(len(faces)), 3)
    order = np.argsort(vert, kind="stable")
    vert, face = vert[order], face[order]
    counts = np.bincount(vert, minlength=n_vertices)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(len(vert)) - starts[vert]
    out = -np.ones((n_vertices, max(int(counts.max()), 1)), dtype=np.int64)
    out[vert, slot] = face
    return out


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
