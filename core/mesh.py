"""Triangle-mesh operations in numpy, the one implementation the project uses: edges and their
face counts, topology checks, connected components, clean-up (unused vertices, degenerate faces,
small components), welding stitched vertex pairs, face and vertex normals, boundary loops,
area-uniform surface sampling. Vertices (V, 3) float, faces
(F, 3) int; float64 results.
"""
from __future__ import annotations

import numpy as np


def face_edges(faces: np.ndarray) -> np.ndarray:
    """(3F, 2) the directed edges of triangles (F, 3): (a, b), (b, c), (c, a) per face, in blocks."""
    f = np.asarray(faces, np.int64)
    return np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])


def unique_pairs(pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(pairs, axis=0, return_counts=True)`` for index pairs (E, 2) >= 0: the
    distinct rows (U, 2) int64 in lexicographic order and their counts (U,). Each row becomes one
    int64 key a * n + b (n = the largest index + 1), whose order is the rows' order: a 1-D unique,
    0.016 s against numpy's row-wise 0.57 s for the 460k edges of a 256^3 marching-cubes sphere."""
    p = np.asarray(pairs, np.int64).reshape(-1, 2)
    if len(p) == 0 or p.min() < 0:  # (negative entries would break the key; none in a face array)
        return np.unique(p, axis=0, return_counts=True)
    n = int(p.max()) + 1
    keys, counts = np.unique(p[:, 0] * n + p[:, 1], return_counts=True)
    return np.stack([keys // n, keys % n], axis=1), counts


def unique_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undirected edges (E, 2) (sorted vertex pairs) of triangles (F, 3) and how many faces
    share each (E,)."""
    return unique_pairs(np.sort(face_edges(faces), axis=1))


def is_watertight(faces: np.ndarray) -> bool:
    """Every edge is shared by exactly two triangles (closed 2-manifold edges)."""
    _, counts = unique_edges(faces)
    return bool((counts == 2).all())


def is_consistently_oriented(faces: np.ndarray) -> bool:
    """Every directed edge occurs once (neighbouring triangles wind the same way)."""
    e = face_edges(faces)
    return len(unique_pairs(e)[0]) == len(e)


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


def boundary_edge_loops(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The boundary edges (B, 2) of triangles (F, 3) (edges used by one face, sorted vertex pairs)
    and the loop of each (B,): labels 0..L-1 of the components those edges form."""
    if len(faces) == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0, np.int64)
    edges, counts = unique_edges(faces)
    border = edges[counts == 1]
    if len(border) == 0:
        return border, np.zeros(0, np.int64)
    nodes, inverse = np.unique(border, return_inverse=True)
    pairs = inverse.reshape(-1, 2)
    return border, graph_components(pairs, len(nodes))[pairs[:, 0]]


def boundary_loops(faces: np.ndarray) -> int:
    """Number of boundary loops (chains of edges used by one face); 0 for a closed mesh."""
    label = boundary_edge_loops(faces)[1]
    return int(label.max()) + 1 if len(label) else 0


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


def edges(faces: np.ndarray, extra: np.ndarray | None = None) -> np.ndarray:
    """Unique undirected edges (E, 2) of triangles (F, 3), plus optional extra pairs (S, 2)
    (e.g. seams of panels not yet welded); self-pairs dropped."""
    e = face_edges(faces)
    if extra is not None and len(extra):
        e = np.concatenate([e, np.asarray(extra, np.int64).reshape(-1, 2)])
    e = np.sort(e, axis=1)
    return unique_pairs(e[e[:, 0] != e[:, 1]])[0]


def weld(vertices: np.ndarray, faces: np.ndarray, pairs: np.ndarray
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Merge each stitched vertex pair (and chains of them: a seam corner can be in several
    seams) into one vertex at their mean.

    Args:
        vertices (N, 3), faces (F, 3), pairs (S, 2) vertex index pairs.
    Returns:
        welded vertices (M, 3), faces (F', 3) (triangles that collapsed are dropped, the others
        keep their order), the weld map (N,) int64 from each old vertex to its new index (groups
        numbered by their first vertex, so an unstitched mesh maps to itself) and the kept-face
        mask (F,) bool.
    """
    v = np.asarray(vertices, np.float64)
    group = graph_components(np.asarray(pairs, np.int64).reshape(-1, 2), len(v)).astype(np.int64)
    m = int(group.max()) + 1 if len(group) else 0
    count = np.bincount(group, minlength=m).astype(np.float64)
    merged = np.stack([np.bincount(group, v[:, k], minlength=m) for k in range(3)], 1) / count[:, None]
    f = group[np.asarray(faces, np.int64)]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    return merged, f[keep], group, keep


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit face normals (F, 3) (right-hand rule; zero for degenerate faces) and areas (F,)."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    c = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = np.linalg.norm(c, axis=1)
    return np.divide(c, n[:, None], out=np.zeros_like(c), where=n[:, None] > 0), 0.5 * n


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


def sample_surface(vertices: np.ndarray, faces: np.ndarray, n: int, rng: np.random.Generator,
                   face_weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """n area-weighted uniform surface samples: face (n,) int64 and barycentrics (n, 3) float64
    (points: `surface_points`).

    Args:
        vertices (V, 3), faces (F, 3); face_weights: optional (F,) extra density per face (e.g.
        to oversample the head), multiplied with the area.
    """
    _, area = face_normals(vertices, faces)
    if face_weights is not None:
        area = area * np.asarray(face_weights, np.float64)
    cdf = np.cumsum(area)
    face = np.minimum(np.searchsorted(cdf, rng.random(int(n)) * cdf[-1], side="right"), len(faces) - 1)
    # Uniform on a triangle: fold the unit square's upper half back (no rejection, no sqrt bias).
    r = rng.random((int(n), 2))
    flip = r.sum(1) > 1
    r[flip] = 1 - r[flip]
    bary = np.stack([1 - r[:, 0] - r[:, 1], r[:, 0], r[:, 1]], 1)
    return face, bary


def surface_points(vertices: np.ndarray, faces: np.ndarray, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """(n, 3) points at barycentrics bary (n, 3) of the faces face (n,)."""
    tri = np.asarray(vertices, np.float64)[np.asarray(faces, np.int64)[face]]
    return np.einsum("nk,nkc->nc", bary, tri)
