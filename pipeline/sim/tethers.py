"""Long-range tethers: each cloth vertex may be at most its rest geodesic distance (plus a slack)
from the held vertex nearest to it along the cloth, a one-sided limit applied after every solver
step (long-range attachments, the standard cure for sag in iterative cloth solvers).

Why: VBD with a few Gauss-Seidel iterations converges slowly on the global mode of a long hanging
mesh, so cloth hanging from a waist hold sags under its weight far beyond what the fabric's
stiffness allows (measured on trousers at 1 cm edges: legs 6.5 cm longer than cut, mean stretch
1.033, the hems pooled on the feet into 0.10 intersecting pairs per triangle, at 2 and at 4
substeps). A tether is inactive wherever the cloth is slack or wraps the body (its straight
distance is then below the geodesic one), so it only stops the sag. Physically it stands for the
fabric's real stiffness, which the solver does not converge to within its iterations.
"""
from __future__ import annotations

import numpy as np

from .garment import ClothMesh


def geodesic_tethers(cloth: ClothMesh, anchors: np.ndarray, slack: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices (T,), their anchors (T,), max lengths (T,) m) for every vertex of `cloth` that is
    not an anchor and is connected to one: its nearest anchor by rest geodesic distance (Dijkstra
    over the rest edge lengths from face_uv) and that distance times (1 + slack)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    anchors = np.unique(np.asarray(anchors, np.int64))
    empty = np.zeros(0, np.int64)
    if not len(anchors):
        return empty, empty, np.zeros(0)
    e, length = cloth.rest_edges()
    n = cloth.n_vertices
    graph = coo_matrix((np.concatenate([length, length]), (np.concatenate([e[:, 0], e[:, 1]]),
                                                          np.concatenate([e[:, 1], e[:, 0]]))), shape=(n, n)).tocsr()
    dist, _, source = dijkstra(graph, directed=False, indices=anchors, min_only=True, return_predecessors=True)
    keep = np.isfinite(dist) & (source >= 0)
    keep[anchors] = False
    ids = np.nonzero(keep)[0]
    return ids, source[ids].astype(np.int64), dist[ids] * (1.0 + slack)
