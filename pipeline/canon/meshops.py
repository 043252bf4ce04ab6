"""Small mesh operations the canonicalisation needs (numpy / scipy, float64).

Garments arrive as triangle meshes whose panels may still be separate (a box mesh lists the
stitched vertex pairs instead of merging them), so `weld` merges stitch pairs and `edges` /
`adjacency` can take extra (seam) edges.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from model.body.mesh import graph_components


def weld(vertices: np.ndarray, faces: np.ndarray, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge each stitched vertex pair (and chains of them) into one vertex at their mean.

    Args:
        vertices (N, 3), faces (F, 3), pairs (S, 2) vertex index pairs.
    Returns:
        welded vertices (M, 3), faces (F', 3) (triangles that collapsed are dropped) and the map
        (N,) from each old vertex to its new index.
    """
    v = np.asarray(vertices, np.float64)
    group = graph_components(np.asarray(pairs, np.int64).reshape(-1, 2), len(v))
    count = np.bincount(group)
    merged = np.zeros((len(count), 3))
    np.add.at(merged, group, v)
    merged /= count[:, None]
    f = group[np.asarray(faces, np.int64)]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    return merged, f[keep], group


def edges(faces: np.ndarray, extra: np.ndarray | None = None) -> np.ndarray:
    """Unique undirected edges (E, 2) of triangles (F, 3), plus optional extra pairs (S, 2)."""
    f = np.asarray(faces, np.int64)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    if extra is not None and len(extra):
        e = np.concatenate([e, np.asarray(extra, np.int64).reshape(-1, 2)])
    e = np.sort(e, axis=1)
    e = e[e[:, 0] != e[:, 1]]
    return np.unique(e, axis=0)


def adjacency(n_vertices: int, edge_list: np.ndarray, weights: np.ndarray | None = None) -> sp.csr_matrix:
    """Symmetric (N, N) sparse adjacency with the given per-edge weights (default 1)."""
    e = np.asarray(edge_list, np.int64).reshape(-1, 2)
    w = np.ones(len(e)) if weights is None else np.asarray(weights, np.float64)
    a = sp.coo_matrix((np.concatenate([w, w]), (np.concatenate([e[:, 0], e[:, 1]]),
                                               np.concatenate([e[:, 1], e[:, 0]]))), shape=(n_vertices, n_vertices))
    return a.tocsr()


def components(n_vertices: int, edge_list: np.ndarray) -> np.ndarray:
    """Component label (N,) per vertex of the graph (isolated vertices get their own)."""
    return graph_components(edge_list, n_vertices)


def smooth(values: np.ndarray, edge_list: np.ndarray, iterations: int, step: float = 0.5,
           fixed: np.ndarray | None = None) -> np.ndarray:
    """Uniform-Laplacian smoothing of per-vertex values (N, ...): `iterations` steps of
    x <- x + step (mean of neighbours - x); `fixed` (N,) bool vertices keep their values."""
    x = np.asarray(values, np.float64).copy()
    if iterations <= 0 or len(edge_list) == 0:
        return x
    a = adjacency(len(x), edge_list)
    deg = np.asarray(a.sum(1)).reshape(-1)
    has = deg > 0
    flat = x.reshape(len(x), -1)
    for _ in range(int(iterations)):
        mean = np.zeros_like(flat)
        mean[has] = (a @ flat)[has] / deg[has, None]
        delta = step * (mean - flat)
        delta[~has] = 0
        if fixed is not None:
            delta[fixed] = 0
        flat = flat + delta
    return flat.reshape(x.shape)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (N, 3) (zero for vertices in no triangle)."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # length = 2 * area
    out = np.zeros_like(v)
    for k in range(3):
        np.add.at(out, f[:, k], fn)
    norm = np.linalg.norm(out, axis=1, keepdims=True)
    return np.divide(out, norm, out=np.zeros_like(out), where=norm > 0)


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit face normals (F, 3) and areas (F,)."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    c = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = np.linalg.norm(c, axis=1)
    return np.divide(c, n[:, None], out=np.zeros_like(c), where=n[:, None] > 0), 0.5 * n
