"""Graph operations on mesh edges the canonicalisation needs (scipy sparse, float64): adjacency,
components, Laplacian smoothing. Welding, edges and normals are ``core.mesh``."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from core.mesh import graph_components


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
