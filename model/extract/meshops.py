"""Mesh clean-up and measures used by the extractors and their tests (numpy + torch, no scipy)."""
from __future__ import annotations

import numpy as np
import torch

from core.mesh import connected_components, graph_components, sample_surface, surface_points, unique_edges


def compact(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop vertices no face uses; faces re-indexed."""
    used = np.unique(faces)
    remap = -np.ones(len(vertices), dtype=np.int64)
    remap[used] = np.arange(len(used))
    return vertices[used], remap[faces]


def drop_degenerate(vertices: np.ndarray, faces: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """Faces with three distinct corners and a non-zero area."""
    distinct = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    v = vertices[faces]
    area = np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    return faces[distinct & (area > eps)]


def drop_small_components(vertices: np.ndarray, faces: np.ndarray, min_fraction: float
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Keep connected components with at least ``min_fraction`` of the largest one's faces
    (extraction leaves specks where a field dips near zero away from the surface)."""
    if len(faces) == 0 or min_fraction <= 0:
        return vertices, faces
    label = connected_components(faces, len(vertices))[faces[:, 0]]
    counts = np.bincount(label)
    keep = counts[label] >= min_fraction * counts.max()
    return compact(vertices, faces[keep])


def boundary_loops(faces: np.ndarray) -> int:
    """Number of boundary loops (chains of edges used by one face); 0 for a closed mesh."""
    if len(faces) == 0:
        return 0
    edges, counts = unique_edges(faces)
    border = edges[counts == 1]
    if len(border) == 0:
        return 0
    nodes, inverse = np.unique(border, return_inverse=True)
    return int(graph_components(inverse.reshape(-1, 2), len(nodes)).max() + 1)


def nearest_distance(a: np.ndarray, b: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """(len(a),) distance from each point of a (N, 3) to its nearest point of b (M, 3)."""
    ta = torch.as_tensor(a, dtype=torch.float32)
    tb = torch.as_tensor(b, dtype=torch.float32)
    out = [torch.cdist(ta[s:s + chunk], tb).min(1).values for s in range(0, len(ta), chunk)]
    return torch.cat(out).numpy() if out else np.zeros(0)


def chamfer(a_vertices: np.ndarray, a_faces: np.ndarray, b_vertices: np.ndarray, b_faces: np.ndarray,
            n: int = 20000, seed: int = 0) -> dict[str, float]:
    """Symmetric chamfer distance (m) between two meshes from n area samples on each: the mean
    of both one-sided mean nearest-sample distances, and each side's mean and 95th percentile."""
    rng = np.random.default_rng(seed)
    pa = surface_points(a_vertices, a_faces, *sample_surface(a_vertices, a_faces, n, rng))
    pb = surface_points(b_vertices, b_faces, *sample_surface(b_vertices, b_faces, n, rng))
    ab, ba = nearest_distance(pa, pb), nearest_distance(pb, pa)
    return {"chamfer": float(0.5 * (ab.mean() + ba.mean())), "a_to_b": float(ab.mean()),
            "b_to_a": float(ba.mean()), "a_to_b_p95": float(np.quantile(ab, 0.95)),
            "b_to_a_p95": float(np.quantile(ba, 0.95))}
