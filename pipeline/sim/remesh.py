"""Cleaning an extracted garment mesh for the cloth simulator (numpy + scipy only).

A garment extracted from a learned field (marching cubes of the offset shell, `model.extract`)
is open, may keep a few specks and pinholes, and is full of slivers: marching cubes cuts a cell
wherever the surface crosses it, so 1% of its triangles are 40x longer than high and its shortest
edges are 0.1 mm (measured on the fits of `runs/fit_real_kl`: median edge 15 mm, shortest
0.05-0.16 mm). The simulator's stretch gate divides an edge's length by its rest length, so a
0.1 mm rest edge that moves by a millimetre reads as 10x stretch; slivers must go. Steps
(`clean_garment_mesh`):

1. faces with repeated corners or no area dropped, components smaller than `min_component` of
   the largest one dropped (specks);
2. boundary loops shorter than `max_hole_perimeter` closed by a fan from their centroid
   (pinholes; a garment's openings, neck >= 0.3 m, sleeves >= 0.25 m, are far longer);
3. edges shorter than `min_edge` x the target edge length collapsed, in rounds of independent
   collapses (`collapse_short_edges`), then, while the mesh has more than `max_vertices`, the
   shortest edges up to the target length;
4. a few rounds of tangential smoothing (`smooth_tangential`): each vertex moves towards its
   neighbours' mean within its tangent plane (boundary vertices along the boundary), which evens
   the triangles without moving the surface by more than a fraction of an edge.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.mesh import boundary_edge_loops, compact, drop_degenerate, drop_small_components, unique_edges


@dataclass(frozen=True, kw_only=True)
class CleanConfig:
    """How an extracted garment is made simulable (see the module doc)."""

    min_component: float = 0.05
    """components with fewer faces than this fraction of the largest one are dropped."""
    max_hole_perimeter: float = 0.15
    """boundary loops shorter than this (m) are closed (pinholes); longer ones are openings."""
    max_vertices: int = 6000
    """the cleaned garment has at most this many vertices (shortest edges collapsed first)."""
    min_edge: float = 0.3
    """edges shorter than this fraction of the target edge length are collapsed."""
    smooth_rounds: int = 5
    """rounds of tangential smoothing after the collapses."""
    max_rounds: int = 40
    """rounds of independent collapses at most (each removes up to a few hundred edges)."""


def _adjacency(faces: np.ndarray, n: int):
    import scipy.sparse as sp

    e, _ = unique_edges(faces)
    a = sp.coo_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(n, n))
    return a.tocsr()


def _drop_bad_faces(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Faces with three distinct corners and an area, duplicates (same corners in any order) once."""
    f = drop_degenerate(v, f, 1e-14)
    _, first = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
    return f[np.sort(first)]


def target_edge(v: np.ndarray, f: np.ndarray, vertices: int) -> float:
    """Edge length (m) of an equilateral mesh of the same area with `vertices` vertices
    (F ~ 2 V triangles of area sqrt(3)/4 L^2)."""
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum()
    return float(np.sqrt(2.0 * area / (np.sqrt(3.0) * max(vertices, 1))))


def close_small_holes(v: np.ndarray, f: np.ndarray, max_perimeter: float) -> tuple[np.ndarray, np.ndarray, int]:
    """(vertices, faces, holes closed): every boundary loop shorter than `max_perimeter` m closed
    by a fan of triangles from a new vertex at its centroid, oriented as the faces around it."""
    border, label = boundary_edge_loops(f)
    if not len(border):
        return v, f, 0
    length = np.linalg.norm(v[border[:, 0]] - v[border[:, 1]], axis=1)
    k = int(label.max()) + 1
    perimeter = np.bincount(label, length, k)
    small = np.flatnonzero(perimeter < max_perimeter)
    if not len(small):
        return v, f, 0
    # the boundary edges as the faces traverse them (a -> b): the fan face (b, a, c) continues the orientation
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    key = np.sort(directed, axis=1)
    n = len(v)
    codes = border[:, 0] * n + border[:, 1]
    order = np.argsort(codes)
    wanted = key[:, 0] * n + key[:, 1]
    at = np.clip(np.searchsorted(codes[order], wanted), 0, len(codes) - 1)
    on = codes[order][at] == wanted
    rows = order[at]
    d_edges, d_label = directed[on], label[rows[on]]
    pick = np.isin(d_label, small)
    d_edges, d_label = d_edges[pick], d_label[pick]
    centre = np.stack([np.bincount(d_label, v[d_edges[:, 0], i], k) for i in range(3)], 1)
    count = np.bincount(d_label, minlength=k)
    new_ids = np.full(k, -1, np.int64)
    new_ids[small] = len(v) + np.arange(len(small))
    new_v = centre[small] / np.maximum(count[small], 1)[:, None]
    fan = np.stack([d_edges[:, 1], d_edges[:, 0], new_ids[d_label]], 1)
    return np.concatenate([v, new_v]), np.concatenate([f, fan]), int(len(small))


def _independent(edges: np.ndarray, priority: np.ndarray, adjacency, n: int) -> np.ndarray:
    """(E,) bool: candidate edges that beat every other candidate touching their endpoints' 1-rings
    (lower priority wins), so the winners' neighbourhoods are disjoint and they collapse at once."""
    vmin = np.full(n, np.inf)
    np.minimum.at(vmin, edges[:, 0], priority)
    np.minimum.at(vmin, edges[:, 1], priority)
    a = adjacency.tocoo()
    ring = vmin.copy()
    np.minimum.at(ring, a.row, vmin[a.col])
    return (priority <= ring[edges[:, 0]]) & (priority <= ring[edges[:, 1]])


def _collapsed(v: np.ndarray, f: np.ndarray, a: np.ndarray, b: np.ndarray, target: np.ndarray):
    """(vertices, faces, kept (F,) bool) with each edge (a[k], b[k]) collapsed onto a[k] at
    target[k] (3,); faces that lose a corner are marked not kept (vertex ids unchanged)."""
    remap = np.arange(len(v))
    remap[b] = a
    moved = v.copy()
    moved[a] = target
    nf = remap[f]
    return moved, nf, (nf[:, 0] != nf[:, 1]) & (nf[:, 1] != nf[:, 2]) & (nf[:, 0] != nf[:, 2])


def _candidates(v: np.ndarray, f: np.ndarray, max_length: float):
    """(edges (E, 2), lengths (E,), boundary (V,) bool, ids (C,) of the edges shorter than
    max_length whose collapse keeps the topology, adjacency): see `collapse_short_edges`."""
    e, count = unique_edges(f)
    length = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)
    boundary = np.zeros(len(v), bool)
    boundary[e[count == 1].ravel()] = True
    cand = (length < max_length) & (count <= 2) & ~((count == 2) & boundary[e[:, 0]] & boundary[e[:, 1]])
    adj = _adjacency(f, len(v))
    if not cand.any():
        return e, length, boundary, np.zeros(0, np.int64), adj
    common = np.asarray(adj[e[cand, 0]].multiply(adj[e[cand, 1]]).sum(1)).ravel()
    return e, length, boundary, np.flatnonzero(cand)[common == np.where(count[cand] == 2, 2, 1)], adj


def collapse_short_edges(v: np.ndarray, f: np.ndarray, max_length: float, max_rounds: int = 40,
                         max_vertices: int | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """(vertices, faces, collapses): edges shorter than `max_length` m collapsed, shortest first,
    in rounds of independent collapses (`_independent`); with `max_vertices`, a round stops once
    the mesh is down to that many. An edge is kept where collapsing it would change the topology
    (the link condition: its ends share exactly the two vertices of its faces, one on the
    boundary), pinch the boundary (an interior edge between two boundary vertices) or fold a
    face over (a face normal turning by more than ~80 deg). A boundary vertex keeps its place;
    an interior edge's ends meet at the midpoint or, where that folds a face, at either end."""
    v, f = np.array(v, np.float64), np.array(f, np.int64)
    done, idle = 0, 0
    for round_ in range(max_rounds):
        n = len(v)
        if max_vertices is not None and n <= max_vertices:
            break
        e, length, boundary, idx, adj = _candidates(v, f, max_length)
        if not len(idx):
            break
        order = np.argsort(length[idx], kind="stable")
        priority = np.empty(len(idx))
        priority[order] = np.arange(len(idx))
        win = idx[_independent(e[idx], priority, adj, n)]
        if max_vertices is not None and n - len(win) < max_vertices:
            win = win[np.argsort(length[win], kind="stable")[: n - max_vertices]]
        a, b = e[win, 0], e[win, 1]
        # the kept end a takes b's place if b is on the boundary and a is not; an interior edge's ends
        # meet at the midpoint, or where that folds a face, at one end or the other in later rounds
        t = (0.5, 0.0, 1.0)[round_ % 3]
        free = (1.0 - t) * v[a] + t * v[b]
        target = np.where((boundary[b] & ~boundary[a])[:, None], v[b],
                          np.where((boundary[a] & ~boundary[b])[:, None], v[a], free))
        moved, nf, keep = _collapsed(v, f, a, b, target)
        n_old = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        n_new = np.cross(moved[nf[:, 1]] - moved[nf[:, 0]], moved[nf[:, 2]] - moved[nf[:, 0]])
        cos = (n_old * n_new).sum(1) / np.maximum(np.linalg.norm(n_old, axis=1) * np.linalg.norm(n_new, axis=1), 1e-30)
        owner = np.full(n, -1, np.int64)  # which winner's collapse changes a vertex's faces
        owner[a], owner[b] = np.arange(len(win)), np.arange(len(win))
        bad = np.unique(owner[f[keep & (cos < 0.2)]])
        bad = bad[bad >= 0]
        if len(bad):  # those collapses are undone; the others go ahead
            ok = np.ones(len(win), bool)
            ok[bad] = False
            a, b, target = a[ok], b[ok], target[ok]
            moved, nf, keep = _collapsed(v, f, a, b, target)
        idle = idle + 1 if not len(a) else 0
        if idle == 3:  # every placement was tried and none went through
            break
        if not len(a):
            continue
        v, f = compact(moved, nf[keep])
        done += len(a)
    return v, f, done


def smooth_tangential(v: np.ndarray, f: np.ndarray, rounds: int, step: float = 0.5) -> np.ndarray:
    """Vertices (V, 3) after `rounds` of tangential Laplacian smoothing: an interior vertex moves
    `step` of the way to its neighbours' mean, less the part along its normal (the surface stays
    put); a boundary vertex moves towards the mean of its two boundary neighbours (the opening's
    outline is evened, not shrunk by the interior's pull)."""
    import scipy.sparse as sp

    from core.mesh import vertex_normals

    v = np.array(v, np.float64)
    n = len(v)
    e, count = unique_edges(f)
    border = e[count == 1]
    on_border = np.zeros(n, bool)
    on_border[border.ravel()] = True
    # interior vertices average all their neighbours, boundary ones only their boundary neighbours
    rows = np.r_[e[:, 0], e[:, 1], border[:, 0], border[:, 1]]
    cols = np.r_[e[:, 1], e[:, 0], border[:, 1], border[:, 0]]
    use = np.r_[~on_border[e[:, 0]], ~on_border[e[:, 1]], np.ones(2 * len(border), bool)]
    w = sp.csr_matrix((np.ones(use.sum()), (rows[use], cols[use])), shape=(n, n))
    deg = np.asarray(w.sum(1)).ravel()
    live = deg > 0
    for _ in range(rounds):
        mean = (w @ v)[live] / deg[live, None]
        d = mean - v[live]
        nrm = vertex_normals(v, f)[live]
        d[~on_border[live]] -= (d * nrm).sum(1, keepdims=True)[~on_border[live]] * nrm[~on_border[live]]
        v[live] += step * d
    return v


def mesh_quality(v: np.ndarray, f: np.ndarray) -> dict:
    """{vertices, faces, median_edge_m, min_edge_m, quality_p01, quality_p50}: triangle quality
    4 sqrt(3) area / sum of squared edges (1 equilateral, 0 degenerate); JSON-ready."""
    length = np.linalg.norm(v[f[:, [1, 2, 0]]] - v[f], axis=2)
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    q = 4.0 * np.sqrt(3.0) * area / np.maximum((length ** 2).sum(1), 1e-30)
    return {"vertices": int(len(v)), "faces": int(len(f)), "median_edge_m": float(np.median(length)),
            "min_edge_m": float(length.min()), "quality_p01": float(np.percentile(q, 1)),
            "quality_p50": float(np.median(q))}


def clean_garment_mesh(v: np.ndarray, f: np.ndarray, cfg: CleanConfig = CleanConfig()
                       ) -> tuple[np.ndarray, np.ndarray, dict]:
    """(vertices (V', 3), faces (F', 3), report) of an extracted garment (vertices (V, 3) m, faces
    (F, 3)), cleaned by the module doc's steps; the report has the mesh's quality before and
    after and each step's count. ValueError for a mesh with no face."""
    from core.mesh import connected_components

    v, f = np.asarray(v, np.float64), np.asarray(f, np.int64)
    if len(f) == 0 or len(v) == 0:
        raise ValueError("the garment mesh is empty (no faces)")
    report = {"before": mesh_quality(v, f)}
    f = _drop_bad_faces(v, f)
    parts = lambda faces: len(np.unique(connected_components(faces)[faces[:, 0]]))  # noqa: E731
    before = parts(f)
    v, f = drop_small_components(*compact(v, f), cfg.min_component)
    report["components_dropped"] = before - parts(f)
    v, f, report["holes_closed"] = close_small_holes(v, f, cfg.max_hole_perimeter)
    length = target_edge(v, f, min(cfg.max_vertices, len(v)))
    v, f, slivers = collapse_short_edges(v, f, cfg.min_edge * length, cfg.max_rounds)
    v, f, extra = collapse_short_edges(v, f, length, cfg.max_rounds, cfg.max_vertices) if len(v) > cfg.max_vertices \
        else (v, f, 0)
    report["collapsed_edges"] = int(slivers + extra)
    v = smooth_tangential(v, f, cfg.smooth_rounds)
    report["after"] = mesh_quality(v, f)
    return v, f, report
